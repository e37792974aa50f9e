"""roughcli.runs.info.describe and `roughcontact info` on maps built here."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import make_x3p, write_csv, write_h5
from typer.testing import CliRunner

import roughcli.cli.info  # noqa: F401  (registers `info` on app)
from roughcli.cli import app
from roughcli.errors import MetadataError
from roughcli.io import ReadOptions
from roughcli.runs.info import describe

NY, NX, DX = 6, 8, 0.002  # mm
A_UM = 0.5


def tilted_checkerboard_um():
    """0.3 um + tilt + a +-0.5 um checkerboard: levelled, Sq = 0.5 um, Ssk = 0, Sku = 1."""
    j, i = np.mgrid[0:NY, 0:NX]
    return 0.3 + 2.0 * i * DX + 1.0 * j * DX + A_UM * (-1.0) ** (i + j)


def h5_map(path, z_um, dx=DX):
    """``z_um`` in ``heights``, stored in chunks of 2 rows (partial reads)."""
    return write_h5(path, z_um, dx=dx, chunks=(2, np.shape(z_um)[1]))


def csv_map(path, z_um):
    return write_csv(path, z_um, dx=f"{DX * 1000!r} um")


def test_checkerboard_values(tmp_path):
    d = describe(h5_map(tmp_path / "c.h5", tilted_checkerboard_um()))
    assert d["shape"] == [NY, NX] and d["format"] == "hdf5"
    assert d["spacing_mm"] == [DX, DX]
    assert d["size_mm"] == pytest.approx([NX * DX, NY * DX])
    assert d["sq_mm"] == pytest.approx(A_UM * 1e-3, rel=1e-9)
    assert d["ssk"] == pytest.approx(0.0, abs=1e-9)
    assert d["sku"] == pytest.approx(1.0, rel=1e-9)
    assert d["highest_peak_mm"] == pytest.approx(5e-4, rel=1e-9)
    assert d["deepest_valley_mm"] == pytest.approx(-5e-4, rel=1e-9)
    assert d["levelling_slope_x"] == pytest.approx(2e-3, rel=1e-9)  # 2 um per mm of x, in mm/mm
    assert d["section_y_range_mm"] == pytest.approx([0.0, (NY - 1) * DX])
    assert d["n_invalid"] == 0 and d["file_units"] == {"heights": "um", "lengths": "mm"}


def test_random_map_matches_an_independent_computation_and_formats_agree(tmp_path):
    rng = np.random.default_rng(3)
    z = rng.standard_normal((NY, NX)) ** 3 * 0.2  # skewed, heavy-tailed
    z[2, 5] = np.nan
    j, i = np.mgrid[0:NY, 0:NX]
    m = np.isfinite(z)
    A = np.column_stack([np.ones(m.sum()), i[m] * DX, j[m] * DX])
    coef = np.linalg.lstsq(A, z[m] * 1e-3, rcond=None)[0]
    r = z[m] * 1e-3 - A @ coef
    sq = np.sqrt(np.mean(r**2))
    d_h5 = describe(h5_map(tmp_path / "r.h5", z))
    d_csv = describe(csv_map(tmp_path / "r.csv", z))
    for d in (d_h5, d_csv):
        assert d["sq_mm"] == pytest.approx(sq, rel=1e-9)
        assert d["ssk"] == pytest.approx(np.mean(r**3) / sq**3, rel=1e-9)
        assert d["sku"] == pytest.approx(np.mean(r**4) / sq**4, rel=1e-9)
        assert d["highest_peak_mm"] == pytest.approx(r.max(), rel=1e-9)
        assert d["deepest_valley_mm"] == pytest.approx(r.min(), rel=1e-9)
        assert d["n_invalid"] == 1 and d["rows_with_invalid"] == 1
        assert d["invalid_fraction"] == pytest.approx(1 / 48)
    k = int(np.argmax(np.where(m, z * 1e-3 - (coef[0] + coef[1] * i * DX + coef[2] * j * DX), -np.inf)))
    # x from the section mid-point (as the result files), y from the first row
    assert d_h5["highest_peak_at_mm"] == pytest.approx([(k % NX - (NX - 1) / 2) * DX, k // NX * DX])


def test_mean_levelling_and_mostly_invalid_rows(tmp_path):
    z = tilted_checkerboard_um()
    z[4, :6] = np.nan  # 6 of 8 invalid
    d = describe(h5_map(tmp_path / "m.h5", z), level="mean")
    assert d["levelling"] == "mean" and d["rows_mostly_invalid"] == 1
    assert d["n_invalid"] == 6


def test_single_profile(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("# columns = x [um], z [nm]\n" + "\n".join(f"{k * 2},{v}" for k, v in
                                                           enumerate([1, -1, 1, -1])) + "\n")
    d = describe(p, level="mean")
    assert d["shape"] == [1, 4] and d["spacing_mm"] == [pytest.approx(0.002), None]
    assert d["sq_mm"] == pytest.approx(1e-6) and d["section_y_range_mm"] == [0.0, 0.0]


def test_describe_needs_metadata(tmp_path):
    p = tmp_path / "n.csv"
    p.write_text("1,2,3\n4,5,6\n")
    with pytest.raises(MetadataError, match="^pixel size and height unit could not be read"):
        describe(p)  # both missing items in one message
    d = describe(p, ReadOptions(pixel_size=0.01, height_unit="nm"), level="none")
    assert d["sq_mm"] == pytest.approx(np.sqrt(np.mean(np.arange(1, 7) ** 2)) * 1e-6)


def test_cli_table_and_json(tmp_path):
    p = h5_map(tmp_path / "c.h5", tilted_checkerboard_um())
    runner = CliRunner()
    res = runner.invoke(app, ["info", str(p)])
    assert res.exit_code == 0, res.output
    assert res.stdout == ""  # the human table goes to stderr, like every command's
    assert "c.h5 (hdf5)" in res.stderr and "Sq" in res.stderr and "500 nm" in res.stderr  # 5e-4 mm, in nm
    assert "6 x 8" in res.stderr
    for args in (["--format", "json"], ["--json"]):  # --json: the old, hidden spelling
        res = runner.invoke(app, ["info", str(p), *args])
        assert res.exit_code == 0
        d = json.loads(res.stdout)
        assert d["sq_mm"] == pytest.approx(5e-4) and d["sku"] == pytest.approx(1.0)
    res = runner.invoke(app, ["info", str(p), "--format", "csv"])
    assert res.exit_code == 0
    rows = dict(line.split(",", 1) for line in res.stdout.splitlines()[1:])
    assert float(rows["sq_mm"]) == pytest.approx(5e-4) and rows["shape"] == "6 8"


def test_cli_errors_are_one_line(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["info", str(tmp_path / "missing.h5")])
    assert res.exit_code == 2
    assert "roughcontact: error: input file" in res.stderr and "does not exist" in res.stderr
    p = tmp_path / "n.csv"
    p.write_text("1,2,3\n4,5,6\n")
    res = runner.invoke(app, ["info", str(p), "--height-unit", "um"])
    assert res.exit_code == 2 and "you must provide it with --pixel-size" in res.stderr
    res = runner.invoke(app, ["info", str(p), "--height-unit", "um", "--pixel-size", "0.01",
                              "--format", "json"])
    assert res.exit_code == 0 and json.loads(res.stdout)["shape"] == [2, 3]


def test_cli_prints_checksum_warning(tmp_path):

    p = make_x3p(tmp_path / "b.x3p", np.arange(12.0).reshape(3, 4) * 1e-6, bad_md5=True)
    res = CliRunner().invoke(app, ["info", str(p), "--format", "json"])
    assert res.exit_code == 0
    assert "roughcontact: warning:" in res.stderr and "MD5 checksum" in res.stderr
    assert json.loads(res.stdout)["metadata"]["md5_data"] == "mismatch"


def test_file_names_are_not_read_as_markup(tmp_path):
    from conftest import stderr_of

    z = np.random.default_rng(1).normal(0.0, 0.5, (4, 8))
    p = write_csv(tmp_path / "[red]x:100:a.csv", z)
    res = CliRunner().invoke(app, ["info", str(p)])
    assert res.exit_code == 0, stderr_of(res)
    assert "[red]x:100:a.csv (csv)" in stderr_of(res)
