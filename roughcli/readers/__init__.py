"""Height-map readers: one module per format, one registry, one entry point.

:func:`read_heightmap` picks the reader from the file's extension, confirms it by the
file's magic bytes where the format has them, and returns a :class:`HeightMap` in mm.
Readers never guess physical metadata: pixel size and height unit come from the file or
from :class:`ReadOptions`, and a conflict between the two is an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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
]


@dataclass(frozen=True)
class ReadOptions:
    """What the user says about a file; None means "take it from the file".

    pixel_size : float [mm] or None      dx (and dy, if the file gives neither)
    height_unit : str or None            m, mm, um, nm
    dataset : str or None                HDF5/NetCDF variable name
    """

    pixel_size: float | None = None
    height_unit: str | None = None
    dataset: str | None = None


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

# extension -> reader module name (imported lazily)
READERS = {
    ".h5": "hdf5",
    ".hdf5": "hdf5",
    ".hdf": "hdf5",
    ".csv": "csv",
    ".txt": "csv",
    ".dat": "csv",
    ".asc": "csv",
    ".tsv": "csv",
}


def reader_for(path: Path):
    """The reader module for ``path``: by extension, confirmed by magic bytes."""
    from . import _csv, _hdf5

    modules = {"hdf5": _hdf5, "csv": _csv}
    ext = path.suffix.lower()
    magic = _magic(path)
    name = READERS.get(ext)
    if name is None:
        # Unknown extension: only the magic bytes may decide.
        if magic.startswith(HDF5_MAGIC):
            return _hdf5
        raise InputFormatError(
            f"unknown file type {ext or '(no extension)'!r} for {path.name!r}: "
            f"supported are {', '.join(sorted(set(READERS)))}"
        )
    if name == "hdf5" and not magic.startswith(HDF5_MAGIC):
        raise InputFormatError(f"{path.name!r} has an HDF5 extension but is not an HDF5 file")
    if name == "csv" and (magic.startswith(HDF5_MAGIC) or b"\x00" in _magic(path, 4096)):
        raise InputFormatError(
            f"{path.name!r} is binary, not a text matrix of heights: check the file or its extension"
        )
    return modules[name]


def read_heightmap(path, options: ReadOptions | None = None, rows=None) -> HeightMap:
    """Read a height map [mm] from ``path``.

    Parameters
    ----------
    path : str or Path
    options : ReadOptions
    rows : sequence of int, optional
        Read only these rows where the format allows it (HDF5); others read everything.
    """
    path = _check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path)
    hm = reader.read(path, options, rows=rows)
    if not np.isfinite(hm.heights[np.asarray(hm.valid_mask)]).all():
        raise InputFormatError(f"{path.name!r} has Inf heights: remove or mask them")
    return hm


def iter_row_blocks(path, options: ReadOptions | None = None, block_rows: int = 512):
    """Yield (row_indices, heights [mm], valid) blocks of the whole map, for chunked passes.

    Only formats that read partially (HDF5) stream; the others yield the whole map once.
    """
    path = _check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path)
    if hasattr(reader, "iter_row_blocks"):
        yield from reader.iter_row_blocks(path, options, block_rows)
    else:
        hm = reader.read(path, options, rows=None)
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


def resolve_height_unit(file_unit: str | None, options: ReadOptions, name: str) -> tuple[str, float]:
    """(unit, factor to mm) for heights, from the file, else from --height-unit."""
    given = parse_unit(options.height_unit, "--height-unit") if options.height_unit else None
    if file_unit is None:
        if given is None:
            raise MetadataError(
                f"height unit could not be read from {name!r}; you must provide it "
                f"with --height-unit (m, mm, um, nm)"
            )
        unit = given
    else:
        unit = parse_unit(file_unit, f"height unit in {name!r}")
        if given is not None and given != unit:
            raise MetadataError(
                f"--height-unit {given} conflicts with the file's height unit {unit}: "
                f"drop --height-unit or fix the file"
            )
    return unit, unit_to_mm(unit)
