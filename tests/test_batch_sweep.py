"""roughcontact batch --loads / --approaches: each file x section x step in one dataset.

The expected values are the per-file ``sweep`` results (another code path: one file,
one solver, no batch stacking) and a fresh, uninterrupted batch for ``--resume``.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import xarray as xr
from conftest import interrupt_after_first_file, noise_maps, stderr_of
from typer.testing import CliRunner

from roughcli.cli import app
from roughcli.config import build_config
from roughcli.errors import ConfigError
from roughcli.io.output import write_netcdf
from roughcli.runs.batch import load_batch, run_batch
from roughcli.runs.sweep import run_sweep

runner = CliRunner()
LOADS = [0.2, 0.5, 1.0, 2.0]  # N/mm on sections of L = 0.256 mm (pbar 0.8 to 8 MPa)
SHAPES = [(20, 128), (15, 128)]  # with --every 5: 4 and 3 sections


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    return noise_maps(tmp_path_factory.mktemp("maps"), SHAPES, seed=200)


@pytest.fixture(scope="module")
def cfg():
    return build_config(None, sections__every=5, solver__name="fast", solver__workers=1)


@pytest.fixture(scope="module")
def swept(maps, cfg):
    return run_batch(maps, cfg, workers=1, loads=LOADS)


def _values(ds):
    return {k: ds[k].values for k in ds.variables if k != "solve_time"}


def test_batch_sweep_equals_the_sweep_of_each_file(swept, maps, cfg):
    ds = swept
    assert ds["force"].dims == ("file", "section", "step")
    assert ds["kappa"].dims == ("file", "section")
    assert ds["load"].dims == ("step",) and ds["step"].dims == ("step",)
    np.testing.assert_array_equal(ds["load"].values, LOADS)
    assert list(ds["n_sections"].values) == [4, 3]
    for i, path in enumerate(maps):
        one = run_sweep(path, cfg, loads=LOADS)
        n = one.sizes["section"]
        assert int(ds["n_sections"].values[i]) == n
        from roughcli.results.contact_laws import LAW_ATTRS

        for name in one.data_vars:
            if name == "solve_time" or name in LAW_ATTRS:  # the laws: per sweep file only
                continue
            got = ds[name].values[i, :n]
            np.testing.assert_array_equal(got, one[name].values, err_msg=name)
            assert ds[name].attrs.get("units") == one[name].attrs.get("units"), name  # text: none
        for name in ("row", "y"):
            np.testing.assert_array_equal(ds[name].values[i, :n], one[name].values)
        assert ds["input_sha256"].values[i] == hashlib.sha256(path.read_bytes()).hexdigest()
    # the shorter file is padded: no section 3, status -1 on every step
    assert np.all(ds["status"].values[1, 3] == -1) and np.isnan(ds["force"].values[1, 3]).all()
    np.testing.assert_allclose(ds["force"].values[0], np.broadcast_to(LOADS, (4, 4)), rtol=1e-9)
    assert ds.attrs["sweep_control"] == "load"
    assert '"sweep.loads": [0.2, 0.5, 1.0, 2.0]' in ds.attrs["batch_config"]


def test_batch_sweep_on_a_pool_in_chunks_is_the_same(swept, maps, cfg):
    pooled = run_batch(maps, cfg, workers=2, section_chunk=2, loads=LOADS)
    a, b = _values(swept), _values(pooled)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_interrupted_batch_sweep_resumes_to_the_fresh_result(swept, maps, cfg, tmp_path):
    def stop_after_first(i, n, rec):
        if i == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as info:
        run_batch(maps, cfg, workers=1, loads=LOADS, on_file_done=stop_after_first)
    out = tmp_path / "partial.nc"
    write_netcdf(info.value.partial_dataset, out, overwrite=False)
    assert list(load_batch(out)["file"].values) == [str(maps[0])]
    statuses = []
    resumed = run_batch(maps, cfg, workers=1, loads=LOADS, resume_from=out,
                        on_file_done=lambda i, n, rec: statuses.append(rec.status))
    assert statuses == ["skipped", "ok"]  # same name and SHA-256: not solved again
    write_netcdf(resumed, out, overwrite=True)
    back, fresh = _values(load_batch(out)), _values(swept)
    assert back.keys() == fresh.keys()
    for name in fresh:
        if fresh[name].dtype.kind in "fc":
            np.testing.assert_array_equal(back[name], fresh[name], err_msg=name)
        else:
            assert [str(v) for v in back[name].ravel()] == [str(v) for v in fresh[name].ravel()], name


def test_resume_with_other_steps_or_without_a_sweep_is_refused(swept, maps, cfg, tmp_path):
    out = tmp_path / "s.nc"
    write_netcdf(swept, out, overwrite=False)
    with pytest.raises(ConfigError, match=r"sweep\.loads = \[0\.2, 0\.5, 1\.0, 2\.0\] there, "
                                          r"\[0\.2, 0\.5\] now"):
        run_batch(maps, cfg, workers=1, loads=[0.2, 0.5], resume_from=out)
    with pytest.raises(ConfigError, match=r"sweep\.loads"):
        run_batch(maps, cfg.with_values(loading__load=1.0, loading__g0=None), workers=1,
                  resume_from=out)


def test_cli_batch_sweep_interrupt_then_resume(maps, tmp_path, monkeypatch):
    import roughcli.runs.batch as batch_module

    out = tmp_path / "r.nc"
    args = ["batch", *map(str, maps), "--every", "5", "--solver", "fast", "-o", str(out),
            "--workers", "1", "--loads", "0.2,0.5,1,2"]
    real = interrupt_after_first_file(monkeypatch, batch_module, "run_batch")
    r = runner.invoke(app, [*args, "-q"])
    assert r.exit_code == 130 and "--resume" in r.output
    assert list(load_batch(out)["file"].values) == [str(maps[0])]
    monkeypatch.setattr(batch_module, "run_batch", real)
    r = runner.invoke(app, [*args, "--resume"])
    assert r.exit_code == 0, r.output
    assert "sweep of 4 steps" in r.output
    ds = load_batch(out)
    assert list(ds["file"].values) == [str(p) for p in maps]
    assert ds["stiffness"].dims == ("file", "section", "step")
    assert np.all(ds["stiffness"].values[0, :4] > 0)


def test_cli_batch_approach_sweep(maps, tmp_path):
    out = tmp_path / "a.nc"
    r = runner.invoke(app, ["batch", str(maps[0]), "--every", "5", "-o", str(out), "-q",
                            "--workers", "1", "--approaches", "-2e-4,-4e-4"])
    assert r.exit_code == 0, r.output
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        np.testing.assert_array_equal(ds["approach"].values, [-2e-4, -4e-4])
        np.testing.assert_array_equal(ds["g0"].values[0], np.broadcast_to([-2e-4, -4e-4], (4, 2)))
        assert ds.attrs["control"] == "displacement"


@pytest.mark.parametrize("extra, match", [
    (["--loads", "1", "--load", "1"], "only one of --g0, --load, --mean-pressure, --loads"),
    (["--loads", "1", "--approaches", "-1e-4"], "only one of --g0, --load, --mean-pressure, --loads"),
    (["--loads", "1", "--fields"], "not fields"),
    (["--loads", "1:2"], "START:STOP"),
    (["--loads", "-1,2"], "non-negative"),
])
def test_cli_batch_sweep_bad_options(maps, tmp_path, extra, match):
    out = tmp_path / "b.nc"
    r = runner.invoke(app, ["batch", str(maps[0]), "-o", str(out), *extra])
    assert r.exit_code == 2, r.output
    assert match in r.output
    assert not out.exists()


def test_summary_of_a_batch_sweep_lists_every_file_section_and_step(swept, tmp_path):
    import csv
    import io

    out = tmp_path / "s.nc"
    write_netcdf(swept, out, overwrite=False)
    r = runner.invoke(app, ["summary", str(out), "-f", "csv"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    assert len(rows) == (4 + 3) * len(LOADS)  # padding left out
    ds = swept
    for r_ in rows:
        f = [str(v) for v in ds["file"].values].index(r_["file"])
        i = list(ds["row"].values[f]).index(int(r_["row"]))
        j = int(r_["step"])
        assert float(r_["force"]) == float(ds["force"].values[f, i, j])
        assert float(r_["stiffness"]) == float(ds["stiffness"].values[f, i, j])
    r = runner.invoke(app, ["summary", str(out)])
    assert r.exit_code == 0 and "2 files: sweep over 4 loads" in stderr_of(r)
