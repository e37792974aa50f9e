"""Shared fixtures: small synthetic height maps built in ``tmp_path`` and a CLI runner.

The maps are small (a few rows of 32 to 64 points over well under 4 mm) so that a solve
takes milliseconds; every file states its pixel size and height unit unless a test wants
them missing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLE_DATA = REPO / "sample_data"

# A small rough map: 8 rows x 48 columns, dx = dy = 0.01 mm (L = 0.48 mm < 4 l), heights
# in um with an RMS of about 0.3 um. Seeded, so every test sees the same numbers.
SMALL_NY, SMALL_NX, SMALL_DX_MM = 8, 48, 0.01


def small_heights_um(ny: int = SMALL_NY, nx: int = SMALL_NX, seed: int = 7) -> np.ndarray:
    """Heights [um] of a smooth random map (sum of a few cosines plus a little noise)."""
    rng = np.random.default_rng(seed)
    x = np.arange(nx) * SMALL_DX_MM
    y = np.arange(ny) * SMALL_DX_MM
    X, Y = np.meshgrid(x, y)
    z = 0.3 * np.cos(2 * np.pi * X / 0.12 + 1.0) + 0.2 * np.cos(2 * np.pi * (X + Y) / 0.07)
    return z + 0.05 * rng.standard_normal((ny, nx))


def write_csv(path: Path, z, *, dx: str | None = "10 um", dy: str | None = None,
              height_unit: str | None = "um", delimiter: str = ",") -> Path:
    """A text matrix with ``# key = value unit`` header lines (None leaves a key out)."""
    lines = []
    if dx is not None:
        lines.append(f"# dx = {dx}")
    if dy is not None:
        lines.append(f"# dy = {dy}")
    if height_unit is not None:
        lines.append(f"# height_unit = {height_unit}")
    for row in np.atleast_2d(np.asarray(z, dtype=float)):
        lines.append(delimiter.join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_h5(path: Path, datasets: dict, *, attrs: dict | None = None) -> Path:
    """An HDF5 file with ``datasets`` (name -> array); ``attrs`` go on every 2-D one."""
    import h5py

    default = {"dx": SMALL_DX_MM, "dy": SMALL_DX_MM, "length_unit": "mm", "height_unit": "um"}
    attrs = default if attrs is None else attrs
    with h5py.File(path, "w") as f:
        for name, data in datasets.items():
            ds = f.create_dataset(name, data=np.asarray(data))
            if np.ndim(data) == 2:
                for k, v in attrs.items():
                    ds.attrs[k] = v
    return path


@pytest.fixture
def small_map_csv(tmp_path) -> Path:
    """8 x 48 map, dx = 10 um given in the header, heights in um."""
    return write_csv(tmp_path / "small.csv", small_heights_um())


@pytest.fixture
def small_map_h5(tmp_path) -> Path:
    """8 x 48 map in ``heights``, dx = dy = 0.01 mm, heights in um."""
    return write_h5(tmp_path / "small.h5", {"heights": small_heights_um()})


@pytest.fixture
def runner():
    from typer.testing import CliRunner

    return CliRunner()


class Cli:
    """``cli(args)`` runs ``roughcontact <args>`` in process, in ``tmp_path``."""

    def __init__(self, runner, folder: Path):
        from roughcli.cli import app

        self.app = app
        self.runner = runner
        self.folder = folder

    def __call__(self, *args, **kwargs):
        return self.runner.invoke(self.app, [str(a) for a in args], **kwargs)

    def new_files(self, before: set) -> set:
        """Files that appeared in the folder since ``before`` (a set of names)."""
        return {p.name for p in self.folder.iterdir()} - before


@pytest.fixture
def cli(runner, tmp_path, monkeypatch) -> Cli:
    """In-process CLI in ``tmp_path`` (the default output ``<stem>.contact.nc`` lands there)."""
    monkeypatch.chdir(tmp_path)
    return Cli(runner, tmp_path)


def stderr_of(result) -> str:
    """The stderr of a CliRunner result (Click >= 8.2 keeps it apart; older mixes it)."""
    try:
        return result.stderr
    except ValueError:  # Click < 8.2 with mix_stderr=True
        return result.output


def unwrap(text: str) -> str:
    """Undo rich's line wrapping (a space turned into a newline) inside ``text``."""
    import re

    return re.sub(r" ?\n(?!$)", " ", text)
