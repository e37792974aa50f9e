"""Start-up and whole-command times: this tree against another checkout (the previous commit).

    python benchmarks/bench_startup.py [--code /work/main] [--repeat 3] [--no-sweep]
        [--no-areal] [--only help|map|sweep|areal] [--phases-only] [--areal-warm]

Every row is a fresh process (``python -m roughcli ...`` with ``PYTHONPATH`` set to the
tree measured), the two trees interleaved run by run so that both see the same load; each
cell is the median over ``--repeat`` runs of the wall time and of the CPU time (user +
system of the process and of the children it waited for: pool workers count),
after one warm-up run per tree that writes the byte-code cache (an installed package has
its .pyc files; this environment's PYTHONDONTWRITEBYTECODE is dropped for the children).
The machine is shared by other jobs: wall time follows the load (printed); with both
cores busy elsewhere, the map command's two workers find no free core and cost ~0.25 s
of CPU more than one process (fork, pickling, the pool's threads).

- ``--help``: interpreter, typer and the CLI's own modules (no numerics);
- the map command: ``solve sample_data/liner.h5 --config configs/paper-liner.toml
  --all-sections -q`` (702 sections, no fields, the NetCDF written);
- the 12-step section sweep: ``sweep ... --all-sections --loads 1:50:log12 -q`` (12 x 702
  solves, the default workers);
- the areal command: ``solve ... --areal --mean-pressure 10 --fields`` on the 702 x 702
  map, with the areal solve's own wall time (``solve_time`` of the file) and the rest of
  the process's wall time beside it (issue 22: under 20 % of the solve).

Then, for this tree, where the map command's time goes, phase by phase in one process
(the same calls as ``solve``): the CLI import, numpy, the pipeline's modules, reading and
form removal, the solver's modules (scipy's LAPACK) and K, the 702 solves on forked
workers while this process imports what the file needs (xarray, pandas, h5netcdf; the
in-process solve of the same sections is timed first, for reference), the result
dataset (no dask.array import: ``roughcli/results/lazy_dask.py``) and the NetCDF write.
``python /work/main/benchmarks/bench_startup.py --phases-only`` prints the previous
commit's phases (serial, with xarray's dask.array import as its own row).

Where the map command's time went, before (main at 319ef39, ``python
/work/main/benchmarks/bench_startup.py --phases-only``) and after (this tree,
``--phases-only``), both at load average 1.0, after the interpreter start [s]:

    phase                                   before (wall = CPU)   after wall   after CPU
    CLI import, numpy, pipeline modules            0.14             0.16        0.16
    scipy (fft + linalg; after: LAPACK) and K      0.24             0.14        0.14
    read + level + form                            0.19             0.19        0.19
    the 702 solves                                 1.23             0.98        1.23 workers
      (2 forked workers; xarray, pandas,                                        + 0.60 parent
       h5netcdf imported beside them)
    xarray + pandas import                         0.29             (beside)    (in the 0.60)
    xarray's first Variable (dask.array)           0.31             0           0
    result dataset + NetCDF write                  0.08             0.07        0.07
    total                                          2.48             1.53        2.39

The whole command (``--only map --repeat 5``, load 1.0): 2.14 s wall, 3.03 s CPU against
3.09 s and 3.09 s at that stop; at the next (the console script's exit without teardown,
no dask import; load 1.3): 2.06 s and 3.00 s against 2.53 s and 3.50 s; at the one after
(the summit start, tasks of 32 sections; ``--repeat 9``, load 1.6): 1.72 s and 2.45 s
against 1.93 s and 2.87 s (README "Speed" has all four paired runs). The rest of its
wall time beyond the phases: ~0.05 s starting Python and ~0.15 s typer (the 0.33 to
0.40 s of interpreter teardown after the command returned is skipped now; README "Speed").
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

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "liner.h5"
CONFIG = ROOT / "configs" / "paper-liner.toml"


# Byte-code as an installed package has it (pip writes .pyc files): this environment sets
# PYTHONDONTWRITEBYTECODE, so without this every fresh process recompiled the package's
# modules from source (~0.08 s CPU of --help). The cache lives outside both trees.
_PYCACHE = Path(tempfile.gettempdir()) / f"roughcontact-bench-pycache-{os.getuid()}"


def _env(tree: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONPYCACHEPREFIX": str(_PYCACHE)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _timed(tree: Path, args: list[str]) -> tuple[float, float]:
    env = _env(tree)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "roughcli", *args], env=env, cwd=tree,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"{tree}: roughcontact {' '.join(args)} exited {r.returncode}: "
                         f"{r.stderr.strip()[-400:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _commands(out: Path):
    common = [str(SAMPLE), "--config", str(CONFIG), "--all-sections", "-q"]
    return {
        "--help": ["--help"],
        "map command (solve, 702 sections)": ["solve", *common, "-o", str(out / "m.nc"),
                                              "--overwrite"],
        "12-step sweep (12 x 702)": ["sweep", *common, "--loads", "1:50:log12",
                                     "-o", str(out / "s.nc"), "--overwrite"],
        AREAL: ["solve", str(SAMPLE), "--config", str(CONFIG), "--areal", "--mean-pressure",
                "10", "--fields", "-q", "-o", str(out / "a.nc"), "--overwrite"],
    }


AREAL = "areal command (702 x 702, --fields)"


def _solve_time(path: Path) -> float:
    """The areal solve's own wall time, as the result file records it [s]."""
    import h5py

    with h5py.File(path, "r") as f:
        return float(f["solve_time"][()])


def _phases():
    """(label, wall, CPU) of the map command's phases, in this process, this tree.

    The same calls as ``solve``: after reading, the sections go to forked workers while
    this process imports what the result file needs (``import_writer``), so that row is
    the solve and those imports together; the in-process solve of the same sections is
    timed first, for reference (it is not part of the command's total).
    """
    out = []
    c0, w0 = time.process_time(), time.perf_counter()

    def mark(label, counted=True):
        nonlocal c0, w0
        c, w = time.process_time(), time.perf_counter()
        out.append((label, w - w0, c - c0, counted))
        c0, w0 = c, w

    import roughcli.cli  # noqa: F401
    from roughcli.config import build_from_options
    mark("CLI import (typer, the commands)")
    import numpy  # noqa: F401
    mark("numpy")
    from roughcli.runs import pipeline
    mark("roughcli pipeline modules")
    cfg = build_from_options(CONFIG, command="solve", all_sections=True)
    prep = pipeline.prepare(SAMPLE, cfg)
    mark("read + level + form (prepare)")
    pipeline.build_solver(prep)
    mark("the solver's modules (scipy's LAPACK) and K")
    from roughcli.runs.executors import fork_is_safe
    workers = pipeline.section_workers(prep, None, fork=fork_is_safe())
    pipeline.solve_sections(prep, workers=1)
    mark(f"(reference: the {prep.rows.size} solves in this process)", counted=False)
    from roughcli.io.output import import_writer
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    sections = pipeline.solve_sections(prep, workers=workers, meanwhile=import_writer)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    mark(f"solve {len(sections)} sections on {workers} forked workers; meanwhile import "
         "xarray, pandas, h5netcdf (this process's CPU)")
    child_cpu = (after.ru_utime - children.ru_utime) + (after.ru_stime - children.ru_stime)
    out.append(("   ... the workers' CPU", 0.0, child_cpu, True))
    from roughcli.contact.gap import section_x
    from roughcli.results.sections import to_dataset
    ds = to_dataset(sections, section_x(prep.heightmap.nx, prep.heightmap.dx),
                    pipeline.run_attrs(prep, "bench"))
    mark("result dataset (xarray, no dask.array import)")
    from roughcli.io.output import write_netcdf
    with tempfile.TemporaryDirectory() as tmp:
        write_netcdf(ds, Path(tmp) / "m.nc", overwrite=True)
    mark("NetCDF write (h5netcdf)")
    import sys as _sys
    out.append((f"   (dask.array imported: {'dask.array' in _sys.modules})", 0.0, 0.0, False))
    return out


def _areal_warm() -> None:
    """The areal command twice in this process: the second run's wall time beside its
    solve_time is what the command costs outside the solve once everything is imported
    (reading, the form pass, the compared sections, the result and the write)."""
    import xarray as xr

    from roughcli.cli import main as cli_main

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "a.nc"
        args = ["roughcontact", "solve", str(SAMPLE), "--config", str(CONFIG), "--areal",
                "--mean-pressure", "10", "--fields", "-q", "-o", str(out), "--overwrite"]
        for run in ("first (imports included)", "second (warm)"):
            sys.argv = list(args)
            start = time.perf_counter()
            try:
                cli_main()
            except SystemExit as exc:
                if exc.code:
                    raise
            wall = time.perf_counter() - start
            with xr.open_dataset(out, engine="h5netcdf") as ds:
                solve = float(ds["solve_time"])
            print(f"areal command, {run:26s} wall {wall:.2f} s, solve {solve:.2f} s, "
                  f"outside {wall - solve:.2f} s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--code", "--against", dest="code", type=Path,
                        default=Path("/work/main"),
                        help="the other checkout, printed as 'previous' (default /work/main, "
                             "the previous commit)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-sweep", action="store_true")
    parser.add_argument("--no-areal", action="store_true")
    parser.add_argument("--only", choices=["help", "map", "sweep", "areal"],
                        help="one command only (and no phases)")
    parser.add_argument("--phases-only", action="store_true")
    parser.add_argument("--areal-warm", action="store_true",
                        help="the areal command twice in one process (its outside, warm)")
    args = parser.parse_args(argv)
    if args.areal_warm:
        _areal_warm()
        return 0
    if args.phases_only:
        _print_phases()
        return 0
    trees = {"this tree": ROOT, "previous": args.code.resolve()}
    print(f"# load average {os.getloadavg()[0]:.1f}; median of {args.repeat}; "
          f"previous = {trees['previous']}")
    print(f"{'command':36s} {'tree':>10s} {'wall [s]':>9s} {'CPU [s]':>8s}")
    areal_rows = []
    with tempfile.TemporaryDirectory() as tmp:
        commands = _commands(Path(tmp))
        keys = {"help": "--help", "map": "map command (solve, 702 sections)",
                "sweep": "12-step sweep (12 x 702)", "areal": AREAL}
        if args.only:
            commands = {keys[args.only]: commands[keys[args.only]]}
        if args.no_sweep:
            commands.pop(keys["sweep"], None)
        if args.no_areal:
            commands.pop(AREAL, None)
        for label, cmd in commands.items():
            times = {k: [] for k in trees}
            solves = {k: [] for k in trees}
            for tree in trees.values():  # warm-up: writes the byte-code cache
                _timed(tree, cmd)
            for _ in range(args.repeat):
                for k, tree in trees.items():  # interleaved
                    times[k].append(_timed(tree, cmd))
                    if label == AREAL:
                        solves[k].append(_solve_time(Path(cmd[-2])))
            for k in trees:
                wall = statistics.median(t[0] for t in times[k])
                cpu = statistics.median(t[1] for t in times[k])
                print(f"{label:36s} {k:>10s} {wall:>9.2f} {cpu:>8.2f}", flush=True)
                if label == AREAL:
                    # per run: the process's wall time minus the solve's (its solve_time)
                    outside = [t[0] - st for t, st in zip(times[k], solves[k], strict=True)]
                    areal_rows.append((k, statistics.median(solves[k]),
                                       statistics.median(outside),
                                       statistics.median(o / st for o, st in
                                                         zip(outside, solves[k], strict=True))))
    if areal_rows:
        print(f"\n{'areal command':36s} {'tree':>10s} {'solve [s]':>9s} {'outside':>8s} "
              f"{'outside/solve':>13s}")
        for k, solve, outside, share in areal_rows:
            print(f"{'  (wall; solve = its solve_time)':36s} {k:>10s} {solve:>9.2f} "
                  f"{outside:>8.2f} {share:>12.0%}")
    print(f"# load average {os.getloadavg()[0]:.1f}")
    if not args.only:
        _print_phases()
    return 0


def _print_phases():
    env = _env(ROOT)
    r = subprocess.run([sys.executable, __file__, "--phases-child"], env=env, text=True,
                       capture_output=True)
    if r.returncode != 0:
        raise SystemExit(r.stderr)
    print(r.stdout, end="")


if __name__ == "__main__":
    if sys.argv[1:] == ["--phases-child"]:
        sys.path.insert(0, str(ROOT))
        rows = _phases()
        total_w = sum(r[1] for r in rows if r[3])
        total_c = sum(r[2] for r in rows if r[3])
        print(f"\nthe map command, phase by phase (this tree, one process and its workers; "
              f"load average {os.getloadavg()[0]:.1f})")
        print(f"{'phase':86s} {'wall [s]':>9s} {'CPU [s]':>8s} {'CPU %':>6s}")
        for label, w, c, counted in rows:
            share = f"{100 * c / total_c:>5.0f}%" if counted else ""
            print(f"{label:86s} {w:>9.3f} {c:>8.3f} {share:>6s}")
        print(f"{'total (after the interpreter start; CPU with the workers)':86s} "
              f"{total_w:>9.3f} {total_c:>8.3f}")
        raise SystemExit(0)
    raise SystemExit(main())
