"""Designs of experiments: a float array of design points and the parameter names.

Every design is a :class:`Design`: ``values`` is an ``(n, d)`` float array over all
parameters in file order (a choice parameter holds the index of its choice, a fixed
non-numeric parameter holds 0), with ``rows()`` giving the decoded dicts that the
evaluator receives. Sampling designs draw points in the unit hypercube of the sampled
(non-fixed) parameters and map them through each parameter's inverse CDF:
uniform → ``scipy.stats.qmc.scale``, normal → ``norm.ppf`` (``truncnorm.ppf`` when truncated),
choices → equal-probability bins. The same seed gives the same design, bit for bit.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from articular.studies.spec import DesignSpec, Parameter, StudySpec, grid_level_count

#: Unit-cube coordinates are clipped to [EPS, 1 − EPS] before a normal inverse CDF, so the
#: corner point of an unscrambled Sobol sequence maps to ±6 sd instead of ±∞.
EPS = 1e-9


@dataclass(frozen=True)
class Design:
    """Design points of a study.

    Attributes
    ----------
    kind
        Design type (``"sobol"``, ``"latin_hypercube"``, ``"grid"``, ``"oat"``, ``"saltelli"``).
    names
        All parameter names (file order); the columns of ``values``.
    values
        ``(n, d)`` float array of encoded design points.
    parameters
        The parameter definitions, by name.
    labels
        One label per row: ``"nominal"`` and perturbation names for OAT, else ``""``.
    sampled
        Names of the parameters the design varies (the SALib problem's variables).
    """

    kind: str
    names: tuple[str, ...]
    values: np.ndarray
    parameters: dict[str, Parameter]
    labels: tuple[str, ...]
    sampled: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.values.shape[0])

    def row(self, i: int) -> dict[str, Any]:
        """Decoded parameters of row ``i`` (what the evaluator receives)."""
        return {n: decode(self.parameters[n], self.values[i, j]) for j, n in enumerate(self.names)}

    def rows(self) -> list[dict[str, Any]]:
        """Decoded parameters of every row."""
        return [self.row(i) for i in range(len(self))]

    def column(self, name: str) -> np.ndarray:
        """Decoded column ``name`` (float for numbers, object array for choices)."""
        j = self.names.index(name)
        p = self.parameters[name]
        if p.numeric:
            return self.values[:, j].copy()
        return np.array([decode(p, x) for x in self.values[:, j]], dtype=object)

    def hash(self) -> str:
        """SHA-256 of the decoded rows, labels and kind (exact float reprs)."""
        blob = json.dumps({"kind": self.kind, "names": self.names, "labels": self.labels,
                           "rows": [[r[n] for n in self.names] for r in self.rows()]})
        return hashlib.sha256(blob.encode()).hexdigest()

    def problem(self) -> dict[str, Any]:
        """SALib problem dict over the sampled parameters (bounds for display only)."""
        bounds = []
        for n in self.sampled:
            p = self.parameters[n]
            if p.kind == "uniform":
                bounds.append([p.low, p.high])
            elif p.truncate is not None:
                bounds.append(list(p.truncate))
            else:
                bounds.append([p.mean - 3 * p.sd, p.mean + 3 * p.sd])
        return {"num_vars": len(self.sampled), "names": list(self.sampled), "bounds": bounds}


def encode(p: Parameter, value: Any) -> float:
    """Float stored in ``Design.values`` for ``value`` of parameter ``p``."""
    if p.kind == "choices":
        return float(p.choices.index(value))
    if not p.numeric:
        return 0.0
    return float(value)


def decode(p: Parameter, x: float) -> Any:
    """Inverse of :func:`encode`; a fixed number keeps its TOML type when unchanged."""
    if p.kind == "choices":
        return p.choices[int(x)]
    if p.kind == "fixed":
        if not p.numeric:
            return p.value
        return p.value if float(p.value) == x else float(x)
    return float(x)


def from_unit(p: Parameter, u: np.ndarray) -> np.ndarray:
    """Map unit-interval coordinates ``u`` to encoded values of parameter ``p``."""
    from scipy import stats
    from scipy.stats import qmc

    u = np.asarray(u, dtype=float)
    if p.kind == "uniform":
        return qmc.scale(u[:, None], [p.low], [p.high])[:, 0]
    if p.kind == "normal":
        if p.truncate is not None:
            a, b = ((t - p.mean) / p.sd for t in p.truncate)
            return stats.truncnorm.ppf(u, a, b, loc=p.mean, scale=p.sd)
        return stats.norm.ppf(np.clip(u, EPS, 1 - EPS), loc=p.mean, scale=p.sd)
    if p.kind == "choices":
        k = len(p.choices)
        return np.minimum(np.floor(u * k), k - 1).astype(float)
    return np.full(u.shape, encode(p, p.value))


def _qmc(cls: type, d: int, scramble: bool, seed: int) -> Any:
    try:
        return cls(d, scramble=scramble, rng=seed)
    except TypeError:  # scipy < 1.15 spells it ``seed``
        return cls(d, scramble=scramble, seed=seed)


def _assemble(spec: StudySpec, kind: str, unit: np.ndarray, labels: tuple[str, ...] | None = None) -> Design:
    params = spec.parameters
    sampled = tuple(n for n, p in params.items() if p.sampled)
    cols = []
    for n, p in params.items():
        if p.sampled:
            cols.append(from_unit(p, unit[:, sampled.index(n)]))
        else:
            cols.append(np.full(unit.shape[0], encode(p, p.value)))
    values = np.column_stack(cols) if cols else np.zeros((unit.shape[0], 0))
    return Design(kind, tuple(params), values, dict(params), labels or ("",) * len(values), sampled)


def sobol_design(spec: StudySpec) -> Design:
    """Scrambled (by default) Sobol sequence of ``design.n`` points, seeded."""
    from scipy.stats import qmc

    d: DesignSpec = spec.design
    dim = sum(p.sampled for p in spec.parameters.values())
    eng = _qmc(qmc.Sobol, dim, d.scramble, d.seed)
    return _assemble(spec, "sobol", eng.random_base2(int(math.log2(d.n))))


def lhs_design(spec: StudySpec) -> Design:
    """Latin hypercube of ``design.n`` points, seeded."""
    from scipy.stats import qmc

    d = spec.design
    dim = sum(p.sampled for p in spec.parameters.values())
    return _assemble(spec, "latin_hypercube", _qmc(qmc.LatinHypercube, dim, d.scramble, d.seed).random(d.n))


def saltelli_design(spec: StudySpec) -> Design:
    """SALib Saltelli/Sobol sample: ``n·(D + 2)`` rows, or ``n·(2D + 2)`` with second order."""
    from SALib.sample import sobol as salib_sobol

    d = spec.design
    sampled = [n for n, p in spec.parameters.items() if p.sampled]
    unit_problem = {"num_vars": len(sampled), "names": sampled, "bounds": [[0.0, 1.0]] * len(sampled)}
    unit = salib_sobol.sample(unit_problem, d.n, calc_second_order=d.calc_second_order,
                              scramble=d.scramble, seed=d.seed)
    return _assemble(spec, "saltelli", np.asarray(unit, dtype=float))


def grid_levels(p: Parameter, level: int | tuple[Any, ...] | None) -> list[Any]:
    """Values of parameter ``p`` on a grid axis (decoded)."""
    if isinstance(level, tuple):
        return list(level)
    k = grid_level_count(p, level)
    if p.kind == "fixed":
        return [p.value]
    if p.kind == "choices":
        return list(p.choices[:k])
    if p.kind == "uniform":
        lo, hi = p.low, p.high
    else:
        lo, hi = p.truncate if p.truncate is not None else (p.mean - 2 * p.sd, p.mean + 2 * p.sd)
    return [0.5 * (lo + hi)] if k == 1 else [float(v) for v in np.linspace(lo, hi, k)]


def grid_design(spec: StudySpec) -> Design:
    """Full factorial grid (file order, last parameter fastest)."""
    params = spec.parameters
    axes = [grid_levels(p, spec.design.levels.get(n)) for n, p in params.items()]
    values = np.array([[encode(params[n], v) for n, v in zip(params, combo)]
                       for combo in itertools.product(*axes)], dtype=float)
    sampled = tuple(n for n, ax in zip(params, axes) if len(ax) > 1)
    return Design("grid", tuple(params), values.reshape(-1, len(params)), dict(params),
                  ("",) * len(values), sampled)


def oat_nominal(spec: StudySpec) -> dict[str, Any]:
    """Nominal parameter set of a one-at-a-time design."""
    nominal = {n: p.nominal() for n, p in spec.parameters.items()}
    nominal.update(spec.design.nominal)
    return nominal


def oat_design(spec: StudySpec) -> Design:
    """Row 0 is the nominal set; then one row per named perturbation (file order)."""
    params = spec.parameters
    nominal = oat_nominal(spec)
    rows, labels = [dict(nominal)], ["nominal"]
    for name, changes in spec.design.perturbations.items():
        row = dict(nominal)
        for pname, ch in changes.items():
            if ch.relative_percent is not None:
                row[pname] = float(nominal[pname]) * (1.0 + ch.relative_percent / 100.0)
            else:
                row[pname] = ch.value
        rows.append(row)
        labels.append(name)
    values = np.array([[encode(params[n], r[n]) for n in params] for r in rows], dtype=float)
    sampled = tuple(sorted({p for ch in spec.design.perturbations.values() for p in ch}, key=list(params).index))
    return Design("oat", tuple(params), values.reshape(-1, len(params)), dict(params), tuple(labels), sampled)


_BUILDERS = {"sobol": sobol_design, "latin_hypercube": lhs_design, "saltelli": saltelli_design,
             "grid": grid_design, "oat": oat_design}


def make_design(spec: StudySpec) -> Design:
    """Build the design that ``spec.design`` describes (deterministic for a given seed)."""
    return _BUILDERS[spec.design.type](spec)
