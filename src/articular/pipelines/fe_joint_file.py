"""Read a joint file (TOML) into a :class:`~articular.fe.solid3d.joint.Joint` for the 3-D FE tier.

A joint file names its meshes relative to itself; numbers carry their unit in the key (``_mm``,
``_N``, ``_MPa``); material constants are those of :func:`articular.fe.materials.material_from_dict`
(MPa). Every unknown key is refused (a misspelt key would otherwise fall back to a default without a
word). The file is data: it is parsed, never executed. Its keys (whole examples:
``docs/examples/fe_joint_*.toml``)::

    [joint]
    name = "medial tibiofemoral compartment"
    mesh_units = "mm"            # "m" converts metres (OpenSim geometry), with a log line
    loaded = "femur"             # the bone the loads move; the others are held
    element_layers = 3           # quadratic wedges through each layer
    reach_mm = 5.0               # optional: cut each layer to the faces within this of its contact partners
    approach_fraction = 0.05     # optional: a force instant starts at the EF's pose at this fraction of the load
    load_increments = 4          # optional: of the force step
    start = "placed"             # optional: the loaded bone translated to that pose in the deck (one step), or
                                 # "approach_step" (a displacement-controlled step there first; slower)

    [[bones.femur.layers]]
    name = "femoral_cartilage"
    surface = "label1.ply"       # an open articular surface, or a closed cartilage volume with bone_surface
    bone_surface = "label5.ply"  # per-face thickness from the bone (or thickness_mm = 2.0, uniform; or, for a
                                 # closed meniscus, articular_facing = [0, 0, 1]: its faces within 70° of that
                                 # direction, their height above its other faces as thickness)
    material = { law = "linear", E = 10.0, nu = 0.45 }

    [bones.femur]
    reference_mm = [0.0, 0.0, 30.0]  # optional: the point loads, moments and rotations refer to

    [[bones.femur.strata]]       # optional: elastic bone under every layer of the bone (else rigid)
    name = "subchondral_plate"
    thickness_mm = 0.5
    material = { law = "linear", E = 2000.0, nu = 0.3 }

    [[contacts]]
    slave = "tibial_cartilage"
    master = "femoral_cartilage"

    [[ligaments]]
    name = "MCL"
    bone_a = "femur"
    point_a_mm = [10.0, 40.0, 20.0]
    bone_b = "tibia"
    point_b_mm = [5.0, 42.0, -40.0]
    stiffness_N = 2750.0         # Blankevoort's k, N per unit strain (or force_elongation = { elongation_mm =
    reference_strain = 0.03      #   [...], force_N = [...] } beyond the slack length); strain as built, or slack_mm

    [[tendons]]                  # optional: a tendon pulling the loaded bone (tension given per instant)
    name = "patellar_tendon"
    insertion_mm = [0.0, 35.0, -30.0]  # on the loaded bone, as built
    toward_mm = [0.0, 40.0, 20.0]      # its origin or the last pulley it wraps over (fixed)

    [[instants]]
    name = "1 BW"
    force_N = [0.0, 0.0, -686.5]
    free = ["z"]                 # free translations (default x, y, z)
    free_rotations = ["y"]       # optional, about the reference point (else rotations are held) …
    moment_Nmm = [0.0, 5000.0, 0.0]  # … and the moment on them (or displacement_mm = [...] instead of a force)
    tendon_force_N = { patellar_tendon = 300.0 }  # optional tensions (N); force_N may then be left out

    [[regions]]                  # optional: a named part of a slave layer, one side of a plane
    name = "anterior"
    layer = "tibial_cartilage"
    point_mm = [0.0, 0.0, 0.0]
    normal = [0.0, -1.0, 0.0]
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from articular.errors import InputError

log = logging.getLogger(__name__)

_JOINT_KEYS = {"name", "mesh_units", "loaded", "element_layers", "nlgeom", "load_increments", "reach_mm",
               "approach_fraction", "start"}
_LAYER_KEYS = {"name", "surface", "bone_surface", "thickness_mm", "articular_facing", "material", "decimate_to_faces",
               "element_layers"}
_STRATUM_KEYS = {"name", "thickness_mm", "material", "elements"}
_LIGAMENT_KEYS = {"name", "bone_a", "point_a_mm", "bone_b", "point_b_mm", "stiffness_N", "slack_mm",
                  "reference_strain", "transition_strain", "force_elongation"}
_INSTANT_KEYS = {"name", "force_N", "displacement_mm", "free", "moment_Nmm", "free_rotations", "tendon_force_N"}
_TENDON_KEYS = {"name", "bone", "insertion_mm", "toward_mm"}
_TOP_KEYS = {"joint", "bones", "contacts", "ligaments", "tendons", "instants", "regions"}
#: Bounds that catch a wrong unit or a typo rather than any joint's real value.
MAX_FORCE_N = 1e5
MAX_THICKNESS_MM = 50.0
MAX_ELEMENT_LAYERS = 20
#: Names the deck gives its own sets (with the part's name in front): a layer or stratum may not take them.
RESERVED_NAMES = {"n", "rest", "bone", "articular", "subchondral", "cartilage", "nall", "spring", "reference",
                  "rotation", "contact"}
#: reach_mm keeps every connected piece of a cut layer with at least this fraction of the largest one's faces.
ISLAND_FRACTION = 0.1
#: A ligament end farther than this from its bone's layers (as cut by reach_mm) is "off the bone".
LIGAMENT_REACH_MM = 150.0
#: A tendon's line from its insertion to its origin or pulley is shorter than this (mm).
TENDON_REACH_MM = 1000.0


def _unknown(table: dict, allowed: set, where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise InputError(f"{where}: unknown key(s) {extra}; expected some of {sorted(allowed)} — check the spelling")


def _table(t, allowed: set, required: tuple, where: str) -> dict:
    """``t`` checked to be a table with only ``allowed`` keys and every ``required`` one."""
    if not isinstance(t, dict):
        raise InputError(f"{where}: expected a table")
    _unknown(t, allowed, where)
    for k in required:
        if k not in t:
            raise InputError(f"{where}: missing {k}")
    return t


def _number(v, where: str, *, positive: bool = False, integer: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise InputError(f"{where}: expected a finite number, got {v!r}")
    if integer and int(v) != v:
        raise InputError(f"{where}: expected a whole number, got {v!r}")
    if positive and not v > 0:
        raise InputError(f"{where}: must be > 0, got {v!r}")
    return float(v)


def _count(v, where: str) -> int:
    n = int(_number(v, where, positive=True, integer=True))
    if n > MAX_ELEMENT_LAYERS:
        raise InputError(f"{where}: at most {MAX_ELEMENT_LAYERS} wedges through a layer, got {n}")
    return n


def _curve(t, where: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A measured force–elongation curve: elongations beyond the slack length increasing strictly from 0 (mm),
    forces from 0, never decreasing (N)."""
    _table(t, {"elongation_mm", "force_N", "source"}, ("elongation_mm", "force_N"), where)
    e, f = t["elongation_mm"], t["force_N"]
    if not (isinstance(e, list) and isinstance(f, list) and len(e) == len(f) >= 2):
        raise InputError(f"{where}: elongation_mm and force_N must be lists of the same length, two or more points")
    e = [_number(x, f"{where}.elongation_mm[{i}]") for i, x in enumerate(e)]
    f = [_number(x, f"{where}.force_N[{i}]") for i, x in enumerate(f)]
    if e[0] != 0.0 or f[0] != 0.0 or np.any(np.diff(e) <= 0) or np.any(np.diff(f) < 0) or not f[-1] > f[-2]:
        raise InputError(f"{where}: the curve must start at (0 mm, 0 N) — elongation is beyond the slack length — with "
                         "elongations increasing strictly, forces never decreasing and its last segment rising (it is "
                         "continued with that slope)")
    return tuple(e), tuple(f)


def _vector(v, where: str) -> np.ndarray:
    if not isinstance(v, list) or len(v) != 3:
        raise InputError(f"{where}: expected a list of three numbers [x, y, z], got {v!r}")
    return np.array([_number(x, f"{where}[{i}]") for i, x in enumerate(v)])


def _name(v, where: str) -> str:
    if not isinstance(v, str) or not v or not v.replace("_", "").isalnum() or "__" in v:
        raise InputError(f"{where}: a name of letters, digits and single underscores (it names CalculiX sets), "
                         f"got {v!r}")
    return v


def _path(base: Path, v, where: str) -> Path:
    if not isinstance(v, str) or not v:
        raise InputError(f"{where}: expected a file name (relative to the joint file), got {v!r}")
    p = Path(v) if Path(v).is_absolute() else base / v
    if not p.is_file():
        raise InputError(f"{where}: no such file {p}")
    return p


def _material(v, where: str):
    from articular.fe.materials import material_from_dict

    if not isinstance(v, dict) or "law" not in v:
        raise InputError(f"{where}: expected a table {{ law = \"linear\", E = 10.0, nu = 0.45 }} (MPa), got {v!r}")
    consts = {k: x for k, x in v.items() if k != "law"}
    law = material_from_dict(v["law"], consts, where=where)
    if not hasattr(law, "calculix_material"):
        raise InputError(f"{where}: law {v['law']!r} has no CalculiX card")
    return law


def _read(path: Path, units: str, where: str, name: str | None = None):
    """A mesh in mm; a size that contradicts ``mesh_units`` names the joint file's key, not a CLI option."""
    from articular.errors import UnitsError
    from articular.io.surfaces import read_surface

    try:
        return read_surface(path, units=units, name=name)
    except UnitsError as exc:
        msg = str(exc).split(" It looks like", 1)[0]
        raise InputError(f"{where}: {msg}; set mesh_units = \"{'m' if units == 'mm' else 'mm'}\" in [joint] if "
                         "that is its unit") from None


def _layer(t: dict, base: Path, units: str, where: str):
    from articular.fe.solid3d.joint import Layer
    from articular.geometry.cartilage import split_layers, thickness_from_surface

    _table(t, _LAYER_KEYS, ("name",), where)
    name = _name(t.get("name"), f"{where}.name")
    where = f"{where} ({name})"
    _table(t, _LAYER_KEYS, ("surface", "material"), where)
    law = _material(t["material"], f"{where}.material")
    surface = _read(_path(base, t["surface"], f"{where}.surface"), units, where, name=name)
    if "decimate_to_faces" in t:
        from articular.geometry.segmentation import decimate_closed
        from articular.geometry.surface import Surface

        n = int(_number(t["decimate_to_faces"], f"{where}.decimate_to_faces", positive=True, integer=True))
        if not surface.is_closed:
            raise InputError(f"{where}.decimate_to_faces: decimates closed cartilage volumes only; {t['surface']} is "
                             "an open surface — decimate it before")
        v, f = decimate_closed(surface.vertices, surface.faces, n, name=str(t["surface"]))
        surface = Surface(v, f, name=name)
    given = [k for k in ("thickness_mm", "bone_surface", "articular_facing") if k in t]
    if len(given) != 1:
        raise InputError(f"{where}: give exactly one of thickness_mm (uniform, mm), bone_surface (per-face thickness "
                         "from the bone under it) and articular_facing (a closed meniscus: its faces facing that "
                         f"direction, its height below them as thickness){'; got ' + ', '.join(given) if given else ''}")
    if "articular_facing" in t:
        from articular.geometry.knee import MENISCUS_TOP_MAX_ANGLE_DEG, meniscus_top

        up = _vector(t["articular_facing"], f"{where}.articular_facing")
        if not np.linalg.norm(up) > 0:
            raise InputError(f"{where}.articular_facing: a direction (toward the partner bone), not [0, 0, 0]")
        if not surface.is_closed:
            raise InputError(f"{where}.articular_facing: {t['surface']} must be a closed volume (a meniscus), whose "
                             "faces facing the partner are split off its base")
        up = up / np.linalg.norm(up)
        try:
            # heights clamped as cartilage's (geometry.cartilage: 0.1–10 mm; a ray leaving the rim obliquely runs
            # along the meniscus, 19 mm on the MRI knee's) and counted in the source below, as `articular gait` does
            top, th = meniscus_top(surface, up)
            # the FE's columns run straight down to the base (along the normals of a sloped, rough top they cross)
            _, column = meniscus_top(surface, up, vertical=True)
        except InputError as exc:
            raise InputError(f"{where}.articular_facing: {exc}") from None
        surface = top
        thickness = np.asarray(th.thickness_mm, float)
        extrusion = (-up, np.asarray(column.thickness_mm, float))
        source = (f"the closed volume's faces within {MENISCUS_TOP_MAX_ANGLE_DEG:g}° of {up.tolist()}, their height "
                  "above its other faces as thickness")
        if th.n_clamped:
            source += f"; {th.n_clamped} faces' heights clamped to [{th.min_mm:g}, {th.max_mm:g}] mm"
        source += "; the FE's columns straight down, along −articular_facing"
        missing = int(np.count_nonzero(th.missing))
        if missing:
            source += f"; {missing} faces without a base below took their neighbours' thickness"
    elif "bone_surface" in t:
        bone = _read(_path(base, t["bone_surface"], f"{where}.bone_surface"), units, where)
        source = f"thickness from {t['bone_surface']}"
        if surface.is_closed:
            surface = split_layers(surface, bone).articular
            source += " (articular side split from the closed volume)"
        th = thickness_from_surface(surface, bone)
        thickness = np.asarray(th.thickness_mm, float)
        if th.n_clamped:
            source += f"; {th.n_clamped} faces' thickness clamped to [{th.min_mm:g}, {th.max_mm:g}] mm"
        missing = int(np.count_nonzero(th.missing))
        if missing:
            source += f"; {missing} faces without a bone below took their neighbours' thickness"
    else:
        if surface.is_closed:
            raise InputError(f"{where}: {t['surface']} is a closed volume; give bone_surface to split off its articular "
                             "side (or the open articular surface itself)")
        th = _number(t["thickness_mm"], f"{where}.thickness_mm", positive=True)
        if th > MAX_THICKNESS_MM:
            raise InputError(f"{where}.thickness_mm: {th:g} mm is thicker than any cartilage or insert "
                             f"({MAX_THICKNESS_MM:g} mm); is it in mm?")
        thickness = np.full(surface.n_faces, th)
        source = f"uniform {float(thickness[0]):g} mm"
    files = [str(_path(base, t[k], k)) for k in ("surface", "bone_surface") if k in t]
    n = _count(t["element_layers"], f"{where}.element_layers") if "element_layers" in t else None
    direction, column = extrusion if "articular_facing" in t else (None, None)
    return Layer(name, surface, thickness, law, source=f"{t['surface']}: {source}", element_layers=n,
                 extrusion_direction=direction, column_mm=column), files


def _tendons(items, loaded: str, bone_points: dict, src: str) -> dict:
    """The ``[[tendons]]`` tables: each on the loaded bone, its insertion on that bone, its line of some length."""
    from articular.fe.solid3d.joint import Tendon

    if not isinstance(items, list):
        raise InputError(f"{src} tendons: write each tendon as a [[tendons]] table")
    out: dict = {}
    for i, tt in enumerate(items):
        w = f"{src} tendons[{i}]"
        _table(tt, _TENDON_KEYS, ("name", "bone", "insertion_mm", "toward_mm"), w)
        name = tt["name"]
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"{w}.name: a name for the tendon, e.g. \"FDP\"")
        if name.casefold() in {n.casefold() for n in out}:
            raise InputError(f"{w}.name: two tendons are called {name!r} (ignoring case)")
        if tt["bone"] != loaded:
            raise InputError(f"{w}.bone: a tendon pulls the loaded bone {loaded!r}, got {tt['bone']!r} (on a held "
                             "bone its pull would only change that bone's support reaction)")
        x = _vector(tt["insertion_mm"], f"{w}.insertion_mm")
        d = float(np.min(np.linalg.norm(np.vstack(bone_points[loaded]) - x, axis=1)))
        if d > LIGAMENT_REACH_MM:
            raise InputError(f"{w}.insertion_mm: {d:.0f} mm from bone {loaded!r}'s layers (more than "
                             f"{LIGAMENT_REACH_MM:g} mm): off the bone — is it in the meshes' frame and units (mm)?")
        toward = _vector(tt["toward_mm"], f"{w}.toward_mm")
        with np.errstate(over="ignore"):          # a point far out of any frame: refused below, not warned
            length = float(np.linalg.norm(toward - x))
        if not length > 1.0:
            raise InputError(f"{w}.toward_mm: within 1 mm of the insertion; give the tendon's origin or the pulley it "
                             "leaves the bone toward, which sets its line of pull")
        if not length <= TENDON_REACH_MM:
            raise InputError(f"{w}.toward_mm: {length:.3g} mm from the insertion (more than {TENDON_REACH_MM:g} mm, "
                             "longer than any tendon's line): is it in the meshes' frame and in mm?")
        out[name] = Tendon(name, x, toward)
    return out


def _tendon_forces(table, tendons: dict, where: str) -> tuple[tuple[str, float], ...]:
    """An instant's ``tendon_force_N = { name = N, … }``: named tendons, tensions ≥ 0 within :data:`MAX_FORCE_N`."""
    if not isinstance(table, dict):
        raise InputError(f"{where}: a table of tensions, e.g. {{ FDP = 30.0 }} (N)")
    out = []
    for name, t in table.items():
        if name not in tendons:
            raise InputError(f"{where}: no tendon {name!r}; [[tendons]] names {sorted(tendons)}")
        t = _number(t, f"{where}.{name}")
        if t < 0:
            raise InputError(f"{where}.{name}: a tendon pulls: its tension is ≥ 0 N, got {t}")
        if t > MAX_FORCE_N:
            raise InputError(f"{where}.{name}: {t:.3g} N is beyond any tendon's tension ({MAX_FORCE_N:g} N); is it in N?")
        out.append((name, t))
    return tuple(out)


def _check_names(src: str, bones: list[str], owner: dict[str, str], strata: dict[str, list[str]],
                 ligaments: list[str]) -> None:
    """Names become CalculiX set names joined by ``_`` and compared ignoring case: each must be unique among all
    bones, layers, strata and ligaments, none a name the deck uses itself, no bone a prefix of another's, and no
    layer or stratum may end in ``_<digits>`` (the deck numbers its orientation groups so)."""
    import re

    seen: dict[str, str] = {}
    every = ([("bone", b) for b in bones] + [("layer", n) for n in owner] +
             [("stratum", n) for ns in strata.values() for n in ns] + [("ligament", n) for n in ligaments])
    for kind, name in every:
        key = name.lower()
        if key in seen:
            raise InputError(f"{src}: {kind} {name!r} has the name of {seen[key]} (names are compared ignoring case: "
                             "they name CalculiX sets); rename one")
        seen[key] = f"{kind} {name!r}"
        if kind in ("layer", "stratum") and (key in RESERVED_NAMES or re.search(r"_\d+$", name)):
            raise InputError(f"{src}: {kind} name {name!r} is taken by the deck's own sets (or ends in _<digits>, "
                             "which it numbers its orientations with); rename it")
        if kind == "bone" and key in RESERVED_NAMES:
            raise InputError(f"{src}: bone name {name!r} is taken by the deck's own sets; rename it")
    for a in bones:
        for b in bones:
            if a != b and b.lower().startswith(a.lower() + "_"):
                raise InputError(f"{src}: bone {b!r} starts with bone {a!r} and '_': their CalculiX sets could clash; "
                                 "rename one")


def _crop(layers: dict, contacts, reach_mm: float, source: str) -> dict:
    """Each layer cut to its faces within ``reach_mm`` of the layers it is paired with (pieces smaller than
    :data:`ISLAND_FRACTION` of the largest dropped)."""
    from dataclasses import replace

    from scipy.spatial import cKDTree

    from articular.geometry.segmentation import connected_face_components

    partners: dict[str, set] = {}
    for c in contacts:
        partners.setdefault(c.slave, set()).add(c.master)
        partners.setdefault(c.master, set()).add(c.slave)
    out = {}
    for name, lay in layers.items():
        if name not in partners:
            out[name] = lay
            continue
        pts = np.vstack([layers[p].surface.vertices for p in partners[name]])
        near = cKDTree(pts).query(lay.surface.centroids)[0] <= reach_mm
        if near.sum() < 10:
            raise InputError(f"{source}: layer {name!r} has {int(near.sum())} faces within reach_mm = {reach_mm} of "
                             f"{sorted(partners[name])}; are the meshes in the same frame (and units)?")
        sub = lay.surface.submesh(near)
        comp = connected_face_components(sub.faces)
        sizes = np.bincount(comp)
        keep = sizes[comp] >= ISLAND_FRACTION * sizes.max()       # both condyles of an implant, not crumbs
        out[name] = replace(lay, surface=sub.submesh(keep, name=name), thickness_mm=lay.thickness_mm[near][keep],
                            column_mm=None if lay.column_mm is None else np.asarray(lay.column_mm)[near][keep],
                            source=lay.source + f"; cut to {int(keep.sum())} of {lay.surface.n_faces} faces within "
                                                f"{reach_mm:g} mm of {'/'.join(sorted(partners[name]))}")
    return out


def read_joint(path: str | Path, data: dict | None = None):
    """The :class:`~articular.fe.solid3d.joint.Joint` of a joint file (module docstring).

    ``data``: the file's tables as already parsed (and edited: a calibration's trial constants) instead of the
    file's own; meshes are still found relative to ``path`` and messages name it.

    Raises
    ------
    InputError
        A missing or unreadable file or mesh, an unknown key, a wrong type, a name used twice, a contact
        or ligament naming a missing layer or bone, a ligament end off its bone, a load on no bone.
    """
    from articular.fe.solid3d.joint import APPROACH_FRACTION, Bone, Contact, Joint, Ligament, LoadInstant, Region, Stratum
    from articular.fe.solid3d.start_pose import START_MODES
    from articular.io.toml_files import read_toml
    from articular.musculoskeletal.ligament_law import slack_length

    path = Path(path)
    data = read_toml(path, "joint file") if data is None else data
    src = str(path)
    base = path.parent
    _unknown(data, _TOP_KEYS, src)
    jt = data.get("joint")
    if not isinstance(jt, dict):
        raise InputError(f"{src}: needs a [joint] table (name, loaded, …)")
    _unknown(jt, _JOINT_KEYS, f"{src} [joint]")
    units = jt.get("mesh_units", "mm")
    if units not in ("mm", "m"):
        raise InputError(f"{src} [joint].mesh_units: \"mm\" or \"m\", got {units!r}")
    bones_t = data.get("bones")
    if not isinstance(bones_t, dict) or len(bones_t) < 2:
        raise InputError(f"{src}: needs two or more [bones.<name>] tables, each with [[bones.<name>.layers]]")
    layers: dict = {}
    facing: dict = {}
    mesh_files: list[str] = []
    owner: dict[str, str] = {}
    strata: dict[str, tuple] = {}
    refs: dict[str, np.ndarray | None] = {}
    bone_points: dict[str, list[np.ndarray]] = {}
    for bname, bt in bones_t.items():
        _name(bname, f"{src} [bones.{bname}]")
        where = f"{src} [bones.{bname}]"
        _table(bt, {"layers", "strata", "reference_mm"}, (), where)
        lts = bt.get("layers")
        if not isinstance(lts, list) or not lts:
            raise InputError(f"{where}: needs one or more [[bones.{bname}.layers]] (cartilage, menisci, an insert)")
        for i, lt in enumerate(lts):
            lay, read = _layer(lt, base, units, f"{where} layers[{i}]")
            mesh_files += read
            if lay.name in layers:
                raise InputError(f"{where}: layer name {lay.name!r} is used twice")
            layers[lay.name] = lay
            owner[lay.name] = bname
            if "articular_facing" in lt:
                facing[lay.name] = (np.asarray(lt["articular_facing"], float), f"{where} layers[{i}] ({lay.name})")
        st = []
        for i, s in enumerate(bt.get("strata", [])):
            w = f"{where} strata[{i}]"
            _table(s, _STRATUM_KEYS, ("name", "thickness_mm", "material"), w)
            st.append(Stratum(_name(s["name"], f"{w}.name"), _number(s["thickness_mm"], f"{w}.thickness_mm", positive=True),
                              _material(s["material"], f"{w}.material"),
                              _count(s.get("elements", 1), f"{w}.elements")))
        strata[bname] = tuple(st)
        refs[bname] = _vector(bt["reference_mm"], f"{where}.reference_mm") if "reference_mm" in bt else None
    loaded = jt.get("loaded")
    if not isinstance(loaded, str) or loaded not in bones_t:
        raise InputError(f"{src} [joint].loaded: the bone the loads move, one of {sorted(bones_t)}; got {loaded!r}")
    contacts = []
    for i, ct in enumerate(data.get("contacts", [])):
        w = f"{src} contacts[{i}]"
        _table(ct, {"slave", "master", "friction"}, (), w)
        for k in ("slave", "master"):
            if not isinstance(ct.get(k), str) or ct.get(k) not in layers:
                raise InputError(f"{w}.{k}: one of the layers {sorted(layers)}, got {ct.get(k)!r}")
        if owner[ct["slave"]] == owner[ct["master"]]:
            raise InputError(f"{w}: {ct['slave']} and {ct['master']} are both on bone {owner[ct['slave']]!r}")
        if loaded not in (owner[ct["slave"]], owner[ct["master"]]):
            raise InputError(f"{w}: {ct['slave']} and {ct['master']} are on two held bones; only contacts of the loaded "
                             f"bone {loaded!r} carry load (both others stay where they are)")
        mu = _number(ct.get("friction", 0.0), f"{w}.friction")
        if not 0.0 <= mu < 1.0:
            raise InputError(f"{w}.friction: a Coulomb coefficient in [0, 1), got {mu}")
        contacts.append(Contact(ct["slave"], ct["master"], mu))
    if not contacts:
        raise InputError(f"{src}: needs one or more [[contacts]] (slave = layer, master = layer)")
    for name, (up, where) in facing.items():        # a meniscus' femoral side faces its partners
        for c in contacts:
            if name in (c.slave, c.master):
                other = layers[c.master if name == c.slave else c.slave].surface
                if (other.vertices.mean(axis=0) - layers[name].surface.vertices.mean(axis=0)) @ up < 0:
                    raise InputError(f"{where}.articular_facing: {up.tolist()} points away from its contact partner "
                                     f"{other.name or 'layer'}: give the direction toward it (e.g. superior for a "
                                     "meniscus under the femur)")
    if not any(loaded in (owner[c.slave], owner[c.master]) for c in contacts):
        raise InputError(f"{src}: no contact involves the loaded bone {loaded!r}; nothing can carry its load")
    if "reach_mm" in jt:
        layers = _crop(layers, contacts, _number(jt["reach_mm"], f"{src} [joint].reach_mm", positive=True), src)
    for name, lay in layers.items():
        bone_points.setdefault(owner[name], []).append(lay.surface.vertices)
    ligaments = []
    for i, lt in enumerate(data.get("ligaments", [])):
        w = f"{src} ligaments[{i}]"
        _table(lt, _LIGAMENT_KEYS, ("name", "bone_a", "point_a_mm", "bone_b", "point_b_mm"), w)
        if ("stiffness_N" in lt) == ("force_elongation" in lt):
            raise InputError(f"{w}: give exactly one of stiffness_N (Blankevoort's law, N per unit strain) and "
                             "force_elongation = { elongation_mm = [...], force_N = [...] } (a measured curve beyond the "
                             "slack length)")
        name = _name(lt["name"], f"{w}.name")
        ends = []
        for e in ("a", "b"):
            b = lt[f"bone_{e}"]
            if not isinstance(b, str) or b not in bones_t:
                raise InputError(f"{w}.bone_{e}: one of the bones {sorted(bones_t)}, got {b!r}")
            p = _vector(lt[f"point_{e}_mm"], f"{w}.point_{e}_mm")
            d = float(np.min(np.linalg.norm(np.vstack(bone_points[b]) - p, axis=1)))
            if d > LIGAMENT_REACH_MM:
                raise InputError(f"{w}.point_{e}_mm: {d:.0f} mm from bone {b!r}'s layers (more than "
                                 f"{LIGAMENT_REACH_MM:g} mm): off the bone — is it in the meshes' frame and units (mm)?")
            ends.append((b, p))
        if ends[0][0] == ends[1][0]:
            raise InputError(f"{w}: both ends on bone {ends[0][0]!r}; a ligament joins two bones")
        L = float(np.linalg.norm(ends[1][1] - ends[0][1]))
        if not L > 0:
            raise InputError(f"{w}: its two points coincide")
        if "force_elongation" in lt and "transition_strain" in lt:
            raise InputError(f"{w}: transition_strain belongs to Blankevoort's law; a force_elongation curve has its own "
                             "toe — leave it out")
        k = _number(lt["stiffness_N"], f"{w}.stiffness_N", positive=True) if "stiffness_N" in lt else None
        curve = _curve(lt["force_elongation"], f"{w}.force_elongation") if "force_elongation" in lt else (None, None)
        if ("slack_mm" in lt) == ("reference_strain" in lt):
            raise InputError(f"{w}: give exactly one of slack_mm and reference_strain (the strain as built)")
        if "slack_mm" in lt:
            slack = _number(lt["slack_mm"], f"{w}.slack_mm", positive=True)
        else:
            eps = _number(lt["reference_strain"], f"{w}.reference_strain")
            if not -0.5 < eps < 0.3:
                raise InputError(f"{w}.reference_strain: expected a strain between −0.5 and 0.3, got {eps}")
            slack = float(slack_length(L, eps))
        if L / slack - 1.0 > 0.3:
            raise InputError(f"{w}: strained {100 * (L / slack - 1):.0f} % as built, past any ligament's failure; "
                             "check slack_mm or the points")
        et = _number(lt.get("transition_strain", 0.06), f"{w}.transition_strain", positive=True)
        if not et < 0.5:
            raise InputError(f"{w}.transition_strain: a strain below 0.5 (Blankevoort's toe region ends near 0.06), "
                             f"got {et}")
        ligaments.append(Ligament(name, ends[0][0], ends[0][1], ends[1][0], ends[1][1], k, slack, et, *curve))
    tendons = _tendons(data.get("tendons", []), loaded, bone_points, src)
    instants = []
    for i, it in enumerate(data.get("instants", [])):
        w = f"{src} instants[{i}]"
        _table(it, _INSTANT_KEYS, (), w)
        name = it.get("name")
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"{w}.name: a name for the instant, e.g. \"1 BW\"")
        if "displacement_mm" in it and "free" in it:
            raise InputError(f"{w}: a displacement instant prescribes every translation; leave out free (its EF and "
                             "FE would treat a free direction differently)")
        free = it.get("free", ["x", "y", "z"] if "force_N" in it or "tendon_force_N" in it else [])
        if not isinstance(free, list) or not all(isinstance(a, str) for a in free) or not set(free) <= {"x", "y", "z"}:
            raise InputError(f"{w}.free: a list of the free translations among \"x\", \"y\", \"z\", got {free!r}")
        mask = tuple(a in free for a in "xyz")
        forced = "force_N" in it or "tendon_force_N" in it
        if forced == ("displacement_mm" in it):
            raise InputError(f"{w}: give exactly one of force_N (force control; with or without tendon_force_N) and "
                             "displacement_mm")
        if forced:
            f = _vector(it["force_N"], f"{w}.force_N") if "force_N" in it else np.zeros(3)
            pulls = _tendon_forces(it.get("tendon_force_N", {}), tendons, f"{w}.tendon_force_N")
            total = f + sum((t * tendons[n].direction for n, t in pulls), np.zeros(3))
            if not any(mask):
                raise InputError(f"{w}.free: a force needs at least one free translation")
            if np.linalg.norm(total[list(mask)]) == 0:
                raise InputError(f"{w}: the load (force_N and the tendons) has no component along a free translation "
                                 f"({free}); nothing loads the joint")
            held = [a for a, m_, v in zip("xyz", mask, f) if not m_ and v != 0]
            if held:
                raise InputError(f"{w}.force_N: a component along the held translation(s) {held} would go to the support "
                                 "unseen; free them in free or set those components to 0")
            if np.linalg.norm(f) > MAX_FORCE_N:
                raise InputError(f"{w}.force_N: {np.linalg.norm(f):.3g} N is beyond any joint's load ({MAX_FORCE_N:g} N); "
                                 "is it in N?")
            rot = it.get("free_rotations", [])
            if not isinstance(rot, list) or not all(isinstance(a, str) for a in rot) or not set(rot) <= {"x", "y", "z"}:
                raise InputError(f"{w}.free_rotations: a list of the free rotations (about the loaded bone's reference "
                                 f"point) among \"x\", \"y\", \"z\", got {rot!r}")
            rmask = tuple(a in rot for a in "xyz")
            m = _vector(it["moment_Nmm"], f"{w}.moment_Nmm") if "moment_Nmm" in it else np.zeros(3)
            if np.any(m[~np.array(rmask)] != 0):
                raise InputError(f"{w}.moment_Nmm: a moment about a held rotation does nothing (rotations held but "
                                 f"{rot}); free that rotation in free_rotations or drop the component")
            instants.append(LoadInstant(name, tuple(float(x) for x in f), None, mask, tuple(float(x) for x in m), rmask,
                                        pulls))
        else:
            if "moment_Nmm" in it or "free_rotations" in it:
                raise InputError(f"{w}: moment_Nmm and free_rotations go with force_N (a force instant)")
            d = _vector(it["displacement_mm"], f"{w}.displacement_mm")
            if not np.any(d != 0):
                raise InputError(f"{w}.displacement_mm: [0, 0, 0] moves nothing; give the displacement that presses "
                                 "the loaded bone into its partner (mm)")
            instants.append(LoadInstant(name, None, tuple(None if m else float(x) for m, x in zip(mask, d)), mask))
    if not instants:
        raise InputError(f"{src}: needs one or more [[instants]] (name, force_N or displacement_mm)")
    if len({i.name for i in instants}) != len(instants):
        raise InputError(f"{src}: instant names must differ")
    regions = []
    slaves = {c.slave for c in contacts}
    for i, rt in enumerate(data.get("regions", [])):
        w = f"{src} regions[{i}]"
        _table(rt, {"name", "layer", "point_mm", "normal"}, ("name", "layer", "point_mm", "normal"), w)
        if not isinstance(rt["name"], str) or not rt["name"].strip():
            raise InputError(f"{w}.name: a name for the region, e.g. \"medial\"")
        if not isinstance(rt["layer"], str) or rt["layer"] not in slaves:
            raise InputError(f"{w}.layer: one of the contacts' slave layers (their pressure is read out) "
                             f"{sorted(slaves)}, got {rt['layer']!r}")
        n = _vector(rt["normal"], f"{w}.normal")
        if np.linalg.norm(n) == 0:
            raise InputError(f"{w}.normal: a direction, not [0, 0, 0]")
        reg = Region(rt["name"], rt["layer"], _vector(rt["point_mm"], f"{w}.point_mm"), n / np.linalg.norm(n))
        _, lay = (None, layers[reg.layer])
        if not reg.mask(lay.surface.centroids).any():
            raise InputError(f"{w}: no face of {reg.layer} lies on the normal's side of the plane; check point_mm and "
                             "normal (the joint's frame, mm)")
        regions.append(reg)
    if len({(r.layer, r.name) for r in regions}) != len(regions):
        raise InputError(f"{src}: two regions of one layer share a name")
    _check_names(src, list(bones_t), owner, {b: [st.name for st in strata[b]] for b in bones_t},
                 [lg.name for lg in ligaments])
    bones = tuple(Bone(b, tuple(layers[n] for n in layers if owner[n] == b), strata[b], refs[b]) for b in bones_t)
    el = _count(jt.get("element_layers", 3), f"{src} [joint].element_layers")
    inc = int(_number(jt.get("load_increments", 4), f"{src} [joint].load_increments", positive=True, integer=True))
    af = _number(jt.get("approach_fraction", APPROACH_FRACTION), f"{src} [joint].approach_fraction", positive=True)
    if not 0.01 <= af <= 1.0:
        raise InputError(f"{src} [joint].approach_fraction: a fraction of the load in [0.01, 1] (below, the approach "
                         f"stops at the bare touching gap, where CalculiX cannot start), got {af}")
    start = jt.get("start", "placed")
    if start not in START_MODES:
        raise InputError(f"{src} [joint].start: \"placed\" (the loaded bone put at the EF's pose, one force step) or "
                         f"\"approach_step\" (a displacement-controlled step to that pose first), got {start!r}")
    nl = jt.get("nlgeom", False)
    if not isinstance(nl, bool):
        raise InputError(f"{src} [joint].nlgeom: true or false, got {nl!r}")
    return Joint(str(jt.get("name", path.stem)), bones, tuple(contacts), loaded, tuple(instants), tuple(ligaments),
                 element_layers=el, nlgeom=nl, load_increments=inc, approach_fraction=af, start=start, regions=tuple(regions),
                 tendons=tuple(tendons.values()), source=src,
                 notes={"layers": {n: lay.source for n, lay in layers.items()}, "mesh_units": units,
                        "mesh_files": sorted(set(mesh_files))})
