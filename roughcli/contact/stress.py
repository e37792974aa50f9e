r"""Subsurface stress under a solved section (plane strain, SPEC Sec. 11).

Why: the contact pressure of a rough section peaks at the asperity tips, but fatigue and
yield start below the surface, where the von Mises stress and the largest principal shear
stress are largest. This module gives the exact elastic stress field on a (depth, x) grid
for the piecewise-constant pressure the solver returns (and, optionally, a Coulomb
sliding traction q = mu p), by superposing the closed-form solutions of uniform tractions
on strips of a half-plane.

Conventions
-----------
The body is the half-plane z >= 0, z is the depth into it [mm], x runs along the section
[mm]. Stresses are in MPa, compressive negative. The solver's pressure p_j acts on the cell
|x - x_j| <= h/2 (SPEC Sec. 3). With ``friction`` mu, the surface traction on the body is
q_j = mu p_j in the +x direction (the counter-body slides in +x relative to the body; give
a negative mu for the other direction); on the surface, tau_xz = -q and sigma_z = -p.

Strip solutions (Johnson 1985, Sec. 2.7)
----------------------------------------
For a point (x, z) and a strip of half-width a centred on x_j, let

    tan theta_1 = (x - x_j - a) / z,   tan theta_2 = (x - x_j + a) / z,
    r_1^2 = (x - x_j - a)^2 + z^2,     r_2^2 = (x - x_j + a)^2 + z^2,

with theta in [-pi/2, pi/2] (theta_2 > theta_1; theta_2 - theta_1 is the angle the
strip subtends at the point). A uniform normal pressure p on the strip gives

    sigma_x = -(p / 2 pi) [2 (theta_2 - theta_1) - (sin 2 theta_2 - sin 2 theta_1)]
    sigma_z = -(p / 2 pi) [2 (theta_2 - theta_1) + (sin 2 theta_2 - sin 2 theta_1)]
    tau_xz  =  (p / 2 pi) (cos 2 theta_2 - cos 2 theta_1)

and a uniform tangential traction q (in +x) on the strip gives

    sigma_x = -(q / 2 pi) [4 ln(r_2 / r_1) + (cos 2 theta_2 - cos 2 theta_1)]
    sigma_z =  (q / 2 pi) (cos 2 theta_2 - cos 2 theta_1)
    tau_xz  = -(q / 2 pi) [2 (theta_2 - theta_1) - (sin 2 theta_2 - sin 2 theta_1)]

These are Johnson's Sec. 2.7 results written in this module's angle labels (compare the
labels with the book's figure before comparing signs). They are the integrals over the
strip of the Flamant line-load solutions (Johnson Sec. 2.2), sigma_x = -(2P/pi) x^2 z / r^4,
sigma_z = -(2P/pi) z^3 / r^4, tau_xz = -(2P/pi) x z^2 / r^4 for a normal load P and
sigma_x = -(2Q/pi) x^3 / r^4, sigma_z = -(2Q/pi) x z^2 / r^4, tau_xz = -(2Q/pi) x^2 z / r^4
for a tangential load Q, which is how the tests check them.
Plane strain adds sigma_y = nu (sigma_x + sigma_z).

Superposition by FFT
--------------------
At a depth z the influence of strip j on node i depends on x_i - x_j = (i - j) h only, so
each stress component on the nodes is a Toeplitz matrix-vector product, a linear
convolution: computed exactly (to rounding) by a zero-padded real FFT of length
>= 2N - 1, for all depths of a chunk at once. Work O(NZ N log N), memory O(NZ N): no
(NZ x N x N) or (N x N) array is ever formed. A chunk of depths holds at most
``_CHUNK_ELEMENTS`` kernel values, so the temporaries stay small next to the six (NZ, N)
outputs: N = 131072, NZ = 100 peaks at 624 MB for 600 MB of outputs
(``benchmarks/bench_stress.py``).

The surface and very shallow depths
-----------------------------------
The stresses are evaluated at the nodes x_i, which are never on a strip edge (edges lie at
x_i +- h/2), so every formula is finite also at z = 0: there the fields are the surface
values of the piecewise-constant traction (sigma_z = -p_i, tau_xz = -q_i exactly). Between
the surface and a depth of a few h the field still shows the cell structure of the
discretisation (a cell edge is a jump of the traction): resolved depths start at about h.
Neither grid below holds z = 0; give 0 in ``depths`` to include the surface.

The depth grid
--------------
A Hertzian patch of half-width a has its largest von Mises stress at 0.70 a (SPEC Sec. 11),
so the depths that matter scale with each patch. On a rough section the patches are a few
cells to a few hundred cells wide: a uniform grid of 100 depths down to 3 x the widest
half-width has its first depth at 0.03 x that half-width, below the maxima of patches
more than 20 times narrower (``tests/test_stress.py``: 1, 4 and 30 um half-widths; the
1 um patch's maximum at 0.70 um lay above the first depth, 0.9 um). The default grid
(:func:`graded_depth_grid`) is geometric: NZ depths from ``FIRST_DEPTH_FRACTION`` (1/20) of
the narrowest half-width to ``DEPTH_HALF_WIDTHS`` (3) x the widest, so every patch gets the
same relative resolution, a step of (ratio - 1) x depth. With ``--stress-depth`` the grid
is :func:`depth_grid`, uniform down to the given depth, as before.

References
----------
Johnson, K. L. (1985). Contact Mechanics, Cambridge University Press, Secs. 2.2, 2.7, 7.2.
doi:10.1017/CBO9781139171731
McEwen, E. (1949). Stresses in elastic cylinders in contact along a generatrix (including
the effect of tangential friction). Phil. Mag. 40, 454-459.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft

from ..errors import ParameterError

__all__ = [
    "DEFAULT_STRESS_POINTS",
    "SubsurfaceStress",
    "StressMaxima",
    "strip_normal_stress",
    "strip_tangential_stress",
    "subsurface_stress",
    "stress_maxima",
    "contact_runs",
    "default_stress_depth",
    "depth_grid",
    "graded_depth_grid",
    "FIRST_DEPTH_FRACTION",
    "DEPTH_HALF_WIDTHS",
]

DEFAULT_STRESS_POINTS = 100  # depth points of the default grid (NZ)
#: First depth of the graded default grid, as a fraction of the narrowest contact half-width.
FIRST_DEPTH_FRACTION = 0.05
#: Deepest point of the default grid, in widest contact half-widths.
DEPTH_HALF_WIDTHS = 3.0

_CHUNK_ELEMENTS = 1 << 16  # kernel values per chunk of depths (0.5 MB per float array: cache-sized)
_SPACING_RTOL = 1e-6  # relative tolerance of a uniform grid


# --- closed forms -------------------------------------------------------------------------

def _edge_terms(edge_offset, z):
    """2 theta, sin 2 theta, cos 2 theta, ln r^2 for a strip edge at x - edge = edge_offset."""
    e = np.asarray(edge_offset, dtype=float)
    z = np.asarray(z, dtype=float)
    r2 = e * e + z * z
    two_theta = 2.0 * np.arctan2(e, z)
    sin2 = 2.0 * e * z / r2
    cos2 = (z * z - e * e) / r2
    return two_theta, sin2, cos2, np.log(r2)


def strip_normal_stress(offset, depth, half_width):
    """Stresses per unit pressure of a uniform normal pressure on a strip (Johnson Sec. 2.7).

    Parameters
    ----------
    offset : array_like [mm]
        x - x_j, the position relative to the strip's centre (broadcast with ``depth``).
    depth : array_like [mm]
        z >= 0. At z = 0 the point must not lie on a strip edge (|offset| != half_width).
    half_width : float [mm]
        a > 0.

    Returns
    -------
    sigma_x, sigma_z, tau_xz : ndarray [1]
        Multiply by the pressure [MPa]; compressive negative (formulas in the module doc).
    """
    x = np.asarray(offset, dtype=float)
    a2, s2, c2, _ = _edge_terms(x + half_width, depth)
    a1, s1, c1, _ = _edge_terms(x - half_width, depth)
    k = 1.0 / (2.0 * math.pi)
    sigma_x = -k * ((a2 - a1) - (s2 - s1))
    sigma_z = -k * ((a2 - a1) + (s2 - s1))
    tau_xz = k * (c2 - c1)
    return sigma_x, sigma_z, tau_xz


def strip_tangential_stress(offset, depth, half_width):
    """Stresses per unit traction of a uniform tangential traction (in +x) on a strip.

    Johnson (1985) Sec. 2.7; parameters as :func:`strip_normal_stress`.

    Returns
    -------
    sigma_x, sigma_z, tau_xz : ndarray [1]
        Multiply by the traction q [MPa].
    """
    x = np.asarray(offset, dtype=float)
    a2, s2, c2, l2 = _edge_terms(x + half_width, depth)
    a1, s1, c1, l1 = _edge_terms(x - half_width, depth)
    k = 1.0 / (2.0 * math.pi)
    sigma_x = -k * (2.0 * (l2 - l1) + (c2 - c1))  # 4 ln(r2/r1) = 2 (ln r2^2 - ln r1^2)
    sigma_z = k * (c2 - c1)
    tau_xz = -k * ((a2 - a1) - (s2 - s1))
    return sigma_x, sigma_z, tau_xz


# --- results ------------------------------------------------------------------------------

@dataclass(frozen=True)
class StressMaxima:
    """Per-section scalars of a :class:`SubsurfaceStress` (names as the result file's).

    Attributes
    ----------
    max_von_mises : float [MPa]
    max_von_mises_depth : float [mm]
    max_von_mises_x : float [mm]
    max_shear : float [MPa]
        Largest principal shear stress.
    max_shear_depth : float [mm]
    """

    max_von_mises: float
    max_von_mises_depth: float
    max_von_mises_x: float
    max_shear: float
    max_shear_depth: float


@dataclass(frozen=True)
class SubsurfaceStress:
    """Plane-strain stress field on a (depth, x) grid under a section.

    Attributes
    ----------
    depth : ndarray, shape (nz,) [mm]
    x : ndarray, shape (n,) [mm]
    sigma_x, sigma_z, tau_xz, sigma_y : ndarray, shape (nz, n) [MPa]
        Compressive negative; sigma_y = nu (sigma_x + sigma_z).
    von_mises : ndarray, shape (nz, n) [MPa]
        sqrt(((sx - sy)^2 + (sy - sz)^2 + (sz - sx)^2) / 2 + 3 txz^2).
    max_shear : ndarray, shape (nz, n) [MPa]
        Largest in-plane principal shear stress sqrt(((sx - sz) / 2)^2 + txz^2), as SPEC
        Sec. 11 and issue 14 define it. The out-of-plane ones, (sigma_y - sigma_1,2) / 2,
        are not included; they can be larger just under a loaded surface, where
        sigma_x ~ sigma_z ~ -p and sigma_y = -2 nu p.
    poisson : float [1]
    friction : float [1]
    """

    depth: np.ndarray
    x: np.ndarray
    sigma_x: np.ndarray
    sigma_z: np.ndarray
    tau_xz: np.ndarray
    sigma_y: np.ndarray
    von_mises: np.ndarray
    max_shear: np.ndarray
    poisson: float
    friction: float

    def maxima(self) -> StressMaxima:
        """:func:`stress_maxima` of this field."""
        return stress_maxima(self)


def stress_maxima(stress: SubsurfaceStress) -> StressMaxima:
    """Largest von Mises and principal shear stresses on the grid, and where they are.

    Parameters
    ----------
    stress : SubsurfaceStress

    Returns
    -------
    StressMaxima
        Grid maxima (no interpolation between grid points). Without load (all stresses 0)
        the maxima are 0 and their positions NaN.
    """
    vm = stress.von_mises
    tau = stress.max_shear
    i, j = np.unravel_index(int(np.argmax(vm)), vm.shape)
    k, m = np.unravel_index(int(np.argmax(tau)), tau.shape)
    vm_max = float(vm[i, j])
    tau_max = float(tau[k, m])
    loaded = vm_max > 0
    return StressMaxima(
        max_von_mises=vm_max,
        max_von_mises_depth=float(stress.depth[i]) if loaded else math.nan,
        max_von_mises_x=float(stress.x[j]) if loaded else math.nan,
        max_shear=tau_max,
        max_shear_depth=float(stress.depth[k]) if tau_max > 0 else math.nan,
    )


# --- validation ---------------------------------------------------------------------------

def _check_grid(x) -> tuple[np.ndarray, float]:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ParameterError(f"`x` must be a 1-D grid of at least 2 nodes [mm], got shape "
                             f"{x.shape}")
    if not np.isfinite(x).all():
        raise ParameterError("`x` holds NaN or infinite positions: give the section's grid")
    steps = np.diff(x)
    h = float(steps.mean())
    if not h > 0 or np.abs(steps - h).max() > _SPACING_RTOL * h:
        raise ParameterError(f"`x` must be increasing with a uniform spacing, got steps from "
                             f"{steps.min():.6g} to {steps.max():.6g} mm")
    return x, h


def _check_pressure(pressure, n: int) -> np.ndarray:
    p = np.asarray(pressure, dtype=float)
    if p.shape != (n,):
        raise ParameterError(f"`pressure` must have the shape of `x`, ({n},), got {p.shape}")
    if not np.isfinite(p).all():
        raise ParameterError("`pressure` holds NaN or infinite values (a failed section?): "
                             "compute stresses of solved sections only")
    return p


# --- the field ----------------------------------------------------------------------------

def subsurface_stress(x, pressure, depths, *, poisson: float,
                      friction: float = 0.0) -> SubsurfaceStress:
    """Exact plane-strain stresses under a piecewise-constant surface pressure.

    Superposition of the strip solutions (module doc) applied by zero-padded FFT along x,
    one chunk of depths at a time.

    Parameters
    ----------
    x : ndarray, shape (n,) [mm]
        Uniform section grid (n >= 2); the pressure acts on cells x_j +- h/2.
    pressure : ndarray, shape (n,) [MPa]
        Contact pressure on the nodes (finite).
    depths : ndarray, shape (nz,) [mm]
        Depths >= 0 at which the field is evaluated (e.g. :func:`depth_grid`); z = 0 gives
        the surface values on the nodes (module doc).
    poisson : float [1]
        Poisson's ratio of the body, in (-1, 0.5], for sigma_y and von Mises.
    friction : float [1]
        Coulomb coefficient mu of full sliding: surface traction q = mu p in +x.

    Returns
    -------
    SubsurfaceStress
        Fields of shape (nz, n) [MPa].

    Raises
    ------
    ParameterError
        A non-uniform or too short grid, a pressure of another shape or not finite, negative
        or non-finite depths, poisson outside (-1, 0.5], a non-finite friction.
    """
    x, h = _check_grid(x)
    n = x.size
    p = _check_pressure(pressure, n)
    z = np.asarray(depths, dtype=float)
    if z.ndim != 1 or z.size == 0:
        raise ParameterError(f"`depths` must be a non-empty 1-D array [mm], got shape {z.shape}")
    if not (np.isfinite(z).all() and (z >= 0).all()):
        raise ParameterError(f"`depths` must be finite and >= 0 mm, got min {np.nanmin(z)!r}")
    if not (math.isfinite(poisson) and -1.0 < poisson <= 0.5):
        raise ParameterError(f"`poisson` must lie in (-1, 0.5], got {poisson!r}")
    if not math.isfinite(friction):
        raise ParameterError(f"`friction` must be a finite Coulomb coefficient, got {friction!r}")
    mu = float(friction)

    nz = z.size
    m = scipy.fft.next_fast_len(2 * n - 1, real=True)
    p_hat = scipy.fft.rfft(p, m)
    # strip edges relative to node i for d = i - j in [-(n-1), n-1]: (d -+ 1/2) h.
    edges = (np.arange(-(n - 1), n + 1) - 0.5) * h  # 2n values: edge k and k+1 bound d
    sigma_x, sigma_z, tau_xz, sigma_y, von_mises, max_shear = (np.empty((nz, n))
                                                              for _ in range(6))
    k = 1.0 / (2.0 * math.pi)
    chunk = max(1, _CHUNK_ELEMENTS // (2 * n))
    for start in range(0, nz, chunk):
        zc = z[start:start + chunk, None]
        two_theta, sin2, cos2, log_r2 = _edge_terms(edges[None, :], zc)
        # strip value for d: F(edge d + 1/2) - F(edge d - 1/2), i.e. upper minus lower edge
        d_a = np.diff(two_theta, axis=1)
        d_s = np.diff(sin2, axis=1)
        d_c = np.diff(cos2, axis=1)
        del two_theta, sin2, cos2
        k_xn = -k * (d_a - d_s)
        k_zn = -k * (d_a + d_s)
        k_tn = k * d_c
        del d_a, d_s
        if mu != 0.0:
            k_xt = -k * (2.0 * np.diff(log_r2, axis=1) + d_c)
            kx = k_xn + mu * k_xt
            kz = k_zn + mu * k_tn  # tangential sigma_z kernel = normal tau_xz kernel
            kt = k_tn + mu * k_xn  # tangential tau_xz kernel = normal sigma_x kernel
            del k_xt
        else:
            kx, kz, kt = k_xn, k_zn, k_tn
        del log_r2, d_c
        for kern, out in ((kx, sigma_x), (kz, sigma_z), (kt, tau_xz)):
            full = np.zeros((kern.shape[0], m))
            full[:, :n] = kern[:, n - 1:]  # d = 0 .. n-1
            full[:, m - (n - 1):] = kern[:, :n - 1]  # d = -(n-1) .. -1, wrapped
            conv = scipy.fft.irfft(scipy.fft.rfft(full, axis=1) * p_hat, m, axis=1)
            out[start:start + chunk] = conv[:, :n]
            del full, conv
        rows = slice(start, start + chunk)  # derived fields, chunk by chunk (small temporaries)
        sx, sz, txz = sigma_x[rows], sigma_z[rows], tau_xz[rows]
        sy = sigma_y[rows]
        np.multiply(poisson, sx + sz, out=sy)
        np.hypot(0.5 * (sx - sz), txz, out=max_shear[rows])
        np.sqrt(0.5 * ((sx - sy) ** 2 + (sy - sz) ** 2 + (sz - sx) ** 2) + 3.0 * txz**2,
                out=von_mises[rows])

    return SubsurfaceStress(depth=z.copy(), x=x.copy(), sigma_x=sigma_x, sigma_z=sigma_z,
                            tau_xz=tau_xz, sigma_y=sigma_y, von_mises=von_mises,
                            max_shear=max_shear, poisson=float(poisson), friction=mu)


# --- depth grid ---------------------------------------------------------------------------

def contact_runs(pressure) -> list[tuple[int, int]]:
    """(start, stop) index pairs (stop inclusive) of the contact patches, runs of p > 0.

    Parameters
    ----------
    pressure : ndarray, shape (n,) [MPa]
        NaN counts as no contact.
    """
    p = np.nan_to_num(np.asarray(pressure, dtype=float), nan=0.0)
    on = np.concatenate([[False], p > 0, [False]])
    edges = np.flatnonzero(np.diff(on.astype(np.int8)))
    return list(zip(edges[0::2].tolist(), (edges[1::2] - 1).tolist()))


def default_stress_depth(x, pressure) -> float:
    """Default depth of the stress grid [mm]: 3 x the largest contact half-width.

    A contact patch is a run of nodes with p > 0; its width is (nodes in the run) x h (the
    cells it covers), its half-width half that. Without contact: the section's length
    (x_max - x_min) / 4.

    Parameters
    ----------
    x : ndarray, shape (n,) [mm]
    pressure : ndarray, shape (n,) [MPa]

    Returns
    -------
    float [mm]
    """
    x, h = _check_grid(x)
    p = _check_pressure(pressure, x.size)
    runs = contact_runs(p)
    if not runs:
        return float(x[-1] - x[0]) / 4.0
    widest = max(b - a + 1 for a, b in runs)
    return 3.0 * widest * h / 2.0


def _half_widths(x, pressures) -> tuple[np.ndarray, float]:
    """Half-widths [mm] of every contact patch of ``pressures`` on grid ``x``, and h."""
    x, h = _check_grid(x)
    widths = []
    for pressure in pressures:
        p = _check_pressure(pressure, x.size)
        widths.extend(b - a + 1 for a, b in contact_runs(p))
    return np.asarray(widths, dtype=float) * h / 2.0, h


def graded_depth_grid(x, pressures, points: int = DEFAULT_STRESS_POINTS) -> np.ndarray:
    """The default depth grid [mm]: geometric, scaled to the contact patches (module doc).

    ``points`` depths from ``FIRST_DEPTH_FRACTION`` x the narrowest contact half-width to
    ``DEPTH_HALF_WIDTHS`` x the widest, over all the given sections (a patch is a run of
    nodes with p > 0, its half-width (nodes in the run) x h / 2). Without any contact:
    :func:`depth_grid` of :func:`default_stress_depth` (uniform to the length / 4).

    Parameters
    ----------
    x : ndarray, shape (n,) [mm]
        The sections' common uniform grid.
    pressures : iterable of ndarray, shape (n,) [MPa]
        The solved sections' pressures (finite).
    points : int
        NZ >= 1 (one point: the deepest).

    Returns
    -------
    ndarray, shape (points,) [mm]
        Increasing depths; the ratio of neighbours is constant.
    """
    depth_grid(1.0, points)  # validates points
    x = np.asarray(x, dtype=float)
    half, _ = _half_widths(x, pressures)
    if half.size == 0:
        return depth_grid(float(x[-1] - x[0]) / 4.0, points)
    deepest = DEPTH_HALF_WIDTHS * float(half.max())
    if int(points) == 1:
        return np.array([deepest])
    return np.geomspace(FIRST_DEPTH_FRACTION * float(half.min()), deepest, int(points))


def depth_grid(depth: float, points: int = DEFAULT_STRESS_POINTS) -> np.ndarray:
    """Uniform depths depth/points, 2 depth/points, ..., depth [mm] (z = 0 not included).

    Parameters
    ----------
    depth : float [mm]
        Deepest point, > 0.
    points : int
        NZ >= 1.

    Returns
    -------
    ndarray, shape (points,) [mm]
    """
    if not (isinstance(depth, (int, float, np.floating, np.integer)) and math.isfinite(depth)
            and depth > 0):
        raise ParameterError(f"--stress-depth must be a positive depth in mm, got {depth!r}")
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 1:
        raise ParameterError(f"--stress-points must be a positive integer, got {points!r}")
    return depth * np.arange(1, int(points) + 1) / int(points)
