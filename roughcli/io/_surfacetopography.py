"""Instrument formats read by SurfaceTopography: the second, explicit reader.

An optional extra: ``pip install 'roughcli[formats]'`` installs SurfaceTopography, which
reads some 40 instrument formats (Digital Surf .sur/.mnt, Wyko .opd, Sensofar .plu,
Zygo .datx and MetroPro .dat, Alicona .al3d, Bruker .di/.spm, Keyence .vk4, ...). It is
used in two cases, and the result's ``metadata["reader"]`` says so:

- the extension is not one a native reader claims and SurfaceTopography's reader table
  (``SurfaceTopography.IO.readers``, each reader's ``file_extensions()``) lists it; the
  table is read from the library, so a format it adds is read without a change here
  (plus ``.di``, which its Bruker reader reads but does not list);
- a native text reader cannot parse a ``.txt .csv .dat .asc`` file that the library
  claims and reads, or the file under a text extension is binary (a MetroPro ``.dat``).

What is taken:

- ``nb_grid_pts`` (nx, ny) and ``physical_sizes`` (sx, sy): the spacing is sx / nx (and
  sy / ny), as SurfaceTopography defines it for uniform grids; a file without sizes needs
  ``--pixel-size`` (mm);
- ``unit``: the one unit of lengths and heights (SurfaceTopography's convention),
  converted to mm; where the file has none, ``--height-unit`` gives it (for the lateral
  sizes as well);
- the channel: ``--channel NAME|INDEX`` (``ReadOptions.channel``), else the file's default
  height channel; :meth:`SurfaceTopographyReader.channels` lists them;
- undefined data (a masked array): invalid points; heights [x, y] are transposed to
  rows = y;
- ``info`` (instrument, acquisition time, ...) as a JSON-serialisable dict.

Corrections of the library's readers (:data:`SPACING_FIXES`): NanoFocus ``.nms``, whose
header spacing is in nm where the library (1.x) reads mm.

Every item of metadata the file lacks (unit, lateral sizes) is named in one message.
A non-uniform line scan is read only with ``--resample`` (linear, onto uniform x).
Errors of the library are one line; its import-time warnings (NuMPI's "Could not import
mpi4py" notice) are silenced around the import only.

References
----------
SurfaceTopography, https://github.com/ContactEngineering/SurfaceTopography
"""

from __future__ import annotations

import datetime
import errno
import functools
import math
import warnings
from pathlib import Path

import numpy as np

from roughcli.errors import InputFormatError, MetadataError, MissingDependencyError
from roughcli.io._linescan import uniform_profile
from roughcli.io.base import Reader
from roughcli.io.metadata import MissingMetadataError, resolve_spacing, resolve_together
from roughcli.surface.heightmap import HeightMap, parse_unit, unit_to_mm

__all__ = ["read", "INSTALL_HINT", "library_extensions", "binary_extensions", "channel_names", "jsonable",
           "SurfaceTopographyReader"]

INSTALL_HINT = "pip install 'roughcli[formats]'"

#: Extensions SurfaceTopography reads that its reader table does not list.
UNLISTED_EXTENSIONS = {".di": "di"}


def _import_io():
    """``SurfaceTopography.IO``, its import-time warnings silenced; None if not installed."""
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=ImportWarning)
            warnings.filterwarnings("ignore", message=".*mpi4py.*")
            import SurfaceTopography.IO as stio
    except ImportError:
        return None
    return stio


@functools.lru_cache(maxsize=1)
def _table() -> dict[str, tuple[str, ...]]:
    """extension -> SurfaceTopography format names claiming it (empty if not installed)."""
    stio = _import_io()
    if stio is None:
        return {}
    table: dict[str, list[str]] = {}
    for reader in stio.readers:
        for ext in reader.file_extensions():
            table.setdefault(f".{ext.lower()}", []).append(reader.format())
    for ext, fmt in UNLISTED_EXTENSIONS.items():
        table.setdefault(ext, []).append(fmt)
    return {k: tuple(v) for k, v in table.items()}


def library_extensions() -> tuple[str, ...]:
    """Extensions SurfaceTopography reads, from its own reader table (empty if absent)."""
    return tuple(sorted(_table()))


#: Text extensions: the library detects which of its text readers (XYZ, ASCII) fits.
_TEXT_EXTENSIONS = (".txt", ".csv", ".asc", ".dat", ".tsv")


#: SurfaceTopography's text readers (the others read binary formats).
_TEXT_FORMATS = ("xyz", "asc")


def binary_extensions() -> tuple[str, ...]:
    """Extensions for which the library has a binary reader (``.dat``: MetroPro)."""
    return tuple(sorted(e for e, fmts in _table().items()
                        if any(f not in _TEXT_FORMATS for f in fmts)))


def _format_for(path) -> str | None:
    """The one SurfaceTopography format for ``path``'s extension, else None (detect).

    Naming the format makes a damaged file's error that of its reader alone (a corrupt
    .di: "File is not large enough ...", not every reader's attempt).
    """
    ext = path.suffix.lower()
    if ext in _TEXT_EXTENSIONS:
        with open(path, "rb") as fh:  # a binary .dat is MetroPro
            binary = b"\x00" in fh.read(4096)
        return "metropro" if binary and ext == ".dat" else None
    formats = _table().get(ext, ())
    return formats[0] if len(formats) == 1 else None


def _one_line(exc: BaseException, path, grid=None) -> str:
    """The library's message as one line (its 'tried XReader: ...' list shortened).

    Two failures of a damaged header get words instead of the bare OS/Python error:
    ``[Errno 22] Invalid argument`` (the reader seeks past a data block whose declared
    size is impossible, e.g. a GelSight .tmd declaring 4294967295 x 4294967295 points)
    and a MemoryError (a declared grid larger than memory); ``grid`` is the declared
    (nx, ny) where known.
    """
    if isinstance(exc, (OSError, MemoryError, OverflowError)) and (
            not isinstance(exc, OSError) or exc.errno == errno.EINVAL):
        try:
            size = f"{Path(path).stat().st_size} bytes"
        except OSError:
            size = "its size unknown"
        declared = (f"its header declares {int(grid[0])} x {int(grid[1])} points,"
                    if grid is not None else "its header declares a data block")
        why = ("more than memory holds" if isinstance(exc, MemoryError)
               else "at an impossible offset")
        return (f"{declared} {why} ({_bare(exc)}; the file has {size}): the header is "
                f"damaged or the file is not a complete {Path(path).suffix or 'instrument'} "
                f"file; export it again from the instrument's software")
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if not lines:
        return type(exc).__name__
    tried = [ln for ln in lines if ln.startswith("tried ")]
    if tried:
        return f"no SurfaceTopography reader recognises it ({len(tried)} tried)"
    text = "; ".join(lines)
    return text if len(text) <= 200 else text[:197] + "..."


def _bare(exc: BaseException) -> str:
    return str(exc) or type(exc).__name__


def jsonable(value):
    """``value`` with numpy scalars, arrays, dates and unknown objects made JSON-ready."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    if isinstance(value, (datetime.date, datetime.datetime)):
        return value.isoformat()
    if hasattr(value, "magnitude") and hasattr(value, "units"):  # a pint quantity
        return {"value": jsonable(value.magnitude), "unit": str(value.units)}
    return str(value)


def _open(path):
    stio = _import_io()
    if stio is None:
        raise MissingDependencyError(
            f"reading {path.suffix or 'this'} files needs SurfaceTopography, which is not "
            f"installed: run {INSTALL_HINT}"
        )
    fmt = _format_for(path)
    try:
        return stio.open_topography(str(path), format=fmt) if fmt else stio.open_topography(str(path))
    # The library raises many kinds (its ReadFileError family, ValueError, KeyError,
    # struct.error, ...) for a file it cannot read; every one is "cannot read", shown in
    # one line. --debug shows the library's traceback (chained).
    except Exception as exc:  # noqa: BLE001
        raise InputFormatError(f"SurfaceTopography cannot read {path.name!r}: "
                               f"{_one_line(exc, path)}") from exc


def channel_names(path) -> list[str]:
    """Names of the height channels SurfaceTopography finds in ``path``."""
    return [ch.name for ch in _open(path).channels]


def _channel(reader, wanted, name):
    chans = reader.channels
    if wanted is None:
        return reader.default_channel
    text = str(wanted).strip()
    for ch in chans:
        if ch.name == text:
            return ch
    if text.lstrip("-").isdigit() and 0 <= int(text) < len(chans):
        return chans[int(text)]
    listed = ", ".join(f"{i}: {c.name}" for i, c in enumerate(chans))
    raise InputFormatError(f"{name!r} has no channel {text!r}; it has {listed}: give "
                           f"--channel NAME or INDEX")


def _missing(ch, options, name):
    """Every item of metadata the channel lacks and no flag gives, in one error."""
    def unit():
        if ch.unit is None and options.height_unit is None:
            raise MissingMetadataError("the length unit", "--height-unit",
                                       "m, mm, um, nm; used for all lengths", name)

    def sizes():
        if (ch.physical_sizes is None and getattr(ch, "is_uniform", True) is not False
                and options.pixel_size is None):
            raise MissingMetadataError("pixel size", "--pixel-size", "mm", name)

    resolve_together(unit, sizes)


def _nms_spacing(reader, ch):
    """(dx, dy) [mm] of a NanoFocus .nms file, from its header.

    The header's spacing (two doubles at byte 1376) is in nm: SurfaceTopography's
    NMSReader (1.x) reads it as mm, which makes the pixel 10^6 too large (the example
    file's 312.5 becomes 312.5 mm where the instrument, a µsurf with 512 x 512 points on
    its 160 µm field, measured 312.5 nm). The heights (zmin, zmax in µm) are right.
    """
    raw = (ch.info or {}).get("raw_metadata") or {}
    dx, dy = raw.get("dx_mm"), raw.get("dy_mm")
    if dx is None or dy is None:
        return None
    return float(dx) * NM_TO_MM, float(dy) * NM_TO_MM


NM_TO_MM = 1e-6
#: Library readers whose spacing is corrected here: format -> (reader, channel) -> (dx, dy) [mm]
SPACING_FIXES = {"nms": _nms_spacing}


def read(path, options, rows=None) -> HeightMap:
    name = path.name
    reader = _open(path)
    ch = _channel(reader, options.channel, name)
    _missing(ch, options, name)
    file_unit = ch.unit
    unit_src = f"SurfaceTopography {type(reader).__name__} channel {ch.name!r} unit"
    if file_unit is None:
        file_unit = options.height_unit
        unit_src = "--height-unit (used for lateral sizes as well)"
    elif options.height_unit is not None and unit_to_mm(options.height_unit, "--height-unit") != unit_to_mm(str(file_unit)):
        raise MetadataError(
            f"--height-unit {options.height_unit} conflicts with the file's unit {file_unit}: "
            f"drop --height-unit"
        )
    factor = unit_to_mm(str(file_unit), f"unit in {name!r}")
    kwargs = {}
    sizes_src = f"SurfaceTopography {type(reader).__name__} physical_sizes"
    if ch.physical_sizes is None and getattr(ch, "is_uniform", True) is not False:
        kwargs["physical_sizes"] = tuple(n * options.pixel_size / factor for n in ch.nb_grid_pts)
        sizes_src = "--pixel-size"
    if ch.unit is None:
        kwargs["unit"] = str(file_unit)
    try:
        topo = reader.topography(channel_index=ch.index, **kwargs)
    except Exception as exc:  # noqa: BLE001 -- as in _open: any library failure, one line
        raise InputFormatError(f"SurfaceTopography cannot read {name!r}: "
                               f"{_one_line(exc, path, ch.nb_grid_pts)}") from exc
    unit = parse_unit(str(file_unit), "unit")
    meta = {"format": f"surfacetopography ({reader.format()})", "height_unit": unit,
            "length_unit": unit, "channel": ch.name,
            "channels": [c.name for c in reader.channels],
            "provenance": {"grid": f"SurfaceTopography {type(reader).__name__} nb_grid_pts "
                                   f"{tuple(int(n) for n in topo.nb_grid_pts)}",
                           "pixel_size": ("--pixel-size" if sizes_src == "--pixel-size"
                                          else f"{sizes_src} / nb_grid_pts"),
                           "height_unit": unit_src}}
    info = jsonable(getattr(topo, "info", None) or {})
    if info.get("instrument"):
        meta["instrument"] = info["instrument"]
    extra = {k: v for k, v in info.items() if k not in ("instrument", "raw_metadata")}
    if extra:
        meta["file_info"] = extra
    if not topo.is_uniform:
        x, z = topo.positions_and_heights()
        z = np.ma.filled(np.ma.masked_invalid(z).astype(float), np.nan)
        meta["provenance"]["pixel_size"] = "SurfaceTopography positions (non-uniform x)"
        return uniform_profile(np.asarray(x, float) * factor, z * factor, options, name, meta, path)
    heights = topo.heights()
    mask = np.ma.getmaskarray(heights)
    z = np.where(mask, np.nan, np.ma.getdata(heights).astype(float)) * factor
    sizes = np.atleast_1d(np.asarray(topo.physical_sizes, dtype=float))
    grid = np.atleast_1d(np.asarray(topo.nb_grid_pts))
    file_dx = float(sizes[0] / grid[0]) * factor
    file_dy = float(sizes[1] / grid[1]) * factor if sizes.size > 1 else None
    if sizes_src == "--pixel-size":
        file_dx = file_dy = None
    fix = SPACING_FIXES.get(reader.format())
    fixed = fix(reader, ch) if fix and sizes_src != "--pixel-size" else None
    if fixed is not None:
        file_dx, file_dy = fixed
        meta["provenance"]["pixel_size"] = (
            f"the {reader.format()} header's spacing in nm (SurfaceTopography "
            f"{type(reader).__name__} reads it as mm, 10^6 too large)")
    if z.ndim == 1:
        z = z[None, :]
        single = True
    else:
        z = z.T  # [x, y] -> rows = y
        single = z.shape[0] == 1
    dx, dy = resolve_spacing(file_dx, None if single else file_dy, options, name, single)
    valid = np.isfinite(z)
    meta["n_invalid"] = int((~valid).sum())
    return HeightMap(z, dx=dx, dy=dy, valid=None if valid.all() else valid, metadata=meta,
                     source=path)


class SurfaceTopographyReader(Reader):
    """Every other instrument format, read by SurfaceTopography (the ``formats`` extra)."""

    name = "surfacetopography"
    description = "instrument formats read by SurfaceTopography (pip install 'roughcli[formats]')"
    install_hint = INSTALL_HINT

    @property
    def extensions(self):  # from the library's reader table, on first use
        return library_extensions()

    read = staticmethod(read)  # the module's function: (path, options, rows=None)

    def channels(self, path) -> list[str]:
        return channel_names(path)
