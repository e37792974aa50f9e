"""Direct solver of the flow factors' grid Laplacians: nested dissection, dense fronts.

The three Reynolds problems of :mod:`roughcli.lubrication.flow` (phi_x, phi_y, phi_s) live
on the same (ny, nx) grid of cells with the same face conductances; they differ only in
what happens on the grid's edge rows and columns (the *frame*): which periodic wrap faces
exist, where the inlet/outlet conditions add to the diagonal, and where a floating
component is pinned. So one factorisation of everything inside the frame serves all three,
and only the frame's dense Schur complement (about 2 (nx + ny) unknowns) is factorised per
problem.

Elimination order: geometric nested dissection of the interior box (rows 1..ny-2, columns
1..nx-2): a box is split by its middle row or column (the longer side) into two halves
that are eliminated first, down to boxes of at most ``LEAF`` cells, which are eliminated
whole; the frame comes last. On a 2-D grid this gives O(n log n) fill and O(n^1.5) flops
(George 1973). Each box's *front* is its separator plus its ring (the cells just outside
the box), a dense symmetric matrix assembled from the matrix entries of the separator and
the update matrices of the two halves (multifrontal method); it is eliminated by a dense
Cholesky factorisation. All boxes of one shape have the same front pattern, so they are
eliminated together as one stack of dense matrices (numpy's batched Cholesky, inverse and
matrix products, LAPACK/BLAS underneath): a few dozen array operations for the whole grid
instead of one Python step per box.

The matrix is given in symmetric (Jacobi) scaling, unit diagonal: the conductances g^3
span many decades near contacts. Closed cells (no flow) and pinned cells (p = 0, one per
floating component) are *fixed*: unit diagonal, no couplings, right-hand side 0, so the
grid keeps its shape. A front that is not positive definite raises
:class:`~roughcli.errors.SolverError`. Nothing here prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from roughcli.errors import SolverError

__all__ = ["LEAF", "GridFactor", "frame_nodes", "memory_mib"]

#: Boxes of at most this many cells are eliminated whole (no further split).
LEAF = 30


@dataclass(frozen=True)
class _Template:
    """The front pattern of every box of one shape (h, w), in box coordinates."""

    sep: np.ndarray          # (s, 2) cells eliminated at this box
    ring: np.ndarray         # (r, 2) cells just outside the box: top, bottom, left, right
    children: tuple          # ((h, w, dy, dx), ...) the two halves and their offsets
    child_maps: tuple        # for each child, its ring's runs in this front (_runs)
    pair_a: np.ndarray       # front positions of the couplings of the separator cells
    pair_b: np.ndarray
    pair_y: np.ndarray       # box coordinates of the face of each coupling
    pair_x: np.ndarray
    pair_is_x: np.ndarray    # True: an x-face (conductance array of the x-faces)


@lru_cache(maxsize=512)
def _template(h: int, w: int) -> _Template:
    if h * w <= LEAF:
        sep = [(a, b) for a in range(h) for b in range(w)]
        children = ()
    elif w >= h:
        m = w // 2
        sep = [(a, m) for a in range(h)]
        children = ((h, m, 0, 0), (h, w - m - 1, 0, m + 1))
    else:
        m = h // 2
        sep = [(m, b) for b in range(w)]
        children = ((m, w, 0, 0), (h - m - 1, w, m + 1, 0))
    ring = _ring(h, w)
    front = sep + ring
    pos = {c: i for i, c in enumerate(front)}
    maps = tuple(_runs([pos[(y + dy, x + dx)] for y, x in _ring(ch, cw)])
                 for ch, cw, dy, dx in children)
    pairs = []
    for ia, (y, x) in enumerate(sep):
        for ny_, nx_, fy, fx, is_x in ((y, x + 1, y, x, True), (y, x - 1, y, x - 1, True),
                                       (y + 1, x, y, x, False), (y - 1, x, y - 1, x, False)):
            ib = pos.get((ny_, nx_))
            if ib is not None:
                pairs.append((ia, ib, fy, fx, is_x))
    pa, pb, py, px, pk = (np.array(v) for v in zip(*pairs)) if pairs else ([],) * 5
    return _Template(np.array(sep, dtype=np.intp).reshape(-1, 2),
                     np.array(ring, dtype=np.intp).reshape(-1, 2), children, maps,
                     np.asarray(pa, dtype=np.intp), np.asarray(pb, dtype=np.intp),
                     np.asarray(py, dtype=np.intp), np.asarray(px, dtype=np.intp),
                     np.asarray(pk, dtype=bool))


def _runs(positions):
    """Runs of consecutive positions: ((start in the child, start in the front, length), ...).

    A child's ring is four straight pieces of its parent's front, so its update matrix is
    added as a few rectangular blocks (slices) instead of element by element.
    """
    runs, start = [], 0
    for k in range(1, len(positions) + 1):
        if k == len(positions) or positions[k] != positions[k - 1] + 1:
            runs.append((start, positions[start], k - start))
            start = k
    return tuple(runs)


def _ring(h, w):
    return ([(-1, b) for b in range(w)] + [(h, b) for b in range(w)]
            + [(a, -1) for a in range(h)] + [(a, w) for a in range(h)])


@dataclass
class _Group:
    """All boxes of one shape: origins, cell ids of separators and rings, children."""

    shape: tuple
    origin_y: np.ndarray
    origin_x: np.ndarray
    kids: list                       # per child slot: index of each box's child in its group
    sep_ids: np.ndarray = field(default=None)   # (G, s) flat cell ids
    ring_ids: np.ndarray = field(default=None)  # (G, r)


@lru_cache(maxsize=8)
def _tree(ny: int, nx: int):
    """Groups of boxes of the interior (rows 1..ny-2, columns 1..nx-2), smallest first.

    Built shape by shape, largest first: every box of a shape splits the same way, so the
    halves of a whole group are two arrays of origins.
    """
    if ny < 3 or nx < 3:
        return (), None
    top = (ny - 2, nx - 2)
    pieces: dict[tuple, list] = {top: [(np.array([1]), np.array([1]))]}
    count = {top: 1}
    groups = []
    while pieces:
        shape = max(pieces, key=lambda sh: (sh[0] * sh[1], sh))
        oy = np.concatenate([p[0] for p in pieces[shape]]).astype(np.intp)
        ox = np.concatenate([p[1] for p in pieces.pop(shape)]).astype(np.intp)
        t = _template(*shape)
        kids = []
        for ch, cw, dy, dx in t.children:
            n0 = count.get((ch, cw), 0)
            pieces.setdefault((ch, cw), []).append((oy + dy, ox + dx))
            count[(ch, cw)] = n0 + oy.size
            kids.append(np.arange(n0, n0 + oy.size, dtype=np.intp))
        g = _Group(shape, oy, ox, kids)
        g.sep_ids = (oy[:, None] + t.sep[None, :, 0]) * nx + ox[:, None] + t.sep[None, :, 1]
        g.ring_ids = (oy[:, None] + t.ring[None, :, 0]) * nx + ox[:, None] + t.ring[None, :, 1]
        groups.append(g)
    return tuple(groups[::-1]), top


@lru_cache(maxsize=64)
def memory_mib(ny: int, nx: int) -> float:
    """Estimated peak memory [MiB] of :class:`GridFactor` on an (ny, nx) grid plus one
    frame factorisation: the stored factors (L^-1 and Y of every box), the front buffer,
    the largest update matrix and the frame's dense Schur complement (twice: the matrix
    and its Cholesky factor), from the box shapes alone (no tree is built).

    702 x 702: about 580 MiB (the liner's flow factors peaked at 880 MiB RSS with the
    areal solve's own 160 MiB and the process).
    """
    counts: dict[tuple, int] = {(ny - 2, nx - 2): 1} if ny >= 3 and nx >= 3 else {}
    stored = front = update = 0.0
    while counts:
        shape = max(counts, key=lambda sh: (sh[0] * sh[1], sh))
        n = counts.pop(shape)
        t = _template(*shape)
        s, r = t.sep.shape[0], t.ring.shape[0]
        stored += n * s * (s + r)
        front = max(front, n * (s + r) ** 2)
        update = max(update, n * r * r)
        for ch, cw, _, _ in t.children:
            counts[(ch, cw)] = counts.get((ch, cw), 0) + n
    nf = frame_nodes(ny, nx).size if ny * nx <= 4_000_000 else 2 * (ny + nx)
    return 8.0 * (stored + front + 2 * update + 2 * nf * nf) / 2**20


def frame_nodes(ny: int, nx: int) -> np.ndarray:
    """Flat ids of the frame: rows 0 and ny-1, then columns 0 and nx-1 between them."""
    idx = np.arange(ny * nx).reshape(ny, nx)
    if ny < 3 or nx < 3:
        return idx.ravel()
    return np.concatenate([idx[0], idx[-1], idx[1:-1, 0], idx[1:-1, -1]])


class GridFactor:
    """The interior elimination of a scaled 5-point grid matrix, shared by frame problems.

    Parameters
    ----------
    diag : ndarray (ny, nx)
        Scaled diagonal of the interior cells (1 where not fixed; fixed cells 1 too).
    off_x, off_y : ndarray (ny, nx)
        Scaled off-diagonal entries: ``off_x[j, i]`` couples (j, i) and (j, i+1),
        ``off_y[j, i]`` couples (j, i) and (j+1, i) (0 where either cell is fixed). Only
        the faces touching interior cells are read.
    """

    def __init__(self, diag, off_x, off_y):
        ny, nx = diag.shape
        self.shape = (ny, nx)
        self.groups, top = _tree(ny, nx)
        self.frame = frame_nodes(ny, nx)
        self._factors = []
        updates: dict[tuple, np.ndarray] = {}
        pending = {}
        for g in self.groups:
            for ch, cw, _, _ in _template(*g.shape).children:
                pending[(ch, cw)] = pending.get((ch, cw), 0) + 1
        # one scratch buffer for every group's fronts: fresh arrays of up to 100 MB per
        # group cost more in page faults (system time) than the products on them
        sizes = [g.sep_ids.shape[0] * (g.sep_ids.shape[1] + g.ring_ids.shape[1]) ** 2
                 for g in self.groups]
        scratch = np.empty(max(sizes, default=0))
        for g in self.groups:
            t = _template(*g.shape)
            n_boxes, s, r = g.sep_ids.shape[0], t.sep.shape[0], t.ring.shape[0]
            front = scratch[:n_boxes * (s + r) ** 2].reshape(n_boxes, s + r, s + r)
            front.fill(0.0)
            rows = np.arange(s)
            front[:, rows, rows] = diag.ravel()[g.sep_ids]
            if t.pair_a.size:
                fy = g.origin_y[:, None] + t.pair_y[None, :]
                fx = g.origin_x[:, None] + t.pair_x[None, :]
                vals = np.where(t.pair_is_x[None, :], off_x[fy, fx], off_y[fy, fx])
                front[:, t.pair_a, t.pair_b] = vals
                front[:, t.pair_b, t.pair_a] = vals
            for (ch, cw, _, _), runs, kid in zip(t.children, t.child_maps, g.kids):
                u = updates[(ch, cw)]
                if not (kid.size == u.shape[0] and np.array_equal(kid, np.arange(kid.size))):
                    u = u[kid]
                for si, di, li in runs:
                    for sj, dj, lj in runs:
                        front[:, di:di + li, dj:dj + lj] += u[:, si:si + li, sj:sj + lj]
                pending[(ch, cw)] -= 1
                if pending[(ch, cw)] == 0:
                    del updates[(ch, cw)]
            linv, y, updates[g.shape] = _eliminate(front, s)
            self._factors.append((linv, y))
        #: how many float64 values the stored factors hold (L^-1 and Y of every box)
        self.stored_values = sum(linv.size + y.size for linv, y in self._factors)
        # the interior's contribution to the frame's Schur complement
        nf = self.frame.size
        self.frame_update = np.zeros((nf, nf))
        if top is not None:
            where = np.full(ny * nx, -1)
            where[self.frame] = np.arange(nf)
            m = where[self.groups[-1].ring_ids[0]]
            self.frame_update[m[:, None], m[None, :]] = updates[top][0]

    def forward(self, b):
        """Eliminate the interior from the scaled right-hand sides ``b`` (ny nx, k), copied.

        Returns (y, z): ``y`` with the frame rows reduced, ``z`` the stored interior parts.
        """
        y = np.array(b, dtype=float)
        k = y.shape[1]
        zs = []
        for g, (linv, yy) in zip(self.groups, self._factors):
            z = linv @ y[g.sep_ids]                                  # (G, s, k)
            np.add.at(y, g.ring_ids.ravel(), -(np.swapaxes(yy, 1, 2) @ z).reshape(-1, k))
            zs.append(z)
        return y, zs

    def backward(self, zs, x_frame):
        """The full scaled solutions (ny nx, k) from the interior parts and the frame's."""
        ny, nx = self.shape
        x = np.zeros((ny * nx, x_frame.shape[1]))
        x[self.frame] = x_frame
        for g, (linv, yy), z in zip(self.groups[::-1], self._factors[::-1], zs[::-1]):
            x[g.sep_ids] = np.swapaxes(linv, 1, 2) @ (z - yy @ x[g.ring_ids])
        return x


def _eliminate(front, s):
    """Eliminate the first ``s`` unknowns of a stack of fronts.

    Returns (L^-1, Y, update) with L L' = F_ss (Cholesky), Y = L^-1 F_sr and
    update = F_rr - Y' Y, the Schur complement handed to the parent. (Measured: the
    inverse and two matrix products beat LAPACK's triangular solve and BLAS's symmetric
    rank-k update one front at a time, even on the largest front, 700 + 2800.)
    """
    try:
        chol = np.linalg.cholesky(front[:, :s, :s])
    except np.linalg.LinAlgError:
        raise SolverError("flow factors: the nested-dissection Cholesky met a front that is "
                          "not positive definite (matrix not SPD)") from None
    linv = np.linalg.inv(chol)
    y = linv @ front[:, :s, s:]
    update = np.swapaxes(y, 1, 2) @ y
    np.subtract(front[:, s:, s:], update, out=update)
    return linv, y, update
