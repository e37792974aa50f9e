"""``roughcontact solve --stress`` and ``plot --stress`` end to end.

Reference: the Hertz line contact (b = sqrt(8 w R / (pi E')), p0 = 2 w / (pi b)) and
McEwen's stresses on its axis (SPEC Sec. 11), written here:
sigma_x = -p0 [(1 + 2 s^2) / sqrt(1 + s^2) - 2 s], sigma_z = -p0 / sqrt(1 + s^2), s = z / b,
sigma_y = nu (sigma_x + sigma_z), tau_xz = 0; their von Mises maximum (0.557 p0 at 0.704 b
for nu = 0.3) and largest principal shear (0.300 p0 at 0.786 b) are found on a fine grid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import STEEL_E_PRIME, solve, write_csv
from typer.testing import CliRunner

import roughcli.cli.plot  # noqa: F401  (registers `plot`)
from roughcli.cli import app

runner = CliRunner()
N, RADIUS, LOAD, NU = 2048, 10.0, 200.0, 0.3


def hertz():
    b = math.sqrt(8 * LOAD * RADIUS / (math.pi * STEEL_E_PRIME))
    return b, 2 * LOAD / (math.pi * b)


def mcewen_axis_maxima(nu=NU):
    s = np.linspace(1e-4, 3.0, 300001)
    sx = -((1 + 2 * s**2) / np.sqrt(1 + s**2) - 2 * s)
    sz = -1 / np.sqrt(1 + s**2)
    sy = nu * (sx + sz)
    vm = np.sqrt(0.5 * ((sx - sy) ** 2 + (sy - sz) ** 2 + (sz - sx) ** 2))
    tau = np.abs(sx - sz) / 2
    return vm.max(), s[vm.argmax()], tau.max(), s[tau.argmax()]


@pytest.fixture
def flat_profile(tmp_path):
    b, _ = hertz()
    return write_csv(tmp_path / "flat.csv", np.zeros(N),
                     header=[f"dx = {4 * b / N!r} mm", "height_unit = mm"])


HERTZ_ARGS = ["--radius1", RADIUS, "--radius2", "inf", "--load", LOAD, "--level", "none"]


def test_hertz_line_contact_stress_maxima(flat_profile, tmp_path):
    vm, s_vm, tau, s_tau = mcewen_axis_maxima()
    assert vm == pytest.approx(0.557, abs=1e-3) and s_vm == pytest.approx(0.704, abs=1e-3)
    b, p0 = hertz()
    ds = solve([flat_profile, *HERTZ_ARGS, "--stress", "--stress-points", "400"], tmp_path)
    assert ds.max_von_mises.item() == pytest.approx(vm * p0, rel=1e-2)
    assert ds.max_von_mises_depth.item() == pytest.approx(s_vm * b, rel=1e-2)
    assert abs(ds.max_von_mises_x.item()) < 0.02 * b
    assert ds.max_shear.item() == pytest.approx(tau * p0, rel=1e-2)
    assert ds.max_shear_depth.item() == pytest.approx(s_tau * b, rel=1e-2)
    # default depth: 3 x the contact half-width
    assert ds.attrs["stress_grid_depth_mm"] == pytest.approx(3 * b, rel=1e-2)
    assert ds.max_von_mises.attrs["units"] == "MPa"
    assert ds.max_von_mises_depth.attrs["units"] == "mm"
    assert "von_mises" not in ds and "depth" not in ds.coords  # no fields without --fields


def test_stress_fields_with_fields_and_the_plot(flat_profile, tmp_path):
    b, p0 = hertz()
    ds = solve([flat_profile, *HERTZ_ARGS, "--stress", "--stress-depth", 2 * b,
                "--stress-points", 50, "--fields"], tmp_path)
    for name in ("von_mises", "sigma_x", "sigma_z", "tau_xz"):
        assert ds[name].dims == ("section", "depth", "x")
        assert ds[name].attrs["units"] == "MPa" and ds[name].attrs["long_name"]
    assert ds.depth.attrs["units"] == "mm"
    np.testing.assert_allclose(ds.depth.values, 2 * b * np.arange(1, 51) / 50)
    # on the axis (x nearest 0) sigma_z is McEwen's -p0 / sqrt(1 + s^2) to 1 %
    j = int(np.argmin(np.abs(ds.x.values)))
    s = ds.depth.values / b
    np.testing.assert_allclose(ds.sigma_z.values[0, :, j], -p0 / np.sqrt(1 + s**2), rtol=1e-2)
    assert ds.max_von_mises.item() == pytest.approx(float(ds.von_mises.max()), rel=1e-12)
    png = tmp_path / "vm.png"
    result = runner.invoke(app, ["plot", str(tmp_path / "out.nc"), "--section", "0",
                                 "--stress", "-o", str(png)])
    assert result.exit_code == 0, result.output
    assert png.stat().st_size > 10_000


def test_plot_stress_needs_the_field(flat_profile, tmp_path):
    solve([flat_profile, *HERTZ_ARGS, "--fields"], tmp_path)
    result = runner.invoke(app, ["plot", str(tmp_path / "out.nc"), "--section", "0",
                                 "--stress", "-o", str(tmp_path / "vm.png")])
    assert result.exit_code != 0
    assert "--stress --fields" in result.output
    assert not (tmp_path / "vm.png").exists()


def test_failed_sections_have_nan_maxima(tmp_path):
    rng = np.random.default_rng(3)
    z = 1e-4 * rng.standard_normal((3, 64))
    z[1, 5:50] = np.nan  # mostly invalid: skipped
    path = write_csv(tmp_path / "m.csv", z, header=["dx = 0.01 mm", "height_unit = mm"])
    ds = solve([path, "--g0", "5e-5", "--stress"], tmp_path)
    assert ds.status.values[1] != 0
    assert np.isnan(ds.max_von_mises.values[1]) and np.isnan(ds.max_shear_depth.values[1])
    assert np.isfinite(ds.max_von_mises.values[[0, 2]]).all()


def test_default_grid_is_graded_to_the_contact(flat_profile, tmp_path):
    ds = solve([flat_profile, *HERTZ_ARGS, "--stress", "--stress-points", 60, "--fields"],
               tmp_path)
    h = float(ds.x[1] - ds.x[0])
    half = int((ds.pressure.values[0] > 0).sum()) * h / 2  # one patch: its cells x h / 2
    z = ds.depth.values
    np.testing.assert_allclose(z, np.geomspace(0.05 * half, 3 * half, 60), rtol=1e-12)
    assert ds.attrs["stress_grid_depth_mm"] == pytest.approx(3 * half, rel=1e-12)
    assert ds.attrs["stress_depth_mm"].startswith("auto: geometric")
