"""The contact laws and the conductance of a sweep file: one figure of two panels.

Left: the asperity contact pressure p_c against h/sigma (log p_c), the sweep's points with
the Greenwood-Tripp fit p_c = K E* F_5/2(h/sigma) (solid) and the power fit
p_c = A (Omega - h/sigma)^z (dashed) over the fitted range, coefficients in the legend.
Right: the thermal contact conductance against the load (log-log), when the sweep had
``--conductivity1/2``; else the panel says how to get it. One colour per section (the
first :data:`MAX_SECTIONS`) or the map's one. Reads the result dataset only (``roughcontact
plot SWEEP.nc --contact-law``).
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.errors import InputFormatError
from roughcli.plots.common import attr_float, new_figure, result_name

__all__ = ["contact_law_figure", "MAX_SECTIONS"]

#: Sections drawn (the law of each section is its own curve).
MAX_SECTIONS = 6


def _curves(ds):
    """(label, h/sigma, p_c, load, conductance or None, fits dict) per drawn curve."""
    from roughcli.results.contact_laws import law_fits

    fits = law_fits(ds)
    c = ds["conductance"].values if "conductance" in ds.variables else None
    if "section" not in ds.sizes:
        yield ("map", ds["h_over_sigma"].values, ds["asperity_pressure"].values,
               ds["force"].values, c, fits[0])
        return
    for i in range(min(ds.sizes["section"], MAX_SECTIONS)):
        yield (f"y = {float(ds['y'].values[i]):.3g} mm", ds["h_over_sigma"].values[i],
               ds["asperity_pressure"].values[i], ds["force"].values[i],
               None if c is None else c[i], fits[i])


def _finite(*values) -> bool:
    return all(v is not None and math.isfinite(v) for v in values)


def contact_law_figure(ds):
    """p_c(h/sigma) with both fits, and conductance against load.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep file with the contact-law variables (``roughcontact sweep``).
    """
    from roughcli.lubrication.laws import gt_integral
    from roughcli.results.contact_laws import has_contact_laws

    if not has_contact_laws(ds):
        raise InputFormatError(f"{result_name(ds)} has no contact-law variables: make it with "
                               f"roughcontact sweep (sections or --areal)")
    fig = new_figure(11.0, 4.6)
    ax_p, ax_c = fig.subplots(1, 2)
    e_star = 0.5 * attr_float(ds, "contact_modulus_MPa")
    areal = "section" not in ds.sizes
    has_c = "conductance" in ds.variables
    for i, (label, t, p, load, c, fit) in enumerate(_curves(ds)):
        color = f"C{i % 10}"
        ok = np.isfinite(t) & np.isfinite(p) & (p > 0)
        ax_p.plot(t[ok], p[ok], "o", color=color, ms=4, label=f"{label}: solved steps")
        lo, hi = fit.get("law_h_over_sigma_min"), fit.get("law_h_over_sigma_max")
        if _finite(lo, hi) and hi > lo:
            tt = np.linspace(lo, hi, 200)
            if _finite(fit["gt_k"], e_star):
                ax_p.plot(tt, fit["gt_k"] * e_star * gt_integral(tt), "-", color=color,
                          label=f"GT: K = {fit['gt_k']:.4g} (resid. {fit['gt_residual']:.2g})")
            if _finite(fit["power_a"], fit["power_omega"], fit["power_z"]):
                pw = fit["power_a"] * np.clip(fit["power_omega"] - tt, 0, None) ** fit["power_z"]
                ax_p.plot(tt, pw, "--", color=color,
                          label=f"power: A = {fit['power_a']:.4g} MPa, Omega = "
                                f"{fit['power_omega']:.4g}, z = {fit['power_z']:.3g} "
                                f"(resid. {fit['power_residual']:.2g})")
        if has_c and c is not None:
            good = np.isfinite(load) & np.isfinite(c) & (load > 0) & (c > 0)
            ax_c.loglog(load[good], c[good], "o-", color=color, ms=4, label=label)
    ax_p.set_yscale("log")
    ax_p.set_xlabel("h / sigma [1]")
    ax_p.set_ylabel(f"asperity pressure p_c [{ds['asperity_pressure'].attrs['units']}]")
    ax_p.set_title("asperity contact law", fontsize=10)
    ax_p.legend(fontsize=7)
    ax_p.grid(True, which="both", alpha=0.3)
    if has_c:
        ax_c.set_xlabel(f"load F [{ds['force'].attrs.get('units', '?')}]")
        ax_c.set_ylabel(f"conductance C [{ds['conductance'].attrs['units']}]"
                        + ("" if areal else " per length"))
        ax_c.set_title("thermal contact conductance C = k_h K / E*", fontsize=10)
        ax_c.grid(True, which="both", alpha=0.3)
        if not areal:
            ax_c.legend(fontsize=7)
    else:
        ax_c.set_axis_off()
        ax_c.text(0.5, 0.5, "no conductance in this file:\nsweep with --conductivity1 K1 "
                            "--conductivity2 K2 [W/(m K)]", ha="center", va="center",
                  transform=ax_c.transAxes)
    fig.suptitle(f"{result_name(ds)}: contact law and conductance", fontsize=11)
    return fig
