"""Would float32 storage of the areal operator change the answer? Measured, not assumed.

Solves the self-affine map of bench_areal.py (load control, 10 and 100 MPa, tol 1e-9)
with the float64 operator and with the operator's stored arrays (the spectrum's quarter
and the lag kernel, 16 B per node together) rounded to float32 (the relative rounding
2^-24 = 6e-8), and prints the relative differences of the force, the largest pressure
and the contact area, and the largest pressure difference relative to the peak. The
solver's tolerance is 1e-9 of the interference scale: a difference well above it means
the float32 operator is a different K, not the same answer stored smaller.

    python benchmarks/areal_float32.py            # 256^2 and 512^2
    python benchmarks/areal_float32.py --sizes 702
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_areal import E_PRIME, SIDE, self_affine  # noqa: E402

from roughcli.contact.areal import ArealOperator  # noqa: E402
from roughcli.solvers.areal import solve_areal  # noqa: E402


def rounded(op: ArealOperator) -> ArealOperator:
    """The same operator with its spectrum and kernel rounded to float32 (kept as float64
    arrays so that only the stored values change, not the arithmetic)."""
    for name in ("_spectrum", "_kernel"):
        arr = getattr(op, name)
        object.__setattr__(op, name, arr.astype(np.float32).astype(np.float64))
    return op


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    args = ap.parse_args(argv)
    print(f"{'map':>6} {'pbar':>5} | {'force':>9} {'peak p':>9} {'contact':>9} "
          f"{'max|dp|/peak':>12} | nodes in one set only")
    for n in args.sizes:
        gap = -self_affine(n)
        for pbar in (10.0, 100.0):
            ref = solve_areal(ArealOperator(n, n, SIDE / n, SIDE / n, E_PRIME), gap,
                              force=pbar * (SIDE * SIDE), tol=1e-9)
            f32 = solve_areal(rounded(ArealOperator(n, n, SIDE / n, SIDE / n, E_PRIME)),
                              gap, force=pbar * (SIDE * SIDE), tol=1e-9)
            assert ref.success and f32.success, (ref.message, f32.message)
            peak = float(ref.pressure.max())

            def rel(a, b):
                return abs(a - b) / abs(b)

            print(f"{n:>5}^2 {pbar:>5.0f} | {rel(f32.force, ref.force):>9.1e} "
                  f"{rel(float(f32.pressure.max()), peak):>9.1e} "
                  f"{rel(float(f32.contact.mean()), float(ref.contact.mean())):>9.1e} "
                  f"{float(np.max(np.abs(f32.pressure - ref.pressure))) / peak:>12.1e} | "
                  f"{int(np.count_nonzero(f32.contact != ref.contact))}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
