"""OpenSim side of static optimisation: the working model, its inputs and per-frame terms.

The model with reserves (:func:`working_model`), the coordinates and external loads written for
OpenSim's tools (:func:`prepare_inputs`), the filtered states OpenSim's own SO would use
(:func:`filtered_states`), and per frame the moment arms, forces at full activation and
passive forces (:func:`frame_terms`) that the QP of :mod:`articular.musculoskeletal.so_qp`
balances against inverse dynamics. The formulation is described in
:mod:`articular.musculoskeletal.static_optimization`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from articular.errors import InputError
from articular.io.motion import TimeSeries, read_mot, write_mot
from articular.musculoskeletal.opensim_id import (
    model_coordinates,
    read_external_loads_xml,
)
from articular.musculoskeletal.opensim_session import (
    is_rotational,
    OpenSimToolError,
    _opensim_message,
    check_time_range,
    frames_in_range,
    load_model,
    log_tail,
    opensim_log,
    opensim_module,
)


#: Specific tension (Pa) turning F_max·L_opt into a volume estimate (only ratios matter).
SPECIFIC_TENSION_PA = 0.6e6

ReserveSpec = str | Path | Mapping[str, float] | None


@dataclass(frozen=True)
class PreparedInputs:
    """Private copies OpenSim tools read: exact-time coordinates, loads XML, reserve ForceSet.

    Attributes
    ----------
    coordinates : TimeSeries
        Model coordinates (labels = coordinate names) on their exact uniform time.
    coordinates_file : Path
        Their ``.mot``.
    loads_file : Path
        ExternalLoads XML whose ``<datafile>`` is the absolute GRF path.
    grf_file : Path
        The GRF ``.mot``.
    reserves_file : Path or None
        ForceSet XML of the reserve actuators (``None``: none).
    """

    coordinates: TimeSeries
    coordinates_file: Path
    loads_file: Path
    grf_file: Path
    reserves_file: Path | None


def read_coordinates(coordinates: TimeSeries | str | Path, names: Sequence[str]) -> TimeSeries:
    """Model coordinates ``names`` from an IK result, on exact uniform times.

    Labels may be plain coordinate names or ``/jointset/…/<name>/value``. The same reader as
    inverse dynamics (:func:`articular.musculoskeletal.opensim_id.model_coordinates`), with a
    uniform time required (OpenSim's filter needs it).

    Raises
    ------
    InputError
        Unknown ``inDegrees``, missing coordinates, non-finite values, non-uniform time.
    """
    return model_coordinates(coordinates, names, require_uniform=True)


def _reserve_force_set(reserves: ReserveSpec, model: Any) -> Any | None:
    """The reserve actuators as an ``opensim.ForceSet`` (``None`` if there are none)."""
    osim = opensim_module()
    if reserves is None:
        return None
    coords = model.getCoordinateSet()
    if isinstance(reserves, Mapping):
        fs = osim.ForceSet()
        for coord, opt in reserves.items():
            if not coords.contains(str(coord)):
                raise InputError(f"reserves: {coord!r} is not a coordinate of the model")
            if not (math.isfinite(float(opt)) and float(opt) > 0):
                raise InputError(f"reserves: optimal force of {coord!r} must be > 0, got {opt!r}")
            act = osim.CoordinateActuator(str(coord))
            act.setName(f"{coord}_reserve")
            act.setOptimalForce(float(opt))
            act.setMinControl(-math.inf)
            act.setMaxControl(math.inf)
            fs.cloneAndAppend(act)
        return fs
    p = Path(reserves).expanduser().resolve()
    if not p.is_file():
        raise InputError(f"{p}: no such reserve-actuator ForceSet file; check reserves (cwd is {Path.cwd()})")
    with opensim_log() as sink:
        try:
            fs = osim.ForceSet(str(p))
        except RuntimeError as exc:
            raise InputError(f"{p}: OpenSim cannot read this ForceSet: {_opensim_message(exc)}"
                             f"{log_tail(sink)}") from None
    for i in range(fs.getSize()):
        f = fs.get(i)
        if osim.ScalarActuator.safeDownCast(f) is None or osim.Muscle.safeDownCast(f) is not None:
            raise InputError(f"{p}: {f.getName()!r} ({f.getConcreteClassName()}) is not a non-muscle "
                             f"scalar actuator; reserves must be Coordinate/Point/Torque actuators")
    return fs


#: Muscle classes whose ``ignore_tendon_compliance`` OpenSim 4.6 implements (the others reject
#: ``true`` when the model is initialised: Thelen2003Muscle "flag is not currently implemented").
RIGID_TENDON_FLAG_CLASSES = frozenset({"Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle"})
#: Muscle classes whose tendon is rigid by construction.
RIGID_TENDON_CLASSES = frozenset({"RigidTendonMuscle"})


def compliant_tendon_muscles(model: Any) -> dict[str, str]:
    """``{muscle: class}`` of the muscles whose fibre length is a state of a compliant tendon.

    Their fibre-length-dependent outputs (``getActiveForceLengthMultiplier``, the passive force)
    read that state, not the rigid-tendon length of the path; the SO force OpenSim uses,
    ``calcInextensibleTendonActiveFiberForce``, does not depend on it.
    """
    muscles = model.getMuscles()
    out = {}
    for i in range(muscles.getSize()):
        m = muscles.get(i)
        cls = m.getConcreteClassName()
        if cls in RIGID_TENDON_CLASSES:
            continue
        if m.hasProperty("ignore_tendon_compliance") and m.get_ignore_tendon_compliance():
            continue
        out[m.getName()] = cls
    return out


def working_model(model_path: str | Path, reserves: ReserveSpec = None, *, rigid_tendon: bool = True) -> Any:
    """The model with the reserve actuators appended, initialised.

    With ``rigid_tendon`` the muscles of :data:`RIGID_TENDON_FLAG_CLASSES` get
    ``ignore_tendon_compliance`` (their fibre length then follows the path); every other class
    is left as the model file has it — OpenSim rejects the flag on Thelen2003Muscle, and the
    default SO force (``calcInextensibleTendonActiveFiberForce``) is rigid-tendon for every class.

    Locked coordinates are accepted: like OpenSim's StaticOptimization, which sets acceleration
    targets only for unconstrained coordinates, the SO equality leaves them out (a lock is the
    constraint ``q = q₀``; its reaction carries that coordinate's generalised force exactly).

    Raises
    ------
    InputError
        Unreadable model or reserves, a reserve name clashing with a model force, coordinates
        driven by other constraints (couplers: not supported).
    """
    model = load_model(model_path)
    fs = _reserve_force_set(reserves, model)
    names = {model.getForceSet().get(i).getName() for i in range(model.getForceSet().getSize())}
    if fs is not None:
        for i in range(fs.getSize()):
            f = fs.get(i)
            if f.getName() in names:
                raise InputError(f"reserves: actuator {f.getName()!r} already exists in the model")
            model.addForce(f.clone())
    if rigid_tendon:
        muscles = model.updMuscles()
        for i in range(muscles.getSize()):
            if muscles.get(i).getConcreteClassName() in RIGID_TENDON_FLAG_CLASSES:
                muscles.get(i).set_ignore_tendon_compliance(True)
    with opensim_log() as sink:
        try:
            state = model.initSystem()
        except RuntimeError as exc:
            what = f"the reserve actuators of {reserves}" if reserves is not None else "no reserve actuators"
            raise InputError(f"{model_path}: OpenSim cannot initialise the model (with {what}): "
                             f"{_opensim_message(exc)}{log_tail(sink)}") from None
    coupled_coordinates(model, state, source=str(model_path))  # refuses what the SO cannot project
    return model


def coupled_coordinates(model: Any, state: Any = None, *, source: str = "model") -> dict[str, Any]:
    """``{dependent coordinate: its CoordinateCouplerConstraint}`` of the model.

    A coupler makes a coordinate a function of others (Rajagopal 2015's patella:
    ``knee_angle_r_beta = f(knee_angle_r)``); static optimisation then solves the equations of
    the independent coordinates only, with the dependent ones' generalised forces carried
    over by ∂q_dep/∂q_indep (:func:`coupling_matrix`).

    Raises
    ------
    InputError
        A coordinate constrained by anything else (a weld, point or custom constraint; a
        prescribed motion), or a coupler whose independent coordinate is itself dependent.
    """
    osim = opensim_module()
    state = model.getWorkingState() if state is None else state
    cons = model.getConstraintSet()
    couplers: dict[str, Any] = {}
    for i in range(cons.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cons.get(i))
        if c is not None and cons.get(i).isEnforced(state):
            couplers[c.getDependentCoordinateName()] = c
    coords = model.getCoordinateSet()
    other = [coords.get(i).getName() for i in range(coords.getSize())
             if coords.get(i).isConstrained(state) and not coords.get(i).getLocked(state)
             and coords.get(i).getName() not in couplers]
    kinds = sorted({cons.get(i).getConcreteClassName() for i in range(cons.getSize())
                    if cons.get(i).isEnforced(state) and osim.CoordinateCouplerConstraint.safeDownCast(cons.get(i)) is None})
    if other or kinds:
        what = f"constraint(s) of class {', '.join(kinds)}" if kinds else "a prescribed motion"
        raise InputError(f"{source}: the model has {what}{f' (constraining {other})' if other else ''}; static "
                         "optimisation here projects CoordinateCouplerConstraints and locked coordinates only. "
                         "Run OpenSim's StaticOptimization for this model")
    for dep, c in couplers.items():
        names = c.getIndependentCoordinateNames()
        chained = [names.get(k) for k in range(names.getSize()) if names.get(k) in couplers]
        if chained:
            raise InputError(f"{source}: {c.getName()} couples {dep} to {chained}, which are themselves coupled; "
                             "chains of couplers are not supported")
    return couplers


def coupling_matrix(model: Any, state: Any, couplers: dict[str, Any], independent: list[str]) -> np.ndarray:
    """S = ∂q/∂q_indep at ``state``: (n_coordinates, n_independent), model coordinate order.

    Row of an independent coordinate: its unit vector; of a coupled one: the scaled partial
    derivatives of its coupler function; of a locked one: zeros. The SO equality of the
    independent coordinates is Sᵀ(actuator generalised forces) = Sᵀτ (τ from inverse
    dynamics, which ignores constraints); muscle moment arms need no projection, since
    ``Muscle.computeMomentArm`` already differentiates along the constraints (checked on
    Rajagopal's quadriceps, which insert on the patella: −0.0667 = −0.0694 + 0.0027 m).
    """
    osim = opensim_module()
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    col = {n: k for k, n in enumerate(independent)}
    S = np.zeros((len(names), len(independent)))
    for n, k in col.items():
        S[names.index(n), k] = 1.0
    for dep, c in couplers.items():
        ind = c.getIndependentCoordinateNames()
        ind_names = [ind.get(k) for k in range(ind.getSize())]
        x = osim.Vector(len(ind_names), 0.0)
        for k, n in enumerate(ind_names):
            x.set(k, coords.get(n).getValue(state))
        scale = float(c.getPropertyByName("scale_factor").toString()) if c.hasProperty("scale_factor") else 1.0
        f = c.getFunction()
        for k, n in enumerate(ind_names):
            if n in col:  # central difference: Function.calcDerivative needs a SWIG std::vector<int>,
                # whose proxy then shadows ezc3d's own in the same process (its C3D writer breaks)
                x0, h = x.get(k), 1e-6
                x.set(k, x0 + h)
                up = f.calcValue(x)
                x.set(k, x0 - h)
                down = f.calcValue(x)
                x.set(k, x0)
                S[names.index(dep), col[n]] = scale * (up - down) / (2 * h)
    return S


def locked_coordinates(model: Any) -> list[str]:
    """Coordinates locked in the model's default state (their lock carries their load)."""
    state = model.getWorkingState()
    coords = model.getCoordinateSet()
    return [coords.get(i).getName() for i in range(coords.getSize()) if coords.get(i).getLocked(state)]


def prepare_inputs(model: Any, coordinates: TimeSeries | str | Path, grf_mot_path: str | Path | None,
                   grf_xml_path: str | Path, reserves: ReserveSpec, out: Path, trial: str) -> PreparedInputs:
    """Write the private inputs OpenSim's AnalyzeTool reads (see :class:`PreparedInputs`)."""
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    kin = read_coordinates(coordinates, names)
    coord_file = write_mot(kin, out / f"{trial}_coordinates.mot", name="Coordinates")
    tree, _forces, datafile = read_external_loads_xml(grf_xml_path)
    xml_path = Path(grf_xml_path).expanduser().resolve()
    if grf_mot_path is not None:
        grf_file = Path(grf_mot_path).expanduser().resolve()
    elif datafile is not None:
        grf_file = datafile
    else:
        raise InputError(f"{xml_path}: <datafile> is unassigned; set it or pass grf_mot_path")
    if not grf_file.is_file():
        raise InputError(f"{grf_file}: no such GRF file; check grf_mot_path or the XML's <datafile>")
    root = tree.getroot()
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    node = loads.find("datafile")
    if node is None:
        node = ET.SubElement(loads, "datafile")
    node.text = str(grf_file)
    loads_file = out / f"{trial}_external_loads.xml"
    tree.write(loads_file, encoding="UTF-8", xml_declaration=True)
    reserves_file = None
    if reserves is not None:
        fs = _reserve_force_set(reserves, model)
        reserves_file = out / f"{trial}_reserves.xml"
        fs.printToXML(str(reserves_file))
    return PreparedInputs(kin, coord_file, loads_file, grf_file, reserves_file)


def filtered_states(model: Any, coordinates_file: Path, in_degrees: bool, lowpass_hz: float | None,
                    times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q (rad, m) and u (rad/s, m/s) at ``times`` exactly as OpenSim's AnalyzeTool makes them.

    ``AnalyzeTool.setStatesFromMotion``: pad by half the length, IIR low-pass, quintic GCV
    splines, speeds from their derivative — the states OpenSim's StaticOptimization and
    JointReaction see. Columns in the model's coordinate order.
    """
    osim = opensim_module()
    state = model.initSystem()
    tool = osim.AnalyzeTool()
    tool.setToolOwnsModel(False)
    tool.setModel(model)
    tool.setLowpassCutoffFrequency(-1.0 if lowpass_hz is None else float(lowpass_hz))
    with opensim_log() as sink:
        try:
            tool.setStatesFromMotion(state, osim.Storage(str(coordinates_file)), bool(in_degrees))
        except RuntimeError as exc:
            raise OpenSimToolError(f"{coordinates_file}: OpenSim could not form states: "
                                   f"{_opensim_message(exc)}{log_tail(sink)}") from None
    store = tool.getStatesStorage()
    arr = osim.ArrayDouble()
    store.getTimeColumn(arr)
    t_store = np.array([arr.get(i) for i in range(arr.getSize())])
    idx = np.searchsorted(t_store, times).clip(1, t_store.size - 1)
    idx = np.where(np.abs(t_store[idx - 1] - times) < np.abs(t_store[idx] - times), idx - 1, idx)
    if np.max(np.abs(t_store[idx] - times), initial=0.0) > 1e-6:
        raise OpenSimToolError(f"{coordinates_file}: OpenSim's states do not hold the frames asked for")
    coords = model.getCoordinateSet()
    # rows by state index: Storage.getDataColumn starts at t = 0 by default, the padded states before it
    cols = {kind: [store.getStateIndex(f"{coords.get(i).getAbsolutePathString()}/{kind}")
                   for i in range(coords.getSize())] for kind in ("value", "speed")}
    if min(min(c) for c in cols.values()) < 0:
        raise OpenSimToolError(f"{coordinates_file}: OpenSim's states lack coordinate values or speeds")
    q = np.empty((len(times), coords.getSize()))
    u = np.empty_like(q)
    for k, row in enumerate(idx):
        data = store.getStateVector(int(row)).getData()
        q[k] = [data.get(j) for j in cols["value"]]
        u[k] = [data.get(j) for j in cols["speed"]]
    return q, u


@dataclass(frozen=True)
class FrameTerms:
    """Muscle and actuator terms of the SO equality at each frame.

    Attributes
    ----------
    max_active_force_N : (n_frames, n_muscles) float
        F̄ (N): force at full activation.
    passive_force_N : (n_frames, n_muscles) float
        Pᵢ (N) (zeros unless ``include_passive``).
    moment_arms : (n_frames, n_muscles, n_coords) float
        Rᵢq (m for rotations, m/m for translations).
    actuator_gen_forces : (n_frames, n_actuators, n_coords) float
        Fⱼ·Gⱼq: generalised force at unit control (N·m or N).
    coupling : (n_frames, n_coords, n_independent) float
        S = ∂q/∂q_indep (:func:`coupling_matrix`): identity columns of the unconstrained
        coordinates, coupler derivatives, zeros for locked coordinates.
    independent : tuple of int
        Model-order indices of the independent coordinates (the columns of ``coupling``).
    """

    max_active_force_N: np.ndarray
    passive_force_N: np.ndarray
    moment_arms: np.ndarray
    actuator_gen_forces: np.ndarray
    coupling: np.ndarray
    independent: tuple[int, ...]


def _speed_indices(model: Any, state: Any) -> list[int]:
    """Index in the state's u of each coordinate's speed (model coordinate order)."""
    coords = model.getCoordinateSet()
    nu = state.getNU()
    saved = state.getU().to_numpy().copy()
    out = []
    for i in range(coords.getSize()):
        state.setU(opensim_module().Vector(nu, 0.0))
        coords.get(i).setSpeedValue(state, 1.0)
        out.append(int(np.argmax(np.abs(state.getU().to_numpy()))))
    state.setU(opensim_module().Vector.createFromMat(saved))
    return out


def spanned_coordinates(model: Any, muscle: Any, couplers: dict[str, Any] | None = None) -> list[int]:
    """Indices (model coordinate order) of the coordinates a muscle's path can have a moment arm about.

    The joints on the kinematic-tree paths between consecutive bodies of its path points and
    from each wrap object's body to the path, their coordinates, the coordinates that move
    (MovingPathPoint) or switch (ConditionalPathPoint) its points, and both sides of any
    coupler touching those (OpenSim's moment arm about either is the derivative along the
    constraint). The path length depends on no other coordinate, so −∂L/∂q is exactly zero
    there: OpenSim's ``computeMomentArm`` agrees to 1e-15 in random poses of gait10dof18musc,
    Gait2392 and Hamner 2010; on Rajagopal 2015 it returns up to 4e-4 m for the medial
    gastrocnemius about the hip and pelvis coordinates, where finite differences of the
    length give 0.0. Skipping them makes the per-frame terms ≈ 6× faster on full-body models
    (Rajagopal: 80 muscles, 39 coordinates). A path that is not a GeometryPath gets every
    coordinate.
    """
    osim = opensim_module()
    coords = model.getCoordinateSet()
    every = list(range(coords.getSize()))
    path = osim.GeometryPath.safeDownCast(muscle.getPath())
    if path is None:
        return every
    points = path.getPathPointSet()
    bodies = [points.get(j).getParentFrame().findBaseFrame().getName() for j in range(points.getSize())]
    driving: set[str] = set()  # coordinates that move or switch path points directly
    for j in range(points.getSize()):
        moving = osim.MovingPathPoint.safeDownCast(points.get(j))
        if moving is not None:
            for has, get in (("hasXCoordinate", "getXCoordinate"), ("hasYCoordinate", "getYCoordinate"),
                             ("hasZCoordinate", "getZCoordinate")):
                if getattr(moving, has)():
                    driving.add(getattr(moving, get)().getName())
        conditional = osim.ConditionalPathPoint.safeDownCast(points.get(j))
        if conditional is not None and conditional.hasCoordinate():
            driving.add(conditional.getCoordinate().getName())
    wraps = path.getWrapSet()
    wrap_bodies = [wraps.get(j).getWrapObject().getFrame().findBaseFrame().getName() for j in range(wraps.getSize())]
    joints = model.getJointSet()
    up: dict[str, tuple[str, Any]] = {}
    for j in range(joints.getSize()):
        jt = joints.get(j)
        up[jt.getChildFrame().findBaseFrame().getName()] = (jt.getParentFrame().findBaseFrame().getName(), jt)

    def chain(body: str) -> list[str]:
        out = [body]
        while out[-1] in up and len(out) <= joints.getSize():
            out.append(up[out[-1]][0])
        return out

    crossed: set[str] = set()
    pairs = list(zip(bodies, bodies[1:])) + [(w, bodies[0]) for w in wrap_bodies if bodies]
    for a, b in pairs:
        if a == b:
            continue
        ca, cb = chain(a), chain(b)
        common = next((x for x in ca if x in set(cb)), None)
        for c in (ca, cb):
            for body in c[: c.index(common) if common in c else len(c)]:
                if body in up:
                    crossed.add(up[body][1].getName())
    names = set(driving)
    for jname in crossed:
        jt = joints.get(jname)
        for k in range(jt.numCoordinates()):
            names.add(jt.get_coordinates(k).getName())
    for dep, c in (couplers or {}).items():  # a coupled pair moves together: both, or neither
        ind = c.getIndependentCoordinateNames()
        ind_names = {ind.get(k) for k in range(ind.getSize())}
        if dep in names or names & ind_names:
            names.update(ind_names | {dep})
    index = {coords.get(i).getName(): i for i in every}
    return sorted(index[n] for n in names if n in index)


def frame_terms(model: Any, times: np.ndarray, q: np.ndarray, u: np.ndarray, *,
                force_model: Literal["opensim", "rigid_tendon"] = "opensim",
                include_passive: bool = False) -> FrameTerms:
    """Evaluate F̄, P, moment arms and actuator generalised forces at each frame.

    ``model`` comes from :func:`working_model`; ``q``, ``u`` from :func:`filtered_states`.
    ``force_model="rigid_tendon"`` and ``include_passive`` need every muscle's fibre length to
    follow its path: a muscle of a class that keeps a compliant tendon (see
    :func:`compliant_tendon_muscles`) is refused for them, naming the class.
    Non-muscle actuators: a ``CoordinateActuator`` acts on its coordinate with its optimal force;
    any other (Point/Torque actuators) is evaluated as ``M·Δu̇`` for a unit control, every other
    actuation overridden to 0.
    """
    osim = opensim_module()
    if force_model == "rigid_tendon" or include_passive:
        compliant = compliant_tendon_muscles(model)
        if compliant:
            classes = sorted(set(compliant.values()))
            raise InputError(
                f"{len(compliant)} muscle(s) ({', '.join(list(compliant)[:4])}{'…' if len(compliant) > 4 else ''}) "
                f"of class {', '.join(classes)} keep a compliant tendon (OpenSim implements ignore_tendon_compliance "
                f"only for {', '.join(sorted(RIGID_TENDON_FLAG_CLASSES))}), so their fibre length is not the "
                "rigid-tendon one that force_model='rigid_tendon' and include_passive need; use "
                "force_model='opensim' without include_passive (OpenSim's own SO force, valid for every class)")
    state = model.initSystem()
    coords = model.getCoordinateSet()
    coord_list = [coords.get(i) for i in range(coords.getSize())]
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    muscle_names = {m.getName() for m in muscles}
    acts = model.getActuators()
    others = [osim.ScalarActuator.safeDownCast(acts.get(i)) for i in range(acts.getSize())
              if acts.get(i).getName() not in muscle_names]
    for i in range(acts.getSize()):
        sa = osim.ScalarActuator.safeDownCast(acts.get(i))
        sa.overrideActuation(state, True)
        sa.setOverrideActuation(state, 0.0)
    uidx = _speed_indices(model, state)
    coord_index = {c.getName(): k for k, c in enumerate(coord_list)}
    couplers = coupled_coordinates(model, state)
    independent = [c.getName() for c in coord_list if not c.isConstrained(state)]
    spans = [spanned_coordinates(model, mus, couplers) for mus in muscles]
    matter = model.getMatterSubsystem()
    nf, nm, nq, na = len(times), len(muscles), len(coord_list), len(others)
    fbar, passive = np.zeros((nf, nm)), np.zeros((nf, nm))
    R, G = np.zeros((nf, nm, nq)), np.zeros((nf, na, nq))
    S = np.zeros((nf, nq, len(independent)))
    with opensim_log():
        for k, t in enumerate(times):
            state.setTime(float(t))
            for j, c in enumerate(coord_list):
                c.setValue(state, float(q[k, j]), False)
                c.setSpeedValue(state, float(u[k, j]))
            model.realizeVelocity(state)
            S[k] = coupling_matrix(model, state, couplers, independent)
            for i, mus in enumerate(muscles):
                if force_model == "opensim":
                    fbar[k, i] = mus.calcInextensibleTendonActiveFiberForce(state, 1.0)
                else:
                    fbar[k, i] = (mus.getMaxIsometricForce() * mus.getActiveForceLengthMultiplier(state)
                                  * mus.getForceVelocityMultiplier(state) * mus.getCosPennationAngle(state))
                if include_passive:
                    passive[k, i] = (mus.getMaxIsometricForce() * mus.getPassiveForceMultiplier(state)
                                     * mus.getCosPennationAngle(state))
                for j in spans[i]:
                    R[k, i, j] = mus.computeMomentArm(state, coord_list[j])
            generic = []
            for a, act in enumerate(others):
                ca = osim.CoordinateActuator.safeDownCast(act)
                if ca is not None:
                    G[k, a, coord_index[ca.get_coordinate()]] = act.getOptimalForce()
                else:
                    generic.append(a)
            if generic:
                model.realizeAcceleration(state)
                udot0 = state.getUDot().to_numpy().copy()
                for a in generic:
                    others[a].setOverrideActuation(state, others[a].getOptimalForce())
                    model.realizeAcceleration(state)
                    du = osim.Vector.createFromMat(state.getUDot().to_numpy() - udot0)
                    f = osim.Vector()
                    matter.multiplyByM(state, du, f)
                    G[k, a] = f.to_numpy()[uidx]
                    others[a].setOverrideActuation(state, 0.0)
    return FrameTerms(fbar, passive, R, G, S, tuple(coord_index[n] for n in independent))


def estimate_muscle_volumes(model: Any, specific_tension_pa: float = SPECIFIC_TENSION_PA) -> dict[str, float]:
    """Muscle volumes (m³) estimated as V = F_max·L_opt / σ (PCSA = F_max / σ).

    Only the ratios enter the cost; σ (Pa) defaults to :data:`SPECIFIC_TENSION_PA` (60 N/cm²).
    """
    muscles = model.getMuscles()
    return {muscles.get(i).getName(): muscles.get(i).getMaxIsometricForce()
            * muscles.get(i).getOptimalFiberLength() / specific_tension_pa for i in range(muscles.getSize())}


def muscle_cost_weights(names: Sequence[str], weights: Mapping[str, float] | None,
                        volumes: Mapping[str, float] | None) -> np.ndarray:
    """Wᵢ·V̂ᵢ per muscle, V̂ᵢ = Vᵢ / mean(V) (dimensionless; 1 when ``volumes`` is ``None``).

    Normalising by the mean keeps the muscles on the scale of the reserve actuators (whose cost
    is OpenSim's (force/optimal force)²) whatever unit the volumes are given in.
    """
    out = np.ones(len(names))
    for label, given in (("weights", weights), ("volumes", volumes)):
        if given is None:
            continue
        unknown = sorted(set(given) - set(names))
        missing = [n for n in names if n not in given]
        if unknown or missing:
            raise InputError(f"{label}: need exactly the model's muscles; unknown {unknown}, missing {missing}")
        vals = np.array([float(given[n]) for n in names])
        if not np.all(np.isfinite(vals) & (vals > 0)):
            raise InputError(f"{label}: every value must be finite and > 0")
        out *= vals / vals.mean() if label == "volumes" else vals
    return out


def _bounds(model: Any, names: Sequence[str], muscle_names: set[str],
            activation_bounds: tuple[float, float] | None) -> tuple[np.ndarray, np.ndarray]:
    osim = opensim_module()
    acts = model.getActuators()
    lo, hi = [], []
    for n in names:
        a = osim.ScalarActuator.safeDownCast(acts.get(n))
        if n in muscle_names and activation_bounds is not None:
            lo.append(activation_bounds[0])
            hi.append(activation_bounds[1])
        else:
            lo.append(a.getMinControl())
            hi.append(a.getMaxControl())
    lo_a, hi_a = np.array(lo, dtype=float), np.array(hi, dtype=float)
    if np.any(lo_a > hi_a):
        raise InputError(f"activation bounds: lower > upper for {[n for n, l, h in zip(names, lo_a, hi_a) if l > h]}")
    return lo_a, hi_a


def _actuator_unit(model: Any, name: str) -> str:
    """N·m for torque-like actuators, N for forces (CoordinateActuator: its coordinate's kind)."""
    osim = opensim_module()
    act = model.getActuators().get(name)
    ca = osim.CoordinateActuator.safeDownCast(act)
    if ca is not None:
        coord = model.getCoordinateSet().get(ca.get_coordinate())
        return "N·m" if is_rotational(coord) else "N"
    return "N·m" if osim.TorqueActuator.safeDownCast(act) is not None else "N"


def _trial_name(coordinates: TimeSeries | str | Path) -> str:
    if isinstance(coordinates, TimeSeries):
        return Path(coordinates.source).stem if coordinates.source else "coordinates"
    return Path(coordinates).stem


def _frames(inputs: PreparedInputs, time_range: Sequence[float] | None) -> np.ndarray:
    """Kinematic frame times inside ``time_range`` and inside the GRF span (s).

    Raises
    ------
    InputError
        No overlap, or a range reaching outside it (OpenSim would solve padded data).
    """
    kin = inputs.coordinates
    grf_t = read_mot(inputs.grf_file).time_s
    lo, hi = max(grf_t[0], kin.time_s[0]), min(grf_t[-1], kin.time_s[-1])
    if lo >= hi:
        raise InputError(f"{kin.source or 'coordinates'} and {inputs.grf_file} do not overlap in time; "
                         f"pair the kinematics with the GRF of the same trial")
    slack = 1e-3 * float(np.min(np.diff(kin.time_s))) if kin.n_frames > 1 else 1e-9
    tr = check_time_range(time_range, "static optimization")
    if tr is not None and (tr[0] < lo - slack or tr[1] > hi + slack):
        raise InputError(f"static optimization: time_range {tr[0]:g}–{tr[1]:g} s reaches outside the span "
                         f"covered by both the kinematics and the GRF ({lo:g}–{hi:g} s)")
    k0, k1 = frames_in_range(kin.time_s, tr or (lo, hi), slack, kin.source or "coordinates")
    return kin.time_s[k0:k1 + 1]


def _scalar(actuator: Any) -> Any:
    return opensim_module().ScalarActuator.safeDownCast(actuator)


__all__ = ["FrameTerms", "PreparedInputs", "RIGID_TENDON_CLASSES", "RIGID_TENDON_FLAG_CLASSES", "ReserveSpec", "SPECIFIC_TENSION_PA", "compliant_tendon_muscles", "coupled_coordinates", "coupling_matrix", "locked_coordinates", "spanned_coordinates", "estimate_muscle_volumes", "filtered_states", "frame_terms", "muscle_cost_weights", "prepare_inputs", "read_coordinates", "working_model"]
