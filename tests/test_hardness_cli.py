"""The hardness cap end to end: --hardness and [body1] hardness through the CLI.

The solver physics (fast == Clarabel, limits, KKT) is in test_hardness.py; here the
plumbing: the flag and the config key reach both backends, the file carries the plastic
variables with units, max_pressure never exceeds H, and the numbers written agree with
the fields they summarise and between the two backends.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from conftest import SAMPLE_DATA, solve, stderr_of
from typer.testing import CliRunner

from roughcli.cli import app

runner = CliRunner()
LINER = SAMPLE_DATA / "liner.h5"
CONFIG = SAMPLE_DATA.parent / "configs" / "paper-liner.toml"
# grey cast iron (the liner) on steel; H of cast iron (SPEC Sec. 10: 2-3 GPa)
CAST_IRON = ["--modulus1", "120e9", "--poisson1", "0.26"]
H = 2500.0


def _solve(tmp_path, name, *extra):
    """The liner (paper config) as cast iron, with fields."""
    return solve([LINER, "--config", CONFIG, *CAST_IRON, "--fields"], tmp_path, name, *extra)


def test_hardness_caps_pressure_and_reports_plastic_nodes(tmp_path):
    ds = _solve(tmp_path, "h.nc", "--hardness", str(H))
    assert float(ds.attrs["hardness1_MPa"]) == H
    assert np.all(ds["max_pressure"].values <= H)
    p = ds["pressure"].values
    plastic = ds["plastic"].values.astype(bool)
    np.testing.assert_array_equal(plastic, p == H)
    assert plastic.any(), "the liner's 4-5 GPa peaks must yield at 2.5 GPa"
    h = float(ds["x"].values[1] - ds["x"].values[0])
    np.testing.assert_allclose(ds["plastic_length"].values, h * plastic.sum(axis=1), rtol=1e-12)
    # largest plastic interference: -e on the plastic nodes
    e = ds["final_gap"].values
    expected = [float(np.max(-e[i][plastic[i]])) if plastic[i].any() else 0.0
                for i in range(p.shape[0])]
    np.testing.assert_allclose(ds["max_plastic_interference"].values, expected, rtol=1e-12)
    for name in ("plastic_length", "max_plastic_interference", "plastic"):
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]


def test_elastic_run_has_no_plastic_nodes_and_the_cap_lowers_the_force(tmp_path):
    elastic = _solve(tmp_path, "e.nc")
    capped = _solve(tmp_path, "h.nc", "--hardness", str(H))
    assert elastic.attrs["hardness1_MPa"] == "none (elastic)"
    assert np.all(elastic["plastic_length"].values == 0)
    assert elastic["max_pressure"].max() > H  # the elastic peaks lie above the hardness
    # same g0 (displacement control): where nodes yield the capped surface carries less
    # force; a section whose elastic peak stays below H is the elastic answer exactly
    yielded = capped["plastic_length"].values > 0
    assert yielded.any() and not yielded.all()
    fc, fe = capped["force"].values, elastic["force"].values
    assert np.all(fc[yielded] < fe[yielded])
    np.testing.assert_array_equal(fc[~yielded], fe[~yielded])
    assert np.all(elastic["max_pressure"].values[~yielded] <= H)


def test_config_key_equals_flag_and_backends_agree(tmp_path):
    config = tmp_path / "h.toml"
    config.write_text(CONFIG.read_text() + "\n")
    text = config.read_text()
    assert "[body1]" in text
    config.write_text(text.replace("[body1]", f"[body1]\nhardness = {H}"))
    r = runner.invoke(app, ["solve", str(LINER), "--config", str(config), *CAST_IRON,
                            "--fields", "-q", "-o", str(tmp_path / "c.nc")])
    assert r.exit_code == 0, r.output
    by_key = xr.load_dataset(tmp_path / "c.nc")
    by_flag = _solve(tmp_path, "f.nc", "--hardness", str(H))
    np.testing.assert_array_equal(by_key["pressure"].values, by_flag["pressure"].values)
    clarabel = _solve(tmp_path, "q.nc", "--hardness", str(H), "--solver", "clarabel")
    np.testing.assert_allclose(clarabel["force"].values, by_flag["force"].values, rtol=1e-6)
    np.testing.assert_array_equal(clarabel["plastic"].values, by_flag["plastic"].values)
    peak = float(by_flag["pressure"].max())
    assert float(np.max(np.abs(clarabel["pressure"].values - by_flag["pressure"].values))) <= 1e-5 * peak


@pytest.mark.parametrize("value", ["0", "-5", "nan", "inf"])
def test_impossible_hardness_is_one_line_exit_2(tmp_path, value):
    out = tmp_path / "x.nc"
    r = runner.invoke(app, ["solve", str(LINER), "--config", str(CONFIG), "--hardness", value,
                            "-o", str(out)])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--hardness" in lines[0] and "MPa" in lines[0], r.output
    assert not out.exists()


def test_areal_hardness_caps_the_map(tmp_path, small_map_h5):
    """--areal --hardness: p <= H everywhere, the plastic mask is p == H, and the scalars
    follow from the fields; a hardness above every elastic pressure changes nothing."""
    out_e, out_h = tmp_path / "e.nc", tmp_path / "h.nc"
    base = ["solve", str(small_map_h5), "--areal", "--mean-pressure", "200", "-q"]
    r = runner.invoke(app, [*base, "-o", str(out_e)])
    assert r.exit_code == 0, r.output
    elastic = xr.load_dataset(out_e)
    peak = float(elastic["max_pressure"])
    h = 0.5 * peak
    r = runner.invoke(app, [*base, "--hardness", str(h), "-o", str(out_h)])
    assert r.exit_code == 0, r.output
    capped = xr.load_dataset(out_h)
    p = capped["pressure"].values
    plastic = capped["plastic"].values.astype(bool)
    assert float(capped["max_pressure"]) <= h and plastic.any()
    np.testing.assert_array_equal(plastic, p == h)
    assert float(capped["plastic_fraction"]) == pytest.approx(plastic.mean(), rel=1e-12)
    e = capped["gap"].values
    assert float(capped["max_plastic_interference"]) == pytest.approx(float(np.max(-e[plastic])),
                                                                      rel=1e-12)
    # load control: the same force, carried by a wider contact
    assert float(capped["force"]) == pytest.approx(float(elastic["force"]), rel=1e-9)
    assert float(capped["contact_fraction"]) > float(elastic["contact_fraction"])
    out_hi = tmp_path / "hi.nc"
    r = runner.invoke(app, [*base, "--hardness", str(10 * peak), "-o", str(out_hi)])
    assert r.exit_code == 0, r.output
    high = xr.load_dataset(out_hi)
    assert not high["plastic"].values.any()
    np.testing.assert_array_equal(high["contact"].values, elastic["contact"].values)
    np.testing.assert_allclose(high["pressure"].values, elastic["pressure"].values,
                               atol=1e-6 * peak)


@pytest.mark.parametrize("pbar", ["2500", "2500.0001", "2600"])
def test_areal_mean_pressure_at_or_above_the_hardness_is_refused(tmp_path, small_map_h5, pbar):
    """solve --areal as sweep --areal: a mean pressure must stay below the hardness (at it
    the map is fully plastic; above it was refused as "`force` ... N exceeds hardness x map
    area", at it accepted with a section's full-contact message)."""
    out = tmp_path / "x.nc"
    r = runner.invoke(app, ["solve", str(small_map_h5), "--areal", "--mean-pressure", pbar,
                            "--hardness", "2500", "-o", str(out)])
    assert r.exit_code == 2
    assert stderr_of(r) == (f"roughcontact: error: --mean-pressure (loading.mean_pressure) "
                            f"{pbar} MPa must stay below the hardness 2500 MPa (a fully "
                            f"plastic map carries no more): lower --mean-pressure or raise "
                            f"--hardness\n")
    assert not out.exists()
