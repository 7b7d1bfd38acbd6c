"""Joint reaction forces from static-optimisation muscle forces, against OpenSim's JointReaction.

Reference, made here in a private folder: OpenSim's own ``StaticOptimization`` over the right
stance (0.618–1.41 s), then a plain ``AnalyzeTool`` + ``JointReaction`` fed that analysis' own
``_force.sto`` (hip_r on femur_r, knee_r on tibia_r, each in its child body's frame).

Measured (opensim 4.6, this machine): resultant peaks with our SO forces vs OpenSim's —
hip_r 2156.17 vs 2156.25 N (3.03 BW, −0.004 %), knee_r 3447.11 vs 3447.16 N (4.84 BW,
−0.001 %), both at the same frame (1.267 s and 1.200 s); whole-stance force components within
0.22 % of the peak. ``run_joint_reaction`` fed OpenSim's forces reproduces the plain OpenSim run
to 1.3e-4 N (8-digit files). With zero muscle force (reserves alone reproduce ID) the knee
reaction equals Newton's law on the shank–foot (Σ m·(a − g) − GRF) within 1.4 N (0.2 % BW).
BW = 72.6 kg × 9.80665 = 711.96 N. The module takes ≈ 8 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from articular.errors import InputError
from articular.io.motion import read_mot
from articular.musculoskeletal.joint_reaction import body_weight_N, run_joint_reaction
from articular.musculoskeletal.static_optimization import (
    filtered_states,
    run_opensim_static_optimization,
    run_static_optimization,
    working_model,
)

STANCE_R = (0.6183, 1.41)
JOINTS = ("hip_r", "knee_r")

pytestmark = [pytest.mark.realdata, pytest.mark.usefixtures("nothing_written")]


@pytest.fixture(scope="module")
def stance(trial: dict, reserves: Path, tmp_path_factory: pytest.TempPathFactory, plain_opensim_jr):
    tmp = tmp_path_factory.mktemp("jr")
    ours = run_static_optimization(**trial, out_dir=tmp / "so", reserves=reserves, time_range=STANCE_R)
    ref = run_opensim_static_optimization(**trial, out_dir=tmp / "osim_so", reserves=reserves, time_range=STANCE_R)
    (tmp / "plain").mkdir()
    plain = plain_opensim_jr(ref, trial["model_path"], reserves, tmp / "plain", JOINTS)
    jr_ours = run_joint_reaction(trial["model_path"], trial["coordinates"], ours, trial["grf_mot_path"],
                                 trial["grf_xml_path"], out_dir=tmp / "jr_ours", joints=JOINTS)
    jr_ref = run_joint_reaction(trial["model_path"], trial["coordinates"], ref, trial["grf_mot_path"],
                                trial["grf_xml_path"], out_dir=tmp / "jr_ref", joints=JOINTS)
    return ours, ref, plain, jr_ours, jr_ref


def test_jrf_from_our_forces_matches_opensim(stance) -> None:
    ours, ref, plain, jr_ours, _ = stance
    for joint, body in (("hip_r", "femur_r"), ("knee_r", "tibia_r")):
        mine = jr_ours[joint]
        assert (mine.on_body, mine.in_frame) == (body, body)
        cols = [f"{joint}_on_{body}_in_{body}_{c}" for c in ("fx", "fy", "fz")]
        F_ref = np.column_stack([plain.column(c) for c in cols])
        peak_ref = np.linalg.norm(F_ref, axis=1).max()
        assert mine.peak_N == pytest.approx(peak_ref, rel=0.01), joint  # measured −0.004 % / −0.001 %
        t_ref = plain.time_s[np.argmax(np.linalg.norm(F_ref, axis=1))]
        assert abs(mine.peak_time_s - t_ref) < 1e-6
        series = np.max(np.abs(mine.loads.select(["fx", "fy", "fz"]).data - F_ref)) / peak_ref
        assert series < 0.01, (joint, series)  # measured 0.17 % / 0.22 %
    assert 2.5 < jr_ours["hip_r"].peak_BW < 3.5 and 4.0 < jr_ours["knee_r"].peak_BW < 5.5


def test_wrapper_reproduces_plain_opensim(stance) -> None:
    """Our run on OpenSim's forces (rewritten by us) = OpenSim's run on its own file."""
    _, ref, plain, _, jr_ref = stance
    for joint, body in (("hip_r", "femur_r"), ("knee_r", "tibia_r")):
        root = f"{joint}_on_{body}_in_{body}"
        loads = jr_ref[joint].loads
        np.testing.assert_allclose(loads.time_s, ref.time_s, atol=1e-12)
        for c in ("fx", "fy", "fz", "mx", "my", "mz", "px", "py", "pz"):
            np.testing.assert_allclose(loads.column(c), plain.column(f"{root}_{c}"), rtol=0, atol=1e-3)
        assert loads.unit("fx") == "N" and loads.unit("mz") == "N·m" and loads.unit("px") == "m"


def test_body_weight_and_units(stance, trial: dict) -> None:
    _, _, _, jr_ours, _ = stance
    bw = body_weight_N(working_model(trial["model_path"]))
    assert bw == pytest.approx(72.6 * 9.80665, rel=1e-9)
    knee = jr_ours["knee_r"]
    assert knee.body_weight_N == pytest.approx(bw)
    in_bw = knee.in_body_weights()
    assert in_bw.unit("fy") == "BW"
    np.testing.assert_allclose(in_bw.column("f_resultant"), knee.resultant_N / bw)
    assert knee.peak_BW == pytest.approx(in_bw.column("f_resultant").max())


def test_zero_muscle_force_gives_the_intersegmental_force(trial: dict, reserves: Path, tmp_path: Path) -> None:
    """Muscles off, reserves reproduce ID: the knee reaction is Newton's law on shank + foot."""
    bare = run_static_optimization(**trial, out_dir=tmp_path / "so", reserves=reserves, time_range=(0.7, 1.3),
                                   activation_bounds=(0.0, 0.0))
    assert np.all(bare.muscle_forces.data == 0) and bare.max_residual < 1e-6
    jr = run_joint_reaction(trial["model_path"], trial["coordinates"], bare, trial["grf_mot_path"],
                            trial["grf_xml_path"], out_dir=tmp_path / "jr", joints=["knee_r"],
                            express_in="ground")
    knee = jr["knee_r"]
    # forward the same frames through the model: centres of mass of the bodies below the knee
    model = working_model(trial["model_path"])
    t = bare.time_s
    q, _ = filtered_states(model, bare.inputs.coordinates_file, True, 6.0, t)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    bodies = [model.getBodySet().get(b) for b in ("tibia_r", "talus_r", "calcn_r", "toes_r")]
    com = np.zeros((t.size, len(bodies), 3))
    for k in range(t.size):
        for j in range(coords.getSize()):
            coords.get(j).setValue(state, float(q[k, j]), False)
        model.realizePosition(state)
        for b, body in enumerate(bodies):
            com[k, b] = body.findStationLocationInGround(state, body.getMassCenter()).to_numpy()
    dt = t[1] - t[0]
    acc = (com[2:] - 2 * com[1:-1] + com[:-2]) / dt ** 2
    mass = np.array([b.getMass() for b in bodies])
    grf = read_mot(trial["grf_mot_path"])
    ground = np.column_stack([np.interp(t, grf.time_s, grf.column(f"ground_force_v{a}")) for a in "xyz"])
    newton = np.einsum("b,kbc->kc", mass, acc - np.array([0.0, -9.80665, 0.0])) - ground[1:-1]
    err = np.abs(newton - knee.loads.select(["fx", "fy", "fz"]).data[1:-1])
    assert err.max() < 0.005 * knee.body_weight_N, err.max(axis=0)  # measured 1.4 N = 0.2 % BW


def test_parent_reaction_is_opposite_and_frame_invariant(stance, trial: dict, tmp_path: Path) -> None:
    ours, _, _, jr_ours, _ = stance
    run = {"model_path": trial["model_path"], "coordinates": trial["coordinates"], "forces": ours,
           "grf_mot_path": trial["grf_mot_path"], "grf_xml_path": trial["grf_xml_path"]}
    parent = run_joint_reaction(**run, out_dir=tmp_path / "p", joints=["knee_r", "hip_r"],
                                apply_on=["parent", "child"], express_in=["ground", "ground"])
    child = run_joint_reaction(**run, out_dir=tmp_path / "c", joints=["knee_r"], express_in="ground")
    assert parent["knee_r"].on_body == "femur_r" and parent["knee_r"].in_frame == "ground"
    f_parent = parent["knee_r"].loads.select(["fx", "fy", "fz"]).data
    f_child = child["knee_r"].loads.select(["fx", "fy", "fz"]).data
    np.testing.assert_allclose(f_parent, -f_child, atol=1e-6 * jr_ours["knee_r"].peak_N)  # action = −reaction
    # |F| does not depend on the frame it is expressed in
    np.testing.assert_allclose(child["knee_r"].resultant_N, jr_ours["knee_r"].resultant_N, rtol=1e-6)
    np.testing.assert_allclose(parent["hip_r"].resultant_N, jr_ours["hip_r"].resultant_N, rtol=1e-6)


def test_forces_must_cover_every_actuator(stance, trial: dict, tmp_path: Path) -> None:
    ours, *_ = stance
    no_fx = ours.forces.select([n for n in ours.forces.labels if n != "FX"])
    args = (trial["model_path"], trial["coordinates"])
    loads = (trial["grf_mot_path"], trial["grf_xml_path"])
    with pytest.raises(InputError, match=r"no force for actuator\(s\) \['FX'\]"):
        run_joint_reaction(*args, no_fx, *loads, out_dir=tmp_path, reserves=ours.reserves)
    with pytest.raises(InputError, match="not actuators of the model"):
        run_joint_reaction(*args, ours.forces, *loads, out_dir=tmp_path, reserves=None)
    with pytest.raises(InputError, match="not in the model"):
        run_joint_reaction(*args, ours, *loads, out_dir=tmp_path, joints=["knee"])
    with pytest.raises(InputError, match="repeat"):
        run_joint_reaction(*args, ours, *loads, out_dir=tmp_path, joints=["knee_r", "knee_r"])
    with pytest.raises(InputError, match="apply_on"):
        run_joint_reaction(*args, ours, *loads, out_dir=tmp_path, apply_on="distal")
