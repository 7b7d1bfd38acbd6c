"""Anatomical frames of femur and tibia: synthetic bones with known axes, Grood–Suntay angles,
the knee MRI and OpenSim's generic bones against their model frames, bad input."""

import json

import numpy as np
import pytest

from articular.errors import InputError
from articular.geometry.anatomical_frames import (
    OPENSIM_BODY_HINTS,
    AnatomicalFrame,
    femur_frame,
    knee_angles,
    patient_frame_hints,
    tibia_frame,
)
from articular.geometry.segmentation import extract_label
from articular.geometry.surface import Surface
from articular.geometry.transforms import random_rigid, rotation_matrix
from articular.io.labelmap import LabelMap

VOXEL = 0.5  # mm


def _mask_surface(inside, lo, hi, name):
    """Closed surface of {inside(x) true} sampled on a VOXEL grid (x anterior, y superior, z right)."""
    axes = [np.arange(a, b, VOXEL) for a, b in zip(lo, hi)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    labels = inside(X).astype(np.int16)
    A = np.eye(4)
    A[:3, :3] *= VOXEL
    A[:3, 3] = lo
    return extract_label(LabelMap(labels, A), 1, smoothing_iterations=10, target_faces=40_000, name=name).surface


def _shaft(X, base, direction, radius, length):
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    r = X - base
    t = r @ d
    return (t >= 0) & (t <= length) & (np.linalg.norm(r - t[..., None] * d, axis=-1) <= radius)


@pytest.fixture(scope="module")
def synthetic_femur():
    """Two 20 mm spherical condyles 42 mm apart, a shaft 6° from perpendicular to their line."""
    centres = np.array([[0.0, 0.0, 21.0], [0.0, 0.0, -21.0]])
    shaft_dir = np.array([0.0, np.cos(np.radians(6)), np.sin(np.radians(6))])

    def inside(X):
        spheres = (np.linalg.norm(X - centres[0], axis=-1) <= 20) | (np.linalg.norm(X - centres[1], axis=-1) <= 20)
        return spheres | _shaft(X, np.array([6.0, 0.0, 0.0]), shaft_dir, 11.0, 120.0)

    return _mask_surface(inside, (-25, -25, -45), (25, 125, 45), "synthetic femur"), centres, shaft_dir


def _moved(surface, T):
    return Surface(surface.vertices @ T[:3, :3].T + T[:3, 3], surface.faces, surface.name, check=False)


def test_femur_frame_recovers_known_axes_in_any_pose(synthetic_femur):
    bone = synthetic_femur[0]
    T = random_rigid(3)
    R = T[:3, :3]
    # hints 20° off the truth: only a rough orientation is needed
    sup = R @ (rotation_matrix([1, 0, 0], np.radians(20))[:3, :3] @ [0, 1, 0])
    F = femur_frame(_moved(bone, T), side="right", superior_hint=sup, right_hint=R @ [0, 0, 1])
    # voxels of 0.5 mm, Taubin-smoothed: sphere centres within half a voxel (measured 0.16 mm)
    assert np.linalg.norm(F.origin_mm - T[:3, 3]) < 0.25
    assert np.degrees(np.arccos(F.right @ (R @ [0, 0, 1]))) < 0.4     # 0.25 mm over 42 mm
    # the mask's surface lies up to half a voxel outside the voxel centres (measured +0.19 mm)
    assert F.fit["medial_condyle_radius_mm"] == pytest.approx(20.0, abs=0.25)
    assert F.fit["shaft_angle_to_y_deg"] == pytest.approx(6.0, abs=0.2)
    assert np.degrees(np.arccos(F.superior @ (R @ [0, 1, 0]))) < 0.2      # y ⟂ z: the shaft's 6° goes
    assert np.allclose(F.axes.T @ F.axes, np.eye(3), atol=1e-12) and np.linalg.det(F.axes) > 0


@pytest.fixture(scope="module")
def synthetic_tibia():
    """A 36 mm-radius plateau disc 12 mm thick on a 14 mm shaft tilted 5° forwards."""
    shaft_dir = np.array([-np.sin(np.radians(5)), -np.cos(np.radians(5)), 0.0])

    def inside(X):
        disc = (X[..., 1] <= 0) & (X[..., 1] >= -12) & (np.hypot(X[..., 0], X[..., 2]) <= 36)
        return disc | _shaft(X, np.array([0.0, -6.0, 0.0]), shaft_dir, 14.0, 120.0)

    return _mask_surface(inside, (-40, -130, -40), (40, 3, 40), "synthetic tibia"), shaft_dir


def test_tibia_frame_recovers_known_axes(synthetic_tibia):
    bone, shaft_dir = synthetic_tibia
    T = tibia_frame(bone, side="left", superior_hint=[0, 1, 0], right_hint=[0, 0, 1])
    # half-disc centroids 4R/(3π) from the centre: 2 × 15.28 mm apart; the top face at y = 0
    assert T.fit["plateau_width_mm"] == pytest.approx(8 * 36 / (3 * np.pi), rel=0.01)
    assert abs(T.origin_mm[1]) < 0.3 and np.hypot(T.origin_mm[0], T.origin_mm[2]) < 0.3
    assert np.degrees(np.arccos(T.superior @ -shaft_dir)) < 0.3
    # a flat top on a shaft leaning forwards: the plateau falls 5° posteriorly in the shaft frame
    assert T.fit["posterior_slope_deg"] == pytest.approx(5.0, abs=0.5)
    assert np.allclose(T.medial, [0, 0, 1], atol=0.01)                    # a left leg: medial is right
    assert T.fit["long_axis_from"] == "shaft"                             # 120 mm of shaft
    # from the plateau instead: its normal (+y, a flat top) tilted back by the population slopes,
    # anteriorly (+x) by 5° and laterally (−z for a left leg) by 3°: closed form
    P = tibia_frame(bone, side="left", superior_hint=[0, 1, 0], right_hint=[0, 0, 1], long_axis="plateau")
    expected = np.array([np.tan(np.radians(5)), 1.0, -np.tan(np.radians(3))])
    expected /= np.linalg.norm(expected)
    assert np.degrees(np.arccos(np.clip(P.superior @ expected, -1, 1))) < 0.3  # the voxelised top's normal
    assert P.fit["long_axis_from"].startswith("plateau normal")
    assert P.fit["shaft_to_plateau_axis_deg"] == pytest.approx(np.degrees(np.arccos(expected @ -shaft_dir)), abs=0.4)
    with pytest.raises(InputError, match="long_axis"):
        tibia_frame(bone, side="left", superior_hint=[0, 1, 0], right_hint=[0, 0, 1], long_axis="bone")


def _frame(R, origin=(0, 0, 0), bone="femur", side="right", fit=None):
    return AnatomicalFrame(bone, side, np.asarray(origin, float), R, {}, fit or {}, bone)


@pytest.mark.parametrize("side", ["right", "left"])
def test_grood_suntay_angles_closed_form(side):
    s = 1 if side == "right" else -1
    flex, add, rot = 35.0, 4.0, 12.0
    rx = lambda a: rotation_matrix([1, 0, 0], np.radians(a))[:3, :3]
    ry = lambda a: rotation_matrix([0, 1, 0], np.radians(a))[:3, :3]
    rz = lambda a: rotation_matrix([0, 0, 1], np.radians(a))[:3, :3]
    R0 = random_rigid(7)[:3, :3]
    F = _frame(R0, side=side)
    T = _frame(R0 @ rz(-flex) @ rx(s * add) @ ry(s * rot), origin=R0 @ [1.0, -40.0, 2.0], bone="tibia", side=side)
    a = knee_angles(F, T)
    assert (a.flexion_deg, a.adduction_deg, a.internal_rotation_deg) == pytest.approx((flex, add, rot), abs=1e-9)
    # the tibial origin 2 mm along femoral +z (right): lateral of a right knee, medial of a left
    assert a.medial_mm == pytest.approx(-2.0 * s, abs=1e-9)


@pytest.fixture(scope="module")
def mri_bones(shared_data):
    from articular.io.labelmap import read_label_map

    lm = read_label_map(shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd")
    return {lab: extract_label(lm, lab, target_faces=20_000).surface for lab in (5, 6)}


def test_mri_knee_frames_are_anatomical(mri_bones):
    sup, right = patient_frame_hints("LPS")
    F = femur_frame(mri_bones[5], side="right", superior_hint=sup, right_hint=right)
    T = tibia_frame(mri_bones[6], side="right", superior_hint=sup, right_hint=right)
    # the posterior condyles are spheres to within half a millimetre (measured 0.54 / 0.23 mm)
    assert max(F.fit["medial_condyle_rms_mm"], F.fit["lateral_condyle_rms_mm"]) < 0.8
    assert 15 < F.fit["medial_condyle_radius_mm"] < 30 and 35 < F.fit["intercondylar_distance_mm"] < 55
    # distal femoral angle: the shaft is 5–9° from perpendicular to the condylar line in adults
    # (81–85° lateral distal femoral angle); measured 6.2°
    assert 3 < F.fit["shaft_angle_to_y_deg"] < 10
    a = knee_angles(F, T)
    # the image is of an extended, unloaded knee (data README). Only 59 mm of tibia is imaged
    # (a 30 mm shaft window whose halves disagree by 15°), so the tibia's y is the plateau's:
    # measured flexion 1.6°, adduction 3.3° (from the 30 mm of shaft: 4.8° and 9.3°); the two
    # axes lie 6.8° apart
    assert T.fit["long_axis_from"].startswith("plateau normal") and T.fit["shaft_halves_angle_deg"] > 10
    assert 4 < T.fit["shaft_to_plateau_axis_deg"] < 10
    assert -5 < a.flexion_deg < 15 and abs(a.adduction_deg) < 6
    assert -30 < a.superior_mm < -15   # tibial origin (plateau) below the condyle centres


def test_frames_move_with_the_bone(mri_bones):
    """Equivariance: moving the bone and its hints rigidly moves the frame the same way."""
    sup, right = patient_frame_hints("LPS")
    T = random_rigid(11)
    R = T[:3, :3]
    F0 = femur_frame(mri_bones[5], side="right", superior_hint=sup, right_hint=right)
    F1 = femur_frame(_moved(mri_bones[5], T), side="right", superior_hint=R @ sup, right_hint=R @ right)
    # same faces, same selection: equal up to round-off of the moved coordinates
    assert np.allclose(F1.axes, R @ F0.axes, atol=1e-7)
    assert np.allclose(F1.origin_mm, R @ F0.origin_mm + T[:3, 3], atol=1e-6)


def test_opensim_generic_bones_match_their_model_frames(shared_data):
    """OpenSim's femur_r/tibia_r meshes (908 / 286 faces) against the model's own axes.

    Delp's model puts the knee flexion axis on the femur frame's z and the tibia's long axis
    on its y. The bounds allow for the coarse meshes' flat facets on the condyles (measured:
    femur z 7.2°, y 3.0°; tibia y 1.5°, z 7.7°); a bone read with wrong units or frame fails
    them by far.
    """
    from articular.io.surfaces import read_surface

    geo = shared_data / "opensim_gait10dof18musc" / "Geometry"
    sup, right = OPENSIM_BODY_HINTS
    F = femur_frame(read_surface(geo / "femur_r.vtp", units="m"), side="right", superior_hint=sup, right_hint=right)
    T = tibia_frame(read_surface(geo / "tibia_r.vtp", units="m"), side="right", superior_hint=sup, right_hint=right)
    angle = lambda u, v: np.degrees(np.arccos(np.clip(u @ v, -1, 1)))
    assert angle(F.right, [0, 0, 1]) < 10 and angle(F.superior, [0, 1, 0]) < 6
    assert angle(T.superior, [0, 1, 0]) < 4 and angle(T.right, [0, 0, 1]) < 10
    # the knee centre of the model's femur lies 0.4 m below the hip (origin) — mm, not m
    assert -420 < F.origin_mm[1] < -390


def test_bad_input_is_named(mri_bones, synthetic_femur):
    sup, right = patient_frame_hints("LPS")
    with pytest.raises(InputError, match="roughly perpendicular"):
        femur_frame(mri_bones[5], side="right", superior_hint=sup, right_hint=sup)
    with pytest.raises(InputError, match="side"):
        femur_frame(mri_bones[5], side="up", superior_hint=sup, right_hint=right)
    with pytest.raises(InputError, match="condyle|femur"):
        femur_frame(mri_bones[6], side="right", superior_hint=sup, right_hint=right)  # a tibia
    with pytest.raises(InputError, match="reaches .* mm beyond the condyle"):
        bone = synthetic_femur[0]
        keep = np.all(bone.vertices[bone.faces][:, :, 1] < 35, axis=1)
        # a femur cut 35 mm above its condyles (open cut: sections still close inside the window)
        femur_frame(bone.submesh(keep), side="right", superior_hint=[0, 1, 0], right_hint=[0, 0, 1])
    with pytest.raises(InputError, match="LPS"):
        patient_frame_hints("scanner")


def test_frame_registration_of_a_moved_copy(synthetic_femur):
    """A bone registered onto a rigidly moved copy: the pose is the motion, ICP agrees."""
    from articular.geometry.anatomical_frames import frame_registration

    bone = synthetic_femur[0]
    M = random_rigid(5)
    hints = dict(superior_hint=[0, 1, 0], right_hint=[0, 0, 1])
    src = femur_frame(bone, side="right", **hints)
    moved = _moved(bone, M)
    dst = femur_frame(moved, side="right", superior_hint=M[:3, :3] @ [0, 1, 0], right_hint=M[:3, :3] @ [0, 0, 1])
    reg = frame_registration(src, dst, bone, moved)
    # frames are equivariant (round-off); ICP on identical surfaces moves nothing beyond its tolerance
    assert np.allclose(reg.pose, M, atol=1e-6)
    assert reg.scale == pytest.approx(1.0, abs=1e-9)
    assert reg.icp_rotation_deg < 0.01 and reg.icp_translation_mm < 0.01 and reg.surface_rms_mm < 0.05
    with pytest.raises(InputError, match="cannot be registered"):
        frame_registration(src, _frame(np.eye(3), bone="tibia"))


def test_anatomical_directions_in_a_frames_own_coordinates():
    """Names → the frame's axes (x anterior, y superior, z right); medial flips with the side."""
    from articular.geometry.anatomical_frames import anatomical_axes, anatomical_direction, anatomical_vector

    assert np.array_equal(anatomical_direction("medial", "right"), [0, 0, -1])
    assert np.array_equal(anatomical_direction("Medial", "left"), [0, 0, 1])
    assert np.array_equal(anatomical_vector({"inferior": 700, "anterior": 50}, "right"), [50, -700, 0])
    assert np.array_equal(anatomical_vector({"lateral": 10}, "left"), [0, 0, -10])
    assert anatomical_axes(["superior", "medial"], "right") == (False, True, True)
    with pytest.raises(InputError, match="one axis"):
        anatomical_vector({"medial": 1, "left": 2}, "right")
    with pytest.raises(InputError, match="expected one of"):
        anatomical_direction("up", "right")


def test_frame_round_trips_through_its_dict(synthetic_femur):
    bone = synthetic_femur[0]
    F = femur_frame(bone, side="left", superior_hint=[0, 1, 0], right_hint=[0, 0, 1])
    G = AnatomicalFrame.from_dict(json.loads(json.dumps(F.to_dict(), default=float)))
    assert np.allclose(G.pose, F.pose, atol=1e-12) and G.side == "left" and G.bone == "femur"
    with pytest.raises(InputError, match="not an anatomical frame"):
        AnatomicalFrame.from_dict({"bone": "femur"})
    with pytest.raises(InputError, match="right-handed"):
        AnatomicalFrame.from_dict({**F.to_dict(), "right": (-F.right).tolist()})
