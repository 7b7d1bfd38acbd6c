"""Static optimisation against OpenSim's own StaticOptimization, gait10dof18musc walking trial.

The reference is made here, in a private folder: OpenSim's ``AnalyzeTool`` with a
``StaticOptimization`` analysis (defaults: activation exponent 2, model force set, muscle
physiology, IPOPT convergence 1e-4) on the same model, reference IK (6 Hz low-pass, as the ID
setup), external loads and ``gait10dof_Reserve_Actuators.xml`` (residuals FX, FY, MZ on the
pelvis; 1 N·m reserves on every joint).

Measured (opensim 4.6, this machine), worst muscle-force difference in % of that muscle's peak:

* right stance (0.618–1.41 s, 48 frames): 1.34 % (bifemsh_l; next rect_fem_l 1.30 %);
* whole trial (0–2.5 s, 151 frames): 2.22 % (rect_fem_r, one swing frame; bifemsh_r 1.95 %).

The differences are IPOPT stopping early: activations differ by ≤ 0.005, our QP reaches a lower
cost on every frame of the same constraints, and tightening OpenSim's tolerance to 1e-5 brings the
whole-trial worst to 0.33 % (at 10× the run time, IPOPT then fails 28 frames with "Restoration
failed"; at 1e-8 it fails all 151 frames — and ``run()`` still returns true).
F̄ (force at full activation) equals OpenSim's to 5e-7; the reserve and residual actuations agree
to 0.012 N (FX, FY), the leg reserves stay below 0.02 N·m. Timings: ours ≈ 1.2 s for 151 frames
(ID included), OpenSim ≈ 1.4 s; the module ≈ 8 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import Bounds, LinearConstraint, minimize

import opensim  # noqa: F401  (a missing OpenSim must fail CI, not skip it)
from articular.errors import InputError
from articular.musculoskeletal.opensim_session import OpenSimToolError
from articular.musculoskeletal.static_optimization import (
    StaticOptimizationError,
    estimate_muscle_volumes,
    filtered_states,
    frame_terms,
    muscle_cost_weights,
    run_opensim_static_optimization,
    run_static_optimization,
    solve_activation_qp,
    working_model,
)

STANCE_R = (0.6183, 1.41)  # right heel strike to toe off (vertical GRF > 20 N)
#: Worst muscle-force gap in % of its peak: IPOPT's 1e-4 stop gives 1.34 % / 2.22 % measured (on
#: the frames both solved, on both machines tried); the cost check below guards the QP itself.
PEAK_PCT_STANCE, PEAK_PCT_TRIAL = 2.0, 3.0
#: Frames OpenSim must have solved for its reference to count (95 % of 151).
MIN_REFERENCE_FRAMES = 144

pytestmark = [pytest.mark.realdata, pytest.mark.usefixtures("nothing_written")]


@pytest.fixture(scope="module")
def whole_trial(trial: dict, reserves: Path, tmp_path_factory: pytest.TempPathFactory):
    """Ours and OpenSim's unweighted SO over the whole trial."""
    tmp = tmp_path_factory.mktemp("so")
    ours = run_static_optimization(**trial, out_dir=tmp / "ours", reserves=reserves)
    ref = run_opensim_static_optimization(**trial, out_dir=tmp / "opensim", reserves=reserves)
    return ours, ref


def _peak_pct(ours: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return 100 * np.max(np.abs(ours - ref), axis=0) / np.max(np.abs(ref), axis=0)


# --------------------------------------------------------------------------- the QP alone
def test_qp_solver_is_exact_against_slsqp() -> None:
    rng = np.random.default_rng(3)
    m, n = 4, 14
    C = rng.normal(size=(m, n)) * np.r_[np.full(10, 50.0), np.ones(4)]  # 10 "muscles", 4 reserves
    w = np.r_[rng.uniform(0.5, 2.0, 10), np.ones(4)]
    lo, hi = np.r_[np.full(10, 0.01), np.full(4, -np.inf)], np.r_[np.ones(10), np.full(4, np.inf)]
    x_true = np.r_[rng.uniform(0, 1.4, 10), rng.normal(size=4)]  # some beyond the bounds
    d = C @ x_true
    sol = solve_activation_qp(C, d, w, lo, hi)
    assert sol.converged and np.max(np.abs(sol.residual)) < 1e-10 * np.max(np.abs(d)) + 1e-12
    assert np.all(sol.x >= lo - 1e-15) and np.all(sol.x <= hi + 1e-15)
    assert np.any(sol.x[:10] == 1.0) or np.any(sol.x[:10] == 0.01)  # some bound is active
    # KKT: the free variables satisfy 2 w x = Cᵀλ
    free = (sol.x > lo) & (sol.x < hi)
    np.testing.assert_allclose(2 * w[free] * sol.x[free], (C.T @ sol.multipliers)[free], rtol=1e-8, atol=1e-10)
    # KKT sign conditions at the bounds: with g = 2 w x − Cᵀλ, g ≥ 0 at a lower, ≤ 0 at an upper bound
    g = 2 * w * sol.x - C.T @ sol.multipliers
    assert np.all(g[sol.x == lo] >= -1e-8) and np.all(g[sol.x == hi] <= 1e-8)
    # a general-purpose solver finds no lower cost (SLSQP itself stops early on this problem)
    ref = minimize(lambda x: np.sum(w * x * x), np.clip(x_true, 0.01, 1.0), jac=lambda x: 2 * w * x,
                   hess=lambda x: np.diag(2 * w), method="trust-constr",
                   bounds=Bounds(lo, hi), constraints=LinearConstraint(C, d, d),
                   options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000})
    assert np.max(np.abs(C @ ref.x - d)) < 1e-6
    assert np.sum(w * sol.x ** 2) <= np.sum(w * ref.x ** 2) + 1e-7
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-4)


def test_qp_solver_reports_infeasible() -> None:
    C = np.array([[1.0, 2.0], [0.0, 0.0]])
    sol = solve_activation_qp(C, np.array([1.0, 1.0]), np.ones(2), np.zeros(2), np.ones(2))
    assert not sol.converged  # second row: no variable can produce it
    sol = solve_activation_qp(C[:1], np.array([5.0]), np.ones(2), np.zeros(2), np.ones(2))
    assert not sol.converged and np.allclose(sol.x, 1.0)  # beyond the bounds: both saturate


def test_qp_solver_converges_fast_when_many_activations_saturate() -> None:
    """A real frame of Gait2392 (t = 0.65 s; 23 coordinates, 92 muscles + the stock SO setup's
    weak residuals, ±1000 × 1 N) on which many activations change bound at once. Armijo
    backtracking needed 727 Newton iterations (and gave up at 100, so the frame was reported
    infeasible); the exact line search needs 6. Bound: 20."""
    f = np.load(Path(__file__).resolve().parents[1] / "data" / "so_qp_gait2392_frame.npz")
    sol = solve_activation_qp(f["C"], f["d"], f["w"], f["lo"], f["hi"])
    assert sol.converged and sol.iterations <= 20, sol.iterations
    assert np.max(np.abs(sol.residual)) <= 1e-6
    assert np.all(sol.x >= f["lo"]) and np.all(sol.x <= f["hi"])
    # KKT: x is the box-clipped minimiser of the Lagrangian at the multipliers found
    np.testing.assert_allclose(sol.x, np.clip(f["C"].T @ sol.multipliers / (2 * f["w"]), f["lo"], f["hi"]),
                               atol=1e-9)


# --------------------------------------------------------------------------- against OpenSim
def test_so_reproduces_opensim_static_optimization(whole_trial) -> None:
    """Ours against OpenSim's on the frames both solved.

    OpenSim's IPOPT fails a machine-dependent handful of frames ("Restoration failed"; none on
    one machine, 0.75 s and 1.87 s on another) and still writes a row for them. What this test
    checks is our QP, so it compares on the frames OpenSim solved and asserts how many those are:
    at least 95 % (144 of 151) — more failures mean OpenSim's reference itself is unfit.
    """
    ours, ref = whole_trial
    assert ours.success.all()  # our exact QP must solve every frame on any machine
    assert ours.forces.n_frames == ref.forces.n_frames == 151
    both = ours.success & ref.success
    assert both.sum() >= MIN_REFERENCE_FRAMES, f"OpenSim failed at {ref.failed_times_s}"
    np.testing.assert_allclose(ours.time_s, ref.time_s, atol=1e-12)
    assert ours.max_residual < 1e-8  # measured 1.1e-10 N·m
    assert ours.muscle_names == ref.muscle_names and len(ours.muscle_names) == 18
    assert ours.actuator_names == ref.actuator_names  # FX, FY, MZ and the 7 reserves
    F, F_ref = ours.muscle_forces.data[both], ref.muscle_forces.data[both]
    whole = _peak_pct(F, F_ref)
    t = ours.time_s[both]
    stance = (t >= STANCE_R[0]) & (t <= STANCE_R[1])
    in_stance = _peak_pct(F[stance], F_ref[stance])
    assert in_stance.max() < PEAK_PCT_STANCE, dict(zip(ours.muscle_names, in_stance.round(2)))  # 1.34 %
    assert whole.max() < PEAK_PCT_TRIAL, dict(zip(ours.muscle_names, whole.round(2)))  # 2.22 %
    # activations: IPOPT stops at its 1e-4 convergence; measured ≤ 0.005 apart
    a_ref = ref.controls.select(list(ref.muscle_names)).data[both]
    assert np.max(np.abs(ours.activations.data[both] - a_ref)) < 0.01
    # Cost Σ x² (exponent 2): IPOPT stopping early only raises OpenSim's; ours exceeds it only by
    # the τ mismatch of the two formulations (ID vs OpenSim's spline accelerations, ≤ 0.012 N on
    # pelvis residual controls of order 100: 2·100·0.012 / ~1000 ≈ 2.4e-3 relative at most;
    # measured ≤ 3e-4)
    x_ref = ref.controls.select(list(ours.muscle_names) + list(ours.actuator_names)).data[both]
    cost_ref = np.sum(x_ref ** 2, axis=1)
    assert np.all(ours.cost[both] <= cost_ref * (1 + 2.5e-3)), np.max(ours.cost[both] / cost_ref - 1)
    # reserves on the muscle-driven joints stay small; lumbar (no muscle) and the pelvis residuals
    # carry what ID asks; all agree with OpenSim
    leg = [n for n in ours.actuator_names if n.endswith("_reserve") and not n.startswith("lumbar")]
    assert np.max(np.abs(ours.reserve_forces.select(leg).data)) < 0.1  # measured 0.019 N·m
    diff = np.abs(ours.reserve_forces.data[both] - ref.forces.select(list(ref.actuator_names)).data[both]).max(axis=0)
    assert diff.max() < 0.05, dict(zip(ours.actuator_names, diff))  # measured 0.012 N (FX, FY)
    assert ours.forces.unit("soleus_r") == "N" and ours.forces.unit("MZ") == "N·m" and ours.forces.unit("FX") == "N"


def test_max_active_force_mirrors_opensim(whole_trial, reserves: Path, trial: dict) -> None:
    """F̄ = OpenSim's force / activation; the rigid-tendon model differs by the pennation term."""
    ours, ref = whole_trial
    a = ref.controls.select(list(ref.muscle_names)).data
    ratio = ref.muscle_forces.data / a
    # OpenSim writes 8 digits: small activations give a loose ratio; frames IPOPT failed are left out
    active = (a > 0.02) & ref.success[:, None]
    rel = np.abs(ours.terms.max_active_force_N - ratio)[active] / ratio[active]
    assert rel.max() < 1e-5  # measured 5e-7
    # the same frames with geometric pennation: equal for unpennated muscles, lower for soleus (25°)
    model = working_model(trial["model_path"], reserves)
    times = ours.time_s[60:63]
    q, u = filtered_states(model, ours.inputs.coordinates_file, True, 6.0, times)
    rigid = frame_terms(model, times, q, u, force_model="rigid_tendon", include_passive=True)
    names = list(ours.muscle_names)
    opensim_fbar = ours.terms.max_active_force_N[60:63]
    for m in ("hamstrings_r", "glut_max_r"):
        np.testing.assert_allclose(rigid.max_active_force_N[:, names.index(m)], opensim_fbar[:, names.index(m)],
                                   rtol=1e-9)
    sol = names.index("soleus_r")
    assert np.all(rigid.max_active_force_N[:, sol] < 0.95 * opensim_fbar[:, sol])
    assert np.all(rigid.passive_force_N >= 0) and np.allclose(ours.terms.passive_force_N, 0)
    np.testing.assert_allclose(rigid.moment_arms, ours.terms.moment_arms[60:63], atol=1e-12)


# --------------------------------------------------------------------------- cost variants
def test_volume_weighted_cost(trial: dict, reserves: Path, tmp_path: Path) -> None:
    tr = (0.9, 1.05)  # mid right stance, 10 frames
    plain = run_static_optimization(**trial, out_dir=tmp_path / "a", reserves=reserves, time_range=tr)
    vol = run_static_optimization(**trial, out_dir=tmp_path / "b", reserves=reserves, time_range=tr,
                                  volumes="estimate")
    model = working_model(trial["model_path"])
    v = estimate_muscle_volumes(model)
    assert v["soleus_r"] == pytest.approx(5137 * 0.050288844245806 / 0.6e6)  # F_max·L_opt / σ (m³)
    cm3 = {k: x * 1e6 for k, x in v.items()}
    vol_cm3 = run_static_optimization(**trial, out_dir=tmp_path / "c", reserves=reserves, time_range=tr,
                                      volumes=cm3)
    np.testing.assert_allclose(vol_cm3.forces.data, vol.forces.data, rtol=1e-9, atol=1e-9)  # unit-free
    assert vol.max_residual < 1e-8 and plain.max_residual < 1e-8
    # a heavier weight on soleus_r moves plantar-flexion load onto gastroc_r
    heavy = run_static_optimization(**trial, out_dir=tmp_path / "d", reserves=reserves, time_range=tr,
                                    weights={m: (10.0 if m == "soleus_r" else 1.0) for m in plain.muscle_names})
    assert heavy.muscle_forces.column("soleus_r").mean() < 0.8 * plain.muscle_forces.column("soleus_r").mean()
    assert heavy.muscle_forces.column("gastroc_r").mean() > plain.muscle_forces.column("gastroc_r").mean()
    assert not np.allclose(vol.forces.data, plain.forces.data)
    w = muscle_cost_weights(plain.muscle_names, None, v)
    assert w.mean() == pytest.approx(1.0) and w.argmax() == list(plain.muscle_names).index("vasti_r")


# --------------------------------------------------------------------------- failures
def test_failed_frames_are_reported(trial: dict, tmp_path: Path) -> None:
    tr = (1.0, 1.05)
    # no actuator on the pelvis or the lumbar joint: every frame is infeasible
    with pytest.raises(StaticOptimizationError, match=r"4 of 4 frame.*fall short on .*(pelvis|lumbar).*pelvis_tilt.*lumbar_extension") as exc:
        run_static_optimization(**trial, out_dir=tmp_path / "a", time_range=tr, allow_failed_frames=True)
    assert len(exc.value.failed_times_s) == 4
    # OpenSim: run() returns true with every frame failed; caught from its log
    with pytest.raises(OpenSimToolError, match=r"failed at 4 of 4 frame"):
        run_opensim_static_optimization(**trial, out_dir=tmp_path / "b", time_range=tr)
    # residual actuators only, muscles capped at 30 %: some frames fail
    pelvis = {c: 100.0 for c in ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "lumbar_extension")}
    weak = {"reserves": pelvis, "activation_bounds": (0.0, 0.3), "time_range": (0.9, 1.3)}
    with pytest.raises(StaticOptimizationError, match=r"too weak"):
        run_static_optimization(**trial, out_dir=tmp_path / "c", **weak)
    part = run_static_optimization(**trial, out_dir=tmp_path / "d", **weak, allow_failed_frames=True)
    assert 0 < len(part.failed_times_s) < part.forces.n_frames
    solved = part.activations.data[part.success]
    assert solved.max() <= 0.3 + 1e-12 and solved.min() >= 0.0
    assert np.isnan(part.forces.data[~part.success]).all()  # failed frames never pass for results
    assert part.max_residual < 1e-6  # over the frames that solved


def test_bad_inputs(trial: dict, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a coordinate"):
        run_static_optimization(**trial, out_dir=tmp_path, reserves={"knee_flexion": 1.0})
    with pytest.raises(InputError, match="force_model"):
        run_static_optimization(**trial, out_dir=tmp_path, force_model="hill")
    with pytest.raises(InputError, match="activation_bounds"):
        run_static_optimization(**trial, out_dir=tmp_path, activation_bounds=(0.5, 0.2))
    with pytest.raises(InputError, match="missing"):
        muscle_cost_weights(("a", "b"), {"a": 1.0}, None)
    with pytest.raises(InputError, match="no such reserve"):
        run_static_optimization(**trial, out_dir=tmp_path, reserves=tmp_path / "none.xml")


def _with_muscle_class(trial: dict, tmp_path: Path, cls: str) -> Path:
    """The trial's model with every muscle converted to ``cls``: DeGrooteFregly2016Muscle by
    OpenSim's own converter; RigidTendonMuscle by renaming the XML element and keeping the
    properties the two classes share (its force curves are the class defaults)."""
    import xml.etree.ElementTree as ET

    import opensim as osim

    path = tmp_path / f"{cls}.osim"
    if cls == "DeGrooteFregly2016Muscle":
        model = osim.Model(str(trial["model_path"]))
        osim.DeGrooteFregly2016Muscle.replaceMuscles(model)
        model.finalizeConnections()
        model.printToXML(str(path))
        del model
        return path
    shared = {"appliesForce", "isDisabled", "min_control", "max_control", "GeometryPath", "optimal_force",
              "max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle_at_optimal",
              "max_contraction_velocity"}
    tree = ET.parse(trial["model_path"])
    for el in tree.getroot().iter("Millard2012EquilibriumMuscle"):
        el.tag = cls
        for child in [c for c in el if c.tag not in shared]:
            el.remove(child)
    tree.write(path)
    return path


@pytest.mark.parametrize("cls", ["DeGrooteFregly2016Muscle", "RigidTendonMuscle"])
def test_other_muscle_classes(trial: dict, reserves: Path, tmp_path: Path, cls: str) -> None:
    """The trial's muscles converted to another class OpenSim ships: our SO against OpenSim's
    over 0.8–1.0 s. Activations within 0.01 (IPOPT's 1e-4 convergence leaves them loose by
    ≤ 0.005; measured 0.0039 for DeGroote), forces within 1 % of each F_max (measured 0.44 %)."""
    path = _with_muscle_class(trial, tmp_path, cls)
    case = {**trial, "model_path": path}
    ours = run_static_optimization(**case, out_dir=tmp_path / "so", reserves=reserves, time_range=(0.8, 1.0))
    ref = run_opensim_static_optimization(**case, out_dir=tmp_path / "osim", reserves=reserves, time_range=(0.8, 1.0))
    work = working_model(path)
    muscles = work.getMuscles()
    assert {muscles.get(i).getConcreteClassName() for i in range(muscles.getSize())} == {cls}
    assert ours.success.all()
    both = ref.success  # OpenSim's IPOPT may fail a machine-dependent frame: compare the others
    assert both.sum() >= 0.9 * both.size, ref.failed_times_s
    names = list(ours.muscle_names)
    a, a_ref = ours.controls.select(names).data[both], ref.controls.select(names).data[both]
    assert np.max(np.abs(a - a_ref)) < 0.01
    f_max = np.array([muscles.get(n).getMaxIsometricForce() for n in names])
    dF = np.abs(ours.forces.select(names).data[both] - ref.forces.select(names).data[both]).max(axis=0)
    assert np.max(dF / f_max) < 0.01, dict(zip(names, (dF / f_max).round(4)))


def test_a_range_holding_one_frame(trial: dict, reserves: Path, tmp_path: Path) -> None:
    """0.995–1.005 s holds the one frame at 1.0 s (60 Hz): it is solved (inverse dynamics was
    asked for the range t0 = t1 and refused it), with the forces of the same frame solved in a
    longer range (the states come from the whole trial's filter: equal to the QP tolerance)."""
    one = run_static_optimization(**trial, out_dir=tmp_path / "one", reserves=reserves, time_range=(0.995, 1.005))
    many = run_static_optimization(**trial, out_dir=tmp_path / "many", reserves=reserves, time_range=(0.95, 1.05))
    assert one.forces.n_frames == 1 and one.success.all()
    k = int(np.argmin(np.abs(many.time_s - one.time_s[0])))
    assert abs(many.time_s[k] - one.time_s[0]) < 1e-9
    np.testing.assert_allclose(one.forces.data[0], many.forces.data[k], rtol=1e-6, atol=1e-6)
