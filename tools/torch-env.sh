#!/usr/bin/env bash
# Create (or update) the optional PyTorch environment in ./.venv-torch: the real LeRobot and
# Stable-Baselines3 (tools/requirements-torch.txt), plus the readerlab package that
# tools/python-env.sh built into ./.venv (python/readerlab with its compiled extension; the
# extension is abi3, so the same file loads in this venv's interpreter). Prints the path of its
# python. It is a separate venv because LeRobot pins versions of packages (gymnasium, rerun-sdk,
# torch) that the main test venv must not be held to.
#
# Exit status 3 means the packages could not be installed (no network, no disk): callers skip
# with a note rather than fail.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/.venv-torch"
stamp="$venv/.requirements.sha256"
want=$(sha256sum "$root/tools/requirements-torch.txt" | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" >&2 || exit 3
fi
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  # No pip cache: it would hold a second copy of several GB of wheels.
  if ! "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-cache-dir -r "$root/tools/requirements-torch.txt" >&2; then
    echo "tools/torch-env.sh: pip could not install tools/requirements-torch.txt" >&2
    exit 3
  fi
  echo "$want" > "$stamp"
fi
# The readerlab package from the main venv's editable build (tools/python-env.sh must have run).
if ! compgen -G "$root/python/readerlab/_readerlab*.so" > /dev/null; then
  echo "tools/torch-env.sh: python/readerlab has no built extension: run tools/python-env.sh first" >&2
  exit 1
fi
site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
echo "$root/python" > "$site/readerlab-editable.pth"
echo "$venv/bin/python"
