"""``articular knee-frames`` on the knee MRI, as a user runs it."""

import json
import subprocess
import sys

import numpy as np
import pytest

CLI = [sys.executable, "-m", "articular.cli.main", "knee-frames"]
MRI = ("knee_mri", "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd")


def test_knee_frames_cli_writes_frames_angles_and_figure(shared_data, tmp_path):
    """With ``--model`` (subject01, whose Geometry folder holds its femur and tibia meshes)."""
    model = shared_data / "opensim_gait10dof18musc" / "subject01.osim"
    p = subprocess.run([*CLI, str(shared_data.joinpath(*MRI)), "--side", "right", "--out", str(tmp_path), "--json",
                        "--model", str(model), "--ligaments", str(shared_data / "jam_lenhart2015" / "lenhart2015.osim")],
                       capture_output=True, text=True, timeout=300, check=False)
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary == json.loads((tmp_path / "knee_frames.json").read_text())
    assert (tmp_path / "knee_frames.png").stat().st_size > 20_000
    # plateau centres from the cartilage labels (2 medial, 3 lateral: data README)
    tib = summary["tibia"]
    assert tib["fit"]["plateau_centres_from"] == "given"
    # LPS: +x is the patient's left, i.e. medial for this right knee
    assert tib["landmarks_mm"]["medial_plateau_center"][0] > tib["landmarks_mm"]["lateral_plateau_center"][0]
    assert summary["femur"]["right"][0] < -0.9      # subject's right is −x in LPS
    assert -5 < summary["knee_angles"]["flexion_deg"] < 15
    # Lenhart's ligaments on this knee: their ends on its bones, the table written
    lg = summary["ligaments"]
    assert lg["attachment_to_bone_mm"]["femoral_median"] < 2.0 and lg["attachment_to_bone_mm"]["tibial_median"] < 2.5
    assert {"ACLam", "ACLpl", "PCLal", "PCLpm", "MCLs", "LCL"} <= set(lg["families"])
    rows = (tmp_path / "ligaments.csv").read_text().splitlines()
    assert rows[0].startswith("bundle,family,femoral_x_mm") and len(rows) == 1 + sum(
        f["bundles"] for f in lg["families"].values())
    # both slack definitions: Lenhart's scaled, and the one the stance uses (his reference strain as scanned)
    import csv

    table = list(csv.DictReader((tmp_path / "ligaments.csv").open()))
    for r in table:
        length = np.linalg.norm([float(r[f"femoral_{a}_mm"]) - float(r[f"tibial_{a}_mm"]) for a in "xyz"])
        # the CSV keeps 6 significant digits: ends to ~1e-4 mm, strain to ~1e-7
        assert float(r["slack_at_scan_mm"]) == pytest.approx(length / (1 + float(r["reference_strain"])), abs=2e-3)
    # the model block: the knee read from knee_r, the registration and its check on the meshes
    m = summary["model"]
    assert m["knee"]["joint"] == "knee_r" and m["knee"]["coordinate"] == "knee_angle_r"
    assert 5 < m["registration"]["femur_frontal_deg"] < 7.5
    assert {"icp_rotation_deg", "surface_rms_mm"} <= set(m["mesh_checks"]["femur"])
    assert (tmp_path / "knee_in_model.png").stat().st_size > 20_000
    # the bones in the body frames, in metres (OpenSim's unit), where the registration puts them
    from articular.io.surfaces import read_surface

    femur = read_surface(tmp_path / "mri_femur_in_femur_r.vtp", units="m")
    assert np.ptp(femur.vertices, axis=0).max() < 150           # mm after conversion: a distal femur
    centre = np.asarray(m["knee"]["center_mm"])
    assert np.linalg.norm(femur.vertices.mean(0) - centre) < 40  # around the model's knee centre
    tibia = read_surface(tmp_path / "mri_tibia_in_tibia_r.vtp", units="m")
    assert tibia.vertices[:, 1].max() < 0 < femur.vertices[:, 1].max() - centre[1]  # below its body's origin
    # the articular cartilage in the body frames, with thickness; the tibial one on top of its bone
    from articular.io.surfaces import read_vtp_fields

    tib_cart, fields = read_vtp_fields(tmp_path / "mri_tibial_cartilage_in_tibia_r.vtp")
    assert set(fields) >= {"thickness_mm", "medial"} and 1.5 < np.median(fields["thickness_mm"]) < 3.5
    from scipy.spatial import cKDTree

    gap, _ = cKDTree(tibia.vertices).query(tib_cart.centroids * 1000)  # the cartilage lies on its bone (mm)
    assert np.median(gap) < 4.0 and tib_cart.centroids[:, 1].mean() * 1000 > tibia.vertices[:, 1].mean()
    medial = fields["medial"] == 1
    assert tib_cart.centroids[medial, 2].mean() < tib_cart.centroids[~medial, 2].mean()  # medial is −z (right knee)
    fem_cart, fields = read_vtp_fields(tmp_path / "mri_femoral_cartilage_in_femur_r.vtp")
    assert 1.5 < np.median(fields["thickness_mm"]) < 3.5 and fem_cart.n_faces > 10_000


@pytest.mark.parametrize("args, message", [
    (["--side", "left"], "left leg|right knee"),
    (["--side", "right", "--model", "MODEL", "--joint", "knee_l"], "knee_l is a left knee, not a right one"),
    (["--side", "right", "--model", "missing.osim"], "no such OpenSim model file"),
    (["--side", "right", "--ligaments", "missing.osim"], "--ligaments missing.osim: no such file"),
    (["--side", "right", "--tibia", "11"], "label"),
    (["--side", "right", "--tibial-cartilage", "2"], "two different labels"),
    (["--side", "right", "--tibial-cartilage", "2,2"], "two different labels"),
    (["--side", "R"], "--side: expected right or left"),
])
def test_knee_frames_bad_input(shared_data, tmp_path, args, message):
    model = shared_data / "opensim_gait10dof18musc" / "subject01.osim"
    args = [str(model) if a == "MODEL" else a for a in args]
    p = subprocess.run([*CLI, str(shared_data.joinpath(*MRI)), *args], capture_output=True, text=True, timeout=300, check=False)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    import re

    assert re.search(message, p.stderr), p.stderr


def test_a_flipped_image_axis_is_blamed_on_the_orientation(shared_data):
    """The MRI with one space direction negated: the tibia's shaft lies the other way, and the
    message says the image's orientation, not the segmentation, is the likely fault."""
    from articular.errors import InputError
    from articular.io.labelmap import LabelMap, read_label_map
    from articular.pipelines.knee_frames import knee_frames

    lm = read_label_map(shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd")
    flipped = LabelMap(lm.labels, lm.affine @ np.diag([1.0, -1.0, 1.0, 1.0]), None, lm.frame)
    with pytest.raises(InputError, match=r"the other way: the image's orientation .* more likely than the segmentation"):
        knee_frames(flipped, side="right")
