"""Closed-form answers used to verify the EF engine (SPEC §5.1, §5.4).

Rigid sphere (radius R) pressed to depth δ into a flat EF layer (thickness h, aggregate
modulus K), depth measured along the layer normal:

* paraboloid approximation (a² ≈ 2Rδ): linear ``F = πKRδ²/h``;
  log ``F = 2πKR[δ + (h − δ)ln(1 − δ/h)]``;
* exact spherical cap: linear ``F = πKδ²(R − δ/3)/h``; log by quadrature of
  ``F = 2π∫₀^δ p(s)(s + R − δ) ds`` (the substitution w = √(R² − r²), s = w − R + δ);
  power ``p = K(d/h)^n``: ``F = 2πK h^(−n) [δ^(n+2)/(n+2) + (R − δ) δ^(n+1)/(n+1)]``
  (paraboloid: ``2πKR δ^(n+1) / ((n+1) h^n)``).

Hertz (SPEC §5.4): sphere on an elastic half-space, ``F = 4/3 E* √R δ^{3/2}``.
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, optimize


def sphere_on_layer_force(depth_mm: float, radius_mm: float, thickness_mm: float, K_MPa: float, *, law: str = "linear", exact: bool = True, exponent: float = 1.0) -> float:
    """EF force (N) of a rigid sphere indenting a flat layer by ``depth_mm`` (``exponent``: the power law's n)."""
    d, R, h, K = float(depth_mm), float(radius_mm), float(thickness_mm), float(K_MPa)
    if d <= 0:
        return 0.0
    if law == "power":
        n = float(exponent)
        if not exact:
            return 2 * np.pi * K * R * d ** (n + 1) / ((n + 1) * h ** n)
        return 2 * np.pi * K * h ** (-n) * (d ** (n + 2) / (n + 2) + (R - d) * d ** (n + 1) / (n + 1))
    if law == "linear":
        return np.pi * K * d**2 / h * ((R - d / 3.0) if exact else R)
    if law == "log":
        if d >= h:
            raise ValueError("log law: depth must be below the thickness")
        if not exact:
            return 2 * np.pi * K * R * (d + (h - d) * np.log1p(-d / h))
        val, _ = integrate.quad(lambda s: -np.log1p(-s / h) * (s + R - d), 0.0, d, epsabs=0, epsrel=1e-12)
        return 2 * np.pi * K * val
    raise ValueError(f"unknown law {law!r}")


def sphere_on_layer_depth(force_N: float, radius_mm: float, thickness_mm: float, K_MPa: float, *, law: str = "linear") -> float:
    """Depth (mm) at which the exact-cap EF force equals ``force_N``."""
    h = float(thickness_mm)
    hi = 0.9 * h if law == "log" else 10 * h
    return optimize.brentq(
        lambda d: sphere_on_layer_force(d, radius_mm, h, K_MPa, law=law) - force_N, 1e-12, hi, xtol=1e-14
    )


def sphere_on_layer_contact_radius(depth_mm: float, radius_mm: float) -> float:
    """Contact radius (mm) of the exact cap: a² = 2Rδ − δ²."""
    return float(np.sqrt(max(2 * radius_mm * depth_mm - depth_mm**2, 0.0)))


def hertz_sphere_force(depth_mm: float, radius_mm: float, modulus_MPa: float, poisson: float) -> float:
    """Hertz force (N): rigid sphere on an elastic half-space, F = 4/3 E/(1−ν²) √R δ^1.5."""
    E_star = modulus_MPa / (1 - poisson**2)
    return 4.0 / 3.0 * E_star * np.sqrt(radius_mm) * depth_mm**1.5
