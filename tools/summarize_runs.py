"""Summarize readerlab run folders: when evaluation first reached a success level, final
figures, and success per window of episodes (a text learning curve).

    python3 tools/summarize_runs.py RUN_DIR [RUN_DIR ...] [--window 50] [--level 0.9] [--stages 0.5,2.5]

--stages R1,R2,...: also the share of training episodes per window whose return reached each
threshold: for SequentialTouch `0.5,2.5` (first ball, first two balls; the rewards are 0.5, 2.0,
1000.0), which shows the progress that success alone hides while runs learn the first balls.

Standard library only. Reads each run's metrics.csv and the seed line of its scenario.toml.
"""
import argparse
import csv
import os


def load(run):
    with open(os.path.join(run, "metrics.csv")) as f:
        rows = list(csv.DictReader(f))
    with open(os.path.join(run, "scenario.toml")) as f:
        header = f.readline().strip()
    return rows, header


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--window", type=int, default=50)
    p.add_argument("--level", type=float, default=0.9)
    p.add_argument("--stages", type=lambda t: [float(x) for x in t.split(",")], default=[])
    a = p.parse_args()
    for run in a.runs:
        rows, header = load(run)
        evals = [(int(r["episode"]), float(r["eval_success"])) for r in rows if r["eval_success"]]
        first = next((e for e, s in evals if s >= a.level), None)
        last_evals = [s for _, s in evals[-5:]]
        windows = []
        for start in range(0, len(rows), a.window):
            chunk = rows[start:start + a.window]
            rate = sum(int(r["success"]) for r in chunk) / len(chunk)
            ev = [float(r["eval_success"]) for r in chunk if r["eval_success"]]
            stages = "".join(f" return>={t:g} {sum(float(r['return']) >= t for r in chunk) / len(chunk):4.0%}" for t in a.stages)
            windows.append(f"{start + 1}-{start + len(chunk)}: train {rate:4.0%}" + (f" eval {sum(ev) / len(ev):4.0%}" if ev else "") + stages)
        returns = [float(r["return"]) for r in rows]
        print(f"{run}  ({header.lstrip('# ')})")
        print(f"  episodes {len(rows)}, wall {float(rows[-1]['wall_time_s']):.0f} s; first eval success >= {a.level:.0%}: "
              f"{'episode ' + str(first) if first else 'never'}; mean of last {len(last_evals)} evals {sum(last_evals) / max(1, len(last_evals)):.0%}; "
              f"max training return {max(returns):.1f}; training successes {sum(int(r['success']) for r in rows)}")
        print("  " + "; ".join(windows))


if __name__ == "__main__":
    main()
