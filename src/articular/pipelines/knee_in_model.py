"""An imaged knee in a model's femur and tibia: the check against the model's bones, files, figure.

The registration itself is :func:`articular.musculoskeletal.knee_registration.register_knee`
(by the model's knee joint). Here it is checked against something independent — the model's
own bone meshes, where the model's geometry folder has them: the MRI bone, carried into the
body frame and scaled to the model bone's size (medial–lateral width of the condyles or the
plateau), is
refined onto the model's mesh by trimmed ICP, and the size of that correction and the
surface RMS are reported (generic display meshes are coarse: a few degrees and millimetres
are their resolution, not an error of the MRI). The bones are written in the body frames, in
metres, ready to attach to the model as ``<Mesh>`` geometry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from articular.errors import InputError
from articular.geometry.anatomical_frames import OPENSIM_BODY_HINTS, femur_frame, surface_disagreement
from articular.geometry.surface import Surface
from articular.musculoskeletal.knee_registration import KneeRegistration
from articular.musculoskeletal.model_knee import ModelKnee, body_meshes

MM_TO_M = 1e-3


def check_against_model_meshes(knee: ModelKnee, registration: KneeRegistration, femur: Surface,
                               tibia: Surface) -> tuple[dict, dict]:
    """ICP of the registered MRI bones onto the model's femur and tibia meshes.

    Returns
    -------
    meshes : dict
        ``femur`` / ``tibia``: the model's mesh in its body frame (mm, scale factors applied)
        or ``None`` when the model's geometry was not found.
    checks : dict
        Per bone: the mesh file, the size ratio model/MRI, the ICP correction
        (``icp_rotation_deg``, ``icp_translation_mm``) and ``surface_rms_mm``; or
        ``not_checked`` with the reason.
    """
    from articular.io.surfaces import read_surface

    meshes, checks = {}, {}
    for bone, body, surface, pose in (("femur", knee.femur_body, femur, registration.femur_to_model),
                                      ("tibia", knee.tibia_body, tibia, registration.tibia_to_model)):
        attached = body_meshes(knee.model, body)
        named = [m for m in attached if bone in m.name.lower()] or attached
        found = [m for m in named if m.path is not None]
        meshes[bone] = None
        if not found:
            names = ", ".join(m.name for m in named) or "none"
            checks[bone] = {"not_checked": f"no mesh file of {body} was found beside the model or in its Geometry "
                                           f"folder (attached: {names})"}
            continue
        mesh = found[0]
        model_bone = read_surface(mesh.path, units="m", name=f"{body} mesh {mesh.name}")
        model_bone = Surface(model_bone.vertices * mesh.scale, model_bone.faces, model_bone.name,
                             check=False).transformed(mesh.pose_mm)
        meshes[bone] = model_bone
        try:
            moved = surface.vertices @ pose[:3, :3].T + pose[:3, 3]
            ratio = _end_width_mm(model_bone.vertices, bone) / _end_width_mm(moved, bone)
            if bone == "femur":
                frame_pose = knee.femoral_frame.pose
            else:
                frame_pose = np.eye(4)
                frame_pose[:3, 3] = registration.tibia_offset_mm
            angle, shift, rms = surface_disagreement(surface, model_bone, pose, frame_pose, scale=ratio)
        except InputError as exc:
            checks[bone] = {"mesh": str(mesh.path), "not_checked": str(exc)}
            continue
        checks[bone] = {"mesh": str(mesh.path), "scale_factors": mesh.scale.tolist(),
                        "size_ratio_model_to_mri": float(ratio), "icp_rotation_deg": angle,
                        "icp_translation_mm": shift, "surface_rms_mm": rms}
        if bone == "femur":
            checks[bone].update(_mesh_femur_frame(model_bone, knee))
    return meshes, checks


def _mesh_femur_frame(model_bone: Surface, knee: ModelKnee) -> dict:
    """The model mesh's own femoral frame against the model's kinematic one (what explains the ICP).

    The model's knee centre is kinematic (its joint's mean helical axis); its display mesh's
    condyle centres need not lie on it — Delp's knee rolls, so its mean axis lies ~11 mm
    posterior to the mesh's posterior-condyle centres. The MRI femur is placed on the
    kinematic centre, so that the model's knee motion turns the MRI knee about its condyles.
    """
    sup, right = OPENSIM_BODY_HINTS
    try:
        own = femur_frame(model_bone, side=knee.side, superior_hint=sup, right_hint=right)
    except InputError as exc:
        return {"mesh_frame": f"not found: {exc}"}
    M = knee.femoral_frame
    d = M.axes.T @ np.asarray(own.fit["shaft_direction"])
    lateral = d[2] if knee.side == "right" else -d[2]
    return {
        "mesh_knee_center_in_model_frame_mm": (M.axes.T @ (own.origin_mm - M.origin_mm)).tolist(),
        "mesh_flexion_axis_angle_deg": float(np.degrees(np.arccos(np.clip(own.right @ M.right, -1, 1)))),
        "mesh_shaft_frontal_deg": float(np.degrees(np.arctan2(lateral, d[1]))),
        "mesh_shaft_sagittal_deg": float(np.degrees(np.arctan2(d[0], d[1]))),
    }


#: Depth (mm) from the articular end within which a bone's medial–lateral width is measured.
END_DEPTH_MM = {"femur": 25.0, "tibia": 15.0}


def _end_width_mm(points: np.ndarray, bone: str) -> float:
    """Medial–lateral width (along the body's z) of the condyles (femur) or the plateau (tibia).

    The size both an MRI and a model bone show the same way; the ratio scales the MRI bone
    to the model's before the ICP check (a generic model is another person's bone).
    """
    y = points[:, 1]
    near = y < y.min() + END_DEPTH_MM[bone] if bone == "femur" else y > y.max() - END_DEPTH_MM[bone]
    return float(np.ptp(points[near, 2]))


def knee_registration_summary(knee: ModelKnee, registration: KneeRegistration, checks: dict) -> dict:
    """The ``model`` block of ``knee_frames.json``."""
    return {
        "knee": knee.to_dict(),
        "registration": registration.to_dict(),
        "mesh_checks": checks,
        "method": (
            "femur: MRI knee centre on the model's knee centre (mean helical axis of the tibia over 0-90 deg of "
            "flexion, level with the tibia's origin), MRI condylar axis on the model's flexion axis, MRI shaft's "
            "sagittal projection on the model's mechanical axis (knee centre to hip centre); tibia: carried with "
            "the femur, placed in the tibia body by the model's pose at the scan's Grood-Suntay flexion"
        ),
        "units": "transforms map MRI mm to body mm; the written meshes are in metres in the body frames",
    }


def _write_in_body(path: Path, surface: Surface, pose: np.ndarray, fields: dict) -> str:
    """``surface`` moved into a body frame by ``pose`` (mm), written as VTP in metres (OpenSim's unit)."""
    from articular.io.surfaces import write_vtp

    moved = surface.transformed(pose)
    write_vtp(path, Surface(moved.vertices * MM_TO_M, moved.faces, moved.name, check=False), fields)
    return str(path)


def write_bones_in_model(folder: Path, knee: ModelKnee, registration: KneeRegistration, femur: Surface,
                         tibia: Surface) -> dict:
    """Write the MRI bones in the model's femur and tibia body frames (VTP, metres)."""
    return {f"{bone}_in_model": _write_in_body(folder / f"mri_{bone}_in_{body}.vtp", surface, pose, {})
            for bone, body, surface, pose in (("femur", knee.femur_body, femur, registration.femur_to_model),
                                              ("tibia", knee.tibia_body, tibia, registration.tibia_to_model))}


def write_cartilage_in_model(folder: Path, knee: ModelKnee, registration: KneeRegistration, geometry) -> dict:
    """Write the MRI's articular cartilage surfaces in the model's body frames (VTP, metres).

    ``geometry`` is a :class:`~articular.geometry.knee.KneeGeometry` of the same label map.
    The femoral surface goes into the femur body, the tibial one (both compartments) into the
    tibia body; each face carries ``thickness_mm`` (cartilage thickness, mm) and the tibial
    faces ``medial`` (1 medial, 0 lateral) — what a contact model of the knee needs.
    """
    return {f"{key}_in_model": _write_in_body(folder / f"mri_{key}_in_{body}.vtp", surface, pose, fields)
            for key, body, surface, fields, pose in (
                ("femoral_cartilage", knee.femur_body, geometry.femoral,
                 {"thickness_mm": geometry.femoral_thickness.thickness_mm}, registration.femur_to_model),
                ("tibial_cartilage", knee.tibia_body, geometry.tibial,
                 {"thickness_mm": geometry.tibial_thickness.thickness_mm,
                  "medial": (geometry.tibial_compartment == "medial").astype(np.int32)},
                 registration.tibia_to_model))}


def plot_knee_in_model(path: Path, knee: ModelKnee, registration: KneeRegistration, femur: Surface,
                       tibia: Surface, meshes: dict | None) -> Path:
    """Sagittal and frontal views of the registered MRI bones over the model's, in the femur body frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch

    P, _ = knee.tibia_pose_at(registration.scan_flexion_deg)
    shapes = []  # the model's meshes, drawn as filled projected triangles
    if meshes:
        if meshes.get("femur") is not None:
            shapes.append((meshes["femur"].triangles, "0.55", f"model {knee.femur_body} mesh"))
        if meshes.get("tibia") is not None:
            t = meshes["tibia"].triangles
            shapes.append((t @ P[:3, :3].T + P[:3, 3], "0.75", f"model {knee.tibia_body} mesh"))
    F = registration.femur_to_model
    layers = [(femur.vertices @ F[:3, :3].T + F[:3, 3], "tab:blue", "MRI femur"),
              (tibia.vertices @ F[:3, :3].T + F[:3, 3], "tab:red", "MRI tibia")]
    both = np.vstack([pts for pts, _, _ in layers])
    lo, hi = both.min(0) - 15.0, both.max(0) + 15.0
    c = knee.center_mm
    lateral = "right" if knee.side == "right" else "left"
    views = [("sagittal (seen from the right)", 0, 1, "posterior ← x → anterior (mm)"),
             ("frontal (seen from the front)", 2, 1, f"left ← z → right (mm); lateral is {lateral}")]
    fig, axs = plt.subplots(1, 2, figsize=(11, 6.5), constrained_layout=True)
    mech = knee.hip_center_mm - c
    mech /= np.linalg.norm(mech)
    for ax, (title, i, j, xlabel) in zip(axs, views):
        handles = []
        for tri, colour, label in shapes:
            ax.add_collection(PolyCollection(tri[:, :, [i, j]], facecolors=colour, edgecolors="none", alpha=0.35))
            handles.append(Patch(color=colour, alpha=0.35, label=label))
        for pts, colour, label in layers:
            sub = pts[:: max(1, len(pts) // 6000)]
            ax.scatter(sub[:, i], sub[:, j], s=0.4, c=colour, alpha=0.6, rasterized=True)
            handles.append(Patch(color=colour, label=label))
        ax.plot(c[i], c[j], "k+", ms=10, mew=2)
        ax.annotate("", xy=(c[i] + 60 * mech[i], c[j] + 60 * mech[j]), xytext=(c[i], c[j]),
                    arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.5})
        ax.text(c[i] + 62 * mech[i], c[j] + 62 * mech[j], "to hip", fontsize=8)
        if i == 2:
            a = knee.flexion_axis
            ax.plot([c[i] - 40 * a[i], c[i] + 40 * a[i]], [c[j] - 40 * a[j], c[j] + 40 * a[j]], "k--", lw=1)
        ax.set_xlim(lo[i], hi[i])
        ax.set_ylim(lo[j], hi[j])
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("inferior ← y → superior (mm)")
        x0, y0 = lo[i] + 5, lo[j] + 5
        ax.plot([x0, x0 + 10], [y0, y0], "k-", lw=3)
        ax.text(x0 + 5, y0 + 2, "10 mm", ha="center", va="bottom", fontsize=8)
    axs[0].legend(handles=handles + [Patch(color="k", label="+ model knee centre, -- flexion axis")],
                  loc="lower right", fontsize=7)
    r = registration
    fig.suptitle(f"MRI knee in {Path(knee.model).name} ({knee.femur_body} frame; tibia at {knee.coordinate} = "
                 f"{r.coordinate_deg:.1f}°, the scan's flexion {r.scan_flexion_deg:.1f}°)\n"
                 f"MRI shaft {r.femur_frontal_deg:+.1f}° from the mechanical axis (frontal, + lateral); "
                 f"tibial long axis {r.tibia_axis_deg:.1f}° from {knee.tibia_body} y", fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
