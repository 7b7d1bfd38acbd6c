"""Four standard OpenSim models beyond gait10dof18musc, run with their own setup files.

Data: ``tests/data/opensim_models`` (OpenSim's example repository; see its README). Gait2354
(54 Thelen2003Muscle muscles, stock IK setup with coordinate tasks), Gait2392 (92 Thelen muscles),
Hamner 2010 (another subject, running; arms, 8 locked coordinates) and Rajagopal 2015 (a third
subject; 80 Millard muscles, a patella coupled to the knee by a CoordinateCouplerConstraint).

What is compared, and against what:

* IK: articular's :func:`run_inverse_kinematics` against OpenSim's ``InverseKinematicsTool``
  constructed from the same setup file and run directly, as a user of OpenSim would. Same engine
  and inputs, so they agree to round-off (measured 0.0°); the issue's bound is 0.05° RMS.
* SO + JR: articular's static optimisation (its own QP) and joint reaction against OpenSim's
  ``StaticOptimization`` and a plain ``AnalyzeTool`` + ``JointReaction`` fed OpenSim's own force
  file, on the same kinematics over the right stance. Peak resultant hip and knee reactions
  measured within 0.015 %; bound 0.5 % (OpenSim's IPOPT stops at convergence 1e-4, loose by up
  to 0.005 in activation — the issue asks for 2 %). Rajagopal, over the first half of stance
  (the whole stance costs 40 s): −0.02 % (hip) and −0.67 % (knee), bound 1 %; over the whole
  stance −0.29 % and +0.33 %. There OpenSim's ``computeMomentArm`` — and its dynamics, which its SO uses — give
  the medial gastrocnemius generalised forces of up to 4e-4 m × tension on the hip and pelvis
  coordinates although its path length does not depend on them (finite differences: 0.0);
  articular takes moment arms only about the coordinates a path spans (exact zeros elsewhere,
  6× faster), so it solves a slightly different problem: 173 N more medial gastrocnemius at
  one frame, residual moments 0.4 N·m apart. With every coordinate's moment arm it matches
  OpenSim to 0.02 %.

The module takes ≈ 2 min (two SO runs per model dominate).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from articular.errors import InputError
from articular.io.motion import read_mot
from articular.musculoskeletal.joint_reaction import run_joint_reaction
from articular.musculoskeletal.opensim_ik import read_ik_setup, run_inverse_kinematics
from articular.musculoskeletal.so_inputs import (
    compliant_tendon_muscles,
    coupled_coordinates,
    locked_coordinates,
    working_model,
)
from articular.musculoskeletal.static_optimization import (
    run_opensim_static_optimization,
    run_static_optimization,
)

#: name → folder, model, IK setup, trial, GRF, loads XML, reserves, IK time range, right stance
MODELS = {
    "gait2354": dict(folder="gait2354", model="subject01_simbody.osim",
                     setup="subject01_Setup_IK.xml", trc="subject01_walk1.trc", grf="subject01_walk_grf.mot",
                     loads="subject01_walk_grf.xml", reserves="gait2354_CMC_Actuators.xml",
                     ik_range=None, stance=(0.6183, 1.41)),
    "gait2392": dict(folder="gait2392", model="subject01_simbody.osim",
                     setup="subject01_Setup_IK.xml", trc="subject01_walk1.trc", grf="subject01_walk_grf.mot",
                     loads="subject01_walk_grf.xml", reserves=None, ik_range=(0.5, 1.5), stance=(0.6183, 1.41)),
    # the setup spans all 10 s of running; the tests solve the first right stance and its margins
    "hamner2010": dict(folder="hamner2010", model="subject02_registered.osim", setup="Setup_IK.xml",
                       trc="subject02_running.trc", grf="subject02_running_grf.mot", loads="External_Loads.xml",
                       reserves="Actuators_CMC.xml", ik_range=(0.3, 0.75), stance=(0.39, 0.665)),
    # a patella driven by a CoordinateCouplerConstraint (knee_angle_r_beta), Millard muscles
    "rajagopal2015": dict(folder="rajagopal2015", model="subject_scaled_walk.osim", setup="ik_setup_walk.xml",
                          trc="motion_capture_walk.trc", grf="grf_walk.mot", loads="grf_walk.xml",
                          # the first half of the right stance (its first JRF peak), to keep the suite short
                          reserves="cmc_actuators.xml", ik_range=(0.2, 0.7), stance=(0.27, 0.62),
                          knee="walker_knee_r", jr_rtol=0.01),
}


@pytest.fixture(scope="module", params=list(MODELS))
def case(request, opensim_example) -> dict:
    """One model's folder laid out as in OpenSim's Pipelines (setup beside model and trial)."""
    spec = MODELS[request.param]
    d = opensim_example(spec["folder"])
    paths = {k: d / spec[k] for k in ("model", "setup", "trc", "grf", "loads")}
    paths["reserves"] = d / spec["reserves"] if spec["reserves"] else None
    return {"name": request.param, "dir": d, **paths, "ik_range": spec["ik_range"], "stance": spec["stance"],
            "knee": spec.get("knee", "knee_r"), "jr_rtol": spec.get("jr_rtol", 5e-3)}


@pytest.fixture(scope="module")
def ik(case: dict, tmp_path_factory: pytest.TempPathFactory, opensim_ik_tool):
    out = tmp_path_factory.mktemp(f"{case['name']}_ik")
    ours = run_inverse_kinematics(case["model"], case["trc"], setup_xml=case["setup"], out_dir=out / "ours",
                                  time_range=case["ik_range"])
    # OpenSim alone, as its users run it (Hamner's setup names a model file it never shipped,
    # Rajagopal's markers ../ExpData/: both given explicitly)
    ref = read_mot(opensim_ik_tool(case["setup"], case["model"], case["trc"], out / "osim", case["ik_range"]))
    return ours, ref, out


def test_ik_is_opensims_tool_on_the_setup_as_written(case: dict, ik) -> None:
    ours, ref, out = ik
    assert ours.n_frames == ref.n_frames
    rms = {}
    for name in ours.labels:
        assert ours.unit(name) in ("deg", "m")
        rms[name] = float(np.sqrt(np.mean((ours.column(name) - ref.column(name)) ** 2)))
    rot = {k: v for k, v in rms.items() if ours.unit(k) == "deg"}
    assert max(rot.values()) <= 0.05, sorted(rot.items(), key=lambda kv: -kv[1])[:3]  # measured 0.0
    # the private setup OpenSim ran keeps the user's coordinate tasks and marker weights
    setup = read_ik_setup(case["setup"])
    ran = read_ik_setup(next((out / "ours").glob("*_ik_setup.xml")))
    assert ran.coordinate_tasks == setup.coordinate_tasks and ran.marker_weights == setup.marker_weights


def test_coordinate_tasks_hold_their_coordinates(case: dict, ik) -> None:
    """Gait2354/2392 hold subtalar and MTP at their default (0) with weight 1000: IK keeps them
    within a fraction of a degree, where markers alone would move them by degrees."""
    ours, _, _ = ik
    tasks = read_ik_setup(case["setup"]).coordinate_tasks
    if not tasks:
        pytest.skip(f"{case['name']}'s setup has no coordinate task")
    assert {t.value_type for t in tasks} == {"default_value"}
    for t in tasks:
        assert np.max(np.abs(ours.column(t.name))) < 0.5, t.name


def test_so_and_jr_match_opensim(case: dict, ik, tmp_path_factory: pytest.TempPathFactory,
                                 plain_opensim_jr) -> None:
    ours_ik, _, _ = ik
    tmp = tmp_path_factory.mktemp(f"{case['name']}_so")
    trial = dict(model_path=case["model"], coordinates=ours_ik, grf_mot_path=case["grf"], grf_xml_path=case["loads"])
    reserves = case["reserves"]
    if reserves is None:  # the pipeline's default: 1 N·m / N on every coordinate
        model = working_model(case["model"])
        cs = model.getCoordinateSet()
        reserves = {cs.get(i).getName(): 1.0 for i in range(cs.getSize())}
    ours = run_static_optimization(**trial, out_dir=tmp / "so", reserves=reserves, time_range=case["stance"])
    ref = run_opensim_static_optimization(**trial, out_dir=tmp / "osim_so", reserves=reserves,
                                          time_range=case["stance"])
    # OpenSim's IPOPT fails a machine- and order-dependent frame now and then ("Restoration
    # failed"; Hamner at 0.533 s in one run of four): compare on the frames both solved
    assert len(ref.failed_times_s) <= 0.1 * ref.time_s.size, ref.failed_times_s
    assert ours.success.all()
    # locked coordinates are left out of the SO equality, exactly as OpenSim's SO leaves them out
    model = working_model(case["model"])
    locked = locked_coordinates(model)
    assert not any(f"{c}_residual" in ours.residuals.labels for c in locked)
    if case["name"] == "hamner2010":
        assert len(locked) == 8
    if case["name"] == "rajagopal2015":  # the patella's coordinates are carried by the knee's equation
        assert set(coupled_coordinates(model)) == {"knee_angle_r_beta", "knee_angle_l_beta"}
        assert "knee_angle_r_beta_residual" not in ours.residuals.labels
    forces_file = reserves if isinstance(reserves, Path) else ref.inputs.reserves_file
    (tmp / "plain").mkdir()
    joints = ("hip_r", case["knee"])
    plain = plain_opensim_jr(ref, case["model"], forces_file, tmp / "plain", joints)
    jr = run_joint_reaction(case["model"], ours_ik, ours, case["grf"], case["loads"], out_dir=tmp / "jr",
                            joints=joints)
    solved = ~np.isin(np.round(plain.time_s, 6), np.round(ref.failed_times_s, 6))
    for joint, body in zip(joints, ("femur_r", "tibia_r")):
        F = np.column_stack([plain.column(f"{joint}_on_{body}_in_{body}_{c}") for c in ("fx", "fy", "fz")])
        peak = float(np.linalg.norm(F, axis=1)[solved].max())
        np.testing.assert_allclose(jr[joint].loads.time_s, plain.time_s, atol=1e-9)
        mine = float(jr[joint].resultant_N[solved].max())
        # measured ≤ 0.015 % (Rajagopal 0.02 / 0.67 %: see the module docstring)
        assert mine == pytest.approx(peak, rel=case["jr_rtol"]), joint


def test_muscle_flags_only_where_the_class_takes_them(case: dict) -> None:
    """Thelen2003Muscle rejects ignore_tendon_compliance = true: the working model leaves it
    (those muscles keep a compliant tendon); Millard2012Equilibrium takes it (none left)."""
    model = working_model(case["model"])
    expected = set() if case["name"] == "rajagopal2015" else {"Thelen2003Muscle"}
    assert set(compliant_tendon_muscles(model).values()) == expected


def test_unknown_coordinate_task_is_named(case: dict, tmp_path: Path) -> None:
    text = case["setup"].read_text()
    bad = case["dir"] / "bad_coordinate_task.xml"
    task = ('<IKCoordinateTask name="knee_angle_x"><apply>true</apply><weight>1</weight>'
            '<value_type>default_value</value_type></IKCoordinateTask>')
    bad.write_text(text.replace("</objects>", task + "</objects>", 1))
    with pytest.raises(InputError, match="knee_angle_x.*name no coordinate"):
        run_inverse_kinematics(case["model"], case["trc"], setup_xml=bad, out_dir=tmp_path / "ik",
                               time_range=case["ik_range"] or (0.5, 0.6))
    from_file = case["dir"] / "from_file_task.xml"
    task = ('<IKCoordinateTask name="knee_angle_r"><apply>true</apply><weight>1</weight>'
            '<value_type>from_file</value_type></IKCoordinateTask>')
    from_file.write_text(text.replace("</objects>", task + "</objects>", 1))
    with pytest.raises(InputError, match="from_file.*coordinate_file"):
        read_ik_setup(from_file)


def test_task_set_in_its_own_file_is_read_and_run(case: dict, tmp_path: Path) -> None:
    """``<IKTaskSet file="Tasks_IK.xml"/>`` (OpenSim's property-from-file) = the tasks inline."""
    import re

    text = case["setup"].read_text()
    block = re.search(r"<IKTaskSet[^>]*>.*?</IKTaskSet>", text, flags=re.S)
    (case["dir"] / "tasks_own_file.xml").write_text(f'<?xml version="1.0"?>\n{block.group(0)}\n')
    split = case["dir"] / "setup_tasks_in_file.xml"
    split.write_text(text.replace(block.group(0), '<IKTaskSet file="tasks_own_file.xml"/>'))
    inline, from_file = read_ik_setup(case["setup"]), read_ik_setup(split)
    assert from_file.marker_weights == inline.marker_weights and from_file.marker_weights
    assert from_file.coordinate_tasks == inline.coordinate_tasks
    t0 = (case["ik_range"] or (0.5, 0.6))[0]
    a = run_inverse_kinematics(case["model"], case["trc"], setup_xml=case["setup"], out_dir=tmp_path / "a",
                               time_range=(t0, t0 + 0.05))
    b = run_inverse_kinematics(case["model"], case["trc"], setup_xml=split, out_dir=tmp_path / "b",
                               time_range=(t0, t0 + 0.05))
    np.testing.assert_array_equal(a.data, b.data)  # the same OpenSim solve: bit-identical
    (case["dir"] / "tasks_own_file.xml").unlink()
    with pytest.raises(InputError, match="tasks_own_file.xml.*does not exist"):
        read_ik_setup(split)


def test_moment_arms_outside_the_span_are_zero(case: dict) -> None:
    """Off the coordinates a path spans, the path length does not change (central differences,
    h = 1e-6 rad/m: ≤ 1e-9 m/rad), in a random pose; OpenSim's computeMomentArm agrees to
    1e-12 except on Rajagopal's medial gastrocnemius (≤ 4e-4 m about hip and pelvis)."""
    from articular.musculoskeletal.so_inputs import spanned_coordinates

    model = working_model(case["model"])
    state = model.getWorkingState()
    coords = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
    rng = np.random.default_rng(11)
    for c in coords:
        if not c.isConstrained(state):
            c.setValue(state, float(rng.uniform(max(c.getRangeMin(), -1.0), min(c.getRangeMax(), 1.0))), False)
    model.assemble(state)
    model.realizePosition(state)
    couplers = coupled_coordinates(model, state)
    muscles = model.getMuscles()
    odd = []
    for i in range(muscles.getSize()):
        mus = muscles.get(i)
        span = set(spanned_coordinates(model, mus, couplers))
        assert span, mus.getName()
        for j, c in enumerate(coords):
            if j in span or c.isConstrained(state):
                continue
            if abs(mus.computeMomentArm(state, c)) > 1e-12:
                q = c.getValue(state)
                lengths = []
                for dq in (1e-6, -1e-6):
                    c.setValue(state, q + dq, False)
                    model.realizePosition(state)
                    lengths.append(mus.getLength(state))
                c.setValue(state, q, False)
                model.realizePosition(state)
                assert abs(lengths[0] - lengths[1]) / 2e-6 <= 1e-9, (mus.getName(), c.getName())
                odd.append(mus.getName())
    assert set(odd) <= ({"gasmed_r", "gasmed_l", "gaslat_r", "gaslat_l"} if case["name"] == "rajagopal2015" else set())
