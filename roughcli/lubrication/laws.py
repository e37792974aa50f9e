"""Asperity contact laws p_c(h / sigma) fitted to the steps of a sweep (SPEC Sec. 13).

A ring-pack or bearing code with an average Reynolds equation takes the asperity contact
pressure as a function of the nominal separation h / sigma. Here the points come from the
solved contact of the measured surface, one per sweep step: h = mean gap over the nominal
area (contact nodes count 0), sigma = Sq of the solved surface (the composite with
``--counter``), p_c = force / nominal area. Two forms are fitted:

* Greenwood-Tripp: ``p_c = K E* F_5/2(h / sigma)``, one parameter K;
* power: ``p_c = A (Omega - h / sigma)^z`` for ``h / sigma < Omega`` (0 above): A, Omega, z.

with ``F_n(t) = (2 pi)^-1/2 int_t^inf (s - t)^n exp(-s^2 / 2) ds``. :func:`gt_integral`
evaluates F_n in closed form through the parabolic cylinder function,
``F_n(t) = Gamma(n + 1) / sqrt(2 pi) exp(-t^2 / 4) D_{-(n+1)}(t)`` (Gradshteyn & Ryzhik
3.462.1 with u = s - t), so no quadrature is needed.

The fits minimise the squared *logarithmic* residuals, ln p_c - ln p_fit: the pressures of
a sweep span decades (1 to 200 MPa), and a least-squares fit of p itself would ignore the
light-load steps that a lubrication code needs most. The reported ``residual`` is the RMS of
those logarithmic residuals (about the RMS relative error for small values). Only steps
with p_c > 0, a finite h and a positive contact fraction enter a fit.

References
----------
Golub, G. H., Pereyra, V. (1973) The differentiation of pseudo-inverses and nonlinear least
squares problems whose variables separate. SIAM J. Numer. Anal. 10(2), 413-432,
doi:10.1137/0710036.
Greenwood, J. A., Tripp, J. H. (1970) The contact of two nominally flat rough surfaces.
Proc. Instn Mech. Engrs 185, 625-633, doi:10.1243/PIME_PROC_1970_185_069_02.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roughcli.errors import ParameterError

__all__ = ["gt_integral", "ContactLawPoints", "GreenwoodTrippFit", "PowerLawFit",
           "law_points", "fit_greenwood_tripp", "fit_power_law", "GT_ORDER", "MIN_POINTS",
           "OMEGA_SPAN"]

#: The order n of F_n in the Greenwood-Tripp pressure law.
GT_ORDER = 2.5
#: Fewer usable steps than this leave a fit NaN (the power form has three parameters).
MIN_POINTS = 3
#: The power form's Omega is searched in (max h/sigma, max h/sigma + OMEGA_SPAN].
OMEGA_SPAN = 50.0


def gt_integral(t, n: float = GT_ORDER):
    """F_n(t) = (2 pi)^-1/2 int_t^inf (s - t)^n exp(-s^2/2) ds [1], elementwise.

    Parameters
    ----------
    t : float or ndarray [1]
        Separation h / sigma.
    n : float
        Order, > -1 (5/2 for the Greenwood-Tripp pressure, 1 for the contact area).
    """
    from scipy.special import gamma, pbdv

    if not n > -1:
        raise ParameterError(f"`n` = {n!r}: F_n needs n > -1")
    t = np.asarray(t, dtype=float)
    d, _ = pbdv(-(n + 1.0), t)
    out = gamma(n + 1.0) / math.sqrt(2.0 * math.pi) * np.exp(-t * t / 4.0) * d
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class ContactLawPoints:
    """The points a law is fitted to: one per usable step.

    Attributes
    ----------
    separation : ndarray [1]
        h / sigma.
    pressure : ndarray [MPa]
        p_c.
    """

    separation: np.ndarray
    pressure: np.ndarray

    @property
    def size(self) -> int:
        return int(self.separation.size)

    @property
    def range(self) -> tuple[float, float]:
        """(min, max) of h / sigma over the points (NaN, NaN without points)."""
        if not self.size:
            return math.nan, math.nan
        return float(self.separation.min()), float(self.separation.max())


def law_points(mean_gap, pressure, contact_fraction, sigma: float) -> ContactLawPoints:
    """The usable steps: finite h, p_c > 0 and a positive contact fraction.

    Parameters
    ----------
    mean_gap : array_like [mm]
        h per step.
    pressure : array_like [MPa]
        p_c per step (force / nominal area).
    contact_fraction : array_like [1]
    sigma : float [mm]
        Sq of the solved surface.
    """
    h, p, a = (np.asarray(v, dtype=float).ravel() for v in (mean_gap, pressure, contact_fraction))
    if not (math.isfinite(sigma) and sigma > 0):
        return ContactLawPoints(np.zeros(0), np.zeros(0))
    keep = np.isfinite(h) & np.isfinite(p) & np.isfinite(a) & (p > 0) & (a > 0)
    return ContactLawPoints(h[keep] / sigma, p[keep])


@dataclass(frozen=True)
class GreenwoodTrippFit:
    """p_c = K E* F_5/2(h/sigma). ``K`` [1]; ``residual`` RMS of ln p_c - ln p_fit [1]."""

    K: float
    residual: float
    points: int
    separation_range: tuple[float, float]

    def pressure(self, separation, contact_modulus: float):
        """p_c [MPa] at ``separation`` = h/sigma, with E' = ``contact_modulus`` [MPa]."""
        return self.K * 0.5 * contact_modulus * gt_integral(separation)


@dataclass(frozen=True)
class PowerLawFit:
    """p_c = A (Omega - h/sigma)^z below Omega, 0 above; ``A`` [MPa], ``omega``, ``z`` [1].

    ``omega_at_bound``: the best Omega lay at the end of the searched interval (the data
    do not determine it; the fit is then a description of the range only).
    """

    A: float
    omega: float
    z: float
    residual: float
    points: int
    separation_range: tuple[float, float]
    omega_at_bound: bool = False

    def pressure(self, separation):
        """p_c [MPa] at ``separation`` = h/sigma."""
        t = np.asarray(separation, dtype=float)
        d = np.clip(self.omega - t, 0.0, None)
        return self.A * d**self.z


def _nan_gt(points) -> GreenwoodTrippFit:
    return GreenwoodTrippFit(math.nan, math.nan, points.size, points.range)


def fit_greenwood_tripp(points: ContactLawPoints, contact_modulus: float) -> GreenwoodTrippFit:
    """Least squares of ln p_c on ln(K E* F_5/2): ln K is the mean log ratio.

    Parameters
    ----------
    points : ContactLawPoints
    contact_modulus : float [MPa]
        E' (E* = E'/2).
    """
    if points.size < 1:
        return _nan_gt(points)
    f = gt_integral(points.separation)
    ok = f > 0
    if not ok.all():  # F_5/2 underflows beyond h/sigma ~ 38: such a step carries no pressure
        return _nan_gt(points)
    r = np.log(points.pressure) - np.log(0.5 * contact_modulus * f)
    log_k = float(np.mean(r))
    residual = float(np.sqrt(np.mean((r - log_k) ** 2)))
    return GreenwoodTrippFit(math.exp(log_k), residual, points.size, points.range)


def _power_profile(t, lp, omega):
    """Best (ln A, z) for a fixed Omega and the sum of squares: the straight line of least
    squares through (ln(Omega - t), ln p) in closed form; also the sum's derivative
    d/d Omega (by the envelope theorem the partial one at the best ln A and z)."""
    d = omega - t
    x = np.log(d)
    xm = float(x.sum()) / x.size
    dx = x - xm
    sxx = float(dx @ dx)
    if sxx > 0:
        z = float(dx @ lp) / sxx
        log_a = float(lp.sum()) / lp.size - z * xm
    else:  # every point at the same h/sigma: the minimum-norm line, as lstsq gives it
        design = np.column_stack([np.ones_like(x), x])
        (log_a, z), *_ = np.linalg.lstsq(design, lp, rcond=None)
    res = log_a + z * x - lp
    return (float(log_a), float(z)), float(res @ res), 2.0 * z * float(res @ (1.0 / d))


def fit_power_law(points: ContactLawPoints) -> PowerLawFit:
    """Least squares of ln p_c on ln A + z ln(Omega - h/sigma), Omega > max h/sigma.

    Variable projection (Golub & Pereyra 1973): for each Omega the best ln A and z are a
    straight-line fit in closed form, so only the profile S(Omega) of the sum of squares
    is searched, by a bounded scalar search on d = Omega - max h/sigma on a log scale,
    then polished to round-off by Brent's root finder on dS/d Omega where it changes sign
    around that minimum (S's minimum is the minimum over all three parameters). Needs
    :data:`MIN_POINTS` points.
    """
    from scipy.optimize import brentq, minimize_scalar

    nan = PowerLawFit(math.nan, math.nan, math.nan, math.nan, points.size, points.range)
    if points.size < MIN_POINTS:
        return nan
    t, lp = points.separation, np.log(points.pressure)
    t_max = float(t.max())
    scale = max(1.0, float(np.ptp(t)))
    # search the offset d = Omega - t_max on a log scale, so that Omega near t_max is reachable
    lo, hi = math.log(1e-6 * scale), math.log(OMEGA_SPAN)

    def profile(s):
        return _power_profile(t, lp, t_max + math.exp(s))

    found = minimize_scalar(lambda s: profile(s)[1], bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-10, "maxiter": 500})
    s_best = float(found.x)

    def slope(s):  # dS/ds = dS/d Omega * d
        return profile(s)[2] * math.exp(s)

    # bracket the sign change of the slope around the scalar search's minimum (down to
    # Omega = t_max (1 + 1e-12), up to the span)
    floor = math.log(max(1e-12 * abs(t_max), 1e-300))
    width = 1e-6 * (1.0 + abs(s_best))
    a, step = max(floor, s_best - width), width
    ga = slope(a)
    while ga > 0 and a > floor:
        a, step = max(floor, a - step), 4 * step
        ga = slope(a)
    b, step = min(hi, s_best + width), width
    gb = slope(b)
    while gb < 0 and b < hi:
        b, step = min(hi, b + step), 4 * step
        gb = slope(b)
    if ga <= 0 <= gb:
        if ga < 0 < gb:
            s_best = brentq(slope, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                            maxiter=200)
        else:
            s_best = a if ga == 0 else b
    else:  # S still falls at an end of the range: the minimum is that end
        s_best = a if ga > 0 else b
    omega = t_max + math.exp(s_best)
    (log_a, z), ssr, _ = _power_profile(t, lp, omega)
    at_bound = bool(omega >= t_max + OMEGA_SPAN * (1 - 1e-6) or found.x >= hi - 1e-6)
    return PowerLawFit(math.exp(log_a), omega, z, math.sqrt(ssr / t.size), points.size,
                       points.range, at_bound)
