"""Motion data in and out: markers (TRC, C3D), OpenSim tables (.mot / .sto) and force plates.

Three containers hold everything the musculoskeletal stage reads:

* :class:`TimeSeries` — a time column plus named float columns (an OpenSim ``.mot`` / ``.sto``
  table: joint angles, generalised forces, raw ground-reaction columns).
* :class:`MarkerSet` — marker trajectories ``(n_frames, n_markers, 3)`` in the file's length
  unit (``"mm"`` or ``"m"``, stated in :attr:`MarkerSet.units`); NaN where a marker is missing.
* :class:`ForcePlates` — per-plate ground reaction force (N), centre of pressure (mm) and free
  moment (N·mm) in the **lab frame**, whatever file they came from.

Units are kept as the file states them and converted only where a container says so
(:meth:`MarkerSet.to_mm`, :class:`ForcePlates` always N / mm / N·mm). OpenSim files carry no
per-column units: :attr:`TimeSeries.units` is ``"unknown"`` unless the caller states them.

Time columns written by OpenSim (and by most TRC exporters) are rounded to a few decimals
(``0.017`` for frame 2 at 60 Hz). :attr:`TimeSeries.rate_hz` accepts that rounding up to
:data:`RATE_TOLERANCE` of a sample interval, and :meth:`TimeSeries.uniform_time` replaces the
column by the exact ``t0 + k / rate``.

C3D files are read with ``ezc3d`` (≥ 1.7), which already returns analog samples in physical
units, ``(stored − ANALOG:OFFSET) · ANALOG:SCALE · ANALOG:GEN_SCALE``; they are not scaled again.

The readers and writers live in one module per format (:mod:`~articular.io.motion.trc`,
:mod:`~articular.io.motion.storage` for .mot / .sto, :mod:`~articular.io.motion.grf` for
OpenSim ground reactions, :mod:`~articular.io.motion.c3d`), the containers in
:mod:`~articular.io.motion.series`; everything public is importable from here.
"""

from articular.io.motion.c3d import read_c3d
from articular.io.motion.grf import external_force_identifiers, force_plates_from_mot, read_external_loads
from articular.io.motion.series import (
    COP_MIN_FORCE_N,
    LENGTH_TO_MM,
    RATE_TOLERANCE,
    ForcePlates,
    MarkerSet,
    TimeSeries,
    estimate_rate,
)
from articular.io.motion.storage import read_mot, read_sto, write_mot, write_sto
from articular.io.motion.trc import read_trc

__all__ = [
    "COP_MIN_FORCE_N",
    "LENGTH_TO_MM",
    "RATE_TOLERANCE",
    "ForcePlates",
    "MarkerSet",
    "TimeSeries",
    "estimate_rate",
    "external_force_identifiers",
    "force_plates_from_mot",
    "read_c3d",
    "read_external_loads",
    "read_mot",
    "read_sto",
    "read_trc",
    "write_mot",
    "write_sto",
]
