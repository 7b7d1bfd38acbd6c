"""The parametric hip (:func:`~articular.geometry.hip.parametric_hip`) in 3-D FE, and EF on the same surfaces.

The hip study's reference: both cartilages meshed, the bones rigid, the femur pushed by the
joint reaction force (SPEC §5.2: "a bone is displaced until the contact force equals the target
JRF"), cartilage neo-Hookean, nearly incompressible (G 13.6 MPa, K 1359 MPa). Here:

* :func:`hip_instant` poses the femoral head at one instant of the built-in walking cycle (its
  hip flexion about the pelvis z axis through the head centre, as ``articular run`` does) and
  returns the surfaces and the load (pelvis frame, N, on the femur);
* :func:`hip_model` extrudes both cartilages into C3D15 wedge layers on rigid bones tied to
  reference nodes (:mod:`.layer_mesh`), the acetabulum held; the femur starts at a small approach
  (EF's translation under 5 % of the load), placed there in the deck (``start="placed"``, the default:
  2.0× faster than a displacement step there first, ``"approach_step"``, at the same results to 0.2 %;
  docs/fe3d.md), then the load is applied with its translations free, rotations held; finite strains
  (NLGEOM) with any law of :mod:`articular.fe.materials` that has a CalculiX card;
* :func:`hip_ef` solves EF on the same surfaces at the same load, translations free.

Read-out on the acetabular articular surface (the contact slave).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from articular.errors import InputError
from articular.fe.solid3d.deck import ContactPair, LoadStep, Part, SolidModel, layer_penalty_MPa_per_mm
from articular.fe.solid3d.layer_mesh import extrude_surface
from articular.fe.solid3d.quality import quality_report
from articular.fe.solid3d.start_pose import force_start

__all__ = ["HipInstant", "hip_instant", "hip_model", "hip_ef", "instant_scaled", "HIP_FE_MATERIAL"]

#: The hip study's cartilage (SPEC §5.2): neo-Hookean, G 13.6 MPa, K 1359 MPa (ν ≈ 0.495).
HIP_FE_MATERIAL = {"law": "neo_hookean", "G": 13.6, "K": 1359.0}


@dataclass(frozen=True)
class HipInstant:
    """One instant of the walking cycle on the parametric hip (pelvis frame, mm, N)."""

    percent_cycle: float
    load_N: np.ndarray
    load_BW: float
    hip_flexion_deg: float
    femoral: object
    femoral_thickness_mm: np.ndarray
    acetabular: object
    acetabular_thickness_mm: np.ndarray
    center_mm: np.ndarray


def hip_instant(percent_cycle: float | None = None, *, n_rings: int = 16, body_mass_kg: float = 75.0) -> HipInstant:
    """The parametric hip at ``percent_cycle`` of the walking cycle (default: the peak load), taken at the
    nearest whole percent (the cycle is sampled at 101 points)."""
    from articular.examples.hip_walking import walking_cycle
    from articular.geometry.hip import parametric_hip
    from articular.geometry.transforms import rotation_matrix

    cycle = walking_cycle(101, body_mass_kg=body_mass_kg)
    if percent_cycle is None:
        k = int(np.argmax(cycle["load_BW"]))
    else:
        if not (np.isfinite(percent_cycle) and 0.0 <= percent_cycle <= 100.0):
            raise InputError(f"instant: a percentage of the walking cycle (0–100), got {percent_cycle}")
        k = int(round(percent_cycle))
    hip = parametric_hip(n_rings=n_rings)
    pose = rotation_matrix([0, 0, 1], np.radians(cycle["hip_flexion_deg"][k]), about_mm=hip.center_mm)
    return HipInstant(float(cycle["percent_cycle"][k]), np.asarray(cycle["load_N"][k], float),
                      float(cycle["load_BW"][k]), float(cycle["hip_flexion_deg"][k]), hip.femoral.transformed(pose),
                      hip.femoral_thickness_mm, hip.acetabular, hip.acetabular_thickness_mm, hip.center_mm)


def hip_ef(instant: HipInstant, *, modulus_MPa: float = 10.0, poisson: float = 0.45, exponent: float = 1.0,
           law: str | None = None, warn: bool = True) -> dict:
    """EF of the instant's surfaces balancing its load, the femur's translations free.

    ``exponent`` ≠ 1 uses the power law p = K (d/h)^n; ``warn`` False silences the crushed-layer
    warning (a calibration's scan passes through moduli that crush the layer; the count is in
    ``crushed_faces`` either way). Returns, on the acetabular surface, the contact force (N, the
    resultant's magnitude), :func:`~articular.contact.metrics.comparison_metrics`, the femur's
    translation (mm) and the per-face pressure (``acetabular_pressure_MPa``).
    """
    import warnings

    from articular.contact.ef import ElasticFoundation, Layer
    from articular.contact.equilibrium import solve_equilibrium
    from articular.contact.laws import CrushedLayerWarning
    from articular.contact.metrics import comparison_metrics

    law = law or ("linear" if exponent == 1.0 else "power")
    ef = ElasticFoundation(instant.femoral, instant.acetabular,
                           layer_a=Layer(instant.femoral_thickness_mm, modulus_MPa, poisson, exponent),
                           layer_b=Layer(instant.acetabular_thickness_mm, modulus_MPa, poisson, exponent), law=law)
    with warnings.catch_warnings():
        if not warn:
            warnings.simplefilter("ignore", CrushedLayerWarning)
        eq = solve_equilibrium(ef, instant.load_N, free_translations=(True, True, True))
    b = eq.state.side("b")
    return {"force_N": float(np.linalg.norm(b.force_N)), **comparison_metrics(eq.state),
            "translation_mm": eq.pose_a[:3, 3].tolist(), "acetabular_pressure_MPa": np.asarray(b.pressure_MPa, float)}


def hip_model(instant: HipInstant, *, material=None, layers: int = 3, load_increments: int = 2,
              volume_output: bool = False, start: str = "placed") -> tuple[SolidModel, dict]:
    """The FE model of ``instant`` (module docstring); ``material`` a :mod:`articular.fe.materials` law
    (default :data:`HIP_FE_MATERIAL`); ``start`` how the femur reaches the approach
    (:func:`~articular.fe.solid3d.start_pose.force_start`). Returns the model and its mesh facts (wedges,
    thickness, quality)."""
    from articular.fe.materials import material_from_dict

    if material is None:
        material = material_from_dict(HIP_FE_MATERIAL["law"], {k: v for k, v in HIP_FE_MATERIAL.items() if k != "law"})
    card = material.calculix_material()
    meshes = {name: extrude_surface(surf, t, layers=layers, name=name)
              for name, surf, t in (("femoral", instant.femoral, instant.femoral_thickness_mm),
                                    ("acetabular", instant.acetabular, instant.acetabular_thickness_mm))}
    parts = tuple(Part(name, m.nodes_mm, m.elements, "C3D15", material=card, bone_set="bone",
                       node_sets=m.node_sets, face_sets=m.face_sets) for name, m in meshes.items())
    approach = np.asarray(hip_ef(instant_scaled(instant, 0.05))["translation_mm"], float)
    edge = float(np.sqrt(2.0 * np.mean(instant.femoral.areas)))
    steps, start_pose = force_start(
        start, part="femoral", translation_mm=approach, where="hip FE",
        approach_step=LoadStep("approach", displacement_mm={"femoral": tuple(approach), "acetabular": (0.0, 0.0, 0.0)},
                               nlgeom=True),
        load_steps=(LoadStep("load", displacement_mm={"femoral": (None, None, None), "acetabular": (0.0, 0.0, 0.0)},
                             force_N={"femoral": tuple(instant.load_N)}, nlgeom=True,
                             increments=(1.0 / max(1, int(load_increments)), 1e-4)),))
    model = SolidModel(parts, (ContactPair(("acetabular", "articular"), ("femoral", "articular"),
                                           penalty_MPa_per_mm=layer_penalty_MPa_per_mm(material, edge)),), (), steps,
                       title=f"parametric hip at {instant.percent_cycle:g} % of the walking cycle",
                       volume_output=volume_output, start_pose=start_pose)
    info = {"wedges": {n: len(m.elements) for n, m in meshes.items()}, "layers": layers,
            "nodes": sum(len(m.nodes_mm) for m in meshes.values()), "edge_mm": edge,
            "thickness_mm": {n: [float(m.thickness_mm.min()), float(m.thickness_mm.max())] for n, m in meshes.items()},
            "quality": {n: quality_report(m.nodes_mm, m.elements, "C3D15") for n, m in meshes.items()},
            "approach_mm": approach.tolist(), "start": start}
    return model, info


def instant_scaled(instant: HipInstant, factor: float) -> HipInstant:
    """The same instant under ``factor`` × its load."""
    from dataclasses import replace

    return replace(instant, load_N=instant.load_N * factor, load_BW=instant.load_BW * factor)

