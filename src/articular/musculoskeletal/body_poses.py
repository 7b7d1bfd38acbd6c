"""Relative body poses over a motion, from an OpenSim model and its IK coordinates.

The contact stage needs, at every frame, how the child body of a joint (e.g. ``femur_r``) is
rotated relative to its parent (``pelvis``) about the joint centre, expressed in the parent
body's frame, and where that centre is. Both come from OpenSim's own kinematics (the model's
joint definitions, its coordinate couplers and constraints included), not from a re-derivation
of the joint's rotation sequence.

Conventions: lengths in mm (OpenSim's metres converted on the way out); a relative rotation
``R(t)`` maps vectors of the child's *neutral* orientation (all coordinates at their default
values) to its orientation at frame ``t``, both expressed in the parent frame, so that
``R(t0) = I`` at the default pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.io.motion import TimeSeries
from articular.musculoskeletal.opensim_session import is_rotational, load_model, opensim_log, opensim_module

M_TO_MM = 1000.0


@dataclass(frozen=True)
class JointMotion:
    """Rotation of a joint's child body relative to its parent over a motion.

    Attributes
    ----------
    time_s : (n,) float
    rotation : (n, 3, 3) float
        Child orientation relative to its default-pose orientation, in the parent frame.
    center_mm : (3,) float
        Joint centre in the parent body frame (mm), from the joint's parent offset frame.
    child_in_parent : (4, 4) float
        Pose of the child body frame in the parent body frame at the default pose (mm): maps
        child-frame coordinates (e.g. a femoral mesh registered to the femur) to the parent frame.
    center_drift_mm : float
        Largest movement of the joint centre in the parent frame over the motion (mm); 0 for a
        ball joint, non-zero when the joint translates (e.g. a coupled knee).
    parent, child, joint : str
    """

    time_s: np.ndarray
    rotation: np.ndarray
    center_mm: np.ndarray
    center_drift_mm: float
    parent: str
    child_in_parent: np.ndarray
    child: str
    joint: str


def _rotation(transform: Any) -> np.ndarray:
    R = transform.R()
    return np.array([[R.get(i, j) for j in range(3)] for i in range(3)])


def _position(vec: Any) -> np.ndarray:
    return np.array([vec.get(i) for i in range(3)])


def joint_motion(model_path: str | Path, coordinates: TimeSeries, joint: str = "hip_r") -> JointMotion:
    """Child-relative-to-parent rotations of ``joint`` at every frame of ``coordinates``.

    Parameters
    ----------
    model_path : path
        OpenSim model (.osim).
    coordinates : TimeSeries
        IK result: one column per model coordinate (degrees for rotations when
        ``in_degrees`` is true, as OpenSim writes them; m for translations).
    joint : str
        Joint name in the model (e.g. ``hip_r``).
    """
    model = load_model(model_path)
    names = [model.getJointSet().get(i).getName() for i in range(model.getJointSet().getSize())]
    if joint not in names:
        raise InputError(f"{model_path}: model has no joint {joint!r}; joints are {names}")
    with opensim_log():
        jnt = model.getJointSet().get(joint)
        parent_frame, child_frame = jnt.getParentFrame(), jnt.getChildFrame()
        parent = parent_frame.findBaseFrame().getName()
        child = child_frame.findBaseFrame().getName()
        parent_body = model.getBodySet().get(parent) if model.getBodySet().contains(parent) else model.getGround()
        child_body = model.getBodySet().get(child)
        state = model.initSystem()
        cs = model.getCoordinateSet()
        coord_names = [cs.get(i).getName() for i in range(cs.getSize())]
        missing = [c for c in coord_names if c not in coordinates.labels]
        if missing:
            raise InputError(
                f"{coordinates.source}: coordinates {missing} of {model_path} are missing; "
                "pass the IK result of this model"
            )
        if coordinates.in_degrees is None:
            raise InputError(f"{coordinates.source}: the file does not say whether angles are in degrees (inDegrees)")
        to_internal = {}
        for i in range(cs.getSize()):
            c = cs.get(i)
            rotational = is_rotational(c)
            to_internal[c.getName()] = np.pi / 180.0 if (rotational and coordinates.in_degrees) else 1.0
        model.realizePosition(state)
        X0 = child_body.findTransformBetween(state, parent_body)
        R0 = _rotation(X0)
        child_in_parent = np.eye(4)
        child_in_parent[:3, :3] = R0
        child_in_parent[:3, 3] = _position(X0.p()) * M_TO_MM
        rot, centers = [], []
        origin = opensim_module().Vec3(0.0, 0.0, 0.0)  # the joint centre in the child offset frame
        cols = {c: coordinates.column(c) * to_internal[c] for c in coord_names}
        for k in range(len(coordinates.time_s)):
            for c in coord_names:
                cs.get(c).setValue(state, float(cols[c][k]), False)
            model.assemble(state)
            model.realizePosition(state)
            Rk = _rotation(child_body.findTransformBetween(state, parent_body))
            rot.append(Rk @ R0.T)
            centers.append(_position(child_frame.findStationLocationInAnotherFrame(state, origin, parent_body)))
    centers = np.asarray(centers) * M_TO_MM
    center0 = _position(jnt.getParentFrame().findTransformInBaseFrame().p()) * M_TO_MM
    return JointMotion(
        time_s=np.asarray(coordinates.time_s, dtype=float),
        rotation=np.asarray(rot),
        center_mm=center0,
        center_drift_mm=float(np.max(np.linalg.norm(centers - center0, axis=1))),
        parent=parent,
        child=child,
        joint=joint,
        child_in_parent=child_in_parent,
    )
