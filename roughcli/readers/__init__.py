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
``.csv .txt .dat .asc .tsv``  text matrix of heights (``_csv``), or a line scan
                              (``_linescan``) when a ``# columns = x, z`` (or ``z``)
                              header line says so
``.prf``                      line scan (``_linescan``)
``<any text>.gz``             gzip-compressed text of the above
``.sur .opd .plu .datx ...``  handed to SurfaceTopography (``pip install 'roughcli[formats]'``)
"""

from __future__ import annotations

import gzip
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputFileError, InputFormatError, MetadataError
from ..heightmap import HeightMap, parse_unit, unit_to_mm

__all__ = [
    "ReadOptions",
    "read_heightmap",
    "iter_row_blocks",
    "reader_for",
    "READERS",
    "resolve_spacing",
    "resolve_height_unit",
    "resolve_length_unit",
    "open_text",
]


@dataclass(frozen=True)
class ReadOptions:
    """What the user says about a file; None means "take it from the file".

    pixel_size : float [mm] or None      dx (and dy, if the file gives neither)
    height_unit : str or None            m, mm, um (µm), nm
    dataset : str or None                HDF5/NetCDF variable name
    length_unit : str or None            unit of x coordinates in a line scan
    resample : bool                      resample a non-uniform line scan onto a uniform
                                         grid (linear); otherwise non-uniform x is an error
    """

    pixel_size: float | None = None
    height_unit: str | None = None
    dataset: str | None = None
    length_unit: str | None = None
    resample: bool = False


def _check_path(path: Path) -> Path:
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"input file {str(path)!r} does not exist: check the path")
    if path.is_dir():
        raise InputFileError(f"input {str(path)!r} is a folder: give a height-map file")
    if path.stat().st_size == 0:
        raise InputFormatError(f"input file {str(path)!r} is empty")
    return path


def _magic(path: Path, n: int = 8) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(n)


HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
ZIP_MAGIC = b"PK\x03\x04"
GZIP_MAGIC = b"\x1f\x8b"
NETCDF3_MAGIC = b"CDF"

# Formats SurfaceTopography reads (the optional extra ``roughcli[formats]``).
SURFACETOPOGRAPHY_EXTENSIONS = (
    ".sur", ".opd", ".opdx", ".plu", ".plux", ".datx", ".al3d", ".mnt", ".nms", ".di",
    ".ibw", ".sdf", ".vk3", ".vk4", ".vk6", ".lext", ".mi", ".nid", ".ezd", ".gwy",
    ".tmd", ".zon", ".os3d", ".spm", ".fld", ".frt",
)

# extension -> reader module name (imported lazily)
READERS = {
    ".h5": "hdf5",
    ".hdf5": "hdf5",
    ".hdf": "hdf5",
    ".nc": "netcdf",
    ".nc4": "netcdf",
    ".cdf": "netcdf",
    ".netcdf": "netcdf",
    ".x3p": "x3p",
    ".csv": "csv",
    ".txt": "csv",
    ".dat": "csv",
    ".asc": "csv",
    ".tsv": "csv",
    ".prf": "linescan",
    **{ext: "surfacetopography" for ext in SURFACETOPOGRAPHY_EXTENSIONS},
}

_TEXT = {"csv", "linescan"}
_COLUMNS = re.compile(r"^\s*#\s*columns\s*[=:]", re.IGNORECASE)


def _module(name: str):
    import importlib

    return importlib.import_module(f"._{name}", __name__)


class _GzipTextPath(type(Path())):
    """A path whose ``read_text`` decompresses gzip: lets the text readers read ``.gz``."""

    def read_text(self, encoding=None, errors=None):
        try:
            with gzip.open(self, "rt", encoding=encoding or "utf-8", errors=errors) as fh:
                return fh.read()
        except (OSError, EOFError) as exc:
            raise InputFormatError(f"{self.name!r} is not a valid gzip file: {exc}") from None


def open_text(path: Path) -> str:
    """The whole text of ``path`` (UTF-8, BOM dropped), gunzipped if it is gzip."""
    path = Path(path)
    try:
        if _magic(path, 2) == GZIP_MAGIC:
            return _GzipTextPath(path).read_text(encoding="utf-8-sig")
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputFormatError(
            f"{path.name!r} is not a text file (not UTF-8): check the file or its extension"
        ) from None


def _head_text(path: Path, gz: bool, nbytes: int = 16384) -> bytes:
    if gz:
        try:
            with gzip.open(path, "rb") as fh:
                return fh.read(nbytes)
        except (OSError, EOFError) as exc:
            raise InputFormatError(f"{path.name!r} is not a valid gzip file: {exc}") from None
    with open(path, "rb") as fh:
        return fh.read(nbytes)


def _effective_suffix(path: Path) -> tuple[str, bool]:
    """(extension without .gz, gzip-compressed by name)."""
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        return (suffixes[-2] if len(suffixes) > 1 else ""), True
    return (suffixes[-1] if suffixes else ""), False


def _text_kind(path: Path, gz: bool, default: str) -> str:
    """``linescan`` if a ``# columns =`` header line is there, else ``default``."""
    head = _head_text(path, gz)
    if b"\x00" in head:
        raise InputFormatError(
            f"{path.name!r} is binary, not a text file of heights: check the file or its extension"
        )
    lines = head.decode("utf-8", errors="replace").splitlines()
    for line in lines:
        if _COLUMNS.match(line):
            value = line.split("=", 1)[-1] if "=" in line else line.split(":", 1)[-1]
            return "csv" if value.strip().lower() == "matrix" else "linescan"
    if default == "csv":
        _refuse_xz_pairs(lines, path.name)
    return default


def _refuse_xz_pairs(lines, name):
    """A header-less two-column matrix whose first column increases is an x, z scan."""
    data = [ln for ln in lines[:-1] if ln.strip() and not ln.lstrip().startswith("#")][:50]
    if len(data) < 3:
        return
    try:
        rows = [[float(c) for c in re.split(r"[,;\t]|\s+", ln.strip()) if c] for ln in data]
    except ValueError:
        return
    if any(len(r) != 2 for r in rows):
        return
    first = np.array([r[0] for r in rows])
    steps = np.diff(first)
    if np.all(steps > 0) or np.all(steps < 0):
        raise InputFormatError(
            f"{name!r} has two columns and the first one increases like x: if it is a line "
            f"scan, add the header line '# columns = x [mm], z [um]' (with your units) or use "
            f"the extension .prf; if it really is a height matrix two pixels wide, add "
            f"'# columns = matrix'"
        )


def reader_for(path: Path):
    """The reader module for ``path``: by extension, confirmed by magic bytes."""
    path = Path(path)
    ext, gz_name = _effective_suffix(path)
    magic = _magic(path)
    gz = magic.startswith(GZIP_MAGIC)
    if gz_name and not gz:
        raise InputFormatError(f"{path.name!r} ends in .gz but is not gzip-compressed")
    name = READERS.get(ext)
    if gz:
        if name not in _TEXT:
            raise InputFormatError(
                f"{path.name!r} is gzip-compressed: only text files (.csv.gz, .txt.gz, "
                f".prf.gz, ...) are read compressed; decompress it first"
            )
        return _module(_text_kind(path, True, name))
    if name is None:
        # Unknown extension: only the magic bytes may decide.
        if magic.startswith(HDF5_MAGIC):
            return _module("hdf5")
        raise InputFormatError(
            f"unknown file type {ext or '(no extension)'!r} for {path.name!r}: "
            f"supported are {', '.join(sorted(set(READERS)))} (docs/formats.md)"
        )
    if name == "hdf5" and not magic.startswith(HDF5_MAGIC):
        raise InputFormatError(f"{path.name!r} has an HDF5 extension but is not an HDF5 file")
    if name == "netcdf" and not (magic.startswith(HDF5_MAGIC) or magic.startswith(NETCDF3_MAGIC)):
        raise InputFormatError(
            f"{path.name!r} has a NetCDF extension but is neither NetCDF-4 (HDF5) nor NetCDF-3"
        )
    if name == "x3p" and not magic.startswith(ZIP_MAGIC):
        raise InputFormatError(
            f"{path.name!r} has the .x3p extension but is not a ZIP archive: not an ISO 5436-2 file"
        )
    if name in _TEXT:
        if magic.startswith(HDF5_MAGIC):
            raise InputFormatError(
                f"{path.name!r} is binary, not a text file of heights: check the file or its extension"
            )
        return _module(_text_kind(path, False, name))
    return _module(name)


def read_heightmap(path, options: ReadOptions | None = None, rows=None) -> HeightMap:
    """Read a height map [mm] from ``path``.

    Parameters
    ----------
    path : str or Path
    options : ReadOptions
    rows : sequence of int, optional
        Read only these rows where the format allows it (HDF5, NetCDF); others read
        everything.
    """
    path = _check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path)
    if reader.__name__.endswith("._csv") and _magic(path, 2) == GZIP_MAGIC:
        hm = reader.read(_GzipTextPath(path), options, rows=rows)
        hm = replace(hm, source=Path(path), metadata={**hm.metadata, "compression": "gzip"})
    else:
        hm = reader.read(path, options, rows=rows)
    _refuse_inf(hm.heights, path)
    return hm


def _refuse_inf(heights, path):
    # NaN is an invalid point (see --missing); Inf is a broken value, never a height.
    if np.isinf(heights).any():
        raise InputFormatError(f"{path.name!r} has Inf heights: remove them or mark them invalid (NaN)")


def iter_row_blocks(path, options: ReadOptions | None = None, block_rows: int = 512):
    """Yield (row_indices, heights [mm], valid) blocks of the whole map, for chunked passes.

    Only formats that read partially (HDF5, NetCDF) stream; the others yield the whole
    map once.
    """
    path = _check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path)
    if hasattr(reader, "iter_row_blocks"):
        yield from reader.iter_row_blocks(path, options, block_rows)
    else:
        hm = read_heightmap(path, options, rows=None)
        yield hm.row_index, hm.heights, hm.valid_mask


def resolve_spacing(
    file_dx: float | None, file_dy: float | None, options: ReadOptions, name: str,
    single_profile: bool,
) -> tuple[float, float]:
    """dx, dy [mm] from the file, else from --pixel-size; a conflict is an error."""
    given = options.pixel_size
    if given is not None and not (math.isfinite(given) and given > 0):
        raise MetadataError(f"--pixel-size must be a positive length in mm, got {given!r}")
    if file_dx is None:
        if given is None:
            raise MetadataError(
                f"pixel size could not be read from {name!r}; you must provide it "
                f"with --pixel-size (mm)"
            )
        dx = given
    else:
        dx = file_dx
        if given is not None and not math.isclose(given, file_dx, rel_tol=1e-6):
            raise MetadataError(
                f"--pixel-size {given:g} mm conflicts with the file's dx = {file_dx:g} mm: "
                f"drop --pixel-size or fix the file"
            )
    dy = file_dy if file_dy is not None else (math.nan if single_profile else dx)
    for label, value in (("dx", dx), ("dy", dy)):
        if not (single_profile and label == "dy") and not (math.isfinite(value) and value > 0):
            raise MetadataError(f"pixel size {label} = {value!r} mm in {name!r} is not positive")
    return float(dx), float(dy)


def _resolve_unit(file_unit, given_text, flag, what, name, hint=""):
    """(unit, factor to mm): the file's unit, else the flag's; a conflict is an error."""
    given = parse_unit(given_text, flag) if given_text else None
    if file_unit is None:
        if given is None:
            raise MetadataError(
                f"{what} could not be read from {name!r}; you must provide it with {flag} "
                f"(m, mm, um, nm){hint}"
            )
        unit = given
    else:
        unit = parse_unit(file_unit, f"{what} in {name!r}")
        if given is not None and given != unit:
            raise MetadataError(
                f"{flag} {given} conflicts with the file's {what} {unit}: drop {flag} or fix "
                f"the file"
            )
    return unit, unit_to_mm(unit)


def resolve_height_unit(file_unit: str | None, options: ReadOptions, name: str) -> tuple[str, float]:
    """(unit, factor to mm) for heights, from the file, else from --height-unit."""
    return _resolve_unit(file_unit, options.height_unit, "--height-unit", "height unit", name)


def resolve_length_unit(file_unit: str | None, options: ReadOptions, name: str) -> tuple[str, float]:
    """(unit, factor to mm) for x coordinates, from the file, else from --length-unit."""
    return _resolve_unit(file_unit, options.length_unit, "--length-unit", "unit of x", name,
                         " or a header '# columns = x [mm], z [um]'")
