"""TRC marker files (OpenSim / Motion Analysis) → :class:`~articular.io.motion.MarkerSet`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.io.motion.series import (
    LENGTH_TO_MM,
    RATE_TOLERANCE,
    MarkerSet,
    _as_time,
    _duplicates,
    _lines,
    check_marker_units,
)


def read_trc(path: str | Path) -> MarkerSet:
    """Read an OpenSim / Motion Analysis ``.trc`` marker file.

    Layout (tab-separated): ``PathFileType`` line; a key line (``DataRate CameraRate NumFrames
    NumMarkers Units …``) and its value line; ``Frame# Time name1 <tab><tab> name2 …``; the
    ``X1 Y1 Z1 X2 …`` line; then one line per frame. Blank or missing cells are missing markers
    (NaN). ``NumFrames`` and ``NumMarkers`` are checked against the body.

    Parameters
    ----------
    path : str or Path
        The ``.trc`` file.

    Returns
    -------
    MarkerSet
        Positions in the file's ``Units`` (``mm`` or ``m``), times from the ``Time`` column,
        rate from ``DataRate``.
    """
    p, lines = _lines(path, "TRC marker")
    if not lines[0].startswith("PathFileType"):
        raise InputError(
            f"{p}: line 1 should start with 'PathFileType' (OpenSim / Motion Analysis TRC header), "
            f"got {lines[0][:40]!r}; is this a TRC file?"
        )
    if len(lines) < 5:
        raise InputError(f"{p}: the TRC header needs 5 lines (PathFileType, keys, values, marker "
                         f"names, X1 Y1 Z1), the file has {len(lines)}")
    keys = [k.strip() for k in lines[1].split("\t")]
    values = [v.strip() for v in lines[2].split("\t")]
    while keys and not keys[-1]:
        keys.pop()
    filled = [v for v in values if v]
    if len(filled) == len(keys) and len(values) != len(keys):
        values = filled  # values padded with extra tabs (OpenSim's Rajagopal example: "100.0\t\t  100.0")
    header = dict(zip(keys, values + [""] * (len(keys) - len(values))))
    missing = [k for k in ("DataRate", "NumFrames", "NumMarkers", "Units") if not header.get(k)]
    if missing:
        raise InputError(f"{p}: TRC header lines 2–3 lack {missing}; line 2 must name DataRate, "
                         f"CameraRate, NumFrames, NumMarkers, Units… and line 3 give their values")

    def number(key: str, kind: type) -> Any:
        try:
            value = kind(float(header[key])) if kind is int else float(header[key])
        except ValueError:
            raise InputError(f"{p}: header {key}={header[key]!r} (line 3) is not a number") from None
        if not value > 0:
            raise InputError(f"{p}: header {key}={header[key]!r} (line 3) must be > 0")
        return value

    rate, n_frames_hdr, n_markers_hdr = number("DataRate", float), number("NumFrames", int), number("NumMarkers", int)
    units = header["Units"].lower()
    if units not in LENGTH_TO_MM:
        raise InputError(f"{p}: header Units={header['Units']!r} (line 3); expected one of {sorted(LENGTH_TO_MM)}")
    cells = lines[3].split("\t")
    if len(cells) < 2 or cells[0].strip() != "Frame#" or cells[1].strip().lower() != "time":
        raise InputError(f"{p}: line 4 should start with 'Frame#<tab>Time' then the marker names, "
                         f"got {lines[3][:40]!r}")
    names = [c.strip() for c in cells[2:] if c.strip()]
    if dup := _duplicates(names):
        raise InputError(f"{p}: duplicated marker name(s) {dup} on line 4; rename them")
    if len(names) != n_markers_hdr:
        raise InputError(f"{p}: header NumMarkers={n_markers_hdr} but line 4 names {len(names)} markers; "
                         f"fix NumMarkers (line 3) or the marker-name line")
    n_cols = 2 + 3 * len(names)
    columns = ["Frame#", "Time"] + [f"{n} {a}" for n in names for a in "XYZ"]
    rows: list[list[float]] = []
    for lineno, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        if "\t" not in line and len(line.split()) > 1:
            raise InputError(f"{p}: line {lineno} is not tab-separated; TRC cells are separated by tabs")
        cells = line.split("\t")
        if len(cells) > n_cols and any(c.strip() for c in cells[n_cols:]):
            raise InputError(f"{p}: line {lineno} has {len(cells)} cells but the header implies {n_cols} "
                             f"(Frame#, Time and X/Y/Z of {len(names)} markers)")
        cells = (cells + [""] * n_cols)[:n_cols]
        row = []
        for j, cell in enumerate(cells):
            cell = cell.strip()
            if not cell:
                if j < 2:
                    raise InputError(f"{p}: line {lineno}: column {columns[j]!r} is blank; every frame needs it")
                row.append(math.nan)
                continue
            try:
                row.append(float(cell))
            except ValueError:
                raise InputError(f"{p}: line {lineno}, column {columns[j]!r}: {cell!r} is not a number") from None
        rows.append(row)
    if not rows:
        raise InputError(f"{p}: no data rows after the 5 header lines")
    if len(rows) != n_frames_hdr:
        raise InputError(f"{p}: header NumFrames={n_frames_hdr} but the file holds {len(rows)} data rows; "
                         f"fix NumFrames (line 3) or the truncated data")
    data = np.array(rows)
    time = _as_time(data[:, 1], str(p))
    dev = float(np.max(np.abs(time - (time[0] + np.arange(time.size) / rate))))
    if dev > RATE_TOLERANCE / rate:
        raise InputError(f"{p}: the Time column departs by up to {dev * 1e3:.4g} ms from DataRate={rate:g} Hz "
                         f"(frames dropped?); fix DataRate or fill the missing frames")
    positions = data[:, 2:].reshape(len(rows), len(names), 3)
    check_marker_units(positions, units, f"{p}: header Units={header['Units']!r} (line 3)")
    return MarkerSet(time_s=time, positions=positions, names=tuple(names), units=units, rate_hz=rate, source=str(p))

