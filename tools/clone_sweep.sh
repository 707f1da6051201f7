#!/usr/bin/env bash
# How well a policy cloned from a task's scripted demonstrations does on its own, as the
# demonstrations' action noise (`demos.noise`) and count vary: for every (count, noise, seed) the
# policy is pre-trained by behaviour cloning alone (`learner.pretrain_epochs`, no RL: the run has
# one training episode, before learning would start) and its mean action is evaluated on 100
# episodes. Prints one line per run: count, noise, seed, successes in 100, and for SequentialReach
# how many episodes ended at each stage (targets reached 0..3).
#
#   tools/clone_sweep.sh [--bin BIN] [--scenario FILE] [--epochs N] [--counts "64 16"]
#                        [--noises "0.0 0.1 0.2 0.3 0.5"] [--seeds "0 1 2"]
#
# docs/results/NOTES.md ("Clean and noisy demonstrations") quotes its output for
# scenarios/sequential_reach.toml and scenarios/sequential_touch.toml. About 15 s per reach run.
set -euo pipefail
cd "$(dirname "$0")/.."

bin=target/release/readerlab
scenario=scenarios/sequential_reach.toml
epochs=1000
counts="64 16"
noises="0.0 0.1 0.2 0.3 0.5"
seeds="0 1 2"
while [ $# -gt 0 ]; do
    case "$1" in
        --bin) bin=$2; shift 2 ;;
        --scenario) scenario=$2; shift 2 ;;
        --epochs) epochs=$2; shift 2 ;;
        --counts) counts=$2; shift 2 ;;
        --noises) noises=$2; shift 2 ;;
        --seeds) seeds=$2; shift 2 ;;
        *) echo "clone_sweep.sh: unknown argument $1 (see the comment at the top of tools/clone_sweep.sh)" >&2; exit 2 ;;
    esac
done
[ -x "$bin" ] || { echo "clone_sweep.sh: no readerlab binary at $bin: run \`cargo build --release\` or pass --bin" >&2; exit 2; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "count noise seed successes stages(0 1 2 3)"
for count in $counts; do
    for noise in $noises; do
        for seed in $seeds; do
            run="$work/clone-$count-$noise-$seed"
            "$bin" train "$scenario" --seed "$seed" --demos "$count" --quiet --out "$run" \
                --set demos.noise="$noise" --set learner.pretrain_epochs="$epochs" \
                --set train.episodes=1 --set train.eval_every=0 > "$run.log" 2>&1 || { cat "$run.log" >&2; echo "clone_sweep.sh: training failed (count $count, noise $noise, seed $seed)" >&2; exit 1; }
            "$bin" eval "$run" --episodes 100 --seed 7 | python3 -c '
import json, sys
stages = [0, 0, 0, 0]
successes = 0
for line in sys.stdin:
    row = json.loads(line)
    if row.get("summary"):
        continue
    successes += bool(row["success"])
    if "stage" in row:
        stages[min(int(row["stage"]), 3)] += 1
print(successes, *stages)
' | sed "s/^/$count $noise $seed /"
            rm -rf "$run"
        done
    done
done
