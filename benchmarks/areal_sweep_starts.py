"""What would a better start buy the areal sweep? Measured on the liner map, not assumed.

The 12-step areal sweep of ``bench_sweep.py --areal`` (sample_data/liner.h5,
configs/paper-liner.toml, 1 to 100 MPa, log-spaced) is solved warm once, keeping every
step's solution and its frozen-set response q = K_AA^-1 1. Then:

1. The stiffness solve K_AA x = 1 of each step with more than
   ``STIFFNESS_DENSE_MAX`` contact nodes (the PCG path of ``areal_stiffness``: the same
   preconditioner, the same stopping bound |r|^2 / lambda_min <= 1e-10 of k) from four
   starts: zero (what ``areal_stiffness`` does), the previous step's response, the secant
   (p_k - p_k-1) / (delta_k - delta_k-1) and the step's pressure, each non-zero start
   scaled to its best multiple (1'x / x'Kx). Printed: the FFT products of each (the
   start's own product included).
2. The solves of the steps above 10 MPa from the frozen-set prediction (as the sweep
   does) and from the previous step's pressure alone (the plain warm start): iterations,
   and the L2 distance of each start from the answer (relative, after scaling to the
   force).

    python benchmarks/areal_sweep_starts.py
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from roughcli.config import build_config  # noqa: E402
from roughcli.contact.areal import ArealOperator  # noqa: E402
from roughcli.runs.areal_sweep import predict_areal_start, prepare_areal_sweep  # noqa: E402
from roughcli.solvers.areal import (  # noqa: E402
    STIFFNESS_DENSE_MAX,
    STIFFNESS_RTOL,
    areal_stiffness,
    solve_areal,
)

PRESSURES = [float(v) for v in np.geomspace(1.0, 100.0, 12)]


def pcg_products(op, active, start):
    """FFT products (K and preconditioner) of the stiffness PCG from ``start`` (or 0)."""
    index = np.flatnonzero(active)
    m = index.size
    full = np.zeros(op.shape)
    flat = full.ravel()
    count = [0]

    def apply(v, fn):
        count[0] += 1
        full[:] = 0.0
        flat[index] = v
        return fn(full).ravel()[index]

    floor = op.eigenvalue_floor(m)
    if start is None:
        x, r = np.zeros(m), -np.ones(m)
    else:
        x = start.ravel()[index].copy()
        kx = apply(x, op.matvec)  # the start's own product
        best = float(x.sum()) / float(x @ kx)  # the multiple that maximises 2 1'x - x'Kx
        x *= best
        r = kx * best - 1.0
    z = apply(r, op.preconditioner)
    rz = float(r @ z)
    d = -z
    for _ in range(2000):
        kd = apply(d, op.matvec)
        alpha = rz / float(d @ kd)
        x += alpha * d
        r += alpha * kd
        value = float(x.sum()) - float(x @ r)
        if float(r @ r) / floor <= STIFFNESS_RTOL * value:
            return count[0]
        z = apply(r, op.preconditioner)
        rz_new = float(r @ z)
        d = -z + (rz_new / rz) * d
        rz = rz_new
    return math.nan


def main():
    cfg = build_config(ROOT / "configs" / "paper-liner.toml")
    prep = prepare_areal_sweep(ROOT / "sample_data" / "liner.h5", cfg, "load",
                               np.asarray(PRESSURES))
    hm = prep.base.heightmap
    op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus, prep.boundary)
    sols, start = [], None
    for j, p in enumerate(PRESSURES):
        s = solve_areal(op, prep.gap, force=p * op.area, initial_pressure=start)
        assert s.success, s.message
        k, q = areal_stiffness(op, s.contact & ~s.plastic)
        sols.append((s, k, q))
        start = (predict_areal_start(op, s, k, q, "load", PRESSURES[j + 1] * op.area, None)
                 if j + 1 < len(PRESSURES) else None)
    print("1. stiffness PCG, FFT products from each start (K and preconditioner)")
    print(f"{'pbar [MPa]':>10} {'nodes':>6} {'zero':>5} {'prev q':>6} {'secant':>6} "
          f"{'p':>5}")
    for j in range(1, len(PRESSURES)):
        s, _, _ = sols[j]
        prev, _, q_prev = sols[j - 1]
        active = s.contact & ~s.plastic
        if active.sum() <= STIFFNESS_DENSE_MAX:
            continue
        secant = (s.pressure - prev.pressure) / (prev.g0 - s.g0)
        counts = [pcg_products(op, active, x) for x in (None, q_prev, secant, s.pressure)]
        print(f"{PRESSURES[j]:10.2f} {int(active.sum()):6d} " +
              " ".join(f"{c:>5}" if i == 0 or i == 3 else f"{c:>6}"
                       for i, c in enumerate(counts)))
    print("2. solves above 10 MPa: iterations (relative L2 distance of the start)")
    print(f"{'pbar [MPa]':>10} {'prediction':>18} {'previous p':>18}")
    for j in range(6, len(PRESSURES) - 1):
        s, k, q = sols[j]
        force = PRESSURES[j + 1] * op.area
        target = sols[j + 1][0].pressure
        row = []
        for x in (predict_areal_start(op, s, k, q, "load", force, None), s.pressure):
            res = solve_areal(op, prep.gap, force=force, initial_pressure=x)
            assert res.success and np.array_equal(res.contact, sols[j + 1][0].contact)
            scaled = x * (target.sum() / x.sum())
            dist = float(np.linalg.norm(scaled - target) / np.linalg.norm(target))
            row.append(f"{res.iterations:>10d} ({dist:5.3f})")
        print(f"{PRESSURES[j + 1]:10.2f} {row[0]:>18} {row[1]:>18}")
    print(f"load average: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
