"""What the sweep, areal and dense overview pages show (issue 20): legend placement, axis
direction and tick labels, display units, notes for what a log axis cannot show, the
hardness hint, edge rows, and a map under many sections.

The figures are drawn from real result files of a small rough map (solved here through the
CLI); geometry is read from the drawn figure (window extents after a draw), values from the
result files.
"""

import math

import numpy as np
import pytest
import xarray as xr
from conftest import rough_map_um, write_csv
from typer.testing import CliRunner

from roughcli.cli import app
from roughcli.contact.areal import edge_load_share_areal
from roughcli.plots.areal import (
    AREAL_LABELS,
    HARDNESS_HINT,
    PLAUSIBLE_HARDNESS_MPA,
    areal_figure,
    edge_rows,
    edge_spikes,
)
from roughcli.plots.common import display_length
from roughcli.plots.curves import APPROACH_LABEL, curves_figure, hidden_note
from roughcli.plots.overview import MAX_SECTION_LINES, overview_figure
from roughcli.results.inputs import result_heightmap

runner = CliRunner()


def _run(*args):
    result = runner.invoke(app, [*map(str, args), "--overwrite", "-q"])
    assert result.exit_code == 0, result.output
    return args[args.index("-o") + 1]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("pages")
    m = write_csv(d / "m.csv", rough_map_um(32, 128, seed=3), dx="2 um")
    return {
        "sweep": _run("sweep", m, "--radius1", 500, "--loads", "0,1,3,10,30",
                      "--sections", "0.01,0.03", "-o", d / "s.nc"),
        "areal_sweep": _run("sweep", m, "--areal", "--mean-pressures", "0,1,10,100",
                            "--radius1", 500, "-o", d / "as.nc"),
        "areal": _run("solve", m, "--areal", "--mean-pressure", 10, "--radius1", 500,
                      "--sections", "0.01,0.03,0.05", "-o", d / "a.nc"),
        "all": _run("solve", m, "--radius1", 500, "--g0", "-2e-4", "--all-sections",
                    "--fields", "--summary", "none", "-o", d / "all.nc"),
        "all_nofields": _run("solve", m, "--radius1", 500, "--g0", "-2e-4",
                             "--all-sections", "--summary", "none", "-o", d / "all0.nc"),
    }


def _open(path):
    ds = xr.open_dataset(path, engine="h5netcdf").load()
    ds.encoding["source"] = str(path)
    return ds


def _drawn(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    return fig.canvas.get_renderer()


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def _visible_tick_labels(ax, axis="x"):
    """Window extents of the drawn, non-empty tick labels inside the view limits."""
    renderer = ax.figure.canvas.get_renderer()
    ticks = (ax.xaxis if axis == "x" else ax.yaxis).get_major_ticks()
    lo, hi = sorted(ax.get_xlim() if axis == "x" else ax.get_ylim())
    out = []
    for tick in ticks:
        for label in (tick.label1, tick.label2):
            if label.get_visible() and label.get_text() and lo <= tick.get_loc() <= hi:
                out.append((label.get_text(), label.get_window_extent(renderer)))
    return out


# --- display units ------------------------------------------------------------------------

@pytest.mark.parametrize("values, factor, unit", [
    ([2.5, 0.1], 1.0, "mm"), ([1.0], 1.0, "mm"), ([7e-4, -3e-4], 1e3, "µm"),
    ([1e-4], 1e3, "µm"), ([5e-5, np.nan], 1e6, "nm"), ([0.0], 1.0, "mm"), ([], 1.0, "mm"),
])
def test_display_length_chooses_mm_um_nm(values, factor, unit):
    assert display_length(values) == (factor, unit)


# --- the sweep page -----------------------------------------------------------------------

def test_sweep_legend_sits_outside_every_panel(files):
    fig = curves_figure(_open(files["sweep"]))
    renderer = _drawn(fig)
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    box = legend.get_window_extent(renderer)
    for ax in fig.axes:
        assert not _overlap(box, ax.get_window_extent(renderer))
        assert not _overlap(box, ax.xaxis.label.get_window_extent(renderer))
    texts = [t.get_text() for t in legend.get_texts()]
    ds = _open(files["sweep"])
    for y, kappa in zip(ds.y.values, ds.kappa.values):
        assert f"y = {y:.4g} mm, kappa = {kappa:.3g}" in texts


def test_sweep_approach_axis_increases_in_um_with_readable_ticks(files):
    ds = _open(files["sweep"])
    fig = curves_figure(ds)
    _drawn(fig)
    ax_f = fig.axes[2]
    lo, hi = ax_f.get_xlim()
    assert lo < hi and not ax_f.xaxis_inverted()  # bodies closer: to the right
    assert ax_f.get_xlabel() == APPROACH_LABEL.format(unit="µm")
    for i, line in enumerate(ax_f.get_lines()):
        g0 = ds.g0.values[i]
        np.testing.assert_allclose(line.get_xdata(), -g0[np.isfinite(g0)] * 1e3, rtol=1e-15)
    labels = _visible_tick_labels(ax_f)
    assert len(labels) >= 4
    for (ta, a), (tb, b) in zip(labels, labels[1:]):
        assert not _overlap(a, b), (ta, tb)
    assert all(len(t) <= 5 for t, _ in labels), [t for t, _ in labels]  # "−0.4", not 0.0004


def test_sweep_mean_gap_in_um(files):
    ds = _open(files["sweep"])
    ax_g = curves_figure(ds).axes[1]
    assert ax_g.get_ylabel() == "mean gap [µm]"
    f = ds.force.values[0]
    ok = np.isfinite(f) & (f > 0)
    np.testing.assert_allclose(ax_g.get_lines()[0].get_ydata(),
                               ds.mean_gap.values[0][ok] * 1e3, rtol=1e-15)


def test_sweep_log_panels_say_which_steps_they_cannot_show(files):
    ds = _open(files["sweep"])
    assert (ds.force.values == 0).sum() == 2  # one 0 N/mm step per section
    ax_a, ax_g, ax_f, ax_k = curves_figure(ds).axes
    assert ax_a.get_xlabel().endswith("\n" + hidden_note(2, "F = 0 or no contact"))
    assert ax_g.get_xlabel().endswith("\n2 steps with F = 0 not shown (log axis)")
    assert ax_k.get_xlabel().endswith("\n2 steps with F = 0 not shown (log axis)")
    assert "not shown" not in ax_f.get_xlabel()  # linear: the 0 step is drawn
    assert sum(len(line.get_xdata()) for line in ax_f.get_lines()) == 10


def test_areal_sweep_notes_its_zero_pressure_step(files):
    ds = _open(files["areal_sweep"])
    assert ds.mean_pressure.values[0] == 0 and (ds.mean_pressure.values > 0).sum() == 3
    ax_a, ax_g, ax_f, ax_k = curves_figure(ds).axes
    for ax in (ax_g, ax_k):
        assert ax.get_xlabel().endswith("\n1 step with pbar = 0 not shown (log axis)")
        assert len(ax.get_lines()[0].get_xdata()) == 3
    assert ax_a.get_xlabel().endswith("\n1 step with pbar = 0 or no contact not shown (log axis)")
    assert ax_g.get_ylabel() == "mean gap [µm]"
    assert not ax_f.xaxis_inverted() and "µm" in ax_f.get_xlabel()
    assert hidden_note(0, "pbar = 0") == ""


# --- the areal page -----------------------------------------------------------------------

def _areal_axes(fig):
    ax_map, cbar, ax_line, ax_ratio = fig.axes[:4]
    return ax_map, cbar, ax_line, ax_ratio


def test_areal_ratio_label_and_ticks_away_from_the_colour_bar(files):
    fig = areal_figure(_open(files["areal"]))
    renderer = _drawn(fig)
    ax_map, cbar, ax_line, ax_ratio = _areal_axes(fig)
    assert ax_ratio.get_ylabel() == AREAL_LABELS["ratio"]
    for ax in (ax_line, ax_ratio):
        assert ax.yaxis.get_label_position() == "right"
        label = ax.yaxis.label.get_window_extent(renderer)
        assert label.x0 > ax.get_window_extent(renderer).x1  # right of its panel
    # the colour bar's label is left of both panels, nothing of theirs between them
    cbar_label = cbar.yaxis.label.get_window_extent(renderer)
    assert cbar_label.x1 < ax_ratio.get_window_extent(renderer).x0


def test_areal_colour_bar_label_sits_between_the_map_and_the_bar(files):
    """The bar's label on its map side and its ticks on the far side: the label is not
    read as the left label of the panels to the right (issue 20)."""
    fig = areal_figure(_open(files["areal"]))
    renderer = _drawn(fig)
    ax_map, cbar, _, ax_ratio = _areal_axes(fig)
    assert cbar.yaxis.get_label_position() == "left"
    label = cbar.yaxis.label.get_window_extent(renderer)
    bar = cbar.get_window_extent(renderer)
    assert ax_map.get_window_extent(renderer).x1 < label.x0 and label.x1 <= bar.x0 + 1
    ticks = [t.get_window_extent(renderer) for t in cbar.get_yticklabels() if t.get_text()]
    assert ticks and all(t.x0 >= bar.x1 - 1 for t in ticks)
    assert all(t.x1 < ax_ratio.get_window_extent(renderer).x0 for t in ticks)


def test_areal_ratio_axis_has_readable_ticks(files):
    ds = _open(files["areal"])
    fig = areal_figure(ds)
    _drawn(fig)
    ax_ratio = _areal_axes(fig)[3]
    labels = _visible_tick_labels(ax_ratio, "y")
    assert len(labels) >= 4, [t for t, _ in labels]
    for (ta, a), (tb, b) in zip(labels, labels[1:]):
        assert not _overlap(a, b), (ta, tb)
    # a ratio over more than a decade: log axis with 1-2-5 labels, still >= 4 of them
    wide = ds.copy()
    wide["section_force_ratio"] = wide.section_force_ratio.copy(data=[0.05, 1.0, 3.0])
    fig = areal_figure(wide)
    _drawn(fig)
    ax_ratio = _areal_axes(fig)[3]
    assert ax_ratio.get_yscale() == "log"
    texts = [t for t, _ in _visible_tick_labels(ax_ratio, "y")]
    assert len(texts) >= 4 and "1" in texts, texts


def test_areal_section_markers_are_drawn_above_the_row_line(files):
    ax_line = _areal_axes(areal_figure(_open(files["areal"])))[2]
    (row,) = [ln for ln in ax_line.get_lines() if ln.get_label() == "areal row, dx Σ p"]
    marks = [ln for ln in ax_line.get_lines()
             if ln.get_label() in ("plane-strain section", "areal row of the section")]
    assert len(marks) == 2
    for mark in marks:
        assert mark.get_zorder() > row.get_zorder()
        assert mark.get_markeredgecolor() == "black"  # outlined: visible on the blue line


def test_areal_elastic_peak_above_a_plausible_hardness_gets_the_hint(files):
    ds = _open(files["areal"])
    pmax = float(ds.pressure.max())
    assert pmax > PLAUSIBLE_HARDNESS_MPA == 10_000.0
    assert ds.attrs["hardness1_MPa"] == "none (elastic)"
    title = areal_figure(ds).axes[0].get_title(loc="left")
    assert f"\n{HARDNESS_HINT} (p max {pmax / 1e3:.3g} GPa > 10 GPa)" in title
    assert HARDNESS_HINT == "elastic: no hardness cap; see --hardness"
    low = ds.copy()
    low["pressure"] = ds.pressure * (0.9 * PLAUSIBLE_HARDNESS_MPA / pmax)
    assert HARDNESS_HINT not in areal_figure(low).axes[0].get_title(loc="left")
    capped = ds.copy()
    capped.attrs["hardness1_MPa"] = 12_000.0
    assert HARDNESS_HINT not in areal_figure(capped).axes[0].get_title(loc="left")


def test_edge_rows_use_the_frame_of_the_edge_check():
    # a row's peak alone carries the row's load: the rows flagged are exactly those whose
    # load the areal edge check (contact.areal) counts as on the frame
    rng = np.random.default_rng(5)
    p = rng.random((40, 50)) * (rng.random((40, 50)) < 0.1)
    p[7] = 0.0  # a row without contact is never flagged
    flagged = edge_rows(p)
    peaks = np.zeros_like(p)
    rows = np.flatnonzero(p.max(axis=1) > 0)
    peaks[rows, np.argmax(p[rows], axis=1)] = 1.0
    assert edge_load_share_areal(np.where(flagged[:, None], peaks, 0.0)) == 1.0
    assert edge_load_share_areal(np.where(flagged[:, None], 0.0, peaks)) == 0.0
    assert not flagged[7] and flagged[[0, 1, 2, 3, 36, 37, 38, 39]].all()


def test_edge_spikes_flag_edge_rows_above_the_others():
    p = np.zeros((20, 20))
    p[:, 10] = 1.0  # every row: its peak in the middle column
    p[0, 10] = 30.0  # the first row (in the frame) spikes
    p[1, 10] = 1.0  # in the frame, no spike
    p[9, 0] = 50.0  # a peak on the left frame column, a spike
    line = p.sum(axis=1)
    flagged = edge_spikes(p, line)
    assert np.flatnonzero(flagged).tolist() == [0, 9]


def test_areal_page_marks_the_edge_spikes_and_shades_the_edge_zone(files):
    ds = _open(files["areal"])
    ax_line = _areal_axes(areal_figure(ds))[2]
    p = ds.pressure.values
    want = edge_spikes(p, ds.row_line_load.values, float(ds.attrs["edge_load_window"]))
    (spikes,) = [ln for ln in ax_line.get_lines()
                 if ln.get_label().startswith(AREAL_LABELS["edge_rows"])]
    np.testing.assert_array_equal(spikes.get_xdata(), ds.y.values[want])
    assert spikes.get_label().endswith(f"({int(want.sum())})")
    (zone,) = [ln for ln in ax_line.get_lines() if ln.get_label().startswith("edge zone")]
    assert f"{float(ds.edge_load_share):.0%} of the force" in zone.get_label()
    assert len(ax_line.patches) == 2  # the two shaded bands, top and bottom rows


# --- the overview under many sections ------------------------------------------------------

def _full_width_lines(ax):
    return [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2
            and np.ptp(np.asarray(ln.get_xdata(), dtype=float)) > 0]


def test_overview_of_many_sections_shows_the_map_and_says_so(files):
    ds = _open(files["all"])
    n = ds.sizes["section"]
    assert n == 32 > MAX_SECTION_LINES
    fig = overview_figure(ds, result_heightmap(ds)[0])
    ax_map = fig.axes[3]
    assert _full_width_lines(ax_map) == []  # no section line over the map
    (dots,) = [ln for ln in ax_map.get_lines() if ln.get_label() == "in contact (p > 0)"]
    p = np.nan_to_num(ds.pressure.values, nan=0.0)
    assert len(dots.get_xdata()) == int((p > 0).sum()) > 0
    assert ax_map.get_title(loc="left") == (
        f"height map and contact nodes (red dots, p > 0)\n{n} sections: section lines not drawn")
    assert ax_map.get_legend() is None

    bare = _open(files["all_nofields"])
    ax_map = overview_figure(bare, result_heightmap(bare)[0]).axes[3]
    step = math.ceil(n / MAX_SECTION_LINES)
    lines = _full_width_lines(ax_map)
    assert len(lines) == len(range(0, n, step)) == 16
    assert all(ln.get_linewidth() <= 0.5 for ln in lines)
    assert step == 2
    assert ax_map.get_title(loc="left").endswith(f"{n} sections: every 2nd drawn as a white line")
