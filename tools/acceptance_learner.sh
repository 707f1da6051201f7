#!/usr/bin/env bash
# The learner's acceptance runs (README "Results"): POMountainCar with 1 and 0 scripted
# demonstrations and SequentialReach with 64 and 0, three seeds each, two runs at a time, into
# runs/acceptance/; then a summary of each. About 2 hours on 2 cores.
#   tools/acceptance_learner.sh [JOBS]
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${1:-2}
cargo build --release --locked -q -p readerlab
out=runs/acceptance
mkdir -p "$out"
list=$(mktemp)
for seed in 0 1 2; do
  echo "mc1-s$seed scenarios/po_mountain_car.toml $seed 1" >> "$list"
  echo "reach64-s$seed scenarios/sequential_reach.toml $seed 64" >> "$list"
  echo "reach0-s$seed scenarios/sequential_reach.toml $seed 0" >> "$list"
  echo "mc0-s$seed scenarios/po_mountain_car.toml $seed 0" >> "$list"
done
run_one() {
  name=$1 scenario=$2 seed=$3 demos=$4
  if [ -f "$out/$name/checkpoint/state.json" ]; then
    target/release/readerlab train --resume "$out/$name" --quiet --threads 1 > "$out/$name.log" 2>&1
  else
    target/release/readerlab train "$scenario" --seed "$seed" --demos "$demos" --out "$out/$name" --quiet --threads 1 > "$out/$name.log" 2>&1
  fi
}
export -f run_one
export out
xargs -P "$jobs" -L 1 bash -c 'run_one "$@"' _ < "$list"
rm -f "$list"
"$(tools/python-env.sh)" tools/summarize_runs.py "$out"/mc1-s* "$out"/mc0-s* "$out"/reach64-s* "$out"/reach0-s* --window 50
