#!/usr/bin/env bash
# The whole test suite, from a fresh machine with Rust, gcc and Python 3: installs the Python
# tools the tests use into ./.venv (tools/python-env.sh), then runs every Rust test and every
# Python test. Extra arguments go to `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
python=$(tools/python-env.sh)
export READERLAB_PYTHON="$python"
cargo test --workspace --locked "$@"
# The OP2 arm model against the reference kinematics (when the reference is beside the checkout).
if [ -f ../shared/reference/op2/op2_arm_kinematics.json ]; then
  "$python" tools/check_op2_urdf.py
fi
if compgen -G "tests/python/test_*.py" > /dev/null; then
  "$python" -m pytest -q tests/python
fi
