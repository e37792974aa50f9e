"""Invalid points on a section: interpolate, refuse, or drop the section.

Optical instruments leave invalid points (NaN, or False in a validity mask) where the
surface was too steep or too dark. The contact problem needs a height at every node of a
uniform grid, so each section is treated by one policy (``--missing``):

``interpolate`` (default)
    Fill each run of invalid points linearly between its valid neighbours along the
    section (a run at either end takes the height of its one valid neighbour). A run
    longer than ``max_gap`` consecutive points is not bridged silently: the section is
    skipped, with a message that names the run, so the user can raise ``--max-gap`` or
    choose other sections.
``error``
    Any invalid point is an error (:class:`~roughcli.errors.InvalidPointsError`), a
    section with no valid point too.
``drop``
    A section with any invalid point is skipped (not solved); the others are solved.

Under ``interpolate`` and ``drop``, a section whose invalid fraction exceeds
``max_invalid_fraction`` (default 50 %), or that has no valid point at all, is skipped:
filling most of a profile would invent the surface. A skipped
section should be recorded with status ``SKIPPED`` (6) and NaN results.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from roughcli.errors import InvalidPointsError, ParameterError

__all__ = ["MissingPolicy", "MissingResult", "fill_missing", "runs_of_invalid",
           "DEFAULT_MAX_GAP", "DEFAULT_MAX_INVALID_FRACTION", "check_missing_options"]

DEFAULT_MAX_GAP = 5  # points
DEFAULT_MAX_INVALID_FRACTION = 0.5


class MissingPolicy(str, Enum):
    interpolate = "interpolate"
    error = "error"
    drop = "drop"


@dataclass(frozen=True)
class MissingResult:
    """What :func:`fill_missing` did to one section.

    Attributes
    ----------
    heights : ndarray, shape (n,) [mm]
        Filled heights (``interpolate``), or the heights as given (NaN at invalid points)
        when nothing was filled or the section is skipped.
    n_invalid : int
        Invalid points on the section.
    n_filled : int
        Points filled by interpolation (0 unless ``interpolate`` filled the section).
    longest_run : int
        Longest run of consecutive invalid points.
    skip : bool
        True: do not solve this section (record status SKIPPED).
    message : str
        One line saying what was done (empty when the section had no invalid point).
    """

    heights: np.ndarray
    n_invalid: int
    n_filled: int
    longest_run: int
    skip: bool
    message: str


def runs_of_invalid(invalid: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in ``invalid``."""
    inv = np.asarray(invalid, dtype=bool)
    if not inv.any():
        return []
    d = np.diff(np.concatenate(([0], inv.view(np.int8), [0])))
    starts = np.nonzero(d == 1)[0]
    stops = np.nonzero(d == -1)[0]
    return list(zip(starts.tolist(), stops.tolist()))


def check_missing_options(policy, max_gap: int = DEFAULT_MAX_GAP,
                          max_invalid_fraction: float = DEFAULT_MAX_INVALID_FRACTION) -> str:
    """The policy's name; raises ParameterError on an unknown policy or a bad bound."""
    policy = policy.value if isinstance(policy, Enum) else str(policy)
    if policy not in {p.value for p in MissingPolicy}:
        raise ParameterError(
            f"`missing` must be one of interpolate, error, drop, got {policy!r}"
        )
    if isinstance(max_gap, bool) or not isinstance(max_gap, (int, np.integer)) or max_gap < 0:
        raise ParameterError(f"`max_gap` must be a non-negative number of points, got {max_gap!r}")
    if not (0.0 <= max_invalid_fraction <= 1.0):
        raise ParameterError(
            f"`max_invalid_fraction` must be in [0, 1], got {max_invalid_fraction!r}"
        )
    return policy


def fill_missing(
    heights,
    valid=None,
    policy: str | MissingPolicy = MissingPolicy.interpolate,
    *,
    max_gap: int = DEFAULT_MAX_GAP,
    max_invalid_fraction: float = DEFAULT_MAX_INVALID_FRACTION,
    dx: float = 1.0,
    label: str = "section",
) -> MissingResult:
    """Apply a missing-data policy to the heights of one section.

    Parameters
    ----------
    heights : array_like, shape (n,) [mm]
        Heights along the section; NaN counts as invalid.
    valid : array_like of bool, shape (n,), optional
        Validity mask (True = valid); None: only NaN is invalid.
    policy : {"interpolate", "error", "drop"}
    max_gap : int
        Longest run of consecutive invalid points ``interpolate`` bridges.
    max_invalid_fraction : float [1]
        Above this fraction of invalid points the section is skipped.
    dx : float [mm]
        Spacing, only to say in messages where a run lies.
    label : str
        Names the section in messages, e.g. ``"section y = 0.2 mm (row 175)"``.

    Returns
    -------
    MissingResult
    """
    policy = check_missing_options(policy, max_gap, max_invalid_fraction)
    z = np.array(heights, dtype=float).ravel()
    invalid = ~np.isfinite(z)
    if valid is not None:
        v = np.asarray(valid, dtype=bool).ravel()
        if v.shape != z.shape:
            raise ParameterError(f"`valid` has shape {v.shape}, the heights {z.shape}")
        invalid |= ~v
    z[invalid] = np.nan
    n = z.size
    n_invalid = int(invalid.sum())
    runs = runs_of_invalid(invalid)
    longest = max((b - a for a, b in runs), default=0)
    if n_invalid == 0:
        return MissingResult(z, 0, 0, 0, False, "")

    def skipped(why):
        return MissingResult(z, n_invalid, 0, longest, True, f"{label} skipped: {why}")

    fraction = n_invalid / n
    if policy == "error":  # any invalid point, a section without one valid point too
        what = ("no valid point" if n_invalid == n
                else f"{n_invalid} invalid points (longest run {longest})")
        raise InvalidPointsError(
            f"{label} has {what}: use --missing interpolate or --missing drop, or choose "
            f"other sections", where=label, what=what)
    if n_invalid == n:
        return skipped("no valid point")
    if fraction > max_invalid_fraction:
        return skipped(f"{n_invalid} of {n} points ({fraction:.0%}) are invalid, more than "
                       f"{max_invalid_fraction:.0%}")
    if policy == "drop":
        return skipped(f"{n_invalid} invalid points (--missing drop)")
    if longest > max_gap:
        a, b = max(runs, key=lambda r: r[1] - r[0])
        return skipped(
            f"{longest} consecutive invalid points at x = {a * dx:.6g} to {(b - 1) * dx:.6g} mm "
            f"exceed --max-gap {max_gap}; raise it to interpolate across, or use other sections"
        )
    idx = np.arange(n)
    good = ~invalid
    z_filled = z.copy()
    z_filled[invalid] = np.interp(idx[invalid], idx[good], z[good])
    return MissingResult(
        z_filled, n_invalid, n_invalid, longest, False,
        f"{label}: filled {n_invalid} invalid points by linear interpolation "
        f"(longest run {longest})",
    )
