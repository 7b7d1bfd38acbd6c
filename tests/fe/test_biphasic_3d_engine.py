"""The biphasic u–p solver against an independent 3-D engine: scikit-fem.

Issue #13 asks for one 3-D case cross-checked against an independent engine (FEniCSx is named;
it has no wheel on the registry this project installs from). scikit-fem (pure Python, BSD) is a
finite-element assembly library like FEniCSx: the weak form is written here, in its own terms,
and everything below it — tetrahedral P2 displacement / P1 pressure elements (Taylor–Hood, not
the axisymmetric 8/4-node quadrilaterals of ``fe.biphasic``), quadrature, assembly — is
scikit-fem's. Only the time stepping (backward Euler) and the linear algebra are written alike.

The case: Armstrong et al.'s (1984) unconfined compression — a disc (a 1.5 mm, h 1 mm) between
smooth impermeable platens, its lateral surface free-draining, a 10 % step strain held for three
gel times — as a quarter of the disc in 3-D (prisms of a graded quarter-disc triangulation, each
split into three tetrahedra; symmetry planes x = 0, y = 0). Its force history is compared with
``fe.biphasic.solve_cylinder`` (axisymmetric) and with the closed form (Laplace solution).
"""

from __future__ import annotations

import numpy as np
import pytest

from articular.fe.biphasic import BiphasicMaterial, cylinder_mesh, solve_cylinder
from articular.fe.closed_form import unconfined_relaxation_force

MAT = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3)
RADIUS, HEIGHT, STRAIN = 1.5, 1.0, 0.1


def _quarter_cylinder(fine_mm: float, n_z: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and tetrahedra (m, 4) of the quarter disc extruded through the height; each
    prism splits into three tetrahedra by the vertex-index rule, so neighbouring prisms conform."""
    from articular.fe.solid3d.layered_indentation import quarter_disc

    pts, tri = quarter_disc(RADIUS, fine_mm, RADIUS, 1.0)
    n2 = len(pts)
    z = np.linspace(0.0, HEIGHT, n_z + 1)
    P = np.vstack([np.column_stack([pts[:, :2], np.full(n2, zz)]) for zz in z])
    s = np.sort(tri, axis=1)
    i, j, k = s[:, 0], s[:, 1], s[:, 2]
    tets = []
    for layer in range(n_z):
        b, c = layer * n2, (layer + 1) * n2
        tets += [np.column_stack([i + b, j + b, k + b, k + c]), np.column_stack([i + b, j + b, j + c, k + c]),
                 np.column_stack([i + b, i + c, j + c, k + c])]
    T = np.vstack(tets)
    vol = np.einsum("ij,ij->i", np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), P[T[:, 3]] - P[T[:, 0]])
    T[vol < 0] = T[vol < 0][:, [1, 0, 2, 3]]
    return P, T


def _times(end_s: float) -> np.ndarray:
    """Blocks of eight equal steps from 0.01 s, each block's step twice the last (one factorisation each)."""
    t, dt = [0.0], 0.01
    while t[-1] < end_s:
        t += list(t[-1] + dt * np.arange(1, 9))
        dt *= 2
    return np.asarray(t)


def skfem_unconfined_relaxation(times_s: np.ndarray, fine_mm: float = 0.15, n_z: int = 2) -> np.ndarray:
    """Platen force (N, whole disc) at ``times_s`` from scikit-fem's P2/P1 tetrahedra."""
    from scipy import sparse
    from scipy.sparse.linalg import splu
    from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementVector, MeshTet, asm
    from skfem.helpers import ddot, div, dot, grad, sym_grad, trace

    P, T = _quarter_cylinder(fine_mm, n_z)
    mesh = MeshTet(np.ascontiguousarray(P.T), np.ascontiguousarray(T.T))
    ub = Basis(mesh, ElementVector(ElementTetP2()), intorder=4)
    pb = Basis(mesh, ElementTetP1(), intorder=4)
    lam, mu = MAT.lame_MPa
    k = MAT.permeability_mm4_per_Ns

    @BilinearForm
    def stiffness(u, v, w):  # the drained solid: σ' = λ tr ε I + 2μ ε
        return lam * trace(sym_grad(u)) * trace(sym_grad(v)) + 2 * mu * ddot(sym_grad(u), sym_grad(v))

    @BilinearForm
    def coupling(u, q, w):  # ∫ q div u
        return div(u) * q

    @BilinearForm
    def darcy(p, q, w):  # ∫ k ∇p·∇q
        return k * dot(grad(p), grad(q))

    K, B, H = asm(stiffness, ub), asm(coupling, ub, pb), asm(darcy, pb)
    n_u, n_p = K.shape[0], H.shape[0]

    def planar(comp: int, axis: int, value: float) -> np.ndarray:
        return ub.get_dofs(lambda X: np.isclose(X[axis], value)).all(f"u^{comp}")

    top = planar(3, 2, HEIGHT)
    held = np.unique(np.r_[planar(3, 2, 0.0), top, planar(1, 0, 0.0), planar(2, 1, 0.0)])
    rim = pb.nodal_dofs[0][np.isclose(np.hypot(P[:, 0], P[:, 1]), RADIUS, rtol=1e-9)]  # p = 0: free-draining
    fixed = np.r_[held, n_u + rim]
    free = np.setdiff1d(np.arange(n_u + n_p), fixed)
    u, forces, factors = np.zeros(n_u), [0.0], {}
    for i in range(1, len(times_s)):
        dt = float(times_s[i] - times_s[i - 1])
        A = sparse.bmat([[K, -B.T], [-B, -dt * H]], format="csc")
        x = np.zeros(n_u + n_p)
        x[top] = -STRAIN * HEIGHT
        rhs = np.r_[np.zeros(n_u), -B @ u] - A @ x
        key = round(dt, 12)
        if key not in factors:
            factors[key] = splu(A[free][:, free].tocsc())
        x[free] = factors[key].solve(rhs[free])
        u, p = x[:n_u], x[n_u:]
        forces.append(-4.0 * float((K @ u - B.T @ p)[top].sum()))  # the platen's reaction, × 4 quarters
    return np.asarray(forces)


def test_unconfined_relaxation_in_3d_matches_the_axisymmetric_solver():
    """Within 0.5 % of the drained force at every time after 1 % of the gel time against both the
    axisymmetric u–p solver and the closed form (measured 0.26 % and 0.27 % at 0.15 mm; 0.09 % and
    0.26 % at 0.1 mm, 11.8 k displacement DOFs, 19 s). The drained end is the polygonal disc's:
    0.16 % below πa²Eε₀ at 0.15 mm, its area deficit (bound 0.3 %). The first 0.01 s step is within
    1.5 % of the undrained 3μπa²ε₀ (measured −1.0 %: the rim has begun to drain)."""
    tau = MAT.consolidation_time_s(RADIUS)
    t = _times(3 * tau)
    f3d = skfem_unconfined_relaxation(t)
    axi = solve_cylinder(cylinder_mesh(RADIUS, HEIGHT, 8, 2, refine_side=1.25), MAT, t,
                         load=lambda s: STRAIN if s > 0 else 0.0, mode="relaxation", confined=False,
                         drained=("side",)).platen_force_N
    closed = unconfined_relaxation_force(t[1:], STRAIN, RADIUS, MAT.E_MPa, MAT.nu, MAT.permeability_mm4_per_Ns)
    drained = MAT.E_MPa * np.pi * RADIUS ** 2 * STRAIN
    late = t[1:] > 0.01 * tau
    assert np.max(np.abs(f3d[1:][late] - axi[1:][late])) < 5e-3 * drained
    assert np.max(np.abs(f3d[1:][late] - closed[late])) < 5e-3 * drained
    assert f3d[-1] == pytest.approx(drained, rel=3e-3)
    lam, mu = MAT.lame_MPa
    assert f3d[1] == pytest.approx(3 * mu * np.pi * RADIUS ** 2 * STRAIN, rel=0.015)
