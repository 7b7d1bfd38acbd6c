"""Make articular-surface normals face the opposing surface (files often store them reversed)."""

from __future__ import annotations

import logging

import numpy as np

from articular.geometry.surface import Surface

log = logging.getLogger(__name__)


def facing_score(surface: Surface, other: Surface) -> float:
    """Area-weighted mean of n·(direction to the nearest point of ``other``), in [−1, 1].

    Positive: the normals point towards ``other`` (as the EF engine expects).
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(other.centroids)
    _, idx = tree.query(surface.centroids)
    d = other.centroids[idx] - surface.centroids
    n = np.linalg.norm(d, axis=1)
    ok = n > 0
    dots = np.einsum("ij,ij->i", surface.face_normals[ok], d[ok] / n[ok, None])
    return float((dots * surface.areas[ok]).sum() / surface.areas[ok].sum())


def oriented_towards(surface: Surface, other: Surface) -> tuple[Surface, bool]:
    """``surface`` with normals towards ``other`` (flipped if needed), and whether it was flipped.

    Closed surfaces are returned unchanged (their outward normals are already right for a
    rigid body such as a sphere or an implant).
    """
    if surface.is_closed:
        return surface, False
    if facing_score(surface, other) < 0:
        log.warning("%s: normals pointed away from %s; flipped them", surface.name, other.name)
        return surface.flipped(), True
    return surface, False
