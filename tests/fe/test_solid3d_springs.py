"""Springs between rigid bodies in the CalculiX deck (ligaments in the 3-D FE tier)."""

import shutil

import numpy as np
import pytest

from articular.errors import InputError
from articular.fe.solid3d.deck import LoadStep, Part, SolidModel, Spring, write_deck
from articular.fe.solid3d.mesh import box_mesh

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")


def _block(name: str, x0: float) -> Part:
    m = box_mesh(np.array([x0, x0 + 2.0]), np.array([0.0, 2.0]), np.array([0.0, 2.0]))
    return Part(name, m.nodes_mm, m.elements, "C3D8", rigid=True)


def _model(force_N: float, spring: Spring) -> SolidModel:
    step = LoadStep("pull", displacement_mm={"a": (0.0, 0.0, 0.0), "b": (None, 0.0, 0.0)},
                    force_N={"b": (force_N, None, None)}, nlgeom=True)
    return SolidModel((_block("a", 0.0), _block("b", 30.0)), (), (), (step,), springs=(spring,))


def _blankevoort_spring(slack_mm: float, k_N: float, length_mm: float) -> Spring:
    from articular.fe.solid3d.joint import blankevoort_table

    e, f = blankevoort_table(length_mm, slack_mm, k_N)
    return Spring("lig", "a", np.array([2.0, 1.0, 1.0]), "b", np.array([2.0 + length_mm, 1.0, 1.0]), e, f)


@needs_ccx
def test_a_rigid_body_on_a_blankevoort_spring_stops_where_the_law_balances_the_load(tmp_path):
    from scipy.optimize import brentq

    from articular.fe.solid3d.run import run_solid
    from articular.musculoskeletal.ligament_law import blankevoort_force

    # 3.7 % strain as built (22.8 N, in the toe region: ε_t = 6 %); both loads exceed it, so the one increment
    # stays taut — a spring alone has no stiffness once slack
    L0, slack, k = 28.0, 27.0, 2000.0
    sp = _blankevoort_spring(slack, k, L0)
    for F in (40.0, 150.0):                     # the toe region and the linear region
        res = run_solid(_model(F, sp), workdir=tmp_path / f"f{F:g}")
        assert res.converged, res.message
        length = brentq(lambda L: blankevoort_force(L, slack, k) - F, slack, 2 * slack)
        # the table is linear between points 0.05 % strain apart: the interpolation error in length is
        # far below 1e-3 mm; CalculiX's equilibrium tolerance is 5e-3 of the load
        assert res.reference_displacement_mm["b"][-1, 0] == pytest.approx(length - L0, abs=2e-3)
        assert res.spring_length_mm["lig"][-1] == pytest.approx(length, abs=2e-3)
        assert res.spring_force_N["lig"][-1] == pytest.approx(F, rel=5e-3)
        # the spring pulls a towards b (+x): its support reacts with −F
        assert res.reference_force_N["a"][-1, 0] == pytest.approx(-F, rel=5e-3)


def test_spring_table_and_ends_are_checked(tmp_path):
    sp = _blankevoort_spring(27.0, 2000.0, 28.0)
    bad = Spring("lig", "a", sp.point_a_mm, "b", sp.point_b_mm, sp.elongation_mm[::-1], sp.force_N[::-1])
    with pytest.raises(InputError, match="increase strictly"):
        write_deck(_model(10.0, bad), tmp_path / "x.inp")
    same = Spring("lig", "a", sp.point_a_mm, "a", sp.point_b_mm, sp.elongation_mm, sp.force_N)
    with pytest.raises(InputError, match="both ends"):
        write_deck(_model(10.0, same), tmp_path / "x.inp")
    text_model = _model(10.0, sp)
    write_deck(text_model, tmp_path / "ok.inp")
    text = (tmp_path / "ok.inp").read_text()
    assert "TYPE=SPRINGA" in text and "*SPRING, ELSET=SPRING_LIG, NONLINEAR" in text


def test_blankevoort_table_spans_slack_to_failure_and_matches_the_law():
    from articular.fe.solid3d.joint import blankevoort_table
    from articular.musculoskeletal.ligament_law import blankevoort_force

    e, f = blankevoort_table(28.0, 27.0, 2000.0)
    assert e[0] <= -28.0 + 1e-9 and f[0] == 0.0            # shortening to nothing: slack
    L = 28.0 + np.linspace(e[0], e[-1], 2001)
    assert (L[-1] / 27.0 - 1.0) >= 0.5                       # past any ligament's failure strain
    np.testing.assert_allclose(np.interp(L - 28.0, e, f), blankevoort_force(L, 27.0, 2000.0), atol=0.02 * 2000.0 * 1e-3)


def test_load_points_join_their_body_and_are_checked(tmp_path):
    """A tendon's insertion is a node of its body's rigid set, loaded by ``*CLOAD`` in the steps that name it."""
    from dataclasses import replace

    from articular.fe.solid3d.deck import LoadPoint

    sp = _blankevoort_spring(27.0, 2000.0, 28.0)
    step = LoadStep("pull", displacement_mm={"a": (0.0, 0.0, 0.0), "b": (None, 0.0, 0.0)},
                    point_force_N={"tendon": (12.5, 0.0, -3.0)})
    model = replace(_model(40.0, sp), steps=(step,), load_points=(LoadPoint("tendon", "b", np.array([31.0, 1.0, 5.0])),))
    numbering = write_deck(model, tmp_path / "a.inp")
    node = numbering.load_point_nodes["tendon"]
    text = (tmp_path / "a.inp").read_text()
    assert f"{node}, 31, 1, 5" in text
    # in body b's rigid set, and loaded along x and z only (a zero component is not written)
    b_sets = text.split("*NSET, NSET=B_N")[1:]
    assert any(str(node) in chunk.split("*")[0].replace(",", " ").split() for chunk in b_sets)
    assert f"{node}, 1, 12.5" in text and f"{node}, 3, -3" in text and f"{node}, 2," not in text
    with pytest.raises(InputError, match="not load points"):
        write_deck(replace(model, load_points=()), tmp_path / "b.inp")
    with pytest.raises(InputError, match="finite"):
        write_deck(replace(model, load_points=(LoadPoint("tendon", "b", np.array([np.nan, 1.0, 5.0])),)),
                   tmp_path / "c.inp")
