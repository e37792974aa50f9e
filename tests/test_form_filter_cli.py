"""Form removal, ISO filters and despiking through ``roughcontact solve`` and ``info``.

References: an exact circular cylinder written here (radius known), numpy's lstsq for the
plane, the ISO 16610-21 truncation (+-lambda_c) for the discarded ends, closed-form moments
of a cosine (Sq = A/sqrt 2, Sa = 2A/pi, Ssk = 0, Sku = 3/2) and the Gaussian transmission
2^-(lambda_c/lambda)^2 (50 % at the cut-off).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import rough_map_um as rough_map
from conftest import solve, write_csv
from typer.testing import CliRunner

from roughcli.cli import app
from roughcli.surface.filters import separate_profile

runner = CliRunner()
DX = 0.01  # mm


def header(dx=DX):
    return [f"dx = {dx!r} mm", "height_unit = mm"]


def test_cylinder_liner_equals_flat_map(tmp_path):
    rough = rough_map(ny=16, nx=128) * 1e-3  # mm
    ny, nx = rough.shape
    radius = 50.0  # mm, a bore: the surface curves up across the rows (cylinder-x)
    y = (np.arange(ny) * DX)[:, None]
    y0 = 0.3 * (ny - 1) * DX
    bore = radius - np.sqrt(radius**2 - (y - y0) ** 2)  # the exact circle, not its parabola
    flat = write_csv(tmp_path / "flat.csv", rough, header=header(DX))
    liner = write_csv(tmp_path / "liner.csv", rough + bore, header=header(DX))
    common = ["--g0", "1e-4", "--form", "cylinder-x"]
    a = solve([flat, *common], tmp_path, "flat.nc")
    b = solve([liner, *common], tmp_path, "liner.nc")
    assert (a.status.values == 0).all() and (b.status.values == 0).all()
    np.testing.assert_allclose(b.force.values, a.force.values, rtol=1e-6)
    # the fitted radius: exact circle, half-width w = 0.075 mm, bias (3/14)(w/R)^2 ~ 5e-7
    assert b.attrs["form"] == "cylinder-x"
    r_flat = float(a.attrs["form_radius_mm"]) if a.attrs["form_radius_mm"] != "n/a" else math.inf
    k_flat = 1.0 / (2.0 * r_flat)
    k = 1.0 / (2.0 * float(b.attrs["form_radius_mm"]))
    assert k - k_flat == pytest.approx(1.0 / (2.0 * radius), rel=1e-4)
    # the plane alone leaves the bore in: the answer differs
    c = solve([liner, "--g0", "1e-4"], tmp_path, "plane.nc")
    assert np.max(np.abs(c.force.values / a.force.values - 1)) > 1e-2


def _plane_removed(z):
    ny, nx = z.shape
    yy, xx = np.mgrid[0:ny, 0:nx] * DX
    a = np.column_stack([np.ones(z.size), xx.ravel(), yy.ravel()])
    coef, *_ = np.linalg.lstsq(a, z.ravel(), rcond=None)
    return z - (a @ coef).reshape(z.shape)


def test_lambda_c_is_the_height_that_is_solved(tmp_path):
    z = rough_map(ny=6, nx=128) * 1e-3
    path = write_csv(tmp_path / "m.csv", z, header=header())
    ds = solve([path, "--all-sections", "--g0", "5e-5", "--lambda-c", "0.1", "--fields"], tmp_path)
    levelled = _plane_removed(z)
    expected = separate_profile(levelled, DX, lambda_c=0.1).roughness  # plumbing check
    np.testing.assert_allclose(ds.height.values, expected, rtol=0, atol=1e-12)
    assert not np.allclose(ds.height.values, levelled, atol=1e-6)  # the filter did something
    assert ds.attrs["lambda_c_mm"] == 0.1 and ds.attrs["lambda_s_mm"] == "none"
    assert ds.attrs["filter_ends"] == "renormalise" and "16610-21" in ds.attrs["filter"]
    assert "renormalised" in ds.attrs["filter_end_correction"]
    assert ds.sizes["x"] == 128


def test_filter_ends_discard_cuts_lambda_c_off_each_end(tmp_path):
    z = rough_map(ny=4, nx=128) * 1e-3
    path = write_csv(tmp_path / "m.csv", z, header=header())
    ds = solve([path, "--g0", "5e-5", "--lambda-c", "0.1", "--filter-ends", "discard",
                "--fields"], tmp_path)
    m = 10  # ISO 16610-21 weighting truncated at +- lambda_c = 10 pixels
    assert ds.sizes["x"] == 128 - 2 * m
    expected = separate_profile(_plane_removed(z), DX, lambda_c=0.1).roughness[:, m:-m]
    np.testing.assert_allclose(ds.height.values, expected, atol=1e-12)
    assert ds.attrs["filter_ends"] == "discard"
    assert ds.attrs["filter_x_range_mm"].startswith(f"{m * DX:.9g} to {(127 - m) * DX:.9g}")


def test_despike_counts_per_section(tmp_path):
    z = rough_map(ny=4, nx=128) * 1e-3
    sq = float(np.sqrt(np.mean(z**2)))
    spiky = z.copy()
    spiky[2, [20, 60, 100]] += 30 * sq  # three single-point spikes on row 2
    path = write_csv(tmp_path / "m.csv", spiky, header=header())
    ds = solve([path, "--g0", "5e-5", "--despike", "5"], tmp_path)
    assert ds.despiked_points.values.tolist() == [0, 0, 3, 0]
    assert ds.filled_points.values.tolist() == [0, 0, 3, 0]
    assert ds.attrs["despike_sigma"] == 5.0
    off = solve([path, "--g0", "5e-5"], tmp_path, "off.nc")
    assert off.despiked_points.values.tolist() == [0, 0, 0, 0]
    assert off.attrs["despike_sigma"] == "off"


def test_level_mean_with_form_is_refused(tmp_path):
    path = write_csv(tmp_path / "m.csv", rough_map(ny=4, nx=64) * 1e-3, header=header())
    result = runner.invoke(app, ["solve", str(path), "--level", "mean", "--form", "sphere",
                                 "-o", str(tmp_path / "o.nc")])
    assert result.exit_code == 2
    assert "--level mean replaces the form fit" in result.output
    assert not (tmp_path / "o.nc").exists()


def test_info_raw_form_removed_filtered_on_a_cosine(tmp_path):
    # 22 full periods of 50 pixels, symmetric about the map's centre, on a tilted plane.
    nx, ny, period = 1100, 3, 50
    dx = 1e-3  # mm; lambda = 0.05 mm
    amp = 2e-4  # mm
    i = np.arange(nx)
    wave = amp * np.cos(2 * np.pi * (i - (nx - 1) / 2) / period)
    tilt = 3e-4 * (i * dx)
    z = np.tile(wave + tilt, (ny, 1))
    path = write_csv(tmp_path / "cos.csv", z, header=header(dx))
    result = runner.invoke(app, ["info", str(path), "--format", "json", "--lambda-c", "0.05",
                                 "--filter-ends", "discard"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    s = d["surfaces"]
    form = s["form_removed"]
    assert form["sq_mm"] == pytest.approx(amp / math.sqrt(2), rel=1e-9)
    assert form["sa_mm"] == pytest.approx(2 * amp / math.pi, rel=2e-3)  # midpoint rule, h^2
    assert form["ssk"] == pytest.approx(0.0, abs=1e-9)
    assert form["sku"] == pytest.approx(1.5, rel=1e-9)
    # raw: about the mean only, the tilt is still in
    raw_sq = math.sqrt(amp**2 / 2 + np.var(tilt))
    assert s["raw"]["sq_mm"] == pytest.approx(raw_sq, rel=1e-3)
    # filtered at lambda_c = lambda: transmission 50 %, the roughness is half the cosine
    f = s["filtered"]
    assert f["sq_mm"] == pytest.approx(0.5 * amp / math.sqrt(2), rel=1e-4)
    assert f["sku"] == pytest.approx(1.5, rel=1e-4)
    assert f["n_points"] == ny * (nx - 2 * 50)
