"""The knee extensors' pull on the tibia (OpenSim's own muscle paths) and its exchange for a patellar tendon."""

import numpy as np
import pytest

from articular.io.motion import TimeSeries
from articular.musculoskeletal.knee_extensors import (
    ExtensorPull,
    extensor_pull_on_tibia,
    patellar_tendon,
    tibiofemoral_reaction,
)

pytest.importorskip("opensim")


def _still(model_path, knee_deg, coordinate="knee_angle_r") -> TimeSeries:
    """Every coordinate of the model at its default, the knee at ``knee_deg`` (one frame each)."""
    from articular.musculoskeletal.opensim_session import is_rotational, load_model

    model = load_model(model_path)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    rows = []
    for q in knee_deg:
        rows.append([q if n == coordinate else np.degrees(cs.get(n).getValue(state)) if is_rotational(cs.get(n))
                     else cs.get(n).getValue(state) for n in names])
    return TimeSeries(time_s=np.arange(len(knee_deg), dtype=float), data=np.array(rows, float), labels=tuple(names),
                      units={}, source="still", in_degrees=True)


def _forces(model_path, n, tension=1000.0, only=None) -> TimeSeries:
    from articular.musculoskeletal.opensim_session import load_model

    model = load_model(model_path)
    model.initSystem()   # the muscle set is ready only then
    muscles = model.getMuscles()
    names = tuple(muscles.get(i).getName() for i in range(muscles.getSize()))
    data = np.array([[tension if only is None or name == only else 0.0 for name in names]] * n)
    return TimeSeries(time_s=np.arange(n, dtype=float), data=data, labels=names,
                      units={}, source="forces", in_degrees=False)


@pytest.mark.realdata
def test_gait10dof18musc_extensors_pull_the_tibia_along_the_quadriceps(shared_data):
    """Delp's knee: rectus femoris and vasti insert on the tibia through a moving point. At 1000 N in the
    vasti their pull on the tibia is 1000 N (one tibial point: no force lost or doubled), nearly along the
    tibia's long axis in extension and leaning posteriorly in flexion — the source of the anterior shear
    that OpenSim's knee reaction carries (the hamstrings and gastrocnemius, flexors, are not taken)."""
    model = shared_data / "opensim_gait10dof18musc" / "subject01.osim"
    still = _still(model, [0.0, -20.0, -40.0])
    both = extensor_pull_on_tibia(model, still, _forces(model, 3), joint="knee_r", coordinate="knee_angle_r",
                                  extension_sign=1.0, times_s=[0.0, 1.0, 2.0])
    assert both.muscles == ("rect_fem_r", "vasti_r")
    np.testing.assert_allclose(both.tension_N, 2000.0, rtol=1e-9)
    pull = extensor_pull_on_tibia(model, still, _forces(model, 3, only="vasti_r"), joint="knee_r",
                                  coordinate="knee_angle_r", extension_sign=1.0, times_s=[0.0, 1.0, 2.0])
    np.testing.assert_allclose(np.linalg.norm(pull.force_N, axis=1), 1000.0, rtol=1e-9)
    u = pull.force_N / 1000.0
    assert u[0, 1] > 0.95                        # extension: along the tibia (y superior)
    assert u[1, 0] < -0.3 and u[2, 0] < -0.6     # flexion: posterior (x anterior), more so with more flexion
    # the virtual patella lies anterior of the tibia's origin and above it, and moves back with flexion
    assert np.all(pull.patella_mm[:, 0] > 25.0) and np.all(pull.patella_mm[:, 1] > 15.0)
    assert pull.patella_mm[2, 0] < pull.patella_mm[0, 0]
    np.testing.assert_allclose(pull.moment_Nmm, np.cross(pull.patella_mm, pull.force_N), rtol=1e-6, atol=1e-6)


def test_rajagopals_quadriceps_act_on_the_patella_not_the_tibia(opensim_example):
    """A model with a patella body routes the quadriceps over it to fixed tibial points (the last segment is
    already the patellar tendon), and its tensor fasciae latae reaches the tibia through fixed points too:
    nothing to exchange."""
    model = opensim_example("rajagopal2015") / "subject_scaled_walk.osim"
    pull = extensor_pull_on_tibia(model, _still(model, [-10.0], "knee_angle_r"), _forces(model, 1), joint="walker_knee_r",
                                  coordinate="knee_angle_r", extension_sign=-1.0, times_s=[0.0])
    assert pull.muscles == ()
    np.testing.assert_array_equal(pull.force_N, 0.0)


def _jr(F, M, p) -> TimeSeries:
    n = len(F)
    data = np.column_stack([F, M, p, np.linalg.norm(F, axis=1)])
    return TimeSeries(time_s=np.arange(n, dtype=float), data=data,
                      labels=("fx", "fy", "fz", "mx", "my", "mz", "px", "py", "pz", "f_resultant"), units={},
                      source="jr", in_degrees=False)


def test_the_exchange_keeps_the_tibia_in_equilibrium():
    """What acts on the tibia is the same before and after: JR + extensors = tibiofemoral + patellar
    tendon, in force and in moment about any point (round-off, 1e-9)."""
    rng = np.random.default_rng(7)
    n = 5
    patella = rng.normal([45.0, 25.0, 2.0], 3.0, (n, 3))
    force = rng.normal([-300.0, 900.0, 100.0], 50.0, (n, 3))
    pull = ExtensorPull(np.arange(n, dtype=float), ("vasti_r",), np.linalg.norm(force, axis=1), force,
                        np.cross(patella, force), patella, "tibia_r")
    T = np.array([20.0, -60.0, 15.0])
    F, M, p = rng.normal(0, 1000, (n, 3)), rng.normal(0, 20, (n, 3)), rng.normal(0, 0.02, (n, 3))
    tf = tibiofemoral_reaction(_jr(F, M, p), pull, T)
    F_tf = np.column_stack([tf.column(c) for c in ("fx", "fy", "fz")])
    M_tf = np.column_stack([tf.column(c) for c in ("mx", "my", "mz")]) * 1000.0
    F_pt, M_pt = patellar_tendon(pull, T)
    np.testing.assert_allclose(F_tf + F_pt, F + force, rtol=1e-9, atol=1e-9)
    o = np.array([3.0, -7.0, 11.0])   # any point
    before = M * 1000.0 + np.cross(p * 1000.0 - o, F) + np.cross(patella - o, force)
    after = M_tf + np.cross(-o, F_tf) + M_pt - np.cross(o, F_pt)
    np.testing.assert_allclose(after, before, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(F_pt, axis=1), pull.tension_N, rtol=1e-12)   # the pulley, ratio 1


def test_a_tendon_along_the_quadriceps_line_changes_nothing():
    """If the tuberosity lies on the extensors' own line of pull, the exchange is the identity."""
    patella = np.array([[45.0, 25.0, 2.0]])
    u = np.array([[-0.3, 0.95, 0.05]]) / np.linalg.norm([-0.3, 0.95, 0.05])
    force = 800.0 * u
    pull = ExtensorPull(np.zeros(1), ("q",), np.array([800.0]), force, np.cross(patella, force), patella, "tibia")
    T = patella[0] - 60.0 * u[0]
    F, M, p = np.array([[100.0, -2000.0, 50.0]]), np.array([[5.0, 1.0, -3.0]]), np.zeros((1, 3))
    tf = tibiofemoral_reaction(_jr(F, M, p), pull, T)
    np.testing.assert_allclose([tf.column(c)[0] for c in ("fx", "fy", "fz")], F[0], atol=1e-9)
    np.testing.assert_allclose([tf.column(c)[0] for c in ("mx", "my", "mz")], M[0], atol=1e-9)
