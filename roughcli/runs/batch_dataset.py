"""The batch dataset: per-file records stacked on (file, section), and back.

``units``/``long_name`` of the per-section variables are those of ``solve``
(:data:`roughcli.results.sections.VARIABLE_ATTRS`), padded with NaN (``-1`` for the
integer variables, ``""`` for text) where a file has fewer sections than the longest one.
Run attributes that are the same for every file stay global; those that differ (the
input's SHA-256, Sq, an automatic g0, ...) become per-file variables, listed in the
global attribute ``per_file_attributes``. :func:`split_batch` is the inverse of the
stacking, so that ``--resume`` can rebuild the file from its parts.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from roughcli._version import __version__
from roughcli.config import RunConfig
from roughcli.errors import ConfigError, InputFileError, InputFormatError
from roughcli.io.hashing import regular_file_sha256

__all__ = ["FileRecord", "BATCH_VARIABLE_ATTRS", "config_json", "combine_records",
           "load_batch", "check_same_config", "batch_history", "resume_plan", "FileTally",
           "split_run_attrs"]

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


def _config_items(cfg: RunConfig) -> dict:
    return {k: v for k, v in sorted(cfg.values.items()) if k not in _CONFIG_IGNORED}


def config_json(cfg: RunConfig) -> str:
    return json.dumps({k: list(v) if isinstance(v, tuple) else v
                       for k, v in _config_items(cfg).items()}, sort_keys=True)


def _attrs_of(name, table):
    units, long_name = table[name]
    return {"units": units, "long_name": long_name}


def _file_dataset(rec: FileRecord, sweep=None):
    """One file as a dataset on (section[, point]) plus 0-d per-file variables.

    ``sweep`` = (control, steps) of a sweep batch: the sections are sweep dicts and the
    dataset is on (section, step) (:func:`roughcli.results.curves.sweep_dataset`).
    """
    import xarray as xr

    from roughcli.results.curves import sweep_dataset
    from roughcli.results.sections import to_dataset

    if sweep is None:
        ds = to_dataset(list(rec.sections), rec.x, {})
    else:
        secs = list(rec.sections)
        ds = sweep_dataset([s["row"] for s in secs], [s["y"] for s in secs], sweep[1], secs,
                           control=sweep[0], attrs={})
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


def same_value(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if isinstance(a, (float, np.floating)) and isinstance(b, (float, np.floating)):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (str, bytes)) != isinstance(b, (str, bytes)):
        return False
    return a == b


_UNIT_SUFFIXES = (("_N_per_mm", "N/mm"), ("_MPa", "MPa"), ("_Pa", "Pa"), ("_mm", "mm"))


def attr_variable(key, values):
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
        if template.dims == ("step",):  # a sweep's steps: the same for every file
            coords[name] = template.variable.copy()
            continue
        sizes = [max(ds.sizes.get(d, 0) for ds in datasets) for d in template.dims]
        # Text as object: a fixed-width '<U5' read back from a file would cut longer
        # strings of the new files ('error' -> 'er' under a resumed '<U2').
        dtype = object if template.dtype.kind in "USO" else template.dtype
        arr = np.full((nfile, *sizes), _fill(template.dtype), dtype=dtype)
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
    common, varying = split_run_attrs(per_file_attrs)
    for k in varying:
        data, attrs = attr_variable(k, [None if a is None else a.get(k) for a in per_file_attrs])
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
    """Batch-wide edge-loading attributes (roughcli.contact.edge), from the (file, section) shares."""
    from roughcli.contact.edge import DEFAULT_WINDOW, default_threshold, edge_warning

    values = np.asarray(share.values if share is not None else [], dtype=float)
    finite = values[np.isfinite(values)]
    flagged = int(np.sum(finite > default_threshold()))
    worst = float(finite.max()) if finite.size else math.nan
    over = finite[finite > default_threshold()]
    least = float(over.min()) if over.size else None
    return {
        "edge_load_window": DEFAULT_WINDOW,
        "edge_load_threshold": default_threshold(),
        "edge_load_flagged_sections": flagged,
        "edge_load_warning": (edge_warning(worst, least=least) or "none") if flagged
        else "none",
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

    from roughcli.io.output import NETCDF_ENGINE
    from roughcli.results.lazy_dask import no_dask_import

    path = Path(path)
    try:
        with no_dask_import():  # read into numpy: xarray need not import dask to see it
            ds = xr.load_dataset(path, engine=NETCDF_ENGINE)
    except (OSError, ValueError) as exc:
        raise InputFormatError(f"{str(path)!r} is not a readable NetCDF results file: {exc}") from None
    if "file" not in ds.dims or "batch_config" not in ds.attrs:
        raise InputFormatError(
            f"{str(path)!r} is not a batch results file (no 'file' dimension): resume only "
            f"from a file written by `roughcontact batch`"
        )
    return ds


def check_same_config(previous, cfg: RunConfig, where: str):
    old = json.loads(previous.attrs["batch_config"])
    new = json.loads(config_json(cfg))
    diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
    if diff:
        shown = ", ".join(f"{k} = {old.get(k)!r} there, {new.get(k)!r} now" for k in diff[:4])
        raise ConfigError(
            f"--resume: {where} was made with other options ({shown}): use the same options, "
            f"or write to a new -o file"
        )


def batch_history(previous, command_line: str) -> str:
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
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy-backed records: xarray need not import dask to see it
        return _combine_records(records, cfg, previous, command_line)


def _combine_records(records, cfg: RunConfig, previous, command_line: str):
    from roughcli.runs.sweep import sweep_of

    names, parts = ([], []) if previous is None else _split_batch(previous)
    index = {n: i for i, n in enumerate(names)}
    for rec in records:
        if rec.status == "skipped":
            continue
        part = _file_dataset(rec, sweep_of(cfg))
        if rec.name in index:
            parts[index[rec.name]] = part
        else:
            index[rec.name] = len(names)
            names.append(rec.name)
            parts.append(part)
    if not parts:
        raise InputFileError("no file to write: every input failed before it was read")
    return _stack(names, parts, batch_history(previous, command_line), config_json(cfg))


def resume_plan(paths, previous, sha_of=regular_file_sha256) -> list[tuple[str, str | None]]:
    """(name, SHA-256 or None) per input for ``--resume`` (section and areal batches): the
    SHA-256 ``previous`` recorded when that file finished "ok" there and still has it
    (skip it), else None (solve it). ``previous`` None: solve everything."""
    done = {}
    if previous is not None:
        for n, sha, st in zip(previous["file"].values, previous["input_sha256"].values,
                              previous["file_status"].values, strict=True):
            if str(st) == "ok":
                done[str(n)] = str(sha)
    plan = []
    for p in paths:
        name = str(p)
        plan.append((name, done[name] if name in done and sha_of(Path(name)) == done[name]
                     else None))
    return plan


class FileTally:
    """A batch's per-file records in input order, filled as files finish (in any order),
    with ``on_file_done(done, total, record)`` after each."""

    def __init__(self, total: int, on_file_done=None):
        self.records: list = [None] * total
        self.done = 0
        self._on_file_done = on_file_done

    def finish(self, i: int, record) -> None:
        self.records[i] = record
        self.done += 1
        if self._on_file_done:
            self._on_file_done(self.done, len(self.records), record)


def split_run_attrs(per_file_attrs) -> tuple[dict, list]:
    """The run attributes of a batch's files (None for an unreadable file): those the same
    in every readable file (-> global attributes) and the names of the others, in first-seen
    order (-> per-file variables)."""
    readable = [a for a in per_file_attrs if a is not None]
    keys = []
    for a in readable:
        keys.extend(k for k in a if k not in keys)
    common, varying = {}, []
    for k in keys:
        first = readable[0].get(k)
        if all(k in a for a in readable) and all(same_value(first, a[k]) for a in readable):
            common[k] = first
        else:
            varying.append(k)
    return common, varying
