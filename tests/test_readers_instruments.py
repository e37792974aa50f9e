"""Readers of instrument text exports on synthetic files built here: x, y, z point lists,
Gwyddion headers (decimal comma), h= w= matrices, .hfm, header-less x, z, the
plausibility warnings and the --channel flag through the CLI.

Expected values are the numbers written into each file, converted to mm by hand.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import typer

from roughcli.errors import InputFormatError
from roughcli.io import ImplausibleMetadataWarning, ReadOptions, read_heightmap

UM = ReadOptions(length_unit="um", height_unit="nm")


def _points(path, xs, ys, z, order="xy"):
    lines = []
    pts = [(x, y) for x in xs for y in ys] if order == "xy" else [(x, y) for y in ys for x in xs]
    for x, y in pts:
        lines.append(f"{float(x)!r} {float(y)!r} {float(z(x, y))!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("order", ["xy", "yx"])
def test_xyz_grid_any_order(tmp_path, order):
    xs = 0.5 + 0.25 * np.arange(5)  # um
    ys = 2.0 * np.arange(3)
    p = _points(tmp_path / "p.txt", xs, ys, lambda x, y: 10 * x + y, order)
    hm = read_heightmap(p, UM)
    assert hm.heights.shape == (3, 5)
    assert hm.dx == pytest.approx(0.25e-3) and hm.dy == pytest.approx(2e-3)
    expected = (10 * xs[None, :] + ys[:, None]) * 1e-6  # nm -> mm
    np.testing.assert_allclose(hm.heights, expected)
    assert hm.metadata["reader"] == "xyz"


def test_xyz_rounded_coordinates_within_tolerance(tmp_path):
    xs = np.round(np.arange(6) * 0.1, 12) + 1e-9 * np.array([0, 1, -1, 0, 1, 0]) * 1e-1
    p = _points(tmp_path / "r.txt", xs, [0.0, 0.1, 0.2], lambda x, y: 1.0)
    assert read_heightmap(p, UM).heights.shape == (3, 6)


def test_xyz_scattered_is_refused_in_one_line(tmp_path):
    xs = [0.0, 1.0, 2.5, 3.0]  # not uniform
    p = _points(tmp_path / "s.txt", xs, [0.0, 1.0, 2.0], lambda x, y: 1.0)
    with pytest.raises(InputFormatError, match="scattered x, y, z points.*Rasterize") as e:
        read_heightmap(p, UM)
    assert "\n" not in str(e.value)
    # a missing node is scattered too
    lines = (tmp_path / "s.txt").read_text().splitlines()
    p2 = _points(tmp_path / "m.txt", [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0], lambda x, y: 1.0)
    p2.write_text("\n".join(p2.read_text().splitlines()[:-1]) + "\n")
    with pytest.raises(InputFormatError, match="nodes are missing or repeated"):
        read_heightmap(p2, UM)
    assert lines


def test_three_column_matrix_is_still_a_matrix(tmp_path):
    rng = np.random.default_rng(1)
    z = rng.normal(size=(6, 3))
    p = tmp_path / "m.csv"
    p.write_text("# dx = 1 um\n# height_unit = nm\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in z))
    hm = read_heightmap(p)
    assert hm.metadata["reader"] == "csv"
    np.testing.assert_allclose(hm.heights, z * 1e-6)


def test_gwyddion_german_decimal_comma(tmp_path):
    p = tmp_path / "g.txt"
    p.write_text("# Kanal: Höhe\n# Breite: 12,5 µm\n# Höhe: 3,0 µm\n# Werteinheiten: nm\n"
                 "1 2 3 4 5\n6 7 8 9 10\n11 12 13 14 15\n", encoding="utf-8")
    hm = read_heightmap(p)
    assert hm.dx == pytest.approx(12.5e-3 / 5) and hm.dy == pytest.approx(3.0e-3 / 3)
    np.testing.assert_allclose(hm.heights[2, 4], 15e-6)
    assert hm.metadata["channel"] == "Höhe"
    assert "line 2" in hm.metadata["provenance"]["pixel_size"]


def test_matrix_header_counts_must_match(tmp_path):
    p = tmp_path / "m.txt"
    p.write_text("h=2 w=3\npixel size=1e-6 m\nheight conversion factor (-> m)=1e-9\n1 2 3\n4 5 6\n")
    hm = read_heightmap(p)
    assert hm.dx == pytest.approx(1e-3)
    np.testing.assert_allclose(hm.heights, np.array([[1, 2, 3], [4, 5, 6]]) * 1e-6)
    p.write_text("h=3 w=3\npixel size=1e-6 m\n1 2 3\n4 5 6\n")
    with pytest.raises(InputFormatError, match="h=3 w=3, the matrix has 2 rows"):
        read_heightmap(p, ReadOptions(height_unit="nm"))


def test_hfm_invalid_flag(tmp_path):
    p = tmp_path / "s.hfm"
    p.write_text("X;Y;valid\r\n[mm];[um];[1/0]\r\n0.0;1.0;1\r\n0.5;2.0;0\r\n1.0;3.0;1\r\n")
    hm = read_heightmap(p)
    assert hm.dx == pytest.approx(0.5)
    assert np.isnan(hm.heights[0, 1]) and hm.heights[0, 2] == pytest.approx(3e-3)


def test_headerless_xz_refusal_says_how(tmp_path):
    p = tmp_path / "xz.txt"
    p.write_text("\n".join(f"{0.5 * i!r} {float(np.sin(i))!r}" for i in range(20)) + "\n")
    with pytest.raises(InputFormatError, match="pass --length-unit and --height-unit"):
        read_heightmap(p)
    with pytest.raises(InputFormatError, match=r"scan, pass --height-unit \(the file states"):
        read_heightmap(p, ReadOptions(length_unit="um"))  # names the one still missing
    hm = read_heightmap(p, ReadOptions(length_unit="um", height_unit="nm"))
    assert hm.dx == pytest.approx(0.5e-3)
    np.testing.assert_allclose(hm.heights[0], np.sin(np.arange(20)) * 1e-6)


def test_implausible_pixel_and_height_warn(tmp_path):
    p = tmp_path / "big.txt"
    p.write_text("# Width: 3 m\n# Height: 2 m\n# Value units: nm\n1 2 3\n4 5 6\n")
    with pytest.warns(ImplausibleMetadataWarning, match=r"dx = 1000 mm \(from line 1 '# Width: 3 m'"):
        read_heightmap(p)
    p.write_text("# Width: 3 um\n# Height: 2 um\n# Value units: mm\n1 2 3\n4 5 60\n")
    with pytest.warns(ImplausibleMetadataWarning, match=r"height range 59 mm \(unit mm from line 3"):
        read_heightmap(p)
    p.write_text("# Width: 3 um\n# Height: 2 um\n# Value units: um\n1 2 3\n4 5 6\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_heightmap(p)  # plausible (RMS slope 1): no warning
    p.write_text("# Width: 3 um\n# Height: 2 um\n# Value units: um\n1 2 3\n4 5 60\n")
    with pytest.warns(ImplausibleMetadataWarning, match=r"RMS slope 27.5 along x \(heights in um"):
        read_heightmap(p)  # 55 um over one 1 um pixel


def test_cli_warning_is_one_line(tmp_path, runner):
    from roughcli.cli import app

    p = tmp_path / "big.txt"
    p.write_text("# Width: 3 m\n# Height: 2 m\n# Value units: nm\n1 2 3\n4 5 6\n")
    result = runner.invoke(app, ["info", str(p), "--format", "json"])
    assert result.exit_code == 0, result.output
    assert "roughcontact: warning: 'big.txt': pixel size dx = 1000 mm" in result.output


def test_cli_channel_flag_is_wired():
    from roughcli.cli import app
    from roughcli.config import build_from_options

    solve = next(p for p in typer.main.get_command(app).commands["solve"].params
                 if "--channel" in p.opts)
    assert solve.name == "channel"
    assert build_from_options(channel="Height").input.channel == "Height"
