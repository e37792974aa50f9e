"""How much faster than cold can any warm start make the areal sweep? A bound, measured.

Issue 22 asks the 12-step 702^2 areal sweep to run 3x faster warm than cold. This script
measures the most that a start can buy with this solver: each step of the sweep of
``bench_sweep.py --areal`` (sample_data/liner.h5, configs/paper-liner.toml, 1 to 100
MPa, log-spaced, load control, free boundary) is solved

- *cold*: from zero (the coarse-to-fine start), as ``sweep --areal`` without warm starts;
- *warm*: from the frozen-set prediction of the previous step (what ``sweep --areal``
  does; the prediction's own FFT product counted with it);
- *oracle*: from the step's own answer, multiplied node by node by (1 + eps N(0, 1)) on its
  exact contact set (eps = ``--noise``, default 1e-3): about eps from it in L2, where the
  frozen-set prediction is 0.08 (``benchmarks/areal_sweep_starts.py`` prints that
  distance for the steps above 10 MPa).

and each step's stiffness K_AA^-1 1 (an output of the sweep, the same for every start) is
timed once. Printed: iterations and CPU seconds per step, the totals with the stiffness,
and the ratios cold / warm and cold / oracle: the second is what a start as close as eps
(with the exact contact set) gives, so a bound for any start no closer than that; a start
closer still gives more (``--noise 1e-6``). The iterations that remain are the
Polonsky-Keer CG tail on the final set and, beside them, the stiffness solve.

    python benchmarks/areal_sweep_bound.py [--noise 1e-3] [--threads 1]

CPU is ``time.process_time`` of this process (FFT threads included); ``--threads`` sets
scipy.fft's workers (the sweep uses every core by default). One run per start and step;
the machine is shared, so the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.fft  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from roughcli.config import build_config  # noqa: E402
from roughcli.contact.areal import ArealOperator  # noqa: E402
from roughcli.runs.areal_sweep import predict_areal_start, prepare_areal_sweep  # noqa: E402
from roughcli.solvers.areal import areal_stiffness, solve_areal  # noqa: E402

PRESSURES = [float(v) for v in np.geomspace(1.0, 100.0, 12)]


def timed(fn, *args, **kwargs):
    start = time.process_time()
    out = fn(*args, **kwargs)
    return out, time.process_time() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", type=float, default=1e-3,
                        help="relative noise of the oracle start on the answer (default 1e-3)")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                        help="scipy.fft workers (default: every core, as the sweep)")
    args = parser.parse_args(argv)
    cfg = build_config(ROOT / "configs" / "paper-liner.toml")
    prep = prepare_areal_sweep(ROOT / "sample_data" / "liner.h5", cfg, "load",
                               np.asarray(PRESSURES))
    hm = prep.base.heightmap
    rng = np.random.default_rng(0)
    rows = []
    with scipy.fft.set_workers(args.threads):
        op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus,
                           prep.boundary)
        start, start_cpu = None, 0.0
        for j, pbar in enumerate(PRESSURES):
            force = pbar * op.area
            cold, cold_cpu = timed(solve_areal, op, prep.gap, force=force)
            assert cold.success, cold.message
            if start is None:  # the first step has no previous one: warm = cold
                warm, warm_cpu = cold, cold_cpu
            else:
                warm, warm_cpu = timed(solve_areal, op, prep.gap, force=force,
                                       initial_pressure=start)
                assert warm.success, warm.message
            noisy = cold.pressure * (1.0 + args.noise * rng.standard_normal(op.shape))
            oracle, oracle_cpu = timed(solve_areal, op, prep.gap, force=force,
                                       initial_pressure=noisy)
            assert oracle.success, oracle.message
            for other in (warm, oracle):  # the same answer from every start
                assert np.array_equal(other.contact, cold.contact)
            (k, q), stiff_cpu = timed(areal_stiffness, op, cold.contact & ~cold.plastic)
            rows.append((pbar, int(cold.contact.sum()), cold.iterations, cold_cpu,
                         warm.iterations, warm_cpu + start_cpu, oracle.iterations,
                         oracle_cpu, stiff_cpu))
            start, start_cpu = None, 0.0
            if j + 1 < len(PRESSURES):
                start, start_cpu = timed(predict_areal_start, op, warm, k, q, "load",
                                         PRESSURES[j + 1] * op.area, None)
    print(f"areal sweep bound: liner 702 x 702, 12 mean pressures 1 to 100 MPa, "
          f"oracle noise {args.noise:g}, {args.threads} FFT thread(s)")
    print(f"{'pbar [MPa]':>10} {'nodes':>6} | {'cold it':>7} {'CPU':>6} | {'warm it':>7} "
          f"{'CPU':>6} | {'oracle it':>9} {'CPU':>6} | {'stiffness CPU':>13}")
    for pbar, nodes, ci, cc, wi, wc, oi, oc, sc in rows:
        print(f"{pbar:10.2f} {nodes:6d} | {ci:7d} {cc:6.2f} | {wi:7d} {wc:6.2f} | {oi:9d} "
              f"{oc:6.2f} | {sc:13.2f}")
    cold, warm, oracle, stiff = (sum(r[i] for r in rows) for i in (3, 5, 7, 8))
    print(f"solves CPU [s]: cold {cold:.2f}, warm {warm:.2f} (prediction included), "
          f"oracle {oracle:.2f}; stiffness {stiff:.2f}")
    print(f"sweep (solves + stiffness): cold / warm = {(cold + stiff) / (warm + stiff):.2f}, "
          f"cold / oracle = {(cold + stiff) / (oracle + stiff):.2f} (the bound); "
          f"solves alone: {cold / warm:.2f} and {cold / oracle:.2f}")
    print(f"load average: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
