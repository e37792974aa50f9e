"""The contact laws of a sweep on the terminal: the fits table and the plain law table.

``roughcontact summary SWEEP.nc --contact-law -f csv`` writes the table a lubrication code
reads (h/sigma, h, p_c, contact fraction, stiffness, and the conductance when the sweep
had both conductivities); ``-f json`` adds the units and the fits; ``-f table`` prints
both on stderr. The fits table is also printed under every sweep summary.
"""

from __future__ import annotations

import json
import math
import sys

from roughcli.cli._app import fail

__all__ = ["fits_table", "print_contact_law", "NO_LAWS"]

NO_LAWS = ("has no contact-law variables: make it with `roughcontact sweep` (sections or "
           "--areal) of this version")


def _fmt(v, spec):
    return "nan" if v is None or (isinstance(v, float) and not math.isfinite(v)) else spec.format(v)


def fits_table(ds):
    """A rich table of the Greenwood-Tripp and power fits (per map or per section)."""
    from rich.markup import escape
    from rich.table import Table

    from roughcli.results.contact_laws import law_fits

    table = Table(title="asperity contact laws: p_c = K E* F_5/2(h/sigma) and "
                        "p_c = A (Omega - h/sigma)^z (log least squares)", title_justify="left")
    cols = [("y\n[mm]", "y", "{:.4f}"), ("sigma\n[mm]", "sigma", "{:.4g}"),
            ("GT K\n[1]", "gt_k", "{:.5g}"), ("GT resid.\n[ln]", "gt_residual", "{:.3g}"),
            ("A\n[MPa]", "power_a", "{:.5g}"), ("Omega\n[1]", "power_omega", "{:.5g}"),
            ("z\n[1]", "power_z", "{:.5g}"), ("pow. resid.\n[ln]", "power_residual", "{:.3g}"),
            ("steps", "law_points", "{:d}"), ("h/sigma from", "law_h_over_sigma_min", "{:.4g}"),
            ("to", "law_h_over_sigma_max", "{:.4g}")]
    fits = law_fits(ds)
    cols = [c for c in cols if c[1] in fits[0]]
    for head, *_ in cols:
        table.add_column(escape(head), justify="right")
    for f in fits:
        table.add_row(*(escape(_fmt(f.get(k), spec)) for _, k, spec in cols))
    return table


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
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=f"{name}: contact law per step", title_justify="left")
    cols = [c for c in LAW_COLUMNS if c in ds.variables]
    for c in cols:
        table.add_column(escape(f"{c}\n[{ds[c].attrs.get('units', '1')}]"), justify="right")
    for r in rows:
        table.add_row(*(escape(_fmt(r[c], "{:.6g}") if not isinstance(r[c], int) else str(r[c]))
                        for c in cols))
    console.print(table)
    console.print(fits_table(ds))
