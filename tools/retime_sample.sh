#!/usr/bin/env bash
# Re-time the experiment set on this machine: train one run of every kind the set trains (a list
# file, one run per line), N at a time, each pinned to its own core, into a scratch folder; then
# tools/retime_report.py compares every run with the record (docs/results/runs/, metrics bit for
# bit) and projects the set's run time from the sample.
#   tools/retime_sample.sh [--jobs N] [--out DIR] [--record DIR] LIST
# (READERLAB_BIN: a readerlab binary to use instead of building the release one.)
# LIST lines: NAME SCENARIO SEED [--set KEY=VALUE ...]; NAME is FILE__SETTING__seed-S, the
# record's path with '/' as '__' (docs/results/retime/sample.txt is the set's list).
# The machine should be otherwise idle: the point is each run's own wall time.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=2 out=/tmp/readerlab-retime record=docs/results/runs
while [ $# -gt 1 ]; do
  case "$1" in
    --jobs) jobs=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --record) record=$2; shift 2 ;;
    *) echo "retime_sample.sh: unknown option $1 (expected --jobs N, --out DIR, --record DIR, then LIST)" >&2; exit 2 ;;
  esac
done
list=${1:?usage: tools/retime_sample.sh [--jobs N] [--out DIR] LIST}
[ -f "$list" ] || { echo "retime_sample.sh: no list file $list" >&2; exit 2; }
if [ -n "${READERLAB_BIN:-}" ]; then
  bin=$READERLAB_BIN
else
  cargo build --release --locked -q -p readerlab
  bin=$PWD/target/release/readerlab
fi
mkdir -p "$out"
# Worker w takes lines w, w + jobs, w + 2·jobs, ... of the list (in order, so put the long runs
# first and alternate kinds between the workers).
worker() {
  local w=$1 i=0 name scenario seed extra
  while read -r name scenario seed extra; do
    [ -n "$name" ] || continue
    if [ $((i % jobs)) -eq "$w" ]; then
      rm -rf "$out/$name"
      # shellcheck disable=SC2086 # extra holds --set options, one word each
      taskset -c "$((w % $(nproc)))" "$bin" train "$scenario" --seed "$seed" --threads 1 --quiet --out "$out/$name" $extra > "$out/$name.log" 2>&1 \
        || { echo "retime_sample.sh: $name failed, see $out/$name.log" >&2; return 1; }
      echo "$name done"
    fi
    i=$((i + 1))
  done < <(grep -v '^[[:space:]]*#' "$list" | grep .)
}
pids=()
for w in $(seq 0 $((jobs - 1))); do worker "$w" & pids+=($!); done
status=0
for p in "${pids[@]}"; do wait "$p" || status=1; done
# The report reads metrics.csv through the readerlab package, so it runs with the venv's python.
"${READERLAB_PYTHON:-$(tools/python-env.sh)}" tools/retime_report.py "$out" --record "$record"
exit $status
