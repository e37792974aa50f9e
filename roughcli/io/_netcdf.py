"""NetCDF height maps through xarray (NetCDF-4 with engine h5netcdf, NetCDF-3 with scipy).

The variable named by ``--dataset``, or the only 2-D data variable (a 1-D one is a single
profile). Its dimensions are (y, x) or (x, y) by their names; other names are taken as
(rows = y, columns = x). Spacing from the 1-D coordinates of those dimensions (uniform,
with a ``units`` attribute, or ``unit`` as SurfaceTopography writes it), else from ``dx``/``dy`` attributes of the variable with a
``length_unit`` attribute, else from ``--pixel-size``. Height unit from the variable's
``units`` (or ``unit``) attribute, else ``--height-unit``. ``_FillValue``, ``scale_factor`` and
``add_offset`` are applied by xarray (CF); NaN heights are invalid points. Rows are read
lazily: only the rows asked for are loaded.
"""

from __future__ import annotations

import numpy as np

from roughcli.errors import InputFormatError, MetadataError
from roughcli.io.base import BLOCK_VALUES, Reader, tile_shape
from roughcli.io.magic import HDF5_MAGIC, NETCDF3_MAGIC, read_magic
from roughcli.io.metadata import resolve_height_unit, resolve_spacing, resolve_together
from roughcli.surface.heightmap import HeightMap, unit_to_mm

__all__ = ["read", "iter_row_blocks", "iter_blocks", "probe"]

_Y_NAMES = ("y", "Y", "lat", "row", "rows", "ny")
_X_NAMES = ("x", "X", "lon", "col", "column", "columns", "nx")


def _open(path):
    import xarray as xr

    engine = "scipy" if read_magic(path, 3) == NETCDF3_MAGIC else "h5netcdf"
    try:
        kwargs = {"phony_dims": "sort"} if engine == "h5netcdf" else {}  # plain-HDF5 .nc files
        return xr.open_dataset(path, engine=engine, decode_times=False, **kwargs)
    except Exception as exc:  # noqa: BLE001 -- any backend failure means "not readable"
        raise InputFormatError(f"cannot open {path.name!r} as NetCDF: {exc}") from None


def _values(var, path):
    """The variable's values as float64; a damaged chunk (HDF5 cannot read or decompress
    it, raised as OSError by h5py under h5netcdf) as the one-line error."""
    try:
        return np.asarray(var.values, dtype=float)
    except OSError as exc:
        reason = str(exc.args[0]) if exc.args else str(exc)
        reason = reason.replace("Can't synchronously ", "can't ")
        raise InputFormatError(
            f"variable {var.name!r} in {path.name!r} is damaged: its data cannot be read "
            f"({reason}); re-export or re-copy the file") from None


def _variable(ds, name, path):
    if name is not None:
        if name not in ds.variables:
            raise InputFormatError(
                f"variable {name!r} not found in {path.name!r}; it has {', '.join(ds.data_vars)}"
            )
        var = ds[name]
        if var.ndim not in (1, 2):
            raise InputFormatError(f"{name!r} in {path.name!r} is {var.ndim}-D, not a height map")
        return var
    found = [v for v in ds.data_vars if ds[v].ndim == 2]
    if not found:
        found = [v for v in ds.data_vars if ds[v].ndim == 1]
        if len(found) != 1:
            raise InputFormatError(
                f"{path.name!r} has no 2-D variable: it must hold a height map"
            )
    if len(found) > 1:
        raise InputFormatError(
            f"{path.name!r} has several 2-D variables ({', '.join(found)}): choose one with --dataset"
        )
    return ds[found[0]]


def _orient(var):
    """(variable with dims (y, x) or (x,), y dim or None, x dim)."""
    if var.ndim == 1:
        return var, None, var.dims[0]
    d0, d1 = var.dims
    if d0 in _X_NAMES and d1 in _Y_NAMES:
        var = var.transpose(d1, d0)
        d0, d1 = d1, d0
    return var, d0, d1


def _first_attr(attrs, *keys):
    """The first of ``keys`` present in ``attrs`` (CF's ``units``; SurfaceTopography's own
    writer uses ``unit``), else None."""
    for key in keys:
        if key in attrs:
            return attrs[key]
    return None


def _coord_step(ds, dim, path):
    if dim is None or dim not in ds.coords:
        return None, None
    c = ds.coords[dim]
    unit = _first_attr(c.attrs, "units", "unit", "length_unit")
    if unit is None:
        raise MetadataError(
            f"coordinate {dim!r} in {path.name!r} has no units attribute: add one or pass --pixel-size"
        )
    values = np.asarray(c.values, dtype=float)
    if values.size < 2:
        return None, str(unit)
    steps = np.diff(values)
    if not np.allclose(steps, steps.mean(), rtol=1e-6, atol=0):
        raise InputFormatError(f"coordinate {dim!r} in {path.name!r} is not uniformly spaced")
    return float(abs(steps.mean()) * unit_to_mm(str(unit), f"units of {dim!r}")), str(unit)


def _attr_length(var, key, path):
    try:
        return float(np.asarray(var.attrs[key], dtype=float).item())
    except (TypeError, ValueError):
        raise MetadataError(
            f"attribute {key} = {var.attrs[key]!r} of {var.name!r} in {path.name!r} is not a "
            f"single number"
        ) from None


def _metadata(ds, var, ydim, xdim, path, options):

    file_dx, x_unit = _coord_step(ds, xdim, path)
    file_dy, _ = _coord_step(ds, ydim, path)
    length_unit = x_unit
    if file_dx is None and ("dx" in var.attrs or "dy" in var.attrs):
        length_unit = var.attrs.get("length_unit")
        if length_unit is None:
            raise MetadataError(
                f"variable {var.name!r} in {path.name!r} has dx/dy but no length_unit attribute"
            )
        factor = unit_to_mm(str(length_unit), "length_unit")
        file_dx = _attr_length(var, "dx", path) * factor if "dx" in var.attrs else None
        file_dy = _attr_length(var, "dy", path) * factor if "dy" in var.attrs else None
    if file_dx is None and file_dy is not None:
        file_dx = file_dy
    single = ydim is None or var.sizes[ydim] == 1
    height_unit = _first_attr(var.attrs, "units", "unit", "height_unit")
    (dx, dy), (unit, factor) = resolve_together(  # every missing item in one message
        lambda: resolve_spacing(file_dx, file_dy, options, path.name, single),
        lambda: resolve_height_unit(None if height_unit is None else str(height_unit),
                                    options, path.name))
    meta = {"format": "netcdf", "dataset": str(var.name), "height_unit": unit,
            "length_unit": str(length_unit or "mm")}
    if var.attrs.get("long_name"):
        meta["long_name"] = str(var.attrs["long_name"])
    return dx, dy, factor, meta


def _prepared(path, options):
    ds = _open(path)
    try:
        var = _variable(ds, options.dataset, path)
        if not np.issubdtype(var.dtype, np.number) or np.issubdtype(var.dtype, np.complexfloating):
            raise InputFormatError(f"variable {var.name!r} in {path.name!r} is not real-valued")
        if 0 in var.shape:
            raise InputFormatError(f"variable {var.name!r} in {path.name!r} is empty "
                                   f"(shape {tuple(var.shape)})")
        var, ydim, xdim = _orient(var)
        dx, dy, factor, meta = _metadata(ds, var, ydim, xdim, path, options)
    except Exception:
        ds.close()
        raise
    return ds, var, ydim, xdim, dx, dy, factor, meta


def _quiet_dask():
    """xarray's dask checks without importing dask (0.15 s of a NetCDF read when dask is
    installed; :func:`roughcli.results.lazy_dask.no_dask_import`, as for the writer)."""
    from roughcli.results.lazy_dask import no_dask_import

    return no_dask_import()


def probe(path, options):
    """(ny, nx, dx, dy, metadata) without reading the heights."""
    with _quiet_dask():
        ds, var, ydim, xdim, dx, dy, _, meta = _prepared(path, options)
    with _quiet_dask(), ds:
        ny = 1 if ydim is None else var.sizes[ydim]
        return ny, var.sizes[xdim], dx, dy, meta


def read(path, options, rows=None) -> HeightMap:
    with _quiet_dask():
        ds, var, ydim, xdim, dx, dy, factor, meta = _prepared(path, options)
    with _quiet_dask(), ds:
        if ydim is None:
            z = _values(var, path)[None, :] * factor
            return HeightMap(z, dx=dx, dy=np.nan, metadata=meta, source=path)
        ny, nx = var.sizes[ydim], var.sizes[xdim]
        if rows is None:
            z = _values(var, path) * factor
            rows_arr = None
        else:
            rows_arr = np.unique(np.asarray(rows, dtype=int))
            z = _values(var.isel({ydim: rows_arr}), path).reshape(-1, nx)
            z = z * factor
        return HeightMap(z, dx=dx, dy=dy, rows=rows_arr, full_shape=(ny, nx),
                         metadata=meta, source=path)


def _checked_block(z, path):
    if np.isinf(z).any():
        raise InputFormatError(f"{path.name!r} has Inf heights: remove them or mark "
                               f"them invalid (NaN)")
    return z


def iter_row_blocks(path, options, block_rows=None):
    """Whole rows, ``block_rows`` at a time (default: as many as BLOCK_VALUES points hold)."""
    with _quiet_dask():
        ds, var, ydim, xdim, _, _, factor, _ = _prepared(path, options)
    with _quiet_dask(), ds:
        if ydim is None:
            z = _checked_block(_values(var, path)[None, :] * factor, path)
            yield np.array([0]), z, np.isfinite(z)
            return
        ny, nx = var.sizes[ydim], var.sizes[xdim]
        step = block_rows or max(1, BLOCK_VALUES // nx)
        for start in range(0, ny, step):
            stop = min(ny, start + step)
            z = _values(var.isel({ydim: slice(start, stop)}), path) * factor
            yield np.arange(start, stop), _checked_block(z, path), np.isfinite(z)


def _chunks(var, ydim, xdim):
    """(rows, columns) of the variable's HDF5 chunks, or None."""
    sizes = var.encoding.get("chunksizes")
    if not sizes or len(sizes) != 2:
        return None
    by_dim = dict(zip(var.encoding.get("original_dims", var.dims), sizes))
    if ydim in by_dim and xdim in by_dim:
        return int(by_dim[ydim]), int(by_dim[xdim])
    return None


def iter_blocks(path, options, max_values=BLOCK_VALUES):
    """Tiles (rows, first column, heights [mm], valid) of at most ``max_values`` points."""
    with _quiet_dask():
        ds, var, ydim, xdim, _, _, factor, _ = _prepared(path, options)
    with _quiet_dask(), ds:
        if ydim is None:  # a single profile: column chunks of its one row
            n = var.sizes[xdim]
            step = max(1, max_values)
            for c0 in range(0, n, step):
                z = _values(var.isel({xdim: slice(c0, c0 + step)}), path)
                z = _checked_block(z[None, :] * factor, path)
                yield np.array([0]), c0, z, np.isfinite(z)
            return
        ny, nx = var.sizes[ydim], var.sizes[xdim]
        rows, cols = tile_shape(ny, nx, max_values, _chunks(var, ydim, xdim))
        for r0 in range(0, ny, rows):
            r1 = min(ny, r0 + rows)
            for c0 in range(0, nx, cols):
                c1 = min(nx, c0 + cols)
                tile = var.isel({ydim: slice(r0, r1), xdim: slice(c0, c1)})
                z = _checked_block(_values(tile, path) * factor, path)
                yield np.arange(r0, r1), c0, z.reshape(r1 - r0, c1 - c0), np.isfinite(z)


class NetcdfReader(Reader):
    """NetCDF-4 (HDF5 underneath) or NetCDF-3 variable on (y, x); rows read selectively."""

    name = "netcdf"
    description = "NetCDF-4 or NetCDF-3 variable on (y, x) with units and coordinates"
    extensions = (".nc", ".nc4", ".cdf", ".netcdf")
    magic = (HDF5_MAGIC, NETCDF3_MAGIC)
    partial = True

    read = staticmethod(read)  # the module's function: (path, options, rows=None)
    iter_row_blocks = staticmethod(iter_row_blocks)
    iter_blocks = staticmethod(iter_blocks)

    def refuse(self, name: str) -> str:
        return f"{name!r} has a NetCDF extension but is neither NetCDF-4 (HDF5) nor NetCDF-3"
