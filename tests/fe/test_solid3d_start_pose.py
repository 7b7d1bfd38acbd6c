"""A body placed rigidly before the first step (``SolidModel.start_pose``): the deck's geometry, and results
measured from the model as built."""

import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from articular.errors import InputError
from articular.fe.solid3d.deck import LoadPoint, LoadStep, Part, Section, SolidModel, Spring, write_deck
from articular.fe.solid3d.mesh import box_mesh
from articular.fe.solid3d.start_pose import StartPose, placed_model, rotation_composed

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")


def _model(pose: StartPose) -> SolidModel:
    m = box_mesh(np.array([0.0, 2.0]), np.array([0.0, 2.0]), np.array([0.0, 1.0]))
    bottom = np.flatnonzero(np.isclose(m.nodes_mm[:, 2], 0.0))
    axes = np.tile([0.0, 0.0, 1.0], (len(m.elements), 1))
    upper = Part("upper", m.nodes_mm + [0.0, 0.0, 5.0], m.elements, "C3D8", bone_set="base",
                 node_sets={"base": bottom}, material=["*ELASTIC", "10, 0.3"],
                 sections=(Section(np.arange(len(m.elements)), ["*ELASTIC", "10, 0.3"], axes=axes, name="ti"),))
    lower = Part("lower", m.nodes_mm, m.elements, "C3D8", rigid=True)
    e = np.array([-1.0, 0.0, 1.0, 2.0])
    spring = Spring("lig", "upper", np.array([1.0, 1.0, 9.0]), "lower", np.array([1.0, 1.0, -3.0]), e, 10.0 * e)
    step = LoadStep("load", displacement_mm={"upper": (0.5, None, None), "lower": (0.0, 0.0, 0.0)},
                    force_N={"upper": (None, None, -10.0)}, rotation_rad={"upper": (0.1, None, 0.0)})
    return SolidModel((upper, lower), (), (), (step,), springs=(spring,), free_rotation=True,
                      load_points=(LoadPoint("pull", "upper", np.array([2.0, 1.0, 6.0])),),
                      start_pose={"upper": pose})


def test_the_placed_model_moves_the_body_its_spring_ends_load_points_and_axes_and_keeps_the_law_as_built():
    r = (0.0, 0.0, np.pi / 2)
    pose = StartPose((1.0, -2.0, -0.5), r)
    model = _model(pose)
    placed = placed_model(model)
    up, up0 = placed.part("upper"), model.part("upper")
    c = np.mean(up0.nodes_mm[up0.node_sets["base"]], axis=0)       # the reference point as built: (1, 1, 5)
    R = Rotation.from_rotvec(r).as_matrix()
    np.testing.assert_allclose(up.nodes_mm, (up0.nodes_mm - c) @ R.T + c + pose.translation_mm, atol=1e-12)
    np.testing.assert_allclose(up.reference_mm, c + pose.translation_mm, atol=1e-12)
    np.testing.assert_allclose(placed.part("lower").nodes_mm, model.part("lower").nodes_mm)   # not placed
    np.testing.assert_allclose(up.sections[0].axes, model.part("upper").sections[0].axes @ R.T, atol=1e-12)
    # the load point at (2, 1, 6) turns a quarter about z through (1, 1, 5), then moves
    np.testing.assert_allclose(placed.load_points[0].point_mm, [1.0 + 1.0, 1.0 + 1.0 - 2.0, 6.0 - 0.5], atol=1e-12)
    sp, sp0 = placed.springs[0], model.springs[0]
    np.testing.assert_allclose(sp.point_a_mm, [2.0, -1.0, 8.5], atol=1e-12)    # (1, 1, 9): on the axis, moved
    # the same force at the same length: the table follows the length as built
    lengths = sp0.length_mm + np.array([-0.7, 0.0, 0.3, 1.5])
    np.testing.assert_allclose(sp.force_at(lengths), sp0.force_at(lengths), atol=1e-12)
    assert sp.length_mm == pytest.approx(np.sqrt(1.0 + 4.0 + 11.5 ** 2))     # to (1, 1, −3), not placed
    # prescribed values relative to the start pose; free (None) and the other body's untouched
    st = placed.steps[0]
    assert st.displacement_mm["upper"] == (-0.5, None, None) and st.displacement_mm["lower"] == (0.0, 0.0, 0.0)
    assert st.rotation_rad["upper"] == pytest.approx((0.1, None, -np.pi / 2))
    assert st.force_N == model.steps[0].force_N and placed.start_pose == {}


def test_a_start_rotation_composes_with_the_steps_rotation():
    pose = StartPose((0.0, 0.0, 0.0), (0.0, 0.2, 0.0))
    np.testing.assert_allclose(rotation_composed(pose, np.array([[0.0, 0.1, 0.0]])), [[0.0, 0.3, 0.0]], atol=1e-12)
    u = np.array([[0.05, 0.0, 0.0], [np.nan, np.nan, np.nan]])
    got = rotation_composed(pose, u)
    want = (Rotation.from_rotvec(u[0]) * Rotation.from_rotvec([0.0, 0.2, 0.0])).as_rotvec()
    np.testing.assert_allclose(got[0], want, atol=1e-12)
    assert np.all(np.isnan(got[1]))
    np.testing.assert_array_equal(rotation_composed(None, u[:1]), u[:1])


@pytest.mark.parametrize("pose, message", [
    (StartPose((0.0, 0.0)), "translation_mm must be 3 finite numbers"),
    (StartPose((0.0, 0.0, np.nan)), "translation_mm must be 3 finite numbers"),
])
def test_a_bad_start_pose_is_refused_by_name(tmp_path, pose, message):
    with pytest.raises(InputError, match=message):
        write_deck(_model(pose), tmp_path / "x.inp")


def test_a_start_pose_needs_a_body_with_a_reference_node(tmp_path):
    m = box_mesh(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    part = Part("block", m.nodes_mm, m.elements, "C3D8", material=["*ELASTIC", "10, 0.3"])
    model = SolidModel((part,), (), (), (LoadStep("s"),), start_pose={"block": StartPose((0.0, 0.0, 1.0))})
    with pytest.raises(InputError, match="'block': it has no reference node"):
        write_deck(model, tmp_path / "x.inp")


def test_a_placed_run_that_fails_is_pointed_to_the_approach_step():
    """The hint of a run that stops short names the start pose when there was one (the finger's DIP diverged
    placed and converges with the approach step: docs/fe3d.md), and the timeout when that stopped it."""
    from articular.fe.solid3d.run import failure_hint

    assert 'start = "approach_step"' in failure_hint(timed_out=False, placed=True)
    assert "approach_step" not in failure_hint(timed_out=False, placed=False)
    assert "prescribed approach step" in failure_hint(timed_out=False, placed=False)
    assert failure_hint(timed_out=True, placed=True) == "raise timeout_s or coarsen the mesh"
