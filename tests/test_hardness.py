"""Hardness cap (elastic-perfectly-plastic, SPEC Sec. 10), warm starts, the frozen-set
stiffness (SPEC Sec. 12) and the guards of the fast solver (issue 11).

Expected values come from the second backend (cvxpy + Clarabel's box QP against the
fast active-set method), from the elastic solve (H -> infinity), from the obvious
limit H -> 0 (the plastic set is the initially interfering set), from closed forms
(Hertz line contact) and from finite differences of independent solves.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import rough_profile, rough_section
from hypothesis import given, settings
from hypothesis import strategies as st

from roughcli.contact.kernel import InfluenceOperator, contact_modulus
from roughcli.errors import ParameterError
from roughcli.solvers import make_solver, solve_contact
from roughcli.solvers._common import (
    CHECK_FAILED,
    FULL_CONTACT,
    NO_CONTACT,
    BackendResult,
    SolverBreakdown,
    check_solution,
    pcg,
)
from roughcli.solvers._fast import FastBackend

E_PRIME = contact_modulus(210e9, 0.3, 210e9, 0.3)  # 230 769 MPa




def solve_pair(op, gap, hardness, **kw):
    load_control = "load" in kw
    fast = make_solver(op, "fast", hardness=hardness, load_control=load_control)(gap, **kw)
    ref = make_solver(op, "clarabel", hardness=hardness, load_control=load_control)(gap, **kw)
    return fast, ref


# ------------------------------------------------------------------ arguments
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "3 GPa", True])
def test_hardness_must_be_a_positive_pressure(bad):
    op, _, _ = rough_section(n=64)
    with pytest.raises(ParameterError, match=r"`hardness` = .* MPa must be a positive pressure"):
        make_solver(op, "fast", hardness=bad)


@pytest.mark.parametrize("solver", ["fast", "clarabel"])
def test_load_above_hardness_times_length_is_refused(solver):
    op, gap, _ = rough_section(n=64)
    limit = 100.0 * op.length  # N/mm that a fully plastic section carries
    with pytest.raises(ParameterError, match=r"`load` .* hardness x section length"):
        solve_contact(op, gap, load=1.01 * limit, hardness=100.0, solver=solver)


# ------------------------------------------------------------------ fast == Clarabel
# H [MPa] -> what share of the contact set is plastic (elastic peaks 1.5-2.7 GPa)
REGIMES = {"none": 1e5, "some": 1000.0, "most": 100.0}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("regime", list(REGIMES))
@pytest.mark.parametrize("mode", ["displacement", "load"])
def test_fast_equals_clarabel(seed, regime, mode):
    op, gap, g0 = rough_section(seed=seed)
    hardness = REGIMES[regime]
    kw = dict(g0=g0) if mode == "displacement" else dict(load=30.0)
    fast, ref = solve_pair(op, gap, hardness, **kw)
    assert fast.success and ref.success, (fast.message, ref.message)
    share = fast.plastic.sum() / fast.contact.sum()
    if regime == "none":
        assert share == 0
    elif regime == "some":
        assert 0 < share < 0.5
    else:
        assert share > 0.5
    assert fast.force == pytest.approx(ref.force, rel=1e-6)
    peak = ref.pressure.max()
    assert np.max(np.abs(fast.pressure - ref.pressure)) <= 1e-5 * peak
    np.testing.assert_array_equal(fast.contact, ref.contact)
    np.testing.assert_array_equal(fast.plastic, ref.plastic)
    for sol in (fast, ref):
        assert sol.pressure.max() <= hardness
        assert np.all(sol.pressure[sol.plastic] == hardness)  # exactly H
        assert np.all(sol.pressure[~sol.contact] == 0.0)  # exactly 0
        # KKT of the bounded problem, from an independent dense product
        e = op.dense() @ sol.pressure + sol.g0 + gap
        scale = max(-(sol.g0 + gap).min(), 0.0)
        elastic = sol.contact & ~sol.plastic
        assert np.max(np.abs(e[elastic])) <= 1e-9 * scale
        assert np.min(e[~sol.contact], initial=0.0) >= -1e-9 * scale
        assert np.max(e[sol.plastic], initial=0.0) <= 1e-9 * scale
        assert sol.plastic_length == pytest.approx(op.pixel_size * sol.plastic.sum(),
                                                   rel=1e-15)
        expected = max(-e[sol.plastic].min(), 0.0) if sol.plastic.any() else 0.0
        assert sol.max_plastic_interference == pytest.approx(expected, rel=1e-9, abs=1e-18)
    if mode == "load":
        assert fast.force == pytest.approx(30.0, rel=1e-12)


def test_flat_punch_with_hardness_yields_at_the_edges():
    """A flat gap under load: the punch's edge singularity is cut by H (both backends)."""
    op = InfluenceOperator(200, 0.8 / 199, E_PRIME)
    gap = np.zeros(200)
    fast, ref = solve_pair(op, gap, 60.0, load=30.0)
    assert fast.status == ref.status == FULL_CONTACT, (fast.message, ref.message)
    assert fast.plastic[0] and fast.plastic[-1] and not fast.plastic[100]
    np.testing.assert_array_equal(fast.plastic, ref.plastic)
    assert np.max(np.abs(fast.pressure - ref.pressure)) <= 1e-5 * ref.pressure.max()


# ------------------------------------------------------------------ limits
@pytest.mark.parametrize("solver", ["fast", "clarabel"])
@pytest.mark.parametrize("mode", ["displacement", "load"])
def test_huge_hardness_is_the_elastic_answer(solver, mode):
    op, gap, g0 = rough_section(seed=3)
    kw = dict(g0=g0) if mode == "displacement" else dict(load=30.0)
    lc = mode == "load"
    elastic = make_solver(op, solver, load_control=lc)(gap, **kw)
    capped = make_solver(op, solver, load_control=lc, hardness=1e12)(gap, **kw)
    assert elastic.success and capped.success
    np.testing.assert_array_equal(capped.contact, elastic.contact)
    assert not capped.plastic.any()
    np.testing.assert_allclose(capped.pressure, elastic.pressure, rtol=1e-12, atol=0)
    assert capped.plastic_length == 0.0 and capped.max_plastic_interference == 0.0


@pytest.mark.parametrize("solver", ["fast", "clarabel"])
def test_tiny_hardness_makes_the_interfering_set_plastic(solver):
    """H small against the interference: K H 1 ~ 1e-9 of it, so P = {g < 0} exactly."""
    op, gap, g0 = rough_section(seed=0)
    g = g0 + gap
    hardness = 1e-3  # MPa; the plastic nodes' own displacement is ~4e-9 mm << 1e-4 mm
    sol = make_solver(op, solver, hardness=hardness)(gap, g0=g0)
    assert sol.success, sol.message
    np.testing.assert_array_equal(sol.plastic, g < 0)
    np.testing.assert_array_equal(sol.contact, g < 0)
    assert sol.max_plastic_interference == pytest.approx(-g.min(), rel=1e-3)
    assert sol.force == pytest.approx(hardness * op.pixel_size * np.count_nonzero(g < 0),
                                      rel=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), hardness=st.floats(20.0, 5000.0),
       g0=st.floats(-2e-4, 2e-4), step=st.floats(1e-7, 1e-4))
def test_force_grows_with_the_approach(seed, hardness, g0, step):
    op, gap, _ = rough_section(n=128, seed=seed, length=0.4)
    solver = make_solver(op, "fast", hardness=hardness)
    far, near = solver(gap, g0=g0), solver(gap, g0=g0 - step)  # near: approach + step
    assert far.success and near.success, (far.message, near.message)
    assert near.force >= far.force
    assert near.pressure.max() <= hardness


# ------------------------------------------------------------------ warm start
@pytest.mark.parametrize("hardness", [None, 1000.0])
@pytest.mark.parametrize("n", [702, 4096])
def test_warm_start_equals_cold_solve(n, hardness):
    length = 0.8 if n == 702 else n * 0.8 / 701
    h = length / (n - 1)
    x = (np.arange(n) - (n - 1) / 2) * h
    gap = x**2 / 1000.0 - rough_profile(n, length, 0.45e-3, seed=5)
    op = InfluenceOperator(n, h, E_PRIME, reference_length=max(1.0, length))
    backend = FastBackend(op, tol=1e-9, max_iter=None, hardness=hardness)
    solver = make_solver(op, "fast", load_control=True, hardness=hardness)
    previous = solver(gap, load=20.0)
    cold = solver(gap, load=24.0)
    warm = solver(gap, load=24.0, initial_pressure=previous.pressure)
    assert cold.success and warm.success, (cold.message, warm.message)
    np.testing.assert_array_equal(warm.contact, cold.contact)
    np.testing.assert_array_equal(warm.plastic, cold.plastic)
    assert np.max(np.abs(warm.pressure - cold.pressure)) <= 1e-8 * cold.pressure.max()
    assert warm.g0 == pytest.approx(cold.g0, rel=1e-8)
    # the backend itself takes it too (what a sweep calls)
    direct = backend.solve(gap, g0=None, load=24.0, initial_pressure=previous.pressure)
    assert direct.converged
    assert np.max(np.abs(direct.pressure - cold.pressure)) <= 1e-8 * cold.pressure.max()


def test_initial_pressure_shape_is_checked():
    op, gap, g0 = rough_section(n=64)
    with pytest.raises(ParameterError, match="`initial_pressure` must be"):
        make_solver(op, "fast")(gap, g0=g0, initial_pressure=np.zeros(63))


# ------------------------------------------------------------------ frozen-set stiffness
@pytest.mark.parametrize("hardness", [None, 1000.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_frozen_set_stiffness_is_the_finite_difference_on_the_same_set(seed, hardness):
    op, gap, g0 = rough_section(seed=seed)
    solver = make_solver(op, "fast", hardness=hardness)
    step = 1e-9  # mm of approach: small enough that no node changes set
    a, b = solver(gap, g0=g0), solver(gap, g0=g0 - step)
    np.testing.assert_array_equal(a.contact, b.contact)
    np.testing.assert_array_equal(a.plastic, b.plastic)
    if hardness is not None:
        assert a.plastic.any()
    finite_difference = (b.force - a.force) / step
    k = solver.backend.frozen_set_stiffness(a.contact, a.plastic)
    assert k == pytest.approx(finite_difference, rel=1e-7)  # measured 1e-10


def _hertz(n=2048, force=1000.0, radius=10.0):
    x = np.linspace(-1.0, 1.0, n)
    h = x[1] - x[0]
    op = InfluenceOperator(n, h, E_PRIME, reference_length=1.0)
    return op, x**2 / (2 * radius), force, radius


def test_frozen_set_stiffness_hertz_line_contact():
    """k = dF/d(delta) = pi E' / (4 ln(2 l / b)) for the Hertz cylinder with the
    logarithmic kernel of reference length l (delta = 4F/(pi E') (1/2 + ln(2l/b)))."""
    op, gap, force, radius = _hertz()
    solver = make_solver(op, "fast", load_control=True)
    sol = solver(gap, load=force)
    assert sol.success, sol.message
    assert sol.contact.sum() > 500  # the PCG path of the reduced solve
    k = solver.backend.frozen_set_stiffness(sol.contact)
    b = math.sqrt(8 * force * radius / (math.pi * E_PRIME))
    closed = math.pi * E_PRIME / (4 * math.log(2 * 1.0 / b))
    assert k == pytest.approx(closed, rel=1e-3)  # measured 2.7e-4
    # numerical dF/d(delta) of the curve (sets change between these solves)
    disp = make_solver(op, "fast")
    d = 2e-5  # mm
    plus, minus = disp(gap, g0=sol.g0 - d), disp(gap, g0=sol.g0 + d)
    assert k == pytest.approx((plus.force - minus.force) / (2 * d), rel=2e-4)  # 2.4e-5


# ------------------------------------------------------------------ the check
def test_check_flags_pressure_above_hardness_and_unloading_plastic_node():
    op, gap, g0 = rough_section(seed=0)
    good = make_solver(op, "fast", hardness=1000.0)(gap, g0=g0)
    assert good.plastic.any()
    over = good.pressure.copy()
    over[good.plastic] = 1010.0
    res = check_solution(op, gap, BackendResult(over, g0, True, 1), tol=1e-9,
                         solver="t", solve_time=0.0, hardness=1000.0)
    assert res.status == CHECK_FAILED and "above the hardness" in res.message
    lifted = good.pressure.copy()
    lifted[0] = 1000.0  # an end node far from contact: its gap is open, e > 0
    res = check_solution(op, gap, BackendResult(lifted, g0, True, 1), tol=1e-9,
                         solver="t", solve_time=0.0, hardness=1000.0)
    assert res.status == CHECK_FAILED and "plastic node" in res.message


# ------------------------------------------------------------------ guards (issue 11)
def test_pcg_breaks_down_on_an_indefinite_operator():
    """L = 10 l: K has a negative eigenvalue (SPEC Sec. 4); the dense factorisation
    fails, and the PCG fallback must refuse d'Kd <= 0 instead of dividing by it."""
    n = 64
    op = InfluenceOperator(n, 10.0 / n, E_PRIME, reference_length=1.0)
    backend = FastBackend(op, tol=1e-9, max_iter=None)
    with pytest.raises(SolverBreakdown, match=r"d'Kd = .* <= 0"):
        backend.solve(np.full(n, -0.01), g0=0.0, load=None)


def test_pcg_refuses_an_indefinite_preconditioner():
    a = np.eye(2)
    swap = np.array([[0.0, 1.0], [1.0, 0.0]])  # r = (1, 0): r'Mr = 0
    r = np.array([1.0, 0.0])
    with pytest.raises(SolverBreakdown, match=r"r'z = 0 with the residual"):
        pcg(lambda v: a @ v, lambda res: (res, swap @ res, None), np.zeros(2), r, 1e-12, 10)


def test_pcg_solves_a_positive_definite_system():
    a = np.array([[4.0, 1.0], [1.0, 3.0]])
    b = np.array([1.0, 2.0])
    x = np.zeros(2)
    x, _ = pcg(lambda v: a @ v, lambda res: (res, res.copy(), None), x, -b.copy(), 1e-14, 10)
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-13)


@pytest.mark.parametrize("solver", ["fast", "clarabel"])
def test_flat_gap(solver):
    """g == const: zero interference scale. g0 > 0: no contact; g0 < 0: full contact;
    load control: the flat punch (full contact), both equal to the other backend."""
    n = 200
    op = InfluenceOperator(n, 0.8 / (n - 1), E_PRIME)
    gap = np.zeros(n)
    open_ = solve_contact(op, gap, g0=1e-4, solver=solver)
    assert open_.status == NO_CONTACT and np.all(open_.pressure == 0.0)
    pressed = solve_contact(op, gap, g0=-1e-4, solver=solver)
    assert pressed.status == FULL_CONTACT, pressed.message
    punch = solve_contact(op, gap, load=30.0, solver=solver)
    assert punch.status == FULL_CONTACT, punch.message
    assert punch.force == pytest.approx(30.0, rel=1e-12)
    other = "clarabel" if solver == "fast" else "fast"
    ref = solve_contact(op, gap, load=30.0, solver=other)
    assert np.max(np.abs(punch.pressure - ref.pressure)) <= 1e-5 * ref.pressure.max()
    # the punch's edge concentration: ends carry more than the middle
    assert punch.pressure[0] > 2 * punch.pressure[n // 2]


# ------------------------------------------------------------------ the plastic set
@pytest.mark.parametrize("solver", ["fast", "clarabel"])
def test_plastic_set_is_exactly_the_nodes_at_h_with_elastic_nodes_just_below(solver):
    """SPEC Sec. 10: plastic means p == H. A cylinder capped just below its elastic peak
    (0.9995) has elastic nodes within 1 % below H beside the few plastic ones; a plastic
    flag taken at p >= 0.99 H (or from anything but p == H) would count them."""
    n, radius = 1024, 10.0
    h = 0.32 / n
    x = (np.arange(n) - (n - 1) / 2) * h
    op = InfluenceOperator(n, h, E_PRIME, 1.0, "free")
    gap = x**2 / (2 * radius)
    g0 = -0.5 * float(gap.max())
    peak = float(make_solver(op, "fast")(gap, g0=g0).pressure.max())
    hardness = 0.9995 * peak
    sol = make_solver(op, solver, hardness=hardness)(gap, g0=g0)
    assert sol.success, sol.message
    near = (sol.pressure >= 0.99 * hardness) & (sol.pressure < hardness)
    assert near.sum() >= 10  # the case has what it claims
    np.testing.assert_array_equal(sol.plastic, sol.pressure == hardness)
    assert sol.plastic.sum() >= 1
    assert sol.plastic_length == pytest.approx(h * np.count_nonzero(sol.pressure == hardness))


def test_areal_plastic_set_is_exactly_the_nodes_at_h():
    """The same on a capped sphere, displacement control (H = 0.8 and 0.99 of the elastic
    peak made Polonsky-Keer flip between all plastic and no contact before the
    line-searched local step)."""
    from roughcli.contact.areal import ArealOperator, areal_gap
    from roughcli.solvers.areal import solve_areal

    n = 64
    dx = 1.0 / n
    op = ArealOperator(n, n, dx, dx, E_PRIME)
    gap = areal_gap(n, n, dx, dx, np.zeros((n, n)), 10.0, 10.0)
    peak = float(solve_areal(op, gap, g0=-0.00625).pressure.max())
    for share in (0.8, 0.99):
        hardness = share * peak
        sol = solve_areal(op, gap, g0=-0.00625, hardness=hardness)
        assert sol.success, sol.message
        near = (sol.pressure >= 0.99 * hardness) & (sol.pressure < hardness)
        assert near.sum() >= 2
        np.testing.assert_array_equal(sol.plastic, sol.pressure == hardness)
        assert sol.plastic.sum() >= 10
