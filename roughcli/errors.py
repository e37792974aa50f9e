"""Error hierarchy of roughcontact.

Every error raised on purpose by the library derives from :class:`RoughContactError`
and from the builtin it refines, so callers can catch either. The CLI maps each class to
an exit code (see ``EXIT_CODES``) and prints its message as one line.
"""

from __future__ import annotations

__all__ = [
    "RoughContactError",
    "InputFileError",
    "InputFormatError",
    "InvalidPointsError",
    "MetadataError",
    "ParameterError",
    "SectionError",
    "KernelNotPositiveDefiniteError",
    "ConfigError",
    "OutputError",
    "SolverError",
    "MissingDependencyError",
]  # (and the helper reraise_reworded: __all__ lists the error classes only)


class RoughContactError(Exception):
    """Base class of every error raised on purpose by roughcontact."""

    exit_code = 2


class InputFileError(RoughContactError, FileNotFoundError):
    """The input path does not exist, is a folder or cannot be opened."""


class InputFormatError(RoughContactError, ValueError):
    """The input file is not of a readable format or its content is malformed."""


class InvalidPointsError(InputFormatError):
    """A section has invalid points and ``--missing error`` refuses them.

    ``where`` names the section (e.g. "section y = 0.02 mm (row 2)"), ``what`` says what
    it has ("2 invalid points (longest run 1)", "no valid point"): the areal mode words
    the same refusal for the whole map."""

    def __init__(self, message: str, where: str = "", what: str = ""):
        super().__init__(message)
        self.where, self.what = where, what


class MetadataError(RoughContactError, ValueError):
    """Pixel size or units are missing, invalid or in conflict with the file."""


class ParameterError(RoughContactError, ValueError):
    """A physical or solver parameter is out of its valid range."""


class SectionError(RoughContactError, ValueError):
    """A requested section lies outside the map or is given twice."""


class KernelNotPositiveDefiniteError(RoughContactError, ValueError):
    """The influence matrix is not positive definite (SPEC Sec. 4)."""


class ConfigError(RoughContactError, ValueError):
    """The TOML config is unreadable or has an unknown key or a bad value."""


class OutputError(RoughContactError, OSError):
    """The output file cannot be written (exists, no space, not writable)."""


class SolverError(RoughContactError, RuntimeError):
    """The solver backend failed outright (not a per-section non-convergence)."""


class MissingDependencyError(RoughContactError, ImportError):
    """An optional dependency needed for this feature is not installed."""


def reraise_reworded(exc: RoughContactError, text: str):
    """Raise ``exc`` again with the message ``text`` (the same class, chained), e.g. with
    the user's own names in it; as it was when ``text`` is its message already, or when
    its class takes other arguments than a message."""
    if text == str(exc):
        raise exc
    try:
        renamed = type(exc)(text)
    except TypeError:  # an error class with another signature: its own words
        raise exc from None
    raise renamed from exc
