"""The von Mises stress field under a section, as the rolling-contact literature draws it.

A colour map of the von Mises stress on the (depth, x) grid of ``solve --stress --fields``
with the depth axis pointing down from the surface, the contact patches (p > 0) marked as
a bar on the surface, the pressure profile in a strip above sharing the x axis, and the
largest stress marked and quoted in the title. Like :mod:`roughcli.plotting`, it returns a
:class:`matplotlib.figure.Figure` drawn by the Agg canvas, with no pyplot state.
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.plots.common import LABELS, PATCH_STYLE, PRESSURE_STYLE, display_length

from ..contact.stress import contact_runs
from ..errors import InputFormatError, SectionError

__all__ = ["STRESS_LABELS", "STRESS_FIELD_VARIABLES", "von_mises_figure", "depth_exaggeration"]

STRESS_FIELD_VARIABLES = ("von_mises", "pressure")
STRESS_LABELS = {
    "x_mm": LABELS["x_mm"],
    "depth_mm": "depth below the surface z [mm]",
    "depth": "depth below the surface z [{unit}]",
    "von_mises_MPa": "von Mises stress [MPa]",
    "pressure_MPa": LABELS["pressure_MPa"],
}
CONTACT_BAR_STYLE = dict(color="tab:red", linewidth=5.0, solid_capstyle="butt")
MAX_MARKER_STYLE = dict(marker="x", color="white", markersize=9, markeredgewidth=2.0,
                        linestyle="none")


def von_mises_figure(ds, section_index: int):
    """The von Mises field under one section, depth axis down, contact patches marked.

    Parameters
    ----------
    ds : xarray.Dataset
        With ``von_mises`` (section, depth, x) [MPa], ``pressure`` (section, x) [MPa] and
        the coordinates ``depth`` [mm] and ``x`` [mm] (``solve --stress --fields``).
        ``y`` (section) [mm] and the attr ``friction`` are quoted when present.
    section_index : int
        Position of the section along the ``section`` dimension.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]``: the field (x [mm] across, depth increasing downwards from 0 at
        the top, in µm when the grid is shallower than 1 mm; red bars at depth 0 over the
        contact patches, a cross at the maximum; the depth label states how much the depth
        axis is stretched against x, e.g. "depth axis ×120 (stretched)");
        ``fig.axes[1]``: the pressure above it (shaded patches); ``fig.axes[2]``: the colour
        bar [MPa]. The title names the section by y [mm] (and row) and gives the largest von
        Mises stress, its depth and x.

    Raises
    ------
    InputFormatError
        The dataset has no stress field.
    SectionError
        ``section_index`` is not a section of the dataset.
    """
    missing = [v for v in (*STRESS_FIELD_VARIABLES, "depth", "x") if v not in ds.variables]
    if missing:
        raise InputFormatError(f"the result has no subsurface stress field (missing "
                               f"{', '.join(missing)}): re-run solve with --stress --fields")
    count = int(ds.sizes.get("section", 0))
    if isinstance(section_index, bool) or not isinstance(section_index, (int, np.integer)) \
            or not 0 <= section_index < count:
        raise SectionError(f"section index {section_index!r} is not one of the {count} "
                           f"sections (0 to {count - 1})")
    i = int(section_index)
    vm = np.asarray(ds["von_mises"].transpose("section", "depth", "x").values[i], dtype=float)
    p = np.asarray(ds["pressure"].transpose("section", "x").values[i], dtype=float)
    x = np.asarray(ds["x"].values, dtype=float)
    depth = np.asarray(ds["depth"].values, dtype=float)
    h = float(x[1] - x[0]) if x.size > 1 else 1.0
    z_f, z_u = display_length(depth)
    if "y" in ds.variables:
        where = f"y = {float(ds['y'].values[i]):.4g} mm"
        if "row" in ds.variables:
            where += f" (row {int(ds['row'].values[i])})"
    else:
        where = f"section {i}"
    mu = ds.attrs.get("friction")
    if mu is not None and float(mu) != 0.0:
        where += f", friction mu = {float(mu):g}"

    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 6.0), layout="constrained")
    # a narrow column for the colour bar beside the field only: both plots keep one x scale
    grid = fig.add_gridspec(2, 2, height_ratios=(1.0, 3.2), width_ratios=(1.0, 0.025))
    ax = fig.add_subplot(grid[1, 0])
    ax_p = fig.add_subplot(grid[0, 0], sharex=ax)
    x_lim = (x[0] - h / 2, x[-1] + h / 2)
    top = 0.0
    bottom = float(depth.max()) + (float(depth[-1] - depth[-2]) / 2 if depth.size > 1 else 0.0)

    solved = bool(np.isfinite(vm).any())
    top, bottom = top * z_f, bottom * z_f
    if solved:
        mesh = ax.pcolormesh(x, depth * z_f, vm, shading="nearest", cmap="inferno",
                             vmin=0.0, rasterized=True)
        fig.colorbar(mesh, cax=fig.add_subplot(grid[1, 1]),
                     label=STRESS_LABELS["von_mises_MPa"])
        iz, ix = np.unravel_index(int(np.nanargmax(vm)), vm.shape)
        vmax, zmax, xmax = float(vm[iz, ix]), float(depth[iz]), float(x[ix])
        ax.plot([xmax], [zmax * z_f], label="largest von Mises stress", **MAX_MARKER_STYLE)
        title = (f"{where}: max von Mises {vmax:.4g} MPa at depth {zmax * z_f:.4g} {z_u}, "
                 f"x = {xmax:.4g} mm")
    else:
        ax.text(0.5, 0.5, "no stress field: the section was not solved",
                transform=ax.transAxes, ha="center", va="center", color="tab:red")
        title = f"{where}: not solved"
    runs = contact_runs(p)
    for n, (a, b) in enumerate(runs):
        ax.plot([x[a] - h / 2, x[b] + h / 2], [top, top], clip_on=False,
                label="contact (p > 0)" if n == 0 else None, **CONTACT_BAR_STYLE)
        ax_p.axvspan(x[a] - h / 2, x[b] + h / 2, **PATCH_STYLE)
    ax.set_xlim(*x_lim)
    ax.set_ylim(bottom, top)  # depth increases downwards
    ax.set_xlabel(STRESS_LABELS["x_mm"])
    ax.set_ylabel(STRESS_LABELS["depth"].format(unit=z_u))
    if solved or runs:
        ax.legend(loc="lower right", fontsize="small", framealpha=0.8)

    ax_p.plot(x, p, **PRESSURE_STYLE)
    ax_p.set_ylabel(STRESS_LABELS["pressure_MPa"])
    pmax = float(np.nanmax(p)) if np.isfinite(p).any() else math.nan
    if math.isfinite(pmax) and pmax > 0:
        ax_p.set_ylim(0.0, 1.05 * pmax)
    ax_p.tick_params(labelbottom=False)
    ax_p.set_title(title, fontsize="medium")
    # the depth scale against the x scale as drawn: say how much depth is stretched (the
    # layout is made with a second label line already there, so the label fits what it says)
    label = ax.get_ylabel()
    ax.set_ylabel(f"{label}\n{depth_exaggeration(100.0)}")
    fig.draw_without_rendering()
    box = ax.get_window_extent()
    stretch = (box.height / abs(bottom / z_f - top / z_f)) / (box.width / (x_lim[1] - x_lim[0]))
    exaggeration = depth_exaggeration(stretch)
    ax.set_ylabel(f"{label}\n{exaggeration}" if exaggeration else label)
    return fig


def depth_exaggeration(stretch: float) -> str:
    """"depth axis x120" for a depth axis drawn ``stretch`` times the x axis's scale (two
    significant digits), "" within 10 % of true scale."""
    if not (math.isfinite(stretch) and stretch > 0) or abs(stretch - 1.0) <= 0.1:
        return ""
    if stretch > 1:
        return f"depth axis ×{float(f'{stretch:.2g}'):g} (stretched)"
    return f"depth axis ×{float(f'{stretch:.2g}'):g} (compressed)"
