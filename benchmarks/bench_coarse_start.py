"""The fast solver's coarse-to-fine start on the liner's 702 sections (issue 22).

    python benchmarks/bench_coarse_start.py [--repeat 4]
    python benchmarks/bench_coarse_start.py --against-fast OLD_fast.py [--repeat 5]

The map command's sections (``sample_data/liner.h5`` with ``configs/paper-liner.toml``:
N = 702, displacement control g0 = 9e-5 mm) solved in this process, one prepared solver
per run as ``solve`` does, the variants interleaved run by run (the machine is shared: CPU
time is the number to compare). Each variant sets module constants of
``roughcli.solvers._fast`` (restored after): no coarse start (``_MULTILEVEL_MIN`` above
702), only the 351-node level (``_COARSEST`` 400), more levels (``_COARSEST`` 64), and the
coarse levels' stopping fraction ``_COARSE_FEW``. Printed: the median CPU of the 702
solves, the mean set updates per section on each level, and the largest relative force
difference from the first variant (the default).

``--against-fast`` instead compares this tree's solver with another version of
``_fast.py`` (e.g. ``git show HEAD~1:roughcli/solvers/_fast.py > /tmp/old_fast.py``),
swapped in and out of the same process, pair by pair.
"""

from __future__ import annotations

import argparse
import collections
import importlib.util
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import roughcli.solvers._fast as fast  # noqa: E402
from roughcli.config import build_from_options  # noqa: E402
from roughcli.runs import pipeline  # noqa: E402

VARIANTS = {
    "default": {},
    "no coarse start": {"_MULTILEVEL_MIN": 10**9},
    "351 level only (_COARSEST 400)": {"_COARSEST": 400},
    "more levels (_COARSEST 64)": {"_COARSEST": 64},
    "_COARSE_FEW 0.03": {"_COARSE_FEW": 0.03},
    "_COARSE_FEW 0.2": {"_COARSE_FEW": 0.2},
}


def _prepared():
    cfg = build_from_options(ROOT / "configs" / "paper-liner.toml", command="solve",
                             all_sections=True)
    return pipeline.prepare(ROOT / "sample_data" / "liner.h5", cfg)


def _run(prep):
    c = time.process_time()
    sections = pipeline.solve_sections(prep, workers=1)
    return time.process_time() - c, sections


def _max_rel(ref, sections):
    return max(abs(a.force - b.force) / max(abs(a.force), 1e-300)
               for a, b in zip(ref, sections) if a.force > 0)


def variants(prep, repeat):
    counts: collections.Counter = collections.Counter()
    calls: collections.Counter = collections.Counter()
    original = fast.FastBackend._pdas

    def counted(self, grid, *args, **kwargs):
        out = original(self, grid, *args, **kwargs)
        counts[grid.n] += out.updates
        calls[grid.n] += 1
        return out

    fast.FastBackend._pdas = counted
    saved = {k: getattr(fast, k) for v in VARIANTS.values() for k in v}
    cpu = {k: [] for k in VARIANTS}
    per_level, diff = {}, {}
    _, ref = _run(prep)
    try:
        for _ in range(repeat):
            for label, consts in VARIANTS.items():
                for k, v in saved.items():
                    setattr(fast, k, v)
                for k, v in consts.items():
                    setattr(fast, k, v)
                counts.clear()
                calls.clear()
                t, sections = _run(prep)
                cpu[label].append(t)
                per_level[label] = {n: counts[n] / calls[n] for n in sorted(counts, reverse=True)}
                diff[label] = _max_rel(ref, sections)
    finally:
        for k, v in saved.items():
            setattr(fast, k, v)
        fast.FastBackend._pdas = original
    print(f"{'variant':34s} {'CPU [s]':>8s}  set updates per section (level n: mean)   "
          "max rel. force diff")
    for label in VARIANTS:
        levels = ", ".join(f"{n}: {u:.2f}" for n, u in per_level[label].items())
        print(f"{label:34s} {statistics.median(cpu[label]):8.2f}  {levels:40s} "
              f"{diff[label]:.1e}")


def against(prep, path: Path, repeat):
    spec = importlib.util.spec_from_file_location("roughcli.solvers._fast_against", path)
    other = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = other
    spec.loader.exec_module(other)
    mine = fast.FastBackend
    cpu = {"this tree": [], "against": []}
    _, ref = _run(prep)
    try:
        for _ in range(repeat):
            for label, cls in (("against", other.FastBackend), ("this tree", mine)):
                fast.FastBackend = cls  # make_solver imports it from the module per call
                t, sections = _run(prep)
                cpu[label].append(t)
                same_iter = all(a.iterations == b.iterations for a, b in zip(ref, sections))
                print(f"{label:10s} {t:6.2f} s CPU  max rel. force diff "
                      f"{_max_rel(ref, sections):.1e}  same iterations: {same_iter}", flush=True)
    finally:
        fast.FastBackend = mine
    for label, v in cpu.items():
        print(f"{label:10s} median {statistics.median(v):.2f} s CPU")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=4)
    parser.add_argument("--against-fast", type=Path, default=None)
    args = parser.parse_args(argv)
    prep = _prepared()
    if args.against_fast is not None:
        against(prep, args.against_fast, args.repeat)
    else:
        variants(prep, args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
