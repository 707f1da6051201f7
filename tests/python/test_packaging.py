"""The Python package's build files agree with the cargo workspace."""

import tomllib

import readerlab
from conftest import ROOT


def _versions(lock):
    packages = tomllib.loads(lock.read_text())["package"]
    out = {}
    for p in packages:
        out.setdefault(p["name"], set()).add(p["version"])
    return out


def test_python_lock_file_pins_the_workspace_versions():
    """python/ has its own Cargo.lock (it is outside the workspace); every crate both use must be
    at the same version, so the extension runs the code the workspace tests. tools/python-lock.sh
    re-seeds it."""
    workspace = _versions(ROOT / "Cargo.lock")
    python = _versions(ROOT / "python" / "Cargo.lock")
    differ = {name: (sorted(workspace[name]), sorted(v)) for name, v in python.items() if name in workspace and not v <= workspace[name]}
    assert differ == {}, f"run tools/python-lock.sh: {differ}"
    assert "pyo3" in python and "readerlab-tasks" in python


def test_package_version_is_the_workspace_version():
    workspace = tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]["version"]
    package = tomllib.loads((ROOT / "python" / "Cargo.toml").read_text())["package"]["version"]
    assert readerlab.__version__ == package == workspace


def test_the_extension_is_not_a_workspace_member():
    """`cargo test --workspace` must not build the extension (its tests would link libpython)."""
    workspace = tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]
    assert "python" in workspace["exclude"]
    assert "workspace" in tomllib.loads((ROOT / "python" / "Cargo.toml").read_text())
