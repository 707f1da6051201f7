#!/usr/bin/env python3
"""Compare re-timed runs (tools/retime_sample.sh) with the record and project the set's run time.

    python3 tools/retime_report.py SCRATCH [--record docs/results/runs] [--seeds 5]

For every run folder NAME in SCRATCH (NAME = the record's path with '/' as '__'): whether its
metrics.csv equals the record's in every column but wall_time_s (the run is bit for bit the
recorded one, so the time is that of the same work), its wall time against the record's, and the
set's projected run time: the set trains SEEDS seeds of each kind of run sampled, so the
projection is SEEDS x the sample's summed wall time, halved for two runs side by side
(--jobs 2 on two cores). Prints markdown.
"""

import argparse
import csv
import os
import sys

WALL = "wall_time_s"


def read_metrics(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or WALL not in rows[0]:
        raise SystemExit(f"retime_report: {path} has no rows or no {WALL} column")
    return rows


def compare(new_rows, old_rows):
    """'identical', or where the two runs first differ (wall time aside)."""
    if len(new_rows) != len(old_rows):
        return f"{len(new_rows)} episodes against the record's {len(old_rows)}"
    for new, old in zip(new_rows, old_rows):
        for key in old:
            if key != WALL and new.get(key) != old[key]:
                return f"differs at episode {old['episode']} ({key})"
    return "identical"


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
        new_rows = read_metrics(os.path.join(args.scratch, name, "metrics.csv"))
        new_wall = float(new_rows[-1][WALL])
        total_new += new_wall
        record = os.path.join(args.record, *name.split("__"))
        label = " / ".join(name.split("__"))
        if os.path.isfile(os.path.join(record, "metrics.csv")):
            old_rows = read_metrics(os.path.join(record, "metrics.csv"))
            old_wall = float(old_rows[-1][WALL])
            total_old += old_wall
            paired += 1
            verdict = compare(new_rows, old_rows)
            print(f"| {label} | {len(new_rows)} | {new_wall:.0f} | {old_wall:.0f} | {new_wall / old_wall:.2f} | {verdict} |")
        else:
            print(f"| {label} | {len(new_rows)} | {new_wall:.0f} | not kept | | no record |")
    projected = args.seeds * total_new
    print()
    print(f"Sample: {len(names)} runs, {total_new:.0f} s summed ({paired} with a record: "
          f"{total_old:.0f} s there). Set projected from it: {args.seeds} x {total_new:.0f} = {projected:.0f} s "
          f"= {projected / 3600:.1f} core-hours, {projected / 7200:.1f} h with two runs side by side.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
