"""The solve pipeline: read -> level -> sections -> gap -> operator -> solve -> results.

Each stage is a plain function in its own module; this one chains them. Nothing here
prints: progress goes through the ``on_section_done`` callback.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from roughcli.config import RunConfig
from roughcli.contact.gap import gap_shape, section_x
from roughcli.contact.kernel import InfluenceOperator
from roughcli.contact.setup import section_setup
from roughcli.errors import InputFormatError, ParameterError, RoughContactError
from roughcli.io import (
    BLOCK_VALUES,
    ImplausibleMetadataWarning,
    ReadOptions,
    iter_blocks,
    iter_row_blocks,
    read_heightmap,
    reader_for,
)
from roughcli.io.hashing import file_sha256
from roughcli.results.attrs import edge_attrs, run_attrs
from roughcli.results.sections import (
    STRESS_FIELDS,
    STRESS_SCALARS,
    SectionResult,
    failed_section,
    section_result,
    to_dataset,
)
from roughcli.runs.background import in_background
from roughcli.runs.executors import fork_is_safe, process_pool
from roughcli.solvers import SKIPPED, make_solver
from roughcli.surface import form as form_module
from roughcli.surface.conditioning import condition_sections, fit_map_form
from roughcli.surface.form import Form, FormSampleWarning, sample_rows
from roughcli.surface.heightmap import HeightMap
from roughcli.surface.sections import SectionChoice, choose_rows

__all__ = ["PreparedRun", "prepare", "solve_sections", "run", "RunResult", "file_sha256",
           "build_solver", "section_inputs", "sections_memory", "check_request",
           "check_pass", "MAX_PASS_POINTS", "run_attrs", "edge_attrs", "forks_workers",
           "section_workers", "FAST_FORK_POINTS", "FAST_SERIAL_POINTS"]

#: Process baseline of a CLI solve: Python, numpy, scipy, xarray, h5py [MiB].
MEMORY_BASE_MIB = 200.0
#: Bytes held per point of a chosen section between reading and writing (heights, valid
#: mask, form evaluation, form-removed and filled copies, results), with a margin; and
#: bytes per point of the one section being solved (the fast solver's O(n) work arrays).
#: Measured with ``benchmarks/bench_declared.py`` (peak RSS of the CLI): 64 sections of
#: 262 144 points 918 MiB, one section 230 MiB, i.e. about 43 B per held point; 64 B
#: keeps a margin of 1.5.
SECTION_BYTES_PER_POINT = 64.0
SOLVE_BYTES_PER_POINT = 200.0
#: ``--fields``: x, height, two gaps, displacement and pressure along the section, held in
#: the results and again in the stacked dataset (6 x 8 B x 2, rounded up).
FIELD_BYTES_PER_POINT = 100.0
#: ``--stress --fields``: four stress components per depth point, float64, in the results
#: and in the stacked dataset (4 x 8 B x 2 = 64 B), with a margin for the transients.
#: Peak RSS of the CLI on the liner's 702-point sections [MiB]: 100 depths: 36 sections
#: 377, 141 770, 351 1670, 702 3200 (64 B per point, depth and section); 300 depths: 36
#: sections 839 (the second reviewer: over an estimate at 64 B), 71 1059; 1000 depths: 36
#: 1690, 71 3192. At 80 B every one of these is below its estimate, by 10 to 39 %.
STRESS_FIELD_BYTES_PER_DEPTH = 80.0
#: Bytes per point of one block of the form pass (float64 heights, masks, the design
#: matrix of one QR chunk is bounded separately).
BLOCK_BYTES_PER_POINT = 24.0
#: The form pass reads every point of the map: refused above this many points (2^32,
#: about 17 minutes at the ~4 M points/s of ``benchmarks/bench_declared.py`` on 2 shared cores).
MAX_PASS_POINTS = 2**32


def section_bytes_per_point(*, fields: bool = False, stress_points: int = 0) -> float:
    """Bytes held per point of a chosen section until the file is written: the section's
    own (:data:`SECTION_BYTES_PER_POINT`), with ``--fields`` the arrays along x
    (:data:`FIELD_BYTES_PER_POINT`) and, with ``--stress`` too, the four stress fields on
    ``stress_points`` depths (:data:`STRESS_FIELD_BYTES_PER_DEPTH` each)."""
    return (SECTION_BYTES_PER_POINT + (FIELD_BYTES_PER_POINT if fields else 0.0)
            + STRESS_FIELD_BYTES_PER_DEPTH * stress_points)


def sections_memory(n_sections: int, nx: int, *, fields: bool = False,
                    stress_points: int = 0) -> float:
    """Peak memory of solving ``n_sections`` sections of ``nx`` points [MiB] (estimate);
    ``stress_points``: depth points of the stress fields kept (``--stress --fields``)."""
    held = section_bytes_per_point(fields=fields, stress_points=stress_points)
    return (MEMORY_BASE_MIB + BLOCK_VALUES * BLOCK_BYTES_PER_POINT / 2**20
            + (n_sections * held + SOLVE_BYTES_PER_POINT) * nx / 2**20)


def check_request(name: str, shape, n_sections: int, budget_mib: float, *,
                  fields: bool = False, stress_points: int = 0) -> float:
    """Refuse, before reading any height, a request that cannot fit; its estimate [MiB].

    Two bounds: the chosen sections are held in memory together
    (:func:`sections_memory` against ``solver.memory_budget``), and the form pass reads
    every point of the map (at most :data:`MAX_PASS_POINTS`).
    """
    ny, nx = (int(n) for n in shape)
    need = sections_memory(n_sections, nx, fields=fields, stress_points=stress_points)
    if need > budget_mib:
        fixed = sections_memory(0, nx)
        held = section_bytes_per_point(fields=fields, stress_points=stress_points)
        fit = int((budget_mib - fixed) * 2**20 // (held * nx)) if budget_mib > fixed else 0
        what = (f"{name!r}: {n_sections} section{'s' if n_sections != 1 else ''} of {nx} "
                f"points"
                + (f" with stress fields on {stress_points} depths" if stress_points else
                   " with fields" if fields else "")
                + f" need{'s' if n_sections == 1 else ''} about {_size(need)} of memory, "
                  f"over the memory budget of "
                  f"{_size(budget_mib)}: ")
        if fit < 1:
            one = sections_memory(1, nx, fields=fields, stress_points=stress_points)
            raise ParameterError(
                what + ("" if n_sections == 1 else f"even one section needs about "
                        f"{_size(one)} (the process and the form pass alone {_size(fixed)}); ")
                + f"raise --memory-budget to at least {math.ceil(one)} (MiB)")
        advice = ("choose at most "
                  f"{fit} sections (--sections, --every)"
                  + (", fewer depth points (--stress-points), no --fields," if stress_points
                     else "")
                  + " or raise --memory-budget (MiB)")
        raise ParameterError(what + advice)
    check_pass(name, shape)
    return need


def check_pass(name: str, shape) -> None:
    """Refuse a map whose whole-map pass (form fit, ``info``) would read over
    :data:`MAX_PASS_POINTS` points: bounded memory, but hours of reading."""
    ny, nx = (int(n) for n in shape)
    if ny * nx > MAX_PASS_POINTS:
        raise ParameterError(
            f"{name!r} declares {ny} x {nx} = {ny * nx:.3g} points: the form fit reads every "
            f"point ({_size(ny * nx * 8 / 2**20)} as float64), over the limit of "
            f"{MAX_PASS_POINTS:.3g} points; crop the map to the region to solve")


def _size(mib: float) -> str:
    for unit, scale in (("TiB", 2**20), ("GiB", 2**10)):
        if mib >= scale:
            return f"{mib / scale:.3g} {unit}"
    return f"{mib:.0f} MiB"


@dataclass(frozen=True)
class PreparedRun:
    """Everything checked and read before the first solve."""

    config: RunConfig
    path: Path
    heightmap: HeightMap  # holds at least the chosen rows
    rows: np.ndarray
    form: Form  # the reference surface removed (roughcli.surface.conditioning)
    contact_modulus: float  # MPa
    radius: float  # mm
    reference_length: float  # mm
    reference_length_source: str
    g0: float | None  # mm
    load: float | None  # N/mm
    g0_rule: str
    missing: dict  # row -> MissingResult (heights: the surface solved; counts, skip)
    spikes: dict  # row -> points removed by --despike
    x_range: tuple  # (start, stop) pixels of the rows solved (filter ends discard)
    full_kernel_range: tuple | None  # where the filter needs no end correction
    sq: float  # mm, Sq the auto g0 is taken from


@dataclass(frozen=True)
class RunResult:
    prepared: PreparedRun
    sections: list[SectionResult]
    dataset: object  # xarray.Dataset

    @property
    def failed(self) -> list[SectionResult]:
        return [s for s in self.sections if not s.success]


def _read_options(cfg: RunConfig) -> ReadOptions:
    return ReadOptions(pixel_size=cfg.input.pixel_size, height_unit=cfg.input.height_unit,
                       dataset=cfg.input.dataset, length_unit=cfg.input.length_unit,
                       resample=bool(cfg.input.resample), channel=cfg.input.channel,
                       decimal=cfg.input.decimal)


def _section_choice(cfg: RunConfig) -> SectionChoice:
    return SectionChoice.from_config(cfg)


def prepare(path, cfg: RunConfig, *, sections_memory_check: bool = True) -> PreparedRun:
    """Read, level, remove the form, filter and check everything; raises before any solve.

    The surface stages are :func:`roughcli.surface.conditioning.condition_sections`; the form
    is fitted over the whole map block by block, the rest touches the chosen rows only.

    ``path`` is a height-map file, or a :class:`HeightMap` already in memory (then the
    ``input.*`` read options of ``cfg`` do not apply). ``sections_memory_check=False``
    leaves the sections' memory estimate to a caller that bounds memory itself (the areal
    mode, which holds every row); the 2^32-point limit of the form pass still applies.
    """
    in_memory = isinstance(path, HeightMap)
    if cfg.body2.surface is not None:  # rough on rough (SPEC 13)
        from roughcli.surface.composite import composite_heightmap

        path = composite_heightmap(path, cfg.body2.surface, _read_options(cfg),
                                   level=cfg.input.level, form=cfg.input.form,
                                   shift=cfg.body2.shift)
        in_memory = True
    if in_memory:
        hm = path
        path = hm.source if hm.source is not None else Path("<in-memory height map>")
    else:
        path = Path(path)
        options = _read_options(cfg)
        # a solve refuses implausible metadata the user did not confirm (exit 2)
        hm = read_heightmap(path, options, rows=[] if _partial(path, options) else None,
                            refuse_implausible=True)
    if hm.nx < 2:
        raise InputFormatError(f"{path.name!r}: a section needs at least 2 points, got {hm.nx}")
    rows = choose_rows(_section_choice(cfg), hm.ny, hm.dy)
    if sections_memory_check:
        fields = bool(cfg.output.fields)
        check_request(path.name, hm.full_shape, rows.size, cfg.solver.memory_budget,
                      fields=fields,
                      stress_points=int(cfg.stress.points) if fields and cfg.stress.enabled
                      else 0)
    else:  # the caller (the areal mode) checked its own, larger, estimate
        check_pass(path.name, hm.full_shape)
    level = cfg.input.level
    # Bounded blocks: tiles in both directions, or whole rows (as few as fit) for
    # --level rows, whose row means need them.
    partial = hm.rows is not None and not in_memory
    sample = sample_rows(hm.full_shape, rows) if partial else None
    if partial and sample is None and np.unique(rows).size == hm.full_shape[0]:
        # every row is solved (--all-sections, the areal mode): one read serves the form
        # pass and the sections, instead of a streamed pass and then the rows
        hm = _read_again(path, options, np.arange(hm.full_shape[0]))
        partial = False
    if hm.rows is None or in_memory or not partial:
        blocks = _row_slices(hm)
    elif sample is not None:  # a map too large to stream whole: whole rows, evenly spread
        part = _read_again(path, options, sample)
        blocks = [(part.row_index, part.heights, part.valid_mask)]
    elif level == "rows":
        blocks = iter_row_blocks(path, options)
    else:
        blocks = iter_blocks(path, options)
    form = fit_map_form(blocks, hm.full_shape, hm.dx, hm.dy, level, cfg.input.form,
                        name=path.name)
    if sample is not None:
        ny, nx = hm.full_shape
        note = (f"{sample.size} of {ny} rows (evenly spaced, with the sections): the map's "
                f"{ny * nx:.3g} points exceed {form_module.FORM_FULL_POINTS:.3g}")
        form = replace(form, fitted_on=note)
        warnings.warn(f"{path.name!r}: the form was fitted on {note}", FormSampleWarning,
                      stacklevel=2)
    if partial:  # partial read: the form came from a chunked pass; read the rows
        hm = _read_again(path, options, rows)
    if hm.rows is None and hm.heights.shape[0] > 1:  # keep only the chosen rows
        hm = HeightMap(hm.heights[rows], dx=hm.dx, dy=hm.dy,
                       valid=None if hm.valid is None else hm.valid[rows], rows=rows,
                       full_shape=hm.full_shape, metadata=hm.metadata, source=hm.source)
    position = {int(k): i for i, k in enumerate(hm.row_index)}
    idx = [position[int(k)] for k in rows]
    # the missing-data policy raises here ("error"), before any solve
    cond = condition_sections(
        form, rows, hm.heights[idx], hm.valid_mask[idx], dx=hm.dx, dy=hm.dy, level=level,
        missing=cfg.input.missing, max_gap=cfg.input.max_gap,
        despike_sigma=cfg.input.despike, lambda_c=cfg.input.lambda_c,
        lambda_s=cfg.input.lambda_s, ends=cfg.input.filter_ends)
    missing = cond.missing
    a, b = cond.x_range
    if (a, b) != (0, hm.nx):  # --filter-ends discard: every section is cut to the kept range
        hm = HeightMap(hm.heights[:, a:b], dx=hm.dx, dy=hm.dy,
                       valid=None if hm.valid is None else hm.valid[:, a:b], rows=hm.rows,
                       full_shape=(hm.full_shape[0], b - a), metadata=hm.metadata,
                       source=hm.source)
    sq = cond.sq if cfg.input.filtered else form.sq
    setup = section_setup(cfg, nx=hm.nx, dx=hm.dx, sq=sq)
    return PreparedRun(cfg, path, hm, rows, form, setup.contact_modulus, setup.radius,
                       setup.reference_length, setup.reference_length_source, setup.g0,
                       setup.load, setup.g0_rule, missing, cond.spikes, cond.x_range,
                       cond.full_kernel_range, float(sq))


def _row_slices(hm: HeightMap, max_values: int = BLOCK_VALUES):
    """(rows, heights, valid) views of whole rows of a map in memory, each of at most
    ``max_values`` points (at least one row): the form pass's ``--level rows`` copy is one
    slice, not the map."""
    step = max(1, max_values // max(hm.nx, 1))
    valid = hm.valid_mask
    for s in range(0, hm.heights.shape[0], step):
        yield hm.row_index[s:s + step], hm.heights[s:s + step], valid[s:s + step]


def _read_again(path, options, rows) -> HeightMap:
    """Rows of a file read in parts, after its first (metadata) read: its heights refuse an
    implausible range; the first read's warnings are not repeated."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ImplausibleMetadataWarning)
        return read_heightmap(path, options, rows=rows, refuse_implausible=True)


def _partial(path, options) -> bool:
    try:
        return reader_for(Path(path), options).partial
    except (RoughContactError, OSError):  # read_heightmap raises the proper message
        return False


# --- solving -----------------------------------------------------------------------------

_WORKER: dict = {}
#: Below this many nodes in all, the fast solver runs in-process unless --workers says so
#: (spawned workers: each imports numpy, scipy and the package again, ~0.5 s of CPU).
FAST_SERIAL_POINTS = 2_000_000
#: ... unless the workers can be forked (:func:`roughcli.runs.executors.fork_is_safe`):
#: a forked worker starts in a few ms with everything imported, so from this many nodes
#: (~0.1 s of fast solves) the sections go to every core. Measured with
#: ``benchmarks/bench_startup.py``: the liner map's 702 x 702 nodes, 1.1 s of solving,
#: take 0.6 s of wall time on 2 forked workers.
FAST_FORK_POINTS = 50_000
#: Sections per task of the fast solver's pool, at most (about 8 tasks per worker below
#: that). A task's round trip costs about half a liner section: with 4 the map command
#: took 1.52 s wall and 2.23 s CPU against 1.44 and 2.04 with 32
#: (``benchmarks/bench_startup.py --only map --repeat 7 --code <this tree with 4>``).
#: Clarabel's sections, ~30 ms each, keep tasks of at most 4 (a smooth progress bar).
FAST_CHUNK = 32


def build_solver(prep: PreparedRun):
    """The solver of the run's grid (K built once), as every section of ``solve`` uses."""
    cfg = prep.config
    op = InfluenceOperator(prep.heightmap.nx, prep.heightmap.dx, prep.contact_modulus,
                           prep.reference_length, cfg.loading.boundary)
    return make_solver(op, cfg.solver.name, tol=cfg.solver.tol,
                       max_iter=cfg.solver.max_iter, load_control=prep.load is not None,
                       hardness=cfg.body1.hardness)


def section_inputs(prep: PreparedRun, k: int):
    """x [mm], levelled height z - z_ref [mm] and gap shape x^2/(2R) - (z - z_ref) [mm] of row k."""
    hm = prep.heightmap
    x = section_x(hm.nx, hm.dx)
    z = prep.missing[k].heights  # already form-removed and filtered
    return x, z, gap_shape(x, z, 0.0, prep.radius)


def _solve_one(prep: PreparedRun, solver, k: int) -> SectionResult:
    y = k * prep.heightmap.dy if prep.heightmap.ny > 1 else 0.0
    fill = prep.missing[k]
    keep = bool(prep.config.output.fields)
    if fill.skip:  # mostly invalid, or a gap too long to bridge: recorded, not solved
        finite = fill.heights[np.isfinite(fill.heights)]
        peak = float(finite.max()) if finite.size else math.nan
        return replace(failed_section(k, y, SKIPPED, fill.message, highest_asperity=peak,
                                      n=prep.heightmap.nx, keep_arrays=keep,
                                      filled_points=fill.n_filled),
                       despiked_points=prep.spikes[k])
    x, levelled, gap = section_inputs(prep, k)
    solution = solver(gap, g0=prep.g0, load=prep.load)
    res = section_result(k, y, x, levelled, gap, solution, filled_points=fill.n_filled,
                         keep_arrays=keep, boundary=prep.config.loading.boundary)
    stress = {"pressure": solution.pressure} if prep.config.stress.enabled and res.success else {}
    return replace(res, despiked_points=prep.spikes[k], stress=stress)


# --- subsurface stress (after the solves: the default depth is the run's) -----------------

def stress_depths(prep: PreparedRun, sections: list[SectionResult]) -> np.ndarray:
    """Depth grid [mm] of the run: ``stress.points`` uniform depths down to ``stress.depth``,
    or by default the graded grid scaled to the contact patches of all solved sections
    (:func:`roughcli.contact.stress.graded_depth_grid`)."""
    from roughcli.contact.stress import depth_grid, graded_depth_grid

    cfg = prep.config
    if cfg.stress.depth is not None:
        return depth_grid(float(cfg.stress.depth), int(cfg.stress.points))
    x = section_x(prep.heightmap.nx, prep.heightmap.dx)
    loaded = [s.stress["pressure"] for s in sections if "pressure" in s.stress]
    return graded_depth_grid(x, loaded, int(cfg.stress.points))


def _stress_one(prep: PreparedRun, pressure, depths) -> dict:
    from roughcli.contact.stress import subsurface_stress

    x = section_x(prep.heightmap.nx, prep.heightmap.dx)
    field = subsurface_stress(x, pressure, depths, poisson=prep.config.body1.poisson,
                              friction=prep.config.stress.friction)
    m = field.maxima()
    out = {name: getattr(m, name) for name in STRESS_SCALARS}
    if prep.config.output.fields:
        out.update({name: getattr(field, name) for name in STRESS_FIELDS}, depth=depths)
    return out


def _worker_stress(item) -> dict:
    pressure, depths = item
    return _stress_one(_WORKER["prep"], pressure, depths)


def _with_stress(prep, sections, mapper) -> list[SectionResult]:
    """Replace each section's pressure by its stress maxima (and fields); NaN if failed."""
    if not prep.config.stress.enabled:
        return sections
    depths = stress_depths(prep, sections)
    todo = [i for i, s in enumerate(sections) if "pressure" in s.stress]
    done = mapper([(sections[i].stress["pressure"], depths) for i in todo])
    out = [replace(s, stress=dict.fromkeys(STRESS_SCALARS, math.nan)) for s in sections]
    for i, stress in zip(todo, done):
        out[i] = replace(sections[i], stress=stress)
    return [replace(s, stress={**s.stress, "grid_depth": float(depths[-1])}) for s in out]


def _worker_init(prep: PreparedRun) -> None:
    # (process_pool set the worker signals: the parent alone handles Ctrl-C)
    if _WORKER.get("prep") is prep:  # forked: the parent's solver (K built) is inherited
        return
    _WORKER.clear()
    _WORKER["prep"] = prep  # no solver here: a raising initializer makes Pool respawn forever


def _worker_solve(k: int) -> SectionResult:
    if "solver" not in _WORKER:
        _WORKER["solver"] = build_solver(_WORKER["prep"])  # K once per worker
    return _solve_one(_WORKER["prep"], _WORKER["solver"], int(k))


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def forks_workers(prep: PreparedRun) -> bool:
    """Whether the section pool of ``prep`` forks its workers (else it spawns them).

    Only for the fast solver (numpy, and scipy's LAPACK through OpenBLAS, which quiesces
    its threads at fork) and when :func:`roughcli.runs.executors.fork_is_safe`. Never
    for Clarabel: a worker forked from a process that had run Clarabel before hung in
    its first solve (a lock of its native thread pool copied locked; seen in
    ``tests/test_solve_cli.py`` after the single-section Clarabel tests).
    """
    return prep.config.solver.name == "fast" and fork_is_safe()


def section_workers(prep: PreparedRun, workers: int | None, *, fork: bool) -> int:
    """Processes for the sections of ``prep``: ``workers``, or by default every core,
    except fast-solver jobs too small to repay starting the workers (below
    :data:`FAST_FORK_POINTS` nodes with forked workers, :data:`FAST_SERIAL_POINTS` with
    spawned ones); never more than there are sections."""
    rows = len(prep.rows)
    if workers is None:
        points = rows * prep.heightmap.nx
        small = (prep.config.solver.name == "fast"
                 and points < (FAST_FORK_POINTS if fork else FAST_SERIAL_POINTS))
        workers = 1 if small else default_workers()
    return max(1, min(int(workers), rows))


def solve_sections(prep: PreparedRun, *, workers: int | None = None,
                   on_section_done=None, meanwhile=None) -> list[SectionResult]:
    """Solve every chosen section, in section order, on ``workers`` processes.

    The numbers do not depend on ``workers``: each section is solved independently by
    the same code on the same K (``tests/test_startup.py`` checks the bits).

    ``meanwhile``: a function of no arguments run in a thread of this process while the
    workers solve (started after they are forked; waited for before returning), e.g. the
    imports the result file needs. Not called when the sections are solved in-process
    (it would only compete with the solve for the interpreter).
    """
    rows = [int(k) for k in prep.rows]
    fork = forks_workers(prep)
    workers = section_workers(prep, workers, fork=fork)
    results: list[SectionResult] = []
    if workers == 1 or len(rows) < 4:
        solver = build_solver(prep)
        for i, k in enumerate(rows):
            results.append(_solve_one(prep, solver, k))
            if on_section_done:
                on_section_done(i + 1, len(rows), results[-1])
        return _with_stress(prep, results, lambda items: [_stress_one(prep, *it) for it in items])
    # Forked workers for the fast solver when no other thread runs here (forks_workers:
    # a forked child can inherit a lock held by another thread and hang), else spawned
    # ones, to which the prepared run (the chosen rows only) is pickled once each. The
    # solver is built here first, so that bad parameters raise in the parent (and a
    # forked worker inherits K).
    _WORKER.update(prep=prep, solver=build_solver(prep))
    most = FAST_CHUNK if prep.config.solver.name == "fast" else 4
    chunk = max(1, min(most, len(rows) // (workers * 8)))
    try:
        with process_pool(workers, _worker_init, (prep,), fork=fork) as pool:
            solved = pool.imap(_worker_solve, rows, chunksize=chunk)  # (forks the workers)
            with in_background(meanwhile, name="roughcontact-meanwhile"):  # after the fork
                for i, res in enumerate(solved):
                    results.append(res)
                    if on_section_done:
                        on_section_done(i + 1, len(rows), res)
            # the stresses in the same workers, in parallel (pressures go out, maxima back)
            return _with_stress(prep, results,
                                lambda items: list(pool.imap(_worker_stress, items,
                                                             chunksize=chunk)))
    finally:
        _WORKER.clear()


def run(path, cfg: RunConfig, *, on_section_done=None, command_line: str | None = None,
        prepared: PreparedRun | None = None) -> RunResult:
    """Read, solve every chosen section, and build the result dataset (not written)."""
    from roughcli.io.output import import_writer

    prep = prepared or prepare(path, cfg)
    # with worker processes, this process imports xarray & co. while they solve
    sections = solve_sections(prep, workers=cfg.solver.workers,
                              on_section_done=on_section_done, meanwhile=import_writer)
    x = section_x(prep.heightmap.nx, prep.heightmap.dx)
    attrs = run_attrs(prep, command_line) | edge_attrs(sections)
    if sections and "grid_depth" in sections[0].stress:
        attrs["stress_grid_depth_mm"] = sections[0].stress["grid_depth"]
    ds = to_dataset(sections, x, attrs)
    return RunResult(prep, sections, ds)
