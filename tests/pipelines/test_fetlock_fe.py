"""The fetlock's FE case: the deck is built from the EF's joint and load; the CalculiX run is slow.

The fast test checks the model (parts, wedges, the approach, the load) without running CalculiX;
the slow one runs it and compares FE with EF (tolerances there are the comparison's, stated).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from articular.errors import InputError
from articular.musculoskeletal.equine_forelimb import stance_instants
from articular.pipelines.fetlock import read_fetlock_inputs


@pytest.fixture(scope="module")
def calibrated():
    from articular.pipelines.fetlock import calibrate_cartilage

    inp = read_fetlock_inputs()
    cal = calibrate_cartilage(inp)
    return replace(inp, cartilage=replace(inp.cartilage, E1_MPa=cal["E1_MPa"], E2_MPa=cal["E2_MPa"]))


def test_model_is_built_from_the_ef_case(calibrated):
    from articular.pipelines.fetlock_fe import fetlock_fe_model

    inst = stance_instants(calibrated.gaits["walk"], calibrated.limb.body_mass_kg, [0.5])[0]
    model, info = fetlock_fe_model(calibrated, inst, spacing_mm=2.0, layers=2)
    assert [p.name for p in model.parts] == ["mc3", "p1"]
    assert all(p.element_type == "C3D15" for p in model.parts)
    assert 1000 < info["wedges"]["p1"] < info["wedges"]["mc3"] < 10000
    # The load is the statics' P1–MC3 force, pushing P1 into MC3; the EF balances it at full load.
    assert np.linalg.norm(info["load_N"]) == pytest.approx(info["ef"]["force_N"], rel=3e-2)
    assert info["material"]["law"] == "neo_hookean"
    assert info["material"]["small_strain_E_MPa"] == pytest.approx(calibrated.cartilage.E1_MPa)
    # The approach (EF at 5 % of the load) moves P1 into MC3, along the load.
    a, load = np.asarray(info["approach_mm"]), np.asarray(info["load_N"])
    assert a @ load > 0
    # placed there in the deck (the default), one force step; or a displacement step there first
    (step,) = model.steps
    assert step.force_N["p1"] == pytest.approx(tuple(load))
    assert model.start_pose["p1"].translation_mm == pytest.approx(tuple(a), abs=0.0)
    stepped, _ = fetlock_fe_model(calibrated, inst, spacing_mm=2.0, layers=2, start="approach_step")
    assert [s.name for s in stepped.steps] == ["approach", "load"] and not stepped.start_pose
    assert stepped.steps[0].displacement_mm["p1"] == pytest.approx(tuple(a), abs=0.0)
    with pytest.raises(InputError, match="fetlock FE: start is"):
        fetlock_fe_model(calibrated, inst, spacing_mm=2.0, layers=2, start="")


def test_orthotropic_cartilage_takes_its_axes_from_the_layer(calibrated):
    from articular.pipelines.fetlock_fe import fetlock_fe_model

    inst = stance_instants(calibrated.gaits["walk"], calibrated.limb.body_mass_kg, [0.5])[0]
    ortho = replace(calibrated, cartilage=replace(calibrated.cartilage, E2_MPa=0.5 * calibrated.cartilage.E1_MPa))
    with pytest.raises(InputError, match="transversely_isotropic"):
        fetlock_fe_model(ortho, inst, law="neo_hookean")
    with pytest.raises(InputError, match="friction"):
        fetlock_fe_model(ortho, inst, friction=-0.1)
    model, info = fetlock_fe_model(ortho, inst, spacing_mm=2.0, layers=2, friction=0.02)
    assert info["material"]["law"] == "transversely_isotropic" and not info["material"]["nlgeom"]
    assert info["material"]["E2"] == pytest.approx(0.5 * ortho.cartilage.E1_MPa)
    assert model.contacts[0].friction == 0.02
    for p in model.parts:
        (sec,) = p.sections
        assert len(sec.elements) == len(p.elements)
        # axis 1 of every wedge along its column's articular face normal (SPEC §5.2's contact direction):
        # the top wedges' own upper faces, and each deeper wedge the same as the one above it
        top, _ = p.face_sets["articular"]
        corners = p.nodes_mm[p.elements[top, 3:6]]
        n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        n /= np.linalg.norm(n, axis=1)[:, None]
        assert np.einsum("ij,ij->i", sec.axes[top], n) == pytest.approx(1.0, abs=1e-12)
        below = np.setdiff1d(np.arange(len(p.elements)), top)
        assert np.array_equal(sec.axes[below], sec.axes[top][below % len(top)]), p.name


@pytest.mark.slow
def test_fe_agrees_with_ef_on_the_walk(calibrated):
    """P1–MC3 at walk mid-stance (≈ 13 kN), 2 mm wedges, 2 layers, ≈ 4 min of CalculiX.

    Measured (session 12): FE peak over 2 mm² 21.47 MPa against EF 21.63 (0.7 %), contact area
    1423 mm² (all-corners rule) against 1255 (12.5 %), mean pressure 9.1 %. Tolerances: the FE
    force balances the load to its solver's tolerance (1 %); peak pressure within 10 % and area
    within 25 % — the 2 mm wedges' discretisation (the area's three counting rules alone span
    1423–1873 mm²) plus the EF's own approximation. Session 22, the springs' loads (12.0 kN), P1 placed at the
    approach (the default): 19.93 against 19.94 MPa, 1413 against 1237 mm², 266 s (413 s with the approach step,
    whose values it matches to 0.5 %).
    """
    from articular.pipelines.fetlock_fe import fetlock_fe_vs_ef

    inst = stance_instants(calibrated.gaits["walk"], calibrated.limb.body_mass_kg, [0.5])[0]
    r = fetlock_fe_vs_ef(calibrated, inst, spacing_mm=2.0, layers=2, load_increments=8, timeout_s=1500)
    assert r["converged"], r["message"]
    assert r["fe"]["force_N"] == pytest.approx(np.linalg.norm(r["load_N"]), rel=1e-2)
    assert r["percent_difference"]["peak_pressure_2mm2_MPa"] < 10.0
    assert r["percent_difference"]["contact_area_mm2"] < 25.0


@pytest.mark.slow
def test_fe_converges_at_the_trot_when_placed(calibrated):
    """P1–MC3 at the trot's mid-stance (26.9 kN), ≈ 4 min of CalculiX: P1 placed at the EF's approach in the deck.

    Measured (session 22): placed, 43 Newton iterations, 247 s; FE peak over 2 mm² 35.35 MPa against EF 35.03
    (0.9 %), area 1714 against 1552 mm² (9.9 %). With the approach step (``start="approach_step"``) the same
    case stops with "too many cutbacks" at 84 % of the load after 522 s (as in sessions 14–21). Tolerances as
    the walk's.
    """
    from articular.pipelines.fetlock_fe import fetlock_fe_vs_ef

    inst = stance_instants(calibrated.gaits["trot"], calibrated.limb.body_mass_kg, [0.5])[0]
    r = fetlock_fe_vs_ef(calibrated, inst, spacing_mm=2.0, layers=2, load_increments=8, timeout_s=1500)
    assert r["converged"], r["message"]
    assert r["start"] == "placed" and np.linalg.norm(r["load_N"]) > 2.5e4
    assert r["fe"]["force_N"] == pytest.approx(np.linalg.norm(r["load_N"]), rel=1e-2)
    assert r["percent_difference"]["peak_pressure_2mm2_MPa"] < 10.0
    assert r["percent_difference"]["contact_area_mm2"] < 25.0


@pytest.mark.slow
def test_orthotropic_fe_agrees_with_the_linear_ef(calibrated):
    """E2 = E1/2, axes from the layer, linear geometry, against the EF's linear law (≈ 4 min of CalculiX).

    Measured (session 13): FE peak over 2 mm² 16.24 MPa against EF 16.52 (1.7 %), contact area 1658
    against 1471 mm² (12 %); isotropic, the same FE gives 19.42 against 19.58 (0.8 %). Halving E2 lowers
    the FE peak by 16.4 % and the EF's by 15.6 % (its confined modulus C11, 62.6 → 39.9 MPa). Tolerances as
    the neo-Hookean case: force to 1 % (solver), peak within 5 %, area within 25 % (2 mm wedges).
    """
    from articular.pipelines.fetlock_fe import fetlock_fe_vs_ef

    inst = stance_instants(calibrated.gaits["walk"], calibrated.limb.body_mass_kg, [0.5])[0]
    ortho = replace(calibrated, cartilage=replace(calibrated.cartilage, E2_MPa=0.5 * calibrated.cartilage.E1_MPa))
    r = fetlock_fe_vs_ef(ortho, inst, spacing_mm=2.0, layers=2, load_increments=8, timeout_s=1500)
    assert r["converged"], r["message"]
    assert r["material"]["law"] == "transversely_isotropic" and r["ef"]["law"] == "linear"
    assert r["fe"]["force_N"] == pytest.approx(np.linalg.norm(r["load_N"]), rel=1e-2)
    assert r["percent_difference"]["peak_pressure_2mm2_MPa"] < 5.0
    assert r["percent_difference"]["contact_area_mm2"] < 25.0


def test_fe_medial_and_lateral_split_at_z_zero():
    """A flat contact, 1 MPa at the medial nodes (z < 0) and 3 MPa at the others: each side's area is its half
    and its mean the mean of its faces' pressures (equal faces, all corners in contact), to round-off."""
    from articular.fe.solid3d.bonded_layer import grid_triangles
    from articular.fe.solid3d.run import SurfaceResult, _normals
    from articular.pipelines.fetlock_fe import _fe_sides

    v, f = grid_triangles(np.linspace(0, 4, 5), np.linspace(-2, 2, 5))
    v = v[:, [0, 2, 1]]                                   # the grid in the x–z plane: z is medial–lateral
    p = np.where(v[:, 2] < 0, 1.0, 3.0)
    # a face's side is its centroid's, as the EF's
    area, n = _normals(v, f)
    s = SurfaceResult("mc3", "articular", np.arange(len(v)), v, f, area, n, np.zeros_like(v), p,
                      np.ones(len(v), bool))
    out = _fe_sides(s)
    assert out["contact_area_medial_mm2"] == pytest.approx(8.0) and out["contact_area_lateral_mm2"] == pytest.approx(8.0)
    zc = v[f].mean(axis=1)[:, 2]
    expect_med = np.mean(p[f][zc < 0])
    assert out["mean_pressure_medial_MPa"] == pytest.approx(expect_med)
    assert out["mean_pressure_lateral_MPa"] > out["mean_pressure_medial_MPa"]
