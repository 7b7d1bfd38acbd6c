"""3-D FE contact on CalculiX (articular.fe.solid3d): meshes, the deck, the Hertz check.

The Hertz bounds come from what the model leaves out of the closed form (articular.fe.solid3d.hertz
and docs/fe3d.md): the FE is stiffer than the half-space because its block ends 30 contact radii
down (≈ +2 % in force) and because the contact edge is smeared over one element (≈ +2 % at
a/8); measured +4.2 %. Inside 0.8·a the pressure is not affected by either: measured 0.25 % at
the axis, 0.5 % RMS of p₀.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from articular.errors import InputError
from articular.fe.solid3d import run as run_module
from articular.fe.solid3d.deck import (
    FACE_NODES,
    ContactPair,
    LoadStep,
    Part,
    SolidModel,
    Support,
    check_elements,
    write_deck,
)
from articular.fe.solid3d.hertz import HertzCase, hertz_comparison, hertz_model
from articular.fe.solid3d.mesh import box_mesh, graded_axis, sphere_cap_mesh
from articular.fe.solid3d.run import _normals, run_solid

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")


def _hex_volume(x: np.ndarray, el: np.ndarray) -> np.ndarray:
    """Exact volume of trilinear hexahedra: six tetrahedra around the 0–6 diagonal."""
    tets = ((0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6))
    v = 0.0
    for a, b, c, d in tets:
        A, B, C, D = x[el[:, a]], x[el[:, b]], x[el[:, c]], x[el[:, d]]
        v = v + np.einsum("ij,ij->i", np.cross(B - A, C - A), D - A) / 6.0
    return v


def test_graded_axis_is_fine_then_grows_and_ends_on_the_length():
    x = graded_axis(30.0, 0.125, 1.3, 1.5)
    h = np.diff(x)
    assert x[0] == 0.0 and x[-1] == 30.0
    assert np.allclose(h[: int(round(1.3 / 0.125))], 0.125)       # uniform where it is fine
    assert np.all(h[1:-1] / h[:-2] <= 1.5 + 1e-12)                  # never grows faster than asked
    with pytest.raises(InputError, match="fine"):
        graded_axis(1.0, 0.5, 2.0)


def test_box_mesh_fills_the_box_with_positive_elements():
    x, z = graded_axis(3.0, 0.25, 1.0, 1.4), -graded_axis(2.0, 0.25, 0.5, 1.4)[::-1]
    m = box_mesh(x, x, z)
    check_elements(m.nodes_mm, m.elements, "C3D8")
    assert _hex_volume(m.nodes_mm, m.elements).sum() == pytest.approx(3.0 * 3.0 * 2.0, rel=1e-12)
    assert np.allclose(m.nodes_mm[m.node_sets["z1"], 2], 0.0) and np.allclose(m.nodes_mm[m.node_sets["x0"], 0], 0.0)
    top = Part("b", m.nodes_mm, m.elements, "C3D8", material=["*ELASTIC", "1, 0.3"],
               face_sets={"top": (m.faces["top"], np.full(len(m.faces["top"]), 2)),
                          "bottom": (m.faces["bottom"], np.full(len(m.faces["bottom"]), 1))})
    for name, sign in (("top", 1.0), ("bottom", -1.0)):
        area, normal = _normals(m.nodes_mm, top.face_corners(name))
        assert area.sum() == pytest.approx(9.0, rel=1e-12)
        assert np.allclose(normal[np.unique(top.face_corners(name))], [0.0, 0.0, sign])   # outward


def test_face_tables_point_out_of_the_element():
    tet = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    hexa = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
    for shape, x in (("tet", tet), ("hex", hexa)):
        for face, local in FACE_NODES[shape].items():
            f = x[list(local)]
            n = np.cross(f[1] - f[0], f[2] - f[0])
            assert n @ (f.mean(axis=0) - x.mean(axis=0)) > 0, (shape, face)


def test_inverted_elements_are_refused_by_part():
    tet = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    check_elements(tet, np.array([[0, 1, 2, 3]]), "C3D4")
    with pytest.raises(InputError, match=r"part 'femoral'.*1 of 1 C3D4 elements are inverted.*swapped"):
        check_elements(tet, np.array([[0, 2, 1, 3]]), "C3D4", part="femoral")
    m = box_mesh(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    with pytest.raises(InputError, match="inverted"):
        check_elements(m.nodes_mm, m.elements[:, [4, 5, 6, 7, 0, 1, 2, 3]], "C3D8")
    with pytest.raises(InputError, match="C3D10 elements need 10 nodes"):
        check_elements(tet, np.array([[0, 1, 2, 3]]), "C3D10")


def test_cap_lies_on_the_sphere_and_faces_down():
    cap = sphere_cap_mesh(10.0, np.linspace(0, 2, 5), np.linspace(0, 2, 5), thickness_mm=0.5, gap_mm=0.01)
    lower = cap.nodes_mm[cap.elements[:, :4]].reshape(-1, 3)
    assert np.allclose(np.linalg.norm(lower - [0.0, 0.0, 10.01], axis=1), 10.0)
    p = Part("s", cap.nodes_mm, cap.elements, "C3D8", rigid=True, face_sets={"c": (cap.faces["contact"], np.ones(16, int))})
    _, normal = _normals(cap.nodes_mm, p.face_corners("c"))
    ids = np.unique(p.face_corners("c"))
    radial = cap.nodes_mm[ids] - [0.0, 0.0, 10.01]          # the sphere's outward normal: toward the block
    cos = np.einsum("ij,ij->i", normal[ids], radial / np.linalg.norm(radial, axis=1)[:, None])
    assert cos.min() > 0.999                                 # area-weighted normals of 0.5 mm faces on R 10
    with pytest.raises(InputError, match="beyond the radius"):
        sphere_cap_mesh(1.0, np.linspace(0, 2, 3), np.linspace(0, 2, 3), thickness_mm=0.1)


def test_deck_holds_the_rigid_body_contact_and_releasable_steps(tmp_path):
    model = hertz_model(HertzCase(control="force", element_mm=0.5, domain_mm=4.0))
    numbering = write_deck(model, tmp_path / "d.inp")
    text = (tmp_path / "d.inp").read_text()
    ref = numbering.reference_node["sphere"]
    assert f"*RIGID BODY, NSET=SPHERE_N, REF NODE={ref}, ROT NODE={numbering.rotation_node['sphere']}" in text
    assert "*CONTACT PAIR, INTERACTION=SI_1, TYPE=SURFACE TO SURFACE\nBLOCK_TOP, SPHERE_SURFACE" in text
    steps = text.split("*STEP")[1:]
    assert len(steps) == 2
    assert f"{ref}, 3, 3, -0.03" in steps[0] and "*CLOAD, OP=NEW\n*" in steps[0]
    assert f"{ref}, 3, 3" not in steps[1].split("*CLOAD")[0]        # released in the force step
    assert f"{ref}, 3, -" in steps[1].split("*CLOAD")[1]             # and loaded
    assert text.count("BLOCK_X0, 1, 1") == 3                         # supports kept by every OP=NEW
    assert "*FRICTION" not in text
    # friction: the stick slope defaults to μ × the normal penalty (elastic slip = normal overclosure)
    from dataclasses import replace

    (c,) = model.contacts
    write_deck(replace(model, contacts=(replace(c, friction=0.02),)), tmp_path / "f.inp")
    assert f"*FRICTION\n0.02, {0.02 * c.penalty_MPa_per_mm:.10g}\n" in (tmp_path / "f.inp").read_text()


def test_malformed_models_are_refused_before_ccx(tmp_path):
    good = hertz_model(HertzCase(element_mm=0.5, domain_mm=4.0))
    block, sphere = good.parts
    bad = [
        (SolidModel(good.parts, (ContactPair(("sphere", "surface"), ("block", "top"), 1.0),), good.supports, good.steps),
         "slave sphere.surface is rigid"),
        (SolidModel(good.parts, (ContactPair(("block", "rim"), ("sphere", "surface"), 1.0),), good.supports, good.steps),
         "no such face set"),
        (SolidModel(good.parts, good.contacts, (Support("block", "z9", (3,)),), good.steps), "z9: no such node set"),
        (SolidModel(good.parts, good.contacts, good.supports, (LoadStep("x", force_N={"block": (0, 0, 1)}),)),
         "'block' has none"),
        (SolidModel((block, Part("block", sphere.nodes_mm, sphere.elements, "C3D8", rigid=True)), (), (), good.steps),
         "unique"),
        (SolidModel(good.parts, good.contacts, good.supports, ()), "no load step"),
        (SolidModel(good.parts, (ContactPair(("block", "top"), ("sphere", "surface"), 1.0, friction=-0.1),), good.supports,
                    good.steps), "friction must be"),
    ]
    for model, message in bad:
        with pytest.raises(InputError, match=message):
            write_deck(model, tmp_path / "x.inp")


def test_missing_ccx_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(run_module.shutil, "which", lambda name: None)
    with pytest.raises(InputError, match="apt-get install calculix-ccx"):
        run_solid(hertz_model(HertzCase(element_mm=0.5, domain_mm=4.0)))


@needs_ccx
def test_a_timeout_is_a_partial_result_not_a_crash(tmp_path):
    r = run_solid(hertz_model(HertzCase()), workdir=tmp_path, timeout_s=0.5)
    assert not r.converged and r.steps_completed == 0 and r.surfaces == []
    assert "completed 0 of 1 step(s) (the 0.5 s timeout)" in r.message and "raise timeout_s" in r.message
    assert (tmp_path / "solid.inp").exists()


@needs_ccx
def test_hertz_sphere_on_block_in_3d():
    """Elements of a/6 in the contact (33 s; the default a/8 takes 66 s and gives the same force to 0.01 %,
    the peak −0.7 % → +0.25 %, the profile 0.33 → 0.52 % of p0: both well inside the bounds)."""
    case = HertzCase(element_mm=HertzCase().contact_radius_mm / 6)
    r = run_solid(hertz_model(case))
    assert r.converged, r.message
    c = hertz_comparison(case, r)
    assert 0.0 < c["force_rel"] < 0.06                     # stiffer, by the finite block and the edge (+4.2 %)
    assert abs(c["peak_pressure_rel"]) < 0.02               # measured −0.7 % (a/8: +0.25 %)
    assert c["profile_rms_of_p0"] < 0.02                    # measured 0.3 % of p0 inside 0.8 a (a/8: 0.5 %)
    # the contact edge is resolved to an element; the all-corners area rule lands within half of
    # one (measured +1.3 % in radius, 0.08 h; at a/8 +1.7 %, 0.14 h, where the corner-fraction rule was +9.5 %)
    assert abs(c["contact_radius_mm"] - c["hertz_contact_radius_mm"]) < 0.5 * c["element_mm"]
    rules = r.surface("block", "top").contact_area_rules_mm2
    assert rules["all_corners"] < rules["corner_fraction"] < rules["any_corner"]
    assert c["pressure_integral_over_force"] == pytest.approx(1.0, abs=0.02)   # recovery balances RF (0.991; a/8 0.995)
    # the 2 mm² peak against Hertz's mean over a 2 mm² disc on the axis, p0·(2/3)(1 − (1 − ρ²)^1.5)/ρ²
    # with ρ = r/a = 0.80: measured 0.925 of it (a/8: 0.94; the disc is centred on the face nearest the
    # axis, 0.09 mm off at a/8, and a face's value is the mean of its corners' on a concave profile)
    rho2 = 2.0 / np.pi / case.contact_radius_mm ** 2
    disc_mean = c["hertz_peak_pressure_MPa"] * (2 / 3) * (1 - (1 - rho2) ** 1.5) / rho2
    assert 0.88 < r.surface("block", "top").peak_pressure_2mm2_MPa / disc_mean < 1.0


@needs_ccx
@pytest.mark.slow
def test_force_control_reproduces_displacement_control():
    disp = HertzCase()
    d = hertz_comparison(disp, run_solid(hertz_model(disp)))
    force = HertzCase(control="force", force_N=d["force_N"])
    r = run_solid(hertz_model(force))
    assert r.converged and r.steps_completed == 2, r.message
    f = hertz_comparison(force, r)
    assert f["force_N"] == pytest.approx(d["force_N"], rel=1e-4)    # the load CalculiX holds is the one asked
    assert f["depth_mm"] == pytest.approx(disp.depth_mm, rel=0.005)  # same state, within the contact iterations


# ----------------------------------------------------------------------------- wedge layers
def _wedge_volume(x: np.ndarray, el: np.ndarray) -> np.ndarray:
    """Volume of straight-sided wedges: three tetrahedra."""
    v = 0.0
    for a, b, c, d in ((0, 1, 2, 3), (1, 2, 3, 4), (2, 3, 4, 5)):
        A, B, C, D = x[el[:, a]], x[el[:, b]], x[el[:, c]], x[el[:, d]]
        v = v + np.abs(np.einsum("ij,ij->i", np.cross(B - A, C - A), D - A)) / 6.0
    return v


def test_extruded_layer_has_its_volume_sets_and_quadratic_nodes():
    from articular.fe.solid3d.bonded_layer import grid_triangles
    from articular.fe.solid3d.layer_mesh import extrude_layer

    v, f = grid_triangles(np.linspace(0, 2, 5), np.linspace(0, 1, 3))
    m = extrude_layer(v, f, np.full(len(v), 1.5), layers=3)
    check_elements(m.nodes_mm, m.elements, "C3D15")
    assert m.elements.shape == (3 * len(f), 15) and len(np.unique(m.elements)) == len(m.nodes_mm)   # every node used
    assert _wedge_volume(m.nodes_mm, m.elements).sum() == pytest.approx(2.0 * 1.0 * 1.5, rel=1e-12)
    assert np.allclose(m.nodes_mm[m.node_sets["bone"], 2], -1.5) and np.allclose(m.nodes_mm[m.node_sets["articular"], 2], 0)
    x = m.nodes_mm
    for i, (a, b) in enumerate(((0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5))):
        assert np.allclose(x[m.elements[:, 6 + i]], 0.5 * (x[m.elements[:, a]] + x[m.elements[:, b]]))  # C3D15 mid-nodes
    top = Part("c", x, m.elements, "C3D15", material=["*ELASTIC", "1, 0.3"], face_sets=m.face_sets)
    area, normal = _normals(x, top.face_corners("articular"))
    assert area.sum() == pytest.approx(2.0) and np.allclose(normal[np.unique(top.face_corners("articular"))], [0, 0, 1])


def test_extrusion_refuses_missing_thickness_and_a_fold():
    from articular.fe.solid3d.bonded_layer import grid_triangles
    from articular.fe.solid3d.layer_mesh import extrude_layer

    v, f = grid_triangles(np.linspace(0, 2, 5), np.linspace(0, 1, 3))
    t = np.full(len(v), 1.0)
    t[3] = np.nan
    with pytest.raises(InputError, match="1 vertices have a missing or negative thickness.*fill_missing_thickness"):
        extrude_layer(v, f, t)
    # a cylinder of radius 1 extruded 1.5 mm inwards crosses its axis: the wedges fold
    ang, zz = np.linspace(0, np.pi, 9), np.linspace(0, 1, 3)
    A, Z = np.meshgrid(ang, zz, indexing="ij")
    cyl = np.column_stack([np.cos(A.ravel()), np.sin(A.ravel()), Z.ravel()])
    _, tri = grid_triangles(ang, zz)
    with pytest.raises(InputError, match="folds where the surface curves"):   # normals point away from the axis
        extrude_layer(cyl, tri, np.full(len(cyl), 1.5), smoothing_iterations=0, untangle_rounds=0)
    m = extrude_layer(cyl, tri, np.full(len(cyl), 1.5))      # thinned where it folded
    check_elements(m.nodes_mm, m.elements, "C3D15")
    assert 0 < m.thinned < len(cyl) and m.thickness_mm.min() < 1.0 and m.dropped_faces == 0


@needs_ccx
def test_wedge_layer_on_a_rigid_bone_matches_the_axisymmetric_solver():
    """Rigid sphere R 20 on a 2 mm layer (E 10, ν 0.45) bonded to a rigid bone, 0.06 mm deep.

    3-D: three C3D15 layers, a/8 in-plane, the bone side tied to a held reference node.
    Reference: the own axisymmetric solver (six CAX8R layers, a/30). Measured: force +0.1 %,
    peak pressure +5.2 % (nodal stresses extrapolated through three layers; +1.3 % with six),
    the pressure's integral 1.02 of the reference node's force, contact area +8.9 % (radius
    +4.4 %, 0.3 of an element; +5.1 % at a/12). The issue asks ≤ 3 % in force.
    """
    from articular.fe.solid3d.bonded_layer import BondedLayerCase, bonded_layer_axisymmetric, bonded_layer_model

    case = BondedLayerCase()
    ref = bonded_layer_axisymmetric(case)
    r = run_solid(bonded_layer_model(case))
    assert r.converged, r.message
    force = -4 * r.reference_force_N["sphere"][-1][2]
    assert force == pytest.approx(ref["force_N"], rel=0.03)
    assert 4 * r.reference_force_N["layer"][-1][2] == pytest.approx(force, rel=1e-6)   # the bone carries it all
    s = r.surface("layer", "articular")
    assert s.peak_pressure_MPa == pytest.approx(ref["peak_pressure_MPa"], rel=0.08)
    assert 4 * s.pressure_force_N / force == pytest.approx(1.0, abs=0.04)
    radius = np.sqrt(4 * s.contact_area_mm2 / np.pi)
    assert abs(radius - ref["contact_radius_mm"]) < 0.5 * case.element_size_mm   # the edge within half an element


@pytest.mark.slow
@needs_ccx
def test_a_yeoh_layer_in_3d_matches_the_axisymmetric_solver():
    """The same bonded layer with SPEC §5.3's law, second-order Yeoh (C10 1.5, C20 3.0 MPa; K 29 MPa, an initial
    ν of 0.45), pressed 0.15 mm (7.5 % of the layer): CalculiX's *HYPERELASTIC, YEOH card from articular's
    material library, NLGEOM, against the own axisymmetric solver with the same law. Measured: force −0.17 %,
    peak pressure +0.8 % (+4.9 % at 0.06 mm, as the linear layer's), contact radius +0.1 mm (0.4 of an element).
    The issue asks ≤ 3 % in force."""
    from articular.fe.materials import material_from_dict
    from articular.fe.solid3d.bonded_layer import BondedLayerCase, bonded_layer_axisymmetric, bonded_layer_model

    case = BondedLayerCase(depth_mm=0.15, material=material_from_dict("yeoh", {"C10": 1.5, "C20": 3.0, "K": 29.0}))
    ref = bonded_layer_axisymmetric(case)
    r = run_solid(bonded_layer_model(case))
    assert r.converged, r.message
    assert -4 * r.reference_force_N["sphere"][-1][2] == pytest.approx(ref["force_N"], rel=0.03)
    s = r.surface("layer", "articular")
    assert s.peak_pressure_MPa == pytest.approx(ref["peak_pressure_MPa"], rel=0.08)
    assert abs(np.sqrt(4 * s.contact_area_mm2 / np.pi) - ref["contact_radius_mm"]) < 0.5 * case.element_size_mm


def test_parallel_columns_under_a_steep_face_of_unequal_heights_are_not_a_fold():
    """A meniscus-like wedge: a top sloping 60° over a flat base, extruded straight down to the base (one direction
    for every column). Its bone-side triangles lie flat while the top is steep: their normals differ by 60°, and
    by more with unequal heights, but seen along the columns nothing turns over and every corner volume is
    positive. Nothing may be thinned or dropped, and the wedges fill the solid exactly."""
    from articular.fe.solid3d.bonded_layer import grid_triangles
    from articular.fe.solid3d.layer_mesh import _folded, extrude_layer

    v, f = grid_triangles(np.linspace(0, 2, 9), np.linspace(0, 4, 9))
    slope = np.tan(np.radians(60.0))
    v[:, 2] = 0.5 + slope * (2.0 - v[:, 0])                     # 0.5 mm at x = 2 rising to 3.96 mm at x = 0
    down = np.tile([0.0, 0.0, -1.0], (len(v), 1))
    m = extrude_layer(v, f, v[:, 2].copy(), layers=3, direction=down, smoothing_iterations=0)
    check_elements(m.nodes_mm, m.elements, "C3D15")
    assert m.thinned == 0 and m.dropped_faces == 0
    assert np.allclose(m.nodes_mm[m.node_sets["bone"], 2], 0.0, atol=1e-12)
    # the solid: a trapezoid 2 mm wide, 0.5 … 3.96 mm high, 4 mm long
    assert _wedge_volume(m.nodes_mm, m.elements).sum() == pytest.approx(0.5 * (0.5 + 0.5 + 2 * slope) * 2.0 * 4.0,
                                                                         rel=1e-12)
    # the test across normals would have called a tilted bone side a fold
    bottom = v.copy()
    bottom[:, 2] = -2.0 + 0.8 * v[:, 0]                         # a base rising the other way (its normal 99° off)
    assert _folded(v, bottom, f).any() and not _folded(v, bottom, f, np.array([0.0, 0.0, -1.0])).any()


def test_a_rough_surface_is_extruded_without_folds():
    """A jagged surface (z noise of 0.3 mm on 0.5 mm triangles, as decimated marching cubes) under
    2 mm of cartilage folds along its raw vertex normals; smoothing the directions and thinning
    where needed unfolds it, and says how many vertices it thinned."""
    from articular.fe.solid3d.bonded_layer import grid_triangles
    from articular.fe.solid3d.layer_mesh import _folded, extrude_layer
    from articular.geometry.cartilage import vertex_normals
    from articular.geometry.surface import Surface

    v, f = grid_triangles(np.linspace(0, 10, 21), np.linspace(0, 10, 21))
    v[:, 2] = np.random.default_rng(3).normal(0.0, 0.3, len(v))
    t = np.full(len(v), 2.0)
    assert _folded(v, v - 2.0 * vertex_normals(Surface(v, f)), f).any()    # the raw extrusion folds
    m = extrude_layer(v, f, t, layers=3)
    check_elements(m.nodes_mm, m.elements, "C3D15")
    assert m.dropped_faces == 0 and len(m.kept_faces) == len(f)
    assert m.thickness_mm.mean() > 1.5                                      # thinned locally, not wholesale
    with pytest.raises(InputError, match="folds"):
        extrude_layer(v, f, t, layers=3, smoothing_iterations=0, untangle_rounds=0)


def test_knee_compartment_model_on_the_mri(shared_data, tmp_path):
    """The shared MRI's medial compartment becomes a valid wedge model (no ccx run: benchmarks/knee_fe_vs_ef.py)."""
    from articular.fe.solid3d.knee import compartment_ef, compartment_model, knee_compartment
    from articular.geometry.knee import knee_from_label_map

    labels = shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
    comp = knee_compartment(knee_from_label_map(labels, target_faces=30_000), "medial")
    # the surfaces are set just apart: at depth 0 (the first touch) EF carries the 1 N that defined it, at the
    # pose as set (0.05 mm above) nothing (the Newton tolerance of that solve: 1e-3 of 1 N + 1e-3 N)
    assert compartment_ef(comp, depth_mm=0.0)["force_N"] == pytest.approx(1.0, abs=0.05)
    assert compartment_ef(comp, depth_mm=-comp.gap_mm)["force_N"] == 0.0
    ef = compartment_ef(comp, force_N=700.0)
    # the tibial side's resultant: EF balances the femoral side, the two differ by discretisation (0.5 %)
    assert ef["force_N"] == pytest.approx(700.0, rel=0.01) and 0.3 < ef["depth_mm"] < 1.5
    model, info = compartment_model(comp, ef["depth_mm"])
    assert info["layers"] == 3 and info["femoral_wedges"] > 3 * 1000 and info["tibial_wedges"] > 3 * 1000
    assert sum(info["dropped_faces"].values()) < 0.005 * (info["femoral_wedges"] + info["tibial_wedges"]) / 3
    numbering = write_deck(model, tmp_path / "knee.inp")
    assert set(numbering.reference_node) == {"femoral", "tibial"}
    text = (tmp_path / "knee.inp").read_text()
    assert "*RIGID BODY, NSET=FEMORAL_BONE" in text and "*RIGID BODY, NSET=TIBIAL_BONE" in text


def test_a_flexed_knee_compartment_touches_further_back(shared_data):
    """``flexion_deg`` turns the femur about its condyle's sphere centre: the shaft tilts posteriorly, the contact
    moves posteriorly on the tibia (knee frame x is anterior for a right knee) and, on the posterior condyle's
    tighter curvature, narrows. The surfaces are again set apart at the 1 N touch; a left knee is refused by the
    trochlea."""
    from articular.fe.solid3d.knee import compartment_ef, knee_compartment
    from articular.geometry.knee import knee_from_label_map

    g = knee_from_label_map(shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd",
                            target_faces=30_000)
    rows = {}
    for flexion in (0.0, 20.0, 40.0):
        comp = knee_compartment(g, "medial", flexion_deg=flexion)
        # touching at depth 0: the femoral side balances 1 N there; the tibial side, read here, sees more on a
        # touch of a few faces (measured 1.0, 1.0, 1.8 N at 0, 20, 40°; 0, 0.4, 1.1 N at the pose as set)
        touch, above = (compartment_ef(comp, depth_mm=d)["force_N"] for d in (0.0, -comp.gap_mm))
        assert 0.5 < touch < 3.0 and above < touch
        ef = compartment_ef(comp, force_N=700.0)
        assert ef["crushed_faces"] == 0
        rows[flexion] = (comp.tibial.centroids[ef["tibial_pressure_MPa"] > 0].mean(axis=0)[0], ef["contact_area_mm2"])
    # measured: contact centre 16.9, 15.6, 14.1 mm; area 301, 243, 226 mm²
    assert rows[0.0][0] > rows[20.0][0] + 0.5 > rows[40.0][0] + 1.0
    assert rows[0.0][1] > rows[20.0][1] > rows[40.0][1]
    assert "flexion" in knee_compartment(g, "medial", flexion_deg=20.0).name
    with pytest.raises(InputError, match="is it a right knee"):
        knee_compartment(g, "medial", flexion_deg=20.0, side="left")
    with pytest.raises(InputError, match="flexion: expected −10° to 90°"):
        knee_compartment(g, "medial", flexion_deg=120.0)


@needs_ccx
@pytest.mark.slow
def test_knee_compartment_fe_against_ef_on_the_mri(shared_data):
    """The medial compartment in CalculiX (one increment, ≈ 80 s) at EF's 700 N depth.

    Measured: FE 516 N where EF carries 696 N (EF with the aggregate modulus is stiffer: the
    layer is not confined), FE peak 4.03 MPa, the pressure's integral within 2 % of the femur's
    reference-node force. The bounds guard the sign and size of that bias and the recovery.
    """
    from articular.fe.solid3d.knee import compartment_ef, compartment_model, knee_compartment
    from articular.geometry.knee import knee_from_label_map

    labels = shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
    comp = knee_compartment(knee_from_label_map(labels, target_faces=30_000), "medial")
    ef = compartment_ef(comp, force_N=700.0)
    model, _ = compartment_model(comp, ef["depth_mm"])
    r = run_solid(model)
    assert r.converged, r.message
    force = -r.reference_force_N["femoral"][-1][2]
    assert 0.6 * ef["force_N"] < force < 0.9 * ef["force_N"]
    s = r.surface("tibial", "articular")
    # the tibial pressure carries the femur's force, less its shear part on the tilted plateau
    assert 0.9 < s.pressure_force_N / np.linalg.norm(r.reference_force_N["femoral"][-1]) < 1.1
    assert 3.0 < s.peak_pressure_MPa < ef["peak_pressure_MPa"]


@needs_ccx
@pytest.mark.parametrize("element", ["C3D8I", "C3D15"])
def test_flat_punch_patch_test_recovers_a_uniform_pressure(element, tmp_path):
    """Patch test of the contact and the pressure recovery: a rigid flat plate, wider than the block and meshed
    on another grid, pressed δ into a block free to expand sideways (frictionless; quarter model) — a hexahedral
    block, and the extruded wedge layer the knee uses. Uniaxial compression: p = δ / (H/E + 1/k) on every node,
    k the penalty slope (its compliance is 0.5 % of the block's here), the force p·A, the whole top in contact.
    Bounds: CalculiX's contact iterations (1e-3)."""
    from articular.fe.solid3d.bonded_layer import grid_triangles
    from articular.fe.solid3d.layer_mesh import extrude_layer

    E, nu, H, delta = 10.0, 0.3, 1.0, 0.01
    k = 100.0 * E / 0.5
    if element == "C3D8I":
        block = box_mesh(np.linspace(0, 2, 5), np.linspace(0, 2, 5), np.linspace(-H, 0, 3))
        nodes, elements, top = block.nodes_mm, block.elements, block.faces["top"]
        face_numbers = np.full(len(top), 2)
        bottom = block.node_sets["z0"]
    else:
        v, f = grid_triangles(np.linspace(0, 2, 6), np.linspace(0, 2, 6))
        m = extrude_layer(v, f, np.full(len(v), H), layers=3)
        nodes, elements = m.nodes_mm, m.elements
        top, face_numbers = m.face_sets["articular"]
        bottom = m.node_sets["bone"]
    sets = {"x0": np.flatnonzero(np.abs(nodes[:, 0]) < 1e-9), "y0": np.flatnonzero(np.abs(nodes[:, 1]) < 1e-9),
            "z0": bottom}
    plate = box_mesh(np.linspace(0, 3, 4), np.linspace(0, 3, 4), np.array([0.0, 0.3]))
    parts = (Part("block", nodes, elements, element, material=["*ELASTIC", f"{E}, {nu}"], node_sets=sets,
                  face_sets={"top": (top, face_numbers)}),
             Part("plate", plate.nodes_mm, plate.elements, "C3D8", rigid=True, reference_mm=np.array([1.0, 1.0, 1.0]),
                  face_sets={"bottom": (plate.faces["bottom"], np.full(len(plate.faces["bottom"]), 1))}))
    model = SolidModel(parts, (ContactPair(("block", "top"), ("plate", "bottom"), penalty_MPa_per_mm=k),),
                       (Support("block", "x0", (1,)), Support("block", "y0", (2,)), Support("block", "z0", (3,))),
                       (LoadStep("press", displacement_mm={"plate": (0.0, 0.0, -delta)}),), volume_output=True)
    r = run_solid(model)
    assert r.converged, r.message
    p = delta / (H / E + 1.0 / k)
    # the whole block: σzz = −p and nothing else, so von Mises = p at every node
    v = r.volume("block")
    assert len(v.stress_MPa) == len(nodes) and not np.isnan(v.stress_MPa).any()
    np.testing.assert_allclose(v.stress_MPa[:, 2], -p, rtol=1e-3)
    assert np.abs(v.stress_MPa[:, [0, 1, 3, 4, 5]]).max() < 1e-3 * p
    np.testing.assert_allclose(v.von_mises_MPa, p, rtol=1e-3)
    np.testing.assert_allclose(v.displacement_mm[v.coordinates_mm[:, 2] > -1e-9, 2], -(delta - p / k), rtol=1e-3)
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(v.write_vtu(tmp_path / "block.vtu")))
    reader.Update()
    grid = reader.GetOutput()
    assert grid.GetNumberOfCells() == len(elements) and grid.GetCellType(0) == {"C3D8I": 12, "C3D15": 26}[element]
    np.testing.assert_allclose(vtk_to_numpy(grid.GetPointData().GetArray("von_mises_MPa")), v.von_mises_MPa)
    from vtkmodules.vtkFiltersVerdict import vtkCellSizeFilter

    sizes = vtkCellSizeFilter()                              # VTK's own volumes: positive only in its node order
    sizes.SetInputData(grid)
    sizes.Update()
    volumes = vtk_to_numpy(sizes.GetOutput().GetCellData().GetArray("Volume"))
    assert volumes.min() > 0 and volumes.sum() == pytest.approx(2.0 * 2.0 * H, rel=1e-9)
    s = r.surface("block", "top")
    np.testing.assert_allclose(s.pressure_MPa, p, rtol=1e-3)
    assert s.in_contact.all() and s.contact_area_mm2 == pytest.approx(4.0, rel=1e-12)
    assert -r.reference_force_N["plate"][-1][2] == pytest.approx(4.0 * p, rel=1e-3)
    assert s.pressure_force_N == pytest.approx(4.0 * p, rel=1e-3)
    np.testing.assert_allclose(s.pressure_resultant_N, [0.0, 0.0, 4.0 * p], rtol=1e-3, atol=1e-9)  # pushes the plate up
    assert s.peak_pressure_2mm2_MPa == pytest.approx(p, rel=1e-3)


def test_element_quality_scores_regular_elements_one_and_flags_distorted_ones():
    """SPEC §5.2's measures: the regular tetrahedron, unit cube and equilateral prism (height = edge) score a scaled
    Jacobian of 1, aspect ratio 1 and their largest face angle (60°, 90°, 90°); a flattened prism fails the
    aspect limit, a sheared cube the angle and Jacobian limits."""
    from articular.fe.solid3d.quality import element_quality, quality_report

    tet = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    if np.dot(np.cross(tet[1] - tet[0], tet[2] - tet[0]), tet[3] - tet[0]) < 0:
        tet = tet[[0, 2, 1, 3]]
    cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    tri = np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]])
    prism = np.vstack([tri, tri + [0, 0, 1]])
    for x, etype, angle in ((tet, "C3D4", 60.0), (cube, "C3D8", 90.0), (prism, "C3D6", 90.0)):
        q = element_quality(x, np.arange(len(x))[None, :], etype)
        assert q["scaled_jacobian"][0] == pytest.approx(1.0, abs=1e-12), etype
        assert q["aspect_ratio"][0] == pytest.approx(1.0, abs=1e-12)
        assert q["max_angle_deg"][0] == pytest.approx(angle, abs=1e-9)
    flat = np.vstack([tri, tri + [0, 0, 0.2]])                       # a thin wedge layer: edge 1 over height 0.2
    sheared = cube + np.outer(cube[:, 2], [1.5, 0, 0])               # top face pushed 1.5 along x
    r = quality_report(np.vstack([flat, sheared]), np.array([[0, 1, 2, 3, 4, 5]]), "C3D6")
    assert r["outside"]["aspect_ratio"]["count"] == 1 and r["summary"]["aspect_ratio"]["max"] == pytest.approx(5.0)
    q = element_quality(sheared, np.arange(8)[None, :], "C3D8")
    assert q["max_angle_deg"][0] > 120.0 and q["scaled_jacobian"][0] < 0.6
    with pytest.raises(InputError, match="not one of"):
        element_quality(cube, np.arange(8)[None, :], "S4")
