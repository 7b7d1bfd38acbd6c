import numpy as np
import pytest

from articular.errors import InputError
from articular.geometry.primitives import icosphere, plane_grid, spherical_cap
from articular.geometry.surface import Surface
from articular.geometry.transforms import random_rigid


def test_sphere_area_volume_and_closure():
    s = icosphere(10.0, 5)
    assert s.is_closed
    assert s.area == pytest.approx(4 * np.pi * 100, rel=2e-3)
    assert s.volume_mm3 == pytest.approx(4 / 3 * np.pi * 1000, rel=3e-3)


def test_rigid_transform_preserves_area_volume_and_moves_normals():
    s = icosphere(10.0, 3)
    T = random_rigid(4)
    m = s.transformed(T)
    assert m.area == pytest.approx(s.area, rel=1e-12)
    assert m.volume_mm3 == pytest.approx(s.volume_mm3, rel=1e-10)
    np.testing.assert_allclose(m.face_normals, s.face_normals @ T[:3, :3].T, atol=1e-12)


def test_cap_normals_and_flip():
    cap = spherical_cap(20, 60, 10)
    assert np.all(np.einsum("ij,ij->i", cap.face_normals, cap.centroids) > 0)
    inward = spherical_cap(20, 60, 10, inward=True)
    assert np.all(np.einsum("ij,ij->i", inward.face_normals, inward.centroids) < 0)
    np.testing.assert_allclose(cap.flipped().face_normals, -cap.face_normals, atol=1e-12)


def test_bad_arrays_are_named():
    with pytest.raises(InputError, match="vertices: expected an array of shape"):
        Surface(np.zeros((3, 2)), [[0, 1, 2]], "x")
    with pytest.raises(InputError, match="face indices must lie"):
        Surface(np.eye(3), [[0, 1, 3]], "x")
    with pytest.raises(InputError, match="NaN"):
        Surface(np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), [[0, 1, 2]], "x")
    with pytest.raises(InputError, match="degenerate"):
        Surface(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float), [[0, 1, 2]], "x")


def test_submesh_keeps_only_selected_faces():
    p = plane_grid(10, 4)
    half = p.submesh(p.centroids[:, 0] > 0)
    assert half.n_faces == p.n_faces // 2
    assert half.area == pytest.approx(p.area / 2)
