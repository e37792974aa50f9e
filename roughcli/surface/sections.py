"""Choosing y-sections (SPEC Sec. 5a).

Rows are y, measured from the first row (y_0 = 0). A requested y takes the nearest row,
k = floor(y / dy + 1/2); positions outside [0, (ny - 1) dy] by more than half a row are
errors. A single profile has one section, row 0 at y = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from roughcli.errors import SectionError

__all__ = ["SectionChoice", "parse_positions", "choose_rows", "DEFAULT_SECTIONS",
           "DEFAULT_SECTIONS_RULE", "default_rows", "describe_choice"]

#: Sections solved when none are chosen: as in the paper (y = 0, 0.2, 0.4, 0.6, 0.8 mm of
#: its 0.8 mm maps), five rows evenly spaced from the first to the last.
DEFAULT_SECTIONS = 5
DEFAULT_SECTIONS_RULE = ("5 evenly spaced rows (default: y = 0, 1/4, 1/2, 3/4 and 1 x the "
                         "map's y extent; --all-sections for every row)")


@dataclass(frozen=True)
class SectionChoice:
    """Which sections to solve: exactly one of ``positions`` [mm], ``every``, ``all``."""

    positions: tuple[float, ...] | None = None
    every: int | None = None
    all: bool = False
    # how a refusal names the positions and the stride: the flags, or the config's keys
    # when the config file chose them (:meth:`from_config`)
    said: tuple[str, str] = field(default=("--sections", "--every"), compare=False)

    @classmethod
    def from_config(cls, cfg) -> SectionChoice:
        """The choice of a run description (``cfg.sections``), named as the user gave it."""
        sources = getattr(cfg, "sources", {}) or {}
        said = tuple(key if sources.get(key) == "config" else flag
                     for key, flag in (("sections.positions", "--sections"),
                                       ("sections.every", "--every")))
        return cls(positions=cfg.sections.positions, every=cfg.sections.every,
                   all=bool(cfg.sections.all), said=said)


def parse_positions(text: str) -> tuple[float, ...]:
    """'0,0.2,0.4' -> (0.0, 0.2, 0.4) [mm]."""
    values = []
    parts = [part.strip() for part in str(text).split(",")]
    while parts and not parts[-1]:
        parts.pop()  # a trailing comma ('0,0.2,') is harmless
    for part in parts:
        if not part:
            raise SectionError(f"--sections {text!r}: an empty position between commas (a "
                               f"value left out?); give positions in mm, e.g. 0,0.2,0.4")
        try:
            value = float(part)
        except ValueError:
            raise SectionError(
                f"--sections {text!r}: {part!r} is not a number; give positions in mm, e.g. 0,0.2,0.4"
            ) from None
        if not math.isfinite(value):
            raise SectionError(f"--sections {text!r}: {part!r} is not a finite position")
        values.append(value)
    if not values:
        raise SectionError(f"--sections {text!r} names no position; give e.g. 0,0.2,0.4")
    return tuple(values)


def default_rows(ny: int) -> np.ndarray:
    """The rows solved when no section is chosen: k_j = floor(j (ny - 1) / 4 + 1/2) for
    j = 0..4 (every row of a map with at most 5 rows)."""
    if ny <= DEFAULT_SECTIONS:
        return np.arange(ny)
    j = np.arange(DEFAULT_SECTIONS)
    return np.floor(j * (ny - 1) / (DEFAULT_SECTIONS - 1) + 0.5).astype(int)


def describe_choice(choice: SectionChoice, ny: int | None = None) -> str:
    """How the sections were chosen, in words (for the table title and the file).

    ``ny``: the map's rows, where known: a single profile has its one section whatever
    the choice, and a map of at most :data:`DEFAULT_SECTIONS` rows has every row solved
    by default (:func:`default_rows`); the words say so instead of "5 evenly spaced".
    """
    if ny == 1:
        return "the single profile (a 1-D input: one section, y = 0)"
    if choice.all:
        return "every row (--all-sections)"
    if choice.every is not None:
        return f"every {choice.every}-th row (--every {choice.every})"
    if choice.positions is not None:
        return "y = " + ", ".join(f"{p:g}" for p in choice.positions) + " mm"
    if ny is not None and ny <= DEFAULT_SECTIONS:
        return (f"every row (the map has {ny} rows, at most the {DEFAULT_SECTIONS} solved by "
                f"default)")
    return DEFAULT_SECTIONS_RULE


def choose_rows(choice: SectionChoice, ny: int, dy: float) -> np.ndarray:
    """Row indices to solve, in the order requested (positions) or ascending."""
    modes = sum([choice.positions is not None, choice.every is not None, bool(choice.all)])
    if modes > 1:
        raise SectionError("give only one of --sections, --every and --all-sections")
    if ny == 1:
        if choice.positions is not None and any(abs(p) > 0 for p in choice.positions):
            raise SectionError(
                f"the input is a single profile: its only section is y = 0, got "
                f"{choice.said[0]} {','.join(f'{p:g}' for p in choice.positions)}"
            )
        return np.array([0])
    if modes == 0:
        return default_rows(ny)
    if choice.all:
        return np.arange(ny)
    if choice.every is not None:
        if choice.every < 1:
            raise SectionError(f"{choice.said[1]} must be a positive number of rows, got "
                               f"{choice.every}")
        return np.arange(0, ny, choice.every)
    y_max = (ny - 1) * dy
    rows = []
    for y in choice.positions:
        if y < -dy / 2 or y > y_max + dy / 2:
            raise SectionError(
                f"{choice.said[0]}: section y = {y:g} mm is outside the map: valid positions are "
                f"0 to {y_max:.6g} mm"
            )
        k = min(max(int(math.floor(y / dy + 0.5)), 0), ny - 1)
        rows.append(k)
    if len(set(rows)) != len(rows):
        seen, dup = set(), []
        for y, k in zip(choice.positions, rows):
            if k in seen:
                dup.append(f"{y:g}")
            seen.add(k)
        shown = ", ".join(dup[:10]) + (f" and {len(dup) - 10} more" if len(dup) > 10 else "")
        raise SectionError(
            f"{choice.said[0]} has duplicates: {shown} mm fall on a row already chosen; "
            f"remove them"
        )
    return np.asarray(rows, dtype=int)
