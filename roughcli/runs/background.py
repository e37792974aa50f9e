"""Work done in a thread of this process while the main thread computes.

Used for imports only (:func:`roughcli.io.output.import_writer`): the result file needs
xarray, pandas and h5netcdf (~0.5 s of CPU), which load in this process while worker
processes solve (the main thread only waits for their results then). An import is
Python code that holds the interpreter lock, so beside a solve in this same process it
only competes: measured beside the areal solve (``benchmarks/bench_startup.py``, the
areal row) it slowed the solve by more than the import took, so only
:func:`roughcli.runs.pipeline.solve_sections` uses it, beside worker processes.

The thread is not a daemon: an interrupted run's exit waits for it (well under a second)
rather than freezing it mid-import, where it could hold a lock the exit needs.
"""

from __future__ import annotations

import contextlib
import threading

__all__ = ["in_background"]


@contextlib.contextmanager
def in_background(fn, *, name: str = "roughcontact-background"):
    """Run ``fn()`` in a thread beside the block; wait for it when the block ends.

    ``fn`` must not raise (an import helper catches its own errors and leaves them to
    the import that needs the module); None runs nothing.
    """
    if fn is None:
        yield
        return
    thread = threading.Thread(target=fn, name=name)
    thread.start()
    yield  # on an exception (an interrupt) not waited for here: the exit waits for it
    thread.join()
