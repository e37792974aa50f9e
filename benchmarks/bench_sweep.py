"""Benchmark: a 12-step load sweep over all 702 sections of the sample liner, or of its map.

    python benchmarks/bench_sweep.py [--repeat 1] [--no-cli] [--code /work/main]
    python benchmarks/bench_sweep.py --areal [--repeat 1] [--code /work/main]

Every row runs in a fresh child process of this script (imports outside the timing), so
that ``--code DIR`` can time the roughcli of another checkout (e.g. the previous commit,
/work/main) on the same inputs (this tree's sample_data/liner.h5 and
configs/paper-liner.toml), its runs interleaved with this tree's, repeat by repeat. Each
row gives the median over ``--repeat`` of its wall time and of the CPU time of the child
(``time.process_time``; for the CLI rows the CPU of the CLI process): the machine is
shared, so CPU time and the count of reduced solves (one per active-set update plus one
per stiffness not taken from the last factorisation) are the numbers to compare between
versions; wall time is printed too.

Sections (the default):

- cold: 12 independent ``solve`` runs (``prepare`` once per load, then ``solve_sections``
  on one core), i.e. what a shell loop over ``--load`` pays minus the process starts and
  file writes;
- warm: ``run_sweep`` on one core: the same 12 x 702 solves, each step started from the
  frozen-set prediction of the previous one, plus the frozen-set stiffness of every step
  and the contact-law fits;
- CLI: ``roughcontact sweep ... --all-sections --loads 1:50:log12`` in a fresh process
  with the default workers (a spawn pool over the cores: the row says how many) and with
  ``--workers 1`` (imports, reading, solving, writing the NetCDF).

``--areal``: 12 mean pressures (1 to 100 MPa, log-spaced) on the whole 702 x 702 liner
map, both rows ``run_areal_sweep`` with the same outputs (scalars, the exact frozen-set
stiffness of every step, the contact-law fits, the dataset):

- cold: every step from zero (``predict_areal_start`` replaced by one returning None, so
  each ``solve_areal`` takes its coarse-to-fine start);
- warm: as shipped, each step from the frozen-set prediction from the previous one.

The cold-vs-warm ratio is printed for each tree, and the warm sweep's CPU by part (the
solves, the stiffness, the prediction) with its steps' iterations. Loads 1 to 50 N/mm,
log-spaced (the paper's liner carries 31 to 48 N/mm at g0 = 9e-5 mm).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the CLI sets it

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "liner.h5"
CONFIG = ROOT / "configs" / "paper-liner.toml"
LOADS = [float(v) for v in np.geomspace(1.0, 50.0, 12)]
PRESSURES = [float(v) for v in np.geomspace(1.0, 100.0, 12)]


def config():
    from roughcli.config import build_config

    return build_config(CONFIG, sections__all=True).with_values(sections__positions=None,
                                                                solver__workers=1)


class SolveCounter:
    """Counts the fast backend's reduced solves (Cholesky or PCG) while active."""

    def __enter__(self):
        from roughcli.solvers._fast import FastBackend

        self.count, self._orig = 0, FastBackend._reduced_solve

        def counted(backend, *args, **kwargs):
            self.count += 1
            return self._orig(backend, *args, **kwargs)

        FastBackend._reduced_solve = counted
        return self

    def __exit__(self, *exc):
        from roughcli.solvers._fast import FastBackend

        FastBackend._reduced_solve = self._orig


def _timed(fn):
    """{"wall", "cpu"} of one call of ``fn`` and what it returned (a dict, merged in)."""
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return {"wall": time.perf_counter() - w, "cpu": time.process_time() - c, **out}


# ------------------------------------------------------------------ rows (in the child)
def row_cold():
    from roughcli.runs.pipeline import prepare, solve_sections

    cfg = config()
    with SolveCounter() as counter:
        for load in LOADS:
            prep = prepare(SAMPLE, cfg.with_values(loading__load=load, loading__g0=None))
            sections = solve_sections(prep, workers=1)
            assert all(s.success for s in sections)
    return {"solves": counter.count}


def row_warm():
    from roughcli.runs.sweep import run_sweep

    with SolveCounter() as counter:
        ds = run_sweep(SAMPLE, config(), loads=LOADS)
    assert int((ds["status"].values != 0).sum()) == 0
    return {"solves": counter.count, "sections": ds.sizes["section"],
            "steps": ds.sizes["step"],
            "updates": float(ds["iterations"].values.mean()),
            "kappa": float(np.nanmedian(ds["kappa"].values))}


def _areal(cold: bool):
    """run_areal_sweep on the liner map, warm or with every step started from zero."""
    import roughcli.runs.areal_sweep as sweep_mod
    import roughcli.solvers.areal as areal_mod
    from roughcli.config import build_config

    cfg = build_config(CONFIG)
    prep = sweep_mod.prepare_areal_sweep(SAMPLE, cfg, "load", np.asarray(PRESSURES))
    parts = {"solve_areal": 0.0, "areal_stiffness": 0.0, "predict_areal_start": 0.0}
    steps = []

    def timed_part(mod, name, replacement=None):  # CPU of one piece, summed over steps
        real = getattr(mod, name)
        inner = replacement or real

        def wrapper(*args, **kwargs):
            c = time.process_time()
            out = inner(*args, **kwargs)
            parts[name] += time.process_time() - c
            if name == "solve_areal":
                steps.append(out.iterations)
            return out
        setattr(mod, name, wrapper)
        return real

    reals = [(areal_mod, "solve_areal", timed_part(areal_mod, "solve_areal")),
             (areal_mod, "areal_stiffness", timed_part(areal_mod, "areal_stiffness")),
             (sweep_mod, "predict_areal_start", timed_part(
                 sweep_mod, "predict_areal_start",
                 (lambda *args, **kwargs: None) if cold else None))]
    try:
        out = _timed(lambda: {"ds": sweep_mod.run_areal_sweep(
            SAMPLE, cfg, mean_pressures=PRESSURES, prepared=prep)})
    finally:
        for m, n, real in reals:
            setattr(m, n, real)
    ds = out.pop("ds")
    assert int((ds["status"].values != 0).sum()) == 0
    return {**out, "parts": parts, "iterations": steps, "kappa": float(ds["kappa"]),
            "stiffness": [float(v) for v in ds["stiffness"].values],
            "shape": [int(v) for v in ds.attrs["input_shape"].split(" x ")]}


ROWS = {"cold": row_cold, "warm": row_warm,
        "areal-cold": lambda: _areal(True), "areal-warm": lambda: _areal(False)}


def child(tree: Path, row: str):
    """Run one row with the roughcli of ``tree``; its numbers as JSON on stdout."""
    sys.path.insert(0, str(tree))
    import xarray  # noqa: F401  (imported once, outside the timings)

    import roughcli

    assert Path(roughcli.__file__).resolve().is_relative_to(tree.resolve()), roughcli.__file__
    fn = ROWS[row]
    out = fn() if row.startswith("areal") else _timed(fn)
    print(json.dumps(out))


# ------------------------------------------------------------------ the parent
def run_child(tree: Path, row: str) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", str(tree), row],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"{row} with the code of {tree} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cli(tree: Path, extra=()) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "s.nc"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "roughcli", "sweep", str(SAMPLE),
                               "--config", str(CONFIG), "--all-sections", "--loads",
                               "1:50:log12", "-o", str(out), "-q", *extra],
                              capture_output=True, text=True, cwd=tree)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise SystemExit(f"sweep failed:\n{proc.stderr}")
    return {"wall": wall, "cpu": after.ru_utime + after.ru_stime - before.ru_utime
            - before.ru_stime}


def default_sweep_workers():
    """The processes the CLI's sweep of this benchmark uses by default (this tree)."""
    sys.path.insert(0, str(ROOT))
    from roughcli.config import build_config
    from roughcli.runs.sweep import check_steps, prepare_sweep, sweep_workers

    cfg = build_config(CONFIG, sections__all=True).with_values(sections__positions=None)
    control, steps = check_steps(LOADS, None)
    prep = prepare_sweep(SAMPLE, cfg, control, steps)
    return sweep_workers(prep, steps, prep.config["solver.workers"])


def collect(trees: dict, rows: list, repeat: int) -> dict:
    """{(tree name, row): [result per repeat]}, the trees interleaved run by run."""
    runs = {(name, row): [] for name in trees for row in rows}
    for _ in range(repeat):
        for row in rows:
            for name, tree in trees.items():
                if row == "cli":
                    runs[name, row].append(cli(tree))
                elif row == "cli1":
                    runs[name, row].append(cli(tree, ("--workers", "1")))
                else:
                    runs[name, row].append(run_child(tree, row))
    return runs


def med(results: list, key: str) -> float:
    return statistics.median(r[key] for r in results)


def areal_report(trees: dict, repeat: int):
    runs = collect(trees, ["areal-cold", "areal-warm"], repeat)
    first = runs[next(iter(trees)), "areal-warm"][-1]
    ny, nx = first["shape"]
    print(f"12-step areal sweep, {ny} x {nx} map (sample_data/liner.h5, "
          f"configs/paper-liner.toml, 1 to 100 MPa), median of {repeat}")
    print(f"{'run':<58} {'tree':<12} {'wall [s]':>9} {'CPU [s]':>8}")
    labels = {"areal-cold": "cold: run_areal_sweep, every step from zero",
              "areal-warm": "warm: run_areal_sweep (predicted starts)"}
    for row, label in labels.items():
        for name in trees:
            r = runs[name, row]
            print(f"{label:<58} {name:<12} {med(r, 'wall'):9.2f} {med(r, 'cpu'):8.2f}")
    for name in trees:
        cold, warm = runs[name, "areal-cold"], runs[name, "areal-warm"]
        print(f"{name}: cold / warm = {med(cold, 'wall') / med(warm, 'wall'):.2f} (wall), "
              f"{med(cold, 'cpu') / med(warm, 'cpu'):.2f} (CPU); kappa = "
              f"{warm[-1]['kappa']:.4g}")
        for row in ("areal-cold", "areal-warm"):
            last = runs[name, row][-1]
            print(f"  {row[6:]} CPU by part (last run): "
                  + ", ".join(f"{k} {v:.2f} s" for k, v in last["parts"].items())
                  + f"; iterations {last['iterations']}")
    names = list(trees)
    if len(names) == 2:
        a = np.array(runs[names[0], "areal-warm"][-1]["stiffness"])
        b = np.array(runs[names[1], "areal-warm"][-1]["stiffness"])
        print(f"largest relative stiffness difference between the trees: "
              f"{float(np.max(np.abs(a - b) / b)):.2g}")


def sections_report(trees: dict, repeat: int, with_cli: bool):
    rows = ["cold", "warm"] + (["cli", "cli1"] if with_cli else [])
    runs = collect(trees, rows, repeat)
    warm = runs[next(iter(trees)), "warm"][-1]
    print(f"12-step load sweep, {warm['sections']} sections x {warm['steps']} steps = "
          f"{warm['sections'] * warm['steps']} solves (sample_data/liner.h5, "
          f"configs/paper-liner.toml, 1 to 50 N/mm), median of {repeat}")
    print(f"{'run':<62} {'tree':<12} {'wall [s]':>9} {'CPU [s]':>8} {'reduced solves':>15}")
    labels = {"cold": "cold: 12 independent solves per section, in-process, 1 core",
              "warm": "warm: run_sweep (predicted starts + stiffness), 1 core"}
    if with_cli:
        labels["cli"] = (f"CLI: roughcontact sweep --all-sections, default "
                         f"({default_sweep_workers()} workers)")
        labels["cli1"] = "CLI: the same with --workers 1"
    for row, label in labels.items():
        for name in trees:
            r = runs[name, row]
            solves = f"{int(med(r, 'solves')):15d}" if "solves" in r[0] else f"{'':>15}"
            print(f"{label:<62} {name:<12} {med(r, 'wall'):9.2f} {med(r, 'cpu'):8.2f} {solves}")
    for name in trees:
        cold, w = runs[name, "cold"], runs[name, "warm"]
        print(f"{name}: cold / warm = {med(cold, 'wall') / med(w, 'wall'):.2f} (wall), "
              f"{med(cold, 'cpu') / med(w, 'cpu'):.2f} (CPU), "
              f"{med(cold, 'solves') / med(w, 'solves'):.2f} (reduced solves); set updates "
              f"per step {w[-1]['updates']:.2f}; median kappa {w[-1]['kappa']:.3g}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--no-cli", action="store_true", help="skip the two CLI rows")
    parser.add_argument("--areal", action="store_true", help="only the areal rows")
    parser.add_argument("--code", type=Path, default=None, metavar="DIR",
                        help="also time the roughcli of this checkout (e.g. /work/main, the "
                             "previous commit) on the same inputs, interleaved")
    parser.add_argument("--child", nargs=2, metavar=("TREE", "ROW"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(Path(args.child[0]), args.child[1])
        return
    trees = {"this tree": ROOT}
    if args.code is not None:
        trees[str(args.code)] = args.code.resolve()
    if args.areal:
        areal_report(trees, args.repeat)
    else:
        sections_report(trees, args.repeat, not args.no_cli)
    print(f"load average: {', '.join(f'{v:.1f}' for v in os.getloadavg())} (1, 5, 15 min) "
          f"on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
