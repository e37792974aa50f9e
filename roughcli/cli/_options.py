"""What ``solve`` and ``batch`` share: flags -> RunConfig, and a run with a progress bar."""

from __future__ import annotations

import math
import sys
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["OutputFormat", "FormatOpt", "JsonAliasOpt", "resolve_format", "problem_flags", "build_run_config", "progress_callback", "parse_g0", "FlowFactorsOpt",
           "SolverChoice", "DecimalChoice", "DecimalOpt", "LevelChoice", "FilterEndsChoice", "FormOpt", "LambdaCOpt", "LambdaSOpt",
           "FilterEndsOpt", "DespikeOpt", "StressOpt", "StressDepthOpt", "StressPointsOpt",
           "FrictionOpt", "BoundaryChoice", "MissingChoice",
           "AllSectionsOpt", "EveryOpt", "ConfigOpt", "OverwriteOpt", "LoadOpt", "ReferenceLengthOpt", "BoundaryOpt", "Modulus1Opt", "Poisson1Opt", "Radius1Opt", "Modulus2Opt", "Poisson2Opt", "Radius2Opt", "SolverOpt", "TolOpt", "MaxIterOpt", "PixelSizeOpt", "HeightUnitOpt", "LevelOpt", "DatasetOpt", "MissingOpt", "MaxGapOpt", "ResampleOpt", "LengthUnitOpt", "ChannelOpt", "HardnessOpt", "CompressOpt", "QuietOpt", "DebugOpt",
           "ArealOpt", "MeanPressureOpt", "RadiusY1Opt", "RadiusY2Opt", "MemoryBudgetOpt"]


class OutputFormat(str, Enum):
    """``--format`` of every command: one grammar for machine-readable output."""

    table = "table"
    csv = "csv"
    json = "json"


#: data on stdout, messages and the human table on stderr: the same rule in every command.
FormatOpt = Annotated[OutputFormat, typer.Option(
    "--format", "-f", help="table: a human table on stderr; csv or json: the data on stdout, "
    "for scripts (messages stay on stderr).")]
JsonAliasOpt = Annotated[bool, typer.Option("--json", hidden=True, help="Same as --format json.")]


def resolve_format(fmt: OutputFormat, json_alias: bool = False) -> OutputFormat:
    """``--format``, with the old ``--json`` spelling kept as a hidden alias."""
    return OutputFormat.json if json_alias else fmt


class SolverChoice(str, Enum):
    fast = "fast"
    clarabel = "clarabel"


class DecimalChoice(str, Enum):
    point = "."
    comma = ","


class LevelChoice(str, Enum):
    plane = "plane"
    mean = "mean"
    none = "none"
    rows = "rows"


class FilterEndsChoice(str, Enum):
    renormalise = "renormalise"
    discard = "discard"


class BoundaryChoice(str, Enum):
    free = "free"
    periodic = "periodic"


class MissingChoice(str, Enum):
    interpolate = "interpolate"
    error = "error"
    drop = "drop"


def parse_g0(value: str | None):
    """--g0: a length in mm, or 'auto' (0.2 Sq); None when not given."""
    if value is None or value == "auto":
        return value
    try:
        g0 = float(value)
    except ValueError:
        raise typer.BadParameter(f"{value!r} is not a length in mm (or 'auto')") from None
    if not math.isfinite(g0):
        raise typer.BadParameter(f"{value!r} is not a finite length in mm")
    return g0


# Options that solve and batch declare alike (one help text each).
AllSectionsOpt = Annotated[bool, typer.Option("--all-sections", help="Solve every row (default: the config's sections, else every row).")]
EveryOpt = Annotated[int | None, typer.Option(help="Solve every K-th row (in rows; default: off).", show_default=False)]
ConfigOpt = Annotated[Path | None, typer.Option(help="TOML config; flags override it (default: none, built-in defaults).", show_default=False)]
OverwriteOpt = Annotated[bool, typer.Option(help="Replace an existing output file.")]
LoadOpt = Annotated[float | None, typer.Option(help="Normal force per unit length in N/mm (load control; default: off, displacement control).", show_default=False)]
ReferenceLengthOpt = Annotated[float | None, typer.Option(help="Reference length l of the logarithm in mm (default: 1; under load control with L >= 4 mm, L).", show_default=False)]
BoundaryOpt = Annotated[BoundaryChoice | None, typer.Option(help="free (the paper) or periodic (default: free).", show_default=False)]
Modulus1Opt = Annotated[float | None, typer.Option(help="Young's modulus of the rough body in Pa (default: 2.1e11).", show_default=False)]
Poisson1Opt = Annotated[float | None, typer.Option(help="Poisson's ratio of the rough body (dimensionless; default: 0.3).", show_default=False)]
Radius1Opt = Annotated[float | None, typer.Option(help="Radius of the rough body in mm (default: inf, flat).", show_default=False)]
HardnessOpt = Annotated[float | None, typer.Option(help="Hardness of the rough body in MPa: caps the pressure (elastic-perfectly-plastic); default none (elastic).", show_default=False)]
Modulus2Opt = Annotated[float | None, typer.Option(help="Young's modulus of the counter-body in Pa (default: 2.1e11).", show_default=False)]
Poisson2Opt = Annotated[float | None, typer.Option(help="Poisson's ratio of the counter-body (dimensionless; default: 0.3).", show_default=False)]
Radius2Opt = Annotated[float | None, typer.Option(help="Radius of the counter-body in mm (default: inf, flat).", show_default=False)]
SolverOpt = Annotated[SolverChoice | None, typer.Option(help="fast (an exact active-set method) or clarabel (the paper's QP) (default: fast).", show_default=False)]
TolOpt = Annotated[float | None, typer.Option(help="Gap and penetration tolerance (dimensionless), relative to the largest initial interference (default: 1e-9).", show_default=False)]
MaxIterOpt = Annotated[int | None, typer.Option(help="Iteration limit per section: fast counts contact-set updates (default 100), clarabel interior-point iterations (default 200).", show_default=False)]
PixelSizeOpt = Annotated[float | None, typer.Option(help="Grid spacing in mm, where the file does not say (default: read from the file).", show_default=False)]
HeightUnitOpt = Annotated[str | None, typer.Option(help="Unit of the heights (m, mm, um, nm), where the file does not say (default: read from the file).", show_default=False)]
LevelOpt = Annotated[LevelChoice | None, typer.Option(help="plane (default: remove --form), rows (each row's mean, then --form), mean or none (instead of --form).", show_default=False)]
FormOpt = Annotated[str | None, typer.Option(help="Form removed from the whole map: none, plane (default), poly:N, cylinder-x, cylinder-y, sphere.", show_default=False)]
LambdaCOpt = Annotated[float | None, typer.Option("--lambda-c", help="ISO 16610-21 Gaussian cut-off in mm along x: solve the roughness (default: no filter).", show_default=False)]
LambdaSOpt = Annotated[float | None, typer.Option("--lambda-s", help="Short-wave Gaussian cut-off in mm, applied first (default: none).", show_default=False)]
FilterEndsOpt = Annotated[FilterEndsChoice | None, typer.Option(help="Filter ends: renormalise (ISO 16610-28, default) or discard (cut lambda_c off each end).", show_default=False)]
DespikeOpt = Annotated[float | None, typer.Option(help="Remove spikes beyond SIGMA robust std of their neighbours (default: off); filled like invalid points.", show_default=False)]
StressOpt = Annotated[bool | None, typer.Option("--stress/--no-stress", help="Subsurface stress under each solved section: von Mises and shear maxima (default: off).", show_default=False)]
StressDepthOpt = Annotated[float | None, typer.Option(help="Depth of the stress grid in mm (default: 3 x the widest contact half-width).", show_default=False)]
StressPointsOpt = Annotated[int | None, typer.Option(help="Depth points of the stress grid (default 100).", show_default=False)]
FrictionOpt = Annotated[float | None, typer.Option(help="Coulomb friction coefficient of full sliding for the stress (default 0).", show_default=False)]
DatasetOpt = Annotated[str | None, typer.Option(help="HDF5/NetCDF variable holding the heights (default: the only 2-D one).", show_default=False)]
MissingOpt = Annotated[MissingChoice | None, typer.Option(help="Invalid points: interpolate (linear along x), error, drop (default: interpolate).", show_default=False)]
MaxGapOpt = Annotated[int | None, typer.Option(help="Longest run of invalid points that interpolate bridges (in points; default: 5).", show_default=False)]
ResampleOpt = Annotated[bool | None, typer.Option("--resample/--no-resample", help="Resample a non-uniform line scan onto a uniform grid (default: no).", show_default=False)]
DecimalOpt = Annotated[DecimalChoice | None, typer.Option(help="Decimal mark of a text file: '.' or ',' ('0,123' = 0.123; columns then split by ';', tab or spaces). (default: detected; an ambiguous file is refused).", show_default=False)]
LengthUnitOpt = Annotated[str | None, typer.Option(help="Unit of a line scan's x column (m, mm, um, nm), where the file does not say (default: read from the file).", show_default=False)]
ChannelOpt = Annotated[str | None, typer.Option(help="Channel of a multi-channel file (DI, IBW, NID, .gwy): its name or index, as `info` lists them (default: the file's default height channel).", show_default=False)]
FlowFactorsOpt = Annotated[bool | None, typer.Option("--flow-factors/--no-flow-factors", help="sweep --areal: pressure and shear flow factors phi_x, phi_y, phi_s of the solved gap per step and the percolation point (SPEC Sec. 13; default: off).", show_default=False)]
CompressOpt = Annotated[bool | None, typer.Option("--compress/--no-compress", help="gzip-compress the NetCDF variables (default: no).", show_default=False)]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no table (csv/json data still go to stdout).")]
DebugOpt = Annotated[bool, typer.Option(help="Show tracebacks.")]
ArealOpt = Annotated[bool, typer.Option("--areal", help="Solve the whole map as one areal (3D) contact; with --sections, also those rows as sections, compared.")]
MeanPressureOpt = Annotated[float | None, typer.Option(help="Nominal mean pressure in MPa (load control): the areal force is pbar x map area, a section's load pbar x its length (default: off).")]
RadiusY1Opt = Annotated[float | None, typer.Option("--radius-y1", help="Radius of the rough body in the y-z plane in mm, --areal only (default inf).")]
RadiusY2Opt = Annotated[float | None, typer.Option("--radius-y2", help="Radius of the counter-body in the y-z plane in mm, --areal only (default inf: a cylinder along y).")]
MemoryBudgetOpt = Annotated[float | None, typer.Option(help="Refuse a request whose solve would need more than this many MiB (the chosen sections held together, or the whole map with --areal; default 2048).")]


def problem_flags(*, g0, **values) -> dict:
    """The ``section__key`` flags of the physical, solver and input options.

    ``values`` are the CLI parameters by name (Enums or None); ``g0`` is already parsed.
    """
    def v(name):
        x = values.get(name)
        return x.value if hasattr(x, "value") else x

    return dict(
        body1__modulus=v("modulus1"), body1__poisson=v("poisson1"), body1__radius=v("radius1"),
        body1__hardness=v("hardness"),
        body2__modulus=v("modulus2"), body2__poisson=v("poisson2"), body2__radius=v("radius2"),
        body1__radius_y=v("radius_y1"), body2__radius_y=v("radius_y2"),
        loading__g0=g0, loading__load=v("load"), loading__reference_length=v("reference_length"),
        loading__mean_pressure=v("mean_pressure"), solver__memory_budget=v("memory_budget"),
        loading__boundary=v("boundary"),
        solver__name=v("solver"), solver__tol=v("tol"), solver__max_iter=v("max_iter"),
        solver__workers=v("workers"),
        input__pixel_size=v("pixel_size"), input__height_unit=v("height_unit"),
        input__level=v("level"), input__dataset=v("dataset"), input__missing=v("missing"),
        input__max_gap=v("max_gap"), input__resample=v("resample"),
        input__length_unit=v("length_unit"), input__channel=v("channel"),
        input__decimal=v("decimal"),
        input__form=v("form"), input__lambda_c=v("lambda_c"), input__lambda_s=v("lambda_s"),
        input__filter_ends=v("filter_ends"), input__despike=v("despike"),
        stress__enabled=v("stress"), stress__depth=v("stress_depth"),
        stress__points=v("stress_points"), stress__friction=v("friction"),
        output__fields=v("fields"), output__compress=v("compress"),
        flow__factors=v("flow_factors"),
    )


def build_run_config(config, flags, sections, every, all_sections):
    """Defaults < config file < flags; section flags replace the config's choice entirely."""
    from roughcli.config import build_config
    from roughcli.surface.sections import parse_positions

    section_flags = sum([sections is not None, every is not None, bool(all_sections)])
    extra = {}
    if section_flags:
        extra = dict(sections__positions=list(parse_positions(sections)) if sections else None,
                     sections__every=every, sections__all=all_sections or None)
    cfg = build_config(config, **flags, **extra)
    if section_flags:
        cfg = cfg.with_values(
            sections__positions=parse_positions(sections) if sections is not None else None,
            sections__every=every, sections__all=bool(all_sections))
    return cfg


@contextmanager
def progress_callback(console, description: str, total: int, quiet: bool, done: list):
    """Yield an ``on_..._done(i, n, item)`` callback; a rich bar only on a terminal.

    ``done[0]`` always holds the count, for the "interrupted after N of M" message.
    """
    if quiet or not sys.stderr.isatty():
        def count(i, n, item):
            done[0] = i

        yield count
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True) as progress:
        task = progress.add_task(description, total=total)

        def tick(i, n, item):
            done[0] = i
            progress.update(task, completed=i)

        yield tick
