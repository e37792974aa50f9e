"""The von Mises figure under a section (roughcli.plots.stress), from a dataset built here."""

import math

import numpy as np
import pytest
import xarray as xr

from roughcli.contact.stress import depth_grid, subsurface_stress
from roughcli.errors import InputFormatError, SectionError
from roughcli.plots.common import save_figure
from roughcli.plots.stress import STRESS_LABELS, depth_exaggeration, von_mises_figure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def stress_ds():
    n, h = 81, 0.01
    x = (np.arange(n) - (n - 1) / 2) * h
    p0 = 2000.0 * np.sqrt(np.clip(1 - (x / 0.15) ** 2, 0, None))
    p1 = np.where(np.abs(x - 0.2) < 0.03, 500.0, 0.0) + np.where(np.abs(x + 0.25) < 0.02,
                                                                    800.0, 0.0)
    depth = depth_grid(0.4, 24)
    fields = [subsurface_stress(x, p, depth, poisson=0.3, friction=0.2).von_mises
              for p in (p0, p1)]
    nan = np.full((depth.size, n), np.nan)
    return xr.Dataset(
        {"von_mises": (("section", "depth", "x"), np.stack([*fields, nan]),
                       {"units": "MPa"}),
         "pressure": (("section", "x"), np.stack([p0, p1, np.full(n, np.nan)]),
                      {"units": "MPa"}),
         "y": (("section",), [0.0, 0.5, 1.0], {"units": "mm"})},
        coords={"x": ("x", x, {"units": "mm"}), "depth": ("depth", depth, {"units": "mm"})},
        attrs={"friction": 0.2},
    )


@pytest.mark.parametrize("index, patches", [(0, 1), (1, 2)])
def test_von_mises_figure_layout(stress_ds, index, patches, tmp_path):
    fig = von_mises_figure(stress_ds, index)
    ax, ax_p, cbar = fig.axes[:3]
    x = stress_ds["x"].values
    depth = stress_ds["depth"].values
    assert ax.get_xlabel() == STRESS_LABELS["x_mm"]
    # depths under 1 mm are drawn in µm (1000 x the file's mm)
    assert ax.get_ylabel().split("\n")[0] == "depth below the surface z [µm]"
    assert cbar.get_ylabel() == STRESS_LABELS["von_mises_MPa"] == "von Mises stress [MPa]"
    assert ax_p.get_ylabel() == STRESS_LABELS["pressure_MPa"]
    lo, hi = ax.get_ylim()
    assert hi == 0.0 and lo == pytest.approx(1e3 * (depth[-1] + (depth[1] - depth[0]) / 2))
    h = x[1] - x[0]
    assert ax.get_xlim() == pytest.approx((x[0] - h / 2, x[-1] + h / 2))
    # contact bars on the surface: one per run of p > 0, spanning its cells
    p = stress_ds["pressure"].values[index]
    bars = [ln for ln in ax.get_lines() if ln.get_linewidth() >= 5]
    assert len(bars) == patches
    on = x[p > 0]
    xs = np.concatenate([ln.get_xdata() for ln in bars])
    assert xs.min() == pytest.approx(on.min() - h / 2) and xs.max() == pytest.approx(on.max() + h / 2)
    assert all(np.all(ln.get_ydata() == 0.0) for ln in bars)
    # the title quotes the largest value of the drawn field, its depth and x
    vm = stress_ds["von_mises"].values[index]
    iz, ix = np.unravel_index(np.argmax(vm), vm.shape)
    title = ax_p.get_title()
    assert f"max von Mises {vm[iz, ix]:.4g} MPa" in title
    assert f"depth {depth[iz] * 1e3:.4g} µm" in title and f"x = {x[ix]:.4g} mm" in title
    # the section is named by its y in mm, not by its index
    assert title.startswith(f"y = {stress_ds['y'].values[index]:.4g} mm, friction")
    assert "friction mu = 0.2" in title
    marker = [ln for ln in ax.get_lines() if ln.get_marker() == "x"][0]
    assert marker.get_xdata()[0] == x[ix]
    assert marker.get_ydata()[0] == pytest.approx(depth[iz] * 1e3, rel=1e-15)
    out = save_figure(fig, tmp_path / f"vm{index}.png", dpi=50)
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_unsolved_section_draws_a_notice(stress_ds, tmp_path):
    fig = von_mises_figure(stress_ds, 2)
    assert "not solved" in fig.axes[1].get_title()
    assert len(fig.axes) == 2  # no colour bar without a field
    save_figure(fig, tmp_path / "nan.png", dpi=40)


def test_errors(stress_ds):
    with pytest.raises(InputFormatError, match="--stress --fields"):
        von_mises_figure(stress_ds.drop_vars("von_mises"), 0)
    for bad in (3, -1, 1.0, True):
        with pytest.raises(SectionError, match="section index"):
            von_mises_figure(stress_ds, bad)
    assert math.isfinite(float(stress_ds["von_mises"].values[0].max()))


def _drawn_stretch(ax):
    """Depth scale over x scale of the axes as drawn (pixels per unit, from its box)."""
    box = ax.get_window_extent()
    (x0, x1), (z0, z1) = ax.get_xlim(), ax.get_ylim()
    return (box.height / abs(z1 - z0)) / (box.width / abs(x1 - x0))


def test_shallow_grid_says_the_depth_axis_is_stretched(stress_ds):
    # a grid 100 x shallower than the section is long: the label quotes the stretch,
    # measured here from the drawn axes box (depth shown in µm, x in mm: 1000 x apart)
    x = stress_ds["x"].values
    depth = depth_grid(0.004, 24)
    p = stress_ds["pressure"].values[0]
    vm = subsurface_stress(x, p, depth, poisson=0.3).von_mises
    ds = xr.Dataset({"von_mises": (("section", "depth", "x"), vm[None]),
                     "pressure": (("section", "x"), p[None]),
                     "y": (("section",), [0.25]), "row": (("section",), [7])},
                    coords={"x": ("x", x), "depth": ("depth", depth)})
    fig = von_mises_figure(ds, 0)
    ax = fig.axes[0]
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()  # the layout as saved, with the final label
    stretch = _drawn_stretch(ax) * 1e3  # µm on the depth axis, mm across
    assert 50 < stretch < 500
    label = ax.get_ylabel()
    assert label.split("\n")[1] == depth_exaggeration(stretch)
    assert label.split("\n")[1] == f"depth axis ×{float(f'{stretch:.2g}'):g} (stretched)"
    assert fig.axes[1].get_title().startswith("y = 0.25 mm (row 7): max von Mises")


def test_depth_exaggeration_text():
    assert depth_exaggeration(123.4) == "depth axis ×120 (stretched)"
    assert depth_exaggeration(0.25) == "depth axis ×0.25 (compressed)"
    assert depth_exaggeration(1.05) == ""
    assert depth_exaggeration(math.nan) == ""
