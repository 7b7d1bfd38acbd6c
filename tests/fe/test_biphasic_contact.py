"""A rigid impermeable sphere on a biphasic layer: its drained and undrained limits against the
elastic axisymmetric solver, creep under a constant load, and bad input. Then SPEC §5.3's two
layers (a biphasic femoral layer on the sphere's rigid bone): the same limits against the elastic
solver's two layers, the rigid sphere as the limit of a stiff femoral layer, and creep.

Limits (Mow's theory): just after a sudden load the mixture is incompressible, an elastic layer
of the solid's shear modulus μ (ν → 0.5); at equilibrium it is the drained solid (E, ν). The
reference is the package's own elastic solver (finite strain, deformable but 2·10⁵× stiffer
sphere and bone, another contact algorithm) at a small depth, where the two theories agree: at
0.01 mm the measured differences are 0.6 % (drained) and 1.1 % (undrained); at 0.05 mm finite
strain separates them (1.9 %, 7.8 %).
"""

from __future__ import annotations

import numpy as np
import pytest

from articular.errors import InputError
from articular.fe.biphasic import BiphasicMaterial, geometric_times
from articular.fe.biphasic_contact import femoral_layer_mesh, layer_mesh, solve_sphere_contact

MAT = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3)
DEPTH = 0.01


def _elastic_force(E: float, nu: float, penalty: float, femoral_mm: float | None = None) -> float:
    """The elastic solver's force at DEPTH: a 1e5 MPa femoral layer (0.5 mm, the rigid sphere), or with
    ``femoral_mm`` a femoral layer of that thickness and the tibial layer's E, ν."""
    from articular.fe.spec import run_spec, spec_from_dict

    femoral = {"law": "linear", "E": 1e5, "nu": 0.3} if femoral_mm is None else {"law": "linear", "E": E, "nu": nu}
    d = {"geometry": {"sphere_radius": 40.0, "femoral_cartilage": femoral_mm or 0.5, "tibial_cartilage": 2.0,
                      "plane_radius": 12.0, "plane_bone": 3.0, "sphere_bone": 3.0},
         "loading": {"depth": DEPTH, "steps": 2},
         "materials": {"bone": {"law": "linear", "E": 1e5, "nu": 0.3},
                       "femoral_cartilage": femoral,
                       "tibial_cartilage": {"law": "linear", "E": E, "nu": nu}},
         "mesh": {"radial_size": 0.1, "cartilage_elements": 6, "fine_extent": 3.0}, "contact": {"penalty": penalty}}
    curve = run_spec(spec_from_dict(d))
    assert curve.converged
    return float(curve.force_N[-1])


@pytest.fixture(scope="module")
def mesh():
    return layer_mesh(12.0, 2.0, n_through=6, fine_size_mm=0.1, fine_extent_mm=3.0)


def test_drained_limit_is_the_elastic_solid(mesh):
    """One huge step: the fluid has drained; within 1.5 % of the elastic E, ν layer (0.6 %)."""
    hist = solve_sphere_contact(mesh, MAT, 40.0, [0.0, 1e12], load=lambda t: DEPTH if t > 0 else 0.0,
                                control="depth")
    assert hist.force_N[-1] == pytest.approx(_elastic_force(0.5, 0.1, penalty=3000.0), rel=0.015)
    assert abs(hist.fluid_load_support[-1]) < 1e-6


def test_undrained_limit_is_the_incompressible_solid(mesh):
    """A 1 s step (τ = a²/(H_A k) ≈ 1600 s at this contact): within 2 % of the elastic layer with
    shear modulus μ and ν = 0.4999 (1.1 %); the fluid carries most of the load."""
    lam, mu = MAT.lame_MPa
    nu_u = 0.4999
    hist = solve_sphere_contact(mesh, MAT, 40.0, [0.0, 1.0], load=lambda t: DEPTH if t > 0 else 0.0,
                                control="depth")
    assert hist.force_N[-1] == pytest.approx(_elastic_force(2 * mu * (1 + nu_u), nu_u, penalty=0.0), rel=0.02)
    assert hist.fluid_load_support[-1] > 0.6


def test_creep_under_a_constant_load():
    """20 N held: the force is met at every step (1e-6), the sphere sinks monotonically, the contact
    grows and the fluid's share of the load falls — to within 0.01 per step, the jump when one
    0.1 mm pressure node at the contact edge becomes sealed (measured 0.006; 0.0005 with 0.05 mm
    elements); Newton settles every step."""
    mesh = layer_mesh(12.0, 2.0, n_through=6, fine_size_mm=0.1, fine_extent_mm=7.0)  # fine over the contact
    t = geometric_times(2000.0, 10.0, 20)
    hist = solve_sphere_contact(mesh, MAT, 40.0, t, load=lambda s: 20.0 if s > 0 else 0.0)
    assert np.allclose(hist.force_N[1:], 20.0, rtol=1e-6)
    assert np.all(np.diff(hist.depth_mm[1:]) > 0)
    assert np.all(np.diff(hist.fluid_load_support[1:]) < 0.01)
    assert hist.fluid_load_support[-1] < hist.fluid_load_support[1] - 0.05
    assert hist.contact_radius_mm[-1] >= hist.contact_radius_mm[1]
    assert not [w for w in hist.warnings if "did not settle" in w]
    assert 0.5 < hist.fluid_load_support[1] < 1.0


def test_bad_input(mesh):
    with pytest.raises(InputError, match="control must be"):
        solve_sphere_contact(mesh, MAT, 40.0, [0.0, 1.0], load=lambda t: 0.0 if t == 0 else 1.0, control="angle")
    with pytest.raises(InputError, match="load\\(0\\)"):
        solve_sphere_contact(mesh, MAT, 40.0, [0.0, 1.0], load=lambda t: 1.0)
    with pytest.raises(InputError, match="equator"):
        solve_sphere_contact(mesh, MAT, 5.0, [0.0, 1.0], load=lambda t: 0.0 if t == 0 else 1.0)


# --- SPEC §5.3's two layers: a biphasic femoral layer (1.5 mm) on the sphere's rigid bone ---

FEMORAL_MM = 1.5


@pytest.fixture(scope="module")
def femoral():
    """The femoral cap out to 0.8 × the tibial radius (as the elastic solver's sphere), same radial sizes."""
    return femoral_layer_mesh(40.0, FEMORAL_MM, 9.6, n_through=6, fine_size_mm=0.1, fine_extent_mm=3.0)


def _step(mesh, femoral, times, femoral_material=None):
    return solve_sphere_contact(mesh, MAT, 40.0, times, load=lambda t: DEPTH if t > 0 else 0.0, control="depth",
                                femoral_mesh=femoral, femoral_material=femoral_material)


def test_two_layers_drained_limit_is_the_elastic_pair(mesh, femoral):
    """Both layers drained: within 1.5 % of the elastic solver's two E, ν layers at the same bone approach
    (measured +0.54 %; the one-layer case's bound and reason)."""
    hist = _step(mesh, femoral, [0.0, 1e12])
    assert hist.two_layers
    assert hist.force_N[-1] == pytest.approx(_elastic_force(0.5, 0.1, penalty=3000.0, femoral_mm=FEMORAL_MM), rel=0.015)
    assert abs(hist.fluid_load_support[-1]) < 1e-6 and abs(hist.femoral_fluid_load_support[-1]) < 1e-6


def test_two_layers_undrained_limit_is_the_incompressible_pair(mesh, femoral):
    """A 1 s step: within 2 % of the elastic pair of shear modulus μ, ν = 0.4999 (measured +0.34 %); the fluid
    of each layer carries most of the load (measured 0.86 tibial, 0.85 femoral)."""
    lam, mu = MAT.lame_MPa
    nu_u = 0.4999
    hist = _step(mesh, femoral, [0.0, 1.0])
    ref = _elastic_force(2 * mu * (1 + nu_u), nu_u, penalty=0.0, femoral_mm=FEMORAL_MM)
    assert hist.force_N[-1] == pytest.approx(ref, rel=0.02)
    assert hist.fluid_load_support[-1] > 0.6 and hist.femoral_fluid_load_support[-1] > 0.6


@pytest.mark.parametrize("times", [[0.0, 1e12], [0.0, 1.0]], ids=["drained", "undrained"])
def test_a_stiff_femoral_layer_is_the_rigid_sphere(mesh, femoral, times):
    """A femoral layer 10⁴ × stiffer gives the rigid sphere's force to 0.2 % (measured 0.03 % drained, 0.06 %
    undrained: what the stiff layer still gives) — the coupling of the two meshes, checked against the
    one-layer solver."""
    stiff = BiphasicMaterial(E_MPa=0.5e4, nu=0.1, permeability_mm4_per_Ns=1e-3)
    rigid = solve_sphere_contact(mesh, MAT, 40.0, times, load=lambda t: DEPTH if t > 0 else 0.0, control="depth")
    two = _step(mesh, femoral, times, femoral_material=stiff)
    assert two.force_N[-1] == pytest.approx(rigid.force_N[-1], rel=2e-3)


def test_two_layers_creep():
    """20 N held on two layers: the force is met at every step (1e-6), the bones approach monotonically,
    both layers' fluid support falls (to within the 0.01 sealed-node jump per step, as for one layer);
    the approach exceeds the rigid sphere's depth (two compliant layers, measured 0.41 vs 0.32 mm at first);
    Newton settles every step."""
    tib = layer_mesh(12.0, 2.0, n_through=6, fine_size_mm=0.1, fine_extent_mm=7.0)
    fem = femoral_layer_mesh(40.0, FEMORAL_MM, 9.6, n_through=6, fine_size_mm=0.1, fine_extent_mm=7.0)
    t = geometric_times(2000.0, 10.0, 20)
    hist = solve_sphere_contact(tib, MAT, 40.0, t, load=lambda s: 20.0 if s > 0 else 0.0, femoral_mesh=fem)
    rigid = solve_sphere_contact(tib, MAT, 40.0, t[:2], load=lambda s: 20.0 if s > 0 else 0.0)
    assert np.allclose(hist.force_N[1:], 20.0, rtol=1e-6)
    assert np.all(np.diff(hist.depth_mm[1:]) > 0)
    assert hist.depth_mm[1] > 1.2 * rigid.depth_mm[1]
    for fls in (hist.fluid_load_support, hist.femoral_fluid_load_support):
        assert np.all(np.diff(fls[1:]) < 0.01)
        assert fls[-1] < fls[1] - 0.05
        assert 0.5 < fls[1] < 1.0
    assert not [w for w in hist.warnings if "did not settle" in w]
    assert hist.femoral_peak_solid_von_mises_MPa.shape == hist.time_s.shape


def test_two_layers_bad_input(mesh):
    with pytest.raises(InputError, match="femoral layer: thickness"):
        femoral_layer_mesh(40.0, 25.0, 9.6)
    with pytest.raises(InputError, match="rim radius"):
        femoral_layer_mesh(40.0, 1.5, 38.0)
    wide = femoral_layer_mesh(40.0, 1.5, 20.0, fine_size_mm=0.5, fine_extent_mm=3.0)  # past the 12 mm tibia
    with pytest.raises(InputError, match="reaches past the tibial layer"):
        solve_sphere_contact(mesh, MAT, 40.0, [0.0, 1e12], load=lambda t: DEPTH if t > 0 else 0.0,
                             control="depth", femoral_mesh=wide)
