"""One CLI grammar: ``--format table|csv|json`` on every command that prints results, and
every option's help states its default (and unit where it has one)."""

from __future__ import annotations

import re

import pytest
import typer
from typer.testing import CliRunner

from roughcli.cli import app

COMMANDS = ("solve", "summary", "info", "verify", "batch", "sweep")
# every command with options: each says its default (plot writes a figure, no --format)
ALL_COMMANDS = (*COMMANDS, "plot")
UNITS = {"--load": "N/mm", "--g0": "mm", "--reference-length": "mm", "--radius1": "mm",
         "--radius2": "mm", "--modulus1": "Pa", "--modulus2": "Pa", "--pixel-size": "mm",
         "--sections": "mm", "--max-gap": "points", "--every": "rows"}


def _commands():
    group = typer.main.get_command(app)
    return {name: group.commands[name] for name in ALL_COMMANDS}


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_has_the_same_format_option(name):
    command = _commands()[name]
    fmt = next(p for p in command.params if "--format" in p.opts)
    assert getattr(fmt.default, "value", fmt.default) == "table"
    assert "stderr" in fmt.help and "stdout" in fmt.help
    result = CliRunner().invoke(app, [name, "--help"], env={"COLUMNS": "250"})
    assert re.search(r"^ *(-f, )?--format[ \[<]*table\|csv\|json", result.output, re.M), \
        result.output


@pytest.mark.parametrize("name", ALL_COMMANDS)
def test_every_option_says_its_default(name):
    for p in _commands()[name].params:
        if p.param_type_name != "option" or p.hidden or p.required or p.name == "help":
            continue
        if p.is_flag and p.secondary_opts == [] and p.default is False:
            continue  # an on/off switch such as --quiet or --all-sections: off unless given
        shown = p.show_default is not False and p.default is not None
        assert shown or re.search(r"default", p.help or ""), (name, p.opts, p.help)


@pytest.mark.parametrize("option, unit", sorted(UNITS.items()))
def test_physical_options_name_their_unit(option, unit):
    for name in ("solve", "batch"):
        p = next(q for q in _commands()[name].params if option in q.opts)
        assert re.search(rf"\bin {re.escape(unit)}\b|\(in {re.escape(unit)}", p.help), (name, p.help)


def test_max_iter_says_what_it_counts_for_each_backend():
    p = next(q for q in _commands()["solve"].params if "--max-iter" in q.opts)
    assert "fast counts contact-set updates (default: 100)" in p.help
    assert "clarabel interior-point iterations (default: 200)" in p.help


def test_library_default_solver_is_the_clis():
    import inspect

    from roughcli.config import SCHEMA
    from roughcli.solvers import make_solver, solve_contact

    assert inspect.signature(make_solver).parameters["solver"].default == "fast"
    assert inspect.signature(solve_contact).parameters["solver"].default == "fast"
    assert SCHEMA["solver"]["name"][2] == "fast"
    verify = next(q for q in _commands()["verify"].params if q.name == "solver")
    assert verify.default.value == "fast"
