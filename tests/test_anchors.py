"""roughcontact's areal solve against the field's reference codes on the same map (SPEC Sec. 9:
periodic rough maps must agree with Tamaas / ContactMechanics; ContactMechanics also has
the free boundary). The expected fields come from the other codes; the anchors are the
optional ``bench`` extra, so these tests need it installed (benchmarks/bench_anchors.py
times the same calls at 702^2)."""

from __future__ import annotations

import numpy as np
import pytest

from roughcli.contact.areal import ArealOperator
from roughcli.solvers.areal import solve_areal

N, SIDE, SQ = 128, 0.8, 4.5e-4  # grid, mm, mm
E_STAR = 210000.0 / (2 * (1 - 0.3**2))  # MPa: steel on steel
PBAR = 10.0  # MPa


@pytest.fixture(scope="module")
def heights():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_areal import self_affine

    return self_affine(N, side=SIDE, sq=SQ, rolloff=20.0)


def _ours(z, boundary):
    op = ArealOperator(N, N, SIDE / N, SIDE / N, 2 * E_STAR, boundary)  # E' = 2 E*
    sol = solve_areal(op, -z, force=PBAR * op.area, tol=1e-10)
    assert sol.success, sol.message
    return sol.pressure


@pytest.mark.parametrize("boundary", ["free", "periodic"])
def test_contactmechanics_gives_the_same_pressure_field(heights, boundary):
    cm = pytest.importorskip("ContactMechanics")
    from ContactMechanics.Systems import NonSmoothContactSystem
    from SurfaceTopography import Topography

    half_space = (cm.FreeFFTElasticHalfSpace if boundary == "free"
                  else cm.PeriodicFFTElasticHalfSpace)
    substrate = half_space((N, N), E_STAR, (SIDE, SIDE))
    topo = Topography(heights, (SIDE, SIDE), periodic=boundary == "periodic")
    system = NonSmoothContactSystem(substrate=substrate, surface=topo)
    res = system.minimize_proxy(external_force=PBAR * SIDE**2, pentol=1e-10 * SQ,
                                forcetol=1e-10, maxiter=100000)
    assert res.success
    theirs = np.asarray(res.jac).reshape(N, N) / (SIDE / N) ** 2  # N per cell -> MPa
    ours = _ours(heights, boundary)
    np.testing.assert_array_equal(ours > 0, theirs > 0)
    assert np.linalg.norm(ours - theirs) / np.linalg.norm(theirs) < 1e-8


def test_tamaas_gives_the_same_periodic_pressure_field(heights):
    tm = pytest.importorskip("tamaas")
    tm.set_log_level(tm.LogLevel.warning)
    model = tm.ModelFactory.createModel(tm.model_type.basic_2d, [SIDE, SIDE], [N, N])
    model.E, model.nu = E_STAR, 0.0  # Tamaas' E* = E / (1 - nu^2)
    solver = tm.PolonskyKeerRey(model, np.ascontiguousarray(heights), 1e-11)
    solver.max_iter = 100000
    solver.solve(PBAR)
    theirs = np.array(model.traction, copy=True).reshape(N, N)
    ours = _ours(heights, "periodic")
    np.testing.assert_array_equal(ours > 0, theirs > 0)
    assert np.linalg.norm(ours - theirs) / np.linalg.norm(theirs) < 1e-8
