"""What ``solve``, ``batch`` and ``sweep`` share: the options generated from the run
description, flags -> run description, and a run with a progress bar.

The options of the run (bodies, loading, solver, input, sections, stress, output) are not
declared here: :func:`run_options` builds them from :data:`roughcli.description.PARAMS`
and adds them to a command's signature where the command has a ``run`` parameter; the
command receives them as ``run`` (a :class:`RunValues`, ``run.hardness``).
"""

from __future__ import annotations

import functools
import inspect
import math
import sys
import time
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import Annotated, get_type_hints

import typer

from roughcli.description import PARAMS, cli_params

__all__ = ["OutputFormat", "FormatOpt", "JsonAliasOpt", "resolve_format",
           "progress_callback", "ProgressDetail", "parse_g0", "run_options", "RunValues",
           "option_annotation", "CHOICES", "ConfigOpt", "OverwriteOpt", "QuietOpt", "DebugOpt", "AllRowsOpt",
           "ArealOpt", "ArealSweepOpt", "ArealBatchOpt", "SolverChoice", "DecimalChoice", "LevelChoice", "FilterEndsChoice",
           "BoundaryChoice", "MissingChoice", "ChannelOpt", "DecimalOpt", "HeightUnitOpt",
           "LengthUnitOpt", "PixelSizeOpt", "LevelOpt", "FormOpt", "FilterEndsOpt"]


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


def _choice_enum(p):
    names = {".": "point", ",": "comma"}
    return Enum(f"{p.name.title().replace('_', '')}Choice",
                {names.get(c, c): c for c in p.choices}, type=str)


#: parameter name -> the Enum of its choices (a Typer choice on the CLI)
CHOICES = {p.name: _choice_enum(p) for p in PARAMS if p.choices}
SolverChoice = CHOICES["solver"]
DecimalChoice = CHOICES["decimal"]
LevelChoice = CHOICES["level"]
FilterEndsChoice = CHOICES["filter_ends"]
BoundaryChoice = CHOICES["boundary"]
MissingChoice = CHOICES["missing"]


def parse_g0(value: str | None):
    """--g0: a length in mm, or 'auto' (0.2 Sq); None when not given."""
    if value is None or value == "auto":
        return value
    try:
        g0 = float(value)
    except ValueError:
        raise typer.BadParameter(f"--g0 {value!r} is not a length: give --g0 a number in mm "
                                 f"(positive = apart) or 'auto'") from None
    if not math.isfinite(g0):
        raise typer.BadParameter(f"--g0 {value!r} is not a finite length: give --g0 a number "
                                 f"in mm (positive = apart) or 'auto'")
    return g0


# Options of the commands themselves (not of the run description), one declaration each.
ConfigOpt = Annotated[Path | None, typer.Option(help="TOML config; flags override it (default: none, built-in defaults).", show_default=False)]
OverwriteOpt = Annotated[bool, typer.Option(help="Replace an existing output file.")]
AllRowsOpt = Annotated[bool, typer.Option("--all-rows", help="Print every row of the table (default: above 50 rows, the first 10, the last 5 and each column's min, median and max).", show_default=False)]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no table (csv/json data still go to stdout).")]
DebugOpt = Annotated[bool, typer.Option(help="Show tracebacks.")]
ArealOpt = Annotated[bool, typer.Option("--areal", help="Solve the whole map as one areal (3D) contact; with --sections, also those rows as sections, compared.")]
ArealSweepOpt = Annotated[bool, typer.Option("--areal", help="Sweep the whole map as one areal (3D) contact over --mean-pressures or --approaches (no sections).")]
ArealBatchOpt = Annotated[bool, typer.Option("--areal", help="Solve (or with --mean-pressures/--approaches sweep) each whole map as one areal (3D) contact; no sections.")]

_BY_NAME = {p.name: p for p in PARAMS}

CounterOpt = Annotated[Path | None, typer.Option("--counter", help="The counter-face's measured map (ring against liner): solved as the composite z = z1 + z2 against a flat, read and form-removed like the input (default: none, a smooth counter-body).", show_default=False)]
CounterShiftOpt = Annotated[str | None, typer.Option("--counter-shift", help="X,Y in mm: where the counter's first pixel sits in the input's frame (default: 0,0).", show_default=False)]
Conductivity1Opt = Annotated[float | None, typer.Option("--conductivity1", help="Thermal conductivity of the rough body in W/(m K): with --conductivity2, the contact conductance per step (default: none).", show_default=False)]
Conductivity2Opt = Annotated[float | None, typer.Option("--conductivity2", help="Thermal conductivity of the counter-body in W/(m K) (default: none).", show_default=False)]


def _shift(text):
    """--counter-shift X,Y -> [X, Y]; anything else is passed on for the config to refuse."""
    if text is None:
        return None
    try:
        return [float(v) for v in str(text).split(",")]
    except ValueError:
        return str(text)


def option_annotation(name: str, command: str = "solve"):
    """``Annotated[type, typer.Option(...)]`` of the description's parameter ``name``."""
    p = _BY_NAME[name]
    if p.choices:
        typ = CHOICES[name] | None
    elif p.switch or p.cli_type is not bool:
        typ = p.cli_type | None
    else:
        typ = bool  # a plain on switch such as --all-sections: off unless given
    names = (p.switch,) if p.switch else (p.flag,)
    extra = {"metavar": _METAVARS[name]} if name in _METAVARS else {}
    return Annotated[typ, typer.Option(*names, help=p.help_for(command), show_default=False,
                                       **extra)]


#: What the help shows for options whose value is not a plain string or number.
_METAVARS = {"counter": "<file>"}


# The description's options that `info` also takes (its reading options).
ChannelOpt = option_annotation("channel")
DecimalOpt = option_annotation("decimal")
HeightUnitOpt = option_annotation("height_unit")
LengthUnitOpt = option_annotation("length_unit")
PixelSizeOpt = option_annotation("pixel_size")
LevelOpt = option_annotation("level")
FormOpt = option_annotation("form")
FilterEndsOpt = option_annotation("filter_ends")


class RunValues(dict):
    """The run options a command was given, by parameter name (None: not given)."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


def _plain(value):
    return value.value if isinstance(value, Enum) else value


def run_options(command: str):
    """Decorator: replace the command's ``run`` parameter by the run description's options.

    The options of :func:`roughcli.description.cli_params` (``command``) enter the Typer
    signature where ``run`` stands, in the description's order; the command is called
    with ``run=RunValues(...)`` (Enums as their values, None where not given, False for
    an unset plain switch such as ``--all-sections``).
    """
    params = cli_params(command)

    def decorate(func):
        sig = inspect.signature(func)
        hints = get_type_hints(func, include_extras=True)
        own = [q.replace(annotation=hints.get(q.name, q.annotation))
               for q in sig.parameters.values()]
        at = [q.name for q in own].index("run")
        generated = [inspect.Parameter(p.name, inspect.Parameter.KEYWORD_ONLY,
                                       annotation=option_annotation(p.name, command),
                                       default=False if option_annotation(p.name, command).__origin__ is bool else None)
                     for p in params]
        clash = {p.name for p in generated} & {q.name for q in own}
        if clash:
            raise TypeError(f"{func.__name__}: {sorted(clash)} are run options already")
        own_rest = [q.replace(kind=inspect.Parameter.KEYWORD_ONLY) for q in own[at + 1:]]
        new = own[:at] + generated + own_rest

        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            run = RunValues({p.name: _plain(kwargs.pop(p.name, None)) for p in params})
            return func(*args, run=run, **kwargs)

        wrapper.__signature__ = sig.replace(parameters=new)
        wrapper.__annotations__ = {q.name: q.annotation for q in new}
        wrapper.run_params = tuple(params)
        return wrapper

    return decorate


class ProgressDetail:
    """An item for a progress callback that carries the bar's detail text only."""

    def __init__(self, text: str):
        self.progress_detail = text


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
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    # the estimate of the time left is rich's (a moving average of the recent speed);
    # `detail` holds a line from the item (e.g. the areal solver's residual), plain text
    with Progress(TextColumn("{task.description}", markup=False), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("eta"),
                  TimeRemainingColumn(), TextColumn("{task.fields[detail]}", markup=False),
                  console=console, transient=True) as progress:
        task = progress.add_task(description, total=total, detail="")
        last = {"total": total, "drawn": time.monotonic()}

        def tick(i, n, item):
            # n: the total, which may change (a batch learns each file's sections as it
            # reads it); None keeps it unknown
            done[0] = i
            progress.update(task, completed=i, total=n,
                            detail=getattr(item, "progress_detail", ""))
            now = time.monotonic()
            # drawn at once when the total changes, at the end, or 0.1 s after the last
            # drawing (a drawing costs ~1.3 ms: one per step would cost 6 s in a
            # 5000-step sweep); rich's own refresh fills in at 10 per second
            if n != last["total"] or i == n or now - last["drawn"] >= 0.1:
                progress.refresh()
                last["total"], last["drawn"] = n, now

        yield tick
