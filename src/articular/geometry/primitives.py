"""Parametric surfaces: planes, spheres and spherical caps (mm), for examples and checks."""

from __future__ import annotations

import numpy as np

from articular.geometry.surface import Surface


def plane_grid(size_mm: float, n: int, *, z_mm: float = 0.0, name: str = "plane", jitter: float = 0.0, seed: int = 0) -> Surface:
    """Square plane ``size_mm`` × ``size_mm`` centred on the z axis, normal +z.

    Parameters
    ----------
    size_mm : float, mm
        Edge length.
    n : int
        Cells per edge (2·n² triangles).
    z_mm : float, mm
        Height of the plane.
    jitter : float
        Random in-plane perturbation of interior vertices, as a fraction of the cell size
        (breaks the grid's alignment with symmetric scenes).
    seed : int
        Seed of the jitter.
    """
    x = np.linspace(-size_mm / 2, size_mm / 2, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    if jitter:
        rng = np.random.default_rng(seed)
        h = size_mm / n
        inner = np.zeros_like(X, bool)
        inner[1:-1, 1:-1] = True
        X = X + inner * rng.uniform(-jitter, jitter, X.shape) * h
        Y = Y + inner * rng.uniform(-jitter, jitter, Y.shape) * h
    v = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z_mm)])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return Surface(v, f, name)


def icosphere(radius_mm: float, subdivisions: int, *, center_mm=(0.0, 0.0, 0.0), name: str = "sphere") -> Surface:
    """Closed sphere (geodesic, 20·4^subdivisions faces), outward normals."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius_mm)
    return Surface(np.asarray(m.vertices) + np.asarray(center_mm, float), np.asarray(m.faces), name)


def spherical_cap(
    radius_mm: float,
    half_angle_deg: float,
    n_rings: int,
    *,
    inward: bool = False,
    name: str = "cap",
) -> Surface:
    """Open spherical cap about +z, centred at the origin.

    Parameters
    ----------
    radius_mm : float, mm
    half_angle_deg : float, degrees
        Polar angle of the rim measured from +z (90: a hemisphere).
    n_rings : int
        Rings from pole to rim; faces ≈ 6·n_rings² (near-uniform triangles).
    inward : bool
        Normals towards the centre (a concave, socket-like surface) instead of outward.
    """
    theta_max = np.radians(half_angle_deg)
    verts = [np.array([0.0, 0.0, radius_mm])]
    rings = []
    start = 1
    for i in range(1, n_rings + 1):
        th = theta_max * i / n_rings
        k = 6 * i
        ph = np.linspace(0, 2 * np.pi, k, endpoint=False) + (np.pi / k) * (i % 2)
        ring = radius_mm * np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.full(k, np.cos(th))])
        verts.append(ring)
        rings.append(np.arange(start, start + k))
        start += k
    v = np.vstack([verts[0][None]] + verts[1:])
    faces = [np.column_stack([np.zeros(6, int), rings[0], np.roll(rings[0], -1)])]
    for inner, outer in zip(rings[:-1], rings[1:]):
        faces.append(_stitch(v, inner, outer))
    f = np.concatenate(faces)
    if inward:
        f = f[:, ::-1]
    return Surface(v, f, name)


def _stitch(v: np.ndarray, inner: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """Triangulate the band between two rings by marching around in azimuth."""
    def az(idx):
        a = np.arctan2(v[idx, 1], v[idx, 0])
        return np.mod(a, 2 * np.pi)

    ai, ao = az(inner), az(outer)
    oi = np.argsort(ai)
    oo = np.argsort(ao)
    inner, outer, ai, ao = inner[oi], outer[oo], ai[oi], ao[oo]
    faces = []
    i = j = 0
    ni, no = len(inner), len(outer)
    while i < ni or j < no:
        a_next_i = ai[(i + 1) % ni] + (2 * np.pi if i + 1 >= ni else 0)
        a_next_o = ao[(j + 1) % no] + (2 * np.pi if j + 1 >= no else 0)
        if j < no and (i >= ni or a_next_o <= a_next_i):
            faces.append((inner[i % ni], outer[j % no], outer[(j + 1) % no]))
            j += 1
        else:
            faces.append((inner[i % ni], outer[j % no], inner[(i + 1) % ni]))
            i += 1
    return np.array(faces)
