"""File digests: the one SHA-256 of an input used by provenance, resume and plots."""

from __future__ import annotations

import hashlib
import os
import stat

__all__ = ["file_sha256", "regular_file_sha256"]


def file_sha256(path) -> str:
    """Hex SHA-256 of the file at ``path``, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def regular_file_sha256(path) -> str:
    """:func:`file_sha256` of a regular file; "" for anything else or an unreadable path
    (a batch records a file it could not read; a FIFO is never opened)."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return ""
        return file_sha256(path)
    except OSError:
        return ""
