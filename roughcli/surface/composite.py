"""Two measured surfaces as one: the composite z = z1 + z2 on the first map's grid (SPEC 13).

Under the half-space approximation the contact of two rough elastic bodies equals the
contact of their composite surface (summed heights) against a rigid flat, with the
effective modulus E' of both bodies (SPEC Secs. 1 and 13). ``--counter FILE``
(``[body2] surface``) is the counter-face's measured map, a ring against a liner:

1. Both files are read whole by the same readers with the same read options (pixel size,
   units, channel, ...).
2. Each map's reference form (``--level`` / ``--form``, :mod:`roughcli.surface.conditioning`)
   is fitted to its own valid points and removed, so a ring's crown does not leak into the
   liner's bore form and vice versa.
3. The counter is put on the first map's grid. Its first pixel sits at ``--counter-shift
   X,Y`` [mm] (``[body2] shift``, default 0,0) in the first map's frame: a point (x, y) of
   the first map takes the counter's height at (x - X, y - Y). With the same spacing and a
   shift of a whole number of pixels the heights are copied exactly; otherwise they are
   interpolated bilinearly from the counter's four neighbouring pixels (a point with an
   invalid neighbour of non-zero weight is invalid). The counter must cover the whole first
   map after the shift, else the run is refused.
4. z = z1 + z2, valid where both are. The run's stages then apply to the composite as to
   any map: the form once more (a no-op to rounding on a common grid: the residuals of
   two least-squares fits to the same points have no component left in the model), the
   spike removal, the missing-data policy and the filters (linear, so filtering the sum is
   filtering each and summing).

Swapping the two files gives the same composite bit for bit on a common grid (IEEE
addition commutes), so the same forces. Both files and their SHA-256 are recorded in the
result's attributes (:func:`counter_attrs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughcli.errors import InputFormatError, ParameterError, RoughContactError, reraise_reworded

__all__ = ["CounterPlacement", "place_counter", "composite_heightmap", "counter_attrs",
           "surface_sq"]

#: A shift within this fraction of a pixel of a whole pixel count is taken as whole.
WHOLE_PIXEL_TOL = 1e-9


def surface_sq(heights, valid=None) -> float:
    """Sq [mm]: RMS about the mean of the valid heights (NaN without any)."""
    z = np.asarray(heights, dtype=float)
    ok = np.isfinite(z) if valid is None else (np.asarray(valid, dtype=bool) & np.isfinite(z))
    if not ok.any():
        return math.nan
    v = z[ok]
    return float(np.sqrt(np.mean((v - v.mean()) ** 2)))


@dataclass(frozen=True)
class CounterPlacement:
    """The counter's heights on the first grid and how they were put there."""

    heights: np.ndarray  # (ny, nx) [mm]
    valid: np.ndarray    # (ny, nx) bool
    rule: str            # "exact" or "bilinear"


def _axis(n1, d1, n2, d2, shift, name, what):
    """Fractional counter index of each first-map coordinate along one axis."""
    if n1 == 1 and n2 == 1:
        if shift != 0:
            raise ParameterError(f"--counter-shift {name} = {shift:g} mm: both surfaces are "
                                 f"single profiles, which have no {name} extent; give 0")
        return np.zeros(1)
    if n2 == 1:
        raise InputFormatError(f"the counter {what!r} is a single profile but the first map has "
                               f"{n1} rows: give a counter map that covers the first map")
    step1 = d1 if n1 > 1 else 0.0
    return (np.arange(n1) * step1 - shift) / d2


def _coverage_error(what, xs, ys, nx2, ny2, dx, dy, shape1, d1):
    lo_x, hi_x = -xs[0] * dx + 0.0, (nx2 - 1 - xs[0]) * dx  # + 0.0: no "-0"
    span_y = ""
    if ny2 > 1:
        span_y = f", y = {-ys[0] * dy + 0.0:.6g} to {(ny2 - 1 - ys[0]) * dy:.6g} mm"
    first = f"x = 0 to {(shape1[1] - 1) * d1[0]:.6g} mm"
    if shape1[0] > 1:
        first += f", y = 0 to {(shape1[0] - 1) * d1[1]:.6g} mm"
    return InputFormatError(
        f"the counter {what!r} covers x = {lo_x:.6g} to {hi_x:.6g} mm{span_y} of the first "
        f"map after --counter-shift, not the whole first map ({first}): change "
        f"--counter-shift (body2.shift) or crop the first map")


def place_counter(heights2, valid2, dx2: float, dy2: float, shape1, dx1: float, dy1: float,
                  shift=(0.0, 0.0), *, what: str = "counter") -> CounterPlacement:
    """The counter's heights at the first map's nodes (module doc, step 3).

    Parameters
    ----------
    heights2, valid2 : ndarray, shape (ny2, nx2)
        Counter heights [mm] and validity.
    dx2, dy2 : float [mm]
        Counter spacing (dy2 NaN for a profile).
    shape1 : (ny, nx)
        The first map's shape.
    dx1, dy1 : float [mm]
    shift : (X, Y) [mm]
        Position of the counter's first pixel in the first map's frame.

    Raises
    ------
    InputFormatError
        The counter does not cover the first map after the shift.
    """
    z2 = np.asarray(heights2, dtype=float)
    v2 = np.asarray(valid2, dtype=bool) & np.isfinite(z2)
    ny2, nx2 = z2.shape
    ny1, nx1 = (int(n) for n in shape1)
    sx, sy = (float(s) for s in shift)
    fx = _axis(nx1, dx1, nx2, dx2, sx, "X", what)
    fy = _axis(ny1, dy1, ny2, dy2, sy, "Y", what)
    tol = 1e-9
    if (fx.min() < -tol or fx.max() > nx2 - 1 + tol or fy.min() < -tol
            or fy.max() > ny2 - 1 + tol):
        raise _coverage_error(what, fx, fy, nx2, ny2, dx2, dy2, (ny1, nx1), (dx1, dy1))
    whole_x = np.allclose(fx, np.round(fx), rtol=0, atol=WHOLE_PIXEL_TOL)
    whole_y = np.allclose(fy, np.round(fy), rtol=0, atol=WHOLE_PIXEL_TOL)
    if whole_x and whole_y:
        ix, iy = np.round(fx).astype(int), np.round(fy).astype(int)
        return CounterPlacement(z2[np.ix_(iy, ix)], v2[np.ix_(iy, ix)], "exact")
    fx, fy = np.clip(fx, 0, nx2 - 1), np.clip(fy, 0, ny2 - 1)
    ix0 = np.minimum(np.floor(fx).astype(int), max(nx2 - 2, 0))
    iy0 = np.minimum(np.floor(fy).astype(int), max(ny2 - 2, 0))
    tx, ty = fx - ix0, fy - iy0
    ix1, iy1 = np.minimum(ix0 + 1, nx2 - 1), np.minimum(iy0 + 1, ny2 - 1)
    zf = np.where(v2, z2, 0.0)
    out = np.zeros((ny1, nx1))
    ok = np.ones((ny1, nx1), dtype=bool)
    for jy, wy in ((iy0, 1.0 - ty), (iy1, ty)):
        for jx, wx in ((ix0, 1.0 - tx), (ix1, tx)):
            w = np.outer(wy, wx)
            out += w * zf[np.ix_(jy, jx)]
            ok &= v2[np.ix_(jy, jx)] | (w == 0)
    return CounterPlacement(out, ok, "bilinear")


def _form_removed(hm, level: str, form: str):
    from roughcli.surface.conditioning import fit_map_form, remove_form

    rows = hm.row_index
    valid = hm.valid_mask
    fitted = fit_map_form([(rows, hm.heights, valid)], hm.full_shape, hm.dx, hm.dy, level, form)
    return fitted, remove_form(fitted, rows, hm.heights, valid, level), valid


def composite_heightmap(path, counter, options, *, level: str, form: str,
                        shift=None):
    """The composite map z = z1 + z2 of ``path`` and ``counter`` (module doc).

    Parameters
    ----------
    path : path-like or HeightMap
        The first (rough) map (a file, or a map in memory).
    counter : path-like
        The counter-face's map.
    options : roughcli.io.ReadOptions
        Read options of the run, used for both files.
    level, form : str
        ``--level`` and ``--form`` of the run, applied to each map on its own grid.
    shift : (X, Y) [mm] or None
        ``--counter-shift`` (None: 0, 0).

    Returns
    -------
    HeightMap
        On the first map's grid, ``source`` the first file; its ``metadata`` holds the
        first map's metadata and the ``counter_*`` keys of :func:`counter_attrs`.
    """
    from roughcli.io import read_heightmap
    from roughcli.io.hashing import file_sha256
    from roughcli.surface.heightmap import HeightMap

    counter = Path(counter)
    shift = (0.0, 0.0) if shift is None else tuple(float(s) for s in shift)
    if len(shift) != 2 or not all(math.isfinite(s) for s in shift):
        raise ParameterError(f"--counter-shift {shift!r}: give two lengths X,Y in mm")
    if isinstance(path, HeightMap):  # the library API's map in memory
        hm1, path = path, path.source
    else:
        path = Path(path)
        hm1 = read_heightmap(path, options)
    try:
        hm2 = read_heightmap(counter, options)
    except RoughContactError as exc:  # say which file: the counter-body's, not the input
        text = str(exc)
        if text.startswith("input file "):
            text = "counter-body file (--counter, body2.surface) " + text[len("input file "):]
        reraise_reworded(exc, text)
    form1, z1, v1 = _form_removed(hm1, level, form)
    form2, z2, v2 = _form_removed(hm2, level, form)
    placed = place_counter(z2, v2, hm2.dx, hm2.dy, hm1.full_shape, hm1.dx, hm1.dy, shift,
                           what=counter.name)
    z = z1 + placed.heights
    valid = v1 & placed.valid
    z = np.where(valid, z, np.nan)
    same = (placed.rule == "exact")
    meta = dict(hm1.metadata)
    meta.update({
        "counter_file": str(counter),
        "counter_sha256": file_sha256(counter),
        "counter_format": hm2.metadata.get("format", ""),
        "counter_shape": f"{hm2.ny} x {hm2.nx}",
        "counter_pixel_size_x_mm": hm2.dx,
        "counter_pixel_size_y_mm": hm2.dy if np.isfinite(hm2.dy) else "n/a (single profile)",
        "counter_shift_mm": f"{shift[0]:.9g}, {shift[1]:.9g}",
        "counter_resampling": ("exact: same spacing, whole-pixel shift (heights copied)"
                               if same else "bilinear interpolation of the counter onto the "
                               "first map's nodes"),
        "counter_form_coefficients_mm": ", ".join(f"{c:.17g}" for c in form2.coefficients)
        or "none",
        "counter_form_radius_mm": form2.radius if math.isfinite(form2.radius) else "n/a",
        "first_form_coefficients_mm": ", ".join(f"{c:.17g}" for c in form1.coefficients)
        or "none",
        "first_form_radius_mm": form1.radius if math.isfinite(form1.radius) else "n/a",
        "sq1_mm": surface_sq(z1, v1),
        "sq2_mm": surface_sq(placed.heights, placed.valid),
        "composite_sq_mm": surface_sq(z, valid),
    })
    return HeightMap(z, dx=hm1.dx, dy=hm1.dy, valid=valid, metadata=meta, source=path)


def counter_attrs(metadata: dict) -> dict:
    """Global attributes of a composite run (none without ``--counter``)."""
    if "counter_file" not in metadata:
        return {}
    out = {"surface": "composite z = z1 + z2 of the input and the counter-face map against a "
                      "rigid flat (SPEC Sec. 13); each map's form (--level/--form) removed on "
                      "its own grid, the counter put on the input's grid, then the run's "
                      "stages on the composite (roughcli.surface.composite)"}
    out.update({k: metadata[k] for k in metadata if k.startswith("counter_")
                or k in ("first_form_coefficients_mm", "first_form_radius_mm", "sq1_mm",
                         "sq2_mm", "composite_sq_mm")})
    return out
