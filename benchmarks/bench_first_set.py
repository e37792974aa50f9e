"""The fast solver's first contact set under displacement control, this tree against another.

    python benchmarks/bench_first_set.py [--code /tmp/wt-head] [--repeat 3]

Cold section solves (no warm start) with the coarse-to-fine start, counted: reduced
solves on all levels, the direct solves' work (sum of |A|^3 / 3, in Mflop), PCG solves,
FFT products, and CPU (the minimum over ``--repeat`` runs; one BLAS thread). Cases:

- the liner: every 7th row of ``sample_data/liner.h5`` (plane-levelled, R = 1000 mm as
  ``configs/paper-liner.toml``) at 0.3, 1 and 3 times its g0 = 9e-5 mm (101 sections);
- synthetic self-affine profiles (Hurst 0.8 and 0.5, RMS 1e-3 mm, L = 1 mm, R = 1000 mm,
  E' = 115 GPa; 20 seeds) of 702, 1024 and 4096 nodes, g0 = -0.3, -1 and -3 RMS;
- short random walks with plateaus (25 of 60, 200 and 450 nodes, h = 2 um, each its own
  g0), elastic and capped at H = 200 MPa (no coarse levels at these sizes: the first set
  is the fine grid's).

``--code DIR`` runs the same cases on the checkout in DIR (e.g. the previous commit,
``git worktree add --detach /tmp/wt-head HEAD~1``) in a child process, and prints both.
Every answer must agree with the other tree's to 1e-9 of the largest force (the start
changes the path, not the answer); the benchmark stops if not.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
E_STAR = 115384.6  # MPa


def _cases():
    import numpy as np

    from roughcli.config import build_config
    from roughcli.runs import pipeline as pl

    # the liner's config without its five section positions (--every replaces them)
    text = (ROOT / "configs" / "paper-liner.toml").read_text()
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "liner.toml"
        config.write_text("\n".join(line for line in text.splitlines()
                                    if not line.startswith("positions")))
        cfg = build_config(config, sections__every=7)
    prep = pl.prepare(ROOT / "sample_data" / "liner.h5", cfg)
    liner = [pl.section_inputs(prep, k)[2] for k in prep.rows]
    for f in (0.3, 1.0, 3.0):
        yield f"liner, {f:g} x g0", liner, prep.g0 * f, prep.heightmap.dx, None
    # short random-walk profiles with plateaus (no coarse levels below 512 nodes), elastic
    # and capped at H = 200 MPa, each with its own g0 (5 to 90 % of the way to the median)
    walk = np.random.default_rng(7)
    for n in (60, 200, 450):
        x = np.linspace(-1.0, 1.0, n)
        gaps, g0s = [], []
        for _ in range(25):
            g = np.cumsum(walk.normal(size=n)) * 1e-4 + walk.uniform(0, 0.05) * x * x
            g = np.round(g, int(walk.integers(4, 7)))
            gaps.append(g)
            g0s.append(-(g.min() + walk.uniform(0.05, 0.9) * (np.median(g) - g.min())))
        for hardness in (None, 200.0):
            label = f"walk, n = {n}" + (", H = 200 MPa" if hardness else "")
            yield label, gaps, g0s, 0.002, hardness
    rng = np.random.default_rng(1)
    for hurst in (0.8, 0.5):
        for n in (702, 1024, 4096):
            h = 1.0 / n
            q = np.fft.rfftfreq(n, h)[1:]
            x = (np.arange(n) - n / 2) * h
            gaps = []
            for _ in range(20):
                spec = np.concatenate([[0], q ** (-0.5 - hurst)
                                       * np.exp(2j * np.pi * rng.random(q.size))])
                z = np.fft.irfft(spec, n)
                z *= 1e-3 / z.std()
                gaps.append(x * x / 2000.0 - z + z.max())
            for f in (0.3, 1.0, 3.0):
                yield f"H = {hurst:g}, n = {n}, g0 = -{f:g} RMS", gaps, -f * 1e-3, h, None


def measure(repeat: int) -> list[dict]:
    """The cases on the roughcli importable here (the tree on sys.path)."""
    from roughcli.contact.kernel import InfluenceOperator
    from roughcli.solvers import _fast, make_solver

    count = {}
    matvec, dense, pcg = _fast._Grid.matvec, _fast._dense_solve, _fast._pcg_solve

    def counted_matvec(self, p):
        count["products"] += 1
        return matvec(self, p)

    def counted_dense(grid, gap, g0, fh, idx):
        count["reduced"] += 1
        count["dense_mflop"] += idx.size ** 3 / 3e6
        return dense(grid, gap, g0, fh, idx)

    def counted_pcg(*args, **kwargs):
        count["pcg"] += 1
        return pcg(*args, **kwargs)

    _fast._Grid.matvec, _fast._dense_solve, _fast._pcg_solve = (
        counted_matvec, counted_dense, counted_pcg)
    rows = []
    for label, gaps, g0, h, hardness in _cases():
        op = InfluenceOperator(gaps[0].size, h, E_STAR, 1.0, "free")
        solver = make_solver(op, "fast", tol=1e-8, max_iter=None, load_control=False,
                             hardness=hardness)
        g0s = g0 if isinstance(g0, list) else [g0] * len(gaps)
        cpu = []
        for _ in range(repeat):
            count.update(products=0, reduced=0, dense_mflop=0.0, pcg=0)
            t = time.process_time()
            forces = [solver(g, g0=g0k).force for g, g0k in zip(gaps, g0s)]
            cpu.append(time.process_time() - t)
        rows.append(dict(case=label, cpu=min(cpu), forces=forces, **count))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--code", type=Path, help="another checkout to compare with")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # the child
    args = parser.parse_args()
    if args.json:
        print(json.dumps(measure(args.repeat)))
        return
    other = None
    if args.code is not None:
        env = dict(os.environ, PYTHONPATH=str(args.code.resolve()))
        out = subprocess.run([sys.executable, __file__, "--json", "--repeat", str(args.repeat)],
                             env=env, capture_output=True, text=True, check=True, cwd=args.code)
        other = json.loads(out.stdout)
    sys.path.insert(0, str(ROOT))
    here = measure(args.repeat)
    head = f"{'case':34s} {'reduced solves':>16s} {'direct Mflop':>14s} {'PCG':>9s} " \
           f"{'FFT products':>14s} {'CPU [s]':>13s}"
    print(head + ("   (other tree / this tree)" if other else ""))
    for i, row in enumerate(here):
        def cell(key, fmt, width):
            mine = format(row[key], fmt)
            if other is None:
                return f"{mine:>{width}s}"
            return f"{format(other[i][key], fmt) + ' / ' + mine:>{width}s}"
        if other is not None:
            ref = max(other[i]["forces"])
            worst = max(abs(a - b) for a, b in zip(row["forces"], other[i]["forces"]))
            if worst > 1e-9 * ref:
                sys.exit(f"{row['case']}: forces differ by {worst:.3g} N/mm between the trees")
        print(f"{row['case']:34s} {cell('reduced', 'd', 16)} {cell('dense_mflop', '.0f', 14)} "
              f"{cell('pcg', 'd', 9)} {cell('products', 'd', 14)} {cell('cpu', '.3f', 13)}")


if __name__ == "__main__":
    main()
