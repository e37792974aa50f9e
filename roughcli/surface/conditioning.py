"""From the measured heights to the surface that is solved: levelling, form, spikes, filter.

The stages, in the order :func:`condition_sections` applies them (issue 12):

1. ``--level rows``: each row's mean height removed (scan-line offsets;
   :func:`roughcli.surface.form.level_rows`), before the form is fitted.
2. The form (:func:`roughcli.surface.form.fit_form_blocks`) fitted to every valid point of
   the whole map, block by block (memory bounded by one block), and removed from the
   chosen rows only (:meth:`Form.evaluate` on those rows: the one evaluation of the
   reference surface in the package).
3. ``--despike SIGMA``: spikes of each section (against that section's own robust scale,
   so a section's numbers do not depend on which other sections are solved) become
   invalid points, counted per section.
4. The missing-data policy (:func:`roughcli.surface.missing.fill_missing`) on the invalid
   and despiked points.
5. ``--lambda-s`` / ``--lambda-c``: the ISO 16610-21 Gaussian profile filter along x of
   each section (:func:`roughcli.surface.filters.separate_profile`); with
   ``--filter-ends discard`` every section is cut to the x range where the full kernel
   fits (the same range for all sections).

The rule between ``--level`` and ``--form``: the reference removed from the map is the
form (default ``plane``). ``--level plane`` (default) adds nothing to it; ``--level rows``
removes each row's mean before the form fit; ``--level mean`` and ``--level none`` replace
the form by the mean height or by nothing (giving ``--form`` as well is refused by the
configuration). :func:`reference_kind` states the rule in code.

:func:`filter_map` is the areal counterpart of stage 5 (ISO 16610-61) for the areal mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from roughcli.errors import ParameterError
from roughcli.surface.filters import despike, gaussian_weights, separate_areal, separate_profile
from roughcli.surface.form import Form, NoValidPointsError, fit_form_blocks, level_rows
from roughcli.surface.missing import MissingResult, check_missing_options, fill_missing

__all__ = ["Conditioned", "reference_kind", "fit_map_form", "remove_form",
           "condition_sections", "filter_map"]


def reference_kind(level: str, form: str) -> str:
    """The form model removed from the map for ``--level`` and ``--form`` (module doc)."""
    if level == "none":
        return "none"
    if level == "mean":
        return "mean"
    if level in ("plane", "rows"):
        return form
    raise ParameterError(f"--level {level!r}: use plane, mean, none or rows")


def _rows_levelled(rows, z, valid, dx, level):
    if level != "rows":
        return z
    return level_rows(z, valid, dx, "mean").heights


def fit_map_form(blocks, shape, dx: float, dy: float, level: str, form: str, *,
                 name: str | None = None) -> Form:
    """Fit the reference form to blocks of the map.

    ``blocks`` yields ``(rows, heights [mm], valid)`` of whole rows
    (``roughcli.io.iter_row_blocks``) or ``(rows, first_column, heights, valid)`` tiles
    (``roughcli.io.iter_blocks``). With ``level == "rows"`` each row's mean is removed
    first (stage 1), which needs whole rows: a narrower tile is refused.
    """
    kind = reference_kind(level, form)
    nx = int(shape[1])

    def levelled():
        for block in blocks:
            rows, col0, z, valid = block if len(block) == 4 else (block[0], 0, *block[1:])
            if level == "rows" and (col0 != 0 or np.shape(z)[-1] != nx):
                raise ParameterError("--level rows needs whole rows: pass row blocks "
                                     "(roughcli.io.iter_row_blocks), not tiles")
            yield rows, col0, _rows_levelled(rows, z, valid, dx, level), valid

    try:
        return fit_form_blocks(levelled(), shape, dx, dy, kind)
    except NoValidPointsError:
        if name is None:
            raise
        raise NoValidPointsError(
            f"{name!r} has no valid height: every point is NaN or marked invalid; check that "
            f"the right data was read (`roughcontact info` lists the file's datasets or "
            f"channels: --dataset, --channel) and the instrument's export of invalid "
            f"points") from None


def remove_form(form: Form, rows, heights, valid, level: str) -> np.ndarray:
    """Heights [mm] of ``rows`` (shape (len(rows), nx)) minus rows levelling and the form."""
    z = _rows_levelled(rows, np.asarray(heights, dtype=float), valid, form.dx, level)
    return form.remove(z, rows)


@dataclass(frozen=True)
class Conditioned:
    """The surface to solve on each chosen row.

    Attributes
    ----------
    missing : dict of int to MissingResult
        Per row; ``heights`` [mm] is the surface that is solved (form removed, spikes and
        invalid points filled, filtered, cut to ``x_range``).
    spikes : dict of int to int
        Points removed by ``--despike`` on each row.
    x_range : tuple of int
        (start, stop) pixels of the map's rows that are solved (the whole row unless
        ``--filter-ends discard``).
    full_kernel_range : tuple of int or None
        (start, stop) where the filter's full kernel fits (no end correction); None
        without a filter.
    sq : float [mm]
        RMS of the solved heights over the solved (not skipped) sections.
    """

    missing: dict
    spikes: dict
    x_range: tuple[int, int]
    full_kernel_range: tuple[int, int] | None
    sq: float


def condition_sections(form: Form, rows, heights, valid, *, dx: float, dy: float,
                       level: str, missing: str, max_gap: int, despike_sigma=None,
                       lambda_c=None, lambda_s=None, ends="renormalise") -> Conditioned:
    """Stages 1-5 of the module doc on the chosen rows.

    Parameters
    ----------
    form : Form
        From :func:`fit_map_form`.
    rows : ndarray of int, shape (k,)
        Row indices in the map of ``heights``.
    heights : ndarray, shape (k, nx) [mm]
    valid : ndarray of bool, shape (k, nx)
    dx, dy : float [mm]
    level, missing : str
        ``--level`` and ``--missing``.
    max_gap : int
    despike_sigma, lambda_c, lambda_s : float or None
        ``--despike`` [1], ``--lambda-c``, ``--lambda-s`` [mm].
    ends : {"renormalise", "discard"}

    Returns
    -------
    Conditioned
    """
    rows = np.asarray(rows, dtype=int)
    valid = np.asarray(valid, dtype=bool) & np.isfinite(heights)
    z = remove_form(form, rows, heights, valid, level)
    nx = z.shape[1]
    filtering = lambda_c is not None or lambda_s is not None
    out, spikes = {}, {}
    x_range, full = (0, nx), None
    check_missing_options(missing, max_gap)
    # a row with every point valid, no despiking and no filter is solved as it is
    # (fill_missing's answer for it, without its per-row cost on a map of rows)
    as_is = (valid.all(axis=1) if despike_sigma is None and not filtering
             else np.zeros(rows.size, dtype=bool))
    for i, k in enumerate(rows):
        if as_is[i]:
            row = z[i].copy()  # its own array, as fill_missing's: the map is not kept
            out[int(k)] = (MissingResult(row, 0, 0, 0, False, ""), row)
            spikes[int(k)] = 0
            continue
        ok = valid[i]
        n_spikes = 0
        if despike_sigma is not None and ok.sum() > 0:
            d = despike(z[i], ok, float(despike_sigma))
            ok, n_spikes = d.valid, d.count
        y = k * dy if np.isfinite(dy) else 0.0
        fill = fill_missing(z[i], ok, missing, max_gap=max_gap, dx=dx,
                            label=f"section y = {y:g} mm (row {k})")
        h = fill.heights
        if filtering and not fill.skip:
            sep = separate_profile(h, dx, lambda_c=lambda_c, lambda_s=lambda_s,
                                   valid=np.isfinite(h), ends=ends)
            x_range = sep.x_range
            h = sep.roughness
            m = sum(gaussian_weights(dx, c).size // 2 for c in (lambda_c, lambda_s) if c)
            full = (min(m, nx), max(nx - m, 0))
        out[int(k)] = (fill, h)
        spikes[int(k)] = n_spikes
    a, b = x_range
    solved = {}
    s2, count = 0.0, 0
    whole = (a, b) == (0, nx)
    for k, (fill, h) in out.items():
        h = np.asarray(h) if whole else np.asarray(h)[a:b]
        solved[k] = fill if h is fill.heights else replace(fill, heights=h)
        if not fill.skip:
            finite = np.isfinite(h)
            s2 += float(np.dot(h, h)) if finite.all() else float(np.sum(h[finite] ** 2))
            count += int(finite.sum())
    sq = math.sqrt(s2 / count) if count else math.nan
    return Conditioned(solved, spikes, (int(a), int(b)), full, sq)


def filter_map(heights, valid, dx: float, dy: float, *, lambda_c=None, lambda_s=None,
               ends="renormalise"):
    """Roughness of a form-removed map by the areal Gaussian (ISO 16610-61), for the areal mode.

    The areal run calls this on the form-removed map (:func:`remove_form`) where the
    sections use the profile filter; see :func:`roughcli.surface.filters.separate_areal`.

    Returns
    -------
    roughcli.surface.filters.Separation
    """
    return separate_areal(heights, dx, dy, lambda_c=lambda_c, lambda_s=lambda_s, valid=valid,
                          ends=ends)
