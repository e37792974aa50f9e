"""The nested-dissection solver of the flow factors (roughcli.lubrication.nested) against
scipy's sparse LU on the same matrices, and the direct flow factors against AMG-CG.

Expected values: scipy.sparse.linalg.spsolve of the assembled matrix (an independent
solver), and method="amg" of roughcli.lubrication.flow (conjugate gradients, its own
code path: matrices reduced to the percolating cells, no frame, no nested dissection).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from roughcli.errors import SolverError
from roughcli.lubrication.flow import DIRECT_MEMORY_MIB, choose_method, flow_factors
from roughcli.lubrication.nested import GridFactor, frame_nodes, memory_mib


def _grid_matrix(ny, nx, seed, closed=0.2):
    """A random SPD 5-point matrix on a periodic (ny, nx) grid in unit-diagonal scaling,
    with closed (fixed) cells; returns (interior couplings, full sparse matrix)."""
    rng = np.random.default_rng(seed)
    fixed = rng.random((ny, nx)) < closed
    wx, wy = rng.random((ny, nx)), rng.random((ny, nx))
    wx[fixed | np.roll(fixed, -1, axis=1)] = 0.0
    wy[fixed | np.roll(fixed, -1, axis=0)] = 0.0
    if nx == 1:
        wx[:] = 0.0
    if ny == 1:
        wy[:] = 0.0
    d = wx + np.roll(wx, 1, axis=1) + wy + np.roll(wy, 1, axis=0) + 0.05  # + a Dirichlet part
    d[fixed] = 1.0
    s = 1.0 / np.sqrt(d)
    off_x = -wx * s * np.roll(s, -1, axis=1)
    off_y = -wy * s * np.roll(s, -1, axis=0)
    idx = np.arange(ny * nx).reshape(ny, nx)
    a = np.concatenate([idx.ravel(), idx.ravel()])
    b = np.concatenate([np.roll(idx, -1, axis=1).ravel(), np.roll(idx, -1, axis=0).ravel()])
    v = np.concatenate([off_x.ravel(), off_y.ravel()])
    keep = (v != 0) & (a != b)
    upper = sp.coo_matrix((v[keep], (a[keep], b[keep])), shape=(ny * nx,) * 2)
    full = (upper + upper.T + sp.eye(ny * nx)).tocsr()
    return off_x, off_y, full


@pytest.mark.parametrize("shape", [(1, 9), (2, 7), (3, 3), (5, 40), (37, 23), (64, 64),
                                   (101, 77)])
def test_grid_factor_solves_like_sparse_lu(shape):
    ny, nx = shape
    off_x, off_y, full = _grid_matrix(ny, nx, seed=ny * nx)
    factor = GridFactor(np.ones((ny, nx)), off_x, off_y)
    frame = frame_nodes(ny, nx)
    assert np.unique(frame).size == frame.size == (
        ny * nx if min(ny, nx) < 3 else 2 * (nx + ny) - 4)
    # the frame's Schur complement: the interior's share plus the frame's own entries
    root = factor.frame_update + full[frame][:, frame].toarray()
    b = np.random.default_rng(1).standard_normal((ny * nx, 2))
    y, parts = factor.forward(b)
    x = factor.backward(parts, sl.cho_solve(sl.cho_factor(root, lower=True), y[frame]))
    assert x.shape == (ny * nx, 2)
    expected = spsolve(full.tocsc(), b)
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-11 * np.abs(expected).max())


def test_grid_factor_refuses_a_matrix_that_is_not_positive_definite():
    off_x, off_y, _ = _grid_matrix(20, 20, seed=3, closed=0.0)
    with pytest.raises(SolverError, match="not positive definite"):
        GridFactor(np.ones((20, 20)), 3.0 * off_x, 3.0 * off_y)  # couplings > diagonal


def _islands(n, seed, level):
    """A truncated smooth random field: many closed cells and fluid islands, some on the
    edges of the grid (the frame), so every pin rule of the direct solve is used."""
    rng = np.random.default_rng(seed)
    q = np.fft.fftfreq(n)
    amp = np.exp(-((q[None, :] * 9.0) ** 2 + (q[:, None] * 6.0) ** 2))
    z = np.real(np.fft.ifft2(amp * np.fft.fft2(rng.standard_normal((n, n)))))
    z /= z.std()
    return np.maximum(z - level, 0.0) * 1e-3


@pytest.mark.parametrize("level", [-1.0, 0.0, 0.1])  # contact 12 %, 44 %, 48 %
def test_direct_flow_factors_equal_amg(level):
    g = _islands(72, seed=5, level=level)
    direct = flow_factors(g, 0.01, 0.012, 1e-3, method="direct")
    amg = flow_factors(g, 0.01, 0.012, 1e-3, method="amg")
    for name in ("phi_x", "phi_y", "phi_s"):
        # to AMG-CG's own accuracy: its balance check guarantees 1e-6 near percolation
        assert getattr(direct, name) == pytest.approx(getattr(amg, name), rel=1e-6, abs=1e-12)
    assert direct.contact_fraction > (0.4 if level >= 0 else 0.1)
    assert direct.phi_x > 0  # a real comparison: flow along x near percolation too
    assert (direct.phi_y == 0) == (level >= 0)  # across: stopped at the two larger levels


@pytest.mark.parametrize("shape", [(200, 160), (30, 900)])
def test_memory_estimate_against_the_traced_peak(shape):
    """memory_mib against the peak of numpy's allocations (tracemalloc) during the
    factorisation and one frame Cholesky: within 0.6 to 1.05 of the estimate (it is an
    upper bound, loose where the frame dominates)."""
    import tracemalloc

    ny, nx = shape
    off_x, off_y, full = _grid_matrix(ny, nx, seed=1)
    frame = frame_nodes(ny, nx)
    own = full[frame][:, frame].toarray()
    tracemalloc.start()
    try:
        factor = GridFactor(np.ones((ny, nx)), off_x, off_y)
        sl.cho_factor(factor.frame_update + own, lower=True)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    assert 0.6 * memory_mib(ny, nx) <= peak <= 1.05 * memory_mib(ny, nx)
    assert 8 * factor.stored_values / 2**20 < peak


def test_the_default_solver_by_size():
    # the liner's 702 x 702 within the direct solver's memory, a 2048^2 map and a long
    # narrow one (a frame of 40 000 cells: a 12 GiB dense matrix) are not
    assert memory_mib(702, 702) <= DIRECT_MEMORY_MIB < memory_mib(2048, 2048)
    assert memory_mib(16, 20000) > 8 * 2 * (2 * 20000) ** 2 / 2**20 > DIRECT_MEMORY_MIB
    assert choose_method(702, 702) == "direct"
    assert choose_method(2048, 2048) == choose_method(16, 20000) == "amg"
    g = _islands(72, seed=5, level=-1.0)
    assert flow_factors(g, 0.01, 0.012, 1e-3).method == "direct"
    assert flow_factors(g, 0.01, 0.012, 1e-3, method="amg").method == "amg"
