"""Finite-strain biphasic cartilage: a neo-Hookean solid matrix with interstitial fluid (u–p, axisymmetric).

The linear theory of :mod:`articular.fe.biphasic` (Mow et al. 1980) holds for strains of a few per
cent; cartilage under a joint load is compressed by 10–20 %. Here the same mixture of
incompressible constituents is solved in finite strain, total Lagrangian, on the same 8-node
displacement / 4-node pressure quadrilaterals.

Solid (compressible neo-Hookean, the drained matrix; the form FEBio's ``neo-Hookean`` uses)::

    W = μ/2 (I₁ − 3) − μ ln J + λ/2 (ln J)²,   S' = μ (I − C⁻¹) + λ ln J C⁻¹

with μ, λ the drained solid's Lamé constants from E, ν (the linear law's at small strain). Total
first Piola stress ``P = F S' − J p F⁻ᵀ``. Mass balance of the mixture (incompressible
constituents: the volume change is the fluid's net outflow), Darcy's law in the current
configuration pulled back::

    ∫ q (J − Jₙ) dV₀ + Δt ∫ ∇₀q · (k J C⁻¹) ∇₀p dV₀ = 0

with backward Euler over each step. The permeability is k₀ or, with Lai & Mow's exponent M,
k₀·exp(M (J − 1)) — their k₀·exp(M e) with the dilatation e = J − 1 (equal at small strain).

Each step is solved by Newton. The element tangents are exact: complex-step derivatives of the
element residuals (every element at once, one local DOF per evaluation), so Newton converges
quadratically without a hand-derived linearisation. At small strain the residual reduces to the
linear solver's ``[K −Q; −Qᵀ −ΔtH]``; the tests check that limit and the finite-strain closed
forms of the drained and undrained limits.

Configurations: the platen tests of :func:`articular.fe.biphasic.solve_cylinder` (confined or
unconfined, creep or relaxation, any drained faces). The platen is rigid, frictionless and
impermeable unless its face is in ``drained``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu

from articular.errors import InputError
from articular.fe.biphasic import (
    BiphasicHistory,
    BiphasicMaterial,
    _bilinear,
    _first_step_warning,
    check_sample_run,
    platen_map,
)
from articular.fe.elements import gauss_points, shape_functions
from articular.fe.mesh import AxisymmetricMesh

#: Newton iterations per step before the step is reported as unsettled.
MAX_NEWTON = 30
#: Complex-step size (relative to 1): derivatives exact to round-off for any size this small.
_COMPLEX_STEP = 1e-30


@dataclass(frozen=True)
class _Geometry:
    """Reference-configuration element data at the 3×3 Gauss points."""

    N8: np.ndarray  # (k, 8)
    dN8: np.ndarray  # (m, k, 8, 2) ∂N/∂(R, Z)
    N4: np.ndarray  # (k, 4)
    dN4: np.ndarray  # (m, k, 4, 2)
    radius: np.ndarray  # (m, k) R at the Gauss point
    weight: np.ndarray  # (m, k) 2πR detJ w (mm³)
    udofs: np.ndarray  # (m, 16) r, z interleaved
    pdofs: np.ndarray  # (m, 4) into the pressure vector


def _geometry(mesh: AxisymmetricMesh, pressure_index: np.ndarray) -> _Geometry:
    pts, wgp = gauss_points("full")
    N8, dN8 = shape_functions(pts[:, 0], pts[:, 1])
    N4, dN4 = _bilinear(pts[:, 0], pts[:, 1])
    X = mesh.nodes_mm[mesh.elements]
    J = np.einsum("kac,mad->mkcd", dN8, X)
    detJ = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    if np.any(detJ <= 0):
        raise InputError("biphasic mesh: an element is inverted or degenerate (det J ≤ 0)")
    Jinv = np.linalg.inv(J)
    R = np.einsum("ka,ma->mk", N8, X[..., 0])
    udofs = np.empty((len(mesh.elements), 16), dtype=np.int64)
    udofs[:, 0::2] = 2 * mesh.elements
    udofs[:, 1::2] = 2 * mesh.elements + 1
    return _Geometry(N8=N8, dN8=np.einsum("mkdc,kac->mkad", Jinv, dN8), N4=N4,
                     dN4=np.einsum("mkdc,kac->mkad", Jinv, dN4), radius=R, weight=2 * np.pi * R * detJ * wgp[None, :],
                     udofs=udofs, pdofs=pressure_index[mesh.elements[:, :4]])


@dataclass(frozen=True)
class _Kinematics:
    F: np.ndarray  # (m, k, 2, 2) the (r, z) block of the deformation gradient
    F_hoop: np.ndarray  # (m, k) 1 + u_r/R
    J: np.ndarray  # (m, k)


def _kinematics(g: _Geometry, ue: np.ndarray) -> _Kinematics:
    """``ue`` (m, 16): element displacements (may be complex)."""
    u = np.stack([ue[:, 0::2], ue[:, 1::2]], axis=-1)  # (m, 8, 2)
    H = np.einsum("mai,mkaj->mkij", u, g.dN8)
    F = H + np.eye(2)
    F_hoop = 1 + np.einsum("ka,ma->mk", g.N8, u[..., 0]) / g.radius
    J = (F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]) * F_hoop
    return _Kinematics(F=F, F_hoop=F_hoop, J=J)


def _inv2(A: np.ndarray) -> np.ndarray:
    det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    out = np.empty_like(A)
    out[..., 0, 0] = A[..., 1, 1] / det
    out[..., 1, 1] = A[..., 0, 0] / det
    out[..., 0, 1] = -A[..., 0, 1] / det
    out[..., 1, 0] = -A[..., 1, 0] / det
    return out


def _element_residual(g: _Geometry, material: BiphasicMaterial, ue: np.ndarray, pe: np.ndarray, J_prev: np.ndarray,
                      dt: float) -> np.ndarray:
    """(m, 20): each element's [momentum (16, r z interleaved), mass × Δt-scaled (4)] residual.

    Complex-safe (no abs, max or branches on the state) so that complex steps give its derivative.
    """
    lam, mu = material.lame_MPa
    kin = _kinematics(g, ue)
    F, Fh, J = kin.F, kin.F_hoop, kin.J
    C = np.einsum("mkai,mkaj->mkij", F, F)
    Ci = _inv2(C)
    lnJ = np.log(J)
    S = mu * (np.eye(2) - Ci) + (lam * lnJ)[..., None, None] * Ci
    S_hoop = mu * (1 - 1 / Fh ** 2) + lam * lnJ / Fh ** 2
    p = np.einsum("kb,mb->mk", g.N4, pe)
    Finv_T = np.swapaxes(_inv2(F), -1, -2)
    P = np.einsum("mkij,mkjl->mkil", F, S) - (J * p)[..., None, None] * Finv_T
    P_hoop = Fh * S_hoop - J * p / Fh
    w = g.weight
    f_r = np.einsum("mk,mka->ma", w * P[..., 0, 0], g.dN8[..., 0]) + np.einsum("mk,mka->ma", w * P[..., 0, 1],
                                                                                 g.dN8[..., 1])
    f_r = f_r + np.einsum("mk,ka->ma", w * P_hoop / g.radius, g.N8)
    f_z = np.einsum("mk,mka->ma", w * P[..., 1, 0], g.dN8[..., 0]) + np.einsum("mk,mka->ma", w * P[..., 1, 1],
                                                                                 g.dN8[..., 1])
    k = material.permeability_mm4_per_Ns * np.exp(material.permeability_exponent * (J - 1))
    grad_p = np.einsum("mb,mkbj->mkj", pe, g.dN4)
    flux = np.einsum("mk,mkij,mkj->mki", k * J, Ci, grad_p)  # k J C⁻¹ ∇₀p
    r_p = -np.einsum("mk,kb->mb", w * (J - J_prev), g.N4) - dt * np.einsum("mk,mkbi,mki->mb", w, g.dN4, flux)
    out = np.empty((ue.shape[0], 20), dtype=np.result_type(ue, pe))
    out[:, 0:16:2] = f_r
    out[:, 1:16:2] = f_z
    out[:, 16:] = r_p
    return out


def _assemble(g: _Geometry, material: BiphasicMaterial, u: np.ndarray, p: np.ndarray, J_prev: np.ndarray, dt: float,
              n_u: int, n_p: int) -> tuple[np.ndarray, sparse.csr_matrix]:
    """Global residual (n_u + n_p) and its exact tangent (complex-step, element by element)."""
    ue, pe = u[g.udofs], p[g.pdofs]
    r_e = _element_residual(g, material, ue, pe, J_prev, dt)
    dofs = np.c_[g.udofs, n_u + g.pdofs]  # (m, 20)
    residual = np.zeros(n_u + n_p)
    np.add.at(residual, dofs, r_e)
    h = _COMPLEX_STEP
    K_e = np.empty((ue.shape[0], 20, 20))
    for j in range(20):
        xu, xp = ue.astype(complex), pe.astype(complex)
        if j < 16:
            xu[:, j] += 1j * h
        else:
            xp[:, j - 16] += 1j * h
        K_e[:, :, j] = _element_residual(g, material, xu, xp, J_prev, dt).imag / h
    rows = np.repeat(dofs, 20, axis=1).ravel()
    cols = np.tile(dofs, (1, 20)).ravel()
    return residual, sparse.coo_matrix((K_e.ravel(), (rows, cols)), shape=(n_u + n_p, n_u + n_p)).tocsr()


def _platen_fluid_force(mesh: AxisymmetricMesh, p_index: np.ndarray, u: np.ndarray, p: np.ndarray) -> float:
    """∫ p da over the top face in the current configuration (the fluid's share of the platen load).

    Along each top edge: r(ξ) + u_r(ξ) quadratic (its three nodes), p linear between its corners.
    """
    top = set(mesh.node_sets["top"].tolist())
    gx, gw = np.polynomial.legendre.leggauss(3)
    N = np.stack([0.5 * gx * (gx - 1), 1 - gx ** 2, 0.5 * gx * (gx + 1)], axis=-1)
    dN = np.stack([gx - 0.5, -2 * gx, gx + 0.5], axis=-1)
    total = 0.0
    for el in mesh.elements:
        for a, b, mid in ((0, 1, 4), (1, 2, 5), (2, 3, 6), (3, 0, 7)):
            if el[a] in top and el[b] in top:
                nodes = np.array([el[a], el[mid], el[b]])
                rc = mesh.nodes_mm[nodes, 0] + u[2 * nodes]  # current radii
                r, drdxi = N @ rc, dN @ rc
                s = 0.5 * (gx + 1)
                pg = (1 - s) * p[p_index[el[a]]] + s * p[p_index[el[b]]]
                total += float(np.sum(gw * pg * 2 * np.pi * r * np.abs(drdxi)))
    return total


def solve_cylinder_finite(
    mesh: AxisymmetricMesh,
    material: BiphasicMaterial,
    times_s: Sequence[float],
    *,
    load: Callable[[float], float],
    mode: str = "creep",
    confined: bool = True,
    drained: Sequence[str] = ("top",),
) -> BiphasicHistory:
    """Creep or stress relaxation of a sample with a neo-Hookean solid, in finite strain.

    The arguments are :func:`articular.fe.biphasic.solve_cylinder`'s; ``load(t)`` is the platen
    force (N, creep) or its displacement (mm, relaxation), compression positive. The history's
    ``peak_solid_von_mises_MPa`` is that of the solid's Cauchy stress σ' = F S' Fᵀ / J.
    """
    t = check_sample_run(times_s, load, mode, drained)
    corners = np.unique(mesh.elements[:, :4])
    p_index = -np.ones(mesh.n_nodes, dtype=np.int64)
    p_index[corners] = np.arange(corners.size)
    g = _geometry(mesh, p_index)
    n_u, n_p = 2 * mesh.n_nodes, corners.size
    T, platen, _ = platen_map(mesh, corners, confined=confined, drained=drained)
    n_red = T.shape[1]
    keep = np.arange(n_red) if mode == "creep" else np.r_[np.arange(platen), np.arange(platen + 1, n_red)]
    warnings = list(_first_step_warning(mesh, material, float(t[1] - t[0]), drained))
    u, p = np.zeros(n_u), np.zeros(n_p)
    y = np.zeros(n_red)  # the reduced unknowns, carried from step to step (the platen's u_z at column platen)
    out_u, out_p = [u.copy()], [p.copy()]
    disp, force, fls, peak, vm = [0.0], [0.0], [0.0], [0.0], [0.0]
    unsettled: list[int] = []
    for i in range(1, t.size):
        dt = float(t[i] - t[i - 1])
        value = float(load(t[i]))
        J_prev = _kinematics(g, u[g.udofs]).J
        if mode == "relaxation":
            y[platen] = -value
        settled, first = False, None
        for _ in range(MAX_NEWTON):
            x = T @ y
            R, A = _assemble(g, material, x[:n_u], x[n_u:], J_prev, dt, n_u, n_p)
            Rr = T.T @ R
            if mode == "creep":
                Rr[platen] += value  # the load pushes the platen down (−z)
            norm = float(np.linalg.norm(Rr[keep]))
            first = norm if first is None else first
            if norm <= 1e-10 * first or norm == 0.0:
                settled = True
                break
            Ar = (T.T @ A @ T).tocsc()
            try:
                delta = splu(Ar[keep][:, keep]).solve(-Rr[keep])
            except RuntimeError:
                raise InputError(f"finite-strain biphasic: the tangent is singular at t = {t[i]:.4g} s (the sample "
                                 "has collapsed); use a smaller load or shorter steps") from None
            y[keep] += delta
            if np.any(_kinematics(g, (T @ y)[:n_u][g.udofs]).J <= 0):
                raise InputError(f"finite-strain biphasic: an element turned inside out at t = {t[i]:.4g} s (J ≤ 0); "
                                 "the load is beyond what the mesh can follow — use shorter steps or a smaller load")
            if np.max(np.abs(delta)) <= 1e-10 * max(float(np.max(np.abs(y))), 1e-12):
                settled = True
                break
        if not settled:
            unsettled.append(i)
        x = T @ y
        u, p = x[:n_u], x[n_u:]
        R, _ = _assemble(g, material, u, p, J_prev, dt, n_u, n_p)
        reaction = -float((T.T @ R)[platen])  # the internal force on the platen DOF, pushing it up
        f_comp = value if mode == "creep" else reaction
        out_u.append(u.copy())
        out_p.append(p.copy())
        disp.append(-float(y[platen]))
        force.append(f_comp)
        fls.append(_platen_fluid_force(mesh, p_index, u, p) / f_comp if f_comp != 0 else 0.0)
        peak.append(float(p.max()))
        vm.append(float(_solid_von_mises(g, material, u).max()))
    if unsettled:
        warnings.append(f"Newton did not settle in {MAX_NEWTON} iterations at {len(unsettled)} step(s), first at "
                        f"t = {t[unsettled[0]]:.4g} s; those steps are the last iterate — use shorter steps")
    return BiphasicHistory(
        time_s=t, platen_displacement_mm=np.asarray(disp), platen_force_N=np.asarray(force),
        fluid_load_support=np.asarray(fls), peak_pressure_MPa=np.asarray(peak), pressure_MPa=np.asarray(out_p),
        pressure_nodes=corners, displacement_mm=np.asarray(out_u), mode=mode, factorisations=0,
        warnings=tuple(warnings), peak_solid_von_mises_MPa=np.asarray(vm))


def _solid_von_mises(g: _Geometry, material: BiphasicMaterial, u: np.ndarray) -> np.ndarray:
    """Von Mises stress (MPa) of the solid's Cauchy stress σ' = F S' Fᵀ / J at every Gauss point."""
    lam, mu = material.lame_MPa
    kin = _kinematics(g, u[g.udofs])
    F, Fh, J = kin.F, kin.F_hoop, kin.J
    B = np.einsum("mkia,mkja->mkij", F, F)  # left Cauchy–Green, (r, z) block
    lnJ = np.log(J)
    # σ' = [μ (b − I) + λ ln J I] / J  (the neo-Hookean Cauchy stress)
    s = (mu * (B - np.eye(2)) + (lam * lnJ)[..., None, None] * np.eye(2)) / J[..., None, None]
    s_h = (mu * (Fh ** 2 - 1) + lam * lnJ) / J
    s_rr, s_zz, s_rz = s[..., 0, 0], s[..., 1, 1], s[..., 0, 1]
    return np.sqrt(0.5 * ((s_rr - s_zz) ** 2 + (s_zz - s_h) ** 2 + (s_h - s_rr) ** 2) + 3 * s_rz ** 2)


__all__ = ["solve_cylinder_finite"]
