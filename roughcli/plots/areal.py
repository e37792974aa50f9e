"""Figures of an areal result: the pressure map, and the rows against the sections.

Library functions that return :class:`matplotlib.figure.Figure` objects (the Figure API,
no pyplot state); :func:`roughcli.plots.common.save_figure` writes them.

The pressure map is drawn on a logarithmic colour scale over three decades below the
largest pressure (contact pressures of a rough map span decades, and a linear scale
shows only the few highest asperities); nodes out of contact (p = 0) are drawn in light
grey, so the grey/colour boundary is the contact mask. Pressures below the scale's
lower end are drawn in its lowest colour (clipped, not hidden). A map with more than
:data:`MAP_DISPLAY_PIXELS` nodes a side is shown by the maximum over k x k blocks
(display only: a single contact node stays visible; 702 -> 234 with k = 3).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["AREAL_LABELS", "LOG_DECADES", "MAP_DISPLAY_PIXELS", "PLAUSIBLE_HARDNESS_MPA",
           "HARDNESS_HINT", "areal_figure", "edge_rows", "edge_spikes"]

#: Largest number of displayed pixels a side of the pressure map.
MAP_DISPLAY_PIXELS = 300

#: Decades of pressure the map's colour scale spans below the largest pressure.
LOG_DECADES = 3.0

#: Above this elastic peak pressure [MPa] (10 GPa, harder than hardened steels' ~8 GPa)
#: the figure notes that nothing caps the pressure.
PLAUSIBLE_HARDNESS_MPA = 10_000.0
HARDNESS_HINT = "elastic: no hardness cap; see --hardness"

AREAL_LABELS = {
    "x_mm": "x from the map mid-point [mm]",
    "y_mm": "y [mm]",
    "pressure": "contact pressure p [MPa] (log scale; grey: p = 0)",
    "line_load": "line load [N/mm]",
    "ratio": "section / areal row [1]",
    "edge_rows": "edge spike: row peak in the edge frame, line load > P99 of the others",
}


def edge_rows(pressure, window: float = 0.1) -> np.ndarray:
    """Rows whose largest pressure lies in the edge frame of the map (bool, shape (ny,)).

    The frame is the one :func:`roughcli.contact.areal.edge_load_share_areal` measures: the
    nodes whose cell centre lies within ``window`` of the extent from an edge (the outer
    10 % of the rows at top and bottom and of the columns at left and right). Rows without
    contact are not flagged.
    """
    p = np.nan_to_num(np.asarray(pressure, dtype=float), nan=0.0)
    ny, nx = p.shape

    def frame(n):
        t = (np.arange(n) + 0.5) / n
        return ~((t > window) & (t < 1 - window))

    peak = np.argmax(p, axis=1)
    return (p.max(axis=1) > 0) & (frame(ny) | frame(nx)[peak])


def edge_spikes(pressure, line_load, window: float = 0.1) -> np.ndarray:
    """Edge rows (:func:`edge_rows`) whose line load exceeds the 99th percentile of the
    line loads of all other rows: the spikes a free map's border piles up (bool, (ny,))."""
    edge = edge_rows(pressure, window)
    line = np.asarray(line_load, dtype=float)
    others = line[~edge & np.isfinite(line)]
    if others.size == 0:
        return edge
    return edge & (line > np.percentile(others, 99.0))


def areal_figure(ds):
    """The pressure map with the contact mask, and the row line loads versus y.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of ``solve --areal`` (variables on (y, x)).

    Returns
    -------
    matplotlib.figure.Figure
        Axes in order: the pressure map, its colour bar, the row line load versus y (with
        the compared sections' forces as markers), and, with compared sections, the ratio
        section / areal row versus y.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    p = np.asarray(ds["pressure"].values, dtype=float)
    x = np.asarray(ds["x"].values, dtype=float)
    y = np.asarray(ds["y"].values, dtype=float)
    has_sections = "section_force" in ds.variables
    fig = Figure(figsize=(12.0, 5.8), layout="constrained")
    grid = fig.add_gridspec(2 if has_sections else 1, 2, width_ratios=(1.25, 1.0))
    ax_map = fig.add_subplot(grid[:, 0])
    dx = float(x[1] - x[0]) if x.size > 1 else 1.0
    dy = float(y[1] - y[0]) if y.size > 1 else 1.0
    extent = (x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2)
    finite = np.isfinite(p)
    pmax = float(p[finite].max()) if finite.any() else 0.0
    ax_map.set_facecolor("0.88")
    if pmax > 0:
        lo = pmax * 10.0 ** (-LOG_DECADES)
        k = max(1, math.ceil(max(p.shape) / MAP_DISPLAY_PIXELS))
        shown = _block_max(np.where(finite, p, 0.0), k)
        extent = (extent[0], extent[0] + shown.shape[1] * k * dx,
                  extent[2], extent[2] + shown.shape[0] * k * dy)
        shown = np.ma.masked_where(~(shown > 0), np.clip(shown, lo, None))
        cmap = _cmap()
        image = ax_map.imshow(shown, origin="lower", extent=extent, cmap=cmap,
                              norm=LogNorm(vmin=lo, vmax=pmax), aspect="equal",
                              interpolation="nearest")
        # the label on the bar's map side, the ticks on the other: the label belongs to
        # the bar and is not read as the left label of the panels to its right
        bar = fig.colorbar(image, ax=ax_map, shrink=0.85, pad=0.015)
        bar.set_label(AREAL_LABELS["pressure"])
        bar.ax.yaxis.set_label_position("left")
    else:
        ax_map.text(0.5, 0.5, "no contact" if finite.any() else "the solve failed",
                    transform=ax_map.transAxes, ha="center", va="center", color="0.3")
    ax_map.set_xlim(extent[0], extent[1])
    ax_map.set_ylim(extent[2], extent[3])
    ax_map.set_xlabel(AREAL_LABELS["x_mm"])
    ax_map.set_ylabel(AREAL_LABELS["y_mm"])
    contact = float(ds["contact_fraction"]) if "contact_fraction" in ds.variables else math.nan
    title = f"pressure map: contact {contact:.2%}, p max {pmax:.4g} MPa"
    if _elastic(ds) and pmax > PLAUSIBLE_HARDNESS_MPA:  # above the map, never over it
        title += f"\n{HARDNESS_HINT} (p max {pmax / 1e3:.3g} GPa > {PLAUSIBLE_HARDNESS_MPA / 1e3:g} GPa)"
    ax_map.set_title(title, fontsize="medium", loc="left")

    ax_line = fig.add_subplot(grid[0, 1])
    line = np.asarray(ds["row_line_load"].values, dtype=float)
    ax_line.plot(y, line, color="tab:blue", linewidth=0.8, label="areal row, dx Σ p",
                 zorder=2)
    window = float(ds.attrs.get("edge_load_window", 0.1))
    if pmax > 0:
        flagged = edge_spikes(p, line, window)
        share = float(ds["edge_load_share"]) if "edge_load_share" in ds.variables else math.nan
        ax_line.plot(y[flagged], line[flagged], "v", color="tab:orange", markersize=5,
                     markeredgecolor="black", markeredgewidth=0.5, zorder=4,
                     label=f"{AREAL_LABELS['edge_rows']} ({int(flagged.sum())})")
        ax_line.plot([], [], "s", color="tab:orange", alpha=0.25,
                     label=f"edge zone: outer {window:.0%}, {share:.0%} of the force")
        y_edge = (y[-1] - y[0] + dy) * window
        for lo, hi in ((y[0] - dy / 2, y[0] - dy / 2 + y_edge),
                       (y[-1] + dy / 2 - y_edge, y[-1] + dy / 2)):
            ax_line.axvspan(lo, hi, color="tab:orange", alpha=0.12, linewidth=0, zorder=0)
    right = [ax_line]
    if has_sections:
        sy = np.asarray(ds["section_y"].values, dtype=float)
        for yy in sy:
            ax_map.axhline(yy, color="black", linewidth=0.6, alpha=0.7)
        ax_line.plot(sy, np.asarray(ds["section_force"].values, dtype=float), "o",
                     color="tab:red", markersize=6, markeredgecolor="black",
                     markeredgewidth=0.6, zorder=5, label="plane-strain section")
        ax_line.plot(sy, np.asarray(ds["section_row_line_load"].values, dtype=float), "D",
                     color="white", markersize=5, markeredgecolor="black",
                     markeredgewidth=1.0, zorder=6, label="areal row of the section")
        ax_line.tick_params(labelbottom=False)
        ax_ratio = fig.add_subplot(grid[1, 1], sharex=ax_line)
        ratio = np.asarray(ds["section_force_ratio"].values, dtype=float)
        ax_ratio.plot(sy, ratio, "o-", color="tab:red", markersize=5, linewidth=0.8, zorder=3)
        ax_ratio.axhline(1.0, color="0.4", linewidth=0.8, linestyle=":")
        _ratio_scale(ax_ratio, ratio)
        ax_ratio.set_ylabel(AREAL_LABELS["ratio"])
        ax_ratio.set_xlabel(AREAL_LABELS["y_mm"])
        ax_ratio.grid(True, linewidth=0.4, alpha=0.5)
        right.append(ax_ratio)
    else:
        ax_line.set_xlabel(AREAL_LABELS["y_mm"])
    ax_line.set_ylabel(AREAL_LABELS["line_load"])
    ax_line.grid(True, linewidth=0.4, alpha=0.5)
    ax_line.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=2, fontsize="x-small",
                   frameon=False, borderaxespad=0.2)
    for ax in right:  # labels and ticks on the right: away from the map's colour bar
        ax.yaxis.set_label_position("right")
        ax.yaxis.tick_right()
    a = ds.attrs
    fig.suptitle(f"{Path(str(a.get('input_file', ''))).name}: areal, "
                 f"{a.get('control', '')} control, {a.get('boundary', '')} boundary, "
                 f"force {float(ds['force']):.4g} N, mean p {float(ds['mean_pressure']):.4g} MPa",
                 fontsize="medium")
    return fig


def _elastic(ds) -> bool:
    """True when the result has no hardness cap (``hardness1_MPa`` is not a number)."""
    try:
        return not math.isfinite(float(ds.attrs.get("hardness1_MPa", "none")))
    except (TypeError, ValueError):
        return True


def _ratio_scale(ax, ratio):
    """Linear within a decade (labelled ticks), log with labelled 1-2-5 ticks beyond."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    r = ratio[np.isfinite(ratio) & (ratio > 0)]
    lo, hi = (min(float(r.min()), 1.0), max(float(r.max()), 1.0)) if r.size else (0.5, 2.0)
    if hi / lo < 10:
        pad = 0.08 * (hi - lo) or 0.1
        ax.set_ylim(max(0.0, lo - pad), hi + pad)
        return
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _block_max(p, k: int):
    """Maxima over k x k blocks (edges padded with zeros): display-only downsampling."""
    if k <= 1:
        return p
    ny, nx = -(-p.shape[0] // k) * k, -(-p.shape[1] // k) * k
    padded = np.zeros((ny, nx))
    padded[: p.shape[0], : p.shape[1]] = p
    return padded.reshape(ny // k, k, nx // k, k).max(axis=(1, 3))


def _cmap():
    from matplotlib import colormaps

    return colormaps["inferno"]
