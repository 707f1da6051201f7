#!/usr/bin/env bash
# Re-seed python/Cargo.lock from the workspace's Cargo.lock, then let cargo add the extension's
# own dependencies (pyo3, numpy) and drop what it does not use. Run it after a change to the
# workspace's dependencies: the extension then builds with exactly the versions the workspace
# tests (tests/python/test_packaging.py checks that the two lock files agree).
set -euo pipefail
cd "$(dirname "$0")/.."
cp Cargo.lock python/Cargo.lock
cargo metadata --quiet --format-version 1 --manifest-path python/Cargo.toml > /dev/null
echo "python/Cargo.lock updated from Cargo.lock" >&2
