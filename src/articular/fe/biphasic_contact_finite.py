"""A rigid, impermeable sphere pressed into a neo-Hookean biphasic layer, in finite strain.

The finite-strain counterpart of :func:`articular.fe.biphasic_contact.solve_sphere_contact` (one
layer bonded to rigid bone, its rim free and free-draining): the layer is
:mod:`articular.fe.biphasic_finite`'s neo-Hookean mixture, and the contact is measured in the
current configuration. At each Gauss point of the top faces (reference position X, current
x = X + u) the sphere's centre is c = (0, h + R − d) and the overclosure ``δ = R − |x − c|``; the
penalty energy is Σ w ψ(δ) with w the point's reference area and ψ′ the rounded linear penalty of
:func:`articular.fe.contact.penalty_pressure`. The contact force therefore acts along the sphere's
normal at the current point (frictionless, finite sliding on the rigid sphere), and the load
equation is the vertical force Σ w ψ′(δ)(−n_z) = F. Contact tangents are complex-step derivatives,
like the layer's. A top pressure node is sealed while it lies inside the sphere and free-draining
otherwise: each step is solved on a drainage set, which is then held after :data:`MAX_SET_UPDATES`
re-solves of the step on the set its solution gives, as in the small-strain solver.

Newton is kept on its feet (docs/biphasic.md says what failed without each): updates are halved
while an element's J would fall below :data:`MIN_J`; the depth moves at most
:data:`DEPTH_STEP_FRACTION` of the layer per iteration; each step is first solved with the penalty
over :data:`SOFT_START`; and a step Newton cannot take at once is approached through
:data:`CONTINUATION_PARTS` of its own load.

Reported pressures are per current area; the fluid load support integrates the fluid pressure
over the loaded part of the current top surface.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu

from articular.errors import InputError
from articular.fe.biphasic import BiphasicMaterial, _first_step_warning, check_history
from articular.fe.biphasic_contact import MAX_SET_UPDATES, BiphasicContactHistory, _top_faces
from articular.fe.biphasic_finite import _COMPLEX_STEP, _assemble, _geometry, _kinematics, _solid_von_mises
from articular.fe.mesh import AxisymmetricMesh


class _Inverted(Exception):
    """A Newton update would turn an element inside out however far it is shortened."""


#: Newton updates are halved up to this many times while they would make an element's J fall below MIN_J.
MAX_HALVINGS = 12
MIN_J = 0.05
#: Largest change of the sphere's depth in one Newton iteration, as a share of the layer's thickness.
DEPTH_STEP_FRACTION = 0.02
#: The first Newton solve of each step uses the penalty divided by this.
SOFT_START = 10.0
#: Parts in which a step's load is approached (the same step's equations) when Newton fails to take it at once.
CONTINUATION_PARTS = (1, 2, 4, 8, 16, 32)


def _rounded_penalty(c, eps: float, c0: float):
    """ψ′(c) of :func:`articular.fe.contact.penalty_pressure` for an overclosure ``c``, complex-safe."""
    cr = np.real(c)
    return np.where(cr <= 0, 0.0 * c, np.where(cr < c0, eps * c * c / (2 * c0), eps * (c - 0.5 * c0)))


def _contact(xq, d, R: float, top_z: float, eps: float, c0: float):
    """Per Gauss point: overclosure, ψ′, and the gradient parts (on x_r, x_z and d) of w ψ (w applied later)."""
    cz = top_z + R - d
    dr, dz = xq[..., 0], xq[..., 1] - cz
    dist = np.sqrt(dr * dr + dz * dz)
    c = R - dist
    p = _rounded_penalty(c, eps, c0)
    n_r, n_z = dr / dist, dz / dist
    return c, p, -p * n_r, -p * n_z  # ∂ψ/∂x_r and ∂ψ/∂x_z; ∂ψ/∂d equals the latter (∂δ/∂d = −n_z)


def solve_sphere_contact_finite(
    mesh: AxisymmetricMesh,
    material: BiphasicMaterial,
    sphere_radius_mm: float,
    times_s: Sequence[float],
    *,
    load: Callable[[float], float],
    control: str = "force",
    penalty_MPa_per_mm: float | None = None,
    max_iterations: int = 80,
) -> BiphasicContactHistory:
    """Indent the neo-Hookean layer of ``mesh`` (:func:`~articular.fe.biphasic_contact.layer_mesh`) with a
    rigid sphere through ``times_s`` (module docstring); arguments as the small-strain solver's."""
    if control not in ("force", "depth"):
        raise InputError(f"sphere contact: control must be 'force' or 'depth', got {control!r}")
    R = float(sphere_radius_mm)
    if not (math.isfinite(R) and R > 0):
        raise InputError(f"sphere radius {sphere_radius_mm} mm must be > 0")
    t = check_history(times_s, load, "sphere contact")
    faces = _top_faces(mesh)
    if faces.radius.max() >= R:
        raise InputError(f"sphere radius {R} mm: the layer ({faces.radius.max():.3g} mm) reaches past the sphere's "
                         "equator; use a smaller layer radius")
    sets = mesh.node_sets
    corners = np.unique(mesh.elements[:, :4])
    p_index = -np.ones(mesh.n_nodes, dtype=np.int64)
    p_index[corners] = np.arange(corners.size)
    g = _geometry(mesh, p_index)
    n_u, n_p = 2 * mesh.n_nodes, corners.size
    top_z = float(mesh.nodes_mm[sets["top"], 1].max())
    depth_cap = DEPTH_STEP_FRACTION * float(np.ptp(mesh.nodes_mm[:, 1]))
    fixed = np.unique(np.r_[2 * sets["axis"], 2 * sets["bottom"], 2 * sets["bottom"] + 1])
    free_u = np.setdiff1d(np.arange(n_u), fixed)
    nf = free_u.size
    i_d = nf + n_p  # unknowns [u free, p, d]
    top_nodes = sets["top"][p_index[sets["top"]] >= 0]
    top_p, side_p = p_index[top_nodes], p_index[sets["side"]][p_index[sets["side"]] >= 0]
    lam, mu = material.lame_MPa
    corners_top = np.intersect1d(sets["top"], mesh.elements[:, :4])
    h_e = float(np.min(np.diff(np.unique(np.round(mesh.nodes_mm[corners_top, 0], 12)))))
    eps = penalty_MPa_per_mm or 1e3 * (material.aggregate_modulus_MPa + mu) / h_e
    penalty = [eps]  # the penalty in use: a softer one first, as a start for Newton (below)
    c0 = 1e-4 * h_e
    warnings = list(_first_step_warning(mesh, material, float(t[1]), ("top", "side")))
    q = faces.radius.size
    X = np.column_stack([faces.radius, np.full(q, top_z)])
    cols = np.stack([2 * faces.nodes, 2 * faces.nodes + 1], axis=-1)  # (q, 3, 2) u DOFs of each point's face
    gl = np.polynomial.legendre.leggauss(3)
    dN_face = np.stack([gl[0] - 0.5, -2 * gl[0], gl[0] + 0.5], axis=-1)  # (3 points, 3 nodes) ∂N/∂ξ
    centre = p_index[int(sets["top"][np.argmin(mesh.nodes_mm[sets["top"], 0])])]
    # where in the reduced vector [u free, p, d] each u DOF sits (−1: held), and each contact point's 7 local
    # DOFs (its face's 6 u, then d) with their pairs in the reduced matrix: fixed for the run
    red_of_u = -np.ones(n_u, dtype=np.int64)
    red_of_u[free_u] = np.arange(nf)
    sel = np.r_[free_u, n_u + np.arange(n_p)]
    local = np.c_[red_of_u[cols.reshape(q, 6)], np.full(q, i_d)]  # (q, 7)
    ri, ci = np.repeat(local[:, :, None], 7, axis=2), np.repeat(local[:, None, :], 7, axis=1)
    pair_ok = (ri >= 0) & (ci >= 0)

    def contact(u: np.ndarray, d: float, tangent: bool):
        """Contact residual on (u, d), and its tangent (complex step over each point's 6 u DOFs and d)."""
        ul = u[cols]  # (q, 3, 2)

        def terms(ul_, d_):
            xq = X + np.einsum("qa,qai->qi", faces.N, ul_)
            c, p, gr, gz = _contact(xq, d_, R, top_z, penalty[0], c0)
            fr = (faces.weight * gr)[:, None] * faces.N
            fz = (faces.weight * gz)[:, None] * faces.N
            return c, p, np.stack([fr, fz], axis=-1), faces.weight * gz  # (q,3,2), (q,): ∂ψ/∂d = ∂ψ/∂x_z

        c, p, fu, fd = terms(ul, d)
        r = np.zeros(n_u)
        np.add.at(r, cols.ravel(), fu.ravel())
        out = {"c": c, "p": p, "r_u": r, "r_d": float(fd.sum())}
        if tangent:
            h = _COMPLEX_STEP
            Ku = np.empty((q, 7, 7))  # local [6 u, d] × [6 u, d]
            for j in range(7):
                ulc, dc = ul.astype(complex), complex(d)
                if j < 6:
                    ulc.reshape(q, 6)[:, j] += 1j * h
                else:
                    dc = d + 1j * h
                _, _, fuc, fdc = terms(ulc, dc)
                Ku[:, :6, j] = fuc.reshape(q, 6).imag / h
                Ku[:, 6, j] = fdc.imag / h
            out["K"] = Ku
        return out

    def inside_sphere(u_: np.ndarray, d_: float) -> np.ndarray:
        """The top pressure nodes inside the sphere now: sealed by it."""
        xn = mesh.nodes_mm[top_nodes] + np.column_stack([u_[2 * top_nodes], u_[2 * top_nodes + 1]])
        return np.hypot(xn[:, 0], xn[:, 1] - (top_z + R - d_)) < R

    u = np.zeros(n_u)
    p = np.zeros(n_p)
    d = 0.0
    rows_out = {k: [0.0] for k in ("depth", "force", "radius", "peak", "centre", "fls", "vm")}
    vm_where = [np.zeros(2)]
    iters = [0]
    peak_force = 0.0
    state = {"beta": None}

    def newton(u, p, d, target, dt, J_prev):
        """Solve one step's equations for the load ``target`` from (u, p, d): returns them, the Newton
        iterations and whether they settled. Raises _Inverted when no update keeps every J > MIN_J."""
        u, p = u.copy(), p.copy()
        if control == "depth":
            d = target
        updates, redo_set, covered = 0, True, None
        for it in range(1, max_iterations + 1):
            cres = contact(u, d, tangent=True)
            no_contact = control == "force" and not np.any(np.real(cres["p"]) > 0)
            if no_contact and target > 0:
                # move the sphere to first touch of the current surface (the gap is −overclosure)
                d += float(np.min(-np.real(cres["c"]))) + 1e-9
                continue
            if redo_set:
                covered, redo_set = inside_sphere(u, d), False
            drained = np.r_[top_p[~covered], side_p]
            Rg, Ag = _assemble(g, material, u, p, J_prev, dt, n_u, n_p)
            if state["beta"] is None:  # drainage penalty: 1e8 × the largest permeability entry (the linear solver's)
                state["beta"] = 1e8 * float(np.max(-Ag.diagonal()[n_u:])) / dt
            beta = state["beta"]
            Rg[n_u + drained] -= dt * beta * p[drained]
            Ru, Rp = Rg[:n_u] + cres["r_u"], Rg[n_u:]
            held_d = control == "depth" or no_contact
            Rd = 0.0 if held_d else cres["r_d"] - target
            # the reduced system over [u free, p, d]: the layer's tangent, the drainage, the contact's
            layer = Ag[sel][:, sel]
            drain = sparse.csr_matrix((np.full(drained.size, -dt * beta), (nf + drained, nf + drained)),
                                      shape=layer.shape)
            A = sparse.bmat([[layer + drain, None],
                             [None, sparse.csr_matrix(([1.0 if held_d else 0.0], ([0], [0])), shape=(1, 1))]],
                            format="csr")
            Kc = cres["K"].copy()
            if held_d:
                Kc[:, 6, :] = 0.0
                Kc[:, :, 6] = 0.0
            A = A + sparse.csr_matrix((Kc[pair_ok], (ri[pair_ok], ci[pair_ok])), shape=A.shape)
            delta = splu(A.tocsc()).solve(-np.r_[Ru[free_u], Rp, Rd])
            if not held_d and abs(delta[i_d]) > depth_cap:
                # a trust region on the sphere's depth: near first touch the contact is soft, and one
                # full Newton step would send the sphere through the layer
                delta = delta * (depth_cap / abs(delta[i_d]))
            # damped Newton: halve the update while it would turn an element inside out
            for _ in range(MAX_HALVINGS + 1):
                trial = u.copy()
                trial[free_u] += delta[:nf]
                if np.all(_kinematics(g, trial[g.udofs]).J > MIN_J):
                    break
                delta = 0.5 * delta
            else:
                raise _Inverted
            u = trial
            p += delta[nf:i_d]
            if not held_d:
                d += float(delta[i_d])
            du = np.max(np.abs(np.r_[delta[:nf], delta[i_d]]))
            dp = np.max(np.abs(delta[nf:i_d]), initial=0.0)
            small = (du < 1e-9 * max(abs(d), float(np.max(np.abs(u))), 1e-6)
                     and dp < 1e-9 * max(float(np.max(np.abs(p), initial=0.0)), 1e-9))
            if small and abs(Rd) <= 1e-7 * max(abs(target), 1e-6):
                # converged on this drainage set: done if its solution agrees with it, else solve again
                if np.array_equal(inside_sphere(u, d), covered) or updates >= MAX_SET_UPDATES:
                    return u, p, d, it, True
                updates, redo_set = updates + 1, True
        return u, p, d, max_iterations, False

    for i in range(1, t.size):
        dt = float(t[i] - t[i - 1])
        target = float(load(t[i]))
        J_prev = _kinematics(g, u[g.udofs]).J
        before = float(load(t[i - 1])) if i > 1 else 0.0
        # continuation: if Newton cannot take the step's load at once, approach it through intermediate
        # loads of the same step's equations (same Δt and state at tₙ), each from the last
        best = None
        for parts in CONTINUATION_PARTS:
            try:
                uu, pp, dd, it, settled = u, p, d, 0, True
                for k in range(1, parts + 1):
                    part = before + (target - before) * k / parts
                    # penalty continuation: the stiff penalty's Newton starts from the solution with a
                    # 1/SOFT_START penalty (from the bare state its first iterates crush the layer)
                    for scale in (1.0 / SOFT_START, 1.0):
                        penalty[0] = eps * scale
                        uu, pp, dd, n_it, ok = newton(uu, pp, dd, part, dt, J_prev)
                        it = it + n_it
                    settled = settled and ok
            except _Inverted:
                continue
            best = (uu, pp, dd, it, settled)
            if settled:
                break
        if best is None:
            raise InputError(f"finite-strain sphere contact: an element turns inside out at t = {t[i]:.4g} s (J ≤ "
                             f"{MIN_J}) even when the step's load is approached in {CONTINUATION_PARTS[-1]} parts; the "
                             "sphere presses through the layer — use a smaller load or shorter steps")
        u, p, d, it, settled = best
        if not settled:
            warnings.append(f"step {i} (t = {t[i]:.4g} s): contact did not settle in {max_iterations} Newton "
                            "iterations; the step's values are the last iterate")
        cres = contact(u, d, tangent=False)
        pc = np.real(cres["p"])
        loaded = pc > 0
        # current area of each Gauss point: 2π r' |dx'/dξ| w (per face, from its three nodes' current positions)
        xq_nodes = mesh.nodes_mm[faces.nodes] + np.stack([u[2 * faces.nodes], u[2 * faces.nodes + 1]], axis=-1)
        point = np.tile(np.arange(3), q // 3)
        dx = np.einsum("qa,qai->qi", dN_face[point], xq_nodes)
        r_cur = np.einsum("qa,qa->q", faces.N, xq_nodes[..., 0])
        w_cur = 2 * np.pi * r_cur * np.hypot(dx[:, 0], dx[:, 1]) * gl[1][point]
        force = cres["r_d"]
        pressure = pc * faces.weight / np.where(w_cur > 0, w_cur, 1.0)  # per current area
        p_q = _pressure_at_points(faces, p_index, p)
        fluid = float(np.sum(w_cur[loaded] * p_q[loaded]))
        peak_force = max(peak_force, force)
        rows_out["depth"].append(d)
        rows_out["force"].append(force)
        rows_out["radius"].append(float(r_cur[loaded].max()) if loaded.any() else 0.0)
        rows_out["peak"].append(float(pressure.max(initial=0.0)))
        rows_out["centre"].append(float(p[centre]))
        rows_out["fls"].append(fluid / force if force > 1e-9 * max(peak_force, 1e-12) else 0.0)
        vm = _solid_von_mises(g, material, u)
        j = np.unravel_index(int(np.argmax(vm)), vm.shape)
        rows_out["vm"].append(float(vm[j]))
        vm_where.append(np.einsum("ka,ad->kd", g.N8, mesh.nodes_mm[mesh.elements[j[0]]])[j[1]])
        iters.append(it)
    return BiphasicContactHistory(
        time_s=t, depth_mm=np.asarray(rows_out["depth"]), force_N=np.asarray(rows_out["force"]),
        contact_radius_mm=np.asarray(rows_out["radius"]), peak_contact_pressure_MPa=np.asarray(rows_out["peak"]),
        centre_fluid_pressure_MPa=np.asarray(rows_out["centre"]), fluid_load_support=np.asarray(rows_out["fls"]),
        newton_iterations=np.asarray(iters), warnings=tuple(warnings),
        peak_solid_von_mises_MPa=np.asarray(rows_out["vm"]), peak_solid_von_mises_location_mm=np.asarray(vm_where))


def _pressure_at_points(faces, p_index: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The fluid pressure at each top Gauss point, linear between its face's corners (in ξ)."""
    pa, pb = p[p_index[faces.nodes[:, 0]]], p[p_index[faces.nodes[:, 2]]]
    gl = np.polynomial.legendre.leggauss(3)[0]
    s = 0.5 * (np.tile(gl, faces.nodes.shape[0] // 3) + 1)
    return (1 - s) * pa + s * pb


__all__ = ["solve_sphere_contact_finite"]
