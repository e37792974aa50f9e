"""--max-iter with --areal: a small limit ends the whole solve, with and without a cap.

The self-affine map of bench_areal.py at 702^2, 100 MPa, free boundary, ``max_iter`` 3
(default) without a hardness and with H = 6000 MPa: status, iterations and CPU. Before
issue 22 the limit applied to Polonsky-Keer alone and the polish then ran without one
(59 CPU s without a cap in the issue's measurement). Run another checkout's code for the
previous commit's figures with PYTHONPATH:

    PYTHONPATH=. python benchmarks/areal_max_iter.py
    PYTHONPATH=/work/main python benchmarks/areal_max_iter.py
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_areal import E_PRIME, SIDE, self_affine  # noqa: E402

from roughcli.contact.areal import ArealOperator  # noqa: E402
from roughcli.solvers.areal import solve_areal  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-iter", type=int, default=3)
    ap.add_argument("--n", type=int, default=702)
    args = ap.parse_args(argv)
    n = args.n
    gap = -self_affine(n)
    op = ArealOperator(n, n, SIDE / n, SIDE / n, E_PRIME)
    for hardness in (None, 6000.0):
        c = time.process_time()
        s = solve_areal(op, gap, force=100.0 * op.area, hardness=hardness,
                        max_iter=args.max_iter)
        print(f"{n}^2 100 MPa H={hardness}: status {s.status}, iterations {s.iterations}, "
              f"CPU {time.process_time() - c:.2f} s: {s.message[:150]}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
