"""A body placed rigidly before the first step: the start pose of a force-controlled run.

A force-controlled contact run cannot begin with the loaded bone out of contact (nothing holds it along the
free directions), so it used to begin with an *approach step*: the bone's reference node driven, displacement
controlled, to a pose in contact (the elastic foundation's). That step is a full nonlinear contact solve whose
answer is thrown away: on the MRI knee compartment it took 11 of the run's 21 Newton iterations (docs/fe3d.md,
"Performance"). Placing the bone at that pose in the deck instead (its nodes moved rigidly, the surfaces
overlapping by the EF's approach) lets the one force step start from there: CalculiX's penalty contact turns
the overlap into contact stiffness at its first iteration.

:func:`placed_model` returns the model CalculiX is given: each part of ``SolidModel.start_pose`` with its nodes,
reference node, spring ends and load points moved by ``x0 = R (x − c) + c + t`` (``c`` its reference point as
built, ``R`` the rotation of the rotation vector ``rotation_rad``), its material axes turned by ``R``, the springs
that end on it with their tables shifted by the change in length (so the force stays a function of the length
as built), and the steps' prescribed translations and rotations of the part made relative to the start pose.
Everything :func:`~articular.fe.solid3d.run.run_solid` returns is measured from the model *as built*, as if the
approach had been a step (:func:`as_built_offsets` and the reader): reference displacements add ``t``, rotations
compose (``R(u) R``), nodal displacements add ``x0 − x``.

Prescribed rotations are written as ``value − rotation_rad`` per component: exact when the start rotation and
the step's rotation turn about one axis (one free rotation, the usual case), to second order in the angles
otherwise.

A start *rotation* is exact geometry, but in linear geometry (no NLGEOM) it changes the configuration the
problem is linearised about, and with it the answer to first order in the angle where a lever turns (a tendon's
insertion): :func:`~articular.fe.solid3d.joint.joint_model` therefore places bones by translation only
(docs/fe3d.md, "Performance"). A start translation changes nothing but the start.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from articular.errors import InputError

__all__ = ["START_MODES", "StartPose", "force_start", "placed_model", "node_offsets_mm", "rotation_composed"]

#: How a force-controlled run reaches contact: the bone placed at the pose in the deck, or a displacement step there.
START_MODES = ("placed", "approach_step")


@dataclass(frozen=True)
class StartPose:
    """A rigid placement of one body before the first step.

    Attributes
    ----------
    translation_mm : (3,) float
        Of the body's reference point (mm).
    rotation_rad : (3,) float
        Rotation vector (rad) about the reference point as built.
    """

    translation_mm: tuple[float, float, float]
    rotation_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        return Rotation.from_rotvec(np.asarray(self.rotation_rad, float)).as_matrix()

    def move(self, x_mm: np.ndarray, centre_mm: np.ndarray) -> np.ndarray:
        """(n, 3) or (3,) points of the body at the start pose."""
        x = np.asarray(x_mm, float)
        c = np.asarray(centre_mm, float)
        return (x - c) @ self.matrix().T + c + np.asarray(self.translation_mm, float)


def force_start(start: str, *, part: str, translation_mm, approach_step, load_steps, where: str):
    """The steps and start pose of a force-controlled run whose ``part`` begins at ``translation_mm``.

    Parameters
    ----------
    start : {"placed", "approach_step"}
        ``"placed"``: the part translated there in the deck, then ``load_steps`` (no approach step);
        ``"approach_step"``: ``approach_step`` (displacement-controlled, to that pose) first, as built.
    part : str
        The loaded part.
    translation_mm : (3,) float
        Of its reference point (mm), e.g. the EF's approach.
    approach_step, load_steps : LoadStep, sequence of LoadStep
        The displacement step to the pose, and the force steps after it.
    where : str
        Names the caller in the error for a bad ``start``.

    Returns
    -------
    (tuple of LoadStep, dict of str to StartPose)
        For :class:`~articular.fe.solid3d.deck.SolidModel`'s ``steps`` and ``start_pose``.
    """
    if start == "approach_step":
        return (approach_step, *load_steps), {}
    if start == "placed":
        return tuple(load_steps), {part: StartPose(tuple(float(v) for v in np.asarray(translation_mm, float)))}
    raise InputError(f"{where}: start is 'placed' (the bone put at the contact pose in the deck, one force step) or "
                     f"'approach_step' (a displacement-controlled step to that pose first), got {start!r}")


def reference_point_mm(part) -> np.ndarray:
    """The part's reference point as built: ``reference_mm``, or the centroid of its tied nodes (as the deck)."""
    if part.reference_mm is not None:
        return np.asarray(part.reference_mm, float)
    return np.mean(np.asarray(part.nodes_mm, float)[part.tied_nodes()], axis=0)


def _check(model) -> None:
    for name, pose in model.start_pose.items():
        part = model.part(name)
        if not part.has_reference:
            raise InputError(f"start pose of part {name!r}: it has no reference node (rigid, or a bone set) to place")
        for what, v in (("translation_mm", pose.translation_mm), ("rotation_rad", pose.rotation_rad)):
            a = np.asarray(v, float)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise InputError(f"start pose of part {name!r}: {what} must be 3 finite numbers, got {v!r}")


def placed_model(model):
    """The model as CalculiX is given it: every part of ``model.start_pose`` at its start pose (module docstring).
    A model without a start pose is returned as it is."""
    if not model.start_pose:
        return model
    _check(model)
    poses = model.start_pose
    centres = {n: reference_point_mm(model.part(n)) for n in poses}
    parts = []
    for p in model.parts:
        if p.name in poses:
            pose, c = poses[p.name], centres[p.name]
            R = pose.matrix()
            sections = tuple(dataclasses.replace(s, axes=None if s.axes is None else np.asarray(s.axes, float) @ R.T)
                             for s in p.sections)
            p = dataclasses.replace(p, nodes_mm=pose.move(p.nodes_mm, c), reference_mm=pose.move(c, c),
                                    sections=sections)
        parts.append(p)
    springs = []
    for sp in model.springs:
        a = poses[sp.part_a].move(sp.point_a_mm, centres[sp.part_a]) if sp.part_a in poses else sp.point_a_mm
        b = poses[sp.part_b].move(sp.point_b_mm, centres[sp.part_b]) if sp.part_b in poses else sp.point_b_mm
        moved = dataclasses.replace(sp, point_a_mm=np.asarray(a, float), point_b_mm=np.asarray(b, float))
        # the table is a function of the elongation from the length as built: from the start length, shifted
        shift = moved.length_mm - sp.length_mm
        springs.append(dataclasses.replace(moved, elongation_mm=np.asarray(sp.elongation_mm, float) - shift))
    points = tuple(dataclasses.replace(lp, point_mm=poses[lp.part].move(lp.point_mm, centres[lp.part]))
                   if lp.part in poses else lp for lp in model.load_points)

    def relative(values: dict, offset: str) -> dict:
        out = dict(values)
        for name, pose in poses.items():
            if name in out:
                o = np.asarray(getattr(pose, offset), float)
                out[name] = tuple(None if v is None or not np.isfinite(v) else float(v) - o[d]
                                  for d, v in enumerate(out[name]))
        return out

    steps = tuple(dataclasses.replace(st, displacement_mm=relative(st.displacement_mm, "translation_mm"),
                                      rotation_rad=relative(st.rotation_rad, "rotation_rad")) for st in model.steps)
    return dataclasses.replace(model, parts=tuple(parts), springs=tuple(springs), load_points=points, steps=steps,
                               start_pose={})


def node_offsets_mm(model, placed, part: str) -> np.ndarray:
    """(n, 3) the start pose's move of each node of ``part`` (``x0 − x``; zeros for a part not placed)."""
    return np.asarray(placed.part(part).nodes_mm, float) - np.asarray(model.part(part).nodes_mm, float)


def rotation_composed(pose: StartPose | None, rotation_rad: np.ndarray) -> np.ndarray:
    """(k, 3) the rotation from as built: each step's rotation vector (from the start pose) after the start
    rotation, ``R(u) R``, as a rotation vector."""
    u = np.asarray(rotation_rad, float).reshape(-1, 3)
    if pose is None or not np.any(np.asarray(pose.rotation_rad, float)):
        return u
    ok = np.all(np.isfinite(u), axis=1)
    out = np.full_like(u, np.nan)
    if ok.any():
        out[ok] = (Rotation.from_rotvec(u[ok]) * Rotation.from_rotvec(np.asarray(pose.rotation_rad, float))).as_rotvec()
    return out
