"""Cartilage layers as quadratic wedges: the articular surface extruded through its thickness.

Cartilage is a thin shell (2–3 mm on 30–60 mm joints). A free tetrahedral mesher needs edges
shorter than a third of the thickness everywhere to put three elements through it (fTetWild on
one MRI tibial compartment: 41 k tets at 0.8 mm edges, 17 s, every tet returned inverted;
docs/fe3d.md), while the contact only needs the articular surface resolved. Extruding the
articular triangles along the thickness gives exactly ``layers`` elements through the
cartilage everywhere, with the in-plane size of the surface mesh — the layered meshes of
cartilage FE studies.

:func:`extrude_layer` takes the articular surface (triangles, outward normals pointing into the
joint), a thickness per vertex and a direction per vertex (into the bone; default −the vertex
normal), and returns C3D15 wedges: level 0 is the bone side, level ``layers`` the articular
surface. Node sets ``bone`` (level 0) and ``articular`` (the top); face set ``articular``
(the top wedges' ``S2``). CalculiX's C3D15 node order: corners 1–3 of the lower triangle,
4–6 of the upper, mid-edges 7–9 (1-2, 2-3, 3-1) and 10–12 (4-5, 5-6, 6-4) of the triangles,
13–15 on the vertical edges (1-4, 2-5, 3-6).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from articular.errors import InputError

__all__ = ["LayerMesh", "articular_normals", "extrude_layer", "extrude_surface", "vertex_thickness",
           "MAX_DROPPED_FRACTION", "STRATA_MIN_AREA_RATIO", "STRATA_MIN_SCALE"]

#: Faces that still fold after the thinning rounds are left out up to this fraction of the
#: surface (creases of a rough rim: 5 of 2452 on the MRI's medial tibial cartilage); more is an error.
MAX_DROPPED_FRACTION = 0.01

#: Bone strata are made shallower where they fold, to no less than this fraction of the depth asked for;
#: a bone that only fits at less is an error (the user asked for a bone the surface cannot hold).
STRATA_MIN_SCALE = 0.5

#: A bone wedge whose deep triangle has shrunk below this fraction of its articular triangle's area counts as
#: collapsed (its scaled Jacobian tends to 0: 0.007 on the finger DIP head's groove before this rule; with it and
#: 1 mm of bone, 0.099 at worst and 8 % of those cancellous wedges below SPEC §5.2's 0.2).
STRATA_MIN_AREA_RATIO = 0.3


@dataclass(frozen=True)
class LayerMesh:
    """Wedge mesh of a cartilage layer (mm).

    Attributes
    ----------
    nodes_mm : (n, 3) float
    elements : (m, 15) int
        0-based C3D15 connectivity (module docstring).
    node_sets : dict
        ``bone``, ``articular``.
    face_sets : dict
        ``articular``: (element indices, CalculiX face 2).
    thickness_mm : (k,) float
        The thickness used at each surface vertex (after ``min_thickness_mm``).
    clipped : int
        Vertices whose thickness was raised to ``min_thickness_mm``.
    layers : int
    thinned : int
        Vertices whose thickness was reduced to unfold a wedge (``extrude_layer``).
    kept_faces, kept_vertices : (k,) int
        The input faces and vertices the mesh holds (faces on a crease of the surface that
        fold whatever the thickness are left out, ``dropped_faces`` of them); ``thickness_mm`` is per
        kept vertex, and the top wedges follow ``kept_faces``' order.
    element_sets : dict
        ``cartilage`` and each bone stratum's name → its element indices (``extrude_layer``'s ``strata``).
        With strata, node set ``bone`` is the deepest level and ``subchondral`` the cartilage's bone side.
    strata_thinned : int
        Vertices where the deepest bone stratum was made shallower to unfold it (``extrude_layer``).
    """

    nodes_mm: np.ndarray
    elements: np.ndarray
    node_sets: dict
    face_sets: dict
    thickness_mm: np.ndarray
    clipped: int
    layers: int
    thinned: int = 0
    kept_faces: np.ndarray | None = None
    kept_vertices: np.ndarray | None = None
    dropped_faces: int = 0
    element_sets: dict = field(default_factory=dict)
    strata_thinned: int = 0


def extrude_surface(surface, face_thickness_mm: np.ndarray, *, layers: int = 3, name: str = "cartilage",
                    strata: tuple = (), direction=None) -> "LayerMesh":
    """:func:`extrude_layer` of a :class:`~articular.geometry.surface.Surface` whose thickness is given per face
    (as ``geometry`` gives it; taken to the vertices by :func:`vertex_thickness`); ``direction`` (3,): one
    extrusion direction into the bone for every vertex (default: each vertex's −normal, smoothed)."""
    tv = vertex_thickness(surface.faces, len(surface.vertices), face_thickness_mm, surface.areas)
    d = None if direction is None else np.tile(np.asarray(direction, float) / np.linalg.norm(direction),
                                               (len(surface.vertices), 1))
    return extrude_layer(surface.vertices, surface.faces, tv, layers=layers, name=name, strata=strata, direction=d)


def articular_normals(mesh: "LayerMesh") -> np.ndarray:
    """(m, 3) per element of an extruded layer, the unit normal of its column's articular face (pointing out of
    the layer): SPEC §5.2's contact direction, for material axis 1 of cartilage stiffer along it.

    Each column of wedges (one per articular triangle, ``len(top)`` of them, layer by layer in
    :func:`extrude_layer`'s order) takes its top face's normal, not the smoothed extrusion direction (up to
    30° off the face's normal at the MC3 ridge and the rims).
    """
    top, _ = mesh.face_sets["articular"]
    c = np.asarray(mesh.nodes_mm, float)[np.asarray(mesh.elements)[top, 3:6]]
    n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    n_columns = len(top)
    return n[np.arange(len(mesh.elements)) % n_columns]


def vertex_thickness(faces: np.ndarray, n_vertices: int, face_thickness_mm: np.ndarray, face_area_mm2: np.ndarray) -> np.ndarray:
    """Area-weighted mean of the adjacent faces' thickness at each vertex (NaN faces skipped)."""
    t = np.asarray(face_thickness_mm, float)
    w = np.where(np.isfinite(t), np.asarray(face_area_mm2, float), 0.0)
    num = np.zeros(n_vertices)
    den = np.zeros(n_vertices)
    for c in range(3):
        np.add.at(num, faces[:, c], w * np.nan_to_num(t))
        np.add.at(den, faces[:, c], w)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


def _vertex_average(faces: np.ndarray, n: int):
    """The operator that replaces each vertex value by the mean over its edge neighbours and itself."""
    from scipy import sparse

    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2], faces[:, 1], faces[:, 2], faces[:, 0], np.arange(n)])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0], faces[:, 0], faces[:, 1], faces[:, 2], np.arange(n)])
    A = sparse.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    A.data[:] = 1.0                                     # duplicates (shared edges) count once
    return sparse.diags(1.0 / np.asarray(A.sum(axis=1)).ravel()) @ A


def _folded(top: np.ndarray, bottom: np.ndarray, f: np.ndarray, along: np.ndarray | None = None) -> np.ndarray:
    """Faces whose bone-side triangle has turned over relative to the articular one, or whose
    wedge's corner volumes are not all positive. With ``along`` (one extrusion direction for every column)
    "turned over" is seen along it: a steep face over columns of unequal height has a bone-side triangle
    tilted the other way, yet the same orientation seen along the columns."""
    n_top = np.cross(top[f[:, 1]] - top[f[:, 0]], top[f[:, 2]] - top[f[:, 0]])
    n_bottom = np.cross(bottom[f[:, 1]] - bottom[f[:, 0]], bottom[f[:, 2]] - bottom[f[:, 0]])
    if along is None:
        bad = np.einsum("ij,ij->i", n_top, n_bottom) <= 0
    else:
        bad = (n_top @ along) * (n_bottom @ along) <= 0
    from articular.fe.solid3d.deck import corner_volumes

    wedge = np.concatenate([bottom[f], top[f]], axis=1)          # (m, 6, 3): corners 1–3 below, 4–6 above
    return bad | (corner_volumes(wedge, "wedge") <= 0)


def extrude_layer(vertices_mm: np.ndarray, faces: np.ndarray, thickness_mm: np.ndarray, *, layers: int = 3,
                  direction: np.ndarray | None = None, min_thickness_mm: float = 0.2,
                  smoothing_iterations: int = 10, untangle_rounds: int = 30, name: str = "cartilage",
                  strata: tuple = ()) -> LayerMesh:
    """Extrude an articular surface into ``layers`` quadratic wedges through its thickness.

    Parameters
    ----------
    vertices_mm, faces : arrays
        The articular surface: triangles whose right-hand normals point away from the bone.
    thickness_mm : (n,) float
        Thickness at each vertex (mm); NaN is refused (fill it first: ``geometry.cartilage``).
    layers : int
        Elements through the thickness (≥ 1).
    direction : (n, 3) float, optional
        Unit direction from each articular vertex into the bone; default −(vertex normal).
    min_thickness_mm : float
        Thinner vertices (the tapering rim) are given this thickness, counted in ``clipped``.
    smoothing_iterations : int
        Neighbour averages of the extrusion directions and of the thickness before extruding.
        A decimated marching-cubes surface is rough: on the MRI knee at 1.1 mm edges the
        vertex normals of one triangle spread by 8–11° (median) and up to 47°, and 2.5 mm of
        cartilage extruded along them folds 13–25 % of the wedges; the bone side of real
        cartilage is smoother than the articular face's facets.
    untangle_rounds : int
        Where wedges still fold, the thickness at their vertices is reduced by 20 % per
        round and their direction turned half-way back to their own normal (the count is
        ``thinned``). Faces still folded after the last round are left out (``dropped_faces``)
        up to :data:`MAX_DROPPED_FRACTION` of them; more is an error.
    name : str
        For messages.
    strata : sequence of (name, depth_mm, layers)
        Bone beneath the cartilage, outermost first (e.g. ``("cortical", 0.5, 1), ("cancellous", 3.0, 2)``):
        each continues the extrusion by ``depth_mm`` (a number or one per vertex) in ``layers`` wedges
        (``element_sets``). The cartilage keeps its untangled thickness. Where the strata fold or collapse
        (a convex head near or past its centre of curvature, the floor of a groove: a deep triangle below
        :data:`STRATA_MIN_AREA_RATIO` of its articular one), the deepest stratum is made shallower by 20 % per
        round at the folded faces' vertices (``strata_thinned``), for up to ``untangle_rounds`` rounds and to
        no less than :data:`STRATA_MIN_SCALE` of its depth; the outer strata keep theirs. Still folded is an
        error.

    Raises
    ------
    InputError
        Shapes that disagree, NaN or negative thickness, ``layers`` < 1, or an extrusion that
        inverts a wedge (the bone side folding where the surface curves more sharply than
        the thickness: a smaller thickness or a smoother surface is needed).
    """
    v = np.asarray(vertices_mm, float)
    f = np.asarray(faces, np.int64)
    t = np.asarray(thickness_mm, float)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise InputError(f"{name}: the surface needs (n, 3) vertices and (m, 3) triangles")
    if t.shape != (len(v),):
        raise InputError(f"{name}: thickness has {t.shape} values for {len(v)} vertices")
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        bad = int(np.sum(~np.isfinite(t) | (t < 0)))
        raise InputError(f"{name}: {bad} vertices have a missing or negative thickness; fill them first "
                         "(articular.geometry.cartilage.fill_missing_thickness)")
    if int(layers) < 1:
        raise InputError(f"{name}: layers must be ≥ 1, got {layers}")
    n_l = int(layers)
    nv = len(v)
    stack = []
    for k, st in enumerate(strata):
        try:
            s_name, s_depth, s_layers = st
            s_depth = np.broadcast_to(np.asarray(s_depth, float), (nv,)).copy()
            if isinstance(s_layers, bool) or int(s_layers) != s_layers:
                raise ValueError
        except (TypeError, ValueError):
            raise InputError(f"{name}: strata[{k}] must be (name, depth in mm — a number or one per vertex, layers), "
                             f"got {st!r}") from None
        if (not isinstance(s_name, str) or not s_name.replace("_", "").isalnum() or s_name == "cartilage"
                or any(s_name == n for n, _, _ in stack)):
            raise InputError(f"{name}: strata[{k}] name {s_name!r} must be unique, not 'cartilage', letters, digits, _")
        if not np.all(np.isfinite(s_depth)) or np.any(s_depth <= 0) or int(s_layers) < 1:
            raise InputError(f"{name}: stratum {s_name!r} needs a positive depth (mm) and at least 1 layer")
        stack.append((s_name, s_depth, int(s_layers)))
    if direction is None:
        from articular.geometry.cartilage import vertex_normals
        from articular.geometry.surface import Surface

        d = -vertex_normals(Surface(v, f, name=name, check=False))
    else:
        d = np.asarray(direction, float)
    d_raw = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    # parallel columns (one direction for every vertex, e.g. a meniscus straight down): folds seen along it
    along = d_raw[0] if len(d_raw) and np.allclose(d_raw, d_raw[0], atol=1e-12) else None
    if smoothing_iterations:
        avg = _vertex_average(f, nv)
        for _ in range(int(smoothing_iterations)):
            d = avg @ d
            d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
            t = avg @ t
    d = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    clipped = int(np.sum(t < min_thickness_mm))
    t = np.maximum(t, min_thickness_mm)
    thinned = np.zeros(nv, bool)
    for _ in range(int(untangle_rounds)):
        bad = _folded(v, v + t[:, None] * d, f, along)
        if not bad.any():
            break
        corners = np.unique(f[bad])
        thinned[corners] = True
        t[corners] = np.maximum(0.8 * t[corners], min_thickness_mm)
        # and back towards the vertex's own normal: a rim face turned away from the smoothed field
        d[corners] = d[corners] + d_raw[corners]
        d[corners] /= np.maximum(np.linalg.norm(d[corners], axis=1), 1e-300)[:, None]
    # a face still folded at the least thickness and its vertices' own normals sits on a crease of
    # the surface (a rim folding over): no per-vertex direction extrudes it; it is left out
    dropped = np.flatnonzero(_folded(v, v + t[:, None] * d, f, along))
    if len(dropped) > MAX_DROPPED_FRACTION * len(f):
        raise InputError(f"{name}: {len(dropped)} of {len(f)} wedges fold after {untangle_rounds} rounds of thinning. "
                         "The extruded layer folds where the surface curves more sharply than its thickness (the "
                         "rim, or a rough surface): smooth the surface or lower the thickness there")
    kept_faces = np.setdiff1d(np.arange(len(f)), dropped)
    kept_vertices, f = np.unique(f[kept_faces], return_inverse=True)
    f = f.reshape(-1, 3)
    v, t, d, thinned = v[kept_vertices], t[kept_vertices], d[kept_vertices], thinned[kept_vertices]
    stack = [(sn, sd[kept_vertices], sl) for sn, sd, sl in stack]
    nv = len(v)
    # the bone strata: where they fold or collapse (a region curved more sharply than their depth: a convex
    # head near its centre of curvature, the floor of a groove), the deepest stratum is made shallower at the
    # folded faces' vertices by 20 % per round (``strata_thinned``); the outer strata (the subchondral plate)
    # keep the depth they were given
    strata_scale = np.ones(nv)
    strata_thinned = np.zeros(nv, bool)
    outer = sum(sd for _, sd, _ in stack[:-1]) if len(stack) > 1 else np.zeros(nv)
    last = stack[-1][1] if stack else np.zeros(nv)
    top_area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)

    def strata_folds(scale: np.ndarray) -> np.ndarray:
        deep = v + (t + outer + scale * last)[:, None] * d
        # past a centre of curvature the bone side is the articular triangle mirrored through it: its
        # orientation survives, its edges point backwards
        back = np.zeros(len(f), bool)
        for i, j in ((0, 1), (1, 2), (2, 0)):
            back |= np.einsum("ij,ij->i", deep[f[:, j]] - deep[f[:, i]], v[f[:, j]] - v[f[:, i]]) <= 0
        # and short of it the deep triangle shrinks to a sliver of a wedge (scaled Jacobian → 0)
        deep_area = np.linalg.norm(np.cross(deep[f[:, 1]] - deep[f[:, 0]], deep[f[:, 2]] - deep[f[:, 0]]), axis=1)
        return _folded(v, deep, f, along) | back | (deep_area < STRATA_MIN_AREA_RATIO * top_area)

    if stack:
        for _ in range(int(untangle_rounds)):
            bad = strata_folds(strata_scale)
            if not bad.any():
                break
            corners = np.unique(f[bad])
            strata_thinned[corners] = True
            strata_scale[corners] = np.maximum(0.8 * strata_scale[corners], STRATA_MIN_SCALE)
        folded = strata_folds(strata_scale)
        if folded.any():
            raise InputError(f"{name}: the bone strata ({', '.join(sn for sn, _, _ in stack)}) fold or collapse "
                             f"{int(folded.sum())} of {len(f)} wedges even with the deepest ({stack[-1][0]}) at "
                             f"{STRATA_MIN_SCALE:g} of its depth: the surface curves more sharply than the bone's "
                             f"{float(np.max(outer + last)):.3g} mm; give the bone less depth")
    # corner levels from the deepest (0) to the articular surface, as depths below it per vertex; each
    # layer's name (cartilage at the top)
    depths, names = [np.zeros(nv)], []
    for k in range(n_l):
        depths.append(t * (k + 1) / n_l)
        names.append("cartilage")
    for i, (sn, sd, sl) in enumerate(stack):
        top_depth = depths[-1]
        depth = strata_scale * sd if i == len(stack) - 1 else sd
        for k in range(sl):
            depths.append(top_depth + depth * (k + 1) / sl)
            names.append(sn)
    depths, names = np.array(depths[::-1]), names[::-1]
    n_layers = len(names)
    # unique undirected edges of the triangles, and each face's edges (0-1, 1-2, 2-0)
    e_all = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e_sorted = np.sort(e_all, axis=1)
    edges, e_index = np.unique(e_sorted, axis=0, return_inverse=True)
    e_index = e_index.reshape(3, len(f)).T
    ne = len(edges)
    # node blocks: per level k (0 … 2·n_l in half-layers): vertices on even and odd half-levels,
    # edge mid-points on even half-levels only (quadratic wedges use them on corner levels)
    half_levels = 2 * n_layers + 1
    half_depth = np.empty((half_levels, nv))
    half_depth[::2] = depths
    half_depth[1::2] = 0.5 * (depths[:-1] + depths[1:])
    vert_nodes = (v[None] + half_depth[:, :, None] * d[None]).reshape(-1, 3)          # (half_levels·nv)
    edge_nodes = (0.5 * (vert_nodes.reshape(half_levels, nv, 3)[::2][:, edges[:, 0]]
                         + vert_nodes.reshape(half_levels, nv, 3)[::2][:, edges[:, 1]])).reshape(-1, 3)
    nodes = np.vstack([vert_nodes, edge_nodes])

    def vid(half_level: int, i: np.ndarray) -> np.ndarray:
        return half_level * nv + i

    def eid(level: int, j: np.ndarray) -> np.ndarray:
        return half_levels * nv + level * ne + j

    els = []
    for k in range(n_layers):
        lo, mid_l, hi = 2 * k, 2 * k + 1, 2 * k + 2
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        els.append(np.column_stack([
            vid(lo, a), vid(lo, b), vid(lo, c), vid(hi, a), vid(hi, b), vid(hi, c),
            eid(k, e_index[:, 0]), eid(k, e_index[:, 1]), eid(k, e_index[:, 2]),
            eid(k + 1, e_index[:, 0]), eid(k + 1, e_index[:, 1]), eid(k + 1, e_index[:, 2]),
            vid(mid_l, a), vid(mid_l, b), vid(mid_l, c)]))
    elements = np.vstack(els)
    top = np.arange((n_layers - 1) * len(f), n_layers * len(f))
    node_sets = {"bone": np.r_[vid(0, np.arange(nv)), eid(0, np.arange(ne))],
                 "articular": np.r_[vid(2 * n_layers, np.arange(nv)), eid(n_layers, np.arange(ne))]}
    element_sets: dict[str, np.ndarray] = {}
    for k, layer_name in enumerate(names):
        element_sets.setdefault(layer_name, []).append(np.arange(k * len(f), (k + 1) * len(f)))
    element_sets = {k: np.concatenate(v_) for k, v_ in element_sets.items()}
    if stack:
        lvl = n_layers - n_l                       # the cartilage's lowest corner level
        node_sets["subchondral"] = np.r_[vid(2 * lvl, np.arange(nv)), eid(lvl, np.arange(ne))]
    from articular.fe.solid3d.deck import check_elements

    try:
        check_elements(nodes, elements, "C3D15", part=name)
    except InputError as exc:
        raise InputError(f"{exc}. The extruded layer folds where the surface curves more sharply than its "
                         "thickness (the rim, or a rough surface): smooth the surface or lower the thickness there")
    return LayerMesh(nodes, elements, node_sets, {"articular": (top, np.full(len(top), 2))}, t, clipped, n_l,
                     int(thinned.sum()), kept_faces, kept_vertices, len(dropped), element_sets,
                     int(strata_thinned.sum()))
