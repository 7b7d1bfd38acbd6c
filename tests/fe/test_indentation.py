"""Own axisymmetric indentation solver against closed forms and its own invariants."""

from __future__ import annotations

import numpy as np
import pytest

from articular.fe.closed_form import (
    effective_modulus,
    hertz_contact_radius,
    hertz_force,
    hertz_peak_pressure,
    thin_layer_force,
)
from articular.fe.materials import material_from_dict
from articular.fe.mesh import IndentationMeshSettings, indentation_mesh
from articular.fe.problem import IndentationProblem
from articular.fe.solver import SolverSettings, _System, solve_indentation

R = 40.0
RIGID = material_from_dict("linear", {"E": 1e5, "nu": 0.3})
BONE = material_from_dict("linear", {"E": 17200.0, "nu": 0.39})


def spec_problem(depth=0.5, steps=5, settings=IndentationMeshSettings(radial_size_mm=0.8, cartilage_elements=2, bone_elements=2), **kw):
    """The SPEC §5.3 layered Yeoh case on a coarse mesh."""
    mesh = indentation_mesh(
        sphere_radius_mm=R, sphere_cartilage_mm=2.3, plane_cartilage_mm=2.1, depth_mm=1.0,
        plane_radius_mm=25.0, plane_bone_mm=5.0, sphere_bone_mm=5.0, settings=settings,
    )
    materials = {
        "sphere_bone": BONE, "plane_bone": BONE,
        "sphere_cartilage": material_from_dict("yeoh", {"C10": 1.4, "C20": 3.65}),
        "plane_cartilage": material_from_dict("yeoh", {"C10": 2.0, "C20": 4.5}),
    }
    return IndentationProblem(mesh=mesh, materials=materials, depth_mm=depth, steps=steps, **kw)


def test_hertz_rigid_sphere_on_elastic_half_space():
    """Force, contact radius and peak pressure within 3 % of Hertz at δ = 0.02 mm (a/R = 0.02).

    The plane is 40 mm deep and wide (44 contact radii): the far-field compliance of the finite
    body adds ≈1 % to the force; the mesh (a/15 at the surface) another fraction of a percent.
    """
    d = 0.02
    mesh = indentation_mesh(
        sphere_radius_mm=R, sphere_cartilage_mm=0.0, plane_cartilage_mm=0.0, depth_mm=d,
        plane_radius_mm=40.0, plane_bone_mm=40.0, sphere_bone_mm=20.0,
        settings=IndentationMeshSettings(radial_size_mm=0.06, fine_extent_mm=2.0, bone_elements=12),
    )
    soft = material_from_dict("linear", {"E": 10.0, "nu": 0.3})
    curve = solve_indentation(IndentationProblem(mesh=mesh, materials={"sphere_bone": RIGID, "plane_bone": soft}, depth_mm=d, steps=2))
    assert curve.converged, curve.message
    E_star = effective_modulus(10.0, 0.3, 1e5, 0.3)
    assert curve.force_N[-1] == pytest.approx(hertz_force(d, R, E_star), rel=0.03)
    assert curve.contact_radius_mm[-1] == pytest.approx(hertz_contact_radius(d, R), rel=0.03)
    assert curve.peak_pressure_MPa[-1] == pytest.approx(hertz_peak_pressure(d, R, E_star), rel=0.03)
    # Hertz scaling F ∝ δ^1.5 between the two steps.
    assert curve.force_N[-1] / curve.force_N[0] == pytest.approx(2**1.5, rel=0.02)


#: A body 1e7 × stiffer than the layer (1e9 changes the forces by < 0.3 % and conditions the system worse). The thin layer under a sphere is far stiffer than its
#: modulus (∝ G (a/h)²): at a/h = 40 a 1e5 × stiffer "rigid" indenter and base still take ≈ 25 %
#: of the indentation themselves, which the closed form does not have.
VERY_RIGID = material_from_dict("linear", {"E": 1e7, "nu": 0.3})


def thin_layer_problem(a_over_h: float, *, nu: float = 0.49, strain: float = 0.003, penalty_factor: float = 10.0) -> tuple[IndentationProblem, float]:
    """Rigid sphere on a 0.1 mm layer bonded to a rigid base, at a fixed small strain δ/h.

    The strain is held (δ/h = 0.3 %) while a/h varies, so that only the thin-layer parameter
    h/a changes: at fixed R and h the strain grows as (a/h)² and finite-strain softening
    (−15 % at δ/h = 2.5 %) would mix into the comparison. The closed form depends on R only
    through a² = 2Rδ, so the sphere radius follows (R = h (a/h)² / (2 δ/h): 1.7 m at
    a/h = 10, 27 m at 40) and the problem keeps millimetre scales (a micrometre-scale layer
    under a 40 mm sphere is dominated by round-off).
    """
    h = 0.1
    a = a_over_h * h
    radius = h * a_over_h**2 / (2 * strain)
    d = strain * h
    mesh = indentation_mesh(
        sphere_radius_mm=radius, sphere_cartilage_mm=0.0, plane_cartilage_mm=h, depth_mm=d,
        plane_radius_mm=6 * a, plane_bone_mm=2.0, sphere_bone_mm=5.0,
        settings=IndentationMeshSettings(radial_size_mm=a / 30, fine_extent_mm=1.2 * a, cartilage_elements=4, bone_elements=2),
    )
    layer = material_from_dict("linear", {"E": 1.0, "nu": nu})
    materials = {"sphere_bone": VERY_RIGID, "plane_bone": VERY_RIGID, "plane_cartilage": layer}
    default = IndentationProblem(mesh=mesh, materials=materials, depth_mm=d, steps=2)
    problem = IndentationProblem(mesh=mesh, materials=materials, depth_mm=d, steps=2,
                                 penalty_MPa_per_mm=penalty_factor * default.penalty_MPa_per_mm)
    G, K = 1.0 / (2 * (1 + nu)), 1.0 / (3 * (1 - 2 * nu))
    return problem, thin_layer_force(d, radius, h, G, K)


def _thin_layer(a_over_h: float) -> float:
    problem, closed = thin_layer_problem(a_over_h)
    curve = solve_indentation(problem)
    assert curve.converged, curve.message
    return curve.force_N[-1] / closed


def test_thin_bonded_layer_approaches_the_asymptote():
    """Thin nearly incompressible (ν = 0.49) bonded layer under a rigid sphere, δ/h = 0.3 %.

    The thin-layer solution is the leading term of an expansion in h/a; measured FE / closed
    form: 1.388 (a/h = 10), 1.134 (20), 1.054 (40) — the error falls faster than h/a (×0.35
    then ×0.40 per halving). Asserted: a monotone approach, and within 3·h/a at a/h = 20 and
    40 (15 % and 7.5 %): the first correction of the expansion is O(h/a) with a coefficient
    we do not know in closed form, and the measured one is ≈ 2.2.
    """
    r10, r20, r40 = (_thin_layer(x) for x in (10.0, 20.0, 40.0))
    assert abs(r40 - 1) < abs(r20 - 1) < abs(r10 - 1)
    assert abs(r40 - 1) <= 3 / 40
    assert abs(r20 - 1) <= 3 / 20


def test_penalty_insensitivity():
    """Multiplying the penalty by 10 changes the force by < 0.5 % over the curve."""
    base = solve_indentation(spec_problem())
    stiff = solve_indentation(spec_problem(penalty_MPa_per_mm=10 * base.extra["penalty_MPa_per_mm"]))
    assert base.converged and stiff.converged
    np.testing.assert_allclose(base.force_N, stiff.force_N, rtol=5e-3)


def test_one_factorisation_per_iteration_and_a_pattern_grown_with_the_contact():
    """The LDLᵀ symbolic phase runs when the contact reaches new master faces, not per iteration."""
    curve = solve_indentation(spec_problem(depth=1.0, steps=10))
    assert curve.converged, curve.message
    assert curve.extra["factorizations"] == curve.extra["newton_iterations"]
    assert 1 <= curve.extra["symbolic_factorizations"] <= 2 * len(curve.force_N)
    assert curve.extra["symbolic_factorizations"] < curve.extra["newton_iterations"] / 4


def test_spec_case_equilibrium_and_shape():
    """Coarse SPEC case to 1 mm: driver reaction = base reaction, monotonic stiffening curve."""
    problem = spec_problem(depth=1.0, steps=10)
    curve = solve_indentation(problem)
    assert curve.converged, curve.message
    assert len(curve.force_N) == 10
    assert np.all(np.diff(curve.force_N) > 0) and np.all(np.diff(curve.force_N, 2) > 0)
    assert np.all(np.diff(curve.contact_radius_mm) > 0)
    # Newton's third law through the contact: the base carries what the driver pushes.
    system = _System(problem, "reduced")
    u = np.zeros(system.n_dofs)
    u[2 * np.arange(problem.mesh.n_nodes)] = curve.extra["fields"]["u_mm"][:, 0]
    u[2 * np.arange(problem.mesh.n_nodes) + 1] = curve.extra["fields"]["u_mm"][:, 1]
    f, _, _, _ = system.residual(u, tangent=False)
    base_z = 2 * problem.mesh.node_sets["plane_base"] + 1
    assert float(np.sum(f[base_z])) == pytest.approx(curve.force_N[-1], rel=2e-3)
    # Cartilage is stressed, bone carries the load through the contact region.
    assert set(curve.von_mises_peak_MPa) == {"sphere_cartilage", "plane_cartilage"}
    assert curve.von_mises_peak_MPa["plane_cartilage"][-1] > 1.0


@pytest.mark.slow
def test_svk_cartilage_stops_where_it_softens_and_the_message_says_why():
    """St Venant–Kirchhoff cartilage (E = 10 / 12 MPa, ν = 0.45) loses stability in strong
    compression: on the SPEC geometry both engines stop near 0.7 mm (CalculiX 0.70 mm, own
    0.74 mm, forces within 0.1 % up to there). The partial curve names the law, the stretch
    reached and the laws to use instead; a Yeoh run gets no such hint."""
    svk = {"sphere_cartilage": material_from_dict("linear", {"E": 10.0, "nu": 0.45}),
           "plane_cartilage": material_from_dict("linear", {"E": 12.0, "nu": 0.45})}
    base = spec_problem(depth=1.0, steps=10)
    curve = solve_indentation(IndentationProblem(mesh=base.mesh, materials={**base.materials, **svk}, depth_mm=1.0, steps=10))
    assert not curve.converged and 0.5 <= curve.indentation_mm[-1] < 1.0
    assert "St Venant–Kirchhoff cartilage (law 'linear'" in curve.message and "softens" in curve.message
    assert "neo_hookean" in curve.message and "sphere_cartilage 0." in curve.message
    yeoh = solve_indentation(spec_problem(depth=1.0, steps=4), SolverSettings(max_iterations=2, max_cutbacks=0))
    assert not yeoh.converged and "St Venant" not in yeoh.message and 'integration = "full"' in yeoh.message


def test_failure_returns_the_converged_part():
    """A solver that cannot converge returns the steps it did, flagged, with a message."""
    curve = solve_indentation(spec_problem(depth=1.0, steps=4), SolverSettings(max_iterations=2, max_cutbacks=0))
    assert not curve.converged
    assert "did not converge" in curve.message and "mm" in curve.message
    assert len(curve.force_N) < 4


def _hertz_pair(same_material: bool, mu: float):
    d = 0.02
    mesh = indentation_mesh(
        sphere_radius_mm=R, sphere_cartilage_mm=0.0, plane_cartilage_mm=0.0, depth_mm=d,
        plane_radius_mm=40.0, plane_bone_mm=40.0, sphere_bone_mm=20.0,
        settings=IndentationMeshSettings(radial_size_mm=0.08, fine_extent_mm=2.0, bone_elements=10),
    )
    soft = material_from_dict("linear", {"E": 10.0, "nu": 0.3})
    materials = {"sphere_bone": soft if same_material else RIGID, "plane_bone": soft}
    return solve_indentation(IndentationProblem(mesh=mesh, materials=materials, depth_mm=d, steps=2, friction=mu))


def test_friction_between_identical_bodies_changes_nothing():
    """Two bodies of the same material have no tendency to slip (Goodman): μ = 0.5 ≡ frictionless."""
    free, rough = _hertz_pair(True, 0.0), _hertz_pair(True, 0.5)
    assert free.converged and rough.converged
    np.testing.assert_allclose(rough.force_N, free.force_N, rtol=1e-4)
    shear = rough.extra["fields"]["contact_shear_MPa"]
    assert np.max(np.abs(shear)) < 0.01 * np.max(rough.extra["fields"]["contact_pressure_MPa"])


def test_friction_on_a_dissimilar_pair_obeys_coulomb_and_stiffens():
    """Rigid sphere on an elastic (ν = 0.3) half-space: friction holds the surface back.

    Measured: +1.7 % force at μ = 0.5 (the no-slip Hertz problem of Spence 1975 is a few per
    cent stiffer than the frictionless one); the traction never exceeds μ p.
    """
    free, rough = _hertz_pair(False, 0.0), _hertz_pair(False, 0.5)
    assert free.converged and rough.converged
    ratio = rough.force_N[-1] / free.force_N[-1]
    assert 1.005 < ratio < 1.05
    fields = rough.extra["fields"]
    p, q = fields["contact_pressure_MPa"], fields["contact_shear_MPa"]
    assert np.all(np.abs(q) <= 0.5 * p * (1 + 1e-9) + 1e-12)
    assert np.max(np.abs(q)) > 0.05 * np.max(p)  # friction actually acts


def test_spec_case_with_cartilage_friction():
    """μ = 0.02 (cartilage on cartilage, SPEC §5.2) converges and changes the force < 1 %."""
    free = solve_indentation(spec_problem(depth=1.0, steps=10))
    rough = solve_indentation(spec_problem(depth=1.0, steps=10, friction=0.02))
    assert rough.converged, rough.message
    assert rough.force_N[-1] == pytest.approx(free.force_N[-1], rel=0.01)
    assert rough.force_N[-1] > free.force_N[-1]
