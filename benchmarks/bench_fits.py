"""The contact-law fits of a section sweep: this tree's ``fit_power_law`` against another's.

The points are those of the 12-step sweep of ``bench_sweep.py`` (all 702 sections of
sample_data/liner.h5, configs/paper-liner.toml, 1 to 50 N/mm), solved once with this
tree. Each section's power law p_c = A (Omega - h/sigma)^z is then fitted by this tree's
``roughcli.lubrication.laws.fit_power_law`` and by the one in ``--code DIR``
(roughcli/lubrication/laws.py of that checkout, e.g. /work/main, the previous commit),
alternately, ``--repeat`` times; printed: the CPU time of the 702 fits (median), and the
largest relative differences of the residual, Omega, z and A between the two.

    python benchmarks/bench_fits.py --code /work/main
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
LOADS = [float(v) for v in np.geomspace(1.0, 50.0, 12)]


def laws_of(tree: Path):
    """The laws module of ``tree``, loaded from its file."""
    path = tree / "roughcli" / "lubrication" / "laws.py"
    spec = importlib.util.spec_from_file_location(f"laws_{abs(hash(str(tree)))}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--code", type=Path, default=Path("/work/main"), metavar="DIR")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    from roughcli.config import build_config
    from roughcli.runs.sweep import run_sweep

    cfg = build_config(ROOT / "configs" / "paper-liner.toml", sections__all=True).with_values(
        sections__positions=None, solver__workers=1)
    ds = run_sweep(ROOT / "sample_data" / "liner.h5", cfg, loads=LOADS)
    length = float(ds.attrs["section_length_mm"])
    h, a = ds["mean_gap"].values, ds["contact_fraction"].values
    p = ds["force"].values / length
    sigma = ds["sigma"].values
    trees = {"this tree": laws_of(ROOT), str(args.code): laws_of(args.code.resolve())}
    points = {name: [mod.law_points(h[i], p[i], a[i], sigma[i]) for i in range(sigma.size)]
              for name, mod in trees.items()}
    times = {name: [] for name in trees}
    fits = {}
    for _ in range(args.repeat):
        for name, mod in trees.items():
            c = time.process_time()
            fits[name] = [mod.fit_power_law(pts) for pts in points[name]]
            times[name].append(time.process_time() - c)
    print(f"power-law fits of {sigma.size} sections (12 steps each), CPU median of "
          f"{args.repeat}")
    for name in trees:
        print(f"  {name:<14} {statistics.median(times[name]):6.2f} s")
    mine, other = (np.array([[f.residual, f.omega, f.z, f.A] for f in fits[n]])
                   for n in trees)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(mine - other) / np.abs(other)
    print("largest relative difference: " + ", ".join(
        f"{k} {float(np.nanmax(rel[:, i])):.2g}" for i, k in enumerate(
            ("residual", "Omega", "z", "A"))))
    print(f"residual this tree <= the other's (1 + 1e-12) on "
          f"{float(np.mean(mine[:, 0] <= other[:, 0] * (1 + 1e-12))) * 100:.1f} % of the "
          f"sections")
    print(f"load average: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
