"""Real files whose metadata was misread or whose refusal gave advice that did not work
(issue 20), and the rules behind them: implausible metadata stops a solve, every
missing item is named in one message, a message names the real source of a value.

Expected values come from the files themselves (header bytes, printed columns) or from
SurfaceTopography, never from roughcli. Files: ``tests/data`` (see its README, MIT).
"""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from roughcli.cli import app
from roughcli.errors import InputFormatError, MetadataError
from roughcli.io import ImplausibleMetadataWarning, ReadOptions, read_heightmap

DATA = Path(__file__).parent / "data"
runner = CliRunner()


def _st():
    return pytest.importorskip("SurfaceTopography", reason="needs the formats extra")


def _solve(*args):
    return runner.invoke(app, ["solve", *map(str, args), "--load", "1", "-q"])


# --- nms-1.nms: the header's spacing is in nm ------------------------------------------

def test_nms_pixel_is_the_header_spacing_in_nm():
    st = _st()
    raw = (DATA / "nms-1.nms").read_bytes()
    nx, ny, dx_nm, dy_nm = struct.unpack("<IIdd", raw[1368:1392])  # header at offset 1368
    assert (nx, ny) == (512, 512) and dx_nm == pytest.approx(312.5, rel=1e-6)
    hm = read_heightmap(DATA / "nms-1.nms")
    assert hm.heights.shape == (ny, nx)
    assert hm.dx == dx_nm * 1e-6 and hm.dy == dy_nm * 1e-6  # 312.5 nm, a 160 um field
    assert hm.metadata["provenance"]["pixel_size"] == (
        "the nms header's spacing in nm (SurfaceTopography NMSReader reads it as mm, "
        "10^6 too large)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = st.open_topography(str(DATA / "nms-1.nms")).topography()
    assert theirs.unit == "µm"  # heights: zmin..zmax of the header, in um
    np.testing.assert_allclose(hm.heights, theirs.heights().T * 1e-3)


def test_nms_solves_without_implausible_warning(tmp_path):
    import xarray as xr

    out = tmp_path / "r.nc"
    r = _solve(DATA / "nms-1.nms", "--sections", "0.08", "-o", out)
    assert r.exit_code == 0, r.output
    assert "implausible" not in r.output
    ds = xr.load_dataset(out, engine="h5netcdf")
    # 1 N/mm on a 160 um section of an elastic steel pair touches a few nodes (the 10^6
    # pixel put every section in full contact); 512 nodes, 256 the middle row
    assert int(ds["row"][0]) == 256
    assert 0 < float(ds["contact_fraction"][0]) < 0.05


# --- implausible metadata stops a solve --------------------------------------------------

def _csv(tmp_path, header, rows="1 2 3 4\n2 3 4 1\n3 4 1 2\n"):
    p = tmp_path / "m.csv"
    p.write_text(header + rows)
    return p


_ROWS = "1 2 3 4\n2 3 4 1\n3 4 1 2\n"


@pytest.mark.parametrize("header, rows, refusal, confirm, warning", [
    pytest.param(
        "# dx = 2 mm\n# height_unit = um\n", _ROWS,
        "'m.csv': pixel size dx = 2 mm (from header '# dx = 2 mm') is implausible for a "
        "profilometer (expected 1e-06 to 1 mm): check the file's units, or pass --pixel-size "
        "with the right value in mm (--pixel-size 2 confirms this one)",
        ["--pixel-size", "2"],
        "'m.csv': pixel size dx = 2 mm (from --pixel-size) is implausible for a profilometer "
        "(expected 1e-06 to 1 mm): check the value you gave", id="pixel size"),
    pytest.param(
        "# dx = 1 um\n# height_unit = m\n", "0.01 0.02 0.0 0.01\n0.02 0.01 0.0 0.01\n",
        "'m.csv': height range 20 mm (unit m from header '# height_unit = m') is implausible "
        "for a profilometer (over 10 mm): check the height unit; --height-unit m confirms it",
        ["--height-unit", "m"],
        "'m.csv': height range 20 mm (unit m from --height-unit) is implausible for a "
        "profilometer (over 10 mm): check the unit you gave", id="height range over 10 mm"),
    # heights in m labelled nm: a 3 nm range written in m (3e-9) read as 3e-9 nm = 3e-15 mm
    pytest.param(
        "# dx = 1 um\n# height_unit = nm\n", "1e-9 2e-9 0 1e-9\n2e-9 1e-9 0 3e-9\n",
        "'m.csv': height range 3e-15 mm (unit nm from header '# height_unit = nm') is "
        "implausible for a profilometer (below 1e-08 mm, under any instrument's resolution): "
        "check the height unit; --height-unit nm confirms it",
        ["--height-unit", "nm"],
        "'m.csv': height range 3e-15 mm (unit nm from --height-unit) is implausible for a "
        "profilometer (below 1e-08 mm, under any instrument's resolution): check the unit "
        "you gave", id="height range under 10 pm"),
    # heights in um labelled mm: steps of 1 and 3 mm over 1 um pixels, RMS slope
    # sqrt((3 x 1 + 2 x (2 x 1 + 9)) / 9) / 0.001 = 1667
    pytest.param(
        "# dx = 1 um\n# height_unit = mm\n", _ROWS,
        "'m.csv': RMS slope 1.67e+03 along x (heights in mm, dx = 0.001 mm) is implausible "
        "for a profilometer (over 10, 84 degrees): check the height unit and the pixel size; "
        "for a surface this steep (spikes, a grating) --height-unit mm confirms them",
        ["--height-unit", "mm"],
        "'m.csv': RMS slope 1.67e+03 along x (heights in mm, dx = 0.001 mm) is implausible "
        "for a profilometer (over 10, 84 degrees): check the unit you gave and the pixel "
        "size", id="RMS slope"),
])
def test_implausible_metadata_stops_a_solve(tmp_path, header, rows, refusal, confirm,
                                            warning):
    p = _csv(tmp_path, header, rows)
    out = tmp_path / "r.nc"
    r = _solve(p, "-o", out)
    assert r.exit_code == 2
    assert r.output.strip() == f"roughcontact: error: {refusal}"
    assert not out.exists()
    r = _solve(p, "-o", out, *confirm)  # confirmed by the user's flag: a warning
    assert r.exit_code == 0, r.output
    assert f"roughcontact: warning: {warning}" in r.output


def test_a_pixel_size_flag_does_not_confirm_the_slope(tmp_path):
    # the file's height unit is what a 1000 x slope slip is in: --pixel-size for a file
    # without one left the refusal a warning (the second reviewer)
    p = _csv(tmp_path, "# height_unit = mm\n", _ROWS)
    r = _solve(p, "-o", tmp_path / "r.nc", "--pixel-size", "0.001")
    assert r.exit_code == 2
    assert "RMS slope 1.67e+03 along x (heights in mm, dx = 0.001 mm)" in r.output


@pytest.mark.parametrize("header, rows, extra", [
    ("# dx = 2 mm\n# height_unit = um\n", _ROWS, ["--pixel-size", "0.002"]),  # replaced
    ("# dx = 1 um\n# height_unit = um\n", _ROWS, []),  # the slope's map in um: slope 1.67
    ("# dx = 1 um\n# height_unit = nm\n", "0 0 0 0\n0 0 0 0\n", []),  # flat: no slip
    # a grating's 5 um walls over 1 um pixels: RMS slope 5, steep but real (reviewer: 3.1
    # for an AFM grating, 5.4 for an optical map with spikes were refused at a bound of 3)
    ("# dx = 1 um\n# height_unit = um\n", "0 5 0 5\n5 0 5 0\n", []),
])
def test_plausible_metadata_passes_without_a_word(tmp_path, header, rows, extra):
    p = _csv(tmp_path, header, rows)
    r = runner.invoke(app, ["solve", str(p), "--g0", "-1e-6", "-q", "-o",
                            str(tmp_path / "r.nc"), *extra])
    assert r.exit_code == 0, r.output
    assert "implausible" not in r.output


def test_info_still_reads_implausible_files_with_a_warning(tmp_path):
    p = _csv(tmp_path, "# dx = 2 mm\n# height_unit = um\n")
    with pytest.warns(ImplausibleMetadataWarning, match=r"dx = 2 mm \(from header"):
        hm = read_heightmap(p)
    assert hm.dx == 2.0
    with pytest.raises(MetadataError, match=r"--pixel-size 2 confirms this one\)$"):
        read_heightmap(p, refuse_implausible=True)


def test_pixel_size_flag_is_named_as_the_source(tmp_path):
    # a bare matrix with --pixel-size 2: the value came from the flag, not "the csv metadata"
    p = _csv(tmp_path, "")
    with pytest.warns(ImplausibleMetadataWarning) as caught:
        hm = read_heightmap(p, ReadOptions(pixel_size=2, height_unit="um"))
    assert str(caught[0].message) == (
        "'m.csv': pixel size dx = 2 mm (from --pixel-size) is implausible for a "
        "profilometer (expected 1e-06 to 1 mm): check the value you gave")
    assert hm.metadata["provenance"] == {"pixel_size": "--pixel-size",
                                         "height_unit": "--height-unit"}


# --- every missing item in one message ----------------------------------------------------

def test_all_missing_metadata_in_one_message():
    with pytest.raises(MetadataError) as e:
        read_heightmap(DATA / "matrix-5.txt")
    assert str(e.value) == (
        "pixel size and height unit could not be read from 'matrix-5.txt'; you must provide "
        "them with --pixel-size (mm) and --height-unit (m, mm, um, nm), or header lines such "
        "as '# dx = 1 um' and '# height_unit = um'")
    with pytest.raises(MetadataError) as e:  # one given: the other alone
        read_heightmap(DATA / "matrix-5.txt", ReadOptions(pixel_size=0.001))
    assert str(e.value) == ("height unit could not be read from 'matrix-5.txt'; you must "
                            "provide it with --height-unit (m, mm, um, nm), or header lines "
                            "such as '# dx = 1 um' and '# height_unit = um'")


def test_point_list_names_both_units():
    with pytest.raises(MetadataError) as e:
        read_heightmap(DATA / "xyz-1.txt")
    assert str(e.value) == (
        "unit of x and height unit could not be read from 'xyz-1.txt'; you must provide "
        "them with --length-unit (m, mm, um, nm) and --height-unit (m, mm, um, nm)")


# --- unit headers of two-column scans ------------------------------------------------------

def _printed_xz(name, skip):
    rows = [ln.replace(",", " ").split() for ln in
            (DATA / name).read_text(encoding="utf-8").splitlines()[skip:] if ln.strip()]
    a = np.array(rows, dtype=float)
    return a[:, 0], a[:, 1]


def test_unit_line_of_xy2_is_read_and_nonuniform_x_asks_for_resample():
    # line 1 'µm µm', line 2 a count, then x, z in um; x is not uniform
    with pytest.raises(InputFormatError) as e:
        read_heightmap(DATA / "xy-2.txt")
    assert str(e.value) == (
        "'xy-2.txt': x is not uniformly spaced (steps from 0.0009176 to 0.0018352 mm): pass "
        "--resample to interpolate linearly onto 24 uniform points")
    hm = read_heightmap(DATA / "xy-2.txt", ReadOptions(resample=True))
    x, z = _printed_xz("xy-2.txt", 2)
    assert hm.metadata["reader"] == "linescan" and hm.metadata["height_unit"] == "um"
    assert hm.dx == pytest.approx((x[-1] - x[0]) / (x.size - 1) * 1e-3, rel=1e-12)
    xu = np.linspace(x[0], x[-1], x.size)
    np.testing.assert_allclose(hm.heights[0], np.interp(xu, x, z) * 1e-3, rtol=1e-12)
    assert hm.metadata["provenance"]["height_unit"] == "line 1 'µm µm'"


def test_label_line_x_microns_is_read():
    # 'X_(microns),y1': x in um; the heights' unit is not stated and is asked for alone
    with pytest.raises(MetadataError) as e:
        read_heightmap(DATA / "csv-1.csv")
    assert str(e.value) == ("height unit could not be read from 'csv-1.csv'; you must "
                            "provide it with --height-unit (m, mm, um, nm)")
    hm = read_heightmap(DATA / "csv-1.csv", ReadOptions(height_unit="um"))
    x, z = _printed_xz("csv-1.csv", 1)
    assert hm.dx == pytest.approx((x[-1] - x[0]) / (x.size - 1) * 1e-3, rel=1e-12)
    np.testing.assert_allclose(hm.heights[0], z * 1e-3, rtol=1e-12)


@pytest.mark.parametrize(("label", "to_mm"), [
    ("microns", 1e-3), ("micron", 1e-3), ("µm", 1e-3), ("um", 1e-3), ("\u03bcm", 1e-3),
    ("nm", 1e-6), ("mm", 1.0), ("m", 1e3)])
def test_label_unit_spellings(tmp_path, label, to_mm):
    p = tmp_path / "scan.csv"
    p.write_text(f"X_({label}),Z_(nm)\n" + "".join(f"{0.5 * i},{i % 3}\n" for i in range(8)),
                 encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ImplausibleMetadataWarning)  # 0.5 nm, 0.5 m steps
        hm = read_heightmap(p)
    assert hm.dx == pytest.approx(0.5 * to_mm, rel=1e-12)
    np.testing.assert_allclose(hm.heights[0], np.arange(8) % 3 * 1e-6)


def test_label_with_unknown_unit_is_refused(tmp_path):
    p = tmp_path / "scan.csv"
    p.write_text("X_(furlong),Z\n0,1\n1,2\n2,3\n")
    with pytest.raises(MetadataError) as e:
        read_heightmap(p)
    assert str(e.value) == ("line 1 'X_(furlong),Z': unknown unit 'furlong': use one of m, "
                            "mm, um (µm, micron, microns), nm")


# --- header-less x, z scans: the advice works ------------------------------------------------

@pytest.mark.parametrize(("name", "unit", "to_mm"), [("opdx-3.txt", "m", 1e3),
                                                      ("xy-4.txt", "mm", 1.0)])
def test_headerless_uniform_scans_read_with_the_flags_the_refusal_names(name, unit, to_mm):
    with pytest.raises(InputFormatError, match="pass --length-unit and --height-unit"):
        read_heightmap(DATA / name)
    r = runner.invoke(app, ["info", str(DATA / name), "--length-unit", unit,
                            "--height-unit", unit, "-f", "json"])
    assert r.exit_code == 0, r.output
    hm = read_heightmap(DATA / name, ReadOptions(length_unit=unit, height_unit=unit))
    x, z = _printed_xz(name, 0)
    assert hm.dx == pytest.approx((x[-1] - x[0]) / (x.size - 1) * to_mm, rel=1e-12)
    np.testing.assert_allclose(hm.heights[0], z * to_mm, rtol=1e-12)


@pytest.mark.parametrize("name", ["nonuniform.asc", "xy-1.txt"])
def test_headerless_nonuniform_scans_name_resample(name):
    with pytest.raises(InputFormatError) as e:
        read_heightmap(DATA / name)
    assert str(e.value) == (
        f"{name!r} has two columns and the first one increases like x: if it is a line "
        f"scan, pass --length-unit, --height-unit and --resample to read it as a line scan "
        f"(its x is not uniform: --resample interpolates it linearly onto uniform x), or add "
        f"the header line '# columns = x [mm], z [um]' (with your units) or use the "
        f"extension .prf; if it really is a height matrix two pixels wide, add "
        f"'# columns = matrix'")
    with pytest.raises(InputFormatError, match=r"scan, pass --resample to read it"):
        read_heightmap(DATA / name, ReadOptions(length_unit="um", height_unit="um"))
    hm = read_heightmap(DATA / name, ReadOptions(length_unit="um", height_unit="um",
                                                 resample=True))
    x, z = _printed_xz(name, 0)
    xu = np.linspace(x[0], x[-1], x.size)
    np.testing.assert_allclose(hm.heights[0], np.interp(xu, x, z) * 1e-3, rtol=1e-12)


def test_partial_read_refuses_implausible_heights_of_the_sections(tmp_path):
    from conftest import write_h5

    z = np.zeros((4, 16))
    z[2, 5] = 30.0  # a 30 mm peak in row 2: the heights are in mm, not um
    p = write_h5(tmp_path / "m.h5", z, attrs={"dx": 0.001, "dy": 0.001, "length_unit": "mm",
                                             "height_unit": "mm"})
    r = _solve(p, "--sections", "0.002", "-o", tmp_path / "r.nc")
    assert r.exit_code == 2
    assert r.output.strip() == (
        "roughcontact: error: 'm.h5': height range 30 mm (unit mm from attribute height_unit of "
        "'/heights') is "
        "implausible for a profilometer (over 10 mm): check the height unit; --height-unit "
        "mm confirms it")
    r = _solve(p, "--sections", "0.002", "--height-unit", "mm", "-o", tmp_path / "r.nc")
    assert r.exit_code == 0, r.output


def test_truncated_tmd_is_one_line(tmp_path):
    _st()
    p = tmp_path / "cut.tmd"
    p.write_bytes((DATA / "tmd-1.tmd").read_bytes()[:2000])
    with pytest.raises(InputFormatError) as e:
        read_heightmap(p)
    assert str(e.value) == (
        "SurfaceTopography cannot read 'cut.tmd': The file ended after 1920 of 360000 bytes "
        "of a data block; it is probably truncated.")


def test_a_header_line_the_matrix_reader_does_not_know_is_named(tmp_path):
    # '# z unit = um' was ignored without a word (reviewer)
    p = tmp_path / "z.csv"
    p.write_text("# z unit = um\n# dx = 1 um\n1 2 3\n4 5 6\n")
    with pytest.raises(MetadataError) as e:
        read_heightmap(p)
    assert str(e.value) == (
        "height unit could not be read from 'z.csv'; you must provide it with --height-unit "
        "(m, mm, um, nm), or header lines such as '# dx = 1 um' and '# height_unit = um' (not "
        "read: '# z unit = um'; the keys are dx, dy, height_unit, units)")
