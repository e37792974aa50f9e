"""``roughcontact info FILE``: what a height-map file holds, as a table or JSON."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from roughcli.cli._app import app, guarded, stderr_console
from roughcli.cli._options import (
    ChannelOpt,
    DebugOpt,
    DecimalOpt,
    FilterEndsChoice,
    FormatOpt,
    HeightUnitOpt,
    JsonAliasOpt,
    LengthUnitOpt,
    LevelChoice,
    OutputFormat,
    PixelSizeOpt,
    resolve_format,
)

__all__ = ["info", "info_table", "info_csv"]




def _fmt(value, spec="{:.6g}"):
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return spec.format(value)
    return str(value)


def _len(value_mm) -> str:
    """A length in mm as people read it (mm, um or nm); "n/a" when unknown."""
    from roughcli.results.report import format_length

    if value_mm is None or isinstance(value_mm, str):
        return "n/a" if value_mm is None else value_mm
    return format_length(value_mm)


def info_table(d: dict):
    """A rich table of :func:`roughcli.runs.info.describe`'s result."""
    from rich.markup import escape
    from rich.table import Table
    from rich.text import Text

    # the file name is the user's text: never read as markup ([red]x.csv stays as typed)
    table = Table(title=Text(f"{Path(d['file']).name} ({d['format']})"), title_justify="left",
                  show_header=True)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    ny, nx = d["shape"]
    sx, sy = d["size_mm"]
    dx, dy = d["spacing_mm"]
    units = d["file_units"]
    pk, vl = d["highest_peak_at_mm"], d["deepest_valley_at_mm"]
    y0, y1 = d["section_y_range_mm"]
    # lengths in mm are shown in mm, um or nm (_len); the JSON and CSV keep mm
    rows = [
        ("shape (rows y x columns x)", f"{ny} x {nx}", ""),
        ("physical size x, y (points x spacing)", f"{_len(sx)} x {_len(sy)}", ""),
        ("spacing dx, dy", f"{_len(dx)}, {_len(dy)}", ""),
        ("units in the file (heights, lengths)", f"{units['heights']}, {units['lengths']}", ""),
        ("invalid points", f"{d['n_invalid']} of {d['n_points']} ({d['invalid_fraction']:.2%})", ""),
        ("rows with invalid points", f"{d['rows_with_invalid']} (mostly invalid: {d['rows_mostly_invalid']})", ""),
        ("levelling", d["levelling"], ""),
        ("form (radius)", f"{d['form']} ({_len(d['form_radius_mm'])})", ""),
        ("highest peak (at x from the mid-point, y)", f"{_len(d['highest_peak_mm'])} "
                                   f"({_fmt(pk[0], '{:.4g}')}, {_fmt(pk[1], '{:.4g}')} mm)", ""),
        ("deepest valley (at x from the mid-point, y)", f"{_len(d['deepest_valley_mm'])} "
                                     f"({_fmt(vl[0], '{:.4g}')}, {_fmt(vl[1], '{:.4g}')} mm)", ""),
        ("sections: y range", f"{_fmt(y0)} to {_fmt(y1)} ({d['n_sections']} rows)", "mm"),
    ]
    src = d.get("read_from") or {}
    rows.insert(0, ("read by", str(d.get("reader") or d["format"]), ""))
    for key, label in (("grid", "grid from"), ("pixel_size", "pixel size from"),
                       ("pixel_size_y", "pixel size y from"), ("height_unit", "height unit from")):
        if src.get(key):
            rows.append((label, str(src[key]), ""))
    if d.get("channel") is not None or d.get("channels"):
        listed = ", ".join(f"{i}: {c}" for i, c in enumerate(d.get("channels") or []))
        rows.append(("channel (of)", f"{d.get('channel')} ({listed})" if listed else str(d.get("channel")), ""))
    if d["metadata"].get("reader_note"):
        rows.append(("note", d["metadata"]["reader_note"], ""))
    for name, label in (("raw", "raw (minus mean)"), ("form_removed", "form removed"),
                        ("filtered", "filtered")):
        p = d["surfaces"][name]
        if p is None:
            continue
        rows.append((f"Sq, Sa, Ssk, Sku: {label}",
                     f"{_len(p['sq_mm'])}, {_len(p['sa_mm'])}, "
                     f"{_fmt(p['ssk'], '{:.4f}')}, {_fmt(p['sku'], '{:.4f}')}", ""))
    for q, v, u in rows:
        table.add_row(escape(q), escape(v), escape(u))
    return table


@app.command()
def info(
    input: Annotated[Path, typer.Argument(help="Height map: .h5, .nc, .x3p, .csv, .txt, .prf (also .gz), ...",
                                          show_default=False)],
    fmt: FormatOpt = OutputFormat.table,
    json_out: JsonAliasOpt = False,
    pixel_size: PixelSizeOpt = None,
    height_unit: HeightUnitOpt = None,
    length_unit: LengthUnitOpt = None,
    decimal: DecimalOpt = None,
    resample: Annotated[bool, typer.Option(help="Resample a non-uniform line scan onto uniform x (linear).")] = False,
    dataset: Annotated[str | None, typer.Option(help="HDF5/NetCDF variable holding the heights (default: the only 2-D one).", show_default=False)] = None,
    channel: ChannelOpt = None,
    level: Annotated[LevelChoice, typer.Option(help="plane (remove --form), rows (row means, then --form), mean, none.")] = LevelChoice.plane,
    form: Annotated[str, typer.Option(help="Form removed: none, plane, poly:N, cylinder-x, cylinder-y, sphere.")] = "plane",
    lambda_c: Annotated[float | None, typer.Option("--lambda-c", help="Gaussian cut-off in mm for the filtered parameters (default: none).", show_default=False)] = None,
    lambda_s: Annotated[float | None, typer.Option("--lambda-s", help="Short-wave cut-off in mm (default: none).", show_default=False)] = None,
    filter_ends: Annotated[FilterEndsChoice, typer.Option(help="renormalise or discard.")] = FilterEndsChoice.renormalise,
    debug: DebugOpt = False,
):
    """Shape, size, spacing, units, invalid points and height parameters of a height map.

    --format table prints a table on stderr; json (the full description) or csv (one
    'quantity,value' row per scalar) go to stdout.
    """
    fmt = resolve_format(fmt, json_out)
    import warnings

    from roughcli.io import ReadOptions
    from roughcli.runs.info import describe
    from roughcli.surface.heightmap import parse_unit

    if length_unit is not None:  # refused before reading, as solve does, even if unused
        guarded(debug, parse_unit, length_unit, "--length-unit")

    options = ReadOptions(pixel_size=pixel_size, height_unit=height_unit, dataset=dataset,
                          length_unit=length_unit, resample=resample, channel=channel,
                          decimal=None if decimal is None else decimal.value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = guarded(debug, describe, input, options, level.value, form=form, lambda_c=lambda_c,
                    lambda_s=lambda_s, filter_ends=filter_ends.value)
    for w in caught:
        stderr_console().print(f"roughcontact: warning: {w.message}", markup=False, soft_wrap=True)
    if fmt == OutputFormat.json:
        sys.stdout.write(json.dumps(d, indent=2, ensure_ascii=False) + "\n")
        return
    if fmt == OutputFormat.csv:
        sys.stdout.write(info_csv(d))
        return
    stderr_console().print(info_table(d))


def info_csv(d: dict) -> str:
    """``quantity,value`` rows: nested values as dotted keys (``surfaces.raw.sq_mm``),
    pairs and lists of scalars joined by spaces, None as an empty cell."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["quantity", "value"])

    def put(key, value):
        if isinstance(value, dict):
            for sub, v in value.items():
                put(f"{key}.{sub}", v)
        elif isinstance(value, (list, tuple)) and any(isinstance(v, (dict, list, tuple))
                                                      for v in value):
            for i, v in enumerate(value):
                put(f"{key}.{i}", v)
        elif isinstance(value, (list, tuple)):
            writer.writerow([key, " ".join("" if v is None else str(v) for v in value)])
        else:
            writer.writerow([key, "" if value is None else value])

    for key, value in d.items():
        put(key, value)
    return buf.getvalue()
