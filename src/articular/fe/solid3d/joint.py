"""A joint as data for the 3-D FE tier: bones, their cartilage layers, contact pairs, ligaments, load instants.

A :class:`Joint` is what a researcher brings: two or more bones, each with one or more deformable layers
(cartilage, menisci, a polyethylene insert — each an articular surface in mm with a thickness per face and
a constitutive law from :mod:`articular.fe.materials`), rigid or with elastic bone strata beneath, contact
pairs between layers, ligaments as tension-only springs between bone points, and load instants.
One bone is loaded (``Joint.loaded``); the others are held.

:func:`joint_model` turns one instant into a :class:`~articular.fe.solid3d.deck.SolidModel`:

* every layer is extruded into quadratic wedges (:func:`~articular.fe.solid3d.layer_mesh.extrude_surface`),
  ``Joint.element_layers`` of them through its thickness; the layers of one bone form one part tied to one
  reference node (the bone's), face set ``<layer>`` each;
* a transversely isotropic or orthotropic law takes its axis 1 from each column's articular normal
  (:func:`~articular.fe.solid3d.layer_mesh.articular_normals`, SPEC §5.2's contact direction);
* a force instant starts in contact, at the EF's pose at ``Joint.approach_fraction`` of the load (a rigid bone
  without contact is free, and CalculiX cannot start from there): by default the loaded bone is *placed* there
  in the deck (``SolidModel.start_pose``) and one step applies the force from that pose (``start = "placed"``);
  with ``start = "approach_step"`` a first, displacement-controlled step drives it there (the older route). On
  the default path (5 %, 4 increments) the two agree and the placed one needs 41 Newton iterations against 58
  on the MRI knee; from the full-load pose in one increment the placed start is 2.5× faster but its 2 mm² peaks
  lie 2–12 % from the 4-increment path's, the approach step's within 1 % (docs/fe3d.md). The free directions carry
  the force; held directions stay at the approach's value (zero for the fixed bones); rotations are held
  unless the instant frees some (about the loaded bone's :func:`reference_point`, with a moment). A
  displacement instant is one step;
* a tendon (:class:`Tendon`) pulls the loaded bone at its insertion toward its origin or last pulley with the
  instant's tension (``LoadInstant.tendon_force_N``): in FE a node tied to the bone's rigid body carries the
  force (:class:`~articular.fe.solid3d.deck.LoadPoint`), so its moment follows the bone's turn; the direction is
  the line as built, in FE and EF alike (the solved pose's turn of that line is reported);
* ligaments become CalculiX ``SPRINGA`` elements (:class:`~articular.fe.solid3d.deck.Spring`) whose table is
  Blankevoort's law (:func:`blankevoort_table`) or a measured force–elongation curve (:meth:`Ligament.table`);
* :class:`Region` s name parts of a slave layer (one side of a plane) read out like layers.

:func:`joint_ef` solves the elastic foundation of the same surfaces, thickness and ligaments: the approach,
and the comparison (SPEC §8). Its layers use each law's small-strain confined modulus along the articular
normal (:func:`confined_modulus_MPa`: C₁₁ in material axes for an oriented law), in series with the bone
strata under them; the EF's linear law depends on that modulus only. It pairs only the layers of the
contact pairs (:func:`ef_layers`).

Units: mm, N, MPa.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from articular.errors import ArticularError, InputError

__all__ = ["APPROACH_FRACTION", "Bone", "Contact", "Joint", "Layer", "Ligament", "LoadInstant", "Region", "Stratum",
           "Tendon", "blankevoort_table", "confined_modulus_MPa", "ef_layers", "ef_warnings", "joint_ef", "joint_model",
           "reference_point", "refined"]

#: The approach step drives the loaded bone to the EF's pose at this fraction of the instant's load (the default
#: of ``Joint.approach_fraction``).
APPROACH_FRACTION = 0.05
#: The Blankevoort table runs to this strain (past any ligament's failure at 10–20 %): CalculiX's spring
#: has no stiffness beyond its table.
TABLE_MAX_STRAIN = 1.0
#: Strain step of the table in the toe region (linear beyond, where the law is exactly linear).
TABLE_TOE_STEP = 5e-4


@dataclass(frozen=True)
class Layer:
    """A deformable layer on a bone: its articular surface (normals into the joint, mm), thickness per face
    (mm) and law (an :mod:`articular.fe.materials` law with a CalculiX card); ``element_layers`` its own wedges
    through the thickness (default: the joint's; one suffices for a metal component).

    The FE extrudes each vertex along its smoothed −normal by the thickness, unless ``extrusion_direction`` (a
    unit vector into the bone) is given: then every column runs along it, ``column_mm`` long per face (a
    meniscus: straight down to its base, where columns along the normals of its sloped, rough top cross). The EF
    uses ``thickness_mm``, the depth along each face's normal, of the same solid."""

    name: str
    surface: object
    thickness_mm: np.ndarray
    law: object
    source: str = ""
    element_layers: int | None = None
    extrusion_direction: np.ndarray | None = None
    column_mm: np.ndarray | None = None


@dataclass(frozen=True)
class Stratum:
    """Bone beneath every layer of a bone: ``thickness_mm`` deep, linear elastic ``law``, ``elements`` wedges."""

    name: str
    thickness_mm: float
    law: object
    elements: int = 1


@dataclass(frozen=True)
class Bone:
    """A bone: its layers, bone strata beneath them (outermost first; none: rigid) and reference point (mm;
    default the centroid of its layers' articular vertices, :func:`reference_point`). Below the strata the bone
    is rigid."""

    name: str
    layers: tuple[Layer, ...]
    strata: tuple[Stratum, ...] = ()
    reference_mm: np.ndarray | None = None


@dataclass(frozen=True)
class Contact:
    """Penalty contact between two layers (by name); ``slave`` is the finer, deformable face whose pressure is
    read out. ``friction`` μ (frictionless by default; μ = 0.02 did not converge on two joints, docs/fe3d.md)."""

    slave: str
    master: str
    friction: float = 0.0


@dataclass(frozen=True)
class Ligament:
    """A tension-only spring from ``point_a_mm`` on ``bone_a`` to ``point_b_mm`` on ``bone_b`` (mm, in the joint's
    frame as built), slack below ``slack_mm``: Blankevoort's law (SPEC §6, ``stiffness_N`` per unit strain), or a
    measured force–elongation curve (``curve_elongation_mm`` beyond the slack length, increasing from 0, and
    ``curve_force_N``), continued beyond its last point with its last slope."""

    name: str
    bone_a: str
    point_a_mm: np.ndarray
    bone_b: str
    point_b_mm: np.ndarray
    stiffness_N: float | None
    slack_mm: float
    transition_strain: float = 0.06
    curve_elongation_mm: tuple[float, ...] | None = None
    curve_force_N: tuple[float, ...] | None = None

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.asarray(self.point_b_mm, float) - np.asarray(self.point_a_mm, float)))

    def tension_N(self, length_mm) -> np.ndarray:
        """Tension (N) at a length (mm)."""
        from articular.musculoskeletal.ligament_law import blankevoort_force

        L = np.asarray(length_mm, float)
        if self.curve_elongation_mm is None:
            return blankevoort_force(L, self.slack_mm, self.stiffness_N, transition_strain=self.transition_strain)
        e, f = np.asarray(self.curve_elongation_mm, float), np.asarray(self.curve_force_N, float)
        x = L - self.slack_mm
        slope = (f[-1] - f[-2]) / (e[-1] - e[-2])
        return np.where(x <= 0.0, 0.0, np.where(x <= e[-1], np.interp(x, e, f), f[-1] + slope * (x - e[-1])))

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """The CalculiX spring table: (elongation from the length as built (mm), force (N)), from zero length to
        :data:`TABLE_MAX_STRAIN` beyond the slack length."""
        if self.curve_elongation_mm is None:
            return blankevoort_table(self.length_mm, self.slack_mm, self.stiffness_N, self.transition_strain)
        e = np.asarray(self.curve_elongation_mm, float)
        far = max(TABLE_MAX_STRAIN * self.slack_mm, 2.0 * e[-1])
        lengths = np.unique(np.concatenate([[0.0, self.slack_mm], self.slack_mm + e, [self.slack_mm + far]]))
        return lengths - self.length_mm, self.tension_N(lengths)


@dataclass(frozen=True)
class Tendon:
    """A tendon's pull on the loaded bone: at ``insertion_mm`` (on the bone, as built) along the line toward
    ``toward_mm`` (its origin or the last pulley it wraps over, fixed in the joint's frame; mm). An instant gives
    its tension (``LoadInstant.tendon_force_N``). The direction is that line as built, kept while the bone moves
    (FE's ``*CLOAD``); the point moves with the bone."""

    name: str
    insertion_mm: np.ndarray
    toward_mm: np.ndarray

    @property
    def direction(self) -> np.ndarray:
        d = np.asarray(self.toward_mm, float) - np.asarray(self.insertion_mm, float)
        return d / np.linalg.norm(d)

    def turn_deg(self, pose: np.ndarray) -> float:
        """The angle (degrees) between the applied direction and the line from the insertion at ``pose`` (4 × 4,
        the loaded bone's) to ``toward_mm``: how far a follower tendon would have turned."""
        x = pose[:3, :3] @ np.asarray(self.insertion_mm, float) + pose[:3, 3]
        d = np.asarray(self.toward_mm, float) - x
        c = float(np.clip(d @ self.direction / np.linalg.norm(d), -1.0, 1.0))
        return float(np.degrees(np.arccos(c)))


@dataclass(frozen=True)
class LoadInstant:
    """One load case of the loaded bone: a force (N; ``free`` its free translations, the others held) or a
    displacement (mm; ``None`` for a free direction). Rotations about x, y, z through the bone's reference
    point (:func:`reference_point`) are held but those in ``free_rotations``, which carry ``moment_Nmm``
    (N·mm about that point; zero where not given). A force instant may add tendon tensions
    (``tendon_force_N``: (tendon name, N) pairs of the joint's :class:`Tendon` s), alone (``force_N`` zero) or
    with the force; a tendon's component along a held translation or its moment about a held rotation goes to
    the support."""

    name: str
    force_N: tuple[float, float, float] | None = None
    displacement_mm: tuple | None = None
    free: tuple[bool, bool, bool] = (True, True, True)
    moment_Nmm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    free_rotations: tuple[bool, bool, bool] = (False, False, False)
    tendon_force_N: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class Region:
    """A named part of a layer: its faces whose centroid lies on the side of the plane through ``point_mm`` that
    ``normal`` points to (mm, the joint's frame as built), e.g. the medial half of a femoral cartilage."""

    name: str
    layer: str
    point_mm: np.ndarray
    normal: np.ndarray

    def mask(self, centroids_mm: np.ndarray) -> np.ndarray:
        return (np.asarray(centroids_mm, float) - self.point_mm) @ self.normal >= 0.0


@dataclass(frozen=True)
class Joint:
    """A joint as data (module docstring). ``element_layers`` wedges through each layer; ``nlgeom`` finite
    strains (needs a hyperelastic law to be meaningful: CalculiX's ``*ELASTIC`` with NLGEOM is St
    Venant–Kirchhoff, which softens in compression); ``load_increments`` of the force step;
    ``approach_fraction`` of the load at whose EF pose the force step starts (default
    :data:`APPROACH_FRACTION`; up to 1: the EF, stiffer than the FE, stops short of the FE's pose); ``start``
    how it gets there: ``"placed"`` (the bone put at that pose in the deck, one step) or ``"approach_step"`` (a
    displacement-controlled step first; module docstring)."""

    name: str
    bones: tuple[Bone, ...]
    contacts: tuple[Contact, ...]
    loaded: str
    instants: tuple[LoadInstant, ...]
    ligaments: tuple[Ligament, ...] = ()
    element_layers: int = 3
    nlgeom: bool = False
    load_increments: int = 4
    approach_fraction: float = 0.05
    regions: tuple[Region, ...] = ()
    start: str = "placed"
    tendons: tuple[Tendon, ...] = ()
    source: str = ""
    notes: dict = field(default_factory=dict)

    def bone(self, name: str) -> Bone:
        for b in self.bones:
            if b.name == name:
                return b
        raise InputError(f"{self.source or 'joint'}: no bone {name!r}; bones: {[b.name for b in self.bones]}")

    def layer(self, name: str) -> tuple[Bone, Layer]:
        for b in self.bones:
            for lay in b.layers:
                if lay.name == name:
                    return b, lay
        raise InputError(f"{self.source or 'joint'}: no layer {name!r}; layers: "
                         f"{[lay.name for b in self.bones for lay in b.layers]}")

    def tendon(self, name: str) -> Tendon:
        for t in self.tendons:
            if t.name == name:
                return t
        raise InputError(f"{self.source or 'joint'}: no tendon {name!r}; tendons: {[t.name for t in self.tendons]}")

    def tendon_loads(self, instant: LoadInstant) -> list[tuple[Tendon, np.ndarray]]:
        """Each tendon the instant tensions with its force vector (N, along its direction as built)."""
        return [(self.tendon(n), float(f) * self.tendon(n).direction) for n, f in instant.tendon_force_N]

    def tendon_pull_N(self, instant: LoadInstant) -> np.ndarray:
        """(3,) N: the sum of the instant's tendon forces (zero without tendons)."""
        return sum((f for _, f in self.tendon_loads(instant)), np.zeros(3))

    def instant(self, name: str) -> LoadInstant:
        for i in self.instants:
            if i.name == name:
                return i
        raise InputError(f"{self.source or 'joint'}: no instant {name!r}; instants: {[i.name for i in self.instants]}")


def blankevoort_table(length_mm: float, slack_mm: float, stiffness_N: float,
                      transition_strain: float = 0.06) -> tuple[np.ndarray, np.ndarray]:
    """Blankevoort's law as a CalculiX spring table: (elongation from ``length_mm`` (mm), force (N)).

    From shortening to nothing (zero force) through the slack length and the toe region (sampled every
    :data:`TABLE_TOE_STEP` of strain, where the law is quadratic: the linear interpolation is off by
    k·step²/(8 ε_t) at most, 0.01 N at k = 2000 N) to :data:`TABLE_MAX_STRAIN` (the linear region, exact).
    """
    from articular.musculoskeletal.ligament_law import blankevoort_force

    L, l0, et = float(length_mm), float(slack_mm), float(transition_strain)
    if not (L > 0 and l0 > 0 and stiffness_N > 0 and 0 < et < TABLE_MAX_STRAIN):
        raise InputError(f"Blankevoort table: length {L} mm, slack {l0} mm, stiffness {stiffness_N} N and transition "
                         f"strain {et} must all be > 0 (and the strain < {TABLE_MAX_STRAIN})")
    strains = np.concatenate([np.arange(0.0, et, TABLE_TOE_STEP), [et, TABLE_MAX_STRAIN]])
    lengths = np.concatenate([[0.0], l0 * (1.0 + strains)])
    lengths = np.unique(lengths)
    force = blankevoort_force(lengths, l0, stiffness_N, transition_strain=et)
    return lengths - L, force


def reference_point(bone: Bone) -> np.ndarray:
    """The point (mm) a bone's load, moment and rotations refer to: ``bone.reference_mm``, or the centroid of its
    layers' articular vertices (the same point for the FE's reference node and the EF's moments)."""
    if bone.reference_mm is not None:
        return np.asarray(bone.reference_mm, float)
    return np.vstack([lay.surface.vertices for lay in bone.layers]).mean(axis=0)


def refined(layer: Layer, times: int = 1) -> Layer:
    """``layer`` with each triangle split into four, ``times`` times (edge midpoints; thickness per face
    inherited): the in-plane refinement of a mesh-convergence study."""
    import trimesh

    from articular.geometry.surface import Surface

    v, f, h = np.asarray(layer.surface.vertices, float), np.asarray(layer.surface.faces), np.asarray(layer.thickness_mm)
    for _ in range(int(times)):
        v, f = trimesh.remesh.subdivide(v, f)
        h = np.repeat(h, 4)                 # trimesh puts face i's four children at 4i … 4i + 3
    column = None if layer.column_mm is None else np.repeat(np.asarray(layer.column_mm), 4 ** int(times))
    return replace(layer, surface=Surface(v, f, name=layer.surface.name), thickness_mm=h, column_mm=column)


def _oriented(law) -> bool:
    return hasattr(law, "calculix_material_oriented")


def _bone_part(bone: Bone, element_layers: int):
    """One part per bone: its layers' wedges merged, tied to the bone's reference node."""
    from articular.fe.solid3d.deck import Part, Section
    from articular.fe.solid3d.layer_mesh import articular_normals, extrude_surface

    strata = tuple((s.name, float(s.thickness_mm), int(s.elements)) for s in bone.strata)
    nodes, elements, sections, face_sets, bone_nodes, meshes, cartilage_nodes = [], [], [], {}, [], {}, {}
    n_off = e_off = 0
    for lay in bone.layers:
        try:
            if lay.extrusion_direction is None:
                m = extrude_surface(lay.surface, lay.thickness_mm, layers=lay.element_layers or element_layers,
                                    name=lay.name, strata=strata)
            else:
                m = extrude_surface(lay.surface, lay.column_mm, layers=lay.element_layers or element_layers,
                                    name=lay.name, strata=strata, direction=lay.extrusion_direction)
        except InputError as exc:
            raise InputError(f"layer {lay.name!r} of bone {bone.name!r}: {exc}") from None
        meshes[lay.name] = m
        nodes.append(m.nodes_mm)
        elements.append(np.asarray(m.elements) + n_off)
        bone_nodes.append(np.asarray(m.node_sets["bone"]) + n_off)
        top_el, top_face = m.face_sets["articular"]
        face_sets[lay.name] = (np.asarray(top_el) + e_off, np.asarray(top_face))
        cart = np.asarray(m.element_sets.get("cartilage", np.arange(len(m.elements))))
        # the cartilage's nodes off its bone interface (where CalculiX's nodal stresses average in the bone)
        interface = np.asarray(m.node_sets["subchondral" if strata else "bone"])
        cartilage_nodes[lay.name] = np.setdiff1d(np.unique(np.asarray(m.elements)[cart]), interface) + n_off
        if _oriented(lay.law):
            sections.append(Section(cart + e_off, lay.law.calculix_material_oriented(),
                                    articular_normals(m)[cart], name=f"{lay.name}"))
        else:
            sections.append(Section(cart + e_off, lay.law.calculix_material(), name=f"{lay.name}"))
        for s in bone.strata:
            sections.append(Section(np.asarray(m.element_sets[s.name]) + e_off, s.law.calculix_material(),
                                    name=f"{lay.name}_{s.name}"))
        n_off += len(m.nodes_mm)
        e_off += len(m.elements)
    part = Part(bone.name, np.vstack(nodes), np.vstack(elements), "C3D15", bone_set="bone",
                reference_mm=reference_point(bone),
                node_sets={"bone": np.concatenate(bone_nodes)}, face_sets=face_sets, sections=tuple(sections))
    return part, meshes, cartilage_nodes


def confined_modulus_MPa(law) -> float:
    """A law's small-strain stiffness through a laterally confined layer along its axis 1 (MPa): C₁₁ in material
    axes for an oriented (orthotropic, transversely isotropic) law, whose axis 1 the FE puts on the articular
    normal; K + 4G/3 for an isotropic one."""
    if _oriented(law):
        return float(law.stiffness[1, 1, 1, 1])        # material direction 1 is the tensor's index 1
    return float(law.initial_confined_modulus_MPa)


#: An EF layer whose law is this much stiffer confined than in uniaxial tension is nearly incompressible: the
#: EF's confined modulus then overstates the stiffness of a layer free to bulge (SPEC §5.1; docs/fe3d.md).
NEARLY_INCOMPRESSIBLE_RATIO = 10.0


def _ef_constants(layer: Layer, strata: tuple) -> tuple[np.ndarray, float, float]:
    """(thickness per face, E, ν) of the EF layer standing for ``layer`` and the bone strata under it.

    The EF's linear law is p = M d/h with M the confined modulus: the cartilage (h_c, M_c) and strata (h_s, M_s)
    in series give d = p (h_c/M_c + Σ h_s/M_s), i.e. one layer of thickness h_c + Σ h_s and modulus
    (h_c + Σ h_s)/(h_c/M_c + Σ h_s/M_s). E is chosen so that the EF's aggregate modulus at ν = 0.3 equals it
    (the linear law depends on M alone).
    """
    from articular.contact.laws import aggregate_modulus

    h = np.broadcast_to(np.asarray(layer.thickness_mm, float), (layer.surface.n_faces,))
    compliance = h / confined_modulus_MPa(layer.law) + sum(st.thickness_mm / confined_modulus_MPa(st.law)
                                                           for st in strata)
    total = h + sum(st.thickness_mm for st in strata)
    M = total / compliance
    nu = 0.3
    return total, M / aggregate_modulus(1.0, nu), nu


def ef_warnings(joint: Joint) -> list[str]:
    """Where the EF of :func:`joint_ef` is known to stand poorly for the FE of the same layers."""
    out = []
    for b in joint.bones:
        for lay in b.layers:
            G = float(lay.law.initial_shear_modulus_MPa)
            ratio = confined_modulus_MPa(lay.law) / (3.0 * G) if G > 0 else np.inf
            if ratio > NEARLY_INCOMPRESSIBLE_RATIO and not _oriented(lay.law):
                out.append(f"layer {lay.name}: nearly incompressible (confined modulus {confined_modulus_MPa(lay.law):.0f} "
                           f"MPa, {ratio:.0f}× 3G): the EF, laterally confined, will be far stiffer than the FE; calibrate "
                           "it (articular ef-calibrate) before trusting its pressures")
    return out


def _merged(layers, strata_of: dict) -> tuple[object, np.ndarray, np.ndarray, np.ndarray]:
    from articular.geometry.surface import Surface

    v, f, h, E, nu, off = [], [], [], [], [], 0
    for lay in layers:
        s = lay.surface
        v.append(s.vertices)
        f.append(np.asarray(s.faces) + off)
        off += len(s.vertices)
        t, e, n = _ef_constants(lay, strata_of[lay.name])
        h.append(t)
        E.append(np.full(s.n_faces, e))
        nu.append(np.full(s.n_faces, n))
    return (Surface(np.vstack(v), np.vstack(f), name="+".join(lay.name for lay in layers)), np.concatenate(h),
            np.concatenate(E), np.concatenate(nu))


def ef_layers(joint: Joint) -> dict[str, list]:
    """The layers of the EF, side ``a`` (the loaded bone's, in contact pairs) and ``b`` (their partners), in the
    order :func:`joint_ef` merges them (the contacts' order)."""
    sides: dict[str, list] = {"a": [], "b": []}
    for c in joint.contacts:
        for name in (c.slave, c.master):
            bone, lay = joint.layer(name)
            side = "a" if bone.name == joint.loaded else "b"
            if all(x.name != lay.name for x in sides[side]):
                sides[side].append(lay)
    return sides


class _PoseLoad:
    """The pose-dependent loads on the loaded bone for the EF's ``extra_load``, as the FE applies them, with
    moments about the bone's moved reference point ``x_ref`` (the solve runs with ``about_moves``: the FE's
    reference node carries the instant's force and the held translations' supports, which then add no moment):

    * the ligaments' pull (the other bones fixed), at the ligaments' moved ends;
    * each tendon's ``(x, f)`` in ``point_loads``: its force and its moment as built, (x − about) × f, are in the
      solve's load and moment; the FE's load node moves with the bone, so the lever becomes R (x − about): this
      adds (R (x − about) − (x − about)) × f.

    (A first version took moments about the fixed ``about`` and added (x_ref − about) × F for the instant's
    force; it left out the supports' moment (x_ref − about) × R_support, which a tendon pulling along a held
    translation made visible: the EF turned 3.3 × too little, a review's case, now a test.)
    """

    def __init__(self, ligaments, loaded: str, about_mm: np.ndarray, point_loads=()):
        self.ligs = [lg for lg in ligaments if loaded in (lg.bone_a, lg.bone_b)]
        self.loaded, self.about = loaded, np.asarray(about_mm, float)
        self.point_loads = [(np.asarray(x, float), np.asarray(f, float)) for x, f in point_loads]

    def __call__(self, pose: np.ndarray):
        x_ref = pose[:3, :3] @ self.about + pose[:3, 3]
        F, M = np.zeros(3), np.zeros(3)
        for x, f in self.point_loads:        # tendons: their force is in load_N, their moment as built in the moment
            M += np.cross(pose[:3, :3] @ (x - self.about) - (x - self.about), f)
        for lg in self.ligs:
            mine, other = ((lg.point_a_mm, lg.point_b_mm) if lg.bone_a == self.loaded else (lg.point_b_mm, lg.point_a_mm))
            x = pose[:3, :3] @ np.asarray(mine, float) + pose[:3, 3]
            d = np.asarray(other, float) - x
            L = float(np.linalg.norm(d))
            f = float(lg.tension_N(L)) * d / L
            F += f
            M += np.cross(x - x_ref, f)
        return F, M


def joint_ef(joint: Joint, instant: LoadInstant, *, load_scale: float = 1.0) -> dict:
    """EF of the joint at ``instant`` (module docstring): the loaded bone's layers in contact pairs against their
    partners (:func:`ef_layers`), bone strata in series with each layer (:func:`_ef_constants`).

    Returns the loaded bone's reference point's translation (mm, ``translation_mm``), its rotation vector (rad),
    the pose (4 × 4), ``contact_force_on_loaded_bone_N`` (what the contact pushes the loaded bone with),
    ``ligament_force_on_loaded_bone_N`` (what its ligaments pull it with), for a
    force instant ``support_force_N`` (what the held translations' supports exert at the reference point: the
    part of the load, tendons included, that neither the contact nor the ligaments carry), the contact metrics on
    side b (area mm², peak, 2 mm² peak and mean pressure MPa), every ligament's tension (N; those between held
    bones keep their tension as built) and the state.

    (The FE's ``reference_force_N`` is CalculiX's RF at the reference node, the force of the bone's elements and
    springs on it reversed: along free directions the load applied there — with tendons, which load their own
    nodes, the whole load — and along held ones the support's reaction less what enters at the tendons' nodes;
    :func:`~articular.pipelines.fe_joint.run_joint` reports the FE's support force from it.)
    """
    from scipy.spatial.transform import Rotation

    from articular.contact.ef import ElasticFoundation, Layer as EFLayer
    from articular.contact.equilibrium import solve_equilibrium
    from articular.contact.metrics import comparison_metrics

    moving = joint.bone(joint.loaded)
    strata_of = {lay.name: b.strata for b in joint.bones for lay in b.layers}
    sides = ef_layers(joint)
    if not sides["a"] or not sides["b"]:
        raise InputError(f"{joint.source or 'joint'}: no contact pairs the loaded bone {joint.loaded!r} with another bone")
    sa, ha, Ea, na = _merged(sides["a"], strata_of)
    sb, hb, Eb, nb = _merged(sides["b"], strata_of)
    ef = ElasticFoundation(sa, sb, layer_a=EFLayer(ha, Ea, na), layer_b=EFLayer(hb, Eb, nb))
    about = reference_point(moving)
    if instant.force_N is not None:
        import warnings

        from articular.contact.equilibrium import HeldLoadWarning

        load = load_scale * np.asarray(instant.force_N, float)
        tendons = [(t, load_scale * f) for t, f in joint.tendon_loads(instant)]
        total = load + sum((f for _, f in tendons), np.zeros(3))
        moment = load_scale * np.asarray(instant.moment_Nmm, float)
        for t, f in tendons:
            moment = moment + np.cross(np.asarray(t.insertion_mm, float) - about, f)
        pull = _PoseLoad(joint.ligaments, joint.loaded, about, [(t.insertion_mm, f) for t, f in tendons])
        axes = np.eye(3)[list(instant.free_rotations)]
        with warnings.catch_warnings():
            if tendons:   # a tendon's component along a held translation goes to the support (support_force_N)
                warnings.simplefilter("ignore", HeldLoadWarning)
            eq = solve_equilibrium(ef, total, moment_Nmm=moment, free_translations=instant.free,
                                   rotation_axes=axes if len(axes) else None, about_mm=about, extra_load=pull,
                                   about_moves=True)
        state, pose = eq.state, eq.pose_a
        lig_force, _ = pull(pose)
        # what the held translations' supports exert at the reference point: the rest of the balance
        support = -(total + eq.force_on_a_N + lig_force)
        support[np.asarray(instant.free, bool)] = 0.0
        info = {"residual_N": float(eq.residual_N), "residual_Nmm": float(eq.residual_Nmm),
                "support_force_N": support.tolist()}
        if tendons:
            info["tendon_turn_deg"] = {t.name: t.turn_deg(pose) for t, _ in tendons}
    else:
        pose = np.eye(4)
        pose[:3, 3] = [0.0 if v is None else load_scale * float(v) for v in instant.displacement_mm]
        state, info = ef.evaluate(pose), {}
    tensions = {}
    for lg in joint.ligaments:
        a = np.asarray(lg.point_a_mm, float)
        b = np.asarray(lg.point_b_mm, float)
        if lg.bone_a == joint.loaded:
            a = pose[:3, :3] @ a + pose[:3, 3]
        elif lg.bone_b == joint.loaded:
            b = pose[:3, :3] @ b + pose[:3, 3]
        tensions[lg.name] = float(lg.tension_N(np.linalg.norm(b - a)))
    b_side = state.side("b")
    ligament_force, _ = _PoseLoad(joint.ligaments, joint.loaded, about)(pose)
    # the pose's translation is of the frame's origin: the reference point's own is what the FE reports
    moved = pose[:3, :3] @ about + pose[:3, 3] - about
    return {"translation_mm": moved, "rotation_rad": Rotation.from_matrix(pose[:3, :3]).as_rotvec(), "pose": pose,
            "contact_force_on_loaded_bone_N": (-np.asarray(b_side.force_N, float)).tolist(),
            "ligament_force_on_loaded_bone_N": np.asarray(ligament_force, float).tolist(),
            **comparison_metrics(state), "ligament_tension_N": tensions, "state": state, **info}


def joint_model(joint: Joint, instant: LoadInstant, *, approach_mm=None, volume_output: bool = True,
                element_layers: int | None = None, full_load_ef: dict | None = None) -> tuple:
    """The CalculiX model of ``joint`` at ``instant`` and its mesh facts (module docstring).

    ``approach_mm`` (3,): the loaded bone's translation before a force is applied (default: the EF's at
    ``joint.approach_fraction`` of the load). ``full_load_ef``: :func:`joint_ef` at the full load if the caller
    has it (used, not solved again, when the fraction is 1 or its EF has no equilibrium).
    ``element_layers`` overrides ``joint.element_layers``.
    The facts (JSON-ready but ``_cartilage_nodes``: per layer, its part's node indices in the cartilage off the
    bone interface, for the cartilage's von Mises stress) hold wedges, nodes, thickness percentiles and the
    SPEC §5.2 quality report per layer, and the approach.
    """
    from articular.fe.solid3d.deck import (ContactPair, LoadPoint, LoadStep, SolidModel, Spring,
                                           layer_penalty_MPa_per_mm)
    from articular.fe.solid3d.quality import quality_report
    from articular.fe.solid3d.start_pose import force_start

    n_layers = int(element_layers or joint.element_layers)
    parts, meshes, cartilage_nodes = [], {}, {}
    for b in joint.bones:
        p, m, c = _bone_part(b, n_layers)
        parts.append(p)
        meshes.update(m)
        cartilage_nodes.update(c)
    contacts = []
    for c in joint.contacts:
        bs, ls = joint.layer(c.slave)
        bm, lm = joint.layer(c.master)
        edge = float(np.sqrt(2.0 * np.mean(ls.surface.areas)))
        contacts.append(ContactPair((bs.name, ls.name), (bm.name, lm.name),
                                    penalty_MPa_per_mm=layer_penalty_MPa_per_mm(ls.law, edge), friction=float(c.friction)))
    springs = tuple(Spring(lg.name, lg.bone_a, np.asarray(lg.point_a_mm, float), lg.bone_b,
                           np.asarray(lg.point_b_mm, float), *lg.table()) for lg in joint.ligaments)
    tendon_loads = joint.tendon_loads(instant) if instant.force_N is not None else []
    # numbered, not named: a tendon's name is free text (it never names a CalculiX set)
    points = tuple(LoadPoint(f"TENDON_{k}", joint.loaded, np.asarray(t.insertion_mm, float))
                   for k, (t, _) in enumerate(tendon_loads))
    held = {b.name: (0.0, 0.0, 0.0) for b in joint.bones if b.name != joint.loaded}
    info: dict = {}
    start_pose: dict = {}
    turns = any(instant.free_rotations)
    # with a free rotation every rotation is given per step: the held bones' and the loaded bone's held ones at 0
    held_rot = {b.name: (0.0, 0.0, 0.0) for b in joint.bones if b.name != joint.loaded} if turns else {}
    if instant.force_N is not None:
        r = np.zeros(3)
        if approach_mm is None:
            def full():
                return full_load_ef if full_load_ef is not None else joint_ef(joint, instant)

            if joint.approach_fraction == 1.0:
                ef = full()
            else:
                try:
                    ef = joint_ef(joint, instant, load_scale=joint.approach_fraction)
                except ArticularError:
                    # a fraction of the load may not balance what the ligaments pull as built: start from the full
                    # load's EF pose instead (the EF is stiffer than the FE: it still stops short of the FE's pose)
                    ef = full()
                    info["approach_from"] = "the EF's pose at the full load (the fraction's EF had no equilibrium)"
            approach_mm, r = ef["translation_mm"], ef["rotation_rad"]
        a = np.asarray(approach_mm, float)
        rot = {}
        if turns:
            rot = {"approach": {joint.loaded: tuple(float(v) for v in r), **held_rot},
                   "load": {joint.loaded: tuple(None if f else 0.0 for f in instant.free_rotations), **held_rot}}
        moment = ({joint.loaded: tuple(float(m) if f else None for f, m in zip(instant.free_rotations,
                                                                              instant.moment_Nmm))} if turns else {})
        load = (LoadStep("load", displacement_mm={joint.loaded: tuple(None if f else float(v)
                                                                   for f, v in zip(instant.free, a)), **held},
                          force_N={joint.loaded: tuple(float(v) if f else None
                                                       for f, v in zip(instant.free, instant.force_N))},
                          rotation_rad=rot.get("load", {}), moment_Nmm=moment,
                          point_force_N={f"TENDON_{k}": tuple(float(v) for v in f)
                                         for k, (_, f) in enumerate(tendon_loads)},
                          nlgeom=joint.nlgeom, increments=(1.0 / max(1, joint.load_increments), 1e-4)),)
        # translated only: a free rotation is solved from the bone's orientation as built. In linear geometry a
        # deck turned by the EF's rotation is another linearisation: the flat plates' tendon test turned
        # −0.0294 rad from a start of −0.0301 rad and −0.0277 from −0.0012; translated only, −0.02764 to
        # −0.02768 from any start (the approach step: −0.02765 to −0.02788)
        steps, start_pose = force_start(
            joint.start, part=joint.loaded, translation_mm=a, load_steps=load, where=f"joint {joint.name!r}",
            approach_step=LoadStep("approach", displacement_mm={joint.loaded: tuple(a), **held}, nlgeom=joint.nlgeom,
                                   rotation_rad=rot.get("approach", {})))
        info["start"] = joint.start
        info["approach_mm"] = a.tolist()
        if turns:
            info["approach_rotation_rad"] = [float(v) for v in r]
    else:
        if turns:
            raise InputError(f"instant {instant.name!r}: free rotations go with a force instant (force_N, moment_Nmm)")
        d = tuple(None if v is None else float(v) for v in instant.displacement_mm)
        steps = (LoadStep("displacement", displacement_mm={joint.loaded: d, **held}, nlgeom=joint.nlgeom,
                          increments=(1.0 / max(1, joint.load_increments), 1e-4)),)
    model = SolidModel(tuple(parts), tuple(contacts), (), steps, title=f"{joint.name}: {instant.name}",
                       volume_output=volume_output, springs=springs, free_rotation=turns, load_points=points,
                       start_pose=start_pose)
    info.update({"element_layers": {lay.name: lay.element_layers or n_layers for b in joint.bones for lay in b.layers},
                 "wedges": {n: len(m.elements) for n, m in meshes.items()},
                 "nodes": int(sum(len(p.nodes_mm) for p in parts)),
                 "thinned_vertices": {n: m.thinned for n, m in meshes.items()},
                 # thinner than extrude_layer's 0.2 mm minimum (a tapering rim): raised to it
                 "clipped_vertices": {n: m.clipped for n, m in meshes.items()},
                 "dropped_faces": {n: m.dropped_faces for n, m in meshes.items()},
                 "thickness_percentiles_mm": {n: {f"p{q}": float(np.percentile(m.thickness_mm, q)) for q in (5, 50, 95)}
                                              for n, m in meshes.items()},
                 "edge_mm": {lay.name: float(lay.surface.mean_edge_mm) for b in joint.bones for lay in b.layers},
                 "quality": {n: quality_report(m.nodes_mm, m.elements, "C3D15") for n, m in meshes.items()},
                 "_cartilage_nodes": cartilage_nodes})
    return model, info
