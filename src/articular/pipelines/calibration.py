"""``articular calibrate``: material constants of a model fitted to measurements.

A calibration TOML names the model, the constants to free and the measurements. The model is an
indentation study (``articular indent``'s input, measured by ``depth_mm`` and ``force_N``), a
biphasic sample (``articular biphasic``'s input, measured by ``time_s`` with ``displacement_mm``
or ``force_N`` for the cylinders, ``depth_mm`` or ``force_N`` for the sphere), or an elastic-
foundation contact case (an ``[ef]`` table of ``articular contact``'s options, measured by named
quantities such as ``contact_area_mm2``; free keys ``ef.modulus_b`` …), or a joint in 3-D FE (``articular
fe3d``'s joint file, measured per instant: ``[[measurement]]`` with ``instant``, ``quantity`` — ``approach_mm``
of a force instant, ``force_N`` of a displacement instant, or with ``layer`` a slave layer's (or region's)
``contact_area_mm2``, ``peak_pressure_MPa`` … — and ``value``; free keys run through the file's arrays of tables
by name, e.g. ``bones.femur.layers.femoral_cartilage.material.E``; solved by CalculiX, or by the joint's EF with
``engine = "articular"``)::

    model = "knee_indent.toml"          # relative to this file

    [[free]]
    name = "E"                          # how results call it
    keys = ["materials.femoral_cartilage.E", "materials.tibial_cartilage.E"]   # tied: one value
    lower = 1.0
    upper = 50.0
    unit = "MPa"

    [[measurement]]                     # one or more points …
    depth_mm = 0.80
    force_N = 511.0
    uncertainty_N = 10.0                # optional

    # … or a whole curve: [measurements] csv = "curve.csv" (columns depth_mm, force_N[, uncertainty_N])

An indentation evaluation runs the study to the largest measured depth and reads the force at
every measured depth: exact where a step lands on it, otherwise monotone PCHIP in ln F against
ln d through the converged steps. A biphasic evaluation adds the measured instants to the
sample's output times, so nothing is interpolated. Both bounds of every constant are checked
against the model before the search. :func:`articular.studies.calibration.calibrate` does the
search. Writes ``calibration.json``, ``calibration.png`` and ``calibrated_model.toml`` (the
model with the calibrated values, runnable by ``articular indent`` or ``articular biphasic``).
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from articular._validate import as_number
from articular.errors import InputError
from articular.io.output import check_output_dir, prepare_output_dir
from articular.io.provenance import provenance
from articular.io.tables import write_json
from articular.io.toml_files import read_toml
from articular.studies.calibration import CalibrationResult, FreeConstant, calibrate, tie

_TOP_KEYS = {"model", "free", "measurement", "measurements", "engine"}
_FREE_KEYS = {"name", "keys", "key", "lower", "upper", "initial", "unit"}


@dataclass(frozen=True)
class MeasurementKind:
    """What a model predicts and how its measurements are named (columns and TOML keys)."""

    model: str  # "indentation", "biphasic creep", "biphasic relaxation"
    x: str  # "depth_mm" or "time_s"
    y: str  # "force_N" or "displacement_mm"
    uncertainty: str  # "uncertainty_N" or "uncertainty_mm"

    @property
    def keys(self) -> set[str]:
        return {self.x, self.y, self.uncertainty}


INDENTATION = MeasurementKind("indentation", "depth_mm", "force_N", "uncertainty_N")
BIPHASIC_CREEP = MeasurementKind("biphasic creep", "time_s", "displacement_mm", "uncertainty_mm")
BIPHASIC_RELAXATION = MeasurementKind("biphasic relaxation", "time_s", "force_N", "uncertainty_N")
SPHERE_CREEP = MeasurementKind("biphasic sphere creep", "time_s", "depth_mm", "uncertainty_mm")
SPHERE_DEPTH = MeasurementKind("biphasic sphere relaxation", "time_s", "force_N", "uncertainty_N")
#: An elastic-foundation contact case ([ef] table: articular contact's options), measured by named quantities.
EF = MeasurementKind("elastic foundation contact", "quantity", "value", "uncertainty")
#: What an EF case can be measured by (articular contact's JSON keys).
EF_QUANTITIES = ("contact_area_mm2", "peak_pressure_MPa", "peak_pressure_2mm2_MPa", "mean_pressure_MPa",
                 "max_depth_mm")
#: The EF case's Jacobian step in ln c: its contact area counts faces and its equilibrium has a tolerance.
EF_JACOBIAN_STEP = 1e-2
#: A joint file in 3-D FE (articular fe3d), measured per instant by named quantities.
JOINT = MeasurementKind("3-D FE joint", "quantity", "value", "uncertainty")
_JOINT_MEASUREMENT_KEYS = {"instant", "quantity", "layer", "value", "uncertainty"}
#: [ef] keys → analyse_contact's arguments (paths relative to the model file).
_EF_KEYS = {"surface_a": "path_a", "surface_b": "path_b", "units": "units", "rigid_a": "rigid_a", "rigid_b": "rigid_b",
            "thickness_a": "thickness_a_mm", "thickness_b": "thickness_b_mm", "bone_a": "bone_a", "bone_b": "bone_b",
            "modulus_a": "modulus_a_MPa", "modulus_b": "modulus_b_MPa", "poisson_a": "poisson_a",
            "poisson_b": "poisson_b", "law": "law", "layering": "layering", "load_a": "load_a_N"}
_EF_PATHS = ("surface_a", "surface_b", "bone_a", "bone_b")


@dataclass(frozen=True)
class CalibrationSpec:
    """A parsed calibration TOML: the model, the free constants and the measurements (x, y)."""

    source: Path
    model_path: Path
    model_raw: dict
    kind: MeasurementKind
    free: tuple[FreeConstant, ...]
    x: np.ndarray
    y: np.ndarray
    uncertainty: np.ndarray | None
    engine: str | None
    quantities: tuple[str, ...] = ()  # an EF case: what each measurement is
    targets: tuple[tuple[str, str | None], ...] = ()  # a joint: each measurement's (instant, layer or None)


def _num(where: str, key: str, v: Any, positive: bool = False) -> float:
    return as_number(v, name=f"{where}: {key}", positive=positive)


def _read_curve_csv(path: Path, where: str, kind: MeasurementKind) -> tuple[list[float], list[float], list[float] | None]:
    need = f"{kind.x}, {kind.y}[, {kind.uncertainty}]"
    if not path.is_file():
        raise InputError(f"{where}: no such file {path} (CSV with {need})")
    with path.open(newline="", encoding="utf-8-sig") as fh:  # a spreadsheet's byte-order mark is dropped
        rows = list(csv.DictReader(fh))
    if not rows or not {kind.x, kind.y} <= set(rows[0]):
        raise InputError(f"{where}: {path} needs a header with {need} (a {kind.model} model)")
    extra = set(rows[0]) - kind.keys
    if extra:
        raise InputError(f"{where}: {path} has unknown column(s) {sorted(extra)}; expected {need}")
    x, y, u = [], [], []
    for i, r in enumerate(rows, start=2):
        try:
            x.append(float(r[kind.x]))
            y.append(float(r[kind.y]))
            if kind.uncertainty in r:
                u.append(float(r[kind.uncertainty]))
        except (TypeError, ValueError):
            raise InputError(f"{where}: {path} row {i}: {r} holds a value that is not a number") from None
        if not all(math.isfinite(v) for v in (x[-1], y[-1], *(u[-1:] if kind.uncertainty in r else []))):
            raise InputError(f"{where}: {path} row {i}: NaN or infinity in {r}")
    return x, y, (u if u else None)


def _model_spec(raw: dict, model_path: Path, overrides: dict, x_max: float):
    """The model's parsed spec with ``overrides`` (and, for an indentation, its depth set to ``x_max``)."""
    from articular.fe.spec import apply_overrides, spec_from_dict

    if _is_biphasic(raw):
        return _biphasic_spec(apply_overrides(raw, overrides), model_path)
    if _is_ef(raw):
        return _ef_arguments(apply_overrides(raw, overrides), model_path)
    if _is_joint(raw):
        from articular.pipelines.fe_joint_file import read_joint

        return read_joint(model_path, data=_set_paths(raw, overrides))
    return spec_from_dict(apply_overrides(raw, {**overrides, "loading.depth": x_max}), source=str(model_path))


def _is_biphasic(raw: dict) -> bool:
    """A biphasic sample, or an indentation study whose cartilage is biphasic (both solved in time)."""
    from articular.fe.biphasic_spec import is_biphasic_indentation, is_biphasic_sample

    return is_biphasic_sample(raw) or is_biphasic_indentation(raw)


def _biphasic_spec(raw: dict, model_path: Path):
    from articular.fe.biphasic_spec import is_biphasic_sample, spec_from_dict, spec_from_indentation

    parse = spec_from_dict if is_biphasic_sample(raw) else spec_from_indentation
    return parse(raw, source=str(model_path), base=model_path.parent)


def _is_ef(raw: dict) -> bool:
    return isinstance(raw.get("ef"), dict)


def _is_joint(raw: dict) -> bool:
    return isinstance(raw.get("joint"), dict)


def _index(node: Any, part: str) -> Any:
    """One segment of a key path: a table's key, or in an array of tables the index of the element whose ``name``
    it is (else the segment read as an index, ASCII digits only); ``None`` where it leads nowhere."""
    if isinstance(node, dict):
        return part if part in node else None
    if isinstance(node, list):
        named = [i for i, x in enumerate(node) if isinstance(x, dict) and x.get("name") == part]
        if named:
            return named[0]
        if re.fullmatch(r"[0-9]+", part) and int(part) < len(node):
            return int(part)
    return None


def _step(node: Any, part: str) -> Any:
    i = _index(node, part)
    return None if i is None else node[i]


def _lookup(raw: dict, key: str) -> Any:
    node: Any = raw
    for part in key.split("."):
        node = _step(node, part)
    return node


def _canonical(raw: dict, key: str) -> tuple:
    """The key path as the tables and indices it reaches: two spellings of one constant (by name and by index)
    compare equal."""
    node: Any = raw
    out = []
    for part in key.split("."):
        i = _index(node, part)
        if i is None:
            return tuple(key.split("."))
        out.append(i)
        node = node[i]
    return tuple(out)


def _set_paths(raw: dict, overrides: dict) -> dict:
    """A deep copy of ``raw`` with each key path (through arrays of tables by name) set; each must exist."""
    import copy

    out = copy.deepcopy(raw)
    for key, value in overrides.items():
        *head, last = key.split(".")
        node: Any = out
        for part in head:
            node = _step(node, part)
        if not isinstance(node, dict) or last not in node:
            raise InputError(f"{key}: no such constant in the model")
        node[last] = value
    return out


def _ef_arguments(raw: dict, model_path: Path) -> dict:
    """``analyse_contact`` keyword arguments from an [ef] table (checked: keys, types, files)."""
    table = raw["ef"]
    if unknown := sorted(set(raw) - {"ef"}):
        raise InputError(f"{model_path}: an EF model holds only an [ef] table, got also {unknown}")
    if bad := sorted(set(table) - set(_EF_KEYS)):
        raise InputError(f"{model_path} [ef]: unknown key(s) {bad}; expected {sorted(_EF_KEYS)}")
    for key in ("surface_a", "surface_b", "load_a"):
        if key not in table:
            raise InputError(f"{model_path} [ef]: {key} is required (surfaces A and B, and the load on A in N)")
    args = {}
    for key, value in table.items():
        if key in _EF_PATHS:
            if not isinstance(value, str):
                raise InputError(f"{model_path} [ef] {key}: a file path (string), got {value!r}")
            value = str((model_path.parent / value).resolve())
        elif key == "load_a":
            if not (isinstance(value, list) and len(value) == 3 and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
                raise InputError(f"{model_path} [ef] load_a: three numbers (N) like [0, 0, -700], got {value!r}")
        elif key in ("modulus_a", "modulus_b", "thickness_a", "thickness_b", "poisson_a", "poisson_b"):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{model_path} [ef] {key}: a finite number, got {value!r}")
            if key.startswith(("modulus", "thickness")) and value <= 0:
                raise InputError(f"{model_path} [ef] {key} = {value} must be > 0")
            if key.startswith("poisson") and not -1 < value < 0.5:
                raise InputError(f"{model_path} [ef] {key} = {value} must lie in (−1, 0.5)")
        args[_EF_KEYS[key]] = value
    return args


def _joint_measurements(path: Path, data: dict, points, quantities: list, targets: list, xs: list, ys: list,
                        us: list) -> list:
    """A joint's ``[[measurement]]`` tables (instant, quantity[, layer], value[, uncertainty]), appended to the
    lists; returns no points left for the curve readers."""
    from articular.pipelines.fe_joint import MEASURABLE, QUANTITIES

    if "measurements" in data:
        raise InputError(f"{path}: a joint is measured by [[measurement]] tables (instant, quantity[, layer], value"
                         "[, uncertainty]), not a CSV")
    seen = set()
    for i, t in enumerate(points if isinstance(points, list) else [], start=1):
        where = f"{path} [[measurement]] #{i}"
        if not isinstance(t, dict) or (unknown := sorted(set(t) - _JOINT_MEASUREMENT_KEYS)):
            raise InputError(f"{where}: a joint is measured by instant, quantity[, layer], value[, uncertainty]"
                             + (f"; unknown key(s) {unknown}" if isinstance(t, dict) else ""))
        instant, q, layer = t.get("instant"), t.get("quantity"), t.get("layer")
        if not isinstance(instant, str) or not instant:
            raise InputError(f"{where}: instant = \"NAME\" (one of the joint file's [[instants]])")
        if q not in MEASURABLE:
            raise InputError(f"{where}: quantity must be one of {list(MEASURABLE)}, got {q!r}")
        if layer is not None and not isinstance(layer, str):
            raise InputError(f"{where}: layer = \"NAME\" (a contact's slave layer, or LAYER:REGION)")
        if layer is None and q not in ("approach_mm", "force_N"):
            raise InputError(f"{where}: {q} is a layer's: give layer = \"NAME\" (a contact's slave layer)")
        if layer is not None and q not in QUANTITIES:
            raise InputError(f"{where}: {q} is the joint's, not a layer's; leave out layer")
        if (instant, q, layer) in seen:
            raise InputError(f"{where}: {q} of instant {instant!r}{' on ' + layer if layer else ''} is measured twice")
        seen.add((instant, q, layer))
        quantities.append(q)
        targets.append((instant, layer))
        xs.append(float(len(xs) + 1))  # the measurement's number
        ys.append(_num(where, "value", t.get("value"), positive=True))
        if "uncertainty" in t:
            us.append(_num(where, "uncertainty", t["uncertainty"], positive=True))
    return []


def _check_joint_targets(path: Path, joint, quantities: list, targets: list) -> None:
    """Each measurement names an instant of the joint, a read-out layer, and a quantity that instant has."""
    readable = {c.slave for c in joint.contacts} | {f"{r.layer}:{r.name}" for r in joint.regions}
    for i, (q, (name, layer)) in enumerate(zip(quantities, targets), start=1):
        where = f"{path} [[measurement]] #{i}"
        try:
            instant = joint.instant(name)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
        if layer is not None and layer not in readable:
            raise InputError(f"{where}: layer {layer!r} is read out by no contact; one of {sorted(readable)}")
        if layer is None and q == "approach_mm" and instant.force_N is None:
            raise InputError(f"{where}: instant {name!r} prescribes the displacement; measure its force_N instead")
        if layer is None and q == "force_N" and instant.force_N is not None:
            raise InputError(f"{where}: instant {name!r} prescribes the force; measure its approach_mm instead (or "
                             "a layer's force_N)")


def load_calibration(path: str | Path) -> CalibrationSpec:
    """Parse and check a calibration TOML (data only: nothing in it is executed)."""
    path = Path(path)
    data = read_toml(path, "calibration file")
    if unknown := sorted(set(data) - _TOP_KEYS):
        raise InputError(f"{path}: unknown key(s) {unknown}; expected {sorted(_TOP_KEYS)}")
    if not isinstance(data.get("model"), str):
        raise InputError(f"{path}: model = \"MODEL.toml\" (an indentation study, a biphasic sample, an [ef] case or an fe3d joint file) is required")
    model_path = (path.parent / data["model"]).resolve()
    if not model_path.is_file():
        raise InputError(f"{path}: model {data['model']!r}: no such file {model_path}")
    raw = read_toml(model_path, "model file")
    if _is_biphasic(raw):
        try:
            parsed = _biphasic_spec(raw, model_path)
        except InputError as exc:
            raise InputError(f"{path}: the model {model_path.name}: {exc}") from None
        if parsed.is_sphere:
            kind = SPHERE_CREEP if parsed.control == "force" else SPHERE_DEPTH
        else:
            kind = BIPHASIC_CREEP if parsed.control == "force" else BIPHASIC_RELAXATION
    elif _is_ef(raw):
        kind = EF
    elif _is_joint(raw):
        kind = JOINT
    else:
        kind = INDENTATION
    free_tables = data.get("free")
    if not isinstance(free_tables, list) or not free_tables:
        raise InputError(f"{path}: give at least one [[free]] table (name, keys, lower, upper)")
    free = []
    for i, t in enumerate(free_tables, start=1):
        where = f"{path} [[free]] #{i}"
        if not isinstance(t, dict):
            raise InputError(f"{where}: expected a table")
        if unknown := sorted(set(t) - _FREE_KEYS):
            raise InputError(f"{where}: unknown key(s) {unknown}; expected {sorted(_FREE_KEYS)}")
        keys = t.get("keys", [t["key"]] if "key" in t else None)
        if not (isinstance(keys, list) and keys and all(isinstance(k, str) and k for k in keys)):
            raise InputError(f"{where}: keys = [\"materials.tibial_cartilage.E\", …] (the model's TOML key paths it sets)")
        for k in keys:
            node = _lookup(raw, k)
            if isinstance(node, bool) or not isinstance(node, (int, float)):
                raise InputError(f"{where}: {k!r} is not a number in {model_path.name} "
                                 f"({'absent' if node is None else repr(node)}); name a constant the model sets")
        name = t.get("name", keys[0].split(".")[-1])
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}: name must be a non-empty string")
        if name in {c.name for c in free}:
            raise InputError(f"{where}: another [[free]] table is already called {name!r} (without a name, the last "
                             "segment of the first key names it): give each a name")
        lower = _num(where, "lower", t.get("lower"))
        upper = _num(where, "upper", t.get("upper"))
        initial = None if t.get("initial") is None else _num(where, "initial", t["initial"])
        try:
            free.append(FreeConstant(name=name, lower=lower, upper=upper, keys=tuple(keys), initial=initial,
                                     unit=str(t.get("unit", ""))))
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    xs, ys, us = [], [], []
    quantities: list[str] = []
    targets: list[tuple[str, str | None]] = []
    points = data.get("measurement", [])
    if kind is JOINT:
        points = _joint_measurements(path, data, points, quantities, targets, xs, ys, us)
    if kind is EF:
        if "measurements" in data:
            raise InputError(f"{path}: an EF case is measured by [[measurement]] tables (quantity, value"
                             "[, uncertainty]), not a CSV")
        for i, t in enumerate(points if isinstance(points, list) else [], start=1):
            where = f"{path} [[measurement]] #{i}"
            if not isinstance(t, dict) or (unknown := sorted(set(t) - {"quantity", "value", "uncertainty"})):
                raise InputError(f"{where}: an EF case is measured by quantity, value[, uncertainty]"
                                 + (f"; unknown key(s) {unknown}" if isinstance(t, dict) else ""))
            q = t.get("quantity")
            if q not in EF_QUANTITIES:
                raise InputError(f"{where}: quantity must be one of {list(EF_QUANTITIES)}, got {q!r}")
            if q in quantities:
                raise InputError(f"{where}: {q} is measured twice; give it once")
            quantities.append(q)
            xs.append(float(len(xs) + 1))  # the measurement's number
            ys.append(_num(where, "value", t.get("value"), positive=True))
            if "uncertainty" in t:
                us.append(_num(where, "uncertainty", t["uncertainty"], positive=True))
        points = []
    keys_text = f"{kind.x}, {kind.y}[, {kind.uncertainty}]"
    if not isinstance(points, list):
        raise InputError(f"{path}: measurements are [[measurement]] tables ({keys_text})")
    for i, t in enumerate(points, start=1):
        where = f"{path} [[measurement]] #{i}"
        if not isinstance(t, dict):
            raise InputError(f"{where}: expected a table")
        if unknown := sorted(set(t) - kind.keys):
            raise InputError(f"{where}: unknown key(s) {unknown}; a {kind.model} model is measured by {keys_text}")
        xs.append(_num(where, kind.x, t.get(kind.x), positive=True))
        ys.append(_num(where, kind.y, t.get(kind.y), positive=True))
        if kind.uncertainty in t:
            us.append(_num(where, kind.uncertainty, t[kind.uncertainty], positive=True))
    table = data.get("measurements")
    if table is not None:
        if not isinstance(table, dict) or set(table) != {"csv"} or not isinstance(table["csv"], str):
            raise InputError(f"{path}: [measurements] holds one key, csv = \"curve.csv\"")
        x, y, u = _read_curve_csv(path.parent / table["csv"], f"{path} [measurements]", kind)
        xs += x
        ys += y
        us += u or []
    if not xs:
        if kind is JOINT:
            raise InputError(f"{path}: no measurements; give [[measurement]] tables (instant, quantity[, layer], value"
                             "[, uncertainty])")
        raise InputError(f"{path}: no measurements; give [[measurement]] tables ({keys_text}) or [measurements] csv")
    if us and len(us) != len(xs):
        raise InputError(f"{path}: give {kind.uncertainty} for every measurement or for none ({len(us)} of {len(xs)})")
    x = np.asarray(xs)
    if np.any(x <= 0) or np.any(np.asarray(ys) <= 0):
        raise InputError(f"{path}: {kind.x} and {kind.y} must be > 0")
    if kind not in (EF, JOINT) and np.unique(x).size != x.size:
        raise InputError(f"{path}: a {kind.x} is measured twice; give each once (average repeated tests)")
    engine = data.get("engine")
    if engine is None and kind is JOINT:
        engine = "calculix"
    if engine is not None and engine not in ("articular", "calculix"):
        raise InputError(f"{path}: engine must be \"articular\" or \"calculix\", got {engine!r}")
    canon = {k: _canonical(raw, k) for c in free for k in c.keys}
    shared = sorted({k for c in free for k in c.keys
                     if sum(canon[k] in {canon[x] for x in d.keys} for d in free) > 1})
    if shared:
        raise InputError(f"{path}: the key(s) {shared} are freed by more than one [[free]] table; free each model key "
                         "once (list several keys in one table to tie them)")
    # the model must accept every free constant at its start value and at both bounds (a typo in a key
    # path, a law without E, a bound the model refuses — found now, not halfway through the search)
    start = {c.name: c.start() for c in free}
    try:
        probe = _model_spec(raw, model_path, tie(start, free), float(x.max()))
    except InputError as exc:
        raise InputError(f"{path}: the model {model_path.name} does not accept the free constants: {exc}") from None
    for c in free:
        for bound, value in (("lower", c.lower), ("upper", c.upper)):
            try:
                _model_spec(raw, model_path, tie({**start, c.name: value}, free), float(x.max()))
            except InputError as exc:
                raise InputError(f"{path} [[free]] {c.name}: {bound} = {value:g} is not a value the model accepts "
                                 f"({exc}); narrow the bounds") from None
    if kind in (BIPHASIC_CREEP, BIPHASIC_RELAXATION, SPHERE_CREEP, SPHERE_DEPTH) and x.max() > probe.end_s:
        raise InputError(f"{path}: a measurement at {x.max():g} s lies past the model's [loading] end = "
                         f"{probe.end_s:g} s; extend end")
    if kind is JOINT:
        _check_joint_targets(path, probe, quantities, targets)
    if kind is EF:
        for key in (p for c in free for p in c.keys):
            if not key.startswith("ef."):
                raise InputError(f"{path}: free key {key!r}: an EF case's constants are ef.KEY (e.g. ef.modulus_b)")
    order = np.argsort(x)
    return CalibrationSpec(source=path, model_path=model_path, model_raw=raw, kind=kind, free=tuple(free),
                           x=x[order], y=np.asarray(ys)[order], uncertainty=np.asarray(us)[order] if us else None,
                           engine=engine, quantities=tuple(quantities), targets=tuple(targets))


def _force_at(curve, depths: np.ndarray) -> np.ndarray:
    """Force at ``depths`` from the converged steps: exact at a step, else monotone (PCHIP) in
    ln F against ln d — contact forces grow as a power of depth (Hertz: 1.5), which this follows
    far better than PCHIP in F against d (0.5 % off between the knee example's steps); below the
    first step the power through the first two."""
    x = np.asarray(curve.indentation_mm, dtype=float)
    f = np.asarray(curve.force_N, dtype=float)
    keep = (x > 0) & (f > 0)
    x, f = x[keep], f[keep]
    out = np.empty_like(depths, dtype=float)
    for i, d in enumerate(depths):
        hit = np.flatnonzero(np.isclose(x, d, rtol=1e-9, atol=0))
        out[i] = f[hit[0]] if hit.size else np.nan
    rest = np.isnan(out)
    if rest.any():
        if x.size < 2:
            raise InputError("the model's curve has fewer than two loaded steps; give its [loading] more steps")
        lx, lf = np.log(x), np.log(f)
        ld = np.log(depths[rest])
        inner = PchipInterpolator(lx, lf, extrapolate=True)(ld)
        slope = (lf[1] - lf[0]) / (lx[1] - lx[0])
        out[rest] = np.exp(np.where(ld < lx[0], lf[0] + slope * (ld - lx[0]), inner))
    return out


def _relocate_meshes(joint_data: dict, base: Path, out: Path) -> None:
    """The joint file's mesh paths (relative to ``base``) made relative to ``out``, in place."""
    import os

    for bone in (joint_data.get("bones") or {}).values():
        for layer in (bone.get("layers") or []) if isinstance(bone, dict) else []:
            for key in ("surface", "bone_surface"):
                if isinstance(layer.get(key), str):
                    target = Path(layer[key]) if Path(layer[key]).is_absolute() else base / layer[key]
                    layer[key] = os.path.relpath(target.resolve(), Path(out).resolve())


def _toml_key(k: str) -> str:
    """A key as TOML writes it: bare where it may be (letters, digits, _ and -), else quoted."""
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def toml_text(data: dict, _prefix: str = "") -> str:
    """A nested dict of tables, numbers, strings, booleans and lists of them (arrays of tables too) as TOML text;
    keys quoted where TOML needs it (a tendon called "patellar tendon")."""
    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict) and not v:
            return "{}"
        raise InputError(f"cannot write {v!r} as TOML")

    def tables(v: Any) -> bool:           # an array of tables ([[name]])
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    def inline(v: Any) -> bool:
        return (not isinstance(v, dict) or not v) and not tables(v)

    lines = [f"{_toml_key(k)} = {value(v)}" for k, v in data.items() if inline(v)]
    for k, v in data.items():
        if isinstance(v, dict) and v:
            name = f"{_prefix}{_toml_key(k)}"
            body = toml_text(v, name + ".")
            if any(inline(x) for x in v.values()):
                lines.append(f"\n[{name}]")
            lines.append(body)
    for k, v in data.items():
        if tables(v):
            name = f"{_prefix}{_toml_key(k)}"
            for item in v:
                lines += [f"\n[[{name}]]", toml_text(item, name + ".")]
    return "\n".join(line for line in lines if line != "")


@dataclass(frozen=True)
class _Evaluation:
    """One model run: its curve for the figure and its predictions at the measurements."""

    x: np.ndarray
    y: np.ndarray
    predictions: np.ndarray
    engine: str
    wall_s: float


def _evaluate(spec: CalibrationSpec, values: dict[str, float], engine: str | None) -> _Evaluation:
    import time

    overrides = tie(values, spec.free)
    model = _model_spec(spec.model_raw, spec.model_path, overrides, float(spec.x.max()))
    shown = ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
    t0 = time.perf_counter()
    if spec.kind is EF:
        from articular.pipelines.contact_analysis import analyse_contact

        report = analyse_contact(**model)
        values = np.array([float(report[q]) for q in spec.quantities])
        return _Evaluation(np.arange(1, values.size + 1, dtype=float), values, values, "articular (EF)",
                           time.perf_counter() - t0)
    if spec.kind is JOINT:
        from articular.errors import ArticularError
        from articular.pipelines.fe_joint import instant_measures

        measured: dict[str, dict] = {}
        for name, _ in spec.targets:
            if name not in measured:
                try:
                    measured[name] = instant_measures(model, model.instant(name), engine=engine or "calculix")
                except ArticularError as exc:
                    raise InputError(f"the joint could not be solved with {shown}: {exc}; narrow the bounds to "
                                     "values it can solve") from None
        values = np.array([float(measured[n]["layers"][lay][q] if lay else measured[n][q])
                           for q, (n, lay) in zip(spec.quantities, spec.targets)])
        label = next(iter(measured.values()))["engine"]
        return _Evaluation(np.arange(1, values.size + 1, dtype=float), values, values, label, time.perf_counter() - t0)
    if spec.kind is INDENTATION:
        from articular.fe.spec import run_spec

        curve = run_spec(model, engine=engine)
        depth = float(spec.x.max())
        if not curve.converged or float(np.max(curve.indentation_mm, initial=0.0)) < depth * (1 - 1e-9):
            raise InputError(f"the model did not reach {depth:g} mm with {shown}: {curve.message}; narrow the bounds "
                             "to values the model can solve, or add steps in its [loading]")
        return _Evaluation(np.r_[0.0, curve.indentation_mm], np.r_[0.0, curve.force_N],
                           _force_at(curve, spec.x), curve.engine, curve.wall_s)
    from articular.fe.biphasic_spec import run_sample

    hist = run_sample(model, extra_times_s=spec.x)
    y = {BIPHASIC_CREEP: "platen_displacement_mm", BIPHASIC_RELAXATION: "platen_force_N", SPHERE_CREEP: "depth_mm",
         SPHERE_DEPTH: "force_N"}[spec.kind]
    y = getattr(hist, y)
    idx = np.searchsorted(hist.time_s, spec.x)
    idx = np.clip(idx, 0, hist.time_s.size - 1)
    if not np.allclose(hist.time_s[idx], spec.x, rtol=1e-9, atol=0):
        raise InputError("biphasic calibration: a measured time is missing from the model's output times")
    return _Evaluation(hist.time_s, y, y[idx], "articular (biphasic)", time.perf_counter() - t0)


def run_calibration(path: str | Path, *, out_dir: str | Path | None = None, engine: str | None = None,
                    progress: Callable[[str], None] | None = None) -> tuple[CalibrationResult, dict]:
    """Calibrate the constants of ``path`` (a calibration TOML); returns the result and the summary."""
    if engine is not None and engine not in ("articular", "calculix"):
        raise InputError(f"engine: \"articular\" or \"calculix\", got {engine!r}")
    spec = load_calibration(path)
    out = check_output_dir(out_dir) if out_dir is not None else None
    engine = engine or spec.engine
    if engine is not None and spec.kind not in (INDENTATION, JOINT):
        raise InputError(f"--engine {engine}: the {spec.kind.model} model {spec.model_path.name} runs on articular's "
                         "own solver only; drop --engine")
    runs: dict[tuple, _Evaluation] = {}

    def evaluate(values: dict[str, float]) -> _Evaluation:
        key = tuple(round(values[c.name], 12) for c in spec.free)
        if key not in runs:
            runs[key] = _evaluate(spec, values, engine)
            if progress is not None:
                ev = runs[key]
                progress(f"solve {len(runs)}: " + ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
                         + f" → {spec.kind.y} {ev.predictions[-1]:.5g} at {spec.kind.x} {spec.x[-1]:g} "
                         f"({ev.wall_s:.1f} s)")
        return runs[key]

    try:
        result = calibrate(lambda v: evaluate(v).predictions, spec.free, spec.y, uncertainty=spec.uncertainty,
                           jacobian_step=EF_JACOBIAN_STEP if spec.kind in (EF, JOINT) else 1e-4)
    except InputError as exc:
        raise InputError(f"{spec.source}: {exc}") from None
    best = evaluate(result.values)
    from articular.fe.spec import apply_overrides

    if spec.kind is JOINT:
        calibrated = _set_paths(spec.model_raw, tie(result.values, spec.free))
    else:
        calibrated = apply_overrides(spec.model_raw, tie(result.values, spec.free))
    summary = {
        "calibration": str(spec.source), "model": str(spec.model_path), "model_kind": spec.kind.model,
        "engine": best.engine,
        "free": [{"name": c.name, "keys": list(c.keys), "lower": c.lower, "upper": c.upper, "unit": c.unit,
                  "value": result.values[c.name],
                  "ci95": None if result.ci95 is None else list(result.ci95[c.name])} for c in spec.free],
        "measurements": ({spec.kind.x: spec.x.tolist(), spec.kind.y: spec.y.tolist(),
                          spec.kind.uncertainty: None if spec.uncertainty is None else spec.uncertainty.tolist()}
                         if spec.kind not in (EF, JOINT) else
                         {"quantity": list(spec.quantities), "value": spec.y.tolist(),
                          **({"instant": [n for n, _ in spec.targets], "layer": [lay for _, lay in spec.targets]}
                             if spec.kind is JOINT else {}),
                          "uncertainty": None if spec.uncertainty is None else spec.uncertainty.tolist(),
                          "model": best.predictions.tolist()}),
        "result": result.summary(),
        "warnings": list(result.identifiability),
        "provenance": provenance(command="articular calibrate",
                                 inputs={"calibration": spec.source, "model": spec.model_path},
                                 parameters={"engine": best.engine},
                                 engines=("calculix",) if best.engine == "calculix" else ()),
    }
    if out is not None:
        prepare_output_dir(out)
        from articular.reports.fe_figures import calibration_png

        if spec.kind is JOINT:          # the calibrated joint file lives in out: its meshes named from there
            _relocate_meshes(calibrated, spec.model_path.parent, out)

        labels = {"quantity": "measured quantity", "value": "value",
                  "depth_mm": "indentation (mm)" if spec.kind is INDENTATION else "sphere depth (mm)",
                  "time_s": "time (s)", "force_N": "force (N)", "displacement_mm": "platen displacement (mm)"}
        files = {
            "calibrated_model_toml": out / "calibrated_model.toml",
            "calibration_png": calibration_png(out / "calibration.png", best.x, best.y, spec.x, spec.y,
                                               spec.uncertainty, result, title=spec.source.name,
                                               xlabel=labels[spec.kind.x], ylabel=labels[spec.kind.y],
                                               log_x=spec.kind.x == "time_s"),
        }
        files["calibrated_model_toml"].write_text(
            f"# {spec.model_path.name} with the constants calibrated by articular calibrate {spec.source.name}\n"
            + "".join(f"# {c.name} = {result.values[c.name]:.6g} {c.unit}\n" for c in spec.free)
            + toml_text(calibrated) + "\n", encoding="utf-8")
        summary["files"] = {k: str(v) for k, v in files.items()}
        summary["files"]["calibration_json"] = str(out / "calibration.json")
        write_json(out / "calibration.json", summary)
    return result, summary


__all__ = ["CalibrationSpec", "MeasurementKind", "load_calibration", "run_calibration", "toml_text"]
