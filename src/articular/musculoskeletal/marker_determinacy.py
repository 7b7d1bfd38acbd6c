"""How well a marker set determines each coordinate: the IK estimate's spread under marker noise.

Inverse kinematics minimises Σᵢ wᵢ‖xᵢ(q) − mᵢ‖² over the model coordinates q. Near the
solution, with the marker Jacobian J (3m × n, mm per rad or mm per mm) and W = diag(wᵢ) repeated
for x, y, z, isotropic marker noise of standard deviation σ gives the covariance

    Cov(q) = σ² (JᵀWJ)⁻¹ JᵀW²J (JᵀWJ)⁻¹

(the sandwich form of weighted least squares). Its diagonal is each coordinate's standard
deviation. A coordinate that no weighted marker moves independently of the others has an
infinite one: IK still returns *a* value, set by the solver's start and the other markers —
the silent failure this module exists to catch (e.g. a pelvis without its pelvis markers).
SPEC §2 puts skin-marker noise at about ±2 mm (:data:`MARKER_NOISE_MM`).

J is found by central differences of the marker positions in OpenSim at one pose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from articular.musculoskeletal.opensim_session import is_rotational

#: Skin-marker noise, standard deviation (mm; SPEC §2: about ±2 mm).
MARKER_NOISE_MM = 2.0
#: A rotation whose noise-driven spread exceeds this (deg) is reported as under-determined.
MAX_ROTATION_SD_DEG = 5.0
#: A translation whose noise-driven spread exceeds this (mm) is reported as under-determined.
MAX_TRANSLATION_SD_MM = 10.0


@dataclass(frozen=True)
class CoordinateDeterminacy:
    """Noise-driven standard deviation of every free coordinate at one pose.

    Attributes
    ----------
    sd : dict
        ``{coordinate: standard deviation}`` in deg (rotations) or mm (translations); ``inf``
        where no weighted marker determines the coordinate.
    units : dict
        ``{coordinate: "deg" | "mm"}``.
    noise_mm : float
        The marker noise assumed (mm).
    time_s : float
        Time of the pose evaluated (s; NaN for a pose not from a motion).
    markers : tuple of str
        The weighted markers used.
    markers_per_body : dict
        ``{body: number of weighted markers fixed to it}`` (bodies without any are absent).
    """

    sd: dict[str, float]
    units: dict[str, str]
    noise_mm: float
    time_s: float = math.nan
    markers: tuple[str, ...] = field(default_factory=tuple)
    markers_per_body: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON (``inf`` stays ``inf``; JSON writers turn it into null)."""
        return {"sd": self.sd, "units": self.units, "noise_mm": self.noise_mm, "time_s": self.time_s,
                "markers": list(self.markers), "markers_per_body": self.markers_per_body,
                "under_determined": self.under_determined}

    @property
    def under_determined(self) -> dict[str, float]:
        """Coordinates above :data:`MAX_ROTATION_SD_DEG` / :data:`MAX_TRANSLATION_SD_MM`."""
        return {c: s for c, s in self.sd.items()
                if s > (MAX_ROTATION_SD_DEG if self.units[c] == "deg" else MAX_TRANSLATION_SD_MM)}

    def warning(self, source: str = "", *, only: set[str] | None = None) -> str | None:
        """A sentence naming the under-determined coordinates (those in ``only``), or ``None``."""
        bad = {c: s for c, s in self.under_determined.items() if only is None or c in only}
        if not bad:
            return None
        parts = [f"{c} ± {'∞' if not math.isfinite(s) else format(s, '.3g')} {self.units[c]}" for c, s in bad.items()]
        return (f"{source + ': ' if source else ''}the weighted markers leave {len(bad)} coordinate(s) "
                f"under-determined at t = {self.time_s:.3g} s (spread from ±{self.noise_mm:g} mm marker noise): "
                f"{', '.join(parts)}. Their IK values, and everything computed from them, are unreliable: add "
                "markers on those segments (or weight them) in the trial and the IK setup")


def coordinate_determinacy(
    model: Any,
    pose: Mapping[str, float],
    marker_weights: Mapping[str, float],
    *,
    noise_mm: float = MARKER_NOISE_MM,
    time_s: float = math.nan,
) -> CoordinateDeterminacy:
    """Standard deviation of each free coordinate's IK estimate under marker noise.

    Parameters
    ----------
    model : opensim.Model
        The model (its system is initialised here on a fresh state).
    pose : dict
        ``{coordinate: value}`` in OpenSim's internal units (rad, m); coordinates not given
        keep their defaults.
    marker_weights : dict
        ``{marker: weight > 0}`` of the markers IK tracks.
    noise_mm : float
        Standard deviation of the marker noise (mm).
    time_s : float
        Time of the pose, for the report.

    Returns
    -------
    CoordinateDeterminacy
    """
    state = model.initSystem()
    coords = model.getCoordinateSet()
    free = []
    for i in range(coords.getSize()):
        c = coords.get(i)
        if c.getName() in pose:
            c.setValue(state, float(pose[c.getName()]), False)
    for i in range(coords.getSize()):  # a coupler's dependent coordinate is not an IK unknown
        c = coords.get(i)
        if not c.getLocked(state) and not c.isDependent(state):
            free.append(c)
    names = [m for m, w in marker_weights.items() if w > 0]
    markers = model.getMarkerSet()
    handles = [markers.get(m) for m in names]

    def positions_mm() -> np.ndarray:
        model.realizePosition(state)
        out = np.empty((len(handles), 3))
        for k, mk in enumerate(handles):
            p = mk.getLocationInGround(state)
            out[k] = (p.get(0), p.get(1), p.get(2))
        return out * 1000.0

    rotational = {c.getName(): is_rotational(c) for c in free}
    J = np.empty((3 * len(handles), len(free)))
    for j, c in enumerate(free):
        h = 1e-4  # rad (0.006°), or m (0.1 mm): central differences, error O(h²)
        v0 = c.getValue(state)
        c.setValue(state, v0 + h, False)
        plus = positions_mm()
        c.setValue(state, v0 - h, False)
        minus = positions_mm()
        c.setValue(state, v0, False)
        J[:, j] = ((plus - minus) / (2 * h)).ravel()
    # per unit of the report: mm per rad, or mm per mm (a coordinate in m moved 1e-3 m)
    scale = np.array([1.0 if rotational[c.getName()] else 1e-3 for c in free])
    J = J * scale
    w = np.repeat([float(marker_weights[m]) for m in names], 3)
    A = J.T @ (w[:, None] * J)
    B = J.T @ ((w ** 2)[:, None] * J)
    evals, evecs = np.linalg.eigh(A)
    tol = max(evals.max(), 1e-300) * 1e-10
    good = evals > tol
    Ainv = (evecs[:, good] / evals[good]) @ evecs[:, good].T
    cov = noise_mm ** 2 * Ainv @ B @ Ainv
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    if not good.all():  # coordinates with weight in the unobservable directions
        null = evecs[:, ~good]
        sd[np.abs(null).max(axis=1) > 1e-6] = math.inf
    units = {c.getName(): "deg" if rotational[c.getName()] else "mm" for c in free}
    sd_out = {c.getName(): float(np.degrees(s) if rotational[c.getName()] else s) for c, s in zip(free, sd)}
    per_body: dict[str, int] = {}
    for mk in handles:
        body = mk.getParentFrameName().rsplit("/", 1)[-1]
        per_body[body] = per_body.get(body, 0) + 1
    return CoordinateDeterminacy(sd_out, units, float(noise_mm), float(time_s), tuple(names), per_body)


__all__ = ["CoordinateDeterminacy", "MARKER_NOISE_MM", "MAX_ROTATION_SD_DEG", "MAX_TRANSLATION_SD_MM",
           "coordinate_determinacy"]
