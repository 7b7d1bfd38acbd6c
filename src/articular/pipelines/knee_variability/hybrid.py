"""Stage 2: batches of hybrid planar knees (SPEC §7) — FE curves as the condylar contact laws.

Each model is a :class:`~articular.multibody.planar_knee.PlanarKnee` built from
``lenhart2015.osim`` with its 20 ligament parameters (attachment shifts, stiffness
factors), and one stage-1 force–indentation curve as the
:class:`~articular.multibody.contact_laws.TabulatedContact` law of **both** condyles: the FE
model is one condyle (R = 40 mm sphere) on its plateau, with one set of cartilage
constants, so the same curve describes the medial and the lateral contact (the source
study does the same; the condyles then differ only by their geometry). From the neutral
pose (zero moment, :func:`~articular.multibody.planar_knee.find_neutral`, shared by both
ramps) each model runs the extension ramp 0 → +3.5 N·m and the flexion ramp 0 → −3.5 N·m
(five steps over 16 s, :func:`~articular.multibody.planar_knee.simulate_moment_ramp`).

All models go through one vectorised time loop per ramp; large batches are cut into chunks
(:data:`CHUNK`) to bound memory, optionally spread over local processes.

Scalar outputs per model (:func:`model_outputs`)
------------------------------------------------
``theta_neutral_deg``; ``theta_ext_deg`` = θ at +3.5 N·m, ``theta_flex_deg`` = θ at −3.5 N·m;
``range_deg`` = θ(−3.5 N·m) − θ(+3.5 N·m) — the range of angular displacement between the two
end moments (θ is *flexion*, so the extension moment gives the smaller angle and the range
is positive: the source's "θ at +3.5 minus θ at −3.5" with its angle counted positive in
the direction of the moment); ``peak_<lig>_N`` = the largest tension of each cable over both
ramps (neutral included); ``peak_contact_medial_N``, ``peak_contact_lateral_N`` and
``peak_contact_N`` (the larger of the two) likewise; ``settled`` (the neutral pose and every
ramp step met the tolerances), ``max_residual_moment_Nmm``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from articular.errors import InputError
from articular.pipelines.knee_variability.curves import DEPTHS_MM
from articular.pipelines.knee_variability.design import LIGAMENTS, ligament_arrays

#: Models per vectorised batch (memory and cache stay modest; the loop cost is per model).
CHUNK = 8192
RAMP_DEFAULTS = {"n_steps": 5, "peak_moment_Nmm": 3500.0, "duration_s": 16.0, "dt": 1e-3}
OUTPUT_NAMES = ("theta_neutral_deg", "theta_ext_deg", "theta_flex_deg", "range_deg",
                *(f"peak_{lig}_N" for lig in LIGAMENTS), "peak_contact_medial_N", "peak_contact_lateral_N",
                "peak_contact_N")


@dataclass
class HybridResult:
    """Ramps of ``n`` hybrid knees; axis 1 is the load step (0 = neutral pose).

    ``theta_deg`` / ``moment_Nmm`` (n, 2, K): [:, 0] extension, [:, 1] flexion;
    ``ligament_force_N`` (n, 2, K, 4); ``contact_force_N`` / ``indentation_mm`` (n, 2, K, 2);
    ``settled`` (n, 2, K); ``residual_moment_Nmm`` (n, 2, K); ``mass_scale`` (n, 2, K).
    """

    theta_deg: np.ndarray
    moment_Nmm: np.ndarray
    ligament_force_N: np.ndarray
    contact_force_N: np.ndarray
    indentation_mm: np.ndarray
    settled: np.ndarray
    residual_moment_Nmm: np.ndarray
    mass_scale: np.ndarray

    @property
    def n(self) -> int:
        return int(self.theta_deg.shape[0])

    @staticmethod
    def concatenate(parts: list["HybridResult"]) -> "HybridResult":
        return HybridResult(*(np.concatenate([getattr(p, f) for p in parts]) for f in HybridResult.__dataclass_fields__))


def check_models(osim: str | Path, ligament_params: np.ndarray, force_N: np.ndarray) -> None:
    """Build every knee and curve law once (InputError before any integration)."""
    from articular.multibody.contact_laws import TabulatedContact
    from articular.multibody.planar_knee import PlanarKnee

    shifts, scale = ligament_arrays(ligament_params)
    PlanarKnee.from_osim(osim, attachment_shifts_mm=shifts, stiffness_scale=scale)
    TabulatedContact(DEPTHS_MM, force_N, name="stage-1 curve")


def _run_chunk(osim: str, ligament_params: np.ndarray, force_N: np.ndarray, ramp: dict) -> HybridResult:
    from articular.multibody.contact_laws import TabulatedContact
    from articular.multibody.planar_knee import PlanarKnee, find_neutral, simulate_moment_ramp

    shifts, scale = ligament_arrays(ligament_params)
    knee = PlanarKnee.from_osim(osim, attachment_shifts_mm=shifts, stiffness_scale=scale)
    law = TabulatedContact(DEPTHS_MM, force_N, name="stage-1 curve")
    laws = (law, law)  # the one FE curve is the law of both condyles (module docstring)
    neutral = find_neutral(knee, laws, dt=ramp["dt"])
    runs = [simulate_moment_ramp(knee, laws, direction=d, neutral=neutral, **ramp) for d in (+1, -1)]

    def st(name):
        return np.stack([getattr(r, name) for r in runs], axis=1)

    return HybridResult(st("theta_deg"), st("moment_Nmm"), st("ligament_force_N"), st("contact_force_N"),
                        st("indentation_mm"), st("settled"), st("residual_moment_Nmm"), st("mass_scale"))


def run_hybrid(osim: str | Path, ligament_params: np.ndarray, force_N: np.ndarray, *, workers: int = 1,
               chunk: int = CHUNK, progress: Callable[[int, int], None] | None = None,
               **ramp: Any) -> HybridResult:
    """Neutral pose, extension and flexion ramps of ``n`` hybrid knees.

    Parameters
    ----------
    osim : path of ``lenhart2015.osim``
    ligament_params : (n, 20) float
        :data:`~articular.pipelines.knee_variability.design.LIGAMENT_NAMES` per model.
    force_N : (n, 20) float
        Each model's stage-1 curve at :data:`~articular.pipelines.knee_variability.curves.DEPTHS_MM`.
    workers : int
        Local processes for the chunks (1: this process).
    chunk : int
        Models per vectorised batch.
    progress : callable(done, total), optional
    **ramp
        ``n_steps`` (5), ``peak_moment_Nmm`` (3500), ``duration_s`` (16), ``dt`` (1e-3).
    """
    unknown = set(ramp) - set(RAMP_DEFAULTS)
    if unknown:
        raise InputError(f"run_hybrid: unknown ramp option(s) {sorted(unknown)}; use {sorted(RAMP_DEFAULTS)}")
    ramp = {**RAMP_DEFAULTS, **ramp}
    p = np.asarray(ligament_params, float)
    f = np.asarray(force_N, float)
    if p.shape[0] != f.shape[0]:
        raise InputError(f"run_hybrid: {p.shape[0]} ligament rows for {f.shape[0]} curves")
    check_models(osim, p, f)
    n = p.shape[0]
    workers = max(1, int(workers))
    chunk = max(1, int(chunk))
    if workers > 1 and n >= 2 * 1024:  # one chunk per worker at least
        chunk = min(chunk, -(-n // workers))
    bounds = [(i, min(n, i + chunk)) for i in range(0, n, chunk)]
    parts: list[HybridResult | None] = [None] * len(bounds)
    done = 0
    if workers == 1 or len(bounds) == 1:
        for k, (a, b) in enumerate(bounds):
            parts[k] = _run_chunk(str(osim), p[a:b], f[a:b], ramp)
            done += b - a
            if progress is not None:
                progress(done, n)
    else:
        from concurrent.futures import as_completed

        from articular._workers import single_threaded_children, worker_pool

        with single_threaded_children(), worker_pool(min(workers, len(bounds), os.cpu_count() or 1)) as ex:
            futs = {ex.submit(_run_chunk, str(osim), p[a:b], f[a:b], ramp): k for k, (a, b) in enumerate(bounds)}
            for fut in as_completed(futs):
                k = futs[fut]
                parts[k] = fut.result()
                done += bounds[k][1] - bounds[k][0]
                if progress is not None:
                    progress(done, n)
    return HybridResult.concatenate(parts)  # type: ignore[arg-type]


def model_outputs(res: HybridResult) -> dict[str, np.ndarray]:
    """The scalar outputs of every model (module docstring), (n,) arrays."""
    th = res.theta_deg
    out = {
        "theta_neutral_deg": th[:, 0, 0],
        "theta_ext_deg": th[:, 0, -1],
        "theta_flex_deg": th[:, 1, -1],
        "range_deg": th[:, 1, -1] - th[:, 0, -1],
    }
    lig = res.ligament_force_N.max(axis=(1, 2))  # (n, 4)
    for j, name in enumerate(LIGAMENTS):
        out[f"peak_{name}_N"] = lig[:, j]
    con = res.contact_force_N.max(axis=(1, 2))  # (n, 2)
    out["peak_contact_medial_N"], out["peak_contact_lateral_N"] = con[:, 0], con[:, 1]
    out["peak_contact_N"] = con.max(axis=1)
    out["settled"] = res.settled.all(axis=(1, 2))
    out["max_residual_moment_Nmm"] = np.nanmax(res.residual_moment_Nmm, axis=(1, 2))
    return out
