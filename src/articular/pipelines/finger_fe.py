"""The index finger's joints in the 3-D FE tier, and the bone-model study (issue 14, SPEC §5.2, §8).

One joint (DIP, PIP or MCP) of :mod:`articular.pipelines.finger` under the same statics' reaction,
solved by CalculiX (:mod:`articular.fe.solid3d`):

* both cartilage layers extruded into quadratic wedges (C3D15) from the parametric head and base;
  the head cut to the faces within ``reach_mm`` of the posed base (the part the base can touch);
* cartilage: SPEC §5.2's third-order Ogden law (the joints file's reading of its constants), D = 0
  read as the library's default bulk modulus K = 100·G₀ (ν ≈ 0.495): CalculiX has no
  incompressible wedges;
* bone, the study factor (``bone``):

  - ``"rigid"``: the cartilage's bone side tied to the bone's reference node (SPEC §5.2);
  - ``"homogeneous"``: ``depth_mm`` of bone of one linear elastic material below the cartilage;
  - ``"cortical_cancellous"``: a subchondral cortical shell ``cortical_thickness_mm`` thick over
    cancellous bone, to the same depth;

  below ``depth_mm`` (the joints file's ``[bone]``) the bone is rigid, tied to its reference node;
* the head held, the base brought into contact by the EF's approach at 5 % of the load (a displacement
  step, ``start="approach_step"``; ``"placed"`` puts it there in the deck, which diverged on the DIP),
  then loaded force-controlled by the statics' reaction with its translations free (as the EF's);
  rotations held;
* cartilage-on-cartilage friction ``friction``, frictionless by default like the EF. SPEC §5.2's
  μ = 0.02 is accepted but did not converge on the DIP: the load step's third increment failed
  after 60 iterations with CalculiX's stick slope at the normal penalty, and after 60 + 30 at
  μ × the penalty, where the frictionless run takes 13 (docs/index_finger.md).

Read out (:func:`finger_fe_vs_ef`): contact area, mean and peak pressure on the head, the force
from the base's reference node (never CalculiX's CPRESS), peak von Mises stress in each cartilage
(its nodes off the bone interface, where CalculiX's nodal stresses average cartilage with bone) and
in each bone, and the EF's values at the same load. The EF's layer has ν = 0.45 (it cannot be
incompressible), the FE's cartilage ν ≈ 0.495: a thin, nearly incompressible layer is stiffer in FE
than any foundation of the same G₀ (SPEC §5.1), so FE and EF are expected to differ here by more
than on the fetlock.

Limits: the bone is modelled as the extruded shell under each articular surface, its sides free —
no bone beyond the cartilage's edge, so the elastic bone models are, if anything, too compliant.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from typing import Any

import numpy as np

from articular.errors import InputError

BONE_MODELS = ("rigid", "homogeneous", "cortical_cancellous")
#: Compared across bone models and with the EF.
QUANTITIES = ("contact_area_mm2", "mean_pressure_MPa", "peak_pressure_MPa", "cartilage_von_mises_MPa")


def cartilage_law(inputs):
    """The Ogden law of the joints file for CalculiX (D = 0 → the default bulk modulus, module docstring)."""
    from articular.fe.materials import Ogden

    c = inputs.cartilage
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Ogden(mu=c.mu_MPa, alpha=c.alpha, D=0.0)


def _strata(bone, model: str) -> tuple:
    """The same bone mesh for both elastic models (only the materials differ): a cortical and a cancellous stratum."""
    if model == "rigid":
        return ()
    return (("cortical", bone.cortical_thickness_mm, 1), ("cancellous", bone.depth_mm - bone.cortical_thickness_mm, 1))


def _sections(mesh, bone, model: str, cartilage_card: list[str]):
    from articular.fe.materials import material_from_dict
    from articular.fe.solid3d.deck import Section

    laws = {"cartilage": cartilage_card}
    if model == "homogeneous":
        card = material_from_dict("linear", {"E": bone.homogeneous_E_MPa, "nu": bone.homogeneous_nu}).calculix_material()
        laws["cortical"] = laws["cancellous"] = card
    elif model == "cortical_cancellous":
        laws["cortical"] = material_from_dict("linear", {"E": bone.cortical_E_MPa, "nu": bone.cortical_nu}).calculix_material()
        laws["cancellous"] = material_from_dict("linear", {"E": bone.cancellous_E_MPa,
                                                           "nu": bone.cancellous_nu}).calculix_material()
    return tuple(Section(mesh.element_sets[k], card, name=k) for k, card in laws.items())


def finger_fe_model(inputs, statics, joint: str, *, bone: str = "rigid", spacing_mm: float | None = None,
                    layers: int = 2, reach_mm: float = 1.0, friction: float = 0.0, load_increments: int = 4,
                    start: str = "approach_step"):
    """The CalculiX model of one finger joint under the statics' reaction, and what it was built from.

    Parameters
    ----------
    inputs : FingerInputs
    statics : PinchResult
    joint : str
        ``dip``, ``pip`` or ``mcp``.
    bone : str
        One of :data:`BONE_MODELS` (module docstring).
    spacing_mm : float, optional
        Surface mesh spacing for the FE (default: a sixth of the EF's contact radius, at least the joints
        file's spacing, which the EF uses). A user's meshes (``inputs.meshes``) are used as given.
    layers : int
        Wedges through each cartilage.
    reach_mm : float
        Head faces farther than this from the posed base are left out.
    friction : float
        Coulomb coefficient of the cartilage contact (module docstring).
    load_increments : int
        Equal increments of the force step.
    start : {"approach_step", "placed"}
        How the base reaches the EF's approach (:func:`~articular.fe.solid3d.start_pose.force_start`). The
        approach step is the default here: placed, the DIP diverged at its first iteration (residual force
        10⁸ % with the nearly incompressible Ogden layers 0.4–0.8 mm thick), where the approach step
        converges (305 s; session 22).

    Returns
    -------
    (SolidModel, dict)
        The model and its facts: wedges per part and material, the load (N, proximal frame), the
        EF approach (mm), the EF metrics at the full load (``ef``), the materials, the meshes' element sets.
    """
    from scipy.spatial import cKDTree

    from articular.contact.metrics import surface_metrics
    from articular.fe.solid3d.deck import ContactPair, LoadStep, Part, SolidModel, layer_penalty_MPa_per_mm
    from articular.fe.solid3d.layer_mesh import extrude_surface
    from articular.fe.solid3d.quality import quality_report
    from articular.fe.solid3d.start_pose import force_start
    from articular.geometry.finger import JOINT_NAMES
    from articular.pipelines.finger import base_pose_and_load, finger_joint_geometry, solve_joint

    if joint not in JOINT_NAMES:
        raise InputError(f"joint: one of {JOINT_NAMES}, got {joint!r}")
    if bone not in BONE_MODELS:
        raise InputError(f"bone: one of {BONE_MODELS}, got {bone!r}")
    if bone != "rigid" and inputs.bone is None:
        raise InputError(f"bone model {bone!r} needs a [bone] table in the joints file ({inputs.files['joints']}): "
                         "cortical/cancellous/homogeneous E and ν, cortical_thickness_mm, depth_mm")
    if int(layers) < 1:
        raise InputError(f"layers: at least 1 element through each cartilage, got {layers}")
    if not 0.0 <= float(friction) < 1.0:
        raise InputError(f"friction: a Coulomb coefficient in [0, 1), got {friction}")
    if not reach_mm > 0:
        raise InputError(f"reach_mm must be > 0, got {reach_mm}")
    T, load = base_pose_and_load(statics, joint)
    ef = solve_joint(inputs, statics, joint)                     # at the joints file's (converged) spacing
    ef_small = solve_joint(inputs, statics, joint, load_scale=0.05)
    approach = ef_small.state.a.pose[:3, 3] - T[:3, 3]
    if inputs.meshes and joint in inputs.meshes:
        g = inputs.meshes[joint]                  # a user's surfaces are meshed as they are
        if spacing_mm is not None:
            raise InputError(f"{joint}: spacing_mm re-meshes the parametric joint; a user's meshes are used as given")
    else:
        if spacing_mm is None:
            # six elements across the EF's contact radius: the wedges resolve the patch, and no more
            spacing_mm = max(inputs.joints[joint].spacing_mm, np.sqrt(ef.metrics["contact_area_mm2"] / np.pi) / 6.0)
        g = finger_joint_geometry(joint, replace(inputs.joints[joint], spacing_mm=float(spacing_mm)))
    base = g.base.transformed(T)
    edge = float(np.sqrt(2.0 * np.mean(base.areas)))         # the base's in-plane element size
    if spacing_mm is None:
        spacing_mm = edge                                    # a user's mesh, as given
    # to the base's vertices, plus half an edge: the reach is to its surface, not its nodes
    near = cKDTree(base.vertices).query(g.head.centroids)[0] <= reach_mm + 0.5 * edge
    if near.sum() < 10:
        raise InputError(f"{joint}: only {int(near.sum())} head faces lie within {reach_mm} mm of the posed base; "
                         "the posture does not bring the base over the head")
    head = g.head.submesh(near, name=f"{joint}_head_cartilage")
    law = cartilage_law(inputs)
    strata = _strata(inputs.bone, bone)
    try:
        meshes = {"head": extrude_surface(head, g.head_thickness_mm[near], layers=layers, name=f"{joint} head",
                                          strata=strata),
                  "base": extrude_surface(base, g.base_thickness_mm, layers=layers, name=f"{joint} base", strata=strata)}
    except InputError as exc:
        if not strata:
            raise
        raise InputError(f"{exc} ([bone] depth_mm in {inputs.files['joints']})") from None
    card = law.calculix_material()
    parts = tuple(Part(name, m.nodes_mm, m.elements, "C3D15", bone_set="bone", node_sets=m.node_sets,
                       face_sets=m.face_sets, sections=_sections(m, inputs.bone, bone, card))
                  for name, m in meshes.items())
    steps, start_pose = force_start(
        start, part="base", translation_mm=approach, where=f"{joint} FE",
        approach_step=LoadStep("approach", displacement_mm={"base": tuple(approach), "head": (0.0, 0.0, 0.0)},
                               nlgeom=True),
        load_steps=(LoadStep("load", displacement_mm={"base": (None, None, None), "head": (0.0, 0.0, 0.0)},
                             force_N={"base": tuple(load)}, nlgeom=True,
                             increments=(1.0 / max(1, int(load_increments)), 1e-4)),))
    model = SolidModel(parts, (ContactPair(("head", "articular"), ("base", "articular"),
                                           penalty_MPa_per_mm=layer_penalty_MPa_per_mm(law, edge),
                                           friction=float(friction)),), (), steps,
                       title=f"index finger {joint.upper()}, {bone} bone", volume_output=True,
                       start_pose=start_pose)
    m = surface_metrics(ef.state.b)        # EF on the head, the FE's slave surface
    info = {"joint": joint, "bone": bone, "layers": int(layers), "spacing_mm": float(spacing_mm),
            "strata_thinned_vertices": {n: mm.strata_thinned for n, mm in meshes.items()},
            "quality": {n: {k: quality_report(mm.nodes_mm, mm.elements[e], "C3D15") for k, e in mm.element_sets.items()}
                        for n, mm in meshes.items()},
            "wedges": {n: {k: len(v) for k, v in mm.element_sets.items()} for n, mm in meshes.items()},
            "load_N": load.tolist(), "approach_mm": approach.tolist(), "start": start, "friction": float(friction),
            "cartilage": {"law": "ogden", **law.constants(), "G0_MPa": law.initial_shear_modulus_MPa,
                          "K_MPa": law.initial_bulk_modulus_MPa},
            "bone_model": {"model": bone, **({} if inputs.bone is None or bone == "rigid" else
                                             {k: getattr(inputs.bone, k) for k in inputs.bone.__dataclass_fields__})},
            "ef": {"contact_area_mm2": m.contact_area_mm2, "mean_pressure_MPa": m.mean_pressure_MPa,
                   "peak_pressure_MPa": m.peak_pressure_MPa, "cartilage_von_mises_MPa": ef.metrics["von_mises_MPa"],
                   "force_N": float(np.linalg.norm(m.force_N))}}
    return model, {**info, "_meshes": meshes}


def _peak(values: np.ndarray, nodes: np.ndarray) -> float:
    v = values[nodes]
    return float(np.nanmax(v)) if len(v) else 0.0


def finger_fe_vs_ef(inputs, statics, joint: str, *, bone: str = "rigid", timeout_s: float = 1800,
                    vtu_dir=None, **options: Any) -> dict:
    """Run one joint's FE case and compare it with the EF at the same load (module docstring).

    ``vtu_dir``: write each part's displacement and stress (von Mises) as ``<joint>_<bone>_<part>.vtu`` there.
    """
    from articular.fe.calculix import ccx_executable
    from articular.fe.solid3d.run import run_solid

    ccx_executable()
    model, info = finger_fe_model(inputs, statics, joint, bone=bone, **options)
    meshes = info.pop("_meshes")
    r = run_solid(model, timeout_s=timeout_s)
    out = {"converged": r.converged, "message": r.message, "wall_s": r.wall_s, **info}
    if not r.converged:
        return out
    s = r.surface("head", "articular")
    fe = s.metrics()
    # contact on the head patch's boundary (its cut, or the cartilage's own rim): the pressure there is cut off
    from articular.geometry.surface import edge_use_counts

    edges, count = edge_use_counts(s.faces)
    rim_nodes = np.unique(edges[count == 1])
    fe["head_edge_loaded"] = bool(np.any(s.in_contact[rim_nodes]))
    if fe["head_edge_loaded"]:
        out.setdefault("warnings", []).append(
            f"{joint.upper()} ({bone} bone): FE contact reaches the head patch's edge; its pressure is cut off there "
            "(a larger reach_mm widens the patch)")
    fe["force_N"] = float(np.linalg.norm(r.reference_force_N["base"][-1]))
    if vtu_dir is not None:
        from pathlib import Path

        out["files"] = {name: str(r.volume(name).write_vtu(Path(vtu_dir) / f"{joint}_{bone}_{name}.vtu"))
                        for name in meshes}
    for name, mesh in meshes.items():
        vm = r.volume(name).von_mises_MPa
        cart_nodes = np.unique(mesh.elements[mesh.element_sets["cartilage"]])
        interface = mesh.node_sets.get("subchondral", mesh.node_sets["bone"])
        fe[f"{name}_cartilage_von_mises_MPa"] = _peak(vm, np.setdiff1d(cart_nodes, interface))
        bone_el = np.concatenate([v for k, v in mesh.element_sets.items() if k != "cartilage"] or [np.zeros(0, int)])
        if len(bone_el):
            fe[f"{name}_bone_von_mises_MPa"] = _peak(vm, np.setdiff1d(np.unique(mesh.elements[bone_el]), interface))
    fe["cartilage_von_mises_MPa"] = max(fe["head_cartilage_von_mises_MPa"], fe["base_cartilage_von_mises_MPa"])
    out["fe"] = fe
    out["percent_difference_to_ef"] = {q: _percent_difference(fe[q], info["ef"][q]) for q in QUANTITIES}
    return out


def _percent_difference(fe: float, ef: float) -> float:
    m = 0.5 * (fe + ef)
    return float(100.0 * abs(fe - ef) / m) if m else 0.0


def bone_model_study(inputs, statics, joints=("dip", "pip", "mcp"), bones=BONE_MODELS, *, progress=None,
                     on_result=None, **options: Any) -> dict:
    """Every joint under every bone model; each quantity's % change from the rigid bones (SPEC §8).

    Returns ``{"runs": {joint: {bone: result}}, "change_percent": {joint: {bone: {quantity: %}}}}``;
    a run that did not converge, or whose model could not be built (its error), has no changes and keeps
    its message. ``on_result(joint, bone, result)`` is called as each run finishes (to save it at once).
    """
    from articular.errors import ArticularError
    from articular.fe.calculix import ccx_executable

    ccx_executable()                                # no CalculiX is one error, not one per run

    if "rigid" not in bones:
        raise InputError(f"bones: the study's changes are from rigid bone; include 'rigid' in {tuple(bones)}")
    runs: dict[str, dict[str, dict]] = {}
    change: dict[str, dict[str, dict[str, float]]] = {}
    total, done = len(joints) * len(bones), 0
    for j in joints:
        runs[j] = {}
        for b in bones:
            if progress:
                progress(f"FE {j.upper()} ({b} bone)", done, total)
            try:
                runs[j][b] = finger_fe_vs_ef(inputs, statics, j, bone=b, **options)
            except ArticularError as exc:          # this joint's model (a fold, a posture): the others still run
                runs[j][b] = {"converged": False, "message": f"{type(exc).__name__}: {exc}", "wall_s": 0.0}
            if on_result:
                on_result(j, b, runs[j][b])
            done += 1
        ref = runs[j].get("rigid")
        if ref and ref.get("converged"):
            change[j] = {b: {q: 100.0 * (r["fe"][q] / ref["fe"][q] - 1.0) if ref["fe"][q] else float("nan")
                             for q in QUANTITIES}
                         for b, r in runs[j].items() if r.get("converged")}
    return {"runs": runs, "change_percent": change}


__all__ = ["BONE_MODELS", "QUANTITIES", "bone_model_study", "cartilage_law", "finger_fe_model", "finger_fe_vs_ef"]
