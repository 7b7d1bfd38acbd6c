"""CalculiX reference engine: the identical discrete indentation problem, solved by ``ccx``.

:func:`write_calculix_deck` turns an :class:`~articular.fe.problem.IndentationProblem` into a
CalculiX ``.inp`` deck — the same nodes, elements, materials, contact penalty and
displacement steps as the own solver (:mod:`articular.fe.solver`) — and :func:`run_calculix`
runs ``ccx`` on it and reads the curve back as an :class:`~articular.fe.problem.IndentationCurve`.

Deck layout
-----------
* ``*NODE`` with ``x = r``, ``y = z`` (CalculiX's axisymmetric convention: y is the axis),
  numbered ``mesh index + 1``; ``*ELEMENT, TYPE=CAX8R`` per region, ``ELSET`` = region name
  in upper case; ``*NSET`` ``AXIS``, ``PLANE_BASE``, ``DRIVER``; ``*SURFACE, TYPE=ELEMENT``
  ``SPHERE_CONTACT`` (slave) and ``PLANE_CONTACT`` (master), mesh face ``j`` → ``S{j+1}``.
* ``*MATERIAL, NAME=M_<REGION>`` with the lines of ``material.calculix_material()`` and one
  ``*SOLID SECTION`` per region.
* ``*SURFACE INTERACTION`` / ``*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR`` with slope
  ``problem.penalty_MPa_per_mm`` (p = K·overclosure, 0 in separation), ``*FRICTION`` only
  when ``problem.friction > 0`` (stick slope = ``TANGENTIAL_PENALTY_RATIO`` × the normal
  penalty, as the own solver; compared below), and
  ``*CONTACT PAIR, TYPE=SURFACE TO SURFACE`` (slave first).
* ``*BOUNDARY`` ``AXIS`` 1, ``PLANE_BASE`` 1–2, ``DRIVER`` 1, then **one** ``*STEP, NLGEOM``
  **per depth step**: step k sets ``DRIVER`` dof 2 to ``−depth·k/steps`` (ramped from the
  previous value over step time 1, cut-backs allowed inside the step). Output requests carry
  ``FREQUENCY=1000``, which CalculiX honours by writing only the last increment of every
  step, so total time k ↔ step k: ``*NODE PRINT, NSET=DRIVER, TOTALS=ONLY`` RF and
  ``*EL PRINT`` S of the cartilage sets (.dat), ``*NODE FILE`` U and ``*CONTACT FILE``
  CDIS, CSTR (.frd).

Findings
--------
What was measured against CalculiX 2.20 (its 360° force, axis nodes, how far each contact
formulation and element reaches on the SPEC and coarse meshes, friction, and every variant
tried) is in ``docs/calculix_findings.md``.

Defaults of :class:`CalculixSettings` are the formulation that matches the own solver's
discretisation (CAX8R, face-to-face contact, axis offset, one step per depth step). To get
a whole 1.0 mm reference curve use ``element="CAX8"`` (the own solver's full integration)
for Yeoh, and ``CalculixSettings(contact_type="NODE TO SURFACE")`` (CAX8 or CAX8R) for
neo-Hookean. In an indentation TOML these are ``[solver] integration = "full"`` and
``calculix_contact = "node_to_surface"`` (:mod:`articular.fe.spec`).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError
from articular.fe.contact import TANGENTIAL_PENALTY_RATIO
from articular.fe.problem import IndentationCurve, IndentationProblem

__all__ = [
    "CalculixSettings",
    "SECTOR_FACTOR",
    "read_dat",
    "read_expansion",
    "read_frd",
    "run_calculix",
    "write_calculix_deck",
]

#: CalculiX reports nodal forces of an axisymmetric model for a 2° sector: × 180 → 360°.
SECTOR_FACTOR = 180.0

_LINEAR_ELEMENTS = ("CAX4", "CAX4R")
_ELEMENTS = ("CAX8R", "CAX8") + _LINEAR_ELEMENTS
_CONTACT_TYPES = ("SURFACE TO SURFACE", "NODE TO SURFACE")
_CARTILAGE_REGIONS = ("sphere_cartilage", "plane_cartilage")
_JOB = "indentation"


@dataclass(frozen=True)
class CalculixSettings:
    """Solver settings of the CalculiX deck (see the module docstring for what they do).

    Attributes
    ----------
    contact_type : str
        ``"SURFACE TO SURFACE"`` (default: CalculiX face-to-face penalty, integration points
        on the slave faces like the own solver's Gauss-point-to-segment contact) or
        ``"NODE TO SURFACE"`` (slave nodes; contact radius but no peak pressure; the one
        that takes the neo-Hookean SPEC case to 1.0 mm, 0.2–0.8 % below the own solver at
        1.0 mm and up to ≈ 2–3 % in the first, low-force steps).
    axis_offset_mm : float
        Radius at which nodes on the axis are written (they keep u_r = 0); 0 puts them on
        the axis, which breaks CalculiX contact next to the axis.
    adjust_mm : float or None
        ``ADJUST=`` of the contact pair; None (default): no adjustment, as the own solver.
    stepping : str
        ``"steps"`` (default): one ``*STEP`` per depth step; ``"single"``: one step with
        ``*TIME POINTS`` output (suffers a CalculiX bug after cut-backs).
    initial_increment, min_increment : float
        First and smallest increment as a fraction of a depth step.
    max_increments : int
        ``INC=`` per step.
    field_controls : str or None
        Data line of ``*CONTROLS, PARAMETERS=FIELD`` (R_n, C_n, q0, qu, R_P, ε, C_ε, R_l).
    time_incrementation : str or None
        The two data lines (joined by a newline) of
        ``*CONTROLS, PARAMETERS=TIME INCREMENTATION``.
    contact_controls : str or None
        Data line of ``*CONTROLS, PARAMETERS=CONTACT`` (delcon, alea, kscalemax, itf2f).
    stresses : bool
        Print cartilage integration-point stresses (von Mises peaks per step).
    contact_file : bool
        Write contact pressure / opening and displacements to the .frd (contact radius,
        peak pressure and pressure profile per step).
    plausibility : bool
        Treat a converged step whose incremental stiffness drops below 0.9 × the previous
        one, or whose cartilage von Mises peak rises by more than 2.5 × the previous rises (and
        20 %), as spurious: the curve ends before it and ``converged`` is False.
    """

    contact_type: str = "SURFACE TO SURFACE"
    axis_offset_mm: float = 1e-5
    adjust_mm: float | None = None
    stepping: str = "steps"
    initial_increment: float = 1.0
    min_increment: float = 1e-4
    max_increments: int = 200
    field_controls: str | None = None
    time_incrementation: str | None = None
    contact_controls: str | None = None
    stresses: bool = True
    contact_file: bool = True
    plausibility: bool = True


def _g(x: float) -> str:
    return f"{float(x):.15g}"


def _id_lines(ids: np.ndarray, per_line: int = 16) -> list[str]:
    ids = np.asarray(ids, dtype=np.int64) + 1
    return [", ".join(str(int(i)) for i in ids[k : k + per_line]) for k in range(0, len(ids), per_line)]


def _has_contact(problem: IndentationProblem) -> bool:
    s = problem.mesh.surfaces
    return all(name in s and len(s[name]) > 0 for name in ("sphere_contact", "plane_contact"))


def _check(element: str, s: CalculixSettings) -> str:
    el = element.strip().upper()
    if el not in _ELEMENTS:
        raise InputError(f"element must be one of {', '.join(_ELEMENTS)}, got {element!r}")
    if s.contact_type.strip().upper() not in _CONTACT_TYPES:
        raise InputError(f"contact_type must be one of {_CONTACT_TYPES}, got {s.contact_type!r}")
    if s.stepping not in ("steps", "single"):
        raise InputError(f"stepping must be 'steps' or 'single', got {s.stepping!r}")
    if not (0 < s.min_increment <= s.initial_increment <= 1.0):
        raise InputError(
            f"need 0 < min_increment ≤ initial_increment ≤ 1, got {s.min_increment} and {s.initial_increment}"
        )
    return el


def write_calculix_deck(
    problem: IndentationProblem,
    path: str | os.PathLike,
    *,
    element: str = "CAX8R",
    settings: CalculixSettings | None = None,
) -> None:
    """Write the CalculiX input deck of ``problem`` to ``path`` (layout: module docstring).

    Parameters
    ----------
    problem : IndentationProblem
        Mesh, a material per region (``calculix_material()`` lines), depth, steps, penalty.
        A mesh without the two contact surfaces gives a deck without contact (used for the
        force-convention check on a single body).
    path : path-like
        The ``.inp`` file to write.
    element : str
        ``"CAX8R"`` (default; the own solver's 8-node quadrilateral with 2×2 integration),
        ``"CAX8"`` (3×3; the own solver's ``integration="full"``), or ``"CAX4"`` /
        ``"CAX4R"`` (corner nodes only — a different discretisation, for experiments).
    settings : CalculixSettings, optional
        Contact and incrementation settings.

    Raises
    ------
    InputError
        Unknown element or settings, or a mesh without the ``axis``/``plane_base``/``driver``
        node sets.
    """
    s = settings or CalculixSettings()
    el_type = _check(element, s)
    mesh = problem.mesh
    n_steps = int(problem.steps)
    for name in ("axis", "plane_base", "driver"):
        if name not in mesh.node_sets:
            raise InputError(f"mesh has no node set {name!r}; node sets are {sorted(mesh.node_sets)}")
    corner_only = el_type in _LINEAR_ELEMENTS
    used = np.unique(mesh.elements[:, :4] if corner_only else mesh.elements)
    contact = _has_contact(problem)

    L: list[str] = [
        "** articular indentation deck (units mm, N, MPa, s), written by articular.fe.calculix",
        "*HEADING",
        f"articular axisymmetric indentation: {mesh.n_elements} {el_type}, depth {_g(problem.depth_mm)} mm "
        f"in {n_steps} steps, penalty {_g(problem.penalty_MPa_per_mm)} MPa/mm",
    ]
    xy = np.array(mesh.nodes_mm, dtype=float)
    if s.axis_offset_mm:
        # Never more than 1e-3 of the smallest element edge: on a micro-scale mesh (a thin-layer
        # check with 4e-4 mm elements) a fixed 1e-5 mm would be a 2.5 % change of geometry.
        corners = mesh.nodes_mm[mesh.elements[:, :4]]
        edge = float(np.min(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=-1)))
        offset = min(float(s.axis_offset_mm), 1e-3 * edge)
        # Nodes exactly on the axis make the expanded contact faces degenerate (module doc).
        xy[xy[:, 0] <= 1e-9, 0] = offset
    L.append("*NODE, NSET=NALL")
    L += [f"{i + 1}, {_g(xy[i, 0])}, {_g(xy[i, 1])}, 0" for i in used]

    for name in problem.present_regions:
        L.append(f"*ELEMENT, TYPE={el_type}, ELSET={name.upper()}")
        for e in mesh.region_elements(name):
            conn = mesh.elements[e][:4] if corner_only else mesh.elements[e]
            L.append(f"{e + 1}, " + ", ".join(str(int(c) + 1) for c in conn))

    for name, ids in mesh.node_sets.items():
        ids = np.intersect1d(np.asarray(ids, dtype=np.int64), used)
        if len(ids):
            L.append(f"*NSET, NSET={name.upper()}")
            L += _id_lines(ids)

    if contact:
        for name in ("sphere_contact", "plane_contact"):
            L.append(f"*SURFACE, NAME={name.upper()}, TYPE=ELEMENT")
            L += [f"{int(e) + 1}, S{int(f) + 1}" for e, f in mesh.surfaces[name]]

    for name in problem.present_regions:
        L.append(f"*MATERIAL, NAME=M_{name.upper()}")
        L += [str(line) for line in problem.materials[name].calculix_material()]
        L.append(f"*SOLID SECTION, ELSET={name.upper()}, MATERIAL=M_{name.upper()}")

    if contact:
        L += [
            "** linear penalty: p = K * overclosure, zero in separation",
            "*SURFACE INTERACTION, NAME=SI_CONTACT",
            "*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR",
            _g(problem.penalty_MPa_per_mm),
        ]
        if problem.friction > 0:
            stick = TANGENTIAL_PENALTY_RATIO * problem.penalty_MPa_per_mm
            L += ["*FRICTION", f"{_g(problem.friction)}, {_g(stick)}"]
        pair = f"*CONTACT PAIR, INTERACTION=SI_CONTACT, TYPE={s.contact_type.strip().upper()}"
        if s.adjust_mm is not None:
            pair += f", ADJUST={_g(s.adjust_mm)}"
        L += [pair, "SPHERE_CONTACT, PLANE_CONTACT"]

    L += ["*BOUNDARY", "AXIS, 1, 1", "PLANE_BASE, 1, 2", "DRIVER, 1, 1"]

    cart = [r for r in _CARTILAGE_REGIONS if r in problem.present_regions]

    def controls() -> list[str]:
        out: list[str] = []
        if s.field_controls:
            out += ["*CONTROLS, PARAMETERS=FIELD", s.field_controls]
        if s.time_incrementation:
            out += ["*CONTROLS, PARAMETERS=TIME INCREMENTATION", *s.time_incrementation.splitlines()]
        if s.contact_controls and contact:
            out += ["*CONTROLS, PARAMETERS=CONTACT", s.contact_controls]
        return out

    def outputs(when: str) -> list[str]:
        out = [f"*NODE PRINT, NSET=DRIVER, TOTALS=ONLY{when}", "RF"]
        if s.stresses:
            for r in cart:
                out += [f"*EL PRINT, ELSET={r.upper()}{when}", "S"]
        if s.contact_file and contact:
            out += [f"*NODE FILE{when}", "U", f"*CONTACT FILE{when}", "CDIS, CSTR"]
        return out

    if s.stepping == "single":
        # One step of period n: the driver ramps linearly, so total time k is depth step k.
        L.append("*TIME POINTS, NAME=T_OUT")
        times = [_g(k) for k in range(1, n_steps + 1)]
        L += [", ".join(times[i : i + 8]) for i in range(0, n_steps, 8)]
        L += [f"*STEP, NLGEOM, INC={int(s.max_increments) * n_steps}", "*STATIC"]
        L.append(f"{_g(s.initial_increment)}, {_g(n_steps)}, {_g(s.min_increment)}, 1.0")
        L += controls()
        L += ["*BOUNDARY", f"DRIVER, 2, 2, {_g(-problem.depth_mm)}"]
        L += outputs(", TIME POINTS=T_OUT")
        L.append("*END STEP")
    else:
        for k in range(1, n_steps + 1):
            L.append(f"** depth step {k} of {n_steps}")
            L += [f"*STEP, NLGEOM, INC={int(s.max_increments)}", "*STATIC"]
            L.append(f"{_g(s.initial_increment)}, 1.0, {_g(s.min_increment)}, 1.0")
            L += controls()
            L += ["*BOUNDARY", f"DRIVER, 2, 2, {_g(-problem.depth_mm * k / n_steps)}"]
            if k == 1:
                # Requests persist over later steps; FREQUENCY=1000 → last increment only.
                L += outputs(", FREQUENCY=1000")
            L.append("*END STEP")
    Path(path).write_text("\n".join(L) + "\n")


# --------------------------------------------------------------------------- result files
_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?"
_TIME_RE = re.compile(r"and time\s+(" + _FLOAT + r")")


def read_dat(path: str | os.PathLike) -> dict[str, Any]:
    """Read the blocks of a CalculiX ``.dat`` file written by these decks.

    Returns
    -------
    dict
        ``"force"``: ``{SET: [(total time, (fx, fy, fz)), ...]}`` (``*NODE PRINT, TOTALS=ONLY``,
        2° sector for axisymmetric models); ``"stress"``: ``{SET: [(total time, (n, 6) array
        sxx syy szz sxy sxz syz), ...]}`` (``*EL PRINT`` S, integration points, Cauchy).
    """
    force: dict[str, list] = {}
    stress: dict[str, list] = {}
    p = Path(path)
    if not p.exists():
        return {"force": force, "stress": stress}
    lines = p.read_text(errors="replace").splitlines()
    i, n = 0, len(lines)
    while i < n:
        m = _TIME_RE.search(lines[i])
        if m is None:
            i += 1
            continue
        head = lines[i].strip()
        t = float(m.group(1).replace("D", "E").replace("d", "e"))
        set_m = re.search(r"for set (\S+)", head)
        name = set_m.group(1).upper() if set_m else ""
        j = i + 1
        while j < n and not lines[j].strip():
            j += 1
        rows = []
        while j < n and lines[j].strip() and _TIME_RE.search(lines[j]) is None:
            rows.append(lines[j].split())
            j += 1
        try:
            if head.startswith("total force") and rows and len(rows[0]) >= 3:
                force.setdefault(name, []).append((t, tuple(float(v) for v in rows[0][:3])))
            elif head.startswith("stresses"):
                vals = np.array([[float(v) for v in r[2:8]] for r in rows if len(r) >= 8], dtype=float)
                stress.setdefault(name, []).append((t, vals.reshape(-1, 6)))
        except ValueError:  # a block cut off by a crash
            pass
        i = j
    return {"force": force, "stress": stress}


def read_frd(path: str | os.PathLike, nodes: np.ndarray | None = None) -> list[tuple[float, str, dict[int, np.ndarray]]]:
    """Nodal result blocks of an ASCII CalculiX ``.frd`` file.

    Returns ``(total time, block name, {node number: values})`` in file order (``DISP``: ux uy
    uz; ``CONTACT``: COPEN CSLIP1 CSLIP2 CPRESS CSHEAR1 CSHEAR2). ``nodes`` (1-based) keeps
    only those nodes. For axisymmetric models the values are on the original 2-D nodes.
    """
    p = Path(path)
    if not p.exists():
        return []
    keep = None if nodes is None else {int(v) for v in np.asarray(nodes).ravel()}
    out: list[tuple[float, str, dict[int, np.ndarray]]] = []
    cur: dict[int, np.ndarray] | None = None
    block_time = math.nan
    with p.open(errors="replace") as fh:
        for line in fh:
            if line.startswith("  100C"):
                try:
                    block_time = float(line[12:24])
                except ValueError:
                    block_time = math.nan
                cur = None
            elif line.startswith(" -4"):
                cur = {}
                out.append((block_time, line.split()[1], cur))
            elif line.startswith(" -1") and cur is not None:
                node = int(line[3:13])
                if keep is not None and node not in keep:
                    continue
                body = line.rstrip("\n")
                try:
                    cur[node] = np.array([float(body[k : k + 12]) for k in range(13, len(body) - 11, 12)])
                except ValueError:
                    continue
            elif line.startswith(" -3"):
                cur = None
    return out


#: For each of the 20 nodes of CalculiX's C3D20(R) expansion of a CAX8(R) element, the local
#: index (0–7) of the 2-D node it copies: corners on both faces and in the mid plane, mid-side
#: nodes on both faces.
_EXPANSION_SOURCE = (0, 1, 2, 3, 0, 1, 2, 3, 4, 5, 6, 7, 4, 5, 6, 7, 0, 1, 2, 3)


def read_expansion(path: str | os.PathLike) -> dict[int, int]:
    """Expanded 3-D node → original 2-D node (both 1-based) from CalculiX's ``.12d`` file.

    CalculiX writes, per axisymmetric element, its 8 nodes and the 20 of the C3D20(R) element
    it is expanded into. Node-to-surface contact results (``CONTACT`` blocks of the ``.frd``)
    are on those expanded nodes. Raises :class:`InputError` if one expanded node would copy
    two different 2-D nodes (an unexpected file layout).
    """
    text = Path(path).read_text(errors="replace")
    out: dict[int, int] = {}
    for block in re.finditer(r"with nodes:\s+((?:\d+\s+){8})is expanded into a \"\S+\s*\" element with topology:\s+((?:\d+\s+){20})", text):
        two_d = [int(v) for v in block.group(1).split()]
        three_d = [int(v) for v in block.group(2).split()]
        for e, src in zip(three_d, _EXPANSION_SOURCE):
            if out.setdefault(e, two_d[src]) != two_d[src]:
                raise InputError(f"{path}: expanded node {e} copies 2-D nodes {out[e]} and {two_d[src]}")
    return out


def _contact_on_2d_nodes(frd: list, expansion: Mapping[int, int]) -> list:
    """``frd`` with each CONTACT block moved from expanded nodes to their 2-D nodes (mean of the copies)."""
    out = []
    for t, name, vals in frd:
        if name == "CONTACT":
            groups: dict[int, list[np.ndarray]] = {}
            for node, v in vals.items():
                if node in expansion:
                    groups.setdefault(expansion[node], []).append(v)
            vals = {k: np.mean(v, axis=0) for k, v in groups.items()}
        out.append((t, name, vals))
    return out


def _read_sta(path: Path) -> dict[int, dict[str, int]]:
    """Converged increments, attempts and iterations per step from the ``.sta`` file."""
    out: dict[int, dict[str, int]] = {}
    if not path.exists():
        return out
    for line in path.read_text(errors="replace").splitlines():
        parts = line.split()
        if len(parts) < 5 or not parts[0].isdigit() or not parts[1].isdigit():
            continue
        try:
            step, att, iters = int(parts[0]), parts[2], int(parts[3])
        except ValueError:
            continue
        d = out.setdefault(step, {"increments": 0, "attempts": 0, "iterations": 0})
        d["attempts"] += 1
        d["iterations"] += iters
        if not att.endswith("U"):
            d["increments"] += 1
    return out


def von_mises(s: np.ndarray) -> np.ndarray:
    """(n,) von Mises stress of (n, 6) stress components in CalculiX's .frd order (σxx, σyy, σzz, then the three
    shears: their order does not matter here)."""
    sxx, syy, szz, sxy, sxz, syz = np.asarray(s, dtype=float).T
    return np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3.0 * (sxy**2 + sxz**2 + syz**2))


def _text(x: Any) -> str:
    if x is None:
        return ""
    return x.decode(errors="replace") if isinstance(x, bytes) else str(x)


def _step_of(t: float, n_steps: int) -> int | None:
    k = int(round(t))
    return k if 1 <= k <= n_steps and abs(t - k) < 1e-6 else None


def _contact_radius(r: np.ndarray, p: np.ndarray) -> float:
    """Where the nodal pressure profile (sorted by radius) falls to zero beyond its last positive node."""
    pos = np.flatnonzero(p > 0.0)
    if len(pos) == 0:
        return 0.0
    i = int(pos[-1])
    if i + 1 >= len(r) or p[i + 1] >= 0.0:
        return float(r[i])
    return float(r[i] + (r[i + 1] - r[i]) * p[i] / (p[i] - p[i + 1]))


def _contact_results(problem: IndentationProblem, frd: list, n_ok: int):
    """Contact radius, peak pressure and (r, p) profile per converged step from the .frd.

    The peak leaves out the slave face on the axis, whose nodal pressure CalculiX
    overestimates (module doc); that value is returned separately.
    """
    mesh = problem.mesh
    faces = mesh.face_nodes("sphere_contact")
    slave = np.unique(faces.ravel())
    order = slave[np.argsort(mesh.nodes_mm[slave, 0], kind="stable")]
    r0 = mesh.nodes_mm[order, 0]
    axis_face = np.isin(order, faces[np.argmin(mesh.nodes_mm[faces[:, 0], 0])])
    away = ~axis_face | (r0 >= r0[axis_face].max() - 1e-12)  # keep the face's outer corner
    disp: dict[int, dict] = {}
    cont: dict[int, dict] = {}
    for t, name, vals in frd:
        k = _step_of(t, n_ok)
        target = disp if name == "DISP" else cont if name == "CONTACT" else None
        if k is not None and target is not None and k not in target:
            target[k] = vals
    radius, peak, axis_p = (np.full(n_ok, np.nan) for _ in range(3))
    profiles: list[np.ndarray] = []
    for k in range(1, n_ok + 1):
        if k not in disp or k not in cont:
            profiles.append(np.empty((0, 2)))
            continue
        u = np.array([disp[k].get(int(i) + 1, np.zeros(3))[0] for i in order])
        p = np.array([cont[k].get(int(i) + 1, np.zeros(6))[3] for i in order])
        r = r0 + u
        profiles.append(np.column_stack([r, p]))
        peak[k - 1] = float(p[away].max())
        axis_p[k - 1] = float(p[0])
        radius[k - 1] = _contact_radius(r, p)
    return radius, peak, axis_p, profiles


def _implausible_step(force: np.ndarray, vm: dict[str, np.ndarray]) -> tuple[int | None, str]:
    """First step (1-based) whose solution looks spurious, and why (see CalculixSettings)."""
    bad, why = None, ""
    dF = np.diff(np.concatenate([[0.0], force]))
    for k in range(2, len(force)):  # 0-based index of step k+1
        if dF[k] <= 0 or (dF[k - 1] > 0 and dF[k] < 0.9 * dF[k - 1]):
            bad, why = k + 1, (
                f"the force increment of step {k + 1} ({dF[k]:.4g} N) fell below 0.9 × the previous one "
                f"({dF[k - 1]:.4g} N); an indentation curve of these laws stiffens"
            )
            break
    for region, v in vm.items():
        dv = np.diff(np.concatenate([[0.0], v]))
        for k in range(3, len(v)):
            if not np.isfinite(dv[k]):
                continue
            prev = np.nanmax(dv[k - 2 : k])
            if dv[k] > 2.5 * max(prev, 0.0) and dv[k] > 0.2 * v[k - 1] and (bad is None or k + 1 < bad):
                bad, why = k + 1, (
                    f"the {region} von Mises peak jumped from {v[k - 1]:.3g} to {v[k]:.3g} MPa at step {k + 1} "
                    f"(previous rises ≤ {prev:.3g} MPa): spurious local collapse (typically at the axis contact)"
                )
                break
    return bad, why


def ccx_executable() -> str:
    """The ``ccx`` on the PATH.

    Raises
    ------
    InputError
        It is not installed, with how to install it.
    """
    exe = shutil.which("ccx")
    if exe is None:
        raise InputError(
            "the CalculiX solver 'ccx' was not found on the PATH; install it with "
            "`apt-get install calculix-ccx` (Debian/Ubuntu) and retry"
        )
    return exe


def run_ccx_job(exe: str, job: str, workdir: Path, *, threads: int, timeout_s: float) -> tuple[str, str, int | None, bool, float]:
    """Run ``ccx -i job`` in ``workdir`` with ``threads`` for every CalculiX stage and a wall-clock limit.

    Returns (stdout, stderr, return code or None, timed out, wall seconds); a timeout kills
    ``ccx`` and is reported, never raised.
    """
    env = dict(os.environ)
    for key in ("OMP_NUM_THREADS", "CCX_NPROC_STIFFNESS", "CCX_NPROC_EQUATION_SOLVER", "CCX_NPROC_RESULTS"):
        env[key] = str(int(threads))
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([exe, "-i", job], cwd=workdir, capture_output=True, text=True, timeout=timeout_s, env=env)
        return proc.stdout, proc.stderr, proc.returncode, False, time.perf_counter() - t0
    except subprocess.TimeoutExpired as exc:
        return _text(exc.stdout), _text(exc.stderr), None, True, time.perf_counter() - t0


def run_calculix(
    problem: IndentationProblem,
    *,
    workdir: str | os.PathLike | None = None,
    timeout_s: float = 600,
    keep_files: bool = False,
    element: str = "CAX8R",
    settings: CalculixSettings | None = None,
    threads: int = 1,
) -> IndentationCurve:
    """Solve ``problem`` with CalculiX and return its force–indentation curve.

    The deck ``indentation.inp`` goes to ``workdir`` (created if needed, never deleted) or to
    a private temporary directory that is deleted afterwards unless ``keep_files``. ``ccx``
    runs with ``OMP_NUM_THREADS=threads`` (default 1); its stdout is kept as
    ``indentation.log`` next to the deck.

    A run that does not reach the full depth — a CalculiX error ("too many cutbacks",
    "increment size smaller than minimum", …), a crash, the timeout, or a spurious step
    caught by ``settings.plausibility`` — is returned, never raised: ``converged=False``,
    the arrays hold the good steps only and ``message`` names the depth reached and quotes
    the CalculiX error line. Forces are 360° totals (``180 × RF``), positive in compression.

    ``extra`` holds ``stdout_tail``, ``ccx_errors``, ``increments_per_step`` /
    ``iterations_per_step`` (from the .sta), ``settings``, ``element``, ``penalty_MPa_per_mm``,
    ``sector_factor``, ``axis_pressure_MPa`` (nodal pressure on the axis, left out of the
    peak), ``implausible_step``, ``notes`` and, when the files are kept, ``deck`` /
    ``workdir``.

    Raises
    ------
    InputError
        ``ccx`` is not on the PATH (install it: ``apt-get install calculix-ccx``), or an
        unknown element / setting.
    """
    exe = ccx_executable()
    s = settings or CalculixSettings()
    _check(element, s)
    own_dir = workdir is None
    wd = Path(tempfile.mkdtemp(prefix="articular_ccx_")) if own_dir else Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    deck = wd / f"{_JOB}.inp"
    n = int(problem.steps)
    try:
        write_calculix_deck(problem, deck, element=element, settings=s)
        stdout, stderr, rc, timed_out, wall = run_ccx_job(exe, _JOB, wd, threads=threads, timeout_s=timeout_s)
        out_text = stdout + ("\n" + stderr if stderr else "")
        (wd / f"{_JOB}.log").write_text(out_text)

        dat = read_dat(wd / f"{_JOB}.dat")
        by_step: dict[int, float] = {}
        for t, (_, fy, _) in dat["force"].get("DRIVER", []):
            k = _step_of(t, n)
            if k is not None and k not in by_step:
                by_step[k] = -SECTOR_FACTOR * fy
        n_ok = 0
        while n_ok + 1 in by_step:
            n_ok += 1
        force = np.array([by_step[k] for k in range(1, n_ok + 1)], dtype=float)

        vm: dict[str, np.ndarray] = {}
        for region in _CARTILAGE_REGIONS:
            peaks: dict[int, float] = {}
            for t, arr in dat["stress"].get(region.upper(), []):
                k = _step_of(t, n_ok)
                if k is not None and k not in peaks and len(arr):
                    peaks[k] = float(von_mises(arr).max())
            if peaks:
                vm[region] = np.array([peaks.get(k, np.nan) for k in range(1, n_ok + 1)])

        errors = list(dict.fromkeys(line.strip() for line in out_text.splitlines() if "*ERROR" in line))
        finished = (not timed_out) and "Job finished" in stdout
        bad, why = _implausible_step(force, vm) if s.plausibility else (None, "")
        n_good = n_ok if bad is None else bad - 1
        force = force[:n_good]
        vm = {k: v[:n_good] for k, v in vm.items()}

        notes: list[str] = []
        radius = peak = axis_p = np.full(n_good, np.nan)
        profiles: list[np.ndarray] = []
        if n_good and _has_contact(problem):
            if not s.contact_file:
                notes.append("contact output not requested: contact radius and peak pressure are NaN")
            else:
                slave = np.unique(problem.mesh.face_nodes("sphere_contact").ravel()) + 1
                if s.contact_type.strip().upper() == "SURFACE TO SURFACE":
                    frd = read_frd(wd / f"{_JOB}.frd", nodes=slave)
                elif (wd / f"{_JOB}.12d").exists():  # node-to-surface: results on the expanded 3-D slave nodes
                    keep = set(slave.tolist())
                    expansion = {e: k for e, k in read_expansion(wd / f"{_JOB}.12d").items() if k in keep}
                    frd = _contact_on_2d_nodes(read_frd(wd / f"{_JOB}.frd", nodes=np.r_[slave, list(expansion)]), expansion)
                else:
                    frd = []
                    notes.append(f"no {_JOB}.12d (expanded-node map) from ccx: node-to-surface contact output not read")
                radius, peak, axis_p, profiles = _contact_results(problem, frd, n_good)
                if s.contact_type.strip().upper() != "SURFACE TO SURFACE" and frd:
                    # Nodal pressures of node-to-surface contact on quadratic faces alternate
                    # between corner and mid-side nodes (module doc): no peak is reported.
                    peak = np.full(n_good, np.nan)
                    notes.append("node-to-surface: contact radius from the nodal pressures; no peak pressure "
                                 "(corner and mid-side nodal pressures alternate), profiles are the raw nodal values")
                if np.isnan(peak).any():
                    notes.append("contact pressure missing from the .frd for some steps (NaN)")

        depth = problem.depth_mm * np.arange(1, n_good + 1) / n
        reached = problem.depth_mm * n_good / n
        converged = finished and n_ok == n and bad is None
        if converged:
            message = f"converged: {n} steps to {_g(problem.depth_mm)} mm"
        else:
            if bad is not None:
                head = f"CalculiX step {bad} converged to a spurious state ({why})"
            elif timed_out:
                head = f"CalculiX timed out after {_g(timeout_s)} s"
            elif finished:
                head = "CalculiX finished without output for every step"
            else:
                head = f"CalculiX stopped (exit code {rc})"
            message = f"{head}; curve holds depth {reached:.4g} mm of {_g(problem.depth_mm)} mm ({n_good} of {n} steps)"
            if errors:
                message += f"; ccx: {errors[0]!r}"
        sta = _read_sta(wd / f"{_JOB}.sta")
        extra: dict[str, Any] = {
            "ccx": exe,
            "element": element.strip().upper(),
            "settings": asdict(s),
            "penalty_MPa_per_mm": float(problem.penalty_MPa_per_mm),
            "sector_factor": SECTOR_FACTOR,
            "returncode": rc,
            "timed_out": timed_out,
            "ccx_errors": errors,
            "stdout_tail": "\n".join(out_text.splitlines()[-40:]),
            "increments_per_step": [sta.get(k, {}).get("increments", 0) for k in range(1, n + 1)],
            "iterations_per_step": [sta.get(k, {}).get("iterations", 0) for k in range(1, n + 1)],
            "steps_converged_by_ccx": n_ok,
            "implausible_step": bad,
            "axis_pressure_MPa": np.asarray(axis_p, dtype=float),
            "threads": int(threads),
            "notes": notes,
        }
        if keep_files or not own_dir:
            extra["deck"] = str(deck)
            extra["workdir"] = str(wd)
        return IndentationCurve(
            indentation_mm=depth,
            force_N=force,
            contact_radius_mm=np.asarray(radius, dtype=float),
            peak_pressure_MPa=np.asarray(peak, dtype=float),
            engine="calculix",
            elements=problem.mesh.n_elements,
            wall_s=wall,
            converged=converged,
            message=message,
            von_mises_peak_MPa=vm,
            pressure_profiles=profiles,
            extra=extra,
        )
    finally:
        if own_dir and not keep_files:
            shutil.rmtree(wd, ignore_errors=True)
