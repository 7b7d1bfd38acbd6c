"""Planar-knee parameters read from the OpenSim-JAM knee of Lenhart et al. 2015 (SPEC §6, §7).

The file ``lenhart2015.osim`` (OpenSim 4 XML) is read with :mod:`xml.etree` — its ligament and
contact components need the JAM plugin, so OpenSim itself cannot load it. Everything read in
metres / kilograms is converted on the way in: mm, N, and — because F = m·a must hold in
N = t·mm/s² — masses in **tonnes** (1 t = 1000 kg) and inertias in **t·mm²**
(1 kg·m² = 10³ t·mm²).

Frames (read from the joint set and verified by :func:`knee_frames`)
---------------------------------------------------------------------
* ``femur_distal_r`` is welded to ``femur_r`` (WeldJoint ``femur_femur_distal_r``): its origin
  sits at (−5.551, −374.181, −1.171) mm in ``femur_r``, with no rotation.
* ``tibia_r`` is welded to ``tibia_proximal_r`` (WeldJoint ``tibia_tibia_proximal_r``): its
  origin sits at (6.000, 0, 0) mm in ``tibia_proximal_r``, with no rotation.
* The knee (CustomJoint ``knee_r``) joins the *body frames* of ``femur_distal_r`` (parent) and
  ``tibia_proximal_r`` (child), with no offset frames. Its six coordinates (knee_flex_r,
  knee_add_r, knee_rot_r, knee_tx_r, knee_ty_r, knee_tz_r) all default to 0 and enter
  through ``LinearFunction`` s with zero intercept, so at the default pose the two frames
  **coincide**, as SPEC §7 states. Axes: x anterior, y superior, z lateral (right knee).
  ``rotation1`` is about z with coefficient −1: knee flexion θ is a rotation of the tibia
  by −θ about +z.

Every knee ligament bundle is defined in ``femur_distal_r`` (femoral end) and
``tibia_proximal_r`` (tibial end). These two frames are the planar model's femoral and
tibial frames.

Lumping bundles into planar cables
----------------------------------
For each ligament the bundles are combined into one cable:

* stiffness ``k = Σ kᵢ`` (parallel bundles, N per unit strain);
* attachments = stiffness-weighted means ``Σ kᵢ pᵢ / Σ kᵢ`` of the bundles' femoral and
  tibial points, projected on the sagittal plane (z dropped);
* reference strain ``ε̄ = Σ kᵢ εᵢ / Σ kᵢ`` with ``εᵢ = Lᵢ/l₀ᵢ − 1``, ``Lᵢ`` the straight
  distance between the bundle's points at the default pose;
* slack length ``l₀ = L̄/(1 + ε̄)``, ``L̄`` the planar distance between the lumped points at
  the default pose.

Why the slack length is set through the strain: the Blankevoort law is a function of strain,
so keeping the (stiffness-weighted) reference strain keeps each ligament in the same state
at the reference pose — slack, toe or linear region — and with the same pre-tension as its
bundles on average. The bundles' own slack lengths cannot be reused: projecting on the
sagittal plane and averaging the end points changes the length (here by 1–4 %), and that
change would turn into a spurious strain of the same size. A check that the lumping keeps
the stiffness: the lumped axial stiffness ``k/l₀`` is within 4 % of ``Σ kᵢ/l₀ᵢ`` for
ACL, PCL, MCL and LCL.

Wrapping surfaces (``Med_Lig_r`` for the MCL bundles) are ignored: the cables are straight.

The MCL
-------
By default the MCL is the superficial MCL only (``MCLs1–6``). The file's deep (``MCLd``) and
posterior (``MCLp``) bundles are the meniscofemoral/meniscotibial capsular thickening and the
posterior oblique ligament: short (31 mm against 75–93 mm), tight in extension and slack in
flexion, wrapped on their own ellipsoids. Averaging their end points with the superficial
ones (they would carry 10 of the 16 bundles, 62 % of the stiffness) gives a 47 mm cable whose
line of action is none of the three structures; the classical four-cable knee models keep the
MCL as the superficial ligament. Pass ``groups`` to :func:`planar_ligaments_from_osim` to
include them.

Resulting table (``lenhart2015.osim``; femoral / tibial points in mm, x anterior, y superior)

======  =======  ================  =================  ========  ========  ==========
name    bundles  femoral x, y      tibial x, y        k (N)     l₀ (mm)   ε_ref
======  =======  ================  =================  ========  ========  ==========
ACL     12       (−1.15, −0.05)    (13.98, −21.26)    9840      28.04     −0.0708
PCL     10       (4.40, −4.21)     (−12.96, −29.85)   6000      32.20     −0.0385
MCL     6        (2.14, 12.20)     (10.06, −64.90)    3000      74.61     +0.0388
LCL     4        (−1.19, 4.67)     (−12.91, −50.71)   2400      53.40     +0.0600
======  =======  ================  =================  ========  ========  ==========

Tibia (``tibia_r`` 2.6521 kg + the welded ``tibia_proximal_r`` 0.0082 kg, one rigid body;
SPEC: ≈ 2.65 kg): mass 2.6602e-3 t, centre of mass (5.98, −172.60) mm in the tibial frame,
I_zz about it 26.989 t·mm² = 0.026989 kg·m² (``tibia_r`` 25.928 + ``tibia_proximal_r`` 0.817
+ parallel-axis terms 0.244 t·mm²). ``tibia_proximal_r`` is one of JAM's nominal 8 g
"frame" bodies; :func:`tibia_inertia` can leave it out (2.6521e-3 t, 25.928 t·mm²).

References
----------
Lenhart RL, Kaiser J, Smith CR, Thelen DG (2015). Prediction and validation of load-dependent
behavior of the tibiofemoral and patellofemoral joints during movement. Ann Biomed Eng
43(11):2675–2685. doi:10.1007/s10439-015-1326-3
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from articular.errors import InputError

M_TO_MM = 1000.0
KG_TO_T = 1e-3
KGM2_TO_TMM2 = 1e3

#: Bundle families lumped into each planar ligament (names without the trailing number).
DEFAULT_GROUPS: Mapping[str, tuple[str, ...]] = {
    "ACL": ("ACLam", "ACLpl"),
    "PCL": ("PCLal", "PCLpm"),
    "MCL": ("MCLs",),
    "LCL": ("LCL",),
}

FEMUR_FRAME = "femur_distal_r"
TIBIA_FRAME = "tibia_proximal_r"


@dataclass(frozen=True)
class LigamentBundle:
    """One ``Blankevoort1991Ligament`` of the file.

    Attributes
    ----------
    name : str
    frames : tuple of str
        Body of each path point (``femur_distal_r``, ``tibia_proximal_r``, …).
    points_mm : (n_points, 3) float, mm
        Path-point locations, each in its own body frame.
    stiffness_N : float, N per unit strain
    slack_mm : float, mm
    wrap_objects : tuple of str
        Wrap surfaces named in the path (ignored by the planar model).
    """

    name: str
    frames: tuple[str, ...]
    points_mm: np.ndarray
    stiffness_N: float
    slack_mm: float
    wrap_objects: tuple[str, ...] = ()

    @property
    def family(self) -> str:
        """Name without the trailing bundle number (``ACLam3`` → ``ACLam``)."""
        return re.sub(r"\d+$", "", self.name)


@dataclass(frozen=True)
class PlanarLigament:
    """A lumped sagittal-plane ligament cable.

    Attributes
    ----------
    name : str
    femoral_xy_mm, tibial_xy_mm : (2,) float, mm
        Attachments in the femoral / tibial frame (x anterior, y superior).
    stiffness_N : float, N per unit strain
    slack_mm : float, mm
    reference_strain : float
        Strain at the default (reference) pose.
    bundles : tuple of str
        Names of the lumped bundles.
    """

    name: str
    femoral_xy_mm: np.ndarray
    tibial_xy_mm: np.ndarray
    stiffness_N: float
    slack_mm: float
    reference_strain: float
    bundles: tuple[str, ...] = field(default=())

    @property
    def reference_length_mm(self) -> float:
        """Planar length at the default pose (mm)."""
        return float(np.hypot(*(self.femoral_xy_mm - self.tibial_xy_mm)))


@dataclass(frozen=True)
class KneeFrames:
    """How the knee bodies of the file relate (see the module docstring).

    Attributes
    ----------
    femur_distal_in_femur_mm : (3,) float, mm
        Origin of ``femur_distal_r`` in ``femur_r``.
    femur_distal_orientation_rad : (3,) float
        Its x-y-z body-fixed orientation in ``femur_r``.
    tibia_in_tibia_proximal_mm : (3,) float, mm
        Origin of ``tibia_r`` in ``tibia_proximal_r``.
    tibia_orientation_rad : (3,) float
    knee_parent, knee_child : str
        Frames joined by ``knee_r``.
    default_coordinates : dict of str to float
        Default value of each ``knee_r`` coordinate (rad or m as in the file).
    default_transform_values : dict of str to float
        Value of each ``knee_r`` transform axis at the defaults (rad or m).
    coincide_at_default : bool
        True when ``knee_r`` joins the two body frames directly and every transform value is 0.
    flexion_sign : float
        Coefficient of ``knee_flex_r`` on the rotation about z (−1: flexion = −rotation).
    """

    femur_distal_in_femur_mm: np.ndarray
    femur_distal_orientation_rad: np.ndarray
    tibia_in_tibia_proximal_mm: np.ndarray
    tibia_orientation_rad: np.ndarray
    knee_parent: str
    knee_child: str
    default_coordinates: dict[str, float]
    default_transform_values: dict[str, float]
    coincide_at_default: bool
    flexion_sign: float


@dataclass(frozen=True)
class PlanarInertia:
    """Planar rigid-body inertia of the tibia in the tibial (``tibia_proximal_r``) frame.

    Attributes
    ----------
    mass_t : float, t (1 t = 1000 kg)
    com_xy_mm : (2,) float, mm
    izz_t_mm2 : float, t·mm², about the centre of mass
    parts : tuple of (name, mass_kg, com_mm (3,), izz_kg_m2)
        The bodies combined, with their centre of mass in the tibial frame (mm) and their
        own I_zz about their centre of mass (kg·m², as in the file).
    """

    mass_t: float
    com_xy_mm: np.ndarray
    izz_t_mm2: float
    parts: tuple[tuple[str, float, np.ndarray, float], ...]


def _root(path: str | Path) -> ET.Element:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: OpenSim model file not found; pass the path of lenhart2015.osim")
    try:
        return ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{p}: not readable as OpenSim XML ({exc}); pass an .osim file") from None


def _floats(text: str | None, n: int, what: str) -> np.ndarray:
    try:
        vals = np.array((text or "").split(), float)
    except ValueError:
        vals = np.array([])
    if vals.size != n or not np.all(np.isfinite(vals)):
        raise InputError(f"{what}: expected {n} numbers, got {text!r}")
    return vals


def read_ligament_bundles(path: str | Path) -> tuple[LigamentBundle, ...]:
    """Every ``Blankevoort1991Ligament`` in the file, in file order (points in mm).

    Raises
    ------
    InputError
        Missing file; a ligament with fewer than two path points, without
        ``linear_stiffness`` or ``slack_length``, or with non-positive values.
    """
    root = _root(path)
    out = []
    for lig in root.iter("Blankevoort1991Ligament"):
        name = lig.get("name", "?")
        where = f"{path}: Blankevoort1991Ligament {name!r}"
        pts = [e for e in lig.iter() if e.tag.endswith("PathPoint") and e.find("location") is not None]
        if len(pts) < 2:
            raise InputError(f"{where}: has {len(pts)} path point(s); a ligament needs two (origin and insertion)")
        frames = tuple((p.findtext("socket_parent_frame") or "").rsplit("/", 1)[-1] for p in pts)
        xyz = np.array([_floats(p.findtext("location"), 3, f"{where} point {p.get('name')}") for p in pts])
        vals = {}
        for tag in ("linear_stiffness", "slack_length"):
            text = lig.findtext(tag)
            if text is None:
                raise InputError(f"{where}: no <{tag}>; add it (stiffness in N per unit strain, slack length in m)")
            v = float(_floats(text, 1, f"{where} <{tag}>")[0])
            if v <= 0:
                raise InputError(f"{where}: <{tag}> must be > 0, got {v:g}")
            vals[tag] = v
        wraps = tuple(w.findtext("wrap_object") or "" for w in lig.iter("PathWrap"))
        out.append(
            LigamentBundle(name, frames, xyz * M_TO_MM, vals["linear_stiffness"], vals["slack_length"] * M_TO_MM, wraps)
        )
    if not out:
        raise InputError(f"{path}: no Blankevoort1991Ligament found; is this an OpenSim-JAM knee model?")
    return tuple(out)


def _joint(root: ET.Element, name: str, path: str | Path) -> ET.Element:
    for j in root.iter():
        if j.tag.endswith("Joint") and j.get("name") == name:
            return j
    raise InputError(f"{path}: no joint named {name!r}; the Lenhart knee has femur_femur_distal_r, knee_r, tibia_tibia_proximal_r")


def _resolve(joint: ET.Element, socket: str) -> tuple[str, np.ndarray, np.ndarray]:
    """(body, translation mm, orientation rad) of a joint's parent or child frame."""
    ref = joint.findtext(socket) or ""
    leaf = ref.rsplit("/", 1)[-1]
    for f in joint.iter("PhysicalOffsetFrame"):
        if f.get("name") == leaf:
            body = (f.findtext("socket_parent") or "").rsplit("/", 1)[-1]
            t = _floats(f.findtext("translation"), 3, f"offset frame {leaf} translation") * M_TO_MM
            o = _floats(f.findtext("orientation"), 3, f"offset frame {leaf} orientation")
            return body, t, o
    return leaf, np.zeros(3), np.zeros(3)


def knee_frames(path: str | Path) -> KneeFrames:
    """Read and check how ``femur_distal_r``, ``tibia_proximal_r``, ``femur_r``, ``tibia_r`` relate."""
    root = _root(path)
    weld_f = _joint(root, "femur_femur_distal_r", path)
    pb, pt, po = _resolve(weld_f, "socket_parent_frame")
    cb, ct, co = _resolve(weld_f, "socket_child_frame")
    if pb != "femur_r" or cb != FEMUR_FRAME or np.any(ct) or np.any(co):
        raise InputError(f"{path}: femur_femur_distal_r does not weld femur_distal_r's body frame to femur_r")
    weld_t = _joint(root, "tibia_tibia_proximal_r", path)
    tb, tt, to = _resolve(weld_t, "socket_parent_frame")
    tcb, tct, tco = _resolve(weld_t, "socket_child_frame")
    if tb != TIBIA_FRAME or tcb != "tibia_r" or np.any(tct) or np.any(tco):
        raise InputError(f"{path}: tibia_tibia_proximal_r does not weld tibia_r's body frame to tibia_proximal_r")
    knee = _joint(root, "knee_r", path)
    kp, kpt, kpo = _resolve(knee, "socket_parent_frame")
    kc, kct, kco = _resolve(knee, "socket_child_frame")
    defaults = {
        c.get("name"): float(c.findtext("default_value") or 0.0) for c in knee.iter("Coordinate")
    }
    values: dict[str, float] = {}
    flex_sign = float("nan")
    for ax in knee.iter("TransformAxis"):
        coords = (ax.findtext("coordinates") or "").split()
        lin = ax.find("LinearFunction")
        if lin is not None:
            a, b = _floats(lin.findtext("coefficients"), 2, f"knee_r {ax.get('name')} coefficients")
            q = defaults.get(coords[0], 0.0) if coords else 0.0
            values[ax.get("name")] = float(a * q + b)
            if coords and coords[0] == "knee_flex_r":
                axis = _floats(ax.findtext("axis"), 3, "knee_r flexion axis")
                flex_sign = float(a * axis[2])
        else:
            const = ax.find("Constant")
            values[ax.get("name")] = float(const.findtext("value")) if const is not None else float("nan")
    coincide = (
        kp == FEMUR_FRAME and kc == TIBIA_FRAME
        and not any(np.any(v) for v in (kpt, kpo, kct, kco))
        and all(v == 0.0 for v in values.values())
    )
    return KneeFrames(pt, po, tt, to, kp, kc, defaults, values, coincide, flex_sign)


def _body(root: ET.Element, name: str, path: str | Path) -> tuple[float, np.ndarray, np.ndarray]:
    for b in root.iter("Body"):
        if b.get("name") == name:
            m = float(_floats(b.findtext("mass"), 1, f"{path}: body {name} <mass>")[0])
            c = _floats(b.findtext("mass_center"), 3, f"{path}: body {name} <mass_center>")
            i = _floats(b.findtext("inertia"), 6, f"{path}: body {name} <inertia>")
            return m, c * M_TO_MM, i
    raise InputError(f"{path}: no body named {name!r}")


def tibia_inertia(path: str | Path, *, include_proximal: bool = True) -> PlanarInertia:
    """Mass, centre of mass and I_zz of the tibia in the tibial frame (t, mm, t·mm²).

    ``tibia_r`` and ``tibia_proximal_r`` are welded together (one rigid segment); with
    ``include_proximal`` (default) both are combined, using the parallel-axis theorem.
    The OpenSim ``<inertia>`` is (Ixx Iyy Izz Ixy Ixz Iyz) about the body's centre of mass.
    """
    root = _root(path)
    frames = knee_frames(path)
    m1, c1, i1 = _body(root, "tibia_r", path)
    parts = [("tibia_r", m1, c1 + frames.tibia_in_tibia_proximal_mm, float(i1[2]))]
    if include_proximal:
        m2, c2, i2 = _body(root, TIBIA_FRAME, path)
        parts.append((TIBIA_FRAME, m2, c2, float(i2[2])))
    m = sum(p[1] for p in parts)
    com = sum(p[1] * p[2] for p in parts) / m
    izz_kgmm2 = sum(p[3] * 1e6 + p[1] * float(np.sum((p[2][:2] - com[:2]) ** 2)) for p in parts)
    return PlanarInertia(m * KG_TO_T, com[:2], izz_kgmm2 * KG_TO_T, tuple(parts))


def lump_bundles(name: str, bundles: Sequence[LigamentBundle]) -> PlanarLigament:
    """Lump femur–tibia bundles into one planar cable (rules in the module docstring)."""
    if not bundles:
        raise InputError(f"ligament {name}: no bundles to lump; check the group's bundle names")
    k = np.array([b.stiffness_N for b in bundles])
    fem = np.array([b.points_mm[0] for b in bundles])
    tib = np.array([b.points_mm[-1] for b in bundles])
    for b in bundles:
        if b.frames[0] != FEMUR_FRAME or b.frames[-1] != TIBIA_FRAME:
            raise InputError(
                f"ligament bundle {b.name}: runs {b.frames[0]} → {b.frames[-1]}; "
                f"a planar knee ligament must run {FEMUR_FRAME} → {TIBIA_FRAME}"
            )
    eps = np.linalg.norm(fem - tib, axis=1) / np.array([b.slack_mm for b in bundles]) - 1.0
    w = k / k.sum()
    f_xy = (w[:, None] * fem).sum(0)[:2]
    t_xy = (w[:, None] * tib).sum(0)[:2]
    eps_ref = float(w @ eps)
    length = float(np.hypot(*(f_xy - t_xy)))
    return PlanarLigament(name, f_xy, t_xy, float(k.sum()), length / (1.0 + eps_ref), eps_ref, tuple(b.name for b in bundles))


def planar_ligaments_from_osim(
    path: str | Path, *, groups: Mapping[str, Sequence[str]] = DEFAULT_GROUPS
) -> tuple[PlanarLigament, ...]:
    """Lumped sagittal ligaments (default ACL, PCL, MCL, LCL, in that order) from the file.

    Parameters
    ----------
    path : path of ``lenhart2015.osim``
    groups : mapping of ligament name to bundle families
        E.g. ``{"MCL": ("MCLs", "MCLd", "MCLp"), ...}`` to include the deep and posterior MCL.

    Raises
    ------
    InputError
        Missing file, a malformed ligament (named), a group without bundles, or knee frames
        that do not coincide at the default pose (the lumping assumes they do).
    """
    bundles = read_ligament_bundles(path)
    frames = knee_frames(path)
    if not frames.coincide_at_default:
        raise InputError(
            f"{path}: femur_distal_r and tibia_proximal_r do not coincide at the default pose "
            f"(knee_r transform values {frames.default_transform_values}); the reference strains "
            "would not be those of the file"
        )
    out = []
    for name, families in groups.items():
        members = [b for b in bundles if b.family in set(families)]
        if not members:
            raise InputError(f"{path}: ligament {name}: no bundles of families {tuple(families)} in the file")
        out.append(lump_bundles(name, members))
    return tuple(out)


@dataclass(frozen=True)
class PlateauFit:
    """Sagittal description of the tibial plateau from the tibial cartilage surface.

    Attributes
    ----------
    points_mm : (2, 2) float, mm
        Medial and lateral (rows) area-weighted centroid (x, y) of the superior-facing
        articular faces, in the tibial frame.
    posterior_slope_deg : (2,) float, degrees
        ``atan(∂y/∂x)`` of a least-squares plane ``y = a + b x + c z`` through each
        compartment (positive: the plateau falls posteriorly).
    n_faces : (2,) int
        Faces used per compartment.
    """

    points_mm: np.ndarray
    posterior_slope_deg: np.ndarray
    n_faces: np.ndarray


def plateau_faces(cartilage, *, min_normal_y: float = 0.7) -> tuple[np.ndarray, np.ndarray]:
    """Face masks (medial z < 0, lateral z > 0) of a right tibial cartilage's superior-facing faces.

    The surface is in its body frame (y superior); a face is articular when its unit normal's
    superior component exceeds ``min_normal_y``.

    Raises
    ------
    InputError
        Fewer than 10 such faces on a side.
    """
    c, n = cartilage.centroids, cartilage.face_normals
    up = n[:, 1] > min_normal_y
    masks = (up & (c[:, 2] < 0), up & (c[:, 2] > 0))
    for side, sel in zip(("medial", "lateral"), masks):
        if np.count_nonzero(sel) < 10:
            raise InputError(f"{cartilage.name}: fewer than 10 superior-facing faces on the {side} side (z "
                             f"{'<' if side == 'medial' else '>'} 0); is this a right tibial cartilage in its body "
                             "frame?")
    return masks


def plateau_centres(cartilage, *, min_normal_y: float = 0.7) -> tuple[np.ndarray, np.ndarray]:
    """Medial and lateral plateau centres (mm): area-weighted centroids of :func:`plateau_faces`."""
    c, a = cartilage.centroids, cartilage.areas
    med, lat = plateau_faces(cartilage, min_normal_y=min_normal_y)
    return np.average(c[med], axis=0, weights=a[med]), np.average(c[lat], axis=0, weights=a[lat])


def tibial_plateau_from_stl(path: str | Path, *, min_normal_y: float = 0.7) -> PlateauFit:
    """Fit the medial (z < 0) and lateral (z > 0) plateaus of ``lenhart2015-R-tibia-cartilage.stl``.

    The surface is in metres in the ``tibia_proximal_r`` frame; faces whose unit normal has a
    superior component above ``min_normal_y`` are the articular (superior) faces
    (:func:`plateau_faces`).
    """
    from articular.io.surfaces import read_surface

    surf = read_surface(path, units="m")
    centres, areas = surf.centroids, surf.areas
    points, slopes, counts = [], [], []
    for sel in plateau_faces(surf, min_normal_y=min_normal_y):
        c, a = centres[sel], areas[sel]
        points.append((a[:, None] * c).sum(0)[:2] / a.sum())
        X = np.c_[np.ones(len(c)), c[:, 0], c[:, 2]] * np.sqrt(a)[:, None]
        coef = np.linalg.lstsq(X, c[:, 1] * np.sqrt(a), rcond=None)[0]
        slopes.append(np.degrees(np.arctan(coef[1])))
        counts.append(len(c))
    return PlateauFit(np.array(points), np.array(slopes), np.array(counts))
