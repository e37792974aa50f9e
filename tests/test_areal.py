"""Areal (2D) contact: Love's kernel, the FFT operator and the exact solver (SPEC Sec. 9, 10).

Expected values come from SPEC Sec. 9's numbers, direct quadrature, closed forms
(Hertz sphere, Westergaard) written here, the 1D plane-strain solver and cvxpy + Clarabel
on the dense K; none from the module under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from roughcli.contact.areal import (
    ArealOperator,
    areal_gap,
    edge_load_share_areal,
    love_influence,
    row_line_load,
)
from roughcli.contact.kernel import InfluenceOperator, contact_modulus
from roughcli.errors import ParameterError
from roughcli.solvers import solve_contact
from roughcli.solvers.areal import solve_areal

E_PRIME = contact_modulus(210e9, 0.3, 210e9, 0.3)  # MPa, steel on steel
E_STAR = E_PRIME / 2


# ---------------------------------------------------------------- Love's kernel
def test_love_kernel_spec_values():
    # E* = 1 means E' = 2 (SPEC Sec. 9 gives the values per unit pressure, E* = 1).
    for a in (1.0, 0.37):
        centre = love_influence(0.0, 0.0, a, a, 2.0)
        assert centre == pytest.approx(8 * a * math.log(1 + math.sqrt(2)) / math.pi, rel=1e-9)
        assert centre == pytest.approx(2.244399 * a, rel=1e-6)
    assert love_influence(0.3, 0.1, 1.0, 0.5, 2.0) == pytest.approx(1.493961, abs=1e-6)
    assert love_influence(2.0, 1.5, 1.0, 0.5, 2.0) == pytest.approx(0.2612856, abs=1e-7)


def test_love_kernel_quadrature_and_edges():
    from scipy.integrate import dblquad

    a, b, X, Y, ep = 0.5, 0.25, 0.9, -0.6, 3.0
    val, _ = dblquad(lambda t, s: 1.0 / math.hypot(X - s, Y - t), -a, a, -b, b,
                     epsabs=1e-13, epsrel=1e-12)
    assert love_influence(X, Y, a, b, ep) == pytest.approx(val / (math.pi * ep / 2), rel=1e-9)
    # on the cell's edges and corners the 0 ln 0 terms must vanish, not give NaN
    pts = love_influence(np.array([a, 0.0, a, -a, 0.0]), np.array([0.0, b, b, -b, 0.0]),
                         a, b, ep)
    assert np.all(np.isfinite(pts))
    # far from the cell: a point force P = 4 a b, u = P / (pi E* r)
    far = love_influence(400.0, 300.0, a, b, ep)
    assert far == pytest.approx(4 * a * b / (math.pi * ep / 2 * 500.0), rel=1e-6)


def test_love_kernel_rejects_bad_cell():
    with pytest.raises(ParameterError, match="`a` must be a positive"):
        love_influence(0.0, 0.0, 0.0, 1.0, 2.0)


# ---------------------------------------------------------------- operator
def test_free_matvec_equals_dense_product():
    nx, ny, dx, dy = 16, 12, 0.013, 0.021
    op = ArealOperator(nx, ny, dx, dy, E_PRIME)
    # the dense K built here from the kernel formula itself, not from the operator
    iy, ix = np.divmod(np.arange(nx * ny), nx)
    K = love_influence((ix[:, None] - ix[None, :]) * dx, (iy[:, None] - iy[None, :]) * dy,
                       dx / 2, dy / 2, E_PRIME)
    p = np.random.default_rng(3).random((ny, nx)) * 100.0
    ref = (K @ p.ravel()).reshape(ny, nx)
    assert np.max(np.abs(op.matvec(p) - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert np.allclose(op.dense(), K, rtol=0, atol=1e-14 * K.max())
    assert op.diagonal == pytest.approx(K[0, 0], rel=1e-14)
    assert op.cell_area == pytest.approx(dx * dy)
    assert np.linalg.eigvalsh(K).min() > 0  # positive definite, no reference length


@pytest.mark.parametrize("boundary", ["free", "periodic"])
def test_threaded_products_are_the_one_thread_products_bit_for_bit(monkeypatch, boundary):
    """scipy.fft.set_workers(2) shares the blocks between two threads: the operator's
    arrays and its products keep every bit, the product is still the dense K's, and no
    thread outlives a product (forked section workers need a single-threaded process)."""
    import threading

    import scipy.fft

    import roughcli.contact.areal as areal

    nx, ny, dx, dy = 16, 12, 0.013, 0.021
    mx = scipy.fft.next_fast_len(2 * nx - 1, real=True)
    monkeypatch.setattr(areal, "FFT_BLOCK_BYTES", 16 * mx)  # one row a block: 12 blocks
    started = []

    class Counted(threading.Thread):
        def start(self):
            started.append(self)
            super().start()

    monkeypatch.setattr(areal.threading, "Thread", Counted)
    p = np.random.default_rng(5).random((ny, nx)) * 100.0
    one = ArealOperator(nx, ny, dx, dy, E_PRIME, boundary)
    u_one = one.matvec(p)
    assert not started
    before = threading.active_count()
    with scipy.fft.set_workers(2):
        two = ArealOperator(nx, ny, dx, dy, E_PRIME, boundary)
        u_two = two.matvec(p)
    if boundary == "free":
        # a helper each for the spectrum by rows (12 blocks) and by columns (17) and for
        # the product's three passes; the kernel's 4 blocks of 3 rows stay on one thread
        assert len(started) == 5
        assert np.array_equal(two.kernel, one.kernel)
        assert np.array_equal(two._spectrum, one._spectrum)
        iy, ix = np.divmod(np.arange(nx * ny), nx)
        K = love_influence((ix[:, None] - ix[None, :]) * dx, (iy[:, None] - iy[None, :]) * dy,
                           dx / 2, dy / 2, E_PRIME)
        ref = (K @ p.ravel()).reshape(ny, nx)
        assert np.max(np.abs(u_two - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert np.array_equal(u_two, u_one)
    assert threading.active_count() == before
    assert not any(t.is_alive() for t in started)


def test_periodic_matvec_is_the_half_space_symbol():
    nx, ny, dx, dy = 32, 16, 0.01, 0.02
    op = ArealOperator(nx, ny, dx, dy, E_PRIME, boundary="periodic")
    x = np.arange(nx) * dx
    y = np.arange(ny) * dy
    qx, qy = 2 * math.pi * 3 / (nx * dx), 2 * math.pi * 2 / (ny * dy)
    p = np.cos(qx * x)[None, :] * np.cos(qy * y)[:, None]
    expected = 4.0 / (E_PRIME * math.hypot(qx, qy)) * p
    assert np.allclose(op.matvec(p), expected, rtol=0, atol=1e-12 * expected.max())
    assert np.allclose(op.matvec(np.ones((ny, nx))), 0.0, atol=1e-18)  # mean mode


def test_operator_refusals():
    with pytest.raises(ParameterError, match="dense K of a 65 x 65 map"):
        ArealOperator(65, 65, 0.01, 0.01, E_PRIME).dense()
    with pytest.raises(ParameterError, match="`boundary` must be"):
        ArealOperator(8, 8, 0.01, 0.01, E_PRIME, boundary="mirror")
    op = ArealOperator(8, 8, 0.01, 0.01, E_PRIME)
    with pytest.raises(AttributeError, match="immutable"):
        op.nx = 3
    with pytest.raises(ParameterError, match="`pressure` must have shape"):
        op.matvec(np.zeros((8, 9)))


def test_areal_gap_form():
    z = np.zeros((3, 5))
    g = areal_gap(5, 3, 0.1, 0.2, z, 10.0, math.inf)
    x = np.array([-0.2, -0.1, 0.0, 0.1, 0.2])
    assert np.allclose(g, np.broadcast_to(x**2 / 20.0, (3, 5)))
    g = areal_gap(5, 3, 0.1, 0.2, z + 1e-3, math.inf, 4.0)
    assert np.allclose(g[:, 0], np.array([0.04, 0.0, 0.04]) / 8.0 - 1e-3)
    with pytest.raises(ParameterError, match="`radius_y` must be a positive radius"):
        areal_gap(5, 3, 0.1, 0.2, z, 1.0, -1.0)


# ---------------------------------------------------------------- Hertz sphere
def _hertz(n, control):
    side = 1.0
    dx = side / n
    radius = 10.0
    a = side / 4  # contact radius: a quarter of the box
    force = 4 * E_STAR * a**3 / (3 * radius)  # from a = (3 F R / (4 E*))^(1/3)
    assert (3 * force * radius / (4 * E_STAR)) ** (1 / 3) == pytest.approx(a)
    p0 = 3 * force / (2 * math.pi * a**2)
    delta = a**2 / radius
    op = ArealOperator(n, n, dx, dx, E_PRIME)
    gap = areal_gap(n, n, dx, dx, np.zeros((n, n)), radius, radius)
    if control == "load":
        sol = solve_areal(op, gap, force=force)
    else:
        # SPEC: g = g0 + r^2/(2R); the sphere's approach delta closes it: g0 = -delta
        sol = solve_areal(op, gap, g0=-delta)
    assert sol.success, sol.message
    assert sol.pressure.max() == pytest.approx(p0, rel=0.01)
    radius_measured = math.sqrt(np.count_nonzero(sol.contact) * dx * dx / math.pi)
    assert abs(radius_measured - a) <= dx
    assert -sol.g0 == pytest.approx(delta, rel=0.01)
    assert sol.force == pytest.approx(force, rel=0.01)
    assert np.all(sol.pressure[~sol.contact] == 0)


@pytest.mark.parametrize("control", ["load", "displacement"])
def test_hertz_sphere_256(control):
    _hertz(256, control)


@pytest.mark.slow
@pytest.mark.parametrize("control", ["load", "displacement"])
def test_hertz_sphere_512(control):
    _hertz(512, control)


# ---------------------------------------------------------------- Westergaard
def test_westergaard_periodic_uniform_in_y():
    # wavelength w = map width [mm], amplitude D [mm]; 256 nodes leave 1.3 % at the
    # contact edges (the 1D periodic solver too), 512 leave 0.66 %
    nx, ny, w, amp = 512, 4, 0.1, 1e-3
    dx = w / nx
    x = (np.arange(nx) - nx // 2) * dx  # a node on the crest
    z = amp * np.cos(2 * math.pi * x / w)
    gap = np.broadcast_to(-(z - z.max()), (ny, nx)).copy()
    p_star = math.pi * E_PRIME * amp / (2 * w)
    pbar = 0.3 * p_star
    s2 = pbar / p_star  # sin^2(pi a / w)
    half = w / math.pi * math.asin(math.sqrt(s2))
    inside = np.abs(x) < half
    expected = np.zeros(nx)
    expected[inside] = (2 * pbar * np.cos(math.pi * x[inside] / w) / s2
                        * np.sqrt(s2 - np.sin(math.pi * x[inside] / w) ** 2))
    op = ArealOperator(nx, ny, dx, dx, E_PRIME, boundary="periodic")
    sol = solve_areal(op, gap, force=pbar * op.area)
    assert sol.success, sol.message
    peak = expected.max()
    for row in sol.pressure:
        assert np.max(np.abs(row - expected)) <= 0.01 * peak
    # and it is the 1D periodic section's discrete answer, row by row
    section = solve_contact(InfluenceOperator(nx, dx, E_PRIME, boundary="periodic"),
                            gap[0], load=pbar * w, solver="fast")
    assert np.max(np.abs(sol.pressure - section.pressure)) <= 1e-6 * peak
    with pytest.raises(ParameterError, match="periodic kernel has no mean mode"):
        solve_areal(op, gap, g0=0.0)


# ---------------------------------------------------------------- Clarabel cross-check
def _rough(nx, ny, seed, rms=1e-4):
    rng = np.random.default_rng(seed)
    qx = np.fft.rfftfreq(nx)
    qy = np.fft.fftfreq(ny)
    q = np.hypot(qy[:, None], qx[None, :])
    amp = np.zeros_like(q)
    amp[q > 0] = q[q > 0] ** -1.8
    z = np.fft.irfft2(np.fft.rfft2(rng.standard_normal((ny, nx))) * amp, s=(ny, nx))
    z -= z.mean()
    return z * (rms / z.std())


def _clarabel_reference(K, g, *, cell_area, force=None, hardness=None):
    """min 1/2 p'Kp + g'p, 0 <= p (<= H), (cell_area sum(p) = F): cvxpy + Clarabel."""
    cp = pytest.importorskip("cvxpy")
    n = K.shape[0]
    k00 = K[0, 0]
    scale = float(np.max(-g)) if force is None else float(np.ptp(g))
    unit = scale / k00  # pressure unit [MPa]
    q = cp.Variable(n)
    cons = [q >= 0]
    if hardness is not None:
        cons.append(q <= hardness / unit)
    if force is not None:
        cons.append(cp.sum(q) == force / cell_area / unit)
    obj = 0.5 * cp.quad_form(q, cp.psd_wrap(K / k00)) + (g / scale) @ q
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12,
               tol_ktratio=1e-10, max_iter=200)
    assert prob.status == cp.OPTIMAL
    return np.asarray(q.value) * unit


_SLOW = pytest.mark.slow  # Clarabel on the dense 2304 x 2304 K: about 20 s per case
CASES = [  # (n, seed, control, hardness as a fraction of the elastic peak or None)
    (32, 1, "displacement", None),
    (32, 2, "load", None),
    pytest.param(48, 3, "displacement", None, marks=_SLOW),
    pytest.param(48, 4, "load", None, marks=_SLOW),
    (32, 5, "displacement", 0.5),
    (32, 6, "load", 0.05),  # most contact nodes plastic
    (32, 7, "displacement", 0.1),
    pytest.param(48, 8, "load", 0.3, marks=_SLOW),
]


@pytest.mark.parametrize("n, seed, control, cap", CASES)
def test_matches_clarabel_on_dense_k(n, seed, control, cap):
    dx = 0.002
    op = ArealOperator(n, n, dx, dx, E_PRIME)
    z = _rough(n, n, seed)
    gap = -(z - z.max())
    g0 = 0.3 * float(np.std(z))
    force = 20.0 * op.area  # 20 MPa mean pressure
    kw = dict(g0=-g0) if control == "displacement" else dict(force=force)
    hardness = None
    if cap is not None:
        elastic = solve_areal(op, gap, **kw)
        hardness = cap * float(elastic.pressure.max())
    sol = solve_areal(op, gap, hardness=hardness, **kw)
    assert sol.success, sol.message
    K = op.dense()
    g = (gap - g0).ravel() if control == "displacement" else gap.ravel()
    ref = _clarabel_reference(K, g, cell_area=op.cell_area,
                              force=None if control == "displacement" else force,
                              hardness=hardness).reshape(n, n)
    peak = ref.max()
    assert sol.force == pytest.approx(op.cell_area * ref.sum(), rel=1e-6)
    assert np.max(np.abs(sol.pressure - ref)) <= 1e-5 * peak
    assert np.array_equal(sol.contact, ref > 1e-7 * peak)
    assert np.all(sol.pressure[~sol.contact] == 0.0)
    if hardness is not None:
        plastic = sol.pressure == hardness
        assert np.array_equal(plastic, ref > hardness * (1 - 1e-7))
        assert plastic.sum() > (0.5 if cap < 0.1 else 0.0) * sol.contact.sum()
        # KKT of the bounded problem, directly: e >= 0 off contact, e = 0 free, e <= 0 plastic
        e = sol.final_gap
        thr = 1e-8 * float(np.max(-(sol.g0 + gap)))
        free = sol.contact & ~plastic
        assert np.all(e[~sol.contact] >= -thr)
        assert np.all(np.abs(e[free]) <= thr)
        assert np.all(e[plastic] <= thr)


def test_full_contact_of_a_map_says_map():
    """A flat map pressed into full contact (displacement control): status 2, worded for
    a map (it said "over the whole section")."""
    from roughcli.solvers import FULL_CONTACT

    op = ArealOperator(8, 8, 0.01, 0.01, E_PRIME)
    sol = solve_areal(op, np.zeros((8, 8)), g0=-1e-4)
    assert sol.status == FULL_CONTACT and sol.contact.all()
    assert sol.message == "full contact over the whole map"


def test_hardness_refuses_force_beyond_cap():
    op = ArealOperator(8, 8, 0.01, 0.01, E_PRIME)
    with pytest.raises(ParameterError, match="exceeds hardness x map area"):
        solve_areal(op, np.zeros((8, 8)), force=2.0 * 100.0 * op.area, hardness=100.0)


# ---------------------------------------------------------------- rows vs sections
def test_row_line_loads_approach_plane_strain_section():
    """A map of identical rows (cylinder along y plus roughness in x), load control.

    Measured (nx = 48, dx = dy = 2 um, R = 5 mm, pbar = 200 MPa; section 19.2 N/mm):
    the middle row's line load over the section's force is 0.701, 0.744, 0.807, 0.861
    for ny = 16, 48, 144, 432. The two end rows carry a flat-punch excess in y (end row /
    section: 2.3, 3.5, 4.9, 6.4) that the middle rows give up; the difference closes
    slowly, about as ny^-0.23 (0.30, 0.26, 0.19, 0.14). Middle-row peak pressure over
    the section's: 0.91, 0.90, 0.92, 0.94.
    """
    nx, dx = 48, 0.002
    x = (np.arange(nx) - (nx - 1) / 2) * dx
    z_row = _rough(nx, 1, 11)[0] * 0.3
    shape = x**2 / (2 * 5.0) - z_row
    pbar = 200.0
    section_op = InfluenceOperator(nx, dx, E_PRIME, reference_length=1.0)
    section = solve_contact(section_op, shape, load=pbar * nx * dx, solver="fast")
    assert section.success
    diffs = []
    for ny in (16, 48, 144):
        op = ArealOperator(nx, ny, dx, dx, E_PRIME)
        gap = np.broadcast_to(shape, (ny, nx)).copy()
        sol = solve_areal(op, gap, force=pbar * op.area)
        assert sol.success, sol.message
        lines = row_line_load(sol.pressure, dx)
        assert lines.sum() * dx == pytest.approx(sol.force, rel=1e-12)
        diffs.append(abs(lines[ny // 2] / section.force - 1.0))
    assert diffs[0] > diffs[1] > diffs[2]
    assert diffs == pytest.approx([0.299, 0.256, 0.193], abs=0.005)


def test_edge_load_share_areal():
    p = np.ones((20, 20))
    assert edge_load_share_areal(p) == pytest.approx(1 - 0.8**2)  # uniform: the frame's area
    p = np.zeros((20, 20))
    p[8:12, 8:12] = 5.0
    assert edge_load_share_areal(p) == 0.0
    assert math.isnan(edge_load_share_areal(np.zeros((4, 4))))
    with pytest.raises(ParameterError, match="2-D"):
        edge_load_share_areal(np.ones(5))


# ---------------------------------------------------------------- fast-path pieces
@pytest.mark.parametrize("boundary", ["free", "periodic"])
def test_add_columns_equals_full_fft_product(boundary):
    # the sparse displacement update of the solver: u += sum_j w_j K(:, j) from the lag
    # kernel; must equal one FFT product of the same sparse pressure (and, free, the
    # dense K of the kernel formula) to 1e-12
    nx, ny, dx, dy = 23, 17, 0.013, 0.021
    op = ArealOperator(nx, ny, dx, dy, E_PRIME, boundary=boundary)
    rng = np.random.default_rng(12)
    corners = [0, nx - 1, (ny - 1) * nx, ny * nx - 1, 5 * nx, 7 * nx + nx - 1, 3]
    index = np.array(corners + list(rng.choice(nx * ny, 9, replace=False)))
    weights = rng.random(index.size) * 50.0 - 10.0
    p = np.zeros(nx * ny)
    np.add.at(p, index, weights)  # a repeated node adds up, as in the update
    u0 = rng.random((ny, nx)) * 1e-4
    u = u0.copy()
    op.add_columns(u, index, weights)
    ref = u0 + op.matvec(p.reshape(ny, nx))
    assert np.max(np.abs(u - ref)) <= 1e-12 * np.max(np.abs(ref))
    if boundary == "free":
        iy, ix = np.divmod(np.arange(nx * ny), nx)
        K = love_influence((ix[:, None] - ix[None, :]) * dx,
                           (iy[:, None] - iy[None, :]) * dy, dx / 2, dy / 2, E_PRIME)
        dense = u0 + (K @ p).reshape(ny, nx)
        assert np.max(np.abs(u - dense)) <= 1e-12 * np.max(np.abs(dense))
        sub = np.array([0, 4, 30, nx * ny - 1, 77])
        assert np.allclose(op.block(sub), K[np.ix_(sub, sub)], rtol=0, atol=1e-14 * K.max())


def _rolled_off_map(n, seed, rolloff=12.0):
    """Self-affine heights (Hurst 0.8) with a long-wavelength roll-off [mm], Sq 0.45 um."""
    rng = np.random.default_rng(seed)
    q = np.hypot(np.fft.fftfreq(n)[:, None], np.fft.rfftfreq(n)[None, :]) * n
    amp = np.zeros_like(q)
    amp[q > 0] = np.maximum(q[q > 0], rolloff) ** -1.8
    z = np.fft.irfft2(np.fft.rfft2(rng.standard_normal((n, n))) * amp, s=(n, n))
    return (z - z.mean()) * (4.5e-4 / z.std())


@pytest.mark.parametrize("control", ["load", "displacement"])
def test_coarse_to_fine_and_face_newton_reach_the_cold_answer(control, monkeypatch):
    # 256^2 (the coarse-to-fine start runs from 2 x 128 nodes a side): the default
    # solve (2h-grid start, face Newton steps) against the plain cold-start
    # Polonsky-Keer (no coarse start, no Newton step): the same contact set, the same
    # force to 1e-9 and the same pressures to 1e-6 of the peak
    import roughcli.solvers._areal as backend

    n = 256
    side = 0.8
    op = ArealOperator(n, n, side / n, side / n, E_PRIME)
    gap = -_rolled_off_map(n, 21)
    kw = dict(force=30.0 * op.area) if control == "load" else dict(g0=-0.4 * float(gap.std()))
    built = []
    real_operator = backend.ArealOperator

    def spy(*args, **kwargs):
        built.append(args[:2])
        return real_operator(*args, **kwargs)

    monkeypatch.setattr(backend, "ArealOperator", spy)
    fast = solve_areal(op, gap, **kw)
    assert built == [(128, 128)]  # the coarse start was used
    monkeypatch.setattr(backend, "_COARSE_MIN", 10**9)
    monkeypatch.setattr(backend, "_DENSE_MAX", 0)
    cold = solve_areal(op, gap, **kw)
    assert built == [(128, 128)]
    assert fast.success and cold.success, (fast.message, cold.message)
    assert 0.001 < fast.contact.mean() < 0.05
    assert np.array_equal(fast.contact, cold.contact)
    assert fast.force == pytest.approx(cold.force, rel=1e-9)
    assert np.max(np.abs(fast.pressure - cold.pressure)) <= 1e-6 * cold.pressure.max()
    assert fast.iterations < cold.iterations


@pytest.mark.parametrize("n, hardness", [(64, 3000.0), (256, 6000.0), (256, 1500.0)])
def test_capped_load_control_equals_displacement_control_at_its_g0(n, hardness):
    # load control under a cap (on 256^2 started from the capped 2h-grid answer, on
    # 64^2 from the elastic one) solved again under displacement control at the g0 it
    # returns: the same contact and plastic sets, pressures to 1e-6 of H; the force is
    # the one asked for
    side = 0.8
    op = ArealOperator(n, n, side / n, side / n, E_PRIME)
    gap = -_rolled_off_map(n, 5)
    force = 100.0 * op.area
    load = solve_areal(op, gap, force=force, hardness=hardness)
    assert load.success, load.message
    assert load.force == pytest.approx(force, rel=1e-8)
    assert 0.001 < load.plastic.mean() < load.contact.mean()  # some free nodes too
    disp = solve_areal(op, gap, g0=load.g0, hardness=hardness)
    assert disp.success, disp.message
    assert np.array_equal(load.contact, disp.contact)
    assert np.array_equal(load.plastic, disp.plastic)
    assert np.max(np.abs(load.pressure - disp.pressure)) <= 1e-6 * hardness


@pytest.mark.parametrize("hardness", [None, 1500.0])
@pytest.mark.parametrize("control", ["load", "displacement"])
def test_max_iter_bounds_the_whole_solve(control, hardness, monkeypatch):
    # max_iter counts every stage's iterations (Polonsky-Keer steps, the polish's set
    # updates and CG steps), each at most two FFT products on the map (the step's K t
    # and a fresh K p): a limit of 3 gives NOT_CONVERGED (3) with at most 3 iterations
    # and a bounded number of products, with and without a cap; a generous limit
    # converges on the same problem
    from roughcli.solvers._common import NOT_CONVERGED

    n = 64
    side = 0.8
    op = ArealOperator(n, n, side / n, side / n, E_PRIME)
    gap = -_rolled_off_map(n, 5)
    kw = dict(force=100.0 * op.area) if control == "load" else dict(g0=-0.6 * float(gap.std()))
    products = []
    real = ArealOperator.matvec

    def counting(self, *args, **kwargs):
        products.append(self.size)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(ArealOperator, "matvec", counting)
    free = solve_areal(op, gap, hardness=hardness, **kw)
    assert free.success, free.message
    assert free.iterations > 6  # the limit below cuts the solve short
    products.clear()
    short = solve_areal(op, gap, hardness=hardness, max_iter=3, **kw)
    assert short.status == NOT_CONVERGED
    assert short.iterations <= 3
    assert "max_iter = 3 was reached" in short.message
    # 2 per iteration, the start's product, the last fresh test, the post-check, and
    # under a cap the all-plastic bound of the load search
    assert len(products) <= 2 * 3 + 4
    if hardness is not None and control == "load":
        # the load search's last solve stops with the budget its earlier stages left: the
        # message says so (it read "stopped after 4 steps (... max_iter = 15 was reached)")
        late = solve_areal(op, gap, hardness=hardness, max_iter=15, **kw)
        assert late.status == NOT_CONVERGED and late.iterations == 15
        import re

        m = re.search(r"Polonsky-Keer stopped after (\d+) steps \(the whole solve's iteration "
                      r"limit max_iter = 15 was reached: (\d+) iterations went to its earlier "
                      r"stages\)", late.message)
        assert m and int(m[1]) + int(m[2]) == 15 and int(m[2]) > 0, late.message


@pytest.mark.slow
def test_capped_load_control_on_the_benchmark_map_converges():
    # bench_areal.py's self-affine 702^2 map at 100 MPa under H = 3000 MPa: with the
    # conjugacy kept across entering nodes under a cap too, the load search's inner solves
    # stopped converging ("the approach for the force was not found in 50 solves"); the
    # capped run restarts as Polonsky & Keer do. Force and cap against their definitions.
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_areal import E_PRIME as E_BENCH
    from bench_areal import SIDE, self_affine

    n = 702
    op = ArealOperator(n, n, SIDE / n, SIDE / n, E_BENCH, "free")
    sol = solve_areal(op, -self_affine(n), force=100.0 * op.area, hardness=3000.0)
    assert sol.status == 0, sol.message
    assert sol.force == pytest.approx(100.0 * SIDE**2, rel=1e-9)
    assert sol.pressure.max() == 3000.0 and sol.plastic.any()


@pytest.mark.parametrize("exc_type", [KeyboardInterrupt, SystemExit])
def test_a_signal_while_joining_the_fft_helpers_waits_for_them(exc_type, monkeypatch):
    """A Ctrl-C (or SIGTERM's exit) raised in the product's join() left a helper thread
    inside pocketfft, and the exit ended that daemon thread in C++ ("terminate called
    without an active exception", exit 134: 2 of 12 real Ctrl-C to `solve --areal`; 4 of
    60 with only the join fixed; 0 of 45 with non-daemon helpers). The signal is injected at the first join(); the helper must have finished
    its block before it propagates."""
    import threading
    import time

    import scipy.fft
    from conftest import raise_once

    import roughcli.contact.areal as areal

    finished = []

    daemons = []

    def work(chunk):
        if threading.current_thread() is not threading.main_thread():
            daemons.append(threading.current_thread().daemon)
            time.sleep(0.3)  # a helper's block, still running when the signal comes
            finished.append(len(chunk))

    calls = []
    monkeypatch.setattr(threading.Thread, "join", raise_once(threading.Thread.join, exc_type,
                                                              calls))
    with scipy.fft.set_workers(2), pytest.raises(exc_type):
        areal._over_blocks(work, list(range(4 * areal.MIN_BLOCKS_PER_THREAD)))
    assert finished == [2 * areal.MIN_BLOCKS_PER_THREAD]  # the second half, done
    assert len(calls) >= 2  # interrupted once, then joined
    # and were one missed (a signal inside start()), the exit would wait for it: a daemon
    # ended at exit inside pocketfft aborted (4 of 60 Ctrl-C with daemon helpers)
    assert daemons == [False]
