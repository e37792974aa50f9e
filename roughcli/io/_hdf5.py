"""HDF5 height maps through h5py.

The 2-D dataset named by ``--dataset``, or the only 2-D dataset in the file. Spacing from
the dataset's ``dx``/``dy`` attributes in ``length_unit``, or from 1-D coordinate
datasets ``x``/``y`` (uniform; their ``units`` or ``length_unit`` attribute). Height unit
from ``height_unit`` or ``units``. Rows are read selectively when asked.
"""

from __future__ import annotations

import numpy as np

from roughcli.errors import InputFormatError, MetadataError
from roughcli.io.base import BLOCK_VALUES, Reader, tile_shape
from roughcli.io.magic import HDF5_MAGIC
from roughcli.io.metadata import resolve_height_unit, resolve_spacing, resolve_together
from roughcli.surface.heightmap import HeightMap, unit_to_mm

__all__ = ["read", "iter_row_blocks", "iter_blocks"]


def _attr_str(value):
    if value is None:
        return None
    if isinstance(value, np.void):
        value = value.tobytes()
    if isinstance(value, bytes):
        return value.decode(errors="replace")
    if isinstance(value, np.ndarray):
        value = value.item() if value.size == 1 else value
        if isinstance(value, bytes):
            return value.decode(errors="replace")
    return str(value)


def _attr_number(attrs, key, ds, path) -> float:
    """A scalar numeric attribute, or a MetadataError naming it."""
    value = np.asarray(attrs[key])
    if value.size != 1 or value.dtype.kind not in "iuf":
        shown = _attr_str(attrs[key]) if value.dtype.kind in "SUO" else value.tolist()
        raise MetadataError(
            f"attribute {key} of dataset {ds.name!r} in {path.name!r} must be one number, got "
            f"{shown!r}: fix the file or pass --pixel-size (mm)"
        )
    return float(value.item())


def _linked(f, name, path):
    """``f[name]``, or the one-line error for a dangling soft link or a broken external one."""
    import h5py

    try:
        return f[name]
    except (KeyError, OSError) as exc:
        link = f.get(name, getlink=True)
        if isinstance(link, h5py.SoftLink):
            raise InputFormatError(
                f"{name!r} in {path.name!r} is a soft link to {link.path!r}, which does not "
                f"exist: fix the link or choose another dataset with --dataset") from None
        if isinstance(link, h5py.ExternalLink):
            raise InputFormatError(
                f"{name!r} in {path.name!r} is an external link to {link.path!r} in "
                f"{link.filename!r}, which cannot be opened as HDF5 ({_reason(exc)}): fix "
                f"the link or copy the data into the file") from None
        raise InputFormatError(f"cannot open {name!r} in {path.name!r}: {_reason(exc)}") from None


def _reason(exc) -> str:
    text = str(exc.args[0]) if getattr(exc, "args", None) else str(exc)
    return text.replace("Unable to synchronously ", "unable to ").replace(
        "Can't synchronously ", "can't ")


def _damaged(ds, path, exc) -> InputFormatError:
    """A read of the data failed (corrupt chunk, bad filter, truncated file): one line."""
    return InputFormatError(
        f"dataset {ds.name!r} in {path.name!r} is damaged: HDF5 cannot read its data "
        f"({_reason(exc)}); re-export or re-copy the file")


def _data(ds, selection, path):
    """``ds[selection]`` as float64, a damaged chunk as the one-line error."""
    try:
        return np.asarray(ds[selection], dtype=float)
    except OSError as exc:
        raise _damaged(ds, path, exc) from None


def _find_dataset(f, name, path):
    import h5py

    if name is not None:
        if name not in f and f.get(name, getlink=True) is None:
            raise InputFormatError(f"dataset {name!r} not found in {path.name!r}")
        ds = _linked(f, name, path)
        if not isinstance(ds, h5py.Dataset) or ds.ndim != 2:
            raise InputFormatError(f"{name!r} in {path.name!r} is not a 2-D dataset")
        return _checked(ds, path)
    found = []
    f.visititems(lambda n, o: found.append(n) if isinstance(o, h5py.Dataset) and o.ndim == 2 else None)
    if not found:
        raise InputFormatError(f"{path.name!r} has no 2-D dataset: it must hold a height map")
    if len(found) > 1:
        raise InputFormatError(
            f"{path.name!r} has several 2-D datasets ({', '.join(found)}): choose one with --dataset"
        )
    return _checked(_linked(f, found[0], path), path)


def _checked(ds, path):
    """A 2-D dataset that can hold a height map: real numbers, no empty axis."""
    if not np.issubdtype(ds.dtype, np.number) or np.issubdtype(ds.dtype, np.complexfloating):
        raise InputFormatError(
            f"dataset {ds.name!r} in {path.name!r} is not numeric (dtype {ds.dtype}): it must "
            f"hold real heights"
        )
    if 0 in ds.shape:
        raise InputFormatError(
            f"dataset {ds.name!r} in {path.name!r} is empty (shape {ds.shape[0]} x {ds.shape[1]})"
        )
    return ds


def _spacing_from_coords(f, ds, axis_name, length):
    import h5py

    if axis_name not in f:
        return None
    c = f[axis_name]
    if not isinstance(c, h5py.Dataset) or c.ndim != 1 or c.shape[0] != length:
        return None
    if not np.issubdtype(c.dtype, np.number) or np.issubdtype(c.dtype, np.complexfloating):
        raise InputFormatError(
            f"coordinate {axis_name!r} in {f.filename.rsplit('/', 1)[-1]!r} is not numeric "
            f"(dtype {c.dtype})"
        )
    values = np.asarray(c[()], dtype=float)
    unit = _attr_str(c.attrs.get("units", c.attrs.get("length_unit")))
    if unit is None:
        raise MetadataError(
            f"coordinate {axis_name!r} has no units attribute: add one or pass --pixel-size"
        )
    if length < 2:
        return None
    steps = np.diff(values)
    if not np.allclose(steps, steps.mean(), rtol=1e-6, atol=0):
        raise InputFormatError(f"coordinate {axis_name!r} is not uniformly spaced")
    return float(abs(steps.mean()) * unit_to_mm(unit))


def _metadata(f, ds, path, options):

    ny, nx = ds.shape
    attrs = ds.attrs
    length_unit = _attr_str(attrs.get("length_unit"))
    file_dx = file_dy = None
    if "dx" in attrs or "dy" in attrs:
        if length_unit is None:
            raise MetadataError(
                f"dataset {ds.name!r} in {path.name!r} has dx/dy but no length_unit attribute: "
                f"add length_unit (m, mm, um, nm)"
            )
        factor = unit_to_mm(length_unit, "length_unit")
        if "dx" in attrs:
            file_dx = _attr_number(attrs, "dx", ds, path) * factor
        if "dy" in attrs:
            file_dy = _attr_number(attrs, "dy", ds, path) * factor
    else:
        file_dx = _spacing_from_coords(f, ds, "x", nx)
        file_dy = _spacing_from_coords(f, ds, "y", ny)
    if file_dx is None and file_dy is not None:
        file_dx = file_dy
    single = ny == 1 or nx == 1
    height_unit = _attr_str(attrs.get("height_unit", attrs.get("units")))
    (dx, dy), (unit, factor) = resolve_together(  # every missing item in one message
        lambda: resolve_spacing(file_dx, file_dy, options, path.name, single),
        lambda: resolve_height_unit(height_unit, options, path.name))
    unit_key = "height_unit" if "height_unit" in attrs else "units"
    prov = {"height_unit": f"attribute {unit_key} of {ds.name!r}" if height_unit is not None
            else "--height-unit",
            "pixel_size": (f"attributes dx/dy of {ds.name!r} [{length_unit}]"
                           if "dx" in attrs or "dy" in attrs
                           else "coordinates x/y" if file_dx is not None else "--pixel-size")}
    meta = {"format": "hdf5", "dataset": ds.name, "height_unit": unit,
            "length_unit": length_unit or "mm", "provenance": prov}
    return dx, dy, factor, meta


def _refuse_inf(block, ds, path, rows=None):
    """Inf is not a missing point (NaN is): refuse it, naming the first row that has one.

    ``rows`` are the map's row indices of the rows of ``block`` (None: 0, 1, ...).
    """
    bad = np.isinf(block)
    if bad.any():
        i = int(np.nonzero(bad.any(axis=1))[0][0])
        row = int(rows[i]) if rows is not None else i
        raise InputFormatError(
            f"dataset {ds.name!r} in {path.name!r} has Inf heights (first in row {row}): "
            f"replace them by NaN for missing points"
        )


def _open(path):
    import h5py

    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise InputFormatError(f"cannot open {path.name!r} as HDF5: {exc}") from None


def read(path, options, rows=None) -> HeightMap:
    with _open(path) as f:
        ds = _find_dataset(f, options.dataset, path)
        dx, dy, factor, meta = _metadata(f, ds, path, options)
        ny, nx = ds.shape
        transpose = nx == 1 and ny > 1  # a single column is a single profile
        if transpose:
            heights = _data(ds, np.s_[:, 0], path)[None, :] * factor
            _refuse_inf(heights, ds, path)
            return HeightMap(heights, dx=dy if np.isfinite(dy) else dx, dy=np.nan,
                             metadata=meta, source=path)
        if rows is None:
            heights = _data(ds, np.s_[()], path) * factor
            rows_arr = None
        else:
            rows_arr = np.unique(np.asarray(rows, dtype=int))
            heights = _data(ds, np.s_[rows_arr, :], path) * factor
        _refuse_inf(heights, ds, path, rows_arr)
        return HeightMap(heights, dx=dx, dy=dy, rows=rows_arr, full_shape=(ny, nx),
                         metadata=meta, source=path)


def _tile(ds, r0, r1, c0, c1, factor, path):
    """Heights [mm] of rows r0:r1, columns c0:c1 as float64, converted in place."""
    block = np.empty((r1 - r0, c1 - c0), dtype=float)
    try:
        ds.read_direct(block, np.s_[r0:r1, c0:c1])  # HDF5 converts: no second copy
    except OSError as exc:
        raise _damaged(ds, path, exc) from None
    block *= factor
    _refuse_inf(block, ds, path, np.arange(r0, r1))
    return block


def iter_row_blocks(path, options, block_rows=None):
    """Whole rows, ``block_rows`` at a time (default: as many as BLOCK_VALUES points hold)."""
    with _open(path) as f:
        ds = _find_dataset(f, options.dataset, path)
        _, _, factor, _ = _metadata(f, ds, path, options)
        ny, nx = ds.shape
        if nx == 1:
            col = _data(ds, np.s_[:, 0], path)[None, :] * factor
            _refuse_inf(col, ds, path)
            yield np.array([0]), col, np.isfinite(col)
            return
        step = block_rows or max(1, BLOCK_VALUES // nx)
        for start in range(0, ny, step):
            stop = min(ny, start + step)
            block = _tile(ds, start, stop, 0, nx, factor, path)
            yield np.arange(start, stop), block, np.isfinite(block)


def iter_blocks(path, options, max_values=BLOCK_VALUES):
    """Tiles (rows, first column, heights [mm], valid) of at most ``max_values`` points."""
    with _open(path) as f:
        ds = _find_dataset(f, options.dataset, path)
        _, _, factor, _ = _metadata(f, ds, path, options)
        ny, nx = ds.shape
        if nx == 1:  # a single column is a single profile: one row of ny points
            for start in range(0, ny, max(1, max_values)):
                stop = min(ny, start + max(1, max_values))
                z = _data(ds, np.s_[start:stop, 0], path)[None, :] * factor
                _refuse_inf(z, ds, path)
                yield np.array([0]), start, z, np.isfinite(z)
            return
        rows, cols = tile_shape(ny, nx, max_values, ds.chunks)
        for r0 in range(0, ny, rows):
            r1 = min(ny, r0 + rows)
            for c0 in range(0, nx, cols):
                c1 = min(nx, c0 + cols)
                z = _tile(ds, r0, r1, c0, c1, factor, path)
                yield np.arange(r0, r1), c0, z, np.isfinite(z)


def probe(path, options):
    """(ny, nx, dx, dy, metadata) without reading the heights."""
    with _open(path) as f:
        ds = _find_dataset(f, options.dataset, path)
        dx, dy, _, meta = _metadata(f, ds, path, options)
        ny, nx = ds.shape
        if nx == 1 and ny > 1:
            return 1, ny, (dy if np.isfinite(dy) else dx), np.nan, meta
        return ny, nx, dx, dy, meta


class Hdf5Reader(Reader):
    """HDF5 dataset with dx/dy/unit attributes or x/y coordinates; rows read selectively."""

    name = "hdf5"
    description = "HDF5 dataset (attributes dx, dy, length_unit, height_unit or x/y coordinates)"
    extensions = (".h5", ".hdf5", ".hdf")
    magic = (HDF5_MAGIC,)
    partial = True

    read = staticmethod(read)  # the module's function: (path, options, rows=None)
    iter_row_blocks = staticmethod(iter_row_blocks)
    iter_blocks = staticmethod(iter_blocks)

    def refuse(self, name: str) -> str:
        return f"{name!r} has an HDF5 extension but is not an HDF5 file"
