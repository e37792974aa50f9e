"""Form removal and row levelling (roughcli.surface.form).

References: synthetic surfaces with known geometry written here (an exact circular
cylinder and sphere, not their parabolas; known polynomials), and numpy's ``lstsq`` /
``polyfit`` for the plane and the mean.
"""

from __future__ import annotations

import numpy as np
import pytest

from roughcli.errors import InputFormatError, ParameterError
from roughcli.surface.form import fit_form, fit_form_blocks, level_rows, parse_form


def grid(ny, nx, dx, dy):
    y = np.arange(ny)[:, None] * dy
    x = np.arange(nx)[None, :] * dx
    return np.broadcast_to(x, (ny, nx)), np.broadcast_to(y, (ny, nx))


def test_cylinder_x_radius_and_residual():
    """Bore of R = 50 mm (curves up), 2 mm map: parabola bias (3/14)(1/50)^2 = 0.009 %."""
    rng = np.random.default_rng(1)
    ny, nx, d = 201, 180, 0.01
    x, y = grid(ny, nx, d, d)
    r, y0 = 50.0, 0.7
    noise = 2e-4 * rng.standard_normal((ny, nx))
    z = (r - np.sqrt(r ** 2 - (y - y0) ** 2)) + 0.01 * x - 0.004 * y + 0.3 + noise
    f = fit_form(z, None, d, d, "cylinder-x")
    assert f.radius == pytest.approx(r, rel=1e-3)
    assert f.sq == pytest.approx(noise.std(), rel=0.01)
    assert f.parameters["slope_x"] == pytest.approx(0.01, rel=1e-3)
    # the axis: where the fitted parabola (with the y tilt) has its minimum
    assert f.parameters["axis_y"] == pytest.approx(y0 + 0.004 * r, abs=2e-3)


def test_cylinder_y_of_a_shaft_is_negative():
    rng = np.random.default_rng(2)
    ny, nx, d = 60, 400, 0.005
    x, y = grid(ny, nx, d, 0.02)
    r = 40.0
    noise = 1e-4 * rng.standard_normal((ny, nx))
    z = np.sqrt(r ** 2 - (x - 1.1) ** 2) - r + 0.002 * y + noise
    f = fit_form(z, None, d, 0.02, "cylinder-y")
    assert f.radius == pytest.approx(-r, rel=1e-3)
    assert f.sq == pytest.approx(noise.std(), rel=0.01)
    # a single profile (one row) takes cylinder-y as well
    p = fit_form(z[30], None, d, float("nan"), "cylinder-y")
    assert p.radius == pytest.approx(-r, rel=1e-3)


def test_sphere_radius_and_residual():
    rng = np.random.default_rng(3)
    n, d = 200, 0.005
    x, y = grid(n, n, d, d)
    r = 25.0  # a ball seen from above: curves down, R < 0
    noise = 1e-4 * rng.standard_normal((n, n))
    z = np.sqrt(r ** 2 - (x - 0.4) ** 2 - (y - 0.6) ** 2) + 0.003 * x + noise
    f = fit_form(z, None, d, d, "sphere")
    assert f.radius == pytest.approx(-r, rel=1e-3)
    assert f.sq == pytest.approx(noise.std(), rel=0.01)


@pytest.mark.parametrize("degree", [1, 3, 6])
def test_poly_recovers_a_known_polynomial(degree):
    rng = np.random.default_rng(degree)
    ny, nx, d = 40, 50, 0.02
    x, y = grid(ny, nx, d, d)
    z = np.zeros((ny, nx))
    for i in range(degree + 1):
        for j in range(degree + 1 - i):
            z += rng.uniform(-1, 1) * x ** i * y ** j
    valid = rng.random((ny, nx)) > 0.2
    f = fit_form(z, valid, d, d, f"poly:{degree}")
    assert len(f.terms) == (degree + 1) * (degree + 2) // 2
    scale = np.abs(z).max()
    assert np.abs(f.evaluate(np.arange(ny)) - z).max() <= 1e-11 * scale
    assert f.sq <= 1e-12 * scale


def _lstsq_plane(x, y, z, valid):
    """Least-squares plane z = c + a x + b y by numpy's lstsq (a second implementation)."""
    m = valid & np.isfinite(z)
    a = np.column_stack([np.ones(m.sum()), x[m], y[m]])
    coef, *_ = np.linalg.lstsq(a, z[m], rcond=None)
    r = z[m] - a @ coef
    return coef, float(np.sqrt(np.mean(r * r)))


def test_plane_and_mean_against_numpy_lstsq():
    rng = np.random.default_rng(4)
    ny, nx, dx, dy = 37, 53, 0.003, 0.011
    x, y = grid(ny, nx, dx, dy)
    z = 0.2 + 0.03 * x - 0.07 * y + 1e-3 * rng.standard_normal((ny, nx))
    valid = rng.random((ny, nx)) > 0.1
    z[~valid] = np.nan
    (c, a, b), sq = _lstsq_plane(x, y, z, valid)
    f = fit_form(z, valid, dx, dy, "plane")
    assert f.parameters["offset"] == pytest.approx(c, rel=1e-10, abs=1e-14)
    assert f.parameters["slope_x"] == pytest.approx(a, rel=1e-10)
    assert f.parameters["slope_y"] == pytest.approx(b, rel=1e-10)
    assert f.sq == pytest.approx(sq, rel=1e-9)
    rows = np.array([0, 5, 36])
    assert np.abs(f.evaluate(rows) - (c + a * x[rows] + b * y[rows])).max() <= 1e-13
    # a single profile (dy NaN)
    prof = fit_form(z[3], valid[3], dx, float("nan"), "plane")
    m = valid[3]
    slope, offset = np.polyfit(x[3][m], z[3][m], 1)
    assert prof.parameters["offset"] == pytest.approx(offset, rel=1e-10)
    assert prof.parameters["slope_x"] == pytest.approx(slope, rel=1e-10)
    # mean (--level mean): the mean of the valid heights
    mean = fit_form(z, valid, dx, dy, "mean")
    assert mean.evaluate([2])[0] == pytest.approx(np.full(nx, np.nanmean(z[valid])), rel=1e-12)


@pytest.mark.parametrize("kind", ["plane", "poly:4", "cylinder-x", "sphere", "none"])
def test_block_fit_equals_whole_fit(kind):
    rng = np.random.default_rng(5)
    ny, nx, d = 64, 70, 0.01
    x, y = grid(ny, nx, d, d)
    z = 0.1 * (x - 0.3) ** 2 + 0.05 * y ** 2 + 1e-3 * rng.standard_normal((ny, nx))
    valid = rng.random((ny, nx)) > 0.05
    whole = fit_form(z, valid, d, d, kind)
    blocks = [(np.arange(s, min(s + 7, ny)), z[s:s + 7], valid[s:s + 7]) for s in range(0, ny, 7)]
    part = fit_form_blocks(iter(blocks), (ny, nx), d, d, kind)
    assert np.allclose(part.coefficients, whole.coefficients, rtol=1e-12, atol=1e-15)
    assert part.sq == pytest.approx(whole.sq, rel=1e-12)
    assert part.count == whole.count == valid.sum()
    assert np.abs(part.evaluate([3, 40]) - whole.evaluate([3, 40])).max() <= 1e-15


def test_form_none_is_zero_and_reports_raw_rms():
    z = np.full((3, 4), 2.0)
    f = fit_form(z, None, 0.1, 0.1, "none")
    assert f.sq == pytest.approx(2.0) and not f.evaluate([0, 2]).any()


@pytest.mark.parametrize("kind, match", [
    ("cone", "must be one of"),
    ("poly:7", "from 1 to 6"),
    ("poly:x", "from 1 to 6"),
])
def test_parse_form_errors(kind, match):
    with pytest.raises(ParameterError, match=match):
        parse_form(kind)


def test_form_errors():
    z = np.zeros((1, 50))
    with pytest.raises(ParameterError, match="use cylinder-y"):
        fit_form(z, None, 0.1, float("nan"), "cylinder-x")
    with pytest.raises(ParameterError, match="sphere needs"):
        fit_form(z, None, 0.1, float("nan"), "sphere")
    with pytest.raises(InputFormatError, match="no valid points"):
        fit_form(np.full((3, 3), np.nan), None, 0.1, 0.1, "plane")
    valid = np.zeros((5, 5), bool)
    valid[2] = True  # all valid points on one line: y undetermined
    with pytest.raises(InputFormatError, match="do not determine"):
        fit_form(np.ones((5, 5)), valid, 0.1, 0.1, "plane")
    with pytest.raises(ParameterError, match="rows"):
        fit_form(np.ones((5, 5)), None, 0.1, 0.1, "plane").evaluate([5])


def test_level_rows_mean_median_line():
    nx, dx = 40, 0.01
    x = np.arange(nx) * dx
    c = np.array([0.1, -0.2, 0.05, 0.3, 0.0, -0.1])
    s = np.array([0.01, 0.0, -0.02, 0.005, 0.0, 0.03])
    base = np.sin(2 * np.pi * x / (nx * dx))  # zero mean over the row
    z = c[:, None] + base[None, :]
    got = level_rows(z, None, dx, "mean")
    assert np.allclose(got.offset, c, atol=1e-14) and not got.slope.any()
    assert np.allclose(got.heights, base[None, :], atol=1e-14)
    # median: robust to one tall feature per row
    zf = z.copy()
    zf[:, 5] += 10.0
    med = level_rows(zf, None, dx, "median")
    assert np.allclose(med.offset, c + np.median(base), atol=1e-14)
    # line: offsets and tilts removed exactly
    zl = c[:, None] + s[:, None] * x[None, :]
    valid = np.ones(zl.shape, bool)
    valid[2, :30] = False  # fewer points in one row
    valid[4] = False  # an empty row is left alone
    valid[5, 1:] = False  # one point: slope 0, offset its height
    line = level_rows(zl, valid, dx, "line")
    assert np.allclose(line.offset[:4], c[:4], atol=1e-13)
    assert np.allclose(line.slope[:4], s[:4], atol=1e-12)
    assert np.abs(line.heights[:4][valid[:4]]).max() < 1e-13
    assert line.offset[4] == 0.0 and line.slope[5] == 0.0 and line.heights[5, 0] == 0.0
    with pytest.raises(ParameterError, match="mean, median, line"):
        level_rows(z, None, dx, "poly")


@pytest.mark.parametrize("kind", ["plane", "poly:2", "sphere"])
def test_all_valid_and_masked_chunks_against_numpy_lstsq(monkeypatch, kind):
    """Chunks of three rows (CHUNK_POINTS = 3.3 rows): the chunks without invalid points
    take the fit's all-valid path, the others the masked one; together they give numpy's
    least squares on every valid point."""
    import roughcli.surface.form as form_module

    monkeypatch.setattr(form_module, "CHUNK_POINTS", 200)
    rng = np.random.default_rng(8)
    ny, nx, dx, dy = 23, 61, 0.004, 0.009
    x, y = grid(ny, nx, dx, dy)
    z = 0.3 + 0.02 * x - 0.05 * y + 0.4 * (x - 0.1) ** 2 + 0.4 * (y - 0.05) ** 2
    z = z + 1e-3 * rng.standard_normal((ny, nx))
    valid = np.ones((ny, nx), dtype=bool)
    valid[:6] = rng.random((6, nx)) > 0.2  # the first two chunks masked, and the sixth
    valid[16, 40:45] = False
    f = fit_form_blocks([(np.arange(ny), z, valid)], (ny, nx), dx, dy, kind)
    xc, yc = (nx - 1) * dx / 2, (ny - 1) * dy / 2
    cols = {"plane": [x ** 0, x, y], "poly:2": [x ** 0, x, y, x * x, x * y, y * y],
            "sphere": [x ** 0, x, y, (x - xc) ** 2 + (y - yc) ** 2]}[kind]
    a = np.column_stack([c[valid] for c in cols])
    coef, *_ = np.linalg.lstsq(a, z[valid], rcond=None)
    fitted = np.column_stack([c.ravel() for c in cols]) @ coef
    np.testing.assert_allclose(f.evaluate(np.arange(ny)).ravel(), fitted, rtol=0, atol=1e-13)
    r = z[valid] - a @ coef
    assert f.sq == pytest.approx(float(np.sqrt(np.mean(r * r))), rel=1e-10)
    assert f.count == valid.sum()
