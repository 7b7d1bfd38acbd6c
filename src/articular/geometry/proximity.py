"""Exact distance from points to a triangle surface (nearest point on the surface), vectorised.

Candidates come from a k-d tree of the face centroids (scipy); for each point the exact
point–triangle distance (Ericson, *Real-Time Collision Detection*, §5.1.5: the closest point
lies in one of the triangle's seven Voronoi regions) is taken over its ``k`` nearest faces,
and over more when the nearest centroid is farther than a face's circumradius allows one to
be sure. No spatial-index dependency beyond scipy.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from articular.geometry.surface import Surface


def closest_point_on_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Closest point of the triangle ``(a[i], b[i], c[i])`` to each ``p[i]``; all (n, 3), mm."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    q = np.empty_like(p)
    done = np.zeros(len(p), dtype=bool)

    def put(mask: np.ndarray, value: np.ndarray) -> None:
        m = mask & ~done
        q[m] = value[m]
        done[m] = True

    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), a)                                           # vertex a
        put((d3 >= 0) & (d4 <= d3), b)                                          # vertex b
        put((d6 >= 0) & (d5 <= d6), c)                                          # vertex c
        v = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + v[:, None] * ab)             # edge ab
        w = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + w[:, None] * ac)             # edge ac
        u = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + u[:, None] * (c - b))  # edge bc
        den = va + vb + vc
        v2, w2 = vb / den, vc / den
        put(np.ones(len(p), dtype=bool), a + v2[:, None] * ab + w2[:, None] * ac)  # inside the face
    return q


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance (mm) from each point ``p[i]`` to the triangle ``(a[i], b[i], c[i])``; all (n, 3)."""
    return np.linalg.norm(p - closest_point_on_triangle(p, a, b, c), axis=1)


def nearest_on_surface(points: np.ndarray, surface: Surface, *, k: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact nearest point of ``surface`` to each point.

    Parameters
    ----------
    points : (n, 3) float, mm
    surface : Surface
    k : int
        Faces (nearest by centroid) tested exactly per point; a point whose best distance
        exceeds (distance to its k-th centroid − largest circumradius) is retested over every
        face within reach, so the result is exact, not a sampling estimate.

    Returns
    -------
    distance_mm : (n,) float
    face : (n,) int
        The face the nearest point lies on.
    closest_mm : (n, 3) float
        The nearest point.
    """
    pts = np.asarray(points, dtype=float)
    tri = surface.vertices[surface.faces]
    centroids = tri.mean(axis=1)
    radius = float(np.max(np.linalg.norm(tri - centroids[:, None, :], axis=2)))
    tree = cKDTree(centroids)
    k = min(int(k), len(centroids))
    dist_c, idx = tree.query(pts, k=k)
    dist_c, idx = dist_c.reshape(len(pts), -1), idx.reshape(len(pts), -1)
    best = np.full(len(pts), np.inf)
    face = np.zeros(len(pts), dtype=np.int64)
    closest = np.zeros_like(pts)
    for j in range(idx.shape[1]):
        f = tri[idx[:, j]]
        q = closest_point_on_triangle(pts, f[:, 0], f[:, 1], f[:, 2])
        d = np.linalg.norm(pts - q, axis=1)
        better = d < best
        best[better], face[better], closest[better] = d[better], idx[better, j], q[better]
    # a face whose centroid is farther than the k-th can still be nearer by up to its radius
    for i in np.flatnonzero(best > dist_c[:, -1] - radius):
        near = np.asarray(tree.query_ball_point(pts[i], best[i] + radius), dtype=np.int64)
        if near.size:
            f = tri[near]
            q = closest_point_on_triangle(np.repeat(pts[i][None], len(near), axis=0), f[:, 0], f[:, 1], f[:, 2])
            d = np.linalg.norm(pts[i] - q, axis=1)
            j = int(np.argmin(d))
            if d[j] < best[i]:
                best[i], face[i], closest[i] = d[j], near[j], q[j]
    return best, face, closest


def distance_to_surface(points: np.ndarray, surface: Surface, *, k: int = 8) -> np.ndarray:
    """Exact distance (mm) from each point to the nearest point of ``surface``
    (:func:`nearest_on_surface`)."""
    return nearest_on_surface(points, surface, k=k)[0]


__all__ = ["closest_point_on_triangle", "distance_to_surface", "nearest_on_surface", "point_triangle_distance"]
