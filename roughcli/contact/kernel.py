"""Influence coefficients of the plane-strain elastic half-space (SPEC Sec. 3, 4).

Piecewise-constant pressure on cells of width h centred on a uniform grid gives

    u_i = sum_j K_ij p_j,
    K_ij = -(4 / (pi E')) [Phi(x_j - x_i + h/2) - Phi(x_j - x_i - h/2)],
    Phi(s) = s (ln(|s| / l) - 1),  Phi(0) = 0,

with the *signed* differences (the paper's Eq. 2.5 prints absolute values, which gives
K_ii = 0 and flips the sign of every coefficient with j < i). K depends on |i - j| only,
so one column defines it and K @ p is a linear convolution computed by FFT.

Units: lengths in mm, E' in MPa, so K is in mm/MPa and K @ p [MPa] is in mm.

References
----------
Johnson, K. L. (1985). Contact Mechanics, Sec. 2.2. doi:10.1017/CBO9781139171731
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roughcli.errors import KernelNotPositiveDefiniteError, ParameterError

__all__ = [
    "contact_modulus",
    "influence_column",
    "dense_influence_matrix",
    "InfluenceOperator",
    "check_positive_definite",
    "periodic_symbol",
]


def contact_modulus(modulus1: float, poisson1: float, modulus2: float, poisson2: float) -> float:
    """Effective modulus E' = 2 / [(1 - nu1^2)/E1 + (1 - nu2^2)/E2] (paper Sec. 2.1).

    Parameters
    ----------
    modulus1, modulus2 : float [Pa]
    poisson1, poisson2 : float [1]

    Returns
    -------
    float [MPa]
        E' (Johnson's E* is E'/2). Steel on steel (210 GPa, 0.3) gives 230 769 MPa. A
        rigid body (modulus inf) adds no compliance: a rigid flat on E1 gives
        2 E1 / (1 - nu1^2).
    """
    for name, value in (("modulus1", modulus1), ("modulus2", modulus2)):
        if not (value > 0) or math.isnan(value):
            raise ParameterError(f"`{name}` must be a positive Young's modulus in Pa, got "
                                 f"{value!r} (inf: a rigid body)")
    if math.isinf(modulus1) and math.isinf(modulus2):
        raise ParameterError("`modulus1` and `modulus2` are both inf: two rigid bodies have "
                             "no contact modulus")
    for name, value in (("poisson1", poisson1), ("poisson2", poisson2)):
        if not (math.isfinite(value) and -1.0 < value <= 0.5):  # 0.5: incompressible
            raise ParameterError(f"`{name}` must lie in (-1, 0.5], got {value!r}")
    compliance = (1 - poisson1**2) / modulus1 + (1 - poisson2**2) / modulus2  # 1/Pa
    return 2.0 / compliance / 1e6


def _phi(s: np.ndarray, reference_length: float) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    out = np.zeros_like(s)
    nz = s != 0
    out[nz] = s[nz] * (np.log(np.abs(s[nz]) / reference_length) - 1.0)
    return out


def influence_column(
    n: int, pixel_size: float, contact_modulus: float, reference_length: float = 1.0
) -> np.ndarray:
    """First column of the free-boundary influence matrix K.

    Parameters
    ----------
    n : int
        Number of nodes.
    pixel_size : float [mm]
        Grid spacing h.
    contact_modulus : float [MPa]
        E'.
    reference_length : float [mm]
        l, the length unit inside the logarithm (the paper's convention is 1 mm).

    Returns
    -------
    ndarray, shape (n,) [mm/MPa]
        K[j, 0] = K[0, j] for j = 0..n-1.
    """
    h = float(pixel_size)
    s = np.arange(n, dtype=float) * h
    phi_diff = _phi(s + h / 2, reference_length) - _phi(s - h / 2, reference_length)
    return -(4.0 / (math.pi * contact_modulus)) * phi_diff


def dense_influence_matrix(column: np.ndarray) -> np.ndarray:
    """The dense symmetric Toeplitz matrix of a free-boundary column [mm/MPa]."""
    import scipy.linalg  # only here: ~0.05 s of every process's start-up otherwise

    return scipy.linalg.toeplitz(column)


def periodic_symbol(n: int, pixel_size: float, contact_modulus: float) -> np.ndarray:
    """Real FFT symbol of the periodic half-space kernel (SPEC Sec. 7).

    u_k = 4 P_k / (E' |k|) for the wavenumber k = 2 pi m / (n h); the mean (m = 0) mode
    is a rigid-body displacement and is set to zero (the caller fixes the mean gap).

    Returns
    -------
    ndarray, shape (n // 2 + 1,) [mm/MPa]
    """
    k = 2 * math.pi * np.fft.rfftfreq(n, d=pixel_size)
    sym = np.zeros_like(k)
    sym[1:] = 4.0 / (contact_modulus * k[1:])
    return sym


@dataclass(frozen=True)
class InfluenceOperator:
    """K as a linear operator on one grid: matvec by FFT, dense matrix on request.

    Built once per grid (it is the same for every section of a map) and shared by the
    solvers. ``boundary`` is ``"free"`` (linear convolution, zero-padded circulant of
    size 2n) or ``"periodic"`` (circulant of size n with the periodic symbol).
    """

    n: int
    pixel_size: float
    contact_modulus: float
    reference_length: float = 1.0
    boundary: str = "free"

    def __post_init__(self):
        if self.n < 1:
            raise ParameterError(f"a section needs at least 1 node, got {self.n}")
        if not (math.isfinite(self.pixel_size) and self.pixel_size > 0):
            raise ParameterError(f"`pixel_size` must be positive in mm, got {self.pixel_size!r}")
        if not (math.isfinite(self.reference_length) and self.reference_length > 0):
            raise ParameterError(
                f"`reference_length` must be positive in mm, got {self.reference_length!r}"
            )
        if self.boundary not in ("free", "periodic"):
            raise ParameterError(f"`boundary` must be 'free' or 'periodic', got {self.boundary!r}")
        if self.boundary == "free":
            col = influence_column(self.n, self.pixel_size, self.contact_modulus,
                                   self.reference_length)
            circ = np.concatenate([col, [0.0], col[:0:-1]])  # size 2n
            spectrum = np.fft.rfft(circ)
        else:
            spectrum = periodic_symbol(self.n, self.pixel_size, self.contact_modulus)
            col = np.fft.irfft(spectrum, n=self.n)
        object.__setattr__(self, "_column", col)
        object.__setattr__(self, "_spectrum", spectrum)

    @property
    def column(self) -> np.ndarray:
        """First column of K [mm/MPa]."""
        return self._column

    @property
    def spectrum(self) -> np.ndarray:
        """rfft of the circulant that embeds K (size 2n free, n periodic)."""
        return self._spectrum

    @property
    def fft_size(self) -> int:
        return 2 * self.n if self.boundary == "free" else self.n

    @property
    def cell_area(self) -> float:
        """Measure h [mm] of one cell: force = cell_area * sum(p) [N/mm]."""
        return self.pixel_size

    @property
    def length(self) -> float:
        """Extent n h [mm] of the cells that carry pressure."""
        return self.n * self.pixel_size

    def matvec(self, pressure: np.ndarray) -> np.ndarray:
        """Displacement u = K p [mm] for pressures p [MPa], O(n log n).

        numpy.fft, not scipy.fft: the same pocketfft (bit-identical products), without
        scipy.fft's backend dispatch (~7 us of the ~35 us of a 1404-point product).
        """
        m = self.fft_size
        u = np.fft.irfft(self._spectrum * np.fft.rfft(pressure, n=m), n=m)
        return u[: self.n]

    def dense(self) -> np.ndarray:
        """The dense n x n matrix [mm/MPa] (memory 8 n^2 bytes)."""
        if self.boundary == "free":
            return dense_influence_matrix(self._column)
        import scipy.linalg

        return scipy.linalg.circulant(self._column)


def check_positive_definite(length: float, reference_length: float) -> None:
    """Refuse a free-boundary kernel that is not positive definite (SPEC Sec. 4).

    In units of l the logarithmic kernel on an interval of length L is positive definite
    only while L < 4 l (the logarithmic capacity of an interval is L/4).

    Parameters
    ----------
    length : float [mm]
        Extent of the section, n h.
    reference_length : float [mm]
        l.
    """
    if length >= 4.0 * reference_length:
        raise KernelNotPositiveDefiniteError(
            f"section length {length:.4g} mm is >= 4 x reference length "
            f"({reference_length:.4g} mm): the influence matrix is not positive definite and "
            f"the displacement-controlled problem is not convex; use --load (load control) "
            f"or --reference-length larger than {length / 4:.4g} mm"
        )
