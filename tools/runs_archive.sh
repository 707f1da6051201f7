#!/usr/bin/env bash
# The record of finished experiment runs, kept in the repository so that the experiment set can
# be run a few files at a time on machines that do not keep their run folders, and so that every
# committed figure comes with the per-episode data it was drawn from.
#
#   tools/runs_archive.sh save    [--runs DIR] [--archive DIR] [--bin BIN] [--quick] EXPERIMENT_FILE...
#   tools/runs_archive.sh restore [--runs DIR] [--archive DIR] [--parked DIR]
#   tools/runs_archive.sh park    [--runs DIR] [--parked DIR] [--bin BIN] [--quick] EXPERIMENT_FILE...
#
# save: every *finished* run of the files (per `readerlab experiment FILE --list`) is copied from
#   <runs>/experiments/<name>/<setting>/seed-<s>/ to <archive>/<name>/<setting>/seed-<s>/, keeping
#   what describes it (scenario.toml with its version and seed header, metrics.csv,
#   pretraining.csv, reused-from.txt or extended-from.txt, checkpoint/state.json) and leaving out the networks and the
#   replay buffer, which are large and which a finished run no longer needs. Interrupted runs are
#   not archived: resuming one needs its whole checkpoint.
# park: every *interrupted* run of the files is copied whole (its checkpoint with the networks,
#   optimisers and replay buffer) to <parked>/<name>/<setting>/seed-<s>/, so that a run cut off by
#   the end of a session resumes on another machine instead of starting again. Park runs that
#   are not running (stop them first: a checkpoint being written is not copied consistently).
#   `save` removes a run's parked copy once the run is finished and archived.
# restore: each archived run is copied back into <runs>/experiments/ unless a run there has
#   got at least as far, so that `readerlab experiment` skips it (and copies it for an identical
#   run of another file) and `--report-only` summarises it. A restored run can be reported on,
#   not resumed or evaluated: its networks are not kept. Each parked run is then copied back the
#   same way (whole, so `readerlab experiment FILE --run IDX` resumes it).
# Defaults: --runs runs, --archive docs/results/runs, --parked docs/results/parked,
# --bin target/release/readerlab.
set -euo pipefail
cd "$(dirname "$0")/.."
usage() { echo "usage: tools/runs_archive.sh save|restore|park [--runs DIR] [--archive DIR] [--parked DIR] [--bin BIN] [--quick] [EXPERIMENT_FILE ...]" >&2; exit 2; }
[ $# -gt 0 ] || usage
action=$1; shift
runs=runs archive=docs/results/runs parked=docs/results/parked bin=target/release/readerlab quick=() files=()
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs=$2; shift 2 ;;
    --archive) archive=$2; shift 2 ;;
    --parked) parked=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --quick) quick=(--quick); shift ;;
    -*) usage ;;
    *) files+=("$1"); shift ;;
  esac
done

# The episode a run folder's checkpoint records (0 without one).
episode_of() {
  local state
  for state in "$1/checkpoint/state.json" "$1/checkpoint.old/state.json"; do
    if [ -f "$state" ]; then
      sed -n 's/^ *"episode": *\([0-9]*\).*/\1/p' "$state" | head -1
      return
    fi
  done
  echo 0
}

# Copy the parts of run folder $1 that describe it into $2, through $2.partial and a rename, so
# that an interrupted copy leaves nothing that looks like a run.
copy_record() {
  local from=$1 to=$2 name
  rm -rf "$to.partial"
  mkdir -p "$to.partial/checkpoint"
  for name in scenario.toml metrics.csv pretraining.csv reused-from.txt extended-from.txt; do
    if [ -f "$from/$name" ]; then cp "$from/$name" "$to.partial/$name"; fi
  done
  if [ -f "$from/checkpoint/state.json" ]; then
    cp "$from/checkpoint/state.json" "$to.partial/checkpoint/state.json"
  else
    cp "$from/checkpoint.old/state.json" "$to.partial/checkpoint/state.json"
  fi
  rm -rf "$to"
  mv "$to.partial" "$to"
}

# Copy run folder $1 whole into $2, through $2.partial and a rename.
copy_whole() {
  local from=$1 to=$2
  rm -rf "$to.partial"
  mkdir -p "$(dirname "$to")"
  cp -R "$from" "$to.partial"
  rm -rf "$to"
  mv "$to.partial" "$to"
}

# The runs of experiment files ${files[@]} in state $1 ("Finished", "Interrupted"), as lines of
# "<run folder>\t<folder relative to the archive>".
runs_in_state() {
  local f state dir rel
  for f in "${files[@]}"; do
    while IFS=$'\t' read -r _ state _ _ dir; do
      case "$state" in "$1"*) ;; *) continue ;; esac
      rel=${dir#"$runs/experiments/"}
      [ "$rel" != "$dir" ] || { echo "tools/runs_archive.sh: $dir is not under $runs/experiments" >&2; exit 1; }
      printf '%s\t%s\n' "$dir" "$rel"
    done < <("$bin" experiment "$f" "${quick[@]}" --runs "$runs" --list)
  done
}

# Copy every run kept under $1 into $runs/experiments with $2 (copy_record or copy_whole),
# unless the run there has got at least as far; prints how many it copied.
restore_from() {
  local source=$1 copy=$2 state from to count=0
  if [ -d "$source" ]; then
    while read -r state; do
      from=${state%/checkpoint/state.json}
      to="$runs/experiments/${from#"$source/"}"
      if [ "$(episode_of "$to")" -ge "$(episode_of "$from")" ]; then continue; fi
      mkdir -p "$(dirname "$to")"
      "$copy" "$from" "$to"
      count=$((count + 1))
    done < <(find "$source" -path '*/checkpoint/state.json' -not -path '*.partial/*' | sort)
  fi
  echo "$count"
}

need_bin() {
  [ ${#files[@]} -gt 0 ] || usage
  [ -x "$bin" ] || { echo "tools/runs_archive.sh: no readerlab binary at $bin (cargo build --release, or --bin)" >&2; exit 1; }
}

case "$action" in
  save)
    need_bin
    saved=0 unparked=0
    list=$(runs_in_state Finished)
    while IFS=$'\t' read -r dir rel; do
      [ -n "$dir" ] || continue
      dest="$archive/$rel"
      if [ -d "$parked/$rel" ]; then rm -rf "$parked/$rel"; unparked=$((unparked + 1)); fi
      # Unchanged since the last save: the same metrics, nothing to copy.
      if [ -f "$dest/metrics.csv" ] && cmp -s "$dir/metrics.csv" "$dest/metrics.csv" && cmp -s "$dir/scenario.toml" "$dest/scenario.toml"; then
        continue
      fi
      copy_record "$dir" "$dest"
      saved=$((saved + 1))
    done <<< "$list"
    echo "tools/runs_archive.sh: saved $saved finished runs into $archive (removed $unparked parked copies)"
    ;;
  park)
    need_bin
    count=0
    list=$(runs_in_state Interrupted)
    while IFS=$'\t' read -r dir rel; do
      [ -n "$dir" ] || continue
      copy_whole "$dir" "$parked/$rel"
      echo "tools/runs_archive.sh: parked $dir at episode $(episode_of "$dir")"
      count=$((count + 1))
    done <<< "$list"
    echo "tools/runs_archive.sh: parked $count interrupted runs in $parked"
    ;;
  restore)
    [ ${#files[@]} -eq 0 ] || usage
    restored=$(restore_from "$archive" copy_record)
    unparked=$(restore_from "$parked" copy_whole)
    echo "tools/runs_archive.sh: restored $restored runs from $archive and $unparked parked runs from $parked into $runs/experiments"
    ;;
  *) usage ;;
esac
