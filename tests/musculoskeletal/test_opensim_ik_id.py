"""OpenSim IK and ID driven by articular, on the gait10dof18musc walking trial.

Reference results in ``reference/`` were made by OpenSim from ``walk_Setup_IK.xml`` (marker
weights, 0–2.5 s, accuracy 1e-5) and ``walk_Setup_ID.xml`` (6 Hz low-pass, muscles excluded,
``subject01_walk_grf.xml``).

Measured (opensim 4.6, this machine):

* IK vs ``subject01_walk_IK.mot``: worst rotational RMS 0.0028° (ankle_angle_l; max 0.034°),
  translations 0.80 µm RMS (pelvis_tx). Tolerances 0.05° and 0.05 mm.
* ID fed the reference IK vs ``subject01_walk_ID.sto``: worst rotational RMS 5.1e-4 N·m
  (pelvis_tilt), translations 1.2e-3 N (pelvis_ty). Tolerance 0.1 N·m / 0.1 N.
* For contrast, OpenSim ID fed OpenSim's own IK file with its rounded (3-decimal) times resamples
  at the smallest step (0.016 s): 157 frames from −0.002 s instead of 151, and 2.4 N / 1.3 N·m
  RMS (25.7 N max) off the reference. Our IK returns exact times, so IK → ID here stays within
  0.03 N / 0.005 N·m of the reference.

The whole module takes ≈ 2 s (each IK or ID run ≈ 0.15 s after a 0.6 s OpenSim import).
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import opensim  # noqa: F401  (a missing OpenSim must fail CI, not skip it)
from articular.errors import InputError
from articular.io.motion import TimeSeries, read_mot, read_sto, read_trc, write_mot
from articular.musculoskeletal.opensim_session import OpenSimToolError, read_tool_output
from articular.musculoskeletal.opensim_tools import (
    load_model,
    read_ik_setup,
    read_id_setup,
    run_inverse_dynamics,
    run_inverse_kinematics,
)

IK_DEG_RMS, IK_M_RMS = 0.05, 0.05e-3
ID_RMS = 0.1

pytestmark = [pytest.mark.realdata, pytest.mark.usefixtures("nothing_written")]


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def _compare(result: TimeSeries, reference: TimeSeries, tol_rot: float, tol_trans: float,
             translational: set[str]) -> dict[str, float]:
    """Per-column RMS over the frames both hold (matched by time within 1e-5 s: the reference
    files carry OpenSim's 8-decimal times, the ID one shifted by −5e-7 s)."""
    j = np.searchsorted(result.time_s, reference.time_s).clip(1, result.n_frames - 1)
    earlier = np.abs(result.time_s[j - 1] - reference.time_s) < np.abs(result.time_s[j] - reference.time_s)
    j = np.where(earlier, j - 1, j)
    common = np.abs(result.time_s[j] - reference.time_s) < 1e-5
    assert common.sum() == reference.n_frames  # the common range is the whole trial
    rms = {lab: _rms(result.column(lab)[j[common]], reference.column(lab)[common]) for lab in reference.labels}
    bad = {lab: v for lab, v in rms.items() if v > (tol_trans if lab in translational else tol_rot)}
    assert not bad, f"RMS beyond tolerance: {bad}"
    return rms


def _write_trc(markers, path: Path) -> Path:
    """A TRC in the layout OpenSim writes (mm, tab-separated)."""
    n, m = markers.n_frames, len(markers.names)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{markers.rate_hz:g}\t{markers.rate_hz:g}\t{n}\t{m}\t{markers.units}\t{markers.rate_hz:g}\t1\t{n}",
             "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in markers.names),
             "\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(m)), ""]
    for i in range(n):
        cells = ["" if np.isnan(v) else f"{v:.6f}" for v in markers.positions[i].ravel()]
        lines.append(f"{i + 1}\t{markers.time_s[i]:.6f}\t" + "\t".join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------- IK
def test_ik_reproduces_reference(gait: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # OpenSim must write nothing into the cwd either
    (tmp_path / "out").mkdir()
    ik = run_inverse_kinematics(setup_xml=gait / "walk_Setup_IK.xml", out_dir=tmp_path / "out")
    assert sorted(os.listdir(tmp_path)) == ["out"]
    assert ik.n_frames == 151 and ik.in_degrees
    np.testing.assert_allclose(ik.time_s, np.arange(151) / 60.0, rtol=0, atol=1e-12)  # exact, not 0.017
    assert ik.unit("pelvis_tx") == "m" and ik.unit("knee_angle_r") == "deg"
    rms = _compare(ik, read_mot(gait / "reference" / "subject01_walk_IK.mot"), IK_DEG_RMS, IK_M_RMS,
                   {"pelvis_tx", "pelvis_ty"})
    assert max(rms[k] for k in rms if k not in ("pelvis_tx", "pelvis_ty")) < 0.01  # measured 0.0028°


def test_ik_setup_settings_and_overrides(gait: Path, tmp_path: Path) -> None:
    setup = read_ik_setup(gait / "walk_Setup_IK.xml")
    assert setup.time_range == (0.0, 2.5) and setup.accuracy == 1e-5 and setup.constraint_weight == np.inf
    assert setup.marker_weights["Top.Head"] == 3 and setup.marker_weights["R.Knee.Lat"] == 0
    assert setup.model_file == (gait / "subject01.osim").resolve()  # "../subject01.osim" found beside it
    # a sub-range, explicit files, and the setup's weights; marker blank for some frames is skipped
    markers = read_trc(gait / "subject01_walk.trc")
    pos = markers.positions.copy()
    pos[40:50, markers.index("R.Heel")] = np.nan
    trc = _write_trc(replace(markers, positions=pos), tmp_path / "gap.trc")
    ik = run_inverse_kinematics(gait / "subject01.osim", trc, setup_xml=gait / "walk_Setup_IK.xml",
                                time_range=(0.5, 1.0), out_dir=tmp_path)
    np.testing.assert_allclose(ik.time_s, np.arange(30, 61) / 60.0, atol=1e-12)
    assert np.all(np.isfinite(ik.data))


# --------------------------------------------------------------------------- ID
def test_id_reproduces_reference(gait: Path, tmp_path: Path) -> None:
    settings = read_id_setup(gait / "walk_Setup_ID.xml")
    assert settings == {"lowpass_hz": 6.0, "time_range": (0.0, 2.5), "exclude_forces": ("Muscles",)}
    tau = run_inverse_dynamics(gait / "subject01.osim", gait / "reference" / "subject01_walk_IK.mot",
                               gait / "subject01_walk_grf.mot", gait / "subject01_walk_grf.xml",
                               out_dir=tmp_path, **settings)
    assert tau.n_frames == 151 and tau.unit("pelvis_ty_force") == "N" and tau.unit("knee_angle_r_moment") == "N·m"
    rms = _compare(tau, read_sto(gait / "reference" / "subject01_walk_ID.sto"), ID_RMS, ID_RMS,
                   {"pelvis_tx_force", "pelvis_ty_force"})
    assert max(rms.values()) < 0.01  # measured 1.2e-3 N, 5.1e-4 N·m


def test_ik_then_id_pipeline(gait: Path, tmp_path: Path) -> None:
    ik = run_inverse_kinematics(setup_xml=gait / "walk_Setup_IK.xml", out_dir=tmp_path)
    tau = run_inverse_dynamics(gait / "subject01.osim", ik, None, gait / "subject01_walk_grf.xml",
                               out_dir=tmp_path, **read_id_setup(gait / "walk_Setup_ID.xml"))
    assert tau.n_frames == 151  # OpenSim's rounded-time IK file would give 157 resampled frames
    _compare(tau, read_sto(gait / "reference" / "subject01_walk_ID.sto"), ID_RMS, ID_RMS,
             {"pelvis_tx_force", "pelvis_ty_force"})


# --------------------------------------------------------------------------- bad input
def test_missing_marker_in_trc(gait: Path, tmp_path: Path) -> None:
    markers = read_trc(gait / "subject01_walk.trc")
    keep = [n for n in markers.names if n != "R.Heel"]
    trc = _write_trc(markers.select(keep), tmp_path / "no_heel.trc")
    with pytest.raises(InputError, match=r"no_heel\.trc.*'R\.Heel'.*missing from the TRC"):
        run_inverse_kinematics(gait / "subject01.osim", trc, setup_xml=gait / "walk_Setup_IK.xml",
                               out_dir=tmp_path)
    with pytest.raises(InputError, match=r"'R\.Heel'.*missing"):
        run_inverse_kinematics(gait / "subject01.osim", trc, marker_weights={"R.Heel": 2.0, "L.Heel": 1.0,
                               "Sternum": 1.0}, out_dir=tmp_path)


def test_blank_marker_and_unknown_marker(gait: Path, tmp_path: Path) -> None:
    markers = read_trc(gait / "subject01_walk.trc")
    pos = markers.positions.copy()
    pos[:, markers.index("L.Heel")] = np.nan
    trc = _write_trc(replace(markers, positions=pos), tmp_path / "blank.trc")
    with pytest.raises(InputError, match=r"blank\.trc.*'L\.Heel'.*blank \(NaN\) in every frame"):
        run_inverse_kinematics(gait / "subject01.osim", trc, out_dir=tmp_path)
    with pytest.raises(InputError, match=r"'R\.Heal'.*not in the model subject01\.osim"):
        run_inverse_kinematics(gait / "subject01.osim", gait / "subject01_walk.trc",
                               marker_weights={"R.Heal": 1.0}, out_dir=tmp_path)
    with pytest.raises(InputError, match=r"time_range 2–4 s reaches outside"):
        run_inverse_kinematics(gait / "subject01.osim", gait / "subject01_walk.trc", time_range=(2, 4),
                               out_dir=tmp_path)


def test_grf_columns_do_not_match_xml(gait: Path, tmp_path: Path) -> None:
    grf = read_mot(gait / "subject01_walk_grf.mot")
    renamed = tuple(lab.replace("1_ground", "2_ground") for lab in grf.labels)
    bad = write_mot(TimeSeries(grf.time_s, grf.data, renamed, in_degrees=grf.in_degrees), tmp_path / "grf_bad.mot")
    with pytest.raises(InputError,
                       match=r"grf_bad\.mot: column\(s\) \['1_ground_force_vx'.*subject01_walk_grf\.xml"):
        run_inverse_dynamics(gait / "subject01.osim", gait / "reference" / "subject01_walk_IK.mot", bad,
                             gait / "subject01_walk_grf.xml", out_dir=tmp_path)


def test_time_ranges_do_not_overlap(gait: Path, tmp_path: Path) -> None:
    ik = read_mot(gait / "reference" / "subject01_walk_IK.mot")
    late = TimeSeries(ik.time_s + 10.0, ik.data, ik.labels, source=str(tmp_path / "late_IK.mot"), in_degrees=True)
    with pytest.raises(InputError, match=r"late_IK\.mot \(10–12\.5 s\) and "
                                         r".*subject01_walk_grf\.mot \(0–2\.5 s\) do not overlap"):
        run_inverse_dynamics(gait / "subject01.osim", late, None, gait / "subject01_walk_grf.xml",
                             out_dir=tmp_path)
    with pytest.raises(InputError, match=r"time_range 2–3 s reaches outside .*0–2\.5 s"):
        run_inverse_dynamics(gait / "subject01.osim", ik, None, gait / "subject01_walk_grf.xml",
                             time_range=(2, 3), out_dir=tmp_path)


def test_model_that_does_not_load(tmp_path: Path) -> None:
    broken = tmp_path / "broken.osim"
    broken.write_text("<?xml version='1.0'?><OpenSimDocument Version='40000'><Model name='x'><BodySet>")
    with pytest.raises(InputError, match=r"broken\.osim: OpenSim cannot load this model: .*Xml"):
        load_model(broken)
    empty = tmp_path / "empty.osim"
    empty.write_text("<?xml version='1.0'?><OpenSimDocument Version='40000'><Foo/></OpenSimDocument>")
    with pytest.raises(InputError, match=r"empty\.osim: OpenSim read no coordinates"):
        load_model(empty)
    with pytest.raises(InputError, match=r"missing\.osim: no such OpenSim model file"):
        load_model(tmp_path / "missing.osim")


def test_incomplete_tool_output_is_refused(tmp_path: Path) -> None:
    """What a tool that "succeeded" but wrote too few frames or NaN would leave."""
    t = np.arange(5) / 60.0
    out = write_mot(TimeSeries(t[:4], np.zeros((4, 1)), ("q",)), tmp_path / "short.mot")
    kw = dict(expected_labels=["q"], units={"q": "deg"}, what="inverse kinematics",
              log="Frame 3 (t = 0.05): done", in_degrees=True)
    with pytest.raises(OpenSimToolError, match=r"(?s)wrote 4 frames .* but 5 were asked for.*Frame 3"):
        read_tool_output(out, expected_time_s=t, **kw)
    nan = write_mot(TimeSeries(t, np.full((5, 1), np.nan), ("q",)), tmp_path / "nan.mot")
    with pytest.raises(OpenSimToolError, match=r"non-finite"):
        read_tool_output(nan, expected_time_s=t, **kw)
    with pytest.raises(OpenSimToolError, match=r"wrote no result"):
        read_tool_output(tmp_path / "none.mot", expected_time_s=t, **kw)
