"""Where the tasks of a batch run: in this process, a local process pool, or Dask.

Every executor has the same four methods (``submit``, ``wait_first``, ``cancel``,
``close``), so :func:`roughcli.runs.batch.run_batch` does not know which one it drives.
The local pool starts its workers with ``spawn`` (forked workers can hang on BLAS or solver
locks inherited mid-use); the one exception is :func:`process_pool` with ``fork=True``, which
the section pool of ``solve`` asks for only when :func:`fork_is_safe` (Linux, no other Python
thread in the process).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
from pathlib import Path

from roughcli.errors import MissingDependencyError, ParameterError

__all__ = ["DASK_MISSING_MESSAGE", "InlineExecutor", "PoolExecutor", "DaskExecutor",
           "require_dask", "get_executor", "executor_target", "held_signals", "worker_signals",
           "dask_setup", "spawn_context", "process_pool", "pool_initializer", "fork_is_safe",
           "quiet_cancelled_future_reports"]


@contextlib.contextmanager
def held_signals(*, tracker: bool = True):
    """Hold SIGINT and SIGTERM (blocked, not lost) while worker processes are started.

    A spawned worker reads its start-up data from a pipe the parent writes; an interrupt
    raised in the parent half-way through that write left the worker a truncated pickle
    ("pickle data was truncated" on stderr), and a Ctrl-C sent to the process group hit
    workers still importing (a KeyboardInterrupt traceback). Held here, the signal is
    delivered to the parent as soon as the start-up is complete. The workers inherit the
    mask: SIGINT stays blocked in them for good (the parent alone handles Ctrl-C), and
    :func:`worker_signals` unblocks SIGTERM, so that ``Pool.terminate`` ends them.
    A forked pool (``tracker=False``) registers no named semaphores, so it needs no
    resource tracker (whose start costs a fresh interpreter).
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    if tracker:
        _start_resource_tracker()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker before a hold (see below)."""
    # multiprocessing starts its resource tracker on the first pool or lock, and
    # ensure_running() UNBLOCKS SIGINT and SIGTERM after spawning it: started inside the hold,
    # it would end the hold early and let a Ctrl-C hit workers still importing ("Fatal
    # Python error: init_import_site"). Started first, it leaves the hold alone.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()


def worker_signals() -> None:
    """In a worker: ignore SIGINT, take SIGTERM with its default action (end)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})

def dask_setup(worker) -> None:
    """Dask preload hook, run in each worker process of ``--dask local``: ignore SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


DASK_MISSING_MESSAGE = "--dask needs dask and distributed: pip install 'roughcli[dask]'"


class InlineExecutor:
    """workers = 1: run each task in this process, one at a time, when waited for."""

    class Future:
        def __init__(self, fn, args):
            self.fn, self.args, self.done, self.value, self.exc = fn, args, False, None, None

        def run(self):
            try:
                self.value = self.fn(*self.args)
            except Exception as exc:  # re-raised by result(), like a real future
                self.exc = exc
            self.done = True

        def result(self):
            if self.exc is not None:
                raise self.exc
            return self.value

    def submit(self, fn, *args):
        return self.Future(fn, args)

    def wait_first(self, futures):
        for f in futures:
            if not f.done:
                f.run()
                return [f]
        return list(futures)

    def cancel(self, futures):
        pass

    def abort(self):
        pass

    def close(self):
        pass


def end_workers(executor, *, wait: float = 5.0) -> None:
    """End the workers of a ``ProcessPoolExecutor`` now and free its thread (an interrupt).

    A worker ended while it sent a result (a task of 32 sections with ``--fields
    --stress`` is tens of MB) leaves part of a message in the result pipe, and the
    executor's thread waits in ``recv`` for the rest for ever: this process holds the
    pipe's write end too, so the read never sees EOF (a Ctrl-C hung ``solve
    --all-sections --stress --fields`` in 5 of 8 tries; the pool's shutdown then waited
    on that thread). So: SIGTERM to every worker, SIGKILL to any still there after
    ``wait`` seconds, and once all are gone this process's copy of the write end is
    closed: the read ends (EOF), the thread marks the pool broken and ends (CPython's
    ``terminate_broken`` then frees the call queue's feeder, gh-94777), and the exit does
    not wait for that feeder (below). No-op on a pool already shut down.
    """
    from multiprocessing.connection import wait as wait_ready

    procs = list((getattr(executor, "_processes", None) or {}).values())
    for proc in procs:
        with contextlib.suppress(OSError, ValueError):
            proc.terminate()
    for signal_next in (True, False):
        pending = {proc.sentinel: proc for proc in procs if proc.exitcode is None}
        deadline = time.monotonic() + wait
        while pending and time.monotonic() < deadline:
            # sentinels, not join(): the executor's own thread may reap the same children
            for ready in wait_ready(list(pending), timeout=deadline - time.monotonic()):
                pending.pop(ready, None)
        if not pending or not signal_next:
            break
        for proc in pending.values():
            with contextlib.suppress(OSError, ValueError):
                proc.kill()
    writer = getattr(getattr(executor, "_result_queue", None), "_writer", None)
    if writer is not None:
        with contextlib.suppress(OSError):
            writer.close()
    # The call queue's feeder thread may be blocked writing a task (the stresses' pressures:
    # ~180 kB a task) into a full pipe that no worker reads any more; this process's exit
    # joined it for ever (a SIGTERM during the stresses). Its tasks are void now: the exit
    # does not wait for it. (Its read end is CPython's to close, in terminate_broken: closed
    # here too, the two closes raced, "Bad file descriptor".)
    calls = getattr(executor, "_call_queue", None)
    if calls is not None:
        with contextlib.suppress(Exception):
            calls.cancel_join_thread()


class PoolExecutor:
    """The local process pool (spawn, like the pipeline's section pool)."""

    def __init__(self, workers: int):
        from concurrent.futures import ProcessPoolExecutor

        quiet_cancelled_future_reports()
        self.pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_signals,
                                        mp_context=spawn_context())

    def submit(self, fn, *args):
        with held_signals():  # a submit may start worker processes
            return self.pool.submit(fn, *args)

    def wait_first(self, futures):
        from concurrent.futures import FIRST_COMPLETED, wait

        return list(wait(futures, return_when=FIRST_COMPLETED).done)

    def cancel(self, futures):
        for f in futures:
            f.cancel()

    def abort(self):
        """End the workers now (interrupt): running tasks are not waited for."""
        end_workers(self.pool)  # (a pool already shut down has none left)

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


def require_dask() -> None:
    """Raise :class:`MissingDependencyError` unless dask and distributed are importable."""
    _import_distributed()


def _import_distributed():
    try:
        import dask  # noqa: F401
        import distributed
    except ImportError:
        raise MissingDependencyError(DASK_MISSING_MESSAGE) from None
    return distributed


CONNECT_TIMEOUT = 10.0  # s for a Dask scheduler to answer, handshake included


def _connect(distributed, target: str):
    """A Client of the scheduler at ``target``, or the one-line error within the bound.

    ``Client(timeout=...)`` bounds the TCP connect but not the handshake that follows, so a
    server that accepts and never answers would block for ever: the client is built in a
    daemon thread that is given up after :data:`CONNECT_TIMEOUT` (+ 5 s of grace).
    A server that answers in another protocol (HTTP) makes distributed read a garbage frame
    length and try to allocate it (MemoryError): reported as not a Dask scheduler.
    """
    import threading

    outcome: dict = {}

    def build():
        try:
            outcome["client"] = distributed.Client(target, timeout=f"{CONNECT_TIMEOUT:g}s")
        except BaseException as exc:  # handed to the caller's thread, which classifies it
            outcome["error"] = exc

    thread = threading.Thread(target=build, name="roughcontact-dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT + 5.0)
    hint = (f"start one with `dask scheduler` (and `dask worker {target}`), or use "
            f"--dask local")
    if thread.is_alive():
        raise ParameterError(f"--dask {target!r}: no Dask scheduler answered within "
                             f"{CONNECT_TIMEOUT:g} s (the server accepted the connection but "
                             f"never replied); {hint}")
    exc = outcome.get("error")
    if isinstance(exc, MemoryError):
        raise ParameterError(f"--dask {target!r} answered, but not as a Dask scheduler (another "
                             f"protocol, e.g. HTTP): check the address and port; {hint}")
    if isinstance(exc, ValueError):  # distributed parses the address before connecting
        raise ParameterError(f"--dask {target!r} is not a scheduler address ({exc}): give "
                             f"tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786, or --dask local")
    if isinstance(exc, (OSError, TimeoutError)):
        raise ParameterError(f"--dask {target!r}: no Dask scheduler answered within "
                             f"{CONNECT_TIMEOUT:g} s ({type(exc).__name__}); {hint}")
    if exc is not None:
        raise exc
    return outcome["client"]


class _SyncCancelNameError:
    """Logging filter: drops tornado's report of distributed's ``sync`` cancel callback
    failing with ``NameError: cannot access free variable 'future'``.

    distributed (2026.11) schedules that callback when a KeyboardInterrupt ends a
    blocking client call; if the interrupt came before the call's coroutine had created
    its future, the callback reads the unbound name, and tornado prints the traceback on
    stderr (a Ctrl-C during ``batch --dask local`` printed it one run in four). There
    was nothing to cancel, so the report is only noise; any other record passes.
    """

    @staticmethod
    def filter(record) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if not isinstance(exc, NameError) or "free variable 'future'" not in str(exc):
            return True
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        code = tb.tb_frame.f_code if tb is not None else None
        return not (code is not None and code.co_name == "cancel"
                    and Path(code.co_filename).parts[-2:] == ("distributed", "utils.py"))


def quiet_sync_cancel_reports() -> None:
    """Install :class:`_SyncCancelNameError` on tornado's application logger (once)."""
    import logging

    logger = logging.getLogger("tornado.application")
    if not any(isinstance(f, _SyncCancelNameError) for f in logger.filters):
        logger.addFilter(_SyncCancelNameError())


def _cancelled_future_race(args) -> bool:
    """Whether a thread's uncaught exception is CPython 3.11's pool race: the executor's
    manager thread, failing the pending futures of a pool whose workers were ended
    (``terminate_broken``), calls ``set_exception`` on one that this thread has just
    cancelled (``Executor.map`` cancels its futures when a Ctrl-C ends the loop over its
    results) and dies with ``InvalidStateError: CANCELLED: <Future ...>``."""
    from concurrent.futures import InvalidStateError

    if not isinstance(args.exc_value, InvalidStateError):
        return False
    tb = args.exc_traceback
    while tb is not None:
        code = tb.tb_frame.f_code
        if (code.co_name == "terminate_broken"
                and Path(code.co_filename).parts[-2:] == ("futures", "process.py")):
            return True
        tb = tb.tb_next
    return False


def quiet_cancelled_future_reports() -> None:
    """Drop :func:`_cancelled_future_race`'s traceback (printed on stderr by
    ``threading.excepthook``, 2 to 4 runs in 10 of a SIGTERM to ``solve --all-sections``
    or ``batch``): the future was cancelled and the workers are being ended, so there is
    nothing to report. Every other uncaught thread exception reaches the hook as before.
    Installed once per process, by the local pools."""
    import threading

    hook = threading.excepthook
    if getattr(hook, "drops_cancelled_future_race", False):
        return

    def excepthook(args):
        if not _cancelled_future_race(args):
            hook(args)

    excepthook.drops_cancelled_future_race = True
    threading.excepthook = excepthook


@contextlib.contextmanager
def _kept_environ(environ: dict):
    """Give this process back its environment after the block: distributed's nanny sets
    MALLOC_TRIM_THRESHOLD_, OMP/MKL/OPENBLAS_NUM_THREADS, PYTHONHASHSEED and
    __DASK_PARENT_PID in ``os.environ`` to pass them to its workers, and leaves them, so
    every process the caller starts afterwards inherited them (glibc then trimmed the
    heap of a later CLI run: its peak RSS 155 MiB instead of 190, which failed the
    memory-estimate test after the docs' Dask example)."""
    try:
        yield
    finally:
        for key in [k for k in os.environ if k not in environ]:
            del os.environ[key]
        for key, value in environ.items():
            if os.environ.get(key) != value:
                os.environ[key] = value


class DaskExecutor:
    """A Dask cluster: ``"local"`` (a LocalCluster), an address, or a ``Client``."""

    def __init__(self, target, workers: int):
        import logging

        distributed = _import_distributed()
        quiet_sync_cancel_reports()
        self.distributed = distributed
        self.cluster = None
        self.own_client = True
        self.environ = dict(os.environ)
        if isinstance(target, distributed.Client):
            self.client, self.own_client = target, False
        elif target == "local":
            # A Ctrl-C goes to the whole process group: the workers ignore SIGINT (the
            # preload's dask_setup below; held while they start), so this process alone
            # reports it (one line, exit 130) and close() ends the workers.
            with held_signals(), _kept_environ(self.environ):
                # The scheduler always serves HTTP (health, metrics), on port 8787 unless
                # told otherwise: with 8787 taken (another cluster on the machine) it said
                # so in a UserWarning on stderr. A free loopback port says nothing.
                self.cluster = distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.ERROR,
                    scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                    preload=[__name__])
                self.client = distributed.Client(self.cluster)
        else:
            self.client = _connect(distributed, str(target))

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def wait_first(self, futures):
        return list(self.distributed.wait(futures, return_when="FIRST_COMPLETED").done)

    def cancel(self, futures):
        if futures:
            self.client.cancel(list(futures))

    def abort(self):
        pass

    def close(self):
        if self.own_client:
            self.client.close()
        if self.cluster is not None:
            with _kept_environ(self.environ):  # (a worker restarted meanwhile set it again)
                self.cluster.close()


def get_executor(kind: str, workers: int, *, dask=None, tasks: int | None = None):
    """The one executor factory of the batches (sections and areal maps).

    Parameters
    ----------
    kind : "local" or "dask"
        ``"local"``: this process (``workers == 1``) or a spawned process pool;
        ``"dask"``: a Dask cluster named by ``dask``.
    workers : int
        Local processes, or the workers of ``dask="local"`` (a LocalCluster).
    dask : "local", a scheduler address (``tcp://host:8786``) or a distributed.Client
        Only with ``kind="dask"``.
    tasks : int, optional
        Number of tasks the local pool will get: it never starts more processes.
    """
    if kind == "local":
        if dask is not None:
            raise ParameterError("a local executor takes no `dask` target")
        n = max(1, min(int(workers), tasks)) if tasks is not None else max(1, int(workers))
        return InlineExecutor() if n == 1 else PoolExecutor(n)
    if kind != "dask" or dask is None:
        raise ParameterError(f"executor kind {kind!r}: use 'local', or 'dask' with a target")
    return DaskExecutor(dask, workers)


def executor_target(executor):
    """``run_batch``'s ``executor=`` -> (kind, dask target) for :func:`get_executor`.

    ``"local"``/None: the local pool; ``"dask-local"``: a LocalCluster; anything else (an
    address or a Client): that cluster. Checks that dask is installed before any work.
    """
    if executor in ("local", None):
        return "local", None
    target = "local" if executor == "dask-local" else executor
    if isinstance(target, str):
        require_dask()  # before any work: the message, not an ImportError half-way
    return "dask", target


def spawn_context():
    """The start method of every worker process of the package: spawn, never fork (a
    forked child can inherit locks held by BLAS or solver threads and hang)."""
    import multiprocessing

    return multiprocessing.get_context("spawn")


def pool_initializer(initializer, initargs) -> None:
    """In a worker of :func:`process_pool`: the worker signals, then ``initializer``."""
    worker_signals()
    if initializer is not None:
        initializer(*initargs)


def fork_is_safe() -> bool:
    """Whether a pool may fork this process instead of spawning fresh interpreters.

    Forking copies the process as it is, so its workers start in milliseconds with every
    module imported (a spawned worker imports numpy, scipy and the package again, ~0.5 s
    of CPU). What makes fork hang is a lock held by another thread at the moment of the
    fork (the child inherits it locked, and nobody releases it): this says yes only on
    Linux and when this process runs no other Python thread (a fresh ``roughcontact``
    process; not a progress bar's refresh thread, a Dask worker or a threaded caller).
    OpenBLAS, the one native thread pool of the solve, quiesces its threads at fork
    (``pthread_atfork``).
    """
    import multiprocessing
    import threading

    return (sys.platform.startswith("linux") and threading.active_count() == 1
            and "fork" in multiprocessing.get_all_start_methods())


@contextlib.contextmanager
def process_pool(workers: int, initializer=None, initargs=(), *, fork: bool = False):
    """The one factory of the local process pools (the sections of ``solve``, the sweeps;
    :class:`PoolExecutor` of the batches uses the same start method): spawned workers,
    signals held while they start (:func:`held_signals`), :func:`worker_signals` in each.
    Leaving the block terminates the workers, so an interrupt does not wait for the queue.

    ``fork=True``: forked workers instead (:class:`ForkedPool`), only when
    :func:`fork_is_safe` says so (the caller checks, before any thread of its own starts).
    """
    if fork:
        pool = ForkedPool(workers, initializer, initargs)
        try:
            yield pool
        except BaseException:
            pool.abort()
            raise
        pool.close()
        return
    with held_signals():
        pool = spawn_context().Pool(workers, initializer=pool_initializer,
                                    initargs=(initializer, initargs))
    with pool:
        yield pool


class ForkedPool:
    """Forked workers behind ``imap`` (in order, like ``multiprocessing.Pool.imap``).

    A ``concurrent.futures.ProcessPoolExecutor`` with the fork context, not a
    ``multiprocessing.Pool``: the Pool's ``terminate`` first takes the lock of its task
    queue, which a worker holds while it waits for a task, so a worker killed there (a
    SIGTERM to the whole process group, within milliseconds of a fork) left the parent
    waiting for ever (``tests/test_signals.py``, "SIGTERM-while-workers-start"). The
    executor notices a dead worker and never takes that lock. The workers are forked at
    the first ``imap`` (the executor starts them all then, before its own threads), with
    the signals held (:func:`held_signals`); ``initargs`` are inherited, not pickled.
    """

    def __init__(self, workers: int, initializer=None, initargs=()):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        quiet_cancelled_future_reports()
        self.executor = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("fork"),
            initializer=pool_initializer, initargs=(initializer, initargs))

    def imap(self, fn, items, chunksize: int = 1):
        import gc

        # gc.freeze: the objects that exist now are never scanned by the workers' garbage
        # collections, whose writes to every object's header would copy the pages they
        # share with this process (the usual fork recipe of the gc module's docs)
        gc.freeze()
        try:
            with held_signals(tracker=False):  # the first submit forks every worker
                return self.executor.map(fn, items, chunksize=chunksize)
        finally:
            gc.unfreeze()

    def abort(self) -> None:
        """End the workers now (an interrupt): running tasks are not waited for."""
        end_workers(self.executor)
        # wait=True: the executor's thread sees the workers gone and ends at once; left
        # running, it raced the interpreter's exit hook for its wake-up pipe (CPython
        # 3.11: "OSError: [Errno 9] Bad file descriptor" printed at exit)
        self.executor.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        self.executor.shutdown(wait=True)
