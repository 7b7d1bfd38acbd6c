"""Files and pictures of the MRI knee through stance (:func:`~articular.pipelines.knee_stance.knee_stance`).

What :func:`write_knee_stance` writes into the output folder:

* ``knee_timeseries.csv`` — one row per frame (NaN where the knee did not balance);
* ``knee_curves.png`` — reaction and compartment forces, medial share, peaks, ligaments;
* ``knee_pressure_peak_frame.png`` — tibial and femoral cartilage at the frame of the largest
  2 mm² peak; ``knee_pressure_over_stance.png`` — the tibial plateau at the two peaks of the
  reaction, mid-stance and any chosen % of stance; ``knee_cumulative.png`` — the pressure–time
  integral (MPa·s) of both. Every map: anatomical labels, a 10 mm scale bar, and one colour
  range shared by the panels of the figure;
* ``tibial_peak_frame.vtp`` / ``femoral_peak_frame.vtp``, ``tibial_cumulative.vtp`` /
  ``femoral_cumulative.vtp`` and the series ``tibial_series.pvd`` / ``femoral_series.pvd``
  (every n-th balanced frame) for ParaView.

Coordinates of the VTP files: the label map's (mm; LPS for NRRD), so they overlay the image;
the femoral surface is moved to each frame's balanced pose, except in the cumulative file
where it stays at the scanned pose (each face is a material point of the femur's cartilage).
The maps are drawn in the tibia's anatomical frame (superior view of the plateau, anterior up).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from articular.pipelines.knee_stance import KneeStance, peak_pressure_frame, reaction_peak_frames

#: Colour-bar labels (the shared colour range groups panels by label).
PRESSURE_LABEL, CUMULATIVE_LABEL = "pressure (MPa)", "∫p dt (MPa·s)"


def write_knee_stance(out: Path, stance: KneeStance, hs: float, to: float, *, figures: bool = True,
                      maps_at_percent=(), series_every: int = 5) -> dict:
    """Write the knee's table, surfaces and (with ``figures``) pictures; returns the file paths.

    Parameters
    ----------
    out : Path
        Output folder (exists).
    stance : KneeStance
    hs, to : float, s
        Heel strike and toe off (the table's ``percent_stance``).
    figures : bool
        Write the PNGs.
    maps_at_percent : floats
        Further % of stance for the tibial panels of ``knee_pressure_over_stance.png``.
    series_every : int
        Every n-th frame into the VTP series (0: no series).
    """
    from articular.io.surfaces import write_vtp, write_vtp_series
    from articular.io.tables import write_csv

    c = stance.columns
    cols = {"percent_stance": 100.0 * (c["time_s"] - hs) / (to - hs), **c}
    files = {"timeseries_csv": str(write_csv(out / "knee_timeseries.csv", cols))}
    g, ok = stance.geometry, np.asarray(c["balanced"], bool)
    tib_p, fem_p = stance.pressures_MPa("tibial"), stance.pressures_MPa("femoral")
    medial = (np.asarray(g.tibial_compartment) == "medial").astype(np.int32)
    k = peak_pressure_frame(c)
    femur_at = lambda i: g.femoral.transformed(stance.balances[i].pose_femur)  # noqa: E731
    files["tibial_peak_vtp"] = str(write_vtp(out / "tibial_peak_frame.vtp", g.tibial, {
        "pressure_MPa": tib_p[k], "thickness_mm": g.tibial_thickness.thickness_mm, "medial": medial}))
    files["femoral_peak_vtp"] = str(write_vtp(out / "femoral_peak_frame.vtp", femur_at(k), {
        "pressure_MPa": fem_p[k], "thickness_mm": g.femoral_thickness.thickness_mm}))
    cum_t, cum_f = stance.cumulative_MPa_s("tibial"), stance.cumulative_MPa_s("femoral")
    files["tibial_cumulative_vtp"] = str(write_vtp(out / "tibial_cumulative.vtp", g.tibial,
                                                   {"pressure_time_integral_MPa_s": cum_t, "medial": medial}))
    files["femoral_cumulative_vtp"] = str(write_vtp(out / "femoral_cumulative.vtp", g.femoral,
                                                    {"pressure_time_integral_MPa_s": cum_f}))
    if series_every > 0:
        ks = [i for i in range(0, len(ok), series_every) if ok[i]]
        t = np.asarray(c["time_s"])[ks]
        files["tibial_series_pvd"] = str(write_vtp_series(out, "tibial_series", t, g.tibial,
                                                          [{"pressure_MPa": tib_p[i]} for i in ks]))
        files["femoral_series_pvd"] = str(write_vtp_series(out, "femoral_series", t, [femur_at(i) for i in ks],
                                                           [{"pressure_MPa": fem_p[i]} for i in ks]))
    if figures:
        files["curves_png"] = str(plot_knee_curves(out / "knee_curves.png", cols))
        files.update(plot_knee_maps(out, stance, cols, (hs, to), maps_at_percent))
    return files


def _disc_peak(panel: dict) -> float:
    """The largest mean over a 2 mm² disc of a panel's values
    (:func:`~articular.contact.metrics.neighbourhood_peak`)."""
    from articular.contact.metrics import PEAK_DISC_MM2, neighbourhood_peak

    surface, v = panel["surface"], np.nan_to_num(np.asarray(panel["values"], float))
    return float(neighbourhood_peak(surface.centroids, surface.areas, v, PEAK_DISC_MM2)[0]) if v.any() else 0.0


def _with_disc_range(panels: list[dict]) -> list[dict]:
    """Give the panels of each quantity one colour maximum: the largest 2 mm² peak among them.

    Not the largest face: a few crushed rim faces (their pressure capped by the law) would
    otherwise set the range and leave the contact patches black; faces above it saturate and
    the colour bar shows an arrow.
    """
    from articular.reports.figures import shared_ranges

    return [{**p, "vmax": top or None} for p, top in zip(panels, shared_ranges(panels, peak=_disc_peak))]


def _panel(stance: KneeStance, surface: str, values, title: str, label: str, pose=None) -> dict:
    """A map of the tibial plateau seen from above, or of the femoral cartilage from below,
    labelled with the tibia's anterior and medial directions."""
    T, g = stance.tibia, stance.geometry
    surf = g.tibial if surface == "tibial" else g.femoral.transformed(pose if pose is not None else np.eye(4))
    return dict(surface=surf, values=values, label=label, title=title, up=T.anterior,
                view_dir=-T.superior if surface == "tibial" else T.superior,
                orientation={"anterior": T.anterior, "medial": T.medial},
                cmap="inferno" if label == PRESSURE_LABEL else "magma")


def plot_knee_maps(out: Path, stance: KneeStance, cols: dict, stance_s: tuple[float, float],
                   maps_at_percent=()) -> dict:
    """The peak-frame, over-stance and cumulative pressure maps (see the module's docstring)."""
    from articular.reports.figures import surface_maps_png

    tib_p, fem_p = stance.pressures_MPa("tibial"), stance.pressures_MPa("femoral")
    pc = np.asarray(cols["percent_stance"])
    ok = np.asarray(cols["balanced"], bool)
    k = peak_pressure_frame(cols)
    tibial = "tibial cartilage and menisci" if stance.geometry.meniscus_mask.any() else "tibial cartilage"

    def caption(i: int) -> str:
        crushed = int(np.nan_to_num(cols["crushed_faces"][i]))
        return (f"{pc[i]:.0f} % stance: {cols['reaction_BW'][i]:.2f} BW, "
                f"medial share {cols['medial_share'][i]:.2f}" + (f", {crushed} crushed faces" if crushed else ""))

    files = {"pressure_peak_png": str(surface_maps_png(out / "knee_pressure_peak_frame.png", _with_disc_range([
        _panel(stance, "tibial", tib_p[k], f"{tibial}, seen from above", PRESSURE_LABEL),
        _panel(stance, "femoral", fem_p[k], "femoral cartilage, seen from below", PRESSURE_LABEL,
               pose=stance.balances[k].pose_femur),
    ]), title=f"Peak pressure frame — {caption(k)}"))}
    chosen = dict(reaction_peak_frames(cols, stance_s))
    balanced = np.flatnonzero(ok)
    for name, target in [("mid_stance", 50.0)] + [(f"{p:g} % asked", float(p)) for p in maps_at_percent]:
        chosen[name] = int(balanced[np.argmin(np.abs(pc[balanced] - target))])   # the nearest balanced frame
    order = sorted(set(chosen.values()), key=lambda i: pc[i])
    names = {i: ", ".join(n.replace("_", " ") for n, j in chosen.items() if j == i) for i in order}
    files["pressure_over_stance_png"] = str(surface_maps_png(out / "knee_pressure_over_stance.png", _with_disc_range([
        _panel(stance, "tibial", tib_p[i], f"{names[i]}\n{caption(i)}", PRESSURE_LABEL) for i in order
    ]), title=f"{tibial.capitalize()} over stance, seen from above", ncols=min(3, len(order))))
    files["cumulative_png"] = str(surface_maps_png(out / "knee_cumulative.png", _with_disc_range([
        _panel(stance, "tibial", stance.cumulative_MPa_s("tibial"), f"{tibial}, seen from above",
               CUMULATIVE_LABEL),
        _panel(stance, "femoral", stance.cumulative_MPa_s("femoral"),
               "femoral cartilage at the scanned pose, seen from below", CUMULATIVE_LABEL),
    ]), title=f"Pressure–time integral over stance ({int(ok.sum())} balanced frames)"))
    return files


def plot_knee_curves(path: Path, cols: dict) -> Path:
    """Reaction and compartment forces (BW), medial share, peak pressures and ligament tensions over stance."""
    from articular.reports.figures import _pyplot

    plt = _pyplot()
    x = cols["percent_stance"]
    fig, axs = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True, sharex=True)
    ax = axs[0, 0]
    ax.plot(x, cols["reaction_BW"], "k.-", label="knee reaction (model)")
    ax.plot(x, cols["medial_force_BW"], ".-", color="tab:blue", label="medial contact")
    ax.plot(x, cols["lateral_force_BW"], ".-", color="tab:red", label="lateral contact")
    ax.set_ylabel("force (BW)")
    ax.legend(fontsize=8)
    ax = axs[0, 1]
    ax.plot(x, cols["medial_share"], ".-", color="tab:blue")
    ax.axhspan(0.6, 0.8, color="tab:blue", alpha=0.1, label="60–80 % medial (implants, models)")
    ax.set_ylim(0, 1)
    ax.set_ylabel("medial share of the contact force")
    ax.legend(fontsize=8)
    ax = axs[1, 0]
    ax.plot(x, cols["medial_peak_pressure_2mm2_MPa"], ".-", color="tab:blue", label="medial")
    ax.plot(x, cols["lateral_peak_pressure_2mm2_MPa"], ".-", color="tab:red", label="lateral")
    ax.set_ylabel("peak pressure over 2 mm² (MPa)")
    ax.legend(fontsize=8)
    ax = axs[1, 1]
    for fam, colour in (("ACL", "tab:green"), ("PCL", "tab:purple"), ("MCLs", "tab:orange"), ("LCL", "tab:brown")):
        keys = [k for k in cols if k.startswith(fam) and k.endswith("_tension_N")]
        if keys:
            ax.plot(x, np.sum([cols[k] for k in keys], axis=0), ".-", color=colour, label=fam)
    ax.set_ylabel("ligament tension (N)")
    ax.legend(fontsize=8)
    bad = ~np.asarray(cols["balanced"], bool)
    for a in axs.flat:
        for xb in x[bad]:
            a.axvline(xb, color="0.8", lw=3, zorder=0)
        a.set_xlabel("% stance")
    fig.suptitle("MRI knee through stance (grey: frames that did not balance)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
