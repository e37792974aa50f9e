"""Flow-factor variables of an areal sweep (SPEC Sec. 13): names, units, long names.

:func:`step_flow_factors` turns one solved step into its flow factors
(:mod:`roughcli.lubrication.flow`), :func:`with_flow_factors` adds them to the areal
sweep's dataset on ``step``, with the percolation point and the boundary conditions, the
shear convention and the discretisation as attributes. ``percolation_step`` is -1 when
no step stops the flow (the threshold then lies beyond the last step).
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.lubrication.flow import (
    FLOW_BOUNDARY_CONDITIONS,
    FLOW_DISCRETISATION,
    SHEAR_CONVENTION,
    flow_factors,
    percolation_point,
    solved_gap,
)

__all__ = ["FLOW_ATTRS", "FLOW_STEP_FIELDS", "step_flow_factors", "with_flow_factors",
           "surface_sigma", "has_flow_factors", "percolation_text"]

#: name -> (units, long_name)
FLOW_ATTRS = {
    "flow_factor_x": ("1", "pressure flow factor phi_x of the solved gap: mean flow along x / "
                           "(h^3 / Lx), Patir and Cheng 1978"),
    "flow_factor_y": ("1", "pressure flow factor phi_y of the solved gap: mean flow along y / "
                           "(h^3 / Ly)"),
    "shear_flow_factor": ("1", "shear flow factor phi_s = (2 q / U - h) / sigma, smooth face "
                               "sliding along +x over the stationary measured surface"),
    "flow_h_over_sigma": ("1", "h / sigma of the flow factors: mean gap (contacts as 0) / Sq "
                               "of the solved surface"),
    "flow_sigma": ("mm", "sigma: Sq of the solved surface (levelled heights)"),
    "percolation_step": ("1", "first step where phi_x or phi_y is zero (no open path from "
                              "inlet to outlet); -1: the flow never stops"),
    "percolation_contact_fraction": ("1", "contact fraction at percolation_step (NaN: the "
                                          "flow never stops)"),
}
FLOW_STEP_FIELDS = ("flow_factor_x", "flow_factor_y", "shear_flow_factor", "flow_h_over_sigma")


def surface_sigma(heights) -> float:
    """Sq [mm] of the solved surface: RMS of the heights about their mean."""
    z = np.asarray(heights, dtype=float)
    return float(np.sqrt(np.mean((z - z.mean()) ** 2)))


def step_flow_factors(solution, dx: float, dy: float, sigma: float) -> dict:
    """The :data:`FLOW_STEP_FIELDS` of one solved step; NaN when the step failed."""
    if not solution.success:
        return dict.fromkeys(FLOW_STEP_FIELDS, math.nan)
    g = solved_gap(solution.final_gap, solution.contact)
    ff = flow_factors(g, dx, dy, sigma)
    return {"flow_factor_x": ff.phi_x, "flow_factor_y": ff.phi_y,
            "shear_flow_factor": ff.phi_s, "flow_h_over_sigma": ff.mean_gap / sigma}


def with_flow_factors(ds, records: list[dict], sigma: float):
    """``ds`` (an areal sweep) with the flow-factor variables of ``records`` (one per step)."""
    out = ds.copy()
    for name in FLOW_STEP_FIELDS:
        out[name] = ("step", np.array([r[name] for r in records], dtype=float),
                     _attrs(name))
    out["flow_sigma"] = ((), float(sigma), _attrs("flow_sigma"))
    k = percolation_point(out["flow_factor_x"].values, out["flow_factor_y"].values)
    out["percolation_step"] = ((), np.int64(k), _attrs("percolation_step"))
    cf = float(ds["contact_fraction"].values[k]) if k >= 0 else math.nan
    out["percolation_contact_fraction"] = ((), cf, _attrs("percolation_contact_fraction"))
    out.attrs.update(
        flow_factors="phi_x, phi_y, phi_s per step on the solved (deformed) gap (SPEC Sec. 13)",
        flow_factor_boundary_conditions=FLOW_BOUNDARY_CONDITIONS,
        flow_factor_shear_convention=SHEAR_CONVENTION,
        flow_factor_discretisation=FLOW_DISCRETISATION,
        flow_factor_solver="conjugate gradients (rtol 1e-9) preconditioned by pyamg smoothed "
                           "aggregation; flows through inlet and outlet (phi_s: every "
                           "cross-section) agree to 1e-6",
    )
    return out


def has_flow_factors(ds) -> bool:
    """True for an areal sweep written with ``--flow-factors``."""
    return "flow_factor_x" in ds.variables


def _attrs(name):
    units, long_name = FLOW_ATTRS[name]
    return {"units": units, "long_name": long_name}


def percolation_text(ds) -> str:
    """One line on the percolation point of an areal sweep with flow factors."""
    k = int(ds["percolation_step"])
    if k < 0:
        return (f"percolation: the flow never stops over the {ds.sizes['step']} steps "
                f"(phi_x and phi_y > 0 up to contact fraction "
                f"{float(np.nanmax(ds['contact_fraction'].values)):.4f})")
    where = (f"mean pressure {float(ds['mean_pressure'].values[k]):.4g} MPa"
             if "mean_pressure" in ds.variables else f"g0 {float(ds['g0'].values[k]):.4g} mm")
    return (f"percolation: step {k} ({where}), contact fraction "
            f"{float(ds['percolation_contact_fraction']):.4f}, h/sigma "
            f"{float(ds['flow_h_over_sigma'].values[k]):.4g}: the first step where phi_x or "
            f"phi_y is zero")
