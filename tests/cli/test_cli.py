"""The CLI end to end, in a subprocess, as users run it."""

import json
import subprocess
import sys

import numpy as np
import pytest

from articular.geometry.primitives import plane_grid, spherical_cap
from articular.geometry.transforms import rotation_matrix, translation

CLI = [sys.executable, "-m", "articular.cli.main"]


def run(*args, check=True):
    p = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=300)
    if check and p.returncode != 0:
        raise AssertionError(f"exit {p.returncode}\nstdout:{p.stdout}\nstderr:{p.stderr}")
    return p


@pytest.mark.parametrize("cmd", [[], ["example"], ["contact"]])
def test_help(cmd):
    p = run(*cmd, "--help")
    assert "Usage" in p.stdout


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    ball = spherical_cap(20.0, 25.0, 40).transformed(translation([0, 0, 20.0]) @ rotation_matrix([1, 0, 0], np.pi))
    ball.to_trimesh().export(d / "ball.stl")
    plane_grid(30.0, 60).to_trimesh().export(d / "plane.ply")
    return d


def test_contact_solve_json(files, tmp_path):
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2", "--load-a", "0,0,-300",
            "--free", "z", "--out", tmp_path / "out", "--json")
    r = json.loads(p.stdout)
    np.testing.assert_allclose(r["force_N"], [0, 0, -300], atol=0.3)
    for key in ("contact_area_mm2", "contact_area_percent", "peak_pressure_MPa", "peak_location_mm", "mean_pressure_MPa",
                "mean_pressure_arithmetic_MPa", "center_of_pressure_mm", "max_depth_mm", "pose", "iterations", "residual_N"):
        assert key in r, key
    assert np.array(r["pose"]).shape == (4, 4)
    for f in ("vtp_a", "vtp_b", "metrics_csv", "summary_json", "pressure_png"):
        assert (tmp_path / "out" / r["files"][f].split("/")[-1]).is_file()


def test_contact_translate_json_and_regions(files):
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2", "--translate-a", "0,0,-0.3",
            "--region-plane", "0,0,0,1,0,0", "--json")
    r = json.loads(p.stdout)
    assert r["force_N"][2] < 0 and r["max_depth_mm"] == pytest.approx(0.3, abs=0.01)
    left, right = r["regions"]["negative_side"], r["regions"]["positive_side"]
    assert left["force_N"][2] == pytest.approx(right["force_N"][2], rel=0.05)


def test_contact_errors_are_messages_not_tracebacks(files):
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--load-a", "0,0,-300", check=False)
    assert p.returncode == 2 and "--thickness-b" in p.stderr and "Traceback" not in p.stderr
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2", "--translate-a", "0,0,5", check=False)
    assert p.returncode == 2 and "do not touch" in p.stderr
    p = run("contact", files / "ball.stl", files / "plane.ply", "--units", "m", "--rigid-a", "--thickness-b", "2", check=False)
    assert p.returncode == 2 and "looks like millimetres" in p.stderr


def test_example_json(tmp_path):
    p = run("example", "--out", tmp_path / "hip", "--frames", "5", "--json")
    r = json.loads(p.stdout)
    assert r["frames"] == 5 and r["peak_pressure_MPa"] > 0
    assert (tmp_path / "hip" / "pressure_peak_frame.png").is_file()
