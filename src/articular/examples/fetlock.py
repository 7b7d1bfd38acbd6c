"""``articular example fetlock``: the equine fetlock at walk, trot and canter, and its one-at-a-time study.

For each gait: the stance through ``n_frames`` instants (limb statics and both articulations'
EF contact at every one), the mid-stance outputs of issue 14 (net MCP torque, tendon and ligament
forces, the joint force per articulation, medial/lateral mean pressure, peak pressure, the EF's
peak von Mises estimate), MC3 pressure maps, and the one-at-a-time study of SPEC §8 run through
:func:`articular.studies.execute.run_study` (so it resumes from its store like every study).
Cartilage moduli are first calibrated (:func:`articular.pipelines.fetlock.calibrate_cartilage`).
"""

from __future__ import annotations

import csv
import json
import time
import warnings
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from articular._validate import as_count
from articular.errors import InputError
from articular.musculoskeletal.equine_forelimb import GAIT_NAME, read_stance_csv

#: Most stance frames per gait (each ≈ 0.1 s).
MAX_FRAMES = 2001


def run_fetlock_example(
    out_dir: str | Path,
    *,
    gaits: Sequence[str] = ("walk", "trot", "canter"),
    forelimb_file: str | Path | None = None,
    fetlock_file: str | Path | None = None,
    n_frames: int = 41,
    oat: bool = True,
    figures: bool = True,
    progress: Callable[[str, int, int], None] | None = None,
    stance_csv: Sequence[str | Path] = (),
    fe: bool = False,
    meshes: str | Path | None = None,
    mesh_units: str = "mm",
    scan_extension_deg: float = 35.0,
    mesh_thickness_mm: float | None = None,
) -> dict:
    """Run the fetlock example and write its outputs to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Folder for the results (created once every input is checked).
    gaits : sequence of str
        Gaits of the forelimb file to run.
    forelimb_file, fetlock_file : path, optional
        The limb's and the joint's data files (default: the packaged 500 kg horse).
    n_frames : int
        Instants over each stance (≥ 3; mid-stance is computed separately, exactly at 50 %).
    oat : bool
        Run the one-at-a-time study per gait.
    figures : bool
        Write the PNG figures.
    progress : callable(stage, done, total), optional
    stance_csv : sequence of paths
        Measured stances (CSV, :func:`~articular.musculoskeletal.equine_forelimb.read_stance_csv`),
        each run like a gait named after its file's stem, after the ``gaits``.
    meshes, mesh_units, scan_extension_deg, mesh_thickness_mm
        A user's joint in place of the parametric one
        (:func:`~articular.pipelines.fetlock.read_fetlock_meshes`: ``mc3``, ``p1``, ``sesamoids``
        surfaces in MC3's frame at the scan's MCP extension; thickness from ``<name>_bone`` files or
        uniform).
    fe : bool
        Also solve P1–MC3 and sesamoid–MC3 at every gait's mid-stance in the FE tier (CalculiX,
        ≈ 4–5 min each) and compare them with the EF, overall and medial/lateral (``fe_vs_ef.json``,
        per gait and articulation, written after each run; :mod:`articular.pipelines.fetlock_fe`;
        orthotropic cartilage runs with axes from the layer).

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
    from articular.io.output import check_output_dir, prepare_output_dir
    from articular.musculoskeletal.equine_forelimb import limb_forces
    from articular.pipelines.fetlock import read_fetlock_inputs, read_fetlock_meshes

    as_count(n_frames, name="--frames", minimum=3, maximum=MAX_FRAMES, hint=" of instants over each stance")
    check_output_dir(out_dir)
    inputs = read_fetlock_inputs(forelimb_file, fetlock_file)
    if meshes is not None:
        inputs = read_fetlock_meshes(inputs, meshes, units=mesh_units, scan_extension_deg=scan_extension_deg,
                                     thickness_mm=mesh_thickness_mm)
    gaits = list(gaits)
    missing = [g for g in gaits if g not in inputs.gaits]
    if (not gaits and not stance_csv) or missing:
        raise InputError(f"--gait: {'unknown gait(s) ' + ', '.join(missing) if missing else 'no gait given'}; "
                         f"the forelimb file ({inputs.files['forelimb']}) has {', '.join(inputs.gaits)}")
    measured = {}
    for path in stance_csv:
        name = Path(path).stem
        if not GAIT_NAME.fullmatch(name) or name in inputs.gaits:
            raise InputError(f"--stance {path}: its name {name!r} names the outputs; rename the file to letters, "
                             f"digits, '_' or '-', not one of the forelimb file's gaits ({', '.join(inputs.gaits)})")
        measured[name] = read_stance_csv(path) + (str(Path(path).resolve()),)
    gaits = gaits + list(measured)
    if not gaits:
        raise InputError("--gait / --stance: nothing to run")
    if len(set(gaits)) != len(gaits):
        raise InputError(f"--gait / --stance: {', '.join(gaits)} names a gait twice")
    # Every gait's mid-stance statics before anything is written: a flexor that would push, or a
    # posture out of range, names the file and the gait.
    for g in gaits:
        try:
            limb_forces(inputs.limb, _midstance(inputs, g, measured), require_tension=True)
        except InputError as exc:
            where = measured[g][2] if g in measured else f"{inputs.files['forelimb']} [gait.{g}]"
            raise InputError(f"{where} at mid-stance: {exc}") from None
    if fe:
        from articular.fe.calculix import ccx_executable

        ccx_executable()  # CalculiX present before anything is written
    out = prepare_output_dir(out_dir)
    with warnings.catch_warnings(record=True) as recorded:  # solver warnings go to summary.json too
        warnings.simplefilter("always")
        mesh_keys = ({"meshes_dir": str(Path(meshes).resolve()), "mesh_units": mesh_units,
                      "scan_extension_deg": scan_extension_deg, "mesh_thickness_mm": mesh_thickness_mm}
                     if meshes is not None else {})
        return _run(out, inputs, gaits, n_frames, oat, figures, progress, forelimb_file, fetlock_file, recorded,
                    measured, fe, mesh_keys)


#: The articulations solved in FE with ``fe=True``, and their labels.
FE_ARTICULATIONS = {"p1": "P1–MC3", "sesamoid": "sesamoid–MC3"}
#: Wall-clock limit of one FE run (s): those that converge take 4–7 min; the canter's P1–MC3 was still cutting
#: back after 13 min (docs/equine_fetlock.md), and a run stopped here is kept as a partial result with a hint.
FE_TIMEOUT_S = 900.0

#: Share of an articulation's force on its moving surface's rim faces above which the example warns
#: (a band one face wide; below it the contact only grazes the rim).
EDGE_WARNING_FRACTION = 0.02


def _turn(inputs, forces, instant) -> float:
    """The sesamoids' turn the contact used (degrees): the springs' balance, else the joint's rule."""
    from articular.pipelines.fetlock import sesamoid_turn_deg

    return sesamoid_turn_deg(forces, instant.extension_deg, inputs.dimensions)


def _midstance(inputs, gait: str, measured: dict):
    from articular.musculoskeletal.equine_forelimb import instant_at, stance_instants

    if gait in measured:
        return instant_at(measured[gait][0], measured[gait][1], 0.5)
    return stance_instants(inputs.gaits[gait], inputs.limb.body_mass_kg, [0.5])[0]


def _run(out: Path, inputs, gaits: list[str], n_frames: int, oat: bool, figures: bool, progress,
         forelimb_file, fetlock_file, recorded: list, measured: dict, fe: bool, mesh_keys: dict) -> dict:
    """The example's computations and files, once every input is checked and ``out`` exists."""
    from articular.io.provenance import provenance
    from articular.io.surfaces import write_vtp
    from articular.io.tables import write_json, write_records
    from articular.pipelines.fetlock import (
        OUTPUTS, calibrate_cached, joint_geometry, midstance_outputs, series_of, solve_instant, stance_series,
    )

    t0 = time.perf_counter()
    files: dict[str, Path] = {}
    cal = calibrate_cached(inputs)  # the one the study rows reuse
    cart = replace(inputs.cartilage, E1_MPa=cal["E1_MPa"], E2_MPa=cal["E2_MPa"])
    inputs = replace(inputs, cartilage=cart)
    mass = inputs.limb.body_mass_kg
    geo = joint_geometry(inputs, "subject")

    mid_rows, series, mid_forces, maps, notes = [], {}, {}, {}, []
    for g in gaits:
        inst = _midstance(inputs, g, measured)
        forces, contacts = solve_instant(inputs, inst)
        o = midstance_outputs(forces, contacts)
        speed = inputs.gaits[g].speed_m_per_s if g in inputs.gaits else float("nan")
        mid_rows.append({"gait": g, "source": measured[g][2] if g in measured else "forelimb file",
                         "speed_m_per_s": speed, "vertical_N": inst.vertical_N,
                         "extension_deg": inst.extension_deg, "dorsal_angle_deg": 180.0 - inst.extension_deg,
                         **o, **{f"{k.lower()}_tension_N": v for k, v in forces.tendon_N.items()},
                         "im_strain": forces.im_strain, "sesamoid_turn_deg": _turn(inputs, forces, inst),
                         "pip_residual_Nm": forces.pip_residual_Nmm / 1000.0,
                         "joint_force_per_kg": o["joint_force_N"] / mass})
        notes += [f"{g}: {w}" for w in forces.warnings]
        for name, label in (("p1", "P1's glenoid"), ("sesamoid", "the sesamoid facets")):
            m = contacts[name].metrics
            mid_rows[-1][f"{name}_edge_force_fraction"] = m["edge_force_fraction"]
            if m["edge_force_fraction"] >= EDGE_WARNING_FRACTION:
                notes.append(f"{g}: mid-stance contact reaches the edge of {label} ({100 * m['edge_force_fraction']:.0f} % "
                             "of the force on the rim faces): the peak pressure there is cut off by the surface's edge "
                             "and depends on where the edge sits (docs/equine_fetlock.md)")
        mid_forces[g] = forces
        p = contacts["p1"].state.b.pressure_MPa + contacts["sesamoid"].state.b.pressure_MPa
        c = geo.mc3.centroids
        psi = np.degrees(np.arctan2(c[:, 0], -c[:, 1]))
        maps[g] = (psi, c[:, 2], p)
        files[f"mc3_{g}_vtp"] = write_vtp(out / f"mc3_{g}_midstance.vtp", geo.mc3,
                                          {"pressure_MPa": p, "thickness_mm": geo.mc3_thickness_mm})
        for name, c_ in contacts.items():
            surf = c_.state.a.surface.transformed(c_.state.a.pose)
            files[f"{name}_{g}_vtp"] = write_vtp(out / f"{name}_{g}_midstance.vtp", surf,
                                                 {"pressure_MPa": c_.state.a.pressure_MPa,
                                                  "thickness_mm": c_.state.a.thickness_mm})
        report = (lambda d, n, g=g: progress(f"stance {g}", d, n)) if progress else None
        if g in measured:
            series[g] = series_of(inputs, measured[g][0], measured[g][1], progress=report)
        else:
            series[g] = stance_series(inputs, g, n_frames, progress=report)
        files[f"stance_{g}"] = write_records(out / f"stance_{g}.csv", series[g])
    files["midstance"] = write_records(out / "midstance.csv", mid_rows)

    oat_summary: dict[str, dict] = {}
    if oat:
        from articular.studies.execute import run_study
        from articular.studies.report import write_report
        from articular.studies.spec import parse_study

        template = resources.files("articular.examples").joinpath("data", "fetlock_oat.toml").read_text(encoding="utf-8")
        records = []
        for g in gaits:
            text = template.replace('gait = "trot"', f'gait = "{g}"').replace('name = "fetlock_oat"',
                                                                             f'name = "fetlock_oat_{g}"')
            extra = "".join(f'{k} = "{Path(v).resolve()}"\n' for k, v in
                            (("forelimb_file", forelimb_file), ("fetlock_file", fetlock_file),
                             ("stance_csv", measured[g][2] if g in measured else None)) if v is not None)
            extra += "".join(f"{k} = {json.dumps(v)}\n" for k, v in mesh_keys.items() if v is not None)
            if g in measured:
                text = text.replace(f'gait = "{g}"', 'gait = "trot"')  # unused: the stance CSV replaces it
            text = text.replace("[design]", extra + "\n[design]", 1)
            folder = out / f"oat_{g}"
            folder.mkdir(exist_ok=True)
            (folder / "fetlock_oat.toml").write_text(text, encoding="utf-8")
            spec = parse_study(text, source=str(folder / "fetlock_oat.toml"))
            s = run_study(spec, folder / "study.sqlite", workers=1, progress=False)
            rep = write_report(folder / "fetlock_oat.toml", folder, store=folder / "study.sqlite")
            oat_summary[g] = {"rows_done": s.rows_done, "rows_failed": s.rows_failed, "files": rep["files"]}
            with open(rep["files"]["oat_changes"], newline="", encoding="utf-8") as fh:
                for r in csv.DictReader(fh):
                    records.append({"gait": g, **r})
        files["oat_changes"] = write_records(out / "oat_changes_all_gaits.csv", records)
        flagged = [f"{r['gait']}: {r['perturbation']} → {r['output']} {float(r['change_percent']):+.0f} %"
                   for r in records if r["flagged"] == "True"]
    else:
        flagged = []

    if figures:
        from articular.reports.fetlock_figures import plot_limb, plot_pressure_maps, plot_stance

        arms = {k: inputs.limb.moment_arm_mm.get(k, {}).get("mcp", 0.0) for k in ("SDF", "DDF", "IM")}
        files["limb_figure"] = plot_limb(gaits, mid_forces, arms, out / "limb_midstance.png")
        files["pressure_figure"] = plot_pressure_maps(gaits, maps, out / "pressure_midstance.png")
        files["stance_figure"] = plot_stance(gaits, series, out / "stance_curves.png")

    fe_result = None
    if fe:
        from articular.pipelines.fetlock_fe import fetlock_fe_vs_ef

        fe_result = {}
        runs = [(g, art, label) for g in gaits for art, label in FE_ARTICULATIONS.items()]
        for k, (g, art, label) in enumerate(runs):
            if progress:
                progress(f"FE {label} ({g}, CalculiX)", k, len(runs))
            r = fetlock_fe_vs_ef(inputs, _midstance(inputs, g, measured), articulation=art, spacing_mm=2.0,
                                 layers=2, load_increments=8, timeout_s=FE_TIMEOUT_S)
            r.pop("quality", None)
            fe_result.setdefault(g, {})[art] = {"gait": g, **r}
            if not r["converged"]:
                notes.append(f"FE {label} ({g}) did not finish: {r['message']}")
            # each run kept as it ends: a later one that crashes or is stopped loses none before it
            files["fe_vs_ef"] = write_json(out / "fe_vs_ef.json", fe_result)
        if progress:
            progress(f"FE {runs[-1][2]} ({runs[-1][0]}, CalculiX)", len(runs), len(runs))
    failed_frames = {g: [round(r["stance_percent"], 1) for r in series[g] if r.get("error")] for g in gaits}
    for g, frames in failed_frames.items():
        if frames:
            first = next(r["error"] for r in series[g] if r.get("error"))
            notes.append(f"{g}: {len(frames)} stance frame(s) not solved (at {frames} % of stance; first: {first})")
    for g in gaits:
        neg = [round(r["stance_percent"], 1) for r in series[g]
               if "p1_peak_pressure_MPa" in r and (r["ssl_N"] < 0 or r["osl_N"] < 0)]  # loaded frames only
        if neg:
            notes.append(f"{g}: the pastern's residual (SSL or OSL) is negative at {len(neg)} stance frame(s) "
                            f"({neg[0]}…{neg[-1]} %): the assumed PIP moment arms cannot balance it with tension")
    failed_rows = {g: v["rows_failed"] for g, v in oat_summary.items() if v["rows_failed"]}
    for g, n in failed_rows.items():
        notes.append(f"{g}: {n} one-at-a-time row(s) failed (see oat_{g}/design_outputs.csv)")
    seen = set()
    for w in recorded:
        msg = f"{w.category.__name__}: {w.message}"
        if msg not in seen:
            seen.add(msg)
            notes.append(msg)
    wall = time.perf_counter() - t0
    summary = {
        "gaits": gaits,
        "body_mass_kg": mass,
        "calibration": cal,
        "cartilage": {"E1_MPa": cart.E1_MPa, "E2_MPa": cart.E2_MPa, "nu12": cart.nu12, "nu23": cart.nu23,
                      "law": cart.law, "confined_modulus_MPa": cart.confined()[0]},
        "ligament_model": inputs.limb.ligament_model,
        "midstance": {r["gait"]: {k: r[k] for k in ("vertical_N", "extension_deg", *OUTPUTS, "im_strain",
                                                    "sesamoid_turn_deg", "pip_residual_Nm")} for r in mid_rows},
        "oat": oat_summary,
        "flagged": flagged,
        "fe_vs_ef": ({g: {art: {k: r.get(k) for k in ("gait", "converged", "wall_s", "percent_difference", "fe", "ef",
                                                       "wedges", "material")} for art, r in by_art.items()}
                      for g, by_art in fe_result.items()} if fe_result else None),
        "warnings": notes,
        "faces": {"mc3": geo.mc3.n_faces, "p1": geo.p1.n_faces, "sesamoids": geo.sesamoids.n_faces},
        "wall_s": wall,
        "files": {k: str(v) for k, v in files.items()},
        "provenance": provenance(command="articular example fetlock", inputs=dict(inputs.files),
                                 parameters={"gaits": gaits, "n_frames": n_frames, "oat": oat}),
    }
    files["summary"] = write_json(out / "summary.json", summary)
    summary["files"]["summary"] = str(files["summary"])
    return summary


__all__ = ["run_fetlock_example"]
