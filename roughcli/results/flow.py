"""Flow-factor variables of an areal sweep (SPEC Sec. 13): names, units, long names.

:func:`step_flow_factors` turns one solved step into its flow factors
(:mod:`roughcli.lubrication.flow`), :func:`with_flow_factors` adds them to the areal
sweep's dataset on ``step``, with the percolation point and the boundary conditions, the
shear convention and the discretisation as attributes. ``percolation_step`` is -1 when
no step stops the flow (the threshold then lies beyond the last step).

A flow solve that fails (:class:`~roughcli.errors.SolverError`) costs only its own step:
NaN flow factors, ``flow_status`` 1 with the solver's message in ``flow_status_message``,
and a :class:`FlowFactorWarning` naming the step and its load; a step whose contact solve
failed has ``flow_status`` 2 and NaN too. The other steps are unaffected.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from roughcli.errors import SolverError
from roughcli.lubrication.flow import (
    FLOW_BOUNDARY_CONDITIONS,
    FLOW_DISCRETISATION,
    SHEAR_CONVENTION,
    choose_method,
    flow_factors,
    percolation_point,
    solved_gap,
    solver_description,
)

__all__ = ["FLOW_ATTRS", "FLOW_STEP_FIELDS", "FLOW_STATUS", "FlowFactorWarning",
           "step_flow_factors", "with_flow_factors", "surface_sigma", "has_flow_factors",
           "percolation_text"]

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
    "flow_status": ("", "flow-factor status of the step (flag_meanings; not 0: the flow "
                        "factors of the step are NaN)"),
    "flow_status_message": ("", "why the step has no flow factors (empty when it has)"),
}
FLOW_STEP_FIELDS = ("flow_factor_x", "flow_factor_y", "shear_flow_factor", "flow_h_over_sigma")
#: flow_status code -> meaning
FLOW_STATUS = {0: "ok", 1: "flow solve failed", 2: "contact solve failed"}


class FlowFactorWarning(UserWarning):
    """A step of an areal sweep has no flow factors (its flow solve failed)."""


def surface_sigma(heights) -> float:
    """Sq [mm] of the solved surface: RMS of the heights about their mean."""
    z = np.asarray(heights, dtype=float)
    return float(np.sqrt(np.mean((z - z.mean()) ** 2)))


def step_flow_factors(solution, dx: float, dy: float, sigma: float, *, step: int = 0,
                      load: str = "") -> dict:
    """The :data:`FLOW_STEP_FIELDS`, ``flow_status`` and ``flow_status_message`` of a step.

    NaN flow factors when the contact solve failed (status 2) or the flow solve raised
    :class:`~roughcli.errors.SolverError` (status 1, with a :class:`FlowFactorWarning`
    naming ``step`` and ``load``, e.g. "mean pressure 20 MPa").
    """
    g = solved_gap(solution.final_gap, solution.contact)
    method = choose_method(*g.shape)  # one grid for every step: the same choice
    if not solution.success:
        return dict.fromkeys(FLOW_STEP_FIELDS, math.nan) | {
            "flow_status": 2, "flow_status_message": "contact solve failed",
            "flow_method": method}
    try:
        ff = flow_factors(g, dx, dy, sigma, method=method)
    except SolverError as exc:
        where = f"step {step}" + (f" ({load})" if load else "")
        warnings.warn(f"{where}: no flow factors, NaN recorded: {exc}", FlowFactorWarning,
                      stacklevel=2)
        return dict.fromkeys(FLOW_STEP_FIELDS, math.nan) | {
            "flow_status": 1, "flow_status_message": str(exc), "flow_method": method}
    return {"flow_factor_x": ff.phi_x, "flow_factor_y": ff.phi_y,
            "shear_flow_factor": ff.phi_s, "flow_h_over_sigma": ff.mean_gap / sigma,
            "flow_status": 0, "flow_status_message": "", "flow_method": method}


def with_flow_factors(ds, records: list[dict], sigma: float):
    """``ds`` (an areal sweep) with the flow-factor variables of ``records`` (one per step)."""
    out = ds.copy()
    for name in FLOW_STEP_FIELDS:
        out[name] = ("step", np.array([r[name] for r in records], dtype=float),
                     _attrs(name))
    status_attrs = _attrs("flow_status")
    del status_attrs["units"]
    status_attrs["flag_values"] = np.array(sorted(FLOW_STATUS), dtype=np.int32)
    status_attrs["flag_meanings"] = " ".join(FLOW_STATUS[c].replace(" ", "_")
                                             for c in sorted(FLOW_STATUS))
    out["flow_status"] = ("step", np.array([r["flow_status"] for r in records],
                                           dtype=np.int32), status_attrs)
    message_attrs = _attrs("flow_status_message")
    del message_attrs["units"]
    out["flow_status_message"] = ("step", np.array([r["flow_status_message"]
                                                    for r in records], dtype=object),
                                  message_attrs)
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
        flow_factor_solver="; ".join(solver_description(m) for m in sorted(
            {r["flow_method"] for r in records})),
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
