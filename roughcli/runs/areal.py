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
from roughcli.errors import InputFormatError, ParameterError, RoughContactError
from roughcli.io import ReadOptions, read_heightmap, reader_for
from roughcli.results.areal import ArealResult, SectionComparison, areal_result
from roughcli.runs.conditioning import filter_map
from roughcli.runs.pipeline import PreparedRun, prepare, run_attrs, solve_sections
from roughcli.surface.sections import SectionChoice, choose_rows

__all__ = ["MEMORY_BASE_MIB", "MEMORY_BYTES_PER_NODE", "PreparedAreal", "memory_estimate",
           "largest_square", "check_memory", "prepare_areal", "run_areal",
           "AREAL_EDGE_THRESHOLD", "areal_edge_warning", "run_areal_batch"]

#: Process baseline of a CLI areal solve (Python, numpy, scipy, xarray, h5py) [MiB].
MEMORY_BASE_MIB = 170.0
#: Bytes per map node of a CLI areal solve (the map's heights and gap, the operator, the
#: solver, the post-check and the result), fitted to the peak RSS of
#: ``python benchmarks/areal_memory.py --sizes 1024 2048 4096`` (CLI column: a fresh
#: ``roughcontact solve --areal --mean-pressure 10`` per map; see README "Areal memory").
MEMORY_BYTES_PER_NODE = {"free": 90.0, "periodic": 90.0}


def memory_estimate(nx: int, ny: int, boundary: str) -> float:
    """Peak memory of an areal solve [MiB]: MEMORY_BASE_MIB + B[boundary] nx ny / 2^20."""
    return MEMORY_BASE_MIB + MEMORY_BYTES_PER_NODE[boundary] * nx * ny / 2**20


def largest_square(budget_mib: float, boundary: str) -> int:
    """Side n of the largest n x n map whose :func:`memory_estimate` fits ``budget_mib``."""
    room = (budget_mib - MEMORY_BASE_MIB) * 2**20 / MEMORY_BYTES_PER_NODE[boundary]
    return int(math.isqrt(int(room))) if room > 0 else 0


def check_memory(name: str, nx: int, ny: int, boundary: str, budget_mib: float) -> float:
    """The estimate [MiB]; raises :class:`ParameterError` when it exceeds ``budget_mib``."""
    need = memory_estimate(nx, ny, boundary)
    if need > budget_mib:
        n = largest_square(budget_mib, boundary)
        raise ParameterError(
            f"{name!r}: an areal solve of the whole {ny} x {nx} map ({boundary} boundary) "
            f"needs about {need:.0f} MiB, over the memory budget of {budget_mib:.0f} MiB: "
            f"crop the map to at most about {n} x {n} points, or raise --memory-budget "
            f"(solver.memory_budget)")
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
    if not (cfg["sections.positions"] is not None or cfg["sections.every"] is not None
            or cfg["sections.all"]):
        return None
    return SectionChoice(positions=cfg["sections.positions"], every=cfg["sections.every"],
                         all=bool(cfg["sections.all"]))


def _check_loading(cfg: RunConfig) -> None:
    if cfg["loading.load"] is not None:
        raise ParameterError("--load (loading.load) is a section load in N/mm: with --areal give "
                             "--mean-pressure MPA (load control) or --g0 MM")
    if cfg["loading.boundary"] == "periodic" and cfg["loading.mean_pressure"] is None:
        raise ParameterError("a periodic areal map has no mean mode, so g0 cannot be prescribed: "
                             "give --mean-pressure (load control) with --boundary periodic")


def _shape_up_front(path: Path, cfg: RunConfig):
    """(ny, nx) without reading the heights, for readers that read rows on demand."""
    try:
        reader = reader_for(path)
    except (RoughContactError, OSError):  # prepare() raises the reader's own message
        return None
    if not reader.partial:
        return None
    options = ReadOptions(pixel_size=cfg["input.pixel_size"], height_unit=cfg["input.height_unit"],
                          dataset=cfg["input.dataset"], length_unit=cfg["input.length_unit"],
                          decimal=cfg["input.decimal"],
                          resample=bool(cfg["input.resample"]))
    return read_heightmap(path, options, rows=[]).full_shape


def prepare_areal(path, cfg: RunConfig) -> PreparedAreal:
    """Read, level and check everything for an areal solve; raises before any solve.

    Raises
    ------
    ParameterError
        ``loading.load`` given; periodic without ``mean_pressure``; over the memory budget.
    InputFormatError
        A single profile, or a row that the missing-data policy would skip.
    """
    path = Path(path)
    _check_loading(cfg)
    boundary = cfg["loading.boundary"]
    budget = float(cfg["solver.memory_budget"])
    shape = _shape_up_front(path, cfg)
    if shape is not None and len(shape) == 2:
        check_memory(path.name, int(shape[1]), int(shape[0]), boundary, budget)
    lambda_c, lambda_s = cfg["input.lambda_c"], cfg["input.lambda_s"]
    ends = cfg["input.filter_ends"]
    if (lambda_c is not None or lambda_s is not None) and ends == "discard":
        raise ParameterError("--filter-ends discard would crop the map differently in x and y: "
                             "the areal mode uses --filter-ends renormalise (the default)")
    # Every row, form-removed and filled; the areal Gaussian (ISO 16610-61) replaces the
    # sections' profile filter, so prepare() runs without a filter.
    every_row = cfg.with_values(sections__positions=None, sections__every=None, sections__all=True,
                                input__lambda_c=None, input__lambda_s=None)
    base = prepare(path, every_row, sections_memory_check=False)  # checked above
    hm = base.heightmap
    if hm.ny < 2:
        raise InputFormatError(f"{path.name!r} is a single profile: the areal mode needs a map "
                               f"of at least 2 rows; drop --areal to solve the profile")
    need = check_memory(path.name, hm.nx, hm.ny, boundary, budget)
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
    radius_y = reduced_radius(cfg["body1.radius_y"], cfg["body2.radius_y"])
    gap = areal_gap(hm.nx, hm.ny, hm.dx, hm.dy, heights, base.radius, radius_y)
    mean_p = cfg["loading.mean_pressure"]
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
    """Global attributes: the section mode's run attributes, then the areal ones."""
    cfg = prep.base.config
    attrs = run_attrs(prep.base, command_line)
    for key in ("contact_set", "g0_rule", "load_N_per_mm", "reference_length_mm",
                "reference_length_source", "solver", "solver_max_iter"):
        attrs.pop(key, None)
    hm = prep.base.heightmap
    attrs.update({
        "title": "roughcontact: areal (3D) elastic contact of a rough surface",
        "mode": "areal",
        "references": "Love (1929) doi:10.1098/rsta.1929.0009; Liu, Wang, Liu (2000) "
                      "doi:10.1016/S0043-1648(00)00427-0; Polonsky & Keer (1999) "
                      "doi:10.1016/S0043-1648(99)00113-1",
        "control": "load" if prep.force is not None else "displacement",
        "g0_mm": prep.g0 if prep.g0 is not None else "solved (load control)",
        "g0_rule": (prep.base.g0_rule if prep.force is None else "solved (load control)"),
        "mean_pressure_MPa": (prep.mean_pressure if prep.mean_pressure is not None
                              else "n/a (displacement control)"),
        "force_N": prep.force if prep.force is not None else "n/a (displacement control)",
        "map_area_mm2": hm.nx * hm.dx * hm.ny * hm.dy,
        "radius_y1_mm": str(cfg["body1.radius_y"]),
        "radius_y2_mm": str(cfg["body2.radius_y"]),
        "reduced_radius_x_mm": str(prep.radius_x),
        "reduced_radius_y_mm": str(prep.radius_y),
        "geometry": "gap = g0 + x^2/(2 Rx) + y^2/(2 Ry) - (z - z_ref), x and y from the map "
                    "centre; the y coordinate is from the first row, as for sections",
        "areal_solver": solver,
        "areal_kernel": "Love's cell kernel; free: zero-padded 2nx x 2ny FFT (DC-FFT); "
                        "periodic: symbol 4 / (E' |q|)",
        "hardness_MPa": (cfg.get("body1.hardness") if cfg.get("body1.hardness") is not None
                         else "none (elastic)"),
        "solver_max_iter": cfg["solver.max_iter"] if cfg["solver.max_iter"] else "default",
        "memory_budget_MiB": float(cfg["solver.memory_budget"]),
        "memory_estimate_MiB": prep.memory_estimate_mib,
        "contact_set": "nodes with p > 0 exactly (exact complementarity)",
        "edge_load_window": 0.1,
        "edge_load_threshold": AREAL_EDGE_THRESHOLD,
    })
    if prep.section_rows.size:
        attrs.update({
            "section_solver": cfg["solver.name"],
            "section_loading": ("load control: each section carries mean pressure x its "
                                "length" if prep.force is not None else
                                "displacement control: the areal gap's rigid approach on "
                                "the row, g0 + yc^2 / (2 Ry)"),
            "section_reference_length_mm": prep.base.reference_length,
            "section_reference_length_source": prep.base.reference_length_source,
        })
    return attrs


def run_areal(prep: PreparedAreal, *, command_line: str | None = None,
              on_step_done=None) -> ArealResult:
    """Solve the whole map (and the compared sections) and build the result (not written).

    Parameters
    ----------
    prep : PreparedAreal
        From :func:`prepare_areal`.
    command_line : str, optional
        Recorded in the ``history`` attribute.
    on_step_done : callable(done, total, item), optional
        Called after the areal solve and after each compared section.
    """
    from roughcli.solvers.areal import solve_areal

    cfg = prep.base.config
    hm = prep.base.heightmap
    op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus, prep.boundary)
    solution = solve_areal(op, prep.gap, g0=prep.g0, force=prep.force,
                           hardness=cfg.get("body1.hardness"),  # None until [body1] hardness exists
                           tol=cfg["solver.tol"], max_iter=cfg["solver.max_iter"])
    total = 1 + int(prep.section_rows.size)
    if on_step_done:
        on_step_done(1, total, solution)

    def section_done(i, n, item):
        if on_step_done:
            on_step_done(1 + i, total, item)

    sections = _solve_sections(prep, cfg["solver.workers"], section_done)
    comparison = SectionComparison.from_sections(sections) if sections else None
    x = (np.arange(hm.nx) - (hm.nx - 1) / 2.0) * hm.dx
    y = np.arange(hm.ny) * hm.dy
    return areal_result(solution, x, y, hm.dx, hm.dy, comparison,
                        areal_attrs(prep, command_line, solution.solver))


# --- batches -----------------------------------------------------------------------------

#: Attributes that describe one file, stored on ``file`` in a batch when they differ.
_BATCH_GLOBAL = ("history",)


def _areal_file(name: str, cfg: RunConfig, command_line: str):
    """Task: one file's areal solve -> (scalars, attrs, (ny, nx)) or an error message."""
    from roughcli.errors import RoughContactError

    try:
        prep = prepare_areal(Path(name), cfg.with_values(sections__positions=None,
                                                         sections__every=None,
                                                         sections__all=False))
        result = run_areal(prep, command_line=command_line)
    except (RoughContactError, OSError) as exc:
        detail = str(exc) if isinstance(exc, RoughContactError) else (
            getattr(exc, "strerror", None) or str(exc) or type(exc).__name__)
        return None, f"cannot read or solve {name!r}: {detail}"
    return (dict(result.scalars), result.attrs, (prep.ny, prep.nx)), ""


def run_areal_batch(inputs, cfg: RunConfig, *, workers: int = 1,
                    command_line: str | None = None, on_file_done=None):
    """One areal solve per input file; one dataset on the dimension ``file``.

    The maps may differ in shape, so the batch keeps the per-file scalars of
    :data:`~roughcli.results.areal.AREAL_SCALARS` (and ``ny``, ``nx``) on ``file`` and
    no fields (solve a file alone for its pressure map). Run attributes equal for every
    readable file stay global; those that differ become string variables on ``file``,
    listed in ``per_file_attributes``. A file that cannot be read or solved is recorded
    (``file_status = "error"``, the message in ``file_error``, NaN scalars) and the batch
    goes on. Compared sections are not solved in a batch.

    Parameters
    ----------
    inputs : sequence of path-like
    cfg : RunConfig
    workers : int
        Processes (spawned) solving files in parallel; 1 runs in this process.
    command_line : str, optional
    on_file_done : callable(done, total, name), optional
    """
    import xarray as xr

    from roughcli.results.areal import AREAL_SCALARS, AREAL_VARIABLE_ATTRS
    from roughcli.runs.executors import make_executor

    names = [str(p) for p in inputs]
    command_line = command_line or "roughcontact batch --areal"
    backend = make_executor("local", max(1, min(int(workers), len(names))))
    results = [None] * len(names)
    try:
        futures = {backend.submit(_areal_file, n, cfg, command_line): i
                   for i, n in enumerate(names)}
        pending = list(futures)
        done = 0
        while pending:
            for f in backend.wait_first(pending):
                pending.remove(f)
                results[futures[f]] = f.result()
                done += 1
                if on_file_done:
                    on_file_done(done, len(names), names[futures[f]])
    finally:
        backend.close()
    ok = [r[0] for r in results if r[0] is not None]
    common, varying = {}, []
    if ok:
        keys = [k for k in ok[0][1] if all(k in o[1] for o in ok)]
        for k in keys:
            values = [str(o[1][k]) for o in ok]
            if k not in _BATCH_GLOBAL and all(v == values[0] for v in values):
                common[k] = ok[0][1][k]
            elif k not in _BATCH_GLOBAL:
                varying.append(k)
    data_vars = {}
    for name in AREAL_SCALARS:
        col = []
        for r, _ in results:
            v = r[0][name] if r is not None else (
                -1 if name in ("status", "iterations") else "" if name == "status_message"
                else math.nan)
            col.append(v)
        dtype = (np.int32 if name == "status" else np.int64 if name == "iterations"
                 else object if name == "status_message" else float)
        units, long_name = AREAL_VARIABLE_ATTRS[name]
        data_vars[name] = ("file", np.array(col, dtype=dtype),
                           {"units": units, "long_name": long_name})
    for dim, idx in (("ny", 0), ("nx", 1)):
        data_vars[dim] = ("file", np.array([r[2][idx] if r is not None else -1
                                            for r, _ in results], dtype=np.int64),
                          {"units": "1", "long_name": f"map size {dim} (-1: not read)"})
    data_vars["file_status"] = ("file", np.array(["ok" if r is not None else "error"
                                                  for r, _ in results], dtype=object),
                                {"units": "1", "long_name": "ok: read and solved; error: not"})
    data_vars["file_error"] = ("file", np.array([e for _, e in results], dtype=object),
                               {"units": "1", "long_name": "why the file failed (empty when ok)"})
    for k in varying:
        data_vars[k] = ("file", np.array([str(r[1].get(k, "")) if r is not None else ""
                                          for r, _ in results], dtype=object),
                        {"units": "1", "long_name": f"run attribute {k} of the file"})
    from datetime import UTC, datetime

    attrs = dict(common)
    attrs.update({
        "title": "roughcontact: areal (3D) contact of a batch of rough surfaces",
        "mode": "areal",
        "history": f"{datetime.now(UTC).strftime('%Y-%m-%dT%H:%M:%SZ')}: {command_line}",
        "per_file_attributes": " ".join(varying),
        "batch_layout": "one areal solve per file: scalars on file, no fields (the maps may "
                        "differ in shape); NaN / -1 / '' where a file failed",
    })
    coords = {"file": ("file", np.array(names, dtype=object),
                       {"units": "1", "long_name": "input file (path as given)"})}
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)
