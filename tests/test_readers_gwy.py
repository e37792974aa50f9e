"""Gwyddion's own .gwy files (reader ``gwy``, gwyfile).

The files are written here with gwyfile's writer (the Gwyddion container format); the
expected heights and spacing are the values written, and SurfaceTopography's GWY
reader (an independent implementation) must agree where it reads the file at all.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from roughcli.cli import app
from roughcli.errors import InputFormatError, MetadataError
from roughcli.io import ReadOptions, read_heightmap

gwyfile = pytest.importorskip("gwyfile", reason="needs the formats extra (gwyfile)")
from gwyfile.objects import GwyContainer, GwyDataField, GwySIUnit  # noqa: E402

runner = CliRunner()
Z = np.random.default_rng(3).normal(size=(16, 20)) * 1e-7  # [m]
XREAL, YREAL = 20 * 1e-7, 16 * 2e-7  # dx = 0.1 um, dy = 0.2 um


def _write(path, channels):
    """channels: [(title or None, values, z unit or None, xy unit or None)]."""
    c = GwyContainer()
    for i, (title, values, zu, xyu) in enumerate(channels):
        units = {}
        if zu is not None:
            units["si_unit_z"] = GwySIUnit(unitstr=zu)
        if xyu is not None:
            units["si_unit_xy"] = GwySIUnit(unitstr=xyu)
        c[f"/{i}/data"] = GwyDataField(values, xreal=XREAL, yreal=YREAL, **units)
        if title is not None:
            c[f"/{i}/data/title"] = title
    c.tofile(str(path))
    return path


def test_two_channels_height_is_read(tmp_path):
    p = _write(tmp_path / "afm.gwy", [("Phase", Z * 3e8, "deg", "m"),
                                      ("Height", Z, "m", "m")])
    hm = read_heightmap(p)
    assert hm.metadata["reader"] == "gwy" and hm.metadata["channel"] == "Height"
    assert hm.metadata["channels"] == ["Phase", "Height"]
    np.testing.assert_array_equal(hm.heights, Z * 1e3)
    assert hm.dx == pytest.approx(1e-4, rel=1e-12) and hm.dy == pytest.approx(2e-4, rel=1e-12)
    st = pytest.importorskip("SurfaceTopography")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = st.open_topography(str(p)).topography()
    assert theirs.unit == "m"
    np.testing.assert_allclose(hm.heights, theirs.heights().T * 1e3)
    assert hm.dx == pytest.approx(theirs.physical_sizes[0] / theirs.nb_grid_pts[0] * 1e3)


def test_no_height_channel_is_one_line(tmp_path):
    p = _write(tmp_path / "phase.gwy", [("Phase", Z, "deg", "m")])
    with pytest.raises(InputFormatError) as e:
        read_heightmap(p)
    assert str(e.value) == ("'phase.gwy' has no height channel (values in a length unit): "
                            "it has 0: Phase [deg]: give --channel NAME or INDEX of the heights")
    r = runner.invoke(app, ["info", str(p)])
    assert r.exit_code == 2 and "Traceback" not in r.output
    with pytest.raises(InputFormatError) as e:
        read_heightmap(p, ReadOptions(channel="0"))
    assert str(e.value) == ("channel 'Phase' of 'phase.gwy' holds values in 'deg', not "
                            "heights: give --channel of a height channel")


def test_missing_units_named_together(tmp_path):
    p = _write(tmp_path / "bare.gwy", [(None, Z, None, None)])
    with pytest.raises(MetadataError) as e:
        read_heightmap(p)
    assert str(e.value) == (
        "height unit and lateral unit could not be read from 'bare.gwy'; you must provide "
        "them with --height-unit (m, mm, um, nm) and --length-unit (m, mm, um, nm)")
    hm = read_heightmap(p, ReadOptions(height_unit="m", length_unit="m"))
    np.testing.assert_array_equal(hm.heights, Z * 1e3)
    assert hm.metadata["channel"] == "channel 0"


def test_not_a_gwyddion_file(tmp_path):
    p = tmp_path / "fake.gwy"
    p.write_bytes(b"GWYPxxxx\x00")  # the magic, then a top object with no content
    with pytest.raises(InputFormatError) as e:
        read_heightmap(p)
    assert str(e.value) == ("gwyfile cannot read 'fake.gwy': unpack requires a buffer of "
                            "4 bytes")
    p.write_bytes(b"hello")
    with pytest.raises(InputFormatError) as e:
        read_heightmap(p)
    assert str(e.value) == ("'fake.gwy' has the extension .gwy but is not a Gwyddion file "
                            "(no GWYP magic)")
