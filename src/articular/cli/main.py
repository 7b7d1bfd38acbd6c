"""``articular`` command-line interface (typer). Each subcommand calls one library verb.

JSON keys of ``articular contact --json`` (all in the scene frame of the input files, mm):

* ``force_N`` — contact force on surface B (N, 3-vector), from B's own pressure map;
* ``contact_area_mm2``, ``contact_area_percent`` — area of B's faces with p > 0 (mm², % of B);
* ``peak_pressure_MPa``, ``peak_location_mm`` — largest face pressure on B and its face centroid;
* ``mean_pressure_MPa`` — area-weighted mean Σpa/Σa over B's contact (MPa);
* ``mean_pressure_arithmetic_MPa`` — plain mean over B's contacting faces (MPa, as OpenSim-JAM);
* ``center_of_pressure_mm`` — pressure·area-weighted centroid on B (mm);
* ``max_depth_mm`` — largest overlap depth (mm);
* ``surfaces`` — the same metrics for ``a`` and ``b`` separately (+ ``moment_Nmm`` about the origin);
* ``regions`` — per-region metrics of B when ``--region-plane`` is given;
* when solving (``--load-a``): ``pose`` (A's 4×4 pose, mm), ``translation_mm``, ``iterations``,
  ``residual_N``;
* ``files`` — paths written with ``--out``.
"""

from __future__ import annotations

import json
import logging
import math
import sys
from enum import Enum
from pathlib import Path
from typing import Any, Optional

import typer

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="articular: cartilage contact pressure from joint geometry and loads (mm, N, MPa).",
)


class UnitsOpt(str, Enum):
    mm = "mm"
    m = "m"


class LawOpt(str, Enum):
    linear = "linear"
    log = "log"


class LayersOpt(str, Enum):
    series = "series"
    lumped = "lumped"


def _vec3(text: Optional[str], name: str):
    if text is None:
        return None
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3:
        raise typer.BadParameter(f"{name}: expected three comma-separated numbers like 0,0,-1000, got {text!r}")
    if not all(math.isfinite(x) for x in v):
        raise typer.BadParameter(f"{name}: {text!r} holds a value that is not a finite number")
    return v


def _anatomical_or_vec3(text: Optional[str], name: str, frame):
    """``X,Y,Z`` or, with ``--frame``, also ``inferior=700[,anterior=50]`` → a vector (frame coordinates)."""
    if text is None:
        return None
    numeric = True
    try:
        [float(x) for x in text.split(",")]
    except ValueError:
        numeric = False
    if numeric:
        return _vec3(text, name)
    from articular.errors import InputError
    from articular.geometry.anatomical_frames import anatomical_vector

    if frame is None:
        if "=" not in text and not any(c.isalpha() for c in text):
            return _vec3(text, name)
        raise typer.BadParameter(f"{name} {text!r} names anatomical directions: give --frame knee_frames.json[:tibia] "
                                 "(written by articular knee-frames), or X,Y,Z in the files' coordinates")
    parts = {}
    for item in text.split(","):
        key, eq, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            raise typer.BadParameter(f"{name}: expected DIRECTION=VALUE[,DIRECTION=VALUE] like inferior=700, got "
                                     f"{item!r}") from None
        if not eq:
            raise typer.BadParameter(f"{name}: expected DIRECTION=VALUE like inferior=700, got {item!r}")
        if not math.isfinite(number):
            raise typer.BadParameter(f"{name}: {item.strip()!r} is not a finite number")
        key = key.strip().lower()
        if key in parts:
            raise typer.BadParameter(f"{name}: {key!r} is given twice; give each direction once")
        parts[key] = number
    try:
        return anatomical_vector(parts, frame.side).tolist()
    except InputError as exc:
        raise typer.BadParameter(f"{name}: {exc}") from None


def _free_axes(free: str, frame) -> tuple[bool, bool, bool]:
    """``--free``: letters of xyz, or (with ``--frame``) anatomical names like superior,anterior."""
    if not free.strip(", "):
        raise typer.BadParameter("--free: name at least one free axis (letters of xyz, or with --frame names such "
                                 "as superior)")
    if not set(free) - set("xyz"):
        return tuple(c in free for c in "xyz")  # type: ignore[return-value]
    if frame is None:
        raise typer.BadParameter(f"--free: use letters from 'xyz', got {free!r} (anatomical names such as "
                                 "superior,anterior need --frame knee_frames.json[:tibia])")
    from articular.errors import InputError
    from articular.geometry.anatomical_frames import anatomical_axes

    try:
        return anatomical_axes([n for n in free.split(",") if n.strip()], frame.side)
    except InputError as exc:
        raise typer.BadParameter(f"--free: {exc}; or letters from 'xyz' (the frame's x anterior, y superior, "
                                 "z right)") from None


def _print_json(summary: dict) -> None:
    """A command's summary as JSON on stdout (NaN as null, arrays as lists)."""
    from articular.io.tables import json_ready

    typer.echo(json.dumps(json_ready(summary), indent=2))


def _fail(exc: Exception) -> None:
    typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=2)


REPORT_HELP = ("Also write DIR/report.html: one self-contained page with the summary, figures, tables, 3-D view "
               "and provenance.")


def _require_out(html_report: bool, out: Optional[Path]) -> None:
    """``--report`` describes the ``--out`` folder: refuse it without one, before computing."""
    if html_report and out is None:
        raise typer.BadParameter("--report needs --out DIR (the report describes that folder)")


def _print_warnings(summary: dict) -> None:
    for w in summary.get("warnings", []):
        typer.secho(f"warning: {w}", fg=typer.colors.YELLOW, err=True)


def _html_report(out: Optional[Path], summary: Optional[dict] = None) -> Optional[Path]:
    """Write ``out/report.html`` (``--report``); its path goes into ``summary["files"]``."""
    from articular.errors import ArticularError
    from articular.reports.html import write_html_report

    _require_out(True, out)
    try:
        path = write_html_report(out)
    except ArticularError as exc:
        _fail(exc)
    if summary is not None:
        summary.setdefault("files", {})["report_html"] = str(path)
    typer.echo(f"report: {path}", err=True)
    return path


@app.callback()
def _main(verbose: bool = typer.Option(False, "--verbose", "-v", help="Log progress and conversions.")) -> None:
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s: %(message)s")


class ExampleName(str, Enum):
    hip = "hip"
    fetlock = "fetlock"
    finger = "finger"


@app.command()
def example(
    name: ExampleName = typer.Argument(ExampleName.hip, help="hip: a parametric hip through a walking cycle "
                                       "(the default); fetlock: the equine fetlock at walk, trot and canter with "
                                       "its one-at-a-time study (docs/equine_fetlock.md); finger: the index finger "
                                       "in a pinch grip with its tendon-scaling study (docs/index_finger.md)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for results and pictures "
                                       "(default results/hip_gait, results/fetlock or results/finger)."),
    frames: Optional[int] = typer.Option(None, help="Frames over the walking cycle (hip, default 101) or over each "
                                         "stance (fetlock, default 41)."),
    body_mass: Optional[float] = typer.Option(None, help="Body mass (kg; hip, default 75)."),
    modulus: Optional[float] = typer.Option(None, help="Cartilage Young's modulus (MPa; hip, default 10)."),
    poisson: Optional[float] = typer.Option(None, help="Cartilage Poisson's ratio (hip, default 0.45)."),
    law: Optional[LawOpt] = typer.Option(None, help="EF pressure law (hip, default log)."),
    gait: Optional[str] = typer.Option(None, "--gait", help="fetlock: gaits to run, comma-separated "
                                       "(default walk,trot,canter)."),
    forelimb: Optional[Path] = typer.Option(None, "--forelimb", help="fetlock: the limb's data file (TOML like "
                                            "articular/musculoskeletal/data/equine_forelimb.toml)."),
    fetlock: Optional[Path] = typer.Option(None, "--fetlock", help="fetlock: the joint's data file (TOML like "
                                           "articular/geometry/data/equine_fetlock.toml)."),
    stance: Optional[list[Path]] = typer.Option(None, "--stance", help="fetlock: a measured stance (CSV: time_s, "
                                                "vertical_N, longitudinal_N, cop_dorsal_mm, extension_deg[, "
                                                "pip_flexion_deg, cannon_tilt_deg, cde_N, lde_N]), run like a gait "
                                                "named after the file; repeatable."),
    meshes: Optional[Path] = typer.Option(None, "--meshes", help="fetlock: a folder with the joint's articular "
                                          "surfaces mc3, p1, sesamoids (STL/PLY/OBJ/VTP/VTK/OFF) in MC3's frame at the "
                                          "scan's posture, and optionally <name>_bone surfaces for thickness; finger: "
                                          "<joint>_head and <joint>_base surfaces (dip, pip, mcp) in the joint's "
                                          "proximal segment frame at the finger's posture, optionally <joint>_head_bone "
                                          "/ <joint>_base_bone (docs/index_finger.md)."),
    mesh_units: UnitsOpt = typer.Option(UnitsOpt.mm, "--mesh-units", help="fetlock, finger: length unit of the "
                                        "--meshes files."),
    scan_extension: Optional[float] = typer.Option(None, "--scan-extension", help="fetlock: MCP extension of the "
                                                   "scanned posture (degrees; default 35)."),
    mesh_thickness: Optional[float] = typer.Option(None, "--mesh-thickness", help="fetlock, finger: uniform "
                                                   "cartilage thickness (mm) of --meshes surfaces without a bone file."),
    fe: bool = typer.Option(False, "--fe", help="fetlock: also solve P1–MC3 and sesamoid–MC3 at each gait's "
                            "mid-stance in the FE tier (CalculiX, ≈ 4–5 min each: pick gaits with --gait) and compare "
                            "with the EF (fe_vs_ef.json); finger: the bone-model "
                            "study in the FE tier (every joint, rigid/homogeneous/cortical + cancellous bone, "
                            "CalculiX, bone_models.csv)."),
    oat: bool = typer.Option(True, "--oat/--no-oat", help="fetlock: run the one-at-a-time study per gait; "
                             "finger: the tendon-scaling study."),
    finger_file: Optional[Path] = typer.Option(None, "--finger", help="finger: the finger's data file (TOML like "
                                               "articular/musculoskeletal/data/index_finger.toml)."),
    joints_file: Optional[Path] = typer.Option(None, "--joints", help="finger: the joints' data file (TOML like "
                                               "articular/geometry/data/index_finger_joints.toml)."),
    forces_csv: Optional[Path] = typer.Option(None, "--forces", help="finger: tendon forces per subject (CSV: subject, "
                                              "FDP_N, FDS_N, LU_N, RI_N, UI_N and LE_N or EDC_N + EDI_N)."),
    free_mcp: bool = typer.Option(False, "--free-mcp", help="finger: also free the MCP (P1, P2 and P3 on their "
                                  "cartilage; ≈ 1 min, by load continuation)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    html_report: bool = typer.Option(False, "--report", help=REPORT_HELP),
) -> None:
    """Built-in examples: the parametric hip through a walking cycle (default), the equine fetlock, the index finger."""
    from rich.progress import Progress

    from articular.errors import ArticularError, InputError

    given = {"--body-mass": body_mass, "--modulus": modulus, "--poisson": poisson, "--law": law,
             "--report": html_report or None, "--gait": gait, "--forelimb": forelimb, "--fetlock": fetlock,
             "--frames": frames, "--finger": finger_file, "--joints": joints_file, "--no-oat": (not oat) or None,
             "--stance": stance or None, "--forces": forces_csv, "--fe": fe or None, "--meshes": meshes,
             "--scan-extension": scan_extension, "--mesh-thickness": mesh_thickness,
             "--mesh-units": None if mesh_units is UnitsOpt.mm else mesh_units, "--free-mcp": free_mcp or None}
    applies = {ExampleName.hip: {"--body-mass", "--modulus", "--poisson", "--law", "--report", "--frames"},
               ExampleName.fetlock: {"--gait", "--forelimb", "--fetlock", "--frames", "--no-oat", "--stance", "--fe",
                                     "--meshes", "--scan-extension", "--mesh-thickness", "--mesh-units"},
               ExampleName.finger: {"--finger", "--joints", "--no-oat", "--forces", "--fe", "--meshes", "--mesh-thickness",
                                    "--mesh-units", "--free-mcp"}}[name]
    ignored = [k for k, v in given.items() if v is not None and k not in applies]
    if ignored:
        _fail(InputError(f"{', '.join(ignored)}: not an option of the {name.value} example (its options: "
                         f"{', '.join(sorted(applies))})"))
    if name is ExampleName.fetlock:
        if gait is not None:
            gaits = [g.strip() for g in gait.split(",")]
            if not all(gaits):
                _fail(InputError(f"--gait {gait!r}: give gait names separated by commas, e.g. walk,trot"))
        else:
            gaits = [] if stance else None
        _example_fetlock(out or Path("results/fetlock"), 41 if frames is None else frames, gaits, forelimb, fetlock,
                         oat, as_json, stance or [], fe,
                         {"meshes": meshes, "mesh_units": mesh_units.value,
                          "scan_extension_deg": 35.0 if scan_extension is None else scan_extension,
                          "mesh_thickness_mm": mesh_thickness})
        return
    if name is ExampleName.finger:
        _example_finger(out or Path("results/finger"), finger_file, joints_file, oat, as_json, forces_csv, fe,
                        {"meshes": meshes, "mesh_units": mesh_units.value, "mesh_thickness_mm": mesh_thickness},
                        free_mcp=free_mcp)
        return
    from articular.examples.hip_gait import run_hip_gait

    out = out or Path("results/hip_gait")
    frames = 101 if frames is None else frames
    body_mass = 75.0 if body_mass is None else body_mass
    modulus = 10.0 if modulus is None else modulus
    poisson = 0.45 if poisson is None else poisson
    law = law or LawOpt.log
    try:
        with Progress(transient=True, disable=as_json) as bar:
            task = bar.add_task("solving frames", total=frames)
            summary = run_hip_gait(
                out, n_frames=frames, body_mass_kg=body_mass, modulus_MPa=modulus, poisson=poisson,
                law=law.value, progress=lambda done, total: bar.update(task, completed=done),
            )
    except ArticularError as exc:
        _fail(exc)
    if html_report:
        _html_report(out, summary)
    if as_json:
        _print_json(summary)
        return
    w = summary["wall_s"]
    typer.echo(
        f"hip walking cycle: {summary['frames']} frames solved in {w['solve']:.2f} s "
        f"({w['per_frame_ms']:.1f} ms/frame)\n"
        f"peak load {summary['peak_load_BW']:.2f} BW at {summary['peak_load_percent_cycle']:.0f} %; "
        f"peak pressure {summary['peak_pressure_MPa']:.2f} MPa at {summary['peak_pressure_percent_cycle']:.0f} %, "
        f"contact area there {summary['contact_area_at_peak_mm2']:.0f} mm²\n"
        f"results and pictures in {out}/"
    )


def _example_finger(out: Path, finger_file: Optional[Path], joints_file: Optional[Path], study: bool,
                    as_json: bool, forces_csv: Optional[Path], fe: bool = False,
                    mesh_options: Optional[dict] = None, free_mcp: bool = False) -> None:
    from rich.progress import Progress

    from articular.errors import ArticularError
    from articular.examples.finger import run_finger_example

    try:
        with Progress(transient=True, disable=as_json) as bar:
            task = None

            def progress(stage: str, done: int, total: int) -> None:
                nonlocal task
                if task is None:
                    task = bar.add_task(stage, total=total)
                bar.update(task, completed=done, description=stage)

            summary = run_finger_example(out, finger_file=finger_file, joints_file=joints_file, study=study,
                                         forces_csv=forces_csv, fe=fe, progress=progress,
                                         free_joints="mcp" if free_mcp else "pip", **(mesh_options or {}))
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        _print_json(summary)
        return
    n = summary["nominal"]
    lines = [f"index finger pinch: fingertip force {n['fingertip_force_N']:.1f} N "
             f"({n['tip_over_fdp']:.2f} × FDP, {n['tip_over_fds']:.2f} × FDS); cartilage G0 "
             f"{summary['cartilage']['G0_MPa']:.1f} MPa"]
    for j in ("dip", "pip", "mcp"):
        lines.append(f"  {j.upper()}: reaction {n[f'{j}_reaction_N']:.0f} N, contact {n[f'{j}_contact_area_mm2']:.1f} mm², "
                     f"mean {n[f'{j}_mean_pressure_MPa']:.1f} MPa, peak {n[f'{j}_peak_pressure_MPa']:.1f} MPa; "
                     f"passive moment needed {n[f'{j}_residual_flexion_Nmm']:.0f} N·mm")
    if summary["linearity"]:
        lines.append(f"tendon scaling 100 → 50 %: fingertip force departs from proportional by at most "
                     f"{summary['linearity']['max_deviation_from_proportional_percent']:.2f} %")
    dd = summary.get("deformable_dip", {})
    if all("fingertip_force_N" in dd.get(k, {}) for k in ("cartilage", "stiff_x100")):
        lines.append(f"P3 free on its DIP cartilage: fingertip force {dd['cartilage']['fingertip_force_N']:.1f} N "
                     f"({dd['cartilage']['difference_percent']:+.1f} % from the hinge statics; "
                     f"{dd['stiff_x100']['difference_percent']:+.1f} % with 100× stiffer cartilage)")
    for key, label in (("pip_free", "P2 and P3 free on the PIP and DIP"), ("mcp_free", "P1, P2 and P3 free (MCP too)")):
        dc = summary.get("deformable_chain", {}).get(key, {})
        c = dc.get("cartilage", {})
        if "fingertip_force_N" in c:
            stiff = dc.get("stiff_x100", {})
            lines.append(f"{label}: fingertip force {c['fingertip_force_N']:.1f} N ({c['difference_percent']:+.1f} % from "
                         "the hinge statics" + (f"; {stiff['difference_percent']:+.1f} % with 100× stiffer cartilage)"
                                                  if "difference_percent" in stiff else ")")
                         + "".join(f"; {w}" for w in c.get("warnings", [])))
        elif "error" in c:
            lines.append(f"{label}: {c['error']}")
    if summary["subjects"]:
        st = summary["subjects"]["stats"]
        lines.append(f"{summary['subjects']['count']} subjects: fingertip force {st['fingertip_force_N']['mean']:.1f} ± "
                     f"{st['fingertip_force_N']['sd']:.1f} N; mean pressure DIP {st['dip_mean_pressure_MPa']['mean']:.1f}, "
                     f"PIP {st['pip_mean_pressure_MPa']['mean']:.1f}, MCP {st['mcp_mean_pressure_MPa']['mean']:.1f} MPa "
                     "(subjects.csv)")
    bm = summary.get("bone_models")
    if isinstance(bm, dict):
        for j, by_bone in bm["change_from_rigid_percent"].items():
            parts = [f"{b.replace('_', ' + ')} area {c['contact_area_mm2']:+.0f} %, peak {c['peak_pressure_MPa']:+.0f} %"
                     for b, c in by_bone.items() if b != "rigid"]
            lines.append(f"FE bone models, {j.upper()} against rigid: " + "; ".join(parts))
        if bm["not_converged"]:
            lines.append(f"warning: FE did not converge for {', '.join(bm['not_converged'])} (bone_models.csv)")
        lines += [f"warning: {w}" for w in bm.get("warnings", [])]
        lines.append(f"FE time {bm['fe_wall_s'] / 60:.1f} min (bone_models.csv, bone_models.png, fe/*.vtu)")
    lines += [f"warning: {w}" for w in summary["warnings"]]
    lines.append(f"results and pictures in {out}/ ({summary['wall_s']:.1f} s)")
    typer.echo("\n".join(lines))


def _example_fetlock(out: Path, frames: int, gaits: Optional[list[str]], forelimb: Optional[Path],
                     fetlock: Optional[Path], oat: bool, as_json: bool, stance: list[Path], fe: bool,
                     mesh_options: dict) -> None:
    from rich.progress import Progress

    from articular.errors import ArticularError
    from articular.examples.fetlock import run_fetlock_example

    gaits = ["walk", "trot", "canter"] if gaits is None else gaits
    try:
        with Progress(transient=True, disable=as_json) as bar:
            tasks: dict[str, Any] = {}

            def progress(stage: str, done: int, total: int) -> None:
                if stage not in tasks:
                    tasks[stage] = bar.add_task(stage, total=total)
                bar.update(tasks[stage], completed=done)

            summary = run_fetlock_example(out, gaits=gaits, forelimb_file=forelimb, fetlock_file=fetlock,
                                          n_frames=frames, oat=oat, progress=progress, stance_csv=stance, fe=fe,
                                          **mesh_options)
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        _print_json(summary)
        return
    cal = summary["calibration"]
    lines = [f"equine fetlock ({summary['body_mass_kg']:.0f} kg): cartilage calibrated to E1 = E2 = "
             f"{cal['E1_MPa']:.1f} MPa ({cal['compression_mm']:.2f} mm under {cal['load_N'] / 1000:.1f} kN); suspensory "
             + ("apparatus as ten springs, the sesamoids free" if summary.get("ligament_model") == "springs"
                else "apparatus lumped")]
    for g, m in summary["midstance"].items():
        lines.append(f"  {g:7s} mid-stance: MCP moment {m['mcp_moment_Nm']:.0f} N·m, SDF {m['sdf_N'] / 1000:.1f} kN, "
                     f"DDF {m['ddf_N'] / 1000:.1f} kN, IM {m['im_N'] / 1000:.1f} kN; P1–MC3 {m['p1_force_N'] / 1000:.1f} kN "
                     f"(mean {m['p1_mean_pressure_medial_MPa']:.1f}/{m['p1_mean_pressure_lateral_MPa']:.1f} MPa "
                     f"medial/lateral), sesamoids {m['sesamoid_force_N'] / 1000:.1f} kN; peak {m['peak_pressure_MPa']:.1f} MPa"
                     + (f"; IM strain {100 * m['im_strain']:.1f} %, sesamoids turned {m['sesamoid_turn_deg']:.0f}°, "
                        f"pastern residual {m['pip_residual_Nm']:.0f} N·m" if summary.get("ligament_model") == "springs" else ""))
    if summary["flagged"]:
        lines.append("one-at-a-time changes above 20 %: " + "; ".join(summary["flagged"]))
    from articular.examples.fetlock import FE_ARTICULATIONS

    fe_cases = [(art, cmp) for by_art in (summary.get("fe_vs_ef") or {}).values() for art, cmp in by_art.items()]
    for art, cmp in fe_cases:
        if not cmp.get("converged"):
            continue
        d = cmp["percent_difference"]
        label = FE_ARTICULATIONS[art]
        lines.append(f"FE {label} ({cmp['gait']}, {sum(cmp['wedges'].values())} wedges, {cmp['wall_s']:.0f} s): peak "
                     f"{cmp['fe']['peak_pressure_2mm2_MPa']:.1f} MPa against EF {cmp['ef']['peak_pressure_2mm2_MPa']:.1f} "
                     f"({d['peak_pressure_2mm2_MPa']:.1f} %), area {cmp['fe']['contact_area_mm2']:.0f} against "
                     f"{cmp['ef']['contact_area_mm2']:.0f} mm² ({d['contact_area_mm2']:.1f} %), mean medial/lateral "
                     f"{cmp['fe']['mean_pressure_medial_MPa']:.1f}/{cmp['fe']['mean_pressure_lateral_MPa']:.1f} against "
                     f"{cmp['ef']['mean_pressure_medial_MPa']:.1f}/{cmp['ef']['mean_pressure_lateral_MPa']:.1f} MPa")
    for w in summary["warnings"]:
        lines.append(f"warning: {w}")
    lines.append(f"results and pictures in {out}/ ({summary['wall_s']:.1f} s)")
    typer.echo("\n".join(lines))


@app.command()
def contact(
    surface_a: Path = typer.Argument(..., help="Surface A (STL/PLY/OBJ/VTK/VTP); the body that moves or is loaded."),
    surface_b: Path = typer.Argument(..., help="Surface B (fixed)."),
    units: UnitsOpt = typer.Option(UnitsOpt.mm, help="Length unit of the input files (m: OpenSim geometry)."),
    rigid_a: bool = typer.Option(False, "--rigid-a", help="A is rigid (e.g. a metal implant); B carries the EF layer."),
    rigid_b: bool = typer.Option(False, "--rigid-b", help="B is rigid; A carries the EF layer."),
    thickness_a: Optional[float] = typer.Option(None, help="Uniform layer thickness of A (mm)."),
    thickness_b: Optional[float] = typer.Option(None, help="Uniform layer thickness of B (mm)."),
    bone_a: Optional[Path] = typer.Option(None, help="Bone (or subchondral) surface under A: per-face thickness."),
    bone_b: Optional[Path] = typer.Option(None, help="Bone (or subchondral) surface under B: per-face thickness."),
    modulus: float = typer.Option(10.0, help="Young's modulus of the layer(s) (MPa)."),
    poisson: float = typer.Option(0.45, help="Poisson's ratio of the layer(s)."),
    modulus_a: Optional[float] = typer.Option(None, help="Young's modulus of A's layer (MPa), overrides --modulus."),
    modulus_b: Optional[float] = typer.Option(None, help="Young's modulus of B's layer (MPa)."),
    poisson_a: Optional[float] = typer.Option(None, help="Poisson's ratio of A's layer."),
    poisson_b: Optional[float] = typer.Option(None, help="Poisson's ratio of B's layer."),
    law: LawOpt = typer.Option(LawOpt.linear, help="linear: p = K d/h; log: p = -K ln(1 - d/h)."),
    layers: LayersOpt = typer.Option(LayersOpt.series, help="Two deformable layers: in series or lumped."),
    translate_a: Optional[str] = typer.Option(None, help="X,Y,Z (mm): move A rigidly, then evaluate (no solve). "
                                              "With --frame also e.g. inferior=0.5."),
    load_a: Optional[str] = typer.Option(None, help="FX,FY,FZ (N): load on A; solve A's translation for equilibrium. "
                                         "With --frame also e.g. inferior=700,anterior=50."),
    free: str = typer.Option("xyz", help="Free translations of A when solving (any of x, y, z; with --frame also "
                             "names, e.g. superior or superior,anterior,medial)."),
    frame: Optional[str] = typer.Option(None, "--frame", help="FILE[:tibia|femur]: a knee_frames.json (articular "
                                        "knee-frames, same image): analyse in that bone's frame, x anterior, "
                                        "y superior, z right; default tibia."),
    max_proximity: Optional[float] = typer.Option(None, help="Largest accepted overlap depth (mm)."),
    max_normal_angle: float = typer.Option(90.0, help="Facing rule (degrees): a ray's hit counts where the opposing "
                                           "face is turned within this angle of its own; 45 keeps a knee's steep "
                                           "walls (eminence, meniscus horns) from pressing obliquely."),
    region_plane: Optional[str] = typer.Option(None, help="PX,PY,PZ,NX,NY,NZ: split B's metrics by this plane (mm; "
                                               "in the --frame's coordinates when one is given)."),
    orient: bool = typer.Option(True, help="Flip normals of open surfaces that face away from the other surface."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for VTP, CSV, JSON and PNG outputs."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
    html_report: bool = typer.Option(False, "--report", help=REPORT_HELP),
) -> None:
    """Analyse one contact between two surfaces: evaluate at a pose, or solve for a load."""
    from articular.pipelines.contact_analysis import analyse_contact
    from articular.errors import ArticularError

    if translate_a and load_a:
        raise typer.BadParameter("give either --translate-a (evaluate) or --load-a (solve), not both")
    _require_out(html_report, out)
    plane = None
    if region_plane is not None:
        try:
            vals = [float(x) for x in region_plane.split(",")]
            assert len(vals) == 6
        except (ValueError, AssertionError):
            raise typer.BadParameter(f"--region-plane: expected six numbers PX,PY,PZ,NX,NY,NZ, got {region_plane!r}")
        plane = (vals[:3], vals[3:])
    bone_frame = None
    if frame is not None:
        from articular.pipelines.knee_frames import read_knee_frame

        path, colon, bone = frame.rpartition(":")
        if not colon or "/" in bone or bone.endswith(".json"):
            path, bone = frame, "tibia"  # no bone given (a colon inside a folder name)
        elif bone not in ("tibia", "femur"):
            raise typer.BadParameter(f"--frame {frame!r}: the bone after the colon must be tibia or femur, got {bone!r}")
        try:
            bone_frame = read_knee_frame(path, bone)
        except ArticularError as exc:
            _fail(exc)
    if free != "xyz" and load_a is None:
        raise typer.BadParameter("--free: free axes belong to a solve for a load; give --load-a too (with "
                                 "--translate-a the pose is given, nothing is free)")
    free_mask = _free_axes(free, bone_frame)
    translate_vec = _anatomical_or_vec3(translate_a, "--translate-a", bone_frame)
    load_vec = _anatomical_or_vec3(load_a, "--load-a", bone_frame)
    try:
        report = analyse_contact(
            surface_a, surface_b, units=units.value, rigid_a=rigid_a, rigid_b=rigid_b,
            thickness_a_mm=thickness_a, thickness_b_mm=thickness_b, bone_a=bone_a, bone_b=bone_b,
            modulus_a_MPa=modulus_a if modulus_a is not None else modulus,
            modulus_b_MPa=modulus_b if modulus_b is not None else modulus,
            poisson_a=poisson_a if poisson_a is not None else poisson,
            poisson_b=poisson_b if poisson_b is not None else poisson,
            law=law.value, layering=layers.value,
            translate_a_mm=translate_vec, load_a_N=load_vec,
            free_translations=free_mask, max_proximity_mm=max_proximity, max_normal_angle_deg=max_normal_angle,
            region_plane=plane, orient=orient, frame=bone_frame, out_dir=out,
        )
    except ArticularError as exc:
        _fail(exc)
    from articular.io.tables import json_ready

    if html_report:
        _html_report(out, report)
    if as_json:
        typer.echo(json.dumps(json_ready(report), indent=2))
        return
    f = report["force_N"]
    if bone_frame is not None:
        typer.echo(f"in the {report['coordinates']['frame']}: {report['coordinates']['axes']}")
    typer.echo(
        f"force on B: ({f[0]:.1f}, {f[1]:.1f}, {f[2]:.1f}) N; contact area {report['contact_area_mm2']:.1f} mm² "
        f"({report['contact_area_percent']:.1f} %); peak pressure {report['peak_pressure_MPa']:.3f} MPa; "
        f"mean {report['mean_pressure_MPa']:.3f} MPa"
    )
    if "iterations" in report:
        typer.echo(f"equilibrium in {report['iterations']} evaluations, residual {report['residual_N']:.2e} N")
    _print_warnings(report)
    if report.get("files"):
        typer.echo(f"files in {out}/")


@app.command()
def segment(
    label_map: Path = typer.Argument(..., help="Label map (NRRD or NIfTI) with integer labels."),
    label: list[int] = typer.Option(..., "--label", "-l", help="Label value to extract (repeat for several)."),
    out: Path = typer.Option(Path("surfaces"), "--out", help="Folder for the surfaces (PLY, mm; indexed, so vertices split at pinch points stay split — STL would re-weld them)."),
    smoothing: int = typer.Option(10, help="Taubin smoothing iterations (0: raw marching cubes)."),
    target_faces: Optional[int] = typer.Option(None, help="Decimate each surface to about this many faces."),
    as_json: bool = typer.Option(False, "--json", help="Print what was written as JSON."),
) -> None:
    """Label map → closed surface per label, in physical millimetres (header affine)."""
    from articular.errors import ArticularError
    from articular.geometry.segmentation import check_extraction_options, check_labels, extract_label
    from articular.io.labelmap import read_label_map

    from articular.io.output import check_output_dir, prepare_output_dir

    rows = []
    try:
        check_output_dir(out)
        check_extraction_options(smoothing_iterations=smoothing, target_faces=target_faces)
        lm = read_label_map(label_map)
        check_labels(lm, label)
        prepare_output_dir(out)
        for lab in label:
            r = extract_label(lm, lab, smoothing_iterations=smoothing, target_faces=target_faces)
            path = out / f"label{lab}.ply"
            r.surface.to_trimesh().export(path)
            rows.append({"label": lab, "file": str(path), "faces": r.surface.n_faces,
                         "volume_mm3": r.volume_mm3, "voxel_volume_mm3": r.voxel_volume_mm3,
                         "volume_change_percent": 100 * r.volume_change})
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        typer.echo(f"label {r['label']}: {r['faces']} faces, {r['volume_mm3'] / 1000:.2f} cm³ "
                   f"({r['volume_change_percent']:+.2f} % vs voxels) → {r['file']}")


@app.command("knee-frames")
def knee_frames_cmd(
    label_map: Path = typer.Argument(..., help="Knee label map (NRRD, LPS; or NIfTI, RAS)."),
    side: str = typer.Option(..., "--side", help="right or left: which knee it is (the header does not say)."),
    femur: int = typer.Option(5, help="Femur label."),
    tibia: int = typer.Option(6, help="Tibia label."),
    tibial_cartilage: Optional[str] = typer.Option("2,3", help="The two tibial cartilage labels for the plateau "
                                                   "centres ('' to find them on the bone)."),
    fibula: int = typer.Option(8, help="Fibula label (decides which tibial compartment is lateral)."),
    femoral_cartilage: int = typer.Option(1, help="Femoral cartilage label: with --model and --out the cartilage "
                                          "surfaces (with thickness) are written in the model's frames too."),
    ligaments: Optional[Path] = typer.Option(None, "--ligaments", help="lenhart2015.osim (OpenSim-JAM): carry its "
                                             "knee ligaments onto this knee; writes ligaments.csv."),
    ligament_cartilage: Optional[Path] = typer.Option(None, "--ligament-cartilage", help="That model's tibial "
                                                      "cartilage STL (default: beside it)."),
    model: Optional[Path] = typer.Option(None, "--model", help="OpenSim model: also register the knee into its femur "
                                         "and tibia by its knee joint (needs articular[opensim])."),
    joint: Optional[str] = typer.Option(None, "--joint", help="The model's knee joint (default: knee_r/knee_l or the "
                                        "one *knee*_r/_l joint)."),
    coordinate: Optional[str] = typer.Option(None, "--coordinate", help="Its flexion coordinate (default: its one "
                                             "rotation, or the one named *flex* or *angle*)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for knee_frames.json and knee_frames.png (and "
                                       "knee_in_model.png and the bones in the model's frames, in m)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Anatomical frames of the femur and tibia found on the bones (no landmarks), and the knee's angles."""
    from articular.errors import ArticularError
    from articular.pipelines.knee_frames import knee_frames

    if side not in ("right", "left"):
        raise typer.BadParameter(f"--side: expected right or left, got {side!r}")
    try:
        labels = [int(x) for x in tibial_cartilage.split(",")] if tibial_cartilage else None
    except ValueError:
        raise typer.BadParameter(f"--tibial-cartilage: expected two labels like 2,3, got {tibial_cartilage!r}")
    if labels is not None and (len(labels) != 2 or labels[0] == labels[1]):
        raise typer.BadParameter(f"--tibial-cartilage: expected two different labels like 2,3, got {tibial_cartilage!r}")
    try:
        summary = knee_frames(label_map, side=side, femur=femur, tibia=tibia,
                              tibial_cartilage=tuple(labels) if labels else None, fibula=fibula,
                              femoral_cartilage=femoral_cartilage, ligaments=ligaments,
                              ligament_cartilage=ligament_cartilage, model=model,
                              joint=joint, coordinate=coordinate, out=out)
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        typer.echo(json.dumps(summary, indent=2, default=float))
        return
    for bone in ("femur", "tibia"):
        f = summary[bone]
        typer.echo(f"{bone}: origin {_fmt_vec(f['origin_mm'])} mm; x (anterior) {_fmt_vec(f['anterior'], '.3f')}, "
                   f"y (superior) {_fmt_vec(f['superior'], '.3f')}, z (right) {_fmt_vec(f['right'], '.3f')}")
    a = summary["knee_angles"]
    typer.echo(f"knee ({summary['side']}): flexion {a['flexion_deg']:.1f}°, adduction {a['adduction_deg']:.1f}°, "
               f"internal rotation {a['internal_rotation_deg']:.1f}° (Grood & Suntay)")
    if "ligaments" in summary:
        lg = summary["ligaments"]
        d = lg["attachment_to_bone_mm"]
        typer.echo(f"ligaments ({len(lg['families'])} families, scale {lg['scale']:.3f}): mapped ends lie "
                   f"{d['femoral_median']:.1f} mm (femoral, max {d['femoral_max']:.1f}) and {d['tibial_median']:.1f} mm "
                   f"(tibial, max {d['tibial_max']:.1f}) from the bones")
    if "model" in summary:
        k, r = summary["model"]["knee"], summary["model"]["registration"]
        typer.echo(f"model {k['joint']} ({k['femur_body']} → {k['tibia_body']}, {k['coordinate']}): flexion axis "
                   f"{_fmt_vec(k['flexion_axis'], '.3f')}, knee centre {_fmt_vec(k['center_mm'])} mm in "
                   f"{k['femur_body']} (helical axes within {k['axis_spread_deg']:.1f}°, {k['axis_offset_mm']:.1f} mm)")
        typer.echo(f"registered: MRI shaft {r['femur_frontal_deg']:+.1f}° from the model's mechanical axis (frontal, "
                   f"+ lateral; anatomical 5–7°); tibia at {k['coordinate']} = {r['coordinate_deg']:.1f}° (scan flexion "
                   f"{r['scan_flexion_deg']:.1f}°), its long axis {r['tibia_axis_deg']:.1f}° from {k['tibia_body']} y, "
                   f"rotated {r['tibia_rotation_deg']:+.1f}° about it")
        for bone, c in summary["model"]["mesh_checks"].items():
            if "icp_rotation_deg" in c:
                typer.echo(f"check against the model's {bone} mesh: ICP moves the MRI {bone} {c['icp_rotation_deg']:.1f}° "
                           f"and {c['icp_translation_mm']:.1f} mm, surface RMS {c['surface_rms_mm']:.1f} mm "
                           f"(size ratio model/MRI {c['size_ratio_model_to_mri']:.2f})")
            else:
                typer.echo(f"check against the model's {bone} mesh: not made — {c['not_checked']}")
    for key, path in summary["files"].items():
        typer.echo(f"{key}: {path}")


@app.command("ef-vs-fe")
def ef_vs_fe_cmd(
    label_map: Optional[Path] = typer.Argument(None, help="Knee label map (the shared MRI's labels: femoral cartilage "
                                               "1, tibial 2/3, femur 5, tibia 6, fibula 8); not with --hip."),
    hip: bool = typer.Option(False, "--hip", help="The parametric hip of `articular run` instead: FE (neo-Hookean G "
                             "13.6, K 1359 MPa, force-controlled by the joint reaction; EF on a 50-ring mesh of it) at "
                             "--instants of the walking "
                             "cycle, EF with the FE's constants, the hip study's (E, ν) DOE and the power-law fit."),
    instants: str = typer.Option("15,32,49", "--instants", help="--hip: % of the walking cycle (comma-separated; "
                                 "the cycle is sampled every whole %)."),
    rings: int = typer.Option(16, "--rings", help="--hip: FE mesh density of the parametric hip (16: 4.6 k femoral faces, "
                              "8 k wedges)."),
    ef_rings: int = typer.Option(50, "--ef-rings", help="--hip: EF mesh density of the same hip (50: articular run's)."),
    compartment: str = typer.Option("medial", help="medial or lateral."),
    force: float = typer.Option(700.0, "--force", help="Compartment force (N) along the knee's superior axis."),
    modulus: float = typer.Option(10.0, "--modulus", help="Cartilage E (MPa), both engines."),
    poisson: float = typer.Option(0.45, "--poisson", help="Cartilage Poisson's ratio, both engines."),
    layers: int = typer.Option(3, "--layers", help="FE elements through the cartilage."),
    force_control: bool = typer.Option(False, "--force-control", help="Push the femur with the force itself "
                                       "(default: drive it to the depth at which EF carries the force)."),
    timeout: float = typer.Option(1800.0, "--timeout", help="CalculiX wall-clock limit (s)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for ef_vs_fe.json and ef_vs_fe.png."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """One knee compartment in 3-D FE (CalculiX) and in EF on the same surfaces, side by side (≈ 1.5 min);
    with --hip, the parametric hip at instants of the walking cycle (≈ 5–10 min each) and the hip study's DOE."""
    from articular.errors import ArticularError
    from articular.pipelines.knee_fe_vs_ef import QUANTITIES, knee_ef_vs_fe

    if hip:
        if label_map is not None:
            raise typer.BadParameter("--hip solves the parametric hip: give no label map")
        if out is None:
            raise typer.BadParameter("--hip needs --out DIR (its FE cases are kept there as they finish)")
        _ef_vs_fe_hip(out, _float_list(instants, "--instants"), rings, ef_rings, layers, timeout, as_json)
        return
    if label_map is None:
        raise typer.BadParameter("give the knee's label map, or --hip for the parametric hip")
    try:
        summary = knee_ef_vs_fe(label_map, compartment=compartment, force_N=force, out=out, modulus_MPa=modulus,
                                poisson=poisson, layers=layers, force_control=force_control, timeout_s=timeout)
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        typer.echo(json.dumps(summary, indent=2, default=float))
        return
    typer.echo(f"{compartment} compartment, {summary['control']}; {summary['fe']['message']}")
    if "rows" not in summary:
        typer.secho("no comparison: the FE run did not finish (see the message)", fg=typer.colors.YELLOW, err=True)
        raise typer.Exit(code=1)
    typer.echo(f"{'':16s}" + "".join(f"{q:>24s}" for q in QUANTITIES))
    for name, row in summary["rows"].items():
        typer.echo(f"{name:16s}" + "".join(f"{row[q]:24.3f}" for q in QUANTITIES))
    typer.echo("% difference FE vs EF at the same force: " + ", ".join(
        f"{q} {d['percent']:.1f} %" for q, d in summary["difference_at_equal_force"].items()))
    t = summary["timings_s"]
    typer.echo(f"FE {t['fe']:.1f} s, EF {t['ef']:.3f} s (FE / EF {t['fe_over_ef']:.0f})")
    _print_files(summary.get("files", {}))


def _ef_vs_fe_hip(out: Path, instants: tuple[float, ...], rings: int, ef_rings: int, layers: int, timeout: float,
                  as_json: bool) -> None:
    from articular.errors import ArticularError
    from articular.pipelines.hip_fe_vs_ef import hip_ef_vs_fe

    try:
        s = hip_ef_vs_fe(out, instants_percent=instants, n_rings=rings, ef_rings=ef_rings, layers=layers,
                         timeout_s=timeout, progress=_progress(as_json))
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        typer.echo(json.dumps(s, indent=2, default=float))
        return
    _print_left_out(s["failed"])
    m = s["fe_material"]
    typer.echo(f"FE: neo-Hookean G {m['G']:g}, K {m['K']:g} MPa (small strain: E {m['small_strain_E_MPa']:.1f} MPa, "
               f"ν {m['small_strain_poisson']:.3f})")
    typer.echo(f"{'instant':10s}{'BW':>6s}{'FE area':>10s}{'FE 2mm² peak':>14s}   % difference: own constants / DOE best "
               "(area, peak)")
    for r in s["cases"]:
        o, b = r["percent_own"], r["percent_doe_best"]
        typer.echo(f"{r['percent_cycle']:>7g} %{r['load_BW']:6.2f}{r['fe']['contact_area_mm2']:10.0f}"
                   f"{r['fe']['peak_pressure_2mm2_MPa']:14.2f}   {o['contact_area_mm2']:.1f}, "
                   f"{o['peak_pressure_2mm2_MPa']:.1f} / {b['contact_area_mm2']:.1f}, {b['peak_pressure_2mm2_MPa']:.1f}")
    _print_doe_best(s["doe"]["best"])
    c = s["calibration"]
    typer.echo(f"power law p = K (d/h)^n: K {c['aggregate_modulus_MPa']['hip']:.1f} MPa, n {c['exponent']['hip']:.2f}; "
               f"held out, worst: {_percents(c['held_out_max_percent'])}")
    _print_files(s["files"])


def _progress(as_json: bool):
    """Progress lines on stderr, none under --json."""
    return None if as_json else (lambda msg: typer.echo(f"… {msg}", err=True))


def _print_left_out(failed: list[dict]) -> None:
    for f in failed:
        typer.secho(f"FE case {f['name']} left out: {f['message']}", fg=typer.colors.YELLOW, err=True)


def _percents(values: dict) -> str:
    """``quantity x.x %, …`` (– where nothing was measured)."""
    return ", ".join(f"{q} {'–' if v is None else f'{v:.1f} %'}" for q, v in values.items())


def _print_doe_best(b: dict) -> None:
    mean = "–" if b["mean_percent"] is None else f"{b['mean_percent']:.1f} %"
    typer.echo(f"DOE over (E, ν): best E {b['modulus_MPa']:g} MPa, ν {b['poisson']:g}, mean {mean}")


def _print_files(files: dict) -> None:
    for key, path in files.items():
        typer.echo(f"{key}: {path}")


def _float_list(text: str, what: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise typer.BadParameter(f"{what}: expected comma-separated numbers like 350,700,1050, got {text!r}")


@app.command("fe3d")
def fe3d_cmd(
    joint_file: Path = typer.Argument(..., help="Joint file (TOML): bones, their cartilage layers (meshes with a "
                                      "thickness or a bone surface, a law), contacts, ligaments, load instants; "
                                      "see docs/examples/fe_joint_*.toml."),
    out: Path = typer.Option(..., "--out", help="Folder for fe_joint.json, instants.csv, per instant VTP/VTU/PNG and "
                             "the CalculiX files; rerun to resume."),
    instant: Optional[list[str]] = typer.Option(None, "--instant", help="Solve only this instant (repeat)."),
    element_layers: Optional[int] = typer.Option(None, "--element-layers", help="Wedges through each layer "
                                                 "(default: the joint file's)."),
    refine: int = typer.Option(0, "--refine", help="Split every layer's triangles into four this many times."),
    convergence: Optional[str] = typer.Option(None, "--convergence", help="Mesh convergence of one instant (the "
                                              "first, or --instant) at levels NxK (N wedges through the thickness, "
                                              "K subdivisions), e.g. 2x0,3x0,3x1."),
    timeout: float = typer.Option(1800.0, "--timeout", help="CalculiX wall-clock limit per run (s)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """A joint of your own in 3-D FE (CalculiX) and EF, instant by instant, side by side (SPEC §8)."""
    from articular.errors import ArticularError
    from articular.pipelines.fe_joint import mesh_convergence, run_joint
    from articular.pipelines.fe_joint_file import read_joint

    levels = None
    if convergence is not None:
        try:
            levels = tuple(tuple(int(v) for v in lv.lower().split("x")) for lv in convergence.split(",") if lv.strip())
            assert levels and all(len(lv) == 2 for lv in levels)
        except (ValueError, AssertionError):
            raise typer.BadParameter(f"--convergence: levels like 2x0,3x0,3x1 (wedges x subdivisions), got {convergence!r}")
        if len(instant or []) > 1:
            raise typer.BadParameter("--convergence studies one instant: give at most one --instant")
        if refine or element_layers is not None:
            raise typer.BadParameter("--convergence sets the mesh of each level itself: leave out --refine and "
                                     "--element-layers")
    progress = None if as_json else (lambda name, k, n: typer.echo(f"… {name} ({k + 1}/{n})", err=True))
    try:
        from articular.io.output import check_output_dir

        check_output_dir(out)
        joint = read_joint(joint_file)
        if levels is not None:
            s = mesh_convergence(joint, out, instant=(instant or [None])[0], levels=levels, timeout_s=timeout,
                                 progress=progress)
        else:
            s = run_joint(joint, out, instants=instant, element_layers=element_layers, refine=refine,
                          timeout_s=timeout, progress=progress)
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        from articular.io.tables import json_ready

        typer.echo(json.dumps(json_ready(s), indent=2))
        return
    if levels is not None:
        typer.echo(f"{s['joint']}, {s['instant']}: mesh convergence ({s['definition']})")
        typer.echo(f"{'level':7s}{'layer':>20s}{'wedges':>9s}{'force N':>10s}{'area mm²':>10s}{'peak MPa':>10s}"
                   f"{'2mm² MPa':>10s}{'mean MPa':>10s}{'Δpeak %':>9s}")
        for r in s["rows"]:
            if not r["converged"]:
                typer.echo(f"{r['level']:7s}{r['layer']:>20s}{r['wedges']:9d}   did not converge")
                continue
            typer.echo(f"{r['level']:7s}{r['layer']:>20s}{r['wedges']:9d}{r['force_N']:10.1f}{r['contact_area_mm2']:10.1f}"
                       f"{r['peak_pressure_MPa']:10.3f}{r['peak_pressure_2mm2_MPa']:10.3f}{r['mean_pressure_MPa']:10.3f}"
                       + (f"{r['change_percent_peak_pressure']:9.1f}" if r.get("change_percent_peak_pressure") is not None
                          else f"{'–':>9s}"))
        _print_files(s["files"])
        return
    typer.echo(f"{s['joint']} ({s['element_layers']} wedges through each layer; loaded bone {s['loaded_bone']})")
    for c in s["instants"]:
        if not c["converged"]:
            typer.secho(f"{c['name']}: {c['message']}. {c.get('hint', '')}", fg=typer.colors.YELLOW, err=True)
            continue
        typer.echo(f"{c['name']}: FE {c['fe_wall_s']:.1f} s, EF {c['ef_s']:.2f} s")
        for layer, comp in c["comparison"].items():
            typer.echo(f"  {layer}: " + "; ".join(
                f"{q} FE {d['fe']:.3g} / EF {d['ef']:.3g} ({d['percent']:.1f} %)"
                for q, d in comp.items() if isinstance(d, dict)))
        for name, t in c["fe"]["ligament_tension_N"].items():
            e = c["ef"]["ligament_tension_N"].get(name)
            typer.echo(f"  ligament {name}: FE {t:.1f} N, EF " + ("–" if e is None else f"{e:.1f} N"))
    for c in s["instants"]:
        for w in c.get("warnings", []):
            typer.secho(f"warning ({c['name']}): {w}", fg=typer.colors.YELLOW, err=True)
    _print_files(s["files"])
    if s["failed"] and len(s["failed"]) == len(s["instants"]):
        raise typer.Exit(code=1)


@app.command("ef-calibrate")
def ef_calibrate_cmd(
    label_map: Path = typer.Argument(..., help="Knee label map (the shared MRI's labels: femoral cartilage 1, tibial "
                                     "2/3, femur 5, tibia 6, fibula 8)."),
    out: Path = typer.Option(..., "--out", help="Folder for ef_calibration.json (the file gait --ef-calibration "
                             "reads), fe_references.json (rerun to resume) and the figures."),
    compartments: str = typer.Option("medial,lateral", "--compartments", help="Comma-separated: medial, lateral."),
    forces: str = typer.Option("350,700,1050", "--forces", help="Loads per compartment (N, comma-separated); the "
                               "FE is driven to the depth at which EF with its own constants carries each."),
    flexions: str = typer.Option("0", "--flexions", help="Femur flexion angles (°, comma-separated): every force is "
                                 "solved at each; the fit uses every case in DIR, earlier runs' too."),
    side: str = typer.Option("right", "--side", help="right or left knee (which way flexion turns the femur)."),
    modulus: float = typer.Option(10.0, "--modulus", help="The FE's cartilage E (MPa)."),
    poisson: float = typer.Option(0.45, "--poisson", help="The FE's cartilage Poisson's ratio."),
    layers: int = typer.Option(3, "--layers", help="FE elements through the cartilage."),
    timeout: float = typer.Option(1800.0, "--timeout", help="CalculiX wall-clock limit per case (s)."),
    linear: bool = typer.Option(False, "--linear", help="Fit the linear law p = K d/h (K alone) instead of the "
                                "power law p = K (d/h)^n."),
    thickness_exponents: str = typer.Option("0", "--thickness-exponents", help="Values of m tried for a per-face "
                                            "modulus K (h / 2 mm)^m (comma-separated; each multiplies the fit's "
                                            "time). With several --flexions try -1,0,1,2 (docs/fe3d.md)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Calibrate the knee's EF against 3-D FE of the same knee: its law per compartment, held-out errors, DOE.

    \b
    Each FE case takes about a minute (CalculiX); the power law's fit about a minute more.
    Writes DIR/ef_calibration.json, fe_references.json (+ fe_*.npz), ef_calibration.png
    (fit and held-out errors), ef_doe.png (the hip study's DOE) and ef_calibration_maps.png.
    """
    from articular.errors import ArticularError
    from articular.pipelines.knee_ef_calibration import knee_ef_calibration

    comps = tuple(c.strip() for c in compartments.split(",") if c.strip())
    loads = _float_list(forces, "--forces")
    angles = _float_list(flexions, "--flexions")
    ms = _float_list(thickness_exponents, "--thickness-exponents")
    try:
        s = knee_ef_calibration(label_map, out, compartments=comps, forces_N=loads, flexions_deg=angles, side=side,
                                modulus_MPa=modulus,
                                poisson=poisson, layers=layers, timeout_s=timeout,
                                thickness_exponents=None if ms == (0.0,) else ms,
                                **({"exponent_bounds": None} if linear else {}), progress=_progress(as_json))
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        typer.echo(json.dumps(s, indent=2, default=float))
        return
    cal = s["calibration"]
    _print_left_out(s["fe"]["failed"])
    typer.echo(f"FE material's own aggregate modulus {s['fe']['aggregate_modulus_MPa']:.1f} MPa; calibrated "
               f"({s['law_formula']}): " + ", ".join(
                   f"{c} K {k:.1f} MPa, n {s['exponent'][c]:.2f}"
                   + (f", m {s['thickness_exponent'][c]:g}" if s["thickness_exponent"].get(c) else "")
                   for c, k in s["aggregate_modulus_MPa"].items()))
    quantities = cal["quantities"]
    held = {r["case"]: r for r in cal["held_out"]}
    own = {r["case"]: r for r in s["ef_at_fe_constants"]}
    typer.echo(f"{'case':16s}{'FE force (N)':>14s}" + "".join(
        f"{q + ' %: own/fit/held':>40s}" for q in quantities))
    for r in cal["fitted"]:
        i = r["case"]
        cells = []
        for q in quantities:
            h = held.get(i, {}).get(f"percent_{q}")
            cells.append(f"{own[i][f'percent_{q}']:.1f} / {r[f'percent_{q}']:.1f} / " + ("–" if h is None else f"{h:.1f}"))
        typer.echo(f"{r['name']:16s}{s['fe']['cases'][i]['fe']['force_N']:14.0f}"
                   + "".join(f"{c:>40s}" for c in cells))
    verdict = {True: "met", False: "NOT met", None: "not measured (one case per compartment)"}[cal["goal_met"]]
    typer.echo(f"held out, worst: {_percents(cal['held_out_max_percent'])}; goal ≤ {cal['goal_percent']:g} %: {verdict}")
    _print_doe_best(s["doe"]["best"])
    _print_files(s["files"])


def _fmt_vec(v, spec: str = ".1f") -> str:
    return "(" + ", ".join(format(x, spec) for x in v) + ")"


class EngineOpt(str, Enum):
    articular = "articular"
    calculix = "calculix"


class GroupOpt(str, Enum):
    healthy = "healthy"
    oa = "oa"


def _fmt_num(v, spec: str = ".4g") -> str:
    import math

    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


@app.command()
def indent(
    spec: Path = typer.Argument(..., help="Indentation study (TOML; every key is documented in docs/indent_example.toml)."),
    engine: Optional[EngineOpt] = typer.Option(None, "--engine", help="Solve with this engine instead of the spec's solver.engine."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for CSV, JSON and PNG outputs (required for a batch)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON on stdout (nothing else goes to stdout)."),
    html_report: bool = typer.Option(False, "--report", help=REPORT_HELP),
    convergence: bool = typer.Option(False, "--convergence", help="Mesh-convergence study: the spec's mesh, then refined by --ratio, --levels meshes in all."),
    levels: int = typer.Option(3, "--levels", help="Meshes of the convergence study (≥ 3)."),
    ratio: float = typer.Option(2.0, "--ratio", help="Element-size ratio between convergence levels."),
    design: Optional[Path] = typer.Option(None, "--design", help="Batch: CSV whose columns are TOML key paths (e.g. materials.femoral_cartilage.C10) and optional 'row' ids; one run per line."),
    sobol: Optional[int] = typer.Option(None, "--sobol", help="Batch: generate an N-sample (power of 2) Sobol design of femoral/tibial C10, C20 within the SPEC §5.3 bounds."),
    group: GroupOpt = typer.Option(GroupOpt.healthy, "--group", help="Tissue group of the --sobol bounds."),
    seed: int = typer.Option(0, "--seed", help="Scrambling seed of the --sobol design."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Parallel processes of a batch (default: all cores)."),
) -> None:
    """Layered sphere–plane indentation (SPEC §5.3): force–indentation curve from a TOML study.

    \b
    One run:      articular indent study.toml [--engine calculix] [--out DIR] [--json]
                  DIR/curve.csv, result.json, force_indentation.png, von_mises.png
    Convergence:  articular indent study.toml --convergence [--levels 3] [--ratio 2] [--out DIR]
                  DIR/convergence.json, convergence.csv, force_indentation.png
    Batch:        articular indent study.toml --sobol 64 --group oa --out DIR [--workers N]
                  articular indent study.toml --design design.csv --out DIR [--workers N]
                  DIR/batch.sqlite (resumable: rerun the same command to finish an interrupted
                  batch), curves.csv, summary.csv, ensemble.png (+ design.csv for --sobol)
    Biphasic:     articular indent docs/examples/biphasic_knee_indent.toml --out DIR
                  both cartilages law = "biphasic" (E, nu, permeability); the loading
                  table is a history (control force|depth, history step|ramp-hold|csv, end),
                  bones rigid; DIR/history.csv, result.json, biphasic.png

    Exit code 0: converged; 1: a run stopped early or a batch row failed (results are still
    written); 2: bad input (the message names the TOML key or option).
    """
    from articular.errors import ArticularError
    from articular.pipelines import indentation as ind

    batch = design is not None or sobol is not None
    if design is not None and sobol is not None:
        raise typer.BadParameter("give either --design CSV or --sobol N, not both")
    if batch and convergence:
        raise typer.BadParameter("--convergence and a batch (--design/--sobol) are separate runs; give one")
    if batch and out is None:
        raise typer.BadParameter("a batch needs --out DIR (its resumable database and tables go there)")
    _require_out(html_report, out)
    if workers is not None and workers < 1:
        raise typer.BadParameter(f"--workers must be ≥ 1, got {workers}")
    eng = engine.value if engine is not None else None
    if _biphasic_indentation(spec):
        _indent_biphasic(spec, out=out, as_json=as_json, batch=batch, convergence=convergence, engine=eng,
                         report=html_report)
        return

    def err(msg: str) -> None:
        if not as_json:
            typer.echo(msg, err=True)

    def row_progress(rec: dict) -> None:
        f = (rec.get("curve") or {}).get("force_N") or []
        err(f"row {rec['row']}: {rec['status']}" + (f", {f[-1]:.1f} N" if f else "")
            + f" ({_fmt_num(rec.get('wall_s'), '.1f')} s)" + ("" if rec["status"] == "done" else f" — {rec['message']}"))

    def level_progress(lv) -> None:
        err(f"level {lv.level}: {lv.elements} elements, {_fmt_num(lv.force_N, '.2f')} N ({lv.wall_s:.1f} s)")

    try:
        if batch:
            res, summary, stored = ind.run_indentation_batch(
                spec, out_dir=out, engine=eng, design_csv=design, sobol=sobol, group=group.value, seed=seed,
                workers=workers, progress=row_progress)
        elif convergence:
            conv, summary = ind.run_indentation_convergence(spec, engine=eng, levels=levels, ratio=ratio, out_dir=out,
                                                            progress=level_progress)
        else:
            curve, summary = ind.run_indentation(spec, engine=eng, out_dir=out)
        if html_report:
            _html_report(out, summary)
    except ArticularError as exc:
        _fail(exc)
        return
    for note in summary.get("notes", []):
        err(f"note: {note}")
    if as_json:
        _print_json(summary)
    else:
        from rich.console import Console
        from rich.table import Table

        if batch:
            keys = list(dict.fromkeys(k for r in stored for k in r["params"]))
            t = Table(title=f"batch {out} ({len(stored)} rows stored)")
            short = [k.replace("materials.", "").replace("femoral_cartilage.", "fem ").replace("tibial_cartilage.", "tib ")
                     for k in keys]
            for c in ["row", "status", *short, "force at depth (N)", "wall (s)"]:
                t.add_column(c, justify="right")
            for r in stored:
                t.add_row(str(r["row"]), r["status"], *[_fmt_num(r["params"].get(k)) for k in keys],
                          _fmt_num(r["force_N"][-1] if r["force_N"] else None, ".1f"), _fmt_num(r["wall_s"], ".2f"))
            Console().print(t)
            typer.echo(f"computed {len(res.computed)}, skipped {len(res.skipped)} (already stored), "
                       f"failed {len(res.failed)}, not converged {len(res.not_converged)}; "
                       f"{res.wall_s:.1f} s; files in {out}/")
        elif convergence:
            t = Table(title=f"mesh convergence at {conv.levels[0].depth_mm:g} mm ({conv.engine})")
            for c in ("level", "radial size (mm)", "through cartilage", "elements", "force (N)",
                      "error vs extrapolated", "wall (s)"):
                t.add_column(c, justify="right")
            for lv, e in zip(conv.levels, conv.relative_error):
                t.add_row(str(lv.level), f"{lv.radial_size_mm:.3g}", str(lv.cartilage_elements), str(lv.elements),
                          _fmt_num(lv.force_N, ".2f"), _fmt_num(None if e != e else 100 * e, "+.3f") + " %",
                          f"{lv.wall_s:.2f}")
            Console().print(t)
            typer.echo(f"observed order p = {_fmt_num(conv.order, '.2f')}, Richardson-extrapolated force "
                       f"{_fmt_num(conv.extrapolated_force_N, '.2f')} N ({conv.note})")
        else:
            cols = ind.indent_curve_columns(curve)
            t = Table(title=f"{spec.name}: {curve.engine}, {curve.elements} elements, {curve.wall_s:.2f} s")
            for c in ("step", "depth mm", "force N", "contact r mm", "p max MPa", "vM fem MPa", "vM tib MPa"):
                t.add_column(c, justify="right")
            for i in range(len(curve.indentation_mm)):
                t.add_row(str(i + 1), f"{cols['indentation_mm'][i]:.3f}", f"{cols['force_N'][i]:.2f}",
                          *[_fmt_num(float(cols[k][i]), ".3f") for k in ("contact_radius_mm", "peak_pressure_MPa",
                                                                         "von_mises_femoral_MPa", "von_mises_tibial_MPa")])
            Console().print(t)
            typer.echo(curve.message + (f"; files in {out}/" if out is not None else ""))
    if batch:
        ok = all(r["status"] == "done" for r in stored)
    elif convergence:
        ok = all(lv.converged for lv in conv.levels)
    else:
        ok = bool(curve.converged)
    if not ok:
        raise typer.Exit(code=1)


class CostOpt(str, Enum):
    volume = "volume"
    unweighted = "unweighted"


@app.command()
def gait(
    model: Path = typer.Argument(..., help="Scaled OpenSim model (.osim)."),
    trial: Path = typer.Argument(..., help="Marker trajectories (.trc)."),
    grf: Path = typer.Argument(..., help="Ground reaction forces (.mot)."),
    grf_setup: Path = typer.Option(..., "--grf-setup", help="ExternalLoads XML: which body each force set applies to."),
    out: Path = typer.Option(..., "--out", help="Folder for results, pictures and the OpenSim tool files."),
    joint: str = typer.Option("hip_r", "--joint", help="Joint whose cartilage contact is solved: hip_r, hip_l, or "
                              "the knee (knee_r, knee_l; needs --label-map and --ligaments)."),
    label_map: Optional[Path] = typer.Option(None, "--label-map", help="The knee's label map (cartilage and bones) for "
                                             "--joint knee_r/knee_l."),
    ligaments: Optional[Path] = typer.Option(None, "--ligaments", help="lenhart2015.osim: its ligaments are mapped "
                                             "onto the knee (--joint knee_r/knee_l)."),
    ik_setup: Optional[Path] = typer.Option(None, "--ik-setup", help="OpenSim IK setup, run as written (marker and coordinate tasks, weights, time range); default weight 1 on every model marker in the TRC (stated in the output)."),
    ik_motion: Optional[Path] = typer.Option(None, "--ik", help="Your own IK result (.mot/.sto, every model coordinate) instead of running IK; not with --ik-setup."),
    reserves: Optional[Path] = typer.Option(None, "--reserves", help="Reserve actuators (ForceSet XML); default 1 N·m / N on every coordinate."),
    so_setup: Optional[Path] = typer.Option(None, "--so-setup", help="Your OpenSim static-optimisation setup (AnalyzeTool): its <force_set_files> are the reserves and its low-pass cut-off is used; not with --reserves."),
    id_setup: Optional[Path] = typer.Option(None, "--id-setup", help="Your OpenSim inverse-dynamics setup (InverseDynamicsTool): its low-pass cut-off, <forces_to_exclude> and time range are used for SO's inverse dynamics; its external loads must be --grf-setup's."),
    cost: CostOpt = typer.Option(CostOpt.volume, "--cost", help="Static optimisation cost: volume-weighted Σ Vᵢaᵢ² (SPEC §4) or unweighted Σ aᵢ²."),
    frames: int = typer.Option(101, "--frames", help="Points over stance for the contact stage."),
    head_radius: float = typer.Option(25.0, "--head-radius", help="Femoral head articular radius (mm)."),
    modulus: float = typer.Option(10.0, "--modulus", help="Cartilage Young's modulus (MPa)."),
    poisson: float = typer.Option(0.45, "--poisson", help="Cartilage Poisson's ratio."),
    maps_at: Optional[str] = typer.Option(None, "--maps-at", help="Also draw pressure maps at these % of stance, e.g. 15,50,85."),
    series_every: int = typer.Option(5, "--series-every", help="VTP series (+ .pvd for ParaView) of every n-th frame; 0 = none."),
    iterate: int = typer.Option(0, "--iterate", help="Muscle-force / secondary-pose iterations: move the hip centre by the mean head translation and redo SO, JR and contact (the change is reported)."),
    femoral_mesh: Optional[Path] = typer.Option(None, "--femoral-mesh", help="User femoral articular surface (instead of the parametric hip); needs --acetabular-mesh and --landmarks."),
    acetabular_mesh: Optional[Path] = typer.Option(None, "--acetabular-mesh", help="User acetabular articular surface."),
    landmarks: Optional[Path] = typer.Option(None, "--landmarks", help="CSV: surface,name,mesh_x,mesh_y,mesh_z,body_x,body_y,body_z (body coordinates in mm, femur frame for femoral rows, pelvis frame for acetabular rows)."),
    mesh_units: UnitsOpt = typer.Option(UnitsOpt.mm, "--mesh-units", help="Length unit of the user meshes and their landmark coordinates."),
    femoral_thickness: float = typer.Option(1.6, "--femoral-thickness", help="Femoral cartilage thickness of a user mesh (mm)."),
    acetabular_thickness: float = typer.Option(1.5, "--acetabular-thickness", help="Acetabular cartilage thickness of a user mesh (mm)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout (nothing else goes to stdout)."),
    ef_calibration: Optional[Path] = typer.Option(None, "--ef-calibration", help="Knee: an FE-calibrated EF "
                                                  "(ef_calibration.json of `articular ef-calibrate`): its modulus per "
                                                  "compartment replaces --modulus there."),
    html_report: bool = typer.Option(False, "--report", help=REPORT_HELP),
) -> None:
    """Motion capture to hip (or knee) cartilage pressure over stance: IK → SO → JR (OpenSim) → EF contact.

    \b
    Writes DIR/gait_timeseries.csv and .sto (per % stance), summary.json, pressure and
    cumulative-load maps (PNG, VTP), curves over stance and OpenSim's files under DIR/opensim.
    JSON keys: body_weight_N, stance_s, peak_jrf_BW, peak_jrf_time_s, peak_contact_force_N,
    peak_pressure_MPa, peak_pressure_time_s, contact_area_at_peak_mm2, frames, wall_s, files.
    """
    from articular.errors import ArticularError
    from articular.pipelines.gait import run_gait
    from articular.io.tables import json_ready

    try:
        percents = tuple(float(x) for x in maps_at.split(",")) if maps_at else ()
    except ValueError:
        raise typer.BadParameter(f"--maps-at: expected comma-separated percentages like 15,50,85, got {maps_at!r}")
    user = [femoral_mesh, acetabular_mesh, landmarks]
    if any(x is not None for x in user) and not all(x is not None for x in user):
        raise typer.BadParameter("user meshes need all of --femoral-mesh, --acetabular-mesh and --landmarks")
    try:
        surfaces = None
        if femoral_mesh is not None:
            from articular.pipelines.gait import load_joint_surfaces

            surfaces = load_joint_surfaces(femoral_mesh, acetabular_mesh, landmarks, units=mesh_units.value,
                                           femoral_thickness_mm=femoral_thickness, acetabular_thickness_mm=acetabular_thickness)
        summary = run_gait(
            model, trial, grf, grf_setup=grf_setup, out_dir=out, joint=joint, ik_setup=ik_setup, ik_motion=ik_motion,
            surfaces=surfaces,
            reserves=reserves, so_setup=so_setup, id_setup=id_setup, cost=cost.value, n_frames=frames, head_radius_mm=head_radius,
            modulus_MPa=modulus, poisson=poisson, maps_at_percent=percents, series_every=series_every, iterations=iterate,
            progress=None if as_json else (lambda msg: typer.echo(f"… {msg}", err=True)),
            knee_label_map=label_map, ligaments=ligaments, ef_calibration=ef_calibration,
        )
    except (ArticularError, ValueError, FileNotFoundError) as exc:
        _fail(exc)
        return
    if html_report:
        _html_report(out, summary)
    if as_json:
        sys.stdout.write(json.dumps(json_ready(summary)) + "\n")
        return
    _print_warnings(summary)
    w = summary["wall_s"]
    typer.echo(
        f"stance {summary['stance_s'][0]:.3f}–{summary['stance_s'][1]:.3f} s; peak JRF {summary['peak_jrf_BW']:.2f} BW "
        f"at {summary['peak_jrf_time_s']:.3f} s; peak pressure {summary['peak_pressure_MPa']:.2f} MPa at "
        f"{summary['peak_pressure_time_s']:.3f} s over {summary['contact_area_at_peak_mm2']:.0f} mm² "
        f"({summary['frames']} frames, {w['total']:.1f} s) → {out}"
    )


class SobolBoundsOpt(str, Enum):
    group = "group"
    union = "union"


class SideOpt(str, Enum):
    r = "r"
    l = "l"  # noqa: E741


class ShoeOpt(str, Enum):
    soft = "soft"
    hard = "hard"


class AccUnitsOpt(str, Enum):
    ms2 = "m/s^2"
    g = "g"


def _names(text: Optional[str]) -> Optional[tuple[str, ...]]:
    return None if text is None else tuple(n.strip() for n in text.split(",") if n.strip())


@app.command("knee-load")
def knee_load(
    trial: Path = typer.Argument(..., help="Marker trajectories (.trc or .c3d) of a walking or running trial."),
    body_mass: float = typer.Option(..., "--body-mass", help="Subject's body mass (kg)."),
    out: Path = typer.Option(..., "--out", help="Folder for knee_load.json, knee_load.csv and knee_load.png."),
    side: SideOpt = typer.Option(SideOpt.r, "--side", help="Stance foot."),
    shoe: ShoeOpt = typer.Option(ShoeOpt.soft, "--shoe", help="Shoe reported first (both are simulated)."),
    accelerometer: Optional[Path] = typer.Option(None, "--accelerometer", help="Foot accelerometer CSV (time_s, ax, ay, az) for mid-stance; default a virtual one on the foot marker."),
    accelerometer_units: AccUnitsOpt = typer.Option(AccUnitsOpt.ms2, "--accelerometer-units", help="Unit of the accelerometer columns."),
    touchdown_velocity: Optional[float] = typer.Option(None, "--touchdown-velocity", help="Downward touchdown velocity of every mass (m/s); default from the leg and pelvis markers."),
    grf: Optional[Path] = typer.Option(None, "--grf", help="Force plates of the same trial (.mot or .c3d): compare, and fit touchdown velocity and effective mass."),
    parameters: Optional[Path] = typer.Option(None, "--parameters", help="Body and shoe parameters (TOML like articular/multibody/data/four_mass_body.toml)."),
    heel: Optional[str] = typer.Option(None, "--heel", help="Heel marker (default R.Heel / L.Heel)."),
    toe: Optional[str] = typer.Option(None, "--toe", help="Toe marker (default R.Toe.Tip / L.Toe.Tip)."),
    pelvis_markers: Optional[str] = typer.Option(None, "--pelvis-markers", help="Comma-separated pelvis markers (default V.Sacral,R.ASIS,L.ASIS)."),
    leg_markers: Optional[str] = typer.Option(None, "--leg-markers", help="Comma-separated leg markers (default the side's *.Shank* and *.Thigh*)."),
    foot_marker: Optional[str] = typer.Option(None, "--foot-marker", help="Marker of the virtual foot accelerometer (default R.Midfoot.Sup / the heel)."),
    vertical_axis: str = typer.Option("y", "--vertical-axis", help="Lab axis pointing up (x, y or z; OpenSim files: y)."),
    fit_leg_stiffness: bool = typer.Option(False, "--fit-leg-stiffness", help="With --grf: also fit the leg spring (k1, c1) over the whole stance (running)."),
    toe_off: str = typer.Option("coordinate", "--toe-off", help="Toe off from markers: 'coordinate' (Zeni 2008; walking) or 'velocity' (the toe's rise; running)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout (nothing else goes to stdout)."),
) -> None:
    """Knee load through stance without a force plate: the four-mass body of Liu & Nigg 2000 (SPEC §7).

    \b
    articular knee-load TRIAL.trc --body-mass 72.6 --out DIR [--side r] [--shoe soft]
        [--accelerometer foot.csv] [--grf TRIAL_grf.mot]
    Stances from the heel and toe markers (Zeni et al. 2008), mid-stance from the foot
    accelerometer, touchdown velocities from the leg and pelvis markers; the body is the
    published one scaled to --body-mass, simulated with the soft and the hard shoe. With
    --grf the model is compared with the plate and its touchdown velocity and effective mass
    are fitted to the loading response (RMSE and first-peak errors in knee_load.json).

    Exit code 0: done; 2: bad input (the message names the file, marker or option).
    """
    from articular.errors import ArticularError
    from articular.pipelines.knee_load import MarkerNames, run_knee_load

    names = MarkerNames(heel=heel, toe=toe, pelvis=_names(pelvis_markers), leg=_names(leg_markers), foot=foot_marker)
    try:
        summary = run_knee_load(
            trial, body_mass_kg=body_mass, out_dir=out, side=side.value, shoe=shoe.value, accelerometer=accelerometer,
            accelerometer_units=accelerometer_units.value, touchdown_velocity_m_s=touchdown_velocity, grf=grf,
            parameters=parameters, markers=names, vertical_axis=vertical_axis, fit_leg_stiffness=fit_leg_stiffness,
            toe_off=toe_off)
    except ArticularError as exc:
        _fail(exc)
        return
    _print_warnings(summary)
    if as_json:
        _print_json(summary)
        return
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"{trial.name}: {'right' if side.value == 'r' else 'left'} stance, {body_mass:g} kg, "
                    "four-mass body (Liu & Nigg 2000)")
    for c in ("stance (s)", "shoe", "touchdown (m/s)", "impact peak", "active peak", "peak knee force",
              "knee at mid-stance"):
        t.add_column(c, justify="right")
    for rec in summary["stances"]:
        for s in ("soft", "hard"):
            r = rec["shoes"][s]
            knee_mid = (rec.get("knee_force_at_mid_stance_N") or {}).get(s)
            t.add_row(f"{rec['heel_strike_s']:.3f}–{rec['toe_off_s']:.3f}", s,
                      f"{rec['touchdown_velocity_m_s']['lower_body']:.2f}/{rec['touchdown_velocity_m_s']['upper_body']:.2f}",
                      "–" if r["impact_peak_N"] is None else f"{r['impact_peak_N']:.0f} N @ {1e3 * r['impact_peak_s']:.0f} ms",
                      f"{r['active_peak_N']:.0f} N @ {1e3 * r['active_peak_s']:.0f} ms",
                      f"{r['peak_knee_force_N']:.0f} N ({r['peak_knee_force_BW']:.2f} BW)",
                      "–" if knee_mid is None else f"{knee_mid:.0f} N")
    Console().print(t)
    for rec in summary["stances"]:
        for s in ("soft", "hard"):
            fit = rec["shoes"][s].get("fit_to_plate")
            if fit:
                leg = fit["free"].get("leg_stiffness_scale")
                typer.echo(f"fit to {rec['force_plate']['plate']} ({s}): touchdown {fit['free']['touchdown_velocity_m_s']:.3f} "
                           f"m/s, mass × {fit['free']['mass_scale']:.3f}" + ("" if leg is None else f", leg spring × {leg:.2f}")
                           + f"; RMSE {fit['rmse_window_N']:.0f} N over the "
                           f"loading response, {fit['rmse_stance_N']:.0f} N over stance; first peak "
                           f"{fit['first_peak_error_percent']:+.1f} %" + (f" (at bound: {', '.join(fit['at_bound'])})"
                                                                          if fit["at_bound"] else ""))
    typer.echo(f"note: {summary['limitations']}", err=True)
    _print_files(summary["files"])


@app.command()
def calibrate(
    spec: Path = typer.Argument(..., help="Calibration TOML: model (an indentation study, a biphasic sample, an [ef] contact case or an fe3d joint file), [[free]] constants, measurements."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for calibration.json, calibration.png, calibrated_model.toml."),
    engine: Optional[EngineOpt] = typer.Option(None, "--engine", help="Solve the model with this engine instead of the file's (a joint file: calculix = its FE, articular = its EF)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout (nothing else goes to stdout)."),
) -> None:
    """Calibrate material constants so that a model reproduces measurements (e.g. the SPEC knee's E at 511 N).

    \b
    articular calibrate docs/examples/calibrate_knee.toml --out DIR
    One constant and one measurement: a root in ln(constant); otherwise bounded least squares.
    Reports the values, residuals, the sensitivity (Jacobian), 95 % confidence intervals when
    the data allow them, and which constants the data cannot determine. The calibration file's
    keys are documented in articular.pipelines.calibration.

    Exit code 0: calibrated; 1: the search did not converge (results still written); 2: bad
    input (the message names the file, table and key).
    """
    from articular.errors import ArticularError
    from articular.pipelines.calibration import run_calibration

    try:
        result, summary = run_calibration(spec, out_dir=out, engine=engine.value if engine is not None else None,
                                          progress=None if as_json else (lambda m: typer.echo(f"… {m}", err=True)))
    except ArticularError as exc:
        _fail(exc)
        return
    _print_warnings(summary)
    if as_json:
        _print_json(summary)
    else:
        for c in summary["free"]:
            ci = "" if c["ci95"] is None else f"  (95 % CI {c['ci95'][0]:.6g} – {c['ci95'][1]:.6g})"
            typer.echo(f"{c['name']} = {c['value']:.6g} {c['unit']}{ci}")
        res = summary["result"]
        worst = max(abs(v) for v in res["residual_percent"])
        typer.echo(f"{res['method']}, {res['solves']} solves; largest residual {worst:.3g} % of its measurement; "
                   f"{res['message']}")
        _print_files(summary.get("files", {}))
    if not result.converged:
        raise typer.Exit(code=1)


@app.command()
def biphasic(
    sample: Path = typer.Argument(..., help="Biphasic sample test (TOML; keys in articular.fe.biphasic_spec, example docs/examples/biphasic_confined_creep.toml)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for history.csv, result.json and biphasic.png."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON on stdout (nothing else goes to stdout)."),
) -> None:
    """Confined or unconfined creep / stress relaxation of linear biphasic cartilage (mixed u–p FE).

    \b
    articular biphasic docs/examples/biphasic_confined_creep.toml --out DIR
    Step loads of the standard tests are compared with their closed forms (confined creep,
    Mow et al. 1980; unconfined relaxation, Armstrong et al. 1984) in result.json and the figure.

    Exit code 0: done; 1: a step did not settle or the result is flagged meaningless (files are
    written all the same); 2: bad input (the message names the file, table and key).
    """
    from articular.errors import ArticularError
    from articular.pipelines.biphasic import run_biphasic

    try:
        hist, summary = run_biphasic(sample, out_dir=out)
    except ArticularError as exc:
        _fail(exc)
        return
    _print_biphasic(summary, as_json)


def _print_biphasic(summary: dict, as_json: bool) -> None:
    """What ``articular biphasic`` (and ``indent`` with biphasic cartilage) prints; exit 1 when a step did not
    settle or the result is flagged meaningless (the files are written all the same)."""
    _print_biphasic_text(summary, as_json)
    if summary.get("converged") is False:
        raise typer.Exit(code=1)


def _print_biphasic_text(summary: dict, as_json: bool) -> None:
    _print_warnings(summary)
    if as_json:
        _print_json(summary)
        return
    f = summary["final"]
    for note in summary.get("notes", []):
        typer.echo(f"note: {note}", err=True)
    if summary["configuration"] in ("sphere", "sphere_plane_two_layers"):
        pk = summary["peak"]
        two = summary["configuration"] != "sphere"
        what = "two biphasic layers, sphere on plane" if two else "sphere on a biphasic layer"
        fls = (f"fluid load support up to {pk['fluid_load_support']:.3f} (tibial) / "
               f"{pk['femoral_fluid_load_support']:.3f} (femoral), {f['fluid_load_support']:.3f} / "
               f"{f['femoral_fluid_load_support']:.3f} at the end" if two else
               f"fluid load support up to {pk['fluid_load_support']:.3f}, {f['fluid_load_support']:.3f} at the end")
        typer.echo(f"{what} ({summary['control']} control): {summary['steps']} steps in "
                   f"{summary['wall_s']:.2f} s; peak force {pk['force_N']:.4g} N, "
                   f"{'approach' if two else 'depth'} {pk['depth_mm']:.4g} mm, "
                   f"contact pressure {pk['contact_pressure_MPa']:.4g} MPa at {pk['contact_pressure_time_s']:.4g} s, "
                   f"contact radius {pk['contact_radius_mm']:.4g} mm; {fls}")
        _print_files(summary.get("files", {}))
        return
    typer.echo(f"{summary['configuration']} {summary['mode']}: {summary['steps']} steps in {summary['wall_s']:.2f} s; "
               f"gel time {summary['gel_time_s']:.4g} s; at the end {f['platen_displacement_mm']:.5g} mm, "
               f"{f['platen_force_N']:.5g} N; peak fluid pressure {summary['peak']['fluid_pressure_MPa']:.4g} MPa, "
               f"peak fluid load support {summary['peak']['fluid_load_support']:.3f}")
    if "closed_form" in summary:
        c = summary["closed_form"]
        typer.echo(f"against the closed form ({c['name']}): largest difference "
                   f"{c['max_difference_after_1pc_gel_time_percent']:.3g} % of its final value after 1 % of the gel time")
    _print_files(summary.get("files", {}))


def _biphasic_indentation(spec: Path) -> bool:
    """Whether an indent TOML has biphasic cartilage (a file that cannot be read is left to the elastic path's
    messages)."""
    from articular.errors import ArticularError
    from articular.fe.biphasic_spec import is_biphasic_indentation
    from articular.io.toml_files import read_toml

    try:
        return is_biphasic_indentation(read_toml(spec, "indentation study"))
    except ArticularError:
        return False


def _indent_biphasic(spec: Path, *, out: Optional[Path], as_json: bool, batch: bool, convergence: bool,
                     engine: Optional[str], report: bool) -> None:
    """``articular indent`` of SPEC §5.3's sphere–plane with biphasic cartilage: one load history."""
    from articular.errors import ArticularError
    from articular.pipelines.biphasic import run_biphasic

    refused = [name for name, given in (("--convergence", convergence), ("--design/--sobol", batch),
                                        ("--engine calculix", engine == "calculix"), ("--report", report)) if given]
    if refused:
        raise typer.BadParameter(f"{', '.join(refused)}: not for biphasic cartilage ({spec} has law = \"biphasic\"); "
                                 "it runs one load history on articular's own u–p elements")
    try:
        _, summary = run_biphasic(spec, out_dir=out, command="articular indent")
    except ArticularError as exc:
        _fail(exc)
        return
    _print_biphasic(summary, as_json)


@app.command("knee-variability")
def knee_variability(
    out: Path = typer.Option(..., "--out", help="Folder for the tables, figures, summary.json and the stage-1 FE batches (DIR/stage1/, resumable)."),
    curves: Optional[str] = typer.Option(None, "--curves", help="Stage-1 force–indentation curves (CSV: group, curve, [status,] femoral_C10, femoral_C20, tibial_C10, tibial_C20, force_0.05mm_N … force_1.00mm_N), or 'packaged' for the curves shipped with articular (examples/data/knee_stage1_curves.csv, FE tier at the SPEC defaults). Without it stage 1 is computed with the FE tier (128 runs, minutes)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="tcp://HOST:PORT of a dask scheduler: run the stage-1 FE rows on its workers (checked before anything is computed)."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Local processes of the stage-1 FE batch (default: all cores)."),
    osim: Optional[Path] = typer.Option(None, "--osim", help="lenhart2015.osim (default: ../shared/data/jam_lenhart2015/lenhart2015.osim or $ARTICULAR_LENHART_OSIM)."),
    ligament_variants: int = typer.Option(32, "--ligament-variants", help="Stage-2 Sobol samples of the 20 ligament parameters (power of 2; SPEC 32)."),
    sobol_base: int = typer.Option(256, "--sobol-base", help="Saltelli base samples N of the sensitivity study (power of 2; N·26 models per set; 0 skips it)."),
    sobol_bounds: SobolBoundsOpt = typer.Option(SobolBoundsOpt.group, "--sobol-bounds", help="Yeoh bounds of the Saltelli sample: each group's box (one study per group) or their union."),
    stage1_samples: int = typer.Option(64, "--stage1-samples", help="FE Sobol samples per group when stage 1 is computed (power of 2; SPEC 64)."),
    seed: int = typer.Option(1, "--seed", help="Seed of the stage-2 ligament design."),
    stage1_seed: int = typer.Option(0, "--stage1-seed", help="Scrambling seed of both groups' FE Yeoh designs (the packaged curves: 0)."),
    sobol_seed: int = typer.Option(2, "--sobol-seed", help="Seed of the Saltelli sample (and of SALib's bootstrap)."),
    shift_mm: float = typer.Option(1.0, "--shift-mm", help="Attachment shift range ± (mm; SPEC 1.0)."),
    stiffness_percent: float = typer.Option(10.0, "--stiffness-percent", help="Ligament stiffness range ± (%; SPEC 10)."),
    no_figures: bool = typer.Option(False, "--no-figures", help="Skip the PNG figures."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout (nothing else goes to stdout)."),
    html_report: bool = typer.Option(False, "--report", help=REPORT_HELP),
) -> None:
    """Two-stage knee variability study (SPEC §8): FE contact curves × ligament variants → hybrid knees.

    \b
    Stage 1: 64 Yeoh samples × {healthy, OA} FE force–indentation curves (or --curves FILE,
             or --curves packaged). Stage 2: 32 ligament variants × every curve of a group =
             4096 hybrid planar knees, each ramped to −3.5 and +3.5 N·m from the neutral pose;
             the model's FE curve is the contact law of both condyles. Statistics per ligament
             variant and group (force at 1 mm, angle range, RDiff, CVs), Sobol indices of the
             24 inputs through an RBF surrogate of the FE curves.
    Writes DIR/results.csv (every model with its inputs and outputs), ramps.csv,
    variant_stats.csv, variant_table.csv, force_at_1mm.csv, sobol_indices.csv,
    sobol_models.csv, surrogate.json, summary.json and PNG figures.
    JSON keys: models, groups, wall_s, force_at_1mm_N, rdiff_percent, angle_cv_percent,
    range_deg, ligament_force_cv_percent, contact_force_cv_percent, sobol, surrogate,
    stage1, seeds, files. Exit code 2: bad input (message names the row / option).
    """
    from articular.errors import ArticularError
    from articular.io.tables import json_ready

    if workers is not None and workers < 1:
        raise typer.BadParameter(f"--workers must be ≥ 1, got {workers}")
    try:
        from articular.pipelines.knee_variability import run_knee_variability

        summary = run_knee_variability(
            out, curves=curves, osim=osim, workers=workers, scheduler=scheduler, stage1_samples=stage1_samples,
            stage1_seed=stage1_seed, ligament_variants=ligament_variants, ligament_seed=seed, shift_mm=shift_mm,
            stiffness=stiffness_percent / 100.0, sobol_base=sobol_base, sobol_bounds=sobol_bounds.value,
            sobol_seed=sobol_seed,
            figures=not no_figures, progress=None if as_json else (lambda msg: typer.echo(f"… {msg}", err=True)),
        )
    except ArticularError as exc:
        _fail(exc)
        return
    if html_report:
        _html_report(out, summary)
    if as_json:
        sys.stdout.write(json.dumps(json_ready(summary)) + "\n")
        return
    f = summary["force_at_1mm_N"]
    lines = [f"{summary['models']} hybrid knees ({summary['ligament_variants']} ligament variants × "
             f"{summary['groups']['healthy']['curves']} healthy + {summary['groups']['oa']['curves']} OA curves), "
             f"{summary['wall_s']['total']:.1f} s"]
    for g in ("healthy", "oa", "combined"):
        lines.append(f"  {g:8s} force at 1 mm {f[g]['mean']:.0f} ± {f[g]['sd']:.0f} N (CV {f[g]['cv_percent']:.1f} %); "
                     f"range {summary['range_deg'][g]:.2f}°, RDiff {summary['rdiff_percent'][g]:.2f} %, "
                     f"angle CV {summary['angle_cv_percent'][g]:.2f} %")
    if not summary["sobol"].get("skipped"):
        for s, tops in summary["sobol"]["top_input"].items():
            lines.append(f"  Sobol ({s}): " + ", ".join(f"{o} ← {p}" for o, p in tops.items()))
    lines.append(f"results in {out}/")
    typer.echo("\n".join(lines))


@app.command("report")
def report_cmd(
    results: Path = typer.Argument(..., help="A results folder written by an articular command (its --out)."),
    out: Optional[Path] = typer.Option(None, "--out", help="The HTML file (default RESULTS/report.html)."),
    title: Optional[str] = typer.Option(None, "--title", help="Page title."),
) -> None:
    """One self-contained HTML report of a results folder (no network needed to open it).

    \b
    Summary and warnings, provenance (articular and engine versions, inputs with SHA-256,
    parameters, timings), every PNG figure, every CSV table (downloadable), and a 3-D view of
    the per-face fields on the VTP surfaces: rotate, zoom, pick a face, step through frames.
    """
    from articular.errors import ArticularError, InputError
    from articular.io.output import check_output_dir
    from articular.reports.html import write_html_report

    try:
        if out is not None:
            if out.is_dir():
                raise InputError(f"--out {out}: is a folder; give the HTML file to write (e.g. {out / 'report.html'})")
            check_output_dir(out.parent, what="--out")
        path = write_html_report(results, out=out, title=title)
    except ArticularError as exc:
        _fail(exc)
        return
    typer.echo(str(path))


from articular.cli.study import app as study_app  # noqa: E402

app.add_typer(study_app, name="study")


def run() -> None:  # pragma: no cover - console entry point helper
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
