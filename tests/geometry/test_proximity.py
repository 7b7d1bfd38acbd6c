"""Exact point-to-surface distance (geometry.proximity), against brute force."""

from __future__ import annotations

import numpy as np

from articular.geometry.primitives import spherical_cap
from articular.geometry.proximity import distance_to_surface, point_triangle_distance


def test_point_triangle_distance_against_dense_sampling() -> None:
    """Random triangles and points: the exact distance never exceeds the nearest of 80,000
    sampled points of the triangle, and lies within the sampling's resolution (1e-4 of
    triangles of unit size) below it."""
    rng = np.random.default_rng(1)
    n = 200
    a, b, c, p = (rng.normal(size=(n, 3)) for _ in range(4))
    d = point_triangle_distance(p, a, b, c)
    s = np.linspace(0.0, 1.0, 401)
    u, v = np.meshgrid(s, s)
    keep = (u + v) <= 1.0
    u, v = u[keep], v[keep]
    for i in range(n):
        pts = a[i] + u[:, None] * (b[i] - a[i]) + v[:, None] * (c[i] - a[i])
        sampled = np.min(np.linalg.norm(pts - p[i], axis=1))
        assert d[i] <= sampled + 1e-12
        assert sampled - d[i] < 2e-3 * np.linalg.norm(np.cross(b[i] - a[i], c[i] - a[i])) ** 0.5 + 1e-9


def test_distance_to_surface_equals_brute_force() -> None:
    """A hemispherical cap (R 20 mm): the k-d-tree candidates plus the radius fallback give the
    minimum over every face exactly (to round-off), for points on both sides and far away."""
    cap = spherical_cap(20.0, 90.0, n_rings=12)
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(300, 3)) * 15.0
    pts[:50] *= 5.0  # far away: the nearest centroid is a poor guide there
    fast = distance_to_surface(pts, cap, k=4)
    tri = cap.vertices[cap.faces]
    brute = np.array([point_triangle_distance(np.repeat(p[None], len(tri), 0), tri[:, 0], tri[:, 1], tri[:, 2]).min()
                      for p in pts])
    np.testing.assert_allclose(fast, brute, rtol=0, atol=1e-12)
