"""``articular biphasic``: a confined or unconfined creep / relaxation test of biphasic cartilage.

Reads a sample TOML (:mod:`articular.fe.biphasic_spec`), solves it (:mod:`articular.fe.biphasic`)
and writes ``history.csv`` (time_s, platen_displacement_mm, platen_force_N, fluid_load_support,
peak_pressure_MPa, and the closed form where one exists), ``result.json`` and ``biphasic.png``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from articular.io.output import check_output_dir, prepare_output_dir
from articular.io.provenance import provenance
from articular.io.tables import write_csv, write_json


def run_biphasic(path: str | Path, *, out_dir: str | Path | None = None,
                 command: str = "articular biphasic") -> tuple[object, dict]:
    """Solve the sample test of ``path``; returns the history and the summary (``result.json``).

    ``path`` is a biphasic sample TOML or an ``articular indent`` TOML with biphasic cartilage
    (SPEC §5.3's two layers; :func:`articular.fe.biphasic_spec.spec_from_indentation`).
    """
    from articular.fe.biphasic_spec import closed_form_reference, load_biphasic_spec, run_sample

    path = Path(path)
    out = check_output_dir(out_dir) if out_dir is not None else None
    spec = load_biphasic_spec(path)
    t0 = time.perf_counter()
    hist = run_sample(spec)
    wall = time.perf_counter() - t0
    if spec.is_sphere:
        return hist, _sphere_outputs(path, spec, hist, wall, out, command)
    ref = closed_form_reference(spec, hist.time_s)
    measured = hist.platen_displacement_mm if spec.mode == "creep" else hist.platen_force_N
    tau = spec.material.consolidation_time_s(spec.height_mm if spec.confined else spec.radius_mm)
    summary: dict = {
        "sample": str(path), "mode": spec.mode, "configuration": "confined" if spec.confined else "unconfined",
        "drained_faces": list(spec.drained), "aggregate_modulus_MPa": spec.material.aggregate_modulus_MPa,
        "solid": ("neo-Hookean, finite strain" if spec.material.solid == "neo_hookean" else "linear, small strain"),
        "gel_time_s": tau, "steps": int(hist.time_s.size - 1), "factorisations": hist.factorisations,
        "wall_s": wall,
        "final": {"platen_displacement_mm": float(hist.platen_displacement_mm[-1]),
                  "platen_force_N": float(hist.platen_force_N[-1]),
                  "fluid_load_support": float(hist.fluid_load_support[-1])},
        "peak": {"platen_force_N": float(hist.platen_force_N.max()),
                 "solid_von_mises_MPa": float(hist.peak_solid_von_mises_MPa.max()),
                 "fluid_pressure_MPa": float(hist.peak_pressure_MPa.max()),
                 "fluid_load_support": float(hist.fluid_load_support.max())},
        "warnings": list(hist.warnings), "notes": list(spec.notes), "converged": _trustworthy(hist.warnings),
    }
    if ref is not None:
        name, values = ref
        late = hist.time_s > 0.01 * tau
        scale = float(np.abs(values[-1])) or 1.0
        summary["closed_form"] = {"name": name,
                                  "max_difference_after_1pc_gel_time_percent": float(
                                      100 * np.max(np.abs(measured[late] - values[late])) / scale)}
    summary["provenance"] = provenance(command=command, inputs={"sample": path},
                                       parameters={"steps": summary["steps"]})
    if out is not None:
        prepare_output_dir(out)
        cols = {"time_s": hist.time_s, "platen_displacement_mm": hist.platen_displacement_mm,
                "platen_force_N": hist.platen_force_N, "fluid_load_support": hist.fluid_load_support,
                "peak_pressure_MPa": hist.peak_pressure_MPa, "peak_solid_von_mises_MPa": hist.peak_solid_von_mises_MPa}
        if ref is not None:
            cols["closed_form_" + ("platen_displacement_mm" if spec.mode == "creep" else "platen_force_N")] = ref[1]
        from articular.reports.fe_figures import biphasic_png

        files = {"history_csv": write_csv(out / "history.csv", cols),
                 "biphasic_png": biphasic_png(out / "biphasic.png", hist, ref, title=path.name, gel_time_s=tau)}
        summary["files"] = {k: str(v) for k, v in files.items()}
        summary["files"]["result_json"] = str(out / "result.json")
        write_json(out / "result.json", summary)
    return hist, summary


#: Warnings that make a run's results untrustworthy: the CLI exits 1 after writing them.
_FAILED = ("did not settle", "meaningless", "reaches the femoral layer's rim")


def _trustworthy(warnings) -> bool:
    return not any(key in w for w in warnings for key in _FAILED)


def _sphere_outputs(path: Path, spec, hist, wall: float, out: Path | None, command: str) -> dict:
    tau = spec.material.consolidation_time_s(max(float(hist.contact_radius_mm.max()), spec.height_mm))
    i_peak = int(np.argmax(hist.peak_contact_pressure_MPa))
    summary: dict = {
        "sample": str(path), "configuration": "sphere", "control": spec.control,
        "sphere_radius_mm": spec.sphere_radius_mm, "layer_radius_mm": spec.radius_mm,
        "layer_thickness_mm": spec.height_mm, "aggregate_modulus_MPa": spec.material.aggregate_modulus_MPa,
        "gel_time_over_contact_s": tau, "steps": int(hist.time_s.size - 1), "wall_s": wall,
        "newton_iterations_max": int(hist.newton_iterations.max()),
        "peak": {"force_N": float(hist.force_N.max()), "depth_mm": float(hist.depth_mm.max()),
                 "contact_pressure_MPa": float(hist.peak_contact_pressure_MPa[i_peak]),
                 "contact_pressure_time_s": float(hist.time_s[i_peak]),
                 "contact_radius_mm": float(hist.contact_radius_mm.max()),
                 "fluid_load_support": float(hist.fluid_load_support.max()),
                 "solid_von_mises_MPa": float(hist.peak_solid_von_mises_MPa.max()),
                 "solid_von_mises_location_mm": hist.peak_solid_von_mises_location_mm[
                     int(np.argmax(hist.peak_solid_von_mises_MPa))].tolist()},
        "final": {"force_N": float(hist.force_N[-1]), "depth_mm": float(hist.depth_mm[-1]),
                  "fluid_load_support": float(hist.fluid_load_support[-1])},
        "warnings": list(hist.warnings), "notes": list(spec.notes), "converged": _trustworthy(hist.warnings),
        "provenance": provenance(command=command, inputs={"sample": path},
                                 parameters={"steps": int(hist.time_s.size - 1)}),
    }
    if hist.two_layers:
        # SPEC §5.3's two layers: the depth is the bones' approach, and each layer has its own fluid
        i_vm = int(np.argmax(hist.femoral_peak_solid_von_mises_MPa))
        summary["configuration"] = "sphere_plane_two_layers"
        summary["femoral_layer_thickness_mm"] = spec.femoral_thickness_mm
        summary["femoral_rim_mm"] = spec.femoral_rim_mm
        summary["femoral_aggregate_modulus_MPa"] = spec.femoral_material.aggregate_modulus_MPa
        summary["depth_is"] = "the approach of the two rigid bones (mm)"
        summary["contact_interface"] = ("sealed where the layers touch (no fluid crosses it), free-draining "
                                        "elsewhere; see centre_fluid_pressure_MPa on both sides")
        summary["peak"]["femoral_fluid_load_support"] = float(hist.femoral_fluid_load_support.max())
        summary["peak"]["femoral_solid_von_mises_MPa"] = float(hist.femoral_peak_solid_von_mises_MPa[i_vm])
        summary["peak"]["femoral_solid_von_mises_location_mm"] = hist.femoral_peak_solid_von_mises_location_mm[
            i_vm].tolist()
        summary["final"]["femoral_fluid_load_support"] = float(hist.femoral_fluid_load_support[-1])
    if out is not None:
        prepare_output_dir(out)
        cols = {"time_s": hist.time_s, "depth_mm": hist.depth_mm, "force_N": hist.force_N,
                "contact_radius_mm": hist.contact_radius_mm, "peak_contact_pressure_MPa": hist.peak_contact_pressure_MPa,
                "centre_fluid_pressure_MPa": hist.centre_fluid_pressure_MPa,
                "fluid_load_support": hist.fluid_load_support, "newton_iterations": hist.newton_iterations,
                "peak_solid_von_mises_MPa": hist.peak_solid_von_mises_MPa}
        if hist.two_layers:  # the tibial layer's columns above, the femoral layer's here
            cols["femoral_centre_fluid_pressure_MPa"] = hist.femoral_centre_fluid_pressure_MPa
            cols["femoral_fluid_load_support"] = hist.femoral_fluid_load_support
            cols["femoral_peak_solid_von_mises_MPa"] = hist.femoral_peak_solid_von_mises_MPa
        from articular.reports.fe_figures import biphasic_contact_png

        files = {"history_csv": write_csv(out / "history.csv", cols),
                 "biphasic_png": biphasic_contact_png(out / "biphasic.png", hist, title=path.name)}
        summary["files"] = {k: str(v) for k, v in files.items()}
        summary["files"]["result_json"] = str(out / "result.json")
        write_json(out / "result.json", summary)
    return summary


__all__ = ["run_biphasic"]
