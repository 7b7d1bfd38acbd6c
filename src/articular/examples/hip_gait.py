"""The main job on built-in data: EF hip contact through a walking cycle.

A parametric hip (:func:`articular.geometry.hip.parametric_hip`) is loaded by the built-in
walking history (:mod:`articular.examples.hip_walking`); at every frame the femur is posed
by the hip-flexion angle and its head translations are solved force-controlled (the
COMAK-style secondary DOFs of SPEC §4). Results: time series CSV, JSON summary, VTP
surfaces at the peak frame, PNG pressure and thickness maps and curves.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np

from articular.contact.ef import ElasticFoundation, Layer
from articular.contact.equilibrium import EquilibriumResult, solve_motion
from articular._validate import as_count
from articular.contact.laws import Law, aggregate_modulus
from articular.errors import InputError
from articular.contact.metrics import surface_metrics
from articular.examples.hip_walking import walking_cycle
from articular.geometry.hip import parametric_hip
from articular.geometry.transforms import rotation_matrix


#: Most frames of the walking cycle (≈ 30 ms each: 5 min).
MAX_FRAMES = 10_000


def run_hip_gait(
    out_dir: str | Path,
    *,
    n_frames: int = 101,
    body_mass_kg: float = 75.0,
    modulus_MPa: float = 10.0,
    poisson: float = 0.45,
    law: Law = "log",
    n_rings: int = 50,
    figures: bool = True,
    series_every: int = 5,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Run the hip walking example and write its outputs to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Folder for the results (created).
    n_frames : int
        Frames over the cycle (101 = every 1 %).
    body_mass_kg : float, kg
    modulus_MPa, poisson : float
        Cartilage Young's modulus (MPa) and Poisson's ratio (both layers; SPEC §5.1 range
        E 5–15 MPa, ν 0.42–0.475).
    law : {"linear", "log"}
    n_rings : int
        Mesh density of the parametric hip (50 → 15,000 femoral and ≈11,000 acetabular faces).
    figures : bool
        Write PNG figures.
    series_every : int
        Write both surfaces' pressure at every n-th frame as VTP series with ParaView ``.pvd``
        collections (``acetabular_series.pvd``, ``femoral_series.pvd``; 0 = none).
    progress : callable(done, total), optional

    Returns
    -------
    dict
        Summary (also written as ``summary.json``); see the README for every key.
    """
    from articular.io.output import check_output_dir, prepare_output_dir
    from articular.io.provenance import provenance
    from articular.io.surfaces import write_vtp, write_vtp_series
    from articular.io.tables import write_csv, write_json

    as_count(n_frames, name="--frames", minimum=2, maximum=MAX_FRAMES, hint=" of frames over the cycle (≈ 30 ms each)")
    as_count(series_every, name="series_every", hint=" (0: no series)")
    aggregate_modulus(modulus_MPa, poisson)  # E and ν checked before anything is built
    if not (np.isfinite(body_mass_kg) and 1.0 <= body_mass_kg <= 1000.0):
        raise InputError(f"--body-mass: expected a body mass in kg (1–1000), got {body_mass_kg}")
    check_output_dir(out_dir)
    t0 = time.perf_counter()
    hip = parametric_hip(n_rings=n_rings)
    cycle = walking_cycle(n_frames, body_mass_kg=body_mass_kg)
    out = prepare_output_dir(out_dir)  # created once every input has been checked
    model = ElasticFoundation(
        hip.femoral,
        hip.acetabular,
        layer_a=Layer(hip.femoral_thickness_mm, modulus_MPa, poisson),
        layer_b=Layer(hip.acetabular_thickness_mm, modulus_MPa, poisson),
        law=law,
        layering="series",
    )
    poses = np.stack([rotation_matrix([0, 0, 1], np.radians(f), about_mm=hip.center_mm) for f in cycle["hip_flexion_deg"]])
    t_setup = time.perf_counter() - t0

    def on_frame(k: int, _r: EquilibriumResult) -> None:
        if progress is not None:
            progress(k + 1, n_frames)

    t1 = time.perf_counter()
    results = solve_motion(model, cycle["load_N"], poses_a=poses, on_frame=on_frame)
    t_solve = time.perf_counter() - t1

    bw = cycle["body_weight_N"]
    ma = [surface_metrics(r.state.a) for r in results]
    mb = [surface_metrics(r.state.b) for r in results]
    fb = np.array([m.force_N for m in mb])
    columns = {
        "frame": np.arange(n_frames),
        "percent_cycle": cycle["percent_cycle"],
        "time_s": cycle["time_s"],
        "hip_flexion_deg": cycle["hip_flexion_deg"],
        "load_x_N": cycle["load_N"][:, 0],
        "load_y_N": cycle["load_N"][:, 1],
        "load_z_N": cycle["load_N"][:, 2],
        "load_BW": cycle["load_BW"],
        "contact_force_N": np.linalg.norm(fb, axis=1),
        "contact_force_BW": np.linalg.norm(fb, axis=1) / bw,
    }
    for tag, ms in (("acetabular", mb), ("femoral", ma)):
        columns[f"{tag}_contact_area_mm2"] = np.array([m.contact_area_mm2 for m in ms])
        columns[f"{tag}_contact_area_percent"] = np.array([m.contact_area_percent for m in ms])
        columns[f"{tag}_mean_pressure_MPa"] = np.array([m.mean_pressure_MPa for m in ms])
        columns[f"{tag}_mean_pressure_arithmetic_MPa"] = np.array([m.mean_pressure_arithmetic_MPa for m in ms])
        columns[f"{tag}_peak_pressure_MPa"] = np.array([m.peak_pressure_MPa for m in ms])
        columns[f"{tag}_peak_pressure_2mm2_MPa"] = np.array([m.peak_pressure_2mm2_MPa for m in ms])
        for i, ax in enumerate("xyz"):
            columns[f"{tag}_cop_{ax}_mm"] = np.array([m.center_of_pressure_mm[i] for m in ms])
    for i, ax in enumerate("xyz"):
        columns[f"head_translation_{ax}_mm"] = np.array([r.pose_a[i, 3] - poses[k][i, 3] for k, r in enumerate(results)])
    columns["iterations"] = np.array([r.iterations for r in results])
    columns["residual_N"] = np.array([r.residual_N for r in results])
    files = {"timeseries_csv": write_csv(out / "hip_gait_timeseries.csv", columns)}

    k_peak = int(np.argmax(columns["acetabular_peak_pressure_MPa"]))
    k_jrf = int(np.argmax(cycle["load_BW"]))
    peak = results[k_peak]
    for tag, fr in (("acetabular", peak.state.b), ("femoral", peak.state.a)):
        files[f"{tag}_vtp"] = write_vtp(
            out / f"{tag}_peak_frame.vtp",
            fr.surface.transformed(fr.pose),
            {"pressure_MPa": fr.pressure_MPa, "depth_mm": fr.depth_mm, "thickness_mm": fr.thickness_mm},
        )
    if series_every > 0:
        ks = list(range(0, n_frames, series_every))
        t = cycle["time_s"][ks]
        files["acetabular_series_pvd"] = write_vtp_series(
            out, "acetabular_series", t, [results[k].state.b.surface.transformed(results[k].state.b.pose) for k in ks],
            [{"pressure_MPa": results[k].state.b.pressure_MPa} for k in ks])
        files["femoral_series_pvd"] = write_vtp_series(
            out, "femoral_series", t, [results[k].state.a.surface.transformed(results[k].state.a.pose) for k in ks],
            [{"pressure_MPa": results[k].state.a.pressure_MPa} for k in ks])
    if figures:
        files.update(_figures(out, hip, peak, columns, k_peak, mb[k_peak], ma[k_peak]))
    summary = {
        "example": "parametric hip, walking cycle (built-in load history after Bergmann et al. 2001)",
        "frames": n_frames,
        "faces": {"femoral": hip.femoral.n_faces, "acetabular": hip.acetabular.n_faces},
        "material": {"modulus_MPa": modulus_MPa, "poisson": poisson, "law": law, "layering": "series"},
        "body_weight_N": bw,
        "peak_load_BW": float(cycle["load_BW"][k_jrf]),
        "peak_load_percent_cycle": float(cycle["percent_cycle"][k_jrf]),
        "peak_pressure_MPa": float(columns["acetabular_peak_pressure_MPa"][k_peak]),
        "peak_pressure_percent_cycle": float(cycle["percent_cycle"][k_peak]),
        "peak_location_mm": mb[k_peak].peak_location_mm,
        "contact_area_at_peak_mm2": float(columns["acetabular_contact_area_mm2"][k_peak]),
        "contact_area_at_peak_percent": float(columns["acetabular_contact_area_percent"][k_peak]),
        "mean_pressure_at_peak_MPa": float(columns["acetabular_mean_pressure_MPa"][k_peak]),
        "max_residual_N": float(columns["residual_N"].max()),
        "mean_iterations": float(columns["iterations"].mean()),
        "wall_s": {"setup": t_setup, "solve": t_solve, "per_frame_ms": 1e3 * t_solve / n_frames, "total": time.perf_counter() - t0},
        "files": {k: str(v) for k, v in files.items()},
        "provenance": provenance(command="articular example", parameters={
            "frames": n_frames, "body_mass_kg": body_mass_kg, "modulus_MPa": modulus_MPa, "poisson": poisson,
            "law": law, "n_rings": n_rings, "series_every": series_every}),
    }
    write_json(out / "summary.json", summary)
    summary["files"]["summary_json"] = str(out / "summary.json")
    return summary


def _figures(out: Path, hip, peak: EquilibriumResult, columns: dict, k_peak: int, mb, ma) -> dict:
    from articular.geometry.hip import PELVIS_AXES
    from articular.reports.figures import curves_png, surface_maps_png

    pole = hip.acetabular.centroids.mean(axis=0)
    pole = pole / np.linalg.norm(pole)
    b, a = peak.state.b, peak.state.a
    fa_scene = a.surface.transformed(a.pose)
    pc = columns["percent_cycle"][k_peak]
    files = {}
    files["pressure_png"] = surface_maps_png(
        out / "pressure_peak_frame.png",
        [
            dict(surface=b.surface, values=b.pressure_MPa, view_dir=pole, label="pressure (MPa)", title="acetabular cartilage (view into the socket)", marker=mb.peak_location_mm, orientation=PELVIS_AXES),
            dict(surface=fa_scene, values=a.pressure_MPa, view_dir=-pole, label="pressure (MPa)", title="femoral head cartilage (view onto the dome)", marker=ma.peak_location_mm, orientation=PELVIS_AXES),
        ],
        title=f"Contact pressure at {pc:.0f} % of the walking cycle (peak frame)",
    )
    files["thickness_png"] = surface_maps_png(
        out / "thickness.png",
        [
            dict(surface=hip.acetabular, values=hip.acetabular_thickness_mm, view_dir=pole, label="thickness (mm)", title="acetabular cartilage", cmap="viridis", orientation=PELVIS_AXES),
            dict(surface=hip.femoral, values=hip.femoral_thickness_mm, view_dir=-pole, label="thickness (mm)", title="femoral head cartilage", cmap="viridis", orientation=PELVIS_AXES),
        ],
        title="Cartilage thickness",
    )
    x = columns["percent_cycle"]
    files["curves_png"] = curves_png(
        out / "curves_over_cycle.png",
        x,
        [
            dict(series={"applied load": columns["load_BW"], "contact force (acetabular map)": columns["contact_force_BW"]}, ylabel="force (BW)"),
            dict(series={"acetabular": columns["acetabular_contact_area_mm2"], "femoral": columns["femoral_contact_area_mm2"]}, ylabel="contact area (mm²)"),
            dict(series={"peak": columns["acetabular_peak_pressure_MPa"], "mean (F/A)": columns["acetabular_mean_pressure_MPa"], "mean (arithmetic)": columns["acetabular_mean_pressure_arithmetic_MPa"]}, ylabel="acetabular pressure (MPa)"),
        ],
        xlabel="walking cycle (%)",
        title="Hip contact over a walking cycle",
        mark_x=pc,
    )
    return files
