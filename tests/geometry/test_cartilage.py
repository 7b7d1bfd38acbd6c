"""Cartilage layers and thickness: closed forms on parametric surfaces, a voxelised bone ball
with a cartilage shell / cap (0.4 × 0.5 × 0.7 mm rotated grid), the variants, and the real knee.

Tolerances on voxelised shells. Each of the two boundaries of the layer is off the true sphere
by at most half a voxel step (h/2 ≤ 0.35 mm), with zero mean; the ray along a face normal
that is tilted by θ from the radial direction is longer by ≈ θ²·R_out·h/(2R_in), which after
Taubin smoothing (θ_rms ≈ 10°) biases the mean thickness by a few hundredths of a mm. We
assert |mean − 2.5 mm| < 0.15·h_max (0.105 mm) and a 95th percentile of the per-face error
below h_max/2 (0.35 mm).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from articular.errors import InputError
from articular.geometry.cartilage import (
    closest_point_on_triangles,
    fill_missing_thickness,
    nearest_on_surface,
    offset_surface,
    split_layers,
    thickness_from_surface,
    transplant_cartilage,
    uniform_cartilage,
    uniform_thickness,
)
from articular.geometry.primitives import icosphere, plane_grid
from articular.geometry.segmentation import label_surface
from articular.geometry.surface import Surface
from articular.io.labelmap import LabelMap

SPACING = (0.4, 0.5, 0.7)
H_MAX = max(SPACING)
CENTRE = np.array([12.0, -40.0, 85.0])
R_BONE, R_CART = 8.0, 10.5
KNEE = "knee_mri/SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


def shell_map(cap_deg: float | None = None) -> LabelMap:
    """Bone ball (label 5, R = 8 mm) under a cartilage shell (label 1, to R = 10.5 mm), the
    shell optionally limited to a cap of half-angle ``cap_deg`` about +z."""
    M = Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix() @ np.diag(SPACING)
    shape = np.ceil(26.0 / np.array(SPACING)).astype(int)
    A = np.eye(4)
    A[:3, :3] = M
    A[:3, 3] = CENTRE - M @ ((shape - 1) / 2)
    ijk = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1)
    x = ijk.reshape(-1, 3) @ M.T + A[:3, 3] - CENTRE
    r = np.linalg.norm(x, axis=1)
    labels = np.zeros(len(x), np.uint8)
    labels[r <= R_BONE] = 5
    shell = (r > R_BONE) & (r <= R_CART)
    if cap_deg is not None:
        shell &= x[:, 2] >= r * np.cos(np.radians(cap_deg))
    labels[shell] = 1
    return LabelMap(labels.reshape(shape), A, None, "LPS")


@pytest.fixture(scope="module")
def shell():
    m = shell_map()
    return label_surface(m, 1), label_surface(m, 5)


@pytest.fixture(scope="module")
def cap():
    m = shell_map(cap_deg=60.0)
    return label_surface(m, 1), label_surface(m, 5)


# --- split ------------------------------------------------------------------------------------
def test_split_shell_into_outer_articular_and_inner_subchondral(shell):
    cart, bone = shell
    layers = split_layers(cart, bone)
    art, sub = layers.articular, layers.subchondral
    assert art.n_faces + sub.n_faces == cart.n_faces  # here each side is a whole sphere
    np.testing.assert_allclose(np.linalg.norm(art.centroids - CENTRE, axis=1), R_CART, atol=H_MAX)
    np.testing.assert_allclose(np.linalg.norm(sub.centroids - CENTRE, axis=1), R_BONE, atol=H_MAX)
    # both point away from the bone: articular towards the joint, subchondral out of the bone
    for s in (art, sub):
        assert np.all(np.einsum("ij,ij->i", s.centroids - CENTRE, s.face_normals) > 0)
    assert art.area == pytest.approx(4 * np.pi * R_CART**2, rel=0.02)


def test_split_cap_keeps_one_articular_patch(cap):
    cart, bone = cap
    layers = split_layers(cart, bone)
    from articular.geometry.segmentation import connected_face_components

    assert connected_face_components(layers.articular.faces).max() == 0
    assert connected_face_components(layers.subchondral.faces).max() == 0
    # bonded area = the 60° cap of the bone sphere, 2πR²(1 − cos 60°) = πR², plus the rounded
    # foot of the steep rim wall: a band up to two voxel steps high around the rim circle
    rim_band = 2 * np.pi * R_BONE * np.sin(np.radians(60)) * 2 * H_MAX
    assert np.pi * R_BONE**2 * 0.98 < layers.subchondral.area < np.pi * R_BONE**2 + rim_band
    narrow = split_layers(cart, bone, max_facing_angle_deg=60)
    assert narrow.subchondral.area == pytest.approx(np.pi * R_BONE**2, rel=0.04)


def test_split_is_invariant_under_rigid_motion(cap):
    cart, bone = cap
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.4, 0.1, -0.7]).as_matrix()
    T[:3, 3] = [30.0, -5.0, 2.0]
    a = split_layers(cart, bone)
    b = split_layers(cart.transformed(T), bone.transformed(T))
    np.testing.assert_array_equal(a.is_articular, b.is_articular)


def test_split_rejects_open_cartilage_and_far_bone(cap):
    cart, bone = cap
    layers = split_layers(cart, bone)
    with pytest.raises(InputError, match="must be closed"):
        split_layers(layers.articular, bone)
    T = np.eye(4)
    T[:3, 3] = [100.0, 0, 0]
    with pytest.raises(InputError, match=r"no face lies within contact_distance_mm=.*same frame"):
        split_layers(cart, bone.transformed(T))


def test_split_flips_inward_oriented_inputs(shell):
    cart, bone = shell
    a = split_layers(cart, bone)
    b = split_layers(cart.flipped(), bone.flipped())
    np.testing.assert_array_equal(a.is_articular, b.is_articular)


# --- thickness: closed forms ------------------------------------------------------------------
def test_concentric_spheres_thickness():
    outer, inner = icosphere(10.0, 4), icosphere(7.5, 4)
    t = thickness_from_surface(outer, inner)
    # faceting: face centroids lie inside the sphere by the sagitta (< 0.02 mm here)
    np.testing.assert_allclose(t.thickness_mm, 2.5, atol=0.03)
    assert t.n_missing == 0 and t.n_clamped == 0 and not np.any(np.isnan(t.thickness_mm))


def test_plane_over_plane_with_clamps_and_misses():
    art = plane_grid(20.0, 20, name="articular")
    t = thickness_from_surface(art, plane_grid(20.0, 20, z_mm=-2.0))
    np.testing.assert_allclose(t.thickness_mm, 2.0, atol=1e-9)
    thin = thickness_from_surface(art, plane_grid(20.0, 20, z_mm=-0.05))
    assert np.all(thin.clamped) and np.allclose(thin.thickness_mm, 0.1)
    np.testing.assert_allclose(thin.measured_mm, 0.05, atol=1e-9)
    thick = thickness_from_surface(art, plane_grid(20.0, 20, z_mm=-12.0))
    assert np.all(thick.clamped) and np.allclose(thick.thickness_mm, 10.0)
    # a smaller bone: the faces beyond it miss and are filled from their nearest neighbour
    small = thickness_from_surface(art, plane_grid(10.0, 10, z_mm=-2.0))
    assert 0.6 < small.missing_fraction < 0.8
    assert np.isnan(small.measured_mm[small.missing]).all()
    np.testing.assert_allclose(small.thickness_mm, 2.0, atol=1e-9)


def test_target_with_inward_normals_is_rejected():
    art = plane_grid(10.0, 10)
    with pytest.raises(InputError, match=r"hit the back of it.*flipped\(\)"):
        thickness_from_surface(art, plane_grid(10.0, 10, z_mm=-2.0).flipped())
    with pytest.raises(InputError, match="no ray along the inward normal hit"):
        thickness_from_surface(art, plane_grid(10.0, 10, z_mm=+2.0))


def test_fill_missing_nearest_and_mean():
    c = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0], [6, 0, 0]])
    h = np.array([1.0, np.nan, 3.0, np.nan])
    miss = np.isnan(h)
    np.testing.assert_allclose(fill_missing_thickness(c, h, miss), [1, 1, 3, 3])
    np.testing.assert_allclose(
        fill_missing_thickness(c, h, miss, areas_mm2=[1, 1, 3, 1], method="mean"),
        [1, 2.5, 3, 2.5],
    )
    with pytest.raises(InputError, match="every face is missing"):
        fill_missing_thickness(c, h, np.ones(4, bool))


# --- thickness: voxelised shell ---------------------------------------------------------------
def test_voxelised_shell_thickness_is_recovered(shell):
    cart, bone = shell
    layers = split_layers(cart, bone)
    t = thickness_from_surface(layers.articular, layers.subchondral)
    err = t.thickness_mm - (R_CART - R_BONE)
    assert t.n_missing == 0
    assert abs(t.mean_mm - 2.5) < 0.15 * H_MAX
    assert np.percentile(np.abs(err), 95) < H_MAX / 2
    # against the bone instead of the subchondral sheet: the same within a tenth of a voxel
    tb = thickness_from_surface(layers.articular, bone)
    assert abs(tb.mean_mm - t.mean_mm) < 0.1 * H_MAX


def test_voxelised_cap_thickness_away_from_the_rim(cap):
    cart, bone = cap
    layers = split_layers(cart, bone)
    t = thickness_from_surface(layers.articular, layers.subchondral)
    c = layers.articular.centroids - CENTRE
    polar = np.degrees(np.arccos(c[:, 2] / np.linalg.norm(c, axis=1)))
    inner = polar < 50  # a voxel row or more away from the 60° rim
    assert np.count_nonzero(t.missing & inner) == 0
    assert abs(np.average(t.thickness_mm[inner], weights=t.areas_mm2[inner]) - 2.5) < 0.15 * H_MAX
    # the rim wall (normals tangent to the bone) is where rays miss; still no NaN anywhere
    assert t.missing_area_fraction < 0.35
    assert np.all(np.isfinite(t.thickness_mm))


# --- variants ---------------------------------------------------------------------------------
def test_uniform_thickness_is_the_area_weighted_mean():
    h = np.array([1.0, 2.0, 4.0])
    a = np.array([1.0, 1.0, 2.0])
    np.testing.assert_allclose(uniform_thickness(h, areas_mm2=a), [2.75] * 3)
    with pytest.raises(InputError, match="areas_mm2: required"):
        uniform_thickness(h)


def test_uniform_cartilage_both_constructions():
    outer, inner = icosphere(10.0, 4), icosphere(7.0, 4)
    # a non-uniform layer: shift the bone so the thickness varies from 2 to 4 mm
    inner = inner.transformed(np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1.0], [0, 0, 0, 1]]))
    t = thickness_from_surface(outer, inner)
    assert t.thickness_mm.min() < 2.3 and t.thickness_mm.max() > 3.7
    keep = uniform_cartilage(outer, t)
    assert keep.articular is outer
    assert np.ptp(keep.thickness_mm) == 0 and keep.mean_mm == pytest.approx(t.mean_mm)
    back = thickness_from_surface(outer, keep.subchondral)
    np.testing.assert_allclose(back.thickness_mm, keep.mean_mm, atol=0.05)
    loft = uniform_cartilage(outer, t, subchondral=inner)
    assert loft.subchondral is inner
    again = thickness_from_surface(loft.articular, inner)
    np.testing.assert_allclose(again.thickness_mm, loft.mean_mm, atol=0.05)


def test_offset_of_a_sphere_changes_its_radius():
    s = icosphere(5.0, 3)
    r = np.linalg.norm(offset_surface(s, 1.5).vertices, axis=1)
    np.testing.assert_allclose(r, 6.5, atol=1e-4)  # vertex normals of a faceted sphere


def _bumpy_patch() -> tuple[Surface, np.ndarray]:
    p = plane_grid(30.0, 30, jitter=0.2, seed=3)
    x, y = p.vertices[:, 0], p.vertices[:, 1]
    z = 3 * np.sin(x / 6) + 0.02 * x * y + 1.5 * np.cos(y / 5)
    s = Surface(np.column_stack([x, y, z]), p.faces, "source")
    c = s.centroids
    return s, 2.0 + 0.6 * np.sin(c[:, 1] / 4) + 0.3 * c[:, 0] / 15


def test_transplant_with_known_pose_is_exact():
    src, h = _bumpy_patch()
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.05, -0.08, 0.1]).as_matrix()
    T[:3, 3] = [40.0, -3.0, 7.0]
    out = transplant_cartilage(src, h, src.transformed(T), pose=T, icp=False)
    np.testing.assert_allclose(out.thickness_mm, h, atol=1e-9)
    assert out.rms_mm < 1e-9 and out.n_unmatched == 0


@settings(max_examples=5, deadline=None)
@given(
    rotvec=st.tuples(*[st.floats(-0.08, 0.08)] * 3),
    shift=st.tuples(*[st.floats(-3.0, 3.0)] * 3),
)
def test_transplant_icp_recovers_a_small_rigid_motion(rotvec, shift):
    src, h = _bumpy_patch()
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = shift
    out = transplant_cartilage(src, h, src.transformed(T))
    np.testing.assert_allclose(out.pose, T, atol=1e-3)
    assert out.rms_mm < 1e-3
    np.testing.assert_allclose(out.thickness_mm, h, atol=1e-6)


def test_transplant_checks_sizes():
    src, h = _bumpy_patch()
    with pytest.raises(InputError, match="source_thickness: has 3 values"):
        transplant_cartilage(src, h[:3], src)


# --- geometry helpers -------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_closest_point_on_triangle_beats_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    tri = rng.normal(size=(1, 3, 3))
    p = rng.normal(size=(1, 3)) * 2
    q = closest_point_on_triangles(p, tri)[0]
    w = rng.dirichlet(np.ones(3), size=4000)
    samples = w @ tri[0]
    d_samples = np.linalg.norm(samples - p, axis=1).min()
    bary = np.linalg.lstsq(np.vstack([tri[0].T, np.ones(3)]), np.r_[q, 1], rcond=None)[0]
    assert np.all(bary > -1e-9)  # q lies on the triangle
    assert np.linalg.norm(q - p[0]) <= d_samples + 1e-12


def test_nearest_on_surface_of_a_sphere():
    s = icosphere(10.0, 4)
    pts = np.array([[0, 0, 12.0], [0, 13.0, 0], [-9.0, 0, 0]])
    d, n = nearest_on_surface(pts, s)
    np.testing.assert_allclose(d, [2.0, 3.0, 1.0], atol=0.02)
    np.testing.assert_allclose(np.abs(n.max(axis=1) + n.min(axis=1)), 1.0, atol=0.05)


# --- the real knee ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def knee(shared_data):
    from articular.geometry.knee import knee_from_label_map

    return knee_from_label_map(shared_data / KNEE, target_faces=30_000)


@pytest.mark.realdata
def test_real_knee_surfaces_and_thickness(knee):
    fem, tib = knee.femoral, knee.tibial
    # surfaces in mm of the right size: articular areas of a few thousand mm²
    assert 3_000 < fem.area < 10_000 and 1_000 < tib.area < 4_000
    assert 10_000 < fem.n_faces < 20_000  # about half of the 30 k closed-surface faces
    for s in (fem, tib):
        Surface(s.vertices, s.faces, "recheck", check=True)
    # physiological thickness (SPEC §3: knee 1.5–3 mm): area-weighted means in [1.5, 3.0] mm
    assert 1.5 < knee.femoral_thickness.mean_mm < 3.0
    for name in ("medial", "lateral"):
        m = knee.compartment_mask(name)
        th = knee.tibial_thickness
        assert 1.5 < np.average(th.thickness_mm[m], weights=th.areas_mm2[m]) < 3.0
    # median within the physiological range too; few faces without a measurement
    assert 1.5 < np.median(knee.femoral_thickness.thickness_mm) < 3.0
    assert knee.femoral_thickness.missing_fraction < 0.03
    assert knee.tibial_thickness.missing_fraction < 0.05
    assert not np.any(np.isnan(knee.femoral_thickness.thickness_mm))


@pytest.mark.realdata
def test_real_knee_directions_and_compartments(knee):
    # LPS, right knee: medial is +x (towards the patient's left); the fibula decided it
    assert knee.frame == "LPS"
    assert (knee.medial_label, knee.lateral_label) == (2, 3)
    assert knee.medial[0] > 0.9
    assert np.degrees(np.arccos(knee.superior[2])) < 15  # near the image's superior axis
    # articular normals face each other: tibial plateau up, distal femoral condyles down
    def angle_deg(normals, areas, direction):
        n = np.average(normals, axis=0, weights=areas)
        return np.degrees(np.arccos(n @ direction / np.linalg.norm(n)))

    assert angle_deg(knee.tibial.face_normals, knee.tibial.areas, knee.superior) < 15
    height = knee.femoral.centroids @ knee.superior
    distal = height < height.min() + 3.0  # the lowest 3 mm of the condyles
    fem = knee.femoral
    assert angle_deg(fem.face_normals[distal], fem.areas[distal], -knee.superior) < 15
    assert set(np.unique(knee.tibial_compartment)) == {"medial", "lateral"}


@pytest.mark.realdata
def test_real_generic_cartilage_from_a_moved_copy(knee):
    # another "subject": the same femoral cartilage moved rigidly; ICP must undo the motion
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.03, -0.05, 0.04]).as_matrix()
    T[:3, 3] = [2.0, -1.5, 1.0]
    src = knee.femoral.transformed(np.linalg.inv(T))
    out = transplant_cartilage(src, knee.femoral_thickness, knee.femoral)
    assert out.rms_mm < 0.05
    np.testing.assert_allclose(out.pose, T, atol=1e-2)
    np.testing.assert_allclose(out.thickness_mm, knee.femoral_thickness.thickness_mm, atol=1e-6)


# --- knee assembly on a synthetic knee --------------------------------------------------------
def synthetic_knee_map() -> LabelMap:
    """Femur ball (5) over a tibia ball (6), 2.5 mm femoral cartilage cap (1) facing down, 2 mm
    tibial cartilage cap facing up split at x = 0 into label 2 (+x) and 3 (−x), a fibula (8)
    on the −x side: label 3 is lateral. Rotated anisotropic grid, LPS-like."""
    M = Rotation.from_euler("xyz", [4, -6, 8], degrees=True).as_matrix() @ np.diag(SPACING)
    shape = np.ceil(np.array([36.0, 30.0, 52.0]) / np.array(SPACING)).astype(int)
    A = np.eye(4)
    A[:3, :3] = M
    A[:3, 3] = CENTRE - M @ ((shape - 1) / 2)
    ijk = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1)
    x = ijk.reshape(-1, 3) @ M.T + A[:3, 3] - CENTRE
    labels = np.zeros(len(x), np.uint8)
    fem_c, tib_c = np.array([0, 0, 10.6]), np.array([0, 0, -10.6])
    for c, bone, cart, thick, down in [(fem_c, 5, 1, 2.5, True), (tib_c, 6, 2, 2.0, False)]:
        d = x - c
        r = np.linalg.norm(d, axis=1)
        labels[r <= 8.0] = bone
        axial = -d[:, 2] if down else d[:, 2]
        layer = (r > 8.0) & (r <= 8.0 + thick) & (axial >= r * np.cos(np.radians(45)))
        labels[layer] = cart
    labels[(labels == 2) & (x[:, 0] < 0)] = 3
    labels[np.linalg.norm(x - [-7.0, 0, -16.0], axis=1) <= 2.5] = 8
    return LabelMap(labels.reshape(shape), A, None, "LPS")


def test_knee_from_a_synthetic_label_map():
    from articular.geometry.knee import knee_from_label_map

    knee = knee_from_label_map(synthetic_knee_map(), target_faces=6000)
    assert (knee.medial_label, knee.lateral_label) == (2, 3)
    np.testing.assert_allclose(knee.superior, [0, 0, 1], atol=0.02)
    np.testing.assert_allclose(knee.medial, [1, 0, 0], atol=0.05)
    assert knee.tibial.n_faces == len(knee.tibial_compartment) == knee.tibial_thickness.n_faces
    lateral = knee.compartment_mask("lateral")
    assert np.all(knee.tibial.centroids[lateral, 0] < CENTRE[0] + 0.5)
    # thickness on the faces that face the joint (not the steep rims and the x = 0 cut walls
    # between the two compartments, whose rays run sideways through the layer)
    for surface, t, h, sign in [(knee.tibial, knee.tibial_thickness, 2.0, 1),
                                (knee.femoral, knee.femoral_thickness, 2.5, -1)]:
        top = (sign * surface.face_normals @ knee.superior > np.cos(np.radians(30))) & ~t.missing
        assert abs(np.average(t.thickness_mm[top], weights=t.areas_mm2[top]) - h) < 0.15 * H_MAX


def test_knee_reports_missing_labels():
    from articular.geometry.knee import knee_from_label_map

    m = shell_map()
    with pytest.raises(InputError, match=r"label\(s\) \[2, 3, 6, 8\] not in the label map.*\[1, 5\]"):
        knee_from_label_map(m)
