#!/usr/bin/env bash
# One READER learning step at the paper's sizes: readerlab (release) beside the PyTorch reference
# (../shared/bench/torch_reference.py), in the same session, single-threaded, then readerlab on
# two threads. Needs torch in the Python that TORCH_PYTHON names (default: python3).
#   tools/bench_learner.sh [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-20}
torch_python=${TORCH_PYTHON:-python3}
reference=${TORCH_REFERENCE:-../shared/bench/torch_reference.py}
cargo build --release --locked -q -p readerlab
for size in "200 1 1" "50 24 6"; do
  set -- $size
  echo "== T=$1 obs=$2 act=$3"
  taskset -c 0 target/release/readerlab bench learner --t "$1" --obs "$2" --act "$3" --threads 1 --steps "$steps"
  taskset -c 0 "$torch_python" "$reference" --T "$1" --obs "$2" --act "$3" --threads 1 --steps "$steps"
  target/release/readerlab bench learner --t "$1" --obs "$2" --act "$3" --threads 2 --steps "$steps"
  "$torch_python" "$reference" --T "$1" --obs "$2" --act "$3" --threads 2 --steps "$steps"
done
