"""Missing-data policies of roughcli.surface.missing.fill_missing (--missing interpolate|error|drop)."""

from __future__ import annotations

import numpy as np
import pytest

from roughcli.errors import InputFormatError, ParameterError
from roughcli.surface.missing import MissingResult, fill_missing, runs_of_invalid

Z = np.array([0.0, 1.0, np.nan, np.nan, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])


def test_no_invalid_points_is_untouched():
    z = np.arange(5.0)
    r = fill_missing(z)
    assert isinstance(r, MissingResult)
    assert (r.n_invalid, r.n_filled, r.longest_run, r.skip, r.message) == (0, 0, 0, False, "")
    np.testing.assert_array_equal(r.heights, z)


def test_interpolate_linear_along_section():
    r = fill_missing(Z, label="section y = 0.2 mm")
    np.testing.assert_allclose(r.heights, np.arange(10.0))
    assert (r.n_invalid, r.n_filled, r.longest_run, r.skip) == (2, 2, 2, False)
    assert r.message == ("section y = 0.2 mm: filled 2 invalid points by linear interpolation "
                         "(longest run 2)")


def test_interpolate_uses_the_mask_and_ends_take_the_neighbour():
    z = np.array([3.0, 1.0, 2.0, 3.0, 4.0, 9.0])
    valid = np.array([False, True, True, True, True, False])
    r = fill_missing(z, valid)
    np.testing.assert_allclose(r.heights, [1.0, 1.0, 2.0, 3.0, 4.0, 4.0])
    assert r.n_filled == 2 and r.longest_run == 1


def test_interpolate_refuses_long_runs():
    z = np.arange(20.0)
    z[3:9] = np.nan  # 6 consecutive
    r = fill_missing(z, max_gap=5, dx=0.01, label="row 4")
    assert r.skip and r.n_filled == 0 and r.longest_run == 6
    assert "6 consecutive invalid points at x = 0.03 to 0.08 mm exceed --max-gap 5" in r.message
    assert np.isnan(r.heights[3:9]).all()
    r = fill_missing(z, max_gap=6)
    assert not r.skip and r.n_filled == 6
    np.testing.assert_allclose(r.heights, np.arange(20.0))


def test_mostly_invalid_is_skipped_whatever_the_policy():
    z = np.full(10, np.nan)
    z[[0, 9, 4, 5]] = 1.0  # 6 of 10 invalid
    for policy in ("interpolate", "drop"):
        r = fill_missing(z, policy=policy, max_gap=100)
        assert r.skip and "6 of 10 points (60%) are invalid, more than 50%" in r.message
    r = fill_missing(z, max_gap=100, max_invalid_fraction=0.7)
    assert not r.skip and r.n_filled == 6
    assert fill_missing(np.full(4, np.nan)).message == "section skipped: no valid point"


def test_error_policy_raises():
    with pytest.raises(InputFormatError, match="row 3 has 2 invalid points \\(longest run 2\\): use --missing interpolate"):
        fill_missing(Z, policy="error", label="row 3")
    r = fill_missing(np.arange(4.0), policy="error")
    assert not r.skip and r.n_invalid == 0
    # a section without one valid point is an error too, not a skipped section
    with pytest.raises(InputFormatError, match=r"^row 4 has no valid point: use --missing "
                       r"interpolate or --missing drop, or choose other sections$"):
        fill_missing(np.full(6, np.nan), policy="error", label="row 4")
    with pytest.raises(InputFormatError, match="row 5 has 6 invalid points"):
        fill_missing(np.r_[np.full(6, np.nan), np.ones(4)], policy="error", label="row 5")


def test_drop_policy_skips_the_section():
    r = fill_missing(Z, policy="drop", label="row 1")
    assert r.skip and r.n_filled == 0
    assert r.message == "row 1 skipped: 2 invalid points (--missing drop)"


def test_bad_arguments():
    with pytest.raises(ParameterError, match="`missing` must be one of interpolate, error, drop, got 'fill'"):
        fill_missing(Z, policy="fill")
    with pytest.raises(ParameterError, match="`max_gap` must be a non-negative"):
        fill_missing(Z, max_gap=-1)
    with pytest.raises(ParameterError, match="`max_invalid_fraction` must be in"):
        fill_missing(Z, max_invalid_fraction=1.5)
    with pytest.raises(ParameterError, match="`valid` has shape"):
        fill_missing(Z, valid=np.ones(3, dtype=bool))


def test_runs():
    assert runs_of_invalid(np.isnan(Z)) == [(2, 4)]
    assert runs_of_invalid(np.array([True, False, True, True])) == [(0, 1), (2, 4)]
    assert runs_of_invalid(np.zeros(3, dtype=bool)) == []


@pytest.mark.parametrize("policy", ["interpolate", "drop"])
def test_conditioned_rows_and_their_sq(policy):
    """condition_sections on a map of sines (whole periods, no form): rows without
    invalid points are solved as they are, a row with a short invalid run is filled
    (interpolate) or skipped (drop), and Sq is the RMS over the solved rows: a / sqrt(2)
    for the untouched rows."""
    from roughcli.surface.conditioning import condition_sections
    from roughcli.surface.form import fit_form_blocks

    ny, nx, dx, a = 6, 400, 0.001, 2e-4
    x = np.arange(nx) * dx
    z = np.tile(a * np.sin(2 * np.pi * x / (40 * dx)), (ny, 1))
    valid = np.ones((ny, nx), dtype=bool)
    valid[2, 100:103] = False  # at zero crossings' neighbours: filled by the chord
    form = fit_form_blocks([(np.arange(ny), z, valid)], (ny, nx), dx, dx, "none")
    rows = np.arange(ny)
    c = condition_sections(form, rows, z, valid, dx=dx, dy=dx, level="none",
                           missing=policy, max_gap=5)
    for k in (0, 1, 3, 4, 5):
        np.testing.assert_array_equal(c.missing[k].heights, z[k])
        assert c.missing[k].n_invalid == 0 and not c.missing[k].skip
    filled = c.missing[2]
    assert filled.skip == (policy == "drop") and filled.n_invalid == 3
    if policy == "drop":
        assert c.sq == pytest.approx(a / np.sqrt(2), rel=1e-12)
    else:
        h = filled.heights
        np.testing.assert_allclose(h[100:103], np.interp([100, 101, 102], [99, 103],
                                                         z[2, [99, 103]]), rtol=1e-14)
        expected = np.sqrt((5 * nx * a * a / 2 + (h * h).sum()) / (ny * nx))
        assert c.sq == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ParameterError, match="`missing` must be one of"):  # every row valid
        condition_sections(form, rows, z, np.ones_like(valid), dx=dx, dy=dx, level="none",
                           missing="ignore", max_gap=5)
