"""Exact backend of the areal (2D) contact problem: Polonsky-Keer CG, then an active-set polish.

The problem (SPEC Sec. 9, 10) is the bounded linear complementarity problem on the map

    e = K p + g0 + gap,   0 <= p <= H,
    p = 0 => e >= 0,   0 < p < H => e = 0,   p = H => e <= 0,

(H = inf: the elastic problem), under displacement control (g0 given) or load control
(cell_area * sum(p) = F given, g0 unknown). K is applied by FFT only
(:class:`~roughcli.contact.areal.ArealOperator`), never as a matrix.

Algorithm
---------
*Stage 1, Polonsky-Keer constrained conjugate gradients* (Polonsky & Keer 1999, the method
of Tamaas and ContactMechanics). CG on the nodes that carry a free pressure (0 < p < H);
each step projects p onto [0, H], lets penetrating nodes in (and plastic nodes with an
opening gap out) by a steepest-descent step, restarting the conjugacy when the set
changes. Under load control the gap is measured from its mean on the free set (that
mean is -g0) and p is rescaled to the force after each step. The step works on the
index set of the loaded nodes (a fraction of a percent to a few percent of the map) and
costs one FFT product (K t) plus a few passes over the map; three accelerations, none of
which changes what is accepted:

- *Sparse displacement update.* After the step p_new = p - tau t + c, where the
  correction c is nonzero only on the clipped and entering nodes; u = K p is updated as
  u - tau K t + sum_j c_j K(:, j), the columns taken from the lag kernel
  (:meth:`~roughcli.contact.areal.ArealOperator.add_columns`, O(N) each), while at most
  ``_SPARSE_MAX`` nodes changed (one column costs about 1/40 of a product, measured at
  702^2), else by a fresh FFT product.
- *Coarse-to-fine start.* A cold solve on a map of at least 2 x ``_COARSE_MIN`` nodes a
  side starts from the answer on the 2h grid (every second node, Love's kernel rebuilt
  for 2 dx x 2 dy, the same g0 or mean pressure; recursive), spread over the 2 x 2 cells.
- *Face Newton step.* Once a step changed no set and the free set has at most
  ``_DENSE_MAX`` nodes, the minimiser on the current face is computed directly:
  K_FF d = -e_F (with the force equation under load control) by Cholesky of the dense
  K_FF gathered from the kernel (:meth:`~roughcli.contact.areal.ArealOperator.block`),
  stepped as far as the bounds allow. This replaces the CG tail on a settled set (22 of
  the 36 steps at 702^2, 10 MPa).

The displacement is recomputed by FFT at least every ``_REFRESH`` steps and before every
acceptance test, so drift of the updates never reaches the answer.

*Stage 2, primal-dual active set polish* (Hintermueller, Ito & Kunisch 2002), only when
stage 1 did not meet the tolerance within its budget (a set that flickers on marginal
nodes): three sets zero / free / plastic from p - e / K_ii, the free pressures solved
from K_FF p_F = -(g0 + gap + K p_P)_F by conjugate gradients with K_FF applied by FFT and
masking, preconditioned by the inverse symbol E'|q|/4 (Steinbach & Wendland 1998); load
control keeps the force equation exactly by projected PCG (Gould, Hribar & Nocedal
2001) with g0 its multiplier.

Exactness and honesty: p = 0 exactly off the contact set (projection, not a threshold),
p = H exactly on plastic nodes, and the answer is claimed converged only when a gap
computed afresh by FFT meets |e| <= tol * scale on free nodes, e >= -tol * scale on
zero nodes and e <= tol * scale on plastic ones (scale: the largest initial
interference, as in :func:`._common.interference_scale`). Otherwise ``converged=False``
with a message naming what was not met. A breakdown of CG (a non-positive curvature
d^T K d, which K positive definite excludes up to round-off) raises
:class:`~roughcli.errors.SolverError`.

References
----------
Polonsky, I. A., Keer, L. M. (1999). A numerical method for solving rough contact
problems based on the multi-level multi-summation and conjugate gradient techniques.
Wear 231(2), 206-219. doi:10.1016/S0043-1648(99)00113-1
Hintermueller, M., Ito, K., Kunisch, K. (2002). The primal-dual active set strategy as a
semismooth Newton method. SIAM J. Optim. 13(3), 865-888. doi:10.1137/S1052623401383558
Gould, N. I. M., Hribar, M. E., Nocedal, J. (2001). SIAM J. Sci. Comput. 23(4),
1376-1395. doi:10.1137/S1064827598345667
Steinbach, O., Wendland, W. L. (1998). Adv. Comput. Math. 9, 191-216.
doi:10.1023/A:1018937506719
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..contact.areal import ArealOperator
from ..errors import ParameterError, SolverError
from ._common import BackendResult, pcg

__all__ = ["ArealBackend"]

_DEFAULT_MAX_ITER = 2000  # Polonsky-Keer steps
_PDAS_MAX = 50  # set updates of the polish
_REFRESH = 50  # recompute K p by FFT at least every this many steps
_COARSE_MIN = 128  # coarse-to-fine start on maps with at least twice this many nodes a side
_COARSE_TOL = 1e-5  # relative gap tolerance of the coarse solves (a start only)
_DENSE_MAX = 5000  # face Newton step by Cholesky of K_FF for free sets up to this size
_DENSE_COST = 3000.0  # ... and m^3 <= this x N log2 N (Cholesky vs ~20 products, measured)
_SPARSE_MAX = 40  # at most this many column updates instead of one FFT product (measured)
_INNER_TOL = 1e-5  # loosest gap tolerance of the inner solves of load control under a cap


def _scale(g: np.ndarray) -> float:
    """Largest interference max(-g) [mm], or the spread of g when nothing touches."""
    depth = float(np.max(-g))
    return depth if depth > 0 else max(float(np.max(g) - np.min(g)), np.finfo(float).tiny)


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
        Limit on Polonsky-Keer steps (None: 2000); the polish has its own limit of 50
        set updates.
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

    # ------------------------------------------------------------------ public
    def solve(self, gap: np.ndarray, *, g0: float | None, force: float | None,
              hardness: float | None = None,
              initial_pressure: np.ndarray | None = None) -> BackendResult:
        """Solve the (bounded) LCP; ``gap`` [mm] of shape (ny, nx) without g0.

        ``initial_pressure`` [MPa] (e.g. the previous step of a sweep) seeds Polonsky-Keer
        instead of the coarse-to-fine start; it changes the steps taken, never the
        acceptance test, so the answer is the same to the tolerance.
        """
        op = self.operator
        gap = np.asarray(gap, dtype=float)
        h = math.inf if hardness is None else float(hardness)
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
            return self._load_by_approach(gap, target, h, start)
        else:
            p, g0_out, ok, steps, msg = self._polonsky_keer(gap, g0, target, h, start)
            if ok:
                return BackendResult(p, g0_out, True, steps, "")
        p, g0_out, ok, updates, msg2 = self._pdas(gap, g0 if target is None else g0_out,
                                                  target, h, p)
        message = "" if ok else f"{msg}; active-set polish: {msg2}"
        return BackendResult(p, g0_out, ok, steps + updates, message)

    # ------------------------------------------------------------------ checks
    def _residuals(self, p, e, h):
        """(free |e|, penetration of zero nodes, opening of plastic nodes) [mm]."""
        free = (p > 0) & (p < h)
        zero = p == 0
        plastic = p == h
        r_free = float(np.max(np.abs(e[free]))) if free.any() else 0.0
        r_zero = float(max(0.0, -np.min(e[zero]))) if zero.any() else 0.0
        r_plastic = float(max(0.0, np.max(e[plastic]))) if plastic.any() else 0.0
        return r_free, r_zero, r_plastic

    def _accept(self, p, u, gap, g0, h, target):
        """Contract test on a gap computed afresh: (passed, worst residual, threshold).

        Under load control (``target`` = F / cell_area) sum(p) must also match it to
        ``tol`` relative.
        """
        e = u + g0 + gap
        thr = self.tol * _scale(g0 + gap)
        worst = max(self._residuals(p, e, h))
        force_ok = target is None or abs(float(p.sum()) - target) <= self.tol * target
        return worst <= thr and force_ok, worst, thr

    # ------------------------------------------------------------------ stage 1
    def _load_by_approach(self, gap, target, h, p_warm=None):
        """Load control under a cap: the approach g0 that carries the force.

        sum(p(g0)) is continuous, piecewise linear and non-increasing in g0; each
        evaluation is a bounded displacement-controlled solve, warm-started from the
        previous answers extrapolated to the new g0 (the free pressures move linearly with
        g0 while the sets stay). g0 is updated by the secant through the last two
        evaluations (the first slope: the coarse grid's, scaled by the node count),
        safeguarded by the bracket [g0 with every node plastic, g0 with no contact] (a
        step leaving it, or one that fails to shrink it, falls back to regula falsi), to
        ``tol`` relative in the force. The start comes from the capped problem on the 2h
        grid (:meth:`_coarse_solve`), on small maps (or from a warm start ``p_warm``) from
        the elastic answer, clipped. While the force is far off, the inner solves stop at a looser gap tolerance (the
        gap error that moves the force by a tenth of its error, at most ``_INNER_TOL``,
        never below ``tol``); the answer returned always comes from a solve at ``tol``.
        """
        op = self.operator
        ones = np.full(gap.shape, h)
        lo = -float(np.max(op.matvec(ones) + gap))  # every node plastic: force H x area
        hi = float(np.max(-gap))  # nothing touches
        f_lo, f_hi = float(ones.sum()) - target, -target
        steps = 0
        coarse = self._coarse_solve(gap, None, target, h) if p_warm is None else None
        if coarse is not None:
            p_start, g0, slope = coarse
        else:
            p_el, g0, _, steps, _ = self._polonsky_keer(gap, None, target, math.inf, p_warm)
            p_start, slope = np.minimum(p_el, h), None
        g0 = min(max(g0, lo), hi)
        tol, inner_tol = self.tol, _INNER_TOL
        prev = None  # (g0, f, p) of the previous evaluation
        f = math.inf
        try:
            for _update in range(1, _PDAS_MAX + 1):
                self.tol = max(tol, inner_tol)
                p, _, ok, n, msg = self._polonsky_keer(gap, g0, None, h, p_start)
                steps += n
                if not ok:
                    return BackendResult(p, g0, False, steps, f"at g0 = {g0:.6g} mm: {msg}")
                f = float(p.sum()) - target
                if abs(f) <= 0.5 * tol * target:
                    if self.tol <= tol:
                        self.slope = slope
                        return BackendResult(p, g0, True, steps, "")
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
        return BackendResult(p, g0, False, steps,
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
        the looser tolerance ``_COARSE_TOL``; its pressure is spread over the 2 x 2 fine
        cells it stands for. Only a start: the fine solve and its acceptance test are
        unchanged, so a poor start costs steps, never accuracy.
        """
        coarse = self._coarse_solve(gap, g0, target, h)
        return None if coarse is None else coarse[0]

    def _coarse_solve(self, gap, g0, target, h):
        """(fine start p, coarse g0 [mm], slope) of the 2h-grid problem, or None.

        See :meth:`_coarse_start`; ``slope`` is d(sum p)/d g0 [MPa/mm] of the capped
        load-controlled coarse solve scaled to this grid's node count (None otherwise).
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
        pc = np.asarray(res.pressure)
        if not np.any(pc > 0):  # nothing touches on the coarse grid: no information
            return None
        slope = sub.slope * gap.size / gc.size if sub.slope is not None else None
        return (np.repeat(np.repeat(pc, 2, axis=0), 2, axis=1)[: op.ny, : op.nx],
                float(res.g0), slope)

    def _polonsky_keer(self, gap, g0, target, h, p_start=None):
        """Polonsky-Keer CG; returns (p, g0, converged, steps, message).

        Works on flat views and on the index set of the loaded nodes: every step costs one
        FFT product (K t) and a few passes over the map; after a step that clipped or let
        in at most ``_SPARSE_MAX`` nodes the displacement is corrected by those columns of
        K (:meth:`ArealOperator.add_columns`) instead of a fresh product; once a step
        changed no set, one face Newton step (:meth:`_face_newton`) per set. A cold start
        (``p_start`` None) comes from :meth:`_coarse_start` when the map is large enough;
        the steps returned are this grid's only.
        """
        op = self.operator
        shape = gap.shape
        n = gap.size
        load = target is not None
        finite_h = math.isfinite(h)
        k00 = op.diagonal
        gapf = gap.ravel()
        if p_start is None:
            p_start = self._coarse_start(gap, g0, target, h)
        if p_start is not None:
            p = np.array(p_start, dtype=float).ravel()
            if load:
                p = _rescale(p, target, h)
        elif load:
            p = np.full(n, min(target / n, h))
        else:
            p = np.clip(-(g0 + gapf) / k00, 0.0, h)
        u = op.matvec(p.reshape(shape)).ravel()
        sup = np.flatnonzero(p)  # nodes with p > 0
        t_full = np.zeros(n)
        fi_prev = np.zeros(0, dtype=np.intp)
        w = np.empty(n)  # u + gap
        g_old = 1.0
        delta = 0.0
        since_refresh = 0
        fresh = True
        worst = thr = math.inf
        g0_cur = g0
        stable = False  # the last step changed no set: try the face Newton step
        dense_max = min(self.dense_max, int((_DENSE_COST * n * math.log2(max(n, 2))) ** (1 / 3)))
        depth, spread = float(np.max(-gapf)), float(np.max(gapf) - np.min(gapf))
        newton_set = None
        for step in range(1, self.max_iter + 1):
            if finite_h:
                below = p[sup] < h
                fi, pl = sup[below], sup[~below]
            else:
                fi, pl = sup, sup[:0]
            np.add(u, gapf, out=w)
            wf = w[fi]
            if load:
                if fi.size:
                    g0_cur = -float(wf.mean())
                else:  # every loaded node plastic: any g0 between the bounds; the midpoint
                    g0_cur = _plastic_g0(p, w, h)
            ef = wf + g0_cur
            # zero nodes that penetrate (p == 0 there, so drop the loaded ones)
            cand = np.flatnonzero(w < -g0_cur)
            cand = cand[p[cand] == 0]
            if fresh:
                ok, worst, thr = self._accept(p.reshape(shape), u.reshape(shape), gap,
                                              g0_cur, h, target)
                if ok:
                    return p.reshape(shape), g0_cur, True, step - 1, ""
            else:  # thr = tol * _scale(g0 + gap), without a pass over the map
                thr = self.tol * (depth - g0_cur if depth - g0_cur > 0
                                  else max(spread, np.finfo(float).tiny))
                worst = max(float(np.max(np.abs(ef))) if ef.size else 0.0,
                            -float(w[cand].min()) - g0_cur if cand.size else 0.0,
                            float(w[pl].max()) + g0_cur if pl.size else 0.0)
                if worst <= thr or since_refresh >= _REFRESH:
                    u = op.matvec(p.reshape(shape)).ravel()  # drift-free, for the test
                    fresh, since_refresh = True, 0
                    continue
            if self.on_iteration is not None:
                self.on_iteration(step, self.max_iter, worst / thr if thr > 0 else math.inf)
            open_pl = pl[w[pl] + g0_cur > 0] if pl.size else pl
            if not fi.size:
                # nothing free to move: let the violating nodes in by one local step
                viol = np.concatenate([cand, open_pl])
                if not viol.size:
                    break
                # a projected steepest-descent step with the exact line search: the local
                # step -e / K_00 of every node at once overshoots by the sum of their
                # interactions (the 3D kernel's off-diagonal mass dwarfs K_00), which made
                # a capped displacement-controlled sphere flip between all-plastic and
                # no-contact forever
                d = np.zeros(n)
                d[viol] = -(w[viol] + g0_cur)
                kd = op.matvec(d.reshape(shape)).ravel()
                curv = float(d @ kd)
                alpha = float(d @ d) / curv if curv > 0 else 1.0 / k00
                p[viol] = np.clip(p[viol] + alpha * d[viol], 0.0, h)
                if load:
                    p = _rescale(p, target, h)
                sup = np.flatnonzero(p)
                u, fresh, since_refresh, delta = op.matvec(p.reshape(shape)).ravel(), True, 0, 0.0
                continue
            if (stable and 0 < fi.size <= dense_max
                    and (fi.size, int(fi.sum())) != newton_set):
                newton_set = (fi.size, int(fi.sum()))
                step_f = self._face_newton(fi, ef, load, target - float(p[sup].sum())
                                           if load else 0.0)
                pf = p[fi]
                alpha, block = 1.0, None
                low = step_f < 0
                ratio = np.full(fi.size, np.inf)
                ratio[low] = pf[low] / -step_f[low]
                if finite_h:
                    high = step_f > 0
                    ratio[high] = (h - pf[high]) / step_f[high]
                j = int(np.argmin(ratio))
                if ratio[j] < 1.0:
                    alpha, block = float(ratio[j]), j
                pf = np.clip(pf + alpha * step_f, 0.0, h)
                if block is not None:  # the node that stopped the step reaches its bound
                    pf[block] = 0.0 if step_f[block] < 0 else h
                p[fi] = pf
                sup = sup[p[sup] > 0]
                if load:
                    p = _rescale(p, target, h)
                u, fresh, since_refresh = op.matvec(p.reshape(shape)).ravel(), True, 0
                delta, g_old, stable = 0.0, 1.0, False
                continue
            g_new = float(ef @ ef)
            tf = ef + (delta * g_new / g_old) * t_full[fi]
            g_old = g_new
            t_full[fi_prev] = 0.0
            t_full[fi] = tf
            fi_prev = fi
            r = op.matvec(t_full.reshape(shape)).ravel()
            rf = r[fi]
            if load:
                rf = rf - rf.mean()
            denom = float(rf @ tf)
            if not denom > 0:
                if delta == 0.0:
                    raise SolverError(
                        f"Polonsky-Keer breakdown at step {step}: curvature t'Kt = "
                        f"{denom:.3g} <= 0 (K should be positive definite)")
                delta = 0.0  # restart along the steepest descent, which has t'Kt > 0
                g_old = 1.0
                continue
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
                p[enter] = np.clip(old - tau * (w[enter] + g0_cur), 0.0, h)
                fix_idx.append(enter)
                fix_val.append(p[enter] - old)
                delta = 0.0
            else:
                delta = 1.0
            stable = not enter.size and not clipped.any()
            fix_idx = np.concatenate(fix_idx)
            fix_val = np.concatenate(fix_val)
            sup = np.concatenate([fi[new > 0], pl, cand[p[cand] > 0]]) if finite_h else \
                np.concatenate([fi[new > 0], cand[p[cand] > 0]])
            if finite_h and open_pl.size:
                sup = sup[p[sup] > 0]
            alpha = 1.0
            if load:
                if finite_h:
                    p = _rescale(p, target, h)
                    sup = np.flatnonzero(p)
                    fix_idx = None  # the capped rescale is not a multiple: recompute
                else:
                    s = float(p[sup].sum())
                    alpha = target / s if s > 0 else 1.0
                    p[sup] *= alpha
            if fix_idx is not None and fix_idx.size <= self.sparse_max:
                r *= tau
                u -= r
                if fix_idx.size:
                    op.add_columns(u.reshape(shape), fix_idx, fix_val)
                if alpha != 1.0:
                    u *= alpha
                fresh = False
                since_refresh += 1
            else:
                u, fresh, since_refresh = op.matvec(p.reshape(shape)).ravel(), True, 0
        msg = (f"Polonsky-Keer stopped after {self.max_iter} steps with a residual gap of "
               f"{worst:.3g} mm above the tolerance {thr:.3g} mm")
        return p.reshape(shape), float(g0_cur), False, self.max_iter, msg

    # ------------------------------------------------------------------ stage 2
    def _pdas(self, gap, g0, target, h, p):
        op = self.operator
        k00 = op.diagonal
        g0 = float(g0)
        u = op.matvec(p)
        e = u + g0 + gap
        seen: set[bytes] = set()
        worst = thr = math.inf
        for update in range(1, _PDAS_MAX + 1):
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
            base = np.where(plastic, h, 0.0)
            p, g0 = self._reduced_solve(gap, g0, target, h, free, plastic, base, p)
            u = op.matvec(p)
            e = u + g0 + gap
            thr = self.tol * _scale(g0 + gap)
            worst = max(self._residuals(p, e, h))
            bad = np.any(p[free] < 0) or np.any(p[free] > h)
            p = np.clip(p, 0.0, h)  # exact bounds; a violated bound changes the set next
            if not bad:
                ok, worst, thr = self._accept(p, op.matvec(p), gap, g0, h, target)
                if ok:
                    return p, g0, True, update, ""
        return p, g0, False, _PDAS_MAX, (
            f"stopped after {_PDAS_MAX} set updates with a residual gap of {worst:.3g} mm "
            f"above the tolerance {thr:.3g} mm; raise max_iter or tol")

    def _reduced_solve(self, gap, g0, target, h, free, plastic, base, p0):
        """Projected PCG for p_F with p = base off F; returns (p, g0)."""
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
        maxit = 100 + 10 * int(math.sqrt(m))
        if not load:
            r = kff(x) + g0 + rhs_shift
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
        x, c = pcg(kff, project, x, r, tol_abs, maxit)
        p[free] = x
        return p, -c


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
