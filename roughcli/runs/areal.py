"""The areal run: the whole map against the smooth counter-body (SPEC Sec. 9), end to end.

read -> level -> fill missing points (the section mode's own :func:`~roughcli.runs.pipeline.prepare`
on every row, so readers, levelling, the missing-data policy, bodies and the g0 rule are
the same) -> areal gap -> :class:`~roughcli.contact.areal.ArealOperator` ->
:func:`~roughcli.solvers.areal.solve_areal` -> :class:`~roughcli.results.areal.ArealResult`.
With chosen sections, those rows are also solved as plane-strain sections under the same
loading, so that the file says how far each section is from the areal answer.

Loading. Displacement control: ``g0`` [mm] at the map centre (no reference length is
needed in 3D). Load control: ``mean_pressure`` [MPa], the force is pbar x map area; a
compared section carries pbar x its length. A section load ``loading.load`` [N/mm] has
no areal meaning and is refused. A periodic map needs load control (the periodic kernel
has no mean mode).

Geometry. x-z radii are the sections' radii; the y-z radii are ``body1.radius_y`` and
``body2.radius_y`` (default inf: a cylinder along y, the geometry a section models). The
curvatures are centred on the map centre; the ``y`` coordinate of the result is measured
from the first row, as for sections, so ``--sections 0.4`` names the same row in both.
In displacement control a compared section at distance yc from the map centre gets the
areal gap's own rigid approach on that row, g0 + yc^2 / (2 Ry).

Memory. The map is solved whole. :func:`memory_estimate` is
``MEMORY_BASE_MIB + MEMORY_BYTES_PER_NODE[boundary] x nx x ny`` (measured peak RSS of a
CLI solve, see the constants); a map whose estimate exceeds ``solver.memory_budget``
[MiB] is refused before it is read whole, with the largest square map that would fit.
A sweep adds what it holds beyond one solve (``SWEEP_BASE_MIB``, ``SWEEP_BYTES_PER_NODE``).
With flow factors (``sweep --areal --flow-factors``) the flow solve's memory is added
(:func:`roughcli.lubrication.flow.flow_memory_mib`).

Nothing here prints: progress goes through ``on_step_done(i, n, item)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from roughcli.config import RunConfig
from roughcli.contact.areal import ArealOperator, areal_coordinates, areal_gap
from roughcli.contact.gap import reduced_radius
from roughcli.errors import InputFormatError, InvalidPointsError, ParameterError, RoughContactError
from roughcli.io import ReadOptions, read_heightmap, reader_for
from roughcli.results.areal import ArealResult, SectionComparison, areal_result
from roughcli.results.attrs import areal_attrs as results_areal_attrs
from roughcli.runs.pipeline import PreparedRun, prepare, solve_sections
from roughcli.surface.conditioning import filter_map
from roughcli.surface.heightmap import HeightMap
from roughcli.surface.sections import SectionChoice, choose_rows

__all__ = ["MEMORY_BASE_MIB", "MEMORY_BYTES_PER_NODE", "SWEEP_BASE_MIB", "SWEEP_BYTES_PER_NODE",
           "PreparedAreal", "memory_estimate",
           "largest_square", "check_memory", "prepare_areal", "run_areal",
           "AREAL_EDGE_THRESHOLD", "areal_edge_warning"]

#: Process baseline of a CLI areal solve (Python, numpy, scipy, xarray, h5py) [MiB].
MEMORY_BASE_MIB = 170.0
#: Bytes per map node of a CLI areal solve (the map's heights and gap, the operator, the
#: solver, the post-check and the result), fitted to the peak RSS of
#: ``python benchmarks/areal_memory.py --sizes 1024 2048 4096`` (CLI column: a fresh
#: ``roughcontact solve --areal --mean-pressure 10`` per map; see README "Areal memory").
MEMORY_BYTES_PER_NODE = {"free": 90.0, "periodic": 90.0}
#: What an areal sweep (``sweep --areal``, a sweep batch's map) holds beyond one solve:
#: the previous step's solution and the predicted start, the stiffness solve (its PCG
#: vectors, or the dense K_AA of up to STIFFNESS_DENSE_MAX nodes) and the contact-law
#: fits; set to cover the peak RSS of ``python benchmarks/areal_memory.py --sweep 1,10,100``
#: and ``--sweep 1:100:log12`` at 512^2 to 4096^2 and of the paper config's sweeps of
#: 2048^2 and 4096^2 self-affine maps (1004 and 3424 MiB; README "Areal memory").
SWEEP_BASE_MIB = 100.0
SWEEP_BYTES_PER_NODE = 112.0


def memory_estimate(nx: int, ny: int, boundary: str, flow_factors: bool = False,
                    sweep: bool = False) -> float:
    """Peak memory of an areal solve [MiB]: MEMORY_BASE_MIB + B[boundary] nx ny / 2^20;
    for a sweep (``sweep``) SWEEP_BASE_MIB + SWEEP_BYTES_PER_NODE nx ny / 2^20 more; plus,
    with ``flow_factors`` (``sweep --areal --flow-factors``), the flow solve's
    :func:`~roughcli.lubrication.flow.flow_memory_mib` (it runs while the sweep holds the
    areal solve)."""
    need = MEMORY_BASE_MIB + MEMORY_BYTES_PER_NODE[boundary] * nx * ny / 2**20
    if sweep:
        need += SWEEP_BASE_MIB + SWEEP_BYTES_PER_NODE * nx * ny / 2**20
    if flow_factors:
        from roughcli.lubrication.flow import flow_memory_mib

        need += flow_memory_mib(ny, nx)
    return need


def largest_square(budget_mib: float, boundary: str, flow_factors: bool = False,
                   sweep: bool = False) -> int:
    """Side n of the largest n x n map whose :func:`memory_estimate` fits ``budget_mib``."""
    def fits(n):
        return memory_estimate(n, n, boundary, flow_factors, sweep) <= budget_mib

    if not fits(1):
        return 0
    lo, hi = 1, 2
    while fits(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > 1:  # the estimate grows with n: bisect
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo


def check_memory(name: str, nx: int, ny: int, boundary: str, budget_mib: float,
                 flow_factors: bool = False, sweep: bool = False) -> float:
    """The estimate [MiB]; raises :class:`ParameterError` when it exceeds ``budget_mib``."""
    need = memory_estimate(nx, ny, boundary, flow_factors, sweep)
    if need > budget_mib:
        n = largest_square(budget_mib, boundary, flow_factors, sweep)
        what = " with its flow factors" if flow_factors else ""
        fix = (f"crop the map to at most about {n} x {n} points, or raise --memory-budget "
               f"(solver.memory_budget)" if n >= 8 else
               f"no map fits (the solver alone needs about "
               f"{memory_estimate(0, 0, boundary, flow_factors, sweep):.0f} MiB); raise "
               f"--memory-budget (solver.memory_budget) to at least {math.ceil(need)} MiB "
               f"for this one")
        raise ParameterError(
            f"{name!r}: an areal {'sweep' if sweep else 'solve'} of the whole {ny} x {nx} map "
            f"({boundary} boundary)"
            f"{what} needs about {need:.0f} MiB, over the memory budget of {budget_mib:.0f} "
            f"MiB: {fix}")
    return need


#: Areal edge-loading warning: three quarters of the way from a uniform pressure
#: (frame share 1 - (1 - 2w)^2 = 0.36) to a flat punch, whose frame share is taken as the
#: separable product of two 1-D punches, 1 - (1 - s1)^2 = 0.65 (s1 = 0.41, SPEC-free
#: heuristic, as :mod:`roughcli.contact.edge` is for sections): 0.58.
def _areal_threshold() -> float:
    from roughcli.contact.edge import DEFAULT_WINDOW, expected_shares

    uniform, punch = expected_shares(DEFAULT_WINDOW)
    u2, p2 = 1 - (1 - uniform) ** 2, 1 - (1 - punch) ** 2
    return u2 + 0.75 * (p2 - u2)


AREAL_EDGE_THRESHOLD = _areal_threshold()


def areal_edge_warning(share: float) -> str | None:
    """One line when the outer 10 % frame of the map carries more than the threshold."""
    if not math.isfinite(share) or share <= AREAL_EDGE_THRESHOLD:
        return None
    return (f"edge loading: {share:.0%} of the force is on the outer 10 % frame of the map "
            f"(uniform 36 %, flat punch about 65 %), so the result depends on where the map "
            f"was cut; add a curvature (--radius1/--radius2, --radius-y1/--radius-y2), use "
            f"--boundary periodic for a map that tiles, or crop the map")


@dataclass(frozen=True)
class PreparedAreal:
    """Everything checked and read before the areal solve."""

    base: PreparedRun          # the section-mode preparation of every row
    heights: np.ndarray        # (ny, nx) levelled z - z_ref [mm], missing points filled
    gap: np.ndarray            # (ny, nx) initial gap without g0 [mm]
    radius_x: float            # mm, reduced radius in the x-z plane
    radius_y: float            # mm, reduced radius in the y-z plane
    g0: float | None           # mm (displacement control)
    mean_pressure: float | None  # MPa (load control)
    force: float | None        # N = mean_pressure x area (load control)
    boundary: str
    section_rows: np.ndarray   # rows also solved as sections (may be empty)
    memory_estimate_mib: float

    @property
    def nx(self) -> int:
        return self.heights.shape[1]

    @property
    def ny(self) -> int:
        return self.heights.shape[0]


def _section_choice(cfg: RunConfig) -> SectionChoice | None:
    """The sections to compare, or None when neither the flags nor the config chose any."""
    if not (cfg.sections.positions is not None or cfg.sections.every is not None
            or cfg.sections.all):
        return None
    return SectionChoice.from_config(cfg)


def _check_loading(cfg: RunConfig) -> None:
    if cfg.loading.load is not None:
        raise ParameterError("--load (loading.load) is a section load in N/mm: with --areal give "
                             "--mean-pressure MPA (load control) or --g0 MM")
    if cfg.loading.boundary == "periodic" and cfg.loading.mean_pressure is None:
        raise ParameterError("a periodic areal map has no mean mode, so g0 cannot be prescribed: "
                             "give --mean-pressure (load control) with --boundary periodic")
    mean_p, hardness = cfg.loading.mean_pressure, cfg.body1.hardness
    if mean_p is not None and hardness is not None and mean_p >= hardness:
        # as sweep --areal: at the hardness the whole map is plastic, above it no
        # pressure field carries the load
        raise ParameterError(
            f"--mean-pressure (loading.mean_pressure) {mean_p:.10g} MPa must stay below the "
            f"hardness {hardness:.10g} MPa (a fully plastic map carries no more): lower "
            f"--mean-pressure or raise --hardness")


def _shape_up_front(path: Path, cfg: RunConfig):
    """(ny, nx) without reading the heights, for readers that read rows on demand."""
    try:
        reader = reader_for(path)
    except (RoughContactError, OSError):  # prepare() raises the reader's own message
        return None
    if not reader.partial:
        return None
    options = ReadOptions(pixel_size=cfg.input.pixel_size, height_unit=cfg.input.height_unit,
                          dataset=cfg.input.dataset, length_unit=cfg.input.length_unit,
                          decimal=cfg.input.decimal,
                          resample=bool(cfg.input.resample))
    return read_heightmap(path, options, rows=[]).full_shape


def prepare_areal(path, cfg: RunConfig, *, sweep: bool = False) -> PreparedAreal:
    """Read, level and check everything for an areal solve; raises before any solve.

    ``sweep``: the memory budget is checked against a sweep's estimate
    (:func:`memory_estimate`), for :func:`roughcli.runs.areal_sweep.prepare_areal_sweep`.

    Raises
    ------
    ParameterError
        ``loading.load`` given; periodic without ``mean_pressure``; over the memory budget.
    InputFormatError
        A single profile, or a row that the missing-data policy would skip.
    """
    source = path  # a file, or a HeightMap in memory (the library API)
    in_memory = isinstance(path, HeightMap)
    path = (Path(path) if not in_memory else
            Path(path.source) if path.source is not None else Path("<in-memory height map>"))
    _check_loading(cfg)
    boundary = cfg.loading.boundary
    budget = float(cfg.solver.memory_budget)
    flow = bool(cfg.flow.factors)  # the sweep's flow solve runs beside the areal solve
    shape = None if in_memory else _shape_up_front(path, cfg)
    if shape is not None and len(shape) == 2:
        check_memory(path.name, int(shape[1]), int(shape[0]), boundary, budget, flow, sweep)
    lambda_c, lambda_s = cfg.input.lambda_c, cfg.input.lambda_s
    ends = cfg.input.filter_ends
    if (lambda_c is not None or lambda_s is not None) and ends == "discard":
        raise ParameterError("--filter-ends discard would crop the map differently in x and y: "
                             "the areal mode uses --filter-ends renormalise (the default)")
    # Every row, form-removed and filled; the areal Gaussian (ISO 16610-61) replaces the
    # sections' profile filter, so prepare() runs without a filter.
    every_row = cfg.with_values(sections__positions=None, sections__every=None, sections__all=True,
                                input__lambda_c=None, input__lambda_s=None)
    try:
        base = prepare(source, every_row, sections_memory_check=False)  # checked above
    except InvalidPointsError as exc:  # --missing error: no other sections to choose here
        raise InputFormatError(
            f"the areal mode solves the whole map, but {exc.where or 'a row'} has "
            f"{exc.what or 'invalid points'} (--missing error): use --missing interpolate "
            f"to fill the map's invalid points, or crop the map") from None
    hm = base.heightmap
    if hm.ny < 2:
        raise InputFormatError(f"{path.name!r} is a single profile: the areal mode needs a map "
                               f"of at least 2 rows; drop --areal to solve the profile")
    need = check_memory(path.name, hm.nx, hm.ny, boundary, budget, flow, sweep)
    skipped = [k for k, m in base.missing.items() if m.skip]
    if skipped:
        raise InputFormatError(
            f"the areal mode solves the whole map, but {len(skipped)} rows cannot be filled "
            f"({base.missing[skipped[0]].message}): use --missing interpolate with a larger "
            f"--max-gap, or crop the map")
    heights = np.stack([base.missing[k].heights for k in range(hm.ny)])
    if lambda_c is not None or lambda_s is not None:
        heights = filter_map(heights, np.ones(heights.shape, dtype=bool), hm.dx, hm.dy,
                             lambda_c=lambda_c, lambda_s=lambda_s, ends=ends).roughness
        # the compared sections solve the rows of the surface the areal mode solves
        base = replace(base, config=cfg, missing={
            k: replace(m, heights=heights[k]) for k, m in base.missing.items()})
    radius_y = reduced_radius(cfg.body1.radius_y, cfg.body2.radius_y)
    gap = areal_gap(hm.nx, hm.ny, hm.dx, hm.dy, heights, base.radius, radius_y)
    mean_p = cfg.loading.mean_pressure
    force = None if mean_p is None else float(mean_p) * hm.nx * hm.dx * hm.ny * hm.dy
    choice = _section_choice(cfg)
    rows = (np.zeros(0, dtype=np.int64) if choice is None
            else np.asarray(choose_rows(choice, hm.ny, hm.dy), dtype=np.int64))
    # prepare() keeps the missing-data results of every row; the comparison needs only
    # its own rows, so the rest are dropped (the areal heights hold the filled values).
    base = replace(base, rows=rows, missing={int(k): base.missing[int(k)] for k in rows})
    return PreparedAreal(base, heights, gap, base.radius, radius_y,
                         None if mean_p is not None else base.g0,
                         None if mean_p is None else float(mean_p), force, boundary, rows,
                         need)


def _solve_sections(prep: PreparedAreal, workers, on_done):
    """The chosen rows as plane-strain sections under the same loading."""
    rows = [int(k) for k in prep.section_rows]
    if not rows:
        return []
    base = prep.base
    if prep.g0 is None or math.isinf(prep.radius_y):
        return solve_sections(base, workers=workers, on_section_done=on_done)
    # displacement control with a y-curvature: each row has its own rigid approach
    hm = base.heightmap
    _, yc = areal_coordinates(hm.nx, hm.ny, hm.dx, hm.dy)
    out = []
    for i, k in enumerate(rows):
        g0k = prep.g0 + yc[k] ** 2 / (2.0 * prep.radius_y)
        out.extend(solve_sections(replace(base, rows=np.array([k]), g0=g0k), workers=1))
        if on_done:
            on_done(i + 1, len(rows), out[-1])
    return out


def areal_attrs(prep: PreparedAreal, command_line: str | None, solver: str) -> dict:
    """Global attributes (:func:`roughcli.results.attrs.areal_attrs`)."""
    return results_areal_attrs(prep, command_line, solver, edge_threshold=AREAL_EDGE_THRESHOLD)


def fft_threads(cfg, threads: int | None = None) -> int:
    """Threads for the map's FFT products (:meth:`ArealOperator.matvec`): ``threads``,
    else ``--workers`` (``solver.workers``), else every core this process may use. The
    answer is bit-identical whatever the count (the blocks are fixed)."""
    from roughcli.runs.pipeline import default_workers

    if threads is None:
        threads = cfg.solver.workers
    return max(1, int(threads)) if threads is not None else default_workers()


def run_areal(prep: PreparedAreal, *, command_line: str | None = None,
              on_step_done=None, on_iteration=None, threads: int | None = None) -> ArealResult:
    """Solve the whole map (and the compared sections) and build the result (not written).

    Parameters
    ----------
    prep : PreparedAreal
        From :func:`prepare_areal`.
    command_line : str, optional
        Recorded in the ``history`` attribute.
    on_step_done : callable(done, total, item), optional
        Called after the areal solve and after each compared section.
    on_iteration : callable(step, max_iter, residual), optional
        Passed to :func:`~roughcli.solvers.areal.solve_areal` (progress of the areal solve).
    threads : int, optional
        Threads of the FFT products (:func:`fft_threads`; default: ``--workers`` or every
        core).
    """
    import scipy.fft

    from roughcli.solvers.areal import solve_areal

    cfg = prep.base.config
    hm = prep.base.heightmap
    # (not overlapped with the result file's imports in a thread: measured with
    # benchmarks/bench_startup.py, the import thread's hold on the interpreter lock slowed
    # the solve by more than the import took; README "Speed")
    with scipy.fft.set_workers(fft_threads(cfg, threads)):
        op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus,
                           prep.boundary)
        solution = solve_areal(op, prep.gap, g0=prep.g0, force=prep.force,
                               hardness=cfg.body1.hardness,
                               tol=cfg.solver.tol, max_iter=cfg.solver.max_iter,
                               on_iteration=on_iteration)
    total = 1 + int(prep.section_rows.size)
    if on_step_done:
        on_step_done(1, total, solution)

    def section_done(i, n, item):
        if on_step_done:
            on_step_done(1 + i, total, item)

    sections = _solve_sections(prep, cfg.solver.workers, section_done)
    comparison = SectionComparison.from_sections(sections) if sections else None
    x = (np.arange(hm.nx) - (hm.nx - 1) / 2.0) * hm.dx
    y = np.arange(hm.ny) * hm.dy
    result = areal_result(solution, x, y, hm.dx, hm.dy, comparison,
                          areal_attrs(prep, command_line, solution.solver))
    from roughcli.runs.lubrication import with_areal_conductance

    return with_areal_conductance(result, op, solution, prep.base)
