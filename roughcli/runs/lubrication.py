"""The sweeps' hook to the mixed-lubrication outputs (contact laws, conductance; SPEC 13).

One call at the end of :func:`roughcli.runs.sweep.run_sweep` and
:func:`roughcli.runs.areal_sweep.run_areal_sweep`: sigma is the Sq of the surface that was
solved (each section's own, or the whole map's; the composite with ``--counter``), the
conductivities come from the run's config.
"""

from __future__ import annotations

from roughcli.lubrication.conductance import check_conductivities
from roughcli.results.contact_laws import (
    add_contact_laws,
    conductance_attrs,
    conductance_global_attrs,
)
from roughcli.surface.composite import surface_sq

__all__ = ["with_contact_laws", "with_areal_conductance"]


def with_contact_laws(ds, prep, heights, nominal: float):
    """``ds`` with the contact laws and (given both conductivities) the conductance.

    Parameters
    ----------
    ds : xarray.Dataset
        The sweep's dataset.
    prep : roughcli.runs.pipeline.PreparedRun
        The run's preparation (config, E').
    heights : ndarray (areal map) or list of ndarray (one per section) [mm]
        The solved heights.
    nominal : float
        Map area [mm^2] (areal) or section length [mm].
    """
    cfg = prep.config
    if "section" in ds.sizes:
        sigma = [surface_sq(z) for z in heights]
    else:
        sigma = surface_sq(heights)
    ks = check_conductivities(cfg.get("body1.conductivity"), cfg.get("body2.conductivity"))
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy arrays only: xarray need not import dask to see it
        return add_contact_laws(ds, sigma=sigma, contact_modulus=prep.contact_modulus,
                                nominal=nominal, conductivities=ks)


def with_areal_conductance(result, op, solution, prep):
    """An areal solve's result with ``stiffness`` [N/mm] and ``conductance`` [W/K] scalars.

    Only with both conductivities (the exact stiffness costs a solve on the contact set:
    :func:`roughcli.solvers.areal.areal_stiffness`); NaN when the solve failed.
    """
    import dataclasses
    import math

    from roughcli.errors import SolverError
    from roughcli.lubrication.conductance import conductance
    from roughcli.results.curves import AREAL_SWEEP_ATTRS
    from roughcli.solvers.areal import areal_stiffness

    cfg = prep.config
    ks = check_conductivities(cfg.get("body1.conductivity"), cfg.get("body2.conductivity"))
    if ks is None:
        return result
    k = math.nan
    if solution.success:
        try:
            k = areal_stiffness(op, solution.contact & ~solution.plastic)[0]
        except SolverError:  # K_AA not positive definite to round-off, as in the sweep
            k = math.nan
    units, long_name = AREAL_SWEEP_ATTRS["stiffness"]
    c = conductance(k, prep.contact_modulus, *ks, areal=True)
    extra = {"stiffness": (k, {"units": units, "long_name": long_name}),
             "conductance": (c, conductance_attrs(True))}
    attrs = dict(result.attrs) | conductance_global_attrs(*ks)
    return dataclasses.replace(result, extra=extra, attrs=attrs)
