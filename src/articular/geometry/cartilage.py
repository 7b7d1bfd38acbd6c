"""Cartilage layers: articular / subchondral split, thickness maps and the SPEC §3 variants.

A segmented cartilage label gives a *closed* surface (:mod:`articular.geometry.segmentation`).
Its faces are either bonded to the bone (the **subchondral** side) or free (the
**articular** side, facing the opposing joint surface). :func:`split_layers` separates them;
:func:`thickness_from_surface` measures per-face thickness by ray casting;
:func:`uniform_cartilage` and :func:`transplant_cartilage` build the "uniform" and
"generic" cartilage variants of the sensitivity studies.

Orientation conventions (kept by every function here)
-----------------------------------------------------
* articular surface: normals point out of the tissue, away from the bone, towards the
  opposing joint surface (the package convention);
* subchondral surface and bone: normals point *out of the bone* (towards the articular
  surface), so a ray cast from the articular surface along −n meets their front side.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from articular._validate import as_array, as_pose
from articular.errors import InputError
from articular.geometry.registration import rigid_icp
from articular.geometry.segmentation import connected_face_components
from articular.geometry.surface import Surface

log = logging.getLogger(__name__)

Fill = Literal["nearest", "mean"]

#: Default minimum and maximum accepted cartilage thickness (mm). The minimum is below any
#: cartilage in SPEC §3 (finger 0.4 mm) but rejects zero; the maximum is OpenSim-JAM's
#: usual upper clamp (SPEC §5.1, 1–10 mm).
MIN_THICKNESS_MM = 0.1
MAX_THICKNESS_MM = 10.0


# --- articular / subchondral split ------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CartilageLayers:
    """The two sides of a closed cartilage surface.

    Attributes
    ----------
    articular : Surface
        Open surface, normals pointing away from the bone (towards the joint).
    subchondral : Surface
        Open surface bonded to the bone, normals pointing out of the bone (towards the
        articular surface) — i.e. the cartilage's own faces, flipped.
    is_articular : (m,) bool
        Per face of the input cartilage surface.
    bone_distance_mm : (m,) float, mm
        Distance from each cartilage face centroid to the bone (closest point).
    contact_distance_mm : float, mm
        Threshold that was used.
    n_reassigned : int
        Faces moved to the other side by the island cleanup.
    """

    articular: Surface
    subchondral: Surface
    is_articular: np.ndarray
    bone_distance_mm: np.ndarray
    contact_distance_mm: float
    n_reassigned: int


def split_layers(
    cartilage: Surface,
    bone: Surface,
    *,
    contact_distance_mm: float | None = None,
    max_facing_angle_deg: float = 90.0,
    min_island_fraction: float = 0.05,
) -> CartilageLayers:
    """Split a closed cartilage surface into its articular and subchondral sides.

    A face is **subchondral** when (a) its centroid lies within ``contact_distance_mm`` of
    the bone and (b) its outward normal faces the bone: the angle between ``n_cartilage``
    and ``−n_bone`` at the nearest bone point is below ``max_facing_angle_deg``. Everything
    else is articular. Then each side's connected components (edge adjacency) smaller than
    ``min_island_fraction`` × that side's largest component (by area) are handed to the
    other side — first articular islands, then subchondral ones.

    Parameters
    ----------
    cartilage : Surface
        Closed cartilage surface (mm); outward normals (an inward-oriented closed surface,
        negative volume, is flipped first).
    bone : Surface
        The bone the cartilage sits on (mm, same frame), outward normals. A closed bone with
        negative volume is flipped; only its part near the cartilage is used.
    contact_distance_mm : float or None, mm
        Largest distance of a bonded face from the bone. ``None``: twice the larger mean
        edge length of the two surfaces, at least 1 mm. The two surfaces come from
        neighbouring labels of one segmentation and after smoothing stay within about half a
        voxel of each other (knee MRI, 0.36 × 0.36 × 0.7 mm voxels: 99 % of the bonded faces
        within 0.55 mm of the femur, 0.9 mm of the tibia); decimation adds up to about an
        edge length. The normal test, not this distance, separates thin articular regions.
    max_facing_angle_deg : float, deg
        Largest angle between a bonded face's normal and the inward bone normal. The default,
        90°, is the plain "faces the bone" test: a tapering cartilage edge then ends on the
        subchondral side, which on the knee MRI leaves the fewest articular faces without a
        thickness ray hit (femoral 1.4 %; 5.1 % with 60°). Smaller angles hand the rounded
        foot of a steep rim (a band about one voxel high) to the articular side.
    min_island_fraction : float
        Islands below this fraction of the largest component of their side are reassigned.

    Returns
    -------
    CartilageLayers

    Raises
    ------
    InputError
        The cartilage surface is open; no face lies near the bone (wrong bone, wrong frame
        or wrong units); or every face does.

    Notes
    -----
    Why nearest distance + normal test and not rays along the normal: the subchondral faces
    and the bone surface come from the same voxel boundary and coincide to a fraction of a
    voxel, so a ray from a subchondral face starts *on* the bone (either side of it within
    float noise) and its first hit is unreliable. The nearest distance is ≈0 whichever side
    the centroid is on. The normal test keeps thin articular cartilage (a tapering rim,
    finger cartilage thinner than the threshold) on the articular side although it is
    close to the bone: its normal points away from the bone. The distance is exact, not
    sampled: a k-d tree over the bone's face centroids proposes 8 candidate faces per
    cartilage face and the closest point on each is computed (:func:`nearest_on_surface`).
    """
    if not cartilage.is_closed:
        raise InputError(
            f"{cartilage.name}: the cartilage surface must be closed (watertight) to be split "
            "into articular and subchondral sides; extract it from the label map with "
            "articular.geometry.segmentation.label_surface"
        )
    if not 0 <= min_island_fraction < 1:
        raise InputError(f"min_island_fraction: must lie in [0, 1), got {min_island_fraction}")
    if cartilage.volume_mm3 < 0:
        log.info("%s: inward-oriented cartilage surface flipped", cartilage.name)
        cartilage = cartilage.flipped()
    if bone.is_closed and bone.volume_mm3 < 0:
        log.info("%s: inward-oriented bone surface flipped", bone.name)
        bone = bone.flipped()
    if contact_distance_mm is None:
        contact_distance_mm = max(1.0, 2.0 * max(cartilage.mean_edge_mm, bone.mean_edge_mm))
    if contact_distance_mm <= 0:
        raise InputError(f"contact_distance_mm: must be > 0, got {contact_distance_mm}")
    distance, bone_normal = nearest_on_surface(cartilage.centroids, bone)
    cos_facing = np.cos(np.radians(max_facing_angle_deg))
    facing = np.einsum("ij,ij->i", cartilage.face_normals, -bone_normal) > cos_facing
    bonded = (distance <= contact_distance_mm) & facing
    if not np.any(bonded):
        raise InputError(
            f"{cartilage.name}: no face lies within contact_distance_mm={contact_distance_mm:g} "
            f"of the bone {bone.name!r} with its normal towards it (nearest face centroid "
            f"{np.min(distance):.3g} mm away); pass the bone this cartilage sits on, in the same "
            "frame and units (e.g. femoral cartilage over the femur)"
        )
    if np.all(bonded):
        raise InputError(
            f"{cartilage.name}: every face lies on the bone {bone.name!r}; is the 'cartilage' "
            "surface the bone itself?"
        )
    is_articular, n_moved = _remove_islands(cartilage, ~bonded, min_island_fraction)
    articular = cartilage.submesh(is_articular, name=f"{cartilage.name}:articular")
    subchondral = cartilage.submesh(~is_articular, name=f"{cartilage.name}:subchondral").flipped()
    return CartilageLayers(
        articular, subchondral, is_articular, distance, float(contact_distance_mm), n_moved
    )


def nearest_on_surface(
    points: np.ndarray, surface: Surface, *, candidates: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points to a surface, and the normal of the surface's nearest face.

    The ``candidates`` faces with the nearest centroids (k-d tree) are tested exactly
    (closest point on each triangle); the smallest distance wins. This is exact whenever the
    nearest triangle is among those candidates — always for points closer to the surface
    than about one edge length, the case that matters here. (Not
    :func:`articular.geometry.proximity.nearest_on_surface`, which guarantees the nearest face
    by a per-point search: on the MRI knee's femoral cartilage against its bone, 163 k points
    and 275 k faces, that took 22.7 s against 3.0 s here for the same mean distance to 1e-7.)

    Parameters
    ----------
    points : (k, 3) float, mm
    surface : Surface
    candidates : int
        Nearest face centroids tested per point.

    Returns
    -------
    distance : (k,) float, mm
    normal : (k, 3) float
        Unit normal of the nearest face of ``surface``.
    """
    c = min(candidates, surface.n_faces)
    _, idx = cKDTree(surface.centroids).query(points, k=c)
    idx = idx.reshape(len(points), c)
    tri = surface.triangles[idx.ravel()]
    p = np.repeat(points, c, axis=0)
    d = np.linalg.norm(closest_point_on_triangles(p, tri) - p, axis=1).reshape(-1, c)
    best = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    return d[rows, best], surface.face_normals[idx[rows, best]]


def closest_point_on_triangles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Closest point of each triangle to the matching point (Ericson 2005, §5.1.5).

    Parameters
    ----------
    points : (k, 3) float
    triangles : (k, 3, 3) float

    Returns
    -------
    (k, 3) float
        Point of ``triangles[i]`` nearest to ``points[i]``.
    """
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    ab, ac, ap = b - a, c - a, points - a
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp = points - b
    d3, d4 = dot(ab, bp), dot(ac, bp)
    cp = points - c
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        out = a + ab * v[:, None] + ac * w[:, None]  # interior
        # edges (assigned in reverse priority so vertex regions win)
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    on_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    out[on_bc] = (b + (c - b) * t_bc[:, None])[on_bc]
    on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    out[on_ac] = (a + ac * t_ac[:, None])[on_ac]
    on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    out[on_ab] = (a + ab * t_ab[:, None])[on_ab]
    at_c = (d6 >= 0) & (d5 <= d6)
    out[at_c] = c[at_c]
    at_b = (d3 >= 0) & (d4 <= d3)
    out[at_b] = b[at_b]
    at_a = (d1 <= 0) & (d2 <= 0)
    out[at_a] = a[at_a]
    return out


def _remove_islands(
    surface: Surface, is_articular: np.ndarray, min_fraction: float
) -> tuple[np.ndarray, int]:
    """Reassign small connected islands of each side to the other side."""
    labels = is_articular.copy()
    moved = 0
    for side in (True, False):
        mask = labels == side
        comp = connected_face_components(surface.faces, mask)
        if comp.max() < 1:
            continue
        area = np.bincount(comp[mask], weights=surface.areas[mask])
        small = np.flatnonzero(area < min_fraction * area.max())
        flip = mask & np.isin(comp, small)
        labels[flip] = not side
        moved += int(np.count_nonzero(flip))
    return labels, moved


# --- thickness ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ThicknessResult:
    """Per-face cartilage thickness of an articular surface.

    Attributes
    ----------
    thickness_mm : (m,) float, mm
        Thickness per articular face: the measured value clamped to ``[min_mm, max_mm]``,
        with missing faces filled (see ``fill``). Never NaN.
    measured_mm : (m,) float, mm
        Ray length before clamping; NaN where ``missing``.
    missing : (m,) bool
        No valid hit (ray missed, or hit the back of the target: origin inside the bone).
    clamped : (m,) bool
        The measured value lay outside ``[min_mm, max_mm]``.
    areas_mm2 : (m,) float, mm²
        Face areas of the articular surface (for area-weighted statistics).
    min_mm, max_mm : float, mm
        The clamp.
    fill : {"nearest", "mean"}
        How missing faces were filled.
    """

    thickness_mm: np.ndarray
    measured_mm: np.ndarray
    missing: np.ndarray
    clamped: np.ndarray
    areas_mm2: np.ndarray
    min_mm: float
    max_mm: float
    fill: str

    @property
    def n_faces(self) -> int:
        return len(self.thickness_mm)

    @property
    def n_missing(self) -> int:
        """Number of faces without a valid measurement."""
        return int(np.count_nonzero(self.missing))

    @property
    def n_clamped(self) -> int:
        return int(np.count_nonzero(self.clamped))

    @property
    def missing_fraction(self) -> float:
        """Fraction of faces (by count) without a valid measurement."""
        return self.n_missing / self.n_faces

    @property
    def missing_area_fraction(self) -> float:
        """Fraction of the articular area without a valid measurement."""
        return float(self.areas_mm2[self.missing].sum() / self.areas_mm2.sum())

    @property
    def mean_mm(self) -> float:
        """Area-weighted mean thickness (mm) of ``thickness_mm``."""
        return float(np.average(self.thickness_mm, weights=self.areas_mm2))

    def percentile(self, q: float | np.ndarray) -> np.ndarray:
        """Face-count percentiles of ``thickness_mm`` (mm); ``q`` in [0, 100]."""
        return np.percentile(self.thickness_mm, q)


def thickness_from_surface(
    articular: Surface,
    subchondral_or_bone: Surface,
    *,
    min_mm: float = MIN_THICKNESS_MM,
    max_mm: float = MAX_THICKNESS_MM,
    search_mm: float | None = None,
    fill: Fill = "nearest",
    direction=None,
) -> ThicknessResult:
    """Per-face thickness: ray from each articular centroid along −n (or ``direction``) to the other surface.

    Parameters
    ----------
    articular : Surface
        Articular surface, normals pointing away from the bone (mm).
    subchondral_or_bone : Surface
        Subchondral surface (:attr:`CartilageLayers.subchondral`) or the bone, same frame,
        normals pointing out of the bone.
    min_mm, max_mm : float, mm
        Clamp of the measured thickness (defaults 0.1 and 10 mm).
    search_mm : float or None, mm
        Rays end here (default ``1.5 × max_mm``); hits in (max_mm, search_mm] are clamped,
        farther ones count as missing.
    fill : {"nearest", "mean"}
        Missing faces take the value of the nearest face (by centroid) that has one, or the
        area-weighted mean of the measured faces.
    direction : (3,) float, optional
        One ray direction for every face (into the bone; normalised): a column's length along it,
        e.g. a meniscus's height straight down to its base, instead of the depth along −n.

    Returns
    -------
    ThicknessResult

    Raises
    ------
    InputError
        Bad clamp; no ray hits at all (wrong surfaces or frames); or most hits meet the back
        of the target (its normals point into the bone: pass ``surface.flipped()``).

    Notes
    -----
    A hit counts only on the front of the target (ray direction · target normal < 0). A
    back-side hit means the articular centroid lies inside the bone — where smoothing
    pushed a tapering rim through it — and is treated as missing rather than as a
    bone-thickness.

    Near a rim the ray can leave obliquely and cross the layer lengthwise: on the knee MRI
    0.3 % of the femoral and 3.7 % of the tibial faces measure more than 6 mm, nearly all
    within about 2 mm of the rim. By default (OpenSim-JAM's behaviour) these are clamped to
    ``max_mm``; ``search_mm=max_mm`` counts them as missing (and fills them) instead.
    """
    from articular.geometry.raycast import RayCaster

    if not 0 <= min_mm < max_mm:
        raise InputError(f"min_mm, max_mm: need 0 ≤ min_mm < max_mm, got {min_mm}, {max_mm}")
    search = 1.5 * max_mm if search_mm is None else float(search_mm)
    if search < max_mm:
        raise InputError(f"search_mm: must be ≥ max_mm={max_mm}, got {search}")
    if fill not in ("nearest", "mean"):
        raise InputError(f"fill: expected 'nearest' or 'mean', got {fill!r}")

    if direction is None:
        directions = -articular.face_normals
    else:
        d = np.asarray(direction, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
            raise InputError(f"direction: a non-zero vector of 3 finite numbers, got {direction!r}")
        directions = np.tile(d / np.linalg.norm(d), (articular.n_faces, 1))
    face, dist = RayCaster(subchondral_or_bone).cast(articular.centroids, directions, search)
    hit = face >= 0
    front = np.zeros_like(hit)
    front[hit] = np.einsum(
        "ij,ij->i", directions[hit], subchondral_or_bone.face_normals[face[hit]]
    ) < 0
    n_back = int(np.count_nonzero(hit & ~front))
    if not np.any(hit):
        raise InputError(
            f"{articular.name}: no ray along the inward normal hit {subchondral_or_bone.name!r} "
            f"within {search:g} mm; check that both surfaces are in the same frame and units "
            "and that the articular normals point away from the bone"
        )
    if n_back > np.count_nonzero(front):
        raise InputError(
            f"{subchondral_or_bone.name}: {n_back} of {int(hit.sum())} rays from "
            f"{articular.name!r} hit the back of it; its normals seem to point into the bone — "
            "pass it .flipped() (subchondral and bone normals must point out of the bone)"
        )
    valid = front & (dist <= search)
    measured = np.where(valid, dist, np.nan)
    clamped = valid & ((dist < min_mm) | (dist > max_mm))
    value = np.where(valid, np.clip(dist, min_mm, max_mm), np.nan)
    missing = ~valid
    thickness = fill_missing_thickness(
        articular.centroids, value, missing, areas_mm2=articular.areas, method=fill
    )
    if np.any(missing):
        log.info(
            "%s: %d of %d faces without thickness (%d back-side hits), filled by %s",
            articular.name, int(missing.sum()), len(missing), n_back, fill,
        )
    return ThicknessResult(
        thickness, measured, missing, clamped, articular.areas.copy(), float(min_mm),
        float(max_mm), fill,
    )


def fill_missing_thickness(
    centroids: np.ndarray,
    thickness_mm: np.ndarray,
    missing: np.ndarray,
    *,
    areas_mm2: np.ndarray | None = None,
    method: Fill = "nearest",
) -> np.ndarray:
    """Fill missing thickness values.

    Parameters
    ----------
    centroids : (m, 3) float, mm
        Face centroids.
    thickness_mm : (m,) float, mm
        Values; entries where ``missing`` are ignored (may be NaN).
    missing : (m,) bool
    areas_mm2 : (m,) float or None, mm²
        Weights of the mean (``method="mean"``); equal weights when omitted.
    method : {"nearest", "mean"}
        ``"nearest"``: value of the nearest face centroid (Euclidean) that is not missing;
        ``"mean"``: the (area-weighted) mean of the faces that are not missing.

    Returns
    -------
    (m,) float, mm
        A new array without NaN.
    """
    missing = np.asarray(missing, bool)
    out = np.array(thickness_mm, dtype=float)
    good = ~missing
    if not np.any(good):
        raise InputError("thickness_mm: every face is missing; there is nothing to fill from")
    if not np.any(missing):
        return out
    if method == "nearest":
        _, idx = cKDTree(centroids[good]).query(centroids[missing])
        out[missing] = out[good][idx]
    elif method == "mean":
        w = None if areas_mm2 is None else np.asarray(areas_mm2)[good]
        out[missing] = np.average(out[good], weights=w)
    else:
        raise InputError(f"method: expected 'nearest' or 'mean', got {method!r}")
    return out


# --- variants: uniform and generic cartilage ---------------------------------------------
def face_thickness(thickness_mm, n_faces: int, name: str, max_mm: float) -> np.ndarray:
    """(n_faces,) cartilage thickness (mm) from one value or one per face, each in (0, ``max_mm``]; else an
    :class:`InputError` naming ``name``, the shape and the range found."""
    t = np.asarray(thickness_mm, float)
    t = np.full(n_faces, float(t)) if t.ndim == 0 else t
    if t.shape != (n_faces,) or not np.all(np.isfinite(t)) or np.any(t <= 0) or np.any(t > max_mm):
        raise InputError(f"{name}: cartilage thickness must be one value in (0, {max_mm:g}] mm or one per face "
                         f"({n_faces}), got shape {t.shape}, range {np.nanmin(t) if t.size else 'n/a'}–"
                         f"{np.nanmax(t) if t.size else 'n/a'} mm")
    return t


def uniform_thickness(
    thickness: ThicknessResult | np.ndarray, *, areas_mm2: np.ndarray | None = None
) -> np.ndarray:
    """The "uniform cartilage" thickness: the area-weighted mean on every face.

    Parameters
    ----------
    thickness : ThicknessResult or (m,) float, mm
    areas_mm2 : (m,) float or None, mm²
        Face areas; required for a plain array (a ThicknessResult carries its own).

    Returns
    -------
    (m,) float, mm
        Every entry equal to ``Σ aᵢ hᵢ / Σ aᵢ``.
    """
    if isinstance(thickness, ThicknessResult):
        h, a = thickness.thickness_mm, thickness.areas_mm2
    else:
        h = as_array(thickness, name="thickness", shape=(None,), positive=True)
        if areas_mm2 is None:
            raise InputError(
                "areas_mm2: required with a plain thickness array (pass surface.areas), or "
                "pass the ThicknessResult itself"
            )
        a = as_array(areas_mm2, name="areas_mm2", shape=(len(h),), nonnegative=True)
    return np.full(len(h), float(np.average(h, weights=a)))


@dataclass(frozen=True, eq=False)
class UniformCartilage:
    """A cartilage layer of constant thickness.

    Attributes
    ----------
    articular : Surface
        Articular surface (normals towards the joint).
    subchondral : Surface
        Bonded surface (normals out of the bone), ``thickness_mm`` below ``articular``.
    thickness_mm : (m,) float, mm
        Per articular face, all equal to ``mean_mm``.
    mean_mm : float, mm
    """

    articular: Surface
    subchondral: Surface
    thickness_mm: np.ndarray
    mean_mm: float


def uniform_cartilage(
    articular: Surface,
    thickness: ThicknessResult | np.ndarray,
    *,
    subchondral: Surface | None = None,
) -> UniformCartilage:
    """The SPEC §3 "uniform cartilage" variant of a cartilage layer.

    Parameters
    ----------
    articular : Surface
        Measured articular surface (normals towards the joint).
    thickness : ThicknessResult or (m,) float, mm
        Its per-face thickness (areas taken from ``articular`` for a plain array).
    subchondral : Surface or None
        The subchondral surface (normals out of the bone). When given, the new layer is
        lofted from the bone: the articular surface is the subchondral surface offset by the
        mean thickness along its vertex normals (the source studies' construction; the
        contact geometry changes). When omitted, the measured articular surface is kept and
        only the thickness becomes uniform (the contact geometry is unchanged; the
        subchondral surface returned is the articular one offset inwards).

    Returns
    -------
    UniformCartilage
    """
    h = thickness.thickness_mm if isinstance(thickness, ThicknessResult) else thickness
    h = as_array(h, name="thickness", shape=(None,), positive=True)
    if len(h) != articular.n_faces:
        raise InputError(
            f"thickness: has {len(h)} values, articular {articular.name!r} has "
            f"{articular.n_faces} faces"
        )
    mean = float(uniform_thickness(h, areas_mm2=articular.areas)[0])
    if subchondral is None:
        sub = offset_surface(articular, -mean, name=f"{articular.name}:uniform-subchondral")
        return UniformCartilage(articular, sub, np.full(articular.n_faces, mean), mean)
    new = offset_surface(subchondral, mean, name=f"{subchondral.name}:uniform-articular")
    return UniformCartilage(new, subchondral, np.full(new.n_faces, mean), mean)


def vertex_normals(surface: Surface) -> np.ndarray:
    """(n, 3) float: unit vertex normals, the area-weighted mean of the adjacent face normals."""
    n = np.zeros_like(surface.vertices)
    weighted = surface.face_normals * surface.areas[:, None]
    for j in range(3):
        np.add.at(n, surface.faces[:, j], weighted)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def offset_surface(
    surface: Surface, distance_mm: float | np.ndarray, *, name: str | None = None
) -> Surface:
    """The surface moved along its vertex normals.

    Parameters
    ----------
    surface : Surface
    distance_mm : float or (n,) float, mm
        Offset per vertex (positive along the normal).
    name : str or None

    Returns
    -------
    Surface
        Same connectivity. Offsets larger than the local radius of curvature on the concave
        side fold the surface; keep them below it.
    """
    d = np.broadcast_to(np.asarray(distance_mm, float), (len(surface.vertices),))
    v = surface.vertices + vertex_normals(surface) * d[:, None]
    return Surface(v, surface.faces, name or surface.name, check=False)


@dataclass(frozen=True, eq=False)
class TransplantResult:
    """Thickness of a source cartilage mapped onto a target surface (generic cartilage).

    Attributes
    ----------
    thickness_mm : (m,) float, mm
        Per target face. Never NaN.
    pose : (4, 4) float
        Rigid transform applied to the source (source frame → target frame).
    rms_mm : float, mm
        Root-mean-square distance of the target face centroids to the nearest aligned source
        centroid, over the matched faces — the residual of the alignment.
    matched : (m,) bool
        Target faces whose nearest aligned source centroid is within ``max_match_mm``;
        the others took the value of the nearest matched target face.
    icp_iterations : int
        Iterations of the alignment (0 when ``pose`` was given and ``icp=False``).
    """

    thickness_mm: np.ndarray
    pose: np.ndarray
    rms_mm: float
    matched: np.ndarray
    icp_iterations: int

    @property
    def n_unmatched(self) -> int:
        return int(np.count_nonzero(~self.matched))


def transplant_cartilage(
    source_articular: Surface,
    source_thickness: ThicknessResult | np.ndarray,
    target: Surface,
    *,
    pose: np.ndarray | None = None,
    icp: bool = True,
    max_iterations: int = 50,
    max_match_mm: float = 3.0,
) -> TransplantResult:
    """The SPEC §3 "generic cartilage" variant: another subject's thickness on this geometry.

    The source articular surface is aligned rigidly to the target, then every target face
    takes the thickness of the nearest aligned source face (by centroid).

    Parameters
    ----------
    source_articular : Surface
        The other subject's articular surface (mm, its own frame).
    source_thickness : ThicknessResult or (m_src,) float, mm
        Its per-face thickness.
    target : Surface
        This subject's articular (or subchondral) surface, mm. To loft a new layer from
        this subject's bone, offset its subchondral surface by the returned thickness
        (:func:`offset_surface`, per-vertex values).
    pose : (4, 4) float or None
        Rigid source → target transform. ``None``: start from the translation that matches
        the area-weighted centroids.
    icp : bool
        Refine the pose by trimmed point-to-point ICP (Besl & McKay 1992) on the face
        centroids, pairs farther than ``max_match_mm`` ignored after the first iterations.
    max_iterations : int
        ICP iteration limit (stops earlier when the RMS changes by < 1e-6 mm).
    max_match_mm : float, mm
        Target faces farther than this from the aligned source are "unmatched".

    Returns
    -------
    TransplantResult

    References
    ----------
    Besl P.J., McKay N.D. (1992) A method for registration of 3-D shapes. IEEE Trans.
    Pattern Anal. Mach. Intell. 14(2), 239–256. doi:10.1109/34.121791
    """
    h = (
        source_thickness.thickness_mm
        if isinstance(source_thickness, ThicknessResult)
        else as_array(source_thickness, name="source_thickness", shape=(None,), positive=True)
    )
    if len(h) != source_articular.n_faces:
        raise InputError(
            f"source_thickness: has {len(h)} values, source_articular "
            f"{source_articular.name!r} has {source_articular.n_faces} faces"
        )
    if max_match_mm <= 0:
        raise InputError(f"max_match_mm: must be > 0, got {max_match_mm}")
    src = source_articular.centroids
    dst = target.centroids
    if pose is None:
        T = np.eye(4)
        T[:3, 3] = np.average(dst, axis=0, weights=target.areas) - np.average(
            src, axis=0, weights=source_articular.areas
        )
    else:
        T = as_pose(pose, name="pose")
    iterations = 0
    if icp:
        T, iterations = rigid_icp(
            src, dst, T, weights=source_articular.areas, max_iterations=max_iterations,
            trim_mm=max_match_mm,
        )
    moved = src @ T[:3, :3].T + T[:3, 3]
    dist, idx = cKDTree(moved).query(dst)
    matched = dist <= max_match_mm
    if not np.any(matched):
        raise InputError(
            f"{target.name}: no face lies within max_match_mm={max_match_mm:g} of the aligned "
            f"source {source_articular.name!r} (nearest {dist.min():.3g} mm); give an initial "
            "pose or check that both are the same joint surface in mm"
        )
    value = np.where(matched, h[idx], np.nan)
    thickness = fill_missing_thickness(dst, value, ~matched, method="nearest")
    rms = float(np.sqrt(np.mean(dist[matched] ** 2)))
    return TransplantResult(thickness, T, rms, matched, iterations)
