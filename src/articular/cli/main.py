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
import sys
from enum import Enum
from pathlib import Path
from typing import Optional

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
    return v


def _fail(exc: Exception) -> None:
    typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=2)


@app.callback()
def _main(verbose: bool = typer.Option(False, "--verbose", "-v", help="Log progress and conversions.")) -> None:
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s: %(message)s")


@app.command()
def example(
    out: Path = typer.Option(Path("results/hip_gait"), "--out", help="Folder for results and pictures."),
    frames: int = typer.Option(101, help="Frames over the walking cycle."),
    body_mass: float = typer.Option(75.0, help="Body mass (kg)."),
    modulus: float = typer.Option(10.0, help="Cartilage Young's modulus (MPa)."),
    poisson: float = typer.Option(0.45, help="Cartilage Poisson's ratio."),
    law: LawOpt = typer.Option(LawOpt.log, help="EF pressure law."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Built-in example: a parametric hip through a walking cycle, force-controlled EF."""
    from rich.progress import Progress

    from articular.errors import ArticularError
    from articular.examples.hip_gait import run_hip_gait

    try:
        with Progress(transient=True, disable=as_json) as bar:
            task = bar.add_task("solving frames", total=frames)
            summary = run_hip_gait(
                out, n_frames=frames, body_mass_kg=body_mass, modulus_MPa=modulus, poisson=poisson,
                law=law.value, progress=lambda done, total: bar.update(task, completed=done),
            )
    except ArticularError as exc:
        _fail(exc)
    if as_json:
        from articular.reports.export import json_ready

        typer.echo(json.dumps(json_ready(summary), indent=2))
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
    translate_a: Optional[str] = typer.Option(None, help="X,Y,Z (mm): move A rigidly, then evaluate (no solve)."),
    load_a: Optional[str] = typer.Option(None, help="FX,FY,FZ (N): load on A; solve A's translation for equilibrium."),
    free: str = typer.Option("xyz", help="Free translations of A when solving (any of x, y, z)."),
    max_proximity: Optional[float] = typer.Option(None, help="Largest accepted overlap depth (mm)."),
    region_plane: Optional[str] = typer.Option(None, help="PX,PY,PZ,NX,NY,NZ: split B's metrics by this plane (mm)."),
    orient: bool = typer.Option(True, help="Flip normals of open surfaces that face away from the other surface."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for VTP, CSV, JSON and PNG outputs."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
) -> None:
    """Analyse one contact between two surfaces: evaluate at a pose, or solve for a load."""
    from articular.pipelines.contact_analysis import analyse_contact
    from articular.errors import ArticularError

    if translate_a and load_a:
        raise typer.BadParameter("give either --translate-a (evaluate) or --load-a (solve), not both")
    plane = None
    if region_plane is not None:
        try:
            vals = [float(x) for x in region_plane.split(",")]
            assert len(vals) == 6
        except (ValueError, AssertionError):
            raise typer.BadParameter(f"--region-plane: expected six numbers PX,PY,PZ,NX,NY,NZ, got {region_plane!r}")
        plane = (vals[:3], vals[3:])
    bad = set(free) - set("xyz")
    if bad or not free:
        raise typer.BadParameter(f"--free: use letters from 'xyz', got {free!r}")
    try:
        report = analyse_contact(
            surface_a, surface_b, units=units.value, rigid_a=rigid_a, rigid_b=rigid_b,
            thickness_a_mm=thickness_a, thickness_b_mm=thickness_b, bone_a=bone_a, bone_b=bone_b,
            modulus_a_MPa=modulus_a if modulus_a is not None else modulus,
            modulus_b_MPa=modulus_b if modulus_b is not None else modulus,
            poisson_a=poisson_a if poisson_a is not None else poisson,
            poisson_b=poisson_b if poisson_b is not None else poisson,
            law=law.value, layering=layers.value,
            translate_a_mm=_vec3(translate_a, "--translate-a"), load_a_N=_vec3(load_a, "--load-a"),
            free_translations=tuple(c in free for c in "xyz"), max_proximity_mm=max_proximity,
            region_plane=plane, orient=orient, out_dir=out,
        )
    except ArticularError as exc:
        _fail(exc)
    from articular.reports.export import json_ready

    if as_json:
        typer.echo(json.dumps(json_ready(report), indent=2))
        return
    f = report["force_N"]
    typer.echo(
        f"force on B: ({f[0]:.1f}, {f[1]:.1f}, {f[2]:.1f}) N; contact area {report['contact_area_mm2']:.1f} mm² "
        f"({report['contact_area_percent']:.1f} %); peak pressure {report['peak_pressure_MPa']:.3f} MPa; "
        f"mean {report['mean_pressure_MPa']:.3f} MPa"
    )
    if "iterations" in report:
        typer.echo(f"equilibrium in {report['iterations']} evaluations, residual {report['residual_N']:.2e} N")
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
    from articular.geometry.segmentation import extract_label
    from articular.io.labelmap import read_label_map

    rows = []
    try:
        lm = read_label_map(label_map)
        out.mkdir(parents=True, exist_ok=True)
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


def run() -> None:  # pragma: no cover - console entry point helper
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
