"""Areal (2D) contact benchmark: load control on a synthetic self-affine map.

Map (the issue 13 anchors): isotropic self-affine, Hurst 0.8, power spectrum
C(q) ~ q^-2(1+H) = q^-3.6 from a long-wavelength roll-off at 20 harmonics of the map
side (wavelength 40 um on 0.8 mm; C is flat below it) up to the grid's Nyquist, no
short-wavelength cut-off; Sq = 0.45 um, 0.8 mm side, steel on steel
(E' = 230 769 MPa), flat counter-body, mean pressure 10 and 100 MPa, seed 0. The
roll-off sets the rms slope (0.111, 0.149, 0.169, 0.202 at 256^2, 702^2, 1024^2,
2048^2) and so the contact fraction: 0.29 / 2.4 %, 0.16 / 1.56 %, 0.14 / 1.30 % at
10 / 100 MPa and 0.104 % at 2048^2, 10 MPa, against the issue's anchors 0.24 / 2.1,
0.14 / 1.4, 0.14 / 1.25 and 0.10 %. Without the roll-off (a pure power law from the
first harmonic) the slope is 8 times smaller and 702^2 at 10 MPa has 1.1 % contact.

Each row prints wall and CPU time (``time.process_time``: the machine is shared, wall
time follows the load), the FFT products of the operator (K p and preconditioner
applications, counted by wrapping the operator's methods; products on the coarse grids
of a coarse-to-fine start count as their size over the row's), the sparse column
updates, the solver's steps, contact fraction, largest pressure and the process's peak
RSS (ru_maxrss, cumulative: a row's value is the peak so far). A single-product
microbenchmark after the rows gives the conversion from products to time on this
machine now.

Run from the repository root (PYTHONPATH=. puts this checkout's roughcli first):

    PYTHONPATH=. python benchmarks/bench_areal.py            # 256^2, 702^2 (free, periodic), 1024^2
    PYTHONPATH=. python benchmarks/bench_areal.py --big      # ... and 2048^2 free, 10 MPa
    PYTHONPATH=. python benchmarks/bench_areal.py --only 702 # one grid size
"""

from __future__ import annotations

import argparse
import os
import resource
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread, as the CLI runs (before numpy)

import numpy as np  # noqa: E402
import scipy.fft  # noqa: E402

from roughcli.contact.areal import ArealOperator  # noqa: E402
from roughcli.solvers.areal import solve_areal  # noqa: E402

SIDE = 0.8  # mm
SQ = 4.5e-4  # mm
E_PRIME = 230769.0  # MPa
HURST = 0.8
ROLLOFF = 20.0  # harmonics of the map side


def self_affine(n, side=SIDE, sq=SQ, hurst=HURST, rolloff=None, seed=0):
    """Heights [mm] of an isotropic self-affine map on an n x n grid (see the docstring)."""
    if rolloff is None:
        rolloff = float(os.environ.get("BENCH_ROLLOFF", ROLLOFF))  # 1: no roll-off
    rng = np.random.default_rng(seed)
    qx = np.fft.rfftfreq(n, d=side / n) * side  # harmonics
    qy = np.fft.fftfreq(n, d=side / n) * side
    q = np.hypot(qy[:, None], qx[None, :])
    amp = np.zeros_like(q)
    qr = np.maximum(q, rolloff)
    amp[q > 0] = qr[q > 0] ** (-(1 + hurst))  # sqrt of C(q) ~ q^-2(1+H)
    z = np.fft.irfft2(np.fft.rfft2(rng.standard_normal((n, n))) * amp, s=(n, n))
    z -= z.mean()
    return z * (sq / z.std())


COUNTS = {"products": 0.0, "columns": 0, "size": 1}


def _count_products():
    """Count K p and preconditioner products (weighted by map size relative to the
    grid of the row, so the coarse levels of a coarse-to-fine start count as fractions)
    and sparse column updates, by wrapping ArealOperator's methods."""
    matvec, precond, columns = (ArealOperator.matvec, ArealOperator.preconditioner,
                                ArealOperator.add_columns)

    def counted(method):
        def wrapper(self, *args, **kwargs):
            COUNTS["products"] += self.size / COUNTS["size"]
            return method(self, *args, **kwargs)
        return wrapper

    def counted_columns(self, u, index, weights):
        if self.size == COUNTS["size"]:
            COUNTS["columns"] += len(index)
        return columns(self, u, index, weights)

    ArealOperator.matvec = counted(matvec)
    ArealOperator.preconditioner = counted(precond)
    ArealOperator.add_columns = counted_columns


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def product_time(n, boundary="free", repeat=10):
    """(wall, CPU) seconds of one K p on an n x n map."""
    op = ArealOperator(n, n, SIDE / n, SIDE / n, E_PRIME, boundary)
    p = np.random.default_rng(1).random((n, n))
    op.matvec(p)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(repeat):
        op.matvec(p)
    return (time.perf_counter() - t0) / repeat, (time.process_time() - c0) / repeat


def main(argv=None) -> int:
    args = _parse(argv)
    with scipy.fft.set_workers(args.workers):
        return _run(args)


def _parse(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--big", action="store_true", help="add the 2048^2 row (10 MPa)")
    parser.add_argument("--only", type=int, default=None, help="only this grid size")
    parser.add_argument("--workers", type=int, default=1,
                        help="scipy.fft threads (scipy.fft.set_workers); default 1")
    return parser.parse_args(argv)


def _run(args) -> int:
    # (grid, mean pressure [MPa], boundary, hardness [MPa] or None); the hardness rows are
    # issue 14's areal cap (ContactMechanics was timed at H = 3 GPa, Tamaas at 6 GPa)
    cases = [(256, 10.0, "free", None), (256, 100.0, "free", None), (702, 10.0, "free", None),
             (702, 100.0, "free", None), (702, 10.0, "periodic", None),
             (702, 100.0, "periodic", None), (702, 100.0, "free", 6000.0),
             (702, 100.0, "free", 3000.0), (1024, 10.0, "free", None),
             (1024, 100.0, "free", None)]
    if args.big:
        cases.append((2048, 10.0, "free", None))
    if args.only:
        cases = [c for c in cases if c[0] == args.only]
    print(f"# load average {os.getloadavg()[0]:.1f}; fft workers {args.workers}")
    _count_products()
    print(f"{'grid':>6} {'pbar':>5} {'boundary':>8} {'H [MPa]':>7} {'wall [s]':>8} {'CPU [s]':>7} "
          f"{'FFTs':>6} {'cols':>6} {'steps':>5} {'contact [%]':>11} {'max p [MPa]':>11} "
          f"{'RSS [MiB]':>9}  status")
    for n, pbar, boundary, hardness in cases:
        z = self_affine(n)
        op = ArealOperator(n, n, SIDE / n, SIDE / n, E_PRIME, boundary)
        COUNTS.update(products=0.0, columns=0, size=op.size)
        c0 = time.process_time()
        sol = solve_areal(op, -z, force=pbar * op.area, hardness=hardness)
        cpu = time.process_time() - c0
        # the post-check's product is counted too (it is part of every solve)
        h = "-" if hardness is None else f"{hardness:.0f}"
        print(f"{n:>6} {pbar:>5.0f} {boundary:>8} {h:>7} {sol.solve_time:>8.2f} {cpu:>7.2f} "
              f"{COUNTS['products']:>6.1f} {COUNTS['columns']:>6} {sol.iterations:>5} "
              f"{100 * sol.contact.mean():>11.3f} {sol.pressure.max():>11.4g} "
              f"{peak_rss_mib():>9.0f}  {sol.message}", flush=True)
        del op, sol, z
    # after the rows, so that the RSS column is the solves' own peak
    print(f"# load average {os.getloadavg()[0]:.1f}; one K p (free, wall / CPU): "
          + ", ".join(f"{n}^2 {w * 1e3:.0f} / {c * 1e3:.0f} ms"
                      for n in sorted({c[0] for c in cases})
                      for w, c in [product_time(n)]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
