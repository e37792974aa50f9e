"""Figures of a result file: the paper's section plot, the overview page, `roughcontact plot`.

Each figure is checked from the Figure object the library returns (axes labels, the data
of the lines against the NetCDF values, the contact patches) and as a written file (magic
bytes, pixel size = figure size x dpi).
"""

import math
import shutil
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import xarray as xr
from conftest import CONFIGS, STEEL_E_PRIME, solve_to
from conftest import SAMPLE_DATA as SAMPLE
from typer.testing import CliRunner

import roughcli.cli.plot  # noqa: F401  (registers `plot` until cli/__init__ imports it)
from roughcli.cli import app
from roughcli.errors import (
    InputFileError,
    InputFormatError,
    OutputError,
    ParameterError,
    SectionError,
)
from roughcli.plots import (
    LABELS,
    check_figure_path,
    default_plot_path,
    open_result,
    overview_figure,
    require_fields,
    save_figure,
    section_figure,
    section_normalisation,
    select_section,
)
from roughcli.results.inputs import result_heightmap

runner = CliRunner()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Result files: the paper's wavy profile (N = 64), the liner at y = 0.4 mm, the wavy
    profile without fields, and a wavy profile whose solve failed (--max-iter 1)."""
    d = tmp_path_factory.mktemp("results")
    wavy = [SAMPLE / "paper-wavy-64.csv", "--config", CONFIGS / "paper-wavy.toml"]
    return {
        "wavy": solve_to([*wavy, "--fields"], d / "wavy.nc"),
        "liner": solve_to([SAMPLE / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
                         "--sections", "0.2,0.4", "--solver", "clarabel", "--fields"],
                        d / "liner.contact.nc"),
        "nofields": solve_to(wavy, d / "nofields.nc"),
        "failed": solve_to([*wavy, "--fields", "--solver", "clarabel", "--max-iter", "1"],
                         d / "failed.nc"),
    }


def _line(ax, label):
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return line


def _png_shape(path):
    assert path.read_bytes()[:8] == PNG_MAGIC
    return matplotlib.image.imread(path).shape


# --- section figure: the paper's Fig. 4 (Sec. 3.1 normalisation) --------------------------

def test_wavy_section_uses_the_hertz_normalisation(results):
    ds = open_result(results["wavy"])
    mode, reason = section_normalisation(ds, 0)
    assert mode == "hertz" and "Sec. 3.1" in reason
    fig = section_figure(ds, 0.0)
    ax = fig.axes[0]
    assert ax.get_xlabel() == LABELS["x_hertz"]
    assert ax.get_ylabel() == LABELS["norm_hertz"]
    # b from the section's force: F = 856.7 N/mm, R = 1/(1/20 + 1/50) mm, E' steel
    radius = 1.0 / (1.0 / 20 + 1.0 / 50)
    b = math.sqrt(8 * ds.force.item() * radius / (math.pi * STEEL_E_PRIME))
    assert b == pytest.approx(0.3675, abs=5e-4)
    x = ds.x.values
    pressure = _line(ax, "pressure p/p_max")
    np.testing.assert_allclose(pressure.get_xdata(), x / b, rtol=1e-12)
    np.testing.assert_allclose(pressure.get_ydata(), ds.pressure.values[0] / ds.max_pressure.item())
    assert max(pressure.get_ydata()) == pytest.approx(1.0)
    gap = _line(ax, "initial gap g R/b²")
    np.testing.assert_allclose(gap.get_ydata(), ds.initial_gap.values[0] * radius / b**2)
    # the paper's six pressure peaks, one shaded patch each, inside x/b in [-1, 1]
    patches = ax.patches
    assert len(patches) == 6
    spans = [p.get_x() for p in patches] + [p.get_x() + p.get_width() for p in patches]
    assert -1.0 < min(spans) < -0.9 and 0.9 < max(spans) < 1.0


def test_section_figure_written_as_png_of_the_expected_size(results, tmp_path):
    fig = section_figure(open_result(results["wavy"]), 0.0)
    out = save_figure(fig, tmp_path / "wavy.png", dpi=80)
    width, height = fig.get_size_inches() * 80
    assert _png_shape(out)[:2] == (round(height), round(width))


# --- section figure: the paper's Fig. 6 (Sec. 3.2 normalisation) --------------------------

def test_liner_section_uses_the_measured_normalisation(results):
    ds = open_result(results["liner"])
    i = select_section(ds, 0.4)
    assert ds.row.values[i] == 351  # 0.4 mm is halfway: the rule takes row 351 (SPEC 5a)
    mode, reason = section_normalisation(ds, i)
    assert mode == "measured" and "Sec. 3.2" in reason
    fig = section_figure(ds, 0.4)
    ax = fig.axes[0]
    assert ax.get_xlabel() == LABELS["x_mm"]
    assert ax.get_ylabel() == LABELS["norm_measured"]
    g = ds.initial_gap.values[i]
    np.testing.assert_allclose(_line(ax, "initial gap g/g_max").get_ydata(), g / g.max())
    np.testing.assert_allclose(_line(ax, "final gap e/g_max").get_ydata(),
                               ds.final_gap.values[i] / g.max())
    assert max(_line(ax, "initial gap g/g_max").get_ydata()) == pytest.approx(1.0)
    # one shaded patch per run of nodes with p > 0 (a run starts where p > 0 follows p = 0)
    on = np.nan_to_num(ds.pressure.values[i], nan=0.0) > 0
    runs = int(on[0]) + int(np.sum(on[1:] & ~on[:-1]))
    assert len(ax.patches) == runs > 5
    assert "y = 0.4006 mm (row 351)" in ax.get_title()


def test_absolute_section_has_um_and_mpa_on_twin_axes(results, tmp_path):
    ds = open_result(results["liner"])
    fig = section_figure(ds, 0.4, absolute=True)
    gap_ax, p_ax = fig.axes
    assert gap_ax.get_xlabel() == LABELS["x_mm"]
    # the liner's gaps are under a micron: shown in µm, 1000 x the file's mm
    assert gap_ax.get_ylabel() == "gap [µm]"
    assert p_ax.get_ylabel() == LABELS["pressure_MPa"]
    i = select_section(ds, 0.4)
    np.testing.assert_array_equal(_line(p_ax, "pressure p").get_ydata(), ds.pressure.values[i])
    np.testing.assert_allclose(_line(gap_ax, "initial gap g").get_ydata(),
                               ds.initial_gap.values[i] * 1e3, rtol=1e-15)
    # zero pressure sits on zero gap: same fraction of both axes' height
    lo, hi = gap_ax.get_ylim()
    plo, phi = p_ax.get_ylim()
    assert -lo / (hi - lo) == pytest.approx(-plo / (phi - plo), rel=1e-9)
    assert phi == pytest.approx(1.05 * ds.max_pressure.values[i])
    out = save_figure(fig, tmp_path / "abs.png", dpi=50)
    width, height = fig.get_size_inches() * 50
    assert _png_shape(out)[:2] == (round(height), round(width))


def test_forced_normalisation_and_its_errors(results):
    ds = open_result(results["wavy"])
    fig = section_figure(ds, 0.0, normalisation="measured")
    assert fig.axes[0].get_xlabel() == LABELS["x_mm"]
    with pytest.raises(ParameterError, match="`normalisation` must be 'hertz', 'measured'"):
        section_figure(ds, 0.0, normalisation="paper")
    flat = ds.copy()
    flat.attrs["reduced_radius_mm"] = "inf"
    assert section_normalisation(flat, 0) == ("measured", "flat bodies (R = inf): Sec. 3.2 normalisation")
    with pytest.raises(ParameterError, match="hertz normalisation needs a finite reduced radius"):
        section_figure(flat, 0.0, normalisation="hertz")


def test_failed_section_is_drawn_with_its_initial_gap_and_a_note(results):
    ds = open_result(results["failed"])
    assert ds.status.item() != 0 and np.isnan(ds.force.item())
    fig = section_figure(ds, 0.0)
    ax = fig.axes[0]
    assert "not solved" in ax.get_title()
    # rebuilt from g0 + x^2/(2R) - height (displacement control)
    radius = 1.0 / (1.0 / 20 + 1.0 / 50)
    x = ds.x.values
    expected = -0.01 + x**2 / (2 * radius) - ds.height.values[0]
    np.testing.assert_allclose(_line(ax, "initial gap g/g_max").get_ydata(),
                               expected / expected.max())
    assert any("not solved: Clarabel" in t.get_text() for t in ax.texts)


def test_section_errors(results):
    ds = open_result(results["liner"])
    with pytest.raises(SectionError, match=r"no solved section at y = 0.5 mm in liner.contact.nc: "
                                           r"solved are y = 0.199715, 0.400571 mm"):
        section_figure(ds, 0.5)
    with pytest.raises(SectionError, match="not a finite position"):
        select_section(ds, math.nan)
    single = open_result(results["wavy"])
    with pytest.raises(SectionError, match="no solved section at y = 0.1 mm"):
        select_section(single, 0.1)
    nofields = open_result(results["nofields"])
    with pytest.raises(InputFormatError,
                       match="^nofields.nc has no per-section fields: re-run solve with --fields$"):
        section_figure(nofields, 0.0)
    with pytest.raises(InputFormatError, match="re-run solve with --fields"):
        require_fields(nofields)


# --- overview page ------------------------------------------------------------------------

def _overview(ds):
    """The overview as ``roughcontact plot`` draws it: the input map read by the caller."""
    heightmap, why = result_heightmap(ds)
    return overview_figure(ds, heightmap, missing_reason=why)


def test_overview_has_the_three_series_and_the_height_map(results, tmp_path):
    ds = open_result(results["liner"])
    fig = _overview(ds)
    force_ax, pmax_ax, frac_ax, map_ax, cbar_ax = fig.axes
    assert force_ax.get_ylabel() == LABELS["force"]
    assert pmax_ax.get_ylabel() == LABELS["max_pressure"]
    assert frac_ax.get_ylabel() == LABELS["contact_fraction"]
    assert frac_ax.get_xlabel() == LABELS["y_mm"]
    assert map_ax.get_xlabel() == LABELS["x_mm"] and map_ax.get_ylabel() == LABELS["y_mm"]
    assert cbar_ax.get_ylabel() == LABELS["height_um"]
    np.testing.assert_array_equal(force_ax.get_lines()[0].get_ydata(), ds.force.values)
    np.testing.assert_array_equal(frac_ax.get_lines()[0].get_ydata(),
                                  100 * ds.contact_fraction.values)
    # the map: 702 x 702 shown as 3 x 3 block means, spanning the whole 0.8 mm sample
    (image,) = map_ax.get_images()
    assert image.get_array().shape == (234, 234)
    left, right, bottom, top = image.get_extent()
    assert right - left == pytest.approx(702 * 0.8 / 701, rel=1e-9)
    assert top - bottom == pytest.approx(702 * 0.8 / 701, rel=1e-9)
    # each solved section as a line at its y, contact nodes marked on it
    section_lines = [ln for ln in map_ax.get_lines() if ln.get_label() == "solved section"]
    assert len(section_lines) == 1
    ys = sorted({float(ln.get_ydata()[0]) for ln in map_ax.get_lines()
                 if ln.get_linestyle() == "-"})
    np.testing.assert_allclose(ys, ds.y.values)
    (marks,) = [ln for ln in map_ax.get_lines() if ln.get_label() == "in contact (p > 0)"]
    assert len(marks.get_xdata()) == int((ds.pressure.values[0] > 0).sum())
    out = save_figure(fig, tmp_path / "overview.png", dpi=60)
    width, height = fig.get_size_inches() * 60
    assert _png_shape(out)[:2] == (round(height), round(width))


def test_overview_says_so_when_the_input_file_is_gone_or_changed(results, tmp_path):
    ds = open_result(results["liner"])
    gone = ds.copy()
    gone.attrs["input_file"] = str(tmp_path / "moved.h5")
    assert result_heightmap(gone)[0] is None
    fig = _overview(gone)
    map_ax = fig.axes[3]
    assert map_ax.get_images() == []
    (text,) = map_ax.texts
    assert "height map not shown" in text.get_text() and "not found" in text.get_text()
    changed = ds.copy()
    copy = shutil.copy(SAMPLE / "liner.h5", tmp_path / "liner.h5")
    with open(copy, "ab") as fh:
        fh.write(b"\0")
    changed.attrs["input_file"] = str(copy)
    text = _overview(changed).axes[3].texts[0].get_text()
    assert "has changed since the solve (SHA-256 differs)" in text


def test_overview_without_fields_and_of_a_single_profile(results, tmp_path):
    ds = open_result(results["nofields"])
    fig = _overview(ds)  # the overview needs only the per-section scalars
    map_ax = fig.axes[3]
    assert map_ax.get_ylabel() == LABELS["height_um"]  # a single profile is drawn as a line
    (profile,) = [ln for ln in map_ax.get_lines() if ln.get_label() == "profile"]
    assert len(profile.get_xdata()) == 64
    np.testing.assert_allclose(profile.get_xdata(), np.linspace(-1, 1, 64), atol=1e-12)
    # levelling "none": heights as in the file, z = -0.001 cos(50 x) mm, in um
    np.testing.assert_allclose(profile.get_ydata(), -np.cos(50 * np.linspace(-1, 1, 64)),
                               atol=1e-9)


def test_overview_marks_failed_sections(results):
    fig = _overview(open_result(results["failed"]))
    assert "1 failed" in fig.get_suptitle()
    assert any(ln.get_label() == "failed section" for ln in fig.axes[0].get_lines())


def test_overview_takes_a_heightmap_directly(results):
    from roughcli.io import read_heightmap

    hm = read_heightmap(SAMPLE / "liner.h5")
    ds = open_result(results["liner"])
    ds.attrs["input_file"] = "/nowhere/liner.h5"
    fig = overview_figure(ds, heightmap=hm)
    (image,) = fig.axes[3].get_images()
    # without a map the panel says why, in the caller's words: plots read no input
    text = overview_figure(ds, missing_reason="not given").axes[3].texts[0].get_text()
    assert text == "not given"
    # levelled with the stored plane: the block means average to about zero
    assert abs(float(np.nanmean(image.get_array()))) < 0.05  # um
    assert np.nanstd(image.get_array()) == pytest.approx(0.45, rel=0.15)  # ~ Sq in um


# --- writing figures ----------------------------------------------------------------------

def test_pdf_and_svg_by_extension(results, tmp_path):
    fig = section_figure(open_result(results["wavy"]), 0.0)
    assert save_figure(fig, tmp_path / "a.pdf").read_bytes()[:5] == b"%PDF-"
    svg = save_figure(fig, tmp_path / "a.svg").read_text()
    assert "<svg" in svg[:1000]
    assert "x / b" in svg  # labels are text in the SVG


def test_figure_path_errors(results, tmp_path):
    fig = section_figure(open_result(results["wavy"]), 0.0)
    target = save_figure(fig, tmp_path / "a.png")
    before = target.read_bytes()
    with pytest.raises(OutputError, match="exists: pass --overwrite to replace it"):
        save_figure(fig, target)
    assert target.read_bytes() == before
    save_figure(fig, target, overwrite=True, dpi=40)
    assert target.read_bytes() != before
    with pytest.raises(OutputError, match=r"unknown figure type '\.jpg'; use \.png, \.pdf or \.svg"):
        check_figure_path(tmp_path / "a.jpg")
    with pytest.raises(OutputError, match="-o - is not supported for plots"):
        check_figure_path("-")
    with pytest.raises(OutputError, match="is a folder"):
        check_figure_path(tmp_path)
    with pytest.raises(OutputError, match="does not exist: create it first"):
        check_figure_path(tmp_path / "no" / "a.png")
    with pytest.raises(ParameterError, match="--dpi must be between 10 and 1200"):
        save_figure(fig, tmp_path / "b.png", dpi=5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]  # no temp files left


def test_open_result_errors(tmp_path):
    with pytest.raises(InputFileError, match="does not exist: check the path"):
        open_result(tmp_path / "none.nc")
    with pytest.raises(InputFileError, match="is a folder"):
        open_result(tmp_path)
    (tmp_path / "text.nc").write_text("not netcdf\n")
    with pytest.raises(InputFormatError, match="'text.nc' is not a NetCDF result file"):
        open_result(tmp_path / "text.nc")
    with pytest.raises(InputFormatError, match="'liner.h5' is not a roughcontact result"):
        open_result(SAMPLE / "liner.h5")


def test_default_plot_paths(tmp_path, monkeypatch):
    # next to the result, not in the current folder (issue 20)
    monkeypatch.chdir(tmp_path)
    assert default_plot_path("/data/liner.contact.nc") == Path("/data/liner.contact.png")
    assert default_plot_path("/data/liner.contact.nc", 0.4) == Path("/data/liner.contact.y0.4.png")
    assert default_plot_path("liner.contact.nc") == Path("liner.contact.png")


# --- the command --------------------------------------------------------------------------

def test_plot_command_default_names_and_overwrite(results, tmp_path, monkeypatch):
    """The default figure goes next to the result (not into the current folder); an
    explicit -o is taken as given (relative to the current folder)."""
    where = tmp_path / "results"
    where.mkdir()
    result = shutil.copy(results["liner"], where / "liner.contact.nc")
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["plot", str(result), "--dpi", "40"])
    assert res.exit_code == 0, res.output
    assert _png_shape(where / "liner.contact.png")[:2] == (272, 480)  # 12 x 6.8 in at 40 dpi
    res = runner.invoke(app, ["plot", str(result), "--section", "0.4", "--dpi", "40"])
    assert res.exit_code == 0, res.output
    assert _png_shape(where / "liner.contact.y0.4.png")[:2] == (192, 360)  # 9 x 4.8 in
    res = runner.invoke(app, ["plot", str(result), "--section", "0.4"])
    assert res.exit_code == 2
    assert "exists: pass --overwrite to replace it" in res.output
    res = runner.invoke(app, ["plot", str(result), "--section", "0.4", "--absolute",
                              "-o", "abs.svg", "--overwrite", "-q"])
    assert res.exit_code == 0 and (tmp_path / "abs.svg").read_text().count("pressure p [MPa]") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["abs.svg", "results"]
    assert sorted(p.name for p in where.iterdir()) == [
        "liner.contact.nc", "liner.contact.png", "liner.contact.y0.4.png"]


@pytest.mark.parametrize(("name", "args", "message"), [
    ("nofields", ["--section", "0.0"],
     "nofields.nc has no per-section fields: re-run solve with --fields"),
    ("wavy", ["--absolute"], "--absolute applies to the section figure: give --section Y as well"),
    ("wavy", ["-o", "-"], "-o - is not supported for plots"),
    ("wavy", ["-o", "a.gif"], "output 'a.gif': unknown figure type '.gif'; use .png, .pdf or .svg"),
    ("wavy", ["--dpi", "0"], "--dpi must be between 10 and 1200, got 0"),
    ("wavy", ["--section", "0.3"], "no solved section at y = 0.3 mm in wavy.nc: solved are y = 0 mm"),
])
def test_plot_command_errors(results, tmp_path, monkeypatch, name, args, message):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["plot", str(results[name]), *args])
    assert res.exit_code == 2
    assert f"roughcontact: error: {message}" in res.output
    assert "Traceback" not in res.output
    assert list(tmp_path.iterdir()) == []


def test_plot_command_missing_result(tmp_path):
    res = runner.invoke(app, ["plot", str(tmp_path / "none.nc")])
    assert res.exit_code == 2 and "does not exist: check the path" in res.output


def test_result_file_opened_with_h5netcdf_matches(results):
    with xr.open_dataset(results["liner"], engine="h5netcdf") as raw:
        ds = open_result(results["liner"])
        xr.testing.assert_identical(raw.load(), ds)
