"""Offscreen figures: surface maps (pressure, thickness) and curves over a motion."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from articular.geometry.surface import Surface


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _view_basis(view_dir, up) -> np.ndarray:
    w = -np.asarray(view_dir, float)
    w /= np.linalg.norm(w)  # towards the viewer
    u = np.cross(np.asarray(up, float), w)
    if np.linalg.norm(u) < 1e-9:
        u = np.cross([1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0], w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    return np.stack([u, v, w])


#: The anatomical direction opposite each name, for the labels on the far edge of a map.
OPPOSITE = {"anterior": "posterior", "medial": "lateral", "superior": "inferior", "right": "left",
            "proximal": "distal", "+x": "−x", "+y": "−y", "+z": "−z"}
OPPOSITE.update({v: k for k, v in list(OPPOSITE.items())})


def draw_orientation(ax, B: np.ndarray, orientation: dict) -> None:
    """Label the edges of a map with anatomical directions.

    ``orientation`` maps a direction's name (``"anterior"``, ``"medial"``, …) to its (3,)
    vector in the surface's coordinates; each is projected into the view (basis ``B``) and its
    name written at the edge it points to, the opposite name at the other. A direction within
    ~17° of the line of sight is left out (it points at the viewer).
    """
    for name, vec in orientation.items():
        d = B[:2] @ (np.asarray(vec, float) / np.linalg.norm(vec))
        if np.linalg.norm(d) < 0.3:
            continue
        d = d / np.abs(d).max()   # to the edge of the unit square
        for text, sign in ((name, 1.0), (OPPOSITE.get(name, f"−{name}"), -1.0)):
            x, y = 0.5 + sign * 0.45 * d
            ax.text(x, y, text, transform=ax.transAxes, ha="center", va="center", fontsize=8, color="0.15",
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75))


def draw_scale_bar(ax, length_mm: float = 10.0) -> None:
    """A bar of ``length_mm`` at the lower left of a map drawn in mm (orthographic views are)."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    x, y = x0 + 0.05 * (x1 - x0), y0 + 0.06 * (y1 - y0)
    ax.plot([x, x + length_mm], [y, y], color="k", lw=3, solid_capstyle="butt")
    ax.text(x + 0.5 * length_mm, y + 0.02 * (y1 - y0), f"{length_mm:g} mm", ha="center", va="bottom", fontsize=8)


def draw_surface_map(ax, surface: Surface, values: np.ndarray, *, view_dir, up=(0, 1, 0), cmap="inferno", vmin=None, vmax=None, zero_color="0.82", label="", orientation=None, scale_bar_mm=None):
    """Draw per-face ``values`` on ``surface`` seen along ``view_dir`` (orthographic).

    Faces turned away from the viewer are culled and the rest painted back to front, so the
    picture is correct for the open, gently curved articular surfaces drawn here. Faces with
    a value of exactly 0 (no contact) are drawn in ``zero_color``. ``orientation`` (name →
    (3,) vector) labels the edges with anatomical directions (:func:`draw_orientation`);
    ``scale_bar_mm`` adds a scale bar. NaN values are drawn as no contact.
    """
    from matplotlib import colormaps, colors
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PolyCollection

    B = _view_basis(view_dir, up)
    tri = surface.triangles @ B.T  # (m, 3, 3) in view coordinates (u, v, towards viewer)
    facing = surface.face_normals @ B[2] > 0
    order = np.argsort(tri[:, :, 2].mean(axis=1))
    order = order[facing[order]]
    vals = np.nan_to_num(np.asarray(values, float), nan=0.0)
    vmax = float(np.nanmax(vals)) if vmax is None else vmax
    vmin = 0.0 if vmin is None else vmin
    norm = colors.Normalize(vmin=vmin, vmax=vmax if vmax > vmin else vmin + 1.0)
    cm = colormaps[cmap]
    fc = cm(norm(vals[order]))
    zero = vals[order] == 0
    fc[zero] = colors.to_rgba(zero_color)
    shade = 0.55 + 0.45 * np.clip(surface.face_normals[order] @ B[2], 0, 1)
    fc[:, :3] *= shade[:, None]
    pc = PolyCollection(tri[order][:, :, :2], facecolors=fc, edgecolors="none", antialiased=False)
    ax.add_collection(pc)
    ax.set_xlim(tri[:, :, 0].min(), tri[:, :, 0].max())
    ax.set_ylim(tri[:, :, 1].min(), tri[:, :, 1].max())
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if orientation:
        draw_orientation(ax, B, orientation)
    if scale_bar_mm:
        draw_scale_bar(ax, scale_bar_mm)
    above = bool(np.nanmax(vals) > norm.vmax) if vals.size else False   # saturated faces: say so on the bar
    ax.figure.colorbar(ScalarMappable(norm=norm, cmap=cm), ax=ax, shrink=0.8, label=label,
                       extend="max" if above else "neither")
    return ax


def _largest(panel: dict) -> float:
    v = np.asarray(panel["values"], float)
    return float(np.nanmax(v)) if np.isfinite(v).any() else 0.0


def shared_ranges(panels: list[dict], peak=_largest) -> list[float]:
    """One colour maximum for the panels that show the same quantity (same colour-bar label):
    the largest ``peak(panel)`` among them (default: the largest finite value), so equal colours
    mean equal values across a figure."""
    top: dict[str, float] = {}
    for p in panels:
        top[p.get("label", "")] = max(top.get(p.get("label", ""), 0.0), peak(p))
    return [top[p.get("label", "")] for p in panels]


def surface_maps_png(path: str | Path, panels: list[dict], *, title: str = "", dpi: int = 130,
                     shared_range: bool = True, ncols: int | None = None, scale_bar_mm: float | None = 10.0) -> Path:
    """Write a PNG with one surface map per panel.

    Parameters
    ----------
    path : str or Path
    panels : list of dict
        Each with ``surface``, ``values`` ((m,) float), ``view_dir`` (3,), optional ``up``,
        ``label`` (colour-bar text with unit), ``title``, ``cmap``, ``marker`` ((3,) point
        to mark, e.g. the peak-pressure location, mm), ``orientation`` (name → (3,)
        anatomical direction, :func:`draw_orientation`), ``vmax``.
    shared_range : bool
        Panels with the same colour-bar label share one range, 0 to the largest value among
        them (:func:`shared_ranges`); the title says so. ``False``: each panel its own.
    ncols : int, optional
        Panels per row (default: all in one row).
    scale_bar_mm : float or None
        Length of the scale bar drawn on every panel (mm); ``None`` for none.
    """
    plt = _pyplot()
    ncols = len(panels) if ncols is None else max(1, min(ncols, len(panels)))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 4.6 * nrows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    tops = shared_ranges(panels) if shared_range else [None] * len(panels)
    for ax, p, top in zip(axes.flat, panels, tops):
        draw_surface_map(ax, p["surface"], p["values"], view_dir=p["view_dir"], up=p.get("up", (0, 1, 0)),
                         cmap=p.get("cmap", "inferno"), label=p.get("label", ""), vmax=p.get("vmax", top),
                         orientation=p.get("orientation"), scale_bar_mm=scale_bar_mm)
        marker = np.asarray([np.nan if v is None else v for v in p["marker"]], float) \
            if p.get("marker") is not None else None  # a JSON-ready summary holds None for NaN
        if marker is not None and np.all(np.isfinite(marker)):
            B = _view_basis(p["view_dir"], p.get("up", (0, 1, 0)))
            m = B @ marker
            ax.plot(m[0], m[1], marker="+", color="cyan", markersize=14, mew=2)
        ax.set_title(p.get("title", ""), fontsize=10)
    if shared_range and len(panels) > 1 and len({p.get("label", "") for p in panels}) < len(panels):
        title = (title + " — " if title else "") + "one colour range per quantity across the panels"
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def curves_png(path: str | Path, x: np.ndarray, panels: list[dict], *, xlabel: str, title: str = "", mark_x: float | None = None, dpi: int = 130) -> Path:
    """Write a PNG of stacked curves sharing one x axis.

    ``panels``: list of dicts with ``series`` ({legend: (n,) values}) and ``ylabel`` (with unit).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.5, 2.0 * len(panels) + 0.6), sharex=True, squeeze=False)
    for ax, p in zip(axes[:, 0], panels):
        for name, y in p["series"].items():
            ax.plot(x, y, label=name, lw=1.6)
        ax.set_ylabel(p["ylabel"])
        ax.grid(alpha=0.3)
        if len(p["series"]) > 1:
            ax.legend(fontsize=8, loc="best")
        if mark_x is not None:
            ax.axvline(mark_x, color="0.4", ls="--", lw=0.8)
    axes[-1, 0].set_xlabel(xlabel)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
