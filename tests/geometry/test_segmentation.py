"""Label map → surface: closed-form volumes and radii on voxelised spheres with a rotated,
anisotropic affine (0.4 × 0.5 × 0.7 mm), orientation under mirrored affines, decimation,
component handling, the volume guarantee, and the real knee.

Tolerances. A binary mask places the iso-surface half-way between an inside and an outside
voxel centre, so each boundary point is off the true surface by at most half a voxel step
(h/2 ≤ 0.35 mm here), with zero mean on a smooth surface. Volumes therefore agree with the
analytic ones to a few tenths of a percent for an 8 mm ball (we assert 1 %) and with the
voxel count to the documented 2 % guarantee; radii agree on average to ≪ h (we assert
0.05 mm) with a scatter below h/4 after smoothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from articular.errors import InputError
from articular.geometry.segmentation import (
    clean_closed_mesh,
    connected_face_components,
    edge_counts,
    extract_label,
    label_surface,
    split_pinched_vertices,
    taubin_smooth,
)
from articular.geometry.surface import Surface
from articular.io.labelmap import LabelMap

SPACING = (0.4, 0.5, 0.7)
H_MAX = max(SPACING)
CENTRE = np.array([12.0, -40.0, 85.0])
KNEE = "knee_mri/SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


def ball_map(
    radii_labels=((8.0, 5),),
    *,
    euler=(20.0, -35.0, 50.0),
    mirror=False,
    half_mm=10.0,
    centres=None,
    path=None,
) -> LabelMap:
    """Voxelised balls (label per ball, later ones painted over earlier ones) on a rotated,
    anisotropic grid centred on CENTRE."""
    M = Rotation.from_euler("xyz", euler, degrees=True).as_matrix() @ np.diag(SPACING)
    if mirror:
        M = M @ np.diag([1.0, 1.0, -1.0])  # det < 0: a left-handed index order
    shape = np.ceil(2 * half_mm / np.array(SPACING)).astype(int)
    A = np.eye(4)
    A[:3, :3] = M
    A[:3, 3] = CENTRE - M @ ((shape - 1) / 2)
    ijk = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1)
    x = ijk.reshape(-1, 3) @ M.T + A[:3, 3]
    labels = np.zeros(len(x), np.uint8)
    centres = centres or [CENTRE] * len(radii_labels)
    for (r, lab), c in zip(radii_labels, centres):
        labels[np.linalg.norm(x - c, axis=1) <= r] = lab
    return LabelMap(labels.reshape(shape), A, path, "LPS")


def _radius(surface: Surface, centre=CENTRE) -> np.ndarray:
    return np.linalg.norm(surface.vertices - centre, axis=1)


@pytest.fixture(scope="module")
def ball() -> LabelMap:
    return ball_map()


# --- closed-form checks -----------------------------------------------------------------------
def test_ball_volume_and_radius(ball):
    r = extract_label(ball, 5)
    s = r.surface
    Surface(s.vertices, s.faces, "recheck", check=True)  # no degenerate / non-manifold face
    assert s.is_closed
    assert abs(r.volume_change) < 0.02  # the documented guarantee
    assert s.volume_mm3 == pytest.approx(4 / 3 * np.pi * 8.0**3, rel=0.01)
    rad = _radius(s)
    assert rad.mean() == pytest.approx(8.0, abs=0.05)
    assert rad.std() < H_MAX / 4


@pytest.mark.parametrize("mirror", [False, True])
def test_normals_point_out_of_the_label_for_either_handedness(mirror):
    m = ball_map(mirror=mirror)
    assert (np.linalg.det(m.affine[:3, :3]) < 0) == mirror
    s = label_surface(m, 5)
    outward = np.einsum("ij,ij->i", s.centroids - CENTRE, s.face_normals)
    assert s.volume_mm3 > 0
    assert np.all(outward > 0)


def test_no_smoothing_gives_the_staircase_with_the_voxel_volume(ball):
    r = extract_label(ball, 5, smoothing_iterations=0)
    assert abs(r.marching_cubes_volume_mm3 / r.voxel_volume_mm3 - 1) < 0.01
    # iso-surface of a 0/1 mask: vertices sit half-way between voxel centres
    assert np.all(np.abs(_radius(r.surface) - 8.0) < np.linalg.norm(SPACING))


def test_decimation_hits_the_target_and_stays_closed(ball):
    r = extract_label(ball, 5, target_faces=2000)
    s = r.surface
    assert 1800 <= s.n_faces <= 2200
    assert np.all(edge_counts(s.faces) == 2)
    assert abs(r.volume_change) < 0.02
    assert abs(_radius(s).mean() - 8.0) < 0.05


def test_face_area_target_gives_the_requested_resolution(ball):
    s = label_surface(ball, 5, face_area_mm2=0.5)
    assert s.area / s.n_faces == pytest.approx(0.5, rel=0.1)


def test_label_touching_the_volume_border_is_closed():
    m = ball_map(((12.0, 3),), half_mm=10.0)  # the ball is cut by the grid
    s = label_surface(m, 3)
    assert s.is_closed
    assert s.volume_mm3 > 0


def test_keep_largest_or_all_components():
    far = CENTRE + np.array([5.5, 0, 0])
    near = CENTRE - np.array([4.0, 0, 0])
    m = ball_map(((3.0, 2), (2.0, 2)), centres=[near, far], half_mm=9.0)
    largest = extract_label(m, 2, keep="largest")
    both = extract_label(m, 2, keep="all")
    assert largest.n_components_dropped == 1
    assert largest.surface.volume_mm3 == pytest.approx(4 / 3 * np.pi * 27, rel=0.03)
    assert both.surface.volume_mm3 == pytest.approx(4 / 3 * np.pi * (27 + 8), rel=0.03)
    assert connected_face_components(both.surface.faces).max() == 1  # two components


def test_shell_keeps_its_cavity():
    m = ball_map(((8.0, 1), (5.0, 0)))  # a 3 mm shell: outer and inner sheet
    s = label_surface(m, 1)
    comp = connected_face_components(s.faces)
    assert comp.max() == 1
    assert s.volume_mm3 == pytest.approx(4 / 3 * np.pi * (8.0**3 - 5.0**3), rel=0.015)


def test_rigid_motion_of_the_grid_moves_the_surface_rigidly(ball):
    s = label_surface(ball, 5, smoothing_iterations=5)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    T[:3, 3] = [5.0, -7.0, 11.0]
    moved = LabelMap(ball.labels, T @ ball.affine, None, "LPS")
    s2 = label_surface(moved, 5, smoothing_iterations=5)
    np.testing.assert_allclose(s2.vertices, s.vertices @ T[:3, :3].T + T[:3, 3], atol=1e-9)


@settings(max_examples=6, deadline=None)
@given(euler=st.tuples(*[st.floats(-180, 180)] * 3), mirror=st.booleans())
def test_volume_is_invariant_to_grid_orientation(euler, mirror):
    m = ball_map(((6.0, 4),), euler=euler, mirror=mirror, half_mm=7.5)
    r = extract_label(m, 4, target_faces=1500)
    assert r.surface.is_closed
    assert r.surface.volume_mm3 == pytest.approx(4 / 3 * np.pi * 6.0**3, rel=0.015)


# --- errors -----------------------------------------------------------------------------------
def test_absent_label_names_label_file_and_labels_present():
    m = ball_map(((8.0, 5), (4.0, 1)), path=Path("/data/knee.nrrd"))
    with pytest.raises(InputError, match=r"knee\.nrrd: label 7 does not occur.*present: \[1, 5\]"):
        label_surface(m, 7)


def test_volume_guarantee_is_enforced(ball):
    with pytest.raises(InputError, match=r"differs by .* beyond volume_tolerance=1e-05"):
        label_surface(ball, 5, volume_tolerance=1e-5)


def test_bad_options(ball):
    with pytest.raises(InputError, match="keep: expected 'largest' or 'all'"):
        label_surface(ball, 5, keep="biggest")
    with pytest.raises(InputError, match="give at most one"):
        label_surface(ball, 5, target_faces=100, face_area_mm2=1.0)


# --- mesh helpers -----------------------------------------------------------------------------
_TET_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
_TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def test_clean_removes_fins_and_splits_pinched_vertices():
    # two tetrahedra sharing only vertex 0 (a pinch), plus a fin (a face and its reverse)
    v = np.vstack([_TET_V, -_TET_V[1:]])
    f2 = np.array([[0, 5, 6], [0, 4, 5], [0, 6, 4], [4, 6, 5]])
    fin = np.array([[1, 2, 3], [3, 2, 1]])
    f = np.vstack([_TET_F, f2, fin])
    v2, f3 = clean_closed_mesh(v, f)
    assert len(f3) == 8
    assert len(v2) == 8  # vertex 0 became two vertices
    assert np.all(edge_counts(f3) == 2)
    assert connected_face_components(f3).max() == 1


def test_split_pinched_vertices_leaves_a_manifold_alone():
    v, f = split_pinched_vertices(_TET_V, _TET_F)
    assert v is _TET_V and f is _TET_F


def test_taubin_does_not_touch_its_input(ball):
    r = extract_label(ball, 5, smoothing_iterations=0)
    v = r.surface.vertices.copy()
    out = taubin_smooth(r.surface.vertices, r.surface.faces, 5)
    np.testing.assert_array_equal(r.surface.vertices, v)
    assert not np.allclose(out, v)


# --- the real knee ----------------------------------------------------------------------------
@pytest.mark.realdata
def test_real_femoral_cartilage_surface(shared_data):
    from articular.io.labelmap import read_label_map

    m = read_label_map(shared_data / KNEE)
    r = extract_label(m, 1, target_faces=30_000)
    s = r.surface
    assert s.is_closed and s.volume_mm3 > 0
    assert 27_000 <= s.n_faces <= 33_000
    assert abs(r.volume_change) < 0.02
    assert s.volume_mm3 == pytest.approx(11_900, rel=0.02)  # README: ≈ 11.9 cm³
    assert r.voxel_volume_mm3 == pytest.approx(127_311 * m.voxel_volume_mm3)
    assert 50 < s.extent_mm < 200  # a knee in mm, not m or voxels


def test_decimations_on_two_threads_give_what_each_gives_alone():
    """fast-simplification keeps its mesh in global state: two decimations at once corrupted each other (19 of 20
    concurrent pairs before the lock; the MRI femur once lost 29 % of its volume). Run concurrently, each
    surface must come back exactly as decimated alone."""
    from concurrent.futures import ThreadPoolExecutor

    from articular.geometry.primitives import icosphere
    from articular.geometry.segmentation import decimate_closed

    spheres = [icosphere(r, 6) for r in (20.0, 35.0)]

    def run(s):
        return decimate_closed(s.vertices, s.faces, 5000)

    alone = [run(s) for s in spheres]
    with ThreadPoolExecutor(2) as pool:
        for _ in range(10):
            for (v, f), (v0, f0) in zip(pool.map(run, spheres), alone):
                np.testing.assert_array_equal(f, f0)
                np.testing.assert_array_equal(v, v0)
