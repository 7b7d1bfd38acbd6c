"""Two-stage knee variability study (SPEC §7, §8): designs, statistics, surrogate, Sobol, bad input.

A reduced study runs once per module (4 curves per group × 4 ligament variants, the full
ramps; Saltelli N = 16): every check below reads its outputs.
"""

from __future__ import annotations

import csv
import json
import math
import time

import numpy as np
import pytest

from articular.errors import InputError
from articular.pipelines import knee_variability as kv
from articular.pipelines.knee_variability import design as ds
from articular.pipelines.knee_variability import stats as st

#: Leave-one-out error of the surrogate on the 128 packaged curves, measured: RMS over all 20
#: depths 1.14 %, RMS at 1 mm 1.27 % (worst curve 5.4 % at 1 mm, 9.2 % at any depth); bounds
#: with margin.
LOO_RMS_BOUND_PERCENT = 1.5
LOO_RMS_1MM_BOUND_PERCENT = 2.0


@pytest.fixture(scope="module")
def osim(shared_data):
    return shared_data / "jam_lenhart2015" / "lenhart2015.osim"


@pytest.fixture(scope="module")
def packaged():
    return kv.read_curves_csv("packaged")


def small_curves_csv(path, n_per_group=4, with_excluded=True):
    """The first ``n_per_group`` packaged curves of each group (+ one row marked not converged)."""
    src = kv.packaged_curves_path().read_text().splitlines()
    header = next(i for i, line in enumerate(src) if line.startswith("group,"))
    rows = src[header + 1:]
    keep = []
    for g in ("healthy", "oa"):
        keep += [r for r in rows if r.startswith(f"{g},") and ",done," in r][:n_per_group]
    if with_excluded:  # a copy of another curve, marked as a run that stopped early
        extra = [r for r in rows if r.startswith("oa,") and ",done," in r][n_per_group].split(",")
        extra[1], extra[2] = "999", "not_converged"
        keep.append(",".join(extra))
    path.write_text("\n".join([src[header], *keep]) + "\n")
    return path


@pytest.fixture(scope="module")
def study(tmp_path_factory, osim):
    tmp = tmp_path_factory.mktemp("kv")
    curves = small_curves_csv(tmp / "small.csv")
    t0 = time.perf_counter()
    summary = kv.run_knee_variability(tmp / "out", curves=curves, osim=osim, ligament_variants=4, sobol_base=16)
    summary["_test_wall_s"] = time.perf_counter() - t0
    return summary


# ------------------------------------------------------------------------------------------
# designs
# ------------------------------------------------------------------------------------------


def test_ligament_design_bounds_and_reproducible():
    a = ds.ligament_design(32, seed=1)
    assert a.shape == (32, 20)
    assert np.all(np.abs(a[:, :16]) <= 1.0) and np.all((a[:, 16:] >= 0.9) & (a[:, 16:] <= 1.1))
    # Sobol points fill the range: every coordinate reaches close to both ends
    assert np.all(a[:, :16].min(axis=0) < -0.8) and np.all(a[:, :16].max(axis=0) > 0.8)
    np.testing.assert_array_equal(a, ds.ligament_design(32, seed=1))
    assert not np.allclose(a, ds.ligament_design(32, seed=2))
    shifts, scale = ds.ligament_arrays(a)
    assert shifts.shape == (32, 4, 2, 2) and scale.shape == (32, 4)
    assert shifts[3, 2, 1, 0] == a[3, ds.LIGAMENT_NAMES.index("MCL_tibial_dx_mm")]
    assert len(ds.INPUT_NAMES) == 24 and len(set(ds.INPUT_NAMES)) == 24
    with pytest.raises(InputError, match="power of 2"):
        ds.ligament_design(30)


def test_combination_count_and_batches(packaged):
    c = ds.combine(np.repeat(["healthy", "oa"], 64), 32)
    assert c["model"].size == 2 * 64 * 32 == 4096
    # a batch = one variant × the 64 curves of a group, contiguous
    blk = c["variant"][:64]
    assert np.all(blk == 0) and np.array_equal(c["curve_index"][:64], np.arange(64))
    assert np.all(c["group"][2048:] == "oa") and np.array_equal(c["curve_index"][2048:2112], np.arange(64, 128))
    # the packaged set: all 64 + 64 FE runs reached 1.00 mm, so the study has the design's 4096 models
    assert packaged.n == 128 and packaged.excluded == []
    assert ds.combine(packaged.group, 32)["model"].size == 4096


def test_saltelli_problem_bounds():
    p = ds.sobol_problem("union")
    assert p["num_vars"] == 24
    b = np.array(p["bounds"])
    np.testing.assert_allclose(b[:4], [[0.4, 2.2], [0.0, 7.3], [0.3, 2.8], [1.8, 7.2]])
    x = ds.saltelli_sample(ds.sobol_problem("oa"), 8)
    assert x.shape == (8 * 26, 24)
    assert np.all(x >= np.array(ds.sobol_problem("oa")["bounds"])[:, 0] - 1e-12)


# ------------------------------------------------------------------------------------------
# statistics, by hand
# ------------------------------------------------------------------------------------------


def test_statistics_by_hand():
    # 2 groups × 2 variants × 3 curves
    groups = np.repeat(["healthy", "oa"], 6)
    variant = np.tile(np.repeat([0, 1], 3), 2)
    rng = np.array([50.0, 52.0, 54.0, 40.0, 41.0, 45.0, 60.0, 60.0, 63.0, 30.0, 33.0, 36.0])
    outs = {"range_deg": rng, "theta_ext_deg": rng * 0, "theta_flex_deg": rng, "theta_neutral_deg": rng / 2,
            "settled": np.ones(12, bool)}
    for j, lig in enumerate(ds.LIGAMENTS + ("contact",)):
        outs[f"peak_{lig}_N"] = 100.0 + (j + 1) * np.arange(12.0)
    recs = st.batch_stats(groups, variant, outs)
    h0 = next(r for r in recs if r["group"] == "healthy" and r["variant"] == 0)
    # healthy, variant 0: 50, 52, 54 → mean 52, SD 2 (n − 1), CV 2/52, RDiff 4/52
    assert h0["n"] == 3 and h0["range_mean_deg"] == pytest.approx(52.0)
    assert h0["range_sd_deg"] == pytest.approx(2.0)
    assert h0["range_cv_percent"] == pytest.approx(100 * 2 / 52)
    assert h0["range_rdiff_percent"] == pytest.approx(100 * 4 / 52)
    h1 = next(r for r in recs if r["group"] == "healthy" and r["variant"] == 1)
    sd1 = np.std([40.0, 41.0, 45.0], ddof=1)
    assert h1["range_rdiff_percent"] == pytest.approx(100 * 5 / 42)
    avg = next(r for r in recs if r["group"] == "healthy" and r["variant"] == "average")
    assert avg["range_rdiff_percent"] == pytest.approx(0.5 * (100 * 4 / 52 + 100 * 5 / 42))
    assert avg["range_cv_percent"] == pytest.approx(0.5 * (100 * 2 / 52 + 100 * sd1 / 42))
    # combined batch: variant 0 of both groups
    c0 = next(r for r in recs if r["group"] == "combined" and r["variant"] == 0)
    v = np.array([50.0, 52.0, 54.0, 60.0, 60.0, 63.0])
    assert c0["n"] == 6 and c0["range_cv_percent"] == pytest.approx(100 * v.std(ddof=1) / v.mean())
    assert c0["range_rdiff_percent"] == pytest.approx(100 * 13 / v.mean())
    # ligament-force CV of one batch
    acl = outs["peak_ACL_N"][6:9]
    o0 = next(r for r in recs if r["group"] == "oa" and r["variant"] == 0)
    assert o0["peak_ACL_cv_percent"] == pytest.approx(100 * acl.std(ddof=1) / acl.mean())
    figs = st.study_figures(recs)
    assert figs["rdiff_percent"]["healthy"] == pytest.approx(avg["range_rdiff_percent"])
    assert figs["range_deg"]["healthy"] == pytest.approx(np.mean(rng[:6]))
    assert set(figs["ligament_force_cv_percent"]) == set(ds.LIGAMENTS)
    # force at 1 mm over curves
    f = st.force_at_1mm_stats(np.array(["healthy", "healthy", "oa"]), np.array([1000.0, 1200.0, 800.0]))
    assert f["healthy"]["mean"] == 1100.0 and f["healthy"]["sd"] == pytest.approx(math.sqrt(20000.0))
    assert f["healthy"]["cv_percent"] == pytest.approx(100 * math.sqrt(20000.0) / 1100)
    assert f["combined"]["n"] == 3 and f["min"] == 800.0 and f["max"] == 1200.0
    table = st.variant_table(recs)
    assert table[-1]["variant"] == "average" and "oa_rdiff_percent" in table[0]


# ------------------------------------------------------------------------------------------
# the reduced study
# ------------------------------------------------------------------------------------------

KEYS = ("models", "wall_s", "force_at_1mm_N", "rdiff_percent", "angle_cv_percent", "ligament_force_cv_percent",
        "range_deg", "sobol", "files")


@pytest.mark.realdata
def test_summary_keys(study):
    for k in KEYS:
        assert k in study, k
    assert study["models"] == 2 * 4 * 4
    for g in ("healthy", "oa", "combined"):
        for k in ("mean", "sd", "cv_percent", "min", "max"):
            assert math.isfinite(study["force_at_1mm_N"][g][k])
        for key in ("rdiff_percent", "angle_cv_percent", "range_deg"):
            assert math.isfinite(study[key][g]), (key, g)
        for lig in ds.LIGAMENTS:
            assert g in study["ligament_force_cv_percent"][lig]
    assert study["force_at_1mm_N"]["min"] <= study["force_at_1mm_N"]["healthy"]["mean"] <= study["force_at_1mm_N"]["max"]
    assert study["stage1"]["excluded"][0]["status"] == "not_converged"
    s = study["sobol"]
    assert s["table"].endswith("sobol_indices.csv") and set(s["top_input"]) == {"healthy", "oa"}
    assert s["top_input"]["healthy"]["range_deg"] in ds.INPUT_NAMES
    for k in ("results_csv", "variant_table_csv", "ensembles_png", "moment_angle_png", "forces_vs_angle_png",
              "sobol_healthy_png", "summary_json"):
        assert k in study["files"], k
    on_disk = json.loads(open(study["files"]["summary_json"]).read())
    assert on_disk["models"] == study["models"]
    assert 0 < study["range_deg"]["healthy"] < 120


@pytest.mark.realdata
def test_every_result_row_records_its_inputs(study):
    with open(study["files"]["results_csv"]) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == study["models"]
    for col in ("model", "group", "curve", "variant", *ds.INPUT_NAMES, "force_at_1mm_N", "range_deg",
                "peak_ACL_N", "peak_contact_N", "settled"):
        assert col in rows[0], col
    used = kv.read_curves_csv(study["files"]["stage1_curves_csv"])
    design = ds.ligament_design(4, seed=study["seeds"]["ligaments"])
    for r in rows[::5]:
        i = np.flatnonzero((used.group == r["group"]) & (used.curve == int(r["curve"])))[0]
        np.testing.assert_allclose([float(r[k]) for k in ds.YEOH_NAMES], used.yeoh_MPa[i], rtol=1e-7)
        np.testing.assert_allclose([float(r[k]) for k in ds.LIGAMENT_NAMES], design[int(r["variant"])], rtol=1e-12)
        assert float(r["force_at_1mm_N"]) == pytest.approx(used.force_N[i, -1], rel=1e-7)
        assert float(r["range_deg"]) == pytest.approx(float(r["theta_flex_deg"]) - float(r["theta_ext_deg"]))
    assert all(r["settled"] == "True" for r in rows)


@pytest.mark.realdata
def test_sobol_indices_with_confidence_intervals(study):
    with open(study["sobol"]["table"]) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 6 * 24  # sets × outputs × inputs
    above = 0
    for r in rows:
        s1, st_, c1, ct = (float(r[k]) for k in ("S1", "ST", "S1_conf", "ST_conf"))
        assert all(math.isfinite(v) for v in (s1, st_, c1, ct))
        assert c1 >= 0 and ct >= 0 and st_ >= -ct
        above += s1 > st_ + ct + c1
    # S1 ≤ ST within the 95 % intervals: with N = 16 base samples a few of the 288 pairs
    # (7, all with ST < 0.02) fall outside, as 95 % intervals do; at most 5 % may
    assert above <= 0.05 * len(rows)
    # the Saltelli models record their inputs too
    with open(study["files"]["sobol_models_csv"]) as fh:
        m = list(csv.DictReader(fh))
    assert len(m) == study["sobol"]["models_per_direction"] == 2 * 16 * 26
    assert set(ds.INPUT_NAMES) <= set(m[0])


def test_surrogate_leave_one_out_error(packaged):
    sur = kv.CurveSurrogate.fit(packaged.yeoh_MPa, packaged.force_N, packaged.group)
    loo = sur.leave_one_out()
    assert loo["all"]["n"] == packaged.n
    assert loo["all"]["rms_all_depths_percent"] < LOO_RMS_BOUND_PERCENT, loo
    assert loo["all"]["rms_at_1mm_percent"] < LOO_RMS_1MM_BOUND_PERCENT, loo
    # exact at the data, valid contact curves in between
    np.testing.assert_allclose(sur(packaged.yeoh_MPa[:3]), packaged.force_N[:3], rtol=1e-6)
    mid = sur(ds.yeoh_bounds("healthy").mean(axis=1))
    assert np.all(np.diff(mid[0]) >= 0) and mid[0, 0] > 0


# ------------------------------------------------------------------------------------------
# bad input: clear errors before any compute
# ------------------------------------------------------------------------------------------


def test_curves_file_errors(tmp_path, packaged):
    good = small_curves_csv(tmp_path / "good.csv", 2, with_excluded=False)
    lines = good.read_text().splitlines()
    # non-monotonic force: names the line, group and curve
    cells = lines[2].split(",")
    cells[10] = "1e6"
    (tmp_path / "nonmono.csv").write_text("\n".join([lines[0], lines[1], ",".join(cells)]) + "\n")
    with pytest.raises(InputError, match=r"line 3 \(group healthy, curve \d+\).*not monotonic"):
        kv.read_curves_csv(tmp_path / "nonmono.csv")
    cells = lines[1].split(",")
    cells[8] = "-1"
    (tmp_path / "neg.csv").write_text("\n".join([lines[0], ",".join(cells)]) + "\n")
    with pytest.raises(InputError, match=r"line 2 .*negative"):
        kv.read_curves_csv(tmp_path / "neg.csv")
    # missing column
    hdr = lines[0].replace("tibial_C20", "tibial_C2O")
    (tmp_path / "cols.csv").write_text("\n".join([hdr, *lines[1:]]) + "\n")
    with pytest.raises(InputError, match="missing column.*tibial_C20"):
        kv.read_curves_csv(tmp_path / "cols.csv")
    # wrong depth grid: drop the last force column
    cut = "\n".join(line.rsplit(",", 1)[0] for line in lines) + "\n"
    (tmp_path / "grid.csv").write_text(cut)
    with pytest.raises(InputError, match="depth grid"):
        kv.read_curves_csv(tmp_path / "grid.csv")
    with pytest.raises(InputError, match="not found"):
        kv.read_curves_csv(tmp_path / "missing.csv")


@pytest.mark.realdata
def test_attachments_outside_the_bone_are_refused_before_compute(tmp_path, osim):
    curves = small_curves_csv(tmp_path / "c.csv", 2, with_excluded=False)
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="outside the plausible bone region"):
        kv.run_knee_variability(tmp_path / "out", curves=curves, osim=osim, ligament_variants=2, sobol_base=0,
                                shift_mm=200.0)
    assert time.perf_counter() - t0 < 20  # refused before any model is built (a loaded CI core)
    assert not (tmp_path / "out").exists()


@pytest.mark.realdata
def test_unreachable_scheduler_is_refused_quickly(tmp_path, osim):
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="cannot reach the dask scheduler"):
        kv.run_knee_variability(tmp_path / "out", curves="packaged", osim=osim, scheduler="tcp://127.0.0.1:1")
    assert time.perf_counter() - t0 < 20  # refused before any model is built (a loaded CI core)
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        kv.connect_scheduler("127.0.0.1:8786")


def test_stage1_on_a_dask_cluster_resumable(tmp_path, monkeypatch):
    """Stage 1's FE rows through dask (in-process workers, a stand-in solver): same database as run_batch."""
    distributed = pytest.importorskip("distributed")
    from articular.fe import batch as fb
    from articular.fe.problem import IndentationCurve

    calls = []

    def fake_solve(spec):
        calls.append(1)
        c10 = spec.raw["materials"]["femoral_cartilage"]["C10"]
        d = kv.DEPTHS_MM
        return IndentationCurve(indentation_mm=d, force_N=1000 * c10 * d ** 1.5, contact_radius_mm=np.sqrt(80 * d),
                                peak_pressure_MPa=d, engine="fake", elements=10, wall_s=0.0, converged=True,
                                message="ok")

    monkeypatch.setattr(fb, "_solve", fake_solve)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        curves, info = kv.run_stage1(tmp_path, n=4, client=client)
        assert info["backend"] == "dask" and curves.counts() == {"healthy": 4, "oa": 4}
        assert len(calls) == 8
        rows = fb.sobol_design(4, "oa", seed=0)
        np.testing.assert_allclose(curves.yeoh_MPa[curves.group == "oa", 0],
                                   [r["materials.femoral_cartilage.C10"] for r in rows])
        np.testing.assert_allclose(curves.force_N[0], 1000 * curves.yeoh_MPa[0, 0] * kv.DEPTHS_MM ** 1.5)
        kv.run_stage1(tmp_path, n=4, client=client)  # resumed: nothing recomputed
        assert len(calls) == 8
    assert (tmp_path / "healthy" / "curves.csv").is_file()
