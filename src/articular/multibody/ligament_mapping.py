"""Lenhart et al.'s knee ligaments (``lenhart2015.osim``) carried onto another knee by its anatomical frames.

How (issue #12, "mapped onto the MRI knee through the coordinate systems; state how"):

* **Femoral ends** are given in ``femur_distal_r``, whose origin is the knee joint's centre
  and whose axes are x anterior, y superior, z lateral (right knee) — the convention of
  :mod:`articular.geometry.anatomical_frames`. They are placed in the target femur's frame
  (origin: the posterior-condyle spheres' midpoint; z: through their centres) as they are.
* **Tibial ends** are given in ``tibia_proximal_r`` (same axes). Its origin is not a
  landmark, so they are first expressed relative to the midpoint of the plateau centres of
  Lenhart's own tibial cartilage (``lenhart2015-R-tibia-cartilage.stl``: area-weighted
  centroids of the superior-facing faces, medial z < 0, lateral z > 0), the target tibia's
  frame origin by the same definition.
* **Size**: one isotropic scale, the ratio of the plateau widths (the distances between the
  plateau centres); slack lengths scale with it, so every bundle keeps its strain at the
  reference pose.
* Only the tibiofemoral bundles (one femoral and one tibial point, ``femur_distal_r`` →
  ``tibia_proximal_r``) are mapped; the patellar, iliotibial and capsular paths through other
  bodies are not, and wrapping surfaces are ignored (straight lines).

Checked by :func:`attachment_distances`: each mapped end's distance to the target's bone
surface. On the shared MRI knee the median is 1.2 mm (femoral; max 3.3 mm) and 1.6 mm
(tibial, the LCL on the fibula; max 5.7 mm), against 3.6 mm when the femoral ends are moved
10 mm anteriorly — the frames carry Lenhart's footprints onto this knee's bones.

Lengths in mm; stiffness in N per unit strain (Blankevoort 1991).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from articular.errors import InputError
from articular.geometry.anatomical_frames import AnatomicalFrame
from articular.geometry.surface import Surface
from articular.multibody.lenhart import (
    FEMUR_FRAME,
    TIBIA_FRAME,
    LigamentBundle,
    plateau_centres,
    read_ligament_bundles,
)

METHOD = ("femoral ends from femur_distal_r into the femur's anatomical frame (origin at the condyle spheres' "
          "midpoint); tibial ends relative to the midpoint of the source's cartilage plateau centres into the "
          "tibia's frame; one isotropic scale, the plateau width ratio (slack lengths scaled too)")


@dataclass(frozen=True)
class MappedBundle:
    """One ligament bundle on the target knee.

    Attributes
    ----------
    name, family : str
        ``ACLam3`` and ``ACLam``.
    femoral_mm, tibial_mm : (3,) float, mm
        Attachments in the target's coordinates (e.g. the MRI's).
    femoral_local_mm, tibial_local_mm : (3,) float, mm
        The same in the target femur's / tibia's anatomical frame (move with each bone).
    stiffness_N : float
        Blankevoort stiffness (N per unit strain), unchanged.
    slack_mm : float
        Slack length scaled to the target.
    reference_strain : float
        Strain in the source model at its reference pose (the two knee frames coincide).
    """

    name: str
    family: str
    femoral_mm: np.ndarray
    tibial_mm: np.ndarray
    femoral_local_mm: np.ndarray
    tibial_local_mm: np.ndarray
    stiffness_N: float
    slack_mm: float
    reference_strain: float

    @property
    def strain(self) -> float:
        """Strain at the target's pose (its two bones as given, e.g. as scanned)."""
        return float(np.linalg.norm(self.femoral_mm - self.tibial_mm) / self.slack_mm - 1.0)


@dataclass(frozen=True)
class LigamentMapping:
    """Lenhart's tibiofemoral bundles on a target knee, and how they were carried there.

    Attributes
    ----------
    bundles : tuple of MappedBundle
    scale : float
        Target / source plateau width.
    source_plateau_width_mm, target_plateau_width_mm : float
    source_tibial_origin_mm : (3,) float
        Midpoint of the source's plateau centres in ``tibia_proximal_r``.
    skipped : tuple of str
        Bundles not mapped (paths through other bodies).
    method : str
        How, in one sentence (for reports).
    """

    bundles: tuple[MappedBundle, ...]
    scale: float
    source_plateau_width_mm: float
    target_plateau_width_mm: float
    source_tibial_origin_mm: np.ndarray
    skipped: tuple[str, ...]
    method: str = METHOD

    def families(self) -> dict[str, list[MappedBundle]]:
        out: dict[str, list[MappedBundle]] = {}
        for b in self.bundles:
            out.setdefault(b.family, []).append(b)
        return out

    def to_rows(self) -> dict[str, np.ndarray]:
        """Columns for a CSV: one row per bundle (mm, N, strain)."""
        rows: dict[str, np.ndarray] = {"bundle": np.array([b.name for b in self.bundles]),
                                       "family": np.array([b.family for b in self.bundles])}
        for tag in ("femoral", "tibial"):
            pts = np.array([getattr(b, f"{tag}_mm") for b in self.bundles])
            for i, ax in enumerate("xyz"):
                rows[f"{tag}_{ax}_mm"] = pts[:, i]
        rows["stiffness_N"] = np.array([b.stiffness_N for b in self.bundles])
        rows["slack_mm"] = np.array([b.slack_mm for b in self.bundles])
        rows["reference_strain"] = np.array([b.reference_strain for b in self.bundles])
        rows["strain_as_given"] = np.array([b.strain for b in self.bundles])
        # the slack the knee's stance uses by default (at_scan_strain): the reference strain at this pose
        rows["slack_at_scan_mm"] = np.array([np.linalg.norm(b.femoral_mm - b.tibial_mm) / (1.0 + b.reference_strain)
                                             for b in self.bundles])
        return rows


def map_ligaments(
    bundles: tuple[LigamentBundle, ...] | list[LigamentBundle],
    source_tibial_cartilage: Surface,
    femur: AnatomicalFrame,
    tibia: AnatomicalFrame,
) -> LigamentMapping:
    """Carry Lenhart's tibiofemoral bundles onto a knee whose anatomical frames are known.

    Parameters
    ----------
    bundles : sequence of LigamentBundle
        From :func:`~articular.multibody.lenhart.read_ligament_bundles`.
    source_tibial_cartilage : Surface
        Lenhart's tibial cartilage in ``tibia_proximal_r`` (mm).
    femur, tibia : AnatomicalFrame
        The target knee's frames (same coordinates, e.g. the MRI's); ``tibia.fit`` must hold
        ``plateau_width_mm``. A left knee gets the bundles mirrored (z → −z).

    Raises
    ------
    InputError
        The frames are of different sides, or no bundle joins femur and tibia.
    """
    if femur.side != tibia.side:
        raise InputError(f"ligament mapping: the femur is {femur.side}, the tibia {tibia.side}")
    med, lat = plateau_centres(source_tibial_cartilage)
    origin = 0.5 * (med + lat)
    width = float(np.linalg.norm(lat - med))
    target_width = float(tibia.fit.get("plateau_width_mm", np.nan))
    if not np.isfinite(target_width) or target_width <= 0:
        raise InputError(f"{tibia.source}: the tibial frame carries no plateau width; build it with tibia_frame")
    s = target_width / width
    mirror = np.diag([1.0, 1.0, 1.0 if femur.side == "right" else -1.0])
    mapped, skipped = [], []
    for b in bundles:
        if tuple(b.frames) != (FEMUR_FRAME, TIBIA_FRAME):
            skipped.append(b.name)
            continue
        f_local = s * (mirror @ b.points_mm[0])
        t_local = s * (mirror @ (b.points_mm[-1] - origin))
        reference = float(np.linalg.norm(b.points_mm[0] - b.points_mm[-1]) / b.slack_mm - 1.0)
        mapped.append(MappedBundle(
            b.name, b.family,
            femur.origin_mm + femur.axes @ f_local, tibia.origin_mm + tibia.axes @ t_local,
            f_local, t_local, float(b.stiffness_N), float(s * b.slack_mm), reference))
    if not mapped:
        raise InputError("ligament mapping: no bundle runs from femur_distal_r to tibia_proximal_r")
    return LigamentMapping(tuple(mapped), float(s), width, target_width, origin, tuple(skipped))


def map_lenhart_ligaments(osim_path: str | Path, tibial_cartilage_path: str | Path, femur: AnatomicalFrame,
                          tibia: AnatomicalFrame, *, slack: str = "scaled", bundles=None) -> LigamentMapping:
    """:func:`map_ligaments` from the files of OpenSim-JAM's ``lenhart2015`` model (its cartilage in metres).

    ``slack="scan"`` then sets each bundle's slack length so that the knee as scanned holds
    Lenhart's reference strain (:func:`at_scan_strain`). ``bundles``: those of ``osim_path``
    already read (:func:`~articular.multibody.lenhart.read_ligament_bundles`)."""
    from articular.io.surfaces import read_surface

    bundles = read_ligament_bundles(osim_path) if bundles is None else bundles
    mapping = map_ligaments(bundles, read_surface(tibial_cartilage_path, units="m"), femur, tibia)
    if slack == "scan":
        return at_scan_strain(mapping)
    if slack != "scaled":
        raise InputError(f"slack: expected 'scaled' or 'scan', got {slack!r}")
    return mapping


#: How :func:`at_scan_strain` sets the slack lengths (for reports).
SCAN_SLACK_METHOD = ("slack length = length as scanned / (1 + Lenhart's reference strain): the scanned knee, unloaded "
                     "and near extension, is taken as Lenhart's reference pose (his full extension)")


def at_scan_strain(mapping: LigamentMapping) -> LigamentMapping:
    """The bundles with slack lengths that give each its source reference strain at the target's
    scanned pose: l₀ = L_scan / (1 + ε_ref).

    Why: the mapping carries Lenhart's attachments onto another knee by frames and one scale,
    so the bundle lengths between those ends are this knee's, not his; with his slack lengths
    scaled, the shared MRI knee's LCL sits 15 % longer than his reference strain before any
    load, and pulls 190–390 N at every frame of stance. A knee scanned unloaded near extension
    is the pose his reference strains describe (his model's full extension), so they are set
    there. Stiffness is unchanged.
    """
    from dataclasses import replace

    bundles = tuple(replace(b, slack_mm=float(np.linalg.norm(b.femoral_mm - b.tibial_mm) / (1.0 + b.reference_strain)))
                    for b in mapping.bundles)
    return replace(mapping, bundles=bundles, method=f"{mapping.method}; {SCAN_SLACK_METHOD}")


def attachment_distances(mapping: LigamentMapping, femur_bone: Surface, tibia_bones: list[Surface]
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Distance (mm) of each bundle's mapped femoral end to the femur's surface and of its tibial
    end to the nearest of ``tibia_bones`` (tibia, fibula).

    Measured to the nearest face centroid: an upper bound on the distance to the surface,
    within about a face's size (use surfaces with ≈ 1 mm faces for a millimetre check).
    """
    from scipy.spatial import cKDTree

    fem = np.array([b.femoral_mm for b in mapping.bundles])
    tib = np.array([b.tibial_mm for b in mapping.bundles])
    d_f, _ = cKDTree(femur_bone.centroids).query(fem)
    d_t = np.min([cKDTree(s.centroids).query(tib)[0] for s in tibia_bones], axis=0)
    return d_f, d_t


def map_tibial_point(mapping: LigamentMapping, point_mm, tibia: AnatomicalFrame) -> np.ndarray:
    """A point of Lenhart's ``tibia_proximal_r`` (mm) carried onto the target tibia as the bundles'
    tibial ends are: relative to the source's plateau centres, scaled, mirrored for a left knee."""
    mirror = np.diag([1.0, 1.0, 1.0 if tibia.side == "right" else -1.0])
    local = mapping.scale * (mirror @ (np.asarray(point_mm, float) - mapping.source_tibial_origin_mm))
    return tibia.origin_mm + tibia.axes @ local


def patellar_tendon_insertion(bundles) -> np.ndarray:
    """Lenhart's tibial tuberosity: the mean tibial end (``tibia_proximal_r``, mm) of the patellar
    tendon's bundles (``patella_r`` → ``tibia_proximal_r``)."""
    ends = [b.points_mm[-1] for b in bundles if tuple(b.frames) == ("patella_r", TIBIA_FRAME)]
    if not ends:
        raise InputError("ligament mapping: no patellar tendon bundle runs from patella_r to tibia_proximal_r")
    return np.mean(ends, axis=0)
