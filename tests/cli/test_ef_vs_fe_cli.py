"""`articular ef-vs-fe`: refusals before anything is computed, and (slow) the whole run on the MRI."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

CLI = [sys.executable, "-m", "articular.cli.main", "ef-vs-fe"]


def run(*args, timeout=600):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("args, message", [
    (["--compartment", "patellar"], "compartment: expected medial or lateral, got 'patellar'"),
    (["--force", "-5"], "force: must be a positive number of newtons"),
    (["--poisson", "0.5"], r"ν in \[0, 0.5\)"),
    (["--layers", "0"], "layers: at least 1 element"),
])
def test_bad_options_are_refused_with_the_reason(knee_labels, args, message):
    p = run(knee_labels, *args)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert re.search(message, p.stderr), p.stderr


def test_an_unwritable_out_is_refused_before_computing(knee_labels, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    p = run(knee_labels, "--out", blocker / "sub", timeout=60)
    assert p.returncode == 2 and "--out" in p.stderr and "Traceback" not in p.stderr


def test_a_missing_label_map_is_named(tmp_path):
    p = run(tmp_path / "none.nrrd", timeout=60)
    assert p.returncode == 2 and "none.nrrd" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_ef_vs_fe_on_the_mri_writes_the_table_and_maps(knee_labels, tmp_path):
    p = run(knee_labels, "--out", tmp_path, timeout=900)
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


@pytest.mark.parametrize("args, message", [
    (["--hip"], "--hip needs --out DIR"),
    (["--hip", "--out", "OUT", "--instants", "15,120"], r"instants: percentages of the walking cycle \(0–100\), got \[15.0, 120.0\]"),
    (["--hip", "--out", "OUT", "--rings", "4"], "mesh density: n_rings 8–80"),
    ([], "give the knee's label map, or --hip"),
])
def test_the_hip_mode_refuses_bad_options_before_computing(tmp_path, args, message):
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    p = run(*args, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert re.search(message, p.stderr.replace("\n", " ").replace("│", " ")) or re.search(message, p.stderr), p.stderr
    assert not (tmp_path / "out").exists()


#: FE of the parametric hip (16 rings, three C3D15 layers, neo-Hookean G 13.6, K 1359 MPa, force control) measured
#: by CalculiX 2.20 with articular's 3-D tier (docs/fe3d.md): the two load peaks of the walking cycle.
HIP_FE = {
    15.0: {"force_N": 1750.49, "contact_area_mm2": 1358.67, "peak_pressure_MPa": 4.39, "peak_pressure_2mm2_MPa": 4.31,
           "mean_pressure_MPa": 1.63},
    49.0: {"force_N": 1653.45, "contact_area_mm2": 1423.46, "peak_pressure_MPa": 3.76, "peak_pressure_2mm2_MPa": 3.56,
           "mean_pressure_MPa": 1.54},
}


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_the_hip_doe_from_fe_cases_already_computed(tmp_path):
    """The hip study's method on two FE instants kept from an earlier run (no CalculiX run): EF with the FE
    material's own constants (ν 0.495) is far off — over 100 % in peak pressure and area — and the DOE finds an
    (E, ν) within 10 % of both on the mean (EF on the FE's 16-ring mesh here, for speed)."""
    from articular.pipelines.fe_store import save_store
    from articular.pipelines.hip_fe_vs_ef import store_settings

    out = tmp_path / "hip"
    out.mkdir()
    cases = {f"hip_{p:g}pc": {"name": f"hip_{p:g}pc", "percent_cycle": p, "converged": True, "message": "measured",
                              "wall_s": 350.0, "fe": fe} for p, fe in HIP_FE.items()}
    save_store(out / "fe_references.json", store_settings(16, 3, 75.0, 2), cases)
    p = run("--hip", "--out", out, "--instants", "15,49", "--ef-rings", "16", timeout=900)   # EF as coarse: seconds
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "hip_ef_vs_fe.json").read_text())
    assert s["timings_s"]["fe_this_run"] == 0.0 and [c["name"] for c in s["cases"]] == ["hip_15pc", "hip_49pc"]
    for c in s["cases"]:
        assert min(c["percent_own"].values()) > 80.0
    best = s["doe"]["best"]
    assert best["mean_percent"] < 10.0 and 0.3 <= best["poisson"] <= 0.475
    assert (out / "ef_doe.png").stat().st_size > 20_000 and "maps_png" not in s["files"]
    assert "DOE over (E, ν): best E" in p.stdout


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_the_hip_in_calculix_carries_its_joint_reaction(tmp_path):
    """One instant (the first load peak, 2.38 BW) in CalculiX, neo-Hookean, NLGEOM, force control (≈ 6 min).

    Measured: the femur's reference node carries the load (CalculiX's own force control), the pressure's
    resultant is 6 % above it (nodal stresses of a near-incompressible layer on a 2.5 mm in-plane mesh; on the
    knee and Hertz it is within 2 %), 2 mm² peak 4.31 MPa over 1359 mm², von Mises peak 4.3 MPa (acetabular)."""
    p = run("--hip", "--out", tmp_path, "--instants", "15", timeout=3600)
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "hip_ef_vs_fe.json").read_text())
    c = s["cases"][0]
    load = np.asarray(c["load_N"])
    assert c["fe"]["force_N"] == pytest.approx(np.linalg.norm(load), rel=1e-3)
    resultant = np.asarray(c["fe"]["pressure_resultant_N"])
    assert resultant @ -load / (load @ load) == pytest.approx(1.0, abs=0.12)      # measured 1.06
    assert 3.0 < c["fe"]["peak_pressure_2mm2_MPa"] < 6.0 and 1000 < c["fe"]["contact_area_mm2"] < 1800
    assert 1.0 < c["fe"]["von_mises_peak_MPa"]["acetabular"] < 8.0
    assert (tmp_path / "hip_ef_vs_fe.png").stat().st_size > 50_000
