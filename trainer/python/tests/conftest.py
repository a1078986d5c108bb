"""Shared fixtures: the repository's paths and the `insideout` command the package is compared against."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
GOLDEN_BLOB = REPO / "estimator" / "tests" / "fixtures" / "golden-v1.blob"
# The main job's network behind a 1.5 ms input low-pass: the blob every estimate path is checked on
# (tests/tests/every_path.rs).
EVERY_PATH_BLOB = REPO / "tests" / "fixtures" / "every-path.blob"


def _find_cli():
    given = os.environ.get("INSIDEOUT_BIN")
    if given:
        path = pathlib.Path(given)
        if not path.is_file():
            raise RuntimeError(f"INSIDEOUT_BIN={given} is no file: build it with `cargo build --release -p insideout`")
        return path
    for profile in ("release", "debug"):
        path = REPO / "target" / profile / "insideout"
        if path.is_file():
            return path
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs the `insideout` command (INSIDEOUT_BIN, or the workspace's target/ build) and returns its stdout."""
    path = _find_cli()
    if path is None:
        pytest.skip("no `insideout` binary: run `cargo build --release -p insideout` or set INSIDEOUT_BIN")

    def run(*args):
        done = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True)
        if done.returncode != 0:
            raise AssertionError(f"insideout {' '.join(map(str, args))} failed:\n{done.stderr}")
        return done.stdout

    return run


def read_csv_columns(path):
    """A CSV written by the simulator as {name: float64 array}, parsed exactly (shortest round-trip floats)."""
    with open(path) as f:
        names = f.readline().strip().split(",")
        rows = [[float(v) for v in line.split(",")] for line in f if line.strip()]
    values = np.array(rows, dtype=np.float64)
    return {name: values[:, i].copy() for i, name in enumerate(names)}
