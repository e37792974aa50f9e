"""The overview page of a result: force, max pressure and contact fraction versus y, and
the levelled height map with the solved sections.

The height map is an argument: plots read results only, the caller reads the input
(:func:`roughcli.results.inputs.result_heightmap`) and passes it, or passes why it could
not.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from roughcli.plots.common import FIELD_VARIABLES, LABELS, new_figure
from roughcli.surface.conditioning import remove_form
from roughcli.surface.form import stored_form

__all__ = ["overview_figure", "MAP_DISPLAY_PIXELS", "MAX_SECTION_LINES"]

#: Up to this many sections are drawn as lines on the map; beyond it the contact nodes are
#: drawn as dots (with the fields) or every k-th section as a thin line (without), and the
#: map's title says so.
MAX_SECTION_LINES = 24


def _levelled(ds, hm) -> np.ndarray:
    """The form-removed map [mm] (NaN where invalid): the run's levelling, and the form the
    run removed as the result stores it (``form``, ``form_coefficients_mm``; not refitted)."""
    level = str(ds.attrs.get("levelling", "plane"))
    stored = str(ds.attrs.get("form_coefficients_mm", "none"))
    coefficients = () if stored == "none" else [float(c) for c in stored.split(",")]
    form = stored_form(str(ds.attrs.get("form", "plane")), coefficients, hm.full_shape,
                       hm.dx, hm.dy)
    valid = hm.valid_mask
    z = remove_form(form, hm.row_index, hm.heights, valid, level)
    return np.where(valid, z, np.nan)


MAP_DISPLAY_PIXELS = 300  # the map is shown block-averaged to at most this many pixels a side


def _block_mean(z, k: int):
    """Means over k x k blocks (NaN-aware, edges trimmed): a display-only downsampling."""
    if k <= 1:
        return z
    ny, nx = (z.shape[0] // k) * k, (z.shape[1] // k) * k
    blocks = z[:ny, :nx].reshape(ny // k, k, nx // k, k)
    with np.errstate(invalid="ignore"):
        counts = np.isfinite(blocks).sum(axis=(1, 3))
        sums = np.nansum(blocks, axis=(1, 3))
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _ordinal(k: int) -> str:
    """2 -> "2nd", 11 -> "11th", 23 -> "23rd"."""
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def _dense_sections(ds, ax_map, order, y, status_ok, x_sec, fields, x_range):
    """More sections than :data:`MAX_SECTION_LINES`: lines would hide the map. With the
    fields, every contact node is a dot (the contact map) and no line is drawn; without,
    every k-th section is a thin line. Failed sections stay red lines. The title says so."""
    n = len(order)
    x0, x1 = x_range
    failed = [i for i, ok in zip(order, status_ok) if not ok]
    if fields:
        pressure = np.nan_to_num(np.asarray(ds["pressure"].values, dtype=float), nan=0.0)
        rows, cols = np.nonzero(pressure > 0)
        ax_map.plot(x_sec[cols], y[rows], ",", color="tab:red", alpha=0.9,
                    label="in contact (p > 0)")
        how = f"contact nodes (red dots, p > 0)\n{n} sections: section lines not drawn"
    else:
        step = math.ceil(n / MAX_SECTION_LINES)
        shown = [i for i, ok in list(zip(order, status_ok))[::step] if ok]
        for m, i in enumerate(shown):
            ax_map.plot([x0, x1], [y[i], y[i]], color="white", linewidth=0.5, alpha=0.9,
                        label="solved section" if m == 0 else None)
        how = f"solved sections\n{n} sections: every {_ordinal(step)} drawn as a white line"
    for m, i in enumerate(failed):
        ax_map.plot([x0, x1], [y[i], y[i]], color="tab:red", linewidth=0.6,
                    label="failed section" if m == 0 else None)
    if failed:
        how += f", {len(failed)} failed (red lines)"
    ax_map.set_title(f"height map and {how}", fontsize="medium", loc="left")


def overview_figure(ds, heightmap=None, *, missing_reason: str = "height map not shown: "
                    "none was given"):
    """Force, max pressure and contact fraction versus y, and the height map.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of ``solve``; the per-section fields are optional (with them, the nodes in
        contact are marked on the section lines).
    heightmap : HeightMap, optional
        The input map (the caller reads it, e.g. with
        :func:`roughcli.results.inputs.result_heightmap`); None: the map panel shows
        ``missing_reason`` instead. The map is
        drawn levelled with the reference stored in the result, block-averaged for display
        to at most :data:`MAP_DISPLAY_PIXELS` pixels a side (702 -> 234: 3 x 3 means).

    Returns
    -------
    matplotlib.figure.Figure
        Axes in order: force, max pressure, contact fraction (all versus y [mm]), the map
        (heights in µm; a single profile is drawn as a line), then the colour bar if any.
    """
    y = np.asarray(ds["y"].values, dtype=float)
    order = np.argsort(y, kind="stable")
    ys = y[order]
    status_ok = np.isfinite(np.asarray(ds["force"].values, dtype=float))[order]
    fig = new_figure(12.0, 6.8)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.0, 1.35))
    axes = [fig.add_subplot(grid[0, 0])]
    axes.append(fig.add_subplot(grid[1, 0], sharex=axes[0]))
    axes.append(fig.add_subplot(grid[2, 0], sharex=axes[0]))
    series = (("force", 1.0, LABELS["force"]), ("max_pressure", 1.0, LABELS["max_pressure"]),
              ("contact_fraction", 100.0, LABELS["contact_fraction"]))
    dense = ys.size > MAX_SECTION_LINES
    for ax, (var, factor, label) in zip(axes, series):
        values = np.asarray(ds[var].values, dtype=float)[order] * factor
        ax.plot(ys, values, marker="none" if dense else "o", markersize=3.5,
                linewidth=0.7 if dense else 1.0, color="tab:blue")
        ax.set_ylabel(label)
        ax.grid(True, linewidth=0.4, alpha=0.5)
        for n, yf in enumerate(ys[~status_ok]):
            ax.axvline(yf, color="tab:red", linestyle=":", linewidth=1.0,
                       label="failed section" if n == 0 else None)
        if (~status_ok).any():
            ax.legend(loc="best", fontsize="small")
    for ax in axes[:2]:
        ax.tick_params(labelbottom=False)
    axes[2].set_xlabel(LABELS["y_mm"])
    if ys.size == 1:
        axes[2].set_xlim(ys[0] - 0.5, ys[0] + 0.5)

    nfail = int((~status_ok).sum())
    plural = "s" if ys.size != 1 else ""
    fig.suptitle(f"{Path(str(ds.attrs.get('input_file', ''))).name}: {ys.size} section{plural}"
                 f"{f', {nfail} failed' if nfail else ''}; "
                 f"{ds.attrs.get('control', '')} control, solver {ds.attrs.get('solver', '')}",
                 fontsize="medium")

    ax_map = fig.add_subplot(grid[:, 1])
    why = missing_reason
    x_sec = np.asarray(ds["x"].values, dtype=float) if "x" in ds.variables else None
    fields = all(v in ds.variables for v in FIELD_VARIABLES) and x_sec is not None
    if heightmap is not None:
        z_um = _levelled(ds, heightmap) * 1e3
        nx = z_um.shape[1]
        xs = (np.arange(nx) - (nx - 1) / 2.0) * heightmap.dx
        if heightmap.heights.shape[0] == 1:  # a single profile: draw it as a line
            ax_map.plot(xs, z_um[0], color="0.3", linewidth=0.9, label="profile")
            if fields:
                for i in range(ds.sizes["section"]):
                    on = np.nan_to_num(ds["pressure"].values[i], nan=0.0) > 0
                    ax_map.plot(x_sec[on], ds["height"].values[i][on] * 1e3, "o",
                                color="tab:red", markersize=2.5, label="in contact (p > 0)")
            ax_map.set_xlabel(LABELS["x_mm"])
            ax_map.set_ylabel(LABELS["height_um"])
            ax_map.set_title("input profile", fontsize="medium")
            ax_map.legend(loc="best", fontsize="small")
        else:
            k = max(1, math.ceil(max(z_um.shape) / MAP_DISPLAY_PIXELS))
            z_show = _block_mean(z_um, k)
            dy = heightmap.dy
            x_left, y_bottom = xs[0] - heightmap.dx / 2, -dy / 2
            extent = (x_left, x_left + z_show.shape[1] * k * heightmap.dx,
                      y_bottom, y_bottom + z_show.shape[0] * k * dy)
            lim = float(np.nanpercentile(np.abs(z_um), 99.5)) or 1.0
            image = ax_map.imshow(z_show, origin="lower", extent=extent,
                                  cmap="cividis", vmin=-lim, vmax=lim, aspect="equal",
                                  interpolation="nearest")
            fig.colorbar(image, ax=ax_map, label=LABELS["height_um"], shrink=0.85)
            margin = 0.015 * (extent[3] - extent[2])  # sections on the first/last row show
            ax_map.set_ylim(extent[2] - margin, extent[3] + margin)
            ax_map.set_title("height map and solved sections", fontsize="medium", loc="left")
    else:
        ax_map.text(0.5, 0.5, why, transform=ax_map.transAxes, ha="center", va="center",
                    fontsize="medium", color="0.3", wrap=True)
        ax_map.set_title("height map", fontsize="medium", loc="left")
        if x_sec is not None:
            ax_map.set_xlim(x_sec.min(), x_sec.max())
        if ys.size > 1:
            ax_map.set_ylim(ys.min() - 0.02 * np.ptp(ys), ys.max() + 0.02 * np.ptp(ys))

    if heightmap is None or heightmap.heights.shape[0] > 1:
        ax_map.set_xlabel(LABELS["x_mm"])
        ax_map.set_ylabel(LABELS["y_mm"])
        x0, x1 = ((x_sec.min(), x_sec.max()) if x_sec is not None
                  else ax_map.get_xlim())
        if dense:
            _dense_sections(ds, ax_map, order, y, status_ok, x_sec, fields, (x0, x1))
        else:
            for n, i in enumerate(order):
                ok = status_ok[n]
                ax_map.plot([x0, x1], [y[i], y[i]], color="white" if ok else "tab:red",
                            linewidth=2.2, alpha=0.9, solid_capstyle="butt")
                ax_map.plot([x0, x1], [y[i], y[i]], color="black" if ok else "tab:red",
                            linewidth=0.8, label=("solved section" if n == 0 else None))
                if fields:
                    on = np.nan_to_num(ds["pressure"].values[i], nan=0.0) > 0
                    ax_map.plot(x_sec[on], np.full(int(on.sum()), y[i]), "|", color="tab:red",
                                markersize=7, markeredgewidth=1.2,
                                label="in contact (p > 0)" if n == 0 else None)
        # above the map, right of a left-aligned title: never over the data (the dense
        # map's title says what is drawn instead)
        if not dense:
            ax_map.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=2,
                          fontsize="small", frameon=False, borderaxespad=0.2)
    return fig


