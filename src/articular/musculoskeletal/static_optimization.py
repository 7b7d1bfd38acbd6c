"""Static optimisation of muscle activations (SPEC §4), and OpenSim's own for reference.

Per frame k the activations ``a`` (muscles) and normalised controls ``r`` (reserve and other
non-muscle actuators) solve the convex quadratic programme

    min  J = Σᵢ Wᵢ·V̂ᵢ·aᵢ² + Σⱼ rⱼ²
    s.t. Σᵢ (aᵢ·F̄ᵢ + Pᵢ)·Rᵢq + Σⱼ rⱼ·Fⱼ·Gⱼq = τq   for every coordinate q,
         loᵢ ≤ aᵢ ≤ hiᵢ,   min_controlⱼ ≤ rⱼ ≤ max_controlⱼ

with ``τ`` the generalised forces of inverse dynamics (OpenSim's ``InverseDynamicsTool`` with
every actuator excluded, the same external loads and 6 Hz low-pass; OpenSim's SO enforces the
equivalent M·(q̈_target − q̈) = 0 with q̈ from splines of the speeds — the τ it implies differ from
ID's by ≤ 0.012 N / 0.003 N·m on the gait trial), ``Rᵢq`` the moment arms
(``Muscle.computeMomentArm``), ``Fⱼ`` the optimal force of actuator ``j`` and ``Gⱼq`` its
generalised force per unit actuation. Wᵢ = V̂ᵢ = 1 (the default) is OpenSim's
``StaticOptimization`` with ``activation_exponent = 2``: its cost Σ xⱼ² runs over every actuator,
reserves included, with force = xⱼ·Fⱼ.

What OpenSim's SO does (read from its source, reproduced here to 5e-7 of F̄):

* the muscle force is ``a·F̄`` with ``F̄ = calcInextensibleTendonActiveFiberForce(s, 1)``:
  rigid tendon, fibre length from the path length, fibre velocity from the path lengthening
  speed, ``F̄ = F_max·f_L(l̃)·f_V(ṽ)·cos α``. For ``Millard2012EquilibriumMuscle`` OpenSim 4.6
  evaluates the pennation angle at the *normalised* fibre length taken as metres, so its
  cos α is ≈ 1 (F̄ ≈ 9 % above the geometric value for soleus, 25°, during walking; up to
  19 % of F_max in extreme poses);
  ``force_model="opensim"`` (default) mirrors that, ``"rigid_tendon"`` uses the muscle's own
  rigid-tendon multipliers (``getActiveForceLengthMultiplier`` · ``getForceVelocityMultiplier``
  · ``getCosPennationAngle``, geometric pennation);
* passive fibre force is **not** in OpenSim's SO (the actuation is overridden by a·F̄);
  ``include_passive=True`` adds the rigid-tendon passive elastic force
  ``F_max·f_PE(l̃)·cos α`` (damping left out);
* the muscle states (q, u) come from ``AnalyzeTool.setStatesFromMotion``: the coordinates padded,
  IIR low-passed and fitted with quintic GCV splines, speeds from their derivative
  (:func:`filtered_states` uses that very call);
* activation bounds are each actuator's ``min_control`` / ``max_control`` (0.01–1 for the
  Millard muscles of gait10dof18musc, −∞…∞ for the reserves);
* OpenSim solves with IPOPT (convergence 1e-4, 100 iterations): its optimum is loose by up to
  0.005 in activation; ``run()`` returns true even when every frame failed
  (``Restoration failed`` with a tighter tolerance) — :func:`run_opensim_static_optimization`
  reads the log and raises.

Constraints: the equality holds for the *independent* coordinates only (OpenSim's SO likewise
sets acceleration targets for unconstrained coordinates). A locked coordinate's load is carried
by its lock; a coordinate driven by a ``CoordinateCouplerConstraint`` (Rajagopal 2015's patella,
``knee_angle_r_beta = f(knee_angle_r)``) passes its ID generalised force, and its actuators'
generalised forces, to its independent coordinate through ∂q_dep/∂q_indep (``Sᵀτ``); muscle
moment arms need no projection (OpenSim differentiates along the constraint). Other constraint
classes are refused. Moment arms are evaluated only about the coordinates a muscle's path spans
(exactly zero elsewhere).

Solver: the QP has a diagonal positive Hessian, linear equalities and box bounds, so it is
solved exactly through its dual — ``x(λ) = clip(Cᵀλ / 2w, lo, hi)``, concave piecewise-quadratic
dual maximised by a semismooth Newton method with backtracking (a few 10×10 solves per frame,
warm-started from the previous frame). It is faster and tighter than SLSQP/IPOPT (KKT to 1e-10)
and reports infeasible frames (the constraint residual stays above ``residual_tol``).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from articular.errors import ArticularError, InputError
from articular.io.motion import TimeSeries
from articular.musculoskeletal.opensim_id import (
    DEFAULT_LOWPASS_HZ,
    run_inverse_dynamics,
)
from articular.musculoskeletal.opensim_session import (
    is_rotational,
    OpenSimToolError,
    prepare_out_dir,
)
from articular.musculoskeletal.opensim_static_optimization import (
    OpenSimStaticOptimization,
    run_analyze_tool,
    run_opensim_static_optimization,
)
from articular.musculoskeletal.so_inputs import (
    SPECIFIC_TENSION_PA,
    FrameTerms,
    PreparedInputs,
    ReserveSpec,
    _actuator_unit,
    _bounds,
    _frames,
    _scalar,
    _trial_name,
    estimate_muscle_volumes,
    filtered_states,
    frame_terms,
    muscle_cost_weights,
    prepare_inputs,
    read_coordinates,
    working_model,
)
from articular.musculoskeletal.so_qp import RESIDUAL_TOL, QPSolution, solve_activation_qp
from articular.units import STANDARD_GRAVITY_MS2


#: Standard gravity (m/s²) for body weights.
STANDARD_GRAVITY = STANDARD_GRAVITY_MS2  # m/s²

_LOGGER = logging.getLogger("articular.static_optimization")


class StaticOptimizationError(ArticularError, RuntimeError):
    """Frames whose static optimisation failed (infeasible or unconverged).

    Attributes
    ----------
    failed_times_s : tuple of float
        Times (s) of the failed frames.
    """

    def __init__(self, message: str, *, failed_times_s: Sequence[float] = ()):
        super().__init__(message)
        self.failed_times_s = tuple(float(t) for t in failed_times_s)


@dataclass(frozen=True, eq=False)
class StaticOptimizationResult:
    """Muscle activations and forces, reserve actuations and per-frame residuals.

    Attributes
    ----------
    controls : TimeSeries
        Every actuator's control (OpenSim's ``_activation.sto`` layout): muscle activations
        (–) and reserve controls (force / optimal force).
    forces : TimeSeries
        Every actuator's force (OpenSim's ``_force.sto`` actuator columns): muscles (N),
        reserves (N or N·m) — the input of :func:`~articular.musculoskeletal.joint_reaction.run_joint_reaction`.
    residuals : TimeSeries
        ``<coordinate>_residual`` = Σ actuator generalised forces − τ (N·m or N), for every
        coordinate the SO equality holds (the independent ones: not locked, not coupled).
    generalized_forces : TimeSeries
        τ from inverse dynamics (N·m or N).
    cost : (n,) float
        J at each frame.
    success : (n,) bool
        Frames whose QP converged; the others hold NaN controls, forces and cost (their
        residuals are kept for diagnosis).
    muscle_names, actuator_names : tuple of str
        Muscles, and the other (reserve) actuators.
    model_path : Path
    reserves : str, Path, dict or None
        The reserve specification used (for the joint-reaction run).
    inputs : PreparedInputs
        The private coordinates/loads/reserves files.
    lowpass_hz : float or None
    """

    controls: TimeSeries
    forces: TimeSeries
    residuals: TimeSeries
    generalized_forces: TimeSeries
    cost: np.ndarray
    success: np.ndarray
    muscle_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    model_path: Path
    reserves: ReserveSpec
    inputs: PreparedInputs
    lowpass_hz: float | None
    terms: FrameTerms | None = field(default=None, repr=False)

    @property
    def time_s(self) -> np.ndarray:
        """Frame times (s)."""
        return self.forces.time_s

    @property
    def activations(self) -> TimeSeries:
        """Muscle activations (–)."""
        return self.controls.select(list(self.muscle_names))

    @property
    def muscle_forces(self) -> TimeSeries:
        """Muscle forces (N)."""
        return self.forces.select(list(self.muscle_names))

    @property
    def reserve_forces(self) -> TimeSeries:
        """Reserve actuations (N or N·m)."""
        return self.forces.select(list(self.actuator_names))

    @property
    def failed_times_s(self) -> tuple[float, ...]:
        """Times (s) of the frames that did not solve."""
        return tuple(float(t) for t in self.time_s[~self.success])

    @property
    def max_residual(self) -> float:
        """Largest |residual| over the solved frames (N·m or N)."""
        ok = self.residuals.data[self.success]
        return float(np.max(np.abs(ok), initial=0.0))


def run_static_optimization(
    model_path: str | Path,
    coordinates: TimeSeries | str | Path,
    grf_mot_path: str | Path | None,
    grf_xml_path: str | Path,
    *,
    out_dir: str | Path,
    reserves: ReserveSpec = None,
    weights: Mapping[str, float] | None = None,
    volumes: Mapping[str, float] | Literal["estimate"] | None = None,
    activation_bounds: tuple[float, float] | None = None,
    lowpass_hz: float | None = DEFAULT_LOWPASS_HZ,
    time_range: Sequence[float] | None = None,
    force_model: Literal["opensim", "rigid_tendon"] = "opensim",
    include_passive: bool = False,
    residual_tol: float = RESIDUAL_TOL,
    allow_failed_frames: bool = False,
    id_exclude_forces: Sequence[str] = (),
) -> StaticOptimizationResult:
    """Muscle forces that reproduce inverse dynamics at minimal Σ Wᵢ·V̂ᵢ·aᵢ² (+ reserves).

    Parameters
    ----------
    model_path : str or Path
        The ``.osim`` model.
    coordinates : TimeSeries, str or Path
        IK result (``in_degrees`` known), uniform time.
    grf_mot_path : str, Path or None
        Ground reactions ``.mot`` (``None``: the XML's ``<datafile>``).
    grf_xml_path : str or Path
        ExternalLoads XML.
    out_dir : str or Path
        Private folder (created) for inverse dynamics and the tool inputs.
    reserves : str, Path, dict or None
        Reserve/residual actuators: an OpenSim ForceSet XML (e.g.
        ``gait10dof_Reserve_Actuators.xml``), or ``{coordinate: optimal force}`` for
        ``CoordinateActuator`` s named ``<coordinate>_reserve``; ``None``: none (the model's
        own non-muscle actuators are always used).
    weights : dict or None
        Wᵢ per muscle (default 1).
    volumes : dict, "estimate" or None
        Vᵢ per muscle (any unit; normalised by their mean), ``"estimate"`` for
        :func:`estimate_muscle_volumes`, ``None`` for Vᵢ = 1 (OpenSim's unweighted cost).
    activation_bounds : (lo, hi) or None
        Muscle activation bounds; ``None``: each muscle's ``min_control``/``max_control``
        (what OpenSim uses).
    lowpass_hz : float or None
        Low-pass cut-off (Hz) of the coordinates, for ID and the muscle states alike.
    time_range : (t0, t1) or None
        Frames to solve (s); default every frame inside the GRF span.
    force_model : {"opensim", "rigid_tendon"}
        F̄ from ``calcInextensibleTendonActiveFiberForce`` (OpenSim SO), or from the muscle's
        rigid-tendon multipliers with geometric pennation.
    include_passive : bool
        Add the passive elastic fibre force along the tendon (OpenSim SO does not).
    id_exclude_forces : sequence of str
        Forces or groups the inverse dynamics leaves out besides the actuators (which it always
        leaves out, as OpenSim's SO does), e.g. an ID setup's ``<forces_to_exclude>``.
    residual_tol : float
        Largest accepted |Σ generalised force − τ| (N·m or N) of a frame.
    allow_failed_frames : bool
        Return failed frames (flagged in ``success``) instead of raising; a result where every
        frame failed always raises.

    Returns
    -------
    StaticOptimizationResult

    Raises
    ------
    InputError
        Bad files, reserves, weights or bounds.
    OpenSimToolError
        Inverse dynamics failed.
    StaticOptimizationError
        Frames that cannot be solved (infeasible within the bounds: add reserves), unless
        ``allow_failed_frames``; always when every frame failed.
    """
    if force_model not in ("opensim", "rigid_tendon"):
        raise InputError(f"force_model must be 'opensim' or 'rigid_tendon', got {force_model!r}")
    if activation_bounds is not None:
        lo, hi = (float(x) for x in activation_bounds)
        if not (0.0 <= lo <= hi <= 1.0):
            raise InputError(f"activation_bounds must satisfy 0 ≤ lo ≤ hi ≤ 1, got {activation_bounds!r}")
        activation_bounds = (lo, hi)
    out = prepare_out_dir(out_dir)
    model = working_model(model_path, reserves)
    trial = _trial_name(coordinates)
    inputs = prepare_inputs(model, coordinates, grf_mot_path, grf_xml_path, reserves, out, f"{trial}_so")
    times = _frames(inputs, time_range)
    tau = run_inverse_dynamics(model_path, inputs.coordinates, inputs.grf_file, grf_xml_path,
                               out_dir=out / "inverse_dynamics", lowpass_hz=lowpass_hz,
                               time_range=_id_range(times), exclude_forces=("Actuators", *id_exclude_forces))
    if tau.n_frames != times.size or np.max(np.abs(tau.time_s - times)) > 1e-9:
        raise OpenSimToolError(f"inverse dynamics returned {tau.n_frames} frames, {times.size} were asked for")
    q, u = filtered_states(model, inputs.coordinates_file, bool(inputs.coordinates.in_degrees), lowpass_hz, times)
    terms = frame_terms(model, times, q, u, force_model=force_model, include_passive=include_passive)

    muscles = model.getMuscles()
    muscle_names = tuple(muscles.get(i).getName() for i in range(muscles.getSize()))
    acts = model.getActuators()
    actuator_names = tuple(acts.get(i).getName() for i in range(acts.getSize())
                           if acts.get(i).getName() not in set(muscle_names))
    if isinstance(volumes, str):
        if volumes != "estimate":
            raise InputError(f"volumes must be a dict, 'estimate' or None, got {volumes!r}")
        volumes = estimate_muscle_volumes(model)
    w_m = muscle_cost_weights(muscle_names, weights, volumes)
    names = muscle_names + actuator_names
    lo, hi = _bounds(model, names, set(muscle_names), activation_bounds)
    w = np.concatenate([w_m, np.ones(len(actuator_names))])
    coords = model.getCoordinateSet()
    coord_names = [coords.get(i).getName() for i in range(coords.getSize())]
    tau_cols = [f"{c}_{'moment' if is_rotational(coords.get(i)) else 'force'}"
                for i, c in enumerate(coord_names)]
    # rows of the SO equality: the independent coordinates (not locked, not coupled), as in
    # OpenSim's SO, which sets acceleration targets for unconstrained coordinates only
    solved = list(terms.independent)
    tau_all = tau.select(tau_cols).data
    S = terms.coupling  # (nf, n_coords, n_solved): dependent generalised forces carried over
    coord_names = [coord_names[i] for i in solved]
    tau_cols = [tau_cols[i] for i in solved]
    tau_data = np.einsum("kcs,kc->ks", S, tau_all)

    nf, nm = len(times), len(muscle_names)
    X = np.zeros((nf, len(names)))
    res = np.zeros((nf, len(coord_names)))
    cost, ok = np.zeros(nf), np.zeros(nf, dtype=bool)
    lam = None
    first_failed = None  # (C, d) of the first failed frame, for the diagnosis
    for k in range(nf):
        C = np.hstack([(terms.max_active_force_N[k][:, None] * terms.moment_arms[k][:, solved]).T,
                       (terms.actuator_gen_forces[k] @ S[k]).T])
        d = tau_data[k] - terms.passive_force_N[k] @ terms.moment_arms[k][:, solved]
        sol = solve_activation_qp(C, d, w, lo, hi, tol=residual_tol, multipliers0=lam)
        if not sol.converged and lam is not None:  # a poor warm start: retry cold
            sol = solve_activation_qp(C, d, w, lo, hi, tol=residual_tol)
        if not sol.converged and first_failed is None:
            first_failed = (C, d)
        X[k], res[k], ok[k] = sol.x, sol.residual, sol.converged
        cost[k] = float(np.sum(w * sol.x ** 2))
        lam = sol.multipliers if sol.converged else None

    X[~ok], cost[~ok] = np.nan, np.nan  # never hand out the forces of a failed frame
    optimal = np.array([_scalar(acts.get(n)).getOptimalForce() for n in actuator_names])
    forces = np.hstack([X[:, :nm] * terms.max_active_force_N + terms.passive_force_N, X[:, nm:] * optimal])
    units = {n: "N" for n in muscle_names}
    units.update({n: _actuator_unit(model, n) for n in actuator_names})
    src = f"static optimisation of {inputs.coordinates.source or trial}"
    result = StaticOptimizationResult(
        controls=TimeSeries(times, X, names, units=dict.fromkeys(names, "-"), source=src, in_degrees=False),
        forces=TimeSeries(times, forces, names, units=units, source=src, in_degrees=False),
        residuals=TimeSeries(times, res, tuple(f"{c}_residual" for c in coord_names),
                             units={f"{c}_residual": ("N" if col.endswith("_force") else "N·m")
                                    for c, col in zip(coord_names, tau_cols)}, source=src, in_degrees=False),
        generalized_forces=tau, cost=cost, success=ok, muscle_names=muscle_names,
        actuator_names=actuator_names, model_path=Path(model_path).expanduser().resolve(), reserves=reserves,
        inputs=inputs, lowpass_hz=lowpass_hz, terms=terms)
    failed = result.failed_times_s
    if failed:
        reach = (np.abs(terms.moment_arms[:, :, solved]).sum(axis=(0, 1))
                 + np.abs(np.einsum("kac,kcs->kas", terms.actuator_gen_forces, S)).sum(axis=(0, 1)))
        idle = [c for c, v in zip(coord_names, reach) if v < 1e-9]
        hint = (f"no muscle or actuator drives coordinate(s) {idle}: add reserve/residual actuators there "
                f"(reserves=...)" if idle else "the muscles are too weak: add reserve actuators (reserves=...) "
                "or widen activation_bounds")
        short = _shortfall(*first_failed, lo, hi, coord_names, tau_cols)
        msg = (f"{src}: {len(failed)} of {nf} frame(s) could not reproduce the generalised forces "
               f"within {residual_tol:g} (first at t = {failed[0]:.6g} s, where {short}); {hint}")
        if len(failed) == nf or not allow_failed_frames:
            raise StaticOptimizationError(msg, failed_times_s=failed)
        _LOGGER.warning(msg)
    return result


def _id_range(times: np.ndarray) -> tuple[float, float]:
    """The inverse-dynamics time range of the SO frames; a single frame gets ±1 µs around it
    (a range needs t0 < t1; ID then solves that one frame)."""
    if times.size > 1:
        return float(times[0]), float(times[-1])
    return float(times[0]) - 1e-6, float(times[0]) + 1e-6


def _shortfall(C: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               coord_names: Sequence[str], tau_cols: Sequence[str]) -> str:
    """What the actuators cannot produce at one frame, even at their bounds.

    Bounded least squares min ‖C·x − d‖ with lo ≤ x ≤ hi: the residual left is the part of the
    generalised forces no admissible actuation reaches (the QP's own residual at failure is not
    informative: an infeasible QP has no optimum). Names the worst coordinates.
    """
    from scipy.optimize import lsq_linear

    fit = lsq_linear(C, d, bounds=(np.where(np.isfinite(lo), lo, -np.inf), np.where(np.isfinite(hi), hi, np.inf)))
    gap = C @ fit.x - d
    order = np.argsort(-np.abs(gap))[:3]
    parts = [f"{coord_names[i]} {abs(gap[i]):.3g} {'N' if tau_cols[i].endswith('_force') else 'N·m'} of "
             f"{abs(d[i]):.3g}" for i in order if abs(gap[i]) > 1e-6 * max(1.0, abs(d[i]))]
    if not parts:
        return "the actuators can reach every generalised force: the QP stopped short, report it as a bug"
    return "the actuators at their bounds fall short on " + ", ".join(parts)


__all__ = ["FrameTerms", "OpenSimStaticOptimization", "PreparedInputs", "QPSolution", "RESIDUAL_TOL", "ReserveSpec", "SPECIFIC_TENSION_PA", "STANDARD_GRAVITY", "StaticOptimizationError", "StaticOptimizationResult", "estimate_muscle_volumes", "filtered_states", "frame_terms", "muscle_cost_weights", "prepare_inputs", "read_coordinates", "run_analyze_tool", "run_opensim_static_optimization", "run_static_optimization", "solve_activation_qp", "working_model"]
