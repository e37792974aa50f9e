"""`roughcontact solve` in scripts: machine-readable summaries on stdout, a real shell
pipeline through the installed script, `-o -` refused, --quiet, --strict, exit codes."""

import csv
import io
import json
import os
import shlex
import subprocess
import sys

import pytest
import xarray as xr
from conftest import CONFIGS
from conftest import REPO as ROOT
from conftest import SAMPLE_DATA as SAMPLE

from roughcli.results.report import SUMMARY_COLUMNS

WAVY = [str(SAMPLE / "paper-wavy-64.csv"), "--config", str(CONFIGS / "paper-wavy.toml")]
LINER = [str(SAMPLE / "liner.h5"), "--config", str(CONFIGS / "paper-liner.toml"),
         "--sections", "0.4", "--solver", "clarabel"]


def run(*args, cwd, shell_tail=None):
    """``python -m roughcli <args>`` in a fresh process, importing this checkout's package
    (PYTHONPATH = the repository root, so a git worktree tests its own code)."""
    cmd = [sys.executable, "-m", "roughcli", *map(str, args)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if shell_tail:
        line = " ".join(shlex.quote(c) for c in cmd) + " | " + shell_tail
        return subprocess.run(line, shell=True, cwd=cwd, capture_output=True, text=True,
                              timeout=300, env=env)
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300, env=env)


def test_summary_csv_in_a_shell_pipeline(tmp_path):
    proc = run("solve", *LINER, "-o", "liner.nc", "--format", "csv", "-q", cwd=tmp_path,
               shell_tail="head -n 3")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 2  # header and the one section
    rows = list(csv.DictReader(io.StringIO(proc.stdout)))
    with xr.open_dataset(tmp_path / "liner.nc", engine="h5netcdf") as ds:
        present = [c for c, (var, _) in SUMMARY_COLUMNS.items() if var in ds.variables]
    assert list(rows[0]) == present  # the columns the file has (no stress without --stress)
    with xr.open_dataset(tmp_path / "liner.nc", engine="h5netcdf") as ds:
        assert float(rows[0]["force"]) == float(ds.force.values[0])
        assert float(rows[0]["max_pressure"]) == float(ds.max_pressure.values[0])
        assert int(rows[0]["row"]) == int(ds.row.values[0]) == 351


def test_stdout_holds_only_csv_and_the_table_goes_to_stderr(tmp_path):
    proc = run("solve", *WAVY, "-o", "w.nc", "--format", "csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.reader(io.StringIO(proc.stdout)))
    with xr.open_dataset(tmp_path / "w.nc", engine="h5netcdf") as ds:
        present = [c for c, (var, _) in SUMMARY_COLUMNS.items() if var in ds.variables]
    assert rows[0] == present
    assert len(rows) == 2 and all(len(r) == len(present) for r in rows)
    assert float(rows[1][2]) == pytest.approx(856.7, rel=1e-3)  # SPEC Sec. 7, N = 64
    assert "wrote" not in proc.stdout and "┃" not in proc.stdout
    # a table summary is stderr only; stderr is not a terminal here, so no progress bar
    proc = run("solve", *WAVY, "-o", "t.nc", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout == ""
    assert "856.7" in proc.stderr and "wrote" in proc.stderr
    assert "solving sections" not in proc.stderr


def test_summary_json_on_stdout_parses_whole(tmp_path):
    proc = run("solve", *WAVY, "-o", "w.nc", "--format", "json", "-q", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    assert payload["sections"][0]["force"] == pytest.approx(856.7, rel=1e-3)
    assert payload["units"]["max_pressure"] == "MPa"
    assert payload["parameters"]["solver"] == "fast"  # the default solver
    assert proc.stderr == ""


def test_csv_on_stdout_and_the_wrote_line_on_stderr(tmp_path):
    """Without -q the file written is named on stderr, as batch does (before: nothing)."""
    proc = run("solve", *WAVY, "-o", "w.nc", "--format", "csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0].startswith("y,row,force,")
    assert proc.stderr.splitlines()[-1] == "wrote w.nc"
    sweep = run("sweep", *WAVY, "--loads", "100,200", "-o", "s.nc", "--format", "csv",
                cwd=tmp_path)
    assert sweep.returncode == 0, sweep.stderr
    assert len(sweep.stdout.splitlines()) == 1 + 2  # the header and one row per step
    assert sweep.stderr.splitlines()[-1] == "wrote s.nc"


def test_quiet_with_no_summary_prints_nothing(tmp_path):
    proc = run("solve", *WAVY, "-o", "w.nc", "-q", cwd=tmp_path)
    assert proc.returncode == 0
    assert proc.stdout == "" and proc.stderr == ""
    assert (tmp_path / "w.nc").exists()


def test_dash_output_is_refused_before_any_work(tmp_path):
    proc = run("solve", *WAVY, "-o", "-", "--format", "csv", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip() == (
        "roughcontact: error: -o - is not supported: NetCDF is binary; give a file path and "
        "use --format json|csv for output on stdout")
    assert list(tmp_path.iterdir()) == []


def test_strict_exits_1_when_a_section_fails(tmp_path):
    # one iteration of Clarabel cannot solve the wavy profile: an honest failure
    args = ("solve", *WAVY, "--solver", "clarabel", "--max-iter", "1", "--format", "csv")
    proc = run(*args, "-o", "a.nc", cwd=tmp_path)
    assert proc.returncode == 0  # recorded, the run goes on
    assert "1 of 1 sections failed" in proc.stderr
    row = next(csv.DictReader(io.StringIO(proc.stdout)))
    assert row["force"] == "nan" and int(row["status"]) != 0
    proc = run(*args, "-o", "b.nc", "--strict", cwd=tmp_path)
    assert proc.returncode == 1
    assert "roughcontact: warning: 1 of 1 sections failed: y = 0 mm (Clarabel returned status " \
           "'user_limit')" in proc.stderr
    with xr.open_dataset(tmp_path / "b.nc", engine="h5netcdf") as ds:  # written all the same
        assert int(ds.status.values[0]) not in (0, 1, 2)


def test_strict_exits_0_when_every_section_converges(tmp_path):
    proc = run("solve", *WAVY, "-o", "w.nc", "--strict", "-q", cwd=tmp_path)
    assert proc.returncode == 0


@pytest.mark.parametrize(("args", "message"), [
    (["solve", "missing.h5"], "input file 'missing.h5' does not exist"),
    (["solve", *WAVY, "--g0", "0.1", "--load", "10"], "give only one of --g0 (mm) and --load"),
    (["solve", *WAVY, "--format", "xml"],
     "roughcontact: error: --format 'xml' is not one of table, csv, json: give one of them\n"),
])
def test_bad_input_exits_2(tmp_path, args, message):
    proc = run(*args, cwd=tmp_path)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_solve_plot_summary_through_the_installed_script(tmp_path):
    assert run("solve", *LINER, "--fields", "-o", "r.nc", "-q", cwd=tmp_path).returncode == 0
    proc = run("plot", "r.nc", "--section", "0.4", "--dpi", "30", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r.y0.4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    proc = run("plot", "r.nc", "--dpi", "30", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r.png").stat().st_size > 1000
    proc = run("summary", "r.nc", "--format", "csv", cwd=tmp_path, shell_tail="cut -d, -f1,3")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == "y,force"
