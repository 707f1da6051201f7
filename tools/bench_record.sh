#!/usr/bin/env bash
# What recording costs a training run: wall time of `readerlab train` with
# `--record FILE --record-every 10` against the same run without, and the size of the file.
#
#   tools/bench_record.sh [SCENARIO] [EPISODES] [PAIRS]
#
# Runs PAIRS pairs (default 3) of the same run (same scenario and seed, so the same work),
# alternating which of the two goes first, each pinned to one core with --threads 1, and prints
# every wall and CPU (user + system, all threads) time, the medians of the per-pair ratios
# (recorded / plain) and the recording's size per episode. On a machine shared with other work
# the wall times swing by tens of percent between identical runs; the CPU times do not, and they
# include the recorder's own threads, so they bound what recording adds. The default is POMountainCar with the paper's learner for 30 episodes (20 of them
# learning, 160 learning steps each). Release build.
set -euo pipefail
cd "$(dirname "$0")/.."
scenario=${1:-scenarios/po_mountain_car.toml}
episodes=${2:-30}
pairs=${3:-3}
cargo build --release --locked -p readerlab >&2
bin=target/release/readerlab
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
pin=()
if command -v taskset > /dev/null; then pin=(taskset -c "$(( $(nproc) - 1 ))"); fi

# One run; prints its wall and CPU seconds.
run() {
  local dir=$1; shift
  /usr/bin/time -f "%e %U %S" -o "$dir.time" "${pin[@]}" "$bin" train "$scenario" --seed 1 --demos 1 --out "$dir" --quiet --threads 1 --set "train.episodes=$episodes" "$@" > /dev/null 2>&1
  awk '{print $1, $2 + $3}' "$dir.time"
}

ratios=()
cpu_ratios=()
for i in $(seq "$pairs"); do
  if (( i % 2 )); then
    read -r plain plain_cpu < <(run "$work/plain-$i")
    read -r recorded recorded_cpu < <(run "$work/rec-$i" --record "$work/rec-$i.rrd" --record-every 10)
  else
    read -r recorded recorded_cpu < <(run "$work/rec-$i" --record "$work/rec-$i.rrd" --record-every 10)
    read -r plain plain_cpu < <(run "$work/plain-$i")
  fi
  # Recording must not change the run: every column but the wall time agrees.
  if ! cmp -s <(cut -d, -f1-18 "$work/plain-$i/metrics.csv") <(cut -d, -f1-18 "$work/rec-$i/metrics.csv"); then
    echo "pair $i: the recorded run's metrics.csv differs from the plain run's" >&2
    exit 1
  fi
  ratio=$(awk -v a="$recorded" -v b="$plain" 'BEGIN {print a / b}')
  ratios+=("$ratio")
  cpu_ratio=$(awk -v a="$recorded_cpu" -v b="$plain_cpu" 'BEGIN {print a / b}')
  cpu_ratios+=("$cpu_ratio")
  size=$(stat -c %s "$work/rec-$i.rrd")
  printf 'pair %d: wall plain %.2f s, recorded %.2f s, ratio %.4f; CPU plain %.2f s, recorded %.2f s, ratio %.4f; file %d bytes (%.1f kB per episode)\n' "$i" "$plain" "$recorded" "$ratio" "$plain_cpu" "$recorded_cpu" "$cpu_ratio" "$size" "$(awk -v s="$size" -v e="$episodes" 'BEGIN {print s / e / 1000}')"
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
m=$(median "${ratios[@]}")
c=$(median "${cpu_ratios[@]}")
printf 'median ratio recorded/plain over %d pairs: wall %.4f (%+.1f%%), CPU %.4f (%+.1f%%)\n' "$pairs" "$m" "$(awk -v m="$m" 'BEGIN {print (m - 1) * 100}')" "$c" "$(awk -v m="$c" 'BEGIN {print (m - 1) * 100}')"
