"""Areal load sweeps (SPEC Secs. 9, 12): warm starts, the exact frozen-set stiffness, Hertz.

Expected values come from closed forms written here (Hertz sphere on a flat), from a dense
solve with numpy, from finite differences of two solutions and from cold solves.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest
import xarray as xr
from conftest import invoke, rough_map_um, stderr_of, write_h5

E_PRIME = 210e3 / (1 - 0.3**2)  # MPa: steel on steel, E' = 2 / (2 (1 - nu^2) / E)
E_STAR = E_PRIME / 2


def _rough(n=48, dx=0.01, radius=50.0):
    from roughcli.contact.areal import ArealOperator, areal_gap

    z = rough_map_um(n, n, sq_um=1.0, seed=5) * 1e-3  # mm
    op = ArealOperator(n, n, dx, dx, E_PRIME, "free")
    return op, areal_gap(n, n, dx, dx, z, radius, radius)


@pytest.mark.parametrize("control", ["load", "displacement"])
def test_warm_start_equals_cold_solve(control):
    from roughcli.solvers.areal import solve_areal

    op, gap = _rough()
    if control == "load":
        first, second = {"force": 20.0}, {"force": 28.0}
    else:
        first, second = {"g0": -0.0005}, {"g0": -0.0008}
    prev = solve_areal(op, gap, **first)
    cold = solve_areal(op, gap, **second)
    warm = solve_areal(op, gap, initial_pressure=prev.pressure, **second)
    assert cold.success and warm.success
    assert np.array_equal(cold.contact, warm.contact)
    assert warm.force == pytest.approx(cold.force, rel=1e-9)
    assert warm.g0 == pytest.approx(cold.g0, rel=1e-6, abs=1e-12)
    np.testing.assert_allclose(warm.pressure, cold.pressure,
                               atol=1e-6 * float(cold.pressure.max()))


def test_warm_start_equals_cold_under_hardness():
    from roughcli.solvers.areal import solve_areal

    op, gap = _rough()
    prev = solve_areal(op, gap, force=20.0, hardness=3000.0)
    cold = solve_areal(op, gap, force=28.0, hardness=3000.0)
    warm = solve_areal(op, gap, force=28.0, hardness=3000.0, initial_pressure=prev.pressure)
    assert cold.plastic.any()
    assert np.array_equal(cold.contact, warm.contact)
    assert np.array_equal(cold.plastic, warm.plastic)
    assert warm.force == pytest.approx(cold.force, rel=1e-9)


def test_initial_pressure_refused_with_wrong_shape():
    from roughcli.errors import ParameterError
    from roughcli.solvers.areal import solve_areal

    op, gap = _rough()
    with pytest.raises(ParameterError, match="`initial_pressure` must have shape"):
        solve_areal(op, gap, force=1.0, initial_pressure=np.zeros((3, 3)))


@pytest.mark.parametrize("dense_max", [3000, 0], ids=["cholesky", "pcg"])
def test_stiffness_against_dense_solve_and_finite_difference(monkeypatch, dense_max):
    import roughcli.solvers.areal as areal
    from roughcli.solvers.areal import areal_stiffness, solve_areal

    monkeypatch.setattr(areal, "STIFFNESS_DENSE_MAX", dense_max)
    op, gap = _rough()
    sol = solve_areal(op, gap, g0=-0.0006, tol=1e-12)
    k, _ = areal_stiffness(op, sol.contact)
    # dense: the full matrix of the map, restricted to A, solved by numpy
    idx = np.flatnonzero(sol.contact.ravel())
    kaa = op.dense()[np.ix_(idx, idx)]
    k_dense = op.cell_area * float(np.linalg.solve(kaa, np.ones(idx.size)).sum())
    assert k == pytest.approx(k_dense, rel=1e-8)
    # finite difference of two close solutions with the same contact set
    d = 1e-8
    near = solve_areal(op, gap, g0=-0.0006 - d, tol=1e-12)
    assert np.array_equal(near.contact, sol.contact)
    assert (near.force - sol.force) / d == pytest.approx(k, rel=1e-3)


def test_pcg_stiffness_is_a_lower_bound_within_its_error_bound(monkeypatch):
    # the PCG value cell_area (2 1'x - x'Kx) lies below the exact k (numpy's dense solve)
    # by at most the 1e-10 relative bound it stops at
    import roughcli.solvers.areal as areal
    from roughcli.solvers.areal import areal_stiffness, solve_areal

    monkeypatch.setattr(areal, "STIFFNESS_DENSE_MAX", 0)
    op, gap = _rough()
    for g0 in (-0.0004, -0.0008):
        sol = solve_areal(op, gap, g0=g0, tol=1e-12)
        k, q = areal_stiffness(op, sol.contact)
        idx = np.flatnonzero(sol.contact.ravel())
        exact = np.linalg.solve(op.dense()[np.ix_(idx, idx)], np.ones(idx.size))
        k_dense = op.cell_area * float(exact.sum())
        assert k_dense * (1 - 1e-10) <= k <= k_dense * (1 + 1e-13)
        # the response is accurate to about the square root of the bound
        np.testing.assert_allclose(q.ravel()[idx], exact, rtol=0, atol=1e-4 * exact.max())
        assert not q.ravel()[np.flatnonzero(~sol.contact.ravel())].any()


@pytest.mark.parametrize("boundary", ["free", "periodic"])
def test_eigenvalue_floor_bounds_every_principal_submatrix(boundary):
    # numpy's eigenvalues of K_AA for random and clustered subsets of a 24 x 20 map
    from roughcli.contact.areal import ArealOperator

    op = ArealOperator(24, 20, 0.01, 0.015, E_PRIME, boundary)
    dense = op.dense()
    rng = np.random.default_rng(1)
    subsets = [rng.choice(op.size, m, replace=False) for m in (5, 60, 300, op.size - 1)]
    subsets.append(np.arange(100, 180))  # four whole rows and a bit
    for idx in subsets:
        low = float(np.linalg.eigvalsh(dense[np.ix_(idx, idx)]).min())
        floor = op.eigenvalue_floor(idx.size)
        assert 0 < floor <= low * (1 + 1e-9), (idx.size, floor, low)
    if boundary == "periodic":
        assert op.eigenvalue_floor(op.size) == 0.0  # the mean mode: K itself is singular
        assert float(np.linalg.eigvalsh(dense).min()) == pytest.approx(0.0, abs=1e-12 * op.diagonal)
    else:
        whole = float(np.linalg.eigvalsh(dense).min())
        assert 0 < op.eigenvalue_floor(op.size) <= whole * (1 + 1e-9)


def _flat_map(tmp_path, n, dx, name="flat.h5"):
    return write_h5(tmp_path / name, {"heights": np.zeros((n, n))},
                    attrs={"dx": dx, "dy": dx, "length_unit": "mm", "height_unit": "mm"})


def _config(**values):
    from roughcli.config import build_config

    base = dict(body1__modulus=210e9, body1__poisson=0.3, body2__modulus=210e9,
                body2__poisson=0.3, input__level="none")
    return build_config(None, **(base | values))


def test_hertz_sphere_sweep(tmp_path):
    """Sphere R on a flat, free 256^2 grid: a, delta and k = 2 E* a at every step."""
    from roughcli.runs.areal_sweep import run_areal_sweep

    n, dx, radius = 256, 0.002, 10.0
    path = _flat_map(tmp_path, n, dx)
    forces = np.array([2.0, 5.0, 10.0, 20.0, 40.0])  # N: a from 25 to 69 pixels
    area = (n * dx) ** 2
    cfg = _config(body2__radius=radius, body2__radius_y=radius)
    ds = run_areal_sweep(path, cfg, mean_pressures=forces / area)
    assert ds.attrs["mode"] == "areal"
    assert (ds["status"].values == 0).all()
    np.testing.assert_allclose(ds["force"].values, forces, rtol=1e-9)
    a = (3 * forces * radius / (4 * E_STAR)) ** (1 / 3)
    a_num = np.sqrt(ds["contact_fraction"].values * area / math.pi)
    assert np.all(np.abs(a_num - a) <= dx)  # within one pixel
    np.testing.assert_allclose(-ds["g0"].values, a**2 / radius, rtol=0.01)
    np.testing.assert_allclose(ds["stiffness"].values, 2 * E_STAR * a, rtol=0.01)


def test_areal_rms_slope_of_a_plane():
    from roughcli.results.curves import areal_rms_slope

    y, x = np.mgrid[0:5, 0:7]
    z = 0.03 * x * 0.5 + 0.04 * y * 0.25  # slopes 0.03 and 0.04 for dx = 0.5, dy = 0.25
    assert areal_rms_slope(z, 0.5, 0.25) == pytest.approx(0.05, rel=1e-12)


# --- CLI --------------------------------------------------------------------------------

@pytest.fixture
def small_map(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_h5(tmp_path / "m.h5", {"heights": rough_map_um(64, 64, seed=3)})


def test_a_configs_sections_do_not_stop_an_areal_sweep(small_map, tmp_path):
    """The sweep compares no sections, so a config's sections outside this map (the paper
    config's y = 0.8 mm on a smaller map) are not checked (they refused the sweep)."""
    config = tmp_path / "c.toml"
    config.write_text("[sections]\npositions = [0.0, 0.8]\n")
    res = invoke("sweep", small_map, "--config", config, "--areal", "--mean-pressures", "5,10",
                 "-o", tmp_path / "s.nc", "-q")
    assert res.exit_code == 0, stderr_of(res)
    res = invoke("solve", small_map, "--config", config, "--areal", "--mean-pressure", "5",
                 "-o", tmp_path / "a.nc", "-q")  # solve --areal compares them: refused
    assert res.exit_code == 2 and "sections.positions: section y = 0.8 mm" in stderr_of(res)


def test_cli_areal_sweep_end_to_end(small_map, tmp_path):
    res = invoke("sweep", small_map, "--areal", "--mean-pressures", "1:100:log5",
               "--radius2", 5, "--radius-y2", 5, "-q")
    assert res.exit_code == 0, stderr_of(res)
    out = tmp_path / "m.sweep.nc"
    with xr.open_dataset(out) as ds:
        assert dict(ds.sizes) == {"step": 5}
        assert ds.attrs["mode"] == "areal" and ds.attrs["sweep_control"] == "load"
        for name in ("force", "mean_pressure", "g0", "contact_fraction", "mean_gap",
                     "max_pressure", "stiffness", "status", "target_mean_pressure"):
            assert ds[name].dims == ("step",)
        for name in ds.variables:
            assert ("units" in ds[name].attrs) == (name != "status_message"), name
            assert "long_name" in ds[name].attrs, name
        assert ds["force"].attrs["units"] == "N"
        assert ds["stiffness"].attrs["units"] == "N/mm"
        np.testing.assert_allclose(ds["mean_pressure"].values, np.geomspace(1, 100, 5),
                                   rtol=1e-9)
        assert "plastic_fraction" not in ds.variables
        assert math.isfinite(float(ds["kappa"])) and float(ds["rms_slope"]) > 0
        force = ds["force"].values.copy()
        stiffness = ds["stiffness"].values.copy()
    res = invoke("summary", out, "--format", "csv")
    assert res.exit_code == 0, stderr_of(res)
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert len(rows) == 5
    np.testing.assert_allclose([float(r["force"]) for r in rows], force, rtol=1e-12)
    np.testing.assert_allclose([float(r["stiffness"]) for r in rows], stiffness, rtol=1e-12)
    res = invoke("summary", out, "--format", "json")
    assert res.exit_code == 0 and '"stiffness": "N/mm"' in res.stdout
    res = invoke("plot", out)
    assert res.exit_code == 0, stderr_of(res)
    assert (tmp_path / "m.sweep.png").stat().st_size > 0


def test_cli_areal_sweep_approaches_with_hardness(small_map, tmp_path):
    res = invoke("sweep", small_map, "--areal", "--approaches", "-0.0005,-0.001",
               "--radius2", 5, "--radius-y2", 5, "--hardness", 3000, "-q")
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(tmp_path / "m.sweep.nc") as ds:
        assert ds.attrs["sweep_control"] == "displacement"
        np.testing.assert_allclose(ds["g0"].values, [-0.0005, -0.001])
        assert ds["plastic_fraction"].attrs["units"] == "1"
        assert (ds["plastic_fraction"].values >= 0).all()


@pytest.mark.parametrize("args, message", [
    (["--areal", "--loads", "1,2"], "--mean-pressures"),
    (["--mean-pressures", "1,2"], "add --areal"),
    (["--areal", "--approaches", "-0.001", "--boundary", "periodic"], "periodic"),
    (["--areal", "--mean-pressures", "1,5000", "--hardness", "3000"], "below the hardness"),
    (["--areal", "--mean-pressures", "1:10:log1"], "N >= 2"),
    (["--areal"], "exactly one of --mean-pressures"),
])
def test_cli_areal_sweep_refusals(small_map, tmp_path, args, message):
    res = invoke("sweep", small_map, *args)
    err = stderr_of(res).strip()
    assert res.exit_code == 2, err
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "m.sweep.nc").exists()


@pytest.mark.parametrize("hardness", [None, 2500.0])
def test_sweep_predicted_start_is_closer_and_steps_equal_cold_solves(small_map, hardness,
                                                                    monkeypatch):
    # run_areal_sweep starts each step from the frozen-set prediction of the previous
    # one: elastic, the prediction is closer (L2) to the next step's answer than the
    # previous pressure (measured ratios 0.44, 0.90, 0.54 on these doublings of the
    # load); with and without a cap every step's scalars equal a cold solve_areal's
    import roughcli.runs.areal_sweep as sweep_mod
    from roughcli.config import build_config
    from roughcli.contact.areal import ArealOperator
    from roughcli.solvers.areal import solve_areal

    pressures = [5.0, 10.0, 20.0, 40.0]
    cfg = build_config(None, body2__radius=5.0, body2__radius_y=5.0,
                       body1__hardness=hardness)
    prep = sweep_mod.prepare_areal_sweep(small_map, cfg, "load", np.asarray(pressures))
    hm = prep.base.heightmap
    op = ArealOperator(hm.nx, hm.ny, hm.dx, hm.dy, prep.base.contact_modulus, "free")
    cold = [solve_areal(op, prep.gap, force=p * op.area, hardness=hardness)
            for p in pressures]
    assert all(c.success for c in cold)
    starts = []
    real = sweep_mod.predict_areal_start

    def spy(*args, **kwargs):
        starts.append(real(*args, **kwargs))
        return starts[-1]

    monkeypatch.setattr(sweep_mod, "predict_areal_start", spy)
    ds = sweep_mod.run_areal_sweep(small_map, cfg, mean_pressures=pressures, prepared=prep)
    assert len(starts) == len(pressures) - 1
    for j, start in enumerate(starts):
        target = cold[j + 1].pressure
        if hardness is None:  # under a cap the plastic set moves too: no claim
            assert (np.linalg.norm(start - target)
                    < 0.95 * np.linalg.norm(cold[j].pressure - target)), j
    np.testing.assert_array_equal(ds["status"].values, 0)
    np.testing.assert_allclose(ds["force"].values, [c.force for c in cold], rtol=1e-9)
    np.testing.assert_allclose(ds["contact_fraction"].values,
                               [c.contact.mean() for c in cold], rtol=0, atol=0)
    peak = max(c.pressure.max() for c in cold)
    np.testing.assert_allclose(ds["max_pressure"].values, [c.pressure.max() for c in cold],
                               rtol=0, atol=1e-6 * peak)
