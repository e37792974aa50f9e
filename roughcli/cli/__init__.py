"""The ``roughcontact`` command line: parse, build a config, call the library, report.

Exit codes: 0 success; 1 some sections failed and ``--strict`` was given, a section hit
an internal error (with or without ``--strict``), the areal solve of ``solve --areal``
failed, or a ``verify`` check failed; 2 bad
input or usage; 130 interrupted (SIGINT); 143 terminated (SIGTERM). Errors are one line on stderr
(``--debug`` adds the traceback). Result files are written atomically, never partially.
Each command lives in its own module and registers itself on ``app``; rich is used only
in this package.
"""

import os

# One BLAS thread per process: sections are parallel over processes (--workers), and
# OpenBLAS threads that spin-wait on a busy 2-core machine cost more than they give
# (measured: 0.6-4 s vs 0.03 s for one periodic section). Only where the user set nothing.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from roughcli.cli._entry import console_main, main  # noqa: E402  (light: signal policy first)

__all__ = ["app", "main", "console_main", "EXIT_OK", "EXIT_FAILED_SECTIONS", "EXIT_BAD_INPUT",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED"]


def __getattr__(name):
    """``app`` (every command registered) and the exit codes, imported on first use, so
    that the console-script entry (:func:`main`) installs its signal policy before typer,
    rich and numpy load."""
    if name in __all__ and name not in ("main", "console_main"):
        import roughcli.cli.commands  # noqa: F401  (registers the commands)
        from roughcli.cli import _app

        value = getattr(_app, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'roughcli.cli' has no attribute {name!r}")
