"""One contact analysis from files: read, orient, thickness, evaluate or solve, write."""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from articular.io.output import check_output_dir
from articular.io.provenance import provenance
from articular.contact.ef import ElasticFoundation, Layer, check_deformable, check_max_normal_angle
from articular.contact.equilibrium import HeldLoadWarning, solve_equilibrium
from articular.contact.laws import CrushedLayerWarning, Law, Layering
from articular.contact.metrics import plane_regions, regional_metrics, surface_metrics
from articular.contact.orientation import oriented_towards
from articular._validate import as_array
from articular.errors import InputError, NoContactError
from articular.geometry.anatomical_frames import AnatomicalFrame
from articular.geometry.surface import Surface
from articular.geometry.transforms import translation

log = logging.getLogger(__name__)


def _thickness(surface: Surface, bone_path, uniform_mm, units, what: str, to_frame: np.ndarray | None = None
               ) -> tuple[Surface, np.ndarray | float, dict]:
    """Articular surface and its thickness (per face from a bone, or uniform)."""
    info: dict = {}
    if bone_path is not None:
        from articular.geometry.cartilage import split_layers, thickness_from_surface
        from articular.io.surfaces import read_surface

        bone = read_surface(bone_path, units=units)
        if to_frame is not None:
            bone = bone.transformed(to_frame)
        if surface.is_closed:
            surface = split_layers(surface, bone).articular
            info["split_from_closed_volume"] = True
        th = thickness_from_surface(surface, bone)
        info.update(
            thickness_source=str(bone_path),
            faces_without_thickness=int(np.count_nonzero(th.missing)),
            thickness_mean_mm=float(np.average(th.thickness_mm, weights=surface.areas)),
        )
        return surface, th.thickness_mm, info
    if uniform_mm is None:
        raise InputError(
            f"{surface.name}: no thickness for its deformable layer; give --thickness-{what} MM "
            f"(uniform) or --bone-{what} FILE (per face from the bone), or make it rigid (--rigid-{what})"
        )
    if not uniform_mm > 0:
        raise InputError(f"--thickness-{what}: must be > 0 mm, got {uniform_mm}")
    check_deformable(surface, what="cartilage")
    info["thickness_mean_mm"] = float(uniform_mm)
    return surface, float(uniform_mm), info


def analyse_contact(
    path_a: str | Path,
    path_b: str | Path,
    *,
    units: str = "mm",
    rigid_a: bool = False,
    rigid_b: bool = False,
    thickness_a_mm: float | None = None,
    thickness_b_mm: float | None = None,
    bone_a: str | Path | None = None,
    bone_b: str | Path | None = None,
    modulus_a_MPa: float = 10.0,
    modulus_b_MPa: float = 10.0,
    poisson_a: float = 0.45,
    poisson_b: float = 0.45,
    law: Law = "linear",
    layering: Layering = "series",
    translate_a_mm: Sequence[float] | None = None,
    load_a_N: Sequence[float] | None = None,
    free_translations: Sequence[bool] = (True, True, True),
    max_proximity_mm: float | None = None,
    max_normal_angle_deg: float = 90.0,
    region_plane=None,
    orient: bool = True,
    frame: AnatomicalFrame | None = None,
    out_dir: str | Path | None = None,
) -> dict:
    """Analyse the EF contact of two surface files; see :mod:`articular.cli.main` for the keys.

    Parameters
    ----------
    path_a, path_b : path
        Surfaces; A is the body that is translated or loaded, B is fixed.
    units : {"mm", "m"}
        Unit of the files (and of bone files).
    rigid_a, rigid_b : bool
        Make a surface rigid (no layer). Not both.
    thickness_a_mm, thickness_b_mm : float, mm
        Uniform thickness of each deformable layer ...
    bone_a, bone_b : path
        ... or per-face thickness from the bone under it.
    modulus_a_MPa, modulus_b_MPa : float, MPa
    poisson_a, poisson_b : float
    law, layering : str
        Pressure law and treatment of two layers.
    translate_a_mm : (3,) float, mm
        Evaluate with A moved by this translation (no solve).
    load_a_N : (3,) float, N
        Solve A's translation under this load instead.
    free_translations : 3 bools
    max_proximity_mm : float, mm
    max_normal_angle_deg : float, degrees
        The EF's facing rule (:class:`~articular.contact.ef.ElasticFoundation`): a ray's hit counts
        where the opposing face is turned within this angle (90: any facing face). On MRI knees,
        45° keeps steep walls — the eminence's slope, meniscus horns — from pressing obliquely
        (the knee pipeline's setting; docs/knee_secondary_kinematics.md).
    region_plane : ((3,), (3,)) point and normal, mm
        Split B's metrics into the two half-spaces of this plane.
    orient : bool
        Flip open surfaces whose normals face away from the other surface.
    frame : AnatomicalFrame, optional
        A bone's anatomical frame in the files' coordinates (e.g. the tibia of
        ``knee_frames.json``). The surfaces are then analysed in that frame's own coordinates
        — x anterior, y superior, z right — and ``translate_a_mm``, ``load_a_N``,
        ``free_translations``, ``region_plane`` and every output vector (forces, centres of
        pressure, VTP files) are in them; ``report["coordinates"]`` says so.
    out_dir : path, optional
        Write VTP, CSV, JSON and PNG here.
    """
    from articular.io.surfaces import read_surface

    if out_dir is not None:  # before reading or computing anything
        out_abs = check_output_dir(out_dir)
        outputs = {out_abs / n for n in ("surface_a.vtp", "surface_b.vtp", "metrics.csv", "summary.json",
                                         "pressure.png", "thickness.png")}
        clash = [str(p) for p in (path_a, path_b, bone_a, bone_b)
                 if p is not None and Path(p).expanduser().absolute() in outputs]
        if clash:
            raise InputError(f"--out {out_abs}: writing the results there would overwrite the input(s) {clash}; "
                             "choose another --out folder")
    t0 = time.perf_counter()
    if region_plane is not None:
        as_array(region_plane[0], name="--region-plane point", shape=(3,))
        normal = as_array(region_plane[1], name="--region-plane normal", shape=(3,))
        if not np.linalg.norm(normal) > 0:
            raise InputError("--region-plane: the normal (last three numbers) must not be zero")
    check_max_normal_angle(max_normal_angle_deg)   # before the surfaces are read
    if rigid_a and rigid_b:
        raise InputError("--rigid-a and --rigid-b together: at least one surface needs a deformable layer")
    sa = read_surface(path_a, units=units)  # type: ignore[arg-type]
    sb = read_surface(path_b, units=units)  # type: ignore[arg-type]
    to_frame = None
    if frame is not None:  # everything from here on in the bone's anatomical coordinates
        to_frame = np.linalg.inv(frame.pose)
        sa, sb = sa.transformed(to_frame), sb.transformed(to_frame)  # the region plane is given in the frame
    info: dict = {"a": {"file": str(path_a)}, "b": {"file": str(path_b)}}
    layer_a = layer_b = None
    if not rigid_a:
        sa, ha, extra = _thickness(sa, bone_a, thickness_a_mm, units, "a", to_frame)
        info["a"].update(extra)
    if not rigid_b:
        sb, hb, extra = _thickness(sb, bone_b, thickness_b_mm, units, "b", to_frame)
        info["b"].update(extra)
    if orient:
        sa, fa = oriented_towards(sa, sb)
        sb, fb = oriented_towards(sb, sa)
        info["a"]["normals_flipped"], info["b"]["normals_flipped"] = fa, fb
    if not rigid_a:
        layer_a = Layer(ha, modulus_a_MPa, poisson_a)
    if not rigid_b:
        layer_b = Layer(hb, modulus_b_MPa, poisson_b)
    info["a"]["faces"], info["b"]["faces"] = sa.n_faces, sb.n_faces
    model = ElasticFoundation(sa, sb, layer_a=layer_a, layer_b=layer_b, law=law, layering=layering,
                              max_proximity_mm=max_proximity_mm, max_normal_angle_deg=max_normal_angle_deg)
    report: dict = {"coordinates": _coordinates(frame)}
    warnings_out: list[str] = []
    for tag in "ab":
        missing = info[tag].get("faces_without_thickness", 0)
        if missing:
            n = info[tag].get("faces", sa.n_faces if tag == "a" else sb.n_faces)
            warnings_out.append(
                f"surface {tag}: {missing} of {n} faces found no bone along their normal (--bone-{tag}); their "
                "thickness is filled from neighbouring faces — check that the bone lies under the cartilage")
        mean = info[tag].get("thickness_mean_mm")
        if "thickness_source" in info[tag] and mean is not None and mean < 0.2:
            warnings_out.append(f"surface {tag}: the thickness from --bone-{tag} averages {mean:.3g} mm, below any "
                                "cartilage layer (finger ≈ 0.4–0.8 mm): is the bone file the cartilage itself?")
    with warnings.catch_warnings(record=True) as recorded:  # the solver's warnings go to the report's
        warnings.simplefilter("always", CrushedLayerWarning)
        warnings.simplefilter("always", HeldLoadWarning)
        if load_a_N is not None:
            res = solve_equilibrium(model, load_a_N, free_translations=free_translations)
            state, pose = res.state, res.pose_a
            report.update(pose=pose, translation_mm=pose[:3, 3], iterations=res.iterations, residual_N=res.residual_N,
                          support_force_N=res.support_force_N)
        else:
            pose = translation(translate_a_mm if translate_a_mm is not None else [0.0, 0.0, 0.0])
            state = model.evaluate(pose)
            if not np.any(state.b.pressure_MPa > 0) and not np.any(state.a.pressure_MPa > 0):
                raise NoContactError(
                    f"{sa.name} and {sb.name} do not touch at this pose (no overlap within "
                    f"{model.max_proximity_mm:g} mm): check units, frames and --translate-a, or solve "
                    "with --load-a"
                )
    for w in recorded:
        if issubclass(w.category, CrushedLayerWarning):
            warnings_out.append(f"{w.message}: the overlap reaches the layer thickness, so these pressures are "
                                "capped, not computed — the pose or the load is beyond what the layer can take")
        elif issubclass(w.category, HeldLoadWarning):
            warnings_out.append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    mb, ma = surface_metrics(state.b), surface_metrics(state.a)
    top = mb.to_dict()
    for k in ("force_N", "contact_area_mm2", "contact_area_percent", "peak_pressure_MPa", "peak_pressure_2mm2_MPa",
              "peak_location_mm",
              "mean_pressure_MPa", "mean_pressure_arithmetic_MPa", "center_of_pressure_mm", "max_depth_mm"):
        report[k] = top[k]
    report["surfaces"] = {"a": {**info["a"], **ma.to_dict()}, "b": {**info["b"], **mb.to_dict()}}
    report["model"] = {"law": law, "layering": layering, "rigid_a": rigid_a, "rigid_b": rigid_b,
                       "modulus_MPa": {"a": None if rigid_a else modulus_a_MPa, "b": None if rigid_b else modulus_b_MPa},
                       "poisson": {"a": None if rigid_a else poisson_a, "b": None if rigid_b else poisson_b},
                       "max_proximity_mm": model.max_proximity_mm, "max_normal_angle_deg": model.max_normal_angle_deg}
    if region_plane is not None:
        labels = plane_regions(state.b.centroids_mm, region_plane[0], region_plane[1])
        regions = regional_metrics(state.b, labels, {0: "negative_side", 1: "positive_side"})
        report["regions"] = {k: v.to_dict() for k, v in regions.items()}
    report["warnings"] = warnings_out
    report["provenance"] = provenance(
        command="articular contact", inputs={"surface_a": path_a, "surface_b": path_b, "bone_a": bone_a, "bone_b": bone_b},
        parameters={"units": units, "rigid_a": rigid_a, "rigid_b": rigid_b, "thickness_a_mm": thickness_a_mm,
                    "thickness_b_mm": thickness_b_mm, "modulus_a_MPa": modulus_a_MPa, "modulus_b_MPa": modulus_b_MPa,
                    "poisson_a": poisson_a, "poisson_b": poisson_b, "law": law, "layering": layering,
                    "translate_a_mm": translate_a_mm, "load_a_N": load_a_N, "free_translations": free_translations,
                    "max_proximity_mm": max_proximity_mm, "max_normal_angle_deg": max_normal_angle_deg,
                    "region_plane": region_plane, "orient": orient,
                    "frame": None if frame is None else frame.to_dict()})
    for w in warnings_out:  # returned in report["warnings"] (the CLI prints them once): the log keeps a trace
        log.info(w)
    if out_dir is not None:
        report["files"] = write_contact_outputs(Path(out_dir), state, report)
    report["wall_s"] = time.perf_counter() - t0
    return report


def _coordinates(frame: AnatomicalFrame | None) -> dict:
    """What the report's vectors are expressed in."""
    if frame is None:
        return {"frame": "the input files' coordinates", "units": "mm, N"}
    lateral = "+z" if frame.side == "right" else "-z"
    return {"frame": f"{frame.side} {frame.bone}'s anatomical frame ({frame.source})",
            "axes": f"x anterior, y superior, z right (lateral is {lateral})", "units": "mm, N",
            "frame_pose_in_files": frame.pose.tolist()}


def write_contact_outputs(out: Path, state, report: dict) -> dict:
    """VTP per surface, metrics CSV, JSON and PNG pressure/thickness maps."""
    from articular.io.surfaces import write_vtp
    from articular.io.tables import write_csv, write_json
    from articular.reports.figures import surface_maps_png

    out.mkdir(parents=True, exist_ok=True)
    files: dict = {}
    panels, thick = [], []
    for tag, fr in (("a", state.a), ("b", state.b)):
        posed = fr.surface.transformed(fr.pose)
        files[f"vtp_{tag}"] = write_vtp(out / f"surface_{tag}.vtp", posed, {
            "pressure_MPa": fr.pressure_MPa, "depth_mm": fr.depth_mm, "thickness_mm": fr.thickness_mm})
        view = -np.average(fr.normals, axis=0, weights=fr.areas_mm2 * (1.0 + fr.pressure_MPa))
        if np.linalg.norm(view) < 1e-9:
            view = np.array([0.0, 0.0, -1.0])
        up = np.array([0.0, 0.0, 1.0]) if abs(view[2]) < 0.9 * np.linalg.norm(view) else np.array([0.0, 1.0, 0.0])
        panels.append(dict(surface=posed, values=fr.pressure_MPa, view_dir=view, up=up, label="pressure (MPa)",
                           title=f"{tag.upper()}: {fr.surface.name}", marker=report["surfaces"][tag]["peak_location_mm"]))
        if np.all(np.isfinite(fr.thickness_mm)):
            thick.append(dict(surface=posed, values=fr.thickness_mm, view_dir=view, up=up, label="thickness (mm)",
                              title=f"{tag.upper()}: {fr.surface.name}", cmap="viridis"))
    files["pressure_png"] = surface_maps_png(out / "pressure.png", panels, title="Contact pressure")
    if thick:
        files["thickness_png"] = surface_maps_png(out / "thickness.png", thick, title="Layer thickness")
    rows = {"surface": np.array(["a", "b"])}
    for key in ("contact_area_mm2", "contact_area_percent", "mean_pressure_MPa", "mean_pressure_arithmetic_MPa",
                "peak_pressure_MPa", "peak_pressure_2mm2_MPa", "max_depth_mm", "contact_faces"):
        rows[key] = np.array([report["surfaces"][s][key] for s in "ab"])
    for i, ax in enumerate("xyz"):
        rows[f"force_{ax}_N"] = np.array([report["surfaces"][s]["force_N"][i] for s in "ab"])
    files["metrics_csv"] = write_csv(out / "metrics.csv", rows)
    files["summary_json"] = out / "summary.json"
    write_json(files["summary_json"], {**report, "files": {k: str(v) for k, v in files.items()}})
    return {k: str(v) for k, v in files.items()}
