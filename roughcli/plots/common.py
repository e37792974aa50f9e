"""What every figure of a result shares: opening a result, labels, styles, saving.

Plots read results only: :func:`open_result` loads a file written by ``solve``; the
input height map, where a figure shows it, is read by the caller
(:func:`roughcli.results.inputs.result_heightmap`) and passed in.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

from roughcli.errors import InputFileError, InputFormatError, OutputError, ParameterError
from roughcli.io.output import atomic_write, check_target

__all__ = [
    "FIELD_VARIABLES",
    "FIGURE_FORMATS",
    "LABELS",
    "INITIAL_STYLE",
    "FINAL_STYLE",
    "PRESSURE_STYLE",
    "PATCH_STYLE",
    "open_result",
    "result_name",
    "require_fields",
    "attr_float",
    "new_figure",
    "display_length",
    "default_plot_path",
    "check_figure_path",
    "save_figure",
]

# What `solve --fields` writes along each section (on dimensions section, x).
FIELD_VARIABLES = ("pressure", "initial_gap", "final_gap", "height")
FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

# Axis labels, one table so that tests and docs read the same strings.
LABELS = {
    "x_mm": "x from the section mid-point [mm]",
    "x_hertz": "x / b  (b: Hertz half-width)",
    "norm_hertz": "g R/b², e R/b², p/p_max [1]",
    "norm_measured": "g/g_max, e/g_max, p/p_max [1]",
    "gap_mm": "gap [mm]",
    "gap": "gap [{unit}]",
    "pressure_MPa": "pressure p [MPa]",
    "y_mm": "section y [mm]",
    "force": "force [N/mm]",
    "max_pressure": "max pressure [MPa]",
    "contact_fraction": "contact fraction [%]",
    "height_um": "levelled height z - z_ref [µm]",
}

INITIAL_STYLE = dict(color="tab:blue", linestyle=":", linewidth=1.6)
FINAL_STYLE = dict(color="tab:blue", linestyle="-", linewidth=1.2)
PRESSURE_STYLE = dict(color="tab:red", linestyle="-", linewidth=1.2)
PATCH_STYLE = dict(color="tab:red", alpha=0.22, linewidth=0)



# --- reading a result ---------------------------------------------------------------------

def open_result(path, *, allow_batch: bool = False):
    """Load a result file written by ``roughcontact solve`` into memory.

    Parameters
    ----------
    path : str or Path
        A NetCDF file from ``solve``.

    Returns
    -------
    xarray.Dataset
        Loaded and closed (no file handle left open); ``encoding["source"]`` is the path.
    """
    import xarray as xr

    from roughcli.io.output import NETCDF_ENGINE

    path = Path(path)
    if not path.exists():
        raise InputFileError(f"result file {str(path)!r} does not exist: check the path")
    if path.is_dir():
        raise InputFileError(f"result {str(path)!r} is a folder: give a .nc file from solve")
    from roughcli.results.lazy_dask import no_dask_import

    try:
        with warnings.catch_warnings(), no_dask_import():  # (numpy data: no dask import)
            warnings.simplefilter("ignore")  # h5netcdf's phony_dims notice on plain HDF5
            with xr.open_dataset(path, engine=NETCDF_ENGINE) as ds:
                ds = ds.load()
    except Exception as exc:  # h5py/h5netcdf raise OSError, ValueError, KeyError...
        raise InputFormatError(
            f"{path.name!r} is not a NetCDF result file ({type(exc).__name__}): give a file "
            f"written by roughcontact solve"
        ) from None
    from roughcli.results.areal import is_areal

    if not is_areal(ds) and ("section" not in ds.sizes or "force" not in ds.variables):
        raise InputFormatError(
            f"{path.name!r} is not a roughcontact result (no per-section force variable): "
            f"give a file written by roughcontact solve"
        )
    if "file" in ds.sizes and not allow_batch:
        raise InputFormatError(
            f"{path.name!r} is a batch result (dimension file): plot one file's result from "
            f"roughcontact solve, or use roughcontact summary on the batch file"
        )
    ds.encoding["source"] = str(path)
    return ds


def result_name(ds) -> str:
    """The result file's name (for messages), or "the result"."""
    src = ds.encoding.get("source")
    return Path(src).name if src else "the result"


def require_fields(ds):
    """Raise unless ``ds`` holds the per-section fields that ``solve --fields`` writes."""
    missing = [v for v in FIELD_VARIABLES if v not in ds.variables]
    if missing or "x" not in ds.variables:
        raise InputFormatError(
            f"{result_name(ds)} has no per-section fields: re-run solve with --fields"
        )


def attr_float(ds, key, default=math.nan) -> float:
    """Global attribute ``key`` of ``ds`` as a float; ``default`` when absent or not a number."""
    try:
        return float(ds.attrs.get(key, default))
    except (TypeError, ValueError):
        return default


def display_length(values_mm) -> tuple[float, str]:
    """Factor and unit to show lengths [mm] in: mm from 1 mm up, µm down to 0.1 µm, else nm.

    Decided by the largest finite magnitude of ``values_mm`` (display only: result files
    keep mm). Returns ``(factor, unit)`` with ``shown = value_mm * factor``.
    """
    import numpy as np

    v = np.abs(np.asarray(values_mm, dtype=float))
    v = v[np.isfinite(v)]
    largest = float(v.max()) if v.size else 1.0
    if largest >= 1.0 or largest == 0.0:
        return 1.0, "mm"
    if largest >= 1e-4:
        return 1e3, "µm"
    return 1e6, "nm"


def mark_empty_log_panels(axes, what: str) -> None:
    """Give a log panel with no point to show (a sweep whose steps all have F = 0) linear
    axes and a note saying why it is empty: matplotlib cannot draw a log axis whose
    autoscaled limits include zero (it raises while the figure is saved)."""
    for ax in axes:
        if "log" not in (ax.get_xscale(), ax.get_yscale()):
            continue
        if any(len(line.get_xdata()) for line in ax.lines):
            continue
        ax.set_xscale("linear")
        ax.set_yscale("linear")
        ax.set_xlabel(ax.get_xlabel().split("\n")[0])  # no "N steps not shown (log axis)"
        ax.set_xlim(0.0, 1.0)
        ax.set_ylim(0.0, 1.0)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.text(0.5, 0.5, f"nothing to show:\n{what}", ha="center", va="center",
                transform=ax.transAxes, color="0.4")


def new_figure(width, height):
    """A constrained-layout Figure of ``width`` x ``height`` inches, outside pyplot."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")



# --- writing ------------------------------------------------------------------------------

def default_plot_path(result_path, y: float | None = None, suffix: str = ".png") -> Path:
    """``<result stem>.png``, or ``<result stem>.y<Y>.png`` for a section, next to the
    result file (a figure belongs with the result it draws, wherever the command is run
    from; ``-o`` puts it anywhere else)."""
    result_path = Path(result_path)
    stem = result_path.stem if y is None else f"{result_path.stem}.y{y:g}"
    return result_path.with_name(stem + suffix)


def check_figure_path(path, overwrite: bool = False) -> tuple[Path, str]:
    """Refuse a figure path before any drawing: stdout, unknown type, existing file, bad
    folder. Returns the path and the matplotlib format name."""
    if str(path) == "-":
        raise OutputError("-o - is not supported for plots: give a file path ending in "
                          ".png, .pdf or .svg")
    path = Path(path)
    fmt = FIGURE_FORMATS.get(path.suffix.lower())
    if fmt is None and not path.is_dir():
        raise OutputError(f"output {str(path)!r}: unknown figure type "
                          f"{path.suffix or '(no extension)'!r}; use .png, .pdf or .svg")
    check_target(path, overwrite, what="a file path")
    return path, fmt


def save_figure(fig, path, *, dpi: float = 150, overwrite: bool = False) -> Path:
    """Write ``fig`` to ``path`` atomically; the format follows the extension (png, pdf, svg).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
    dpi : float [dots per inch]
        Between 10 and 1200.
    overwrite : bool
        Replace an existing file; without it an existing file is an error.
    """
    if not (math.isfinite(dpi) and 10 <= dpi <= 1200):
        raise ParameterError(f"--dpi must be between 10 and 1200, got {dpi!r}")
    path, fmt = check_figure_path(path, overwrite)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi),
                        overwrite=overwrite)

