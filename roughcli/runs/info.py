"""What a height-map file holds: ``roughcontact info`` as a library function.

:func:`describe` reads the file through the reader registry (by row blocks where the
format streams, so a map larger than memory is described in a few passes), removes the
levelling and form exactly as ``solve`` does (:mod:`roughcli.surface.conditioning`) and
returns plain data: shape, physical size, spacing, units, invalid points, the areal height
parameters of ISO 25178-2 and the y range of the sections that can be solved.

Height parameters, with r the heights from a reference over the valid points:
Sq = sqrt(mean r^2), Sa = mean |r|, Ssk = mean r^3 / Sq^3, Sku = mean r^4 / Sq^4; the
highest peak is max r (ISO Sp) and the deepest valley min r (signed: ISO's Sv is its
magnitude). They are given for three surfaces (``surfaces``): ``raw`` (r = z minus its
mean), ``form_removed`` (r = z minus the levelling and form: the top-level ``sq_mm``,
``ssk``, ``sku`` and the peak and valley), and ``filtered`` (the roughness after the ISO
16610-21 profile filter along x of each row with ``lambda_c``/``lambda_s``, as the
sections are filtered; None without a cut-off).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from roughcli.io import ReadOptions, check_path, iter_row_blocks, read_heightmap, reader_for
from roughcli.runs.pipeline import check_pass
from roughcli.surface.conditioning import fit_map_form, remove_form
from roughcli.surface.filters import separate_profile
from roughcli.surface.form import fit_form_blocks

__all__ = ["describe"]


def _finite_or_none(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _jsonable(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return _finite_or_none(value)
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    return str(value)


class _Moments:
    """Running sums of |r|, r^2, r^3, r^4 over valid points."""

    def __init__(self):
        self.n, self.s1, self.s2, self.s3, self.s4 = 0, 0.0, 0.0, 0.0, 0.0

    def add(self, r):
        r = r[np.isfinite(r)]
        r2 = r * r
        self.n += r.size
        self.s1 += float(np.abs(r).sum())
        self.s2 += float(r2.sum())
        self.s3 += float((r2 * r).sum())
        self.s4 += float((r2 * r2).sum())

    def parameters(self) -> dict:
        n = self.n
        sq = math.sqrt(self.s2 / n) if n else math.nan
        return {"sq_mm": sq, "sa_mm": self.s1 / n if n else math.nan,
                "ssk": (self.s3 / n) / sq**3 if sq > 0 else math.nan,
                "sku": (self.s4 / n) / sq**4 if sq > 0 else math.nan, "n_points": n}


def describe(path, options: ReadOptions | None = None, level: str = "plane",
             max_invalid_fraction: float = 0.5, *, form: str = "plane", lambda_c=None,
             lambda_s=None, filter_ends: str = "renormalise") -> dict:
    """Describe the height map in ``path``.

    Parameters
    ----------
    path : str or Path
    options : ReadOptions, optional
        Pixel size, units, dataset where the file is silent.
    level : {"plane", "rows", "mean", "none"}
        ``--level`` (SPEC Sec. 5; :func:`roughcli.surface.conditioning.reference_kind`).
    max_invalid_fraction : float [1]
        A row with more invalid points than this counts as mostly invalid (it would be
        skipped as a section).

    Returns
    -------
    dict
        JSON-ready (NaN as None). Lengths in mm: ``shape`` [ny, nx], ``size_mm``
        [nx dx, ny dy], ``spacing_mm`` [dx, dy], ``n_points``, ``n_invalid``,
        ``invalid_fraction``, ``levelling``, ``sq_mm``, ``ssk``, ``sku``,
        ``highest_peak_mm`` and ``highest_peak_at_mm`` [x, y], ``deepest_valley_mm``
        and ``deepest_valley_at_mm`` (x from the sections' mid-point, as the result
        files' x; y from the first row), ``section_y_range_mm`` [min, max], ``n_sections``,
        ``rows_with_invalid``, ``rows_mostly_invalid``, ``file_units``, ``reader`` (which
        reader read it), ``read_from`` (where the grid, pixel size and height unit were
        read: header line, attribute or flag), ``channel`` and ``channels`` (multi-channel
        files), ``metadata``,
        ``form``, ``form_radius_mm`` and ``surfaces`` (``raw``, ``form_removed``,
        ``filtered``: each ``sq_mm``, ``sa_mm``, ``ssk``, ``sku``, ``n_points``).
    form : str
        ``--form`` (default plane).
    lambda_c, lambda_s : float or None [mm]
        Cut-offs of the filtered surface.
    filter_ends : {"renormalise", "discard"}
    """
    path = check_path(Path(path))
    options = options or ReadOptions()
    reader = reader_for(path, options)  # the options decide a header-less x, z text file
    if reader.partial:
        hm = read_heightmap(path, options, rows=[])

        def blocks():
            return iter_row_blocks(path, options)
    else:
        hm = read_heightmap(path, options)
        whole = [(hm.row_index, hm.heights, hm.valid_mask)]

        def blocks():
            return iter(whole)

    ny, nx, dx, dy = hm.ny, hm.nx, hm.dx, hm.dy
    check_pass(path.name, (ny, nx))
    single = ny == 1
    dyv = 0.0 if single else dy
    ref = fit_map_form(blocks(), (ny, nx), dx, dy, level, form, name=Path(path).name)
    mean = fit_form_blocks(blocks(), (ny, nx), dx, dy, "mean")
    raw, removed = _Moments(), _Moments()
    filtered = _Moments() if (lambda_c is not None or lambda_s is not None) else None

    n_valid = 0
    peak, peak_at = -math.inf, (None, None)
    x_mid = (nx - 1) / 2.0  # x from the section's mid-point, as in the result files
    valley, valley_at = math.inf, (None, None)
    rows_with_invalid = rows_mostly_invalid = 0
    for rows, z, valid in blocks():
        rows = np.asarray(rows)
        mask = np.asarray(valid, dtype=bool) & np.isfinite(z)
        bad = nx - mask.sum(axis=1)
        rows_with_invalid += int((bad > 0).sum())
        rows_mostly_invalid += int((bad > max_invalid_fraction * nx).sum())
        r = np.where(mask, remove_form(ref, rows, z, mask, level), np.nan)
        if not mask.any():
            continue
        raw.add(np.where(mask, mean.remove(z, rows), np.nan))
        removed.add(r)
        if filtered is not None:
            filtered.add(separate_profile(r, dx, lambda_c=lambda_c, lambda_s=lambda_s,
                                          valid=mask, ends=filter_ends).roughness)
        n_valid += int(mask.sum())
        i_max = int(np.nanargmax(r))
        i_min = int(np.nanargmin(r))
        if r.flat[i_max] > peak:
            peak = float(r.flat[i_max])
            peak_at = (float((i_max % nx - x_mid) * dx), float(rows[i_max // nx] * dyv))
        if r.flat[i_min] < valley:
            valley = float(r.flat[i_min])
            valley_at = (float((i_min % nx - x_mid) * dx), float(rows[i_min // nx] * dyv))
    params = removed.parameters()
    sq, ssk, sku = params["sq_mm"], params["ssk"], params["sku"]
    n_points = ny * nx
    meta = dict(hm.metadata)
    out = {
        "file": str(path),
        "format": meta.get("format", ""),
        "shape": [ny, nx],
        "size_mm": [nx * dx, None if single else ny * dy],
        "spacing_mm": [dx, None if single else dy],
        "file_units": {"heights": meta.get("height_unit"), "lengths": meta.get("length_unit")},
        "n_points": n_points,
        "n_invalid": n_points - n_valid,
        "invalid_fraction": (n_points - n_valid) / n_points,
        "levelling": level,
        "form": ref.kind,
        "form_radius_mm": ref.radius,
        "levelling_slope_x": ref.parameters.get("slope_x", 0.0),
        "levelling_slope_y": ref.parameters.get("slope_y", 0.0),
        "sq_mm": sq,
        "ssk": ssk,
        "sku": sku,
        "highest_peak_mm": peak if n_valid else None,
        "highest_peak_at_mm": list(peak_at),
        "deepest_valley_mm": valley if n_valid else None,
        "deepest_valley_at_mm": list(valley_at),
        "section_y_range_mm": [0.0, 0.0 if single else (ny - 1) * dy],
        "n_sections": ny,
        "rows_with_invalid": rows_with_invalid,
        "rows_mostly_invalid": rows_mostly_invalid,
        "reader": meta.get("reader"),
        "read_from": meta.get("provenance") or {},
        "channel": meta.get("channel"),
        "channels": meta.get("channels") or reader.channels(path),
        "metadata": meta,
        "surfaces": {"raw": raw.parameters(), "form_removed": params,
                     "filtered": None if filtered is None else filtered.parameters()},
        "filter": None if filtered is None else {"lambda_c_mm": lambda_c,
                                                 "lambda_s_mm": lambda_s, "ends": filter_ends},
    }
    return _jsonable(out)
