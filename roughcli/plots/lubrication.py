"""Flow factors of an areal sweep file (``sweep --areal --flow-factors``), SPEC Sec. 13.

phi_x, phi_y and phi_s against h/sigma on a logarithmic h/sigma axis, Patir and Cheng's
isotropic fit 1 - 0.9 exp(-0.56 h/sigma) dashed over the same range, and the
percolation point (the first step where phi_x or phi_y is zero) marked. Reads the result
dataset only; returns a :class:`matplotlib.figure.Figure` made without pyplot.
"""

from __future__ import annotations

import numpy as np

from roughcli.errors import InputFormatError

__all__ = ["flow_factor_figure", "flow_figure_path"]


def flow_figure_path(path):
    """``<stem>.flow<suffix>`` beside the curves page ``path``."""
    from pathlib import Path

    path = Path(path)
    return path.with_name(f"{path.stem}.flow{path.suffix}")


def flow_factor_figure(ds):
    """phi_x, phi_y, phi_s against h/sigma (log x) with Patir-Cheng's curve dashed."""
    from roughcli.lubrication.flow import patir_cheng
    from roughcli.plots.common import new_figure, result_name

    if "flow_factor_x" not in ds.variables:
        raise InputFormatError("no flow factors in this file: run sweep --areal with "
                               "--flow-factors")
    t = np.asarray(ds["flow_h_over_sigma"].values, dtype=float)
    ok = np.isfinite(t) & (t > 0)
    fig = new_figure(6.4, 4.4)
    ax = fig.add_subplot()
    for name, label, style in (("flow_factor_x", r"$\phi_x$", "o-"),
                               ("flow_factor_y", r"$\phi_y$", "s-"),
                               ("shear_flow_factor", r"$\phi_s$ (smooth face sliding)", "^-")):
        ax.plot(t[ok], np.asarray(ds[name].values, dtype=float)[ok], style, ms=4,
                label=label)
    if ok.any():
        grid = np.geomspace(t[ok].min(), t[ok].max(), 200)
        ax.plot(grid, patir_cheng(grid), "k--", lw=1.0,
                label=r"Patir-Cheng $1 - 0.9\,e^{-0.56 h/\sigma}$")
    k = int(ds["percolation_step"])
    if k >= 0 and np.isfinite(t[k]):
        ax.axvline(t[k], color="0.5", ls=":", lw=1.0,
                   label=f"percolation, contact "
                         f"{float(ds['percolation_contact_fraction']):.3f}")
    ax.set_xscale("log")
    ax.set_xlabel(r"$h/\sigma$ (mean gap / Sq) [1]")
    ax.set_ylabel("flow factor [1]")
    ax.axhline(0.0, color="0.8", lw=0.8)
    ax.set_title(f"{result_name(ds)}: flow factors of the solved gap", fontsize=10)
    ax.legend(fontsize=8)
    return fig
