"""What the user says about a file, and the rule that merges it with the file's own metadata.

Readers take pixel size and units from the file; :class:`ReadOptions` fills only what the
file does not say, and a conflict between the two is an error (never a silent choice).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from roughcli.errors import MetadataError
from roughcli.surface.heightmap import parse_unit, unit_to_mm

__all__ = ["ReadOptions", "resolve_spacing", "resolve_height_unit", "resolve_length_unit",
           "ImplausibleMetadataWarning", "check_plausible", "implausible_findings",
           "MissingMetadataError", "resolve_together", "PLAUSIBLE_PIXEL_MM",
           "PLAUSIBLE_HEIGHT_RANGE_MM", "PLAUSIBLE_MIN_HEIGHT_RANGE_MM",
           "PLAUSIBLE_RMS_SLOPE"]

#: Pixel sizes a profilometer, interferometer or AFM produces [mm]: 1 nm to 1 mm.
PLAUSIBLE_PIXEL_MM = (1e-6, 1.0)
#: Largest height range (max - min) a roughness measurement spans [mm].
PLAUSIBLE_HEIGHT_RANGE_MM = 10.0
#: Smallest non-zero height range [mm]: 10 pm, below the vertical resolution of every
#: profilometer and interferometer (a super-polished mirror spans ~1 nm; an AFM map of one
#: spans 40 pm); heights in m read as nm land far below it, heights in m read as um only
#: where the real range is under 10 um. An exactly flat map (range 0) is not refused.
PLAUSIBLE_MIN_HEIGHT_RANGE_MM = 1e-8
#: Largest RMS slope along x [1]: 10 is 84 degrees. Engineering surfaces lie below ~0.5
#: (the liner sample: 0.15), so heights in um read as mm (x 1000) or a pixel size 1000 x
#: too small land far above it; real steep maps stay below it (the second reviewer: an AFM
#: grating with 100 nm steps at 10 nm pixels 3.1, an optical map with 1 % spikes of 20 um
#: 5.4, both refused at the first bound of 3).
PLAUSIBLE_RMS_SLOPE = 10.0
_SLOPE_ROWS = 64  # rows sampled for the RMS slope (a plausibility check, not a result)
_SLOPE_COLUMNS = 16384  # ... and the first this many points of each: at most 8 MiB (a
#                         512 x 2^19 map's 64 whole rows took 0.5 GB: tests/test_hostile.py)


class ImplausibleMetadataWarning(UserWarning):
    """The pixel size or the height range read from a file is implausible for a
    profilometer: most likely a unit was misread or misstated."""


@dataclass(frozen=True)
class ReadOptions:
    """What the user says about a file; None means "take it from the file".

    pixel_size : float [mm] or None      dx (and dy, if the file gives neither)
    height_unit : str or None            m, mm, um (µm), nm
    dataset : str or None                HDF5/NetCDF variable name
    length_unit : str or None            unit of x coordinates in a line scan (and of x, y
                                         in a point list)
    channel : str or None                channel of a multi-channel file: its name or
                                         its index (0, 1, ...)
    resample : bool                      resample a non-uniform line scan onto a uniform
                                         grid (linear); otherwise non-uniform x is an error
    decimal : "." or "," or None         decimal mark of a text matrix; None: detected
                                         (an ambiguous file is refused)
    """

    pixel_size: float | None = None
    height_unit: str | None = None
    dataset: str | None = None
    length_unit: str | None = None
    resample: bool = False
    channel: str | None = None
    decimal: str | None = None


def implausible_findings(hm, path, options: ReadOptions | None = None) -> list[tuple[str, bool]]:
    """What is implausible in ``hm``'s metadata: [(message, confirmed by a flag)].

    Pixel size: outside ``PLAUSIBLE_PIXEL_MM`` (1 nm to 1 mm); height range (max - min of
    the valid heights) above ``PLAUSIBLE_HEIGHT_RANGE_MM`` (10 mm) or, not zero, below
    ``PLAUSIBLE_MIN_HEIGHT_RANGE_MM`` (10 pm); RMS slope along x (forward differences on
    up to 64 evenly spaced rows, their first 16384 points) above ``PLAUSIBLE_RMS_SLOPE``
    (10). Each message names the
    value, where it came from (the file's metadata, or the flag that gave or confirmed
    it) and the flag that confirms or replaces it. A value given by the user's own flag
    (``--pixel-size``, ``--height-unit``) is "confirmed": it warns, never refuses.
    """
    options = options or ReadOptions()
    meta = hm.metadata
    prov = meta.get("provenance") or {}
    fmt = meta.get("format", "?")
    name = getattr(path, "name", str(path))
    found: list[tuple[str, bool]] = []
    lo, hi = PLAUSIBLE_PIXEL_MM
    for label, value in (("dx", hm.dx), ("dy", hm.dy)):
        if math.isfinite(value) and not (lo <= value <= hi):
            flagged = options.pixel_size is not None and math.isclose(
                value, options.pixel_size, rel_tol=1e-6)
            if flagged:
                where = "--pixel-size"
                advice = "check the value you gave"
            else:
                where = prov.get("pixel_size_y" if label == "dy" and "pixel_size_y" in prov
                                 else "pixel_size", f"the {fmt} metadata")
                advice = (f"check the file's units, or pass --pixel-size with the right "
                          f"value in mm (--pixel-size {value:.6g} confirms this one)")
            found.append((f"{name!r}: pixel size {label} = {value:.6g} mm (from {where}) is "
                          f"implausible for a profilometer (expected {lo:g} to {hi:g} mm): "
                          f"{advice}", flagged))
            break
    z = np.asarray(hm.heights, dtype=float)
    if z.size and not np.isnan(z).all():
        span = float(np.nanmax(z) - np.nanmin(z))  # reductions: no copy of the map
        bound = (f"over {PLAUSIBLE_HEIGHT_RANGE_MM:g} mm" if span > PLAUSIBLE_HEIGHT_RANGE_MM
                 else f"below {PLAUSIBLE_MIN_HEIGHT_RANGE_MM:g} mm, under any instrument's "
                      f"resolution" if 0 < span < PLAUSIBLE_MIN_HEIGHT_RANGE_MM else None)
        if bound is not None:
            unit = meta.get("height_unit", "?")
            flagged = options.height_unit is not None
            where = "--height-unit" if flagged else prov.get("height_unit", f"the {fmt} metadata")
            advice = ("check the unit you gave" if flagged else
                      f"check the height unit; --height-unit {unit} confirms it")
            found.append((f"{name!r}: height range {span:.6g} mm (unit {unit} from {where}) "
                          f"is implausible for a profilometer ({bound}): {advice}", flagged))
        elif lo <= hm.dx <= hi:  # a slope from an implausible dx says nothing more
            slope = _rms_slope_x(z, hm.dx)
            if slope > PLAUSIBLE_RMS_SLOPE:
                unit = meta.get("height_unit", "?")
                # the height unit is what a slip of 1000 x is usually in: only it confirms
                # (a --pixel-size given for a file without one did not, the reviewer)
                flagged = options.height_unit is not None
                advice = ("check the unit you gave and the pixel size" if flagged else
                          f"check the height unit and the pixel size; for a surface this "
                          f"steep (spikes, a grating) --height-unit {unit} confirms them")
                degrees = math.degrees(math.atan(PLAUSIBLE_RMS_SLOPE))
                found.append((f"{name!r}: RMS slope {slope:.3g} along x (heights in {unit}, "
                              f"dx = {hm.dx:.6g} mm) is implausible for a profilometer (over "
                              f"{PLAUSIBLE_RMS_SLOPE:g}, {degrees:.0f} degrees): {advice}",
                              flagged))
    return found


def _rms_slope_x(z: np.ndarray, dx: float) -> float:
    """RMS of the forward differences along x / dx on up to ``_SLOPE_ROWS`` evenly spaced
    rows, their first ``_SLOPE_COLUMNS`` points (NaN where no two neighbours are valid)."""
    if z.ndim != 2 or z.shape[1] < 2:
        return math.nan
    rows = np.unique(np.linspace(0, z.shape[0] - 1, min(_SLOPE_ROWS, z.shape[0])).astype(int))
    d = np.diff(np.asarray(z[rows, :_SLOPE_COLUMNS], dtype=float), axis=1)
    if np.isnan(d).all():
        return math.nan
    return float(np.sqrt(np.nanmean(d * d))) / dx


def check_plausible(hm, path, options: ReadOptions | None = None, refuse: bool = False) -> None:
    """Warn (:class:`ImplausibleMetadataWarning`) of what :func:`implausible_findings`
    finds; with ``refuse`` (a solve), raise :class:`MetadataError` instead for what no
    flag of the user's confirmed (every such finding in one message)."""
    found = implausible_findings(hm, path, options)
    stop = [m for m, confirmed in found if not confirmed]
    if refuse and stop:
        raise MetadataError("; ".join(stop))
    for message, _ in found:
        warnings.warn(message, ImplausibleMetadataWarning, stacklevel=3)


class MissingMetadataError(MetadataError):
    """One item of metadata (pixel size, a unit) is neither in the file nor given."""

    def __init__(self, what: str, flag: str, choices: str, name: str, hint: str = ""):
        self.what, self.flag, self.choices, self.name, self.hint = what, flag, choices, name, hint
        super().__init__(f"{what} could not be read from {name!r}; you must provide it with "
                         f"{flag} ({choices}){hint}")


def resolve_together(*steps):
    """Run each resolving step (a callable); every missing item named in one error.

    Returns the steps' results in order. A step that raises
    :class:`MissingMetadataError` does not stop the others: after all have run, the
    missing items are raised together (``pixel size and height unit could not be read
    from 'x.csv'; you must provide them with --pixel-size (mm) and --height-unit (m, mm,
    um, nm)``). Any other error stands as raised.
    """
    results, missing = [], []
    for step in steps:
        try:
            results.append(step())
        except MissingMetadataError as exc:
            missing.append(exc)
            results.append(None)
    if len(missing) == 1:
        raise missing[0]
    if missing:
        whats = " and ".join(m.what for m in missing)
        flags = " and ".join(f"{m.flag} ({m.choices})" for m in missing)
        raise MetadataError(f"{whats} could not be read from {missing[0].name!r}; you must "
                            f"provide them with {flags}")
    return results


def resolve_spacing(
    file_dx: float | None, file_dy: float | None, options: ReadOptions, name: str,
    single_profile: bool,
) -> tuple[float, float]:
    """dx, dy [mm] from the file, else from --pixel-size; a conflict is an error.

    Where the file's dx is implausible (outside ``PLAUSIBLE_PIXEL_MM``), --pixel-size
    replaces it (a solve refuses the file's value, naming that flag).
    """
    given = options.pixel_size
    if given is not None and not (math.isfinite(given) and given > 0):
        raise MetadataError(f"--pixel-size must be a positive length in mm, got {given!r}")
    if file_dx is None:
        if given is None:
            raise MissingMetadataError("pixel size", "--pixel-size", "mm", name)
        dx = given
    else:
        dx = file_dx
        lo, hi = PLAUSIBLE_PIXEL_MM
        if given is not None and not lo <= file_dx <= hi:
            dx = given  # the user replaces a value implausible_findings would refuse
            file_dy = file_dy if file_dy is None or lo <= file_dy <= hi else given
        elif given is not None and not math.isclose(given, file_dx, rel_tol=1e-6):
            raise MetadataError(
                f"--pixel-size {given:g} mm conflicts with the file's dx = {file_dx:g} mm: "
                f"drop --pixel-size or fix the file"
            )
    dy = file_dy if file_dy is not None else (math.nan if single_profile else dx)
    for label, value in (("dx", dx), ("dy", dy)):
        if not (single_profile and label == "dy") and not (math.isfinite(value) and value > 0):
            raise MetadataError(f"pixel size {label} = {value!r} mm in {name!r} is not positive")
    return float(dx), float(dy)


def _resolve_unit(file_unit, given_text, flag, what, name, hint=""):
    """(unit, factor to mm): the file's unit, else the flag's; a conflict is an error."""
    given = parse_unit(given_text, flag) if given_text else None
    if file_unit is None:
        if given is None:
            raise MissingMetadataError(what, flag, "m, mm, um, nm", name, hint)
        unit = given
    else:
        unit = parse_unit(file_unit, f"{what} in {name!r}")
        if given is not None and given != unit:
            raise MetadataError(
                f"{flag} {given} conflicts with the file's {what} {unit}: drop {flag} or fix "
                f"the file"
            )
    return unit, unit_to_mm(unit)


def resolve_height_unit(file_unit: str | None, options: ReadOptions, name: str) -> tuple[str, float]:
    """(unit, factor to mm) for heights, from the file, else from --height-unit."""
    return _resolve_unit(file_unit, options.height_unit, "--height-unit", "height unit", name)


def resolve_length_unit(file_unit: str | None, options: ReadOptions, name: str,
                        hint: str = " or a header '# columns = x [mm], z [um]'") -> tuple[str, float]:
    """(unit, factor to mm) for x coordinates, from the file, else from --length-unit."""
    return _resolve_unit(file_unit, options.length_unit, "--length-unit", "unit of x", name,
                         hint)
