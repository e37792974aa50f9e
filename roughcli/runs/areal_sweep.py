"""Areal load sweeps: the whole map solved for a sequence of mean pressures or approaches.

The areal counterpart of :mod:`roughcli.runs.sweep` (SPEC Secs. 9 and 12). The map is read,
levelled, filtered and checked once by :func:`roughcli.runs.areal.prepare_areal` (the first
step stands in for the loading); one :class:`~roughcli.contact.areal.ArealOperator` (its
kernel spectrum and lag tables) serves every step, and each step is warm-started from the
frozen-set linear prediction from the previous step (:func:`predict_areal_start`, passed
as ``initial_pressure`` of :func:`roughcli.solvers.areal.solve_areal`, which skips the
coarse-to-fine start; the answer is the same to the tolerance). A failed step is recorded
(status, NaN numbers) and the next one starts cold.

Per step the stiffness k = dF/d(delta) [N/mm] is the exact frozen-set value
:func:`roughcli.solvers.areal.areal_stiffness` over the elastic contact nodes, checked
against finite differences between neighbouring steps with the same contact set
(``stiffness_fd_check``). kappa is fitted as for sections with pbar = F / map area and
the areal RMS slope. Nothing here prints: progress goes through ``on_step_done``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from roughcli.config import RunConfig
from roughcli.errors import ParameterError, SolverError
from roughcli.results.attrs import areal_sweep_attrs
from roughcli.runs.areal import AREAL_EDGE_THRESHOLD, PreparedAreal, fft_threads, prepare_areal
from roughcli.runs.sweep import frozen_set_step

__all__ = ["check_areal_steps", "prepare_areal_sweep", "predict_areal_start",
           "run_areal_sweep"]


def check_areal_steps(mean_pressures=None, approaches=None) -> tuple[str, np.ndarray]:
    """Validate the steps: exactly one of ``mean_pressures`` [MPa] and ``approaches`` [mm].

    Returns the control ("load" or "displacement") and the steps as floats.
    """
    if (mean_pressures is None) == (approaches is None):
        raise ParameterError("give exactly one of `mean_pressures` (MPa) and `approaches` (mm)")
    name, values = (("mean_pressures", mean_pressures) if mean_pressures is not None
                    else ("approaches", approaches))
    steps = np.asarray(list(values), dtype=float)
    if steps.ndim != 1 or steps.size == 0:
        raise ParameterError(f"`{name}` must list at least one step")
    if not np.all(np.isfinite(steps)):
        raise ParameterError(f"`{name}` must be finite, got {steps.tolist()}")
    if mean_pressures is not None and np.any(steps < 0):
        raise ParameterError(f"`mean_pressures` must be non-negative pressures in MPa, got "
                             f"{steps.tolist()}")
    return ("load" if mean_pressures is not None else "displacement"), steps


def prepare_areal_sweep(path, cfg: RunConfig, control: str, steps: np.ndarray) -> PreparedAreal:
    """:func:`prepare_areal` with the sweep's loading (the first step stands in).

    Raises before any solve: a periodic boundary with approaches (no mean mode), mean
    pressures at or above the hardness, and everything :func:`prepare_areal` refuses.
    """
    if control == "displacement" and cfg.loading.boundary == "periodic":
        raise ParameterError("a periodic areal map has no mean mode, so g0 cannot be "
                             "prescribed: sweep --mean-pressures with --boundary periodic")
    # a sweep compares no sections: a config's sections are not checked against this map
    cfg = cfg.with_values(sections__positions=None, sections__every=None, sections__all=False)
    if control == "load":
        cfg = cfg.with_values(loading__mean_pressure=float(steps[0]), loading__g0=None,
                              loading__load=None)
        hardness = cfg.body1.hardness
        if hardness is not None and float(steps.max()) >= hardness:
            raise ParameterError(
                f"`mean_pressures` up to {float(steps.max()):.6g} MPa: a mean pressure must "
                f"stay below the hardness {hardness:.6g} MPa (a fully plastic map carries no "
                f"more); lower the mean pressures or raise --hardness")
    else:
        cfg = cfg.with_values(loading__g0=float(steps[0]), loading__mean_pressure=None,
                              loading__load=None)
    return prepare_areal(path, cfg, sweep=True)


def _sweep_attrs(prep: PreparedAreal, control: str, steps: np.ndarray, solver: str,
                 command_line: str | None) -> dict:
    return areal_sweep_attrs(prep, control, steps, solver, command_line,
                             edge_threshold=AREAL_EDGE_THRESHOLD)


def predict_areal_start(op, solution, stiffness: float, response, control: str,
                        next_step: float, hardness: float | None) -> np.ndarray:
    """Warm start of the next step: the frozen-set linear prediction from ``solution``.

    The areal form of :func:`roughcli.runs.sweep.predict_start`: while no set changes, p
    and e are linear in the approach delta, p_A + q d(delta) on the elastic contact
    nodes A (q = K_AA^-1 1, ``response`` of
    :func:`~roughcli.solvers.areal.areal_stiffness`) and e - (1 - K q) d(delta)
    elsewhere, with d(delta) = (F_next - F) / k under load control (``next_step`` a
    force [N]) and g0 - g0_next under displacement control (``next_step`` [mm]). A nodes
    predicted to unload start at 0, those predicted above the hardness at H, free nodes
    predicted to penetrate start in contact with the local estimate -e / K_00. Only the
    steps the solver takes depend on it, never the answer (the acceptance test is the
    same); without a usable prediction it is the solution's pressure (the plain warm
    start). One FFT product.
    """
    p = solution.pressure
    step = frozen_set_step(solution, stiffness, response, control, next_step)
    if step is None:
        return p
    active = solution.contact & ~solution.plastic
    start = p + response * step  # response is 0 off A
    start[active & (start < 0)] = 0.0
    if hardness is not None:
        np.minimum(start, hardness, out=start)
    e = op.matvec(response)
    np.subtract(1.0, e, out=e)
    e *= -step
    e += solution.final_gap  # the predicted gap e - (1 - K q) d(delta)
    join = ~solution.contact & (e < 0)
    start[join] = -e[join] / op.diagonal
    if hardness is not None:
        np.minimum(start, hardness, out=start)
    return start


def run_areal_sweep(path, cfg: RunConfig, *, mean_pressures=None, approaches=None,
                    on_step_done=None, command_line: str | None = None,
                    prepared: PreparedAreal | None = None, threads: int | None = None):
    """Sweep the whole map of ``path`` over ``mean_pressures`` or ``approaches``.

    Parameters
    ----------
    path : str or Path
        Height map.
    cfg : RunConfig
        As for ``solve --areal``; its loading is replaced by the steps.
    mean_pressures : sequence of float [MPa], optional
        Load control: force = mean pressure x map area per step (g0 solved).
    approaches : sequence of float [mm], optional
        Displacement control (free boundary): g0 at the map centre per step.
    on_step_done : callable(done, total, record), optional
        Called after each step.
    command_line : str, optional
        Recorded in the ``history`` attribute.
    prepared : PreparedAreal, optional
        From :func:`prepare_areal_sweep` with the same steps (skips reading again).
    threads : int, optional
        Threads of the FFT products (:func:`roughcli.runs.areal.fft_threads`).

    Returns
    -------
    xarray.Dataset
        Dimension ``step``; see :func:`roughcli.results.curves.areal_sweep_dataset`.
    """
    import scipy.fft

    from roughcli.contact.areal import ArealOperator
    from roughcli.results.areal import areal_result
    from roughcli.results.curves import areal_rms_slope, areal_sweep_dataset, fd_check, fit_kappa
    from roughcli.solvers.areal import areal_stiffness, solve_areal

    control, steps = check_areal_steps(mean_pressures, approaches)
    prep = prepared or prepare_areal_sweep(path, cfg, control, steps)
    prep = replace(prep, section_rows=np.zeros(0, dtype=np.int64))  # no compared sections
    cfg = prep.base.config
    hm = prep.base.heightmap
    hardness = cfg.body1.hardness
    with scipy.fft.set_workers(fft_threads(cfg, threads)):
        op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus, prep.boundary)
        x = (np.arange(hm.nx) - (hm.nx - 1) / 2.0) * hm.dx
        y = np.arange(hm.ny) * hm.dy
        records, same, flows = [], [], []
        previous_set = None  # the last step's contact set: only consecutive sets compare
        start = None
        solver_name = "areal"
        if cfg.get("flow.factors"):  # flow factors per step (SPEC Sec. 13)
            from roughcli.results.flow import step_flow_factors, surface_sigma, with_flow_factors

            sigma = surface_sigma(prep.heights)
        for j, value in enumerate(steps):
            kwargs = ({"force": float(value) * op.area} if control == "load"
                      else {"g0": float(value)})
            solution = solve_areal(op, prep.gap, hardness=hardness, tol=cfg.solver.tol,
                                   max_iter=cfg.solver.max_iter, initial_pressure=start,
                                   **kwargs)
            solver_name = solution.solver
            record = dict(areal_result(solution, x, y, hm.dx, hm.dy, None, {}).scalars)
            if solution.success:
                active = solution.contact & ~solution.plastic
                response = None
                try:
                    record["stiffness"], response = areal_stiffness(op, active)
                except SolverError:  # K_AA not positive definite to round-off: recorded as NaN
                    record["stiffness"] = math.nan
                start = None
                if j + 1 < steps.size:
                    target = float(steps[j + 1]) * (op.area if control == "load" else 1.0)
                    start = predict_areal_start(op, solution, record["stiffness"], response,
                                                control, target, hardness)
                same.append(previous_set is not None
                            and np.array_equal(previous_set, solution.contact))
                previous_set = solution.contact
            else:
                record["stiffness"] = math.nan
                start = None  # after a failed step the next starts cold
                same.append(False)
                previous_set = None
            if cfg.get("flow.factors"):
                flows.append(step_flow_factors(
                    solution, hm.dx, hm.dy, sigma, step=j,
                    load=(f"mean pressure {float(value):.4g} MPa" if control == "load"
                          else f"g0 {float(value):.4g} mm")))
            records.append(record)
            if on_step_done:
                on_step_done(j + 1, steps.size, record)
    same = same[1:]  # same[j]: step j + 1 has step j's set
    force = [r["force"] for r in records]
    fd = fd_check(force, [r["g0"] for r in records], [r["stiffness"] for r in records], same)
    slope = areal_rms_slope(prep.heights, hm.dx, hm.dy)
    kappa, points = fit_kappa(force, [r["contact_fraction"] for r in records],
                              length=op.area, contact_modulus=prep.base.contact_modulus,
                              slope=slope)
    attrs = _sweep_attrs(prep, control, steps, solver_name, command_line)
    ds = areal_sweep_dataset(steps, records, control=control, fd=fd, rms_slope=slope,
                             kappa=kappa, kappa_points=points,
                             capped=hardness is not None, attrs=attrs)
    if cfg.get("flow.factors"):
        ds = with_flow_factors(ds, flows, sigma)
    from roughcli.runs.lubrication import with_contact_laws

    return with_contact_laws(ds, prep.base, prep.heights, op.area)
