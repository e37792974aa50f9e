"""The console-script entry ``roughcontact`` (``roughcli.cli:main``).

Its first line installs the process's signal policy (:mod:`roughcli.cli._signals`), then
it imports the commands (typer, rich and, through them, numpy) and runs one; the previous
handlers are back when it returns. Whatever the moment of a SIGINT or SIGTERM -- imports,
argument parsing, reading, solving, writing, printing the table -- the process ends with
one line on stderr and exit 130 or 143, never a traceback.

The console script (and ``python -m roughcli``) calls :func:`console_main`: :func:`main`,
then the exit without the interpreter's teardown (:func:`exit_now`).
"""

from __future__ import annotations

import signal
import sys

__all__ = ["main", "console_main", "exit_now"]


def _stop_line(signum: int) -> str:
    from roughcli.cli import _signals

    word = "terminated" if signum == signal.SIGTERM else "interrupted"
    done = _signals.written()
    if done:
        return (f"roughcontact: error: {word}; {', '.join(done)} "
                f"{'is' if len(done) == 1 else 'are'} complete (written before the signal "
                f"took effect)")
    return f"roughcontact: error: {word}; no output written"


def _say(line: str) -> None:
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass


def _open_closed_streams() -> None:
    """A standard stream closed by the caller (``>&-``, ``2>&-``) is None in Python: give
    it the null device, so that a table or a progress bar written there goes nowhere
    instead of failing the run (the result file is still written)."""
    import os

    for name in ("stdout", "stderr"):
        if getattr(sys, name) is None:
            setattr(sys, name, open(os.devnull, "w"))  # noqa: SIM115 -- for the process


def _run() -> int:
    import roughcli.cli.commands  # noqa: F401  (registers every command on the app)
    from roughcli.cli._app import app

    try:
        app()  # standalone: usage errors and typer.Exit end in SystemExit
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            return exc.code or 0
        _say(str(exc.code))
        return 1
    except BrokenPipeError:  # the reader of stdout left (``| head``): silent, exit 1
        return 1
    except OSError as exc:
        import errno

        if exc.errno not in (errno.ENOSPC, errno.EIO, errno.EBADF, errno.EDQUOT):
            raise  # not a stream that cannot be written: as before
        # what the commands print (tables, CSV rows) could not be written
        _say(f"roughcontact: error: cannot write to standard output or error "
             f"({exc.strerror or exc}): check where they go (a full disk, a closed pipe)")
        return 1
    return 0


def main():
    """Run one command under the signal policy; exit with its code."""
    from roughcli.cli import _signals

    _open_closed_streams()
    old = _signals.install()
    try:
        try:
            code = _run()
            if code in (_signals.EXIT_INTERRUPTED, _signals.EXIT_TERMINATED) \
                    and not _signals.announced():
                # typer turns a KeyboardInterrupt it catches into exit 130, silently
                _say(_stop_line(_signals.received() or signal.SIGINT))
        except KeyboardInterrupt:
            code = _signals.EXIT_INTERRUPTED
            _say(_stop_line(signal.SIGINT))
        except _signals.Terminated:
            code = _signals.EXIT_TERMINATED
            _say(_stop_line(signal.SIGTERM))
        late = _signals.received()
        if late is not None and code not in (_signals.EXIT_INTERRUPTED,
                                             _signals.EXIT_TERMINATED):
            # the signal's exception was swallowed (e.g. raised inside a weakref callback
            # of h5py) and the run went on to the end: still the signal's exit code
            code = _signals.exit_code_for(late)
            _say(_stop_line(late))
    except (KeyboardInterrupt, _signals.Terminated) as exc:  # a second signal meanwhile
        code = _signals.exit_code_for(signal.SIGTERM if isinstance(exc, _signals.Terminated)
                                      else signal.SIGINT)
    finally:
        _signals.restore(old)
    sys.exit(code)


def exit_now(code: int) -> None:
    """End the process with ``code`` once its work is done, skipping the teardown.

    After the command returns, CPython's finalisation frees every module and object one
    by one: 0.33-0.40 s of the map command's ~2.4 s (numpy, scipy, xarray, pandas, h5py;
    ``benchmarks/bench_startup.py``) that no one waits for. So the streams are flushed,
    the atexit handlers run (temporary directories, multiprocessing, h5py) and
    ``os._exit`` ends the process. Where that could lose something it is not done and
    ``sys.exit`` runs the full teardown: another thread is still alive (a Dask cluster's,
    a writer's) or an atexit handler fails. Output that cannot be flushed to stdout (a
    full disk: one line on stderr; a reader that left the pipe: silent) ends with exit 1.
    """
    import atexit
    import os
    import threading

    if threading.active_count() > 1:
        sys.exit(code)
    try:
        atexit._run_exitfuncs()
    except BaseException:  # noqa: BLE001 -- the ordinary exit reports it as it always did
        sys.exit(code)
    try:
        if sys.stdout is not None:
            sys.stdout.flush()  # the last CSV rows may still be buffered
    except BrokenPipeError:  # the reader left (``| head``): silent, exit 1, as click does
        code = code or 1
    except OSError as exc:
        _say(f"roughcontact: error: cannot write to standard output or error "
             f"({exc.strerror or exc}): check where they go (a full disk, a closed pipe)")
        code = code or 1
    try:
        if sys.stderr is not None:
            sys.stderr.flush()
    except OSError:
        pass
    os._exit(code)


def console_main() -> None:
    """The ``roughcontact`` console script: :func:`main`, then :func:`exit_now`.

    Once :func:`main` has returned (its handlers restored) the exit code is decided: a
    SIGINT or SIGTERM arriving now (the same stop sent twice, as ``timeout(1)`` does)
    is ignored instead of killing the process with the signal's default action.
    """
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)
    exit_now(code)
