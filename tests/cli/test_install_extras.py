"""Installation tells the truth: without the OpenSim extra, every command works or names the extra."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

GAIT = "opensim_gait10dof18musc"


@pytest.fixture(scope="module")
def without_opensim(tmp_path_factory) -> dict:
    """An environment in which ``import opensim`` fails as it does when the extra is not installed."""
    d = tmp_path_factory.mktemp("no_opensim")
    (d / "opensim.py").write_text("raise ImportError(\"No module named 'opensim'\")\n")
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(d), os.environ.get("PYTHONPATH", "")])}


def run(env: dict, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "articular.cli.main", *map(str, args)], capture_output=True,
                          text=True, timeout=300, env=env)


def test_gait_names_the_extra(without_opensim, shared_data, tmp_path):
    g = shared_data / GAIT
    p = run(without_opensim, "gait", g / "subject01.osim", g / "subject01_walk.trc", g / "subject01_walk_grf.mot",
            "--grf-setup", g / "subject01_walk_grf.xml", "--out", tmp_path / "out")
    assert p.returncode == 2, p.stderr
    assert 'pip install "articular[opensim]"' in p.stderr and "Traceback" not in p.stderr


def test_the_other_commands_need_no_opensim(without_opensim, tmp_path):
    p = run(without_opensim, "example", "--frames", "3", "--out", tmp_path / "ex")
    assert p.returncode == 0, p.stderr
    p = run(without_opensim, "indent", Path(__file__).parents[2] / "docs" / "indent_example.toml", "--json")
    assert p.returncode == 0, p.stderr
    p = subprocess.run([sys.executable, "-c", "import articular.contact, articular.fe, articular.studies, "
                        "articular.multibody, articular.pipelines.knee_variability"], capture_output=True, text=True,
                       timeout=120, env=without_opensim)
    assert p.returncode == 0, p.stderr
