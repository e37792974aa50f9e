"""Line scans (stylus profiles) in text: two columns x, z, or a single column z.

How a line scan is told from a text matrix
------------------------------------------
A two-column text file could be an x, z profile or a height matrix two pixels wide, so
roughcontact never guesses. A text file is read as a line scan when

- a header line names its columns: ``# columns = x, z`` (or ``# columns = z`` for a
  single column of heights); units may be given in brackets,
  ``# columns = x [mm], z [um]``; or
- its extension is ``.prf`` (profile); the columns are then x, z if there are two and
  z if there is one.

Any other ``.csv``/``.txt``/``.dat`` file is a matrix of heights (rows = y), read by
``_csv``. Each of these may be gzip-compressed (``.csv.gz``, ``.txt.gz``, ``.prf.gz``).

Metadata (header lines ``# key = value [unit]``, as in the matrix reader)
-------------------------------------------------------------------------
- unit of x: the bracket in ``columns``, else ``# x_unit = mm`` / ``# length_unit = mm``,
  else ``--length-unit``;
- unit of z: the bracket in ``columns``, else ``# height_unit = um`` / ``# units = um``,
  else ``--height-unit``;
- single column: spacing from ``# dx = 0.5 um``, else ``--pixel-size`` (mm).

Non-uniform x
-------------
x must increase strictly. It counts as uniform when every x lies within 1 % of a step of
the straight line from its first to its last value (tolerates printed rounding).
Otherwise reading fails, unless ``ReadOptions(resample=True)`` (``--resample``) is given:
the profile is then interpolated linearly onto the same number of uniformly spaced points
over the same x range, and ``metadata["resampled"]`` says so. A NaN z is an invalid point.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from roughcli.errors import InputFormatError, MetadataError
from roughcli.io._csv import header_length, parse_header, split_text
from roughcli.io.base import Reader
from roughcli.io.metadata import (
    resolve_height_unit,
    resolve_length_unit,
    resolve_spacing,
    resolve_together,
)
from roughcli.io.text import open_text
from roughcli.surface.heightmap import HeightMap, parse_unit

__all__ = ["read", "parse_columns", "column_header", "ColumnHeader", "uniform_profile",
           "UNIFORM_TOLERANCE", "LinescanReader"]

UNIFORM_TOLERANCE = 0.01  # of a step

_COLUMNS = re.compile(r"^\s*#\s*columns\s*[=:]\s*(.*?)\s*$", re.IGNORECASE)
_COL = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:[\[(]\s*([^\])]*?)\s*[\])])?\s*$")


def parse_columns(spec: str, name: str):
    """``'x [mm], z [um]'`` -> [('x', 'mm'), ('z', 'um')]; units may be None."""
    parts = [p for p in re.split(r"[,;\t]|\s{2,}", spec) if p.strip()]
    if len(parts) == 1 and " " in parts[0].strip() and "[" not in parts[0]:
        parts = parts[0].split()
    cols = []
    for p in parts:
        m = _COL.match(p)
        if not m:
            raise InputFormatError(f"{name!r}: cannot read column {p.strip()!r} in '# columns = {spec}'")
        cols.append((m.group(1).lower(), m.group(2) or None))
    names = [c[0] for c in cols]
    if names not in (["x", "z"], ["z"]):
        raise InputFormatError(
            f"{name!r}: '# columns = {spec}' must name x, z (a line scan) or z (heights only)"
        )
    return cols


_LABEL_UNIT = re.compile(r"^\s*([A-Za-z][A-Za-z0-9 ]*?)[\s_]*(?:[\[(]\s*([^\])]*?)\s*[\])])?\s*$")


@dataclass(frozen=True)
class ColumnHeader:
    """The first line(s) of a two-column x, z text scan that state its units.

    lines : int            header lines before the data
    x_unit, z_unit : str or None
    count : int or None    the number a count line states (kept in the metadata: it is not
                           always the number of points, xy-2.txt states 23 for 24 points)
    source : str           the header as written, for the provenance
    """

    lines: int
    x_unit: str | None
    z_unit: str | None
    count: int | None
    source: str


def _known_unit(text):
    try:
        return parse_unit(text, "unit")
    except MetadataError:
        return None


def column_header(lines) -> ColumnHeader | None:
    """A unit line (``µm µm``, optionally followed by a point count) or a label line
    (``X_(microns),y1``, ``x [um]; z [nm]``) opening a two-column x, z scan, else None.

    A label line's first label must start with x and at least one label must carry a
    unit in brackets or parentheses; a label without one leaves that unit unknown.
    """
    body = [(i, ln) for i, ln in enumerate(lines) if ln.strip()]
    if len(body) < 3 or body[0][1].lstrip().startswith("#"):
        return None
    i0, first = body[0]
    cells = [c for c in re.split(r"[,;\t]|\s+", first.strip()) if c]
    if len(cells) == 2 and all(_known_unit(c) for c in cells):
        x_unit, z_unit = cells
        nxt = body[1][1].strip()
        count = int(nxt) if nxt.isdigit() else None
        end = body[1][0] if count is not None else i0
        return ColumnHeader(end + 1, x_unit, z_unit, count, f"line {i0 + 1} {first.strip()!r}")
    labels = [c for c in re.split(r"[,;\t]", first.strip()) if c.strip()]
    if len(labels) != 2:
        return None
    parsed = [_LABEL_UNIT.match(c) for c in labels]
    if not all(parsed) or not parsed[0].group(1).lower().startswith("x"):
        return None
    units = [m.group(2) for m in parsed]
    if not any(units):
        return None
    for u in units:
        if u and not _known_unit(u):
            raise MetadataError(f"line {i0 + 1} {first.strip()!r}: unknown unit {u!r}: use "
                                f"one of m, mm, um (µm, micron, microns), nm")
    return ColumnHeader(i0 + 1, units[0], units[1], None, f"line {i0 + 1} {first.strip()!r}")


def _header_value(meta, *keys):
    for k in keys:
        if k in meta:
            return meta[k]
    return None


def read(path, options, rows=None) -> HeightMap:

    name = path.name
    lines = open_text(path).splitlines()
    units_line = column_header(lines[:50])
    if units_line is not None:  # blanked, not dropped: line numbers stay the file's
        lines = [""] * units_line.lines + lines[units_line.lines:]
    header, data_lines, delimiter = split_text(lines, name)
    cols = None
    for ln in header:
        m = _COLUMNS.match(ln)
        if m:
            cols = parse_columns(m.group(1), name)
    table = []
    width = None
    for lineno, line in data_lines:
        cells = line.split() if delimiter is None else [c.strip() for c in line.split(delimiter)]
        if delimiter is not None and cells and cells[-1] == "":
            cells = cells[:-1]
        if width is None:
            width = len(cells)
        elif len(cells) != width:
            raise InputFormatError(
                f"{name!r} line {lineno}: {len(cells)} values where the first line has {width}"
            )
        try:
            table.append([np.nan if c.lower() in ("nan", "") else float(c) for c in cells])
        except ValueError:
            raise InputFormatError(f"{name!r} line {lineno}: {line.strip()!r} is not numbers") from None
    data = np.asarray(table, dtype=float)
    if cols is None:
        if width not in (1, 2):
            raise InputFormatError(
                f"{name!r}: a line scan has 1 (z) or 2 (x, z) columns, this file has {width}"
            )
        cols = [("x", None), ("z", None)] if width == 2 else [("z", None)]
        if units_line is not None and width == 2:
            cols = [("x", units_line.x_unit), ("z", units_line.z_unit)]
    if width != len(cols):
        raise InputFormatError(
            f"{name!r}: the header names {len(cols)} columns, the data have {width}"
        )
    if data.shape[0] < 2:
        raise InputFormatError(f"{name!r} holds a single point: a profile needs at least 2")
    meta = parse_header(header)
    z_unit = cols[-1][1]
    if z_unit is None:
        entry = _header_value(meta, "height_unit", "units", "z_unit")
        z_unit = entry[0] if entry else None
    x_unit = cols[0][1] if len(cols) == 2 else None
    if len(cols) == 2 and x_unit is None:
        entry = _header_value(meta, "x_unit", "length_unit")
        x_unit = entry[0] if entry else None
    file_dx = header_length(meta, "dx", name) if len(cols) == 1 else None
    (unit, factor), second = resolve_together(  # every missing item in one message
        lambda: resolve_height_unit(z_unit, options, name),
        (lambda: resolve_spacing(file_dx, None, options, name, True)) if len(cols) == 1
        else (lambda: resolve_length_unit(x_unit, options, name)))
    z = data[:, -1] * factor
    metadata = {"format": "linescan", "height_unit": unit, "columns": ", ".join(c[0] for c in cols)}
    if units_line is not None and units_line.count is not None:
        metadata["stated_count"] = units_line.count
    metadata["provenance"] = _provenance(cols, units_line, z_unit, x_unit, file_dx)

    if len(cols) == 1:
        dx, _ = second
        return HeightMap(z[None, :], dx=dx, dy=np.nan, metadata=metadata, source=path)

    lunit, lfactor = second
    metadata["length_unit"] = lunit
    x = data[:, 0] * lfactor
    return uniform_profile(x, z, options, name, metadata, path)


def _provenance(cols, units_line, z_unit, x_unit, file_dx):
    """Where the height unit and the spacing came from (header line, column or flag)."""
    def source(unit, bracket):
        if unit is None:
            return None
        if units_line is not None and unit in (units_line.x_unit, units_line.z_unit):
            return units_line.source
        return "the '# columns' header" if bracket else "a '# key = unit' header line"

    height = source(z_unit, cols[-1][1] is not None) or "--height-unit"
    if len(cols) == 1:
        return {"height_unit": height,
                "pixel_size": "header '# dx'" if file_dx is not None else "--pixel-size"}
    length = source(x_unit, cols[0][1] is not None) or "--length-unit"
    return {"height_unit": height, "pixel_size": f"the x column (unit from {length})"}


def uniform_profile(x, z, options, name, metadata, path, tolerance_mm=None):
    """The profile z(x) [mm] on its uniform grid, as a one-row :class:`HeightMap`.

    ``x`` [mm] must increase strictly (a decreasing x is reversed); it counts as uniform
    when every x lies within ``tolerance_mm`` -- by default ``UNIFORM_TOLERANCE`` of a
    step -- of the straight line from its first to its last value; otherwise the profile
    is refused unless ``options.resample``.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    if not np.all(np.isfinite(x)):
        raise InputFormatError(f"{name!r}: the x column has NaN values; every point needs its x")
    if x[-1] < x[0]:
        x, z = x[::-1], z[::-1]
    steps = np.diff(x)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise InputFormatError(
            f"{name!r}: x must increase strictly; it does not at x = {x[i + 1]:g} mm "
            f"(point {i + 2})"
        )
    n = x.size
    h = (x[-1] - x[0]) / (n - 1)
    deviation = np.abs(x - (x[0] + h * np.arange(n))).max()
    if deviation > (UNIFORM_TOLERANCE * h if tolerance_mm is None else tolerance_mm):
        if not options.resample:
            raise InputFormatError(
                f"{name!r}: x is not uniformly spaced (steps from {steps.min():.6g} to "
                f"{steps.max():.6g} mm): pass --resample to interpolate linearly onto "
                f"{n} uniform points"
            )
        valid = np.isfinite(z)
        if valid.sum() < 2:
            raise InputFormatError(f"{name!r}: fewer than 2 valid points, cannot resample")
        xu = x[0] + h * np.arange(n)
        zu = np.interp(xu, x[valid], z[valid])
        # a uniform point is invalid if its nearest measured neighbours are both invalid
        right = np.clip(np.searchsorted(x, xu), 1, n - 1)
        zu[~(valid[right - 1] | valid[right])] = np.nan
        z = zu
        metadata.update(resampled="linear, onto uniform x", original_step_min_mm=float(steps.min()),
                        original_step_max_mm=float(steps.max()))
    dx, _ = resolve_spacing(float(h), None, options, name, True)
    metadata["x_start_mm"] = float(x[0])
    return HeightMap(z[None, :], dx=dx, dy=np.nan, metadata=metadata, source=path)


class LinescanReader(Reader):
    """One profile: ``x, z`` or ``z`` columns named by a ``# columns = ...`` header."""

    name = "linescan"
    description = "line scan (x, z or z columns, '# columns = x [mm], z [um]' header)"
    extensions = (".prf",)
    text = True

    def can_read(self, head: bytes) -> bool:
        return not head.startswith(b"\x89HDF")

    read = staticmethod(read)  # the module's function: (path, options, rows=None)
