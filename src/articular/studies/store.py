"""Study results in SQLite (WAL): one row per design point, written as it is computed.

Tables
------
``study``
    One row: name, spec text, spec source, design hash, number of rows, creation time.
``rows``
    ``row_id`` (PRIMARY KEY, the design row index), ``label``, ``parameters`` (JSON),
    ``status`` (``pending`` / ``done`` / ``failed``), ``outputs`` (JSON), ``error``,
    ``wall_s``, ``worker``, ``started``, ``finished`` (ISO 8601 UTC).

Each result is one ``UPDATE`` in its own transaction, so a run killed at any moment keeps
every finished row and resumes with the rest; a row can never appear twice.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.io.output import prepare_output_dir
from articular.io.tables import write_records

_SCHEMA = """
CREATE TABLE IF NOT EXISTS study (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    name TEXT NOT NULL,
    spec_text TEXT NOT NULL,
    spec_source TEXT,
    design_hash TEXT NOT NULL,
    n_rows INTEGER NOT NULL,
    created TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS rows (
    row_id INTEGER PRIMARY KEY,
    label TEXT NOT NULL DEFAULT '',
    parameters TEXT NOT NULL,
    status TEXT NOT NULL DEFAULT 'pending' CHECK (status IN ('pending', 'done', 'failed')),
    outputs TEXT,
    error TEXT,
    wall_s REAL,
    worker TEXT,
    started TEXT,
    finished TEXT
);
CREATE INDEX IF NOT EXISTS rows_status ON rows (status);
"""


def now_iso() -> str:
    """Current UTC time, ISO 8601 with microseconds."""
    return datetime.now(UTC).isoformat(timespec="microseconds")


@dataclass
class RowResult:
    """What one evaluation produced (sent back from a worker)."""

    row_id: int
    status: str
    outputs: dict[str, float] = field(default_factory=dict)
    error: str | None = None
    wall_s: float = 0.0
    worker: str = ""
    started: str = ""
    finished: str = ""


class StudyStore:
    """A study's SQLite file.

    Parameters
    ----------
    path
        The ``.sqlite`` file (created with its folder if absent).
    readonly
        Open an existing file for reading only.
    """

    def __init__(self, path: str | Path, *, readonly: bool = False):
        self.path = Path(path)
        if readonly:
            if not self.path.is_file():
                raise InputError(f"{self.path}: no study store here; run `articular study run` first")
            self._db = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=30)
        else:
            if self.path.is_dir():
                raise InputError(f"{self.path}: is a folder; the study store is a file (study.sqlite)")
            prepare_output_dir(self.path.parent, what="study store folder")
            self._db = sqlite3.connect(self.path, timeout=30, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: safe against process kill
            self._db.executescript(_SCHEMA)
        if readonly and not self._has_study():
            raise InputError(f"{self.path}: not a study store (no study table)")

    # -- life cycle ---------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def __enter__(self) -> StudyStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _has_study(self) -> bool:
        try:
            return self._db.execute("SELECT COUNT(*) FROM study").fetchone()[0] == 1
        except sqlite3.DatabaseError:
            return False

    def initialise(self, *, name: str, spec_text: str, spec_source: str, design_hash: str,
                   labels: Sequence[str], parameters: Sequence[dict[str, Any]], restart: bool = False) -> int:
        """Create the study, or check that a stored one has the same design.

        Returns
        -------
        int
            Rows already finished (done or failed) that this run will not recompute.

        Raises
        ------
        InputError
            The stored design hash differs (the study file changed) and ``restart`` is false.
        """
        if self._has_study():
            stored = self.design_hash
            if stored == design_hash and not restart:
                c = self.counts()
                return c["done"] + c["failed"]
            if not restart:
                c = self.counts()
                raise InputError(
                    f"{self.path}: the study file changed since this store was made (design hash "
                    f"{stored[:12]} stored, {design_hash[:12]} now; {c['done']} rows done). "
                    "Run again with --restart (restart=True) to discard the stored rows, or use another --out")
            with self._tx():
                self._db.execute("DELETE FROM rows")
                self._db.execute("DELETE FROM study")
        with self._tx():
            self._db.execute(
                "INSERT INTO study (id, name, spec_text, spec_source, design_hash, n_rows, created) "
                "VALUES (1, ?, ?, ?, ?, ?, ?)",
                (name, spec_text, spec_source, design_hash, len(parameters), now_iso()))
            self._db.executemany(
                "INSERT INTO rows (row_id, label, parameters) VALUES (?, ?, ?)",
                ((i, lab, json.dumps(p)) for i, (lab, p) in enumerate(zip(labels, parameters))))
        return 0

    class _Tx:
        def __init__(self, db: sqlite3.Connection):
            self.db = db

        def __enter__(self) -> None:
            self.db.execute("BEGIN IMMEDIATE")

        def __exit__(self, etype: object, *rest: object) -> None:
            self.db.execute("ROLLBACK" if etype else "COMMIT")

    def _tx(self) -> StudyStore._Tx:
        return StudyStore._Tx(self._db)

    # -- study metadata -----------------------------------------------------------------
    def _study(self, col: str) -> Any:
        return self._db.execute(f"SELECT {col} FROM study WHERE id = 1").fetchone()[0]

    @property
    def name(self) -> str:
        """Study name."""
        return self._study("name")

    @property
    def spec_text(self) -> str:
        """TOML text the study was made from."""
        return self._study("spec_text")

    @property
    def spec_source(self) -> str:
        """Path (or ``<string>``) of the study file."""
        return self._study("spec_source")

    @property
    def design_hash(self) -> str:
        """Hash of the design stored with the study."""
        return self._study("design_hash")

    # -- rows -----------------------------------------------------------------------------
    def pending(self, *, include_failed: bool = False) -> list[tuple[int, dict[str, Any]]]:
        """``(row_id, parameters)`` of rows still to compute, in row order."""
        where = "status != 'done'" if include_failed else "status = 'pending'"
        cur = self._db.execute(f"SELECT row_id, parameters FROM rows WHERE {where} ORDER BY row_id")
        return [(int(i), json.loads(p)) for i, p in cur]

    def record(self, result: RowResult) -> None:
        """Write one result in its own transaction."""
        self._db.execute(
            "UPDATE rows SET status = ?, outputs = ?, error = ?, wall_s = ?, worker = ?, started = ?, "
            "finished = ? WHERE row_id = ?",
            (result.status, json.dumps(result.outputs), result.error, result.wall_s, result.worker,
             result.started, result.finished, result.row_id))

    def record_many(self, results: Iterable[RowResult]) -> None:
        """Write results one transaction each (as :meth:`record`)."""
        for r in results:
            self.record(r)

    def counts(self) -> dict[str, int]:
        """Rows by status, plus ``total``."""
        c = {"pending": 0, "done": 0, "failed": 0}
        for status, n in self._db.execute("SELECT status, COUNT(*) FROM rows GROUP BY status"):
            c[status] = int(n)
        c["total"] = sum(c.values())
        return c

    def rows(self, status: str | None = None) -> list[dict[str, Any]]:
        """Every row as a plain dict (JSON decoded), in row order."""
        q = ("SELECT row_id, label, parameters, status, outputs, error, wall_s, worker, started, finished "
             "FROM rows")
        args: tuple = ()
        if status is not None:
            q += " WHERE status = ?"
            args = (status,)
        out = []
        for rid, label, params, st, outs, err, wall, worker, started, finished in self._db.execute(
                q + " ORDER BY row_id", args):
            out.append({"row_id": int(rid), "label": label, "parameters": json.loads(params), "status": st,
                        "outputs": json.loads(outs) if outs else {}, "error": err, "wall_s": wall,
                        "worker": worker, "started": started, "finished": finished})
        return out

    def output_names(self) -> list[str]:
        """Output names seen in finished rows (first-seen order)."""
        names: dict[str, None] = {}
        for (outs,) in self._db.execute("SELECT outputs FROM rows WHERE status = 'done' ORDER BY row_id"):
            names.update(dict.fromkeys(json.loads(outs)))
        return list(names)

    def parameter_names(self) -> list[str]:
        """Parameter names of the design (order of the first row)."""
        row = self._db.execute("SELECT parameters FROM rows ORDER BY row_id LIMIT 1").fetchone()
        return list(json.loads(row[0])) if row else []

    def records(self) -> list[dict[str, Any]]:
        """One flat dict per design point: row_id, label, status, parameters, outputs, error."""
        outs = self.output_names()
        recs = []
        for r in self.rows():
            rec: dict[str, Any] = {"row_id": r["row_id"], "label": r["label"], "status": r["status"]}
            rec.update(r["parameters"])
            rec.update({o: r["outputs"].get(o, math.nan) for o in outs})
            rec["error"] = r["error"] or ""
            recs.append(rec)
        return recs

    def arrays(self, outputs: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Columns as numpy arrays in row order: parameters, then outputs (NaN where not done).

        Numeric parameters are float arrays, others object arrays; ``row_id`` and ``status`` too.
        """
        rows = self.rows()
        outs = list(outputs) if outputs is not None else self.output_names()
        cols: dict[str, np.ndarray] = {"row_id": np.array([r["row_id"] for r in rows], dtype=int),
                                       "status": np.array([r["status"] for r in rows], dtype=object)}
        for n in self.parameter_names():
            vals = [r["parameters"][n] for r in rows]
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)
            cols[n] = np.array(vals, dtype=float if numeric else object)
        for o in outs:
            cols[o] = np.array([float(r["outputs"].get(o, math.nan)) if r["status"] == "done" else math.nan
                                for r in rows], dtype=float)
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write one line per design point: row_id, label, status, parameters, outputs, error."""
        header = ["row_id", "label", "status", *self.parameter_names(), *self.output_names(), "error"]
        return write_records(path, self.records(), header)
