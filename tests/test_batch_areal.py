"""roughcontact batch --areal: one whole-map solve or areal sweep per file, resume, Dask.

The expected values are each file's single run (``solve --areal`` / ``sweep --areal``
through :func:`run_areal` / :func:`run_areal_sweep`: one file, no batch, no pool) and a
fresh, uninterrupted batch for ``--resume``; bit-for-bit, only ``solve_time`` differs.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr
from conftest import interrupt_after_first_file, noise_maps, raise_once, stderr_of
from typer.testing import CliRunner

import roughcli.cli.batch  # noqa: F401  (registers `batch`)
from roughcli.cli import app
from roughcli.config import build_config
from roughcli.errors import ConfigError, ParameterError
from roughcli.io.output import write_netcdf
from roughcli.runs.areal import prepare_areal, run_areal
from roughcli.runs.areal_sweep import run_areal_sweep
from roughcli.runs.batch import load_batch, run_batch
from roughcli.runs.batch_areal import run_areal_batch
from roughcli.runs.pipeline import file_sha256

runner = CliRunner()
SHAPES = [(64, 64), (48, 64), (64, 48)]  # white noise, Sq 0.45 um, dx = dy = 2 um
PRESSURES = [1.0, 5.0, 20.0]  # MPa
PBAR = 5.0  # MPa


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    return noise_maps(tmp_path_factory.mktemp("areal_maps"), SHAPES, seed=323)


@pytest.fixture(scope="module")
def cfg():
    return build_config(None)


@pytest.fixture(scope="module")
def cfg_p(cfg):
    return cfg.with_values(loading__mean_pressure=PBAR, loading__g0=None)


@pytest.fixture(scope="module")
def swept(maps, cfg):
    return run_areal_batch(maps, cfg, workers=1, mean_pressures=PRESSURES)


@pytest.fixture(scope="module")
def solved(maps, cfg_p):
    return run_areal_batch(maps, cfg_p, workers=1)


def _values(ds):
    return {k: ds[k].values for k in ds.variables if k != "solve_time"}


def _assert_same(a, b):
    a, b = _values(a), _values(b)
    assert a.keys() == b.keys()
    for name in a:
        if a[name].dtype.kind in "fciu":
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
        else:
            assert [str(v) for v in a[name].ravel()] == [str(v) for v in b[name].ravel()], name


# --- identical to the single runs ----------------------------------------------------------


def test_batch_equals_solve_areal_of_each_file(solved, maps, cfg_p):
    ds = solved
    assert dict(ds.sizes) == {"file": 3}
    assert list(ds["ny"].values) == [64, 48, 64] and list(ds["nx"].values) == [64, 64, 48]
    for i, path in enumerate(maps):
        one = run_areal(prepare_areal(path, cfg_p)).to_dataset()
        for name, var in one.data_vars.items():
            if var.dims or name == "solve_time":
                continue  # fields stay out of a batch
            if var.dtype.kind in "fiu":
                np.testing.assert_array_equal(ds[name].values[i], var.values, err_msg=name)
            else:
                assert str(ds[name].values[i]) == str(var.values), name
        assert ds["input_sha256"].values[i] == file_sha256(path)
        assert int(ds["status"].values[i]) == 0
    # the force is the mean pressure times each map's own area (dx = dy = 0.002 mm)
    np.testing.assert_allclose(ds["force"].values,
                               [PBAR * ny * nx * 0.002**2 for ny, nx in SHAPES], rtol=1e-9)
    assert ds.attrs["mode"] == "areal" and ds.attrs["control"] == "load"


def test_sweep_batch_equals_sweep_areal_of_each_file(swept, maps, cfg):
    ds = swept
    assert ds["force"].dims == ("file", "step") and ds["kappa"].dims == ("file",)
    np.testing.assert_array_equal(ds["target_mean_pressure"].values, PRESSURES)
    assert ds["target_mean_pressure"].dims == ("step",)
    for i, path in enumerate(maps):
        one = run_areal_sweep(path, cfg, mean_pressures=PRESSURES)
        assert (one["status"].values == 0).all()  # every step converged: a real comparison
        for name, var in one.data_vars.items():
            if name == "solve_time":
                continue
            got = ds[name].values[i]
            if var.dtype.kind in "fiu":
                np.testing.assert_array_equal(got, var.values, err_msg=name)
            else:
                assert [str(v) for v in np.ravel(got)] == [str(v) for v in np.ravel(var.values)]
        assert ds["input_sha256"].values[i] == file_sha256(path)
    assert ds.attrs["sweep_control"] == "load"
    assert '"sweep.mean_pressures": [1.0, 5.0, 20.0]' in ds.attrs["batch_config"]


def test_sweep_batch_on_a_pool_is_the_same(swept, maps, cfg):
    _assert_same(run_areal_batch(maps, cfg, workers=2, mean_pressures=PRESSURES), swept)


def test_approach_sweep_batch_equals_each_file(maps, cfg):
    g0s = [0.0012, 0.0011]
    ds = run_areal_batch(maps[:2], cfg, approaches=g0s)
    assert ds["approach"].dims == ("step",)
    for i, path in enumerate(maps[:2]):
        one = run_areal_sweep(path, cfg, approaches=g0s)
        np.testing.assert_array_equal(ds["force"].values[i], one["force"].values)
        np.testing.assert_array_equal(ds["stiffness"].values[i], one["stiffness"].values)


def test_unreadable_file_is_recorded_and_the_batch_goes_on(maps, cfg_p, tmp_path):
    bad = tmp_path / "broken.h5"
    bad.write_bytes(b"this is not an HDF5 file")
    ds = run_areal_batch([maps[0], bad, tmp_path / "absent.h5"], cfg_p)
    assert list(ds["file_status"].values) == ["ok", "error", "error"]
    assert "not an HDF5 file" in ds["file_error"].values[1]
    assert ds["input_sha256"].values[1] == file_sha256(bad)
    assert list(ds["status"].values) == [0, -1, -1] and np.isnan(ds["force"].values[1:]).all()


# --- resume --------------------------------------------------------------------------------


def _stop_after_first(i, n, rec):
    if i == 1:
        raise KeyboardInterrupt


def test_interrupted_sweep_batch_resumes_to_the_fresh_result(swept, maps, cfg, tmp_path):
    with pytest.raises(KeyboardInterrupt) as info:
        run_areal_batch(maps, cfg, workers=1, mean_pressures=PRESSURES,
                        on_file_done=_stop_after_first)
    out = tmp_path / "partial.nc"
    write_netcdf(info.value.partial_dataset, out, overwrite=False)
    assert list(load_batch(out)["file"].values) == [str(maps[0])]
    statuses = []
    resumed = run_areal_batch(maps, cfg, workers=1, mean_pressures=PRESSURES, resume_from=out,
                              on_file_done=lambda i, n, rec: statuses.append(rec.status))
    assert statuses[0] == "skipped" and statuses[1:] == ["ok", "ok"]
    write_netcdf(resumed, out, overwrite=True)
    back = load_batch(out)
    fresh = tmp_path / "fresh.nc"
    write_netcdf(swept, fresh, overwrite=False)
    _assert_same(back, load_batch(fresh))
    assert back.attrs["history"].count("roughcontact batch --areal") == 2


def test_interrupted_solve_batch_resumes_and_redoes_a_changed_file(solved, maps, cfg_p,
                                                                  tmp_path):
    copies = []
    for p in maps:
        copies.append(tmp_path / p.name)
        shutil.copy(p, copies[-1])
    with pytest.raises(KeyboardInterrupt) as info:
        run_areal_batch(copies, cfg_p, on_file_done=_stop_after_first)
    out = tmp_path / "r.nc"
    write_netcdf(info.value.partial_dataset, out, overwrite=False)
    resumed = run_areal_batch(copies, cfg_p, resume_from=out)
    np.testing.assert_array_equal(resumed["force"].values, solved["force"].values)
    np.testing.assert_array_equal(resumed["g0"].values, solved["g0"].values)
    shutil.copy(maps[1], copies[0])  # the first file changes: solved again, in place
    write_netcdf(resumed, out, overwrite=True)
    again = run_areal_batch(copies, cfg_p, resume_from=out)
    assert list(again["file"].values) == [str(p) for p in copies]
    assert again["g0"].values[0] == solved["g0"].values[1]
    assert again["input_sha256"].values[0] == file_sha256(maps[1])


def test_resume_with_other_steps_or_a_section_batch_is_refused(swept, maps, cfg, tmp_path):
    out = tmp_path / "s.nc"
    write_netcdf(swept, out, overwrite=False)
    with pytest.raises(ConfigError, match=r"sweep\.mean_pressures = \[1\.0, 5\.0, 20\.0\] "
                                          r"there, \[1\.0, 5\.0\] now"):
        run_areal_batch(maps, cfg, mean_pressures=[1.0, 5.0], resume_from=out)
    with pytest.raises(ConfigError, match=r"is an areal batch \(batch --areal\): resume it "
                                          r"with --areal"):
        run_batch(maps, cfg.with_values(sections__every=16), workers=1, resume_from=out)
    with pytest.raises(ConfigError, match=r"^--resume: '.*s\.nc' is an areal sweep batch and "
                                          r"this run is an areal solve: resume it with the same "
                                          r"--mean-pressures or --approaches as it was made "
                                          r"with, or write to a new -o file$"):
        run_areal_batch(maps, cfg.with_values(loading__mean_pressure=PBAR, loading__g0=None),
                        resume_from=out)
    sections = tmp_path / "sections.nc"
    write_netcdf(run_batch(maps[:1], cfg.with_values(sections__every=32), workers=1),
                 sections, overwrite=False)
    with pytest.raises(ConfigError, match=r"is a section batch, not an areal one"):
        run_areal_batch(maps, cfg, mean_pressures=PRESSURES, resume_from=sections)


def test_resume_says_what_it_kept(maps, tmp_path):
    """--resume prints how many files it kept from the output and how many it solved (it
    said nothing); --quiet keeps it quiet."""
    out = tmp_path / "r.nc"
    first = runner.invoke(app, ["batch", "--areal", str(maps[0]), "--mean-pressure", "5",
                                "-o", str(out), "--resume"])  # no file yet: nothing kept
    assert first.exit_code == 0 and "--resume:" not in stderr_of(first), first.output
    assert first.exit_code == 0, first.output
    again = runner.invoke(app, ["batch", "--areal", *map(str, maps), "--mean-pressure", "5",
                                "-o", str(out), "--resume"])
    assert again.exit_code == 0, again.output
    assert (f"--resume: 1 of {len(maps)} files kept from {out} (finished there, input "
            f"unchanged), {len(maps) - 1} run now") in stderr_of(again)
    quiet = runner.invoke(app, ["batch", "--areal", *map(str, maps), "--mean-pressure", "5",
                                "-o", str(out), "--resume", "-q"])
    assert quiet.exit_code == 0 and stderr_of(quiet) == ""


FIELDS_REFUSED = ("roughcontact: error: batch --areal writes each map's results, not its "
                  "fields (the maps may differ in shape): drop --fields (output.fields), or run "
                  "solve --areal --fields on one file at a time")


def test_fields_are_refused_not_dropped(maps, cfg_p, tmp_path):
    """--fields (or output.fields) with batch --areal: one line, exit 2, nothing written
    (it was accepted and the file had no field)."""
    out = tmp_path / "f.nc"
    res = runner.invoke(app, ["batch", "--areal", *map(str, maps), "--mean-pressure", "5",
                              "--fields", "-o", str(out)])
    assert res.exit_code == 2 and stderr_of(res).strip() == FIELDS_REFUSED
    assert not out.exists()
    with pytest.raises(ParameterError, match=r"drop --fields \(output\.fields\)"):
        run_areal_batch(maps, cfg_p.with_values(output__fields=True), workers=1)


# --- Dask ------------------------------------------------------------------------------------


@pytest.mark.slow  # starts a LocalCluster of two processes: ~20 s on the loaded 2-core machine
def test_dask_local_cluster_gives_the_same_sweeps(swept, maps, cfg):
    pytest.importorskip("distributed")
    environ = dict(os.environ)
    ds = run_areal_batch(maps, cfg, executor="dask-local", workers=2,
                         mean_pressures=PRESSURES)
    _assert_same(ds, swept)
    assert dict(os.environ) == environ  # the nanny's MALLOC_TRIM_THRESHOLD_ & co. undone


def test_dask_address_gives_the_same_solves(solved, maps, cfg_p):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        ds = run_areal_batch(maps, cfg_p, executor=cluster.scheduler_address)
    _assert_same(ds, solved)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_cli_on_a_real_scheduler_and_worker(swept, maps, tmp_path, monkeypatch):
    """docs/batch.md's recipe: `dask scheduler` + `dask worker` on loopback, `--dask tcp://...`.
    The workers run in another folder and the inputs are named relative to this one (the
    workers read them by absolute path: a relative name failed there as "does not
    exist"), for an areal and a section batch."""
    pytest.importorskip("distributed")
    dask_cli = shutil.which("dask", path=os.path.dirname(sys.executable))
    if dask_cli is None:
        pytest.skip("the `dask` command is not installed next to this Python")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.getcwd(), os.environ.get("PYTHONPATH", "")])}
    procs = [subprocess.Popen([dask_cli, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=env)]
    try:
        elsewhere = tmp_path / "worker"
        elsewhere.mkdir()
        procs.append(subprocess.Popen([dask_cli, "worker", address, "--nworkers", "2",
                                       "--nthreads", "1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      env=env, cwd=elsewhere))
        import distributed

        deadline = time.monotonic() + 60
        with distributed.Client(address, timeout="30s") as client:
            while len(client.scheduler_info()["workers"]) < 2:
                assert time.monotonic() < deadline, "the dask workers did not start"
                time.sleep(0.2)
        out = tmp_path / "cluster.nc"
        monkeypatch.chdir(maps[0].parent)
        names = [p.name for p in maps]
        r = runner.invoke(app, ["batch", "--areal", *names, "--mean-pressures",
                                "1,5,20", "--dask", address, "-o", str(out), "-q"])
        assert r.exit_code == 0, r.output
        ds = load_batch(out)
        assert [str(n) for n in ds["file"].values] == names  # as given
        fresh = tmp_path / "fresh.nc"
        write_netcdf(swept, fresh, overwrite=False)
        fresh_ds = load_batch(fresh)
        for k in ("history", "per_file_attributes"):
            ds.attrs.pop(k), fresh_ds.attrs.pop(k)
        _assert_same(ds.drop_vars("file"), fresh_ds.drop_vars("file"))
        sections = tmp_path / "sections.nc"
        r = runner.invoke(app, ["batch", *names, "--every", "32", "--dask", address,
                                "-o", str(sections), "-q"])
        assert r.exit_code == 0, r.output
        assert list(load_batch(sections)["file_status"].values) == ["ok"] * len(names)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(30)


# --- the CLI -----------------------------------------------------------------------------------


def test_cli_sweep_batch_interrupt_then_resume(swept, maps, tmp_path, monkeypatch):
    import roughcli.runs.batch_areal as module

    out = tmp_path / "r.nc"
    args = ["batch", "--areal", *map(str, maps), "--mean-pressures", "1,5,20", "-o", str(out)]
    real = interrupt_after_first_file(monkeypatch, module, "run_areal_batch")
    r = runner.invoke(app, [*args, "-q"])
    assert r.exit_code == 130, r.output
    assert "interrupted after 1 of 3 files" in r.output and "--resume" in r.output
    assert list(load_batch(out)["file"].values) == [str(maps[0])]
    monkeypatch.setattr(module, "run_areal_batch", real)
    r = runner.invoke(app, [*args, "--resume"])
    assert r.exit_code == 0, r.output
    assert "3 maps, areal sweep of 3 steps, load control" in r.output
    ds = load_batch(out)
    np.testing.assert_array_equal(ds["force"].values, swept["force"].values)
    np.testing.assert_array_equal(ds["kappa"].values, swept["kappa"].values)


@pytest.mark.parametrize(("extra", "message"), [
    (["--loads", "1,2"], "--loads are section loads in N/mm: with --areal give --mean-pressures"),
    (["--mean-pressures", "1,2", "--mean-pressure", "3"], "give only one of"),
    (["--mean-pressures", "1:10:log1"], "N >= 2"),
    (["--mean-pressures", "1,2", "--fields"], "a sweep writes curves, not fields"),
])
def test_cli_areal_sweep_batch_bad_options(maps, tmp_path, extra, message):
    out = tmp_path / "bad.nc"
    r = runner.invoke(app, ["batch", "--areal", str(maps[0]), "-o", str(out), *extra])
    assert r.exit_code == 2, r.output
    assert message in stderr_of(r).replace("\n", " ")
    assert not out.exists()


def test_cli_mean_pressures_needs_areal(maps, tmp_path):
    r = runner.invoke(app, ["batch", str(maps[0]), "-o", str(tmp_path / "x.nc"),
                            "--mean-pressures", "1,2"])
    assert r.exit_code == 2
    assert "--mean-pressures is the areal sweep's loading: add --areal" in stderr_of(r)


def test_batch_dataset_roundtrip_is_the_same_as_the_fresh_one(solved, tmp_path):
    out = tmp_path / "s.nc"
    write_netcdf(solved, out, overwrite=False)
    back = load_batch(out)
    xr.testing.assert_equal(back.drop_vars("solve_time"),
                            solved.drop_vars("solve_time").load())


def test_cli_summary_of_an_areal_sweep_batch_lists_every_file_and_step(swept, maps, tmp_path):
    import csv
    import io

    out = tmp_path / "s.nc"
    write_netcdf(swept, out, overwrite=False)
    r = runner.invoke(app, ["summary", str(out), "--format", "csv"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    assert [(row["file"], int(row["step"])) for row in rows] == [
        (str(p), j) for p in maps for j in range(len(PRESSURES))]
    assert [float(row["force"]) for row in rows] == list(swept["force"].values.ravel())
    r = runner.invoke(app, ["summary", str(out)])
    assert r.exit_code == 0, r.output
    assert "3 maps, areal sweep of 3 steps, load control" in stderr_of(r)


def test_cli_batch_where_every_map_fails_is_one_line_and_writes_nothing(maps, tmp_path):
    out = tmp_path / "none.nc"
    r = runner.invoke(app, ["batch", "--areal", str(maps[0]), str(maps[1]), "--approaches",
                            "0.001,0.0011", "--boundary", "periodic", "-o", str(out), "-q"])
    assert r.exit_code == 2, r.output
    err = stderr_of(r).replace("\n", " ")
    assert "no map could be read or solved, nothing written: cannot read or solve" in err
    assert "a periodic areal map has no mean mode" in err and "(and 1 more files)" in err
    assert "Traceback" not in r.output and not out.exists()


def test_contact_law_table_of_a_batch_is_one_line(swept, tmp_path):
    out = tmp_path / "s.nc"
    write_netcdf(swept, out, overwrite=False)
    r = runner.invoke(app, ["summary", str(out), "--contact-law", "-f", "csv"])
    err = stderr_of(r)
    assert r.exit_code == 2, err
    assert err.count("roughcontact: error:") == 1 and "Traceback" not in err
    assert "is a batch of 3 files: the contact-law table is per sweep file" in err


def test_the_processes_started_share_the_cores_as_fft_threads(maps, cfg_p, monkeypatch):
    """One file with --workers 2 runs in this process (the pool never starts more
    processes than files), so its FFT products get every core, not cores // 2."""
    import roughcli.runs.areal as areal_mod
    from roughcli.runs.pipeline import default_workers

    seen = []
    real = areal_mod.run_areal

    def spy(prep, **kwargs):
        seen.append(kwargs.get("threads"))
        return real(prep, **kwargs)

    monkeypatch.setattr(areal_mod, "run_areal", spy)
    ds = run_areal_batch(maps[:1], cfg_p, workers=2)
    assert seen == [default_workers()]
    single = run_areal(prepare_areal(maps[0], cfg_p)).to_dataset()
    assert float(ds["force"].values[0]) == float(single["force"])


@pytest.mark.parametrize("steps", [False, True], ids=["solve", "sweep"])
def test_batch_areal_format_csv_prints_the_rows_on_stdout(maps, steps, tmp_path):
    """--format csv: one row per file (and step) on stdout, the forces of the file it
    wrote (before: nothing on stdout, the table on stderr)."""
    import csv
    import io

    out = tmp_path / "f.nc"
    load = (["--mean-pressures", ",".join(map(str, PRESSURES))] if steps
            else ["--mean-pressure", str(PBAR)])
    r = runner.invoke(app, ["batch", "--areal", *map(str, maps), *load, "--format", "csv",
                            "-o", str(out)])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    ds = load_batch(out)
    assert [row["file"] for row in rows] == [str(p) for p in maps
                                             for _ in range(len(PRESSURES) if steps else 1)]
    assert [float(row["force"]) for row in rows] == list(ds["force"].values.ravel())
    assert "┃" not in stderr_of(r)  # no table
    assert f"wrote {out}" in stderr_of(r)  # as for a batch of sections


def test_a_signal_after_the_last_map_saves_every_map(maps, solved, tmp_path, monkeypatch):
    """SIGTERM while the finished maps are combined (after the last one): all of them are
    written, the same numbers as an uninterrupted batch (before: "no output written")."""
    import roughcli.runs.batch_areal as batch_areal
    from roughcli.cli._signals import Terminated

    monkeypatch.setattr(batch_areal, "_combine", raise_once(batch_areal._combine, Terminated, []))
    out = tmp_path / "t.nc"
    r = runner.invoke(app, ["batch", "--areal", *map(str, maps), "--mean-pressure", str(PBAR),
                            "--workers", "1", "-o", str(out)])
    assert r.exit_code == 143, r.output
    assert stderr_of(r).splitlines()[-1] == (
        f"roughcontact: error: terminated after {len(maps)} of {len(maps)} files; all of "
        f"them are in {out}")
    ds = load_batch(out)
    assert list(ds["force"].values) == list(solved["force"].values)
