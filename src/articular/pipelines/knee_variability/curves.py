"""Stage 1 of the knee variability study: FE force–indentation curves of the Yeoh designs.

Curves file (CSV, one line per FE run, ``#`` lines are comments)
----------------------------------------------------------------
=====================================  ==============================================================
column                                 content
=====================================  ==============================================================
``group``                              ``healthy`` or ``oa``
``curve``                              integer id of the run within its group (the batch row id)
``status``                             optional; ``done`` (used), ``not_converged`` / ``failed``
                                       (kept for the record, excluded from the study with a note)
``femoral_C10`` … ``tibial_C20``       the four Yeoh constants of the run (MPa)
``force_0.05mm_N`` … ``force_1.00mm_N``  contact force at each of the 20 indentation steps (N):
                                       SPEC §5.3, 1.00 mm in 20 equal steps
=====================================  ==============================================================

:func:`read_curves_csv` checks everything before the study starts: the columns, the depth
grid of the force columns (exactly 0.05, 0.10, …, 1.00 mm), numbers in every used cell,
unique (group, curve) pairs, and each curve with the validation of
:class:`~articular.multibody.contact_laws.TabulatedContact` (finite, ≥ 0, non-decreasing);
an :class:`InputError` names the file line, group and curve.

``packaged`` (:func:`packaged_curves_path`) is ``articular/examples/data/knee_stage1_curves.csv``,
computed once with :func:`run_stage1` at the SPEC defaults (provenance in the ``.json`` beside
it).

FE runs
-------
:func:`run_stage1` solves :data:`STAGE1_SPEC` (the SPEC §5.3 model at the mesh of
``docs/indent_example.toml``) for ``sobol_design(n, group, seed)`` of both groups with
:func:`articular.fe.batch.run_batch` into ``<out>/healthy`` and ``<out>/oa`` (resumable
``batch.sqlite``: rerun to finish), or — given a ``distributed.Client`` — maps the same rows
onto the dask cluster and stores them in the same database format.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from articular.errors import InputError
from articular.pipelines.knee_variability.design import GROUPS, STAGE1_SEED, YEOH_KEYS, YEOH_NAMES

#: SPEC §5.3: the sphere is driven to 1.00 mm in 20 equal steps.
DEPTHS_MM = np.round(np.arange(1, 21) * 0.05, 10)
FORCE_COLUMNS = tuple(f"force_{d:.2f}mm_N" for d in DEPTHS_MM)
PACKAGED = "packaged"

#: The SPEC §5.3 indentation model, exactly the content of ``docs/indent_example.toml``.
STAGE1_SPEC: dict[str, Any] = {
    "geometry": {"sphere_radius": 40.0, "femoral_cartilage": 2.3, "tibial_cartilage": 2.1, "plane_radius": 25.0,
                 "plane_bone": 5.0, "sphere_bone": 5.0},
    "loading": {"depth": 1.0, "steps": 20},
    "materials": {"bone": {"law": "linear", "E": 17200.0, "nu": 0.39},
                  "femoral_cartilage": {"law": "yeoh", "C10": 1.4, "C20": 3.65},
                  "tibial_cartilage": {"law": "yeoh", "C10": 2.0, "C20": 4.5}},
    "mesh": {"radial_size": 0.4, "cartilage_elements": 3, "bone_elements": 3, "growth": 1.15},
    "contact": {"penalty": 0, "friction": 0.0},
    "solver": {"engine": "articular", "integration": "reduced", "timeout_s": 600},
}


@dataclass
class StageOneCurves:
    """The usable stage-1 curves (converged runs only), one row each.

    Attributes
    ----------
    group : (n,) str
    curve : (n,) int
        Id of the run within its group.
    yeoh_MPa : (n, 4) float
        femoral C10, C20, tibial C10, C20.
    force_N : (n, 20) float
        Force at :data:`DEPTHS_MM`.
    excluded : list of dict
        Runs left out (``group``, ``curve``, ``status``, ``reason``).
    source : str
    """

    group: np.ndarray
    curve: np.ndarray
    yeoh_MPa: np.ndarray
    force_N: np.ndarray
    excluded: list[dict[str, Any]] = field(default_factory=list)
    source: str = ""

    @property
    def depth_mm(self) -> np.ndarray:
        return DEPTHS_MM.copy()

    @property
    def n(self) -> int:
        return int(self.group.size)

    def counts(self) -> dict[str, int]:
        return {g: int(np.count_nonzero(self.group == g)) for g in GROUPS}

    def subset(self, index) -> "StageOneCurves":
        i = np.asarray(index)
        return StageOneCurves(self.group[i], self.curve[i], self.yeoh_MPa[i], self.force_N[i], list(self.excluded),
                              self.source)


def packaged_curves_path() -> Path:
    """``articular/examples/data/knee_stage1_curves.csv`` (inside the installed package)."""
    from importlib import resources

    return Path(str(resources.files("articular.examples") / "data" / "knee_stage1_curves.csv"))


#: Least force (N) a contact curve must reach at its last depth (1.00 mm): far below any FE curve.
MIN_FORCE_AT_DEPTH_N = 50.0


def check_curve(force_N: np.ndarray, where: str) -> None:
    """TabulatedContact's validation of one curve on the :data:`DEPTHS_MM` grid; the error names ``where``."""
    from articular.multibody.contact_laws import TabulatedContact

    try:
        TabulatedContact(DEPTHS_MM, np.asarray(force_N, float)[None], name=where)
    except InputError as exc:
        import re

        msg = str(exc).replace(f"{where} row 0:", f"{where}:")
        msg = re.sub(r"at point (\d+)", lambda m: f"at point {m.group(1)} ({FORCE_COLUMNS[int(m.group(1))]})"
                     if int(m.group(1)) < len(FORCE_COLUMNS) else m.group(0), msg)
        raise InputError(msg) from None
    f = np.asarray(force_N, float)
    if not f[-1] >= MIN_FORCE_AT_DEPTH_N:
        raise InputError(f"{where}: the force at {DEPTHS_MM[-1]:.2f} mm is {f[-1]:.4g} N, below the "
                         f"{MIN_FORCE_AT_DEPTH_N:g} N of any cartilage contact (the SPEC curves reach ≈ 1–4 kN): a "
                         "knee on this curve never settles; check the unit (N) and the curve")


def _float(text: str, where: str, column: str) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{where}: column {column!r} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: column {column!r} is not finite ({text!r})")
    return v


def read_curves_csv(path: str | Path) -> StageOneCurves:
    """Read and validate a stage-1 curves file (format in the module docstring).

    ``path`` may be ``"packaged"``. Rows whose ``status`` is not ``done`` are excluded (listed
    in ``excluded``). Raises :class:`InputError` for a missing file or columns, a wrong depth
    grid, a bad cell, a duplicate (group, curve) or a curve that is not a valid contact law.
    """
    if str(path) == PACKAGED:
        path = packaged_curves_path()
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            lines = [(i, line) for i, line in enumerate(fh, start=1) if line.strip() and not line.lstrip().startswith("#")]
    except FileNotFoundError:
        raise InputError(f"{path}: curves file not found (give a CSV, or 'packaged')") from None
    except (UnicodeDecodeError, IsADirectoryError) as exc:
        raise InputError(f"{path}: not a text CSV file ({exc})") from None
    if not lines:
        raise InputError(f"{path}: empty curves file")
    reader = csv.reader([line for _, line in lines])
    header = [h.strip() for h in next(reader)]
    missing = [c for c in ("group", "curve", *YEOH_NAMES) if c not in header]
    force_cols = [h for h in header if h.startswith("force_")]
    grid = []
    for h in force_cols:
        try:
            grid.append(float(h.removeprefix("force_").removesuffix("_N").removesuffix("mm")))
        except ValueError:
            raise InputError(f"{path}: column {h!r}: expected force_<depth>mm_N, e.g. force_0.05mm_N") from None
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected group, curve, [status,] "
                         f"{', '.join(YEOH_NAMES)}, {FORCE_COLUMNS[0]} … {FORCE_COLUMNS[-1]}")
    if len(grid) != DEPTHS_MM.size or not np.allclose(grid, DEPTHS_MM, rtol=0, atol=1e-9):
        shown = ", ".join(f"{g:g}" for g in grid) or "none"
        raise InputError(f"{path}: force columns must be the SPEC §5.3 depth grid 0.05, 0.10, …, 1.00 mm "
                         f"(20 steps: {FORCE_COLUMNS[0]} … {FORCE_COLUMNS[-1]}); found depths {shown}")
    col = {h: i for i, h in enumerate(header)}
    groups, ids, yeoh, forces, excluded, seen = [], [], [], [], [], {}
    for (line_no, _), cells in zip(lines[1:], reader):
        if len(cells) != len(header):
            raise InputError(f"{path}: line {line_no}: {len(cells)} cells for {len(header)} columns")
        g = cells[col["group"]].strip().lower()
        if g not in GROUPS:
            raise InputError(f"{path}: line {line_no}: group must be 'healthy' or 'oa', got {cells[col['group']]!r}")
        try:
            cid = int(cells[col["curve"]])
        except ValueError:
            raise InputError(f"{path}: line {line_no}: column 'curve' must be an integer id, "
                             f"got {cells[col['curve']]!r}") from None
        where = f"{path}: line {line_no} (group {g}, curve {cid})"
        if (g, cid) in seen:
            raise InputError(f"{where}: duplicate of line {seen[(g, cid)]}")
        seen[(g, cid)] = line_no
        status = cells[col["status"]].strip() if "status" in col else "done"
        if status != "done":
            excluded.append({"group": g, "curve": cid, "status": status,
                             "reason": f"status {status!r} in {path.name} (the FE run did not converge)"})
            continue
        y = [_float(cells[col[k]], where, k) for k in YEOH_NAMES]
        f = np.array([_float(cells[col[h]], where, h) for h in force_cols])
        check_curve(f, where)
        groups.append(g)
        ids.append(cid)
        yeoh.append(y)
        forces.append(f)
    if not groups:
        raise InputError(f"{path}: no usable curves (every row is excluded or the file has only a header)")
    return StageOneCurves(np.array(groups), np.array(ids, int), np.array(yeoh, float), np.array(forces, float),
                          excluded, str(path))


def write_curves_csv(curves: StageOneCurves, path: str | Path, *, comments: list[str] | None = None) -> Path:
    """Write ``curves`` (and their excluded rows, marked by ``status``) in the curves-file format."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [(g, int(c), "done", list(y), list(f)) for g, c, y, f in
            zip(curves.group, curves.curve, curves.yeoh_MPa, curves.force_N)]
    rows += [(e["group"], int(e["curve"]), e["status"], e.get("yeoh_MPa") or [math.nan] * 4,
              e.get("force_N") or [math.nan] * DEPTHS_MM.size) for e in curves.excluded]
    rows.sort(key=lambda r: (GROUPS.index(r[0]), r[1]))

    def fmt(v: float) -> str:
        return "" if not math.isfinite(v) else f"{v:.8g}"

    with path.open("w", newline="") as fh:
        for c in comments or []:
            fh.write(f"# {c}\n")
        w = csv.writer(fh)
        w.writerow(["group", "curve", "status", *YEOH_NAMES, *FORCE_COLUMNS])
        for g, c, s, y, f in rows:
            w.writerow([g, c, s, *map(fmt, y), *map(fmt, f)])
    return path


# --------------------------------------------------------------------------------------------
# FE runs
# --------------------------------------------------------------------------------------------


def stage1_spec():
    """:data:`STAGE1_SPEC` as a validated :class:`~articular.fe.spec.IndentationSpec`."""
    from articular.fe.spec import spec_from_dict

    return spec_from_dict(STAGE1_SPEC, source="articular.pipelines.knee_variability.STAGE1_SPEC")


def curves_from_batches(dirs: dict[str, Path]) -> StageOneCurves:
    """Stage-1 curves from the ``batch.sqlite`` of each group's folder (converged runs only)."""
    from articular.fe.batch import load_batch

    groups, ids, yeoh, forces, excluded = [], [], [], [], []
    for g, d in dirs.items():
        for r in load_batch(d):
            y = [float(r["params"].get(YEOH_KEYS[k], math.nan)) for k in YEOH_NAMES]
            f = np.asarray(r["force_N"], float)
            x = np.asarray(r["indentation_mm"], float)
            ok = r["status"] == "done" and x.size == DEPTHS_MM.size and np.allclose(x, DEPTHS_MM, atol=1e-9)
            if ok:
                try:
                    check_curve(f, f"{d} row {r['row']}")
                except InputError as exc:
                    ok, r["message"] = False, str(exc)
            if not ok:
                on_grid = np.full(DEPTHS_MM.size, math.nan)  # the converged steps, at their depths
                for xi, fi in zip(x, f):
                    k = int(np.argmin(np.abs(DEPTHS_MM - xi)))
                    if abs(DEPTHS_MM[k] - xi) < 1e-9:
                        on_grid[k] = fi
                excluded.append({"group": g, "curve": int(r["row"]), "status": r["status"] if r["status"] != "done"
                                 else "invalid", "reason": r["message"] or r["status"], "yeoh_MPa": y,
                                 "force_N": on_grid.tolist()})
                continue
            groups.append(g)
            ids.append(int(r["row"]))
            yeoh.append(y)
            forces.append(f)
    if not groups:
        raise InputError(f"stage 1: no converged FE run in {', '.join(map(str, dirs.values()))}")
    return StageOneCurves(np.array(groups), np.array(ids, int), np.array(yeoh), np.array(forces), excluded,
                          ", ".join(map(str, dirs.values())))


def run_stage1(out_dir: str | Path, *, n: int = 64, seed: int = STAGE1_SEED, workers: int | None = None,
               client: Any = None, progress: Callable[[str, dict], None] | None = None) -> tuple[StageOneCurves, dict]:
    """FE curves of ``sobol_design(n, group, seed)`` for both groups (SPEC §5.3, §8).

    Parameters
    ----------
    out_dir : path
        ``<out_dir>/healthy`` and ``<out_dir>/oa`` hold each group's resumable batch.
    n : int
        Samples per group (power of 2; SPEC 64).
    seed : int
        Scrambling seed of both groups' designs.
    workers : int, optional
        Local processes (``run_batch``); ignored with ``client``.
    client : distributed.Client, optional
        Run the rows on this dask cluster instead.
    progress : callable(group, record), optional

    Returns
    -------
    (StageOneCurves, info)
        ``info``: ``wall_s`` per group and total, ``computed`` rows, ``engine``, ``elements``,
        ``backend``, ``dirs``.
    """
    from articular.fe.batch import load_batch, run_batch, sobol_design, write_design_csv

    out_dir = Path(out_dir)
    spec = stage1_spec()
    info: dict[str, Any] = {"backend": "dask" if client is not None else "processes", "seed": seed, "n": n,
                            "wall_s": {}, "computed": {}, "dirs": {}}
    t0 = time.perf_counter()
    dirs = {}
    for g in GROUPS:
        rows = sobol_design(n, g, seed=seed)
        d = dirs[g] = out_dir / g
        write_design_csv(rows, d / "design.csv")
        cb = None if progress is None else (lambda rec, g=g: progress(g, rec))
        r = run_batch(spec, rows, d, workers=workers, progress=cb, client=client)
        info["computed"][g], info["wall_s"][g] = len(r.computed), r.wall_s
        info["dirs"][g] = str(d)
        stored = load_batch(d)
        info["engine"] = next((s["engine"] for s in stored if s["engine"]), None)
        info["elements"] = next((s["elements"] for s in stored if s["elements"]), None)
        info.setdefault("fe_wall_s_sum", 0.0)
        info["fe_wall_s_sum"] += float(sum(s["wall_s"] for s in stored if s["wall_s"] == s["wall_s"]))
    info["wall_s"]["total"] = time.perf_counter() - t0
    return curves_from_batches(dirs), info
