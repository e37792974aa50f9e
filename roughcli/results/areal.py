"""Areal (whole-map) results and their NetCDF layout, and their summaries as plain data.

:data:`AREAL_VARIABLE_ATTRS` is the single source of every areal variable's ``units``
and ``long_name`` (CF; "1" for dimensionless). The layout:

- on ``(y, x)``: ``pressure`` [MPa], ``gap`` (final, e = u + g) [mm], ``displacement``
  [mm], ``contact`` (1 where p > 0);
- scalars: ``force`` [N], ``mean_pressure`` [MPa] (force / map area), ``max_pressure``,
  ``contact_fraction``, ``mean_gap``, ``g0``, ``max_penetration``, ``max_contact_gap``,
  ``max_complementarity``, ``status``, ``status_message``, ``iterations``, ``solve_time``,
  ``edge_load_share`` (outer 10 % frame of the map);
- on ``y``: ``row_line_load`` [N/mm] = dx sum_x p, what a section of that row claims to
  carry (SPEC Sec. 9), so ``row_line_load.sum() * dy == force``;
- with compared sections, on ``section`` (coordinates ``section_y``, ``section_row``):
  ``section_force`` [N/mm], ``section_max_pressure``, ``section_contact_fraction``,
  ``section_status``, the areal row's ``section_row_line_load`` [N/mm] and
  ``section_force_ratio`` = section_force / section_row_line_load.

A file is an areal result when its global attribute ``mode`` is ``"areal"`` or its
``pressure`` lies on ``(y, x)`` (:func:`is_areal`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from roughcli.contact.areal import edge_load_share_areal, row_line_load
from roughcli.results.report import plain_value
from roughcli.solvers import STATUS_MESSAGES, SUCCESS_STATUSES, ContactSolution

__all__ = ["AREAL_VARIABLE_ATTRS", "AREAL_SCALARS", "SECTION_VARIABLES", "SUMMARY_UNITS",
           "SectionComparison", "ArealResult", "areal_result", "is_areal",
           "areal_summary_row", "comparison_rows"]

AREAL_VARIABLE_ATTRS = {
    "x": ("mm", "x position from the map mid-point"),
    "y": ("mm", "y position of the row (from the first row)"),
    "pressure": ("MPa", "contact pressure"),
    "gap": ("mm", "gap after deformation e = u + g (final gap)"),
    "displacement": ("mm", "elastic normal displacement u = K p"),
    "contact": ("1", "contact mask: 1 where p > 0"),
    "force": ("N", "total normal force"),
    "mean_pressure": ("MPa", "nominal mean pressure: force over the map area"),
    "max_pressure": ("MPa", "maximum contact pressure"),
    "contact_fraction": ("1", "fraction of the map's nodes in contact"),
    "mean_gap": ("mm", "mean final gap over the map"),
    "g0": ("mm", "rigid approach: initial gap at the map centre"),
    "max_penetration": ("mm", "largest penetration max(-e, 0)"),
    "max_contact_gap": ("mm", "largest |gap| on contact nodes"),
    "max_complementarity": ("N/mm", "largest |p_i e_i| (MPa mm)"),
    "status": ("1", "solver status code"),
    "status_message": ("", "solver status message"),  # text: no units attribute
    "iterations": ("1", "iterations of the whole map solve: Polonsky-Keer steps plus the "
                        "polish's set updates and conjugate-gradient steps (what --max-iter "
                        "bounds)"),
    "solve_time": ("s", "wall-clock time of the areal solve"),
    "edge_load_share": ("1", "share of the normal force on the outer 10 % frame of the map"),
    "plastic": ("1", "node at the hardness, p = H (1) or not (0)"),
    "plastic_fraction": ("1", "fraction of the map's nodes at the hardness (p = H)"),
    "max_plastic_interference": ("mm", "largest plastic interference -e on nodes at the hardness"),
    "row_line_load": ("N/mm", "line load of the row, dx sum_x p (what a section claims)"),
    "section_y": ("mm", "y position of the compared section (from the first row)"),
    "section_row": ("1", "row index of the compared section"),
    "section_force": ("N/mm", "normal force per unit length of the plane-strain section"),
    "section_max_pressure": ("MPa", "maximum contact pressure of the plane-strain section"),
    "section_contact_fraction": ("1", "fraction of the section's nodes in contact"),
    "section_status": ("1", "solver status code of the section"),
    "section_row_line_load": ("N/mm", "line load of the same row in the areal solution"),
    "section_force_ratio": ("1", "section force over the areal row line load"),
}

AREAL_SCALARS = ("force", "mean_pressure", "max_pressure", "contact_fraction", "mean_gap",
                 "g0", "max_penetration", "max_contact_gap", "max_complementarity", "status",
                 "status_message", "iterations", "solve_time", "edge_load_share",
                 "plastic_fraction", "max_plastic_interference")
SECTION_VARIABLES = ("section_force", "section_max_pressure", "section_contact_fraction",
                     "section_status", "section_row_line_load", "section_force_ratio")
#: Units of the summary columns (tables, CSV header notes, JSON).
SUMMARY_UNITS = {name: AREAL_VARIABLE_ATTRS[name][0] for name in AREAL_SCALARS} | {
    "y": "mm", "row": "1", "section_force": "N/mm", "areal_row_line_load": "N/mm",
    "ratio": "1", "section_max_pressure": "MPa", "section_contact_fraction": "1",
    "section_status": "1"}


def _attrs(name):
    units, long_name = AREAL_VARIABLE_ATTRS[name]
    return ({"units": units} if units else {}) | {"long_name": long_name}  # text: no units


@dataclass(frozen=True)
class SectionComparison:
    """The compared rows solved as plane-strain sections (NaN where a section failed)."""

    y: np.ndarray               # (k,) [mm] from the first row
    row: np.ndarray             # (k,)
    force: np.ndarray           # (k,) [N/mm]
    max_pressure: np.ndarray    # (k,) [MPa]
    contact_fraction: np.ndarray  # (k,) [1]
    status: np.ndarray          # (k,) int

    @classmethod
    def from_sections(cls, sections) -> SectionComparison:
        """From :class:`~roughcli.results.sections.SectionResult` objects."""
        return cls(np.array([s.y for s in sections], dtype=float),
                   np.array([s.row for s in sections], dtype=np.int64),
                   np.array([s.force for s in sections], dtype=float),
                   np.array([s.max_pressure for s in sections], dtype=float),
                   np.array([s.contact_fraction for s in sections], dtype=float),
                   np.array([s.status for s in sections], dtype=np.int32))


@dataclass(frozen=True)
class ArealResult:
    """Everything reported for one areal solve (NaN fields where the solve failed)."""

    x: np.ndarray               # (nx,) [mm] from the map mid-point
    y: np.ndarray               # (ny,) [mm] from the first row
    pressure: np.ndarray        # (ny, nx) [MPa]
    gap: np.ndarray             # (ny, nx) [mm] final
    displacement: np.ndarray    # (ny, nx) [mm]
    contact: np.ndarray         # (ny, nx) bool
    plastic: np.ndarray         # (ny, nx) bool, p == H (all False when elastic)
    row_line_load: np.ndarray   # (ny,) [N/mm]
    scalars: dict               # AREAL_SCALARS -> value
    sections: SectionComparison | None
    attrs: dict
    #: further scalar variables: name -> (value, {"units", "long_name", ...}) (e.g. the
    #: conductance of roughcli.runs.lubrication)
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return int(self.scalars["status"]) in SUCCESS_STATUSES

    def to_dataset(self):
        """The xarray.Dataset written by ``solve --areal`` (layout in the module doc)."""
        import xarray as xr

        data_vars = {
            "pressure": (("y", "x"), self.pressure, _attrs("pressure")),
            "gap": (("y", "x"), self.gap, _attrs("gap")),
            "displacement": (("y", "x"), self.displacement, _attrs("displacement")),
            "contact": (("y", "x"), self.contact.astype(np.int8), _attrs("contact")
                        | {"flag_values": np.array([0, 1], dtype=np.int8),
                           "flag_meanings": "no_contact contact"}),
            "plastic": (("y", "x"), self.plastic.astype(np.int8), _attrs("plastic")),
            "row_line_load": ("y", self.row_line_load, _attrs("row_line_load")),
        }
        for name in AREAL_SCALARS:
            value = self.scalars[name]
            if name == "status":
                codes = sorted(STATUS_MESSAGES)
                attrs = _attrs(name) | {
                    "flag_values": np.array(codes, dtype=np.int32),
                    "flag_meanings": " ".join(
                        STATUS_MESSAGES[c].split(":")[0].replace("section", "map")
                        .replace(" ", "_") for c in codes)}
                data_vars[name] = ((), np.int32(value), attrs)
            elif name == "iterations":
                data_vars[name] = ((), np.int64(value), _attrs(name))
            elif name == "status_message":
                data_vars[name] = ((), str(value), _attrs(name))
            else:
                data_vars[name] = ((), float(value), _attrs(name))
        for name, (value, attrs) in self.extra.items():
            data_vars[name] = ((), float(value), dict(attrs))
        coords = {"x": ("x", self.x, _attrs("x")), "y": ("y", self.y, _attrs("y"))}
        if self.sections is not None:
            s = self.sections
            line = self.row_line_load[s.row]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(line > 0, s.force / np.where(line > 0, line, 1.0), np.nan)
            coords["section_y"] = ("section", s.y, _attrs("section_y"))
            coords["section_row"] = ("section", s.row, _attrs("section_row"))
            for name, values in (("section_force", s.force),
                                 ("section_max_pressure", s.max_pressure),
                                 ("section_contact_fraction", s.contact_fraction),
                                 ("section_status", s.status),
                                 ("section_row_line_load", line),
                                 ("section_force_ratio", ratio)):
                data_vars[name] = ("section", values, _attrs(name))
        from roughcli.results.lazy_dask import no_dask_import

        with no_dask_import():  # numpy arrays only: no dask.array import for the check
            return xr.Dataset(data_vars=data_vars, coords=coords, attrs=dict(self.attrs))


def areal_result(solution: ContactSolution, x, y, dx: float, dy: float,
                 sections: SectionComparison | None, attrs: dict) -> ArealResult:
    """Build the reported numbers of an areal solve.

    Parameters
    ----------
    solution : ContactSolution
        From :func:`roughcli.solvers.areal.solve_areal`, arrays of shape (ny, nx).
    x, y : ndarray [mm]
        Node coordinates (x from the map mid-point, y from the first row).
    dx, dy : float [mm]
    sections : SectionComparison or None
    attrs : dict
        Global attributes (how the result was made).
    """
    ok = solution.success
    p = solution.pressure
    shape = p.shape
    nan = math.nan
    if ok:
        pressure, gap, disp = p, solution.final_gap, solution.displacement
        contact = solution.contact
        area = shape[0] * shape[1] * dx * dy
        line = row_line_load(p, dx)
        scalars = {
            "force": float(solution.force), "mean_pressure": float(solution.force) / area,
            "max_pressure": float(p.max()), "contact_fraction": float(contact.mean()),
            "mean_gap": float(np.mean(gap)), "g0": float(solution.g0),
            "max_penetration": solution.max_penetration,
            "max_contact_gap": solution.max_contact_gap,
            "max_complementarity": solution.max_complementarity,
            "edge_load_share": edge_load_share_areal(p),
            "plastic_fraction": float(solution.plastic.mean()),
            "max_plastic_interference": solution.max_plastic_interference,
        }
        plastic = solution.plastic
    else:
        pressure = gap = disp = np.full(shape, nan)
        contact = plastic = np.zeros(shape, dtype=bool)
        line = np.full(shape[0], nan)
        scalars = dict.fromkeys(("force", "mean_pressure", "max_pressure", "contact_fraction",
                                 "mean_gap", "g0", "max_penetration", "max_contact_gap",
                                 "max_complementarity", "edge_load_share",
                                 "plastic_fraction", "max_plastic_interference"), nan)
    scalars.update(status=int(solution.status), status_message=solution.message,
                   iterations=int(solution.iterations), solve_time=float(solution.solve_time))
    return ArealResult(np.asarray(x, float), np.asarray(y, float), pressure, gap, disp,
                       contact, plastic, line, scalars, sections, attrs)


# --- summaries of a result dataset -------------------------------------------------------

def is_areal(ds) -> bool:
    """True for a file written by ``solve --areal`` (or a batch of them)."""
    if str(ds.attrs.get("mode", "")) == "areal":
        return True
    return "pressure" in ds.variables and tuple(ds["pressure"].dims[-2:]) == ("y", "x")


def areal_summary_row(ds, index: dict | None = None) -> dict:
    """The areal scalars of ``ds`` as a plain dict (``index`` selects a batch file)."""
    row = {}
    for name in AREAL_SCALARS:
        if name in ds.variables:
            v = ds[name]
            row[name] = plain_value((v.isel(index) if index else v).values)
    return row


def comparison_rows(ds) -> list[dict]:
    """One dict per compared section: y, row, section force, the areal row's line load,
    their ratio, the section's peak pressure and contact fraction ([] without sections)."""
    if "section_force" not in ds.variables:
        return []
    out = []
    for i in range(ds.sizes["section"]):
        out.append({
            "y": plain_value(ds["section_y"].values[i]),
            "row": plain_value(ds["section_row"].values[i]),
            "section_force": plain_value(ds["section_force"].values[i]),
            "areal_row_line_load": plain_value(ds["section_row_line_load"].values[i]),
            "ratio": plain_value(ds["section_force_ratio"].values[i]),
            "section_max_pressure": plain_value(ds["section_max_pressure"].values[i]),
            "section_contact_fraction": plain_value(ds["section_contact_fraction"].values[i]),
            "section_status": plain_value(ds["section_status"].values[i]),
        })
    return out
