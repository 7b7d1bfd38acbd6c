"""Force-controlled solves against closed forms, and failures that must be reported."""

import numpy as np
import pytest

from articular.contact.closed_form import sphere_on_layer_depth
from articular.contact.ef import ElasticFoundation, Layer
from articular.contact.equilibrium import solve_equilibrium, solve_motion
from articular.contact.laws import aggregate_modulus
from articular.errors import EquilibriumError, InputError, NoContactError
from articular.geometry.primitives import plane_grid, spherical_cap
from articular.geometry.transforms import rotation_matrix, translation

R, H, E, NU = 20.0, 2.0, 10.0, 0.45
K = aggregate_modulus(E, NU)


@pytest.fixture(scope="module")
def sphere_plane():
    ball = spherical_cap(R, 25.0, 60, name="ball").transformed(rotation_matrix([1, 0, 0], np.pi))
    plane = plane_grid(30.0, 100, jitter=0.3, seed=3)
    return {law: ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(H, E, NU), law=law) for law in ("linear", "log")}


@pytest.mark.parametrize("law", ["linear", "log"])
@pytest.mark.parametrize("load", [100.0, 500.0])
def test_force_controlled_depth_matches_closed_form(sphere_plane, law, load):
    model = sphere_plane[law]
    start = translation([0.0, 0.0, R + 3.0])  # 3 mm above the plane: out of contact
    res = solve_equilibrium(model, [0, 0, -load], pose_a=start)
    depth = R - res.pose_a[2, 3]
    assert depth == pytest.approx(sphere_on_layer_depth(load, R, H, K, law=law), rel=0.005)
    np.testing.assert_allclose(res.state.b.force_N, [0, 0, -load], atol=1e-3 * load)
    # Newton's own tolerance (rtol 1e-5): on this smooth sphere–plane case it must converge, not
    # stop at a line-search stall (which stall_rtol = 2e-3 would accept); met on both machines tried
    assert res.residual_N <= 1e-5 * load + 1e-6
    assert res.iterations < 40


def test_starting_inside_contact_backs_off_and_finds_same_pose(sphere_plane):
    model = sphere_plane["linear"]
    a = solve_equilibrium(model, [0, 0, -300.0], pose_a=translation([0, 0, R + 2.0]))
    b = solve_equilibrium(model, [0, 0, -300.0], pose_a=translation([1.0, 0.5, R - 1.0]))
    # different lateral position → different faces of the jittered grid: 0.2 % of the depth
    assert b.pose_a[2, 3] == pytest.approx(a.pose_a[2, 3], abs=1e-3)


def test_tangential_load_on_flat_contact_has_no_equilibrium(sphere_plane):
    model = sphere_plane["linear"]
    with pytest.raises(EquilibriumError, match="no equilibrium|cannot") as info:
        solve_equilibrium(model, [200.0, 0, -300.0], pose_a=translation([0, 0, R + 1.0]))
    assert info.value.iterations > 0
    assert info.value.residual_N > 1.0


def test_load_pointing_away_never_meets(sphere_plane):
    with pytest.raises(NoContactError, match="never meets"):
        solve_equilibrium(sphere_plane["linear"], [0, 0, 300.0], pose_a=translation([0, 0, R + 1.0]))


def test_bad_solver_inputs(sphere_plane):
    model = sphere_plane["linear"]
    with pytest.raises(InputError, match="load_N"):
        solve_equilibrium(model, [0, 0, 0])
    with pytest.raises(InputError, match="NaN"):
        solve_equilibrium(model, [0, 0, -1.0], pose_a=np.full((4, 4), np.nan))
    with pytest.raises(InputError, match="no free DOF"):
        solve_equilibrium(model, [0, 0, -1.0], free_translations=(False, False, False))


def test_ball_in_socket_with_rotation_balances_moment():
    """A head in a socket, free translations and one rotation: force and moment balance."""
    head = spherical_cap(24.0, 80.0, 36, name="head")
    cup = spherical_cap(24.2, 75.0, 36, inward=True, name="cup")
    model = ElasticFoundation(head, cup, layer_a=Layer(1.5, 10, 0.45), layer_b=Layer(1.5, 10, 0.45))
    load = np.array([150.0, -80.0, 1500.0])
    res = solve_equilibrium(model, load, rotation_axes=[[1.0, 0, 0]], about_mm=[0, 0, 0])
    np.testing.assert_allclose(res.force_on_a_N, -load, atol=1e-4 * np.linalg.norm(load))
    # the head's own pressure map carries the same load up to the EF area ratio (≈ (24.2/24)²)
    np.testing.assert_allclose(res.state.a.force_N, -load, atol=0.04 * np.linalg.norm(load))
    # frictionless sphere-in-sphere: every pressure passes through the centre → ~no moment
    assert abs(res.q[3]) < 0.05


def test_motion_warm_start_matches_independent_solves(sphere_plane):
    model = sphere_plane["log"]
    loads = np.column_stack([np.zeros(5), np.zeros(5), -np.linspace(100, 600, 5)])
    seq = solve_motion(model, loads, poses_a=translation([0, 0, R + 1.0]))
    for load, r in zip(loads, seq):
        one = solve_equilibrium(model, load, pose_a=translation([0, 0, R + 1.0]))
        assert r.pose_a[2, 3] == pytest.approx(one.pose_a[2, 3], abs=1e-5)


def test_extra_load_a_spring_and_a_lift(sphere_plane):
    """A pose-dependent load besides the contact (the ligaments' hook), against closed forms.

    Frictionless contact on a flat plane carries no tangential force, so a spring pulling the
    ball towards x = 2 mm must put it exactly there; a constant 100 N lift leaves the contact
    200 N of a 300 N load, at the closed-form depth for 200 N."""
    model = sphere_plane["linear"]
    start = translation([0.0, 0.0, R + 3.0])
    k = 50.0  # N/mm

    def spring(pose):
        return np.array([k * (2.0 - pose[0, 3]), 0.0, 100.0]), np.zeros(3)

    res = solve_equilibrium(model, [0, 0, -300.0], pose_a=start, extra_load=spring)
    assert res.pose_a[0, 3] == pytest.approx(2.0, abs=1e-4)
    np.testing.assert_allclose(res.force_on_a_N, [0, 0, 200.0], atol=0.2)   # the contact's share alone
    depth = R - res.pose_a[2, 3]
    assert depth == pytest.approx(sphere_on_layer_depth(200.0, R, H, K, law="linear"), rel=0.005)
