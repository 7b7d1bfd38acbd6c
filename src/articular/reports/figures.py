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


def draw_surface_map(ax, surface: Surface, values: np.ndarray, *, view_dir, up=(0, 1, 0), cmap="inferno", vmin=None, vmax=None, zero_color="0.82", label=""):
    """Draw per-face ``values`` on ``surface`` seen along ``view_dir`` (orthographic).

    Faces turned away from the viewer are culled and the rest painted back to front, so the
    picture is correct for the open, gently curved articular surfaces drawn here. Faces with
    a value of exactly 0 (no contact) are drawn in ``zero_color``.
    """
    from matplotlib import colormaps, colors
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PolyCollection

    B = _view_basis(view_dir, up)
    tri = surface.triangles @ B.T  # (m, 3, 3) in view coordinates (u, v, towards viewer)
    facing = surface.face_normals @ B[2] > 0
    order = np.argsort(tri[:, :, 2].mean(axis=1))
    order = order[facing[order]]
    vals = np.asarray(values, float)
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
    ax.figure.colorbar(ScalarMappable(norm=norm, cmap=cm), ax=ax, shrink=0.8, label=label)
    return ax


def surface_maps_png(path: str | Path, panels: list[dict], *, title: str = "", dpi: int = 130) -> Path:
    """Write a PNG with one surface map per panel.

    Parameters
    ----------
    path : str or Path
    panels : list of dict
        Each with ``surface``, ``values`` ((m,) float), ``view_dir`` (3,), optional ``up``,
        ``label`` (colour-bar text with unit), ``title``, ``cmap``, ``marker`` ((3,) point
        to mark, e.g. the peak-pressure location, mm).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.6), squeeze=False)
    for ax, p in zip(axes[0], panels):
        draw_surface_map(ax, p["surface"], p["values"], view_dir=p["view_dir"], up=p.get("up", (0, 1, 0)), cmap=p.get("cmap", "inferno"), label=p.get("label", ""))
        marker = np.asarray([np.nan if v is None else v for v in p["marker"]], float) \
            if p.get("marker") is not None else None  # a JSON-ready summary holds None for NaN
        if marker is not None and np.all(np.isfinite(marker)):
            B = _view_basis(p["view_dir"], p.get("up", (0, 1, 0)))
            m = B @ marker
            ax.plot(m[0], m[1], marker="+", color="cyan", markersize=14, mew=2)
        ax.set_title(p.get("title", ""), fontsize=10)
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
