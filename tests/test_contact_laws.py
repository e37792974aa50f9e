"""Asperity contact laws (SPEC Sec. 13): F_5/2, the two fits, the areal curve, the CLI table.

Expected values: SPEC's quadrature values of F_5/2, coefficients chosen here for the
synthetic points, and the monotonicity that any elastic sweep must show.
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
from conftest import rough_map_um, stderr_of, write_h5
from typer.testing import CliRunner

E_PRIME = 210e3 / (1 - 0.3**2)  # MPa, steel on steel
runner = CliRunner()


# SPEC 13, "to the digits given": half a unit of the last printed digit
@pytest.mark.parametrize("t, value, digits", [(0.0, 0.61663, 5), (1.0, 0.080562, 6),
                                              (2.0, 0.0054237, 7), (3.0, 0.00017087, 8)])
def test_f52_against_spec(t, value, digits):
    from roughcli.lubrication.laws import gt_integral

    assert abs(gt_integral(t) - value) <= 0.5 * 10.0**-digits
    assert abs(gt_integral(np.array([t]))[0] - value) <= 0.5 * 10.0**-digits


def test_f_n_integer_orders_closed_forms():
    """F_0(t) is the Gaussian tail 1 - Phi(t); F_1(t) = phi(t) - t (1 - Phi(t))."""
    from scipy.special import ndtr

    from roughcli.lubrication.laws import gt_integral

    t = np.linspace(-1.0, 4.0, 11)
    phi = np.exp(-t * t / 2) / math.sqrt(2 * math.pi)
    np.testing.assert_allclose(gt_integral(t, 0.0), 1 - ndtr(t), rtol=1e-12)
    np.testing.assert_allclose(gt_integral(t, 1.0), phi - t * (1 - ndtr(t)), rtol=1e-10)


def test_greenwood_tripp_fit_recovers_k():
    from roughcli.lubrication.laws import ContactLawPoints, fit_greenwood_tripp

    t = np.linspace(0.4, 3.2, 9)
    # F_5/2 by quadrature here, not by the module's closed form
    from scipy.integrate import quad

    f = np.array([quad(lambda s, a=a: (s - a) ** 2.5 * math.exp(-s * s / 2), a, np.inf,
                       epsrel=1e-13, epsabs=0)[0] for a in t]) / math.sqrt(2 * math.pi)
    k = 3.7e-3
    fit = fit_greenwood_tripp(ContactLawPoints(t, k * 0.5 * E_PRIME * f), E_PRIME)
    assert fit.K == pytest.approx(k, rel=1e-6)
    assert fit.residual < 1e-6 and fit.points == 9
    assert fit.separation_range == (pytest.approx(0.4), pytest.approx(3.2))


@pytest.mark.parametrize("a, omega, z", [(12.5, 4.2, 3.7), (0.3, 3.05, 1.2), (800.0, 5.5, 6.0)])
def test_power_fit_recovers_coefficients(a, omega, z):
    from roughcli.lubrication.laws import ContactLawPoints, fit_power_law

    t = np.linspace(0.5, 3.0, 12)
    fit = fit_power_law(ContactLawPoints(t, a * (omega - t) ** z))
    # exact points: the fit is polished to round-off, not to the scalar search's 1e-8
    assert fit.A == pytest.approx(a, rel=1e-9)
    assert fit.omega == pytest.approx(omega, rel=1e-11)
    assert fit.z == pytest.approx(z, rel=1e-10)
    assert fit.residual < 1e-11 and not fit.omega_at_bound
    np.testing.assert_allclose(fit.pressure([omega + 1.0]), [0.0])  # 0 above Omega


def test_power_fit_of_noisy_points_is_the_least_squares_minimum():
    # numpy's straight lines (polyfit) over a fine grid of Omega: none beats the fit, and
    # the grid's best Omega is within a grid step of it
    from roughcli.lubrication.laws import ContactLawPoints, fit_power_law

    t = np.linspace(0.5, 3.0, 12)
    noise = np.random.default_rng(4).normal(0.0, 0.05, t.size)
    p = 12.5 * (4.2 - t) ** 3.7 * np.exp(noise)
    fit = fit_power_law(ContactLawPoints(t, p))
    grid = 3.0 + np.geomspace(1e-3, 20.0, 20001)
    rms = []
    for omega in grid:
        x = np.log(omega - t)
        coef = np.polyfit(x, np.log(p), 1)
        rms.append(float(np.sqrt(np.mean((np.polyval(coef, x) - np.log(p)) ** 2))))
    best = int(np.argmin(rms))
    assert fit.residual <= rms[best] * (1 + 1e-12)
    assert grid[best - 1] <= fit.omega <= grid[best + 1]


def test_fits_need_points():
    from roughcli.lubrication.laws import ContactLawPoints, fit_power_law, law_points

    pts = law_points([1e-3, 2e-3, np.nan], [1.0, 0.0, 3.0], [0.1, 0.0, 0.2], 1e-3)
    assert pts.size == 1  # p = 0, a = 0 and the NaN gap are left out
    fit = fit_power_law(ContactLawPoints(np.array([1.0, 2.0]), np.array([2.0, 1.0])))
    assert math.isnan(fit.A) and fit.points == 2


def _gaussian_map(tmp_path, n=64, dx=0.005, seed=5):
    z = rough_map_um(n, n, sq_um=1.0, seed=seed) * 1e-3
    return write_h5(tmp_path / "g.h5", {"heights": z},
                    attrs={"dx": dx, "dy": dx, "length_unit": "mm", "height_unit": "mm"}), z


def _plane_sq(z, dx):
    """Sq [mm] of z after its least-squares plane (numpy, independent of the package)."""
    ny, nx = z.shape
    y, x = np.mgrid[0:ny, 0:nx] * dx
    a = np.column_stack([np.ones(z.size), x.ravel(), y.ravel()])
    r = z.ravel() - a @ np.linalg.lstsq(a, z.ravel(), rcond=None)[0]
    return float(np.sqrt(np.mean((r - r.mean()) ** 2)))


def test_areal_curve_monotone_and_residual_reported(tmp_path):
    from roughcli.config import build_config
    from roughcli.runs.areal_sweep import run_areal_sweep

    path, z = _gaussian_map(tmp_path)
    pbar = np.geomspace(1.0, 200.0, 8)
    ds = run_areal_sweep(path, build_config(None), mean_pressures=pbar)
    assert (ds["status"].values == 0).all()
    ratio = ds["h_over_sigma"].values
    assert np.all(np.diff(ratio) < 0)  # more load, smaller separation
    np.testing.assert_allclose(ds["asperity_pressure"].values, pbar, rtol=1e-9)
    assert float(ds["sigma"]) == pytest.approx(_plane_sq(z, 0.005), rel=1e-9)
    np.testing.assert_allclose(ratio, ds["mean_gap"].values / _plane_sq(z, 0.005), rtol=1e-9)
    for name in ("gt_residual", "power_residual", "gt_k", "power_a", "power_omega", "power_z"):
        assert math.isfinite(float(ds[name])), name
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]
    assert int(ds["law_points"]) == 8
    assert float(ds["power_omega"]) > ratio.max()
    # the fitted power law reproduces the points to its own residual
    fit = float(ds["power_a"]) * (float(ds["power_omega"]) - ratio) ** float(ds["power_z"])
    rms = math.sqrt(np.mean(np.log(pbar / fit) ** 2))
    assert rms == pytest.approx(float(ds["power_residual"]), rel=1e-6)
    assert "contact_law_fits" in ds.attrs


def test_section_sweep_has_laws_per_section(tmp_path):
    from roughcli.config import build_config
    from roughcli.runs.sweep import run_sweep

    path, z = _gaussian_map(tmp_path)
    cfg = build_config(None).with_values(sections__positions=(0.1, 0.2))
    ds = run_sweep(path, cfg, loads=np.geomspace(0.05, 5.0, 6))
    assert ds["h_over_sigma"].dims == ("section", "step")
    assert ds["gt_k"].dims == ("section",)
    length = 64 * 0.005
    np.testing.assert_allclose(ds["asperity_pressure"].values,
                               ds["force"].values / length, rtol=1e-12)
    assert np.all(np.diff(ds["h_over_sigma"].values, axis=1) < 0)
    assert np.isfinite(ds["power_residual"].values).all()


def test_cli_contact_law_table(tmp_path, monkeypatch):
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    path, _ = _gaussian_map(tmp_path)
    res = runner.invoke(app, ["sweep", str(path), "--areal", "--mean-pressures", "1:200:log5",
                              "-o", "s.nc"])
    assert res.exit_code == 0, stderr_of(res)
    assert "Greenwood-Tripp" not in res.stdout  # the table goes to stderr
    assert "asperity contact laws" in stderr_of(res)
    res = runner.invoke(app, ["summary", "s.nc", "--contact-law", "-f", "csv"])
    assert res.exit_code == 0, stderr_of(res)
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert list(rows[0]) == ["step", "h_over_sigma", "mean_gap", "asperity_pressure",
                             "contact_fraction", "stiffness"]
    assert len(rows) == 5
    np.testing.assert_allclose([float(r["asperity_pressure"]) for r in rows],
                               np.geomspace(1, 200, 5), rtol=1e-9)
    res = runner.invoke(app, ["summary", "s.nc", "--contact-law", "-f", "json"])
    payload = json.loads(res.stdout)
    assert payload["units"]["asperity_pressure"] == "MPa"
    assert math.isfinite(payload["fits"][0]["gt_residual"])
    res = runner.invoke(app, ["summary", "s.nc"])
    assert "GT K" in stderr_of(res)


def test_cli_contact_law_refused_on_a_solve(tmp_path, monkeypatch):
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    path, _ = _gaussian_map(tmp_path)
    res = runner.invoke(app, ["solve", str(path), "--sections", "0.1", "-o", "c.nc", "-q"])
    assert res.exit_code == 0, stderr_of(res)
    res = runner.invoke(app, ["summary", "c.nc", "--contact-law"])
    assert res.exit_code == 2
    assert "'c.nc' has no contact-law variables" in stderr_of(res)


def test_cli_plot_contact_law(tmp_path, monkeypatch):
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    path, _ = _gaussian_map(tmp_path)
    res = runner.invoke(app, ["sweep", str(path), "--areal", "--mean-pressures", "1:100:log4",
                              "--conductivity1", "50", "--conductivity2", "50", "-o", "s.nc",
                              "-q"])
    assert res.exit_code == 0, stderr_of(res)
    res = runner.invoke(app, ["plot", "s.nc", "--contact-law"])
    assert res.exit_code == 0, stderr_of(res)
    assert (tmp_path / "s.law.png").stat().st_size > 0
    res = runner.invoke(app, ["solve", str(path), "--sections", "0.1", "-o", "c.nc", "-q"])
    res = runner.invoke(app, ["plot", "c.nc", "--contact-law", "-o", "c.png"])
    assert res.exit_code != 0 and "has no contact-law variables" in stderr_of(res)
    assert not (tmp_path / "c.png").exists()
