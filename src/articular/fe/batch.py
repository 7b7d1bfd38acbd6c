"""Batches of indentation runs: Sobol designs of the Yeoh constants and a resumable parallel runner.

:func:`sobol_design` draws the SPEC §5.3 design (femoral/tibial C10, C20 uniform within the
healthy or OA bounds of :data:`SOBOL_BOUNDS`, scrambled Sobol points, ``n`` a power of 2).
:func:`run_batch` solves a base :class:`~articular.fe.spec.IndentationSpec` once per row, a
row being a mapping of TOML key paths to values (``{"materials.femoral_cartilage.C10": 1.1}``)
with an optional integer ``"row"`` id (default: its position in the list).

Results database (``<out_dir>/batch.sqlite``)
---------------------------------------------
Rows run in parallel on local cores (``concurrent.futures.ProcessPoolExecutor``, fresh
``spawn`` processes with BLAS/OpenMP pools capped at one thread each) and are written **as
they complete** by the parent process, one transaction per row, to table ``runs``:

===================  =========================================================================
column               content
===================  =========================================================================
row                  integer id (primary key)
params               the row's overrides, JSON object
status               ``done`` (converged), ``not_converged`` (the solver stopped early; the
                     curve holds the converged steps), ``failed`` (an exception or a crashed
                     worker; ``message`` says which)
message              solver message, or the exception
engine, elements     engine name, element count
indentation_mm,      JSON arrays, per converged step (mm, N, mm, MPa)
force_N, contact_radius_mm, peak_pressure_MPa
von_mises_femoral_MPa, von_mises_tibial_MPa   JSON arrays, peak von Mises stress per step (MPa)
wall_s               wall-clock time of the row (s)
finished_at          ISO time stamp
===================  =========================================================================

and table ``meta`` (the base spec as JSON). Calling :func:`run_batch` again with the same
``out_dir`` resumes: rows stored as ``done`` or ``not_converged`` are skipped (both are
deterministic results), ``failed`` rows are run again. A different base spec, or a stored
row id whose parameters differ, is refused (use a new ``out_dir``). At the end
``curves.csv`` (long format: one line per row and step, with the row's parameters) and
``summary.csv`` (one line per row) are exported.

Interrupting (Ctrl-C, a killed job) loses at most the rows that were running; rerun the same
call to finish. The workers are ``spawn``-ed, so a *script* that calls :func:`run_batch` must
guard its top level with ``if __name__ == "__main__":`` (the ``articular indent`` CLI does).
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import sqlite3
import time
import traceback
from concurrent.futures import as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Mapping, Sequence

from articular._workers import single_threaded_children, worker_pool
from articular.errors import InputError
from articular.io.output import prepare_output_dir

__all__ = [
    "BatchResult",
    "SOBOL_BOUNDS",
    "SOBOL_KEYS",
    "curves_from_batch",
    "export_batch",
    "load_batch",
    "read_design_csv",
    "run_batch",
    "sobol_design",
    "write_design_csv",
]

#: Design columns, as TOML key paths of the spec.
SOBOL_KEYS = (
    "materials.femoral_cartilage.C10",
    "materials.femoral_cartilage.C20",
    "materials.tibial_cartilage.C10",
    "materials.tibial_cartilage.C20",
)

#: SPEC §5.3 uniform sampling bounds (MPa): mean ± 1 SD of the source study, per tissue group.
SOBOL_BOUNDS: dict[str, dict[str, tuple[float, float]]] = {
    "healthy": dict(zip(SOBOL_KEYS, ((0.6, 2.2), (0.0, 7.3), (1.2, 2.8), (1.8, 7.2)))),
    "oa": dict(zip(SOBOL_KEYS, ((0.4, 2.0), (0.3, 4.1), (0.3, 1.9), (1.8, 3.6)))),
}

DB_NAME = "batch.sqlite"
_DONE = ("done", "not_converged")
_CURVE_COLUMNS = ("indentation_mm", "force_N", "contact_radius_mm", "peak_pressure_MPa",
                  "von_mises_femoral_MPa", "von_mises_tibial_MPa")

# --------------------------------------------------------------------------------------------
# designs
# --------------------------------------------------------------------------------------------


#: Most rows one FE batch may have.
MAX_BATCH_ROWS = 65_536


def sobol_design(n: int = 64, group: Literal["healthy", "oa"] = "healthy", *, seed: int = 0) -> list[dict[str, Any]]:
    """Scrambled Sobol design of the four Yeoh constants within the SPEC §5.3 bounds.

    Parameters
    ----------
    n : int
        Number of samples; a power of 2 (Sobol points are balanced only in blocks of 2^m).
    group : {"healthy", "oa"}
        Tissue group whose bounds (:data:`SOBOL_BOUNDS`) are used.
    seed : int
        Seed of the scrambling: the same seed gives the same design.

    Returns
    -------
    list of dict
        ``n`` rows ``{"row": i, "materials.femoral_cartilage.C10": …, … C20, tibial C10, C20}``
        (MPa), ready for :func:`run_batch`.

    Raises
    ------
    InputError
        ``n`` not a power of 2, or an unknown group.
    """
    from scipy.stats import qmc

    g = str(group).strip().lower()
    if g not in SOBOL_BOUNDS:
        raise InputError(f"group must be 'healthy' or 'oa', got {group!r}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1 or n & (n - 1):
        lo = 1 << max(0, int(n).bit_length() - 1) if isinstance(n, int) and n > 0 else 1
        raise InputError(f"n must be a power of 2 (Sobol points are balanced only in blocks of 2^m), "
                         f"got {n!r}; use {lo} or {2 * lo}")
    if n > MAX_BATCH_ROWS:
        raise InputError(f"--sobol {n}: {n:,} FE runs (≈ {2 * n / 3600:,.0f} core-hours at ≈ 2 s each) exceed the "
                         f"limit of {MAX_BATCH_ROWS:,} rows per batch; use a smaller n or several seeds")
    bounds = SOBOL_BOUNDS[g]
    lo_b = [bounds[k][0] for k in SOBOL_KEYS]
    hi_b = [bounds[k][1] for k in SOBOL_KEYS]
    u = qmc.Sobol(d=len(SOBOL_KEYS), scramble=True, seed=seed).random_base2(m=n.bit_length() - 1)
    x = qmc.scale(u, lo_b, hi_b)
    return [{"row": i, **{k: float(v) for k, v in zip(SOBOL_KEYS, x[i])}} for i in range(n)]


def write_design_csv(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Write design rows as CSV: a ``row`` column, then one column per TOML key path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ids = _row_ids(rows)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k != "row" and k not in keys]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["row", *keys])
        for i, r in zip(ids, rows):
            w.writerow([i, *[_cell(r.get(k, "")) for k in keys]])
    return path


def _cell(v: Any) -> Any:
    return repr(float(v)) if isinstance(v, float) else v


def _parse_cell(text: str) -> Any:
    t = text.strip()
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    return t


def read_design_csv(path: str | Path) -> list[dict[str, Any]]:
    """Read a design CSV: columns are TOML key paths (e.g. ``materials.femoral_cartilage.C10``).

    An optional ``row`` column gives integer row ids; numbers are parsed as int or float, other
    cells are kept as strings (e.g. a ``law``); empty cells are left out of the row.
    """
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            if not reader.fieldnames:
                raise InputError(f"{path}: empty design file (expected a header of TOML key paths)")
            dup = sorted({c for c in reader.fieldnames if reader.fieldnames.count(c) > 1})
            if dup:
                raise InputError(f"{path}: column(s) {dup} appear more than once in the header; keep one of each")
            rows = []
            for line, rec in enumerate(reader, start=2):
                row: dict[str, Any] = {}
                for k, v in rec.items():
                    if k is None:
                        raise InputError(f"{path}:{line}: more cells than header columns")
                    if v is None or v.strip() == "":
                        continue
                    row[k.strip()] = _parse_cell(v)
                if "row" in row and not isinstance(row["row"], int):
                    raise InputError(f"{path}:{line}: column 'row' must be an integer id, got {row['row']!r}")
                rows.append(row)
    except FileNotFoundError:
        raise InputError(f"{path}: design file not found") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text CSV file ({exc})") from None
    if not rows:
        raise InputError(f"{path}: the design has no rows")
    return rows


def _row_ids(rows: Sequence[Mapping[str, Any]]) -> list[int]:
    ids = []
    for i, r in enumerate(rows):
        rid = r.get("row", i)
        if isinstance(rid, bool) or not isinstance(rid, int):
            raise InputError(f"design row {i}: 'row' must be an integer id, got {rid!r}")
        ids.append(int(rid))
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise InputError(f"design: duplicate row ids {dup}")
    return ids


# --------------------------------------------------------------------------------------------
# the worker (runs in a child process)
# --------------------------------------------------------------------------------------------


def _solve(spec):
    """Run one spec (a module attribute so that tests can replace it in forked workers)."""
    from articular.fe.spec import run_spec

    return run_spec(spec)


def _run_row(raw: dict, source: str, row: int, overrides: dict) -> dict[str, Any]:
    """Solve one design row; never raises (an exception becomes a ``failed`` record)."""
    t0 = time.perf_counter()
    try:
        from articular.fe.spec import apply_overrides, result_json, spec_from_dict

        spec = spec_from_dict(apply_overrides(raw, overrides), source=source)
        curve = _solve(spec)
        res = result_json(curve)
        return {"row": row, "status": "done" if curve.converged else "not_converged",
                "message": curve.message, "curve": res, "wall_s": time.perf_counter() - t0}
    except BaseException as exc:  # noqa: BLE001 - a row must never take the batch down
        if isinstance(exc, KeyboardInterrupt):
            raise
        tb = traceback.format_exc(limit=6)
        return {"row": row, "status": "failed", "message": f"{type(exc).__name__}: {exc}",
                "traceback": tb, "curve": None, "wall_s": time.perf_counter() - t0}


# --------------------------------------------------------------------------------------------
# database
# --------------------------------------------------------------------------------------------

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    row INTEGER PRIMARY KEY,
    params TEXT NOT NULL,
    status TEXT NOT NULL,
    message TEXT,
    engine TEXT,
    elements INTEGER,
    indentation_mm TEXT,
    force_N TEXT,
    contact_radius_mm TEXT,
    peak_pressure_MPa TEXT,
    von_mises_femoral_MPa TEXT,
    von_mises_tibial_MPa TEXT,
    wall_s REAL,
    finished_at TEXT
);
"""


def _connect(db: Path) -> sqlite3.Connection:
    con = sqlite3.connect(db, timeout=60)
    con.executescript(_SCHEMA)
    return con


def _canon(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, default=str)


def _store(con: sqlite3.Connection, rec: dict[str, Any], params: dict[str, Any]) -> None:
    c = rec.get("curve") or {}
    vm = c.get("von_mises_peak_MPa") or {}

    def arr(x):
        return None if x is None else json.dumps(x)

    con.execute(
        "INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
        (
            int(rec["row"]), _canon(params), rec["status"], rec.get("message", ""),
            c.get("engine"), c.get("elements"),
            arr(c.get("indentation_mm")), arr(c.get("force_N")), arr(c.get("contact_radius_mm")),
            arr(c.get("peak_pressure_MPa")), arr(vm.get("sphere_cartilage")), arr(vm.get("plane_cartilage")),
            float(rec.get("wall_s", float("nan"))), _dt.datetime.now().isoformat(timespec="seconds"),
        ),
    )
    con.commit()


def load_batch(path: str | Path) -> list[dict[str, Any]]:
    """Every stored row of a batch (``out_dir`` or the ``.sqlite`` file), ordered by row id.

    Each dict has ``row``, ``params`` (dict), ``status``, ``message``, ``engine``, ``elements``,
    ``wall_s``, ``finished_at`` and the curve columns as lists (empty for failed rows).
    """
    path = Path(path)
    db = path / DB_NAME if path.is_dir() else path
    if not db.is_file():
        raise InputError(f"{db}: no batch database here")
    con = sqlite3.connect(db)
    try:
        con.row_factory = sqlite3.Row
        out = []
        for r in con.execute("SELECT * FROM runs ORDER BY row"):
            d = dict(r)
            d["params"] = json.loads(d["params"])
            for k in _CURVE_COLUMNS:
                d[k] = [math.nan if v is None else v for v in json.loads(d[k])] if d[k] else []
            out.append(d)
        return out
    finally:
        con.close()


def curves_from_batch(path: str | Path, *, statuses: Sequence[str] = _DONE) -> list[tuple[str, Any]]:
    """``(label, IndentationCurve)`` per stored row with a curve, for the figures."""
    import numpy as np

    from articular.fe.problem import IndentationCurve

    out = []
    for r in load_batch(path):
        if r["status"] not in statuses or not r["force_N"]:
            continue
        vm = {}
        if r["von_mises_femoral_MPa"]:
            vm["sphere_cartilage"] = np.asarray(r["von_mises_femoral_MPa"], float)
        if r["von_mises_tibial_MPa"]:
            vm["plane_cartilage"] = np.asarray(r["von_mises_tibial_MPa"], float)
        out.append((f"row {r['row']}", IndentationCurve(
            indentation_mm=np.asarray(r["indentation_mm"], float), force_N=np.asarray(r["force_N"], float),
            contact_radius_mm=np.asarray(r["contact_radius_mm"], float),
            peak_pressure_MPa=np.asarray(r["peak_pressure_MPa"], float), engine=r["engine"] or "",
            elements=int(r["elements"] or 0), wall_s=float(r["wall_s"]), converged=r["status"] == "done",
            message=r["message"] or "", von_mises_peak_MPa=vm)))
    return out


def export_batch(out_dir: str | Path) -> dict[str, Path]:
    """Write ``curves.csv`` (long: row × step) and ``summary.csv`` (per row) from the database."""
    out_dir = Path(out_dir)
    rows = load_batch(out_dir)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r["params"] if k not in keys]

    def fmt(v):
        if isinstance(v, float):
            return "" if not math.isfinite(v) else f"{v:.8g}"
        return "" if v is None else v

    curves = out_dir / "curves.csv"
    with curves.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["row", "status", *keys, "step", *_CURVE_COLUMNS])
        for r in rows:
            n = len(r["indentation_mm"])
            for s in range(n):
                w.writerow([r["row"], r["status"], *[fmt(r["params"].get(k)) for k in keys], s + 1,
                            *[fmt(r[c][s]) if s < len(r[c]) else "" for c in _CURVE_COLUMNS]])
    summary = out_dir / "summary.csv"
    with summary.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["row", "status", *keys, "depth_reached_mm", "final_force_N", "max_force_N", "engine",
                    "elements", "wall_s", "message"])
        for r in rows:
            f = r["force_N"]
            w.writerow([r["row"], r["status"], *[fmt(r["params"].get(k)) for k in keys],
                        fmt(r["indentation_mm"][-1]) if f else "", fmt(f[-1]) if f else "",
                        fmt(max(f)) if f else "", r["engine"] or "", r["elements"] or "", fmt(r["wall_s"]),
                        r["message"]])
    return {"curves_csv": curves, "summary_csv": summary}


# --------------------------------------------------------------------------------------------
# the runner
# --------------------------------------------------------------------------------------------


@dataclass
class BatchResult:
    """What :func:`run_batch` did.

    Attributes
    ----------
    out_dir, database : Path
    computed : list of int
        Row ids solved by this call (any status).
    skipped : list of int
        Row ids already stored as done / not converged.
    failed : list of int
        Row ids of this call that failed (exception or crashed worker).
    not_converged : list of int
        Row ids of this call whose solve stopped early.
    files : dict of str to Path
        ``curves_csv``, ``summary_csv``.
    wall_s : float
    """

    out_dir: Path
    database: Path
    computed: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    not_converged: list[int] = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"out_dir": str(self.out_dir), "database": str(self.database), "computed": self.computed,
                "skipped": self.skipped, "failed": self.failed, "not_converged": self.not_converged,
                "files": {k: str(v) for k, v in self.files.items()}, "wall_s": self.wall_s}


def _run_on_dask(client: Any, base_spec, todo: list[int], params: dict[int, dict], record) -> None:
    """Solve the rows ``todo`` on a dask cluster, handing each finished record to ``record``."""
    from distributed import as_completed as dask_completed

    futures = client.map(_run_row, [base_spec.raw] * len(todo), [base_spec.source] * len(todo), todo,
                         [params[i] for i in todo], pure=False)
    index = {f.key: i for f, i in zip(futures, todo)}
    for fut in dask_completed(futures):
        try:
            rec = fut.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker: the row is failed, rerun to retry
            rec = {"row": index[fut.key], "status": "failed", "message": f"{type(exc).__name__}: {exc}",
                   "curve": None, "wall_s": float("nan")}
        record(rec)


def run_batch(
    base_spec,
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | Path,
    workers: int | None = None,
    *,
    check_rows: bool = True,
    retry_failed: bool = True,
    progress: Callable[[dict[str, Any]], None] | None = None,
    mp_context: str = "spawn",
    client: Any = None,
) -> BatchResult:
    """Solve ``base_spec`` once per design row, in parallel, into a resumable SQLite file.

    Parameters
    ----------
    base_spec : IndentationSpec or path
        The study every row starts from (a TOML path is loaded).
    rows : sequence of mapping
        Overrides per row: TOML key path → value, plus an optional integer ``"row"`` id
        (default: the position in ``rows``).
    out_dir : path
        Folder of ``batch.sqlite``, ``curves.csv`` and ``summary.csv`` (created).
    workers : int, optional
        Worker processes (default ``os.cpu_count()``); never more than the rows to run.
    check_rows : bool
        Validate every row before solving anything and raise one InputError listing the bad
        rows (default). False stores invalid rows as ``failed`` instead.
    retry_failed : bool
        Run rows stored as ``failed`` again (default).
    progress : callable, optional
        Called in the parent with each finished record (``row``, ``status``, ``message``,
        ``wall_s``, ``curve``).
    mp_context : str
        ``multiprocessing`` start method of the workers (default ``"spawn"``: fresh
        interpreters, safe with threaded BLAS).
    client : distributed.Client, optional
        Run the rows on this dask cluster instead of local processes; the database, resume
        rules and records are the same. A row whose worker is lost is stored as ``failed``
        (rerun to retry).

    Returns
    -------
    BatchResult

    Raises
    ------
    InputError
        Bad rows (with ``check_rows``), or ``out_dir`` holds a batch of another base spec or
        different parameters for a stored row id.
    """

    from articular.fe.spec import IndentationSpec, load_indentation_spec, spec_from_dict, apply_overrides

    t0 = time.perf_counter()
    if not isinstance(base_spec, IndentationSpec):
        base_spec = load_indentation_spec(base_spec)
    ids = _row_ids(rows)
    params = {i: {k: v for k, v in r.items() if k != "row"} for i, r in zip(ids, rows)}
    if check_rows:
        problems = []
        for i in ids:
            try:
                spec_from_dict(apply_overrides(base_spec.raw, params[i]), source=base_spec.source)
            except InputError as exc:
                lines = str(exc).splitlines()
                body = lines[1:] if len(lines) > 1 and lines[0].endswith(":") else lines
                problems += [f"row {i}: {line}" for line in body]
        if problems:
            raise InputError("\n".join([f"design: {len(problems)} problem(s) in the rows:", *problems]))

    out_dir = prepare_output_dir(out_dir)
    db = out_dir / DB_NAME
    con = _connect(db)
    result = BatchResult(out_dir=out_dir, database=db)
    try:
        base_json = _canon(base_spec.raw)
        stored = con.execute("SELECT value FROM meta WHERE key = 'base_spec'").fetchone()
        if stored is None:
            con.execute("INSERT INTO meta VALUES ('base_spec', ?)", (base_json,))
            con.execute("INSERT OR REPLACE INTO meta VALUES ('source', ?)", (base_spec.source,))
            con.commit()
        elif stored[0] != base_json:
            raise InputError(f"{db}: this batch was started with a different base spec; use another --out "
                             "folder (or delete the database to start over)")
        done: dict[int, tuple[str, str]] = {
            r: (s, p) for r, s, p in con.execute("SELECT row, status, params FROM runs")
        }
        todo = []
        for i in ids:
            if i in done:
                status, p = done[i]
                if p != _canon(params[i]):
                    raise InputError(f"{db}: row {i} is stored with other parameters ({p}) than given "
                                     f"({_canon(params[i])}); use another --out folder for a new design")
                if status in _DONE or (status == "failed" and not retry_failed):
                    result.skipped.append(i)
                    continue
            todo.append(i)

        def record(rec: dict[str, Any]) -> None:
            _store(con, rec, params[rec["row"]])
            result.computed.append(rec["row"])
            if rec["status"] == "failed":
                result.failed.append(rec["row"])
            elif rec["status"] == "not_converged":
                result.not_converged.append(rec["row"])
            if progress is not None:
                progress(rec)

        if client is not None:
            _run_on_dask(client, base_spec, todo, params, record)
            todo = []
        n_workers = max(1, int(workers or os.cpu_count() or 1))
        pending = list(todo)
        isolate = False  # after a worker crash: one row per fresh process, to blame the right row
        with single_threaded_children():
            while pending:
                chunk = pending[:1] if isolate else list(pending)
                n = 1 if isolate else min(n_workers, len(chunk))
                broken: list[int] = []
                ex = worker_pool(n, start_method=mp_context)
                try:
                    futs = {ex.submit(_run_row, base_spec.raw, base_spec.source, i, params[i]): i for i in chunk}
                    for fut in as_completed(futs):
                        i = futs[fut]
                        try:
                            rec = fut.result()
                        except BrokenProcessPool:
                            broken.append(i)
                            continue
                        except Exception as exc:  # noqa: BLE001 - e.g. a result that does not unpickle
                            rec = {"row": i, "status": "failed", "message": f"{type(exc).__name__}: {exc}",
                                   "curve": None, "wall_s": float("nan")}
                        record(rec)
                        pending.remove(i)
                except BaseException:
                    # Ctrl-C (or an error in the parent): stop queued rows, keep what is stored.
                    ex.shutdown(wait=False, cancel_futures=True)
                    raise
                ex.shutdown(wait=True)
                if broken:
                    if isolate:
                        i = chunk[0]
                        record({"row": i, "status": "failed", "curve": None, "wall_s": float("nan"),
                                "message": "the worker process running this row died (killed, out of memory or "
                                           "a crash in native code)"})
                        pending.remove(i)
                    isolate = True
    finally:
        con.close()
    result.files = export_batch(out_dir)
    result.wall_s = time.perf_counter() - t0
    return result
