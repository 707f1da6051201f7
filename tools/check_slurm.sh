#!/usr/bin/env bash
# `readerlab experiment --slurm --submit` for real: start a one-node Slurm cluster
# (tools/slurm-local.sh), submit an experiment's --quick grid as a job array, wait for it, run
# the same grid locally with --jobs 2, and require identical results (metrics.csv without the
# wall-time column, and every checkpoint file but state.json, which records wall time).
# Usage: tools/check_slurm.sh [READERLAB_BINARY] [EXPERIMENT_FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
binary=$(realpath "${1:-target/debug/readerlab}")
experiment=${2:-scenarios/experiments/po_mountain_car_reader_vs_rdpgfd.toml}
tools/slurm-local.sh
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
job=$("$binary" experiment "$experiment" --quick --runs "$work/slurm" --slurm --submit | sed -n 's/^submitted job //p')
[ -n "$job" ] || { echo "check_slurm: no job id from --submit" >&2; exit 1; }
for _ in $(seq 1 600); do
  [ -z "$(squeue -h -j "$job" 2> /dev/null)" ] && break
  sleep 1
done
if [ -n "$(squeue -h -j "$job" 2> /dev/null)" ]; then
  echo "check_slurm: job $job still queued or running after 10 minutes" >&2
  squeue >&2
  exit 1
fi
"$binary" experiment "$experiment" --quick --runs "$work/local" --jobs 2 2> "$work/local.log"
if "$binary" experiment "$experiment" --quick --runs "$work/slurm" --list | grep -v $'\tFinished\t' | grep -q .; then
  echo "check_slurm: not every array task finished:" >&2
  "$binary" experiment "$experiment" --quick --runs "$work/slurm" --list >&2
  cat "$work"/slurm/experiments/*/slurm/*.out >&2 || true
  exit 1
fi
# metrics.csv without its wall_time_s column (found by name: the stability signals follow it).
without_wall_time() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "wall_time_s") w = i }
    { line = ""; sep = ""; for (i = 1; i <= NF; i++) if (i != w) { line = line sep $i; sep = "," }; print line }' "$1"
}
compared=0
while IFS= read -r metrics; do
  run=${metrics#"$work/local/"}
  run=${run%/metrics.csv}
  diff <(without_wall_time "$metrics") <(without_wall_time "$work/slurm/$run/metrics.csv") > /dev/null \
    || { echo "check_slurm: $run: metrics differ between Slurm and local runs" >&2; exit 1; }
  for f in "$work/local/$run"/checkpoint/*; do
    # state.json records wall time; the manifest, the run's id and the checksums of both.
    case "$(basename "$f")" in state.json|manifest.json) continue ;; esac
    cmp -s "$f" "$work/slurm/$run/checkpoint/$(basename "$f")" \
      || { echo "check_slurm: $run: checkpoint/$(basename "$f") differs between Slurm and local runs" >&2; exit 1; }
  done
  compared=$((compared + 1))
done < <(find "$work/local" -name metrics.csv | sort)
[ "$compared" -gt 0 ] || { echo "check_slurm: no runs to compare" >&2; exit 1; }
echo "check_slurm: Slurm job $job ($compared runs) equals the local --jobs 2 run"
