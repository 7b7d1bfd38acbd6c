"""Newton's third law, rigid-motion invariance, batch = single evaluation."""

import numpy as np
import pytest

from articular.contact.ef import ElasticFoundation, Layer
from articular.contact.metrics import surface_metrics
from articular.geometry.primitives import spherical_cap
from articular.geometry.transforms import random_rigid, rotation_matrix, translation

SCALARS = ["contact_area_mm2", "peak_pressure_MPa", "mean_pressure_MPa", "mean_pressure_arithmetic_MPa", "max_depth_mm"]


def hip_like(law="linear", layering="series"):
    """Two deformable caps: a convex head inside a slightly larger concave socket."""
    head = spherical_cap(24.0, 80.0, 40, name="head")
    cup = spherical_cap(24.3, 70.0, 40, inward=True, name="cup")
    model = ElasticFoundation(
        head, cup, layer_a=Layer(1.5, 10.0, 0.45), layer_b=Layer(2.0, 8.0, 0.45), law=law, layering=layering
    )
    return model, translation([0.4, -0.3, 0.8])  # pushes the head up into the dome, off-centre


@pytest.mark.parametrize("law, layering", [("linear", "series"), ("log", "series"), ("log", "lumped")])
def test_newtons_third_law(law, layering):
    model, pose = hip_like(law, layering)
    st = model.evaluate(pose)
    fa, fb = st.a.force_N, st.b.force_N
    assert np.linalg.norm(fb) > 100
    # each surface's pressures come from its own rays: they agree to discretisation error
    np.testing.assert_allclose(fa, -fb, rtol=0, atol=0.02 * np.linalg.norm(fb))


def test_scalar_outputs_invariant_under_rigid_transform_of_scene():
    model, pose = hip_like()
    base = model.evaluate(pose)
    ref = {s: surface_metrics(base.b) for s in "b"}["b"]
    for seed in range(3):
        T = random_rigid(seed)
        # (1) move the posed scene
        st = model.evaluate(T @ pose, T)
        m = surface_metrics(st.b)
        for k in SCALARS:
            assert getattr(m, k) == pytest.approx(getattr(ref, k), rel=1e-6), k
        assert np.linalg.norm(m.force_N) == pytest.approx(np.linalg.norm(ref.force_N), rel=1e-6)
        # (2) move the geometry itself (rebuilds the float32 BVH far from the origin)
        moved = ElasticFoundation(
            model.surfaces["a"].transformed(T @ pose), model.surfaces["b"].transformed(T),
            layer_a=model.layers["a"], layer_b=model.layers["b"],
        )
        m2 = surface_metrics(moved.evaluate().b)
        for k in SCALARS:
            assert getattr(m2, k) == pytest.approx(getattr(ref, k), rel=1e-4), k
        np.testing.assert_allclose(m2.force_N, T[:3, :3] @ ref.force_N, atol=1e-4 * np.linalg.norm(ref.force_N))


def test_motion_batch_equals_single_evaluations():
    model, pose = hip_like()
    poses = np.stack([translation([0, 0, z]) @ rotation_matrix([1, 0, 0], 0.05 * z) for z in np.linspace(0.2, 1.0, 7)])
    batch = model.evaluate_motion(poses)
    for P, st in zip(poses, batch):
        one = model.evaluate(P)
        np.testing.assert_array_equal(one.b.pressure_MPa, st.b.pressure_MPa)
        np.testing.assert_array_equal(one.a.pressure_MPa, st.a.pressure_MPa)


def test_separated_surfaces_give_zero_and_nan_locations():
    model, _ = hip_like()
    m = surface_metrics(model.evaluate(translation([0, 0, -0.5])).b)
    assert m.contact_area_mm2 == 0 and m.peak_pressure_MPa == 0
    assert np.all(np.isnan(m.center_of_pressure_mm))
    assert m.to_dict()["center_of_pressure_mm"] == [None, None, None]


@pytest.mark.parametrize("tilt_deg", [25.0, 35.0])
def test_facing_rule_keeps_pairs_within_the_angle_and_drops_steeper_ones(tilt_deg):
    """``max_normal_angle_deg``: a rigid plane tilted by θ cuts 0.2 mm into a 2 mm layer. Within the angle
    (θ 25° < 30°) every hit is kept — the same pressures as the default (90°) to the bit; beyond it
    (35°) no face is in contact, where the default presses the oblique rays. (30°, not 45°: a rule
    written with sin for cos would pass at 45°.)"""
    from articular.errors import InputError
    from articular.geometry.primitives import plane_grid

    layer = plane_grid(20.0, 20)
    wall = plane_grid(20.0, 20).flipped().transformed(translation([0, 0, -0.2]) @ rotation_matrix([1, 0, 0], np.radians(tilt_deg)))
    kw = dict(layer_a=None, layer_b=Layer(2.0, 10.0, 0.45))
    default = ElasticFoundation(wall, layer, **kw).evaluate(warn=False)
    facing = ElasticFoundation(wall, layer, max_normal_angle_deg=30.0, **kw).evaluate(warn=False)
    assert np.linalg.norm(default.b.force_N) > 1.0
    if tilt_deg < 30:
        np.testing.assert_array_equal(facing.b.pressure_MPa, default.b.pressure_MPa)
    else:
        assert not facing.b.in_contact.any() and not facing.a.in_contact.any()
    for bad in (0.0, 91.0, float("nan")):
        with pytest.raises(InputError, match=r"max_normal_angle_deg \(--max-normal-angle\): must lie in \(0, 90\]"):
            ElasticFoundation(wall, layer, max_normal_angle_deg=bad, **kw)
