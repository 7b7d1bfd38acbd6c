"""Reading segmentation label maps (NRRD with pynrrd, NIfTI with nibabel) with their geometry.

A label map is an integer voxel grid plus the 4 × 4 affine that maps a voxel *index*
``(i, j, k)`` — the centre of that voxel — to physical millimetres,
``x_mm = affine[:3, :3] @ (i, j, k) + affine[:3, 3]``. The physical frame is the one the file
declares; it is **not converted** (``LabelMap.frame`` names it):

* NRRD: the header's ``space``. For medical NRRD files this is normally
  ``left-posterior-superior`` — **LPS**, the DICOM patient frame: +x towards the patient's
  left, +y posterior, +z superior. LPS stays LPS. The affine is built from
  ``space directions`` (one row per array axis: the step in mm of that index) and
  ``space origin`` (centre of voxel (0, 0, 0)).
* NIfTI (``.nii``, ``.nii.gz``): the image's best affine (sform, else qform), which NIfTI
  defines in **RAS+**: +x towards the patient's right, +y anterior, +z superior. Spatial units
  declared in the header (metres, micrometres) are converted to mm.

Only this module touches the files; :mod:`articular.geometry.segmentation` works on the
returned arrays.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from articular.errors import InputError

log = logging.getLogger(__name__)

#: NRRD ``space`` strings and the short frame names used in :attr:`LabelMap.frame`.
_NRRD_FRAMES = {
    "left-posterior-superior": "LPS",
    "lps": "LPS",
    "right-anterior-superior": "RAS",
    "ras": "RAS",
    "left-anterior-superior": "LAS",
    "las": "LAS",
    "scanner-xyz": "scanner-xyz",
    "3d-right-handed": "3D-right-handed",
    "3d-left-handed": "3D-left-handed",
}
_LENGTH_TO_MM = {"mm": 1.0, "m": 1000.0, "meter": 1000.0, "cm": 10.0, "um": 1e-3, "µm": 1e-3,
                 "micron": 1e-3}
SUFFIXES = (".nrrd", ".nhdr", ".nii", ".nii.gz")


@dataclass(frozen=True, eq=False)
class LabelMap:
    """An integer label volume with its voxel-index → millimetre affine.

    Parameters
    ----------
    labels : (ni, nj, nk) int ndarray
        Label of each voxel (0 is background by convention). Array axis ``a`` is index
        ``(i, j, k)[a]`` of the affine.
    affine : (4, 4) float
        Maps a voxel index (its centre) to physical mm:
        ``x_mm = affine[:3, :3] @ ijk + affine[:3, 3]``. Its determinant may be negative
        (a left-handed index order); downstream code must not assume otherwise.
    path : Path or None
        File the map was read from (used in messages).
    frame : str
        Physical frame of the affine: ``"LPS"`` (NRRD ``left-posterior-superior``: +x
        patient left, +y posterior, +z superior), ``"RAS"`` (NIfTI: +x patient right,
        +y anterior, +z superior), or the NRRD header's own ``space`` string.
    """

    labels: np.ndarray
    affine: np.ndarray
    path: Path | None = None
    frame: str = "LPS"

    def __post_init__(self) -> None:
        labels = np.asarray(self.labels)
        if labels.ndim != 3:
            raise InputError(
                f"{self.source}: expected a 3-D label volume, got {labels.ndim}-D data of shape "
                f"{labels.shape}; pass one 3-D volume"
            )
        if labels.dtype.kind not in "iub":
            raise InputError(
                f"{self.source}: labels must be integers, got dtype {labels.dtype}; convert with "
                "labels.astype(int) after checking that the values are whole numbers"
            )
        A = np.asarray(self.affine, dtype=float)
        if A.shape != (4, 4) or not np.all(np.isfinite(A)):
            raise InputError(f"{self.source}: affine must be a finite (4, 4) array, got {A.shape}")
        if abs(np.linalg.det(A[:3, :3])) <= 0:
            raise InputError(f"{self.source}: the affine's 3×3 block is singular (zero voxel size)")
        A.setflags(write=False)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "affine", A)

    @property
    def source(self) -> str:
        """The file name, or ``"label map"`` for an in-memory map (for messages)."""
        return str(self.path) if self.path is not None else "label map"

    @property
    def spacing_mm(self) -> np.ndarray:
        """(3,) float, mm: voxel step along each array axis (column norms of the affine)."""
        return np.linalg.norm(self.affine[:3, :3], axis=0)

    @property
    def voxel_volume_mm3(self) -> float:
        """Volume of one voxel (mm³): ``|det affine[:3, :3]|``."""
        return float(abs(np.linalg.det(self.affine[:3, :3])))

    def present_labels(self) -> list[int]:
        """Sorted non-zero label values that occur in the map (counted once per map: the labels
        are not changed after reading)."""
        cached = self.__dict__.get("_present")
        if cached is not None:
            return list(cached)
        labels = np.asarray(self.labels)
        if labels.dtype.kind in "ub" and labels.dtype.itemsize <= 2:   # counting is 10× faster than sorting
            values = np.flatnonzero(np.bincount(labels.ravel(order="K"), minlength=1))
        else:
            values = np.unique(labels)
        present = [int(v) for v in values if v != 0]
        object.__setattr__(self, "_present", tuple(present))
        return present

    def index_to_mm(self, ijk: np.ndarray) -> np.ndarray:
        """Map voxel indices ``(k, 3)`` (fractional allowed) to physical mm ``(k, 3)``."""
        ijk = np.asarray(ijk, dtype=float)
        return ijk @ self.affine[:3, :3].T + self.affine[:3, 3]

    def cropped(self, start: np.ndarray, stop: np.ndarray) -> "LabelMap":
        """The sub-volume ``labels[start[0]:stop[0], ...]`` with the affine moved to match.

        Parameters
        ----------
        start, stop : (3,) int
            Index bounds (clipped to the volume; ``stop`` exclusive).
        """
        shape = np.array(self.labels.shape)
        lo = np.clip(np.asarray(start, dtype=int), 0, shape)
        hi = np.clip(np.asarray(stop, dtype=int), lo, shape)
        A = self.affine.copy()
        A[:3, 3] = self.index_to_mm(lo[None])[0]
        sub = self.labels[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        return LabelMap(sub, A, self.path, self.frame)


#: Plausible voxel edge (mm): micro-CT (≈ 5 µm) to a coarse clinical CT (≈ 10 mm).
VOXEL_SIZE_MM = (0.001, 20.0)


def read_label_map(path: str | Path) -> LabelMap:
    """Read a label map from NRRD (``.nrrd``, ``.nhdr``) or NIfTI (``.nii``, ``.nii.gz``).

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    LabelMap
        Integer labels, the voxel-index → mm affine and the frame (LPS for NRRD
        ``left-posterior-superior``; RAS for NIfTI). See the module docstring.

    Raises
    ------
    InputError
        Missing file, unknown suffix, unreadable file, data that is not 3-D, labels that are
        not whole numbers, or a header without any voxel geometry.

    Notes
    -----
    An NRRD header without ``space directions`` but with ``spacings`` gives an axis-aligned
    affine (origin 0 unless ``space origin`` is present) and logs a warning; without either the
    voxel size is unknown and the file is rejected. Float-typed volumes are accepted when every
    value is a whole number. Trailing singleton axes (NIfTI ``(x, y, z, 1)``) are dropped.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(
            f"{path}: label map file not found; check the path (relative paths start from "
            f"{Path.cwd()})"
        )
    name = path.name.lower()
    if name.endswith((".nrrd", ".nhdr")):
        labels, affine, frame = _read_nrrd(path)
    elif name.endswith((".nii", ".nii.gz")):
        labels, affine, frame = _read_nifti(path)
    else:
        raise InputError(
            f"{path}: unknown label-map suffix {''.join(path.suffixes) or '(none)'!r}; "
            f"expected one of {', '.join(SUFFIXES)}"
        )
    labels = _as_integer_labels(_squeeze_to_3d(labels, path), path)
    voxel_mm = np.linalg.norm(np.asarray(affine, float)[:3, :3], axis=0)
    lo, hi = VOXEL_SIZE_MM
    if np.all(np.isfinite(voxel_mm)) and not (lo <= voxel_mm.min() and voxel_mm.max() <= hi):
        fits = [u for u, f in (("m", 1000.0), ("µm", 1e-3)) if lo <= voxel_mm.min() * f and voxel_mm.max() * f <= hi]
        raise InputError(
            f"{path}: voxels of {' × '.join(f'{v:.4g}' for v in voxel_mm)} mm are outside the {lo:g}–{hi:g} mm of "
            "CT / MRI / micro-CT segmentations" + (f"; the header's lengths look like {fits[0]}: set its space "
                                                   "units (NRRD 'space units', NIfTI xyzt units) or rescale"
                                                   if fits else "; check the header's voxel size"))
    return LabelMap(labels, affine, path, frame)


def _squeeze_to_3d(data: np.ndarray, path: Path) -> np.ndarray:
    while data.ndim > 3 and data.shape[-1] == 1:
        data = data[..., 0]
    if data.ndim != 3:
        raise InputError(
            f"{path}: expected a 3-D label volume, got {data.ndim}-D data of shape {data.shape}; "
            "save one 3-D volume per file"
        )
    return data


def _as_integer_labels(data: np.ndarray, path: Path) -> np.ndarray:
    if data.dtype.kind in "iub":
        return data
    if data.dtype.kind == "f":
        finite = np.isfinite(data)
        if np.all(finite) and np.array_equal(data, np.round(data)):
            log.debug("%s: float label values are whole numbers; converted to int", path)
            return data.astype(np.int32)
        bad = data[~finite | (data != np.round(data))]
        raise InputError(
            f"{path}: label values must be whole numbers, got {bad.size} non-integer value(s) "
            f"(e.g. {bad.flat[0]!r}); this looks like an intensity image, not a segmentation"
        )
    raise InputError(f"{path}: label values must be integers, got dtype {data.dtype}")


#: Most voxels a label map may hold (1 GB as uint8; a knee MRI has ≈ 24 M).
MAX_VOXELS = 1_000_000_000


def _check_voxels(shape, path: Path) -> None:
    n = math.prod(int(s) for s in shape)
    if n > MAX_VOXELS:
        raise InputError(f"{path}: {' × '.join(str(int(s)) for s in shape)} = {n:,} voxels exceed the limit of "
                         f"{MAX_VOXELS:,}; crop the label map to the joint or resample it first")


def _read_nrrd(path: Path) -> tuple[np.ndarray, np.ndarray, str]:
    import nrrd

    try:
        with open(path, "rb") as fh:
            header = nrrd.read_header(fh)
            _check_voxels(header.get("sizes", ()), path)  # before the data is read
            data = nrrd.read_data(header, fh, str(path))
    except InputError:
        raise
    except Exception as exc:  # pynrrd raises several types for malformed files
        raise InputError(f"{path}: could not be read as NRRD ({exc})") from None
    data = _squeeze_to_3d(np.asarray(data), path)  # before the geometry, which needs 3 axes
    space = str(header.get("space", "")).strip().lower()
    frame = _NRRD_FRAMES.get(space, space or "unknown")
    scale = _nrrd_unit_scale(header, path)
    directions = header.get("space directions")
    origin = header.get("space origin")
    A = np.eye(4)
    if directions is not None:
        D = np.asarray(directions, dtype=float)
        rows = D[np.all(np.isfinite(D), axis=1)] if D.ndim == 2 else D
        if rows.shape != (3, 3):
            raise InputError(
                f"{path}: 'space directions' must give a 3-vector for each of the 3 spatial "
                f"axes, got {D.tolist()}"
            )
        A[:3, :3] = rows.T * scale
    else:
        spacings = header.get("spacings")
        if spacings is None or len(spacings) < 3 or not np.all(np.isfinite(spacings[:3])):
            raise InputError(
                f"{path}: the NRRD header has neither 'space directions' nor 'spacings', so the "
                "voxel size is unknown; re-save the segmentation with its image geometry "
                "(e.g. from 3D Slicer)"
            )
        log.warning(
            "%s: no 'space directions' in the NRRD header; using 'spacings' %s as an "
            "axis-aligned voxel size (orientation unknown)", path, list(spacings[:3])
        )
        A[:3, :3] = np.diag(np.asarray(spacings[:3], dtype=float)) * scale
        frame = frame if space else "unknown"
    if origin is not None:
        A[:3, 3] = np.asarray(origin, dtype=float) * scale
    return data, A, frame


def _nrrd_unit_scale(header: dict, path: Path) -> float:
    units = header.get("space units")
    if not units:
        return 1.0
    scales = {_LENGTH_TO_MM.get(str(u).strip().lower()) for u in units}
    if None in scales or len(scales) != 1:
        raise InputError(
            f"{path}: unsupported NRRD 'space units' {list(units)}; expected the same length "
            f"unit on every axis, one of {sorted(_LENGTH_TO_MM)}"
        )
    return scales.pop()


def _read_nifti(path: Path) -> tuple[np.ndarray, np.ndarray, str]:
    import nibabel

    try:
        img = nibabel.load(str(path))  # the header only: the data is read lazily, below
    except Exception as exc:
        raise InputError(f"{path}: could not be read as NIfTI ({exc})") from None
    _check_voxels(img.shape, path)  # every axis
    try:
        data = np.asanyarray(img.dataobj)
    except Exception as exc:
        raise InputError(f"{path}: could not be read as NIfTI ({exc})") from None
    A = np.asarray(img.affine, dtype=float).copy()
    unit = img.header.get_xyzt_units()[0]
    scale = {"meter": 1000.0, "mm": 1.0, "micron": 1e-3}.get(unit, 1.0)
    if unit == "unknown":
        log.debug("%s: NIfTI spatial unit not set; assuming mm", path)
    A[:3, :] *= scale
    return np.asarray(data), A, "RAS"
