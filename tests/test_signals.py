"""Interrupting the real ``roughcontact`` executable mid-run (issue 7, items 4 and 6).

Each test starts the installed script in its own session on a long job (every row of
``sample_data/liner.h5`` with Clarabel, about 0.5 s per section), waits until it is
solving, sends SIGINT or SIGTERM and checks: the exit code (130 / 143), the message
saying how many sections were done, no output file and no temporary file left behind,
no process of the run left alive, and that the run stopped promptly instead of finishing
the queued sections. Clean-up kills only the process group the test started.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest
from conftest import REPO, SAMPLE_DATA, raise_once, stderr_of

LINER = SAMPLE_DATA / "liner.h5"
STOP_TIMEOUT = 15.0  # s from the signal to the exit; a correct run needs well under 1 s

pytestmark = [pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")]



# The CLI run with one test hook: after each finished section the parent prints a marker
# line on stderr, so that the test signals on an observable event, not after a sleep.
_MARKER = "test-marker: section done"
_HOOKED_MAIN = f"""
import contextlib, sys
import roughcli.cli._options as options
real = options.progress_callback

@contextlib.contextmanager
def marked(*args):
    with real(*args) as callback:
        def tick(i, n, item):
            callback(i, n, item)
            sys.stderr.write({_MARKER!r} + "\\n")
            sys.stderr.flush()
        yield tick

import roughcli.cli.batch, roughcli.cli.solve  # bound the name at import: patch it there
for module in (options, roughcli.cli.solve, roughcli.cli.batch):
    module.progress_callback = marked
from roughcli.cli import console_main  # the console script's own entry
sys.argv = ["roughcontact", *sys.argv[1:]]
console_main()
"""


def _command() -> list[str]:
    """This worktree's CLI (``-c`` with PYTHONPATH = the repo), with the marker hook."""
    return [sys.executable, "-c", _HOOKED_MAIN]


def _env() -> dict:
    return dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=str(REPO))


def _children(pid: int) -> list[int]:
    try:
        out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    except FileNotFoundError:
        return []
    return [int(p) for p in out.split()]


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _survivors(pgid: int, grace: float = 5.0) -> str:
    """Processes of the group still alive ``grace`` s after the run exited ("" if none)."""
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline:
        if not _group_alive(pgid):
            return ""
        time.sleep(0.1)
    try:
        return subprocess.run(["ps", "-o", "pid,stat,etime,args", "-g", str(pgid)],
                              capture_output=True, text=True).stdout or "?"
    except FileNotFoundError:
        return "?"


class _StderrReader:
    """Collects the child's stderr lines in a thread; ``wait_marker`` blocks until one."""

    def __init__(self, proc):
        self.lines: list[str] = []
        self.marker = threading.Event()
        self.thread = threading.Thread(target=self._run, args=(proc.stderr,), daemon=True)
        self.thread.start()

    def _run(self, stream):
        for raw in iter(stream.readline, b""):
            line = raw.decode(errors="replace")
            self.lines.append(line)
            if line.strip() == _MARKER:
                self.marker.set()

    def text(self) -> str:
        self.thread.join(timeout=30)
        return "".join(ln for ln in self.lines if ln.strip() != _MARKER)


MAX_WAIT = 120.0  # s: a bound for the start-up on a loaded machine, not a speed limit


def _wait_until_solving(proc, reader: _StderrReader):
    """Until the first section is reported done (the marker line)."""
    if not reader.marker.wait(MAX_WAIT):
        pytest.fail(f"no section finished within {MAX_WAIT} s: {reader.text()}")
    assert proc.poll() is None, reader.text()


def _wait_until_workers_start(proc):
    """Until the run has started child processes (the pool's workers are starting)."""
    deadline = time.monotonic() + MAX_WAIT
    while time.monotonic() < deadline:
        assert proc.poll() is None
        if _children(proc.pid):
            return
        time.sleep(0.02)  # polling an observable event, not a fixed wait
    pytest.fail("the run started no worker process")


CASES = [
    # (signal, workers, send to the whole process group as a terminal's Ctrl-C does)
    pytest.param(signal.SIGINT, 1, False, id="SIGINT-1-worker"),
    pytest.param(signal.SIGTERM, 1, False, id="SIGTERM-1-worker"),
    pytest.param(signal.SIGINT, 2, False, id="SIGINT-2-workers"),
    pytest.param(signal.SIGINT, 2, True, id="SIGINT-2-workers-to-group"),
    pytest.param(signal.SIGTERM, 2, False, id="SIGTERM-2-workers"),
    # Ctrl-C to the whole group while the spawned workers are still starting (issue 16).
    pytest.param(signal.SIGINT, 2, "starting", id="SIGINT-to-group-while-workers-start"),
    pytest.param(signal.SIGTERM, 2, "starting", id="SIGTERM-while-workers-start"),
]


@pytest.mark.parametrize("sig, workers, to_group", CASES)
def test_interrupted_run_leaves_nothing(sig, workers, to_group, tmp_path):
    out = tmp_path / "liner.contact.nc"
    cmd = _command() + ["solve", str(LINER), "--all-sections", "--solver", "clarabel",
                        "--workers", str(workers), "-o", str(out)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, env=_env())
    reader = _StderrReader(proc)
    pgid = proc.pid
    timed_out = False
    leftover = ""
    try:
        if to_group == "starting":
            _wait_until_workers_start(proc)
        else:
            _wait_until_solving(proc, reader)
        sent = time.monotonic()
        if to_group:
            os.killpg(pgid, sig)
        else:
            proc.send_signal(sig)
        try:
            proc.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            timed_out = True
        stopped_after = time.monotonic() - sent
    finally:
        if proc.poll() is not None:
            leftover = _survivors(pgid)  # a worker outlived the run
        if _group_alive(pgid):  # whatever is left of this run: its own process group only
            os.killpg(pgid, signal.SIGKILL)
        proc.wait(timeout=30)
    err = reader.text()
    if timed_out:
        pytest.fail(f"the run did not stop within {STOP_TIMEOUT} s of the signal")
    expected = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
    word = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}[sig]
    assert proc.returncode == expected, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err  # no traceback, no worker noise (UnpicklingError)
    assert re.fullmatch(rf"roughcontact: error: {word} (after \d+ of 702 sections|while "
                        rf"reading the input); no output written", lines[0]), err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "no temporary (.part) file"
    assert stopped_after < STOP_TIMEOUT
    assert not leftover, f"processes of the run still alive after it exited:\n{leftover}"


# --- in process: the same contract, deterministic and fast ------------------------------


def _interrupt_at(monkeypatch, exc_type, at_section):
    import roughcli.runs.pipeline as pipeline

    real = pipeline._solve_one
    calls = []

    def solve_one(*args, **kwargs):
        calls.append(1)
        if len(calls) == at_section:
            raise exc_type()
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "_solve_one", solve_one)


def _exit_cases():
    from roughcli.cli._app import Terminated

    return [pytest.param(KeyboardInterrupt, 130, "interrupted", id="SIGINT"),
            pytest.param(Terminated, 143, "terminated", id="SIGTERM")]


@pytest.mark.parametrize("exc_type, code, word", _exit_cases())
def test_interrupt_mid_run_in_process(exc_type, code, word, cli, tmp_path, monkeypatch,
                                      small_map_csv):

    _interrupt_at(monkeypatch, exc_type, 3)
    before = {p.name for p in tmp_path.iterdir()}
    res = cli("solve", small_map_csv, "--sections", "0,0.01,0.02,0.03,0.04", "--g0", "0",
              "--workers", "1", "-o", tmp_path / "r.nc")
    assert res.exit_code == code
    assert stderr_of(res) == (f"roughcontact: error: {word} after 2 of 5 sections; no output "
                              f"written\n")
    assert {p.name for p in tmp_path.iterdir()} == before


@pytest.mark.parametrize("exc_type, code, word", _exit_cases())
def test_interrupt_while_writing_in_process(exc_type, code, word, cli, tmp_path, monkeypatch,
                                            small_map_csv):
    import xarray as xr

    def half_written(self, store, *a, **k):  # the HDF5 file exists, half written
        raise exc_type()

    monkeypatch.setattr(xr.Dataset, "dump_to_store", half_written)
    before = {p.name for p in tmp_path.iterdir()}
    res = cli("solve", small_map_csv, "--sections", "0,0.01", "--g0", "0", "-o",
              tmp_path / "r.nc")
    assert res.exit_code == code
    assert stderr_of(res) == (f"roughcontact: error: {word} after 2 of 2 sections; no output "
                              f"written\n")
    assert {p.name for p in tmp_path.iterdir()} == before  # no r.nc, no .part


def _batch_of_two_is_saved_whole(cli, tmp_path, small_map_csv, code, word, workers=1):
    """A batch of two copies of the small map, a signal injected by the caller after both
    were solved: the exit code, "all of them are in OUT", and both files in OUT."""
    import shutil

    import xarray as xr

    second = tmp_path / "second.csv"
    shutil.copy(small_map_csv, second)
    out = tmp_path / "b.nc"
    res = cli("batch", small_map_csv, second, "--sections", "0,0.01", "--g0", "0",
              "--workers", str(workers), "-o", out)
    assert res.exit_code == code
    assert stderr_of(res).splitlines()[-1] == (
        f"roughcontact: error: {word} after 2 of 2 files; all of them are in {out}")
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds.sizes["file"] == 2 and ds.sizes["section"] == 2
        assert set(ds.file_status.values) == {"ok"}


@pytest.mark.parametrize("exc_type, code, word", _exit_cases())
def test_a_batch_interrupted_while_writing_saves_every_file(exc_type, code, word, cli,
                                                            tmp_path, monkeypatch,
                                                            small_map_csv):
    """The signal after the last file was solved, during the write of the whole batch:
    the files are all finished, so they are saved (before: "no output written")."""
    import xarray as xr

    real = xr.Dataset.dump_to_store
    calls = []

    def interrupted_once(self, store, *a, **k):
        calls.append(1)
        if len(calls) == 1:
            raise exc_type()
        return real(self, store, *a, **k)

    monkeypatch.setattr(xr.Dataset, "dump_to_store", interrupted_once)
    _batch_of_two_is_saved_whole(cli, tmp_path, small_map_csv, code, word)


@pytest.mark.parametrize("exc_type, code, word", _exit_cases())
def test_a_batch_interrupted_as_its_progress_bar_closes_saves_every_file(
        exc_type, code, word, cli, tmp_path, monkeypatch, small_map_csv):
    """The signal as the progress display is taken down, after the batch returned
    (a reviewer's injection; before: "no output written")."""
    import contextlib

    import roughcli.cli.batch as cli_batch

    real = cli_batch.progress_callback

    @contextlib.contextmanager
    def closing_with_a_signal(*a, **k):
        with real(*a, **k) as callback:
            yield callback
        raise exc_type()

    monkeypatch.setattr(cli_batch, "progress_callback", closing_with_a_signal)
    _batch_of_two_is_saved_whole(cli, tmp_path, small_map_csv, code, word)


@pytest.mark.parametrize("where", ["pool shut down", "records combined"])
@pytest.mark.parametrize("exc_type, code, word", _exit_cases())
def test_a_batch_interrupted_after_its_last_file_saves_every_file(
        exc_type, code, word, where, cli, tmp_path, monkeypatch, small_map_csv):
    """The signal inside the batch run after its last file, while the pool shuts down or
    the records are combined (before: "interrupted after 2 of 2 files; no output
    written", seen by a reviewer with timeout -s INT near the end of a batch)."""


    import roughcli.runs.batch as batch_mod

    calls = []
    if where == "records combined":
        monkeypatch.setattr(batch_mod, "combine_records",
                            raise_once(batch_mod.combine_records, exc_type, calls))
    else:
        real_get = batch_mod.get_executor

        def get_executor(*a, **k):
            backend = real_get(*a, **k)
            close = backend.close

            def close_once():
                calls.append(1)
                close()
                if len(calls) == 1:
                    raise exc_type()

            backend.close = close_once
            return backend

        monkeypatch.setattr(batch_mod, "get_executor", get_executor)
    _batch_of_two_is_saved_whole(cli, tmp_path, small_map_csv, code, word, workers=2)
    assert calls, "the fault was not injected"


@pytest.mark.parametrize("exc_type, code, word", _exit_cases())
def test_interrupt_while_reading_in_process(exc_type, code, word, cli, tmp_path, monkeypatch,
                                            small_map_csv):
    import roughcli.runs.pipeline as pipeline

    def prepare(*a, **k):
        raise exc_type()

    monkeypatch.setattr(pipeline, "prepare", prepare)
    res = cli("solve", small_map_csv, "--sections", "0", "--g0", "0", "-o", tmp_path / "r.nc")
    assert not (tmp_path / "r.nc").exists()
    assert res.exit_code == code


# --- batch --dask local: Ctrl-C (SIGINT to the foreground process group) -----------------


@pytest.mark.slow  # starts a LocalCluster: several seconds
def test_ctrl_c_during_batch_dask_local(tmp_path):
    """Ctrl-C while a local Dask cluster solves: one line, exit 130, nothing written.

    Before: a KeyboardInterrupt traceback from distributed. The signal goes to the whole
    process group after the first file is reported done (the marker line), as a terminal's
    Ctrl-C does."""
    pytest.importorskip("distributed", reason="the dask extra")
    import shutil

    files = []
    for i in range(6):
        files.append(tmp_path / f"m{i}.h5")
        shutil.copy(LINER, files[-1])
    out = tmp_path / "batch.nc"
    cmd = _command() + ["batch", *map(str, files), "--dask", "local", "--workers", "2",
                        "--sections", "0,0.1,0.2,0.3", "--solver", "clarabel", "-o", str(out)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, env=_env())
    reader = _StderrReader(proc)
    pgid = proc.pid
    leftover = ""
    try:
        _wait_until_solving(proc, reader)
        os.killpg(pgid, signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is not None:
            leftover = _survivors(pgid)
        if _group_alive(pgid):
            os.killpg(pgid, signal.SIGKILL)
        proc.wait(timeout=30)
    err = reader.text()
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    # the files finished before the signal are kept (README: --resume does the rest)
    assert re.fullmatch(r"roughcontact: error: interrupted after \d+ of 6 files; (no output "
                        r"written|the finished files are in .*batch\.nc: run the same command "
                        r"with --resume to do the rest)", lines[0]), err
    assert out.exists() == ("--resume" in lines[0])
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".part")]
    assert not leftover, f"processes of the run still alive after it exited:\n{leftover}"


_DEAD_MID_SEND = """
import os, signal, time
from roughcli.runs.executors import ForkedPool

def echo(blob):  # a big task in, a bigger result out: both pipes always busy
    return blob * 8

pool = ForkedPool(2)
results = pool.imap(echo, [b"x" * 4_000_000] * 200)
next(results)
time.sleep(0.3)  # the workers are sending 32 MB results, the feeder writing 4 MB tasks
for proc in list(pool.executor._processes.values()):
    os.kill(proc.pid, signal.SIGKILL)  # dead mid-send, as a signal to the group leaves them
pool.abort()
print("aborted", flush=True)
"""


def test_abort_frees_a_pool_whose_workers_died_mid_send():
    # Before end_workers, the executor's thread waited for the rest of a half-sent result
    # for ever (this process held the pipe's write end) and abort() with it: 3 of 3 hung.
    run = subprocess.run([sys.executable, "-c", _DEAD_MID_SEND], capture_output=True,
                         text=True, timeout=60, env=_env())
    assert (run.returncode, run.stdout, run.stderr) == (0, "aborted\n", "")


@pytest.mark.parametrize("sig", [pytest.param(signal.SIGTERM, id="SIGTERM"),
                                 pytest.param(signal.SIGINT, id="SIGINT")])
def test_a_signal_during_the_stresses_ends_the_run(sig, tmp_path):
    """--stress --fields sends ~180 kB tasks and tens of MB of results through the pool
    after the sections: a signal to the group then hung the run (the reviewer's 5 of 8
    Ctrl-C, 2 of 2 SIGTERM) on a half-sent result or on the call queue's feeder at exit."""
    out = tmp_path / "s.nc"
    cmd = _command() + ["solve", str(LINER), "--all-sections", "--stress", "--fields",
                        "--workers", "2", "--memory-budget", "8000", "-o", str(out)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, env=_env())
    reader = _StderrReader(proc)
    timed_out = False
    try:
        deadline = time.monotonic() + MAX_WAIT
        while sum(ln.strip() == _MARKER for ln in reader.lines) < 702:  # the sections done
            assert proc.poll() is None and time.monotonic() < deadline, reader.text()
            time.sleep(0.01)
        # into the stresses (~8 s here; the old hang needed their pipes full: 0 of 1 right
        # after the sections, 2 of 2 at 2-3 s after them); no event to wait for inside them
        time.sleep(1.5)
        assert proc.poll() is None, reader.text()
        os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            timed_out = True
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    err = reader.text()
    assert not timed_out, f"the run did not stop within {STOP_TIMEOUT} s of the signal"
    word = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}[sig]
    assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], err
    assert err.strip() == (f"roughcontact: error: {word} after 702 of 702 sections, during "
                           f"the subsurface stresses; no output written"), err
    assert sorted(p.name for p in tmp_path.iterdir()) == []
