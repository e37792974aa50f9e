"""One-line messages for bad command lines: what click/typer and the description say,
in roughcontact's words, naming the flag the user typed and what it takes.

- A value the option's type refuses (``--hardness abc``, ``--solver x``, ``--max-iter
  1.5``): click's ``Invalid value for '--hardness': Input should be a valid number, unable
  to parse string as a number`` under two lines of usage becomes ``--hardness 'abc' is not
  a number: give a number in MPa``. An unknown option or a missing argument keeps click's
  words and gains where to look (``roughcontact solve -h``).
- The library names its keywords in backticks, scipy's way (`` `form` must be one of
  ...``, `` `loads` must be non-negative``); on the command line the flag is the name
  (``--form must be one of ...``): :func:`cli_words`.
- A rule of the run description (:mod:`roughcli.description`) names the TOML key
  (``body1.modulus = 0.0 Pa is not ...``), which is right for a config file; when the
  value came from a flag, the message names the flag instead (``--modulus1 = 0.0 Pa``).
"""

from __future__ import annotations

import re

import typer

from roughcli.description import PARAMS, name_given

__all__ = ["USAGE_ERROR", "usage_message", "flag_names", "build_run", "cli_words"]

#: click's UsageError, the base of every command-line error (typer vendors click and
#: exports only its subclass BadParameter).
USAGE_ERROR = typer.BadParameter.__mro__[1]

_BY_FLAG = {p.flag: p for p in PARAMS}
_UNIT_WORDS = {"1": "a dimensionless number", "": "a number"}


def _value_of(flags, args) -> str | None:
    """The last value given to any of ``flags`` in ``args`` (``--x v`` or ``--x=v``)."""
    found = None
    for i, a in enumerate(args):
        for f in flags:
            if a == f and i + 1 < len(args):
                found = args[i + 1]
            elif a.startswith(f + "="):
                found = a[len(f) + 1:]
    return found


def _wanted(param, flag: str) -> str:
    """What the option takes, in words: 'a number in MPa', 'a whole number', ..."""
    desc = getattr(param, "type_descriptor", None)
    kind = getattr(desc, "ranged_type_name", "")
    p = _BY_FLAG.get(flag)
    if kind == "int":
        return "a whole number"
    if kind == "float":
        if p is not None and p.unit not in _UNIT_WORDS:
            return f"a number in {p.unit}"
        return _UNIT_WORDS.get(p.unit if p is not None else "", "a number")
    return "a value"


def _example(flag: str) -> str:
    """``, e.g. --modulus1 2.1e+11`` from the description's default, where it has one."""
    p = _BY_FLAG.get(flag)
    default = getattr(p, "default", None)
    if isinstance(default, bool) or not isinstance(default, (int, float)) or \
            default != default or default in (float("inf"), float("-inf")):
        return ""
    return f", e.g. {flag} {default:g}"


def usage_message(exc, command: str | None, args) -> str:
    """One line for a command-line error ``exc`` (a click UsageError) of ``command``."""
    where = f"roughcontact {command} -h" if command else "roughcontact -h"
    param = getattr(exc, "param", None)
    opts = [o for o in getattr(param, "opts", []) or [] if o.startswith("-")]
    if isinstance(exc, typer.BadParameter) and opts and \
            getattr(param, "param_type_name", "") == "option":
        flag = max(opts, key=len)
        value = _value_of(opts, list(args))
        shown = f" {value!r}" if value is not None else ""
        desc = getattr(param, "type_descriptor", None)
        if getattr(desc, "is_choice", False):
            choices = [str(getattr(c, "value", c)) for c in desc.choices or ()]
            return f"{flag}{shown} is not one of {', '.join(choices)}: give one of them"
        wanted = _wanted(param, flag)
        if wanted != "a value":
            noun = "a whole number" if wanted == "a whole number" else "a number"
            return f"{flag}{shown} is not {noun}: give {wanted}{_example(flag)}"
        return f"{flag}{shown}: {exc.message} ({where})"
    if isinstance(exc, typer.BadParameter) and param is None:
        return str(exc.message)  # raised by our own parsing, which names the flag
    text = exc.format_message().rstrip(".")
    return f"{text[:1].lower()}{text[1:]} (see {where})"


def flag_names(message: str, given) -> str:
    """``message`` with the TOML key of each value given by a flag replaced by the flag.

    ``given``: the names (:attr:`roughcli.description.Param.name`) of the run options the
    command line set. A message that already names the flag is left as it is.
    """
    return name_given(message, given, lambda p: p.flag)


def build_run(config, *, command: str, areal: bool, run):
    """:func:`roughcli.config.build_from_options` for a command: a refusal of a value the
    command line gave names its flag (:func:`flag_names`)."""
    from roughcli.config import build_from_options
    from roughcli.errors import RoughContactError, reraise_reworded

    try:
        return build_from_options(config, command=command, areal=areal, **run)
    except RoughContactError as exc:
        given = {k for k, v in run.items() if v is not None and v is not False}
        reraise_reworded(exc, flag_names(str(exc), given))


def _option_flags() -> dict:
    """keyword -> flag of every option of every command (``mean_pressures`` ->
    ``--mean-pressures``), and of the description's parameters."""
    import typer.main

    from roughcli.cli._app import app

    flags = {p.name: p.flag for p in PARAMS}
    for command in typer.main.get_command(app).commands.values():
        for param in command.params:
            opts = [o for o in getattr(param, "opts", []) or [] if o.startswith("--")]
            if getattr(param, "param_type_name", "") == "option" and opts:
                flags.setdefault(param.name, max(opts, key=len))
    return flags


def cli_words(message: str) -> str:
    """A library message in the command line's words: a backticked keyword that is an
    option's name becomes the flag (`` `max_gap` `` -> ``--max-gap``)."""
    if "`" not in message:
        return message
    flags = _option_flags()
    return re.sub(r"`([a-z][a-z0-9_]*)`",
                  lambda m: flags.get(m.group(1), m.group(0)), message)
