"""``roughcontact batch``: the chosen sections of many height maps to one NetCDF file."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from roughcli.cli._app import (
    EXIT_FAILED_SECTIONS,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    Terminated,
    app,
    fail,
    guarded,
    report_internal_errors,
    stderr_console,
    wrote,
)
from roughcli.cli._options import (
    ArealBatchOpt,
    ConfigOpt,
    DebugOpt,
    FormatOpt,
    JsonAliasOpt,
    OutputFormat,
    OverwriteOpt,
    QuietOpt,
    RunValues,
    parse_g0,
    progress_callback,
    resolve_format,
    run_options,
)

__all__ = ["batch", "batch_table", "areal_sweep_batch_table"]

_TABLE_ROWS = 30  # files listed in the table; the rest are counted


@app.command()
@run_options("batch")
def batch(
    inputs: Annotated[list[str], typer.Argument(help="Height maps: paths, globs ('data/*.h5', quoted or not) or @list.txt (one path per line, # comments).",
                                                show_default=False)],
    output: Annotated[Path, typer.Option("-o", "--output", help="NetCDF result file, dimensions (file, section).",
                                         show_default=False)],
    resume: Annotated[bool, typer.Option(help="Skip files already in the output (same name and SHA-256) and add the rest to it.")] = False,
    dask: Annotated[str | None, typer.Option(help="Run on Dask: 'local' (a LocalCluster of --workers processes) or a scheduler address, e.g. tcp://host:8786 (default: off, a local process pool).", show_default=False)] = None,
    config: ConfigOpt = None,
    overwrite: OverwriteOpt = False,
    loads: Annotated[str | None, typer.Option(help="Sweep every section over these loads in N/mm, as `sweep --loads` (1,2,5 or 1:100:log12): dimensions (file, section, step) (default: no sweep).", show_default=False)] = None,
    approaches: Annotated[str | None, typer.Option(help="Sweep every section (with --areal: every map) over these initial gaps g0 in mm (positive = apart), as `sweep --approaches` (default: no sweep).", show_default=False)] = None,
    mean_pressures: Annotated[str | None, typer.Option(help="With --areal: sweep every map over these mean pressures in MPa, as `sweep --areal --mean-pressures` (1,5,10 or 1:100:log12): dimensions (file, step) (default: no sweep).", show_default=False)] = None,
    areal: ArealBatchOpt = False,
    run: RunValues = None,  # the run description's options (roughcli.description)
    fmt: FormatOpt = OutputFormat.table,
    json_output: JsonAliasOpt = False,
    strict: Annotated[bool, typer.Option(help="Exit 1 if any file could not be read or any section failed.")] = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
):
    """Solve the chosen sections of many height maps; write one NetCDF (file, section).

    --format table prints one row per file on stderr; csv or json print one row per
    section (with its file) on stdout.
    """
    fmt = resolve_format(fmt, json_output)
    load, g0, mean_pressure, fields, workers = run.load, run.g0, run.mean_pressure, run.fields, run.workers
    sections, every, all_sections = run.sections, run.every, run.all_sections
    if areal:
        from roughcli.cli.areal import LOAD_WITH_AREAL
        from roughcli.cli.sweep import LOADS_WITH_AREAL

        if load is not None:
            fail(LOAD_WITH_AREAL)
        if loads is not None:
            fail(LOADS_WITH_AREAL)
        if sections is not None or every is not None or all_sections:
            fail("batch --areal does not compare sections: drop --sections/--every/--all-sections "
                 "(solve --areal --sections does, one file at a time)")
    elif mean_pressures is not None:
        fail("--mean-pressures is the areal sweep's loading: add --areal, or give --loads "
             "(N/mm) for sections")
    sweep_steps = {}
    if loads is not None or approaches is not None or mean_pressures is not None:
        from roughcli.cli.sweep import parse_steps

        if sum(v is not None for v in (g0, load, mean_pressure, loads, approaches,
                                       mean_pressures)) > 1:
            fail("give only one of --g0, --load, --mean-pressure, --loads, --mean-pressures "
                 "and --approaches")
        if fields:
            fail("a sweep writes curves, not fields: drop --fields")
        option, text = (("--loads", loads) if loads is not None
                        else ("--mean-pressures", mean_pressures) if mean_pressures is not None
                        else ("--approaches", approaches))
        try:
            sweep_steps = {option[2:].replace("-", "_"): parse_steps(text, option)}
        except typer.BadParameter as exc:
            fail(str(exc))
    if areal and fields:
        from roughcli.runs.batch_areal import AREAL_BATCH_FIELDS

        fail(AREAL_BATCH_FIELDS)
    if resume and overwrite:
        fail("give only one of --resume (add to the output) and --overwrite (start it anew)")
    if workers is not None and workers < 1:
        fail(f"--workers = {workers} must be at least 1")
    parse_g0(g0)  # a bad --g0 is a usage error, before anything is read
    from roughcli.cli._usage import build_run
    from roughcli.io.output import check_output_path, target_state, write_netcdf
    from roughcli.runs.batch import expand_inputs, require_dask, run_batch
    from roughcli.runs.pipeline import default_workers

    cfg = guarded(debug, build_run, config, command="batch", areal=areal, run=run)
    paths = guarded(debug, expand_inputs, inputs)
    guarded(debug, check_output_path, output, overwrite or resume, inputs=paths)
    out_state = guarded(debug, target_state, output)  # never replace what another run wrote
    if dask is not None:
        guarded(debug, require_dask)
    executor = "local" if dask is None else ("dask-local" if dask == "local" else dask)

    console = stderr_console()
    done, kept = [0], [0]
    total = len(paths)
    resumed = resume and output.exists()  # else --resume starts a new file: nothing kept
    command_line = "roughcontact " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    kwargs = dict(executor=executor, workers=workers, resume_from=output if resume else None,
                  command_line=command_line, **sweep_steps)
    compress_out = cfg.output.compress
    if areal:
        from roughcli.runs.batch_areal import run_areal_batch

        run_batch_ = run_areal_batch
        # a whole map per task: one local process (its FFT products on every core), or
        # one single-threaded Dask worker per core, unless asked
        kwargs["workers"] = workers or (default_workers() if dask == "local" else 1)
    else:
        run_batch_ = run_batch
    steps = len(next(iter(sweep_steps.values()))) if sweep_steps else 0
    what = ("sweep steps" if areal and steps else "maps" if areal
            else "sections (total estimated until every file is read)")
    solved = [None]  # the whole batch's dataset, once run_batch_ has returned it
    try:
        with progress_callback(console, what, None if not areal else total * max(steps, 1),
                               quiet, [0]) as callback:
            if areal:
                callbacks = {"on_file_done": _counting_maps(callback, done, kept, steps)}
            else:
                callbacks = {"on_file_done": _counting_files(done, kept),
                             "on_progress": _counting_sections(callback)}
            ds = guarded(debug, run_batch_, paths, cfg, **callbacks, **kwargs)
            solved[0] = ds  # here: a signal while the progress bar is taken down keeps it
        if not areal and not (ds["file_status"].values == "ok").any():
            # nothing was read: say why instead of writing a file of NaN (as batch --areal)
            errors = [str(e) for e in ds["file_error"].values]
            more = f" (and {len(errors) - 1} more files)" if len(errors) > 1 else ""
            fail(f"no file could be read or solved, nothing written: {errors[0]}{more}")
        written = guarded(debug, write_netcdf, ds, output, overwrite=True, compress=compress_out,
                          expect=out_state)
    except (KeyboardInterrupt, Terminated) as exc:
        code = EXIT_INTERRUPTED if isinstance(exc, KeyboardInterrupt) else EXIT_TERMINATED
        word = "interrupted" if code == EXIT_INTERRUPTED else "terminated"
        # a signal after the batch was solved (its last moments, or during the write):
        # every file is finished, so the whole dataset is what is saved
        partial = getattr(exc, "partial_dataset", None)
        if partial is None and solved[0] is not None:
            partial = solved[0]
        why = ""
        if partial is not None:
            try:
                write_netcdf(partial, output, overwrite=True, compress=compress_out,
                             expect=out_state)
            except Exception as error:  # noqa: BLE001 -- said in the line below
                partial, why = None, f": saving the finished files failed ({error})"
        if partial is None:
            fail(f"{word} after {done[0]} of {total} files; no output written{why}"
                 + (f" ({output} is unchanged)" if resume and output.exists() else ""), code)
        if partial is solved[0] or done[0] == total:
            fail(f"{word} after {total} of {total} files; all of them are in {output}", code)
        fail(f"{word} after {done[0]} of {total} files; the finished files are in {output}: "
             f"run the same command with --resume to do the rest", code)

    wrote(written)
    if resumed and not quiet:
        console.print(f"--resume: {kept[0]} of {total} files kept from {output} (finished "
                      f"there, input unchanged), {total - kept[0]} run now", markup=False)
    if areal and fmt != OutputFormat.table:  # the rows of `summary -f csv|json` on stdout
        if "step" in ds.sizes:
            from roughcli.cli.sweep import CurveFormat, print_curves

            print_curves(ds, CurveFormat(fmt.value), console)
        else:
            from roughcli.cli.areal import print_areal_summary

            print_areal_summary(ds, fmt.value, console)
    table = fmt == OutputFormat.table  # else the rows on stdout replace the table
    if areal and "step" in ds.sizes:
        _areal_sweep_report(ds, console, written, quiet=quiet, strict=strict, table=table)
        return
    if areal:
        from roughcli.cli.areal import areal_batch_report

        areal_batch_report(ds, console, written, quiet=quiet, strict=strict, table=table)
        return
    bad_files, bad_sections = _failures(ds, set(str(p) for p in paths))
    if fmt != OutputFormat.table:
        from roughcli.results.report import rows_to_csv, rows_to_json, run_parameters, summary_rows

        rows = summary_rows(ds)
        sys.stdout.write(rows_to_csv(rows) if fmt == OutputFormat.csv
                         else rows_to_json(rows, run_parameters(ds)) + "\n")
    elif not quiet:
        console.print(batch_table(ds))
    if not quiet:
        console.print(f"wrote {written}", markup=False)
    if bad_files:
        listing = ", ".join(f"{n} ({e})" for n, e in bad_files[:5])
        more = f" and {len(bad_files) - 5} more" if len(bad_files) > 5 else ""
        console.print(f"roughcontact: warning: {len(bad_files)} of {total} files could not be "
                      f"read or solved: {listing}{more}", markup=False, soft_wrap=True)
    if bad_sections:
        which = _files_with(ds, _failed_per_file(ds))
        console.print(f"roughcontact: warning: {bad_sections} sections failed in {which} (see "
                      f"status and status_message in {output})", markup=False, soft_wrap=True)
    flagged = int(ds.attrs.get("edge_load_flagged_sections", 0))
    if flagged:
        from roughcli.cli._tables import flat_edge_hint

        which = _files_with(ds, _edge_per_file(ds))
        console.print(f"roughcontact: warning: {flagged} sections in {which}: "
                      f"{ds.attrs['edge_load_warning']}{flat_edge_hint(ds.attrs)}",
                      markup=False, soft_wrap=True)
    report_internal_errors(console, _internal_errors(ds, set(str(p) for p in paths)), debug)
    if strict and (bad_files or bad_sections):
        raise typer.Exit(EXIT_FAILED_SECTIONS)


def areal_sweep_batch_table(ds, max_rows: int = _TABLE_ROWS):
    """A rich table of an areal batch sweep: one row per map (steps, failures, ranges, kappa)."""
    import numpy as np
    from rich.markup import escape
    from rich.table import Table

    ok, failed = _areal_sweep_failures(ds)
    table = Table(title=f"{ds.sizes['file']} maps, areal sweep of {ds.sizes['step']} steps, "
                        f"{ds.attrs.get('control', '?')} control", title_justify="left")
    for head in ("file", "failed steps", "force\n[N]", "contact\n[%]", "kappa", "status"):
        table.add_column(escape(head), justify="left" if head in ("file", "status") else "right")
    for i, name in enumerate(ds["file"].values[:max_rows]):
        if not ok[i]:
            table.add_row(escape(str(name)), "-", "-", "-", "-",
                          escape(str(ds["file_error"].values[i])))
            continue
        force, frac = ds["force"].values[i], ds["contact_fraction"].values[i]
        fin = np.isfinite(force)
        table.add_row(escape(str(name)), str(int(failed[i].sum())),
                      f"{force[fin].min():.4g} to {force[fin].max():.4g}" if fin.any() else "nan",
                      f"{100 * np.nanmax(frac):.3g} max" if fin.any() else "nan",
                      f"{float(ds['kappa'].values[i]):.4g}",
                      "ok" if not failed[i].any() else "some steps failed")
    if ds.sizes["file"] > max_rows:
        table.add_row(f"... and {ds.sizes['file'] - max_rows} more", "", "", "", "", "")
    return table


def _areal_sweep_failures(ds):
    import numpy as np

    from roughcli.solvers import SUCCESS_STATUSES

    ok = np.array([str(s) == "ok" for s in ds["file_status"].values])
    failed = np.isin(ds["status"].values, list(SUCCESS_STATUSES), invert=True) & ok[:, None]
    return ok, failed


def _areal_sweep_report(ds, console, written, *, quiet: bool, strict: bool,
                        table: bool = True) -> None:
    """``batch --areal --mean-pressures/--approaches``: the table (unless the rows went to
    stdout), the ``wrote`` line, then the warnings."""
    ok, failed = _areal_sweep_failures(ds)
    if not quiet:
        if table:
            console.print(areal_sweep_batch_table(ds))
        console.print(f"wrote {written}", markup=False)
    bad = [(str(n), str(e)) for n, e, good in zip(ds["file"].values, ds["file_error"].values, ok,
                                                  strict=True) if not good]
    if bad:
        console.print(f"roughcontact: warning: {len(bad)} of {ds.sizes['file']} files could not "
                      f"be read or solved: " + ", ".join(f"{n} ({e})" for n, e in bad[:5]),
                      markup=False, soft_wrap=True)
    if failed.any():
        console.print(f"roughcontact: warning: {int(failed.sum())} steps failed (see status and "
                      f"status_message in {written})", markup=False)
    if strict and (bad or failed.any()):
        raise typer.Exit(EXIT_FAILED_SECTIONS)


def _internal_errors(ds, names):
    """``(label, status, message, "")`` of every section of this run (no tracebacks: the
    batch dataset keeps the message, which names the exception)."""
    import numpy as np  # not at import time: `roughcontact --help` stays light

    out = []
    for i, name in enumerate(ds["file"].values):
        if str(name) not in names or str(ds["file_status"].values[i]) != "ok":
            continue
        k = int(ds["n_sections"].values[i])
        for j in range(k):  # a sweep batch has a status per step: every one counts
            statuses = np.ravel(ds["status"].values[i][j])
            messages = np.ravel(ds["status_message"].values[i][j])
            for status, message in zip(statuses, messages, strict=True):
                out.append((f"{name} y={float(ds['y'].values[i][j]):g}", int(status),
                            str(message), ""))
    return out


def _failures(ds, names):
    """Files of this run that failed, and the number of failed sections in them."""
    bad_files, bad_sections = [], 0
    for i, name in enumerate(ds["file"].values):
        if str(name) not in names:
            continue
        if str(ds["file_status"].values[i]) != "ok":
            bad_files.append((str(name), str(ds["file_error"].values[i])))
            continue
        k = int(ds["n_sections"].values[i])
        bad_sections += _failed_sections(ds["status"].values[i][:k], k)
    return bad_files, bad_sections


def _counting_files(done, kept):
    """``on_file_done`` that keeps the count of finished files in ``done[0]`` (for the
    "interrupted after N of M files" line) and of those kept from ``--resume``'s file in
    ``kept[0]``."""
    def on_file_done(i, n, record):
        done[0] = i
        kept[0] += record.status == "skipped"

    return on_file_done


def _counting_sections(callback):
    """``on_progress`` of the section batch: the bar counts sections across files; its
    total grows as files are read (an estimate until the last is read, and it says so)."""
    from roughcli.cli._options import ProgressDetail

    def on_progress(p):
        note = (f"{p.files_read} of {p.files_total} files read" +
                ("" if p.final else ", total estimated"))
        callback(p.sections_done, p.sections_total, ProgressDetail(note))

    return on_progress


def _counting_maps(callback, done, kept, steps: int):
    """``on_file_done`` of the areal batch: the bar counts maps, or with a sweep the steps
    (``steps`` per map; a skipped or unreadable map counts its steps too, as done); kept
    files as in :func:`_counting_files`."""
    from roughcli.cli._options import ProgressDetail

    def on_file_done(i, n, record):
        done[0] = i
        kept[0] += record.status == "skipped"
        callback(i * max(steps, 1), n * max(steps, 1),
                 ProgressDetail(f"{i} of {n} maps" if steps else ""))

    return on_file_done


def _files_with(ds, counts) -> str:
    """``a.h5 (3), b.h5 (1)`` for the files with a nonzero count (at most 5 named)."""
    from roughcli.cli._tables import short_names

    names = short_names(ds["file"].values)
    hit = [(n, c) for n, c in zip(names, counts, strict=True) if c]
    shown = ", ".join(f"{n} ({c})" for n, c in hit[:5])
    return shown + (f" and {len(hit) - 5} more files" if len(hit) > 5 else "")


def _failed_per_file(ds) -> list[int]:
    out = []
    for i in range(ds.sizes["file"]):
        if str(ds["file_status"].values[i]) != "ok":
            out.append(0)
            continue
        k = int(ds["n_sections"].values[i])
        out.append(_failed_sections(ds["status"].values[i][:k], k))
    return out


def _edge_per_file(ds) -> list[int]:
    """Sections per file whose edge-load share is over the threshold of the batch."""
    import numpy as np

    if "edge_load_share" not in ds.variables:
        return [0] * ds.sizes["file"]
    share = np.asarray(ds["edge_load_share"].values, dtype=float)
    share = share.reshape(ds.sizes["file"], -1)
    threshold = float(ds.attrs.get("edge_load_threshold", np.inf))
    return [int(np.sum(np.isfinite(r) & (r > threshold))) for r in share]


def _failed_sections(status, k: int) -> int:
    """Sections (of k) with a failed solve; a sweep's section fails if any step did."""
    import numpy as np

    from roughcli.solvers import SUCCESS_STATUSES

    if k == 0:
        return 0
    bad = np.isin(np.asarray(status), list(SUCCESS_STATUSES), invert=True)
    return int(bad.reshape(k, -1).any(axis=1).sum())


def batch_table(ds, max_rows: int = _TABLE_ROWS):
    """A rich table with one row per file: sections, failures, force and pressure ranges."""
    import numpy as np
    from rich.markup import escape
    from rich.table import Table
    from rich.text import Text

    from roughcli.cli._tables import short_names

    n = ds.sizes["file"]
    names = short_names(ds["file"].values[:min(n, max_rows)])
    sweep = f", sweep of {ds.sizes['step']} steps" if "step" in ds.sizes else ""
    table = Table(title=Text(f"{n} files, solver {ds.attrs.get('solver', '?')}, "
                             f"{ds.attrs.get('control', '?')} control{sweep}"),
                  title_justify="left")
    for head in ("file", "sections", "failed", "force\n[N/mm]", "p max\n[MPa]", "status"):
        table.add_column(escape(head), justify="left" if head in ("file", "status") else "right")
    for i in range(min(n, max_rows)):
        name = names[i]
        if str(ds["file_status"].values[i]) != "ok":
            table.add_row(escape(name), "0", "-", "-", "-", escape(str(ds["file_error"].values[i])))
            continue
        k = int(ds["n_sections"].values[i])
        force = ds["force"].values[i][:k]
        pmax = ds["max_pressure"].values[i][:k]
        failed = _failed_sections(ds["status"].values[i][:k], k)
        finite = np.isfinite(force)
        frange = (f"{np.min(force[finite]):.4g} to {np.max(force[finite]):.4g}"
                  if finite.any() else "nan")
        pm = f"{np.nanmax(pmax):.4g}" if np.isfinite(pmax).any() else "nan"
        table.add_row(escape(name), str(k), str(failed), frange, pm,
                      "ok" if not failed else "some sections failed")
    if n > max_rows:
        table.add_row(f"... and {n - max_rows} more", "", "", "", "", "")
    return table
