"""Flow factors of a gap field (SPEC Sec. 13): exact 1D limits, symmetry, refinement,
percolation of the solved elastic contact near 0.42, Patir-Cheng as a sanity band.

Expected values come from SPEC's closed forms evaluated here with numpy (<g^3>, <g^-3>,
<g^-2>), from geometry (a closed column stops the flow) and from the literature value
0.424 of Dapp et al. (PRL 108, 244301, 2012).
"""

from __future__ import annotations

import numpy as np
import pytest

from roughcli.errors import ParameterError
from roughcli.lubrication.flow import (
    FLOW_METHODS,
    flow_factors,
    patir_cheng,
    percolates,
    percolation_point,
    pressure_flow_factor,
    shear_flow_factor,
    solved_gap,
)


def _profile(n, seed=3):
    """A discretised sinusoid plus noise, strictly positive [mm]."""
    rng = np.random.default_rng(seed)
    x = np.arange(n) / n
    return 1e-3 * (1.0 + 0.6 * np.sin(2 * np.pi * 3 * x) + 0.3 * rng.random(n))


@pytest.mark.parametrize("method", FLOW_METHODS)
def test_striations_along_the_flow(method):
    gy = _profile(40)
    g = np.tile(gy[:, None], (1, 56))  # varies across (y) only
    h = g.mean()
    expected = np.mean(gy**3) / h**3
    assert pressure_flow_factor(g, 0.01, 0.02, method=method) == pytest.approx(expected,
                                                                                 rel=1e-6)
    # the same field seen with the flow along y: striations across
    assert pressure_flow_factor(g.T.copy(), 0.02, 0.01, direction="y",
                                method=method) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("method", FLOW_METHODS)
def test_striations_across_the_flow(method):
    gx = _profile(64, seed=5)
    g = np.tile(gx[None, :], (24, 1))  # varies along x only
    h = g.mean()
    expected = 1.0 / (h**3 * np.mean(gx**-3.0))
    assert pressure_flow_factor(g, 0.01, 0.02, method=method) == pytest.approx(expected,
                                                                                 rel=1e-6)
    assert pressure_flow_factor(g, 0.01, 0.02, direction="y",
                                method=method) == pytest.approx(np.mean(gx**3) / h**3,
                                                                rel=1e-6)


@pytest.mark.parametrize("method", FLOW_METHODS)
def test_shear_flow_factor_across(method):
    gx = _profile(64, seed=7)
    g = np.tile(gx[None, :], (16, 1))
    sigma = 0.4e-3
    h = g.mean()
    expected = (np.mean(gx**-2.0) / np.mean(gx**-3.0) - h) / sigma
    got = shear_flow_factor(g, 0.01, 0.02, sigma, method=method)
    assert got == pytest.approx(expected, rel=1e-6, abs=1e-9)
    assert expected < -0.05  # a real test: far from the smooth value 0


def test_smooth_gap_gives_one_and_zero():
    g = np.full((12, 20), 2e-3)
    ff = flow_factors(g, 0.01, 0.01, 1e-3)
    assert ff.phi_x == pytest.approx(1.0, rel=1e-9)
    assert ff.phi_y == pytest.approx(1.0, rel=1e-9)
    assert ff.phi_s == pytest.approx(0.0, abs=1e-9)


def test_closed_column_stops_the_flow_and_islands_are_removed():
    g = np.full((20, 30), 1e-3)
    g[:, 12] = 0.0  # a contact line across the whole width: no path from x = 0 to Lx
    assert not percolates(g, "x") and percolates(g, "y")
    assert pressure_flow_factor(g, 0.01, 0.01) == 0.0
    # along y the closed column is a striation: <g^3>/h^3 exactly
    assert pressure_flow_factor(g, 0.01, 0.01, direction="y") == pytest.approx(
        np.mean(g**3) / np.mean(g)**3, rel=1e-6)
    # a fluid island enclosed by contact carries no flow: the same as filling it
    base = np.full((20, 30), 1e-3)
    ring = base.copy()
    ring[5:12, 8:15] = 0.0
    ring[7:10, 10:13] = 2e-3  # the island inside the ring
    filled = ring.copy()
    filled[7:10, 10:13] = 0.0
    for d in "xy":
        a = pressure_flow_factor(ring, 0.01, 0.01, direction=d) * np.mean(ring) ** 3
        b = pressure_flow_factor(filled, 0.01, 0.01, direction=d) * np.mean(filled) ** 3
        assert a == pytest.approx(b, rel=1e-9)  # same absolute flow
    assert np.isfinite(shear_flow_factor(ring, 0.01, 0.01, 1e-3))


def _gaussian_map(n, seed, corr_x, corr_y):
    """Gaussian random field, Gaussian spectrum of correlation lengths corr_x, corr_y [px]."""
    rng = np.random.default_rng(seed)
    qx = 2 * np.pi * np.fft.fftfreq(n)[None, :]
    qy = 2 * np.pi * np.fft.fftfreq(n)[:, None]
    amp = np.exp(-((qx * corr_x) ** 2 + (qy * corr_y) ** 2) / 8)
    z = np.real(np.fft.ifft2(amp * np.fft.fft2(rng.standard_normal((n, n)))))
    return z / z.std()


def _truncated(z, h_over_sigma):
    """Rigid bearing-area truncation g = max(z - d, 0) with mean(g) = h_over_sigma x Sq."""
    lo, hi = z.min() - 10.0, z.max()
    for _ in range(80):
        d = 0.5 * (lo + hi)
        if np.mean(np.maximum(z - d, 0.0)) > h_over_sigma * z.std():
            lo = d
        else:
            hi = d
    return np.maximum(z - 0.5 * (lo + hi), 0.0)


def test_isotropic_equal_anisotropic_not():
    """phi_x - phi_y over 8 seeded isotropic maps is zero within 3 standard errors; on maps
    stretched 3:1 along x (ridges along the flow) it is far outside."""
    diffs, stretched = [], []
    for seed in range(8):
        g = _truncated(_gaussian_map(128, seed, 2.0, 2.0), 1.5)
        diffs.append(pressure_flow_factor(g, 1.0, 1.0)
                     - pressure_flow_factor(g, 1.0, 1.0, direction="y"))
        if seed < 4:
            ga = _truncated(_gaussian_map(128, seed, 6.0, 2.0), 1.5)
            stretched.append(pressure_flow_factor(ga, 1.0, 1.0)
                             - pressure_flow_factor(ga, 1.0, 1.0, direction="y"))
    diffs, stretched = np.array(diffs), np.array(stretched)
    sampling = 3 * diffs.std(ddof=1) / np.sqrt(diffs.size)  # 3 standard errors
    assert abs(diffs.mean()) < sampling
    assert np.all(stretched > 5 * sampling)  # flow along the ridges is easier


def _band_limited(n, length, seed, modes=12):
    """The same continuous trigonometric polynomial (|k| <= modes) sampled on n x n."""
    rng = np.random.default_rng(seed)
    k = np.arange(-modes, modes + 1)
    kx, ky = np.meshgrid(k, k)
    amp = np.where(np.hypot(kx, ky) <= modes, 1.0, 0.0) / (1.0 + np.hypot(kx, ky)) ** 1.5
    coef = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    x = np.arange(n) * length / n
    ex = np.exp(2j * np.pi * np.outer(k, x) / length)  # (modes, n)
    return np.real(ex.T @ coef @ ex).T  # z[y, x] = sum c_ky,kx e^(i ky y) e^(i kx x)


def test_grid_refinement_at_h_over_sigma_2():
    length = 1.0
    fine = _band_limited(256, length, seed=11)
    coarse = _band_limited(128, length, seed=11)
    np.testing.assert_allclose(coarse, fine[::2, ::2], atol=1e-9 * np.abs(fine).max())
    sigma = fine.std()
    g_fine = _truncated(fine, 2.0)
    d = np.max(fine - g_fine)  # the same rigid cut on both grids
    g_coarse = np.maximum(coarse - d, 0.0)
    a = flow_factors(g_coarse, length / 128, length / 128, sigma)
    b = flow_factors(g_fine, length / 256, length / 256, sigma)
    assert np.mean(g_fine) / sigma == pytest.approx(2.0, rel=1e-6)
    for name in ("phi_x", "phi_y", "phi_s"):
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=0.02), name
    assert b.phi_x < 0.99 and b.contact_fraction > 0  # not the trivial smooth limit


def test_patir_cheng_sanity_band():
    """Rigid truncation of isotropic Gaussian maps against phi = 1 - 0.9 exp(-0.56 h/sigma).

    A band, not a target (their h, their grid and their surfaces differ): within 0.1.
    """
    for t in (1.0, 2.0, 3.0):
        phis = []
        for seed in range(2):
            g = _truncated(_gaussian_map(96, seed, 4.0, 4.0), t)
            ff = flow_factors(g, 1.0, 1.0, 1.0)
            phis += [ff.phi_x, ff.phi_y]
        assert abs(np.mean(phis) - float(patir_cheng(t))) < 0.1, t


def _self_affine(n, seed, hurst=0.8, short=0.125, rolloff=4):
    """Isotropic self-affine map: PSD ~ q^-2(1+H) between the roll-off and the cut-off."""
    rng = np.random.default_rng(seed)
    q = np.hypot(np.fft.fftfreq(n)[None, :], np.fft.fftfreq(n)[:, None])
    amp = np.where(q <= short, np.maximum(q, rolloff / n) ** (-1 - hurst), 0.0)
    amp[0, 0] = 0.0
    z = np.real(np.fft.ifft2(amp * np.exp(2j * np.pi * rng.random((n, n)))))
    return z / z.std()


def _percolation_thresholds(on_threshold=None) -> list[float]:
    """Per seed (1-4) and direction, the contact fraction of the first bisected load that
    closes the flow on the solved elastic contact (periodic, load control, 128 x 128); also
    scripts/flow_factor_checks.py's numbers. ``on_threshold(seed, direction, fraction)``."""
    from roughcli.contact.areal import ArealOperator
    from roughcli.solvers.areal import solve_areal

    n, dx = 128, 1e-3
    op = ArealOperator(n, n, dx, dx, 1e5, "periodic")
    thresholds = []
    for seed in range(1, 5):
        z = _self_affine(n, seed) * 1e-3
        for direction in "xy":
            lo, hi, closed = 300.0, 30000.0, None
            for _ in range(10):
                mid = np.sqrt(lo * hi)
                s = solve_areal(op, -z, force=mid * op.area)
                assert s.success, s.message
                if percolates(solved_gap(s.final_gap, s.contact), direction):
                    lo = mid
                else:
                    hi, closed = mid, float(s.contact.mean())
            thresholds.append(closed)
            if on_threshold is not None:
                on_threshold(seed, direction, closed)
    return thresholds


@pytest.mark.slow  # 80 contact solves at 128 x 128: ~18 s on a quiet machine
def test_flow_stops_near_0_42_contact_on_the_solved_elastic_contact():
    """Dapp et al. 2012: the elastic contact of isotropic self-affine surfaces percolates at
    a relative contact area of 0.424. The contact here is solved (periodic, load control);
    per seed and direction the load is bisected to the first one that closes the flow."""
    assert np.mean(_percolation_thresholds()) == pytest.approx(0.42, abs=0.05)


def test_percolation_point():
    assert percolation_point([0.9, 0.5, 0.0, 0.0], [0.8, 0.4, 0.1, 0.0]) == 2
    assert percolation_point([0.9, 0.5], [0.8, 0.0]) == 1
    assert percolation_point([0.9, np.nan], [0.8, 0.4]) == -1


def test_solved_gap_closes_contact_nodes():
    g = solved_gap(np.array([[1e-12, 2e-3], [-1e-15, 1e-3]]),
                   np.array([[True, False], [False, False]]))
    assert g.tolist() == [[0.0, 2e-3], [0.0, 1e-3]]


def test_bad_input():
    g = np.ones((4, 4))
    with pytest.raises(ParameterError, match=r"`gap` must be >= 0 \(0 on contact nodes\)"):
        pressure_flow_factor(-g, 1.0, 1.0)
    with pytest.raises(ParameterError, match="`gap` has NaN or Inf values"):
        pressure_flow_factor(g * np.nan, 1.0, 1.0)
    with pytest.raises(ParameterError, match="`dx` must be a positive spacing in mm"):
        pressure_flow_factor(g, 0.0, 1.0)
    with pytest.raises(ParameterError,
                       match=r"`method` must be one of direct, amg \(or None: chosen by size\)"):
        pressure_flow_factor(g, 1.0, 1.0, method="lu")
    with pytest.raises(ParameterError, match="`direction` must be 'x' or 'y'"):
        pressure_flow_factor(g, 1.0, 1.0, direction="z")
    with pytest.raises(ParameterError, match="`sigma` must be a positive Sq in mm"):
        flow_factors(g, 1.0, 1.0, 0.0)
    with pytest.raises(ParameterError, match=r"`gap` must be a 2-D \(ny, nx\) array"):
        flow_factors(np.ones(4), 1.0, 1.0, 1.0)


def test_cli_areal_sweep_with_flow_factors(tmp_path, monkeypatch):
    import xarray as xr
    from conftest import rough_map_um, stderr_of, write_h5
    from typer.testing import CliRunner

    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    src = write_h5(tmp_path / "m.h5", {"heights": rough_map_um(48, 48, seed=3)})
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(src), "--areal", "--mean-pressures",
                              "10:3000:log6", "--boundary", "periodic", "--flow-factors", "-q"])
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(tmp_path / "m.sweep.nc") as ds:
        for name in ("flow_factor_x", "flow_factor_y", "shear_flow_factor",
                     "flow_h_over_sigma"):
            assert ds[name].dims == ("step",) and ds[name].attrs["units"] == "1"
            assert ds[name].attrs["long_name"]
        assert ds["flow_sigma"].attrs["units"] == "mm"
        phi_x, phi_y = ds["flow_factor_x"].values, ds["flow_factor_y"].values
        # rough_map_um is correlated along x only (ridges along x): flow along x is easier
        assert phi_x[0] > 1 > phi_y[0] > 0
        assert phi_x[-1] == 0 or phi_y[-1] == 0       # 3000 MPa closes the map
        k = int(ds["percolation_step"])
        assert (phi_x[k] == 0 or phi_y[k] == 0) and np.all(phi_x[:k] > 0) and np.all(phi_y[:k] > 0)
        assert float(ds["percolation_contact_fraction"]) == ds["contact_fraction"].values[k]
        # h / sigma: the mean solved gap over the levelled map's Sq
        np.testing.assert_allclose(ds["flow_h_over_sigma"].values,
                                   ds["mean_gap"].values / float(ds["flow_sigma"]), rtol=1e-6)
        assert "x = 0" in ds.attrs["flow_factor_boundary_conditions"]
        assert "stationary measured surface" in ds.attrs["flow_factor_shear_convention"]
        expected = (f"percolation: step {k} (mean pressure "
                    f"{float(ds['mean_pressure'].values[k]):.4g} MPa), contact fraction "
                    f"{float(ds['contact_fraction'].values[k]):.4f}")
    res = runner.invoke(app, ["summary", str(tmp_path / "m.sweep.nc"), "--all-rows"])
    assert res.exit_code == 0, stderr_of(res)
    assert expected in " ".join(stderr_of(res).split())
    # the table has the flow factors too (they were in csv/json only: reviewer)
    table = [ln for ln in stderr_of(res).splitlines() if ln.startswith("│")]
    header = next(ln for ln in stderr_of(res).splitlines() if "phi_x" in ln)
    assert all(h in header for h in ("h/sigma", "phi_x", "phi_y", "phi_s"))
    with xr.open_dataset(tmp_path / "m.sweep.nc") as ds:
        first = [f"{float(ds[n].values[0]):.4g}" for n in ("flow_h_over_sigma",
                                                          "flow_factor_x", "flow_factor_y",
                                                          "shear_flow_factor")]
    assert [c.strip() for c in table[0].split("│")[-6:-2]] == first
    # the flow factors and the percolation point in summary -f csv and -f json
    import csv
    import io
    import json

    with xr.open_dataset(tmp_path / "m.sweep.nc") as ds:
        want = {n: ds[n].values for n in ("flow_h_over_sigma", "flow_factor_x",
                                          "flow_factor_y", "shear_flow_factor", "mean_gap")}
        sigma = float(ds["flow_sigma"])
    res = runner.invoke(app, ["summary", str(tmp_path / "m.sweep.nc"), "-f", "csv"])
    assert res.exit_code == 0, stderr_of(res)
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    res = runner.invoke(app, ["summary", str(tmp_path / "m.sweep.nc"), "-f", "json"])
    assert res.exit_code == 0, stderr_of(res)
    payload = json.loads(res.stdout)
    assert len(rows) == len(payload["steps"]) == 6
    for name in ("flow_h_over_sigma", "flow_factor_x", "flow_factor_y", "shear_flow_factor"):
        assert payload["units"][name] == "1"
        np.testing.assert_allclose([float(r[name]) for r in rows], want[name], rtol=1e-12)
        np.testing.assert_allclose([r[name] for r in payload["steps"]], want[name],
                                   rtol=1e-12)
    # h/sigma is the mean solved gap over Sq; phi_x > 1 > phi_y on the ridged map
    np.testing.assert_allclose([float(r["flow_h_over_sigma"]) for r in rows],
                               want["mean_gap"] / sigma, rtol=1e-9)
    assert float(rows[0]["flow_factor_x"]) > 1 > float(rows[0]["flow_factor_y"]) > 0
    assert {int(r["percolation_step"]) for r in rows} == {k}
    assert {r["percolation_step"] for r in payload["steps"]} == {k}
    assert float(rows[0]["percolation_contact_fraction"]) == pytest.approx(
        float(rows[k]["contact_fraction"]), rel=1e-12)
    assert [int(r["flow_status"]) for r in rows] == [0] * 6
    res = runner.invoke(app, ["plot", str(tmp_path / "m.sweep.nc")])
    assert res.exit_code == 0, stderr_of(res)
    assert (tmp_path / "m.sweep.png").stat().st_size > 0
    assert (tmp_path / "m.sweep.flow.png").stat().st_size > 0
    res = runner.invoke(app, ["sweep", str(src), "--loads", "1,2", "--flow-factors"])
    assert res.exit_code == 2
    assert "--flow-factors needs the solved gap of the whole map: add --areal" in stderr_of(res)


def test_flow_figure_refuses_a_file_without_flow_factors():
    import xarray as xr

    from roughcli.errors import InputFormatError
    from roughcli.plots.lubrication import flow_factor_figure

    with pytest.raises(InputFormatError, match="no flow factors in this file: run sweep "
                                               "--areal with --flow-factors"):
        flow_factor_figure(xr.Dataset({"force": ("step", [1.0])}))


def test_a_failed_flow_solve_costs_only_its_step(tmp_path, monkeypatch):
    """A SolverError of one step's flow solve: that step NaN with flow_status 1, its
    message and a warning naming the step and load; every other step as in an unbroken run."""
    from conftest import rough_map_um, write_h5

    import roughcli.results.flow as results_flow
    from roughcli.config import build_config
    from roughcli.errors import SolverError
    from roughcli.results.flow import FlowFactorWarning
    from roughcli.runs.areal_sweep import run_areal_sweep

    src = write_h5(tmp_path / "m.h5", {"heights": rough_map_um(32, 32, seed=3)})
    cfg = build_config(None, flow__factors=True, loading__boundary="periodic")
    pressures = [10.0, 100.0, 1000.0]
    names = ("flow_factor_x", "flow_factor_y", "shear_flow_factor", "flow_h_over_sigma")
    whole = run_areal_sweep(src, cfg, mean_pressures=pressures)
    assert np.all(whole["flow_status"].values == 0)
    assert list(whole["flow_status_message"].values) == ["", "", ""]

    real, calls = results_flow.flow_factors, []

    def failing_at_step_1(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise SolverError("flow factors: injected failure")
        return real(*args, **kwargs)

    monkeypatch.setattr(results_flow, "flow_factors", failing_at_step_1)
    with pytest.warns(FlowFactorWarning) as caught:
        broken = run_areal_sweep(src, cfg, mean_pressures=pressures)
    assert len(calls) == 3  # the sweep went on after the failure
    assert [str(w.message) for w in caught] == [
        "step 1 (mean pressure 100 MPa): no flow factors, NaN recorded: flow factors: "
        "injected failure"]
    assert list(broken["flow_status"].values) == [0, 1, 0]
    assert list(broken["flow_status_message"].values) == [
        "", "flow factors: injected failure", ""]
    assert broken["flow_status"].attrs["flag_meanings"] == (
        "ok flow_solve_failed contact_solve_failed")
    for name in names:
        assert np.isnan(broken[name].values[1])
        np.testing.assert_array_equal(broken[name].values[[0, 2]], whole[name].values[[0, 2]])
    # the contact solve itself is untouched
    np.testing.assert_array_equal(broken["mean_gap"].values, whole["mean_gap"].values)
    # the CLI: exit 0, the file written, the warning as one line on stderr
    from conftest import stderr_of
    from typer.testing import CliRunner

    from roughcli.cli import app

    calls.clear()
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["sweep", str(src), "--areal", "--mean-pressures",
                                   "10,100,1000", "--boundary", "periodic", "--flow-factors",
                                   "-q"])
    assert res.exit_code == 0, stderr_of(res)
    assert ("roughcontact: warning: step 1 (mean pressure 100 MPa): no flow factors, NaN "
            "recorded: flow factors: injected failure\n") in stderr_of(res)
    assert "FlowFactorWarning" not in stderr_of(res)  # not Python's own warning format
