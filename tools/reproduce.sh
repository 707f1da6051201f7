#!/usr/bin/env bash
# Re-run the paper's experiments (scenarios/experiments/*.toml) and write their figures and
# reports into docs/results/ (docs/results-quick/ with --quick), with an index recording the
# machine, the commit and the run times (and docs/results/NOTES.md, the hand-written reading of
# them, appended). Finished runs are skipped and interrupted ones resume,
# so the script can be stopped and started again. The record of every finished run (its metrics,
# not its networks) is kept in docs/results/runs/ (tools/runs_archive.sh) and restored into runs/
# first, so the set can be carried on from a fresh clone, a few files at a time.
# Usage: tools/reproduce.sh [--quick] [--jobs N] [--index-only] [EXPERIMENT_FILE ...]
# (--index-only: run nothing, only rewrite the index from the reports already in docs/results.)
set -euo pipefail
cd "$(dirname "$0")/.."
quick=() jobs=2 files=() index_only=
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=(--quick); shift ;;
    --jobs) jobs=$2; shift 2 ;;
    --index-only) index_only=1; shift ;;
    *) files+=("$1"); shift ;;
  esac
done
[ ${#files[@]} -gt 0 ] || files=(scenarios/experiments/*.toml)
out=docs/results${quick:+-quick}
mkdir -p "$out"
cargo build --release --locked -q
start=$(date +%s)
tools/runs_archive.sh restore --archive "$out/runs"
if [ -z "$index_only" ]; then
  for f in "${files[@]}"; do
    # Saved even when the experiment stops half-way (Ctrl-C, a failed run): what finished is kept.
    status=0
    target/release/readerlab experiment "$f" "${quick[@]}" --jobs "$jobs" --report "$out" || status=$?
    tools/runs_archive.sh save "${quick[@]}" --archive "$out/runs" "$f"
    [ "$status" -eq 0 ] || exit "$status"
  done
fi

# The index covers every experiment file with a report in $out, not only this invocation's, so
# that the set can be run a few files at a time: runs finished (from --list) and the run time
# summed over its runs (the last wall_time_s of each run's metrics.csv).
index="$out/README.md.partial"
{
  echo "# Results${quick:+ (--quick smoke test)}"
  echo
  if [ -n "$index_only" ]; then
    ran="it ran nothing (\`--index-only\`)"
  else
    ran="it ran $(printf '\`%s\` ' "${files[@]}")with \`--jobs $jobs${quick:+ --quick}\` in $(( $(date +%s) - start )) s"
  fi
  echo "Index written by \`tools/reproduce.sh\` on $(nproc) cores ($(uname -m), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | xargs || echo unknown CPU)), commit $(git rev-parse --short HEAD 2> /dev/null || echo unknown), $(date -u +%Y-%m-%d); $ran. Run times are each run's own wall time, on cores shared with other runs and builds."
  echo
  echo "| experiment | report | runs finished | run time summed over the runs trained (s) |"
  echo "|---|---|---|---|"
} > "$index"
for f in scenarios/experiments/*.toml scenarios/experiments/extended/*.toml scenarios/experiments/calibration/*.toml scenarios/experiments/wide/*.toml; do
  [ -f "$f" ] || continue
  name=$(sed -n 's/^name = "\(.*\)"/\1/p' "$f" | head -1)
  [ -f "$out/$name.md" ] || continue
  list=$(target/release/readerlab experiment "$f" "${quick[@]}" --list)
  total=$(printf '%s\n' "$list" | grep -c .)
  finished=$(printf '%s\n' "$list" | grep -c $'\tFinished\t' || true)
  # Runs copied from another experiment's (reused-from.txt) cost nothing here: not summed; nor
  # are interrupted runs (one in progress would count its time so far). An extended run
  # (extended-from.txt) counts its whole time, the episodes of the run it started from included.
  copied=0 seconds=0
  while read -r dir; do
    if [ -f "$dir/reused-from.txt" ]; then
      copied=$((copied + 1))
    elif [ -f "$dir/metrics.csv" ]; then
      # wall_time_s by name: runs since 2026-12-22 have the stability signals after it.
      seconds=$(awk -F, -v s="$seconds" 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "wall_time_s") w = i; next }
        { last = $w } END { printf "%.0f", s + last }' "$dir/metrics.csv")
    fi
  done < <(printf '%s\n' "$list" | grep $'\tFinished\t' | cut -f5)
  # Reports older than the record (docs/results/runs) were made from runs that were not kept:
  # the report's own "runs finished" column says what it was made from.
  # Its run time: the report's wall time per run times its runs (copied runs included).
  reported=$(awk -F'|' '{ for (i = 1; i <= NF; i++) gsub(/^ +| +$/, "", $i) }
    $3 ~ /^[0-9]+\/[0-9]+$/ { split($3, k, "/"); a += k[1]; b += k[2]; if (k[1] > 0) t += k[1] * $(NF - 1) }
    END { if (b) printf "%d/%d %.0f", a, b, t }' "$out/$name.md")
  if [ "$finished" -eq 0 ] && [ -n "$reported" ]; then
    echo "| \`$f\` | [$name]($name.md) | ${reported% *} in the report; its runs were not kept | about ${reported#* } (from the report) |" >> "$index"
  else
    echo "| \`$f\` | [$name]($name.md) | $finished/$total$([ "$copied" -gt 0 ] && echo " ($copied copied)" || true) | $seconds |" >> "$index"
  fi
done
if [ -f "$out/NOTES.md" ]; then
  { echo; cat "$out/NOTES.md"; } >> "$index"
fi
mv "$index" "$out/README.md"
echo "wrote $out/README.md"
