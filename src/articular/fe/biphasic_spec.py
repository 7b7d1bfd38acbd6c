"""Biphasic sample tests as data: a TOML file → a confined or unconfined creep / relaxation run.

Keys (units mm, N, MPa, s; unknown keys are errors; nothing in the file is executed)::

    [sample]
    radius = 3.0                  # mm
    height = 1.0                  # mm
    configuration = "confined"    # "confined" (chamber, porous platen on top) or "unconfined"
                                  # (smooth impermeable platens, free-draining lateral surface)
    # drained = ["top"]           # override the free-draining faces: "top", "side", "bottom"
    # configuration = "sphere"    # or: a rigid impermeable sphere on a layer (radius, height =
    # sphere_radius = 40.0        #   its thickness) bonded to rigid bone; its top drains where
                                  #   the sphere does not cover it, its rim always
    # femoral_cartilage = 2.3     # the sphere: a biphasic layer of this thickness (mm) on the
                                  #   sphere's rigid bone (SPEC §5.3's two layers); sphere_radius
                                  #   is then its articular radius
    # femoral_rim = 16.0          #   its rim radius (mm; default 0.8 × radius)

    # [femoral_material]          # the femoral layer's constants (default: [material]'s)

    [material]
    E = 0.5                       # MPa, drained Young's modulus of the solid matrix
    nu = 0.1                      # drained Poisson's ratio (0 ≤ ν < 0.5)
    permeability = 1.0e-3         # mm⁴/(N·s) (1e-15 m⁴/(N·s))
    porosity = 0.8                # fluid fraction (0, 1)
    # permeability_exponent = 5.0 # Lai & Mow's M: k = k₀·exp(M·e), e the dilatation (0: constant)
    # solid = "neo_hookean"       # the drained matrix in finite strain (default "linear": small
                                  #   strain); the platen tests and one layer under a rigid sphere

    [loading]
    control = "force"             # "force" (creep) or "displacement" (stress relaxation);
                                  # the sphere: "force" or "depth"
    history = "ramp-hold"         # "step", "ramp-hold" or "csv"
    magnitude = 2.0               # N (force) or mm (displacement), compression positive
    ramp = 10.0                   # s, the ramp of "ramp-hold"
    # csv = "history.csv"         # "csv": columns time_s and force_N / displacement_mm / depth_mm,
                                  # from (0, 0); or name them: column = "knee_force_soft_N",
                                  # time_column = "time_s" (e.g. an articular knee-load table);
                                  # scale = 0.6 multiplies it (e.g. one compartment's share)
    end = 5000.0                  # s

    [time]
    first_step = 0.5              # s: the first output time after 0
    steps = 200                   # geometric steps from first_step to end

    [mesh]
    n_r = 8
    n_z = 12                      # elements through the height (the sphere's layer: its thickness)
    grading = 1.2                 # size ratio of neighbouring elements towards the drained faces
    # fine_size = 0.1             # the sphere: radial element size over the contact (mm),
    # fine_extent = 5.0           #   up to this radius (mm; cover the contact), then
    # growth = 1.15               #   growing by this ratio

The output times are the geometric grid joined with every breakpoint of the load history (the
end of the ramp, every CSV time), so no step jumps over a feature of the load. A CSV history with
more samples than ``steps`` (e.g. a 2 kHz knee-load table) is stepped on a uniform grid of
``steps`` joined with its turning points, and refused when that grid misses more than 2 % of its
peak between two output times ("give more steps").
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from articular._validate import as_count, as_number
from articular.errors import InputError
from articular.io.toml_files import read_toml
from articular.fe.biphasic import BiphasicMaterial, cylinder_mesh, geometric_times, solve_cylinder

_MATERIAL_KEYS = {"law", "E", "nu", "permeability", "porosity", "permeability_exponent", "solid"}
_KEYS = {
    "sample": {"radius", "height", "configuration", "drained", "sphere_radius", "femoral_cartilage", "femoral_rim"},
    "material": _MATERIAL_KEYS,
    "femoral_material": _MATERIAL_KEYS,
    "loading": {"control", "history", "magnitude", "ramp", "csv", "column", "time_column", "scale", "end"},
    "time": {"first_step", "steps"},
    "mesh": {"n_r", "n_z", "grading", "fine_size", "fine_extent", "growth"},
}
#: Most time steps a sample may ask for (a typo like 1e8 would run for days).
MAX_STEPS = 20000
#: Longest length a sample may have (mm): a metre-scale value is a unit slip.
MAX_LENGTH_MM = 1000.0
#: Most elements across a sample's radius or a sphere's fine zone, and through its height.
MAX_COLUMNS = 2000
MAX_THROUGH = 200
#: Largest share of a CSV history's peak that the time steps may miss between two output times.
HISTORY_TOLERANCE = 0.02
#: Controls of each configuration: the platen's force or displacement, the sphere's force or depth.
_CONTROLS = {"cylinder": ("force", "displacement"), "sphere": ("force", "depth")}


@dataclass(frozen=True)
class BiphasicSampleSpec:
    """A parsed biphasic sample TOML (see the module docstring)."""

    source: str
    radius_mm: float
    height_mm: float
    confined: bool
    drained: tuple[str, ...]
    material: BiphasicMaterial
    control: str
    history: str
    breakpoints_s: np.ndarray
    breakpoint_values: np.ndarray
    end_s: float
    first_step_s: float
    steps: int
    n_r: int
    n_z: int
    grading: float
    raw: dict
    notes: tuple[str, ...] = ()
    sphere_radius_mm: float | None = None
    femoral_thickness_mm: float | None = None
    femoral_rim_mm: float | None = None
    femoral_material: BiphasicMaterial | None = None
    fine_size_mm: float = 0.1
    fine_extent_mm: float = 5.0
    growth: float = 1.15

    @property
    def mode(self) -> str:
        return "creep" if self.control == "force" else "relaxation"

    @property
    def is_sphere(self) -> bool:
        return self.sphere_radius_mm is not None

    def load(self) -> Callable[[float], float]:
        t, v = self.breakpoints_s, self.breakpoint_values
        if self.history == "step":
            return lambda s: float(v[-1]) if s > 0 else 0.0
        # the sample is unloaded at t = 0; a history that starts above zero steps up at 0⁺
        return lambda s: float(np.interp(s, t, v)) if s > 0 else 0.0

    def times(self, extra_s: np.ndarray | None = None) -> np.ndarray:
        """Output times: the grid, joined with the history's breakpoints (all of them, or for a
        history denser than the grid its turning points), and ``extra_s``."""
        bt, bv = self.breakpoints_s, self.breakpoint_values
        inside = (bt > 0) & (bt <= self.end_s)
        if self.history == "csv" and inside.sum() > self.steps:
            grid = np.linspace(0.0, self.end_s, self.steps + 1)
            turn = np.flatnonzero(np.diff(np.sign(np.diff(bv))) != 0) + 1  # local extrema of the history
            keep = bt[np.unique(np.r_[turn, bt.size - 1])]
            pts = [grid, keep[(keep > 0) & (keep <= self.end_s)]]
        else:
            grid = geometric_times(self.end_s, self.first_step_s, self.steps)
            pts = [grid, bt[inside]]
        if extra_s is not None:
            pts.append(np.asarray(extra_s, dtype=float))
        t = np.unique(np.concatenate(pts))
        t = t[np.r_[True, np.diff(t) > 1e-9 * self.end_s]]
        if self.history == "csv":
            # each step holds the load linear between its ends: the history's features must not fall between
            sel = inside
            approx = np.interp(bt[sel], t, np.interp(t, bt, bv))
            err = float(np.max(np.abs(approx - bv[sel]), initial=0.0))
            peak = float(np.max(np.abs(bv)))
            if peak > 0 and err > HISTORY_TOLERANCE * peak:
                raise InputError(f"{self.source} [time] steps = {self.steps}: the time steps are longer than features "
                                 f"of the load history (stepping it misses {100 * err / peak:.1f} % of its largest "
                                 f"value, more than {100 * HISTORY_TOLERANCE:g} %); give more steps")
        return t


def _num(where: str, v: Any, *, positive: bool = True) -> float:
    return as_number(v, name=where, positive=positive)


def _count(where: str, v: Any, minimum: int, maximum: int | None = None) -> int:
    return as_count(v, name=where, minimum=minimum, maximum=maximum)


def spec_from_dict(d: dict, source: str = "", base: Path | None = None) -> BiphasicSampleSpec:
    """Check and parse a biphasic sample table (the TOML's content)."""
    src = source or "<biphasic sample>"
    unknown = sorted(set(d) - set(_KEYS))
    if unknown:
        raise InputError(f"{src}: unknown table(s) {unknown}; expected {sorted(_KEYS)}")
    for name, keys in _KEYS.items():
        t = d.get(name, {})
        if not isinstance(t, dict):
            raise InputError(f"{src}: [{name}] must be a table")
        if bad := sorted(set(t) - keys):
            raise InputError(f"{src} [{name}]: unknown key(s) {bad}; expected {sorted(keys)}")
    for name in ("sample", "material", "loading"):
        if name not in d:
            raise InputError(f"{src}: the [{name}] table is required")
    s, m, lo = d["sample"], d["material"], d["loading"]
    tm, me = d.get("time", {}), d.get("mesh", {})
    for table, key, name in ((s, "radius", "sample"), (s, "height", "sample"), (m, "E", "material"),
                             (m, "nu", "material"), (m, "permeability", "material"), (lo, "end", "loading")):
        if key not in table:
            raise InputError(f"{src} [{name}]: {key} is required")
    configuration = s.get("configuration", "confined")
    if configuration not in ("confined", "unconfined", "sphere"):
        raise InputError(f"{src} [sample] configuration: \"confined\", \"unconfined\" or \"sphere\" (a rigid "
                         f"impermeable sphere on a layer bonded to rigid bone), got {configuration!r}")
    sphere = configuration == "sphere"
    if sphere != ("sphere_radius" in s):
        raise InputError(f"{src} [sample]: sphere_radius (mm) goes with configuration = \"sphere\" and only with it")
    if sphere and "drained" in s:
        raise InputError(f"{src} [sample]: drained is not set for the sphere: the top drains where the sphere does "
                         "not cover it, the rim always, the bonded base never")
    confined = configuration == "confined"
    raw_drained = s.get("drained", ["top"] if confined else ["side"])
    if not sphere and not (isinstance(raw_drained, list) and all(isinstance(f, str) for f in raw_drained)):
        raise InputError(f"{src} [sample] drained: a list of faces like [\"top\"] or [\"side\", \"top\"], got "
                         f"{raw_drained!r}")
    if not sphere and not raw_drained:
        raise InputError(f"{src} [sample] drained = []: a fully sealed sample never drains (it stays undrained "
                         "forever); name at least one free-draining face")
    drained = tuple(raw_drained) if not sphere else ("top", "side")
    for face in drained:
        if face not in ("top", "side", "bottom"):
            raise InputError(f"{src} [sample] drained: faces among \"top\", \"side\", \"bottom\", got {face!r}")
    material = _material(m, f"{src} [material]")
    fm = d.get("femoral_material")
    two = "femoral_cartilage" in s
    if fm is not None and not two:
        raise InputError(f"{src}: [femoral_material] goes with [sample] femoral_cartilage (the sphere's own layer)")
    if (two or "femoral_rim" in s) and not sphere:
        raise InputError(f"{src} [sample]: femoral_cartilage and femoral_rim go with configuration = \"sphere\"")
    if "femoral_rim" in s and not two:
        raise InputError(f"{src} [sample]: femoral_rim without femoral_cartilage; give the femoral layer's thickness")
    femoral_material = _material(fm, f"{src} [femoral_material]") if fm is not None else (material if two else None)
    if two and "neo_hookean" in (material.solid, femoral_material.solid):
        which = "[material]" if material.solid == "neo_hookean" else "[femoral_material]"
        raise InputError(f"{src} {which} solid = \"neo_hookean\": two biphasic layers are solved in small strain "
                         "only (the finite-strain solid: one layer under a rigid sphere, or the platen tests) — use "
                         "solid = \"linear\"")
    control = lo.get("control", "force")
    allowed = _CONTROLS["sphere" if sphere else "cylinder"]
    if control not in allowed:
        raise InputError(f"{src} [loading] control: {' or '.join(repr(a) for a in allowed)} for this configuration, "
                         f"got {control!r}")
    history = lo.get("history", "step")
    unused = {"step": {"ramp", "csv", "column", "time_column", "scale"}, "ramp-hold": {"csv", "column", "time_column",
                                                                                    "scale"},
              "csv": {"ramp"}}.get(history, set()) & set(lo)
    if unused:
        raise InputError(f"{src} [loading]: {sorted(unused)} not used by history = {history!r}; drop them (or choose "
                         "the history they belong to)")
    mesh_unused = ({"n_r"} if sphere else {"fine_size", "fine_extent", "growth"}) & set(me)
    if mesh_unused:
        raise InputError(f"{src} [mesh]: {sorted(mesh_unused)} not used by configuration = {configuration!r}; drop "
                         "them (n_r is for cylinders; fine_size, fine_extent, growth for the sphere's layer)")
    if history != "csv" and "magnitude" not in lo:
        raise InputError(f"{src} [loading]: magnitude is required (N for control = \"force\", mm for "
                         "\"displacement\")")
    magnitude = _num(f"{src} [loading] magnitude", lo.get("magnitude", 1.0))
    end = _num(f"{src} [loading] end", lo["end"])
    height = _num(f"{src} [sample] height", s["height"])
    if control in ("displacement", "depth") and history != "csv" and magnitude >= height \
            and "femoral_cartilage" not in s:
        raise InputError(f"{src} [loading] magnitude: {magnitude} mm compresses the {height} mm sample fully; "
                         "the linear theory holds for small strains (a few %)")
    unit = "N" if control == "force" else "mm"
    notes: list[str] = []
    default_column = {"force": "force_N", "displacement": "displacement_mm", "depth": "depth_mm"}[control]
    if history == "step":
        bt, bv = np.array([0.0]), np.array([magnitude])
    elif history == "ramp-hold":
        ramp = _num(f"{src} [loading] ramp", lo.get("ramp"))
        if ramp >= end:
            raise InputError(f"{src} [loading] ramp = {ramp} s reaches past end = {end} s")
        bt, bv = np.array([0.0, ramp]), np.array([0.0, magnitude])
    elif history == "csv":
        if not isinstance(lo.get("csv"), str):
            raise InputError(f"{src} [loading] csv = \"history.csv\" is required with history = \"csv\"")
        path = (base or Path(".")) / lo["csv"]
        column = lo.get("column", default_column)
        time_column = lo.get("time_column", "time_s")
        if not (isinstance(column, str) and isinstance(time_column, str)):
            raise InputError(f"{src} [loading] column and time_column must be strings (CSV header names)")
        bt, bv = _read_history(path, column, src, time_column)
        bv = bv * _num(f"{src} [loading] scale", lo.get("scale", 1.0))
        if bv[0] != 0:
            notes.append(f"the load history starts at {bv[0]:.4g} {unit} at 0 s: applied as a step at 0⁺ (the sample "
                         "starts unloaded)")
        if bt[-1] < end:
            notes.append(f"the load history ends at {bt[-1]:g} s, before end = {end:g} s: its last value "
                         f"{bv[-1]:.4g} {unit} is held from then on")
        total = height_for_check(s)
        if control in ("displacement", "depth") and float(np.max(bv)) >= total:
            raise InputError(f"{src} [loading] csv {path}: {column} reaches {float(np.max(bv)):g} mm, through the "
                             f"{total:g} mm of cartilage; the linear theory holds for small strains (a few %)")
        if "magnitude" in lo and not np.isclose(np.abs(bv).max(), magnitude, rtol=1e-9):
            raise InputError(f"{src} [loading]: magnitude = {magnitude} {unit} disagrees with the CSV's largest "
                             f"{column} {np.abs(bv).max():g}; drop magnitude or make them agree")
    else:
        raise InputError(f"{src} [loading] history: \"step\", \"ramp-hold\" or \"csv\", got {history!r}")
    first = _num(f"{src} [time] first_step", tm.get("first_step", end / 1e4))
    if first >= end:
        raise InputError(f"{src} [time] first_step = {first} s must be below end = {end} s")
    steps = _count(f"{src} [time] steps", tm.get("steps", 200), 2, MAX_STEPS)
    n_r = _count(f"{src} [mesh] n_r", me.get("n_r", 8), 1, MAX_COLUMNS)
    n_z = _count(f"{src} [mesh] n_z", me.get("n_z", 12), 1, MAX_THROUGH)
    grading = _num(f"{src} [mesh] grading", me.get("grading", 1.2))
    if grading < 1:
        raise InputError(f"{src} [mesh] grading must be ≥ 1 (1 = uniform), got {grading}")
    fine_size = _num(f"{src} [mesh] fine_size", me.get("fine_size", 0.1))
    fine_extent = _num(f"{src} [mesh] fine_extent", me.get("fine_extent", 5.0))
    growth = _num(f"{src} [mesh] growth", me.get("growth", 1.15))
    if growth < 1:
        raise InputError(f"{src} [mesh] growth = {growth}: must be ≥ 1 (the size ratio of neighbouring elements "
                         "beyond the fine zone; 1 = uniform)")
    columns = min(fine_extent, _positive_or_none(s, "radius") or float("inf")) / fine_size
    if sphere and columns > MAX_COLUMNS:
        raise InputError(f"{src} [mesh] fine_size = {fine_size} mm: {columns:,.0f} "
                         f"elements across the fine zone (at most {MAX_COLUMNS:,}); give a larger fine_size")
    sphere_radius = _num(f"{src} [sample] sphere_radius", s["sphere_radius"]) if sphere else None
    radius = _num(f"{src} [sample] radius", s["radius"])
    if sphere and fine_extent > radius:
        raise InputError(f"{src} [mesh] fine_extent = {fine_extent} mm reaches past the layer radius {radius} mm; "
                         "give at most the radius")
    for key, value in (("radius", radius), ("height", height), ("sphere_radius", sphere_radius)):
        if value is not None and value > MAX_LENGTH_MM:
            raise InputError(f"{src} [sample] {key} = {value:g} mm: larger than any joint ({MAX_LENGTH_MM:g} mm); "
                             "lengths are in mm — check the unit")
    if sphere and height >= 0.5 * sphere_radius:
        raise InputError(f"{src} [sample] height = {height:g} mm: a layer at least half the sphere's radius "
                         f"({sphere_radius:g} mm) thick is not cartilage on a condyle; check the values and units")
    if sphere and radius >= sphere_radius:
        raise InputError(f"{src} [sample]: the layer radius {radius} mm reaches past the sphere's equator "
                         f"(sphere_radius {sphere_radius} mm); use a layer radius below it")
    femoral = femoral_rim = None
    if two:
        femoral = _num(f"{src} [sample] femoral_cartilage", s["femoral_cartilage"])
        femoral_rim = _num(f"{src} [sample] femoral_rim", s.get("femoral_rim", 0.8 * radius))
        if femoral >= 0.5 * sphere_radius:
            raise InputError(f"{src} [sample] femoral_cartilage = {femoral} mm: must stay well inside the sphere "
                             f"radius {sphere_radius} mm (below half of it)")
        if femoral_rim > radius or femoral_rim >= 0.9 * sphere_radius:
            raise InputError(f"{src} [sample] femoral_rim = {femoral_rim} mm: at most the tibial layer's radius "
                             f"{radius} mm and below 0.9 × sphere_radius")
        if control == "depth" and history != "csv" and magnitude >= height + femoral:
            raise InputError(f"{src} [loading] magnitude: {magnitude} mm brings the bones through both layers "
                             f"({height + femoral} mm of cartilage)")
    return BiphasicSampleSpec(
        source=src, radius_mm=radius, height_mm=height, confined=confined,
        drained=drained, material=material, control=control, history=history, breakpoints_s=bt,
        breakpoint_values=bv, end_s=end, first_step_s=first, steps=steps, n_r=n_r, n_z=n_z, grading=grading,
        raw=dict(d), notes=tuple(notes), sphere_radius_mm=sphere_radius, femoral_thickness_mm=femoral,
        femoral_rim_mm=femoral_rim, femoral_material=femoral_material, fine_size_mm=fine_size,
        fine_extent_mm=fine_extent, growth=growth)


def _solid(m: dict, where: str) -> str:
    solid = m.get("solid", "linear")
    if solid not in ("linear", "neo_hookean"):
        raise InputError(f"{where} solid: \"linear\" (small strain) or \"neo_hookean\" (finite strain), got {solid!r}")
    return solid


def _material(m: dict, where: str) -> BiphasicMaterial:
    """A [material] table → the linear biphasic constants (``where`` names the table in errors)."""
    if not isinstance(m, dict):
        raise InputError(f"{where} must be a table")
    for key in ("E", "nu", "permeability"):
        if key not in m:
            raise InputError(f"{where}: {key} is required")
    if m.get("law", "biphasic") != "biphasic":
        raise InputError(f"{where} law: only \"biphasic\" (linear) is supported here, got {m['law']!r}")
    try:
        return BiphasicMaterial(E_MPa=_num(f"{where} E", m["E"]), nu=_num(f"{where} nu", m["nu"], positive=False),
                                permeability_mm4_per_Ns=_num(f"{where} permeability", m["permeability"],
                                                             positive=False),
                                porosity=_num(f"{where} porosity", m.get("porosity", 0.8), positive=False),
                                permeability_exponent=_num(f"{where} permeability_exponent",
                                                           m.get("permeability_exponent", 0.0), positive=False),
                                solid=_solid(m, where))
    except InputError as exc:
        text = str(exc).replace("biphasic material: ", "").replace("permeability_mm4_per_Ns", "permeability")
        text = text.replace("E_MPa", "E")
        raise InputError(text if text.startswith(where.split(" [")[0]) else f"{where}: {text}") from None


def _positive_or_none(sample: dict, key: str) -> float | None:
    """``sample[key]`` when it is already a positive number (a size check runs before the key's own check)."""
    v = sample.get(key)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 else None


def height_for_check(sample: dict) -> float:
    """The cartilage a prescribed displacement can compress: the layer (both layers with a femoral one)."""
    return sum(filter(None, (_positive_or_none(sample, k) for k in ("height", "femoral_cartilage")))) or float("inf")


def _read_history(path: Path, column: str, src: str, time_column: str = "time_s") -> tuple[np.ndarray, np.ndarray]:
    """Time and load columns of a CSV (other columns, e.g. of an ``articular knee-load`` table, ignored)."""
    if not path.is_file():
        raise InputError(f"{src} [loading] csv: no such file {path} (columns {time_column}, {column})")
    with path.open(newline="", encoding="utf-8-sig") as fh:  # a spreadsheet's byte-order mark is dropped
        rows = list(csv.DictReader(fh))
    if not rows or not {time_column, column} <= set(rows[0]):
        raise InputError(f"{src} [loading] csv {path}: the header must hold {time_column} and {column} "
                         f"(got {list(rows[0]) if rows else 'nothing'}); name others with time_column / column")
    try:
        t = np.array([float(r[time_column]) for r in rows])
        v = np.array([float(r[column]) for r in rows])
    except (TypeError, ValueError):
        raise InputError(f"{src} [loading] csv {path}: a value of {time_column} or {column} is not a number") from None
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise InputError(f"{src} [loading] csv {path}: NaN or infinity in the history")
    if t[0] == 0 and abs(v[0]) <= 1e-9 * max(float(np.abs(v).max()), 1e-300):
        v[0] = 0.0  # round-off of a load that starts at rest (e.g. a knee force at touchdown)
    if np.any(v < 0):
        raise InputError(f"{src} [loading] csv {path}: {column} is negative at {t[int(np.argmax(v < 0))]:g} s; loads "
                         "are compressive (≥ 0) — clip or shift the history")
    if t[0] != 0:
        raise InputError(f"{src} [loading] csv {path}: the history must start at {time_column} = 0 (got {t[0]}); "
                         "shift its times")
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{src} [loading] csv {path}: {time_column} must increase (row {int(np.argmin(np.diff(t) > 0)) + 3})")
    return t, v


def load_biphasic_spec(path: str | Path) -> BiphasicSampleSpec:
    """Read a biphasic sample TOML, or an ``articular indent`` TOML whose cartilage is biphasic."""
    p = Path(path)
    data = read_toml(p, "biphasic sample file")
    if is_biphasic_indentation(data):
        return spec_from_indentation(data, source=str(p), base=p.parent)
    return spec_from_dict(data, source=str(p), base=p.parent)


#: An ``articular indent`` TOML's keys → the sample's (for the SPEC §5.3 geometry with biphasic layers).
_INDENT_TO_SAMPLE = {
    ("geometry", "sphere_radius"): ("sample", "sphere_radius"),
    ("geometry", "femoral_cartilage"): ("sample", "femoral_cartilage"),
    ("geometry", "tibial_cartilage"): ("sample", "height"),
    ("geometry", "plane_radius"): ("sample", "radius"),
    ("geometry", "femoral_rim"): ("sample", "femoral_rim"),
    ("mesh", "radial_size"): ("mesh", "fine_size"),
    ("mesh", "cartilage_elements"): ("mesh", "n_z"),
    ("mesh", "fine_extent"): ("mesh", "fine_extent"),
    ("mesh", "growth"): ("mesh", "growth"),
    ("mesh", "grading"): ("mesh", "grading"),
}
#: Keys an elastic indentation needs and a biphasic one does without: accepted, and said so.
_RIGID_BONE_KEYS = {("geometry", "plane_bone"), ("geometry", "sphere_bone"), ("mesh", "bone_elements")}
_BONE_TABLES = ("bone", "femoral_bone", "tibial_bone")


def is_biphasic_indentation(data: dict) -> bool:
    """An ``articular indent`` table (with [geometry] and [materials]) whose cartilage law is "biphasic"."""
    mats = data.get("materials")
    if not (isinstance(data.get("geometry"), dict) and isinstance(mats, dict)):
        return False
    return any(isinstance(mats.get(k), dict) and mats[k].get("law") == "biphasic"
               for k in ("femoral_cartilage", "tibial_cartilage"))


def spec_from_indentation(d: dict, source: str = "", base: Path | None = None) -> BiphasicSampleSpec:
    """SPEC §5.3's layered sphere–plane (an ``articular indent`` TOML) with biphasic cartilage.

    Both cartilage layers take ``law = "biphasic"`` with E, nu, permeability [porosity,
    permeability_exponent]; ``[loading]`` and ``[time]`` are those of a biphasic sample
    (control = "force" or "depth", history, magnitude, end, …; module docstring). The bones are
    rigid: ``[materials.bone]``, ``plane_bone``, ``sphere_bone`` and ``bone_elements`` are
    accepted and noted, not used. Errors name the indent TOML's keys.
    """
    src = source or "<indentation>"
    allowed = {"geometry", "loading", "materials", "mesh", "time", "contact", "solver"}
    if bad := sorted(set(d) - allowed):
        raise InputError(f"{src}: unknown table(s) {bad} for a biphasic indentation; expected {sorted(allowed)}")
    mats = d["materials"]
    for layer in ("femoral_cartilage", "tibial_cartilage"):
        t = mats.get(layer)
        if not isinstance(t, dict):
            raise InputError(f"{src} [materials.{layer}] is required")
        if t.get("law") != "biphasic":
            raise InputError(f"{src} [materials.{layer}] law = {t.get('law')!r}: with a biphasic layer both must be "
                             "biphasic (an elastic layer is the drained limit: give it law = \"biphasic\" and a "
                             "large permeability, e.g. 1.0, so that it drains at once)")
    if bad := sorted(set(mats) - {"femoral_cartilage", "tibial_cartilage", *_BONE_TABLES}):
        raise InputError(f"{src} [materials]: unknown table(s) {bad}")
    lo = d.get("loading", {})
    if not isinstance(lo, dict):
        raise InputError(f"{src}: [loading] must be a table")
    if elastic := sorted({"depth", "steps"} & set(lo)):
        raise InputError(f"{src} [loading] {elastic}: an elastic indentation's keys; a biphasic history takes control "
                         "(\"force\" or \"depth\"), history (\"step\", \"ramp-hold\", \"csv\"), magnitude, end "
                         "(s) and [time] steps (see docs/examples/biphasic_knee_indent.toml)")
    contact = d.get("contact", {})
    solver = d.get("solver", {})
    for name, table in (("contact", contact), ("solver", solver)):
        if not isinstance(table, dict):
            raise InputError(f"{src}: [{name}] must be a table, got {table!r}")
    for key in ("friction", "penalty"):
        if key in contact and (isinstance(contact[key], bool) or not isinstance(contact[key], (int, float))):
            raise InputError(f"{src} [contact] {key} = {contact[key]!r}: a number (0 for a biphasic indentation)")
    if float(contact.get("friction", 0.0) or 0.0) != 0.0 or float(contact.get("penalty", 0.0) or 0.0) != 0.0 \
            or set(contact) - {"friction", "penalty"}:
        raise InputError(f"{src} [contact]: a biphasic indentation is frictionless with its own penalty; drop "
                         "[contact] (or give friction = 0, penalty = 0)")
    if solver.get("engine", "articular") != "articular" or set(solver) - {"engine"}:
        raise InputError(f"{src} [solver]: a biphasic indentation runs on articular's own u–p elements (CalculiX "
                         "has no biphasic element); drop [solver] or give engine = \"articular\"")
    sample: dict = {"sample": {"configuration": "sphere", "radius": 25.0}, "material": dict(mats["tibial_cartilage"]),
                    "femoral_material": dict(mats["femoral_cartilage"]), "loading": dict(lo),
                    "time": d.get("time", {}), "mesh": {}}
    notes: list[str] = []
    for table in ("geometry", "mesh"):
        t = d.get(table, {})
        if not isinstance(t, dict):
            raise InputError(f"{src}: [{table}] must be a table")
        for key, value in t.items():
            if (table, key) in _INDENT_TO_SAMPLE:
                to_table, to_key = _INDENT_TO_SAMPLE[(table, key)]
                sample[to_table][to_key] = value
            elif (table, key) in _RIGID_BONE_KEYS:
                notes.append(f"[{table}] {key} is not used: the biphasic layers sit on rigid bones")
            else:
                raise InputError(f"{src} [{table}]: unknown key {key!r} for a biphasic indentation")
    for key in ("sphere_radius", "femoral_cartilage", "height"):
        if key not in sample["sample"]:
            back = next(f"[{a}] {b}" for (a, b), (_, c) in _INDENT_TO_SAMPLE.items() if c == key)
            raise InputError(f"{src} {back} is required")
    if any(k in mats for k in _BONE_TABLES):
        notes.append("[materials.bone] is not used: the biphasic layers sit on rigid bones (bone is ~10³ × stiffer "
                     "than cartilage)")
    try:
        spec = spec_from_dict(sample, source=src, base=base)
    except InputError as exc:
        raise InputError(_indent_names(str(exc))) from None
    return replace(spec, notes=spec.notes + tuple(notes), raw=dict(d))


def _indent_names(text: str) -> str:
    """A sample's key names in a message → the indent TOML's."""
    for (table, key), (to_table, to_key) in _INDENT_TO_SAMPLE.items():
        text = text.replace(f"[{to_table}] {to_key}", f"[{table}] {key}")
    return (text.replace("[femoral_material]", "[materials.femoral_cartilage]")
            .replace("[material]", "[materials.tibial_cartilage]").replace("[sample]", "[geometry]"))


def is_biphasic_sample(data: dict) -> bool:
    """A model table is a biphasic sample when it has a [sample] table."""
    return isinstance(data.get("sample"), dict)


def run_sample(spec: BiphasicSampleSpec, extra_times_s: np.ndarray | None = None):
    """Solve the sample; ``extra_times_s`` are added to the output times (e.g. measured instants).

    Returns a :class:`~articular.fe.biphasic.BiphasicHistory` (cylinders) or a
    :class:`~articular.fe.biphasic_contact.BiphasicContactHistory` (the sphere).
    """
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"), warnings.catch_warnings():
            # a run that blows up is caught by the solvers' finite-value checks, which name the cause
            warnings.simplefilter("ignore", category=RuntimeWarning)
            from scipy.sparse.linalg import MatrixRankWarning

            warnings.simplefilter("ignore", category=MatrixRankWarning)
            return _run(spec, extra_times_s)
    except InputError as exc:  # name the file: mesh and solver checks do not know it
        text = str(exc)
        raise InputError(text if text.startswith(spec.source) else f"{spec.source}: {text} (check [mesh] and "
                         "[time])") from None


def _run(spec: BiphasicSampleSpec, extra_times_s: np.ndarray | None):
    if spec.is_sphere:
        from articular.fe.biphasic_contact import femoral_layer_mesh, layer_mesh, solve_sphere_contact

        mesh = layer_mesh(spec.radius_mm, spec.height_mm, n_through=spec.n_z, fine_size_mm=spec.fine_size_mm,
                          fine_extent_mm=spec.fine_extent_mm, growth=spec.growth, refine_top=spec.grading)
        femoral = None
        if spec.femoral_thickness_mm is not None:
            femoral = femoral_layer_mesh(spec.sphere_radius_mm, spec.femoral_thickness_mm, spec.femoral_rim_mm,
                                         n_through=spec.n_z, fine_size_mm=spec.fine_size_mm,
                                         fine_extent_mm=min(spec.fine_extent_mm, spec.femoral_rim_mm),
                                         growth=spec.growth, refine_top=spec.grading)
        return solve_sphere_contact(mesh, spec.material, spec.sphere_radius_mm, spec.times(extra_times_s),
                                    load=spec.load(), control=spec.control, femoral_mesh=femoral,
                                    femoral_material=spec.femoral_material)
    mesh = cylinder_mesh(spec.radius_mm, spec.height_mm, spec.n_r, spec.n_z,
                         refine_top=spec.grading if "top" in spec.drained else 1.0,
                         refine_side=spec.grading if "side" in spec.drained else 1.0)
    return solve_cylinder(mesh, spec.material, spec.times(extra_times_s), load=spec.load(), mode=spec.mode,
                          confined=spec.confined, drained=spec.drained)


def closed_form_reference(spec: BiphasicSampleSpec, time_s: np.ndarray) -> tuple[str, np.ndarray] | None:
    """The closed form of a step-loaded standard test (confined creep, unconfined relaxation), or None."""
    from articular.fe.closed_form import confined_creep_displacement, unconfined_relaxation_force

    if spec.history != "step" or spec.is_sphere or spec.material.solid != "linear":
        return None  # the closed forms are the linear theory's
    t = np.asarray(time_s, dtype=float)
    mag = float(spec.breakpoint_values[-1])
    if spec.confined and spec.mode == "creep" and spec.drained == ("top",):
        stress = mag / (math.pi * spec.radius_mm ** 2)
        return ("confined creep, Mow et al. 1980", confined_creep_displacement(
            t, stress, spec.height_mm, spec.material.aggregate_modulus_MPa, spec.material.permeability_mm4_per_Ns))
    if not spec.confined and spec.mode == "relaxation" and spec.drained == ("side",):
        out = np.zeros_like(t)
        pos = t > 0
        out[pos] = unconfined_relaxation_force(t[pos], mag / spec.height_mm, spec.radius_mm, spec.material.E_MPa,
                                               spec.material.nu, spec.material.permeability_mm4_per_Ns)
        return ("unconfined relaxation, Armstrong et al. 1984", out)
    return None


__all__ = ["BiphasicSampleSpec", "closed_form_reference", "is_biphasic_indentation", "is_biphasic_sample",
           "load_biphasic_spec", "run_sample", "spec_from_dict", "spec_from_indentation"]
