"""Linear biphasic u–p elements against closed forms: confined creep (Mow et al. 1980), unconfined
stress relaxation (Armstrong et al. 1984, by Laplace transform), their undrained and drained limits,
and backward Euler's first-order convergence in the time step."""

from __future__ import annotations

import numpy as np
import pytest

from articular.errors import InputError
from articular.fe.biphasic import BiphasicMaterial, cylinder_mesh, geometric_times, solve_cylinder
from articular.fe.closed_form import (
    confined_creep_displacement,
    confined_ramp_relaxation_stress,
    talbot_inverse,
    unconfined_relaxation_force,
)

#: Cartilage-like: drained E 0.5 MPa, ν 0.1 (H_A 0.511 MPa), k 1e-3 mm⁴/(N·s) = 1e-15 m⁴/(N·s).
MAT = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3)


def _creep(n_steps: int, n_z: int = 12, first_s: float = 0.5):
    mesh = cylinder_mesh(1.0, 1.0, 1, n_z, refine_top=1.2)
    tau = MAT.consolidation_time_s(1.0)
    t = geometric_times(5 * tau, first_s, n_steps)
    force = 0.1 * np.pi  # 0.1 MPa on a 1 mm radius
    hist = solve_cylinder(mesh, MAT, t, load=lambda s: force if s > 0 else 0.0, mode="creep", confined=True,
                          drained=("top",))
    ref = confined_creep_displacement(t, 0.1, 1.0, MAT.aggregate_modulus_MPa, MAT.permeability_mm4_per_Ns)
    return t, tau, hist, ref


def test_confined_creep_matches_mow_1980():
    """1 mm layer, porous platen, 480 geometric steps over 5 gel times: within 0.5 % of the
    equilibrium displacement after the first 1 % of τ (measured 0.14 %; backward Euler's lag is
    what remains), the equilibrium σ₀h/H_A to 0.1 %, at first the fluid carries the whole stress
    (0.1 %) and at the end none of it."""
    t, tau, hist, ref = _creep(480)
    assert not hist.warnings
    late = t > 0.01 * tau
    assert np.max(np.abs(hist.platen_displacement_mm[late] - ref[late])) < 5e-3 * ref[-1]
    assert hist.platen_displacement_mm[-1] == pytest.approx(0.1 / MAT.aggregate_modulus_MPa, rel=1e-3)
    assert hist.peak_pressure_MPa[1] == pytest.approx(0.1, rel=1e-3)
    assert hist.peak_pressure_MPa[-1] < 1e-3 * 0.1
    assert np.all(np.abs(hist.fluid_load_support) < 1e-12)  # a free-draining platen carries no fluid load


def test_a_too_short_first_step_is_flagged():
    """A first step of 0.01 s (1/20 of h²/(6 H_A k) at the porous platen): the pressure next to it
    overshoots by 22 % — said in the warnings, not hidden."""
    t, tau, hist, ref = _creep(120, first_s=0.01)
    assert hist.warnings and "Vermeer & Verruijt" in hist.warnings[0]
    assert hist.peak_pressure_MPa[1] > 1.1 * 0.1


def test_backward_euler_converges_at_first_order():
    """Halving the steps halves the error: observed order 0.9–1.25 over 60 → 120 → 240 steps
    (measured 1.04 and 1.15, the same with 12, 24 or 48 elements: backward Euler is first order;
    the geometric steps' growth ratio shrinks as they double, so the order rises a little)."""
    errors = []
    for n in (60, 120, 240):
        t, tau, hist, ref = _creep(n)
        late = t > 0.01 * tau
        errors.append(np.max(np.abs(hist.platen_displacement_mm[late] - ref[late])) / ref[-1])
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.9) & (orders < 1.25)), (errors, orders)


def test_unconfined_relaxation_matches_the_laplace_solution():
    """Disc a 1.5 mm between smooth impermeable platens, lateral surface free-draining, step strain
    10 %: the force within 0.3 % of the drained force at every time after 1 % of τ (measured 0.21 %
    with 8 radial elements); the first step is the undrained 3μπa²ε₀ (0.5 %), the last the drained
    Eπa²ε₀ (0.01 %), and the fluid at first carries a third of the load (the solid 2μ of 3μ)."""
    a, strain = 1.5, 0.1
    tau = MAT.consolidation_time_s(a)
    mesh = cylinder_mesh(a, 1.0, 8, 2, refine_side=1.25)
    t = geometric_times(3 * tau, 0.01, 240)
    hist = solve_cylinder(mesh, MAT, t, load=lambda s: strain if s > 0 else 0.0, mode="relaxation",
                          confined=False, drained=("side",))
    lam, mu = MAT.lame_MPa
    drained = MAT.E_MPa * np.pi * a ** 2 * strain
    ref = unconfined_relaxation_force(t[1:], strain, a, MAT.E_MPa, MAT.nu, MAT.permeability_mm4_per_Ns)
    late = t[1:] > 0.01 * tau
    assert np.max(np.abs(hist.platen_force_N[1:][late] - ref[late])) < 3e-3 * drained
    assert hist.platen_force_N[1] == pytest.approx(3 * mu * np.pi * a ** 2 * strain, rel=5e-3)
    assert hist.platen_force_N[-1] == pytest.approx(drained, rel=1e-4)
    assert hist.fluid_load_support[1] == pytest.approx(1 / 3, rel=0.02)
    assert hist.fluid_load_support[-1] < 1e-3


def test_closed_form_limits_and_the_talbot_inversion():
    lam, mu = MAT.lame_MPa
    a, strain = 1.5, 0.1
    f = unconfined_relaxation_force([1e-6, 1e7], strain, a, MAT.E_MPa, MAT.nu, MAT.permeability_mm4_per_Ns)
    assert f[0] == pytest.approx(3 * mu * np.pi * a ** 2 * strain, rel=1e-3)
    assert f[1] == pytest.approx(MAT.E_MPa * np.pi * a ** 2 * strain, rel=1e-9)
    t = np.array([0.1, 1.0, 5.0])
    assert talbot_inverse(lambda s: 1 / (s + 1), t) == pytest.approx(np.exp(-t), rel=1e-8)


@pytest.mark.parametrize("kwargs, words", [
    (dict(permeability_mm4_per_Ns=-1e-3), "permeability_mm4_per_Ns = -0.001 must be > 0"),
    (dict(porosity=1.2), "porosity = 1.2 must lie in \\(0, 1\\)"),
    (dict(nu=0.5), "nu = 0.5 must lie in"),
    (dict(E_MPa=0.0), "E_MPa = 0.0 must be > 0"),
])
def test_bad_biphasic_materials_are_refused(kwargs, words):
    base = dict(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3)
    base.update(kwargs)
    with pytest.raises(InputError, match=words):
        BiphasicMaterial(**base)


def test_bad_histories_are_refused():
    mesh = cylinder_mesh(1.0, 1.0, 1, 2)
    with pytest.raises(InputError, match="load\\(0\\)"):
        solve_cylinder(mesh, MAT, [0.0, 1.0], load=lambda s: 1.0)
    with pytest.raises(InputError, match="increasing times starting at 0"):
        solve_cylinder(mesh, MAT, [0.0, 2.0, 1.0], load=lambda s: 0.0 if s == 0 else 1.0)
    with pytest.raises(InputError, match="drained face 'lid'"):
        solve_cylinder(mesh, MAT, [0.0, 1.0], load=lambda s: 0.0 if s == 0 else 1.0, drained=("lid",))


def test_first_step_warning_uses_the_element_depth_normal_to_the_drained_face():
    """Ten narrow radial elements over two 0.5 mm deep ones under the porous platen: the limit is set
    by the 0.5 mm depth (81 s), not the 0.1 mm width; a 10 s first step overshoots (+22 %) and warns."""
    mesh = cylinder_mesh(1.0, 1.0, 10, 2)
    hist = solve_cylinder(mesh, MAT, [0.0, 10.0, 20.0], load=lambda s: 0.1 * np.pi if s > 0 else 0.0)
    assert hist.warnings and "0.5 mm deep" in hist.warnings[0]
    assert hist.peak_pressure_MPa[1] > 1.1 * 0.1
    quiet = solve_cylinder(mesh, MAT, [0.0, 100.0, 200.0], load=lambda s: 0.1 * np.pi if s > 0 else 0.0)
    assert not quiet.warnings and quiet.peak_pressure_MPa[1] <= 0.1 * (1 + 1e-3)


def _confined_creep_1d(t_out, sigma0, h, HA, k0, M, n=400):
    """An independent reference: 1-D finite volumes (n cells, method of lines, scipy BDF) for
    ∂e/∂t = ∂z(k₀e^{Me} H_A ∂z e), e(h) = −σ₀/H_A at the porous platen, no flux at the base;
    returns the platen displacement (compression positive)."""
    from scipy.integrate import solve_ivp

    dz = h / n
    e_top = -sigma0 / HA

    def rhs(_t, e):
        ee = np.r_[e[0], e, 2 * e_top - e[-1]]
        flux = k0 * np.exp(M * 0.5 * (ee[1:] + ee[:-1])) * HA * np.diff(ee) / dz
        flux[0] = 0.0
        return np.diff(flux) / dz

    sol = solve_ivp(rhs, (0, t_out[-1]), np.zeros(n), method="BDF", t_eval=t_out, rtol=1e-8, atol=1e-12)
    return -sol.y.sum(axis=0) * dz


def test_strain_dependent_permeability_against_a_1d_reference():
    """Lai & Mow's k = k₀·exp(M·e), M = 5, confined creep at 0.1 MPa: the FE platen displacement is
    within 0.5 % of u∞ of the 1-D finite-volume solution after 1 % of τ (measured 0.15 % with 480
    steps), the equilibrium is unchanged (σ₀h/H_A: k sets only the time), and compressed tissue
    creeps more slowly than at constant k."""
    mat = BiphasicMaterial(0.5, 0.1, 1e-3, permeability_exponent=5.0)
    tau = mat.consolidation_time_s(1.0)
    t = geometric_times(15 * tau, 0.5, 240)
    mesh = cylinder_mesh(1.0, 1.0, 1, 12, refine_top=1.2)
    hist = solve_cylinder(mesh, mat, t, load=lambda s: 0.1 * np.pi if s > 0 else 0.0)
    assert not hist.warnings
    u_inf = 0.1 / mat.aggregate_modulus_MPa
    ref = _confined_creep_1d(t[1:], 0.1, 1.0, mat.aggregate_modulus_MPa, 1e-3, 5.0)
    late = t[1:] > 0.01 * tau
    assert np.max(np.abs(hist.platen_displacement_mm[1:][late] - ref[late])) < 5e-3 * u_inf
    assert hist.platen_displacement_mm[-1] == pytest.approx(u_inf, rel=2e-3)
    const = solve_cylinder(mesh, MAT, t, load=lambda s: 0.1 * np.pi if s > 0 else 0.0)
    i = int(np.argmin(np.abs(t - tau)))
    assert hist.platen_displacement_mm[i] < 0.9 * const.platen_displacement_mm[i]


def test_mesh_convergence_of_unconfined_relaxation():
    """2 → 4 → 8 radial elements (graded towards the draining side), 480 steps: the largest error
    against the closed form falls by ≥ 3× per refinement (measured 1.9 % → 0.27 % → 0.067 %: the
    Q8/Q4 pair converging), until the time step's error (≈ 0.07 % here) is reached at 16."""
    a = 1.5
    tau = MAT.consolidation_time_s(a)
    t = geometric_times(3 * tau, 0.5, 480)
    ref = unconfined_relaxation_force(t[1:], 0.1, a, MAT.E_MPa, MAT.nu, MAT.permeability_mm4_per_Ns)
    drained_force = MAT.E_MPa * np.pi * a ** 2 * 0.1
    late = t[1:] > 0.01 * tau
    errors = []
    for n_r in (2, 4, 8, 16):
        mesh = cylinder_mesh(a, 1.0, n_r, 2, refine_side=1.25)
        hist = solve_cylinder(mesh, MAT, t, load=lambda s: 0.1 if s > 0 else 0.0, mode="relaxation",
                              confined=False, drained=("side",))
        errors.append(np.max(np.abs(hist.platen_force_N[1:][late] - ref[late])) / drained_force)
    assert errors[0] / errors[1] > 3 and errors[1] / errors[2] > 3, errors
    assert errors[3] < 1.5e-3, errors


def test_drained_solid_stress_of_confined_compression():
    """At equilibrium the solid carries σ₀ alone: σ'zz = −σ₀, σ'rr = σ'θθ = λ/(λ + 2μ)·σ'zz, so its von
    Mises stress is σ₀·2μ/(λ + 2μ) (round-off: 1e-9)."""
    lam, mu = MAT.lame_MPa
    mesh = cylinder_mesh(1.0, 1.0, 1, 4)
    hist = solve_cylinder(mesh, MAT, [0.0, 1e12], load=lambda s: 0.1 * np.pi if s > 0 else 0.0)
    assert hist.peak_solid_von_mises_MPa[-1] == pytest.approx(0.1 * 2 * mu / (lam + 2 * mu), rel=1e-9)


def test_confined_ramp_relaxation_matches_mow_1980():
    """Confined compression, porous platen, 10 % strain ramped over 0.1 gel times then held for five: the
    platen stress at its peak (the ramp's end) within 0.3 % of the series solution (measured −0.11 %),
    the whole history after 1 % of τ within 1 % of the peak (measured 0.73 %; 0.48 % with 24 elements
    and 400 ramp steps: mesh and step error at the drained face), the equilibrium H_A ε₀ to 1e-6."""
    h, strain = 1.0, 0.1
    tau = MAT.consolidation_time_s(h)
    t0 = 0.1 * tau
    t = np.unique(np.r_[np.linspace(0.0, t0, 101), t0 + geometric_times(5 * tau, 0.5, 200)[1:]])
    hist = solve_cylinder(cylinder_mesh(1.0, h, 1, 12, refine_top=1.2), MAT, t,
                          load=lambda s: strain * h * min(s / t0, 1.0), mode="relaxation", confined=True,
                          drained=("top",))
    ref = confined_ramp_relaxation_stress(t, strain, t0, h, MAT.aggregate_modulus_MPa, MAT.permeability_mm4_per_Ns)
    stress = hist.platen_force_N / np.pi
    assert stress.max() == pytest.approx(ref.max(), rel=3e-3)
    late = t > 0.01 * tau
    assert np.max(np.abs(stress[late] - ref[late])) < 0.01 * ref.max()
    assert stress[-1] == pytest.approx(MAT.aggregate_modulus_MPa * strain, rel=1e-6)
    assert ref[-1] == pytest.approx(MAT.aggregate_modulus_MPa * strain, rel=1e-6)
