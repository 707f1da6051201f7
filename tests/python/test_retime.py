"""tools/retime_sample.sh + tools/retime_report.py: a recorded run trained again from its resolved
scenario and seed is bit for bit the recorded one (so its wall time is the time of the same work),
and the report says so, or says where a run departs from the record."""

import os
import subprocess
import sys

from conftest import ROOT

TINY = ROOT / "tests" / "fixtures" / "experiments" / "tiny.toml"


def _run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], cwd=ROOT, check=True, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, **kw)


def test_a_retimed_run_matches_its_record_and_a_changed_one_is_caught(readerlab_bin, tmp_path):
    runs = tmp_path / "runs"
    _run([readerlab_bin, "experiment", TINY, "--jobs", "2", "--runs", runs, "--report", tmp_path / "report"])
    record = runs / "experiments"
    run = record / "tiny" / "rdpgfd_demos.count_2" / "seed-1"
    name = "tiny__rdpgfd_demos.count_2__seed-1"
    changed = "tiny__reader_demos.count_2__seed-0"
    base = record / "tiny" / "reader_demos.count_2" / "seed-0" / "scenario.toml"
    sample = tmp_path / "sample.txt"
    sample.write_text(
        "# comment lines and blank lines are skipped\n\n"
        f"{name} {run / 'scenario.toml'} 1\n"
        # Another learning rate: the same name, but not the recorded run any more.
        f"{changed} {base} 0 --set learner.value_learning_rate=0.01\n"
    )
    out = tmp_path / "retime"
    # The report reads metrics.csv through the readerlab package: this test's python has it.
    env = {**os.environ, "READERLAB_BIN": str(readerlab_bin), "READERLAB_PYTHON": sys.executable}
    report = _run(["bash", ROOT / "tools" / "retime_sample.sh", "--jobs", "2", "--out", out, "--record", record, sample],
                  env=env).stdout
    rows = {line.split(" | ")[0].lstrip("| "): line for line in report.splitlines() if line.startswith("| tiny")}
    assert rows["tiny / rdpgfd_demos.count_2 / seed-1"].endswith("| identical |"), report
    assert "differs at episode" in rows["tiny / reader_demos.count_2 / seed-0"], report
    assert "Sample: 2 runs" in report and "5 x " in report, report


def test_compare_is_bit_for_bit_but_for_wall_time():
    import importlib.util

    import numpy as np

    spec = importlib.util.spec_from_file_location("retime_report", ROOT / "tools" / "retime_report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)

    def run(**columns):
        base = {"episode": [1.0, 2.0, 3.0], "critic_loss": [np.nan, 0.5, 0.25], "wall_time_s": [1.0, 2.0, 3.0]}
        return {k: np.asarray(v, dtype=np.float64) for k, v in {**base, **columns}.items()}

    assert report.compare(run(wall_time_s=[9.0, 9.5, 10.0]), run()) == "identical"
    assert report.compare(run(critic_loss=[np.nan, 0.5, 0.3]), run()) == "differs at episode 3 (critic_loss)"
    # The first episode that differs, whichever column it is in; -0 is not 0 (the text differs).
    assert report.compare(run(critic_loss=[np.nan, 0.5, 0.3], length=[7.0, -0.0, 1.0]), run(length=[7.0, 0.0, 1.0])) == "differs at episode 2 (length)"
    new = run()
    del new["critic_loss"]
    assert report.compare(new, run()) == "differs at episode 1 (critic_loss)"
    assert report.compare(run(episode=[1.0, 2.0], critic_loss=[1.0, 2.0], wall_time_s=[1.0, 2.0]), run()) == "2 episodes against the record's 3"
