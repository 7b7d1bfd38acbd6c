"""Speed of the biphasic solver (issue #13's target: creep of the SPEC sphere–plane over 1,000 s in
≤ 30 s on one core).

    OMP_NUM_THREADS=1 python3 benchmarks/biphasic_speed.py

SPEC §5.3's sphere–plane with both layers biphasic: the femoral cartilage (2.3 mm, articular
radius 40 mm, out to r = 16 mm) on its rigid bone against the tibial layer (2.1 mm, radius 20 mm) on
its own. Creep under 250 N for 1,000 s, 100 geometric steps from 1 s; cartilage E 10 MPa, ν 0.1,
k 2e-3 mm⁴/(N·s). Then the same tibial layer under a rigid, impermeable sphere (500 N, the earlier
case), and the confined creep example (300 steps). Prints wall times and the ratio to the target.
"""

from __future__ import annotations

import time
from pathlib import Path

from articular.fe.biphasic import BiphasicMaterial, geometric_times
from articular.fe.biphasic_contact import femoral_layer_mesh, layer_mesh, solve_sphere_contact
from articular.pipelines.biphasic import run_biphasic

TARGET_S = 30.0
EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"


def main() -> None:
    mat = BiphasicMaterial(E_MPa=10.0, nu=0.1, permeability_mm4_per_Ns=2e-3)
    mesh = layer_mesh(20.0, 2.1, n_through=6, fine_size_mm=0.2, fine_extent_mm=8.0)
    t = geometric_times(1000.0, 1.0, 100)
    femoral = femoral_layer_mesh(40.0, 2.3, 16.0, n_through=6, fine_size_mm=0.2, fine_extent_mm=8.0)
    t0 = time.perf_counter()
    two = solve_sphere_contact(mesh, mat, 40.0, t, load=lambda s: 250.0 if s > 0 else 0.0, femoral_mesh=femoral)
    wall = time.perf_counter() - t0
    print(f"SPEC §5.3 sphere–plane, two biphasic layers, 250 N for 1,000 s: {mesh.n_elements + femoral.n_elements} "
          f"elements, {t.size - 1} steps, {int(two.newton_iterations.sum())} Newton iterations, {wall:.1f} s (target "
          f"{TARGET_S:.0f} s: ratio {wall / TARGET_S:.2f}); approach {two.depth_mm[1]:.3f} → {two.depth_mm[-1]:.3f} mm, "
          f"fluid load support (tibial / femoral) {two.fluid_load_support[1]:.2f} / "
          f"{two.femoral_fluid_load_support[1]:.2f} → {two.fluid_load_support[-1]:.2f} / "
          f"{two.femoral_fluid_load_support[-1]:.2f}")
    t0 = time.perf_counter()
    hist = solve_sphere_contact(mesh, mat, 40.0, t, load=lambda s: 500.0 if s > 0 else 0.0)
    wall = time.perf_counter() - t0
    print(f"rigid sphere on the tibial layer, 500 N for 1,000 s: {mesh.n_elements} elements, {t.size - 1} steps, "
          f"{int(hist.newton_iterations.sum())} Newton iterations, {wall:.1f} s (target {TARGET_S:.0f} s: ratio "
          f"{wall / TARGET_S:.2f}); depth {hist.depth_mm[1]:.3f} → {hist.depth_mm[-1]:.3f} mm, fluid load support "
          f"{hist.fluid_load_support[1]:.2f} → {hist.fluid_load_support[-1]:.2f}")
    t0 = time.perf_counter()
    run_biphasic(EXAMPLES / "biphasic_confined_creep.toml")
    print(f"confined creep example (300 steps): {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
