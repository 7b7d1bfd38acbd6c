"""Label maps: NRRD and NIfTI round trips, the affine and frame, and every rejected input."""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

import nibabel
import nrrd
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from articular.errors import InputError
from articular.io.labelmap import LabelMap, read_label_map

KNEE = "knee_mri/SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


def _affine(spacing=(0.4, 0.5, 0.7), euler=(20, -35, 50), origin=(12.0, -40.0, 85.0)):
    A = np.eye(4)
    A[:3, :3] = Rotation.from_euler("xyz", euler, degrees=True).as_matrix() @ np.diag(spacing)
    A[:3, 3] = origin
    return A


def _labels(shape=(7, 6, 5), seed=0):
    return np.random.default_rng(seed).integers(0, 4, size=shape).astype(np.uint8)


def _write_nrrd(path: Path, labels: np.ndarray, A: np.ndarray, **extra) -> None:
    header = {
        "space": "left-posterior-superior",
        "space directions": A[:3, :3].T,  # one row per array axis
        "space origin": A[:3, 3],
        "kinds": ["domain"] * 3,
    }
    header.update(extra)
    nrrd.write(str(path), labels, header)


# --- round trips ------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".nrrd", ".nhdr"])
def test_nrrd_round_trip_keeps_labels_affine_and_lps(tmp_path, suffix):
    labels, A = _labels(), _affine()
    path = tmp_path / f"seg{suffix}"
    _write_nrrd(path, labels, A)
    m = read_label_map(path)
    np.testing.assert_array_equal(m.labels, labels)
    np.testing.assert_allclose(m.affine, A, atol=1e-12)
    assert m.frame == "LPS"
    assert m.path == path
    np.testing.assert_allclose(m.spacing_mm, [0.4, 0.5, 0.7])
    assert m.voxel_volume_mm3 == pytest.approx(0.4 * 0.5 * 0.7)


@pytest.mark.parametrize("suffix", [".nii", ".nii.gz"])
def test_nifti_round_trip_keeps_labels_and_ras_affine(tmp_path, suffix):
    labels, A = _labels(), _affine()
    path = tmp_path / f"seg{suffix}"
    nibabel.save(nibabel.Nifti1Image(labels, A), str(path))
    m = read_label_map(path)
    np.testing.assert_array_equal(m.labels, labels)
    np.testing.assert_allclose(m.affine, A, atol=1e-5)  # NIfTI stores the sform in float32
    assert m.frame == "RAS"


def test_nifti_in_metres_is_converted_to_mm(tmp_path):
    A = _affine(spacing=(0.0004, 0.0005, 0.0007), origin=(0.012, -0.04, 0.085))
    img = nibabel.Nifti1Image(_labels(), A)
    img.header.set_xyzt_units("meter")
    path = tmp_path / "seg.nii.gz"
    nibabel.save(img, str(path))
    np.testing.assert_allclose(read_label_map(path).affine, _affine(), atol=1e-4)


def test_voxel_index_maps_to_the_affine_point(tmp_path):
    A = _affine()
    labels = np.zeros((5, 5, 5), np.uint8)
    labels[1, 2, 3] = 9
    path = tmp_path / "one.nrrd"
    _write_nrrd(path, labels, A)
    m = read_label_map(path)
    ijk = np.argwhere(m.labels == 9)
    np.testing.assert_allclose(m.index_to_mm(ijk)[0], A[:3, :3] @ [1, 2, 3] + A[:3, 3])


def test_cropped_map_keeps_physical_positions():
    A = _affine()
    m = LabelMap(_labels((9, 8, 7)), A)
    sub = m.cropped([2, 1, 3], [7, 8, 6])
    assert sub.labels.shape == (5, 7, 3)
    np.testing.assert_array_equal(sub.labels, m.labels[2:7, 1:8, 3:6])
    np.testing.assert_allclose(sub.index_to_mm([[0, 0, 0]]), m.index_to_mm([[2, 1, 3]]))


@settings(max_examples=15, deadline=None)
@given(
    shape=st.tuples(*[st.integers(2, 6)] * 3),
    spacing=st.tuples(*[st.floats(0.05, 3.0)] * 3),
    euler=st.tuples(*[st.floats(-180, 180)] * 3),
    origin=st.tuples(*[st.floats(-500, 500)] * 3),
    fmt=st.sampled_from([".nrrd", ".nii.gz"]),
    seed=st.integers(0, 2**16),
)
def test_round_trip_property(shape, spacing, euler, origin, fmt, seed):
    labels, A = _labels(shape, seed), _affine(spacing, euler, origin)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"seg{fmt}"
        if fmt == ".nrrd":
            _write_nrrd(path, labels, A)
        else:
            nibabel.save(nibabel.Nifti1Image(labels, A), str(path))
        m = read_label_map(path)
    np.testing.assert_array_equal(m.labels, labels)
    np.testing.assert_allclose(m.affine, A, rtol=1e-5, atol=1e-4)


def test_float_labels_that_are_whole_numbers_are_accepted(tmp_path):
    path = tmp_path / "float.nrrd"
    _write_nrrd(path, _labels().astype(np.float32), _affine())
    m = read_label_map(path)
    assert m.labels.dtype.kind == "i"
    np.testing.assert_array_equal(m.labels, _labels())


def test_nrrd_without_space_directions_uses_spacings_and_warns(tmp_path, caplog):
    path = tmp_path / "plain.nrrd"
    nrrd.write(str(path), _labels(), {"spacings": [0.4, 0.5, 0.7]})
    with caplog.at_level(logging.WARNING, logger="articular.io.labelmap"):
        m = read_label_map(path)
    np.testing.assert_allclose(m.affine, np.diag([0.4, 0.5, 0.7, 1.0]))
    assert "no 'space directions'" in caplog.text


# --- rejected input ---------------------------------------------------------------------------
def test_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.nrrd: label map file not found"):
        read_label_map(tmp_path / "nope.nrrd")


def test_unknown_suffix(tmp_path):
    path = tmp_path / "seg.mha"
    path.write_bytes(b"x")
    with pytest.raises(InputError, match=r"unknown label-map suffix '\.mha'.*\.nrrd, \.nhdr"):
        read_label_map(path)


def test_corrupt_file(tmp_path):
    path = tmp_path / "bad.nrrd"
    path.write_text("not a nrrd file")
    with pytest.raises(InputError, match="could not be read as NRRD"):
        read_label_map(path)


def test_non_3d_data(tmp_path):
    path = tmp_path / "flat.nrrd"
    nrrd.write(str(path), np.zeros((4, 5), np.uint8), {"spacings": [1.0, 1.0]})
    with pytest.raises(InputError, match=r"expected a 3-D label volume, got 2-D data of shape \(4, 5\)"):
        read_label_map(path)


def test_4d_nifti_with_one_frame_is_squeezed_but_two_frames_rejected(tmp_path):
    ok, bad = tmp_path / "ok.nii", tmp_path / "bad.nii"
    nibabel.save(nibabel.Nifti1Image(_labels()[..., None], _affine()), str(ok))
    nibabel.save(nibabel.Nifti1Image(np.stack([_labels()] * 2, -1), _affine()), str(bad))
    assert read_label_map(ok).labels.shape == (7, 6, 5)
    with pytest.raises(InputError, match="got 4-D data"):
        read_label_map(bad)


def test_non_integer_labels(tmp_path):
    path = tmp_path / "intensity.nii.gz"
    data = np.random.default_rng(1).random((4, 4, 4)).astype(np.float32)
    nibabel.save(nibabel.Nifti1Image(data, _affine()), str(path))
    with pytest.raises(InputError, match="label values must be whole numbers.*intensity image"):
        read_label_map(path)


def test_nrrd_without_any_geometry(tmp_path):
    path = tmp_path / "nogeom.nrrd"
    nrrd.write(str(path), _labels())
    with pytest.raises(InputError, match="neither 'space directions' nor 'spacings'"):
        read_label_map(path)


def test_labelmap_rejects_float_labels_in_memory():
    with pytest.raises(InputError, match="labels must be integers"):
        LabelMap(np.zeros((2, 2, 2)), np.eye(4))


# --- the real knee ----------------------------------------------------------------------------
@pytest.mark.realdata
def test_real_knee_label_map(shared_data):
    m = read_label_map(shared_data / KNEE)
    assert m.labels.shape == (384, 384, 160)
    assert m.frame == "LPS"
    np.testing.assert_allclose(m.spacing_mm, [0.3646, 0.3646, 0.70], atol=1e-3)
    assert m.present_labels() == list(range(1, 11))
    assert np.count_nonzero(m.labels == 1) == 127_311  # README table
