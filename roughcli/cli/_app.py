"""The Typer app shared by every command, exit codes and the error guard.

Exit codes: 0 success; 1 some sections failed and ``--strict`` was given, a check of
``verify`` failed, the areal solve of ``solve --areal`` failed, or an internal error (a
bug) hit a section, with or without
``--strict``; 2 bad input or usage; 130 interrupted (SIGINT); 143 terminated (SIGTERM). Errors are one line on stderr
(``--debug`` adds the traceback). Result files are written atomically, never partially.
"""

from __future__ import annotations

import traceback
from typing import Annotated

import typer

from roughcli._version import __version__
from roughcli.cli._signals import Terminated
from roughcli.errors import RoughContactError

__all__ = ["app", "main", "fail", "guarded", "read_input", "stderr_console", "Terminated", "EXIT_OK", "EXIT_FAILED_SECTIONS", "EXIT_BAD_INPUT",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED", "report_internal_errors", "stopped", "wrote"]

EXIT_OK = 0
EXIT_FAILED_SECTIONS = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

class _OneDefaultStyle(typer.core.TyperGroup):
    """The command group: defaults appear once, as ``(default: x)`` in an option's help,
    never also as typer's ``[default: x]``. Typer's marker is turned off on every option
    of every command, and an option whose help does not name its default gets it
    appended (a flag that is off unless given gets nothing)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._raw_args: list[str] = []
        for command in self.commands.values():
            for param in command.params:
                _one_default_style(param)
                _plain_usage(param)

    def parse_args(self, ctx, args):
        self._raw_args = list(args)  # for the value of a refused option (one-line message)
        if not args:  # no arguments: the help (click's NoArgsIsHelp, a usage error too)
            return super().parse_args(ctx, args)
        from roughcli.cli._usage import USAGE_ERROR, usage_message

        try:
            return super().parse_args(ctx, args)
        except USAGE_ERROR as exc:  # an unknown top-level option, e.g. roughcontact --bogus
            fail(usage_message(exc, None, args), EXIT_BAD_INPUT)

    def invoke(self, ctx):
        """A bad command line is one ``roughcontact: error:`` line and exit 2, like every
        other error (:func:`roughcli.cli._usage.usage_message`), not click's usage block."""
        from roughcli.cli._usage import USAGE_ERROR, usage_message

        try:
            return super().invoke(ctx)
        except USAGE_ERROR as exc:
            raw = self._raw_args
            command = raw[0] if raw and raw[0] in self.commands else None
            fail(usage_message(exc, command, raw[1:]), EXIT_BAD_INPUT)


def _plain_usage(param) -> None:
    """An argument in the usage line as ``INPUT`` (``[INPUT]`` when optional, ``...`` when
    repeated), the convention of click and of most tools, not typer's ``{input}``."""
    if getattr(param, "param_type_name", "") != "argument":
        return
    name = (param.metavar or param.name or "").upper()
    piece = name if param.required else f"[{name}]"
    if param.nargs != 1:
        piece += "..."
    param.get_usage_pieces = lambda ctx, piece=piece: [piece]


def _one_default_style(param) -> None:
    if not hasattr(param, "show_default"):
        return  # an argument
    param.show_default = False
    text, value = param.help or "", param.default
    if value is None or "default" in text.lower() or callable(value):
        return
    if isinstance(value, bool):
        if not value and not param.secondary_opts:
            return  # a switch such as --quiet: off unless given
        value = "on" if value else "off"
    param.help = f"{text.rstrip()} (default: {getattr(value, 'value', value)})".lstrip()


app = typer.Typer(
    name="roughcontact",
    cls=_OneDefaultStyle,
    help="Elastic contact of measured rough surfaces: plane-strain sections of a height map (solve), the whole map as one areal contact (solve --areal), load or approach sweeps (sweep), many files at once (batch), and what a file holds (info), its results (summary), figures (plot) and the checks against closed forms (verify).",
    no_args_is_help=True,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},  # -h as well, as most tools
    pretty_exceptions_enable=False,
    # Plain (click) help and usage errors: rich's help renderer imports rich.markdown and
    # markdown_it (~0.3 s), which made `roughcontact --help` take 0.8 s. Usage errors are
    # then one plain line, like the command's own errors.
    rich_markup_mode=None,
)


def stderr_console():
    from rich.console import Console

    # emoji=False: user text such as `--loads 1:100:8` or a file `run:100:a.csv` is never
    # turned into an emoji (rich reads `:100:` as one even with markup=False)
    console = Console(stderr=True, highlight=False, emoji=False)
    if not console.is_terminal and not _columns():
        # a log file or CI: do not squeeze tables into 80 columns; COLUMNS, where set,
        # is the width asked for (a pipe, a test) and rich has already taken it
        console.width = 160
    return console


def _columns() -> int | None:
    """``COLUMNS`` as a width, or None when unset or not a positive integer."""
    import os

    text = os.environ.get("COLUMNS", "").strip()
    return int(text) if text.isdigit() and int(text) > 0 else None


def fail(message: str, code: int = EXIT_BAD_INPUT):
    """Print one error line and exit."""
    if code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
        from roughcli.cli._signals import announce

        announce()
    stderr_console().print(f"roughcontact: error: {message}", markup=False, soft_wrap=True)
    raise typer.Exit(code)


def guarded(debug: bool, fn, *args, **kwargs):
    """Run ``fn`` turning library errors into one line and an exit code."""
    try:
        return fn(*args, **kwargs)
    except typer.Exit:
        raise
    except RoughContactError as exc:
        if debug:
            traceback.print_exc()
        from roughcli.cli._usage import cli_words

        fail(cli_words(str(exc)), exc.exit_code)
    except MemoryError:
        if debug:
            traceback.print_exc()
        fail("out of memory: solve fewer or shorter sections, or use --solver fast")


def report_internal_errors(console, items, debug: bool) -> None:
    """Print one line about sections hit by an internal error and exit 1; else return.

    ``items`` are ``(label, status, message, traceback)`` tuples, one per section;
    ``--debug`` prints each traceback first. An internal error is a bug, never a property
    of the input, so it ends the run with exit 1 even without ``--strict``.
    """
    from roughcli.solvers import INTERNAL_ERROR

    hit = [(label, message, tb) for label, status, message, tb in items
           if int(status) == INTERNAL_ERROR]
    if not hit:
        return
    if debug:
        for label, _, tb in hit:
            if tb:
                console.print(f"{label}:\n{tb}", markup=False, highlight=False)
    label, message, _ = hit[0]
    detail = message.rpartition("(")[2].rstrip(")") if "(" in message else message
    more = f" and {len(hit) - 1} more" if len(hit) > 1 else ""
    hint = ("rerun with --debug for the traceback" if not debug else "tracebacks above")
    console.print(f"roughcontact: error: internal error in {len(hit)} section(s) ({label}: "
                  f"{detail}{more}): this is a bug in roughcontact, not in your input; "
                  f"{hint} and report it", markup=False, soft_wrap=True)
    raise typer.Exit(EXIT_FAILED_SECTIONS)


def _version(value: bool):
    if value:
        typer.echo(f"roughcontact {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
):
    """Elastic contact of measured rough surfaces: plane-strain sections of a height map (solve), the whole map as one areal contact (solve --areal), load or approach sweeps (sweep), many files at once (batch), and what a file holds (info), its results (summary), figures (plot) and the checks against closed forms (verify)."""


def main():
    """Console-script entry point (:func:`roughcli.cli._entry.main`)."""
    from roughcli.cli._entry import main as entry

    entry()


def stopped(exc: BaseException, progress: str, out_path=None, before=None) -> None:
    """One line and exit 130/143 for a signal that stopped a command.

    ``progress`` says how far it got (e.g. "after 3 of 5 sections"). With ``out_path``
    and its :func:`~roughcli.io.output.target_state` ``before`` the run, the line says
    whether the result had been put in place (complete) before the signal took effect:
    a write is atomic, so the file is either complete under its name or absent.
    """
    code = EXIT_INTERRUPTED if isinstance(exc, KeyboardInterrupt) else EXIT_TERMINATED
    word = "interrupted" if code == EXIT_INTERRUPTED else "terminated"
    if out_path is not None:
        from roughcli.io.output import target_state

        try:
            changed = target_state(out_path) != before
        except Exception:
            changed = False
        if changed:
            fail(f"{word} {progress}; {out_path} is complete (written before the signal "
                 f"took effect)", code)
    fail(f"{word} {progress}; no output written", code)


def wrote(path) -> None:
    """Record a result file put in place, for the line printed after a later signal."""
    from roughcli.cli._signals import note_written

    note_written(path)


def read_input(debug: bool, prepare, *args):
    """``prepare(*args)`` (reading and checking the input) for a command: library errors
    as one line, an interrupt while reading as its documented exit code, and the readers'
    warnings (e.g. an X3P checksum mismatch) printed as one line each afterwards."""
    import warnings

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            prep = guarded(debug, prepare, *args)
    except KeyboardInterrupt:
        fail("interrupted while reading the input; no output written", EXIT_INTERRUPTED)
    except Terminated:
        fail("terminated while reading the input; no output written", EXIT_TERMINATED)
    for w in caught:
        stderr_console().print(f"roughcontact: warning: {w.message}", markup=False,
                               soft_wrap=True)
    return prep
