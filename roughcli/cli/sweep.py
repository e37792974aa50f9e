"""``roughcontact sweep``: chosen sections of one height map over a sequence of loads or
approaches, to one NetCDF file of contact curves (SPEC Sec. 12)."""

from __future__ import annotations

import math
import shlex
import signal
import sys
from enum import Enum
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
    read_input,
    report_internal_errors,
    stderr_console,
)
from roughcli.cli._options import (
    AllSectionsOpt,
    ArealOpt,
    BoundaryOpt,
    ChannelOpt,
    CompressOpt,
    ConfigOpt,
    DatasetOpt,
    DebugOpt,
    DecimalOpt,
    DespikeOpt,
    EveryOpt,
    FilterEndsOpt,
    FlowFactorsOpt,
    FormOpt,
    HardnessOpt,
    HeightUnitOpt,
    LambdaCOpt,
    LambdaSOpt,
    LengthUnitOpt,
    LevelOpt,
    MaxGapOpt,
    MaxIterOpt,
    MemoryBudgetOpt,
    MissingOpt,
    Modulus1Opt,
    Modulus2Opt,
    OverwriteOpt,
    PixelSizeOpt,
    Poisson1Opt,
    Poisson2Opt,
    QuietOpt,
    Radius1Opt,
    Radius2Opt,
    RadiusY1Opt,
    RadiusY2Opt,
    ReferenceLengthOpt,
    ResampleOpt,
    SolverOpt,
    TolOpt,
    build_run_config,
    problem_flags,
    progress_callback,
)

__all__ = ["sweep", "parse_steps", "CurveFormat", "curves_table", "print_curves",
           "LOADS_WITH_AREAL"]

LOADS_WITH_AREAL = ("--loads are section loads in N/mm: with --areal give --mean-pressures "
                    "MPA,... (mean pressure over the map) or --approaches MM,...")


class CurveFormat(str, Enum):
    table = "table"
    csv = "csv"
    json = "json"


def _on_sigterm(signum, frame):
    raise Terminated()


def parse_steps(text: str, option: str) -> list[float]:
    """``--loads`` / ``--approaches``: ``A,B,C`` or a range ``START:STOP:logN`` / ``linN``.

    ``1:100:log12`` is 12 values log-spaced from 1 to 100, both included; ``lin`` is
    evenly spaced. Raises :class:`typer.BadParameter` naming the problem.
    """
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise typer.BadParameter(f"{option} {text!r}: a range is START:STOP:logN or linN")
        start, stop, spec = parts
        kind, count = spec[:3].lower(), spec[3:]
        if kind not in ("log", "lin") or not count.isdigit() or int(count) < 2:
            raise typer.BadParameter(f"{option} {text!r}: the third part is logN or linN, "
                                     f"N >= 2 steps (e.g. 1:100:log12)")
        a, b = _number(start, option), _number(stop, option)
        n = int(count)
        import numpy as np  # not at import time: `roughcontact --help` stays light

        if kind == "log":
            if not (a > 0 and b > 0):
                raise typer.BadParameter(f"{option} {text!r}: a log range needs positive ends")
            return [float(v) for v in np.geomspace(a, b, n)]
        return [float(v) for v in np.linspace(a, b, n)]
    values = [_number(v, option) for v in text.split(",") if v.strip()]
    if not values:
        raise typer.BadParameter(f"{option} {text!r}: give comma-separated numbers")
    return values


def _number(text: str, option: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise typer.BadParameter(f"{option}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise typer.BadParameter(f"{option}: {text.strip()!r} is not finite")
    return v


@app.command()
def sweep(
    input: Annotated[Path, typer.Argument(help="Height map or profile (as for solve).", show_default=False)],
    loads: Annotated[str | None, typer.Option(help="Loads in N/mm (load control): 1,2,5,10 or a range 1:100:log12 / 0:50:lin6 (no default: give --loads or --approaches).")] = None,
    approaches: Annotated[str | None, typer.Option(help="Rigid approaches g0 in mm (displacement control), same forms as --loads; needs L < 4 l (SPEC Sec. 4; no default).")] = None,
    mean_pressures: Annotated[str | None, typer.Option(help="--areal: mean pressures in MPa (load control, force = pbar x map area), same forms as --loads (e.g. 1:100:log12; no default).")] = None,
    areal: ArealOpt = False,
    radius_y1: RadiusY1Opt = None,
    radius_y2: RadiusY2Opt = None,
    memory_budget: MemoryBudgetOpt = None,
    form: FormOpt = None,
    lambda_c: LambdaCOpt = None,
    lambda_s: LambdaSOpt = None,
    filter_ends: FilterEndsOpt = None,
    despike: DespikeOpt = None,
    decimal: DecimalOpt = None,
    channel: ChannelOpt = None,
    sections: Annotated[str | None, typer.Option(help="y positions in mm, e.g. 0,0.2,0.4 (nearest row; default: every row).")] = None,
    all_sections: AllSectionsOpt = False,
    every: EveryOpt = None,
    config: ConfigOpt = None,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="NetCDF file (default: <input stem>.sweep.nc in the current folder).")] = None,
    overwrite: OverwriteOpt = False,
    reference_length: ReferenceLengthOpt = None,
    boundary: BoundaryOpt = None,
    modulus1: Modulus1Opt = None,
    poisson1: Poisson1Opt = None,
    radius1: Radius1Opt = None,
    modulus2: Modulus2Opt = None,
    poisson2: Poisson2Opt = None,
    radius2: Radius2Opt = None,
    hardness: HardnessOpt = None,
    solver: SolverOpt = None,
    tol: TolOpt = None,
    max_iter: MaxIterOpt = None,
    workers: Annotated[int | None, typer.Option(help="Processes for sections (default: the machine's cores for large jobs).")] = None,
    pixel_size: PixelSizeOpt = None,
    height_unit: HeightUnitOpt = None,
    level: LevelOpt = None,
    dataset: DatasetOpt = None,
    missing: MissingOpt = None,
    max_gap: MaxGapOpt = None,
    resample: ResampleOpt = None,
    length_unit: LengthUnitOpt = None,
    compress: CompressOpt = None,
    flow_factors: FlowFactorsOpt = None,
    fmt: Annotated[CurveFormat, typer.Option("--format", "-f", help="table (stderr), csv or json (stdout) summary of the curves.")] = CurveFormat.table,
    strict: Annotated[bool, typer.Option(help="Exit 1 if any step of any section failed.")] = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
):
    """Solve chosen sections for a sequence of loads or approaches; write the contact curves."""
    signal.signal(signal.SIGTERM, _on_sigterm)
    if areal and loads is not None:
        fail(LOADS_WITH_AREAL)
    if not areal and mean_pressures is not None:
        fail("--mean-pressures is the areal sweep's loading: add --areal, or give --loads "
             "(N/mm) for sections")
    if not areal and (radius_y1 is not None or radius_y2 is not None):
        fail("--radius-y1/--radius-y2 are the y-z radii of the areal mode: add --areal, or "
             "drop them")
    if not areal and flow_factors:
        fail("--flow-factors needs the solved gap of the whole map: add --areal")
    if areal:
        if (mean_pressures is None) == (approaches is None):
            fail("give exactly one of --mean-pressures (MPa) and --approaches (mm) with --areal")
        if sections is not None or every is not None or all_sections:
            fail("an areal sweep solves the whole map: drop --sections/--every/--all-sections "
                 "(or sweep the sections without --areal)")
    elif (loads is None) == (approaches is None):
        fail("give exactly one of --loads (N/mm) and --approaches (mm)")
    section_flags = sum([sections is not None, every is not None, all_sections])
    if section_flags > 1:
        fail("give only one of --sections, --every and --all-sections")
    given, option = ((mean_pressures, "--mean-pressures") if mean_pressures is not None
                     else (loads, "--loads") if loads is not None
                     else (approaches, "--approaches"))
    try:
        steps = parse_steps(given, option)
    except typer.BadParameter as exc:
        fail(str(exc))
    flags = problem_flags(
        g0=None, load=None, reference_length=reference_length, boundary=boundary,
        modulus1=modulus1, poisson1=poisson1, radius1=radius1, modulus2=modulus2,
        poisson2=poisson2, radius2=radius2, hardness=hardness, solver=solver, tol=tol, max_iter=max_iter,
        workers=workers, pixel_size=pixel_size, height_unit=height_unit, level=level,
        dataset=dataset, missing=missing, max_gap=max_gap, resample=resample,
        length_unit=length_unit, fields=None, compress=compress, radius_y1=radius_y1,
        radius_y2=radius_y2, memory_budget=memory_budget, form=form, lambda_c=lambda_c,
        lambda_s=lambda_s, filter_ends=filter_ends, despike=despike, decimal=decimal,
        channel=channel, flow_factors=flow_factors)
    cfg = guarded(debug, build_run_config, config, flags, sections, every, all_sections)
    _sweep(input, cfg, steps, loaded=(loads is not None or mean_pressures is not None),
           areal=areal, output=output, overwrite=overwrite, fmt=fmt, strict=strict,
           quiet=quiet, debug=debug)


def _sweep(input, cfg, steps, *, loaded, areal, output, overwrite, fmt, strict, quiet, debug):
    """Prepare, sweep (the sections, or the whole map with ``areal``), write, summarise.

    One flow for both modes; only the run functions, the step count and the word in the
    progress bar differ. Exits with the documented codes on errors and interrupts.
    """
    from roughcli.config import plausibility_warnings
    from roughcli.io.output import check_output_path, write_netcdf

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
    prep = read_input(debug, prepare, input, cfg, control, step_values)
    done = [0]
    if areal:
        total, compress = len(step_values), bool(prep.base.config["output.compress"])
        kwargs = ({"mean_pressures": step_values} if control == "load"
                  else {"approaches": step_values})
    else:
        total, compress = len(prep.rows) * len(step_values), bool(prep.config["output.compress"])
        kwargs = {"loads": step_values} if control == "load" else {"approaches": step_values}
    command_line = "roughcontact " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    try:
        with progress_callback(console, "areal sweep" if areal else "sweeping", total, quiet,
                               done) as callback:
            ds = guarded(debug, run, input, cfg, on_step_done=callback,
                         command_line=command_line, prepared=prep, **kwargs)
        written = guarded(debug, write_netcdf, ds, out_path, overwrite=overwrite,
                          compress=compress)
    except KeyboardInterrupt:
        fail(f"interrupted after {done[0]} of {total} steps; no output written", EXIT_INTERRUPTED)
    except Terminated:
        fail(f"terminated after {done[0]} of {total} steps; no output written", EXIT_TERMINATED)
    if not quiet or fmt != CurveFormat.table:
        print_curves(ds, fmt, console, written)
    import numpy as np

    from roughcli.solvers import SUCCESS_STATUSES

    bad = ~np.isin(ds["status"].values, list(SUCCESS_STATUSES))
    if bad.any():
        console.print(f"roughcontact: warning: {int(bad.sum())} of {bad.size} steps failed "
                      f"(status in the file; first: {ds['status_message'].values[bad][0]})",
                      markup=False, soft_wrap=True)
        # an internal error is a bug: exit 1 even without --strict (the file is written)
        steps = np.ravel(ds["status"].values), np.ravel(ds["status_message"].values)
        report_internal_errors(console, [(f"step {i}", st, msg, "") for i, (st, msg)
                                         in enumerate(zip(*steps, strict=True))], debug)
        if strict:
            raise typer.Exit(EXIT_FAILED_SECTIONS)


def print_curves(ds, fmt, console, written=None):
    """The curve summary: csv/json on stdout, the table on ``console``."""
    from roughcli.results.curves import curve_rows, curves_to_json
    from roughcli.results.report import rows_to_csv, run_parameters

    rows = curve_rows(ds)
    if fmt == CurveFormat.json:
        sys.stdout.write(curves_to_json(rows, run_parameters(ds)) + "\n")
        return
    if fmt == CurveFormat.csv:
        sys.stdout.write(rows_to_csv(rows))
        return
    console.print(curves_table(ds, rows))
    if written is not None:
        console.print(f"wrote {written}", markup=False)


def curves_table(ds, rows=None):
    """A rich table of a sweep: one line per section and step, kappa per section."""
    from rich.markup import escape
    from rich.table import Table

    from roughcli.results.curves import curve_rows, is_areal_sweep

    rows = rows if rows is not None else curve_rows(ds)
    if is_areal_sweep(ds):
        return _areal_curves_table(ds, rows)
    a = ds.attrs
    step_name = "load" if "load" in ds.variables else "approach"
    where = (f"{ds.sizes['file']} files" if "file" in ds.sizes
             else Path(str(a.get("input_file", ""))).name)
    title = (f"{where}: sweep over {ds.sizes['step']} "
             f"{'loads' if step_name == 'load' else 'approaches'}, "
             f"E' = {float(a.get('contact_modulus_MPa', math.nan)):.6g} MPa, "
             f"l = {a.get('reference_length_mm')} mm, solver {a.get('solver')}")
    table = Table(title=title, title_justify="left")
    cols = [*([("file", "file", "{}")] if "file" in ds.sizes else []),
            ("y\n[mm]", "y", "{:.4f}"),
            (("load\n[N/mm]", "load", "{:.4g}") if step_name == "load"
             else ("approach\n[mm]", "approach", "{:.3e}")),
            ("force\n[N/mm]", "force", "{:.4g}"), ("g0\n[mm]", "g0", "{:.3e}"),
            ("contact\n[%]", "contact_fraction", "{:.2%}"),
            ("half-w.\n[mm]", "contact_half_width", "{:.4f}"),
            ("mean gap\n[mm]", "mean_gap", "{:.3e}"),
            ("p max\n[MPa]", "max_pressure", "{:.4g}"),
            ("k\n[N/mm/mm]", "stiffness", "{:.4g}"),
            *([("plastic\n[%]", "plastic_fraction", "{:.2%}")]
              if "plastic_fraction" in ds.variables else []),
            ("kappa\n[1]", "kappa", "{:.3g}"), ("status", "status_message", "{}")]
    for head, *_ in cols:
        table.add_column(escape(head), justify="left" if head == "status" else "right",
                         no_wrap=head != "status")
    for r in rows:
        cells = []
        for _, key, f in cols:
            v = r.get(key)
            if key == "kappa" and r.get("step") != 0:
                v = ""  # per section: shown on its first step only
            cells.append("nan" if v is None else (v if v == "" else f.format(v)))
        table.add_row(*(escape(c) for c in cells))
    return table


def _areal_curves_table(ds, rows):
    """A rich table of an areal sweep: one line per step, the map's kappa in the title."""
    from rich.markup import escape
    from rich.table import Table

    a = ds.attrs
    load = "target_mean_pressure" in ds.variables
    title = (f"{Path(str(a.get('input_file', ''))).name}: areal sweep over {ds.sizes['step']} "
             f"{'mean pressures' if load else 'approaches'}, "
             f"E' = {float(a.get('contact_modulus_MPa', math.nan)):.6g} MPa, "
             f"h'rms = {float(ds['rms_slope']):.4g}, kappa = {float(ds['kappa']):.3g} "
             f"({int(ds['kappa_points'])} steps)")
    table = Table(title=title, title_justify="left")
    cols = [(("pbar req.\n[MPa]", "target_mean_pressure", "{:.4g}") if load
             else ("approach\n[mm]", "approach", "{:.3e}")),
            ("force\n[N]", "force", "{:.4g}"), ("pbar\n[MPa]", "mean_pressure", "{:.4g}"),
            ("g0\n[mm]", "g0", "{:.3e}"), ("contact\n[%]", "contact_fraction", "{:.2%}"),
            ("mean gap\n[mm]", "mean_gap", "{:.3e}"),
            ("p max\n[MPa]", "max_pressure", "{:.4g}"), ("k\n[N/mm]", "stiffness", "{:.4g}"),
            *([("plastic\n[%]", "plastic_fraction", "{:.2%}")]
              if "plastic_fraction" in ds.variables else []),
            ("status", "status_message", "{}")]
    for head, *_ in cols:
        table.add_column(escape(head), justify="left" if head == "status" else "right",
                         no_wrap=head != "status")
    for r in rows:
        cells = []
        for _, key, f in cols:
            v = r.get(key)
            cells.append("nan" if v is None else f.format(v))
        table.add_row(*(escape(c) for c in cells))
    return table
