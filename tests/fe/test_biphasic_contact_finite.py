"""A rigid sphere on a neo-Hookean biphasic layer in finite strain: its small-depth limit is the
small-strain solver, its undrained limit the elastic solver's nearly incompressible neo-Hookean layer
(finite strain, another contact algorithm), and force control holds the load through creep."""

from __future__ import annotations

import numpy as np
import pytest

from articular.errors import InputError
from articular.fe.biphasic import BiphasicMaterial, geometric_times
from articular.fe.biphasic_contact import femoral_layer_mesh, layer_mesh, solve_sphere_contact

LINEAR = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3)
NH = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3, solid="neo_hookean")


@pytest.fixture(scope="module")
def mesh():
    return layer_mesh(12.0, 2.0, n_through=6, fine_size_mm=0.1, fine_extent_mm=4.0)


def _depth(mesh, material, times, depth):
    return solve_sphere_contact(mesh, material, 40.0, times, load=lambda t: depth if t > 0 else 0.0, control="depth")


@pytest.mark.parametrize("times", [[0.0, 1e12], [0.0, 1.0]], ids=["drained", "undrained"])
def test_small_depth_is_the_small_strain_solver(mesh, times):
    """At 0.001 mm (0.05 % of the layer) the finite-strain force is the small-strain one to 0.3 % (measured
    +0.12 % drained, −0.03 % undrained: the finite-strain terms and the current-normal contact)."""
    fin, lin = _depth(mesh, NH, times, 0.001), _depth(mesh, LINEAR, times, 0.001)
    assert fin.force_N[-1] == pytest.approx(lin.force_N[-1], rel=3e-3)


def _undrained_against_the_elastic_neo_hookean(mesh, depth: float, steps: int, fine_extent: float) -> None:
    from articular.fe.spec import run_spec, spec_from_dict

    lam, mu = NH.lame_MPa
    d = {"geometry": {"sphere_radius": 40.0, "femoral_cartilage": 0.5, "tibial_cartilage": 2.0, "plane_radius": 12.0,
                      "plane_bone": 3.0, "sphere_bone": 3.0},
         "loading": {"depth": depth, "steps": steps},
         "materials": {"bone": {"law": "linear", "E": 1e5, "nu": 0.3},
                       "femoral_cartilage": {"law": "linear", "E": 1e5, "nu": 0.3},
                       "tibial_cartilage": {"law": "neo_hookean", "G": mu, "K": 2000 * mu}},
         "mesh": {"radial_size": 0.1, "cartilage_elements": 6, "fine_extent": fine_extent}}
    curve = run_spec(spec_from_dict(d))
    assert curve.converged
    fin = _depth(mesh, NH, [0.0, 1e-3], depth)
    assert fin.force_N[-1] == pytest.approx(float(curve.force_N[-1]), rel=0.01)
    assert fin.fluid_load_support[-1] > 0.6


@pytest.mark.slow
def test_undrained_limit_is_the_elastic_neo_hookean_layer(mesh):
    """0.1 mm in 1 ms: within 1 % of the elastic solver's neo-Hookean layer of shear modulus μ and
    K = 2000 μ (finite strain, another contact; measured +0.06 %); the fluid carries most of the load."""
    _undrained_against_the_elastic_neo_hookean(mesh, 0.1, 8, 4.0)


@pytest.mark.slow
def test_undrained_limit_at_10_percent(mesh):
    """0.2 mm (10 % of the layer under the axis), the same bound (measured +0.04 %); 100 s, mostly the
    elastic solver's 20 increments."""
    _undrained_against_the_elastic_neo_hookean(mesh, 0.2, 20, 4.0)


def test_creep_holds_the_load():
    """20 N held (a creep over 2,000 s in 6 steps): the force is met at every step (1e-6), the sphere sinks,
    the fluid's share falls; the depth stays within 3 % of the small-strain solver's at this 16–19 %
    compression under the axis (measured −0.9 % on this 0.2 mm mesh; −1.1 % at 0.1 mm over 20 steps)."""
    mesh = layer_mesh(12.0, 2.0, n_through=4, fine_size_mm=0.2, fine_extent_mm=7.0)
    t = geometric_times(2000.0, 50.0, 6)
    fin = solve_sphere_contact(mesh, NH, 40.0, t, load=lambda s: 20.0 if s > 0 else 0.0)
    lin = solve_sphere_contact(mesh, LINEAR, 40.0, t, load=lambda s: 20.0 if s > 0 else 0.0)
    assert np.allclose(fin.force_N[1:], 20.0, rtol=1e-6)
    assert np.all(np.diff(fin.depth_mm[1:]) > 0)
    assert fin.fluid_load_support[-1] < fin.fluid_load_support[1] - 0.05
    assert fin.depth_mm[-1] == pytest.approx(lin.depth_mm[-1], rel=0.03)
    assert not [w for w in fin.warnings if "did not settle" in w]


def test_two_neo_hookean_layers_are_refused(mesh):
    fem = femoral_layer_mesh(40.0, 1.5, 9.6, n_through=4, fine_size_mm=0.2, fine_extent_mm=3.0)
    with pytest.raises(InputError, match="two biphasic layers are solved in small strain only"):
        solve_sphere_contact(mesh, NH, 40.0, [0.0, 1.0], load=lambda t: 0.01 if t > 0 else 0.0, control="depth",
                             femoral_mesh=fem)
