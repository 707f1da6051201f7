"""Shared helpers for the Python tests: the repository root and the `readerlab` binary."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def readerlab_bin() -> pathlib.Path:
    """The debug `readerlab` binary (tools/test.sh has just built it with `cargo test`; building
    it here again is a no-op then)."""
    subprocess.run(["cargo", "build", "--locked", "--quiet", "-p", "readerlab"], cwd=ROOT, check=True)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "debug" / "readerlab"
