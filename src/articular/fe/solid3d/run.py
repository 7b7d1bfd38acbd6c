"""Run CalculiX on a :class:`~articular.fe.solid3d.deck.SolidModel` and read what a user reads out.

:func:`run_solid` writes the deck into a private folder (or the one given), runs ``ccx`` with
a timeout and a thread count from the machine, and returns a :class:`SolidResult`:

* per rigid part and step, the force on its reference node (CalculiX's RF: the reaction along
  a prescribed direction, the load along a loaded one; N) and its displacement (mm) — the
  contact force is taken from these, never from CPRESS;
* per contact slave surface and step (:class:`SurfaceResult`): nodal contact pressure
  recovered from the nodal stresses as p = −n·σ·n (n the undeformed outward normal), the
  nodes CalculiX reports penetrating (COPEN < 0), contact area (the faces all of whose corners
  are in contact; :attr:`SurfaceResult.contact_area_rules_mm2` has two other rules), peak
  pressure and where, and the pressure's integral
  (to compare with the reference node's force);
* with ``SolidModel.volume_output``, per deformable part and step (:class:`VolumeResult`): the
  nodal displacement and stress, the von Mises stress, its peak and where, and a VTU for
  ParaView;
* a run that does not finish — a CalculiX error, the timeout, a crash — is returned, not
  raised: ``converged`` False, the steps that did finish, ``message`` with the step reached and
  the CalculiX error line, and a hint.

Displacements, rotations, spring lengths and coordinates are measured from the model as built, also for parts
CalculiX was given at a start pose (``SolidModel.start_pose``); a placed part's pressure uses the normals of its
deck geometry, in whose axes its stresses are.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from articular.errors import InputError
from articular.fe.calculix import ccx_executable, read_frd, run_ccx_job, von_mises
from articular.fe.solid3d.deck import DeckNumbering, SolidModel, write_deck
from articular.fe.solid3d.start_pose import node_offsets_mm, placed_model, rotation_composed

__all__ = ["SurfaceResult", "VolumeResult", "SolidResult", "run_solid", "ccx_threads", "failure_hint"]

_JOB = "solid"
_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?"
_HEAD = re.compile(r"^\s*(forces|displacements) \(\w+,\w+,\w+\) for set (\S+) and time\s+(" + _FLOAT + ")")


def ccx_threads() -> int:
    """Threads for ``ccx``: the CPUs this process may use, at most 8 (SPOOLES scales little beyond)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    return max(1, min(8, n))


@dataclass(frozen=True)
class SurfaceResult:
    """A deformable contact surface at one step (mm, MPa, N).

    ``nodes`` are the 0-based node indices within the part; ``faces`` index into ``nodes``.
    """

    part: str
    face_set: str
    nodes: np.ndarray
    coordinates_mm: np.ndarray
    faces: np.ndarray
    face_area_mm2: np.ndarray
    normal: np.ndarray
    displacement_mm: np.ndarray
    pressure_MPa: np.ndarray
    in_contact: np.ndarray

    @property
    def contact_area_mm2(self) -> float:
        """Area of the faces all of whose corners are in contact (mm²).

        COPEN reaches about one element beyond the true contact edge; dropping the faces on
        the edge cancels most of that. Measured against references (docs/fe3d.md): Hertz at
        a/8 +3.5 %; the bonded layer against the axisymmetric solver +8.9 % at a/8 and +5.1 %
        at a/12, where the corner-fraction rule gave +20 %, +28 % and +18.5 %.
        """
        return self.contact_area_rules_mm2["all_corners"]

    @property
    def contact_area_rules_mm2(self) -> dict[str, float]:
        """Contact area by three face rules (mm²): ``all_corners`` (the one reported),
        ``corner_fraction`` (each face weighted by the fraction of its corners in contact) and
        ``any_corner``; their spread is the area's discretisation uncertainty."""
        c = self.in_contact[self.faces]
        a = self.face_area_mm2
        return {"all_corners": float(a[c.all(axis=1)].sum()), "corner_fraction": float(np.sum(c.mean(axis=1) * a)),
                "any_corner": float(a[c.any(axis=1)].sum())}

    @property
    def face_pressure_MPa(self) -> np.ndarray:
        """Mean of the corners' pressure, zero on a face none of whose corners is in contact."""
        p = np.where(self.in_contact, np.clip(self.pressure_MPa, 0.0, None), 0.0)
        return p[self.faces].mean(axis=1)

    @property
    def pressure_force_N(self) -> float:
        """∫ p dA over the surface (the normal force the pressure carries; compare with the reference node's)."""
        return float(np.sum(self.face_pressure_MPa * self.face_area_mm2))

    @property
    def pressure_resultant_N(self) -> np.ndarray:
        """(3,) ∫ p n dA (N, n the outward unit face normal): the contact force this surface exerts on the opposing
        body — at equilibrium minus the load pushing that body in. On a curved contact its magnitude is below
        :attr:`pressure_force_N`, the scalar integral."""
        return self.face_pressure_MPa @ _face_vector_areas(self.coordinates_mm, self.faces)

    @property
    def peak_pressure_MPa(self) -> float:
        p = np.where(self.in_contact, self.pressure_MPa, 0.0)
        return float(p.max()) if len(p) else 0.0

    @property
    def peak_location_mm(self) -> np.ndarray:
        p = np.where(self.in_contact, self.pressure_MPa, -np.inf)
        return self.coordinates_mm[int(np.argmax(p))]

    @property
    def peak_pressure_2mm2_MPa(self) -> float:
        """The largest face pressure averaged over a 2 mm² disc (as EF's: a pressure sensor's
        element; :func:`articular.contact.metrics.neighbourhood_peak`)."""
        from articular.contact.metrics import PEAK_DISC_MM2, neighbourhood_peak

        centroids = self.coordinates_mm[self.faces].mean(axis=1)
        return float(neighbourhood_peak(centroids, self.face_area_mm2, self.face_pressure_MPa, PEAK_DISC_MM2)[0])

    @property
    def mean_pressure_MPa(self) -> float:
        area = self.contact_area_mm2
        return self.pressure_force_N / area if area > 0 else 0.0

    def restricted(self, face_mask: np.ndarray) -> "SurfaceResult":
        """The same result on the faces in ``face_mask`` ((m,) bool) only: a region of the surface (its metrics are
        the region's; the 2 mm² peak averages only faces inside it)."""
        keep = np.asarray(face_mask, bool)
        if keep.shape != (len(self.faces),):
            raise InputError(f"{self.part}.{self.face_set}: a face mask needs {len(self.faces)} entries, got {keep.shape}")
        faces = self.faces[keep]
        used, inverse = np.unique(faces, return_inverse=True)
        return SurfaceResult(self.part, self.face_set, self.nodes[used], self.coordinates_mm[used],
                             inverse.reshape(faces.shape), self.face_area_mm2[keep], self.normal[used],
                             self.displacement_mm[used], self.pressure_MPa[used], self.in_contact[used])

    def metrics(self) -> dict:
        """What FE is compared with EF by (mm², MPa, mm, N; JSON-ready): contact area and its three rules, peak,
        2 mm² peak and mean pressure, the peak's location, the pressure's resultant."""
        return {"contact_area_mm2": self.contact_area_mm2, "contact_area_rules_mm2": self.contact_area_rules_mm2,
                "peak_pressure_MPa": self.peak_pressure_MPa, "peak_pressure_2mm2_MPa": self.peak_pressure_2mm2_MPa,
                "mean_pressure_MPa": self.mean_pressure_MPa, "peak_location_mm": self.peak_location_mm.tolist(),
                "pressure_resultant_N": self.pressure_resultant_N.tolist()}

    def save_npz(self, path: str | os.PathLike) -> Path:
        """The surface and its per-face pressure (``coordinates_mm``, ``faces``, ``face_pressure_MPa``)."""
        np.savez_compressed(path, coordinates_mm=self.coordinates_mm, faces=self.faces,
                            face_pressure_MPa=self.face_pressure_MPa)
        return Path(path)


@dataclass(frozen=True)
class VolumeResult:
    """A deformable part at one step (mm, MPa): every node's displacement and stress.

    ``stress_MPa`` is (n, 6) in CalculiX's order σxx, σyy, σzz, σxy, σyz, σzx (nodal values
    extrapolated from the integration points and averaged over the elements around a node).
    """

    part: str
    coordinates_mm: np.ndarray
    elements: np.ndarray
    element_type: str
    displacement_mm: np.ndarray
    stress_MPa: np.ndarray

    @property
    def von_mises_MPa(self) -> np.ndarray:
        return von_mises(self.stress_MPa)

    @property
    def peak_von_mises_MPa(self) -> float:
        return float(np.nanmax(self.von_mises_MPa)) if len(self.stress_MPa) else 0.0

    @property
    def peak_von_mises_location_mm(self) -> np.ndarray:
        return self.coordinates_mm[int(np.nanargmax(self.von_mises_MPa))]

    def write_vtu(self, path: str | os.PathLike) -> Path:
        """The part (undeformed coordinates) with point data ``displacement_mm``, ``stress_MPa`` (6 components,
        CalculiX's order) and ``von_mises_MPa``, for ParaView."""
        from articular.io.volumes import write_vtu

        return write_vtu(path, self.coordinates_mm, self.elements, self.element_type,
                         {"displacement_mm": self.displacement_mm, "stress_MPa": self.stress_MPa,
                          "von_mises_MPa": self.von_mises_MPa})


@dataclass
class SolidResult:
    """What :func:`run_solid` read back (see the module docstring)."""

    converged: bool
    steps_completed: int
    message: str
    reference_force_N: dict[str, np.ndarray]
    reference_displacement_mm: dict[str, np.ndarray]
    surfaces: list[dict[tuple[str, str], SurfaceResult]]
    wall_s: float
    threads: int
    workdir: str | None = None
    extra: dict = field(default_factory=dict)
    volumes: list[dict[str, VolumeResult]] = field(default_factory=list)
    #: with ``SolidModel.free_rotation``, per part with a reference node and completed step: its rotation node's
    #: rotation (rad, about x, y, z) and moment (N·mm: the reaction where held, the load where applied)
    reference_rotation_rad: dict[str, np.ndarray] = field(default_factory=dict)
    reference_moment_Nmm: dict[str, np.ndarray] = field(default_factory=dict)
    #: per spring, its length at the end of each completed step (mm) and the table's force there (N)
    spring_length_mm: dict[str, np.ndarray] = field(default_factory=dict)
    spring_force_N: dict[str, np.ndarray] = field(default_factory=dict)

    def surface(self, part: str, face_set: str, step: int = -1) -> SurfaceResult:
        return self.surfaces[step][(part, face_set)]

    def volume(self, part: str, step: int = -1) -> VolumeResult:
        """Needs ``SolidModel.volume_output``."""
        if not self.volumes:
            raise InputError("no volume results: build the model with SolidModel(volume_output=True)")
        return self.volumes[step][part]


def _read_dat_nodes(path: Path) -> dict[str, dict[float, dict[int, np.ndarray]]]:
    """``{"forces"|"displacements": {total time: {node: (3,)}}}`` from ``*NODE PRINT`` blocks."""
    out: dict[str, dict[float, dict[int, np.ndarray]]] = {"forces": {}, "displacements": {}}
    if not path.exists():
        return out
    cur = None
    for line in path.read_text(errors="replace").splitlines():
        m = _HEAD.match(line)
        if m:
            cur = out[m.group(1)].setdefault(float(m.group(3).replace("D", "E")), {})
            continue
        parts = line.split()
        if cur is None or not parts:          # blank lines separate a header from its rows
            continue
        try:
            if len(parts) != 4:
                raise ValueError
            cur[int(parts[0])] = np.array([float(v.replace("D", "E")) for v in parts[1:]])
        except ValueError:                    # any other line ends the block
            cur = None
    return out


def _step_ends(times, n_steps: int) -> dict[int, float]:
    """Step (1-based) → its end in total time, for the steps whose end was reported.

    Every step has period 1, so step k ends at total time k; an increment inside an unfinished
    step never lands on an integer total time.
    """
    return {int(round(t)): t for t in times if abs(t - round(t)) < 1e-6 and 1 <= round(t) <= n_steps}


def _face_vector_areas(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) each face's area times its outward unit normal (faces: corner indices into x, outward order)."""
    if faces.shape[1] == 3:
        return 0.5 * np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]])
    # a quadrilateral's vector area: half the cross product of its diagonals
    return 0.5 * np.cross(x[faces[:, 2]] - x[faces[:, 0]], x[faces[:, 3]] - x[faces[:, 1]])


def _normals(x: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face areas and area-weighted nodal unit normals (faces: corner indices into x, outward order)."""
    n_f = _face_vector_areas(x, faces)
    area = np.linalg.norm(n_f, axis=1)
    n_v = np.zeros_like(x)
    for c in range(faces.shape[1]):
        np.add.at(n_v, faces[:, c], n_f)
    n_v /= np.maximum(np.linalg.norm(n_v, axis=1), 1e-300)[:, None]
    return area, n_v


def run_solid(model: SolidModel, *, workdir: str | os.PathLike | None = None, timeout_s: float = 1800,
              threads: int | None = None, keep_files: bool = False) -> SolidResult:
    """Solve ``model`` with CalculiX (layout and outputs: module docstrings).

    Parameters
    ----------
    model : SolidModel
    workdir : path, optional
        Where the deck and CalculiX's files go (created; kept). Default: a private temporary
        folder, deleted afterwards unless ``keep_files``.
    timeout_s : float
        Wall-clock limit for ``ccx``; reaching it gives a partial result.
    threads : int, optional
        ``ccx`` threads (default :func:`ccx_threads`).

    Raises
    ------
    InputError
        ``ccx`` is not installed, or the model is malformed (:func:`~articular.fe.solid3d.deck.write_deck`).
    """
    exe = ccx_executable()
    n_thr = int(threads) if threads else ccx_threads()
    own = workdir is None
    wd = Path(tempfile.mkdtemp(prefix="articular_ccx3d_")) if own else Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        numbering = write_deck(model, wd / f"{_JOB}.inp")
        stdout, stderr, _, timed_out, wall = run_ccx_job(exe, _JOB, wd, threads=n_thr, timeout_s=timeout_s)
        stdout = stdout + ("\n" + stderr if stderr else "")
        (wd / f"{_JOB}.log").write_text(stdout)
        result = _read_results(model, numbering, wd, stdout, timed_out, timeout_s, wall, n_thr)
        result.workdir = None if own and not keep_files else str(wd)
        return result
    finally:
        if own and not keep_files:
            shutil.rmtree(wd, ignore_errors=True)


def failure_hint(*, timed_out: bool, placed: bool) -> str:
    """What to try when a run stops short: ``timed_out`` by the wall-clock limit, else CalculiX's own failure;
    ``placed`` when the model had a start pose (``SolidModel.start_pose``)."""
    if timed_out:
        return "raise timeout_s or coarsen the mesh"
    if placed:
        return ("smaller first increments (LoadStep.increments), a softer penalty, or an approach step instead of "
                "the start pose (start = \"approach_step\"): the placed overlap may be too deep for its layer")
    return ("smaller first increments (LoadStep.increments), a softer penalty, or a small prescribed approach step "
            "before a force-controlled one")


def _nodal_fields(by_name: dict, n_steps: int, step: int, global_ids: np.ndarray):
    """``at(block, ncomp) -> (len(global_ids), ncomp)``: a .frd block's values at the end of ``step`` (NaN where a
    node has none)."""
    def at(block: str, ncomp: int) -> np.ndarray:
        times = _step_ends(by_name.get(block, {}), n_steps)
        vals = by_name.get(block, {}).get(times.get(step, np.nan), {})
        return np.array([vals.get(int(g), np.full(ncomp, np.nan))[:ncomp] for g in global_ids]).reshape(-1, ncomp)

    return at


def _read_results(model: SolidModel, numbering: DeckNumbering, wd: Path, stdout: str, timed_out: bool,
                  timeout_s: float, wall: float, threads: int) -> SolidResult:
    n_steps = len(model.steps)
    placed = placed_model(model)    # the deck's geometry; results below are measured from the model as built
    dat = _read_dat_nodes(wd / f"{_JOB}.dat")
    f_steps = _step_ends(dat["forces"], n_steps)
    u_steps = _step_ends(dat["displacements"], n_steps)
    finished = "Job finished" in stdout and not timed_out
    done = 0
    while done + 1 in f_steps and done + 1 in u_steps:
        done += 1
    ref_force, ref_disp = {}, {}
    for name, node in numbering.reference_node.items():
        forces, disps = [], []
        for k in range(1, done + 1):
            # RF of the reference node: the reaction along a prescribed direction, and the same
            # internal force (equal to the load at equilibrium) along a loaded one
            forces.append(dat["forces"][f_steps[k]].get(node, np.full(3, np.nan)))
            disps.append(dat["displacements"][u_steps[k]].get(node, np.full(3, np.nan)))
        ref_force[name] = np.array(forces).reshape(-1, 3)
        pose = model.start_pose.get(name)
        ref_disp[name] = np.array(disps).reshape(-1, 3) + (0.0 if pose is None else np.asarray(pose.translation_mm, float))
    rotations, moments = {}, {}
    if model.free_rotation:
        for name, node in numbering.rotation_node.items():
            rotations[name] = rotation_composed(model.start_pose.get(name),
                                                np.array([dat["displacements"][u_steps[k]].get(node, np.full(3, np.nan))
                                                          for k in range(1, done + 1)]).reshape(-1, 3))
            moments[name] = np.array([dat["forces"][f_steps[k]].get(node, np.full(3, np.nan))
                                      for k in range(1, done + 1)]).reshape(-1, 3)
    lengths, tensions = {}, {}
    for sp in placed.springs:     # ends where the deck put them, tables shifted with them (start_pose)
        a, b = numbering.spring_nodes[sp.name]
        L = []
        for k in range(1, done + 1):
            u = dat["displacements"][u_steps[k]]
            xa = np.asarray(sp.point_a_mm, float) + u.get(a, np.full(3, np.nan))
            xb = np.asarray(sp.point_b_mm, float) + u.get(b, np.full(3, np.nan))
            L.append(float(np.linalg.norm(xb - xa)))
        lengths[sp.name] = np.array(L)
        tensions[sp.name] = sp.force_at(lengths[sp.name])
    # CalculiX can finish a step with NaN (a spring driven past its table has no stiffness): not a result
    bad = [k for k in range(1, done + 1) if not all(np.all(np.isfinite(ref_disp[n][k - 1])) for n in ref_disp)
           or not all(np.isfinite(lengths[s][k - 1]) for s in lengths)]
    nan_step = bad[0] if bad else None
    if nan_step is not None:
        done = nan_step - 1
        ref_force = {n: v[:done] for n, v in ref_force.items()}
        ref_disp = {n: v[:done] for n, v in ref_disp.items()}
        lengths = {n: v[:done] for n, v in lengths.items()}
        rotations = {n: v[:done] for n, v in rotations.items()}
        moments = {n: v[:done] for n, v in moments.items()}
        tensions = {n: v[:done] for n, v in tensions.items()}

    surfaces: list[dict] = []
    frd = read_frd(wd / f"{_JOB}.frd") if done else []
    by_name: dict[str, dict[float, dict[int, np.ndarray]]] = {}
    for t, name, values in frd:
        by_name.setdefault(name, {})[t] = values
    # slave surfaces only: CalculiX reports contact status (COPEN) on the slave side
    pairs = sorted({c.slave for c in model.contacts})
    volumes: list[dict[str, VolumeResult]] = []
    for k in range(1, done + 1):
        step_surfaces = {}
        for part, fs in pairs:
            p = model.part(part)
            corners = p.face_corners(fs)
            nodes, inv = np.unique(corners, return_inverse=True)
            faces = inv.reshape(corners.shape)
            x = np.asarray(p.nodes_mm, float)[nodes]
            area, normal = _normals(x, faces)
            moved = node_offsets_mm(model, placed, part)[nodes]
            if np.any(moved):     # a placed part: its stresses are in the axes of its deck geometry
                _, deck_normal = _normals(x + moved, faces)
            else:
                deck_normal = normal
            gid = nodes + numbering.node_offset[part] + 1
            at = _nodal_fields(by_name, n_steps, k, gid)
            s = at("STRESS", 6)   # sxx syy szz sxy syz szx (CalculiX .frd order)
            sig = np.empty((len(gid), 3, 3))
            sig[:, 0, 0], sig[:, 1, 1], sig[:, 2, 2] = s[:, 0], s[:, 1], s[:, 2]
            sig[:, 0, 1] = sig[:, 1, 0] = s[:, 3]
            sig[:, 1, 2] = sig[:, 2, 1] = s[:, 4]
            sig[:, 2, 0] = sig[:, 0, 2] = s[:, 5]
            pressure = -np.einsum("ni,nij,nj->n", deck_normal, sig, deck_normal)
            contact = at("CONTACT", 1)[:, 0]
            in_contact = np.nan_to_num(contact, nan=0.0) < 0.0
            step_surfaces[(part, fs)] = SurfaceResult(part, fs, nodes, x, faces, area, normal, at("DISP", 3) + moved,
                                                      pressure, in_contact)
        surfaces.append(step_surfaces)
        if model.volume_output:
            step_volumes = {}
            for p in model.parts:
                if p.rigid:
                    continue
                at = _nodal_fields(by_name, n_steps, k, np.arange(len(p.nodes_mm)) + numbering.node_offset[p.name] + 1)
                step_volumes[p.name] = VolumeResult(p.name, np.asarray(p.nodes_mm, float), np.asarray(p.elements),
                                                    p.element_type, at("DISP", 3) + node_offsets_mm(model, placed, p.name),
                                                    at("STRESS", 6))
            volumes.append(step_volumes)

    errors = list(dict.fromkeys(line.strip() for line in stdout.splitlines() if "*ERROR" in line))
    converged = finished and done == n_steps
    if converged:
        message = f"CalculiX finished all {n_steps} step(s) in {wall:.1f} s ({threads} thread(s))"
    else:
        why = (f"the {timeout_s:g} s timeout" if timed_out else
               f"step {nan_step} ended with NaN displacements: a spring beyond its force table, or a body no contact "
               "or spring holds" if nan_step is not None else (errors[0] if errors else
               "CalculiX stopped without an error line (see solid.log)"))
        message = (f"CalculiX completed {done} of {n_steps} step(s) ({why}); the results hold those steps. Hint: "
                   + failure_hint(timed_out=timed_out, placed=bool(model.start_pose)))
    return SolidResult(converged, done, message, ref_force, ref_disp, surfaces[:done], wall, threads,
                       extra={"ccx_errors": errors, "stdout_tail": stdout[-2000:]}, volumes=volumes[:done],
                       spring_length_mm=lengths, spring_force_N=tensions, reference_rotation_rad=rotations,
                       reference_moment_Nmm=moments)
