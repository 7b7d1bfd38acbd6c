"""Designs of the two-stage knee variability study (SPEC §8): parameter names, bounds, samples.

* Stage 1 — the four Yeoh constants (:data:`YEOH_NAMES`), sampled per tissue group by
  :func:`articular.fe.batch.sobol_design` within the SPEC §5.3 bounds.
* Stage 2 — 20 ligament parameters (:data:`LIGAMENT_NAMES`): attachment shifts of the four
  cables (ACL, PCL, MCL, LCL) × two ends (femoral, tibial) × two coordinates (x anterior,
  y superior), ±1.0 mm, and a stiffness factor per cable, 1 ± 10 %. :func:`ligament_design`
  draws a scrambled, seeded Sobol sequence (``scipy.stats.qmc``).
* Combination — every ligament variant with every stage-1 curve of a group
  (:func:`combine`); model ids run group-major, then ligament variant, then curve, so a
  "batch" (one ligament variant × the curves of a group) is a contiguous block.
* Sensitivity — the 24 inputs (:data:`INPUT_NAMES` = Yeoh + ligament) and their bounds
  (:func:`sobol_problem`) for a SALib Saltelli sample.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from articular.errors import InputError
from articular.fe.batch import SOBOL_BOUNDS, SOBOL_KEYS

LIGAMENTS = ("ACL", "PCL", "MCL", "LCL")
ENDS = ("femoral", "tibial")
COORDS = ("x", "y")
GROUPS = ("healthy", "oa")

#: Short names of the four Yeoh constants (MPa), in the order of ``articular.fe.batch.SOBOL_KEYS``.
YEOH_NAMES = ("femoral_C10", "femoral_C20", "tibial_C10", "tibial_C20")
#: Stage-1 TOML key path of each Yeoh name.
YEOH_KEYS = dict(zip(YEOH_NAMES, SOBOL_KEYS))
#: 16 attachment shifts (mm), ordered [ligament, end, coordinate] as ``PlanarKnee.from_osim`` wants.
SHIFT_NAMES = tuple(f"{lig}_{end}_d{c}_mm" for lig in LIGAMENTS for end in ENDS for c in COORDS)
#: 4 stiffness factors (multiply each cable's k).
STIFFNESS_NAMES = tuple(f"{lig}_stiffness_scale" for lig in LIGAMENTS)
#: The 20 stage-2 (ligament) parameters.
LIGAMENT_NAMES = SHIFT_NAMES + STIFFNESS_NAMES
#: All 24 inputs of a hybrid model.
INPUT_NAMES = YEOH_NAMES + LIGAMENT_NAMES

#: SPEC §8: attachment shifts ±1.0 mm, stiffness ±10 %.
SHIFT_RANGE_MM = 1.0
STIFFNESS_RANGE = 0.10

#: Default seeds: stage 1 (both groups, ``articular indent --sobol 64 --seed 0``), ligament
#: design, Saltelli sample.
STAGE1_SEED = 0
LIGAMENT_SEED = 1
SALTELLI_SEED = 2


def yeoh_bounds(group: str) -> np.ndarray:
    """(4, 2) lower/upper bounds (MPa) of the Yeoh constants: ``"healthy"``, ``"oa"`` or ``"union"``."""
    g = str(group).lower()
    if g == "union":
        h, o = yeoh_bounds("healthy"), yeoh_bounds("oa")
        return np.stack([np.minimum(h[:, 0], o[:, 0]), np.maximum(h[:, 1], o[:, 1])], axis=1)
    if g not in SOBOL_BOUNDS:
        raise InputError(f"group must be 'healthy', 'oa' or 'union', got {group!r}")
    return np.array([SOBOL_BOUNDS[g][k] for k in SOBOL_KEYS], float)


def ligament_bounds(shift_mm: float = SHIFT_RANGE_MM, stiffness: float = STIFFNESS_RANGE) -> np.ndarray:
    """(20, 2) bounds of the ligament parameters: shifts ±``shift_mm`` (SPEC 1 mm), stiffness
    factors 1 ± ``stiffness`` (SPEC 0.10)."""
    if not (np.isfinite(shift_mm) and shift_mm >= 0):
        raise InputError(f"attachment shift range must be ≥ 0 mm, got {shift_mm!r}")
    if not (np.isfinite(stiffness) and 0 <= stiffness < 1):
        raise InputError(f"stiffness range must be a fraction in [0, 1), got {stiffness!r}")
    return np.array([(-shift_mm, shift_mm)] * len(SHIFT_NAMES)
                    + [(1 - stiffness, 1 + stiffness)] * len(STIFFNESS_NAMES), float)


#: Largest sample count of any one design of the study (2^16).
MAX_SAMPLES = 65_536


def check_power_of_two(n: int, what: str) -> int:
    """``n`` as an int if it is a power of 2 up to :data:`MAX_SAMPLES`, else :class:`InputError`."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 or int(n) & (int(n) - 1):
        raise InputError(f"{what} must be a power of 2 (Sobol points are balanced in blocks of 2^m), got {n!r}")
    if n > MAX_SAMPLES:
        raise InputError(f"{what}: {int(n):,} samples exceed the limit of {MAX_SAMPLES:,} for one design "
                         "(the models multiply with the other stage's samples); use a smaller power of 2")
    return int(n)


def ligament_design(n: int = 32, *, seed: int = LIGAMENT_SEED, shift_mm: float = SHIFT_RANGE_MM,
                    stiffness: float = STIFFNESS_RANGE) -> np.ndarray:
    """(n, 20) scrambled Sobol sample of the ligament parameters (:data:`LIGAMENT_NAMES` order).

    ``n`` is a power of 2 (SPEC: 32); shifts uniform in ±``shift_mm``, stiffness factors in
    1 ± ``stiffness``. The same seed gives the same design.
    """
    from scipy.stats import qmc

    n = check_power_of_two(n, "the number of ligament variants")
    u = qmc.Sobol(d=len(LIGAMENT_NAMES), scramble=True, seed=seed).random_base2(m=n.bit_length() - 1)
    b = ligament_bounds(shift_mm, stiffness)
    if np.all(b[:, 0] == b[:, 1]):
        return np.broadcast_to(b[:, 0], (n, b.shape[0])).copy()
    lo, hi = b[:, 0], b[:, 1]
    return lo + u * (hi - lo)


def ligament_arrays(params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split (n, 20) ligament parameters into shifts (n, 4, 2, 2) mm and stiffness factors (n, 4)."""
    p = np.asarray(params, float)
    if p.ndim != 2 or p.shape[1] != len(LIGAMENT_NAMES):
        raise InputError(f"ligament parameters: expected shape (n, {len(LIGAMENT_NAMES)}), got {p.shape}")
    n = p.shape[0]
    return p[:, :16].reshape(n, 4, 2, 2), p[:, 16:].copy()


def combine(curve_groups: np.ndarray, n_variants: int) -> dict[str, np.ndarray]:
    """Every ligament variant with every curve of its group.

    Parameters
    ----------
    curve_groups : (n_curves,) str
        Group of each stage-1 curve (rows of the curve set, in order).
    n_variants : int

    Returns
    -------
    dict of (n_models,) arrays
        ``model`` (0…), ``group`` (str), ``curve_index`` (row of the curve set) and
        ``variant`` (ligament variant), ordered group (healthy, oa) → variant → curve.
    """
    g = np.asarray(curve_groups).astype(str)
    model_group, curve_index, variant = [], [], []
    for grp in GROUPS:
        rows = np.flatnonzero(g == grp)
        if rows.size == 0:
            continue
        for v in range(n_variants):
            model_group += [grp] * rows.size
            curve_index.append(rows)
            variant.append(np.full(rows.size, v))
    if not model_group:
        raise InputError("no stage-1 curves of group 'healthy' or 'oa' to combine")
    ci, va = np.concatenate(curve_index), np.concatenate(variant)
    return {"model": np.arange(ci.size), "group": np.array(model_group), "curve_index": ci, "variant": va}


def sobol_problem(bounds: Literal["healthy", "oa", "union"], shift_mm: float = SHIFT_RANGE_MM,
                  stiffness: float = STIFFNESS_RANGE) -> dict:
    """SALib problem over the 24 inputs with the Yeoh bounds of ``bounds``."""
    b = np.concatenate([yeoh_bounds(bounds), ligament_bounds(shift_mm, stiffness)])
    if np.any(b[:, 1] <= b[:, 0]):
        raise InputError("sobol: every input needs a range > 0 (shift and stiffness ranges must be > 0)")
    return {"num_vars": len(INPUT_NAMES), "names": list(INPUT_NAMES), "bounds": b.tolist()}


def saltelli_sample(problem: dict, n_base: int, *, seed: int = SALTELLI_SEED) -> np.ndarray:
    """SALib Saltelli (Sobol' sequence) sample: ``n_base·(D + 2)`` rows, first-order and total indices."""
    import warnings

    from SALib.sample import sobol as salib_sobol

    n_base = check_power_of_two(n_base, "the number of Saltelli base samples")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SALib's notes on scrambling / sample size
        return np.asarray(salib_sobol.sample(problem, n_base, calc_second_order=False, scramble=True, seed=seed), float)
