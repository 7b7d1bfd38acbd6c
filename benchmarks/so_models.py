"""Static optimisation on OpenSim's example models: articular's QP against OpenSim's SO, timed in one run.

    python3 benchmarks/so_models.py [--models gait2354,gait2392,hamner2010,rajagopal2015] [--json FILE]

For each model of tests/data/opensim_models (laid out by the tests' own helper, the models and
ranges of ``tests/musculoskeletal/test_standard_models.py``): IK with the
model's own setup (OpenSim's tool, through articular), then over the right stance articular's
``run_static_optimization`` (its ID, filtered states, per-frame terms and QP) and OpenSim's
``StaticOptimization`` (AnalyzeTool, IPOPT), on the same kinematics and actuators; the ratio of
their wall times; the largest activation difference and the peak hip and knee reactions from
each (OpenSim JointReaction fed either force file). One core (BLAS and OpenMP capped at one
thread); the machine is shared, so rerun before quoting a number.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path[:0] = [str(TESTS), str(TESTS / "musculoskeletal")]  # the tests' layout of the examples and their table
from conftest import unpack_opensim_example  # noqa: E402
from test_standard_models import MODELS  # noqa: E402

from articular.musculoskeletal.joint_reaction import run_joint_reaction  # noqa: E402
from articular.musculoskeletal.opensim_ik import run_inverse_kinematics  # noqa: E402
from articular.musculoskeletal.static_optimization import (  # noqa: E402
    run_opensim_static_optimization,
    run_static_optimization,
)

#: Gait2392's comparison uses its stock SO actuators here (the tests use default reserves).
RESERVES = {"gait2392": "gait2392_SO_weak_Residual_Actuators.xml"}


def run_model(name: str, tmp: Path) -> dict:
    spec = MODELS[name]
    d = tmp / name
    d.mkdir()
    unpack_opensim_example(spec["folder"], d)
    model, setup, trc, grf, loads = (spec[k] for k in ("model", "setup", "trc", "grf", "loads"))
    reserves = RESERVES.get(name, spec["reserves"])
    ik_range, stance, knee = spec["ik_range"], spec["stance"], spec.get("knee", "knee_r")
    t0 = time.perf_counter()
    ik = run_inverse_kinematics(d / model, d / trc, setup_xml=d / setup, out_dir=d / "ik", time_range=ik_range)
    t_ik = time.perf_counter() - t0
    kw = dict(model_path=d / model, coordinates=ik, grf_mot_path=d / grf, grf_xml_path=d / loads,
              reserves=d / reserves, time_range=stance, lowpass_hz=6.0)
    t0 = time.perf_counter()
    ours = run_static_optimization(**kw, out_dir=d / "so")
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = run_opensim_static_optimization(**kw, out_dir=d / "osim_so")
    t_ref = time.perf_counter() - t0
    both = ref.success & ours.success
    names = list(ours.muscle_names)
    da = float(np.max(np.abs(ours.controls.select(names).data[both] - ref.controls.select(names).data[both])))
    joints = ("hip_r", knee)
    jr_ours = run_joint_reaction(d / model, ik, ours, d / grf, d / loads, out_dir=d / "jr", joints=joints)
    jr_ref = run_joint_reaction(d / model, ik, ref, d / grf, d / loads, out_dir=d / "jr_ref", joints=joints)
    peaks = {j: (float(jr_ours[j].resultant_N[both].max()), float(jr_ref[j].resultant_N[both].max())) for j in joints}
    return {"model": name, "muscles": len(names), "frames": int(ours.time_s.size), "ik_s": t_ik,
            "articular_so_s": t_ours, "opensim_so_s": t_ref, "opensim_over_articular": t_ref / t_ours,
            "opensim_failed_frames": len(ref.failed_times_s), "max_activation_difference": da,
            "peak_jrf_N": {j: {"articular": a, "opensim": b, "difference_percent": 100 * (a / b - 1)}
                           for j, (a, b) in peaks.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.models.split(","):
            rows.append(run_model(name.strip(), Path(tmp)))
            r = rows[-1]
            jr = "  ".join(f"{j} {v['difference_percent']:+.3f} %" for j, v in r["peak_jrf_N"].items())
            print(f"{r['model']:14s} {r['muscles']:3d} muscles {r['frames']:3d} frames | IK {r['ik_s']:5.1f} s | "
                  f"SO articular {r['articular_so_s']:5.1f} s, OpenSim {r['opensim_so_s']:5.1f} s "
                  f"(×{r['opensim_over_articular']:.2f}, {r['opensim_failed_frames']} failed) | "
                  f"max |Δa| {r['max_activation_difference']:.4f} | peak JRF vs OpenSim: {jr}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
