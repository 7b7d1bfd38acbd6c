"""``articular calibrate`` on the own axisymmetric FE solver: the SPEC knee example and a synthetic
Yeoh curve made by the same solver (its constants recovered), plus bad calibration files."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from articular.cli.main import app
from articular.errors import InputError
from articular.pipelines.calibration import load_calibration, run_calibration

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "docs" / "examples"
runner = CliRunner()

YEOH_MODEL = """
[geometry]
sphere_radius = 40.0
femoral_cartilage = 2.3
tibial_cartilage = 2.1

[loading]
depth = 1.2
steps = 6

[materials.bone]
law = "linear"
E = 17200.0
nu = 0.39

[materials.femoral_cartilage]
law = "yeoh"
C10 = {C10}
C20 = {C20}

[materials.tibial_cartilage]
law = "yeoh"
C10 = {C10}
C20 = {C20}

[mesh]
radial_size = 0.8
cartilage_elements = 2
bone_elements = 2
"""


def test_spec_knee_example_from_the_cli(tmp_path):
    """E of both cartilages so that the layered knee carries 511 N at 0.40 mm: met to 1e-6 (the
    root tolerance) in ≤ 10 solves (issue #13's target), and the calibrated model is runnable."""
    out = tmp_path / "cal"
    res = runner.invoke(app, ["calibrate", str(EXAMPLES / "calibrate_knee.toml"), "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    r = data["result"]
    assert r["method"] == "root" and r["solves"] <= 10
    assert abs(r["residual_percent"][0]) < 1e-4
    E = data["free"][0]["value"]
    assert 1.0 < E < 100.0
    from articular.fe.spec import load_indentation_spec

    spec = load_indentation_spec(out / "calibrated_model.toml")
    assert spec.materials["plane_cartilage"].E == pytest.approx(E, rel=1e-12)
    assert (out / "calibration.png").stat().st_size > 10_000


@pytest.mark.slow
def test_yeoh_constants_are_recovered_from_a_solver_curve(tmp_path):
    """Two Yeoh constants (tied across both cartilages) from six points of a curve made by the solver
    at C10 1.4, C20 3.65 MPa with the same mesh: each within 1 % (the issue's tolerance; measured
    4e-10 with 35 solves — the same solver on the same mesh, so only the search's tolerance is left).
    Slow (30 s): the default run keeps the one-constant elastic and the two-constant biphasic
    recoveries."""
    from articular.fe.spec import run_spec, spec_from_dict
    import tomllib

    truth = spec_from_dict(tomllib.loads(YEOH_MODEL.format(C10=1.4, C20=3.65)))
    curve = run_spec(truth)
    (tmp_path / "model.toml").write_text(YEOH_MODEL.format(C10=1.0, C20=1.0))
    with (tmp_path / "curve.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["depth_mm", "force_N"])
        w.writerows(zip(np.round(curve.indentation_mm, 12), curve.force_N))
    (tmp_path / "cal.toml").write_text("""
model = "model.toml"
[[free]]
name = "C10"
keys = ["materials.femoral_cartilage.C10", "materials.tibial_cartilage.C10"]
lower = 0.1
upper = 10.0
[[free]]
name = "C20"
keys = ["materials.femoral_cartilage.C20", "materials.tibial_cartilage.C20"]
lower = 0.1
upper = 20.0
[measurements]
csv = "curve.csv"
""")
    result, summary = run_calibration(tmp_path / "cal.toml")
    assert result.values["C10"] == pytest.approx(1.4, rel=0.01)
    assert result.values["C20"] == pytest.approx(3.65, rel=0.01)
    assert result.ci95 is not None and not summary["warnings"]


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace("lower = 1.0", "lowr = 1.0"), "unknown key"),
    (lambda t: t.replace("materials.tibial_cartilage.E", "materials.tibial_cartilage.G"), "is not a number"),
    (lambda t: t.replace('model = "knee_linear_indent.toml"', 'model = "absent.toml"'), "no such file"),
    (lambda t: t.replace("force_N = 511.0", "force_N = 5.0e6"), "widen the bounds of E"),
    (lambda t: t.replace("depth_mm = 0.40", "depth_mm = -0.4"), "depth_mm must be > 0"),
    (lambda t: t.replace("[[measurement]]\ndepth_mm = 0.40\nforce_N = 511.0", ""), "no measurements"),
    (lambda t: t.replace("lower = 1.0", "lower = -1.0"), "lower = -1 is not a value the model accepts"),
    (lambda t: t + '\n[[free]]\nname = "E2"\nkeys = ["materials.tibial_cartilage.E"]\nlower = 1.0\nupper = 9.0\n',
     "freed by more than one [[free]] table"),
])
def test_bad_calibration_files_name_the_key(tmp_path, edit, words):
    for f in ("calibrate_knee.toml", "knee_linear_indent.toml"):
        shutil.copy(EXAMPLES / f, tmp_path / f)
    path = tmp_path / "calibrate_knee.toml"
    path.write_text(edit(path.read_text()))
    res = runner.invoke(app, ["calibrate", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert words in res.output
    assert not (tmp_path / "o").exists()


def test_load_calibration_refuses_code_and_mixed_uncertainties(tmp_path):
    for f in ("calibrate_knee.toml", "knee_linear_indent.toml"):
        shutil.copy(EXAMPLES / f, tmp_path / f)
    path = tmp_path / "calibrate_knee.toml"
    text = path.read_text()
    path.write_text(text + "\n[[measurement]]\ndepth_mm = 0.5\nforce_N = 200.0\nuncertainty_N = 5.0\n")
    with pytest.raises(InputError, match="uncertainty_N for every measurement or for none"):
        load_calibration(path)
    path.write_text(text.replace('model = "knee_linear_indent.toml"', 'model = __import__("os").system("x")'))
    with pytest.raises(InputError, match=r"calibrate_knee\.toml:10: invalid TOML \(line 10"):
        load_calibration(path)


def test_measured_depths_between_the_models_steps(tmp_path):
    """A 5-point curve (E = 12 MPa) against the model's 8 steps: the forces between steps come from
    the log–log PCHIP; E is recovered within 0.2 % (measured 0.05 %; PCHIP in F–d gave 0.5 %)."""
    from articular.fe.spec import load_indentation_spec, run_spec

    shutil.copy(EXAMPLES / "knee_linear_indent.toml", tmp_path / "model.toml")
    truth = (tmp_path / "model.toml").read_text().replace("E = 10.0", "E = 12.0").replace(
        "depth = 1.0", "depth = 0.6").replace("steps = 8", "steps = 5")
    (tmp_path / "truth.toml").write_text(truth)
    curve = run_spec(load_indentation_spec(tmp_path / "truth.toml"))
    assert curve.converged and len(curve.force_N) == 5
    with (tmp_path / "curve.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["depth_mm", "force_N"])
        w.writerows(zip([round(x, 12) for x in curve.indentation_mm], curve.force_N))
    (tmp_path / "cal.toml").write_text('model = "model.toml"\n[[free]]\nname = "E"\nkeys = '
                                       '["materials.femoral_cartilage.E", "materials.tibial_cartilage.E"]\n'
                                       'lower = 1.0\nupper = 100.0\n[measurements]\ncsv = "curve.csv"\n')
    result, _ = run_calibration(tmp_path / "cal.toml")
    assert result.values["E"] == pytest.approx(12.0, rel=2e-3)
    assert result.solves <= 10


def test_biphasic_constants_are_recovered_from_a_creep_curve(tmp_path):
    """E and the permeability of the confined creep example from twelve points of a creep curve made
    by the same solver at E 0.5 MPa, k 1e-3 mm⁴/(N·s): each within 1 % (the issue's tolerance;
    the equilibrium sets H_A, the time scale H_A·k). Measured times become output times of the
    model, so nothing is interpolated."""
    from articular.fe.biphasic_spec import load_biphasic_spec, run_sample

    truth = load_biphasic_spec(EXAMPLES / "biphasic_confined_creep.toml")
    times = np.geomspace(5.0, 8000.0, 12)
    hist = run_sample(truth, extra_times_s=times)
    u = np.interp(times, hist.time_s, hist.platen_displacement_mm)  # exact: the times are output times
    model = (EXAMPLES / "biphasic_confined_creep.toml").read_text().replace("E = 0.5 ", "E = 1.0 ").replace(
        "permeability = 1.0e-3", "permeability = 5.0e-3")
    (tmp_path / "model.toml").write_text(model)
    with (tmp_path / "creep.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "displacement_mm"])
        w.writerows(zip(times, u))
    (tmp_path / "cal.toml").write_text("""
model = "model.toml"
[[free]]
name = "E"
keys = ["material.E"]
lower = 0.05
upper = 5.0
unit = "MPa"
[[free]]
name = "k"
keys = ["material.permeability"]
lower = 1.0e-5
upper = 1.0e-1
unit = "mm^4/(N s)"
[measurements]
csv = "creep.csv"
""")
    out = tmp_path / "out"
    result, summary = run_calibration(tmp_path / "cal.toml", out_dir=out)
    assert summary["model_kind"] == "biphasic creep"
    assert result.values["E"] == pytest.approx(0.5, rel=0.01)
    assert result.values["k"] == pytest.approx(1e-3, rel=0.01)
    assert not summary["warnings"]
    again = load_biphasic_spec(out / "calibrated_model.toml")
    assert again.material.permeability_mm4_per_Ns == pytest.approx(result.values["k"], rel=1e-12)


def test_biphasic_measurements_need_their_own_columns(tmp_path):
    shutil.copy(EXAMPLES / "biphasic_confined_creep.toml", tmp_path / "model.toml")
    (tmp_path / "cal.toml").write_text('model = "model.toml"\n[[free]]\nkeys = ["material.E"]\nlower = 0.1\n'
                                       'upper = 5.0\n[[measurement]]\ndepth_mm = 0.1\nforce_N = 2.0\n')
    with pytest.raises(InputError, match="biphasic creep model is measured by time_s, displacement_mm"):
        load_calibration(tmp_path / "cal.toml")
    (tmp_path / "cal.toml").write_text('model = "model.toml"\n[[free]]\nkeys = ["material.E"]\nlower = 0.1\n'
                                       'upper = 5.0\n[[measurement]]\ntime_s = 20000.0\ndisplacement_mm = 0.1\n')
    with pytest.raises(InputError, match="past the model's \\[loading\\] end"):
        load_calibration(tmp_path / "cal.toml")


def _ef_case(tmp_path, modulus: float = 12.0) -> Path:
    """A rigid sphere (R 20 mm) on a 2 mm EF layer, as STL files and an [ef] model TOML."""
    import trimesh

    from articular.geometry.primitives import plane_grid, spherical_cap
    from articular.geometry.transforms import rotation_matrix, translation

    ball = spherical_cap(20.0, 25.0, 40, name="ball").transformed(rotation_matrix([1, 0, 0], np.pi)).transformed(
        translation([0, 0, 20.01]))
    plane = plane_grid(30.0, 100, jitter=0.3, seed=1)
    trimesh.Trimesh(ball.vertices, ball.faces, process=False).export(tmp_path / "ball.stl")
    trimesh.Trimesh(plane.vertices, plane.faces, process=False).export(tmp_path / "plane.stl")
    (tmp_path / "ef.toml").write_text(f'''[ef]
surface_a = "ball.stl"
surface_b = "plane.stl"
rigid_a = true
thickness_b = 2.0
modulus_b = {modulus}
poisson_b = 0.45
law = "linear"
load_a = [0.0, 0.0, -300.0]
''')
    return tmp_path / "ef.toml"


def test_ef_case_modulus_from_a_measured_depth(tmp_path):
    """E of an EF layer from the sphere's depth at 300 N, the measurement made by the closed form
    (SPEC §5.1: F = πKδ²(R − δ/3)/h) at E = 12 MPa: recovered within 2 % (measured −0.75 %, the
    faceted mesh against the exact sphere)."""
    from articular.contact.closed_form import sphere_on_layer_depth
    from articular.contact.laws import aggregate_modulus

    _ef_case(tmp_path)
    depth = sphere_on_layer_depth(300.0, 20.0, 2.0, aggregate_modulus(12.0, 0.45), law="linear")
    (tmp_path / "cal.toml").write_text(f'model = "ef.toml"\n[[free]]\nname = "E"\nkeys = ["ef.modulus_b"]\n'
                                       f'lower = 1.0\nupper = 100.0\n[[measurement]]\nquantity = "max_depth_mm"\n'
                                       f'value = {depth!r}\n')
    result, summary = run_calibration(tmp_path / "cal.toml", out_dir=tmp_path / "o")
    assert summary["model_kind"] == "elastic foundation contact"
    assert result.values["E"] == pytest.approx(12.0, rel=0.02)
    assert result.solves <= 10
    assert (tmp_path / "o" / "calibrated_model.toml").read_text().count("modulus_b") == 1


def test_ef_case_E_and_nu_are_flagged_together(tmp_path):
    """Depth and contact area both follow the aggregate modulus alone: freeing E and ν is flagged
    (condition number > 1e3, measured 6.4e3: the face-counted area's noise hides the exact
    singularity) and no interval is given."""
    from articular.contact.closed_form import sphere_on_layer_contact_radius, sphere_on_layer_depth
    from articular.contact.laws import aggregate_modulus

    _ef_case(tmp_path)
    depth = sphere_on_layer_depth(300.0, 20.0, 2.0, aggregate_modulus(12.0, 0.45), law="linear")
    area = np.pi * sphere_on_layer_contact_radius(depth, 20.0) ** 2
    (tmp_path / "cal.toml").write_text(
        'model = "ef.toml"\n[[free]]\nname = "E"\nkeys = ["ef.modulus_b"]\nlower = 1.0\nupper = 100.0\n'
        '[[free]]\nname = "nu"\nkeys = ["ef.poisson_b"]\nlower = 0.0\nupper = 0.49\n'
        f'[[measurement]]\nquantity = "max_depth_mm"\nvalue = {depth!r}\n'
        f'[[measurement]]\nquantity = "contact_area_mm2"\nvalue = {area!r}\n')
    result, summary = run_calibration(tmp_path / "cal.toml")
    assert any("not separately identifiable" in w for w in summary["warnings"])
    assert result.ci95 is None


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace('quantity = "max_depth_mm"', 'quantity = "stiffness"'), "quantity must be one of"),
    (lambda t: t.replace('keys = ["ef.modulus_b"]', 'keys = ["ef.modulus_c"]'), "is not a number"),
    (lambda t: t + '[[measurement]]\nquantity = "max_depth_mm"\nvalue = 0.3\n', "measured twice"),
])
def test_bad_ef_calibrations(tmp_path, edit, words):
    _ef_case(tmp_path)
    text = ('model = "ef.toml"\n[[free]]\nname = "E"\nkeys = ["ef.modulus_b"]\nlower = 1.0\nupper = 100.0\n'
            '[[measurement]]\nquantity = "max_depth_mm"\nvalue = 0.46\n')
    (tmp_path / "cal.toml").write_text(edit(text))
    with pytest.raises(InputError, match=words):
        load_calibration(tmp_path / "cal.toml")


@pytest.mark.slow
def test_the_two_layer_biphasic_knee_is_calibrated_through_its_indent_file(tmp_path):
    """An ``articular indent`` file with biphasic cartilage (SPEC §5.3's two layers) as the model: one E
    for both layers from eight points of the bones' creep approach made by the solver at E 0.5 MPa, within
    1 % (measured to round-off, 11 solves); the calibrated file keeps the indent layout and both layers' new E."""
    from articular.fe.biphasic_spec import load_biphasic_spec, run_sample

    # 0.25 mm over the contact (the file's 0.1 mm takes 3× longer per solve, and there one sealed node's
    # flip under a secant step made the Jacobian jump: 12 solves to 0.03 %, see docs/biphasic.md)
    INDENT = (Path(__file__).resolve().parents[1] / "data" / "biphasic_two_layer_indent.toml").read_text().replace(
        "radial_size = 0.1", "radial_size = 0.25")
    (tmp_path / "truth.toml").write_text(INDENT)
    times = np.geomspace(10.0, 2000.0, 8)
    hist = run_sample(load_biphasic_spec(tmp_path / "truth.toml"), extra_times_s=times)
    depth = np.interp(times, hist.time_s, hist.depth_mm)  # exact: the times are output times
    (tmp_path / "model.toml").write_text(INDENT.replace("E = 0.5", "E = 1.0"))
    with (tmp_path / "creep.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "depth_mm"])
        w.writerows(zip(times, depth))
    (tmp_path / "cal.toml").write_text("""
model = "model.toml"
[[free]]
name = "E"
keys = ["materials.femoral_cartilage.E", "materials.tibial_cartilage.E"]
lower = 0.05
upper = 5.0
unit = "MPa"
[measurements]
csv = "creep.csv"
""")
    result, summary = run_calibration(tmp_path / "cal.toml", out_dir=tmp_path / "out")
    assert summary["model_kind"] == "biphasic sphere creep"
    assert result.values["E"] == pytest.approx(0.5, rel=0.01)
    again = load_biphasic_spec(tmp_path / "out" / "calibrated_model.toml")
    assert again.femoral_material.E_MPa == again.material.E_MPa == pytest.approx(result.values["E"], rel=1e-12)
