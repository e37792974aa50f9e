"""``roughcontact summary``: the per-section results and the run's parameters of a result."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from roughcli.cli._app import app, guarded, stderr_console
from roughcli.cli._options import (
    AllRowsOpt,
    DebugOpt,
    FormatOpt,
    JsonAliasOpt,
    OutputFormat,
    resolve_format,
)

__all__ = ["summary", "parameters_table"]


@app.command()
def summary(
    result: Annotated[Path, typer.Argument(help="Result file (.nc) written by `roughcontact` solve, sweep or batch.",
                                           show_default=False)],
    fmt: FormatOpt = OutputFormat.table,
    json_output: JsonAliasOpt = False,
    all_rows: AllRowsOpt = False,
    contact_law: Annotated[bool, typer.Option("--contact-law", help="A sweep's contact law per step (h/sigma, h, p_c, contact fraction, stiffness, conductance) for a lubrication code: -f csv for the plain table.")] = False,
    debug: DebugOpt = False,
):
    """Print the per-section results and the run's parameters of a result file.

    --format table prints both tables on stderr; csv (the rows) or json (rows and
    parameters) go to stdout.
    """
    fmt = resolve_format(fmt, json_output)
    from roughcli.plots import open_result

    ds = guarded(debug, open_result, result, allow_batch=True)
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy data read into memory: xarray need not import dask
        _print_summary(ds, result, fmt, all_rows=all_rows, contact_law=contact_law)


def _print_summary(ds, result: Path, fmt, *, all_rows: bool, contact_law: bool) -> None:
    from roughcli.results.curves import is_sweep
    from roughcli.results.report import rows_to_csv, rows_to_json, run_parameters, summary_rows

    if contact_law:
        from roughcli.cli._app import fail
        from roughcli.cli.contact_laws import NO_LAWS, print_contact_law

        if not is_sweep(ds):
            fail(f"{result.name!r} {NO_LAWS}")
        if "file" in ds.dims:
            fail(f"{result.name!r} is a batch of {ds.sizes['file']} files: the contact-law "
                 f"table is per sweep file; run `roughcontact sweep` on one file, or read the "
                 f"curves of every file with `summary {result.name} -f csv`")
        print_contact_law(ds, fmt.value, stderr_console(), result.name)
        return
    if is_sweep(ds):  # a file from `roughcontact sweep`: the curves, one row per step
        from roughcli.cli.sweep import CurveFormat, print_curves

        console = stderr_console()
        print_curves(ds, CurveFormat(fmt.value), console, all_rows=all_rows)
        from roughcli.results.flow import has_flow_factors, percolation_text

        if fmt == OutputFormat.table and has_flow_factors(ds):
            console.print(percolation_text(ds), markup=False, soft_wrap=True)
        if fmt == OutputFormat.table:
            console.print(parameters_table(ds))
        return
    from roughcli.results.areal import is_areal

    if is_areal(ds):
        from roughcli.cli.areal import print_areal_summary

        console = stderr_console()
        print_areal_summary(ds, fmt.value, console)
        if fmt == OutputFormat.table:
            console.print(parameters_table(ds))
        return
    rows = summary_rows(ds)
    if fmt == OutputFormat.csv:
        sys.stdout.write(rows_to_csv(rows))
        return
    if fmt == OutputFormat.json:
        sys.stdout.write(rows_to_json(rows, run_parameters(ds)) + "\n")
        return
    from roughcli.cli.solve import summary_table

    console = stderr_console()
    console.print(summary_table(ds, rows, all_rows=all_rows, width=console.width))
    console.print(parameters_table(ds))


def parameters_table(ds):
    """A rich table of the run's global attributes (how the result was made)."""
    from rich.markup import escape
    from rich.table import Table

    from roughcli.results.report import run_parameters

    table = Table(title="run parameters", title_justify="left")
    table.add_column("parameter", no_wrap=True)
    table.add_column("value", overflow="fold")
    for key, value in run_parameters(ds).items():
        table.add_row(escape(str(key)), escape("" if value is None else f"{value}"))
    return table
