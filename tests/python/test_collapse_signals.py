"""tools/collapse_signals.py: finds the collapse of a run (an evaluation at >= 90% followed by one
at <= 10%), averages the signals over the windows its tables name, and draws the run and the
aligned figure with --plot; a run that never collapses is left out."""

import csv
import subprocess
import sys

from conftest import ROOT

TOOL = ROOT / "tools" / "collapse_signals.py"
COLUMNS = ["episode", "eval_success", "critic_loss", "policy_loss", "mean_abs_td", "mean_rho_experience",
           "mean_rho_demonstration", "policy_grad_norm", "value_grad_norm", "demo_priority", "experience_priority"]


def _write_run(folder, evals, td):
    """A run of 40 episodes: evaluations every 5 from `evals`, TD error `td(episode)`, the rest constant."""
    folder.mkdir(parents=True)
    with open(folder / "metrics.csv", "w", newline="") as f:
        # Lines end as readerlab writes them (csv's default is "\r\n").
        out = csv.writer(f, lineterminator="\n")
        out.writerow(COLUMNS)
        for e in range(1, 41):
            ev = evals.get(e, "")
            out.writerow([e, ev, 1.0, 0.1, td(e), 0.5, 0.4, 2.0, 10.0, 3.0, 1.0])


def test_a_collapse_is_found_averaged_and_drawn(tmp_path):
    record = tmp_path / "runs"
    # Learned at 20 (90%), collapsed at 30 (0%); the TD error is 1 before 26 and 4 from 26 on.
    _write_run(record / "collapsing" / "seed-0", {5: 0.0, 10: 0.0, 15: 0.5, 20: 0.9, 25: 1.0, 30: 0.0, 35: 0.2},
               lambda e: 1.0 if e < 26 else 4.0)
    # 90% and never below 20%: no collapse.
    _write_run(record / "steady" / "seed-0", {5: 0.0, 10: 0.9, 15: 0.2, 20: 1.0}, lambda e: 1.0)
    plots = tmp_path / "plots"
    out = subprocess.run([sys.executable, TOOL, "--plot", plots, record], capture_output=True, text=True, check=True,
                         cwd=tmp_path).stdout
    assert out.startswith("1 runs with a collapse"), out
    row = next(line for line in out.splitlines() if "collapsing/seed-0" in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1:3] == ["20", "30"], row
    # mean_abs_td (the third signal) over the windows of 5: learning (10, 15], learned (15, 20],
    # collapsing (25, 30].
    assert cells[3 + 2] == "1/1/4", row
    assert "| mean_abs_td | 1 of 1 | 4.00 |" in out, out
    assert not any("steady" in line for line in out.splitlines()), out
    drawn = sorted(p.name for p in plots.iterdir())
    assert len(drawn) == 2 and "aligned.png" in drawn, drawn
    for name in drawn:
        assert (plots / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_collapse_says_so(tmp_path):
    _write_run(tmp_path / "runs" / "steady" / "seed-0", {5: 0.9, 10: 1.0}, lambda e: 1.0)
    out = subprocess.run([sys.executable, TOOL, tmp_path / "runs"], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "no collapses"
