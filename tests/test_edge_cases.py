"""Physical edge cases that are not errors (issue 7, item 2) and failing sections that are
recorded while the run goes on (item 3).

Edge cases go through :func:`roughcli.solvers.solve_contact` for every backend that
imports; failing sections go through the CLI in process.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from conftest import small_heights_um, stderr_of, unwrap, write_csv

from roughcli.contact.kernel import InfluenceOperator, contact_modulus
from roughcli.solvers import solve_contact
from roughcli.solvers._common import (
    CHECK_FAILED,
    CONVERGED,
    FULL_CONTACT,
    INTERNAL_ERROR,
    NO_CONTACT,
    NOT_CONVERGED,
    STATUS_MESSAGES,
    SUCCESS_STATUSES,
    BackendResult,
)

E_PRIME = contact_modulus(210e9, 0.3, 210e9, 0.3)  # 230 769 MPa (SPEC Sec. 1)


SOLVERS = ["clarabel", "fast"]


def _op(n=64, h=0.01, reference_length=1.0):
    return InfluenceOperator(n, h, E_PRIME, reference_length, "free")


@pytest.fixture(params=SOLVERS)
def solver(request):
    return request.param


# --- item 2: physical edge cases -----------------------------------------------------


def test_no_contact_at_all(solver):
    op = _op()
    x = (np.arange(op.n) - (op.n - 1) / 2) * op.pixel_size
    gap = x**2 / (2 * 20.0) + 1e-4 * np.cos(40 * x)
    sol = solve_contact(op, gap, g0=1e-3, solver=solver)  # 1 um clear of the highest point
    assert sol.status == NO_CONTACT
    assert sol.message == "no contact"
    assert sol.success
    assert sol.force == 0.0
    assert np.all(sol.pressure == 0.0)
    assert not sol.contact.any()
    np.testing.assert_allclose(sol.final_gap, 1e-3 + gap)


def test_touching_exactly_is_no_contact(solver):
    op = _op(32)
    sol = solve_contact(op, np.zeros(op.n), g0=0.0, solver=solver)
    assert sol.status == NO_CONTACT
    assert sol.force == 0.0


def test_full_contact_over_the_whole_section(solver):
    op = _op(48)
    sol = solve_contact(op, np.zeros(op.n), g0=-1e-4, solver=solver)  # flat punch, 0.1 um
    assert sol.status == FULL_CONTACT
    assert sol.message == "full contact over the whole section"
    assert sol.success
    assert sol.contact.all()
    assert np.all(sol.pressure > 0)
    # the gap is closed everywhere: u = -g0 on every node, to the tolerance
    np.testing.assert_allclose(sol.final_gap, 0.0, atol=1e-9 * 1e-4)
    # a flat punch: the pressure is lowest at the middle and highest at the edges
    assert sol.pressure[0] > sol.pressure[op.n // 2]
    assert sol.pressure[-1] == pytest.approx(sol.pressure[0], rel=1e-6)
    assert sol.force == pytest.approx(op.pixel_size * sol.pressure.sum())
    assert sol.force > 0


def test_single_contact_node(solver):
    op = _op(41)
    k = 17
    shape = np.full(op.n, 1e-3)
    shape[k] = 0.0
    g0 = -1e-6
    sol = solve_contact(op, shape, g0=g0, solver=solver)
    assert sol.status == CONVERGED
    assert np.flatnonzero(sol.contact).tolist() == [k]
    k00 = op.column[0]
    # one node in contact: K_kk p_k = -g_k exactly
    assert sol.pressure[k] == pytest.approx(-g0 / k00, rel=1e-9)
    assert sol.force == pytest.approx(op.pixel_size * -g0 / k00, rel=1e-9)
    assert sol.final_gap[k] == pytest.approx(0.0, abs=1e-9 * 1e-6)
    assert np.all(np.delete(sol.final_gap, k) > 0)


def test_load_control_zero_load_is_no_contact(solver):
    op = _op(32)
    x = (np.arange(op.n) - (op.n - 1) / 2) * op.pixel_size
    sol = solve_contact(op, x**2 / 40.0, load=0.0, solver=solver)
    assert sol.status == NO_CONTACT
    assert sol.force == 0.0


def test_status_table_is_complete():
    assert STATUS_MESSAGES[NO_CONTACT] == "no contact"
    assert STATUS_MESSAGES[FULL_CONTACT] == "full contact over the whole section"
    assert STATUS_MESSAGES[NOT_CONVERGED] == "solver did not converge"


def _summary_json(result):
    return json.loads(result.stdout)


def test_edge_cases_reported_through_the_cli(cli, tmp_path):
    """A flat map pressed down is in full contact; lifted off it touches nowhere: exit 0."""
    flat = write_csv(tmp_path / "flat.csv", np.zeros((4, 32)))
    res = cli("solve", flat, "--sections", "0,0.01", "--g0", "-1e-4", "--format", "json",
              "-o", tmp_path / "full.nc")
    assert res.exit_code == 0, res.output
    rows = _summary_json(res)["sections"]
    assert [r["status_message"] for r in rows] == ["full contact over the whole section"] * 2
    assert all(r["contact_fraction"] == 1.0 for r in rows)
    res = cli("solve", flat, "--sections", "0", "--g0", "1e-4", "--format", "json",
              "-o", tmp_path / "none.nc")
    assert res.exit_code == 0, res.output
    (row,) = _summary_json(res)["sections"]
    assert row["status_message"] == "no contact"
    assert row["force"] == 0.0
    assert row["contact_fraction"] == 0.0
    assert row["contact_half_width"] == 0.0


# --- item 3: failing sections ----------------------------------------------------------


@pytest.fixture
def rough_csv(tmp_path):
    return write_csv(tmp_path / "rough.csv", small_heights_um())


def _open(path):
    import xarray as xr

    return xr.load_dataset(path, engine="h5netcdf")


def test_non_convergence_is_recorded_and_the_run_goes_on(cli, tmp_path, rough_csv):
    out = tmp_path / "r.nc"
    res = cli("solve", rough_csv, "--sections", "0,0.03,0.05", "--g0", "0", "--solver",
              "clarabel", "--max-iter", "1", "-o", out, "--workers", "1")
    assert res.exit_code == 0, res.output  # without --strict a failed section is not fatal
    ds = _open(out)
    assert ds.sizes["section"] == 3
    assert np.all(ds["status"].values == NOT_CONVERGED)
    for name in ("force", "max_pressure", "contact_length", "contact_fraction", "g0",
                 "max_penetration", "max_complementarity"):
        assert np.all(np.isnan(ds[name].values)), name
    assert np.all(np.isfinite(ds["highest_asperity"].values))  # known without a solve
    assert all(str(m).startswith("Clarabel returned status") for m in ds["status_message"].values)
    err = unwrap(stderr_of(res))  # rich wraps the line at 160 columns (see test_errors)
    assert re.search(r"roughcontact: warning: 3 of 3 sections failed: y = 0 mm \(Clarabel returned "
                     r"status .*\), y = 30 um \(.*\), y = 50 um \(.*\)", err), err


def test_strict_exits_1_and_still_writes(cli, tmp_path, rough_csv):
    out = tmp_path / "r.nc"
    res = cli("solve", rough_csv, "--sections", "0,0.03", "--g0", "0", "--max-iter", "1",
              "--solver", "clarabel", "--strict", "-o", out)
    assert res.exit_code == 1
    assert "Traceback" not in res.output
    assert "2 of 2 sections failed" in stderr_of(res)
    assert _open(out).sizes["section"] == 2


def test_strict_without_failures_exits_0(cli, tmp_path, rough_csv):
    res = cli("solve", rough_csv, "--sections", "0,0.03", "--g0", "0", "--strict", "-q",
              "-o", tmp_path / "r.nc")
    assert res.exit_code == 0, res.output
    assert "failed" not in stderr_of(res)


def _flaky_backend(monkeypatch, mode):
    """Make the 2nd section fail: raise (``raise``) or claim a wrong answer (``lie``)."""
    from roughcli.solvers._clarabel import ClarabelBackend

    real = ClarabelBackend.solve
    calls = []

    def solve(self, gap, *, g0, load):
        calls.append(1)
        if len(calls) == 2:
            if mode == "raise":
                raise np.linalg.LinAlgError("matrix is singular")
            good = real(self, gap, g0=g0, load=load)
            return BackendResult(-good.pressure - 1.0, good.g0, True, good.iterations)
        return real(self, gap, g0=g0, load=load)

    monkeypatch.setattr(ClarabelBackend, "solve", solve)


@pytest.mark.parametrize("mode, status, message", [
    # an exception escaping a backend is a bug, not a hard section: internal_error
    ("raise", INTERNAL_ERROR, r"internal error: a bug in roughcontact, rerun with --debug and "
                              r"report it \(LinAlgError: matrix is singular\)"),
    ("lie", CHECK_FAILED, r"post-solve check failed: negative pressure -?[0-9.e+]+ MPa(; .*)?"),
])
def test_one_failing_section_among_good_ones(cli, tmp_path, rough_csv, monkeypatch, mode,
                                             status, message):
    _flaky_backend(monkeypatch, mode)
    out = tmp_path / "r.nc"
    res = cli("solve", rough_csv, "--sections", "0,0.02,0.04", "--g0", "0", "--solver",
              "clarabel", "--workers", "1", "--format", "csv", "--strict", "-o", out)
    assert res.exit_code == 1
    ds = _open(out)
    codes = ds["status"].values.tolist()
    assert codes[0] == codes[2] == CONVERGED
    assert codes[1] not in SUCCESS_STATUSES
    assert re.fullmatch(message, str(ds["status_message"].values[1]))
    force = ds["force"].values
    assert math.isnan(force[1])
    assert force[0] > 0 and force[2] > 0
    # the summary (CSV on stdout) lists the failed section with its status
    lines = res.stdout.strip().splitlines()
    header = lines[0].split(",")
    row = dict(zip(header, lines[2].split(",")))
    assert row["status"] == str(codes[1])
    assert row["force"] == "nan"
    assert re.search(r"1 of 3 sections failed: y = 20 um \(" + message.split(":")[0],
                     unwrap(stderr_of(res)))
    assert codes[1] == status


def test_failed_fast_solver_is_recorded(tmp_path):
    """The fast backend reports non-convergence instead of returning a wrong answer."""
    op = _op(256, 0.002)
    rng = np.random.default_rng(5)
    gap = -np.abs(np.cumsum(rng.standard_normal(op.n))) * 1e-5
    sol = solve_contact(op, gap - gap.min(), g0=-2e-4, solver="fast", max_iter=1)
    if sol.status == NOT_CONVERGED:
        assert re.search(r"did not converge|stopped after 1 set update: the contact set was still changing", sol.message)
    else:  # converged in one set update: then the answer must pass the check
        assert sol.status in (CONVERGED, FULL_CONTACT)
        assert sol.max_penetration <= 1e-9 * 2e-4 * 10
