"""Text matrices of heights: rows = y, columns = x.

Delimiter: comma, semicolon, tab or runs of spaces (detected from the first data line).
Leading ``#`` lines may carry metadata as ``key = value [unit]``:

    # dx = 1.1412 um
    # dy = 1.1412 um
    # height_unit = um

A file with one row or one column is a single profile.

Decimal mark (:func:`decimal_mark`): ``--decimal ,`` reads '0,123' as 0.123 (columns then
split by ';', tab or spaces); without it, a decimal comma is detected where it is
unambiguous (';'- or tab-separated cells such as '0,123;0,456', or space-separated
'0,1 0,2'), and a file of one 'digits,digits' value per line with no '.' anywhere is
refused: it is one column of decimal commas or two columns of integers, and only the
user knows which.
"""

from __future__ import annotations

import re

import numpy as np

from roughcli.errors import InputFormatError, MetadataError
from roughcli.io.base import Reader
from roughcli.io.metadata import resolve_height_unit, resolve_spacing, resolve_together
from roughcli.io.text import READ_FORMATS, text_lines
from roughcli.surface.heightmap import HeightMap, unit_to_mm

__all__ = ["read", "parse_header", "header_length", "split_text", "decimal_mark",
           "CsvReader", "NotNumericError"]


class NotNumericError(InputFormatError):
    """A data line holds text that is not a number: a header or layout the matrix reader
    does not know (the registry may hand such a file to SurfaceTopography)."""

_META = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_]*)\s*[=:]\s*(\S+)\s*(\S+)?\s*$")


def parse_header(lines):
    """Metadata dict from the leading comment lines; values keep their unit."""
    meta = {}
    for line in lines:
        m = _META.match(line.strip())
        if m:
            meta[m.group(1).lower()] = (m.group(2), m.group(3))
    return meta


_HEADER_KEYS = ("dx", "dy", "height_unit", "units")


def _header_hint(header) -> str:
    """How the header says what is missing, and the '#' lines it did not understand (a
    '# z unit = um' was ignored without a word: reviewer)."""
    other = [ln.strip() for ln in header if ln.strip().startswith("#")
             and ((m := _META.match(ln.strip())) is None or m.group(1).lower() not in _HEADER_KEYS)]
    hint = ", or header lines such as '# dx = 1 um' and '# height_unit = um'"
    if other:
        shown = ", ".join(repr(ln) for ln in other[:3]) + (" ..." if len(other) > 3 else "")
        hint += f" (not read: {shown}; the keys are {', '.join(_HEADER_KEYS)})"
    return hint


def header_length(meta, key, name):
    if key not in meta:
        return None
    value, unit = meta[key]
    try:
        number = float(value)
    except ValueError:
        raise MetadataError(f"header {key} = {value!r} in {name!r} is not a number") from None
    if unit is None:
        raise MetadataError(
            f"header {key} = {value} in {name!r} has no unit: write e.g. '# {key} = {value} um'"
        )
    return number * unit_to_mm(unit, f"unit of {key}")


def _split(line, delimiter):
    if delimiter is None:
        return line.split()
    return [c.strip() for c in line.split(delimiter)]


def split_text(lines, name):
    """(comment lines, [(line number, data line)], delimiter or None for spaces)."""
    header = [ln for ln in lines if ln.lstrip().startswith("#")]
    data_lines = [(i + 1, ln) for i, ln in enumerate(lines)
                  if ln.strip() and not ln.lstrip().startswith("#")]
    if not data_lines:
        raise InputFormatError(f"{name!r} has no data lines")
    first = data_lines[0][1]
    delimiter = next((d for d in (",", ";", "\t") if d in first), None)
    return header, data_lines, delimiter


_COMMA_NUMBER = re.compile(r"^[-+]?\d*,\d+(?:[eE][-+]?\d+)?$")
_SAMPLE_LINES = 200


def decimal_mark(data_lines, delimiter, decimal, name):
    """(column delimiter or None for spaces, True when ',' is the decimal mark).

    ``decimal`` is ``--decimal`` ('.', ',' or None: detect from the first data lines).

    Raises
    ------
    InputFormatError
        An ambiguous file: one 'digits,digits' value per line and no '.'.
    """
    if decimal == ",":
        first = data_lines[0][1]
        return next((d for d in (";", "\t") if d in first), None), True
    if decimal == "." or delimiter is None:
        return delimiter, False
    sample = [ln for _, ln in data_lines[:_SAMPLE_LINES]]
    other = next((d for d in (";", "\t") if d in data_lines[0][1]), None)
    if delimiter == "," and other is None:
        if any("." in ln for ln in sample):
            return ",", False
        words = [ln.split() for ln in sample]
        if all(w and all(_COMMA_NUMBER.match(c) for c in w) for w in words):
            if any(len(w) > 1 for w in words):
                return None, True  # '0,1 0,2': spaces split the columns
            lineno, line = data_lines[0]
            raise InputFormatError(
                f"{name!r} line {lineno}: {line.strip()!r} is either one number with a "
                f"decimal comma or two columns of integers: pass --decimal , to read "
                f"decimal commas (0,123 = 0.123) or --decimal . for comma-separated columns "
                f"(config input.decimal)")
        return ",", False
    cells = [c.strip() for ln in sample for c in ln.split(other or delimiter)]
    if any("," in c for c in cells) and all(
            "," not in c or _COMMA_NUMBER.match(c) for c in cells):
        return other or delimiter, True  # '0,123;0,456'
    return delimiter, False


#: Cells parsed per block: the Python lists of one block (~60 bytes a cell) stay ~16 MB.
BLOCK_CELLS = 2**18


def _scan(path, name):
    """Pass 1 over the lines: (comment lines, first data lines, number of data lines)."""
    header, sample, count = [], [], 0
    for i, ln in enumerate(text_lines(path)):
        if ln.lstrip().startswith("#"):
            header.append(ln)
        elif ln.strip():
            count += 1
            if len(sample) < _SAMPLE_LINES:
                sample.append((i + 1, ln))
    if not count:
        raise InputFormatError(f"{name!r} has no data lines")
    return header, sample, count


def _cells(line, lineno, delimiter, comma, width, name):
    cells = _split(line, delimiter)
    if comma:
        cells = [c.replace(",", ".") for c in cells]
    if delimiter is not None and cells and cells[-1] == "":
        cells = cells[:-1]  # trailing delimiter
    if width is not None and len(cells) != width:
        raise InputFormatError(
            f"{name!r} line {lineno}: {len(cells)} values where the first row has {width} "
            f"(ragged rows)"
        )
    return cells


def _parse_block(block, name):
    """float rows of ``block`` [(line number, cells)]: numpy's conversion, and the
    cell-by-cell one (empty cells are NaN, the first non-number named) where it fails."""
    try:
        return np.array([c for _, c in block], dtype=float)
    except ValueError:
        pass
    out = []
    for lineno, cells in block:
        try:
            out.append([float(c) if c.lower() not in ("nan", "") else np.nan for c in cells])
        except ValueError:
            bad = next(c for c in cells if not _is_number(c))
            raise NotNumericError(f"{name!r} line {lineno}: {bad!r} is not a number") from None
    return np.array(out, dtype=float)


def _parse(path, name, count, delimiter, comma, first):
    """Pass 2: the data lines, parsed block by block into one (count, width) array."""
    width = len(_cells(first[1], first[0], delimiter, comma, None, name))
    z = np.empty((count, width))
    block, row = [], 0
    per_block = max(1, BLOCK_CELLS // max(width, 1))
    for i, ln in enumerate(text_lines(path)):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        block.append((i + 1, _cells(ln, i + 1, delimiter, comma, width, name)))
        if len(block) == per_block:
            z[row:row + len(block)] = _parse_block(block, name)
            row += len(block)
            block = []
    if block:
        z[row:row + len(block)] = _parse_block(block, name)
    return z


def read(path, options, rows=None) -> HeightMap:
    """The matrix, streamed twice (count, then parse in blocks of ``BLOCK_CELLS``)."""
    name = path.name
    header, sample, count = _scan(path, name)
    if not any(_numeric_line(ln) for _, ln in sample):
        which = ("its one data line is not" if count == 1 else
                 f"none of its {count} data lines is" if count == len(sample) else
                 f"none of its first {len(sample)} data lines is")
        # not NotNumericError: no text reader (ours or SurfaceTopography's) reads a file
        # without a row of numbers, so the second reader is not tried
        raise InputFormatError(f"{name!r} is not a height table: {which} a row of numbers; "
                               f"{READ_FORMATS}")
    first = sample[0][1]
    delimiter = next((d for d in (",", ";", "\t") if d in first), None)
    delimiter, comma = decimal_mark(sample, delimiter, getattr(options, "decimal", None),
                                    name)
    z = _parse(path, name, count, delimiter, comma, sample[0])
    if np.isinf(z).any():
        i, j = (int(v[0]) for v in np.nonzero(np.isinf(z)))
        raise InputFormatError(
            f"{name!r} line {_line_of_row(path, i)}: {z[i, j]:g} is not a finite height "
            f"(Inf heights): write nan for a missing point"
        )
    meta = parse_header(header)
    file_dx = header_length(meta, "dx", name)
    file_dy = header_length(meta, "dy", name)
    unit_entry = meta.get("height_unit") or meta.get("units")
    file_unit = unit_entry[0] if unit_entry else None
    single = z.shape[0] == 1 or z.shape[1] == 1
    if z.size < 2:
        raise InputFormatError(f"{name!r} holds a single value: a profile needs at least 2 points")
    if z.shape[1] == 1:
        z = z.T
        file_dx = file_dx if file_dx is not None else file_dy
    try:
        (dx, dy), (unit, factor) = resolve_together(  # every missing item in one message
            lambda: resolve_spacing(file_dx, file_dy, options, name, single),
            lambda: resolve_height_unit(file_unit, options, name))
    except MetadataError as exc:
        if "could not be read" not in str(exc):
            raise
        raise MetadataError(f"{exc}{_header_hint(header)}") from None
    def said(key, value):
        return f"header '# {key} = {' '.join(v for v in value if v)}'"

    prov = {"pixel_size": said("dx", meta["dx"]) if file_dx is not None and "dx" in meta
            else said("dy", meta["dy"]) if file_dx is not None else "--pixel-size",
            "height_unit": said("height_unit" if "height_unit" in meta else "units", unit_entry)
            if file_unit is not None else "--height-unit"}
    metadata = {"format": "csv", "height_unit": unit, "delimiter": delimiter or "whitespace",
                "decimal": "," if comma else ".", "provenance": prov}
    z *= factor  # in place: the map may be most of the memory the run takes
    return HeightMap(z, dx=dx, dy=dy, metadata=metadata, source=path)


def _line_of_row(path, row):
    """The file line number of data row ``row`` (for a message; a third pass)."""
    seen = -1
    for i, ln in enumerate(text_lines(path)):
        if ln.strip() and not ln.lstrip().startswith("#"):
            seen += 1
            if seen == row:
                return i + 1
    return -1


def _numeric_line(line: str) -> bool:
    """Every cell of ``line`` (split at , ; tab or spaces) is a number (or nan, or empty):
    a row of a table, whatever its delimiter and decimal mark."""
    cells = [c for c in re.split(r"[,;\t ]+", line.strip()) if c]
    return bool(cells) and all(_is_number(c) for c in cells)


def _is_number(cell):
    try:
        float(cell)
        return True
    except ValueError:
        return cell.lower() == "nan" or cell == ""


class CsvReader(Reader):
    """Text matrix of heights (``, ; tab`` or spaces), ``# key = value unit`` header lines."""

    name = "csv"
    description = "text matrix of heights with a '# key = value unit' header"
    extensions = (".csv", ".txt", ".dat", ".asc", ".tsv")
    text = True

    def can_read(self, head: bytes) -> bool:
        return not head.startswith(b"\x89HDF")

    read = staticmethod(read)  # the module's function: (path, options, rows=None)
