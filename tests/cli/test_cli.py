"""The CLI end to end, in a subprocess, as users run it."""

import json
import re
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


def test_contact_warnings_are_said_once(files):
    """A load component on a held axis is warned about once on stderr (it was printed twice: by the log and by
    the CLI's list of the report's warnings)."""
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2",
            "--load-a", "10,0,-300", "--free", "z")
    assert p.stderr.count("held axes") == 1, p.stderr


def test_contact_translate_json_and_regions(files):
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2", "--translate-a", "0,0,-0.3",
            "--region-plane", "0,0,0,1,0,0", "--json")
    r = json.loads(p.stdout)
    assert r["force_N"][2] < 0 and r["max_depth_mm"] == pytest.approx(0.3, abs=0.01)
    left, right = r["regions"]["negative_side"], r["regions"]["positive_side"]
    assert left["force_N"][2] == pytest.approx(right["force_N"][2], rel=0.05)


def test_contact_facing_rule_option(files):
    """``--max-normal-angle``: the ball's contact ring lies within ≈ 10° of the plane (R 20 mm, 0.3 mm deep), so a
    45° rule changes nothing; a 5° rule drops the ring's outer faces and the force falls; 0° is refused by name."""
    args = ["contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2", "--translate-a",
            "0,0,-0.3", "--json"]
    default = json.loads(run(*args).stdout)
    wide = json.loads(run(*args, "--max-normal-angle", "45").stdout)
    narrow = json.loads(run(*args, "--max-normal-angle", "5").stdout)
    assert wide["model"]["max_normal_angle_deg"] == 45.0 and default["model"]["max_normal_angle_deg"] == 90.0
    assert wide["force_N"] == default["force_N"]
    assert 0.0 < -narrow["force_N"][2] < 0.9 * -default["force_N"][2]
    p = run(*args, "--max-normal-angle", "0", check=False)
    assert p.returncode == 2 and "--max-normal-angle" in p.stderr and "Traceback" not in p.stderr


def test_contact_errors_are_messages_not_tracebacks(files):
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--load-a", "0,0,-300", check=False)
    assert p.returncode == 2 and "--thickness-b" in p.stderr and "Traceback" not in p.stderr
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2", "--translate-a", "0,0,5", check=False)
    assert p.returncode == 2 and "do not touch" in p.stderr
    p = run("contact", files / "ball.stl", files / "plane.ply", "--units", "m", "--rigid-a", "--thickness-b", "2", check=False)
    assert p.returncode == 2 and "looks like millimetres" in p.stderr


def _frame_json(path, axes, origin, side="right"):
    d = {"bone": "tibia", "side": side, "origin_mm": list(origin), "anterior": list(axes[:, 0]),
         "superior": list(axes[:, 1]), "right": list(axes[:, 2])}
    path.write_text(json.dumps({"tibia": d, "femur": {**d, "bone": "femur"}}))
    return path


def test_contact_in_an_anatomical_frame_is_the_same_physics(files, tmp_path):
    """The scene solve (load −z, z free) seen in a frame whose superior is +z and whose anterior
    is turned 30° in the plane: same force, area and peak; vectors rotated into the frame."""
    c, s_ = np.cos(np.radians(30)), np.sin(np.radians(30))
    axes = np.array([[c, 0.0, s_], [s_, 0.0, -c], [0.0, 1.0, 0.0]])  # columns: anterior, superior, right
    assert np.allclose(np.cross(axes[:, 0], axes[:, 1]), axes[:, 2])
    origin = np.array([3.0, -2.0, 1.0])
    frame = _frame_json(tmp_path / "knee_frames.json", axes, origin)
    common = ["contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2"]
    scene = json.loads(run(*common, "--load-a", "0,0,-300", "--free", "z", "--json").stdout)
    named = json.loads(run(*common, "--frame", frame, "--load-a", "inferior=300", "--free", "superior",
                           "--json").stdout)
    # solver tolerance: both converge to |residual| < 1e-3 of the load
    np.testing.assert_allclose(named["force_N"], axes.T @ np.asarray(scene["force_N"]), atol=0.3)
    assert named["contact_area_mm2"] == pytest.approx(scene["contact_area_mm2"], rel=1e-3)
    assert named["peak_pressure_MPa"] == pytest.approx(scene["peak_pressure_MPa"], rel=1e-3)
    np.testing.assert_allclose(named["center_of_pressure_mm"],
                               axes.T @ (np.asarray(scene["center_of_pressure_mm"]) - origin), atol=0.05)
    # with --frame the region plane is in the frame's coordinates: a plane through the centre of
    # pressure, normal to the frame's anterior axis, splits the load into two nonzero halves
    cop = named["center_of_pressure_mm"]
    split = json.loads(run(*common, "--frame", frame, "--load-a", "inferior=300", "--free", "superior",
                           "--region-plane", f"{cop[0]},{cop[1]},{cop[2]},1,0,0", "--json").stdout)
    halves = [split["regions"][k]["force_N"][1] for k in ("negative_side", "positive_side")]
    assert min(halves) < -50 and sum(halves) == pytest.approx(-300.0, abs=0.5)
    # the same with the frame's letters: y is superior
    letters = json.loads(run(*common, "--frame", f"{frame}:tibia", "--load-a", "0,-300,0", "--free", "y",
                             "--json").stdout)
    assert letters["peak_pressure_MPa"] == pytest.approx(named["peak_pressure_MPa"], rel=1e-9)


@pytest.mark.parametrize("args, message", [
    (["--load-a", "inferior=300"], "names anatomical directions: give --frame"),
    (["--load-a", "0,0,-300", "--free", "superior"], "need --frame"),
    (["--frame", "FRAME", "--load-a", "upward=300"], "expected one of anterior, posterior, superior"),
    (["--frame", "FRAME", "--load-a", "inferior=300,superior=20"], "lie on one axis"),
    (["--frame", "FRAME", "--load-a", "inferior"], "DIRECTION=VALUE"),
    (["--frame", "missing.json", "--load-a", "inferior=300"], "no such file"),
    (["--frame", "FRAME:patella", "--load-a", "inferior=300"], "must be tibia or femur, got 'patella'"),
    (["--frame", "BADFRAME", "--load-a", "inferior=300"], "orthonormal"),
    (["--frame", "FRAME", "--load-a", "inferior=300,inferior=5"], "'inferior' is given twice"),
    (["--frame", "FRAME", "--load-a", "inferior=nan"], "is not a finite number"),
    (["--load-a", "0,0,inf"], "not a finite number"),
    (["--frame", "TMPDIR", "--load-a", "inferior=300"], "cannot be read as a knee_frames.json"),
    (["--frame", "FRAME:TIBIA", "--load-a", "inferior=300"], "must be tibia or femur, got 'TIBIA'"),
    (["--frame", "FRAME", "--free", "superior"], "give --load-a too"),
    (["--frame", "FRAME", "--load-a", "inferior=300", "--free", ","], "name at least one free axis"),
])
def test_anatomical_terms_bad_input(files, tmp_path, args, message):
    frame = _frame_json(tmp_path / "kf.json", np.eye(3), np.zeros(3))
    bad = _frame_json(tmp_path / "bad.json", np.diag([1.0, 1.0, 2.0]), np.zeros(3))
    args = [str(a).replace("BADFRAME", str(bad)).replace("FRAME", str(frame)).replace("TMPDIR", str(tmp_path))
            for a in args]
    p = run("contact", files / "ball.stl", files / "plane.ply", "--rigid-a", "--thickness-b", "2", *args, check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    flat = " ".join(re.sub("[│╭╮╰╯─]", " ", p.stderr).split())  # typer's box wraps long messages
    assert message in flat, p.stderr


def test_example_json(tmp_path):
    p = run("example", "--out", tmp_path / "hip", "--frames", "5", "--json")
    r = json.loads(p.stdout)
    assert r["frames"] == 5 and r["peak_pressure_MPa"] > 0
    assert (tmp_path / "hip" / "pressure_peak_frame.png").is_file()


def test_segment_real_label_map(shared_data, tmp_path):
    nrrd = shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
    p = run("segment", nrrd, "-l", "2", "--target-faces", "5000", "--out", tmp_path, "--json")
    (row,) = json.loads(p.stdout)
    assert row["faces"] == pytest.approx(5000, rel=0.05)
    assert abs(row["volume_change_percent"]) < 2.0
    assert (tmp_path / "label2.ply").is_file()
    p = run("segment", nrrd, "-l", "12", "--out", tmp_path, check=False)
    assert p.returncode == 2 and "label 12 does not occur" in p.stderr and "labels present" in p.stderr


def test_contact_from_segmented_knee_with_bones(shared_data, tmp_path):
    """Closed cartilage volumes + bones from the MRI: split, per-face thickness, a solve along the tibia's axis.

    The load and the free axis are named anatomically in the tibia's frame (knee-frames):
    the medial tibial cartilage (label 2) must then carry its centre of pressure on the medial
    side (−z of a right tibia), the lateral (label 3) on the lateral side, within the plateau
    (|x| < 20 mm of the plateau centres). Measured: medial 5.94 MPa, 292 mm², centre of
    pressure 18.4 mm medial; lateral 7.22 MPa, 195 mm², 14.8 mm lateral. The lateral case failed before the
    orientation check looked only where the surfaces meet: over the whole femoral cartilage
    the lateral compartment "saw" reversed normals, flipped them, and no equilibrium was found."""
    nrrd = shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
    run("segment", nrrd, "-l", "1", "-l", "2", "-l", "3", "--target-faces", "20000", "--out", tmp_path)
    run("segment", nrrd, "-l", "5", "-l", "6", "--target-faces", "100000", "--out", tmp_path)
    run("knee-frames", nrrd, "--side", "right", "--out", tmp_path / "frames")
    p = run("contact", tmp_path / "label1.ply", tmp_path / "label2.ply", "--bone-a", tmp_path / "label5.ply",
            "--bone-b", tmp_path / "label6.ply", "--frame", f"{tmp_path / 'frames' / 'knee_frames.json'}:tibia",
            "--load-a", "inferior=700", "--free", "superior", "--json")
    r = json.loads(p.stdout)
    assert r["coordinates"]["frame"].startswith("right tibia's anatomical frame")
    assert r["force_N"][1] == pytest.approx(-700.0, rel=2e-3)
    cop = r["center_of_pressure_mm"]
    assert cop[2] < -5.0 and abs(cop[0]) < 20.0
    p = run("contact", tmp_path / "label1.ply", tmp_path / "label3.ply", "--bone-a", tmp_path / "label5.ply",
            "--bone-b", tmp_path / "label6.ply", "--frame", f"{tmp_path / 'frames' / 'knee_frames.json'}:tibia",
            "--load-a", "inferior=700", "--free", "superior", "--json")
    lat = json.loads(p.stdout)
    assert not lat["surfaces"]["a"]["normals_flipped"] and not lat["surfaces"]["b"]["normals_flipped"]
    assert lat["force_N"][1] == pytest.approx(-700.0, rel=2e-3)
    assert lat["center_of_pressure_mm"][2] > 5.0 and abs(lat["center_of_pressure_mm"][0]) < 20.0
    a = r["surfaces"]["a"]
    assert a["split_from_closed_volume"] and 1.5 < a["thickness_mean_mm"] < 3.0
    assert a["faces_without_thickness"] < 0.05 * a["faces"]
    assert 50.0 < r["contact_area_mm2"] < 1000.0 and 1.0 < r["peak_pressure_MPa"] < 20.0
