"""Per-section summaries as plain data: rows for tables, CSV and JSON.

Works from a result dataset (what ``solve`` writes), so ``solve --summary`` and
``roughcontact summary RESULT.nc`` print the same thing.
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

__all__ = ["length_unit", "format_length", "format_lengths", "plain_value", "SUMMARY_COLUMNS", "summary_rows", "rows_to_csv", "rows_to_json", "run_parameters"]

# column -> (dataset variable, unit)
SUMMARY_COLUMNS = {
    "y": ("y", "mm"),
    "row": ("row", "1"),
    "force": ("force", "N/mm"),
    "max_pressure": ("max_pressure", "MPa"),
    "highest_asperity": ("highest_asperity", "mm"),
    "contact_length": ("contact_length", "mm"),
    "contact_fraction": ("contact_fraction", "1"),
    "contact_half_width": ("contact_half_width", "mm"),
    "g0": ("g0", "mm"),
    "max_penetration": ("max_penetration", "mm"),
    "max_complementarity": ("max_complementarity", "N/mm"),
    "iterations": ("iterations", "1"),
    "solve_time": ("solve_time", "s"),
    "status": ("status", "1"),
    "status_message": ("status_message", ""),  # text: no unit
    "max_contact_gap": ("max_contact_gap", "mm"),
    "filled_points": ("filled_points", "1"),
    "edge_load_share": ("edge_load_share", "1"),
    "plastic_length": ("plastic_length", "mm"),
    "max_plastic_interference": ("max_plastic_interference", "mm"),
    "despiked_points": ("despiked_points", "1"),
    # with solve --stress
    "max_von_mises": ("max_von_mises", "MPa"),
    "max_von_mises_depth": ("max_von_mises_depth", "mm"),
    "max_von_mises_x": ("max_von_mises_x", "mm"),
    "max_shear": ("max_shear", "MPa"),
    "max_shear_depth": ("max_shear_depth", "mm"),
}


#: Display units of lengths given in mm (files keep mm): (name, size in mm), largest first.
LENGTH_UNITS = (("mm", 1.0), ("um", 1e-3), ("nm", 1e-6))


def length_unit(values_mm) -> tuple[str, float]:
    """The display unit of lengths in mm, chosen by the largest finite ``|value|``: mm from
    1 mm up, um from 1 um up, nm below; ``("mm", 1.0)`` when no value is finite or all
    are 0. Returns (name, size of the unit in mm): a value shows as ``value / size``."""
    a = np.abs(np.asarray(values_mm, dtype=float).ravel())
    a = a[np.isfinite(a)]
    top = float(a.max()) if a.size else 0.0
    if top == 0.0:
        return LENGTH_UNITS[0]
    for name, size in LENGTH_UNITS:
        if top >= size:
            return name, size
    return LENGTH_UNITS[-1]


def format_length(value_mm, digits: int = 4) -> str:
    """A length in mm for people: ``1.8282e-05`` -> ``"18.28 nm"``, ``0.018`` ->
    ``"18 um"``, ``2.5`` -> ``"2.5 mm"`` (``digits`` significant digits)."""
    if value_mm is None or not math.isfinite(float(value_mm)):
        return "nan"
    name, size = length_unit([value_mm])
    return f"{float(value_mm) / size:.{digits}g} {name}"


def format_lengths(values_mm, digits: int = 4, shown: int = 5) -> str:
    """Lengths in mm as one list for people, in one display unit (:func:`length_unit` of
    them all): ``[0.375464, 0.392582]`` -> ``"375.5, 392.6 um"``; beyond ``shown``
    values, ``"... and N more"``."""
    values = [float(v) for v in values_mm]
    if not values:
        return "none"
    name, size = length_unit(values)
    text = ", ".join(f"{v / size:.{digits}g}" for v in values[:shown]) + f" {name}"
    return text + (f" and {len(values) - shown} more" if len(values) > shown else "")


def plain_value(value):
    """A NetCDF value as plain Python for CSV/JSON: ints, floats (NaN as None, +-inf as
    "inf"/"-inf"), str."""
    if isinstance(value, np.ndarray):
        value = value.item()
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        if math.isinf(v):  # a flat body's radius: strict JSON has no Infinity
            return "inf" if v > 0 else "-inf"
        return None if math.isnan(v) else v
    if isinstance(value, bytes):
        return value.decode()
    return value.item() if isinstance(value, np.generic) else value


def summary_rows(ds) -> list[dict]:
    """One dict per section with the columns of :data:`SUMMARY_COLUMNS`.

    A batch result (dimensions file, section) gives one row per solved section of every
    file, with a leading ``file`` column; padding sections (row < 0) are left out.
    """
    rows = []
    present = [(col, var) for col, (var, _) in SUMMARY_COLUMNS.items() if var in ds.variables]
    values = {var: ds[var].values for _, var in present}  # once: ds[var] builds a DataArray
    if "file" in ds.sizes:
        present = [(col, var) for col, var in present if ds[var].dims == ("file", "section")]
        files = [str(v) for v in ds["file"].values]
        row_of = ds["row"].values if "row" in ds.variables else None
        for f in range(ds.sizes["file"]):
            for i in range(ds.sizes["section"]):
                if row_of is not None and int(row_of[f, i]) < 0:
                    continue
                row = {"file": files[f]}
                for col, var in present:
                    row[col] = plain_value(values[var][f, i])
                rows.append(row)
        return rows
    for i in range(ds.sizes["section"]):
        rows.append({col: plain_value(values[var][i]) for col, var in present})
    return rows


def run_parameters(ds) -> dict:
    """The run's global attributes as plain values."""
    return {k: plain_value(v) for k, v in ds.attrs.items()}


def rows_to_csv(rows: list[dict]) -> str:
    out = io.StringIO()
    if not rows:
        return ""
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("nan" if v is None else v) for k, v in r.items()})
    return out.getvalue()


def rows_to_json(rows: list[dict], parameters: dict | None = None) -> str:
    present = {col for r in rows for col in r}
    units = {col: unit for col, (_, unit) in SUMMARY_COLUMNS.items()
             if col in present and unit}  # the columns of these rows, text ones without
    payload = {"units": units, "sections": rows}
    if parameters is not None:
        payload["parameters"] = parameters
    return json.dumps(payload, indent=2, default=str)
