#!/usr/bin/env bash
# Create (or update) the project's Python virtual environment in ./.venv with the packages in
# tools/requirements.txt, and print the path of its python. Safe to run repeatedly: it only
# reinstalls when requirements.txt changed.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/.venv"
stamp="$venv/.requirements.sha256"
want=$(sha256sum "$root/tools/requirements.txt" | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" >&2
fi
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$root/tools/requirements.txt" >&2
  echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
