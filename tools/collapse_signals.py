#!/usr/bin/env python3
"""What the logged learning signals do around each collapse (issue: stability).

A collapse is an evaluation success of at least 90% followed, later in the run, by one of at
most 10% (the rule the experiment reports flag). For every recorded run with one, this prints the
mean of each learning signal of metrics.csv over three windows of W episodes: before the first
evaluation at >= 90% ("learning"), the W episodes ending at the peak ("learned"), and the W
episodes ending at the collapsed evaluation ("collapsing"); then, over all collapses, how often a
signal was higher while collapsing than while learned, and the median ratio.

  tools/collapse_signals.py [--window W] [RUN_DIR_OR_RECORD ...]   (default: docs/results/runs)

Runs that are copies (reused-from.txt) are counted once.
"""
import argparse
import csv
import os
import statistics
import sys

SIGNALS = ["critic_loss", "policy_loss", "mean_abs_td", "mean_rho_experience", "mean_rho_demonstration",
           "policy_grad_norm", "value_grad_norm", "demo_priority", "experience_priority",
           # Logged since 2026-12-22 (runs before have none): "–" and "0 of 0" where absent.
           "demo_share", "mean_abs_mu", "mu_saturation", "q_minus_return"]


def runs_under(paths):
    for root in paths:
        for dirpath, _, files in os.walk(root):
            if "metrics.csv" in files and "reused-from.txt" not in files:
                yield dirpath


def number(text):
    try:
        v = float(text)
    except (TypeError, ValueError):
        return None
    return v if v == v else None


def collapse(rows):
    """(peak episode, collapsed episode) of the run's first collapse, or None."""
    peak = None
    for r in rows:
        s = number(r.get("eval_success"))
        if s is None:
            continue
        if peak is None and s >= 0.9:
            peak = int(r["episode"])
        elif peak is not None and s <= 0.1:
            return peak, int(r["episode"])
    return None


def window_mean(rows, signal, end, width):
    values = [number(r.get(signal)) for r in rows if end - width < int(r["episode"]) <= end]
    values = [v for v in values if v is not None]
    return statistics.fmean(values) if values else None


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="*", default=["docs/results/runs"])
    parser.add_argument("--window", type=int, default=5)
    args = parser.parse_args()
    w = args.window
    found = []
    for run in sorted(runs_under(args.paths)):
        rows = list(csv.DictReader(open(os.path.join(run, "metrics.csv"))))
        c = collapse(rows)
        if c:
            found.append((run, rows, c))
    if not found:
        print("no collapses")
        return 0
    higher = {s: 0 for s in SIGNALS}
    counted = {s: 0 for s in SIGNALS}
    ratios = {s: [] for s in SIGNALS}
    print(f"{len(found)} runs with a collapse (windows of {w} episodes: learning = before the peak's window, learned = ending at the peak, collapsing = ending at the collapse)\n")
    print("| run | peak | collapse | " + " | ".join(SIGNALS) + " |")
    print("|---|---|---|" + "---|" * len(SIGNALS))
    for run, rows, (peak, low) in found:
        cells = []
        for s in SIGNALS:
            a, b, c = (window_mean(rows, s, peak - w, w), window_mean(rows, s, peak, w), window_mean(rows, s, low, w))
            cells.append("/".join("–" if v is None else f"{v:.3g}" for v in (a, b, c)))
            if b is not None and c is not None:
                counted[s] += 1
                higher[s] += c > b
                if b != 0:
                    ratios[s].append(c / b)
        print(f"| {os.path.relpath(run)} | {peak} | {low} | " + " | ".join(cells) + " |")
    print("\n| signal | collapsing > learned | median collapsing / learned |")
    print("|---|---|---|")
    for s in SIGNALS:
        med = f"{statistics.median(ratios[s]):.2f}" if ratios[s] else "–"
        print(f"| {s} | {higher[s]} of {counted[s]} | {med} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
