"""The motion containers — :class:`TimeSeries`, :class:`MarkerSet`, :class:`ForcePlates` — and
the helpers the readers share (time columns, rates, name checks, file access)."""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError

#: Largest deviation of a time column from ``t0 + k / rate`` still called uniform, as a
#: fraction of one sample interval (covers 3-decimal rounding up to 200 Hz).
RATE_TOLERANCE = 0.1
#: Length units accepted for markers and force-plate points, and their factor to mm.
LENGTH_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
#: Below this vertical force (N) the centre of pressure is undefined and stored as NaN.
COP_MIN_FORCE_N = 10.0


def _near(name: str, options: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(options), n=5, cutoff=0.5)
    if close:
        return f"; did you mean {', '.join(repr(c) for c in close)}?"
    shown = ", ".join(repr(o) for o in list(options)[:12])
    return f"; available: {shown}{' …' if len(options) > 12 else ''}"


def _duplicates(names: Sequence[str]) -> list[str]:
    seen: set[str] = set()
    return sorted({n for n in names if n in seen or seen.add(n)})  # type: ignore[func-returns-value]


def _existing(path: str | Path, what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such {what} file; check the path (cwd is {Path.cwd()})")
    if p.stat().st_size == 0:
        raise InputError(f"{p}: the {what} file is empty; re-export it from the capture software")
    return p


def _lines(path: str | Path, what: str) -> tuple[Path, list[str]]:
    p = _existing(path, what)
    lines = p.read_text(encoding="utf-8", errors="replace").splitlines()
    if not any(line.strip() for line in lines):
        raise InputError(f"{p}: the {what} file holds only blank lines; re-export it")
    return p, lines


def _as_time(time_s: Any, source: str) -> np.ndarray:
    t = np.array(time_s, dtype=float)
    if t.ndim != 1:
        raise InputError(f"{source}: time_s must be 1-D (n,), got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{source}: time_s holds NaN or infinity at row {int(np.argmin(np.isfinite(t)))}")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise InputError(
            f"{source}: time must increase strictly, but row {k + 1} ({t[k + 1]:.6g} s) does not "
            f"follow row {k} ({t[k]:.6g} s); remove the duplicated or unsorted rows"
        )
    return t


def estimate_rate(time_s: np.ndarray, *, source: str = "time", tolerance: float = RATE_TOLERANCE) -> float:
    """Sampling rate (Hz) of a time column that must be uniform up to file rounding.

    Parameters
    ----------
    time_s : (n,) float
        Strictly increasing times (s), ``n ≥ 2``.
    source : str
        File or name for messages.
    tolerance : float
        Largest accepted ``|t_k − (t_0 + k / rate)|`` as a fraction of one sample interval.

    Returns
    -------
    float
        ``(n − 1) / (t_end − t_0)``, snapped to the nearest whole hertz when within 0.01 % of it
        (capture systems sample at whole rates; the file's rounded end time is the only error).

    Raises
    ------
    InputError
        Fewer than two samples, or a deviation beyond ``tolerance`` (the message gives it).
    """
    t = np.asarray(time_s, dtype=float)
    if t.size < 2:
        raise InputError(f"{source}: a sampling rate needs at least two samples, got {t.size}")
    rate = (t.size - 1) / (t[-1] - t[0])
    if round(rate) > 0 and abs(rate - round(rate)) <= 1e-4 * rate:
        rate = float(round(rate))
    dev = float(np.max(np.abs(t - (t[0] + np.arange(t.size) / rate))))
    if dev > tolerance / rate:
        raise InputError(
            f"{source}: time is not uniformly sampled: max deviation {dev * 1e3:.4g} ms from "
            f"t0 + k/{rate:.6g} Hz, more than {tolerance:g} of a sample interval "
            f"({tolerance / rate * 1e3:.4g} ms); resample() onto a uniform time first"
        )
    return float(rate)


@dataclass(frozen=True, eq=False)
class TimeSeries:
    """Named float columns sampled at ``time_s`` (an OpenSim ``.mot`` / ``.sto`` table).

    Parameters
    ----------
    time_s : (n,) float
        Strictly increasing time (s).
    data : (n, m) float
        One column per label (NaN allowed where the file says ``nan``).
    labels : tuple of str
        Unique column names, not including the time column.
    units : dict or str
        Unit of each column (``"deg"``, ``"N"``, ``"N·m"``, …) or one unit for all of them.
        Columns not named get ``"unknown"``; OpenSim files state no per-column units.
    source : str
        File the data came from (used in messages).
    in_degrees : bool or None
        The file's ``inDegrees`` flag (rotational columns in degrees); ``None`` if not stated.
    """

    time_s: np.ndarray
    data: np.ndarray
    labels: tuple[str, ...]
    units: Mapping[str, str] | str = "unknown"
    source: str = ""
    in_degrees: bool | None = None

    def __post_init__(self) -> None:
        src = self.source or "<TimeSeries>"
        t = _as_time(self.time_s, src)
        d = np.array(self.data, dtype=float)
        labels = tuple(str(x) for x in self.labels)
        if d.ndim == 1 and len(labels) == 1:
            d = d[:, None]
        if d.ndim != 2 or d.shape[0] != t.size:
            raise InputError(f"{src}: data must be (n, m) with n = {t.size} time samples, got {d.shape}")
        if len(labels) != d.shape[1]:
            raise InputError(f"{src}: {len(labels)} labels for {d.shape[1]} data columns")
        if dup := _duplicates(labels):
            raise InputError(f"{src}: duplicated column name(s) {dup}; every column needs its own name")
        if isinstance(self.units, str):
            units = dict.fromkeys(labels, self.units)
        else:
            unknown = [k for k in self.units if k not in labels]
            if unknown:
                raise InputError(f"{src}: units given for unknown column(s) {unknown}")
            units = {lab: str(self.units.get(lab, "unknown")) for lab in labels}
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "data", d)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "units", units)

    @property
    def n_frames(self) -> int:
        """Number of time samples."""
        return int(self.time_s.size)

    def _index(self, name: str) -> int:
        try:
            return self.labels.index(name)
        except ValueError:
            raise InputError(
                f"{self.source or '<TimeSeries>'}: no column {name!r}{_near(name, self.labels)}"
            ) from None

    def column(self, name: str) -> np.ndarray:
        """Values of column ``name`` (``"time"`` gives :attr:`time_s`), shape (n,)."""
        if name.lower() == "time" and name not in self.labels:
            return self.time_s
        return self.data[:, self._index(name)]

    def unit(self, name: str) -> str:
        """Unit of column ``name``."""
        return self.units[self.labels[self._index(name)]]

    def select(self, names: Sequence[str]) -> TimeSeries:
        """A copy holding only ``names`` (in that order)."""
        if isinstance(names, str):
            names = [names]
        idx = [self._index(n) for n in names]
        return replace(self, data=self.data[:, idx], labels=tuple(names),
                       units={n: self.units[n] for n in names})

    def between(self, t0: float, t1: float) -> TimeSeries:
        """Rows with ``t0 ≤ t ≤ t1`` (s; 1 ns slack for rounded file times)."""
        if not t1 > t0:
            raise InputError(f"between: need t0 < t1, got t0={t0!r} s, t1={t1!r} s")
        keep = (self.time_s >= t0 - 1e-9) & (self.time_s <= t1 + 1e-9)
        if not keep.any():
            raise InputError(
                f"{self.source or '<TimeSeries>'}: no sample in [{t0:g}, {t1:g}] s; the data "
                f"span {self.time_s[0]:g}–{self.time_s[-1]:g} s"
            )
        return replace(self, time_s=self.time_s[keep], data=self.data[keep])

    def resample(self, new_time: Any) -> TimeSeries:
        """Linear interpolation of every column at ``new_time`` (s), which must lie in range."""
        t = _as_time(new_time, "resample: new_time")
        lo, hi = self.time_s[0], self.time_s[-1]
        if t.size and (t[0] < lo - 1e-9 or t[-1] > hi + 1e-9):
            raise InputError(
                f"resample: new_time spans {t[0]:g}–{t[-1]:g} s but {self.source or 'the data'} "
                f"covers only {lo:g}–{hi:g} s; interpolation does not extrapolate"
            )
        t = np.clip(t, lo, hi)
        data = np.column_stack([np.interp(t, self.time_s, c) for c in self.data.T]) if self.data.shape[1] \
            else np.empty((t.size, 0))
        return replace(self, time_s=t, data=data)

    @property
    def rate_hz(self) -> float:
        """Sampling rate (Hz); raises :class:`InputError` if the time is not uniform.

        See :func:`estimate_rate` for the tolerance (rounded file times are accepted).
        """
        return estimate_rate(self.time_s, source=self.source or "<TimeSeries>")

    def uniform_time(self, rate_hz: float | None = None) -> TimeSeries:
        """A copy with the exact times ``t0 + k / rate`` (s), ``t0`` the first file time.

        ``rate_hz`` defaults to :attr:`rate_hz`. This removes the rounding of the time column
        that OpenSim (IK, ID) and TRC exporters write.
        """
        rate = self.rate_hz if rate_hz is None else float(rate_hz)
        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f"uniform_time: rate_hz must be > 0, got {rate_hz!r}")
        return replace(self, time_s=self.time_s[0] + np.arange(self.n_frames) / rate)


@dataclass(frozen=True, eq=False)
class MarkerSet:
    """Marker trajectories.

    Parameters
    ----------
    time_s : (n,) float
        Frame times (s) as in the file.
    positions : (n, n_markers, 3) float
        Lab-frame coordinates in :attr:`units`; NaN (all three) where a marker is missing.
    names : tuple of str
        Unique marker names.
    units : {"mm", "cm", "m"}
        Length unit of ``positions``.
    rate_hz : float
        Frame rate (Hz) stated by the file.
    source : str
        File the data came from.
    """

    time_s: np.ndarray
    positions: np.ndarray
    names: tuple[str, ...]
    units: str
    rate_hz: float
    source: str = ""

    def __post_init__(self) -> None:
        src = self.source or "<MarkerSet>"
        t = _as_time(self.time_s, src)
        pos = np.array(self.positions, dtype=float)
        names = tuple(str(n) for n in self.names)
        if pos.ndim != 3 or pos.shape[0] != t.size or pos.shape[2] != 3 or pos.shape[1] != len(names):
            raise InputError(
                f"{src}: positions must be (n_frames={t.size}, n_markers={len(names)}, 3), got {pos.shape}"
            )
        if dup := _duplicates(names):
            raise InputError(f"{src}: duplicated marker name(s) {dup}; rename them in the capture software")
        if self.units not in LENGTH_TO_MM:
            raise InputError(f"{src}: units must be one of {sorted(LENGTH_TO_MM)}, got {self.units!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(f"{src}: rate_hz must be a positive number, got {self.rate_hz!r}")
        # a marker is missing as a whole: one blank coordinate blanks the three
        pos[np.isnan(pos).any(axis=2)] = np.nan
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "rate_hz", float(self.rate_hz))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.time_s.size)

    def index(self, name: str) -> int:
        """Column of marker ``name`` in :attr:`positions`."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(
                f"{self.source or '<MarkerSet>'}: no marker {name!r}{_near(name, self.names)}"
            ) from None

    def marker(self, name: str) -> np.ndarray:
        """Trajectory of ``name``, shape (n, 3), in :attr:`units`."""
        return self.positions[:, self.index(name), :]

    def select(self, names: Sequence[str]) -> MarkerSet:
        """A copy holding only ``names`` (in that order)."""
        idx = [self.index(n) for n in names]
        return replace(self, positions=self.positions[:, idx, :], names=tuple(names))

    def to_mm(self) -> MarkerSet:
        """A copy in millimetres."""
        return replace(self, positions=self.positions * LENGTH_TO_MM[self.units], units="mm")

    def uniform_time(self) -> MarkerSet:
        """A copy with the exact frame times ``t0 + k / rate_hz`` (s)."""
        return replace(self, time_s=self.time_s[0] + np.arange(self.n_frames) / self.rate_hz)


@dataclass(frozen=True, eq=False)
class ForcePlates:
    """Ground reaction loads of one or more force plates, lab frame, N / mm / N·mm.

    Parameters
    ----------
    time_s : (n,) float
        Sample times (s), uniform at :attr:`rate_hz`.
    force_N : (n, n_plates, 3) float
        Ground reaction force **acting on the body** (N): the opposite of the force the
        subject applies to the plate. Its :attr:`vertical_axis` component is positive in stance.
    cop_mm : (n, n_plates, 3) float
        Centre of pressure on the plate surface (mm). NaN where the vertical force is below
        ``cop_min_force_N`` (10 N by default): there the centre of pressure is undefined.
    free_moment_Nmm : (n, n_plates, 3) float
        Moment on the body about the centre of pressure (N·mm) — the free moment, along the
        plate normal. NaN where ``cop_mm`` is NaN.
    names : tuple of str
        Plate names (``"FP1"``…, or the OpenSim force identifier such as ``"ground_force_v"``).
    rate_hz : float
        Sampling rate (Hz).
    vertical_axis : int
        Lab axis (0 = x, 1 = y, 2 = z) that points up, along the plate normal.
    source : str
        File the data came from.
    moment_Nmm : (n, n_plates, 3) float or None
        Moment on the body about the centre of the plate's working surface (N·mm), lab frame.
        Only C3D plates have it (OpenSim GRF files store the free moment only).
    """

    time_s: np.ndarray
    force_N: np.ndarray
    cop_mm: np.ndarray
    free_moment_Nmm: np.ndarray
    names: tuple[str, ...]
    rate_hz: float
    vertical_axis: int
    source: str = ""
    moment_Nmm: np.ndarray | None = None

    def __post_init__(self) -> None:
        src = self.source or "<ForcePlates>"
        t = _as_time(self.time_s, src)
        shape = (t.size, len(self.names), 3)
        for field in ("force_N", "cop_mm", "free_moment_Nmm", "moment_Nmm"):
            value = getattr(self, field)
            if value is None and field == "moment_Nmm":
                continue
            arr = np.array(value, dtype=float)
            if arr.shape != shape:
                raise InputError(f"{src}: {field} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, field, arr)
        if self.vertical_axis not in (0, 1, 2):
            raise InputError(f"{src}: vertical_axis must be 0, 1 or 2, got {self.vertical_axis!r}")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def n_plates(self) -> int:
        """Number of plates."""
        return len(self.names)

    def index(self, plate: str | int) -> int:
        """Index of a plate given by name or index."""
        if isinstance(plate, (int, np.integer)):
            if not 0 <= plate < self.n_plates:
                raise InputError(f"{self.source}: plate index {plate} out of range 0–{self.n_plates - 1}")
            return int(plate)
        try:
            return self.names.index(plate)
        except ValueError:
            raise InputError(f"{self.source}: no force plate {plate!r}{_near(plate, self.names)}") from None

    def vertical_force(self, plate: str | int) -> np.ndarray:
        """Vertical ground reaction force of one plate (N, positive up), shape (n,)."""
        return self.force_N[:, self.index(plate), self.vertical_axis]


#: Plausible per-frame span of a marker set (mm): a finger segment to a horse.
MARKER_SPAN_MM = (20.0, 5000.0)


def check_marker_units(positions: np.ndarray, units: str, where: str) -> None:
    """Refuse marker data whose size contradicts the declared length unit.

    The span of a frame (diagonal of the box between the 5th and 95th percentiles of its
    markers' coordinates, so that a stray channel does not decide it), taken as the median over
    frames with at least two markers, must lie within :data:`MARKER_SPAN_MM` once converted:
    a hand marker set spans ≈ 0.1–0.3 m, a person ≈ 1–2 m, a horse ≈ 2–3 m.

    Raises
    ------
    InputError
        Naming the span, the unit the data look like, and the header field to fix.
    """
    pts = np.asarray(positions, float)
    counts = np.sum(np.all(np.isfinite(pts), axis=2), axis=1)
    frames = pts[counts >= 2]
    if frames.size == 0:
        return
    lo_hi = np.nanpercentile(frames, [5.0, 95.0], axis=1)  # (2, frames, 3)
    span = np.linalg.norm(lo_hi[1] - lo_hi[0], axis=1)
    span_mm = float(np.nanmedian(span)) * LENGTH_TO_MM[units]
    lo, hi = MARKER_SPAN_MM
    if lo <= span_mm <= hi or span_mm == 0.0:
        return
    fits = [u for u, f in LENGTH_TO_MM.items() if lo <= span_mm / LENGTH_TO_MM[units] * f <= hi]
    hint = f"the numbers look like {' or '.join(fits)}: fix the unit" if fits else "check the file's scale"
    raise InputError(
        f"{where}: with that unit the markers span {span_mm / 1000:.4g} m per frame (median), outside the "
        f"{lo / 1000:g}–{hi / 1000:g} m of any body marker set; {hint}")
