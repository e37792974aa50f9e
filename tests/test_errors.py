"""Bad input fails before any work: exit 2, one line naming the problem and the fix, no
traceback, no output file (issue 7, item 1), and output safety (item 4).

Every case runs through the CLI in process (``typer.testing.CliRunner``); the library-level
tests below check each error class with ``pytest.raises(..., match=...)``.
"""

from __future__ import annotations

import errno
import math
import os
import re

import numpy as np
import pytest
from conftest import CONFIGS, SMALL_DX_MM, small_heights_um, stderr_of, unwrap, write_csv, write_h5
from conftest import SAMPLE_DATA as SAMPLE

from roughcli import errors
from roughcli.config import build_config, load_config_file
from roughcli.errors import (
    ConfigError,
    InputFileError,
    InputFormatError,
    KernelNotPositiveDefiniteError,
    MetadataError,
    OutputError,
    ParameterError,
    RoughContactError,
    SectionError,
)
from roughcli.io import ReadOptions, read_heightmap
from roughcli.surface.sections import SectionChoice, choose_rows, parse_positions

# --- builders: each makes its input in `tmp` and returns the CLI arguments -------------


def _csv(tmp, name="map.csv", z=None, **kw):
    return write_csv(tmp / name, small_heights_um() if z is None else z, **kw)


def _h5(tmp, name="map.h5", datasets=None, **kw):
    return write_h5(tmp / name, {"heights": small_heights_um()} if datasets is None else datasets,
                    **kw)


def b_missing(tmp):
    return ["solve", tmp / "nope.h5", "--sections", "0"]


def b_folder(tmp):
    (tmp / "adir").mkdir()
    return ["solve", tmp / "adir", "--sections", "0"]


def b_empty(tmp):
    (tmp / "empty.csv").write_bytes(b"")
    return ["solve", tmp / "empty.csv", "--sections", "0"]


def b_binary_csv(tmp):
    rng = np.random.default_rng(1)
    (tmp / "garbage.csv").write_bytes(bytes(rng.integers(0, 256, 2000, dtype=np.uint8)) + b"\x00")
    return ["solve", tmp / "garbage.csv", "--sections", "0"]


def b_latin1_csv(tmp):  # binary-ish bytes without NUL: not UTF-8
    (tmp / "latin.csv").write_bytes(b"1,2,3\n4,5,\xff\xfe\n")
    return ["solve", tmp / "latin.csv", "--sections", "0"]


def b_hdf5_ext_not_hdf5(tmp):
    (tmp / "fake.h5").write_text("1,2,3\n4,5,6\n")
    return ["solve", tmp / "fake.h5", "--sections", "0"]


def b_unknown_ext(tmp):
    (tmp / "map.abc").write_text("1,2,3\n4,5,6\n")
    return ["solve", tmp / "map.abc", "--sections", "0"]


def b_text_cells(tmp):
    path = _csv(tmp, "text.csv", z=np.zeros((3, 4)))
    lines = path.read_text().splitlines()
    lines[4] = "0.1,0.2,abc,0.4"  # 2 header lines, then data line 3 is file line 5
    path.write_text("\n".join(lines) + "\n")
    return ["solve", path, "--sections", "0"]


def b_ragged(tmp):
    path = _csv(tmp, "ragged.csv", z=np.zeros((3, 4)))
    lines = path.read_text().splitlines()
    lines[4] = "0.1,0.2"  # 2 header lines, then data line 3 is file line 5
    path.write_text("\n".join(lines) + "\n")
    return ["solve", path, "--sections", "0"]


def b_one_by_one(tmp):
    return ["solve", _csv(tmp, "one.csv", z=[[1.5]]), "--sections", "0"]


def b_inf_csv(tmp):
    z = small_heights_um()
    z[3, 7] = np.inf
    return ["solve", _csv(tmp, "inf.csv", z=z), "--sections", "0.03"]


def b_inf_csv_other_row(tmp):
    z = small_heights_um()
    z[5, 7] = -np.inf
    return ["solve", _csv(tmp, "inf.csv", z=z), "--sections", "0"]


def b_inf_h5(tmp):
    z = small_heights_um()
    z[3, 7] = np.inf
    return ["solve", _h5(tmp, "inf.h5", {"heights": z}), "--sections", "0.03"]


def b_inf_h5_other_row(tmp):
    z = small_heights_um()
    z[5, 7] = np.inf
    return ["solve", _h5(tmp, "inf.h5", {"heights": z}), "--sections", "0"]


def b_nan_section_csv(tmp):
    z = small_heights_um()
    z[2, [3, 9]] = np.nan
    return ["solve", _csv(tmp, "nan.csv", z=z), "--sections", "0.02", "--missing", "error"]


def b_nan_section_h5(tmp):
    z = small_heights_um()
    z[2, [3, 9]] = np.nan
    return ["solve", _h5(tmp, "nan.h5", {"heights": z}), "--sections", "0.02", "--missing",
            "error"]


def b_nan_areal_csv(tmp):
    z = small_heights_um()
    z[2, [3, 9]] = np.nan
    return ["solve", _csv(tmp, "nan.csv", z=z), "--areal", "--mean-pressure", "10",
            "--missing", "error"]


def b_every_zero_over_an_existing_output(tmp):
    (tmp / "old.nc").write_bytes(b"kept")  # the refusal of --every 0 comes first
    return ["solve", _csv(tmp, "m.csv"), "--every", "0", "-o", str(tmp / "old.nc")]


def b_nan_row_csv(tmp):
    z = small_heights_um()
    z[2, :] = np.nan  # the whole chosen row
    return ["solve", _csv(tmp, "nan.csv", z=z), "--sections", "0.02", "--missing", "error"]


def b_h5_no_2d(tmp):
    return ["solve", _h5(tmp, "flat.h5", {"x": np.arange(5.0), "cube": np.zeros((2, 3, 4))}),
            "--sections", "0"]


def b_h5_several_2d(tmp):
    z = small_heights_um()
    return ["solve", _h5(tmp, "two.h5", {"a": z, "b": z}), "--sections", "0"]


def b_h5_dataset_missing(tmp):
    return ["solve", _h5(tmp), "--dataset", "topo", "--sections", "0"]


def b_pixel_zero(tmp):
    return ["solve", _csv(tmp, dx=None), "--pixel-size", "0", "--sections", "0"]


def b_pixel_negative(tmp):
    return ["solve", _csv(tmp, dx=None), "--pixel-size", "-0.01", "--sections", "0"]


def b_file_dx_zero(tmp):
    return ["solve", _h5(tmp, attrs={"dx": 0.0, "dy": 0.0, "length_unit": "mm",
                                     "height_unit": "um"}), "--sections", "0"]


def b_modulus1_zero(tmp):
    return ["solve", _csv(tmp), "--modulus1", "0", "--sections", "0"]


def b_modulus2_negative(tmp):
    return ["solve", _csv(tmp), "--modulus2", "-210e9", "--sections", "0"]


def b_poisson_above_half(tmp):
    return ["solve", _csv(tmp), "--poisson1", "0.6", "--sections", "0"]


def b_poisson_minus_one(tmp):
    return ["solve", _csv(tmp), "--poisson2", "-1", "--sections", "0"]


def b_poisson_big(tmp):
    return ["solve", _csv(tmp), "--poisson1", "0.7", "--sections", "0"]


def b_radius_zero(tmp):
    return ["solve", _csv(tmp), "--radius1", "0", "--sections", "0"]


def b_radius_negative(tmp):
    return ["solve", _csv(tmp), "--radius2", "-20", "--sections", "0"]


def b_section_outside(tmp):
    return ["solve", _csv(tmp), "--sections", "0,0.5"]


def b_section_negative(tmp):
    return ["solve", _csv(tmp), "--sections", "-0.02"]


def b_section_not_number(tmp):
    return ["solve", _csv(tmp), "--sections", "0,abc"]


def b_duplicate_sections(tmp):
    return ["solve", _csv(tmp), "--sections", "0.02,0.021"]


def b_sections_and_all(tmp):
    return ["solve", _csv(tmp), "--sections", "0", "--all-sections"]


def b_unknown_config_key(tmp):
    (tmp / "run.toml").write_text("[body1]\nmodulu = 210e9\n")
    return ["solve", _csv(tmp), "--config", tmp / "run.toml", "--sections", "0"]


def b_unknown_config_section(tmp):
    (tmp / "run.toml").write_text("[bdy1]\nmodulus = 210e9\n")
    return ["solve", _csv(tmp), "--config", tmp / "run.toml", "--sections", "0"]


def b_config_bad_toml(tmp):
    (tmp / "run.toml").write_text("[body1\nmodulus = 210e9\n")
    return ["solve", _csv(tmp), "--config", tmp / "run.toml", "--sections", "0"]


def b_config_bad_type(tmp):
    (tmp / "run.toml").write_text('[body1]\nmodulus = "steel"\n')
    return ["solve", _csv(tmp), "--config", tmp / "run.toml", "--sections", "0"]


def b_config_both_g0_load(tmp):
    (tmp / "run.toml").write_text("[loading]\ng0 = 1e-4\nload = 30.0\n")
    return ["solve", _csv(tmp), "--config", tmp / "run.toml", "--sections", "0"]


def b_g0_and_load(tmp):
    return ["solve", _csv(tmp), "--g0", "1e-4", "--load", "30", "--sections", "0"]


def b_pixel_conflict(tmp):
    return ["solve", _csv(tmp), "--pixel-size", "0.02", "--sections", "0"]


def b_pixel_conflict_h5(tmp):
    return ["solve", _h5(tmp), "--pixel-size", "0.002", "--sections", "0"]


def b_height_unit_conflict(tmp):
    return ["solve", _h5(tmp), "--height-unit", "nm", "--sections", "0"]


def b_missing_pixel_csv(tmp):
    return ["solve", _csv(tmp, dx=None), "--sections", "0"]


def b_missing_pixel_h5(tmp):
    return ["solve", _h5(tmp, attrs={"height_unit": "um"}), "--sections", "0"]


def b_missing_unit_csv(tmp):
    return ["solve", _csv(tmp, height_unit=None), "--sections", "0"]


def b_missing_unit_h5(tmp):
    return ["solve", _h5(tmp, attrs={"dx": 0.01, "dy": 0.01, "length_unit": "mm"}),
            "--sections", "0"]


def b_unknown_unit(tmp):
    return ["solve", _csv(tmp, height_unit=None), "--height-unit", "furlong", "--sections", "0"]


def b_long_displacement(tmp, workers="1"):
    # 5 rows x 500 points at 10 um: L = 5 mm >= 4 l with l = 1 mm (SPEC Sec. 4)
    rng = np.random.default_rng(3)
    z = 0.3 * rng.standard_normal((5, 500))
    return ["solve", _csv(tmp, "long.csv", z=z), "--all-sections", "--g0", "1e-4",
            "--workers", workers]


def b_long_displacement_pool(tmp):
    return b_long_displacement(tmp, workers="2")


NAME = r"'[^']*{}'"  # a quoted path ending in the file name
NAN_MESSAGE = (r"section y = 0\.02 mm \(row 2\) has 2 invalid points \(longest run 1\): use "
               r"--missing interpolate or --missing drop, or choose other sections")

CASES = {
    # id: (builder, regex of the message after "roughcontact: error: ")
    "missing file": (b_missing, r"input file " + NAME.format(r"nope\.h5")
                     + r" does not exist: check the path"),
    "folder": (b_folder, r"input " + NAME.format("adir") + r" is a folder: give a height-map file"),
    "empty file": (b_empty, r"input file " + NAME.format(r"empty\.csv") + r" is empty.*"),
    "binary garbage as csv": (b_binary_csv, r"'garbage\.csv' is binary, not a text (file|matrix) "
                              r"of heights: check the file or its extension; roughcontact "
                              r"reads text tables of numbers .*"),
    "not utf-8 csv": (b_latin1_csv, r"'latin\.csv' is not a text file of heights \(not "
                      r"UTF-8\): save a height table as UTF-8, or check the file; roughcontact "
                      r"reads .*"),
    "h5 extension, not hdf5": (b_hdf5_ext_not_hdf5,
                               r"'fake\.h5' has an HDF5 extension but is not an HDF5 file.*"),
    "unknown extension": (b_unknown_ext, r"unknown file type '\.abc' for 'map\.abc': supported "
                          r"are .*\.csv.*\.h5.*"),
    "text cells": (b_text_cells, r"'text\.csv' line 5: 'abc' is not a number.*"),
    "ragged rows": (b_ragged, r"'ragged\.csv' line 5: 2 values where the first row has 4 "
                    r"\(ragged rows\)"),
    "1 x 1 map": (b_one_by_one, r"'one\.csv' holds a single value: a profile needs at least 2 "
                  r"points"),
    "inf in csv section": (b_inf_csv, r"'inf\.csv' line 6: inf is not a finite height "
                           r"\(Inf heights\): write nan for a missing point"),
    "inf in csv, other row": (b_inf_csv_other_row, r"'inf\.csv' line 8: -inf is not a finite "
                              r"height \(Inf heights\): write nan for a missing point"),
    "inf in h5 section": (b_inf_h5, r"dataset '/heights' in 'inf\.h5' has Inf heights \(first "
                          r"in row 3\): replace them by NaN for missing points"),
    "inf in h5, other row": (b_inf_h5_other_row, r"dataset '/heights' in 'inf\.h5' has Inf "
                             r"heights \(first in row 5\): replace them by NaN for missing "
                             r"points"),
    # NaN points are missing points: interpolated by default (--missing interpolate), an
    # error before any solve with --missing error
    "nan in chosen section (csv)": (b_nan_section_csv, NAN_MESSAGE),
    "nan in chosen section (h5)": (b_nan_section_h5, NAN_MESSAGE),
    "nan in the map, areal": (b_nan_areal_csv, r"the areal mode solves the whole map, but "
                              r"section y = 0\.02 mm \(row 2\) has 2 invalid points \(longest "
                              r"run 1\) \(--missing error\): use --missing interpolate to fill "
                              r"the map's invalid points, or crop the map$"),
    "--every 0 before the existing output": (b_every_zero_over_an_existing_output,
                                             r"--every = 0 must be a positive number of "
                                             r"rows$"),
    "chosen section all nan": (b_nan_row_csv, r"section y = 0\.02 mm \(row 2\) has no valid "
                               r"point: use --missing interpolate or --missing drop, or "
                               r"choose other sections"),
    "hdf5 without 2-D dataset": (b_h5_no_2d, r"'flat\.h5' has no 2-D dataset: it must hold a "
                                 r"height map"),
    "hdf5 with several 2-D datasets": (b_h5_several_2d, r"'two\.h5' has several 2-D datasets "
                                       r"\(a, b\): choose one with --dataset"),
    "hdf5 dataset not found": (b_h5_dataset_missing, r"dataset 'topo' not found in 'map\.h5'.*"),
    "zero pixel size": (b_pixel_zero, r"--pixel-size = 0\.0 mm must be a positive length.*"),
    "negative pixel size": (b_pixel_negative, r"--pixel-size = -0\.01 mm must be a positive "
                            r"length.*"),
    "zero dx in file": (b_file_dx_zero, r"pixel size dx = 0\.0 mm in 'map\.h5' is not positive.*"),
    "E1 = 0": (b_modulus1_zero, r"--modulus1 = 0\.0 Pa is not a positive Young's modulus "
               r"\(give it in Pa, e\.g\. 210e9 for steel\)"),
    "E2 < 0": (b_modulus2_negative, r"--modulus2 = -210000000000\.0 Pa is not a positive "
               r"Young's modulus \(give it in Pa, e\.g\. 210e9 for steel\)"),
    "nu = 0.6": (b_poisson_above_half, r"--poisson1 = 0\.6 is outside \(-1, 0\.5\]: give "
                                       r"Poisson.s ratio, e\.g\. 0\.3 for steel, 0\.5 for rubber"),
    "nu = -1": (b_poisson_minus_one, r"--poisson2 = -1\.0 is outside \(-1, 0\.5\].*"),
    "nu = 0.7": (b_poisson_big, r"--poisson1 = 0\.7 is outside \(-1, 0\.5\].*"),
    "R = 0": (b_radius_zero, r"--radius1 = 0\.0 mm must be positive \(inf for a flat body\)"),
    "R < 0": (b_radius_negative, r"--radius2 = -20\.0 mm must be positive \(inf for a flat "
              r"body\)"),
    "section outside the map": (b_section_outside, r"--sections: section y = 0\.5 mm is outside the map: "
                                r"valid positions are 0 to 0\.07 mm"),
    "negative section": (b_section_negative, r"--sections: section y = -0\.02 mm is outside the map: valid "
                         r"positions are 0 to 0\.07 mm"),
    "section not a number": (b_section_not_number, r"--sections '0,abc': 'abc' is not a number; "
                             r"give positions in mm, e\.g\. 0,0\.2,0\.4"),
    "duplicate sections": (b_duplicate_sections, r"--sections has duplicates: 0\.021 mm fall on "
                           r"a row already chosen; remove them"),
    "two section modes": (b_sections_and_all, r"give only one of --sections, --every and "
                          r"--all-sections"),
    "unknown config key": (b_unknown_config_key, r"config 'run\.toml': unknown key 'modulu' in "
                           r"\[body1\]; did you mean 'modulus'\?"),
    "unknown config section": (b_unknown_config_section, r"config 'run\.toml': unknown section "
                               r"\[bdy1\]; did you mean \[body1\]\?"),
    "config not TOML": (b_config_bad_toml, r"config 'run\.toml' is not valid TOML: .*"),
    "config bad type": (b_config_bad_type, r"config 'run\.toml': `body1\.modulus` must be a "
                        r"number in Pa, got 'steel'"),
    "config sets g0 and load": (b_config_both_g0_load, r"the config sets both loading\.g0 and "
                                r"loading\.load: keep one of them"),
    "--g0 and --load": (b_g0_and_load, r"give only one of --g0 \(mm\) and --load \(N/mm\)"),
    "--pixel-size vs file dx (csv)": (b_pixel_conflict, r"--pixel-size 0\.02 mm conflicts with "
                                      r"the file's dx = 0\.01 mm: drop --pixel-size or fix the "
                                      r"file"),
    "--pixel-size vs file dx (h5)": (b_pixel_conflict_h5, r"--pixel-size 0\.002 mm conflicts "
                                     r"with the file's dx = 0\.01 mm: drop --pixel-size or fix "
                                     r"the file"),
    "--height-unit vs file": (b_height_unit_conflict, r"--height-unit nm conflicts with the "
                              r"file's height unit um: drop --height-unit or fix the file"),
    "no pixel size (csv)": (b_missing_pixel_csv, r"pixel size could not be read from 'map\.csv'; "
                            r"you must provide it with --pixel-size \(mm\), or header lines "
                            r"such as '# dx = 1 um' and '# height_unit = um'"),
    "no pixel size (h5)": (b_missing_pixel_h5, r"pixel size could not be read from 'map\.h5'; "
                           r"you must provide it with --pixel-size \(mm\)"),
    "no height unit (csv)": (b_missing_unit_csv, r"height unit could not be read from "
                             r"'map\.csv'; you must provide it with --height-unit "
                             r"\(m, mm, um, nm\), or header lines such as '# dx = 1 um' and "
                             r"'# height_unit = um'"),
    "no height unit (h5)": (b_missing_unit_h5, r"height unit could not be read from 'map\.h5'; "
                            r"you must provide it with --height-unit \(m, mm, um, nm\)"),
    "unknown height unit": (b_unknown_unit, r"unknown --height-unit 'furlong': use one of m, mm, "
                            r"um \(or µm\), nm"),
    "displacement control, L >= 4 mm": (
        b_long_displacement, r"section length 5 mm is >= 4 x reference length \(1 mm\): the "
        r"influence matrix is not positive definite and the displacement-controlled problem is "
        r"not convex; use --load \(load control\) or --reference-length larger than 1\.25 mm"),
    "displacement control, L >= 4 mm, 2 workers": (
        b_long_displacement_pool, r"section length 5 mm is >= 4 x reference length \(1 mm\): "
        r"the influence matrix is not positive definite.*"),
}


def _snapshot(folder):
    return {p.name for p in folder.iterdir()}




@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_exits_2_with_one_line(case, cli, tmp_path):
    builder, pattern = CASES[case]
    args = builder(tmp_path)
    before = _snapshot(tmp_path)
    result = cli(*args)
    err = stderr_of(result)
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert "Traceback" not in result.output
    assert cli.new_files(before) == set(), "no output (or temp) file may be created"
    assert_one_error_line(err, pattern)


def assert_one_error_line(err: str, pattern: str):
    """``err`` is ``roughcontact: error: <pattern>`` on one line.

    The content is checked on the text with rich's wrapping undone, then the line count
    on the raw text, so a message that rich wrapped fails the second assertion.
    """
    unwrapped = unwrap(err)
    assert re.fullmatch(r"roughcontact: error: " + pattern + r"\n", unwrapped), err
    assert err.count("\n") == 1, err


def test_debug_shows_the_traceback(cli, tmp_path, capfd):
    result = cli(*b_h5_several_2d(tmp_path), "--debug")
    assert result.exit_code == 2
    captured = capfd.readouterr()
    assert "Traceback" in result.output + captured.err
    assert "InputFormatError" in result.output + captured.err


def test_bad_input_fails_before_any_solve(cli, tmp_path, monkeypatch):
    """Sections outside the map are refused before the first section is solved."""
    import roughcli.runs.pipeline as pipeline

    calls = []
    monkeypatch.setattr(pipeline, "_solve_one", lambda *a, **k: calls.append(a))
    result = cli("solve", _csv(tmp_path), "--sections", "0,0.02,9")
    assert result.exit_code == 2
    assert calls == []


# --- output safety (item 4) --------------------------------------------------------------


def test_existing_output_is_refused_and_unchanged(cli, tmp_path):
    src = _csv(tmp_path)
    out = tmp_path / "result.nc"
    out.write_bytes(b"precious bytes \x00\x01")
    before = _snapshot(tmp_path)
    result = cli("solve", src, "--sections", "0", "--g0", "0", "-o", out)
    assert result.exit_code == 2
    assert out.read_bytes() == b"precious bytes \x00\x01"
    assert _snapshot(tmp_path) == before
    assert_one_error_line(stderr_of(result),
                          r"output '.*result\.nc' exists: pass --overwrite to replace it")


def test_overwrite_replaces(cli, tmp_path):
    import xarray as xr

    src = _csv(tmp_path)
    out = tmp_path / "result.nc"
    out.write_bytes(b"old")
    result = cli("solve", src, "--sections", "0,0.03", "--g0", "0", "-o", out, "--overwrite",
                 "-q")
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds.sizes["section"] == 2
        assert np.all(ds["force"].values > 0)
    assert not list(tmp_path.glob("*.part"))


def test_output_folder_missing(cli, tmp_path):
    result = cli("solve", _csv(tmp_path), "--sections", "0", "-o", tmp_path / "no" / "r.nc")
    assert result.exit_code == 2
    assert_one_error_line(stderr_of(result),
                          r"output folder '.*no' does not exist: create it first")


def test_output_is_a_folder(cli, tmp_path):
    (tmp_path / "out.nc").mkdir()
    result = cli("solve", _csv(tmp_path), "--sections", "0", "-o", tmp_path / "out.nc")
    assert result.exit_code == 2
    assert "is a folder: give a file path ending in .nc" in stderr_of(result)


def test_output_is_a_dangling_symlink(cli, tmp_path):
    # was refused only after the solve, as "created or changed by another program"
    (tmp_path / "link.nc").symlink_to("/nonexistent/t.nc")
    result = cli("solve", _csv(tmp_path), "--sections", "0", "-o", "link.nc")
    assert result.exit_code == 2
    assert stderr_of(result).strip() == (
        "roughcontact: error: output 'link.nc' is a symbolic link to a missing file "
        "('/nonexistent/t.nc'): remove the link, or give its target or another path with -o")
    assert (tmp_path / "link.nc").is_symlink()


def _enospc_to_netcdf(monkeypatch):
    """The disk fills while the variables are written (the HDF5 file already exists)."""
    import xarray as xr

    def fake(self, store, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(getattr(store.ds, "filename", "<buffer>")))

    monkeypatch.setattr(xr.Dataset, "dump_to_store", fake)


def test_full_disk_gives_clear_error_and_no_partial_file(cli, tmp_path, monkeypatch):
    src = _csv(tmp_path)
    _enospc_to_netcdf(monkeypatch)
    before = _snapshot(tmp_path)
    result = cli("solve", src, "--sections", "0", "--g0", "0", "-o", tmp_path / "r.nc")
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    assert _snapshot(tmp_path) == before  # neither r.nc nor a .part file
    assert_one_error_line(stderr_of(result), r"no space left on the device to write '.*r\.nc': "
                                             r"free space or choose another folder with -o")


def test_full_disk_keeps_existing_file_with_overwrite(cli, tmp_path, monkeypatch):
    src = _csv(tmp_path)
    out = tmp_path / "r.nc"
    out.write_bytes(b"previous result")
    _enospc_to_netcdf(monkeypatch)
    result = cli("solve", src, "--sections", "0", "--g0", "0", "-o", out, "--overwrite")
    assert result.exit_code == 2
    assert out.read_bytes() == b"previous result"
    assert not list(tmp_path.glob("*.part"))


def test_write_netcdf_library(tmp_path, monkeypatch):
    import xarray as xr

    from roughcli.io.output import check_output_path, write_netcdf

    ds = xr.Dataset({"force": ("section", np.array([1.0, 2.0]))})
    out = write_netcdf(ds, tmp_path / "a.nc")
    with xr.open_dataset(out, engine="h5netcdf") as back:
        np.testing.assert_array_equal(back["force"].values, [1.0, 2.0])
    with pytest.raises(OutputError, match=r"'.*a\.nc' exists: pass --overwrite to replace it"):
        write_netcdf(ds, out)
    with pytest.raises(OutputError, match=r"-o - is not supported: NetCDF is binary"):
        check_output_path("-", False)
    with pytest.raises(OSError):  # OutputError is an OSError too
        check_output_path(tmp_path, False)
    import roughcli.io.output as output_mod

    with monkeypatch.context() as m:  # a read-only folder (root writes anywhere: simulated)
        m.setattr(output_mod.os, "access", lambda path, mode: mode != os.W_OK)
        with pytest.raises(OutputError, match=r"^output folder '.*' is not writable: choose "
                                              r"another folder with -o, or change its "
                                              r"permissions$"):
            check_output_path(tmp_path / "c.nc", False)
    _enospc_to_netcdf(monkeypatch)
    with pytest.raises(OutputError, match=r"no space left on the device to write"):
        write_netcdf(ds, tmp_path / "b.nc")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.nc"]


def test_write_netcdf_other_oserror_and_interrupt(tmp_path, monkeypatch):
    import xarray as xr

    from roughcli.io.output import write_netcdf

    ds = xr.Dataset({"force": ("section", np.array([1.0]))})

    def denied(self, store, *a, **k):
        raise OSError(errno.EACCES, "Permission denied", str(getattr(store.ds, "filename", "<buffer>")))

    monkeypatch.setattr(xr.Dataset, "dump_to_store", denied)
    with pytest.raises(OutputError, match=r"cannot write '.*c\.nc': Permission denied"):
        write_netcdf(ds, tmp_path / "c.nc")

    def interrupted(self, store, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(xr.Dataset, "dump_to_store", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_netcdf(ds, tmp_path / "d.nc")
    assert list(tmp_path.iterdir()) == []


# --- library level: every error class, with its message ---------------------------------


def test_every_error_inherits_its_builtin():
    assert issubclass(InputFileError, FileNotFoundError)
    for cls in (InputFormatError, MetadataError, ParameterError, SectionError, ConfigError,
                KernelNotPositiveDefiniteError):
        assert issubclass(cls, ValueError)
    assert issubclass(OutputError, OSError)
    assert issubclass(errors.SolverError, RuntimeError)
    assert issubclass(errors.MissingDependencyError, ImportError)
    for name in errors.__all__:
        cls = getattr(errors, name)
        assert issubclass(cls, RoughContactError)
        assert cls.exit_code == 2


OPTS = ReadOptions()


@pytest.mark.parametrize(
    "builder, options, cls, pattern",
    [
        (b_missing, OPTS, InputFileError, r"nope\.h5' does not exist"),
        (b_folder, OPTS, InputFileError, r"is a folder"),
        (b_empty, OPTS, InputFormatError, r"is empty"),
        (b_binary_csv, OPTS, InputFormatError, r"is binary"),
        (b_latin1_csv, OPTS, InputFormatError, r"not UTF-8"),
        (b_hdf5_ext_not_hdf5, OPTS, InputFormatError, r"HDF5 extension but is not an HDF5"),
        (b_unknown_ext, OPTS, InputFormatError, r"unknown file type '\.abc'"),
        (b_text_cells, OPTS, InputFormatError, r"'abc' is not a number"),
        (b_ragged, OPTS, InputFormatError, r"ragged rows"),
        (b_one_by_one, OPTS, InputFormatError, r"holds a single value"),
        (b_inf_csv, OPTS, InputFormatError, r"inf is not a finite height \(Inf heights\)"),
        (b_inf_csv_other_row, OPTS, InputFormatError, r"-inf is not a finite height"),
        (b_inf_h5, OPTS, InputFormatError, r"has Inf heights \(first in row 3\)"),
        (b_inf_h5_other_row, OPTS, InputFormatError, r"has Inf heights \(first in row 5\)"),
        (b_h5_no_2d, OPTS, InputFormatError, r"has no 2-D dataset"),
        (b_h5_several_2d, OPTS, InputFormatError, r"several 2-D datasets \(a, b\)"),
        (b_h5_dataset_missing, ReadOptions(dataset="topo"), InputFormatError,
         r"dataset 'topo' not found"),
        (b_missing_pixel_csv, OPTS, MetadataError, r"you must provide it with --pixel-size"),
        (b_missing_pixel_h5, OPTS, MetadataError, r"you must provide it with --pixel-size"),
        (b_missing_unit_csv, OPTS, MetadataError, r"you must provide it with --height-unit"),
        (b_missing_unit_h5, OPTS, MetadataError, r"you must provide it with --height-unit"),
        (b_pixel_conflict, ReadOptions(pixel_size=0.02), MetadataError,
         r"conflicts with the file's dx"),
        (b_height_unit_conflict, ReadOptions(height_unit="nm"), MetadataError,
         r"conflicts with the file's height unit"),
        (b_missing_pixel_csv, ReadOptions(pixel_size=0.0), MetadataError,
         r"--pixel-size must be a positive length in mm, got 0\.0"),
        (b_file_dx_zero, OPTS, MetadataError, r"pixel size dx = 0\.0 mm"),
        (b_unknown_unit, ReadOptions(height_unit="furlong"), MetadataError,
         r"unknown --height-unit 'furlong'"),
    ],
)
def test_reader_errors(builder, options, cls, pattern, tmp_path):
    args = builder(tmp_path)
    with pytest.raises(cls, match=pattern):
        read_heightmap(args[1], options)


def test_reader_metadata_errors_in_files(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("# dx = 10\n# height_unit = um\n1.5,2\n3,4\n")
    with pytest.raises(MetadataError, match=r"header dx = 10 in 'm\.csv' has no unit: write e\.g\. "
                                            r"'# dx = 10 um'"):
        read_heightmap(path)
    path.write_text("# dx = ten um\n# height_unit = um\n1.5,2\n3,4\n")
    with pytest.raises(MetadataError, match=r"header dx = 'ten' in 'm\.csv' is not a number"):
        read_heightmap(path)
    path.write_text("# dx = 10 um\n# height_unit = parsec\n1.5,2\n3,4\n")
    with pytest.raises(MetadataError, match=r"unknown height unit in 'm\.csv' 'parsec'"):
        read_heightmap(path)
    path.write_text("# only comments\n\n")
    with pytest.raises(InputFormatError, match=r"'m\.csv' has no data lines"):
        read_heightmap(path)
    h5 = _h5(tmp_path, "s.h5", {"heights": np.array([["a", "b"], ["c", "d"]], dtype="S1")})
    with pytest.raises(InputFormatError, match=r"dataset '/heights' in 's\.h5' is not numeric"):
        read_heightmap(h5)
    h5 = _h5(tmp_path, "nolen.h5", attrs={"dx": 0.01, "height_unit": "um"})
    with pytest.raises(MetadataError, match=r"has dx/dy but no length_unit attribute"):
        read_heightmap(h5)


def test_hdf5_coordinate_errors(tmp_path):
    import h5py

    path = tmp_path / "c.h5"
    with h5py.File(path, "w") as f:
        d = f.create_dataset("heights", data=np.zeros((3, 4)))
        d.attrs["height_unit"] = "um"
        f.create_dataset("x", data=np.array([0.0, 1.0, 3.0, 4.0]))
        f["x"].attrs["units"] = "um"
    with pytest.raises(InputFormatError, match=r"coordinate 'x' is not uniformly spaced"):
        read_heightmap(path)
    with h5py.File(path, "a") as f:
        del f["x"]
        f.create_dataset("x", data=np.arange(4.0))
    with pytest.raises(MetadataError, match=r"coordinate 'x' has no units attribute"):
        read_heightmap(path)


@pytest.mark.parametrize(
    "flags, cls, pattern",
    [
        (dict(body1__modulus=0.0), ParameterError, r"body1\.modulus = 0\.0 Pa"),
        # one rigid body is allowed (--modulus2 inf), two are not
        (dict(body1__modulus=math.inf, body2__modulus=math.inf), ParameterError,
         r"both bodies are rigid \(modulus1 = modulus2 = inf\): give at least one finite"),
        (dict(body2__modulus=math.nan), ParameterError, r"body2\.modulus = nan Pa"),
        (dict(bodies__contact_modulus=1e5, body1__modulus=1e11), ParameterError,
         r"give either --contact-modulus \(E' in MPa\) or --modulus1 \(Pa\), not both"),
        (dict(bodies__contact_modulus=-1.0), ParameterError,
         r"--contact-modulus = -1\.0 MPa must be a finite positive modulus"),
        (dict(body1__poisson=0.5000001), ParameterError, r"body1\.poisson = 0\.5000001 is "
                                                         r"outside \(-1, 0\.5\]"),
        (dict(body2__poisson=-1.0), ParameterError, r"body2\.poisson = -1\.0 is outside"),
        (dict(body1__radius=0.0), ParameterError, r"body1\.radius = 0\.0 mm must be positive"),
        (dict(body2__radius=-3.0), ParameterError, r"body2\.radius = -3\.0 mm must be positive"),
        (dict(loading__g0=1e-4, loading__load=30.0), ParameterError,
         r"give only one of --g0 \(mm\) and --load \(N/mm\)"),
        (dict(loading__g0=math.nan), ParameterError, r"--g0 = nan mm is not finite"),
        (dict(loading__load=-1.0), ParameterError, r"--load = -1\.0 N/mm must be a non-negative"),
        (dict(loading__reference_length=0.0), ParameterError, r"--reference-length = 0\.0 mm"),
        (dict(loading__boundary="closed"), ParameterError, r"'closed': use free or periodic"),
        (dict(solver__name="cg"), ParameterError, r"'cg': use fast or clarabel"),
        (dict(solver__tol=0.0), ParameterError, r"--tol = 0\.0 must lie in \(0, 1\)"),
        (dict(solver__max_iter=0), ParameterError,
         r"--max-iter \(solver\.max_iter\) = 0 must be a positive number of iterations"),
        (dict(solver__workers=0), ParameterError, r"--workers = 0 must be at least 1"),
        (dict(input__level="cubic"), ParameterError, r"--level 'cubic': use plane, mean, none or rows"),
        (dict(input__pixel_size=-1.0), ParameterError, r"--pixel-size = -1\.0 mm must be"),
        (dict(input__height_unit="inch"), MetadataError, r"unknown --height-unit 'inch'"),
        (dict(solver__max_iter=1.5), ConfigError, r"`solver\.max_iter` must be an integer"),
        (dict(output__fields="yes"), ConfigError, r"`output\.fields` must be true or false"),
        (dict(nonsense__key=1), ConfigError, r"unknown option 'nonsense\.key'"),
    ],
)
def test_config_errors(flags, cls, pattern):
    with pytest.raises(cls, match=pattern):
        build_config(**flags)


def test_config_file_errors(tmp_path):
    path = tmp_path / "c.toml"
    with pytest.raises(ConfigError, match=r"config file '.*c\.toml' does not exist"):
        load_config_file(path)
    path.write_text("[solver]\nmax_itr = 5\n")
    with pytest.raises(ConfigError, match=r"unknown key 'max_itr' in \[solver\]; did you mean "
                                          r"'max_iter'\?"):
        load_config_file(path)
    path.write_text("[input]\npixelsize = 0.001\n")
    with pytest.raises(ConfigError, match=r"unknown key 'pixelsize' in \[input\]; did you mean "
                                          r"'pixel_size'\?"):
        load_config_file(path)
    path.write_text("[loadng]\ng0 = 1e-4\n")
    with pytest.raises(ConfigError, match=r"unknown section \[loadng\]; did you mean \[loading\]"):
        load_config_file(path)
    path.write_text("title = 'x'\n")
    with pytest.raises(ConfigError, match=r"unknown section \[title\]"):
        load_config_file(path)
    path.write_text("[sections]\npositions = [0, 'a']\n")
    with pytest.raises(ConfigError, match=r"`sections\.positions` must be a list of numbers in mm"):
        load_config_file(path)
    path.write_text("[loading]\ng0 = 'big'\n")
    with pytest.raises(ConfigError, match=r"`loading\.g0` must be a number in mm or \"auto\""):
        load_config_file(path)
    path.write_bytes(b"[body1]\nmodulus = 1\xff\n")
    with pytest.raises(ConfigError, match=r"is not valid TOML"):
        load_config_file(path)
    path.write_text("[loading]\ng0 = 1e-4\nload = 3.0\n")
    with pytest.raises(ConfigError, match=r"the config sets both loading\.g0 and loading\.load"):
        build_config(path)


def test_config_flags_override_file_g0_and_load(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[loading]\ng0 = 1e-4\n")
    cfg = build_config(path, loading__load=30.0)
    assert cfg["loading.load"] == 30.0 and cfg["loading.g0"] is None
    path.write_text("[loading]\nload = 30.0\n")
    cfg = build_config(path, loading__g0=2e-4)
    assert cfg["loading.g0"] == 2e-4 and cfg["loading.load"] is None


def test_section_errors():
    with pytest.raises(SectionError, match=r"section y = 0\.9 mm is outside the map: valid "
                                           r"positions are 0 to 0\.8 mm"):
        choose_rows(SectionChoice(positions=(0.0, 0.9)), 702, 0.8 / 701)
    # half a row beyond the end is still the last row, more is outside
    assert choose_rows(SectionChoice(positions=(0.8 + 0.4 * 0.8 / 701,)), 702, 0.8 / 701) == [701]
    with pytest.raises(SectionError, match=r"duplicates: 0\.0001 mm fall on a row already"):
        choose_rows(SectionChoice(positions=(0.0, 0.0001)), 702, 0.8 / 701)
    with pytest.raises(SectionError, match=r"give only one of --sections, --every and "
                                           r"--all-sections"):
        choose_rows(SectionChoice(positions=(0.0,), all=True), 10, 0.1)
    with pytest.raises(SectionError, match=r"--every must be a positive number of rows, got 0"):
        choose_rows(SectionChoice(every=0), 10, 0.1)
    with pytest.raises(SectionError, match=r"single profile: its only section is y = 0, got "
                                           r"--sections 0\.2"):
        choose_rows(SectionChoice(positions=(0.2,)), 1, math.nan)
    with pytest.raises(SectionError, match=r"'x' is not a number"):
        parse_positions("0,x")
    with pytest.raises(SectionError, match=r"'inf' is not a finite position"):
        parse_positions("inf")
    with pytest.raises(SectionError, match=r"names no position"):
        parse_positions(" , ")
    with pytest.raises(SectionError, match=r"^--sections '0,,0\.001': an empty position between "
                                           r"commas \(a value left out\?\); give positions"):
        parse_positions("0,,0.001")
    assert parse_positions("0,0.2,") == (0.0, 0.2)  # a trailing comma is harmless
    assert choose_rows(SectionChoice(positions=(0.4,)), 702, 0.8 / 701) == [351]  # SPEC 5a


def test_kernel_and_solver_parameter_errors():
    from roughcli.contact.kernel import InfluenceOperator, check_positive_definite, contact_modulus
    from roughcli.solvers import make_solver

    with pytest.raises(KernelNotPositiveDefiniteError, match=r"section length 4 mm is >= 4 x "
                                                              r"reference length \(1 mm\)"):
        check_positive_definite(4.0, 1.0)
    check_positive_definite(3.99, 1.0)
    with pytest.raises(ParameterError, match=r"must be a positive Young's modulus in Pa"):
        contact_modulus(0.0, 0.3, 210e9, 0.3)
    with pytest.raises(ParameterError, match=r"must lie in \(-1, 0\.5\]"):
        contact_modulus(210e9, 0.3, 210e9, 0.55)
    with pytest.raises(ParameterError, match=r"`pixel_size` must be positive in mm"):
        InfluenceOperator(8, 0.0, 230769.0, 1.0, "free")
    op = InfluenceOperator(8, 0.01, 230769.0, 1.0, "free")
    with pytest.raises(ParameterError, match=r"`solver` must be one of clarabel, fast"):
        make_solver(op, "newton")
    with pytest.raises(ParameterError, match=r"`tol` must be a number in \(0, 1\)"):
        make_solver(op, tol=2.0)
    with pytest.raises(ParameterError, match=r"`max_iter` must be None or positive integer\."):
        make_solver(op, max_iter=0)
    solver = make_solver(op)
    with pytest.raises(ParameterError, match=r"`gap` must have shape \(8,\), got \(7,\)"):
        solver(np.zeros(7), g0=0.0)
    with pytest.raises(ParameterError, match=r"`gap` has NaN or Inf values"):
        solver(np.full(8, np.nan), g0=0.0)
    with pytest.raises(ParameterError, match=r"give exactly one of `g0` \(mm\) and `load`"):
        solver(np.zeros(8))
    with pytest.raises(ParameterError, match=r"`load` must be a non-negative force in N/mm"):
        solver(np.zeros(8), load=-1.0)
    with pytest.raises(ParameterError, match=r"`g0` must be a finite length in mm"):
        solver(np.zeros(8), g0=math.inf)


def test_heightmap_refuses_bad_spacing():
    from roughcli.surface.heightmap import HeightMap

    with pytest.raises(MetadataError, match=r"pixel size dx = 0\.0 mm is not positive"):
        HeightMap(np.zeros((2, 3)), dx=0.0, dy=0.1)
    with pytest.raises(MetadataError, match=r"pixel size dy = nan mm is not positive"):
        HeightMap(np.zeros((2, 3)), dx=0.1, dy=math.nan)
    with pytest.raises(MetadataError, match=r"height map must be 2-D, got 1-D"):
        HeightMap(np.zeros(3), dx=0.1, dy=0.1)
    assert HeightMap(np.zeros((1, 3)), dx=0.1, dy=math.nan).nx == 3  # a single profile


def test_small_dx_constant_is_what_files_say(small_map_h5, small_map_csv):
    for path in (small_map_h5, small_map_csv):
        hm = read_heightmap(path)
        assert hm.dx == pytest.approx(SMALL_DX_MM)
        assert hm.heights.shape == (8, 48)
        assert hm.metadata["height_unit"] == "um"
        np.testing.assert_allclose(hm.heights, small_heights_um() * 1e-3)


@pytest.mark.parametrize("toml, extra, message", [
    ("positions = [0.9]", [], "sections.positions: section y = 0.9 mm is outside the map: "
                              "valid positions are 0 to 0.8 mm"),
    ("positions = [0.9]", ["--areal", "--mean-pressure", "10"],
     "sections.positions: section y = 0.9 mm is outside the map: valid positions are 0 to "
     "0.8 mm"),
    ("positions = [0.9]", ["--sections", "0.95"], "--sections: section y = 0.95 mm is outside "
                                                  "the map: valid positions are 0 to 0.8 mm"),
    ("positions = [0.1, 0.1]", [], "sections.positions has duplicates: 0.1 mm fall on a row "
                                   "already chosen; remove them"),
    ("every = 0", [], "sections.every = 0 must be a positive number of rows"),
])
def test_a_section_choice_from_the_config_is_named_by_its_key(cli, toml, extra, message):
    # the reviewer's config with positions = [0.9] was refused as "--sections: ..."
    (cli.folder / "c.toml").write_text(f"[sections]\n{toml}\n")
    result = cli("solve", SAMPLE / "liner.h5", "--config", "c.toml", *extra, "-o", "r.nc")
    assert result.exit_code == 2, result.output
    assert result.output.strip() == f"roughcontact: error: {message}"
    assert not (cli.folder / "r.nc").exists()


def test_a_single_profile_names_the_config_key(cli):
    result = cli("solve", SAMPLE / "paper-wavy-1024.csv", "--config",
                 CONFIGS / "paper-liner.toml", "-o", "r.nc")
    assert result.exit_code == 2, result.output
    assert result.output.strip() == (
        "roughcontact: error: the input is a single profile: its only section is y = 0, got "
        "sections.positions 0,0.2,0.4,0.6,0.8")
