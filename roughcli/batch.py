"""Batches of height maps: every chosen section of every file in one dataset.

:func:`run_batch` solves the sections chosen by the config on every input file and
returns one :class:`xarray.Dataset` with dimensions ``(file, section)``: the file names
(as given) are the coordinate ``file``, the per-section variables and their
``units``/``long_name`` are those of ``solve`` (:data:`roughcli.results.VARIABLE_ATTRS`),
padded with NaN (``-1`` for the integer variables, ``""`` for text) where a file has fewer
sections than the longest one. Run attributes that are the same for every file stay
global; those that differ (the input's SHA-256, Sq, an automatic g0, ...) become
per-file variables, listed in the global attribute ``per_file_attributes``.

A file that cannot be read is recorded (``file_status = "error"`` and its message in
``file_error``) and the batch goes on. Nothing here prints: progress goes through the
``on_file_done`` callback.

Execution
---------
``executor="local"``           a pool of ``workers`` processes on this machine (fork);
``executor="dask-local"``      a ``distributed.LocalCluster`` of ``workers`` processes;
``executor="tcp://host:8786"`` an existing Dask cluster (its workers must see the files at
                               the same paths and have roughcli installed); a
                               ``distributed.Client`` is accepted too.

Work is split per file, and a file with more than ``section_chunk`` sections is split
further into chunks of sections; the results are gathered in input order, so the
dataset does not depend on the backend or on the number of workers (only the
``solve_time`` of each section does).
"""

from __future__ import annotations

import glob
import json
import math
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ._version import __version__
from .config import RunConfig
from .errors import (
    ConfigError,
    InputFileError,
    InputFormatError,
    MissingDependencyError,
    ParameterError,
    RoughContactError,
)

__all__ = [
    "FileRecord",
    "BATCH_VARIABLE_ATTRS",
    "DASK_MISSING_MESSAGE",
    "DEFAULT_SECTION_CHUNK",
    "expand_inputs",
    "require_dask",
    "run_batch",
    "load_batch",
    "combine_records",
]

DASK_MISSING_MESSAGE = "--dask needs dask and distributed: pip install 'roughcli[dask]'"

# Sections per task: a file with more sections is split into chunks of this many.
DEFAULT_SECTION_CHUNK = 32

# Per-file variables of a batch (units, long_name), next to results.VARIABLE_ATTRS.
BATCH_VARIABLE_ATTRS = {
    "file": ("1", "input file (path as given)"),
    "input_sha256": ("1", "SHA-256 of the input file"),
    "file_status": ("1", "ok: the file was read and its sections solved; error: it could not"),
    "file_error": ("1", "why the file could not be read or solved (empty when ok)"),
    "n_sections": ("1", "number of sections solved on this file"),
}

_INT_FILL = -1
_PADDING_NOTE = ("-1 (integers), NaN (numbers) or '' (text) where a file has fewer sections "
                 "than the dimension")
# Batch-level global attributes (not run attributes of a file).
_BATCH_ATTRS = ("history", "batch_config", "per_file_attributes", "batch_padding",
                "edge_load_window", "edge_load_threshold", "edge_load_flagged_sections",
                "edge_load_warning")  # batch-wide, recomputed on every write
# Config keys that do not change the numbers, left out of the resume check.
_CONFIG_IGNORED = ("solver.workers", "output.compress")


@dataclass(frozen=True)
class FileRecord:
    """One input file of a batch: its sections, or why it could not be read.

    status : "ok", "error" (not readable / not solvable) or "skipped" (already in the
    results file given to ``resume_from``; ``sections`` is then empty).
    """

    name: str
    sha256: str
    status: str
    error: str = ""
    sections: tuple = ()
    x: np.ndarray | None = field(default=None, repr=False)
    attrs: dict | None = field(default=None, repr=False)

    @property
    def n_sections(self) -> int:
        return len(self.sections)

    @property
    def failed_sections(self) -> list:
        return [s for s in self.sections if not s.success]


# --- inputs ------------------------------------------------------------------------------


def _expand_one(arg: str, where: str = "") -> list[Path]:
    if glob.has_magic(arg):
        matches = sorted(p for p in glob.glob(arg, recursive=True) if not os.path.isdir(p))
        if not matches:
            raise InputFileError(
                f"{where}{arg!r} matches no file: check the pattern and the folder"
            )
        return [Path(p) for p in matches]
    return [Path(arg)]


def _read_list_file(arg: str) -> list[Path]:
    list_path = Path(arg[1:])
    if not list_path.is_file():
        raise InputFileError(f"list of inputs {str(list_path)!r} does not exist: check the path "
                             f"after '@'")
    try:
        text = list_path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputFormatError(f"list of inputs {str(list_path)!r} is not a UTF-8 text file") from None
    out = []
    base = list_path.parent
    for lineno, line in enumerate(text.splitlines(), 1):
        entry = line.strip()
        if not entry or entry.startswith("#"):
            continue
        entry = os.path.expanduser(entry)
        if not os.path.isabs(entry) and str(base) not in ("", "."):
            entry = str(base / entry)
        out.extend(_expand_one(entry, f"{list_path.name}, line {lineno}: "))
    return out


def expand_inputs(args) -> list[Path]:
    """Input arguments to a list of files, in order, without duplicates.

    Each argument is a path, a glob (``data/*.h5``, ``**`` recurses) or ``@list.txt``: a
    text file of paths or globs, one per line, ``#`` starting a comment line; relative
    paths in it are relative to the list file's folder. A glob that matches no file is
    an error; a plain path is kept even if it does not exist (the batch records it as
    unreadable).

    Raises
    ------
    InputFileError
        A glob matches nothing, a list file is missing, or nothing is left.
    """
    paths: list[Path] = []
    for arg in args:
        arg = str(arg)
        paths.extend(_read_list_file(arg) if arg.startswith("@") else _expand_one(arg))
    seen = set()
    unique = []
    for p in paths:
        key = os.path.normcase(os.path.abspath(p))
        if key not in seen:
            seen.add(key)
            unique.append(p)
    if not unique:
        raise InputFileError("no input files: give paths, globs or @list.txt")
    return unique


# --- worker side -------------------------------------------------------------------------

_PREP_CACHE: OrderedDict = OrderedDict()
_PREP_LOCK = threading.Lock()


def _config_items(cfg: RunConfig) -> dict:
    return {k: v for k, v in sorted(cfg.values.items()) if k not in _CONFIG_IGNORED}


def _config_json(cfg: RunConfig) -> str:
    return json.dumps({k: list(v) if isinstance(v, tuple) else v
                       for k, v in _config_items(cfg).items()}, sort_keys=True)


def _prepare_cached(path: Path, cfg: RunConfig):
    """prepare() once per (file, config) per worker process: chunks of a long file reuse it."""
    from .pipeline import prepare

    try:
        st = path.stat()
    except OSError:  # let the reader raise its own message (missing file, folder...)
        return prepare(path, cfg)
    key = (str(path), st.st_mtime_ns, st.st_size, _config_json(cfg))
    with _PREP_LOCK:
        if key in _PREP_CACHE:
            _PREP_CACHE.move_to_end(key)
            return _PREP_CACHE[key]
    prep = prepare(path, cfg)
    with _PREP_LOCK:
        _PREP_CACHE[key] = prep
        while len(_PREP_CACHE) > 2:
            _PREP_CACHE.popitem(last=False)
    return prep


def _try_sha(path: Path) -> str:
    from .pipeline import file_sha256

    try:
        return file_sha256(path)
    except OSError:
        return ""


def _error_message(name: str, exc: BaseException) -> str:
    if isinstance(exc, RoughContactError):
        return str(exc)
    detail = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return f"cannot read {name!r}: {detail}"


def _solve_rows(prep, rows):
    from .pipeline import solve_sections

    if not rows:
        return []
    return solve_sections(replace(prep, rows=np.asarray(rows, dtype=np.int64)), workers=1)


def _first_part(name: str, cfg: RunConfig, chunk: int, command_line: str):
    """Task: read and prepare a file, solve its first ``chunk`` sections.

    Returns (record, remaining rows). A file that cannot be read or solved comes back as
    an ``error`` record, not as an exception.
    """
    from .gap import section_x
    from .pipeline import run_attrs

    path = Path(name)
    try:
        prep = _prepare_cached(path, cfg)
        rows = [int(k) for k in prep.rows]
        sections = _solve_rows(prep, rows[:chunk])
        attrs = run_attrs(prep, command_line)
    except (RoughContactError, OSError) as exc:
        return FileRecord(name, _try_sha(path), "error", _error_message(name, exc)), []
    x = section_x(prep.heightmap.nx, prep.heightmap.dx)
    record = FileRecord(name, attrs["input_sha256"], "ok", "", tuple(sections), x, attrs)
    return record, rows[chunk:]


def _more_part(name: str, cfg: RunConfig, rows: list[int]):
    """Task: solve more sections of a file already read by :func:`_first_part`."""
    return _solve_rows(_prepare_cached(Path(name), cfg), rows)


# --- backends ----------------------------------------------------------------------------


class _Inline:
    """workers = 1: run each task in this process, one at a time, when waited for."""

    class Future:
        def __init__(self, fn, args):
            self.fn, self.args, self.done, self.value, self.exc = fn, args, False, None, None

        def run(self):
            try:
                self.value = self.fn(*self.args)
            except Exception as exc:  # re-raised by result(), like a real future
                self.exc = exc
            self.done = True

        def result(self):
            if self.exc is not None:
                raise self.exc
            return self.value

    def submit(self, fn, *args):
        return self.Future(fn, args)

    def wait_first(self, futures):
        for f in futures:
            if not f.done:
                f.run()
                return [f]
        return list(futures)

    def cancel(self, futures):
        pass

    def close(self):
        pass


class _Pool:
    """The local process pool (fork: workers inherit the imported library)."""

    def __init__(self, workers: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.pool = ProcessPoolExecutor(max_workers=workers,
                                        mp_context=multiprocessing.get_context("fork"))

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    def wait_first(self, futures):
        from concurrent.futures import FIRST_COMPLETED, wait

        return list(wait(futures, return_when=FIRST_COMPLETED).done)

    def cancel(self, futures):
        for f in futures:
            f.cancel()

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


def require_dask() -> None:
    """Raise :class:`MissingDependencyError` unless dask and distributed are importable."""
    _import_distributed()


def _import_distributed():
    try:
        import dask  # noqa: F401
        import distributed
    except ImportError:
        raise MissingDependencyError(DASK_MISSING_MESSAGE) from None
    return distributed


class _Dask:
    """A Dask cluster: ``"local"`` (a LocalCluster), an address, or a ``Client``."""

    def __init__(self, target, workers: int):
        import logging

        distributed = _import_distributed()
        self.distributed = distributed
        self.cluster = None
        self.own_client = True
        if isinstance(target, distributed.Client):
            self.client, self.own_client = target, False
        elif target == "local":
            self.cluster = distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR)
            self.client = distributed.Client(self.cluster)
        else:
            try:
                self.client = distributed.Client(str(target), timeout="10s")
            except (OSError, TimeoutError, ValueError):
                raise ParameterError(
                    f"--dask {target!r}: no Dask scheduler answered within 10 s; start one with "
                    f"`dask scheduler` (and `dask worker {target}`), or use --dask local"
                ) from None

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def wait_first(self, futures):
        return list(self.distributed.wait(futures, return_when="FIRST_COMPLETED").done)

    def cancel(self, futures):
        if futures:
            self.client.cancel(list(futures))

    def close(self):
        if self.own_client:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _backend(executor, workers: int):
    if executor == "local" or executor is None:
        return _Inline() if workers == 1 else _Pool(workers)
    return _Dask(executor, workers)


# --- datasets ----------------------------------------------------------------------------


def _attrs_of(name, table):
    units, long_name = table[name]
    return {"units": units, "long_name": long_name}


def _file_dataset(rec: FileRecord):
    """One file as a dataset on (section[, point]) plus 0-d per-file variables."""
    import xarray as xr

    from .results import to_dataset

    ds = to_dataset(list(rec.sections), rec.x, {})
    if "x" in ds.dims:  # x differs between files: a variable on "point", not an index
        ds = ds.drop_indexes("x").rename_dims({"x": "point"})
    per_file = {
        "input_sha256": rec.sha256,
        "file_status": rec.status,
        "file_error": rec.error,
    }
    for k, v in per_file.items():
        ds[k] = xr.Variable((), np.array(v, dtype=object), _attrs_of(k, BATCH_VARIABLE_ATTRS))
    ds["n_sections"] = xr.Variable((), np.int64(rec.n_sections),
                                   _attrs_of("n_sections", BATCH_VARIABLE_ATTRS))
    attrs = dict(rec.attrs) if rec.attrs else None
    if attrs is not None:
        for k in ("history", "input_file", "input_sha256"):
            attrs.pop(k, None)
    return ds, attrs


def _fill(dtype):
    if dtype.kind == "f":
        return np.nan
    if dtype.kind in "iu":
        return _INT_FILL
    return ""


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if isinstance(a, (float, np.floating)) and isinstance(b, (float, np.floating)):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (str, bytes)) != isinstance(b, (str, bytes)):
        return False
    return a == b


_UNIT_SUFFIXES = (("_N_per_mm", "N/mm"), ("_MPa", "MPa"), ("_Pa", "Pa"), ("_mm", "mm"))


def _attr_variable(key, values):
    """A run attribute that differs between files, as a per-file variable."""
    present = [v for v in values if v is not None]
    numeric = all(isinstance(v, (int, float, np.integer, np.floating))
                  and not isinstance(v, bool) for v in present)
    if numeric:
        data = np.array([np.nan if v is None else float(v) for v in values], dtype=float)
        units = next((u for s, u in _UNIT_SUFFIXES if key.endswith(s)), "1")
    else:
        data = np.array(["" if v is None else str(v) for v in values], dtype=object)
        units = "1"
    return data, {"units": units, "long_name": f"run attribute {key!r} (differs between files)"}


def _stack(names, parts, history, config_json):
    """Per-file datasets -> one dataset on (file, section[, point])."""
    import xarray as xr

    datasets = [p[0] for p in parts]
    order, coord_names = [], set()
    for ds in datasets:
        for name in ds.variables:
            if name not in order:
                order.append(name)
        coord_names.update(ds.coords)
    nfile = len(datasets)
    data_vars, coords = {}, {}
    for name in order:
        template = next(ds[name] for ds in datasets if name in ds.variables)
        sizes = [max(ds.sizes.get(d, 0) for ds in datasets) for d in template.dims]
        arr = np.full((nfile, *sizes), _fill(template.dtype), dtype=template.dtype)
        for i, ds in enumerate(datasets):
            if name in ds.variables:
                v = ds[name].values
                if v.ndim == 0:
                    arr[i] = v.item()
                else:
                    arr[(i, *(slice(0, s) for s in v.shape))] = v
        attrs = dict(template.attrs)
        if name in ("status", "row"):
            attrs["comment"] = f"{_INT_FILL} where the file has no such section (padding)"
        if name == "status" and "flag_values" in attrs:
            attrs["flag_values"] = np.concatenate(
                [[np.int32(_INT_FILL)], np.asarray(attrs["flag_values"], dtype=np.int32)])
            attrs["flag_meanings"] = "no_section " + str(attrs["flag_meanings"])
        var = xr.Variable(("file", *template.dims), arr, attrs)
        (coords if name in coord_names else data_vars)[name] = var
    coords["file"] = xr.Variable("file", np.array(names, dtype=object),
                                 _attrs_of("file", BATCH_VARIABLE_ATTRS))

    # Run attributes: the same for every readable file -> global; else per-file variables.
    per_file_attrs = [p[1] for p in parts]
    readable = [a for a in per_file_attrs if a is not None]
    keys = []
    for a in readable:
        keys.extend(k for k in a if k not in keys)
    common, varying = {}, []
    for k in keys:
        first = readable[0].get(k)
        if all(k in a for a in readable) and all(_same(first, a[k]) for a in readable):
            common[k] = first
        else:
            varying.append(k)
    for k in varying:
        data, attrs = _attr_variable(k, [None if a is None else a.get(k) for a in per_file_attrs])
        target = k if k not in data_vars and k not in coords else f"attr_{k}"
        data_vars[target] = xr.Variable("file", data, attrs)
    glob_attrs = {
        "title": "roughcontact: elastic contact of rough-surface sections (plane strain)",
        "Conventions": "CF-1.8",
        "source": f"roughcontact {__version__}",
    }
    glob_attrs.update(common)
    glob_attrs["history"] = history
    glob_attrs["batch_config"] = config_json
    glob_attrs["per_file_attributes"] = " ".join(varying)
    glob_attrs["batch_padding"] = _PADDING_NOTE
    glob_attrs.update(_edge_summary(data_vars.get("edge_load_share")))
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=glob_attrs)


def _edge_summary(share) -> dict:
    """Batch-wide edge-loading attributes (roughcli.edge), from the (file, section) shares."""
    from .edge import DEFAULT_WINDOW, default_threshold, edge_warning

    values = np.asarray(share.values if share is not None else [], dtype=float)
    finite = values[np.isfinite(values)]
    flagged = int(np.sum(finite > default_threshold()))
    worst = float(finite.max()) if finite.size else math.nan
    return {
        "edge_load_window": DEFAULT_WINDOW,
        "edge_load_threshold": default_threshold(),
        "edge_load_flagged_sections": flagged,
        "edge_load_warning": (edge_warning(worst) or "none") if flagged else "none",
    }


def _split_batch(ds):
    """A batch dataset -> (names, [(per-file dataset, attrs or None)]): the inverse of _stack."""
    varying = str(ds.attrs.get("per_file_attributes", "")).split()
    common = {k: v for k, v in ds.attrs.items() if k not in _BATCH_ATTRS}
    names = [str(n) for n in ds["file"].values]
    parts = []
    for i in range(ds.sizes["file"]):
        sub = ds.isel(file=i).drop_vars("file")
        n = int(sub["n_sections"].values)
        sub = sub.isel(section=slice(0, n)) if "section" in sub.dims else sub
        if "point" in sub.dims:
            npts = int(np.isfinite(sub["x"].values).sum())
            sub = sub.isel(point=slice(0, npts))
        attrs = None
        if str(sub["file_status"].values) == "ok":
            attrs = dict(common)
            for k in varying:
                target = k if k in sub.variables else f"attr_{k}"
                v = sub[target].values.item()
                if not (v == "" or (isinstance(v, float) and math.isnan(v))):
                    attrs[k] = v
        sub = sub.drop_vars([k if k in sub.variables else f"attr_{k}" for k in varying])
        sub.attrs = {}
        sub = _restore_template_attrs(sub)
        parts.append((sub, attrs))
    return names, parts


def _restore_template_attrs(sub):
    """Undo the padding notes added by _stack so that re-stacking is idempotent."""
    for name in ("status", "row"):
        if name in sub.variables:
            attrs = dict(sub[name].attrs)
            attrs.pop("comment", None)
            if name == "status" and "flag_values" in attrs:
                attrs["flag_values"] = np.asarray(attrs["flag_values"])[1:].astype(np.int32)
                attrs["flag_meanings"] = str(attrs["flag_meanings"]).split(" ", 1)[1]
            sub[name].attrs = attrs
    return sub


def load_batch(path):
    """Read a batch results file (as written by ``roughcontact batch``) into memory."""
    import xarray as xr

    from .output import NETCDF_ENGINE

    path = Path(path)
    try:
        ds = xr.load_dataset(path, engine=NETCDF_ENGINE)
    except (OSError, ValueError) as exc:
        raise InputFormatError(f"{str(path)!r} is not a readable NetCDF results file: {exc}") from None
    if "file" not in ds.dims or "batch_config" not in ds.attrs:
        raise InputFormatError(
            f"{str(path)!r} is not a batch results file (no 'file' dimension): resume only "
            f"from a file written by `roughcontact batch`"
        )
    return ds


def _check_same_config(previous, cfg: RunConfig, where: str):
    old = json.loads(previous.attrs["batch_config"])
    new = json.loads(_config_json(cfg))
    diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
    if diff:
        shown = ", ".join(f"{k} = {old.get(k)!r} there, {new.get(k)!r} now" for k in diff[:4])
        raise ConfigError(
            f"--resume: {where} was made with other options ({shown}): use the same options, "
            f"or write to a new -o file"
        )


def _history(previous, command_line: str) -> str:
    now = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    line = f"{now}: {command_line}"
    if previous is not None and previous.attrs.get("history"):
        return f"{previous.attrs['history']}\n{line}"
    return line


def combine_records(records, cfg: RunConfig, *, previous=None, command_line: str = ""):
    """Build the batch dataset from finished records (in order) and a previous batch.

    Files of ``previous`` keep their place; a record of the same name replaces the
    previous entry; the other records follow in order. ``skipped`` records are taken from
    ``previous``.
    """
    names, parts = ([], []) if previous is None else _split_batch(previous)
    index = {n: i for i, n in enumerate(names)}
    for rec in records:
        if rec.status == "skipped":
            continue
        part = _file_dataset(rec)
        if rec.name in index:
            parts[index[rec.name]] = part
        else:
            index[rec.name] = len(names)
            names.append(rec.name)
            parts.append(part)
    if not parts:
        raise InputFileError("no file to write: every input failed before it was read")
    return _stack(names, parts, _history(previous, command_line), _config_json(cfg))


# --- the batch ---------------------------------------------------------------------------


def _plan(paths, previous, sha_of):
    """(name, skip?) for each input: skipped when ``previous`` has it with the same SHA-256."""
    done = {}
    if previous is not None:
        for n, sha, st in zip(previous["file"].values, previous["input_sha256"].values,
                              previous["file_status"].values, strict=True):
            if str(st) == "ok":
                done[str(n)] = str(sha)
    plan = []
    for p in paths:
        name = str(p)
        skip = name in done and sha_of(p) == done[name]
        plan.append((name, skip))
    return plan


def run_batch(inputs, cfg: RunConfig, *, executor="local", workers: int | None = None,
              resume_from=None, on_file_done=None, command_line: str | None = None,
              section_chunk: int = DEFAULT_SECTION_CHUNK):
    """Solve the chosen sections of every input file; one dataset on (file, section).

    Parameters
    ----------
    inputs : sequence of path-like
        Height-map files (see :func:`expand_inputs` for globs and ``@list.txt``).
    cfg : RunConfig
        The run's parameters, the same for every file (sections, loading, solver...).
    executor : "local", "dask-local", a Dask scheduler address or a distributed.Client
        ``"local"``: a process pool of ``workers`` on this machine. ``"dask-local"``: a
        ``distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
        processes=True)``. An address (``tcp://host:8786``): an existing cluster.
    workers : int, optional
        Processes for the local pool or the local Dask cluster [default: the machine's
        cores]; ignored for an existing cluster.
    resume_from : path-like or xarray.Dataset, optional
        A previous batch result: files in it with the same name and SHA-256 are not
        solved again, and the returned dataset is the union (previous files first).
    on_file_done : callable(done, total, FileRecord), optional
        Called as each file completes (also for skipped files), in completion order.
    command_line : str, optional
        Recorded in the ``history`` attribute.
    section_chunk : int
        Sections per task: longer files are split into chunks of this many sections.

    Returns
    -------
    xarray.Dataset
        Dimensions ``(file, section)`` (and ``point`` with ``output.fields``).

    Raises
    ------
    MissingDependencyError
        A Dask executor without dask and distributed installed.
    ConfigError
        ``resume_from`` was made with other options.

    Notes
    -----
    On an interruption (KeyboardInterrupt or any exception while waiting), the files
    finished so far are combined with ``resume_from`` and attached to the exception as
    ``partial_dataset`` (None if nothing finished), so that a caller can save them.
    """
    from .pipeline import default_workers, file_sha256

    if section_chunk < 1:
        raise ParameterError(f"`section_chunk` must be at least 1, got {section_chunk!r}")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ParameterError(f"--workers = {workers} must be at least 1")
    if executor == "dask-local":
        dask_target = "local"
    elif executor in ("local", None):
        dask_target = None
    else:
        dask_target = executor
    if dask_target is not None and isinstance(dask_target, str):
        require_dask()  # before any work: the message, not an ImportError half-way
    command_line = command_line if command_line is not None else "roughcontact batch"
    previous = None
    if resume_from is not None:
        if isinstance(resume_from, (str, os.PathLike)):
            previous = load_batch(resume_from) if Path(resume_from).exists() else None
            where = repr(str(resume_from))
        else:
            previous, where = resume_from, "the previous results"
        if previous is not None:
            _check_same_config(previous, cfg, where)

    def sha_of(p):
        try:
            return file_sha256(p)
        except OSError:
            return ""

    plan = _plan([Path(p) for p in inputs], previous, sha_of)
    total = len(plan)
    records: list[FileRecord | None] = [None] * total
    done_count = 0

    def finish(i, rec):
        nonlocal done_count
        records[i] = rec
        done_count += 1
        if on_file_done:
            on_file_done(done_count, total, rec)

    for i, (name, skip) in enumerate(plan):
        if skip:
            finish(i, FileRecord(name, "", "skipped"))
    todo = [i for i, (_, skip) in enumerate(plan) if not skip]
    if dask_target is None:
        backend = _backend("local", max(1, min(workers, len(todo)))) if todo else None
    else:
        backend = _Dask(dask_target, workers)

    pending = {}  # future -> (file index, "first"|"more", chunk number)
    partial: dict[int, dict] = {}  # file index -> {"record", "chunks": {n: sections}, "left"}
    try:
        for i in todo:
            f = backend.submit(_first_part, plan[i][0], cfg, section_chunk, command_line)
            pending[f] = (i, "first", 0)
        while pending:
            for f in backend.wait_first(list(pending)):
                i, kind, n = pending.pop(f)
                name = plan[i][0]
                if i in partial and partial[i] is None:  # the file already failed
                    continue
                try:
                    value = f.result()
                except (RoughContactError, OSError) as exc:
                    _cancel_file(backend, pending, i)
                    partial[i] = None
                    finish(i, FileRecord(name, sha_of(Path(name)), "error",
                                         _error_message(name, exc)))
                    continue
                if kind == "first":
                    record, rest = value
                    chunks = [rest[k:k + section_chunk] for k in range(0, len(rest), section_chunk)]
                    if not chunks:
                        finish(i, record)
                        continue
                    partial[i] = {"record": record, "chunks": {}, "left": len(chunks)}
                    for c, rows in enumerate(chunks, 1):
                        g = backend.submit(_more_part, name, cfg, rows)
                        pending[g] = (i, "more", c)
                else:
                    state = partial[i]
                    state["chunks"][n] = value
                    state["left"] -= 1
                    if state["left"] == 0:
                        rec = state["record"]
                        sections = list(rec.sections)
                        for c in sorted(state["chunks"]):
                            sections.extend(state["chunks"][c])
                        finish(i, replace(rec, sections=tuple(sections)))
    except BaseException as exc:
        if backend is not None:
            backend.cancel(list(pending))
        finished = [r for r in records if r is not None]
        try:
            exc.partial_dataset = (combine_records(finished, cfg, previous=previous,
                                                   command_line=command_line)
                                   if any(r.status != "skipped" for r in finished) else None)
        except Exception:  # never hide the interruption itself
            exc.partial_dataset = None
        raise
    finally:
        if backend is not None:
            backend.close()
    if previous is None and not any(r.status != "skipped" for r in records):
        raise InputFileError("no input files")
    if previous is not None and all(r.status == "skipped" for r in records):
        ds = previous.copy()
        ds.attrs["history"] = _history(previous, command_line)
        return ds
    return combine_records(records, cfg, previous=previous, command_line=command_line)


def _cancel_file(backend, pending, i):
    others = [f for f, (j, _, _) in pending.items() if j == i]
    backend.cancel(others)
    for f in others:
        pending.pop(f)
