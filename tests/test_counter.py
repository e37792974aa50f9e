"""Rough on rough (--counter, SPEC Sec. 13): the composite z1 + z2 against a flat.

Expected values: the symmetry of the composite (swapping the files changes nothing),
Hertz's sphere written here (a measured ball against a flat map), the variance of a sum
of independent maps, exact bilinear values of a plane, and SHA-256 by hashlib.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
import xarray as xr
from conftest import rough_map_um, stderr_of, write_h5
from test_conductance import E_STAR, sphere_map
from typer.testing import CliRunner

runner = CliRunner()


def _map(path, z, dx=0.005):
    return write_h5(path, {"heights": z},
                    attrs={"dx": dx, "dy": dx, "length_unit": "mm", "height_unit": "mm"})


def _pair(tmp_path, n=48):
    a = _map(tmp_path / "liner.h5", rough_map_um(n, n, sq_um=0.6, seed=3) * 1e-3)
    b = _map(tmp_path / "ring.h5", rough_map_um(n, n, sq_um=0.4, seed=11) * 1e-3)
    return a, b


def _cfg(**values):
    from roughcli.config import build_config

    return build_config(None, **values)


def test_swapping_the_files_gives_the_same_forces(tmp_path):
    from roughcli.runs.areal import prepare_areal, run_areal
    from roughcli.runs.pipeline import run

    a, b = _pair(tmp_path)
    g0 = -0.0004
    areal = []
    for first, second in ((a, b), (b, a)):
        prep = prepare_areal(first, _cfg(body2__surface=str(second), loading__g0=g0))
        areal.append(run_areal(prep).scalars["force"])
    assert areal[0] > 0
    assert areal[1] == pytest.approx(areal[0], rel=1e-12)
    sections = []
    for first, second in ((a, b), (b, a)):
        res = run(first, _cfg(body2__surface=str(second), loading__g0=g0,
                              sections__positions=[0.05, 0.1, 0.2]))
        sections.append(res.dataset["force"].values)
    assert sections[0].min() > 0
    np.testing.assert_allclose(sections[1], sections[0], rtol=1e-12)


def test_measured_ball_against_flat_map_is_hertz(tmp_path):
    """SPEC 9's Hertz sphere from a ball map and a flat map (each file in either role)."""
    from roughcli.runs.areal import prepare_areal, run_areal

    n, dx, radius, force = 256, 0.002, 10.0, 20.0
    ball = sphere_map(tmp_path / "ball.h5", n, dx, radius)
    flat = _map(tmp_path / "flat.h5", np.zeros((n, n)), dx)
    area = (n * dx) ** 2
    a = (3 * force * radius / (4 * E_STAR)) ** (1 / 3)
    p0 = 3 * force / (2 * math.pi * a * a)
    for first, second in ((ball, flat), (flat, ball)):
        cfg = _cfg(body2__surface=str(second), input__level="none",
                   loading__mean_pressure=force / area)
        res = run_areal(prepare_areal(first, cfg))
        s = res.scalars
        assert s["force"] == pytest.approx(force, rel=1e-9)
        a_num = math.sqrt(s["contact_fraction"] * area / math.pi)
        assert abs(a_num - a) <= dx  # within one pixel, as tests/test_areal.py
        assert -s["g0"] == pytest.approx(a * a / radius, rel=0.01)
        assert s["max_pressure"] == pytest.approx(p0, rel=0.02)


def test_composite_sq_of_independent_maps(tmp_path):
    """Sq_c^2 = Sq1^2 + Sq2^2 + 2 <z1 z2>; for independent white-noise maps of N pixels the
    cross term has standard deviation Sq1 Sq2 / sqrt(N), so |Sq_c^2 - Sq1^2 - Sq2^2| stays
    below 2 x 5 Sq1 Sq2 / sqrt(N) (five standard deviations; the plane fit removes 3 of N
    degrees of freedom, negligible)."""
    from roughcli.runs.pipeline import prepare

    n = 128
    rng1, rng2 = np.random.default_rng(101), np.random.default_rng(202)
    z1, z2 = 0.6e-3 * rng1.standard_normal((n, n)), 0.4e-3 * rng2.standard_normal((n, n))
    a, b = _map(tmp_path / "a.h5", z1), _map(tmp_path / "b.h5", z2)
    prep = prepare(a, _cfg(body2__surface=str(b), sections__all=True))
    sq1, sq2 = float(z1.std()), float(z2.std())
    bound = 10 * sq1 * sq2 / math.sqrt(n * n)
    assert abs(prep.sq**2 - sq1**2 - sq2**2) <= bound
    assert prep.sq == pytest.approx(math.hypot(sq1, sq2), rel=0.03)
    # and the composite is exactly the sum on the common grid (plane-free white noise)
    solved = np.stack([prep.missing[k].heights for k in range(n)])
    zc = z1 + z2
    y, x = np.mgrid[0:n, 0:n] * 0.005
    design = np.column_stack([np.ones(n * n), x.ravel(), y.ravel()])
    r = zc.ravel() - design @ np.linalg.lstsq(design, zc.ravel(), rcond=None)[0]
    np.testing.assert_allclose(solved.ravel(), r, atol=1e-15)


def test_bilinear_placement_of_a_plane_is_exact():
    from roughcli.surface.composite import place_counter

    ny2, nx2, d2 = 40, 50, 0.003
    y2, x2 = np.mgrid[0:ny2, 0:nx2] * d2
    z2 = 0.01 + 0.002 * x2 - 0.003 * y2
    shift = (-0.0104, -0.0071)  # mm: not a whole pixel of either grid
    placed = place_counter(z2, np.ones_like(z2, bool), d2, d2, (20, 30), 0.0025, 0.0025,
                           shift)
    assert placed.rule == "bilinear" and placed.valid.all()
    y1, x1 = np.mgrid[0:20, 0:30] * 0.0025
    expect = 0.01 + 0.002 * (x1 - shift[0]) - 0.003 * (y1 - shift[1])
    np.testing.assert_allclose(placed.heights, expect, rtol=0, atol=1e-15)
    whole = place_counter(z2, np.ones_like(z2, bool), d2, d2, (10, 10), d2, d2, (-2 * d2, -d2))
    assert whole.rule == "exact"
    np.testing.assert_array_equal(whole.heights, z2[1:11, 2:12])


def test_output_records_both_files_and_hashes(tmp_path, monkeypatch):
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    a, b = _pair(tmp_path)
    res = runner.invoke(app, ["sweep", str(a), "--counter", str(b), "--areal",
                              "--mean-pressures", "1,10,50", "-o", "s.nc", "-q"])
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(tmp_path / "s.nc") as ds:
        at = ds.attrs
        assert at["input_file"] == str(a) and at["counter_file"] == str(b)
        assert at["input_sha256"] == hashlib.sha256(a.read_bytes()).hexdigest()
        assert at["counter_sha256"] == hashlib.sha256(b.read_bytes()).hexdigest()
        assert at["counter_resampling"].startswith("exact")
        assert "composite" in at["surface"]
        assert float(ds["sigma"]) == pytest.approx(at["composite_sq_mm"], rel=1e-6)
    res = runner.invoke(app, ["solve", str(a), "--counter", str(b), "--sections", "0.1",
                              "-o", "c.nc", "-q"])
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(tmp_path / "c.nc") as ds:
        assert ds.attrs["counter_sha256"] == hashlib.sha256(b.read_bytes()).hexdigest()
    res = runner.invoke(app, ["sweep", str(a), "--counter", str(b), "--sections", "0.1",
                              "--loads", "0.5,1", "-o", "w.nc", "-q"])
    assert res.exit_code == 0, stderr_of(res)


@pytest.mark.parametrize("args, message", [
    (["--counter-shift", "0.1,0"], "the counter 'ring.h5' covers x = 0.1 to 0.335 mm, y = 0 "
                                   "to 0.235 mm of the first map after --counter-shift, not "
                                   "the whole "
                                   "first map (x = 0 to 0.235 mm, y = 0 to 0.235 mm): change "
                                   "--counter-shift (body2.shift) or crop the first map"),
    (["--counter-shift", "1,2,3"], "--counter-shift (body2.shift) = [1.0, 2.0, 3.0]: give two "
                                   "lengths X,Y in mm"),
])
def test_cli_counter_refusals(tmp_path, monkeypatch, args, message):
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    a, b = _pair(tmp_path)
    res = runner.invoke(app, ["solve", str(a), "--counter", str(b), "--areal", "--g0",
                              "-0.0004", *args])
    assert res.exit_code == 2, stderr_of(res)
    err = stderr_of(res)
    assert message in " ".join(err.split())
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 3
    assert not list(tmp_path.glob("*.nc"))


def test_a_missing_counter_file_is_named_as_the_counter(tmp_path, monkeypatch):
    # was "input file 'nosuch.h5' does not exist" (reviewer): the input was there
    from roughcli.cli import app

    monkeypatch.chdir(tmp_path)
    a, _ = _pair(tmp_path)
    res = runner.invoke(app, ["solve", str(a), "--counter", "nosuch.h5", "--sections", "0.1",
                              "-o", "c.nc"])
    assert res.exit_code == 2, stderr_of(res)
    assert stderr_of(res).strip() == ("roughcontact: error: counter-body file (--counter, "
                                      "body2.surface) 'nosuch.h5' does not exist: check the "
                                      "path")
    assert not list(tmp_path.glob("*.nc"))


def test_shift_without_counter_refused():
    from roughcli.errors import ParameterError

    with pytest.raises(ParameterError, match=r"give --counter FILE \(body2.surface\) too"):
        _cfg(body2__shift=[0.0, 0.0])


def test_counter_from_the_config_file(tmp_path, monkeypatch):
    """`[body2] surface` and `shift` in a TOML config act like --counter/--counter-shift."""
    from roughcli.config import build_config
    from roughcli.runs.areal import prepare_areal, run_areal

    monkeypatch.chdir(tmp_path)
    a, b = _pair(tmp_path)
    (tmp_path / "rr.toml").write_text('[body2]\nsurface = "ring.h5"\nshift = [0.0, 0.0]\n'
                                      '[loading]\ng0 = -0.0004\n', encoding="utf-8")
    from_file = run_areal(prepare_areal(a, build_config(tmp_path / "rr.toml")))
    from_flags = run_areal(prepare_areal(a, _cfg(body2__surface=str(b), loading__g0=-0.0004)))
    assert from_file.scalars["force"] == from_flags.scalars["force"]
    assert from_file.attrs["counter_file"] == "ring.h5"


def test_counter_on_another_grid_is_interpolated(tmp_path):
    """A counter sampled at 4 um under a 5 um map: bilinear, recorded; a plane counter
    (removed by the default plane form) leaves the first map's forces unchanged."""
    from roughcli.runs.areal import prepare_areal, run_areal

    a, _ = _pair(tmp_path)
    y2, x2 = np.mgrid[0:70, 0:70] * 0.004
    plane = _map(tmp_path / "plane.h5", 1e-3 * (0.5 + 0.2 * x2 - 0.1 * y2), dx=0.004)
    prep = prepare_areal(a, _cfg(body2__surface=str(plane), body2__shift=[-0.01, -0.02],
                                 loading__g0=-0.0004))
    with_plane = run_areal(prep)
    alone = run_areal(prepare_areal(a, _cfg(loading__g0=-0.0004)))
    assert with_plane.attrs["counter_resampling"].startswith("bilinear")
    assert with_plane.attrs["counter_shift_mm"] == "-0.01, -0.02"
    assert with_plane.scalars["force"] == pytest.approx(alone.scalars["force"], rel=1e-9)
