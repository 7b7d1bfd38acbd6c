"""Calibration of material constants to measurements: root finding, least squares, confidence.

A model is any function ``predict(values) → predictions`` from the free constants (a name →
value mapping) to one predicted number per measurement (e.g. the force of an indentation model
at each measured depth). :func:`calibrate` finds the constants that reproduce the measurements:

* **one constant, one measurement** — a scalar root of ``ln(prediction) − ln(measurement)`` in
  ``ln(constant)`` (secant steps inside the bracket the bounds give); for a stiffness that the
  prediction is (near) proportional to, this is nearly linear and converges in a few solves;
* **one constant, several measurements** — Gauss–Newton with secant slopes (no solves spent on
  derivatives), see :func:`_scalar_least_squares`;
* **otherwise** — bounded least squares (``scipy.optimize.least_squares``, trust-region
  reflective) on the residuals scaled by each measurement's uncertainty (or its magnitude),
  positive constants searched in log scale.

At the solution it reports the residuals, the Jacobian ∂prediction/∂constant (forward
differences of 1e-4 in ln c) and the relative sensitivity ∂ln p/∂ln c; a covariance
``(JᵀWJ)⁻¹`` with the fit's own weights — W = 1/σ² from the stated uncertainties, or, when none
is given, W = 1/y² (errors proportional to each measurement, the fit's relative residuals) scaled
by their variance ``s² = Σ((p − y)/y)²/(m − n)`` when there are more measurements than constants —
and 95 % confidence intervals (Student t, or normal with stated uncertainties), symmetric in ln c
for positive constants (never below zero). None is given for a constant that ends on a bound. Constants the data
cannot determine are named: a sensitivity column near zero (the predictions do not change with
that constant), or a scaled JᵀJ with condition number above 1e3 (two constants that act only in
combination, like E and ν of a linear elastic foundation, which sees only the aggregate modulus:
exactly singular in closed form, 6.4e3 on a meshed EF case whose face-counted contact area adds
noise; the identifiable pairs of the tests have 5–64).

Measurements outside what any constant within the bounds reproduces are an error that names
the measurement, the reachable range and the bound to widen.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from articular.errors import InputError

#: Relative step (in ln c) of the Jacobian's forward differences.
JACOBIAN_STEP = 1e-4
#: Condition number of the scaled JᵀJ above which the constants are reported as not separately identifiable.
CONDITION_LIMIT = 1e3
#: Relative sensitivity |∂ln p/∂ln c| below which a constant is reported as not identifiable.
SENSITIVITY_LIMIT = 1e-3


@dataclass(frozen=True)
class FreeConstant:
    """A constant to calibrate, within ``[lower, upper]`` (its unit is the model's).

    ``keys`` are the places the model sets it (e.g. both cartilages' ``E`` for one tied value);
    ``initial`` defaults to the geometric (positive bounds) or arithmetic mean of the bounds.
    """

    name: str
    lower: float
    upper: float
    keys: tuple[str, ...] = ()
    initial: float | None = None
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower < self.upper):
            raise InputError(f"free constant {self.name!r}: bounds [{self.lower}, {self.upper}] must be finite with "
                             "lower < upper")
        if self.initial is not None and not (self.lower <= self.initial <= self.upper):
            raise InputError(f"free constant {self.name!r}: initial {self.initial} lies outside its bounds "
                             f"[{self.lower}, {self.upper}]")

    @property
    def log_scale(self) -> bool:
        """Searched in ln(c) when both bounds are positive (moduli, permeabilities)."""
        return self.lower > 0

    def start(self) -> float:
        if self.initial is not None:
            return float(self.initial)
        return math.sqrt(self.lower * self.upper) if self.log_scale else 0.5 * (self.lower + self.upper)

    def to_search(self, value: float) -> float:
        return math.log(value) if self.log_scale else value

    def from_search(self, z: float) -> float:
        return math.exp(z) if self.log_scale else z


@dataclass(frozen=True)
class CalibrationResult:
    """Calibrated constants with their residuals, sensitivity and confidence.

    Attributes
    ----------
    values : dict
        Calibrated value of each constant (its unit).
    method : str
        ``"root"`` (one constant, one measurement) or ``"least_squares"``.
    observed, predicted, residuals : (m,) arrays
        Measurements, model predictions at the values, predicted − observed (measurement units).
    jacobian : (m, n) array
        ∂prediction/∂constant at the values (measurement unit per constant unit).
    sensitivity : (m, n) array
        ∂ln prediction / ∂ln constant (dimensionless: % change per % change).
    covariance : (n, n) array or None
        Of the constants; None when the data cannot give one (as many measurements as
        constants and no uncertainty stated, or a singular JᵀJ).
    ci95 : dict or None
        ``{name: (low, high)}`` 95 % confidence interval of each constant.
    identifiability : list of str
        Warnings naming constants the data do not determine (empty when all are).
    solves : int
        Model evaluations used (the Jacobian's included).
    converged : bool
        The root or least-squares search met its tolerance.
    message : str
    """

    values: dict[str, float]
    method: str
    observed: np.ndarray
    predicted: np.ndarray
    residuals: np.ndarray
    jacobian: np.ndarray
    sensitivity: np.ndarray
    covariance: np.ndarray | None
    ci95: dict[str, tuple[float, float]] | None
    identifiability: list[str] = field(default_factory=list)
    solves: int = 0
    converged: bool = True
    message: str = ""

    def summary(self) -> dict:
        names = list(self.values)
        return {
            "values": dict(self.values), "method": self.method, "converged": self.converged, "message": self.message,
            "solves": self.solves, "observed": self.observed.tolist(), "predicted": self.predicted.tolist(),
            "residuals": self.residuals.tolist(),
            "residual_percent": (100 * self.residuals / np.where(self.observed != 0, np.abs(self.observed), 1.0)).tolist(),
            "jacobian": {n: self.jacobian[:, j].tolist() for j, n in enumerate(names)},
            "sensitivity": {n: self.sensitivity[:, j].tolist() for j, n in enumerate(names)},
            "covariance": None if self.covariance is None else self.covariance.tolist(),
            "ci95": None if self.ci95 is None else {k: list(v) for k, v in self.ci95.items()},
            "identifiability": list(self.identifiability),
        }


class _Counted:
    """The model with a cache (a repeated point costs nothing) and a solve counter."""

    def __init__(self, predict: Callable[[dict[str, float]], Sequence[float]], free: Sequence[FreeConstant], m: int):
        self.predict, self.free, self.m = predict, list(free), m
        self.solves = 0
        self._cache: dict[tuple, np.ndarray] = {}

    def __call__(self, values: Sequence[float]) -> np.ndarray:
        key = tuple(float(f"{v:.12g}") for v in values)
        if key not in self._cache:
            self.solves += 1
            out = np.asarray(self.predict({c.name: float(v) for c, v in zip(self.free, values)}), dtype=float).ravel()
            if out.shape != (self.m,) or not np.all(np.isfinite(out)):
                raise InputError(f"calibration: the model returned {out!r} for {dict(zip([c.name for c in self.free], key))}; "
                                 f"expected {self.m} finite predictions (one per measurement)")
            self._cache[key] = out
        return self._cache[key]


def _root(model: _Counted, c: FreeConstant, y: float, xtol: float) -> tuple[float, bool, str]:
    lo_p, hi_p = model([c.lower])[0], model([c.upper])[0]
    if not (min(lo_p, hi_p) <= y <= max(lo_p, hi_p)):
        raise InputError(
            f"calibration: the measurement {y:.6g} lies outside what {c.name} in [{c.lower:g}, {c.upper:g}] "
            f"reproduces ({min(lo_p, hi_p):.6g} to {max(lo_p, hi_p):.6g}); widen the bounds of {c.name} or check "
            "the measurement and its unit")
    if lo_p == y:
        return c.lower, True, "the measurement is met at the lower bound"
    if hi_p == y:
        return c.upper, True, "the measurement is met at the upper bound"
    positive = lo_p > 0 and hi_p > 0 and y > 0

    def g(z: float) -> float:
        p = model([c.from_search(z)])[0]
        return math.log(p) - math.log(y) if positive else p - y

    # secant steps on the two latest points, kept inside the bracket (bisection otherwise): exact in
    # one step when the prediction is a power of the constant
    a, b = c.to_search(c.lower), c.to_search(c.upper)
    ga, gb = g(a), g(b)
    pts = [(a, ga), (b, gb)]
    for it in range(60):
        (z1, g1), (z2, g2) = sorted(pts, key=lambda q: abs(q[1]))[:2][::-1]  # the two nearest the root
        z = z2 - g2 * (z2 - z1) / (g2 - g1) if g2 != g1 else 0.5 * (a + b)
        if not (min(a, b) < z < max(a, b)):
            z = 0.5 * (a + b)
        gz = g(z)
        if (gz < 0) == (ga < 0):
            a, ga = z, gz
        else:
            b, gb = z, gz
        pts.append((z, gz))
        if abs(gz) < 0.1 * xtol or abs(z - z2) < xtol:  # |ln(p/y)| < 1e-6: the measurement is met
            return c.from_search(z), True, f"secant with bracketing: {it + 1} steps"
    return c.from_search(pts[-1][0]), False, "secant with bracketing: no convergence in 60 steps"


def _secant_gauss_newton(resid: Callable[[float], np.ndarray], z_prev: float, z: float, lo: float, hi: float,
                         xtol: float, budget: Callable[[], bool]) -> tuple[float, float, bool, int]:
    """Minimise |resid(z)|² on [lo, hi] from two points; returns (best z, the point before, converged, steps)."""
    def ssr(zz: float) -> tuple[float, np.ndarray]:
        r = resid(zz)
        return float(r @ r), r

    (s_prev, r_prev), (s_cur, r_cur) = ssr(z_prev), ssr(z)
    if s_prev < s_cur:  # step from the better point
        z_prev, r_prev, z, r_cur, s_cur = z, r_cur, z_prev, r_prev, s_prev
    best, before = (s_cur, z), z_prev
    for it in range(1, 60):
        slope = (r_cur - r_prev) / (z - z_prev)
        denom = float(slope @ slope)
        if denom == 0:
            return best[1], before, False, it
        z_new = float(np.clip(z - float(slope @ r_cur) / denom, lo, hi))
        s_new, r_new = ssr(z_new)
        while s_new > best[0] and abs(z_new - best[1]) > xtol:
            z_new = 0.5 * (z_new + best[1])
            s_new, r_new = ssr(z_new)
        step = abs(z_new - z)
        z_prev, r_prev, z, r_cur = z, r_cur, z_new, r_new
        if s_new <= best[0]:
            best, before = (s_new, z_new), z_prev
        if step < xtol or budget():
            return best[1], before, step < xtol, it
    return best[1], before, False, 60


def _scalar_least_squares(model: _Counted, c: FreeConstant, y: np.ndarray, scale: np.ndarray, xtol: float,
                          max_solves: int = 40) -> tuple[float, bool, str]:
    """One constant, several measurements: Gauss–Newton in the search variable with secant slopes.

    Every solve predicts all measurements, so the slope of each prediction comes from the last two
    solves and no solve is spent on derivatives; steps stay inside the bounds and are halved
    towards the best point when the sum of squares grows. With positive predictions and
    measurements a first pass uses the residuals ``(y/σ)·ln(p/y)`` — equal to ``(p − y)/σ`` to
    first order and linear in ln c when p ∝ cᵃ, so a stiffness is found in two or three steps —
    and a second pass from its last two points minimises the stated ``Σ((p − y)/σ)²`` itself.
    """
    lo, hi = c.to_search(c.lower), c.to_search(c.upper)
    budget = lambda: model.solves >= max_solves  # noqa: E731

    def linear(z: float) -> np.ndarray:
        return (model([c.from_search(z)]) - y) / scale

    def logarithmic(z: float) -> np.ndarray:
        p = model([c.from_search(z)])
        return (y / scale) * np.log(p / y) if np.all(p > 0) else linear(z)

    steps = 0
    z_a, z_b = lo, hi
    if np.all(y > 0):
        z_a, z_b, _, steps = _secant_gauss_newton(logarithmic, lo, hi, lo, hi, xtol, budget)
        if abs(z_b - z_a) < xtol:   # a secant over less than xtol is round-off, not a slope
            # xtol away, towards the wider side and inside the bounds (a range narrower than xtol is kept)
            z_b = min(hi, z_a + xtol) if hi - z_a >= z_a - lo else max(lo, z_a - xtol)
    z, _, ok, more = _secant_gauss_newton(linear, z_b, z_a, lo, hi, xtol, budget)
    # the bounds themselves come back through ln and exp: keep the result inside them to the bit
    return min(max(c.from_search(z), c.lower), c.upper), ok, f"secant Gauss–Newton: {steps + more} steps"


def calibrate(
    predict: Callable[[dict[str, float]], Sequence[float]],
    free: Sequence[FreeConstant],
    observed: Sequence[float],
    *,
    uncertainty: Sequence[float] | None = None,
    xtol: float = 1e-5,
    jacobian_step: float = JACOBIAN_STEP,
) -> CalibrationResult:
    """Constants that make ``predict`` reproduce ``observed`` (see the module docstring).

    Parameters
    ----------
    predict : callable
        ``predict({name: value}) → (m,)`` predictions in the measurements' unit.
    free : sequence of FreeConstant
        The constants to find, with their bounds.
    observed : (m,) sequence of float
        The measurements.
    uncertainty : (m,) sequence of float, optional
        One standard uncertainty per measurement (same unit); it weights the least squares and
        makes the confidence intervals absolute.
    xtol : float
        Tolerance on the constants (relative for log-scaled ones): 1e-5 by default.
    jacobian_step : float
        Forward-difference step in ln c (or in c over its range) for the Jacobian and the least
        squares. 1e-4 suits models solved to round-off; a model whose outputs step or carry solver
        noise (an elastic foundation's contact area counts faces) needs a larger one, e.g. 1e-2,
        or the noise is read as sensitivity and a non-identifiable pair looks determined.
    """
    free = list(free)
    if not free:
        raise InputError("calibration: name at least one free constant")
    names = [c.name for c in free]
    if len(set(names)) != len(names):
        raise InputError(f"calibration: free constants must have distinct names, got {names}")
    y = np.asarray(observed, dtype=float).ravel()
    if y.size == 0 or not np.all(np.isfinite(y)):
        raise InputError("calibration: the measurements must be finite numbers (at least one)")
    sigma = None
    if uncertainty is not None:
        sigma = np.asarray(uncertainty, dtype=float).ravel()
        if sigma.shape != y.shape or not np.all(np.isfinite(sigma) & (sigma > 0)):
            raise InputError("calibration: give one positive, finite uncertainty per measurement")
    m, n = y.size, len(free)
    if m < n:
        raise InputError(f"calibration: {n} free constants from {m} measurement(s) cannot be determined; give at "
                         "least as many measurements as constants (e.g. a whole force–indentation curve), or free "
                         "fewer constants")
    model = _Counted(predict, free, m)
    if n == 1 and m == 1:
        value, converged, message = _root(model, free[0], float(y[0]), xtol)
        x = np.array([value])
        method = "root"
    elif n == 1:
        scale1 = sigma if sigma is not None else np.maximum(np.abs(y), 1e-12 * max(1.0, float(np.abs(y).max())))
        value, converged, message = _scalar_least_squares(model, free[0], y, scale1, xtol)
        x = np.array([value])
        method = "least_squares"
        if min(value - free[0].lower, free[0].upper - value) <= 1e-9 * (free[0].upper - free[0].lower):
            message += f"; at a bound: {free[0].name} (the data want a value beyond it: widen it)"
    else:
        scale = sigma if sigma is not None else np.maximum(np.abs(y), 1e-12 * max(1.0, float(np.abs(y).max())))

        def residual(z: np.ndarray) -> np.ndarray:
            return (model([c.from_search(zi) for c, zi in zip(free, z)]) - y) / scale

        z0 = np.array([c.to_search(c.start()) for c in free])
        lo = np.array([c.to_search(c.lower) for c in free])
        hi = np.array([c.to_search(c.upper) for c in free])
        res = optimize.least_squares(residual, z0, bounds=(lo, hi), method="trf", xtol=xtol, ftol=1e-10,
                                     gtol=1e-10, diff_step=jacobian_step)
        x = np.array([c.from_search(zi) for c, zi in zip(free, res.x)])
        converged, method, message = bool(res.success), "least_squares", str(res.message)
        at_bound = [c.name for c, zi, a, b in zip(free, res.x, lo, hi) if min(zi - a, b - zi) < 1e-9 * max(1.0, b - a)]
        if at_bound:
            message += f"; at a bound: {', '.join(at_bound)} (the data want a value beyond it: widen it)"
    pred = model(x)
    # Jacobian at the solution by forward differences in the search variable
    jac = np.empty((m, n))
    for j, c in enumerate(free):
        z = c.to_search(x[j])
        step = jacobian_step * (1.0 if c.log_scale else max(abs(z), c.upper - c.lower))
        zj = z + step if z + step <= c.to_search(c.upper) else z - step
        xp = x.copy()
        xp[j] = c.from_search(zj)
        dz = zj - z
        dpdz = (model(xp) - pred) / dz
        jac[:, j] = dpdz / x[j] if c.log_scale else dpdz  # ∂p/∂c = ∂p/∂ln c / c
    with np.errstate(divide="ignore", invalid="ignore"):
        sens = jac * x[None, :] / np.where(pred != 0, pred, np.nan)[:, None]
    sens = np.nan_to_num(sens)
    warnings = []
    col = np.abs(sens).max(axis=0)
    for c, s in zip(free, col):
        if s < SENSITIVITY_LIMIT:
            warnings.append(f"{c.name} is not identifiable from these measurements: the predictions change by "
                            f"{100 * s:.2g} % per 100 % change of it; fix it at a value from elsewhere")
    scale = sigma if sigma is not None else np.maximum(np.abs(y), 1e-300)
    js = jac * x[None, :] / scale[:, None] if n else jac  # scaled by the constants and measurements
    cond = float(np.linalg.cond(js.T @ js)) if n > 1 else 1.0
    if n > 1 and (not math.isfinite(cond) or cond > CONDITION_LIMIT) and not warnings:
        _, sv, vt = np.linalg.svd(js, full_matrices=False)
        weak = vt[-1] / np.abs(vt[-1]).max()
        combo = " and ".join(f"{c.name}" for c, w in zip(free, weak) if abs(w) > 0.1)
        warnings.append(f"{combo} are not separately identifiable: the measurements determine one combination of "
                        f"them (condition number {cond:.2g}); free only one, or add measurements that tell them "
                        "apart")
    cov = None
    ci = None
    at_bound = [c.name for c, v in zip(free, x) if min(v - c.lower, c.upper - v) <= 1e-9 * (c.upper - c.lower)]
    if not warnings and not at_bound:
        # the fit's own weights: the stated uncertainties, or the measurements' magnitudes (relative errors)
        w_scale = sigma if sigma is not None else np.maximum(np.abs(y), 1e-300)
        jw = jac / w_scale[:, None]
        try:
            cov = np.linalg.inv(jw.T @ jw)
        except np.linalg.LinAlgError:
            cov = None
        if cov is not None:
            if sigma is None:
                if m > n:
                    s2 = float(np.sum(((pred - y) / w_scale) ** 2) / (m - n))
                    cov = cov * s2
                    q = float(stats.t.ppf(0.975, m - n))
                else:
                    cov, q = None, float("nan")
            else:
                q = float(stats.norm.ppf(0.975))
            if cov is not None:
                sd = np.sqrt(np.clip(np.diag(cov), 0, None))
                ci = {}
                for c, v, sdj in zip(free, x, sd):
                    if c.log_scale:  # symmetric in ln c: never below zero
                        ci[c.name] = (float(v * math.exp(-q * sdj / v)), float(v * math.exp(q * sdj / v)))
                    else:
                        ci[c.name] = (float(v - q * sdj), float(v + q * sdj))
    if at_bound and not warnings:
        message += f"; no confidence interval: {', '.join(at_bound)} at a bound"
    if ci is None and not warnings and not at_bound:
        message += ("; no confidence interval: as many measurements as constants and no uncertainty stated "
                    "(give uncertainties or more measurements)")
    return CalibrationResult(
        values={c.name: float(v) for c, v in zip(free, x)}, method=method, observed=y, predicted=pred,
        residuals=pred - y, jacobian=jac, sensitivity=sens, covariance=cov, ci95=ci, identifiability=warnings,
        solves=model.solves, converged=converged, message=message)


def tie(values: Mapping[str, float], free: Sequence[FreeConstant]) -> dict[str, float]:
    """``{model key: value}`` for every key of every constant (a tied constant sets several)."""
    out = {}
    for c in free:
        for key in c.keys or (c.name,):
            out[key] = float(values[c.name])
    return out


__all__ = ["CalibrationResult", "FreeConstant", "calibrate", "tie"]
