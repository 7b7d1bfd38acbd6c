"""Inverse dynamics through OpenSim's ``InverseDynamicsTool``, checked before and after.

Before the run: every model coordinate must be in the kinematics, every column the
ExternalLoads XML names must be in the GRF table, its bodies in the model, and the kinematics
and GRF must overlap in time. OpenSim reads a private copy of both: the coordinates on their
exact uniform time (the rounded times of an IK result would otherwise enter the splines that
give velocities and accelerations) and the ExternalLoads XML pointing at the GRF by absolute
path.

Pitfall avoided: OpenSim pads the coordinates (by reflection) before filtering and solves any
time range it is given — even outside the data, returning padded garbage with success. The
requested range must lie inside both the kinematics and the GRF.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.io.motion import RATE_TOLERANCE, TimeSeries, read_mot, write_mot
from articular.musculoskeletal.opensim_session import (
    body_names,
    check_time_range,
    coordinate_units,
    frames_in_range,
    load_model,
    opensim_module,
    prepare_out_dir,
    read_setup_tool,
    read_tool_output,
    run_tool,
)

#: Default low-pass cut-off (Hz) OpenSim applies to the coordinates before differentiating.
DEFAULT_LOWPASS_HZ = 6.0
#: Force groups left out of the dynamics by default (muscles carry no force in ID).
DEFAULT_EXCLUDED_FORCES = ("Muscles",)


@dataclass(frozen=True)
class ExternalForceSpec:
    """One enabled ``<ExternalForce>`` of an ExternalLoads XML."""

    name: str
    applied_to_body: str
    force_expressed_in_body: str
    point_expressed_in_body: str
    force_identifier: str
    point_identifier: str
    torque_identifier: str

    def columns(self) -> list[str]:
        """GRF columns OpenSim reads for this force: ``identifier + x, y, z`` of each identifier."""
        ids = (self.force_identifier, self.point_identifier, self.torque_identifier)
        return [f"{i}{a}" for i in ids if i for a in "xyz"]


def _text(elem: ET.Element, tag: str) -> str:
    text = (elem.findtext(tag) or "").strip()
    return "" if text.lower() == "unassigned" else text


def read_external_loads_xml(path: str | Path) -> tuple[ET.ElementTree, list[ExternalForceSpec], Path | None]:
    """Parse an OpenSim ExternalLoads XML.

    Returns
    -------
    (tree, forces, datafile)
        The parsed tree, its enabled external forces, and ``<datafile>`` resolved against the
        XML's folder (``None`` if unassigned).

    Raises
    ------
    InputError
        Missing or malformed file, no ``<ExternalLoads>``, a force without ``applied_to_body``
        or ``force_identifier``.
    """
    p = Path(path).expanduser().resolve()
    if not p.is_file():
        raise InputError(f"{p}: no such ExternalLoads XML file; check grf_xml_path (cwd is {Path.cwd()})")
    try:
        tree = ET.parse(p)
    except ET.ParseError as exc:
        raise InputError(f"{p}: not well-formed XML ({exc})") from None
    root = tree.getroot()
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    if loads is None:
        raise InputError(f"{p}: no <ExternalLoads> element; is this an OpenSim external-loads file?")
    forces = []
    for f in loads.iter("ExternalForce"):
        name = f.get("name") or "?"
        disabled = _text(f, "isDisabled").lower() == "true" or _text(f, "appliesForce").lower() == "false"
        if disabled:
            continue
        spec = ExternalForceSpec(
            name=name, applied_to_body=_text(f, "applied_to_body"),
            force_expressed_in_body=_text(f, "force_expressed_in_body") or "ground",
            point_expressed_in_body=_text(f, "point_expressed_in_body") or "ground",
            force_identifier=_text(f, "force_identifier"), point_identifier=_text(f, "point_identifier"),
            torque_identifier=_text(f, "torque_identifier"))
        if not spec.applied_to_body or not spec.force_identifier:
            raise InputError(f"{p}: ExternalForce {name!r} needs <applied_to_body> and <force_identifier>")
        forces.append(spec)
    if not forces:
        raise InputError(f"{p}: no enabled <ExternalForce>; inverse dynamics would ignore the ground reaction")
    datafile = _text(loads, "datafile")
    resolved = None
    if datafile:
        d = Path(datafile)
        resolved = (d if d.is_absolute() else p.parent / d).resolve()
    return tree, forces, resolved


def read_id_setup(path: str | Path) -> dict[str, Any]:
    """Settings of an OpenSim ``InverseDynamicsTool`` setup file, as keyword arguments.

    Returns ``{"lowpass_hz": …, "time_range": …, "exclude_forces": …}`` for
    :func:`run_inverse_dynamics` (files are passed separately: setups name them relative to a
    folder layout that rarely survives copying).
    """
    p, tool = read_setup_tool(path, "InverseDynamicsTool", "ID")
    out: dict[str, Any] = {}
    # absent, OpenSim's default is -1: no filtering (as OpenSim does, not articular's 6 Hz)
    cut = _text(tool, "lowpass_cutoff_frequency_for_coordinates") or "-1"
    try:
        hz = float(cut)
    except ValueError:
        raise InputError(f"{p}: <lowpass_cutoff_frequency_for_coordinates> is {cut!r}, not a number (Hz; "
                         "negative for no filtering)") from None
    if not math.isfinite(hz):
        raise InputError(f"{p}: <lowpass_cutoff_frequency_for_coordinates> is {cut!r}; give a cut-off in Hz "
                         "(e.g. 6) or a negative value for no filtering")
    out["lowpass_hz"] = hz if hz > 0 else None
    if (tr := _text(tool, "time_range").split()):
        try:
            values = [float(x) for x in tr]
        except ValueError:
            raise InputError(f"{p}: <time_range> is {' '.join(tr)!r}; give two numbers, start and end (s)") from None
        out["time_range"] = check_time_range(values, f"{p}: <time_range> {' '.join(tr)!r}")
    if (excl := _text(tool, "forces_to_exclude").split()):
        out["exclude_forces"] = tuple(excl)
    return out


def model_coordinates(coordinates: TimeSeries | str | Path, names: Sequence[str], *, require_uniform: bool) -> TimeSeries:
    """Model coordinates ``names`` (plain names or ``/jointset/…/<name>/value`` labels), on an
    exact uniform time — required when ``require_uniform`` (filtering), else when the data
    allow it."""
    ts = coordinates if isinstance(coordinates, TimeSeries) else read_mot(coordinates)
    src = ts.source or "coordinates"
    if ts.in_degrees is None:
        raise InputError(f"{src}: whether rotations are in degrees is unknown; set in_degrees on the "
                         f"TimeSeries (or inDegrees=yes|no in the file header)")
    column = {}
    for name in names:
        for lab in ts.labels:
            if lab == name or lab.endswith(f"/{name}/value"):
                column[name] = lab
                break
    missing = [n for n in names if n not in column]
    if missing:
        raise InputError(f"{src}: the kinematics lack model coordinate(s) {missing}; run IK with this "
                         f"model or add the columns")
    ts = ts.select([column[n] for n in names])
    ts = TimeSeries(time_s=ts.time_s, data=ts.data, labels=tuple(names), units=dict(zip(names, ts.units.values())),
                    source=src, in_degrees=ts.in_degrees)
    if not np.all(np.isfinite(ts.data)):
        raise InputError(f"{src}: the kinematics hold NaN or infinite values; fill or trim them first")
    if require_uniform:
        return ts.uniform_time()  # InputError if not uniform: the filter needs a uniform time
    try:
        return ts.uniform_time()
    except InputError:
        return ts


def run_inverse_dynamics(
    model_path: str | Path,
    coordinates: TimeSeries | str | Path,
    grf_mot_path: str | Path | None,
    grf_xml_path: str | Path,
    *,
    out_dir: str | Path,
    lowpass_hz: float | None = DEFAULT_LOWPASS_HZ,
    time_range: Sequence[float] | None = None,
    exclude_forces: Sequence[str] = DEFAULT_EXCLUDED_FORCES,
) -> TimeSeries:
    """Generalised forces that reproduce the kinematics under the ground reactions (OpenSim ID).

    Parameters
    ----------
    model_path : str or Path
        The ``.osim`` model the kinematics were computed with.
    coordinates : TimeSeries, str or Path
        Joint coordinates (an IK result or its ``.mot``), rotations in the unit its
        ``in_degrees`` states. Labels are coordinate names (or ``/jointset/…/<name>/value``).
    grf_mot_path : str, Path or None
        The ground-reaction ``.mot``; ``None``: the XML's ``<datafile>``.
    grf_xml_path : str or Path
        The ExternalLoads XML (which body each force acts on, which columns hold it).
    out_dir : str or Path
        Private folder (created) for the inputs OpenSim reads and its result
        ``<trial>_id.sto`` and log ``<trial>_id_opensim.log``.
    lowpass_hz : float or None
        Cut-off of OpenSim's low-pass filter on the coordinates (Hz); ``None`` for none.
    time_range : (t0, t1) or None
        Frames to solve (s); default the overlap of kinematics and GRF. Must lie in that overlap.
    exclude_forces : sequence of str
        Forces or groups left out (OpenSim ``forces_to_exclude``); default ``("Muscles",)``.

    Returns
    -------
    TimeSeries
        ``<coordinate>_moment`` (N·m) for rotations and ``<coordinate>_force`` (N) for
        translations, in model coordinate order, at the kinematics' exact frame times.

    Raises
    ------
    InputError
        Missing files or columns, GRF columns named in the XML absent from the ``.mot``, unknown
        bodies, no time overlap, a time range outside it, non-uniform kinematics with filtering.
    OpenSimToolError
        OpenSim failed, or wrote an incomplete or non-finite result (the log tail is quoted).
    """
    if lowpass_hz is not None and not (math.isfinite(lowpass_hz) and lowpass_hz > 0):
        raise InputError(f"run_inverse_dynamics: lowpass_hz must be > 0 Hz or None, got {lowpass_hz!r}")
    tree, forces, datafile = read_external_loads_xml(grf_xml_path)
    xml_path = Path(grf_xml_path).expanduser().resolve()
    grf_file = _grf_file(grf_mot_path, datafile, xml_path)
    grf = read_mot(grf_file)
    missing = [c for f in forces for c in f.columns() if c not in grf.labels]
    if missing:
        raise InputError(f"{grf_file}: column(s) {missing} named by the ExternalLoads XML {xml_path} are not "
                         f"in the GRF table (it has {', '.join(grf.labels)}); fix the identifiers in the "
                         f"XML or pass the matching GRF file")
    used = grf.select(list(dict.fromkeys(c for f in forces for c in f.columns())))
    if not np.all(np.isfinite(used.data)):  # OpenSim splines each column over the whole file
        row, col = map(int, np.argwhere(~np.isfinite(used.data))[0])
        raise InputError(f"{grf_file}: GRF column {used.labels[col]!r} holds NaN or infinity (first at "
                         f"t = {used.time_s[row]:g} s); set unloaded samples to 0 rather than NaN")
    model = load_model(model_path)
    bodies = body_names(model)
    unknown = sorted({b for f in forces for b in (f.applied_to_body, f.force_expressed_in_body,
                                                  f.point_expressed_in_body) if b not in bodies})
    if unknown:
        raise InputError(f"{xml_path}: body/bodies {unknown} are not in the model {Path(model_path).name} "
                         f"(bodies: {', '.join(bodies)}); fix applied_to_body / *_expressed_in_body")
    units = coordinate_units(model)
    kin = model_coordinates(coordinates, list(units), require_uniform=lowpass_hz is not None)
    k0, k1 = _frames(kin, grf, time_range)

    out = prepare_out_dir(out_dir)
    trial = Path(kin.source).stem if kin.source else "coordinates"
    coord_file = write_mot(kin, out / f"{trial}_id_coordinates.mot", name="Coordinates")
    loads_file = out / f"{trial}_id_external_loads.xml"
    _write_loads(tree, grf_file, loads_file)
    osim = opensim_module()
    tool = osim.InverseDynamicsTool()
    tool.setName(trial)
    tool.setModel(model)
    tool.setCoordinatesFileName(str(coord_file))
    tool.setExternalLoadsFileName(str(loads_file))
    tool.setLowpassCutoffFrequency(-1.0 if lowpass_hz is None else float(lowpass_hz))
    excluded = osim.ArrayStr()
    for name in exclude_forces:
        excluded.append(str(name))
    tool.setExcludedForces(excluded)
    # OpenSim starts and ends at the last frame at or before each bound: aim a quarter frame late
    step = 0.25 * float(np.min(np.diff(kin.time_s))) if kin.n_frames > 1 else 0.0
    tool.setStartTime(float(kin.time_s[k0]) + step)
    tool.setEndTime(float(kin.time_s[k1]) + step)
    tool.setResultsDir(str(out))
    result = out / f"{trial}_id.sto"
    result.unlink(missing_ok=True)
    tool.setOutputGenForceFileName(result.name)
    log = run_tool(tool, "inverse dynamics", kin.source or "coordinates", out / f"{trial}_id_opensim.log")
    labels = [f"{c}_{'force' if u == 'm' else 'moment'}" for c, u in units.items()]
    out_units = {lab: ("N" if lab.endswith("_force") else "N·m") for lab in labels}
    return read_tool_output(result, expected_time_s=kin.time_s[k0:k1 + 1], expected_labels=labels,
                            units=out_units, what="inverse dynamics", log=log, in_degrees=False)


def _grf_file(explicit: str | Path | None, datafile: Path | None, xml_path: Path) -> Path:
    if explicit is not None:
        p = Path(explicit).expanduser().resolve()
        if not p.is_file():
            raise InputError(f"{p}: no such GRF file; check grf_mot_path (cwd is {Path.cwd()})")
        return p
    if datafile is None:
        raise InputError(f"{xml_path}: <datafile> is unassigned; set it or pass grf_mot_path")
    if not datafile.is_file():
        raise InputError(f"{xml_path}: <datafile> resolves to {datafile}, which does not exist; fix it "
                         f"(relative to the XML's folder) or pass grf_mot_path")
    return datafile


def _frames(kin: TimeSeries, grf: TimeSeries, time_range: Sequence[float] | None) -> tuple[int, int]:
    """Frames of ``kin`` to solve: inside ``time_range`` and inside the GRF's span."""
    g0, g1 = float(grf.time_s[0]), float(grf.time_s[-1])
    c0, c1 = float(kin.time_s[0]), float(kin.time_s[-1])
    lo, hi = max(g0, c0), min(g1, c1)
    if lo >= hi:
        raise InputError(f"{kin.source or 'coordinates'} ({c0:g}–{c1:g} s) and {grf.source} ({g0:g}–{g1:g} s) "
                         f"do not overlap in time; pair the kinematics with the GRF of the same trial")
    slack = RATE_TOLERANCE * float(np.min(np.diff(kin.time_s))) if kin.n_frames > 1 else 1e-9
    tr = check_time_range(time_range, "run_inverse_dynamics")
    if tr is not None and (tr[0] < lo - slack or tr[1] > hi + slack):
        raise InputError(f"run_inverse_dynamics: time_range {tr[0]:g}–{tr[1]:g} s reaches outside the span "
                         f"covered by both {kin.source or 'the coordinates'} and {grf.source} "
                         f"({lo:g}–{hi:g} s); choose a range inside it")
    return frames_in_range(kin.time_s, tr or (lo, hi), slack, kin.source or "coordinates")


def _write_loads(tree: ET.ElementTree, grf_file: Path, path: Path) -> None:
    """A copy of the ExternalLoads XML whose ``<datafile>`` is the absolute GRF path."""
    root = tree.getroot()
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    assert loads is not None  # checked by read_external_loads_xml
    node = loads.find("datafile")
    if node is None:
        node = ET.SubElement(loads, "datafile")
    node.text = str(grf_file)
    tree.write(path, encoding="UTF-8", xml_declaration=True)


__all__ = ["DEFAULT_EXCLUDED_FORCES", "DEFAULT_LOWPASS_HZ", "ExternalForceSpec", "read_external_loads_xml",
           "read_id_setup", "run_inverse_dynamics"]
