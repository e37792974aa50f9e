"""`roughcontact summary` and the NetCDF layout it reads: every format parses back and
matches the values in the file (opened with xarray and the h5netcdf engine)."""

import csv
import io
import json
import math

import numpy as np
import pytest
import xarray as xr
from conftest import CONFIGS, solve_to, stderr_of
from conftest import SAMPLE_DATA as SAMPLE
from typer.testing import CliRunner

import roughcli.cli.summary  # noqa: F401  (registers `summary` until cli/__init__ imports it)
from roughcli.cli import app
from roughcli.results.report import SUMMARY_COLUMNS

runner = CliRunner()


@pytest.fixture(scope="module")
def liner(tmp_path_factory):
    """The liner at the paper's y = 0, 0.4 and 0.8 mm, with fields, compressed."""
    out = tmp_path_factory.mktemp("summary") / "liner.nc"
    return solve_to([SAMPLE / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
                   "--sections", "0,0.4,0.8", "--solver", "clarabel", "--fields",
                   "--compress"], out)


@pytest.fixture(scope="module")
def failed(tmp_path_factory):
    """The paper's wavy profile with a solve that stops after one iteration."""
    out = tmp_path_factory.mktemp("summary") / "failed.nc"
    return solve_to([SAMPLE / "paper-wavy-64.csv", "--config", CONFIGS / "paper-wavy.toml",
                   "--solver", "clarabel", "--max-iter", "1"], out)


def _open(path):
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def test_csv_parses_back_to_the_netcdf_values(liner):
    res = runner.invoke(app, ["summary", str(liner), "--format", "csv"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    ds = _open(liner)
    # every column of the table whose variable the file has (stress only with --stress)
    assert list(rows[0]) == [c for c, (v, _) in SUMMARY_COLUMNS.items() if v in ds.variables]
    assert "max_von_mises" not in rows[0] and "despiked_points" in rows[0]
    assert len(rows) == ds.sizes["section"] == 3
    for i, row in enumerate(rows):
        for col, (var, _) in SUMMARY_COLUMNS.items():
            if var not in ds.variables:
                continue
            value = ds[var].values[i]
            if col == "status_message":
                assert row[col] == str(value) == "converged"
            elif col in ("row", "iterations", "status"):
                assert int(row[col]) == int(value)
            else:  # repr round trip: exactly the stored float
                assert float(row[col]) == float(value), col
    assert [int(r["row"]) for r in rows] == [0, 351, 701]
    # the paper's magnitudes for the liner (SPEC Sec. 8): tens of N/mm, GPa peaks
    assert all(20 < float(r["force"]) < 60 for r in rows)
    assert all(2000 < float(r["max_pressure"]) < 9000 for r in rows)


def test_json_parses_back_with_units_and_parameters(liner):
    res = runner.invoke(app, ["summary", str(liner), "-f", "json"])
    assert res.exit_code == 0, res.output
    payload = json.loads(res.stdout)
    ds = _open(liner)
    # the units of the columns the file has (no stress columns without --stress), text
    # columns (status_message) without a unit (issue 20)
    present = set(payload["sections"][0])
    assert payload["units"] == {col: unit for col, (_, unit) in SUMMARY_COLUMNS.items()
                                if col in present and col != "status_message"}
    assert "max_von_mises" not in payload["units"] and "status_message" in present
    assert payload["units"]["force"] == ds.force.attrs["units"] == "N/mm"
    for i, section in enumerate(payload["sections"]):
        assert section["force"] == float(ds.force.values[i])
        assert section["max_pressure"] == float(ds.max_pressure.values[i])
        assert section["y"] == float(ds.y.values[i])
        assert section["row"] == int(ds.row.values[i])
    params = payload["parameters"]
    assert params["contact_modulus_MPa"] == pytest.approx(230769.23, rel=1e-7)
    assert params["g0_mm"] == 9e-05
    assert params["solver"] == "clarabel"
    assert params["input_sha256"] == ds.attrs["input_sha256"]
    assert set(params) == set(ds.attrs)


def test_failed_section_is_nan_in_csv_and_null_in_json(failed):
    rows = list(csv.DictReader(io.StringIO(
        runner.invoke(app, ["summary", str(failed), "-f", "csv"]).stdout)))
    assert math.isnan(float(rows[0]["force"]))
    assert int(rows[0]["status"]) != 0
    assert "user_limit" in rows[0]["status_message"]
    section = json.loads(runner.invoke(app, ["summary", str(failed), "-f", "json"]).stdout)[
        "sections"][0]
    assert section["force"] is None and section["max_pressure"] is None
    assert section["highest_asperity"] == pytest.approx(9.5578e-4, rel=1e-4)  # still known


def test_table_shows_sections_and_parameters(liner):
    res = runner.invoke(app, ["summary", str(liner)])
    assert res.exit_code == 0, res.output
    assert res.stdout == ""  # the human table is not data: it goes to stderr
    out = stderr_of(res)
    ds = _open(liner)
    assert "liner.h5: displacement control" in out
    for i in range(3):
        assert f"{ds.force.values[i]:.4g}" in out
        assert f"{ds.y.values[i]:.4f}" in out
    assert "run parameters" in out
    for key in ("contact_modulus_MPa", "reduced_radius_mm", "reference_length_mm", "g0_mm",
                "input_sha256", "levelling"):
        assert key in out
    assert ds.attrs["input_sha256"] in out


def test_every_variable_and_coordinate_has_units_and_long_name(liner):
    ds = _open(liner)
    names = list(ds.variables)
    assert {"x", "y", "row", "pressure", "initial_gap", "final_gap", "force"} <= set(names)
    for name in names:
        attrs = ds[name].attrs
        if name == "status_message":  # text: no units attribute (CF's "1" is dimensionless)
            assert "units" not in attrs
        else:
            assert attrs.get("units"), f"{name} has no units"
        assert attrs.get("long_name"), f"{name} has no long_name"
    assert ds.pressure.attrs["units"] == "MPa" and ds.x.attrs["units"] == "mm"
    assert ds.contact_fraction.attrs["units"] == "1"


def test_compressed_file_reads_back_the_same_numbers(liner, tmp_path):
    plain = solve_to([SAMPLE / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
                    "--sections", "0.4", "--solver", "clarabel", "--fields"], tmp_path / "p.nc")
    a, b = _open(liner).isel(section=[1]), _open(plain)
    for name in ("force", "max_pressure", "pressure", "initial_gap"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    with xr.open_dataset(liner, engine="h5netcdf") as ds:
        assert ds.pressure.encoding["zlib"] is True and ds.pressure.encoding["complevel"] == 4


def test_summary_errors(tmp_path):
    res = runner.invoke(app, ["summary", str(tmp_path / "none.nc")])
    assert res.exit_code == 2
    assert "roughcontact: error: result file" in res.output and "does not exist" in res.output
    res = runner.invoke(app, ["summary", str(SAMPLE / "liner.h5")])
    assert res.exit_code == 2 and "is not a roughcontact result" in res.output
    res = runner.invoke(app, ["summary", str(SAMPLE / "liner.h5"), "--format", "xml"])
    assert res.exit_code == 2
