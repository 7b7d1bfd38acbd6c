"""SPEC §5.3's layered sphere–plane indentation: the own axisymmetric solver against the same problem in 3-D.

The knee variability study's case (docs/indent_example.toml: R 40 mm, Yeoh cartilage 2.3 / 2.1 mm on
17.2 GPa bone, 1.0 mm) solved by the own axisymmetric solver on its default mesh and by CalculiX as a quarter
3-D model of quadratic wedges (fe.solid3d.layered_indentation) at 0.8 mm in-plane elements, the bone in one
wedge. Prints the force, contact radius and peak pressure at each depth with their % differences, the 3-D mesh,
and both wall times with their ratio (the reason the study runs axisymmetric: docs/fe3d.md).

Run: python3 benchmarks/layered_indentation_3d.py [--radial-size 0.8] [--points 4]      (≈ 8 min on 2 cores)
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    from articular.fe.solid3d.layered_indentation import layered_indentation_3d
    from articular.fe.spec import load_indentation_spec, run_spec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radial-size", type=float, default=0.8, help="the 3-D model's in-plane element size (mm)")
    ap.add_argument("--points", type=int, default=4, help="depths sampled by the 3-D run (one CalculiX step each)")
    ap.add_argument("--bone-elements", type=int, default=1, help="wedges through the 3-D model's bone (17.2 GPa)")
    ap.add_argument("--spec", type=Path, default=REPO / "docs" / "indent_example.toml")
    args = ap.parse_args()
    spec = load_indentation_spec(args.spec)
    axi = run_spec(spec, engine="articular")
    print(f"axisymmetric (own solver): {axi.elements} elements, {axi.wall_s:.1f} s, converged {axi.converged}")
    spec3 = replace(spec, mesh=replace(spec.mesh, radial_size_mm=args.radial_size, bone_elements=args.bone_elements))
    c3 = layered_indentation_3d(spec3, points=args.points, timeout_s=6 * 3600)
    print(f"3-D quarter model (CalculiX, {c3.extra['threads']} threads): {c3.extra['wedges']} C3D15, "
          f"{c3.extra['nodes']} nodes ({3 * c3.extra['nodes']} DOF), {c3.wall_s:.0f} s, converged {c3.converged} "
          f"{c3.message}")
    print(f"{'depth mm':>9s}{'F axi N':>10s}{'F 3-D N':>10s}{'%':>7s}{'a axi':>8s}{'a 3-D':>8s}{'p axi':>8s}"
          f"{'p 3-D':>8s}{'%':>7s}")
    for k, d in enumerate(c3.indentation_mm):
        f, a, p = (float(np.interp(d, axi.indentation_mm, x)) for x in (axi.force_N, axi.contact_radius_mm,
                                                                        axi.peak_pressure_MPa))
        print(f"{d:9.3f}{f:10.1f}{c3.force_N[k]:10.1f}{100 * (c3.force_N[k] / f - 1):+7.2f}{a:8.2f}"
              f"{c3.contact_radius_mm[k]:8.2f}{p:8.2f}{c3.peak_pressure_MPa[k]:8.2f}"
              f"{100 * (c3.peak_pressure_MPa[k] / p - 1):+7.2f}")
    print(f"wall time 3-D / axisymmetric: {c3.wall_s / axi.wall_s:.0f}×")


if __name__ == "__main__":
    main()
