"""Linear biphasic (poroelastic) cartilage in the axisymmetric solver: mixed u–p, backward Euler.

The linear biphasic theory of Mow et al. (1980, *J Biomech Eng* 102:73–84) with intrinsically
incompressible constituents, small strain: a linear elastic solid matrix (drained Young's modulus
E, Poisson's ratio ν; aggregate modulus H_A = λ + 2μ) saturated by fluid flowing by Darcy's law
with permeability k. Unknowns: solid displacement **u** and fluid pressure p.

    equilibrium   ∇·(σᵉ(u) − p I) = 0
    continuity    ∇·u̇ − ∇·(k ∇p) = 0          (Darcy flux w = −k ∇p, mm/s)

Discretisation (axisymmetric, full 3×3 Gauss, weights 2πr: every force is the whole 360° one):
8-node serendipity displacement and 4-node bilinear pressure on the corner nodes of the same
quadrilaterals (the Q8/Q4 pair of Abaqus' CAX8RP/CAX8P, stable for u–p), giving

    K u − Q p = f,      Qᵀ u̇ + H p = 0,
    K = ∫ Bᵀ D B dV,    Q = ∫ Bᵀ m N_p dV,    H = ∫ ∇N_pᵀ k ∇N_p dV,

with strains ε = (ε_rr, ε_zz, ε_θθ, γ_rz) = B u and m = (1, 1, 1, 0). Backward Euler in time:

    [ K      −Q    ] [u]ₙ₊₁   [ fₙ₊₁     ]
    [ −Qᵀ   −Δt·H  ] [p]ₙ₊₁ = [ −Qᵀ uₙ   ],

symmetric and linear: factorised once per distinct Δt (scipy ``splu``). As Δt → 0 the second row
says Qᵀ Δu = 0 — the undrained, incompressible response of a suddenly loaded sample; as t → ∞,
p → 0 and the drained elastic answer remains.

Boundary conditions: free-draining faces have p = 0 at their pressure nodes (a porous platen, a
free lateral surface); every other face is sealed (zero normal flux, the natural condition). The
load comes through a rigid, frictionless platen on the top face — every top node shares one
axial displacement, radial sliding free — either force-controlled (creep) or
displacement-controlled (relaxation); the other end rests on a frictionless rigid base.

Units: mm, N, MPa, s; permeability in mm⁴/(N·s) (1e-15 m⁴/(N·s) = 1e-3 mm⁴/(N·s)).

Verification: :mod:`articular.fe.closed_form` (confined creep, Mow et al. 1980; unconfined stress
relaxation, Armstrong et al. 1984, by Laplace transform), ``tests/fe/test_biphasic.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu

from articular.errors import InputError
from articular.fe.elements import gauss_points, shape_functions
from articular.fe.mesh import AxisymmetricMesh, _q8_block, layer_positions


#: Largest Lai & Mow exponent M accepted (cartilage ≈ 0–20; exp(M e) overflows long before 1e3).
MAX_EXPONENT = 100.0
#: The solid matrix's laws: small-strain linear (Mow et al. 1980) or finite-strain neo-Hookean.
SOLIDS = ("linear", "neo_hookean")


@dataclass(frozen=True)
class BiphasicMaterial:
    """Linear biphasic cartilage: drained solid (E, ν) and constant permeability.

    Attributes
    ----------
    E_MPa : float
        Drained (equilibrium) Young's modulus of the solid matrix.
    nu : float
        Drained Poisson's ratio of the solid matrix (0 ≤ ν < 0.5; cartilage ≈ 0–0.2).
    permeability_mm4_per_Ns : float
        Darcy permeability k (mm⁴/(N·s)); cartilage ≈ 1e-3 (1e-15 m⁴/(N·s)).
    porosity : float
        Fluid volume fraction φ in (0, 1); enters only the reported interstitial fluid velocity
        (Darcy flux / φ): with incompressible constituents the equations need k alone.
    permeability_exponent : float
        M of Lai & Mow's strain-dependent permeability k = k₀·exp(M·e), e the dilatation (negative
        in compression): compressed tissue lets fluid through less easily. 0 (default): constant k.
    solid : {"linear", "neo_hookean"}
        The drained matrix: linear elastic in small strain (Mow et al. 1980), or neo-Hookean in
        finite strain with the same μ, λ (:mod:`articular.fe.biphasic_finite`; the platen tests).
    """

    E_MPa: float
    nu: float
    permeability_mm4_per_Ns: float
    porosity: float = 0.8
    permeability_exponent: float = 0.0
    solid: str = "linear"

    def __post_init__(self) -> None:
        problems = []
        if self.solid not in SOLIDS:
            problems.append(f"solid = {self.solid!r} must be one of {', '.join(repr(x) for x in SOLIDS)} (the drained "
                            "matrix: small-strain linear, or finite-strain neo-Hookean)")
        if not (math.isfinite(self.permeability_exponent) and 0 <= self.permeability_exponent <= MAX_EXPONENT):
            problems.append(f"permeability_exponent = {self.permeability_exponent} must lie in [0, {MAX_EXPONENT:g}] (Lai & Mow's M: "
                            "k = k₀·exp(M·e) falls as the tissue is compressed; cartilage ≈ 0–20, 0 = constant k)")
        if not (math.isfinite(self.E_MPa) and self.E_MPa > 0):
            problems.append(f"E_MPa = {self.E_MPa} must be > 0 (drained Young's modulus of the solid)")
        if not (math.isfinite(self.nu) and -1.0 < self.nu < 0.5):
            problems.append(f"nu = {self.nu} must lie in (−1, 0.5): the solid matrix alone is compressible (cartilage "
                            "≈ 0–0.2); the biphasic mixture's incompressibility comes from the fluid")
        if not (math.isfinite(self.permeability_mm4_per_Ns) and self.permeability_mm4_per_Ns > 0):
            problems.append(f"permeability_mm4_per_Ns = {self.permeability_mm4_per_Ns} must be > 0 (cartilage ≈ 1e-3 "
                            "mm⁴/(N·s) = 1e-15 m⁴/(N·s))")
        if not (math.isfinite(self.porosity) and 0.0 < self.porosity < 1.0):
            problems.append(f"porosity = {self.porosity} must lie in (0, 1) (the fluid volume fraction; cartilage ≈ "
                            "0.7–0.85)")
        if problems:
            raise InputError("biphasic material: " + "; ".join(problems))

    @property
    def lame_MPa(self) -> tuple[float, float]:
        """(λ, μ) of the drained solid."""
        mu = self.E_MPa / (2 * (1 + self.nu))
        lam = self.E_MPa * self.nu / ((1 + self.nu) * (1 - 2 * self.nu))
        return lam, mu

    @property
    def aggregate_modulus_MPa(self) -> float:
        """H_A = λ + 2μ, the confined compression modulus of the solid."""
        lam, mu = self.lame_MPa
        return lam + 2 * mu

    def permeability(self, dilatation: np.ndarray) -> np.ndarray:
        """k (mm⁴/(N·s)) at a dilatation e (Lai & Mow 1980: k₀·exp(M·e))."""
        return self.permeability_mm4_per_Ns * np.exp(self.permeability_exponent * np.asarray(dilatation))

    def consolidation_time_s(self, length_mm: float) -> float:
        """Gel diffusion time ``L²/(H_A k)`` over a drainage length (s)."""
        return length_mm ** 2 / (self.aggregate_modulus_MPa * self.permeability_mm4_per_Ns)


def cylinder_mesh(radius_mm: float, height_mm: float, n_r: int, n_z: int, *, refine_top: float = 1.0,
                  refine_side: float = 1.0) -> AxisymmetricMesh:
    """A cylindrical sample of CAX8 elements; node sets ``axis``, ``bottom``, ``top``, ``side``.

    ``refine_top`` / ``refine_side`` > 1 grade the elements towards the top face / the lateral
    surface (the ratio of neighbouring element sizes), where a drained face's boundary layer is.
    """
    if not (radius_mm > 0 and height_mm > 0):
        raise InputError(f"cylinder: radius {radius_mm} and height {height_mm} mm must be > 0")
    if n_r < 1 or n_z < 1:
        raise InputError(f"cylinder: n_r = {n_r} and n_z = {n_z} must be ≥ 1")
    s = radius_mm - layer_positions(radius_mm, n_r, bias=refine_side)[::-1]  # fine towards r = a
    t = height_mm - layer_positions(height_mm, n_z, bias=refine_top)[::-1]  # fine towards z = h
    nodes, elements, _ = _q8_block(s, t, lambda S, T: (S, T))
    tol = 1e-9 * max(radius_mm, height_mm)
    sets = {
        "axis": np.flatnonzero(nodes[:, 0] < tol),
        "bottom": np.flatnonzero(nodes[:, 1] < tol),
        "top": np.flatnonzero(nodes[:, 1] > height_mm - tol),
        "side": np.flatnonzero(nodes[:, 0] > radius_mm - tol),
    }
    return AxisymmetricMesh(nodes_mm=nodes, elements=elements, element_region=np.zeros(len(elements), dtype=np.int64),
                            region_names=("cartilage",), node_sets=sets)


def _bilinear(xi: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    xa, ya = corners[:, 0][None, :], corners[:, 1][None, :]
    xi, eta = xi[:, None], eta[:, None]
    N = 0.25 * (1 + xi * xa) * (1 + eta * ya)
    dN = np.stack([0.25 * xa * (1 + eta * ya), 0.25 * ya * (1 + xi * xa)], axis=-1)
    return N, dN


@dataclass(frozen=True)
class _Matrices:
    """The element matrices and what rebuilding H or recovering stresses needs."""

    K: sparse.csr_matrix
    Q: sparse.csr_matrix
    H: sparse.csr_matrix
    pressure_nodes: np.ndarray  # mesh node of each pressure DOF
    B: np.ndarray  # (m, k, 4, 16) strain operator
    weight: np.ndarray  # (m, k) integration weights 2πr·detJ·w (mm³)
    grad_p: np.ndarray  # (m, k, 4, 2) pressure shape-function gradients
    udofs: np.ndarray  # (m, 16)
    pdofs: np.ndarray  # (m, 4)
    gauss_rz: np.ndarray  # (m, k, 2) Gauss-point coordinates (mm)


def solid_von_mises(mats: "_Matrices", material: BiphasicMaterial, u: np.ndarray) -> np.ndarray:
    """Von Mises stress (MPa) of the solid's effective stress σ' = D ε at every Gauss point, (m, k).

    The fluid pressure is hydrostatic, so it does not change the von Mises stress: this is also
    that of the total stress σ' − p I.
    """
    lam, mu = material.lame_MPa
    eps = np.einsum("mkcj,mj->mkc", mats.B, u[mats.udofs])  # (rr, zz, θθ, γrz)
    tr = eps[..., :3].sum(axis=-1)
    s_rr, s_zz, s_tt = (lam * tr + 2 * mu * eps[..., i] for i in range(3))
    s_rz = mu * eps[..., 3]
    return np.sqrt(0.5 * ((s_rr - s_zz) ** 2 + (s_zz - s_tt) ** 2 + (s_tt - s_rr) ** 2) + 3 * s_rz ** 2)


def permeability_matrix(mats: "_Matrices", material: BiphasicMaterial, u: np.ndarray) -> sparse.csr_matrix:
    """H at the displacement ``u``: k = k₀·exp(M·e) at every Gauss point (e = tr ε there)."""
    if material.permeability_exponent == 0:
        return mats.H
    e = np.einsum("mkcj,mj->mkc", mats.B, u[mats.udofs])[..., :3].sum(axis=-1)  # ε_rr + ε_zz + ε_θθ
    k = material.permeability(e)
    He = np.einsum("mk,mkad,mkbd->mab", mats.weight * k, mats.grad_p, mats.grad_p, optimize=True)
    n_p = mats.H.shape[0]
    rows = np.repeat(mats.pdofs, 4, axis=1).ravel()
    cols = np.tile(mats.pdofs, (1, 4)).ravel()
    return sparse.coo_matrix((He.ravel(), (rows, cols)), shape=(n_p, n_p)).tocsr()


def assemble(mesh: AxisymmetricMesh, material: BiphasicMaterial) -> _Matrices:
    """K (2n × 2n), Q (2n × n_p) and H (n_p × n_p) of the mixed u–p element, full 3×3 Gauss."""
    pts, wgp = gauss_points("full")
    N8, dN8 = shape_functions(pts[:, 0], pts[:, 1])
    N4, dN4 = _bilinear(pts[:, 0], pts[:, 1])
    X = mesh.nodes_mm[mesh.elements]  # (m, 8, 2)
    J = np.einsum("kac,mad->mkcd", dN8, X)
    detJ = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    if np.any(detJ <= 0):
        raise InputError("biphasic mesh: an element is inverted or degenerate (det J ≤ 0)")
    Jinv = np.linalg.inv(J)
    dN8dX = np.einsum("mkdc,kac->mkad", Jinv, dN8)
    dN4dX = np.einsum("mkdc,kac->mkad", Jinv, dN4)
    R = np.einsum("ka,ma->mk", N8, X[..., 0])
    w = 2 * np.pi * R * detJ * wgp[None, :]
    m, k = R.shape
    B = np.zeros((m, k, 4, 16))
    B[..., 0, 0::2] = dN8dX[..., 0]
    B[..., 1, 1::2] = dN8dX[..., 1]
    B[..., 2, 0::2] = N8[None] / R[..., None]
    B[..., 3, 0::2] = dN8dX[..., 1]
    B[..., 3, 1::2] = dN8dX[..., 0]
    lam, mu = material.lame_MPa
    D = np.array([[lam + 2 * mu, lam, lam, 0], [lam, lam + 2 * mu, lam, 0], [lam, lam, lam + 2 * mu, 0],
                  [0, 0, 0, mu]])
    mvec = np.array([1.0, 1.0, 1.0, 0.0])
    Ke = np.einsum("mk,mkci,cd,mkdj->mij", w, B, D, B, optimize=True)
    Qe = np.einsum("mk,mkci,c,ka->mia", w, B, mvec, N4, optimize=True)
    He = material.permeability_mm4_per_Ns * np.einsum("mk,mkad,mkbd->mab", w, dN4dX, dN4dX, optimize=True)
    corners = mesh.elements[:, :4]
    pressure_nodes = np.unique(corners)
    p_index = -np.ones(mesh.n_nodes, dtype=np.int64)
    p_index[pressure_nodes] = np.arange(pressure_nodes.size)
    udofs = np.empty((m, 16), dtype=np.int64)
    udofs[:, 0::2] = 2 * mesh.elements
    udofs[:, 1::2] = 2 * mesh.elements + 1
    pdofs = p_index[corners]
    nu_, np_ = 2 * mesh.n_nodes, pressure_nodes.size

    def build(vals, rows, cols, shape):
        return sparse.coo_matrix((vals.ravel(), (np.repeat(rows, cols.shape[1], axis=1).ravel(),
                                                 np.tile(cols, (1, rows.shape[1])).ravel())), shape=shape).tocsr()

    K = build(Ke, udofs, udofs, (nu_, nu_))
    Q = build(Qe, udofs, pdofs, (nu_, np_))
    H = build(He, pdofs, pdofs, (np_, np_))
    gauss_rz = np.einsum("ka,mad->mkd", N8, X)
    return _Matrices(K=K, Q=Q, H=H, pressure_nodes=pressure_nodes, B=B, weight=w,
                     grad_p=dN4dX, udofs=udofs, pdofs=pdofs, gauss_rz=gauss_rz)


@dataclass(frozen=True)
class BiphasicHistory:
    """A biphasic run through time (mm, N, MPa, s).

    Attributes
    ----------
    time_s : (n,)
        Output times (the first is 0, before loading).
    platen_displacement_mm : (n,)
        Downward displacement of the rigid platen (compression positive).
    platen_force_N : (n,)
        Force on the platen (compression positive): the prescribed one in creep, the reaction
        in relaxation.
    fluid_load_support : (n,)
        Share of the platen force carried by the fluid pressure on the platen face
        (∫ p dA / F; 0 under a free-draining platen).
    peak_pressure_MPa : (n,)
        Largest fluid pressure in the sample.
    pressure_MPa : (n, n_p)
        Fluid pressure at every pressure node (:attr:`pressure_nodes`).
    pressure_nodes : (n_p,)
        Mesh node of each pressure value.
    displacement_mm : (n, 2·n_nodes)
        Nodal displacements (r, z interleaved).
    peak_solid_von_mises_MPa : (n,)
        Largest von Mises stress of the solid matrix (Gauss points).
    mode : str
        ``"creep"`` (force-controlled) or ``"relaxation"`` (displacement-controlled).
    factorisations : int
        Distinct time steps factorised.
    warnings : tuple of str
        E.g. a first step too short for the elements at a drained face.
    """

    time_s: np.ndarray
    platen_displacement_mm: np.ndarray
    platen_force_N: np.ndarray
    fluid_load_support: np.ndarray
    peak_pressure_MPa: np.ndarray
    pressure_MPa: np.ndarray
    pressure_nodes: np.ndarray
    displacement_mm: np.ndarray
    mode: str
    factorisations: int
    warnings: tuple[str, ...] = ()
    peak_solid_von_mises_MPa: np.ndarray | None = None


#: Fixed-point iterations per step for a strain-dependent permeability.
PICARD_ITERATIONS = 50


def check_history(times_s: Sequence[float], load: Callable[[float], float], what: str) -> np.ndarray:
    """Output times as an array: ≥ 2, increasing, from 0 s, where ``load(0)`` must be 0 (unloaded)."""
    t = np.asarray(times_s, dtype=float)
    if t.ndim != 1 or t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InputError(f"{what} times: need ≥ 2 increasing times starting at 0 s")
    if load(0.0) != 0.0:
        raise InputError(f"{what} load: load(0) = {load(0.0)} must be 0 (the sample starts unloaded)")
    return t


def check_sample_run(times_s: Sequence[float], load: Callable[[float], float], mode: str,
                     drained: Sequence[str]) -> np.ndarray:
    """The checked output times of a platen test, after its mode and drained faces are checked."""
    if mode not in ("creep", "relaxation"):
        raise InputError(f"biphasic mode must be 'creep' or 'relaxation', got {mode!r}")
    t = check_history(times_s, load, "biphasic")
    for face in drained:
        if face not in ("top", "side", "bottom"):
            raise InputError(f"drained face {face!r}: choose among 'top', 'side', 'bottom'")
    return t


def geometric_times(end_s: float, first_s: float, n: int) -> np.ndarray:
    """``n`` output times from ``first_s`` to ``end_s``, geometrically spaced (plus 0)."""
    if not (0 < first_s < end_s) or n < 2:
        raise InputError(f"time steps: need 0 < first ({first_s}) < end ({end_s}) and n ≥ 2")
    return np.r_[0.0, np.geomspace(first_s, end_s, n)]


def solve_cylinder(
    mesh: AxisymmetricMesh,
    material: BiphasicMaterial,
    times_s: Sequence[float],
    *,
    load: Callable[[float], float],
    mode: str = "creep",
    confined: bool = True,
    drained: Sequence[str] = ("top",),
) -> BiphasicHistory:
    """Creep or stress relaxation of a cylindrical sample between a rigid base and a rigid platen.

    Parameters
    ----------
    mesh
        From :func:`cylinder_mesh` (node sets ``axis``, ``bottom``, ``top``, ``side``).
    material
        The biphasic cartilage.
    times_s : sequence
        Output times, increasing, starting at 0 (the unloaded state); each interval is one
        backward-Euler step — the solution at a time is never interpolated.
    load : callable
        ``load(t)``: the platen force in N (``mode="creep"``) or its displacement in mm
        (``mode="relaxation"``), compression positive; ``load(0)`` must be 0. A step load is
        ``lambda t: F0 if t > 0 else 0``.
    mode : {"creep", "relaxation"}
    confined : bool
        True: the side is held radially (confined compression chamber); False: free (unconfined).
    drained : sequence of {"top", "side", "bottom"}
        Free-draining faces (p = 0); the rest are sealed.
    """
    if material.solid == "neo_hookean":
        from articular.fe.biphasic_finite import solve_cylinder_finite

        return solve_cylinder_finite(mesh, material, times_s, load=load, mode=mode, confined=confined, drained=drained)
    t = check_sample_run(times_s, load, mode, drained)
    mats = assemble(mesh, material)
    warnings = _first_step_warning(mesh, material, float(t[1] - t[0]), drained)
    n_u = 2 * mesh.n_nodes
    n_p = mats.pressure_nodes.size
    T, platen, p_index = platen_map(mesh, mats.pressure_nodes, confined=confined, drained=drained)
    nf, n_red = platen, T.shape[1]
    top_area = _top_pressure_weights(mesh, mats, p_index)

    factors: dict[float, object] = {}
    A_static = sparse.bmat([[mats.K, -mats.Q], [-mats.Q.T, None]], format="csr")
    H_block = sparse.bmat([[sparse.csr_matrix((n_u, n_u)), None], [None, mats.H]], format="csr")

    def lu(dt: float, keep: np.ndarray):
        key = round(dt, 15)
        if key not in factors:
            A = (T.T @ (A_static - dt * H_block) @ T).tocsc()
            factors[key] = (A, splu(A[keep][:, keep]))
        return factors[key]

    x_full = np.zeros(n_u + n_p)
    out_u = [x_full[:n_u].copy()]
    out_p = [np.zeros(n_p)]
    disp, force, fls, peak = [0.0], [0.0], [0.0], [0.0]
    keep = np.arange(n_red) if mode == "creep" else np.r_[np.arange(nf), np.arange(nf + 1, n_red)]
    nonlinear = material.permeability_exponent != 0
    unsettled = []
    for i in range(1, t.size):
        dt = t[i] - t[i - 1]
        value = float(load(t[i]))
        u_prev = x_full[:n_u]
        b_full = np.zeros(n_u + n_p)
        b_full[n_u:] = -(mats.Q.T @ u_prev)
        b = T.T @ b_full
        if mode == "creep":
            b[platen] += -value  # compression: a downward (−z) force on the platen DOF
        u_iter = u_prev.copy()
        # constant k: one linear solve; k(e): fixed-point iterations on H(u) (backward Euler, H at tₙ₊₁)
        for it in range(1, (PICARD_ITERATIONS if nonlinear else 1) + 1):
            if nonlinear:
                Hk = permeability_matrix(mats, material, u_iter)
                Hb = sparse.bmat([[sparse.csr_matrix((n_u, n_u)), None], [None, Hk]], format="csr")
                A = (T.T @ (A_static - dt * Hb) @ T).tocsc()
                solver = splu(A[keep][:, keep])
            else:
                A, solver = lu(dt, keep)
            if mode == "creep":
                y = solver.solve(b)
            else:
                up = -value
                rhs = b[keep] - A[keep][:, [platen]].toarray().ravel() * up
                y = np.empty(n_red)
                y[keep] = solver.solve(rhs)
                y[platen] = up
            x_new = T @ y
            change = float(np.max(np.abs(x_new[:n_u] - u_iter)))
            u_iter = x_new[:n_u]
            if not nonlinear or change <= 1e-10 * max(float(np.max(np.abs(u_iter))), 1e-12):
                break
        else:
            unsettled.append(i)
        x_full = x_new
        u, p = x_full[:n_u], x_full[n_u:]
        uz_top = float(y[platen])
        if mode == "creep":
            f_comp = value
        else:  # reaction: the platen row of the full (unreduced) equations
            f_comp = -float((A[[platen]] @ y)[0] - b[platen])
        out_u.append(u.copy())
        out_p.append(p.copy())
        disp.append(-uz_top)
        force.append(f_comp)
        fls.append(float(top_area @ p) / f_comp if f_comp != 0 else 0.0)
        peak.append(float(p.max()))
    return BiphasicHistory(
        time_s=t, platen_displacement_mm=np.asarray(disp), platen_force_N=np.asarray(force),
        fluid_load_support=np.asarray(fls), peak_pressure_MPa=np.asarray(peak), pressure_MPa=np.asarray(out_p),
        pressure_nodes=mats.pressure_nodes, displacement_mm=np.asarray(out_u), mode=mode,
        peak_solid_von_mises_MPa=np.array([float(solid_von_mises(mats, material, uu).max()) for uu in out_u]),
        factorisations=len(factors), warnings=warnings + _strain_warning(mesh, np.asarray(disp)) + (
            (f"the strain-dependent permeability did not settle in {PICARD_ITERATIONS} fixed-point iterations at "
             f"{len(unsettled)} step(s), first at t = {t[unsettled[0]]:.4g} s; use shorter steps",) if unsettled else ()))


def platen_map(mesh: AxisymmetricMesh, pressure_nodes: np.ndarray, *, confined: bool,
               drained: Sequence[str]) -> tuple[sparse.csr_matrix, int, np.ndarray]:
    """The sample's reduced unknowns: ``T`` maps them onto [u (2n), p (n_p)].

    Free u DOFs (axis u_r, base u_z held; the side's u_r too when confined), then the platen (every
    top u_z merged into one DOF, column ``platen``), then the pressures of the sealed nodes (the
    drained faces' are 0). Also returns each mesh node's pressure index (−1: none).
    """
    sets = mesh.node_sets
    n_u, n_p = 2 * mesh.n_nodes, pressure_nodes.size
    fixed_u = set((2 * sets["axis"]).tolist()) | set((2 * sets["bottom"] + 1).tolist())
    if confined:
        fixed_u |= set((2 * sets["side"]).tolist())
    top_z = 2 * sets["top"] + 1
    fixed_u -= set(top_z.tolist())
    p_index = -np.ones(mesh.n_nodes, dtype=np.int64)
    p_index[pressure_nodes] = np.arange(n_p)
    drained_nodes = np.unique(np.concatenate([sets[f] for f in drained])) if drained else np.empty(0, np.int64)
    drained_p = p_index[drained_nodes]
    drained_p = set(drained_p[drained_p >= 0].tolist())
    free_u = [d for d in range(n_u) if d not in fixed_u and d not in set(top_z.tolist())]
    free_p = [j for j in range(n_p) if j not in drained_p]
    nf = len(free_u)
    rows = np.r_[free_u, top_z, n_u + np.asarray(free_p, dtype=np.int64)]
    cols = np.r_[np.arange(nf), np.full(top_z.size, nf), nf + 1 + np.arange(len(free_p))]
    T = sparse.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n_u + n_p, nf + 1 + len(free_p)))
    return T, nf, p_index


def _strain_warning(mesh: AxisymmetricMesh, platen_mm: np.ndarray) -> tuple[str, ...]:
    """Flag a platen that compresses the sample beyond the small-strain theory (20 % of its height)."""
    height = float(np.ptp(mesh.nodes_mm[:, 1]))
    worst = float(np.max(np.abs(platen_mm), initial=0.0))
    if worst <= 0.2 * height:
        return ()
    return (f"the platen compresses the {height:.3g} mm sample by {worst:.3g} mm ({100 * worst / height:.0f} %): beyond "
            "the small-strain theory's ≈ 20 %" + ("; past the sample itself — the result is meaningless"
                                                  if worst >= height else ""),)


def _first_step_warning(mesh: AxisymmetricMesh, material: BiphasicMaterial, dt: float,
                        drained: Sequence[str]) -> tuple[str, ...]:
    """Vermeer & Verruijt (1981): a first step below h²/(6 H_A k), with h the size of the elements at
    a drained face **normal to that face** (the drainage direction), makes the u–p pressure overshoot
    there (measured: +22 % at 1/20 of it, none above it). Only the first step is checked: a later
    sudden load change with a short step can overshoot the same way."""
    if not drained:
        return ()
    sizes = []
    for face in drained:
        touching = np.isin(mesh.elements[:, :4], mesh.node_sets[face]).sum(axis=1) >= 2  # an edge on the face
        if not touching.any():
            continue
        corners = mesh.nodes_mm[mesh.elements[touching, :4]]
        axis = 0 if face == "side" else 1  # the side drains radially, the top and bottom axially
        sizes.append(float(np.min(np.ptp(corners[..., axis], axis=1))))
    if not sizes:
        return ()
    h = min(sizes)
    c = material.aggregate_modulus_MPa * material.permeability_mm4_per_Ns
    limit = h ** 2 / (6 * c)
    if dt >= limit:
        return ()
    return (f"first time step {dt:.3g} s is below h²/(6 H_A k) = {limit:.3g} s for the elements {h:.3g} mm deep at the "
            "drained face (Vermeer & Verruijt 1981): the fluid pressure there overshoots at first (spurious "
            f"oscillation); start with a step ≥ {limit:.3g} s, or make those elements no deeper than "
            f"√(6 H_A k Δt) = {math.sqrt(6 * c * dt):.3g} mm",)


def _top_pressure_weights(mesh: AxisymmetricMesh, mats: _Matrices, p_index: np.ndarray) -> np.ndarray:
    """Weights ``w`` with ``w @ p = ∫ p dA`` over the top face (bilinear p along each edge)."""
    top = set(mesh.node_sets["top"].tolist())
    w = np.zeros(mats.pressure_nodes.size)
    g, gw = np.polynomial.legendre.leggauss(3)
    for el in mesh.elements:
        c = el[:4]
        for a, b in ((0, 1), (1, 2), (2, 3), (3, 0)):
            if c[a] in top and c[b] in top:
                ra, rb = mesh.nodes_mm[c[a], 0], mesh.nodes_mm[c[b], 0]
                s = 0.5 * (g + 1)
                r = ra + s * (rb - ra)
                jac = 0.5 * abs(rb - ra)
                w[p_index[c[a]]] += float(np.sum(gw * (1 - s) * 2 * np.pi * r) * jac)
                w[p_index[c[b]]] += float(np.sum(gw * s * 2 * np.pi * r) * jac)
    return w


__all__ = ["BiphasicHistory", "BiphasicMaterial", "assemble", "check_history", "cylinder_mesh", "geometric_times", "solve_cylinder"]
