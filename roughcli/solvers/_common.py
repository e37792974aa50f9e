"""Numerics shared by every solver backend: status table, result, post-solve check.

The backends (``_clarabel``, ``_fast``) trust their inputs and return a
:class:`BackendResult`; :func:`roughcli.solvers.solve_contact` validates, dispatches and
then runs :func:`check_solution` on every answer, which can downgrade a claimed success.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roughcli.contact.kernel import InfluenceOperator

__all__ = [
    "BUG_EXCEPTIONS",
    "run_backend",
    "pcg",
    "STATUS_MESSAGES",
    "CONVERGED",
    "NO_CONTACT",
    "FULL_CONTACT",
    "NOT_CONVERGED",
    "CHECK_FAILED",
    "SOLVER_FAILED",
    "SKIPPED",
    "INTERNAL_ERROR",
    "SUCCESS_STATUSES",
    "SolverBreakdown",
    "BackendResult",
    "ContactSolution",
    "check_solution",
    "interference_scale",
    "SolverBreakdown",
]

CONVERGED = 0
NO_CONTACT = 1
FULL_CONTACT = 2
NOT_CONVERGED = 3
CHECK_FAILED = 4
SOLVER_FAILED = 5
SKIPPED = 6
INTERNAL_ERROR = 7

STATUS_MESSAGES = {
    CONVERGED: "converged",
    NO_CONTACT: "no contact",
    FULL_CONTACT: "full contact over the whole section",
    NOT_CONVERGED: "solver did not converge",
    CHECK_FAILED: "post-solve check failed",
    SOLVER_FAILED: "solver failed",
    SKIPPED: "skipped: section mostly invalid",
    INTERNAL_ERROR: "internal error: a bug in roughcontact, rerun with --debug and report it",
}
SUCCESS_STATUSES = frozenset({CONVERGED, NO_CONTACT, FULL_CONTACT})
#: The areal mode's FULL_CONTACT message (a map, not a section).
AREAL_FULL_CONTACT = "full contact over the whole map"


class SolverBreakdown(RuntimeError):
    """A backend's recurrence broke down (e.g. PCG with d'Kd <= 0 or r'z = 0).

    It signals a bug or an input the backend's assumptions exclude, never a section that
    merely needs more iterations: the dispatcher records it as ``INTERNAL_ERROR``.
    """


@dataclass(frozen=True)
class BackendResult:
    """What a backend hands back, before the common check.

    pressure : ndarray, shape (n,) [MPa]   0 <= p (<= H with a hardness)
    g0 : float [mm]                        rigid approach used (given or solved)
    converged : bool                       the backend's own claim
    iterations : int
    message : str                          backend detail, "" when converged
    """

    pressure: np.ndarray
    g0: float
    converged: bool
    iterations: int
    message: str = ""
    failed: bool = False  # the backend reported a numerical failure: SOLVER_FAILED
    internal: bool = False  # the backend raised unexpectedly (a bug): INTERNAL_ERROR
    traceback: str = ""  # the formatted traceback of that exception, for --debug


@dataclass(frozen=True)
class ContactSolution:
    """Solution of one section, after the common check.

    Attributes
    ----------
    pressure : ndarray, shape (n,) [MPa]
    displacement : ndarray, shape (n,) [mm]     u = K p
    final_gap : ndarray, shape (n,) [mm]        e = u + g
    contact : ndarray of bool, shape (n,)       nodes with p > 0 (exact contact set,
                                                plastic nodes included)
    g0 : float [mm]
    force : float [N/mm]                         h * sum(p)
    max_penetration : float [mm]                 max(-e, 0) off the plastic nodes
    max_contact_gap : float [mm]                 max |e| on elastic contact nodes
    max_complementarity : float [N/mm]           max |p_i e_i| (elastic); with a hardness
                                                max p_i e_i+ + (H - p_i) e_i- (SPEC 10)
    status : int                                 key of ``STATUS_MESSAGES``
    message : str
    iterations : int
    solve_time : float [s]
    solver : str
    plastic : ndarray of bool, shape (n,)       nodes at p == H (all False without H)
    plastic_length : float [mm]                  h x number of plastic nodes
    max_plastic_interference : float [mm]        max -e on plastic nodes, 0 when none
    hardness : float or None [MPa]               H of the bounded problem, None: elastic
    traceback : str
        The formatted traceback when ``status`` is ``INTERNAL_ERROR`` (else ""), so a
        caller can show it under ``--debug``.
    """

    pressure: np.ndarray
    displacement: np.ndarray
    final_gap: np.ndarray
    contact: np.ndarray
    g0: float
    force: float
    max_penetration: float
    max_contact_gap: float
    max_complementarity: float
    status: int
    message: str
    iterations: int
    solve_time: float
    solver: str
    plastic: np.ndarray | None = None
    plastic_length: float = 0.0
    max_plastic_interference: float = 0.0
    hardness: float | None = None
    traceback: str = ""

    @property
    def success(self) -> bool:
        return self.status in SUCCESS_STATUSES


def interference_scale(gap: np.ndarray) -> float:
    """Length scale [mm] the gap tolerance is relative to.

    The largest initial interference max(-g) when there is one; otherwise the range of g
    (then nothing touches and the scale only guards the check against round-off). A flat
    gap that just touches (g = 0 everywhere) has neither: the scale is then 1 mm, so the
    check compares absolute lengths instead of dividing by zero (every p = 0 answer then
    passes, as it should).
    """
    gap = np.asarray(gap, dtype=float)
    if gap.size == 0 or not np.all(np.isfinite(gap)):
        return 1.0
    depth = float(np.max(-gap))
    spread = float(np.max(gap) - np.min(gap))
    if depth > 0:
        return depth
    return spread if spread > 0 else 1.0


def check_solution(
    operator: InfluenceOperator,
    gap: np.ndarray,
    backend: BackendResult,
    *,
    tol: float,
    solver: str,
    solve_time: float,
    load: float | None = None,
    hardness: float | None = None,
) -> ContactSolution:
    """Backend-independent check of the complementarity conditions.

    ``gap`` excludes g0 (the shape x^2/2R + r); the full initial gap is g0 + gap.
    Arrays of any shape: ``operator`` is a section's :class:`InfluenceOperator` (force
    in N/mm) or an areal operator (force in N), anything with ``matvec`` and
    ``cell_area`` (force = cell_area * sum(p)).
    With e = K p + g0 + gap, the answer passes when p >= 0 exactly, the largest
    penetration and the largest |e| on contact nodes are below ``tol`` times the
    interference scale (see :func:`interference_scale`), and under load control the
    force matches ``load`` to ``tol`` relative. A failed check turns a converged backend
    result into ``CHECK_FAILED``.

    With a ``hardness`` H [MPa] the conditions are those of the bounded problem (SPEC
    Sec. 10): p <= H (to round-off, 4 ulp of H); nodes with p == H are plastic and may
    penetrate (e <= tol x scale there: a plastic node that would open is an error);
    the gap condition |e| <= tol x scale holds on the elastic contact nodes 0 < p < H
    and max(-e, 0) <= tol x scale on the free nodes p == 0. The complementarity
    reported is max_i [p_i max(e_i, 0) + (H - p_i) max(-e_i, 0)] [N/mm]: zero exactly
    when every node meets its own condition (e >= 0 at p = 0, e = 0 inside, e <= 0 at
    H), the bounded counterpart of max |p_i e_i|.
    """
    p = np.asarray(backend.pressure, dtype=float)
    g = backend.g0 + np.asarray(gap, dtype=float)
    u = operator.matvec(p)
    e = u + g
    contact = p > 0
    if hardness is None:
        plastic = np.zeros(p.shape, dtype=bool)
    else:
        plastic = p >= hardness
    elastic = contact & ~plastic
    force = float(operator.cell_area * p.sum())
    scale = interference_scale(g) if load is None else interference_scale(e - u)
    penetration = float(max(0.0, np.max(np.where(plastic, 0.0, -e))))
    contact_gap = float(np.max(np.abs(e[elastic]))) if elastic.any() else 0.0
    if hardness is None:
        complementarity = float(np.max(np.abs(p * e)))
        interference = 0.0
    else:
        complementarity = float(np.max(p * np.maximum(e, 0.0)
                                       + (hardness - p) * np.maximum(-e, 0.0)))
        interference = float(max(0.0, np.max(-e[plastic]))) if plastic.any() else 0.0
    problems = []
    if not np.all(np.isfinite(p)):
        problems.append("non-finite pressure")
    if np.any(p < 0):
        problems.append(f"negative pressure {p.min():.3g} MPa")
    if hardness is not None and np.any(p > hardness * (1 + 4 * np.finfo(float).eps)):
        problems.append(f"pressure {p.max():.6g} MPa above the hardness {hardness:.6g} MPa")
    if penetration > tol * scale:
        problems.append(f"penetration {penetration:.3g} mm > tol x {scale:.3g} mm")
    if contact_gap > tol * scale:
        problems.append(f"gap in contact {contact_gap:.3g} mm > tol x {scale:.3g} mm")
    if plastic.any() and float(np.max(e[plastic])) > tol * scale:
        problems.append(f"gap {float(np.max(e[plastic])):.3g} mm on a plastic node "
                        f"> tol x {scale:.3g} mm (it would unload)")
    if load is not None and abs(force - load) > tol * max(abs(load), 1e-300) * 10:
        problems.append(f"force {force:.6g} N/mm differs from load {load:.6g} N/mm")

    if backend.internal:
        status = INTERNAL_ERROR
        message = f"{STATUS_MESSAGES[INTERNAL_ERROR]} ({backend.message})"
    elif backend.failed:
        status = SOLVER_FAILED
        message = backend.message or STATUS_MESSAGES[SOLVER_FAILED]
    elif not backend.converged:
        status = NOT_CONVERGED
        message = backend.message or STATUS_MESSAGES[NOT_CONVERGED]
    elif problems:
        status = CHECK_FAILED
        message = f"{STATUS_MESSAGES[CHECK_FAILED]}: " + "; ".join(problems)
    else:
        if not contact.any():
            status = NO_CONTACT
        elif contact.all():
            status = FULL_CONTACT
        else:
            status = CONVERGED
        message = STATUS_MESSAGES[status]
        if status == FULL_CONTACT and contact.ndim == 2:  # the areal mode
            message = AREAL_FULL_CONTACT
        if backend.message:  # a converged backend's note (e.g. a fallback it took)
            message = f"{message} ({backend.message})"
    return ContactSolution(
        pressure=p,
        displacement=u,
        final_gap=e,
        contact=contact,
        g0=float(backend.g0),
        force=force,
        max_penetration=penetration,
        max_contact_gap=contact_gap,
        max_complementarity=complementarity,
        status=status,
        message=message,
        iterations=int(backend.iterations),
        solve_time=float(solve_time),
        solver=solver,
        plastic=plastic,
        plastic_length=float(operator.cell_area * np.count_nonzero(plastic)),  # mm (areal: mm^2)
        max_plastic_interference=interference,
        hardness=None if hardness is None else float(hardness),
        traceback=backend.traceback,
    )


#: What a backend raising is taken as a bug in (``INTERNAL_ERROR``), not as bad input:
#: ParameterError (a documented refusal) is a ValueError too and is re-raised first.
BUG_EXCEPTIONS = (ArithmeticError, LookupError, ValueError, TypeError, AttributeError,
                  RuntimeError, AssertionError)


def run_backend(solve, gap: np.ndarray, **kwargs) -> BackendResult:
    """``solve(gap, **kwargs)``, with an unexpected exception turned into an
    ``INTERNAL_ERROR`` result (NaN pressure, the exception and its traceback kept) that
    :func:`check_solution` reports; a ``ParameterError`` (a documented refusal) propagates."""
    import traceback

    from roughcli.errors import ParameterError

    try:
        return solve(gap, **kwargs)
    except ParameterError:
        raise
    except BUG_EXCEPTIONS as exc:
        return BackendResult(np.full_like(gap, np.nan), np.nan, False, 0,
                             f"{type(exc).__name__}: {exc}", internal=True,
                             traceback=traceback.format_exc())


def pcg(matvec, residual, x, r, tol_abs, maxit):
    """Preconditioned conjugate gradients with guarded recurrences.

    Parameters
    ----------
    matvec : callable
        v -> A v for the symmetric positive definite A.
    residual : callable
        r -> (e, z, aux): the residual to test (r itself, or its projection under a
        constraint), the preconditioned residual z = M e and any by-product (returned).
    x : ndarray
        Start; updated in place.
    r : ndarray
        A x - b at the start; updated in place.
    tol_abs : float
        Stop when max |e| <= tol_abs.
    maxit : int
        Step limit (the caller tests the answer with a fresh residual).

    Returns
    -------
    x, aux

    Raises
    ------
    SolverBreakdown
        d'Ad <= 0 (A not positive definite on the iterate's space) or e'z <= 0 while
        e is not yet converged (M not positive definite): the recurrence would divide by
        zero or go uphill, so the step is refused instead.
    """
    e, z, aux = residual(r)
    rz = float(e @ z)
    d = -z
    for _ in range(maxit):
        if np.max(np.abs(e)) <= tol_abs:
            break
        if not rz > 0:
            raise SolverBreakdown(
                f"PCG breakdown: r'z = {rz:.3g} with the residual {np.max(np.abs(e)):.3g} "
                f"still above {tol_abs:.3g}: the preconditioner is not positive definite")
        kd = matvec(d)
        dkd = float(d @ kd)
        if not dkd > 0:
            raise SolverBreakdown(
                f"PCG breakdown: d'Kd = {dkd:.3g} <= 0: the reduced influence matrix is "
                f"not positive definite (sections: SPEC Sec. 4, section length vs 4 x "
                f"reference length)")
        alpha = rz / dkd
        x += alpha * d
        r += alpha * kd
        e, z, aux = residual(r)
        rz_new = float(e @ z)
        d = -z + (rz_new / rz) * d
        rz = rz_new
    return x, aux
