"""Every vendored real areal file solves: `solve --mean-pressure 10 --all-sections`.

Issue 12's end-to-end check: a lab's first file must not only be read right
(test_real_files.py) but solved. Each areal map in ``tests/data`` (real instrument exports,
MIT, see its README) is solved section by section under load control at a nominal 10 MPa
(F = 10 MPa x section length; load control needs no reference length, SPEC Sec. 4), and
every section must converge with the force it was given. Sections that are mostly
invalid points (frt-2.frt is a measurement with large masked areas) are recorded as
skipped by the missing-data policy, as the README says, not solved.

Left out: gwyddion-export-english.txt (3 x 4 points whose heights read as metres, which
the reader already flags as implausible for a profilometer): its gap tolerance, 1e-9 of
the interference, lies below the float64 resolution of heights of a few metres, so its
sections honestly end "not converged".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from roughcli.cli import app

pytest.importorskip("SurfaceTopography", reason="needs the formats extra (SurfaceTopography)")

DATA = Path(__file__).parent / "data"
runner = CliRunner()
PBAR = 10.0  # MPa
SUCCESS = {0, 1, 2}  # converged, no contact, full contact (STATUS_MESSAGES)
SKIPPED = 6  # mostly invalid points: recorded, not solved

# areal maps (at least 2 rows) and the flags their files do not say themselves
AREAL = {
    # heights of metres (11 m range): a solve refuses them until --height-unit m confirms
    "matrix-6.txt": ["--height-unit", "m"],
    "txt_example.txt": [],
    "matrix-4.txt.gz": [],
    "nc-1.nc": [],
    "sdf-1.sdf": [],
    "top-1.top": [],
    "frt-2.frt": [],
    "di-3.di": [],
    "xyz-2.txt": ["--length-unit", "um", "--height-unit", "um"],
}


@pytest.mark.parametrize("name", sorted(AREAL))
def test_every_section_of_a_real_map_converges(name, tmp_path):
    out = tmp_path / "r.nc"
    r = runner.invoke(app, ["solve", str(DATA / name), *AREAL[name], "--mean-pressure",
                            str(PBAR), "--all-sections", "-q", "-o", str(out)])
    assert r.exit_code == 0, r.output
    ds = xr.load_dataset(out)
    nx = int(str(ds.attrs["input_shape"]).split(" x ")[1])
    length = nx * float(ds.attrs["pixel_size_x_mm"])
    status = ds["status"].values
    messages = ds["status_message"].values
    solved = np.isin(status, list(SUCCESS))
    for st, msg in zip(status[~solved], messages[~solved], strict=True):
        assert st == SKIPPED and ("invalid" in msg or "no valid point" in msg), msg
    assert solved.sum() >= max(1, status.size // 3)
    assert ds.sizes["section"] == int(str(ds.attrs["input_shape"]).split(" x ")[0])
    np.testing.assert_allclose(ds["force"].values[solved], PBAR * length, rtol=1e-8)
