"""Mesh-convergence study of an indentation spec with Richardson extrapolation.

The spec is solved on ``levels`` meshes, level ``k`` being the spec's mesh with every element
size divided by ``ratio**k`` (:meth:`IndentationMeshSettings.refined`). From the forces at the
final depth of the last three levels, ``F1, F2, F3`` (coarse → fine):

* observed order ``p = ln(|F1 − F2| / |F2 − F3|) / ln(ratio)``;
* Richardson extrapolation ``F∞ = F3 + (F3 − F2) / (ratio**p − 1)``;
* relative error of every level ``(F_k − F∞) / F∞``.

The differences alternating in sign (oscillatory convergence) or not shrinking (divergence,
or the coarse levels not yet in the asymptotic range) is flagged in ``note``; ``p`` and ``F∞``
are then still computed from the magnitudes but should not be trusted.

References
----------
Roache P.J. (1994) Perspective: a method for uniform reporting of grid refinement studies.
J. Fluids Eng. 116(3):405–413. doi:10.1115/1.2910291
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from articular.errors import InputError

__all__ = ["ConvergenceLevel", "MeshConvergence", "mesh_convergence"]


@dataclass(frozen=True)
class ConvergenceLevel:
    """One mesh of the study.

    Attributes
    ----------
    level : int
        0 for the spec's own mesh, then 1, 2, … per refinement.
    radial_size_mm : float
        Element size along the contact surfaces near the axis (mm).
    cartilage_elements, bone_elements, elements : int
        Elements through each cartilage layer / bone block, and in total.
    force_N : float
        Reaction force at the final depth (N); NaN when the run did not converge.
    depth_mm : float
        Depth the force is taken at (mm).
    wall_s : float
    converged : bool
    message : str
    """

    level: int
    radial_size_mm: float
    cartilage_elements: int
    bone_elements: int
    elements: int
    force_N: float
    depth_mm: float
    wall_s: float
    converged: bool
    message: str = ""


@dataclass(frozen=True)
class MeshConvergence:
    """Result of :func:`mesh_convergence`.

    Attributes
    ----------
    levels : list of ConvergenceLevel
        Coarse → fine.
    ratio : float
        Refinement ratio between levels.
    order : float
        Observed order of convergence ``p`` from the last three levels (NaN if unavailable).
    extrapolated_force_N : float
        Richardson-extrapolated force ``F∞`` (N).
    relative_error : list of float
        ``(F_k − F∞) / F∞`` per level.
    note : str
        Monotone / oscillatory / not converging, and failed levels.
    engine : str
    """

    levels: list[ConvergenceLevel]
    ratio: float
    order: float
    extrapolated_force_N: float
    relative_error: list[float]
    note: str = ""
    engine: str = "articular"
    curves: list[Any] = field(default_factory=list, repr=False, compare=False)

    @property
    def forces_N(self) -> list[float]:
        return [lv.force_N for lv in self.levels]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (NaN → null)."""
        from articular.io.tables import json_ready

        return json_ready({
            "engine": self.engine,
            "ratio": self.ratio,
            "levels": [lv.__dict__ for lv in self.levels],
            "forces_N": self.forces_N,
            "order": self.order,
            "extrapolated_force_N": self.extrapolated_force_N,
            "relative_error": self.relative_error,
            "note": self.note,
        })


def richardson(f1: float, f2: float, f3: float, ratio: float) -> tuple[float, float, str]:
    """Observed order, extrapolated value and a note from three solutions (coarse → fine)."""
    d12, d23 = f1 - f2, f2 - f3
    if not all(math.isfinite(x) for x in (f1, f2, f3)):
        return math.nan, math.nan, "a level did not converge: no extrapolation"
    if d23 == 0.0 or d12 == 0.0:
        return math.nan, f3, "two levels give the same force: converged to round-off (no order)"
    p = math.log(abs(d12) / abs(d23)) / math.log(ratio)
    notes = []
    if d12 * d23 < 0:
        notes.append("oscillatory convergence (the differences change sign)")
    else:
        notes.append("monotone convergence")
    if abs(d23) >= abs(d12):
        notes.append("the differences do not shrink: not in the asymptotic range, refine further")
    denom = ratio**p - 1.0
    f_ext = f3 + (f3 - f2) / denom if abs(denom) > 1e-12 else math.nan
    return p, f_ext, "; ".join(notes)


def mesh_convergence(
    spec,
    levels: int = 3,
    ratio: float = 2.0,
    *,
    engine: str | None = None,
    progress: Callable[[ConvergenceLevel], None] | None = None,
) -> MeshConvergence:
    """Solve ``spec`` on successively refined meshes and extrapolate the final force.

    Parameters
    ----------
    spec : IndentationSpec
        The study; its ``[mesh]`` is level 0.
    levels : int
        Number of meshes (≥ 3: the order needs three).
    ratio : float
        Element-size ratio between consecutive levels (> 1; 2 halves every size). Element
        counts through the layers are rounded, so the effective ratio there may differ.
    engine : str, optional
        Overrides ``spec.engine``.
    progress : callable, optional
        Called with each finished level.

    Returns
    -------
    MeshConvergence
    """
    from articular.fe.spec import run_spec

    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 3:
        raise InputError(f"levels must be an integer ≥ 3 (the observed order needs three meshes), got {levels!r}")
    if not (isinstance(ratio, (int, float)) and math.isfinite(ratio) and ratio > 1.0):
        raise InputError(f"ratio must be a number > 1 (element-size ratio between levels), got {ratio!r}")
    try:  # the finest mesh first: a study too large to finish is refused before the first solve
        spec.build_mesh(spec.mesh.refined(ratio ** (levels - 1)))
    except InputError as exc:
        raise InputError(f"convergence level {levels - 1} (element sizes / {ratio ** (levels - 1):g}): {exc}; "
                         "use fewer --levels or a smaller --ratio") from None
    out: list[ConvergenceLevel] = []
    curves = []
    for k in range(levels):
        st = spec.mesh if k == 0 else spec.mesh.refined(ratio**k)
        curve = run_spec(spec, engine=engine, settings=st)
        ok = bool(curve.converged) and len(curve.force_N) > 0
        lv = ConvergenceLevel(
            level=k, radial_size_mm=st.radial_size_mm, cartilage_elements=st.cartilage_elements,
            bone_elements=st.bone_elements, elements=int(curve.elements),
            force_N=float(curve.force_N[-1]) if ok else math.nan, depth_mm=spec.depth_mm,
            wall_s=float(curve.wall_s), converged=ok, message=curve.message,
        )
        out.append(lv)
        curves.append(curve)
        if progress is not None:
            progress(lv)
    f1, f2, f3 = (lv.force_N for lv in out[-3:])
    p, f_ext, note = richardson(f1, f2, f3, ratio)
    failed = [lv.level for lv in out if not lv.converged]
    if failed:
        note = f"levels {failed} did not converge; " + note
    rel = [(lv.force_N - f_ext) / f_ext if math.isfinite(f_ext) and f_ext != 0 else math.nan for lv in out]
    return MeshConvergence(levels=out, ratio=float(ratio), order=p, extrapolated_force_N=f_ext,
                           relative_error=rel, note=note, engine=(engine or spec.engine), curves=curves)
