"""The knee extensors' pull on the tibia in a model without a patella, and the patellar tendon that replaces it.

Why (issue #12): in models whose quadriceps insert on the tibia through a moving path point
(gait10dof18musc, Gait2392/2354 — Delp et al. 1990's knee), the extensors pull the tibia along
the quadriceps' own line, towards the femur. In flexion that line leans posteriorly in the
tibia's frame, so OpenSim's knee joint reaction carries an anterior shear that balances it (up
to 0.33 of the axial force in the shared trial), where instrumented implants measure shear
10–20 times smaller than the axial force (Kutzner et al. 2010, J Biomech 43: 2164). In the
real knee the quadriceps pull the patella; the tibia feels the patellar tendon, which runs
from the tibial tuberosity up and *anteriorly* to the patella at walking's small flexion
angles, and the patellofemoral joint takes the rest.

What is done: the tibiofemoral reaction is the model's knee reaction with the extensors' pull
on the tibia exchanged for a patellar tendon force,

    F_TF = F_JR + Σ F_ext(model) − F_PT,     F_PT = ratio · Σ tension · û_PT,
    M_TF = M_JR + Σ r_ext × F_ext(model) − r_T × F_PT      (about the tibia body's origin),

with û_PT from the tibial tuberosity T to the point where the model's extensors act on the
tibia (the model's virtual patella, which moves with flexion), and ``ratio`` = F_PT / F_Q = 1
by default: a frictionless pulley, as measured near extension in vivo (ratio ≥ 1 at knee angles
≤ 20°: "The effective quadriceps and patellar tendon moment arms relative to the tibiofemoral
finite helical axis", dynamic MRI of 40 subjects, PMC4662057). Tibial equilibrium is the same
with either set of forces; only who carries what changes. Limitations: the model's flexion
moment arm is not re-derived (flexion is held in the knee's balance, so its moment does not
enter), and models whose extensors act on a patella body are passed through unchanged.

Units: tibia body frame, mm and N (moments N·mm) unless a name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from articular.errors import InputError
from articular.io.motion import TimeSeries

M_TO_MM = 1000.0
#: Patellar tendon to quadriceps force ratio of the pulley (see the module docstring).
PATELLAR_FORCE_RATIO = 1.0


@dataclass(frozen=True)
class ExtensorPull:
    """What the model's knee extensors apply to the tibia, per frame, in the tibia body frame.

    Attributes
    ----------
    time_s : (n,) float
    muscles : tuple of str
        The extensors found: muscles with an extension moment arm about the knee's flexion
        coordinate that reach the tibia through a moving path point (a virtual patella).
    tension_N : (n,) float
        Σ their tensions (the SO forces).
    force_N : (n, 3) float
        Σ the forces they apply to the tibia.
    moment_Nmm : (n, 3) float
        Σ their moments on the tibia about its body origin.
    patella_mm : (n, 3) float
        Tension-weighted point where they act on the tibia: the model's virtual patella.
    tibia_body : str
    """

    time_s: np.ndarray
    muscles: tuple[str, ...]
    tension_N: np.ndarray
    force_N: np.ndarray
    moment_Nmm: np.ndarray
    patella_mm: np.ndarray
    tibia_body: str


def _vec(v) -> np.ndarray:
    return np.array([v.get(i) for i in range(3)], float)


def _virtual_patella(muscle, tibia: str) -> bool:
    """Whether the muscle's path reaches the tibia through a ``MovingPathPoint`` (Delp's virtual patella).

    That is the construct to exchange: a quadriceps bridging femur and tibia directly. A model
    with a patella body routes the quadriceps over it and on to the tibia through fixed points
    (Rajagopal 2015: the last segment already runs along the patellar tendon), and muscles
    such as the tensor fasciae latae reach the tibia through fixed points too: they are left
    alone.
    """
    points = muscle.getGeometryPath().getPathPointSet()
    return any(points.get(j).getConcreteClassName() == "MovingPathPoint"
               and points.get(j).getParentFrame().findBaseFrame().getName() == tibia
               for j in range(points.getSize()))


def extensor_pull_on_tibia(model_path: str | Path, coordinates: TimeSeries, muscle_forces: TimeSeries, *,
                           joint: str, coordinate: str, extension_sign: float, times_s) -> ExtensorPull:
    """The knee extensors' forces on the tibia at ``times_s``, from OpenSim's own muscle paths.

    Parameters
    ----------
    model_path : path
    coordinates : TimeSeries
        The model's IK result (every coordinate; degrees for rotations unless it says not).
    muscle_forces : TimeSeries
        Muscle tensions (N), one column per muscle (``StaticOptimizationResult.forces``).
    joint, coordinate : str
        The knee joint (its child is the tibia) and its flexion coordinate.
    extension_sign : float
        +1 if increasing the coordinate extends the knee, −1 if it flexes it.
    times_s : (n,) float

    Returns
    -------
    ExtensorPull
        With no muscle at all when no extensor reaches the tibia through a virtual patella
        (e.g. a model with a patella body, whose quadriceps already pull the tibia along the
        patellar tendon).
    """
    from articular.musculoskeletal.opensim_session import is_rotational, load_model, opensim_log, opensim_module

    osim = opensim_module()
    times = np.asarray(times_s, float)
    model = load_model(model_path)
    state = model.initSystem()
    js = model.getJointSet()
    if not js.contains(joint):
        raise InputError(f"{model_path}: no joint {joint!r}")
    tibia = js.get(joint).getChildFrame().findBaseFrame()
    cs = model.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    missing = [c for c in names if c not in coordinates.labels]
    if missing:
        raise InputError(f"{coordinates.source}: coordinates {missing[:5]} of {model_path} are missing; pass its IK result")
    scale = {c: (np.pi / 180.0 if is_rotational(cs.get(c)) and coordinates.in_degrees else 1.0) for c in names}
    q = {c: np.interp(times, coordinates.time_s, coordinates.column(c) * scale[c]) for c in names}
    muscles_all = model.getMuscles()
    knee = cs.get(coordinate)
    extensors = []
    model.realizePosition(state)
    for i in range(muscles_all.getSize()):
        mus = muscles_all.get(i)
        if _virtual_patella(mus, tibia.getName()) and extension_sign * mus.computeMomentArm(state, knee) > 1e-4:
            extensors.append(mus)   # extends the knee through a point that moves on the tibia with flexion
    found = tuple(m.getName() for m in extensors)
    absent = [m for m in found if m not in muscle_forces.labels]
    if absent:
        raise InputError(f"{muscle_forces.source}: no force for the knee extensor(s) {absent}")
    n = len(times)
    force, moment, point, tension = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    ground = model.getGround()
    with opensim_log():
        for k in range(n):
            for c in names:
                cs.get(c).setValue(state, float(q[c][k]), False)
            model.assemble(state)
            model.realizePosition(state)
            for mus in extensors:
                f = float(np.interp(times[k], muscle_forces.time_s, muscle_forces.column(mus.getName())))
                arr = osim.ArrayPointForceDirection()
                mus.getGeometryPath().getPointForceDirections(state, arr)
                for j in range(arr.getSize()):
                    pfd = arr.get(j)
                    frame = pfd.frame()
                    if frame.findBaseFrame().getName() != tibia.getName():
                        continue
                    d = _vec(ground.expressVectorInAnotherFrame(state, pfd.direction(), tibia))
                    if not np.any(d):
                        continue   # a point between two points of the same body: no net force
                    p = _vec(frame.findStationLocationInAnotherFrame(state, pfd.point(), tibia)) * M_TO_MM
                    d = d * pfd.scale()
                    fv = f * d   # OpenSim's pull per unit tension at the point (its direction × scale)
                    force[k] += fv
                    moment[k] += np.cross(p, fv)
                    point[k] += f * np.linalg.norm(d) * p
                    tension[k] += f * np.linalg.norm(d)
    with np.errstate(invalid="ignore", divide="ignore"):
        patella = np.where(tension[:, None] > 0, point / tension[:, None], np.nan)
    return ExtensorPull(times, found, tension, force, moment, patella, tibia.getName())


def patellar_tendon(pull: ExtensorPull, tuberosity_mm: np.ndarray, ratio: float = PATELLAR_FORCE_RATIO
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Patellar tendon force on the tibia (N, (n, 3)) and its moment about the tibia origin (N·mm).

    From the tuberosity ``tuberosity_mm`` (tibia body frame) to the model's virtual patella,
    ``ratio`` times the extensors' tension.
    """
    T = np.asarray(tuberosity_mm, float)
    d = pull.patella_mm - T
    u = d / np.linalg.norm(d, axis=1)[:, None]
    F = ratio * pull.tension_N[:, None] * np.nan_to_num(u)
    return F, np.cross(T, F)


def tibiofemoral_reaction(jr_loads: TimeSeries, pull: ExtensorPull, tuberosity_mm: np.ndarray,
                          ratio: float = PATELLAR_FORCE_RATIO) -> TimeSeries:
    """The knee reaction on the tibia with the extensors' pull exchanged for the patellar tendon.

    ``jr_loads``: OpenSim's reaction of the knee on the tibia, in the tibia (``fx…fz`` N,
    ``mx…mz`` N·m about ``px…pz`` m). Returned in the same layout, at ``pull.time_s``, the
    moment about the tibia origin (``px…pz`` = 0).
    """
    cols = lambda names: np.column_stack([np.interp(pull.time_s, jr_loads.time_s, jr_loads.column(c))  # noqa: E731
                                          for c in names])
    try:
        F, M, p = cols(("fx", "fy", "fz")), cols(("mx", "my", "mz")) * M_TO_MM, cols(("px", "py", "pz")) * M_TO_MM
    except KeyError as exc:
        raise InputError(f"{jr_loads.source}: not a joint reaction table ({exc})") from None
    M_origin = M + np.cross(p, F)
    F_pt, M_pt = patellar_tendon(pull, tuberosity_mm, ratio)
    F_tf = F + pull.force_N - F_pt
    M_tf = (M_origin + pull.moment_Nmm - M_pt) / M_TO_MM
    data = np.column_stack([F_tf, M_tf, np.zeros_like(F_tf), np.linalg.norm(F_tf, axis=1)])
    labels = ("fx", "fy", "fz", "mx", "my", "mz", "px", "py", "pz", "f_resultant")
    return TimeSeries(time_s=pull.time_s, data=data, labels=labels, units={}, source=f"{jr_loads.source} "
                      "(tibiofemoral: extensors exchanged for the patellar tendon)", in_degrees=False)
