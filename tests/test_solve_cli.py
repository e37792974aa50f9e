"""`roughcontact solve` end to end: the paper's Table 2, Hertz, KKT, the NetCDF layout."""

import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
from conftest import (
    CONFIGS,
    SOLVERS,
    SPEC_TABLE2,
    STEEL_E_PRIME,
    rough_map_um,
    solve,
    write_csv,
    write_h5,
)
from conftest import SAMPLE_DATA as SAMPLE
from typer.testing import CliRunner

from roughcli.cli import app
from roughcli.results.sections import VARIABLE_ATTRS

runner = CliRunner()


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("n", [64, 256, 1024])
def test_table2_through_the_cli(n, solver, tmp_path):
    ds = solve([SAMPLE / f"paper-wavy-{n}.csv", "--config", CONFIGS / "paper-wavy.toml",
                "--solver", solver], tmp_path)
    force, pmax, half = SPEC_TABLE2[n]
    assert ds.force.item() == pytest.approx(force, rel=1e-3)
    assert ds.max_pressure.item() == pytest.approx(pmax, rel=5e-3)
    # SPEC Sec. 7: the half-extent of the exact contact set
    assert ds.contact_half_width.item() == pytest.approx(half, abs=1e-4)
    assert ds.status.item() == 0
    assert ds.attrs["reference_length_mm"] == 1.0
    assert ds.attrs["solver"] == solver


@pytest.mark.parametrize("solver", SOLVERS)
def test_hertz_line_contact_through_the_cli(solver, tmp_path):
    # A smooth flat profile under a cylinder: load control, N = 2048.
    n, radius, load = 2048, 10.0, 200.0
    b = math.sqrt(8 * load * radius / (math.pi * STEEL_E_PRIME))
    p0 = 2 * load / (math.pi * b)
    profile = write_csv(tmp_path / "flat.csv", np.zeros(n), dx=f"{4 * b / n!r} mm",
                        height_unit="mm")
    ds = solve([profile, "--radius1", radius, "--radius2", "inf", "--load", load,
                "--level", "none", "--solver", solver, "--fields"], tmp_path)
    assert ds.max_pressure.item() == pytest.approx(p0, rel=5e-3)
    assert ds.contact_half_width.item() == pytest.approx(b, rel=1e-2)
    assert ds.force.item() == pytest.approx(load, rel=1e-9)
    # the whole distribution, not just the peak
    x = ds.x.values
    exact = p0 * np.sqrt(np.clip(1 - (x / b) ** 2, 0, None))
    assert np.max(np.abs(ds.pressure.values[0] - exact)) < 0.03 * p0


@pytest.mark.parametrize("solver", SOLVERS)
def test_kkt_conditions_on_the_liner_sections(solver, tmp_path):
    ds = solve([SAMPLE / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
                "--sections", "0.2,0.6", "--solver", solver, "--fields"], tmp_path)
    p, e = ds.pressure.values, ds.final_gap.values
    depth = np.max(-ds.initial_gap.values, axis=1)
    tol = ds.attrs["solver_tol"]
    assert np.all(p >= 0)
    assert np.all(np.max(-e, axis=1) <= tol * depth)  # no penetration
    on = p > 0
    assert np.all(np.abs(e[on]) <= tol * np.repeat(depth, on.sum(axis=1)))
    assert np.all(p[e > tol * depth[:, None]] == 0)  # p = 0 exactly where the gap is open
    np.testing.assert_allclose(ds.max_penetration.values, np.max(np.maximum(-e, 0), axis=1))
    # force = h * sum(p)
    h = ds.x.values[1] - ds.x.values[0]
    np.testing.assert_allclose(ds.force.values, h * p.sum(axis=1), rtol=1e-12)
    # u = e - g
    np.testing.assert_allclose(ds.displacement.values, e - ds.initial_gap.values, atol=1e-15)


#: The liner sample's five sections (configs/paper-liner.toml, g0 = 0.2 Sq), measured with
#: `roughcontact solve sample_data/liner.h5 --config configs/paper-liner.toml --format csv`
#: and identical (to the printed digits) with --solver fast and --solver clarabel:
#: row -> (force [N/mm], max pressure [MPa], highest asperity [mm]). For comparison only,
#: SPEC Sec. 8's measured liner has forces of 31 to 48 N/mm, peaks of 6.4e-4 to 9.0e-4 mm
#: and max pressures of 5181 to 8689 MPa; the synthetic sample is of that order.
LINER_SHA256 = "37f050b79e456ca03a301a1a010e877b7f002e940a6f9acd45ba0514d48daa81"
LINER_SECTIONS = {
    0: (36.26791552955756, 3383.9939137638125, 5.988504524921827e-4),
    175: (35.35324186805123, 4414.791282170389, 6.411730436114133e-4),
    351: (34.32744873199114, 4689.147621235649, 6.281793642405466e-4),
    526: (31.86470206796056, 4847.971048122765, 6.195756842650606e-4),
    701: (36.145438797632764, 4543.7824175106925, 6.298147419326829e-4),
}


@pytest.mark.parametrize("solver", SOLVERS)
def test_liner_sample_gives_its_measured_numbers(solver, tmp_path):
    ds = solve([SAMPLE / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
                "--solver", solver], tmp_path)
    assert ds.attrs["input_sha256"] == LINER_SHA256  # the sample these numbers belong to
    assert list(ds.row.values) == list(LINER_SECTIONS)
    np.testing.assert_allclose(ds.y.values, np.array(list(LINER_SECTIONS)) * 0.8 / 701,
                               rtol=1e-12)
    expected = np.array(list(LINER_SECTIONS.values()))
    np.testing.assert_allclose(ds.force.values, expected[:, 0], rtol=1e-6)
    np.testing.assert_allclose(ds.max_pressure.values, expected[:, 1], rtol=1e-6)
    np.testing.assert_allclose(ds.highest_asperity.values, expected[:, 2], rtol=1e-9)


def test_netcdf_layout_and_attributes(tmp_path):
    ds = solve([SAMPLE / "paper-wavy-64.csv", "--config", CONFIGS / "paper-wavy.toml",
                "--fields"], tmp_path)
    for name in list(ds.data_vars) + list(ds.coords):
        assert ds[name].attrs.get("units", "") == VARIABLE_ATTRS[name][0], name
        assert ds[name].attrs["long_name"] == VARIABLE_ATTRS[name][1], name
    assert ds.force.attrs["units"] == "N/mm"
    assert "units" not in ds["status_message"].attrs  # text has no unit (issue 20)
    assert ds.pressure.dims == ("section", "x")
    a = ds.attrs
    assert a["source"].startswith("roughcontact ")
    assert a["history"].split(": ", 1)[1].startswith("roughcontact ")
    import hashlib

    assert a["input_sha256"] == hashlib.sha256((SAMPLE / "paper-wavy-64.csv").read_bytes()).hexdigest()
    assert a["contact_modulus_MPa"] == pytest.approx(STEEL_E_PRIME)
    # numbers stored as numbers (issue 19: these were the strings '20.0', ...)
    assert a["reduced_radius_mm"] == 1 / (1 / 20 + 1 / 50)
    assert (a["radius1_mm"], a["radius2_mm"]) == (20.0, 50.0)
    assert a["g0_mm"] == -0.01 and a["control"] == "displacement"
    assert a["reference_length_mm"] == 1.0
    for key in ("modulus1_Pa", "poisson1", "radius1_mm", "modulus2_Pa", "poisson2",
                "radius2_mm", "solver", "solver_tol", "levelling", "boundary"):
        assert key in a


def test_default_output_path_is_input_stem_in_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["solve", str(SAMPLE / "paper-wavy-64.csv"), "--config",
                            str(CONFIGS / "paper-wavy.toml"), "-q"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "paper-wavy-64.contact.nc").is_file()


def test_section_rule_takes_the_nearest_row(tmp_path):
    # 0.4 mm on the 702-point 0.8 mm grid is halfway between rows 350 and 351: take 351.
    ds = solve([SAMPLE / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
                "--sections", "0.4", "--solver", "clarabel"], tmp_path)
    assert ds.row.item() == 351
    assert ds.y.item() == pytest.approx(351 * 0.8 / 701)


def test_every_and_all_sections(tmp_path):
    path = write_h5(tmp_path / "m.h5", rough_map_um(ny=9, nx=64), dx=0.01, dy=0.02)
    ds = solve([path, "--every", 4, "--g0", 0.0], tmp_path, "every.nc")
    assert list(ds.row.values) == [0, 4, 8]
    np.testing.assert_allclose(ds.y.values, [0.0, 0.08, 0.16])
    ds = solve([path, "--all-sections", "--g0", 0.0], tmp_path, "all.nc")
    assert ds.sizes["section"] == 9


def test_workers_do_not_change_the_numbers(tmp_path):
    path = write_h5(tmp_path / "m.h5", rough_map_um(ny=12, nx=96), dx=0.005, dy=0.005)
    a = solve([path, "--all-sections", "--workers", 1, "--g0", 0.0], tmp_path, "w1.nc")
    b = solve([path, "--all-sections", "--workers", 2, "--g0", 0.0], tmp_path, "w2.nc")
    for name in ("force", "max_pressure", "contact_fraction", "g0", "row"):
        np.testing.assert_array_equal(a[name].values, b[name].values)


def test_g0_auto_is_a_fifth_of_sq(tmp_path):
    ds = solve([SAMPLE / "liner.h5", "--sections", "0.4", "--solver", "clarabel"], tmp_path)
    assert ds.attrs["sq_mm"] == pytest.approx(0.45e-3, rel=1e-3)
    assert ds.g0.item() == pytest.approx(0.2 * ds.attrs["sq_mm"])
    assert ds.attrs["g0_rule"].startswith("auto: 0.2 x Sq")


def test_version_and_module_entry_point():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.startswith("roughcontact ")
    out = subprocess.run([sys.executable, "-m", "roughcli", "--version"], capture_output=True,
                         text=True, check=True)
    assert out.stdout == r.output


def test_installed_script_smoke(tmp_path):
    exe = shutil.which("roughcontact") or str(
        __import__("pathlib").Path(sys.executable).parent / "roughcontact")
    out = tmp_path / "wavy.nc"
    proc = subprocess.run([exe, "solve", str(SAMPLE / "paper-wavy-64.csv"), "--config",
                           str(CONFIGS / "paper-wavy.toml"), "-o", str(out), "--format", "csv"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    header, row = proc.stdout.strip().splitlines()
    values = dict(zip(header.split(","), row.split(",")))
    assert float(values["force"]) == pytest.approx(856.7, rel=1e-3)
    history = xr.open_dataset(out, engine="h5netcdf").attrs["history"]
    assert "solve " in history and "paper-wavy-64.csv" in history and "--format csv" in history
