"""OpenSim ground-reaction files: the GRF ``.mot`` → :class:`~articular.io.motion.ForcePlates`, and
the ExternalLoads XML → which body each force set is applied to."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from articular.errors import InputError
from articular.io.motion.series import COP_MIN_FORCE_N, LENGTH_TO_MM, ForcePlates, TimeSeries, _existing
from articular.io.motion.storage import read_mot

_AXES = {"x": 0, "y": 1, "z": 2}


def force_plates_from_mot(
    source: TimeSeries | str | Path,
    *,
    identifiers: list[tuple[str, str, str]] | None = None,
    point_units: str | None = None,
    vertical_axis: str = "y",
    cop_min_force_N: float = COP_MIN_FORCE_N,
) -> ForcePlates:
    """Ground reaction loads from an OpenSim GRF ``.mot`` (``ground_force_vx`` … columns).

    Each plate is a column set ``{prefix}ground_force_v{x,y,z}`` (force on the body, N),
    ``{prefix}ground_force_p{x,y,z}`` (centre of pressure) and ``{prefix}ground_torque_{x,y,z}``
    (free moment), the prefix being ``""``, ``"1_"``, … as in an ExternalLoads XML.

    Parameters
    ----------
    source : TimeSeries, str or Path
        The table or its file.
    identifiers : list of (force, point, torque) identifiers, or None
        The column stems of each plate as an ExternalLoads XML names them
        (:func:`external_force_identifiers`), e.g. Rajagopal's ``("ground_force_r_v",
        "ground_force_r_p", "ground_torque_r_")``. ``None``: the ``{prefix}ground_force_v``
        convention of OpenSim's other examples.
    point_units : {"m", "mm"} or None
        Length unit of the points (torques are in N·that unit). ``None`` detects it: OpenSim
        writes metres, so loaded centres of pressure all within 5 of the origin mean ``"m"``
        and beyond 50 mean ``"mm"``; anything between is refused (state it).
    vertical_axis : {"x", "y", "z"}
        Lab axis pointing up (OpenSim: ``"y"``).
    cop_min_force_N : float
        Vertical force (N) below which the centre of pressure is set to NaN.

    Returns
    -------
    ForcePlates
        Named by force identifier (``"ground_force_v"``, ``"1_ground_force_v"``), on the
        file's uniform time (:meth:`TimeSeries.uniform_time`), in N / mm / N·mm.
    """
    ts = source if isinstance(source, TimeSeries) else read_mot(source)
    src = ts.source or "<TimeSeries>"
    axis = _AXES.get(str(vertical_axis).lower())
    if axis is None:
        raise InputError(f"vertical_axis must be 'x', 'y' or 'z', got {vertical_axis!r}")
    if identifiers is None:
        prefixes = [lab[: -len("ground_force_vx")] for lab in ts.labels if lab.endswith("ground_force_vx")]
        if not prefixes:
            raise InputError(f"{src}: no '*ground_force_vx' column; an OpenSim GRF table has ground_force_v*, "
                             f"ground_force_p*, ground_torque_* (prefix '1_' for the second plate), or give the "
                             "ExternalLoads XML that names its columns")
        identifiers = [(f"{pre}ground_force_v", f"{pre}ground_force_p", f"{pre}ground_torque_") for pre in prefixes]
    force, point, torque = [], [], []
    for ids in identifiers:
        want = {kind: [f"{stem}{a}" for a in "xyz"] for kind, stem in zip("vpt", ids)}
        missing = [n for names in want.values() for n in names if n not in ts.labels]
        if missing:
            raise InputError(f"{src}: plate '{ids[0]}' lacks column(s) {missing} (columns are the ExternalLoads "
                             "identifiers followed by x, y, z)")
        force.append(np.column_stack([ts.column(n) for n in want["v"]]))
        point.append(np.column_stack([ts.column(n) for n in want["p"]]))
        torque.append(np.column_stack([ts.column(n) for n in want["t"]]))
    F, P, T = (np.stack(x, axis=1) for x in (force, point, torque))
    loaded = np.abs(F[..., axis]) >= cop_min_force_N
    if point_units is None:
        if not loaded.any():
            raise InputError(f"{src}: no sample has a vertical force ≥ {cop_min_force_N:g} N, so the point "
                             f"units cannot be detected; pass point_units='m' or 'mm'")
        reach = float(np.max(np.abs(P[loaded])))
        if reach <= 5.0:
            point_units = "m"
        elif reach >= 50.0:
            point_units = "mm"
        else:
            raise InputError(f"{src}: centres of pressure reach {reach:g} from the origin, which is "
                             f"neither metres nor millimetres clearly; pass point_units='m' or 'mm'")
    if point_units not in LENGTH_TO_MM:
        raise InputError(f"point_units must be one of {sorted(LENGTH_TO_MM)}, got {point_units!r}")
    scale = LENGTH_TO_MM[point_units]
    cop = np.where(loaded[..., None], P * scale, np.nan)
    free = np.where(loaded[..., None], T * scale, np.nan)
    uniform = ts.uniform_time()
    return ForcePlates(time_s=uniform.time_s, force_N=F, cop_mm=cop, free_moment_Nmm=free,
                       names=tuple(ids[0] for ids in identifiers), rate_hz=uniform.rate_hz,
                       vertical_axis=axis, source=src)


def _external_forces(path: str | Path) -> tuple[Path, list[ET.Element]]:
    """The ``<ExternalForce>`` elements of an ExternalLoads XML (file checked, XML parsed)."""
    p = _existing(path, "ExternalLoads XML")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{p}: not well-formed XML ({exc})") from None
    return p, list(root.iter("ExternalForce"))


def read_external_loads(path: str | Path) -> dict[str, str]:
    """Map each ``force_identifier`` of an OpenSim ExternalLoads XML to its ``applied_to_body``.

    For ``subject01_walk_grf.xml``: ``{"ground_force_v": "calcn_r", "1_ground_force_v": "calcn_l"}``.
    """
    p, forces = _external_forces(path)
    out = {}
    for force in forces:
        ident, body = force.findtext("force_identifier"), force.findtext("applied_to_body")
        if ident and body:
            out[ident.strip()] = body.strip()
    if not out:
        raise InputError(f"{p}: no <ExternalForce> with force_identifier and applied_to_body")
    return out


def external_force_identifiers(path: str | Path) -> list[tuple[str, str, str]]:
    """``(force, point, torque)`` identifier of each ExternalForce of an ExternalLoads XML.

    OpenSim's own examples name them differently (``ground_force_v`` / ``1_ground_force_v`` in
    Gait2354, ``ground_force_r_v`` / ``ground_force_l_v`` in Rajagopal 2015); the GRF columns are
    these stems followed by ``x``, ``y``, ``z``.
    """
    p, forces = _external_forces(path)
    out = []
    for force in forces:
        ids = tuple((force.findtext(tag) or "").strip() for tag in ("force_identifier", "point_identifier",
                                                                      "torque_identifier"))
        if not ids[0]:
            continue
        if not ids[1] or not ids[2]:
            raise InputError(f"{p}: ExternalForce {force.get('name')!r} names a force_identifier but no "
                             "point_identifier or torque_identifier; give all three")
        out.append(ids)
    if not out:
        raise InputError(f"{p}: no <ExternalForce> with a force_identifier")
    return out
