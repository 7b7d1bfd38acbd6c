"""Inverse kinematics through OpenSim's ``InverseKinematicsTool``, checked before and after.

Before the run: the markers to track (weights) are checked against the model and the TRC —
a weighted marker missing from the TRC, unknown to the model, or blank over the whole time
range is an :class:`~articular.errors.InputError`. OpenSim itself skips a marker in the frames
where it is blank (NaN), as here. After the run: the result must hold every model coordinate
on every requested frame, finite (see :func:`~articular.musculoskeletal.opensim_session.read_tool_output`).

Pitfall fixed: OpenSim writes the TRC's own time column into the result, which TRC exporters
round (``0.017`` for frame 1 at 60 Hz). The returned table has the exact times
``t0 + k / DataRate`` instead, ready for inverse dynamics or static optimisation.
"""

from __future__ import annotations

import logging
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.io.motion import RATE_TOLERANCE, MarkerSet, TimeSeries, read_trc
from articular.musculoskeletal.opensim_session import (
    check_time_range,
    coordinate_units,
    frames_in_range,
    load_model,
    read_setup_tool,
    marker_names,
    opensim_module,
    prepare_out_dir,
    read_tool_output,
    run_tool,
)

#: Defaults of OpenSim's IK tool: solver accuracy and constraint weight (∞: constraints exact).
DEFAULT_ACCURACY = 1e-5
DEFAULT_CONSTRAINT_WEIGHT = math.inf
#: Fewest weighted markers an IK solve accepts.
MIN_MARKERS = 3

_LOGGER = logging.getLogger("articular.opensim")


@dataclass(frozen=True)
class IKSetup:
    """What :func:`read_ik_setup` takes from an OpenSim IK setup file.

    Parameters
    ----------
    path : Path
        The setup file.
    model_file, marker_file : Path or None
        Files it names, resolved against its folder (``None`` if unassigned).
    time_range : (float, float) or None
        ``<time_range>`` (s).
    accuracy, constraint_weight : float or None
        ``<accuracy>``, ``<constraint_weight>`` (``Inf`` → ``math.inf``).
    marker_weights : dict
        ``{marker: weight}`` of every ``IKMarkerTask``; a task with ``<apply>false`` has weight 0.
    """

    path: Path
    model_file: Path | None = None
    marker_file: Path | None = None
    time_range: tuple[float, float] | None = None
    accuracy: float | None = None
    constraint_weight: float | None = None
    marker_weights: dict[str, float] = field(default_factory=dict)


def _setup_path(setup: Path, text: str | None) -> Path | None:
    """A file named in a setup, relative to the setup's folder.

    OpenSim's example setups sit one folder below their data (``../ExperimentalData/x.trc``);
    when the resolved file does not exist but a file of the same name lies beside the setup,
    that one is used.
    """
    text = (text or "").strip()
    if not text or text.lower() == "unassigned":
        return None
    p = Path(text)
    resolved = (p if p.is_absolute() else setup.parent / p).resolve()
    beside = setup.parent / p.name
    if not resolved.is_file() and beside.is_file():
        return beside.resolve()
    return resolved


def _setup_number(setup: Path, tag: str, text: str | None) -> float | None:
    text = (text or "").strip()
    if not text:
        return None
    try:
        return float(text)  # accepts "Inf", "1e-005"
    except ValueError:
        raise InputError(f"{setup}: <{tag}>{text}</{tag}> is not a number") from None


def read_ik_setup(path: str | Path) -> IKSetup:
    """Read an OpenSim ``InverseKinematicsTool`` setup file (e.g. ``walk_Setup_IK.xml``).

    Raises
    ------
    InputError
        Not an IK setup, malformed numbers, or an applied ``IKCoordinateTask`` (not supported:
        set its ``<apply>`` to false).
    """
    p, tool = read_setup_tool(path, "InverseKinematicsTool", "IK")
    weights: dict[str, float] = {}
    for task in tool.iter("IKMarkerTask"):
        name = (task.get("name") or "").strip()
        apply = (task.findtext("apply") or "true").strip().lower() == "true"
        weight = _setup_number(p, f"IKMarkerTask name={name!r} weight", task.findtext("weight"))
        weights[name] = (1.0 if weight is None else weight) if apply else 0.0
    coord_tasks = [t.get("name") for t in tool.iter("IKCoordinateTask")
                   if (t.findtext("apply") or "true").strip().lower() == "true"]
    if coord_tasks:
        raise InputError(f"{p}: applied IKCoordinateTask(s) {coord_tasks} are not supported; set their "
                         f"<apply> to false or run OpenSim's InverseKinematicsTool directly")
    time_range = None
    if (text := (tool.findtext("time_range") or "").split()):
        try:
            time_range = check_time_range([float(x) for x in text], f"{p}: <time_range>")
        except ValueError:
            raise InputError(f"{p}: <time_range>{' '.join(text)}</time_range> must be two numbers") from None
    return IKSetup(
        path=p,
        model_file=_setup_path(p, tool.findtext("model_file")),
        marker_file=_setup_path(p, tool.findtext("marker_file")),
        time_range=time_range,
        accuracy=_setup_number(p, "accuracy", tool.findtext("accuracy")),
        constraint_weight=_setup_number(p, "constraint_weight", tool.findtext("constraint_weight")),
        marker_weights=weights,
    )


def _input_file(explicit: str | Path | None, from_setup: Path | None, setup: IKSetup | None,
                tag: str, what: str, argument: str) -> Path:
    if explicit is not None:
        p = Path(explicit).expanduser().resolve()
        if not p.is_file():
            raise InputError(f"{p}: no such {what} file; check {argument} (cwd is {Path.cwd()})")
        return p
    if setup is None:
        raise InputError(f"run_inverse_kinematics: give {argument} or setup_xml")
    if from_setup is None:
        raise InputError(f"{setup.path}: <{tag}> is unassigned; set it or pass {argument}=")
    if not from_setup.is_file():
        raise InputError(f"{setup.path}: <{tag}> resolves to {from_setup}, which does not exist; fix the "
                         f"path (relative to the setup's folder) or pass {argument}=")
    return from_setup


def _weights(
    given: Mapping[str, float] | None,
    setup: IKSetup | None,
    model_markers: Sequence[str],
    trc_markers: Sequence[str],
    model_path: Path,
    trc_path: Path,
) -> dict[str, float]:
    """Weighted markers ``{name: weight > 0}`` after checking them against model and TRC."""
    if given is not None:
        raw, origin = dict(given), "marker_weights"
    elif setup is not None and setup.marker_weights:
        raw, origin = dict(setup.marker_weights), f"{setup.path} (IKTaskSet)"
    else:
        absent = [m for m in model_markers if m not in trc_markers]
        if absent:
            _LOGGER.info("%s: model markers %s are not in the TRC and are not tracked", trc_path, absent)
        return {m: 1.0 for m in model_markers if m in trc_markers}
    bad = {k: v for k, v in raw.items()
           if not (isinstance(v, numbers.Real) and math.isfinite(v) and v >= 0)}
    if bad:
        raise InputError(f"{origin}: weights must be finite numbers ≥ 0, got {bad}")
    unknown = sorted(k for k in raw if k not in model_markers)
    if unknown:
        raise InputError(f"{origin}: marker(s) {unknown} are not in the model {model_path.name} "
                         f"(its markers: {', '.join(model_markers)}); fix the names or drop them")
    weights = {k: float(v) for k, v in raw.items() if v > 0}
    missing = [k for k in weights if k not in trc_markers]
    if missing:
        raise InputError(f"{trc_path}: marker(s) {missing} weighted for IK by {origin} are missing from the "
                         f"TRC; re-export the trial with them, or give them weight 0 (or <apply>false)")
    return weights


#: Where the IK marker weights came from when neither weights nor a setup are given.
DEFAULT_WEIGHTS_NOTE = "no IK setup given: weight 1 on every model marker present in the TRC"


def ik_marker_weights(
    model_path: str | Path,
    trc_path: str | Path,
    *,
    setup_xml: str | Path | None = None,
    marker_weights: Mapping[str, float] | None = None,
    model: Any = None,
    markers: MarkerSet | None = None,
) -> tuple[dict[str, float], str]:
    """The markers :func:`run_inverse_kinematics` tracks with these inputs, and where from.

    ``model`` and ``markers`` are the loaded ``model_path`` and ``trc_path`` if the caller has
    them (they are not read again).

    Returns
    -------
    weights : dict
        ``{marker: weight > 0}``, checked against the model and the TRC exactly as IK does.
    source : str
        ``"marker_weights"``, the setup file's IKTaskSet, or :data:`DEFAULT_WEIGHTS_NOTE`.
    """
    setup = read_ik_setup(setup_xml) if setup_xml is not None else None
    trc = read_trc(trc_path) if markers is None else markers
    model = load_model(model_path) if model is None else model
    weights = _weights(marker_weights, setup, marker_names(model), trc.names, Path(model_path), Path(trc_path))
    if marker_weights is not None:
        source = "marker_weights"
    elif setup is not None and setup.marker_weights:
        source = f"{setup.path} (IKTaskSet)"
    else:
        source = DEFAULT_WEIGHTS_NOTE
    return weights, source


def run_inverse_kinematics(
    model_path: str | Path | None = None,
    trc_path: str | Path | None = None,
    *,
    out_dir: str | Path,
    time_range: Sequence[float] | None = None,
    marker_weights: Mapping[str, float] | None = None,
    setup_xml: str | Path | None = None,
    accuracy: float | None = None,
    constraint_weight: float | None = None,
) -> TimeSeries:
    """Joint coordinates that best fit the TRC markers, solved by OpenSim frame by frame.

    Parameters
    ----------
    model_path : str, Path or None
        The ``.osim`` model (scaled, with its marker set). ``None``: the setup's ``<model_file>``.
    trc_path : str, Path or None
        The ``.trc`` markers. ``None``: the setup's ``<marker_file>``.
    out_dir : str or Path
        Private folder for OpenSim's files (created): ``<trial>_ik.mot``, the marker errors
        ``<trial>_ik_marker_errors.sto`` and the captured log ``<trial>_ik_opensim.log``.
    time_range : (t0, t1) or None
        Frames to solve (s, inclusive, ± 0.1 frame for rounded bounds). Default: the setup's
        ``<time_range>``, else every TRC frame. Must lie inside the TRC.
    marker_weights : dict or None
        ``{marker: weight}``; weight 0 leaves a marker out. Default: the setup's IKTaskSet,
        else weight 1 for every model marker present in the TRC.
    setup_xml : str, Path or None
        An OpenSim IK setup file (``walk_Setup_IK.xml``); its relative paths are resolved against
        its folder, its results directory and output file are replaced by ``out_dir``.
    accuracy : float or None
        Solver accuracy; default the setup's, else :data:`DEFAULT_ACCURACY`.
    constraint_weight : float or None
        Weight of the model's constraints; default the setup's, else ∞ (enforced exactly).

    Returns
    -------
    TimeSeries
        One column per model coordinate, rotations in degrees (``"deg"``) and translations in
        metres (``"m"``), ``in_degrees=True``, at the exact times ``t0 + k / DataRate``.

    Raises
    ------
    InputError
        Missing files, a model that does not load, weighted markers missing from the TRC or
        blank over the whole range, fewer than :data:`MIN_MARKERS` weighted markers, a time
        range outside the TRC.
    OpenSimToolError
        OpenSim failed, or wrote an incomplete or non-finite result (the log tail is quoted).
    """
    setup = read_ik_setup(setup_xml) if setup_xml is not None else None
    model_file = _input_file(model_path, setup.model_file if setup else None, setup,
                             "model_file", "OpenSim model", "model_path")
    trc_file = _input_file(trc_path, setup.marker_file if setup else None, setup,
                           "marker_file", "TRC marker", "trc_path")
    markers = read_trc(trc_file)
    model = load_model(model_file)
    model_markers = marker_names(model)
    weights = _weights(marker_weights, setup, model_markers, markers.names, model_file, trc_file)
    if len(weights) < MIN_MARKERS:
        raise InputError(f"{trc_file}: only {len(weights)} marker(s) {sorted(weights)} are weighted and "
                         f"shared with the model {model_file.name}; IK needs at least {MIN_MARKERS}")
    exact_t = markers.uniform_time().time_s
    tr = check_time_range(time_range, "run_inverse_kinematics") if time_range is not None \
        else (setup.time_range if setup else None)
    k0, k1 = frames_in_range(exact_t, tr, RATE_TOLERANCE / markers.rate_hz, str(trc_file))
    _check_visible(markers.positions[k0:k1 + 1], markers.names, weights, exact_t[k0:k1 + 1], trc_file)

    out = prepare_out_dir(out_dir)
    trial = trc_file.stem
    osim = opensim_module()
    tool = osim.InverseKinematicsTool()
    tool.setName(trial)
    tool.setModel(model)
    tasks = tool.upd_IKTaskSet()
    for name in model_markers:
        task = osim.IKMarkerTask()
        task.setName(name)
        task.setApply(name in weights)
        task.setWeight(weights.get(name, 0.0))
        tasks.cloneAndAppend(task)
    tool.setMarkerDataFileName(str(trc_file))
    # OpenSim picks the frames nearest to the bounds, by the file's (rounded) times
    tool.setStartTime(float(markers.time_s[k0]))
    tool.setEndTime(float(markers.time_s[k1]))
    tool.set_accuracy(_pick(accuracy, setup.accuracy if setup else None, DEFAULT_ACCURACY))
    tool.set_constraint_weight(_pick(constraint_weight, setup.constraint_weight if setup else None,
                                     DEFAULT_CONSTRAINT_WEIGHT))
    tool.set_report_errors(True)
    tool.setResultsDir(str(out))
    result = out / f"{trial}_ik.mot"
    result.unlink(missing_ok=True)
    tool.setOutputMotionFileName(str(result))
    log = run_tool(tool, "inverse kinematics", str(trc_file), out / f"{trial}_ik_opensim.log")
    units = coordinate_units(model)
    return read_tool_output(result, expected_time_s=markers.time_s[k0:k1 + 1],
                            exact_time_s=exact_t[k0:k1 + 1], expected_labels=list(units),
                            units=units, what="inverse kinematics", log=log, in_degrees=True)


def _pick(explicit: float | None, from_setup: float | None, default: float) -> float:
    value = explicit if explicit is not None else from_setup if from_setup is not None else default
    if math.isnan(value) or value <= 0:
        raise InputError(f"run_inverse_kinematics: accuracy and constraint_weight must be > 0, got {value!r}")
    return float(value)


def _check_visible(positions: np.ndarray, names: Sequence[str], weights: Mapping[str, float],
                   time_s: np.ndarray, trc_path: Path) -> None:
    """Refuse weighted markers blank over the whole range, and frames with no weighted marker."""
    idx = [list(names).index(m) for m in weights]
    seen = ~np.isnan(positions[:, idx, 0])
    blank = [m for m, s in zip(weights, seen.T) if not s.any()]
    if blank:
        raise InputError(f"{trc_path}: weighted marker(s) {blank} are blank (NaN) in every frame of "
                         f"{time_s[0]:g}–{time_s[-1]:g} s; give them weight 0 or fill them")
    empty = np.flatnonzero(seen.sum(axis=1) < MIN_MARKERS)
    if empty.size:
        raise InputError(f"{trc_path}: {empty.size} frame(s) from t = {time_s[empty[0]]:g} s show fewer than "
                         f"{MIN_MARKERS} weighted markers; fill the gaps or shorten time_range")


__all__ = ["DEFAULT_ACCURACY", "DEFAULT_CONSTRAINT_WEIGHT", "DEFAULT_WEIGHTS_NOTE", "IKSetup",
           "ik_marker_weights", "read_ik_setup", "run_inverse_kinematics"]
