"""Marker determinacy of IK on the gait10dof18musc walking trial: which coordinates the markers fix."""

from __future__ import annotations

import math

import numpy as np

import pytest

from articular.io.motion import read_mot
from articular.musculoskeletal.marker_determinacy import coordinate_determinacy
from articular.musculoskeletal.opensim_ik import DEFAULT_WEIGHTS_NOTE, ik_marker_weights
from articular.musculoskeletal.opensim_session import load_model

pytestmark = pytest.mark.realdata


@pytest.fixture(scope="module")
def case(gait):
    model = load_model(gait / "subject01.osim")
    ik = read_mot(gait / "reference" / "subject01_walk_IK.mot")
    k = ik.n_frames // 2
    cs = model.getCoordinateSet()
    pose = {}
    for i in range(cs.getSize()):
        c = cs.get(i)
        v = float(ik.column(c.getName())[k])
        pose[c.getName()] = math.radians(v) if c.getMotionType() != 2 else v  # 2: translational
    weights, source = ik_marker_weights(gait / "subject01.osim", gait / "subject01_walk.trc",
                                        setup_xml=gait / "walk_Setup_IK.xml")
    return model, pose, weights, source


def test_full_marker_set_determines_every_coordinate(case):
    model, pose, weights, source = case
    assert "IKTaskSet" in source and len(weights) == 31
    d = coordinate_determinacy(model, pose, weights)
    assert len(d.sd) == 10 and not d.under_determined and d.warning() is None
    # ±2 mm noise on ≥ 3 markers per segment, 30–40 cm apart: well under a degree / a millimetre scale
    assert max(s for c, s in d.sd.items() if d.units[c] == "deg") < 1.0
    assert d.markers_per_body["pelvis"] == 3 and d.markers_per_body["femur_r"] == 3


def test_a_leg_without_markers_is_reported_as_undetermined(case):
    model, pose, weights, _ = case
    no_right = {m: w for m, w in weights.items() if not m.startswith("R.")}
    d = coordinate_determinacy(model, pose, no_right)
    assert {c for c, s in d.sd.items() if math.isinf(s)} == {"hip_flexion_r", "knee_angle_r", "ankle_angle_r"}
    assert "hip_flexion_r ± ∞ deg" in d.warning("trial.trc") and "femur_r" not in d.markers_per_body


def test_spread_is_linear_in_noise_and_invariant_to_a_common_weight(case):
    model, pose, weights, _ = case
    a = coordinate_determinacy(model, pose, weights, noise_mm=2.0)
    b = coordinate_determinacy(model, pose, weights, noise_mm=4.0)
    c = coordinate_determinacy(model, pose, {m: 7.0 * w for m, w in weights.items()}, noise_mm=2.0)
    for name in a.sd:  # Cov = σ²(JᵀWJ)⁻¹JᵀW²J(JᵀWJ)⁻¹: ∝ σ², unchanged by W → αW (round-off only)
        assert b.sd[name] == pytest.approx(2.0 * a.sd[name], rel=1e-7)  # cond(JᵀWJ)·ε ≪ 1e-7
        assert c.sd[name] == pytest.approx(a.sd[name], rel=1e-7)


def test_without_a_setup_the_default_weights_are_stated(gait):
    weights, source = ik_marker_weights(gait / "subject01.osim", gait / "subject01_walk.trc")
    assert source == DEFAULT_WEIGHTS_NOTE and set(weights.values()) == {1.0}


def _one_body_model(joint_kind: str, marker_offsets_m):
    """A 1-DOF body (slider along x, or pin about z) carrying markers at the given offsets (m)."""
    import opensim as osim

    model = osim.Model()
    body = osim.Body("block", 1.0, osim.Vec3(0), osim.Inertia(0.01))
    model.addBody(body)
    cls = osim.SliderJoint if joint_kind == "slider" else osim.PinJoint
    model.addJoint(cls("j", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0)))
    for k, off in enumerate(marker_offsets_m):
        model.addMarker(osim.Marker(f"m{k}", body, osim.Vec3(*off)))
    model.finalizeConnections()
    return model, model.getCoordinateSet().get(0).getName()


def test_spread_matches_the_closed_form_of_one_dof_bodies():
    """Slider: every marker moves 1 mm per mm, sd = σ/√N mm. Pin about z with markers at radius
    r in the x–y plane: each moves r mm per rad, sd = σ/(r√N) rad. Pins the unit handling."""
    n, sigma, r_m = 4, 2.0, 0.1
    on_circle = [(r_m * math.cos(a), r_m * math.sin(a), 0.0) for a in np.linspace(0, 2 * math.pi, n, endpoint=False)]
    model, coord = _one_body_model("slider", on_circle)
    d = coordinate_determinacy(model, {}, {f"m{k}": 1.0 for k in range(n)}, noise_mm=sigma)
    assert d.units[coord] == "mm" and d.sd[coord] == pytest.approx(sigma / math.sqrt(n), rel=1e-6)
    model, coord = _one_body_model("pin", on_circle)
    d = coordinate_determinacy(model, {}, {f"m{k}": 1.0 for k in range(n)}, noise_mm=sigma)
    expected_deg = math.degrees(sigma / (r_m * 1000.0 * math.sqrt(n)))
    assert d.units[coord] == "deg" and d.sd[coord] == pytest.approx(expected_deg, rel=1e-6)
    # a marker on the pin's axis sees no rotation: alone it leaves the angle undetermined
    model, coord = _one_body_model("pin", [(0.0, 0.0, 0.05)])
    assert math.isinf(coordinate_determinacy(model, {}, {"m0": 1.0}).sd[coord])
