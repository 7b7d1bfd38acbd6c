"""A rigid, impermeable sphere pressed into a biphasic layer bonded to rigid bone, through time.

The knee study's cartilage response over a load history, in the axisymmetric u–p elements of
:mod:`articular.fe.biphasic`: a layer of thickness h and radius L bonded to a rigid base (u = 0,
sealed) with a free, free-draining rim, indented by a rigid sphere of radius R whose depth d is
either prescribed or found so that the contact force equals the load F(t).

Contact (small strain, frictionless): at each Gauss point of the top faces (3 per quadratic
face, reference radius r) the penetration is ``g = u_z + d − (R − √(R² − r²))`` and the contact
pressure the penalty ``p_c = ε⟨g⟩`` (its kink at first touch rounded over 1e-4 of an element, as
in :func:`articular.fe.contact.penalty_pressure`, so that Newton does not cycle when a point
opens and closes); the sphere pushes the surface down with ∫ p_c dA and the
load equation is ∫ p_c dA = F. The sphere is impermeable: a top pressure node is **sealed** while
it is in contact (the sphere caps the pores) and **free-draining** (p = 0, by a drainage penalty
β on its pressure) when it is not — the usual boundary condition for an impermeable indenter on a
biphasic layer. Each time step is solved by Newton iterations
on the contact set (the problem is linear between set changes), starting from the previous step,
on a drainage set; when its solution seals other nodes the step is solved again on those, at most
:data:`MAX_SET_UPDATES` times, then the set is held, so a pressure node at the edge of the contact
cannot switch back and forth (its timing is then off by at most one step).

A strain-dependent permeability (``BiphasicMaterial.permeability_exponent``) enters H at every
iterate; its derivative is left out of the tangent, so Newton converges linearly then.

Penalty: ``penalty_MPa_per_mm`` defaults to 1e3·(H_A + μ)/h_e (h_e the smallest top element);
its overclosure p_c/ε is below 1e-3 of the element size at contact pressures of the order of H_A.

Outputs per time: depth, force, contact radius (the outermost loaded Gauss point), peak contact
pressure, the fluid pressure at the centre of the contact, and the fluid load support
``∫_contact p dA / F`` — the share of the load the interstitial fluid carries (the fluid pressure
at the loaded Gauss points of the top faces, integrated with their weights).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

from articular.errors import InputError
from articular.fe.biphasic import (
    BiphasicMaterial,
    _first_step_warning,
    assemble,
    check_history,
    permeability_matrix,
    solid_von_mises,
)
from articular.fe.contact import edge_shape, penalty_pressure
from articular.fe.mesh import AxisymmetricMesh, _q8_block, graded_positions, layer_positions


#: Compression (of the layer thickness) beyond which the small-strain results are flagged.
SMALL_STRAIN_LIMIT = 0.2
#: Times a step is solved again on the drainage set its own solution gives, before that set is held.
MAX_SET_UPDATES = 8


def layer_mesh(radius_mm: float, thickness_mm: float, *, n_through: int = 6, fine_size_mm: float = 0.1,
               fine_extent_mm: float = 3.0, growth: float = 1.15, refine_top: float = 1.0) -> AxisymmetricMesh:
    """The cartilage layer: fine radially up to ``fine_extent_mm`` (the contact), growing beyond.

    Node sets ``axis``, ``bottom`` (bonded), ``top`` (the articular surface), ``side`` (the rim).
    """
    if not (radius_mm > 0 and thickness_mm > 0):
        raise InputError(f"layer: radius {radius_mm} and thickness {thickness_mm} mm must be > 0")
    s = graded_positions(radius_mm, fine_size_mm, fine_extent_mm, growth)
    t = thickness_mm - layer_positions(thickness_mm, n_through, bias=refine_top)[::-1]
    nodes, elements, _ = _q8_block(s, t, lambda S, T: (S, T))
    tol = 1e-9 * max(radius_mm, thickness_mm)
    sets = {"axis": np.flatnonzero(nodes[:, 0] < tol), "bottom": np.flatnonzero(nodes[:, 1] < tol),
            "top": np.flatnonzero(nodes[:, 1] > thickness_mm - tol),
            "side": np.flatnonzero(nodes[:, 0] > radius_mm - tol)}
    return AxisymmetricMesh(nodes_mm=nodes, elements=elements, element_region=np.zeros(len(elements), dtype=np.int64),
                            region_names=("cartilage",), node_sets=sets)


def femoral_layer_mesh(sphere_radius_mm: float, thickness_mm: float, rim_radius_mm: float, *, n_through: int = 6,
                       fine_size_mm: float = 0.1, fine_extent_mm: float = 3.0, growth: float = 1.15,
                       refine_top: float = 1.0) -> AxisymmetricMesh:
    """The femoral cartilage: a spherical cap of articular radius R and thickness h on a rigid bone.

    Its articular surface (ρ = R about the sphere's centre) faces the tibia; it is meshed along
    radial lines at the polar angles whose articular radii r = R sin φ are :func:`layer_mesh`'s
    radial positions up to ``rim_radius_mm``. Coordinates (r, z) with z up from the lowest
    articular point. Node sets as :func:`layer_mesh`'s: ``top`` is the articular surface (here
    facing down), ``bottom`` the one bonded to the bone (ρ = R − h), ``side`` the rim, ``axis``.
    """
    R, h, rim = float(sphere_radius_mm), float(thickness_mm), float(rim_radius_mm)
    if not (R > 0 and h > 0 and rim > 0):
        raise InputError(f"femoral layer: sphere radius {R}, thickness {h} and rim radius {rim} mm must be > 0")
    if h >= 0.5 * R or rim >= 0.9 * R:
        raise InputError(f"femoral layer: thickness {h} mm and rim radius {rim} mm must stay well inside the sphere "
                         f"radius {R} mm (h < R/2, rim < 0.9 R)")
    phi = np.arcsin(graded_positions(rim, fine_size_mm, fine_extent_mm, growth) / R)
    depth = layer_positions(h, n_through, bias=refine_top)  # 0 at the articular surface
    nodes, elements, _ = _q8_block(phi, depth, lambda s, t: ((R - t) * np.sin(s), R - (R - t) * np.cos(s)))
    nodes[np.abs(nodes[:, 0]) < 1e-12, 0] = 0.0
    rho = np.hypot(nodes[:, 0], nodes[:, 1] - R)
    tol = 1e-9 * R
    theta = np.arctan2(nodes[:, 0], R - nodes[:, 1])
    sets = {"axis": np.flatnonzero(nodes[:, 0] < tol), "bottom": np.flatnonzero(np.abs(rho - (R - h)) < tol),
            "top": np.flatnonzero(np.abs(rho - R) < tol), "side": np.flatnonzero(np.abs(theta - phi[-1]) < 1e-9)}
    return AxisymmetricMesh(nodes_mm=nodes, elements=elements, element_region=np.zeros(len(elements), dtype=np.int64),
                            region_names=("cartilage",), node_sets=sets)


@dataclass(frozen=True)
class _TopFaces:
    """Gauss points of the top faces: nodes, shape values, area weights and radii."""

    nodes: np.ndarray  # (q, 3)
    N: np.ndarray  # (q, 3)
    weight: np.ndarray  # (q,) 2π r ds w (mm²)
    radius: np.ndarray  # (q,)


def _top_faces(mesh: AxisymmetricMesh) -> _TopFaces:
    top = set(mesh.node_sets["top"].tolist())
    g, gw = np.polynomial.legendre.leggauss(3)
    N = np.stack([0.5 * g * (g - 1), 1 - g ** 2, 0.5 * g * (g + 1)], axis=-1)
    nodes, shape, weight, radius = [], [], [], []
    for el in mesh.elements:
        for a, b, mid in ((0, 1, 4), (1, 2, 5), (2, 3, 6), (3, 0, 7)):
            if el[a] in top and el[b] in top:
                tri = np.array([el[a], el[mid], el[b]])
                r = N @ mesh.nodes_mm[tri, 0]
                ds = 0.5 * abs(mesh.nodes_mm[el[b], 0] - mesh.nodes_mm[el[a], 0])
                nodes += [tri] * 3
                shape.append(N)
                weight.append(2 * np.pi * r * ds * gw)
                radius.append(r)
    return _TopFaces(np.asarray(nodes), np.concatenate(shape), np.concatenate(weight), np.concatenate(radius))


@dataclass(frozen=True)
class BiphasicContactHistory:
    """A rigid sphere on a biphasic layer through time (mm, N, MPa, s).

    Attributes
    ----------
    time_s, depth_mm, force_N : (n,)
        Times, sphere depth below first touch, contact force.
    contact_radius_mm, peak_contact_pressure_MPa : (n,)
    centre_fluid_pressure_MPa : (n,)
        Fluid pressure at the top of the axis (the centre of the contact).
    fluid_load_support : (n,)
        ∫ over the contact of the fluid pressure / force.
    newton_iterations : (n,) int
    peak_solid_von_mises_MPa : (n,)
        Largest von Mises stress of the solid matrix (the fluid pressure is hydrostatic).
    peak_solid_von_mises_location_mm : (n, 2)
        Where: (r, z) of that Gauss point, z from the bonded base.
    warnings : tuple of str
    femoral_centre_fluid_pressure_MPa, femoral_fluid_load_support, femoral_peak_solid_von_mises_MPa : (n,)
        The same of the femoral layer when the sphere carries one (else None); its von Mises
        location (n, 2) is (r, z) in that layer's mesh, z up from its lowest articular point.
    """

    time_s: np.ndarray
    depth_mm: np.ndarray
    force_N: np.ndarray
    contact_radius_mm: np.ndarray
    peak_contact_pressure_MPa: np.ndarray
    centre_fluid_pressure_MPa: np.ndarray
    fluid_load_support: np.ndarray
    newton_iterations: np.ndarray
    warnings: tuple[str, ...] = ()
    peak_solid_von_mises_MPa: np.ndarray | None = None
    peak_solid_von_mises_location_mm: np.ndarray | None = None
    femoral_centre_fluid_pressure_MPa: np.ndarray | None = None
    femoral_fluid_load_support: np.ndarray | None = None
    femoral_peak_solid_von_mises_MPa: np.ndarray | None = None
    femoral_peak_solid_von_mises_location_mm: np.ndarray | None = None

    @property
    def two_layers(self) -> bool:
        """True when the sphere carries a biphasic layer of its own (the femoral cartilage)."""
        return self.femoral_fluid_load_support is not None


@dataclass
class _Layer:
    """One biphasic layer of the contact: its matrices, unknowns and articular surface."""

    mesh: AxisymmetricMesh
    material: BiphasicMaterial
    mats: object
    free_u: np.ndarray  # free displacement DOFs (the bonded face and the axis's u_r held)
    top_p: np.ndarray  # pressure DOFs of the articular surface's corner nodes
    top_p_radius: np.ndarray  # their reference radii (mm)
    side_p: np.ndarray  # pressure DOFs of the rim (always free-draining)
    centre_p: int  # pressure DOF at the top of the axis

    @classmethod
    def build(cls, mesh: AxisymmetricMesh, material: BiphasicMaterial) -> "_Layer":
        mats = assemble(mesh, material)
        sets = mesh.node_sets
        p_index = -np.ones(mesh.n_nodes, dtype=np.int64)
        p_index[mats.pressure_nodes] = np.arange(mats.pressure_nodes.size)
        top_p = p_index[sets["top"]]
        top_nodes = sets["top"][top_p >= 0]
        side_p = p_index[sets["side"]]
        fixed = np.unique(np.r_[2 * sets["axis"], 2 * sets["bottom"], 2 * sets["bottom"] + 1])
        centre = p_index[int(sets["top"][np.argmin(mesh.nodes_mm[sets["top"], 0])])]
        return cls(mesh=mesh, material=material, mats=mats, free_u=np.setdiff1d(np.arange(2 * mesh.n_nodes), fixed),
                   top_p=top_p[top_p >= 0], top_p_radius=mesh.nodes_mm[top_nodes, 0], side_p=side_p[side_p >= 0],
                   centre_p=int(centre))

    @property
    def n_p(self) -> int:
        return int(self.mats.pressure_nodes.size)


def solve_sphere_contact(
    mesh: AxisymmetricMesh,
    material: BiphasicMaterial,
    sphere_radius_mm: float,
    times_s: Sequence[float],
    *,
    load: Callable[[float], float],
    control: str = "force",
    penalty_MPa_per_mm: float | None = None,
    max_iterations: int = 200,
    femoral_mesh: AxisymmetricMesh | None = None,
    femoral_material: BiphasicMaterial | None = None,
) -> BiphasicContactHistory:
    """Indent the layer of ``mesh`` with a sphere through ``times_s`` (see the module docstring).

    ``load(t)`` is the force (N, ``control="force"``) or the depth (mm, ``control="depth"``);
    ``load(0)`` must be 0. Without ``femoral_mesh`` the sphere is rigid and impermeable, of radius
    ``sphere_radius_mm``. With it (from :func:`femoral_layer_mesh`, its articular radius
    ``sphere_radius_mm``) the sphere is a rigid bone covered by that biphasic layer of
    ``femoral_material`` (default: ``material``), and the depth is the approach of the two bones.
    """
    if control not in ("force", "depth"):
        raise InputError(f"sphere contact: control must be 'force' or 'depth', got {control!r}")
    if not (math.isfinite(sphere_radius_mm) and sphere_radius_mm > 0):
        raise InputError(f"sphere radius {sphere_radius_mm} mm must be > 0")
    t = check_history(times_s, load, "sphere contact")
    if femoral_mesh is None and material.solid == "neo_hookean":
        from articular.fe.biphasic_contact_finite import solve_sphere_contact_finite

        return solve_sphere_contact_finite(mesh, material, sphere_radius_mm, t, load=load, control=control,
                                           penalty_MPa_per_mm=penalty_MPa_per_mm)
    if femoral_mesh is not None and "neo_hookean" in (material.solid, (femoral_material or material).solid):
        raise InputError("sphere contact: two biphasic layers are solved in small strain only; a neo-Hookean "
                         "(finite-strain) solid is for one layer under a rigid sphere or the platen tests — use "
                         "solid = \"linear\"")
    layers = [_Layer.build(mesh, material)]
    if femoral_mesh is not None:
        layers.append(_Layer.build(femoral_mesh, femoral_material or material))
    warnings: list[str] = []
    for name, lay in zip(("tibial layer: ", "femoral layer: ") if femoral_mesh is not None else ("",), layers):
        warnings += [name + w for w in _first_step_warning(lay.mesh, lay.material, float(t[1]), ("top", "side"))]
    faces = _top_faces(mesh)
    R = float(sphere_radius_mm)
    if faces.radius.max() >= R and femoral_mesh is None:
        raise InputError(f"sphere radius {R} mm: the layer ({faces.radius.max():.3g} mm) reaches past the sphere's "
                         "equator; use a smaller layer radius")
    # The contact's Gauss points are the tibial top faces' (flat: exact areas); with a femoral
    # layer only those under its articular surface can touch.
    fem_rows = None
    if femoral_mesh is not None:
        rim = float(femoral_mesh.nodes_mm[femoral_mesh.node_sets["top"], 0].max())
        radius_t = float(mesh.nodes_mm[mesh.node_sets["top"], 0].max())
        if rim > radius_t * (1 + 1e-9):
            raise InputError(f"femoral layer: its rim (r = {rim:.3g} mm) reaches past the tibial layer ({radius_t:.3g} "
                             "mm); give it a smaller rim radius (0.8 × the tibial radius keeps the contact on both)")
        if rim >= R:
            raise InputError(f"femoral layer: its articular surface reaches r = {rim:.3g} mm, past the sphere radius "
                             f"{R} mm")
        keep = faces.radius <= rim
        faces = _TopFaces(faces.nodes[keep], faces.N[keep], faces.weight[keep], faces.radius[keep])
        fem_rows = _surface_rows(femoral_mesh, faces.radius, "the femoral layer's articular surface")
    q = faces.radius.size
    phi = R - np.sqrt(R ** 2 - faces.radius ** 2)
    # unknowns x = [u_free of each layer, d, p of each layer]; d = the bones' approach
    nf = [lay.free_u.size for lay in layers]
    u_off = np.concatenate([[0], np.cumsum(nf)])
    i_d = int(u_off[-1])
    n_ud = i_d + 1
    n_ps = [lay.n_p for lay in layers]
    p_off = n_ud + np.concatenate([[0], np.cumsum(n_ps)])
    n_x = int(p_off[-1])

    def reduced(layer_k: int, rows: sparse.csr_matrix) -> sparse.csr_matrix:
        """Rows over a layer's full u DOFs → rows over x (that layer's free u block)."""
        lay = layers[layer_k]
        sub = rows.tocsc()[:, lay.free_u]
        pad = sparse.csr_matrix((rows.shape[0], n_x))
        out = sparse.hstack([pad[:, :u_off[layer_k]], sub, pad[:, u_off[layer_k] + sub.shape[1]:]], format="csr")
        return out

    # gap (overclosure) g = uz_tibia − uz_femur + d − φ: its linear part over x at the Gauss points
    tib_rows = _gauss_rows(faces, 2 * mesh.n_nodes)
    G = reduced(0, tib_rows)
    if fem_rows is not None:
        G = G - reduced(1, fem_rows.uz)
    G = (G + sparse.csr_matrix((np.ones(q), (np.arange(q), np.full(q, i_d))), shape=(q, n_x))).tocsr()
    # and at each layer's top pressure nodes (which are sealed while they touch)
    node_gap, node_phi = [], []
    for k, lay in enumerate(layers):
        r = lay.top_p_radius
        Gk = reduced(0, _surface_rows(mesh, r, "the tibial layer's top").uz)
        if fem_rows is not None:
            inside = r <= rim
            Fk = _surface_rows(femoral_mesh, np.where(inside, r, 0.0), "the femoral layer's articular surface").uz
            Gk = Gk - reduced(1, Fk)
        else:
            inside = np.ones(r.size, dtype=bool)
        node_gap.append((Gk.tocsr(), inside))
        node_phi.append(R - np.sqrt(R ** 2 - np.minimum(r, 0.999 * R) ** 2))
    # fluid pressure at the Gauss points, each layer's
    p_at_gauss = [_gauss_pressure_operator(mesh, faces, _p_index(layers[0]), layers[0].n_p)]
    if fem_rows is not None:
        p_at_gauss.append(fem_rows.pressure(_p_index(layers[1]), layers[1].n_p))

    K = sparse.block_diag([lay.mats.K[lay.free_u][:, lay.free_u] for lay in layers] + [sparse.csr_matrix((1, 1))],
                          format="csr")
    Q = sparse.block_diag([lay.mats.Q[lay.free_u] for lay in layers], format="csr")
    Q = sparse.vstack([Q, sparse.csr_matrix((1, Q.shape[1]))], format="csr")  # the d row couples no pressure
    corners_top = np.intersect1d(mesh.node_sets["top"], mesh.elements[:, :4])  # corner nodes: element edges
    h_e = float(np.min(np.diff(np.unique(np.round(mesh.nodes_mm[corners_top, 0], 12)))))
    # the softer layer sets the penalty: the contact's compliance is mostly its, and a penalty scaled to a
    # much stiffer partner leaves Newton cycling on the soft side's contact set (review, session 17)
    soft = min(lay.material.aggregate_modulus_MPa + lay.material.lame_MPa[1] for lay in layers)
    eps = penalty_MPa_per_mm or 1e3 * soft / h_e
    c0 = 1e-4 * h_e  # the penalty's kink rounded over 1e-4 of an element (fe.contact.penalty_pressure)
    beta = [1e8 * float(lay.mats.H.diagonal().max()) for lay in layers]  # drainage penalty on a free node's p
    Gu = G[:, :n_ud].tocsc()  # (q × n_ud): ∂g/∂(u, d)
    Gx = G[:, :i_d].tocsc()  # the gap's u part (d enters by its value)

    def sealed_now(x_: np.ndarray, d_: float) -> list[np.ndarray]:
        """Each layer's top pressure nodes the other surface (or the sphere) covers at (x, d)."""
        return [inside & (Gk @ x_ + d_ - ph > 0) for (Gk, inside), ph in zip(node_gap, node_phi)]

    x = np.zeros(n_x)
    d = 0.0
    peak_force = 0.0
    keys = ("depth", "force", "radius", "peak", "centre", "fls", "vm", "f_centre", "f_fls", "f_vm")
    rows_out: dict[str, list] = {k: [0.0] for k in keys}
    vm_where = [[np.zeros(2)] for _ in layers]
    iters = [0]
    for i in range(1, t.size):
        dt = t[i] - t[i - 1]
        target = float(load(t[i]))
        x_prev = x.copy()
        if control == "depth":
            d = target
        updates, redo_set = 0, True
        for it in range(1, max_iterations + 1):
            unloaded = control == "force" and target <= 0
            if unloaded:  # nothing presses the bones together: no contact; d is the distance to first touch
                d = float(np.min(phi - Gx @ x[:i_d]))
            g = Gx @ x[:i_d] + d - phi
            pc, dpc = penalty_pressure(-g, eps, c0)  # overclosure g > 0 presses
            if unloaded:
                pc, dpc = np.zeros_like(pc), np.zeros_like(dpc)
            active = dpc > 0
            no_contact = control == "force" and not active.any()
            if no_contact and target > 0:
                # no contact yet: move the sphere to first touch of the current surfaces (the smallest gap)
                d = float(np.min(phi - Gx @ x[:i_d])) + 1e-9
                continue
            if redo_set:
                covered, redo_set = sealed_now(x, d), False
            held_d = control == "depth" or no_contact or unloaded
            # contact: Π = Σ w ψ(g); its gradient Gᵀ(w p), its tangent Gᵀ diag(w p′) G
            wq = faces.weight * dpc
            Gc = Gu if not held_d else Gu[:, :i_d]
            Kc = (Gc.T @ sparse.diags(wq) @ Gc).tocsr()
            if held_d:
                Kc = sparse.block_diag([Kc, sparse.csr_matrix([[1.0]])], format="csr")
            fc = Gu.T @ (faces.weight * pc)  # (n_ud,): the d entry is the contact force
            force = float(np.sum(faces.weight * pc))
            u_part = x[:n_ud].copy()
            u_part[i_d] = 0.0
            p_part = x[n_ud:]
            Ru = K @ u_part - Q @ p_part + fc
            Ru[i_d] = 0.0 if held_d else force - target
            Hk, Rp = [], []
            for k, lay in enumerate(layers):
                uk = np.zeros(2 * lay.mesh.n_nodes)
                uk[lay.free_u] = x[u_off[k]:u_off[k + 1]]
                drained = np.r_[lay.top_p[~covered[k]], lay.side_p]
                Dk = sparse.csr_matrix((np.full(drained.size, beta[k]), (drained, drained)), shape=(lay.n_p, lay.n_p))
                Hk.append(permeability_matrix(lay.mats, lay.material, uk) + Dk)  # k(e) at this iterate
                du_k = x[u_off[k]:u_off[k + 1]] - x_prev[u_off[k]:u_off[k + 1]]
                pk = x[p_off[k]:p_off[k + 1]]
                Rp.append(-(lay.mats.Q[lay.free_u].T @ du_k) - dt * (Hk[-1] @ pk))
            Hb = sparse.block_diag(Hk, format="csr")
            A = sparse.bmat([[K + Kc, -Q], [-Q.T, -dt * Hb]], format="csc")
            rhs = -np.r_[Ru, np.concatenate(Rp)]
            delta = _solve(A, rhs)
            x[:i_d] += delta[:i_d]
            x[n_ud:] += delta[n_ud:]
            if control == "force" and not held_d:
                d += float(delta[i_d])
            # converged when the correction is tiny against the displacements (and depth) and the
            # load equation held before it (the law is piecewise linear: the last step is exact)
            du = np.max(np.abs(delta[:n_ud]))  # mm
            dp = np.max(np.abs(delta[n_ud:]), initial=0.0)  # MPa
            u_scale = max(abs(d), float(np.max(np.abs(x[:i_d]), initial=0.0)), 1e-6)
            p_scale = max(float(np.max(np.abs(x[n_ud:]), initial=0.0)), 1e-9)
            Rd = 0.0 if control == "depth" or unloaded else force - target
            if du < 1e-9 * u_scale and dp < 1e-9 * p_scale and abs(Rd) <= 1e-7 * max(abs(target), 1e-6):
                # converged on this drainage set: done if its solution seals the same nodes, else solve again
                # (held after MAX_SET_UPDATES, so that a node at the contact's edge cannot flip forever)
                if updates >= MAX_SET_UPDATES or all(np.array_equal(a, b) for a, b in zip(sealed_now(x, d), covered)):
                    break
                updates, redo_set = updates + 1, True
        else:
            warnings.append(f"step {i} (t = {t[i]:.4g} s): contact did not settle in {max_iterations} Newton "
                            "iterations; the step's values are the last iterate")
        if not (math.isfinite(d) and np.all(np.isfinite(x))):
            raise InputError(f"sphere contact: the solution is not finite at t = {t[i]:.4g} s (step {i}): the load or "
                             "the constants are beyond what the solver can follow — check their units (mm, N, MPa, "
                             "mm⁴/(N·s)) and size")
        g = Gx @ x[:i_d] + d - phi
        pc, _ = penalty_pressure(-g, eps, c0)
        if control == "force" and target <= 0:
            pc = np.zeros_like(pc)  # unloaded: nothing touches
        force = float(np.sum(faces.weight * pc))
        loaded = pc > 0
        peak_force = max(peak_force, force)
        rows_out["depth"].append(d)
        rows_out["force"].append(force)
        rows_out["radius"].append(float(faces.radius[loaded].max()) if loaded.any() else 0.0)
        rows_out["peak"].append(float(pc.max(initial=0.0)))
        for k, lay in enumerate(layers):
            pk = x[p_off[k]:p_off[k + 1]]
            fluid_in_contact = float(np.sum((faces.weight * loaded) * (p_at_gauss[k] @ pk)))
            # a share of a vanishing load is noise (1e-17 N at the end of a load that returns to zero)
            fls = fluid_in_contact / force if force > 1e-9 * max(peak_force, 1e-12) else 0.0
            uk = np.zeros(2 * lay.mesh.n_nodes)
            uk[lay.free_u] = x[u_off[k]:u_off[k + 1]]
            vm = solid_von_mises(lay.mats, lay.material, uk)
            j = np.unravel_index(int(np.argmax(vm)), vm.shape)
            pre = "" if k == 0 else "f_"
            rows_out[pre + "centre"].append(float(pk[lay.centre_p]))
            rows_out[pre + "fls"].append(fls)
            rows_out[pre + "vm"].append(float(vm[j]))
            vm_where[k].append(lay.mats.gauss_rz[j])
        iters.append(it)
    depth_max = float(np.max(rows_out["depth"]))
    thickness = sum(float(np.ptp(lay.mesh.nodes_mm[lay.mesh.node_sets["axis"], 1])) for lay in layers)
    if depth_max > SMALL_STRAIN_LIMIT * thickness:
        what = "the bones approach" if femoral_mesh is not None else "the sphere reaches"
        warnings.append(f"{what} {depth_max:.3g} mm into {thickness:.3g} mm of cartilage "
                        f"({100 * depth_max / thickness:.0f} %): beyond the small-strain theory's ≈ "
                        f"{100 * SMALL_STRAIN_LIMIT:.0f} %" + ("; past the cartilage itself — the result is meaningless"
                                                              if depth_max >= thickness else ""))
    if femoral_mesh is not None and rows_out["radius"] and max(rows_out["radius"]) >= faces.radius.max() - 1e-9:
        warnings.append(f"the contact reaches the femoral layer's rim (r = {rim:.3g} mm): give it a larger rim radius")
    femoral = {}
    if femoral_mesh is not None:
        femoral = dict(femoral_centre_fluid_pressure_MPa=np.asarray(rows_out["f_centre"]),
                       femoral_fluid_load_support=np.asarray(rows_out["f_fls"]),
                       femoral_peak_solid_von_mises_MPa=np.asarray(rows_out["f_vm"]),
                       femoral_peak_solid_von_mises_location_mm=np.asarray(vm_where[1]))
    return BiphasicContactHistory(
        time_s=t, depth_mm=np.asarray(rows_out["depth"]), force_N=np.asarray(rows_out["force"]),
        contact_radius_mm=np.asarray(rows_out["radius"]), peak_contact_pressure_MPa=np.asarray(rows_out["peak"]),
        centre_fluid_pressure_MPa=np.asarray(rows_out["centre"]), fluid_load_support=np.asarray(rows_out["fls"]),
        newton_iterations=np.asarray(iters), warnings=tuple(warnings),
        peak_solid_von_mises_MPa=np.asarray(rows_out["vm"]), peak_solid_von_mises_location_mm=np.asarray(vm_where[0]),
        **femoral)


def _p_index(lay: _Layer) -> np.ndarray:
    p_index = -np.ones(lay.mesh.n_nodes, dtype=np.int64)
    p_index[lay.mats.pressure_nodes] = np.arange(lay.n_p)
    return p_index


def _gauss_rows(faces: _TopFaces, n_u: int) -> sparse.csr_matrix:
    """(q × n_u): u_z of the top surface at each Gauss point."""
    rows = np.repeat(np.arange(faces.nodes.shape[0]), 3)
    return sparse.csr_matrix((faces.N.ravel(), (rows, (2 * faces.nodes + 1).ravel())),
                             shape=(faces.nodes.shape[0], n_u))


@dataclass(frozen=True)
class _SurfaceRows:
    """A layer's articular surface sampled at given reference radii."""

    uz: sparse.csr_matrix  # (n × 2·nodes): u_z there (quadratic along the face)
    corners: np.ndarray  # (n, 2): the face's corner nodes
    s: np.ndarray  # (n,): position between them, 0 … 1 along ξ

    def pressure(self, p_index: np.ndarray, n_p: int) -> sparse.csr_matrix:
        """(n × n_p): the fluid pressure there, linear between the face's corners (the 4-node p)."""
        n = self.s.size
        rows = np.repeat(np.arange(n), 2)
        cols = p_index[self.corners].ravel()
        vals = np.column_stack([1 - self.s, self.s]).ravel()
        return sparse.csr_matrix((vals, (rows, cols)), shape=(n, n_p))


def _surface_rows(mesh: AxisymmetricMesh, radii: np.ndarray, what: str) -> _SurfaceRows:
    """Sample the ``top`` surface of ``mesh`` at reference radii ``radii`` (each within its extent).

    Each radius is located on the face whose reference radii span it, and ξ solved from
    r(ξ) = Σ Nₐ(ξ) rₐ by Newton (the face's mid node need not sit halfway in r, as on a sphere).
    """
    top = set(mesh.node_sets["top"].tolist())
    faces = []
    for el in mesh.elements:
        for a, b, mid in ((0, 1, 4), (1, 2, 5), (2, 3, 6), (3, 0, 7)):
            if el[a] in top and el[b] in top:
                ra, rb = mesh.nodes_mm[el[a], 0], mesh.nodes_mm[el[b], 0]
                faces.append((el[a], el[mid], el[b]) if ra < rb else (el[b], el[mid], el[a]))
    faces = np.asarray(faces)
    faces = faces[np.argsort(mesh.nodes_mm[faces[:, 0], 0])]
    r_nodes = mesh.nodes_mm[faces, 0]  # (f, 3): start, mid, end
    radii = np.asarray(radii, dtype=float)
    tol = 1e-9 * max(float(r_nodes.max()), 1.0)
    if radii.size and (radii.min() < -tol or radii.max() > r_nodes[-1, 2] + tol):
        raise InputError(f"{what}: radius {radii.max():.4g} mm lies beyond its extent ({r_nodes[-1, 2]:.4g} mm)")
    k = np.clip(np.searchsorted(r_nodes[:, 0], radii, side="right") - 1, 0, len(faces) - 1)
    ra, rm, rb = r_nodes[k, 0], r_nodes[k, 1], r_nodes[k, 2]
    xi = 2 * (radii - ra) / np.maximum(rb - ra, 1e-300) - 1
    for _ in range(20):
        N, dN, _ = edge_shape(xi)
        res = N[:, 0] * ra + N[:, 1] * rm + N[:, 2] * rb - radii
        slope = dN[:, 0] * ra + dN[:, 1] * rm + dN[:, 2] * rb
        xi = np.clip(xi - res / slope, -1.0, 1.0)
        if np.max(np.abs(res), initial=0.0) < tol:
            break
    N, _, _ = edge_shape(xi)
    nodes = faces[k]
    n = radii.size
    uz = sparse.csr_matrix((N.ravel(), (np.repeat(np.arange(n), 3), (2 * nodes + 1).ravel())),
                           shape=(n, 2 * mesh.n_nodes))
    return _SurfaceRows(uz=uz, corners=nodes[:, [0, 2]], s=0.5 * (xi + 1))


def _solve(A: sparse.csc_matrix, b: np.ndarray) -> np.ndarray:
    """Solve the step's system by LDLᵀ (QDLDL), checked, with SuperLU as the fallback.

    The matrix is quasi-definite: its (u, d) block is positive definite (K on the free DOFs plus
    the positive semidefinite contact terms, the d row positive when the sphere touches) and its
    pressure block −Δt(H + D) negative definite (the rim always drains). Such a matrix has an
    LDLᵀ factorisation for every symmetric ordering (Vanderbei 1995), which QDLDL computes
    without pivoting: 5.5 ms instead of SuperLU's 36 ms for the knee example's 4 k unknowns.
    The residual is checked; above 1e-8 of ‖b‖ SuperLU solves it instead.
    """
    import qdldl

    try:
        x = qdldl.Solver(sparse.triu(A, format="csc"), upper=True).solve(b)
    except RuntimeError:
        x = None
    if x is None or not np.all(np.isfinite(x)) or np.linalg.norm(A @ x - b) > 1e-8 * max(np.linalg.norm(b), 1e-300):
        x = spsolve(A, b)
    return x


def _gauss_pressure_operator(mesh: AxisymmetricMesh, faces: _TopFaces, p_index: np.ndarray, n_p: int):
    """Sparse (q × n_p): the fluid pressure at each top Gauss point, linear between the face's corners."""
    rows, cols, vals = [], [], []
    for q in range(faces.nodes.shape[0]):
        a, b = faces.nodes[q, 0], faces.nodes[q, 2]
        ra, rb = mesh.nodes_mm[a, 0], mesh.nodes_mm[b, 0]
        sq = (faces.radius[q] - ra) / (rb - ra)
        rows += [q, q]
        cols += [p_index[a], p_index[b]]
        vals += [1 - sq, sq]
    return sparse.csr_matrix((vals, (rows, cols)), shape=(faces.nodes.shape[0], n_p))


__all__ = ["BiphasicContactHistory", "femoral_layer_mesh", "layer_mesh", "solve_sphere_contact"]
