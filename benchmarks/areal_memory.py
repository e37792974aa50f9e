"""Peak memory of the areal solve, library and CLI, against ``--memory-budget``'s estimate.

Map: the self-affine map of bench_areal.py (0.8 mm side, steel on steel, flat), mean
pressure 10 MPa, tol 1e-9. Every measurement runs in a fresh process (peak RSS is a
process's high-water mark):

* ``solve``: the library call ``solve_areal`` alone: the peak RSS of that process after
  its high-water mark was reset once the map existed (VmHWM of /proc/self/status), and
  (peak - RSS before the solve) / nodes, the solve's own bytes per node (operator,
  solver, post-check, result);
* ``cli``: ``roughcontact solve MAP.h5 --areal --mean-pressure 10 [--boundary B]
  -o OUT.nc`` on the map written as HDF5, peak RSS by ``/usr/bin/time -f %M``, beside
  :func:`roughcli.runs.areal.memory_estimate` (the number ``--memory-budget`` is checked
  against) and their ratio.

``--code DIR`` runs another checkout's roughcli (e.g. ``/work/main``) for the previous
commit's figures; the default is this checkout.

    python benchmarks/areal_memory.py                        # 1024^2, 2048^2; free, periodic
    python benchmarks/areal_memory.py --sizes 4096 --boundaries free
    python benchmarks/areal_memory.py --code /work/main      # the same on main
    python benchmarks/areal_memory.py --one 512 free         # one library solve, this process
    python benchmarks/areal_memory.py --one 8192 free --progress   # with one line per step
    python benchmarks/areal_memory.py --sweep 1,10,100       # sweep --areal, CLI rows only

``--sweep STEPS`` measures ``roughcontact sweep MAP.h5 --areal --mean-pressures STEPS``
instead of the solve, against the sweep's estimate (``memory_estimate(..., sweep=True)``);
the library column is left out.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def one(n: int, boundary: str, workers: int = 1, progress: bool = False) -> dict:
    """The library solve in this process: peak RSS and the answer's figures.

    ``progress``: one stderr line per Polonsky-Keer step (step, residual / threshold, CPU
    and wall seconds so far), for the long 8192^2 run."""
    import scipy.fft

    sys.path.insert(0, str(HERE))
    from bench_areal import E_PRIME, SIDE, self_affine

    from roughcli.contact.areal import ArealOperator
    from roughcli.solvers.areal import solve_areal

    z = self_affine(n)
    gap = -z
    del z
    # the map's own generation peaks higher than its array: reset the high-water mark
    # (Linux: "5" > /proc/self/clear_refs) so that the peak is the solve's
    Path("/proc/self/clear_refs").write_text("5")
    base = _status_mib("VmRSS")
    t, c = time.perf_counter(), time.process_time()
    with scipy.fft.set_workers(workers):
        op = ArealOperator(n, n, SIDE / n, SIDE / n, E_PRIME, boundary)
        def report(step, max_iter, residual):
            print(f"step {step:4d}  residual/threshold {residual:9.3g}  "
                  f"CPU {time.process_time() - c:8.1f} s  wall {time.perf_counter() - t:8.1f} s",
                  file=sys.stderr, flush=True)

        s = solve_areal(op, gap, force=10.0 * op.area, tol=1e-9,
                        on_iteration=report if progress else None)
    peak = _status_mib("VmHWM")
    return {"n": n, "boundary": boundary, "baseline_mib": base, "peak_mib": peak,
            "b_per_node": (peak - base) * 2**20 / n / n, "wall_s": time.perf_counter() - t,
            "cpu_s": time.process_time() - c, "status": s.status, "message": s.message,
            "iterations": s.iterations, "force": s.force,
            "max_pressure": float(s.pressure.max()),
            "contact_fraction": float(s.contact.mean())}


def _status_mib(key: str) -> float:
    """A field of /proc/self/status (VmRSS: now, VmHWM: the peak) [MiB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no {key} in /proc/self/status")


def write_map(path: Path, n: int) -> None:
    import h5py

    sys.path.insert(0, str(HERE))
    from bench_areal import SIDE, self_affine

    with h5py.File(path, "w") as f:
        ds = f.create_dataset("heights", data=self_affine(n))
        ds.attrs.update(dx=SIDE / n, dy=SIDE / n, length_unit="mm", height_unit="mm")


def _env(code: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code))
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    return env


def cli(code: Path, path: Path, boundary: str, out: Path, sweep: str | None = None,
        extra: tuple = ()) -> dict:
    """Peak RSS [MiB] and times of one CLI areal solve (or sweep) in a fresh process."""
    run = (["solve", str(path), "--areal", "--mean-pressure", "10"] if sweep is None
           else ["sweep", str(path), "--areal", "--mean-pressures", sweep])
    cmd = ["/usr/bin/time", "-f", "%M %e %U %S", sys.executable, "-m", "roughcli", *run,
           *extra, "--boundary", boundary,
           "--memory-budget", "1000000", "-o", str(out), "--overwrite", "-q"]
    proc = subprocess.run(cmd, env=_env(code), capture_output=True, text=True, cwd=code)
    last = proc.stderr.strip().splitlines()[-1].split()
    kib, wall, user, sys_ = int(last[0]), float(last[1]), float(last[2]), float(last[3])
    return {"peak_mib": kib / 1024, "wall_s": wall, "cpu_s": user + sys_,
            "returncode": proc.returncode}


def estimate(code: Path, n: int, boundary: str, sweep: bool = False) -> float:
    prog = (f"from roughcli.runs.areal import memory_estimate; "
            f"print(memory_estimate({n}, {n}, {boundary!r}"
            + (", sweep=True" if sweep else "") + "))")
    out = subprocess.run([sys.executable, "-c", prog], env=_env(code), capture_output=True,
                         text=True, check=True)
    return float(out.stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 2048])
    ap.add_argument("--boundaries", nargs="+", default=["free", "periodic"])
    ap.add_argument("--code", type=Path, default=REPO, help="checkout whose roughcli runs")
    ap.add_argument("--no-cli", action="store_true", help="library solves only")
    ap.add_argument("--workers", type=int, default=1, help="scipy.fft threads (library)")
    ap.add_argument("--progress", action="store_true",
                    help="with --one: print every step to stderr")
    ap.add_argument("--cli-args", default="",
                    help="more options for the CLI rows, e.g. '--config configs/paper-liner.toml'")
    ap.add_argument("--sweep", metavar="STEPS",
                    help="CLI rows of sweep --areal --mean-pressures STEPS instead of solve")
    ap.add_argument("--one", nargs=2, metavar=("N", "BOUNDARY"),
                    help="one library solve in this process, printed as JSON")
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(one(int(args.one[0]), args.one[1], args.workers, args.progress)))
        return 0
    code = args.code.resolve()
    print(f"# roughcli from {code}; load average {os.getloadavg()[0]:.1f}")
    print(f"{'map':>6} {'boundary':>8} | {'solve peak':>10} {'B/node':>6} {'CPU [s]':>7} "
          f"{'steps':>5} | {'CLI peak':>8} {'estimate':>8} {'est/meas':>8} {'CPU [s]':>7}"
          f"  status")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            path = Path(tmp) / f"map{n}.h5"
            if not args.no_cli:
                write_map(path, n)
            for boundary in args.boundaries:
                if args.sweep:  # the CLI sweep only
                    lib = {"message": f"sweep {args.sweep}"}
                    line = f"{n:>5}^2 {boundary:>8} | {'-':>10} {'-':>6} {'-':>7} {'-':>5} |"
                else:
                    proc = subprocess.run([sys.executable, __file__, "--one", str(n), boundary,
                                           "--workers", str(args.workers)], env=_env(code),
                                          capture_output=True, text=True)
                    if proc.returncode:
                        print(proc.stderr)
                        return 1
                    lib = json.loads(proc.stdout.strip().splitlines()[-1])
                    line = (f"{n:>5}^2 {boundary:>8} | {lib['peak_mib']:>7.0f} MiB "
                            f"{lib['b_per_node']:>6.0f} {lib['cpu_s']:>7.1f} "
                            f"{lib['iterations']:>5} |")
                if not args.no_cli:
                    c = cli(code, path, boundary, Path(tmp) / "out.nc", args.sweep,
                            tuple(shlex.split(args.cli_args)))
                    est = estimate(code, n, boundary, sweep=bool(args.sweep))
                    line += (f" {c['peak_mib']:>4.0f} MiB {est:>4.0f} MiB "
                             f"{est / c['peak_mib']:>8.2f} {c['cpu_s']:>7.1f}")
                    ok &= c["returncode"] == 0
                print(f"{line}  {lib['message'] or 'converged'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
