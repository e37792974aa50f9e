"""The contact curves of a sweep file (``roughcontact sweep``): one figure of four panels.

Area fraction against load (log-log) with each section's small-load linear fit
fraction = kappa pbar / (E* h'rms) and kappa in the legend; mean gap against log load;
force against approach; stiffness against load. One line per section (a thin, shared
style and the median kappa in the legend when there are more than
:data:`MAX_LABELLED` sections). Reads the result dataset only; returns a
:class:`matplotlib.figure.Figure` made without pyplot (Agg, no display).
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.errors import InputFormatError

__all__ = ["curves_figure", "MAX_LABELLED", "APPROACH_LABEL", "hidden_note"]
# An areal sweep file (``sweep --areal``, dimension step only) gives the same four panels
# for the whole map: contact fraction against mean pressure with the map's kappa fit.

#: Up to this many sections get their own legend entry.
MAX_LABELLED = 8


_SHORT = {"force": "load F", "contact_fraction": "contact fraction", "mean_gap": "mean gap",
          "g0": "rigid approach g0", "stiffness": "stiffness dF/d(delta)"}

#: Label of the approach axis: -g0, so that the axis runs as the bodies close.
APPROACH_LABEL = "approach -g0 [{unit}] (to the right: bodies closer)"


def _label(ds, name):
    return f"{_SHORT[name]} [{ds[name].attrs.get('units', '?')}]"


def _length_label(name, unit):
    return f"{_SHORT[name]} [{unit}]"


def hidden_note(count: int, what: str) -> str:
    """The note a log panel carries for the steps it cannot show ("" for none)."""
    if not count:
        return ""
    return f"{count} step{'s' if count != 1 else ''} with {what} not shown (log axis)"


def _note_hidden(ax, count: int, what: str):
    """Say under a log panel's x label how many steps it cannot show (never drop them
    silently; under the label, so never over the data). Call after set_xlabel."""
    note = hidden_note(count, what)
    if note:
        ax.set_xlabel(f"{ax.get_xlabel()}\n{note}")


def curves_figure(ds):
    """The four contact curves of a sweep dataset, one line per section.

    Parameters
    ----------
    ds : xarray.Dataset
        A file written by ``roughcontact sweep`` (dimensions section, step).

    Returns
    -------
    matplotlib.figure.Figure
        Axes: contact fraction against load (log-log, with the kappa fits), mean gap against
        load (µm below 1 mm), force against the approach -g0 (increasing to the right),
        stiffness against load. The legend sits below the panels, never over the data.
    """
    from matplotlib.figure import Figure

    from roughcli.plots.common import display_length, mark_empty_log_panels

    if "step" not in ds.sizes:
        raise InputFormatError("not a sweep result (no step dimension): give a file written "
                               "by roughcontact sweep")
    fig = Figure(figsize=(10.0, 7.5), layout="constrained")
    ax_a, ax_g, ax_f, ax_k = fig.subplots(2, 2).ravel()
    from roughcli.results.curves import is_areal_sweep

    if is_areal_sweep(ds):
        return _areal_curves(ds, fig, (ax_a, ax_g, ax_f, ax_k))
    n = ds.sizes["section"]
    labelled = n <= MAX_LABELLED
    e_star = 0.5 * float(ds.attrs.get("contact_modulus_MPa", math.nan))
    length = float(ds.attrs.get("section_length_mm", math.nan))
    force = ds["force"].values
    gap_f, gap_u = display_length(ds["mean_gap"].values)
    g0_f, g0_u = display_length(ds["g0"].values)
    colors = [f"C{i % 10}" for i in range(n)]
    style = {} if labelled else {"color": "0.3", "alpha": max(0.05, min(0.6, 8.0 / n)),
                                 "linewidth": 0.7}
    fitted = False
    for i in range(n):
        f = force[i]
        ok = np.isfinite(f) & (f > 0)
        kw = {"color": colors[i], "marker": "o", "markersize": 3} if labelled else style
        y = float(ds["y"].values[i])
        kappa = float(ds["kappa"].values[i])
        label = None
        if labelled:
            label = f"y = {y:.4g} mm" + (f", kappa = {kappa:.3g}" if math.isfinite(kappa) else "")
        frac = ds["contact_fraction"].values[i]
        pos = ok & (frac > 0)
        ax_a.plot(f[pos], frac[pos], label=label, **kw)
        if labelled and math.isfinite(kappa):
            slope = float(ds["rms_slope"].values[i])
            fmax = np.nanmax(f[pos & (frac <= 0.1)]) if np.any(pos & (frac <= 0.1)) else np.nan
            fl = np.geomspace(np.nanmin(f[pos]), fmax, 20) if math.isfinite(fmax) else []
            ax_a.plot(fl, kappa * np.asarray(fl) / length / (e_star * slope), linestyle="--",
                      color=colors[i], linewidth=1.0)
            fitted = True
        ax_g.plot(f[ok], ds["mean_gap"].values[i][ok] * gap_f, **kw)
        g0 = ds["g0"].values[i]
        fin = np.isfinite(g0) & np.isfinite(f)
        ax_f.plot(-g0[fin] * g0_f, f[fin], **kw)
        k = ds["stiffness"].values[i]
        kk = ok & np.isfinite(k) & (k > 0)
        ax_k.plot(f[kk], k[kk], **kw)
    if not labelled:
        kappas = ds["kappa"].values[np.isfinite(ds["kappa"].values)]
        med = f"median kappa = {np.median(kappas):.3g}" if kappas.size else "kappa: no fit"
        ax_a.plot([], [], label=f"{n} sections; {med}", **style)
    if fitted:
        ax_a.plot([], [], linestyle="--", color="0.3", linewidth=1.0,
                  label="small-load fit: fraction = kappa pbar / (E* h'rms)")
    ax_a.set_xscale("log")
    ax_a.set_yscale("log")
    ax_a.set_xlabel(_label(ds, "force"))
    ax_a.set_ylabel(_label(ds, "contact_fraction"))
    ax_a.set_title("real contact fraction against load")
    ax_g.set_xscale("log")
    ax_g.set_xlabel(_label(ds, "force"))
    ax_g.set_ylabel(_length_label("mean_gap", gap_u))
    ax_g.set_title("mean gap against load")
    ax_f.set_xlabel(APPROACH_LABEL.format(unit=g0_u))
    ax_f.set_ylabel(_label(ds, "force"))
    ax_f.set_title("force against approach")
    ax_k.set_xscale("log")
    ax_k.set_yscale("log")
    ax_k.set_xlabel(_label(ds, "force"))
    ax_k.set_ylabel(_label(ds, "stiffness"))
    ax_k.set_title("normal contact stiffness against load")
    finite = np.isfinite(force)
    zero = int((finite & (force <= 0)).sum())
    no_contact = int((finite & (force > 0) & ~(ds["contact_fraction"].values > 0)).sum())
    _note_hidden(ax_a, zero + no_contact, "F = 0 or no contact")
    _note_hidden(ax_g, zero, "F = 0")
    _note_hidden(ax_k, zero, "F = 0")
    mark_empty_log_panels((ax_a, ax_g, ax_k), "no step of the sweep has contact (F > 0)")
    for ax in (ax_a, ax_g, ax_f, ax_k):
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = ax_a.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize="small",
               ncols=min(len(labels), 3), frameon=False)
    from pathlib import Path

    source = Path(str(ds.attrs.get("input_file", ""))).name
    fig.suptitle(f"contact curves: {source} ({n} section{'s' if n != 1 else ''}, "
                 f"{ds.sizes['step']} steps, {ds.attrs.get('control', '')} control, "
                 f"l = {ds.attrs.get('reference_length_mm')} mm)", fontsize="medium")
    return fig


def _areal_curves(ds, fig, axes):
    """The four panels of an areal sweep: one line for the map, loads as mean pressures."""
    from pathlib import Path

    from roughcli.plots.common import display_length, mark_empty_log_panels

    ax_a, ax_g, ax_f, ax_k = axes
    e_star = 0.5 * float(ds.attrs.get("contact_modulus_MPa", math.nan))
    pbar = ds["mean_pressure"].values
    frac = ds["contact_fraction"].values
    kappa, slope = float(ds["kappa"]), float(ds["rms_slope"])
    kw = {"color": "C0", "marker": "o", "markersize": 3}
    ok = np.isfinite(pbar) & (pbar > 0)
    pos = ok & (frac > 0)
    gap_f, gap_u = display_length(ds["mean_gap"].values)
    g0_f, g0_u = display_length(ds["g0"].values)
    ax_a.plot(pbar[pos], frac[pos], label="areal map", **kw)
    small = pos & (frac <= 0.1)
    if math.isfinite(kappa) and small.any():
        pl = np.geomspace(np.nanmin(pbar[pos]), np.nanmax(pbar[small]), 20)
        ax_a.plot(pl, kappa * pl / (e_star * slope), linestyle="--", color="C0",
                  linewidth=1.0, label=f"fit, kappa = {kappa:.3g} (h'rms = {slope:.3g})")
    ax_g.plot(pbar[ok], ds["mean_gap"].values[ok] * gap_f, **kw)
    g0, force = ds["g0"].values, ds["force"].values
    fin = np.isfinite(g0) & np.isfinite(force)
    ax_f.plot(-g0[fin] * g0_f, force[fin], **kw)
    k = ds["stiffness"].values
    kk = ok & np.isfinite(k) & (k > 0)
    ax_k.plot(pbar[kk], k[kk], **kw)
    label = f"mean pressure pbar [{ds['mean_pressure'].attrs.get('units', '?')}]"
    for ax, title in ((ax_a, "real contact fraction against mean pressure"),
                      (ax_g, "mean gap against mean pressure"),
                      (ax_k, "normal contact stiffness against mean pressure")):
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_title(title)
    ax_a.set_yscale("log")
    ax_k.set_yscale("log")
    ax_a.set_ylabel(_label(ds, "contact_fraction"))
    ax_g.set_ylabel(_length_label("mean_gap", gap_u))
    ax_k.set_ylabel(_label(ds, "stiffness"))
    ax_f.set_xlabel(APPROACH_LABEL.format(unit=g0_u))
    ax_f.set_ylabel(_label(ds, "force"))
    ax_f.set_title("force against approach")
    zero = int((np.isfinite(pbar) & (pbar <= 0)).sum())
    _note_hidden(ax_a, zero + int((ok & ~(frac > 0)).sum()), "pbar = 0 or no contact")
    _note_hidden(ax_g, zero, "pbar = 0")
    _note_hidden(ax_k, zero, "pbar = 0")
    mark_empty_log_panels((ax_a, ax_g, ax_k), "no step of the sweep has contact (pbar > 0)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = ax_a.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize="small",
               ncols=max(1, len(labels)), frameon=False)
    source = Path(str(ds.attrs.get("input_file", ""))).name
    fig.suptitle(f"areal contact curves: {source} ({ds.sizes['step']} steps, "
                 f"{ds.attrs.get('control', '')} control, {ds.attrs.get('boundary', '')} "
                 f"boundary)", fontsize="medium")
    return fig
