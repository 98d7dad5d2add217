"""Shared fixtures: the repository's examples and the `lamina` command."""

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def cli():
    """The `lamina` command built from this repository (LAMINA_BIN, else target/release/lamina)."""
    exe = os.environ.get("LAMINA_BIN") or str(ROOT / "target" / "release" / "lamina")
    if not os.path.exists(exe):
        subprocess.run(["cargo", "build", "--release", "--bin", "lamina"], cwd=ROOT, check=True)
    return exe


@pytest.fixture
def b1_small(root):
    """B1 (examples/b1.toml) on 8 x 8 elements over 0.05 s, no files."""
    import lamina

    sc = lamina.Scenario.load(str(root / "examples" / "b1.toml"))
    sc["plate.elements"] = [8, 8]
    sc["analysis.t_end"] = 0.05
    sc["output.vtk"] = False
    sc["output.plots"] = False
    return sc
