"""Biphasic sample TOML files and ``articular biphasic``: histories, the closed-form comparison, bad files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from articular.cli.main import app
from articular.errors import InputError
from articular.fe.biphasic_spec import load_biphasic_spec, run_sample

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "biphasic_confined_creep.toml"
runner = CliRunner()


def test_example_from_the_cli_agrees_with_mow(tmp_path):
    """The shipped example: within 0.5 % of Mow et al.'s series after 1 % of the gel time (0.27 %)."""
    res = runner.invoke(app, ["biphasic", str(EXAMPLE), "--out", str(tmp_path / "o"), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["closed_form"]["max_difference_after_1pc_gel_time_percent"] < 0.5
    assert not data["warnings"]
    for f in ("history.csv", "result.json", "biphasic.png"):
        assert (tmp_path / "o" / f).is_file()


def _write(tmp_path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


UNCONFINED = """
[sample]
radius = 1.5
height = 1.0
configuration = "unconfined"
[material]
E = 0.5
nu = 0.1
permeability = 1.0e-3
[loading]
control = "displacement"
history = "{history}"
magnitude = 0.1
ramp = 50.0
end = 20000.0
[time]
first_step = 0.5
steps = 240
[mesh]
n_r = 8
n_z = 2
grading = 1.25
"""


def test_unconfined_step_relaxation_file_matches_armstrong(tmp_path):
    from articular.pipelines.biphasic import run_biphasic

    _, summary = run_biphasic(_write(tmp_path, UNCONFINED.format(history="step").replace("ramp = 50.0\n", "")))
    assert summary["closed_form"]["name"].startswith("unconfined relaxation")
    assert summary["closed_form"]["max_difference_after_1pc_gel_time_percent"] < 0.5
    assert summary["peak"]["fluid_load_support"] == pytest.approx(1 / 3, rel=0.02)


def test_ramp_hold_puts_the_ramp_end_among_the_times_and_relaxes_to_the_drained_force(tmp_path):
    """A 50 s ramp: its end is an output time (no step jumps over it), the force peaks there, and
    relaxes to the drained E·πa²·ε (0.1 %); a ramp slower than undrained peaks below 3μ."""
    spec = load_biphasic_spec(_write(tmp_path, UNCONFINED.format(history="ramp-hold")))
    hist = run_sample(spec)
    assert 50.0 in hist.time_s
    i = int(np.argmax(hist.platen_force_N))
    assert hist.time_s[i] == pytest.approx(50.0)
    a, strain = 1.5, 0.1
    lam, mu = spec.material.lame_MPa
    assert hist.platen_force_N[-1] == pytest.approx(spec.material.E_MPa * np.pi * a * a * strain, rel=1e-3)
    assert hist.platen_force_N[i] < 3 * mu * np.pi * a * a * strain


def test_csv_history(tmp_path):
    (tmp_path / "h.csv").write_text("time_s,displacement_mm\n0,0\n10,0.05\n100,0.05\n110,0.1\n")
    text = UNCONFINED.format(history="csv").replace("magnitude = 0.1\n", "").replace("ramp = 50.0", 'csv = "h.csv"')
    spec = load_biphasic_spec(_write(tmp_path, text))
    hist = run_sample(spec)
    for t in (10.0, 100.0, 110.0):
        assert t in hist.time_s
    assert hist.platen_displacement_mm[-1] == pytest.approx(0.1)


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace("nu = 0.1", "nu = 0.1\nyoung = 2"), "unknown key"),
    (lambda t: t.replace('history = "ramp-hold"', 'history = "step"'), "['ramp'] not used by history = 'step'"),
    (lambda t: t.replace('configuration = "unconfined"', 'configuration = "unconfined"\ndrained = []'),
     "a fully sealed sample never drains"),
    (lambda t: t.replace('configuration = "unconfined"', 'configuration = "unconfined"\ndrained = "side"'),
     "a list of faces"),
    (lambda t: t.replace("steps = 240", "steps = 100000000"), "steps: expected a whole number from 2 to 20,000"),
    (lambda t: t.replace("permeability = 1.0e-3", "permeability = -1.0e-3"), "must be > 0"),
    (lambda t: t.replace("nu = 0.1", "nu = 0.1\nporosity = 1.5"), "porosity = 1.5 must lie in (0, 1)"),
    (lambda t: t.replace('configuration = "unconfined"', 'configuration = "open"'), "confined"),
    (lambda t: t.replace("magnitude = 0.1", "magnitude = 1.0"), "compresses the 1.0 mm sample fully"),
    (lambda t: t.replace("first_step = 0.5", "first_step = 30000.0"), "below end"),
    (lambda t: t.replace("ramp = 50.0", "ramp = 50000.0"), "reaches past end"),
])
def test_bad_sample_files_name_the_key(tmp_path, edit, words):
    path = _write(tmp_path, edit(UNCONFINED.format(history="ramp-hold")))
    res = runner.invoke(app, ["biphasic", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    flat = " ".join(res.output.split())
    assert flat.startswith("error:") and words in flat, flat
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("csv_text, words", [
    ("time_s,displacement_mm\n1,0\n2,0.1\n", "must start at time_s = 0"),
    ("time_s,displacement_mm\n0,0\n2,0.1\n1,0.1\n", "time_s must increase"),
    ("time,displacement_mm\n0,0\n", "header must hold time_s and displacement_mm"),
])
def test_bad_history_csv(tmp_path, csv_text, words):
    (tmp_path / "h.csv").write_text(csv_text)
    text = UNCONFINED.format(history="csv").replace("magnitude = 0.1\n", "").replace("ramp = 50.0", 'csv = "h.csv"')
    with pytest.raises(InputError, match=words):
        load_biphasic_spec(_write(tmp_path, text))


def _knee_stance(shared_data, tmp_path, example: str, steps: int):
    """knee-load's knee force (subject01's right stance) through an example file; returns its spec, history
    and 60 % of the knee force (time_s, N), the share the examples put on the compartment."""
    import csv as csvlib

    from articular.pipelines.knee_load import run_knee_load

    run_knee_load(shared_data / "opensim_gait10dof18musc" / "subject01_walk.trc", body_mass_kg=72.6,
                  out_dir=tmp_path / "results" / "knee_load")
    (tmp_path / "docs" / "examples").mkdir(parents=True, exist_ok=True)
    sample = tmp_path / "docs" / "examples" / example
    sample.write_text((EXAMPLE.parent / example).read_text().replace("steps = 100", f"steps = {steps}"))
    spec = load_biphasic_spec(sample)
    hist = run_sample(spec)
    with (tmp_path / "results" / "knee_load" / "knee_load.csv").open(newline="") as fh:
        rows = list(csvlib.DictReader(fh))
    t = np.array([float(r["time_s"]) for r in rows])
    return spec, hist, t, 0.6 * np.array([float(r["knee_force_soft_N"]) for r in rows])


def _stance_checks(spec, hist, t, f) -> None:
    loaded = hist.time_s > 0
    assert np.allclose(hist.force_N[loaded], np.interp(hist.time_s[loaded], t, f), rtol=1e-6, atol=1e-6)
    assert np.all(hist.fluid_load_support[hist.force_N > 50] > 0.6)
    assert abs(hist.time_s[np.argmax(hist.peak_contact_pressure_MPa)] - hist.time_s[np.argmax(hist.force_N)]) < 0.03
    assert spec.notes  # the knee force does not start at exactly 0: said, then stepped at 0⁺


@pytest.mark.realdata
def test_knee_load_history_through_the_biphasic_knee(shared_data, tmp_path):
    """knee-load's knee force (subject01's right stance) → 60 % of it on the sphere–layer knee:
    the force follows the scaled history at every output time (1e-6: force control), the fluid
    carries most of it all through the 0.8 s stance (the gel time over the contact is ≈ 10³ s),
    and the peak contact pressure comes with the peak force."""
    _stance_checks(*_knee_stance(shared_data, tmp_path, "biphasic_knee_stance.toml", 60))


@pytest.mark.slow
@pytest.mark.realdata
def test_knee_load_history_through_the_two_layer_knee(shared_data, tmp_path):
    """The same stance on SPEC §5.3's two biphasic layers (docs/examples/biphasic_knee_stance_two_layers.toml,
    100 steps, 24 s): the same checks, for both layers' fluid; the femoral cartilage's compliance lowers the
    peak contact pressure below the rigid sphere's (measured 7.0 against 9.9 MPa) and widens the contact."""
    spec, two, t, f = _knee_stance(shared_data, tmp_path, "biphasic_knee_stance_two_layers.toml", 100)
    _stance_checks(spec, two, t, f)
    assert np.all(two.femoral_fluid_load_support[two.force_N > 50] > 0.6)
    _, one, _, _ = _knee_stance(shared_data, tmp_path / "one", "biphasic_knee_stance.toml", 100)
    assert two.peak_contact_pressure_MPa.max() < 0.8 * one.peak_contact_pressure_MPa.max()
    assert two.contact_radius_mm.max() > one.contact_radius_mm.max()


# --- `articular indent` with biphasic cartilage: SPEC §5.3's two layers ---

INDENT_EXAMPLE = EXAMPLE.parent / "biphasic_knee_indent.toml"

INDENT = (Path(__file__).resolve().parents[1] / "data" / "biphasic_two_layer_indent.toml").read_text()

SAMPLE_OF_INDENT = """
[sample]
configuration = "sphere"
sphere_radius = 40.0
femoral_cartilage = 1.5
height = 2.0
radius = 12.0
[material]
E = 0.5
nu = 0.1
permeability = 1.0e-3
[loading]
control = "force"
history = "step"
magnitude = 20.0
end = 2000.0
[time]
first_step = 10.0
steps = 12
[mesh]
fine_size = 0.1
fine_extent = 7.0
n_z = 6
grading = 1.0
"""


def test_indent_with_biphasic_cartilage_is_the_two_layer_sample(tmp_path):
    """The indent TOML and the same problem written as a biphasic sample solve identically (the
    translation of keys: 0 difference), and the femoral cap reaches 0.8 × the tibial radius."""
    a = load_biphasic_spec(_write(tmp_path, INDENT.replace("radial_size = 0.1", "radial_size = 0.25")))
    (tmp_path / "b").mkdir()
    b = load_biphasic_spec(_write(tmp_path / "b", SAMPLE_OF_INDENT.replace("fine_size = 0.1", "fine_size = 0.25")))
    assert a.femoral_thickness_mm == b.femoral_thickness_mm == 1.5 and a.femoral_rim_mm == pytest.approx(9.6)
    ha, hb = run_sample(a), run_sample(b)
    np.testing.assert_array_equal(ha.depth_mm, hb.depth_mm)
    np.testing.assert_array_equal(ha.femoral_fluid_load_support, hb.femoral_fluid_load_support)


def test_the_knee_example_from_articular_indent(tmp_path):
    """docs/examples/biphasic_knee_indent.toml (fewer steps): force held at 250 N after the ramp (1e-6),
    the bones approach through the hold, both layers' fluid support falls from near 0.8 towards the
    drained 0, the files hold both layers' columns."""
    text = INDENT_EXAMPLE.read_text().replace("steps = 100 ", "steps = 12 ")
    assert "steps = 12 " in text
    path = _write(tmp_path, text)
    res = runner.invoke(app, ["indent", str(path), "--out", str(tmp_path / "o"), "--json"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert s["configuration"] == "sphere_plane_two_layers" and s["provenance"]["command"] == "articular indent"
    assert s["final"]["force_N"] == pytest.approx(250.0, rel=1e-6)
    assert not s["warnings"]
    assert 0.6 < s["peak"]["fluid_load_support"] < 0.9 and 0.6 < s["peak"]["femoral_fluid_load_support"] < 0.9
    assert s["final"]["fluid_load_support"] < 0.3 and s["final"]["femoral_fluid_load_support"] < 0.3
    rows = np.genfromtxt(tmp_path / "o" / "history.csv", delimiter=",", names=True)
    assert {"femoral_fluid_load_support", "femoral_centre_fluid_pressure_MPa", "fluid_load_support"} <= set(
        rows.dtype.names)
    hold = rows["time_s"] >= 1.0  # after the ramp: creep
    assert np.all(np.diff(rows["depth_mm"][hold]) > 0)
    assert rows["depth_mm"][-1] > 1.3 * rows["depth_mm"][hold][0]  # measured 0.85 against 0.42 mm
    assert (tmp_path / "o" / "biphasic.png").is_file()


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace('law = "biphasic"', 'law = "yeoh"', 1), "[materials.femoral_cartilage] law = 'yeoh'"),
    (lambda t: t.replace("magnitude = 20.0", "magnitude = 20.0\ndepth = 1.0"), "[loading] ['depth']: an elastic"),
    (lambda t: t + '[solver]\nengine = "calculix"\n', "CalculiX has no biphasic element"),
    (lambda t: t + "[contact]\nfriction = 0.02\n", "frictionless"),
    (lambda t: t.replace("permeability = 1.0e-3\n[loading]", "[loading]"),
     "[materials.tibial_cartilage]: permeability is required"),
    (lambda t: t.replace("tibial_cartilage = 2.0\n", ""), "[geometry] tibial_cartilage is required"),
    (lambda t: t.replace("plane_radius = 12.0", "plane_radius = 12.0\nradius = 3"), "unknown key 'radius'"),
    (lambda t: t.replace("radial_size = 0.1", "radial_size = -0.1"), "[mesh] radial_size"),
    (lambda t: t.replace("plane_radius = 12.0", "plane_radius = 12.0\nfemoral_rim = 13.0"),
     "[geometry] femoral_rim = 13.0 mm: at most the tibial layer's radius"),
    # found by the session 17 review: each once hung, crashed or ran to NaN
    (lambda t: t.replace("grading = 1.0", "grading = 1.0\ngrowth = 0.5"), "[mesh] growth = 0.5: must be ≥ 1"),
    (lambda t: t + '[contact]\nfriction = "abc"\n', "[contact] friction = 'abc': a number"),
    (lambda t: "contact = 3\n" + t, "[contact] must be a table"),
    (lambda t: t.replace("tibial_cartilage = 2.0", "tibial_cartilage = 1e30"), "larger than any joint"),
    (lambda t: t.replace("permeability = 1.0e-3\n[materials.tibial", "permeability = 1.0e-3\n"
                         "permeability_exponent = 1e30\n[materials.tibial"), "must lie in [0, 100]"),
    (lambda t: t.replace("cartilage_elements = 6", "cartilage_elements = 100000"), "[mesh] cartilage_elements"),
    (lambda t: t.replace("radial_size = 0.1", "radial_size = 1e-6"), "elements across the fine zone"),
])
def test_bad_biphasic_indent_files_name_the_indent_key(tmp_path, edit, words):
    path = _write(tmp_path, edit(INDENT))
    res = runner.invoke(app, ["indent", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    flat = " ".join(res.output.split())
    assert flat.startswith("error:") and words in flat, flat
    assert not (tmp_path / "o").exists()


def test_indent_options_a_biphasic_history_cannot_take(tmp_path):
    path = _write(tmp_path, INDENT)
    res = runner.invoke(app, ["indent", str(path), "--convergence"])
    assert res.exit_code == 2 and "not for biphasic cartilage" in " ".join(res.output.split())


def test_rigid_bone_keys_are_noted_not_dropped(tmp_path):
    text = INDENT.replace("plane_radius = 12.0", "plane_radius = 12.0\nplane_bone = 5.0") + \
        '[materials.bone]\nlaw = "linear"\nE = 17200.0\nnu = 0.39\n'
    spec = load_biphasic_spec(_write(tmp_path, text))
    assert any("plane_bone is not used" in n for n in spec.notes)
    assert any("[materials.bone] is not used" in n for n in spec.notes)


def test_a_depth_history_through_both_layers_is_refused(tmp_path):
    """A CSV of depths reaching through both layers (the step and ramp were refused, the CSV ran: review)."""
    (tmp_path / "d.csv").write_text("time_s,depth_mm\n0,0\n10,4.0\n")
    text = INDENT.replace('control = "force"', 'control = "depth"').replace('history = "step"', 'history = "csv"')
    text = text.replace("magnitude = 20.0", 'csv = "d.csv"')
    with pytest.raises(InputError, match="through the 3.5 mm of cartilage"):
        load_biphasic_spec(_write(tmp_path, text))


def test_unloading_to_zero_under_force_control(tmp_path):
    """Force control back to 0 N: no contact, no fluid share, the step settles (it ran 60 iterations to
    0.10 N and a negative share before: review), and loading again carries the load."""
    from articular.fe.biphasic import BiphasicMaterial
    from articular.fe.biphasic_contact import femoral_layer_mesh, layer_mesh, solve_sphere_contact

    mat = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3)
    tib = layer_mesh(12.0, 2.0, n_through=4, fine_size_mm=0.2, fine_extent_mm=7.0)
    fem = femoral_layer_mesh(40.0, 1.5, 9.6, n_through=4, fine_size_mm=0.2, fine_extent_mm=7.0)
    load = {1.0: 20.0, 2.0: 20.0, 3.0: 0.0, 4.0: 0.0, 5.0: 20.0}
    hist = solve_sphere_contact(tib, mat, 40.0, [0.0, *load], load=lambda t: load.get(t, 0.0), femoral_mesh=fem)
    np.testing.assert_allclose(hist.force_N[1:], list(load.values()), atol=1e-6)
    assert hist.fluid_load_support[3] == 0 and hist.femoral_fluid_load_support[3] == 0
    assert not [w for w in hist.warnings if "did not settle" in w]
