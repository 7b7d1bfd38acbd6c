"""``articular gait`` on an OpenSim model it was not built with, driven by that model's own files.

Gait2354 (tests/data/opensim_models): 23 DOF, 54 Thelen2003Muscle muscles, the stock IK setup
with coordinate tasks and time range 0.4–1.6 s, the CMC actuators as reserves — the case that
could not run at all before (coordinate tasks refused, then a muscle flag Thelen rejects).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from articular.errors import InputError
from articular.pipelines.gait import run_gait


@pytest.fixture(scope="module")
def g2354(opensim_example) -> dict:
    d = opensim_example("gait2354")
    return {"model_path": d / "subject01_simbody.osim", "trc_path": d / "subject01_walk1.trc",
            "grf_mot": d / "subject01_walk_grf.mot", "grf_setup": d / "subject01_walk_grf.xml",
            "dir": d}


@pytest.fixture(scope="module")
def g2354_osim_ik(g2354, opensim_ik_tool) -> Path:
    """OpenSim's own IK of the stock setup (its InverseKinematicsTool, run directly): a user's IK file."""
    return opensim_ik_tool(g2354["dir"] / "subject01_Setup_IK.xml", g2354["model_path"], g2354["trc_path"],
                           g2354["dir"] / "opensim_ik")


def _cli(g: dict, out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "articular.cli.main", "gait", str(g["model_path"]), str(g["trc_path"]),
           str(g["grf_mot"]), "--grf-setup", str(g["grf_setup"]), "--out", str(out), "--frames", "51",
           "--series-every", "0", "--json", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def stock_run(g2354, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("g2354_stock")
    proc = _cli(g2354, out, "--ik-setup", str(g2354["dir"] / "subject01_Setup_IK.xml"),
                "--reserves", str(g2354["dir"] / "gait2354_CMC_Actuators.xml"))
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_stock_setup_runs_end_to_end(stock_run) -> None:
    s = stock_run
    assert s["frames"] == 51
    assert s["stance_s"][0] == pytest.approx(0.6182, abs=1 / 600)  # the same force plate as gait10dof18musc
    assert 2.0 < s["peak_jrf_BW"] < 4.0  # walking hip, volume-weighted SO (measured 3.38 BW)
    assert s["ik"]["marker_weights_source"].endswith("(IKTaskSet)")
    assert s["provenance"]["inputs"]["ik_setup"]["path"].endswith("subject01_Setup_IK.xml")


def test_user_ik_file_gives_the_same_loads(g2354, stock_run, g2354_osim_ik, tmp_path) -> None:
    """``--ik`` with OpenSim's own IK of the same setup (its tool run directly): the peak hip
    reaction agrees within 1 % (with OpenSim's published IK it was 3.37755 vs 3.37751 BW)."""
    proc = _cli(g2354, tmp_path / "out", "--ik", str(g2354_osim_ik),
                "--reserves", str(g2354["dir"] / "gait2354_CMC_Actuators.xml"))
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["peak_jrf_BW"] == pytest.approx(stock_run["peak_jrf_BW"], rel=0.01)
    assert any("--ik" in w for w in s["warnings"])
    assert s["ik"]["marker_weights_source"].startswith("none")
    assert not (tmp_path / "out" / "opensim" / "ik").exists()  # no IK was run


def test_left_stance_past_the_setup_range_fails_before_ik(g2354, tmp_path) -> None:
    with pytest.raises(InputError, match=r"calcn_l \(1\.245–2\.017 s.*0\.4–1\.6 s, the IK time range of subject01_Setup_IK"):
        run_gait(**{k: v for k, v in g2354.items() if k != "dir"}, out_dir=tmp_path / "out", joint="hip_l",
                 ik_setup=g2354["dir"] / "subject01_Setup_IK.xml")
    assert not (tmp_path / "out" / "opensim").exists()  # refused before OpenSim ran


def test_ik_and_ik_setup_are_exclusive(g2354, g2354_osim_ik, tmp_path) -> None:
    with pytest.raises(InputError, match="either --ik-setup.*or --ik"):
        run_gait(**{k: v for k, v in g2354.items() if k != "dir"}, out_dir=tmp_path / "out",
                 ik_setup=g2354["dir"] / "subject01_Setup_IK.xml",
                 ik_motion=g2354_osim_ik)


def test_so_setup_drives_the_static_optimisation(opensim_example, tmp_path) -> None:
    """Gait2392 with the lab's SO setup: its weak residual actuators (±1000 × 1 N) become the
    reserves and its cut-off the filter. As written (no filter: -1) raw IK asks the lumbar
    muscles for more than they have on some frames, and the error names the coordinates; with
    the cut-off set to 6 Hz (a one-line edit of the setup) the run completes."""
    d = opensim_example("gait2392")
    g = {"model_path": d / "subject01_simbody.osim", "trc_path": d / "subject01_walk1.trc",
         "grf_mot": d / "subject01_walk_grf.mot", "grf_setup": d / "subject01_walk_grf.xml"}
    stock = d / "setup_static_optimization.xml"
    with pytest.raises(InputError, match="either --so-setup.*or --reserves"):
        run_gait(**g, out_dir=tmp_path / "x", so_setup=stock, reserves=stock)
    text = stock.read_text()
    old = "<lowpass_cutoff_frequency_for_coordinates>      -1.00000000 </lowpass_cutoff_frequency_for_coordinates>"
    assert old in text
    six = d / "setup_static_optimization_6Hz.xml"
    six.write_text(text.replace(old, "<lowpass_cutoff_frequency_for_coordinates> 6 </lowpass_cutoff_frequency_for_coordinates>"))
    proc = _cli(g, tmp_path / "out", "--ik-setup", str(d / "subject01_Setup_IK.xml"), "--so-setup", str(six))
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["so"]["lowpass_hz"] == 6.0 and s["so"]["reserves"].endswith("gait2392_SO_weak_Residual_Actuators.xml")
    assert s["so"]["setup"]["time_range_s"] == [0.5, 2.0]
    assert 2.0 < s["peak_jrf_BW"] < 4.0  # measured 3.29 BW
    # as written: unfiltered raw IK at 0.7 s asks the lumbar joint for 118 N·m the muscles lack
    from articular.musculoskeletal.opensim_ik import run_inverse_kinematics
    from articular.musculoskeletal.so_setup import read_so_setup
    from articular.musculoskeletal.static_optimization import StaticOptimizationError, run_static_optimization

    setup = read_so_setup(stock)
    ik = run_inverse_kinematics(g["model_path"], g["trc_path"], setup_xml=d / "subject01_Setup_IK.xml",
                                out_dir=tmp_path / "ik", time_range=(0.6, 0.8))
    with pytest.raises(StaticOptimizationError, match=r"fall short on lumbar_extension [0-9.]+ N·m of"):
        run_static_optimization(g["model_path"], ik, g["grf_mot"], g["grf_setup"], out_dir=tmp_path / "so",
                                reserves=setup.reserves, lowpass_hz=setup.lowpass_hz, time_range=(0.68, 0.72))


def _id_setup(path: Path, *, lowpass="6", time_range="0 2.5", exclude="Muscles", loads="") -> Path:
    path.write_text(f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
  <InverseDynamicsTool name="walk">
    <time_range> {time_range}</time_range>
    <forces_to_exclude> {exclude}</forces_to_exclude>
    <external_loads_file>{loads}</external_loads_file>
    <lowpass_cutoff_frequency_for_coordinates>{lowpass}</lowpass_cutoff_frequency_for_coordinates>
  </InverseDynamicsTool>
</OpenSimDocument>
""")
    return path


def test_id_setup_sets_sos_inverse_dynamics(g2354, stock_run, tmp_path) -> None:
    """The lab's ID setup (the shared trial's walk_Setup_ID.xml: 6 Hz, Muscles excluded, its external
    loads named in a folder that is not there, and found beside the setup as OpenSim's example setups
    are read): the same loads as the default run (6 Hz is the default), and the summary says what was
    taken from it."""
    shared_id = Path(__file__).resolve().parents[3] / "shared" / "data" / "opensim_gait10dof18musc" / "walk_Setup_ID.xml"
    if not shared_id.is_file():
        pytest.skip(f"{shared_id} is absent")
    proc = _cli(g2354, tmp_path / "out", "--ik-setup", str(g2354["dir"] / "subject01_Setup_IK.xml"),
                "--reserves", str(g2354["dir"] / "gait2354_CMC_Actuators.xml"), "--id-setup", str(shared_id))
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    info = s["so"]["inverse_dynamics"]
    assert info["lowpass_hz"] == 6.0 and info["excluded"] == ["Actuators"] and info["time_range_s"] == [0.0, 2.5]
    assert info["external_loads"].endswith("the same as --grf-setup")
    assert s["peak_jrf_BW"] == pytest.approx(stock_run["peak_jrf_BW"], rel=1e-6)


def test_id_setup_disagreements_are_refused_before_opensim(g2354, g2354_osim_ik, tmp_path) -> None:
    run = {k: v for k, v in g2354.items() if k != "dir"}
    other = tmp_path / "other_grf.xml"
    other.write_text(g2354["grf_setup"].read_text().replace("calcn_r", "calcn_l", 1))
    broken = tmp_path / "broken_grf.xml"
    broken.write_text("<ExternalLoads><unclosed>")
    spaced = tmp_path / "spaced_grf.xml"
    spaced.write_text(g2354["grf_setup"].read_text().replace("\n", "\n  \n"))
    cases = [
        (_id_setup(tmp_path / "short.xml", time_range="0 0.7"), r"reaches past the kinematics.*widen the <time_range> of short\.xml"),
        (_id_setup(tmp_path / "loads.xml", loads=str(other)), r"names the external loads .*other_grf\.xml.*not --grf-setup"),
        (_id_setup(tmp_path / "broken.xml", loads=str(broken)), r"<external_loads_file> .*broken_grf\.xml: not readable XML"),
        (_id_setup(tmp_path / "nyquist.xml", lowpass="31"), r"low-pass 31 Hz \(--id-setup\) is at or above the Nyquist frequency 30 Hz"),
        (_id_setup(tmp_path / "nan.xml", lowpass="nan"), r"<lowpass_cutoff_frequency_for_coordinates> is 'nan'"),
        (_id_setup(tmp_path / "reversed.xml", time_range="2 1"), r"<time_range> '2 1'.*t0 < t1"),
        (_id_setup(tmp_path / "unknown.xml", exclude="Muscles NoSuchForce"), r"<forces_to_exclude> names \['NoSuchForce'\]"),
    ]
    for setup, match in cases:
        with pytest.raises(InputError, match=match):
            run_gait(**run, out_dir=tmp_path / setup.stem, id_setup=setup)
        assert not (tmp_path / setup.stem / "opensim").exists()
    # the same loads in other whitespace are the same loads
    proc = _cli(g2354, tmp_path / "spaced", "--ik", str(g2354_osim_ik),
                "--id-setup", str(_id_setup(tmp_path / "spaced.xml", loads=str(spaced))), "--frames", "3")
    assert proc.returncode == 0, proc.stderr
    so = Path(__file__).resolve().parents[1] / "data" / "opensim_models" / "gait2392" / "setup_static_optimization.xml"
    with pytest.raises(InputError, match=r"filters the coordinates at 6 Hz, --so-setup .* not at all \(-1\)"):
        run_gait(**run, out_dir=tmp_path / "lp", id_setup=_id_setup(tmp_path / "lp.xml"), so_setup=so)


@pytest.mark.slow
def test_the_knee_with_gait2354s_loads(g2354, g2354_osim_ik, tmp_path) -> None:
    """The MRI knee under a second model's loads (Gait2354: 54 Thelen muscles, OpenSim's IK of its setup):
    every frame balances (measured 21/21 and 51/51), the tendon exchange finds that model's own
    extensors, and the medial share at the reaction's second peak lies near the implants' 60–80 %
    (measured 0.85 at 4.6 BW; the first peak 0.38, below it, as with gait10dof18musc)."""
    shared = Path(__file__).resolve().parents[3] / "shared" / "data"
    proc = _cli(g2354, tmp_path / "knee", "--ik", str(g2354_osim_ik),
                "--reserves", str(g2354["dir"] / "gait2354_CMC_Actuators.xml"), "--joint", "knee_r",
                "--label-map", str(shared / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"),
                "--ligaments", str(shared / "jam_lenhart2015" / "lenhart2015.osim"), "--frames", "21")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["balanced_frames"] >= 19
    assert s["patellar_tendon"]["extensors"] == ["rect_fem_r", "vas_int_r"]
    assert 0.6 < s["medial_share_at_reaction_peaks"]["second_peak"]["medial_share"] < 0.9
    assert 3.5 < s["peak_jrf_BW"] < 6.0


@pytest.mark.slow
def test_the_knee_with_rajagopals_loads(opensim_example, tmp_path) -> None:
    """The MRI knee under Rajagopal 2015's loads (80 Millard muscles with frontal-plane lines of action,
    a patella body, its own IK setup and CMC actuators): every frame balances (21/21; 51/51 measured),
    its quadriceps reach the tibia through the patella so nothing is exchanged, and the medial share at
    both reaction peaks lies in the implants' 60–80 % (measured 0.69 and 0.65; 0.70 and 0.65 at 51
    frames) — which gait10dof18musc and Gait2354, without frontal-plane muscles, each miss at one peak
    (docs/knee_secondary_kinematics.md). No face is crushed: before the EF's facing rule
    (KNEE_MAX_NORMAL_ANGLE_DEG) 14 of 51 frames near the second peak were."""
    d = opensim_example("rajagopal2015")
    shared = Path(__file__).resolve().parents[3] / "shared" / "data"
    g = {"model_path": d / "subject_scaled_walk.osim", "trc_path": d / "motion_capture_walk.trc",
         "grf_mot": d / "grf_walk.mot", "grf_setup": d / "grf_walk.xml"}
    proc = _cli(g, tmp_path / "knee", "--ik-setup", str(d / "ik_setup_walk.xml"),
                "--reserves", str(d / "cmc_actuators.xml"), "--joint", "walker_knee_r",
                "--label-map", str(shared / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"),
                "--ligaments", str(shared / "jam_lenhart2015" / "lenhart2015.osim"), "--frames", "21")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["balanced_frames"] == 21
    assert "patellar_tendon" not in s and "no patellar tendon exchange" in s["reaction"]
    peaks = s["medial_share_at_reaction_peaks"]
    for which in ("first_peak", "second_peak"):
        assert 0.6 < peaks[which]["medial_share"] < 0.8, peaks
    assert 3.5 < s["peak_jrf_BW"] < 4.5  # measured 4.04 BW
    assert s["frames_with_crushed_faces"] == 0
    assert 8.0 < s["peak_pressure_MPa"] < 18.0  # 2 mm² peak of the clean frames, measured 13.2 MPa (18.9 before)
