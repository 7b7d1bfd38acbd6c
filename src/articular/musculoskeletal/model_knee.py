"""A musculoskeletal model's knee, read from its joint definition by OpenSim's own kinematics.

Subject geometry (an MRI knee) goes into a model's femur and tibia through what the model's
knee *does*, not through its display meshes (coarse, and generic): the knee coordinate is swept
and OpenSim places the tibia at each value (the joint's splines, couplers and constraints —
Rajagopal's patella, Delp's coupled translations — all included). From those poses:

* the **flexion axis**: the mean finite helical axis of the tibia relative to the femur over
  0–90° of anatomical flexion, expressed in the femur body frame;
* the **knee centre**: the point of that axis level (along the axis) with the tibia body's
  origin at the model's default pose;
* the **hip centre**: the origin of the hip joint's child frame in the femur body;
* the model's **femoral frame**: origin at the knee centre, z along the flexion axis (towards
  the subject's right), y along the mechanical axis (knee centre → hip centre) made
  perpendicular to z, x = y × z — the frame an MRI femur's anatomical frame is laid onto;
* the tibia's pose in the femur at every sampled coordinate value, with its Grood–Suntay
  flexion (from the model's femoral frame and the tibia body's axes), so that a scanned knee
  pose can be found in the model's motion.

Lengths in mm (OpenSim's metres converted on the way out); angles in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from articular.errors import InputError
from articular.geometry.anatomical_frames import AnatomicalFrame, knee_angles
from articular.musculoskeletal.opensim_session import is_rotational, load_model, opensim_log

M_TO_MM = 1000.0
#: Anatomical flexion range (degrees) over which the mean helical axis is taken: the arc of
#: the posterior condyles (whose sphere centres define an MRI femur's knee centre) in walking.
AXIS_FLEXION_RANGE_DEG = (0.0, 90.0)
#: Coordinate sampling step (degrees of the coordinate).
SAMPLE_STEP_DEG = 2.0


@dataclass(frozen=True, eq=False)
class ModelKnee:
    """A model knee's axis, centre and motion, in the femur body frame (mm).

    Attributes
    ----------
    model, joint, coordinate : str
        Model file, knee joint and its flexion coordinate.
    side : {"right", "left"}
    femur_body, tibia_body : str
        Parent and child bodies of the knee joint.
    flexion_axis : (3,) float
        Unit mean helical axis, towards the subject's right, in the femur body frame.
    center_mm, hip_center_mm : (3,) float
        Knee and hip centres in the femur body frame.
    femoral_frame : AnatomicalFrame
        The model's femoral frame (see the module docstring) in femur body coordinates.
    coordinate_deg : (n,) float
        Sampled values of the flexion coordinate (degrees).
    flexion_deg : (n,) float
        Grood–Suntay flexion of the tibia body at each sample (increasing).
    tibia_in_femur : (n, 4, 4) float
        Pose of the tibia body frame in the femur body frame at each sample (mm).
    axis_spread_deg : float
        Largest angle between a finite helical axis of the sweep and the mean axis (0 for a
        hinge).
    axis_offset_mm : float
        RMS distance of the finite axes from the mean axis, at the knee centre's level (0 for
        a hinge; the rolling and sliding a coupled knee builds in).
    """

    model: str
    joint: str
    coordinate: str
    side: str
    femur_body: str
    tibia_body: str
    flexion_axis: np.ndarray
    center_mm: np.ndarray
    hip_center_mm: np.ndarray
    femoral_frame: AnatomicalFrame
    coordinate_deg: np.ndarray
    flexion_deg: np.ndarray
    tibia_in_femur: np.ndarray
    axis_spread_deg: float
    axis_offset_mm: float

    def tibia_pose_at(self, flexion_deg: float) -> tuple[np.ndarray, float]:
        """Tibia body pose in the femur body frame at a Grood–Suntay flexion angle.

        Interpolated between the samples (translation linearly, rotation by slerp).

        Returns
        -------
        pose : (4, 4) float
        coordinate_deg : float
            The flexion coordinate's value there.
        """
        f = self.flexion_deg
        if not f[0] - 1e-9 <= flexion_deg <= f[-1] + 1e-9:
            raise InputError(
                f"{self.model}: a knee flexed {flexion_deg:.1f}° lies outside what {self.coordinate} reaches "
                f"({f[0]:.1f}° to {f[-1]:.1f}° of flexion within its range)"
            )
        k = int(np.clip(np.searchsorted(f, flexion_deg) - 1, 0, len(f) - 2))
        w = float((flexion_deg - f[k]) / (f[k + 1] - f[k]))
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(self.tibia_in_femur[k:k + 2, :3, :3]))
        T = np.eye(4)
        T[:3, :3] = slerp([w]).as_matrix()[0]
        T[:3, 3] = (1 - w) * self.tibia_in_femur[k, :3, 3] + w * self.tibia_in_femur[k + 1, :3, 3]
        q = (1 - w) * self.coordinate_deg[k] + w * self.coordinate_deg[k + 1]
        return T, float(q)

    def tibia_pose_at_coordinate(self, coordinate_deg: float) -> np.ndarray:
        """Tibia body pose in the femur body frame at a value of the flexion coordinate (degrees)."""
        q = self.coordinate_deg
        order = np.argsort(q)
        qs = q[order]
        if not qs[0] - 1e-9 <= coordinate_deg <= qs[-1] + 1e-9:
            raise InputError(f"{self.model}: {self.coordinate} = {coordinate_deg:.1f}° lies outside its range "
                             f"({qs[0]:.1f}° to {qs[-1]:.1f}°)")
        k = int(np.clip(np.searchsorted(qs, coordinate_deg) - 1, 0, len(qs) - 2))
        flex = self.flexion_deg[order]
        w = float((coordinate_deg - qs[k]) / (qs[k + 1] - qs[k]))
        return self.tibia_pose_at(float((1 - w) * flex[k] + w * flex[k + 1]))[0]

    def to_dict(self) -> dict:
        return {
            "model": self.model, "joint": self.joint, "coordinate": self.coordinate, "side": self.side,
            "femur_body": self.femur_body, "tibia_body": self.tibia_body,
            "flexion_axis": self.flexion_axis.tolist(), "center_mm": self.center_mm.tolist(),
            "hip_center_mm": self.hip_center_mm.tolist(),
            "femoral_frame": self.femoral_frame.to_dict(),
            "flexion_range_deg": [float(self.flexion_deg[0]), float(self.flexion_deg[-1])],
            "axis_spread_deg": self.axis_spread_deg, "axis_offset_mm": self.axis_offset_mm,
        }


def model_knee(model_path: str | Path, *, side: str, joint: str | None = None,
               coordinate: str | None = None) -> ModelKnee:
    """Read a model's knee axis, centre and motion by sweeping its flexion coordinate.

    Parameters
    ----------
    model_path : path
        OpenSim model (.osim); its femur and tibia body frames follow OpenSim's convention
        (x anterior, y superior, z right).
    side : {"right", "left"}
    joint : str, optional
        The knee joint; by default ``knee_r`` / ``knee_l``, or the one joint whose name holds
        ``knee`` and ends in ``_r`` / ``_l`` (Rajagopal's ``walker_knee_r``).
    coordinate : str, optional
        Its flexion coordinate; by default the joint's only free rotational coordinate, or the
        one whose name says flexion (``flex`` or ``angle``) when there are several.

    Raises
    ------
    InputError
        No such joint or coordinate, a locked coordinate, a knee on the other side, or a
        sweep that does not flex the knee.
    """
    if side not in ("right", "left"):
        raise InputError(f"side: expected 'right' or 'left', got {side!r}")
    model = load_model(model_path)
    js = model.getJointSet()
    names = [js.get(i).getName() for i in range(js.getSize())]
    if joint is None:
        tag = "_r" if side == "right" else "_l"
        knees = [n for n in names if n == "knee" + tag] or [n for n in names if "knee" in n and n.endswith(tag)]
        if len(knees) != 1:
            raise InputError(f"{model_path}: cannot tell which joint is the {side} knee among {', '.join(names)}; "
                             "pass it with --joint")
        joint = knees[0]
    if joint not in names:
        raise InputError(f"{model_path}: the model has no joint {joint!r}; its joints are {', '.join(names)}; "
                         "pass the knee with --joint")
    with opensim_log():
        jnt = js.get(joint)
        femur_name = jnt.getParentFrame().findBaseFrame().getName()
        tibia_name = jnt.getChildFrame().findBaseFrame().getName()
        bodies = model.getBodySet()
        if not (bodies.contains(femur_name) and bodies.contains(tibia_name)):
            raise InputError(f"{model_path}: joint {joint} joins {femur_name} and {tibia_name}; a knee joins two bodies")
        femur, tibia = bodies.get(femur_name), bodies.get(tibia_name)
        _check_parent_is_a_thigh(model_path, js, joint, femur_name)
        coord = _flexion_coordinate(model_path, jnt, coordinate)
        hip = [js.get(i) for i in range(js.getSize())
               if js.get(i).getChildFrame().findBaseFrame().getName() == femur_name]
        if not hip:
            raise InputError(f"{model_path}: no joint has {femur_name} as its child; the hip centre is unknown")
        state = model.initSystem()
        model.realizePosition(state)
        hip_center = np.array(hip[0].getChildFrame().findTransformInBaseFrame().p().to_numpy()) * M_TO_MM
        _check_model_side(model_path, model, state, femur, side, joint)
        lo, hi = np.degrees(coord.getRangeMin()), np.degrees(coord.getRangeMax())
        values = np.arange(lo, hi + 1e-9, SAMPLE_STEP_DEG)
        default = coord.getValue(state)
        poses = []
        for q in values:
            coord.setValue(state, float(np.radians(q)), False)
            try:
                model.assemble(state)
            except RuntimeError as exc:
                raise InputError(f"{model_path}: OpenSim cannot assemble the model with {coord.getName()} = {q:.0f}° "
                                 f"(within its range): {exc}") from None
            model.realizePosition(state)
            poses.append(_pose(tibia.findTransformBetween(state, femur)))
        coord.setValue(state, default, False)
        model.assemble(state)
        model.realizePosition(state)
        X0 = _pose(tibia.findTransformBetween(state, femur))
    poses = np.asarray(poses)
    return _knee_from_poses(str(model_path), joint, coord.getName(), side, femur_name, tibia_name,
                            values, poses, X0, hip_center)


def _knee_from_poses(model: str, joint: str, coordinate: str, side: str, femur_name: str, tibia_name: str,
                     values: np.ndarray, poses: np.ndarray, X0: np.ndarray, hip_center: np.ndarray) -> ModelKnee:
    """The pure-numerics half of :func:`model_knee`: axis, centre and flexion from sampled poses."""
    axis, point_fn = _mean_helical_axis(poses)
    axis = axis if axis[2] > 0 else -axis
    # provisional femoral frame → Grood–Suntay flexion of every sample (its sign: flexion is +)
    frame = _femoral_frame(axis, point_fn(X0[:3, 3]), hip_center, side)
    flex = np.array([_flexion(frame, P, side) for P in poses])
    keep = (flex >= AXIS_FLEXION_RANGE_DEG[0] - 1e-6) & (flex <= AXIS_FLEXION_RANGE_DEG[1] + 1e-6)
    if np.count_nonzero(keep) < 4 or np.ptp(flex[keep]) < 20.0:
        raise InputError(
            f"{model}: sweeping {coordinate} over its range flexes the knee {flex.min():.0f}° to {flex.max():.0f}° "
            f"(Grood–Suntay, in the femur's frame); is {coordinate} the knee's flexion, and is the model's femur "
            "frame x anterior, y superior, z right?"
        )
    axis, point_fn, spread, offset = _mean_helical_axis(poses[keep], report=True)
    axis = axis if axis[2] > 0 else -axis
    center = point_fn(X0[:3, 3])
    frame = _femoral_frame(axis, center, hip_center, side)
    flex = np.array([_flexion(frame, P, side) for P in poses])
    order = np.argsort(flex)
    if np.any(np.diff(flex[order]) <= 0):
        raise InputError(f"{model}: {coordinate} does not flex the knee monotonically over its range")
    return ModelKnee(model, joint, coordinate, side, femur_name, tibia_name, axis, center, hip_center, frame,
                     values[order], flex[order], poses[order], spread, offset)


def _check_parent_is_a_thigh(model_path, js, joint: str, body: str) -> None:
    """A knee's parent, the thigh, hangs from the pelvis, and the pelvis from ground: two joints
    (welds not counted, e.g. OpenSim-JAM's femur_distal_r on femur_r) between the knee's
    parent and ground. An ankle's parent, the tibia, is three joints away."""
    chain, current = [], body
    for _ in range(js.getSize() + 1):
        above = [js.get(i) for i in range(js.getSize())
                 if js.get(i).getChildFrame().findBaseFrame().getName() == current]
        if not above:
            break
        j = above[0]
        if j.numCoordinates() > 0:
            chain.append(j.getName())
        current = j.getParentFrame().findBaseFrame().getName()
    if len(chain) > 2:
        raise InputError(
            f"{model_path}: {joint}'s parent {body} hangs {len(chain)} joints below ground ({' → '.join(reversed(chain))}); "
            "a knee's parent, the thigh, hangs from the pelvis by the hip, two joints below ground. Is "
            f"{joint} the knee? Pass the knee with --joint"
        )


def _flexion_coordinate(model_path, jnt, name: str | None):
    coords = [jnt.get_coordinates(i) for i in range(jnt.numCoordinates())]
    names = [c.getName() for c in coords]
    if name is not None:
        if name not in names:
            raise InputError(f"{model_path}: joint {jnt.getName()} has no coordinate {name!r}; it has {names}")
        chosen = [c for c in coords if c.getName() == name]
    else:
        free = [c for c in coords if is_rotational(c) and not c.getDefaultLocked()]
        if not free:
            raise InputError(f"{model_path}: joint {jnt.getName()} has no free rotational coordinate "
                             f"(it has {names}); is it the knee? Pass the knee with --joint")
        chosen = free if len(free) == 1 else [c for c in free if "flex" in c.getName() or "angle" in c.getName()]
        if len(chosen) != 1:
            raise InputError(f"{model_path}: joint {jnt.getName()} has rotational coordinates "
                             f"{[c.getName() for c in free]}; say which is flexion with --coordinate")
    c = chosen[0]
    if not is_rotational(c):
        raise InputError(f"{model_path}: {c.getName()} is a translation; the flexion coordinate is a rotation")
    if c.getDefaultLocked():
        raise InputError(f"{model_path}: {c.getName()} is locked in the model; unlock it to sweep the knee")
    return c


def _check_model_side(model_path, model, state, femur, side: str, joint: str) -> None:
    """A right femur hangs on the right of its parent (the pelvis: +z, OpenSim's convention)."""
    js = model.getJointSet()
    hips = [js.get(i) for i in range(js.getSize()) if js.get(i).getChildFrame().findBaseFrame().getName()
            == femur.getName()]
    parent = hips[0].getParentFrame().findBaseFrame()
    z = float(np.array(femur.findStationLocationInAnotherFrame(state, _vec0(), parent).to_numpy())[2]) * M_TO_MM
    if abs(z) > 20.0 and (z > 0) != (side == "right"):
        other = "left" if side == "right" else "right"
        raise InputError(
            f"{model_path}: {femur.getName()} (the parent of {joint}) sits {abs(z):.0f} mm to the {other} of "
            f"{parent.getName()}: {joint} is a {other} knee, not a {side} one; pass the {side} knee's joint"
        )


def _vec0():
    from articular.musculoskeletal.opensim_session import opensim_module

    return opensim_module().Vec3(0.0, 0.0, 0.0)


def _pose(transform) -> np.ndarray:
    R = transform.R()
    T = np.eye(4)
    T[:3, :3] = np.array([[R.get(i, j) for j in range(3)] for i in range(3)])
    T[:3, 3] = np.array(transform.p().to_numpy()) * M_TO_MM
    return T


def _femoral_frame(axis: np.ndarray, center: np.ndarray, hip_center: np.ndarray, side: str) -> AnatomicalFrame:
    z = axis / np.linalg.norm(axis)
    mech = hip_center - center
    if np.linalg.norm(mech) < 50.0:
        raise InputError(f"the model's hip centre lies {np.linalg.norm(mech):.0f} mm from its knee centre; "
                         "is the model in metres, and is the knee's parent the femur?")
    y = mech - (mech @ z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    angle = float(np.degrees(np.arccos(np.clip(mech @ y / np.linalg.norm(mech), -1, 1))))
    return AnatomicalFrame("femur", side, center, np.c_[x, y, z],
                           {"knee_center": center, "hip_center": hip_center},
                           {"method": "model knee: mean helical axis and mechanical axis",
                            "mechanical_axis_to_y_deg": angle}, "model")


def _flexion(frame: AnatomicalFrame, tibia_pose: np.ndarray, side: str) -> float:
    tib = AnatomicalFrame("tibia", side, tibia_pose[:3, 3], tibia_pose[:3, :3], source="model tibia")
    return knee_angles(frame, tib).flexion_deg


def _mean_helical_axis(poses: np.ndarray, report: bool = False):
    """Mean finite helical axis of successive poses (n, 4, 4) of one body in another.

    Returns the unit direction and a function giving the axis point level (along the axis)
    with a given point; with ``report``, also the largest angle of a finite axis from the
    mean (degrees) and the RMS distance of the finite axes from the mean axis (mm).
    """
    dirs, points, weights = [], [], []
    for a, b in zip(poses[:-1], poses[1:]):
        D = b @ np.linalg.inv(a)
        rv = Rotation.from_matrix(D[:3, :3]).as_rotvec()
        angle = np.linalg.norm(rv)
        if angle < 1e-8:
            continue
        n = rv / angle
        t = D[:3, 3]
        p, *_ = np.linalg.lstsq(np.eye(3) - D[:3, :3], t - (t @ n) * n, rcond=None)
        dirs.append(n)
        points.append(p)
        weights.append(angle)
    if not dirs:
        raise InputError("the knee coordinate does not rotate the tibia")
    dirs, points, w = np.asarray(dirs), np.asarray(points), np.asarray(weights)
    dirs *= np.sign(dirs @ dirs[np.argmax(w)])[:, None]
    axis = (w[:, None] * dirs).sum(0)
    axis /= np.linalg.norm(axis)
    # the point closest (weighted least squares) to all finite axes, in the plane normal to the mean
    P = np.eye(3) - np.outer(axis, axis)
    A = sum(wi * (np.eye(3) - np.outer(d, d)) for wi, d in zip(w, dirs)) + np.outer(axis, axis) * w.sum()
    rhs = sum(wi * (np.eye(3) - np.outer(d, d)) @ p for wi, d, p in zip(w, dirs, points))
    base = np.linalg.solve(A, rhs)
    base = P @ base

    def level_with(q: np.ndarray) -> np.ndarray:
        return base + (q @ axis) * axis

    if not report:
        return axis, level_with
    spread = float(np.degrees(np.arctan2(np.linalg.norm(np.cross(dirs, axis), axis=1), dirs @ axis)).max())
    rel = (points - base) @ P
    offset = float(np.sqrt(np.average(np.sum(rel**2, axis=1), weights=w)))
    return axis, level_with, spread, offset


@dataclass(frozen=True)
class BodyMesh:
    """A display mesh attached to a model body.

    Attributes
    ----------
    name : str
        The ``mesh_file`` as the model names it.
    path : Path or None
        Where it was found (beside the model or in its ``Geometry/`` folder); ``None`` if not.
    scale : (3,) float
        The mesh's ``scale_factors`` (a scaled model's are not 1).
    pose_mm : (4, 4) float
        Pose of the mesh's frame in the body frame (mm).
    """

    name: str
    path: Path | None
    scale: np.ndarray
    pose_mm: np.ndarray


def body_meshes(model_path: str | Path, body: str) -> list[BodyMesh]:
    """The display meshes attached to ``body`` of an OpenSim model, found on disk where possible."""
    from articular.musculoskeletal.opensim_session import opensim_module

    osim = opensim_module()
    model = load_model(model_path)
    if not model.getBodySet().contains(body):
        raise InputError(f"{model_path}: the model has no body {body!r}")
    folder = Path(model_path).expanduser().resolve().parent
    b = model.getBodySet().get(body)
    out = []
    with opensim_log():
        for i in range(b.getPropertyByName("attached_geometry").size()):
            mesh = osim.Mesh.safeDownCast(b.get_attached_geometry(i))
            if mesh is None:
                continue
            name = mesh.get_mesh_file()
            found = [p for p in (folder / name, folder / "Geometry" / name) if p.is_file()]
            scale = np.array(mesh.get_scale_factors().to_numpy(), float)
            out.append(BodyMesh(name, found[0] if found else None, scale,
                                _pose(mesh.getFrame().findTransformInBaseFrame())))
    return out
