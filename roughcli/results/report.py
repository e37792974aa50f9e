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

__all__ = ["plain_value", "SUMMARY_COLUMNS", "summary_rows", "rows_to_csv", "rows_to_json", "run_parameters"]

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
    "status_message": ("status_message", "1"),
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
    if "file" in ds.sizes:
        for f in range(ds.sizes["file"]):
            for i in range(ds.sizes["section"]):
                if "row" in ds.variables and int(ds["row"].values[f, i]) < 0:
                    continue
                row = {"file": str(ds["file"].values[f])}
                for col, (var, _) in SUMMARY_COLUMNS.items():
                    if var in ds.variables and ds[var].dims == ("file", "section"):
                        row[col] = plain_value(ds[var].values[f, i])
                rows.append(row)
        return rows
    for i in range(ds.sizes["section"]):
        row = {}
        for col, (var, _) in SUMMARY_COLUMNS.items():
            if var in ds.variables:
                row[col] = plain_value(ds[var].values[i])
        rows.append(row)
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
    units = {col: unit for col, (_, unit) in SUMMARY_COLUMNS.items()}
    payload = {"units": units, "sections": rows}
    if parameters is not None:
        payload["parameters"] = parameters
    return json.dumps(payload, indent=2, default=str)
