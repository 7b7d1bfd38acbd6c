"""One self-contained HTML report of a results folder: summary, provenance, figures, tables, 3-D view.

:func:`write_html_report` reads what a pipeline wrote into a folder — ``summary.json`` (or
``result.json`` / ``convergence.json``), PNG figures, CSV tables, VTP surfaces and ParaView
``.pvd`` series — and writes ``report.html``: one file, no network access needed to open it
(styles, script, data and pictures are inlined), to read, archive or send to a colleague.

The 3-D view draws the per-face field (pressure, thickness, …) of every surface on a 2-D
canvas, painter's algorithm with flat shading, so it needs no GPU or WebGL: drag to rotate,
wheel to zoom, click a face to read its value, step or play through the frames of a motion.
Per-face values are stored as 16-bit integers of the field's range [min(0, min), max(0, max)]
(resolution 1/65534 of it, far below the EF model's own accuracy); the colour map is matplotlib's ``inferno``,
as in the PNG maps, with faces at exactly 0 (no contact) in grey; a field with negative values
(a stress component) is drawn with ``coolwarm`` centred on 0 instead.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from articular.errors import InputError

#: Summary files, in the order they are looked for.
SUMMARY_FILES = ("summary.json", "result.json", "convergence.json", "report.json")
#: Most frames of a motion embedded in the 3-D view (evenly subsampled beyond).
MAX_FRAMES = 30
#: CSV tables larger than this are linked by name only.
MAX_TABLE_BYTES = 2_000_000
#: Rows of a CSV shown in the page (all rows stay downloadable from the embedded file).
MAX_TABLE_ROWS = 400
_NAN_CODE = 65535
_UNITS = (("_MPa_s", "MPa·s"), ("_MPa", "MPa"), ("_mm2", "mm²"), ("_mm3", "mm³"), ("_Nmm", "N·mm"), ("_N", "N"),
          ("_BW", "BW"), ("_percent", "%"), ("_mm", "mm"), ("_deg", "°"), ("_ms", "ms"), ("_s", "s"), ("_kg", "kg"),
          ("_Hz", "Hz"))


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def _unit_of(key: str) -> str:
    for suffix, unit in _UNITS:
        if key.endswith(suffix) or f"{suffix}." in key:
            return unit
    return ""


def _fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return "–" if v is None else str(v).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "–" if not math.isfinite(float(v)) else format(float(v), ".6g")
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    return str(v)


def summary_rows(summary: dict[str, Any], *, skip=("files", "provenance")) -> list[tuple[str, str, str]]:
    """Flatten a summary into ``(dotted key, formatted value, unit)`` rows.

    Lists of up to 8 scalars stay in one cell; longer lists and lists of records are left to
    the tables; values are formatted with 6 significant digits.
    """
    rows: list[tuple[str, str, str]] = []

    def walk(prefix: str, obj: Any) -> None:
        if isinstance(obj, dict):
            for k, v in obj.items():
                if prefix == "" and k in skip:
                    continue
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(obj, (list, tuple)):
            if len(obj) <= 8 and all(not isinstance(x, (dict, list, tuple)) for x in obj):
                rows.append((prefix, _fmt(obj), _unit_of(prefix)))
        else:
            rows.append((prefix, _fmt(obj), _unit_of(prefix)))

    walk("", summary)
    return rows


def _quantised(values: np.ndarray, vmin: float, vmax: float) -> str:
    """uint16 codes of ``values`` on [vmin, vmax] (0 … 65534); 65535 marks NaN / inf."""
    v = np.asarray(values, float)
    q = np.full(v.shape, _NAN_CODE, np.uint16)
    ok = np.isfinite(v)
    span = vmax - vmin if vmax > vmin else 1.0
    q[ok] = np.clip(np.rint((v[ok] - vmin) / span * 65534.0), 0, 65534).astype(np.uint16)
    return _b64(q)


def _packed_vertices(vertices: np.ndarray) -> dict[str, Any]:
    """Vertices as uint16 in their bounding box (resolution: box / 65535, ≈ 1 µm for 60 mm)."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    step = np.where(hi > lo, (hi - lo) / 65535.0, 1.0)
    q = np.rint((vertices - lo) / step).astype(np.uint16)
    return {"v": _b64(q), "origin": lo.tolist(), "step": step.tolist()}


def _scene(folder: Path) -> dict[str, Any] | None:
    """Surfaces and their per-face fields: a motion from ``*.pvd`` series, else the VTP files."""
    from articular.io.surfaces import read_pvd, read_vtp_fields

    series = sorted(folder.glob("*.pvd"))
    groups: list[tuple[str, list[tuple[float, Path]]]] = []
    if series:
        groups = [(p.stem.replace("_series", ""), read_pvd(p)) for p in series]
        root = folder.resolve()
        for pvd, (_, entries) in zip(series, groups):
            outside = [str(f) for _, f in entries if root not in f.resolve().parents]
            if outside:
                raise InputError(f"{pvd}: lists files outside the results folder ({outside[0]}"
                                 f"{' …' if len(outside) > 1 else ''}); a report embeds only the folder's own results")
        n = min(len(g) for _, g in groups)
        groups = [(name, g[:n]) for name, g in groups]
    else:
        vtps = sorted(folder.glob("*.vtp"))
        groups = [(p.stem, [(math.nan, p)]) for p in vtps]
    if not groups:
        return None
    n_frames = len(groups[0][1])
    keep = np.unique(np.linspace(0, n_frames - 1, min(n_frames, MAX_FRAMES)).round().astype(int))
    surfaces, common = [], None
    for name, entries in groups:
        geoms: list[dict[str, Any]] = []
        faces: list[np.ndarray] = []
        frame_geom: list[int] = []
        fields: dict[str, list[np.ndarray]] = {}
        last_vertices = None
        for k in keep:
            surf, f = read_vtp_fields(entries[k][1])
            if not faces or not np.array_equal(surf.faces, faces[-1]):
                faces.append(surf.faces)
                last_vertices = None
            if last_vertices is None or surf.vertices.shape != last_vertices.shape or \
                    not np.allclose(surf.vertices, last_vertices, atol=1e-6):
                geoms.append({**_packed_vertices(surf.vertices), "faces": len(faces) - 1})
                last_vertices = surf.vertices
            frame_geom.append(len(geoms) - 1)
            for key, val in f.items():
                if val.ndim == 1 and val.size == surf.n_faces:
                    fields.setdefault(key, []).append(val)
        usable = {k: v for k, v in fields.items() if len(v) == len(keep)}
        common = set(usable) if common is None else common & set(usable)
        surfaces.append({"name": name, "n_faces": int(surf.n_faces), "geoms": geoms, "frame_geom": frame_geom,
                         "faces": [_b64(fc.astype(np.uint32)) for fc in faces], "raw": usable})
    if not common:
        return None
    order = [f for f in ("pressure_MPa", "pressure_time_integral_MPa_s", "depth_mm", "thickness_mm") if f in common]
    order += sorted(common - set(order))
    vmin, vmax = {}, {}
    for f in order:  # one range per field, over every surface and frame, always holding 0
        vmax[f] = max(float(np.max(a[np.isfinite(a)], initial=0.0)) for s in surfaces for a in s["raw"][f])
        vmin[f] = min(float(np.min(a[np.isfinite(a)], initial=0.0)) for s in surfaces for a in s["raw"][f])
    for s in surfaces:
        raw = s.pop("raw")
        s["fields"] = {f: [_quantised(a, vmin[f], vmax[f]) for a in raw[f]] for f in order}
    times = [float(groups[0][1][k][0]) for k in keep]
    return {"surfaces": surfaces, "fields": order, "vmin": vmin, "vmax": vmax, "units": {f: _unit_of(f) for f in order},
            "times": [t if math.isfinite(t) else None for t in times], "n_frames": int(len(keep)),
            "frames_in_files": int(n_frames)}


def _colormap(name: str = "inferno") -> list[list[int]]:
    from matplotlib import colormaps

    return (np.asarray(colormaps[name](np.linspace(0, 1, 256)))[:, :3] * 255).round().astype(int).tolist()


def _tables(folder: Path) -> list[dict[str, Any]]:
    out = []
    for p in sorted(folder.glob("*.csv")):
        if p.stat().st_size > MAX_TABLE_BYTES:
            out.append({"name": p.name, "note": f"{p.stat().st_size / 1e6:.1f} MB: open the file itself",
                        "header": [], "rows": [], "n_rows": None, "data": None})
            continue
        text = p.read_text(errors="replace")
        lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
        rows = list(csv.reader(lines))
        header, body = (rows[0], rows[1:]) if rows else ([], [])
        out.append({"name": p.name, "header": header, "rows": body[:MAX_TABLE_ROWS], "n_rows": len(body),
                    "note": "" if len(body) <= MAX_TABLE_ROWS else f"first {MAX_TABLE_ROWS} of {len(body)} rows shown",
                    "data": base64.b64encode(text.encode()).decode("ascii")})
    return out


def _figures(folder: Path) -> list[dict[str, str]]:
    return [{"name": p.name, "png": base64.b64encode(p.read_bytes()).decode("ascii")} for p in sorted(folder.glob("*.png"))]


def write_html_report(results_dir: str | Path, *, out: str | Path | None = None, title: str | None = None) -> Path:
    """Write the self-contained HTML report of a results folder.

    Parameters
    ----------
    results_dir
        A folder written by ``articular example``, ``contact``, ``gait``, ``indent``,
        ``knee-variability`` or ``study report``.
    out
        The HTML file (default ``results_dir/report.html``).
    title
        Page title (default: from the summary, else the folder name).

    Returns
    -------
    Path
        The report.

    Raises
    ------
    InputError
        The folder does not exist or holds no results articular wrote.
    """
    folder = Path(results_dir).expanduser()
    if folder.is_file():
        raise InputError(f"{folder}: is a file; give the results folder (the --out of an articular run) that holds it")
    if not folder.is_dir():
        raise InputError(f"{folder}: no such results folder; give the --out folder of an articular run")
    source = next((folder / n for n in SUMMARY_FILES if (folder / n).is_file()), None)
    figures, tables = _figures(folder), _tables(folder)
    scene = _scene(folder)
    if source is None and not figures and not tables and scene is None:
        raise InputError(f"{folder}: holds none of {', '.join(SUMMARY_FILES)}, PNG, CSV or VTP results; "
                         "give the --out folder of an articular run")
    summary: dict[str, Any] = {}
    if source is not None:
        try:
            summary = json.loads(source.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{source}: not valid JSON ({exc}); was the run interrupted?") from None
    prov = summary.get("provenance") or {}
    name = title or str(summary.get("example") or prov.get("command") or folder.name)
    data = {
        "title": name,
        "folder": str(folder.resolve()),
        "summary_file": source.name if source else None,
        "summary": [list(r) for r in summary_rows(summary)] if isinstance(summary, dict) else [],
        "warnings": [str(w) for w in summary.get("warnings", [])] if isinstance(summary, dict) else [],
        "provenance": prov,
        "figures": figures,
        "tables": tables,
        "scene": scene,
        "colormap": _colormap("inferno"),  # fields ≥ 0 (pressure, depth, thickness), as the PNG maps
        "colormap_signed": _colormap("coolwarm"),  # fields of both signs, centred on 0
    }
    target = Path(out) if out is not None else folder / "report.html"
    from articular.io.tables import json_ready

    payload = json.dumps(json_ready(data), allow_nan=False, default=_json_default)
    # inside <script>: no '<', '>' or '&' at all (a '<!--<script' in a string would end the block)
    payload = payload.replace("&", "\\u0026").replace("<", "\\u003c").replace(">", "\\u003e")
    head, tail = _TEMPLATE.split("__DATA__")
    page = head.replace("__TITLE__", html.escape(name)) + payload + tail
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(page, encoding="utf-8")
    return target


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        v = o.item()
        return None if isinstance(v, float) and not math.isfinite(v) else v
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


_TEMPLATE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>__TITLE__ — articular report</title>
<style>
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1d232a;background:#fafafa}
header{background:#22313f;color:#fff;padding:14px 24px}header h1{margin:0;font-size:20px}
header p{margin:4px 0 0;color:#c9d3dc;font-size:12px}
main{max-width:1180px;margin:0 auto;padding:8px 24px 40px}
section{background:#fff;border:1px solid #dde2e6;border-radius:6px;margin:16px 0;padding:12px 16px}
h2{font-size:16px;margin:4px 0 10px}
table{border-collapse:collapse;font-size:12.5px}td,th{border-bottom:1px solid #eceff1;padding:3px 8px;text-align:left}
td.num{text-align:right;font-variant-numeric:tabular-nums}th{background:#f3f5f7;position:sticky;top:0}
.scroll{max-height:420px;overflow:auto;border:1px solid #eceff1}
.warn{background:#fff4e5;border-color:#f0c36d}
figure{display:inline-block;margin:6px;vertical-align:top;max-width:100%}figure img{max-width:100%;border:1px solid #eceff1}
figcaption{font-size:12px;color:#56606a}
#viewer{display:flex;gap:12px;flex-wrap:wrap}#canvas{border:1px solid #dde2e6;background:#fff;cursor:grab;touch-action:none}
#controls{min-width:240px;font-size:13px}#controls label{display:block;margin:6px 0}
#readout{font-family:ui-monospace,monospace;font-size:12.5px;white-space:pre;background:#f3f5f7;padding:6px;min-height:3.2em}
code{font-size:12px}
</style></head>
<body>
<header><h1 id="title"></h1><p id="subtitle"></p></header>
<main>
<section id="warnings-section" class="warn" hidden><h2>Warnings</h2><ul id="warnings"></ul></section>
<section id="summary-section"><h2>Summary</h2><div class="scroll"><table id="summary"><thead><tr><th>quantity</th><th>value</th><th>unit</th></tr></thead><tbody></tbody></table></div></section>
<section id="view-section"><h2>3-D view</h2><div id="viewer">
<canvas id="canvas" width="720" height="540"></canvas>
<div id="controls">
<label>field <select id="field"></select></label>
<div id="surface-toggles"></div>
<label>frame <input id="frame" type="range" min="0" max="0" value="0" step="1"> <span id="frame-label"></span></label>
<button id="prev" type="button">◀ previous</button> <button id="next" type="button">next ▶</button> <button id="play" type="button">play</button>
<label><input id="fixed-scale" type="checkbox" checked> colour scale fixed over frames</label>
<canvas id="colorbar" width="240" height="50"></canvas>
<p>Drag to rotate, wheel to zoom, click a face to read its value.</p>
<div id="readout">no face picked</div>
</div></div><p id="view-note"></p></section>
<section id="figures-section"><h2>Figures</h2><div id="figures"></div></section>
<section id="tables-section"><h2>Tables</h2><div id="tables"></div></section>
<section id="provenance-section"><h2>Provenance</h2><div class="scroll"><table id="provenance"><tbody></tbody></table></div></section>
</main>
<script id="report-data" type="application/json">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("report-data").textContent);
const $ = (id) => document.getElementById(id);
function el(tag, attrs, text) { const e = document.createElement(tag); for (const k in (attrs || {})) e.setAttribute(k, attrs[k]); if (text !== undefined) e.textContent = text; return e; }
function b64(s, T) { const bin = atob(s); const buf = new ArrayBuffer(bin.length); const u8 = new Uint8Array(buf); for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i); return new T(buf); }

$("title").textContent = D.title;
$("subtitle").textContent = "articular " + ((D.provenance || {}).articular_version || "") + " · " + D.folder + (D.summary_file ? " · " + D.summary_file : "");
if (D.warnings.length) { $("warnings-section").hidden = false; for (const w of D.warnings) $("warnings").appendChild(el("li", {}, w)); }
{ const tb = $("summary").tBodies[0];
  for (const [k, v, u] of D.summary) { const tr = el("tr", {"data-key": k}); tr.appendChild(el("td", {}, k)); tr.appendChild(el("td", {"class": "num"}, v)); tr.appendChild(el("td", {}, u)); tb.appendChild(tr); }
  if (!D.summary.length) $("summary-section").appendChild(el("p", {}, "no summary file in this folder")); }
{ const f = $("figures"); for (const fig of D.figures) { const fg = el("figure"); const img = el("img", {src: "data:image/png;base64," + fig.png, alt: fig.name}); fg.appendChild(img); fg.appendChild(el("figcaption", {}, fig.name)); f.appendChild(fg); }
  if (!D.figures.length) f.appendChild(el("p", {}, "no figures in this folder")); }
{ const host = $("tables");
  for (const t of D.tables) {
    const det = el("details"); const sum = el("summary", {}, t.name + (t.n_rows !== null ? "  (" + t.n_rows + " rows × " + t.header.length + " columns)" : ""));
    det.appendChild(sum);
    if (t.data) { const a = el("a", {href: "data:text/csv;base64," + t.data, download: t.name}, "download " + t.name); det.appendChild(el("p")).appendChild(a); }
    if (t.note) det.appendChild(el("p", {}, t.note));
    if (t.header.length) { const wrap = el("div", {"class": "scroll"}); const tab = el("table", {"data-name": t.name}); const hr = el("tr"); for (const h of t.header) hr.appendChild(el("th", {}, h)); tab.appendChild(el("thead")).appendChild(hr);
      const tb = el("tbody"); for (const r of t.rows) { const tr = el("tr"); for (const c of r) tr.appendChild(el("td", {"class": "num"}, c)); tb.appendChild(tr); } tab.appendChild(tb); wrap.appendChild(tab); det.appendChild(wrap); }
    host.appendChild(det); }
  if (!D.tables.length) host.appendChild(el("p", {}, "no tables in this folder")); }
{ const tb = $("provenance").tBodies[0];
  const add = (k, v) => { const tr = el("tr"); tr.appendChild(el("td", {}, k)); tr.appendChild(el("td", {}, v)); tb.appendChild(tr); };
  const P = D.provenance || {};
  for (const k of ["command", "created_utc", "articular_version", "python", "platform"]) if (P[k] !== undefined) add(k, String(P[k]));
  if (P.command_line) add("command line", P.command_line.join(" "));
  for (const [k, v] of Object.entries(P.engines || {})) add("engine " + k, v === null ? "not used / not installed" : String(v));
  for (const [k, v] of Object.entries(P.libraries || {})) add("library " + k, String(v));
  for (const [k, v] of Object.entries(P.inputs || {})) add("input " + k, v.path + "  (" + (v.bytes === null ? "missing" : v.bytes + " bytes, sha256 " + v.sha256) + ")");
  for (const [k, v] of Object.entries(P.parameters || {})) add("parameter " + k, typeof v === "object" ? JSON.stringify(v) : String(v));
  const wall = (D.summary || []).filter(r => r[0].startsWith("wall_s")); for (const r of wall) add("timing " + r[0], r[1] + " s");
  if (!tb.rows.length) add("provenance", "not recorded by this run"); }

// ------------------------------------------------------------------ 3-D view (canvas 2-D, painter's algorithm)
const V = (function () {
  const S = D.scene, canvas = $("canvas"), ctx = canvas.getContext("2d");
  const api = {ready: false, frame: 0, field: null, pick: null, value: null, setFrame: null, setField: null, lastPick: null};
  if (!S) { $("view-section").querySelector("#viewer").hidden = true; $("view-note").textContent = "no surface results (VTP) in this folder"; api.ready = true; return api; }
  const faceLists = Object.fromEntries(S.surfaces.map(s => [s.name, s.faces.map(x => b64(x, Uint32Array))]));
  const surfs = S.surfaces.map(s => ({name: s.name, n: s.n_faces, frameGeom: s.frame_geom,
    geoms: s.geoms.map(g => { const q = b64(g.v, Uint16Array), v = new Float32Array(q.length);
      for (let i = 0; i < q.length; i++) v[i] = g.origin[i % 3] + q[i] * g.step[i % 3];
      return {v: v, f: faceLists[s.name][g.faces]}; }),
    fields: Object.fromEntries(Object.entries(s.fields).map(([k, fr]) => [k, fr.map(x => b64(x, Uint16Array))]))}));
  const cmap = D.colormap;
  let field = S.fields[0], frame = 0, yaw = 0.6, pitch = -0.35, zoom = 1.0, fixed = true;
  const shown = surfs.map(() => true);
  surfs.forEach((s, si) => { const lab = el("label"); const cb = el("input", {type: "checkbox", "data-surface": s.name}); cb.checked = true;
    cb.onchange = () => { shown[si] = cb.checked; api.lastPick = null; draw(); }; lab.appendChild(cb); lab.appendChild(document.createTextNode(" " + s.name + " (" + s.n + " faces)")); $("surface-toggles").appendChild(lab); });
  // bounding sphere of frame 0
  let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (const s of surfs) { const v = s.geoms[0].v; for (let i = 0; i < v.length; i += 3) for (let a = 0; a < 3; a++) { lo[a] = Math.min(lo[a], v[i + a]); hi[a] = Math.max(hi[a], v[i + a]); } }
  const c0 = [0, 1, 2].map(a => 0.5 * (lo[a] + hi[a])); const radius = 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) || 1;
  function value(si, face, k, f) { f = f || field; const q = surfs[si].fields[f][k === undefined ? frame : k][face];
    return q === 65535 ? NaN : S.vmin[f] + q * (S.vmax[f] - S.vmin[f]) / 65534; }
  function frameRange() { let lo = Infinity, hi = -Infinity; for (let si = 0; si < surfs.length; si++) { const a = surfs[si].fields[field][frame];
      for (let i = 0; i < a.length; i++) if (a[i] !== 65535) { lo = Math.min(lo, a[i]); hi = Math.max(hi, a[i]); } }
    const d = (S.vmax[field] - S.vmin[field]) / 65534; return isFinite(lo) ? [Math.min(0, S.vmin[field] + lo * d), Math.max(0, S.vmin[field] + hi * d)] : [0, 0]; }
  let proj = null; // per surface: projected vertices (x, y, z)
  function rot() { const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    return [[cy, 0, sy], [sp * sy, cp, -sp * cy], [-cp * sy, sp, cp * cy]]; }
  function draw() {
    const W = canvas.width, H = canvas.height, R = rot(), s = zoom * 0.45 * Math.min(W, H) / radius;
    ctx.fillStyle = "#ffffff"; ctx.fillRect(0, 0, W, H);
    proj = []; const order = [];
    for (let si = 0; si < surfs.length; si++) {
      const g = surfs[si].geoms[surfs[si].frameGeom[frame]], v = g.v, p = new Float32Array(v.length);
      if (!shown[si]) { proj.push({p: p, f: new Uint32Array(0)}); continue; }
      for (let i = 0; i < v.length; i += 3) { const x = v[i] - c0[0], y = v[i + 1] - c0[1], z = v[i + 2] - c0[2];
        p[i] = W / 2 + s * (R[0][0] * x + R[0][1] * y + R[0][2] * z); p[i + 1] = H / 2 - s * (R[1][0] * x + R[1][1] * y + R[1][2] * z); p[i + 2] = R[2][0] * x + R[2][1] * y + R[2][2] * z; }
      proj.push({p: p, f: g.f});
      const f = g.f; for (let t = 0; t < f.length / 3; t++) { const a = 3 * f[3 * t], b = 3 * f[3 * t + 1], c = 3 * f[3 * t + 2]; order.push([(p[a + 2] + p[b + 2] + p[c + 2]) / 3, si, t]); }
    }
    order.sort((A, B) => A[0] - B[0]);
    const [lo, vmax] = fixed ? [S.vmin[field], S.vmax[field]] : frameRange();
    const signed = S.vmin[field] < 0, vabs = Math.max(-lo, vmax) || 1;
    for (const [, si, t] of order) {
      const {p, f} = proj[si], a = 3 * f[3 * t], b = 3 * f[3 * t + 1], c = 3 * f[3 * t + 2];
      const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2], wx = p[c] - p[a], wy = p[c + 1] - p[a + 1], wz = p[c + 2] - p[a + 2];
      const nx = uy * wz - uz * wy, ny = uz * wx - ux * wz, nz = ux * wy - uy * wx, nn = Math.hypot(nx, ny, nz / s) || 1;
      const shade = 0.55 + 0.45 * Math.abs(nz / s) / nn;
      const val = value(si, t); let col;
      if (signed) col = isFinite(val) ? D.colormap_signed[Math.min(255, Math.max(0, Math.round(127.5 + 127.5 * val / vabs)))] : [209, 209, 209];
      else if (!(val > 0)) col = [209, 209, 209]; else { const k = Math.min(255, Math.max(0, Math.round(255 * val / (vmax || 1)))); col = cmap[k]; }
      ctx.fillStyle = "rgb(" + Math.round(col[0] * shade) + "," + Math.round(col[1] * shade) + "," + Math.round(col[2] * shade) + ")";
      ctx.beginPath(); ctx.moveTo(p[a], p[a + 1]); ctx.lineTo(p[b], p[b + 1]); ctx.lineTo(p[c], p[c + 1]); ctx.closePath(); ctx.fill();
      ctx.strokeStyle = ctx.fillStyle; ctx.lineWidth = 0.6; ctx.stroke();
    }
    if (api.lastPick) { const {si, face} = api.lastPick, {p, f} = proj[si]; ctx.strokeStyle = "#00c8ff"; ctx.lineWidth = 2; ctx.beginPath();
      for (let j = 0; j < 3; j++) { const q = 3 * f[3 * face + j]; j ? ctx.lineTo(p[q], p[q + 1]) : ctx.moveTo(p[q], p[q + 1]); } ctx.closePath(); ctx.stroke(); }
    colorbar(signed ? -vabs : 0, signed ? vabs : vmax, signed);
    const t = S.times[frame]; $("frame-label").textContent = (frame + 1) + " / " + S.n_frames + (t !== null ? "  (t = " + t.toFixed(3) + " s)" : "");
  }
  function colorbar(vlo, vhi, signed) { const cb = $("colorbar"), c = cb.getContext("2d"), map = signed ? D.colormap_signed : cmap; c.clearRect(0, 0, cb.width, cb.height);
    for (let i = 0; i < 220; i++) { const col = map[Math.round(255 * i / 219)]; c.fillStyle = "rgb(" + col + ")"; c.fillRect(10 + i, 4, 1, 16); }
    c.fillStyle = "#1d232a"; c.font = "11px system-ui"; const u = S.units[field] ? " " + S.units[field] : "";
    c.fillText(signed ? vlo.toPrecision(3) : "0", 8, 33); if (signed) c.fillText("0", 117, 33);
    const lab = (vhi || 0).toPrecision(4) + u; c.fillText(lab, 230 - c.measureText(lab).width, 33);
    c.fillStyle = "rgb(209,209,209)"; c.fillRect(10, 38, 12, 10); c.fillStyle = "#1d232a"; c.fillText(signed ? "no value" : "0: no contact", 26, 47); }
  function pick(x, y) { // canvas pixel → nearest face under it
    let best = null;
    for (let si = 0; si < proj.length; si++) { const {p, f} = proj[si];
      for (let t = 0; t < f.length / 3; t++) { const a = 3 * f[3 * t], b = 3 * f[3 * t + 1], c = 3 * f[3 * t + 2];
        const d = (p[b + 1] - p[c + 1]) * (p[a] - p[c]) + (p[c] - p[b]) * (p[a + 1] - p[c + 1]); if (d === 0) continue;
        const l1 = ((p[b + 1] - p[c + 1]) * (x - p[c]) + (p[c] - p[b]) * (y - p[c + 1])) / d, l2 = ((p[c + 1] - p[a + 1]) * (x - p[c]) + (p[a] - p[c]) * (y - p[c + 1])) / d, l3 = 1 - l1 - l2;
        if (l1 < 0 || l2 < 0 || l3 < 0) continue; const z = l1 * p[a + 2] + l2 * p[b + 2] + l3 * p[c + 2];
        if (best === null || z > best.z) best = {si: si, face: t, z: z}; } }
    if (best === null) { api.lastPick = null; $("readout").textContent = "no face under the pointer"; draw(); return null; }
    const out = {surface: surfs[best.si].name, si: best.si, face: best.face, field: field, frame: frame, value: value(best.si, best.face)};
    api.lastPick = out; const u = S.units[field] ? " " + S.units[field] : "";
    $("readout").textContent = out.surface + "  face " + out.face + "\n" + field + " = " + (isFinite(out.value) ? out.value.toPrecision(5) + u : "–");
    draw(); return out; }
  const fsel = $("field"); for (const f of S.fields) fsel.appendChild(el("option", {value: f}, f));
  fsel.onchange = () => { field = fsel.value; api.field = field; api.lastPick = null; draw(); };
  const slider = $("frame"); slider.max = String(S.n_frames - 1);
  function setFrame(k) { frame = Math.max(0, Math.min(S.n_frames - 1, k)); slider.value = String(frame); api.frame = frame;
    if (api.lastPick) { api.lastPick.value = value(api.lastPick.si, api.lastPick.face); api.lastPick.frame = frame; } draw(); }
  slider.oninput = () => setFrame(parseInt(slider.value, 10));
  $("prev").onclick = () => setFrame(frame - 1); $("next").onclick = () => setFrame(frame + 1);
  let timer = null; $("play").onclick = () => { if (timer) { clearInterval(timer); timer = null; $("play").textContent = "play"; return; }
    $("play").textContent = "stop"; timer = setInterval(() => setFrame((frame + 1) % S.n_frames), 250); };
  $("fixed-scale").onchange = (e) => { fixed = e.target.checked; draw(); };
  let drag = null, moved = false;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; moved = false; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointermove", (e) => { if (!drag) return; const dx = e.clientX - drag[0], dy = e.clientY - drag[1]; if (Math.abs(dx) + Math.abs(dy) > 2) moved = true;
    yaw += dx * 0.01; pitch = Math.max(-1.55, Math.min(1.55, pitch + dy * 0.01)); drag = [e.clientX, e.clientY]; draw(); });
  canvas.addEventListener("pointerup", (e) => { const r = canvas.getBoundingClientRect(); if (!moved) pick((e.clientX - r.left) * canvas.width / r.width, (e.clientY - r.top) * canvas.height / r.height); drag = null; });
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); zoom *= Math.exp(-e.deltaY * 0.001); draw(); }, {passive: false});
  $("view-note").textContent = S.n_frames > 1 ? ("motion: " + S.n_frames + " frames shown" + (S.frames_in_files > S.n_frames ? " (of " + S.frames_in_files + " in the files, evenly spaced)" : "")) : "one frame";
  api.field = field; api.setFrame = setFrame; api.pick = pick; api.value = value; api.setField = (f) => { fsel.value = f; fsel.onchange(); };
  api.surfaces = surfs.map(s => s.name); api.nFrames = S.n_frames;
  draw(); api.ready = true; return api;
})();
window.articularReport = {data: D, viewer: V};
document.body.dataset.ready = "1";
</script></body></html>
"""

__all__ = ["MAX_FRAMES", "summary_rows", "write_html_report"]
