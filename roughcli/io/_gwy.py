"""Gwyddion's own ``.gwy`` files, read with gwyfile (the ``formats`` extra).

A ``.gwy`` file (magic ``GWYP``) is a container of data fields (``/0/data``,
``/1/data``, ...), each with a title (``/0/data/title``), a grid ``xres`` x ``yres``
(rows = y), the lateral size ``xreal``, ``yreal`` in ``si_unit_xy`` and the values in
``si_unit_z`` (Gwyddion stores SI base units: ``m``). What is taken:

- the channel: ``--channel NAME|INDEX`` (the data fields in channel order, as ``info``
  lists them), else the first field whose value unit is a length (a height); a file
  whose fields are all something else (phase in deg, current in A) is refused in one
  line listing them; a field without a value unit needs ``--height-unit``, one without a
  lateral unit ``--length-unit`` (both named in one message when both are missing);
- spacing ``xreal / xres`` and ``yreal / yres``, converted to mm;
- NaN values are invalid points. Gwyddion's masks (``/0/mask``) are the user's marks
  (grains, selections), not invalid data: they are not applied.

SurfaceTopography's GWY adapter raised an ``IndexError`` from its default channel on a
file without a height field; this reader gives the one-line answer instead.

References
----------
Gwyddion file format, http://gwyddion.net/documentation/user-guide-en/gwyfile-format.html;
gwyfile, https://github.com/tuxu/gwyfile
"""

from __future__ import annotations

import re

import numpy as np

from roughcli.errors import InputFormatError, MetadataError, MissingDependencyError
from roughcli.io.base import Reader
from roughcli.io.metadata import (
    MissingMetadataError,
    resolve_spacing,
    resolve_together,
)
from roughcli.surface.heightmap import HeightMap, parse_unit, unit_to_mm

__all__ = ["read", "channel_list", "GwyReader", "GWY_MAGIC"]

GWY_MAGIC = b"GWYP"
_DATA_KEY = re.compile(r"^/(\d+)/data$")
INSTALL_HINT = "pip install 'roughcli[formats]'"


def _load(path):
    try:
        import gwyfile
    except ImportError:
        raise MissingDependencyError(
            f"reading .gwy files needs gwyfile, which is not installed: run {INSTALL_HINT}"
        ) from None
    try:
        container = gwyfile.load(str(path))
    # gwyfile raises ValueError, struct.error, KeyError, ... on a damaged file: every one
    # is "cannot read", one line (--debug shows the chained traceback)
    except Exception as exc:  # noqa: BLE001
        raise InputFormatError(f"gwyfile cannot read {path.name!r}: {exc}") from exc
    if type(container).__name__ != "GwyContainer":
        raise InputFormatError(f"{path.name!r} is not a Gwyddion data file (its top object is "
                               f"{container.name!r}, not GwyContainer)")
    # (channel number, data field) in channel order; a field without a title is named
    # by its number (gwyfile.util.find_datafields would skip it)
    numbers = sorted(int(m.group(1)) for k in container.keys()
                     if (m := _DATA_KEY.match(k)) and hasattr(container[k], "data"))
    return [(str(container.get(f"/{n}/data/title", f"channel {n}")), container[f"/{n}/data"])
            for n in numbers]


def _unit(field, key):
    unit = field.get(key)
    text = None if unit is None else unit.get("unitstr")
    return text.strip() if isinstance(text, str) and text.strip() else None


def _is_length(text):
    try:
        parse_unit(text, "unit")
    except MetadataError:
        return False
    return True


def channel_list(path) -> list[str]:
    """Titles of the data fields, in channel order."""
    return [title for title, _ in _load(path)]


def _choose(fields, wanted, name):
    """(index, title, field): ``--channel`` by name or index, else the first height."""
    listed = ", ".join(f"{i}: {t} [{_unit(f, 'si_unit_z') or 'no unit'}]"
                       for i, (t, f) in enumerate(fields))
    if not fields:
        raise InputFormatError(f"{name!r} holds no data field: it is not a height map")
    if wanted is not None:
        text = str(wanted).strip()
        for i, (title, field) in enumerate(fields):
            if title == text:
                return i, title, field
        if text.isdigit() and int(text) < len(fields):
            return int(text), *fields[int(text)]
        raise InputFormatError(f"{name!r} has no channel {text!r}; it has {listed}: give "
                               f"--channel NAME or INDEX")
    for i, (title, field) in enumerate(fields):
        if _is_length(_unit(field, "si_unit_z")):
            return i, title, field
    for i, (title, field) in enumerate(fields):
        if _unit(field, "si_unit_z") is None:  # a height that lost its unit?
            return i, title, field
    raise InputFormatError(f"{name!r} has no height channel (values in a length unit): it "
                           f"has {listed}: give --channel NAME or INDEX of the heights")


def read(path, options, rows=None) -> HeightMap:
    name = path.name
    fields = _load(path)
    index, title, field = _choose(fields, options.channel, name)
    z_text, xy_text = _unit(field, "si_unit_z"), _unit(field, "si_unit_xy")
    if z_text is not None and not _is_length(z_text):
        raise InputFormatError(f"channel {title!r} of {name!r} holds values in {z_text!r}, "
                               f"not heights: give --channel of a height channel")

    def unit(text, given, flag, what):
        """The file's unit (checked against the flag), else the flag's; else missing."""
        def resolve():
            if text is not None:
                return _check_flag(text, given, flag, name)
            if given is None:
                raise MissingMetadataError(what, flag, "m, mm, um, nm", name)
            return parse_unit(given, flag)
        return resolve

    zunit, lunit = resolve_together(
        unit(z_text, options.height_unit, "--height-unit", "height unit"),
        unit(xy_text, options.length_unit, "--length-unit", "lateral unit"))
    z = np.asarray(field.data, dtype=float) * unit_to_mm(zunit)  # (yres, xres): rows = y
    ny, nx = z.shape
    lf = unit_to_mm(lunit)
    dx, dy = resolve_spacing(float(field["xreal"]) / nx * lf, float(field["yreal"]) / ny * lf,
                             options, name, ny == 1)
    valid = np.isfinite(z)
    meta = {"format": "gwy", "height_unit": zunit, "length_unit": lunit, "channel": title,
            "channels": [t for t, _ in fields], "n_invalid": int((~valid).sum()),
            "provenance": {
                "grid": f"channel {index} ({title!r}) xres x yres {nx} x {ny}",
                "pixel_size": f"channel {index} xreal / xres" + (
                    f" [{xy_text}]" if xy_text else " (--length-unit)"),
                "height_unit": f"channel {index} si_unit_z {z_text!r}" if z_text
                else "--height-unit"}}
    return HeightMap(z, dx=dx, dy=dy, valid=None if valid.all() else valid, metadata=meta,
                     source=path)


def _check_flag(file_text, flag_text, flag, name):
    unit = parse_unit(file_text, f"unit in {name!r}")
    if flag_text is not None and parse_unit(flag_text, flag) != unit:
        raise MetadataError(f"{flag} {flag_text} conflicts with the file's unit {file_text}: "
                            f"drop {flag}")
    return unit


class GwyReader(Reader):
    """Gwyddion ``.gwy`` (native container format), read with gwyfile."""

    name = "gwy"
    description = "Gwyddion .gwy (gwyfile, pip install 'roughcli[formats]')"
    extensions = (".gwy",)
    magic = (GWY_MAGIC,)
    install_hint = INSTALL_HINT

    read = staticmethod(read)  # the module's function: (path, options, rows=None)

    def channels(self, path) -> list[str]:
        return channel_list(path)

    def refuse(self, name: str) -> str:
        return f"{name!r} has the extension .gwy but is not a Gwyddion file (no GWYP magic)"
