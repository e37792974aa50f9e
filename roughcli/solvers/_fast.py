"""Fast exact backend: primal-dual active set with FFT-applied, preconditioned reduced solves.

The problem (SPEC Sec. 6) is the linear complementarity problem

    e = K p + g0 + gap,   p >= 0,   e >= 0,   p^T e = 0,

with the load equation h sum(p) = F added under load control (g0 is then unknown), or,
with a hardness H (SPEC Sec. 10), its bounded form 0 <= p <= H with e >= 0 at p = 0,
e = 0 for 0 < p < H and e <= 0 at p = H.

The outer loop is the primal-dual active set method (:meth:`FastBackend._pdas`, split
into named steps below it) on three sets: free (p = 0), elastic contact A (e = 0) and
plastic P (p = H). Each set update solves the reduced system on A -- by Cholesky for
small sets, else by projected, preconditioned and deflated conjugate gradients with K
applied by FFT -- at an inner tolerance that tightens stage by stage; large and
load-controlled sections start from a coarse-to-fine solve. The answer returned has
p = 0 exactly on the free nodes, p = H exactly on P, and is claimed converged only when
the sets are stable and a freshly computed gap meets the tolerance.

The algorithm in detail (each piece and why it is there), the measurements behind the
constants, and what was tried and not kept are in ``docs/solver.md``, with the commands
that measure them.

References
----------
Hintermueller, M., Ito, K., Kunisch, K. (2002). The primal-dual active set strategy as a
semismooth Newton method. SIAM J. Optim. 13(3), 865-888. doi:10.1137/S1052623401383558
Steinbach, O., Wendland, W. L. (1998). The construction of some efficient preconditioners
in the boundary element method. Adv. Comput. Math. 9, 191-216. doi:10.1023/A:1018937506719
Vollebregt, E. A. H. (2014). A new solver for the elastic normal contact problem using
conjugate gradients, deflation, and an FFT-based preconditioner. J. Optim. Theory Appl.
162, 1-26. doi:10.1007/s10957-013-0469-1
Gould, N. I. M., Hribar, M. E., Nocedal, J. (2001). On the solution of equality
constrained quadratic programming problems arising in optimization. SIAM J. Sci. Comput.
23(4), 1376-1395. doi:10.1137/S1064827598345667
Polonsky, I. A., Keer, L. M. (1999). A numerical method for solving rough contact
problems based on the multi-level multi-summation and conjugate gradient techniques.
Wear 231(2), 206-219. doi:10.1016/S0043-1648(99)00113-1 (the unpreconditioned baseline)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from roughcli.contact.kernel import InfluenceOperator, influence_column
from roughcli.errors import ParameterError, SolverError
from roughcli.solvers._common import BackendResult, SolverBreakdown, pcg

__all__ = ["FastBackend"]

_DEFAULT_MAX_ITER = 100  # PDAS set updates on the finest grid
_DENSE_MAX = 500  # |A| up to which the reduced system is factorised directly
_COARSEST = 256  # no coarser level below this many nodes
_MULTILEVEL_MIN = 512  # displacement control: coarse-to-fine start from this n on
_LOOSE = 1e-6  # inner tolerance of early PDAS steps, relative to the scale
_COARSE_TOL = 1e-6  # tolerance of coarse levels, relative
_COARSE_MAX_ITER = 40
_LOOSE_STEPS = 10  # at most this many inexact set updates per tolerance stage
_FEW = 1e-3  # a loose stage ends when at most this fraction of the set changes
_COARSE_FEW = 0.1  # a coarse level stops when at most this fraction would change (0.03:
# 7 % more set updates on the liner's 702 sections, 4.9 + 3.9 vs 4.4 + 3.4 on the two coarse
# levels, the same fine updates and answers; neutral at N = 4096 and 32768)
_FINAL = 0.3  # inner tolerance of the last stage, relative to tol
_TIGHTEN = 0.01  # factor between the inner tolerances of successive loose stages
_COARSE_BLOCKS = 512  # deflation: at most this many blocks over the section
_MIN_BLOCK = 16  # nodes per deflation block, at least
_DEFLATE_MIN = 2048  # deflate reduced solves on grids from this many nodes on
_DEFLATE_PATCHES = 64  # ... and only sets of at least this many patches
_THETA = 0.99  # < 1: keeps P positive definite despite the O(1e-4) error of F
_GAMMA = 3.0  # weight of the coarse solve (measured: 67 vs 78 CG steps for 1)
_MAX_CYCLE_BREAKS = 10  # repeated sets halved; beyond, one violator per update
_ROUND = 1.0 + 8.0 * np.finfo(float).eps  # p up to H x this on A is H (round-off)
_STIFFNESS_TOL = 1e-12  # reduced solve of frozen_set_stiffness, mm per mm of approach


class _Grid:
    """One grid level: FFT product with K, FFT preconditioner, Toeplitz columns."""

    def __init__(self, operator: InfluenceOperator):
        self.operator = operator
        self.n = n = operator.n
        self.h = h = operator.pixel_size
        self.periodic = operator.boundary == "periodic"
        self.m = operator.fft_size
        self.spectrum = np.ascontiguousarray(operator.spectrum.real)
        self.column = operator.column
        # Deflation blocks: s nodes each (a power of two), about _COARSE_BLOCKS of them.
        s = _MIN_BLOCK
        while s * _COARSE_BLOCKS < n:
            s *= 2
        self.block = s
        # Preconditioner: discrete hypersingular symbol (E'/4)(2/h)|sin(kh/2)| (= E'|k|/4
        # for kh << 1) on a circulant of mp >= n nodes, mp a multiple of the block size
        # (wrap-around only weakens a preconditioner; any positive symbol keeps it SPD).
        # The sine form has a smooth, non-alternating kernel ~ -1/(4d^2 - 1), which the
        # block moments of the deflation operator below need.
        if self.periodic:
            self.mp = n
        else:
            self.mp = s * _next_smooth(-(-n // s))
        k = 2.0 * math.pi * np.fft.rfftfreq(self.mp, d=h)
        w = operator.contact_modulus / 4.0 * (2.0 / h) * np.abs(np.sin(0.5 * k * h))
        if w.size > 1:
            w[0] = w[1]  # mean mode: any positive value; the first harmonic's is natural
        else:
            w[0] = 1.0 / max(float(self.column[0]), np.finfo(float).tiny)
        self.precond_symbol = w
        self.deflate = n >= _DEFLATE_MIN and self.mp % s == 0
        if self.deflate:
            self.precond_column = np.fft.irfft(w, n=self.mp)
            self.k_column = self.column if self.periodic else influence_column(
                n + 4 * s, h, operator.contact_modulus, operator.reference_length)

    def k_lag(self, lag):
        """K_ij for integer lags i - j (any sign, beyond n for the free boundary)."""
        return self.k_column[lag % self.n] if self.periodic else self.k_column[np.abs(lag)]

    def m_lag(self, lag):
        """Entries of the preconditioner's circulant for integer lags."""
        return self.precond_column[lag % self.mp]

    # numpy.fft, not scipy.fft: numpy's pocketfft gives the same bits without scipy.fft's
    # backend dispatch (~7 of the ~35 us of a 1404-point product; benchmarks/bench_startup.py)
    def matvec(self, p: np.ndarray) -> np.ndarray:
        m = self.m
        return np.fft.irfft(self.spectrum * np.fft.rfft(p, n=m), n=m)[: self.n]

    def precond(self, r: np.ndarray) -> np.ndarray:
        mp = self.mp
        return np.fft.irfft(self.precond_symbol * np.fft.rfft(r, n=mp), n=mp)[: self.n]


def _next_smooth(n: int) -> int:
    """Smallest 5-smooth number (2^a 3^b 5^c) >= n: ``scipy.fft.next_fast_len(n,
    real=True)`` without importing scipy.fft (~0.05 s of the start-up)."""
    best = 1 << max(int(n) - 1, 0).bit_length()  # the next power of two
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


class FastBackend:
    """Exact primal-dual active-set solver with FFT-applied K; one instance per grid.

    Parameters
    ----------
    operator : InfluenceOperator
        K of the grid.
    tol : float [1]
        Largest gap on contact nodes and largest penetration, relative to the section's
        interference scale (as in :func:`._common.check_solution`).
    max_iter : int or None
        Limit on active-set updates on the finest grid (None: 100).
    hardness : float [MPa] or None
        Hardness H of the elastic-perfectly-plastic cap (SPEC Sec. 10); None: elastic.
    """

    name = "fast"

    def __init__(self, operator: InfluenceOperator, *, tol: float, max_iter: int | None,
                 hardness: float | None = None):
        self.operator = operator
        self.tol = float(tol)
        self.max_iter = _DEFAULT_MAX_ITER if max_iter is None else int(max_iter)
        self.hardness = None if hardness is None else float(hardness)
        self._levels = [_Grid(operator)]
        # (idx, Cholesky factor) of the finest grid's last direct reduced solve: K_AA
        # depends on the set only, so frozen_set_response reuses it for the same set.
        self._factor = None
        op = operator
        # Coarse grids: every second node, spacing 2h (periodic: only while n is even).
        while op.n > _COARSEST and (op.boundary == "free" or op.n % 2 == 0):
            op = InfluenceOperator((op.n + 1) // 2, 2.0 * op.pixel_size, op.contact_modulus,
                                   op.reference_length, op.boundary)
            self._levels.append(_Grid(op))

    # ------------------------------------------------------------------ public
    def solve(self, gap: np.ndarray, *, g0: float | None, load: float | None,
              initial_pressure: np.ndarray | None = None) -> BackendResult:
        """Solve one section.

        Parameters
        ----------
        gap : ndarray, shape (n,) [mm]
            Initial gap without the rigid approach.
        g0 : float [mm] or None
            Rigid approach (displacement control), or None under load control.
        load : float [N/mm] or None
            Force per unit length (load control), below H x n h with a hardness.
        initial_pressure : ndarray, shape (n,) [MPa], optional
            Warm start, e.g. the previous step of a load sweep: its sets (p == H
            plastic, 0 < p < H contact) and values seed the active-set iteration in
            place of the coarse-to-fine start. The answer is the same to the tolerance.
        """
        gap = np.asarray(gap, dtype=float)
        if load is None:
            if self.operator.boundary == "periodic":
                raise ParameterError(
                    "the fast solver needs `load` (load control) with a periodic operator: "
                    "the periodic kernel has no mean mode, so a prescribed `g0` does not "
                    "determine the pressure"
                )
            if float(np.max(-(g0 + gap))) <= 0:  # nothing touches: p = 0 exactly
                return BackendResult(np.zeros_like(gap), float(g0), True, 0)
        elif load == 0:
            return BackendResult(np.zeros_like(gap), float(np.max(-gap)), True, 0)
        fh = None if load is None else float(load) / self.operator.pixel_size
        warm = initial_pressure is not None and bool(np.any(initial_pressure > 0))
        use_coarse = (not warm and len(self._levels) > 1
                      and (load is not None or gap.size >= _MULTILEVEL_MIN))
        if warm:
            p_start = np.asarray(initial_pressure, dtype=float).copy()
            if self.hardness is not None:
                p_start = np.minimum(p_start, self.hardness)
            g0_start = g0
        elif use_coarse:
            p_start, g0_start = self._coarse_start(1, gap[::2], g0, fh, gap.size)
        else:
            p_start, g0_start = None, g0
        out = self._pdas(self._levels[0], gap, g0_start, fh, p_start, self.tol,
                         self.max_iter, final=True)
        return BackendResult(out.pressure, float(out.g0), out.converged, out.updates,
                             out.message)

    def frozen_set_stiffness(self, contact_mask: np.ndarray,
                             plastic: np.ndarray | None = None) -> float:
        """Normal stiffness dF/d(delta) [N/mm per mm] of a frozen contact set (SPEC Sec. 12).

        With the set A of elastic contact nodes fixed, a rigid approach d(delta) closes
        every gap of A by the same amount, so dp_A = K_AA^-1 1 d(delta) and

            k = h 1^T K_AA^-1 1,

        i.e. h times the sum of :meth:`frozen_set_response`. Plastic nodes carry the
        constant H and are excluded.

        Parameters
        ----------
        contact_mask : ndarray of bool, shape (n,)
            Contact set of a solution (``ContactSolution.contact``).
        plastic : ndarray of bool, shape (n,), optional
            Plastic nodes (``ContactSolution.plastic``), removed from the set.
        """
        return float(self._levels[0].h * self.frozen_set_response(contact_mask, plastic).sum())

    def frozen_set_response(self, contact_mask: np.ndarray,
                            plastic: np.ndarray | None = None) -> np.ndarray:
        """Pressure change per unit rigid approach of a frozen set, q = K_AA^-1 1 [MPa/mm].

        Zero off A (the elastic contact nodes: ``contact_mask`` without ``plastic``).
        One reduced solve: the Cholesky factor of the last solve when it was on the
        same set (the usual case right after :meth:`solve`: the final set update
        factorised exactly this K_AA), else a new Cholesky factorisation for small sets
        or deflated PCG to a residual of 1e-12 mm per mm, checked by an FFT product.
        """
        grid = self._levels[0]
        active = np.asarray(contact_mask, dtype=bool).copy()
        if active.shape != (grid.n,):
            raise ParameterError(
                f"`contact_mask` must have shape ({grid.n},), got {active.shape}")
        if plastic is not None:
            active &= ~np.asarray(plastic, dtype=bool)
        zero = np.zeros(grid.n)
        if not active.any():
            return zero
        idx = np.flatnonzero(active)
        if (self._factor is not None and self._factor[1] is not None
                and np.array_equal(self._factor[0], idx)):
            x, info = dpotrs(self._factor[1], np.ones(idx.size))
            if info == 0:  # a successful Cholesky solve: backward stable, no check
                zero[idx] = x
                return zero
        # K_AA p_A = 1  <=>  the reduced system with g0 = -1 mm and no gap.
        p, _ = self._reduced_solve(grid, zero, -1.0, None, active, zero, _STIFFNESS_TOL)
        residual = float(np.max(np.abs(grid.matvec(p)[active] - 1.0)))
        if residual > 1e3 * _STIFFNESS_TOL:
            raise SolverError(
                f"frozen-set stiffness: reduced solve left a residual {residual:.3g} mm per "
                f"mm (tolerance {1e3 * _STIFFNESS_TOL:.1g})")
        return p

    # ------------------------------------------------------------------ internals
    def _coarse_start(self, level: int, gap_c, g0, fh, n_fine):
        """Loose solution on level ``level``, interpolated to the next finer grid."""
        grid = self._levels[level]
        if level + 1 < len(self._levels):
            p0, g00 = self._coarse_start(level + 1, gap_c[::2], g0, fh, grid.n)
        else:
            p0, g00 = None, g0
        fh_c = None if fh is None else fh / 2.0  # same force, spacing 2h
        coarse = self._pdas(grid, gap_c, g00, fh_c, p0, _COARSE_TOL, _COARSE_MAX_ITER,
                            final=False)
        p_c, g0_c = coarse.pressure, coarse.g0
        # Linear interpolation: fine node 2i = coarse i, 2i+1 = mean of i and i+1.
        p_f = np.empty(n_fine)
        p_f[0::2] = p_c[: (n_fine + 1) // 2]
        odd = p_f[1::2]
        nxt = np.append(p_c[1:], p_c[-1] if not grid.periodic else p_c[0])
        odd[:] = 0.5 * (p_c + nxt)[: odd.size]
        # A fine node is a start candidate only if both coarse neighbours carry load
        # (keeps patch edges conservative; PDAS adds the rest).
        odd[np.minimum(p_c, nxt)[: odd.size] <= 0] = 0.0
        return p_f, (g0 if fh is None else g0_c)

    def _pdas(self, grid: _Grid, gap, g0, fh, p_start, tol, max_iter, *,
              final) -> PdasResult:
        """Primal-dual active set on one grid (docs/solver.md, "Outer loop").

        Three disjoint sets: ``active`` (elastic contact, e = 0), ``plastic`` (p = H,
        only with a hardness) and the rest (free, p = 0). Each update: a reduced solve on
        the sets (:meth:`_capped_solve`), the fresh gap, the violations (loose while the
        inner tolerance is staged, :class:`_Stages`; exact after), and the next sets
        (:func:`_next_sets`, with a repeated set broken by :func:`_break_cycle`).
        """
        n = gap.size
        hard = self.hardness
        active, plastic, p = _initial_sets(gap, g0, fh, p_start, hard, float(grid.column[0]))
        stages = _Stages(tol, final)
        k00 = max(float(grid.column[0]), np.finfo(float).tiny)
        seen: set[bytes] = set()
        cycles = 0  # repeated sets met on this grid
        note = ""  # what the returned result should say besides "converged"
        residual = thr = math.inf
        changed = None  # (added, removed) by the last set update
        for outer in range(1, max_iter + 1):
            scale = _scale(g0 if g0 is not None else -float(np.min(gap)), gap)
            if g0 is None and scale <= np.finfo(float).tiny:
                # flat gap, g0 still unknown: the compliance of the mean pressure
                scale = fh / n * k00
            inner_tol = stages.inner_tol(tol) * scale
            p, g0 = self._capped_solve(grid, gap, g0, fh, active, plastic, p, inner_tol)
            e = grid.matvec(p) + g0 + gap  # fresh gap, not the CG recurrence
            if final or not stages.loose_step():
                # a coarse level's loose steps use neither (their result is only a start;
                # skipping them saves ~10 % of the CPU of the liner's 702 solves)
                thr = tol * _scale(g0, gap)
                residual = _residual(e, active, plastic)
            if stages.loose_step():
                # Inexact solve: act only on violations larger than its accuracy; when
                # only marginal nodes are left, tighten the solve and decide the next band.
                viol = _Violations.beyond(p, e, active, plastic, hard,
                                          band=10.0 * inner_tol, k00=k00)
                count = viol.count()
                if count == 0:
                    if not final:  # a coarse level only gives the start: good enough
                        return PdasResult(_clip(p, hard), g0, True, outer)
                    if residual <= thr and not (active & (p <= 0)).any() and not (
                            hard is not None and (active & (p > hard * _ROUND)).any()):
                        return PdasResult(_clip(p, hard), g0, True, outer, note)
                    stages.tighten()
                    changed = None
                    continue
                stages.count_step()
                few = count <= (_FEW if final else _COARSE_FEW) * np.count_nonzero(active)
                if few and not final:  # the fine level decides these few nodes anyway
                    return PdasResult(_clip(p, hard), g0, True, outer)
                if few:  # apply them and tighten at once (saves a solve per stage)
                    stages.tighten()
            else:
                stages.loose = False
                viol = _Violations.exact(p, e, active, plastic, hard, thr)
                if not viol.any():
                    if residual <= thr:
                        return PdasResult(_clip(p, hard), g0, True, outer, note)
                    changed = None
                    continue  # right set, solve not yet accurate enough: refine
            key = np.packbits(active).tobytes() + np.packbits(plastic).tobytes()
            if key in seen and not final:  # coarse level cycling on marginal nodes
                return PdasResult(_clip(p, hard), g0, False, outer)
            if key in seen:  # a cycle (K is not an M-matrix): apply fewer violations
                cycles += 1
                viol, why = _break_cycle(viol, p, e, hard, k00, cycles)
                note = why or note
            seen.add(key)
            changed = viol.changes()
            active, plastic, p = _next_sets(active, plastic, p, e, viol, fh, hard)
        return PdasResult(p, g0, False, max_iter,
                          _stopped_message(max_iter, changed, residual, thr, note))

    def _capped_solve(self, grid: _Grid, gap, g0, fh, active, plastic, p, inner_tol):
        """Reduced solve on ``active`` with p = H fixed on ``plastic``.

        K_AA p_A = -(g0 + gap + H K_AP 1)_A, and under load control h 1^T p_A = F -
        h H |P|: the elastic reduced system with the plastic nodes' displacement added
        to the gap (one more FFT product, only when P is not empty).
        """
        if not plastic.any():
            return self._reduced_solve(grid, gap, g0, fh, active, p, inner_tol)
        hard = self.hardness
        fixed = np.where(plastic, hard, 0.0)
        shifted = gap + grid.matvec(fixed)
        fh_a = None if fh is None else fh - hard * np.count_nonzero(plastic)
        out, g0 = self._reduced_solve(grid, shifted, g0, fh_a, active, p, inner_tol)
        out[plastic] = hard
        return out, g0

    def _reduced_solve(self, grid: _Grid, gap, g0, fh, active, p, inner_tol):
        idx = np.flatnonzero(active)
        # (periodic, full contact: K_AA is singular; projected PCG handles it)
        if idx.size <= _DENSE_MAX and not (grid.periodic and idx.size == grid.n):
            out = _dense_solve(grid, gap, g0, fh, idx)
            if out is not None:
                if grid is self._levels[0]:
                    self._factor = (idx, out[2])
                return out[0], out[1]
        return _pcg_solve(grid, gap, g0, fh, idx, p, inner_tol)



# ---------------------------------------------------------------- PDAS steps
@dataclass(frozen=True)
class PdasResult:
    """What one PDAS run on one grid returns (docs/solver.md, "Exactness and honesty").

    Attributes
    ----------
    pressure : ndarray, shape (n,) [MPa]
    g0 : float [mm]
    converged : bool
    updates : int
        Set updates taken on this grid.
    message : str
        Why it stopped unconverged, or a note on a converged answer (cycles broken).
    """

    pressure: np.ndarray
    g0: float
    converged: bool
    updates: int
    message: str = ""


class _Stages:
    """The staged inner tolerance (docs/solver.md, "Staged inner tolerance").

    The finest level starts at ``_LOOSE`` and tightens by ``_TIGHTEN`` per stage to
    ``_FINAL`` x tol; a stage takes at most ``_LOOSE_STEPS`` inexact set updates.
    Coarse levels solve at tol throughout.
    """

    def __init__(self, tol: float, final: bool):
        self.tol = tol
        self.final = final
        self.rel = tol if not final else max(_FINAL * tol, _LOOSE)
        self.loose = True  # inexact inner solves while the set still changes a lot
        self.steps = 0  # set updates in the current loose stage

    def inner_tol(self, tol: float) -> float:
        """Relative inner tolerance of the next reduced solve."""
        return self.rel if self.loose or not self.final else _FINAL * tol

    def loose_step(self) -> bool:
        return self.loose and self.steps < _LOOSE_STEPS

    def count_step(self) -> None:
        self.steps += 1

    def tighten(self) -> None:
        self.rel = max(self.rel * _TIGHTEN, _FINAL * self.tol)
        self.loose = self.rel > _FINAL * self.tol
        self.steps = 0


@dataclass(frozen=True)
class _Violations:
    """Nodes whose condition fails: negative and over-H contact, penetrating free nodes,
    opening plastic nodes (boolean masks of shape (n,))."""

    negative: np.ndarray
    penetrating: np.ndarray
    over: np.ndarray
    unloading: np.ndarray

    @classmethod
    def beyond(cls, p, e, active, plastic, hard, *, band: float, k00: float):
        """Violations larger than ``band`` [mm] (the accuracy of an inexact solve)."""
        free = ~active & ~plastic
        none = np.zeros(p.size, dtype=bool)
        return cls(active & (p <= -band / k00), free & (e < -band),
                   none if hard is None else active & (p >= hard + band / k00),
                   none if hard is None else plastic & (e > band))

    @classmethod
    def exact(cls, p, e, active, plastic, hard, thr: float):
        """Every violation (the gap ones beyond half the acceptance threshold)."""
        free = ~active & ~plastic
        none = np.zeros(p.size, dtype=bool)
        # round-off above H: the node sits at H with e = 0, valid for either set (load
        # = H h x integer makes this the answer)
        return cls(active & (p <= 0), free & (e < -0.5 * thr),
                   none if hard is None else active & (p > hard * _ROUND),
                   none if hard is None else plastic & (e > 0.5 * thr))

    def count(self) -> int:
        return int(sum(np.count_nonzero(m) for m in
                       (self.negative, self.penetrating, self.over, self.unloading)))

    def any(self) -> bool:
        return bool(self.negative.any() or self.penetrating.any() or self.over.any()
                    or self.unloading.any())

    def only(self, mask: np.ndarray) -> _Violations:
        return _Violations(self.negative & mask, self.penetrating & mask, self.over & mask,
                           self.unloading & mask)

    def changes(self) -> tuple[int, int]:
        """(nodes added to the contact set, nodes removed) by applying them."""
        return (int(np.count_nonzero(self.penetrating) + np.count_nonzero(self.unloading)),
                int(np.count_nonzero(self.negative) + np.count_nonzero(self.over)))


def _initial_sets(gap, g0, fh, p_start, hard, k00):
    """(active, plastic, p) to start from: a warm or coarse start's sets, else the
    summits of the interference (displacement control, elastic: :func:`_summits`), every
    interfering node (displacement control with a hardness) or a local guess (load
    control)."""
    n = gap.size
    load = fh is not None
    plastic = np.zeros(n, dtype=bool)
    if p_start is not None and np.any(p_start > 0):
        if hard is not None:
            plastic = p_start >= hard
        active = (p_start > 0) & ~plastic
        p = np.where(plastic, hard if hard is not None else 0.0, p_start)
    elif not load and hard is None:
        active = _summits(g0 + gap)
        p = np.zeros(n)
    elif not load:  # with a cap the deep interference is plastic: every interfering node
        active = (g0 + gap) < 0
        p = np.zeros(n)
    else:
        active = _local_guess(gap, fh, k00)
        p = np.zeros(n)
    if not load and not active.any() and not plastic.any():
        active = (g0 + gap) < 0
    if load and not active.any():
        active, plastic = _restore_active(active, plastic, gap, fh, hard)
    return active, plastic, p


def _summits(interference):
    """Interfering nodes (g0 + gap < 0) that are local minima of g0 + gap: one node per
    asperity that touches, the first contact set under displacement control.

    Elastic shielding keeps most interfering nodes free (row 33 of the liner at its g0:
    424 of 702 nodes interfere, 29 touch), so a start from every interfering node made
    PDAS shed nodes for several updates. Used on the coarsest level of the coarse-to-fine
    start and on sections too short for one, elastic only: with a hardness cap the deep
    interference turns plastic, and the summits took more updates than every interfering
    node (docs/solver.md, "Measured and kept"). Never empty when a node interferes: the
    deepest one is a minimum.
    """
    d = interference
    out = d < 0
    out[1:] &= d[1:] <= d[:-1]
    out[:-1] &= d[:-1] <= d[1:]
    return out


def _residual(e, active, plastic) -> float:
    """Largest violated gap condition [mm]: |e| on A, penetration on I, opening on P."""
    free = ~active & ~plastic
    return max(float(np.abs(e[active]).max()) if active.any() else 0.0,
               float(max(0.0, np.where(free, -e, 0.0).max())),
               float(max(0.0, e[plastic].max())) if plastic.any() else 0.0)


def _break_cycle(viol: _Violations, p, e, hard, k00, cycles: int):
    """A repeated set: keep the larger half of the violations (after
    ``_MAX_CYCLE_BREAKS`` repeats only the single largest). Returns (violations, note)."""
    size = np.where(viol.negative, -p * k00, 0.0)
    size = np.maximum(size, np.where(viol.penetrating, -e, 0.0))
    if hard is not None:
        size = np.maximum(size, np.where(viol.over, (p - hard) * k00, 0.0))
        size = np.maximum(size, np.where(viol.unloading, e, 0.0))
    if cycles <= _MAX_CYCLE_BREAKS:
        return viol.only(size >= 0.5 * size.max()), ""
    big = np.zeros(p.size, dtype=bool)
    big[int(np.argmax(size))] = True
    return viol.only(big), (f"the set cycled {cycles} times; past {_MAX_CYCLE_BREAKS} "
                            f"repeats the solver changed one node per update")


def _next_sets(active, plastic, p, e, viol: _Violations, fh, hard):
    """Apply the violations: (active, plastic, p) of the next update."""
    active = (active & ~viol.negative & ~viol.over) | viol.penetrating | viol.unloading
    plastic = (plastic & ~viol.unloading) | viol.over
    p = np.where(active | plastic, p, 0.0)
    if plastic.any():
        p[plastic] = hard
    if not active.any():
        if fh is not None:
            active, plastic = _restore_active(active, plastic, e, fh, hard)
            p[active] = 0.0
        elif not plastic.any():
            active = e < 0
    return active, plastic, p


def _stopped_message(max_iter, changed, residual, thr, note) -> str:
    updates = f"{max_iter} set update{'s' if max_iter != 1 else ''}"
    if changed is not None:
        message = (f"fast solver stopped after {updates}: the contact set was still "
                   f"changing ({changed[0]} node(s) added, {changed[1]} removed in the "
                   f"last update); raise --max-iter (solver.max_iter)")
    else:
        message = (f"fast solver stopped after {updates}: the gap on the contact set "
                   f"was still {residual:.3g} mm, above the tolerance {thr:.3g} mm")
    return f"{message}; {note}" if note else message


def _clip(p, hard):
    """A coarse level's start: no negative pressure, none above the hardness."""
    p = np.maximum(p, 0.0)
    return p if hard is None else np.minimum(p, hard)


def _restore_active(active, plastic, e, fh, hard):
    """Load control needs a node of elastic contact (its equation fixes g0).

    When the set update emptied it: if the plastic nodes carry less than the load, the
    free node with the smallest gap joins; otherwise the plastic node with the largest
    gap returns to elastic contact.
    """
    active, plastic = active.copy(), plastic.copy()
    carried = 0.0 if hard is None else hard * np.count_nonzero(plastic)
    if carried < fh or not plastic.any():
        active[int(np.argmin(np.where(plastic, np.inf, e)))] = True
    else:
        idx = np.flatnonzero(plastic)
        j = idx[int(np.argmax(e[idx]))]
        plastic[j] = False
        active[j] = True
    return active, plastic


def _local_guess(gap, fh, k00):
    """First contact set under load control: a local (Winkler) model of compliance K_00.

    Bisection for the approach d with sum(max(d - gap', 0)) / K_00 = F/h, gap' = gap -
    min(gap). The local model is stiffer than the half-space, so the set is too small
    rather than too large; PDAS adds the rest.
    """
    gp = gap - gap.min()
    lo, hi = 0.0, fh * k00 + float(gp.max()) + np.finfo(float).tiny
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.maximum(mid - gp, 0.0).sum() > fh * k00:
            hi = mid
        else:
            lo = mid
    active = gp < hi
    active[int(np.argmin(gp))] = True
    return active


def _scale(g0, gap) -> float:
    # array methods, not np.max/np.min: the same reductions without numpy's Python-level
    # dispatch (~1.5 us a call, ~11 000 calls for the liner's 702 sections)
    g = g0 + gap
    low = float(g.min())
    depth = -low  # = max(-g), exactly
    return depth if depth > 0 else max(float(g.max()) - low, np.finfo(float).tiny)


def _dense_solve(grid: _Grid, gap, g0, fh, idx):
    """Cholesky solve of the reduced system built from the Toeplitz column.

    Returns (p, g0, factor), ``factor`` the upper Cholesky factor of K_AA (None for an
    empty set), or None when K_AA is not positive definite.
    """
    p = np.zeros(gap.size)
    if idx.size == 0:
        return p, g0, None
    kaa = grid.column[np.abs(idx[:, None] - idx[None, :])]
    c, info = dpotrf(kaa, lower=0, overwrite_a=1, clean=0)
    if info != 0:
        return None
    if fh is None:
        x, info = dpotrs(c, -(g0 + gap[idx]))
        if info != 0:
            return None
        p[idx] = x
        return p, g0, c
    rhs = np.column_stack([-gap[idx], np.ones(idx.size)])
    x, info = dpotrs(c, rhs)
    if info != 0:
        return None
    x1, q = x[:, 0], x[:, 1]
    g0_new = (x1.sum() - fh) / q.sum()
    p[idx] = x1 - g0_new * q
    return p, float(g0_new), c


def _block_galerkin(lag, period, weights, s, near):
    """Z^T T Z for a Toeplitz (or circulant, ``period``) T given by ``lag(i - j)``.

    Z has one column per block of ``s`` consecutive nodes, the 0/1 ``weights`` (shape
    (blocks, s)) of the contact nodes in it. Block pairs at most ``near`` blocks apart
    are summed exactly (small matrix products); farther pairs by the second-order
    Taylor expansion of T about the block centres (zeroth to second moments of the
    weights), O(blocks^2 + n s) in all. T's entries must vary smoothly with the lag
    away from 0, as K's logarithm and the sine-symbol kernel ~ 1/d^2 do.
    """
    nb = weights.shape[0]
    b = np.arange(nb)
    dif = b[:, None] - b[None, :]
    if period is not None:
        nbp = period // s
        dif = (dif + nbp // 2) % nbp - nbp // 2
    lags = dif * s
    t0 = lag(lags)
    tp, tm = lag(lags + 1), lag(lags - 1)
    t1 = 0.5 * (tp - tm)
    t2 = tp - 2.0 * t0 + tm
    del tp, tm
    c = np.arange(s) - 0.5 * (s - 1)
    n0, n1, n2 = weights.sum(1), weights @ c, weights @ (c * c)
    out = t0 * np.outer(n0, n0)
    out += t1 * (np.outer(n1, n0) - np.outer(n0, n1))
    out += 0.5 * t2 * (np.outer(n2, n0) - 2.0 * np.outer(n1, n1) + np.outer(n0, n2))
    del t0, t1, t2
    out[np.abs(dif) <= near] = 0.0
    a = np.arange(s)
    for d in range(near + 1):
        block = lag(d * s + a[:, None] - a[None, :])  # lag between block i and i - d
        if d == 0:
            out[b, b] = ((weights @ block) * weights).sum(1)
            continue
        if period is None:
            i, j = b[d:], b[:-d]
        else:
            i, j = b, (b - d) % nbp
            keep = j < nb
            i, j = i[keep], j[keep]
        val = ((weights[i] @ block) * weights[j]).sum(1)
        out[i, j] = val
        out[j, i] = val
    return out


class _Deflation:
    """Two-level correction of the preconditioner for a fragmented contact set.

    Restricted to a set A of many small patches, the FFT preconditioner M is far too
    large on pressures that are smooth across patches (the hypersingular operator sees
    a jump at every patch edge), which leaves a tail of large eigenvalues (condition
    number ~ 500 at 40 % contact in 1000 patches). With Z the indicator vectors of A on
    blocks of s nodes, E = Z^T K_AA Z and F = Z^T M_AA Z, the preconditioner

        P = M - M Z F^-1 Z^T M + gamma Z E^-1 Z^T

    replaces M's action on the block-constant part (M-orthogonally) by the coarse solve
    (deflation, Vollebregt 2014; a two-level additive Schwarz form that needs no extra
    K product per step, only a second M product). E and F come from the Toeplitz
    columns in O(blocks^2 + n s) (:func:`_block_galerkin`), never from n-sized products.
    """

    def __init__(self, grid: _Grid, idx):
        s = grid.block
        nb = -(-grid.n // s)
        mask = np.zeros(nb * s)
        mask[idx] = 1.0
        mask = mask.reshape(nb, s)
        full = np.flatnonzero(mask.any(1))
        self.ok = full.size >= 2
        if not self.ok:
            return
        kper = grid.n if grid.periodic else None
        e = _block_galerkin(grid.k_lag, kper, mask, s, 1)[np.ix_(full, full)]
        f = _block_galerkin(grid.m_lag, grid.mp, mask, s, 2)[np.ix_(full, full)]
        try:
            self.ce = np.asfortranarray(np.linalg.cholesky(e))
            self.cf = np.asfortranarray(np.linalg.cholesky(f))
        except np.linalg.LinAlgError:  # e.g. periodic full contact: E is singular
            self.ok = False
            return
        self.blk = np.searchsorted(full, idx // s)
        self.nc = full.size

    def zt(self, v):
        return np.bincount(self.blk, v, self.nc)

    def apply(self, r, y, maa):
        """P r, given y = M r (overwritten) and maa, the restricted M."""
        c, _ = dpotrs(self.cf, self.zt(y), lower=1)
        y -= _THETA * maa(c[self.blk])
        c, _ = dpotrs(self.ce, self.zt(r), lower=1)
        y += _GAMMA * c[self.blk]
        return y


def _pcg_solve(grid: _Grid, gap, g0, fh, idx, p0, tol_abs, maxit=None):
    """Preconditioned CG on the reduced system, K_AA applied by FFT with masking.

    Under load control (``fh`` = F/h) the iterate stays on sum(p_A) = fh (projected PCG)
    and g0 is the M-weighted mean of the residual. Stops when max |e_A| <= tol_abs.
    """
    n = gap.size
    m = idx.size
    if maxit is None:
        maxit = 50 + 4 * int(math.sqrt(m))
    full = np.zeros(n)

    def kaa(v):
        full[idx] = v
        return grid.matvec(full)[idx]

    def maa_plain(v):
        full[idx] = v
        return grid.precond(full)[idx]

    fragmented = m > _DENSE_MAX and np.count_nonzero(np.diff(idx) > 1) >= _DEFLATE_PATCHES
    deflation = _Deflation(grid, idx) if grid.deflate and fragmented else None
    if deflation is not None and deflation.ok:
        def maa(v):
            return deflation.apply(v, maa_plain(v), maa_plain)
    else:
        maa = maa_plain

    x = p0[idx].copy()
    if fh is None:
        r = kaa(x) + g0 + gap[idx]  # = e_A
        x, _ = pcg(kaa, lambda res: (res, maa(res), None), x, r, tol_abs, maxit)
        full[:] = 0.0
        full[idx] = x
        return full, g0
    # Load control: feasible start, then projected PCG.
    s = x.sum()
    if s > 0:
        x *= fh / s
    else:
        x = np.full(m, fh / m)
    m1 = maa(np.ones(m))
    one_m_one = float(m1.sum())
    if not one_m_one > 0:
        raise SolverBreakdown(
            f"projected PCG: 1'M1 = {one_m_one:.3g} <= 0 on a set of {m} nodes: the "
            f"preconditioner is not positive definite")

    def project(r):
        shift = float(r.mean())
        rs = r - shift
        ms = maa(rs)
        c = float(ms.sum()) / one_m_one
        return rs - c, ms - c * m1, shift + c  # e_A, z, -g0

    r = kaa(x) + gap[idx]
    x, c = pcg(kaa, project, x, r, tol_abs, maxit)
    full[:] = 0.0
    full[idx] = x
    return full, -c


