"""Summarize readerlab run folders: when evaluation first reached a success level, final
figures, and success per window of episodes (a text learning curve).

    $(tools/python-env.sh) tools/summarize_runs.py RUN_DIR [RUN_DIR ...] [--window 50] [--level 0.9] [--stages 0.5,2.5]

--stages R1,R2,...: also the share of training episodes per window whose return reached each
threshold: for SequentialTouch `0.5,2.5` (first ball, first two balls; the rewards are 0.5, 2.0,
1000.0), which shows the progress that success alone hides while runs learn the first balls.

Needs the project's Python environment (tools/python-env.sh, as above): metrics.csv is read and checked by `readerlab.read_metrics`,
the code the trainer writes it with, so a cut or damaged file is an error naming it rather than a
wrong summary. Also reads the seed line of each run's scenario.toml.
"""
import argparse
import math
import os
import sys

import numpy as np

try:
    import readerlab
except ImportError:
    sys.exit("summarize_runs.py: needs the readerlab Python package: run it with the project's venv, "
             "`$(tools/python-env.sh) tools/summarize_runs.py RUN...`")

# The columns the summary reads, checked against readerlab's table of metrics.csv columns.
EPISODE, EVAL_SUCCESS, SUCCESS, RETURN, WALL = "episode", "eval_success", "success", "return", "wall_time_s"
NEEDED = [EPISODE, EVAL_SUCCESS, SUCCESS, RETURN, WALL]
_unknown = sorted(set(NEEDED) - {c["name"] for c in readerlab.metrics_columns()})
if _unknown:
    sys.exit(f"summarize_runs.py: readerlab's metrics.csv has no column {', '.join(_unknown)} (see readerlab.metrics_columns())")


def load(run):
    path = os.path.join(run, "metrics.csv")
    try:
        metrics = readerlab.read_metrics(path)
    except (ValueError, OSError) as e:
        sys.exit(f"summarize_runs.py: {e}")
    missing = [n for n in NEEDED if n not in metrics]
    if missing:
        sys.exit(f"summarize_runs.py: {path}: no column {', '.join(missing)}")
    with open(os.path.join(run, "scenario.toml")) as f:
        header = f.readline().strip()
    return metrics, header


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--window", type=int, default=50)
    p.add_argument("--level", type=float, default=0.9)
    p.add_argument("--stages", type=lambda t: [float(x) for x in t.split(",")], default=[])
    a = p.parse_args()
    for run in a.runs:
        m, header = load(run)
        n = len(m[EPISODE])
        print(f"{run}  ({header.lstrip('# ')})")
        if n == 0:
            print("  no episodes yet")
            continue
        evals = [(int(e), float(s)) for e, s in zip(m[EPISODE], m[EVAL_SUCCESS]) if not math.isnan(s)]
        first = next((e for e, s in evals if s >= a.level), None)
        last_evals = [s for _, s in evals[-5:]]
        windows = []
        for start in range(0, n, a.window):
            chunk = slice(start, start + a.window)
            length = len(m[EPISODE][chunk])
            rate = m[SUCCESS][chunk].sum() / length
            ev = m[EVAL_SUCCESS][chunk]
            ev = ev[~np.isnan(ev)]
            stages = "".join(f" return>={t:g} {(m[RETURN][chunk] >= t).sum() / length:4.0%}" for t in a.stages)
            windows.append(f"{start + 1}-{start + length}: train {rate:4.0%}" + (f" eval {ev.sum() / len(ev):4.0%}" if len(ev) else "") + stages)
        print(f"  episodes {n}, wall {m[WALL][-1]:.0f} s; first eval success >= {a.level:.0%}: "
              f"{'episode ' + str(first) if first else 'never'}; mean of last {len(last_evals)} evals {sum(last_evals) / max(1, len(last_evals)):.0%}; "
              f"max training return {m[RETURN].max():.1f}; training successes {int(m[SUCCESS].sum())}")
        print("  " + "; ".join(windows))


if __name__ == "__main__":
    main()
