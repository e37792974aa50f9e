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
    """Best (ln A, z) for a fixed Omega: linear least squares of ln p on ln(Omega - t)."""
    x = np.log(omega - t)
    design = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(design, lp, rcond=None)
    res = lp - design @ coef
    return coef, float(res @ res)


def fit_power_law(points: ContactLawPoints) -> PowerLawFit:
    """Least squares of ln p_c on ln A + z ln(Omega - h/sigma), Omega > max h/sigma.

    Omega is found by a bounded scalar search of the profile (the best ln A and z for each
    Omega are linear least squares), then the three parameters are polished together by
    :func:`scipy.optimize.least_squares`. Needs :data:`MIN_POINTS` points.
    """
    from scipy.optimize import least_squares, minimize_scalar

    nan = PowerLawFit(math.nan, math.nan, math.nan, math.nan, points.size, points.range)
    if points.size < MIN_POINTS:
        return nan
    t, lp = points.separation, np.log(points.pressure)
    t_max = float(t.max())
    scale = max(1.0, float(np.ptp(t)))
    # search the offset d = Omega - t_max on a log scale, so that Omega near t_max is reachable
    lo, hi = math.log(1e-6 * scale), math.log(OMEGA_SPAN)
    found = minimize_scalar(lambda s: _power_profile(t, lp, t_max + math.exp(s))[1],
                            bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-10, "maxiter": 500})
    omega = t_max + math.exp(found.x)
    (log_a, z), _ = _power_profile(t, lp, omega)

    def residuals(q):
        return q[0] + q[1] * np.log(np.clip(q[2] - t, 1e-300, None)) - lp

    polished = least_squares(residuals, [log_a, z, omega], xtol=1e-15, ftol=1e-15, gtol=1e-15,
                             bounds=([-np.inf, -np.inf, t_max * (1 + 1e-12) + 1e-300],
                                     [np.inf, np.inf, t_max + OMEGA_SPAN]),
                             method="trf")
    log_a, z, omega = (float(v) for v in polished.x)
    res = residuals(polished.x)
    at_bound = bool(omega >= t_max + OMEGA_SPAN * (1 - 1e-6) or found.x >= hi - 1e-6)
    return PowerLawFit(math.exp(log_a), omega, z, float(np.sqrt(np.mean(res**2))), points.size,
                       points.range, at_bound)
