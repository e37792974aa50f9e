"""Batch inputs: paths, globs and ``@list.txt`` files to an ordered list of files."""

from __future__ import annotations

import glob
import os
from pathlib import Path

from roughcli.errors import InputFileError, InputFormatError

__all__ = ["expand_inputs", "worker_path", "for_workers"]


def _expand_one(arg: str, where: str = "") -> list[Path]:
    # a file that exists is that file, even if its name holds glob characters ([red]x.csv)
    if glob.has_magic(arg) and not os.path.isfile(arg):
        matches = sorted(p for p in glob.glob(arg, recursive=True) if not os.path.isdir(p))
        if not matches:
            raise InputFileError(
                f"{where}{arg!r} matches no file: check the pattern and the folder"
            )
        return [Path(p) for p in matches]
    return [Path(arg)]


def _read_list_file(arg: str) -> list[Path]:
    list_path = Path(arg[1:])
    if not list_path.is_file():
        raise InputFileError(f"list of inputs {str(list_path)!r} does not exist: check the path "
                             f"after '@'")
    try:
        text = list_path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputFormatError(f"list of inputs {str(list_path)!r} is not a UTF-8 text file") from None
    out = []
    base = list_path.parent
    for lineno, line in enumerate(text.splitlines(), 1):
        entry = line.strip()
        if not entry or entry.startswith("#"):
            continue
        entry = os.path.expanduser(entry)
        if not os.path.isabs(entry) and str(base) not in ("", "."):
            entry = str(base / entry)
        out.extend(_expand_one(entry, f"{list_path.name}, line {lineno}: "))
    return out


def expand_inputs(args) -> list[Path]:
    """Input arguments to a list of files, in order, without duplicates.

    Each argument is a path, a glob (``data/*.h5``, ``**`` recurses) or ``@list.txt``: a
    text file of paths or globs, one per line, ``#`` starting a comment line; relative
    paths in it are relative to the list file's folder. A glob that matches no file is
    an error; a plain path is kept even if it does not exist (the batch records it as
    unreadable).

    Raises
    ------
    InputFileError
        A glob matches nothing, a list file is missing, or nothing is left.
    """
    paths: list[Path] = []
    for arg in args:
        arg = str(arg)
        paths.extend(_read_list_file(arg) if arg.startswith("@") else _expand_one(arg))
    seen = set()
    unique = []
    for p in paths:
        key = os.path.normcase(os.path.abspath(p))
        if key not in seen:
            seen.add(key)
            unique.append(p)
    if not unique:
        raise InputFileError("no input files: give paths, globs or @list.txt")
    return unique


def worker_path(name: str, kind: str) -> str | None:
    """Where a batch task reads the input ``name``: None (the name itself) on the local
    pool, which shares this process's working folder; the absolute path for Dask, whose
    workers run in their own folders (a relative name failed there as "does not
    exist")."""
    return None if kind == "local" else os.path.abspath(name)


def for_workers(cfg, kind: str):
    """``cfg`` as a batch's tasks get it: for Dask, the counter-face file
    (``body2.surface``) as an absolute path, like the inputs (:func:`worker_path`)."""
    surface = cfg.body2.surface
    if kind == "local" or surface is None or os.path.isabs(surface):
        return cfg
    return cfg.with_values(body2__surface=os.path.abspath(surface))
