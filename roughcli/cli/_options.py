"""What ``solve`` and ``batch`` share: flags -> RunConfig, and a run with a progress bar."""

from __future__ import annotations

import sys
from contextlib import contextmanager

__all__ = ["problem_flags", "build_run_config", "progress_callback"]


def problem_flags(*, g0, **values) -> dict:
    """The ``section__key`` flags of the physical, solver and input options.

    ``values`` are the CLI parameters by name (Enums or None); ``g0`` is already parsed.
    """
    def v(name):
        x = values.get(name)
        return x.value if hasattr(x, "value") else x

    return dict(
        body1__modulus=v("modulus1"), body1__poisson=v("poisson1"), body1__radius=v("radius1"),
        body2__modulus=v("modulus2"), body2__poisson=v("poisson2"), body2__radius=v("radius2"),
        loading__g0=g0, loading__load=v("load"), loading__reference_length=v("reference_length"),
        loading__boundary=v("boundary"),
        solver__name=v("solver"), solver__tol=v("tol"), solver__max_iter=v("max_iter"),
        solver__workers=v("workers"),
        input__pixel_size=v("pixel_size"), input__height_unit=v("height_unit"),
        input__level=v("level"), input__dataset=v("dataset"), input__missing=v("missing"),
        input__max_gap=v("max_gap"), input__resample=v("resample"),
        input__length_unit=v("length_unit"),
        output__fields=v("fields"), output__compress=v("compress"),
    )


def build_run_config(config, flags, sections, every, all_sections):
    """Defaults < config file < flags; section flags replace the config's choice entirely."""
    from ..config import build_config
    from ..sections import parse_positions

    section_flags = sum([sections is not None, every is not None, bool(all_sections)])
    extra = {}
    if section_flags:
        extra = dict(sections__positions=list(parse_positions(sections)) if sections else None,
                     sections__every=every, sections__all=all_sections or None)
    cfg = build_config(config, **flags, **extra)
    if section_flags:
        cfg = cfg.with_values(
            sections__positions=parse_positions(sections) if sections else None,
            sections__every=every, sections__all=bool(all_sections))
    return cfg


@contextmanager
def progress_callback(console, description: str, total: int, quiet: bool, done: list):
    """Yield an ``on_..._done(i, n, item)`` callback; a rich bar only on a terminal.

    ``done[0]`` always holds the count, for the "interrupted after N of M" message.
    """
    if quiet or not sys.stderr.isatty():
        def count(i, n, item):
            done[0] = i

        yield count
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True) as progress:
        task = progress.add_task(description, total=total)

        def tick(i, n, item):
            done[0] = i
            progress.update(task, completed=i)

        yield tick
