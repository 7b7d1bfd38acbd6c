"""Structured, graded axisymmetric meshes of 8-node quadrilaterals for sphere–plane indentation.

Coordinates are ``(r, z)`` in mm: ``r`` the radius from the axis of symmetry, ``z`` along
the axis (the contact direction). Elements are serendipity quadrilaterals (CalculiX/Abaqus
``CAX8`` node order): corners 0–3 counter-clockwise in the (r, z) plane, then the mid-side
nodes 4 (edge 0–1), 5 (1–2), 6 (2–3), 7 (3–0). Face ``j`` of an element runs from corner ``j``
to corner ``j+1`` through mid-side node ``4+j``; it is CalculiX face ``S{j+1}``.

The indentation problem (SPEC §5.3) is two bodies, each bone under a bonded cartilage layer:

* the **plane** (tibia): cartilage ``−h_t ≤ z ≤ 0`` on bone ``−h_t − D ≤ z ≤ −h_t``, radius
  ``W``; its base ``z = −h_t − D`` is fixed;
* the **sphere** (femur): articular surface of radius ``R`` touching the plane at the origin,
  cartilage ``R − h_f ≤ ρ ≤ R`` on a bone shell ``R − h_f − B ≤ ρ ≤ R − h_f`` (ρ from the
  centre ``(0, R)``), over polar angles ``0 ≤ φ ≤ φ_max`` from the pole. The inner bone
  surface is the *driver*: it is moved rigidly down the axis by the indentation depth.

Both bodies are one block each; cartilage and bone share nodes, which is the bonded interface.
The radial spacing is fine near the axis (``radial_size_mm`` out to the expected contact
radius times a margin) and grows geometrically beyond; the sphere's polar divisions follow the
same radii so that the two contact surfaces have matching resolution.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from articular.errors import InputError

#: Serendipity node positions on the (i, j) grid of half-steps, in CAX8 order.
_Q8_OFFSETS = np.array([[0, 0], [2, 0], [2, 2], [0, 2], [1, 0], [2, 1], [1, 2], [0, 1]])

SPHERE_BONE, SPHERE_CARTILAGE, PLANE_CARTILAGE, PLANE_BONE = (
    "sphere_bone",
    "sphere_cartilage",
    "plane_cartilage",
    "plane_bone",
)


@dataclass(frozen=True)
class AxisymmetricMesh:
    """An axisymmetric mesh of 8-node quadrilaterals.

    Attributes
    ----------
    nodes_mm : (n, 2) float
        Reference coordinates ``(r, z)`` in mm.
    elements : (m, 8) int
        Node indices in CAX8 order.
    element_region : (m,) int
        Index into ``region_names`` of each element's material region.
    region_names : tuple of str
        Region names; the indentation mesh uses ``sphere_bone``, ``sphere_cartilage``,
        ``plane_cartilage``, ``plane_bone`` (a region may be absent when its thickness is 0).
    node_sets : dict of str to (k,) int
        ``axis`` (r = 0: u_r = 0), ``plane_base`` (fixed), ``driver`` (prescribed).
    surfaces : dict of str to (k, 2) int
        ``(element, face)`` pairs ordered by increasing radius: ``sphere_contact`` (slave) and
        ``plane_contact`` (master).
    """

    nodes_mm: np.ndarray
    elements: np.ndarray
    element_region: np.ndarray
    region_names: tuple[str, ...]
    node_sets: dict[str, np.ndarray] = field(default_factory=dict)
    surfaces: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return int(self.nodes_mm.shape[0])

    @property
    def n_elements(self) -> int:
        return int(self.elements.shape[0])

    def region_elements(self, name: str) -> np.ndarray:
        """Indices of the elements in region ``name``."""
        if name not in self.region_names:
            raise InputError(f"mesh has no region {name!r}; regions are {list(self.region_names)}")
        return np.flatnonzero(self.element_region == self.region_names.index(name))

    def face_nodes(self, surface: str) -> np.ndarray:
        """(k, 3) node indices of each face of ``surface``: start corner, mid-side, end corner."""
        el, face = self.surfaces[surface].T
        conn = self.elements[el]
        return np.stack([conn[np.arange(len(el)), face], conn[np.arange(len(el)), 4 + face],
                         conn[np.arange(len(el)), (face + 1) % 4]], axis=1)


def graded_positions(length_mm: float, fine_size_mm: float, fine_extent_mm: float, growth: float = 1.15, max_size_mm: float = np.inf) -> np.ndarray:
    """Element boundaries on ``[0, length]``: uniform ``fine_size`` to ``fine_extent``, then growing.

    The spacing beyond the fine zone grows by ``growth`` per element up to ``max_size_mm``;
    the last element is merged or stretched so that the sequence ends exactly at ``length_mm``.
    """
    if not (0 < fine_size_mm <= length_mm):
        raise InputError(f"element size {fine_size_mm} mm must be in (0, {length_mm}] mm")
    if not (growth >= 1 and np.isfinite(growth)):
        raise InputError(f"mesh growth {growth} must be ≥ 1 (the size ratio of neighbouring elements beyond the fine "
                         "zone; 1 = uniform)")
    fine_extent = min(max(fine_extent_mm, fine_size_mm), length_mm)
    n_fine = max(1, int(round(fine_extent / fine_size_mm)))
    pos = list(np.linspace(0.0, fine_extent, n_fine + 1))
    h = fine_extent / n_fine
    while pos[-1] < length_mm - 1e-9:
        h = min(h * growth, max(max_size_mm, h))
        pos.append(pos[-1] + h)
    pos[-1] = length_mm
    if len(pos) > 2 and pos[-1] - pos[-2] < 0.5 * (pos[-2] - pos[-3]):
        del pos[-2]
    return np.asarray(pos)


def layer_positions(thickness_mm: float, n_elements: int, *, bias: float = 1.0) -> np.ndarray:
    """``n_elements + 1`` boundaries through a layer; ``bias > 1`` refines towards 0."""
    if n_elements < 1:
        raise InputError(f"a layer needs at least one element through its thickness, got {n_elements}")
    if bias == 1.0:
        return np.linspace(0.0, thickness_mm, n_elements + 1)
    h = bias ** np.arange(n_elements)
    return np.concatenate([[0.0], np.cumsum(h)]) / h.sum() * thickness_mm


def _q8_block(s: np.ndarray, t: np.ndarray, mapping) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes and CAX8 connectivity of a structured block over boundaries ``s`` × ``t``.

    ``mapping(S, T) -> (r, z)`` maps parametric grids (with mid-points) to coordinates; it must
    preserve orientation (counter-clockwise in (r, z) for increasing s then t).
    Returns ``(nodes (n, 2), elements (m, 8), element_row (m,))`` where ``element_row`` is the
    index of the element along ``t``.
    """
    s_half = np.empty(2 * len(s) - 1)
    s_half[0::2], s_half[1::2] = s, 0.5 * (s[:-1] + s[1:])
    t_half = np.empty(2 * len(t) - 1)
    t_half[0::2], t_half[1::2] = t, 0.5 * (t[:-1] + t[1:])
    ns, nt = len(s_half), len(t_half)
    S, T = np.meshgrid(s_half, t_half, indexing="ij")
    keep = ~((np.arange(ns)[:, None] % 2 == 1) & (np.arange(nt)[None, :] % 2 == 1))  # no centre nodes
    number = -np.ones((ns, nt), dtype=np.int64)
    number[keep] = np.arange(int(keep.sum()))
    r, z = mapping(S[keep], T[keep])
    ie, je = np.meshgrid(np.arange(len(s) - 1), np.arange(len(t) - 1), indexing="ij")
    ie, je = ie.ravel(), je.ravel()
    elements = number[2 * ie[:, None] + _Q8_OFFSETS[:, 0], 2 * je[:, None] + _Q8_OFFSETS[:, 1]]
    return np.column_stack([r, z]), elements, je


@dataclass(frozen=True)
class IndentationMeshSettings:
    """Mesh resolution of the sphere–plane problem (all lengths mm).

    Attributes
    ----------
    radial_size_mm : float
        Element size along the surfaces in the fine zone near the axis.
    fine_extent_mm : float or None
        Radius of the fine zone; default 1.3 × the expected contact radius √(2Rδ).
    growth : float
        Size ratio of neighbouring elements beyond the fine zone.
    cartilage_elements : int
        Elements through each cartilage layer.
    bone_elements : int
        Elements through each bone block (graded towards the cartilage).
    """

    radial_size_mm: float = 0.25
    fine_extent_mm: float | None = None
    growth: float = 1.15
    cartilage_elements: int = 4
    bone_elements: int = 3

    def refined(self, factor: float) -> "IndentationMeshSettings":
        """The same mesh with every element size divided by ``factor``."""
        return IndentationMeshSettings(
            radial_size_mm=self.radial_size_mm / factor,
            fine_extent_mm=self.fine_extent_mm,
            growth=self.growth ** (1.0 / factor),
            cartilage_elements=max(1, int(round(self.cartilage_elements * factor))),
            bone_elements=max(1, int(round(self.bone_elements * factor))),
        )


#: Most elements an axisymmetric indentation mesh may have (≈ 1.3 M unknowns with Q8).
MAX_ELEMENTS = 160_000


def indentation_mesh(
    *,
    sphere_radius_mm: float,
    sphere_cartilage_mm: float,
    plane_cartilage_mm: float,
    depth_mm: float,
    plane_radius_mm: float,
    plane_bone_mm: float,
    sphere_bone_mm: float,
    settings: IndentationMeshSettings = IndentationMeshSettings(),
) -> AxisymmetricMesh:
    """Mesh the layered sphere–plane indentation problem (see the module docstring).

    A cartilage thickness of 0 leaves that body bone only. The sphere's polar extent reaches
    the radius ``0.8 × plane_radius_mm`` so that its rim never overhangs the plane's edge.
    """
    R, hf, ht = float(sphere_radius_mm), float(sphere_cartilage_mm), float(plane_cartilage_mm)
    W, D, B = float(plane_radius_mm), float(plane_bone_mm), float(sphere_bone_mm)
    for name, v in (("sphere_radius", R), ("plane_radius", W), ("plane_bone", D), ("sphere_bone", B)):
        if not v > 0:
            raise InputError(f"geometry.{name} must be > 0 mm, got {v}")
    for name, v in (("femoral_cartilage", hf), ("tibial_cartilage", ht)):
        if not v >= 0:
            raise InputError(f"geometry.{name} must be ≥ 0 mm, got {v}")
    if hf + B >= 0.9 * R:
        raise InputError(f"sphere cartilage + bone ({hf + B} mm) must stay well inside the sphere radius {R} mm")
    st = settings
    a_expected = np.sqrt(2.0 * R * max(depth_mm, 1e-6))
    fine = st.fine_extent_mm if st.fine_extent_mm is not None else 1.3 * a_expected
    # Cap the radial size at 1.9 × the cartilage element thickness: with the stretched last
    # element and the sphere's arc length (≤ 1.15 × its radial extent) the aspect-ratio
    # limit of 3 of SPEC §5.2 then holds in both cartilage layers out to the rim.
    layers = [h / st.cartilage_elements for h in (hf, ht) if h > 0]
    max_size = 1.9 * min(layers) if layers else np.inf
    # Size check before any array is made, from a lower bound of the element count: the fine
    # zone alone has ≥ floor(extent / radial_size) columns in each block (the sphere's block
    # ends at r_sphere_max), times the rows of that block.
    size = st.radial_size_mm
    # the sphere's polar extent (module docstring): 0.8 W, or 0.8 of its bone's inner radius
    r_sphere_max = 0.8 * W if 0.8 * W < R - hf - B else 0.8 * (R - hf - B)
    rows_plane = st.bone_elements + (st.cartilage_elements if ht > 0 else 0)
    rows_sphere = st.bone_elements + (st.cartilage_elements if hf > 0 else 0)
    at_least = (np.floor(min(fine, W) / size) * rows_plane
                + max(np.floor(min(fine, r_sphere_max) / size) - 1, 0) * rows_sphere)
    if at_least > MAX_ELEMENTS:
        raise InputError(
            f"mesh: radial_size {size:g} mm with {st.cartilage_elements} cartilage and "
            f"{st.bone_elements} bone elements through the layers would make at least {at_least:,.0f} "
            f"elements (limit {MAX_ELEMENTS:,}; the SPEC mesh has ≈ 500, 0.1 mm elements ≈ 8,000). "
            "Use a larger mesh.radial_size or fewer elements through the layers")
    r_plane = graded_positions(W, st.radial_size_mm, fine, st.growth, max(max_size, st.radial_size_mm))
    r_sph = r_plane[r_plane < r_sphere_max * 0.999]
    r_sph = np.append(r_sph, r_sphere_max) if r_sphere_max - r_sph[-1] > 0.3 * (r_sph[-1] - r_sph[-2]) else np.append(r_sph[:-1], r_sphere_max)
    phi = np.arcsin(r_sph / R)

    # Plane: s = r, t = z from the base upward; bone rows refined towards the cartilage.
    z_bone = np.sort(-ht - layer_positions(D, st.bone_elements, bias=1.6))
    z_cart = -ht + layer_positions(ht, st.cartilage_elements) if ht > 0 else np.array([-ht])
    z_plane = np.concatenate([z_bone, z_cart[1:]])
    p_nodes, p_el, p_row = _q8_block(r_plane, z_plane, lambda s, t: (s, t))
    p_region = np.where(p_row < st.bone_elements, 3, 2)

    # Sphere: s = polar angle, t = depth below the articular surface (ρ = R − t).
    t_cart = layer_positions(hf, st.cartilage_elements) if hf > 0 else np.array([0.0])
    t_bone = hf + layer_positions(B, st.bone_elements, bias=1.6)
    t_sphere = np.concatenate([t_cart, t_bone[1:]])
    s_nodes, s_el, s_row = _q8_block(
        phi, t_sphere, lambda s, t: ((R - t) * np.sin(s), R - (R - t) * np.cos(s))
    )
    n_cart_rows = st.cartilage_elements if hf > 0 else 0
    s_region = np.where(s_row < n_cart_rows, 1, 0)

    offset = len(p_nodes)
    nodes = np.vstack([p_nodes, s_nodes])
    nodes[np.abs(nodes[:, 0]) < 1e-12, 0] = 0.0
    elements = np.vstack([p_el, s_el + offset])
    region = np.concatenate([p_region, s_region])
    names = (SPHERE_BONE, SPHERE_CARTILAGE, PLANE_CARTILAGE, PLANE_BONE)

    n_p = len(p_el)
    n_rows_p, n_rows_s = len(z_plane) - 1, len(t_sphere) - 1
    n_cols_p, n_cols_s = len(r_plane) - 1, len(phi) - 1
    # Element index in a block is i * n_rows + j (meshgrid "ij" over (s, t)).
    top_plane = np.arange(n_cols_p) * n_rows_p + (n_rows_p - 1)
    outer_sphere = n_p + np.arange(n_cols_s) * n_rows_s
    surfaces = {
        "plane_contact": np.column_stack([top_plane, np.full(n_cols_p, 2)]),
        "sphere_contact": np.column_stack([outer_sphere, np.zeros(n_cols_s, dtype=np.int64)]),
    }
    tol = 1e-9 * R
    axis = np.flatnonzero(nodes[:, 0] < tol)
    base = np.flatnonzero(np.abs(nodes[:offset, 1] - z_plane[0]) < tol)
    rho = np.hypot(s_nodes[:, 0], s_nodes[:, 1] - R)
    driver = offset + np.flatnonzero(np.abs(rho - (R - t_sphere[-1])) < 1e-7 * R)
    # Region indices index ``names`` and stay stable when a layer is absent.
    return AxisymmetricMesh(
        nodes_mm=nodes,
        elements=elements.astype(np.int64),
        element_region=region.astype(np.int64),
        region_names=names,
        node_sets={"axis": axis, "plane_base": base, "driver": driver},
        surfaces=surfaces,
    )


@dataclass(frozen=True)
class MeshQuality:
    """Element quality of a quadrilateral mesh against the limits of SPEC §5.2.

    Attributes
    ----------
    min_scaled_jacobian : float
        Smallest corner Jacobian over the product of its two edge lengths (1 = right angle).
    max_aspect_ratio : float
        Largest ratio of an element's longest to its shortest corner-to-corner edge.
    max_angle_deg : float
        Largest interior corner angle (degrees).
    failing_elements : dict of str to int
        Elements outside each limit (``jacobian`` < 0.2, ``aspect`` > 3, ``angle`` > 120°),
        counted in the cartilage (where contact stress is computed) and everywhere.
    """

    min_scaled_jacobian: float
    max_aspect_ratio: float
    max_angle_deg: float
    failing_elements: dict[str, int]

    def to_dict(self) -> dict:
        return {
            "min_scaled_jacobian": self.min_scaled_jacobian,
            "max_aspect_ratio": self.max_aspect_ratio,
            "max_angle_deg": self.max_angle_deg,
            "failing_elements": dict(self.failing_elements),
        }


def mesh_quality(mesh: AxisymmetricMesh, *, jacobian_min: float = 0.2, aspect_max: float = 3.0, angle_max_deg: float = 120.0) -> MeshQuality:
    """Corner-based quality measures of every element (SPEC §5.2 limits by default)."""
    P = mesh.nodes_mm[mesh.elements[:, :4]]  # (m, 4, 2)
    e_next = np.roll(P, -1, axis=1) - P
    e_prev = np.roll(P, 1, axis=1) - P
    ln, lp = np.linalg.norm(e_next, axis=-1), np.linalg.norm(e_prev, axis=-1)
    cross = e_next[..., 0] * e_prev[..., 1] - e_next[..., 1] * e_prev[..., 0]
    scaled = cross / (ln * lp)
    cosang = np.einsum("mkd,mkd->mk", e_next, e_prev) / (ln * lp)
    angle = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
    aspect = ln.max(axis=1) / ln.min(axis=1)
    cart = np.isin(mesh.element_region, [mesh.region_names.index(n) for n in mesh.region_names if n.endswith("cartilage")])
    bad_j, bad_a, bad_t = scaled.min(axis=1) < jacobian_min, aspect > aspect_max, angle.max(axis=1) > angle_max_deg
    return MeshQuality(
        min_scaled_jacobian=float(scaled.min()),
        max_aspect_ratio=float(aspect.max()),
        max_angle_deg=float(angle.max()),
        failing_elements={
            "jacobian": int(bad_j.sum()), "aspect": int(bad_a.sum()), "angle": int(bad_t.sum()),
            "cartilage_jacobian": int((bad_j & cart).sum()), "cartilage_aspect": int((bad_a & cart).sum()),
            "cartilage_angle": int((bad_t & cart).sum()),
        },
    )
