"""``solve --areal`` end to end through the CLI: layout, loading, sections, summary, plot, batch.

The physics of the areal solver is tested in test_areal.py; here the expected numbers
come from the inputs (mean pressure x area, pbar x section length), from a second path
(the section mode's own solve of the same row) or from a direct call of the library
(a plumbing check only).
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
from conftest import SAMPLE_DATA, small_heights_um, stderr_of, unwrap, write_h5

NY = NX = 64
DX, DY = 0.01, 0.02  # mm: dx != dy, so that a swapped spacing shows
AREA = NX * DX * NY * DY  # mm^2
LENGTH = NX * DX  # mm, one section
PBAR = 10.0  # MPa

GRID_VARS = ("pressure", "gap", "displacement", "contact")
SCALARS = ("force", "mean_pressure", "max_pressure", "contact_fraction", "mean_gap", "g0",
           "max_penetration", "max_complementarity", "status", "iterations", "solve_time")


ATTRS = {"dx": DX, "dy": DY, "length_unit": "mm", "height_unit": "um"}


@pytest.fixture
def map64(tmp_path):
    return write_h5(tmp_path / "m64.h5", {"heights": small_heights_um(NY, NX)}, attrs=ATTRS)


def _open(path):
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def test_load_control_layout_and_force(cli, map64, tmp_path):
    out = tmp_path / "a.nc"
    cli.ok("solve", map64, "--areal", "--mean-pressure", PBAR, "-o", out)
    ds = _open(out)
    assert ds.attrs["mode"] == "areal"
    assert dict(ds.sizes) == {"y": NY, "x": NX}
    for name in GRID_VARS:
        assert ds[name].dims == ("y", "x"), name
    for name in SCALARS + ("edge_load_share",):
        assert ds[name].dims == (), name
    assert ds["row_line_load"].dims == ("y",)
    for name in ds.variables:
        assert ds[name].attrs.get("units") or name == "status_message", name
        assert ds[name].attrs.get("long_name"), name
    assert "units" not in ds["status_message"].attrs  # text has no unit
    assert ds["pressure"].attrs["units"] == "MPa" and ds["force"].attrs["units"] == "N"
    assert ds["row_line_load"].attrs["units"] == "N/mm"
    # provenance, as the section mode writes it
    for key in ("source", "history", "input_file", "input_sha256", "contact_modulus_MPa",
                "boundary", "solver_tol", "radius_y1_mm", "radius_y2_mm", "mean_pressure_MPa"):
        assert key in ds.attrs, key
    force = float(ds["force"])
    assert force == pytest.approx(PBAR * AREA, rel=1e-9)  # 4.096 N
    assert float(ds["mean_pressure"]) == pytest.approx(PBAR, rel=1e-9)
    assert float(ds["row_line_load"].sum()) * DY == pytest.approx(force, rel=1e-12)
    np.testing.assert_allclose(ds["row_line_load"].values, ds["pressure"].values.sum(axis=1) * DX,
                               rtol=1e-12)
    np.testing.assert_allclose(ds["y"].values, np.arange(NY) * DY)
    np.testing.assert_allclose(ds["x"].values, (np.arange(NX) - (NX - 1) / 2) * DX)
    p = ds["pressure"].values
    assert float(ds["max_pressure"]) == p.max()
    assert np.array_equal(ds["contact"].values == 1, p > 0)
    assert float(ds["contact_fraction"]) == pytest.approx((p > 0).mean(), abs=0)
    assert float(ds["mean_gap"]) == pytest.approx(ds["gap"].values.mean(), rel=1e-12)
    assert int(ds["status"]) == 0 and 0 < float(ds["contact_fraction"]) < 1


def test_cli_matches_a_direct_solve_areal_call(cli, map64, tmp_path):
    """Plumbing only: the CLI's pressure is the library's on the same levelled map."""
    from roughcli.contact.areal import ArealOperator, areal_gap
    from roughcli.solvers.areal import solve_areal

    out = tmp_path / "a.nc"
    cli.ok("solve", map64, "--areal", "--mean-pressure", PBAR, "--radius2", 500, "-o", out)
    ds = _open(out)
    z = small_heights_um(NY, NX) * 1e-3  # mm
    yy, xx = np.meshgrid(np.arange(NY) * DY, np.arange(NX) * DX, indexing="ij")
    design = np.c_[np.ones(z.size), xx.ravel(), yy.ravel()]
    coef = np.linalg.lstsq(design, z.ravel(), rcond=None)[0]  # the plane, fitted here
    levelled = z - (design @ coef).reshape(z.shape)
    e_prime = 210e3 / (1 - 0.3**2)  # steel on steel: E' = 2 E / (1 - nu^2) / 2 per body
    op = ArealOperator(NX, NY, DX, DY, e_prime)
    sol = solve_areal(op, areal_gap(NX, NY, DX, DY, levelled, 500.0, math.inf),
                      force=PBAR * AREA, tol=1e-9)
    assert float(ds["force"]) == pytest.approx(sol.force, rel=1e-9)
    peak = sol.pressure.max()
    assert np.max(np.abs(ds["pressure"].values - sol.pressure)) <= 1e-6 * peak
    assert np.array_equal(ds["contact"].values == 1, sol.contact)


def test_areal_filter_is_the_iso_areal_gaussian_of_the_form_removed_map(cli, map64, tmp_path):
    """--areal --lambda-c: the map solved is the ISO 16610-61 roughness of the plane-removed
    map (plumbing: the areal Gaussian built here from its weighting function); --filter-ends
    discard is refused for the areal mode."""
    from scipy.ndimage import convolve1d

    from roughcli.contact.areal import ArealOperator, areal_gap
    from roughcli.solvers.areal import solve_areal

    lc = 0.16  # mm: 16 x-pixels, 8 y-pixels
    out = tmp_path / "f.nc"
    cli.ok("solve", map64, "--areal", "--mean-pressure", PBAR, "--radius2", 500,
           "--lambda-c", lc, "-o", out)
    ds = _open(out)
    z = small_heights_um(NY, NX) * 1e-3
    yy, xx = np.meshgrid(np.arange(NY) * DY, np.arange(NX) * DX, indexing="ij")
    design = np.c_[np.ones(z.size), xx.ravel(), yy.ravel()]
    levelled = z - (design @ np.linalg.lstsq(design, z.ravel(), rcond=None)[0]).reshape(z.shape)
    alpha = math.sqrt(math.log(2) / math.pi)

    def weights(step):  # ISO 16610-21 weighting, truncated at +-lambda_c
        t = np.arange(-int(lc / step), int(lc / step) + 1) * step
        w = np.exp(-np.pi * (t / (alpha * lc)) ** 2)
        return w / w.sum()

    ones = np.ones_like(levelled)
    num, den = levelled, ones
    for axis, step in ((1, DX), (0, DY)):  # separable, renormalised at the ends
        num = convolve1d(num, weights(step), axis=axis, mode="constant")
        den = convolve1d(den, weights(step), axis=axis, mode="constant")
    rough = levelled - num / den
    e_prime = 210e3 / (1 - 0.3**2)
    sol = solve_areal(ArealOperator(NX, NY, DX, DY, e_prime),
                      areal_gap(NX, NY, DX, DY, rough, 500.0, math.inf), force=PBAR * AREA)
    peak = sol.pressure.max()
    assert np.max(np.abs(ds["pressure"].values - sol.pressure)) <= 1e-6 * peak
    r = cli("solve", map64, "--areal", "--mean-pressure", PBAR, "--lambda-c", lc,
            "--filter-ends", "discard", "-o", tmp_path / "d.nc")
    assert r.exit_code == 2 and "renormalise" in stderr_of(r)
    assert not (tmp_path / "d.nc").exists()


def test_displacement_control(cli, map64, tmp_path):
    out = tmp_path / "a.nc"
    cli.ok("solve", map64, "--areal", "--g0", "2e-4", "-o", out)
    ds = _open(out)
    assert ds.attrs["control"] == "displacement"
    assert float(ds["g0"]) == 2e-4
    p = ds["pressure"].values
    force = float(ds["force"])
    assert force > 0
    assert force == pytest.approx(p.sum() * DX * DY, rel=1e-12)
    assert float(ds["mean_pressure"]) == pytest.approx(force / AREA, rel=1e-12)
    assert float(ds["row_line_load"].sum()) * DY == pytest.approx(force, rel=1e-12)
    # on contact the final gap closes, off it the gap is open (within the tolerance)
    gap = ds["gap"].values
    assert np.all(gap[p > 0] <= 1e-12) and np.all(gap[p == 0] >= -1e-12)


def test_radius_y_lowers_the_force_at_the_same_approach(cli, map64, tmp_path):
    """A counter-body curved in y too (a sphere) moves away from the outer rows: less force."""
    cli.ok("solve", map64, "--areal", "--g0", "2e-4", "--radius2", 50, "-o", tmp_path / "cyl.nc")
    cli.ok("solve", map64, "--areal", "--g0", "2e-4", "--radius2", 50, "--radius-y2", 50,
           "-o", tmp_path / "sph.nc")
    cyl, sph = _open(tmp_path / "cyl.nc"), _open(tmp_path / "sph.nc")
    assert sph.attrs["reduced_radius_y_mm"] == 50.0 and cyl.attrs["reduced_radius_y_mm"] == math.inf
    assert 0 < float(sph["force"]) < float(cyl["force"])


def test_sections_next_to_the_areal_solve(cli, map64, tmp_path):
    out = tmp_path / "a.nc"
    cli.ok("solve", map64, "--areal", "--mean-pressure", PBAR, "--sections", "0,0.2,0.4", "-o", out)
    ds = _open(out)
    assert ds.sizes["section"] == 3
    assert list(ds["section_y"].values) == [0.0, 0.2, 0.4]
    assert list(ds["section_row"].values) == [0, 10, 20]
    for name in ("section_force", "section_max_pressure", "section_contact_fraction",
                 "section_row_line_load", "section_force_ratio"):
        assert ds[name].dims == ("section",)
    # load control: each section carries pbar x its length
    np.testing.assert_allclose(ds["section_force"].values, PBAR * LENGTH, rtol=1e-9)
    rows = ds["section_row"].values
    np.testing.assert_array_equal(ds["section_row_line_load"].values,
                                  ds["row_line_load"].values[rows])
    np.testing.assert_allclose(ds["section_force_ratio"].values,
                               ds["section_force"].values / ds["row_line_load"].values[rows],
                               rtol=1e-12)
    # the same row through the section mode gives the same section (second path)
    sec = tmp_path / "s.nc"
    cli.ok("solve", map64, "--sections", "0.2", "--load", PBAR * LENGTH, "-o", sec)
    s = _open(sec)
    assert float(s["max_pressure"][0]) == pytest.approx(float(ds["section_max_pressure"][1]),
                                                        rel=1e-9)
    assert float(s["contact_fraction"][0]) == float(ds["section_contact_fraction"][1])


def test_section_mode_accepts_mean_pressure(cli, map64, tmp_path):
    out = tmp_path / "s.nc"
    cli.ok("solve", map64, "--sections", "0,0.3", "--mean-pressure", PBAR, "-o", out)
    assert list(_open(out)["row"].values) == [0, 15]
    ds = _open(out)
    np.testing.assert_allclose(ds["force"].values, PBAR * LENGTH, rtol=1e-9)
    assert ds.attrs["control"] == "load" and ds.attrs["mean_pressure_MPa"] == PBAR


def test_mean_pressure_from_the_config(cli, map64, tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text("[loading]\nmean_pressure = 10.0\n[body2]\nradius = 500.0\nradius_y = 500.0\n")
    out = tmp_path / "a.nc"
    cli.ok("solve", map64, "--areal", "--config", cfg, "-o", out)
    ds = _open(out)
    assert float(ds["force"]) == pytest.approx(PBAR * AREA, rel=1e-9)
    assert ds.attrs["radius_y2_mm"] == 500.0  # a number (issue 19), no longer the text
    both = tmp_path / "both.toml"
    both.write_text("[loading]\nmean_pressure = 10.0\ng0 = 1e-4\n")
    res = cli("solve", map64, "--areal", "--config", both, "-o", tmp_path / "b.nc")
    assert res.exit_code == 2
    assert "the config sets both loading.g0 and loading.mean_pressure" in unwrap(stderr_of(res))


def _refused(cli, tmp_path, args, message):
    before = {p.name for p in tmp_path.iterdir()}
    res = cli("solve", *args)
    err = stderr_of(res)
    assert res.exit_code == 2, err
    assert err.count("roughcontact: error:") == 1 and "Traceback" not in err
    assert message in unwrap(err)
    assert cli.new_files(before) == set()


def test_load_with_areal_is_refused(cli, map64, tmp_path):
    _refused(cli, tmp_path, [map64, "--areal", "--load", "30"],
             "--load is a section load in N/mm: with --areal give --mean-pressure MPA")


def test_periodic_with_g0_is_refused(cli, map64, tmp_path):
    msg = "give --mean-pressure (load control) with --boundary periodic"
    _refused(cli, tmp_path, [map64, "--areal", "--boundary", "periodic", "--g0", "1e-4"], msg)
    _refused(cli, tmp_path, [map64, "--areal", "--boundary", "periodic"], msg)  # g0 = auto


def test_two_loadings_and_stray_radius_y_are_refused(cli, map64, tmp_path):
    _refused(cli, tmp_path, [map64, "--areal", "--g0", "1e-4", "--mean-pressure", "10"],
             "give only one of --g0 (mm) and --mean-pressure (MPa)")
    _refused(cli, tmp_path, [map64, "--sections", "0", "--radius-y2", "10"],
             "--radius-y1/--radius-y2 are the y-z radii of the areal mode")


def test_single_profile_is_refused(cli, tmp_path):
    from conftest import write_csv

    prof = write_csv(tmp_path / "p.csv", small_heights_um(1, 48))
    _refused(cli, tmp_path, [prof, "--areal", "--mean-pressure", "10"],
             "is a single profile: the areal mode needs a map of at least 2 rows")


def test_memory_budget(cli, map64, tmp_path):
    """Estimate = 170 MiB + 90 B x nx x ny (free): 64^2 needs 170.35 MiB."""
    from roughcli.runs.areal import largest_square, memory_estimate

    assert memory_estimate(NX, NY, "free") == pytest.approx(170 + 90 * 4096 / 2**20)
    assert memory_estimate(2048, 2048, "free") <= 2048  # the 2048^2 in 2 GB
    assert largest_square(2048, "free") >= 2048
    _refused(cli, tmp_path, [map64, "--areal", "--mean-pressure", "10", "--memory-budget", "170.2"],
             "needs about 170 MiB, over the memory budget of 170 MiB: crop the map to at most "
             "about 48 x 48 points")  # floor(sqrt(0.2 MiB / 90 B)) = floor(48.3)
    _refused(cli, tmp_path, [map64, "--areal", "--mean-pressure", "10", "--memory-budget", "170.25"],
             "crop the map to at most about 53 x 53 points")  # sqrt(0.25 MiB / 90 B) = 53.97
    cli.ok("solve", map64, "--areal", "--mean-pressure", "10", "--memory-budget", "171",
           "-o", tmp_path / "ok.nc")


def test_summary_csv_and_json_parse_back(cli, map64, tmp_path):
    out = tmp_path / "a.nc"
    cli.ok("solve", map64, "--areal", "--mean-pressure", PBAR, "--sections", "0,0.4", "-o", out)
    ds = _open(out)
    res = cli("summary", out, "--format", "csv")
    assert res.exit_code == 0, stderr_of(res)
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert [r["kind"] for r in rows] == ["areal", "section", "section"]
    for name in ("force", "mean_pressure", "max_pressure", "contact_fraction", "mean_gap", "g0"):
        assert float(rows[0][name]) == float(ds[name]), name
    assert int(rows[0]["status"]) == int(ds["status"])
    for i, r in enumerate(rows[1:]):
        assert float(r["y"]) == float(ds["section_y"][i])
        assert float(r["section_force"]) == float(ds["section_force"][i])
        assert float(r["areal_row_line_load"]) == float(ds["section_row_line_load"][i])
        assert float(r["ratio"]) == float(ds["section_force_ratio"][i])
    res = cli("summary", out, "--format", "json")
    payload = json.loads(res.stdout)
    assert payload["mode"] == "areal" and payload["units"]["force"] == "N"
    assert payload["areal"]["force"] == float(ds["force"])
    assert [s["row"] for s in payload["sections"]] == [0, 20]
    # solve --summary csv prints the same
    again = cli("solve", map64, "--areal", "--mean-pressure", PBAR, "--sections", "0,0.4",
                "-o", tmp_path / "b.nc", "--format", "csv")
    assert list(csv.DictReader(io.StringIO(again.stdout)))[0]["force"] == rows[0]["force"]
    assert stderr_of(again).splitlines()[-1] == f"wrote {tmp_path / 'b.nc'}"  # stderr only
    table = cli("summary", out)
    assert table.exit_code == 0
    # the human table goes to stderr, stdout stays empty (data only with csv/json)
    assert table.stdout == ""
    assert "sections vs the areal rows" in stderr_of(table) and "ratio" in stderr_of(table)


def test_plot_of_an_areal_result(cli, map64, tmp_path):
    from roughcli.plots.areal import areal_figure

    out = tmp_path / "a.nc"
    cli.ok("solve", map64, "--areal", "--mean-pressure", PBAR, "--sections", "0,0.4", "-o", out)
    png = tmp_path / "a.png"
    res = cli("plot", out, "-o", png, "-q")
    assert res.exit_code == 0, stderr_of(res)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fig = areal_figure(_open(out))
    assert len(fig.axes) == 4  # map, colour bar, line loads, ratio
    refused = cli("plot", out, "--section", "0", "-o", tmp_path / "b.png")
    assert refused.exit_code == 2 and "--section applies to section results" in stderr_of(refused)


def test_batch_areal_on_two_maps(cli, map64, tmp_path):
    other = write_h5(tmp_path / "m40x48.h5", {"heights": small_heights_um(40, 48, seed=3)},
                     attrs=ATTRS)
    out = tmp_path / "b.nc"
    res = cli("batch", "--areal", map64, other, "--mean-pressure", PBAR, "-o", out, "-q")
    assert res.exit_code == 0, stderr_of(res)
    ds = _open(out)
    assert ds.attrs["mode"] == "areal" and dict(ds.sizes) == {"file": 2}
    assert list(ds["ny"].values) == [64, 40] and list(ds["nx"].values) == [64, 48]
    np.testing.assert_allclose(ds["force"].values, [PBAR * AREA, PBAR * 40 * DY * 48 * DX],
                               rtol=1e-9)
    assert list(ds["file_status"].values) == ["ok", "ok"]
    assert "input_sha256" in ds.attrs["per_file_attributes"].split()
    rows = list(csv.DictReader(io.StringIO(cli("summary", out, "--format", "csv").stdout)))
    assert [float(r["force"]) for r in rows] == list(ds["force"].values)
    refused = cli("batch", "--areal", map64, "--load", "3", "-o", tmp_path / "c.nc")
    assert refused.exit_code == 2 and not (tmp_path / "c.nc").exists()


def _cli_peak_rss_mib(tmp_path, n: int, *args) -> float:
    """Peak RSS [MiB] of ``roughcontact <command> MAP <options> -o o.nc -q`` in a fresh
    process, MAP a self-affine map of n x n points (steel, flat)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from conftest import rough_map_um

    import roughcli

    path = write_h5(tmp_path / "m.h5", rough_map_um(n, n, seed=4), dx=0.8 / n)
    prog = ("import resource, subprocess, sys; "
            "subprocess.run(sys.argv[1:], check=True); "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    cmd = [sys.executable, "-c", prog, sys.executable, "-m", "roughcli", args[0], str(path),
           *args[1:], "-o", str(tmp_path / "o.nc"), "-q"]
    # a fixed environment, not this process's: a Dask cluster started by an earlier test
    # in this process left MALLOC_TRIM_THRESHOLD_ in it, which lowered the peak by 20 %
    env = {"PYTHONPATH": str(Path(roughcli.__file__).resolve().parents[1]),
           "PATH": os.environ.get("PATH", "/usr/bin:/bin"), "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=tmp_path,
                         env=env)
    return int(out.stdout.split()[-1]) / 1024  # KiB -> MiB


def test_memory_estimate_within_20_percent_of_measured_rss(tmp_path):
    # the --memory-budget estimate against the peak RSS of a real CLI areal solve in a
    # fresh process (a 512^2 self-affine map at 10 MPa, steel, flat): within 20 %
    from roughcli.runs.areal import memory_estimate

    measured = _cli_peak_rss_mib(tmp_path, 512, "solve", "--areal", "--mean-pressure", "10")
    assert abs(memory_estimate(512, 512, "free") - measured) <= 0.2 * measured, measured


def test_sweep_memory_estimate_covers_the_measured_rss(tmp_path):
    # a 12-step sweep holds more than one solve (the previous step, the predicted start,
    # the stiffness solve, the fits): the --memory-budget estimate of a sweep covers its
    # measured peak (the solve's estimate was below it), by at most 50 % on this map
    # (its peak depends on the map and the steps: 229 MiB here, 270 MiB for the
    # self-affine map of benchmarks/areal_memory.py --sweep 1:100:log12 --sizes 512)
    from roughcli.runs.areal import memory_estimate

    measured = _cli_peak_rss_mib(tmp_path, 512, "sweep", "--areal", "--mean-pressures",
                                 "1:100:log12")
    estimate = memory_estimate(512, 512, "free", sweep=True)
    assert measured <= estimate <= 1.5 * measured, (measured, estimate)


def test_flow_factor_memory_estimate_within_20_percent_of_measured_rss(tmp_path):
    # sweep --areal --flow-factors holds the areal solve and the flow solve's factor at
    # once: the --memory-budget estimate counts both (one step of a 512^2 map: measured
    # 546 MiB, against 182 MiB without flow factors)
    from roughcli.runs.areal import memory_estimate

    measured = _cli_peak_rss_mib(tmp_path, 512, "sweep", "--areal", "--mean-pressures", "20",
                                 "--flow-factors")
    assert abs(memory_estimate(512, 512, "free", flow_factors=True) - measured) \
        <= 0.2 * measured, measured
    # what the sweep is checked against adds the sweep's own term: still a cover
    sweep = memory_estimate(512, 512, "free", flow_factors=True, sweep=True)
    assert measured <= sweep <= 1.5 * measured, (measured, sweep)


def test_a_sweep_with_flow_factors_counts_them_in_the_budget(cli, tmp_path):
    # the liner's areal sweep alone is estimated at 365 MiB, with its flow factors at
    # about 1068 MiB: a 500 MiB budget refuses only the latter, before anything is solved
    liner = SAMPLE_DATA / "liner.h5"
    before = {p.name for p in tmp_path.iterdir()}
    res = cli("sweep", liner, "--areal", "--mean-pressures", "10,20", "--flow-factors",
              "--memory-budget", "500", "-o", "f.nc")
    err = unwrap(stderr_of(res))
    assert res.exit_code == 2, err
    assert ("'liner.h5': an areal sweep of the whole 702 x 702 map (free boundary) with its "
            "flow factors needs about") in err
    assert "over the memory budget of 500 MiB: crop the map to at most about" in err
    assert cli.new_files(before) == set()


def test_a_sweep_is_checked_against_the_sweeps_estimate(cli, tmp_path):
    # the liner's areal solve is estimated at 212 MiB, its sweep at 365 MiB: a 300 MiB
    # budget refuses the sweep before anything is solved (it was accepted, and a 2048^2
    # sweep peaked at 1.6 x its budget); benchmarks/areal_memory.py --sweep measures it
    liner = SAMPLE_DATA / "liner.h5"
    before = {p.name for p in tmp_path.iterdir()}
    res = cli("sweep", liner, "--areal", "--mean-pressures", "10,20", "--memory-budget", "300",
              "-o", "s.nc")
    err = unwrap(stderr_of(res))
    assert res.exit_code == 2, err
    assert err == ("roughcontact: error: 'liner.h5': an areal sweep of the whole 702 x 702 map "
                   "(free boundary) needs about 365 MiB, over the memory budget of 300 MiB: crop "
                   "the map to at most about 394 x 394 points, or raise --memory-budget "
                   "(solver.memory_budget)\n")
    assert cli.new_files(before) == set()


def test_a_budget_below_the_solver_base_says_so(cli, map64, tmp_path):
    _refused(cli, tmp_path, [map64, "--areal", "--mean-pressure", "10", "--memory-budget", "10"],
             "no map fits (the solver alone needs about 170 MiB); raise --memory-budget "
             "(solver.memory_budget) to at least 171 MiB for this one")
