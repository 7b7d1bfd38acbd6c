"""A rigid sphere on a cartilage-like layer bonded to a rigid bone, in 3-D and axisymmetric.

The check of the wedge layers (:mod:`.layer_mesh`) and of bones tied to a reference node: the
same problem solved by the 3-D tier (a quarter of a flat layer extruded from a triangulated
square, its bone side tied to a held reference node, a rigid sphere cap driven down) and by
the own axisymmetric solver (:mod:`articular.fe.solver`, itself verified against CalculiX and
the thin-layer asymptote). Both take finite strains (NLGEOM) and the same St Venant–Kirchhoff
("linear") law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from articular.errors import InputError
from articular.fe.solid3d.deck import ContactPair, LoadStep, Part, SolidModel, Support, layer_penalty_MPa_per_mm
from articular.fe.solid3d.layer_mesh import extrude_layer
from articular.fe.solid3d.mesh import graded_axis, sphere_cap_mesh

__all__ = ["BondedLayerCase", "bonded_layer_model", "bonded_layer_axisymmetric", "grid_triangles"]

SYMMETRY = 4


@dataclass(frozen=True)
class BondedLayerCase:
    """Sphere radius, layer thickness and elasticity, depth, mesh (mm, MPa)."""

    radius_mm: float = 20.0
    thickness_mm: float = 2.0
    modulus_MPa: float = 10.0
    poisson: float = 0.45
    depth_mm: float = 0.06
    layers: int = 3
    element_mm: float | None = None      # in-plane size near the contact; default a/8
    extent: float = 6.0                  # the layer reaches extent × a from the axis
    material: object | None = None       # an articular.fe.materials law; None: linear (modulus_MPa, poisson)

    def law(self):
        """The layer's constitutive law (:mod:`articular.fe.materials`)."""
        from articular.fe.materials import material_from_dict

        return self.material or material_from_dict("linear", {"E": self.modulus_MPa, "nu": self.poisson})

    @property
    def contact_radius_mm(self) -> float:
        """√(2 R δ): the thin-layer contact radius (the rigid sphere's intersection with the surface)."""
        return float(np.sqrt(2.0 * self.radius_mm * self.depth_mm))

    @property
    def element_size_mm(self) -> float:
        """``element_mm``, or a/8 when not given."""
        return self.element_mm or self.contact_radius_mm / 8.0


def grid_triangles(x: np.ndarray, y: np.ndarray, z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The grid ``x`` × ``y`` at height ``z`` split into triangles whose normals point to +z."""
    X, Y = np.meshgrid(x, y, indexing="ij")
    v = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
    idx = np.arange(X.size).reshape(X.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def bonded_layer_model(case: BondedLayerCase = BondedLayerCase()) -> SolidModel:
    """The quarter 3-D model of ``case`` (module docstring)."""
    if not 0 < case.depth_mm < 0.5 * case.thickness_mm:
        raise InputError(f"bonded layer: depth {case.depth_mm} mm must be positive and below half the thickness")
    a = case.contact_radius_mm
    h_el = case.element_size_mm
    x = graded_axis(case.extent * a, h_el, 1.3 * a, 1.3)
    v, f = grid_triangles(x, x)
    layer = extrude_layer(v, f, np.full(len(v), case.thickness_mm), layers=case.layers,
                          direction=np.tile([0.0, 0.0, -1.0], (len(v), 1)), name="layer")
    n = layer.nodes_mm
    free = np.ones(len(n), bool)
    free[layer.node_sets["bone"]] = False        # the bone's nodes follow its reference node alone
    node_sets = dict(layer.node_sets, x0=np.flatnonzero((np.abs(n[:, 0]) < 1e-9) & free),
                     y0=np.flatnonzero((np.abs(n[:, 1]) < 1e-9) & free))
    cap_x = graded_axis(2.0 * a, 0.8 * h_el, 2.0 * a)
    cap = sphere_cap_mesh(case.radius_mm, cap_x, cap_x, thickness_mm=0.5 * a)
    parts = (
        Part("layer", n, layer.elements, "C3D15", material=case.law().calculix_material(),
             bone_set="bone", reference_mm=np.array([0.0, 0.0, -case.thickness_mm]), node_sets=node_sets,
             face_sets=layer.face_sets),
        Part("sphere", cap.nodes_mm, cap.elements, "C3D8", rigid=True, reference_mm=np.array([0.0, 0.0, case.radius_mm]),
             face_sets={"surface": (cap.faces["contact"], np.full(len(cap.faces["contact"]), 1))}),
    )
    supports = (Support("layer", "x0", (1,)), Support("layer", "y0", (2,)))
    step = LoadStep("indent", displacement_mm={"sphere": (0.0, 0.0, -case.depth_mm), "layer": (0.0, 0.0, 0.0)},
                    nlgeom=True)
    contact = ContactPair(("layer", "articular"), ("sphere", "surface"),
                          penalty_MPa_per_mm=layer_penalty_MPa_per_mm(case.law(), h_el))
    return SolidModel(parts, (contact,), supports, (step,),
                      title=f"bonded layer: rigid sphere R {case.radius_mm} on {case.thickness_mm} mm, E {case.modulus_MPa}")


def bonded_layer_axisymmetric(case: BondedLayerCase = BondedLayerCase()) -> dict:
    """The own axisymmetric solver at ``case.depth_mm``: the whole sphere's ``force_N``,
    ``peak_pressure_MPa`` and ``contact_radius_mm``."""
    from articular.fe.materials import material_from_dict
    from articular.fe.mesh import IndentationMeshSettings, indentation_mesh
    from articular.fe.problem import IndentationProblem
    from articular.fe.solver import solve_indentation

    a = case.contact_radius_mm
    mesh = indentation_mesh(
        sphere_radius_mm=case.radius_mm, sphere_cartilage_mm=0.0, plane_cartilage_mm=case.thickness_mm,
        depth_mm=case.depth_mm, plane_radius_mm=case.extent * a, plane_bone_mm=2.0, sphere_bone_mm=5.0,
        settings=IndentationMeshSettings(radial_size_mm=a / 30, fine_extent_mm=1.3 * a, cartilage_elements=6,
                                         bone_elements=2))
    rigid = material_from_dict("linear", {"E": 1e7, "nu": 0.3})
    layer = case.law()
    curve = solve_indentation(IndentationProblem(mesh=mesh, materials={"sphere_bone": rigid, "plane_bone": rigid,
                                                                       "plane_cartilage": layer},
                                                 depth_mm=case.depth_mm, steps=2))
    if not curve.converged:
        raise InputError(f"the axisymmetric reference did not converge: {curve.message}")
    return {"force_N": float(curve.force_N[-1]), "peak_pressure_MPa": float(curve.peak_pressure_MPa[-1]),
            "contact_radius_mm": float(curve.contact_radius_mm[-1])}
