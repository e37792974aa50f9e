"""Small builders shared by the core tests (files are written to pytest's tmp_path)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data"
CONFIGS = ROOT / "configs"

# SPEC Sec. 7, "reproduced" column: N -> (force N/mm, max pressure MPa, half-extent mm)
TABLE2 = {64: (856.7, 2939.0, 0.3333), 256: (851.2, 3991.0, 0.3333), 1024: (851.1, 4036.0, 0.3314)}

STEEL_E_PRIME = 2.0 / (2 * (1 - 0.3**2) / 210e9) / 1e6  # MPa


def fast_available() -> bool:
    return importlib.util.find_spec("roughcli.solvers._fast") is not None


def solvers():
    import pytest

    return ["clarabel", pytest.param("fast", marks=pytest.mark.skipif(
        not fast_available(), reason="fast solver not present"))]


def write_h5(path, heights, *, dx=None, dy=None, length_unit="mm", height_unit="um",
             name="heights", coords=False, extra=None):
    import h5py

    with h5py.File(path, "w") as f:
        ds = f.create_dataset(name, data=np.asarray(heights))
        if coords:
            ny, nx = ds.shape
            xs = f.create_dataset("x", data=np.arange(nx) * dx)
            ys = f.create_dataset("y", data=np.arange(ny) * (dy or dx))
            xs.attrs["units"] = length_unit
            ys.attrs["units"] = length_unit
        else:
            if dx is not None:
                ds.attrs["dx"] = dx
            if dy is not None:
                ds.attrs["dy"] = dy
            if length_unit is not None and (dx is not None or dy is not None):
                ds.attrs["length_unit"] = length_unit
        if height_unit is not None:
            ds.attrs["height_unit"] = height_unit
        for k, v in (extra or {}).items():
            f.create_dataset(k, data=v)
    return path


def write_csv(path, heights, header=(), delimiter=","):
    z = np.atleast_2d(heights)
    with open(path, "w") as fh:
        for line in header:
            fh.write(f"# {line}\n")
        for row in z:
            fh.write(delimiter.join(repr(float(v)) for v in row) + "\n")
    return path


def rough_map(ny=16, nx=128, sq_um=0.45, seed=1):
    """A small random map (um) with a smooth spectrum, for quick pipeline tests."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((ny, nx))
    k = np.fft.rfftfreq(nx)
    spec = 1.0 / (1.0 + (k / 0.05) ** 2)
    z = np.fft.irfft(np.fft.rfft(z, axis=1) * spec, n=nx, axis=1)
    z -= z.mean()
    return z / z.std() * sq_um
