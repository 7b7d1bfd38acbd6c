"""The 3-D Hertz check: a rigid sphere pressed into an elastic block, against the closed form.

A quarter of the problem (symmetry planes x = 0 and y = 0): a block of ``domain × domain ×
domain`` (mm) whose element size is ``element_mm`` up to 1.3 contact radii from the axis and
1 contact radius below the surface, then grows by 1.5 per element; its bottom held in z. The
sphere is a rigid one-element-thick cap (reference node at its centre). The contact is
frictionless penalty, slope 100·E/h (an overclosure error of p₀·h/(100·E) ≈ 10⁻⁴ of the
depth). Linear geometry and material: Hertz's own assumptions.

What the closed form does not contain, and the tolerances must cover (docs/fe3d.md, measured):
the finite block (bottom at ``domain`` below the surface: ≈ +0.6·a/domain in force), and the
discretisation (the contact edge smeared over one element: ≈ +2 % in force at a/8, the
pressure within 0.5 % of Hertz inside 0.8·a).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from articular.errors import InputError
from articular.fe.closed_form import effective_modulus, hertz_contact_radius, hertz_force, hertz_peak_pressure
from articular.fe.solid3d.deck import ContactPair, LoadStep, Part, SolidModel, Support
from articular.fe.solid3d.mesh import box_mesh, graded_axis, sphere_cap_mesh
from articular.fe.solid3d.run import SolidResult

__all__ = ["HertzCase", "hertz_model", "hertz_comparison"]

#: The result is a quarter: forces and areas × 4.
SYMMETRY = 4


@dataclass(frozen=True)
class HertzCase:
    """Sphere radius, depth (or force), block elasticity and mesh (mm, N, MPa)."""

    radius_mm: float = 10.0
    depth_mm: float = 0.1
    modulus_MPa: float = 10.0
    poisson: float = 0.3
    element_mm: float | None = None        # default: contact radius / 8
    domain_mm: float | None = None         # default: 30 contact radii
    element_type: str = "C3D8I"
    control: str = "displacement"          # or "force": approach to 0.3·depth, then the Hertz force
    force_N: float | None = None           # force control: the whole sphere's force (default: Hertz's at depth)

    @property
    def contact_radius_mm(self) -> float:
        return hertz_contact_radius(self.depth_mm, self.radius_mm)

    @property
    def element_size_mm(self) -> float:
        """``element_mm``, or a/8 when not given."""
        return self.element_mm or self.contact_radius_mm / 8.0

    @property
    def E_star_MPa(self) -> float:
        return effective_modulus(self.modulus_MPa, self.poisson)


def hertz_model(case: HertzCase = HertzCase()) -> SolidModel:
    """The quarter model of ``case`` (module docstring)."""
    if case.control not in ("displacement", "force"):
        raise InputError(f"Hertz case: control must be 'displacement' or 'force', not {case.control!r}")
    if not (0 < case.depth_mm < 0.1 * case.radius_mm):
        raise InputError(f"Hertz case: depth {case.depth_mm} mm must be positive and below a tenth of the radius "
                         f"({case.radius_mm} mm) for Hertz's small-contact assumptions")
    a = case.contact_radius_mm
    h = case.element_size_mm
    L = case.domain_mm or 30.0 * a
    x = graded_axis(L, h, 1.3 * a, 1.5)
    z = -graded_axis(L, h, 1.0 * a, 1.5)[::-1]
    block = box_mesh(x, x, z)
    top_el = block.faces["top"]
    centre = block.nodes_mm[block.elements[top_el]].mean(axis=1)
    near = top_el[(centre[:, 0] < 2.0 * a) & (centre[:, 1] < 2.0 * a)]
    cap_x = graded_axis(2.0 * a, 0.8 * h, 2.0 * a)
    cap = sphere_cap_mesh(case.radius_mm, cap_x, cap_x, thickness_mm=0.5 * a)
    parts = (
        Part("block", block.nodes_mm, block.elements, case.element_type,
             material=["*ELASTIC", f"{case.modulus_MPa:.10g}, {case.poisson:.10g}"],
             node_sets={k: block.node_sets[k] for k in ("x0", "y0", "z0")},
             face_sets={"top": (near, np.full(len(near), 2))}),
        Part("sphere", cap.nodes_mm, cap.elements, "C3D8", rigid=True,
             reference_mm=np.array([0.0, 0.0, case.radius_mm]),
             face_sets={"surface": (cap.faces["contact"], np.full(len(cap.faces["contact"]), 1))}),
    )
    supports = (Support("block", "x0", (1,)), Support("block", "y0", (2,)), Support("block", "z0", (3,)))
    held = (0.0, 0.0)
    if case.control == "displacement":
        steps = (LoadStep("indent", displacement_mm={"sphere": (*held, -case.depth_mm)}),)
    else:
        force = case.force_N if case.force_N is not None else hertz_force(case.depth_mm, case.radius_mm, case.E_star_MPa)
        steps = (LoadStep("approach", displacement_mm={"sphere": (*held, -0.3 * case.depth_mm)}),
                 LoadStep("load", displacement_mm={"sphere": (*held, None)},
                          force_N={"sphere": (None, None, -force / SYMMETRY)}))
    contact = ContactPair(("block", "top"), ("sphere", "surface"), penalty_MPa_per_mm=100.0 * case.modulus_MPa / h)
    return SolidModel(parts, (contact,), supports, steps, title=f"Hertz: rigid sphere R {case.radius_mm} mm on E "
                      f"{case.modulus_MPa} MPa, nu {case.poisson}, element {h:.4g} mm")


def hertz_comparison(case: HertzCase, result: SolidResult, step: int = -1) -> dict:
    """FE against Hertz at the FE's own depth (the sphere's reference-node displacement).

    Returns force, contact radius, peak pressure (FE, Hertz, relative difference), the RMS of
    the pressure profile's difference inside 0.8 a as a fraction of p₀, and the pressure
    integral over the reference node's force (the pressure recovery's own balance).
    """
    if not result.steps_completed:
        raise InputError(f"no step of the Hertz run finished: {result.message}")
    depth = -float(result.reference_displacement_mm["sphere"][step][2])
    force = -SYMMETRY * float(result.reference_force_N["sphere"][step][2])
    surf = result.surface("block", "top", step)
    a_fe = float(np.sqrt(SYMMETRY * surf.contact_area_mm2 / np.pi))
    E = case.E_star_MPa
    F_h, a_h, p_h = (hertz_force(depth, case.radius_mm, E), hertz_contact_radius(depth, case.radius_mm),
                     hertz_peak_pressure(depth, case.radius_mm, E))
    r = np.hypot(surf.coordinates_mm[:, 0], surf.coordinates_mm[:, 1])
    inner = r < 0.8 * a_h
    profile = p_h * np.sqrt(np.clip(1.0 - (r / a_h) ** 2, 0.0, None))
    rms = float(np.sqrt(np.mean((surf.pressure_MPa[inner] - profile[inner]) ** 2)) / p_h)
    on_axis = int(np.argmin(r))

    def rel(fe: float, ref: float) -> float:
        return (fe - ref) / ref

    return {"depth_mm": depth, "force_N": force, "hertz_force_N": F_h, "force_rel": rel(force, F_h),
            "contact_radius_mm": a_fe, "hertz_contact_radius_mm": a_h, "contact_radius_rel": rel(a_fe, a_h),
            "peak_pressure_MPa": float(surf.pressure_MPa[on_axis]), "hertz_peak_pressure_MPa": p_h,
            "peak_pressure_rel": rel(float(surf.pressure_MPa[on_axis]), p_h), "profile_rms_of_p0": rms,
            "pressure_integral_over_force": SYMMETRY * surf.pressure_force_N / force,
            "element_mm": case.element_size_mm}
