"""Layered sphere–plane indentation from a TOML study: one run, a mesh-convergence study, a batch.

The three verbs behind ``articular indent`` (SPEC §5.3). Each reads the study file, checks the
output folder first, solves with the chosen engine (own solver or CalculiX) and writes its
files; each returns the result object and a JSON-ready summary (with provenance).

* :func:`run_indentation` → ``curve.csv``, ``force_indentation.png``, ``von_mises.png``,
  ``result.json``;
* :func:`run_indentation_convergence` → ``convergence.json``, ``convergence.csv``,
  ``force_indentation.png``;
* :func:`run_indentation_batch` → ``batch.sqlite`` (resumable), ``curves.csv``,
  ``summary.csv``, ``summary.json``, ``ensemble.png`` (+ ``design.csv`` for a generated Sobol
  design).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np

from articular.errors import ArticularError, InputError
from articular.io.output import check_output_dir
from articular.io.provenance import provenance
from articular.io.tables import write_csv, write_json

log = logging.getLogger(__name__)

Engine = Literal["articular", "calculix"]


def indent_curve_columns(curve) -> dict[str, np.ndarray]:
    """The curve's table: depth (mm), force (N), contact radius (mm), peak pressure and von Mises (MPa)."""
    n = len(curve.indentation_mm)

    def vm(region: str) -> np.ndarray:
        v = curve.von_mises_peak_MPa.get(region)
        return np.asarray(v, float) if v is not None and len(v) == n else np.full(n, np.nan)

    return {
        "indentation_mm": curve.indentation_mm,
        "force_N": curve.force_N,
        "contact_radius_mm": curve.contact_radius_mm,
        "peak_pressure_MPa": curve.peak_pressure_MPa,
        "von_mises_femoral_MPa": vm("sphere_cartilage"),
        "von_mises_tibial_MPa": vm("plane_cartilage"),
    }


def _load(spec_path: str | Path, engine: Engine | None, out_dir: str | Path | None):
    from articular.fe.spec import load_indentation_spec

    if out_dir is not None:
        check_output_dir(out_dir)
    study = load_indentation_spec(spec_path)
    return study.with_engine(engine) if engine is not None else study


def _engines(engine: str) -> tuple[str, ...]:
    return ("calculix",) if engine == "calculix" else ()


def run_indentation(spec_path: str | Path, *, engine: Engine | None = None,
                    out_dir: str | Path | None = None) -> tuple[Any, dict[str, Any]]:
    """Solve one force–indentation curve; returns ``(curve, result)`` (``result.json``'s content)."""
    from articular.fe.spec import result_json, run_spec

    spec_path = Path(spec_path)
    study = _load(spec_path, engine, out_dir)
    curve = run_spec(study)
    result = result_json(curve)
    result["spec"] = str(spec_path)
    result["provenance"] = provenance(command="articular indent", inputs={"spec": spec_path},
                                      parameters={"engine": curve.engine}, engines=_engines(curve.engine))
    if out_dir is not None:
        from articular.reports.fe_figures import force_indentation_png, von_mises_png

        out = Path(out_dir)
        files = {
            "curve_csv": write_csv(out / "curve.csv", indent_curve_columns(curve)),
            "force_indentation_png": force_indentation_png([(f"{curve.engine}, {curve.elements} elements", curve)],
                                                           out / "force_indentation.png", title=spec_path.name),
        }
        try:
            files["von_mises_png"] = von_mises_png(curve.extra["mesh"], curve, out / "von_mises.png")
        except ArticularError as exc:
            result.setdefault("notes", []).append(f"von_mises.png not written: {exc}")
        result["files"] = {k: str(v) for k, v in files.items()}
        files["result_json"] = write_json(out / "result.json", result)
        result["files"]["result_json"] = str(files["result_json"])
    return curve, result


def run_indentation_convergence(
    spec_path: str | Path, *, engine: Engine | None = None, levels: int = 3, ratio: float = 2.0,
    out_dir: str | Path | None = None, progress: Callable[[Any], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Mesh-convergence study (Richardson extrapolation); returns ``(MeshConvergence, summary)``."""
    from articular.fe.convergence import mesh_convergence

    spec_path = Path(spec_path)
    study = _load(spec_path, engine, out_dir)
    conv = mesh_convergence(study, levels, ratio, progress=progress)
    summary = conv.to_dict()
    summary["provenance"] = provenance(command="articular indent --convergence", inputs={"spec": spec_path},
                                       parameters={"levels": levels, "ratio": ratio, "engine": study.engine},
                                       engines=_engines(study.engine))
    if out_dir is not None:
        from articular.reports.fe_figures import force_indentation_png

        out = Path(out_dir)
        files = {
            "convergence_json": write_json(out / "convergence.json", summary),
            "convergence_csv": write_csv(out / "convergence.csv", {
                "level": [lv.level for lv in conv.levels],
                "radial_size_mm": [lv.radial_size_mm for lv in conv.levels],
                "cartilage_elements": [lv.cartilage_elements for lv in conv.levels],
                "elements": [lv.elements for lv in conv.levels],
                "force_N": [lv.force_N for lv in conv.levels],
                "relative_error": conv.relative_error,
                "wall_s": [lv.wall_s for lv in conv.levels],
            }),
            "force_indentation_png": force_indentation_png(
                [(f"level {lv.level}: {lv.elements} el.", c) for lv, c in zip(conv.levels, conv.curves)],
                out / "force_indentation.png", title=f"mesh convergence of {spec_path.name}"),
        }
        summary["files"] = {k: str(v) for k, v in files.items()}
    return conv, summary


def run_indentation_batch(
    spec_path: str | Path, *, out_dir: str | Path, engine: Engine | None = None,
    design_csv: str | Path | None = None, sobol: int | None = None, group: str = "healthy", seed: int = 0,
    workers: int | None = None, progress: Callable[[dict], None] | None = None,
) -> tuple[Any, dict[str, Any], list[dict[str, Any]]]:
    """One run per design row, resumable; returns ``(BatchResult, summary, stored rows)``.

    Give ``design_csv`` (columns are TOML key paths) or ``sobol`` (an N-sample Sobol design of
    the four Yeoh constants within ``group``'s SPEC §5.3 bounds, written to ``design.csv``).
    """
    from articular.fe.batch import curves_from_batch, load_batch, read_design_csv, run_batch, sobol_design, write_design_csv
    from articular.reports.fe_figures import ensemble_png

    if (design_csv is None) == (sobol is None):
        raise InputError("a batch needs exactly one of a design CSV (--design) or a Sobol size (--sobol)")
    spec_path, out = Path(spec_path), Path(out_dir)
    study = _load(spec_path, engine, out_dir)
    if sobol is not None:
        rows = sobol_design(sobol, group, seed=seed)
        write_design_csv(rows, out / "design.csv")
    else:
        rows = read_design_csv(design_csv)
    res = run_batch(study, rows, out, workers=workers, progress=progress)
    labelled = curves_from_batch(out)
    files = dict(res.files)
    if labelled:
        files["ensemble_png"] = ensemble_png(labelled, out / "ensemble.png", title=f"{len(labelled)} runs of {spec_path.name}")
    if sobol is not None:
        files["design_csv"] = out / "design.csv"
    stored = load_batch(out)
    summary = res.to_dict()
    summary["files"] = {k: str(v) for k, v in files.items()}
    summary["rows"] = [
        {"row": r["row"], "status": r["status"], "params": r["params"],
         "final_force_N": r["force_N"][-1] if r["force_N"] else None, "wall_s": r["wall_s"], "message": r["message"]}
        for r in stored
    ]
    summary["provenance"] = provenance(
        command="articular indent (batch)", inputs={"spec": spec_path, "design": design_csv},
        parameters={"sobol": sobol, "group": group, "seed": seed, "engine": study.engine},
        engines=_engines(study.engine))
    write_json(out / "summary.json", summary)
    summary["files"]["summary_json"] = str(out / "summary.json")
    return res, summary, stored


__all__ = ["indent_curve_columns", "run_indentation", "run_indentation_batch", "run_indentation_convergence"]
