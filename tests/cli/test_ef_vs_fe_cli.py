"""`articular ef-vs-fe`: refusals before anything is computed, and (slow) the whole run on the MRI."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "articular.cli.main", "ef-vs-fe"]


def run(*args, timeout=600):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def labels(shared_data):
    return shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


@pytest.mark.parametrize("args, message", [
    (["--compartment", "patellar"], "compartment: expected medial or lateral, got 'patellar'"),
    (["--force", "-5"], "force: must be a positive number of newtons"),
    (["--poisson", "0.5"], r"ν in \[0, 0.5\)"),
    (["--layers", "0"], "layers: at least 1 element"),
])
def test_bad_options_are_refused_with_the_reason(labels, args, message):
    p = run(labels, *args)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert re.search(message, p.stderr), p.stderr


def test_an_unwritable_out_is_refused_before_computing(labels, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    p = run(labels, "--out", blocker / "sub", timeout=60)
    assert p.returncode == 2 and "--out" in p.stderr and "Traceback" not in p.stderr


def test_a_missing_label_map_is_named(tmp_path):
    p = run(tmp_path / "none.nrrd", timeout=60)
    assert p.returncode == 2 and "none.nrrd" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_ef_vs_fe_on_the_mri_writes_the_table_and_maps(labels, tmp_path):
    p = run(labels, "--out", tmp_path, timeout=900)
    assert p.returncode == 0, p.stderr
    assert "% difference FE vs EF at the same force" in p.stdout
    s = json.loads((tmp_path / "ef_vs_fe.json").read_text())
    assert s["fe"]["converged"] and (tmp_path / "ef_vs_fe.png").stat().st_size > 20_000
    fe, ef = s["rows"]["fe"], s["rows"]["ef_at_fe_force"]
    assert ef["force_N"] == pytest.approx(fe["force_N"], rel=0.01)      # compared at equal force
    d = s["difference_at_equal_force"]["peak_pressure_MPa"]
    assert d["percent"] == pytest.approx(100 * abs(fe["peak_pressure_MPa"] - ef["peak_pressure_MPa"]) /
                                         (0.5 * (fe["peak_pressure_MPa"] + ef["peak_pressure_MPa"])))
    # ParaView files; each cartilage's von Mises peak: a contact of 3–5 MPa stresses the layers by a few MPa
    # (a confined layer under a contact is near hydrostatic: the bound is twice the peak pressure)
    for key in ("femoral_vtu", "tibial_vtu", "fe_tibial_vtp", "ef_tibial_vtp"):
        assert (tmp_path / s["files"][key].split("/")[-1]).stat().st_size > 10_000, key
    for part in ("femoral", "tibial"):
        assert 0.2 < s["fe_von_mises"][part]["peak_MPa"] < 2.0 * fe["peak_pressure_MPa"]
