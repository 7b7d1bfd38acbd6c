"""The whole gait pipeline on the real OpenSim walking trial, from the command line."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="module")
def gait_run(shared_data, tmp_path_factory):
    d = shared_data / "opensim_gait10dof18musc"
    out = tmp_path_factory.mktemp("gait")
    cmd = [sys.executable, "-m", "articular.cli.main", "gait", str(d / "subject01.osim"), str(d / "subject01_walk.trc"),
           str(d / "subject01_walk_grf.mot"), "--grf-setup", str(d / "subject01_walk_grf.xml"),
           "--ik-setup", str(d / "walk_Setup_IK.xml"), "--maps-at", "20,80", "--out", str(out), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out


def test_summary_keys_and_stance_timing(gait_run):
    summary, out = gait_run
    for key in ("body_weight_N", "stance_s", "peak_jrf_BW", "peak_jrf_time_s", "peak_contact_force_N", "peak_pressure_MPa",
                "peak_pressure_time_s", "contact_area_at_peak_mm2", "frames", "wall_s", "files"):
        assert key in summary
    # Right heel strike and toe off from the force plate (600 Hz): within one sample.
    assert summary["stance_s"][0] == pytest.approx(0.6182, abs=1 / 600)
    assert summary["stance_s"][1] == pytest.approx(1.4087, abs=1 / 600)
    assert summary["body_weight_N"] == pytest.approx(72.6 * 9.80665, rel=1e-3)
    assert summary["frames"] == 101
    assert 2.0 < summary["peak_jrf_BW"] < 4.0  # walking hip JRF, volume-weighted SO
    assert summary["stance_s"][0] <= summary["peak_jrf_time_s"] <= summary["stance_s"][1]
    for path in summary["files"].values():
        assert Path(path).is_file(), path


def test_equilibrium_at_every_frame(gait_run):
    summary, out = gait_run
    rows = list(csv.DictReader(open(out / "gait_timeseries.csv")))
    assert len(rows) == 101
    jrf = np.array([float(r["jrf_N"]) for r in rows])
    contact = np.array([float(r["contact_force_N"]) for r in rows])
    residual = np.array([float(r["residual_N"]) for r in rows])
    assert np.all(residual <= 2e-3 * jrf + 0.5)  # the EF solver's tolerance
    np.testing.assert_allclose(contact, jrf, rtol=5e-3)
    assert summary["peak_contact_force_N"] == pytest.approx(summary["peak_jrf_BW"] * summary["body_weight_N"], rel=5e-3)
    quadrants = ("anterosuperior", "posterosuperior", "anteroinferior", "posteroinferior")
    area = np.array([float(r["acetabular_contact_area_mm2"]) for r in rows])
    area_q = np.array([[float(r[f"{q}_contact_area_mm2"]) for q in quadrants] for r in rows]).sum(axis=1)
    np.testing.assert_allclose(area_q, area, rtol=1e-5)  # the quadrants partition the surface (CSV digits)
    pressure = np.array([float(r["acetabular_peak_pressure_MPa"]) for r in rows])
    peak_q = np.array([[float(r[f"{q}_peak_pressure_MPa"]) for q in quadrants] for r in rows]).max(axis=1)
    np.testing.assert_allclose(peak_q, pressure, rtol=1e-5)
    assert np.all(pressure > 0) and summary["peak_pressure_MPa"] == pytest.approx(pressure.max())


def test_missing_input_is_reported_before_any_work(shared_data, tmp_path):
    d = shared_data / "opensim_gait10dof18musc"
    cmd = [sys.executable, "-m", "articular.cli.main", "gait", str(d / "subject01.osim"), str(tmp_path / "none.trc"),
           str(d / "subject01_walk_grf.mot"), "--grf-setup", str(d / "subject01_walk_grf.xml"), "--out", str(tmp_path / "o")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "trial (TRC)" in proc.stderr and "none.trc" in proc.stderr
    assert not (tmp_path / "o" / "opensim").exists()


@pytest.mark.slow
def test_muscle_and_pose_iteration_converges(shared_data, tmp_path):
    """Moving the hip centre by the mean head translation changes the JRF by well under 1 %."""
    from articular.pipelines.gait import run_gait

    d = shared_data / "opensim_gait10dof18musc"
    s = run_gait(d / "subject01.osim", d / "subject01_walk.trc", d / "subject01_walk_grf.mot",
                 grf_setup=d / "subject01_walk_grf.xml", ik_setup=d / "walk_Setup_IK.xml", out_dir=tmp_path,
                 iterations=2, figures=False, series_every=0, n_frames=41)
    it = s["iterations"]
    assert len(it) == 3
    assert 0.05 < np.linalg.norm(it[1]["hip_centre_shift_mm"]) < 1.0  # sub-millimetre secondary motion
    assert abs(it[1]["change_peak_jrf_percent"]) < 1.0
    assert abs(it[2]["change_peak_jrf_percent"]) < abs(it[1]["change_peak_jrf_percent"])  # converging
    assert np.linalg.norm(it[2]["mean_translation_mm"]) < 0.01  # consistent: no mean offset left


def test_marker_determinacy_is_reported(gait_run):
    summary, _ = gait_run
    assert summary["warnings"] == []  # the lab's setup: 3 markers on pelvis and femur, all coordinates < 1°
    assert "IKTaskSet" in summary["ik"]["marker_weights_source"]
    assert summary["ik"]["determinacy"]["under_determined"] == {}


def test_pelvis_without_its_markers_is_warned_about(shared_data, tmp_path):
    d = shared_data / "opensim_gait10dof18musc"
    setup = (d / "walk_Setup_IK.xml").read_text()
    for m in ("R.ASIS", "L.ASIS", "V.Sacral"):  # switch the pelvis markers' tasks off
        head, _, tail = setup.partition(f'<IKMarkerTask name="{m}">')
        tail = tail.replace("<apply>true</apply>", "<apply>false</apply>", 1)
        setup = head + f'<IKMarkerTask name="{m}">' + tail
    (tmp_path / "setup_ik.xml").write_text(setup)  # model and TRC are given on the command line
    cmd = [sys.executable, "-m", "articular.cli.main", "gait", str(d / "subject01.osim"), str(d / "subject01_walk.trc"),
           str(d / "subject01_walk_grf.mot"), "--grf-setup", str(d / "subject01_walk_grf.xml"),
           "--ik-setup", str(tmp_path / "setup_ik.xml"), "--series-every", "0", "--out", str(tmp_path / "out"), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert any("pelvis: 0" in w for w in summary["warnings"]), summary["warnings"]
    assert "pelvis" not in summary["ik"]["determinacy"]["markers_per_body"]
