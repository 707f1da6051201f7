"""Shared helpers for the Python tests: the repository root and the `readerlab` binary."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def readerlab_bin() -> pathlib.Path:
    """The debug `readerlab` binary: the one `cargo test` has just built when tools/test.sh names
    it in READERLAB_BIN (building `-p readerlab` again would not be a no-op: without the
    workspace's test features cargo resolves other features and rebuilds much of the tree),
    otherwise built here."""
    given = os.environ.get("READERLAB_BIN")
    if given and pathlib.Path(given).is_file():
        return pathlib.Path(given).resolve()
    subprocess.run(["cargo", "build", "--locked", "--quiet", "-p", "readerlab"], cwd=ROOT, check=True)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "debug" / "readerlab"
