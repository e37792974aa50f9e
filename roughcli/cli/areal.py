"""``roughcontact solve --areal``: the whole map to one NetCDF file, and its summary.

Called from :func:`roughcli.cli.solve.solve` once the flags are parsed; the same output
conventions and exit codes as the section mode (README "Errors and exit codes").
"""

from __future__ import annotations

import json
import numbers
import sys
from pathlib import Path

import typer

from roughcli.cli._app import (
    EXIT_FAILED_SECTIONS,
    Terminated,
    fail,
    guarded,
    read_input,
    report_internal_errors,
    stderr_console,
    stopped,
    wrote,
)

__all__ = ["LOAD_WITH_AREAL", "solve_areal_command", "areal_batch_report", "print_areal_summary", "areal_tables",
           "areal_csv", "areal_json"]

from roughcli.config import LOAD_WITH_AREAL  # noqa: E402  (one message: config.py)


def solve_areal_command(input: Path, cfg, output: Path | None, *, overwrite: bool,
                        summary: str, quiet: bool, strict: bool, debug: bool,
                        command_line: str) -> None:
    """Prepare, solve, write and summarise one areal run (exits on errors)."""
    from roughcli.io.output import (
        check_output_path,
        default_output_path,
        target_state,
        write_netcdf,
    )
    from roughcli.runs.areal import areal_edge_warning, prepare_areal, run_areal

    console = stderr_console()
    out_path = output if output is not None else default_output_path(input)
    guarded(debug, check_output_path, out_path, overwrite)
    out_state = guarded(debug, target_state, out_path)
    prep = read_input(debug, prepare_areal, input, cfg)
    if not quiet:
        filled = sum(m.n_filled for m in prep.base.missing.values())
        if filled:
            console.print(f"roughcontact: note: {filled} invalid points filled by linear "
                          f"interpolation along x (--missing interpolate)", markup=False)
    from roughcli.cli._options import ProgressDetail, progress_callback

    done = [0]
    total = 1 + int(prep.section_rows.size)
    what = "areal solve" + (", then sections" if total > 1 else "")
    try:
        with progress_callback(console, what, total, quiet, done) as callback:
            result = guarded(debug, run_areal, prep, command_line=command_line,
                             on_step_done=callback,
                             on_iteration=lambda k, n, r: callback(done[0], total, ProgressDetail(
                                 f"iteration {k}: residual {r:.3g} x tol")))
        if not result.success:
            _areal_failed(result, console, debug)
        ds = result.to_dataset()
        written = guarded(debug, write_netcdf, ds, out_path, overwrite=overwrite,
                          compress=cfg.output.compress, expect=out_state)
    except (KeyboardInterrupt, Terminated) as exc:
        stopped(exc, "during the areal solve" if done[0] == 0 else "during the sections",
                out_path, out_state)
    wrote(written)
    warning = areal_edge_warning(float(ds["edge_load_share"]))
    if warning:
        console.print(f"roughcontact: warning: {warning}", markup=False, soft_wrap=True)
    if not quiet or summary in ("json", "csv"):
        print_areal_summary(ds, summary, console, None if quiet else written)
    from roughcli.solvers import SUCCESS_STATUSES

    bad = [] if result.success else [f"areal ({result.scalars['status_message']})"]
    if "section_status" in ds.variables:
        bad += [f"section y={float(y):g}" for y, st in zip(ds["section_y"].values,
                                                              ds["section_status"].values,
                                                              strict=True)
                if int(st) not in SUCCESS_STATUSES]
    if bad:
        console.print(f"roughcontact: warning: failed: {', '.join(bad[:10])}", markup=False,
                      soft_wrap=True)
        # an internal error (a bug) exits 1 even without --strict, as for sections
        items = [("areal", result.scalars["status"], result.scalars["status_message"], "")]
        if "section_status" in ds.variables:
            items += [(f"section y={float(y):g}", st, "", "") for y, st in
                      zip(ds["section_y"].values, ds["section_status"].values, strict=True)]
        report_internal_errors(console, items, debug)
        if strict:
            raise typer.Exit(EXIT_FAILED_SECTIONS)


def _areal_failed(result, console, debug: bool) -> None:
    """The areal solve (one problem) failed: exit 1 without --strict and write nothing.

    Its pressure, gap and displacement would be NaN or unconverged, not a result; the
    status says why (README "Errors and exit codes": 1). An internal error (a bug) says so.
    """
    report_internal_errors(console, [("areal", result.scalars["status"],
                                      result.scalars["status_message"], "")], debug)
    fail(f"the areal solve failed ({result.scalars['status_message']}); no output written: "
         f"its fields would not be a result; raise --max-iter (or --tol) and run again",
         EXIT_FAILED_SECTIONS)


def areal_batch_report(ds, console, written, *, quiet: bool, strict: bool,
                       table: bool = True) -> None:
    """The table of ``batch --areal`` (``table=False``: the rows went to stdout instead),
    the ``wrote`` line and the warnings; exit 1 with ``strict`` on failures."""
    from roughcli.solvers import SUCCESS_STATUSES

    if not quiet:
        if table:
            for t in areal_tables(ds, width=console.width):
                console.print(t)
        console.print(f"wrote {written}", markup=False)
    bad = [(str(n), str(e)) for n, st, e in zip(ds["file"].values, ds["file_status"].values,
                                                ds["file_error"].values, strict=True)
           if str(st) != "ok"]
    unsolved = [str(n) for n, st, s in zip(ds["file"].values, ds["file_status"].values,
                                           ds["status"].values, strict=True)
                if str(st) == "ok" and int(s) not in SUCCESS_STATUSES]
    if bad:
        console.print(f"roughcontact: warning: {len(bad)} of {ds.sizes['file']} files could not "
                      f"be read or solved: " + ", ".join(f"{n} ({e})" for n, e in bad[:5]),
                      markup=False, soft_wrap=True)
    if unsolved:
        console.print(f"roughcontact: warning: the areal solve failed on {', '.join(unsolved[:5])}"
                      f" (see status_message in {written})", markup=False, soft_wrap=True)
    if strict and (bad or unsolved):
        raise typer.Exit(EXIT_FAILED_SECTIONS)


# --- summaries -------------------------------------------------------------------------

def _rows(ds):
    """[(file or None, areal row)] for a single result or a batch of areal results."""
    from roughcli.results.areal import areal_summary_row

    if "file" in ds.sizes:
        out = []
        for i in range(ds.sizes["file"]):
            row = areal_summary_row(ds, {"file": i})
            if "file_status" in ds.variables and str(ds["file_status"].values[i]) != "ok":
                row["status_message"] = "file not read or not solved"
            out.append((str(ds["file"].values[i]), row))
        return out
    return [(None, areal_summary_row(ds))]


def areal_csv(ds) -> str:
    """CSV: one ``areal`` line per result (per file in a batch), then one ``section`` line
    per compared section (columns y, row, section_force, areal_row_line_load, ratio, ...);
    cells that do not apply are empty."""
    import csv
    import io

    from roughcli.results.areal import AREAL_SCALARS, comparison_rows

    sections = comparison_rows(ds) if "file" not in ds.sizes else []
    rows = _rows(ds)
    lead = ["kind"] + (["file"] if rows[0][0] is not None else [])
    section_cols = list(sections[0]) if sections else []
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=lead + list(AREAL_SCALARS) + section_cols,
                            lineterminator="\n", restval="")
    writer.writeheader()
    for name, row in rows:
        cells = {"kind": "areal"} | ({"file": name} if name is not None else {})
        writer.writerow(cells | {k: ("nan" if v is None else v) for k, v in row.items()})
    for r in sections:
        writer.writerow({"kind": "section"} | {k: ("nan" if v is None else v) for k, v in r.items()})
    return out.getvalue()


def areal_json(ds) -> str:
    """JSON: {"mode": "areal", "units", "areal" (or "files"), "sections", "parameters"}."""
    from roughcli.results.areal import SUMMARY_UNITS, comparison_rows
    from roughcli.results.report import run_parameters

    rows = _rows(ds)
    payload = {"mode": "areal", "units": SUMMARY_UNITS}
    if rows[0][0] is None:
        payload["areal"] = rows[0][1]
        payload["sections"] = comparison_rows(ds)
    else:
        payload["files"] = [{"file": n} | r for n, r in rows]
    payload["parameters"] = run_parameters(ds)
    return json.dumps(payload, indent=2, default=str)


def areal_tables(ds, *, all_rows: bool = False, width: int | None = None):
    """Rich tables: the areal line(s), and the sections-vs-areal table when present."""
    from rich.console import Group
    from rich.markup import escape
    from rich.table import Table

    from roughcli.cli._tables import Col, build_tables, short_names
    from roughcli.results.areal import comparison_rows

    a = ds.attrs
    rows = _rows(ds)
    if rows[0][0] is not None:
        rows = list(zip(short_names([n for n, _ in rows]), [r for _, r in rows], strict=True))
    source = (Path(str(a["input_file"])).name if "input_file" in a
              else f"batch of {len(rows)} files")
    title = (f"{source}: areal, {a.get('control', '')} control, {a.get('boundary', '')} "
             f"boundary, E' = {float(a.get('contact_modulus_MPa', 'nan')):.6g} MPa")
    cols = [Col("force", "force", "{:.5g}", "N", 0),
            Col("p mean", "mean_pressure", "{:.5g}", "MPa", 1),
            Col("p max", "max_pressure", "{:.5g}", "MPa", 0),
            Col("contact", "contact_fraction", "{:.3%}", "%", 0),
            Col("mean gap", "mean_gap", "{:.4g}", "length", 2),
            Col("g0", "g0", "{:.4g}", "length", 2),
            Col("edge", "edge_load_share", "{:.2f}", "1", 3),
            Col("iter.", "iterations", "{}", "", 4),
            Col("time", "solve_time", "{:.2f}", "s", 4),
            Col("status", "status_message", "{}", "", 1, text=True)]
    hardness = a.get("hardness1_MPa")
    if isinstance(hardness, numbers.Real):  # a capped run: the plastic share of the map
        title += f", H = {float(hardness):.6g} MPa"
        cols.insert(4, Col("plastic", "plastic_fraction", "{:.3%}", "%", 1))
    if rows[0][0] is not None:
        cols.insert(0, Col("file", "file", "{}", "", 0, text=True))
    table_rows = [({"file": name} if name is not None else {}) | row for name, row in rows]
    table = Group(*build_tables(title, cols, table_rows, all_rows=all_rows, width=width,
                                what="files"))
    tables = [table]
    comp = comparison_rows(ds) if rows[0][0] is None else []
    if comp:
        t2 = Table(title="plane-strain sections vs the areal rows (ratio = section / areal)",
                   title_justify="left")
        scols = [("y\n[mm]", "y", "{:.4f}"), ("row", "row", "{}"),
                 ("section force\n[N/mm]", "section_force", "{:.5g}"),
                 ("areal row\n[N/mm]", "areal_row_line_load", "{:.5g}"),
                 ("ratio\n[1]", "ratio", "{:.3f}"),
                 ("section p max\n[MPa]", "section_max_pressure", "{:.5g}"),
                 ("section contact\n[%]", "section_contact_fraction", "{:.2%}")]
        for head, *_ in scols:
            t2.add_column(escape(head), justify="right")
        for r in comp:
            t2.add_row(*(escape("nan" if r[k] is None else f.format(r[k])) for _, k, f in scols))
        tables.append(t2)
    return tables


def print_areal_summary(ds, fmt: str, console, written=None):
    """table (on ``console``), json or csv (stdout), none."""
    fmt = getattr(fmt, "value", fmt)
    if fmt in ("json", "csv"):
        sys.stdout.write(areal_json(ds) + "\n" if fmt == "json" else areal_csv(ds))
        if written is not None:  # on stderr, beside the rows on stdout
            console.print(f"wrote {written}", markup=False)
        return
    if fmt == "none":
        return
    for t in areal_tables(ds, width=console.width):
        console.print(t)
    if written is not None:
        console.print(f"wrote {written}", markup=False)
