"""Writing result files safely: never a partial or an accidentally overwritten file.

The dataset goes to a temporary file in the target folder (same file system) and is
renamed into place only once complete, so an interrupted or failed write leaves nothing.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

from .errors import OutputError

__all__ = ["NETCDF_ENGINE", "check_output_path", "write_netcdf", "default_output_path"]

# h5netcdf: NetCDF-4/HDF5 through h5py, no netCDF-C library needed.
NETCDF_ENGINE = "h5netcdf"


def default_output_path(input_path) -> Path:
    """``<input stem>.contact.nc`` in the current folder."""
    return Path.cwd() / f"{Path(input_path).stem}.contact.nc"


def check_output_path(path, overwrite: bool) -> Path:
    """Refuse an output path before any work starts: stdout, existing file, bad folder."""
    if str(path) == "-":
        raise OutputError(
            "-o - is not supported: NetCDF is binary; give a file path and use "
            "--summary json|csv for output on stdout"
        )
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"output {str(path)!r} is a folder: give a file path ending in .nc")
    if path.exists() and not overwrite:
        raise OutputError(f"output {str(path)!r} exists: pass --overwrite to replace it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"output folder {str(parent)!r} does not exist: create it first")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"output folder {str(parent)!r} is not writable")
    return path


def _encoding(ds, compress: bool):
    if not compress:
        return None
    enc = {}
    for name, var in ds.data_vars.items():
        if var.dtype.kind in "fiu":
            enc[name] = {"compression": "gzip", "compression_opts": 4}
    return enc


def write_netcdf(ds, path, *, overwrite: bool = False, compress: bool = False) -> Path:
    """Write ``ds`` to ``path`` atomically (temporary file + rename)."""
    path = check_output_path(path, overwrite)
    parent = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine=NETCDF_ENGINE, encoding=_encoding(ds, compress))
        if path.exists() and not overwrite:  # appeared while we were solving
            raise OutputError(f"output {str(path)!r} exists: pass --overwrite to replace it")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a result is an ordinary file
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OutputError):
            raise
        if exc.errno == errno.ENOSPC:
            raise OutputError(
                f"no space left on the device to write {str(path)!r}: free space or choose "
                f"another folder with -o"
            ) from None
        raise OutputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path
