"""One compartment of the shared MRI knee in 3-D FE (CalculiX) and in EF on the same surfaces (#11).

The femur is driven down along the knee's superior axis (its other translations and rotations
held, the tibia fixed) to the depth at which EF balances ``--force`` N; FE and EF are then
compared at that depth and at the FE's force (EF re-solved to carry it). Printed: the set-up
(surfaces, crop, wedge meshing) time, the mesh (wedges, nodes, DOF, elements through the
thickness), FE wall time per load case against EF's for the same case and their ratio, and
force, contact area, peak and mean pressure of each (docs/fe3d.md). Target of the issue: a
load case with ≥ 3 elements through the cartilage in ≤ 2 min wall.

Run: python3 benchmarks/knee_fe_vs_ef.py [--compartment medial] [--force 700] [--layers 3] [--nlgeom] [--steps 1] [--first-increment 1]
     [--force-control] [--out DIR]
     (≈ 1.5 min on 2 cores at the default mesh)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
LABELS = SHARED / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


def main() -> None:
    from articular.fe.solid3d.knee import compartment_ef, compartment_model, knee_compartment
    from articular.fe.solid3d.run import run_solid
    from articular.geometry.knee import knee_from_label_map

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compartment", default="medial")
    ap.add_argument("--force", type=float, default=700.0)
    ap.add_argument("--layers", type=int, default=3)
    ap.add_argument("--faces", type=int, default=30_000, help="femoral cartilage faces before cropping")
    ap.add_argument("--nlgeom", action="store_true", help="finite strains (St Venant-Kirchhoff: softens in compression)")
    ap.add_argument("--steps", type=int, default=1)
    ap.add_argument("--first-increment", type=float, default=1.0)
    ap.add_argument("--force-control", action="store_true",
                    help="approach to half the EF depth, then push with --force (instead of driving to EF's depth)")
    ap.add_argument("--keep", default=None, help="folder for CalculiX's files")
    ap.add_argument("--out", default=None, help="folder for knee_fe_vs_ef.json and knee_fe_vs_ef.png (tibial maps)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    comp = knee_compartment(knee_from_label_map(LABELS, target_faces=args.faces), args.compartment)
    t_ef = time.perf_counter()
    ef_f = compartment_ef(comp, force_N=args.force)
    ef_s = time.perf_counter() - t_ef
    depth = 0.5 * ef_f["depth_mm"] if args.force_control else ef_f["depth_mm"]
    model, info = compartment_model(comp, depth, layers=args.layers, nlgeom=args.nlgeom, steps=args.steps,
                                    first_increment=args.first_increment,
                                    force_N=args.force if args.force_control else None)
    print(f"set-up (surfaces, crop, wedges) {time.perf_counter() - t0 - ef_s:.1f} s; mesh {json.dumps(info)}; "
          f"{3 * info['nodes']} DOF, {info['layers']} elements through the cartilage")
    r = run_solid(model, workdir=args.keep, keep_files=args.keep is not None)
    print(r.message)
    print(f"FE {r.wall_s:.1f} s per load case (target 120 s: ratio {120 / r.wall_s:.2f}); EF {ef_s:.3f} s for the "
          f"same case: FE / EF = {r.wall_s / ef_s:.0f}")
    if not r.steps_completed:
        return
    s = r.surface("tibial", "articular")
    fe = {"depth_mm": -float(r.reference_displacement_mm["femoral"][-1][2]) - comp.gap_mm,
          "force_N": -float(r.reference_force_N["femoral"][-1][2]), "contact_area_mm2": s.contact_area_mm2,
          "peak_pressure_MPa": s.peak_pressure_MPa, "mean_pressure_MPa": s.mean_pressure_MPa}
    rows = {"FE": fe, "EF at FE depth": compartment_ef(comp, depth_mm=fe["depth_mm"]),
            "EF at FE force": compartment_ef(comp, force_N=fe["force_N"])}
    keys = ("depth_mm", "force_N", "contact_area_mm2", "peak_pressure_MPa", "mean_pressure_MPa")
    print(f"{'':16s}" + "".join(f"{k:>20s}" for k in keys))
    for name, row in rows.items():
        print(f"{name:16s}" + "".join(f"{row[k]:20.3f}" for k in keys))
    ef = rows["EF at FE force"]
    diff = {k: 100 * abs(fe[k] - ef[k]) / (0.5 * (fe[k] + ef[k])) for k in keys[2:]}
    for k, v in diff.items():
        print(f"  {k}: % difference FE vs EF at the same force {v:.1f} %")
    if args.out:
        write_outputs(Path(args.out), comp, s, fe, rows, diff, info, r)


def write_outputs(out: Path, comp, surf, fe: dict, rows: dict, diff: dict, info: dict, result) -> None:
    """The table as JSON and the tibial pressure of FE and of EF at the FE's force, one colour range."""
    import numpy as np

    from articular.contact.ef import ElasticFoundation, Layer
    from articular.contact.equilibrium import solve_equilibrium
    from articular.geometry.surface import Surface
    from articular.reports.figures import surface_maps_png

    out.mkdir(parents=True, exist_ok=True)
    (out / "knee_fe_vs_ef.json").write_text(json.dumps(
        {"compartment": comp.name, "rows": rows, "percent_difference_at_equal_force": diff, "mesh": info,
         "fe_wall_s": result.wall_s, "fe_message": result.message, "frame": "knee frame: z superior, y medial",
         "units": {"depth": "mm", "force": "N", "area": "mm2", "pressure": "MPa"}}, indent=2))
    ef_model = ElasticFoundation(comp.femoral, comp.tibial, layer_a=Layer(comp.femoral_thickness_mm, 10.0, 0.45),
                                 layer_b=Layer(comp.tibial_thickness_mm, 10.0, 0.45))
    b = solve_equilibrium(ef_model, np.array([0.0, 0.0, -fe["force_N"]]),
                          free_translations=(False, False, True)).state.side("b")
    fe_surface = Surface(surf.coordinates_mm, surf.faces)
    view = dict(view_dir=(0.0, 0.0, -1.0), up=(1.0, 0.0, 0.0), label="contact pressure (MPa)",
                orientation={"medial": (0.0, 1.0, 0.0)})
    panels = [dict(surface=fe_surface, values=surf.face_pressure_MPa, marker=surf.peak_location_mm,
                   title=f"FE (CalculiX): {fe['force_N']:.0f} N, peak {fe['peak_pressure_MPa']:.2f} MPa", **view),
              dict(surface=comp.tibial, values=b.pressure_MPa,
                   title=f"EF at the same force: peak {rows['EF at FE force']['peak_pressure_MPa']:.2f} MPa", **view)]
    path = surface_maps_png(out / "knee_fe_vs_ef.png", panels,
                            title=f"{comp.name} tibial cartilage of the shared MRI knee, seen from above")
    print(f"wrote {out / 'knee_fe_vs_ef.json'} and {path}")


if __name__ == "__main__":
    main()
