"""Areal (2D) contact of the whole map: Love's cell kernel, the influence operator, the gap.

The same elastic half-space as the sections, now over an nx x ny map (SPEC Sec. 9).
Piecewise-constant pressure on cells of dx x dy gives the surface displacement

    u_i = sum_j K_ij p_j,
    K_ij = 1 / (pi E*) [F(X + a, Y + b) - F(X + a, Y - b) - F(X - a, Y + b) + F(X - a, Y - b)],
    F(X, Y) = X ln(Y + sqrt(X^2 + Y^2)) + Y ln(X + sqrt(X^2 + Y^2)),

with X = x_i - x_j, Y = y_i - y_j, a = dx/2, b = dy/2 and E* = E'/2 (Love 1929). K
depends on the lags only, so K @ p is a 2D convolution: computed by zero-padded FFT for
a free boundary (DC-FFT, Liu, Wang & Liu 2000) or with the half-space Fourier symbol
4 / (E' |q|) for a map that tiles (periodic). The 3D kernel decays like 1/r: K is
positive definite for any map, with no reference length (unlike SPEC Sec. 4).

Why FFT products and no matrix: a 702 x 702 map has 4.9e5 nodes, so a dense K would
hold 2.4e11 entries; the operator keeps only the kernel's spectrum, (2 ny) x (nx + 1)
doubles for a free boundary (67 MB at 2048 x 2048).

Units: lengths in mm, E' in MPa, K in mm/MPa, pressures in MPa, displacements in mm.

References
----------
Love, A. E. H. (1929). The stress produced in a semi-infinite solid by pressure on part
of the boundary. Phil. Trans. R. Soc. A 228, 377-420. doi:10.1098/rsta.1929.0009
Liu, S., Wang, Q., Liu, G. (2000). A versatile method of discrete convolution and FFT
(DC-FFT) for contact analyses. Wear 243, 101-111. doi:10.1016/S0043-1648(00)00427-0
Johnson, K. L. (1985). Contact Mechanics, Sec. 3.3. doi:10.1017/CBO9781139171731
"""

from __future__ import annotations

import math
import threading

import numpy as np
import scipy.fft

from ..errors import ParameterError

__all__ = [
    "DENSE_MAX_NODES",
    "love_influence",
    "ArealOperator",
    "areal_coordinates",
    "areal_gap",
    "row_line_load",
    "edge_load_share_areal",
]

#: Largest map (nodes) for which :meth:`ArealOperator.dense` builds the matrix (64 x 64).
DENSE_MAX_NODES = 64 * 64


def _x_log_y_plus_r(x: np.ndarray, y: np.ndarray, r: np.ndarray) -> np.ndarray:
    """x ln(y + r), r = sqrt(x^2 + y^2), with 0 ln 0 = 0 and no cancellation for y < 0.

    For y < 0, y + r = x^2 / (r - y) is evaluated in that form (y + r loses every digit
    when |x| << |y|).
    """
    out = np.zeros(np.broadcast(x, y).shape)
    nz = x != 0
    xs, ys, rs = x[nz], y[nz], r[nz]
    with np.errstate(divide="ignore"):
        arg = np.where(ys >= 0, ys + rs, xs * xs / (rs - ys))
    out[nz] = xs * np.log(arg)
    return out


def _love_f(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    x, y = np.broadcast_arrays(x, y)
    r = np.hypot(x, y)
    return _x_log_y_plus_r(x, y, r) + _x_log_y_plus_r(y, x, r)


def love_influence(X, Y, a: float, b: float, contact_modulus: float) -> np.ndarray:
    """Displacement at (X, Y) from a unit pressure on the cell |x| <= a, |y| <= b.

    Parameters
    ----------
    X, Y : array_like [mm]
        Position relative to the loaded cell's centre (broadcast together).
    a, b : float [mm]
        Half-sides of the cell (dx/2, dy/2).
    contact_modulus : float [MPa]
        E' (Johnson's E* = E'/2).

    Returns
    -------
    ndarray [mm/MPa]
        K(X, Y) = 1/(pi E*) [F(X+a, Y+b) - F(X+a, Y-b) - F(X-a, Y+b) + F(X-a, Y-b)]
        (Love 1929). Finite everywhere, including the cell centre
        (8 a ln(1 + sqrt 2) / (pi E*) for a square cell).
    """
    for name, v in (("a", a), ("b", b), ("contact_modulus", contact_modulus)):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"`{name}` must be a positive finite number, got {v!r}")
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    X, Y = np.broadcast_arrays(X, Y)
    e_star = contact_modulus / 2.0
    val = (_love_f(X + a, Y + b) - _love_f(X + a, Y - b)
           - _love_f(X - a, Y + b) + _love_f(X - a, Y - b))
    return val / (math.pi * e_star)


#: Bytes of complex scratch per FFT block of :meth:`ArealOperator.matvec` (the padded
#: transform is done a block of columns or rows at a time, never on the whole padded grid).
FFT_BLOCK_BYTES = 2 * 2**20

#: Fewest blocks per thread worth a thread of its own (smaller products run on the caller's).
MIN_BLOCKS_PER_THREAD = 4


def _threads(blocks: int) -> int:
    """Threads for ``blocks`` independent blocks: scipy.fft's worker count (1 unless the
    caller set more with ``scipy.fft.set_workers``), at most one per few blocks."""
    return max(1, min(scipy.fft.get_workers(), blocks // MIN_BLOCKS_PER_THREAD))


def _over_blocks(work, starts: list[int]) -> None:
    """``work(chunk)`` on contiguous chunks of ``starts``, one chunk per thread.

    Each block is computed the same way whatever the thread count (the same bounds, the
    same one-thread FFT calls), so the products are bit-identical with 1 or n threads.
    The FFTs and numpy's copies release the interpreter lock; the threads are joined
    before this returns (none outlives a product: forked section workers stay safe).
    """
    n = _threads(len(starts))
    if n == 1:
        work(starts)
        return
    size = -(-len(starts) // n)
    chunks = [starts[i: i + size] for i in range(0, len(starts), size)]
    errors: list[BaseException] = []

    def run(chunk):
        try:
            work(chunk)
        except BaseException as exc:  # re-raised in the caller's thread
            errors.append(exc)

    # not daemons: were one still inside pocketfft when the interpreter exits, a daemon is
    # ended as it takes the interpreter lock back in C++ code (std::terminate, exit 134);
    # the exit waits for a non-daemon thread (its block takes milliseconds)
    helpers = [threading.Thread(target=run, args=(c,)) for c in chunks[1:]]
    try:
        for t in helpers:  # (inside: a signal between two starts still joins the first)
            t.start()
        work(chunks[0])
    finally:
        # A Ctrl-C raised in join() left a helper inside pocketfft; the exit then ended that
        # daemon thread in C++ code ("terminate called without an active exception", exit
        # 134, 2 of 12 interrupted areal solves): each helper finishes its block (ms) first.
        signalled = None
        for t in helpers:
            while t.is_alive():  # (False for a helper never started)
                try:
                    t.join()
                except BaseException as exc:  # noqa: BLE001 -- re-raised once all are joined
                    signalled = signalled or exc
        if signalled is not None:
            raise signalled
    if errors:
        raise errors[0]


def _lag_kernel(nx: int, ny: int, dx: float, dy: float, contact_modulus: float) -> np.ndarray:
    """Love's kernel for the lags (iy dy, ix dx), 0 <= ix < nx, 0 <= iy < ny [mm/MPa].

    The four corners of the cells at lag (iy, ix) are the half-integer points
    ((ix +- 1/2) dx, (iy +- 1/2) dy), shared by neighbouring lags: F is evaluated once
    on the (ny + 1) x (nx + 1) corner grid and differenced, the same numbers as
    :func:`love_influence` at a sixteenth of the cost.
    """
    xc = (np.arange(nx + 1) - 0.5) * dx
    yc = (np.arange(ny + 1) - 0.5) * dy
    out = np.empty((ny, nx))
    rows = max(1, FFT_BLOCK_BYTES // (8 * (nx + 1)))  # F's temporaries stay block-sized
    scale = math.pi * contact_modulus / 2.0

    def work(starts):
        for r0 in starts:
            r1 = min(ny, r0 + rows)
            f = _love_f(xc[None, :], yc[r0: r1 + 1, None])
            blk = out[r0:r1]
            np.subtract(f[1:, 1:], f[:-1, 1:], out=blk)
            blk -= f[1:, :-1]
            blk += f[:-1, :-1]
            blk /= scale

    _over_blocks(work, list(range(0, ny, rows)))
    return out


def _positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"`{name}` must be a positive number in {unit}, got {value!r}")
    return value




def _even_spectrum_half(kernel: np.ndarray, my: int, mx: int) -> np.ndarray:
    """Real spectrum of the circulant that embeds an even lag kernel, rows 0..my//2 only.

    The circulant holds ``kernel`` at lags 0..n-1 and its mirror at -(n-1)..-1 in both
    directions, zeros between; it is even in both lags, so its DFT is real and even in
    both frequencies: the (my//2 + 1) x (mx//2 + 1) quarter holds all of it. Built by
    blocks (rows, then columns), never as the (my, mx) circulant.
    """
    ny, nx = kernel.shape
    half_x = np.empty((ny, mx // 2 + 1))
    rows = max(1, FFT_BLOCK_BYTES // (16 * mx))

    def by_rows(starts):
        ext = np.zeros((rows, mx))
        for r0 in starts:
            r1 = min(ny, r0 + rows)
            e = ext[: r1 - r0]
            e[:, :nx] = kernel[r0:r1]
            e[:, mx - nx + 1:] = kernel[r0:r1, :0:-1]
            half_x[r0:r1] = scipy.fft.rfft(e, axis=1, workers=1).real

    _over_blocks(by_rows, list(range(0, ny, rows)))
    out = np.empty((my // 2 + 1, mx // 2 + 1))
    cols = max(1, FFT_BLOCK_BYTES // (16 * my))

    def by_columns(starts):
        ext = np.zeros((my, cols))
        for c0 in starts:
            c1 = min(mx // 2 + 1, c0 + cols)
            e = ext[:, : c1 - c0]
            e[:ny] = half_x[:, c0:c1]
            e[my - ny + 1:] = half_x[:0:-1, c0:c1]
            out[:, c0:c1] = scipy.fft.rfft(e, axis=0, workers=1).real

    _over_blocks(by_columns, list(range(0, mx // 2 + 1, cols)))
    return out


class ArealOperator:
    """K of an nx x ny map as a linear operator: FFT products, never a dense matrix.

    Parameters
    ----------
    nx, ny : int
        Columns (x) and rows (y) of the map; pressure arrays have shape (ny, nx).
    dx, dy : float [mm]
        Grid spacings.
    contact_modulus : float [MPa]
        E' (the same as the sections use; E* = E'/2).
    boundary : {"free", "periodic"}
        ``free``: linear convolution with Love's kernel, zero-padded to at least
        (2 ny - 1) x (2 nx - 1) (DC-FFT). ``periodic``: the map tiles; Fourier symbol
        u_q = 4 p_q / (E' |q|) with the mean mode set to zero (a uniform pressure does
        not move a periodic half-space; the solver fixes the mean by load control).

    Notes
    -----
    Instances are immutable once built. Memory, all float64 (the products are exact to
    double round-off): the lag kernel, nx ny doubles; the spectrum, real and even in both
    frequencies (K is even in both lags), kept as its quarter, (Ny/2 + 1) x (Nx/2 + 1)
    doubles with (Ny, Nx) the padded size (free; about nx ny doubles) or
    (ny, nx // 2 + 1) doubles (periodic). One free product holds one complex
    (ny, Nx/2 + 1) array (16 B per node) and scratch blocks of :data:`FFT_BLOCK_BYTES`;
    a periodic one a complex (ny, nx/2 + 1) array. :meth:`add_columns` works from the
    lag kernel itself (no mirrored copy).
    """

    __slots__ = ("nx", "ny", "dx", "dy", "contact_modulus", "boundary", "_shape_fft",
                 "_spectrum", "_kernel", "_precond", "_frozen")

    def __init__(self, nx: int, ny: int, dx: float, dy: float, contact_modulus: float,
                 boundary: str = "free"):
        for name, v in (("nx", nx), ("ny", ny)):
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ParameterError(f"`{name}` must be a positive integer, got {v!r}")
        self.nx, self.ny = int(nx), int(ny)
        self.dx = _positive("dx", dx, "mm")
        self.dy = _positive("dy", dy, "mm")
        self.contact_modulus = _positive("contact_modulus", contact_modulus, "MPa")
        if boundary not in ("free", "periodic"):
            raise ParameterError(f"`boundary` must be 'free' or 'periodic', got {boundary!r}")
        self.boundary = boundary
        if boundary == "free":
            mx = scipy.fft.next_fast_len(2 * self.nx - 1, real=True)
            my = scipy.fft.next_fast_len(2 * self.ny - 1, real=False)
            self._kernel = _lag_kernel(self.nx, self.ny, self.dx, self.dy,
                                       self.contact_modulus)
            self._spectrum = _even_spectrum_half(self._kernel, my, mx)
            self._shape_fft = (my, mx)
        else:
            qx = 2 * math.pi * scipy.fft.rfftfreq(self.nx, d=self.dx)
            qy = 2 * math.pi * scipy.fft.fftfreq(self.ny, d=self.dy)
            q = np.hypot(qy[:, None], qx[None, :])
            sym = np.zeros_like(q)
            sym[q > 0] = 4.0 / (self.contact_modulus * q[q > 0])
            self._spectrum = sym
            self._kernel = scipy.fft.irfft2(sym, s=(self.ny, self.nx))
            self._shape_fft = (self.ny, self.nx)
        self._precond = None
        self._frozen = True

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"ArealOperator is immutable: cannot set {name!r}")
        object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return (f"ArealOperator(nx={self.nx}, ny={self.ny}, dx={self.dx!r}, dy={self.dy!r}, "
                f"contact_modulus={self.contact_modulus!r}, boundary={self.boundary!r})")

    # ------------------------------------------------------------------ properties
    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): the shape of pressure and displacement arrays."""
        return (self.ny, self.nx)

    @property
    def size(self) -> int:
        """Number of nodes nx ny."""
        return self.nx * self.ny

    @property
    def cell_area(self) -> float:
        """dx dy [mm^2]: force = cell_area * sum(p)."""
        return self.dx * self.dy

    @property
    def area(self) -> float:
        """Nominal area nx dx ny dy [mm^2] of the map."""
        return self.size * self.cell_area

    @property
    def diagonal(self) -> float:
        """K_ii [mm/MPa], the same for every node."""
        return float(self._kernel[0, 0])

    @property
    def kernel(self) -> np.ndarray:
        """K for non-negative lags, shape (ny, nx) [mm/MPa]: K_ij = kernel[|iy-jy|, |ix-jx|]
        (free); for periodic, the circulant's first column (lags modulo the map)."""
        return self._kernel

    @property
    def fft_shape(self) -> tuple[int, int]:
        """Shape of the (padded) FFT grid."""
        return self._shape_fft

    @property
    def nbytes(self) -> int:
        """Bytes held by the operator's arrays (kernel, spectrum, preconditioner)."""
        held = self._kernel.nbytes + self._spectrum.nbytes
        return held + (self._precond.nbytes if self._precond is not None else 0)

    def eigenvalue_floor(self, nodes: int) -> float:
        """A lower bound [mm/MPa] on the eigenvalues of K restricted to any ``nodes`` nodes.

        Free boundary: K is a section of the circulant on the padded grid, whose
        eigenvalues are the spectrum, so (Cauchy interlacing) the smallest of them bounds
        every principal submatrix K_AA from below (about 0.16 K_00 for Love's kernel).
        Periodic: the spectrum has the mean mode at zero; a vector on m of the N nodes
        has at most m/N of its squared norm in the mean mode, hence the smallest positive
        symbol times (1 - m/N) (0 when m = N: K itself is singular). Used to bound the
        error of the frozen-set stiffness (:func:`roughcli.solvers.areal.areal_stiffness`).
        """
        spectrum = self._spectrum
        if self.boundary == "free":
            return max(float(spectrum.min()), 0.0)
        positive = float(np.min(spectrum, where=spectrum > 0, initial=math.inf))
        if not math.isfinite(positive):
            return 0.0
        return positive * max(0.0, 1.0 - nodes / self.size)

    # ------------------------------------------------------------------ products
    def matvec(self, pressure: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Displacement u = K p [mm] for pressures p [MPa] of shape (ny, nx).

        Free boundary: the rows are transformed in x (zero-padded to Nx, a block of rows
        at a time), then the columns in y a block at a time (padded to Ny, multiplied by
        the spectrum, transformed back, the first ny rows kept), then the rows back: the
        padded grid never exists whole, one complex (ny, Nx/2 + 1) array does. ``out``
        (float64, C-contiguous, shape (ny, nx), not ``pressure``) receives u when given.
        The blocks are shared among scipy.fft's default worker count of threads: one
        unless the caller sets more with ``scipy.fft.set_workers`` (the answer is
        bit-identical either way).
        """
        p = np.asarray(pressure, dtype=float)
        if p.shape != self.shape:
            raise ParameterError(f"`pressure` must have shape {self.shape}, got {p.shape}")
        if out is None:
            out = np.empty(self.shape)
        ny, nx = self.shape
        if self.boundary == "periodic":
            spec = scipy.fft.rfft2(p)
            spec *= self._spectrum
            out[...] = scipy.fft.irfft2(spec, s=(ny, nx), overwrite_x=True)
            return out
        my, mx = self._shape_fft
        nxh = mx // 2 + 1
        half = self._spectrum
        h = my // 2 + 1
        spec = np.empty((ny, nxh), dtype=complex)
        rows = max(1, FFT_BLOCK_BYTES // (16 * mx))
        cols = max(1, FFT_BLOCK_BYTES // (16 * my))

        def rows_forward(starts):  # x transforms of the zero-padded rows
            pad = np.zeros((rows, mx))
            for r0 in starts:
                r1 = min(ny, r0 + rows)
                pad[: r1 - r0, :nx] = p[r0:r1]
                spec[r0:r1] = scipy.fft.rfft(pad[: r1 - r0], axis=1, workers=1)

        def columns(starts):  # y transforms, spectrum, back, a column block each
            col = np.zeros((my, cols), dtype=complex)
            for c0 in starts:
                c1 = min(nxh, c0 + cols)
                b = col[:, : c1 - c0]
                b[:ny] = spec[:, c0:c1]
                b[ny:] = 0.0
                t = scipy.fft.fft(b, axis=0, overwrite_x=True, workers=1)
                t[:h] *= half[:, c0:c1]
                t[h:] *= half[my - h: 0: -1, c0:c1]
                t = scipy.fft.ifft(t, axis=0, overwrite_x=True, workers=1)
                spec[:, c0:c1] = t[:ny]

        def rows_back(starts):  # x transforms back, the first nx columns kept
            for r0 in starts:
                r1 = min(ny, r0 + rows)
                out[r0:r1] = scipy.fft.irfft(spec[r0:r1], n=mx, axis=1, workers=1)[:, :nx]

        row_starts = list(range(0, ny, rows))
        _over_blocks(rows_forward, row_starts)
        _over_blocks(columns, list(range(0, nxh, cols)))
        _over_blocks(rows_back, row_starts)
        return out

    def block(self, index: np.ndarray) -> np.ndarray:
        """K restricted to the nodes ``index`` (rows and columns), dense (m, m) [mm/MPa].

        Gathered from the lag kernel, no FFT; memory 8 m^2 bytes plus lag tables of at
        most 256 rows at a time (the solvers use it for sets of a few thousand nodes).

        Parameters
        ----------
        index : ndarray of int, shape (m,)
            Flat (row-major) node indices j = iy nx + ix.
        """
        iy, ix = np.divmod(np.asarray(index, dtype=np.int64).ravel(), self.nx)
        iy = iy.astype(np.int32)
        ix = ix.astype(np.int32)
        m = iy.size
        out = np.empty((m, m))
        for start in range(0, m, 256):
            rows = slice(start, min(start + 256, m))
            dy = np.subtract.outer(iy[rows], iy)
            dx = np.subtract.outer(ix[rows], ix)
            if self.boundary == "free":
                np.abs(dy, out=dy)
                np.abs(dx, out=dx)
            else:
                np.remainder(dy, self.ny, out=dy)
                np.remainder(dx, self.nx, out=dx)
            out[rows] = self._kernel[dy, dx]
        return out

    def add_columns(self, u: np.ndarray, index: np.ndarray, weights: np.ndarray) -> None:
        """u += sum_j weights_j K(:, index_j), in place, from the lag kernel (no FFT).

        Costs O(nx ny) per column (the kernel read in up to four mirrored quadrants, or
        shifted for a periodic map), so it beats a full FFT product only for a few dozen
        columns (the solvers use it after a step that changed a few nodes). Scratch: a
        block of at most :data:`FFT_BLOCK_BYTES`.

        Parameters
        ----------
        u : ndarray, shape (ny, nx) [mm]
            Displacement to update, C-contiguous float64 (modified in place).
        index : ndarray of int
            Flat (row-major) node indices j = iy nx + ix.
        weights : ndarray [MPa]
            Pressure added at those nodes.
        """
        ny, nx = self.ny, self.nx
        k = self._kernel
        buf = np.empty(min(ny * nx, max(nx, FFT_BLOCK_BYTES // 8)))
        for j, w in zip(np.asarray(index).tolist(), np.asarray(weights, dtype=float).tolist()):
            jy, jx = divmod(j, nx)
            if self.boundary == "free":
                # u[iy, ix] += w k[|iy - jy|, |ix - jx|]: rows/columns at and after j read
                # the kernel forwards, those before it backwards
                parts = [(slice(jy, ny), k[: ny - jy]), (slice(0, jy), k[jy:0:-1])]
                cols = [(slice(jx, nx), slice(0, nx - jx)), (slice(0, jx), slice(jx, 0, -1))]
            else:
                # u[iy, ix] += w k[(iy - jy) mod ny, (ix - jx) mod nx]
                parts = [(slice(jy, ny), k[: ny - jy]), (slice(0, jy), k[ny - jy:])]
                cols = [(slice(jx, nx), slice(0, nx - jx)), (slice(0, jx), slice(nx - jx, nx))]
            for rs, kr in parts:
                for cs, kc in cols:
                    src = kr[:, kc]
                    if src.size == 0:
                        continue
                    step = max(1, buf.size // src.shape[1])
                    for a in range(0, src.shape[0], step):
                        blk = src[a: a + step]
                        tmp = buf[: blk.size].reshape(blk.shape)
                        np.multiply(blk, w, out=tmp)
                        u[rs][a: a + step, cs] += tmp

    def preconditioner(self, residual: np.ndarray) -> np.ndarray:
        """Apply the inverse symbol (E'/4)(2/h)|sin(q h/2)|, ~E'|q|/4 [MPa/mm], periodically
        on the (ny, nx) grid; the mean mode gets the first harmonic's value.

        An approximate inverse of K (operator preconditioning, Steinbach & Wendland 1998,
        doi:10.1023/A:1018937506719); positive definite, so it keeps CG convergent.
        """
        r = np.asarray(residual, dtype=float)
        if self._precond is None:
            sx = 2.0 / self.dx * np.abs(np.sin(math.pi * scipy.fft.rfftfreq(self.nx)))
            sy = 2.0 / self.dy * np.abs(np.sin(math.pi * scipy.fft.fftfreq(self.ny)))
            w = self.contact_modulus / 4.0 * np.hypot(sy[:, None], sx[None, :])
            positive = w[w > 0]
            w[0, 0] = positive.min() if positive.size else 1.0 / self.diagonal
            object.__setattr__(self, "_precond", w)
        spec = scipy.fft.rfft2(r)
        spec *= self._precond
        return scipy.fft.irfft2(spec, s=self.shape, overwrite_x=True)

    def dense(self) -> np.ndarray:
        """The dense (nx ny) x (nx ny) matrix [mm/MPa], row-major node order (iy, ix).

        Only for small maps (at most 64 x 64 nodes, the Clarabel cross-check): a larger
        one raises :class:`~roughcli.errors.ParameterError`.
        """
        if self.size > DENSE_MAX_NODES:
            raise ParameterError(
                f"dense K of a {self.ny} x {self.nx} map would need "
                f"{8 * self.size**2 / 2**20:.0f} MiB: dense() is limited to "
                f"{DENSE_MAX_NODES} nodes (64 x 64); use matvec()")
        iy, ix = np.divmod(np.arange(self.size), self.nx)
        dy = iy[:, None] - iy[None, :]
        dx = ix[:, None] - ix[None, :]
        if self.boundary == "free":
            return self._kernel[np.abs(dy), np.abs(dx)]
        return self._kernel[dy % self.ny, dx % self.nx]


def areal_coordinates(nx: int, ny: int, dx: float, dy: float) -> tuple[np.ndarray, np.ndarray]:
    """Node positions (x, y) [mm] measured from the map centre, shapes (nx,) and (ny,)."""
    return (np.arange(nx) - (nx - 1) / 2.0) * dx, (np.arange(ny) - (ny - 1) / 2.0) * dy


def areal_gap(nx: int, ny: int, dx: float, dy: float, heights_levelled: np.ndarray,
              radius_x: float, radius_y: float) -> np.ndarray:
    """Initial gap without g0: x^2/(2 Rx) + y^2/(2 Ry) - z [mm] (SPEC Sec. 9).

    Parameters
    ----------
    nx, ny : int
    dx, dy : float [mm]
    heights_levelled : ndarray, shape (ny, nx) [mm]
        z - z_ref, heights of the rough body towards the counter-body.
    radius_x, radius_y : float [mm]
        Reduced radii of the counter-body in the x-z and y-z planes (inf: flat in that
        direction). x and y are measured from the map centre.

    Returns
    -------
    ndarray, shape (ny, nx) [mm]
    """
    z = np.asarray(heights_levelled, dtype=float)
    if z.shape != (ny, nx):
        raise ParameterError(f"`heights_levelled` must have shape ({ny}, {nx}), got {z.shape}")
    for name, r in (("radius_x", radius_x), ("radius_y", radius_y)):
        if math.isnan(r) or not r > 0:
            raise ParameterError(f"`{name}` must be a positive radius in mm or inf, got {r!r}")
    x, y = areal_coordinates(nx, ny, dx, dy)
    fx = np.zeros_like(x) if math.isinf(radius_x) else x**2 / (2.0 * radius_x)
    fy = np.zeros_like(y) if math.isinf(radius_y) else y**2 / (2.0 * radius_y)
    return fy[:, None] + fx[None, :] - z


def row_line_load(pressure: np.ndarray, dx: float) -> np.ndarray:
    """Line load of every row, dx * sum_i p(x_i, y_k) [N/mm] (SPEC Sec. 9).

    What a plane-strain section of that row claims to carry.

    Parameters
    ----------
    pressure : ndarray, shape (ny, nx) [MPa]
    dx : float [mm]

    Returns
    -------
    ndarray, shape (ny,) [N/mm]
    """
    p = np.asarray(pressure, dtype=float)
    if p.ndim != 2:
        raise ParameterError(f"`pressure` must be a 2-D (ny, nx) array, got shape {p.shape}")
    return _positive("dx", dx, "mm") * p.sum(axis=1)


def edge_load_share_areal(pressure: np.ndarray, window: float = 0.1) -> float:
    """Share of the force on the outer frame of the map [1] (the areal edge loading).

    The frame is the nodes within ``window`` of the map's extent from any of its four
    edges (default 10 %: the outer 10 % of the rows at the top and bottom and of the
    columns at the left and right). A rigid flat pressed on a finite, free map acts as
    a flat punch at its border and piles load there (Johnson 1985, Sec. 3.7), as
    :func:`roughcli.edge.edge_load_share` measures for sections. Uniform pressure gives
    the frame's area share, 1 - (1 - 2 window)^2 = 0.36; a contact well inside the map 0.

    Parameters
    ----------
    pressure : ndarray, shape (ny, nx) [MPa]
    window : float [1]
        Fraction of the extent at each edge, in (0, 0.25].

    Returns
    -------
    float [1]
        NaN when the force is zero or the pressure is not finite.
    """
    p = np.asarray(pressure, dtype=float)
    if p.ndim != 2:
        raise ParameterError(f"`pressure` must be a 2-D (ny, nx) array, got shape {p.shape}")
    if not (math.isfinite(window) and 0 < window <= 0.25):
        raise ParameterError(f"`window` must be a fraction in (0, 0.25], got {window!r}")
    total = float(p.sum())
    if not (np.all(np.isfinite(p)) and total > 0):
        return math.nan
    ny, nx = p.shape

    def inner(n):
        t = (np.arange(n) + 0.5) / n  # cell centres as a fraction of the extent
        return (t > window) & (t < 1 - window)

    mask = inner(ny)[:, None] & inner(nx)[None, :]
    return 1.0 - float(p[mask].sum()) / total
