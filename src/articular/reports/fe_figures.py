"""Offscreen figures of the FE indentation tier: force–indentation curves, ensembles, von Mises maps.

All functions write a PNG with the Agg backend (no display needed) and return its path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from articular.errors import InputError
from articular.reports.figures import _pyplot

__all__ = ["ensemble_png", "force_indentation_png", "von_mises_png"]

#: Corner and mid-side nodes of a CAX8 element in boundary order (outline of the quadratic edges).
_OUTLINE = (0, 4, 1, 5, 2, 6, 3, 7)
_CARTILAGE = ("sphere_cartilage", "plane_cartilage")


def _save(fig, path, dpi) -> Path:
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def force_indentation_png(curves: Sequence[tuple[str, object]], path: str | Path, *, title: str = "",
                          dpi: int = 130) -> Path:
    """Force (N) against indentation (mm) of several runs on one figure.

    Parameters
    ----------
    curves : sequence of (label, IndentationCurve)
        A run that did not converge is drawn dashed, its last converged point marked with ×
        and "(stopped)" added to its legend entry.
    path : str or Path
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for label, c in curves:
        d = np.concatenate([[0.0], np.asarray(c.indentation_mm, float)])
        f = np.concatenate([[0.0], np.asarray(c.force_N, float)])
        if c.converged:
            ax.plot(d, f, lw=1.8, marker="o", ms=3, label=label)
        else:
            reached = d[-1]
            (line,) = ax.plot(d, f, lw=1.6, ls="--", label=f"{label} (stopped at {reached:.3g} mm)")
            ax.plot(d[-1], f[-1], marker="x", ms=10, mew=2, color=line.get_color())
    ax.set_xlabel("indentation (mm)")
    ax.set_ylabel("force (N)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title, fontsize=11)
    return _save(fig, path, dpi)


def ensemble_png(curves: Sequence[object] | Sequence[tuple[str, object]], path: str | Path, *, title: str = "",
                 dpi: int = 130) -> Path:
    """All force–indentation curves of a batch (thin) with their mean and ±1 SD band.

    The mean and SD are taken at each indentation shared by every converged curve (the
    batch's common steps); non-converged curves are drawn dashed and left out of the mean.

    Parameters
    ----------
    curves : sequence of IndentationCurve or of (label, IndentationCurve)
    """
    plt = _pyplot()
    cs = [c[1] if isinstance(c, tuple) else c for c in curves]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    full = [c for c in cs if c.converged and len(c.force_N)]
    for c in cs:
        d = np.concatenate([[0.0], np.asarray(c.indentation_mm, float)])
        f = np.concatenate([[0.0], np.asarray(c.force_N, float)])
        ax.plot(d, f, lw=0.7, color="0.6" if c.converged else "tab:red", ls="-" if c.converged else "--", alpha=0.7)
    if full:
        common = np.asarray(full[0].indentation_mm, float)
        for c in full[1:]:
            common = np.intersect1d(np.round(common, 12), np.round(np.asarray(c.indentation_mm, float), 12))
        if len(common):
            F = np.array([np.interp(common, c.indentation_mm, c.force_N) for c in full])
            mean, sd = F.mean(axis=0), F.std(axis=0, ddof=1) if len(full) > 1 else np.zeros(len(common))
            d = np.concatenate([[0.0], common])
            ax.fill_between(d, np.concatenate([[0.0], mean - sd]), np.concatenate([[0.0], mean + sd]),
                            color="tab:blue", alpha=0.2, label="mean ± 1 SD")
            ax.plot(d, np.concatenate([[0.0], mean]), color="tab:blue", lw=2.2, label=f"mean of {len(full)}")
    n_bad = len(cs) - len(full)
    ax.plot([], [], color="0.6", lw=0.7, label=f"runs ({len(cs)})")
    if n_bad:
        ax.plot([], [], color="tab:red", lw=0.7, ls="--", label=f"not converged ({n_bad})")
    ax.set_xlabel("indentation (mm)")
    ax.set_ylabel("force (N)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title, fontsize=11)
    return _save(fig, path, dpi)


def element_von_mises(mesh, fields: dict) -> np.ndarray:
    """(m,) mean von Mises stress (MPa) over the Gauss points of each element; NaN outside cartilage."""
    vm = np.full(mesh.n_elements, np.nan)
    for region, values in (fields.get("von_mises_MPa") or {}).items():
        el = mesh.region_elements(region)
        v = np.asarray(values, float).reshape(len(el), -1)
        vm[el] = v.mean(axis=1)
    return vm


def von_mises_png(mesh, curve, path: str | Path, *, zoom: float = 1.5, cmap: str = "viridis", title: str = "",
                  dpi: int = 140) -> Path:
    """Deformed mesh near the contact, cartilage coloured by von Mises stress (MPa, per element).

    Both bodies are drawn in the final deformed configuration (displacements of
    ``curve.extra["fields"]``, true scale); bone in grey. The view is ``r ≤ zoom × contact
    radius`` (at least 4 elements' worth) and both cartilage layers with a strip of bone.

    Parameters
    ----------
    mesh : AxisymmetricMesh
        The mesh the curve was solved on (``curve.extra["mesh"]`` from :func:`run_spec`).
    curve : IndentationCurve
        With ``extra["fields"]`` (the own solver's final ``u_mm`` and ``von_mises_MPa``).

    Raises
    ------
    InputError
        The curve has no fields (e.g. the CalculiX engine, or no converged step).
    """
    from matplotlib import colormaps, colors
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PolyCollection

    fields = (curve.extra or {}).get("fields")
    if not fields or fields.get("u_mm") is None:
        raise InputError(f"von_mises_png: the {curve.engine} curve holds no displacement/stress fields "
                         "(only the own 'articular' solver returns them, after at least one converged step)")
    u = np.asarray(fields["u_mm"], float)
    if u.shape != mesh.nodes_mm.shape:
        raise InputError(f"von_mises_png: displacements {u.shape} do not match the mesh nodes {mesh.nodes_mm.shape}")
    x = mesh.nodes_mm + u
    polys = x[mesh.elements[:, list(_OUTLINE)]]  # (m, 8, 2)
    vm = element_von_mises(mesh, fields)

    a = float(curve.contact_radius_mm[-1]) if len(curve.contact_radius_mm) else 0.0
    edge = np.linalg.norm(polys[:, 2] - polys[:, 0], axis=1)  # corner 0 → 1 (node 4 between)
    h_min = float(edge[edge > 0].min()) if (edge > 0).any() else 1.0  # finest radial edge
    r_max = max(zoom * a, 4.0 * h_min, 1e-3)
    cart = np.isin(mesh.element_region, [mesh.region_names.index(r) for r in _CARTILAGE if r in mesh.region_names])
    inview = (polys[:, :, 0].min(axis=1) <= r_max)
    zc = polys[cart & inview][:, :, 1] if (cart & inview).any() else polys[inview][:, :, 1]
    z_lo, z_hi = float(zc.min()), float(zc.max())
    pad = 0.25 * (z_hi - z_lo)
    z_lo, z_hi = z_lo - pad, z_hi + pad

    finite = np.isfinite(vm) & inview
    vmax = float(np.nanmax(vm[finite])) if finite.any() else 1.0
    norm = colors.Normalize(vmin=0.0, vmax=vmax if vmax > 0 else 1.0)
    cm = colormaps[cmap]
    fc = np.where(np.isfinite(vm)[:, None], cm(norm(np.nan_to_num(vm))), colors.to_rgba("0.78"))

    plt = _pyplot()
    width = 8.0
    height = float(np.clip(0.78 * width * (z_hi - z_lo) / r_max, 1.8, 7.0)) + 1.0
    fig, ax = plt.subplots(figsize=(width, height))
    show = inview & (polys[:, :, 1].max(axis=1) >= z_lo) & (polys[:, :, 1].min(axis=1) <= z_hi)
    ax.add_collection(PolyCollection(polys[show], facecolors=fc[show], edgecolors="0.25", linewidths=0.3))
    ax.set_xlim(0.0, r_max)
    ax.set_ylim(z_lo, z_hi)
    ax.set_aspect("equal")
    ax.set_xlabel("r (mm)")
    ax.set_ylabel("z (mm)")
    cax = ax.inset_axes([1.02, 0.0, 0.025, 1.0])  # follows the equal-aspect axes exactly
    fig.colorbar(ScalarMappable(norm=norm, cmap=cm), cax=cax, label="von Mises stress (MPa)")
    depth = float(curve.indentation_mm[-1]) if len(curve.indentation_mm) else 0.0
    ax.set_title(title or f"deformed at {depth:.3g} mm, contact radius {a:.2f} mm ({curve.engine}, "
                 f"{curve.elements} elements)", fontsize=10)
    return _save(fig, path, dpi)


def calibration_png(path: str | Path, x_model: np.ndarray, y_model: np.ndarray, x: np.ndarray, y: np.ndarray,
                    uncertainty, result, *, title: str = "", xlabel: str = "indentation (mm)",
                    ylabel: str = "force (N)", log_x: bool = False, dpi: int = 130) -> Path:
    """Measured points (with uncertainty bars) against the calibrated model's curve, and the
    residuals below (% of each measurement)."""
    plt = _pyplot()
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(6.8, 6.2), sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
    label = ", ".join(f"{k} = {v:.4g}" for k, v in result.values.items())
    xm, ym = np.asarray(x_model, float), np.asarray(y_model, float)
    if log_x:
        keep = xm > 0
        xm, ym = xm[keep], ym[keep]
        ax.set_xscale("log")
    ax.plot(xm, ym, "-", color="tab:blue", lw=1.8, label=f"model, calibrated: {label}")
    ax.errorbar(x, y, yerr=uncertainty, fmt="o", color="k", ms=5, capsize=3, label="measured")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left")
    pct = 100 * result.residuals / np.abs(result.observed)
    axr.axhline(0, color="0.5", lw=0.8)
    axr.plot(x, pct, "o", color="tab:red", ms=5)
    axr.set_ylabel("model − measured\n(% of measured)")
    axr.set_xlabel(xlabel)
    axr.grid(alpha=0.3, which="both")
    if title:
        ci = "" if result.ci95 is None else "; 95 % CI " + ", ".join(
            f"{k} {lo:.4g}–{hi:.4g}" for k, (lo, hi) in result.ci95.items())
        fig.suptitle(f"{title}: {result.method}, {result.solves} solves{ci}", fontsize=9)
    return _save(fig, path, dpi)


def biphasic_png(path: str | Path, hist, reference=None, *, title: str = "", gel_time_s: float | None = None,
                 dpi: int = 130) -> Path:
    """A biphasic test through time (log axis): the platen's displacement or force (with the closed
    form when there is one), and the fluid's share of the load and peak pressure."""
    plt = _pyplot()
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.8, 6.0), sharex=True)
    t = hist.time_s[1:]
    creep = hist.mode == "creep"
    y = (hist.platen_displacement_mm if creep else hist.platen_force_N)[1:]
    ax.semilogx(t, y, "-", color="tab:blue", lw=1.8, label="articular (u–p, backward Euler)")
    if reference is not None:
        ax.semilogx(t, reference[1][1:], "--", color="k", lw=1.2, label=reference[0])
    ax.set_ylabel("platen displacement (mm)" if creep else "platen force (N)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax2.semilogx(t, hist.fluid_load_support[1:], color="tab:green", lw=1.6, label="fluid load support (platen)")
    ax2.set_ylabel("fluid load support (–)")
    ax2.grid(alpha=0.3, which="both")
    axp = ax2.twinx()
    axp.semilogx(t, hist.peak_pressure_MPa[1:], color="tab:red", lw=1.2, label="peak fluid pressure")
    axp.set_ylabel("peak fluid pressure (MPa)", color="tab:red")
    ax2.set_xlabel("time (s)")
    for a in (ax, ax2):
        if gel_time_s:
            a.axvline(gel_time_s, color="0.5", ls=":", lw=0.9)
    fig.suptitle((title + ": " if title else "") + ("creep" if creep else "stress relaxation")
                 + (f"; dotted: gel time {gel_time_s:.3g} s" if gel_time_s else ""), fontsize=10)
    return _save(fig, path, dpi)


def biphasic_contact_png(path: str | Path, hist, *, title: str = "", dpi: int = 130) -> Path:
    """A sphere on a biphasic layer through time: force and depth; contact radius and peak contact
    pressure; the fluid's share of the load and the fluid pressure at the contact centre (with two
    layers the femoral layer's fluid dotted beside the tibial's)."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.6), sharex=True)
    t = hist.time_s
    two = getattr(hist, "two_layers", False)
    pairs = ((hist.force_N, "force (N)", hist.depth_mm, "bones' approach (mm)" if two else "depth (mm)"),
             (hist.peak_contact_pressure_MPa, "peak contact pressure (MPa)", hist.contact_radius_mm,
              "contact radius (mm)"),
             (hist.fluid_load_support, "fluid load support (–)", hist.centre_fluid_pressure_MPa,
              "fluid pressure at the centre (MPa)"))
    for ax, (y1, l1, y2, l2) in zip(axes, pairs):
        ax.plot(t, y1, color="tab:blue", lw=1.7, label="tibial layer" if two and ax is axes[-1] else None)
        ax.set_ylabel(l1, color="tab:blue")
        ax.grid(alpha=0.3)
        tw = ax.twinx()
        tw.plot(t, y2, color="tab:red", lw=1.2, ls="--")
        tw.set_ylabel(l2, color="tab:red")
        if two and ax is axes[-1]:  # the femoral layer's fluid, dotted
            ax.plot(t, hist.femoral_fluid_load_support, color="tab:blue", lw=1.2, ls=":", label="femoral layer")
            tw.plot(t, hist.femoral_centre_fluid_pressure_MPa, color="tab:red", lw=1.0, ls=":")
            ax.legend(loc="lower left", fontsize=8, frameon=False)
    axes[-1].set_xlabel("time (s)")
    what = "two biphasic layers on rigid bones (SPEC §5.3)" if two else "rigid impermeable sphere on a biphasic layer"
    fig.suptitle((title + ": " if title else "") + what, fontsize=10)
    return _save(fig, path, dpi)
