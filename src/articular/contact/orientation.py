"""Make articular-surface normals face the opposing surface (files often store them reversed)."""

from __future__ import annotations

import logging

import numpy as np

from articular.geometry.surface import Surface

log = logging.getLogger(__name__)


#: Only faces within this distance (mm) of the closest approach decide the orientation.
FACING_ZONE_MM = 5.0
#: ... and at least this many faces (the nearest ones).
FACING_MIN_FACES = 50


def facing_score(surface: Surface, other: Surface) -> float:
    """Area-weighted mean of n·(direction to the nearest point of ``other``), in [−1, 1].

    Positive: the normals point towards ``other`` (as the EF engine expects). Only the faces
    where the two surfaces come close count — within ``FACING_ZONE_MM`` of the closest
    approach, or the ``FACING_MIN_FACES`` nearest: a femoral cartilage wraps both condyles and
    the trochlea, and its faces far from one tibial compartment see that compartment from
    every side (measured on the knee MRI: over the whole femoral surface the lateral
    compartment gave a negative score to correctly oriented normals).
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(other.centroids)
    dist, idx = tree.query(surface.centroids)
    d = other.centroids[idx] - surface.centroids
    n = np.linalg.norm(d, axis=1)
    near = dist <= dist.min() + FACING_ZONE_MM
    if np.count_nonzero(near) < FACING_MIN_FACES:
        near = np.zeros(len(dist), bool)
        near[np.argsort(dist)[:FACING_MIN_FACES]] = True
    ok = (n > 0) & near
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
