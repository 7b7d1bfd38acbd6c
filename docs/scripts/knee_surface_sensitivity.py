"""Peak pressure on the knee MRI against the surface reconstruction (docs/knee_surface_reconstruction.md).

Frictionless EF (E 10 MPa, ν 0.45 both layers), 1 BW (686.5 N) along the tibial plateau
normal, all femoral translations free; per tibial compartment the raw peak (one face) and the
peak of the pressure averaged over discs of 1, 2 and 4 mm², for Taubin 10, 20, 30, 60, 120
and two decimation levels. ≈ 8 s per row. Run: python3 docs/scripts/knee_surface_sensitivity.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from articular.contact import ElasticFoundation, Layer, solve_equilibrium
from articular.contact.metrics import neighbourhood_peak
from articular.geometry.knee import knee_from_label_map

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
BW = 70.0 * 9.80665
DISCS = (1.0, 2.0, 4.0)


def row(smoothing: int, faces: int) -> dict:
    k = knee_from_label_map(DATA, smoothing_iterations=smoothing, target_faces=faces)
    model = ElasticFoundation(k.femoral, k.tibial, layer_a=Layer(k.femoral_thickness.thickness_mm, 10.0, 0.45),
                              layer_b=Layer(k.tibial_thickness.thickness_mm, 10.0, 0.45))
    res = solve_equilibrium(model, -BW * k.tibial_normal)
    b = res.state.b
    out = {"smoothing": smoothing, "faces": faces, "tibial_faces": k.tibial.n_faces,
           "mean_face_mm2": float(k.tibial.areas.mean())}
    for comp in ("medial", "lateral"):
        sel = k.tibial_compartment == comp
        p = np.where(sel, b.pressure_MPa, 0.0)
        out[f"{comp}_raw"] = float(p.max())
        for disc in DISCS:
            out[f"{comp}_{disc:g}mm2"] = neighbourhood_peak(b.centroids_mm, b.areas_mm2, p, disc)[0]
    return out


def main(argv: list[str]) -> None:
    rows = []
    settings = [(s, 30_000) for s in (10, 20, 30, 60, 120)] + [(30, 60_000), (60, 60_000), (30, 120_000)]
    keys = None
    for smoothing, faces in settings:
        t = time.perf_counter()
        r = row(smoothing, faces)
        r["s"] = time.perf_counter() - t
        rows.append(r)
        keys = keys or list(r)
        print(" | ".join(f"{r[k]:.3g}" if isinstance(r[k], float) else str(r[k]) for k in keys), flush=True)
    print(" | ".join(keys))


if __name__ == "__main__":
    main(sys.argv[1:])
