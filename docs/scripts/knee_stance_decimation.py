"""The MRI knee through stance at three surface resolutions (docs/knee_secondary_kinematics.md).

The issue's check "results insensitive to mesh decimation": the shared walking trial's knee
(gait10dof18musc, articular's SO + OpenSim's JointReaction, the patellar tendon exchange) is
balanced at N frames with the femoral cartilage decimated to 30 k, 60 k (the default) and
120 k faces (the tibial compartments follow at the same face area). Printed per resolution:
frames balanced, the medial share and the 2 mm² peak pressure at both peaks of the reaction,
the largest 2 mm² peak, and the seconds per frame; then each resolution against 120 k.

Run: python3 docs/scripts/knee_stance_decimation.py [--frames 21]   (≈ 3 min for 21 frames)
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"
G = SHARED / "opensim_gait10dof18musc"
STANCE_R = (0.6183, 1.41)


def loads():
    from articular.musculoskeletal.joint_reaction import run_joint_reaction
    from articular.musculoskeletal.static_optimization import run_static_optimization

    trial = dict(model_path=G / "subject01.osim", coordinates=G / "reference" / "subject01_walk_IK.mot",
                 grf_mot_path=G / "subject01_walk_grf.mot", grf_xml_path=G / "subject01_walk_grf.xml")
    tmp = Path(tempfile.mkdtemp())
    so = run_static_optimization(**trial, out_dir=tmp / "so", reserves=G / "gait10dof_Reserve_Actuators.xml",
                                 time_range=STANCE_R)
    jr = run_joint_reaction(trial["model_path"], trial["coordinates"], so, trial["grf_mot_path"],
                            trial["grf_xml_path"], out_dir=tmp / "jr", joints=["knee_r"], apply_on="child",
                            express_in="child")["knee_r"]
    return so, jr


def main() -> None:
    from articular.io.motion import read_sto
    from articular.pipelines.knee_stance import knee_stance, reaction_peak_frames

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=21)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    so, jr = loads()
    t = jr.loads.time_s
    times = np.linspace(t[0], t[-1], args.frames)
    rows = {}
    for faces in (30_000, 60_000, 120_000):
        r = knee_stance(SHARED / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd", G / "subject01.osim",
                        read_sto(G / "reference" / "subject01_walk_IK.mot"), jr.loads, side="right",
                        ligaments_osim=SHARED / "jam_lenhart2015" / "lenhart2015.osim", times_s=times,
                        body_weight_N=jr.body_weight_N, muscle_forces=so.forces, surface_faces=faces)
        c = r.columns
        peaks = reaction_peak_frames(c, STANCE_R)
        p2 = np.fmax(c["medial_peak_pressure_2mm2_MPa"], c["lateral_peak_pressure_2mm2_MPa"])
        rows[faces] = dict(balanced=int(c["balanced"].sum()), per_frame=r.summary["timings_s"]["per_frame"],
                           share={n: float(c["medial_share"][k]) for n, k in peaks.items()},
                           peak={n: float(p2[k]) for n, k in peaks.items()}, time={n: float(c["time_s"][k])
                                                                                 for n, k in peaks.items()},
                           largest=float(np.nanmax(p2)), faces=(r.geometry.femoral.n_faces, r.geometry.tibial.n_faces))
    print(f"{args.frames} frames of the shared stance; femoral / tibial articular faces, frames balanced, "
          "medial share and 2 mm² peak (MPa) at the reaction's peaks, largest 2 mm² peak, s per frame")
    for faces, w in rows.items():
        cells = "  ".join(f"{n}: {w['share'][n]:.3f} / {w['peak'][n]:.2f} at {w['time'][n]:.3f} s" for n in w["share"])
        print(f"  {faces:>7,d}  ({w['faces'][0]:,d} / {w['faces'][1]:,d})  {w['balanced']}/{args.frames}  {cells}  "
              f"largest {w['largest']:.2f}  {w['per_frame']:.2f} s")
    ref = rows[120_000]
    for faces in (30_000, 60_000):
        w = rows[faces]
        for n in w["share"]:
            if n in ref["share"]:
                print(f"  {faces:,d} against 120,000, {n}: medial share {w['share'][n] - ref['share'][n]:+.3f}, "
                      f"2 mm² peak {100 * (w['peak'][n] / ref['peak'][n] - 1):+.1f} %")


if __name__ == "__main__":
    main()
