"""The built-in example (what the README's first command runs): outputs and physics."""

import csv
import json

import numpy as np
import pytest

from articular.examples.hip_gait import run_hip_gait
from articular.examples.hip_walking import walking_cycle


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("hip")
    return out, run_hip_gait(out, n_frames=21, n_rings=30)


def test_files_written(run):
    out, summary = run
    for key in ("timeseries_csv", "acetabular_vtp", "femoral_vtp", "pressure_png", "thickness_png", "curves_png"):
        path = out / summary["files"][key].split("/")[-1]
        assert path.is_file() and path.stat().st_size > 1000, key
    assert json.loads((out / "summary.json").read_text())["frames"] == 21


def test_equilibrium_at_every_frame(run):
    out, _ = run
    rows = list(csv.DictReader((out / "hip_gait_timeseries.csv").open()))
    load = np.array([[float(r[f"load_{a}_N"]) for a in "xyz"] for r in rows])
    force = np.array([float(r["contact_force_N"]) for r in rows])
    residual = np.array([float(r["residual_N"]) for r in rows])
    # the acetabular map's resultant balances the applied load at every frame
    np.testing.assert_allclose(force, np.linalg.norm(load, axis=1), rtol=2e-3)
    assert np.all(residual <= 2e-3 * np.linalg.norm(load, axis=1) + 1e-6)


def test_physiological_ranges(run):
    _, s = run
    assert 2.2 < s["peak_load_BW"] < 2.6
    # healthy hip cartilage under walking loads: peak pressure of a few MPa
    assert 1.0 < s["peak_pressure_MPa"] < 10.0
    assert 300.0 < s["contact_area_at_peak_mm2"] < 2800.0


def test_walking_cycle_shape():
    c = walking_cycle(101)
    bw = c["load_BW"]
    assert np.argmax(bw[:35]) in range(10, 20) and np.argmax(bw[35:60]) + 35 in range(45, 55)
    assert bw[70:90].max() < 0.4  # swing
    d = c["load_N"] / np.linalg.norm(c["load_N"], axis=1, keepdims=True)
    assert np.all(d[:, 1] > 0.9) and np.all(d[:, 2] < 0)  # superior and medial, on the femur
