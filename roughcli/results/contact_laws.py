"""The contact laws and the conductance of a sweep, as NetCDF variables (SPEC Sec. 13).

:func:`add_contact_laws` takes a sweep's dataset (:mod:`roughcli.results.curves`) and adds,
per step (areal: on ``step``; sections: on ``(section, step)``):

``h_over_sigma``       h / sigma, h the mean gap (``mean_gap``), sigma = ``sigma``
``asperity_pressure``  p_c = force / nominal area (areal) or force / section length
``conductance``        C = k_h K / E* (only with both conductivities): W/K areal,
                       W/(m K) per unit length for sections

and per map (areal: scalars) or per section (on ``section``): ``sigma``, the two fits
``gt_k``, ``gt_residual``, ``power_a``, ``power_omega``, ``power_z``, ``power_residual``,
and the fitted range ``law_points``, ``law_h_over_sigma_min``, ``law_h_over_sigma_max``.
:data:`LAW_ATTRS` is the single source of their units and long names. :func:`law_rows`
is the plain table (h/sigma, h, p_c, contact fraction, stiffness[, conductance]) that a
lubrication code reads (``roughcontact summary SWEEP.nc --contact-law -f csv``).
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.lubrication.conductance import conductance, harmonic_conductivity
from roughcli.lubrication.laws import (
    fit_greenwood_tripp,
    fit_power_law,
    law_points,
)
from roughcli.results.report import plain_value

__all__ = ["conductance_attrs", "conductance_global_attrs", "LAW_ATTRS", "FIT_FIELDS", "add_contact_laws", "has_contact_laws", "law_rows",
           "LAW_COLUMNS", "law_fits", "CONDUCTANCE_UNITS"]

#: Units of the conductance: areal (a conductance) and sections (per unit length).
CONDUCTANCE_UNITS = {True: "W K-1", False: "W m-1 K-1"}

FIT_FIELDS = ("sigma", "gt_k", "gt_residual", "power_a", "power_omega", "power_z",
              "power_residual", "power_omega_at_bound", "law_points", "law_h_over_sigma_min",
              "law_h_over_sigma_max")

LAW_ATTRS = {
    "h_over_sigma": ("1", "nominal separation h/sigma: mean gap over the nominal area "
                          "(contact nodes count 0) over the Sq of the solved surface"),
    "asperity_pressure": ("MPa", "asperity contact pressure p_c: force over the nominal "
                                 "area (sections: over the section length)"),
    "sigma": ("mm", "Sq of the solved surface (the composite with --counter): RMS about the "
                    "mean"),
    "gt_k": ("1", "Greenwood-Tripp fit p_c = K E* F_5/2(h/sigma): K"),
    "gt_residual": ("1", "Greenwood-Tripp fit: RMS of ln p_c - ln p_fit over the fitted steps"),
    "power_a": ("MPa", "power fit p_c = A (Omega - h/sigma)^z: A"),
    "power_omega": ("1", "power fit p_c = A (Omega - h/sigma)^z: Omega"),
    "power_z": ("1", "power fit p_c = A (Omega - h/sigma)^z: z"),
    "power_residual": ("1", "power fit: RMS of ln p_c - ln p_fit over the fitted steps"),
    "power_omega_at_bound": ("1", "1 when the power fit's Omega lies at the end of the "
                                  "searched interval (not determined by the steps), else 0"),
    "law_points": ("1", "steps in the contact-law fits (p_c > 0, contact fraction > 0)"),
    "law_h_over_sigma_min": ("1", "smallest h/sigma of the fitted steps"),
    "law_h_over_sigma_max": ("1", "largest h/sigma of the fitted steps"),
}


def conductance_attrs(areal: bool) -> dict:
    """Units, long name (and for sections the reference-length caveat) of ``conductance``."""
    if areal:
        return {"units": CONDUCTANCE_UNITS[True],
                "long_name": "thermal contact conductance C = k_h K / E* of the map, from "
                             "the exact stiffness K (Barber's analogy)"}
    return {"units": CONDUCTANCE_UNITS[False],
            "long_name": "thermal contact conductance per unit length C = k_h K / E* of the "
                         "section, from the exact plane-strain stiffness K per length",
            "comment": "plane strain: the stiffness, hence this conductance, depends on the "
                       "reference length l of the logarithmic kernel (SPEC Sec. 4; attribute "
                       "reference_length_mm); an areal sweep's conductance does not"}


def _attrs(name):
    units, long_name = LAW_ATTRS[name]
    return {"units": units, "long_name": long_name}


def _fit(h, p, a, sigma, contact_modulus) -> dict:
    pts = law_points(h, p, a, sigma)
    gt = fit_greenwood_tripp(pts, contact_modulus)
    pw = fit_power_law(pts)
    lo, hi = pts.range
    return {"sigma": float(sigma), "gt_k": gt.K, "gt_residual": gt.residual,
            "power_a": pw.A, "power_omega": pw.omega, "power_z": pw.z,
            "power_residual": pw.residual, "power_omega_at_bound": int(pw.omega_at_bound),
            "law_points": pts.size, "law_h_over_sigma_min": lo, "law_h_over_sigma_max": hi}


def add_contact_laws(ds, *, sigma, contact_modulus: float, nominal: float,
                     conductivities=None):
    """``ds`` with the contact-law and conductance variables of the module doc.

    Parameters
    ----------
    ds : xarray.Dataset
        An areal sweep (dimension ``step``) or a section sweep (``section``, ``step``).
    sigma : float or sequence of float [mm]
        Sq of the solved map (areal) or of each section.
    contact_modulus : float [MPa]
        E'.
    nominal : float
        Nominal area [mm^2] (areal) or section length [mm].
    conductivities : (k1, k2) [W/(m K)] or None
    """
    areal = "section" not in ds.sizes
    out = ds.copy()
    force = ds["force"].values
    p = force / nominal
    h = ds["mean_gap"].values
    a = ds["contact_fraction"].values
    if areal:
        sig = float(sigma)
        fits = _fit(h, p, a, sig, contact_modulus)
        dims, fit_dims = ("step",), ()
        ratio = h / sig if sig > 0 else np.full(h.shape, math.nan)
    else:
        sig = np.asarray(sigma, dtype=float).reshape(ds.sizes["section"])
        per = [_fit(h[i], p[i], a[i], sig[i], contact_modulus) for i in range(sig.size)]
        fits = {k: np.array([f[k] for f in per]) for k in FIT_FIELDS}
        dims, fit_dims = ("section", "step"), ("section",)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(sig[:, None] > 0, h / sig[:, None], math.nan)
    out["h_over_sigma"] = (dims, ratio, _attrs("h_over_sigma"))
    out["asperity_pressure"] = (dims, p, _attrs("asperity_pressure"))
    for name in FIT_FIELDS:
        value = fits[name]
        dtype = np.int64 if name in ("law_points", "power_omega_at_bound") else float
        out[name] = (fit_dims, np.asarray(value, dtype=dtype), _attrs(name))
    out.attrs["contact_law_fits"] = (
        "per " + ("map" if areal else "section") + ": Greenwood-Tripp p_c = K E* F_5/2(h/sigma) "
        "and power p_c = A (Omega - h/sigma)^z, least squares of ln p_c over the steps with "
        "p_c > 0 and contact fraction > 0; F_n(t) = (2 pi)^-1/2 int_t^inf (s - t)^n "
        "exp(-s^2/2) ds (closed form via the parabolic cylinder function); residual = RMS "
        "of ln p_c - ln p_fit (roughcli.lubrication.laws, SPEC Sec. 13)")
    out.attrs["contact_law_h"] = (
        "h = mean_gap (mean final gap over the nominal " + ("area" if areal else "section")
        + ", contact nodes 0), sigma = Sq of the solved surface"
        + ("" if areal else " (each section's own); plane strain: under displacement control "
           "h, like g0, depends on the reference length l (SPEC Sec. 4), under load "
           "control it does not"))
    if conductivities is not None:
        k1, k2 = conductivities
        c = conductance(ds["stiffness"].values, contact_modulus, k1, k2, areal=areal)
        out["conductance"] = (dims, np.asarray(c, dtype=float), conductance_attrs(areal))
        out.attrs.update(conductance_global_attrs(k1, k2))
    return out


def conductance_global_attrs(k1: float, k2: float) -> dict:
    """Global attributes of a run with the conductance."""
    return {
        "conductivity1_W_per_m_K": float(k1), "conductivity2_W_per_m_K": float(k2),
        "harmonic_conductivity_W_per_m_K": harmonic_conductivity(k1, k2),
        "conductance_method": "C = k_h K / E*, k_h = 2 k1 k2 / (k1 + k2), E* = E'/2, K "
                              "the exact frozen-set stiffness (Barber 2003, "
                              "doi:10.1098/rspa.2002.1038; SPEC Sec. 13)",
    }


def has_contact_laws(ds) -> bool:
    """True for a sweep dataset with the contact-law variables."""
    return "h_over_sigma" in ds.variables and "gt_k" in ds.variables


#: Columns of the plain contact-law table, in order (section ones only for sections).
LAW_COLUMNS = ("y", "row", "step", "h_over_sigma", "mean_gap", "asperity_pressure",
               "contact_fraction", "stiffness", "conductance")


def law_rows(ds) -> list[dict]:
    """One dict per step (areal) or (section, step): :data:`LAW_COLUMNS` the file has."""
    names = [c for c in LAW_COLUMNS if c in ds.variables]
    values = {n: ds[n].values for n in names}
    nsec = ds.sizes.get("section")
    rows = []
    for i in range(nsec) if nsec is not None else [None]:
        for j in range(ds.sizes["step"]):
            index = {"section": i, "step": j}
            rows.append({n: plain_value(values[n][tuple(index[d] for d in ds[n].dims)])
                         for n in names})
    return rows


def law_fits(ds) -> list[dict]:
    """The fits of the map (one dict) or of each section (one per section)."""
    names = [n for n in ("y", *FIT_FIELDS) if n in ds.variables]
    if "section" not in ds.sizes:
        return [{n: plain_value(ds[n].values[()]) for n in names if n != "y"}]
    return [{n: plain_value(ds[n].values[i]) for n in names}
            for i in range(ds.sizes["section"])]
