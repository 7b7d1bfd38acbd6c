"""The static-optimisation QP, solved exactly through its dual (pure numpy; no OpenSim).

Per frame: ``min Σ wᵢ xᵢ²`` subject to ``C x = d`` and ``lo ≤ x ≤ hi``. The Hessian is diagonal
and positive, so ``x(λ) = clip(Cᵀλ / 2w, lo, hi)`` and the concave, piecewise-quadratic dual is
maximised by a semismooth Newton method with an exact line search (a few small solves per frame,
warm-started from the previous frame). KKT conditions hold to ≈ 1e-10; a frame whose
constraint residual stays above the tolerance is reported as not converged (infeasible).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from articular.errors import InputError


#: Largest |Σ generalised force − τ| (N·m or N) of a solved frame.
RESIDUAL_TOL = 1e-6


@dataclass(frozen=True)
class QPSolution:
    """Solution of :func:`solve_activation_qp`.

    Attributes
    ----------
    x : (n,) float
        Minimiser.
    multipliers : (m,) float
        Lagrange multipliers of the equalities (∂J*/∂d).
    residual : (m,) float
        ``C x − d`` (units of ``d``).
    iterations : int
        Newton iterations.
    converged : bool
        ``max |residual| ≤ tol``.
    """

    x: np.ndarray
    multipliers: np.ndarray
    residual: np.ndarray
    iterations: int
    converged: bool


def solve_activation_qp(C: np.ndarray, d: np.ndarray, weights: np.ndarray, lower: np.ndarray,
                        upper: np.ndarray, *, tol: float = RESIDUAL_TOL, max_iter: int = 100,
                        multipliers0: np.ndarray | None = None) -> QPSolution:
    """Minimise Σ wᵢ xᵢ² subject to ``C x = d`` and ``lower ≤ x ≤ upper`` (exactly).

    Dual semismooth Newton: for multipliers λ the minimiser over the box is
    ``x(λ) = clip(Cᵀλ / (2w), lower, upper)``; the dual ``g(λ) = J(x(λ)) − λᵀ(C x(λ) − d)`` is
    concave with gradient ``d − C x(λ)``, maximised by Newton steps on the free variables
    (generalised Hessian ``C_F diag(1/2w_F) C_Fᵀ``) with an exact line search. At convergence
    ``x(λ)`` satisfies every KKT condition.

    Parameters
    ----------
    C : (m, n) float
        Equality matrix.
    d : (m,) float
        Right-hand side.
    weights : (n,) float
        Cost weights, > 0.
    lower, upper : (n,) float
        Bounds (±inf allowed), ``lower ≤ upper``.
    tol : float
        Largest accepted ``|C x − d|`` (units of ``d``).
    max_iter : int
        Newton iterations before giving up.
    multipliers0 : (m,) float or None
        Warm start (e.g. the previous frame's multipliers).

    Returns
    -------
    QPSolution
        ``converged`` is false when the constraints cannot be met within the bounds
        (infeasible frame) or Newton stalled.
    """
    C = np.asarray(C, dtype=float)
    d = np.asarray(d, dtype=float)
    w = np.asarray(weights, dtype=float)
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    m, n = C.shape
    if d.shape != (m,) or w.shape != (n,) or lo.shape != (n,) or hi.shape != (n,):
        raise InputError(f"solve_activation_qp: shapes C {C.shape}, d {d.shape}, weights {w.shape}, "
                         f"bounds {lo.shape}/{hi.shape} do not agree")
    if not np.all(w > 0) or np.any(lo > hi):
        raise InputError("solve_activation_qp: weights must be > 0 and lower ≤ upper")
    lam = np.zeros(m) if multipliers0 is None else np.array(multipliers0, dtype=float)
    scale = max(1.0, float(np.max(np.abs(d), initial=0.0)))
    with np.errstate(over="ignore", invalid="ignore"):  # an infeasible frame diverges: caught below
        x, lam, it, _ = _dual_newton(C, d, w, lo, hi, lam, min(tol, 1e-10 * scale), max_iter)
    r = C @ x - d
    return QPSolution(x, lam, r, it, bool(np.all(np.isfinite(x)) and np.max(np.abs(r), initial=0.0) <= tol))


def _exact_step(C: np.ndarray, d: np.ndarray, half_inv_w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                lam: np.ndarray, p: np.ndarray) -> float:
    """The step t > 0 that maximises the dual along ``λ + t·p`` (``inf``: unbounded above).

    Along the line ``x(t) = clip(a + t·b, lo, hi)`` with ``a = Cᵀλ/2w``, ``b = Cᵀp/2w``; the
    dual's derivative ``φ'(t) = pᵀ(d − C x(t))`` is piecewise linear and non-increasing, with
    kinks where a component of ``x`` meets a bound. Its root is found exactly: φ' is evaluated
    at every kink (one matrix product), the first sign change bracketed, the linear piece
    solved. An exact step needs far fewer Newton iterations than Armijo backtracking when many
    activations change bound at once (hundreds → tens on Gait2392's 92 muscles).
    """
    a = half_inv_w * (C.T @ lam)
    b = half_inv_w * (C.T @ p)
    with np.errstate(divide="ignore", invalid="ignore"):
        kinks = np.concatenate([(lo - a) / b, (hi - a) / b])
    kinks = np.unique(kinks[np.isfinite(kinks) & (kinks > 0.0)])
    ts = np.concatenate([[0.0], kinks, [kinks[-1] + 1.0 if kinks.size else 1.0]])
    X = np.clip(a[None, :] + ts[:, None] * b[None, :], lo, hi)
    dphi = (d[None, :] - X @ C.T) @ p
    down = np.flatnonzero(dphi <= 0.0)
    if down.size == 0:  # still rising past the last kink, where φ' is linear: extrapolate
        slope = dphi[-1] - dphi[-2]
        if slope >= 0.0:
            return math.inf
        return float(ts[-1] - dphi[-1] / slope)
    k = int(down[0])
    if k == 0:
        return 0.0  # not an ascent direction (round-off at the optimum)
    t0, t1, f0, f1 = ts[k - 1], ts[k], dphi[k - 1], dphi[k]
    return float(t0 + f0 * (t1 - t0) / (f0 - f1)) if f0 != f1 else float(t1)


def _dual_newton(C: np.ndarray, d: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 lam: np.ndarray, target: float, max_iter: int,
                 ) -> tuple[np.ndarray, np.ndarray, int, bool]:
    """Iterations of :func:`solve_activation_qp`: (x, λ, iterations, residual ≤ target)."""
    m = C.shape[0]
    half_inv_w = 0.5 / w

    def primal(lmb: np.ndarray) -> np.ndarray:
        return np.clip(half_inv_w * (C.T @ lmb), lo, hi)

    x = primal(lam)
    for it in range(1, max_iter + 1):
        r = d - C @ x
        r_norm = float(np.max(np.abs(r), initial=0.0))
        if r_norm <= target:
            return x, lam, it - 1, True
        free = (x > lo) & (x < hi)
        Cf = C[:, free]
        H = (Cf * half_inv_w[free]) @ Cf.T
        H[np.diag_indices(m)] += 1e-12 * max(float(np.trace(H)) / m, 1e-300)
        try:
            step_dir = np.linalg.solve(H, r)
        except np.linalg.LinAlgError:
            step_dir = np.linalg.lstsq(H, r, rcond=None)[0]
        step = _exact_step(C, d, half_inv_w, lo, hi, lam, step_dir)
        if not math.isfinite(step):  # the dual rises without bound along the step: infeasible;
            b = half_inv_w * (C.T @ step_dir)  # x(λ + t·p) for t → ∞: saturated along the step
            return np.where(b > 0, hi, np.where(b < 0, lo, x)), lam, it, False
        lam_new = lam + step * step_dir
        x_new = primal(lam_new)
        if not np.all(np.isfinite(x_new)) or (step <= 0.0 or np.array_equal(x_new, x)):
            return x, lam, it, False  # diverging or stalled: infeasible or degenerate
        lam, x = lam_new, x_new
    return x, lam, max_iter, False


__all__ = ["QPSolution", "RESIDUAL_TOL", "solve_activation_qp"]
