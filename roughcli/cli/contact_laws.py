"""The contact laws of a sweep on the terminal: the fits table and the plain law table.

``roughcontact summary SWEEP.nc --contact-law -f csv`` writes the table a lubrication code
reads (h/sigma, h, p_c, contact fraction, stiffness, and the conductance when the sweep
had both conductivities); ``-f json`` adds the units and the fits; ``-f table`` prints
both on stderr. The fits table is also printed under every sweep summary.
"""

from __future__ import annotations

import json
import sys

from roughcli.cli._app import fail

__all__ = ["fits_table", "print_contact_law", "NO_LAWS"]

NO_LAWS = ("has no contact-law variables: make it with `roughcontact sweep` (sections or "
           "--areal) of this version")


def fits_table(ds, *, all_rows: bool = False, width: int | None = None):
    """The Greenwood-Tripp and power fits (per map or per section) as terminal tables.

    Built like every table (:func:`roughcli.cli._tables.build_tables`): condensed above
    50 sections, sigma in mm, um or nm, plain text.
    """
    from roughcli.cli._tables import Col, build_tables
    from roughcli.results.contact_laws import law_fits

    cols = [Col("y", "y", "{:.4f}", "mm", 0), Col("sigma", "sigma", "{:.4g}", "length", 1),
            Col("GT K", "gt_k", "{:.5g}", "1", 0),
            Col("GT resid.", "gt_residual", "{:.3g}", "ln", 2),
            Col("A", "power_a", "{:.5g}", "MPa", 0), Col("Omega", "power_omega", "{:.5g}", "1", 0),
            Col("z", "power_z", "{:.5g}", "1", 0),
            Col("pow. resid.", "power_residual", "{:.3g}", "ln", 2),
            Col("steps", "law_points", "{:.0f}", "", 3),
            Col("h/sigma from", "law_h_over_sigma_min", "{:.4g}", "1", 3),
            Col("to", "law_h_over_sigma_max", "{:.4g}", "1", 3)]
    fits = law_fits(ds)
    cols = [c for c in cols if c.key in fits[0]]
    notes = None
    at_bound = [f for f in fits if f.get("power_omega_at_bound") == 1]
    if at_bound:  # a degenerate power fit: Omega is not determined by the steps
        for f in fits:
            f["power_fit"] = "Omega at bound" if f.get("power_omega_at_bound") == 1 else "ok"
        cols.insert([c.key for c in cols].index("power_residual") + 1,
                    Col("power fit", "power_fit", "{}", "", 0, text=True))
        where = ("the map" if "y" not in fits[0] else
                 f"{len(at_bound)} of {len(fits)} sections")
        notes = [f"power fit of {where}: Omega at the end of the searched interval, so the "
                 f"steps do not determine it (A, Omega, z describe the fitted h/sigma range "
                 f"only; sweep to higher loads to fix Omega; the Greenwood-Tripp fit is an "
                 f"alternative only where its residual, GT resid., is small too)"]
    return build_tables("asperity contact laws: p_c = K E* F_5/2(h/sigma) and "
                        "p_c = A (Omega - h/sigma)^z (log least squares)", cols, fits,
                        all_rows=all_rows, width=width, what="sections", notes=notes)


def print_contact_law(ds, fmt: str, console, name: str) -> None:
    """The plain law table: csv / json on stdout, a rich table on ``console``."""
    from roughcli.results.contact_laws import LAW_COLUMNS, has_contact_laws, law_fits, law_rows
    from roughcli.results.report import rows_to_csv

    if not has_contact_laws(ds):
        fail(f"{name!r} {NO_LAWS}")
    rows = law_rows(ds)
    if fmt == "csv":
        sys.stdout.write(rows_to_csv(rows))
        return
    if fmt == "json":
        units = {c: ds[c].attrs.get("units", "1") for c in LAW_COLUMNS if c in ds.variables}
        sys.stdout.write(json.dumps({"units": units, "steps": rows, "fits": law_fits(ds)},
                                    indent=2, default=str) + "\n")
        return
    from roughcli.cli._tables import Col, build_tables

    cols = [Col(c, c, "{:.6g}", ds[c].attrs.get("units", "1"), 0)
            for c in LAW_COLUMNS if c in ds.variables]
    for table in build_tables(f"{name}: contact law per step", cols, rows, width=console.width,
                              what="steps"):
        console.print(table)
    for table in fits_table(ds, width=console.width):
        console.print(table)
