"""Flow-factor benchmark (SPEC Sec. 13): one 702 x 702 step and a 12-step areal sweep.

On sample_data/liner.h5 (702 x 702, 0.8 mm, Sq 0.45 um), steel on steel, flat counter-body,
free boundary, --form plane:

1. one step at 20 MPa solved by the areal solver, then the flow factors of its solved gap
   (phi_x, phi_y and phi_s) with method="direct" (the default: one nested-dissection
   Cholesky of the grid's interior for the three problems, see
   roughcli/lubrication/nested.py), and with --amg also method="amg" (pyamg Ruge-Stueben
   AMG + CG, three solves) and the largest relative difference of the two;
   with --superlu also scipy's SuperLU on the phi_x problem's matrix pre-permuted by a
   geometric nested-dissection ordering of the grid (permc_spec="NATURAL"; SuperLU's own
   orderings fill far more), one factorisation and solve, the alternative that needs no
   code of ours beyond the ordering (the three problems would take three of them);
2. ``run_areal_sweep`` over 12 mean pressures 1-200 MPa (log-spaced) with flow.factors on,
   wall and CPU seconds of the whole sweep; also without flow factors, for the difference.

Each line prints wall and CPU time (``time.process_time``: the machine is shared, wall
time follows the load) and the process's peak RSS so far (ru_maxrss). Goals (issue 21):
one step's flow factors < 5 s, the 12-step sweep with flow factors < 2 min.

Run from the repository root (PYTHONPATH=. puts this checkout's roughcli first):

    PYTHONPATH=. nice -n 5 python benchmarks/bench_flow.py
    PYTHONPATH=. nice -n 5 python benchmarks/bench_flow.py --no-sweep   # step only
    PYTHONPATH=. nice -n 5 python benchmarks/bench_flow.py --amg        # + AMG-CG
    PYTHONPATH=. nice -n 5 python benchmarks/bench_flow.py --superlu --no-sweep
        # + one SuperLU factorisation of the phi_x matrix, nested-dissection ordered
    PYTHONPATH=. nice -n 5 python benchmarks/bench_flow.py --amg --crop 350 --no-sweep
        # both methods on the first 350 x 350 cells of the 702 x 702 step's solved gap
"""

from __future__ import annotations

import argparse
import os
import resource
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread, as the CLI runs (before numpy)

import numpy as np  # noqa: E402

from roughcli.config import build_config  # noqa: E402
from roughcli.lubrication.flow import flow_factors, solved_gap  # noqa: E402
from roughcli.results.flow import surface_sigma  # noqa: E402

LINER = "sample_data/liner.h5"


def _rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _timed(fn, *args, **kwargs):
    w, c = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - w, time.process_time() - c


def _nd_order(ny, nx, leaf=16):
    """Geometric nested dissection of an (ny, nx) grid periodic in y: halves first, then
    the separating row or column; the two wrap rows (0 and ny/2) last."""
    idx = np.arange(ny * nx).reshape(ny, nx)
    out = []

    def box(r0, r1, c0, c1):
        h, w = r1 - r0, c1 - c0
        if h <= 0 or w <= 0:
            return
        if h * w <= leaf:
            out.append(idx[r0:r1, c0:c1].ravel())
        elif h >= w:
            m = r0 + h // 2
            box(r0, m, c0, c1)
            box(m + 1, r1, c0, c1)
            out.append(idx[m, c0:c1])
        else:
            m = c0 + w // 2
            box(r0, r1, c0, m)
            box(r0, r1, m + 1, c1)
            out.append(idx[r0:r1, m])

    m = ny // 2
    box(1, m, 0, nx)
    box(m + 1, ny, 0, nx)
    out += [idx[0], idx[m]]
    return np.concatenate(out)


def _superlu_phi_x(g, dx, dy):
    """phi_x by SuperLU on the nested-dissection-ordered matrix (all open cells joined to
    the inlet and outlet; the liner's solved gap at 20 MPa has no islands to drop)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    from scipy.sparse.linalg import splu

    g = g / g.mean()
    ny, nx = g.shape

    def harmonic(a, b):
        c = a**3 * b**3
        s = a**3 + b**3
        return np.divide(2 * c, s, out=np.zeros_like(s), where=s > 0)

    kx = harmonic(g[:, :-1], g[:, 1:]) * (dy / dx)             # faces (j, i+1/2)
    ky = harmonic(g, np.roll(g, -1, axis=0)) * (dx / dy)       # faces (j+1/2, i), periodic
    idx = np.arange(ny * nx).reshape(ny, nx)
    a = np.concatenate([idx[:, :-1].ravel(), idx.ravel()])
    b = np.concatenate([idx[:, 1:].ravel(), np.roll(idx, -1, axis=0).ravel()])
    w = np.concatenate([kx.ravel(), ky.ravel()])
    keep = w > 0
    upper = sp.coo_matrix((w[keep], (a[keep], b[keep])), shape=(ny * nx,) * 2)
    weights = (upper + upper.T).tocsr()
    t_edge = g[:, 0] ** 3 * (dy / (0.5 * dx)), g[:, -1] ** 3 * (dy / (0.5 * dx))
    labels = connected_components(weights, directed=False)[1].reshape(ny, nx)
    joined = np.intersect1d(labels[:, 0][t_edge[0] > 0], labels[:, -1][t_edge[1] > 0])
    active = np.isin(labels, joined).ravel()
    dirichlet = np.zeros((ny, nx))
    dirichlet[:, 0] += t_edge[0]
    dirichlet[:, -1] += t_edge[1]
    degree = np.asarray(weights.sum(axis=1)).ravel() + dirichlet.ravel()
    matrix = (sp.diags(degree) - weights)[active][:, active]
    rhs = np.zeros((ny, nx))
    rhs[:, 0] = t_edge[0]
    where = np.full(ny * nx, -1)
    where[np.flatnonzero(active)] = np.arange(active.sum())
    perm = where[_nd_order(ny, nx)]
    perm = perm[perm >= 0]
    lu = splu(matrix[perm][:, perm].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    p = np.zeros(ny * nx)
    sub = np.empty(perm.size)
    sub[perm] = lu.solve(rhs.ravel()[active][perm])
    p[active] = sub
    p = p.reshape(ny, nx)
    q_in = float(np.sum(t_edge[0] * (1 - p[:, 0]) * active.reshape(ny, nx)[:, 0]))
    return q_in / (ny * dy) * (nx * dx), lu.L.nnz + lu.U.nnz


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-sweep", action="store_true", help="only the one-step timing")
    ap.add_argument("--amg", action="store_true", help="also time method='amg'")
    ap.add_argument("--pressure", type=float, default=20.0,
                    help="mean pressure of the one step [MPa] (default 20)")
    ap.add_argument("--superlu", action="store_true",
                    help="also time SuperLU on the nested-dissection-ordered phi_x matrix")
    ap.add_argument("--crop", type=int, default=None,
                    help="time the flow factors on the first N x N cells of the solved gap "
                         "(the contact is still solved on the whole 702 x 702 map)")
    args = ap.parse_args()
    from roughcli.contact.areal import ArealOperator
    from roughcli.runs.areal import prepare_areal
    from roughcli.runs.areal_sweep import run_areal_sweep
    from roughcli.solvers.areal import solve_areal

    cfg = build_config(None, loading__mean_pressure=args.pressure, loading__g0=None)
    prep = prepare_areal(LINER, cfg)
    hm = prep.base.heightmap
    op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus, prep.boundary)
    sol, w, c = _timed(solve_areal, op, prep.gap, force=args.pressure * op.area)
    g = solved_gap(sol.final_gap, sol.contact)
    sigma = surface_sigma(prep.heights)
    print(f"liner {hm.ny} x {hm.nx}, {args.pressure:g} MPa: contact {sol.contact.mean():.4f}, "
          f"h/sigma {g.mean() / sigma:.3f}; contact solve wall {w:.2f} s, cpu {c:.2f} s, "
          f"peak RSS {_rss_mib():.0f} MiB", flush=True)
    if args.crop:
        g = g[:args.crop, :args.crop]
        print(f"flow factors below: on the first {g.shape[0]} x {g.shape[1]} cells of that "
              f"solved gap (contact {np.mean(g == 0):.4f}, h/sigma {g.mean() / sigma:.3f} "
              f"with the whole map's sigma)", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    values = {}
    for method in ("direct", "amg") if args.amg else ("direct",):
        ff, w, c = _timed(flow_factors, g, hm.dx, hm.dy, sigma, method=method)
        values[method] = np.array([ff.phi_x, ff.phi_y, ff.phi_s])
        print(f"flow factors, one step, {method:6s}: wall {w:6.2f} s, cpu {c:6.2f} s "
              f"(phi_x {ff.phi_x:.9f}, phi_y {ff.phi_y:.9f}, phi_s {ff.phi_s:.9f}); "
              f"peak RSS {_rss_mib():.0f} MiB", flush=True)
    if args.superlu:
        (phi_x, fill), w, c = _timed(_superlu_phi_x, g, hm.dx, hm.dy)
        print(f"phi_x alone, SuperLU, nested-dissection order: wall {w:6.2f} s, cpu {c:6.2f} s "
              f"(phi_x {phi_x:.9f}; nnz(L + U) {fill / 1e6:.1f} M); peak RSS "
              f"{_rss_mib():.0f} MiB", flush=True)
    if len(values) == 2:
        rel = np.abs(values["direct"] - values["amg"]) / np.abs(values["amg"])
        print(f"largest relative difference direct - amg: {rel.max():.2e}", flush=True)
    if args.no_sweep:
        return
    pressures = np.geomspace(1.0, 200.0, 12)
    for flow in (False, True):
        ds, w, c = _timed(run_areal_sweep, LINER, build_config(None, flow__factors=flow),
                          mean_pressures=pressures)
        extra = (f"; percolation step {int(ds['percolation_step'])}" if flow else "")
        print(f"12-step areal sweep 1-200 MPa, flow factors {'on ' if flow else 'off'}: "
              f"wall {w:6.1f} s, cpu {c:6.1f} s; peak RSS {_rss_mib():.0f} MiB{extra}; "
              f"load average {os.getloadavg()[0]:.2f}", flush=True)


if __name__ == "__main__":
    main()
