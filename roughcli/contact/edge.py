"""Edge-loading detection: has the load piled up on the ends of a section? (issue 4, item 5)

A rigid flat pressed on a long, free, nominally flat profile acts like a flat punch: the
mean pressure follows p(t) ~ 1 / sqrt(1 - t^2), t = 2 x / L, and piles load onto the
profile's ends, where the answer depends on where the profile was cut rather than on the
surface (Johnson 1985, Sec. 2.8). The statistic here is the share of the force carried
by the outer ``window`` fraction of the section at *each* end (default 10 %, i.e. the
outer 20 % of the length in all):

    share = F(|x - x_mid| > (1/2 - window) L) / F.

Reference values of the default window: a uniform pressure gives 2 window = 0.20, a
flat punch 1 - (2/pi) arcsin(1 - 2 window) = 0.41, a Hertzian contact well inside the
section 0. :func:`edge_warning` warns above three quarters of the way from uniform to
flat punch (0.357 for the default window).

Why a fixed fraction and not a few correlation lengths: the punch profile is
scale-free (it depends on x/L only), so a fixed fraction of the length measures it the
same way on every section, while a window of a few correlation lengths holds only a few
asperities and measures their heights more than the pile-up. ``correlation_length``
is still accepted: the window per end is then 3 correlation lengths (capped at L/4,
see :func:`edge_window`), and the warning threshold follows the window through
:func:`expected_shares` (pass the same window to :func:`edge_warning`).

Calibration (fast solver, steel on steel, load control unless said):

* a flat rigid plane on a flat Gaussian rough profile of 18.7 mm (h = 1.14 um,
  Sq = 0.45 um, correlation length 10 um, three seeds): share 0.39 to 0.40 at
  1000 N/mm (contact 2.8 %), 0.29 to 0.40 at 100 N/mm, 0.07 to 0.40 at 20 N/mm (5 to 7
  contact patches in all). The issue's measurement, 40 % in the outer 20 %, is the
  dense-contact value, and equals the flat punch's 0.41.
* the same profiles with R = 500 mm: share 0 (the contact stays in the middle).
* ``sample_data/liner.h5``, the paper's case (R1 = R2 = 1000 mm, i.e. R = 500 mm,
  g0 = 9e-5 mm), sections y = 0, 0.2, 0.4, 0.6, 0.8 mm: 0.25, 0.14, 0.22, 0.00, 0.34:
  no warning. Every 25th row: 0 to 0.38 (mean 0.15, 1 of 29 rows above 0.357). On a
  0.8 mm section the curvature lowers the ends by only L^2 / (8 R) = 0.16 um against
  Sq = 0.45 um, so whether the outer plateaus carry load is decided by a handful of
  plateaus; the same rows with flat bodies give 0.04 to 0.52 (mean 0.28).

References
----------
Johnson, K. L. (1985). Contact Mechanics, Sec. 2.8 (rigid flat punch).
doi:10.1017/CBO9781139171731
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.errors import ParameterError

__all__ = [
    "DEFAULT_WINDOW",
    "CORRELATION_LENGTHS",
    "edge_window",
    "edge_load_share",
    "expected_shares",
    "default_threshold",
    "edge_warning",
]

#: Fraction of the section length at each end that counts as "edge".
DEFAULT_WINDOW = 0.1
#: Window per end, in correlation lengths, when a correlation length is given.
CORRELATION_LENGTHS = 3.0


def edge_window(length: float, window: float = DEFAULT_WINDOW,
                correlation_length: float | None = None) -> float:
    """The window per end as a fraction of the section length [1].

    Parameters
    ----------
    length : float [mm]
        Section length L = n h.
    window : float [1]
        Fraction of L at each end, in (0, 0.25].
    correlation_length : float [mm], optional
        When given, the window per end is ``CORRELATION_LENGTHS`` (3) correlation
        lengths instead, capped at L/4.
    """
    if not (math.isfinite(length) and length > 0):
        raise ParameterError(f"`length` must be a positive length in mm, got {length!r}")
    if correlation_length is None:
        if not (math.isfinite(window) and 0 < window <= 0.25):
            raise ParameterError(f"`window` must be a fraction in (0, 0.25], got {window!r}")
        return float(window)
    if not (math.isfinite(correlation_length) and correlation_length > 0):
        raise ParameterError(
            f"`correlation_length` must be a positive length in mm, got {correlation_length!r}")
    return min(0.25, CORRELATION_LENGTHS * correlation_length / length)


def edge_load_share(x, pressure, correlation_length: float | None = None,
                    window: float = DEFAULT_WINDOW) -> float:
    """Share of the force carried near the two ends of a section [1].

    Parameters
    ----------
    x : ndarray, shape (n,) [mm]
        Node positions (uniform grid); each node carries a cell of width h.
    pressure : ndarray, shape (n,) [MPa]
    correlation_length : float [mm], optional
        When given, the window per end is 3 correlation lengths (see :func:`edge_window`).
    window : float [1]
        Fraction of the section length L = n h at each end (default 0.1).

    Returns
    -------
    float [1]
        Force on the nodes within ``window`` L of either end of the section, over the
        total force; NaN when the force is zero or the pressure is not finite.
    """
    x = np.asarray(x, dtype=float)
    p = np.asarray(pressure, dtype=float)
    if x.ndim != 1 or p.shape != x.shape or x.size < 2:
        raise ParameterError(
            f"`x` and `pressure` must be 1-D arrays of the same length >= 2, got shapes "
            f"{x.shape} and {p.shape}")
    h = abs(float(x[1] - x[0]))
    length = x.size * h
    frac = edge_window(length, window, correlation_length)
    total = float(p.sum())
    if not (np.all(np.isfinite(p)) and total > 0):
        return math.nan
    mid = 0.5 * (float(x[0]) + float(x[-1]))
    edge = np.abs(x - mid) > (0.5 - frac) * length
    return float(p[edge].sum()) / total


def expected_shares(window: float = DEFAULT_WINDOW) -> tuple[float, float]:
    """(uniform, flat punch) values of :func:`edge_load_share` for a window [1].

    Uniform pressure: 2 window. Flat punch, p ~ (1 - t^2)^(-1/2):
    1 - (2/pi) arcsin(1 - 2 window).
    """
    if not (math.isfinite(window) and 0 < window <= 0.25):
        raise ParameterError(f"`window` must be a fraction in (0, 0.25], got {window!r}")
    return 2 * window, 1 - (2 / math.pi) * math.asin(1 - 2 * window)


def default_threshold(window: float = DEFAULT_WINDOW) -> float:
    """Three quarters of the way from uniform to flat punch (0.357 for window 0.1) [1]."""
    uniform, punch = expected_shares(window)
    return uniform + 0.75 * (punch - uniform)


def edge_warning(share: float, threshold: float | None = None, *,
                 window: float = DEFAULT_WINDOW, least: float | None = None) -> str | None:
    """A one-line warning when ``share`` exceeds ``threshold``, else None.

    With ``least`` (the smallest flagged share of several sections, ``share`` the largest),
    the warning quotes the range, e.g. "38-41% of the force", so that one line about
    many sections does not quote one of them for all.

    Parameters
    ----------
    share : float [1]
        From :func:`edge_load_share` (NaN never warns).
    threshold : float [1], optional
        Default :func:`default_threshold` of ``window``.
    window : float [1]
        The window per end that ``share`` was measured with.
    """
    if threshold is None:
        threshold = default_threshold(window)
    if not (math.isfinite(threshold) and 0 < threshold < 1):
        raise ParameterError(f"`threshold` must be a fraction in (0, 1), got {threshold!r}")
    if not math.isfinite(share) or share <= threshold:
        return None
    uniform, punch = expected_shares(window)
    low = f"{least:.0%}".rstrip("%") if least is not None and math.isfinite(least) else None
    amount = f"{low}-{share:.0%}" if low is not None and f"{low}%" != f"{share:.0%}" \
        else f"{share:.0%}"
    return (f"edge loading: {amount} of the force is on the outer {window:.0%} of the "
            f"section at each end (uniform {uniform:.0%}, flat punch {punch:.0%}), so the "
            f"result depends on where the profile was cut; add a curvature "
            f"(--radius1/--radius2), use --boundary periodic for a map that tiles, or solve "
            f"a shorter window")
