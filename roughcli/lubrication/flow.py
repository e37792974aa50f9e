"""Patir-Cheng flow factors of a solved gap by a finite-volume Reynolds solve (SPEC Sec. 13).

On the deformed gap g(x, y) >= 0 of a solved contact (0 on contact nodes), uniform grid
(ny, nx) with spacing dx, dy:

- pressure flow factor phi_x: div(g^3 grad p) = 0 with p = 1 on the inlet edge x = 0,
  p = 0 on the outlet edge x = Lx = nx dx, periodic across (y); phi_x = (mean over y of
  the flow -g^3 dp/dx) / (h^3 / Lx), h = mean gap with contacts counted as 0.
  phi_y likewise with x and y swapped.
- shear flow factor phi_s, the smooth face sliding at U along +x over the stationary
  measured surface: div(g^3 grad p) = 6 mu U dg/dx, periodic in x and y;
  q = < -g^3/(12 mu) dp/dx + U g / 2 >, phi_s = (2 q / U - h) / sigma.

Discretisation. Cell-centred finite volumes, one cell per grid node, the gap constant in
each cell. Each face joins two half-cells in series, so its conductance is the harmonic
mean 2 c_a c_b / (c_a + c_b) of the cells' c = g^3, and the inlet/outlet faces are one
half-cell (c dy / (dx / 2)). With this choice a profile that varies along the flow only
gives the total resistance dx sum 1/g_i^3 = Lx <g^-3>, i.e. phi_x = 1 / (h^3 <g^-3>)
exactly (SPEC's 1D limit); the arithmetic mean (c_a + c_b) / 2 would not (it is not the
series resistance of the two half-cells), and the test of that limit fails with it. The
Couette flux of a face is the exact series value of the two half-cells as well,
K_f (g_a^-2 + g_b^-2) / 2 * U / 2, which makes the 1D shear limit
q = (U/2) <g^-2>/<g^-3> exact too. Along striations every row is independent, so
phi_x = <g^3> / h^3 holds for any face mean.

Contact nodes (g = 0) carry no flow: every face touching one has zero conductance.
Connected components of open cells (4-neighbours, through the periodic edges) are found
with :func:`scipy.sparse.csgraph.connected_components`; only the components joined to both
inlet and outlet carry pressure-driven flow, and none at all means no percolation:
phi = 0. A component that no inlet or outlet condition holds floats (the periodic shear
problem: all of them), so one cell of each is pinned at p = 0 (``method="amg"`` leaves the
pressure problems' islands out of the matrix and, in the shear problem, solves the
largest component singular and consistent with CG).

Linear solver. The matrices are symmetric positive definite graph Laplacians. The
default (``method=None``, :func:`choose_method`) is "direct" while its memory estimate
stays within :data:`DIRECT_MEMORY_MIB` (maps up to about 1000 x 1000, not long narrow
ones: the frame's dense matrix grows as (nx + ny)^2) and "amg" above; the output records
which. ``method="direct"`` is a sparse Cholesky factorisation by geometric nested
dissection with dense fronts (:mod:`roughcli.lubrication.nested`): the three problems
differ only on the grid's edge rows and columns (wrap faces, inlet/outlet conditions,
pins), so the interior is factorised once and each problem adds only the dense Cholesky
of its frame's Schur complement (2 (nx + ny) unknowns) and two triangular sweeps.
``method="amg"`` is conjugate gradients to rtol 1e-11 (the balance check below needs it
where the flow is small, near percolation) preconditioned by one V-cycle of pyamg's
classical Ruge-Stueben multigrid (strength threshold 0.1, one forward Gauss-Seidel sweep
before and one backward after, so the cycle is symmetric; after a symmetric Jacobi
scaling; the pressure solves start from the linear profile), three solves; it stays as
the independent cross-check (tests/test_flow_factors.py runs the exact limits with both).

Measured on the liner sample's solved gap at 20 MPa (702 x 702, 0.49 M unknowns a
problem), CPU seconds of the three factors, one BLAS thread, this shared 2-core machine
(``PYTHONPATH=. nice -n 5 python benchmarks/bench_flow.py --amg --superlu --no-sweep``,
load average 3.6-5.7; wall time follows the load):

=====================================================  ===========  =================
solver                                                 CPU [s]      note
=====================================================  ===========  =================
direct: nested dissection, dense fronts (default)      4.8          peak RSS 876 MiB
amg: Ruge-Stueben V-cycle + CG, 90-100 iterations      16.5         values to 5e-9
SuperLU, geometric nested-dissection order, NATURAL    5.2 x 3      phi_x only: one
                                                                    factorisation,
                                                                    nnz(L+U) 51 M
SuperLU, its minimum-degree / COLAMD orderings         152.9        on 350 x 350 only
cholespy 2.2 (CHOLMOD, its bundled reference BLAS)     8.5 x 3      one factorisation
=====================================================  ===========  =================

The direct method's values equal AMG-CG's to 5e-9 (the CG tolerance, then 1e-10) at 1,
20 and 200 MPa (``bench_flow.py --amg --no-sweep --pressure P``); the balance check passes
to round-off. With rtol 1e-11 (now) they agree to 6e-11 at 20 MPa, for 14.7-15.3 s of
AMG CPU against 12.5-13.7 s with 1e-10 (two interleaved runs each, load 1.2-1.4). SuperLU on a nested-dissection order is
three times the factorisations (the three matrices differ) and its LU fills twice a
Cholesky; with SuperLU's own orderings the fill exploded (earlier measurement, the first
350 x 350 cells). cholespy (PyPI wheel, CHOLMOD) was timed once from a scratch install,
not a dependency: slower than SuperLU here. scikit-sparse has no wheel (it needs a system
SuiteSparse), so it was not an option. Earlier AMG set-ups (smoothed aggregation with
symmetric block Gauss-Seidel: 46.2 s; W- and F-cycles, other strength thresholds) were
slower than the Ruge-Stueben one above. Near percolation the direct solve is also the
more robust: on a 72 x 72 truncated random field at 52 % contact (phi_x 2.5e-4) AMG-CG
fails the balance check (inlet and outlet flows 1e-4 apart) where the direct one passes.

After each solve a check independent of the solver compares the flow through the inlet and the
outlet (pressure problems) or through every cross-section (shear problem) and raises
:class:`~roughcli.errors.SolverError` if they differ by more than ``BALANCE_RTOL``.
Nothing here prints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roughcli.errors import MissingDependencyError, ParameterError, SolverError

__all__ = ["FlowFactors", "flow_factors", "pressure_flow_factor", "shear_flow_factor",
           "percolates", "patir_cheng", "percolation_point", "solved_gap",
           "FLOW_BOUNDARY_CONDITIONS", "SHEAR_CONVENTION", "FLOW_DISCRETISATION",
           "FLOW_METHODS", "FLOW_SOLVER", "BALANCE_RTOL", "DIRECT_MEMORY_MIB",
           "choose_method", "solver_description", "flow_memory_mib",
           "FLOW_DIRECT_MEMORY_FACTOR", "FLOW_AMG_BYTES_PER_NODE"]

#: The boundary conditions of the three Reynolds problems (recorded in the output).
FLOW_BOUNDARY_CONDITIONS = (
    "phi_x: p = 1 on the inlet edge x = 0, p = 0 on the outlet edge x = nx dx, periodic in y; "
    "phi_y: p = 1 at y = 0, p = 0 at y = ny dy, periodic in x; phi_s: periodic in x and y "
    "(equal pressure at inlet and outlet); contact nodes (gap 0) impermeable; fluid islands "
    "not joined to both inlet and outlet carry no flow")
#: The sliding convention of phi_s (Patir and Cheng 1979 move the roughness instead).
SHEAR_CONVENTION = (
    "smooth face sliding at U along +x over the stationary measured surface (SPEC Sec. 13): "
    "div(g^3 grad p) = 6 mu U dg/dx, q = <-g^3/(12 mu) dp/dx + U g/2>, "
    "phi_s = (2 q/U - h)/sigma; Patir and Cheng (1979) define phi_s with the roughness moving")
#: How the equation is discretised (recorded in the output).
FLOW_DISCRETISATION = (
    "cell-centred finite volumes, gap constant per cell; face conductance the harmonic mean "
    "of g^3 (two half-cells in series), inlet/outlet faces one half-cell; Couette flux of a "
    "face the series value of its two half-cells; components by "
    "scipy.sparse.csgraph.connected_components (4-neighbours, periodic across)")
#: The linear solvers as recorded in the output (flow_factor_solver).
FLOW_SOLVER = {
    "direct": "direct: sparse Cholesky by geometric nested dissection with dense fronts "
              "(roughcli.lubrication.nested), the interior of the grid factorised once for "
              "phi_x, phi_y and phi_s",
    "amg": "amg: conjugate gradients (rtol 1e-11) preconditioned by a pyamg Ruge-Stueben "
           "V-cycle, three solves",
}
FLOW_METHODS = ("direct", "amg")
#: The default method is "direct" while its memory estimate
#: (:func:`roughcli.lubrication.nested.memory_mib`: 640 MiB for 702 x 702, 1.6 GiB for
#: 1024 x 1024, 6.6 GiB for 2048 x 2048, growing as n log n, and as (nx + ny)^2 for the
#: frame of a long narrow map) stays within this, else "amg" (memory proportional to the
#: cells; the choice is recorded in the output).
DIRECT_MEMORY_MIB = 1536.0
#: Measured peak RSS of the flow factors above the areal solve's, on the liner's solved
#: gap at 20 MPa (702 x 702, one BLAS thread; VmHWM reset after the contact solve): direct
#: 758 MiB against nested.memory_mib's 639 (x 1.19; on a 512^2 map x 0.97, hence 1.1),
#: AMG-CG 571 MiB (1215 B per node). The areal --memory-budget estimate adds them when
#: flow factors are asked for (tests/test_areal_cli.py measures a 512^2 sweep's RSS).
FLOW_DIRECT_MEMORY_FACTOR = 1.1
FLOW_AMG_BYTES_PER_NODE = 1250.0
#: Largest relative mismatch of the flows through inlet and outlet (or every cut).
BALANCE_RTOL = 1e-6
_CG_RTOL = 1e-11  # 1e-9 left 2e-6 between inlet and outlet near percolation (a 24^2
# sweep map of tests/test_description.py; 1.1e-7 with 1e-10), 1e-7 2e-5 on the liner;
# 1e-10 left 1.2e-6 on the 72^2 islands at 48 % contact of tests/test_nested.py on one
# machine (deterministic there, not on another: round-off of the BLAS kernels); 1e-11
# costs 10-20 % more AMG CPU on the liner (bench_flow.py --amg --no-sweep)
_AMG_THETA = 0.1  # classical strength threshold of the Ruge-Stueben hierarchy


@dataclass(frozen=True)
class FlowFactors:
    """Flow factors of one gap field."""

    phi_x: float            # pressure flow factor along x [1]
    phi_y: float            # pressure flow factor along y [1]
    phi_s: float            # shear flow factor, smooth face sliding along +x [1]
    mean_gap: float         # h [mm], contacts counted as 0
    sigma: float            # Sq of the solved surface [mm]
    contact_fraction: float  # share of nodes with g = 0 [1]
    percolates_x: bool      # an open path joins x = 0 and x = Lx
    percolates_y: bool
    method: str             # linear solver: amg or direct


def solved_gap(final_gap, contact) -> np.ndarray:
    """The gap field for the flow: the solved final gap, 0 on contact nodes, clipped at 0.

    The contact solver leaves |e| <= tol on contact nodes and may leave round-off below 0
    elsewhere; both become exactly 0 (impermeable) or non-negative.
    """
    g = np.array(final_gap, dtype=float)
    g[np.asarray(contact, dtype=bool)] = 0.0
    return np.maximum(g, 0.0)


def choose_method(ny: int, nx: int) -> str:
    """The default linear solver for an (ny, nx) gap: "direct" within
    :data:`DIRECT_MEMORY_MIB`, else "amg"."""
    from roughcli.lubrication.nested import memory_mib

    return "direct" if memory_mib(ny, nx) <= DIRECT_MEMORY_MIB else "amg"


def flow_memory_mib(ny: int, nx: int, method: str | None = None) -> float:
    """Peak memory [MiB] of the flow factors of one (ny, nx) gap on top of the areal
    solve (the areal sweep holds both): for "direct" the factor's estimate
    (:func:`roughcli.lubrication.nested.memory_mib`) x :data:`FLOW_DIRECT_MEMORY_FACTOR`,
    for "amg" :data:`FLOW_AMG_BYTES_PER_NODE` per node; None: :func:`choose_method`."""
    from roughcli.lubrication.nested import memory_mib

    method = method or choose_method(ny, nx)
    if method == "direct":
        return FLOW_DIRECT_MEMORY_FACTOR * memory_mib(ny, nx)
    return FLOW_AMG_BYTES_PER_NODE * ny * nx / 2**20


def solver_description(method: str) -> str:
    """The output's text for ``method``, with the check that every solve passes."""
    return (FLOW_SOLVER[method] + "; flows through inlet and outlet (phi_s: every "
            "cross-section) agree to 1e-6")


def _check(gap, dx, dy, method) -> tuple[np.ndarray, str]:
    g = np.asarray(gap, dtype=float)
    if g.ndim != 2 or min(g.shape) < 1:
        raise ParameterError(f"`gap` must be a 2-D (ny, nx) array, got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ParameterError("`gap` has NaN or Inf values: give the solved gap of a "
                             "successful step")
    if np.any(g < 0):
        raise ParameterError(f"`gap` must be >= 0 (0 on contact nodes), got min {g.min():.6g}; "
                             f"use solved_gap(final_gap, contact)")
    for name, v in (("dx", dx), ("dy", dy)):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"`{name}` must be a positive spacing in mm, got {v!r}")
    if method is None:
        method = choose_method(*g.shape)
    if method not in FLOW_METHODS:
        raise ParameterError(f"`method` must be one of {', '.join(FLOW_METHODS)} (or None: "
                             f"chosen by size), got {method!r}")
    return g, method


def _face(ga, gb):
    """Harmonic-mean conductance of g^3 and the series Couette gap of two half-cells.

    Returns (K, G) with K = 2 ca cb / (ca + cb), ca = ga^3, and the effective Couette gap
    G = (ga^-2 + gb^-2) / (ga^-3 + gb^-3) = K (ga^-2 + gb^-2) / 2 (the face's Couette
    flux is U G / 2); both 0 where either cell is closed.
    """
    ca, cb = ga**3, gb**3
    s = ca + cb
    pos = (ga > 0) & (gb > 0)
    k = np.zeros_like(s)
    k[pos] = 2.0 * ca[pos] * cb[pos] / s[pos]
    ks = np.zeros_like(s)
    ks[pos] = ga[pos] * gb[pos] * (ga[pos]**2 + gb[pos]**2) / s[pos]
    return k, ks


def _graph(tx, ty, ny, nx, periodic_x):
    """Symmetric weight matrix W of the cell graph (faces with positive conductance).

    ``tx`` (ny, nx or nx-1) joins (j, i) and (j, i+1 mod nx); ``ty`` (ny, nx) joins (j, i)
    and (j+1 mod ny, i).
    """
    import scipy.sparse as sp

    idx = np.arange(ny * nx).reshape(ny, nx)
    a = [idx[:, :tx.shape[1]].ravel(), idx.ravel()]
    b = [np.roll(idx, -1, axis=1)[:, :tx.shape[1]].ravel(), np.roll(idx, -1, axis=0).ravel()]
    w = [tx.ravel(), ty.ravel()]
    if not periodic_x:
        assert tx.shape[1] == nx - 1
    a, b, w = np.concatenate(a), np.concatenate(b), np.concatenate(w)
    keep = (w > 0) & (a != b)  # a single row or column: the periodic face joins a cell to itself
    a, b, w = a[keep], b[keep], w[keep]
    n = ny * nx
    upper = sp.coo_matrix((w, (a, b)), shape=(n, n))
    return (upper + upper.T).tocsr()


def _laplacian(weights, nodes):
    """L = D - W restricted to ``nodes`` (bool mask), CSR."""
    import scipy.sparse as sp

    sub = weights[nodes][:, nodes]
    degree = np.asarray(weights[nodes].sum(axis=1)).ravel()  # edges leave no component
    return (sp.diags(degree) - sub).tocsr()


def _amg_options():
    """pyamg set-up of the preconditioner (see the module docstring for the measurements)."""
    return dict(strength=("classical", {"theta": _AMG_THETA}),
                presmoother=("gauss_seidel", {"sweep": "forward"}),
                postsmoother=("gauss_seidel", {"sweep": "backward"}))


def _v_cycle(ml):
    """The V-cycle of pyamg's hierarchy ``ml`` as a preconditioner (a LinearOperator).

    The same cycle as ``ml.aspreconditioner(cycle="V")`` (identical output), without the
    residual norms pyamg's ``solve`` computes around it (two fine-level products a call).
    """
    from scipy.sparse.linalg import LinearOperator

    levels = ml.levels

    def cycle(i, b):
        lvl = levels[i]
        if i == len(levels) - 1:
            return np.asarray(ml.coarse_solver(lvl.A, b)).reshape(b.shape)
        x = np.zeros_like(b)
        lvl.presmoother(lvl.A, x, b)
        x += lvl.P @ cycle(i + 1, lvl.R @ (b - lvl.A @ x))
        lvl.postsmoother(lvl.A, x, b)
        return x

    n = levels[0].A.shape[0]
    return LinearOperator((n, n), matvec=lambda r: cycle(0, np.ravel(r)), dtype=float)


def _solve(matrix, rhs, method, x0=None, floating=None):
    """Solve the SPD system; ``x0`` is the initial guess of the iterative solve.

    ``floating`` (amg only): mask of the unknowns of the one component of a singular graph
    Laplacian whose rows sum to 0 there (the others are pinned); the right-hand side is made
    consistent (its round-off component along the null vector removed) and CG solves the
    singular system.
    """
    if matrix.shape[0] == 0:
        return np.zeros(0)
    try:
        import pyamg
    except ImportError:
        raise MissingDependencyError(
            "flow factors with method='amg' need pyamg (a dependency of roughcontact): "
            "pip install pyamg, or use method='direct'") from None
    from scipy.sparse.linalg import cg

    # Jacobi scaling first: the conductances g^3 span many decades near contacts
    d = 1.0 / np.sqrt(matrix.diagonal())
    scaled = matrix.tocsr(copy=True)
    rows = np.repeat(np.arange(scaled.shape[0]), np.diff(scaled.indptr))
    scaled.data *= d[rows] * d[scaled.indices]
    b = rhs * d
    if floating is not None:  # null vector of the scaled matrix: sqrt(diag) on the component
        v = np.where(floating, 1.0 / d, 0.0)
        b = b - v * (b @ v) / (v @ v)
    ml = pyamg.ruge_stuben_solver(scaled, **_amg_options())
    y, info = cg(scaled, b, x0=None if x0 is None else x0 / d, rtol=_CG_RTOL,
                 maxiter=2000, M=_v_cycle(ml))
    if info != 0:
        raise SolverError(f"flow factors: AMG-preconditioned CG did not converge in 2000 "
                          f"iterations (info {info}); retry with method='direct'")
    return y * d


class _DirectSystem:
    """The three Reynolds problems of one normalised gap on the shared factorisation.

    All three have the same conductances inside the frame (the grid's edge rows and
    columns); :class:`~roughcli.lubrication.nested.GridFactor` eliminates the interior once,
    and each problem factorises only its frame's dense Schur complement.
    """

    def __init__(self, g, dx, dy):
        from roughcli.lubrication.nested import GridFactor, frame_nodes

        ny, nx = g.shape
        self.g, self.dx, self.dy, self.shape = g, dx, dy, (ny, nx)
        kx, self.ksx = _face(g, np.roll(g, -1, axis=1))  # face (j, i+1/2), periodic
        ky, _ = _face(g, np.roll(g, -1, axis=0))          # face (j+1/2, i), periodic
        self.tx, self.ty = kx * (dy / dx), ky * (dx / dy)
        if nx == 1:  # the periodic face joins a cell to itself: no flow
            self.tx[:] = 0.0
        if ny == 1:
            self.ty[:] = 0.0
        self.open = g > 0
        self.frame = frame_nodes(ny, nx)
        on_frame = np.zeros(ny * nx, dtype=bool)
        on_frame[self.frame] = True
        self.on_frame = on_frame
        # components of the periodic graph that touch no frame cell float in all three
        # problems: one pinned cell each, shared; the others are pinned per problem
        labels = self.labels = _face_components(self.tx, self.ty)
        fixed = ~self.open.ravel()
        comps, first = np.unique(labels[~fixed], return_index=True)
        touches = np.isin(comps, labels[on_frame & ~fixed])
        fixed[np.flatnonzero(~fixed)[first[~touches]]] = True
        self.fixed = fixed
        d = self._diagonal(self.tx, self.ty, 0.0)
        self.scale = 1.0 / np.sqrt(np.where(fixed | (d.ravel() <= 0), 1.0, d.ravel()))
        off_x, off_y = self._off(self.tx, self.ty, fixed)
        self.factor = GridFactor(np.ones((ny, nx)), off_x, off_y)
        # the faces with both cells on the frame (wrap faces among them): the only
        # couplings each problem assembles itself, as (face, cell a, cell b) per direction
        where = np.full(ny * nx, -1)
        where[self.frame] = np.arange(self.frame.size)
        idx = np.arange(ny * nx).reshape(ny, nx)
        self._frame_faces = []
        for b in (np.roll(idx, -1, axis=1).ravel(), np.roll(idx, -1, axis=0).ravel()):
            a = idx.ravel()
            k = np.flatnonzero((where[a] >= 0) & (where[b] >= 0) & (a != b))
            self._frame_faces.append((k, a[k], b[k], where[a[k]], where[b[k]]))

    @staticmethod
    def _diagonal(tx, ty, dirichlet):
        return tx + np.roll(tx, 1, axis=1) + ty + np.roll(ty, 1, axis=0) + dirichlet

    def _off(self, tx, ty, fixed):
        ny, nx = self.shape
        s, f = self.scale.reshape(ny, nx), fixed.reshape(ny, nx)
        off_x = np.where(f | np.roll(f, -1, axis=1), 0.0, -tx * s * np.roll(s, -1, axis=1))
        off_y = np.where(f | np.roll(f, -1, axis=0), 0.0, -ty * s * np.roll(s, -1, axis=0))
        return off_x, off_y

    def setup(self, tx, ty, dirichlet, rhs, labels):
        """The problem (L(tx, ty) + diag(dirichlet)) p = rhs, floating components pinned.

        ``tx``/``ty`` differ from the periodic faces only on wrap faces (frame to frame)
        and ``dirichlet`` only on frame cells; ``labels`` are the components of their
        graph (flat). Returns (the frame's Cholesky factor, the scaled right-hand side,
        the frame's fixed cells) for :meth:`solve_all`.
        """
        import scipy.linalg as sl

        ny, nx = self.shape
        fixed = self.fixed.copy()
        held = np.unique(labels[dirichlet.ravel() > 0])  # components with an inlet/outlet
        free_frame = self.on_frame & ~fixed & ~np.isin(labels, held)
        _, first = np.unique(labels[free_frame], return_index=True)
        fixed[np.flatnonzero(free_frame)[first]] = True  # one pin per floating component
        frame, s = self.frame, self.scale
        d = self._diagonal(tx, ty, dirichlet).ravel()
        m = self.factor.frame_update.copy()
        for w, (k, a, b, fa, fb) in zip((tx.ravel(), ty.ravel()), self._frame_faces):
            v = np.where(fixed[a] | fixed[b], 0.0, -w[k] * s[a] * s[b])
            np.add.at(m, (fa, fb), v)  # two faces may join the same cells (nx or ny = 2)
            np.add.at(m, (fb, fa), v)
        fixed_f = fixed[frame]
        m[fixed_f, :] = 0.0
        m[:, fixed_f] = 0.0
        m[np.arange(frame.size), np.arange(frame.size)] += np.where(
            fixed_f, 1.0, d[frame] * s[frame] ** 2)
        try:
            root = sl.cho_factor(m, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            raise SolverError("flow factors: the frame's Schur complement is not positive "
                              "definite (direct solve)") from None
        return root, np.where(fixed, 0.0, rhs.ravel()) * s, fixed_f

    def solve_all(self, problems):
        """p (ny, nx) of each :meth:`setup` problem: one pass through the interior's factors
        for all right-hand sides together (they share it), one frame solve each."""
        import scipy.linalg as sl

        ny, nx = self.shape
        y, zs = self.factor.forward(np.stack([b for _, b, _ in problems], axis=1))
        x_frame = np.stack([
            sl.cho_solve(root, np.where(fixed_f, 0.0, y[self.frame, k]),  # pins stay 0
                         check_finite=False)
            for k, (root, _, fixed_f) in enumerate(problems)], axis=1)
        x = self.factor.backward(zs, x_frame) * self.scale[:, None]
        return [x[:, k].reshape(ny, nx) for k in range(len(problems))]

    def pressure(self, direction):
        """phi along x or y (h = 1 normalisation); 0 without percolation."""
        problem = self.pressure_problem(direction)
        return problem if isinstance(problem, float) else problem[1](
            self.solve_all([problem[0]])[0])

    def pressure_problem(self, direction):
        """0.0 without percolation, else (the :meth:`setup` problem, p -> phi)."""
        ny, nx = self.shape
        g, dx, dy = self.g, self.dx, self.dy
        tx, ty = self.tx.copy(), self.ty.copy()
        dirichlet = np.zeros((ny, nx))
        if direction == "x":
            tx[:, -1] = 0.0  # no wrap face: inlet and outlet
            t_in = g[:, 0] ** 3 * (dy / (0.5 * dx))
            t_out = g[:, -1] ** 3 * (dy / (0.5 * dx))
            dirichlet[:, 0] += t_in
            dirichlet[:, -1] += t_out
        else:
            ty[-1, :] = 0.0
            t_in = g[0, :] ** 3 * (dx / (0.5 * dy))
            t_out = g[-1, :] ** 3 * (dx / (0.5 * dy))
            dirichlet[0, :] += t_in
            dirichlet[-1, :] += t_out
        flat = _face_components(tx, ty)
        labels = flat.reshape(ny, nx)
        first, last = ((labels[:, 0], labels[:, -1]) if direction == "x"
                       else (labels[0, :], labels[-1, :]))
        joined = np.intersect1d(first[t_in > 0], last[t_out > 0])
        if joined.size == 0:
            return 0.0
        rhs = np.zeros((ny, nx))
        if direction == "x":
            rhs[:, 0] = t_in
        else:
            rhs[0, :] = t_in
        active = np.isin(labels, joined)

        def phi(p):
            if direction == "x":
                a_in, a_out, p_in, p_out = active[:, 0], active[:, -1], p[:, 0], p[:, -1]
                width, length = ny * dy, nx * dx
            else:
                a_in, a_out, p_in, p_out = active[0, :], active[-1, :], p[0, :], p[-1, :]
                width, length = nx * dx, ny * dy
            q_in = float(np.sum(t_in[a_in] * (1.0 - p_in[a_in])))
            q_out = float(np.sum(t_out[a_out] * p_out[a_out]))
            _check_balance(q_in, q_out)
            return 0.5 * (q_in + q_out) / width * length  # / (h^3 / L) with h = 1

        return self.setup(tx, ty, dirichlet, rhs, flat), phi

    def shear(self):
        """2 q / U - 1 (h = 1): the mean shear flow of the periodic problem."""
        problem, flow = self.shear_problem()
        return flow(self.solve_all([problem])[0])

    def shear_problem(self):
        """(the :meth:`setup` problem, p -> 2 q / U - 1)."""
        ny, nx = self.shape
        couette = 0.5 * self.ksx * self.dy  # U G / 2 through the face (j, i+1/2), U = 1
        if nx == 1:
            couette = np.zeros_like(couette)
        rhs = np.roll(couette, 1, axis=1) - couette
        problem = self.setup(self.tx, self.ty, np.zeros((ny, nx)), rhs, self.labels)
        return problem, lambda p: _shear_flow(p, self.tx, couette, ny, self.dy)

    def all_three(self):
        """(phi_x, phi_y, 2 q / U - 1): the three problems through one pass."""
        problems = [self.pressure_problem("x"), self.pressure_problem("y"),
                    self.shear_problem()]
        solve = [p for p in problems if not isinstance(p, float)]
        pressures = iter(self.solve_all([p[0] for p in solve]))
        return tuple(p if isinstance(p, float) else p[1](next(pressures)) for p in problems)


def _face_components(tx, ty):
    """Component labels (flat) of the cells joined by faces of positive conductance.

    ``tx[j, i]`` joins (j, i) and (j, i+1 mod nx), ``ty[j, i]`` (j, i) and (j+1 mod ny, i);
    the same partition as :func:`_components` of :func:`_graph`, from a one-way graph
    (weak connectivity: no transpose to add).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    ny, nx = tx.shape
    ex, ey = np.flatnonzero(tx > 0), np.flatnonzero(ty > 0)
    jx, ix = np.divmod(ex, nx)
    jy, iy = np.divmod(ey, nx)
    a = np.concatenate([ex, ey])
    b = np.concatenate([jx * nx + (ix + 1) % nx, ((jy + 1) % ny) * nx + iy])
    graph = sp.csr_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(ny * nx,) * 2)
    return connected_components(graph, directed=True, connection="weak")[1]


def _check_balance(q_in, q_out):
    if not abs(q_in - q_out) <= BALANCE_RTOL * max(abs(q_in), abs(q_out)):
        raise SolverError(f"flow factors: inlet flow {q_in:.9g} and outlet flow {q_out:.9g} "
                          f"differ by more than {BALANCE_RTOL:g} (linear solve not converged)")


def _shear_flow(p, tx, couette, ny, dy):
    """2 q / U - 1 from the periodic pressure p (h = 1), with the cross-section check."""
    flux = tx * (p - np.roll(p, -1, axis=1)) + couette  # through face (j, i+1/2), +x
    cuts = flux.sum(axis=0)                             # every cross-section, same total
    scale = max(float(np.abs(cuts).max()), float(np.abs(couette).sum(axis=0).max()))
    if scale > 0 and float(np.ptp(cuts)) > BALANCE_RTOL * scale:
        raise SolverError(f"flow factors: the shear flow through the cross-sections varies "
                          f"by {float(np.ptp(cuts)) / scale:.3g} (> {BALANCE_RTOL:g}; linear "
                          f"solve not converged)")
    q = float(cuts.mean()) / (ny * dy)  # mean flow per unit width, in units of U h
    return 2.0 * q - 1.0


def _components(weights):
    from scipy.sparse.csgraph import connected_components

    return connected_components(weights, directed=False)[1]


def _pressure_x(g, dx, dy, method):
    """phi along axis 1 of ``g`` (normalised so that h = 1); 0 without percolation."""
    ny, nx = g.shape
    kx, _ = _face(g[:, :-1], g[:, 1:])
    ky, _ = _face(g, np.roll(g, -1, axis=0))
    weights = _graph(kx * (dy / dx), ky * (dx / dy), ny, nx, periodic_x=False)
    labels = _components(weights).reshape(ny, nx)
    tin = g[:, 0] ** 3 * (dy / (0.5 * dx))
    tout = g[:, -1] ** 3 * (dy / (0.5 * dx))
    joined = np.intersect1d(labels[:, 0][tin > 0], labels[:, -1][tout > 0])
    if joined.size == 0:
        return 0.0, False
    active = np.isin(labels, joined)
    bin_, bout = np.zeros((ny, nx)), np.zeros((ny, nx))
    bin_[:, 0], bout[:, -1] = tin, tout
    mask = active.ravel()
    import scipy.sparse as sp

    matrix = _laplacian(weights, mask) + sp.diags((bin_ + bout).ravel()[mask])
    p = np.zeros(ny * nx)
    linear = np.broadcast_to(1.0 - (np.arange(nx) + 0.5) / nx, (ny, nx))  # initial guess
    p[mask] = _solve(matrix.tocsr(), bin_.ravel()[mask], method, linear.ravel()[mask])
    p = p.reshape(ny, nx)
    q_in = float(np.sum(tin[active[:, 0]] * (1.0 - p[active[:, 0], 0])))
    q_out = float(np.sum(tout[active[:, -1]] * p[active[:, -1], -1]))
    _check_balance(q_in, q_out)
    q = 0.5 * (q_in + q_out) / (ny * dy)  # mean over y of the flow per unit width
    return q * (nx * dx), True  # / (h^3 / Lx) with h = 1


def _normalised(g):
    h = float(np.mean(g))
    return h, (g / h if h > 0 else g)


def pressure_flow_factor(gap, dx: float, dy: float, *, direction: str = "x",
                         method: str | None = None) -> float:
    """Pressure flow factor phi_x (``direction="x"``) or phi_y of the gap field.

    Parameters
    ----------
    gap : ndarray, shape (ny, nx) [mm]
        g >= 0, 0 on contact nodes (see :func:`solved_gap`).
    dx, dy : float [mm]
        Grid spacing along x (axis 1) and y (axis 0).
    direction : "x" or "y"
        Flow direction; the other one is periodic.
    method : "direct", "amg" or None (default: :func:`choose_method`)
        Linear solver (see the module docstring).

    Returns
    -------
    float
        phi [1]; 0 when no open path joins inlet and outlet (percolation).
    """
    g, method = _check(gap, dx, dy, method)
    if direction not in ("x", "y"):
        raise ParameterError(f"`direction` must be 'x' or 'y', got {direction!r}")
    h, gn = _normalised(g)
    if h == 0:
        return 0.0
    if method == "direct":
        return _DirectSystem(gn, dx, dy).pressure(direction)
    if direction == "y":
        gn, dx, dy = gn.T, dy, dx
    return _pressure_x(np.ascontiguousarray(gn), dx, dy, method)[0]


def shear_flow_factor(gap, dx: float, dy: float, sigma: float, *,
                      method: str | None = None) -> float:
    """Shear flow factor phi_s (smooth face sliding along +x over the stationary surface).

    ``sigma`` [mm] is Sq of the solved surface. Returns (2 q / U - h) / sigma [1].
    """
    g, method = _check(gap, dx, dy, method)
    if not (math.isfinite(sigma) and sigma > 0):
        raise ParameterError(f"`sigma` must be a positive Sq in mm, got {sigma!r}")
    h, gn = _normalised(g)
    if h == 0:
        return 0.0
    if method == "direct":
        return h * _DirectSystem(gn, dx, dy).shear() / sigma
    ny, nx = gn.shape
    kx, ksx = _face(gn, np.roll(gn, -1, axis=1))   # face (j, i+1/2), periodic
    ky, _ = _face(gn, np.roll(gn, -1, axis=0))
    tx = kx * (dy / dx)
    couette = 0.5 * ksx * dy                       # U G / 2 through the face, U = 1
    weights = _graph(tx if nx > 1 else np.zeros((ny, nx)), ky * (dx / dy), ny, nx,
                     periodic_x=True)
    labels = _components(weights)
    open_ = (gn > 0).ravel()
    # cell balance: (L p)_i = C_{i-1/2} - C_{i+1/2}; closed cells are not unknowns
    rhs = (np.roll(couette, 1, axis=1) - couette).ravel()
    p = np.zeros(ny * nx)
    # one pinned node (p = 0) per component of open cells, except (amg) the largest one:
    # AMG-CG solves that one singular but consistent (its right-hand side sums to 0, p up
    # to a constant, which the flux does not see) in fewer iterations than with a pinned
    # node (66 against 105 on the liner's first 350^2); with many floating components at
    # once (islands of a closing gap) pyamg's Ruge-Stueben CG stalled, hence only one.
    comps, first, size = np.unique(labels[open_], return_index=True, return_counts=True)
    pinned = np.zeros(ny * nx, dtype=bool)
    keep = np.ones(comps.size, dtype=bool)
    singular = method == "amg" and comps.size > 0 and size.max() > 1
    if singular:
        keep[np.argmax(size)] = False
    pinned[np.flatnonzero(open_)[first[keep]]] = True
    free = open_ & ~pinned
    floating = labels[free] == comps[np.argmax(size)] if singular else None
    p[free] = _solve(_laplacian(weights, free), rhs[free], method, floating=floating)
    return h * _shear_flow(p.reshape(ny, nx), tx, couette, ny, dy) / sigma


def percolates(gap, direction: str = "x") -> bool:
    """True when open cells (g > 0, 4-neighbours, periodic across) join the two edges.

    ``direction="x"``: the edges x = 0 and x = Lx (periodic in y); "y" likewise.
    """
    g = np.asarray(gap, dtype=float)
    if direction not in ("x", "y"):
        raise ParameterError(f"`direction` must be 'x' or 'y', got {direction!r}")
    if direction == "y":
        g = g.T
    ny, nx = g.shape
    o = (g > 0).astype(float)
    weights = _graph(o[:, :-1] * o[:, 1:], o * np.roll(o, -1, axis=0), ny, nx,
                     periodic_x=False)
    labels = _components(weights).reshape(ny, nx)
    return bool(np.intersect1d(labels[:, 0][g[:, 0] > 0], labels[:, -1][g[:, -1] > 0]).size)


def flow_factors(gap, dx: float, dy: float, sigma: float, *,
                 method: str | None = None) -> FlowFactors:
    """phi_x, phi_y and phi_s of one gap field (see the module docstring).

    Parameters
    ----------
    gap : ndarray, shape (ny, nx) [mm]
        The solved gap, >= 0 and 0 on contact nodes (:func:`solved_gap`).
    dx, dy : float [mm]
        Grid spacing.
    sigma : float [mm]
        Sq of the solved surface (composite for two measured surfaces).
    method : "direct", "amg" or None (default: :func:`choose_method`)
        Linear solver (see the module docstring); "direct" factorises the interior of
        the grid once for the three problems.
    """
    g, method = _check(gap, dx, dy, method)
    if not (math.isfinite(sigma) and sigma > 0):
        raise ParameterError(f"`sigma` must be a positive Sq in mm, got {sigma!r}")
    h, gn = _normalised(g)
    if method == "direct" and h > 0:
        # one interior factorisation and one pass through it for the three problems
        phi_x, phi_y, shear = _DirectSystem(gn, dx, dy).all_three()
        phi_s = h * shear / sigma
    else:
        phi_x = pressure_flow_factor(g, dx, dy, direction="x", method=method)
        phi_y = pressure_flow_factor(g, dx, dy, direction="y", method=method)
        phi_s = shear_flow_factor(g, dx, dy, sigma, method=method)
    return FlowFactors(phi_x=phi_x, phi_y=phi_y, phi_s=phi_s, mean_gap=float(np.mean(g)),
                       sigma=float(sigma), contact_fraction=float(np.mean(g == 0)),
                       percolates_x=phi_x > 0, percolates_y=phi_y > 0, method=method)


def patir_cheng(h_over_sigma):
    """Patir and Cheng's (1978) isotropic fit phi = 1 - 0.9 exp(-0.56 h/sigma) (SPEC 13)."""
    return 1.0 - 0.9 * np.exp(-0.56 * np.asarray(h_over_sigma, dtype=float))


def percolation_point(phi_x, phi_y) -> int:
    """Index of the first step where phi_x or phi_y is zero; -1 if the flow never stops.

    NaN (a failed step) counts as not zero.
    """
    px, py = np.asarray(phi_x, dtype=float), np.asarray(phi_y, dtype=float)
    stopped = np.flatnonzero((px == 0) | (py == 0))
    return int(stopped[0]) if stopped.size else -1
