"""Calibration numerics on closed-form models: exact recovery, covariance, identifiability, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from articular.contact.closed_form import sphere_on_layer_force
from articular.errors import InputError
from articular.studies.calibration import FreeConstant, calibrate


def _aggregate(E: float, nu: float) -> float:
    return (1 - nu) * E / ((1 + nu) * (1 - 2 * nu))


DEPTHS = np.linspace(0.2, 1.0, 5)


def _ef(values: dict) -> list[float]:
    """EF log law, rigid sphere R 40 mm on a 3 mm layer (the contact module's exact-cap closed form)."""
    K = _aggregate(values["E"], values.get("nu", 0.45))
    return [sphere_on_layer_force(d, 40.0, 3.0, K, law="log") for d in DEPTHS]


def test_one_constant_one_measurement_is_a_root_in_a_few_solves():
    """E recovered to 1e-6 (the root tolerance, |ln p/y| < 1e-6) in ≤ 6 solves (issue target ≤ 10)."""
    obs = _ef({"E": 7.3})[-1:]
    res = calibrate(lambda v: _ef(v)[-1:], [FreeConstant("E", 1.0, 100.0)], obs)
    assert res.method == "root" and res.converged
    assert res.values["E"] == pytest.approx(7.3, rel=1e-6)
    assert res.solves <= 6
    assert res.ci95 is None and "no confidence interval" in res.message
    assert res.sensitivity[0, 0] == pytest.approx(1.0, rel=1e-3)  # F ∝ E at fixed ν


def test_one_constant_from_a_curve():
    res = calibrate(_ef, [FreeConstant("E", 1.0, 100.0)], _ef({"E": 7.3}))
    assert res.values["E"] == pytest.approx(7.3, rel=1e-6)
    assert res.solves <= 8
    assert np.max(np.abs(res.residuals / res.observed)) < 1e-6


def test_covariance_of_a_linear_model_is_the_closed_form():
    """p_i = c·a_i with uncertainties σ_i: ĉ = Σ(a y/σ²)/Σ(a²/σ²), var ĉ = 1/Σ(a²/σ²) (to 1e-6)."""
    a = np.array([1.0, 2.0, 3.0, 4.0])
    y = np.array([2.1, 3.9, 6.2, 7.8])
    sigma = np.array([0.1, 0.2, 0.2, 0.4])
    res = calibrate(lambda v: v["c"] * a, [FreeConstant("c", 0.1, 10.0)], y, uncertainty=sigma)
    w = 1 / sigma ** 2
    c_hat = float(np.sum(w * a * y) / np.sum(w * a * a))
    var = float(1 / np.sum(w * a * a))
    assert res.values["c"] == pytest.approx(c_hat, rel=1e-6)
    assert res.covariance[0, 0] == pytest.approx(var, rel=1e-3)
    lo, hi = res.ci95["c"]
    assert (hi - lo) / 2 == pytest.approx(1.959964 * np.sqrt(var), rel=1e-3)


def test_two_constants_recovered_and_their_intervals_cover_them():
    """p = A·d^B on noise-free data: A and B to 1e-6; with 1 % uncertainties the CI holds them."""
    d = np.linspace(0.2, 1.2, 6)
    y = 120.0 * d ** 1.7
    model = lambda v: v["A"] * d ** v["B"]  # noqa: E731
    free = [FreeConstant("A", 1.0, 1000.0), FreeConstant("B", 0.5, 3.0)]
    res = calibrate(model, free, y, uncertainty=0.01 * y)
    assert res.values["A"] == pytest.approx(120.0, rel=1e-6)
    assert res.values["B"] == pytest.approx(1.7, rel=1e-6)
    assert res.ci95["A"][0] < 120.0 < res.ci95["A"][1] and res.ci95["B"][0] < 1.7 < res.ci95["B"][1]
    assert not res.identifiability


def test_E_and_nu_of_an_elastic_foundation_are_not_separately_identifiable():
    """EF's linear and log laws see only the aggregate modulus (SPEC §5.1): E and ν trade off."""
    res = calibrate(_ef, [FreeConstant("E", 1.0, 100.0), FreeConstant("nu", 0.0, 0.49)], _ef({"E": 7.3}))
    assert res.identifiability and "E and nu are not separately identifiable" in res.identifiability[0]
    assert res.ci95 is None
    assert _aggregate(res.values["E"], res.values["nu"]) == pytest.approx(_aggregate(7.3, 0.45), rel=1e-4)


def test_a_constant_the_model_ignores_is_named():
    res = calibrate(lambda v: [v["E"] * 2.0, v["E"] * 3.0], [FreeConstant("E", 1, 10), FreeConstant("ghost", 1, 10)],
                    [8.0, 12.0])
    assert any(w.startswith("ghost is not identifiable") for w in res.identifiability)


def test_unreachable_measurement_and_too_few_measurements_are_refused():
    with pytest.raises(InputError, match=r"outside what E in \[1, 5\] reproduces.*widen the bounds of E"):
        calibrate(lambda v: _ef(v)[-1:], [FreeConstant("E", 1.0, 5.0)], _ef({"E": 7.3})[-1:])
    with pytest.raises(InputError, match="2 free constants from 1 measurement"):
        calibrate(lambda v: [v["a"]], [FreeConstant("a", 1, 2), FreeConstant("b", 1, 2)], [1.5])
    with pytest.raises(InputError, match="lower < upper"):
        FreeConstant("E", 5.0, 1.0)
    with pytest.raises(InputError, match="one positive, finite uncertainty"):
        calibrate(lambda v: [v["a"]], [FreeConstant("a", 1, 2)], [1.5], uncertainty=[0.0])


def test_intervals_without_uncertainties_follow_relative_errors():
    """No σ given: the fit weighs relative residuals, so its covariance must too. 5 % relative noise
    on p = A·x^b (12 points over two decades), 200 repeats: the reported standard deviations are
    within 25 % of the spread of the estimates (the unweighted formula was 3–5× too large)."""
    rng = np.random.default_rng(7)
    x = np.geomspace(1.0, 100.0, 12)
    free = [FreeConstant("A", 0.1, 100.0), FreeConstant("b", 0.2, 3.0)]
    est, sd = [], []
    for _ in range(200):
        y = 3.0 * x ** 1.5 * (1 + 0.05 * rng.standard_normal(x.size))
        res = calibrate(lambda v: v["A"] * x ** v["b"], free, y)
        est.append([res.values["A"], res.values["b"]])
        sd.append(np.sqrt(np.diag(res.covariance)))
    spread = np.std(est, axis=0)
    reported = np.mean(sd, axis=0)
    assert reported == pytest.approx(spread, rel=0.25)


@pytest.mark.parametrize("lower, upper", [(10.0, 10.00005), (-3e-6, 3e-6)])
def test_a_range_narrower_than_the_tolerance_is_never_left(lower, upper):
    """Bounds closer than xtol: the second pass's start is widened inside them, so the result stays in
    [lower, upper] (it was 9.9999 for [10, 10.00005]: the start had been put xtol below the lower bound).
    Only the Jacobian's forward difference may step beyond so narrow a range, by its own 1e-4 step."""
    asked = []

    def model(v):
        asked.append(v["c"])
        return [2.0 * v["c"] + 1.0, 3.0 * v["c"] + 2.0]

    res = calibrate(model, [FreeConstant("c", lower, upper)], [2.0 * upper + 1.5, 3.0 * upper + 2.5])
    assert lower <= res.values["c"] <= upper
    step = 1e-4 * max(abs(lower), abs(upper), upper - lower)
    assert all(lower - 1.01 * step <= c <= upper + 1.01 * step for c in asked)
