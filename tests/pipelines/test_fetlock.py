"""Equine fetlock pipeline: orthotropic EF layer, contact balance, calibration, the OAT study and the example.

Tolerances (each with what it guards):
* confined modulus vs the isotropic closed form: round-off (1e-12 relative);
* EF resultant on the balanced surface vs the statics' joint force: the force-controlled solve's
  rtol 1e-5 (+ its stall acceptance 2e-3);
* calibration: the root's xtol 1e-5 in ln E ⇒ depth within 1e-4 mm of 0.5 mm;
* mesh convergence: peak pressure between 1.0 and 0.7 mm spacing within 1 % (measured 0.1 %).
"""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace

import numpy as np
import pytest

from articular.contact.laws import aggregate_modulus
from articular.errors import InputError
from articular.musculoskeletal.equine_forelimb import limb_forces, stance_instants
from articular.pipelines import fetlock as F
from articular.pipelines.fetlock import (
    Cartilage, calibrate_cartilage, evaluate_fetlock, read_fetlock_inputs, solve_instant,
)


@pytest.fixture(scope="module")
def inputs():
    return read_fetlock_inputs()


def test_confined_modulus_reduces_to_the_aggregate_modulus():
    c11, c21 = Cartilage(10.0, 10.0, 0.4, 0.4).confined()
    assert c11 == pytest.approx(aggregate_modulus(10.0, 0.4), rel=1e-12)
    assert c21 / c11 == pytest.approx(0.4 / 0.6, rel=1e-12)
    # Closed form of a transversely isotropic layer: C11 = E1(1 − ν23)/(1 − ν23 − 2ν12ν21), ν21 = ν12·E2/E1.
    # Both moduli stiffen the laterally confined layer; near the compliance's positive-definiteness
    # bound E2 does so strongly (E2 = 1.5 E1 more than E1 = 3 E1: 50 against 36.5 MPa).
    stiffer_plane, _ = Cartilage(10.0, 15.0, 0.4, 0.4).confined()
    stiffer_normal, _ = Cartilage(30.0, 10.0, 0.4, 0.4).confined()
    assert stiffer_plane == pytest.approx(50.0, rel=1e-9) and stiffer_normal == pytest.approx(36.486486, rel=1e-6)
    assert c11 < stiffer_normal < stiffer_plane
    with pytest.raises(InputError, match="cartilage constants"):
        Cartilage(10.0, 10.0, 0.6, 0.4).confined()


def test_contact_balances_the_statics(inputs):
    inst = stance_instants(inputs.gaits["trot"], inputs.limb.body_mass_kg, [0.5])[0]
    forces, contacts = solve_instant(inputs, inst)
    for name, vec in (("p1", forces.p1_contact_N), ("sesamoid", forces.sesamoid_contact_N)):
        c = contacts[name]
        on_a = c.state.a.force_N  # contact force on the moving surface = what MC3 pushes with
        assert on_a[:2] == pytest.approx(vec, rel=2e-3, abs=1.0), name
        assert c.metrics["force_N"] == pytest.approx(np.linalg.norm(vec), rel=2e-3)
        # The parametric joint is symmetric about the sagittal plane: so are the condyles' shares.
        assert c.metrics["medial_force_N"] == pytest.approx(c.metrics["lateral_force_N"], rel=1e-2)
        assert c.metrics["peak_pressure_MPa"] > c.metrics["mean_pressure_MPa"] > 0


def test_tilted_cannon_loads_the_joint_in_its_own_frame(inputs):
    """The statics' vectors are world-frame; the joint is MC3's: a tilted cannon turns them into it."""
    inst = replace(stance_instants(inputs.gaits["trot"], inputs.limb.body_mass_kg, [0.5])[0], cannon_tilt_deg=12.0)
    forces, contacts = solve_instant(inputs, inst)
    t = np.radians(12.0)
    x, y = np.array([np.cos(t), -np.sin(t)]), np.array([np.sin(t), np.cos(t)])
    v = forces.p1_contact_N
    assert contacts["p1"].state.a.force_N[:2] == pytest.approx([v @ x, v @ y], rel=2e-3, abs=1.0)


def test_mesh_convergence_of_peak_pressure(inputs):
    inst = stance_instants(inputs.gaits["trot"], inputs.limb.body_mass_kg, [0.5])[0]
    peaks = []
    for spacing in (1.0, 0.7):
        i2 = replace(inputs, dimensions=replace(inputs.dimensions, spacing_mm=spacing))
        _, c = solve_instant(i2, inst)
        peaks.append(c["p1"].metrics["peak_pressure_MPa"])
    assert peaks[1] == pytest.approx(peaks[0], rel=1e-2)


def test_calibration_hits_the_target(inputs):
    cal = calibrate_cartilage(inputs)
    assert cal["compression_mm"] == pytest.approx(inputs.calibration["compression_mm"], abs=1e-4)
    assert cal["E2_MPa"] / cal["E1_MPa"] == pytest.approx(inputs.cartilage.E2_MPa / inputs.cartilage.E1_MPa)
    assert cal["solves"] <= 12
    # Stiffer than the uncalibrated start: 10 MPa compresses the joint more than 0.5 mm under 5.4 kN.
    assert cal["E1_MPa"] > inputs.cartilage.E1_MPa


def test_evaluator_outputs_and_closed_form_cop_shift():
    nominal = evaluate_fetlock({"gait": "trot"})
    assert set(nominal) == set(F.OUTPUTS)
    assert all(np.isfinite(v) for v in nominal.values())
    moved = evaluate_fetlock({"gait": "trot", "cop_shift_mm": 10.0})
    inp = read_fetlock_inputs()
    fv = inp.gaits["trot"].vertical_peak_N_per_kg * inp.limb.body_mass_kg
    assert moved["ddf_N"] - nominal["ddf_N"] == pytest.approx(fv * 10.0 / inp.limb.arm("DDF", "dip"), rel=1e-9)
    assert moved["im_N"] == nominal["im_N"]  # the suspensory force follows the angle, not the CoP
    # E2 > 1.5·E1 at ν = 0.4 puts the lateral stress above the normal one: von Mises stays |σ1 − σ2| ≥ 0.
    assert evaluate_fetlock({"gait": "trot", "E1_MPa": 10.0, "E2_MPa": 17.0})["peak_von_mises_MPa"] > 0
    softer = evaluate_fetlock({"gait": "trot", "modulus_scale": 0.5})
    assert softer["p1_contact_area_mm2"] > nominal["p1_contact_area_mm2"]
    assert softer["p1_peak_pressure_MPa"] < nominal["p1_peak_pressure_MPa"]


@pytest.mark.parametrize("p, match", [
    ({"gait": "gallop"}, "gait: 'gallop' is not in the forelimb file"),
    ({"cartilage": "thick"}, "cartilage: expected one of"),
    ({"modulus_scale": 0.0}, "modulus_scale"),
    ({"suspensory": 1.2}, r"unknown parameter\(s\) \['suspensory'\]"),
    ({"cop_shift_mm": -80.0}, "DDF force .* tension alone"),
    ({"modulus_scale": "half"}, "modulus_scale must be a finite number"),
    ({"calibrated": "no"}, "calibrated: expected true or false"),
    ({"branch_scale": 20.0, "ligament_model": "lumped"}, "all of the suspensory force"),
    ({"branch_scale": 0.0}, "must be > 0 with the spring model"),
    ({"ligament_model": "rigid"}, r"ligament_model: 'rigid' is not one of lumped, springs"),
    ({"stance_fraction": 1.5}, "stance_fraction"),
])
def test_evaluator_refuses_bad_parameters(p, match):
    with pytest.raises(InputError, match=match):
        evaluate_fetlock(p)


def test_oat_study_runs_through_articular_study(tmp_path):
    from importlib import resources

    from articular.studies.execute import run_study
    from articular.studies.report import write_report

    text = resources.files("articular.examples").joinpath("data", "fetlock_oat.toml").read_text("utf-8")
    study = tmp_path / "fetlock_oat.toml"
    study.write_text(text, encoding="utf-8")
    s = run_study(study, tmp_path / "st" / "study.sqlite", workers=1, progress=False)
    assert (s.rows_done, s.rows_failed) == (9, 0)
    rep = write_report(study, tmp_path / "rep", store=tmp_path / "st" / "study.sqlite")
    rows = list(csv.DictReader(open(rep["files"]["oat_changes"], encoding="utf-8")))
    by = {(r["perturbation"], r["output"]): r for r in rows}
    nominal = evaluate_fetlock({"gait": "trot"})
    cop = evaluate_fetlock({"gait": "trot", "cop_shift_mm": 10.0})
    r = by[("cop_forward_1cm", "ddf_N")]
    assert float(r["change_percent"]) == pytest.approx(100 * (cop["ddf_N"] / nominal["ddf_N"] - 1), rel=1e-9)
    assert r["flagged"] == "True"
    # +20 % on the IM's stiffness: with the sesamoids free (the packaged spring model) the stiffer IM
    # stretches less, so its force rises by less than 20 % — by what the statics with that IM give.
    r = by[("suspensory_stiffness_plus_20pc", "im_N")]
    inputs = read_fetlock_inputs()
    stiff = inputs.limb.apparatus.scaled(("IM",), 1.2)
    inst = stance_instants(inputs.gaits["trot"], inputs.limb.body_mass_kg, [0.5])[0]
    f0 = limb_forces(inputs.limb, inst).tendon_N["IM"]
    f1 = limb_forces(replace(inputs.limb, apparatus=stiff), inst).tendon_N["IM"]
    assert float(r["change_percent"]) == pytest.approx(100 * (f1 / f0 - 1), rel=1e-9)
    assert 0.0 < float(r["change_percent"]) < 20.0 and r["flagged"] == "False"
    # Resuming computes nothing.
    assert run_study(study, tmp_path / "st" / "study.sqlite", workers=1, progress=False).computed_this_run == 0


def test_example_writes_its_outputs(tmp_path):
    from articular.examples.fetlock import run_fetlock_example

    s = run_fetlock_example(tmp_path / "out", gaits=("walk",), n_frames=5, oat=False)
    out = tmp_path / "out"
    for name in ("midstance.csv", "stance_walk.csv", "summary.json", "limb_midstance.png", "pressure_midstance.png",
                 "stance_curves.png", "mc3_walk_midstance.vtp", "p1_walk_midstance.vtp"):
        assert (out / name).stat().st_size > 200, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["midstance"]["walk"]["p1_peak_pressure_MPa"] > 0
    rows = list(csv.DictReader(open(out / "stance_walk.csv", encoding="utf-8")))
    assert len(rows) == 5 and not any(r.get("error") for r in rows)
    assert s["calibration"]["compression_mm"] == pytest.approx(0.5, abs=1e-4)


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_example_fe_runs_each_gait_and_keeps_each_run(tmp_path, monkeypatch):
    """``fe=True`` solves both articulations at every gait's mid-stance (CalculiX stubbed here: the real runs are
    the slow tests of test_fetlock_fe.py); ``fe_vs_ef.json`` is rewritten after each run, so a crash in the
    third keeps the first two."""
    import articular.pipelines.fetlock_fe as fetlock_fe
    from articular.examples.fetlock import run_fetlock_example

    calls, stop_at = [], [3]

    def fake(inputs, instant, *, articulation, **kw):
        calls.append((round(instant.extension_deg, 6), articulation))
        if len(calls) == stop_at[0]:
            raise RuntimeError("stopped")
        return {"articulation": articulation, "extension_deg": instant.extension_deg, "converged": False,
                "message": "stub", "wall_s": 0.0, "quality": {}}

    monkeypatch.setattr(fetlock_fe, "fetlock_fe_vs_ef", fake)
    with pytest.raises(RuntimeError, match="stopped"):
        run_fetlock_example(tmp_path / "out", gaits=("walk", "trot"), n_frames=3, oat=False, figures=False, fe=True)
    kept = json.loads((tmp_path / "out" / "fe_vs_ef.json").read_text())
    assert list(kept) == ["walk"] and list(kept["walk"]) == ["p1", "sesamoid"]
    assert calls[0][0] == calls[1][0] != calls[2][0]          # walk twice, then trot
    stop_at[0] = None
    s = run_fetlock_example(tmp_path / "out2", gaits=("walk", "trot"), n_frames=3, oat=False, figures=False, fe=True)
    assert {g: list(v) for g, v in s["fe_vs_ef"].items()} == {"walk": ["p1", "sesamoid"], "trot": ["p1", "sesamoid"]}
    assert s["fe_vs_ef"]["trot"]["sesamoid"]["gait"] == "trot"
    assert sum("FE sesamoid–MC3 (trot) did not finish: stub" in w for w in s["warnings"]) == 1


def test_example_checks_inputs_before_writing(tmp_path):
    from articular.examples.fetlock import run_fetlock_example

    with pytest.raises(InputError, match="unknown gait"):
        run_fetlock_example(tmp_path / "out", gaits=("gallop",))
    assert not (tmp_path / "out").exists()
    bad = tmp_path / "fetlock.toml"
    bad.write_text('[geometry]\ncondyle_radius_mm = { value = 23.0, unit = "mm" }\n', encoding="utf-8")
    with pytest.raises(InputError, match=r"missing condyle_offset_mm"):
        run_fetlock_example(tmp_path / "out2", fetlock_file=bad)
    assert not (tmp_path / "out2").exists()
    bad.write_text("[geometry]\ncondyle_radius_mm = 23.0\n", encoding="utf-8")  # no unit: refused, not guessed
    with pytest.raises(InputError, match=r"condyle_radius_mm: expected a table .* state the unit"):
        run_fetlock_example(tmp_path / "out3", fetlock_file=bad)
    # A gait whose flexors would have to push at mid-stance: named with its file before anything is written.
    from importlib import resources

    limb = resources.files("articular.musculoskeletal").joinpath("data", "equine_forelimb.toml").read_text("utf-8")
    pushing = tmp_path / "limb.toml"
    pushing.write_text(limb.replace('cop_dorsal_mm = { value = 25.0, unit = "mm", source = "ESTIMATE: as walk" }',
                                    'cop_dorsal_mm = { value = -90.0, unit = "mm", source = "x" }', 1), "utf-8")
    with pytest.raises(InputError, match=r"limb.toml \[gait.trot\] at mid-stance: DDF force"):
        run_fetlock_example(tmp_path / "out4", forelimb_file=pushing)
    assert not (tmp_path / "out4").exists()


def test_cli_example_fetlock(tmp_path):
    from typer.testing import CliRunner

    from articular.cli.main import app

    r = CliRunner().invoke(app, ["example", "fetlock", "--gait", "trot", "--frames", "3", "--no-oat",
                                 "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert "trot" in r.output and "calibrated" in r.output
    r = CliRunner().invoke(app, ["example", "fetlock", "--gait", "gallop", "--out", str(tmp_path / "o2")])
    assert r.exit_code == 2 and "unknown gait(s) gallop" in r.output
    for args, msg in ((["--frames", "0"], "--frames: expected a whole number from 3"),
                      (["--gait", "trot,trot"], "names a gait twice"),
                      (["--gait", ","], "give gait names separated by commas"),
                      (["--modulus", "5"], "--modulus: not an option of the fetlock example")):
        r = CliRunner().invoke(app, ["example", "fetlock", *args, "--out", str(tmp_path / "o3")])
        assert r.exit_code == 2 and msg in r.output, (args, r.output)
    assert not (tmp_path / "o3").exists()


def _write_stance(path, instants, times, columns=None):
    import csv as _csv

    cols = columns or ["time_s", "vertical_N", "longitudinal_N", "cop_dorsal_mm", "extension_deg", "cde_N", "lde_N"]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = _csv.writer(fh)
        w.writerow(cols)
        for t, x in zip(times, instants):
            w.writerow([t] + [getattr(x, c) for c in cols[1:]])
    return path


def test_measured_stance_reproduces_the_parametric_one(tmp_path, inputs):
    """The trot sampled into a stance CSV gives the trot's mid-stance outputs (the CSV holds that instant)."""
    g = inputs.gaits["trot"]
    t = np.linspace(0.0, 1.0, 21)  # 0.5 is a sample: interpolation exact there
    csv_path = _write_stance(tmp_path / "horse2.csv", stance_instants(g, inputs.limb.body_mass_kg, t), t * g.stance_s)
    a = evaluate_fetlock({"gait": "trot"})
    b = evaluate_fetlock({"stance_csv": str(csv_path)})
    for k in ("mcp_moment_Nm", "sdf_N", "ddf_N", "p1_force_N"):
        assert b[k] == pytest.approx(a[k], rel=1e-9), k
    assert b["p1_peak_pressure_MPa"] == pytest.approx(a["p1_peak_pressure_MPa"], rel=1e-6)
    from articular.examples.fetlock import run_fetlock_example

    s = run_fetlock_example(tmp_path / "out", gaits=(), stance_csv=[csv_path], n_frames=5, oat=False, figures=False)
    assert list(s["midstance"]) == ["horse2"]
    assert (tmp_path / "out" / "stance_horse2.csv").is_file()


@pytest.mark.parametrize("edit, match", [
    (lambda rows: [rows[0] + ["extension_dg"]] + [r + ["1"] for r in rows[1:]], r"unknown column\(s\) extension_dg"),
    (lambda rows: [rows[0]] + rows[1:][::-1], "time_s must increase"),
    (lambda rows: [rows[0]] + [r[:4] + ["150"] + r[5:] for r in rows[1:]], r"row 2: extension_deg: MCP extension 150"),
    (lambda rows: [rows[0]] + [r[:1] + ["abc"] + r[2:] for r in rows[1:]], r"row 2, column vertical_N: 'abc'"),
])
def test_bad_stance_csv(tmp_path, inputs, edit, match):
    import csv as _csv

    from articular.musculoskeletal.equine_forelimb import read_stance_csv

    g = inputs.gaits["trot"]
    t = np.linspace(0.0, 1.0, 5)
    good = _write_stance(tmp_path / "s.csv", stance_instants(g, 500.0, t), t * g.stance_s)
    rows = list(_csv.reader(open(good, encoding="utf-8")))
    with open(good, "w", newline="", encoding="utf-8") as fh:
        _csv.writer(fh).writerows(edit(rows))
    with pytest.raises(InputError, match=match):
        read_stance_csv(good)


def test_unreachable_calibration_names_the_file(tmp_path):
    from importlib import resources

    text = resources.files("articular.geometry").joinpath("data", "equine_fetlock.toml").read_text("utf-8")
    bad = tmp_path / "joint.toml"
    bad.write_text(text.replace('compression_mm = { value = 0.5,', 'compression_mm = { value = 3.5,'), "utf-8")
    with pytest.raises(InputError, match=r"joint.toml \[calibration\]: 3.5 mm .* cannot be reached"):
        calibrate_cartilage(read_fetlock_inputs(fetlock=bad))


def test_user_meshes_reproduce_the_parametric_joint(tmp_path, inputs):
    """The parametric surfaces written as a 'scan' (at 35° of extension, P1's normals reversed) and read back
    with the generic 1 mm thickness give the parametric joint's generic-cartilage results."""
    from articular.geometry.fetlock import p1_pose
    from articular.io.surfaces import write_vtp
    from articular.pipelines.fetlock import fetlock_geometry, read_fetlock_meshes, unloaded_sesamoid_turn_deg

    geo = fetlock_geometry(inputs.dimensions, "subject")
    folder = tmp_path / "scan"
    folder.mkdir()
    write_vtp(folder / "mc3.vtp", geo.mc3, {})
    write_vtp(folder / "p1.vtp", geo.p1.transformed(p1_pose(35.0)).flipped(), {})
    # the scan's sesamoids sit where the model puts them at its posture, unloaded (the springs' balance)
    turn = unloaded_sesamoid_turn_deg(inputs, 35.0)
    assert 0.5 * 35.0 < turn < 35.0
    write_vtp(folder / "sesamoids.vtp", geo.sesamoids.transformed(p1_pose(turn)), {})
    user = read_fetlock_meshes(inputs, folder, scan_extension_deg=35.0)
    assert user.files["thickness_mc3"] == f"uniform {inputs.dimensions.generic_thickness_mm} mm"
    a = evaluate_fetlock({"gait": "trot", "cartilage": "generic", "E1_MPa": 29.0, "E2_MPa": 29.0})
    b = evaluate_fetlock({"gait": "trot", "meshes_dir": str(folder), "scan_extension_deg": 35.0,
                          "E1_MPa": 29.0, "E2_MPa": 29.0})
    for k in ("p1_peak_pressure_MPa", "p1_contact_area_mm2", "sesamoid_peak_pressure_MPa"):
        assert b[k] == pytest.approx(a[k], rel=1e-6), k
    with pytest.raises(InputError, match="no sesamoids surface"):
        (folder / "sesamoids.vtp").unlink()
        read_fetlock_meshes(inputs, folder)


def test_rim_loading_is_measured_and_warned(tmp_path, inputs):
    """The share of an articulation's force on its moving surface's rim faces: zero for a load the
    surface holds well inside its edges (a fifth of the walk's P1 force; its contact stays 2.7 mm,
    about three faces, from the rim), and past the example's
    2 % warning for the sesamoids at canter, where the facets (±32°) are small for the contact."""
    from articular.pipelines.fetlock import fetlock_geometry, solve_articulation
    from articular.geometry.fetlock import p1_pose

    cal = F.calibrate_cached(inputs)
    cart = replace(inputs.cartilage, E1_MPa=cal["E1_MPa"], E2_MPa=cal["E2_MPa"])
    geo = fetlock_geometry(inputs.dimensions, "subject")
    axis = np.array([np.sin(np.radians(30.0)), -np.cos(np.radians(30.0))])   # along P1 at 30° of extension
    light = solve_articulation("p1", geo.p1, geo.p1_thickness_mm, geo, cart, 2500.0 * axis, p1_pose(30.0))
    assert light.metrics["edge_force_fraction"] == 0.0 and light.metrics["edge_loaded"] == 0.0
    canter = stance_instants(inputs.gaits["canter"], inputs.limb.body_mass_kg, [0.5])[0]
    _, contacts = solve_instant(replace(inputs, cartilage=cart), canter)
    assert contacts["sesamoid"].metrics["edge_force_fraction"] > 0.02
    from articular.examples.fetlock import run_fetlock_example

    s = run_fetlock_example(tmp_path / "out", gaits=("canter",), n_frames=3, oat=False, figures=False)
    assert any("reaches the edge of the sesamoid facets" in w for w in s["warnings"])


def test_the_sesamoids_reference_turn_as_a_study_factor():
    """``sesamoid_turn_shift_deg`` moves the ten springs' reference turn (the estimate that places the
    facets): at canter the forces move within 2 % while the sesamoids' peak pressure, near their
    facets' rim, moves by tens of percent (measured −21 / +94 % for −5 / +5°). The lumped model refuses it."""
    base = evaluate_fetlock({"gait": "canter"})
    for shift, sign in ((-5.0, -1.0), (5.0, 1.0)):
        r = evaluate_fetlock({"gait": "canter", "sesamoid_turn_shift_deg": shift})
        for k in ("p1_force_N", "sesamoid_force_N"):
            assert r[k] == pytest.approx(base[k], rel=2e-2)
        change = r["sesamoid_peak_pressure_MPa"] / base["sesamoid_peak_pressure_MPa"] - 1.0
        assert sign * change > 0.1
    with pytest.raises(InputError, match="sesamoid_turn_shift_deg: moves the ten-spring model's reference turn"):
        evaluate_fetlock({"gait": "canter", "sesamoid_turn_shift_deg": 5.0, "ligament_model": "lumped"})
