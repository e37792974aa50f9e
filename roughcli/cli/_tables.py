"""The terminal tables of every command: one builder, bounded rendering, plain text.

- Above :data:`CONDENSE_ABOVE` rows a table is condensed: its first :data:`HEAD_ROWS`
  and last :data:`TAIL_ROWS` rows, a line saying how many are left out, and a second
  table with one line per numeric column (min, median, max over all rows); ``--all-rows``
  prints every row. So rendering costs the same for 60 rows or 60 000 (a 4212-row sweep
  table took longer to draw than the sweep took to solve).
- At a narrow terminal, columns are left out by priority (the caption names them) rather
  than squeezed to ``3…``; text columns (status) wrap.
- Lengths in mm (unit ``"length"``) are shown in mm, um or nm by the column's largest
  value (:func:`roughcli.results.report.length_unit`); files keep mm.
- Every piece of user text (file names, titles, messages) goes in as a rich ``Text``, so
  ``[x]`` and ``:100:`` are never read as markup or emoji codes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

__all__ = ["flat_edge_hint", "Col", "CONDENSE_ABOVE", "HEAD_ROWS", "TAIL_ROWS", "build_tables", "short_names",
           "middle_truncate", "rendered_rows"]

CONDENSE_ABOVE = 50
HEAD_ROWS = 10
TAIL_ROWS = 5
_FILE_WIDTH = 40  # characters of a file name in a table row (middle truncated beyond)


@dataclass(frozen=True)
class Col:
    """One column: header, row key, format of a value, unit and dropping priority.

    ``unit`` is shown under the header; ``"length"`` is a length in mm shown in mm, um or
    nm. ``priority`` 0 is never left out; higher numbers go first at narrow widths.
    ``text`` columns are left-aligned, may wrap and have no distribution line.
    """

    head: str
    key: str
    fmt: str = "{:.4g}"
    unit: str = ""
    priority: int = 1
    text: bool = False


def flat_edge_hint(attrs) -> str:
    """What to do about edge loading when both bodies are flat (the default): a flat rough
    body on a flat counter-body carries its load to wherever the profile was cut."""
    if str(attrs.get("reduced_radius_mm", "")) != "inf":
        return ""
    # the radii are the curvatures along the section (x): on a liner, sections along the
    # bore's axis, that is the ring's face profile, not the bore (the reviewer: a +40 mm
    # radius for an 80 mm bore made a convex cylinder of the concave liner)
    return ("; here both bodies are flat (no radius given), and a flat body always loads "
            "the ends of its cut: give the real radii along the section, e.g. --radius2 for "
            "a barrel-faced ring's crown radius on a liner section along the bore's axis "
            "(the form is still removed by --form)")


def middle_truncate(text: str, width: int = _FILE_WIDTH) -> str:
    """``text`` cut in the middle with ``…`` to at most ``width`` characters."""
    if len(text) <= width:
        return text
    keep = width - 1
    return text[: keep // 2] + "…" + text[len(text) - (keep - keep // 2):]


def short_names(names) -> list[str]:
    """File names for table rows: the basename where the basenames are unique, else the
    shortest unique tail of the path; middle truncated to a row's width."""
    parts = [Path(str(n)).parts or (str(n),) for n in names]
    out = []
    for p in parts:
        k = 1
        while k < len(p) and sum(1 for q in parts if q[-k:] == p[-k:]) > 1:
            k += 1
        out.append(middle_truncate(str(Path(*p[-k:]))))
    return out


def _cell(value, fmt: str, scale: float = 1.0) -> str:
    if value is None:
        return "nan"
    if value == "":
        return ""
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if scale != 1.0 and isinstance(value, (int, float)):
        value = value / scale
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def _numbers(rows, key):
    out = []
    for r in rows:
        v = r.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        if math.isfinite(v):
            out.append(float(v))
    return out


def _header(col: Col, unit_name: str) -> str:
    unit = unit_name if col.unit == "length" else col.unit
    return f"{col.head}\n[{unit}]" if unit else col.head


def _fit(cols, heads, cells, width):
    """Indices of the columns to show within ``width`` characters, and those left out."""
    def need(i):
        text = max((len(c[i]) for c in cells), default=0)
        head = max(len(h) for h in heads[i].split("\n"))
        return (12 if cols[i].text else max(text, head)) + 3  # padding and a border

    keep = list(range(len(cols)))
    dropped = []
    while sum(need(i) for i in keep) + 1 > width:
        candidates = [i for i in keep if cols[i].priority > 0]
        if not candidates:
            break
        worst = max(candidates, key=lambda i: (cols[i].priority, i))
        keep.remove(worst)
        dropped.append(worst)
    return keep, dropped


def build_tables(title: str, cols: list[Col], rows: list[dict], *, all_rows: bool = False,
                 width: int | None = None, what: str = "rows", blank: dict | None = None,
                 notes: list[str] | None = None):
    """The rich tables of ``rows``: the main table and, when condensed, the distribution.

    ``blank``: ``{key: predicate(row)}`` for cells shown empty (e.g. kappa after a
    section's first step). ``width``: the console's width (None: no column left out).
    ``notes``: lines for the caption (after the condensing and width notes).
    """
    from rich.table import Table
    from rich.text import Text

    from roughcli.results.report import length_unit

    blank = blank or {}
    units = {c.key: (length_unit(_numbers(rows, c.key)) if c.unit == "length" else ("", 1.0))
             for c in cols}
    heads = [_header(c, units[c.key][0]) for c in cols]
    extra, notes = notes, None
    n = len(rows)
    condensed = n > CONDENSE_ABOVE and not all_rows
    shown = rows[:HEAD_ROWS] + rows[n - TAIL_ROWS:] if condensed else rows

    def cells_of(r):
        return [("" if c.key in blank and blank[c.key](r)
                 else _cell(r.get(c.key), c.fmt, units[c.key][1])) for c in cols]

    cells = [cells_of(r) for r in shown]
    keep, dropped = _fit(cols, heads, cells, width) if width else (list(range(len(cols))), [])
    table = Table(title=Text(title), title_justify="left")
    for i in keep:
        c = cols[i]
        table.add_column(Text(heads[i]), justify="left" if c.text else "right",
                         no_wrap=not c.text, overflow="fold")
    for j, row_cells in enumerate(cells):
        if condensed and j == HEAD_ROWS:
            table.add_row(*(Text("⋮") for _ in keep))
        table.add_row(*(Text(row_cells[i]) for i in keep))
    notes = []
    if condensed:
        notes.append(f"{HEAD_ROWS} first and {TAIL_ROWS} last of {n} {what}; ⋮ = "
                     f"{n - HEAD_ROWS - TAIL_ROWS} not shown (--all-rows shows them all, "
                     f"-f csv gives the data)")
    if dropped:
        names = ", ".join(cols[i].head for i in sorted(dropped))
        notes.append(f"columns not shown at this width: {names} (widen the terminal, or "
                     f"-f csv for every column)")
    notes = [*notes, *(extra or [])]
    if notes:
        table.caption = Text("\n".join(notes))
        table.caption_justify = "left"
    tables = [table]
    if condensed:
        dist = Table(title=Text(f"distribution over all {n} {what}"), title_justify="left")
        for head in ("column", "min", "median", "max"):
            dist.add_column(head, justify="left" if head == "column" else "right",
                            no_wrap=True)
        for c, head in zip(cols, heads, strict=True):
            if c.text:
                continue
            values = sorted(_numbers(rows, c.key))
            if not values:
                continue
            mid = len(values) // 2
            median = (values[mid] if len(values) % 2
                      else 0.5 * (values[mid - 1] + values[mid]))
            scale = units[c.key][1]
            dist.add_row(Text(head.replace("\n", " ")),
                         *(Text(_cell(v, c.fmt, scale)) for v in (values[0], median, values[-1])))
        tables.append(dist)
    return tables


def rendered_rows(tables) -> int:
    """Rows the tables hold (what a console draws), for tests and benchmarks."""
    return sum(t.row_count for t in tables)
