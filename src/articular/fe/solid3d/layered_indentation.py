"""SPEC §5.3's layered sphere–plane indentation in 3-D, to check the own axisymmetric solver against.

The knee variability study's problem (:mod:`articular.fe.spec`: a femoral sphere of radius R with its
cartilage on a bone shell, pressed into a tibial plane with its cartilage on a bone block, both bonded)
built as a quarter model in CalculiX with the 3-D tier's pieces: each body is a quarter disc of triangles
extruded into quadratic wedges (:func:`~articular.fe.solid3d.layer_mesh.extrude_layer`) — the cartilage in
``cartilage_elements`` wedges, the bone beneath as a stratum in ``bone_elements`` — the tibial bone's base
and the femoral bone's inner surface tied to reference nodes (held; driven down), the cut faces on the planes
x = 0 and y = 0 held normal to themselves. The same geometry, laws, depth and contact as the axisymmetric
mesh (:func:`articular.fe.mesh.indentation_mesh`): the plane a disc of ``plane_radius``, the sphere's
articular surface reaching the radius 0.8 × that (its polar extent there), each point of the sphere's
surface at the polar angle asin(r/R) of its planar twin.

Each body's articular surface is the same quarter-disc triangulation: rings at the axisymmetric mesh's radial
spacing (``radial_size`` up to the fine zone, then ``growth``), points along each ring at about that spacing,
joined by a Delaunay triangulation (scipy) of the convex quarter disc.

:func:`layered_indentation_3d` solves it at ``points`` depths (one CalculiX step each, so the curve is
sampled there) and returns an :class:`~articular.fe.problem.IndentationCurve` like the other engines'.
Units: mm, N, MPa.
"""

from __future__ import annotations

import time

import numpy as np

from articular.errors import InputError

__all__ = ["quarter_disc", "layered_indentation_model", "layered_indentation_3d"]

#: The model is a quarter of the axisymmetric body: forces are × 4.
SYMMETRY = 4


def quarter_disc(radius_mm: float, fine_mm: float, fine_extent_mm: float, growth: float) -> tuple[np.ndarray, np.ndarray]:
    """A triangulated quarter disc (x, y ≥ 0) in the plane z = 0, normals +z: rings graded like the axisymmetric
    mesh's radial nodes, points along each ring about one ring spacing apart (both ends on the axes)."""
    from scipy.spatial import Delaunay

    from articular.fe.solid3d.mesh import graded_axis

    r = graded_axis(radius_mm, fine_mm, min(fine_extent_mm, radius_mm), growth)
    pts = [np.zeros((1, 2))]
    for k in range(1, len(r)):
        spacing = r[k] - r[k - 1]
        n = max(1, int(np.ceil(0.5 * np.pi * r[k] / spacing)))
        t = np.linspace(0.0, 0.5 * np.pi, n + 1)
        pts.append(np.column_stack([r[k] * np.cos(t), r[k] * np.sin(t)]))
    xy = np.vstack(pts)
    xy[np.abs(xy) < 1e-12 * radius_mm] = 0.0
    tri = Delaunay(xy).simplices
    a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tri = tri[np.abs(cross) > 1e-12 * radius_mm ** 2]       # slivers Delaunay may leave along the outer arc
    cross = cross[np.abs(cross) > 1e-12 * radius_mm ** 2]
    tri[cross < 0] = tri[cross < 0][:, ::-1]                # every normal +z
    return np.column_stack([xy, np.zeros(len(xy))]), tri


def _body(name: str, vertices: np.ndarray, faces: np.ndarray, direction: np.ndarray, cartilage_mm: float,
          bone_mm: float, spec, cartilage_law, bone_law, reference_mm: np.ndarray):
    """One body: the cartilage wedges on a bone stratum, its deepest nodes tied to a reference node, its cut
    faces' nodes (off the tied ones) on the symmetry planes."""
    from articular.fe.solid3d.deck import Part, Section
    from articular.fe.solid3d.layer_mesh import extrude_layer

    m = extrude_layer(vertices, faces, np.full(len(vertices), float(cartilage_mm)),
                      layers=spec.mesh.cartilage_elements, direction=direction, smoothing_iterations=0,
                      untangle_rounds=0, name=name, strata=(("bone_block", float(bone_mm), spec.mesh.bone_elements),))
    if m.dropped_faces or m.thinned or m.strata_thinned:
        raise InputError(f"{name}: the quarter disc's wedges folded ({m.dropped_faces} faces dropped, {m.thinned} "
                         "vertices thinned): a finer radial_size or a larger radius")
    n = m.nodes_mm
    free = np.ones(len(n), bool)
    free[m.node_sets["bone"]] = False
    scale = float(np.max(np.abs(n)))
    node_sets = dict(m.node_sets, x0=np.flatnonzero((np.abs(n[:, 0]) < 1e-9 * scale) & free),
                     y0=np.flatnonzero((np.abs(n[:, 1]) < 1e-9 * scale) & free))
    sections = (Section(np.asarray(m.element_sets["cartilage"]), cartilage_law.calculix_material(), name="cartilage"),
                Section(np.asarray(m.element_sets["bone_block"]), bone_law.calculix_material(), name="bone_block"))
    part = Part(name, n, m.elements, "C3D15", bone_set="bone", reference_mm=np.asarray(reference_mm, float),
                node_sets=node_sets, face_sets=m.face_sets, sections=sections)
    return part, m


def layered_indentation_model(spec, *, points: int = 4, increment: float = 0.5):
    """The quarter 3-D CalculiX model of ``spec`` (an :class:`~articular.fe.spec.IndentationSpec`; module
    docstring) driven to ``points`` equally spaced depths up to ``spec.depth_mm``, each step started with
    ``increment`` of it (CalculiX grows or cuts it), and its mesh facts."""
    from articular.fe.solid3d.deck import ContactPair, LoadStep, SolidModel, Support

    if spec.friction:
        raise InputError("the 3-D layered indentation is frictionless (the axisymmetric reference's default): "
                         f"got friction {spec.friction}")
    if not 1 <= int(points) <= 50:
        raise InputError(f"points: 1 to 50 depths along the curve, got {points}")
    R, hf, ht = spec.sphere_radius_mm, spec.femoral_cartilage_mm, spec.tibial_cartilage_mm
    W, D, B = spec.plane_radius_mm, spec.plane_bone_mm, spec.sphere_bone_mm
    st = spec.mesh
    a = float(np.sqrt(2.0 * R * spec.depth_mm))
    fine = st.fine_extent_mm if st.fine_extent_mm is not None else 1.3 * a
    # the plane: the top of its cartilage at z = 0, extruded down
    v, f = quarter_disc(W, st.radial_size_mm, fine, st.growth)
    plane, _ = _body("tibia", v, f, np.tile([0.0, 0.0, -1.0], (len(v), 1)), ht, D, spec,
                              spec.materials["plane_cartilage"], spec.materials["plane_bone"],
                              np.array([0.0, 0.0, -ht - D]))
    # the sphere: touching the plane at the origin, its centre at (0, 0, R); the same rings mapped to polar angles
    r_max = 0.8 * W if 0.8 * W < R - hf - B else 0.8 * (R - hf - B)
    vs, fs = quarter_disc(r_max, st.radial_size_mm, min(fine, r_max), st.growth)
    r = np.hypot(vs[:, 0], vs[:, 1])
    phi = np.arcsin(np.clip(r / R, 0.0, 1.0))
    scale = np.divide(R * np.sin(phi), r, out=np.ones_like(r), where=r > 0)
    centre = np.array([0.0, 0.0, R])
    on_sphere = np.column_stack([vs[:, 0] * scale, vs[:, 1] * scale, R - R * np.cos(phi)])
    inward = centre - on_sphere
    inward /= np.linalg.norm(inward, axis=1, keepdims=True)
    # the articular side faces the plane (−z): the triangles turned over
    sphere, _ = _body("femur", on_sphere, fs[:, ::-1], inward, hf, B, spec,
                                spec.materials["sphere_cartilage"], spec.materials["sphere_bone"], centre)
    # the axisymmetric problem's penalty at the same settings (the spec's, or 10 × the softer P-wave modulus over
    # its smallest contact-element edge): the overclosure is microns either way
    from articular.fe.spec import build_problem

    penalty = float(build_problem(spec).penalty_MPa_per_mm)
    contact = ContactPair(("tibia", "articular"), ("femur", "articular"), penalty_MPa_per_mm=penalty)
    supports = tuple(Support(p, s, (d,)) for p in ("tibia", "femur") for s, d in (("x0", 1), ("y0", 2)))
    depths = spec.depth_mm * np.arange(1, int(points) + 1) / int(points)
    steps = tuple(LoadStep(f"depth_{k + 1}", displacement_mm={"femur": (0.0, 0.0, -float(d)), "tibia": (0.0, 0.0, 0.0)},
                           nlgeom=True, increments=(increment, 1e-4))
                  for k, d in enumerate(depths))
    model = SolidModel((plane, sphere), (contact,), supports, steps,
                       title=f"SPEC 5.3 layered indentation in 3-D: R {R}, cartilage {hf} / {ht} mm")
    facts = {"wedges": {"tibia": int(len(plane.elements)), "femur": int(len(sphere.elements))},
             "nodes": int(len(plane.nodes_mm) + len(sphere.nodes_mm)),
             "surface_triangles": {"tibia": int(len(f)), "femur": int(len(fs))},
             "penalty_MPa_per_mm": float(penalty), "depths_mm": depths.tolist()}
    return model, facts


def layered_indentation_3d(spec, *, points: int = 4, timeout_s: float = 4 * 3600.0, workdir=None):
    """Solve ``spec`` in 3-D (module docstring): an :class:`~articular.fe.problem.IndentationCurve` at ``points``
    depths (engine ``"calculix3d"``): the total (360°) force from the femoral reference node's reaction, the
    contact radius (the farthest tibial articular node CalculiX reports in contact, from the axis, as built)
    and the peak of the pressure recovered from the stresses. A run that stops is a partial curve
    (``converged`` False, the depths that finished), never raised. The contact radius is the current one
    (node positions plus displacements), as the axisymmetric engines report it."""
    from articular.fe.problem import IndentationCurve
    from articular.fe.solid3d.run import run_solid

    model, facts = layered_indentation_model(spec, points=points)
    t0 = time.perf_counter()
    # (not the spec's timeout_s, which is the axisymmetric CalculiX engine's: the 3-D model takes tens of minutes)
    res = run_solid(model, timeout_s=timeout_s, workdir=workdir, keep_files=workdir is not None)
    wall = time.perf_counter() - t0
    done = int(res.steps_completed)
    depth, force, radius, peak = [], [], [], []
    for k in range(done):
        depth.append(facts["depths_mm"][k])
        # the femur's reference node is driven down: the force that holds it there is −z, the contact force's size
        force.append(-SYMMETRY * float(res.reference_force_N["femur"][k][2]))
        surf = res.surface("tibia", "articular", step=k)
        xy = (surf.coordinates_mm + surf.displacement_mm)[:, :2]      # the current radius, as the other engines'
        touching = np.asarray(surf.in_contact, bool)
        radius.append(float(np.hypot(*xy[touching].T).max()) if touching.any() else 0.0)
        peak.append(float(surf.peak_pressure_MPa))
    curve = IndentationCurve(np.array(depth), np.array(force), np.array(radius), np.array(peak), "calculix3d",
                             int(sum(facts["wedges"].values())), wall, bool(res.converged and done == len(model.steps)),
                             res.message)
    curve.extra.update(facts)
    curve.extra["threads"] = res.threads
    return curve
