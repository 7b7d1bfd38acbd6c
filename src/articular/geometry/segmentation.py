"""Label map → closed triangle surface in millimetres (marching cubes, smoothing, decimation).

The pipeline of :func:`extract_label` (and its short form :func:`label_surface`):

1. binary mask of one label; with ``keep="largest"`` only its largest 26-connected voxel
   component (internal cavities are kept: a spherical shell gives an outer and an inner sheet);
2. crop to the mask's bounding box, pad by one background voxel on every side (so the surface
   is closed even where the label touches the edge of the volume) and run marching cubes
   (scikit-image, Lewiner, iso-level 0.5 of the 0/1 mask);
3. vertices mapped through the label map's affine to mm; the orientation is fixed by the
   signed enclosed volume (an affine with det < 0 mirrors the grid and reverses every
   triangle: we flip all faces whenever the volume comes out negative), so normals point
   *out of* the labelled tissue;
4. Taubin λ|μ smoothing (volume-preserving to first order, unlike plain Laplacian smoothing),
   then quadric-error decimation to ``target_faces`` (fast-simplification), then cleanup
   (duplicate/fin faces, zero-area faces, non-manifold vertices split);
5. checks: the surface is a closed 2-manifold with every edge shared by exactly two faces and
   its enclosed volume is within ``volume_tolerance`` of the voxel volume
   (number of voxels × voxel volume).

Guarantee
---------
The returned surface is closed, 2-manifold, outward oriented, free of zero-area faces, and
encloses ``(1 ± volume_tolerance) × n_voxels × voxel_volume`` (default 2 %); otherwise an
:class:`~articular.errors.InputError` names the label, the volumes and the parameters to
change. On the knee MRI the femoral cartilage (127,311 voxels, 11,846 mm³) loses 0.20 % in
marching cubes (it cuts voxel corners) and 0.02 % more in 10 Taubin iterations and decimation
to 30,000 faces; the tibial cartilage labels lose 0.27 %, the bones < 0.01 %.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from articular.errors import InputError
from articular.geometry.surface import DEGENERATE_AREA_MM2, Surface

if TYPE_CHECKING:  # the container lives with its reader; numerics only use its arrays
    from articular.io.labelmap import LabelMap

log = logging.getLogger(__name__)

#: fast-simplification keeps its mesh in the C++ library's global state and releases the GIL: two decimations
#: on two threads (``in_background``, ``ARTICULAR_THREADS``) corrupt each other — measured, 19 of 20 concurrent
#: pairs of spheres came back with other volumes, and the MRI femur once lost 29 % of its volume in CI. One
#: decimation at a time, whichever thread asks.
_DECIMATION_LOCK = threading.Lock()

Keep = Literal["largest", "all"]

#: Default bound on |enclosed volume / voxel volume − 1| after smoothing and decimation.
VOLUME_TOLERANCE = 0.02
#: Taubin pass-band parameters (λ > 0 shrinks, μ < −λ re-inflates); Taubin 1995's usual pair.
TAUBIN_LAMBDA = 0.5
TAUBIN_MU = -0.53


@dataclass(frozen=True, eq=False)
class LabelSurface:
    """A label's surface with the volume bookkeeping of its extraction.

    Attributes
    ----------
    surface : Surface
        Closed, outward-oriented 2-manifold in mm.
    label : int
        The label value.
    n_voxels : int
        Voxels of the label that the surface encloses (after ``keep``).
    voxel_volume_mm3 : float
        ``n_voxels × voxel volume``, mm³ — the reference volume.
    marching_cubes_volume_mm3 : float
        Enclosed volume straight after marching cubes, mm³.
    volume_mm3 : float
        Enclosed volume of the returned surface, mm³.
    n_components_dropped : int
        Voxel components of the label left out by ``keep="largest"``.
    """

    surface: Surface
    label: int
    n_voxels: int
    voxel_volume_mm3: float
    marching_cubes_volume_mm3: float
    volume_mm3: float
    n_components_dropped: int

    @property
    def volume_change(self) -> float:
        """Relative change of the enclosed volume against the voxel volume (−0.003 = −0.3 %)."""
        return self.volume_mm3 / self.voxel_volume_mm3 - 1.0


def label_surface(
    label_map: LabelMap,
    label: int,
    *,
    smoothing_iterations: int = 10,
    target_faces: int | None = None,
    face_area_mm2: float | None = None,
    keep: Keep = "largest",
    volume_tolerance: float = VOLUME_TOLERANCE,
    name: str | None = None,
) -> Surface:
    """Closed surface (mm, outward normals) of one label of a label map.

    Parameters
    ----------
    label_map : LabelMap
        Integer voxel grid and its voxel-index → mm affine (:func:`articular.io.read_label_map`).
    label : int
        The label value to extract.
    smoothing_iterations : int
        Taubin λ|μ iterations (0 = the raw marching-cubes staircase, whose face normals are
        axis-aligned and useless for thickness rays). 10 removes the staircase of a 0.7 mm
        slice spacing (normal scatter ≈10°; thickness of a voxelised 2.5 mm shell +0.07 mm on
        average) while changing the volume by < 0.1 %; more iterations lower the normal
        scatter slowly and inflate slightly (+0.6 % at 50).
    target_faces : int or None
        Decimate to about this many faces (quadric error); ``None`` keeps all faces.
    face_area_mm2 : float or None, mm²
        Alternatively, decimate to faces of about this mean area (the same resolution for
        several labels). At most one of ``target_faces`` and ``face_area_mm2``.
    keep : {"largest", "all"}
        Keep the largest 26-connected voxel component of the label, or every component.
    volume_tolerance : float
        Largest accepted |enclosed volume / (voxels × voxel volume) − 1|.
    name : str or None
        Surface name (default ``"<file stem>:label<label>"``).

    Returns
    -------
    Surface
        Closed, 2-manifold, outward-oriented surface in the label map's frame (mm).

    Raises
    ------
    InputError
        The label does not occur in the map (the message lists the labels present), or the
        volume guarantee fails (fewer smoothing iterations or more faces fix it).

    See Also
    --------
    extract_label : the same, returning the volume bookkeeping too.
    """
    return extract_label(
        label_map,
        label,
        smoothing_iterations=smoothing_iterations,
        target_faces=target_faces,
        face_area_mm2=face_area_mm2,
        keep=keep,
        volume_tolerance=volume_tolerance,
        name=name,
    ).surface


def check_labels(label_map: LabelMap, labels: list[int] | tuple[int, ...]) -> None:
    """Refuse, before any surface is extracted, a background label or one that is absent.

    Raises
    ------
    InputError
        Naming every bad label and the labels present.
    """
    present = label_map.present_labels()
    bad = [("label 0 is the background" if lab == 0 else f"label {lab} does not occur")
           for lab in labels if lab == 0 or lab not in present]
    if bad:
        raise InputError(f"{label_map.source}: " + "; ".join(bad) + f"; labels present: {present}")


def check_extraction_options(*, keep: str = "largest", smoothing_iterations: int = 10,
                             target_faces: int | None = None, face_area_mm2: float | None = None) -> None:
    """Refuse bad :func:`extract_label` options before any label map is read or surface made."""
    if keep not in ("largest", "all"):
        raise InputError(f"keep: expected 'largest' or 'all', got {keep!r}")
    if not 0 <= smoothing_iterations <= 1000:
        raise InputError(f"smoothing_iterations (--smoothing): expected 0–1000 Taubin iterations, got "
                         f"{smoothing_iterations} (10 is the default; hundreds already round a cartilage layer)")
    if target_faces is not None and target_faces < 4:
        raise InputError(f"target_faces: must be ≥ 4 (a tetrahedron) or None, got {target_faces}")
    if face_area_mm2 is not None:
        if target_faces is not None:
            raise InputError("target_faces, face_area_mm2: give at most one of them")
        if not face_area_mm2 > 0:
            raise InputError(f"face_area_mm2: must be > 0, got {face_area_mm2}")


def _holds_every_corner(mask: np.ndarray) -> bool:
    """Whether ``mask`` holds all eight corner voxels of its 3-D grid (as a background does)."""
    return bool(mask[np.ix_(*[(0, n - 1) for n in mask.shape])].all())


def extract_label(
    label_map: LabelMap,
    label: int,
    *,
    smoothing_iterations: int = 10,
    target_faces: int | None = None,
    face_area_mm2: float | None = None,
    keep: Keep = "largest",
    volume_tolerance: float = VOLUME_TOLERANCE,
    name: str | None = None,
) -> LabelSurface:
    """Like :func:`label_surface`, returning a :class:`LabelSurface` with the volumes."""
    check_extraction_options(keep=keep, smoothing_iterations=smoothing_iterations, target_faces=target_faces,
                             face_area_mm2=face_area_mm2)
    source = label_map.source
    stem = label_map.path.name.split(".")[0] if label_map.path is not None else "labelmap"
    name = name or f"{stem}:label{label}"

    if label == 0:
        raise InputError(
            f"{source}: label 0 is the background of a label map (NRRD / NIfTI segmentations); "
            f"extract a structure's label instead: labels present {label_map.present_labels()}"
        )
    mask = np.asarray(label_map.labels) == label
    n_all = int(np.count_nonzero(mask))
    if n_all == 0:
        raise InputError(
            f"{source}: label {label} does not occur in the label map; labels present: "
            f"{label_map.present_labels()}"
        )
    if _holds_every_corner(mask) and n_all > 0.5 * mask.size:
        raise InputError(
            f"{source}: label {label} fills {100 * n_all / mask.size:.0f} % of the volume and all eight corners "
            "of the grid: that is background, not a structure; extract a structure's label (labels present "
            f"{label_map.present_labels()})"
        )
    mask, n_dropped = _select_components(mask, keep)
    n_voxels = int(np.count_nonzero(mask))
    reference = n_voxels * label_map.voxel_volume_mm3

    vertices, faces = mask_marching_cubes(mask, label_map.affine)
    v_mc = signed_volume(vertices, faces)
    if v_mc < 0:
        faces = faces[:, ::-1]
        v_mc = -v_mc

    if smoothing_iterations:
        vertices = taubin_smooth(vertices, faces, smoothing_iterations)
    if face_area_mm2 is not None:
        t = vertices[faces]
        area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
        target_faces = max(4, int(np.ceil(area / face_area_mm2)))
    if target_faces is not None and target_faces < len(faces):
        vertices, faces = decimate_closed(vertices, faces, target_faces, name=name)
    vertices, faces = clean_closed_mesh(vertices, faces)
    _require_closed_manifold(faces, name)

    volume = signed_volume(vertices, faces)
    change = volume / reference - 1.0
    log.info(
        "%s: %d faces, %.1f mm³ (voxels %.1f mm³, marching cubes %+.2f %%, final %+.2f %%)",
        name, len(faces), volume, reference, 100 * (v_mc / reference - 1), 100 * change,
    )
    if abs(change) > volume_tolerance:
        raise InputError(
            f"{name}: enclosed volume {volume:.1f} mm³ differs by {100 * change:+.2f} % from the "
            f"voxel volume {reference:.1f} mm³ ({n_voxels} voxels; marching cubes gave "
            f"{v_mc:.1f} mm³), beyond volume_tolerance={volume_tolerance:g}; use fewer "
            f"smoothing_iterations (got {smoothing_iterations}) or a larger target_faces (got "
            f"{target_faces}), or raise volume_tolerance for very small labels"
        )
    # closed, manifold and free of zero-area faces was checked above (faster than check=True)
    surface = Surface(vertices, faces, name, check=False)
    return LabelSurface(surface, int(label), n_voxels, reference, v_mc, volume, n_dropped)


# --- steps, as pure functions on arrays -----------------------------------------------------
def _select_components(mask: np.ndarray, keep: Keep) -> tuple[np.ndarray, int]:
    if keep == "all":
        return mask, 0
    lo, hi = mask_bounding_box(mask)
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    components, n = ndimage.label(mask[box], structure=np.ones((3, 3, 3), bool))
    if n <= 1:
        return mask, 0
    sizes = np.bincount(components.ravel())
    sizes[0] = 0
    out = np.zeros_like(mask)
    out[box] = components == int(np.argmax(sizes))
    return out, n - 1


def mask_bounding_box(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index bounds ``lo`` (inclusive) and ``hi`` (exclusive) of the true voxels of a mask."""
    lo, hi = [], []
    for axis in range(mask.ndim):
        other = tuple(a for a in range(mask.ndim) if a != axis)
        hit = np.flatnonzero(np.any(mask, axis=other))
        lo.append(hit[0])
        hi.append(hit[-1] + 1)
    return np.array(lo), np.array(hi)


def mask_marching_cubes(mask: np.ndarray, affine: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Marching cubes of a boolean voxel mask, in mm.

    Parameters
    ----------
    mask : (ni, nj, nk) bool
        Voxels inside the object.
    affine : (4, 4) float
        Voxel index → mm.

    Returns
    -------
    vertices : (n, 3) float, mm
    faces : (m, 3) int
        Orientation as produced (fix it with :func:`signed_volume`).

    Notes
    -----
    The mask is cropped to its bounding box and padded with one background voxel on each
    side, so the iso-surface at 0.5 is closed; it runs half-way between inside and outside
    voxel centres.
    """
    from skimage.measure import marching_cubes

    lo, hi = mask_bounding_box(mask)
    sub = mask[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
    grid = np.pad(sub, 1).astype(np.float32)
    verts, faces, _, _ = marching_cubes(grid, 0.5, method="lewiner", allow_degenerate=False)
    ijk = verts.astype(float) + (lo - 1)
    vertices = ijk @ affine[:3, :3].T + affine[:3, 3]
    return vertices, faces.astype(np.int64)


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume (mm³) of a closed mesh; negative when its normals point inwards."""
    t = vertices[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def taubin_smooth(
    vertices: np.ndarray,
    faces: np.ndarray,
    iterations: int,
    *,
    lamb: float = TAUBIN_LAMBDA,
    mu: float = TAUBIN_MU,
) -> np.ndarray:
    """Taubin λ|μ smoothing with the uniform (umbrella) Laplacian.

    Parameters
    ----------
    vertices : (n, 3) float, mm
    faces : (m, 3) int
    iterations : int
        Each iteration is one shrinking step (λ) and one inflating step (μ).
    lamb, mu : float
        Pass-band pair (λ > 0, μ < −λ).

    Returns
    -------
    (n, 3) float, mm
        Smoothed vertices (the input is not modified).

    References
    ----------
    Taubin G. (1995) A signal processing approach to fair surface design. SIGGRAPH '95,
    351–358. doi:10.1145/218380.218473
    """
    n = len(vertices)
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    e = np.concatenate([e, e[:, ::-1]])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    adj.data[:] = 1.0  # each neighbour once, however many faces share the edge
    degree = np.asarray(adj.sum(axis=1)).ravel()
    degree[degree == 0] = 1.0
    x = np.array(vertices, dtype=float)
    for _ in range(iterations):
        for factor in (lamb, mu):
            x = x + factor * (adj @ x / degree[:, None] - x)
    return x


def decimate_closed(
    vertices: np.ndarray,
    faces: np.ndarray,
    target_faces: int,
    *,
    name: str = "surface",
    attempts: int = 6,
) -> tuple[np.ndarray, np.ndarray]:
    """Quadric-error decimation that returns a closed 2-manifold or raises.

    Fast-simplification occasionally leaves a fin (two coincident faces of opposite
    orientation) where two sheets of the surface nearly touch; :func:`clean_closed_mesh`
    removes those. When that is not enough the target is nudged (±2 %, ±5 %, ±10 %) and the
    decimation repeated.
    """
    import fast_simplification

    factors = [1.0, 1.02, 0.98, 1.05, 0.95, 1.10, 0.90][:attempts]
    for factor in factors:
        count = int(round(target_faces * factor))
        if count >= len(faces):
            return vertices, faces
        with _DECIMATION_LOCK:                   # not thread-safe (_DECIMATION_LOCK)
            v, f = fast_simplification.simplify(     # writable copies: it refuses a read-only (Surface's) array
                np.array(vertices, dtype=np.float64, order="C"),
                np.array(faces, dtype=np.int32, order="C"),
                target_count=count,
            )
        v, f = clean_closed_mesh(np.asarray(v, float), np.asarray(f, np.int64))
        if len(f) and _is_closed_manifold(f):
            return v, f
        log.debug("%s: decimation to %d faces was not manifold; retrying", name, count)
    raise InputError(
        f"{name}: decimation to about {target_faces} faces did not give a closed 2-manifold "
        f"in {len(factors)} attempts; use a larger target_faces (input had {len(faces)} faces)"
    )


def clean_closed_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove repeated-index, zero-area and duplicate (fin) faces; split pinched vertices.

    Parameters
    ----------
    vertices : (n, 3) float, mm
    faces : (m, 3) int

    Returns
    -------
    vertices : (n', 3) float, mm
        Unused vertices dropped; a vertex where two surface sheets touch is duplicated once
        per sheet (see :func:`split_pinched_vertices`).
    faces : (m', 3) int
    """
    f = np.asarray(faces, np.int64)
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    t = vertices[f]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    f = f[area > DEGENERATE_AREA_MM2]
    # faces on the same three vertices: an even number of copies is a zero-volume fin (drop
    # them all), an odd number keeps one copy
    sf = np.sort(f, axis=1)
    n = int(f.max()) + 1 if len(f) else 1
    key = (sf[:, 0] * n + sf[:, 1]) * n + sf[:, 2]
    _, first, inverse, counts = np.unique(
        key, return_index=True, return_inverse=True, return_counts=True
    )
    keep = np.zeros(len(f), bool)
    keep[first] = True
    keep &= counts[inverse.ravel()] % 2 == 1
    f = f[keep]
    if len(f) == 0:
        return vertices[:0], f
    used, remap = np.unique(f, return_inverse=True)
    return split_pinched_vertices(vertices[used], remap.reshape(-1, 3))


def split_pinched_vertices(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Give every vertex a single fan of faces: split vertices where sheets touch.

    Corners of two faces that share a manifold edge (used by exactly two faces) and a vertex
    of that edge are joined; each connected group of corners becomes one vertex. A
    2-manifold comes back unchanged; a vertex where two sheets touch is duplicated (same
    position) once per sheet.

    Parameters
    ----------
    vertices : (n, 3) float, mm
    faces : (m, 3) int

    Returns
    -------
    vertices : (n', 3) float, mm
    faces : (m, 3) int
    """
    m = len(faces)
    fidx = np.repeat(np.arange(m), 3)
    j = np.tile(np.arange(3), m)
    a = faces[fidx, j]
    b = faces[fidx, (j + 1) % 3]
    ca = 3 * fidx + j
    cb = 3 * fidx + (j + 1) % 3
    key = np.minimum(a, b) * (int(faces.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.r_[True, ks[1:] != ks[:-1]]
    run_len = np.diff(np.r_[np.flatnonzero(start), len(ks)])
    pair = np.flatnonzero(start)[run_len == 2]
    h1, h2 = order[pair], order[pair + 1]
    same = a[h1] == a[h2]  # an inconsistently oriented neighbour still pairs by vertex
    src = np.concatenate([ca[h1], cb[h1]])
    dst = np.concatenate([np.where(same, ca[h2], cb[h2]), np.where(same, cb[h2], ca[h2])])
    graph = coo_matrix((np.ones(len(src)), (src, dst)), shape=(3 * m, 3 * m))
    n_groups, group = connected_components(graph, directed=False)
    if n_groups == len(np.unique(faces)):
        return vertices, faces
    origin = np.empty(n_groups, np.int64)
    origin[group] = faces.ravel()
    return vertices[origin], group.reshape(-1, 3).astype(np.int64)


def connected_face_components(faces: np.ndarray, face_mask: np.ndarray | None = None) -> np.ndarray:
    """Label faces by connected component of the edge adjacency.

    Parameters
    ----------
    faces : (m, 3) int
    face_mask : (m,) bool or None
        Only faces where true take part (others get label −1); two selected faces are
        connected when they share an edge.

    Returns
    -------
    (m,) int
        Component label per face, −1 outside ``face_mask``.
    """
    m = len(faces)
    sel = np.ones(m, bool) if face_mask is None else np.asarray(face_mask, bool)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(m), 3)
    ok = sel[owner]
    edges, owner = edges[ok], owner[ok]
    labels = np.full(m, -1, np.int64)
    if len(owner) == 0:
        return labels
    n_v = int(faces.max()) + 1
    _, inverse = np.unique(edges[:, 0] * n_v + edges[:, 1], return_inverse=True)
    inverse = inverse.ravel()
    # face–edge incidence; faces sharing an edge end up in one component
    n_e = int(inverse.max()) + 1
    graph = coo_matrix((np.ones(len(owner)), (owner, m + inverse)), shape=(m + n_e, m + n_e))
    _, comp = connected_components(graph, directed=False)
    idx = np.flatnonzero(sel)
    _, labels[idx] = np.unique(comp[idx], return_inverse=True)
    return labels


def edge_counts(faces: np.ndarray) -> np.ndarray:
    """How many faces use each undirected edge ((k,) int; fast integer-key version)."""
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    key = np.minimum(e[:, 0], e[:, 1]) * (int(faces.max()) + 1) + np.maximum(e[:, 0], e[:, 1])
    return np.unique(key, return_counts=True)[1]


def _is_closed_manifold(faces: np.ndarray) -> bool:
    return bool(np.all(edge_counts(faces) == 2))


def _require_closed_manifold(faces: np.ndarray, name: str) -> None:
    if len(faces) == 0:
        raise InputError(f"{name}: no faces left after removing degenerate ones")
    counts = edge_counts(faces)
    if not np.all(counts == 2):
        open_edges = int(np.count_nonzero(counts == 1))
        nonmanifold = int(np.count_nonzero(counts > 2))
        raise InputError(
            f"{name}: the extracted surface is not a closed 2-manifold ({open_edges} open and "
            f"{nonmanifold} non-manifold edges); try a larger target_faces or "
            "smoothing_iterations=0"
        )
