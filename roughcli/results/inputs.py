"""The input a result was made from, read back for the figures that show it.

Plots read results only; the CLI (``roughcontact plot``) calls :func:`result_heightmap`
and passes the map to :func:`roughcli.plots.overview_figure`.
"""

from __future__ import annotations

import math
from pathlib import Path

from roughcli.errors import RoughContactError
from roughcli.io import ReadOptions, read_heightmap
from roughcli.io.hashing import file_sha256
from roughcli.surface.heightmap import HeightMap

__all__ = ["result_heightmap"]


def attr_float(ds, key, default=math.nan) -> float:
    """Global attribute ``key`` of ``ds`` as a float; ``default`` when absent or not a number."""
    try:
        return float(ds.attrs.get(key, default))
    except (TypeError, ValueError):
        return default


def result_heightmap(ds) -> tuple[HeightMap | None, str]:
    """The input height map a result was made from, for a figure that shows it.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of ``solve`` (its ``input_file``, ``input_sha256``, pixel size, height
        unit and dataset attrs say what to read and how; a relative ``input_file`` is
        also looked for next to the result, ``ds.encoding["source"]``).

    Returns
    -------
    (HeightMap or None, str)
        The map, or None and the reason it is not shown (no input named, not found,
        changed since the solve: SHA-256 differs, or unreadable).
    """

    name = ds.attrs.get("input_file")
    if not name:
        return None, "height map not shown: the result names no input file"
    path = Path(str(name))
    candidates = [path]
    src = ds.encoding.get("source")
    if not path.is_absolute() and src:
        candidates.append(Path(src).parent / path)
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        return None, f"height map not shown:\ninput file {str(path)!r} not found"
    expected = ds.attrs.get("input_sha256")
    if expected:
        if file_sha256(found) != str(expected):
            return None, (f"height map not shown:\n{found.name!r} has changed since the "
                          f"solve (SHA-256 differs)")
    dx = attr_float(ds, "pixel_size_x_mm")
    unit = ds.attrs.get("input_height_unit") or None
    options = ReadOptions(pixel_size=dx if math.isfinite(dx) else None,
                          height_unit=str(unit) if unit else None,
                          dataset=ds.attrs.get("input_dataset") or None)
    try:
        return read_heightmap(found, options), ""
    except RoughContactError as exc:
        return None, f"height map not shown:\n{exc}"
