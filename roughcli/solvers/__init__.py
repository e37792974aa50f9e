"""One entry point for every contact solver (SPEC Sec. 6).

:func:`make_solver` validates the arguments once per grid and returns a
:class:`SectionSolver`; calling it on the gap of a section dispatches to the backend and
then runs the backend-independent check (:func:`._common.check_solution`), which can
downgrade a claimed success.

A backend reports numerical trouble in its result (``converged=False`` or
``failed=True``: recorded as NOT_CONVERGED or SOLVER_FAILED). An exception escaping a
backend is a bug, never a property of the section: the dispatcher records it as
``INTERNAL_ERROR`` with its traceback, and the CLI exits 1 on it even without
``--strict``, so a broken backend cannot pass as "one section failed".

Backends
--------
``clarabel``  cvxpy + Clarabel on the dense K: the paper's method, the reference.
``fast``      an exact active-set method with FFT-applied K (``_fast.py``).
"""

from __future__ import annotations

import math
import time
from enum import Enum

import numpy as np

from roughcli.contact.kernel import InfluenceOperator, check_positive_definite
from roughcli.description import check_hardness
from roughcli.errors import ParameterError
from roughcli.solvers._common import (
    CHECK_FAILED,
    CONVERGED,
    FULL_CONTACT,
    INTERNAL_ERROR,
    NO_CONTACT,
    NOT_CONVERGED,
    SKIPPED,
    SOLVER_FAILED,
    STATUS_MESSAGES,
    SUCCESS_STATUSES,
    ContactSolution,
    SolverBreakdown,
    check_solution,
    run_backend,
)

__all__ = [
    "SolverName",
    "SectionSolver",
    "make_solver",
    "solve_contact",
    "ContactSolution",
    "STATUS_MESSAGES",
    "SUCCESS_STATUSES",
    "CONVERGED",
    "NO_CONTACT",
    "FULL_CONTACT",
    "NOT_CONVERGED",
    "CHECK_FAILED",
    "SOLVER_FAILED",
    "SKIPPED",
    "INTERNAL_ERROR",
    "SolverBreakdown",
    "DEFAULT_TOL",
    "DEFAULT_SOLVER",
]

DEFAULT_TOL = 1e-9
#: The backend used when none is named, by the library and the CLI alike.
DEFAULT_SOLVER = "fast"

#: Exceptions that mean a bug in a backend (or a breakdown it should have guarded), not a
#: hard section: ZeroDivisionError, IndexError, KeyError, TypeError, a stray ValueError,
#: SolverBreakdown (a RuntimeError), LinAlgError (a ValueError). KeyboardInterrupt,
#: MemoryError and the CLI's SIGTERM exception are not among them and propagate.
class SolverName(str, Enum):
    clarabel = "clarabel"
    fast = "fast"


def _backend_class(name: str):
    if name == SolverName.clarabel.value:
        from roughcli.solvers._clarabel import ClarabelBackend

        return ClarabelBackend
    if name == SolverName.fast.value:
        from roughcli.solvers._fast import FastBackend

        return FastBackend
    raise ParameterError(
        f"`solver` must be one of {', '.join(s.value for s in SolverName)}, got {name!r}"
    )


class SectionSolver:
    """A solver prepared for one grid (K built once); call it once per section."""

    def __init__(self, operator: InfluenceOperator, backend, *, tol: float,
                 hardness: float | None = None):
        self.operator = operator
        self.backend = backend
        self.tol = tol
        self.hardness = hardness
        self.name = backend.name
        self._stiffness_engine = None

    def stiffness(self, solution: ContactSolution) -> float:
        """Normal contact stiffness k = dF/d(delta) [N/mm per mm] of a solution (SPEC Sec. 12).

        The exact derivative with the contact set frozen: k = h 1^T K_AA^-1 1 over the
        elastic contact nodes A (plastic nodes carry the constant H). One reduced solve by
        the fast backend's engine (Cholesky or deflated PCG), whichever backend solved;
        right after a fast solve, the Cholesky factor of its last set update is reused.
        0 without contact; inf for full contact on a periodic grid (no mean mode: the set
        resists any approach).
        """
        return self.frozen_set_response(solution)[0]

    def frozen_set_response(self, solution: ContactSolution):
        """The stiffness and the pressure response of the frozen set of a solution.

        Returns
        -------
        stiffness : float [N/mm per mm]
            As :meth:`stiffness`.
        response : ndarray, shape (n,) [MPa per mm], or None
            q = K_AA^-1 1 on the elastic contact nodes A, 0 elsewhere: the pressure
            change per unit rigid approach while the sets do not change (a load sweep's
            first-order prediction of its next step). None when the stiffness is 0 or
            inf (no elastic contact; full contact on a periodic grid).
        """
        active = solution.contact & ~solution.plastic
        if not active.any():
            return 0.0, None
        if self.operator.boundary == "periodic" and active.all():
            return math.inf, None
        if self._stiffness_engine is None:
            from roughcli.solvers._fast import FastBackend

            self._stiffness_engine = (self.backend if isinstance(self.backend, FastBackend)
                                      else FastBackend(self.operator, tol=self.tol,
                                                       max_iter=None))
        response = self._stiffness_engine.frozen_set_response(active)
        return float(self.operator.pixel_size * response.sum()), response

    def __call__(
        self, gap: np.ndarray, *, g0: float | None = None, load: float | None = None,
        initial_pressure: np.ndarray | None = None,
    ) -> ContactSolution:
        """Solve one section.

        Parameters
        ----------
        gap : ndarray, shape (n,) [mm]
            Initial gap without the rigid approach: x^2/(2R) + r.
        g0 : float [mm], optional
            Rigid approach (displacement control). Exactly one of ``g0`` and ``load``.
        load : float [N/mm], optional
            Normal force per unit length (load control); g0 is then solved. With a
            hardness H it must stay below H x section length (n h).
        initial_pressure : ndarray, shape (n,) [MPa], optional
            Warm start (e.g. the previous step of a load sweep): the fast backend seeds
            its active sets from it; Clarabel (interior point) ignores it. The answer
            does not depend on it.
        """
        gap = np.asarray(gap, dtype=float)
        if gap.shape != (self.operator.n,):
            raise ParameterError(
                f"`gap` must have shape ({self.operator.n},), got {gap.shape}"
            )
        if not np.all(np.isfinite(gap)):
            raise ParameterError("`gap` has NaN or Inf values: fill or drop invalid points")
        if (g0 is None) == (load is None):
            raise ParameterError("give exactly one of `g0` (mm) and `load` (N/mm)")
        if g0 is not None and not math.isfinite(g0):
            raise ParameterError(f"`g0` must be a finite length in mm, got {g0!r}")
        if load is not None and not (math.isfinite(load) and load >= 0):
            raise ParameterError(f"`load` must be a non-negative force in N/mm, got {load!r}")
        if (load is not None and self.hardness is not None
                and load >= self.hardness * self.operator.length):
            raise ParameterError(
                f"`load` {load:.6g} N/mm is not below hardness x section length = "
                f"{self.hardness:.6g} MPa x {self.operator.length:.6g} mm = "
                f"{self.hardness * self.operator.length:.6g} N/mm: a perfectly plastic "
                f"section cannot carry it; lower the load or raise the hardness"
            )
        extra = {}
        if initial_pressure is not None:
            initial_pressure = np.asarray(initial_pressure, dtype=float)
            if initial_pressure.shape != gap.shape or not np.all(np.isfinite(initial_pressure)):
                raise ParameterError(
                    f"`initial_pressure` must be a finite array of shape {gap.shape} in "
                    f"MPa, got shape {initial_pressure.shape}"
                )
            extra["initial_pressure"] = initial_pressure
        start = time.perf_counter()
        result = run_backend(self.backend.solve, gap, g0=g0, load=load, **extra)
        elapsed = time.perf_counter() - start
        return check_solution(self.operator, gap, result, tol=self.tol, solver=self.name,
                              solve_time=elapsed, load=load, hardness=self.hardness)


def make_solver(
    operator: InfluenceOperator,
    solver: str = DEFAULT_SOLVER,
    *,
    tol: float = DEFAULT_TOL,
    max_iter: int | None = None,
    load_control: bool = False,
    hardness: float | None = None,
) -> SectionSolver:
    """Validate the solver arguments and prepare ``solver`` for the grid of ``operator``.

    Parameters
    ----------
    operator : InfluenceOperator
        K of the grid (built once, shared by every section).
    solver : {"fast", "clarabel"}
        Backend (default ``"fast"``, the same as the CLI's ``--solver``).
    tol : float [1]
        Largest gap allowed on contact nodes and largest penetration, relative to the
        section's largest initial interference.
    max_iter : int, optional
        Iteration limit of the backend (None: its default). ``fast``: contact-set updates
        (outer active-set iterations); ``clarabel``: interior-point iterations of each
        QP solve.
    load_control : bool
        True when sections will be solved with ``load``: the positive-definiteness check
        of SPEC Sec. 4 then does not apply (pressures do not depend on l).
    hardness : float [MPa], optional
        Hardness H of the elastic-perfectly-plastic cap (SPEC Sec. 10): pressures are
        bounded by 0 <= p <= H. None (default): purely elastic.
    """
    name = solver.value if isinstance(solver, Enum) else str(solver)
    cls = _backend_class(name)
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0 < tol < 1):
        raise ParameterError(f"`tol` must be a number in (0, 1), got {tol!r}")
    if max_iter is not None and (not isinstance(max_iter, int) or max_iter < 1):
        raise ParameterError("`max_iter` must be None or positive integer.")
    if operator.boundary == "free" and not load_control:
        check_positive_definite(operator.length, operator.reference_length)
    if operator.boundary == "periodic" and not load_control:
        raise ParameterError(
            "the periodic kernel has no mean mode, so g0 cannot be prescribed: use --load "
            "(load control) with --boundary periodic"
        )
    hardness = check_hardness(hardness, "`hardness`")  # the one rule (roughcli.description)
    backend = cls(operator, tol=tol, max_iter=max_iter, hardness=hardness)
    return SectionSolver(operator, backend, tol=tol, hardness=hardness)


def solve_contact(
    operator: InfluenceOperator,
    gap: np.ndarray,
    *,
    g0: float | None = None,
    load: float | None = None,
    solver: str = DEFAULT_SOLVER,
    tol: float = DEFAULT_TOL,
    max_iter: int | None = None,
    hardness: float | None = None,
) -> ContactSolution:
    """Solve one section in one call (see :func:`make_solver` to re-use K).

    ``hardness`` [MPa] caps the pressure (SPEC Sec. 10); None: elastic.
    """
    prepared = make_solver(operator, solver, tol=tol, max_iter=max_iter,
                           load_control=load is not None, hardness=hardness)
    return prepared(gap, g0=g0, load=load)
