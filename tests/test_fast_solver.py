"""The fast backend (roughcli/solvers/_fast.py): SPEC Sec. 7 targets, analytic checks,
agreement with the cvxpy + Clarabel reference, KKT conditions and failure reporting."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from conftest import rough_profile, rough_section

from roughcli.contact.kernel import InfluenceOperator, contact_modulus
from roughcli.errors import ParameterError
from roughcli.solvers import make_solver, solve_contact
from roughcli.solvers._common import (
    CONVERGED,
    NO_CONTACT,
    NOT_CONVERGED,
    interference_scale,
)
from roughcli.solvers._fast import FastBackend

E_PRIME = contact_modulus(210e9, 0.3, 210e9, 0.3)  # 230 769 MPa




def patches(mask):
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return np.flatnonzero(d == 1).size


def assert_sets_agree(a, b):
    """Equal except at most one boundary node per contact patch."""
    diff = np.flatnonzero(a != b)
    both = a & b
    assert diff.size <= max(patches(a), patches(b))
    for i in diff:
        lo, hi = max(i - 1, 0), min(i + 2, a.size)
        assert both[lo:hi].any(), f"node {i} differs away from any patch edge"


# ------------------------------------------------------------------ SPEC Table 2
@pytest.mark.parametrize(
    "n, force, pmax, half_extent",
    [(64, 856.7, 2939, 0.3333), (256, 851.2, 3991, 0.3333), (1024, 851.1, 4036, 0.3314)],
)
def test_table2_wavy_case(n, force, pmax, half_extent):
    x = np.linspace(-1, 1, n)
    h = x[1] - x[0]
    radius = 1 / (1 / 20 + 1 / 50)
    gap = x**2 / (2 * radius) + 0.001 * np.cos(50 * x)
    op = InfluenceOperator(n, h, E_PRIME, reference_length=1.0)
    sol = solve_contact(op, gap, g0=-0.01, solver="fast")
    assert sol.status == CONVERGED, sol.message
    assert sol.force == pytest.approx(force, rel=1e-3)
    assert sol.pressure.max() == pytest.approx(pmax, rel=5e-3)
    assert np.max(np.abs(x[sol.contact])) == pytest.approx(half_extent, abs=5e-4)
    assert np.all(sol.pressure[~sol.contact] == 0.0)


# ------------------------------------------------------------------ Hertz
def _hertz_grid(n=2048):
    x = np.linspace(-1, 1, n)
    radius = 20.0
    return x, InfluenceOperator(n, x[1] - x[0], E_PRIME, reference_length=1.0), x**2 / (2 * radius), radius


def _check_hertz(sol, x, radius, force):
    b = math.sqrt(8 * force * radius / (math.pi * E_PRIME))
    p0 = 2 * force / (math.pi * b)
    assert sol.pressure.max() == pytest.approx(p0, rel=5e-3)
    assert np.max(np.abs(x[sol.contact])) == pytest.approx(b, rel=1e-2)
    inside = np.abs(x) < 0.9 * b
    ref = p0 * np.sqrt(1 - x[inside] ** 2 / b**2)
    assert np.max(np.abs(sol.pressure[inside] - ref)) < 1e-2 * p0


def test_hertz_load_and_displacement_control_agree():
    x, op, gap, radius = _hertz_grid()
    load = 100.0  # N/mm: b = 0.149 mm, p0 = 428 MPa
    by_load = solve_contact(op, gap, load=load, solver="fast")
    assert by_load.status == CONVERGED, by_load.message
    assert by_load.force == pytest.approx(load, rel=1e-9)
    _check_hertz(by_load, x, radius, load)
    by_disp = solve_contact(op, gap, g0=by_load.g0, solver="fast")
    assert by_disp.status == CONVERGED, by_disp.message
    _check_hertz(by_disp, x, radius, by_disp.force)
    assert by_disp.force == pytest.approx(load, rel=1e-8)
    np.testing.assert_array_equal(by_disp.contact, by_load.contact)
    np.testing.assert_allclose(by_disp.pressure, by_load.pressure, rtol=0, atol=1e-7 * 428)


# ------------------------------------------------------------------ against Clarabel
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agrees_with_clarabel_displacement_control(seed):
    op, gap, g0 = rough_section(seed=seed)
    fast = solve_contact(op, gap, g0=g0, solver="fast")
    ref = solve_contact(op, gap, g0=g0, solver="clarabel")
    assert fast.status == CONVERGED and ref.status == CONVERGED
    assert fast.force == pytest.approx(ref.force, rel=1e-6)
    assert fast.pressure.max() == pytest.approx(ref.pressure.max(), rel=1e-5)
    assert_sets_agree(fast.contact, ref.contact)


def test_agrees_with_clarabel_load_control_long_section():
    # 1024 nodes over 4.1 mm: L > 4 l, so only load control is allowed (SPEC Sec. 4).
    n, length = 1024, 4.1
    h = length / n
    x = (np.arange(n) - (n - 1) / 2) * h
    gap = x**2 / 1000.0 - rough_profile(n, length, 0.45e-3, seed=7)
    op = InfluenceOperator(n, h, E_PRIME, reference_length=1.0)
    fast = solve_contact(op, gap, load=30.0, solver="fast")
    ref = solve_contact(op, gap, load=30.0, solver="clarabel")
    assert fast.status == CONVERGED and ref.status == CONVERGED
    assert fast.force == pytest.approx(30.0, rel=1e-9)
    assert fast.g0 == pytest.approx(ref.g0, rel=1e-6)
    assert fast.pressure.max() == pytest.approx(ref.pressure.max(), rel=1e-5)
    assert_sets_agree(fast.contact, ref.contact)


# ------------------------------------------------------------------ KKT, exactness
@pytest.mark.parametrize("tol", [1e-6, 1e-9, 1e-11])
@pytest.mark.parametrize("n", [702, 4096])
def test_kkt_conditions_to_tolerance(tol, n):
    if n == 702:
        op, gap, g0 = rough_section(seed=3)
        kwargs = dict(g0=g0)
    else:  # multilevel start and the PCG path (large contact sets), load control
        length = n * 0.8 / 701
        op = InfluenceOperator(n, 0.8 / 701, E_PRIME, reference_length=length)
        gap = -rough_profile(n, length, 0.45e-3, seed=3)
        kwargs = dict(load=10.0 * length)
    sol = solve_contact(op, gap, solver="fast", tol=tol, **kwargs)
    assert sol.status == CONVERGED, sol.message
    p = sol.pressure
    e = op.matvec(p) + sol.g0 + gap
    scale = interference_scale(sol.g0 + gap)
    assert np.all(p >= 0)
    assert np.all(p[~sol.contact] == 0.0)
    assert np.all(p[sol.contact] > 0)
    assert np.max(-e) <= tol * scale
    assert np.max(np.abs(e[sol.contact])) <= tol * scale
    if "load" in kwargs:
        assert sol.force == pytest.approx(kwargs["load"], rel=10 * tol)


def test_no_contact_returns_exact_zeros():
    op, gap, _ = rough_section(seed=0)
    sol = solve_contact(op, gap, g0=1.0, solver="fast")
    assert sol.status == NO_CONTACT
    assert sol.success
    assert np.all(sol.pressure == 0.0) and sol.force == 0.0


def test_zero_load():
    op, gap, _ = rough_section(seed=0)
    sol = solve_contact(op, gap, load=0.0, solver="fast")
    assert sol.status == NO_CONTACT
    assert np.all(sol.pressure == 0.0)


def test_non_convergence_is_reported():
    op, gap, g0 = rough_section(n=400, seed=1)
    sol = solve_contact(op, gap, g0=g0, solver="fast", max_iter=1)
    assert sol.status == NOT_CONVERGED
    assert not sol.success
    assert "stopped after 1 set update:" in sol.message
    assert "contact set was still changing" in sol.message
    assert sol.message.endswith("; raise --max-iter (solver.max_iter)")  # the flag, named


# ------------------------------------------------------------------ periodic
def test_westergaard_periodic_load_control():
    n, w, depth = 2048, 1.0, 1e-3
    h = w / n
    x = (np.arange(n) - n // 2) * h
    gap = depth * (1 - np.cos(2 * np.pi * x / w))
    op = InfluenceOperator(n, h, E_PRIME, boundary="periodic")
    p_star = math.pi * E_PRIME * depth / (2 * w)
    pbar = 0.25 * p_star  # sin^2(pi a / w) = 1/4: a = w / 6, peak p(0) = p*
    sol = solve_contact(op, gap, load=pbar * w, solver="fast")
    assert sol.status == CONVERGED, sol.message
    assert np.max(np.abs(x[sol.contact])) == pytest.approx(w / 6, rel=1e-2)
    assert sol.pressure.max() == pytest.approx(p_star, rel=5e-3)


def test_periodic_displacement_control_is_refused():
    n = 256
    op = InfluenceOperator(n, 1.0 / n, E_PRIME, boundary="periodic")
    with pytest.raises(ParameterError, match="load"):
        FastBackend(op, tol=1e-9, max_iter=None).solve(np.zeros(n), g0=-1e-3, load=None)
    # make_solver refuses it before any section is solved (bad input raises up front).
    with pytest.raises(ParameterError, match=r"periodic kernel has no mean mode.*use --load"):
        make_solver(op, "fast")


def test_backend_pickles_and_is_reusable():
    op, gap, g0 = rough_section(seed=4)
    backend = FastBackend(op, tol=1e-9, max_iter=None)
    clone = pickle.loads(pickle.dumps(backend))
    a = backend.solve(gap, g0=g0, load=None)
    b = clone.solve(gap, g0=g0, load=None)
    assert a.converged and b.converged
    np.testing.assert_array_equal(a.pressure, b.pressure)


# ------------------------------------------------------------------ deflation
def _fragmented_case(n=8192, mean_pressure=60.0):
    length = n * 0.8 / 701
    op = InfluenceOperator(n, 0.8 / 701, E_PRIME, reference_length=length)
    return op, -rough_profile(n, length, 0.45e-3, seed=1), mean_pressure * length


def test_block_galerkin_matches_dense_coarse_operators():
    from roughcli.solvers._fast import _block_galerkin, _Grid

    op, gap, load = _fragmented_case(n=4096)
    grid = _Grid(op)
    rng = np.random.default_rng(0)
    active = rng.random(op.n) < 0.4
    idx = np.flatnonzero(active)
    s = grid.block
    nb = op.n // s
    weights = active.astype(float).reshape(nb, s)
    z = np.zeros((idx.size, nb))
    z[np.arange(idx.size), idx // s] = 1.0
    k_aa = op.column[np.abs(idx[:, None] - idx[None, :])]
    exact_e = z.T @ k_aa @ z
    approx_e = _block_galerkin(grid.k_lag, None, weights, s, 1)
    assert np.max(np.abs(approx_e - exact_e)) <= 1e-3 * np.max(np.abs(exact_e))
    m_aa = grid.m_lag(idx[:, None] - idx[None, :])
    exact_f = z.T @ m_aa @ z
    approx_f = _block_galerkin(grid.m_lag, grid.mp, weights, s, 2)
    assert np.max(np.abs(approx_f - exact_f)) <= 1e-3 * np.max(np.abs(exact_f))


def test_deflated_solve_on_fragmented_contact_meets_kkt():
    import roughcli.solvers._fast as fast_mod

    op, gap, load = _fragmented_case()
    built = []
    original = fast_mod._Deflation.__init__

    def spy(self, grid, idx):
        original(self, grid, idx)
        built.append(self.ok)

    fast_mod._Deflation.__init__ = spy
    try:
        sol = solve_contact(op, gap, load=load, solver="fast", tol=1e-9)
    finally:
        fast_mod._Deflation.__init__ = original
    assert built and all(built)  # the deflated preconditioner was used
    assert sol.status == CONVERGED, sol.message
    assert 0.3 < sol.contact.mean() < 0.5 and patches(sol.contact) > 300
    e = op.matvec(sol.pressure) + sol.g0 + gap
    scale = interference_scale(sol.g0 + gap)
    assert np.all(sol.pressure[~sol.contact] == 0.0)
    assert np.max(-e) <= 1e-9 * scale
    assert np.max(np.abs(e[sol.contact])) <= 1e-9 * scale
    assert sol.force == pytest.approx(load, rel=1e-8)


def test_staged_tightening_gives_the_one_jump_answer(monkeypatch):
    """Loose stages tighten geometrically (1e-5 -> 1e-7 -> 1e-9 -> 0.3 tol on the finest
    grid) instead of jumping from the loose tolerance to the final one; same exact answer."""
    import roughcli.solvers._fast as fast_mod

    op, gap, load = _fragmented_case()
    tols = []
    original = fast_mod._pcg_solve

    def spy(grid, gap_, g0, fh, idx, p0, tol_abs, maxit=None):
        if grid.n == op.n:
            tols.append(tol_abs / interference_scale(g0 + gap_))
        return original(grid, gap_, g0, fh, idx, p0, tol_abs, maxit)

    monkeypatch.setattr(fast_mod, "_pcg_solve", spy)
    staged = solve_contact(op, gap, load=load, solver="fast", tol=1e-9)
    stages = sorted({float(f"{t:.3g}") for t in tols}, reverse=True)
    first, last = fast_mod._LOOSE, fast_mod._FINAL * 1e-9
    assert stages[0] == pytest.approx(first, rel=1e-3)
    assert stages[-1] == pytest.approx(last, rel=1e-3)
    assert any(last * 1.01 < t < first * 0.99 for t in stages)  # an intermediate stage
    assert all(a >= b * (1 - 1e-6) for a, b in zip(tols, tols[1:]))  # never loosens
    monkeypatch.setattr(fast_mod, "_TIGHTEN", 1e-12)  # one jump to the final tolerance
    jump = solve_contact(op, gap, load=load, solver="fast", tol=1e-9)
    for sol in (staged, jump):
        assert sol.status == CONVERGED, sol.message
        e = op.matvec(sol.pressure) + sol.g0 + gap
        scale = interference_scale(sol.g0 + gap)
        assert np.all(sol.pressure[~sol.contact] == 0.0)
        assert np.max(-e) <= 1e-9 * scale
        assert np.max(np.abs(e[sol.contact])) <= 1e-9 * scale
    assert_sets_agree(staged.contact, jump.contact)
    assert staged.force == pytest.approx(jump.force, rel=1e-9)


# ------------------------------------------------------------------ first contact set
def test_first_set_under_displacement_control_is_the_touching_summits():
    """The first set is one node per interfering asperity (the local minima of g0 + gap
    below zero), not every interfering node: elastic shielding keeps most of those free."""
    from roughcli.solvers._fast import _initial_sets

    x = np.linspace(0.0, 1.0, 401)
    gap = 1e-3 * np.cos(6 * np.pi * x) + 2e-4 * x  # three dips, each higher than the last
    g0 = 0.87e-3  # the first two dips interfere (by 96 and 30 um), the third does not
    dips = [slice(0, 134), slice(134, 267), slice(267, 401)]
    lowest = [d.start + int(np.argmin(gap[d])) for d in dips]
    assert [g0 + gap[k] < 0 for k in lowest] == [True, True, False]
    active, plastic, p = _initial_sets(gap, g0, None, None, None, 1.0)
    assert np.flatnonzero(active).tolist() == lowest[:2]
    assert np.count_nonzero((g0 + gap) < 0) == 28 and not plastic.any() and not p.any()
    # one node interferes: it alone is the first set
    active, _, _ = _initial_sets(gap, -float(gap.min()) - 1e-12, None, None, None, 1.0)
    assert np.flatnonzero(active).tolist() == [lowest[0]]
    # with a hardness cap, every interfering node (the summits took more set updates
    # there: 166 -> 214 on short capped profiles, a reviewer's count)
    active, _, _ = _initial_sets(gap, g0, None, None, 200.0, 1.0)
    assert np.array_equal(active, (g0 + gap) < 0)
