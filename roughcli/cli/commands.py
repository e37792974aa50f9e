"""Importing this module registers every command on :data:`roughcli.cli._app.app`."""

from roughcli.cli import batch, info, plot, solve, summary, sweep, verify  # noqa: F401

__all__: list[str] = []

