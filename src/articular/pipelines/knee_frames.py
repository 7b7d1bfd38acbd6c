"""Knee label map → anatomical frames of the femur and tibia, Grood–Suntay angles, a figure.

The first step of putting an MRI knee into a musculoskeletal model (issue #12): the frames
are found on the bone surfaces (:mod:`articular.geometry.anatomical_frames`) with the image's
patient frame (LPS or RAS) as the only hint, the tibial plateau centres from the tibial
cartilage compartments when they are labelled (medial by the fibula rule of
:mod:`articular.geometry.knee`), else from the bone.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from articular._threads import in_background
from articular.errors import InputError
from articular.geometry.anatomical_frames import (
    AnatomicalFrame,
    femur_frame,
    knee_angles,
    patient_frame_hints,
    tibia_frame,
)
from articular.geometry.knee import (
    FEMORAL_CARTILAGE,
    FEMUR,
    FIBULA,
    TIBIA,
    TIBIAL_CARTILAGE,
    _medial_by_fibula,
    label_centroid,
)
from articular.geometry.segmentation import check_labels, extract_label
from articular.io.tables import write_json

log = logging.getLogger(__name__)

#: Bones are decimated to this many faces before fitting (the fits need ~1 mm faces, not voxels).
BONE_FACES = 20_000


def knee_frames(
    label_map_path: str | Path,
    *,
    side: str,
    femur: int = FEMUR,
    tibia: int = TIBIA,
    tibial_cartilage: tuple[int, int] | None = TIBIAL_CARTILAGE,
    fibula: int | None = FIBULA,
    femoral_cartilage: int | None = FEMORAL_CARTILAGE,
    ligaments: str | Path | None = None,
    ligament_cartilage: str | Path | None = None,
    model: str | Path | None = None,
    joint: str | None = None,
    coordinate: str | None = None,
    out: str | Path | None = None,
) -> dict:
    """Find the femoral and tibial frames of a segmented knee and their relative pose.

    Parameters
    ----------
    label_map_path : str, Path or LabelMap
        (a label map already read is used as it is: the knee pipeline reads it once)
        NRRD (LPS) or NIfTI (RAS) label map.
    side : {"right", "left"}
        Which knee it is (the image header does not say).
    femur, tibia : int
        Bone labels.
    tibial_cartilage : (int, int) or None
        The two tibial cartilage compartment labels, for the plateau centres; ``None`` finds
        them on the bone. Which is medial is decided by the fibula (lateral).
    fibula : int or None
        Fibula label (needed with ``tibial_cartilage``).
    femoral_cartilage : int or None
        Femoral cartilage label: with a model and ``out``, the articular cartilage surfaces
        (:func:`~articular.geometry.knee.knee_from_label_map`, with per-face thickness) are
        written in the model's body frames too; ``None`` (or no tibial cartilage labels)
        skips them.
    ligaments : str, Path or None
        ``lenhart2015.osim`` (OpenSim-JAM): its tibiofemoral ligament bundles are carried onto
        this knee by the frames (:mod:`articular.multibody.ligament_mapping`), checked by the
        distance of each mapped end to the bones, and written to ``ligaments.csv``.
    ligament_cartilage : str, Path or None
        That model's tibial cartilage (default: ``lenhart2015-R-tibia-cartilage.stl`` beside it).
    model : str, Path or None
        An OpenSim model (needs the ``opensim`` extra): the knee is also registered into its
        femur and tibia bodies (:func:`~articular.musculoskeletal.knee_registration.register_knee`),
        checked against the model's bone meshes where they are found, and the bones are
        written in the body frames (metres, for OpenSim).
    joint, coordinate : str or None
        The model's knee joint and flexion coordinate (found by name when not given).
    out : str, Path or None
        Folder for ``knee_frames.json`` and ``knee_frames.png`` (and, with a model,
        ``knee_in_model.png`` and the bones in the model's body frames); checked before
        computing.

    Returns
    -------
    dict
        ``femur``, ``tibia`` (:meth:`AnatomicalFrame.to_dict`), ``knee_angles``
        (:class:`~articular.geometry.anatomical_frames.KneeAngles` as a dict), ``frame``
        (the image's patient frame), ``timings_s`` and ``files``; with a model, ``model``
        (the model's knee, the registration and its check against the model's meshes).
    """
    from articular.io.labelmap import read_label_map
    from articular.io.output import check_output_dir, prepare_output_dir

    if out is not None:
        check_output_dir(out)
    if ligaments is not None:
        ligaments = Path(ligaments)
        ligament_cartilage = Path(ligament_cartilage) if ligament_cartilage is not None else \
            ligaments.with_name("lenhart2015-R-tibia-cartilage.stl")
        for what, path in (("--ligaments", ligaments), ("--ligament-cartilage", ligament_cartilage)):
            if not path.is_file():
                raise InputError(f"{what} {path}: no such file (the ligaments need lenhart2015.osim and its "
                                 "tibial cartilage STL, e.g. ../shared/data/jam_lenhart2015/)")
    t0 = time.perf_counter()
    knee = None
    if model is not None:  # a bad model or joint is refused before the surfaces are built
        from articular.musculoskeletal.model_knee import model_knee

        knee = model_knee(model, side=side, joint=joint, coordinate=coordinate)
    lm = label_map_path if hasattr(label_map_path, "labels") else read_label_map(label_map_path)
    if lm is label_map_path:
        label_map_path = lm.path if lm.path is not None else "label map"
    needed = [femur, tibia] + (list(tibial_cartilage) + [fibula] if tibial_cartilage else [])
    with_cartilage = model is not None and out is not None and femoral_cartilage is not None and bool(tibial_cartilage)
    if with_cartilage:
        needed.append(femoral_cartilage)
    if tibial_cartilage and fibula is None:
        raise InputError("fibula: the medial tibial compartment is decided by the fibula; give its label, "
                         "or no tibial cartilage labels (plateau centres from the bone)")
    check_labels(lm, needed)
    sup, right = patient_frame_hints(lm.frame)
    tibia_bone = in_background(extract_label, lm, tibia, target_faces=BONE_FACES)   # beside the femur's
    bones = {femur: extract_label(lm, femur, target_faces=BONE_FACES).surface, tibia: tibia_bone.result().surface}
    t_surf = time.perf_counter()
    plateau = {}
    if tibial_cartilage:
        a, b = tibial_cartilage
        centroid = {lab: label_centroid(lm, lab) for lab in tibial_cartilage}
        medial = _medial_by_fibula(lm, fibula, a, b, centroid)
        lateral = b if medial == a else a
        plateau = {"medial_plateau_mm": centroid[medial], "lateral_plateau_mm": centroid[lateral]}
    F = femur_frame(bones[femur], side=side, superior_hint=sup, right_hint=right)
    T = tibia_frame(bones[tibia], side=side, superior_hint=sup, right_hint=right, **plateau)
    if fibula is not None and fibula in lm.present_labels():
        _check_side_by_fibula(lm, fibula, T, label_map_path)
    angles = knee_angles(F, T)
    t_fit = time.perf_counter()
    summary = {
        "label_map": str(label_map_path), "side": side, "frame": lm.frame,
        "convention": "x anterior, y superior, z towards the subject's right (OpenSim body frames); "
                      "coordinates in mm in the label map's patient frame",
        "femur": F.to_dict(), "tibia": T.to_dict(), "knee_angles": angles.to_dict(),
        "timings_s": {"surfaces": t_surf - t0, "frames": t_fit - t_surf},
        "files": {},
    }
    mapping = None
    if ligaments is not None:
        from articular.multibody.ligament_mapping import map_lenhart_ligaments

        mapping = map_lenhart_ligaments(ligaments, ligament_cartilage, F, T)
        others = [extract_label(lm, fibula, target_faces=BONE_FACES).surface] \
            if fibula is not None and fibula in lm.present_labels() else []
        summary["ligaments"] = _ligament_summary(mapping, bones[femur], [bones[tibia], *others], ligaments)
    registration = model_meshes = None
    if knee is not None:
        from articular.musculoskeletal.knee_registration import register_knee
        from articular.pipelines.knee_in_model import check_against_model_meshes, knee_registration_summary

        registration = register_knee(F, T, knee)
        model_meshes, checks = check_against_model_meshes(knee, registration, bones[femur], bones[tibia])
        summary["model"] = knee_registration_summary(knee, registration, checks)
        summary["timings_s"]["model"] = time.perf_counter() - t_fit
    if out is not None:
        folder = prepare_output_dir(out)
        if mapping is not None:
            from articular.io.tables import write_csv

            summary["files"]["ligaments_csv"] = str(write_csv(folder / "ligaments.csv", mapping.to_rows()))
        if knee is not None:
            from articular.pipelines.knee_in_model import plot_knee_in_model, write_bones_in_model

            summary["files"].update(write_bones_in_model(folder, knee, registration, bones[femur], bones[tibia]))
            if with_cartilage:
                from articular.geometry.knee import knee_from_label_map
                from articular.pipelines.knee_in_model import write_cartilage_in_model

                t_cart = time.perf_counter()
                geometry = knee_from_label_map(lm, femoral_cartilage=femoral_cartilage,
                                               tibial_cartilage=tuple(tibial_cartilage), femur=femur, tibia=tibia,
                                               fibula=fibula)
                summary["files"].update(write_cartilage_in_model(folder, knee, registration, geometry))
                summary["timings_s"]["cartilage"] = time.perf_counter() - t_cart
            summary["files"]["model_figure"] = str(plot_knee_in_model(
                folder / "knee_in_model.png", knee, registration, bones[femur], bones[tibia], model_meshes))
        summary["files"]["figure"] = str(plot_knee_frames(folder / "knee_frames.png", bones[femur], bones[tibia], F, T,
                                                          angles.to_dict(), mapping))
        path = folder / "knee_frames.json"
        summary["files"]["json"] = str(path)
        write_json(path, summary)
    return summary


def _ligament_summary(mapping, femur_bone, tibial_bones, source) -> dict:
    """The ``ligaments`` block of ``knee_frames.json``: how they were mapped, how well they sit."""
    from articular.multibody.ligament_mapping import attachment_distances

    d_f, d_t = attachment_distances(mapping, femur_bone, tibial_bones)
    families = {}
    for name, bundles in mapping.families().items():
        strain = np.array([b.strain for b in bundles])
        ref = np.array([b.reference_strain for b in bundles])
        families[name] = {"bundles": len(bundles), "strain_as_scanned_mean": float(strain.mean()),
                          "reference_strain_mean": float(ref.mean()),
                          "stiffness_N": float(sum(b.stiffness_N for b in bundles))}
    return {
        "source": str(source), "method": mapping.method, "scale": mapping.scale,
        "plateau_width_mm": {"source": mapping.source_plateau_width_mm, "target": mapping.target_plateau_width_mm},
        "attachment_to_bone_mm": {"femoral_median": float(np.median(d_f)), "femoral_max": float(d_f.max()),
                                  "tibial_median": float(np.median(d_t)), "tibial_max": float(d_t.max())},
        "families": families, "not_mapped": list(mapping.skipped),
    }


def read_knee_frame(path: str | Path, bone: str = "tibia") -> AnatomicalFrame:
    """One bone's frame from a ``knee_frames.json`` written by :func:`knee_frames`.

    Raises
    ------
    InputError
        The file is missing or not JSON, or holds no such bone, or its axes are not a frame.
    """
    p = Path(path)
    if bone not in ("femur", "tibia"):
        raise InputError(f"{p}: the frame is the femur's or the tibia's, not {bone!r} (write FILE:femur or FILE:tibia)")
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"{p}: no such file; write it with articular knee-frames LABELMAP --side … --out DIR") from None
    except OSError as exc:  # a folder, an unreadable file
        raise InputError(f"{p}: cannot be read as a knee_frames.json ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not a knee_frames.json (not JSON: {exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get(bone), dict):
        raise InputError(f"{p}: no {bone!r} frame in this file; is it a knee_frames.json of articular knee-frames?")
    return AnatomicalFrame.from_dict(data[bone], name=f"{p} [{bone}]")


def _check_side_by_fibula(lm, fibula: int, T: AnatomicalFrame, path) -> None:
    """The fibula is lateral: on the right of a right tibia, on the left of a left one."""
    offset = float((label_centroid(lm, fibula) - T.origin_mm) @ T.lateral)
    if offset <= 0:
        other = "left" if T.side == "right" else "right"
        raise InputError(
            f"{path}: the fibula (label {fibula}) lies {-offset:.0f} mm on the medial side of a {T.side} tibia in the "
            f"image's {lm.frame} frame; this looks like a {other} knee — pass --side {other}, or check the header's "
            "space/direction"
        )


def plot_knee_frames(path: Path, femur_bone, tibia_bone, F: AnatomicalFrame, T: AnatomicalFrame,
                     angles: dict, mapping=None) -> Path:
    """Sagittal and frontal views of both bones in the femoral frame, with the axes found (and
    the mapped ligament bundles, when given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    inv = np.linalg.inv(F.pose)
    to_f = lambda p: p @ inv[:3, :3].T + inv[:3, 3]
    views = [("sagittal (seen from the right)", 0, 1, "anterior (mm)", "posterior", "anterior"),
             ("frontal (seen from the front)", 2, 1, "right (mm)", "left", "right")]
    fig, axs = plt.subplots(1, 2, figsize=(11, 6), constrained_layout=True)
    for ax, (title, i, j, xlabel, neg, pos) in zip(axs, views):
        for bone, colour in ((femur_bone, "0.55"), (tibia_bone, "0.75")):
            p = to_f(bone.vertices[:: max(1, len(bone.vertices) // 6000)])
            ax.scatter(p[:, i], p[:, j], s=0.3, c=colour, rasterized=True)
        for frame, colour in ((F, "tab:blue"), (T, "tab:red")):
            o = to_f(frame.origin_mm[None])[0]
            for k, name in enumerate("xyz"):
                d = inv[:3, :3] @ frame.axes[:, k]
                ax.annotate("", xy=(o[i] + 25 * d[i], o[j] + 25 * d[j]), xytext=(o[i], o[j]),
                            arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.5})
            ax.plot(o[i], o[j], "o", color=colour, ms=4)
        if mapping is not None:
            colours = {"ACL": "tab:green", "PCL": "tab:purple", "MCL": "tab:orange", "LCL": "tab:brown"}
            for b in mapping.bundles:
                ends = to_f(np.array([b.femoral_mm, b.tibial_mm]))
                colour = next((c for k, c in colours.items() if b.family.startswith(k)), "0.3")
                ax.plot(ends[:, i], ends[:, j], "-", color=colour, lw=0.8)
            if i == 0:
                from matplotlib.lines import Line2D

                ax.legend(handles=[Line2D([], [], color=c, label=k) for k, c in colours.items()]
                          + [Line2D([], [], color="0.3", label="capsule, PFL, deep MCL")],
                          loc="upper right", fontsize=7, title="Lenhart 2015 bundles", title_fontsize=7)
        for key in ("medial_condyle_center", "lateral_condyle_center"):
            c = to_f(np.asarray(F.landmarks_mm[key])[None])[0]
            ax.plot(c[i], c[j], "+", color="tab:blue", ms=8)
        ax.set_title(title)
        ax.set_xlabel(f"{xlabel}: {neg} ← → {pos}")
        ax.set_ylabel("superior (mm)")
        ax.set_aspect("equal")
        # 10 mm scale bar
        x0, _ = ax.get_xlim()
        y0, _ = ax.get_ylim()
        ax.plot([x0 + 5, x0 + 15], [y0 + 5, y0 + 5], "k-", lw=3)
        ax.text(x0 + 10, y0 + 7, "10 mm", ha="center", va="bottom", fontsize=8)
    fig.suptitle(f"{F.side} knee: femoral frame (blue), tibial frame (red); flexion {angles['flexion_deg']:.1f}°, "
                 f"adduction {angles['adduction_deg']:.1f}°, internal rotation {angles['internal_rotation_deg']:.1f}°")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
