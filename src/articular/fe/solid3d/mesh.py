"""Structured hexahedral meshes for the 3-D verification problems (graded boxes, sphere caps).

Real joints are meshed with tetrahedra from their surfaces; the closed-form checks of the 3-D
tier (Hertz, flat punch, the SPEC §5.3 indentation in 3-D) need meshes whose size near the
contact is controlled exactly, which a structured, graded grid gives. Everything here is pure
numpy: nodes in mm, 0-based connectivity in CalculiX's C3D8 node order (nodes 1–4 the face at
the lower z, counter-clockwise seen from above; 5–8 above them), faces named as CalculiX names
them (``S1`` the lower-z face, ``S2`` the upper-z face).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from articular.errors import InputError

__all__ = ["HexMesh", "graded_axis", "box_mesh", "sphere_cap_mesh"]


@dataclass(frozen=True)
class HexMesh:
    """A hexahedral mesh.

    Attributes
    ----------
    nodes_mm : (n, 3) float
    elements : (m, 8) int
        0-based, C3D8 order.
    node_sets : dict[str, (k,) int]
        Named node sets (0-based).
    faces : dict[str, (k,) int]
        Named element-face sets: element indices whose face ``face_id[name]`` belongs to it.
    face_id : dict[str, int]
        CalculiX face number (1–6) of each face set.
    """

    nodes_mm: np.ndarray
    elements: np.ndarray
    node_sets: dict[str, np.ndarray] = field(default_factory=dict)
    faces: dict[str, np.ndarray] = field(default_factory=dict)
    face_id: dict[str, int] = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes_mm)

    @property
    def n_elements(self) -> int:
        return len(self.elements)


def graded_axis(length_mm: float, fine_mm: float, fine_extent_mm: float, growth: float = 1.25,
                coarsest_mm: float | None = None) -> np.ndarray:
    """Node coordinates 0 … ``length_mm``: uniform ``fine_mm`` up to ``fine_extent_mm``, then
    each element ``growth`` × the previous (capped at ``coarsest_mm``), the last one stretched or
    shrunk to end exactly at ``length_mm``.
    """
    if not (0 < fine_mm <= fine_extent_mm <= length_mm):
        raise InputError(f"graded axis needs 0 < fine ({fine_mm}) ≤ fine extent ({fine_extent_mm}) ≤ length "
                         f"({length_mm}) mm")
    if growth < 1.0:
        raise InputError(f"growth {growth} < 1")
    n_fine = max(1, int(round(fine_extent_mm / fine_mm)))
    x = list(np.linspace(0.0, n_fine * fine_mm, n_fine + 1))
    h = fine_mm
    while x[-1] < length_mm - 1e-9:
        h = min(h * growth, coarsest_mm or np.inf)
        x.append(x[-1] + h)
    x = np.array(x)
    if len(x) > 2 and x[-1] - length_mm > 0.5 * (x[-1] - x[-2]):
        x = x[:-1]            # the overshooting element would be less than half its size: merge it
    x[-1] = length_mm
    return x


def _hex_grid(x: np.ndarray, y: np.ndarray, z: np.ndarray):
    nx, ny, nz = len(x), len(y), len(z)
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    nodes = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    idx = np.arange(nx * ny * nz).reshape(nx, ny, nz)
    i, j, k = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), np.arange(nz - 1), indexing="ij")
    i, j, k = i.ravel(), j.ravel(), k.ravel()
    c = [idx[i, j, k], idx[i + 1, j, k], idx[i + 1, j + 1, k], idx[i, j + 1, k]]
    elements = np.column_stack(c + [idx[a, b, k + 1] for a, b in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))])
    return nodes, elements, idx, (i, j, k)


def box_mesh(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> HexMesh:
    """The hexahedral grid on the node coordinates ``x``, ``y``, ``z`` (each increasing, mm).

    Node sets ``x0``, ``y0``, ``z0`` (the faces at the smallest coordinate), ``x1``, ``y1``,
    ``z1`` (the largest); face sets ``top`` (the elements' ``S2`` at the largest z) and
    ``bottom`` (``S1`` at the smallest).
    """
    for name, v in (("x", x), ("y", y), ("z", z)):
        v = np.asarray(v, float)
        if v.ndim != 1 or len(v) < 2 or np.any(np.diff(v) <= 0):
            raise InputError(f"box mesh: the {name} coordinates must increase strictly ({len(v)} given)")
    nodes, elements, idx, (i, j, k) = _hex_grid(np.asarray(x, float), np.asarray(y, float), np.asarray(z, float))
    node_sets = {"x0": idx[0].ravel(), "x1": idx[-1].ravel(), "y0": idx[:, 0].ravel(), "y1": idx[:, -1].ravel(),
                 "z0": idx[:, :, 0].ravel(), "z1": idx[:, :, -1].ravel()}
    faces = {"top": np.flatnonzero(k == len(z) - 2), "bottom": np.flatnonzero(k == 0)}
    return HexMesh(nodes, elements, node_sets, faces, {"top": 2, "bottom": 1})


def sphere_cap_mesh(radius_mm: float, x: np.ndarray, y: np.ndarray, *, thickness_mm: float,
                    gap_mm: float = 0.0) -> HexMesh:
    """A one-element-thick shell whose lower face lies on the sphere of ``radius_mm`` centred on
    the z axis, its lowest point at ``z = gap_mm``; (x, y) nodes on the grid ``x`` × ``y``
    projected vertically onto the sphere; the upper nodes ``thickness_mm`` above.

    For a rigid indenter (every node in a rigid body): face set ``contact`` (``S1``, facing
    down), node set ``all``.
    """
    X, Y = np.meshgrid(np.asarray(x, float), np.asarray(y, float), indexing="ij")
    r2 = X ** 2 + Y ** 2
    if r2.max() >= radius_mm ** 2:
        raise InputError(f"sphere cap: the grid reaches {np.sqrt(r2.max()):.3g} mm from the axis, beyond the "
                         f"radius {radius_mm:.3g} mm")
    nodes, elements, idx, (i, j, k) = _hex_grid(np.asarray(x, float), np.asarray(y, float), np.array([0.0, 1.0]))
    lower = radius_mm - np.sqrt(radius_mm ** 2 - nodes[:, 0] ** 2 - nodes[:, 1] ** 2) + gap_mm
    nodes[:, 2] = lower + nodes[:, 2] * thickness_mm
    return HexMesh(nodes, elements, {"all": np.arange(len(nodes))}, {"contact": np.arange(len(elements))},
                   {"contact": 1})
