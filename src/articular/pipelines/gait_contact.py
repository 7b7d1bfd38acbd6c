"""Cartilage contact through a motion: EF equilibrium of a joint at every frame (SPEC §4).

At every frame the child body (femur) is posed relative to the parent (pelvis) by the joint
rotation from inverse kinematics, about the joint centre; then the secondary translations of
the femoral head are solved force-controlled so that the elastic-foundation contact carries the
joint reaction force ("COMAK-style" secondary coordinates). The translations are low-pass
filtered afterwards (4 Hz by default) and reported next to the raw ones; contact results are
those of the equilibrium at each frame, so every frame balances its load (its residual is
reported and checked).

Frames and units: everything in the parent (pelvis) body frame, mm, N, MPa, s. The joint
reaction enters as the force *on the femur* from the pelvis (OpenSim's JointReaction on the
child body, expressed in the parent frame); the contact must balance it, so the load that
pushes the head into the acetabulum is its negative.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from articular.contact.ef import ElasticFoundation, Layer
from articular.contact.equilibrium import EquilibriumResult, solve_motion
from articular.contact.laws import Law
from articular.contact.metrics import plane_regions, regional_metrics, surface_metrics
from articular.errors import InputError
from articular.geometry.hip import HipGeometry, parametric_hip
from articular.geometry.surface import Surface
from articular.musculoskeletal.body_poses import JointMotion
from articular.musculoskeletal.signals import lowpass

#: Default cut-off of the secondary-translation filter (Hz).
TRANSLATION_CUTOFF_HZ = 4.0


@dataclass(frozen=True)
class JointSurfaces:
    """User cartilage surfaces of a joint, each in its own body frame (mm).

    Attributes
    ----------
    child, parent : Surface
        Articular surfaces registered to the child (femur) and parent (pelvis) body frames,
        normals towards the opposing surface.
    child_thickness_mm, parent_thickness_mm : float or (m,) float
        Cartilage thickness (mm).
    registration : dict
        Registration report per surface (method, RMS and max error in mm).
    """

    child: Surface
    parent: Surface
    child_thickness_mm: np.ndarray | float
    parent_thickness_mm: np.ndarray | float
    registration: dict = field(default_factory=dict)


@dataclass
class GaitContactResult:
    """Contact over the frames of a motion (pelvis frame).

    Attributes
    ----------
    time_s : (n,) float
    columns : dict of str to (n,) float
        Per-frame series with units in the names: load, contact force (N, BW), contact area
        (mm², %), mean and peak pressure (MPa), peak location and centre of pressure (mm),
        per acetabular quadrant (antero/postero-superior/inferior about the hip centre) force,
        area and peak pressure, head translations raw and filtered (mm), iterations, residual (N).
    cumulative_MPa_s : dict of str to (m,) float
        Per-face pressure–time integral ∫p dt (MPa·s) on the ``acetabular`` and ``femoral``
        surfaces (femoral in the femur's own frame: faces are the same material points).
    results : list of EquilibriumResult
    hip : HipGeometry
    poses : (n, 4, 4) float
        Initial femoral poses: the IK rotation about the hip centre (and the hip-centre shift
        of the muscle/pose iteration, if any); the solved translations are on top of these.
    """

    time_s: np.ndarray
    columns: dict[str, np.ndarray]
    cumulative_MPa_s: dict[str, np.ndarray]
    results: list[EquilibriumResult]
    hip: HipGeometry
    poses: np.ndarray
    body_weight_N: float
    info: dict = field(default_factory=dict)


def rotation_poses(rotation: np.ndarray, center_mm: np.ndarray) -> np.ndarray:
    """(n, 4, 4) rigid poses rotating about ``center_mm`` by each ``rotation`` (n, 3, 3)."""
    R = np.asarray(rotation, float)
    c = np.asarray(center_mm, float)
    T = np.broadcast_to(np.eye(4), (len(R), 4, 4)).copy()
    T[:, :3, :3] = R
    T[:, :3, 3] = c - np.einsum("nij,j->ni", R, c)
    return T


def hip_contact_over_motion(
    joint: JointMotion,
    force_on_child_N: np.ndarray,
    *,
    body_weight_N: float,
    head_radius_mm: float = 25.0,
    femoral_thickness_mm: tuple[float, float] = (1.0, 2.2),
    acetabular_thickness_mm: tuple[float, float] = (1.0, 2.0),
    modulus_MPa: float = 10.0,
    poisson: float = 0.45,
    law: Law = "log",
    n_rings: int = 40,
    translation_cutoff_hz: float = TRANSLATION_CUTOFF_HZ,
    surfaces: JointSurfaces | None = None,
    geometry_center_mm: np.ndarray | None = None,
    on_frame: Callable[[int, int], None] | None = None,
) -> GaitContactResult:
    """Parametric hip at the model's hip centre, loaded by the joint reaction at every frame.

    Parameters
    ----------
    joint : JointMotion
        Femur rotation relative to the pelvis and the hip centre (pelvis frame, mm).
    force_on_child_N : (n, 3) float, N
        Joint reaction force on the femur, pelvis frame, at the frames of ``joint``.
    body_weight_N : float, N
    head_radius_mm, femoral_thickness_mm, acetabular_thickness_mm
        Subject geometry (mm); thickness (rim, load-bearing zone).
    modulus_MPa, poisson, law
        Cartilage (both layers, in series).
    n_rings : int
        Mesh density of the parametric hip.
    translation_cutoff_hz : float, Hz
        Low-pass cut-off of the reported filtered head translations (0 = no filter).
    surfaces : JointSurfaces, optional
        User meshes (e.g. from a segmentation) registered to the femur and pelvis frames,
        instead of the parametric hip; the head-radius and thickness arguments then do not apply.
    geometry_center_mm : (3,) float, optional
        Where the cartilage geometry was placed (the original hip centre) when the model's hip
        centre has been moved by the muscle/pose iteration of :func:`articular.pipelines.gait.run_gait`:
        the cup stays there and the femoral head starts displaced by the shift.
    """
    F = np.asarray(force_on_child_N, float)
    n = len(joint.time_s)
    if F.shape != (n, 3):
        raise InputError(f"force_on_child_N: expected ({n}, 3) N at the {n} frames of the motion, got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise InputError("force_on_child_N: contains NaN/inf; check the joint reaction analysis output")
    if joint.center_drift_mm > 0.5:
        raise InputError(
            f"joint {joint.joint}: its centre moves {joint.center_drift_mm:.2f} mm in the {joint.parent} frame; "
            "the parametric hip needs a ball joint"
        )
    c_geom = np.asarray(joint.center_mm if geometry_center_mm is None else geometry_center_mm, float)
    shift = np.asarray(joint.center_mm, float) - c_geom
    if surfaces is None:
        hip = parametric_hip(
            head_radius_mm=head_radius_mm,
            femoral_thickness_mm=femoral_thickness_mm,
            acetabular_thickness_mm=acetabular_thickness_mm,
            n_rings=n_rings,
            center_mm=c_geom,
        )
    else:
        femoral = surfaces.child.transformed(joint.child_in_parent)  # femur frame → pelvis frame
        hip = HipGeometry(
            femoral=femoral, acetabular=surfaces.parent,
            femoral_thickness_mm=np.broadcast_to(np.asarray(surfaces.child_thickness_mm, float), (femoral.n_faces,)).copy(),
            acetabular_thickness_mm=np.broadcast_to(np.asarray(surfaces.parent_thickness_mm, float), (surfaces.parent.n_faces,)).copy(),
            center_mm=c_geom,
        )
    model = ElasticFoundation(
        hip.femoral, hip.acetabular,
        layer_a=Layer(hip.femoral_thickness_mm, modulus_MPa, poisson),
        layer_b=Layer(hip.acetabular_thickness_mm, modulus_MPa, poisson),
        law=law, layering="series",
    )
    poses = rotation_poses(joint.rotation, joint.center_mm)
    poses[:, :3, 3] += np.einsum("nij,j->ni", poses[:, :3, :3], shift)  # head rests at the moved centre
    load = -F  # pushes the head into the cup; the contact force on the femur balances it

    def progress(k: int, _r: EquilibriumResult) -> None:
        if on_frame is not None:
            on_frame(k + 1, n)

    results = solve_motion(model, load, poses_a=poses, on_frame=progress)
    t = np.asarray(joint.time_s, float)
    mb = [surface_metrics(r.state.b) for r in results]
    ma = [surface_metrics(r.state.a) for r in results]
    fb = np.linalg.norm([m.force_N for m in mb], axis=1)
    cols: dict[str, np.ndarray] = {
        "time_s": t,
        "jrf_x_N": F[:, 0], "jrf_y_N": F[:, 1], "jrf_z_N": F[:, 2],
        "jrf_N": np.linalg.norm(F, axis=1),
        "jrf_BW": np.linalg.norm(F, axis=1) / body_weight_N,
        "contact_force_N": fb,
        "contact_force_BW": fb / body_weight_N,
    }
    for tag, ms in (("acetabular", mb), ("femoral", ma)):
        cols[f"{tag}_contact_area_mm2"] = np.array([m.contact_area_mm2 for m in ms])
        cols[f"{tag}_contact_area_percent"] = np.array([m.contact_area_percent for m in ms])
        cols[f"{tag}_mean_pressure_MPa"] = np.array([m.mean_pressure_MPa for m in ms])
        cols[f"{tag}_peak_pressure_MPa"] = np.array([m.peak_pressure_MPa for m in ms])
        cols[f"{tag}_peak_pressure_2mm2_MPa"] = np.array([m.peak_pressure_2mm2_MPa for m in ms])
        for i, ax in enumerate("xyz"):
            cols[f"{tag}_peak_location_{ax}_mm"] = np.array([m.peak_location_mm[i] for m in ms])
            cols[f"{tag}_cop_{ax}_mm"] = np.array([m.center_of_pressure_mm[i] for m in ms])
    # Regional values: acetabular quadrants about the hip centre (pelvis x anterior, y superior).
    cen = hip.acetabular.centroids
    ant = plane_regions(cen, c_geom, (1.0, 0.0, 0.0))
    sup = plane_regions(cen, c_geom, (0.0, 1.0, 0.0))
    quadrant = np.array(["posteroinferior", "anteroinferior", "posterosuperior", "anterosuperior"])[ant + 2 * sup]
    regional = [regional_metrics(r.state.b, quadrant) for r in results]
    for region in ("anterosuperior", "posterosuperior", "anteroinferior", "posteroinferior"):
        ms = [reg.get(region) for reg in regional]
        cols[f"{region}_force_N"] = np.array([np.linalg.norm(m.force_N) if m else 0.0 for m in ms])
        cols[f"{region}_contact_area_mm2"] = np.array([m.contact_area_mm2 if m else 0.0 for m in ms])
        cols[f"{region}_peak_pressure_MPa"] = np.array([m.peak_pressure_MPa if m else 0.0 for m in ms])
    trans = np.array([r.pose_a[:3, 3] - poses[k][:3, 3] for k, r in enumerate(results)])
    rate = 1.0 / float(np.median(np.diff(t))) if n > 1 else 0.0
    if translation_cutoff_hz > 0 and n > 15 and translation_cutoff_hz < 0.5 * rate:
        filtered = lowpass(trans, translation_cutoff_hz, rate)
    else:
        filtered = trans.copy()
    for i, ax in enumerate("xyz"):
        cols[f"head_translation_{ax}_mm"] = trans[:, i]
        cols[f"head_translation_filtered_{ax}_mm"] = filtered[:, i]
    cols["iterations"] = np.array([r.iterations for r in results], dtype=float)
    cols["residual_N"] = np.array([r.residual_N for r in results])

    # Pressure–time integral per face (trapezoid in time): a cumulative load map.
    if n > 1:
        dt = np.zeros(n)
        dt[:-1] += 0.5 * np.diff(t)
        dt[1:] += 0.5 * np.diff(t)
    else:
        dt = np.zeros(1)
    cumulative = {
        "acetabular": np.sum([r.state.b.pressure_MPa * w for r, w in zip(results, dt)], axis=0),
        "femoral": np.sum([r.state.a.pressure_MPa * w for r, w in zip(results, dt)], axis=0),
    }
    return GaitContactResult(
        time_s=t, columns=cols, cumulative_MPa_s=cumulative, results=results, hip=hip,
        poses=poses, body_weight_N=float(body_weight_N),
        info={"faces": {"femoral": hip.femoral.n_faces, "acetabular": hip.acetabular.n_faces},
              "translation_cutoff_hz": translation_cutoff_hz, "rate_hz": rate,
              "geometry": "parametric hip" if surfaces is None else "user meshes",
              "registration": {} if surfaces is None else surfaces.registration},
    )
