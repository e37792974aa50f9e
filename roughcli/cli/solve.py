"""``roughcontact solve``: chosen y-sections of one height map to a NetCDF file."""

from __future__ import annotations

import math
import numbers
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
    ArealOpt,
    ConfigOpt,
    DebugOpt,
    FormatOpt,
    OutputFormat,
    OverwriteOpt,
    QuietOpt,
    RunValues,
    parse_g0,
    progress_callback,
    resolve_format,
    run_options,
)

__all__ = ["solve", "summary_table", "print_summary", "SummaryFormat"]


class SummaryFormat(str, Enum):
    """The old ``--summary`` spelling (hidden alias of ``--format``; ``none`` = no table)."""

    table = "table"
    json = "json"
    csv = "csv"
    none = "none"


@app.command()
@run_options("solve")
def solve(
    input: Annotated[Path, typer.Argument(help="Height map or profile: HDF5, NetCDF, X3P, text matrix, line scan (see docs/formats.md).",
                                          show_default=False)],
    config: ConfigOpt = None,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="NetCDF result file (default: <input stem>.contact.nc in the current folder).", show_default=False)] = None,
    overwrite: OverwriteOpt = False,
    areal: ArealOpt = False,
    run: RunValues = None,  # the run description's options (roughcli.description)
    fmt: FormatOpt = OutputFormat.table,
    summary: Annotated[SummaryFormat | None, typer.Option(hidden=True, help="Old spelling of --format (none: no table).")] = None,
    json_output: Annotated[bool, typer.Option("--json", hidden=True, help="Same as --format json.")] = False,
    strict: Annotated[bool, typer.Option(help="Exit 1 if any section failed.")] = False,
    all_rows: AllRowsOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
):
    """Solve the contact problem on chosen y-sections of a height map; write NetCDF.

    --format table prints the per-section table on stderr; csv or json print the rows on
    stdout (for scripts). Messages always go to stderr.
    """
    if summary is not None:  # the old spelling
        summary = SummaryFormat(summary)
    else:
        summary = SummaryFormat(resolve_format(fmt, json_output).value)
    parse_g0(run.g0)  # a bad --g0 is a usage error, before anything is read
    from roughcli.cli._usage import build_run

    cfg = guarded(debug, build_run, config, command="solve", areal=areal, run=run)
    if not areal and cfg.body1.conductivity is not None:
        fail("the contact conductance needs the exact stiffness, which `sweep` (per section "
             "and step) and `solve --areal` compute: use one of them, or drop "
             "--conductivity1/--conductivity2 (body1/body2.conductivity)")
    from roughcli.config import plausibility_warnings

    for message in plausibility_warnings(cfg):
        stderr_console().print(f"roughcontact: warning: {message}", markup=False, soft_wrap=True)
    from roughcli.io.output import (
        check_output_path,
        default_output_path,
        target_state,
        write_netcdf,
    )
    from roughcli.runs.pipeline import prepare, run

    if areal:
        from roughcli.cli.areal import solve_areal_command

        solve_areal_command(input, cfg, output, overwrite=overwrite, summary=summary.value,
                            quiet=quiet, strict=strict, debug=debug,
                            command_line="roughcontact " + " ".join(shlex.quote(a) for a in sys.argv[1:]))
        return
    out_path = output if output is not None else default_output_path(input)
    guarded(debug, check_output_path, out_path, overwrite, inputs=[input])
    out_state = guarded(debug, target_state, out_path)
    prep = read_input(debug, prepare, input, cfg)
    skipped = [k for k, m in prep.missing.items() if m.skip]
    filled = sum(m.n_filled for m in prep.missing.values())
    if filled and not quiet:
        stderr_console().print(f"roughcontact: note: {filled} invalid points filled by linear "
                               f"interpolation along x (--missing interpolate)", markup=False)
    if skipped:
        stderr_console().print(skipped_warning(prep, skipped), markup=False, soft_wrap=True)

    console = stderr_console()
    done = [0]
    total = len(prep.rows)
    command_line = "roughcontact " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    stage = [""]  # what runs after the last section, for the line a signal prints
    try:
        with progress_callback(console, "solving sections", total, quiet, done) as callback:
            def section_done(i, n, item):
                callback(i, n, item)
                if i == n and cfg.stress.enabled:  # the stresses of every section follow
                    stage[0] = ", during the subsurface stresses"

            result = guarded(debug, run, input, cfg, on_section_done=section_done,
                             command_line=command_line, prepared=prep)
        stage[0] = ""
        written = guarded(debug, write_netcdf, result.dataset, out_path, overwrite=overwrite,
                          compress=cfg.output.compress, expect=out_state)
    except (KeyboardInterrupt, Terminated) as exc:
        stopped(exc, f"after {done[0]} of {total} sections{stage[0]}", out_path, out_state)
    wrote(written)

    failed = result.failed
    from roughcli.solvers import NO_CONTACT, STATUS_MESSAGES

    if prep.load is None and all(s.status == NO_CONTACT for s in result.sections):
        peak = max(s.highest_asperity for s in result.sections)
        from roughcli.results.report import format_length as length

        console.print(f"roughcontact: note: {STATUS_MESSAGES[NO_CONTACT]} on any section: "
                      f"g0 = {length(prep.g0)} is above the highest asperity "
                      f"({length(peak)}); lower --g0 (in mm: 0.2 Sq = {0.2 * prep.sq:.4g} mm "
                      f"= {length(0.2 * prep.sq)}) or give --load",
                      markup=False, soft_wrap=True)
    if result.dataset.attrs.get("edge_load_sections", "none") != "none":
        console.print(edge_load_line(result.dataset, total), markup=False, soft_wrap=True)
    if not quiet or summary in (SummaryFormat.json, SummaryFormat.csv):
        print_summary(result.dataset, summary, console, None if quiet else written,
                      all_rows=all_rows)
    if failed:
        console.print(failed_line(failed, total, set(skipped)), markup=False, soft_wrap=True)
        report_internal_errors(console, [(f"y={s.y:g}", s.status, s.status_message,
                                          s.traceback) for s in failed], debug)
        if strict:
            raise typer.Exit(EXIT_FAILED_SECTIONS)


def skipped_warning(prep, skipped) -> str:
    """One warning for every section skipped for invalid points: their y (the first five,
    then how many more) and the first one's reason (the others' are in status_message)."""
    from roughcli.results.report import format_length, format_lengths

    dy = prep.heightmap.dy
    first = prep.missing[skipped[0]].message
    why = first.split(" skipped: ", 1)[-1]
    return (f"roughcontact: warning: {len(skipped)} of {len(prep.rows)} sections skipped for "
            f"invalid points (y = {format_lengths([k * dy for k in skipped])}); the first, "
            f"y = {format_length(skipped[0] * dy)}: {why}")


def edge_load_line(ds, total: int) -> str:
    """The edge-loading warning of a solve: which sections (y in display units, the first
    five) and the range of their shares (the file's ``edge_load_warning``)."""
    import numpy as np

    from roughcli.cli._tables import flat_edge_hint
    from roughcli.results.report import format_lengths

    share = np.asarray(ds["edge_load_share"].values, dtype=float)
    over = np.isfinite(share) & (share > float(ds.attrs["edge_load_threshold"]))
    ys = np.asarray(ds["y"].values, dtype=float)[over]
    return (f"roughcontact: warning: {len(ys)} of {total} sections (y = {format_lengths(ys)}): "
            f"{ds.attrs['edge_load_warning']}{flat_edge_hint(ds.attrs)}")


def failed_line(failed, total: int, skipped_rows: set) -> str:
    """One warning for the failed sections: those skipped for invalid points are counted
    (their warning came first), the others listed with y and status (the first five)."""
    from roughcli.results.report import format_length

    others = [s for s in failed if s.row not in skipped_rows]
    parts = []
    if len(others) < len(failed):
        parts.append(f"{len(failed) - len(others)} skipped for invalid points (above)")
    if others:
        listing = ", ".join(f"y = {format_length(s.y)} ({s.status_message})" for s in others[:5])
        more = f" and {len(others) - 5} more" if len(others) > 5 else ""
        parts.append(f"{listing}{more}")
    return f"roughcontact: warning: {len(failed)} of {total} sections failed: {'; '.join(parts)}"


def print_summary(ds, fmt, console, written=None, *, all_rows: bool = False):
    from roughcli.results.report import rows_to_csv, rows_to_json, run_parameters, summary_rows

    if fmt == SummaryFormat.none:
        return
    rows = summary_rows(ds)
    if fmt == SummaryFormat.json:
        sys.stdout.write(rows_to_json(rows, run_parameters(ds)) + "\n")
    elif fmt == SummaryFormat.csv:
        sys.stdout.write(rows_to_csv(rows))
    else:
        console.print(summary_table(ds, rows, all_rows=all_rows, width=console.width))
    if written is not None:  # on stderr, also beside csv/json rows on stdout (as batch)
        console.print(f"wrote {written}", markup=False)


def summary_table(ds, rows=None, *, all_rows: bool = False, width: int | None = None):
    """The per-section results as rich tables (condensed above 50 rows: see
    :mod:`roughcli.cli._tables`)."""
    from rich.console import Group

    from roughcli.cli._tables import Col, build_tables, short_names
    from roughcli.results.report import summary_rows

    rows = rows if rows is not None else summary_rows(ds)
    a = ds.attrs
    source = (Path(str(a["input_file"])).name if "input_file" in a
              else f"batch of {ds.sizes.get('file', 0)} files")
    title = (f"{source}: {a.get('control', '')} control, "
             f"E' = {float(a.get('contact_modulus_MPa', math.nan)):.6g} MPa, "
             f"l = {a.get('reference_length_mm')} mm, solver {a.get('solver')}")
    chosen = a.get("sections_chosen")
    if chosen:
        title += f"; sections: {chosen}"
    cols = [Col("y", "y", "{:.4f}", "mm", 0), Col("force", "force", "{:.4g}", "N/mm", 0),
            Col("p max", "max_pressure", "{:.4g}", "MPa", 0),
            Col("peak", "highest_asperity", "{:.4g}", "length", 3),
            Col("contact", "contact_fraction", "{:.2%}", "%", 0),
            Col("half-w.", "contact_half_width", "{:.4g}", "length", 2),
            Col("g0", "g0", "{:.4g}", "length", 2),
            Col("penetr.", "max_penetration", "{:.0e}", "mm", 5),
            Col("|p e|", "max_complementarity", "{:.0e}", "N/mm", 5),
            Col("time", "solve_time", "{:.3f}", "s", 4),
            Col("status", "status_message", "{}", "", 1, text=True)]
    if rows and "file" in rows[0]:
        for r, name in zip(rows, short_names([r["file"] for r in rows]), strict=True):
            r["file"] = name
        cols.insert(0, Col("file", "file", "{}", "", 0, text=True))
    hardness = a.get("hardness1_MPa")
    if isinstance(hardness, numbers.Real):  # a capped run: the plastic share
        title += f", H = {float(hardness):.6g} MPa"
        for r in rows:
            length, contact = r.get("plastic_length"), r.get("contact_length")
            r["plastic_share"] = (length / contact if length is not None and contact
                                  else (0.0 if contact == 0 else None))
        cols.insert(3, Col("plastic", "plastic_share", "{:.1%}", "% of contact", 1))
    if rows and "max_von_mises" in rows[0]:  # solve --stress
        cols[-2:-2] = [Col("vM max", "max_von_mises", "{:.4g}", "MPa", 1),
                       Col("vM depth", "max_von_mises_depth", "{:.4g}", "length", 1),
                       Col("shear max", "max_shear", "{:.4g}", "MPa", 2)]
    return Group(*build_tables(title, cols, rows, all_rows=all_rows, width=width,
                               what="sections"))
