"""Anatomical coordinate systems of the femur and the tibia, found on bone surfaces.

No landmark is picked by hand. Each frame follows the OpenSim body-frame convention — x
anterior, y superior, z towards the subject's right, for either leg — so a frame found on an
MRI knee can be matched to a musculoskeletal model's femur and tibia
(:func:`frame_registration`).

Femur (after the sphere variant of automatic methods such as GIBOC, Renault et al. 2018, and
the geometric-centre axis of Eckhoff et al. 2005):
  a sphere is fitted to each posterior condyle (faces whose outward normal lies within 45° of
  a direction 15° below posterior, within half a condylar width of the distal end). z runs
  through the two centres (towards the right); the origin is their midpoint (the knee
  centre). y is the shaft axis — a line through the centroids of cross-sections from 30 mm
  (or 0.75 condylar widths) to 150 mm above the origin, as far as the bone reaches (a knee MRI
  shows only the metaphysis) — made perpendicular to z; x = y × z.

Tibia (Grood & Suntay 1983 frame):
  the medial and lateral plateau centres are the area-weighted centroids of the
  superior-facing faces (normal within 30° of superior, within 15 mm of the top) on each
  side, or given (e.g. the tibial cartilage compartments' centroids). The origin is their
  midpoint; y is the shaft axis from cross-sections 30–150 mm below it (as above); z runs
  from the plateau centres' line (towards the right) made perpendicular to y; x = y × z.

Both need rough directions (*hints*) of superior and right, within 30°: from an image's
patient frame (:func:`patient_frame_hints`) or, for OpenSim bone meshes, their body frame
(:data:`OPENSIM_BODY_HINTS`). The refined axes must agree with the hints within
``MAX_HINT_DEVIATION_DEG``; otherwise the bone, its side or its frame is not what was said,
and :class:`~articular.errors.InputError` names the angle.

All coordinates in mm.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from articular.errors import InputError
from articular.geometry.fits import (
    SphereFit,
    cross_sections,
    fit_line,
    fit_plane,
    fit_sphere,
)
from articular.geometry.registration import rigid_icp
from articular.geometry.surface import Surface

#: (superior, right) of an OpenSim body frame: x anterior, y superior, z right.
OPENSIM_BODY_HINTS = (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
#: Largest accepted angle (degrees) between a refined axis and its hint.
MAX_HINT_DEVIATION_DEG = 30.0
#: Faces are split until no edge is longer than this (mm) before fitting: coarse model meshes
#: (OpenSim's femur_r.vtp has 908 faces) would give a sphere only a few dozen points.
FIT_EDGE_MM = 2.0
#: Condyle faces: outward normal within this half-angle (degrees) of a direction tilted this
#: far (degrees) from posterior towards inferior. The posterior condyles are the circular arcs
#: the tibia rolls on in 10–120° of flexion; on the knee MRI this choice gives sphere residuals
#: of 0.2–0.5 mm, while cones reaching the distal surface give 1.5–3 mm (non-spherical).
CONDYLE_CONE_TILT_DEG, CONDYLE_CONE_HALF_ANGLE_DEG = 15.0, 45.0
#: Shaft window (mm beyond the origin): from max(0.75 widths, 30 mm) to 150 mm or the bone's end.
SHAFT_WINDOW_MM = (30.0, 150.0)
SHAFT_WINDOW_START_WIDTHS = 0.75
#: The shaft window must hold at least this much bone (mm).
MIN_SHAFT_MM = 15.0
#: Cross-section spacing along the shaft (mm).
SECTION_STEP_MM = 1.0
#: A tibial shaft window shorter than this (mm) is too short to give the long axis: a knee MRI
#: shows 5–10 cm of tibia, and axes measured on it depend on the length imaged (Lipps et al.
#: 2012, Am J Sports Med 40: 2731). On the shared MRI the window is 30 mm and its two halves
#: disagree by 19°; on OpenSim's whole generic tibia it is 120 mm (halves 5.8°, axis 1.5° from
#: the model's). ``long_axis="auto"`` then takes the plateau normal with population slopes.
TIBIA_MIN_SHAFT_WINDOW_MM = 60.0
#: Population slopes of the tibial plateau relative to the tibia's long axis (degrees): posterior
#: (MRI, medial and lateral plateaus: 4–7°, SD ≈ 3.5°; Hudek et al. 2009 Clin Orthop 467: 2066,
#: Hashemi et al. 2008 JBJS 90-A: 2724) and coronal (medial side lower: medial proximal tibial
#: angle 87° ± 2°, Paley 2002). A plateau-based long axis inherits their spread (≈ 3–4°).
PLATEAU_POSTERIOR_SLOPE_DEG = 5.0
PLATEAU_CORONAL_SLOPE_DEG = 3.0
#: Source points used by the ICP check of a registration (a regular subset of the faces).
ICP_SOURCE_POINTS = 6000


@dataclass(frozen=True, eq=False)
class AnatomicalFrame:
    """A bone's anatomical frame in the coordinates of the surface it was found on.

    Attributes
    ----------
    bone : {"femur", "tibia"}
    side : {"right", "left"}
    origin_mm : (3,) float, mm
        Femur: midpoint of the condyle sphere centres. Tibia: midpoint of the plateau centres.
    axes : (3, 3) float
        Columns are the unit x (anterior), y (superior) and z (towards the subject's right)
        axes, in the source coordinates; a proper rotation.
    landmarks_mm : dict of str to (3,) float
        Points the frame was built from (condyle or plateau centres, the shaft line's point).
    fit : dict
        Diagnostics: sphere radii and RMS residuals, shaft window and RMS, plateau slope…
    source : str
        Name of the surface.
    """

    bone: str
    side: str
    origin_mm: np.ndarray
    axes: np.ndarray
    landmarks_mm: dict = field(default_factory=dict)
    fit: dict = field(default_factory=dict)
    source: str = "surface"

    @property
    def pose(self) -> np.ndarray:
        """(4, 4) float: maps frame coordinates (mm) to source coordinates (mm)."""
        T = np.eye(4)
        T[:3, :3] = self.axes
        T[:3, 3] = self.origin_mm
        return T

    @property
    def anterior(self) -> np.ndarray:
        return self.axes[:, 0]

    @property
    def superior(self) -> np.ndarray:
        return self.axes[:, 1]

    @property
    def right(self) -> np.ndarray:
        return self.axes[:, 2]

    @property
    def lateral(self) -> np.ndarray:
        """Unit vector towards the lateral side (right for a right leg)."""
        return self.right if self.side == "right" else -self.right

    @property
    def medial(self) -> np.ndarray:
        return -self.lateral

    def direction(self, name: str) -> np.ndarray:
        """Unit vector of an anatomical direction in source coordinates.

        ``name`` is one of superior, inferior, anterior, posterior, medial, lateral, right, left.
        """
        table = {
            "superior": self.superior, "inferior": -self.superior,
            "anterior": self.anterior, "posterior": -self.anterior,
            "right": self.right, "left": -self.right,
            "medial": self.medial, "lateral": self.lateral,
        }
        if name not in table:
            raise InputError(f"direction: expected one of {', '.join(table)}, got {name!r}")
        return table[name].copy()

    @classmethod
    def from_dict(cls, d: dict, *, name: str = "frame") -> "AnatomicalFrame":
        """The inverse of :meth:`to_dict` (e.g. a bone of ``knee_frames.json``); checks the axes.

        Raises
        ------
        InputError
            A key is missing, or the axes are not orthonormal and right-handed (to 1e-6).
        """
        try:
            axes = np.c_[d["anterior"], d["superior"], d["right"]].astype(float)
            origin = np.asarray(d["origin_mm"], float).reshape(3)
            bone, side = str(d["bone"]), str(d["side"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{name}: not an anatomical frame (needs bone, side, origin_mm, anterior, superior, "
                             f"right): {exc!r}") from None
        _check_side(side)
        if axes.shape != (3, 3) or not np.allclose(axes.T @ axes, np.eye(3), atol=1e-6) or np.linalg.det(axes) < 0:
            raise InputError(f"{name}: anterior, superior and right must be orthonormal unit vectors, right-handed")
        return cls(bone, side, origin, axes, {k: np.asarray(v, float) for k, v in d.get("landmarks_mm", {}).items()},
                   dict(d.get("fit", {})), str(d.get("source", name)))

    def to_dict(self) -> dict:
        return {
            "bone": self.bone, "side": self.side, "source": self.source,
            "origin_mm": self.origin_mm.tolist(),
            "anterior": self.anterior.tolist(), "superior": self.superior.tolist(),
            "right": self.right.tolist(),
            "landmarks_mm": {k: np.asarray(v).tolist() for k, v in self.landmarks_mm.items()},
            "fit": self.fit,
        }


#: Anatomical directions → (frame axis index, sign) in a frame's own coordinates (x anterior,
#: y superior, z right); medial and lateral depend on the side (:func:`anatomical_direction`).
ANATOMICAL_DIRECTIONS = {"anterior": (0, 1.0), "posterior": (0, -1.0), "superior": (1, 1.0), "inferior": (1, -1.0),
                         "right": (2, 1.0), "left": (2, -1.0), "medial": (2, None), "lateral": (2, None)}


def anatomical_direction(name: str, side: str) -> np.ndarray:
    """Unit vector of an anatomical direction in a frame's own coordinates (x anterior, y superior, z right).

    ``name`` is one of superior, inferior, anterior, posterior, medial, lateral, right, left;
    medial is −z for a right leg and +z for a left one.
    """
    _check_side(side)
    key = name.strip().lower()
    if key not in ANATOMICAL_DIRECTIONS:
        raise InputError(f"direction {name!r}: expected one of {', '.join(ANATOMICAL_DIRECTIONS)}")
    axis, sign = ANATOMICAL_DIRECTIONS[key]
    if sign is None:
        lateral = 1.0 if side == "right" else -1.0
        sign = lateral if key == "lateral" else -lateral
    v = np.zeros(3)
    v[axis] = sign
    return v


def anatomical_vector(components: dict[str, float], side: str) -> np.ndarray:
    """Sum of magnitudes along named anatomical directions, in a frame's own coordinates.

    ``{"inferior": 700, "anterior": 50}`` is (50, −700, 0). Two names on one axis (superior
    and inferior) are refused: say the net value once.
    """
    v = np.zeros(3)
    used: dict[int, str] = {}
    for name, value in components.items():
        d = anatomical_direction(name, side)
        axis = int(np.flatnonzero(d)[0])
        if axis in used:
            raise InputError(f"directions {used[axis]!r} and {name!r} lie on one axis; give their net value once")
        used[axis] = name
        v += float(value) * d
    return v


def anatomical_axes(names, side: str) -> tuple[bool, bool, bool]:
    """Which of a frame's axes (x anterior–posterior, y superior–inferior, z medial–lateral) are named."""
    mask = [False, False, False]
    for name in names:
        mask[int(np.flatnonzero(anatomical_direction(name, side))[0])] = True
    return tuple(mask)  # type: ignore[return-value]


def patient_frame_hints(frame: str) -> tuple[np.ndarray, np.ndarray]:
    """(superior, right) unit vectors of an image's patient frame.

    Parameters
    ----------
    frame : {"LPS", "RAS"}
        NRRD ``left-posterior-superior`` (+x left) or NIfTI ``RAS`` (+x right).
    """
    key = frame.upper().replace("-", "")
    if key in ("LPS", "LEFTPOSTERIORSUPERIOR"):
        return np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0])
    if key in ("RAS", "RIGHTANTERIORSUPERIOR"):
        return np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    raise InputError(
        f"image frame {frame!r}: anatomical hints are known for LPS (NRRD) and RAS (NIfTI) only; "
        "give superior and right directions explicitly"
    )


def femur_frame(
    bone: Surface,
    *,
    side: str,
    superior_hint,
    right_hint,
) -> AnatomicalFrame:
    """The femur's anatomical frame from its (distal) surface.

    Parameters
    ----------
    bone : Surface
        Closed, outward-oriented femur surface (mm): the whole bone or its distal part,
        reaching at least 45 mm above the condyle centres (``SHAFT_WINDOW_MM[0] +
        MIN_SHAFT_MM``).
    side : {"right", "left"}
    superior_hint, right_hint : (3,) float
        Rough superior and subject-right directions (within 30°).

    Returns
    -------
    AnatomicalFrame

    Raises
    ------
    InputError
        Too few condyle faces, too short a shaft, or axes farther than 30° from the hints.
    """
    _check_side(side)
    sup, right, ant = _hint_frame(superior_hint, right_hint, bone.name)
    s = _fine(bone)
    c, n, a = s.centroids, s.face_normals, s.areas
    h = c @ sup
    h0 = float(h.min())
    near_end = h < h0 + 25.0
    width0 = float(np.ptp(c[near_end] @ right))
    tilt = np.radians(CONDYLE_CONE_TILT_DEG)
    cone = _unit(-np.cos(tilt) * ant - np.sin(tilt) * sup)
    sel = (h < h0 + 0.5 * width0) & (n @ cone > np.cos(np.radians(CONDYLE_CONE_HALF_ANGLE_DEG)))
    ml = c @ right
    mid = float(np.average(ml[sel], weights=a[sel])) if sel.any() else 0.0
    spheres: dict[str, SphereFit] = {}
    for tag, part in (("right", sel & (ml > mid)), ("left", sel & (ml <= mid))):
        if np.count_nonzero(part) < 30:
            raise InputError(
                f"{bone.name}: only {int(part.sum())} posterior–distal faces on the {tag} condyle; "
                "is this a femur with its condyles, and are the superior/right hints right?"
            )
        spheres[tag] = fit_sphere(c[part], a[part])
    c_r, c_l = spheres["right"].center_mm, spheres["left"].center_mm
    z = _unit(c_r - c_l)
    origin = 0.5 * (c_r + c_l)
    width = float(np.linalg.norm(c_r - c_l))
    shaft_point, shaft_dir, shaft_fit = _shaft_axis(s, origin, sup, width, +1, bone.name, "condylar")
    y = _unit(shaft_dir - (shaft_dir @ z) * z)
    x = np.cross(y, z)
    axes = np.c_[x, y, z]
    _check_hints(bone.name, "femur", axes, sup, right, side)
    medial, lateral = ("left", "right") if side == "right" else ("right", "left")
    fit = {
        "method": "spheres on the posterior condyles; shaft from cross-section centroids",
        "medial_condyle_radius_mm": spheres[medial].radius_mm,
        "lateral_condyle_radius_mm": spheres[lateral].radius_mm,
        "medial_condyle_rms_mm": spheres[medial].rms_mm,
        "lateral_condyle_rms_mm": spheres[lateral].rms_mm,
        "condyle_points": [spheres[medial].n_points, spheres[lateral].n_points],
        "intercondylar_distance_mm": width,
        "shaft_angle_to_y_deg": float(np.degrees(np.arccos(np.clip(abs(shaft_dir @ y), -1, 1)))),
        "shaft_direction": shaft_dir.tolist(),
        **shaft_fit,
    }
    landmarks = {"medial_condyle_center": spheres[medial].center_mm,
                 "lateral_condyle_center": spheres[lateral].center_mm, "shaft_point": shaft_point}
    return AnatomicalFrame("femur", side, origin, axes, landmarks, fit, bone.name)


def tibia_frame(
    bone: Surface,
    *,
    side: str,
    superior_hint,
    right_hint,
    medial_plateau_mm=None,
    lateral_plateau_mm=None,
    long_axis: str = "auto",
) -> AnatomicalFrame:
    """The tibia's anatomical frame from its (proximal) surface.

    Parameters
    ----------
    bone : Surface
        Closed, outward-oriented tibia surface (mm), reaching at least 45 mm below the
        plateau centres.
    side : {"right", "left"}
    superior_hint, right_hint : (3,) float
        Rough superior and subject-right directions (within 30°).
    medial_plateau_mm, lateral_plateau_mm : (3,) float, optional
        Plateau centres (e.g. centroids of the tibial cartilage compartments); by default
        found on the bone.
    long_axis : {"auto", "shaft", "plateau"}
        Where y comes from: the shaft's cross-section centroids; the plateau plane's normal
        tilted by the population slopes (``PLATEAU_POSTERIOR_SLOPE_DEG`` anteriorly,
        ``PLATEAU_CORONAL_SLOPE_DEG`` laterally); or ``"auto"``: the shaft unless its window is
        shorter than ``TIBIA_MIN_SHAFT_WINDOW_MM`` (a knee MRI's metaphysis). ``fit["long_axis_from"]``
        says which, and ``fit["shaft_to_plateau_axis_deg"]`` how far the two lie apart.

    Returns
    -------
    AnatomicalFrame
    """
    _check_side(side)
    sup, right, _ = _hint_frame(superior_hint, right_hint, bone.name)
    s = _fine(bone)
    c, n, a = s.centroids, s.face_normals, s.areas
    h = c @ sup
    top = (h > h.max() - 15.0) & (n @ sup > np.cos(np.radians(30.0)))
    if np.count_nonzero(top) < 20:
        raise InputError(f"{bone.name}: no superior-facing plateau found within 15 mm of the top; "
                         "is this a tibia, and is the superior hint right?")
    ml = c @ right
    mid = float(np.average(ml[top], weights=a[top]))
    found = {}
    for tag, part in (("right", top & (ml > mid)), ("left", top & (ml <= mid))):
        found[tag] = np.average(c[part], axis=0, weights=a[part])
    medial_tag, lateral_tag = ("left", "right") if side == "right" else ("right", "left")
    med = found[medial_tag] if medial_plateau_mm is None else np.asarray(medial_plateau_mm, float)
    lat = found[lateral_tag] if lateral_plateau_mm is None else np.asarray(lateral_plateau_mm, float)
    c_r, c_l = (lat, med) if side == "right" else (med, lat)
    origin = 0.5 * (c_r + c_l)
    width = float(np.linalg.norm(c_r - c_l))
    if width < 5.0:
        raise InputError(f"{bone.name}: the medial and lateral plateau centres are {width:.1f} mm apart; "
                         "they must be two compartments")
    if long_axis not in ("auto", "shaft", "plateau"):
        raise InputError(f"long_axis: expected 'auto', 'shaft' or 'plateau', got {long_axis!r}")
    shaft_point, shaft_dir, shaft_fit = _shaft_axis(s, origin, sup, width, -1, bone.name, "plateau")
    _, normal, plane_rms = fit_plane(c[top], a[top])
    normal = normal if normal @ sup > 0 else -normal
    plateau_dir = _plateau_long_axis(normal, c_r - c_l, side)
    window = shaft_fit["shaft_window_mm"][1] - shaft_fit["shaft_window_mm"][0]
    use_plateau = long_axis == "plateau" or (long_axis == "auto" and window < TIBIA_MIN_SHAFT_WINDOW_MM)
    y = plateau_dir if use_plateau else shaft_dir
    z = _unit((c_r - c_l) - ((c_r - c_l) @ y) * y)
    x = np.cross(y, z)
    axes = np.c_[x, y, z]
    _check_hints(bone.name, "tibia", axes, sup, right, side)
    slope = float(np.degrees(np.arctan2(-(normal @ x), normal @ y)))  # + : plateau falls posteriorly
    fit = {
        "method": "plateau centres and shaft from cross-section centroids (Grood & Suntay)",
        "plateau_centres_from": "bone" if medial_plateau_mm is None else "given",
        "plateau_width_mm": width,
        "plateau_plane_rms_mm": plane_rms,
        "posterior_slope_deg": slope,
        "long_axis_from": (f"plateau normal with population slopes ({PLATEAU_POSTERIOR_SLOPE_DEG:g}° posterior, "
                           f"{PLATEAU_CORONAL_SLOPE_DEG:g}° coronal)") if use_plateau else "shaft",
        "shaft_to_plateau_axis_deg": float(np.degrees(np.arccos(np.clip(shaft_dir @ plateau_dir, -1.0, 1.0)))),
        "shaft_direction": shaft_dir.tolist(),
        **shaft_fit,
    }
    landmarks = {"medial_plateau_center": med, "lateral_plateau_center": lat, "shaft_point": shaft_point}
    return AnatomicalFrame("tibia", side, origin, axes, landmarks, fit, bone.name)


@dataclass(frozen=True)
class KneeAngles:
    """Tibiofemoral joint angles and translations (Grood & Suntay 1983).

    Axes: e1 = femoral z (flexion), e3 = tibial y (long axis), e2 = e3 × e1 (floating).

    Attributes
    ----------
    flexion_deg : float
        Positive in flexion (the tibia's long axis turning towards the femur's anterior).
    adduction_deg : float
        Positive in adduction (varus).
    internal_rotation_deg : float
        Positive when the tibia is rotated internally relative to the femur.
    medial_mm, anterior_mm, superior_mm : float
        Position of the tibial origin relative to the femoral origin along e1 (towards
        medial), e2 (anterior at zero flexion) and e3 (superior: negative is joint
        separation along the tibia's axis).
    """

    flexion_deg: float
    adduction_deg: float
    internal_rotation_deg: float
    medial_mm: float
    anterior_mm: float
    superior_mm: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def knee_angles(femur: AnatomicalFrame, tibia: AnatomicalFrame) -> KneeAngles:
    """Grood–Suntay angles of the tibia relative to the femur, both frames in one space."""
    if femur.side != tibia.side:
        raise InputError(f"knee angles: femur is {femur.side}, tibia is {tibia.side}")
    sign = 1.0 if femur.side == "right" else -1.0
    e1 = femur.right
    e3 = tibia.superior
    e2 = np.cross(e3, e1)
    norm = np.linalg.norm(e2)
    if norm < 1e-6:
        raise InputError("knee angles: the tibial long axis is parallel to the femoral flexion axis")
    e2 /= norm
    flexion = np.degrees(np.arctan2(-(e2 @ femur.superior), e2 @ femur.anterior))
    adduction = sign * np.degrees(np.arcsin(np.clip(e3 @ e1, -1.0, 1.0)))
    rotation = sign * np.degrees(np.arctan2(e2 @ tibia.right, e2 @ tibia.anterior))
    d = tibia.origin_mm - femur.origin_mm
    return KneeAngles(float(flexion), float(adduction), float(rotation),
                      float(-sign * (d @ e1)), float(d @ e2), float(d @ e3))


@dataclass(frozen=True)
class FrameRegistration:
    """Rigid pose from one bone's anatomical frame onto another's, and how well the bones agree.

    Attributes
    ----------
    pose : (4, 4) float
        Maps source coordinates (mm) to target coordinates (mm): ``target.pose @ inv(source.pose)``.
    scale : float
        Size ratio target/source (intercondylar distance or plateau width); the pose is
        rigid, the ratio is reported so that a user can judge whether a model's bone fits.
    icp_rotation_deg, icp_translation_mm : float
        How far a trimmed ICP of the scaled source surface onto the target surface moves it
        from the frame-based pose: the disagreement of two independent registrations.
    surface_rms_mm : float
        RMS distance of the ICP pairs kept (the source surface scaled to the target's size).
    """

    pose: np.ndarray
    scale: float
    icp_rotation_deg: float
    icp_translation_mm: float
    surface_rms_mm: float

    def to_dict(self) -> dict:
        return {"pose": self.pose.tolist(), "scale": self.scale,
                "icp_rotation_deg": self.icp_rotation_deg, "icp_translation_mm": self.icp_translation_mm,
                "surface_rms_mm": self.surface_rms_mm}


def frame_registration(
    source: AnatomicalFrame,
    target: AnatomicalFrame,
    source_surface: Surface | None = None,
    target_surface: Surface | None = None,
    *,
    trim_mm: float = 5.0,
) -> FrameRegistration:
    """Map a bone found in one space (an MRI) into another (a model's body frame) by its frames.

    The pose aligns the frames (origin on origin, axes on axes). With both surfaces given,
    the source surface — scaled about its origin by the size ratio, so that a generic model
    bone and a subject's bone can be compared — is refined onto the target surface by
    trimmed ICP within the region the source covers, and the size of that correction is the
    registration error reported.
    """
    if source.bone != target.bone:
        raise InputError(f"frame registration: a {source.bone} cannot be registered to a {target.bone}")
    T = target.pose @ np.linalg.inv(source.pose)
    key = "intercondylar_distance_mm" if source.bone == "femur" else "plateau_width_mm"
    scale = float(target.fit[key] / source.fit[key])
    if source_surface is None or target_surface is None:
        return FrameRegistration(T, scale, float("nan"), float("nan"), float("nan"))
    angle, shift, rms = surface_disagreement(source_surface, target_surface, T, target.pose, scale=scale,
                                             trim_mm=trim_mm)
    return FrameRegistration(T, scale, angle, shift, rms)


def surface_disagreement(
    source_surface: Surface,
    target_surface: Surface,
    pose: np.ndarray,
    frame_pose: np.ndarray,
    *,
    scale: float = 1.0,
    trim_mm: float = 5.0,
) -> tuple[float, float, float]:
    """How far a trimmed ICP moves a registered surface onto another: an independent check.

    Parameters
    ----------
    source_surface, target_surface : Surface
        The registered bone (source coordinates, mm) and the bone it should lie on (target
        coordinates, mm), e.g. an MRI femur and a model's femur mesh.
    pose : (4, 4) float
        The registration being checked: source → target coordinates.
    frame_pose : (4, 4) float
        A frame in target coordinates (its y along the bone) about whose origin the source is
        scaled and within whose y extent of the source the target is cut (a whole model femur
        against the distal end an MRI shows).
    scale : float
        Size ratio target/source (1 for the same subject).

    Returns
    -------
    rotation_deg, translation_mm, rms_mm : float
        The ICP correction (rotation angle, translation of the frame origin) and the RMS
        distance of the point pairs kept (within ``trim_mm``).
    """
    to_frame = np.linalg.inv(frame_pose)
    src = _fine(source_surface)
    every = max(1, src.n_faces // ICP_SOURCE_POINTS)  # a regular subset: the pose needs thousands, not 10⁵
    pts = (np.c_[src.centroids[::every], np.ones(len(src.centroids[::every]))] @ (to_frame @ pose).T)[:, :3] * scale
    tgt = _fine(target_surface)
    tgt_pts = (np.c_[tgt.centroids, np.ones(tgt.n_faces)] @ to_frame.T)[:, :3]
    lo, hi = pts[:, 1].min() - trim_mm, pts[:, 1].max() + trim_mm
    tgt_pts = tgt_pts[(tgt_pts[:, 1] >= lo) & (tgt_pts[:, 1] <= hi)]
    if len(tgt_pts) < 20:
        raise InputError(f"{target_surface.name}: fewer than 20 faces lie where the registered "
                         f"{source_surface.name} is; the two do not overlap")
    D, _ = rigid_icp(pts, tgt_pts, np.eye(4), weights=src.areas[::every], trim_mm=trim_mm)
    dist, _ = cKDTree(tgt_pts).query(pts @ D[:3, :3].T + D[:3, 3])
    kept = dist[dist <= trim_mm] if np.any(dist <= trim_mm) else dist
    angle = float(np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1.0, 1.0))))
    return angle, float(np.linalg.norm(D[:3, 3])), float(np.sqrt(np.mean(kept**2)))


# --- helpers ----------------------------------------------------------------------------------
def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _check_side(side: str) -> None:
    if side not in ("right", "left"):
        raise InputError(f"side: expected 'right' or 'left', got {side!r}")


def _hint_frame(superior_hint, right_hint, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sup = _unit(superior_hint)
    r = np.asarray(right_hint, float)
    if abs(_unit(r) @ sup) > np.cos(np.radians(60.0)):
        raise InputError(f"{name}: the superior and right hints are {np.degrees(np.arccos(abs(_unit(r) @ sup))):.0f}° "
                         "apart; they must be roughly perpendicular")
    right = _unit(r - (r @ sup) * sup)
    return sup, right, np.cross(sup, right)


def _plateau_long_axis(normal: np.ndarray, right_line: np.ndarray, side: str) -> np.ndarray:
    """The tibia's long axis from its plateau normal: the normal falls posteriorly by the
    population posterior slope and medially by the coronal slope, so the axis is the normal
    tilted back anteriorly and laterally by those angles."""
    y0 = _unit(normal)
    z0 = _unit(right_line - (right_line @ y0) * y0)
    x0 = np.cross(y0, z0)
    lateral = 1.0 if side == "right" else -1.0
    return _unit(y0 + np.tan(np.radians(PLATEAU_POSTERIOR_SLOPE_DEG)) * x0
                 + lateral * np.tan(np.radians(PLATEAU_CORONAL_SLOPE_DEG)) * z0)


def _fine(surface: Surface) -> Surface:
    """``surface`` with edges split to ≤ ``FIT_EDGE_MM`` (unchanged if already fine)."""
    edges = surface.vertices[surface.faces[:, [1, 2, 0]]] - surface.vertices[surface.faces]
    if np.linalg.norm(edges, axis=2).max() <= FIT_EDGE_MM:
        return surface
    import trimesh

    v, f = trimesh.remesh.subdivide_to_size(surface.vertices, surface.faces, max_edge=FIT_EDGE_MM)
    return Surface(v, f, surface.name, check=False)


def _shaft_axis(s: Surface, origin, sup, width: float, direction: int, name: str, what: str
                ) -> tuple[np.ndarray, np.ndarray, dict]:
    """Line through cross-section centroids in the shaft window beyond ``origin`` along ±sup.

    Also reports the angle between the lines of the window's two halves: how well the
    (often short, metaphyseal) piece of shaft determines the axis.
    """
    axis = sup * direction
    h = s.vertices @ axis
    o = origin @ axis
    start = o + max(SHAFT_WINDOW_START_WIDTHS * width, SHAFT_WINDOW_MM[0])
    stop = min(o + SHAFT_WINDOW_MM[1], h.max() - 2.0)
    if stop - start < MIN_SHAFT_MM:
        where = "condyle" if what == "condylar" else "plateau"
        other = o - h.min()   # how far the bone reaches the other way
        hint = (f"; it reaches {other:.0f} mm the other way: the image's orientation (the header's space or affine, "
                "LPS against RAS, a flipped axis) more likely than the segmentation is wrong"
                if other > 2.0 * (h.max() - o) and other > start - o + MIN_SHAFT_MM else
                "; segment more of the shaft or register with landmarks")
        raise InputError(
            f"{name}: the bone reaches {h.max() - o:.1f} mm beyond the {where} centres along the image's "
            f"{'superior' if direction > 0 else 'inferior'} direction; a shaft axis needs "
            f"{start - o + MIN_SHAFT_MM + 2:.1f} mm" + hint
        )
    d = axis
    for _ in range(2):   # sections normal to the hint, then normal to the first estimate
        heights = np.arange(start, stop + 1e-9, SECTION_STEP_MM)
        areas, cents = cross_sections(s, d, heights + (origin @ d) - o)
        ok = areas > 0
        if np.count_nonzero(ok) < 6:
            raise InputError(f"{name}: fewer than 6 cross-sections of the shaft; is the surface closed?")
        point, line, rms = fit_line(cents[ok])
        d = line if line @ axis > 0 else -line
    idx = np.flatnonzero(ok)
    halves = [fit_line(cents[idx[: len(idx) // 2]])[1], fit_line(cents[idx[len(idx) // 2:]])[1]]
    spread = float(np.degrees(np.arccos(np.clip(abs(halves[0] @ halves[1]), -1.0, 1.0))))
    return point, d * direction, {
        "shaft_window_mm": [float(start - o), float(stop - o)],
        "shaft_sections": int(np.count_nonzero(ok)), "shaft_rms_mm": rms,
        "shaft_halves_angle_deg": spread,
        "shaft_mean_area_mm2": float(areas[ok].mean()),
    }


def _check_hints(name: str, bone: str, axes: np.ndarray, sup: np.ndarray, right: np.ndarray, side: str) -> None:
    for label, axis, hint in (("superior (y)", axes[:, 1], sup), ("right (z)", axes[:, 2], right)):
        angle = float(np.degrees(np.arccos(np.clip(axis @ hint, -1.0, 1.0))))
        if angle > MAX_HINT_DEVIATION_DEG:
            raise InputError(
                f"{name}: the {bone}'s {label} axis found is {angle:.0f}° from the expected direction "
                f"(more than {MAX_HINT_DEVIATION_DEG:g}°): is it a {bone}, is it a {side} leg, and is the "
                "image or model frame as stated?"
            )
