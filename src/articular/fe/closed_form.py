"""Closed-form indentation answers that verify the FE engines.

Hertz (SPEC §5.4)
    Elastic sphere (radius R) on an elastic half-space, total approach δ:
    ``F = 4/3 E* √R δ^{3/2}``, ``a = √(Rδ)``, ``p₀ = 2E*a/(πR)``, with
    ``1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂``.

Thin bonded layer (compressible, frictionless indenter)
    A rigid paraboloid ``z = r²/2R`` pressed by δ into a layer of thickness ``h ≪ a`` bonded to
    a rigid base, shear modulus G, bulk modulus K. In the thin-layer limit the radial
    displacement is parabolic through the thickness (zero at the bonded base, shear-free at the
    frictionless top), so the radial flux is ``U = −(h³/3G) ∇p`` and volume balance of the
    column gives ``∇·U = w − h p / K`` with ``w = (a² − r²)/2R`` the imposed compression and
    ``a² = 2Rδ``. Hence ``∇²p − β²p = −(3G/h³) w``, ``β² = 3G/(K h²)``, with ``p(a) = 0``:

        p(r) = (k/β²)(a² − r²) − (4k/β⁴)(1 − I₀(βr)/I₀(βa)),   k = 3G/(2R h³),

    and ``F = 2π[k a⁴/(4β²) − (4k/β⁴)(a²/2 − a I₁(βa)/(β I₀(βa)))]``. As K → ∞ this tends to
    the incompressible ``F = πG a⁶/(8R h³)``. The leading corrections are O(h/a) and
    O(δ/h) (finite strain), which sets the tolerance a test can demand.
"""

from __future__ import annotations

import numpy as np
from scipy import special

from articular.errors import InputError


def hertz_force(depth_mm: float, radius_mm: float, E_star_MPa: float) -> float:
    """Hertz force (N) at total approach ``depth_mm`` of a sphere on a half-space."""
    return 4.0 / 3.0 * E_star_MPa * np.sqrt(radius_mm) * max(depth_mm, 0.0) ** 1.5


def hertz_contact_radius(depth_mm: float, radius_mm: float) -> float:
    """Hertz contact radius (mm), ``a = √(Rδ)``."""
    return float(np.sqrt(radius_mm * max(depth_mm, 0.0)))


def hertz_peak_pressure(depth_mm: float, radius_mm: float, E_star_MPa: float) -> float:
    """Hertz peak pressure (MPa), ``p₀ = 2E*a/(πR)``."""
    return 2.0 * E_star_MPa * hertz_contact_radius(depth_mm, radius_mm) / (np.pi * radius_mm)


def effective_modulus(E1_MPa: float, nu1: float, E2_MPa: float = np.inf, nu2: float = 0.0) -> float:
    """Contact modulus E* (MPa) of two elastic bodies (the second rigid by default)."""
    inv = (1 - nu1**2) / E1_MPa + (0.0 if np.isinf(E2_MPa) else (1 - nu2**2) / E2_MPa)
    return 1.0 / inv


#: Below this βa the thin-layer formulas are evaluated by their power series: the closed form
#: subtracts terms of order F/(βa)⁴ and loses every digit by βa ≈ 3e-4.
SERIES_BELOW_BETA_A = 1.0


def _series_pressure(r: np.ndarray, a: float, beta: float, k: float, terms: int = 40) -> np.ndarray:
    """p(r) from the power series of I₀, without the 1/β⁴ cancellation.

    With cₙ = 1/(4ⁿ n!²) (I₀(x) = Σ cₙ x²ⁿ), p = 4k B / I₀(βa) and
    B/β⁴ = Σ_{m≥1} cₘ (a² − r²) a²ᵐ β²ᵐ⁻²/4 − Σ_{n≥2} cₙ (a²ⁿ − r²ⁿ) β²ⁿ⁻⁴
    (the O(β²) terms cancel exactly); the leading terms give k/16 (a² − r²)(3a² − r²).
    """
    n = np.arange(terms + 1)
    c = 1.0 / (4.0**n * special.factorial(n) ** 2)
    b2 = beta * beta
    B = np.zeros_like(r, dtype=float)
    for m in range(1, terms + 1):
        B += c[m] * (a * a - r * r) * a ** (2 * m) * b2 ** (m - 1) / 4.0
        if m >= 2:
            B -= c[m] * (a ** (2 * m) - r ** (2 * m)) * b2 ** (m - 2)
    i0a = float(np.sum(c * (beta * a) ** (2 * n)))
    return 4.0 * k * B / i0a


def thin_layer_force(depth_mm: float, radius_mm: float, thickness_mm: float, G_MPa: float, K_MPa: float = np.inf) -> float:
    """Force (N) of a rigid sphere on a thin bonded compressible layer (module docstring)."""
    R, h, G = float(radius_mm), float(thickness_mm), float(G_MPa)
    a2 = 2.0 * R * max(depth_mm, 0.0)
    if a2 == 0:
        return 0.0
    a = np.sqrt(a2)
    k = 3.0 * G / (2.0 * R * h**3)
    beta = 0.0 if np.isinf(K_MPa) else np.sqrt(3.0 * G / (K_MPa * h**2))
    ba = beta * a
    if ba < SERIES_BELOW_BETA_A:
        x, w = np.polynomial.legendre.leggauss(64)
        r = 0.5 * a * (x + 1.0)
        return float(2 * np.pi * 0.5 * a * np.sum(w * r * _series_pressure(r, a, beta, k)))
    ratio = special.ive(1, ba) / special.ive(0, ba)  # I₁/I₀, overflow-safe
    return float(2 * np.pi * (k * a**4 / (4 * beta**2) - 4 * k / beta**4 * (a2 / 2 - a * ratio / beta)))


def thin_layer_pressure(r_mm: np.ndarray, depth_mm: float, radius_mm: float, thickness_mm: float, G_MPa: float, K_MPa: float = np.inf) -> np.ndarray:
    """Pressure profile p(r) (MPa) of the thin bonded layer; zero outside the contact."""
    r = np.asarray(r_mm, dtype=float)
    R, h, G = float(radius_mm), float(thickness_mm), float(G_MPa)
    a2 = 2.0 * R * depth_mm
    a = np.sqrt(a2)
    k = 3.0 * G / (2.0 * R * h**3)
    beta = 0.0 if np.isinf(K_MPa) else np.sqrt(3.0 * G / (K_MPa * h**2))
    rr = np.minimum(r, a)
    if beta * a < SERIES_BELOW_BETA_A:
        p = _series_pressure(rr, a, beta, k)
    else:
        # I₀(βr)/I₀(βa) with scaled Bessel functions: ive(x) = iv(x)·e^{−x}.
        i_ratio = special.ive(0, beta * rr) / special.ive(0, beta * a) * np.exp(beta * (rr - a))
        p = k / beta**2 * (a2 - rr**2) - 4 * k / beta**4 * (1 - i_ratio)
    return np.where(r <= a, p, 0.0)


# --------------------------------------------------------------------------------------------
# Linear biphasic cartilage (articular.fe.biphasic)
# --------------------------------------------------------------------------------------------


def confined_creep_displacement(time_s, stress_MPa: float, height_mm: float, aggregate_modulus_MPa: float,
                                permeability_mm4_per_Ns: float, terms: int = 400) -> np.ndarray:
    """Surface displacement (mm) of confined compression creep under a step stress (Mow et al. 1980).

    A layer of height h in an impermeable confining chamber, loaded through a free-draining
    porous platen (the drainage length is h): with c = H_A k,

        u(t) = (σ₀ h / H_A) · [1 − Σₙ 2/Mₙ² · exp(−Mₙ² c t / h²)],   Mₙ = (n + ½)π,

    Terzaghi's consolidation series; ``terms`` terms leave an error below 2/(π² terms) of the
    equilibrium value at t = 0 and far less at later times.
    """
    t = np.atleast_1d(np.asarray(time_s, dtype=float))
    M = (np.arange(terms) + 0.5) * np.pi
    c = aggregate_modulus_MPa * permeability_mm4_per_Ns
    series = np.sum(2.0 / M[None, :] ** 2 * np.exp(-np.outer(t, M ** 2) * c / height_mm ** 2), axis=1)
    return stress_MPa * height_mm / aggregate_modulus_MPa * (1.0 - series)


def confined_ramp_relaxation_stress(time_s, strain: float, ramp_s: float, height_mm: float,
                                    aggregate_modulus_MPa: float, permeability_mm4_per_Ns: float,
                                    terms: int = 400) -> np.ndarray:
    """Platen stress (MPa, compression positive) of confined compression stress relaxation (Mow et al. 1980).

    The layer (height h, impermeable base) is compressed through a free-draining porous platen at a
    constant rate to the strain ε₀ over ``ramp_s`` = t₀, then held. The solid displacement obeys
    u_t = c u_zz (c = H_A k) with u(0) = 0 and the platen's u(h, t); the platen stress is H_A u_z at
    the drained face. For the ramp alone (rate V₀ = ε₀h/t₀), by sine modes,

        R(t) = H_A V₀ [t/h + (2h/c) Σₙ (1 − exp(−n²π² c t/h²)) / (n²π²)],

    and with the hold σ(t) = R(t) − R(t − t₀) (R = 0 before 0). It rises to its peak at t₀ and relaxes
    to the equilibrium H_A ε₀. ``terms`` terms truncate the series below 2h/(cπ² terms) of V₀ H_A.
    """
    t = np.atleast_1d(np.asarray(time_s, dtype=float))
    if not (ramp_s > 0):
        raise InputError(f"ramp time {ramp_s} s must be > 0 (a step strain has an infinite first stress)")
    c = aggregate_modulus_MPa * permeability_mm4_per_Ns
    n2pi2 = (np.arange(1, terms + 1) * np.pi) ** 2
    rate = strain * height_mm / ramp_s

    def ramp(tt: np.ndarray) -> np.ndarray:
        tt = np.maximum(tt, 0.0)
        series = np.sum((1.0 - np.exp(-np.outer(tt, n2pi2) * c / height_mm ** 2)) / n2pi2[None, :], axis=1)
        return aggregate_modulus_MPa * rate * (tt / height_mm + 2.0 * height_mm / c * series)

    return ramp(t) - np.where(t > ramp_s, ramp(t - ramp_s), 0.0)


def talbot_inverse(transform, time_s, terms: int = 32) -> np.ndarray:
    """Numerical inverse Laplace transform by the fixed Talbot contour (Abate & Valkó 2004).

    ``transform(s)`` must accept complex arrays. With ``terms`` = 32 in double precision the
    relative error is ≈ 1e-8 for transforms analytic off the negative real axis (checked on
    1/(s + 1) in the tests).
    """
    t = np.atleast_1d(np.asarray(time_s, dtype=float))
    out = np.empty_like(t)
    M = int(terms)
    k = np.arange(1, M)
    theta = k * np.pi / M
    cot = 1.0 / np.tan(theta)
    for i, ti in enumerate(t):
        if ti <= 0:
            raise ValueError("talbot_inverse: times must be > 0")
        r = 2.0 * M / (5.0 * ti)
        s = r * theta * (cot + 1j)
        gamma = 1.0 + 1j * theta * (1.0 + cot ** 2) - 1j * cot
        total = 0.5 * np.exp(r * ti) * np.real(transform(np.array([r + 0j]))[0])
        total += np.sum(np.real(np.exp(ti * s) * transform(s) * gamma))
        out[i] = r / M * total
    return out


def unconfined_relaxation_force(time_s, strain: float, radius_mm: float, E_MPa: float, nu: float,
                                permeability_mm4_per_Ns: float) -> np.ndarray:
    """Axial force (N, compression positive) of unconfined stress relaxation after a step strain.

    A biphasic disc of radius a between smooth, impermeable rigid platens, its lateral surface
    free and free-draining (Armstrong, Lai & Mow 1984, *J Biomech Eng* 106:165–173), compressed by
    a step axial strain ε₀ at t = 0. The fields do not depend on z. Equilibrium gives
    p = H_A (e − e(a)) with e the dilatation; continuity gives ∂e/∂t = H_A k ∇²e. In the Laplace
    domain (β² = s/(H_A k)), with ê = A I₀(βr), û = A I₁(βr)/β − ε̂_z r/2 and the free surface
    σ_rr(a) = 0:

        F̂(s) = π a² (ε₀/s) · [2μ + μ (H_A I₀ − 4μ I₁/(βa)) / (H_A I₀ − 2μ I₁/(βa))],

    I₀, I₁ at βa. Its limits are the undrained F(0⁺) = 3μ π a² ε₀ (incompressible) and the
    drained F(∞) = E π a² ε₀; between them :func:`talbot_inverse`. (Derived here; Armstrong et al.
    give the same solution as a series.)
    """
    lam = E_MPa * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E_MPa / (2 * (1 + nu))
    HA = lam + 2 * mu
    c = HA * permeability_mm4_per_Ns
    a = float(radius_mm)

    def Fhat(s):
        x = np.sqrt(s / c) * a
        # scaled Bessel functions: the ratio I₁/I₀ without overflow
        ratio = special.ive(1, x) / special.ive(0, x)
        q = ratio / x
        bracket = 2 * mu + mu * (HA - 4 * mu * q) / (HA - 2 * mu * q)
        return np.pi * a ** 2 * strain / s * bracket

    return talbot_inverse(Fhat, time_s)
