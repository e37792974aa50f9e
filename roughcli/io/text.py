"""Reading text height files: UTF-8 (BOM dropped), plain or gzip-compressed.

A gzip file is inflated through a bounded read: at most :data:`MAX_GZIP_TEXT_BYTES` of
text, so that a small archive that inflates to gigabytes (a "gzip bomb") is refused at
the cap instead of taking the machine's memory. :func:`text_lines` streams the lines
(the matrix reader parses them in bounded blocks straight into a float array, so a
text of N heights needs about 8 N bytes, not the ~60 N of Python lists of floats);
:func:`open_text` returns the whole text for the small dialects (line scans, point
lists, exports).
"""

from __future__ import annotations

import gzip
import io
import zlib
from pathlib import Path

from roughcli.errors import InputFormatError
from roughcli.io.magic import GZIP_MAGIC, read_magic

__all__ = ["GzipTextPath", "open_text", "head_bytes", "MAX_GZIP_TEXT_BYTES", "read_gzip_bounded",
           "text_lines", "check_gzip_size", "READ_FORMATS"]

#: Most text a .gz height file may inflate to [bytes] (256 MiB: about 30 million heights).
MAX_GZIP_TEXT_BYTES = 256 * 2**20


def check_gzip_size(path, limit: int = MAX_GZIP_TEXT_BYTES) -> int:
    """The inflated size of gzip file ``path`` [bytes], counted 1 MiB at a time; an error
    past ``limit`` bytes."""
    path = Path(path)
    try:
        with gzip.open(path, "rb") as fh:
            size = 0
            while size <= limit and (chunk := fh.read(2**20)):
                size += len(chunk)
    except (OSError, EOFError, zlib.error) as exc:
        raise InputFormatError(f"{path.name!r} is not a valid gzip file: {exc}") from None
    if size > limit:
        raise InputFormatError(
            f"{path.name!r} inflates to more than {limit / 2**20:.0f} MiB of text (the limit "
            f"for gzip-compressed heights): store the map as HDF5 or NetCDF, which are read "
            f"in parts"
        )
    return size


def read_gzip_bounded(path, limit: int = MAX_GZIP_TEXT_BYTES) -> bytes:
    """The inflated bytes of gzip file ``path``; an error past ``limit`` bytes."""
    path = Path(path)
    check_gzip_size(path, limit)
    try:
        with gzip.open(path, "rb") as fh:
            return fh.read()
    except (OSError, EOFError, zlib.error) as exc:
        raise InputFormatError(f"{path.name!r} is not a valid gzip file: {exc}") from None


#: What roughcontact reads, for a file that is none of it (prose, random bytes, ...).
READ_FORMATS = ("roughcontact reads text tables of numbers (a height matrix with '# dx = ...' "
                "header lines, x z line scans, x y z point lists) and the formats of "
                "docs/formats.md (.h5, .nc, .x3p, .gwy, .sur, .plu, ...)")


def text_lines(path: Path, encoding: str = "utf-8-sig"):
    """Yield the lines of text file ``path`` (newline stripped), streamed; gunzipped (at
    most :data:`MAX_GZIP_TEXT_BYTES`, checked before the first line) if it is gzip.

    Raises :class:`InputFormatError` for text that is not UTF-8 or a damaged gzip stream.
    """
    path = Path(path)
    gz = read_magic(path, 2) == GZIP_MAGIC
    if gz:
        check_gzip_size(path)
    raw = gzip.open(path, "rb") if gz else open(path, "rb")
    try:
        with io.TextIOWrapper(raw, encoding=encoding, newline=None) as fh:
            for line in fh:
                yield line.rstrip("\n")
    except UnicodeDecodeError:
        raise InputFormatError(
            f"{path.name!r} is not a text file of heights (not UTF-8): save a height table "
            f"as UTF-8, or check the file; {READ_FORMATS}") from None
    except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise InputFormatError(f"{path.name!r} is not a valid gzip file: {exc}") from None


class GzipTextPath(type(Path())):
    """A path whose ``read_text`` decompresses gzip: lets the text readers read ``.gz``."""

    def read_text(self, encoding=None, errors=None):
        return read_gzip_bounded(self).decode(encoding or "utf-8", errors or "strict")


def open_text(path: Path) -> str:
    """The whole text of ``path`` (UTF-8, BOM dropped), gunzipped if it is gzip."""
    path = Path(path)
    try:
        if read_magic(path, 2) == GZIP_MAGIC:
            return GzipTextPath(path).read_text(encoding="utf-8-sig")
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputFormatError(
            f"{path.name!r} is not a text file (not UTF-8): check the file or its extension"
        ) from None


def head_bytes(path: Path, gz: bool, nbytes: int = 16384) -> bytes:
    if gz:
        try:
            with gzip.open(path, "rb") as fh:
                return fh.read(nbytes)
        except (OSError, EOFError, zlib.error) as exc:
            raise InputFormatError(f"{path.name!r} is not a valid gzip file: {exc}") from None
    with open(path, "rb") as fh:
        return fh.read(nbytes)
