"""A parametric hip: femoral-head and acetabular cartilage with varying thickness.

Frame (pelvis, right hip, as OpenSim's gait models): origin at the hip joint centre,
x anterior, y superior, z lateral. The femoral head cartilage is a spherical cap about the
femoral neck axis; the acetabular cartilage is a horseshoe-shaped (lunate) concave cap about
the acetabular axis, with the fossa and the inferior notch left bare.

Default dimensions are typical adult values: femoral head (articular) radius 25 mm
(Lenaerts et al. 2009: 21–27 mm, whole-head diameters 40–54 mm), radial clearance 0.1 mm,
cartilage 1.0–2.2 mm thick and thickest in the superior, load-bearing region (Shepherd &
Seedhom 1999, Ann Rheum Dis 58:27–34, doi:10.1136/ard.58.1.27), acetabular inclination 45°
and anteversion 20°.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from articular._validate import as_array, as_count
from articular.errors import InputError
from articular.geometry.primitives import spherical_cap
from articular.geometry.surface import Surface
from articular.geometry.transforms import rotation_matrix


@dataclass(frozen=True)
class HipGeometry:
    """Articular surfaces (pelvis frame, mm) with per-face cartilage thickness (mm).

    Attributes
    ----------
    femoral : Surface
        Femoral-head articular surface, normals outward (towards the acetabulum).
    acetabular : Surface
        Acetabular articular surface, normals towards the head centre.
    femoral_thickness_mm, acetabular_thickness_mm : (m,) float, mm
    center_mm : (3,) float, mm
        Hip joint centre (the head centre).
    """

    femoral: Surface
    acetabular: Surface
    femoral_thickness_mm: np.ndarray
    acetabular_thickness_mm: np.ndarray
    center_mm: np.ndarray


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _align_z_to(direction) -> np.ndarray:
    """Rotation (4×4) taking +z onto ``direction``."""
    d = _unit(direction)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.eye(4) if d[2] > 0 else rotation_matrix([1, 0, 0], np.pi)
    return rotation_matrix(axis / s, np.arctan2(s, z @ d))


def acetabular_axis(inclination_deg: float = 45.0, anteversion_deg: float = 20.0) -> np.ndarray:
    """Unit vector from the head centre to the acetabular pole (pelvis frame, right hip).

    The cup opening faces lateral, inferior and anterior; the pole (the deepest point of the
    socket) is the opposite direction: medial, superior and posterior.
    """
    inc, av = np.radians(inclination_deg), np.radians(anteversion_deg)
    opening = np.array([np.sin(av) * np.sin(inc), -np.cos(inc), np.cos(av) * np.sin(inc)])
    return -_unit(opening)


#: Largest ``n_rings`` of the parametric hip: ≈ 6·n² faces per surface, 2 M faces at 577.
MAX_HIP_RINGS = 577


def check_hip_dimensions(
    *,
    head_radius_mm: float,
    clearance_mm: float = 0.1,
    femoral_thickness_mm: tuple[float, float] = (1.0, 2.2),
    acetabular_thickness_mm: tuple[float, float] = (1.0, 2.0),
    n_rings: int = 50,
) -> None:
    """Refuse hip dimensions that would build a meaningless or oversized model.

    Raises
    ------
    InputError
        A non-positive or non-finite radius or thickness, min > max thickness, cartilage at
        least as thick as the head radius, a negative clearance, or a mesh above
        :data:`MAX_HIP_RINGS` rings (the message gives the face count it would have).
    """
    r = float(head_radius_mm)
    if not np.isfinite(r) or not 2.0 <= r <= 100.0:
        raise InputError(f"head_radius_mm (--head-radius): expected a radius in mm from 2 to 100, got {head_radius_mm}; "
                         "a human femoral head is ≈ 20–28 mm in radius")
    if not np.isfinite(clearance_mm) or clearance_mm < 0:
        raise InputError(f"clearance_mm: must be ≥ 0 mm, got {clearance_mm}")
    for name, pair in (("femoral_thickness_mm", femoral_thickness_mm),
                       ("acetabular_thickness_mm", acetabular_thickness_mm)):
        lo, hi = as_array(pair, name=name, shape=(2,), positive=True)
        if lo > hi:
            raise InputError(f"{name}: (rim, superior) thickness must have rim ≤ superior, got {tuple(pair)}")
        if hi >= 0.5 * r:
            raise InputError(f"{name}: {hi:g} mm of cartilage on a {r:g} mm head radius is not a joint "
                             "surface layer; check the units (mm) of both")
    as_count(n_rings, name="n_rings", minimum=4, maximum=MAX_HIP_RINGS,
             hint=" (≈ 6·n² faces per surface; 50 gives ≈ 15,000)")


#: Anatomical directions of the pelvis (and femur) frame the hip is built in — OpenSim's body
#: convention, x anterior, y superior — for labelling maps (reports.figures.draw_orientation).
PELVIS_AXES = {"anterior": (1.0, 0.0, 0.0), "superior": (0.0, 1.0, 0.0)}


def parametric_hip(
    *,
    head_radius_mm: float = 25.0,
    clearance_mm: float = 0.1,
    femoral_thickness_mm: tuple[float, float] = (1.0, 2.2),
    acetabular_thickness_mm: tuple[float, float] = (1.0, 2.0),
    inclination_deg: float = 45.0,
    anteversion_deg: float = 20.0,
    neck_axis=(0.25, 0.55, -0.8),
    n_rings: int = 50,
    center_mm=(0.0, 0.0, 0.0),
) -> HipGeometry:
    """Build the parametric hip.

    Parameters
    ----------
    head_radius_mm : float, mm
        Radius of the femoral articular surface.
    clearance_mm : float, mm
        Radial gap between the articular surfaces when concentric (acetabular radius =
        head radius + clearance).
    femoral_thickness_mm, acetabular_thickness_mm : (min, max) floats, mm
        Thickness at the rim and at the superior load-bearing zone; it varies smoothly
        (cosine of the angle from the superior direction) in between.
    inclination_deg, anteversion_deg : float, degrees
        Acetabular orientation (radiographic definitions).
    neck_axis : 3 floats
        Femoral neck axis, from the neck towards the head centre: the pole of the head's
        cartilage cap (superior, medial and a little anterior by default).
    n_rings : int
        Mesh density; faces ≈ 6·n_rings² per surface before the fossa is removed.
    center_mm : 3 floats, mm
        Hip joint centre.
    """
    check_hip_dimensions(head_radius_mm=head_radius_mm, clearance_mm=clearance_mm,
                         femoral_thickness_mm=femoral_thickness_mm,
                         acetabular_thickness_mm=acetabular_thickness_mm, n_rings=n_rings)
    c = as_array(center_mm, name="center_mm", shape=(3,))
    up = np.array([0.0, 1.0, 0.0])

    head = spherical_cap(head_radius_mm, 105.0, n_rings, name="femoral_cartilage")
    head = head.transformed(_align_z_to(_unit(neck_axis)))
    pole = acetabular_axis(inclination_deg, anteversion_deg)
    cup = spherical_cap(head_radius_mm + clearance_mm, 88.0, n_rings, inward=True, name="acetabular_cartilage")
    cup = cup.transformed(_align_z_to(pole))
    # Lunate surface: remove the fossa (within 28° of the pole) and the inferior notch.
    dirs = _unit_rows(cup.centroids)
    fossa = dirs @ pole > np.cos(np.radians(28.0))
    inferior = _unit(np.cross(np.cross(pole, -up), pole))  # towards the notch, ⟂ pole
    tangential = dirs - (dirs @ pole)[:, None] * pole
    tangential = _unit_rows(tangential)
    notch = (tangential @ inferior > np.cos(np.radians(30.0))) & (dirs @ pole < np.cos(np.radians(20.0)))
    cup = cup.submesh(~(fossa | notch), name="acetabular_cartilage")

    def thickness(surf: Surface, lo_hi) -> np.ndarray:
        lo, hi = lo_hi
        w = np.clip(_unit_rows(surf.centroids) @ up, 0.0, 1.0)
        return lo + (hi - lo) * w**1.5

    h_head = thickness(head, femoral_thickness_mm)  # about the centre, before moving it there
    h_cup = thickness(cup, acetabular_thickness_mm)
    shift = np.eye(4)
    shift[:3, 3] = c
    return HipGeometry(
        femoral=head.transformed(shift),
        acetabular=cup.transformed(shift),
        femoral_thickness_mm=h_head,
        acetabular_thickness_mm=h_cup,
        center_mm=c,
    )


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)
