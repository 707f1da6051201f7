#!/usr/bin/env bash
# Environment step rates: readerlab's tasks (release build, one core) beside Gymnasium's
# MountainCarContinuous-v0, measured in the same run, with the ratios the issue targets
# (SequentialTouch against its own target of 5,000 control steps/s).
#   tools/bench_tasks.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-3}
python=$(tools/python-env.sh)
cargo build --release --locked -q -p readerlab
ours=$(taskset -c 0 target/release/readerlab bench tasks --json --seconds "$seconds")
theirs=$(taskset -c 0 "$python" tools/bench_gymnasium.py --seconds "$seconds")
echo "$ours"
echo "$theirs"
"$python" - "$ours" "$theirs" <<'PY'
import json, sys
ours = {j["task"]: j["steps_per_second"] for j in map(json.loads, sys.argv[1].splitlines())}
gym = {j["variant"]: j["steps_per_second"] for j in map(json.loads, sys.argv[2].splitlines())}
ref = gym["gymnasium.make"]
print(f"\nGymnasium MountainCarContinuous-v0 (gymnasium.make): {ref/1e3:.0f} k steps/s; unwrapped {gym['unwrapped']/1e3:.0f} k steps/s")
for task, r in ours.items():
    print(f"{task:<28} {r/1e6:8.2f} M steps/s  = {r/ref:7.1f}x Gymnasium's step rate")
# SequentialTouch runs rapier3d (48 substeps per step); its reference is the issue's target.
touch = ours.get("sequential-touch")
if touch:
    print(f"sequential-touch: {touch:.0f} control steps/s = {touch/5000:.2f}x the 5,000 steps/s target; 50-step episode {50/touch*1e3:.2f} ms (target < 10 ms)")
PY
