"""The fetlock's P1–MC3 (or sesamoid–MC3) contact in the 3-D FE tier, against its EF solution (issue 14).

The same joint, cartilage and load as :mod:`articular.pipelines.fetlock`, solved by CalculiX
(:mod:`articular.fe.solid3d`): both cartilage layers extruded into quadratic wedges (C3D15)
from the parametric surfaces, each bone rigid and tied to a reference node (SPEC §5.2), MC3
held, the moving bone placed in contact at the EF's approach at 5 % of the load (``start="placed"``;
``"approach_step"``: a displacement step there first), then loaded force-controlled by the statics'
joint force with its translations free (as the EF's).
The MC3 layer is cut to the region the moving surface can reach (its arc ± ``margin_deg``), which
keeps the mesh to a few thousand wedges.

Material (``law``):

* ``"neo_hookean"`` (isotropic cartilage only, E1 = E2 and ν12 = ν23 — the calibrated default):
  a neo-Hookean solid with the same small-strain E and ν, in finite strain (the layers compress by
  tens of percent, where the linear St Venant–Kirchhoff law softens and CalculiX stalls).
* ``"transversely_isotropic"``: SPEC §5.2's orthotropic linear cartilage, E1 along the local normal
  and E2 in-plane (G12 = E1/2(1 + ν12), as the EF's confined modulus assumes), its axis 1 set per
  wedge to the normal of its column's articular face (:func:`~articular.fe.solid3d.layer_mesh.articular_normals`,
  :class:`articular.fe.solid3d.deck.Section`),
  in linear geometry — the small-strain theory the law and the EF's C11 belong to.
* ``"auto"`` (default): neo-Hookean when the cartilage is isotropic, transversely isotropic otherwise.
  It switches theory at E1 = E2: a sweep of E2 about E1 should name its ``law``.

Each is compared with the EF of the same theory: the neo-Hookean FE with the EF's law from the
file (``log``, finite compression), the small-strain orthotropic FE with the EF's ``linear`` law.

``friction`` is the cartilage-on-cartilage Coulomb coefficient (SPEC §5.2: 0 or 0.02); the EF is
frictionless.

Compared, as the hip study does (SPEC §8): contact area and peak pressure (over 2 mm², a
sensor's element), % difference 100·|FE − EF|/((FE + EF)/2); FE's contact force from the reference
node, never from CPRESS.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.musculoskeletal.equine_forelimb import StanceInstant, limb_forces

#: FE and EF compared on these (as the hip study).
QUANTITIES = ("peak_pressure_2mm2_MPa", "contact_area_mm2", "mean_pressure_MPa")


#: Medial (z < 0) and lateral (z ≥ 0) halves, on MC3's surface for both FE and EF here (the study's EF
#: outputs split the moving bone's surface the same way; MC3's EF pressures integrate ≈ 3 % higher).
SIDES = ("medial", "lateral")


def _fe_sides(s) -> dict[str, float]:
    """Mean pressure (force over the all-corners area, as the whole surface's), contact area and force per side."""
    z = s.coordinates_mm[s.faces].mean(axis=1)[:, 2]
    touching = s.in_contact[s.faces].all(axis=1)
    p, a = s.face_pressure_MPa, s.face_area_mm2
    out = {}
    for side, m in zip(SIDES, (z < 0, z >= 0)):
        area, force = float(a[m & touching].sum()), float(np.sum(p[m] * a[m]))
        out[f"mean_pressure_{side}_MPa"] = force / area if area > 0 else 0.0
        out[f"contact_area_{side}_mm2"] = area
        out[f"pressure_force_{side}_N"] = force
    return out


def _percent_difference(fe: float, ef: float) -> float:
    m = 0.5 * (fe + ef)
    return float(100.0 * abs(fe - ef) / m) if m else 0.0


LAWS = ("auto", "neo_hookean", "transversely_isotropic")


def _cartilage_law(cart, law: str):
    """``(law name, material, oriented)`` for ``law`` (module docstring)."""
    from articular.fe.materials import TransverselyIsotropicElastic, material_from_dict

    if law not in LAWS:
        raise InputError(f"law: one of {LAWS}, got {law!r}")
    isotropic = bool(np.isclose(cart.E1_MPa, cart.E2_MPa) and np.isclose(cart.nu12, cart.nu23))
    if law == "auto":
        law = "neo_hookean" if isotropic else "transversely_isotropic"
    if law == "neo_hookean":
        if not isotropic:
            raise InputError("law 'neo_hookean' takes isotropic cartilage (E1 = E2 and nu12 = nu23), got E1 "
                             f"{cart.E1_MPa}, E2 {cart.E2_MPa}, nu12 {cart.nu12}, nu23 {cart.nu23}; use law "
                             "'transversely_isotropic' for cartilage stiffer along its normal")
        E, nu = cart.E1_MPa, cart.nu12
        return law, material_from_dict("neo_hookean", {"G": E / (2 * (1 + nu)), "K": E / (3 * (1 - 2 * nu))}), False
    try:
        mat = TransverselyIsotropicElastic(cart.E1_MPa, cart.E2_MPa, cart.nu12, cart.nu23,
                                           G12=cart.E1_MPa / (2 * (1 + cart.nu12)))
    except InputError as exc:
        raise InputError(f"cartilage constants: {exc}") from None
    return law, mat, True


def fetlock_fe_model(inputs, instant: StanceInstant, *, articulation: str = "p1", layers: int = 2,
                     spacing_mm: float = 1.5, margin_deg: float = 20.0, load_increments: int = 4,
                     law: str = "auto", friction: float = 0.0, start: str = "placed"):
    """The CalculiX model of one articulation at one instant, and what it was built from.

    ``start``: how the moving bone reaches the EF's approach (:func:`~articular.fe.solid3d.start_pose.force_start`).

    Returns
    -------
    (SolidModel, dict)
        The model and its facts: wedges per part, the load (N, MC3 frame), the EF approach (mm),
        the EF solution at the full load (``ef``: metrics), the material.
    """
    from articular.contact.metrics import surface_metrics
    from articular.fe.solid3d.deck import ContactPair, LoadStep, Part, Section, SolidModel, layer_penalty_MPa_per_mm
    from articular.fe.solid3d.layer_mesh import articular_normals, extrude_surface
    from articular.fe.solid3d.quality import quality_report
    from articular.fe.solid3d.start_pose import force_start
    from articular.geometry.fetlock import p1_pose
    from articular.pipelines.fetlock import fetlock_geometry, sesamoid_turn_deg, solve_articulation

    if articulation not in ("p1", "sesamoid"):
        raise InputError(f"articulation: 'p1' or 'sesamoid', got {articulation!r}")
    if int(layers) < 1:
        raise InputError(f"layers: at least 1 element through each cartilage, got {layers}")
    if not 0.0 <= float(friction) < 1.0:
        raise InputError(f"friction: a Coulomb coefficient in [0, 1), got {friction}")
    cart = inputs.cartilage
    law, material, oriented = _cartilage_law(cart, law)
    # A user's meshes are taken as they are; the parametric joint is meshed at ``spacing_mm``.
    geo = inputs.meshes if inputs.meshes is not None else fetlock_geometry(
        replace(inputs.dimensions, spacing_mm=spacing_mm), "subject")
    forces = limb_forces(inputs.limb, instant, require_tension=True)
    e = instant.extension_deg
    if articulation == "p1":
        surf, h, vec, pose = geo.p1, geo.p1_thickness_mm, forces.p1_contact_N, p1_pose(e)
        centre = e
        half = geo.dimensions.glenoid_half_arc_deg
    else:
        surf, h, vec = geo.sesamoids, geo.sesamoid_thickness_mm, forces.sesamoid_contact_N
        turn = sesamoid_turn_deg(forces, e, geo.dimensions)
        pose = p1_pose(turn)
        centre = -90.0 + turn
        half = geo.dimensions.sesamoid_half_arc_deg
    force_mc3 = forces.in_mc3_frame(vec)  # what MC3 exerts on the moving bone, MC3's frame
    load = np.array([-force_mc3[0], -force_mc3[1], 0.0])
    # like with like: the small-strain FE against the EF's linear law, the finite-strain FE against the file's
    ef_cart = replace(cart, law="linear") if oriented else cart
    ef = solve_articulation(articulation, surf, h, geo, ef_cart, force_mc3, pose)
    ef_small = solve_articulation(articulation, surf, h, geo, ef_cart, 0.05 * force_mc3, pose)
    approach = ef_small.state.a.pose[:3, 3] - pose[:3, 3]
    moving = surf.transformed(pose)
    c = geo.mc3.centroids
    psi = np.degrees(np.arctan2(c[:, 0], -c[:, 1]))
    keep = np.abs(psi - centre) <= half + margin_deg
    mc3 = geo.mc3.submesh(keep, name="mc3_cartilage")
    meshes = {"mc3": extrude_surface(mc3, geo.mc3_thickness_mm[keep], layers=layers, name="mc3"),
              articulation: extrude_surface(moving, h, layers=layers, name=articulation)}
    def part(name, m):
        if not oriented:
            return Part(name, m.nodes_mm, m.elements, "C3D15", material=material.calculix_material(), bone_set="bone",
                        node_sets=m.node_sets, face_sets=m.face_sets)
        sec = Section(np.arange(len(m.elements)), material.calculix_material_oriented(), articular_normals(m),
                      name="cartilage")
        return Part(name, m.nodes_mm, m.elements, "C3D15", bone_set="bone", node_sets=m.node_sets,
                    face_sets=m.face_sets, sections=(sec,))

    parts = tuple(part(name, m) for name, m in meshes.items())
    edge = float(np.sqrt(2.0 * np.mean(moving.areas)))
    nlgeom = not oriented        # the linear orthotropic law is a small-strain law (module docstring)
    steps, start_pose = force_start(
        start, part=articulation, translation_mm=approach, where="fetlock FE",
        approach_step=LoadStep("approach", displacement_mm={articulation: tuple(approach), "mc3": (0.0, 0.0, 0.0)},
                               nlgeom=nlgeom),
        load_steps=(LoadStep("load", displacement_mm={articulation: (None, None, None), "mc3": (0.0, 0.0, 0.0)},
                             force_N={articulation: tuple(load)}, nlgeom=nlgeom,
                             increments=(1.0 / max(1, int(load_increments)), 1e-4)),))
    model = SolidModel(parts, (ContactPair(("mc3", "articular"), (articulation, "articular"),
                                           penalty_MPa_per_mm=layer_penalty_MPa_per_mm(material, edge),
                                           friction=float(friction)),), (), steps,
                       title=f"equine fetlock {articulation}-MC3 at {e:.1f} deg of extension", volume_output=True,
                       start_pose=start_pose)
    m = surface_metrics(ef.state.b)  # EF on MC3, the FE's slave surface
    z = ef.state.b.centroids_mm[:, 2]
    sides = {}
    for side, mask in zip(SIDES, (z < 0, z >= 0)):
        ms = surface_metrics(ef.state.b, mask=mask)
        sides[f"mean_pressure_{side}_MPa"] = ms.mean_pressure_MPa
        sides[f"contact_area_{side}_mm2"] = ms.contact_area_mm2
    info = {"wedges": {n: len(mm.elements) for n, mm in meshes.items()}, "layers": layers, "spacing_mm": spacing_mm,
            "load_N": load.tolist(), "approach_mm": approach.tolist(), "start": start,
            "material": {"law": law, **material.constants(), "G_MPa": material.initial_shear_modulus_MPa,
                         "K_MPa": material.initial_bulk_modulus_MPa, "small_strain_E_MPa": cart.E1_MPa,
                         "small_strain_E2_MPa": cart.E2_MPa, "small_strain_nu": cart.nu12,
                         "confined_modulus_MPa": cart.confined()[0], "nlgeom": nlgeom},
            "friction": float(friction),
            "quality": {n: quality_report(mm.nodes_mm, mm.elements, "C3D15") for n, mm in meshes.items()},
            "ef": {"law": ef_cart.law, "peak_pressure_MPa": m.peak_pressure_MPa, "peak_pressure_2mm2_MPa": m.peak_pressure_2mm2_MPa,
                   "contact_area_mm2": m.contact_area_mm2, "mean_pressure_MPa": m.mean_pressure_MPa,
                   "force_N": float(np.linalg.norm(m.force_N)), **sides}}
    return model, info


def fetlock_fe_vs_ef(inputs, instant: StanceInstant, *, articulation: str = "p1", timeout_s: float = 1800,
                     **mesh: Any) -> dict:
    """Run the FE case and compare it with the EF solution at the same load (module docstring)."""
    from articular.fe.calculix import ccx_executable
    from articular.fe.solid3d.run import run_solid

    ccx_executable()
    model, info = fetlock_fe_model(inputs, instant, articulation=articulation, **mesh)
    r = run_solid(model, timeout_s=timeout_s)
    out = {"articulation": articulation, "extension_deg": instant.extension_deg, "converged": r.converged,
           "message": r.message, "wall_s": r.wall_s, **info}
    if not r.converged:
        return out
    s = r.surface("mc3", "articular")
    fe = s.metrics()
    fe.update(_fe_sides(s))
    fe["force_N"] = float(np.linalg.norm(r.reference_force_N[articulation][-1]))
    fe["von_mises_peak_MPa"] = {p: r.volume(p).peak_von_mises_MPa for p in ("mc3", articulation)}
    out["fe"] = fe
    out["percent_difference"] = {q: _percent_difference(fe[q], info["ef"][q])
                                 for q in QUANTITIES + tuple(f"mean_pressure_{side}_MPa" for side in SIDES)}
    return out


__all__ = ["LAWS", "QUANTITIES", "SIDES", "fetlock_fe_model", "fetlock_fe_vs_ef"]
