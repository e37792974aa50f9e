"""The sweeps' hook to the mixed-lubrication outputs (contact laws, conductance; SPEC 13).

One call at the end of :func:`roughcli.runs.sweep.run_sweep` and
:func:`roughcli.runs.areal_sweep.run_areal_sweep`: sigma is the Sq of the surface that was
solved (each section's own, or the whole map's; the composite with ``--counter``), the
conductivities come from the run's config.
"""

from __future__ import annotations

from roughcli.lubrication.conductance import check_conductivities
from roughcli.results.contact_laws import add_contact_laws
from roughcli.surface.composite import surface_sq

__all__ = ["with_contact_laws"]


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
    return add_contact_laws(ds, sigma=sigma, contact_modulus=prep.contact_modulus,
                            nominal=nominal, conductivities=ks)
