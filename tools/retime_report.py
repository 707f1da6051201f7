#!/usr/bin/env python3
"""Compare re-timed runs (tools/retime_sample.sh) with the record and project the set's run time.

    $(tools/python-env.sh) tools/retime_report.py SCRATCH [--record docs/results/runs] [--seeds 5]

For every run folder NAME in SCRATCH (NAME = the record's path with '/' as '__'): whether its
metrics.csv equals the record's in every column but wall_time_s (the run is bit for bit the
recorded one, so the time is that of the same work), its wall time against the record's, and the
set's projected run time: the set trains SEEDS seeds of each kind of run sampled, so the
projection is SEEDS x the sample's summed wall time, halved for two runs side by side
(--jobs 2 on two cores). Prints markdown.

Needs the project's Python environment (tools/python-env.sh): metrics.csv files are read and
checked by `readerlab.read_metrics`, the code the trainer writes them with.
"""

import argparse
import os
import sys

import numpy as np

try:
    import readerlab
except ImportError:
    sys.exit("retime_report: needs the readerlab Python package: run it with the project's venv, "
             "`$(tools/python-env.sh) tools/retime_report.py SCRATCH`")

WALL, EPISODE = "wall_time_s", "episode"
_unknown = sorted({WALL, EPISODE} - {c["name"] for c in readerlab.metrics_columns()})
if _unknown:
    sys.exit(f"retime_report: readerlab's metrics.csv has no column {', '.join(_unknown)} (see readerlab.metrics_columns())")


def read_metrics(path):
    """Column name -> values (NaN for an empty cell), checked: a damaged file is an error."""
    try:
        metrics = readerlab.read_metrics(path)
    except (ValueError, OSError) as e:
        raise SystemExit(f"retime_report: {e}")
    if WALL not in metrics or not len(metrics[WALL]):
        raise SystemExit(f"retime_report: {path} has no rows or no {WALL} column")
    return metrics


def compare(new, old):
    """'identical', or where the two runs first differ (wall time aside): the first episode, and
    there the first column in file order. Values are compared bit for bit, as the text they were
    written as (every cell is Rust's shortest round-trip form of its f64)."""
    episodes = len(old[WALL])
    if len(new[WALL]) != episodes:
        return f"{len(new[WALL])} episodes against the record's {episodes}"
    first = None
    for key, values in old.items():
        if key == WALL:
            continue
        if key not in new:
            at = 0
        else:
            differ = np.flatnonzero(new[key].view(np.uint64) != values.view(np.uint64))
            if not differ.size:
                continue
            at = int(differ[0])
        if first is None or at < first[0]:
            first = (at, key)
    if first is None:
        return "identical"
    at, key = first
    episode = int(old[EPISODE][at]) if EPISODE in old else at + 1
    return f"differs at episode {episode} ({key})"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scratch")
    parser.add_argument("--record", default="docs/results/runs")
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    names = sorted(n for n in os.listdir(args.scratch) if os.path.isfile(os.path.join(args.scratch, n, "metrics.csv")))
    if not names:
        raise SystemExit(f"retime_report: no run folders with a metrics.csv in {args.scratch}")
    print("| run (file / setting / seed) | episodes | wall time now (s) | in the record (s) | now / record | metrics against the record |")
    print("|---|---|---|---|---|---|")
    total_new = total_old = 0.0
    paired = 0
    for name in names:
        new_metrics = read_metrics(os.path.join(args.scratch, name, "metrics.csv"))
        new_wall = float(new_metrics[WALL][-1])
        total_new += new_wall
        record = os.path.join(args.record, *name.split("__"))
        label = " / ".join(name.split("__"))
        if os.path.isfile(os.path.join(record, "metrics.csv")):
            old_metrics = read_metrics(os.path.join(record, "metrics.csv"))
            old_wall = float(old_metrics[WALL][-1])
            total_old += old_wall
            paired += 1
            verdict = compare(new_metrics, old_metrics)
            print(f"| {label} | {len(new_metrics[WALL])} | {new_wall:.0f} | {old_wall:.0f} | {new_wall / old_wall:.2f} | {verdict} |")
        else:
            print(f"| {label} | {len(new_metrics[WALL])} | {new_wall:.0f} | not kept | | no record |")
    projected = args.seeds * total_new
    print()
    print(f"Sample: {len(names)} runs, {total_new:.0f} s summed ({paired} with a record: "
          f"{total_old:.0f} s there). Set projected from it: {args.seeds} x {total_new:.0f} = {projected:.0f} s "
          f"= {projected / 3600:.1f} core-hours, {projected / 7200:.1f} h with two runs side by side.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
