"""``roughcontact verify`` and roughcli.runs.verify.run_checks.

The expected numbers are SPEC Sec. 7's table, written here (not imported from the module
under test): N -> (paper's force [N/mm], reproduced force, paper's max pressure [MPa],
reproduced max pressure).
"""

from __future__ import annotations

import csv
import io
import json

import pytest
from conftest import invoke, stderr_of
from typer.testing import CliRunner

import roughcli.cli.verify  # noqa: F401  (registers `verify` on the app)
import roughcli.runs.verify as verify_mod
from roughcli.cli._app import app
from roughcli.errors import ParameterError
from roughcli.runs.verify import Check, run_checks
from roughcli.solvers import DEFAULT_SOLVER
from roughcli.solvers._fast import FastBackend

SPEC_TABLE2 = {
    64: (856.7, 856.7, 2936.0, 2939.0),
    256: (851.2, 851.2, 3991.0, 3991.0),
    1024: (851.2, 851.1, 4036.0, 4036.0),
}


@pytest.fixture(scope="module")
def fast_checks():
    return run_checks("fast")


def test_every_check_passes_with_the_fast_solver(fast_checks):
    failed = [c for c in fast_checks if not c.passed]
    assert not failed, failed
    # the 1D solver's checks name it; the areal solver and the stress have one implementation
    assert {c.solver for c in fast_checks} == {"fast", "areal", "stress"}
    assert {c.note for c in fast_checks} == {""}
    cases = " ".join(c.case for c in fast_checks)
    for needle in ("Hertz, free, load control, N=4096", "2a/w=0.2, N=4096", "2a/w=0.5, N=4096",
                   "Table 2, displacement control, N=64", "N=256", "N=1024",
                   "l=1 vs 10 mm", "l=1 vs 100 mm", "capped cylinder section",
                   "capped rough map", "Hertz line stiffness", "Hertz sphere stiffness",
                   "Love cell kernel", "vs dense Love sum", "Hertz sphere, free, load control",
                   "rough map, free, displacement control", "McEwen", "sliding Hertz line"):
        assert needle in cases
    groups = {"fast": 18 + 2 + 1, "areal": 3 + 1 + 4 + 2 + 2 + 2, "stress": 7}
    for solver, count in groups.items():
        assert sum(c.solver == solver for c in fast_checks) == count, solver


def test_love_values_are_spec_sec_9():
    # SPEC Sec. 9, written here: a square cell at its own centre 2.244399 a, a = 1, b = 0.5
    # at (0.3, 0.1) 1.493961 and at (2.0, 1.5) 0.2612856 (E* = 1)
    assert list(verify_mod.LOVE_VALUES.values()) == pytest.approx(
        [2.244399, 1.493961, 0.2612856], abs=1e-6)
    assert verify_mod.DOCUMENTED_TOL == 1e-9  # README: --tol default


def _failed(checks):
    return [f"{c.case} | {c.quantity}" for c in checks if not c.passed]


def _wrap(monkeypatch, module, name, make):
    monkeypatch.setattr(module, name, make(getattr(module, name)))


# One fault each, as issue 19 lists them: every one must fail the group that owns it.
def test_verify_fails_with_a_scaled_love_kernel(monkeypatch):
    import roughcli.contact.areal as areal

    _wrap(monkeypatch, areal, "love_influence", lambda f: lambda *a, **k: 1.02 * f(*a, **k))
    failed = _failed(verify_mod.check_areal_operator())
    assert len(failed) == 3 and all("Love cell kernel" in f for f in failed), failed


def test_verify_fails_with_a_loosened_areal_tolerance(monkeypatch):
    import roughcli.solvers.areal as sa

    def loose(f):
        return lambda *a, tol=1e-9, **k: f(*a, tol=100 * tol, **k)

    _wrap(monkeypatch, sa, "solve_areal", loose)
    failed = _failed(verify_mod.check_areal_solver())
    assert failed == ["Hertz sphere, free, load control, 128^2 (areal) | "
                      "max gap residual / max interference [1]"], failed


def _cap_at_1_01_h(f):
    """``f`` with its hardness cap 1 % high."""
    return lambda *a, hardness=None, **k: f(
        *a, hardness=None if hardness is None else 1.01 * hardness, **k)


def test_verify_fails_with_the_areal_cap_at_1_01_h(monkeypatch):
    import roughcli.solvers.areal as sa

    _wrap(monkeypatch, sa, "solve_areal", _cap_at_1_01_h)
    failed = _failed(verify_mod.check_hardness())
    assert failed and all("capped rough map" in f for f in failed), failed


def test_verify_fails_with_the_section_cap_at_1_01_h(monkeypatch):
    _wrap(monkeypatch, verify_mod, "make_solver", _cap_at_1_01_h)
    failed = _failed(verify_mod.check_hardness())
    assert failed and all("capped cylinder section" in f for f in failed), failed


def test_verify_fails_with_the_friction_sign_flipped(monkeypatch):
    import roughcli.contact.stress as stress

    def flipped(f):
        return lambda *a, friction=0.0, **k: f(*a, friction=-friction, **k)

    _wrap(monkeypatch, stress, "subsurface_stress", flipped)
    assert _failed(verify_mod.check_stress()) == [
        "sliding Hertz line, mu=0.25, surface inside the contact | "
        "max|sigma_x - Johnson 7.2| / p0 [1]"]


def test_verify_fails_with_the_sweep_stiffness_x1_01(monkeypatch):
    import roughcli.solvers.areal as sa
    from roughcli.solvers import SectionSolver

    original = SectionSolver.frozen_set_response
    monkeypatch.setattr(SectionSolver, "frozen_set_response",
                        lambda self, s: (lambda k, r: (1.01 * k, r))(*original(self, s)))
    assert _failed(verify_mod.check_sweeps()) == [
        "Hertz line stiffness, displacement control, N=1024 (fast) | "
        "k [N/mm/mm] vs central difference"]
    monkeypatch.setattr(SectionSolver, "frozen_set_response", original)
    _wrap(monkeypatch, sa, "areal_stiffness",
          lambda f: lambda *a, **k: (lambda s, r: (1.01 * s, r))(*f(*a, **k)))
    assert _failed(verify_mod.check_sweeps()) == [
        "Hertz sphere stiffness, 128^2 (areal) | k [N/mm] vs central difference"]


@pytest.mark.slow
def test_every_listed_fault_fails_verify_in_a_patched_copy():
    """scripts/verify_faults.py edits a copy of the package per fault and runs the CLI."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "scripts" / "verify_faults.py"), str(root)],
                         capture_output=True, text=True, check=True).stdout
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 8, out
    assert all(": exit 1," in ln and " 0 of " not in ln for ln in lines), out


def test_verify_checks_the_solver_solve_uses_by_default():
    # the whole app (conftest.invoke): `solve` is registered only by roughcli.cli's import,
    # so with the bare _app this test passed only after another test had imported it
    assert DEFAULT_SOLVER == "fast"
    result = invoke("solve", "--help")
    assert "default: fast" in result.output


def test_table2_against_spec(fast_checks):
    rows = [c for c in fast_checks if c.case.startswith("Table 2")]
    assert [c.paper for c in rows] == [v for n in (64, 256, 1024)
                                       for v in (SPEC_TABLE2[n][0], SPEC_TABLE2[n][2])]
    assert [c.reference for c in rows] == [v for n in (64, 256, 1024)
                                           for v in (SPEC_TABLE2[n][1], SPEC_TABLE2[n][3])]
    by = {(c.case.split("N=")[1].split()[0], c.quantity): c.computed for c in rows}
    for n in (64, 256, 1024):
        assert by[(str(n), "force [N/mm]")] == pytest.approx(SPEC_TABLE2[n][1], rel=1e-3)
        assert by[(str(n), "max pressure [MPa]")] == pytest.approx(SPEC_TABLE2[n][3], rel=5e-3)


def test_clarabel_runs_at_1024_and_passes():
    checks = run_checks("clarabel", groups=["sections", "hardness", "sweeps"])
    assert all(c.passed for c in checks), [c for c in checks if not c.passed]
    assert "Hertz, free, load control, N=1024 (clarabel)" in {c.case for c in checks}
    assert {c.solver for c in checks} == {"clarabel", "areal"}  # the sphere's stiffness


def test_a_wrong_fast_solver_fails_verify_with_no_fallback(monkeypatch):
    """0.1 % too much pressure in the fast backend: verify names fast and exits 1."""
    original = FastBackend.solve

    def off_by_a_tenth_of_a_percent(self, gap, *, g0, load):
        r = original(self, gap, g0=g0, load=load)
        return type(r)(r.pressure * 1.001, r.g0, r.converged, r.iterations, r.message)

    monkeypatch.setattr(FastBackend, "solve", off_by_a_tenth_of_a_percent)
    result = CliRunner().invoke(app, ["verify"])
    assert result.exit_code == 1, result.output
    assert "FAIL" in stderr_of(result) and "solver fast" in stderr_of(result)
    # under load control the post-check sees the force miss the load: the solve does not
    # count, whatever its pressure peak looks like
    checks = run_checks("fast", groups=["sections"])
    hertz = [c for c in checks if c.case.startswith("Hertz")]
    assert all(not c.passed and "post-solve check failed" in c.note for c in hertz), hertz


def test_a_raising_fast_solver_fails_verify(monkeypatch):
    def broken(self, gap, *, g0, load):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(FastBackend, "solve", broken)
    checks = [c for c in run_checks("fast", groups=["sections", "hardness", "sweeps"])
              if c.solver == "fast"]  # (the sweeps group also checks the areal stiffness)
    assert len(checks) == 21 and not any(c.passed for c in checks)


def test_unknown_solver_and_group():
    with pytest.raises(ParameterError, match="`solver` must be 'fast' or 'clarabel'"):
        run_checks("cplex")
    with pytest.raises(ParameterError, match="unknown check group.s. plasticity: choose from "
                       "sections, hardness"):
        run_checks("fast", groups=["plasticity"])


def _fake(passed):
    return [Check("Hertz, free, load control, N=8 (fast)", "p0 [MPa]", 1.0,
                  1.0 if passed else 2.0, 0.0 if passed else 1.0, 5e-3, passed, "fast")]


@pytest.mark.parametrize("args", [["--format", "json"], ["--json"]])
def test_cli_json_on_stdout(args, monkeypatch):
    monkeypatch.setattr(verify_mod, "run_checks", lambda solver: _fake(True))
    result = CliRunner().invoke(app, ["verify", *args])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["passed"] is True and payload["solver"] == "fast"
    assert set(payload["checks"][0]) >= {"case", "quantity", "reference", "computed",
                                         "rel_error", "tolerance", "passed", "solver", "paper"}
    assert "1 of 1 checks passed" in stderr_of(result)


def test_cli_csv_on_stdout(monkeypatch):
    monkeypatch.setattr(verify_mod, "run_checks", lambda solver: _fake(False))
    result = CliRunner().invoke(app, ["verify", "--format", "csv"])
    assert result.exit_code == 1
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert rows[0]["quantity"] == "p0 [MPa]" and rows[0]["passed"] == "False"


def test_cli_table_on_stderr_and_exit_code_on_failure(monkeypatch):
    monkeypatch.setattr(verify_mod, "run_checks", lambda solver: _fake(False))
    result = CliRunner().invoke(app, ["verify"])
    assert result.exit_code == 1
    assert result.stdout == ""
    assert "FAIL" in stderr_of(result) and "0 of 1 checks passed" in stderr_of(result)
    monkeypatch.setattr(verify_mod, "run_checks", lambda solver: _fake(True))
    result = CliRunner().invoke(app, ["verify", "--solver", "clarabel"])
    assert result.exit_code == 0
    assert "pass" in stderr_of(result) and "1 of 1 checks passed" in stderr_of(result)


def test_cli_bad_solver_choice():
    result = CliRunner().invoke(app, ["verify", "--solver", "cplex"])
    assert result.exit_code == 2
