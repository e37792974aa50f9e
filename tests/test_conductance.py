"""Contact conductance C = k_h K / E* (SPEC Sec. 13): Holm's C = 2 k_h a on a Hertz sphere.

Expected values: Hertz's contact radius a = (3 F R / (4 E*))^(1/3) and Holm's constriction
conductance of one circular spot, 2 k_h a, written here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import stderr_of, write_h5
from typer.testing import CliRunner

E_PRIME = 210e3 / (1 - 0.3**2)  # MPa
E_STAR = E_PRIME / 2
runner = CliRunner()


def sphere_map(path, n=256, dx=0.002, radius=10.0):
    """A measured ball: heights -r^2 / (2 R) [mm] about the map centre (peak at the centre)."""
    c = (np.arange(n) - (n - 1) / 2.0) * dx
    x, y = np.meshgrid(c, c)
    return write_h5(path, {"heights": -(x * x + y * y) / (2 * radius)},
                    attrs={"dx": dx, "dy": dx, "length_unit": "mm", "height_unit": "mm"})


def test_hertz_sphere_conductance_is_holm(tmp_path):
    from roughcli.config import build_config
    from roughcli.runs.areal_sweep import run_areal_sweep

    n, dx, radius = 256, 0.002, 10.0
    path = sphere_map(tmp_path / "ball.h5", n, dx, radius)
    k1, k2 = 50.0, 20.0
    k_h = 2 * k1 * k2 / (k1 + k2)
    cfg = build_config(None, input__level="none", body1__conductivity=k1,
                       body2__conductivity=k2)
    forces = np.array([5.0, 40.0])  # N: a = 34 and 69 pixels
    ds = run_areal_sweep(path, cfg, mean_pressures=forces / (n * dx) ** 2)
    assert (ds["status"].values == 0).all()
    a = (3 * forces * radius / (4 * E_STAR)) ** (1 / 3)  # mm
    holm = 2 * k_h * a * 1e-3  # W/K (a in m)
    np.testing.assert_allclose(ds["conductance"].values, holm, rtol=0.01)
    assert ds["conductance"].attrs["units"] == "W K-1"
    assert ds.attrs["harmonic_conductivity_W_per_m_K"] == pytest.approx(k_h)


def test_section_conductance_per_length_and_caveat(tmp_path):
    from roughcli.config import build_config
    from roughcli.runs.sweep import run_sweep

    path = sphere_map(tmp_path / "ball.h5", 64, 0.005, 5.0)
    cfg = build_config(None, input__level="none", body1__conductivity=40.0,
                       body2__conductivity=40.0).with_values(sections__positions=(0.16,))
    ds = run_sweep(path, cfg, loads=[1.0, 2.0])
    c = ds["conductance"]
    assert c.dims == ("section", "step") and c.attrs["units"] == "W m-1 K-1"
    assert "reference length" in c.attrs["comment"]
    # k_h = 40 for equal bodies: C' = 40 K' / E* (K' in N/mm per mm: dimensionless ratio)
    np.testing.assert_allclose(c.values, 40.0 * ds["stiffness"].values / E_STAR, rtol=1e-12)


def test_no_conductance_without_conductivities(tmp_path):
    from roughcli.config import build_config
    from roughcli.runs.sweep import run_sweep

    path = sphere_map(tmp_path / "ball.h5", 32, 0.01, 5.0)
    ds = run_sweep(path, build_config(None, input__level="none").with_values(
        sections__positions=(0.15,)), loads=[1.0])
    assert "conductance" not in ds.variables and "h_over_sigma" in ds.variables


@pytest.mark.parametrize("args, message", [
    (["--conductivity1", "50"], "the conductance needs both bodies' conductivities: give "
                                "--conductivity2 (body2.conductivity) too"),
    (["--conductivity1", "50", "--conductivity2", "-1"], "--conductivity2 = -1.0 W/(m K) must "
                                                         "be a positive thermal conductivity"),
])
def test_cli_conductivity_refusals(tmp_path, monkeypatch, args, message):
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    path = sphere_map(tmp_path / "ball.h5", 16, 0.01, 5.0)
    res = runner.invoke(app, ["sweep", str(path), "--loads", "1,2", *args])
    assert res.exit_code == 2, stderr_of(res)
    assert message in stderr_of(res)
    assert "Traceback" not in stderr_of(res)
    assert not (tmp_path / "ball.sweep.nc").exists()


def test_conductance_formula_units():
    from roughcli.lubrication.conductance import conductance

    # K = 2 E* a with a = 0.1 mm: C = 2 k_h a = 2 x 50 x 1e-4 m = 0.01 W/K
    assert conductance(2 * E_STAR * 0.1, E_PRIME, 50.0, 50.0, areal=True) == \
        pytest.approx(0.01, rel=1e-14)
    assert math.isclose(conductance(E_STAR, E_PRIME, 10.0, 30.0, areal=False), 15.0)


def test_solve_areal_conductance_is_holm(tmp_path, monkeypatch):
    """One areal solve (solve --areal): stiffness and conductance scalars, C = 2 k_h a."""
    import xarray as xr

    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    n, dx, radius, force = 256, 0.002, 10.0, 20.0
    path = sphere_map(tmp_path / "ball.h5", n, dx, radius)
    res = runner.invoke(app, ["solve", str(path), "--areal", "--level", "none",
                              "--mean-pressure", str(force / (n * dx) ** 2),
                              "--conductivity1", "50", "--conductivity2", "50", "-o", "a.nc",
                              "-q"])
    assert res.exit_code == 0, stderr_of(res)
    a = (3 * force * radius / (4 * E_STAR)) ** (1 / 3)
    with xr.open_dataset(tmp_path / "a.nc") as ds:
        assert float(ds["stiffness"]) == pytest.approx(2 * E_STAR * a, rel=0.01)
        assert float(ds["conductance"]) == pytest.approx(2 * 50.0 * a * 1e-3, rel=0.01)
        assert ds["conductance"].attrs["units"] == "W K-1"
        assert ds.attrs["conductivity2_W_per_m_K"] == 50.0


def test_solve_sections_refuse_conductivities(tmp_path, monkeypatch):
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    path = sphere_map(tmp_path / "ball.h5", 16, 0.01, 5.0)
    res = runner.invoke(app, ["solve", str(path), "--sections", "0.05", "--conductivity1", "50",
                              "--conductivity2", "50", "-o", "c.nc"])
    assert res.exit_code == 2
    assert ("the contact conductance needs the exact stiffness, which `sweep` (per section "
            "and step) and `solve --areal` compute") in " ".join(stderr_of(res).split())
    assert not (tmp_path / "c.nc").exists()
