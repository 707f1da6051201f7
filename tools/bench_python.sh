#!/usr/bin/env bash
# readerlab's Python environments against the Rust step and Gymnasium's MountainCarContinuous-v0,
# all measured in this one run on the same core (release builds).
#   tools/bench_python.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-2}
python=$(tools/python-env.sh)
cargo build --release --locked -q -p readerlab
rust=$(taskset -c 0 target/release/readerlab bench tasks --json --seconds "$seconds")
echo "$rust"
taskset -c 0 "$python" tools/bench_python.py --seconds "$seconds" --rust "$rust"
