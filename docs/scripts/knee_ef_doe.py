"""The hip study's DOE on the shared MRI knee: which EF (E, ν) lies closest to FE (docs/fe3d.md).

FE references: the medial compartment in CalculiX (E 10 MPa, ν 0.45, linear, wedge layers on
rigid bones) driven to the depths at which EF with those constants carries each of ``--loads``
N. For every (E, ν) of the grid EF is re-solved at each FE force, and the 2 mm² peak pressure
(a single face's peak is noisy over the grid) and the contact area are compared by % difference (SPEC §8); the grid's mean is minimised.

Run: python3 docs/scripts/knee_ef_doe.py [--loads 350 700] [--out results/knee_ef_doe]   (≈ 3 min)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"
LABELS = SHARED / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


def main() -> None:
    from articular.fe.solid3d.knee import compartment_ef, compartment_model, knee_compartment
    from articular.fe.solid3d.run import run_solid
    from articular.geometry.knee import knee_from_label_map
    from articular.studies.ef_doe import doe_heatmap_png, ef_doe

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loads", type=float, nargs="+", default=[350.0, 700.0])
    ap.add_argument("--out", default="knee_ef_doe")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    comp = knee_compartment(knee_from_label_map(LABELS, target_faces=30_000), "medial")
    refs = []
    for load in args.loads:
        depth = compartment_ef(comp, force_N=load)["depth_mm"]
        r = run_solid(compartment_model(comp, depth)[0])
        if not r.converged:
            raise SystemExit(f"FE at {load} N: {r.message}")
        s = r.surface("tibial", "articular")
        refs.append({"depth_mm": depth, "force_N": -float(r.reference_force_N["femoral"][-1][2]),
                     "peak_pressure_MPa": s.peak_pressure_MPa, "peak_pressure_2mm2_MPa": s.peak_pressure_2mm2_MPa,
                     "contact_area_mm2": s.contact_area_mm2,
                     "fe_wall_s": r.wall_s})
        print(f"FE reference: {refs[-1]}")
    doe = ef_doe(refs, lambda k, E, nu: compartment_ef(comp, force_N=refs[k]["force_N"], modulus_MPa=E, poisson=nu),
                 moduli_MPa=np.arange(2.0, 16.1, 2.0), poissons=[0.0, 0.15, 0.3, 0.4, 0.45],
                 quantities=("peak_pressure_2mm2_MPa", "contact_area_mm2"))
    (out / "knee_ef_doe.json").write_text(json.dumps({"references": refs, "doe": doe.to_dict()}, indent=2))
    forces = ", ".join(f"{r_['force_N']:.0f}" for r_ in refs)
    png = doe_heatmap_png(out / "knee_ef_doe.png", doe,
                          title=f"medial compartment of the shared MRI knee: EF against FE at {forces} N")
    at_10 = doe.mean_percent[list(doe.moduli_MPa).index(10.0), list(doe.poissons).index(0.45)]
    print(f"best EF: E {doe.best_modulus_MPa:g} MPa, nu {doe.best_poisson:g}: mean % difference "
          f"{doe.mean_percent.min():.1f} % (the FE's own E 10, nu 0.45 in EF: {at_10:.1f} %)")
    for row in doe.best_cases:
        print(f"  case {row['case']}: " + ", ".join(f"{q} FE {row['fe_' + q]:.2f} EF {row['ef_' + q]:.2f} "
                                                   f"({row['percent_' + q]:.1f} %)" for q in doe.quantities))
    print(f"wrote {out / 'knee_ef_doe.json'} and {png}")


if __name__ == "__main__":
    main()
