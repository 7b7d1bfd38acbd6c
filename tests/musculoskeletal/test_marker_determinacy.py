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
        assert b.sd[name] == pytest.approx(2.0 * a.sd[name], rel=1e-9)
        assert c.sd[name] == pytest.approx(a.sd[name], rel=1e-9)


def test_without_a_setup_the_default_weights_are_stated(gait):
    weights, source = ik_marker_weights(gait / "subject01.osim", gait / "subject01_walk.trc")
    assert source == DEFAULT_WEIGHTS_NOTE and set(weights.values()) == {1.0}
