"""C3D motion-capture files (through ``ezc3d``): markers and analog force plates."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.io.motion.series import (
    COP_MIN_FORCE_N,
    LENGTH_TO_MM,
    ForcePlates,
    MarkerSet,
    _existing,
    check_marker_units,
)

#: Moment units of force-plate channels and their factor to N·mm.
_MOMENT_TO_NMM = {"nmm": 1.0, "n.mm": 1.0, "n·mm": 1.0, "n mm": 1.0, "n*mm": 1.0,
                  "nm": 1000.0, "n.m": 1000.0, "n·m": 1000.0, "n m": 1000.0, "n*m": 1000.0}
#: Analog units that are raw voltages (not yet force or moment).
_VOLTAGE_UNITS = {"v", "mv", "volt", "volts"}


def _c3d_value(params: Mapping, group: str, name: str, source: Path, required: bool = True) -> Any:
    try:
        return params[group][name]["value"]
    except KeyError:
        if required:
            raise InputError(f"{source}: C3D parameter {group}:{name} is missing; re-export the trial "
                             f"with its {group} parameters") from None
        return None


def _c3d_labels(params: Mapping, group: str) -> list[str]:
    labels = list(params.get(group, {}).get("LABELS", {}).get("value", []))
    k = 2
    while f"LABELS{k}" in params.get(group, {}):
        labels += list(params[group][f"LABELS{k}"]["value"])
        k += 1
    return [str(lab).strip() for lab in labels]


def read_c3d(
    path: str | Path,
    *,
    point_units: str | None = None,
    cop_min_force_N: float = COP_MIN_FORCE_N,
) -> tuple[MarkerSet, ForcePlates]:
    """Read markers and force plates from a C3D file with ``ezc3d``.

    Markers take their unit from ``POINT:UNITS``; points with a negative residual (C3D's
    "invalid") are NaN. Analog channels come from ezc3d already scaled,
    ``(stored − ANALOG:OFFSET) · ANALOG:SCALE · ANALOG:GEN_SCALE``.

    Force plates follow ``FORCE_PLATFORM``: ``TYPE`` 2 (channels Fx Fy Fz Mx My Mz, the moment
    about the sensor origin) or 4 (the same after ``CAL_MATRIX``), ``CHANNEL`` (1-based analog
    indices), ``CORNERS`` (lab, POINT units; corner 1 in the plate's +x +y quadrant, 2 in −x +y,
    4 in +x −y) and ``ORIGIN`` (offset between the surface centre and the sensor origin, plate
    frame). As in ezc3d and BTK, the sensor origin is taken below the working surface: the
    ``ORIGIN`` sign is flipped if its z is positive. Channel forces are those applied **to** the
    plate; :class:`ForcePlates` stores their opposite, the reaction on the body. Moment channel
    units come from ``ANALOG:UNITS`` (``Nmm`` or ``Nm``), else N·(POINT units).

    Parameters
    ----------
    path : str or Path
        The ``.c3d`` file.
    point_units : {"mm", "cm", "m"} or None
        Overrides a missing or wrong ``POINT:UNITS``.
    cop_min_force_N : float
        Vertical force (N) below which the centre of pressure is NaN.

    Returns
    -------
    (MarkerSet, ForcePlates)
        Markers at the point rate; plates at the analog rate (``n_plates`` may be 0). Both start
        at ``first_frame / point rate`` (s).
    """
    p = _existing(path, "C3D")
    try:
        import ezc3d
    except ImportError:
        raise ImportError("read_c3d needs ezc3d: pip install 'ezc3d>=1.7'") from None
    try:
        c3d = ezc3d.c3d(str(p))
    except Exception as exc:  # ezc3d raises plain RuntimeError / IOError
        raise InputError(f"{p}: not a readable C3D file ({exc})") from None
    params = c3d["parameters"]
    if point_units is None:
        units = [str(u).strip() for u in (_c3d_value(params, "POINT", "UNITS", p, required=False) or [])]
        if not units or not units[0]:
            raise InputError(f"{p}: POINT:UNITS is missing; pass point_units='mm' (or 'm') to read_c3d")
        point_units = units[0]
    if point_units.lower() not in LENGTH_TO_MM:
        raise InputError(f"{p}: POINT:UNITS={point_units!r}; expected one of {sorted(LENGTH_TO_MM)} "
                         f"(override with point_units=)")
    point_units = point_units.lower()
    rate = float(np.ravel(_c3d_value(params, "POINT", "RATE", p))[0])
    first = int(c3d["header"]["points"]["first_frame"])
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, n_markers, n_frames)
    n_markers, n_frames = points.shape[1], points.shape[2]
    names = _c3d_labels(params, "POINT")[:n_markers]
    names += [f"point_{k + 1}" for k in range(len(names), n_markers)]
    pos = points[:3].transpose(2, 1, 0).copy()
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)
    if residuals.size == n_markers * n_frames:
        pos[residuals.reshape(n_markers, n_frames).T < 0] = np.nan
    # Vicon-style files also store model outputs as POINT channels (angles in degrees, moments
    # in N·mm, powers, scalars), listed under these parameters: only markers enter the check.
    derived = {str(v).strip() for key in ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
               for v in np.ravel(_c3d_value(params, "POINT", key, p, required=False) or [])}
    is_marker = np.array([n not in derived for n in names], bool)
    if is_marker.any():
        check_marker_units(pos[:, is_marker], point_units, f"{p}: POINT:UNITS={point_units!r}")
    t0 = first / rate
    markers = MarkerSet(time_s=t0 + np.arange(n_frames) / rate, positions=pos, names=tuple(names),
                        units=point_units, rate_hz=rate, source=str(p))
    plates = _c3d_plates(c3d, p, LENGTH_TO_MM[point_units], t0, cop_min_force_N)
    return markers, plates


def _plate_frame(corners_mm: np.ndarray, source: Path, k: int) -> np.ndarray:
    x = corners_mm[:, 0] - corners_mm[:, 1]
    y = corners_mm[:, 0] - corners_mm[:, 3]
    z = np.cross(x, y)
    if np.linalg.norm(z) < 1e-9 * max(np.linalg.norm(x) * np.linalg.norm(y), 1.0):
        raise InputError(f"{source}: FORCE_PLATFORM:CORNERS of plate {k + 1} do not span a rectangle")
    y = np.cross(z, x)
    return np.column_stack([v / np.linalg.norm(v) for v in (x, y, z)])  # plate → lab rotation


def _c3d_plates(c3d: Any, source: Path, to_mm: float, t0: float, cop_min_force_N: float) -> ForcePlates:
    params = c3d["parameters"]
    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)
    analogs = analogs.reshape(analogs.shape[-2], analogs.shape[-1]) if analogs.size else np.empty((0, 0))
    a_rate_raw = _c3d_value(params, "ANALOG", "RATE", source, required=False)
    a_rate = float(np.ravel(a_rate_raw)[0]) if a_rate_raw is not None and np.size(a_rate_raw) else 0.0
    used_raw = _c3d_value(params, "FORCE_PLATFORM", "USED", source, required=False)
    used = int(np.ravel(used_raw)[0]) if used_raw is not None and np.size(used_raw) else 0
    n = analogs.shape[1] if used else 0
    rate = a_rate if a_rate > 0 else float(np.ravel(params["POINT"]["RATE"]["value"])[0])
    empty = np.empty((n, 0, 3))
    if used == 0:
        return ForcePlates(time_s=t0 + np.arange(n) / rate, force_N=empty, cop_mm=empty,
                           free_moment_Nmm=empty, names=(), rate_hz=rate, vertical_axis=2,
                           source=str(source), moment_Nmm=empty)
    types = np.ravel(_c3d_value(params, "FORCE_PLATFORM", "TYPE", source)).astype(int)
    channel = np.asarray(_c3d_value(params, "FORCE_PLATFORM", "CHANNEL", source)).astype(int)
    corners = np.asarray(_c3d_value(params, "FORCE_PLATFORM", "CORNERS", source), dtype=float)
    origin = np.asarray(_c3d_value(params, "FORCE_PLATFORM", "ORIGIN", source), dtype=float)
    for pname, arr, shape in (("TYPE", types, (used,)), ("CHANNEL", channel, (6, used)),
                              ("CORNERS", corners, (3, 4, used)), ("ORIGIN", origin, (3, used))):
        if arr.ndim != len(shape) or any(a < b for a, b in zip(arr.shape, shape)):
            raise InputError(f"{source}: FORCE_PLATFORM:{pname} has shape {arr.shape}, need at least "
                             f"{shape} for USED={used} plates")
    a_units = [str(u).strip() for u in (_c3d_value(params, "ANALOG", "UNITS", source, required=False) or [])]
    a_labels = _c3d_labels(params, "ANALOG")
    F_all, M_all, cop_all, free_all, axes = [], [], [], [], []
    for k in range(used):
        if types[k] not in (2, 4):
            raise InputError(f"{source}: FORCE_PLATFORM:TYPE={types[k]} for plate {k + 1}; only types 2 and 4 "
                             f"(six channels Fx Fy Fz Mx My Mz) are supported — export as type 2")
        idx = channel[:6, k] - 1
        if np.any(idx < 0) or np.any(idx >= analogs.shape[0]):
            raise InputError(f"{source}: FORCE_PLATFORM:CHANNEL of plate {k + 1} is {list(idx + 1)} but the "
                             f"file has {analogs.shape[0]} analog channels")
        raw = analogs[idx].T  # (n, 6)
        ch_units = [a_units[i].lower() if i < len(a_units) else "" for i in idx]
        ch_names = [a_labels[i] if i < len(a_labels) else f"channel {i + 1}" for i in idx]
        if types[k] == 4:
            cal = np.asarray(_c3d_value(params, "FORCE_PLATFORM", "CAL_MATRIX", source), dtype=float)
            if cal.ndim != 3 or cal.shape[0] < 6 or cal.shape[1] < 6 or cal.shape[2] <= k:
                raise InputError(f"{source}: plate {k + 1} is TYPE 4 but FORCE_PLATFORM:CAL_MATRIX has shape "
                                 f"{cal.shape}; it needs (6, 6, {used})")
            raw = raw @ cal[:6, :6, k].T
            if all(u in _VOLTAGE_UNITS or not u for u in ch_units):
                ch_units = ["n"] * 3 + [""] * 3
        for j in range(3):
            if ch_units[j] not in ("", "n"):
                raise InputError(f"{source}: force channel {ch_names[j]!r} of plate {k + 1} is in "
                                 f"{ch_units[j]!r}; expected N (check ANALOG:UNITS)")
        m_scale = []
        for j in range(3, 6):
            if not ch_units[j]:
                m_scale.append(to_mm)
            elif ch_units[j] in _MOMENT_TO_NMM:
                m_scale.append(_MOMENT_TO_NMM[ch_units[j]])
            else:
                raise InputError(f"{source}: moment channel {ch_names[j]!r} of plate {k + 1} is in "
                                 f"{ch_units[j]!r}; expected Nmm or Nm (check ANALOG:UNITS)")
        F = raw[:, :3]
        M = raw[:, 3:] * np.array(m_scale)
        R = _plate_frame(corners[:, :4, k] * to_mm, source, k)
        centre = corners[:, :4, k].mean(axis=1) * to_mm
        o = origin[:, k] * to_mm
        o = -o if o[2] > 0 else o  # surface centre relative to the sensor origin, plate frame
        M_surface = M + np.cross(F, o)
        fz = F[:, 2]
        loaded = np.abs(fz) >= cop_min_force_N
        safe = np.where(loaded, fz, 1.0)
        cop = np.column_stack([-M_surface[:, 1] / safe, M_surface[:, 0] / safe, np.zeros_like(fz)])
        cop[~loaded] = np.nan
        free = M_surface - np.cross(cop, F)
        F_all.append(-F @ R.T)
        M_all.append(-M_surface @ R.T)
        cop_all.append(cop @ R.T + centre)
        free_all.append(-free @ R.T)
        axes.append(int(np.argmax(np.abs(R[:, 2]))))
    if len(set(axes)) != 1:
        raise InputError(f"{source}: the plates' normals point along different lab axes {axes}; "
                         f"check FORCE_PLATFORM:CORNERS")
    return ForcePlates(time_s=t0 + np.arange(n) / rate, force_N=np.stack(F_all, axis=1),
                       cop_mm=np.stack(cop_all, axis=1), free_moment_Nmm=np.stack(free_all, axis=1),
                       names=tuple(f"FP{k + 1}" for k in range(used)), rate_hz=rate,
                       vertical_axis=axes[0], source=str(source), moment_Nmm=np.stack(M_all, axis=1))
