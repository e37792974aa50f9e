"""``roughcontact verify``: run the built-in checks; a table on stderr, or CSV/JSON on stdout."""

from __future__ import annotations

import csv
import io
import json
import math
import sys
from typing import Annotated

import typer

from roughcli.cli._app import EXIT_FAILED_SECTIONS, app, guarded, stderr_console
from roughcli.cli._options import (
    DebugOpt,
    FormatOpt,
    JsonAliasOpt,
    OutputFormat,
    SolverChoice,
    resolve_format,
)

__all__ = ["verify", "checks_table", "checks_json", "checks_csv"]


def _num(value) -> str:
    if value is None:
        return ""
    value = float(value)
    if not math.isfinite(value):
        return "nan"
    return f"{value:.6g}"


def checks_table(checks):
    """A rich table: case, quantity, reference, computed, relative error, pass/fail."""
    from rich.markup import escape
    from rich.table import Table

    shared = {"areal", "stress"}  # one implementation each, whatever the 1D solver
    solvers = sorted({c.solver for c in checks} - shared)
    others = sorted({c.solver for c in checks} & shared)
    notes = sorted({c.note for c in checks if c.note})
    title = f"roughcontact verify: solver {', '.join(solvers)}"
    if others:
        title += f", with the {' and '.join(others)} checks"
    if notes:
        title += f" ({'; '.join(notes)})"
    caption = ("reference: the analytic value, or SPEC's reproduced Table 2 column; paper: the "
               "paper's printed value, for information only")
    table = Table(title=escape(title), title_justify="left", caption=caption,
                  caption_justify="left")
    for head, justify in (("case", "left"), ("quantity", "left"), ("paper", "right"),
                          ("reference", "right"), ("computed", "right"),
                          ("rel. error", "right"), ("tolerance", "right"),
                          ("result", "left")):
        table.add_column(head, justify=justify)
    for c in checks:
        result = "[green]pass[/green]" if c.passed else "[bold red]FAIL[/bold red]"
        table.add_row(escape(c.case), escape(c.quantity), _num(c.paper), _num(c.reference),
                      _num(c.computed), f"{c.rel_error:.2e}", f"{c.tolerance:.0e}", result)
    return table


def checks_json(checks) -> str:
    """JSON for CI: ``{"passed": bool, "solver": str, "checks": [...]}``."""
    def clean(d):
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}

    payload = {
        "passed": all(c.passed for c in checks),
        "solver": ",".join(sorted({c.solver for c in checks})),
        "checks": [clean(c.to_dict()) for c in checks],
    }
    return json.dumps(payload, indent=2)


CSV_COLUMNS = ("case", "quantity", "paper", "reference", "computed", "rel_error", "tolerance",
               "passed", "solver", "note")


def checks_csv(checks) -> str:
    """One CSV row per check, columns :data:`CSV_COLUMNS` (NaN written as ``nan``)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for c in checks:
        d = c.to_dict()
        writer.writerow(["" if d[k] is None else d[k] for k in CSV_COLUMNS])
    return buf.getvalue()


@app.command()
def verify(
    solver: Annotated[SolverChoice, typer.Option(help="Backend of the section, hardness and sweep checks (default: fast, the one solve uses). Exactly this backend runs: no fallback. The areal and stress checks have one implementation each and run whatever the backend.")] = SolverChoice.fast,
    fmt: FormatOpt = OutputFormat.table,
    json_output: JsonAliasOpt = False,
    debug: DebugOpt = False,
):
    """Run every built-in check against closed forms and the paper.

    The groups, all run every time: sections (Hertz, Westergaard, the paper's Table 2,
    load-control invariance), hardness (a capped cylinder section and a capped rough map
    against a box QP), sweeps (the recorded stiffness against a central difference),
    areal operator (Love's kernel against a dense sum), areal solver (Hertz sphere, a
    rough map against a box QP) and stress (McEwen's subsurface closed forms). The first three use --solver; the others do not depend on it.

    --format table prints the table and the pass count on stderr; csv or json print the
    checks on stdout. Exit code 0 when every check passes, 1 when any fails.
    """
    from roughcli.runs.verify import run_checks

    fmt = resolve_format(fmt, json_output)
    checks = guarded(debug, run_checks, solver.value)
    failed = [c for c in checks if not c.passed]
    console = stderr_console()
    if fmt == OutputFormat.json:
        sys.stdout.write(checks_json(checks) + "\n")
    elif fmt == OutputFormat.csv:
        sys.stdout.write(checks_csv(checks))
    else:
        console.print(checks_table(checks))
    console.print(f"{len(checks) - len(failed)} of {len(checks)} checks passed", markup=False)
    if failed:
        raise typer.Exit(EXIT_FAILED_SECTIONS)
