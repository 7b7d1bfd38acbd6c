#!/usr/bin/env python
"""Speed benchmark of articular's elastic-foundation (EF) contact, against OpenSim 4.6.

A script, not a test: run it on the machine you want figures for::

    python benchmarks/ef_speed.py                 # everything that is available
    python benchmarks/ef_speed.py --json out.json # also write the figures as JSON
    python benchmarks/ef_speed.py --no-opensim --no-knee --repeats 10   # quick
    python benchmarks/ef_speed.py --profile       # cProfile of the solves (top functions)

What is timed (all on one core, see "Fairness" below)
-----------------------------------------------------
(a) One EF evaluation (both surfaces, full per-face pressure maps) of a ≈10 k × 10 k-face
    pair: a rigid convex spherical cap on a deformable plane (``cap_on_plane``) and a
    deformable ball in a deformable socket (``ball_in_socket``), plus ``evaluate_side`` (one
    surface: what the equilibrium solver iterates on).
(b) One force-controlled solve (``solve_equilibrium``) on the same pairs, from out of
    contact (approach) and warm-started.
(c) OpenSim 4.6 ``ElasticFoundationForce`` on one ≈10 k × 10 k pair — a closed sphere on a
    closed slab, since Simbody's mesh contact needs closed meshes — and articular on
    *exactly the same triangles and pose*; the ratio articular / OpenSim per evaluation.
(d) 101-frame gait-like batches with ``solve_motion`` (poses and loads varying smoothly):
    total and per-frame time; and a 101-frame displacement-driven ``evaluate_motion``.
(e) The real knee from ``../shared/data/knee_mri`` (femoral on tibial cartilage, per-face MRI
    thickness) at two resolutions, if ``articular.geometry.knee.knee_from_label_map`` exists
    (skipped, with the reason, otherwise): evaluation, solve and a 101-frame batch.

Targets reported against: one EF evaluation at least as fast as OpenSim's (articular also
returns per-face pressures, OpenSim only resultants), ≤ 50 ms per force-controlled frame,
a 101-frame cycle ≤ 5 s on one core.

Fairness
--------
* The process is pinned to one CPU (``os.sched_setaffinity``) *before* numpy is imported,
  so every thread it (or a library) starts later shares that core, and BLAS/OpenMP pools
  are capped at one thread by environment variables. Threads that did run are listed with
  their CPU time at the end (Embree builds its BVH with TBB; ray queries run on the
  calling thread).
* Same triangles, same pose, same stiffness: the OpenSim meshes are articular's surfaces
  scaled by 1e-3 (OpenSim works in metres) and written to OBJ files; the Simbody
  stiffness (N/m³, a pressure per unit depth) is set to articular's K/h (MPa/mm × 1e9), so
  both give the same resultant (printed, with the closed-form value, as a check).
* Both sides of the contact are evaluated by both codes (Simbody processes each mesh's
  springs with half their area; articular gives each surface its own pressure map).
* Every repetition recomputes from scratch: the body coordinate is nudged by ±1 nm (OpenSim)
  / the pose by ±1e-6 mm (articular) each repetition, which invalidates OpenSim's position
  stage (contact detection and forces rerun at ``realizeDynamics``). A repetition *without*
  the nudge is timed too, to show what a cached realization costs.
* OpenSim "evaluation" = ``setValue`` + ``realizeDynamics`` (contact detection + spring
  forces; the cheapest way to have the contact computed). Reading the resultant with
  ``getRecordValues`` recomputes the spring forces once more; that variant is timed as well.
  The ratio uses the cheaper one (conservative for articular).
* Each figure is the median of many repetitions after warm-up runs (the first, cold call
  builds the BVHs and is reported separately); the garbage collector is paused while timing.
"""

from __future__ import annotations

# --- one core, one thread per pool: before numpy (or anything that loads BLAS) ----------------
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
             "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "TBB_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

PINNED_CPU: int | None = None
PIN_NOTE = ""
if hasattr(os, "sched_setaffinity"):
    try:
        _cpus = sorted(os.sched_getaffinity(0))
        PINNED_CPU = _cpus[0]
        import sys as _sys

        if "--cpu" in _sys.argv[:-1]:  # read here: the pin must precede the numpy import
            PINNED_CPU = int(_sys.argv[_sys.argv.index("--cpu") + 1])
        os.sched_setaffinity(0, {PINNED_CPU})
    except OSError as _exc:  # pragma: no cover - depends on the machine
        PIN_NOTE = f"could not pin to one core ({_exc})"
else:  # pragma: no cover - not Linux
    PIN_NOTE = "os.sched_setaffinity is not available here: not pinned"

import argparse  # noqa: E402
import gc  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import articular  # noqa: E402
from articular.contact.ef import ElasticFoundation, Layer  # noqa: E402
from articular.contact.equilibrium import solve_equilibrium, solve_motion  # noqa: E402
from articular.contact.laws import CrushedLayerWarning, aggregate_modulus  # noqa: E402
from articular.geometry.primitives import plane_grid, spherical_cap  # noqa: E402
from articular.geometry.surface import Surface  # noqa: E402
from articular.geometry.transforms import rotation_matrix, translation  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[1]
DATA_DIR = REPO_ROOT.parent / "shared" / "data"

TARGET_SOLVE_S = 0.050
TARGET_CYCLE_S = 5.0
N_FRAMES = 101

# Cartilage-like layer: E = 10 MPa, ν = 0.45 → K ≈ 37.9 MPa; h = 2 mm → K/h ≈ 19 MPa/mm.
E_MPA, NU, H_MM = 10.0, 0.45, 2.0


# =============================================================================================
# Timing and thread bookkeeping
# =============================================================================================
def timed(fn, *, repeats: int, warmup: int = 2) -> dict:
    """Median (and spread) wall time of ``fn(i)`` over ``repeats`` calls, after warm-up."""
    for i in range(warmup):
        fn(i)
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    ts = []
    try:
        for i in range(repeats):
            t0 = time.perf_counter()
            fn(i)
            ts.append(time.perf_counter() - t0)
    finally:
        if was_enabled:
            gc.enable()
    q = np.percentile(ts, [25, 75])
    return {
        "median_s": statistics.median(ts),
        "min_s": min(ts),
        "p25_s": float(q[0]),
        "p75_s": float(q[1]),
        "repeats": repeats,
    }


def once(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def thread_cpu() -> dict[str, dict]:
    """CPU seconds of every thread of this process (Linux /proc), with the thread's name."""
    out: dict[str, dict] = {}
    task = Path("/proc/self/task")
    if not task.exists():
        return out
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    for t in task.iterdir():
        try:
            stat = (t / "stat").read_text()
            name = (t / "comm").read_text().strip()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / tick
        last_cpu = int(fields[36]) if len(fields) > 36 else -1
        out[t.name] = {"name": name, "cpu_s": cpu, "last_cpu": last_cpu}
    return out


_EMBREE_CHILD = r"""
import json, os, time
from pathlib import Path
def cpu():
    out = {}
    for t in Path("/proc/self/task").iterdir():
        f = (t / "stat").read_text().rsplit(")", 1)[1].split()
        out[t.name] = ((t / "comm").read_text().strip(), (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK"))
    return out
import numpy as np
from articular.geometry.primitives import plane_grid
from articular.geometry.raycast import RayCaster
s = plane_grid(60.0, 300)                      # 180 000 faces
rc = RayCaster(s)
before = cpu()
t0, c0 = time.perf_counter(), time.process_time()
rc.cast(np.array([[0.0, 0.0, 5.0]]), np.array([[0.0, 0.0, -1.0]]), 10.0)   # first cast: BVH build
build_wall, build_cpu = time.perf_counter() - t0, time.process_time() - c0
after_build = cpu()
rng = np.random.default_rng(0)
n = 1_000_000
o = np.column_stack([rng.uniform(-29, 29, (n, 2)), np.full(n, 5.0)])
d = np.tile([0.0, 0.0, -1.0], (n, 1))
t0, c0 = time.perf_counter(), time.process_time()
rc.cast(o, d, 10.0)
cast_wall, cast_cpu = time.perf_counter() - t0, time.process_time() - c0
after = cpu()
print(json.dumps({
    "cpus": len(os.sched_getaffinity(0)),
    "threads_before_build": len(before), "threads_after_build": len(after_build),
    "threads_after_cast": len(after),
    "build_wall_s": build_wall, "build_cpu_s": build_cpu,
    "cast_1M_rays_wall_s": cast_wall, "cast_1M_rays_cpu_s": cast_cpu,
    "cpu_by_thread_during_build": {k: [v[0], v[1] - before.get(k, (0, 0.0))[1]] for k, v in after_build.items()},
    "cpu_by_thread_during_cast": {k: [v[0], v[1] - after_build.get(k, (0, 0.0))[1]] for k, v in after.items()},
}))
"""


def embree_thread_check() -> dict:
    """Does embreex use more than one thread? Run a child process *without* the one-core pin
    and the one-thread variables, build a 180 k-face BVH and cast 1 M rays, and compare the
    threads and CPU time with the wall time."""
    import subprocess

    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                        "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "TBB_NUM_THREADS")}
    all_cpus = None
    if hasattr(os, "sched_getaffinity"):
        all_cpus = set(range(os.cpu_count() or 1))

    def unpin():  # the child starts with our one-CPU mask: widen it again
        if all_cpus:
            try:
                os.sched_setaffinity(0, all_cpus)
            except OSError:
                pass

    try:
        p = subprocess.run([sys.executable, "-c", _EMBREE_CHILD], env=env, capture_output=True, text=True,
                           timeout=300, preexec_fn=unpin)
        if p.returncode != 0:
            return {"skipped": f"child failed: {p.stderr.strip().splitlines()[-1] if p.stderr else p.returncode}"}
        return json.loads(p.stdout.strip().splitlines()[-1])
    except Exception as exc:  # noqa: BLE001
        return {"skipped": f"{type(exc).__name__}: {exc}"}


def ms(x: float | None) -> str:
    if x is None:
        return "—"
    return f"{1e3 * x:9.2f} ms" if x >= 1e-4 else f"{1e6 * x:9.1f} µs"


# =============================================================================================
# Geometry: the mesh pairs (mm, body frames)
# =============================================================================================
FLIP_X = rotation_matrix([1.0, 0.0, 0.0], np.pi)  # a proper rotation: keeps face orientation


def rotated(surface: Surface, T: np.ndarray, name: str) -> Surface:
    return Surface(surface.vertices @ T[:3, :3].T + T[:3, 3], surface.faces, name)


def cap_on_plane():
    """Rigid convex cap (R 20 mm, pole down, 10 086 faces) over a 2 mm layer on a plane."""
    cap = rotated(spherical_cap(20.0, 60.0, 41), FLIP_X, "cap R20")
    plane = plane_grid(40.0, 71, name="plane 40 mm", jitter=0.2)
    model = ElasticFoundation(cap, plane, layer_a=None, layer_b=Layer(H_MM, E_MPA, NU))
    pose0 = translation([0.0, 0.0, 20.0])  # pole touching the plane
    return model, pose0


def ball_in_socket():
    """Deformable ball (R 20) in a deformable concave socket (R 20.5), 10 086 faces each."""
    ball = rotated(spherical_cap(20.0, 70.0, 41), FLIP_X, "ball R20")
    cup = rotated(spherical_cap(20.5, 80.0, 41, inward=True), FLIP_X, "socket R20.5")
    lay = Layer(1.5, E_MPA, NU)
    model = ElasticFoundation(ball, cup, layer_a=lay, layer_b=lay)
    return model, np.eye(4)


def closed_sphere(radius_mm: float, n_rings: int, name: str = "sphere") -> Surface:
    """Closed sphere: two hemispherical caps of ``spherical_cap`` joined at the equator."""
    top = spherical_cap(radius_mm, 90.0, n_rings)
    v, f = top.vertices, top.faces
    nv = len(v)
    V = np.vstack([v, v * [1.0, 1.0, -1.0]])
    F = np.vstack([f, f[:, ::-1] + nv])  # mirrored copy, orientation restored
    rim = np.flatnonzero(np.abs(v[:, 2]) < 1e-9 * radius_mm)
    remap = np.arange(len(V))
    remap[rim + nv] = rim  # the mirrored rim vertex i is the same point as rim vertex i
    F = remap[F]
    used, inverse = np.unique(F, return_inverse=True)
    return Surface(V[used], inverse.reshape(-1, 3), name)


def closed_slab(size_mm: float, n: int, thick_mm: float, name: str = "slab") -> Surface:
    """Closed box: a fine n×n top grid at z = 0 (normal +z), two-triangle bottom, fan sides."""
    x = np.linspace(-size_mm / 2, size_mm / 2, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    top = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = [np.column_stack([a, b, c]), np.column_stack([a, c, d])]
    h = size_mm / 2
    bottom = np.array([[-h, -h, -thick_mm], [h, -h, -thick_mm], [h, h, -thick_mm], [-h, h, -thick_mm]])
    B = (n + 1) ** 2 + np.arange(4)
    faces.append(np.array([[B[0], B[2], B[1]], [B[0], B[3], B[2]]]))
    # Top boundary counter-clockwise seen from +z, each side over its bottom edge.
    for t, b0, b1 in ((idx[:, 0], B[0], B[1]), (idx[-1, :], B[1], B[2]),
                      (idx[::-1, -1], B[2], B[3]), (idx[0, ::-1], B[3], B[0])):
        faces.append(np.array([[b0, t[i + 1], t[i]] for i in range(n)] + [[b0, b1, t[-1]]]))
    return Surface(np.vstack([top, bottom]), np.vstack(faces), name)


def closed_pair():
    """OpenSim-compatible pair: closed sphere R 20 (10 092 faces) on a closed 40×40×20 slab
    (10 086 faces), rigid sphere on a layer with K/h ≈ 19 MPa/mm on the slab."""
    sphere = closed_sphere(20.0, 29, "sphere R20 (closed)")
    slab = closed_slab(40.0, 70, 20.0, "slab 40x40x20 (closed)")
    assert sphere.is_closed and slab.is_closed
    model = ElasticFoundation(sphere, slab, layer_a=None, layer_b=Layer(H_MM, E_MPA, NU))
    return model


def k_MPa_per_mm() -> float:
    return aggregate_modulus(E_MPA, NU) / H_MM


# =============================================================================================
# (a) and (b): articular on the ≈10 k × 10 k open pairs
# =============================================================================================
def bench_pair(name: str, model: ElasticFoundation, pose0: np.ndarray, load_N, repeats: int) -> dict:
    sa, sb = model.surfaces["a"], model.surfaces["b"]
    out: dict = {"pair": name, "faces_a": sa.n_faces, "faces_b": sb.n_faces,
                 "mean_edge_a_mm": sa.mean_edge_mm, "mean_edge_b_mm": sb.mean_edge_mm}
    warnings.simplefilter("ignore", CrushedLayerWarning)
    # The equilibrium pose for the load: evaluations are timed there (a loaded contact).
    t_cold, res = once(lambda: solve_equilibrium(model, load_N, pose_a=pose0))
    out["solve_cold_first_call_s"] = t_cold  # includes the lazy Embree BVH builds
    pose = res.pose_a
    st = res.state
    out["contact_faces_a"] = int(st.a.in_contact.sum())
    out["contact_faces_b"] = int(st.b.in_contact.sum())
    out["force_on_a_N"] = st.a.force_N.tolist()
    out["force_on_b_N"] = st.b.force_N.tolist()
    out["peak_pressure_MPa"] = float(max(st.a.pressure_MPa.max(), st.b.pressure_MPa.max()))
    nudge = [pose @ translation([0.0, 0.0, 1e-6 * (i % 2)]) for i in range(2)]
    out["evaluate"] = timed(lambda i: model.evaluate(nudge[i % 2], warn=False), repeats=repeats)
    primary = "a" if sa.n_faces < sb.n_faces else "b"
    out["evaluate_side_primary"] = primary
    out["evaluate_side"] = timed(lambda i: model.evaluate_side(primary, nudge[i % 2]), repeats=repeats)
    # Force-controlled solve: from out of contact (approach + normal search + Newton) …
    its = []

    def solve_approach(i):
        r = solve_equilibrium(model, load_N, pose_a=pose0)
        its.append(r.iterations)

    out["solve_approach"] = timed(solve_approach, repeats=max(3, repeats // 3), warmup=1)
    out["solve_approach"]["evaluations"] = int(np.median(its))
    out["solve_residual_N"] = float(res.residual_N)
    # … and warm-started from a nearby q (what every frame but the first of a motion does).
    q_start = res.q * 0.97
    its = []

    def solve_warm(i):
        r = solve_equilibrium(model, load_N, pose_a=pose0, approach=False, initial_q=q_start)
        its.append(r.iterations)

    out["solve_warm"] = timed(solve_warm, repeats=max(3, repeats // 3), warmup=1)
    out["solve_warm"]["evaluations"] = int(np.median(its))
    return out


# =============================================================================================
# (d): 101-frame gait-like batches
# =============================================================================================
def gait_profile(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Cycle fraction t and a double-hump load magnitude (N) for a 700 N subject."""
    t = np.linspace(0.0, 1.0, n)
    bw = 700.0
    stance = 0.35 + 2.2 * np.exp(-(((t - 0.15) / 0.07) ** 2)) + 1.9 * np.exp(-(((t - 0.48) / 0.08) ** 2))
    return t, bw * stance


def gait_knee_like(model, pose0, n: int):
    """Cap rolls and slides over the plane (prescribed AP/ML, flexion-like rotation); axial
    translation force-controlled under a double-hump load."""
    t, F = gait_profile(n)
    poses = np.empty((n, 4, 4))
    centre = pose0[:3, 3]
    for k, tk in enumerate(t):
        R = rotation_matrix([0, 1, 0], np.radians(20.0) * np.sin(2 * np.pi * tk), about_mm=centre)
        poses[k] = translation([4.0 * np.sin(2 * np.pi * tk), 1.5 * np.sin(4 * np.pi * tk), 0.0]) @ R @ pose0
    loads = np.column_stack([np.zeros(n), np.zeros(n), -F])
    kwargs = dict(free_translations=(False, False, True))
    return loads, poses, kwargs


def gait_hip_like(model, pose0, n: int):
    """Ball rotates in the socket (flexion ±30°, rotation ±5°); the load turns ±15° and
    follows a double hump; all three translations force-controlled."""
    t, F = gait_profile(n)
    poses = np.empty((n, 4, 4))
    for k, tk in enumerate(t):
        Rx = rotation_matrix([1, 0, 0], np.radians(30.0) * np.sin(2 * np.pi * tk))
        Rz = rotation_matrix([0, 0, 1], np.radians(5.0) * np.sin(4 * np.pi * tk))
        poses[k] = Rz @ Rx @ pose0
    ang = np.radians(15.0) * np.sin(2 * np.pi * t)
    az = np.radians(30.0) * np.cos(2 * np.pi * t)
    d = np.column_stack([np.sin(ang) * np.cos(az), np.sin(ang) * np.sin(az), -np.cos(ang)])
    loads = d * F[:, None]
    return loads, poses, {}


def bench_gait(name: str, model, pose0, maker, n: int) -> dict:
    loads, poses, kwargs = maker(model, pose0, n)
    warnings.simplefilter("ignore", CrushedLayerWarning)
    stamps = []

    def on_frame(k, r):
        stamps.append((time.perf_counter(), r.iterations, r.residual_N))

    gc.collect()
    t0 = time.perf_counter()
    results = solve_motion(model, loads, poses_a=poses, on_frame=on_frame, **kwargs)
    total = time.perf_counter() - t0
    times = np.diff(np.concatenate([[t0], [s[0] for s in stamps]]))
    its = np.array([s[1] for s in stamps])
    fmag = np.array([np.linalg.norm(r.state.b.force_N) for r in results])
    out = {
        "batch": name, "frames": n, "total_s": total, "per_frame_mean_s": total / n,
        "per_frame_median_s": float(np.median(times)), "per_frame_max_s": float(times.max()),
        "per_frame_p95_s": float(np.percentile(times, 95)),
        "first_frame_s": float(times[0]), "evaluations_mean": float(its.mean()),
        "evaluations_max": int(its.max()), "max_residual_N": float(max(s[2] for s in stamps)),
        "load_range_N": [float(np.linalg.norm(loads, axis=1).min()), float(np.linalg.norm(loads, axis=1).max())],
        "contact_force_range_N": [float(fmag.min()), float(fmag.max())],
    }
    # Displacement-driven counterpart: the solved poses, all frames in one evaluate_motion.
    solved = np.array([r.pose_a for r in results])
    tm = timed(lambda i: model.evaluate_motion(solved, warn=False), repeats=3, warmup=1)
    out["evaluate_motion_101_s"] = tm["median_s"]
    return out


# =============================================================================================
# (c): OpenSim 4.6 ElasticFoundationForce on the closed pair
# =============================================================================================
def write_obj(path: Path, surface: Surface, scale: float) -> None:
    with open(path, "w") as fh:
        fh.write(f"# {surface.name}: {surface.n_faces} faces, scaled by {scale:g}\n")
        for p in surface.vertices * scale:
            fh.write(f"v {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}\n")
        for f in surface.faces + 1:
            fh.write(f"f {f[0]} {f[1]} {f[2]}\n")


def bench_opensim(model: ElasticFoundation, pose_mm: np.ndarray, repeats: int,
                  sweep: dict[str, np.ndarray] | None = None) -> dict:
    """OpenSim's ElasticFoundationForce on articular's closed pair at ``pose_mm`` (A's pose;
    B is fixed to ground at identity), and at the poses of ``sweep`` (label → pose).
    Raises on any OpenSim problem (the caller reports it)."""
    import opensim as osim

    out: dict = {"version": osim.GetVersionAndDate()}
    k_si = k_MPa_per_mm() * 1e9  # MPa/mm → N/m³ (Pa/m)
    out["stiffness_N_per_m3"] = k_si
    tmp = Path(tempfile.mkdtemp(prefix="ef_speed_"))
    sa, sb = model.surfaces["a"], model.surfaces["b"]
    write_obj(tmp / "a.obj", sa, 1e-3)
    write_obj(tmp / "b.obj", sb, 1e-3)

    def build(with_force: bool):
        m = osim.Model()
        m.setName("ef_speed")
        m.setGravity(osim.Vec3(0.0))
        body = osim.Body("body_a", 1.0, osim.Vec3(0.0), osim.Inertia(1.0, 1.0, 1.0))
        m.addBody(body)
        joint = osim.FreeJoint("free_a", m.getGround(), body)
        m.addJoint(joint)
        ef = None
        if with_force:
            ga = osim.ContactMesh(str(tmp / "a.obj"), osim.Vec3(0.0), osim.Vec3(0.0), body, "mesh_a")
            gb = osim.ContactMesh(str(tmp / "b.obj"), osim.Vec3(0.0), osim.Vec3(0.0), m.getGround(), "mesh_b")
            m.addContactGeometry(ga)
            m.addContactGeometry(gb)
            ef = osim.ElasticFoundationForce()
            ef.setName("ef")
            # ContactParameters/ContactParametersSet are not wrapped in the Python bindings;
            # these convenience setters create and fill the force's first ContactParameters.
            ef.addGeometry("mesh_a")
            ef.addGeometry("mesh_b")
            ef.setStiffness(k_si)
            ef.setDissipation(0.0)
            ef.setStaticFriction(0.0)
            ef.setDynamicFriction(0.0)
            ef.setViscousFriction(0.0)
            m.addForce(ef)
        t_init, state = once(m.initSystem)
        cs = m.getCoordinateSet()
        coords = [cs.get(i) for i in range(cs.getSize())]
        return m, state, coords, ef, t_init

    m, state, coords, ef, t_init = build(True)
    out["init_system_s"] = t_init  # reads the OBJ files, builds Simbody's OBB trees
    # FreeJoint coordinates: three body-fixed X-Y-Z rotations, then three translations (m).
    T = pose_mm
    from scipy.spatial.transform import Rotation

    angles = Rotation.from_matrix(T[:3, :3]).as_euler("XYZ")
    values = list(angles) + list(T[:3, 3] * 1e-3)
    for c, v in zip(coords, values):
        c.setValue(state, float(v), False)
    tz = coords[5]
    z0 = float(values[5])

    def evaluate(i: int):
        tz.setValue(state, z0 + 1e-9 * (i % 2), False)  # invalidates Stage::Position
        m.realizeDynamics(state)  # contact detection + EF spring forces

    def evaluate_and_read(i: int):
        evaluate(i)
        return ef.getRecordValues(state)

    t_first, _ = once(lambda: evaluate(0))
    out["first_evaluation_s"] = t_first
    out["evaluate"] = timed(evaluate, repeats=repeats, warmup=3)
    out["evaluate_and_getRecordValues"] = timed(evaluate_and_read, repeats=repeats, warmup=1)
    out["cached_realize_no_change"] = timed(lambda i: m.realizeDynamics(state), repeats=repeats)

    evaluate(0)
    vals = ef.getRecordValues(state)
    rec = np.array([vals.get(i) for i in range(vals.size())])
    # Labels: ef.<body of mesh_a>.force.XYZ, torque.XYZ, then the same for mesh_b (ground).
    out["force_on_a_N"] = rec[0:3].tolist()
    out["force_on_b_N"] = rec[6:9].tolist()

    # Baseline: the same one-body model without the contact force (multibody overhead only).
    m0, s0, c0, _, _ = build(False)
    for c, v in zip(c0, values):
        c.setValue(s0, float(v), False)

    def evaluate_empty(i: int):
        c0[5].setValue(s0, z0 + 1e-9 * (i % 2), False)
        m0.realizeDynamics(s0)

    out["baseline_no_contact"] = timed(evaluate_empty, repeats=repeats)

    out["sweep"] = {}
    for label, T in (sweep or {}).items():
        vals6 = list(Rotation.from_matrix(T[:3, :3]).as_euler("XYZ")) + list(T[:3, 3] * 1e-3)
        for c, v in zip(coords, vals6):
            c.setValue(state, float(v), False)
        zk = float(vals6[5])

        def evaluate_k(i: int, zk=zk):
            tz.setValue(state, zk + 1e-9 * (i % 2), False)
            m.realizeDynamics(state)

        tk = timed(evaluate_k, repeats=repeats, warmup=2)
        evaluate_k(0)
        rv = ef.getRecordValues(state)
        tk["force_on_a_N"] = [rv.get(i) for i in range(3)]
        out["sweep"][label] = tk
    out["mesh_dir"] = str(tmp)
    return out


def bench_closed_articular(model: ElasticFoundation, pose: np.ndarray, repeats: int) -> dict:
    warnings.simplefilter("ignore", CrushedLayerWarning)
    t_first, st = once(lambda: model.evaluate(pose, warn=False))
    nudge = [pose @ translation([0.0, 0.0, 1e-6 * (i % 2)]) for i in range(2)]
    out = {
        "faces_a": model.surfaces["a"].n_faces, "faces_b": model.surfaces["b"].n_faces,
        "first_evaluation_s": t_first,
        "evaluate": timed(lambda i: model.evaluate(nudge[i % 2], warn=False), repeats=repeats),
        "evaluate_side_b": timed(lambda i: model.evaluate_side("b", nudge[i % 2]), repeats=repeats),
        "force_on_a_N": st.a.force_N.tolist(), "force_on_b_N": st.b.force_N.tolist(),
        "contact_faces_a": int(st.a.in_contact.sum()), "contact_faces_b": int(st.b.in_contact.sum()),
    }
    return out


def closed_pose(delta_mm: float) -> np.ndarray:
    """Sphere (R 20) centre above the slab top by R − δ, off the grid's symmetry lines."""
    return translation([0.31, -0.17, 20.0 - delta_mm])


SWEEP_DELTAS_MM = (0.25, 1.0)


# =============================================================================================
# (e): the real knee, if the knee module exists
# =============================================================================================
KNEE_LABEL_MAP = "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
#: Decimation targets of the femoral cartilage (knee_from_label_map's ``target_faces``):
#: the module's default, and a finer one whose tibial surface has ≈10 k faces.
KNEE_RESOLUTIONS = (30_000, 70_000)


def knee_model(knee) -> tuple[ElasticFoundation, np.ndarray]:
    """EF model of a :class:`articular.geometry.knee.KneeGeometry`, in a scene frame with
    z = superior, x = medial (orthogonalised), origin at the tibial articular centroid, so
    that the axial (compression) DOF is the scene z translation. Femur = A (loaded, moved),
    tibia = B (fixed); per-face thickness from the MRI; E 10 MPa, ν 0.45 on both."""
    z = np.asarray(knee.superior, float)
    z = z / np.linalg.norm(z)
    x = np.asarray(knee.medial, float)
    x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    R = np.vstack([x, np.cross(z, x), z])  # rows: scene axes in the label-map frame
    origin = np.average(knee.tibial.centroids, axis=0, weights=knee.tibial.areas)

    def to_scene(s: Surface) -> Surface:
        return Surface((s.vertices - origin) @ R.T, s.faces, s.name, check=False)

    fem, tib = to_scene(knee.femoral), to_scene(knee.tibial)
    model = ElasticFoundation(
        fem, tib,
        layer_a=Layer(np.asarray(knee.femoral_thickness.thickness_mm), E_MPA, NU),
        layer_b=Layer(np.asarray(knee.tibial_thickness.thickness_mm), E_MPA, NU),
    )
    return model, np.eye(4)


def gait_knee_mri(model, pose0, n: int):
    """Femur flexes 0–10° (about the medial axis 20 mm above its articular centroid) and
    slides ±2 mm anteroposteriorly; compression force-controlled under the double hump."""
    t, F = gait_profile(n)
    fem = model.surfaces["a"]
    centre = np.average(fem.centroids, axis=0, weights=fem.areas) + [0.0, 0.0, 20.0]
    poses = np.array([
        translation([0.0, 2.0 * np.sin(2 * np.pi * s), 0.0])
        @ rotation_matrix([1, 0, 0], np.radians(10.0) * np.sin(np.pi * s) ** 2, about_mm=centre)
        @ pose0
        for s in t
    ])
    loads = np.column_stack([np.zeros(n), np.zeros(n), -F])
    return loads, poses, dict(free_translations=(False, False, True))


def bench_knee(repeats: int, frames: int) -> list[dict] | dict:
    """The real MRI knee (tibiofemoral), if articular.geometry.knee is available."""
    try:
        from articular.geometry.knee import knee_from_label_map
    except ImportError as exc:
        return {"skipped": f"articular.geometry.knee.knee_from_label_map is not available ({exc})"}
    label = DATA_DIR / "knee_mri" / KNEE_LABEL_MAP
    if not label.exists():
        return {"skipped": f"label map not found at {label}"}
    warnings.simplefilter("ignore", CrushedLayerWarning)
    load = np.array([0.0, 0.0, -1000.0])
    free = dict(free_translations=(False, False, True))
    out = []
    for target in KNEE_RESOLUTIONS:
        t_build, knee = once(lambda: knee_from_label_map(label, target_faces=target))
        model, pose0 = knee_model(knee)
        sa, sb = model.surfaces["a"], model.surfaces["b"]
        r: dict = {"target_faces": target, "build_s": t_build, "faces_a": sa.n_faces, "faces_b": sb.n_faces,
                   "names": ["femoral", "tibial"], "mean_edge_mm": [sa.mean_edge_mm, sb.mean_edge_mm]}
        t_cold, res = once(lambda: solve_equilibrium(model, load, pose_a=pose0, **free))
        r["solve_cold_first_call_s"] = t_cold
        r["solve_evaluations"] = res.iterations
        r["force_on_b_N"] = res.state.b.force_N.tolist()
        r["contact_faces_a"] = int(res.state.a.in_contact.sum())
        r["contact_faces_b"] = int(res.state.b.in_contact.sum())
        nudge = [res.pose_a @ translation([0.0, 0.0, 1e-6 * (i % 2)]) for i in range(2)]
        r["evaluate"] = timed(lambda i: model.evaluate(nudge[i % 2], warn=False), repeats=repeats)
        r["solve_approach"] = timed(lambda i: solve_equilibrium(model, load, pose_a=pose0, **free),
                                    repeats=max(3, repeats // 3), warmup=1)
        try:
            r["gait"] = bench_gait(f"knee_mri_{target // 1000}k", model, pose0, gait_knee_mri, frames)
        except Exception as exc:  # noqa: BLE001 - report, do not stop
            r["gait"] = {"skipped": f"{type(exc).__name__}: {exc}"}
        out.append(r)
    return out


# =============================================================================================
# Report
# =============================================================================================
def verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("MET" if ok else "MISSED")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", type=Path, help="also write all figures to this JSON file")
    ap.add_argument("--repeats", type=int, default=40, help="repetitions per timed figure (median)")
    ap.add_argument("--frames", type=int, default=N_FRAMES, help="frames of the gait-like batches")
    ap.add_argument("--no-opensim", action="store_true", help="skip the OpenSim comparison")
    ap.add_argument("--no-knee", action="store_true", help="skip the real knee")
    ap.add_argument("--profile", action="store_true", help="cProfile a solve and a gait batch")
    ap.add_argument("--cpu", type=int, default=None, help="CPU to pin to (default: the first allowed)")
    args = ap.parse_args(argv)

    report: dict = {
        "machine": {
            "python": sys.version.split()[0], "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus_available": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "pinned_cpu": PINNED_CPU, "pin_note": PIN_NOTE, "numpy": np.__version__,
            "articular": articular.__version__,
        }
    }
    try:
        import embreex

        report["machine"]["embreex"] = getattr(embreex, "__version__", "?")
    except ImportError:
        pass
    print(f"articular {articular.__version__}, numpy {np.__version__}, Python {sys.version.split()[0]}")
    print(f"pinned to CPU {PINNED_CPU}" if PINNED_CPU is not None else PIN_NOTE)
    threads_start = thread_cpu()

    # (a), (b) -------------------------------------------------------------------------------
    print("\n[a/b] EF evaluation and force-controlled solve, ≈10k × 10k faces …", flush=True)
    m_plane, p_plane = cap_on_plane()
    m_sock, p_sock = ball_in_socket()
    pairs = [
        bench_pair("cap_on_plane", m_plane, p_plane, [0.0, 0.0, -1000.0], args.repeats),
        bench_pair("ball_in_socket", m_sock, p_sock, [300.0, 200.0, -2000.0], args.repeats),
    ]
    report["pairs"] = pairs

    # (c) ------------------------------------------------------------------------------------
    print("[c] OpenSim ElasticFoundationForce on the same closed pair …", flush=True)
    m_closed = closed_pair()
    delta = 0.5
    pose_closed = closed_pose(delta)
    closed_art = bench_closed_articular(m_closed, pose_closed, args.repeats)
    k = k_MPa_per_mm()
    closed_art["closed_form_force_N"] = k * np.pi * 20.0 * delta**2  # EF, rigid sphere: kπRδ²
    sweep = {f"delta_{d:g}_mm": closed_pose(d) for d in SWEEP_DELTAS_MM}
    closed_art["sweep"] = {}
    for label, T in sweep.items():
        nudge = [T @ translation([0.0, 0.0, 1e-6 * (i % 2)]) for i in range(2)]
        tk = timed(lambda i: m_closed.evaluate(nudge[i % 2], warn=False), repeats=args.repeats)
        stk = m_closed.evaluate(T, warn=False)
        tk["force_on_a_N"] = stk.a.force_N.tolist()
        tk["contact_faces_a"] = int(stk.a.in_contact.sum())
        tk["contact_faces_b"] = int(stk.b.in_contact.sum())
        d = float(label.split("_")[1])
        tk["closed_form_force_N"] = k * np.pi * 20.0 * d**2
        closed_art["sweep"][label] = tk
    report["closed_pair_articular"] = closed_art
    osim_res: dict
    if args.no_opensim:
        osim_res = {"skipped": "--no-opensim given"}
    else:
        try:
            osim_res = bench_opensim(m_closed, pose_closed, args.repeats, sweep)
        except ImportError as exc:
            osim_res = {"skipped": f"OpenSim is not installed ({exc}); pip install opensim"}
        except Exception as exc:  # noqa: BLE001 - any OpenSim failure must not stop the run
            osim_res = {"skipped": f"OpenSim failed: {type(exc).__name__}: {exc}",
                        "traceback": traceback.format_exc()}
    report["opensim"] = osim_res

    # (d) ------------------------------------------------------------------------------------
    print(f"[d] {args.frames}-frame gait-like batches with solve_motion …", flush=True)
    gaits = [
        bench_gait("knee_like_cap_on_plane", m_plane, p_plane, gait_knee_like, args.frames),
        bench_gait("hip_like_ball_in_socket", m_sock, p_sock, gait_hip_like, args.frames),
    ]
    report["gait"] = gaits

    # (e) ------------------------------------------------------------------------------------
    if args.no_knee:
        knee = {"skipped": "--no-knee given"}
    else:
        print("[e] real knee …", flush=True)
        try:
            knee = bench_knee(args.repeats, args.frames)
        except Exception as exc:  # noqa: BLE001 - a module still being written must not stop us
            knee = {"skipped": f"knee benchmark failed: {type(exc).__name__}: {exc}",
                    "traceback": traceback.format_exc()}
    report["knee"] = knee

    # threads --------------------------------------------------------------------------------
    threads_end = thread_cpu()
    print("[f] does embreex use more than one thread? (child process, not pinned) …", flush=True)
    report["embree_threads_unpinned"] = embree_thread_check()
    report["threads"] = {
        "count_at_start": len(threads_start), "count_at_end": len(threads_end),
        "per_thread": [
            {"tid": tid, **info, "cpu_s_since_start": info["cpu_s"] - threads_start.get(tid, {}).get("cpu_s", 0.0)}
            for tid, info in sorted(threads_end.items(), key=lambda kv: int(kv[0]))
        ],
    }

    # ----------------------------------------------------------------------------------------
    print_report(report)
    if args.profile:
        profile(m_plane, p_plane, m_sock, p_sock, args.frames)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2, default=float))
        print(f"\nfigures written to {args.json}")
    return 0


def print_report(r: dict) -> None:
    line = "─" * 96
    print("\n" + line)
    print(f"{'ARTICULAR EF SPEED':<40} one core ({'CPU ' + str(r['machine']['pinned_cpu']) if r['machine']['pinned_cpu'] is not None else 'not pinned'}),"
          f" {r['machine']['processor']}")
    print(line)
    print(f"{'pair':<17}{'faces A×B':>15}{'in contact':>14}{'evaluate':>13}{'eval 1 side':>13}"
          f"{'solve cold':>13}{'solve warm':>13}")
    for p in r["pairs"]:
        print(f"{p['pair']:<17}{p['faces_a']:>7} × {p['faces_b']:<6}{p['contact_faces_a']:>6}/{p['contact_faces_b']:<7}"
              f"{ms(p['evaluate']['median_s']):>13}{ms(p['evaluate_side']['median_s']):>13}"
              f"{ms(p['solve_approach']['median_s']):>13}{ms(p['solve_warm']['median_s']):>13}")
    for p in r["pairs"]:
        print(f"  {p['pair']}: |F_b| {np.linalg.norm(p['force_on_b_N']):.1f} N, peak {p['peak_pressure_MPa']:.2f} MPa, "
              f"solve = {p['solve_approach']['evaluations']} one-side evaluations cold / "
              f"{p['solve_warm']['evaluations']} warm; first call (BVH builds) {ms(p['solve_cold_first_call_s']).strip()}")

    print(line)
    c = r["closed_pair_articular"]
    o = r["opensim"]
    print(f"OpenSim comparison: closed sphere ({c['faces_a']} faces) on closed slab ({c['faces_b']} faces), "
          f"δ = 0.5 mm, same triangles/pose/stiffness")
    print(f"  {'':<44}{'median':>12}{'min':>12}{'IQR':>22}")

    def row(label, t):
        print(f"  {label:<44}{ms(t['median_s']):>12}{ms(t['min_s']):>12}{ms(t['p25_s']).strip() + ' – ' + ms(t['p75_s']).strip():>22}")

    row("articular evaluate (both sides, per-face p)", c["evaluate"])
    row("articular evaluate_side (slab only)", c["evaluate_side_b"])
    ratio = None
    if "skipped" in o:
        print(f"  OpenSim comparison SKIPPED: {o['skipped']}")
    else:
        row("OpenSim setValue + realizeDynamics", o["evaluate"])
        row("OpenSim … + getRecordValues (resultant)", o["evaluate_and_getRecordValues"])
        row("OpenSim realizeDynamics, nothing changed", o["cached_realize_no_change"])
        row("OpenSim same model without contact", o["baseline_no_contact"])
        ratio = c["evaluate"]["median_s"] / o["evaluate"]["median_s"]
        ratio_rec = c["evaluate"]["median_s"] / o["evaluate_and_getRecordValues"]["median_s"]
        o["ratio_articular_over_opensim"] = ratio
        o["ratio_articular_over_opensim_with_record"] = ratio_rec
        print(f"  ratio articular / OpenSim per evaluation: {ratio:.2f} (vs realizeDynamics), "
              f"{ratio_rec:.2f} (vs realizeDynamics + getRecordValues)")
        print(f"  OpenSim {o['version']}; initSystem {ms(o['init_system_s']).strip()}, "
              f"first evaluation {ms(o['first_evaluation_s']).strip()}")
        print(f"  resultant on the sphere (N): OpenSim {np.round(o['force_on_a_N'], 2).tolist()}")
    print(f"  resultant on the sphere (N): articular {np.round(c['force_on_a_N'], 2).tolist()} "
          f"(slab side {np.round(c['force_on_b_N'], 2).tolist()}); closed form kπRδ² = {c['closed_form_force_N']:.1f}")
    print(f"  depth sweep   {'δ':>6}{'in contact (art.)':>19}{'articular':>12}{'OpenSim':>12}{'ratio':>8}"
          f"{'F articular':>13}{'F OpenSim':>11}{'kπRδ²':>9}")
    rows = [("delta_0.5_mm", {**c, "median_s": c["evaluate"]["median_s"]},
             None if "skipped" in o else {**o["evaluate"], "force_on_a_N": o["force_on_a_N"]})]
    rows += [(lab, c["sweep"][lab], None if "skipped" in o else o["sweep"].get(lab)) for lab in c["sweep"]]
    rows.sort(key=lambda x: float(x[0].split("_")[1]))
    for lab, a_, o_ in rows:
        d = float(lab.split("_")[1])
        ratio_k = None if o_ is None else a_["median_s"] / o_["median_s"]
        print(f"  {'':<14}{d:>5.2f} mm{a_['contact_faces_a']:>8}/{a_['contact_faces_b']:<9}{ms(a_['median_s']):>12}"
              f"{ms(None if o_ is None else o_['median_s']):>12}{'' if ratio_k is None else f'{ratio_k:8.2f}':>8}"
              f"{a_['force_on_a_N'][2]:>11.1f} N{'' if o_ is None else format(o_['force_on_a_N'][2], '9.1f') + ' N':>11}"
              f"{a_['closed_form_force_N']:>9.1f}")

    print(line)
    print(f"{'gait-like batch':<26}{'frames':>7}{'total':>10}{'mean/frame':>13}{'median':>12}{'p95':>12}{'max':>12}"
          f"{'1st frame':>12}{'evals':>7}")
    for g in r["gait"]:
        print(f"{g['batch']:<26}{g['frames']:>7}{g['total_s']:>8.2f} s{ms(g['per_frame_mean_s']):>13}"
              f"{ms(g['per_frame_median_s']):>12}{ms(g['per_frame_p95_s']):>12}{ms(g['per_frame_max_s']):>12}"
              f"{ms(g['first_frame_s']):>12}{g['evaluations_mean']:>7.1f}")
    print("  (evals: one-side EF evaluations per frame, mean; the 1st frame approaches from out of contact, the "
          "others are warm-started)")
    for g in r["gait"]:
        print(f"  {g['batch']}: loads {g['load_range_N'][0]:.0f}–{g['load_range_N'][1]:.0f} N, contact "
              f"{g['contact_force_range_N'][0]:.0f}–{g['contact_force_range_N'][1]:.0f} N, max residual "
              f"{g['max_residual_N']:.2g} N; displacement-driven evaluate_motion of the {g['frames']} solved "
              f"poses: {g['evaluate_motion_101_s']:.3f} s")

    print(line)
    knees = r["knee"]
    if isinstance(knees, dict):
        print(f"real knee: SKIPPED — {knees['skipped']}")
    else:
        print("real knee (../shared/data/knee_mri, femur on tibia, MRI thickness, compression DOF force-controlled)")
        print(f"  {'target_faces':<13}{'femoral × tibial':>18}{'in contact':>13}{'evaluate':>12}{'solve cold':>13}"
              f"{'101 frames':>12}{'mean/frame':>12}{'max frame':>12}")
        for k in knees:
            g = k["gait"]
            gtxt = (f"{g['total_s']:>10.2f} s{ms(g['per_frame_mean_s']):>12}{ms(g['per_frame_max_s']):>12}"
                    if "skipped" not in g else f"  gait skipped: {g['skipped']}")
            print(f"  {k['target_faces']:<13}{k['faces_a']:>9} × {k['faces_b']:<6}{k['contact_faces_a']:>6}/"
                  f"{k['contact_faces_b']:<6}{ms(k['evaluate']['median_s']):>12}{ms(k['solve_approach']['median_s']):>13}"
                  + gtxt)
        for k in knees:
            print(f"  target {k['target_faces']}: label map → surfaces + thickness {k['build_s']:.1f} s (not timed "
                  f"below); solve = {k['solve_evaluations']} one-side evaluations; force on tibia "
                  f"{np.round(k['force_on_b_N'], 1).tolist()} N")

    print(line)
    # Targets are for ≈10 k × 10 k pairs: the synthetic pairs; the knees are judged on their own below.
    solves = [p["solve_approach"]["median_s"] for p in r["pairs"]]
    gaits = list(r["gait"])
    worst_solve = max(solves)
    worst_frame = max(g["per_frame_mean_s"] for g in gaits)
    worst_max = max(g["per_frame_max_s"] for g in gaits)
    worst_cycle = max(g["total_s"] * N_FRAMES / g["frames"] for g in gaits)
    targets = {
        "evaluation_at_least_as_fast_as_opensim": None if ratio is None else bool(ratio <= 1.0),
        "force_controlled_solve_le_50ms": bool(worst_solve <= TARGET_SOLVE_S),
        "gait_frame_mean_le_50ms": bool(worst_frame <= TARGET_SOLVE_S),
        "every_gait_frame_le_50ms": bool(worst_max <= TARGET_SOLVE_S),
        "cycle_101_frames_le_5s": bool(worst_cycle <= TARGET_CYCLE_S),
    }
    r["targets"] = targets
    print("targets (≈10 k × 10 k pairs above)")
    print(f"  EF evaluation ≤ OpenSim's           : {verdict(targets['evaluation_at_least_as_fast_as_opensim'])}"
          + ("" if ratio is None else f"  (ratio {ratio:.2f})"))
    print(f"  force-controlled solve ≤ 50 ms      : {verdict(targets['force_controlled_solve_le_50ms'])}"
          f"  (slowest pair, from out of contact: {ms(worst_solve).strip()})")
    print(f"  gait frame ≤ 50 ms (mean per frame) : {verdict(targets['gait_frame_mean_le_50ms'])}"
          f"  (slowest batch: {ms(worst_frame).strip()} per frame)")
    print(f"  every single gait frame ≤ 50 ms     : {verdict(targets['every_gait_frame_le_50ms'])}"
          f"  (slowest frame: {ms(worst_max).strip()}; a lone spike is usually another process on the core)")
    print(f"  101-frame cycle ≤ 5 s on one core   : {verdict(targets['cycle_101_frames_le_5s'])}"
          f"  (slowest batch, scaled to {N_FRAMES} frames: {worst_cycle:.2f} s)")
    if isinstance(knees, list):
        r["targets_knee"] = {}
        for k in knees:
            g = k["gait"]
            tk = {
                "force_controlled_solve_le_50ms": bool(k["solve_approach"]["median_s"] <= TARGET_SOLVE_S),
                "gait_frame_mean_le_50ms": None if "skipped" in g else bool(g["per_frame_mean_s"] <= TARGET_SOLVE_S),
                "cycle_101_frames_le_5s": None if "skipped" in g else bool(g["total_s"] * N_FRAMES / g["frames"]
                                                                           <= TARGET_CYCLE_S),
            }
            r["targets_knee"][str(k["target_faces"])] = tk
            print(f"  real knee {k['faces_a']} × {k['faces_b']}: solve ≤ 50 ms {verdict(tk['force_controlled_solve_le_50ms'])}"
                  f" ({ms(k['solve_approach']['median_s']).strip()}), frame ≤ 50 ms (mean) "
                  f"{verdict(tk['gait_frame_mean_le_50ms'])}, cycle ≤ 5 s {verdict(tk['cycle_101_frames_le_5s'])}")

    print(line)
    th = r["threads"]
    busy = [t for t in th["per_thread"] if t["cpu_s_since_start"] > 0.0]
    print(f"threads: {th['count_at_start']} at start, {th['count_at_end']} at end; with CPU time during the run:")
    for t in busy:
        print(f"  tid {t['tid']:>8} {t['name']:<16} {t['cpu_s_since_start']:8.2f} s CPU (last on CPU {t['last_cpu']})")
    print("  (all threads inherit the one-CPU affinity; extra threads are library pools: OpenBLAS, TBB for "
          "Embree's BVH build)")
    e = r.get("embree_threads_unpinned", {})
    if "skipped" in e or not e:
        print(f"embreex threading check skipped: {e.get('skipped', 'not run')}")
    else:
        par = e["build_cpu_s"] / max(e["build_wall_s"], 1e-9)
        cast_par = e["cast_1M_rays_cpu_s"] / max(e["cast_1M_rays_wall_s"], 1e-9)
        workers = sum(1 for v in e["cpu_by_thread_during_cast"].values() if v[1] > 0)
        print(f"embreex without the pin ({e['cpus']} CPUs): threads {e['threads_before_build']} → "
              f"{e['threads_after_build']} after the first cast (lazy BVH build, CPU/wall {par:.2f}); "
              f"1 M rays: wall {e['cast_1M_rays_wall_s']:.3f} s, CPU {e['cast_1M_rays_cpu_s']:.3f} s "
              f"(CPU/wall {cast_par:.2f}), {workers} thread(s) busy while casting")
        print("  → the BVH build may use TBB worker threads; ray queries run on the calling thread only")


def profile(m_plane, p_plane, m_sock, p_sock, frames: int) -> None:
    import cProfile
    import pstats

    warnings.simplefilter("ignore", CrushedLayerWarning)
    for name, fn in (
        ("solve_equilibrium, ball_in_socket ×10",
         lambda: [solve_equilibrium(m_sock, [300.0, 200.0, -2000.0], pose_a=p_sock) for _ in range(10)]),
        (f"solve_motion, hip-like {frames} frames",
         lambda: solve_motion(m_sock, *gait_hip_like(m_sock, p_sock, frames)[:1],
                              poses_a=gait_hip_like(m_sock, p_sock, frames)[1])),
    ):
        pr = cProfile.Profile()
        pr.enable()
        fn()
        pr.disable()
        print(f"\ncProfile: {name} (top 18 by own time)")
        pstats.Stats(pr).sort_stats("tottime").print_stats(18)


if __name__ == "__main__":
    sys.exit(main())
