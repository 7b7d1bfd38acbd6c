"""Where the MRI knee's crushed faces lie under Rajagopal 2015's loads, and the angle between the
contact pairs (docs/knee_secondary_kinematics.md, session 18).

Runs ``articular gait --joint walker_knee_r`` on Rajagopal's walking trial as the slow test does
(its IK setup, CMC reserves, the shared MRI knee and Lenhart's ligaments), keeps each frame's
balanced state and prints, per frame with crushed faces, each one's compartment, tissue, place in
the tibia's axes (anterior, medial, superior from the tibial origin, mm), its ray depth, both
thicknesses and the angle between its normal and the opposing face's reversed normal; then the
share of each frame's tibial contact force carried by pairs beyond 30, 45 and 60°.

``--max-angle`` sets the EF's facing rule for the run (the knee pipeline's 45° by default; 90
repeats the run before the rule, which crushes faces in 14 of 51 frames).

Run: python3 docs/scripts/knee_crushed_faces.py [--frames 51] [--max-angle 90]   (≈ 1 min)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"


def angle_deg(fr) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(-np.einsum("ij,ij->i", fr.normals, fr.target_normals), -1, 1)))


def main() -> None:
    import articular.pipelines.knee_stance as ks
    from articular.pipelines.gait import run_gait

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=51)
    ap.add_argument("--max-angle", type=float, default=ks.KNEE_MAX_NORMAL_ANGLE_DEG)
    args = ap.parse_args()
    ks.KNEE_MAX_NORMAL_ANGLE_DEG = args.max_angle
    kept = []
    balance = ks.balance_knee

    def keep(model, femur, tibia, compartment, load, **kw):
        b = balance(model, femur, tibia, compartment, load, **kw)
        kept.append((model, b, kw.get("meniscus"), compartment, tibia))
        return b

    ks.balance_knee = keep
    tmp = Path(tempfile.mkdtemp())
    sys.path.insert(0, str(REPO / "tests"))
    from conftest import unpack_opensim_example   # the tests' layout of OpenSim's example folders

    d = unpack_opensim_example("rajagopal2015", tmp)
    s = run_gait(d / "subject_scaled_walk.osim", d / "motion_capture_walk.trc", d / "grf_walk.mot",
                 grf_setup=d / "grf_walk.xml", out_dir=tmp / "out", joint="walker_knee_r",
                 ik_setup=d / "ik_setup_walk.xml", reserves=d / "cmc_actuators.xml", n_frames=args.frames,
                 series_every=0, figures=False,
                 knee_label_map=SHARED / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd",
                 ligaments=SHARED / "jam_lenhart2015" / "lenhart2015.osim")
    peaks = s["medial_share_at_reaction_peaks"]
    print(f"facing rule {args.max_angle:g}°: {s['balanced_frames']}/{args.frames} balanced, "
          f"{s['frames_with_crushed_faces']} frames with crushed faces; medial share "
          f"{peaks['first_peak']['medial_share']:.3f} / {peaks['second_peak']['medial_share']:.3f}")
    print("frame  tibial force beyond 30/45/60° (share)")
    for k, (model, b, men, comp, tibia) in enumerate(kept):
        st = model.evaluate(pose_a=b.pose_femur, warn=False)
        fb = st.b
        c = fb.in_contact
        f = np.linalg.norm(fb.face_forces_N[c], axis=1)
        pair_angle = angle_deg(fb)   # once per frame: every face's, read below for the crushed ones
        ang = pair_angle[c]
        print(f"{k:5d}  " + "  ".join(f"{f[ang > a].sum() / f.sum():.3f}" for a in (30, 45, 60)))
        axes = np.array([tibia.anterior, np.cross(tibia.superior, tibia.anterior), tibia.superior])
        if tibia.side == "left":
            axes[1] *= -1   # medial
        for i in np.flatnonzero(fb.crushed):
            j = fb.target_face[i]
            where = (fb.centroids_mm[i] - tibia.origin_mm) @ axes.T
            h_fem = model.thickness["a"][j]
            print(f"       crushed tibial face {i}: {comp[i]} {'meniscus' if men[i] else 'cartilage'} at "
                  f"(A {where[0]:.1f}, M {where[1]:.1f}, S {where[2]:.1f}) mm, ray depth {fb.depth_mm[i]:.1f} mm, "
                  f"thickness {fb.thickness_mm[i]:.1f} + {h_fem:.1f} mm, pair angle {pair_angle[i]:.0f}°")
        if st.a.crushed.any():
            print(f"       {int(st.a.crushed.sum())} crushed femoral faces")


if __name__ == "__main__":
    main()
