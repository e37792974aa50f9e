"""Benchmark: a 12-step load sweep over all 702 sections of the sample liner.

    python benchmarks/bench_sweep.py [--repeat 1] [--no-cli]

Rows (the median of ``--repeat`` runs), each with its wall time and the CPU time of
this process (``time.process_time``; for the CLI rows the CPU of the child processes):
the machine is shared, so CPU time and the count of reduced solves (one per active-set
update plus one per stiffness not taken from the last factorisation) are the numbers
to compare between versions; wall time is printed too.

- cold: 12 independent ``solve`` runs in this process (``prepare`` once per load, then
  ``solve_sections`` on one core), i.e. what a shell loop over ``--load`` pays minus the
  process starts and file writes;
- warm: ``run_sweep`` in this process on one core: the same 12 x 702 solves, each step
  started from the frozen-set prediction of the previous one, plus the frozen-set
  stiffness of every step;
- CLI: ``roughcontact sweep ... --all-sections --loads 1:50:log12`` in a fresh process
  with the default workers (a spawn pool over the cores: the row says how many) and with
  ``--workers 1`` (imports, reading, solving, writing the NetCDF).

With ``--areal`` only the areal rows run: 12 mean pressures (1 to 100 MPa, log-spaced) on
the whole 702 x 702 liner map, 12 cold ``solve_areal`` calls (coarse-to-fine start each)
against ``run_areal_sweep`` (warm starts, plus the frozen-set stiffness of every step).

The cold-vs-warm ratio is printed. Loads 1 to 50 N/mm, log-spaced (the paper's liner
carries 31 to 48 N/mm at g0 = 9e-5 mm).
"""

from __future__ import annotations

import argparse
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
sys.path.insert(0, str(ROOT))  # measure this tree's roughcli, not an installed copy
SAMPLE = ROOT / "sample_data" / "liner.h5"
CONFIG = ROOT / "configs" / "paper-liner.toml"
LOADS = [float(v) for v in np.geomspace(1.0, 50.0, 12)]


def exe():
    """``python -m roughcli`` run in ROOT: the code of this tree, not an installed copy."""
    return [sys.executable, "-m", "roughcli"]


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


def _timed(fn, repeat):
    """(median wall [s], median CPU [s], last result) of ``repeat`` calls."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), out


def cold(repeat):
    from roughcli.runs.pipeline import prepare, solve_sections

    cfg = config()

    def once():
        with SolveCounter() as counter:
            for load in LOADS:
                prep = prepare(SAMPLE, cfg.with_values(loading__load=load, loading__g0=None))
                sections = solve_sections(prep, workers=1)
                assert all(s.success for s in sections)
        return counter.count

    return _timed(once, repeat)


def warm(repeat):
    from roughcli.runs.sweep import run_sweep

    cfg = config()

    def once():
        with SolveCounter() as counter:
            ds = run_sweep(SAMPLE, cfg, loads=LOADS)
        assert int((ds["status"].values != 0).sum()) == 0
        return counter.count, ds

    return _timed(once, repeat)


def cli(repeat, extra=()):
    walls, cpus = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            out = Path(tmp) / f"s{i}.nc"
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            proc = subprocess.run([*exe(), "sweep", str(SAMPLE), "--config", str(CONFIG),
                                   "--all-sections", "--loads", "1:50:log12", "-o", str(out),
                                   "-q", *extra], capture_output=True, text=True, cwd=ROOT)
            walls.append(time.perf_counter() - start)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            if proc.returncode != 0:
                raise SystemExit(f"sweep failed:\n{proc.stderr}")
    return statistics.median(walls), statistics.median(cpus)


def default_sweep_workers():
    """The processes the CLI's sweep of this benchmark uses by default."""
    from roughcli.config import build_config
    from roughcli.runs.sweep import check_steps, prepare_sweep, sweep_workers

    cfg = build_config(CONFIG, sections__all=True).with_values(sections__positions=None)
    control, steps = check_steps(LOADS, None)
    prep = prepare_sweep(SAMPLE, cfg, control, steps)
    return sweep_workers(prep, steps, prep.config["solver.workers"])


PRESSURES = [float(v) for v in np.geomspace(1.0, 100.0, 12)]


def areal_rows(repeat):
    """Cold (12 independent solve_areal) against warm (run_areal_sweep) on the liner map."""
    from roughcli.config import build_config
    from roughcli.contact.areal import ArealOperator
    from roughcli.runs.areal_sweep import prepare_areal_sweep, run_areal_sweep
    from roughcli.solvers.areal import solve_areal

    cfg = build_config(CONFIG)
    prep = prepare_areal_sweep(SAMPLE, cfg, "load", np.asarray(PRESSURES))
    hm = prep.base.heightmap
    op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus, prep.boundary)

    def cold_once():
        return [solve_areal(op, prep.gap, force=p * op.area).success for p in PRESSURES]

    t_cold, c_cold, ok = _timed(cold_once, repeat)
    assert all(ok)
    import roughcli.runs.areal_sweep as sweep_mod
    import roughcli.solvers.areal as areal_mod

    parts = {"solve_areal": 0.0, "areal_stiffness": 0.0, "predict_areal_start": 0.0}
    steps = []

    def timed_part(mod, name):  # CPU of one piece of the warm sweep, summed over steps
        real = getattr(mod, name)

        def wrapper(*args, **kwargs):
            c = time.process_time()
            out = real(*args, **kwargs)
            parts[name] += time.process_time() - c
            if name == "solve_areal":
                steps.append(out.iterations)
            return out
        setattr(mod, name, wrapper)
        return real

    reals = [(m, n, timed_part(m, n)) for m, n in ((areal_mod, "solve_areal"),
                                                   (areal_mod, "areal_stiffness"),
                                                   (sweep_mod, "predict_areal_start"))]
    try:
        t_warm, c_warm, ds = _timed(lambda: run_areal_sweep(
            SAMPLE, cfg, mean_pressures=PRESSURES, prepared=prep), repeat)
    finally:
        for m, n, real in reals:
            setattr(m, n, real)
    assert int((ds["status"].values != 0).sum()) == 0
    print(f"12-step areal sweep, {hm.ny} x {hm.nx} map (sample_data/liner.h5, "
          f"configs/paper-liner.toml, 1 to 100 MPa)")
    print(f"{'run':<62} {'wall [s]':>9} {'CPU [s]':>8}")
    print(f"{'cold: 12 independent solve_areal, in-process':<62} {t_cold:9.2f} {c_cold:8.2f}")
    print(f"{'warm: run_areal_sweep (warm starts + stiffness), in-process':<62} "
          f"{t_warm:9.2f} {c_warm:8.2f}")
    print(f"cold / warm = {t_cold / t_warm:.2f} (wall), {c_cold / c_warm:.2f} (CPU); "
          f"kappa = {float(ds['kappa']):.3g}")
    print("warm sweep's CPU by part (summed over the steps and repeats): "
          + ", ".join(f"{k} {v:.2f} s" for k, v in parts.items()))
    print(f"warm steps' iterations: {steps[:len(PRESSURES)]}")
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--no-cli", action="store_true", help="skip the two CLI rows")
    parser.add_argument("--areal", action="store_true", help="only the areal rows")
    args = parser.parse_args()
    import xarray  # noqa: F401  (imported once, outside the timings)

    if args.areal:
        areal_rows(args.repeat)
        return

    t_cold, c_cold, n_cold = cold(args.repeat)
    t_warm, c_warm, (n_warm, ds) = warm(args.repeat)
    solves = ds.sizes["section"] * ds.sizes["step"]
    print(f"12-step load sweep, {ds.sizes['section']} sections x {ds.sizes['step']} steps "
          f"= {solves} solves (sample_data/liner.h5, configs/paper-liner.toml, 1 to 50 N/mm)")
    print(f"{'run':<62} {'wall [s]':>9} {'CPU [s]':>8} {'reduced solves':>15}")
    print(f"{'cold: 12 independent solves per section, in-process, 1 core':<62} "
          f"{t_cold:9.2f} {c_cold:8.2f} {n_cold:15d}")
    print(f"{'warm: run_sweep (predicted starts + stiffness), in-process, 1 core':<62} "
          f"{t_warm:9.2f} {c_warm:8.2f} {n_warm:15d}")
    if not args.no_cli:
        workers = default_sweep_workers()
        t_cli, c_cli = cli(args.repeat)
        t_one, c_one = cli(args.repeat, ("--workers", "1"))
        print(f"{f'CLI: roughcontact sweep --all-sections, default ({workers} workers)':<62} "
              f"{t_cli:9.2f} {c_cli:8.2f} {'':>15}")
        print(f"{'CLI: the same with --workers 1':<62} {t_one:9.2f} {c_one:8.2f} {'':>15}")
    print(f"cold / warm = {t_cold / t_warm:.2f} (wall), {c_cold / c_warm:.2f} (CPU), "
          f"{n_cold / n_warm:.2f} (reduced solves)")
    print(f"set updates per step: {float(ds['iterations'].values.mean()):.2f} (warm sweep, "
          f"finest grid)")
    print(f"median kappa over the sections: {float(np.nanmedian(ds['kappa'].values)):.3g}")
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
