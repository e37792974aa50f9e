"""Messages a person reads for a bad command line or a bad file (issue 20): one line,
``roughcontact: error:``, naming the flag (or the file) and the fix, exit 2.

The expected texts are written out here; none is taken from the module under test.
"""

from __future__ import annotations

import re

import pytest
from conftest import small_heights_um, stderr_of, write_csv, write_h5

BAD_VALUES = ("0", "-1", "nan", "inf", "abc", "")


def _options(command: str) -> list[str]:
    """Every option of ``command`` that takes a value (not a switch, not --help)."""
    import typer.main

    from roughcli.cli import app

    cmd = typer.main.get_command(app).commands[command]
    out = []
    for p in cmd.params:
        if getattr(p, "param_type_name", "") != "option" or getattr(p, "is_flag", False):
            continue
        if p.name == "help":
            continue
        out.append(max(p.opts, key=len))
    return out


BASE = {"solve": ["solve", "m.csv", "-o", "o.nc", "-q"],
        "sweep": ["sweep", "m.csv", "--loads", "1,2", "-o", "o.nc", "-q"],
        "batch": ["batch", "m.csv", "-o", "o.nc", "-q"]}


@pytest.mark.parametrize(("command", "values"), [
    ("solve", ("abc",)),  # the parse-time refusals, in the default run (~2 s)
    pytest.param("solve", BAD_VALUES, marks=pytest.mark.slow),  # ~13 s each
    pytest.param("sweep", BAD_VALUES, marks=pytest.mark.slow),
    pytest.param("batch", BAD_VALUES, marks=pytest.mark.slow),
])
def test_every_bad_value_of_every_option_is_one_roughcontact_line(cli, tmp_path, command,
                                                                  values):
    """0, -1, nan, inf, text and empty for every option of solve, sweep and batch.

    o.nc exists (no --overwrite), so a value the run accepts stops at that refusal before
    any work; a value it refuses must say so in one line that names the flag, without
    click's usage block, its "Invalid value"/"Value error" words or a library keyword in
    backticks.
    """
    write_csv(tmp_path / "m.csv", small_heights_um())
    (tmp_path / "o.nc").write_text("an earlier result\n")
    bad = []
    for option in _options(command):
        for value in values:
            res = cli(*BASE[command], option, value)
            err = stderr_of(res)
            lines = err.strip().splitlines()
            accepted = "exists: pass --overwrite to replace it" in err
            names = (option in err or accepted or option == "--output" and "output" in err
                     or option == "--config" and "config file" in err
                     or option.startswith("--conductivity"))  # asks for the other body's
            ok = (res.exit_code == 2 and len(lines) == 1
                  and lines[0].startswith("roughcontact: error: ") and names
                  and not re.search(r"`[a-z_]+`", err)
                  and "Invalid value" not in err and "Value error" not in err
                  and res.exception is None or isinstance(res.exception, SystemExit))
            if not ok:
                bad.append((option, value, res.exit_code, err[-200:]))
    assert not bad, bad


@pytest.mark.parametrize(("args", "message"), [
    (["--hardness", "abc"], "--hardness 'abc' is not a number: give a number in MPa"),
    (["--modulus1", ""], "--modulus1 '' is not a number: give a number in Pa, e.g. --modulus1 "
                         "2.1e+11"),
    (["--poisson2", "x"], "--poisson2 'x' is not a number: give a dimensionless number, e.g. "
                          "--poisson2 0.3"),
    (["--max-iter", "1.5"], "--max-iter '1.5' is not a whole number: give a whole number"),
    (["--max-iter", "0"], "--max-iter (solver.max_iter) = 0 must be a positive number of "
                          "iterations; leave it out for each backend's default"),
    (["--solver", "cg"], "--solver 'cg' is not one of fast, clarabel: give one of them"),
    (["--form", "cone"], "--form must be one of none, mean, plane, poly:N, cylinder-x, "
                         "cylinder-y, sphere, got 'cone'"),
    (["--g0", "abc"], "--g0 'abc' is not a length: give --g0 a number in mm (positive = apart) "
                      "or 'auto'"),
    (["--modulus1", "0"], "--modulus1 = 0.0 Pa is not a positive Young's modulus (give it in Pa, "
                          "e.g. 210e9 for steel)"),
    (["--bogus", "1"], "no such option: --bogus (see roughcontact solve -h)"),
    (["--memory-budget", "inf"], "--memory-budget = inf MiB must be a positive, finite size in "
                                 "MiB, e.g. 8000"),
    (["--length-unit", "abc"], "unknown --length-unit 'abc': use one of m, mm, um (or µm), nm"),
    (["--config", "."], "--config '.' is a folder: give a TOML file (e.g. configs/default.toml)"),
])
def test_solve_messages(cli, tmp_path, args, message):
    path = write_csv(tmp_path / "m.csv", small_heights_um())
    res = cli("solve", path, "-o", "o.nc", *args)
    assert res.exit_code == 2
    assert stderr_of(res) == f"roughcontact: error: {message}\n"


def test_info_refuses_an_unknown_length_unit(cli, tmp_path):
    path = write_csv(tmp_path / "m.csv", small_heights_um())
    res = cli("info", path, "--length-unit", "inch")
    assert res.exit_code == 2
    assert stderr_of(res) == ("roughcontact: error: unknown --length-unit 'inch': use one of "
                              "m, mm, um (or µm), nm\n")


def test_sweep_loads_message_names_the_flag(cli, tmp_path):
    path = write_csv(tmp_path / "m.csv", small_heights_um())
    res = cli("sweep", path, "--loads=-1,2", "-o", "s.nc")
    assert res.exit_code == 2
    assert stderr_of(res) == ("roughcontact: error: --loads must be non-negative forces in "
                              "N/mm, got [-1.0, 2.0]\n")


def test_a_config_file_value_keeps_its_toml_key(cli, tmp_path):
    """The flag replaces the TOML key only when the flag gave the value."""
    path = write_csv(tmp_path / "m.csv", small_heights_um())
    (tmp_path / "c.toml").write_text("[body1]\nmodulus = 0.0\n")
    res = cli("solve", path, "--config", "c.toml", "-o", "o.nc")
    assert res.exit_code == 2
    assert stderr_of(res) == ("roughcontact: error: body1.modulus = 0.0 Pa is not a positive "
                              "Young's modulus (give it in Pa, e.g. 210e9 for steel)\n")


def test_missing_argument_is_one_line(cli):
    res = cli("solve")
    assert res.exit_code == 2
    assert stderr_of(res) == ("roughcontact: error: missing argument 'input' (see roughcontact "
                              "solve -h)\n")


# --- files that are not height maps --------------------------------------------------------

FORMATS = ("roughcontact reads text tables of numbers (a height matrix with '# dx = ...' "
           "header lines, x z line scans, x y z point lists) and the formats of "
           "docs/formats.md (.h5, .nc, .x3p, .gwy, .sur, .plu, ...)")


@pytest.mark.parametrize("name", ["prose.txt", "prose.csv"])
def test_prose_is_not_a_height_table(cli, tmp_path, name):
    """Before: "'prose.txt' line 2: 9 values where the first row has 7 (ragged rows)"."""
    (tmp_path / name).write_text("This is a note about the measurement.\nIt was done on Monday, "
                                 "with the big probe.\nNothing else to say here.\n")
    for command in (["info", name], ["solve", name, "-o", "o.nc"]):
        res = cli(*command)
        assert res.exit_code == 2
        assert stderr_of(res) == (f"roughcontact: error: {name!r} is not a height table: none "
                                  f"of its 3 data lines is a row of numbers; {FORMATS}\n")


def test_one_line_of_prose_is_not_a_height_table(cli, tmp_path):
    (tmp_path / "note.txt").write_text("This is not a measurement\n")
    res = cli("info", "note.txt")
    assert stderr_of(res) == ("roughcontact: error: 'note.txt' is not a height table: its one "
                              f"data line is not a row of numbers; {FORMATS}\n")


def test_a_table_with_a_text_header_line_is_still_read(cli, tmp_path):
    """The check is on every sampled line: one header line of words does not refuse it."""
    (tmp_path / "t.csv").write_text("# dx = 10 um\n# height_unit = um\n1,2,3\n4,5,6\n")
    cli.ok("info", "t.csv")


@pytest.mark.parametrize("name", ["noise.txt", "noise.csv"])
def test_random_bytes_are_not_a_height_table(cli, tmp_path, name):
    import numpy as np

    (tmp_path / name).write_bytes(np.random.default_rng(3).bytes(3000))
    res = cli("info", name)
    assert res.exit_code == 2
    assert stderr_of(res) == (f"roughcontact: error: {name!r} is binary, not a text file of "
                              f"heights: check the file or its extension; {FORMATS}\n")


def test_random_bytes_without_nul_are_not_a_height_table(cli, tmp_path):
    import numpy as np

    data = np.random.default_rng(4).integers(128, 256, 3000, dtype=np.uint8).tobytes()
    (tmp_path / "high.txt").write_bytes(data)
    res = cli("solve", "high.txt", "-o", "o.nc")
    assert res.exit_code == 2
    assert stderr_of(res) == ("roughcontact: error: 'high.txt' is not a text file of heights "
                              "(not UTF-8): save a height table as UTF-8, or check the file; "
                              f"{FORMATS}\n")


@pytest.mark.parametrize("kind", ["csv", "h5"])
def test_an_all_nan_map_names_the_file_and_the_fix(cli, tmp_path, kind):
    import numpy as np

    z = np.full((6, 40), np.nan)
    path = (write_csv(tmp_path / "nan.csv", z) if kind == "csv"
            else write_h5(tmp_path / "nan.h5", {"heights": z}))
    for command in (["info", path], ["solve", path, "-o", "o.nc"],
                    ["solve", path, "--areal", "-o", "a.nc"]):
        res = cli(*command)
        assert res.exit_code == 2, stderr_of(res)
        assert stderr_of(res) == (
            f"roughcontact: error: {path.name!r} has no valid height: every point is NaN or "
            f"marked invalid; check that the right data was read (`roughcontact info` lists "
            f"the file's datasets or channels: --dataset, --channel) and the instrument's "
            f"export of invalid points\n")


# --- a damaged instrument header (issue 20: GelSight .tmd, "[Errno 22] Invalid argument") -----


def _tmd(path, nx, ny, data_points=None):
    """A TrueMap/GelSight .tmd: the text header, nx, ny (uint32), lengths and offsets
    (float32) and nx * ny float32 heights (``data_points`` of them if given)."""
    import struct

    import numpy as np

    n = nx * ny if data_points is None else data_points
    z = (np.sin(np.arange(n) / 7.0) * 0.01).astype("<f4")
    path.write_bytes(b"Binary TrueMap Data File v2.0\r\n\x00Created by TrueMap v6\r\n\x00"
                     + struct.pack("<II4f", nx, ny, 1.0, 1.0, 0.0, 0.0) + z.tobytes())
    return path


def test_tmd_with_an_impossible_grid_is_one_line_with_the_cause(cli, tmp_path):
    """The message of the issue reproduced: a header declaring 4294967295 x 4294967295
    points makes SurfaceTopography's reader seek to an impossible offset (EINVAL)."""
    pytest.importorskip("SurfaceTopography")
    good = _tmd(tmp_path / "good.tmd", 30, 20)
    cli.ok("info", good)  # the same layout with a sound header reads
    _tmd(tmp_path / "scan.tmd", 0xFFFFFFFF, 0xFFFFFFFF, data_points=600)
    for command in (["info", "scan.tmd"], ["solve", "scan.tmd", "--load", "1", "-o", "o.nc"]):
        res = cli(*command)
        assert res.exit_code == 2
        assert stderr_of(res) == (
            "roughcontact: error: SurfaceTopography cannot read 'scan.tmd': its header declares "
            "a data block at an impossible offset ([Errno 22] Invalid argument; the file has "
            "2480 bytes): the header is damaged or the file is not a complete .tmd file; export "
            "it again from the instrument's software\n")
    assert not (tmp_path / "o.nc").exists()


def test_tmd_read_through_a_symlink_a_space_and_read_only(cli, tmp_path):
    """What else was tried for the issue's [Errno 22]: none of these fails."""
    import os

    pytest.importorskip("SurfaceTopography")
    folder = tmp_path / "a folder"
    folder.mkdir()
    scan = _tmd(folder / "my scan.tmd", 30, 20)
    os.chmod(scan, 0o444)
    (tmp_path / "link.tmd").symlink_to(scan)
    for path in (scan, tmp_path / "link.tmd"):
        cli.ok("info", path)
        cli.ok("solve", path, "--load", "1", "--sections", "0", "-o", tmp_path / "o.nc",
               "--overwrite", "-q")


@pytest.mark.parametrize(("args", "message"), [
    (["--bogus"], "no such option: --bogus (see roughcontact -h)"),
    (["bogus"], "no such command 'bogus' (see roughcontact -h)"),
    (["plot", "r.nc", "--dpi", "high"], "--dpi 'high' is not a number: give a number"),
])
def test_top_level_and_other_commands_are_one_line(cli, args, message):
    res = cli(*args)
    assert res.exit_code == 2
    assert stderr_of(res) == f"roughcontact: error: {message}\n"


def test_no_arguments_still_shows_the_help(cli):
    res = cli()
    assert "Usage:" in res.output and "Commands:" in res.output
