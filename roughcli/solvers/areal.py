"""Public entry of the areal (2D) contact solver: validate, solve, check (SPEC Sec. 9, 10).

:func:`solve_areal` validates every argument, runs the exact backend
(:mod:`._areal`) and then the backend-independent post-check that the sections use too,
:func:`._common.check_solution` (with a hardness cap: the bounded KKT conditions of SPEC
Sec. 10 on free, zero and plastic nodes), which can downgrade a claimed success.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..contact.areal import ArealOperator
from ..description import check_hardness
from ..errors import ParameterError
from ._common import (
    ContactSolution,
    check_solution,
    run_backend,
)

__all__ = ["solve_areal", "areal_stiffness", "DEFAULT_TOL", "STIFFNESS_DENSE_MAX",
           "STIFFNESS_RTOL"]

DEFAULT_TOL = 1e-9


def solve_areal(operator: ArealOperator, gap: np.ndarray, *, g0: float | None = None,
                force: float | None = None, hardness: float | None = None,
                tol: float = DEFAULT_TOL, max_iter: int | None = None,
                initial_pressure: np.ndarray | None = None,
                on_iteration=None) -> ContactSolution:
    """Frictionless normal contact of the whole map, solved exactly.

    Parameters
    ----------
    operator : ArealOperator
        K of the map (free or periodic boundary).
    gap : ndarray, shape (ny, nx) [mm]
        Initial gap without the rigid approach (:func:`~roughcli.contact.areal.areal_gap`).
    g0 : float [mm], optional
        Rigid approach (displacement control; free boundary only). Exactly one of ``g0``
        and ``force``.
    force : float [N], optional
        Total normal force, mean pressure x map area (load control); g0 is solved.
    hardness : float [MPa], optional
        Cap on the pressure (elastic-perfectly-plastic, SPEC Sec. 10); None: elastic.
    tol : float [1]
        Largest gap on free contact nodes and largest penetration, relative to the
        largest initial interference.
    max_iter : int, optional
        Limit on the iterations of the whole solve on the map (None: 2000), every stage
        and with or without ``hardness`` alike: Polonsky-Keer steps (summed over the inner
        solves of load control under a cap) plus the active-set polish's set updates and
        conjugate-gradient steps, each about one FFT product on the map (the coarse-grid
        starts run under the same limit on their 4x smaller grids). When it is spent the
        result has status NOT_CONVERGED (3) and its message says so; ``iterations`` never
        exceeds it.
    initial_pressure : ndarray, shape (ny, nx) [MPa], optional
        Warm start, e.g. the previous step of a sweep: seeds the Polonsky-Keer iteration
        instead of the coarse-to-fine start (clipped to [0, hardness]). Only the steps
        taken depend on it: the acceptance test, hence the answer to ``tol``, is the same.
    on_iteration : callable(step, max_iter, residual), optional
        Called after each iteration of the solve, ``residual`` being the largest gap or
        penetration relative to the tolerance (converged at <= 1): for a progress display.

    Returns
    -------
    ContactSolution
        Arrays of shape (ny, nx); ``force`` in N. Under a hardness cap ``contact`` is
        p > 0 (free and plastic nodes), ``max_contact_gap`` is measured on the free nodes
        and the plastic nodes are p == hardness.
    """
    from ._areal import ArealBackend

    if not isinstance(operator, ArealOperator):
        raise ParameterError(f"`operator` must be an ArealOperator, got {type(operator).__name__}")
    gap = np.asarray(gap, dtype=float)
    if gap.shape != operator.shape:
        raise ParameterError(f"`gap` must have shape {operator.shape}, got {gap.shape}")
    if not np.all(np.isfinite(gap)):
        raise ParameterError("`gap` has NaN or Inf values: fill or drop invalid points")
    if (g0 is None) == (force is None):
        raise ParameterError("give exactly one of `g0` (mm) and `force` (N)")
    if g0 is not None and not math.isfinite(g0):
        raise ParameterError(f"`g0` must be a finite length in mm, got {g0!r}")
    if force is not None and not (math.isfinite(force) and force >= 0):
        raise ParameterError(f"`force` must be a non-negative force in N, got {force!r}")
    if g0 is not None and operator.boundary == "periodic":
        raise ParameterError(
            "the periodic kernel has no mean mode, so g0 cannot be prescribed: use `force` "
            "(load control) with a periodic boundary")
    hardness = check_hardness(hardness, "`hardness`")  # the one rule (roughcli.description)
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0 < tol < 1):
        raise ParameterError(f"`tol` must be a number in (0, 1), got {tol!r}")
    if max_iter is not None and (not isinstance(max_iter, int) or max_iter < 1):
        raise ParameterError("`max_iter` must be None or positive integer.")
    if initial_pressure is not None:
        initial_pressure = np.asarray(initial_pressure, dtype=float)
        if initial_pressure.shape != operator.shape:
            raise ParameterError(f"`initial_pressure` must have shape {operator.shape}, "
                                 f"got {initial_pressure.shape}")
        if not np.all(np.isfinite(initial_pressure)) or np.any(initial_pressure < 0):
            raise ParameterError("`initial_pressure` must be finite and non-negative (MPa)")
    backend = ArealBackend(operator, tol=tol, max_iter=max_iter, on_iteration=on_iteration)
    start = time.perf_counter()
    result = run_backend(backend.solve, gap, g0=g0, force=force, hardness=hardness,
                         initial_pressure=initial_pressure)
    elapsed = time.perf_counter() - start
    return check_solution(operator, gap, result, tol=tol, solver=backend.name,
                          solve_time=elapsed, load=force, hardness=hardness)



#: Frozen-set stiffness by Cholesky of the dense K_AA up to this many contact nodes, else
#: by preconditioned conjugate gradients with K_AA applied by FFT and masking.
STIFFNESS_DENSE_MAX = 3000
#: The PCG of the stiffness stops when its bound on the relative error of k is below this.
STIFFNESS_RTOL = 1e-10


def areal_stiffness(operator: ArealOperator, active: np.ndarray, *,
                    max_iter: int | None = None) -> tuple[float, np.ndarray]:
    """Normal contact stiffness k = dF/d(delta) with the contact set frozen (SPEC Sec. 12).

    While the set of elastic contact nodes A stays, p_A = K_AA^-1 (-(g0 + gap)_A - K p_P)
    is linear in the approach delta = -g0 with slope q = K_AA^-1 1 (plastic nodes P carry
    the constant hardness, so they do not enter), hence

        k = cell_area * 1' K_AA^-1 1.

    Up to :data:`STIFFNESS_DENSE_MAX` nodes by Cholesky of the dense K_AA (exact to
    round-off). Above, by PCG on K_AA (FFT products and masking, preconditioned by the
    inverse symbol), and k is the variational value cell_area (2 1'x - x'K x) of the
    iterate x: it lies below the exact k by cell_area (x - q)'K(x - q) = cell_area
    r'K_AA^-1 r <= cell_area |r|^2 / lambda (r = K x - 1, lambda the floor of K's
    eigenvalues, :meth:`~roughcli.contact.areal.ArealOperator.eigenvalue_floor`), an
    error quadratic in the residual; the PCG stops once that bound is at most
    :data:`STIFFNESS_RTOL` of k, so k is exact to 1e-10 relative while the response q
    is accurate to about the square root of that.

    Parameters
    ----------
    operator : ArealOperator
        K of the map [mm/MPa].
    active : ndarray of bool, shape (ny, nx)
        The elastic contact nodes A (0 < p < H).
    max_iter : int, optional
        Limit on the PCG steps (None: 500 + 10 sqrt(m)).

    Returns
    -------
    stiffness : float [N/mm]
        Force per unit rigid approach; 0 when A is empty.
    response : ndarray, shape (ny, nx) [MPa/mm]
        q = dp/d(delta) on A, 0 elsewhere.

    Raises
    ------
    SolverError
        K_AA not positive definite (Cholesky failed, or PCG met d'Kd <= 0), or the PCG
        did not bound the relative error of k by :data:`STIFFNESS_RTOL` within its budget.
    """
    import scipy.linalg

    from ..errors import SolverError

    if not isinstance(operator, ArealOperator):
        raise ParameterError(f"`operator` must be an ArealOperator, got {type(operator).__name__}")
    active = np.asarray(active, dtype=bool)
    if active.shape != operator.shape:
        raise ParameterError(f"`active` must have shape {operator.shape}, got {active.shape}")
    index = np.flatnonzero(active)
    m = index.size
    q = np.zeros(operator.size)
    if m == 0:
        return 0.0, q.reshape(operator.shape)
    ones = np.ones(m)
    if m <= STIFFNESS_DENSE_MAX:
        try:
            factor = scipy.linalg.cho_factor(operator.block(index), lower=True,
                                             overwrite_a=True, check_finite=False)
        except np.linalg.LinAlgError as exc:
            raise SolverError(f"Cholesky of K on {m} contact nodes failed ({exc}): K should "
                              f"be positive definite") from exc
        x = scipy.linalg.cho_solve(factor, ones, check_finite=False)
        q[index] = x
        return operator.cell_area * float(x.sum()), q.reshape(operator.shape)
    floor = operator.eigenvalue_floor(m)
    if not floor > 0:
        raise SolverError(f"no positive bound on the eigenvalues of K on {m} of "
                          f"{operator.size} nodes: the stiffness error cannot be bounded")
    full = np.zeros(operator.shape)
    flat = full.ravel()

    def apply(v, fn):
        full[:] = 0.0
        flat[index] = v
        return fn(full).ravel()[index]

    # from zero: on the liner map's sweep a start from the previous step's response (at
    # its best multiple), from the secant of two solutions or from the pressure took 1 to
    # 3 more products at every step (the set grows ~45 % per step;
    # benchmarks/areal_sweep_starts.py)
    x = np.zeros(m)
    r = -ones  # K x - 1
    limit = max_iter if max_iter is not None else 500 + 10 * int(math.sqrt(m))

    def settled():
        # the variational value and its error bound, both per cell area
        value = float(x.sum()) - float(x @ r)
        return value, float(r @ r) / floor <= STIFFNESS_RTOL * value

    value, done = settled()
    if not done:
        z = apply(r, operator.preconditioner)
        rz = float(r @ z)
        d = -z
        for _ in range(limit):
            kd = apply(d, operator.matvec)
            dkd = float(d @ kd)
            if not dkd > 0:
                raise SolverError(f"stiffness PCG breakdown: d'Kd = {dkd:.3g} <= 0 (K should "
                                  f"be positive definite)")
            alpha = rz / dkd
            x += alpha * d
            r += alpha * kd
            value, done = settled()
            if done:
                break
            z = apply(r, operator.preconditioner)
            rz_new = float(r @ z)
            d = -z + (rz_new / rz) * d
            rz = rz_new
        else:
            raise SolverError(f"stiffness PCG on {m} contact nodes did not bound the relative "
                              f"error of k by {STIFFNESS_RTOL:g} in {limit} steps")
    q[index] = x
    return operator.cell_area * value, q.reshape(operator.shape)
