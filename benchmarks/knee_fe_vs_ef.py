"""One compartment of the shared MRI knee in 3-D FE (CalculiX) and in EF on the same surfaces (#11).

Times `articular ef-vs-fe` (articular.pipelines.knee_fe_vs_ef): the femur driven along the
knee's superior axis to the depth at which EF balances ``--force`` N (or pushed by the force
with ``--force-control``), both cartilages as extruded C3D15 wedge layers on rigid bones.
Prints the set-up (surfaces, crop, wedge meshing) time, the mesh (wedges, nodes, DOF, elements
through the thickness), FE wall time per load case against EF's for the same case and their
ratio, and the FE / EF rows (docs/fe3d.md). Target of the issue: a load case with ≥ 3
elements through the cartilage in ≤ 2 min wall.

Run: python3 benchmarks/knee_fe_vs_ef.py [--compartment medial] [--force 700] [--layers 3]
     [--force-control] [--out DIR]     (≈ 1.5 min on 2 cores)
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
LABELS = SHARED / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


def main() -> None:
    from articular.pipelines.knee_fe_vs_ef import QUANTITIES, knee_ef_vs_fe

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compartment", default="medial")
    ap.add_argument("--force", type=float, default=700.0)
    ap.add_argument("--layers", type=int, default=3)
    ap.add_argument("--faces", type=int, default=30_000, help="femoral cartilage faces before cropping")
    ap.add_argument("--force-control", action="store_true")
    ap.add_argument("--out", default=None, help="folder for ef_vs_fe.json and ef_vs_fe.png")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        s = knee_ef_vs_fe(LABELS, compartment=args.compartment, force_N=args.force, layers=args.layers,
                          force_control=args.force_control, surface_faces=args.faces, out=args.out or tmp)
    m, t = s["mesh"], s["timings_s"]
    print(f"set-up (surfaces, crop, wedges) {t['setup']:.1f} s; mesh {json.dumps(m)}; {3 * m['nodes']} DOF, "
          f"{m['layers']} elements through the cartilage")
    print(s["fe"]["message"])
    print(f"FE {t['fe']:.1f} s per load case (target 120 s: ratio {120 / t['fe']:.2f}); EF {t['ef']:.3f} s for the "
          f"same case: FE / EF = {t['fe_over_ef']:.0f}")
    if "rows" in s:
        print(f"{'':16s}" + "".join(f"{q:>24s}" for q in QUANTITIES))
        for name, row in s["rows"].items():
            print(f"{name:16s}" + "".join(f"{row[q]:24.3f}" for q in QUANTITIES))
        for q, d in s["difference_at_equal_force"].items():
            print(f"  {q}: % difference FE vs EF at the same force {d['percent']:.1f} %")


if __name__ == "__main__":
    main()
