"""roughcontact batch: many files -> one (file, section) dataset; local pool and Dask."""

from __future__ import annotations

import builtins

import numpy as np
import pytest
import xarray as xr
from conftest import interrupt_after_first_file, noise_maps
from typer.testing import CliRunner

import roughcli.cli.batch  # noqa: F401  (registers `batch` until cli/__init__ imports it)
from roughcli.cli import app
from roughcli.config import build_config
from roughcli.errors import ConfigError, InputFileError, InputFormatError, MissingDependencyError
from roughcli.io.output import write_netcdf
from roughcli.results.sections import VARIABLE_ATTRS
from roughcli.runs.batch import expand_inputs, load_batch, run_batch
from roughcli.runs.batch_dataset import BATCH_VARIABLE_ATTRS
from roughcli.runs.executors import DASK_MISSING_MESSAGE
from roughcli.runs.pipeline import file_sha256, run

SOLVER = "fast"  # the CLI's default backend
# (ny, nx): with --every 5 these give 4, 5 and 4 sections; the last map is shorter in x.
SHAPES = [(20, 128), (24, 128), (20, 96)]
runner = CliRunner()


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    return noise_maps(tmp_path_factory.mktemp("maps"), SHAPES, seed=100)


@pytest.fixture(scope="module")
def cfg():
    return build_config(None, sections__every=5, solver__name=SOLVER)


@pytest.fixture(scope="module")
def pool_result(maps, cfg):
    return run_batch(maps, cfg, workers=2, section_chunk=2)


def _comparable(ds):
    ds = ds.drop_vars("solve_time")
    ds.attrs = {k: v for k, v in ds.attrs.items() if k != "history"}
    return ds


# --- inputs ------------------------------------------------------------------------------


def test_expand_inputs_globs_list_files_and_duplicates(maps, tmp_path):
    folder = maps[0].parent
    listing = folder / "paths.txt"
    listing.write_text("# measurements of sample A\nmap1.h5\n\n  map0.h5  \nmap*.h5\n")
    got = expand_inputs([str(folder / "map2.h5"), f"@{listing}"])
    assert got == [folder / "map2.h5", folder / "map1.h5", folder / "map0.h5"]
    assert expand_inputs([str(folder / "map?.h5")]) == maps


def test_expand_inputs_glob_without_match(tmp_path):
    with pytest.raises(InputFileError, match=r"'.*nothing\*\.h5' matches no file"):
        expand_inputs([str(tmp_path / "nothing*.h5")])


def test_expand_inputs_missing_list_file(tmp_path):
    with pytest.raises(InputFileError, match=r"list of inputs .*absent\.txt' does not exist"):
        expand_inputs([f"@{tmp_path / 'absent.txt'}"])


def test_expand_inputs_empty_list_file(tmp_path):
    (tmp_path / "empty.txt").write_text("# nothing yet\n")
    with pytest.raises(InputFileError, match="no input files"):
        expand_inputs([f"@{tmp_path / 'empty.txt'}"])


# --- the dataset -------------------------------------------------------------------------


def test_layout_numbers_and_attrs(pool_result, maps, cfg):
    ds = pool_result
    assert ds.sizes == {"file": 3, "section": 5}
    assert list(ds["file"].values) == [str(p) for p in maps]
    assert list(ds["n_sections"].values) == [4, 5, 4]
    assert list(ds["file_status"].values) == ["ok"] * 3
    assert list(ds["input_sha256"].values) == [file_sha256(p) for p in maps]
    # each file's numbers are exactly those of `solve` on that file alone
    for i, p in enumerate(maps):
        one = run(p, cfg).dataset
        k = one.sizes["section"]
        for name in ("force", "max_pressure", "contact_fraction", "g0", "y"):
            np.testing.assert_array_equal(ds[name].values[i, :k], one[name].values)
        np.testing.assert_array_equal(ds["row"].values[i, :k], [0, 5, 10, 15, 20][:k])
    assert 20 < float(ds["force"].values[0, 0]) < 60  # N/mm, the liner's magnitude
    # padding: the files with 4 sections
    assert np.isnan(ds["force"].values[0, 4]) and ds["row"].values[0, 4] == -1
    assert ds["status"].values[2, 4] == -1 and ds["status_message"].values[2, 4] == ""
    assert ds["status"].attrs["flag_meanings"].startswith("no_section converged")
    for name in ("force", "max_pressure", "g0", "y", "row", "status"):
        assert ds[name].attrs["units"] == VARIABLE_ATTRS[name][0]
        assert ds[name].attrs["long_name"] == VARIABLE_ATTRS[name][1]
    for name in BATCH_VARIABLE_ATTRS:
        assert ds[name].attrs["units"] == BATCH_VARIABLE_ATTRS[name][0]
    # common run attributes are global, the differing ones per file
    assert ds.attrs["solver"] == SOLVER
    assert ds.attrs["contact_modulus_MPa"] == pytest.approx(230769.23, rel=1e-6)
    assert "sq_mm" in ds.attrs["per_file_attributes"].split()
    assert ds["sq_mm"].dims == ("file",) and ds["sq_mm"].attrs["units"] == "mm"
    assert ds["input_shape"].values.tolist() == ["20 x 128", "24 x 128", "20 x 96"]
    assert "input_shape" not in ds.attrs


def test_one_worker_equals_the_pool(pool_result, maps, cfg):
    serial = run_batch(maps, cfg, workers=1)
    xr.testing.assert_identical(_comparable(serial), _comparable(pool_result))


def test_fields_are_padded_along_point(maps, cfg, tmp_path):
    ds = run_batch(maps, cfg.with_values(output__fields=True), workers=1)
    assert ds.sizes["point"] == 128
    assert ds["pressure"].dims == ("file", "section", "point")
    assert np.isnan(ds["x"].values[2, 96:]).all() and np.isfinite(ds["x"].values[2, :96]).all()
    assert ds["pressure"].values[0, 0].max() == pytest.approx(ds["max_pressure"].values[0, 0])
    write_netcdf(ds, tmp_path / "fields.nc")  # and it round-trips through resume
    again = run_batch(maps, cfg.with_values(output__fields=True), workers=1,
                      resume_from=tmp_path / "fields.nc")
    xr.testing.assert_identical(_comparable(again), _comparable(ds))


# --- Dask --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed", reason="needs the dask extra: pip install roughcli[dask]")
    # processes=False: two in-process workers start in well under a second here; with
    # processes=True each worker is a fresh interpreter (~5 s on this machine).
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cl:
        yield cl


def test_dask_cluster_gives_the_pools_result(cluster, pool_result, maps, cfg):
    import distributed

    with distributed.Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        ds = run_batch(maps, cfg, executor=client, section_chunk=2)
    xr.testing.assert_identical(_comparable(ds), _comparable(pool_result))


def test_dask_by_address(cluster, pool_result, maps, cfg):
    ds = run_batch(maps, cfg, executor=cluster.scheduler_address)
    xr.testing.assert_identical(_comparable(ds), _comparable(pool_result))


def test_cli_dask_address_writes_the_same_file(cluster, maps, tmp_path):
    args = [*map(str, maps), "--every", "5", "--solver", SOLVER, "-q"]
    r1 = runner.invoke(app, ["batch", *args, "-o", str(tmp_path / "pool.nc"), "--workers", "2"])
    r2 = runner.invoke(app, ["batch", *args, "-o", str(tmp_path / "dask.nc"),
                             "--dask", cluster.scheduler_address])
    assert r1.exit_code == 0, r1.output
    assert r2.exit_code == 0, r2.output
    xr.testing.assert_identical(_comparable(load_batch(tmp_path / "dask.nc")),
                                _comparable(load_batch(tmp_path / "pool.nc")))


def _hide_dask(monkeypatch):
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name.split(".")[0] in ("dask", "distributed"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)


def test_missing_dask_is_a_clear_error(monkeypatch, maps, cfg):
    _hide_dask(monkeypatch)
    with pytest.raises(MissingDependencyError, match=r"--dask needs dask and distributed: "
                                                     r"pip install 'roughcli\[dask\]'"):
        run_batch(maps, cfg, executor="dask-local")


def test_cli_missing_dask(monkeypatch, maps, tmp_path):
    _hide_dask(monkeypatch)
    out = tmp_path / "r.nc"
    r = runner.invoke(app, ["batch", str(maps[0]), "-o", str(out), "--dask", "local"])
    assert r.exit_code == 2
    assert DASK_MISSING_MESSAGE in r.output
    assert not out.exists()


# --- resume ------------------------------------------------------------------------------


def test_resume_solves_only_the_new_files(pool_result, maps, cfg, tmp_path):
    out = tmp_path / "r.nc"
    first = run_batch(maps[:2], cfg, workers=1)
    write_netcdf(first, out)
    seen = []
    ds = run_batch(maps, cfg, workers=1, resume_from=out,
                   on_file_done=lambda i, n, rec: seen.append((rec.name, rec.status)))
    assert seen == [(str(maps[0]), "skipped"), (str(maps[1]), "skipped"), (str(maps[2]), "ok")]
    # the first two were not solved again: their solve times are the stored ones
    np.testing.assert_array_equal(ds["solve_time"].values[:2], first["solve_time"].values)
    xr.testing.assert_identical(_comparable(ds), _comparable(pool_result))
    assert len(ds.attrs["history"].splitlines()) == 2


def test_resume_resolves_a_changed_file_in_place(maps, cfg, tmp_path):
    copies = []
    for p in maps[:2]:
        q = tmp_path / p.name
        q.write_bytes(p.read_bytes())
        copies.append(q)
    first = run_batch(copies, cfg, workers=1)
    write_netcdf(first, tmp_path / "r.nc")
    (tmp_path / "new").mkdir()
    new = noise_maps(tmp_path / "new", [(20, 128)], seed=7)[0]  # a new measurement ...
    copies[0].write_bytes(new.read_bytes())  # ... under the same name
    seen = []
    ds = run_batch(copies, cfg, workers=1, resume_from=tmp_path / "r.nc",
                   on_file_done=lambda i, n, rec: seen.append(rec.status))
    assert sorted(seen) == ["ok", "skipped"]
    assert list(ds["file"].values) == [str(q) for q in copies]
    assert ds["input_sha256"].values[0] == file_sha256(copies[0])
    assert ds["force"].values[0, 0] != first["force"].values[0, 0]
    assert ds["force"].values[1, 0] == first["force"].values[1, 0]


def test_resume_with_other_options_is_refused(maps, cfg, tmp_path):
    write_netcdf(run_batch(maps[:1], cfg, workers=1), tmp_path / "r.nc")
    other = cfg.with_values(sections__every=4)
    with pytest.raises(ConfigError, match=r"--resume: .*sections\.every = 5 there, 4 now"):
        run_batch(maps, other, workers=1, resume_from=tmp_path / "r.nc")


def test_resume_from_a_solve_file_is_refused(maps, cfg, tmp_path):
    write_netcdf(run(maps[0], cfg).dataset, tmp_path / "one.nc")
    with pytest.raises(InputFormatError, match="is not a batch results file"):
        run_batch(maps, cfg, workers=1, resume_from=tmp_path / "one.nc")


def test_cli_resume_appends(maps, tmp_path):
    out = tmp_path / "r.nc"
    base = ["batch", "--every", "5", "--solver", SOLVER, "-q", "-o", str(out)]
    assert runner.invoke(app, [*base, str(maps[0])]).exit_code == 0
    r = runner.invoke(app, [*base, *map(str, maps), "--resume"])
    assert r.exit_code == 0, r.output
    assert list(load_batch(out)["file"].values) == [str(p) for p in maps]
    r = runner.invoke(app, [*base, *map(str, maps)])
    assert r.exit_code == 2 and "exists: pass --overwrite" in r.output
    r = runner.invoke(app, [*base, *map(str, maps), "--resume", "--overwrite"])
    assert r.exit_code == 2 and "give only one of --resume" in r.output


def test_interruption_keeps_the_finished_files(maps, cfg):
    def stop_after_first(i, n, rec):
        if i == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as info:
        run_batch(maps, cfg, workers=1, on_file_done=stop_after_first)
    partial = info.value.partial_dataset
    assert list(partial["file"].values) == [str(maps[0])]
    assert partial["n_sections"].values[0] == 4


# --- unreadable files, --strict, bad globs -----------------------------------------------


@pytest.fixture()
def with_bad_file(maps, tmp_path):
    bad = tmp_path / "broken.h5"
    bad.write_bytes(b"this is not an HDF5 file")
    return [maps[0], bad, tmp_path / "absent.h5", maps[2]]


def test_unreadable_files_are_recorded_and_the_batch_goes_on(with_bad_file, cfg):
    ds = run_batch(with_bad_file, cfg, workers=2)
    assert list(ds["file_status"].values) == ["ok", "error", "error", "ok"]
    assert "not an HDF5 file" in ds["file_error"].values[1]
    assert "does not exist" in ds["file_error"].values[2]
    assert ds["input_sha256"].values[1] == file_sha256(with_bad_file[1])
    assert ds["input_sha256"].values[2] == ""
    assert list(ds["n_sections"].values) == [4, 0, 0, 4]
    assert np.isnan(ds["force"].values[1]).all() and np.isnan(ds["sq_mm"].values[1])
    assert np.isfinite(ds["force"].values[3, :4]).all()


def test_cli_unreadable_file_and_strict(with_bad_file, tmp_path):
    out = tmp_path / "r.nc"
    args = ["batch", *map(str, with_bad_file), "--every", "5", "--solver", SOLVER, "-o", str(out)]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "2 of 4 files could not be read or solved" in r.output
    r = runner.invoke(app, [*args, "--overwrite", "--strict"])
    assert r.exit_code == 1
    assert load_batch(out).sizes["file"] == 4  # written all the same


def test_cli_glob_without_match(tmp_path):
    out = tmp_path / "r.nc"
    r = runner.invoke(app, ["batch", str(tmp_path / "none*.h5"), "-o", str(out)])
    assert r.exit_code == 2
    assert "matches no file" in r.output
    assert not out.exists()


def test_cli_interrupt_writes_the_finished_files_then_resume_finishes(maps, tmp_path,
                                                                      monkeypatch):
    import roughcli.runs.batch as batch_module

    out = tmp_path / "r.nc"
    args = ["batch", *map(str, maps), "--every", "5", "--solver", SOLVER, "-q", "-o", str(out),
            "--workers", "1"]
    real = interrupt_after_first_file(monkeypatch, batch_module, "run_batch")
    r = runner.invoke(app, args)
    assert r.exit_code == 130
    assert "interrupted after 1 of 3 files" in r.output and "--resume" in r.output
    assert list(load_batch(out)["file"].values) == [str(maps[0])]
    monkeypatch.setattr(batch_module, "run_batch", real)
    r = runner.invoke(app, [*args, "--resume"])
    assert r.exit_code == 0, r.output
    assert list(load_batch(out)["file"].values) == [str(p) for p in maps]


# --- what a reviewer found (issue 20's "as a careful user expects") ----------------------
def test_an_existing_file_with_glob_characters_is_that_file(maps, tmp_path):
    odd = tmp_path / "[red]x:100:a.h5"
    odd.write_bytes(maps[0].read_bytes())
    assert expand_inputs([str(odd)]) == [odd]  # taken literally, not as a glob


def test_a_batch_where_every_file_fails_exits_2_and_writes_nothing(tmp_path):
    from conftest import stderr_of

    out = tmp_path / "none.nc"
    r = runner.invoke(app, ["batch", str(tmp_path / "a.h5"), str(tmp_path / "b.h5"),
                            "--load", "1", "-o", str(out)])
    err = stderr_of(r)
    assert r.exit_code == 2, err
    assert err.count("roughcontact: error:") == 1 and "Traceback" not in err
    assert "no file could be read or solved, nothing written: " in err
    assert "(and 1 more files)" in err
    assert not out.exists()


def test_distributed_sync_cancel_name_error_is_not_printed(monkeypatch):
    """distributed's own sync(), interrupted before its coroutine made its future: the
    cancel callback's NameError that tornado reports (a traceback on stderr after a
    Ctrl-C of batch --dask local) is filtered out; other tornado reports still pass."""
    pytest.importorskip("distributed", reason="the dask extra")
    import asyncio
    import logging
    import threading

    import distributed.utils as du

    from roughcli.runs.executors import quiet_sync_cancel_reports

    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record)

    logger = logging.getLogger("tornado.application")
    handler = Keep()
    logger.addHandler(handler)
    saved = list(logger.filters)  # a Dask test before this one may have installed it
    logger.filters[:] = [f for f in saved if type(f).__name__ != "_SyncCancelNameError"]
    runner = du.LoopRunner(asynchronous=False)
    runner.start()

    real_event = threading.Event  # du.threading is the threading module itself

    class Interrupted(real_event):  # Ctrl-C while sync() waits for its result
        def wait(self, timeout=None):
            raise KeyboardInterrupt

    async def slow():
        await asyncio.sleep(0.2)

    def interrupted_call():
        # the loop held until both of sync()'s callbacks are queued, as when Ctrl-C comes
        # before the loop thread has started the call: then the cancel runs first
        hold, done = real_event(), real_event()
        runner.loop.add_callback(hold.wait)
        monkeypatch.setattr(du.threading, "Event", Interrupted)
        try:
            with pytest.raises(KeyboardInterrupt):
                du.sync(runner.loop, slow)
        finally:
            monkeypatch.setattr(du.threading, "Event", real_event)
        hold.set()
        runner.loop.add_callback(done.set)  # runs after the cancel callback
        assert done.wait(30)

    try:
        interrupted_call()  # without the filter: tornado's report of the NameError
        assert [type(r.exc_info[1]).__name__ for r in records] == ["NameError"]
        records.clear()
        quiet_sync_cancel_reports()
        quiet_sync_cancel_reports()  # installed once
        assert sum(type(f).__name__ == "_SyncCancelNameError" for f in logger.filters) == 1
        interrupted_call()
        assert records == []
        logger.error("another tornado error", exc_info=(NameError, NameError("x"), None))
        assert [r.getMessage() for r in records] == ["another tornado error"]
    finally:
        runner.stop()
        logger.removeHandler(handler)
        logger.filters[:] = saved
