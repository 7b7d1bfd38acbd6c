"""SPEC §5.3's layered sphere–plane indentation built in 3-D (quarter model, CalculiX) against the own
axisymmetric solver (issue #11: ≤ 3 % in force)."""

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "indent_example.toml"


def _spec(radial_size_mm: float = 0.8, bone_elements: int = 3):
    from articular.fe.spec import load_indentation_spec

    spec = load_indentation_spec(EXAMPLE)
    return replace(spec, mesh=replace(spec.mesh, radial_size_mm=radial_size_mm, bone_elements=bone_elements))


def test_the_quarter_disc_covers_its_quarter_and_keeps_both_cut_edges():
    from articular.fe.solid3d.layered_indentation import quarter_disc

    v, f = quarter_disc(25.0, 0.8, 11.6, 1.15)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normals = np.cross(b - a, c - a)
    assert np.all(normals[:, 2] > 0)
    # the polygon inscribed in the arc: short of π W²/4 by about the segments' sagitta, under 0.5 % here
    area = 0.5 * normals[:, 2].sum()
    assert area == pytest.approx(np.pi * 25.0 ** 2 / 4.0, rel=5e-3)
    assert area < np.pi * 25.0 ** 2 / 4.0
    r = np.hypot(v[:, 0], v[:, 1])
    assert r.max() == pytest.approx(25.0, abs=1e-9)
    # nodes on both symmetry planes, all the way out
    assert np.hypot(*v[np.abs(v[:, 0]) < 1e-12, :2].T).max() == pytest.approx(25.0)
    assert np.hypot(*v[np.abs(v[:, 1]) < 1e-12, :2].T).max() == pytest.approx(25.0)


def test_the_3d_model_has_the_axisymmetric_geometry_and_penalty():
    from articular.fe.solid3d.layered_indentation import layered_indentation_model
    from articular.fe.spec import build_problem

    spec = _spec()
    model, facts = layered_indentation_model(spec, points=4)
    tibia, femur = model.part("tibia"), model.part("femur")
    # the femoral articular nodes on the sphere R = 40 about (0, 0, 40); its bone's inner nodes at R − 2.3 − 5
    art = femur.nodes_mm[np.unique(femur.face_corners("articular"))]
    assert np.linalg.norm(art - [0.0, 0.0, 40.0], axis=1) == pytest.approx(40.0, abs=1e-9)
    # (the wedges are straight-sided: a mid-edge node sits on its chord, the sagitta e²/8ρ inside the sphere —
    # 27 µm for the largest edge, 3.3 mm on the articular rim, 2.7 mm at ρ = 32.7 mm)
    inner = np.linalg.norm(femur.nodes_mm[femur.node_sets["bone"]] - [0.0, 0.0, 40.0], axis=1)
    assert inner.max() == pytest.approx(40.0 - 2.3 - 5.0, abs=1e-9)
    assert inner.min() > 40.0 - 2.3 - 5.0 - 0.03
    # the sphere's articular surface reaches 0.8 × the plane's radius, as the axisymmetric mesh's does
    assert np.hypot(*art[:, :2].T).max() == pytest.approx(0.8 * 25.0, abs=1e-9)
    # the tibial cartilage's top at z = 0 and its bone's base at −2.1 − 5
    top = tibia.nodes_mm[np.unique(tibia.face_corners("articular"))]
    assert np.all(top[:, 2] == 0.0)
    assert tibia.nodes_mm[tibia.node_sets["bone"]][:, 2] == pytest.approx(-7.1, abs=1e-12)
    # symmetry sets: every cut-face node off the tied bone nodes
    for p in (tibia, femur):
        assert np.all(np.abs(p.nodes_mm[p.node_sets["x0"], 0]) < 1e-9)
        assert not np.intersect1d(p.node_sets["x0"], p.node_sets["bone"]).size
    assert facts["penalty_MPa_per_mm"] == pytest.approx(build_problem(spec).penalty_MPa_per_mm, rel=1e-12)
    assert facts["depths_mm"] == pytest.approx([0.25, 0.5, 0.75, 1.0])
    # the cartilage and the bone each get their own law
    assert {s.name for s in tibia.sections} == {"cartilage", "bone_block"}


@pytest.mark.slow      # ≈ 10 min on 2 cores: the 3-D check of the axisymmetric solver (docs/fe3d.md)
@needs_ccx
def test_spec_53_in_3d_meets_the_axisymmetric_force_curve():
    """The SPEC §5.3 Yeoh case (docs/indent_example.toml) at 0.8 mm in-plane elements in 3-D against the own
    axisymmetric solver on its default 0.4 mm mesh: force within 3 % at every depth (the issue's bound; measured
    −1.6, −0.9, −1.0, −1.0 % at 0.25 … 1.0 mm). The 17.2 GPa bone takes one wedge through its depth in 3-D (the
    axisymmetric force changes by 5e-6 between three bone rows and one)."""
    from articular.fe.solid3d.layered_indentation import layered_indentation_3d
    from articular.fe.spec import load_indentation_spec, run_spec

    curve = layered_indentation_3d(_spec(0.8, bone_elements=1), points=4, timeout_s=5400)
    assert curve.converged, curve.message
    ref = run_spec(load_indentation_spec(EXAMPLE), engine="articular")
    assert ref.converged
    expected = np.interp(curve.indentation_mm, ref.indentation_mm, ref.force_N)
    assert curve.force_N == pytest.approx(expected, rel=0.03)
