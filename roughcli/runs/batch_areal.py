"""Areal batches: one whole-map solve (or areal sweep) per file, in one dataset on ``file``.

:func:`run_areal_batch` is ``roughcontact batch --areal``. Each file is solved exactly as
``solve --areal`` (:func:`roughcli.runs.areal.run_areal`) or, with ``mean_pressures`` /
``approaches``, swept exactly as ``sweep --areal`` (:func:`roughcli.runs.areal_sweep.run_areal_sweep`),
so a file's numbers in the batch are those of its single run (only ``solve_time``
differs). The maps may differ in shape, so the batch keeps the per-file scalars
(:data:`~roughcli.results.areal.AREAL_SCALARS`, plus ``ny`` and ``nx``) on ``file``, or
the sweep's curves on ``(file, step)`` and its fit (``kappa``, ``rms_slope``...) on
``file``; no fields (solve a file alone for its pressure map).

Run attributes equal for every readable file stay global; those that differ become
variables on ``file``, listed in ``per_file_attributes`` (``input_sha256`` always is one).
A file that cannot be read or solved is recorded (``file_status = "error"``, its message
in ``file_error``, NaN / -1 / "" in its numbers) and the batch goes on.

Execution and resume are those of the section batch (:mod:`roughcli.runs.batch`): the
local process pool, a Dask LocalCluster (``executor="dask-local"``) or an existing
cluster (an address or a ``distributed.Client``), one task per file; ``resume_from`` skips
files already in a previous areal batch with the same name and SHA-256 (made with the
same options and steps: the config, steps included, is the ``batch_config`` attribute).
Nothing here prints: progress goes through ``on_file_done(done, total, record)``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughcli._version import __version__
from roughcli.config import RunConfig
from roughcli.errors import ConfigError, InputFileError, ParameterError, RoughContactError
from roughcli.io.hashing import regular_file_sha256
from roughcli.runs.batch_dataset import (
    BATCH_VARIABLE_ATTRS,
    FileTally,
    attr_variable,
    batch_history,
    check_same_config,
    config_json,
    load_batch,
    resume_plan,
    split_run_attrs,
)
from roughcli.runs.executors import executor_target, get_executor
from roughcli.runs.inputs import for_workers, worker_path
from roughcli.runs.pipeline import default_workers

__all__ = ["AREAL_BATCH_FIELDS", "ArealFileRecord", "run_areal_batch", "areal_sweep_of", "with_areal_sweep"]

# Global attributes that belong to the batch, not to a file's run.
_BATCH_ATTRS = ("history", "batch_config", "per_file_attributes", "batch_layout", "title",
                "Conventions", "source")
# Per-file bookkeeping variables (units, long_name).
_FILE_VARIABLES = {
    **{k: BATCH_VARIABLE_ATTRS[k] for k in ("input_sha256", "file_error")},  # as for sections
    "file_status": ("1", "ok: the file was read and solved; error: it could not"),
    "ny": ("1", "map size ny (-1: not read)"),
    "nx": ("1", "map size nx (-1: not read)"),
}
_STEP_COORDS = ("step", "target_mean_pressure", "approach")


@dataclass(frozen=True)
class ArealFileRecord:
    """One input file: its results (a dataset without ``file``), or why it failed.

    status: "ok", "error" or "skipped" (already in ``resume_from``; ``data`` is None).
    """

    name: str
    sha256: str
    status: str
    error: str = ""
    data: object = None   # xarray.Dataset: 0-d scalars, or the sweep's (step,) curves
    attrs: dict | None = None


def with_areal_sweep(cfg: RunConfig, control: str, steps) -> RunConfig:
    """``cfg`` carrying an areal sweep (``sweep.mean_pressures`` or ``sweep.approaches``),
    so that the steps reach the workers and enter ``batch_config`` (``--resume`` checks them)."""
    steps = [float(v) for v in steps]
    return cfg.with_values(sweep__mean_pressures=steps if control == "load" else None,
                           sweep__approaches=steps if control != "load" else None,
                           sweep__areal=True)


def areal_sweep_of(cfg: RunConfig):
    """(control, steps) of a config made by :func:`with_areal_sweep`, or None."""
    from roughcli.runs.areal_sweep import check_areal_steps

    pressures, approaches = cfg.get("sweep.mean_pressures"), cfg.get("sweep.approaches")
    if pressures is None and approaches is None:
        return None
    return check_areal_steps(pressures, approaches)


# --- worker side -------------------------------------------------------------------------




def _scalars_dataset(scalars: dict):
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy scalars: xarray need not import dask to see them
        return _build_scalars_dataset(scalars)


def _build_scalars_dataset(scalars: dict):
    import xarray as xr

    from roughcli.results.areal import AREAL_SCALARS, AREAL_VARIABLE_ATTRS

    data = {}
    for name in AREAL_SCALARS:
        v = scalars[name]
        value = (np.int32(v) if name == "status" else np.int64(v) if name == "iterations"
                 else np.array(str(v), dtype=object) if name == "status_message" else float(v))
        units, long_name = AREAL_VARIABLE_ATTRS[name]  # text has no units attribute
        data[name] = ((), value, ({"units": units} if units else {}) | {"long_name": long_name})
    return xr.Dataset(data)


def _areal_task(name: str, cfg: RunConfig, command_line: str,
                threads: int = 1, read_from: str | None = None) -> ArealFileRecord:
    """Task: one file's ``solve --areal`` or ``sweep --areal``; an error record if it fails.

    ``threads``: of its FFT products (the cores left to each of the batch's processes).
    ``read_from``: where the worker reads the file named ``name`` (an absolute path for a
    Dask worker, whose working folder is its own)."""
    from roughcli.runs.areal import prepare_areal, run_areal
    from roughcli.runs.areal_sweep import prepare_areal_sweep, run_areal_sweep

    path = Path(read_from or name)
    base = cfg.with_values(sections__positions=None, sections__every=None, sections__all=False)
    sweep = areal_sweep_of(cfg)
    try:
        if sweep is None:
            prep = prepare_areal(path, base)
            result = run_areal(prep, command_line=command_line, threads=threads)
            ds, attrs = _scalars_dataset(result.scalars), dict(result.attrs)
        else:
            control, steps = sweep
            prep = prepare_areal_sweep(path, base, control, steps)
            kwargs = ({"mean_pressures": steps} if control == "load" else {"approaches": steps})
            ds = run_areal_sweep(path, base, command_line=command_line, prepared=prep,
                                 threads=threads, **kwargs)
            attrs, ds.attrs = dict(ds.attrs), {}
    except (RoughContactError, OSError) as exc:
        detail = str(exc) if isinstance(exc, RoughContactError) else (
            getattr(exc, "strerror", None) or str(exc) or type(exc).__name__)
        return ArealFileRecord(name, regular_file_sha256(path), "error",
                               f"cannot read or solve {name!r}: {detail}")
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy scalars: xarray need not import dask to see them
        ds["ny"] = ((), np.int64(prep.ny))
        ds["nx"] = ((), np.int64(prep.nx))
    sha = str(attrs.pop("input_sha256", ""))
    for key in ("input_file", "mode", *_BATCH_ATTRS):  # the batch sets its own
        attrs.pop(key, None)
    return ArealFileRecord(name, sha, "ok", "", ds, attrs)


# --- the dataset -------------------------------------------------------------------------


def _fill(dtype):
    return np.nan if dtype.kind == "f" else -1 if dtype.kind in "iu" else ""


def _stack(records, cfg: RunConfig, history: str):
    """Records (in order, none skipped) -> one dataset on ``file`` (and ``step``)."""
    import xarray as xr

    datasets = [r.data for r in records if r.data is not None]
    nfile = len(records)
    order = []
    for ds in datasets:
        order.extend(n for n in ds.variables if n not in order)
    data_vars, coords = {}, {}
    for name in order:
        template = next(ds[name] for ds in datasets if name in ds.variables)
        if name in _STEP_COORDS:  # the sweep's steps: the same for every file
            coords[name] = template.variable.copy()
            continue
        dtype = object if template.dtype.kind in "USO" else template.dtype
        arr = np.full((nfile, *template.shape), _fill(template.dtype), dtype=dtype)
        for i, rec in enumerate(records):
            if rec.data is not None and name in rec.data.variables:
                v = rec.data[name].values
                arr[i] = v.item() if v.ndim == 0 else v
        attrs = dict(template.attrs)
        if name in ("status", "iterations", "ny", "nx"):
            attrs["comment"] = "-1 where the file could not be read or solved"
        attrs.update({} if name not in _FILE_VARIABLES else
                     {"units": _FILE_VARIABLES[name][0], "long_name": _FILE_VARIABLES[name][1]})
        data_vars[name] = xr.Variable(("file", *template.dims), arr, attrs)
    for name, pick in (("file_status", lambda r: r.status), ("file_error", lambda r: r.error),
                       ("input_sha256", lambda r: r.sha256)):
        units, long_name = _FILE_VARIABLES[name]
        data_vars[name] = xr.Variable("file", np.array([pick(r) for r in records], dtype=object),
                                      {"units": units, "long_name": long_name})
    common, varying = split_run_attrs([r.attrs for r in records])
    varying = ["input_sha256", *varying]
    for k in varying[1:]:
        data, attrs = attr_variable(k, [None if r.attrs is None else r.attrs.get(k)
                                        for r in records])
        data_vars[k if k not in data_vars else f"attr_{k}"] = xr.Variable("file", data, attrs)
    sweep = "step" in coords
    attrs = dict(common)
    attrs.update({
        "title": ("roughcontact: areal load sweeps of a batch of rough surfaces" if sweep
                  else "roughcontact: areal (3D) contact of a batch of rough surfaces"),
        "Conventions": "CF-1.8",
        "source": f"roughcontact {__version__}",
        "mode": "areal",
        "history": history,
        "batch_config": config_json(cfg),
        "per_file_attributes": " ".join(varying),
        "batch_layout": ("one areal sweep per file: curves on (file, step), fit on file"
                         if sweep else "one areal solve per file: scalars on file")
                        + ", no fields (the maps may differ in shape); NaN / -1 / '' where "
                          "a file failed",
    })
    coords["file"] = xr.Variable("file", np.array([r.name for r in records], dtype=object),
                                 {"units": "1", "long_name": "input file (path as given)"})
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)


def _split(previous) -> list[ArealFileRecord]:
    """An areal batch dataset -> its records (the inverse of :func:`_stack`)."""
    varying = str(previous.attrs.get("per_file_attributes", "")).split()
    common = {k: v for k, v in previous.attrs.items() if k not in _BATCH_ATTRS and k != "mode"}
    bookkeeping = ("file_status", "file_error", "input_sha256")
    records = []
    for i in range(previous.sizes["file"]):
        sub = previous.isel(file=i).drop_vars("file")
        status = str(sub["file_status"].values)
        attr_names = [k if k in sub.variables and k not in bookkeeping else f"attr_{k}"
                      for k in varying if k != "input_sha256"]
        attrs = None
        if status == "ok":
            attrs = dict(common)
            for k, target in zip([k for k in varying if k != "input_sha256"], attr_names,
                                 strict=True):
                v = sub[target].values.item()
                if not (v == "" or (isinstance(v, float) and math.isnan(v))):
                    attrs[k] = v
        data = sub.drop_vars([*attr_names, *bookkeeping])
        data.attrs = {}
        for name in ("status", "iterations", "ny", "nx"):
            if name in data.variables:
                data[name].attrs.pop("comment", None)
        records.append(ArealFileRecord(str(previous["file"].values[i]),
                                       str(sub["input_sha256"].values), status,
                                       str(sub["file_error"].values),
                                       data if status == "ok" else None, attrs))
    return records


def _combine(records, previous, cfg: RunConfig, command_line: str):
    """Previous files first (a new record of the same name replaces its entry), then the rest."""
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy-backed records: xarray need not import dask to see it
        return _combine_records(records, previous, cfg, command_line)


def _combine_records(records, previous, cfg: RunConfig, command_line: str):
    merged = [] if previous is None else _split(previous)
    index = {r.name: i for i, r in enumerate(merged)}
    for rec in records:
        if rec.status == "skipped":
            continue
        if rec.name in index:
            merged[index[rec.name]] = rec
        else:
            index[rec.name] = len(merged)
            merged.append(rec)
    if not merged:
        raise InputFileError("no file to write: every input failed before it was read")
    if all(r.data is None for r in merged):  # nothing to stack: say why instead
        more = f" (and {len(merged) - 1} more files)" if len(merged) > 1 else ""
        raise InputFileError(f"no map could be read or solved, nothing written: "
                             f"{merged[0].error}{more}")
    return _stack(merged, cfg, batch_history(previous, command_line))


# --- the batch ---------------------------------------------------------------------------


def _load_previous(resume_from, cfg: RunConfig):
    if resume_from is None:
        return None
    if isinstance(resume_from, (str, os.PathLike)):
        if not Path(resume_from).exists():
            return None
        previous, where = load_batch(resume_from), repr(str(resume_from))
    else:
        previous, where = resume_from, "the previous results"
    if previous.attrs.get("mode") != "areal":
        raise ConfigError(f"--resume: {where} is a section batch, not an areal one: resume "
                          f"it without --areal, or write to a new -o file")
    was_sweep, is_sweep = "step" in previous.sizes, areal_sweep_of(cfg) is not None
    if was_sweep != is_sweep:  # say so, not every config key the two kinds set differently
        raise ConfigError(
            f"--resume: {where} is an areal {'sweep' if was_sweep else 'solve'} batch and this "
            f"run is an areal {'sweep' if is_sweep else 'solve'}: resume it with the same "
            f"{'--mean-pressures or --approaches' if was_sweep else '--mean-pressure or --g0'} "
            f"as it was made with, or write to a new -o file")
    check_same_config(previous, cfg, where)
    return previous


AREAL_BATCH_FIELDS = ("batch --areal writes each map's results, not its fields (the maps may "
                      "differ in shape): drop --fields (output.fields), or run solve --areal "
                      "--fields on one file at a time")


def run_areal_batch(inputs, cfg: RunConfig, *, executor="local", workers: int = 1,
                    resume_from=None, command_line: str | None = None, on_file_done=None,
                    mean_pressures=None, approaches=None):
    """One areal solve (or sweep) per input file; one dataset on ``file`` (and ``step``).

    Parameters
    ----------
    inputs : sequence of path-like
    cfg : RunConfig
        As for ``solve --areal``; compared sections are not solved in a batch.
    executor : "local", "dask-local", a Dask scheduler address or a distributed.Client
        As for :func:`roughcli.runs.batch.run_batch`.
    workers : int
        Local processes (1: this process) or the workers of ``"dask-local"``.
    resume_from : path-like or xarray.Dataset, optional
        A previous areal batch made with the same options: its files with the same name
        and SHA-256 are not solved again; the result is the union (previous files first).
    command_line : str, optional
        Recorded in ``history``.
    on_file_done : callable(done, total, ArealFileRecord), optional
    mean_pressures, approaches : sequence of float, optional
        Sweep every map over these mean pressures [MPa] or approaches g0 [mm], as
        ``sweep --areal``: curves on ``(file, step)``.

    Raises
    ------
    ConfigError
        ``resume_from`` was made with other options or steps, or is a section batch.
    MissingDependencyError
        A Dask executor without dask and distributed.

    Notes
    -----
    On an interruption the finished files (with ``resume_from``'s) are attached to the
    exception as ``partial_dataset`` (None if none finished), as for the section batch.
    """
    if cfg.output.fields:  # the maps may differ in shape: one dataset holds no fields
        raise ParameterError(AREAL_BATCH_FIELDS)
    if mean_pressures is not None or approaches is not None:
        from roughcli.runs.areal_sweep import check_areal_steps

        cfg = with_areal_sweep(cfg, *check_areal_steps(mean_pressures, approaches))
    workers = int(workers)
    if workers < 1:
        raise ParameterError(f"--workers = {workers} must be at least 1")
    kind, target = executor_target(executor)
    command_line = command_line or "roughcontact batch --areal"
    previous = _load_previous(resume_from, cfg)
    plan = resume_plan(inputs, previous)
    names = [name for name, _ in plan]
    tally = FileTally(len(plan), on_file_done)
    records, finish = tally.records, tally.finish
    todo = []
    for i, (name, sha) in enumerate(plan):
        if sha is not None:
            finish(i, ArealFileRecord(name, sha, "skipped"))
        else:
            todo.append(i)
    backend = None
    if todo:
        backend = (get_executor("local", workers, tasks=len(todo)) if kind == "local"
                   else get_executor("dask", workers, dask=target))
    # a local pool shares this machine's cores among the processes it starts (never more
    # than the files to solve); a Dask worker's tasks run one thread each (the cluster
    # sets how many run at once)
    threads = (max(1, default_workers() // max(1, min(workers, len(todo))))
               if kind == "local" else 1)
    task_cfg = for_workers(cfg, kind)
    pending = {}
    try:
        for i in todo:
            pending[backend.submit(_areal_task, names[i], task_cfg, command_line, threads,
                                   worker_path(names[i], kind))] = i
        while pending:
            for f in backend.wait_first(list(pending)):
                finish(pending.pop(f), f.result())
        # a signal from here on (the pool shutting down, the maps combined) still finds
        # every finished map below: all of them, after the last
        if backend is not None:  # every task is done: nothing to cancel or abort now
            finished_backend, backend = backend, None
            finished_backend.close()
        if previous is not None and not todo:
            ds = previous.copy()
            ds.attrs["history"] = batch_history(previous, command_line)
            return ds
        return _combine(records, previous, cfg, command_line)
    except BaseException as exc:
        if backend is not None:
            backend.cancel(list(pending))
            backend.abort()
        finished = [r for r in records if r is not None and r.status != "skipped"]
        try:
            exc.partial_dataset = (_combine(finished, previous, cfg, command_line)
                                   if finished else None)
        except Exception:  # never hide the interruption itself
            exc.partial_dataset = None
        raise
    finally:
        if backend is not None:
            backend.close()
