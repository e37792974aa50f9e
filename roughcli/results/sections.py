"""Per-section results and their NetCDF layout.

:data:`VARIABLE_ATTRS` is the single source of every variable's ``units`` and
``long_name`` (CF conventions; "1" for dimensionless).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from roughcli.solvers import STATUS_MESSAGES, ContactSolution

__all__ = ["SectionResult", "VARIABLE_ATTRS", "SCALAR_FIELDS", "ARRAY_FIELDS",
           "section_result", "failed_section", "to_dataset", "STRESS_SCALARS",
           "STRESS_FIELDS"]

VARIABLE_ATTRS = {
    "y": ("mm", "y position of the section (from the first row)"),
    "row": ("1", "row index of the section in the height map"),
    "x": ("mm", "x position from the section mid-point"),
    "force": ("N/mm", "normal force per unit length"),
    "max_pressure": ("MPa", "maximum contact pressure"),
    "highest_asperity": ("mm", "highest asperity, max(z - z_ref) on the section"),
    "contact_length": ("mm", "real contact length (nodes in contact times spacing)"),
    "contact_fraction": ("1", "fraction of the section's nodes in contact"),
    "contact_half_width": ("mm", "half-extent of the nodes in contact"),
    "g0": ("mm", "rigid approach: initial gap at the reference point"),
    "max_penetration": ("mm", "largest penetration max(-e, 0)"),
    "max_contact_gap": ("mm", "largest |gap| on contact nodes"),
    "max_complementarity": ("N/mm", "largest |p_i e_i|"),
    "status": ("1", "solver status code"),
    "status_message": ("", "solver status message"),  # text: no units attribute
    "iterations": ("1", "solver iterations"),
    "solve_time": ("s", "wall-clock time of the solve"),
    "filled_points": ("1", "invalid points filled by interpolation"),
    "plastic_length": ("mm", "length of the nodes at the hardness (p = H): flattened plastically"),
    "max_plastic_interference": ("mm", "largest plastic interference -e on nodes at the hardness"),
    "plastic": ("1", "node at the hardness, p = H (1) or not (0)"),
    "edge_load_share": ("1", "share of the normal force on the outer 10 % of the section at each end"),
    "height": ("mm", "levelled height z - z_ref"),
    "initial_gap": ("mm", "initial gap g = g0 + x^2/(2R) - (z - z_ref)"),
    "final_gap": ("mm", "gap after deformation e = u + g"),
    "displacement": ("mm", "elastic normal displacement u = K p"),
    "pressure": ("MPa", "contact pressure"),
    "despiked_points": ("1", "points removed as spikes (--despike), then filled as invalid"),
    # subsurface stress (solve --stress; roughcli.contact.stress, SPEC Sec. 11)
    "depth": ("mm", "depth below the surface"),
    "sigma_x": ("MPa", "normal stress along x (compressive negative)"),
    "sigma_z": ("MPa", "normal stress along the depth z (compressive negative)"),
    "sigma_y": ("MPa", "out-of-plane normal stress, plane strain nu (sigma_x + sigma_z)"),
    "tau_xz": ("MPa", "shear stress in the x-z plane"),
    "von_mises": ("MPa", "von Mises equivalent stress"),
    "max_shear": ("MPa", "largest in-plane principal shear stress sqrt(((sx - sz)/2)^2 + txz^2)"),
    "max_von_mises": ("MPa", "largest von Mises stress under the section"),
    "max_von_mises_depth": ("mm", "depth of the largest von Mises stress"),
    "max_von_mises_x": ("mm", "x of the largest von Mises stress"),
    "max_shear_depth": ("mm", "depth of the largest principal shear stress"),
}
#: Per-section stress scalars and (section, depth, x) fields, written when present.
STRESS_SCALARS = ("max_von_mises", "max_von_mises_depth", "max_von_mises_x", "max_shear",
                  "max_shear_depth")
STRESS_FIELDS = ("von_mises", "sigma_x", "sigma_z", "tau_xz")

SCALAR_FIELDS = ("force", "max_pressure", "highest_asperity", "contact_length",
                 "contact_fraction", "contact_half_width", "g0", "max_penetration",
                 "max_contact_gap", "max_complementarity", "iterations", "solve_time",
                 "filled_points", "edge_load_share", "plastic_length",
                 "max_plastic_interference")
ARRAY_FIELDS = ("height", "initial_gap", "final_gap", "displacement", "pressure", "plastic")


@dataclass(frozen=True)
class SectionResult:
    """Everything reported for one section (NaN where the section failed)."""

    row: int
    y: float
    force: float
    max_pressure: float
    highest_asperity: float
    contact_length: float
    contact_fraction: float
    contact_half_width: float
    g0: float
    max_penetration: float
    max_contact_gap: float
    max_complementarity: float
    status: int
    status_message: str
    iterations: int
    solve_time: float
    filled_points: int = 0
    edge_load_share: float = math.nan
    plastic_length: float = math.nan
    max_plastic_interference: float = math.nan
    arrays: dict = field(default_factory=dict, repr=False)
    despiked_points: int = 0
    # STRESS_SCALARS -> float, STRESS_FIELDS -> (nz, n) arrays, "depth" -> (nz,): --stress
    stress: dict = field(default_factory=dict, repr=False)
    traceback: str = field(default="", repr=False)  # INTERNAL_ERROR only: for --debug

    @property
    def success(self) -> bool:
        from roughcli.solvers import SUCCESS_STATUSES

        return self.status in SUCCESS_STATUSES

    def summary(self) -> dict:
        """Scalar fields as a plain dict (for tables, JSON and CSV)."""
        out = {"row": self.row, "y": self.y}
        for name in SCALAR_FIELDS:
            out[name] = getattr(self, name)
        out["despiked_points"] = self.despiked_points
        out.update({k: self.stress[k] for k in STRESS_SCALARS if k in self.stress})
        out["status"] = self.status
        out["status_message"] = self.status_message
        return out


def section_result(row, y, x, levelled_height, gap_shape, solution: ContactSolution,
                   filled_points: int = 0, keep_arrays: bool = False,
                   boundary: str = "free") -> SectionResult:
    """Build the reported numbers of one section from its solution.

    ``edge_load_share`` (see :mod:`roughcli.contact.edge`) is measured on free sections only; a
    periodic section has no ends.
    """
    from roughcli.contact.edge import edge_load_share

    n = x.size
    h = float(x[1] - x[0]) if n > 1 else math.nan
    ok = solution.success
    contact = solution.contact
    nc = int(contact.sum()) if ok else 0
    if ok and nc:
        xc = x[contact]
        half_width = float((xc.max() - xc.min()) / 2.0)
    else:
        half_width = 0.0 if ok else math.nan
    nan = math.nan
    arrays = {}
    if keep_arrays:
        initial_gap = solution.g0 + gap_shape
        arrays = {
            "height": levelled_height,
            "initial_gap": initial_gap,
            "final_gap": solution.final_gap if ok else np.full(n, nan),
            "displacement": solution.displacement if ok else np.full(n, nan),
            "pressure": solution.pressure if ok else np.full(n, nan),
            "plastic": (solution.plastic if ok else np.zeros(n, dtype=bool)).astype(np.int8),
        }
    return SectionResult(
        row=int(row),
        y=float(y),
        force=solution.force if ok else nan,
        max_pressure=float(solution.pressure.max()) if ok else nan,
        highest_asperity=float(np.max(levelled_height)),
        contact_length=nc * h if ok else nan,
        contact_fraction=nc / n if ok else nan,
        contact_half_width=half_width,
        g0=solution.g0 if ok else nan,
        max_penetration=solution.max_penetration if ok else nan,
        max_contact_gap=solution.max_contact_gap if ok else nan,
        max_complementarity=solution.max_complementarity if ok else nan,
        status=solution.status,
        status_message=solution.message,
        iterations=solution.iterations,
        solve_time=solution.solve_time,
        filled_points=filled_points,
        edge_load_share=(edge_load_share(x, solution.pressure)
                         if ok and boundary == "free" and n > 1 else nan),
        plastic_length=solution.plastic_length if ok else nan,
        max_plastic_interference=solution.max_plastic_interference if ok else nan,
        arrays=arrays,
        traceback=solution.traceback,
    )


def failed_section(row, y, status, message, highest_asperity=math.nan, n=0,
                   keep_arrays=False, filled_points=0) -> SectionResult:
    """A section that was not solved (skipped or errored): NaN results, a status."""
    nan = math.nan
    arrays = {}
    if keep_arrays:
        arrays = {k: np.full(n, nan) for k in ARRAY_FIELDS}
        arrays["plastic"] = np.zeros(n, dtype=np.int8)
    return SectionResult(row, y, nan, nan, highest_asperity, nan, nan, nan, nan, nan, nan,
                         nan, status, message, 0, 0.0, filled_points, nan, arrays=arrays)


def _attrs(name):
    units, long_name = VARIABLE_ATTRS[name]
    return ({"units": units} if units else {}) | {"long_name": long_name}  # text: no units


def to_dataset(results: list[SectionResult], x: np.ndarray | None, attrs: dict):
    """An xarray.Dataset with dimension ``section`` (coordinate ``y``) and, when the
    results carry arrays, variables on (section, x)."""
    import xarray as xr

    y = np.array([r.y for r in results], dtype=float)
    data_vars = {}
    for name in SCALAR_FIELDS:
        dtype = int if name in ("iterations", "filled_points") else float
        data_vars[name] = ("section", np.array([getattr(r, name) for r in results], dtype=dtype),
                           _attrs(name))
    status_attrs = _attrs("status")
    codes = sorted(STATUS_MESSAGES)
    status_attrs["flag_values"] = np.array(codes, dtype=np.int32)
    status_attrs["flag_meanings"] = " ".join(
        STATUS_MESSAGES[c].split(":")[0].replace(" ", "_") for c in codes)
    data_vars["status"] = ("section", np.array([r.status for r in results], dtype=np.int32),
                           status_attrs)
    data_vars["status_message"] = ("section", np.array([r.status_message for r in results],
                                                        dtype=object), _attrs("status_message"))
    coords = {
        "y": ("section", y, _attrs("y")),
        "row": ("section", np.array([r.row for r in results], dtype=np.int64), _attrs("row")),
    }
    if results and results[0].arrays and x is not None:
        coords["x"] = ("x", np.asarray(x, dtype=float), _attrs("x"))
        for name in ARRAY_FIELDS:
            data_vars[name] = (("section", "x"), np.stack([r.arrays[name] for r in results]),
                               _attrs(name))
    data_vars["despiked_points"] = ("section", np.array([r.despiked_points for r in results],
                                                         dtype=int), _attrs("despiked_points"))
    if results and any(STRESS_SCALARS[0] in r.stress for r in results):
        for name in STRESS_SCALARS:  # NaN for failed sections
            data_vars[name] = ("section", np.array([r.stress.get(name, math.nan)
                                                    for r in results], dtype=float),
                               _attrs(name))
        with_fields = [r for r in results if STRESS_FIELDS[0] in r.stress]
        if with_fields and x is not None:
            depth = with_fields[0].stress["depth"]
            coords["depth"] = ("depth", np.asarray(depth, dtype=float), _attrs("depth"))
            nan = np.full((depth.size, np.asarray(x).size), math.nan)
            for name in STRESS_FIELDS:
                data_vars[name] = (("section", "depth", "x"),
                                   np.stack([r.stress.get(name, nan) for r in results]),
                                   _attrs(name))
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy arrays only: xarray need not import dask.array to see it
        return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)
