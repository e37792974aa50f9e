"""What a person sees in the terminal (issue 20): tables, units, markup, messages, help.

Expected values are written out here (closed forms, hand-computed rows, literal strings),
never taken from the module under test.
"""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest
from conftest import CONFIGS, SAMPLE_DATA, small_heights_um, stderr_of, unwrap, write_csv

# --- tables: condensed above 50 rows, bounded rendering -------------------------------


def _table_lines(text: str) -> list[str]:
    """The body lines (│ ... │) of the first table in ``text``."""
    first = text.split("distribution over all")[0].split("asperity contact laws")[0]
    return [ln for ln in first.splitlines() if ln.startswith("│")]


LOADS = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]  # 8 rows x 7 loads = 56 table rows > 50


def test_sweep_table_is_condensed_above_50_rows(cli, small_map_csv):
    res = cli("sweep", small_map_csv, "--all-sections", "--loads", ",".join(map(str, LOADS)),
              "-o", "s.nc")
    assert res.exit_code == 0, stderr_of(res)
    err = stderr_of(res)
    body = _table_lines(err)
    assert len(body) == 10 + 1 + 5  # 10 first rows, the ⋮ row, 5 last: never 56
    assert "⋮" in body[10]
    assert "10 first and 5 last of 56 steps" in unwrap(err)
    # the distribution line of the load column: min, median, max of 8 x LOADS
    dist = err.split("distribution over all 56 steps")[1]
    line = next(ln for ln in dist.splitlines() if "load [N/mm]" in ln)
    assert re.findall(r"\d+(?:\.\d+)?", line.split("load [N/mm]")[1]) == ["1", "4", "7"]


def test_all_rows_prints_every_row(cli, small_map_csv):
    res = cli("sweep", small_map_csv, "--all-sections", "--loads", ",".join(map(str, LOADS)),
              "-o", "s.nc", "--all-rows")
    assert res.exit_code == 0, stderr_of(res)
    assert len(_table_lines(stderr_of(res))) == 56
    assert "distribution over all" not in stderr_of(res)


def test_rendered_rows_are_bounded_for_a_large_table():
    """The renderer's work does not grow with the row count (the 4212-row sweep table cost
    more than the sweep: issue 20)."""
    from roughcli.cli._tables import Col, build_tables, rendered_rows

    rows = [{"y": 0.001 * i, "force": float(i), "status_message": "converged"}
            for i in range(5000)]
    cols = [Col("y", "y", "{:.4f}", "mm", 0), Col("force", "force", "{:.4g}", "N/mm", 0),
            Col("status", "status_message", "{}", "", 1, text=True)]
    tables = build_tables("t", cols, rows)
    assert rendered_rows(tables) == (10 + 1 + 5) + 2  # + one distribution line per number
    assert rendered_rows(build_tables("t", cols, rows[:50])) == 50  # at the limit: all


def test_narrow_terminal_leaves_columns_out_instead_of_squeezing(cli, small_map_csv):
    """At 80 columns `solve --stress` cells read `3…`: columns now go by priority."""
    from rich.console import Console

    from roughcli.cli.solve import summary_table
    from roughcli.plots import open_result

    res = cli("solve", small_map_csv, "--sections", "0,0.02", "--g0", "0", "--stress",
              "-o", "r.nc", "-q")
    assert res.exit_code == 0, stderr_of(res)
    ds = open_result(cli.folder / "r.nc")
    out = io.StringIO()
    console = Console(file=out, width=80, emoji=False)
    console.print(summary_table(ds, width=80))
    text = out.getvalue()
    assert "…" not in text
    assert max(len(ln) for ln in text.splitlines()) <= 80
    assert "columns not shown at this width:" in text
    assert "vM max" in text or "vM max" in text.split("not shown")[1]


def test_batch_rows_show_basenames(cli, tmp_path):
    from roughcli.cli._tables import middle_truncate, short_names

    a = tmp_path / "a" / "deep" / "folder"
    a.mkdir(parents=True)
    paths = [write_csv(a / f"m{i}.csv", small_heights_um()) for i in range(2)]
    res = cli("batch", *paths, "--sections", "0", "--g0", "0", "-o", "b.nc")
    assert res.exit_code == 0, stderr_of(res)
    err = stderr_of(res)
    assert "│ m0.csv" in err and "│ m1.csv" in err
    assert short_names(["/x/a/m.csv", "/x/b/m.csv"]) == ["a/m.csv", "b/m.csv"]
    assert middle_truncate("a" * 30 + "b" * 30, 11) == "aaaaa…bbbbb"


# --- user text is never markup ------------------------------------------------------------


def test_user_text_is_not_read_as_markup_or_emoji(cli, tmp_path):
    res = cli("sweep", tmp_path / "x.csv", "--loads", "1:100:8")
    assert res.exit_code == 2
    err = unwrap(stderr_of(res))
    assert "1:100:8" in err and "\U0001f4af" not in err
    path = write_csv(tmp_path / "run:100:[bold]a.csv", small_heights_um())
    res = cli("solve", path, "--sections", "0", "--g0", "0", "-o", "r.nc")
    assert res.exit_code == 0, stderr_of(res)
    err = unwrap(stderr_of(res))
    assert "run:100:[bold]a.csv" in err and "\U0001f4af" not in err


# --- display units --------------------------------------------------------------------------


@pytest.mark.parametrize("mm, shown", [(1.8282e-05, "18.28 nm"), (0.018282, "18.28 um"),
                                       (2.5, "2.5 mm"), (1e-3, "1 um"), (0.0, "0 mm"),
                                       (-3e-4, "-300 nm")])
def test_format_length(mm, shown):
    from roughcli.results.report import format_length

    assert format_length(mm) == shown


def test_table_shows_um_and_the_file_keeps_mm(cli, small_map_csv):
    import xarray as xr

    res = cli("solve", small_map_csv, "--sections", "0", "--g0", "0", "-o", "r.nc")
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(cli.folder / "r.nc") as ds:
        peak_mm = float(ds["highest_asperity"].values[0])
        assert ds["highest_asperity"].attrs["units"] == "mm"
    assert 1e-6 <= peak_mm < 1e-3  # the small map's peak: some tenths of a um, so in nm
    err = stderr_of(res)
    assert "peak" in err and "[nm]" in err
    assert f"{peak_mm * 1e6:.4g}" in err  # the peak in nm
    assert f"{peak_mm:.2e}" not in err  # not in mm, as before


def test_info_shows_sq_in_nm(cli):
    res = cli("info", SAMPLE_DATA / "liner.h5")
    assert res.exit_code == 0
    # liner.h5 is scaled to Sq = 0.45 um (README): 450 nm, not 4.5e-04 mm
    assert "450 nm" in stderr_of(res)


# --- -o, failed areal solve, default sections -------------------------------------------


def test_output_must_end_in_nc(cli, small_map_csv):
    before = {p.name for p in cli.folder.iterdir()}
    res = cli("solve", small_map_csv, "--sections", "0", "--g0", "0", "-o", "out.png")
    assert res.exit_code == 2
    assert stderr_of(res).startswith("roughcontact: error: output 'out.png' does not end in "
                                     ".nc: the result is a NetCDF file; give -o out.nc")
    assert len(stderr_of(res).strip().splitlines()) == 1
    assert {p.name for p in cli.folder.iterdir()} == before


def test_failed_areal_solve_exits_1_and_writes_nothing(cli, tmp_path, monkeypatch):
    from conftest import write_h5

    from roughcli.solvers._areal import ArealBackend
    from roughcli.solvers._common import BackendResult

    def stuck(self, gap, **kwargs):
        return BackendResult(np.zeros_like(gap), 1e-4, False, 7,
                             "stopped after 7 steps (test)")

    monkeypatch.setattr(ArealBackend, "solve", stuck)
    path = write_h5(tmp_path / "m.h5", {"heights": small_heights_um(16, 16)})
    res = cli("solve", path, "--areal", "--g0", "0", "-o", "a.nc")
    assert res.exit_code == 1, stderr_of(res)
    err = unwrap(stderr_of(res))
    assert err.startswith("roughcontact: error: the areal solve failed (")
    assert "no output written" in err
    assert not (tmp_path / "a.nc").exists()


def test_default_sections_are_five_evenly_spaced_rows(cli, small_map_csv):
    import xarray as xr

    res = cli("solve", small_map_csv, "--g0", "0", "-o", "r.nc")
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(cli.folder / "r.nc") as ds:
        # 8 rows: floor(j x 7 / 4 + 1/2), j = 0..4 -> 0, 2, 4, 5, 7 (dy = 0.01 mm)
        assert ds["row"].values.tolist() == [0, 2, 4, 5, 7]
        np.testing.assert_allclose(ds["y"].values, [0, 0.02, 0.04, 0.05, 0.07])
    assert "sections: 5 evenly spaced rows" in unwrap(stderr_of(res))
    res = cli("solve", small_map_csv, "--g0", "0", "--all-sections", "-o", "all.nc")
    with xr.open_dataset(cli.folder / "all.nc") as ds:
        assert ds.sizes["section"] == 8


def test_liner_default_sections_are_the_papers(cli):
    """liner.h5 (702 rows over 0.8 mm): the default is the paper's y = 0, 0.2, ..., 0.8."""
    import xarray as xr

    res = cli("solve", SAMPLE_DATA / "liner.h5", "-o", "r.nc", "-q")
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(cli.folder / "r.nc") as ds:
        dy = 0.8 / 701
        # nearest rows of 0, 0.2, 0.4, 0.6, 0.8 mm: floor(y / dy + 1/2)
        assert ds["row"].values.tolist() == [int(np.floor(y / dy + 0.5))
                                             for y in (0, 0.2, 0.4, 0.6, 0.8)]


# --- output text ----------------------------------------------------------------------------


def test_info_csv_flattens_nested_values(cli):
    res = cli("info", SAMPLE_DATA / "liner.h5", "-f", "csv")
    assert res.exit_code == 0
    assert "{" not in res.stdout and "}" not in res.stdout
    rows = dict(ln.split(",", 1) for ln in res.stdout.splitlines()[1:])
    described = json.loads(cli("info", SAMPLE_DATA / "liner.h5", "-f", "json").stdout)
    assert float(rows["surfaces.raw.sq_mm"]) == pytest.approx(described["surfaces"]["raw"]["sq_mm"])


def test_summary_json_lists_units_of_its_own_columns(cli, small_map_csv):
    res = cli("solve", small_map_csv, "--sections", "0", "--g0", "0", "-o", "r.nc", "-q")
    assert res.exit_code == 0
    payload = json.loads(cli("summary", cli.folder / "r.nc", "-f", "json").stdout)
    assert "max_von_mises" not in payload["units"]  # no --stress: no stress units
    assert "status_message" not in payload["units"]  # text: no unit
    assert payload["units"]["force"] == "N/mm"


def test_help_has_one_default_style_and_the_sign_of_g0(runner):
    from roughcli.cli import app

    for command in ("solve", "sweep", "batch", "info", "plot", "summary", "verify"):
        text = runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).output
        assert "[default:" not in text, command
    solve_help = unwrap(runner.invoke(app, ["solve", "--help"], env={"COLUMNS": "200"}).output)
    assert "positive = the bodies are apart" in solve_help
    assert "Rigid approach" not in solve_help
    sweep_help = unwrap(runner.invoke(app, ["sweep", "--help"], env={"COLUMNS": "200"}).output)
    assert "default: every row" not in sweep_help
    top = unwrap(runner.invoke(app, ["--help"], env={"COLUMNS": "200"}).output)
    for word in ("solve --areal", "sweep", "batch"):
        assert word in top


@pytest.mark.parametrize("key, meant", [("young", "modulus"), ("E", "modulus"),
                                        ("youngs_modulus", "modulus"), ("nu", "poisson")])
def test_unknown_config_key_is_suggested_by_meaning(cli, tmp_path, small_map_csv, key, meant):
    config = tmp_path / "c.toml"
    config.write_text(f"[body1]\n{key} = 1\n")
    res = cli("solve", small_map_csv, "--config", config)
    assert res.exit_code == 2
    assert stderr_of(res) == (f"roughcontact: error: config 'c.toml': unknown key {key!r} in "
                              f"[body1]; did you mean {meant!r}?\n")


def test_flat_on_flat_edge_warning_names_the_fix(cli):
    res = cli("solve", SAMPLE_DATA / "liner.h5", "--sections", "0", "-o", "r.nc", "-q")
    assert res.exit_code == 0
    err = unwrap(stderr_of(res))
    assert "edge loading" in err
    assert "both bodies are flat (no radius given)" in err and "--radius1" in err
    # with the paper's radii (1000 mm) the bodies are not flat: no such hint
    res = cli("solve", SAMPLE_DATA / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
              "--sections", "0", "-o", "p.nc", "-q")
    assert "both bodies are flat" not in unwrap(stderr_of(res))


# --- progress -------------------------------------------------------------------------------


def _progress_recorder(seen: list, record):
    """A stand-in for ``progress_callback`` that appends (description, total), then
    ``record(i, n, progress_detail)`` per tick, to ``seen``."""
    import contextlib

    @contextlib.contextmanager
    def recorder(console, description, total, quiet, done):
        seen.append((description, total))

        def tick(i, n, item):
            done[0] = i
            seen.append(record(i, n, getattr(item, "progress_detail", None)))

        yield tick

    return recorder



def test_areal_progress_says_areal_solve_and_reports_the_residual(cli, tmp_path, monkeypatch):
    """Before: "areal solve, then sections 0/1" with no section asked for."""

    from conftest import write_h5

    import roughcli.cli._options as options

    seen = []
    recorder = _progress_recorder(seen, lambda i, n, detail: detail)

    monkeypatch.setattr(options, "progress_callback", recorder)
    path = write_h5(tmp_path / "m.h5", {"heights": small_heights_um(32, 32)})
    res = cli("solve", path, "--areal", "--mean-pressure", "10", "-o", "a.nc", "-q")
    assert res.exit_code == 0, stderr_of(res)
    assert seen[0] == ("areal solve", 1)
    details = [d for d in seen[1:] if d]
    assert details and all(re.fullmatch(r"iteration \d+: residual \S+ x tol", d)
                           for d in details)


def test_batch_warnings_name_the_files(cli, tmp_path):
    import shutil

    import xarray as xr

    for name, src in (("a.h5", "liner.h5"), ("b.h5", "polished.h5")):
        shutil.copy(SAMPLE_DATA / src, tmp_path / name)
    res = cli("batch", tmp_path / "a.h5", tmp_path / "b.h5", "--sections", "0,0.4", "-o",
              "o.nc", "-q")
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(cli.folder / "o.nc") as ds:
        share = ds["edge_load_share"].values
        over = (share > float(ds.attrs["edge_load_threshold"])).sum(axis=1)
    assert over.sum() > 0
    named = ", ".join(f"{n} ({int(c)})" for n, c in zip(("a.h5", "b.h5"), over) if c)
    assert f"roughcontact: warning: {int(over.sum())} sections in {named}: edge loading" in \
        unwrap(stderr_of(res))


def test_batch_progress_counts_sections_across_files(cli, tmp_path, monkeypatch):
    import contextlib

    import roughcli.cli.batch as batch

    details = []

    @contextlib.contextmanager
    def recorder(console, description, total, quiet, done):
        def tick(i, n, item):
            done[0] = i
            details.append((i, n, getattr(item, "progress_detail", None)))

        yield tick

    monkeypatch.setattr(batch, "progress_callback", recorder)
    paths = [write_csv(tmp_path / f"m{i}.csv", small_heights_um()) for i in range(3)]
    res = cli("batch", *paths, "--sections", "0,0.01", "--g0", "0", "-o", "b.nc", "-q",
              "--workers", "1")
    assert res.exit_code == 0, stderr_of(res)
    # sections across files: 2 per file; the total is estimated until the last is read
    assert details == [(2, 6, "1 of 3 files read, total estimated"),
                       (4, 6, "2 of 3 files read, total estimated"), (6, 6, "3 of 3 files read")]


def test_progress_bar_shows_the_time_left_and_the_detail(monkeypatch):
    import sys

    from rich.console import Console

    from roughcli.cli._options import ProgressDetail, progress_callback

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=150, emoji=False)
    done = [0]
    with progress_callback(console, "solving sections", 4, False, done) as tick:
        tick(1, 4, ProgressDetail("iteration 3: residual 2.5 x tol"))
        tick(2, 4, object())
        tick(3, 4, ProgressDetail("iteration 9: residual 1.1 x tol"))
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", out.getvalue())
    assert done == [3]
    assert "solving sections" in text and "3/4" in text
    assert re.search(r"eta \d+:\d\d:\d\d|eta -:--:--", text), text
    assert "iteration 9: residual 1.1 x tol" in text


# --- issue 20 leftovers: titles, widths ------------------------------------------------------


def test_single_profile_title_says_single_profile(cli, tmp_path):
    """A 1-D input has one section: the title said "5 evenly spaced rows"."""
    path = write_csv(tmp_path / "p.csv", small_heights_um(1, 48))
    res = cli("solve", path, "-o", "p.nc")
    assert res.exit_code == 0, stderr_of(res)
    assert ("p.csv: displacement control, E' = 230769 MPa, l = 1.0 mm, solver fast; "
            "sections: the single profile (a 1-D input: one section, y = 0)") \
        in " ".join(stderr_of(res).split())
    assert "evenly spaced" not in stderr_of(res)


def test_small_map_title_says_every_row(cli, tmp_path):
    path = write_csv(tmp_path / "m3.csv", small_heights_um(3, 48))
    res = cli("solve", path, "-o", "m3.nc")
    assert res.exit_code == 0, stderr_of(res)
    assert ("sections: every row (the map has 3 rows, at most the 5 solved by default)"
            in " ".join(stderr_of(res).split()))


def test_columns_sets_the_table_width_in_a_pipe(cli, small_map_csv):
    """stderr is not a terminal under the runner; COLUMNS is still the width asked for."""
    res = cli("solve", small_map_csv, "--sections", "0", "-o", "w.nc", env={"COLUMNS": "70"})
    assert res.exit_code == 0, stderr_of(res)
    err = stderr_of(res)
    table = [ln for ln in err.splitlines() if ln[:1] in "┏┃┡│└"]
    assert table and max(len(ln) for ln in table) <= 70
    assert "columns not shown at this width: peak, penetr., |p e|, time" in unwrap(err)
    wide = cli("solve", small_map_csv, "--sections", "0", "-o", "w2.nc", env={"COLUMNS": "200"})
    assert "columns not shown" not in stderr_of(wide)


# --- warnings: one line for many sections ------------------------------------------------------


def _holes_map(tmp_path):
    z = small_heights_um(16, 48)
    z[2:12, 10:30] = np.nan  # rows 2..11 (y = 0.02 .. 0.11 mm): 20 invalid points each
    return write_csv(tmp_path / "holes.csv", z)


def test_skipped_sections_are_one_warning_listing_them(cli, tmp_path):
    res = cli("solve", _holes_map(tmp_path), "--all-sections", "-o", "h.nc", "-q")
    assert res.exit_code == 0, stderr_of(res)
    err = unwrap(stderr_of(res))
    assert ("roughcontact: warning: 10 of 16 sections skipped for invalid points (y = 20, 30, "
            "40, 50, 60 um and 5 more); the first, y = 20 um: 20 consecutive invalid points at "
            "x = 0.1 to 0.29 mm exceed --max-gap 5; raise it to interpolate across, or use "
            "other sections") in err
    assert err.count("consecutive invalid points") == 1  # not once more per failed section
    assert "roughcontact: warning: 10 of 16 sections failed: 10 skipped for invalid points " \
           "(above)" in err


def test_edge_warning_quotes_the_range_of_shares_and_rounds_y(cli):
    import xarray as xr

    res = cli("solve", SAMPLE_DATA / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
              "--every", "4", "-o", "e.nc", "-q")
    assert res.exit_code == 0, stderr_of(res)
    with xr.open_dataset(cli.folder / "e.nc") as ds:
        share = ds["edge_load_share"].values
        over = share > float(ds.attrs["edge_load_threshold"])
        ys, flagged = ds["y"].values[over], share[over]
    assert over.sum() == 7 and round(flagged.min(), 2) != round(flagged.max(), 2)
    shown = ", ".join(f"{1000 * y:.4g}" for y in ys[:5])  # 0.3926 mm -> 392.6 um
    low, high = round(100 * flagged.min()), round(100 * flagged.max())
    assert (f"roughcontact: warning: 7 of 176 sections (y = {shown} um and 2 more): edge "
            f"loading: {low}-{high}% of the force is on the outer 10% of the section") \
        in unwrap(stderr_of(res))
    assert (low, high) == (36, 41)  # the liner's flagged sections (paper-liner.toml)


def test_contact_law_table_flags_a_power_fit_with_omega_at_bound(cli, small_map_csv):
    """A degenerate power fit (power_omega_at_bound = 1) is flagged in the fits table."""
    import xarray as xr

    cli.ok("sweep", small_map_csv, "--sections", "0,0.04", "--loads", "1,2,5,10,20", "-o",
           "s.nc", "-q")
    with xr.open_dataset(cli.folder / "s.nc") as ds:
        ds = ds.load()
    assert ds["power_omega_at_bound"].values.tolist() == [0, 0]
    res = cli.ok("summary", "s.nc", "--contact-law", env={"COLUMNS": "250"})
    assert "Omega at bound" not in stderr_of(res) and "power fit" not in stderr_of(res)
    ds["power_omega_at_bound"].values[1] = 1  # as fit_power_law reports a degenerate fit
    ds.to_netcdf(cli.folder / "bound.nc", engine="h5netcdf")
    res = cli.ok("summary", "bound.nc", "--contact-law", env={"COLUMNS": "250"})
    err = stderr_of(res)
    fits = err.split("asperity contact laws")[1]
    rows = [ln for ln in fits.splitlines() if ln.startswith("│")]
    cells = [[c.strip() for c in row.split("│")] for row in rows]
    assert "ok" in cells[0] and "Omega at bound" in cells[1] and "Omega at bound" not in cells[0]
    assert ("power fit of 1 of 2 sections: Omega at the end of the searched interval, so the "
            "steps do not determine it") in " ".join(fits.split())
    # no blind advice to use Greenwood-Tripp instead (it misfits plateau surfaces)
    assert "is the one to use" not in err
    assert "an alternative only where its residual, GT resid., is small too" in " ".join(err.split())


# --- help cosmetics ------------------------------------------------------------------------

COMMANDS = ("solve", "sweep", "batch", "info", "summary", "plot", "verify")


@pytest.mark.parametrize("command", COMMANDS)
def test_help_is_plain_text_with_one_default_style(command):
    from typer.testing import CliRunner

    from roughcli.cli import app

    runner = CliRunner()
    text = runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).output
    assert runner.invoke(app, [command, "-h"], env={"COLUMNS": "200"}).output == text
    usage = text.splitlines()[0]
    assert "{" not in usage and "}" not in usage, usage
    assert "``" not in text  # RST markup of docstrings
    assert not re.search(r"\(default [^:]", unwrap(text)), re.findall(r"\(default [^:].{20}",
                                                                     unwrap(text))


def test_help_usage_names_arguments_in_capitals():
    from typer.testing import CliRunner

    from roughcli.cli import app

    runner = CliRunner()
    assert runner.invoke(app, ["solve", "-h"]).output.splitlines()[0].endswith(
        "solve [OPTIONS] INPUT")
    assert runner.invoke(app, ["batch", "-h"]).output.splitlines()[0].endswith(
        "batch [OPTIONS] INPUTS...")
    assert runner.invoke(app, ["-h"]).exit_code == 0


def test_help_counter_is_a_file_and_verify_names_its_groups():
    from typer.testing import CliRunner

    from roughcli.cli import app

    runner = CliRunner()
    solve_help = runner.invoke(app, ["solve", "--help"], env={"COLUMNS": "200"}).output
    assert re.search(r"--counter <file>\s", solve_help)
    verify_help = " ".join(runner.invoke(app, ["verify", "--help"], env={"COLUMNS": "200"}).output.split())
    for group in ("sections (Hertz, Westergaard", "hardness", "sweeps", "areal operator",
                  "areal solver", "stress"):
        assert group in verify_help, group
    assert "(default: fast, the one solve uses)" in verify_help


# --- batch progress: sections across files, in a real terminal ---------------------------------


def _run_in_terminal(args, cwd, columns=200):
    """``python -m roughcli ARGS`` with stderr on a pseudo-terminal (the progress bar is
    drawn only on a terminal); its stderr with the terminal codes removed, and the exit code."""
    import os
    import pty
    import subprocess
    import sys

    from conftest import REPO

    master, slave = pty.openpty()
    env = dict(os.environ, PYTHONPATH=str(REPO), COLUMNS=str(columns), TERM="xterm")
    proc = subprocess.Popen([sys.executable, "-m", "roughcli", *map(str, args)], cwd=cwd,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=slave,
                            env=env)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    code = proc.wait(timeout=120)
    text = b"".join(chunks).decode("utf-8", "replace")
    text = re.sub(r"\x1b\[[0-9;]*m", "", text)  # colours
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "\n", text).replace("\r", "\n"), code  # moves


def test_batch_bar_counts_sections_across_files_and_says_the_total_grows(tmp_path):
    """Three maps of 2, 4 and 6 rows, every row a section, one worker (files in order).

    After the first file: 2 done of 2 + 2 x 2 = 6 estimated; after the second: 6 of
    6 + 1 x 3 = 9; after the third: 12 of 12, exact.
    """
    paths = [write_csv(tmp_path / f"m{k}.csv", small_heights_um(k, 48)) for k in (2, 4, 6)]
    text, code = _run_in_terminal(["batch", *paths, "--all-sections", "--g0", "0",
                                   "--workers", "1", "-o", "b.nc"], tmp_path)
    assert code == 0, text
    frames = [" ".join(ln.split()) for ln in text.splitlines() if "sections (total" in ln]
    assert frames, text
    assert all(f.startswith("sections (total estimated until every file is read)")
               for f in frames)
    counts = [re.search(r"(\d+)/(\d+|\?)", f).groups() for f in frames]
    assert ("2", "6") in counts and ("6", "9") in counts and counts[-1] == ("12", "12")
    assert any("1 of 3 files read, total estimated" in f for f in frames)
    assert "3 of 3 files read" in frames[-1] and "estimated" not in frames[-1].split("read")[-1]
    known = [f for f, (_, total) in zip(frames, counts) if total != "?"]
    assert known and all(re.search(r"eta (\d+:\d\d:\d\d|-:--:--)", f) for f in known)


def test_batch_progress_reports_sections_to_the_library_callback(tmp_path):
    """run_batch's on_progress: done and total in sections (the numbers above)."""
    from roughcli.config import build_config
    from roughcli.runs.batch import run_batch

    paths = [write_csv(tmp_path / f"m{k}.csv", small_heights_um(k, 48)) for k in (2, 4, 6)]
    seen = []
    run_batch(paths, build_config(None).with_values(sections__all=True, loading__g0=0.0),
              workers=1, on_progress=lambda p: seen.append((p.sections_done, p.sections_total,
                                                            p.final)))
    assert seen == [(2, 6, False), (6, 9, False), (12, 12, True)]


def test_areal_sweep_batch_bar_counts_steps(cli, tmp_path, monkeypatch):
    """batch --areal with a sweep: the bar counts the steps of all maps (3 per map)."""

    from conftest import write_h5

    import roughcli.cli.batch as batch

    seen = []
    recorder = _progress_recorder(seen, lambda i, n, detail: (i, n, detail))

    monkeypatch.setattr(batch, "progress_callback", recorder)
    paths = [write_h5(tmp_path / f"a{k}.h5", {"heights": small_heights_um(16, 16, seed=k)})
             for k in (1, 2)]
    cli.ok("batch", *paths, "--areal", "--mean-pressures", "1,2,5", "-o", "a.nc", "-q")
    assert seen == [("sweep steps", 6), (3, 6, "1 of 2 maps"), (6, 6, "2 of 2 maps")]


def test_sweep_lists_skipped_sections_once(cli, tmp_path):
    res = cli("sweep", _holes_map(tmp_path), "--all-sections", "--loads", "1,2", "-o", "h.nc",
              "-q")
    assert res.exit_code == 0, stderr_of(res)
    err = unwrap(stderr_of(res))
    assert ("roughcontact: warning: 10 of 16 sections skipped for invalid points (y = 20, 30, "
            "40, 50, 60 um and 5 more); the first, y = 20 um: 20 consecutive invalid points") in err
    assert ("roughcontact: warning: 20 of 32 steps failed (status in the file; 10 sections "
            "skipped for invalid points (above))") in err
    assert err.count("consecutive invalid points") == 1
