"""Writing result files safely: never a partial or an accidentally overwritten file.

The dataset goes to a temporary file in the target folder (same file system) and is
renamed into place only once complete, so an interrupted or failed write leaves nothing.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import stat
import tempfile
from pathlib import Path

from roughcli.errors import OutputError

__all__ = ["NETCDF_ENGINE", "check_target", "check_output_path", "atomic_write", "write_netcdf",
           "default_output_path", "target_state", "temp_prefix", "import_writer"]

# h5netcdf: NetCDF-4/HDF5 through h5py, no netCDF-C library needed.
NETCDF_ENGINE = "h5netcdf"


def default_output_path(input_path) -> Path:
    """``<input stem>.contact.nc`` in the current folder."""
    return Path.cwd() / f"{Path(input_path).stem}.contact.nc"


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _stat(path: Path, what: str):
    """``os.stat(path)`` (symlinks followed), None for a new path, else the one-line error."""
    try:
        return os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise OutputError(f"{what} {str(path)[:80]!r}... is a name too long for the system "
                              f"({len(os.fsencode(str(path)))} bytes): choose a shorter one") from None
        raise OutputError(f"cannot use {what} {str(path)!r}: {exc.strerror or exc}") from None


def _kind(mode: int) -> str:
    for test, word in ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return word
    return "not a regular file"


def target_state(path):
    """(device, inode, mtime [ns], size) of the target now, or None if it does not exist.

    Taken before the work starts and compared just before the result is put in place, so
    that a file another program created or changed meanwhile is never replaced.
    """
    st = _stat(Path(path), "output")
    return None if st is None else (st.st_dev, st.st_ino, st.st_mtime_ns, st.st_size)


def check_target(path, overwrite: bool, *, what: str = "a file path ending in .nc",
                 inputs=()) -> Path:
    """Refuse a target before any work starts.

    Refused: a folder; anything but a regular file or a new path (a FIFO, a device such as
    /dev/null, a socket), even with ``overwrite``; one of ``inputs`` (the same file, also
    through a symlink or a hard link), even with ``overwrite``; an existing file without
    ``overwrite``; a missing or read-only folder; a name over the file system's limit.
    """
    path = Path(path)
    parent = _folder(path)
    name_max = _name_max(parent) if parent.is_dir() else 255
    if len(os.fsencode(path.name)) > name_max:
        raise OutputError(
            f"output file name {path.name[:40]!r}... is {len(os.fsencode(path.name))} bytes long, "
            f"over the file system's limit of {name_max}: choose a shorter name"
        )
    st = _stat(path, "output")
    if st is None and os.path.islink(path):  # the result would replace the link itself
        raise OutputError(f"output {str(path)!r} is a symbolic link to a missing file "
                          f"({os.readlink(path)!r}): remove the link, or give its target or "
                          f"another path with -o")
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"output {str(path)!r} is a folder: give {what}")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"output {str(path)!r} is {_kind(st.st_mode)}: only a regular file "
                              f"or a new path is ever replaced; give {what}")
        for inp in inputs:
            try:
                ist = os.stat(inp)
            except OSError:
                continue
            if (ist.st_dev, ist.st_ino) == (st.st_dev, st.st_ino):
                raise OutputError(f"output {str(path)!r} is the input file {str(inp)!r}: it is "
                                  f"never replaced, even with --overwrite; choose another -o")
        if not overwrite:
            raise OutputError(f"output {str(path)!r} exists: pass --overwrite to replace it")
    if not parent.is_dir():
        raise OutputError(f"output folder {str(parent)!r} does not exist: create it first")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"output folder {str(parent)!r} is not writable: choose another "
                          f"folder with -o, or change its permissions")
    return path


def check_output_path(path, overwrite: bool, inputs=()) -> Path:
    """Refuse a NetCDF output path before any work starts (stdout included)."""
    if str(path) == "-":
        raise OutputError(
            "-o - is not supported: NetCDF is binary; give a file path and use "
            "--format json|csv for output on stdout"
        )
    if Path(path).suffix.lower() != ".nc":
        # a folder, a device or the input itself is the more useful thing to say first
        check_target(path, True, inputs=inputs)
        raise OutputError(
            f"output {str(path)!r} does not end in .nc: the result is a NetCDF file; give -o "
            f"{Path(path).with_suffix('.nc').name} (a figure comes from `roughcontact plot "
            f"RESULT.nc -o FIGURE.png`)"
        )
    return check_target(path, overwrite, inputs=inputs)


def temp_prefix(path) -> str:
    """Prefix of the temporary file beside ``path``: ``.<name>.``, shortened to fit the
    file system's name limit with the random part and ``.part``."""
    path = Path(path)
    name_max = _name_max(_folder(path))
    prefix = f".{path.name}."
    room = name_max - len(".part") - 12  # mkstemp adds 8 random characters
    if len(os.fsencode(prefix)) > room:
        cut = os.fsencode(path.name)[: max(room - 2, 1)].decode("utf-8", errors="ignore")
        prefix = f".{cut}."
    return prefix


_NO_SPACE = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
_UNSET = object()


def _exists_message(path) -> str:
    return (f"output {str(path)!r} was created or changed by another program while this run "
            f"worked: it was not replaced; check it, then run again (with --overwrite to "
            f"replace it)")


def atomic_write(path, write, *, overwrite: bool = False, expect=_UNSET) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then put it in place.

    Nothing is left behind on any failure (disk full, Ctrl-C); an existing file is replaced
    only with ``overwrite``. ``expect`` is :func:`target_state` taken before the work
    started: a target that differs from it now (created, replaced or changed by another
    program) is never replaced. A new target is linked into place, which fails if the
    name appeared meanwhile. The result gets the permissions of an ordinary new file.
    """
    path = Path(path)
    parent = _folder(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), suffix=".part", dir=parent)
    except OSError as exc:
        raise OutputError(f"cannot write in {str(parent)!r}: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a result is an ordinary file
        now = target_state(path)
        if expect is not _UNSET and now != expect:
            raise OutputError(_exists_message(path))
        if now is None:
            _link_new(tmp, path)
        elif not overwrite:
            raise OutputError(f"output {str(path)!r} exists: pass --overwrite to replace it")
        else:
            os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OutputError):
            raise
        if exc.errno in _NO_SPACE:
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


def _link_new(tmp: str, path: Path) -> None:
    """Put ``tmp`` at the new name ``path``; an error if the name exists meanwhile."""
    try:
        os.link(tmp, path)  # atomic and exclusive: fails if path exists
    except FileExistsError:
        raise OutputError(_exists_message(path)) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV):
            raise
        # A file system without hard links (FAT, some network shares): exclusive create
        # of the name, then rename over that placeholder.
        try:
            os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        except FileExistsError:
            raise OutputError(_exists_message(path)) from None
        os.replace(tmp, path)
        return
    os.unlink(tmp)


def import_writer() -> None:
    """Import what building and writing a result needs (xarray, pandas, h5netcdf): ~0.45 s
    of CPU that :func:`roughcli.runs.pipeline.run` spends in a thread while worker
    processes solve, instead of after them (dask is not needed:
    :func:`roughcli.results.lazy_dask.no_dask_import`). Importing twice is harmless, so a
    failure here is left to the import that needs the module (same error, same place).
    """
    try:
        import h5netcdf  # noqa: F401
        import xarray  # noqa: F401
        from xarray.backends import H5NetCDFStore  # noqa: F401
    except Exception:  # noqa: BLE001 -- re-raised where the module is used
        return


def _encoding(ds, compress: bool):
    if not compress:
        return None
    enc = {}
    for name, var in ds.data_vars.items():
        if var.dtype.kind in "fiu":
            enc[name] = {"compression": "gzip", "compression_opts": 4}
    return enc


def _dump(ds, target, encoding) -> None:
    """``ds`` into a new NetCDF4/HDF5 file through xarray's h5netcdf store.

    ``Dataset.to_netcdf`` asks dask for its scheduler on every write when dask is
    installed (``xarray.backends.locks._get_scheduler``), which imports dask and
    distributed: about 1 s per ``roughcontact solve`` (measured with ``python -X
    importtime``). Our datasets hold numpy arrays only, so the store is opened without a
    dask write lock and filled with ``Dataset.dump_to_store``, the step ``to_netcdf``
    runs after that look-up; the file is the same.
    """
    from xarray.backends import H5NetCDFStore

    from roughcli.results.lazy_dask import no_dask_import

    store = H5NetCDFStore.open(target, mode="w", lock=False)
    try:
        with no_dask_import():  # its encoders ask whether each variable is a dask array
            ds.dump_to_store(store, encoding=encoding or {})
    finally:
        store.close()


# Results up to this size are encoded in memory and written with plain file writes, so a
# full disk is an ordinary OSError; HDF5 itself, hitting a full disk while it writes,
# leaves its library in a state that crashes the interpreter at exit (segmentation fault).
BUFFERED_WRITE_LIMIT = 256 * 2**20  # bytes of data variables


def _check_room(folder: Path, nbytes: int, path: Path) -> None:
    """Refuse a direct (unbuffered) write that cannot fit: free space and RLIMIT_FSIZE."""
    need = int(nbytes * 1.1) + 2**20
    try:
        vfs = os.statvfs(folder)
        free = vfs.f_bavail * vfs.f_frsize
    except OSError:
        free = None
    limit = None
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        limit = None if soft == resource.RLIM_INFINITY else soft
    except (ImportError, OSError, ValueError):
        pass
    room = min(v for v in (free, limit, 2**63) if v is not None)
    if need > room:
        raise OutputError(
            f"no space left on the device to write {str(path)!r} (about {need / 2**20:.0f} MiB "
            f"needed, {room / 2**20:.0f} MiB available): free space or choose another folder "
            f"with -o"
        )


def write_netcdf(ds, path, *, overwrite: bool = False, compress: bool = False,
                 expect=_UNSET) -> Path:
    """Write ``ds`` to ``path`` atomically (temporary file + rename).

    ``expect``: :func:`target_state` of ``path`` when the work started (see
    :func:`atomic_write`). A dataset of at most :data:`BUFFERED_WRITE_LIMIT` bytes is
    encoded in memory first; a larger one is written directly after checking that the
    folder has room for it. Dask-backed variables are computed first (in memory).
    """
    path = check_output_path(path, overwrite)
    if any(v.chunks is not None for v in ds.variables.values()):
        # dask-backed data (a library user's dataset): computed here, since the store is
        # filled without xarray's dask writer (_dump), which would leave those variables
        # as fill values in the file
        ds = ds.compute()
    encoding = _encoding(ds, compress)

    def write(tmp):
        if ds.nbytes <= BUFFERED_WRITE_LIMIT:
            buf = io.BytesIO()
            _dump(ds, buf, encoding)
            with open(tmp, "wb") as fh:
                fh.write(buf.getbuffer())
                fh.flush()
                os.fsync(fh.fileno())
        else:
            _check_room(_folder(path), ds.nbytes, path)
            _dump(ds, tmp, encoding)

    return atomic_write(path, write, overwrite=overwrite, expect=expect)
