"""Start-up and per-command overhead (issue 22): what makes the map command fast must not
change its numbers, and must not break dask users.

- the fast solver's FFT products and its preconditioner size, computed without scipy.fft,
  against scipy.fft (an independent implementation of the same transforms);
- forked section workers give the same bits as one process, and are used only when no
  other thread runs;
- xarray does not import dask.array for our numpy-backed results, and dask-backed data
  in the same process is still recognised (inside the block and after it).
"""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pytest
import scipy.fft
from conftest import REPO, SAMPLE_DATA

from roughcli.config import build_from_options
from roughcli.contact.kernel import InfluenceOperator
from roughcli.runs import pipeline
from roughcli.solvers._fast import FastBackend

LINER = SAMPLE_DATA / "liner.h5"
CONFIG = REPO / "configs" / "paper-liner.toml"


# --- the fast solver without scipy.fft ---------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 7, 96, 351, 702, 1000, 4097, 65537])
def test_preconditioner_size_is_scipy_next_fast_len(n):
    """mp = s x next_fast_len(ceil(n / s), real=True), as with scipy.fft."""
    grid = FastBackend(InfluenceOperator(n, 0.001, 2.3e5), tol=1e-9, max_iter=None)._levels[0]
    s = grid.block
    assert grid.mp == s * scipy.fft.next_fast_len(-(-n // s), real=True)


@pytest.mark.parametrize("boundary, n", [("free", 702), ("free", 351), ("free", 97),
                                         ("periodic", 512)])
def test_fft_products_match_scipy_fft(boundary, n):
    """K p and the preconditioner product by numpy.fft equal scipy.fft's, to the bit
    (the same pocketfft; the solver's answers are therefore unchanged)."""
    op = InfluenceOperator(n, 0.00137, 2.3e5, 1.0, boundary)
    grid = FastBackend(op, tol=1e-9, max_iter=None)._levels[0]
    p = np.random.default_rng(3).random(n)
    m = op.fft_size
    np.testing.assert_array_equal(
        grid.matvec(p), scipy.fft.irfft(grid.spectrum * scipy.fft.rfft(p, n=m), n=m)[:n])
    np.testing.assert_array_equal(
        op.matvec(p), scipy.fft.irfft(op.spectrum * scipy.fft.rfft(p, n=m), n=m)[:n])
    mp = grid.mp
    np.testing.assert_array_equal(
        grid.precond(p),
        scipy.fft.irfft(grid.precond_symbol * scipy.fft.rfft(p, n=mp), n=mp)[:n])


# --- forked section workers ----------------------------------------------------------------

def _liner(every: int | None, **options):
    """The liner map's sections, every ``every``-th row (None: all 702)."""
    cfg = build_from_options(CONFIG, command="solve", fields=True, every=every,
                             all_sections=every is None, **options)
    return pipeline.prepare(LINER, cfg)


# The fork checks run in a fresh interpreter: a test process that has used Dask keeps
# Dask's offload thread for good (tests/test_batch.py), and with another thread running
# fork_is_safe() is rightly False, so in this process they would test the spawn path.
_FORK_CHECKS = """
import sys, threading
import numpy as np
sys.path.insert(0, {tests!r})
from conftest import REPO, SAMPLE_DATA
from roughcli.config import build_from_options
from roughcli.runs import pipeline
from roughcli.runs.executors import fork_is_safe

def liner(every=25, **options):
    cfg = build_from_options(REPO / "configs" / "paper-liner.toml", command="solve",
                             fields=True, every=every, **options)
    return pipeline.prepare(SAMPLE_DATA / "liner.h5", cfg)

assert threading.active_count() == 1, threading.enumerate()
assert fork_is_safe()  # a fresh process runs no other thread: the pool forks
{body}
print("ok")
"""


def _fork_check(body: str) -> None:
    code = _FORK_CHECKS.format(tests=str(REPO / "tests"), body=body)
    assert _run(code).split() == ["ok"]


def test_forked_workers_give_the_bits_of_one_process():
    _fork_check("""
prep = liner(every=1)  # all 702 sections: tasks of FAST_CHUNK = 32 sections on 2 workers
assert len(prep.rows) // 16 >= pipeline.FAST_CHUNK
one = pipeline.solve_sections(prep, workers=1)
two = pipeline.solve_sections(prep, workers=2)
assert len(one) == len(two) == prep.rows.size
for a, b in zip(one, two, strict=True):
    assert (a.row, a.status, a.iterations) == (b.row, b.status, b.iterations)
    assert a.force == b.force and a.g0 == b.g0 and a.max_pressure == b.max_pressure
    for name in ("pressure", "final_gap", "displacement"):
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name])
""")


def test_map_size_jobs_fork_by_default_and_small_ones_stay_in_process():
    prep = _liner(25)  # 29 x 702 = 20 358 nodes
    assert pipeline.section_workers(prep, None, fork=True) == 1
    whole = _liner(None)  # every row: 702 x 702 nodes, the map command
    assert whole.rows.size * whole.heightmap.nx > pipeline.FAST_FORK_POINTS
    assert pipeline.section_workers(whole, None, fork=True) == min(pipeline.default_workers(),
                                                                   702)
    # spawned workers cost ~0.5 s each: the map stays in one process, as before
    assert pipeline.section_workers(whole, None, fork=False) == 1
    assert pipeline.section_workers(whole, 3, fork=False) == 3


def test_only_the_fast_solver_forks():
    # a Clarabel worker forked after an in-process Clarabel solve hung in its first solve
    _fork_check("""
assert pipeline.forks_workers(liner())
assert not pipeline.forks_workers(liner(solver="clarabel"))
""")


def test_no_fork_while_another_thread_runs():
    _fork_check("""
stop = threading.Event()
other = threading.Thread(target=stop.wait)
other.start()
try:
    assert not fork_is_safe()  # a lock that thread holds would be copied locked
finally:
    stop.set()
    other.join()
assert fork_is_safe()
""")


def test_meanwhile_runs_in_a_thread_only_beside_workers():
    prep = _liner(25)
    seen = []

    def meanwhile():
        seen.append(threading.current_thread() is not threading.main_thread())

    pipeline.solve_sections(prep, workers=1, meanwhile=meanwhile)
    assert seen == []  # in-process solves: it would only compete for the interpreter
    pipeline.solve_sections(prep, workers=2, meanwhile=meanwhile)
    assert seen == [True]


# --- xarray without dask.array ------------------------------------------------------------

_DASK_PROBE = """
import sys
sys.argv = ["roughcontact", *{args!r}]
from roughcli.cli._app import main
try:
    main()
except SystemExit as exc:
    assert not exc.code, exc.code
print("dask.array" in sys.modules, "dask" in sys.modules)
"""


def _probe_dask(*args) -> str:
    """Run ``roughcontact ARGS`` in a fresh process: its stdout, then whether dask.array
    and dask were imported ("True"/"False" on the last line)."""
    return _run(_DASK_PROBE.format(args=[str(a) for a in args]))


def _run(code: str) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=REPO, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    return r.stdout


@pytest.mark.skipif(__import__("importlib").util.find_spec("dask") is None,
                    reason="dask not installed: nothing to avoid")
def test_the_map_and_areal_commands_import_no_dask(tmp_path):
    """Neither dask.array (xarray's duck-array check) nor dask's top level (its
    is_dask_collection, asked of index coordinates and text variables) is imported."""
    import xarray as xr

    def run(command, out, *extra):
        return _probe_dask(command, LINER, "--config", CONFIG, *extra, "-o", tmp_path / out,
                           "-q").split()

    assert run("solve", "m.nc", "--every", "5") == ["False", "False"]
    with xr.open_dataset(tmp_path / "m.nc", engine="h5netcdf") as ds:
        assert ds.sizes["section"] == 141  # written, and readable
        assert set(ds.status_message.values) == {"converged"}
    assert run("solve", "a.nc", "--areal", "--mean-pressure", "10", "--fields",
               "--sections", "0.2") == ["False", "False"]
    with xr.open_dataset(tmp_path / "a.nc", engine="h5netcdf") as ds:
        assert ds.pressure.shape == (702, 702)
        assert str(ds.status_message.values) == "converged"
    # a sweep with its contact laws, a local batch, and summary reading them back
    assert run("sweep", "s.nc", "--every", "100", "--loads", "1:50:log3") == ["False", "False"]
    assert run("batch", "b.nc", "--every", "100", "--workers", "1") == ["False", "False"]
    assert run("batch", "ab.nc", "--areal", "--mean-pressure", "10") == ["False", "False"]
    areal_summary = _probe_dask("summary", tmp_path / "ab.nc", "--format", "csv").splitlines()
    assert areal_summary[-1] == "False False"
    assert areal_summary[0].startswith("kind,file,force,")
    summary = _probe_dask("summary", tmp_path / "s.nc", "--format", "csv").splitlines()
    assert summary[-1] == "False False"
    assert summary[0].startswith("y,row,step,")
    with xr.open_dataset(tmp_path / "b.nc", engine="h5netcdf") as ds:
        assert ds.sizes["file"] == 1 and ds.sizes["section"] == 8


@pytest.mark.skipif(__import__("importlib").util.find_spec("dask") is None,
                    reason="dask not installed: nothing to avoid")
def test_a_netcdf_height_map_is_read_without_importing_dask(tmp_path):
    """The NetCDF reader opens the file through xarray inside the same block as the writer
    (the real example file nc-1.nc of SurfaceTopography; before: dask's top level)."""
    import xarray as xr

    out = tmp_path / "n.nc"
    assert _probe_dask("solve", REPO / "tests" / "data" / "nc-1.nc", "--mean-pressure", "10",
                       "--sections", "0", "-o", out, "-q").split() == ["False", "False"]
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        nx = int(str(ds.attrs["input_shape"]).split(" x ")[1])
        length = nx * float(ds.attrs["pixel_size_x_mm"])
        assert float(ds.force.values[0]) == pytest.approx(10.0 * length, rel=1e-9)  # N/mm




_DASK_AFTER = """
import numpy as np, xarray as xr
from roughcli.results.lazy_dask import no_dask_import
with no_dask_import():
    xr.Dataset({"a": ("x", np.zeros(3))})  # answered without dask.array
    import dask.array as da
    masked = da.ma.masked_equal(da.arange(4, chunks=2), 2)
    v = xr.Variable("x", masked)  # a masked dask array: xarray fills the mask with NaN
    print(np.isnan(v.values).tolist(), v.chunks)
    print("dask.array<" in repr(xr.Dataset({"b": ("x", da.zeros(4, chunks=2))})))
v = xr.Variable("x", da.ma.masked_equal(da.arange(4, chunks=2), 1))
print(np.isnan(v.values).tolist(), v.chunks)
"""


@pytest.mark.skipif(__import__("importlib").util.find_spec("dask") is None,
                    reason="dask not installed")
def test_dask_arrays_are_still_dask_arrays_inside_and_after_the_block():
    lines = _run(_DASK_AFTER).splitlines()
    assert lines == ["[False, False, True, False] ((2, 2),)", "True",
                     "[False, True, False, False] ((2, 2),)"]


_CACHE_AFTER = """
import sys
import xarray as xr
from xarray.namedarray import pycompat
from roughcli.results.lazy_dask import no_dask_import
with no_dask_import():
    xr.Variable("x", [1.0, 2.0])
    inside = "dask" in pycompat._cached_duck_array_modules
print(inside, "dask" in pycompat._cached_duck_array_modules, "dask.array" in sys.modules)
from xarray.namedarray import utils
original = utils.is_dask_collection
with no_dask_import():
    swapped = utils.is_dask_collection is not original
print(swapped, utils.is_dask_collection is original, "dask" in sys.modules)
print(pycompat.array_type("dask")[0].__module__)  # xarray's own answer again: the import
"""


@pytest.mark.skipif(__import__("importlib").util.find_spec("dask") is None,
                    reason="dask not installed")
def test_the_block_leaves_xarrays_cache_as_it_was():
    assert _run(_CACHE_AFTER).splitlines() == ["True False False", "True True False",
                                                "dask.array.core"]


# --- the exit without the interpreter's teardown ------------------------------------------

_EXIT_PROBE = """
import atexit, os, sys, threading, time
class Finalised:
    def __del__(self):  # fd 2 itself: late in the teardown sys.stderr may be gone already
        os.write(2, b"finalised\\n")
keep = Finalised()  # freed by the interpreter's teardown only
atexit.register(lambda: sys.stderr.write("atexit ran\\n"))
if {thread!r}:
    def late():  # alive until the main thread has finished: the ordinary exit marks it
        # stopped, then joins this thread (a fixed sleep raced a slow command under load)
        while threading.main_thread().is_alive():
            time.sleep(0.01)
        open({marker!r}, "w").write("done")
    threading.Thread(target=late).start()
sys.argv = ["roughcontact", *{args!r}]
from roughcli.cli import console_main
console_main()
"""


def _probe(tmp_path, args, thread=False):
    code = _EXIT_PROBE.format(thread=thread, marker=str(tmp_path / "marker"),
                              args=[str(a) for a in args])
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})


def test_the_console_script_exits_without_teardown_and_loses_nothing(tmp_path):
    """console_main: the atexit handlers run, every stdout row reaches the pipe, the file
    is complete, the exit code is the command's; the teardown (which would free
    ``keep``) is skipped."""
    import xarray as xr

    out = tmp_path / "m.nc"
    r = _probe(tmp_path, ["solve", LINER, "--config", CONFIG, "--every", "50", "-o", out,
                          "-q", "--format", "csv"])
    assert r.returncode == 0, r.stderr
    assert "atexit ran" in r.stderr
    assert "finalised" not in r.stderr
    rows = r.stdout.splitlines()
    assert rows[0].startswith("y,row,force,")
    with xr.open_dataset(out) as ds:
        assert len(rows) == 1 + ds.sizes["section"] == 1 + 15
    bad = _probe(tmp_path, ["solve", tmp_path / "nope.h5"])
    assert bad.returncode == 2
    assert bad.stderr.splitlines()[0] == (f"roughcontact: error: input file "
                                          f"'{tmp_path / 'nope.h5'}' does not exist: "
                                          f"check the path")
    assert "atexit ran" in bad.stderr and "finalised" not in bad.stderr


def test_the_console_script_tears_down_normally_while_a_thread_runs(tmp_path):
    """Another thread alive at the end: the ordinary exit, which waits for it."""
    r = _probe(tmp_path, ["--version"], thread=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("roughcontact ")
    assert (tmp_path / "marker").read_text() == "done"
    assert "finalised" in r.stderr and "atexit ran" in r.stderr


@pytest.mark.skipif(__import__("importlib").util.find_spec("dask") is None,
                    reason="dask not installed")
def test_write_netcdf_writes_the_values_of_dask_backed_data(tmp_path):
    """The store is filled without xarray's dask writer, so dask data is computed first:
    the file holds the values, not fill values (a library user's chunked dataset)."""
    import dask.array as da
    import xarray as xr

    from roughcli.io.output import write_netcdf

    lazy = xr.Dataset({"b": ("x", da.arange(5, chunks=2).astype(float) * 1.5),
                       "c": ("x", np.arange(5.0))})
    write_netcdf(lazy, tmp_path / "d.nc")
    with xr.open_dataset(tmp_path / "d.nc", engine="h5netcdf") as ds:
        assert ds["b"].values.tolist() == [0.0, 1.5, 3.0, 4.5, 6.0]
        assert ds["c"].values.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert lazy["b"].chunks == ((2, 2, 1),)  # the caller's dataset is left lazy


def test_closed_or_full_standard_streams_give_one_line_not_a_traceback(tmp_path):
    """stderr closed (``2>&-``): the run completes and writes its file; stdout on a full
    device: one line on stderr, exit 1 (the file, written before, stays)."""
    import shlex

    out = tmp_path / "c.nc"
    base = (f"{shlex.quote(sys.executable)} -m roughcli solve {shlex.quote(str(LINER))} "
            f"--config {shlex.quote(str(CONFIG))} --every 100 --format csv "
            f"-o {shlex.quote(str(out))} --overwrite")
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    closed = subprocess.run(["sh", "-c", base + " 2>&-"], capture_output=True, text=True,
                            cwd=REPO, env=env)
    assert closed.returncode == 0
    assert closed.stdout.splitlines()[0].startswith("y,row,force,")
    assert out.exists()
    out.unlink()
    full = subprocess.run(["sh", "-c", base + " >/dev/full"], capture_output=True, text=True,
                          cwd=REPO, env=env)
    assert full.returncode == 1
    assert "Traceback" not in full.stderr
    assert full.stderr.splitlines()[-1] == (
        "roughcontact: error: cannot write to standard output or error (No space left on "
        "device): check where they go (a full disk, a closed pipe)")
    assert out.exists()


# --- one read of a map whose every row is solved -------------------------------------------

def _count_reads(monkeypatch):
    """Calls of the HDF5 reader's heights read (rows asked for) and tiled pass, counted
    around the real functions."""
    from roughcli.io._hdf5 import Hdf5Reader

    calls = {"rows read": 0, "tile passes": 0}
    read, tiles = Hdf5Reader.read, Hdf5Reader.iter_blocks

    def counted_read(path, options, rows=None):
        if rows is None or len(rows):
            calls["rows read"] += 1
        return read(path, options, rows=rows)

    def counted_tiles(*args, **kwargs):
        calls["tile passes"] += 1
        yield from tiles(*args, **kwargs)

    monkeypatch.setattr(Hdf5Reader, "read", staticmethod(counted_read))
    monkeypatch.setattr(Hdf5Reader, "iter_blocks", staticmethod(counted_tiles))
    return calls


def test_every_row_solved_reads_the_map_once(monkeypatch):
    """--all-sections (and the areal mode) read the heights once: the form pass uses the
    rows read for the sections. A few sections still stream the form pass (tiles) and read
    their rows; both ways fit the same form and give the same heights."""
    from roughcli.runs.areal import prepare_areal

    calls = _count_reads(monkeypatch)
    every = _liner(None)
    assert calls == {"rows read": 1, "tile passes": 0}
    cfg = build_from_options(CONFIG, command="solve", areal=True, mean_pressure=10.0)
    prepare_areal(LINER, cfg)
    assert calls == {"rows read": 2, "tile passes": 0}
    few = _liner(100)  # rows 0, 100, ..., 700
    assert calls == {"rows read": 3, "tile passes": 1}
    np.testing.assert_allclose(every.form.coefficients, few.form.coefficients, rtol=1e-12)
    assert every.form.sq == pytest.approx(few.form.sq, rel=1e-12)
    for k in few.rows:
        np.testing.assert_allclose(every.missing[int(k)].heights, few.missing[int(k)].heights,
                                   rtol=0, atol=1e-15)
