"""``articular indent`` end to end, in a subprocess, as users run it."""

import csv
import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "articular.cli.main"]

#: The SPEC §5.3 case on a coarse mesh, shallow: a fraction of a second per solve.
COARSE_TOML = """\
[geometry]
sphere_radius = 40.0
femoral_cartilage = 2.3
tibial_cartilage = 2.1
[loading]
depth = 0.2
steps = 2
[materials.bone]
law = "linear"
E = 17200.0
nu = 0.39
[materials.femoral_cartilage]
law = "yeoh"
C10 = 1.4
C20 = 3.65
[materials.tibial_cartilage]
law = "yeoh"
C10 = 2.0
C20 = 4.5
[mesh]
radial_size = 1.0
cartilage_elements = 1
bone_elements = 1
[solver]
engine = "articular"
"""


def run(*args, check=True):
    p = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=300)
    if check and p.returncode != 0:
        raise AssertionError(f"exit {p.returncode}\nstdout:{p.stdout}\nstderr:{p.stderr}")
    return p


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("indent") / "coarse.toml"
    path.write_text(COARSE_TOML)
    return path


def test_help_documents_the_modes():
    out = run("indent", "--help").stdout
    for word in ("Usage", "--json", "--out", "--engine", "--convergence", "--levels", "--sobol", "--design",
                 "--group", "--workers"):
        assert word in out, word


def test_single_run_json_and_files(spec, tmp_path):
    p = run("indent", spec, "--json", "--out", tmp_path / "o")
    r = json.loads(p.stdout)  # stdout is the JSON object and nothing else
    for k in ("indentation_mm", "force_N", "contact_radius_mm", "peak_pressure_MPa", "engine", "elements", "wall_s",
              "converged", "message", "von_mises_peak_MPa"):
        assert k in r, k
    assert r["converged"] and r["engine"] == "articular" and r["indentation_mm"] == [0.1, 0.2]
    assert 0 < r["force_N"][0] < r["force_N"][1]
    o = tmp_path / "o"
    for f in ("curve.csv", "result.json", "force_indentation.png", "von_mises.png"):
        assert (o / f).is_file(), f
    with open(o / "curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["indentation_mm", "force_N", "contact_radius_mm", "peak_pressure_MPa",
                             "von_mises_femoral_MPa", "von_mises_tibial_MPa"]
    assert len(rows) == 2 and float(rows[1]["force_N"]) == pytest.approx(r["force_N"][1], rel=1e-5)
    assert json.loads((o / "result.json").read_text())["force_N"] == r["force_N"]


def test_table_output(spec):
    p = run("indent", spec)
    assert "force N" in p.stdout and "converged: 2 steps" in p.stdout


def test_bad_spec_is_a_message_not_a_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(COARSE_TOML.replace("C10 = 1.4", 'C10 = "abc"').replace('engine = "articular"', 'engine = "ansys"'))
    p = run("indent", bad, "--json", check=False)
    assert p.returncode == 2 and p.stdout == ""
    assert 'materials.femoral_cartilage.C10: must be a number, got "abc"' in p.stderr
    assert "solver.engine" in p.stderr and "Traceback" not in p.stderr
    broken = tmp_path / "broken.toml"
    broken.write_text("[geometry]\nsphere_radius = = 40\n")
    p = run("indent", broken, check=False)
    assert p.returncode == 2 and "broken.toml:2: invalid TOML" in p.stderr and "Traceback" not in p.stderr


def test_convergence_json(tmp_path):
    path = tmp_path / "nh.toml"
    path.write_text(COARSE_TOML.replace('law = "yeoh"\nC10 = 1.4\nC20 = 3.65', 'law = "neo_hookean"\nG = 2.0\nK = 100.0')
                    .replace('law = "yeoh"\nC10 = 2.0\nC20 = 4.5', 'law = "neo_hookean"\nG = 2.0\nK = 100.0'))
    r = json.loads(run("indent", path, "--convergence", "--levels", "3", "--json").stdout)
    f1, f2, f3 = r["forces_N"]
    assert abs(f2 - f3) < abs(f1 - f2)
    assert r["order"] > 1 and len(r["relative_error"]) == 3 and r["extrapolated_force_N"] > 0


@pytest.mark.slow
def test_sobol_batch_resumes(spec, tmp_path):
    out = tmp_path / "batch"
    r = json.loads(run("indent", spec, "--sobol", "2", "--group", "oa", "--seed", "1", "--out", out,
                       "--workers", "2", "--json").stdout)
    assert sorted(r["computed"]) == [0, 1] and r["failed"] == []
    assert [row["status"] for row in r["rows"]] == ["done", "done"]
    for f in ("batch.sqlite", "curves.csv", "summary.csv", "design.csv", "ensemble.png"):
        assert (out / f).is_file(), f
    again = json.loads(run("indent", spec, "--sobol", "2", "--group", "oa", "--seed", "1", "--out", out,
                           "--json").stdout)
    assert again["computed"] == [] and sorted(again["skipped"]) == [0, 1]
    # Same folder, a different design: refused with a message.
    p = run("indent", spec, "--sobol", "2", "--group", "healthy", "--out", out, check=False)
    assert p.returncode == 2 and "stored with other parameters" in p.stderr


def test_design_csv_batch_and_option_errors(spec, tmp_path):
    design = tmp_path / "design.csv"
    design.write_text("row,materials.femoral_cartilage.C10,materials.tibial_cartilage.C20\n"
                      "10,1.0,3.0\n11,1.8,5.0\n")
    p = run("indent", spec, "--design", design, "--out", tmp_path / "d", "--workers", "1")
    assert "computed 2" in p.stdout
    with open(tmp_path / "d" / "summary.csv") as fh:
        assert [row["row"] for row in csv.DictReader(fh)] == ["10", "11"]
    p = run("indent", spec, "--sobol", "6", "--out", tmp_path / "s", check=False)
    assert p.returncode == 2 and "power of 2" in p.stderr
    p = run("indent", spec, "--sobol", "4", check=False)
    assert p.returncode == 2 and "--out" in p.stderr
