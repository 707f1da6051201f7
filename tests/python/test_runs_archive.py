"""tools/runs_archive.sh: the record of finished experiment runs survives the loss of the run
folders, and a restored record is skipped as finished and reported on exactly as the original."""

import shutil
import subprocess

from conftest import ROOT

TINY = ROOT / "tests" / "fixtures" / "experiments" / "tiny.toml"
ARCHIVE_SCRIPT = ROOT / "tools" / "runs_archive.sh"


def _run(cmd):
    return subprocess.run([str(c) for c in cmd], cwd=ROOT, check=True, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)


def _statuses(readerlab_bin, runs):
    listing = _run([readerlab_bin, "experiment", TINY, "--runs", runs, "--list"]).stdout
    return [line.split("\t")[1] for line in listing.splitlines()]


def test_a_saved_record_restores_as_finished_runs_with_the_same_report(readerlab_bin, tmp_path):
    runs = tmp_path / "runs"
    archive = tmp_path / "archive"
    _run([readerlab_bin, "experiment", TINY, "--jobs", "2", "--runs", runs, "--report", tmp_path / "report"])
    assert _statuses(readerlab_bin, runs) == ["Finished"] * 4

    # An interrupted run is not archived (resuming it would need its whole checkpoint).
    interrupted = runs / "experiments" / "tiny" / "rdpgfd_demos.count_2" / "seed-1"
    state = interrupted / "checkpoint" / "state.json"
    state.write_text(state.read_text().replace('"episode": 4', '"episode": 2'))
    out = _run(["bash", ARCHIVE_SCRIPT, "save", "--bin", readerlab_bin, "--runs", runs, "--archive", archive, TINY]).stdout
    assert "saved 3 finished runs" in out
    assert not (archive / "tiny" / "rdpgfd_demos.count_2" / "seed-1").exists()
    state.write_text(state.read_text().replace('"episode": 2', '"episode": 4'))
    _run(["bash", ARCHIVE_SCRIPT, "save", "--bin", readerlab_bin, "--runs", runs, "--archive", archive, TINY])

    saved = sorted(p.relative_to(archive).as_posix() for p in archive.rglob("*") if p.is_file())
    kept = {"scenario.toml", "metrics.csv", "checkpoint/state.json"}
    assert len(saved) == 4 * len(kept), saved
    assert all(p.split("/", 3)[3] in kept for p in saved), saved
    # Saving again with nothing new copies nothing.
    out = _run(["bash", ARCHIVE_SCRIPT, "save", "--bin", readerlab_bin, "--runs", runs, "--archive", archive, TINY]).stdout
    assert "saved 0 finished runs" in out

    # A fresh machine: no run folders, only the record.
    fresh = tmp_path / "fresh"
    out = _run(["bash", ARCHIVE_SCRIPT, "restore", "--runs", fresh, "--archive", archive]).stdout
    assert "restored 4 runs" in out
    assert _statuses(readerlab_bin, fresh) == ["Finished"] * 4
    # Running the experiment there trains nothing: the metrics stay byte for byte the record's.
    _run([readerlab_bin, "experiment", TINY, "--jobs", "2", "--runs", fresh, "--report", tmp_path / "restored"])
    for metrics in archive.rglob("metrics.csv"):
        rel = metrics.relative_to(archive)
        assert (fresh / "experiments" / rel).read_bytes() == metrics.read_bytes()
        assert (runs / "experiments" / rel).read_bytes() == metrics.read_bytes()
    assert (tmp_path / "restored" / "tiny.md").read_text() == (tmp_path / "report" / "tiny.md").read_text()

    # A restore never replaces a run that has got at least as far; it does replace one that
    # has got less far (the record is the finished run of the same scenario and seed).
    out = _run(["bash", ARCHIVE_SCRIPT, "restore", "--runs", fresh, "--archive", archive]).stdout
    assert "restored 0 runs" in out
    shutil.rmtree(fresh / "experiments" / "tiny" / "reader_demos.count_2" / "seed-0")
    out = _run(["bash", ARCHIVE_SCRIPT, "restore", "--runs", fresh, "--archive", archive]).stdout
    assert "restored 1 runs" in out
