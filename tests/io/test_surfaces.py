"""Surface readers: formats, units, repair and the messages users see."""

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from articular.errors import InputError, UnitsError
from articular.geometry.primitives import icosphere, spherical_cap
from articular.io.surfaces import read_surface, write_vtp


@pytest.fixture(scope="module")
def cap():
    return spherical_cap(20.0, 40.0, 12)


@pytest.mark.parametrize("suffix, kw", [(".stl", {"file_type": "stl"}), (".stl", {"file_type": "stl_ascii"}), (".ply", {}), (".obj", {})])
def test_trimesh_formats_round_trip(tmp_path, cap, suffix, kw):
    path = tmp_path / f"cap{suffix}"
    cap.to_trimesh().export(path, **kw)
    s = read_surface(path)
    assert s.n_faces == cap.n_faces
    assert s.area == pytest.approx(cap.area, rel=1e-5)
    assert not s.is_closed


def test_vtk_and_vtp(tmp_path, cap):
    import meshio

    meshio.write(tmp_path / "cap.vtk", meshio.Mesh(cap.vertices, [("triangle", cap.faces)]))
    assert read_surface(tmp_path / "cap.vtk").n_faces == cap.n_faces
    p = write_vtp(tmp_path / "cap.vtp", cap, {"pressure_MPa": np.arange(cap.n_faces, dtype=float)})
    back = read_surface(p)
    np.testing.assert_allclose(back.vertices, cap.vertices)
    np.testing.assert_array_equal(back.faces, cap.faces)


def test_metres_are_converted_and_rejected_when_undeclared(tmp_path):
    path = tmp_path / "small.stl"
    icosphere(0.02, 2).to_trimesh().export(path)  # a 20 mm ball stored in metres
    s = read_surface(path, units="m")
    assert s.extent_mm == pytest.approx(2 * 0.02 * 1000 * np.sqrt(3) * 0.95, rel=0.1)
    with pytest.raises(UnitsError, match="looks like metres.*units='m'"):
        read_surface(path)


def test_millimetres_declared_as_metres_are_rejected(tmp_path):
    path = tmp_path / "mm.stl"
    icosphere(20.0, 2).to_trimesh().export(path)
    with pytest.raises(UnitsError, match="looks like millimetres"):
        read_surface(path, units="m")


def test_degenerate_and_duplicate_faces_error_or_repair(tmp_path, cap):
    faces = np.vstack([cap.faces, [[0, 0, 1]], cap.faces[:1]])
    mesh = trimesh.Trimesh(cap.vertices, faces, process=False)
    path = tmp_path / "bad.ply"
    mesh.export(path)
    with pytest.raises(InputError, match="degenerate"):
        read_surface(path)
    fixed = read_surface(path, repair=True)
    assert fixed.n_faces == cap.n_faces


def test_non_manifold_edge_is_named(tmp_path):
    v = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, -10, 0], [0, 0, 10]], float)
    f = np.array([[0, 1, 2], [0, 3, 1], [0, 1, 4]])  # edge 0-1 used three times
    path = tmp_path / "fan.obj"
    trimesh.Trimesh(v, f, process=False).export(path)
    with pytest.raises(InputError, match="non-manifold edge"):
        read_surface(path)


def test_missing_unknown_and_garbage_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_surface(tmp_path / "nope.stl")
    (tmp_path / "x.step").write_text("ISO-10303-21;")
    with pytest.raises(InputError, match="unknown surface format"):
        read_surface(tmp_path / "x.step")
    (tmp_path / "g.vtp").write_text("not xml")
    with pytest.raises(InputError, match="g.vtp"):
        read_surface(tmp_path / "g.vtp")


@settings(max_examples=25, deadline=None)
@given(scale=st.floats(5.0, 500.0), seed=st.integers(0, 10_000))
def test_binary_stl_round_trip_preserves_geometry(tmp_path_factory, scale, seed):
    """Property: any well-formed mm surface survives STL writing and reading."""
    rng = np.random.default_rng(seed)
    s = icosphere(scale, 1)
    v = s.vertices + rng.normal(0, 0.05 * scale, s.vertices.shape)
    path = tmp_path_factory.mktemp("stl") / "s.stl"
    trimesh.Trimesh(v, s.faces, process=False).export(path)
    back = read_surface(path)
    assert back.n_faces == s.n_faces
    assert back.area == pytest.approx(trimesh.Trimesh(v, s.faces).area, rel=1e-5)


def test_real_jam_meshes_in_metres(shared_data):
    for name, faces in (("lenhart2015-R-tibia-cartilage.stl", 8602), ("lenhart2015-R-patella-cartilage.stl", 6052)):
        path = shared_data / "jam_lenhart2015" / name
        s = read_surface(path, units="m")
        assert s.n_faces == faces
        assert 20.0 < s.extent_mm < 150.0
        assert not s.is_closed
        with pytest.raises(UnitsError, match=name):
            read_surface(path)
