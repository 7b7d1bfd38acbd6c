"""Sobol indices of the Ishigami function, OAT % change and flags, summary statistics."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from articular.errors import InputError
from articular.studies import make_design, parse_study, run_study
from articular.studies.examples import ishigami, ishigami_indices
from articular.studies.report import write_report
from articular.studies.sensitivity import group_stats, oat_changes, sobol_indices, summary_stats

PI = repr(math.pi)
ISHIGAMI = f"""
[study]
name = "ishigami"
evaluator = "ishigami"
[parameters]
x1 = {{ uniform = [-{PI}, {PI}] }}
x2 = {{ uniform = [-{PI}, {PI}] }}
x3 = {{ uniform = [-{PI}, {PI}] }}
[design]
type = "saltelli"
n = 1024
seed = 1
"""
#: Stated tolerance when an analytic value lies outside the bootstrap interval.
TOL = 0.05


def test_ishigami_sobol_indices():
    d = make_design(parse_study(ISHIGAMI))
    assert len(d) == 1024 * 5
    y = np.array([ishigami(r)["y"] for r in d.rows()])
    res = sobol_indices(d.problem(), y, output="y", seed=1)
    exact = ishigami_indices()
    for key in ("S1", "ST"):
        est, conf = getattr(res, key), getattr(res, f"{key}_conf")
        for i, ref in enumerate(exact[key]):
            assert abs(est[i] - ref) <= max(conf[i], TOL), (key, i, est[i], ref, conf[i])
    assert res.S1[2] == pytest.approx(0.0, abs=TOL)


def test_ishigami_second_order_interaction():
    d = make_design(parse_study(ISHIGAMI.replace("n = 1024", "n = 512\ncalc_second_order = true")))
    y = np.array([ishigami(r)["y"] for r in d.rows()])
    res = sobol_indices(d.problem(), y, calc_second_order=True)
    v = ishigami_indices()
    s13 = v["ST"][2]  # x1·x3 is the only interaction, S13 = ST3
    assert abs(res.S2[0, 2] - s13) <= max(res.S2_conf[0, 2], 0.1)
    assert abs(res.S2[0, 1]) < 0.1 and abs(res.S2[1, 2]) < 0.1


def test_sobol_refuses_failed_rows():
    d = make_design(parse_study(ISHIGAMI.replace("n = 1024", "n = 16")))
    y = np.ones(len(d))
    y[3] = np.nan
    with pytest.raises(InputError, match="1 of 80 rows have no finite value"):
        sobol_indices(d.problem(), y)
    with pytest.raises(InputError, match="not a multiple of 5"):
        sobol_indices(d.problem(), y[:-1])


OAT = """
[study]
name = "oat"
evaluator = "linear"
outputs = ["y", "y2", "const"]
[parameters]
x1 = 2.0
x2 = 3.0
c_x2 = 1.0
[design]
type = "oat"
[design.perturbations]
"x1 +50 %" = { x1 = "+50 %" }
"x2 -10 %" = { x2 = "-10 %" }
"x1 to 0" = { x1 = 0.0 }
"""


def test_oat_change_and_flags(tmp_path):
    path = tmp_path / "oat.toml"
    path.write_text(OAT)
    summary = run_study(path, workers=1, progress=False)
    assert summary.rows_done == 4 and summary.rows_failed == 0
    rep = write_report(path, tmp_path / "report")
    with open(rep["files"]["oat_changes"]) as fh:
        table = {(r["perturbation"], r["output"]): r for r in csv.DictReader(fh)}
    # y = x1 + x2 = 5 nominal; y2 = 25
    expect = {("x1 +50 %", "y"): (20.0, False), ("x1 +50 %", "y2"): (44.0, True),
              ("x2 -10 %", "y"): (-6.0, False), ("x2 -10 %", "y2"): (-11.64, False),
              ("x1 to 0", "y"): (-40.0, True), ("x1 to 0", "y2"): (-64.0, True),
              ("x1 to 0", "const"): (0.0, False)}
    for key, (pct, flag) in expect.items():
        assert float(table[key]["change_percent"]) == pytest.approx(pct), key
        assert table[key]["flagged"] == str(flag), key
    assert (tmp_path / "report" / "oat_changes.png").stat().st_size > 1000


def test_oat_threshold_and_zero_nominal():
    rows = oat_changes(["nominal", "a", "b"], {"u": np.array([0.0, 0.0, 1.0]), "v": np.array([-2.0, -1.5, -3.0])},
                       threshold_percent=30)
    r = {(x["perturbation"], x["output"]): x for x in rows}
    assert r["a", "u"]["change_percent"] == 0.0 and math.isnan(r["b", "u"]["change_percent"])
    assert r["a", "v"]["change_percent"] == pytest.approx(25.0) and not r["a", "v"]["flagged"]
    assert r["b", "v"]["change_percent"] == pytest.approx(-50.0) and r["b", "v"]["flagged"]


def test_summary_stats():
    s = summary_stats([2.0, 4.0, 6.0, np.nan])
    assert s["n"] == 3 and s["mean"] == 4.0 and s["sd"] == pytest.approx(2.0)
    assert s["cv_percent"] == pytest.approx(50.0) and s["rdiff_percent"] == pytest.approx(100.0)
    g = group_stats([1.0, 3.0, 10.0, 30.0], ["a", "a", "b", "b"])
    assert [x["group"] for x in g] == ["a", "b"]
    assert g[0]["mean"] == 2.0 and g[1]["rdiff_percent"] == pytest.approx(100.0)
    assert math.isnan(summary_stats([0.0, 0.0])["cv_percent"])


def test_saltelli_report(tmp_path):
    path = tmp_path / "ish.toml"
    path.write_text(ISHIGAMI.replace("n = 1024", "n = 256"))
    run_study(path, workers=1, progress=False)
    rep = write_report(path, tmp_path / "rep", group_by=None)
    files = rep["files"]
    for k in ("design_outputs", "summary_stats", "sobol_indices", "sobol_figure", "histograms", "report"):
        assert k in files, k
    with open(files["sobol_indices"]) as fh:
        rows = list(csv.DictReader(fh))
    assert [r["parameter"] for r in rows] == ["x1", "x2", "x3"]
    assert float(rows[1]["S1"]) == pytest.approx(0.442, abs=0.1)


def test_group_stats_keep_choices_of_different_types_apart():
    rows = group_stats([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [1, True, "a", 2.5, 1, True])
    assert [(r["group"], r["n"]) for r in rows] == [(1, 2), (True, 2), ("a", 1), (2.5, 1)]
    assert rows[0]["mean"] == 3.0 and rows[1]["mean"] == 4.0  # 1 → {1, 5}; true → {2, 6}
