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
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.io.motion import RATE_TOLERANCE, MarkerSet, TimeSeries, read_mot, read_trc
from articular.musculoskeletal.opensim_session import (
    _opensim_message,
    log_tail,
    opensim_log,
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
    setup_file_path,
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
        OpenSim tracks only the markers of applied tasks (a model marker without a task is not
        tracked, checked against OpenSim 4.6).
    coordinate_tasks : tuple of CoordinateTask
        Every applied ``IKCoordinateTask``, run by OpenSim as written.
    coordinate_file : Path or None
        ``<coordinate_file>``: the coordinate data of ``from_file`` tasks.
    """

    path: Path
    model_file: Path | None = None
    marker_file: Path | None = None
    time_range: tuple[float, float] | None = None
    accuracy: float | None = None
    constraint_weight: float | None = None
    marker_weights: dict[str, float] = field(default_factory=dict)
    coordinate_tasks: tuple["CoordinateTask", ...] = ()
    coordinate_file: Path | None = None


#: ``<value_type>`` values of an ``IKCoordinateTask``.
COORDINATE_VALUE_TYPES = ("default_value", "manual_value", "from_file")


@dataclass(frozen=True)
class CoordinateTask:
    """An applied ``IKCoordinateTask``: keep a coordinate near a target, with a weight.

    Parameters
    ----------
    name : str
        The coordinate.
    weight : float
        Its weight against the marker tasks (OpenSim's units: rad⁻² or m⁻² against m⁻²).
    value_type : str
        ``default_value`` (the model's default), ``manual_value`` (``value``) or ``from_file``
        (the setup's ``<coordinate_file>``).
    value : float
        Target of ``manual_value``, handed to OpenSim as written in the setup.
    """

    name: str
    weight: float
    value_type: str
    value: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"coordinate": self.name, "weight": self.weight, "value_type": self.value_type,
                "value": self.value}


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
        Not an IK setup, malformed numbers, an ``IKCoordinateTask`` with an unknown
        ``<value_type>``, or a ``from_file`` task without a ``<coordinate_file>``.
    """
    p, tool = read_setup_tool(path, "InverseKinematicsTool", "IK")
    _inline_task_set(p, tool)
    weights: dict[str, float] = {}
    for task in tool.iter("IKMarkerTask"):
        name = (task.get("name") or "").strip()
        apply = (task.findtext("apply") or "true").strip().lower() == "true"
        weight = _setup_number(p, f"IKMarkerTask name={name!r} weight", task.findtext("weight"))
        weights[name] = (1.0 if weight is None else weight) if apply else 0.0
    coordinate_file = setup_file_path(p, tool.findtext("coordinate_file"))
    coord_tasks = []
    for task in tool.iter("IKCoordinateTask"):
        if (task.findtext("apply") or "true").strip().lower() != "true":
            continue
        name = (task.get("name") or "").strip()
        kind = (task.findtext("value_type") or "default_value").strip()
        if kind not in COORDINATE_VALUE_TYPES:
            raise InputError(f"{p}: IKCoordinateTask {name!r} has <value_type>{kind}</value_type>; "
                             f"OpenSim knows {', '.join(COORDINATE_VALUE_TYPES)}")
        if kind == "from_file" and coordinate_file is None:
            raise InputError(f"{p}: IKCoordinateTask {name!r} takes its value from_file, but <coordinate_file> "
                             "is unassigned; name the coordinates file (.mot/.sto) or use default_value")
        weight = _setup_number(p, f"IKCoordinateTask name={name!r} weight", task.findtext("weight"))
        value = _setup_number(p, f"IKCoordinateTask name={name!r} value", task.findtext("value"))
        coord_tasks.append(CoordinateTask(name, 1.0 if weight is None else weight, kind,
                                          0.0 if value is None else value))
    time_range = None
    if (text := (tool.findtext("time_range") or "").split()):
        try:
            time_range = check_time_range([float(x) for x in text], f"{p}: <time_range>")
        except ValueError:
            raise InputError(f"{p}: <time_range>{' '.join(text)}</time_range> must be two numbers") from None
    return IKSetup(
        path=p,
        model_file=setup_file_path(p, tool.findtext("model_file")),
        marker_file=setup_file_path(p, tool.findtext("marker_file")),
        time_range=time_range,
        accuracy=_setup_number(p, "accuracy", tool.findtext("accuracy")),
        constraint_weight=_setup_number(p, "constraint_weight", tool.findtext("constraint_weight")),
        marker_weights=weights,
        coordinate_tasks=tuple(coord_tasks),
        coordinate_file=coordinate_file,
    )


def _inline_task_set(setup: Path, tool: ET.Element) -> None:
    """Replace ``<IKTaskSet file="Tasks_IK.xml"/>`` by the task set that file holds (in place).

    OpenSim reads a property from a file named in its ``file`` attribute, relative to the
    setup's folder; inlined, the tasks survive the setup being copied to a private folder.
    """
    for i, node in enumerate(list(tool)):
        if node.tag != "IKTaskSet" or not node.get("file"):
            continue
        path = (setup.parent / node.get("file").strip()).resolve()
        if not path.is_file():
            raise InputError(f"{setup}: <IKTaskSet file=\"{node.get('file')}\"> names {path}, which does not exist "
                             "(the path is relative to the setup's folder)")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise InputError(f"{path}: the IK task set named by {setup.name} is not well-formed XML ({exc})") from None
        tasks = root if root.tag == "IKTaskSet" else root.find("IKTaskSet")
        if tasks is None:
            raise InputError(f"{path}: no <IKTaskSet> in the file {setup.name} names for its tasks")
        tool.remove(node)
        tool.insert(i, tasks)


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
        An OpenSim IK setup file (``walk_Setup_IK.xml``), run by OpenSim's tool as written —
        marker and coordinate tasks (``IKCoordinateTask``: default, manual or from-file values),
        weights, accuracy, constraint weight, time range. Only where its files are changes: its
        relative paths are resolved against its folder, results go to ``out_dir`` (the private
        copy OpenSim ran is kept there as ``<trial>_ik_setup.xml``).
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
    result = out / f"{trial}_ik.mot"
    result.unlink(missing_ok=True)
    acc = _pick(accuracy, setup.accuracy if setup else None, DEFAULT_ACCURACY)
    cw = _pick(constraint_weight, setup.constraint_weight if setup else None, DEFAULT_CONSTRAINT_WEIGHT)
    # OpenSim picks the frames nearest to the bounds, by the file's (rounded) times
    t_start, t_end = float(markers.time_s[k0]), float(markers.time_s[k1])
    osim = opensim_module()
    if setup is not None:
        _check_coordinate_tasks(setup, model, exact_t[k0], exact_t[k1])
        private = _private_setup(setup, out / f"{trial}_ik_setup.xml", model_file=model_file, trc_file=trc_file,
                                 result=result, time_range=(t_start, t_end), accuracy=acc, constraint_weight=cw,
                                 # explicit weights, or the default when the setup has no marker task
                                 marker_weights=None if marker_weights is None and setup.marker_weights else weights,
                                 model_markers=model_markers)
        with opensim_log() as sink:
            try:
                tool = osim.InverseKinematicsTool(str(private))
            except RuntimeError as exc:
                raise InputError(f"{setup.path}: OpenSim cannot read this IK setup: {_opensim_message(exc)}"
                                 f"{log_tail(sink)}") from None
        tool.setModel(model)
    else:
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
        tool.setStartTime(t_start)
        tool.setEndTime(t_end)
        tool.set_accuracy(acc)
        tool.set_constraint_weight(cw)
        tool.set_report_errors(True)
        tool.setResultsDir(str(out))
        tool.setOutputMotionFileName(str(result))
    log = run_tool(tool, "inverse kinematics", str(trc_file), out / f"{trial}_ik_opensim.log")
    units = coordinate_units(model)
    return read_tool_output(result, expected_time_s=markers.time_s[k0:k1 + 1],
                            exact_time_s=exact_t[k0:k1 + 1], expected_labels=list(units),
                            units=units, what="inverse kinematics", log=log, in_degrees=True)


def _set_text(parent: ET.Element, tag: str, text: str) -> None:
    node = parent.find(tag)
    if node is None:
        node = ET.SubElement(parent, tag)
    node.text = text


def _private_setup(setup: IKSetup, path: Path, *, model_file: Path, trc_file: Path, result: Path,
                   time_range: tuple[float, float], accuracy: float, constraint_weight: float,
                   marker_weights: Mapping[str, float] | None, model_markers: Sequence[str]) -> Path:
    """A copy of the user's IK setup, as written except for where its files are.

    Replaced: the model, marker and coordinate files (absolute paths), the results folder and
    output file (``path``'s folder), the time range (the frames chosen), accuracy and constraint
    weight (the values in force), ``report_errors`` (on). With ``marker_weights`` the marker
    tasks are replaced by those weights (weight 0: not applied); coordinate tasks stay.
    """
    tree = ET.parse(setup.path)
    root = tree.getroot()
    tool = root if root.tag == "InverseKinematicsTool" else root.find("InverseKinematicsTool")
    _inline_task_set(setup.path, tool)
    _set_text(tool, "model_file", str(model_file))
    _set_text(tool, "marker_file", str(trc_file))
    _set_text(tool, "coordinate_file", str(setup.coordinate_file) if setup.coordinate_file else "Unassigned")
    _set_text(tool, "results_directory", str(result.parent))
    _set_text(tool, "output_motion_file", str(result))
    _set_text(tool, "time_range", f"{time_range[0]!r} {time_range[1]!r}")
    _set_text(tool, "accuracy", repr(accuracy))
    _set_text(tool, "constraint_weight", "Inf" if math.isinf(constraint_weight) else repr(constraint_weight))
    _set_text(tool, "report_errors", "true")
    if marker_weights is not None:
        task_set = tool.find("IKTaskSet")
        if task_set is None:
            task_set = ET.SubElement(tool, "IKTaskSet")
        objects = task_set.find("objects")
        if objects is None:
            objects = ET.SubElement(task_set, "objects")
        for parent in list(tool.iter()):
            for task in [t for t in parent if t.tag == "IKMarkerTask"]:
                parent.remove(task)
        for name in model_markers:
            task = ET.SubElement(objects, "IKMarkerTask", name=name)
            ET.SubElement(task, "apply").text = "true" if name in marker_weights else "false"
            ET.SubElement(task, "weight").text = repr(float(marker_weights.get(name, 0.0)))
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    return path


def _check_coordinate_tasks(setup: IKSetup, model: Any, t0: float, t1: float) -> None:
    """Refuse coordinate tasks OpenSim would fail on, naming the task and the fix."""
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    unknown = [t.name for t in setup.coordinate_tasks if t.name not in names]
    if unknown:
        raise InputError(f"{setup.path}: IKCoordinateTask(s) {unknown} name no coordinate of the model "
                         f"(its coordinates: {', '.join(names)}); fix the names or set <apply> to false")
    bad = [t.name for t in setup.coordinate_tasks if not (math.isfinite(t.weight) and t.weight >= 0)]
    if bad:
        raise InputError(f"{setup.path}: IKCoordinateTask(s) {bad}: weights must be finite numbers ≥ 0")
    from_file = [t.name for t in setup.coordinate_tasks if t.value_type == "from_file"]
    if not from_file:
        return
    cf = setup.coordinate_file
    if cf is None or not cf.is_file():
        raise InputError(f"{setup.path}: <coordinate_file> resolves to {cf}, which does not exist; the "
                         f"from_file task(s) {from_file} need it (paths are relative to the setup's folder)")
    data = read_mot(cf)
    missing = [n for n in from_file if n not in data.labels]
    if missing:
        raise InputError(f"{cf}: no column(s) {missing} for the from_file IKCoordinateTask(s) of {setup.path.name}")
    if data.time_s[0] > t0 + 1e-9 or data.time_s[-1] < t1 - 1e-9:
        raise InputError(f"{cf}: the coordinates span {data.time_s[0]:g}–{data.time_s[-1]:g} s, less than the IK "
                         f"frames {t0:g}–{t1:g} s; the from_file task(s) {from_file} need values over all of them")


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


__all__ = ["COORDINATE_VALUE_TYPES", "CoordinateTask", "DEFAULT_ACCURACY", "DEFAULT_CONSTRAINT_WEIGHT",
           "DEFAULT_WEIGHTS_NOTE", "IKSetup",
           "ik_marker_weights", "read_ik_setup", "run_inverse_kinematics"]
