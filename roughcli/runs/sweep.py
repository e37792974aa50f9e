"""Load sweeps: each chosen section solved for a sequence of loads or approaches (SPEC Sec. 12).

What does not change between steps is built once: the height map is read, levelled and
its sections chosen by :func:`roughcli.runs.pipeline.prepare`, and one solver (the
operator K and its FFT plans) serves every section and step. Within a section, the steps
are solved in the order given, each warm-started from the previous step's pressure
(``initial_pressure``; the fast backend then skips its coarse-to-fine start, clarabel
ignores it). A step whose solve failed is recorded (NaN, status) and the next one starts
cold. Per step the stiffness k = dF/d(delta) is the exact frozen-set value
(:meth:`roughcli.solvers.SectionSolver.stiffness`), checked against finite
differences between neighbouring steps with the same contact set
(``stiffness_fd_check``). Nothing here prints: progress goes through ``on_step_done``.
"""

from __future__ import annotations

import math
import signal

import numpy as np

from roughcli.config import RunConfig
from roughcli.errors import ParameterError, SolverError
from roughcli.results.attrs import sweep_attrs
from roughcli.results.curves import (
    failed_step,
    fd_check,
    fit_kappa,
    rms_slope,
    step_values,
    sweep_dataset,
)
from roughcli.runs.executors import process_pool
from roughcli.runs.lubrication import with_contact_laws
from roughcli.runs.pipeline import (
    FAST_SERIAL_POINTS,
    PreparedRun,
    build_solver,
    default_workers,
    prepare,
    section_inputs,
)
from roughcli.solvers import SKIPPED

__all__ = ["parse_steps", "run_sweep", "prepare_sweep", "sweep_section", "check_steps", "predict_start",
           "frozen_set_step",
           "sweep_attrs", "sweep_rows", "with_sweep", "sweep_of", "SWEEP_KEYS",
           "sweep_workers"]

_WORKER: dict = {}


def parse_steps(text: str, option: str) -> list[float]:
    """``--loads`` / ``--approaches``: ``A,B,C`` or a range ``START:STOP:logN`` / ``linN``.

    ``1:100:log12`` is 12 values log-spaced from 1 to 100, both included; ``lin`` is
    evenly spaced. Raises :class:`~roughcli.errors.ParameterError` naming the problem.
    """
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ParameterError(f"{option} {text!r}: a range is START:STOP:logN or linN")
        start, stop, spec = parts
        kind, count = spec[:3].lower(), spec[3:]
        if kind not in ("log", "lin") or not count.isdigit() or int(count) < 2:
            raise ParameterError(f"{option} {text!r}: the third part is logN or linN, "
                                     f"N >= 2 steps (e.g. 1:100:log12)")
        a, b = _number(start, option), _number(stop, option)
        n = int(count)
        if kind == "log":
            if not (a > 0 and b > 0):
                raise ParameterError(f"{option} {text!r}: a log range needs positive ends")
            return [float(v) for v in np.geomspace(a, b, n)]
        return [float(v) for v in np.linspace(a, b, n)]
    values = [_number(v, option) for v in text.split(",") if v.strip()]
    if not values:
        raise ParameterError(f"{option} {text!r}: give comma-separated numbers")
    return values


def _number(text: str, option: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ParameterError(f"{option}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise ParameterError(f"{option}: {text.strip()!r} is not finite")
    return v


def check_steps(loads=None, approaches=None) -> tuple[str, np.ndarray]:
    """Validate the steps: exactly one of ``loads`` [N/mm] and ``approaches`` [mm].

    Returns the control ("load" or "displacement") and the steps as floats.
    """
    if (loads is None) == (approaches is None):
        raise ParameterError("give exactly one of `loads` (N/mm) and `approaches` (mm)")
    name, values = ("loads", loads) if loads is not None else ("approaches", approaches)
    steps = np.asarray(list(values), dtype=float)
    if steps.ndim != 1 or steps.size == 0:
        raise ParameterError(f"`{name}` must list at least one step")
    if not np.all(np.isfinite(steps)):
        raise ParameterError(f"`{name}` must be finite, got {steps.tolist()}")
    if loads is not None and np.any(steps < 0):
        raise ParameterError(f"`loads` must be non-negative forces in N/mm, got {steps.tolist()}")
    return ("load" if loads is not None else "displacement"), steps


def prepare_sweep(path, cfg: RunConfig, control: str, steps: np.ndarray) -> PreparedRun:
    """:func:`prepare` with the loading mode of the sweep (the first step stands in).

    The reference length and the checks of SPEC Sec. 4 follow from the control as in
    ``solve``: a load sweep may use l = L for long sections, an approach sweep needs
    L < 4 l (the solver is built here, so that refusal comes before any solve).
    """
    if control == "load":
        cfg = cfg.with_values(loading__load=float(steps[0]), loading__g0=None)
    else:
        cfg = cfg.with_values(loading__g0=float(steps[0]), loading__load=None)
    prep = prepare(path, cfg)
    build_solver(prep)  # raises ParameterError on a non-positive-definite K (SPEC Sec. 4)
    hardness = prep.config.body1.hardness
    length = prep.heightmap.nx * prep.heightmap.dx
    if control == "load" and hardness is not None and float(steps.max()) >= hardness * length:
        raise ParameterError(
            f"`loads` up to {float(steps.max()):.6g} N/mm: a load must stay below hardness x "
            f"section length = {hardness:.6g} MPa x {length:.6g} mm = {hardness * length:.6g} "
            f"N/mm (a fully plastic section carries no more); lower the loads or raise "
            f"--hardness")
    return prep


def sweep_section(prep: PreparedRun, solver, k: int, control: str, steps: np.ndarray) -> dict:
    """Solve row ``k`` at every step, warm-starting each from the previous one.

    Returns a dict with ``row``, ``y``, ``steps`` (list of per-step dicts, see
    :func:`roughcli.results.curves.step_values`), ``fd_check`` and the per-section
    ``rms_slope``, ``kappa`` and ``kappa_points``.
    """
    hm = prep.heightmap
    y = k * hm.dy if hm.ny > 1 else 0.0
    fill = prep.missing[k]
    out = {"row": int(k), "y": float(y)}
    if fill.skip:
        capped = prep.config.body1.hardness is not None
        out.update(steps=[failed_step(SKIPPED, fill.message, plastic=capped) for _ in steps],
                   fd_check=np.full(steps.size, math.nan), rms_slope=math.nan,
                   kappa=math.nan, kappa_points=0)
        return out
    x, levelled, gap = section_inputs(prep, k)
    records, sets = [], []
    start = None
    for j, value in enumerate(steps):
        kwargs = {"load": float(value)} if control == "load" else {"g0": float(value)}
        solution = solver(gap, initial_pressure=start, **kwargs)
        start = None  # after a failed step the next starts cold
        if solution.success:
            try:
                stiffness, response = solver.frozen_set_response(solution)
            except (SolverError, np.linalg.LinAlgError):  # K_AA not positive definite (l < L/4, Sec. 4)
                stiffness, response = math.nan, None
            if j + 1 < steps.size:
                start = predict_start(solver, solution, stiffness, response, control,
                                      float(steps[j + 1]))
            sets.append(solution.contact)
        else:
            stiffness = math.nan
            sets.append(None)
        records.append(step_values(x, solution, stiffness))
    same = [a is not None and b is not None and np.array_equal(a, b)
            for a, b in zip(sets[:-1], sets[1:], strict=True)]
    force = [r["force"] for r in records]
    slope = rms_slope(levelled, hm.dx)
    kappa, points = fit_kappa(force, [r["contact_fraction"] for r in records],
                              length=hm.nx * hm.dx, contact_modulus=prep.contact_modulus,
                              slope=slope)
    out.update(steps=records,
               fd_check=fd_check(force, [r["g0"] for r in records],
                                 [r["stiffness"] for r in records], same),
               rms_slope=slope, kappa=kappa, kappa_points=points)
    return out


def frozen_set_step(solution, stiffness: float, response, control: str,
                    next_step: float) -> float | None:
    """The step of the rigid approach to the next load or g0 if the contact set stayed as it
    is (sections and areal maps alike): (next load - force) / stiffness, or g0 - next g0;
    None without a usable frozen-set response or stiffness (then the plain warm start)."""
    if response is None or not (math.isfinite(stiffness) and stiffness > 0):
        return None
    return ((next_step - solution.force) / stiffness if control == "load"
            else solution.g0 - next_step)


def predict_start(solver, solution, stiffness: float, response, control: str,
                  next_step: float) -> np.ndarray:
    """Warm start of the next step: the frozen-set linear prediction from ``solution``.

    While no set changes, p and e are linear in the approach delta: p_A + q d(delta)
    on the elastic contact nodes A (q = K_AA^-1 1, ``response``), e - (1 - K q)
    d(delta) elsewhere, with d(delta) = (F_next - F) / k under load control and
    g0 - g0_next under displacement control. The start carries that prediction: A
    nodes predicted to unload are dropped, those predicted above the hardness start
    plastic, free nodes predicted to penetrate start in contact with the local estimate
    -e / K_00. Only the solver's iteration count depends on it (the fast backend takes
    its sets from it; the answer is the same to the tolerance); without a usable
    prediction it is the solution's pressure (a plain warm start).

    Parameters
    ----------
    solver : SectionSolver
    solution : ContactSolution
        The step just solved (successfully).
    stiffness : float [N/mm/mm]
    response : ndarray, shape (n,) [MPa/mm], or None
        From :meth:`roughcli.solvers.SectionSolver.frozen_set_response`.
    control : {"load", "displacement"}
    next_step : float
        The next load [N/mm] or approach g0 [mm].
    """
    p = solution.pressure
    step = frozen_set_step(solution, stiffness, response, control, next_step)
    if step is None:
        return p
    active = solution.contact & ~solution.plastic
    e = solution.final_gap - (1.0 - solver.operator.matvec(response)) * step
    start = np.where(active, p + response * step, p)
    start[active & (start <= 0)] = 0.0
    if solver.hardness is not None:
        start = np.minimum(start, solver.hardness)
    join = ~solution.contact & (e < 0)
    k00 = float(solver.operator.column[0])  # compliance of one node [mm/MPa]
    start[join] = -e[join] / k00 if k00 > 0 else float(p.max())
    return start


#: Config keys of a sweep run by ``batch`` (not in the TOML schema; set by :func:`with_sweep`).
SWEEP_KEYS = ("sweep.loads", "sweep.approaches")


def with_sweep(cfg: RunConfig, control: str, steps: np.ndarray) -> RunConfig:
    """``cfg`` carrying the steps of a sweep (``sweep.loads`` or ``sweep.approaches``).

    A batch passes its sweep to the workers this way, and the steps enter the batch's
    ``batch_config`` attribute, so ``--resume`` refuses a file made with other steps.
    """
    steps = [float(v) for v in steps]
    return cfg.with_values(sweep__loads=steps if control == "load" else None,
                           sweep__approaches=steps if control != "load" else None)


def sweep_of(cfg: RunConfig):
    """(control, steps) of a config made by :func:`with_sweep`, or None (no sweep)."""
    loads, approaches = cfg.get("sweep.loads"), cfg.get("sweep.approaches")
    if loads is None and approaches is None:
        return None
    return check_steps(loads, approaches)


def sweep_rows(prep: PreparedRun, rows, control: str, steps: np.ndarray) -> list[dict]:
    """:func:`sweep_section` for each of ``rows`` in this process, one solver for all."""
    if len(rows) == 0:
        return []
    solver = build_solver(prep)
    return [sweep_section(prep, solver, int(k), control, steps) for k in rows]


def _worker_init(prep, control, steps) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _WORKER.clear()
    _WORKER.update(prep=prep, control=control, steps=steps)


def _worker_sweep(k: int) -> dict:
    if "solver" not in _WORKER:
        _WORKER["solver"] = build_solver(_WORKER["prep"])
    return sweep_section(_WORKER["prep"], _WORKER["solver"], int(k), _WORKER["control"],
                         _WORKER["steps"])


def sweep_workers(prep: PreparedRun, steps: np.ndarray, workers: int | None = None) -> int:
    """Processes a sweep of ``prep`` over ``steps`` runs on (1: in this process).

    ``workers`` None: as ``solve``, fast jobs below ``FAST_SERIAL_POINTS`` nodes x steps
    stay in-process (a spawned worker costs ~1 s of imports), larger ones use every core.
    """
    rows = len(prep.rows)
    if workers is None:
        small = (prep.config.solver.name == "fast"
                 and rows * prep.heightmap.nx * len(steps) < FAST_SERIAL_POINTS)
        workers = 1 if small else default_workers()
    workers = max(1, min(int(workers), rows))
    return 1 if rows < 4 else workers


def _sweep_sections(prep, control, steps, workers, on_step_done):
    rows = [int(k) for k in prep.rows]
    nstep = steps.size
    total = len(rows) * nstep
    workers = sweep_workers(prep, steps, workers)
    results = []
    if workers == 1:
        solver = build_solver(prep)
        for i, k in enumerate(rows):
            results.append(sweep_section(prep, solver, k, control, steps))
            if on_step_done:
                on_step_done((i + 1) * nstep, total, results[-1])
        return results
    chunk = max(1, min(4, len(rows) // (workers * 8)))
    with process_pool(workers, _worker_init, (prep, control, steps)) as pool:
        for i, res in enumerate(pool.imap(_worker_sweep, rows, chunksize=chunk)):
            results.append(res)
            if on_step_done:
                on_step_done((i + 1) * nstep, total, res)
    return results


def run_sweep(path, cfg: RunConfig, *, loads=None, approaches=None, on_step_done=None,
              command_line: str | None = None, prepared: PreparedRun | None = None):
    """Sweep every chosen section of ``path`` over ``loads`` or ``approaches``.

    Parameters
    ----------
    path : str or Path
        Height map or profile.
    cfg : RunConfig
        As for ``solve``; its loading.load / loading.g0 are replaced by the steps.
    loads : sequence of float [N/mm], optional
        Load control: the force of each step (g0 solved).
    approaches : sequence of float [mm], optional
        Displacement control: the rigid approach g0 of each step. Exactly one of the two.
    on_step_done : callable(done, total, section), optional
        Called after each section with the number of (section, step) solves done.
    command_line : str, optional
        Recorded in the ``history`` attribute.
    prepared : PreparedRun, optional
        From :func:`prepare_sweep` with the same steps (skips reading again).

    Returns
    -------
    xarray.Dataset
        Dimensions (section, step); see :func:`roughcli.results.curves.sweep_dataset`.
    """
    control, steps = check_steps(loads, approaches)
    # The areal sweep (`sweep --areal --mean-pressures`) is roughcli.runs.areal_sweep.
    prep = prepared or prepare_sweep(path, cfg, control, steps)
    sections = _sweep_sections(prep, control, steps, prep.config.solver.workers,
                               on_step_done)
    attrs = sweep_attrs(prep, control, steps, command_line)
    ds = sweep_dataset([s["row"] for s in sections], [s["y"] for s in sections], steps,
                       sections, control=control, attrs=attrs)
    return with_contact_laws(ds, prep, [prep.missing[s["row"]].heights for s in sections],
                             prep.heightmap.nx * prep.heightmap.dx)
