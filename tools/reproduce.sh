#!/usr/bin/env bash
# Re-run the paper's experiments (scenarios/experiments/*.toml) and write their figures and
# reports into docs/results/ (docs/results-quick/ with --quick), with an index recording the
# machine, the commit and the wall time. Finished runs are skipped and interrupted ones resume,
# so the script can be stopped and started again.
# Usage: tools/reproduce.sh [--quick] [--jobs N] [EXPERIMENT_FILE ...]
set -euo pipefail
cd "$(dirname "$0")/.."
quick=() jobs=2 files=()
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=(--quick); shift ;;
    --jobs) jobs=$2; shift 2 ;;
    *) files+=("$1"); shift ;;
  esac
done
[ ${#files[@]} -gt 0 ] || files=(scenarios/experiments/*.toml)
out=docs/results${quick:+-quick}
mkdir -p "$out"
cargo build --release --locked -q
start=$(date +%s)
index="$out/README.md.partial"
{
  echo "# Results${quick:+ (--quick smoke test)}"
  echo
  echo "Produced by \`tools/reproduce.sh ${quick[*]:-} --jobs $jobs\` on $(nproc) cores ($(uname -m), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | xargs || echo unknown CPU)), commit $(git rev-parse --short HEAD 2> /dev/null || echo unknown), $(date -u +%Y-%m-%d)."
  echo
  echo "| experiment | report | wall time (s) |"
  echo "|---|---|---|"
} > "$index"
for f in "${files[@]}"; do
  name=$(sed -n 's/^name = "\(.*\)"/\1/p' "$f" | head -1)
  t0=$(date +%s)
  target/release/readerlab experiment "$f" "${quick[@]}" --jobs "$jobs" --report "$out"
  echo "| \`$f\` | [$name]($name.md) | $(( $(date +%s) - t0 )) |" >> "$index"
done
echo >> "$index"
echo "Total wall time: $(( $(date +%s) - start )) s." >> "$index"
mv "$index" "$out/README.md"
echo "wrote $out/README.md"
