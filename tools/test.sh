#!/usr/bin/env bash
# The whole test suite, from a fresh machine with Rust, gcc and Python 3: installs the Python
# tools the tests use into ./.venv (tools/python-env.sh), then runs every Rust test and every
# Python test. Extra arguments go to `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
# A one-off build (CI's clean clone) has no use for incremental state, which doubles the disk.
if [ -n "${CI:-}" ]; then export CARGO_INCREMENTAL=0; fi
python=$(tools/python-env.sh)
export READERLAB_PYTHON="$python"
# The experiment reports' plots need a TrueType font at run time (DejaVu Sans).
if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] && [ -z "${READERLAB_FONT:-}" ] && [ "$(id -u)" = 0 ] && command -v apt-get > /dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q fonts-dejavu-core > /dev/null \
    || { apt-get update -q > /dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q fonts-dejavu-core > /dev/null; }
fi
# The import structure (no circles inside a crate; docs/architecture.md's crate table is real).
"$python" tools/check_imports.py
# One formatting (rustfmt.toml) and no lint warnings, for the workspace and the Python extension.
cargo fmt --all --check
cargo fmt --manifest-path python/Cargo.toml --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked "$@"
# The binary the integration tests ran; the Python tests use the same one.
export READERLAB_BIN="${CARGO_TARGET_DIR:-$PWD/target}/debug/readerlab"
# The OP2 arm model against the reference kinematics (when the reference is beside the checkout).
if [ -f ../shared/reference/op2/op2_arm_kinematics.json ]; then
  "$python" tools/check_op2_urdf.py
fi
# `readerlab experiment --slurm --submit` on a real one-node Slurm cluster, against a local run
# (installs Debian's slurm-wlm; needs root: elsewhere it is skipped with a note).
if [ "$(id -u)" = 0 ] && command -v apt-get > /dev/null || command -v slurmctld > /dev/null; then
  tools/check_slurm.sh "$READERLAB_BIN"
else
  echo "tools/test.sh: skipping the Slurm check (needs root to install slurm-wlm, or Slurm installed)" >&2
fi
if compgen -G "tests/python/test_*.py" > /dev/null; then
  "$python" -m pytest -q tests/python
fi
# The optional PyTorch step: the real LeRobot opens readerlab's sets and compares every frame,
# LeRobot's DataLoader and a Stable-Baselines3 SAC run (examples/python/) go through it, in a venv
# of their own (tools/torch-env.sh: ./.venv-torch). Installing it took 17 minutes and 8.3 GB here
# (torch with its CUDA libraries), too much for CI's budget, so it runs when asked:
# READERLAB_TORCH=1 tools/test.sh. READERLAB_SKIP_TORCH=1 skips it even then.
if [ "${READERLAB_TORCH:-}" = 1 ] && [ "${READERLAB_SKIP_TORCH:-}" != 1 ]; then
  torch_status=0
  torch_python=$(tools/torch-env.sh) || torch_status=$?
  if [ "$torch_status" = 0 ]; then
    "$torch_python" -m pytest -q tests/python_torch
  elif [ "$torch_status" = 3 ]; then
    echo "tools/test.sh: NOTE: the PyTorch step is SKIPPED: LeRobot and Stable-Baselines3 could not be installed (no network or no disk; tools/torch-env.sh said why above)" >&2
  else
    exit "$torch_status"
  fi
else
  echo "tools/test.sh: skipping the optional PyTorch step (the real LeRobot and Stable-Baselines3, tests/python_torch/; READERLAB_TORCH=1 runs it, about 17 minutes and 8.3 GB to install)" >&2
fi
# What the build left on disk (CI once ran out of space here).
du -sh target python/target 2>/dev/null || true
