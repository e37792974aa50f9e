"""Batches of height maps: every chosen section of every file in one dataset.

:func:`run_batch` solves the sections chosen by the config on every input file and
returns one :class:`xarray.Dataset` with dimensions ``(file, section)``: the file names
(as given) are the coordinate ``file``, the per-section variables and their
``units``/``long_name`` are those of ``solve`` (:data:`roughcli.results.sections.VARIABLE_ATTRS`),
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

import os
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from roughcli.config import RunConfig
from roughcli.errors import ConfigError, InputFileError, ParameterError, RoughContactError
from roughcli.io.hashing import regular_file_sha256
from roughcli.runs.batch_dataset import (
    FileRecord,
    FileTally,
    batch_history,
    check_same_config,
    combine_records,
    config_json,
    load_batch,
    resume_plan,
)
from roughcli.runs.executors import executor_target, get_executor, require_dask
from roughcli.runs.inputs import expand_inputs, for_workers, worker_path

__all__ = ["DEFAULT_SECTION_CHUNK", "expand_inputs", "run_batch", "load_batch", "require_dask",
           "combine_records", "FileRecord", "BatchProgress"]

# Sections per task: a file with more sections is split into chunks of this many.
DEFAULT_SECTION_CHUNK = 32


@dataclass(frozen=True)
class BatchProgress:
    """How far a batch is, in sections across files (for a progress bar with an ETA).

    A file's sections are known once it is read, so until every file is read the total
    is an estimate: the sections of the files read so far plus, for each file not yet
    read, their mean (:attr:`sections_total`); :attr:`final` says when it is exact.
    Files skipped by ``resume_from`` are not counted.
    """

    sections_done: int  # sections solved (or failed) so far
    sections_known: int  # sections of the files read so far
    files_read: int  # files read (an unreadable file counts, with no sections)
    files_total: int  # files to read

    @property
    def final(self) -> bool:
        return self.files_read >= self.files_total

    @property
    def sections_total(self) -> int | None:
        """The sections of the whole batch: exact once every file is read, else the
        estimate above; None before the first file is read."""
        if self.files_read == 0:
            return None
        if self.final:
            return self.sections_known
        per_file = self.sections_known / self.files_read
        return self.sections_known + round(per_file * (self.files_total - self.files_read))


# --- worker side -------------------------------------------------------------------------

_PREP_CACHE: OrderedDict = OrderedDict()
_PREP_LOCK = threading.Lock()


def _prepare(path: Path, cfg: RunConfig):
    from roughcli.runs.pipeline import prepare
    from roughcli.runs.sweep import prepare_sweep, sweep_of

    sweep = sweep_of(cfg)
    return prepare(path, cfg) if sweep is None else prepare_sweep(path, cfg, *sweep)


def _prepare_cached(path: Path, cfg: RunConfig):
    """prepare() once per (file, config) per worker process: chunks of a long file reuse it."""
    try:
        st = path.stat()
    except OSError:  # let the reader raise its own message (missing file, folder...)
        return _prepare(path, cfg)
    key = (str(path), st.st_mtime_ns, st.st_size, config_json(cfg))
    with _PREP_LOCK:
        if key in _PREP_CACHE:
            _PREP_CACHE.move_to_end(key)
            return _PREP_CACHE[key]
    prep = _prepare(path, cfg)
    with _PREP_LOCK:
        _PREP_CACHE[key] = prep
        while len(_PREP_CACHE) > 2:
            _PREP_CACHE.popitem(last=False)
    return prep




def _error_message(name: str, exc: BaseException) -> str:
    if isinstance(exc, RoughContactError):
        return str(exc)
    detail = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return f"cannot read {name!r}: {detail}"


def _solve_rows(prep, rows):
    from roughcli.runs.pipeline import solve_sections
    from roughcli.runs.sweep import sweep_of, sweep_rows

    if not rows:
        return []
    sweep = sweep_of(prep.config)
    if sweep is not None:  # a sweep batch: one dict of curves per section
        return sweep_rows(prep, rows, *sweep)
    return solve_sections(replace(prep, rows=np.asarray(rows, dtype=np.int64)), workers=1)


def _first_part(name: str, cfg: RunConfig, chunk: int, command_line: str,
                read_from: str | None = None):
    """Task: read and prepare a file, solve its first ``chunk`` sections.

    Returns (record, remaining rows). A file that cannot be read or solved comes back as
    an ``error`` record, not as an exception. ``read_from``: where the worker reads the
    file named ``name`` (:func:`roughcli.runs.inputs.worker_path`).
    """
    from roughcli.contact.gap import section_x
    from roughcli.runs.pipeline import run_attrs
    from roughcli.runs.sweep import sweep_attrs, sweep_of

    path = Path(read_from or name)
    try:
        prep = _prepare_cached(path, cfg)
        rows = [int(k) for k in prep.rows]
        sections = _solve_rows(prep, rows[:chunk])
        sweep = sweep_of(cfg)
        attrs = (run_attrs(prep, command_line) if sweep is None
                 else sweep_attrs(prep, *sweep, command_line))
    except (RoughContactError, OSError) as exc:
        return FileRecord(name, regular_file_sha256(path), "error", _error_message(name, exc)), []
    x = section_x(prep.heightmap.nx, prep.heightmap.dx)
    record = FileRecord(name, attrs["input_sha256"], "ok", "", tuple(sections), x, attrs)
    return record, rows[chunk:]


def _more_part(name: str, cfg: RunConfig, rows: list[int], read_from: str | None = None):
    """Task: solve more sections of a file already read by :func:`_first_part`."""
    return _solve_rows(_prepare_cached(Path(read_from or name), cfg), rows)


# --- the batch ---------------------------------------------------------------------------


def run_batch(inputs, cfg: RunConfig, *, executor="local", workers: int | None = None,
              resume_from=None, on_file_done=None, command_line: str | None = None,
              section_chunk: int = DEFAULT_SECTION_CHUNK, loads=None, approaches=None,
              on_progress=None):
    """Solve the chosen sections of every input file; one dataset on (file, section).

    With ``loads`` [N/mm] or ``approaches`` [mm], every section of every file is swept
    over those steps instead (:func:`roughcli.runs.sweep.sweep_section`): one dataset on
    (file, section, step) with the variables of ``roughcontact sweep``; the steps are
    part of the batch's config, so ``--resume`` continues only a batch of the same steps.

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
    on_progress : callable(BatchProgress), optional
        Called as each file is read and as each chunk of sections is solved: the sections
        done and the (growing, then exact) total across files, for a bar with an ETA.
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
    from roughcli.runs.pipeline import default_workers

    if section_chunk < 1:
        raise ParameterError(f"`section_chunk` must be at least 1, got {section_chunk!r}")
    if loads is not None or approaches is not None:
        from roughcli.runs.sweep import check_steps, with_sweep

        if cfg.output.fields:
            raise ParameterError("a sweep writes curves, not fields: drop --fields")
        cfg = with_sweep(cfg, *check_steps(loads, approaches))
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ParameterError(f"--workers = {workers} must be at least 1")
    kind, dask_target = executor_target(executor)
    command_line = command_line if command_line is not None else "roughcontact batch"
    previous = None
    if resume_from is not None:
        if isinstance(resume_from, (str, os.PathLike)):
            previous = load_batch(resume_from) if Path(resume_from).exists() else None
            where = repr(str(resume_from))
        else:
            previous, where = resume_from, "the previous results"
        if previous is not None:
            if previous.attrs.get("mode") == "areal":
                raise ConfigError(f"--resume: {where} is an areal batch (batch --areal): "
                                  f"resume it with --areal, or write to a new -o file")
            check_same_config(previous, cfg, where)

    sha_of = regular_file_sha256

    plan = [(name, sha is not None)
            for name, sha in resume_plan([Path(p) for p in inputs], previous, sha_of)]
    tally = FileTally(len(plan), on_file_done)
    records, finish = tally.records, tally.finish

    for i, (name, skip) in enumerate(plan):
        if skip:
            finish(i, FileRecord(name, "", "skipped"))
    todo = [i for i, (_, skip) in enumerate(plan) if not skip]
    counts = {"done": 0, "known": 0, "read": 0}

    def progress(read=0, known=0, done=0):
        counts["read"] += read
        counts["known"] += known
        counts["done"] += done
        if on_progress:
            on_progress(BatchProgress(counts["done"], counts["known"], counts["read"],
                                      len(todo)))

    if kind == "local":
        backend = get_executor("local", workers, tasks=len(todo)) if todo else None
    else:
        backend = get_executor("dask", workers, dask=dask_target)

    task_cfg = for_workers(cfg, kind)
    pending = {}  # future -> (file index, "first"|"more", chunk number)
    partial: dict[int, dict] = {}  # file index -> {"record", "chunks": {n: sections}, "left"}
    try:
        for i in todo:
            f = backend.submit(_first_part, plan[i][0], task_cfg, section_chunk, command_line,
                               worker_path(plan[i][0], kind))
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
                    left = partial.get(i)
                    partial[i] = None
                    if kind == "first":
                        progress(read=1)
                    elif left:  # its unsolved sections will not come: out of the total
                        progress(known=-sum(len(r) for r in left["rows"].values()))
                    finish(i, FileRecord(name, sha_of(Path(name)), "error",
                                         _error_message(name, exc)))
                    continue
                if kind == "first":
                    record, rest = value
                    progress(read=1, known=len(record.sections) + len(rest),
                             done=len(record.sections))
                    chunks = [rest[k:k + section_chunk] for k in range(0, len(rest), section_chunk)]
                    if not chunks:
                        finish(i, record)
                        continue
                    partial[i] = {"record": record, "chunks": {}, "left": len(chunks),
                                  "rows": dict(enumerate(chunks, 1))}
                    for c, rows in enumerate(chunks, 1):
                        g = backend.submit(_more_part, name, task_cfg, rows,
                                           worker_path(name, kind))
                        pending[g] = (i, "more", c)
                else:
                    state = partial[i]
                    state["chunks"][n] = value
                    state["rows"].pop(n, None)
                    state["left"] -= 1
                    progress(done=len(value))
                    if state["left"] == 0:
                        rec = state["record"]
                        sections = list(rec.sections)
                        for c in sorted(state["chunks"]):
                            sections.extend(state["chunks"][c])
                        finish(i, replace(rec, sections=tuple(sections)))
        # a signal from here on (the pool shutting down, the records combined) still
        # finds every finished file below: all of them, after the last
        if backend is not None:  # every task is done: nothing to cancel or abort now
            finished_backend, backend = backend, None
            finished_backend.close()
        if previous is None and not any(r.status != "skipped" for r in records):
            raise InputFileError("no input files")
        if previous is not None and all(r.status == "skipped" for r in records):
            ds = previous.copy()
            ds.attrs["history"] = batch_history(previous, command_line)
            return ds
        return combine_records(records, cfg, previous=previous, command_line=command_line)
    except BaseException as exc:
        if backend is not None:
            backend.cancel(list(pending))
            backend.abort()  # do not wait for the sections still being solved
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


def _cancel_file(backend, pending, i):
    others = [f for f, (j, _, _) in pending.items() if j == i]
    backend.cancel(others)
    for f in others:
        pending.pop(f)
