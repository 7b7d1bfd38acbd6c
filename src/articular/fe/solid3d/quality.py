"""Element quality against the limits the source studies checked (SPEC §5.2): scaled Jacobian > 0.2,
aspect ratio < 3, largest face angle < 120°.

From the corner nodes (mid-side nodes of quadratic elements are taken as straight):

* **scaled Jacobian** — at each corner, the triple product of the unit edges to its three
  neighbours, normalised so that the regular element scores 1 (× √2 for a tetrahedron, × 2/√3
  for a wedge); the element's value is its smallest corner's. 1 is ideal, ≤ 0 inverted.
* **aspect ratio** — the longest over the shortest edge.
* **largest face angle** — the largest interior angle of its triangular and quadrilateral faces.

:func:`quality_report` counts the elements outside each limit and summarises each measure.
"""

from __future__ import annotations

import numpy as np

from articular.errors import InputError

__all__ = ["QUALITY_LIMITS", "element_quality", "quality_report"]

#: SPEC §5.2's mesh-quality checks.
QUALITY_LIMITS = {"scaled_jacobian_min": 0.2, "aspect_ratio_max": 3.0, "max_angle_deg_max": 120.0}

_SHAPES = {"C3D4": "tet", "C3D10": "tet", "C3D6": "wedge", "C3D15": "wedge", "C3D8": "hex", "C3D8I": "hex",
           "C3D8R": "hex", "C3D20": "hex", "C3D20R": "hex"}
_CORNERS = {"tet": 4, "wedge": 6, "hex": 8}
_NEIGHBOURS = {
    "tet": ((1, 2, 3), (2, 0, 3), (0, 1, 3), (0, 2, 1)),
    "wedge": ((1, 2, 3), (2, 0, 4), (0, 1, 5), (5, 4, 0), (3, 5, 1), (4, 3, 2)),
    "hex": ((1, 3, 4), (2, 0, 5), (3, 1, 6), (0, 2, 7), (7, 5, 0), (4, 6, 1), (5, 7, 2), (6, 4, 3)),
}
_NORMALISE = {"tet": np.sqrt(2.0), "wedge": 2.0 / np.sqrt(3.0), "hex": 1.0}
_EDGES = {
    "tet": ((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)),
    "wedge": ((0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5)),
    "hex": ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)),
}
_FACES = {
    "tet": ((0, 1, 2), (0, 1, 3), (1, 2, 3), (2, 0, 3)),
    "wedge": ((0, 1, 2), (3, 4, 5), (0, 1, 4, 3), (1, 2, 5, 4), (2, 0, 3, 5)),
    "hex": ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)),
}


def element_quality(nodes_mm: np.ndarray, elements: np.ndarray, element_type: str) -> dict[str, np.ndarray]:
    """Per element: ``scaled_jacobian``, ``aspect_ratio`` and ``max_angle_deg`` (module docstring)."""
    if element_type not in _SHAPES:
        raise InputError(f"element quality: {element_type!r} is not one of {sorted(_SHAPES)}")
    shape = _SHAPES[element_type]
    x = np.asarray(nodes_mm, float)[np.asarray(elements)[:, : _CORNERS[shape]]]
    jac = []
    for c, (i, j, k) in enumerate(_NEIGHBOURS[shape]):
        e = [x[:, n] - x[:, c] for n in (i, j, k)]
        e = [v / np.linalg.norm(v, axis=1, keepdims=True) for v in e]
        jac.append(np.einsum("ij,ij->i", np.cross(e[0], e[1]), e[2]))
    lengths = np.array([np.linalg.norm(x[:, a] - x[:, b], axis=1) for a, b in _EDGES[shape]])
    angles = []
    for face in _FACES[shape]:
        n = len(face)
        for m in range(n):
            a, b, c = x[:, face[m - 1]], x[:, face[m]], x[:, face[(m + 1) % n]]
            u, v = a - b, c - b
            cos = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
            angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return {"scaled_jacobian": np.min(jac, axis=0) * _NORMALISE[shape],
            "aspect_ratio": lengths.max(axis=0) / lengths.min(axis=0),
            "max_angle_deg": np.max(angles, axis=0)}


def quality_report(nodes_mm: np.ndarray, elements: np.ndarray, element_type: str) -> dict:
    """The elements outside each :data:`QUALITY_LIMITS` limit (count and fraction) and each measure's min,
    median, 99th percentile and max."""
    q = element_quality(nodes_mm, elements, element_type)
    lim = QUALITY_LIMITS
    outside = {"scaled_jacobian": q["scaled_jacobian"] <= lim["scaled_jacobian_min"],
               "aspect_ratio": q["aspect_ratio"] >= lim["aspect_ratio_max"],
               "max_angle_deg": q["max_angle_deg"] >= lim["max_angle_deg_max"]}
    n = len(q["aspect_ratio"])
    return {"elements": n, "limits": dict(lim),
            "outside": {k: {"count": int(v.sum()), "fraction": float(v.mean()) if n else 0.0} for k, v in outside.items()},
            "summary": {k: {"min": float(v.min()), "median": float(np.median(v)), "p99": float(np.percentile(v, 99)),
                            "max": float(v.max())} for k, v in q.items()} if n else {}}
