"""Tables and summaries: CSV with units in the column names, JSON with NaN as null.

Plain writers (numpy and the standard library), below every numerical layer so that a study
store or an FE spec can write its records without importing plotting or reports.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np


def json_ready(obj):
    """Convert numpy values and non-finite floats (→ None) for ``json.dump``."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: str | Path, data: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_ready(data), indent=2) + "\n")
    return path


def write_csv(path: str | Path, columns: dict[str, np.ndarray]) -> Path:
    """Write equal-length columns; put units in the names (``contact_area_mm2``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    cols = [np.asarray(columns[n]) for n in names]
    n = {len(c) for c in cols}
    if len(n) != 1:
        raise ValueError(f"write_csv: columns differ in length: { {k: len(c) for k, c in zip(names, cols)} }")
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*cols):
            w.writerow([_fmt(v) for v in row])
    return path


def write_records(path: str | Path, records, header=None) -> Path:
    """Write dict records as CSV, one line each; floats at full precision (``repr``), NaN empty.

    ``header`` (default: every key in first-seen order) fixes the columns; a record without a
    column gets an empty cell.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    records = list(records)
    header = list(dict.fromkeys(k for r in records for k in r)) if header is None else list(header)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in records:
            w.writerow([_full(r.get(h, "")) for h in header])
    return path


def _full(v):
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else repr(float(v))
    return v


def _fmt(v):
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else f"{float(v):.6g}"
    return v
