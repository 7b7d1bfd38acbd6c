"""Hostile and careless input, class by class: each gets a message naming the input and the fix.

Never a traceback, never a silent wrong result, never unbounded memory, never work done before
a bad ``--out`` is noticed. The commands run in-process (typer's runner) to keep this fast; a
bad input must fail within seconds, before any computation. Code execution through study files
is covered in ``tests/studies/test_registry.py``; orphaned workers after ``kill -9`` in
``tests/studies/test_store.py``.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import nrrd
import numpy as np
import pytest
from typer.testing import CliRunner

from articular.cli.main import app
from articular.errors import InputError
from articular.geometry.primitives import plane_grid, spherical_cap
from articular.geometry.transforms import rotation_matrix, translation

GAIT = "opensim_gait10dof18musc"
#: A refused input answers well before any real computation would end (CI machines are slow).
FAST_S = 20.0


def cli(*args: object) -> tuple[int, str]:
    """Run the CLI in-process; return (exit code, stdout + stderr), failing on a traceback."""
    t0 = time.perf_counter()
    r = CliRunner().invoke(app, [str(a) for a in args])
    wall = time.perf_counter() - t0
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"traceback instead of a message for {args}: {r.exception!r}\n{r.output}")
    assert wall < FAST_S, f"{args} took {wall:.1f} s to refuse"
    return r.exit_code, r.output


@pytest.fixture(scope="module")
def surfaces(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("hostile")
    ball = spherical_cap(20.0, 25.0, 30).transformed(translation([0, 0, 20.0]) @ rotation_matrix([1, 0, 0], np.pi))
    ball.to_trimesh().export(d / "ball.stl")
    plane_grid(30.0, 40).to_trimesh().export(d / "plane.ply")
    labels = np.zeros((24, 24, 24), np.uint8)
    labels[6:18, 6:18, 6:18] = 3
    nrrd.write(str(d / "labels.nrrd"), labels, {"space": "left-posterior-superior",
                                                "space directions": np.eye(3) * 0.5, "space origin": np.zeros(3)})
    (d / "a_file").write_text("not a folder\n")
    return d


# ------------------------------------------------------------------ output folders, before compute
def _commands(d: Path, out: Path, gait: Path) -> dict[str, list]:
    return {
        "example": ["example", "--out", out, "--frames", "3"],
        "contact": ["contact", d / "ball.stl", d / "plane.ply", "--rigid-a", "--thickness-b", "2",
                    "--translate-a", "0,0,-0.3", "--out", out],
        "segment": ["segment", d / "labels.nrrd", "-l", "3", "--out", out],
        "indent": ["indent", Path(__file__).parents[2] / "docs" / "indent_example.toml", "--out", out],
        "knee-variability": ["knee-variability", "--curves", "packaged", "--out", out],
        "study report": ["study", "report", d / "missing.toml", "--out", out],
        "gait": ["gait", gait / "subject01.osim", gait / "subject01_walk.trc", gait / "subject01_walk_grf.mot",
                 "--grf-setup", gait / "subject01_walk_grf.xml", "--out", out],
    }


@pytest.mark.parametrize("where", ["a file", "under a file", "not writable", "marked read-only"])
@pytest.mark.parametrize("command", ["example", "contact", "segment", "indent", "knee-variability",
                                     "study report", "gait"])
def test_bad_output_folder_is_named_before_any_work(surfaces, shared_data, command, where):
    locked = surfaces / "locked"  # mode 555, like the shared data folder: root could write, articular must not
    locked.mkdir(exist_ok=True)
    locked.chmod(0o555)
    out = {"a file": surfaces / "a_file", "under a file": surfaces / "a_file" / "results",
           "not writable": Path("/proc/articular-results"),  # /proc refuses new files, even to root
           "marked read-only": locked / "results"}[where]
    code, text = cli(*_commands(surfaces, out, shared_data / GAIT)[command])
    assert code == 2, text
    assert str(out) in text and any(w in text for w in ("not a folder", "not writable", "read-only")), text
    assert not (locked / "results").exists()


# ------------------------------------------------------------------ silent wrong results
def test_load_on_a_held_axis_reports_the_support_force(surfaces):
    from articular.pipelines.contact_analysis import analyse_contact

    r = analyse_contact(surfaces / "ball.stl", surfaces / "plane.ply", rigid_a=True, thickness_b_mm=2.0,
                        load_a_N=[50.0, 0.0, -300.0], free_translations=(False, False, True))
    assert r["warnings"] and "held axes (x 50 N)" in r["warnings"][0]
    # the contact carries z; the support carries the 50 N along x (frictionless contact: no x force)
    assert r["support_force_N"][0] == pytest.approx(-50.0, abs=0.5)
    assert r["support_force_N"][2] == 0.0 and r["force_N"][2] == pytest.approx(-300.0, rel=2e-3)


def test_free_axes_carry_the_whole_load_without_warning(surfaces):
    from articular.pipelines.contact_analysis import analyse_contact

    r = analyse_contact(surfaces / "ball.stl", surfaces / "plane.ply", rigid_a=True, thickness_b_mm=2.0,
                        load_a_N=[0.0, 0.0, -300.0], free_translations=(False, False, True))
    assert r["warnings"] == [] and np.allclose(r["support_force_N"], 0.0)


@pytest.mark.parametrize("nu", ["0.4995", "0.499", "0.5", "nan"])
def test_poisson_ratio_at_incompressibility_is_refused(surfaces, nu):
    code, text = cli("contact", surfaces / "ball.stl", surfaces / "plane.ply", "--rigid-a", "--thickness-b", "2",
                     "--translate-a", "0,0,-0.3", "--poisson", nu)
    assert code == 2 and "poisson" in text, text


def test_poisson_ratio_just_inside_the_limit_runs(surfaces):
    code, text = cli("contact", surfaces / "ball.stl", surfaces / "plane.ply", "--rigid-a", "--thickness-b", "2",
                     "--translate-a", "0,0,-0.3", "--poisson", "0.4985")
    assert code == 0, text


@pytest.mark.parametrize("option,value,match", [
    ("--head-radius", "-25", "head_radius_mm"), ("--head-radius", "0", "head_radius_mm"),
    ("--head-radius", "2", "femoral_thickness_mm"), ("--poisson", "0.4999", "poisson"),
    ("--modulus", "-10", "modulus"), ("--frames", "1", "--frames"), ("--maps-at", "150", "--maps-at"),
])
def test_gait_options_are_checked_before_opensim_runs(shared_data, tmp_path, option, value, match):
    g = shared_data / GAIT
    code, text = cli("gait", g / "subject01.osim", g / "subject01_walk.trc", g / "subject01_walk_grf.mot",
                     "--grf-setup", g / "subject01_walk_grf.xml", "--out", tmp_path / "out", option, value)
    assert code == 2 and match in text, text
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("make,option,match", [
    (lambda d: d / "subject01_walk_grf.mot", "--ik", r"kinematics lack model coordinate\(s\)"),  # a GRF as IK
    (lambda d: d / "subject01_walk.trc", "--ik", "subject01_walk.trc"),  # markers as IK
    (lambda d: d / "walk_Setup_IK.xml", "--so-setup", "no <AnalyzeTool> element"),  # an IK setup as SO setup
])
def test_gait_user_kinematics_and_so_setup_are_checked(shared_data, tmp_path, make, option, match):
    """--ik and --so-setup files of the wrong kind: exit 2, a message naming the file, no traceback."""
    g = shared_data / GAIT
    code, text = cli("gait", g / "subject01.osim", g / "subject01_walk.trc", g / "subject01_walk_grf.mot",
                     "--grf-setup", g / "subject01_walk_grf.xml", "--out", tmp_path / "out", option, make(g))
    assert code == 2 and re.search(match, text), text
    assert "Traceback" not in text


def test_background_label_is_refused(surfaces, tmp_path):
    code, text = cli("segment", surfaces / "labels.nrrd", "-l", "3", "-l", "0", "--out", tmp_path / "s")
    assert code == 2 and "label 0 is the background" in text and "labels present: [3]" in text
    assert not (tmp_path / "s").exists()  # label 3 was not extracted first


def test_knee_variability_with_one_group_is_refused(tmp_path):
    from importlib import resources

    packaged = resources.files("articular.examples") / "data" / "knee_stage1_curves.csv"
    lines = packaged.read_text().splitlines()
    healthy = [ln for ln in lines if not ln.startswith("oa,")]
    (tmp_path / "healthy.csv").write_text("\n".join(healthy) + "\n")
    code, text = cli("knee-variability", "--curves", tmp_path / "healthy.csv", "--out", tmp_path / "out")
    assert code == 2 and "no oa curves" in text and "combined" in text, text
    assert not (tmp_path / "out").exists()


def test_nan_evaluator_output_is_a_failed_row(tmp_path, monkeypatch):
    from articular.studies import parse_study, registry, run_study
    from articular.studies.registry import register_evaluator
    from articular.studies.store import StudyStore

    (tmp_path / "nan_model_xyz.py").write_text(
        "def evaluate(p):\n    return {'y': float('nan') if p['x'] > 0.5 else p['x']}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_REGISTERED", {})
    register_evaluator("nan_model", "nan_model_xyz:evaluate")
    spec = parse_study('[study]\nevaluator = "nan_model"\n[parameters]\nx = { uniform = [0.0, 1.0] }\n'
                       '[design]\ntype = "sobol"\nn = 8\n')
    s = run_study(spec, tmp_path / "s.sqlite", workers=1, progress=False)
    assert s.rows_failed > 0 and s.rows_done + s.rows_failed == 8
    with StudyStore(tmp_path / "s.sqlite", readonly=True) as st:
        failed = [r for r in st.rows() if r["status"] == "failed"]
        assert all("not finite" in r["error"] for r in failed)
        assert all(r["outputs"]["y"] <= 0.5 for r in st.rows() if r["status"] == "done")


def test_marker_units_contradicting_the_header(shared_data, tmp_path):
    from articular.io.motion import read_trc

    text = (shared_data / GAIT / "subject01_walk.trc").read_text().splitlines()
    text[2] = text[2].replace("\tmm\t", "\tm\t")
    (tmp_path / "m.trc").write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match=r"Units='m' \(line 3\).*look like mm"):
        read_trc(tmp_path / "m.trc")


def test_grf_in_the_wrong_unit_is_named_before_ik(shared_data, tmp_path):
    g = shared_data / GAIT
    lines = (g / "subject01_walk_grf.mot").read_text().splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    head = lines[end + 1].split("\t")
    force_cols = [j for j, h in enumerate(head) if "_v" in h and not h.strip().endswith(("px", "py", "pz"))]
    body = []
    for ln in lines[end + 2:]:
        cells = ln.split("\t")
        for j in force_cols:
            cells[j] = repr(float(cells[j]) * 1e6)
        body.append("\t".join(cells))
    (tmp_path / "grf.mot").write_text("\n".join(lines[:end + 2] + body) + "\n")
    code, text = cli("gait", g / "subject01.osim", g / "subject01_walk.trc", tmp_path / "grf.mot",
                     "--grf-setup", g / "subject01_walk_grf.xml", "--out", tmp_path / "out")
    assert code == 2 and "body weights" in text and "force unit" in text, text
    assert not (tmp_path / "out" / "opensim" / "ik").exists()


# ------------------------------------------------------------------ sizes before memory
@pytest.mark.parametrize("design,match", [
    ('type = "sobol"\nn = 1099511627776', "exceed the limit"),  # 2⁴⁰
    ('type = "grid"\nlevels = 3000', "exceed the limit"),  # 3000³ = 2.7·10¹⁰
    ('type = "saltelli"\nn = 1048576', "exceed the limit"),
])
def test_oversized_designs_are_refused_before_allocation(design, match):
    from articular.studies import parse_study

    text = ('[study]\nevaluator = "linear"\n[parameters]\nx1 = { uniform = [0.0, 1.0] }\n'
            'x2 = { uniform = [0.0, 1.0] }\nx3 = { uniform = [0.0, 1.0] }\n[design]\n' + design + "\n")
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=match):
        parse_study(text)
    assert time.perf_counter() - t0 < 5.0  # no design is built: milliseconds, on any machine


def test_oversized_fe_mesh_is_refused(tmp_path):
    example = (Path(__file__).parents[2] / "docs" / "indent_example.toml").read_text()
    (tmp_path / "fine.toml").write_text(example.replace("radial_size = 0.4 ", "radial_size = 1e-4"))
    code, text = cli("indent", tmp_path / "fine.toml")
    assert code == 2 and "elements (limit" in text, text
    code, text = cli("indent", Path(__file__).parents[2] / "docs" / "indent_example.toml", "--convergence",
                     "--levels", "12")
    assert code == 2 and "convergence level 11" in text, text


def test_oversized_batch_and_knee_study_are_refused(tmp_path):
    code, text = cli("indent", Path(__file__).parents[2] / "docs" / "indent_example.toml", "--sobol", 2 ** 20,
                     "--out", tmp_path / "b")
    assert code == 2 and "exceed the limit" in text, text
    code, text = cli("knee-variability", "--curves", "packaged", "--ligament-variants", 2 ** 30,
                     "--out", tmp_path / "k")
    assert code == 2 and "exceed the limit" in text, text


def test_stl_claiming_ten_million_triangles_is_refused_unread(tmp_path):
    from articular.io.surfaces import read_surface

    n = 10_000_000
    p = tmp_path / "huge.stl"
    with p.open("wb") as fh:  # a sparse file of the consistent size: nothing is written to disk
        fh.write(b"\0" * 80 + np.uint32(n).tobytes())
        fh.truncate(84 + 50 * n)
    with pytest.raises(InputError, match="10,000,000 triangles exceed the limit"):
        read_surface(p)


def test_label_map_claiming_68_billion_voxels_is_refused_from_its_header(tmp_path):
    (tmp_path / "big.nrrd").write_text("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4096 4096 4096\n"
                                       "encoding: raw\n\n")  # header only: no data is ever read
    code, text = cli("segment", tmp_path / "big.nrrd", "-l", "1", "--out", tmp_path / "s")
    assert code == 2 and "68,719,476,736 voxels exceed the limit" in text, text


# ------------------------------------------------------------------ misleading messages
def test_truncated_and_empty_stl_files_are_named(surfaces, tmp_path):
    from articular.io.surfaces import read_surface

    binary = (surfaces / "ball.stl").read_bytes()
    (tmp_path / "cut.stl").write_bytes(binary[: len(binary) // 2])
    (tmp_path / "empty.stl").write_bytes(b"")
    ascii_ = b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
    (tmp_path / "cut_ascii.stl").write_bytes(ascii_)
    with pytest.raises(InputError, match="truncated or corrupt binary STL"):
        read_surface(tmp_path / "cut.stl")
    with pytest.raises(InputError, match="empty"):
        read_surface(tmp_path / "empty.stl")
    with pytest.raises(InputError, match="truncated ASCII STL"):
        read_surface(tmp_path / "cut_ascii.stl")
    code, text = cli("contact", tmp_path / "cut.stl", surfaces / "plane.ply", "--thickness-a", "2",
                     "--thickness-b", "2", "--translate-a", "0,0,-0.3")
    assert code == 2 and "truncated" in text and "charset" not in text, text


# ------------------------------------------------------------------ paths in data files
@pytest.mark.parametrize("name", ["../../outside", "/etc/articular", "a/b", ".."])
def test_a_study_name_cannot_point_outside_the_output_folder(name, tmp_path, monkeypatch):
    """A text study's name names its results folder ./<name>_study: no path in it."""
    from articular.studies import parse_study, run_study

    monkeypatch.chdir(tmp_path)
    spec = parse_study(f'[study]\nname = "{name}"\nevaluator = "linear"\n[parameters]\nx = {{ uniform = [0.0, 1.0] }}\n'
                       '[design]\ntype = "sobol"\nn = 4\n')
    with pytest.raises(InputError, match="may hold no path"):
        run_study(spec, workers=1, progress=False)
    assert list(tmp_path.iterdir()) == [] and not (tmp_path.parent / "outside_study").exists()


def test_study_names_of_real_files_are_free(tmp_path):
    from articular.studies import load_study

    (tmp_path / "knee (v2).toml").write_text('[study]\nname = "ACL/PCL: baseline"\nevaluator = "linear"\n'
                                              '[parameters]\nx = { uniform = [0.0, 1.0] }\n[design]\ntype = "sobol"\nn = 4\n')
    assert load_study(tmp_path / "knee (v2).toml").name == "ACL/PCL: baseline"


def test_stance_past_the_kinematics_is_an_error_not_frozen_frames(shared_data, tmp_path):
    g = shared_data / GAIT
    setup = (g / "walk_Setup_IK.xml").read_text().replace("<time_range> 0 2.5</time_range>",
                                                          "<time_range> 0 1.6</time_range>")
    (tmp_path / "ik.xml").write_text(setup)  # the left stance is 1.245–2.017 s
    code, text = cli("gait", g / "subject01.osim", g / "subject01_walk.trc", g / "subject01_walk_grf.mot",
                     "--grf-setup", g / "subject01_walk_grf.xml", "--ik-setup", tmp_path / "ik.xml",
                     "--joint", "hip_l", "--out", tmp_path / "out")
    assert code == 2 and "reaches past the kinematics" in text and "0–1.6 s" in text, text


# ------------------------------------------------------------------ a second sweep (independent tester)
def test_crushed_layer_is_a_warning_and_the_outputs_are_written(surfaces, tmp_path):
    code, text = cli("contact", surfaces / "ball.stl", surfaces / "plane.ply", "--rigid-a", "--thickness-b", "2",
                     "--translate-a", "0,0,-2.5", "--out", tmp_path / "out", "--json")  # 2.5 mm into a 2 mm layer
    assert code == 0, text
    summary = __import__("json").loads((tmp_path / "out" / "summary.json").read_text())
    assert any("capped" in w for w in summary["warnings"]) and (tmp_path / "out" / "pressure.png").is_file()


@pytest.mark.parametrize("args,match", [
    (["--region-plane", "nan,0,0,1,0,0"], "region-plane point"),
    (["--region-plane", "0,0,0,inf,0,0"], "region-plane normal"),
    (["--region-plane", "0,0,0,0,0,0"], "must not be zero"),
    (["--max-proximity", "0"], "--max-proximity"),
])
def test_contact_options_that_would_be_silently_replaced(surfaces, args, match):
    code, text = cli("contact", surfaces / "ball.stl", surfaces / "plane.ply", "--rigid-a", "--thickness-b", "2",
                     "--translate-a", "0,0,-0.3", *args)
    assert code == 2 and match in text, text


def test_results_may_not_overwrite_their_inputs(surfaces, tmp_path):
    import shutil

    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(surfaces / "plane.ply", out / "plane.ply")
    from articular.io.surfaces import read_surface, write_vtp

    write_vtp(out / "surface_a.vtp", read_surface(surfaces / "ball.stl"), {})
    before = (out / "surface_a.vtp").read_bytes()
    code, text = cli("contact", out / "surface_a.vtp", out / "plane.ply", "--rigid-a", "--thickness-b", "2",
                     "--translate-a", "0,0,-0.3", "--out", out)
    assert code == 2 and "would overwrite the input" in text and (out / "surface_a.vtp").read_bytes() == before


def test_corrupt_meshes_are_named(tmp_path):
    from articular.io.surfaces import read_surface

    (tmp_path / "badidx.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                         "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                         "end_header\n0 0 0\n10 0 0\n0 10 0\n3 0 1 99\n")
    with pytest.raises(InputError, match="vertex indices 0…99 but the file has 3 vertices"):
        read_surface(tmp_path / "badidx.ply")
    (tmp_path / "huge.ply").write_text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                                       "property float y\nproperty float z\nelement face 9000000\n"
                                       "property list uchar int vertex_indices\nend_header\n")
    with pytest.raises(InputError, match="9,000,000 faces exceed"):
        read_surface(tmp_path / "huge.ply")
    import meshio

    pts = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0], [20, 0, 0]], float)
    meshio.write(tmp_path / "mixed.vtk", meshio.Mesh(pts, [("triangle", [[1, 4, 2]]), ("quad", [[0, 1, 2, 3]])]))
    with pytest.raises(InputError, match="1 quad cells besides 1 triangles"):
        read_surface(tmp_path / "mixed.vtk")


def test_label_maps_of_the_wrong_size_or_scale(tmp_path):
    import nibabel

    hdr = nibabel.Nifti1Header()
    hdr.set_data_shape((64, 64, 64, 5000))  # 20 G voxels claimed; the data is never read
    hdr.set_data_dtype(np.uint8)
    with open(tmp_path / "huge4d.nii", "wb") as fh:
        hdr.write_to(fh)
    code, text = cli("segment", tmp_path / "huge4d.nii", "-l", "1", "--out", tmp_path / "s")
    assert code == 2 and "voxels exceed the limit" in text, text
    labels = np.zeros((12, 12, 12), np.uint8)
    labels[3:9, 3:9, 3:9] = 1
    nrrd.write(str(tmp_path / "metres.nrrd"), labels, {"space": "left-posterior-superior",
                                                       "space directions": np.eye(3) * 0.0005, "space origin": np.zeros(3)})
    code, text = cli("segment", tmp_path / "metres.nrrd", "-l", "1", "--out", tmp_path / "s")
    assert code == 2 and "look like m" in text, text


@pytest.mark.parametrize("args,match", [
    (["example", "--frames", "100000000"], "--frames"),
    (["example", "--body-mass", "nan"], "--body-mass"),
    (["segment", "LABELS", "-l", "3", "--smoothing", "100000000"], "smoothing"),
])
def test_sizes_and_values_of_options(surfaces, tmp_path, args, match):
    args = [str(surfaces / "labels.nrrd") if a == "LABELS" else a for a in args]
    code, text = cli(*args, "--out", tmp_path / "out")
    assert code == 2 and match in text, text
    assert not (tmp_path / "out").exists()  # refused before the folder is made


@pytest.mark.parametrize("edit,match", [
    (("steps = 20 ", "steps = 100000000 "), "loading.steps"),
    (("plane_radius = 25.0", "plane_radius = 1.0"), "geometry.plane_radius"),
    (("sphere_radius = 40.0", "sphere_radius = 1e9"), "geometry.sphere_radius"),
])
def test_indentation_specs_beyond_their_physics(tmp_path, edit, match):
    text = (Path(__file__).parents[2] / "docs" / "indent_example.toml").read_text()
    assert edit[0] in text
    (tmp_path / "s.toml").write_text(text.replace(edit[0], edit[1], 1))
    code, out = cli("indent", tmp_path / "s.toml")
    assert code == 2 and match in out, out


def test_design_csv_with_a_repeated_column(tmp_path):
    (tmp_path / "d.csv").write_text("materials.femoral_cartilage.C10,materials.femoral_cartilage.C10\n1.0,2.0\n")
    code, text = cli("indent", Path(__file__).parents[2] / "docs" / "indent_example.toml", "--design",
                     tmp_path / "d.csv", "--out", tmp_path / "out")
    assert code == 2 and "more than once" in text, text


@pytest.mark.parametrize("transform,match", [("zero", "never settles"), ("one_each", "at least two curves")])
def test_knee_curves_that_cannot_make_statistics(tmp_path, transform, match):
    from importlib import resources

    lines = (resources.files("articular.examples") / "data" / "knee_stage1_curves.csv").read_text().splitlines()
    body = [ln for ln in lines if ln.startswith(("healthy,", "oa,"))]
    head = [ln for ln in lines if not ln.startswith(("healthy,", "oa,"))]
    if transform == "zero":
        rows = [",".join(c if k < 7 else "0" for k, c in enumerate(ln.split(","))) for ln in body]
    else:
        rows = [next(ln for ln in body if ln.startswith("healthy,")), next(ln for ln in body if ln.startswith("oa,"))]
    (tmp_path / "c.csv").write_text("\n".join(head + rows) + "\n")
    code, text = cli("knee-variability", "--curves", tmp_path / "c.csv", "--out", tmp_path / "out")
    assert code == 2 and match in text, text


def test_report_inputs_stay_in_the_results_folder(tmp_path):
    from articular.reports.html import write_html_report

    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "x_series.pvd").write_text(
        '<?xml version="1.0"?><VTKFile type="Collection"><Collection>'
        '<DataSet timestep="0" file="../outside.vtp"/></Collection></VTKFile>')
    with pytest.raises(InputError, match="outside the results folder"):
        write_html_report(tmp_path / "res")
    code, text = cli("report", tmp_path, "--out", tmp_path)  # --out an existing folder
    assert code == 2 and "is a folder" in text, text


def test_study_file_that_is_not_utf8(tmp_path):
    (tmp_path / "s.toml").write_bytes(b'[study]\nname = "caf\xe9"\nevaluator = "linear"\n')
    code, text = cli("study", "run", tmp_path / "s.toml")
    assert code == 2 and "not UTF-8" in text, text
