"""Form removal: least-squares plane, polynomial, cylinder or sphere of the whole map.

Measured maps carry form (tilt, a liner's bore, a ball) on top of waviness and roughness
(ISO 25178-2's F-operation). :func:`fit_form` fits the chosen form to every valid point of
the map by linear least squares and returns a :class:`Form` that evaluates it on any rows,
so the form can be removed from the sections only. :func:`fit_form_blocks` does the same
fit over blocks of rows or tiles (``roughcli.io.iter_blocks``), for maps that are read
block by block: the least-squares problem is reduced by a streaming QR factorisation of the
augmented matrix [A | z] (each chunk of points is stacked under the current triangular
factor and re-factorised), so memory is O(chunk + params^2) and the answer does not depend
on how the map is cut into blocks (to rounding). QR on a Vandermonde matrix in coordinates
scaled to [-1, 1] keeps ``poly:6`` well conditioned, where normal equations in mm would
square the condition number.

Models (x along rows, y across rows, both in mm from the first pixel; u, v the same
coordinates scaled to [-1, 1] over the map):

``none``        z_f = 0
``mean``        z_f = c (the mean height; ``--level mean``)
``plane``       z_f = c + a x + b y (the default reference; ``--level plane``)
``poly:N``      z_f = sum_{i+j<=N} c_ij u^i v^j, N = 1..6 (total degree N)
``cylinder-x``  z_f = c + a x + b y + k y^2, axis along x, curvature across rows
``cylinder-y``  z_f = c + a x + b y + k x^2, axis along y, curvature along the rows
``sphere``      z_f = c + a x + b y + k (x^2 + y^2)

Cylinder and sphere are the standard small-slope least-squares forms: the circle
z = z0 + sqrt(R^2 - (y - y0)^2) is replaced by its parabola (y - y0)^2 / (2 R) plus tilt, so
the fit is linear. The radius reported is R = 1 / (2 k), signed: R > 0 when the surface
curves up (centre of curvature on the +z side, e.g. the inside of a bore), R < 0 when it
curves down (a ball, a shaft). The parabola's bias on an exact circle of half-width w is
dR / R = (3/14) (w / R)^2 (least-squares projection of the quartic term y^4 / (8 R^3) on
{1, y^2} over a uniform [-w, w]): 0.2 % at w / R = 0.1, 0.009 % at w / R = 0.02.

A single profile (one row) has no y: the y terms are dropped; ``cylinder-x`` and
``sphere`` need curvature across rows and are refused there (use ``cylinder-y``).

:func:`level_rows` is line-by-line levelling for row-to-row offsets (scanning AFM and
confocal artefacts), like Gwyddion's "Align rows".

References
----------
ISO 25178-2:2021, Geometrical product specifications -- Surface texture: Areal -- Part 2,
Sec. 3.1.5 (F-operation). Gwyddion user guide, "Line correction / Align rows",
http://gwyddion.net/documentation/user-guide-en/line-correction.html
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ..errors import InputFormatError, ParameterError

__all__ = ["FORM_KINDS", "MAX_POLY_DEGREE", "Form", "RowLevelling", "parse_form", "fit_form",
           "fit_form_blocks", "level_rows", "sample_rows", "FORM_FULL_POINTS",
           "FORM_SAMPLE_POINTS", "MAX_EXTENT_MM", "FormSampleWarning", "stored_form",
           "NoValidPointsError"]


class NoValidPointsError(InputFormatError):
    """Every point of the map is invalid (NaN or masked): there is nothing to fit or solve."""


FORM_KINDS = ("none", "mean", "plane", "poly:N", "cylinder-x", "cylinder-y", "sphere")
MAX_POLY_DEGREE = 6
# Points per QR update: bounds the memory of one update at CHUNK_POINTS x (params + 1).
CHUNK_POINTS = 65536
#: Maps up to this many points are fitted on every valid point; larger ones on a sample of
#: whole rows (:func:`sample_rows`): the fit streams ~4 M points/s, so 2^26 points take
#: ~15 s and the 2048 x 1e6 map of issue 20 took 515 s.
FORM_FULL_POINTS = 2**26
#: Points of the row sample of a larger map (whole rows, evenly spaced, with the sections).
FORM_SAMPLE_POINTS = 2**24
#: Widest map accepted [mm] (1 km): beyond it the pixel size is a unit slip, and the
#: coordinates' squares (form fit, kernel) would overflow float64 long before 1e154 mm.
MAX_EXTENT_MM = 1e6
# A triangular factor whose diagonal falls below this fraction of its largest entry means
# the valid points do not determine the model (e.g. all valid points on one line).
RANK_TOL = 1e-10


class FormSampleWarning(UserWarning):
    """The form of a very large map was fitted on a sample of its rows, not every point."""


def parse_form(kind) -> tuple[str, int | None]:
    """Split a form name into (model, degree): ``"poly:3"`` -> ("poly", 3).

    Raises
    ------
    ParameterError
        If ``kind`` is not one of :data:`FORM_KINDS` or N is not an integer in 1..6.
    """
    kind = kind.value if isinstance(kind, Enum) else str(kind)
    text = kind.strip().lower()
    if text.startswith("poly:"):
        deg = text.split(":", 1)[1]
        if not deg.isdigit() or not 1 <= int(deg) <= MAX_POLY_DEGREE:
            raise ParameterError(
                f"`form` {kind!r}: the degree of poly:N must be an integer from 1 to "
                f"{MAX_POLY_DEGREE}, e.g. poly:2")
        return "poly", int(deg)
    if text in ("none", "mean", "plane", "cylinder-x", "cylinder-y", "sphere"):
        return text, None
    raise ParameterError(f"`form` must be one of {', '.join(FORM_KINDS)}, got {kind!r}")


def _terms(model: str, degree: int | None, has_x: bool, has_y: bool) -> list[tuple]:
    """Basis terms: ("m", i, j) is u^i v^j, ("r2",) is (x'^2 + y'^2) / h^2."""
    if model == "none":
        return []
    if model == "mean":
        terms = [("m", 0, 0)]
    elif model == "plane":
        terms = [("m", 0, 0), ("m", 1, 0), ("m", 0, 1)]
    elif model == "poly":
        terms = [("m", i, t - i) for t in range(degree + 1) for i in range(t, -1, -1)]
    elif model == "cylinder-x":
        if not has_y:
            raise ParameterError("`form` cylinder-x fits the curvature across rows (y), and a "
                                 "single profile has one row: use cylinder-y (curvature along x)")
        terms = [("m", 0, 0), ("m", 1, 0), ("m", 0, 1), ("m", 0, 2)]
    elif model == "cylinder-y":
        if not has_x:
            raise ParameterError("`form` cylinder-y fits the curvature along the rows (x), and "
                                 "the map has one column: use cylinder-x")
        terms = [("m", 0, 0), ("m", 1, 0), ("m", 0, 1), ("m", 2, 0)]
    else:  # sphere
        if not (has_x and has_y):
            raise ParameterError("`form` sphere needs a map with several rows and columns; "
                                 "for a single profile use cylinder-y (curvature along x)")
        terms = [("m", 0, 0), ("m", 1, 0), ("m", 0, 1), ("r2",)]
    # Without a y (x) extent the v (u) terms are constant or zero: drop them.
    return [t for t in terms if t[0] != "m" or ((has_x or t[1] == 0) and (has_y or t[2] == 0))]


def _term_name(t) -> str:
    if t[0] == "r2":
        return "(x'^2+y'^2)/h^2"
    parts = [f"{s}^{p}" if p > 1 else s for s, p in (("u", t[1]), ("v", t[2])) if p > 0]
    return " ".join(parts) or "1"


@dataclass(frozen=True)
class _Scaling:
    xc: float  # mm, centre of the map in x (from the first pixel)
    hx: float  # mm, half-width in x (1 if the map has one column)
    yc: float
    hy: float
    h: float  # mm, max(hx, hy): scale of the sphere term

    @classmethod
    def of(cls, shape, dx, dy):
        ny, nx = shape
        hx = (nx - 1) * dx / 2 if nx > 1 else 1.0
        hy = (ny - 1) * dy / 2 if ny > 1 else 1.0
        xc = (nx - 1) * dx / 2 if nx > 1 else 0.0
        yc = (ny - 1) * dy / 2 if ny > 1 else 0.0
        h = max(hx if nx > 1 else 0.0, hy if ny > 1 else 0.0) or 1.0
        return cls(xc, hx, yc, hy, h)


def _design(terms, scaling: _Scaling, x, y, out=None) -> np.ndarray:
    """Design matrix (n, p) of the terms at points (x, y) [mm], written into ``out`` (an
    (n, p) array, e.g. the leading columns of the QR update's augmented matrix) if given."""
    out = np.empty((x.size, len(terms))) if out is None else out
    u = (x - scaling.xc) / scaling.hx
    v = (y - scaling.yc) / scaling.hy
    for j, t in enumerate(terms):
        if t[0] == "r2":
            out[:, j] = ((x - scaling.xc) ** 2 + (y - scaling.yc) ** 2) / scaling.h ** 2
        else:
            out[:, j] = u ** t[1] * v ** t[2]
    return out


@dataclass(frozen=True)
class Form:
    """A fitted form z_f(x, y), evaluated row by row with :meth:`evaluate`.

    Attributes
    ----------
    kind : str
        ``none``, ``plane``, ``poly:N``, ``cylinder-x``, ``cylinder-y`` or ``sphere``.
    shape : tuple of int
        (ny, nx) of the map that was fitted.
    dx, dy : float [mm]
        Pixel sizes (dy is unused for a single profile).
    terms : tuple of str
        Basis terms in the scaled coordinates u = (x - x_centre) / x_half,
        v = (y - y_centre) / y_half (and (x'^2 + y'^2) / h^2 for the sphere, x' = x -
        x_centre, h = max(x_half, y_half)); see ``parameters`` for the scaling.
    coefficients : tuple of float [mm]
        Least-squares coefficient of each term.
    parameters : dict of str to float
        Physical parameters: always ``x_centre``, ``x_half``, ``y_centre``, ``y_half``
        [mm]; for plane, cylinders and sphere also ``offset`` [mm] (z_f at the first
        pixel), ``slope_x``, ``slope_y`` [1] (at the first pixel) and, for cylinders and
        sphere, ``curvature`` k [1/mm] (z_f = ... + k r^2) and the axis position
        ``axis_y`` (cylinder-x), ``axis_x`` (cylinder-y) or ``centre_x``, ``centre_y``
        (sphere) [mm from the first pixel].
    radius : float [mm]
        R = 1 / (2 k) for cylinders and sphere, signed (> 0: curves up); NaN otherwise,
        +-inf for a flat fit.
    sq : float [mm]
        RMS of the valid heights about the form (residual of the fit).
    count : int
        Number of valid points fitted.
    fitted_on : str
        What the fit saw: every valid point of the map, or the row sample of a large map
        (set by the caller that chose it, see :func:`sample_rows`).
    """

    kind: str
    shape: tuple[int, int]
    dx: float
    dy: float
    terms: tuple[str, ...]
    coefficients: tuple[float, ...]
    parameters: dict = field(hash=False)
    radius: float
    sq: float
    count: int
    _terms: tuple = field(repr=False, hash=False)
    _scaling: _Scaling = field(repr=False)
    fitted_on: str = "every valid point of the map"

    def evaluate(self, rows) -> np.ndarray:
        """z_f [mm] on the given row indices, shape (len(rows), nx).

        Memory is O(len(rows) nx): call it on the rows or blocks that are used.
        """
        rows = np.atleast_1d(np.asarray(rows, dtype=int))
        ny, nx = self.shape
        if rows.size and (rows.min() < 0 or rows.max() >= ny):
            raise ParameterError(f"`rows` must lie in 0..{ny - 1}, got {rows.min()}..{rows.max()}")
        x = np.arange(nx) * self.dx
        y = rows * self.dy if ny > 1 else np.zeros(rows.size)
        s = self._scaling
        u = (x - s.xc) / s.hx
        v = (y - s.yc) / s.hy
        out = np.zeros((rows.size, nx))
        for t, c in zip(self._terms, self.coefficients):
            if t[0] == "r2":
                out += c * (((x - s.xc) ** 2)[None, :] + ((y - s.yc) ** 2)[:, None]) / s.h ** 2
            else:
                out += c * np.outer(v ** t[2], u ** t[1])
        return out

    def remove(self, heights, rows) -> np.ndarray:
        """``heights`` [mm] (len(rows), nx) minus the form on those rows."""
        return np.asarray(heights, dtype=float) - self.evaluate(rows)


class _StreamingLstsq:
    """Least squares min ||A c - z|| by QR updates of the augmented matrix [A | z]."""

    def __init__(self, p: int):
        self.p = p
        self.r = np.zeros((0, p + 1))
        self.count = 0

    def add(self, a: np.ndarray, z: np.ndarray) -> None:
        if z.size == 0:
            return
        aug = self.augmented(z.size)
        aug[:, :self.p] = a
        self.update(aug, z)

    def augmented(self, n: int) -> np.ndarray:
        """The (n, p + 1) rows of the next update, to fill with [A | z] (:meth:`update`)."""
        self._aug = np.empty((self.r.shape[0] + n, self.p + 1))
        self._aug[:self.r.shape[0]] = self.r
        return self._aug[self.r.shape[0]:]

    def update(self, aug: np.ndarray, z: np.ndarray) -> None:
        """Fold in the rows from :meth:`augmented`, whose design columns are filled."""
        aug[:, self.p] = z
        self.r = np.linalg.qr(self._aug, mode="r")
        self._aug = None
        self.count += z.size

    def solve(self, what: str) -> tuple[np.ndarray, float]:
        p = self.p
        if self.count == 0:
            raise NoValidPointsError("the map has no valid points to fit the form to")
        r = self.r
        if p:
            if r.shape[0] < p:
                raise InputFormatError(
                    f"the map has {self.count} valid points, too few to fit `form` {what} "
                    f"({p} parameters): use a lower-order form")
            diag = np.abs(np.diag(r[:p, :p]))
            if diag.min() <= RANK_TOL * diag.max():
                raise InputFormatError(
                    f"the valid points do not determine `form` {what} (e.g. they lie on one "
                    f"line): use a lower-order form or plane")
            coef = np.linalg.solve(np.triu(r[:p, :p]), r[:p, p])  # triangular
        else:
            coef = np.zeros(0)
        rss = float(r[p, p] ** 2) if r.shape[0] > p else 0.0
        return coef, math.sqrt(rss / self.count)


def fit_form_blocks(blocks, shape, dx: float, dy: float, kind="plane") -> Form:
    """Fit the form to blocks of a map, without holding the map whole.

    Parameters
    ----------
    blocks : iterable of (rows, heights, valid) or (rows, first_column, heights, valid)
        Row indices (k,), heights (k, m) [mm] and validity mask (k, m) of whole rows
        (m = nx, as ``roughcli.io.iter_row_blocks`` yields them) or of a tile of m columns
        from ``first_column`` on (``roughcli.io.iter_blocks``); NaN heights count as
        invalid. The fit sums over points, so any cut of the map gives the same form (to
        rounding); memory is one block plus CHUNK_POINTS x (params + 1).
    shape : tuple of int
        (ny, nx) of the whole map (the coordinates are scaled by the map's extent).
    dx, dy : float [mm]
        Pixel sizes along x (within a row) and y (between rows); dy may be NaN for a
        single profile.
    kind : str
        One of :data:`FORM_KINDS` (see the module docstring).

    Returns
    -------
    Form

    Raises
    ------
    ParameterError
        Unknown ``kind``, or a curvature direction the map does not have.
    InputFormatError
        No valid points, or too few / degenerate ones for the model.
    """
    model, degree = parse_form(kind)
    ny, nx = (int(n) for n in shape)
    if not (np.isfinite(dx) and dx > 0) or (ny > 1 and not (np.isfinite(dy) and dy > 0)):
        raise ParameterError(f"`dx`, `dy` must be positive pixel sizes in mm, got {dx!r}, {dy!r}")
    for label, n, d in (("dx", nx, dx), ("dy", ny, dy if ny > 1 else 0.0)):
        if n * d > MAX_EXTENT_MM:
            raise ParameterError(
                f"pixel size {label} = {d:g} mm makes the map {n * d:.3g} mm long ({n} "
                f"points): no surface measurement spans more than {MAX_EXTENT_MM:g} mm; check "
                f"--pixel-size or the file's length unit")
    name = f"poly:{degree}" if model == "poly" else model
    terms = _terms(model, degree, nx > 1, ny > 1)
    dyv = dy if ny > 1 else 0.0
    scaling = _Scaling.of((ny, nx), dx, dyv)
    lsq = _StreamingLstsq(len(terms))
    x_row = np.arange(nx) * dx
    zz, max_abs = 0.0, 0.0  # sum of squares and largest |z|: the overflow check below
    for block in blocks:
        rows, col0, z, valid = block if len(block) == 4 else (block[0], 0, *block[1:])
        rows = np.atleast_1d(np.asarray(rows, dtype=int))
        z = np.asarray(z, dtype=float).reshape(rows.size, -1)
        col0, width = int(col0), z.shape[1]
        if col0 < 0 or col0 + width > nx:
            raise InputFormatError(f"a block has columns {col0}..{col0 + width - 1}, the map "
                                   f"0..{nx - 1}")
        mask = np.asarray(valid, dtype=bool).reshape(z.shape) & np.isfinite(z)
        cstep = max(1, min(width, CHUNK_POINTS))  # sub-blocks of at most CHUNK_POINTS
        step = max(1, CHUNK_POINTS // cstep)
        for s in range(0, rows.size, step):
            for c in range(0, width, cstep):
                m = mask[s:s + step, c:c + cstep]
                zb = z[s:s + step, c:c + cstep]
                if m.all():  # every point valid (the usual case): no index arrays
                    x = np.tile(x_row[col0 + c:col0 + c + m.shape[1]], m.shape[0])
                    y = np.repeat(rows[s:s + step] * dyv, m.shape[1])
                    zi = zb.ravel()
                else:
                    ii, jj = np.nonzero(m)
                    x = x_row[col0 + c + jj]
                    y = rows[s:s + step][ii] * dyv
                    zi = zb[m]
                if not zi.size:
                    continue
                with np.errstate(over="ignore", invalid="ignore"):  # checked below
                    zz += float(np.dot(zi, zi))
                max_abs = max(max_abs, float(np.abs(zi).max()))
                aug = lsq.augmented(zi.size)
                _design(terms, scaling, x, y, out=aug[:, :len(terms)])
                lsq.update(aug, zi)
    if not math.isfinite(zz):
        raise InputFormatError(
            f"heights up to {max_abs:.3g} mm: their squares overflow float64 (the form fit, Sq "
            f"and the contact problem need them); check the height unit (--height-unit) or "
            f"the file")
    coef, sq = lsq.solve(name)
    params = {"x_centre": scaling.xc, "x_half": scaling.hx, "y_centre": scaling.yc,
              "y_half": scaling.hy}
    radius = math.nan
    if model in ("mean", "plane", "cylinder-x", "cylinder-y", "sphere"):
        params.update(_physical(model, terms, coef, scaling))
        if "curvature" in params:
            k = params["curvature"]
            radius = 1.0 / (2.0 * k) if k != 0 else math.copysign(math.inf, k)
    return Form(kind=name, shape=(ny, nx), dx=float(dx), dy=float(dy),
                terms=tuple(_term_name(t) for t in terms),
                coefficients=tuple(float(c) for c in coef), parameters=params,
                radius=radius, sq=sq, count=lsq.count, _terms=tuple(terms), _scaling=scaling)


def _physical(model, terms, coef, s: _Scaling) -> dict:
    """Offset and slopes at the first pixel, curvature and axis, from scaled coefficients."""
    c = {t: float(v) for t, v in zip(terms, coef)}
    c1 = c.get(("m", 0, 0), 0.0)
    a = c.get(("m", 1, 0), 0.0) / s.hx  # slope about the centre, 1
    b = c.get(("m", 0, 1), 0.0) / s.hy
    kx = c.get(("m", 2, 0), 0.0) / s.hx ** 2
    ky = c.get(("m", 0, 2), 0.0) / s.hy ** 2
    if model == "sphere":
        kx = ky = c[("r2",)] / s.h ** 2
    # z_f = c1 + a x' + b y' + kx x'^2 + ky y'^2, x' = x - xc: expand about the first pixel
    out = {"offset": c1 - a * s.xc - b * s.yc + kx * s.xc ** 2 + ky * s.yc ** 2,
           "slope_x": a - 2 * kx * s.xc, "slope_y": b - 2 * ky * s.yc}
    if model == "cylinder-x":
        out["curvature"] = ky
        out["axis_y"] = s.yc - b / (2 * ky) if ky else math.nan
    elif model == "cylinder-y":
        out["curvature"] = kx
        out["axis_x"] = s.xc - a / (2 * kx) if kx else math.nan
    elif model == "sphere":
        out["curvature"] = kx
        out["centre_x"] = s.xc - a / (2 * kx) if kx else math.nan
        out["centre_y"] = s.yc - b / (2 * kx) if kx else math.nan
    return out


def sample_rows(shape, keep=(), full_points: int | None = None,
                sample_points: int | None = None):
    """Rows to fit the form on: None (every row) for a map of at most ``full_points``
    points, else about ``sample_points`` points of whole rows evenly spaced from the first
    to the last row, plus the rows in ``keep`` (the sections), sorted and unique. The
    defaults are the module's :data:`FORM_FULL_POINTS` and :data:`FORM_SAMPLE_POINTS`.

    A plane or low-order form is fixed by a few well-spread rows: the sample changes the
    fitted tilt by the roughness' own scatter, not by the form's. At least 2 rows (the y
    terms need two), at most all of them.
    """
    full_points = FORM_FULL_POINTS if full_points is None else full_points
    sample_points = FORM_SAMPLE_POINTS if sample_points is None else sample_points
    ny, nx = (int(n) for n in shape)
    if ny * nx <= full_points:
        return None
    k = min(ny, max(2, sample_points // max(nx, 1)))
    spread = np.unique(np.round(np.linspace(0, ny - 1, k)).astype(int))
    return np.union1d(spread, np.asarray(keep, dtype=int))


def fit_form(heights, valid, dx: float, dy: float, kind="plane") -> Form:
    """Fit the form to a whole map held in memory (see :func:`fit_form_blocks`).

    Parameters
    ----------
    heights : ndarray, shape (ny, nx) or (nx,) [mm]
    valid : ndarray of bool, same shape, or None (all finite points valid)
    dx, dy : float [mm]
    kind : str
        One of :data:`FORM_KINDS`.

    Returns
    -------
    Form
    """
    z = np.asarray(heights, dtype=float)
    if z.ndim == 1:
        z = z[None, :]
    if z.ndim != 2:
        raise ParameterError(f"`heights` must be a profile or a map, got shape {z.shape}")
    v = np.ones(z.shape, bool) if valid is None else np.asarray(valid, bool).reshape(z.shape)
    return fit_form_blocks([(np.arange(z.shape[0]), z, v)], z.shape, dx, dy, kind)


@dataclass(frozen=True)
class RowLevelling:
    """Result of :func:`level_rows`.

    Attributes
    ----------
    heights : ndarray, shape (ny, nx) [mm]
        The levelled heights (invalid points keep their value).
    offset : ndarray, shape (ny,) [mm]
        What was subtracted from each row at its first pixel (x = 0).
    slope : ndarray, shape (ny,) [1]
        Slope subtracted from each row (0 for ``mean`` and ``median``).
    method : str
    """

    heights: np.ndarray
    offset: np.ndarray
    slope: np.ndarray
    method: str


ROW_METHODS = ("mean", "median", "line")


def level_rows(heights, valid, dx: float, method: str = "mean") -> RowLevelling:
    """Line-by-line levelling: remove each row's own offset (and tilt) [Gwyddion "Align rows"].

    Scanning instruments (AFM, line-scanning confocal) shift each scan line by its own
    offset; levelling by one plane leaves these steps from row to row. ``mean`` (default)
    subtracts each row's mean height, the least-squares offset, which is exact for the
    additive offset artefact and removes nothing else along the row; ``median``
    subtracts the row's median (robust to tall features and spikes, Gwyddion's default);
    ``line`` subtracts each row's least-squares line z = offset + slope x, which also
    removes a per-row tilt (scan-line drift), and with it any real slope of that row.

    All three remove whatever varies from row to row only, including the y part of the
    form (a cylinder-x form is removed entirely): apply this before :func:`fit_form`. A row
    with no valid points is left as it is (offset 0); with ``line``, a row with one valid
    point gets slope 0 (the minimum-norm least-squares line). Each row is independent, so
    the function can be applied to the row blocks of a map read block by block.

    Parameters
    ----------
    heights : ndarray, shape (ny, nx) [mm]
    valid : ndarray of bool, shape (ny, nx), or None (all finite points valid)
    dx : float [mm]
        Pixel size along the rows (for the slope in mm/mm).
    method : {"mean", "median", "line"}

    Returns
    -------
    RowLevelling
    """
    method = method.value if isinstance(method, Enum) else str(method)
    if method not in ROW_METHODS:
        raise ParameterError(f"`method` of row levelling must be one of {', '.join(ROW_METHODS)}, "
                             f"got {method!r}")
    z = np.asarray(heights, dtype=float)
    if z.ndim == 1:
        z = z[None, :]
    mask = (np.ones(z.shape, bool) if valid is None else np.asarray(valid, bool)) & np.isfinite(z)
    ny, nx = z.shape
    x = np.arange(nx) * dx
    offset = np.zeros(ny)
    slope = np.zeros(ny)
    n = mask.sum(axis=1)
    has = n > 0
    zm = np.where(mask, z, 0.0)
    if method == "median":
        offset[has] = np.nanmedian(np.where(mask, z, np.nan)[has], axis=1)
    else:
        mean_z = np.where(has, zm.sum(axis=1) / np.maximum(n, 1), 0.0)
        offset = mean_z
        if method == "line":
            mean_x = np.where(has, (mask * x).sum(axis=1) / np.maximum(n, 1), 0.0)
            xc = np.where(mask, x[None, :] - mean_x[:, None], 0.0)
            sxx = (xc * xc).sum(axis=1)
            sxz = (xc * (zm - mean_z[:, None])).sum(axis=1)
            slope = np.where(sxx > 0, sxz / np.where(sxx > 0, sxx, 1.0), 0.0)
            offset = mean_z - slope * mean_x
    out = z - offset[:, None] - slope[:, None] * x[None, :]
    out = np.where(mask, out, z)
    return RowLevelling(heights=out, offset=offset, slope=slope, method=method)


def stored_form(kind: str, coefficients, shape, dx: float, dy: float) -> Form:
    """The form ``kind`` with the given coefficients [mm] on a map of ``shape``: nothing is
    fitted. A result file stores ``form`` and ``form_coefficients_mm``; with the map's
    shape and pixel sizes this evaluates the very surface the run removed (the basis and
    its scaling depend on the shape and pixel sizes only).

    Raises
    ------
    ParameterError
        Unknown ``kind``, or a number of coefficients that is not the kind's.
    """
    model, degree = parse_form(kind)
    ny, nx = (int(n) for n in shape)
    terms = _terms(model, degree, nx > 1, ny > 1)
    coefficients = tuple(float(c) for c in coefficients)
    if len(coefficients) != len(terms):
        raise ParameterError(f"form {kind!r} on a {ny} x {nx} map has {len(terms)} terms, "
                             f"got {len(coefficients)} coefficients")
    scaling = _Scaling.of((ny, nx), dx, dy if ny > 1 else 0.0)
    params = {"x_centre": scaling.xc, "x_half": scaling.hx, "y_centre": scaling.yc,
              "y_half": scaling.hy}
    return Form(kind=f"poly:{degree}" if model == "poly" else model, shape=(ny, nx),
                dx=float(dx), dy=float(dy), terms=tuple(_term_name(t) for t in terms),
                coefficients=coefficients, parameters=params, radius=math.nan, sq=math.nan,
                count=0, _terms=tuple(terms), _scaling=scaling)
