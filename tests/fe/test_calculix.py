"""CalculiX reference engine (articular.fe.calculix): deck text, 360° force, Hertz, failures.

The whole module needs ``ccx`` (``apt-get install calculix-ccx``). ccx time on 2 cores, one
thread per run: deck tests 0 s, cylinder < 0.1 s, Hertz ≈ 4 s, failure cases ≈ 6 s, coarse
SPEC (CAX8, 20 steps) ≈ 31 s, neo-Hookean node-to-surface (CAX8R, 20 steps) ≈ 30 s,
friction (CAX8, 5 steps) ≈ 30 s.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

if shutil.which("ccx") is None:
    pytest.skip("CalculiX (ccx) is not installed: apt-get install calculix-ccx", allow_module_level=True)

from articular.contact.closed_form import hertz_sphere_force
from articular.errors import InputError
from articular.fe import calculix
from articular.fe.calculix import SECTOR_FACTOR, CalculixSettings, read_dat, read_expansion, run_calculix, write_calculix_deck
from articular.fe.materials import material_from_dict
from articular.fe.mesh import AxisymmetricMesh, IndentationMeshSettings, _q8_block, indentation_mesh
from articular.fe.problem import IndentationProblem

#: The coarsened SPEC mesh of the tests (260 elements).
COARSE = IndentationMeshSettings(radial_size_mm=0.5, cartilage_elements=2, bone_elements=2)


def spec_problem(settings: IndentationMeshSettings = COARSE, **kw) -> IndentationProblem:
    """SPEC §5.3: Yeoh cartilage (femoral 1.4/3.65, tibial 2.0/4.5, K = 100 G0) on bone."""
    mesh = indentation_mesh(
        sphere_radius_mm=40, sphere_cartilage_mm=2.3, plane_cartilage_mm=2.1, depth_mm=1.0,
        plane_radius_mm=25, plane_bone_mm=5, sphere_bone_mm=5, settings=settings,
    )
    bone = material_from_dict("linear", {"E": 17200.0, "nu": 0.39})
    materials = {
        "sphere_bone": bone,
        "plane_bone": bone,
        "sphere_cartilage": material_from_dict("yeoh", {"C10": 1.4, "C20": 3.65}),
        "plane_cartilage": material_from_dict("yeoh", {"C10": 2.0, "C20": 4.5}),
    }
    return IndentationProblem(mesh=mesh, materials=materials, **kw)


def _block(lines: list[str], keyword: str) -> list[list[str]]:
    """Data lines after every ``keyword`` card (e.g. ``*NODE``, not ``*NODE PRINT``), one list per card."""
    out, cur = [], None
    for line in lines:
        if line.startswith("*"):
            cur = [] if line.split(",")[0].strip().upper() == keyword else None
            if cur is not None:
                out.append(cur)
        elif cur is not None and line.strip() and not line.startswith("**"):
            cur.append(line)
    return out


# ------------------------------------------------------------------------------ deck text
def test_deck_lists_the_mesh_sets_surfaces_materials_and_steps(tmp_path):
    problem = spec_problem()
    mesh = problem.mesh
    path = tmp_path / "deck.inp"
    write_calculix_deck(problem, path)
    text = path.read_text()
    lines = text.splitlines()

    nodes = _block(lines, "*NODE")
    assert len(nodes) == 1 and len(nodes[0]) == mesh.n_nodes
    on_axis = mesh.nodes_mm[:, 0] <= 1e-9
    xs = np.array([float(row.split(",")[1]) for row in nodes[0]])
    assert np.allclose(xs[on_axis], 1e-5) and np.allclose(xs[~on_axis], mesh.nodes_mm[~on_axis, 0])

    element_cards = [l for l in lines if l.startswith("*ELEMENT")]
    assert all("TYPE=CAX8R" in l for l in element_cards)
    assert {l.split("ELSET=")[1] for l in element_cards} == {r.upper() for r in problem.present_regions}
    elements = _block(lines, "*ELEMENT")
    assert sum(len(b) for b in elements) == mesh.n_elements
    assert all(len(row.split(",")) == 9 for b in elements for row in b)  # number + 8 nodes

    for name in ("axis", "plane_base", "driver"):
        (card,) = [i for i, l in enumerate(lines) if l == f"*NSET, NSET={name.upper()}"]
        ids = [int(v) for row in _block(lines[card:], "*NSET")[0] for v in row.split(",")]
        assert sorted(ids) == sorted(mesh.node_sets[name] + 1)

    for name, label in (("sphere_contact", "S1"), ("plane_contact", "S3")):
        (card,) = [i for i, l in enumerate(lines) if l.startswith(f"*SURFACE, NAME={name.upper()}")]
        faces = _block(lines[card:], "*SURFACE")[0]
        assert len(faces) == len(mesh.surfaces[name])
        assert {f.split(",")[1].strip() for f in faces} == {label}
        assert [int(f.split(",")[0]) for f in faces] == list(mesh.surfaces[name][:, 0] + 1)

    assert "*ELASTIC\n17200.0, 0.39" in text
    assert text.count("*HYPERELASTIC, YEOH") == 2
    assert text.count("*SOLID SECTION") == 4
    assert f"*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR\n{problem.penalty_MPa_per_mm:.15g}\n" in text
    assert "*CONTACT PAIR, INTERACTION=SI_CONTACT, TYPE=SURFACE TO SURFACE\nSPHERE_CONTACT, PLANE_CONTACT" in text
    assert "*FRICTION" not in text
    assert text.count("*STEP, NLGEOM") == problem.steps
    driver = [l for l in lines if l.startswith("DRIVER, 2, 2,")]
    assert [float(l.split(",")[3]) for l in driver] == pytest.approx(-np.arange(1, 21) / 20)


def test_deck_rejects_an_unknown_element(tmp_path):
    with pytest.raises(InputError, match="element must be one of"):
        write_calculix_deck(spec_problem(), tmp_path / "x.inp", element="C3D20")


def test_missing_ccx_is_an_input_error_naming_the_package(monkeypatch):
    monkeypatch.setattr(calculix.shutil, "which", lambda name: None)
    with pytest.raises(InputError, match="apt-get install calculix-ccx"):
        run_calculix(spec_problem())


# ------------------------------------------------------------------------ 360° convention
@pytest.mark.parametrize("element", ["CAX8R", "CAX8"])
def test_force_is_for_full_360_degrees(element, tmp_path):
    """Cylinder (radius a, height h, ν = 0) in uniaxial compression: F = E·ε·π·a².

    With ν = 0 the exact solution has u_r ≡ 0, so holding the base and the top radially
    (the problem's boundary conditions) is uniaxial. NLGEOM makes *ELASTIC a St Venant–
    Kirchhoff law: nominal stress E·λ(1−λ²)/2 with λ = 1 − ε, 0.15 % below E·ε at ε = 1e-3.
    """
    a, h, E, depth = 1.5, 2.0, 100.0, 0.002
    nodes, elements, _ = _q8_block(np.linspace(0, a, 4), np.linspace(0, h, 5), lambda s, t: (s, t))
    mesh = AxisymmetricMesh(
        nodes_mm=nodes, elements=elements, element_region=np.zeros(len(elements), dtype=np.int64),
        region_names=("plane_bone",),
        node_sets={"axis": np.flatnonzero(nodes[:, 0] < 1e-12), "plane_base": np.flatnonzero(nodes[:, 1] < 1e-12),
                   "driver": np.flatnonzero(nodes[:, 1] > h - 1e-12)},
    )
    problem = IndentationProblem(mesh=mesh, materials={"plane_bone": material_from_dict("linear", {"E": E, "nu": 0.0})},
                                 depth_mm=depth, steps=2, penalty_MPa_per_mm=1.0)
    curve = run_calculix(problem, element=element, workdir=tmp_path)
    assert curve.converged, curve.message
    eps = depth / h
    lam = 1.0 - eps
    area = np.pi * a * a
    assert curve.force_N[-1] == pytest.approx(E * eps * area, rel=5e-3)
    assert curve.force_N[-1] == pytest.approx(E * area * lam * (1 - lam**2) / 2, rel=1e-4)
    # The .dat holds the 2° sector: the raw RF is 1/180 of the total.
    raw = read_dat(tmp_path / "indentation.dat")["force"]["DRIVER"][-1][1][1]
    assert -raw * SECTOR_FACTOR == pytest.approx(curve.force_N[-1])
    assert np.all(np.isnan(curve.contact_radius_mm)) and curve.extra["notes"] == []


# ----------------------------------------------------------------------------------- Hertz
def test_linear_elastic_sphere_on_plane_follows_hertz():
    """Bone-only bodies, E = 10 MPa ν = 0.3 plane under a 1000× stiffer sphere, R = 40 mm.

    F = 4/3 E* √R δ^1.5 within 3 % and a = √(Rδ) within 8 %. At δ = 0.01 mm (a = 0.63 mm,
    13 elements of 0.05 mm across it) the FE force is ≈ 1.4 % above Hertz: the plane is a
    finite disc bonded to a rigid base (thickness 25 mm = 40 a, radius 30 mm) and the small-
    strain, paraboloid-tip assumptions of Hertz differ from NLGEOM at a/R = 0.016; the mesh
    error is below 0.3 % (the own solver agrees to 0.1 %). The contact radius is read from
    nodal pressures 0.025 mm apart.
    """
    R, depth = 40.0, 0.01
    mesh = indentation_mesh(
        sphere_radius_mm=R, sphere_cartilage_mm=0.0, plane_cartilage_mm=0.0, depth_mm=depth,
        plane_radius_mm=30.0, plane_bone_mm=25.0, sphere_bone_mm=5.0,
        settings=IndentationMeshSettings(radial_size_mm=0.05, cartilage_elements=1, bone_elements=10, growth=1.25),
    )
    E1, nu1, E2, nu2 = 10.0, 0.3, 1.0e4, 0.3
    problem = IndentationProblem(
        mesh=mesh, depth_mm=depth, steps=2,
        materials={"plane_bone": material_from_dict("linear", {"E": E1, "nu": nu1}),
                   "sphere_bone": material_from_dict("linear", {"E": E2, "nu": nu2})},
    )
    curve = run_calculix(problem)
    assert curve.converged, curve.message
    assert curve.elements == mesh.n_elements and curve.engine == "calculix"
    e_star = 1.0 / ((1 - nu1**2) / E1 + (1 - nu2**2) / E2)
    expected = 4.0 / 3.0 * e_star * np.sqrt(R) * curve.indentation_mm**1.5
    # (= hertz_sphere_force for a rigid sphere up to the sphere's 0.1 % compliance)
    assert expected == pytest.approx(hertz_sphere_force(curve.indentation_mm, R, E1, nu1), rel=2e-3)
    assert curve.force_N == pytest.approx(expected, rel=0.03)
    assert curve.contact_radius_mm == pytest.approx(np.sqrt(R * curve.indentation_mm), rel=0.08)
    assert np.all(curve.peak_pressure_MPa > 0)


# -------------------------------------------------------------------------------- failures
def test_timeout_is_a_result_not_an_exception():
    curve = run_calculix(spec_problem(), timeout_s=1.0)
    assert not curve.converged
    assert "timed out after 1 s" in curve.message and curve.extra["timed_out"]
    assert len(curve.force_N) < 20 and len(curve.indentation_mm) == len(curve.force_N)


@pytest.mark.slow
def test_absurd_penalty_fails_explicitly_with_the_ccx_error():
    curve = run_calculix(spec_problem(steps=2, penalty_MPa_per_mm=1e12))
    assert not curve.converged
    assert curve.extra["ccx_errors"] and curve.extra["ccx_errors"][0] in curve.message
    assert "*ERROR" in curve.message and "of 1 mm" in curve.message
    assert len(curve.force_N) == len(curve.indentation_mm) < 2


# --------------------------------------------------------------------------- coarse SPEC
@pytest.fixture(scope="module")
def coarse_yeoh_cax8():
    """SPEC Yeoh case on the coarsened mesh, 20 steps to 1.0 mm, CalculiX CAX8 (≈ 31 s)."""
    return run_calculix(spec_problem(), element="CAX8")


@pytest.mark.slow
def test_coarse_spec_case_reaches_full_depth_with_a_monotonic_curve(coarse_yeoh_cax8):
    """SPEC Yeoh case on the coarsened mesh, 20 steps to 1.0 mm.

    ``CAX8`` (3×3 integration): with CAX8R CalculiX's face-to-face contact collapses at the
    axis at 0.9 mm on this mesh and the run is reported as not converged (module doc); CAX8
    is the own solver's ``integration="full"``, with which it agrees to 0.2 % (2954 N vs
    2950 N at 1.0 mm).
    """
    curve = coarse_yeoh_cax8
    assert curve.converged, curve.message
    assert curve.indentation_mm == pytest.approx(np.arange(1, 21) / 20)
    assert np.all(np.diff(curve.force_N) > 0) and np.all(np.diff(np.diff(curve.force_N)) > 0)
    assert 2800 < curve.force_N[-1] < 3100
    assert np.all(np.diff(curve.contact_radius_mm) >= -1e-9) and 9.0 < curve.contact_radius_mm[-1] < 11.0
    for region in ("sphere_cartilage", "plane_cartilage"):
        assert np.all(np.diff(curve.von_mises_peak_MPa[region]) > 0)
    assert len(curve.pressure_profiles) == 20 and curve.pressure_profiles[-1].shape[1] == 2


# --------------------------------------------------------------------------- own vs CalculiX
@pytest.mark.slow
def test_own_solver_matches_calculix_yeoh_whole_curve(coarse_yeoh_cax8):
    """Yeoh (SPEC §5.3): the two engines on the same mesh, every step to 1.0 mm, within 2 %.

    Measured: ≤ 0.2 % over the curve (2954.3 vs 2949.6 N at 1.0 mm). Same elements (CAX8 ≡ own
    ``integration="full"``), materials, penalty and steps; the contact formulations differ
    (CalculiX surface-to-surface, own Gauss-point-to-segment), which is what remains.
    """
    from articular.fe.solver import SolverSettings, solve_indentation

    cc = coarse_yeoh_cax8
    own = solve_indentation(spec_problem(), SolverSettings(integration="full"))
    assert cc.converged and own.converged
    np.testing.assert_allclose(cc.indentation_mm, own.indentation_mm)
    np.testing.assert_allclose(cc.force_N, own.force_N, rtol=0.02)
    assert np.max(np.abs(cc.force_N / own.force_N - 1)) < 0.005  # what was measured, with margin


def test_own_solver_matches_calculix_neo_hookean_whole_curve():
    """Neo-Hookean G = 2.8, K = 280 MPa (both layers), 0.8 mm in 16 steps, CAX8R: within 2 %.

    Measured: ≤ 0.3 % at every step. 0.8 mm because CalculiX's face-to-face contact stops
    beyond ≈ 0.8 mm on this mesh for this law (the axis contact collapse of the module doc);
    the own solver goes on to 1.0 mm, and so does CalculiX with node-to-surface contact (next
    test).
    """
    from articular.fe.solver import solve_indentation

    base = spec_problem()
    nh = material_from_dict("neo_hookean", {"G": 2.8, "K": 280.0})
    problem = IndentationProblem(mesh=base.mesh, materials={**base.materials, "sphere_cartilage": nh, "plane_cartilage": nh},
                                 depth_mm=0.8, steps=16)
    cc = run_calculix(problem, element="CAX8R")
    own = solve_indentation(problem)
    assert cc.converged, cc.message
    assert own.converged
    np.testing.assert_allclose(cc.force_N, own.force_N, rtol=0.02)
    assert np.max(np.abs(cc.force_N / own.force_N - 1)) < 0.01
    # The pressure fields agree too (away from the axis node CalculiX treats apart).
    np.testing.assert_allclose(cc.peak_pressure_MPa[-1], own.peak_pressure_MPa[-1], rtol=0.05)


@pytest.mark.slow
def test_own_solver_matches_calculix_neo_hookean_to_full_depth_with_node_to_surface_contact():
    """Neo-Hookean G = 2.8, K = 280 MPa (both layers), 1.0 mm in 20 steps, CAX8R: within 2 %.

    Face-to-face contact stops at 0.8 mm for this law (previous test, module doc); CalculiX's
    node-to-surface contact reaches the full depth (ccx ≈ 30 s). Measured: ≤ 1.12 % at every
    step, −0.78 % at 1.0 mm (1596.4 vs 1608.9 N) — contact at the slave nodes runs slightly
    below the own solver's Gauss-point contact.
    """
    from articular.fe.solver import solve_indentation

    base = spec_problem()
    nh = material_from_dict("neo_hookean", {"G": 2.8, "K": 280.0})
    problem = IndentationProblem(
        mesh=base.mesh, materials={**base.materials, "sphere_cartilage": nh, "plane_cartilage": nh}
    )
    cc = run_calculix(problem, element="CAX8R", settings=CalculixSettings(contact_type="NODE TO SURFACE"))
    own = solve_indentation(problem)
    assert cc.converged, cc.message
    assert own.converged
    np.testing.assert_allclose(cc.indentation_mm, own.indentation_mm)
    assert np.all(np.diff(cc.force_N) > 0)
    np.testing.assert_allclose(cc.force_N, own.force_N, rtol=0.02)
    assert np.max(np.abs(cc.force_N / own.force_N - 1)) < 0.015  # what was measured, with margin
    assert cc.force_N[-1] == pytest.approx(own.force_N[-1], rel=0.01)
    # The contact radius, read back from the expanded slave nodes (.12d map), follows the own
    # solver to within one slave face (0.5 mm here; measured ≤ 0.37 mm beyond the first, low-force
    # steps — both radii move in face-sized jumps); no peak pressure is reported (module doc).
    np.testing.assert_allclose(cc.contact_radius_mm[4:], own.contact_radius_mm[4:], rtol=0, atol=0.5)
    assert np.all(np.isnan(cc.peak_pressure_MPa))


@pytest.mark.slow
def test_own_solver_matches_calculix_with_coulomb_friction():
    """SPEC Yeoh case with μ = 0.3, coarse mesh, CAX8, 0.5 mm in 5 steps (ccx ≈ 30 s).

    Friction raises the force at 0.5 mm by ≈ 1 % (own solver 363.9 → 367.4 N, CalculiX
    363.1 → 367.9 N); with it the engines agree to ≤ 0.14 % at every step (367.9 vs
    367.4 N), closer than the own frictionless curve is to either. Both use the stick slope
    ``TANGENTIAL_PENALTY_RATIO`` × the normal penalty. 20 steps to 1.0 mm (≈ 60 s, not run
    here): ≤ 0.46 % at every step for μ = 0.1 and 0.3.
    """
    from articular.fe.solver import SolverSettings, solve_indentation

    problem = spec_problem(depth_mm=0.5, steps=5, friction=0.3)
    cc = run_calculix(problem, element="CAX8")
    own = solve_indentation(problem, SolverSettings(integration="full"))
    own_frictionless = solve_indentation(spec_problem(depth_mm=0.5, steps=5), SolverSettings(integration="full"))
    assert cc.converged, cc.message
    assert own.converged and own_frictionless.converged
    np.testing.assert_allclose(cc.indentation_mm, own.indentation_mm)
    np.testing.assert_allclose(cc.force_N, own.force_N, rtol=0.02)
    assert np.max(np.abs(cc.force_N / own.force_N - 1)) < 0.005  # what was measured, with margin
    # Friction acts in CalculiX: its curve is nearer the own frictional than the frictionless one.
    assert own.force_N[-1] > 1.005 * own_frictionless.force_N[-1]
    assert abs(cc.force_N[-1] / own.force_N[-1] - 1) < abs(cc.force_N[-1] / own_frictionless.force_N[-1] - 1)


def test_deck_writes_friction_with_the_own_stick_slope(tmp_path):
    from articular.fe.contact import TANGENTIAL_PENALTY_RATIO

    problem = spec_problem(friction=0.3)
    write_calculix_deck(problem, tmp_path / "deck.inp")
    text = (tmp_path / "deck.inp").read_text()
    stick = TANGENTIAL_PENALTY_RATIO * problem.penalty_MPa_per_mm
    assert f"*FRICTION\n0.3, {stick:.15g}\n" in text


def test_calculix_thin_bonded_layer_matches_the_asymptote_like_the_own_solver(monkeypatch):
    """Thin bonded ν = 0.49 layer under a rigid sphere, a/h = 20, δ/h = 0.3 % (the design of
    tests/fe/test_indentation.py): CalculiX within 3·h/a of the thin-layer closed form, as the
    own solver (measured: own 1.134), and the two engines within 2 % of each other."""
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    from test_indentation import thin_layer_problem

    from articular.fe.solver import solve_indentation

    problem, closed = thin_layer_problem(20.0)
    cc = run_calculix(problem)
    own = solve_indentation(problem)
    assert cc.converged, cc.message
    assert abs(cc.force_N[-1] / closed - 1) <= 3 / 20
    np.testing.assert_allclose(cc.force_N, own.force_N, rtol=0.02)


def test_expansion_map_reads_the_12d_layout(tmp_path):
    """The .12d block of one CAX8R element (as ccx 2.20 writes it) → every expanded node's 2-D node;
    a file in which one expanded node copies two 2-D nodes is an error."""
    block = """ ELEMENT            1 with label "CAX8R   " and with nodes:
          1         15         17          3         10         16         11          2
  is expanded into a "C3D20RA " element with topology:
        929        971        977        935        931        973        979        937        956        974
        959        932        958        976        961        934        930        972        978        936
"""
    (tmp_path / "a.12d").write_text(block)
    m = read_expansion(tmp_path / "a.12d")
    assert len(m) == 20
    assert {e for e, k in m.items() if k == 1} == {929, 930, 931}  # a corner: both faces and the mid plane
    assert {e for e, k in m.items() if k == 10} == {956, 958}  # a mid-side node: both faces
    assert m[971] == m[972] == m[973] == 15 and m[932] == m[934] == 2
    (tmp_path / "b.12d").write_text(block + "\n" + block.replace("         15 ", "         99 ", 1))
    with pytest.raises(InputError, match="copies 2-D nodes"):
        read_expansion(tmp_path / "b.12d")
