"""Study files and designs: validation before compute, reproducible designs within bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from articular.errors import InputError
from articular.studies.execute import run_study
from articular.studies import make_design, parse_study

HEAD = '[study]\nevaluator = "linear"\n'
PARAMS = """
[parameters]
x1 = { uniform = [2.0, 5.0] }
x2 = { normal = [10.0, 2.0], truncate = [7.0, 12.0] }
x3 = { normal = [0.0, 1.0] }
bone = { choices = ["rigid", "homogeneous", "cortical"] }
nu = 0.45
label = { fixed = "generic" }
"""


def study(design: str, params: str = PARAMS, head: str = HEAD):
    return parse_study(head + params + "\n[design]\n" + design)


@pytest.mark.parametrize("kind", ["sobol", "latin_hypercube"])
def test_sampling_reproducible_and_in_bounds(kind):
    s = study(f'type = "{kind}"\nn = 64\nseed = 7\n')
    d1, d2 = make_design(s), make_design(s)
    assert len(d1) == 64 and d1.names == ("x1", "x2", "x3", "bone", "nu", "label")
    np.testing.assert_array_equal(d1.values, d2.values)
    assert d1.hash() == d2.hash()
    other = make_design(study(f'type = "{kind}"\nn = 64\nseed = 8\n'))
    assert not np.array_equal(d1.values, other.values) and other.hash() != d1.hash()
    x1, x2 = d1.column("x1"), d1.column("x2")
    assert x1.min() >= 2.0 and x1.max() <= 5.0
    assert x2.min() >= 7.0 and x2.max() <= 12.0
    assert np.all(np.isfinite(d1.column("x3")))
    assert set(d1.column("bone")) == {"rigid", "homogeneous", "cortical"}
    rows = d1.rows()
    assert rows[0]["nu"] == 0.45 and rows[0]["label"] == "generic" and isinstance(rows[0]["bone"], str)
    assert d1.sampled == ("x1", "x2", "x3", "bone")


def test_lhs_is_stratified():
    d = make_design(study('type = "latin_hypercube"\nn = 50\nseed = 1\n', '[parameters]\nx = { uniform = [0.0, 1.0] }\n'))
    bins = np.floor(d.column("x") * 50).astype(int)
    assert sorted(bins) == list(range(50))


def test_sobol_balance_in_uniform():
    d = make_design(study('type = "sobol"\nn = 256\nseed = 0\n', '[parameters]\nx = { uniform = [0.0, 1.0] }\n'))
    counts = np.bincount(np.floor(d.column("x") * 16).astype(int), minlength=16)
    assert np.all(counts == 16)  # a 2^m Sobol net puts 256/16 points in each interval


def test_grid():
    s = study('type = "grid"\nlevels = { x1 = 4, x2 = [8.0, 9.0], x3 = 1, bone = ["rigid", "cortical"] }\n')
    d = make_design(s)
    assert len(d) == 4 * 2 * 1 * 2
    np.testing.assert_allclose(sorted(set(d.column("x1"))), [2.0, 3.0, 4.0, 5.0])
    assert set(d.column("x3")) == {0.0}
    assert d.rows()[-1] == {"x1": 5.0, "x2": 9.0, "x3": 0.0, "bone": "cortical", "nu": 0.45, "label": "generic"}
    d3 = make_design(study('type = "grid"\nlevels = 3\n', '[parameters]\na = { uniform = [0.0, 1.0] }\nb = { uniform = [0.0, 2.0] }\n'))
    assert len(d3) == 9 and d3.rows()[1] == {"a": 0.0, "b": 1.0}


def test_oat_rows():
    s = study("""type = "oat"
threshold_percent = 15
nominal = { x1 = 4.0 }
[design.perturbations]
"x1 +50 %" = { x1 = "+50 %" }
"x2 -25%" = { x2 = "-25%" }
"bone cortical" = { bone = "cortical" }
"nu and x3" = { nu = 0.3, x3 = 2.5 }
""")
    d = make_design(s)
    assert d.labels == ("nominal", "x1 +50 %", "x2 -25%", "bone cortical", "nu and x3")
    r = d.rows()
    assert r[0] == {"x1": 4.0, "x2": 10.0, "x3": 0.0, "bone": "rigid", "nu": 0.45, "label": "generic"}
    assert r[1]["x1"] == pytest.approx(6.0) and r[1]["x2"] == 10.0
    assert r[2]["x2"] == pytest.approx(7.5)
    assert r[3]["bone"] == "cortical" and r[3]["x1"] == 4.0
    assert r[4]["nu"] == 0.3 and r[4]["x3"] == 2.5
    assert s.design.threshold_percent == 15


@pytest.mark.parametrize("second", [False, True])
def test_saltelli_size_and_fixed(second):
    params = '[parameters]\na = { uniform = [0.0, 1.0] }\nb = { normal = [1.0, 0.1] }\nc = 3.0\n'
    s = study(f'type = "saltelli"\nn = 32\nseed = 2\ncalc_second_order = {str(second).lower()}\n', params)
    d = make_design(s)
    assert len(d) == 32 * ((2 * 2 + 2) if second else (2 + 2))
    assert d.sampled == ("a", "b") and np.all(d.column("c") == 3.0)
    np.testing.assert_array_equal(d.values, make_design(s).values)
    assert d.problem()["names"] == ["a", "b"]


def problems(text: str) -> list[str]:
    with pytest.raises(InputError) as err:
        parse_study(text, source="bad.toml")
    msg = str(err.value)
    assert msg.startswith("bad.toml: ")
    return msg.splitlines()[1:]


BAD = [
    ('[study]\nevaluator = "linear"\n[parameters]\nx = { uniform = [1.0, 1.0] }\n[design]\ntype = "sobol"\nn = 8\n',
     ["parameters.x.uniform: empty range"]),
    ('[study]\nevaluator = "linear"\n[parameters]\nx = { uniform = [0.0, 1.0] }\n[design]\ntype = "sobol"\nn = 100\n',
     ["design.n: Sobol sequences need a power of 2, got 100; use 64 or 128"]),
    ('[study]\nevaluator = "linear"\n[parameters]\nx = { uniform = [0.0, 1.0] }\n[design]\ntype = "sobol"\nn = 8\nsamples = 3\n',
     ["design.samples: unknown key"]),
    ('[study]\nevaluator = "no_such_module_xyz:f"\n[parameters]\nx = { uniform = [0.0, 1.0] }\n[design]\ntype = "sobol"\nn = 8\n',
     ["study.evaluator: 'no_such_module_xyz:f' is not a registered evaluator"]),
    ('[study]\nevaluator = "articular.studies.examples:nope"\n[parameters]\nx = 1.0\n[design]\ntype = "oat"\n'
     '[design.perturbations]\np = { y = 2.0 }\n',
     ["study.evaluator: 'articular.studies.examples:nope' is not a registered evaluator",
      "design.perturbations.p.y: unknown parameter 'y'"]),
    ('[study]\nevaluator = "linear"\n[parameters]\nx = { uniform = [0.0, 1.0] }\n[design]\ntype = "grid"\n'
     'levels = { x = 3, z = 2 }\n', ["design.levels.z: unknown parameter 'z'"]),
    ('[study]\nevaluator = "linear"\n[parameters]\nx = 1.0\n[design]\ntype = "oat"\nnominal = { q = 1 }\n'
     '[design.perturbations]\n"a b" = { x = "half" }\n',
     ["design.nominal.q: unknown parameter", 'design.perturbations."a b".x: \'half\' is not a change']),
    ('[study]\nevaluator = "linear"\n[parameters]\nx = { uniform = [0.0, 1.0], sigma = 2 }\n'
     'y = { normal = [1.0, -1.0] }\n[design]\ntype = "latin_hypercube"\nn = 10\n[extra]\na = 1\n',
     ["[extra]: unknown table", "parameters.x.sigma: unknown key", "parameters.y.normal: sd must be > 0"]),
    ('[study]\nevaluator = "linear"\n[parameters]\nx = { choices = ["a", "b"] }\n[design]\ntype = "saltelli"\nn = 16\n',
     ["parameters.x: a saltelli design needs continuous parameters"]),
    ('[study]\nevaluator = "linear"\n[parameters]\nx = 1.0\n[design]\ntype = "montecarlo"\n',
     ["design.type: expected one of"]),
    ('[study]\nname = "s"\n[parameters]\nx = 1.0\n', ["[design]: missing table", "study.evaluator: missing"]),
    ('[study\nevaluator = 1', ["not valid TOML"]),
]


@pytest.mark.parametrize("text,expected", BAD)
def test_bad_study_files(text, expected):
    if expected == ["not valid TOML"]:
        with pytest.raises(InputError, match="bad.toml: not valid TOML"):
            parse_study(text, source="bad.toml")
        return
    lines = problems(text)
    assert len(lines) == len(expected), lines
    for exp in expected:
        assert any(line.strip().startswith(exp) for line in lines), (exp, lines)


def test_evaluator_check_can_be_skipped():
    s = parse_study('[study]\nevaluator = "gone:f"\n[parameters]\nx = { uniform = [0.0, 1.0] }\n'
                    '[design]\ntype = "sobol"\nn = 4\n', check_evaluator=False)
    assert s.evaluator_path == "" and len(make_design(s)) == 4 and not math.isnan(make_design(s).values[0, 0])
    with pytest.raises(InputError, match="not registered, so the study cannot be run"):
        run_study(s, progress=False)
