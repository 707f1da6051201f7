#!/usr/bin/env python3
"""What the logged learning signals do around each collapse (issue: stability).

A collapse is an evaluation success of at least 90% followed, later in the run, by one of at
most 10% (the rule the experiment reports flag). For every recorded run with one, this prints the
mean of each learning signal of metrics.csv over three windows of W episodes: before the first
evaluation at >= 90% ("learning"), the W episodes ending at the peak ("learned"), and the W
episodes ending at the collapsed evaluation ("collapsing"); then, over all collapses, how often a
signal was higher while collapsing than while learned, and the median ratio.

With --plot DIR it also draws the signals around each collapse (DIR/<run>.png: evaluation
success and the signals from 25 episodes before the peak to 15 after the collapse, the peak and
the collapse marked) and all collapses aligned at the collapsed evaluation (DIR/aligned.png: each
signal divided by its mean over the run's "learned" window, the median over runs and the
interquartile band), so the tables' windows can be seen in context.

  $(tools/python-env.sh) tools/collapse_signals.py [--window W] [--plot DIR] [RUN_DIR_OR_RECORD ...]   (default: docs/results/runs)

Runs that are copies (reused-from.txt) are counted once. Needs the project's Python environment
(tools/python-env.sh): metrics.csv is read and checked by `readerlab.read_metrics`, the code the
trainer writes it with, so a damaged file is an error naming it, not a silently shorter run.
"""
import argparse
import os
import statistics
import sys

import numpy as np

try:
    import readerlab
except ImportError:
    sys.exit("collapse_signals.py: needs the readerlab Python package: run it with the project's venv, "
             "`$(tools/python-env.sh) tools/collapse_signals.py`")

SIGNALS = ["critic_loss", "policy_loss", "mean_abs_td", "mean_rho_experience", "mean_rho_demonstration",
           "policy_grad_norm", "value_grad_norm", "demo_priority", "experience_priority",
           # Logged since 2026-12-22 (runs before have none): "–" and "0 of 0" where absent.
           "demo_share", "mean_abs_mu", "mu_saturation", "q_minus_return"]
EPISODE, EVAL_SUCCESS = "episode", "eval_success"
_unknown = [s for s in SIGNALS + [EPISODE, EVAL_SUCCESS] if s not in {c["name"] for c in readerlab.metrics_columns()}]
if _unknown:
    sys.exit(f"collapse_signals.py: readerlab's metrics.csv has no column {', '.join(_unknown)} (see readerlab.metrics_columns())")


def runs_under(paths):
    for root in paths:
        for dirpath, _, files in os.walk(root):
            if "metrics.csv" in files and "reused-from.txt" not in files:
                yield dirpath


def load(run):
    """The run's metrics.csv: column name -> values, NaN for an empty cell (readerlab.read_metrics)."""
    path = os.path.join(run, "metrics.csv")
    try:
        rows = readerlab.read_metrics(path)
    except (ValueError, OSError) as e:
        sys.exit(f"collapse_signals.py: {e}")
    if EPISODE not in rows:
        sys.exit(f"collapse_signals.py: {path}: no column {EPISODE}")
    return rows


def collapse(rows):
    """(peak episode, collapsed episode) of the run's first collapse, or None."""
    peak = None
    for e, s in zip(rows[EPISODE], rows.get(EVAL_SUCCESS, ())):
        if np.isnan(s):
            continue
        if peak is None and s >= 0.9:
            peak = int(e)
        elif peak is not None and s <= 0.1:
            return peak, int(e)
    return None


def window_mean(rows, signal, end, width):
    if signal not in rows:
        return None
    episodes = rows[EPISODE]
    values = rows[signal][(end - width < episodes) & (episodes <= end)]
    values = values[~np.isnan(values)]
    return statistics.fmean(values.tolist()) if values.size else None


# The per-run figure's panels: which signals share an axis, and whether it is logarithmic.
PANELS = [("TD error, critic loss", ["mean_abs_td", "critic_loss"], True),
          ("gradient norms", ["value_grad_norm", "policy_grad_norm"], True),
          ("replay priority", ["demo_priority", "experience_priority"], False),
          ("importance ratio (mean truncated)", ["mean_rho_experience", "mean_rho_demonstration"], False),
          ("policy mean, batch share", ["mean_abs_mu", "mu_saturation", "demo_share"], False),
          ("Q - replayed return", ["q_minus_return"], False)]
BEFORE, AFTER = 25, 15   # episodes shown before the peak and after the collapse
ALIGNED = range(-30, 11)  # episodes relative to the collapse in the aligned figure


def figure_name(run):
    """experiment__setting__seed-N.png for a run of the record (its last three folders)."""
    return "__".join(os.path.normpath(run).split(os.sep)[-3:]) + ".png"


def series(rows, signal, first, last):
    if signal not in rows:
        return []
    return [(int(e), float(v)) for e, v in zip(rows[EPISODE], rows[signal]) if first <= e <= last and not np.isnan(v)]


def plot_run(plt, run, rows, peak, low, path):
    first, last = peak - BEFORE, low + AFTER
    panels = [p for p in PANELS if any(series(rows, s, first, last) for s in p[1])]
    fig, axes = plt.subplots(len(panels) + 1, 1, figsize=(7, 1.6 * (len(panels) + 1)), sharex=True)
    evals = series(rows, EVAL_SUCCESS, first, last)
    axes[0].plot([e for e, _ in evals], [100 * v for _, v in evals], "o-", ms=3, color="black")
    axes[0].set_ylabel("eval success %", fontsize=8)
    axes[0].set_ylim(-5, 105)
    axes[0].set_title(os.path.relpath(run), fontsize=8)
    for ax, (title, signals, log) in zip(axes[1:], panels):
        for s in signals:
            pts = series(rows, s, first, last)
            if pts:
                ax.plot([e for e, _ in pts], [v for _, v in pts], label=s, lw=1)
        if log:
            ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_ylabel(title, fontsize=7)
        ax.legend(fontsize=6, loc="upper left")
    for ax in axes:
        ax.axvline(peak, color="green", lw=0.8, ls="--")
        ax.axvline(low, color="red", lw=0.8, ls="--")
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("episode (green: first evaluation at >= 90%, red: the collapsed one)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_aligned(plt, found, w, path):
    signals = [s for s in SIGNALS if any(window_mean(rows, s, peak, w) for _, rows, (peak, _) in found)]
    cols = 3
    fig, axes = plt.subplots((len(signals) + cols - 1) // cols, cols, figsize=(10, 2.2 * ((len(signals) + cols - 1) // cols)),
                             sharex=True, squeeze=False)
    for ax, s in zip(axes.flat, signals):
        per_offset = {k: [] for k in ALIGNED}
        runs = 0
        for _, rows, (peak, low) in found:
            base = window_mean(rows, s, peak, w)
            if not base:
                continue
            runs += 1
            for e, v in series(rows, s, low + ALIGNED.start, low + ALIGNED.stop - 1):
                per_offset[e - low].append(v / base)
        xs = [k for k in ALIGNED if per_offset[k]]
        if xs:
            q = [statistics.quantiles(per_offset[k], n=4) if len(per_offset[k]) > 1 else [per_offset[k][0]] * 3 for k in xs]
            ax.fill_between(xs, [a for a, _, _ in q], [c for _, _, c in q], alpha=0.3)
            ax.plot(xs, [b for _, b, _ in q], lw=1.2)
        ax.axhline(1, color="grey", lw=0.6)
        ax.axvline(0, color="red", lw=0.8, ls="--")
        ax.set_title(f"{s} ({runs} runs)", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(signals):]:
        ax.axis("off")
    fig.suptitle("each signal / its mean over the learned window; median and quartiles over runs; "
                 "x: episodes from the collapsed evaluation", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot(found, w, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(out, exist_ok=True)
    for run, rows, (peak, low) in found:
        plot_run(plt, run, rows, peak, low, os.path.join(out, figure_name(run)))
    plot_aligned(plt, found, w, os.path.join(out, "aligned.png"))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="*", default=["docs/results/runs"])
    parser.add_argument("--window", type=int, default=5)
    parser.add_argument("--plot", metavar="DIR", help="also draw each collapse and all of them aligned (PNG, needs matplotlib)")
    args = parser.parse_args()
    w = args.window
    found = []
    for run in sorted(runs_under(args.paths)):
        rows = load(run)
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
    if args.plot:
        plot(found, w, args.plot)
        print(f"\nfigures: {len(found)} runs and aligned.png in {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
