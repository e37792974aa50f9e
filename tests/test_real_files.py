"""Acceptance against an independent reader: real instrument files, read by roughcontact
and by SurfaceTopography (the ``formats`` extra).

For every vendored file (``tests/data``, see its README) that SurfaceTopography reads with
lateral size and unit from the file itself, roughcontact must read the same grid, pixel
size (1e-6 relative) and RMS height (1 %, both in mm). The expected values are computed
here from SurfaceTopography's topography, never from roughcli. Files without lateral
metadata are refused with one line naming the flag, and read right when it is given.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from roughcli.errors import InputFormatError, MetadataError
from roughcli.io import ReadOptions, read_heightmap

ST = pytest.importorskip("SurfaceTopography", reason="needs the formats extra (SurfaceTopography)")

DATA = Path(__file__).parent / "data"
TO_MM = {"m": 1e3, "mm": 1.0, "µm": 1e-3, "um": 1e-3, "nm": 1e-6}

# Files SurfaceTopography reads with sizes and unit from the file.
WITH_METADATA = [
    "gwyddion-export-english.txt", "gwyddion-export-german.txt", "matrix-6.txt",
    "txt_example.txt", "matrix-4.txt.gz", "hfm-1.hfm", "nc-1.nc", "sdf-1.sdf", "top-1.top",
    "frt-2.frt", "opdx-3.opdx", "di-3.di", "dektak-1.csv", "tmd-1.tmd",
]
# SurfaceTopography does not read .gz: _theirs gives it the decompressed copy.
# dektak-1.csv: its printed x is not uniform (SurfaceTopography says so too); --resample.
OPTIONS = {"dektak-1.csv": ReadOptions(resample=True)}


def _theirs(path: Path, tmp_dir):
    """(grid (ny, nx), dx [mm], Sq [mm]) from SurfaceTopography alone."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if path.suffix == ".gz":
            import gzip

            tmp = Path(tmp_dir) / path.stem
            tmp.write_bytes(gzip.decompress(path.read_bytes()))
            topo = ST.open_topography(str(tmp)).topography()
        else:
            topo = ST.open_topography(str(path)).topography()
    f = TO_MM[topo.unit]
    h = np.ma.compressed(np.ma.masked_invalid(topo.heights())) * f
    sq = float(np.sqrt(np.mean((h - h.mean()) ** 2)))
    n = topo.nb_grid_pts
    sizes = np.atleast_1d(topo.physical_sizes)
    if topo.dim == 1:
        # uniform: size / n; non-uniform: (last - first) / (n - 1), SurfaceTopography's
        # physical size of a non-uniform scan being its x range
        dx = sizes[0] * f / (n[0] if topo.is_uniform else n[0] - 1)
        return (1, n[0]), dx, sq
    return (n[1], n[0]), sizes[0] * f / n[0], sq


@pytest.mark.parametrize("name", WITH_METADATA)
def test_same_as_surfacetopography(name, tmp_path):
    path = DATA / name
    grid, dx, sq = _theirs(path, tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Gwyddion examples hold heights of metres
        hm = read_heightmap(path, OPTIONS.get(name))
    z = hm.heights[hm.valid_mask]
    ours_sq = float(np.sqrt(np.mean((z - z.mean()) ** 2)))
    assert hm.heights.shape == grid
    assert hm.dx == pytest.approx(dx, rel=1e-6)
    assert ours_sq == pytest.approx(sq, rel=0.01)


# --- files without lateral metadata: refused in one line, read when the flag is given ---

def test_bare_matrix_needs_pixel_size():
    path = DATA / "matrix-5.txt"
    with pytest.raises(MetadataError, match="--pixel-size") as e:
        read_heightmap(path, ReadOptions(height_unit="um"))
    assert "\n" not in str(e.value)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = ST.open_topography(str(path)).topography(physical_sizes=(10 * 0.002, 10 * 0.002), unit="µm")
    hm = read_heightmap(path, ReadOptions(pixel_size=2e-6, height_unit="um"))
    h = theirs.heights() * 1e-3
    assert hm.heights.shape == (theirs.nb_grid_pts[1], theirs.nb_grid_pts[0])
    assert hm.dx == pytest.approx(theirs.physical_sizes[0] * 1e-3 / theirs.nb_grid_pts[0], rel=1e-6)
    assert np.std(hm.heights) == pytest.approx(np.std(h), rel=0.01)


@pytest.mark.parametrize("name", ["xyz-1.txt", "xyz-2.txt"])
def test_point_lists_need_units_and_match(name):
    path = DATA / name
    with pytest.raises(MetadataError, match="--length-unit") as e:
        read_heightmap(path)
    assert "\n" not in str(e.value)
    hm = read_heightmap(path, ReadOptions(length_unit="um", height_unit="um"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        topo = ST.open_topography(str(path)).topography()  # sizes from the points, no unit
    h = np.ma.compressed(np.ma.masked_invalid(topo.heights())) * 1e-3
    assert hm.heights.shape == (topo.nb_grid_pts[1], topo.nb_grid_pts[0])
    assert hm.dx == pytest.approx(topo.physical_sizes[0] * 1e-3 / topo.nb_grid_pts[0], rel=1e-6)
    z = hm.heights[hm.valid_mask]
    assert z.size == h.size
    theirs = np.ma.filled(np.ma.masked_invalid(topo.heights()), np.nan).T * 1e-3  # [x, y] -> rows y
    np.testing.assert_array_equal(hm.heights, theirs)
    assert np.std(z) == pytest.approx(np.std(h), rel=0.01)


def test_headerless_uniform_xz_is_read_with_units():
    path = DATA / "opdx-3.txt"  # x [m], z [m], no header
    with pytest.raises(InputFormatError, match="pass --length-unit and --height-unit") as e:
        read_heightmap(path)
    assert "\n" not in str(e.value)
    hm = read_heightmap(path, ReadOptions(length_unit="m", height_unit="m"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        topo = ST.open_topography(str(path)).topography()
    assert hm.heights.shape == (1, topo.nb_grid_pts[0])
    assert hm.dx == pytest.approx(topo.physical_sizes[0] * 1e3 / topo.nb_grid_pts[0], rel=1e-6)
    h = topo.heights() * 1e3
    assert np.std(hm.heights) == pytest.approx(np.std(h), rel=0.01)


@pytest.mark.parametrize("name", ["nonuniform.asc", "xy-1.txt"])
def test_headerless_nonuniform_xz_is_refused(name):
    with pytest.raises(InputFormatError, match="columns = x") as e:
        read_heightmap(DATA / name, ReadOptions(length_unit="um", height_unit="um"))
    assert "\n" not in str(e.value)


def test_nonsense_is_refused_in_one_line():
    with pytest.raises(InputFormatError) as e:
        read_heightmap(DATA / "nonsense_txt_file.txt")
    assert "\n" not in str(e.value)
    assert str(e.value).startswith("'nonsense_txt_file.txt' is not a height table: its one "
                                   "data line is not a row of numbers; roughcontact reads")


def test_second_reader_is_named(tmp_path):
    # an 'x y' label line the native readers do not know: the matrix reader refuses it,
    # SurfaceTopography reads it, and the metadata say so
    p = tmp_path / "labelled.txt"
    p.write_text("x y\n0 1\n1 2\n2 1.5\n3 1\n")
    with pytest.raises(MetadataError, match="--height-unit"):
        read_heightmap(p)
    hm = read_heightmap(p, ReadOptions(height_unit="um", resample=True))
    assert hm.metadata["reader"] == "surfacetopography"
    assert hm.metadata["reader_note"] == "native csv reader refused it (line 1: 'x' is not a number)"


def test_corrupt_di_is_one_line(tmp_path):
    bad = tmp_path / "cut.di"
    bad.write_bytes((DATA / "di-3.di").read_bytes()[:300_000])  # header intact, data cut
    with pytest.raises(InputFormatError, match="SurfaceTopography cannot read 'cut.di'") as e:
        read_heightmap(bad)
    assert "\n" not in str(e.value) and "tried" not in str(e.value)


def test_channels_and_instrument_dict():
    import json

    path = DATA / "di-3.di"
    hm = read_heightmap(path)
    assert hm.metadata["channels"] == ["ZSensor", "AmplitudeError", "Phase", "Height"]
    assert hm.metadata["channel"] == "ZSensor"  # the library's default channel
    assert hm.metadata["instrument"] == {"name": "Dimension Icon", "vendor": "Bruker",
                                         "scanner_serial": "1BEC3", "software": "0x09010201"}
    json.dumps(hm.metadata)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = ST.open_topography(str(path)).topography(channel_index=3)
    for wanted in ("Height", "3"):
        hm = read_heightmap(path, ReadOptions(channel=wanted))
        np.testing.assert_allclose(hm.heights, theirs.heights().T * 1e-6)
    with pytest.raises(InputFormatError, match="no channel 'Phaze'.*2: Phase.*--channel"):
        read_heightmap(path, ReadOptions(channel="Phaze"))


def test_binary_dat_goes_to_surfacetopography(tmp_path):
    p = tmp_path / "scan.dat"
    p.write_bytes(b"\x88\x1b\x03\x6f" + b"\x00" * 200)  # MetroPro magic, truncated
    with pytest.raises(InputFormatError, match="SurfaceTopography cannot read 'scan.dat'") as e:
        read_heightmap(p)
    assert "\n" not in str(e.value)


def test_no_import_warning_reaches_the_user(tmp_path):
    import subprocess
    import sys

    code = ("import warnings; warnings.simplefilter('always');"
            "from roughcli.io import read_heightmap; read_heightmap('tests/data/top-1.top')")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).parents[1],
                         capture_output=True, text=True, check=True)
    assert "mpi4py" not in out.stderr, out.stderr
