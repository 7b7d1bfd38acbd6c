"""Study files: read a study TOML, check every key before anything is computed.

A study names an evaluator, its parameters (ranges or distributions) and a design::

    [study]
    name = "ishigami"
    evaluator = "ishigami"   # a registered name (see articular.studies.registry)
    outputs = ["y"]                                      # optional: keep only these outputs

    [parameters]
    x1 = { uniform = [-3.141592653589793, 3.141592653589793] }
    E  = { normal = [10.0, 1.5], truncate = [6.0, 14.0] }   # mean, sd; truncation optional
    bone = { choices = ["rigid", "homogeneous"] }
    nu = 0.45                                               # fixed (or { fixed = 0.45 })

    [design]
    type = "sobol"          # sobol | latin_hypercube | grid | oat | saltelli
    n = 256                 # sobol / saltelli: a power of 2 (anything else is an InputError)
    seed = 1

Design keys by type (anything else is an error):

* ``sobol``: ``n`` (power of 2), ``seed`` (default 0), ``scramble`` (default true);
* ``latin_hypercube``: ``n``, ``seed``, ``scramble``;
* ``grid``: ``levels`` — one integer for every sampled parameter, or a table
  ``{ E = 5, bone = ["rigid"], nu = [0.3, 0.45] }`` of counts or explicit values
  (uniform: equally spaced over [min, max]; normal: over the truncation bounds or
  mean ± 2 sd; choices: every choice unless listed; fixed: the value);
* ``oat``: ``nominal`` (table, optional: default midpoint / mean / first choice / fixed
  value), ``perturbations`` (table: name → ``{ parameter = new value | "+50 %" }``),
  ``threshold_percent`` (default 20);
* ``saltelli`` (alias ``sobol_indices``): ``n`` (base samples, power of 2), ``seed``,
  ``scramble``, ``calc_second_order`` (default false), ``num_resamples`` (default 100),
  ``conf_level`` (default 0.95). Choice parameters cannot enter a Saltelli design.

Sobol ``n`` must be a power of 2: a Sobol sequence loses its balance otherwise, so a
wrong ``n`` is refused (with the two nearest powers of 2 in the message) rather than warned.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from articular.errors import InputError
from articular.studies.registry import import_evaluator, registered_evaluators, resolve_evaluator

#: Most rows one study may have (its design is built and stored whole).
MAX_DESIGN_ROWS = 1_000_000

DESIGN_TYPES = ("sobol", "latin_hypercube", "grid", "oat", "saltelli")
_DESIGN_ALIASES = {"sobol_indices": "saltelli", "lhs": "latin_hypercube", "full_grid": "grid"}
_DESIGN_KEYS = {
    "sobol": {"n", "seed", "scramble"},
    "latin_hypercube": {"n", "seed", "scramble"},
    "grid": {"levels"},
    "oat": {"nominal", "perturbations", "threshold_percent"},
    "saltelli": {"n", "seed", "scramble", "calc_second_order", "num_resamples", "conf_level"},
}
_PARAM_KEYS = {"uniform", "normal", "truncate", "choices", "fixed", "unit", "description"}
_STUDY_KEYS = {"name", "evaluator", "outputs", "description"}
_RELATIVE = re.compile(r"^\s*([+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)\s*%\s*$")


@dataclass(frozen=True)
class Parameter:
    """One study parameter.

    ``kind`` is ``"uniform"`` (``low``, ``high``), ``"normal"`` (``mean``, ``sd``, optional
    ``truncate``), ``"choices"`` (``choices``) or ``"fixed"`` (``value``).
    """

    name: str
    kind: str
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    sd: float = math.nan
    truncate: tuple[float, float] | None = None
    choices: tuple[Any, ...] = ()
    value: Any = None
    unit: str = ""

    @property
    def sampled(self) -> bool:
        """True for parameters that a sampling design varies (all but fixed)."""
        return self.kind != "fixed"

    @property
    def numeric(self) -> bool:
        """True when values are numbers stored as they are (not as a choice index)."""
        if self.kind == "choices":
            return False
        if self.kind == "fixed":
            return _is_number(self.value)
        return True

    def nominal(self) -> Any:
        """Default nominal value: midpoint, mean, first choice or the fixed value."""
        if self.kind == "uniform":
            return 0.5 * (self.low + self.high)
        if self.kind == "normal":
            return self.mean
        if self.kind == "choices":
            return self.choices[0]
        return self.value


@dataclass(frozen=True)
class Change:
    """A one-at-a-time change: a new ``value``, or a ``relative`` change in percent."""

    value: Any = None
    relative_percent: float | None = None


@dataclass(frozen=True)
class DesignSpec:
    """The ``[design]`` table, with defaults filled in."""

    type: str
    n: int = 0
    seed: int = 0
    scramble: bool = True
    levels: dict[str, int | tuple[Any, ...]] = field(default_factory=dict)
    nominal: dict[str, Any] = field(default_factory=dict)
    perturbations: dict[str, dict[str, Change]] = field(default_factory=dict)
    threshold_percent: float = 20.0
    calc_second_order: bool = False
    num_resamples: int = 100
    conf_level: float = 0.95


@dataclass(frozen=True)
class StudySpec:
    """A checked study: evaluator, parameters in file order, design, outputs kept."""

    name: str
    evaluator: str
    evaluator_path: str
    parameters: dict[str, Parameter]
    design: DesignSpec
    outputs: tuple[str, ...] | None
    text: str
    source: str = "<string>"

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in file order."""
        return tuple(self.parameters)


def load_study(path: str | Path, *, check_evaluator: bool = True) -> StudySpec:
    """Read and check a study TOML file.

    Parameters
    ----------
    path
        The study file.
    check_evaluator
        Resolve the evaluator through the registry and import it now (``False`` when only
        reporting stored results: an unregistered evaluator then leaves ``evaluator_path``
        empty and the spec cannot be run).

    Raises
    ------
    InputError
        The file is missing or not TOML, or any key is wrong (one line per problem).
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read the study file ({exc.strerror}); check the path") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason}); TOML files are UTF-8 — save it "
                         "again as UTF-8") from None
    return parse_study(text, source=str(path), check_evaluator=check_evaluator)


def parse_study(text: str, *, source: str = "<string>", check_evaluator: bool = True) -> StudySpec:
    """Check a study given as TOML text; see :func:`load_study`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML ({exc}); fix the syntax") from None
    problems: list[str] = []
    for key in data:
        if key not in ("study", "parameters", "design"):
            problems.append(f"[{key}]: unknown table; expected [study], [parameters] and [design]")
    study = _table(data, "study", problems)
    params = _parse_parameters(_table(data, "parameters", problems), problems)
    if isinstance(data.get("parameters"), dict) and not data["parameters"]:
        problems.append("[parameters]: no parameters declared")
    design = _parse_design(_table(data, "design", problems), params, problems)

    for key in study:
        if key not in _STUDY_KEYS:
            problems.append(f"study.{key}: unknown key; expected one of {', '.join(sorted(_STUDY_KEYS))}")
    name = study.get("name", Path(source).stem if source != "<string>" else "study")
    if not isinstance(name, str) or not name:
        problems.append(f"study.name: expected a non-empty string, got {name!r}")

    evaluator = study.get("evaluator")
    evaluator_path = ""
    if not isinstance(evaluator, str) or not evaluator:
        problems.append("study.evaluator: missing; give a registered name "
                        f"({', '.join(sorted(registered_evaluators()))})")
    else:
        try:
            evaluator_path = resolve_evaluator(evaluator)  # refuses unregistered code, imports nothing
        except InputError as exc:
            if check_evaluator:  # reporting stored rows needs no evaluator: its path stays empty
                problems.append(str(exc))
        if evaluator_path and check_evaluator:
            try:
                import_evaluator(evaluator_path)
            except Exception as exc:  # noqa: BLE001 - any import failure is the user's to fix
                problems.append(f"study.evaluator: the registered evaluator {evaluator!r} ({evaluator_path}) "
                                f"cannot be imported ({type(exc).__name__}: {exc}); check its package is "
                                "installed")
    outputs = study.get("outputs")
    if outputs is not None:
        if not isinstance(outputs, list) or not outputs or not all(isinstance(o, str) and o for o in outputs):
            problems.append(f"study.outputs: expected a non-empty list of output names, got {outputs!r}")
            outputs = None
        elif len(set(outputs)) != len(outputs):
            problems.append(f"study.outputs: names repeat in {outputs!r}")
        else:
            outputs = tuple(outputs)
    if problems:
        raise InputError(f"{source}: {len(problems)} problem(s) in the study file:\n  " + "\n  ".join(problems))
    assert design is not None
    return StudySpec(
        name=str(name), evaluator=str(evaluator), evaluator_path=evaluator_path, parameters=params,
        design=design, outputs=outputs, text=text, source=source,
    )


def _table(data: dict, key: str, problems: list[str]) -> dict:
    value = data.get(key)
    if value is None:
        problems.append(f"[{key}]: missing table")
        return {}
    if not isinstance(value, dict):
        problems.append(f"{key}: expected a table, got {type(value).__name__}")
        return {}
    return value


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _pair(value: Any, key: str, what: str, problems: list[str]) -> tuple[float, float] | None:
    if (not isinstance(value, list) or len(value) != 2 or not all(_is_number(v) for v in value)
            or not all(math.isfinite(v) for v in value)):
        problems.append(f"{key}: expected [{what}] (two finite numbers), got {value!r}")
        return None
    return float(value[0]), float(value[1])


def _parse_parameters(table: dict, problems: list[str]) -> dict[str, Parameter]:
    params: dict[str, Parameter] = {}
    for name, spec in table.items():
        key = f"parameters.{name}"
        if not isinstance(spec, dict):
            if _is_number(spec) or isinstance(spec, (str, bool)):
                params[name] = Parameter(name, "fixed", value=spec)
            else:
                problems.append(f"{key}: expected a value or a table like {{ uniform = [min, max] }}, got {spec!r}")
            continue
        unknown = set(spec) - _PARAM_KEYS
        for k in sorted(unknown):
            problems.append(f"{key}.{k}: unknown key; expected one of {', '.join(sorted(_PARAM_KEYS))}")
        kinds = [k for k in ("uniform", "normal", "choices", "fixed") if k in spec]
        if len(kinds) != 1:
            problems.append(f"{key}: give exactly one of uniform = [min, max], normal = [mean, sd], "
                            f"choices = [...], fixed = value (got {kinds or 'none'})")
            continue
        kind, unit = kinds[0], str(spec.get("unit", ""))
        if "truncate" in spec and kind != "normal":
            problems.append(f"{key}.truncate: only a normal parameter can be truncated")
        if kind == "uniform":
            pair = _pair(spec["uniform"], f"{key}.uniform", "min, max", problems)
            if pair is not None and pair[0] >= pair[1]:
                problems.append(f"{key}.uniform: empty range, min {pair[0]:g} ≥ max {pair[1]:g}; give min < max")
            elif pair is not None:
                params[name] = Parameter(name, "uniform", low=pair[0], high=pair[1], unit=unit)
        elif kind == "normal":
            pair = _pair(spec["normal"], f"{key}.normal", "mean, sd", problems)
            trunc = None
            if "truncate" in spec:
                trunc = _pair(spec["truncate"], f"{key}.truncate", "low, high", problems)
                if trunc is not None and trunc[0] >= trunc[1]:
                    problems.append(f"{key}.truncate: empty range, low {trunc[0]:g} ≥ high {trunc[1]:g}")
                    trunc = None
                if trunc is None:
                    continue
            if pair is not None and pair[1] <= 0:
                problems.append(f"{key}.normal: sd must be > 0, got {pair[1]:g}")
            elif pair is not None:
                params[name] = Parameter(name, "normal", mean=pair[0], sd=pair[1], truncate=trunc, unit=unit)
        elif kind == "choices":
            ch = spec["choices"]
            if not isinstance(ch, list) or not ch:
                problems.append(f"{key}.choices: expected a non-empty list, got {ch!r}")
            elif len({repr(c) for c in ch}) != len(ch):
                problems.append(f"{key}.choices: values repeat in {ch!r}")
            else:
                params[name] = Parameter(name, "choices", choices=tuple(ch), unit=unit)
        else:
            params[name] = Parameter(name, "fixed", value=spec["fixed"], unit=unit)
    return params


def _int(table: dict, k: str, key: str, default: int | None, problems: list[str], minimum: int = 0) -> int:
    v = table.get(k, default)
    if v is None:
        problems.append(f"{key}: missing; give an integer")
        return 0
    if not isinstance(v, int) or isinstance(v, bool) or v < minimum:
        problems.append(f"{key}: expected an integer ≥ {minimum}, got {v!r}")
        return 0
    return v


def _bool(table: dict, k: str, key: str, default: bool, problems: list[str]) -> bool:
    v = table.get(k, default)
    if not isinstance(v, bool):
        problems.append(f"{key}: expected true or false, got {v!r}")
        return default
    return v


def _power_of_two(n: int, key: str, problems: list[str]) -> None:
    if n > 0 and n & (n - 1):
        lo = 1 << (n.bit_length() - 1)
        problems.append(f"{key}: Sobol sequences need a power of 2, got {n}; use {lo} or {lo * 2}")


def _parse_design(table: dict, params: dict[str, Parameter], problems: list[str]) -> DesignSpec | None:
    if not table:
        return None
    dtype = table.get("type")
    dtype = _DESIGN_ALIASES.get(dtype, dtype) if isinstance(dtype, str) else dtype
    if dtype not in DESIGN_TYPES:
        problems.append(f"design.type: expected one of {', '.join(DESIGN_TYPES)}, got {table.get('type')!r}")
        return None
    allowed = _DESIGN_KEYS[dtype] | {"type"}
    for k in table:
        if k not in allowed:
            problems.append(f"design.{k}: unknown key for a {dtype} design; expected one of "
                            f"{', '.join(sorted(allowed))}")
    kw: dict[str, Any] = {"type": dtype}
    if dtype in ("sobol", "latin_hypercube", "saltelli"):
        kw["n"] = _int(table, "n", "design.n", None, problems, minimum=1)
        kw["seed"] = _int(table, "seed", "design.seed", 0, problems)
        kw["scramble"] = _bool(table, "scramble", "design.scramble", True, problems)
        if dtype != "latin_hypercube":
            _power_of_two(kw["n"], "design.n", problems)
    if dtype == "saltelli":
        kw["calc_second_order"] = _bool(table, "calc_second_order", "design.calc_second_order", False, problems)
        kw["num_resamples"] = _int(table, "num_resamples", "design.num_resamples", 100, problems, minimum=1)
        conf = table.get("conf_level", 0.95)
        if not _is_number(conf) or not 0 < conf < 1:
            problems.append(f"design.conf_level: expected a number in (0, 1), got {conf!r}")
        kw["conf_level"] = float(conf) if _is_number(conf) else 0.95
        for p in params.values():
            if p.kind == "choices":
                problems.append(f"parameters.{p.name}: a saltelli design needs continuous parameters; "
                                "make it fixed or use a grid or oat design")
        if params and not any(p.sampled for p in params.values()):
            problems.append("parameters: a saltelli design needs at least one uniform or normal parameter")
    if dtype in ("sobol", "latin_hypercube") and params and not any(p.sampled for p in params.values()):
        problems.append(f"parameters: a {dtype} design needs at least one parameter that is not fixed")
    if dtype == "grid":
        kw["levels"] = _parse_levels(table.get("levels"), params, problems)
    if dtype == "oat":
        _parse_oat(table, params, problems, kw)
    rows = design_rows(kw, params)
    if rows > MAX_DESIGN_ROWS:
        n_par = max(1, len(params))
        problems.append(
            f"design: {rows:,} rows ({rows * n_par * 8 / 1e9:.3g} GB of parameter values alone) exceed the "
            f"limit of {MAX_DESIGN_ROWS:,} rows per study; lower n or the grid levels, or split the study "
            "into several files")
    return DesignSpec(**kw)


def grid_level_count(p: Parameter, level: int | tuple[Any, ...] | None) -> int:
    """How many values parameter ``p`` takes on a grid axis (``designs.grid_levels`` makes them)."""
    if isinstance(level, tuple):
        return len(level)
    if p.kind == "fixed":
        return 1
    if p.kind == "choices":
        return int(level or len(p.choices))
    return int(level or 1)


def design_rows(kw: dict[str, Any], params: dict[str, Parameter]) -> int:
    """How many rows a design will have, computed before any row is made (exact integers)."""
    dtype = kw["type"]
    if dtype in ("sobol", "latin_hypercube"):
        return int(kw.get("n") or 0)
    if dtype == "saltelli":
        d = sum(1 for p in params.values() if p.sampled)
        return int(kw.get("n") or 0) * ((2 * d + 2) if kw.get("calc_second_order") else (d + 2))
    if dtype == "grid":
        return math.prod(grid_level_count(p, kw.get("levels", {}).get(name)) for name, p in params.items())
    return 1 + len(kw.get("perturbations") or {})


def _parse_levels(levels: Any, params: dict[str, Parameter], problems: list[str]) -> dict:
    out: dict[str, int | tuple[Any, ...]] = {}
    if levels is None:
        levels = {}
    if isinstance(levels, int) and not isinstance(levels, bool):
        levels = {p.name: levels for p in params.values() if p.kind in ("uniform", "normal")}
    if not isinstance(levels, dict):
        problems.append(f"design.levels: expected an integer or a table of counts / value lists, got {levels!r}")
        return out
    for name, v in levels.items():
        key = f"design.levels.{name}"
        if name not in params:
            problems.append(f"{key}: unknown parameter {name!r}; declared: {', '.join(params) or 'none'}")
        elif isinstance(v, int) and not isinstance(v, bool):
            if v < 1:
                problems.append(f"{key}: expected at least 1 level, got {v}")
            elif params[name].kind == "choices" and v > len(params[name].choices):
                problems.append(f"{key}: {v} levels but only {len(params[name].choices)} choices")
            else:
                out[name] = v
        elif isinstance(v, list) and v:
            p = params[name]
            bad = [x for x in v if (p.kind == "choices" and x not in p.choices)
                   or (p.numeric and not _is_number(x))]
            if bad:
                problems.append(f"{key}: values {bad!r} do not fit parameter {name!r} ({p.kind})")
            else:
                out[name] = tuple(v)
        else:
            problems.append(f"{key}: expected a level count or a non-empty list of values, got {v!r}")
    for p in params.values():
        if p.kind in ("uniform", "normal") and p.name not in out:
            problems.append(f"design.levels.{p.name}: missing; give a level count or a list of values")
    return out


def _change(p: Parameter, v: Any, key: str, problems: list[str]) -> Change | None:
    if isinstance(v, str):
        m = _RELATIVE.match(v)
        if m and p.numeric:
            return Change(relative_percent=float(m.group(1)))
        if p.kind == "choices" and v in p.choices:
            return Change(value=v)
        if p.kind == "fixed" and not p.numeric:
            problems.append(f"{key}: {p.name!r} is fixed to {p.value!r}; declare it with "
                            f"choices = [{p.value!r}, {v!r}] to perturb it")
            return None
        problems.append(f"{key}: {v!r} is not a change for {p.name!r}; give a new value or a relative "
                        "change like \"+50 %\"" + (f" (choices: {list(p.choices)!r})" if p.choices else ""))
        return None
    if p.kind == "choices":
        if v in p.choices:
            return Change(value=v)
        problems.append(f"{key}: {v!r} is not one of the choices {list(p.choices)!r}")
        return None
    if not _is_number(v) or not p.numeric:
        problems.append(f"{key}: expected a number or a relative change like \"+50 %\", got {v!r}")
        return None
    return Change(value=v)


def _parse_oat(table: dict, params: dict[str, Parameter], problems: list[str], kw: dict) -> None:
    nominal = table.get("nominal", {})
    if not isinstance(nominal, dict):
        problems.append(f"design.nominal: expected a table parameter = value, got {nominal!r}")
        nominal = {}
    kw["nominal"] = {}
    for name, v in nominal.items():
        if name not in params:
            problems.append(f"design.nominal.{name}: unknown parameter {name!r}; declared: {', '.join(params)}")
        elif params[name].kind == "choices" and v not in params[name].choices:
            problems.append(f"design.nominal.{name}: {v!r} is not one of {list(params[name].choices)!r}")
        elif params[name].numeric and not _is_number(v):
            problems.append(f"design.nominal.{name}: expected a number, got {v!r}")
        else:
            kw["nominal"][name] = v
    perts = table.get("perturbations")
    if not isinstance(perts, dict) or not perts:
        problems.append("design.perturbations: missing; give a table name = { parameter = value | \"+50 %\" }")
        perts = {}
    kw["perturbations"] = {}
    for pname, changes in perts.items():
        key = f"design.perturbations.{_quote(pname)}"
        if pname == "nominal":
            problems.append(f"{key}: 'nominal' is reserved for the nominal run; rename the perturbation")
            continue
        if not isinstance(changes, dict) or not changes:
            problems.append(f"{key}: expected a table of parameter = new value | \"+50 %\", got {changes!r}")
            continue
        parsed: dict[str, Change] = {}
        for name, v in changes.items():
            if name not in params:
                problems.append(f"{key}.{name}: unknown parameter {name!r}; declared: {', '.join(params)}")
                continue
            c = _change(params[name], v, f"{key}.{name}", problems)
            if c is not None:
                parsed[name] = c
        kw["perturbations"][pname] = parsed
    thr = table.get("threshold_percent", 20.0)
    if not _is_number(thr) or thr < 0:
        problems.append(f"design.threshold_percent: expected a number ≥ 0, got {thr!r}")
        thr = 20.0
    kw["threshold_percent"] = float(thr)


def _quote(name: str) -> str:
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else f'"{name}"'
