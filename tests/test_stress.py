"""Subsurface stress (SPEC Sec. 11): closed forms and direct integration as references.

Every expected value here is computed in this file from a formula with its source, never
from roughcli.contact.stress:

- Hertz line contact on the axis x = 0 (McEwen 1949, SPEC Sec. 11):
  sigma_z = -p0 b / sqrt(b^2 + z^2),
  sigma_x = -p0 [(b^2 + 2 z^2) / (b sqrt(b^2 + z^2)) - 2 z / b];
  SPEC's numbers from them: largest principal shear 0.300 p0 at z = 0.786 b, largest von
  Mises stress 0.557 p0 at z = 0.704 b (nu = 0.3).
- The Flamant line-load solutions (Johnson 1985, Sec. 2.2), integrated over each cell with
  scipy.integrate.quad, for a random pressure and a friction traction.
- Sliding Hertz line contact, q = mu p: on the surface inside the contact
  sigma_x = -p0 [sqrt(1 - x^2/b^2) + 2 mu x / b] (Johnson 1985 Sec. 7.2), hence the tensile
  peak 2 mu p0 at the trailing edge x = -b; outside the contact the Cauchy integral of the
  semi-ellipse gives sigma_x = -2 mu p0 (x - sign(x) sqrt(x^2 - b^2)) / b.
  The whole field from the complex potentials of the Flamant solutions with
  G(zeta) = int p(s) / (zeta - s) ds = (pi p0 / b) (zeta - sqrt(zeta^2 - b^2)),
  zeta = x + i z (the closed form McEwen 1949 wrote in real variables); this file checks
  it against McEwen's axis formulas and against quad before using it.
  Hamilton (1983) and Johnson (1985, Sec. 7.2) describe qualitatively what friction does:
  the largest stress grows, moves towards the surface and towards the leading edge, and
  reaches the surface for mu above about 0.3. No number is taken from them: the numbers
  tested are derived here from the closed form (mu = 0.25, nu = 0.3: largest von Mises
  0.6093 p0 at z = 0.49 b, x = +0.676 b, against 0.5575 p0 at 0.704 b without friction;
  the largest surface value inside the contact 0.598 p0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from roughcli.contact.stress import (
    StressMaxima,
    SubsurfaceStress,
    default_stress_depth,
    depth_grid,
    graded_depth_grid,
    stress_maxima,
    subsurface_stress,
)
from roughcli.errors import ParameterError

B = 1.0  # Hertz half-width [mm]
P0 = 1000.0  # peak pressure [MPa]
NU = 0.3


def hertz_grid(n=4097):
    """N nodes over [-2b, 2b] (odd, so that x = 0 is a node) and the Hertz pressure."""
    x = np.linspace(-2 * B, 2 * B, n)
    p = P0 * np.sqrt(np.clip(1.0 - (x / B) ** 2, 0.0, None))
    return x, p


def von_mises(sx, sz, txz, nu=NU):
    sy = nu * (sx + sz)
    return np.sqrt(((sx - sy) ** 2 + (sy - sz) ** 2 + (sz - sx) ** 2) / 2 + 3 * txz**2)


def mcewen_axis(z):
    """(sigma_x, sigma_z) on x = 0 under a Hertz line contact (SPEC Sec. 11)."""
    root = np.sqrt(B**2 + z**2)
    return -P0 * ((B**2 + 2 * z**2) / (B * root) - 2 * z / B), -P0 * B / root


def hertz_field(x, z, mu):
    """Closed-form (sigma_x, sigma_z, tau_xz) of the Hertz pressure plus q = mu p, z > 0.

    From the Flamant solutions: for a normal load, sigma_x + sigma_z = (2/pi) Im G,
    sigma_z - sigma_x = -(2/pi) z Re G', tau_xz = -(1/pi) z Im G'; for the tangential
    traction (H = mu G) sigma_x + sigma_z = -(2/pi) Re H, sigma_x - sigma_z =
    -(2/pi) (Re H - z Im H'), tau_xz = (1/pi) (Im H + z Re H').
    """
    zeta = np.asarray(x) + 1j * np.asarray(z)
    root = np.sqrt(zeta - B) * np.sqrt(zeta + B)  # the branch that tends to zeta at infinity
    g = math.pi * P0 / B * (zeta - root)
    dg = math.pi * P0 / B * (1 - zeta / root)
    s_sum = 2 / math.pi * g.imag
    s_dif = -2 / math.pi * z * dg.real  # sigma_z - sigma_x
    sx, sz, txz = (s_sum - s_dif) / 2, (s_sum + s_dif) / 2, -z * dg.imag / math.pi
    h, dh = mu * g, mu * dg
    t_sum = -2 / math.pi * h.real
    t_dif = -2 / math.pi * (h.real - z * dh.imag)  # sigma_x - sigma_z
    return (sx + (t_sum + t_dif) / 2, sz + (t_sum - t_dif) / 2,
            txz + (h.imag + z * dh.real) / math.pi)


# --- frictionless Hertz: SPEC Sec. 11 -----------------------------------------------------

def test_hertz_axis_matches_mcewen():
    x, p = hertz_grid()
    z = np.linspace(0.1, 3.0, 20) * B
    s = subsurface_stress(x, p, z, poisson=NU)
    axis = np.flatnonzero(x == 0.0)[0]
    sx, sz = mcewen_axis(z)
    np.testing.assert_allclose(s.sigma_z[:, axis], sz, rtol=5e-3)
    np.testing.assert_allclose(s.sigma_x[:, axis], sx, rtol=5e-3)
    np.testing.assert_allclose(s.tau_xz[:, axis], 0.0, atol=1e-9 * P0)  # symmetry
    np.testing.assert_allclose(s.sigma_y, NU * (s.sigma_x + s.sigma_z))


def test_hertz_maxima_match_spec_numbers():
    x, p = hertz_grid()
    z = depth_grid(2.0 * B, 400)
    half_step = 0.5 * (z[1] - z[0])  # 0.0025 b: the depths must be the nearest grid points
    s = subsurface_stress(x, p, z, poisson=NU)
    m = stress_maxima(s)
    assert isinstance(m, StressMaxima) and m == s.maxima()
    assert m.max_shear == pytest.approx(0.300 * P0, rel=0.01)
    assert m.max_shear_depth == pytest.approx(0.786 * B, abs=half_step)
    assert m.max_von_mises == pytest.approx(0.557 * P0, rel=0.01)
    assert m.max_von_mises_depth == pytest.approx(0.704 * B, abs=half_step)
    assert abs(m.max_von_mises_x) <= (x[1] - x[0])  # on the axis
    # the fields are the ones the scalars name
    assert np.allclose(s.max_shear, np.hypot((s.sigma_x - s.sigma_z) / 2, s.tau_xz))
    assert np.allclose(s.von_mises, von_mises(s.sigma_x, s.sigma_z, s.tau_xz))


# --- superposition against direct integration of the Flamant kernels ----------------------

def flamant(component, X, z, tangential):
    """Flamant line-load stress per unit load at offset X, depth z (Johnson Sec. 2.2)."""
    r4 = (X * X + z * z) ** 2
    if tangential:
        num = (X**3, X * z * z, X * X * z)[component]
    else:
        num = (X * X * z, z**3, X * z * z)[component]
    return -2.0 / math.pi * num / r4


@pytest.mark.parametrize("mu", [0.0, 0.4])
def test_superposition_matches_quad_of_flamant(mu):
    rng = np.random.default_rng(7)
    n, h = 48, 0.01
    x = (np.arange(n) - n / 2) * h + 0.3
    p = rng.uniform(0, 500, n) * (rng.random(n) < 0.6)
    depths = np.array([0.3 * h, 2.5 * h, 0.2])
    s = subsurface_stress(x, p, depths, poisson=0.25, friction=mu)
    fields = (s.sigma_x, s.sigma_z, s.tau_xz)
    for iz, z in enumerate(depths):
        for i in (0, 13, 31, n - 1):
            for c in range(3):
                total = 0.0
                for j in np.flatnonzero(p):
                    lo, hi = x[j] - h / 2, x[j] + h / 2
                    def f(s_, c=c, z=z, xi=x[i]):
                        X = xi - s_
                        return flamant(c, X, z, False) + mu * flamant(c, X, z, True)
                    val, _ = quad(f, lo, hi, epsabs=1e-12, epsrel=1e-12, limit=200)
                    total += p[j] * val
                assert fields[c][iz, i] == pytest.approx(total, rel=1e-8, abs=1e-8 * p.max())


# --- sliding: q = mu p --------------------------------------------------------------------

def test_reference_field_is_mcewen_and_flamant():
    """The test's own closed form: McEwen's axis formulas (mu = 0) and quad (mu = 0.25)."""
    z = np.linspace(0.05, 3.0, 7)
    sx, sz, txz = hertz_field(0.0, z, 0.0)
    ax, az = mcewen_axis(z)
    np.testing.assert_allclose(sx, ax, rtol=1e-12)
    np.testing.assert_allclose(sz, az, rtol=1e-12)
    x0, z0, mu = 0.3, 0.4, 0.25
    ref = hertz_field(x0, z0, mu)
    for c in range(3):
        def f(s_, c=c):
            pr = P0 * math.sqrt(max(0.0, 1 - (s_ / B) ** 2))
            return pr * (flamant(c, x0 - s_, z0, False) + mu * flamant(c, x0 - s_, z0, True))
        val, _ = quad(f, -B, B, epsabs=1e-10, limit=200)
        assert ref[c] == pytest.approx(val, rel=1e-10)


def test_sliding_surface_stress_closed_form():
    mu = 0.25
    x, p = hertz_grid()
    s = subsurface_stress(x, p, np.array([0.0]), poisson=NU, friction=mu)
    # on the surface the tractions themselves, exactly
    np.testing.assert_allclose(s.sigma_z[0], -p, atol=1e-9 * P0)
    np.testing.assert_allclose(s.tau_xz[0], -mu * p, atol=1e-9 * P0)
    inside = np.abs(x) <= 0.9 * B
    root = np.sqrt(np.clip(1 - (x / B) ** 2, 0, None))
    expected = -P0 * (root + 2 * mu * x / B)  # Johnson Sec. 7.2
    np.testing.assert_allclose(s.sigma_x[0, inside], expected[inside], atol=2e-3 * P0)
    outside = np.abs(x) >= 1.1 * B
    xo = x[outside]
    expected_out = -2 * mu * P0 * (xo - np.sign(xo) * np.sqrt(xo**2 - B**2)) / B
    np.testing.assert_allclose(s.sigma_x[0, outside], expected_out, atol=2e-3 * P0)
    # the tensile peak 2 mu p0 at the trailing edge x = -b (Johnson Sec. 7.2); sampled
    # pressure converges there like sqrt(h / b) = 3 % (h = b / 1024)
    peak = int(np.argmax(s.sigma_x[0]))
    assert s.sigma_x[0, peak] == pytest.approx(2 * mu * P0, rel=0.03)
    assert x[peak] == pytest.approx(-B, abs=0.01 * B)


def test_sliding_field_and_largest_von_mises():
    mu = 0.25
    x, p = hertz_grid()
    z = depth_grid(1.5 * B, 300)
    s = subsurface_stress(x, p, z, poisson=NU, friction=mu)
    X, Z = np.meshgrid(x, z)
    ref = hertz_field(X, Z, mu)
    deep = z >= 0.02 * B
    for got, want in zip((s.sigma_x, s.sigma_z, s.tau_xz), ref):
        np.testing.assert_allclose(got[deep], want[deep], atol=2e-3 * P0)
    vm = von_mises(*ref)
    iz, ix = np.unravel_index(int(np.argmax(vm)), vm.shape)
    m = s.maxima()
    assert m.max_von_mises == pytest.approx(vm[iz, ix], rel=0.01)
    # the same grid point as the closed form's (depth step 0.005 b, x step 0.001 b)
    assert m.max_von_mises_depth == pytest.approx(z[iz], abs=0.5 * (z[1] - z[0]))
    assert m.max_von_mises_x == pytest.approx(x[ix], abs=0.5 * (x[1] - x[0]))
    # the closed form's numbers (module doc): 0.6093 p0 at z = 0.49 b, x = 0.676 b
    assert m.max_von_mises == pytest.approx(0.6093 * P0, rel=0.01)
    assert m.max_von_mises_depth == pytest.approx(0.49 * B, abs=0.01 * B)
    assert m.max_von_mises_x == pytest.approx(0.676 * B, abs=0.01 * B)
    # larger and shallower than without friction (0.557 p0 at 0.704 b), towards the
    # leading edge (+x), still below the surface, where the closed form's largest value
    # inside the contact is 0.598 p0
    xs = np.linspace(-0.9999, 0.9999, 20001) * B
    root = np.sqrt(1 - (xs / B) ** 2)
    surface = von_mises(-P0 * (root + 2 * mu * xs / B), -P0 * root, -mu * P0 * root)
    assert surface.max() == pytest.approx(0.598 * P0, rel=1e-3)
    assert m.max_von_mises > 0.557 * P0 * 1.05
    assert 0.3 * B < m.max_von_mises_depth < 0.704 * B
    assert m.max_von_mises_x > 0
    assert m.max_von_mises > surface.max()


def test_friction_sign_mirrors_the_field():
    x, p = hertz_grid(513)
    z = depth_grid(1.0, 10)
    plus = subsurface_stress(x, p, z, poisson=NU, friction=0.2)
    minus = subsurface_stress(x, p, z, poisson=NU, friction=-0.2)
    np.testing.assert_allclose(minus.sigma_x, plus.sigma_x[:, ::-1], atol=1e-9 * P0)
    np.testing.assert_allclose(minus.tau_xz, -plus.tau_xz[:, ::-1], atol=1e-9 * P0)
    # the mirror alone holds for a sign flipped everywhere: pin the absolute direction.
    # friction > 0 is a traction q = mu p in +x on the body (module doc): the surface
    # shear is tau_xz = -q and the tensile peak sits at the trailing edge x = -b
    # (Johnson 1985 Sec. 7.2: sigma_x = -p0 (sqrt(1 - x^2/b^2) + 2 mu x / b) inside)
    top = subsurface_stress(x, p, np.array([0.0]), poisson=NU, friction=0.2)
    np.testing.assert_allclose(top.tau_xz[0], -0.2 * p, atol=1e-9 * P0)
    assert x[int(np.argmax(top.sigma_x[0]))] < -0.9 * B
    assert top.sigma_x[0].max() > 0.3 * P0
    assert top.sigma_x[0, x > 0].max() < 0.05 * P0  # the leading half stays compressive


# --- depth helpers, scalars, errors -------------------------------------------------------

def test_default_depth_and_grid():
    x = np.arange(10) * 0.1
    p = np.array([0, 1, 1, 0, 0, 2, 2, 2, 0, 0], dtype=float)
    assert default_stress_depth(x, p) == pytest.approx(3 * 3 * 0.1 / 2)  # widest run: 3 cells
    assert default_stress_depth(x, np.zeros(10)) == pytest.approx(0.9 / 4)
    np.testing.assert_allclose(depth_grid(2.0, 4), [0.5, 1.0, 1.5, 2.0])
    assert depth_grid(1.0).size == 100


def test_no_load_gives_zero_maxima_and_nan_positions():
    x = np.arange(8) * 0.1
    s = subsurface_stress(x, np.zeros(8), depth_grid(0.2, 5), poisson=NU)
    assert isinstance(s, SubsurfaceStress) and s.von_mises.shape == (5, 8)
    m = s.maxima()
    assert m.max_von_mises == 0 and math.isnan(m.max_von_mises_depth)
    assert math.isnan(m.max_von_mises_x) and math.isnan(m.max_shear_depth)


def test_long_section_uses_depth_chunks():
    # more depths than one chunk holds at this N: the chunks must join seamlessly
    from roughcli.contact import stress as mod

    n = 4096
    x = np.arange(n) * 1e-3
    p = np.where(np.abs(x - 2.0) < 0.3, 100.0, 0.0)
    z = depth_grid(1.0, 2 * (mod._CHUNK_ELEMENTS // (2 * n)) + 3)
    s = subsurface_stress(x, p, z, poisson=NU)
    one = subsurface_stress(x, p, z[-1:], poisson=NU)
    np.testing.assert_allclose(s.sigma_z[-1], one.sigma_z[0], rtol=0, atol=1e-12 * 100)


@pytest.mark.parametrize("kwargs, match", [
    (dict(x=np.array([0.0, 0.1, 0.3])), "uniform spacing"),
    (dict(x=np.array([0.0])), "at least 2"),
    (dict(pressure=np.ones(3)), "shape of `x`"),
    (dict(pressure=np.array([1.0, np.nan, 0, 0])), "NaN"),
    (dict(depths=np.array([-0.1])), "depths"),
    (dict(depths=np.array([])), "non-empty"),
    (dict(poisson=0.6), "poisson"),
    (dict(friction=math.inf), "friction"),
])
def test_bad_arguments_raise(kwargs, match):
    args = dict(x=np.arange(4) * 0.1, pressure=np.ones(4), depths=np.array([0.1]),
                poisson=NU, friction=0.0)
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        subsurface_stress(args.pop("x"), args.pop("pressure"), args.pop("depths"), **args)


@pytest.mark.parametrize("depth, points, match", [
    (0.0, 10, "--stress-depth"), (math.nan, 10, "--stress-depth"),
    (1.0, 0, "--stress-points"), (1.0, 2.5, "--stress-points"),
])
def test_bad_depth_grid_raises(depth, points, match):
    with pytest.raises(ParameterError, match=match):
        depth_grid(depth, points)


# --- the graded default grid: narrow contacts of different widths --------------------------

def hertz_field_at(x, z, b, p0):
    """Frictionless closed-form (sigma_x, sigma_z, tau_xz) of one Hertz contact of half-width
    b and peak p0 centred on x = 0 (``hertz_field`` with mu = 0, scaled)."""
    zeta = np.asarray(x) + 1j * np.asarray(z)
    root = np.sqrt(zeta - b) * np.sqrt(zeta + b)
    g = math.pi * p0 / b * (zeta - root)
    dg = math.pi * p0 / b * (1 - zeta / root)
    s_sum, s_dif = 2 / math.pi * g.imag, -2 / math.pi * z * dg.real
    return (s_sum - s_dif) / 2, (s_sum + s_dif) / 2, -z * dg.imag / math.pi


# (centre, half-width, peak) [mm, mm, MPa]: micron-wide asperity contacts beside a wide one
NARROW_CONTACTS = ((0.1, 0.001, 2000.0), (0.3, 0.004, 1500.0), (0.8, 0.03, 1000.0))


def narrow_contacts_section(h=5e-5, length=1.2):
    x = np.arange(round(length / h) + 1) * h
    p = np.zeros_like(x)
    for c, b, p0 in NARROW_CONTACTS:
        p += p0 * np.sqrt(np.clip(1.0 - ((x - c) / b) ** 2, 0.0, None))
    return x, p


def exact_max_depth(c, b):
    """Depth of the largest von Mises stress on the axis x = c of the contact (c, b), from the
    closed-form fields of all NARROW_CONTACTS summed, on a 0.5e-5 b grid; and its value."""
    z = np.linspace(0.3 * b, 1.2 * b, 180001)
    total = [0.0, 0.0, 0.0]
    for c2, b2, p2 in NARROW_CONTACTS:
        total = [t + f for t, f in zip(total, hertz_field_at(c - c2, z, b2, p2))]
    vm = von_mises(*total)
    return float(z[np.argmax(vm)]), float(vm.max())


def local_step(z, depth):
    """The grid step of ``z`` bracketing ``depth``."""
    k = int(np.searchsorted(z, depth))
    return float(z[k] - z[k - 1])


def test_graded_grid_resolves_every_contact_depth():
    x, p = narrow_contacts_section()
    z = graded_depth_grid(x, [p])
    h = x[1] - x[0]
    # the grid's own numbers: 100 geometric depths from 1/20 of the narrowest patch
    # half-width (nodes with p > 0: 39 cells, 0.975 um) to 3 x the widest (1199 cells)
    assert z.size == 100
    assert z[0] == pytest.approx(0.05 * 39 * h / 2, rel=1e-12)
    assert z[-1] == pytest.approx(3 * 1199 * h / 2, rel=1e-12)
    np.testing.assert_allclose(z[1:] / z[:-1], (z[-1] / z[0]) ** (1 / 99), rtol=1e-12)
    s = subsurface_stress(x, p, z, poisson=NU)
    for c, b, p0 in NARROW_CONTACTS:
        want, vm_max = exact_max_depth(c, b)
        # the contacts hardly interact: SPEC's isolated-contact numbers hold
        assert want == pytest.approx(0.704 * b, abs=0.002 * b)
        assert vm_max == pytest.approx(0.557 * p0, abs=1e-3 * p0)
        near = np.abs(x - c) <= b
        field = s.von_mises[:, near]
        iz, ix = np.unravel_index(int(np.argmax(field)), field.shape)
        assert x[near][ix] == pytest.approx(c, abs=0.5 * h)  # on the axis
        # the grid depth nearest the exact one: less than half the local step away
        assert abs(z[iz] - want) < 0.5 * local_step(z, want), (b, z[iz], want)
        assert field.max() == pytest.approx(vm_max, rel=0.01)
    # the section's reported maximum is the narrowest contact's (highest p0), not at the
    # first depth, within half a step of the closed form
    m = s.maxima()
    want, vm_max = exact_max_depth(*NARROW_CONTACTS[0][:2])
    assert m.max_von_mises == pytest.approx(vm_max, rel=0.01)
    assert m.max_von_mises_depth > z[0]
    assert abs(m.max_von_mises_depth - want) < 0.5 * local_step(z, want)


def test_uniform_grid_puts_narrow_maxima_at_the_first_depth():
    # what the graded grid replaces: 100 uniform depths to 3 x the widest half-width have
    # a first depth (0.9 um) deeper than the narrowest contact's maximum (0.70 um)
    x, p = narrow_contacts_section()
    z = depth_grid(default_stress_depth(x, p), 100)
    assert z[0] > exact_max_depth(*NARROW_CONTACTS[0][:2])[0]
    assert subsurface_stress(x, p, z, poisson=NU).maxima().max_von_mises_depth == z[0]


def test_graded_grid_without_contact_and_one_point():
    x = np.arange(11) * 0.1
    np.testing.assert_allclose(graded_depth_grid(x, [np.zeros(11)], 4),
                               depth_grid(0.25, 4))
    np.testing.assert_allclose(graded_depth_grid(x, [], 4), depth_grid(0.25, 4))
    p = np.zeros(11)
    p[2:5] = 1.0  # 3 cells
    q = np.zeros(11)
    q[8] = 1.0  # 1 cell: the narrowest, over both sections
    np.testing.assert_allclose(graded_depth_grid(x, [p, q], 1), [3 * 0.15])
    z = graded_depth_grid(x, [p, q], 3)
    np.testing.assert_allclose(z, [0.05 * 0.05, math.sqrt(0.05 * 0.05 * 0.45), 0.45])
    with pytest.raises(ParameterError, match="--stress-points"):
        graded_depth_grid(x, [p], 0)
