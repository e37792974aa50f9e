"""x, y, z point lists (three columns, one point a line), gridded when the points lie on a grid.

Gwyddion's XYZ export and many instruments write a map as one point a line. Such a file
is told from a three-column height matrix by its first two columns: they repeat values,
and every (x, y) pair occurs once, so together they span a regular grid. The file is read
as a map when

- the distinct x values, and the distinct y values, are each uniformly spaced (every
  value within ``GRID_TOLERANCE`` of a step of the straight line through them), and
- every grid node holds exactly one point (any order of lines).

Scattered points are refused with one line (interpolation onto a grid is a choice the
user makes, in Gwyddion's "Rasterize XYZ data" or similar). A NaN z is an invalid point.

Units: x, y and z carry no unit in the file; ``--length-unit`` (x and y) and
``--height-unit`` (z) must be given, or ``# x_unit = um`` / ``# height_unit = nm`` header
lines. Rows of the map are y, columns x.
"""

from __future__ import annotations

import numpy as np

from roughcli.errors import InputFormatError
from roughcli.io.base import Reader
from roughcli.io.metadata import (
    resolve_height_unit,
    resolve_length_unit,
    resolve_spacing,
    resolve_together,
)
from roughcli.io.text import open_text
from roughcli.surface.heightmap import HeightMap

__all__ = ["read", "looks_like_points", "GRID_TOLERANCE", "XyzReader"]

#: A coordinate counts as on the grid when within this fraction of a step of its node.
GRID_TOLERANCE = 1e-6


def _rows(text: str):
    """(header lines, [(line number, [x, y, z])]) of a whitespace/comma/semicolon table."""
    header, points = [], []
    for i, line in enumerate(text.splitlines()):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            header.append(s)
            continue
        cells = [c for c in s.replace(",", " ").replace(";", " ").split() if c]
        points.append((i + 1, cells))
    return header, points


def looks_like_points(lines) -> bool:
    """True when text lines (a file's head) look like an x, y, z list, not a matrix.

    Three numeric columns, at least four lines, and the first or second column repeats
    its values (a matrix of measured heights practically never does).
    """
    rows = []
    for line in lines:
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = s.replace(",", " ").replace(";", " ").split()
        if len(cells) != 3:
            return False
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            return False
    if len(rows) < 4:
        return False
    a = np.asarray(rows)
    pairs = {(r[0], r[1]) for r in rows}
    repeats = len(np.unique(a[:, 0])) < len(a) or len(np.unique(a[:, 1])) < len(a)
    return repeats and len(pairs) == len(rows)


def _axis(values, name, label):
    """(sorted distinct values, step) or raise when they are not uniformly spaced."""
    u = np.unique(values)
    if u.size < 2:
        raise InputFormatError(f"{name!r}: all points have the same {label}: not a map")
    h = (u[-1] - u[0]) / (u.size - 1)
    dev = np.abs(u - (u[0] + h * np.arange(u.size))).max() / h
    if dev > GRID_TOLERANCE:
        raise InputFormatError(
            f"{name!r} is a list of scattered x, y, z points ({label} values are not on a "
            f"regular grid): interpolate them onto a grid first (e.g. Gwyddion's "
            f"'Rasterize XYZ data') and export the map"
        )
    return u, h


def read(path, options, rows=None) -> HeightMap:
    name = path.name
    header, points = _rows(open_text(path))
    data = []
    for lineno, cells in points:
        if len(cells) != 3:
            raise InputFormatError(f"{name!r} line {lineno}: {len(cells)} values, an x, y, z "
                                   f"point list has 3")
        try:
            data.append([np.nan if c.lower() == "nan" else float(c) for c in cells])
        except ValueError:
            raise InputFormatError(f"{name!r} line {lineno}: {' '.join(cells)!r} is not numbers") from None
    a = np.asarray(data, dtype=float)
    if not np.isfinite(a[:, :2]).all():
        raise InputFormatError(f"{name!r}: an x or y coordinate is NaN; every point needs both")
    ux, hx = _axis(a[:, 0], name, "x")
    uy, hy = _axis(a[:, 1], name, "y")
    nx, ny = ux.size, uy.size
    if nx * ny != len(a):
        raise InputFormatError(
            f"{name!r}: {len(a)} points on a {nx} x {ny} grid: nodes are missing or repeated "
            f"(scattered points): interpolate them onto a grid first"
        )
    ix = np.rint((a[:, 0] - ux[0]) / hx).astype(int)
    iy = np.rint((a[:, 1] - uy[0]) / hy).astype(int)
    filled = np.zeros((ny, nx), dtype=int)
    np.add.at(filled, (iy, ix), 1)
    if (filled != 1).any():
        raise InputFormatError(f"{name!r}: some grid nodes hold two points and others none: "
                               f"not a gridded x, y, z list")
    meta_lines = {ln.lstrip("#").split("=")[0].strip().lower(): ln.split("=", 1)[1].strip()
                  for ln in header if "=" in ln}
    (lunit, lfactor), (hunit, hfactor) = resolve_together(  # every missing item at once
        lambda: resolve_length_unit(meta_lines.get("x_unit") or meta_lines.get("length_unit"),
                                    options, name, hint=" or a header line '# x_unit = um'"),
        lambda: resolve_height_unit(meta_lines.get("height_unit") or meta_lines.get("z_unit"),
                                    options, name))
    z = np.full((ny, nx), np.nan)
    z[iy, ix] = a[:, 2] * hfactor
    dx, dy = resolve_spacing(hx * lfactor, hy * lfactor, options, name, False)
    src_l = "--length-unit" if not (meta_lines.get("x_unit") or meta_lines.get("length_unit")) else "header"
    src_h = "--height-unit" if not (meta_lines.get("height_unit") or meta_lines.get("z_unit")) else "header"
    meta = {"format": "xyz points", "height_unit": hunit, "length_unit": lunit,
            "n_invalid": int((~np.isfinite(z)).sum()),
            "provenance": {
                "grid": f"{nx} distinct x by {ny} distinct y values of {len(a)} points",
                "pixel_size": f"step of the x and y columns, in {lunit} ({src_l})",
                "height_unit": f"{hunit} ({src_h})"}}
    valid = np.isfinite(z)
    return HeightMap(z, dx=dx, dy=dy, valid=None if valid.all() else valid, metadata=meta,
                     source=path)


class XyzReader(Reader):
    """x, y, z point lists on a regular grid (detected in .txt/.csv/.dat/.xyz files)."""

    name = "xyz"
    description = "x, y, z point list (one point a line) on a regular grid"
    extensions = (".xyz",)
    text = True

    read = staticmethod(read)  # the module's function: (path, options, rows=None)
