"""Quiet, checked access to OpenSim (the ``opensim`` pip package, ≥ 4.5).

OpenSim's logger writes every message to the console **and** to ``opensim.log`` in the current
working directory, created on the first message; model summaries (``MODEL: …``) go to the
console whatever the level. :func:`opensim_module` removes the file sink as soon as OpenSim is
imported (before anything is logged). :func:`opensim_log` captures what OpenSim logs while a
tool runs into a string (quoted in error messages, written beside the tool's results, and sent
to the Python logger ``articular.opensim`` at DEBUG level), points the process's standard output
at ``/dev/null`` meanwhile, and restores the previous logger level afterwards. The file sink is
not restored: re-adding it would write ``opensim.log`` into the cwd again.

OpenSim tools may report success while their result is empty or garbage;
:func:`read_tool_output` checks the file they wrote (present, expected frames and columns,
finite values) and raises :class:`OpenSimToolError` with the tail of OpenSim's log otherwise.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import math
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from articular.errors import ArticularError, InputError, MissingDependencyError
from articular.io.motion import TimeSeries, read_sto
from articular.io.output import prepare_output_dir

#: Logger level while OpenSim runs (``"Off"``, ``"Critical"``, ``"Error"``, ``"Warn"``, ``"Info"``…).
#: Info keeps the per-frame lines that explain a failure; the console does not see them.
LOG_LEVEL = "Info"
#: Whether :func:`opensim_log` silences the process's standard output (fd 1) while OpenSim runs.
SILENCE_STDOUT = True
#: Lines of OpenSim's log quoted in error messages.
LOG_TAIL_LINES = 12
#: Largest difference (s) between a tool's output time and the input frame time it stands for
#: (OpenSim writes 8 decimals and shifts inverse-dynamics times by ≈ 5e-7 s).
TIME_MATCH_S = 1e-5

_OSIM: ModuleType | None = None
_GEOMETRY_DIRS: set[str] = set()
_LOGGER = logging.getLogger("articular.opensim")


class OpenSimToolError(ArticularError, RuntimeError):
    """An OpenSim tool failed, or claimed success but wrote no usable result."""


def opensim_module() -> ModuleType:
    """The ``opensim`` module, imported once with its ``opensim.log`` file sink removed.

    Raises
    ------
    MissingDependencyError
        OpenSim is not installed (the message names the extra that installs it).
    """
    global _OSIM
    if _OSIM is None:
        try:
            import opensim
        except ImportError as exc:
            raise MissingDependencyError(
                "motion capture to pressure ('articular gait', articular.musculoskeletal) runs OpenSim, which is "
                "not installed: pip install \"articular[opensim]\" (OpenSim's wheels cover fewer platforms than "
                f"the rest of articular, so it is an extra; {exc})") from None
        opensim.Logger.removeFileSink()
        _OSIM = opensim
    return _OSIM


def _flush_c_stdout() -> None:
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def _stdout_silenced(enabled: bool) -> Iterator[None]:
    """Point file descriptor 1 at the null device (C++ ``std::cout`` / spdlog included)."""
    try:
        saved = os.dup(1) if enabled else None
    except OSError:  # no usable fd 1 (embedded interpreter): nothing to silence
        saved = None
    if saved is None:
        yield
        return
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        _flush_c_stdout()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


@contextlib.contextmanager
def opensim_log(level: str = LOG_LEVEL, *, silence_stdout: bool | None = None) -> Iterator[Any]:
    """Capture OpenSim's messages at ``level``; yields the ``opensim.StringLogSink``.

    Parameters
    ----------
    level : str
        OpenSim logger level inside the block; the previous level is restored on exit.
    silence_stdout : bool or None
        Redirect fd 1 to the null device inside the block (default :data:`SILENCE_STDOUT`).
        What OpenSim logs is still captured, and sent to the ``articular.opensim`` Python
        logger at DEBUG level on exit.
    """
    osim = opensim_module()
    previous = osim.Logger.getLevelString()
    sink = osim.StringLogSink()
    with _stdout_silenced(SILENCE_STDOUT if silence_stdout is None else silence_stdout):
        osim.Logger.addSink(sink)
        osim.Logger.setLevelString(level)
        try:
            yield sink
        finally:
            osim.Logger.setLevelString(previous)
            osim.Logger.removeSink(sink)
    if _LOGGER.isEnabledFor(logging.DEBUG) and str(sink.getString()).strip():
        _LOGGER.debug("OpenSim:\n%s", sink.getString())


def log_tail(log: Any, n_lines: int = LOG_TAIL_LINES) -> str:
    """Last ``n_lines`` of a captured log (a string or a sink), for an error message ('' if none)."""
    text = log if isinstance(log, str) else str(log.getString())
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        return ""
    return "\nOpenSim log (last lines):\n  " + "\n  ".join(lines[-n_lines:])


#: Parsed models by (path, size, mtime): each load_model call returns a copy of one of these.
_MODELS: dict[tuple[str, int, int], Any] = {}
_MAX_CACHED_MODELS = 4


def load_model(path: str | Path) -> Any:
    """Load an OpenSim model, with its geometry found and logging quiet, and initialise it.

    The model's folder and its ``Geometry/`` subfolder are added to the geometry search path
    (``ModelVisualizer.addDirToGeometrySearchPaths``), so mesh files are found whatever the cwd.

    A pipeline asks for the same file several times (IK, SO, JR, body poses): the file is parsed
    once per process and every call gets its own copy (``Model(model)``, ≈ 8 ms against
    ≈ 65 ms for parsing gait10dof18musc, more for larger models), so callers may change theirs
    freely. A file changed on disk (size or modification time) is parsed again.

    Parameters
    ----------
    path : str or Path
        The ``.osim`` file.

    Returns
    -------
    opensim.Model
        The model after ``initSystem()``.

    Raises
    ------
    InputError
        The file is missing, OpenSim cannot load or initialise it (OpenSim's message is quoted),
        or it defines no coordinates (not a model).
    """
    osim = opensim_module()
    p = Path(path).expanduser().resolve()
    if not p.is_file():
        raise InputError(f"{p}: no such OpenSim model file; check the path (cwd is {Path.cwd()})")
    for folder in (p.parent, p.parent / "Geometry"):
        if folder.is_dir() and str(folder) not in _GEOMETRY_DIRS:  # the search path is global
            osim.ModelVisualizer.addDirToGeometrySearchPaths(str(folder))
            _GEOMETRY_DIRS.add(str(folder))
    stat = p.stat()
    key = (str(p), stat.st_size, stat.st_mtime_ns)
    with opensim_log() as sink:
        try:
            parsed = _MODELS.get(key)
            if parsed is None:
                parsed = osim.Model(str(p))
                parsed.initSystem()
                if parsed.getCoordinateSet().getSize() == 0:
                    raise InputError(f"{p}: OpenSim read no coordinates from this file — is it an OpenSim "
                                     f"model (<OpenSimDocument><Model>…)? Check the file")
                for old in [k for k in _MODELS if k[0] == key[0]]:  # an older version of the file
                    del _MODELS[old]
                if len(_MODELS) >= _MAX_CACHED_MODELS:
                    del _MODELS[next(iter(_MODELS))]
                _MODELS[key] = parsed
            try:
                model = osim.Model(parsed)
                model.initSystem()
            except RuntimeError:  # a component that does not copy: parse the file for this caller
                model = osim.Model(str(p))
                model.initSystem()
        except RuntimeError as exc:
            raise InputError(f"{p}: OpenSim cannot load this model: {_opensim_message(exc)}; "
                             f"open it in the OpenSim GUI or re-export it{log_tail(sink)}") from None
    return model


def _opensim_message(exc: BaseException) -> str:
    """OpenSim's message without SWIG's ``std::exception in '…':`` prefix, on one line."""
    text = str(exc)
    if text.startswith("std::exception in") and "': " in text:
        text = text.split("': ", 1)[1]
    return " ".join(text.split())


def run_tool(tool: Any, what: str, source: str, log_path: Path | None = None) -> str:
    """Run an OpenSim tool quietly and return its captured log.

    Parameters
    ----------
    tool : opensim.AbstractTool
        Configured tool (``InverseKinematicsTool``, ``InverseDynamicsTool``…).
    what : str
        Tool name for messages.
    source : str
        Input file named in messages.
    log_path : Path or None
        Where to write the captured log (beside the results), if anywhere.

    Raises
    ------
    OpenSimToolError
        ``run()`` raised or returned false (OpenSim's message and log tail are quoted).
    """
    ok, error = False, ""
    with opensim_log() as sink:
        try:
            ok = bool(tool.run())
        except RuntimeError as exc:
            error = _opensim_message(exc)
    log = str(sink.getString())
    if log_path is not None:
        Path(log_path).write_text(log, encoding="utf-8")
    if error:
        raise OpenSimToolError(f"{source}: OpenSim {what} failed: {error}{log_tail(log)}")
    if not ok:
        raise OpenSimToolError(f"{source}: OpenSim {what} returned failure{log_tail(log)}")
    return log


def is_rotational(coordinate: Any) -> bool:
    """Whether OpenSim treats ``coordinate`` as an angle (motion type ``Rotational``).

    OpenSim converts to degrees, and names ``_moment`` in inverse dynamics, only the
    ``Rotational`` coordinates; a ``Coupled`` one (a CustomJoint axis driven through a function,
    e.g. the pelvis translations of Gait2392) is written as it is, and named ``_force``.
    """
    return coordinate.getMotionType() == opensim_module().Coordinate.Rotational


def coordinate_units(model: Any) -> dict[str, str]:
    """``{coordinate: "deg" | "m"}``: the unit OpenSim writes (rotations in degrees)."""
    coords = model.getCoordinateSet()
    return {coords.get(i).getName(): "deg" if is_rotational(coords.get(i)) else "m" for i in range(coords.getSize())}


def marker_names(model: Any) -> list[str]:
    """Names of the model's markers."""
    markers = model.getMarkerSet()
    return [markers.get(i).getName() for i in range(markers.getSize())]


def body_names(model: Any) -> list[str]:
    """Names of the model's bodies, ``"ground"`` included."""
    bodies = model.getBodySet()
    return ["ground"] + [bodies.get(i).getName() for i in range(bodies.getSize())]


def read_tool_output(
    path: Path,
    *,
    expected_time_s: np.ndarray,
    exact_time_s: np.ndarray | None = None,
    expected_labels: Sequence[str],
    units: dict[str, str],
    what: str,
    log: str,
    in_degrees: bool | None,
) -> TimeSeries:
    """Read what an OpenSim tool wrote and check it; its rounded times replaced by exact ones.

    Parameters
    ----------
    path : Path
        The result file (``.mot`` / ``.sto``).
    expected_time_s : (n,) float
        Times (s) of the frames the tool was asked to solve, as the tool read them from its
        input; the output must match them within :data:`TIME_MATCH_S`.
    exact_time_s : (n,) float or None
        Times given to the result (default ``expected_time_s``): e.g. the exact ``t0 + k / rate``
        of marker frames whose file times are rounded.
    expected_labels : sequence of str
        Columns that must all be present (returned in this order).
    units : dict
        Unit of each expected column.
    what : str
        Tool name for messages.
    log : str
        Captured OpenSim log, quoted when the output is unusable.
    in_degrees : bool or None
        Value of :attr:`TimeSeries.in_degrees` of the result.

    Raises
    ------
    OpenSimToolError
        Missing or empty file, other frames or columns than expected, non-finite values.
    """
    hint = log_tail(log)
    if not path.is_file() or path.stat().st_size == 0:
        raise OpenSimToolError(f"{path}: OpenSim {what} reported success but wrote no result{hint}")
    try:
        ts = read_sto(path)
    except InputError as exc:
        raise OpenSimToolError(f"OpenSim {what} wrote an unreadable result: {exc}{hint}") from None
    missing = [lab for lab in expected_labels if lab not in ts.labels]
    if missing:
        raise OpenSimToolError(f"{path}: OpenSim {what} result lacks column(s) {missing}{hint}")
    want = np.asarray(expected_time_s, dtype=float)
    if ts.n_frames != want.size or np.max(np.abs(ts.time_s - want), initial=0.0) > TIME_MATCH_S:
        raise OpenSimToolError(
            f"{path}: OpenSim {what} wrote {ts.n_frames} frames ({_span(ts.time_s)}) but {want.size} "
            f"were asked for ({_span(want)}); the result is incomplete{hint}")
    ts = ts.select(list(expected_labels))
    bad = ~np.isfinite(ts.data)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise OpenSimToolError(
            f"{path}: OpenSim {what} result holds {int(bad.sum())} non-finite value(s), first "
            f"{ts.labels[col]!r} at t = {want[row]:.6g} s; the solve diverged{hint}")
    exact = want if exact_time_s is None else np.asarray(exact_time_s, dtype=float)
    return TimeSeries(time_s=exact, data=ts.data, labels=ts.labels, units=dict(units),
                      source=str(path), in_degrees=in_degrees)


def _span(t: np.ndarray) -> str:
    return f"{t[0]:.6g}–{t[-1]:.6g} s" if len(t) else "no time"


def check_time_range(time_range: Sequence[float] | None, what: str) -> tuple[float, float] | None:
    """``(t0, t1)`` as floats with ``t0 < t1``, or ``None``."""
    if time_range is None:
        return None
    try:
        t0, t1 = (float(x) for x in time_range)
    except (TypeError, ValueError):
        raise InputError(f"{what}: time_range must be two numbers (t0, t1) in s, got {time_range!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise InputError(f"{what}: time_range must satisfy t0 < t1 (finite, s), got {time_range!r}")
    return t0, t1


def frames_in_range(time_s: np.ndarray, time_range: tuple[float, float] | None, slack_s: float,
                    source: str) -> tuple[int, int]:
    """First and last index of ``time_s`` inside ``time_range`` (± ``slack_s``); all if ``None``.

    Raises
    ------
    InputError
        The range holds no frame, or reaches outside the data (tools would extrapolate).
    """
    t = np.asarray(time_s, dtype=float)
    if time_range is None:
        return 0, t.size - 1
    t0, t1 = time_range
    if t0 < t[0] - slack_s or t1 > t[-1] + slack_s:
        raise InputError(f"{source}: time_range {t0:g}–{t1:g} s reaches outside the data "
                         f"({t[0]:g}–{t[-1]:g} s); choose a range inside it")
    inside = np.flatnonzero((t >= t0 - slack_s) & (t <= t1 + slack_s))
    if inside.size == 0:
        raise InputError(f"{source}: time_range {t0:g}–{t1:g} s holds no frame; widen it")
    return int(inside[0]), int(inside[-1])


def read_setup_tool(path: str | Path, tool: str, kind: str) -> tuple[Path, ET.Element]:
    """The resolved path of an OpenSim setup file and its ``<tool>`` element.

    ``tool`` is the element name (``"InverseKinematicsTool"``), ``kind`` what the messages call
    the file (``"IK"``). Raises :class:`InputError` for a missing file, malformed XML or a file
    without that tool.
    """
    p = Path(path).expanduser().resolve()
    if not p.is_file():
        raise InputError(f"{p}: no such {kind} setup file; check the path (cwd is {Path.cwd()})")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{p}: not well-formed XML ({exc})") from None
    element = root if root.tag == tool else root.find(tool)
    if element is None:
        raise InputError(f"{p}: no <{tool}> element; is this an OpenSim {kind} setup file?")
    return p, element


def setup_file_path(setup: Path, text: str | None) -> Path | None:
    """A file named in a setup, relative to the setup's folder.

    OpenSim's example setups sit one folder below their data (``../ExperimentalData/x.trc``),
    or name a path on the machine that wrote them (``C:\\Users\\…\\x.sto``); when the resolved
    file does not exist but a file of the same name lies beside the setup, that one is used.
    """
    from pathlib import PureWindowsPath

    text = (text or "").strip()
    if not text or text.lower() == "unassigned":
        return None
    p = Path(text)
    resolved = (p if p.is_absolute() else setup.parent / p).resolve()
    beside = setup.parent / (PureWindowsPath(text).name if "\\" in text else p.name)
    if not resolved.is_file() and beside.is_file():
        return beside.resolve()
    return resolved


def prepare_out_dir(out_dir: str | Path) -> Path:
    """``out_dir`` as an absolute path, created if needed and proven writable."""
    return prepare_output_dir(out_dir, what="out_dir")


__all__ = [
    "LOG_LEVEL", "OpenSimToolError", "body_names", "check_time_range", "coordinate_units",
    "frames_in_range", "is_rotational", "load_model", "log_tail", "marker_names", "opensim_log", "opensim_module",
    "prepare_out_dir", "read_setup_tool", "read_tool_output", "run_tool", "setup_file_path",
]
