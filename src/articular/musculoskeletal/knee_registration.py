"""Put an imaged knee (femur and tibia frames found on its bones) into a model's femur and tibia.

Femur: the MRI femur's anatomical frame (condyle-sphere knee centre, condylar axis, shaft) is
laid onto the model's femoral frame (:class:`~articular.musculoskeletal.model_knee.ModelKnee`):
knee centre on knee centre, condylar axis on the model's flexion axis, and the MRI shaft's
sagittal projection on the model's mechanical axis (knee centre → hip centre). What is left to
compare is the frontal plane: the MRI shaft (the *anatomical* axis of the distal femur) lies
at an angle to the model's mechanical axis — in people, 5–7° with the shaft pointing
superolaterally (the anatomical–mechanical angle; Moreland et al. 1987, JBJS 69-A: 745–749,
mean 6° ± 1°). That angle is reported; beyond ``MAX_FEMUR_FRONTAL_DEG`` the bones cannot be
matched (a wrong side, frame or bone) and the registration is refused.

Tibia: the scanned tibia stays where the scan put it relative to the femur. The model's
flexion coordinate is set to the scan's Grood–Suntay flexion, and the tibia is carried into
the tibia body with the model's pose there. So at that coordinate value the model reproduces
the scanned knee exactly; what the model's knee cannot reproduce (its fixed or coupled
adduction, rotation and translations against the scan's) is reported as the tibial residual:
the angle between the MRI tibia's long axis and the tibia body's y, the rotation about it,
and the offset of the plateau centre from the tibia body's origin. A long-axis angle beyond
``MAX_TIBIA_AXIS_DEG`` is refused.

All lengths in mm, angles in degrees. Transforms map MRI coordinates (mm) to body
coordinates (mm); divide the translation by 1000 for OpenSim's metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from articular.errors import InputError
from articular.geometry.anatomical_frames import AnatomicalFrame, knee_angles
from articular.musculoskeletal.model_knee import ModelKnee

#: Largest frontal-plane angle (degrees) between the MRI femoral shaft and the model's
#: mechanical axis: 5–7° is anatomical (Moreland et al. 1987); 15° is 9° beyond the mean,
#: far outside the healthy range (± 1° SD) but inside what a short imaged shaft can give.
MAX_FEMUR_FRONTAL_DEG = 15.0
#: Largest angle (degrees) between the MRI tibia's long axis and the tibia body's y at the
#: scanned flexion. A knee MRI images 5–10 cm of tibia, whose axis is uncertain by several
#: degrees (the two halves of the shaft window disagree by up to 15° on the shared knee).
MAX_TIBIA_AXIS_DEG = 20.0


@dataclass(frozen=True)
class KneeRegistration:
    """Rigid transforms of an imaged knee into a model's femur and tibia bodies, and their fit.

    Attributes
    ----------
    femur_to_model, tibia_to_model : (4, 4) float
        Map MRI coordinates (mm) to femur / tibia body coordinates (mm).
    scan_flexion_deg : float
        Grood–Suntay flexion of the scanned knee.
    coordinate_deg : float
        Value of the model's flexion coordinate that matches it.
    femur_frontal_deg : float
        Frontal-plane angle from the model's mechanical axis to the MRI femoral shaft,
        positive when the shaft points superolaterally (anatomical: 5–7°).
    tibia_axis_deg : float
        Angle between the MRI tibia's long axis and the tibia body's y at the scanned pose.
    tibia_adduction_deg, tibia_rotation_deg : float
        Grood–Suntay adduction and internal rotation of the MRI tibia relative to the model's
        tibia at the scanned flexion (what the model's knee does not reproduce).
    tibia_offset_mm : (3,) float
        MRI tibial origin (midpoint of the plateau centres) in the tibia body frame.
    intercondylar_distance_mm, plateau_width_mm : float
        Sizes of the imaged knee (condyle sphere centres' distance, plateau centres'), to
        compare with a model's bones.
    """

    femur_to_model: np.ndarray
    tibia_to_model: np.ndarray
    scan_flexion_deg: float
    coordinate_deg: float
    femur_frontal_deg: float
    tibia_axis_deg: float
    tibia_adduction_deg: float
    tibia_rotation_deg: float
    tibia_offset_mm: np.ndarray
    intercondylar_distance_mm: float
    plateau_width_mm: float

    def to_dict(self) -> dict:
        return {
            "femur_to_model": self.femur_to_model.tolist(), "tibia_to_model": self.tibia_to_model.tolist(),
            "scan_flexion_deg": self.scan_flexion_deg, "coordinate_deg": self.coordinate_deg,
            "femur_frontal_deg": self.femur_frontal_deg, "tibia_axis_deg": self.tibia_axis_deg,
            "tibia_adduction_deg": self.tibia_adduction_deg, "tibia_rotation_deg": self.tibia_rotation_deg,
            "tibia_offset_mm": self.tibia_offset_mm.tolist(),
            "intercondylar_distance_mm": self.intercondylar_distance_mm, "plateau_width_mm": self.plateau_width_mm,
            "limits_deg": {"femur_frontal": MAX_FEMUR_FRONTAL_DEG, "tibia_axis": MAX_TIBIA_AXIS_DEG},
        }


def register_knee(femur: AnatomicalFrame, tibia: AnatomicalFrame, knee: ModelKnee) -> KneeRegistration:
    """Transforms of an imaged femur and tibia (frames in one image space) into a model's bodies.

    Parameters
    ----------
    femur, tibia : AnatomicalFrame
        Found on the MRI bones (:func:`~articular.geometry.anatomical_frames.femur_frame`,
        :func:`~articular.geometry.anatomical_frames.tibia_frame`), same side.
    knee : ModelKnee
        The model's knee on that side.

    Raises
    ------
    InputError
        Sides differ, the scanned flexion lies outside the model's range, or the bones
        cannot be matched (angles beyond ``MAX_FEMUR_FRONTAL_DEG`` / ``MAX_TIBIA_AXIS_DEG``).
    """
    if not (femur.side == tibia.side == knee.side):
        raise InputError(f"knee registration: the femur is {femur.side}, the tibia {tibia.side} and the model's "
                         f"knee ({knee.joint}) {knee.side}; all three must be one side")
    M = knee.femoral_frame
    T_f = M.pose @ np.linalg.inv(femur.pose)
    frontal = _frontal_tilt(femur, np.asarray(femur.fit["shaft_direction"], float)) - \
        _frontal_tilt(M, knee.hip_center_mm - knee.center_mm)
    if abs(frontal) > MAX_FEMUR_FRONTAL_DEG:
        raise InputError(
            f"{femur.source or 'the imaged knee'} against {knee.model}: the imaged femur's shaft lies {frontal:+.1f}° "
            "(frontal plane, + lateral) from the mechanical "
            f"axis of {knee.femur_body} once the condylar axes are matched — more than {MAX_FEMUR_FRONTAL_DEG:g}° "
            "(anatomical: 5–7°). The bones cannot be matched: check the side, the image frame (a mirrored image, "
            "LPS against RAS), and that the "
            "model's femur frame is x anterior, y superior, z right"
        )
    angles = knee_angles(femur, tibia)
    P, q = knee.tibia_pose_at(angles.flexion_deg)
    T_t = np.linalg.inv(P) @ T_f
    axes = T_t[:3, :3] @ tibia.axes  # the MRI tibia's axes in the tibia body frame
    origin = T_t[:3, :3] @ tibia.origin_mm + T_t[:3, 3]
    long_axis = float(np.degrees(np.arccos(np.clip(axes[1, 1], -1.0, 1.0))))
    if long_axis > MAX_TIBIA_AXIS_DEG:
        raise InputError(
            f"{tibia.source or 'the imaged knee'} against {knee.model}: at the scanned flexion ({angles.flexion_deg:.1f}°, "
            f"{knee.coordinate} = {q:.1f}°) the imaged "
            f"tibia's long axis lies {long_axis:.1f}° from {knee.tibia_body}'s y — more than {MAX_TIBIA_AXIS_DEG:g}°. "
            "The bones cannot be matched: check the side, the image frame and the tibial labels"
        )
    # the MRI tibia relative to the model's (taken as the reference of Grood–Suntay angles)
    reference = AnatomicalFrame("femur", tibia.side, np.zeros(3), np.eye(3), source=knee.tibia_body)
    residual = knee_angles(reference, AnatomicalFrame("tibia", tibia.side, origin, axes, source=tibia.source))
    return KneeRegistration(T_f, T_t, float(angles.flexion_deg), q, float(frontal), long_axis,
                            float(residual.adduction_deg), float(residual.internal_rotation_deg), origin,
                            float(femur.fit["intercondylar_distance_mm"]), float(tibia.fit["plateau_width_mm"]))


def _frontal_tilt(frame: AnatomicalFrame, direction: np.ndarray) -> float:
    """Angle (degrees) of ``direction`` from the frame's y in its frontal plane, + lateral."""
    d = frame.axes.T @ (direction / np.linalg.norm(direction))
    lateral = d[2] if frame.side == "right" else -d[2]
    return float(np.degrees(np.arctan2(lateral, d[1])))
