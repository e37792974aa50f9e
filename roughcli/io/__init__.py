"""Height-map readers: one module per format, one registry, one entry point.

:func:`read_heightmap` picks the reader from the file's extension, confirms it by the
file's magic bytes where the format has them (HDF5 ``\\x89HDF``, ZIP ``PK``, gzip
``\\x1f\\x8b``, NetCDF-3 ``CDF``), and returns a :class:`HeightMap` in mm. Readers never
guess physical metadata: pixel size and units come from the file or from
:class:`ReadOptions`, and a conflict between the two is an error.

Formats (``docs/formats.md`` says how each one's metadata is taken)
-------------------------------------------------------------------
``.h5 .hdf5 .hdf``            HDF5 (``_hdf5``), read partially
``.nc .nc4 .cdf .netcdf``     NetCDF-4 (an HDF5 file underneath: told from ``.h5`` by its
                              extension) or NetCDF-3 (``_netcdf``), read partially
``.x3p``                      ISO 5436-2 (``_x3p``)
``.gwy``                      Gwyddion's container (``_gwy``, gwyfile: the ``formats`` extra)
``.csv .txt .dat .asc .tsv``  sniffed from the first lines (:func:`_text_kind`): line scan
                              (``_linescan``, ``# columns =`` header), Dektak CSV
                              (``_stylus``), Gwyddion / ``h= w=`` matrix (``_asciiexport``),
                              x, y, z points (``_xyz``), else a matrix of heights (``_csv``)
``.prf`` / ``.hfm`` / ``.xyz`` line scan / stylus scan / point list
``<any text>.gz``             gzip-compressed text of the above
``.sur .opd .plu .datx ...``  SurfaceTopography (``pip install 'roughcli[formats]'``): the
                              extensions of its reader table, a binary ``.dat``, and text the
                              matrix reader cannot parse (``metadata["reader"]`` says so)

Every height map's ``metadata["reader"]`` names the reader; :func:`check_plausible` warns
of an implausible pixel size or height range, or refuses it for a solve
(``read_heightmap(..., refuse_implausible=True)``) unless the user's flag gave or
confirmed the value.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import replace
from pathlib import Path

import numpy as np

from roughcli.errors import InputFileError, InputFormatError
from roughcli.io._asciiexport import AsciiExportReader
from roughcli.io._asciiexport import sniff as sniff_ascii_export
from roughcli.io._csv import CsvReader, NotNumericError
from roughcli.io._gwy import GwyReader
from roughcli.io._hdf5 import Hdf5Reader
from roughcli.io._linescan import UNIFORM_TOLERANCE, LinescanReader, column_header
from roughcli.io._netcdf import NetcdfReader
from roughcli.io._stylus import DektakReader, HfmReader, is_dektak
from roughcli.io._surfacetopography import (
    SurfaceTopographyReader,
    binary_extensions,
    library_extensions,
)
from roughcli.io._x3p import X3pReader
from roughcli.io._xyz import XyzReader, looks_like_points
from roughcli.io.base import BLOCK_VALUES, Reader, tile_shape
from roughcli.io.magic import GZIP_MAGIC, HDF5_MAGIC, read_magic
from roughcli.io.metadata import (
    ImplausibleMetadataWarning,
    ReadOptions,
    check_plausible,
    resolve_height_unit,
    resolve_length_unit,
    resolve_spacing,
)
from roughcli.io.text import READ_FORMATS, GzipTextPath, head_bytes, open_text
from roughcli.surface.heightmap import HeightMap

__all__ = [
    "Reader",
    "ReadOptions",
    "read_heightmap",
    "iter_row_blocks",
    "iter_blocks",
    "BLOCK_VALUES",
    "tile_shape",
    "reader_for",
    "readers",
    "check_path",
    "READERS",
    "READERS_BY_NAME",
    "NATIVE_READERS",
    "extension_table",
    "check_plausible",
    "ImplausibleMetadataWarning",
    "resolve_spacing",
    "resolve_height_unit",
    "resolve_length_unit",
    "open_text",
]


def check_path(path: Path) -> Path:
    """``path`` if it is a non-empty file, else the one-line error."""
    path = Path(path)
    try:
        st = os.stat(path)  # never open: a FIFO would block
    except FileNotFoundError:
        if os.path.lexists(path):
            raise InputFileError(f"input {str(path)!r} is a dangling symbolic link: check "
                                 f"where it points") from None
        raise InputFileError(f"input file {str(path)!r} does not exist: check the path") from None
    except OSError as exc:
        shown = str(path) if len(str(path)) <= 80 else str(path)[:80] + "..."
        raise InputFileError(f"cannot use input {shown!r}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputFileError(f"input {str(path)!r} is a folder: give a height-map file")
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(f"input {str(path)!r} is not a regular file (a FIFO, device or "
                             f"socket): give a height-map file")
    if st.st_size == 0:
        raise InputFormatError(f"input file {str(path)!r} is empty")
    return path


_NATIVE: tuple[Reader, ...] = (
    Hdf5Reader(), NetcdfReader(), X3pReader(), CsvReader(), LinescanReader(), XyzReader(),
    AsciiExportReader(), DektakReader(), HfmReader(), GwyReader(),
)
_ST = SurfaceTopographyReader()
_READERS: tuple[Reader, ...] = (*_NATIVE, _ST)
#: format name -> reader
READERS_BY_NAME = {r.name: r for r in _READERS}
#: extension -> format name of the native readers (every extension belongs to one reader)
NATIVE_READERS = {ext: r.name for r in _NATIVE for ext in r.extensions}


def extension_table() -> dict[str, str]:
    """extension -> format name, the native readers' and SurfaceTopography's.

    SurfaceTopography's extensions come from the library's own reader table (imported on
    first use; empty when it is not installed); an extension both claim stays native.
    """
    table = {ext: _ST.name for ext in library_extensions()}
    table.update(NATIVE_READERS)
    return table


def __getattr__(name):
    # READERS needs SurfaceTopography's reader table: built on first access, not on import.
    if name == "READERS":
        return extension_table()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

_COLUMNS = re.compile(r"^\s*#\s*columns\s*[=:]", re.IGNORECASE)


def readers() -> tuple[Reader, ...]:
    """Every registered reader, in the registry's order."""
    return _READERS


def _effective_suffix(path: Path) -> tuple[str, bool]:
    """(extension without .gz, gzip-compressed by name)."""
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        return (suffixes[-2] if len(suffixes) > 1 else ""), True
    return (suffixes[-1] if suffixes else ""), False


def _text_kind(path: Path, gz: bool, default: str, options: ReadOptions | None) -> str:
    """Which text reader: told by the file's first lines, else ``default``.

    ``# columns =`` header: linescan (or csv for ``matrix``); Dektak's ``Scan Parameters``:
    dektak; a Gwyddion or ``h= w=`` header: ascii-export; three columns spanning a grid:
    xyz; two header-less columns with an increasing, uniform first one: refused, or read
    as a line scan when both ``--length-unit`` and ``--height-unit`` are given.
    """
    head = head_bytes(path, gz)
    if b"\x00" in head:
        raise InputFormatError(
            f"{path.name!r} is binary, not a text file of heights: check the file or its extension; "
            f"{READ_FORMATS}"
        )
    lines = head.decode("utf-8-sig", errors="replace").splitlines()  # a BOM hid "# columns"
    for line in lines:
        if _COLUMNS.match(line):
            value = line.split("=", 1)[-1] if "=" in line else line.split(":", 1)[-1]
            return "csv" if value.strip().lower() == "matrix" else "linescan"
    if default != "csv":
        return default
    if is_dektak(lines):
        return "dektak"
    if sniff_ascii_export(lines):
        return "ascii-export"
    complete = lines[:-1] if len(head) == 16384 else lines  # the last line may be cut
    if column_header(complete[:50]) is not None:  # 'µm µm' or 'X_(microns),y1' first
        return "linescan"
    if looks_like_points(complete[:200]):
        return "xyz"
    if (options or ReadOptions()).decimal != "," and _xz_pairs(complete, path.name,
                                                               options or ReadOptions()):
        return "linescan"
    return default


def _xz_pairs(lines, name, options) -> bool:
    """A header-less two-column matrix whose first column increases is an x, z scan.

    True (read it as a line scan) when the first column is strictly monotonic, the user
    gave both units and the x is uniform or ``--resample`` is given; otherwise refused,
    naming every flag still missing (``--resample`` for a non-uniform x).
    """
    data = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")][:50]
    if len(data) < 3:
        return False
    if options.decimal is None and not any("." in ln for ln in data) and all(
            ln.count(",") == 1 and not re.search(r"[;\t]", ln) for ln in data):
        return False  # '0,123' per line: decimal commas or integers (the csv reader asks)
    try:
        rows = [[float(c) for c in re.split(r"[,;\t]|\s+", ln.strip()) if c] for ln in data]
    except ValueError:
        return False
    if any(len(r) != 2 for r in rows):
        return False
    first = np.array([r[0] for r in rows])
    steps = np.diff(first)
    if not (np.all(steps > 0) or np.all(steps < 0)):
        return False
    h = (first[-1] - first[0]) / (first.size - 1)
    uniform = np.abs(first - (first[0] + h * np.arange(first.size))).max() <= UNIFORM_TOLERANCE * abs(h)
    flags = [f for f, given in (("--length-unit", options.length_unit),
                                ("--height-unit", options.height_unit)) if not given]
    if not flags and (uniform or options.resample):
        return True
    if uniform:
        how = (f"pass {' and '.join(flags)} (the file states no units) to read it as a line "
               f"scan, or add")
    else:
        flags = [*flags, *([] if options.resample else ["--resample"])]
        how = (f"pass {', '.join(flags[:-1]) + ' and ' if len(flags) > 1 else ''}{flags[-1]} "
               f"to read it as a line scan (its x is not uniform: --resample interpolates "
               f"it linearly onto uniform x), or add")
    raise InputFormatError(
        f"{name!r} has two columns and the first one increases like x: if it is a line "
        f"scan, {how} the header line '# columns = x [mm], z [um]' (with your units) or use "
        f"the extension .prf; if it really is a height matrix two pixels wide, add "
        f"'# columns = matrix'"
    )


def _is_binary(path: Path) -> bool:
    return b"\x00" in head_bytes(path, False)


def reader_for(path: Path, options: ReadOptions | None = None) -> Reader:
    """The reader for ``path``: by extension, confirmed by its magic bytes.

    A text extension holding binary data (NUL bytes: a MetroPro ``.dat``) goes to
    SurfaceTopography when one of the library's binary readers claims the extension; an extension no native
    reader claims goes to SurfaceTopography when the library lists it.
    """
    path = check_path(Path(path))  # before opening it: a FIFO would block
    ext, gz_name = _effective_suffix(path)
    magic = read_magic(path)
    gz = magic.startswith(GZIP_MAGIC)
    if gz_name and not gz:
        raise InputFormatError(f"{path.name!r} ends in .gz but is not gzip-compressed")
    name = NATIVE_READERS.get(ext)
    reader = READERS_BY_NAME.get(name)
    if gz:
        if reader is None or not reader.text:
            raise InputFormatError(
                f"{path.name!r} is gzip-compressed: only text files (.csv.gz, .txt.gz, "
                f".prf.gz, ...) are read compressed; decompress it first"
            )
        return READERS_BY_NAME[_text_kind(path, True, name, options)]
    if reader is None:
        # Unknown extension: only the magic bytes, or SurfaceTopography's table, decide.
        if magic.startswith(HDF5_MAGIC):
            return READERS_BY_NAME["hdf5"]
        if ext in library_extensions():
            return _ST
        more = "" if library_extensions() else (
            f"; more instrument formats are read with SurfaceTopography: "
            f"{_ST.install_hint}")
        raise InputFormatError(
            f"unknown file type {ext or '(no extension)'!r} for {path.name!r}: "
            f"supported are {', '.join(sorted(extension_table()))} (docs/formats.md){more}"
        )
    if reader.text:
        if not reader.can_read(magic) or _is_binary(path):
            if ext in binary_extensions():
                return _ST
            raise InputFormatError(
                f"{path.name!r} is binary, not a text file of heights: check the file or its extension; "
            f"{READ_FORMATS}"
            )
        return READERS_BY_NAME[_text_kind(path, False, name, options)]
    if not reader.can_read(magic):
        raise InputFormatError(reader.refuse(path.name))
    return reader


def read_heightmap(path, options: ReadOptions | None = None, rows=None, *,
                   refuse_implausible: bool = False) -> HeightMap:
    """Read a height map [mm] from ``path``.

    Parameters
    ----------
    path : str or Path
    options : ReadOptions
    rows : sequence of int, optional
        Read only these rows where the format allows it (HDF5, NetCDF); others read
        everything.
    refuse_implausible : bool
        An implausible pixel size or height range (:func:`check_plausible`) that no flag
        of the user's gave or confirmed raises :class:`MetadataError` (a solve) instead
        of an :class:`ImplausibleMetadataWarning` (``info``, the library default).
    """
    path = check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path, options)
    if options.decimal == "," and reader.text and reader.name != "csv":
        raise InputFormatError(
            f"--decimal , is read by the text-matrix reader only; {path.name!r} is read by "
            f"the {reader.name} reader, which takes '.' as the decimal mark: convert the file")
    try:
        if reader.text and read_magic(path, 2) == GZIP_MAGIC:
            hm = reader.read(GzipTextPath(path), options, rows=rows)
            hm = replace(hm, source=Path(path), metadata={**hm.metadata, "compression": "gzip"})
        else:
            hm = reader.read(path, options, rows=rows)
        hm = replace(hm, metadata={**hm.metadata, "reader": reader.name})
    except InputFormatError as native_error:
        hm = _second_reader(path, reader, options, rows, native_error)
    _refuse_inf(hm.heights, path)
    hm = _flag_provenance(hm, options)
    check_plausible(hm, path, options, refuse=refuse_implausible)
    return hm


def _flag_provenance(hm, options):
    """``hm`` whose provenance names --pixel-size where that flag gave or confirmed dx."""
    given = options.pixel_size
    if given is None or not np.isclose(hm.dx, given, rtol=1e-6, atol=0):
        return hm
    prov = dict(hm.metadata.get("provenance") or {})
    prov["pixel_size"] = "--pixel-size"
    return replace(hm, metadata={**hm.metadata, "provenance": prov})


def _second_reader(path, reader, options, rows, native_error):
    """SurfaceTopography's reading of a text file the native ``reader`` cannot parse.

    Only when the plain matrix reader (``csv``) met text that is not a number
    (:class:`NotNumericError`: a header or layout it does not know). A structural defect
    (ragged rows, a single value) or a sniffed dialect's refusal (scattered points,
    non-uniform x) stands; under a text extension SurfaceTopography
    also claims (.txt .csv .dat .asc), with the library installed. If the library cannot
    parse it either, the native error stands; if it parses it but lacks metadata, its
    one-line request for the flag is raised. The result's ``metadata["reader"]`` names
    SurfaceTopography and ``reader_note`` why.
    """
    ext, _ = _effective_suffix(path)
    if not isinstance(native_error, NotNumericError) or ext not in library_extensions():
        raise native_error
    try:
        hm = _ST.read(path, options, rows=rows)
    except InputFormatError:
        raise native_error from None
    why = str(native_error).replace(f"{path.name!r}", "").strip(" :")
    return replace(hm, metadata={**hm.metadata, "reader": _ST.name,
                                 "reader_note": f"native {reader.name} reader refused it ({why})"})


def _refuse_inf(heights, path):
    # NaN is an invalid point (see --missing); Inf is a broken value, never a height.
    if np.isinf(heights).any():
        raise InputFormatError(f"{path.name!r} has Inf heights: remove them or mark them invalid (NaN)")


def iter_row_blocks(path, options: ReadOptions | None = None, block_rows: int | None = None):
    """Yield (row_indices, heights [mm], valid) blocks of whole rows, for chunked passes.

    Only formats that read partially (HDF5, NetCDF) stream; the others yield the whole
    map once. ``block_rows`` defaults to as many rows as :data:`BLOCK_VALUES` points hold
    (at least one row: a block is never narrower than the map). For passes that do not
    need whole rows, :func:`iter_blocks` bounds the block in both directions.
    """
    path = check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path, options)
    if reader.partial:
        yield from reader.iter_row_blocks(path, options, block_rows)
    else:
        hm = read_heightmap(path, options, rows=None)
        yield hm.row_index, hm.heights, hm.valid_mask


def iter_blocks(path, options: ReadOptions | None = None, max_values: int = BLOCK_VALUES):
    """Yield (row_indices, first_column, heights [mm], valid) tiles of the whole map.

    Each tile holds at most ``max_values`` points (:func:`tile_shape`): rows
    ``row_indices`` and columns ``first_column`` .. ``first_column + heights.shape[1] - 1``.
    Formats that read partially (HDF5, NetCDF) stream; the others yield the whole map once
    (first column 0), having read it whole anyway.
    """
    path = check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path, options)
    if reader.partial:
        yield from reader.iter_blocks(path, options, max_values)
    else:
        hm = read_heightmap(path, options, rows=None)
        yield hm.row_index, 0, hm.heights, hm.valid_mask
