"""``roughcontact sweep``: chosen sections of one height map over a sequence of loads or
approaches, to one NetCDF file of contact curves (SPEC Sec. 12)."""

from __future__ import annotations

import math
import shlex
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from roughcli.cli._app import (
    EXIT_FAILED_SECTIONS,
    Terminated,
    app,
    fail,
    guarded,
    read_input,
    report_internal_errors,
    stderr_console,
    stopped,
    wrote,
)
from roughcli.cli._options import (
    AllRowsOpt,
    ArealSweepOpt,
    ConfigOpt,
    DebugOpt,
    OverwriteOpt,
    QuietOpt,
    RunValues,
    progress_callback,
    run_options,
)

__all__ = ["sweep", "parse_steps", "CurveFormat", "curves_table", "print_curves",
           "LOADS_WITH_AREAL"]

LOADS_WITH_AREAL = ("--loads are section loads in N/mm: with --areal give --mean-pressures "
                    "MPA,... (mean pressure over the map) or --approaches MM,...")


class CurveFormat(str, Enum):
    table = "table"
    csv = "csv"
    json = "json"


def parse_steps(text: str, option: str) -> list[float]:
    """``--loads`` / ``--approaches`` (:func:`roughcli.runs.sweep.parse_steps`); raises
    :class:`typer.BadParameter` naming the problem."""
    from roughcli.errors import ParameterError
    from roughcli.runs.sweep import parse_steps as parse

    try:
        return parse(text, option)
    except ParameterError as exc:
        raise typer.BadParameter(str(exc)) from None


@app.command()
@run_options("sweep")
def sweep(
    input: Annotated[Path, typer.Argument(help="Height map or profile (as for solve).", show_default=False)],
    loads: Annotated[str | None, typer.Option(help="Loads in N/mm (load control): 1,2,5,10 or a range 1:100:log12 / 0:50:lin6 (no default: give --loads or --approaches).")] = None,
    approaches: Annotated[str | None, typer.Option(help="Initial gaps g0 in mm (displacement control; positive = apart, negative = interference), same forms as --loads; needs L < 4 l (SPEC Sec. 4; no default).")] = None,
    mean_pressures: Annotated[str | None, typer.Option(help="--areal: mean pressures in MPa (load control, force = pbar x map area), same forms as --loads (e.g. 1:100:log12; no default).")] = None,
    areal: ArealSweepOpt = False,
    config: ConfigOpt = None,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="NetCDF file (default: <input stem>.sweep.nc in the current folder).")] = None,
    overwrite: OverwriteOpt = False,
    run: RunValues = None,  # the run description's options (roughcli.description)
    fmt: Annotated[CurveFormat, typer.Option("--format", "-f", help="table (stderr), csv or json (stdout) summary of the curves.")] = CurveFormat.table,
    strict: Annotated[bool, typer.Option(help="Exit 1 if any step of any section failed.")] = False,
    all_rows: AllRowsOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
):
    """Solve chosen sections for a sequence of loads or approaches; write the contact curves."""
    sections, every, all_sections = run.sections, run.every, run.all_sections
    if areal and loads is not None:
        fail(LOADS_WITH_AREAL)
    if not areal and mean_pressures is not None:
        fail("--mean-pressures is the areal sweep's loading: add --areal, or give --loads "
             "(N/mm) for sections")
    if not areal and run.flow_factors:
        fail("--flow-factors needs the solved gap of the whole map: add --areal")
    if areal:
        if (mean_pressures is None) == (approaches is None):
            fail("give exactly one of --mean-pressures (MPa) and --approaches (mm) with --areal")
        if sections is not None or every is not None or all_sections:
            fail("an areal sweep solves the whole map: drop --sections/--every/--all-sections "
                 "(or sweep the sections without --areal)")
    elif (loads is None) == (approaches is None):
        fail("give exactly one of --loads (N/mm) and --approaches (mm)")
    given, option = ((mean_pressures, "--mean-pressures") if mean_pressures is not None
                     else (loads, "--loads") if loads is not None
                     else (approaches, "--approaches"))
    try:
        steps = parse_steps(given, option)
    except typer.BadParameter as exc:
        fail(str(exc))
    from roughcli.cli._usage import build_run

    cfg = guarded(debug, build_run, config, command="sweep", areal=areal, run=run)
    _sweep(input, cfg, steps, loaded=(loads is not None or mean_pressures is not None),
           areal=areal, output=output, overwrite=overwrite, fmt=fmt, strict=strict,
           quiet=quiet, debug=debug, all_rows=all_rows)


def _sweep(input, cfg, steps, *, loaded, areal, output, overwrite, fmt, strict, quiet, debug,
           all_rows=False):
    """Prepare, sweep (the sections, or the whole map with ``areal``), write, summarise.

    One flow for both modes; only the run functions, the step count and the word in the
    progress bar differ. Exits with the documented codes on errors and interrupts.
    """
    from roughcli.config import plausibility_warnings
    from roughcli.io.output import check_output_path, target_state, write_netcdf

    if areal:
        from roughcli.runs.areal_sweep import check_areal_steps as check
        from roughcli.runs.areal_sweep import prepare_areal_sweep as prepare
        from roughcli.runs.areal_sweep import run_areal_sweep as run
    else:
        from roughcli.runs.sweep import check_steps as check
        from roughcli.runs.sweep import prepare_sweep as prepare
        from roughcli.runs.sweep import run_sweep as run

    console = stderr_console()
    for message in plausibility_warnings(cfg):
        console.print(f"roughcontact: warning: {message}", markup=False, soft_wrap=True)
    control, step_values = guarded(debug, check, steps if loaded else None,
                                   None if loaded else steps)
    out_path = output if output is not None else Path.cwd() / f"{input.stem}.sweep.nc"
    guarded(debug, check_output_path, out_path, overwrite)
    out_state = guarded(debug, target_state, out_path)
    prep = read_input(debug, prepare, input, cfg, control, step_values)
    skipped = [] if areal else [k for k, m in prep.missing.items() if m.skip]
    if skipped:  # one warning listing them, as solve (the failed steps then count them)
        from roughcli.cli.solve import skipped_warning

        console.print(skipped_warning(prep, skipped), markup=False, soft_wrap=True)
    done = [0]
    if areal:
        total, compress = len(step_values), prep.base.config.output.compress
        kwargs = ({"mean_pressures": step_values} if control == "load"
                  else {"approaches": step_values})
    else:
        total, compress = len(prep.rows) * len(step_values), prep.config.output.compress
        kwargs = {"loads": step_values} if control == "load" else {"approaches": step_values}
    command_line = "roughcontact " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    import warnings

    from roughcli.results.flow import FlowFactorWarning

    try:
        # a step without flow factors (FlowFactorWarning) becomes one line after the run;
        # any other warning is shown as before
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", FlowFactorWarning)
            with progress_callback(console, "areal sweep" if areal else "sweeping", total,
                                   quiet, done) as callback:
                ds = guarded(debug, run, input, cfg, on_step_done=callback,
                             command_line=command_line, prepared=prep, **kwargs)
        for w in caught:
            if issubclass(w.category, FlowFactorWarning):
                console.print(f"roughcontact: warning: {w.message}", markup=False,
                              soft_wrap=True)
            else:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        written = guarded(debug, write_netcdf, ds, out_path, overwrite=overwrite,
                          compress=compress, expect=out_state)
    except (KeyboardInterrupt, Terminated) as exc:
        stopped(exc, f"after {done[0]} of {total} steps", out_path, out_state)
    wrote(written)
    if not quiet or fmt != CurveFormat.table:
        print_curves(ds, fmt, console, None if quiet else written, all_rows=all_rows)
    import numpy as np

    from roughcli.solvers import SUCCESS_STATUSES

    bad = ~np.isin(ds["status"].values, list(SUCCESS_STATUSES))
    if bad.any():
        from roughcli.solvers import SKIPPED

        status = np.asarray(ds["status"].values)
        others = bad & (status != SKIPPED)
        parts = []
        if (bad & ~others).any():
            parts.append(f"{len(skipped)} sections skipped for invalid points (above)")
        if others.any():
            parts.append(f"first: {ds['status_message'].values[others][0]}")
        console.print(f"roughcontact: warning: {int(bad.sum())} of {bad.size} steps failed "
                      f"(status in the file; {'; '.join(parts)})", markup=False, soft_wrap=True)
        # an internal error is a bug: exit 1 even without --strict (the file is written)
        steps = np.ravel(ds["status"].values), np.ravel(ds["status_message"].values)
        report_internal_errors(console, [(f"step {i}", st, msg, "") for i, (st, msg)
                                         in enumerate(zip(*steps, strict=True))], debug)
        if strict:
            raise typer.Exit(EXIT_FAILED_SECTIONS)


def print_curves(ds, fmt, console, written=None, *, all_rows: bool = False):
    """The curve summary: csv/json on stdout, the table on ``console``."""
    from roughcli.results.curves import curve_rows, curves_to_json
    from roughcli.results.report import rows_to_csv, run_parameters

    rows = curve_rows(ds)
    if fmt in (CurveFormat.json, CurveFormat.csv):
        sys.stdout.write(curves_to_json(rows, run_parameters(ds)) + "\n" if fmt == CurveFormat.json
                         else rows_to_csv(rows))
        if written is not None:  # on stderr, beside the rows on stdout
            console.print(f"wrote {written}", markup=False)
        return
    console.print(curves_table(ds, rows, all_rows=all_rows, width=console.width))
    from roughcli.results.contact_laws import has_contact_laws

    if has_contact_laws(ds) and "file" not in ds.dims:  # (a batch: the csv has them per file)
        from roughcli.cli.contact_laws import fits_table

        for table in fits_table(ds, all_rows=all_rows, width=console.width):
            console.print(table)
    if written is not None:
        console.print(f"wrote {written}", markup=False)


def curves_table(ds, rows=None, *, all_rows: bool = False, width: int | None = None):
    """The tables of a sweep: one line per section and step, kappa per section (condensed
    above 50 lines: see :mod:`roughcli.cli._tables`)."""
    from rich.console import Group

    from roughcli.cli._tables import Col, build_tables, short_names
    from roughcli.results.curves import curve_rows, is_areal_sweep

    rows = rows if rows is not None else curve_rows(ds)
    if is_areal_sweep(ds) and "file" in ds.sizes:  # batch --areal --mean-pressures
        from roughcli.cli.batch import areal_sweep_batch_table

        return areal_sweep_batch_table(ds)
    if is_areal_sweep(ds):
        return _areal_curves_table(ds, rows, all_rows=all_rows, width=width)
    a = ds.attrs
    step_name = "load" if "load" in ds.variables else "approach"
    where = (f"{ds.sizes['file']} files" if "file" in ds.sizes
             else Path(str(a.get("input_file", ""))).name)
    title = (f"{where}: sweep over {ds.sizes['step']} "
             f"{'loads' if step_name == 'load' else 'approaches'}, "
             f"E' = {float(a.get('contact_modulus_MPa', math.nan)):.6g} MPa, "
             f"l = {a.get('reference_length_mm')} mm, solver {a.get('solver')}")
    if a.get("sections_chosen"):
        title += f"; sections: {a['sections_chosen']}"
    if "file" in ds.sizes and rows:
        for r, name in zip(rows, short_names([r["file"] for r in rows]), strict=True):
            r["file"] = name
    cols = [*([Col("file", "file", "{}", "", 0, text=True)] if "file" in ds.sizes else []),
            Col("y", "y", "{:.4f}", "mm", 0),
            (Col("load", "load", "{:.4g}", "N/mm", 0) if step_name == "load"
             else Col("g0 req.", "approach", "{:.4g}", "length", 0)),
            Col("force", "force", "{:.4g}", "N/mm", 0), Col("g0", "g0", "{:.4g}", "length", 2),
            Col("contact", "contact_fraction", "{:.2%}", "%", 0),
            Col("half-w.", "contact_half_width", "{:.4g}", "length", 3),
            Col("mean gap", "mean_gap", "{:.4g}", "length", 2),
            Col("p max", "max_pressure", "{:.4g}", "MPa", 1),
            Col("k", "stiffness", "{:.4g}", "N/mm/mm", 3),
            *([Col("plastic", "plastic_fraction", "{:.2%}", "%", 1)]
              if "plastic_fraction" in ds.variables else []),
            Col("kappa", "kappa", "{:.3g}", "1", 2),
            Col("status", "status_message", "{}", "", 1, text=True)]
    return Group(*build_tables(title, cols, rows, all_rows=all_rows, width=width,
                               what="steps", blank={"kappa": lambda r: r.get("step") != 0}))


def _areal_curves_table(ds, rows, *, all_rows: bool = False, width: int | None = None):
    """The table of an areal sweep: one line per step, the map's kappa in the title."""
    from rich.console import Group

    from roughcli.cli._tables import Col, build_tables

    a = ds.attrs
    load = "target_mean_pressure" in ds.variables
    title = (f"{Path(str(a.get('input_file', ''))).name}: areal sweep over {ds.sizes['step']} "
             f"{'mean pressures' if load else 'approaches'}, "
             f"E' = {float(a.get('contact_modulus_MPa', math.nan)):.6g} MPa, "
             f"h'rms = {float(ds['rms_slope']):.4g}, kappa = {float(ds['kappa']):.3g} "
             f"({int(ds['kappa_points'])} steps)")
    cols = [(Col("pbar req.", "target_mean_pressure", "{:.4g}", "MPa", 0) if load
             else Col("g0 req.", "approach", "{:.4g}", "length", 0)),
            Col("force", "force", "{:.4g}", "N", 0),
            Col("pbar", "mean_pressure", "{:.4g}", "MPa", 1),
            Col("g0", "g0", "{:.4g}", "length", 2),
            Col("contact", "contact_fraction", "{:.2%}", "%", 0),
            Col("mean gap", "mean_gap", "{:.4g}", "length", 2),
            Col("p max", "max_pressure", "{:.4g}", "MPa", 1),
            Col("k", "stiffness", "{:.4g}", "N/mm", 3),
            *([Col("plastic", "plastic_fraction", "{:.2%}", "%", 1)]
              if "plastic_fraction" in ds.variables else []),
            # --flow-factors: the Reynolds inputs per step (they were in csv/json only)
            *([Col("h/sigma", "flow_h_over_sigma", "{:.4g}", "1", 2),
               Col("phi_x", "flow_factor_x", "{:.4g}", "1", 1),
               Col("phi_y", "flow_factor_y", "{:.4g}", "1", 1),
               Col("phi_s", "shear_flow_factor", "{:.4g}", "1", 2)]
              if "flow_factor_x" in ds.variables else []),
            Col("status", "status_message", "{}", "", 1, text=True)]
    return Group(*build_tables(title, cols, rows, all_rows=all_rows, width=width,
                               what="steps"))
