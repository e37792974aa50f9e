"""One signal policy for the whole ``roughcontact`` process (issue 20, point 3).

Each subprocess test runs the real entry (``roughcli.cli:main``) with one test hook that
prints a marker line on stderr at a chosen moment and then blocks reading its (never
written) stdin, so the signal arrives at exactly that moment: no sleep is used as a
synchronisation. The moments are the ones that gave tracebacks or wrong exit codes:
importing the commands, reading the map, writing the file, printing the table after the
file is written, and a signal raised inside a weakref callback (which Python swallows).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import pytest
from conftest import REPO, stderr_of

pytestmark = [pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")]

MARKER = "test-marker: blocked"

# HOOK chooses where the run blocks; every hook prints MARKER and waits on stdin.
_WRAPPER = f"""
import os, sys
def block():
    sys.stderr.write({MARKER!r} + "\\n"); sys.stderr.flush()
    sys.stdin.readline()
hook = os.environ["HOOK"]
if hook in ("import", "read"):
    module = "typer" if hook == "import" else "h5py"
    class Finder:
        def find_spec(self, name, path=None, target=None):
            if name == module:
                sys.meta_path.remove(self)
                block()
            return None
    sys.meta_path.insert(0, Finder())
else:
    import xarray, weakref
    real = xarray.Dataset.dump_to_store
    def dump(self, *a, **k):
        if hook == "write":
            block()
        elif hook == "weakref":
            class Obj: pass
            obj = Obj()
            ref = weakref.ref(obj, lambda r: block())
            del obj  # the signal's exception is raised, and swallowed, in the callback
        return real(self, *a, **k)
    xarray.Dataset.dump_to_store = dump
    if hook == "table":
        import roughcli.cli.sweep as sweep
        real_print = sweep.print_curves
        def print_curves(*a, **k):
            block()
            return real_print(*a, **k)
        sweep.print_curves = print_curves
from roughcli.cli import main
sys.argv = ["roughcontact", *sys.argv[1:]]
main()
"""


def _run_until_marker(hook: str, sig: int, args: list[str], cwd) -> tuple[int, str]:
    env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=str(REPO), HOOK=hook)
    proc = subprocess.Popen([sys.executable, "-c", _WRAPPER, *args], cwd=cwd,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True, env=env)
    lines: list[str] = []
    seen = threading.Event()

    def read():
        for raw in iter(proc.stderr.readline, b""):
            line = raw.decode(errors="replace")
            if line.strip() == MARKER:
                seen.set()
            else:
                lines.append(line)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        if not seen.wait(120):
            pytest.fail(f"the hook {hook!r} was never reached: {''.join(lines)}")
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        proc.stdin.close()
    reader.join(timeout=30)
    return proc.returncode, "".join(lines)


def _h5_map(folder):
    from conftest import small_heights_um, write_h5

    path = folder / "map.h5"
    write_h5(path, {"heights": small_heights_um() * 1e-3})
    return path


CODE = {signal.SIGINT: 130, signal.SIGTERM: 143}
WORD = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_while_importing_the_commands(sig, tmp_path):
    """Before: a KeyboardInterrupt traceback (SIGINT in the first 0.1 s)."""
    code, err = _run_until_marker("import", sig, ["--version"], tmp_path)
    assert code == CODE[sig], err
    assert err == f"roughcontact: error: {WORD[sig]}; no output written\n"


def test_sigterm_while_reading_the_map(tmp_path):
    """Before: a traceback and exit 1."""
    path = _h5_map(tmp_path)
    code, err = _run_until_marker("read", signal.SIGTERM,
                                  ["solve", str(path), "--sections", "0", "--g0", "0"], tmp_path)
    assert code == 143, err
    assert err == ("roughcontact: error: terminated while reading the input; no output "
                   "written\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.h5"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_while_writing(sig, tmp_path):
    """Before: SIGTERM while writing gave a traceback and exit 0."""
    path = _h5_map(tmp_path)
    code, err = _run_until_marker("write", sig, ["solve", str(path), "--sections", "0,0.01",
                                                 "--g0", "0", "-q"], tmp_path)
    assert code == CODE[sig], err
    assert err == f"roughcontact: error: {WORD[sig]} after 2 of 2 sections; no output written\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.h5"]  # no result, no .part


@pytest.mark.parametrize("marker, args, name, dim, size", [
    # Before: the exception vanished inside a weakref callback ("Exception ignored in
    # ...") and the run ended with exit 0; the file, written after it, is complete.
    ("weakref", ["solve", "--sections", "0", "--g0", "0", "-q"], "map.contact.nc",
     "section", 1),
    # Before: a 57-line traceback ending in ``Terminated`` and exit 1.
    ("table", ["sweep", "--sections", "0", "--loads", "1,2"], "map.sweep.nc", "step", 2),
], ids=["solve-sigterm-in-a-weakref-callback", "sweep-sigterm-after-its-file"])
def test_sigterm_after_the_file_is_written_exits_143(marker, args, name, dim, size,
                                                     tmp_path):
    import xarray as xr

    path = _h5_map(tmp_path)
    code, err = _run_until_marker(marker, signal.SIGTERM, [args[0], str(path), *args[1:]],
                                  tmp_path)
    out = tmp_path / name
    assert code == 143, err
    assert err == (f"roughcontact: error: terminated; {out} is complete (written before the "
                   f"signal took effect)\n")
    with xr.open_dataset(out) as ds:
        assert ds.sizes[dim] == size


# --- in process: the handlers are the caller's again after a command --------------------


def test_commands_leave_the_callers_handlers(cli, small_map_csv, tmp_path):
    """Before: solve, sweep and batch left their SIGTERM handler in the calling process (a
    notebook or a test runner then ignored SIGTERM)."""
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    for args in (["solve", small_map_csv, "--sections", "0", "--g0", "0", "-q", "-o",
                  tmp_path / "a.nc"],
                 ["sweep", small_map_csv, "--sections", "0", "--loads", "1,2", "-q", "-o",
                  tmp_path / "b.nc"],
                 ["batch", small_map_csv, "--sections", "0", "--g0", "0", "-q", "-o",
                  tmp_path / "c.nc"]):
        res = cli(*args)
        assert res.exit_code == 0, stderr_of(res)
        assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_entry_restores_the_handlers(monkeypatch, capsys):
    from roughcli.cli import main

    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM),
              sys.unraisablehook)
    monkeypatch.setattr(sys, "argv", ["roughcontact", "--version"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("roughcontact ")
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM),
            sys.unraisablehook) == before


def test_a_repeated_signal_within_the_grace_is_recorded_not_raised(monkeypatch):
    """Real signals to this process under the policy: the first raises, a second within
    REPEAT_GRACE_S is only recorded (the first one's clean-up goes on), one after it
    raises again."""
    import time

    from roughcli.cli import _signals

    old = _signals.install()
    try:
        with pytest.raises(_signals.Terminated):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)  # the handler runs here
        try:
            os.kill(os.getpid(), signal.SIGINT)  # within the grace: no KeyboardInterrupt
            time.sleep(0.01)
        except KeyboardInterrupt:
            pytest.fail("the repeated signal within the grace raised")
        assert _signals.received() == signal.SIGTERM
        assert _signals._received == [signal.SIGTERM, signal.SIGINT]
        monkeypatch.setattr(_signals, "REPEAT_GRACE_S", 0.0)  # the grace is over
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
    finally:
        _signals.restore(old)
        _signals.reset()


@pytest.mark.skipif(sys.version_info >= (3, 12),
                    reason="CPython 3.12's terminate_broken ignores a cancelled future itself")
def test_the_pool_race_of_a_cancelled_future_is_not_reported(monkeypatch, capfd):
    """CPython 3.11's process-pool manager thread, failing the futures of a pool whose
    workers were ended, dies on one the main thread had just cancelled (a traceback on
    stderr 2-4 runs in 10 of a SIGTERM to solve or batch). Run with CPython's own
    ``terminate_broken`` on a cancelled future: nothing printed; another thread's
    InvalidStateError still is."""
    import threading
    import types
    from concurrent.futures import Future, InvalidStateError
    from concurrent.futures.process import _ExecutorManagerThread

    from roughcli.runs.executors import quiet_cancelled_future_reports

    monkeypatch.setattr(threading, "excepthook", threading.__excepthook__)
    quiet_cancelled_future_reports()
    quiet_cancelled_future_reports()  # once per process, however often asked

    cancelled = Future()
    assert cancelled.cancel()
    manager = types.SimpleNamespace(executor_reference=lambda: None,
                                    pending_work_items={0: types.SimpleNamespace(
                                        future=cancelled)})

    def run(target, *args):
        t = threading.Thread(target=target, args=args)
        t.start()
        t.join()
        return capfd.readouterr().err

    err = run(_ExecutorManagerThread.terminate_broken, manager, None)
    if "InvalidStateError" in err:  # pragma: no cover -- the filter failed
        raise AssertionError(err)
    assert err == ""

    def elsewhere():
        raise InvalidStateError("CANCELLED: somewhere else")

    assert "InvalidStateError: CANCELLED: somewhere else" in run(elsewhere)
