"""Like-for-like anchors: roughcontact, Tamaas and ContactMechanics on the same maps and loads.

One run, the three codes interleaved case by case (the machine is shared: a slow minute
hits every code alike), each timed in wall and CPU seconds (``time.process_time``, which
counts the threads of every code; all run with one thread: OMP/BLAS/FFTW thread
variables are set to 1 before any import). The map is ``bench_areal.py``'s self-affine
map (Hurst 0.8, Sq 0.45 um, roll-off at 40 um, 0.8 mm side, seed 0; rms slope 0.149 at
702^2), steel on steel (E* = E / (2 (1 - nu^2)) = 115 385 MPa, the same number given to
every code in its own convention: roughcontact takes E' = 2 E*, Tamaas E* as ``E`` with
nu = 0, ContactMechanics E* as ``young``), a flat counter-body, load control (mean
pressure x map area). Each case is solved by every code that supports its boundary:

- roughcontact: free (zero-padded Love kernel) and periodic, tol 1e-9 (its default);
- ContactMechanics: ``FreeFFTElasticHalfSpace`` (free, Love kernel) and
  ``PeriodicFFTElasticHalfSpace``, constrained conjugate gradients (Polonsky-Keer), with
  ``pentol = 1e-9 Sq`` (absolute penetration) and ``forcetol = 1e-9`` (its tightest that
  converges in reasonable time here);
- Tamaas: ``PolonskyKeerRey``, periodic only (Tamaas' basic_2d model is periodic; it has
  no free-boundary half-space), tolerance 1e-9 (relative).

Field agreement is against roughcontact on the same boundary: ``dp`` = ||p - p_rc|| /
||p_rc|| (L2 over the map), ``dA`` = (A - A_rc) / A_rc of the contact area, ``dset`` the
share of contact nodes in one set and not the other (symmetric difference over A_rc).

    PYTHONPATH=. python benchmarks/bench_anchors.py             # 702^2 at 10 and 100 MPa
    PYTHONPATH=. python benchmarks/bench_anchors.py --sizes 256 # a quick look

The anchors are the optional ``bench`` extra: ``pip install 'roughcli[bench]'``
(tamaas, ContactMechanics). A code that is not installed gets a row saying so.
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "FFTW_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one thread for every code (before numpy, tamaas)

import numpy as np  # noqa: E402
from bench_areal import SIDE, SQ, self_affine  # noqa: E402

from roughcli.contact.areal import ArealOperator  # noqa: E402
from roughcli.solvers.areal import solve_areal  # noqa: E402

E_STAR = 210000.0 / (2 * (1 - 0.3**2))  # MPa, steel on steel (E' = 2 E* for roughcontact)
TOL = 1e-9


def _roughcontact(z, n, pbar, boundary):
    op = ArealOperator(n, n, SIDE / n, SIDE / n, 2 * E_STAR, boundary)
    sol = solve_areal(op, -z, force=pbar * op.area, tol=TOL)
    return sol.pressure, sol.iterations, sol.message


def _tamaas(z, n, pbar, boundary):
    import tamaas as tm

    if boundary != "periodic":
        return None
    model = tm.ModelFactory.createModel(tm.model_type.basic_2d, [SIDE, SIDE], [n, n])
    tm.set_log_level(tm.LogLevel.warning)  # no per-iteration lines
    model.E, model.nu = E_STAR, 0.0  # Tamaas' E* = E / (1 - nu^2)
    surface = np.ascontiguousarray(z)
    solver = tm.PolonskyKeerRey(model, surface, TOL)
    solver.max_iter = 100000
    solver.solve(pbar)
    return np.array(model.traction, copy=True).reshape(n, n), -1, "done"


def _contactmechanics(z, n, pbar, boundary):
    import ContactMechanics as cm
    from ContactMechanics.Systems import NonSmoothContactSystem
    from SurfaceTopography import Topography

    if boundary == "free":
        substrate = cm.FreeFFTElasticHalfSpace((n, n), E_STAR, (SIDE, SIDE))
        topo = Topography(z, (SIDE, SIDE), periodic=False)
    else:
        substrate = cm.PeriodicFFTElasticHalfSpace((n, n), E_STAR, (SIDE, SIDE))
        topo = Topography(z, (SIDE, SIDE), periodic=True)
    system = NonSmoothContactSystem(substrate=substrate, surface=topo)
    res = system.minimize_proxy(external_force=pbar * SIDE * SIDE, pentol=1e-9 * SQ,
                                forcetol=1e-9, maxiter=100000)
    cell = (SIDE / n) ** 2
    forces = np.asarray(res.jac).reshape(n, n)
    return forces / cell, int(getattr(res, "nit", -1)), "converged" if res.success else "FAILED"


CODES = {"roughcontact": _roughcontact, "Tamaas": _tamaas, "ContactMechanics": _contactmechanics}


def _available(name):
    try:
        if name == "Tamaas":
            import tamaas  # noqa: F401
        elif name == "ContactMechanics":
            import ContactMechanics  # noqa: F401
            import SurfaceTopography  # noqa: F401
    except ImportError as exc:
        return f"not installed ({exc}); pip install 'roughcli[bench]'"
    return ""


def _version(name):
    if name == "roughcontact":
        from roughcli._version import __version__
        return __version__
    from importlib.metadata import version
    return version({"Tamaas": "tamaas", "ContactMechanics": "ContactMechanics"}[name])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[702])
    parser.add_argument("--pressures", type=float, nargs="+", default=[10.0, 100.0])
    parser.add_argument("--boundaries", nargs="+", default=["free", "periodic"])
    args = parser.parse_args(argv)
    missing = {name: _available(name) for name in CODES}
    print(f"# load average {os.getloadavg()[0]:.1f}; E* = {E_STAR:.1f} MPa for every code; "
          + "; ".join(f"{k} {_version(k)}" if not v else f"{k}: {v}"
                      for k, v in missing.items()))
    head = (f"{'grid':>5} {'pbar':>5} {'boundary':>8} {'code':>16} {'wall [s]':>8} "
            f"{'CPU [s]':>7} {'contact [%]':>11} {'dp':>9} {'dA':>9} {'dset':>9}  status")
    print(head)
    turn = 0
    for n in args.sizes:
        z = self_affine(n)
        for pbar in args.pressures:
            for boundary in args.boundaries:
                names = list(CODES)
                order = names[turn % 3:] + names[:turn % 3]  # interleave: rotate who goes first
                turn += 1
                rows = {}
                for name in order:
                    if missing[name]:
                        rows[name] = None
                        continue
                    t0, c0 = time.perf_counter(), time.process_time()
                    out = CODES[name](z, n, pbar, boundary)
                    rows[name] = None if out is None else (
                        time.perf_counter() - t0, time.process_time() - c0, *out)
                ref = rows["roughcontact"]
                for name in names:
                    r = rows[name]
                    label = f"{n:>5} {pbar:>5.0f} {boundary:>8} {name:>16}"
                    if r is None:
                        why = missing[name] or f"no {boundary} boundary in {name}"
                        print(f"{label} {'-':>8} {'-':>7} {'-':>11} {'-':>9} {'-':>9} {'-':>9}  {why}")
                        continue
                    wall, cpu, p, _, message = r
                    area = float(np.mean(p > 0))
                    if ref is not None and name != "roughcontact":
                        pr = ref[2]
                        dp = np.linalg.norm(p - pr) / np.linalg.norm(pr)
                        ar = float(np.mean(pr > 0))
                        da = (area - ar) / ar
                        dset = float(np.sum((p > 0) != (pr > 0))) / float(np.sum(pr > 0))
                        agree = f"{dp:>9.2e} {da:>+9.2e} {dset:>9.2e}"
                    else:
                        agree = f"{'ref':>9} {'ref':>9} {'ref':>9}"
                    force = p.sum() * (SIDE / n) ** 2 / (SIDE * SIDE)
                    print(f"{label} {wall:>8.2f} {cpu:>7.2f} {100 * area:>11.3f} {agree}  "
                          f"{message} (mean p {force:.6g} MPa)", flush=True)
    print(f"# load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
