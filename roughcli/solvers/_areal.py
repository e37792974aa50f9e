"""Exact backend of the areal (2D) contact problem: Polonsky-Keer CG, then an active-set polish.

The problem (SPEC Sec. 9, 10) is the bounded linear complementarity problem on the map

    e = K p + g0 + gap,   0 <= p <= H,
    p = 0 => e >= 0,   0 < p < H => e = 0,   p = H => e <= 0,

(H = inf: the elastic problem), under displacement control (g0 given) or load control
(cell_area * sum(p) = F given, g0 unknown). K is applied by FFT only
(:class:`~roughcli.contact.areal.ArealOperator`), never as a matrix.

Stages
------
1. *Polonsky-Keer constrained conjugate gradients* (Polonsky & Keer 1999), one
   :class:`_PolonskyKeerRun`: CG on the free nodes (0 < p < H), projection onto [0, H],
   violating nodes let in by a steepest-descent step, conjugacy restarted when a set
   changes; under load control g0 is the mean gap on the free set and p is rescaled to
   the force. Accelerations that never change what is accepted: sparse displacement
   updates by kernel columns, a coarse-to-fine start (the 2h grid, recursively), a face
   Newton step by Cholesky of K_FF once the sets settle. Under load control with a cap,
   the approach g0 is searched by secant / regula falsi over displacement-controlled
   solves (:meth:`ArealBackend._load_by_approach`).
2. *Primal-dual active-set polish* (Hintermueller, Ito & Kunisch 2002), only when stage
   1 did not meet the tolerance and iterations are left: free pressures by PCG with K_FF
   applied by FFT and masking, preconditioned by E'|q|/4; load control by projected PCG.

The iteration limit ``max_iter`` bounds the whole solve on the map: it counts
Polonsky-Keer steps (over every inner solve of the load search under a cap) plus the
polish's set updates and conjugate-gradient steps, each about one FFT product on the
map; stage 1 hands over to the polish after ``_STALL`` steps without progress; the
coarse-grid starts run under the same limit on their own (4x smaller) grids. When it is
spent the answer is returned as not converged, with its message.

Exactness: p = 0 exactly off the contact set, p = H exactly on plastic nodes; converged
only when a gap computed afresh by FFT meets |e| <= tol * scale on free nodes,
e >= -tol * scale on zero nodes and e <= tol * scale on plastic ones (scale: the largest
initial interference). A breakdown of CG (d'Kd <= 0) raises
:class:`~roughcli.errors.SolverError`.

Memory: the map-sized float64 arrays of stage 1 are p, w = K p + gap, the search
direction t and K t (4 x 8 B per node), beside the operator's kernel and spectrum
(16 B per node) and one product's complex scratch (16 B per node); no other full-size
temporaries. Measurements, what was tried and the history: docs/solver.md, "Areal
solver".

References
----------
Polonsky, I. A., Keer, L. M. (1999). Wear 231(2), 206-219.
doi:10.1016/S0043-1648(99)00113-1
Hintermueller, M., Ito, K., Kunisch, K. (2002). SIAM J. Optim. 13(3), 865-888.
doi:10.1137/S1052623401383558
Gould, N. I. M., Hribar, M. E., Nocedal, J. (2001). SIAM J. Sci. Comput. 23(4),
1376-1395. doi:10.1137/S1064827598345667
Steinbach, O., Wendland, W. L. (1998). Adv. Comput. Math. 9, 191-216.
doi:10.1023/A:1018937506719
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..contact.areal import ArealOperator
from ..errors import ParameterError, SolverError
from ._common import BackendResult, pcg

__all__ = ["ArealBackend", "StageResult"]

_DEFAULT_MAX_ITER = 2000  # iterations of the whole solve on the map (see the docstring)
_PDAS_MAX = 50  # set updates of the polish; solves of the load search under a cap
_REFRESH = 50  # recompute K p by FFT at least every this many steps
_COARSE_MIN = 128  # coarse-to-fine start on maps with at least twice this many nodes a side
_COARSE_TOL = 1e-5  # relative gap tolerance of the coarse solves (a start only)
_DENSE_MAX = 5000  # face Newton step by Cholesky of K_FF for free sets up to this size
_DENSE_COST = 3000.0  # ... and m^3 <= this x N log2 N (Cholesky vs ~20 products, measured)
_DENSE_BYTES_PER_NODE = 16  # ... and its 8 m^2 bytes at most this per map node
_DENSE_BYTES_MIN = 32 * 2**20  # ... or this many bytes (small maps)
_SPARSE_MAX = 40  # at most this many column updates instead of one FFT product (measured)
_INNER_TOL = 1e-5  # loosest gap tolerance of the inner solves of load control under a cap
_STALL = 100  # stage 1 hands over to the polish after this many steps in which the fresh
#               residual did not fall below 0.9 x its best (a set flickering on marginal nodes)


@dataclass(frozen=True)
class StageResult:
    """What one stage of the areal solve hands back.

    pressure : ndarray, shape (ny, nx) [MPa]
    g0 : float [mm]            the approach used (given, or solved under load control)
    converged : bool           met the acceptance test on a fresh gap
    iterations : int           iterations of this stage on this grid (see ``max_iter``)
    message : str              what was not met, "" when converged
    """

    pressure: np.ndarray
    g0: float
    converged: bool
    iterations: int
    message: str = ""


def _scale(g: np.ndarray) -> float:
    """Largest interference max(-g) [mm], or the spread of g when nothing touches."""
    depth = float(np.max(-g))
    return depth if depth > 0 else max(float(np.max(g) - np.min(g)), np.finfo(float).tiny)


def _spent(max_iter: int, earlier: int = 0) -> str:
    """Why a stage stopped at the limit; ``earlier``: what the solve's earlier stages used
    of it (the limit bounds the whole solve, so a stage can stop after 0 steps)."""
    if earlier > 0:
        return (f"the whole solve's iteration limit max_iter = {max_iter} was reached: "
                f"{earlier} iterations went to its earlier stages")
    return f"the iteration limit max_iter = {max_iter} was reached"


class ArealBackend:
    """Exact areal contact solver on one map; trusts its (validated) inputs.

    Parameters
    ----------
    operator : ArealOperator
        K of the map.
    tol : float [1]
        Largest |gap| on free contact nodes, penetration elsewhere and opening gap on
        plastic nodes, relative to the interference scale.
    max_iter : int or None
        Limit on the iterations of the whole solve on the map (None: 2000): Polonsky-Keer
        steps plus the polish's set updates and conjugate-gradient steps (see the module
        docstring).
    """

    name = "areal"

    def __init__(self, operator: ArealOperator, *, tol: float, max_iter: int | None,
                 on_iteration=None):
        self.operator = operator
        # on_iteration(step, max_iter, worst / threshold): after each Polonsky-Keer step of
        # this grid (not the coarse starts), for a progress display; None: not called
        self.on_iteration = on_iteration
        self.tol = float(tol)
        self.max_iter = _DEFAULT_MAX_ITER if max_iter is None else int(max_iter)
        self.sparse_max = _SPARSE_MAX
        self.dense_max = _DENSE_MAX
        self.slope = None  # d(sum p)/d g0 of the last capped load-controlled solve
        self._factor = None  # (free set, Cholesky of K_FF) of the last face Newton step
        self.left = self.max_iter  # iterations left to the solve in progress

    # ------------------------------------------------------------------ public
    def solve(self, gap: np.ndarray, *, g0: float | None, force: float | None,
              hardness: float | None = None,
              initial_pressure: np.ndarray | None = None) -> BackendResult:
        """Solve the (bounded) LCP; see :meth:`_solve`. The cached dense factor of the
        face Newton steps (up to 200 MB) is released when it returns."""
        try:
            return self._solve(gap, g0=g0, force=force, hardness=hardness,
                               initial_pressure=initial_pressure)
        finally:
            self._factor = None

    def _solve(self, gap, *, g0, force, hardness, initial_pressure) -> BackendResult:
        """Solve the (bounded) LCP; ``gap`` [mm] of shape (ny, nx) without g0.

        ``initial_pressure`` [MPa] (e.g. the previous step of a sweep) seeds Polonsky-Keer
        instead of the coarse-to-fine start; it changes the steps taken, never the
        acceptance test, so the answer is the same to the tolerance. ``iterations`` of
        the result counts what ``max_iter`` bounds, so it never exceeds it.
        """
        op = self.operator
        gap = np.asarray(gap, dtype=float)
        h = math.inf if hardness is None else float(hardness)
        self.left = self.max_iter
        if force is None:
            if op.boundary == "periodic":
                raise ParameterError(
                    "the periodic areal operator has no mean mode, so `g0` does not "
                    "determine the pressure: use `force` (load control)")
            if float(np.max(-(g0 + gap))) <= 0:
                return BackendResult(np.zeros_like(gap), float(g0), True, 0)
            target = None
        else:
            if force == 0:
                return BackendResult(np.zeros_like(gap), float(np.max(-gap)), True, 0)
            target = float(force) / op.cell_area  # sum(p) [MPa]
            if target > h * gap.size * (1 + 1e-12):
                raise ParameterError(
                    f"`force` {force:.6g} N exceeds hardness x map area "
                    f"({h * op.area:.6g} N): the capped pressure cannot carry it; lower "
                    f"the force or raise `hardness`")
        start = None if initial_pressure is None else np.clip(initial_pressure, 0.0, h)
        if start is not None and not np.any(start > 0):
            start = None  # an empty start carries no information: the cold start
        if target is not None and math.isfinite(h):
            # Load control under a cap: the elastic answer gives the start, the bounded
            # active-set method (which keeps the force equation exactly) the answer.
            res = self._load_by_approach(gap, target, h, start)
            return BackendResult(res.pressure, res.g0, res.converged, self.used,
                                 res.message)
        first = self._polonsky_keer(gap, g0, target, h, start)
        if first.converged:
            return BackendResult(first.pressure, first.g0, True, self.used, "")
        if self.left <= 0:
            return BackendResult(first.pressure, first.g0, False, self.used, first.message)
        polish = self._pdas(gap, g0 if target is None else first.g0, target, h,
                            first.pressure)
        message = "" if polish.converged else (
            f"{first.message}; active-set polish: {polish.message}")
        return BackendResult(polish.pressure, polish.g0, polish.converged, self.used, message)

    @property
    def used(self) -> int:
        """Iterations the solve in progress has used (at most ``max_iter``)."""
        return self.max_iter - self.left

    # ------------------------------------------------------------------ checks
    def _residuals(self, p, w, g0, h):
        """(free |e|, penetration of zero nodes, opening of plastic nodes) [mm], e = w + g0.

        Reductions with ``where=`` masks: no full-size temporary beyond the masks.
        """
        free = (p > 0) & (p < h)
        zero = p == 0
        plastic = p == h
        r_free = r_zero = r_plastic = 0.0
        if free.any():
            r_free = max(float(np.max(w, where=free, initial=-math.inf)) + g0,
                         -(float(np.min(w, where=free, initial=math.inf)) + g0))
        if zero.any():
            r_zero = max(0.0, -(float(np.min(w, where=zero, initial=math.inf)) + g0))
        if plastic.any():
            r_plastic = max(0.0, float(np.max(w, where=plastic, initial=-math.inf)) + g0)
        return r_free, r_zero, r_plastic

    def _accept(self, p, w, g0, h, target, scale):
        """Contract test on w = K p + gap computed afresh: (passed, worst residual, threshold).

        ``scale`` [mm] is the interference scale of g0 + gap. Under load control
        (``target`` = F / cell_area) sum(p) must also match it to ``tol`` relative.
        """
        thr = self.tol * scale
        worst = max(self._residuals(p, w, g0, h))
        force_ok = target is None or abs(float(p.sum()) - target) <= self.tol * target
        return worst <= thr and force_ok, worst, thr

    # ------------------------------------------------------------------ stage 1
    def _load_by_approach(self, gap, target, h, p_warm=None) -> StageResult:
        """Load control under a cap: the approach g0 that carries the force.

        sum(p(g0)) is continuous, piecewise linear and non-increasing in g0; each
        evaluation is a bounded displacement-controlled solve (sharing the solve's
        ``max_iter``), warm-started from the previous answers extrapolated to the new g0
        (the free pressures move linearly with g0 while the sets stay). g0 is updated by
        the secant through the last two evaluations (the first slope: the coarse grid's,
        scaled by the node count), safeguarded by the bracket [g0 with every node
        plastic, g0 with no contact] (a step leaving it, or one that fails to shrink it,
        falls back to regula falsi), to ``tol`` relative in the force. The start comes
        from the capped problem on the 2h grid (:meth:`_coarse_solve`), on small maps (or
        from a warm start ``p_warm``) from the elastic answer, clipped. While the force is
        far off, the inner solves stop at a looser gap tolerance (the gap error that moves
        the force by a tenth of its error, at most ``_INNER_TOL``, never below ``tol``);
        the answer returned always comes from a solve at ``tol``.
        """
        op = self.operator
        ones = np.full(gap.shape, h)
        lo = -float(np.max(op.matvec(ones) + gap))  # every node plastic: force H x area
        del ones
        hi = float(np.max(-gap))  # nothing touches
        f_lo, f_hi = float(gap.size * h) - target, -target
        coarse = self._coarse_solve(gap, None, target, h) if p_warm is None else None
        if coarse is not None:
            p_start, g0, slope = coarse
        else:
            elastic = self._polonsky_keer(gap, None, target, math.inf, p_warm)
            if not elastic.converged and self.left <= 0:
                return StageResult(np.minimum(elastic.pressure, h), elastic.g0, False,
                                   elastic.iterations, f"elastic start: {elastic.message}")
            p_start, g0, slope = np.minimum(elastic.pressure, h), elastic.g0, None
        g0 = min(max(g0, lo), hi)
        tol, inner_tol = self.tol, _INNER_TOL
        prev = None  # (g0, f, p) of the previous evaluation
        f = math.inf
        p = p_start
        try:
            for _update in range(1, _PDAS_MAX + 1):
                self.tol = max(tol, inner_tol)
                res = self._polonsky_keer(gap, g0, None, h, p_start)
                p = res.pressure
                if not res.converged:
                    return StageResult(p, g0, False, self.used,
                                       f"at g0 = {g0:.6g} mm: {res.message}")
                f = float(p.sum()) - target
                if abs(f) <= 0.5 * tol * target:
                    if self.tol <= tol:
                        self.slope = slope
                        return StageResult(p, g0, True, self.used)
                    inner_tol, p_start = tol, p  # right g0, loose answer: tighten only
                    continue
                if f > 0:  # too much force: g0 larger
                    lo, f_lo = g0, f
                else:
                    hi, f_hi = g0, f
                if (prev is not None and prev[0] != g0 and prev[1] != f
                        and abs(f - prev[1]) > 1e-6 * target):
                    # a secant through points the inner tolerance cannot blur; closer in,
                    # the last slope is kept (the sets, hence the slope, hardly change)
                    slope = (f - prev[1]) / (g0 - prev[0])
                g_new = g0 - f / slope if slope is not None and slope < 0 else math.nan
                width = hi - lo
                if not lo < g_new < hi or (prev is not None and abs(g_new - g0) > 0.5 * width):
                    g_new = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)  # regula falsi
                p_next = p
                if prev is not None and prev[0] != g0:  # extrapolate the pressures to g_new
                    p_next = np.clip(p + (g_new - g0) / (g0 - prev[0]) * (p - prev[2]), 0.0, h)
                prev = (g0, f, p)
                # a gap error d on the free nodes moves the force by about |slope| d: keep
                # it a tenth of the force error (relative to the interference scale)
                depth = float(np.max(-gap)) - g_new
                inner_tol = (min(_INNER_TOL, 0.1 * abs(f) / (-slope * depth))
                             if slope is not None and slope < 0 and depth > 0 else tol)
                g0, p_start = g_new, p_next
        finally:
            self.tol = tol
        return StageResult(p, g0, False, self.used,
                           f"the approach for the force was not found in {_PDAS_MAX} "
                           f"solves (force off by {f * op.cell_area:.3g} N)")

    def _face_newton(self, fi, ef, load, missing):
        """Step on the free nodes to the minimiser on the current face (sets kept).

        Solves K_FF d = -e_F (displacement control) or K_FF d + c 1 = -e_F with
        1'd = ``missing`` (load control; c shifts g0), by Cholesky of the dense K_FF
        (:meth:`ArealOperator.block`), kept for the next call on the same free set (the
        solves of capped load control meet the same faces). ``ef`` [mm] is the gap on
        the free nodes.
        """
        cached = self._factor
        if cached is not None and np.array_equal(cached[0], fi):
            factor = cached[1]  # the same free set as the last face (an outer loop's solve)
        else:
            self._factor = cached = None  # one dense block in memory at a time
            kff = self.operator.block(fi)
            try:
                factor = scipy.linalg.cho_factor(kff, lower=True, overwrite_a=True,
                                                 check_finite=False)
            except np.linalg.LinAlgError as exc:
                raise SolverError(f"Cholesky of K on {fi.size} free nodes failed ({exc}): "
                                  f"K should be positive definite") from exc
            self._factor = (fi.copy(), factor)
        a = scipy.linalg.cho_solve(factor, ef, check_finite=False)
        if not load:
            return -a
        b = scipy.linalg.cho_solve(factor, np.ones(fi.size), check_finite=False)
        c = -(missing + float(a.sum())) / float(b.sum())
        return -(a + c * b)

    def _coarse_start(self, gap, g0, target, h):
        """Start for a cold Polonsky-Keer solve: the answer on the 2h grid, or None.

        Every second node in x and y, Love's kernel rebuilt for 2 dx x 2 dy, the same
        g0 or mean pressure, solved (recursively, down to ``_COARSE_MIN`` nodes a side) to
        the looser tolerance ``_COARSE_TOL`` under the same ``max_iter`` on its grid; its
        pressure is spread over the 2 x 2 fine cells it stands for. Only a start: the
        fine solve and its acceptance test are unchanged, so a poor start costs steps,
        never accuracy.
        """
        coarse = self._coarse_solve(gap, g0, target, h)
        return None if coarse is None else coarse[0]

    def _coarse_solve(self, gap, g0, target, h):
        """(fine start p, coarse g0 [mm], slope) of the 2h-grid problem, or None.

        See :meth:`_coarse_start`; ``slope`` is d(sum p)/d g0 [MPa/mm] of the capped
        load-controlled coarse solve scaled to this grid's node count (None otherwise).
        The fine start is a new (ny, nx) array, filled without temporaries.
        """
        op = self.operator
        if min(op.nx, op.ny) < 2 * _COARSE_MIN:
            return None
        gc = np.ascontiguousarray(gap[::2, ::2])
        nyc, nxc = gc.shape
        opc = ArealOperator(nxc, nyc, 2 * op.dx, 2 * op.dy, op.contact_modulus, op.boundary)
        sub = ArealBackend(opc, tol=max(self.tol, _COARSE_TOL), max_iter=self.max_iter)
        sub.sparse_max, sub.dense_max = self.sparse_max, self.dense_max
        force = None if target is None else target * gc.size / gap.size * opc.cell_area
        res = sub.solve(gc, g0=g0, force=force, hardness=None if math.isinf(h) else h)
        del opc, gc
        pc = np.asarray(res.pressure)
        if not np.any(pc > 0):  # nothing touches on the coarse grid: no information
            return None
        slope = sub.slope * gap.size / nxc / nyc if sub.slope is not None else None
        fine = np.empty(op.shape)
        for oy in (0, 1):
            for ox in (0, 1):
                view = fine[oy::2, ox::2]
                view[...] = pc[: view.shape[0], : view.shape[1]]
        return fine, float(res.g0), slope

    def _polonsky_keer(self, gap, g0, target, h, p_start=None) -> StageResult:
        """Polonsky-Keer CG from ``p_start`` (None: the coarse-to-fine or a flat start).

        Runs one :class:`_PolonskyKeerRun` on the iterations left to the solve; the
        iterations of the result are this grid's only.
        """
        gapf = gap.ravel()
        n = gap.size
        load = target is not None
        if p_start is None:
            p = self._coarse_start(gap, g0, target, h)  # a new array, owned here
            p = None if p is None else p.ravel()
        else:
            p = np.array(p_start, dtype=float).ravel()  # the caller keeps its own
        if p is not None:
            if load:
                p = _rescale(p, target, h)
        elif load:
            p = np.full(n, min(target / n, h))
        else:
            p = np.clip(-(g0 + gapf) / self.operator.diagonal, 0.0, h)
        return _PolonskyKeerRun(self, gap, g0, target, h, p).run()

    # ------------------------------------------------------------------ stage 2
    def _pdas(self, gap, g0, target, h, p) -> StageResult:
        """Primal-dual active-set polish from ``p`` on the iterations left to the solve."""
        op = self.operator
        k00 = op.diagonal
        g0 = float(g0)
        e = op.matvec(p) + g0 + gap
        seen: set[bytes] = set()
        worst = thr = math.inf
        start = self.used
        for update in range(1, _PDAS_MAX + 1):
            if self.left <= 0:
                return StageResult(p, g0, False, self.used - start, (
                    f"stopped after {update - 1} set updates ({_spent(self.max_iter, start)}) "
                    f"with a residual gap of {worst:.3g} mm above the tolerance "
                    f"{thr:.3g} mm"))
            self.left -= 1  # a set update counts one, each of its CG steps one more
            trial = p - e / k00
            zero = trial <= 0
            plastic = trial >= h
            free = ~zero & ~plastic
            key = np.packbits(np.concatenate([free.ravel(), plastic.ravel()])).tobytes()
            if key in seen:  # a cycle: change only the larger half of the violations
                old_free, old_plastic = (p > 0) & (p < h), p == h
                viol = np.abs(np.where(free != old_free, trial, 0.0))
                big = viol >= 0.5 * viol.max()
                free = np.where(big, free, old_free)
                plastic = np.where(big, plastic, old_plastic) & ~free
                zero = ~free & ~plastic
                key = np.packbits(np.concatenate([free.ravel(), plastic.ravel()])).tobytes()
            seen.add(key)
            del trial
            base = np.where(plastic, h, 0.0)
            p, g0 = self._reduced_solve(gap, g0, target, h, free, plastic, base, p)
            e = op.matvec(p) + g0 + gap
            thr = self.tol * _scale(g0 + gap)
            worst = max(self._residuals(p, e, 0.0, h))
            bad = np.any(p[free] < 0) or np.any(p[free] > h)
            p = np.clip(p, 0.0, h)  # exact bounds; a violated bound changes the set next
            if not bad:
                ok, worst, thr = self._accept(p, op.matvec(p) + gap, g0, h, target,
                                              _scale(g0 + gap))
                if ok:
                    return StageResult(p, g0, True, self.used - start)
        return StageResult(p, g0, False, self.used - start, (
            f"stopped after {_PDAS_MAX} set updates with a residual gap of {worst:.3g} mm "
            f"above the tolerance {thr:.3g} mm; raise --max-iter or --tol (solver.max_iter, "
            f"solver.tol)"))

    def _reduced_solve(self, gap, g0, target, h, free, plastic, base, p0):
        """Projected PCG for p_F with p = base off F; returns (p, g0).

        Each PCG step (one product K_FF v) takes one of the iterations left to the solve;
        the PCG stops when they are spent.
        """
        op = self.operator
        load = target is not None
        p = base.copy()
        m = int(np.count_nonzero(free))
        if m == 0:
            if load:
                g0 = _plastic_g0(base, op.matvec(base) + gap, h)
            return p, g0
        rhs_shift = op.matvec(base)[free] + gap[free]  # K p_P + gap on F
        full = np.zeros(gap.shape)

        def kff(v):
            self.left -= 1
            full[:] = 0.0
            full[free] = v
            return op.matvec(full)[free]

        def mff(v):
            full[:] = 0.0
            full[free] = v
            return op.preconditioner(full)[free]

        x = np.clip(p0[free], 0.0, None) if p0 is not None else np.zeros(m)
        if load:
            want = target - h * np.count_nonzero(plastic) if math.isfinite(h) else target
            s = float(x.sum())
            x = x * (want / s) if s > 0 else np.full(m, want / m)
        scale = _scale(g0 + gap)
        tol_abs = 0.3 * self.tol * scale
        maxit = max(0, min(100 + 10 * int(math.sqrt(m)), self.left))
        if not load:
            r = kff(x) + g0 + rhs_shift
            self.left += 1  # the residual's product is not a PCG step
            x, _ = pcg(kff, lambda res: (res, mff(res), None), x, r, tol_abs, maxit)
            p[free] = x
            return p, g0
        ones_m = mff(np.ones(m))
        one_m_one = float(ones_m.sum())

        def project(res):  # onto sum(p_F) = want; the shift it removes is -g0
            shift = float(res.mean())
            rs = res - shift
            ms = mff(rs)
            c = float(ms.sum()) / one_m_one
            return rs - c, ms - c * ones_m, shift + c

        r = kff(x) + rhs_shift
        self.left += 1  # the residual's product is not a PCG step
        x, c = pcg(kff, project, x, r, tol_abs, maxit)
        p[free] = x
        return p, -c


class _PolonskyKeerRun:
    """One Polonsky-Keer solve on flat views: its state and its named steps.

    Map-sized arrays (float64): ``p``, ``w`` = K p + gap (kept up to date by sparse
    column updates between fresh FFT products), the search direction ``t`` (zero off
    the free set) and ``r`` = K t; everything else lives on index sets. Each step takes
    one of the backend's iterations left (:attr:`ArealBackend.left`).
    """

    def __init__(self, backend: ArealBackend, gap, g0, target, h, p):
        op = backend.operator
        self.backend, self.op = backend, op
        self.shape = gap.shape
        self.gapf = gap.ravel()
        self.target, self.h = target, h
        self.load = target is not None
        self.capped = math.isfinite(h)
        self.k00 = op.diagonal
        n = gap.size
        self.p = p
        self.w = np.empty(n)
        self.t = np.zeros(n)
        self.r = np.empty(n)
        self.fi_prev = np.zeros(0, dtype=np.intp)
        self.g_old, self.delta = 1.0, 0.0
        self.since_refresh, self.fresh = 0, True
        self.worst = self.thr = math.inf
        self.g0 = g0
        self.stable = False  # the last step changed no set: try the face Newton step
        self.newton_set = None
        self.dense_max = min(backend.dense_max,
                             int((_DENSE_COST * n * math.log2(max(n, 2))) ** (1 / 3)),
                             math.isqrt(max(_DENSE_BYTES_PER_NODE * n, _DENSE_BYTES_MIN) // 8))
        gmin, gmax = float(self.gapf.min()), float(self.gapf.max())
        self.depth, self.spread = -gmin, gmax - gmin
        self.sup = np.flatnonzero(p)  # nodes with p > 0
        self.refresh()

    # ------------------------------------------------------------------ pieces
    def refresh(self) -> None:
        """w = K p + gap by a fresh FFT product (drift-free, for the acceptance test)."""
        self.op.matvec(self.p.reshape(self.shape), out=self.w.reshape(self.shape))
        self.w += self.gapf
        self.fresh, self.since_refresh = True, 0

    def threshold(self) -> float:
        """tol x the interference scale of g0 + gap, without a pass over the map."""
        depth = self.depth - self.g0
        return self.backend.tol * (depth if depth > 0
                                   else max(self.spread, np.finfo(float).tiny))

    def sets(self):
        """(free nodes, plastic nodes, gap on the free nodes, penetrating zero nodes).

        Under load control g0 is set here: minus the mean of w on the free set.
        """
        p, w, sup = self.p, self.w, self.sup
        if self.capped:
            below = p[sup] < self.h
            fi, pl = sup[below], sup[~below]
        else:
            fi, pl = sup, sup[:0]
        wf = w[fi]
        if self.load:
            if fi.size:
                self.g0 = -float(wf.mean())
            else:  # every loaded node plastic: any g0 between the bounds; the midpoint
                self.g0 = _plastic_g0(p, w, self.h)
        ef = wf + self.g0
        cand = np.flatnonzero(w < -self.g0)  # zero nodes that penetrate
        cand = cand[p[cand] == 0]
        return fi, pl, ef, cand

    def accept(self) -> bool:
        """The contract test on the fresh w (sets ``worst`` and ``thr``)."""
        ok, self.worst, self.thr = self.backend._accept(
            self.p, self.w, self.g0, self.h, self.target, self.threshold() / self.backend.tol)
        return ok

    def estimate(self, pl, ef, cand) -> None:
        """``worst`` from the updated w, on the index sets only (no pass over the map)."""
        w, g0 = self.w, self.g0
        self.thr = self.threshold()
        self.worst = max(float(np.max(np.abs(ef))) if ef.size else 0.0,
                         -float(w[cand].min()) - g0 if cand.size else 0.0,
                         float(w[pl].max()) + g0 if pl.size else 0.0)

    def release(self, viol) -> None:
        """Nothing free to move: let the violating nodes in by one projected
        steepest-descent step with the exact line search.

        The local step -e / K_00 of every violating node at once overshoots by the sum of
        their interactions (the 3D kernel's off-diagonal mass dwarfs K_00): a capped,
        displacement-controlled sphere flipped between all nodes plastic and no contact
        until the iterations ran out (tests/test_hardness.py).
        """
        p, w = self.p, self.w
        d = np.zeros(p.size)
        d[viol] = -(w[viol] + self.g0)
        kd = self.op.matvec(d.reshape(self.shape)).ravel()
        curv = float(d @ kd)
        alpha = float(d @ d) / curv if curv > 0 else 1.0 / self.k00
        p[viol] = np.clip(p[viol] + alpha * d[viol], 0.0, self.h)
        if self.load:
            self.p = p = _rescale(p, self.target, self.h)
        self.sup = np.flatnonzero(p)
        self.delta = 0.0
        self.refresh()

    def newton(self, fi, ef) -> None:
        """One face Newton step (:meth:`ArealBackend._face_newton`), stopped at a bound."""
        p, h = self.p, self.h
        self.newton_set = (fi.size, int(fi.sum()))
        missing = self.target - float(p[self.sup].sum()) if self.load else 0.0
        step_f = self.backend._face_newton(fi, ef, self.load, missing)
        pf = p[fi]
        alpha, block = 1.0, None
        low = step_f < 0
        ratio = np.full(fi.size, np.inf)
        ratio[low] = pf[low] / -step_f[low]
        if self.capped:
            high = step_f > 0
            ratio[high] = (h - pf[high]) / step_f[high]
        j = int(np.argmin(ratio))
        if ratio[j] < 1.0:
            alpha, block = float(ratio[j]), j
        pf = np.clip(pf + alpha * step_f, 0.0, h)
        if block is not None:  # the node that stopped the step reaches its bound
            pf[block] = 0.0 if step_f[block] < 0 else h
        p[fi] = pf
        self.sup = self.sup[p[self.sup] > 0]
        if self.load:
            self.p = _rescale(p, self.target, h)
        self.refresh()
        self.delta, self.g_old, self.stable = 0.0, 1.0, False

    def cg_step(self, fi, pl, ef, cand, open_pl, step) -> None:
        """One projected CG step along t (with the entering nodes' steepest descent)."""
        op, p, w, t, h = self.op, self.p, self.w, self.t, self.h
        g_new = float(ef @ ef)
        tf = ef + (self.delta * g_new / self.g_old) * t[fi]
        self.g_old = g_new
        t[self.fi_prev] = 0.0
        t[fi] = tf
        self.fi_prev = fi
        r = op.matvec(t.reshape(self.shape), out=self.r.reshape(self.shape)).ravel()
        rf = r[fi]
        if self.load:
            rf = rf - rf.mean()
        denom = float(rf @ tf)
        if not denom > 0:
            if self.delta == 0.0:
                raise SolverError(
                    f"Polonsky-Keer breakdown at step {step}: curvature t'Kt = "
                    f"{denom:.3g} <= 0 (K should be positive definite)")
            self.delta = 0.0  # restart along the steepest descent, which has t'Kt > 0
            self.g_old = 1.0
            return
        tau = float(ef @ tf) / denom
        trial = p[fi] - tau * tf
        new = np.clip(trial, 0.0, h)
        clipped = new != trial
        # the step's correction to p - tau t: clipped free nodes and the nodes let in
        fix_idx = [fi[clipped]]
        fix_val = [(new - trial)[clipped]]
        p[fi] = new
        enter = np.concatenate([cand, open_pl])
        if enter.size:
            old = p[enter]
            p[enter] = np.clip(old - tau * (w[enter] + self.g0), 0.0, h)
            fix_idx.append(enter)
            fix_val.append(p[enter] - old)
        # elastic: the next direction stays conjugate to this one even when nodes entered
        # (the original method restarts along the steepest descent then): the line search
        # is exact along any direction, and on the liner map's 702^2 sweep it takes 13 %
        # fewer steps warm and 16 % fewer cold (docs/solver.md, "Areal solver"); under a
        # cap the restart stays (kept, the inner solves of a capped load search on
        # bench_areal.py's 702^2 map at 100 MPa, H = 3000 MPa, stopped converging)
        self.delta = 0.0 if enter.size and self.capped else 1.0
        self.stable = not enter.size and not clipped.any()
        fix_idx = np.concatenate(fix_idx)
        fix_val = np.concatenate(fix_val)
        if self.capped:
            sup = np.concatenate([fi[new > 0], pl, cand[p[cand] > 0]])
            if open_pl.size:
                sup = sup[p[sup] > 0]
        else:
            sup = np.concatenate([fi[new > 0], cand[p[cand] > 0]])
        alpha = 1.0
        if self.load:
            if self.capped:
                self.p = p = _rescale(p, self.target, h)
                sup = np.flatnonzero(p)
                fix_idx = None  # the capped rescale is not a multiple: recompute
            else:
                s = float(p[sup].sum())
                alpha = self.target / s if s > 0 else 1.0
                p[sup] *= alpha
        self.sup = sup
        if fix_idx is not None and fix_idx.size <= self.backend.sparse_max:
            r *= tau
            w -= r  # w - tau K t, then the columns of the corrections
            if fix_idx.size:
                op.add_columns(w.reshape(self.shape), fix_idx, fix_val)
            if alpha != 1.0:  # K (alpha p) + gap
                w -= self.gapf
                w *= alpha
                w += self.gapf
            self.fresh = False
            self.since_refresh += 1
        else:
            self.refresh()

    # ------------------------------------------------------------------ the loop
    def run(self) -> StageResult:
        """Iterate until the acceptance test passes or the iterations are spent."""
        backend = self.backend
        steps = 0
        stuck = stalled = False
        best, best_step = math.inf, 0
        while True:
            fi, pl, ef, cand = self.sets()
            if self.fresh:
                if self.accept():
                    return StageResult(self.p.reshape(self.shape), self.g0, True, steps)
                if self.worst < 0.9 * best:
                    best, best_step = self.worst, steps
                elif steps - best_step >= _STALL:
                    stalled = True
                    break
            else:
                self.estimate(pl, ef, cand)
                if self.worst <= self.thr or self.since_refresh >= _REFRESH:
                    self.refresh()
                    continue
            if backend.left <= 0:
                break
            if backend.on_iteration is not None:  # progress: the step and its residual
                backend.on_iteration(backend.used, backend.max_iter,
                                     self.worst / self.thr if self.thr > 0 else math.inf)
            open_pl = pl[self.w[pl] + self.g0 > 0] if pl.size else pl
            if not fi.size:
                viol = np.concatenate([cand, open_pl])
                if not viol.size:
                    stuck = True
                    break
                backend.left -= 1
                steps += 1
                self.release(viol)
                continue
            backend.left -= 1
            steps += 1
            if (self.stable and 0 < fi.size <= self.dense_max
                    and (fi.size, int(fi.sum())) != self.newton_set):
                self.newton(fi, ef)
            else:
                self.cg_step(fi, pl, ef, cand, open_pl, steps)
        if not self.fresh:  # the last steps' answer, tested on a fresh gap
            self.refresh()
            self.sets()
            if self.accept():
                return StageResult(self.p.reshape(self.shape), self.g0, True, steps)
        why = ("no node can move" if stuck else
               f"no progress in {_STALL} steps" if stalled else _spent(backend.max_iter, backend.used - steps))
        msg = (f"Polonsky-Keer stopped after {steps} steps ({why}) with a residual gap of "
               f"{self.worst:.3g} mm above the tolerance {self.thr:.3g} mm")
        return StageResult(self.p.reshape(self.shape), float(self.g0), False, steps, msg)


def _rescale(p, target, h):
    """Scale the free pressures so that sum(p) = target, keeping 0 <= p <= h."""
    for _ in range(50):
        plastic = p >= h
        free = (p > 0) & ~plastic
        want = target - (h * np.count_nonzero(plastic) if math.isfinite(h) else 0.0)
        s = float(p[free].sum())
        if s <= 0 or want <= 0:
            break
        p = np.where(free, p * (want / s), p)
        if not np.any(p > h):
            return p
        p = np.minimum(p, h)
    return p


def _plastic_g0(p, e_without_g0, h):
    """g0 when no node is free: midway in the interval that keeps every node admissible."""
    plastic = p == h
    zero = ~plastic
    hi = -float(np.max(e_without_g0[plastic])) if plastic.any() else math.inf  # e_P <= 0
    lo = -float(np.min(e_without_g0[zero])) if zero.any() else -math.inf  # e_0 >= 0
    if math.isinf(hi):
        return lo
    if math.isinf(lo):
        return hi
    return 0.5 * (lo + hi)
