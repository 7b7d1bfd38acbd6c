"""User meshes registered to the model's body frames reproduce the parametric-hip contact."""

from __future__ import annotations

import csv
import numpy as np
import pytest
import trimesh

from articular.errors import InputError
from articular.geometry.hip import parametric_hip
from articular.geometry.registration import register_landmarks
from articular.geometry.transforms import invert, random_rigid
from articular.io.motion import read_mot
from articular.musculoskeletal.body_poses import joint_motion
from articular.pipelines.gait import load_joint_surfaces
from articular.pipelines.gait_contact import hip_contact_over_motion


@pytest.fixture(scope="module")
def scene(shared_data, tmp_path_factory):
    """The subject's hip centre, a synthetic stance load, and the parametric hip written as 'image' meshes."""
    d = shared_data / "opensim_gait10dof18musc"
    ik = read_mot(d / "reference" / "subject01_walk_IK.mot")
    jm = joint_motion(d / "subject01.osim", ik.between(0.6, 0.95), "hip_r")
    n = len(jm.time_s)
    bw = 72.6 * 9.80665
    mag = bw * (0.5 + 2.0 * np.sin(np.linspace(0, np.pi, n)) ** 2)
    force = np.column_stack([0.1 * mag, -mag, -0.3 * mag])  # on the femur: inferior, medial
    hip = parametric_hip(center_mm=jm.center_mm, n_rings=40, femoral_thickness_mm=(1.6, 1.6), acetabular_thickness_mm=(1.5, 1.5))
    tmp = tmp_path_factory.mktemp("meshes")
    to_image = {"femoral": random_rigid(21), "acetabular": random_rigid(22)}
    femur_frame = hip.femoral.transformed(invert(jm.child_in_parent))  # pelvis → femur body frame
    rows = []
    for which, body_surface in (("femoral", femur_frame), ("acetabular", hip.acetabular)):
        image = body_surface.transformed(to_image[which])
        trimesh.Trimesh(image.vertices, image.faces, process=False).export(tmp / f"{which}.ply")
        for i, v in enumerate(np.linspace(0, len(body_surface.vertices) - 1, 5).astype(int)):
            rows.append({"surface": which, "name": f"p{i}", **{f"mesh_{a}": image.vertices[v, k] for k, a in enumerate("xyz")},
                         **{f"body_{a}": body_surface.vertices[v, k] for k, a in enumerate("xyz")}})
    with open(tmp / "landmarks.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return jm, force, bw, tmp


def test_registered_meshes_match_the_parametric_hip(scene):
    jm, force, bw, tmp = scene
    surfaces = load_joint_surfaces(tmp / "femoral.ply", tmp / "acetabular.ply", tmp / "landmarks.csv",
                                   femoral_thickness_mm=1.6, acetabular_thickness_mm=1.5)
    for which in ("femoral", "acetabular"):
        assert surfaces.registration[which]["rms_mm"] < 1e-6
    user = hip_contact_over_motion(jm, force, body_weight_N=bw, surfaces=surfaces)
    ref = hip_contact_over_motion(jm, force, body_weight_N=bw, femoral_thickness_mm=(1.6, 1.6), acetabular_thickness_mm=(1.5, 1.5))
    assert user.info["geometry"] == "user meshes"
    for key in ("acetabular_peak_pressure_MPa", "acetabular_contact_area_mm2", "contact_force_N"):
        np.testing.assert_allclose(user.columns[key], ref.columns[key], rtol=2e-3, err_msg=key)


def test_landmark_registration_error_and_bad_landmarks(tmp_path):
    rng = np.random.default_rng(2)
    body = rng.uniform(-30, 30, (6, 3))
    T = random_rigid(5)
    mesh = body @ T[:3, :3].T + T[:3, 3] + rng.normal(0, 0.5, (6, 3))  # 0.5 mm picking noise
    reg = register_landmarks(mesh, body)
    assert 0.2 < reg.rms_mm < 1.0 and reg.max_mm >= reg.rms_mm
    with pytest.raises(InputError, match="at least 3"):
        register_landmarks(mesh[:2], body[:2])
    with pytest.raises(InputError, match="collinear"):
        line = np.outer(np.arange(4.0), [1.0, 2.0, 3.0])
        register_landmarks(line, line)
    bad = tmp_path / "bad.csv"
    bad.write_text("surface,name,mesh_x,mesh_y\nfemoral,a,1,2\n")
    with pytest.raises(InputError, match="landmark columns"):
        load_joint_surfaces(tmp_path / "f.ply", tmp_path / "a.ply", bad)
