"""The optional PyTorch tests (tools/test.sh with READERLAB_TORCH=1, in ./.venv-torch): the real
LeRobot and Stable-Baselines3 against readerlab. Shared helpers: the root, the binary, sets."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
# Local sets only: LeRobot falls back to the Hub when a file is missing, and this makes that fail
# at once instead of waiting on the network (docs/notes/lerobot-v3.0-format.md, section 6).
os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="session")
def readerlab_bin() -> pathlib.Path:
    """The debug binary tools/test.sh names in READERLAB_BIN, otherwise built here."""
    given = os.environ.get("READERLAB_BIN")
    if given and pathlib.Path(given).is_file():
        return pathlib.Path(given).resolve()
    subprocess.run(["cargo", "build", "--locked", "--quiet", "-p", "readerlab"], cwd=ROOT, check=True)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "debug" / "readerlab"


def record(readerlab_bin, scenario, out, episodes, seed, source="scripted", sets=()):
    cmd = [str(readerlab_bin), "demos", "record", "--scenario", scenario, "--source", source,
           "--episodes", str(episodes), "--out", str(out), "--seed", str(seed)]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    return out
