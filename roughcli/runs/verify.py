"""The built-in checks behind ``roughcontact verify`` (SPEC Sec. 7).

:func:`run_checks` builds every case through the library (the influence operator, the
solver entry point, the gap), solves it and compares with a reference:

* **Hertz** line contact, free boundary, load control: peak pressure and half-width
  within 0.5 % of :func:`roughcli.contact.reference.hertz_line`.
* **Westergaard** wavy contact, periodic boundary, load control, contact fractions 0.2
  and 0.5: the pressure within 1 % of the analytic p(x) relative to its peak, the
  half-width within 0.5 % and the mean pressure.
* The paper's **Table 2** (displacement control, N = 64, 256, 1024): force within 0.1 %
  and maximum pressure within 0.5 % of SPEC's reproduced column; the paper's printed
  value is carried alongside for information (it is not what is tested: the paper's
  coarse-grid maximum pressure, 2936 MPa at N = 64, differs from the reproduction).
* **Load-control invariance** (SPEC Sec. 4): the paper's wavy gap under its own load
  solved with l = 1, 10 and 100 mm gives the same pressure to 1e-8 relative, and g0
  shifts by exactly -4 F ln(l) / (pi E').

Every capability beyond the 1D solver has its own group, each failing under a fault in
what it checks (the faults are listed in docs/solver.md, "What verify catches"):

* **Areal operator** (SPEC Sec. 9): Love's cell kernel at SPEC's three test values, and the
  free-boundary FFT product against a dense sum of an independent implementation of
  Love's formula on a 20 x 24 map with dx != dy (a periodic wrap or a scaled kernel shows).
* **Areal solver**: Hertz sphere on a flat, 128^2, load control: p0 and the approach within
  1 %, the contact radius within one pixel; on a 24 x 24 rough map the free nodes' gap
  recomputed by that dense sum is below the documented tolerance 1e-9 (times the largest
  interference) and the pressure equals a box-QP solution by cvxpy + Clarabel on the same
  dense K to 1e-6 of its peak (a loosened tolerance shows).
* **Hardness cap** (SPEC Sec. 10): a capped cylinder section (H = 0.6 elastic peak) and a capped
  rough map against the box QP 0 <= p <= H solved by cvxpy + Clarabel on the dense K:
  pressures to 1e-6 of H, max p <= H to 1e-12.
* **Subsurface stress** (SPEC Sec. 11): McEwen's axis stresses, the largest von Mises
  (0.557 p0 at 0.704 b) and principal shear (0.300 p0 at 0.786 b), and with friction
  mu = 0.25 the surface sigma_x = -p0 (sqrt(1 - x^2/b^2) + 2 mu x / b) inside the contact
  (Johnson 1985 Sec. 7.2: the sign of the friction shows).
* **Sweeps** (SPEC Sec. 12): the frozen-set stiffness that sweeps record, for a Hertz line
  section and a Hertz sphere, against a central difference of two exact solves with the
  same contact set (1e-4), and the sphere's k = 2 E* a within the pixel's share.

Grid sizes: N = 4096 for Hertz and Westergaard with the fast solver. The clarabel backend
works on the dense K (8 N^2 bytes, and an interior-point factorisation of it); there the
analytic cases run at N = 1024, which the case name says. At N = 1024 the discretisation
error of the Westergaard pressure at the edge of contact node (where p ~ sqrt(a - |x|))
is about 1 % of the peak (it falls as h^(1/2): 0.5 % at N = 4096), so that check's
tolerance is 2 % at N = 1024.

The contact half-width of a solution is the half-extent of its contact *cells*,
max |x_j| + h/2 over nodes with p_j > 0 (pressure is piecewise constant on cells of
width h, SPEC Sec. 3), which brackets the true edge to within h/2.

Nothing here prints; the CLI (``roughcli.cli.verify``) renders the list.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from roughcli.contact.gap import reduced_radius, section_x
from roughcli.contact.kernel import InfluenceOperator, contact_modulus
from roughcli.contact.reference import hertz_line, westergaard
from roughcli.errors import ParameterError
from roughcli.solvers import DEFAULT_SOLVER, SolverName, make_solver

__all__ = ["Check", "run_checks", "TABLE2", "LOVE_VALUES", "DOCUMENTED_TOL", "contact_half_width",
           "check_areal_operator", "check_areal_solver", "check_hardness", "check_stress",
           "check_sweeps", "CHECK_GROUPS"]

#: The solvers' default tolerance as README and --help document it (``--tol``), written
#: here rather than imported, so that a loosened default fails verify.
DOCUMENTED_TOL = 1e-9

STEEL_MODULUS = 210e9  # Pa
STEEL_POISSON = 0.3

#: The paper's Table 2 and SPEC's reproduction: N -> (force paper, force reproduced,
#: max pressure paper, max pressure reproduced) [N/mm, N/mm, MPa, MPa].
TABLE2 = {
    64: (856.7, 856.7, 2936.0, 2939.0),
    256: (851.2, 851.2, 3991.0, 3991.0),
    1024: (851.2, 851.1, 4036.0, 4036.0),
}


@dataclass(frozen=True)
class Check:
    """One compared quantity.

    Attributes
    ----------
    case : str
        What was solved, with its grid and solver, e.g. ``"Hertz, free, load, N=4096"``.
    quantity : str
        What is compared, with its unit, e.g. ``"p0 [MPa]"``.
    reference : float
        The reference value (analytic, or SPEC's reproduced column).
    computed : float
        The solver's value.
    rel_error : float [1]
        |computed - reference| / |reference| (for a reference of 0, the computed value
        is already a relative quantity and is used as is).
    tolerance : float [1]
        Largest ``rel_error`` that passes.
    passed : bool
    solver : str
        Backend that ran (``"fast"`` or ``"clarabel"``).
    paper : float or None
        The paper's printed value where there is one (Table 2), for information.
    note : str
        Why a solve did not succeed (its status and message; its numbers then count as
        NaN), else "".
    """

    case: str
    quantity: str
    reference: float
    computed: float
    rel_error: float
    tolerance: float
    passed: bool
    solver: str
    paper: float | None = None
    note: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def _check(case, quantity, reference, computed, tolerance, solver, *, paper=None, note="",
           relative=True) -> Check:
    reference = float(reference)
    computed = float(computed)
    if relative and reference != 0:
        err = abs(computed - reference) / abs(reference)
    else:
        err = abs(computed - reference)
    passed = bool(math.isfinite(err) and err <= tolerance)
    return Check(case, quantity, reference, computed, float(err), float(tolerance), passed,
                 solver, paper, note)


def _solved(sol):
    """``(solution, note)``: a solve that did not succeed counts as NaN pressure and force.

    The post-solve check can downgrade a backend's answer (e.g. a force that misses the
    load); verify must not then compare that answer's numbers as if it were a solution.
    """
    if sol.success:
        return sol, ""
    nan = np.full_like(sol.pressure, np.nan)
    return (replace(sol, pressure=nan, force=math.nan, g0=math.nan),
            f"status {sol.status}: {sol.message}")


def contact_half_width(x: np.ndarray, pressure: np.ndarray, pixel_size: float) -> float:
    """Half-extent [mm] of the contact cells: max |x_j| + h/2 over nodes with p_j > 0."""
    contact = np.asarray(pressure) > 0
    if not contact.any():
        return 0.0
    return float(np.max(np.abs(np.asarray(x)[contact])) + pixel_size / 2)


def _steel() -> float:
    return contact_modulus(STEEL_MODULUS, STEEL_POISSON, STEEL_MODULUS, STEEL_POISSON)


def _hertz(solver: str, n: int) -> list[Check]:
    e_prime = _steel()
    radius, load = 10.0, 100.0  # mm, N/mm: b = 0.105 mm, p0 = 606 MPa
    length = 0.32  # mm, about 3 b: the contact covers 2/3 of the nodes
    h = length / n
    x = section_x(n, h)
    op = InfluenceOperator(n, h, e_prime, 1.0, "free")
    sol, note = _solved(make_solver(op, solver, load_control=True)(x**2 / (2 * radius),
                                                                   load=load))
    ref = hertz_line(x, load, radius, e_prime)
    case = f"Hertz, free, load control, N={n} ({solver})"
    return [
        _check(case, "p0 [MPa]", ref.p0, np.max(sol.pressure), 5e-3, solver, note=note),
        _check(case, "half-width [mm]", ref.half_width,
               contact_half_width(x, sol.pressure, h), 5e-3, solver, note=note),
    ]


def _westergaard(solver: str, n: int, fraction: float) -> list[Check]:
    e_prime = _steel()
    amplitude, wavelength = 1e-3, 0.5  # mm: p* = 725 MPa
    h = wavelength / n
    x = (np.arange(n) - n // 2) * h  # one period, a node at the centre of contact
    ref = westergaard(x, amplitude=amplitude, wavelength=wavelength, contact_modulus=e_prime,
                      half_width=fraction * wavelength / 2)
    load = ref.mean_pressure * wavelength  # N/mm per period
    op = InfluenceOperator(n, h, e_prime, 1.0, "periodic")
    gap = amplitude * (1 - np.cos(2 * math.pi * x / wavelength))
    sol, note = _solved(make_solver(op, solver, load_control=True)(gap, load=load))
    peak = float(np.max(ref.pressure))
    profile_error = float(np.max(np.abs(sol.pressure - ref.pressure))) / peak
    tol = 1e-2 if n >= 4096 else 2e-2
    case = f"Westergaard, periodic, 2a/w={fraction:g}, N={n} ({solver})"
    return [
        _check(case, "max|p - p_W| / max p_W [1]", 0.0, profile_error, tol, solver,
               relative=False, note=note),
        _check(case, "half-width [mm]", ref.half_width,
               contact_half_width(x, sol.pressure, h), 5e-3, solver, note=note),
        _check(case, "mean pressure [MPa]", ref.mean_pressure, float(np.mean(sol.pressure)),
               1e-6, solver, note=note),
    ]


def _paper_gap(n: int):
    """Nodes, spacing and gap shape (without g0) of the paper's wavy case (SPEC Sec. 7)."""
    x = np.linspace(-1.0, 1.0, n)
    h = float(x[1] - x[0])
    radius = reduced_radius(20.0, 50.0)
    return x, h, x**2 / (2 * radius) + 0.001 * np.cos(50 * x)


def _table2(solver: str, n: int) -> list[Check]:
    e_prime = _steel()
    x, h, shape = _paper_gap(n)
    op = InfluenceOperator(n, h, e_prime, 1.0, "free")
    sol, note = _solved(make_solver(op, solver)(shape, g0=-0.01))
    f_paper, f_ours, p_paper, p_ours = TABLE2[n]
    case = f"Table 2, displacement control, N={n} ({solver})"
    return [
        _check(case, "force [N/mm]", f_ours, sol.force, 1e-3, solver, paper=f_paper, note=note),
        _check(case, "max pressure [MPa]", p_ours, np.max(sol.pressure), 5e-3, solver,
               paper=p_paper, note=note),
    ]


def _invariance(solver: str) -> list[Check]:
    """Load control on the paper's wavy gap (L = 2 mm < 4 l for every l >= 1 mm)."""
    e_prime = _steel()
    n = 1024
    x, h, shape = _paper_gap(n)
    load = TABLE2[n][1]
    sols, notes = {}, []
    for ell in (1.0, 10.0, 100.0):
        op = InfluenceOperator(n, h, e_prime, ell, "free")
        sols[ell], why = _solved(make_solver(op, solver, load_control=True)(shape, load=load))
        if why:
            notes.append(f"l={ell:g}: {why}")
    note = "; ".join(notes)
    base = sols[1.0]
    peak = float(np.max(base.pressure))
    checks = []
    for ell in (10.0, 100.0):
        case = f"load-control invariance, l=1 vs {ell:g} mm, N={n} ({solver})"
        diff = float(np.max(np.abs(sols[ell].pressure - base.pressure))) / peak
        checks.append(_check(case, "max|p_l - p_1| / max p_1 [1]", 0.0, diff, 1e-8, solver,
                             relative=False, note=note))
        shift = -4.0 * load * math.log(ell) / (math.pi * e_prime)
        checks.append(_check(case, "g0_l - g0_1 [mm]", shift, sols[ell].g0 - base.g0, 1e-6,
                             solver, note=note))
    return checks


# ---------------------------------------------------------------- areal (SPEC Sec. 9)
#: SPEC Sec. 9's values of Love's kernel per unit pressure with E* = 1 (E' = 2):
#: (X, Y, a, b) -> K.
LOVE_VALUES = {
    (0.0, 0.0, 1.0, 1.0): 8 * math.log(1 + math.sqrt(2)) / math.pi,  # 2.244399
    (0.3, 0.1, 1.0, 0.5): 1.493961,
    (2.0, 1.5, 1.0, 0.5): 0.2612856,
}


def _love_dense(nx: int, ny: int, dx: float, dy: float, contact_modulus: float) -> np.ndarray:
    """The free-boundary areal K as a dense matrix, from Love's formula written out here.

    Independent of :mod:`roughcli.contact.areal` on purpose: verify compares the operator
    with it. Node order row-major (iy, ix); F(X, Y) = X ln(Y + r) + Y ln(X + r), 0 ln 0 = 0.
    """
    def f(x, y):
        r = np.hypot(x, y)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = np.where(x == 0, 0.0, x * np.log(np.where(y + r > 0, y + r, 1.0)))
            t2 = np.where(y == 0, 0.0, y * np.log(np.where(x + r > 0, x + r, 1.0)))
        return t1 + t2

    iy, ix = np.divmod(np.arange(nx * ny), nx)
    X = (ix[:, None] - ix[None, :]) * dx
    Y = (iy[:, None] - iy[None, :]) * dy
    a, b = dx / 2, dy / 2
    k = f(X + a, Y + b) - f(X + a, Y - b) - f(X - a, Y + b) + f(X - a, Y - b)
    return k / (math.pi * contact_modulus / 2)


def check_areal_operator() -> list[Check]:
    from roughcli.contact.areal import ArealOperator, love_influence

    checks = []
    for (X, Y, a, b), ref in LOVE_VALUES.items():
        checks.append(_check(f"Love cell kernel, a={a:g}, b={b:g} at ({X:g}, {Y:g}), E*=1",
                             "K [1]", ref, float(love_influence(X, Y, a, b, 2.0)), 1e-6,
                             "areal"))
    nx, ny, dx, dy = 24, 20, 0.003, 0.002
    e_prime = _steel()
    p = np.random.default_rng(7).random((ny, nx)) * 100.0
    dense = _love_dense(nx, ny, dx, dy, e_prime) @ p.ravel()
    fast = ArealOperator(nx, ny, dx, dy, e_prime, "free").matvec(p).ravel()
    err = float(np.max(np.abs(fast - dense)) / np.max(np.abs(dense)))
    checks.append(_check(f"areal K p, free, {ny} x {nx}, dx != dy, vs dense Love sum",
                         "max|Kp - K_dense p| / max|K_dense p| [1]", 0.0, err, 1e-10,
                         "areal", relative=False))
    return checks


def _hertz_sphere(n: int = 128):
    """Hertz sphere on a flat, a = a quarter of the box: (operator, gap, solution, refs)."""
    from roughcli.contact.areal import ArealOperator, areal_gap
    from roughcli.solvers.areal import solve_areal

    e_prime = _steel()
    e_star = e_prime / 2
    side, radius = 1.0, 10.0  # mm
    dx = side / n
    a = side / 4
    force = 4 * e_star * a**3 / (3 * radius)  # a = (3 F R / (4 E*))^(1/3)
    op = ArealOperator(n, n, dx, dx, e_prime, "free")
    gap = areal_gap(n, n, dx, dx, np.zeros((n, n)), radius, radius)
    sol = solve_areal(op, gap, force=force)
    ref = dict(a=a, p0=3 * force / (2 * math.pi * a**2), delta=a**2 / radius, force=force,
               radius=radius, dx=dx, e_star=e_star)
    return op, gap, sol, ref


def check_areal_solver() -> list[Check]:
    from roughcli.contact.areal import ArealOperator
    from roughcli.solvers.areal import solve_areal

    op, gap, sol, ref = _hertz_sphere()
    sol, note = _solved_areal(sol)
    n = op.nx
    case = f"Hertz sphere, free, load control, {n}^2 (areal)"
    radius_measured = math.sqrt(np.count_nonzero(sol.pressure > 0) * ref["dx"] ** 2 / math.pi)
    # the sphere's contact set is too large for the face Newton step, so Polonsky-Keer stops
    # near its threshold: the residual shows the tolerance the solver really used
    e = op.matvec(sol.pressure) + sol.g0 + gap
    interference = float(np.max(-(sol.g0 + gap)))
    on = sol.pressure > 0
    residual = max(float(np.max(np.abs(e[on]))), float(np.max(-e[~on], initial=0.0)))
    checks = [
        _check(case, "p0 [MPa]", ref["p0"], np.max(sol.pressure), 1e-2, "areal", note=note),
        _check(case, "approach [mm]", ref["delta"], -sol.g0, 1e-2, "areal", note=note),
        _check(case, "contact radius [mm] (tolerance: one pixel)", ref["a"], radius_measured,
               ref["dx"] / ref["a"], "areal", note=note),
        _check(case, "max gap residual / max interference [1]", 0.0,
               residual / interference, DOCUMENTED_TOL, "areal", relative=False, note=note),
    ]
    # a rough map: gap by the independent dense sum, and a box-QP solution of the same K
    m, dx = 24, 0.002
    e_prime = _steel()
    z = _smooth_random((m, m), seed=3) * 1e-4
    gap_r = -z
    op_r = ArealOperator(m, m, dx, dx, e_prime, "free")
    g0 = 0.4 * float(np.max(z) - np.min(z))  # positive: apart; 60 % of the nodes interfere
    sol_r, note_r = _solved_areal(solve_areal(op_r, gap_r, g0=g0))
    k_dense = _love_dense(m, m, dx, dx, e_prime)
    e = k_dense @ sol_r.pressure.ravel() + g0 + gap_r.ravel()
    scale = float(np.max(-(g0 + gap_r)))  # the largest initial interference
    on = sol_r.pressure.ravel() > 0
    residual = max(float(np.max(np.abs(e[on]))) if on.any() else 0.0,
                   float(np.max(-e[~on])) if (~on).any() else 0.0) / scale
    case_r = f"rough map, free, displacement control, {m}^2 (areal)"
    checks.append(_check(case_r, "max gap residual (dense K) / max interference [1]", 0.0,
                         residual, DOCUMENTED_TOL, "areal", relative=False, note=note_r))
    qp = _box_qp(k_dense, (g0 + gap_r).ravel())
    diff = float(np.max(np.abs(sol_r.pressure.ravel() - qp)) / np.max(qp))
    checks.append(_check(case_r, "max|p - p_QP| / max p_QP [1]", 0.0, diff, 1e-6, "areal",
                         relative=False, note=note_r))
    return checks


def _smooth_random(shape, seed: int) -> np.ndarray:
    """A seeded random field with a Gaussian spectrum (correlation ~ 3 nodes), unit range."""
    rng = np.random.default_rng(seed)
    w = np.fft.fft2(rng.standard_normal(shape))
    qy = np.fft.fftfreq(shape[0])[:, None]
    qx = np.fft.fftfreq(shape[1])[None, :]
    z = np.real(np.fft.ifft2(w * np.exp(-((qx**2 + qy**2) * 3.0**2) * 4)))
    return (z - z.min()) / (z.max() - z.min())


def _solved_areal(sol):
    if sol.success:
        return sol, ""
    nan = np.full_like(sol.pressure, np.nan)
    return (replace(sol, pressure=nan, force=math.nan, g0=math.nan),
            f"status {sol.status}: {sol.message}")


def _box_qp(k: np.ndarray, g: np.ndarray, hardness: float | None = None) -> np.ndarray:
    """min 1/2 p'Kp + g'p, 0 <= p (<= H): cvxpy + Clarabel on the dense K (SPEC Sec. 6, 10).

    Scaled to unit diagonal and unit interference so the interior-point tolerances are
    relative; an independent solution (not the project's clarabel backend).
    """
    import cvxpy as cp

    k00 = float(k[0, 0])
    scale = float(np.max(-g))
    unit = scale / k00  # pressure unit [MPa]
    q = cp.Variable(g.size)
    cons = [q >= 0]
    if hardness is not None:
        cons.append(q <= hardness / unit)
    obj = 0.5 * cp.quad_form(q, cp.psd_wrap(k / k00)) + (g / scale) @ q
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12,
               tol_ktratio=1e-10, max_iter=200)
    if prob.status != cp.OPTIMAL:
        return np.full(g.size, np.nan)
    return np.asarray(q.value) * unit


# ---------------------------------------------------------------- hardness (SPEC Sec. 10)
def check_hardness(solver: str = DEFAULT_SOLVER) -> list[Check]:
    from roughcli.contact.areal import ArealOperator
    from roughcli.solvers.areal import solve_areal

    e_prime = _steel()
    n, radius = 256, 10.0
    length = 0.32
    h = length / n
    x = section_x(n, h)
    op = InfluenceOperator(n, h, e_prime, 1.0, "free")
    gap = x**2 / (2 * radius)
    g0 = -0.5 * float(np.max(gap))  # displacement control
    elastic = make_solver(op, solver)(gap, g0=g0)
    if elastic.success:
        cap = 0.6 * float(np.max(elastic.pressure))  # about a third of the contact plastic
        sol, note = _solved(make_solver(op, solver, hardness=cap)(gap, g0=g0))
    else:  # no cap to set: the capped checks fail with the elastic solve's reason
        cap, (sol, note) = math.nan, _solved(elastic)
    qp = _box_qp(op.dense(), g0 + gap, cap) if math.isfinite(cap) else np.full(n, np.nan)
    case = f"capped cylinder section, H = 0.6 elastic peak, N={n} ({solver})"
    checks = [
        _check(case, "max|p - p_QP| / H [1]", 0.0, float(np.max(np.abs(sol.pressure - qp))) / cap,
               1e-6, solver, relative=False, note=note),
        _check(case, "max p / H - 1 [1]", 0.0, max(float(np.max(sol.pressure)) / cap - 1, 0.0),
               1e-12, solver, relative=False, note=note),
    ]
    m, dx = 24, 0.002
    z = _smooth_random((m, m), seed=5) * 1e-4
    op_a = ArealOperator(m, m, dx, dx, e_prime, "free")
    g0a = 0.3 * float(np.max(z) - np.min(z))  # 70 % of the nodes interfere
    elastic = solve_areal(op_a, -z, g0=g0a)
    cap_a = 0.4 * float(np.max(elastic.pressure))
    sol_a, note_a = _solved_areal(solve_areal(op_a, -z, g0=g0a, hardness=cap_a))
    qp_a = _box_qp(_love_dense(m, m, dx, dx, e_prime), (g0a - z).ravel(), cap_a)
    case_a = f"capped rough map, H = 0.4 elastic peak, {m}^2 (areal)"
    checks += [
        _check(case_a, "max|p - p_QP| / H [1]", 0.0,
               float(np.max(np.abs(sol_a.pressure.ravel() - qp_a))) / cap_a, 1e-6, "areal",
               relative=False, note=note_a),
        _check(case_a, "max p / H - 1 [1]", 0.0,
               max(float(np.max(sol_a.pressure)) / cap_a - 1, 0.0), 1e-12, "areal",
               relative=False, note=note_a),
    ]
    return checks


# ---------------------------------------------------------------- stress (SPEC Sec. 11)
def check_stress() -> list[Check]:
    from roughcli.contact.stress import subsurface_stress

    b, p0, nu = 1.0, 1000.0, 0.3
    x = np.linspace(-2 * b, 2 * b, 4097)  # x = 0 is a node
    p = p0 * np.sqrt(np.clip(1.0 - (x / b) ** 2, 0.0, None))
    depths = np.linspace(0.0, 1.5 * b, 1501)  # 0.001 b steps
    s = subsurface_stress(x, p, depths, poisson=nu, friction=0.0)
    axis = int(np.argmin(np.abs(x)))
    z = depths[1:]
    root = np.sqrt(b**2 + z**2)
    sz_ref = -p0 * b / root  # McEwen 1949 on the axis
    sx_ref = -p0 * ((b**2 + 2 * z**2) / (b * root) - 2 * z / b)
    case = "Hertz line stress on the axis, McEwen, nu=0.3, h = b/1024"
    err_z = float(np.max(np.abs(s.sigma_z[1:, axis] - sz_ref))) / p0
    err_x = float(np.max(np.abs(s.sigma_x[1:, axis] - sx_ref))) / p0
    vm = s.von_mises[:, axis]
    shear = s.max_shear[:, axis]
    checks = [
        _check(case, "max|sigma_z - McEwen| / p0 [1]", 0.0, err_z, 2e-3, "stress",
               relative=False),
        _check(case, "max|sigma_x - McEwen| / p0 [1]", 0.0, err_x, 2e-3, "stress",
               relative=False),
        _check(case, "max von Mises / p0 [1]", 0.557, float(vm.max()) / p0, 2e-3, "stress"),
        _check(case, "depth of max von Mises / b [1]", 0.704, float(depths[np.argmax(vm)]) / b,
               3e-3, "stress"),
        _check(case, "max principal shear / p0 [1]", 0.300, float(shear.max()) / p0, 2e-3,
               "stress"),
        _check(case, "depth of max principal shear / b [1]", 0.786,
               float(depths[np.argmax(shear)]) / b, 3e-3, "stress"),
    ]
    mu = 0.25
    sf = subsurface_stress(x, p, np.array([0.0]), poisson=nu, friction=mu)
    inside = np.abs(x) <= 0.9 * b
    ref = -p0 * (np.sqrt(1 - (x[inside] / b) ** 2) + 2 * mu * x[inside] / b)  # Johnson 7.2
    err = float(np.max(np.abs(sf.sigma_x[0, inside] - ref))) / p0
    checks.append(_check(f"sliding Hertz line, mu={mu:g}, surface inside the contact",
                         "max|sigma_x - Johnson 7.2| / p0 [1]", 0.0, err, 2e-3, "stress",
                         relative=False))
    return checks


# ---------------------------------------------------------------- sweeps (SPEC Sec. 12)
def _fd_stiffness(solve, delta: float, rel_step: float = 1e-5):
    """Central difference of two exact solves at delta (1 +- rel_step), and their sets.

    The solves are tight (``solve`` is called with tol 1e-12 where it takes one) so that
    their force error, ~ tol / rel_step of k, stays far below the 1e-4 tolerance.
    """
    lo, hi = solve(delta * (1 - rel_step)), solve(delta * (1 + rel_step))
    same = bool(lo.success and hi.success and np.array_equal(lo.contact, hi.contact))
    return (hi.force - lo.force) / (2 * rel_step * delta), same


def check_sweeps(solver: str = DEFAULT_SOLVER) -> list[Check]:
    from roughcli.solvers.areal import areal_stiffness, solve_areal

    checks = []
    # the section stiffness a sweep records: SectionSolver.frozen_set_response
    e_prime = _steel()
    n, radius = 1024, 10.0
    length = 0.32
    h = length / n
    x = section_x(n, h)
    gap = x**2 / (2 * radius)
    op = InfluenceOperator(n, h, e_prime, 1.0, "free")
    sec = make_solver(op, solver)
    delta = 0.5 * float(np.max(gap))
    sol, note = _solved(sec(gap, g0=-delta))
    k = sec.frozen_set_response(sol)[0] if sol.success else math.nan
    tight = make_solver(op, solver, tol=1e-12)
    fd, same = _fd_stiffness(lambda d: tight(gap, g0=-d), delta)
    case = f"Hertz line stiffness, displacement control, N={n} ({solver})"
    checks.append(_check(case, "k [N/mm/mm] vs central difference", fd, k, 1e-4, solver,
                         note=note or ("" if same else "contact set changed in the difference")))
    # the areal stiffness an areal sweep records: areal_stiffness on the elastic nodes
    op_a, gap_a, sol_a, ref = _hertz_sphere()
    sol_a, note_a = _solved_areal(sol_a)
    ka = (areal_stiffness(op_a, sol_a.contact & ~sol_a.plastic)[0] if sol_a.success
          else math.nan)
    delta_a = -sol_a.g0
    fd_a, same_a = _fd_stiffness(lambda d: solve_areal(op_a, gap_a, g0=-d, tol=1e-12),
                                  delta_a)
    case_a = f"Hertz sphere stiffness, {op_a.nx}^2 (areal)"
    checks.append(_check(case_a, "k [N/mm] vs central difference", fd_a, ka, 1e-4, "areal",
                         note=note_a or ("" if same_a else
                                         "contact set changed in the difference")))
    checks.append(_check(case_a, "k [N/mm] vs 2 E* a (tolerance: one pixel of a)",
                         2 * ref["e_star"] * ref["a"], ka, ref["dx"] / ref["a"], "areal",
                         note=note_a))
    return checks


#: The groups of checks in the order :func:`run_checks` runs them; those that take the
#: 1D backend's name are marked True.
CHECK_GROUPS = {
    "sections": True,  # Hertz, Westergaard, Table 2, load-control invariance
    "hardness": True,
    "sweeps": True,
    "areal_operator": False,
    "areal_solver": False,
    "stress": False,
}


def _sections(solver: str) -> list[Check]:
    n = 4096 if solver == "fast" else 1024
    checks: list[Check] = []
    checks += _hertz(solver, n)
    for fraction in (0.2, 0.5):
        checks += _westergaard(solver, n, fraction)
    for nodes in (64, 256, 1024):
        checks += _table2(solver, nodes)
    checks += _invariance(solver)
    return checks


def run_checks(solver: str = DEFAULT_SOLVER, *, groups=None) -> list[Check]:
    """Run every built-in check and return one :class:`Check` per compared quantity.

    Parameters
    ----------
    solver : {"fast", "clarabel"}
        Backend to verify; the default is the one ``solve`` uses by default. Exactly this
        backend runs, there is no fallback: a backend that raises or returns wrong numbers
        fails its checks. Grids: N = 4096 for the analytic cases with the fast solver,
        N = 1024 with clarabel (dense K).
    groups : iterable of str, optional
        A subset of :data:`CHECK_GROUPS` (default: all of them).

    Returns
    -------
    list of Check
        In the order Hertz, Westergaard (2a/w = 0.2, 0.5), Table 2 (N = 64, 256, 1024),
        load-control invariance, hardness cap, sweep stiffness (these with ``solver``),
        then the areal operator and solver and the subsurface stress (one implementation
        each, whatever ``solver`` is). A solve that fails shows up as a failed check (NaN
        computed value), not as an exception.
    """
    name = getattr(solver, "value", solver)
    if name not in {s.value for s in SolverName}:
        raise ParameterError(f"`solver` must be 'fast' or 'clarabel', got {solver!r}")
    chosen = list(CHECK_GROUPS) if groups is None else list(groups)
    unknown = sorted(set(chosen) - set(CHECK_GROUPS))
    if unknown:
        raise ParameterError(f"unknown check group(s) {', '.join(unknown)}: choose from "
                             f"{', '.join(CHECK_GROUPS)}")
    run = {
        "sections": lambda: _sections(name),
        "hardness": lambda: check_hardness(name),
        "sweeps": lambda: check_sweeps(name),
        "areal_operator": check_areal_operator,
        "areal_solver": check_areal_solver,
        "stress": check_stress,
    }
    checks: list[Check] = []
    for group in CHECK_GROUPS:
        if group in chosen:
            checks += run[group]()
    return checks
