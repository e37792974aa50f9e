"""Contact curves of a load sweep: per-step numbers, kappa, and the NetCDF layout.

A sweep (SPEC Sec. 12) solves each section for a sequence of loads or approaches. This
module turns one step's :class:`~roughcli.solvers.ContactSolution` into the reported
numbers, fits the small-load slope kappa, and builds the dataset with dimensions
(section, step). :data:`SWEEP_ATTRS` is the single source of the units and long names of
the sweep's variables; the names a sweep shares with ``solve`` take their attrs from
:data:`roughcli.results.sections.VARIABLE_ATTRS`.
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.results.report import plain_value
from roughcli.results.sections import VARIABLE_ATTRS
from roughcli.solvers import STATUS_MESSAGES, ContactSolution

__all__ = ["SWEEP_ATTRS", "STEP_FIELDS", "SECTION_FIELDS", "PLASTIC_FIELDS", "KAPPA_MAX_FRACTION",
           "KAPPA_MIN_POINTS", "step_values", "failed_step", "rms_slope", "fit_kappa",
           "fd_check", "sweep_dataset", "is_sweep", "CURVE_COLUMNS", "curve_rows",
           "curves_to_json", "AREAL_SWEEP_ATTRS", "AREAL_STEP_SCALARS", "AREAL_CURVE_COLUMNS",
           "areal_rms_slope", "areal_sweep_dataset", "is_areal_sweep"]

_SHARED = ("y", "row", "force", "g0", "contact_fraction", "contact_half_width",
           "max_pressure", "status", "status_message", "iterations", "solve_time")

SWEEP_ATTRS = {name: VARIABLE_ATTRS[name] for name in _SHARED} | {
    "step": ("1", "index of the sweep step, in the order solved"),
    "load": ("N/mm", "requested normal force per unit length of the step (load control)"),
    "approach": ("mm", "requested rigid approach g0 of the step (displacement control)"),
    "mean_gap": ("mm", "mean of the gap after deformation e = u + g over the section"),
    "stiffness": ("N/mm/mm", "normal contact stiffness dF/d(delta), exact, contact set frozen"),
    "stiffness_fd_check": ("1", "relative difference between stiffness and the finite "
                                "difference (F[i+1] - F[i]) / (g0[i] - g0[i+1]) where steps i "
                                "and i+1 have the same contact set, else NaN"),
    "plastic_length": ("mm", "length of the nodes at the hardness (plastic): h x count(p == H)"),
    "plastic_fraction": ("1", "plastic share of the section: plastic_length / section length"),
    "rms_slope": ("1", "RMS slope h'rms of the levelled section (forward differences)"),
    "kappa": ("1", "small-load slope of contact_fraction against pbar / (E* h'rms), "
                   "least squares through the origin"),
    "kappa_points": ("1", "steps used in the kappa fit"),
}

#: The areal sweep's variables on ``step`` (SPEC Secs. 9, 12): the areal map's scalars per
#: step (:data:`roughcli.results.areal.AREAL_VARIABLE_ATTRS`) and the curve quantities.
def _areal_sweep_attrs():
    from roughcli.results.areal import AREAL_VARIABLE_ATTRS

    return {name: AREAL_VARIABLE_ATTRS[name] for name in AREAL_STEP_SCALARS} | {
        "step": SWEEP_ATTRS["step"],
        "target_mean_pressure": ("MPa", "requested mean pressure of the step (load control)"),
        "approach": ("mm", "requested rigid approach g0 at the map centre (displacement "
                           "control)"),
        "stiffness": ("N/mm", "normal contact stiffness dF/d(delta) of the map, exact, "
                              "contact set frozen: cell area x 1' K_AA^-1 1"),
        "stiffness_fd_check": SWEEP_ATTRS["stiffness_fd_check"],
        "rms_slope": ("1", "areal RMS slope h'rms = sqrt(mean |grad h|^2) of the levelled map "
                           "(forward differences)"),
        "kappa": ("1", "small-load slope of contact_fraction against pbar / (E* h'rms), "
                       "least squares through the origin"),
        "kappa_points": SWEEP_ATTRS["kappa_points"],
    }


#: Per-step scalars of the areal map kept by an areal sweep (the plastic two only with a cap).
AREAL_STEP_SCALARS = ("force", "mean_pressure", "g0", "contact_fraction", "mean_gap",
                      "max_pressure", "max_penetration", "max_contact_gap",
                      "max_complementarity", "status", "status_message", "iterations",
                      "solve_time", "edge_load_share", "plastic_fraction",
                      "max_plastic_interference")
AREAL_SWEEP_ATTRS = _areal_sweep_attrs()

STEP_FIELDS = ("force", "g0", "contact_fraction", "contact_half_width", "mean_gap",
               "max_pressure", "stiffness", "iterations", "solve_time")
SECTION_FIELDS = ("rms_slope", "kappa", "kappa_points")
#: Per-step fields of a sweep under a hardness cap (absent from elastic sweeps).
PLASTIC_FIELDS = ("plastic_length", "plastic_fraction")
#: kappa fits the steps with 0 < contact_fraction <= this (the linear, small-load regime).
KAPPA_MAX_FRACTION = 0.1
#: fewer fitted steps than this leave kappa NaN.
KAPPA_MIN_POINTS = 3


def step_values(x: np.ndarray, solution: ContactSolution, stiffness: float) -> dict:
    """The reported numbers of one step (NaN where the solve failed).

    Parameters
    ----------
    x : ndarray, shape (n,) [mm]
        Node positions.
    solution : ContactSolution
    stiffness : float [N/mm/mm]
        :meth:`roughcli.solvers.SectionSolver.stiffness` of the solution.
    """
    ok = solution.success
    n = x.size
    capped = solution.hardness is not None
    out = failed_step(solution.status, solution.message, plastic=capped)
    out["iterations"] = solution.iterations
    out["solve_time"] = solution.solve_time
    if not ok:
        return out
    if capped:  # the plastic share (SPEC Sec. 10), only under a hardness cap
        out["plastic_length"] = float(solution.plastic_length)
        out["plastic_fraction"] = int(np.count_nonzero(solution.plastic)) / n
    contact = solution.contact
    nc = int(contact.sum())
    xc = x[contact]
    out.update(
        force=solution.force,
        g0=solution.g0,
        contact_fraction=nc / n,
        contact_half_width=float((xc.max() - xc.min()) / 2.0) if nc else 0.0,
        mean_gap=float(np.mean(solution.final_gap)),
        max_pressure=float(solution.pressure.max()),
        stiffness=float(stiffness),
    )
    return out


def failed_step(status: int, message: str, *, plastic: bool = False) -> dict:
    """A step that was not solved or failed: NaN numbers and a status.

    ``plastic``: the run has a hardness cap, so the step has the plastic share (NaN).
    """
    out = {name: math.nan for name in STEP_FIELDS + (PLASTIC_FIELDS if plastic else ())}
    out.update(iterations=0, solve_time=0.0, status=int(status), status_message=str(message))
    return out


def rms_slope(heights: np.ndarray, pixel_size: float) -> float:
    """RMS slope h'rms [1] of a section by forward differences; NaN below 2 points."""
    z = np.asarray(heights, dtype=float)
    if z.size < 2:
        return math.nan
    return float(np.sqrt(np.mean((np.diff(z) / pixel_size) ** 2)))


def fit_kappa(force, contact_fraction, *, length: float, contact_modulus: float,
              slope: float) -> tuple[float, int]:
    """Small-load slope kappa of the contact fraction against pbar / (E* h'rms).

    kappa = fraction x E* h'rms / pbar with E* = E'/2 and pbar = F / L, fitted by least
    squares through the origin on the steps with 0 < fraction <= :data:`KAPPA_MAX_FRACTION`.

    Parameters
    ----------
    force, contact_fraction : array_like, shape (steps,) [N/mm], [1]
    length : float [mm]
        Section length L = n h.
    contact_modulus : float [MPa]
        E'.
    slope : float [1]
        h'rms of the section.

    Returns
    -------
    kappa : float [1]
        NaN when fewer than :data:`KAPPA_MIN_POINTS` steps qualify or h'rms is 0.
    points : int
        Steps used.
    """
    f = np.asarray(force, dtype=float)
    a = np.asarray(contact_fraction, dtype=float)
    keep = np.isfinite(f) & np.isfinite(a) & (f > 0) & (a > 0) & (a <= KAPPA_MAX_FRACTION)
    points = int(np.count_nonzero(keep))
    if points < KAPPA_MIN_POINTS or not (slope > 0 and math.isfinite(slope)):
        return math.nan, points
    xi = f[keep] / length / (0.5 * contact_modulus * slope)
    return float(np.dot(xi, a[keep]) / np.dot(xi, xi)), points


def fd_check(force, g0, stiffness, same_set) -> np.ndarray:
    """Relative difference of the exact stiffness and finite differences of the solutions.

    For steps i, i+1 with the same contact set (``same_set[i]``), F is linear in the
    approach delta = -g0 between them, so (F[i+1] - F[i]) / (g0[i] - g0[i+1]) must equal
    stiffness[i]; returns |fd - k| / k at i, NaN elsewhere (and at the last step).
    """
    force, g0, k = (np.asarray(v, dtype=float) for v in (force, g0, stiffness))
    out = np.full(force.size, math.nan)
    for i in range(force.size - 1):
        dd = g0[i] - g0[i + 1]
        if same_set[i] and dd != 0 and np.isfinite(k[i]) and k[i] > 0:
            fd = (force[i + 1] - force[i]) / dd
            out[i] = abs(fd - k[i]) / k[i]
    return out


def _attrs(name, table=None):
    units, long_name = (SWEEP_ATTRS if table is None else table)[name]
    return ({"units": units} if units else {}) | {"long_name": long_name}  # text: no units


def areal_rms_slope(heights: np.ndarray, dx: float, dy: float) -> float:
    """Areal RMS slope h'rms = sqrt(mean (dz/dx)^2 + mean (dz/dy)^2) [1], forward differences.

    NaN when the map has fewer than 2 points in x or y.
    """
    z = np.asarray(heights, dtype=float)
    if z.ndim != 2 or min(z.shape) < 2:
        return math.nan
    return float(np.sqrt(np.mean((np.diff(z, axis=1) / dx) ** 2)
                         + np.mean((np.diff(z, axis=0) / dy) ** 2)))


def _status_attrs(table):
    out = _attrs("status", table)
    codes = sorted(STATUS_MESSAGES)
    out["flag_values"] = np.array(codes, dtype=np.int32)
    out["flag_meanings"] = " ".join(
        STATUS_MESSAGES[c].split(":")[0].replace(" ", "_") for c in codes)
    return out


def areal_sweep_dataset(steps, records: list[dict], *, control: str, fd: np.ndarray,
                        rms_slope: float, kappa: float, kappa_points: int, capped: bool,
                        attrs: dict):
    """The areal sweep's dataset: the map's scalars and the curves on ``step``.

    Parameters
    ----------
    steps : array_like, shape (steps,)
        Requested mean pressures [MPa] (``control="load"``) or approaches g0 [mm].
    records : list of dict
        One per step: :data:`AREAL_STEP_SCALARS` (from
        :func:`roughcli.results.areal.areal_result`) and ``stiffness`` [N/mm].
    fd : ndarray, shape (steps,)
        :func:`fd_check` of the steps.
    rms_slope, kappa, kappa_points
        The map's h'rms and the small-load fit (:func:`fit_kappa`, pbar = F / map area).
    capped : bool
        A hardness was given: keep ``plastic_fraction`` and ``max_plastic_interference``.
    """
    import xarray as xr

    table = AREAL_SWEEP_ATTRS
    steps = np.asarray(steps, dtype=float)
    coord = "target_mean_pressure" if control == "load" else "approach"
    coords = {"step": ("step", np.arange(steps.size, dtype=np.int64), _attrs("step", table)),
              coord: ("step", steps, _attrs(coord, table))}
    names = [n for n in AREAL_STEP_SCALARS
             if capped or n not in ("plastic_fraction", "max_plastic_interference")]
    data = {}
    for name in [*names, "stiffness"]:
        col = [r[name] for r in records]
        if name == "status":
            data[name] = ("step", np.array(col, dtype=np.int32), _status_attrs(table))
        elif name == "iterations":
            data[name] = ("step", np.array(col, dtype=np.int64), _attrs(name, table))
        elif name == "status_message":
            data[name] = ("step", np.array(col, dtype=object), _attrs(name, table))
        else:
            data[name] = ("step", np.array(col, dtype=float), _attrs(name, table))
    data["stiffness_fd_check"] = ("step", np.asarray(fd, dtype=float),
                                  _attrs("stiffness_fd_check", table))
    data["rms_slope"] = ((), float(rms_slope), _attrs("rms_slope", table))
    data["kappa"] = ((), float(kappa), _attrs("kappa", table))
    data["kappa_points"] = ((), np.int64(kappa_points), _attrs("kappa_points", table))
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy arrays only: no dask.array import for the check
        return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def is_areal_sweep(ds) -> bool:
    """True for a dataset written by ``roughcontact sweep --areal`` (step, no section)."""
    return "step" in ds.sizes and "section" not in ds.sizes and ds.attrs.get("mode") == "areal"


def sweep_dataset(rows, ys, steps, sections: list[dict], *, control: str, attrs: dict):
    """The sweep's dataset: variables on (section, step), per-section fit results.

    Parameters
    ----------
    rows, ys : sequences, one per section
        Row index and y [mm] of each section.
    steps : array_like, shape (steps,)
        The requested loads [N/mm] (``control="load"``) or approaches g0 [mm].
    sections : list of dict
        Per section: ``"steps"`` (list of :func:`step_values` dicts), ``"fd_check"``
        (array), and the :data:`SECTION_FIELDS`.
    """
    import xarray as xr

    steps = np.asarray(steps, dtype=float)
    nstep = steps.size
    coords = {
        "y": ("section", np.asarray(ys, dtype=float), _attrs("y")),
        "row": ("section", np.asarray(rows, dtype=np.int64), _attrs("row")),
        "step": ("step", np.arange(nstep, dtype=np.int64), _attrs("step")),
        ("load" if control == "load" else "approach"):
            ("step", steps, _attrs("load" if control == "load" else "approach")),
    }

    def table(name, dtype=float):
        return np.array([[s["steps"][j][name] for j in range(nstep)] for s in sections],
                        dtype=dtype).reshape(len(sections), nstep)

    dims = ("section", "step")
    data = {}
    for name in STEP_FIELDS:
        data[name] = (dims, table(name, int if name == "iterations" else float), _attrs(name))
    if sections and "plastic_length" in sections[0]["steps"][0]:
        for name in PLASTIC_FIELDS:
            data[name] = (dims, table(name), _attrs(name))
    status_attrs = _attrs("status")
    codes = sorted(STATUS_MESSAGES)
    status_attrs["flag_values"] = np.array(codes, dtype=np.int32)
    status_attrs["flag_meanings"] = " ".join(
        STATUS_MESSAGES[c].split(":")[0].replace(" ", "_") for c in codes)
    data["status"] = (dims, table("status", np.int32), status_attrs)
    data["status_message"] = (dims, table("status_message", object), _attrs("status_message"))
    data["stiffness_fd_check"] = (dims, np.array([s["fd_check"] for s in sections],
                                                 dtype=float).reshape(len(sections), nstep),
                                  _attrs("stiffness_fd_check"))
    for name in SECTION_FIELDS:
        dtype = np.int64 if name == "kappa_points" else float
        data[name] = ("section", np.array([s[name] for s in sections], dtype=dtype),
                      _attrs(name))
    from roughcli.results.lazy_dask import no_dask_import

    with no_dask_import():  # numpy arrays only: no dask.array import for the check
        return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def is_sweep(ds) -> bool:
    """True for a dataset written by ``roughcontact sweep`` (it has the ``step`` dimension)."""
    return "step" in ds.sizes


#: Columns of the curve summary (one row per section and step), in order.
CURVE_COLUMNS = ("y", "row", "step", "load", "approach", "force", "g0", "contact_fraction",
                 "contact_half_width", "mean_gap", "max_pressure", "stiffness",
                 "stiffness_fd_check", "plastic_length", "plastic_fraction", "status", "status_message",
                 "rms_slope", "kappa", "kappa_points")


#: Columns of the areal curve summary (one row per step), in order.
AREAL_CURVE_COLUMNS = ("step", "target_mean_pressure", "approach", "force", "mean_pressure",
                       "g0", "contact_fraction", "mean_gap", "max_pressure", "stiffness",
                       "stiffness_fd_check", "plastic_fraction", "status", "status_message",
                       "rms_slope", "kappa", "kappa_points",
                       # --flow-factors (roughcli.results.flow.FLOW_ATTRS): per step, and the
                       # sweep's percolation point on every row as kappa
                       "flow_h_over_sigma", "flow_factor_x", "flow_factor_y",
                       "shear_flow_factor", "flow_status", "flow_status_message",
                       "percolation_step", "percolation_contact_fraction")


def curve_rows(ds) -> list[dict]:
    """One dict per (section, step) of a sweep dataset, keys from :data:`CURVE_COLUMNS`
    (those the file has); NaN becomes None. A batch sweep (dimension ``file``) gives
    one dict per (file, section, step) with the ``file`` first, padding left out."""
    if is_areal_sweep(ds):  # one dict per step; the map's h'rms and kappa on each
        names = [c for c in AREAL_CURVE_COLUMNS if c in ds.variables]
        values = {name: ds[name].values for name in names}
        if "file" not in ds.sizes:
            return [{name: plain_value(values[name][j] if ds[name].dims else values[name][()])
                     for name in names} for j in range(ds.sizes["step"])]
        rows = []  # an areal batch sweep: (file, step), the files that were not read left out
        for f in range(ds.sizes["file"]):
            if str(ds["file_status"].values[f]) != "ok":
                continue
            for j in range(ds.sizes["step"]):
                index = {"file": f, "step": j}
                rows.append({"file": str(ds["file"].values[f])} | {
                    name: plain_value(values[name][tuple(index[d] for d in ds[name].dims)])
                    for name in names})
        return rows
    rows = []
    names = [c for c in CURVE_COLUMNS if c in ds.variables]
    batch = "file" in ds.sizes
    values = {name: ds[name].values for name in names}
    dims = {name: ds[name].dims for name in names}  # once: ds[name] builds a DataArray
    if not batch and all(d in ((), ("section",), ("step",), ("section", "step"))
                         for d in dims.values()):
        return _section_step_rows(names, values, dims, ds.sizes["section"], ds.sizes["step"])
    files = [str(v) for v in ds["file"].values] if batch else None
    n_sections = ds["n_sections"].values if batch else None
    n_steps = ds.sizes["step"]
    for f in range(ds.sizes["file"]) if batch else [None]:
        nsec = int(n_sections[f]) if batch else ds.sizes["section"]
        for i in range(nsec):
            for j in range(n_steps):
                row = {"file": files[f]} if batch else {}
                index = {"file": f, "section": i, "step": j}
                for name in names:
                    row[name] = plain_value(values[name][tuple(index[d] for d in dims[name])])
                rows.append(row)
    return rows


def _section_step_rows(names, values, dims, nsec: int, nstep: int) -> list[dict]:
    """:func:`curve_rows` of one map, column by column (a 4212-row sweep: 0.05 s instead of
    0.5 s element by element): each column broadcast to (section, step), then listed."""
    shape = (nsec, nstep)
    columns = []
    for name in names:
        v, d = np.asarray(values[name]), dims[name]
        a = (v if d == ("section", "step") else v[:, None] if d == ("section",)
             else v[None, :] if d == ("step",) else v)
        items = np.broadcast_to(a, shape).ravel().tolist()
        if v.dtype.kind == "f":
            items = [None if x != x else x for x in items]  # NaN -> None, as plain_value
        elif v.dtype.kind == "S":
            items = [x.decode() for x in items]
        columns.append(items)
    return [dict(zip(names, row, strict=True)) for row in zip(*columns, strict=True)]


def curves_to_json(rows: list[dict], parameters: dict | None = None) -> str:
    """The curve rows as JSON, with the units of every column and the run's parameters."""
    import json

    present = rows[0].keys() if rows else ()
    areal = "target_mean_pressure" in present or "mean_pressure" in present
    columns, table = ((AREAL_CURVE_COLUMNS, AREAL_SWEEP_ATTRS) if areal
                      else (CURVE_COLUMNS, SWEEP_ATTRS))
    if areal:
        from roughcli.results.flow import FLOW_ATTRS

        table = table | FLOW_ATTRS
    units = {c: table[c][0] for c in columns  # text columns (file, message): no unit
             if c in present and c not in ("status_message", "flow_status_message")}
    payload = {"units": units, "steps": rows}
    if parameters is not None:
        payload["parameters"] = parameters
    return json.dumps(payload, indent=2, default=str)
