"""EF engine against closed forms: rigid sphere on a flat layer (SPEC §5.1)."""

import numpy as np
import pytest

from articular.contact.closed_form import sphere_on_layer_contact_radius, sphere_on_layer_force
from articular.contact.ef import ElasticFoundation, Layer
from articular.contact.laws import aggregate_modulus
from articular.contact.metrics import surface_metrics
from articular.geometry.primitives import icosphere, plane_grid, spherical_cap
from articular.geometry.transforms import rotation_matrix, translation

R, H, E, NU = 20.0, 2.0, 10.0, 0.45
K = aggregate_modulus(E, NU)


def ball(n_rings: int):
    """Lower spherical cap (outward normals, facing −z) of radius R centred at the origin."""
    return spherical_cap(R, 25.0, n_rings, name="ball").transformed(rotation_matrix([1, 0, 0], np.pi))


def force_error(n_rings: int, n_grid: int, law: str, depth: float) -> float:
    plane = plane_grid(30.0, n_grid, jitter=0.3, seed=1)
    model = ElasticFoundation(ball(n_rings), plane, layer_a=None, layer_b=Layer(H, E, NU), law=law)
    st = model.evaluate(translation([0, 0, R - depth]))
    exact = sphere_on_layer_force(depth, R, H, K, law=law)
    return abs(-st.b.force_N[2] - exact) / exact


@pytest.mark.parametrize("law", ["linear", "log"])
def test_sphere_force_within_one_percent_on_refined_mesh(law):
    assert force_error(60, 120, law, 0.4) < 0.01


@pytest.mark.parametrize("law", ["linear", "log"])
def test_force_error_converges_under_refinement(law):
    """Error of the faceted, sampled contact falls at least linearly with the mesh size."""
    levels = [(15, 30), (30, 60), (60, 120)]
    errs = np.array([force_error(nr, ng, law, 0.4) for nr, ng in levels])
    h = np.array([1.0, 0.5, 0.25])
    rate = np.polyfit(np.log(h), np.log(errs), 1)[0]
    assert errs[-1] < errs[0]
    assert rate > 0.9, f"observed convergence rate {rate:.2f}, errors {errs}"


def test_paraboloid_and_exact_forms_agree_for_shallow_depth():
    d = 0.05
    a = sphere_on_layer_force(d, R, H, K, law="linear", exact=False)
    b = sphere_on_layer_force(d, R, H, K, law="linear", exact=True)
    assert a == pytest.approx(b, rel=d / R)


def test_contact_area_matches_cap_radius():
    plane = plane_grid(30.0, 160, jitter=0.3, seed=2)
    model = ElasticFoundation(ball(60), plane, layer_a=None, layer_b=Layer(H, E, NU))
    d = 0.4
    m = surface_metrics(model.evaluate(translation([0, 0, R - d])).b)
    a = sphere_on_layer_contact_radius(d, R)
    assert m.contact_area_mm2 == pytest.approx(np.pi * a**2, rel=0.02)
    assert m.peak_pressure_MPa == pytest.approx(K * d / H, rel=0.01)
    np.testing.assert_allclose(m.center_of_pressure_mm[:2], 0.0, atol=0.02)


def test_axis_aligned_sphere_over_plane_produces_force():
    """A symmetric, axis-aligned scene: rays through grid vertices and shared edges.

    (An established EF implementation returns 0 N in exactly this alignment.)
    """
    plane = plane_grid(20.0, 40)  # regular grid, no jitter: face edges through the axis
    sphere = icosphere(R, 5)  # closed, vertex exactly at the south pole
    model = ElasticFoundation(sphere, plane, layer_a=None, layer_b=Layer(H, E, NU))
    for d in (0.2, 0.5):
        st = model.evaluate(translation([0, 0, R - d]))
        exact = sphere_on_layer_force(d, R, H, K)
        # the faceted sphere (edge ≈ 1.2 mm, sagitta ≈ 0.01 mm) sits inside the true one
        assert -st.b.force_N[2] == pytest.approx(exact, rel=0.08)
        np.testing.assert_allclose(st.b.force_N[:2], 0.0, atol=1e-6 * exact)
        # every plane face inside the contact circle found the sphere
        inside = np.linalg.norm(st.b.centroids_mm[:, :2], axis=1) < 0.9 * sphere_on_layer_contact_radius(d, R)
        assert np.all(st.b.pressure_MPa[inside] > 0)


@pytest.mark.parametrize("law", ["linear", "log"])
def test_a_layer_of_two_tissues_takes_each_tissue_modulus(law):
    """One layer whose faces have two moduli (cartilage and menisci on one tibial surface): a flat
    rigid plate pressed to depth d gives p = K₁d/h (linear) or −K₁ ln(1 − d/h) on one half and the
    same with K₂ on the other — each face its own aggregate modulus, exactly (round-off)."""
    plane = plane_grid(20.0, 20)
    punch = plane_grid(40.0, 4).flipped()   # normals down, onto the layer
    left = plane.centroids[:, 0] < 0
    E_face, nu_face = np.where(left, 20.0, 10.0), np.where(left, 0.3, 0.45)
    model = ElasticFoundation(punch, plane, layer_a=None, layer_b=Layer(H, E_face, nu_face), law=law)
    st = model.evaluate(translation([0, 0, -0.3]))
    for mask, (e, nu) in ((left, (20.0, 0.3)), (~left, (10.0, 0.45))):
        k = aggregate_modulus(e, nu)
        expect = k * 0.3 / H if law == "linear" else -k * np.log(1 - 0.3 / H)
        np.testing.assert_allclose(st.b.pressure_MPa[mask], expect, rtol=1e-9)
    with pytest.raises(Exception, match="one value per face"):
        ElasticFoundation(punch, plane, layer_a=None, layer_b=Layer(H, E_face[:-1], 0.45))


@pytest.mark.parametrize("n", [1.0, 1.5, 2.0])
def test_power_law_sphere_force_matches_its_closed_form(n):
    """p = K(d/h)^n on the engine's faceted meshes against the exact cap integral; n = 1 is the linear law.
    1 % as the linear and log laws on this mesh (faceting and centroid sampling)."""
    plane = plane_grid(30.0, 120, jitter=0.3, seed=1)
    model = ElasticFoundation(ball(60), plane, layer_a=None, layer_b=Layer(H, E, NU, exponent=n), law="power")
    got = -model.evaluate(translation([0, 0, R - 0.4])).b.force_N[2]
    exact = sphere_on_layer_force(0.4, R, H, K, law="power", exponent=n)
    assert got == pytest.approx(exact, rel=0.01)
    if n == 1.0:
        assert exact == pytest.approx(sphere_on_layer_force(0.4, R, H, K), rel=1e-12)


def test_a_layer_exponent_out_of_range_or_of_the_wrong_shape_is_refused():
    from articular.errors import InputError

    plane = plane_grid(30.0, 10)
    with pytest.raises(InputError, match=r"exponent must lie in \[0.5, 3\]"):
        ElasticFoundation(ball(10), plane, layer_a=None, layer_b=Layer(H, E, NU, exponent=5.0), law="power")
    with pytest.raises(InputError, match="one value per face"):
        ElasticFoundation(ball(10), plane, layer_a=None, layer_b=Layer(H, E, NU, exponent=np.ones(3)), law="power")
