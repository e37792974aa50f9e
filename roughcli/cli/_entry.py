"""The console-script entry ``roughcontact`` (``roughcli.cli:main``).

Its first line installs the process's signal policy (:mod:`roughcli.cli._signals`), then
it imports the commands (typer, rich and, through them, numpy) and runs one; the previous
handlers are back when it returns. Whatever the moment of a SIGINT or SIGTERM -- imports,
argument parsing, reading, solving, writing, printing the table -- the process ends with
one line on stderr and exit 130 or 143, never a traceback.
"""

from __future__ import annotations

import signal
import sys

__all__ = ["main"]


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
    return 0


def main():
    """Run one command under the signal policy; exit with its code."""
    from roughcli.cli import _signals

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
