"""Height matrices exported as text by instrument software, with that software's header.

Two dialects, both told by their first lines (the registry sniffs them in .txt/.asc/.dat/
.csv files, also gzip-compressed):

Gwyddion's "ASCII data matrix" export (English and German labels)::

    # Channel: Height            (# Kanal:)
    # Width: 12.34 µm            (# Breite: 12,34 µm)   -- physical size along x
    # Height: 5678.9 nm          (# Höhe: 5678,9 nm)    -- physical size along y
    # Value units: m             (# Werteinheiten: m)   -- unit of the heights
    1 1.5 3
    ...

  The spacing is Width / columns and Height / rows (Gwyddion's sizes are of the whole
  field, as SurfaceTopography reads them). A decimal comma is read where the exporter
  writes one (German locale).

A matrix with a key=value header (as written by several interferometer programs)::

    h=305 w=75                                    -- rows, columns
    pixel size=3.69862e-007 m                     -- dx = dy
    data unit=rad
    height conversion factor (-> m)=2.91818e-008  -- heights [m] = value * factor

Rows of the matrix are y, columns x. A value ``nan`` is an invalid point.
"""

from __future__ import annotations

import re

import numpy as np

from roughcli.errors import InputFormatError, MetadataError
from roughcli.io.base import Reader
from roughcli.io.metadata import resolve_height_unit, resolve_spacing, resolve_together
from roughcli.io.text import open_text
from roughcli.surface.heightmap import HeightMap, unit_to_mm

__all__ = ["read", "sniff", "AsciiExportReader"]

_GWY_KEYS = {
    "channel": "channel", "kanal": "channel",
    "width": "width", "breite": "width",
    "height": "height", "höhe": "height", "hohe": "height",
    "value units": "value_units", "werteinheiten": "value_units",
}
_GWY = re.compile(r"^#\s*([^:=]+?)\s*:\s*(.*?)\s*$")
_HW = re.compile(r"^\s*h\s*=\s*(\d+)\s+w\s*=\s*(\d+)\s*$", re.IGNORECASE)
_KV = re.compile(r"^\s*([A-Za-z][^=]*?)\s*=\s*(.*?)\s*$")


def sniff(lines) -> bool:
    """True when the first lines are a Gwyddion or a ``h=.. w=..`` matrix header."""
    for line in lines[:12]:
        s = line.strip()
        if not s:
            continue
        if _HW.match(s):
            return True
        m = _GWY.match(s)
        if m and _GWY_KEYS.get(m.group(1).strip().lower()) in ("width", "height"):
            return True
    return False


def _number(text, what, name, lineno):
    t = text.strip()
    try:
        return float(t)
    except ValueError:
        pass
    try:
        return float(t.replace(",", "."))  # decimal comma (German locale)
    except ValueError:
        raise MetadataError(f"{name!r} line {lineno}: {what} {text!r} is not a number") from None


def _length(text, what, name, lineno):
    """(value [mm], unit) of ``'12.34 µm'``."""
    parts = text.strip().split()
    if len(parts) != 2:
        raise MetadataError(f"{name!r} line {lineno}: {what} {text!r} is not 'number unit'")
    return _number(parts[0], what, name, lineno) * unit_to_mm(parts[1], f"unit of {what}"), parts[1]


def _matrix(lines, start, name):
    rows = []
    width = None
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if not s:
            continue
        cells = s.replace(";", " ").replace("\t", " ").split()
        try:
            row = [float(c) for c in cells]
        except ValueError:
            try:
                row = [float(c.replace(",", ".")) for c in cells]
            except ValueError:
                raise InputFormatError(f"{name!r} line {i + 1}: {s[:40]!r} is not numbers") from None
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise InputFormatError(f"{name!r} line {i + 1}: {len(row)} values where the first "
                                   f"row has {width} (ragged rows)")
        rows.append(row)
    if not rows:
        raise InputFormatError(f"{name!r} has a header but no data lines")
    return np.asarray(rows, dtype=float)


def _read_gwyddion(lines, name, options):
    found, where, start = {}, {}, 0
    for i, line in enumerate(lines):
        s = line.strip()
        if not s.startswith("#"):
            start = i
            break
        m = _GWY.match(s)
        if m:
            key = _GWY_KEYS.get(m.group(1).strip().lower())
            if key:
                found[key], where[key] = m.group(2), (i + 1, s)
    z = _matrix(lines, start, name)
    ny, nx = z.shape
    file_dx = file_dy = None
    prov = {"grid": f"{ny} rows x {nx} columns of the matrix"}
    if "width" in found:
        w, _ = _length(found["width"], "Width", name, where["width"][0])
        file_dx = w / nx
        prov["pixel_size"] = f"line {where['width'][0]} {where['width'][1]!r} / {nx} columns"
    if "height" in found:
        h, _ = _length(found["height"], "Height", name, where["height"][0])
        file_dy = h / ny
        prov["pixel_size_y"] = f"line {where['height'][0]} {where['height'][1]!r} / {ny} rows"
    (dx, dy), (unit, factor) = resolve_together(  # every missing item in one message
        lambda: resolve_spacing(file_dx, file_dy, options, name, ny == 1),
        lambda: resolve_height_unit(found.get("value_units"), options, name))
    prov["height_unit"] = (f"line {where['value_units'][0]} {where['value_units'][1]!r}"
                           if "value_units" in found else "--height-unit")
    meta = {"format": "gwyddion ascii", "height_unit": unit, "length_unit": "mm",
            "provenance": prov}
    if "channel" in found:
        meta["channel"] = found["channel"]
    return z * factor, dx, dy, meta


def _read_keyvalue(lines, name, options):
    keys, where, start = {}, {}, None
    for i, line in enumerate(lines):
        s = line.strip()
        m = _HW.match(s)
        if m:
            keys["h"], keys["w"] = int(m.group(1)), int(m.group(2))
            where["grid"] = (i + 1, s)
            continue
        m = _KV.match(s)
        if m and not re.match(r"^[-+\d.]", s):
            keys[m.group(1).lower()] = m.group(2)
            where[m.group(1).lower()] = (i + 1, s)
            continue
        start = i
        break
    if start is None:
        raise InputFormatError(f"{name!r} has a header but no data lines")
    z = _matrix(lines, start, name)
    ny, nx = z.shape
    if "h" in keys and (keys["h"], keys["w"]) != (ny, nx):
        raise InputFormatError(f"{name!r}: the header says h={keys['h']} w={keys['w']}, the "
                               f"matrix has {ny} rows and {nx} columns")
    prov = {"grid": f"line {where['grid'][0]} {where['grid'][1]!r}" if "grid" in where
            else f"{ny} rows x {nx} columns"}
    file_dx = None
    if "pixel size" in keys:
        file_dx, _ = _length(keys["pixel size"], "pixel size", name, where["pixel size"][0])
        prov["pixel_size"] = f"line {where['pixel size'][0]} {where['pixel size'][1]!r}"
    conv = next((k for k in keys if k.startswith("height conversion factor")), None)
    if conv is None:  # neither pixel size nor unit: both named in one message
        (dx, dy), _ = resolve_together(
            lambda: resolve_spacing(file_dx, None, options, name, ny == 1),
            lambda: resolve_height_unit(None, options, name))
    else:
        dx, dy = resolve_spacing(file_dx, None, options, name, ny == 1)
    if conv is not None:
        if "-> m" not in conv:
            raise MetadataError(f"{name!r} line {where[conv][0]}: cannot tell the unit of "
                                f"{conv!r}: expected '(-> m)'")
        factor_m = _number(keys[conv], conv, name, where[conv][0])
        unit, factor = resolve_height_unit("m", options, name)
        factor = factor * factor_m
        prov["height_unit"] = f"line {where[conv][0]} {where[conv][1]!r}"
    else:
        unit, factor = resolve_height_unit(None, options, name)
        prov["height_unit"] = "--height-unit"
    meta = {"format": "matrix text (h= w= header)", "height_unit": unit, "length_unit": "mm",
            "provenance": prov}
    if "data unit" in keys:
        meta["raw_data_unit"] = keys["data unit"]
    return z * factor, dx, dy, meta


def read(path, options, rows=None) -> HeightMap:
    name = path.name
    lines = open_text(path).splitlines()
    first = next((ln.strip() for ln in lines if ln.strip()), "")
    if first.startswith("#"):
        z, dx, dy, meta = _read_gwyddion(lines, name, options)
    else:
        z, dx, dy, meta = _read_keyvalue(lines, name, options)
    if z.shape[1] == 1 and z.shape[0] > 1:
        raise InputFormatError(f"{name!r} holds a single column: export the profile as a row")
    valid = np.isfinite(z)
    meta["n_invalid"] = int((~valid).sum())
    return HeightMap(z, dx=dx, dy=dy if z.shape[0] > 1 else np.nan,
                     valid=None if valid.all() else valid, metadata=meta, source=path)


class AsciiExportReader(Reader):
    """Gwyddion ASCII export, or a matrix with an ``h= w=`` / ``pixel size=`` header."""

    name = "ascii-export"
    description = "text matrix with a Gwyddion or 'h= w= / pixel size=' header"
    extensions = ()  # sniffed in the text extensions of the csv reader
    text = True

    read = staticmethod(read)  # the module's function: (path, options, rows=None)
