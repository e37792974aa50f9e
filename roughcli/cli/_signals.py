"""One signal policy for the ``roughcontact`` process (light: imports only the stdlib).

The console-script entry (:func:`roughcli.cli._entry.main`) installs it on its first line,
before the commands, typer, rich or numpy are imported, and restores the previous handlers
when the command returns, so a notebook or a test runner that calls the CLI keeps its own.
The commands never install handlers.

- SIGINT raises :class:`KeyboardInterrupt`, SIGTERM raises :class:`Terminated`; both are
  ``BaseException`` subclasses, so no ``except Exception`` of a reader or a solver
  back-end turns them into an error message or an internal error.
- The signal is also recorded (:func:`received`): when Python swallows the exception (a
  signal handled inside a weakref callback or a ``__del__``, which Python reports as
  "Exception ignored in ..."), the entry still ends with the signal's exit code, and the
  "Exception ignored" report of our own exception is not printed.
- A signal within :data:`REPEAT_GRACE_S` of the first is recorded only: the first one's
  exception is already ending the run, and its clean-up (a batch saves the finished
  files) must not be cut short by the same stop delivered twice -- ``timeout(1)`` sends
  its signal to the command and then to the command's process group, and a terminal's
  Ctrl-C pressed twice does the same. A later one raises again (a deliberate second
  request, e.g. when the clean-up takes long).
"""

from __future__ import annotations

import signal
import sys
import time

__all__ = ["Terminated", "install", "restore", "received", "reset", "exit_code_for",
           "note_written", "written", "announce", "announced"]

EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


class Terminated(BaseException):
    """SIGTERM received (a ``BaseException``, like ``KeyboardInterrupt``)."""


#: Seconds after the first signal in which another is recorded, not raised.
REPEAT_GRACE_S = 2.0

_received: list[int] = []
_first_at: list[float] = []
_written: list[str] = []
_announced: list[bool] = []


def _on_signal(signum, frame):
    now = time.monotonic()
    _received.append(signum)
    if _first_at and now - _first_at[0] < REPEAT_GRACE_S:
        return  # the stop already under way, delivered again: let its clean-up finish
    _first_at[:] = [now]
    if signum == signal.SIGTERM:
        raise Terminated()
    raise KeyboardInterrupt()


def _unraisable(hook):
    def quiet_hook(unraisable):
        if isinstance(unraisable.exc_value, (KeyboardInterrupt, Terminated)):
            return  # recorded in _received: the entry exits with its code
        hook(unraisable)

    quiet_hook.roughcontact = True
    return quiet_hook


def install() -> dict:
    """Install the policy; return what :func:`restore` needs to put the old one back."""
    reset()
    old = {"SIGINT": signal.signal(signal.SIGINT, _on_signal),
           "SIGTERM": signal.signal(signal.SIGTERM, _on_signal),
           "unraisablehook": sys.unraisablehook}
    sys.unraisablehook = _unraisable(sys.unraisablehook)
    return old


def restore(old: dict) -> None:
    """Put back the handlers that :func:`install` replaced."""
    signal.signal(signal.SIGINT, old["SIGINT"])
    signal.signal(signal.SIGTERM, old["SIGTERM"])
    sys.unraisablehook = old["unraisablehook"]


def received() -> int | None:
    """The first signal received since :func:`install` (None if none)."""
    return _received[0] if _received else None


def reset() -> None:
    _received.clear()
    _first_at.clear()
    _written.clear()
    _announced.clear()


def announce() -> None:
    """The command printed its own line about the signal (the entry adds none)."""
    _announced.append(True)


def announced() -> bool:
    return bool(_announced)


def exit_code_for(signum: int) -> int:
    return EXIT_TERMINATED if signum == signal.SIGTERM else EXIT_INTERRUPTED


def note_written(path) -> None:
    """Record a result file put in place (complete), for the message after a late signal."""
    _written.append(str(path))


def written() -> list[str]:
    return list(_written)
