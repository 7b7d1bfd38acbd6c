"""Two-stage variability and sensitivity study of the hybrid planar knee (SPEC §5.3, §7, §8).

Stage 1 — FE contact curves (:mod:`.curves`)
    A 64-sample scrambled Sobol design of the four Yeoh constants (femoral C10, C20, tibial
    C10, C20) within the healthy and within the OA bounds of SPEC §5.3
    (:func:`articular.fe.batch.sobol_design`, seed 0 for both groups) → 128 runs of the
    layered sphere–plane indentation (R = 40 mm, 1.00 mm in 20 steps, the mesh of
    ``docs/indent_example.toml``), resumable with :func:`articular.fe.batch.run_batch`
    locally or on a dask cluster. Or read from a curves file; ``"packaged"`` is the set
    computed once at the SPEC defaults (``articular/examples/data/knee_stage1_curves.csv``
    with its provenance ``.json``). Non-converged runs are kept in the file with their
    ``status`` and excluded from the study (reported).

Stage 2 — hybrid knees (:mod:`.design`, :mod:`.hybrid`)
    A 32-sample, 20-dimensional scrambled Sobol design (seed 1) of the ligament parameters —
    attachment shifts ±1.0 mm (ACL, PCL, MCL, LCL × femoral/tibial end × x/y) and stiffness
    ±10 % — each combined with every stage-1 curve of a group: 2 × 32 × 64 = 4096 models.
    **The one FE curve of a model is the contact law of both condyles**: the FE model is one
    condyle (an R = 40 mm sphere) on its plateau with one set of cartilage constants, so the
    medial and lateral contacts share it and differ only in geometry. Each model: neutral
    pose (zero moment, ≈55° flexion), then the extension (0 → +3.5 N·m) and flexion
    (0 → −3.5 N·m) ramps in five steps over 16 s (:mod:`articular.multibody.planar_knee`).

Statistics (:mod:`.stats`)
    Force at 1.00 mm over the curves (mean, SD, CV, min, max per group and combined); per
    *batch* (one ligament variant × the 64 curves of a group; ``combined`` × the 128 of both)
    the angle range ``θ(−3.5 N·m) − θ(+3.5 N·m)`` (θ = flexion, so positive), its mean, SD,
    CV and RDiff = (max − min)/mean · 100 %, and the CV of each cable's peak force; the study
    values are averages over the 32 batches.

Sensitivity (:mod:`.surrogate`, :mod:`.sensitivity`)
    An RBF surrogate of the FE curve over the Yeoh constants (log force at the 20 depths,
    fitted on the 128 runs of both groups, kernel chosen and validated by leave-one-out),
    then a SALib Saltelli sample of all 24 inputs (``n_base·26`` models per set, default
    256 → 6656), Yeoh constants within each group's box (``bounds="group"``, default) or the
    union box (``"union"``), and SALib ``analyze.sobol`` (S1, ST, 95 % bootstrap intervals) of
    the angle range, the peak ACL/PCL/MCL/LCL forces and the peak contact force.

Seeds: stage 1 = 0, ligaments = 1, Saltelli = 2 (all parameters of
:func:`run_knee_variability`).

Results with the packaged curves: ``docs/knee_variability_results.md``.

Files written to ``out_dir``
    ``results.csv`` (one line per model: model, group, curve, variant, the 24 inputs,
    force_at_1mm_N, θ neutral/ext/flex, range_deg, peak cable and contact forces, settled),
    ``ramps.csv`` (model × direction × step: moment, θ, forces, indentations),
    ``ligament_design.csv``, ``stage1_curves.csv`` (the curves used), ``variant_stats.csv``
    (every batch statistic + ``average`` per group), ``variant_table.csv`` (the source-style
    table: variant × group range / SD / CV / RDiff + average), ``force_at_1mm.csv``,
    ``surrogate.json``, ``sobol_indices.csv``, ``sobol_models.csv`` (every Saltelli row with
    inputs and outputs), figures ``force_indentation_ensembles.png``, ``moment_angle.png``,
    ``forces_vs_angle.png``, ``range_by_variant.png``, ``sobol_<set>.png``, and
    ``summary.json``.

Summary keys (``summary.json``, ``articular knee-variability --json``)
    ``models`` (hybrid knees run, each in both directions); ``design_models`` (ligament
    variants × stage-1 runs, the non-converged included: 4096 for the SPEC design);
    ``groups`` {group: curves, models}; ``ligament_variants``; ``stage1``
    (source, curves per group, excluded runs, FE info or file provenance); ``wall_s``
    (stage1, stage2, figures, surrogate, sobol, total); ``force_at_1mm_N`` {healthy, oa,
    combined: n, mean, sd, cv_percent, min, max; min; max}; ``rdiff_percent``,
    ``angle_cv_percent``, ``range_deg``, ``contact_force_cv_percent`` {healthy, oa,
    combined}; ``ligament_force_cv_percent`` {ACL…LCL: {healthy, oa, combined}};
    ``unsettled_models``; ``sobol`` (table, bounds, n_base, models_per_direction,
    top_input {set: {output: input}}, figures); ``surrogate`` (kernel, LOO errors); ``seeds``;
    ``ramp``; ``files``.
"""

from articular.pipelines.knee_variability.curves import (
    DEPTHS_MM,
    FORCE_COLUMNS,
    STAGE1_SPEC,
    StageOneCurves,
    curves_from_batches,
    packaged_curves_path,
    read_curves_csv,
    run_stage1,
    write_curves_csv,
)
from articular.pipelines.knee_variability.design import (
    INPUT_NAMES,
    LIGAMENT_NAMES,
    YEOH_NAMES,
    combine,
    ligament_arrays,
    ligament_bounds,
    ligament_design,
    saltelli_sample,
    sobol_problem,
    yeoh_bounds,
)
from articular.pipelines.knee_variability.hybrid import HybridResult, model_outputs, run_hybrid
from articular.pipelines.knee_variability.sensitivity import SOBOL_OUTPUTS, sobol_study
from articular.pipelines.knee_variability.stats import batch_stats, force_at_1mm_stats, study_figures, variant_table
from articular.pipelines.knee_variability.study import connect_scheduler, find_lenhart_osim, run_knee_variability
from articular.pipelines.knee_variability.surrogate import CurveSurrogate

__all__ = [
    "DEPTHS_MM", "FORCE_COLUMNS", "INPUT_NAMES", "LIGAMENT_NAMES", "SOBOL_OUTPUTS", "STAGE1_SPEC", "YEOH_NAMES",
    "CurveSurrogate", "HybridResult", "StageOneCurves", "batch_stats", "combine", "connect_scheduler",
    "curves_from_batches", "find_lenhart_osim", "force_at_1mm_stats", "ligament_arrays", "ligament_bounds",
    "ligament_design", "model_outputs", "packaged_curves_path", "read_curves_csv", "run_hybrid",
    "run_knee_variability", "run_stage1", "saltelli_sample", "sobol_problem", "sobol_study", "study_figures",
    "variant_table", "write_curves_csv", "yeoh_bounds",
]
