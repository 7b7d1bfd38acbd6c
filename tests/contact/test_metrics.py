"""The disc-averaged peak pressure: against brute force, closed forms, and its mesh independence."""

import numpy as np
import pytest

from articular.contact.metrics import neighbourhood_peak
from articular.errors import InputError
from articular.geometry.primitives import plane_grid


def _brute(c, a, p, disc):
    r2 = disc / np.pi
    best, where = 0.0, None
    for i in np.flatnonzero(p > 0):
        inside = np.sum((c - c[i]) ** 2, axis=1) <= r2
        m = (p * a)[inside].sum() / a[inside].sum()
        if m > best:
            best, where = m, c[i]
    return best, where


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_equals_brute_force_on_a_rough_field(seed):
    """Every face's disc, brute force: the pruned search must find the same maximum (round-off)."""
    rng = np.random.default_rng(seed)
    s = plane_grid(10.0, 40)  # 10 mm square, 3200 faces of 0.031 mm²
    c, a = s.centroids, s.areas
    smooth = np.exp(-np.sum((c[:, :2] - rng.uniform(-3, 3, 2)) ** 2, axis=1) / 8.0)
    p = np.clip(3.0 * smooth + rng.normal(0, 0.4, len(c)), 0, None)  # spiky, with zero patches
    for disc in (0.5, 2.0):
        got, at = neighbourhood_peak(c, a, p, disc)
        want, want_at = _brute(c, a, p, disc)
        assert got == pytest.approx(want, rel=1e-12)
        assert np.allclose(at, want_at)
        assert got <= p.max()


def test_closed_forms():
    s = plane_grid(10.0, 40)
    c, a = s.centroids, s.areas
    # a uniform pressure: every disc's mean is that pressure
    assert neighbourhood_peak(c, a, np.full(len(c), 2.5), 2.0)[0] == pytest.approx(2.5, rel=1e-12)
    # one face's spike: diluted by the faces of its disc (area-weighted, zeros included)
    p = np.zeros(len(c))
    i = int(np.argmin(np.sum(c**2, axis=1)))
    p[i] = 10.0
    inside = np.sum((c - c[i]) ** 2, axis=1) <= 2.0 / np.pi
    assert neighbourhood_peak(c, a, p, 2.0)[0] == pytest.approx(10.0 * a[i] / a[inside].sum(), rel=1e-12)
    assert neighbourhood_peak(c, a, np.zeros(len(c)), 2.0)[0] == 0.0
    with pytest.raises(InputError, match="> 0"):
        neighbourhood_peak(c, a, p, 0.0)


def test_the_disc_peak_depends_less_on_the_mesh_than_the_raw_peak():
    """A Hertz-like field p = p0 √(1 − r²/R²) sampled on three meshes (0.08–0.005 mm² faces),
    with 5 % noise per face (a faceted surface's depth error): the raw peak follows the noise,
    the 2 mm² peak stays within 1.5 % of its exact value 0.9936 p0 (the mean of √(1 − r²/R²)
    over a disc of radius 0.80 mm when R = 5 mm)."""
    R, p0, disc = 5.0, 4.0, 2.0
    rho = np.sqrt(disc / np.pi)
    exact = p0 * (2.0 / 3.0) * (R**2 / rho**2) * (1 - (1 - rho**2 / R**2) ** 1.5)
    rng = np.random.default_rng(3)
    raw, robust = [], []
    for n in (30, 60, 120):
        s = plane_grid(12.0, n)
        c, a = s.centroids, s.areas
        r2 = np.sum(c[:, :2] ** 2, axis=1)
        p = p0 * np.sqrt(np.clip(1 - r2 / R**2, 0, None)) * (1 + rng.normal(0, 0.05, len(c)))
        p[r2 >= R**2] = 0.0
        raw.append(p.max())
        robust.append(neighbourhood_peak(c, a, p, disc)[0])
    assert np.all(np.abs(np.array(robust) / exact - 1) < 0.015)
    assert max(raw) / p0 - 1 > 0.05  # the raw peak picks the noise up


def test_contact_force_is_surface_metrics_force():
    """The force-only shortcut equals surface_metrics' force, whole and masked (round-off)."""
    from articular.contact.ef import ElasticFoundation, Layer
    from articular.contact.metrics import contact_force_N, surface_metrics
    from articular.geometry.primitives import plane_grid, spherical_cap
    from articular.geometry.transforms import rotation_matrix, translation

    ball = spherical_cap(20.0, 25.0, 20, name="ball").transformed(rotation_matrix([1, 0, 0], np.pi))
    model = ElasticFoundation(ball, plane_grid(30.0, 40), layer_a=None, layer_b=Layer(2.0, 10.0, 0.45))
    b = model.evaluate(translation([0.0, 0.0, 19.6])).b
    mask = b.surface.centroids[:, 0] > 0
    np.testing.assert_allclose(contact_force_N(b), surface_metrics(b).force_N, rtol=1e-12)
    np.testing.assert_allclose(contact_force_N(b, mask), surface_metrics(b, mask=mask).force_N, rtol=1e-12)
    assert np.linalg.norm(contact_force_N(b)) > 10.0
