"""A model's knee read from its joint: helical axis, knee centre, flexion; and the MRI knee put into it.

Closed form first: a synthetic hinge (known axis, point, hip centre) must come back to
round-off, and an MRI frame set that *is* a moved copy of the model's must register onto it
with the motion's inverse. Then OpenSim's models: Delp's knee (gait10dof18musc, Gait2392) is a
planar joint about the femur's z; Rajagopal's walker knee couples rotations to flexion; both
sides mirror each other. Then the shared MRI knee into subject01 (whose femur mesh is in
../shared/data): the anatomical–mechanical angle of the MRI femur against the model's
mechanical axis, and that of the model's own mesh, measured independently, must agree.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from articular.errors import InputError
from articular.geometry.anatomical_frames import AnatomicalFrame
from articular.musculoskeletal.knee_registration import MAX_FEMUR_FRONTAL_DEG, register_knee
from articular.musculoskeletal.model_knee import _knee_from_poses, model_knee

pytest.importorskip("opensim")

LABEL_MAP = ("knee_mri", "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd")


def _hinge_poses(axis, point, q_deg, tibia_origin):
    """Tibia poses in the femur for a hinge: rotation −q about ``axis`` through ``point``."""
    out = []
    for q in q_deg:
        R = Rotation.from_rotvec(-np.radians(q) * axis).as_matrix()
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = point + R @ (tibia_origin - point)
        out.append(T)
    return np.asarray(out)


@pytest.fixture(scope="module")
def hinge():
    axis = Rotation.from_euler("x", 3, degrees=True).apply([0.0, 0.0, 1.0])
    point = np.array([-8.0, -400.0, 2.0])
    q = np.arange(-10.0, 120.0 + 1e-9, 2.0)
    tibia_origin = np.array([-8.0, -410.0, 1.0])
    poses = _hinge_poses(axis, point, q, tibia_origin)
    knee = _knee_from_poses("hinge", "knee_r", "knee_angle_r", "right", "femur_r", "tibia_r", q, poses,
                            poses[5], np.zeros(3))
    return knee, axis, point, tibia_origin


def test_a_hinge_comes_back_to_round_off(hinge):
    knee, axis, point, tibia_origin = hinge
    assert np.allclose(knee.flexion_axis, axis, atol=1e-10)
    # the centre: on the axis, level with the tibia's origin (at the default pose)
    expected = point + ((tibia_origin - point) @ axis) * axis
    assert np.allclose(knee.center_mm, expected, atol=1e-8)
    assert knee.axis_spread_deg < 1e-6 and knee.axis_offset_mm < 1e-8
    # flexion is the coordinate here (rotation −q about +z, the tibia's y in the femur's sagittal plane
    # tilted only by the 3° axis): monotonic, and 0–90° is inside the sampled range
    assert np.all(np.diff(knee.flexion_deg) > 0)
    assert knee.flexion_deg[0] < 0 and knee.flexion_deg[-1] > 90
    P, q = knee.tibia_pose_at(float(knee.flexion_deg[20]))
    assert q == pytest.approx(knee.coordinate_deg[20], abs=1e-9)
    assert np.allclose(P, knee.tibia_in_femur[20], atol=1e-9)
    with pytest.raises(InputError, match="outside what knee_angle_r reaches"):
        knee.tibia_pose_at(150.0)
    # the model's femoral frame: y towards the hip (made normal to the axis)
    assert knee.femoral_frame.superior @ (-knee.center_mm) > 0
    assert abs(knee.femoral_frame.superior @ axis) < 1e-12


def test_a_moved_copy_registers_onto_the_model(hinge):
    """MRI frames that are the model's moved by M: femur_to_model = M⁻¹, the tibia fits exactly."""
    knee, *_ = hinge
    M = np.eye(4)
    M[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    M[:3, 3] = [40.0, -12.0, 300.0]
    Mf = knee.femoral_frame
    mech = (knee.hip_center_mm - knee.center_mm) / np.linalg.norm(knee.hip_center_mm - knee.center_mm)
    tilt = Rotation.from_rotvec(np.radians(6.0) * Mf.anterior).as_matrix()  # shaft 6° lateral of the mech axis
    femur = AnatomicalFrame("femur", "right", M[:3, :3] @ Mf.origin_mm + M[:3, 3], M[:3, :3] @ Mf.axes,
                            fit={"shaft_direction": (M[:3, :3] @ tilt @ mech).tolist(),
                                 "intercondylar_distance_mm": 42.0})
    P, q = knee.tibia_pose_at(30.0)
    tibia = AnatomicalFrame("tibia", "right", M[:3, :3] @ P[:3, 3] + M[:3, 3], M[:3, :3] @ P[:3, :3],
                            fit={"plateau_width_mm": 38.0})
    r = register_knee(femur, tibia, knee)
    assert np.allclose(r.femur_to_model, np.linalg.inv(M), atol=1e-9)
    assert r.scan_flexion_deg == pytest.approx(30.0, abs=1e-6)
    assert r.coordinate_deg == pytest.approx(q, abs=1e-6)
    # turned about +x (anterior) by +6°, a right femur's shaft leans towards +z: laterally
    assert r.femur_frontal_deg == pytest.approx(6.0, abs=1e-6)
    assert r.tibia_axis_deg == pytest.approx(0.0, abs=1e-5)
    assert abs(r.tibia_adduction_deg) < 1e-5 and abs(r.tibia_rotation_deg) < 1e-5
    assert np.allclose(r.tibia_offset_mm, 0.0, atol=1e-6)
    # bones that cannot be matched: a shaft 20° off in the frontal plane
    bad = Rotation.from_rotvec(np.radians(MAX_FEMUR_FRONTAL_DEG + 5) * Mf.anterior).as_matrix()
    femur_bad = AnatomicalFrame("femur", "right", femur.origin_mm, femur.axes,
                                fit={"shaft_direction": (M[:3, :3] @ bad @ mech).tolist()})
    with pytest.raises(InputError, match="cannot be matched"):
        register_knee(femur_bad, tibia, knee)
    # a tibia whose long axis is 25° from the model's at the scanned flexion
    turn = Rotation.from_rotvec(np.radians(25.0) * np.array([1.0, 0.0, 0.0])).as_matrix()
    tibia_bad = AnatomicalFrame("tibia", "right", tibia.origin_mm, M[:3, :3] @ P[:3, :3] @ turn,
                                fit={"plateau_width_mm": 38.0})
    with pytest.raises(InputError, match="tibia's long axis lies 2[45]"):
        register_knee(femur, tibia_bad, knee)
    with pytest.raises(InputError, match="one side"):
        register_knee(femur, AnatomicalFrame("tibia", "left", tibia.origin_mm, tibia.axes), knee)


@pytest.mark.realdata
def test_opensim_knees_both_sides(shared_data, opensim_example):
    """Delp's knee turns about the femur's z; Rajagopal's couples rotations; left mirrors right."""
    models = {"subject01": shared_data / "opensim_gait10dof18musc" / "subject01.osim",
              "gait2392": opensim_example("gait2392") / "subject01_simbody.osim",
              "hamner": opensim_example("hamner2010") / "subject02_registered.osim",
              "rajagopal": opensim_example("rajagopal2015") / "subject_scaled_walk.osim"}
    mirror = np.diag([1.0, 1.0, -1.0])
    for name, path in models.items():
        right, left = model_knee(path, side="right"), model_knee(path, side="left")
        assert right.femur_body.endswith("_r") and left.tibia_body.endswith("_l"), name
        # mirror images (the models are symmetric): points mirror, the right-pointing axis keeps +z
        assert np.allclose(left.center_mm, mirror @ right.center_mm, atol=1e-6), name
        # a direction mirrors to (x, y, −z) and is turned to point right again: (−x, −y, z)
        assert np.allclose(left.flexion_axis, -(mirror @ right.flexion_axis), atol=1e-9), name
        assert np.allclose(left.flexion_deg, right.flexion_deg, atol=1e-6), name
        assert right.flexion_deg[0] <= 0 and right.flexion_deg[-1] >= 90, name
        if name == "rajagopal":
            # the walker knee turns about an axis 6° from the femur's z that wanders 11° over 0–90°
            assert 4 < np.degrees(np.arccos(right.flexion_axis[2])) < 8
            assert 8 < right.axis_spread_deg < 14
            assert right.joint == "walker_knee_r"
        else:
            assert np.allclose(right.flexion_axis, [0, 0, 1], atol=1e-9), name
            assert right.axis_spread_deg < 1e-6, name
            # Delp's rolling knee: its finite axes wander 2–3 mm about the mean
            assert 1.5 < right.axis_offset_mm < 3.5, name
            assert -480 < right.center_mm[1] < -400 and abs(right.center_mm[2]) < 1e-9, name


def test_model_knee_bad_input(shared_data):
    model = shared_data / "opensim_gait10dof18musc" / "subject01.osim"
    with pytest.raises(InputError, match="knee_l is a left knee, not a right one"):
        model_knee(model, side="right", joint="knee_l")
    with pytest.raises(InputError, match="no joint 'knee'"):
        model_knee(model, side="right", joint="knee")
    with pytest.raises(InputError, match="hangs 3 joints below ground .*Is ankle_r the knee"):
        model_knee(model, side="right", joint="ankle_r")   # a 1-DOF joint that flexes 0-90° too
    with pytest.raises(InputError, match="no coordinate 'hip_flexion_r'"):
        model_knee(model, side="right", coordinate="hip_flexion_r")


@pytest.fixture(scope="module")
def mri_frames(shared_data):
    from articular.pipelines.knee_frames import knee_frames

    s = knee_frames(shared_data.joinpath(*LABEL_MAP), side="right")

    def frame(d):
        return AnatomicalFrame(d["bone"], d["side"], np.array(d["origin_mm"]),
                               np.c_[d["anterior"], d["superior"], d["right"]], d["landmarks_mm"], d["fit"])

    return frame(s["femur"]), frame(s["tibia"]), s["knee_angles"]


@pytest.mark.realdata
def test_mri_knee_into_opensim_models(mri_frames, shared_data, opensim_example):
    """Measured: MRI shaft +6.2° lateral of the mechanical axis in Delp's models (anatomical 5–7°);
    the tibia's long axis (from the plateau: a knee MRI's tibial shaft is too short) 4.0° from
    the model's, which is the scan's adduction (Delp's knee has none); Rajagopal's tilted mean
    axis adds 4° to the femur (10.5°) and 4.5° to the tibia (8.5°)."""
    F, T, angles = mri_frames
    for path in (shared_data / "opensim_gait10dof18musc" / "subject01.osim",
                 opensim_example("gait2392") / "subject01_simbody.osim",
                 opensim_example("hamner2010") / "subject02_registered.osim"):
        r = register_knee(F, T, model_knee(path, side="right"))
        assert 5.0 < r.femur_frontal_deg < 7.5
        assert r.scan_flexion_deg == pytest.approx(angles["flexion_deg"], abs=1e-9)
        assert r.tibia_axis_deg == pytest.approx(abs(angles["adduction_deg"]), abs=0.2)
        assert r.tibia_rotation_deg == pytest.approx(angles["internal_rotation_deg"], abs=0.5)
        # the MRI knee centre lands on the model's
        Mf = model_knee(path, side="right").femoral_frame
        assert np.allclose(r.femur_to_model[:3, :3] @ F.origin_mm + r.femur_to_model[:3, 3], Mf.origin_mm, atol=1e-9)
    r = register_knee(F, T, model_knee(opensim_example("rajagopal2015") / "subject_scaled_walk.osim", side="right"))
    assert 8.0 < r.femur_frontal_deg < 12.0 and 6.0 < r.tibia_axis_deg < 11.0


@pytest.mark.realdata
def test_the_check_against_the_models_femur_mesh_is_independent(mri_frames, shared_data):
    """subject01's femur_r.vtp (908 faces, scaled 1.147): its own shaft lies 6.6° lateral of the
    model's mechanical axis — the MRI's 6.2°, measured on another person's bone; its condyle
    centres lie 11 mm anterior of the model's kinematic knee centre (Delp's knee rolls), which is
    most of the ICP correction (measured 6.2°, 9.5 mm; RMS 2.3 mm)."""
    from articular.geometry.segmentation import extract_label
    from articular.io.labelmap import read_label_map
    from articular.pipelines.knee_in_model import check_against_model_meshes

    F, T, _ = mri_frames
    knee = model_knee(shared_data / "opensim_gait10dof18musc" / "subject01.osim", side="right")
    r = register_knee(F, T, knee)
    lm = read_label_map(shared_data.joinpath(*LABEL_MAP))
    bones = [extract_label(lm, lab, target_faces=20_000).surface for lab in (5, 6)]
    meshes, checks = check_against_model_meshes(knee, r, *bones)
    c = checks["femur"]
    assert abs(c["mesh_shaft_frontal_deg"] - r.femur_frontal_deg) < 1.5
    assert abs(c["mesh_shaft_sagittal_deg"]) < 3.0
    assert 8.0 < c["mesh_knee_center_in_model_frame_mm"][0] < 15.0
    assert c["mesh_flexion_axis_angle_deg"] < 10.0  # the coarse mesh's condyles (7.2° from the model's z)
    assert c["icp_rotation_deg"] < 10.0 and c["icp_translation_mm"] < 14.0 and c["surface_rms_mm"] < 3.5
    # sizes: this subject's knee and the scaled generic one agree within 15 %
    assert 0.85 < c["size_ratio_model_to_mri"] < 1.15
    assert 0.8 < checks["tibia"]["size_ratio_model_to_mri"] < 1.1
    assert meshes["femur"].n_faces == 908
