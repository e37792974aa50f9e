"""Load sweeps (SPEC Sec. 12): closed forms over whole sweeps, exact stiffness against finite
differences of the solutions, warm-started steps against cold solves, kappa, the CLI.

Expected values come from closed forms written here (Hertz line contact, Westergaard),
from finite differences of the solutions, or from independent cold solves.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from conftest import stderr_of, write_h5
from typer.testing import CliRunner

REPO_SAMPLE = Path(__file__).resolve().parents[1]
E_PRIME = 210e3 / (1 - 0.3**2)  # MPa: steel on steel, E' = 2 / (2 (1 - nu^2) / E)
runner = CliRunner()


def _config(**values):
    from roughcli.config import build_config

    base = dict(body1__modulus=210e9, body1__poisson=0.3, body2__modulus=210e9,
                body2__poisson=0.3, input__level="none", solver__name="fast", solver__workers=1)
    return build_config(None, **(base | values))


def _profile_file(tmp_path, z_mm, dx_mm, name="profile.h5"):
    """Two identical rows (heights in mm) so the map has a y spacing; section 0 is solved."""
    z = np.vstack([z_mm, z_mm])
    return write_h5(tmp_path / name, {"heights": z},
                    attrs={"dx": dx_mm, "dy": dx_mm, "length_unit": "mm", "height_unit": "mm"})


def _self_affine(n, dx, hurst, rms, seed):
    """Seeded self-affine profile [mm]: PSD ~ q^-(1 + 2H), random phases, RMS ``rms``."""
    rng = np.random.default_rng(seed)
    q = np.fft.rfftfreq(n, d=dx)
    amp = np.zeros(q.size)
    amp[1:] = q[1:] ** (-(1 + 2 * hurst) / 2)
    z = np.fft.irfft(amp * np.exp(2j * np.pi * rng.random(q.size)), n=n)
    return z * rms / z.std()


# --- Hertz line contact over a sweep ----------------------------------------------------

HERTZ_N, HERTZ_L = 2048, 2.0  # nodes, section length [mm]
HERTZ_R = 1.0 / (1.0 / 20.0 + 1.0 / 50.0)  # SPEC Sec. 7: R1 = 20 mm, R2 = 50 mm
HERTZ_LOADS = [300.0, 500.0, 800.0, 1200.0, 1600.0]  # N/mm: b = 0.22 ... 0.50 mm


@pytest.fixture(scope="module")
def hertz_sweep(tmp_path_factory):
    from roughcli.runs.sweep import run_sweep

    path = _profile_file(tmp_path_factory.mktemp("hertz"), np.zeros(HERTZ_N),
                         HERTZ_L / HERTZ_N)
    # l = 1 mm > L/4 = 0.5 mm: K positive definite
    cfg = _config(body1__radius=20.0, body2__radius=50.0, loading__reference_length=1.0,
                  sections__positions=[0.0])
    return run_sweep(path, cfg, loads=HERTZ_LOADS)


def test_hertz_half_width_at_every_step(hertz_sweep):
    ds = hertz_sweep
    assert ds.sizes == {"section": 1, "step": len(HERTZ_LOADS)}
    assert np.all(ds["status"].values == 0)
    for j, load in enumerate(HERTZ_LOADS):
        b = math.sqrt(8 * load * HERTZ_R / (math.pi * E_PRIME))
        assert float(ds["force"][0, j]) == pytest.approx(load, rel=1e-9)
        assert float(ds["contact_half_width"][0, j]) == pytest.approx(b, rel=5e-3)
        # peak p0 = 2 F / (pi b) (same closed form; coarser, the peak node is discrete)
        assert float(ds["max_pressure"][0, j]) == pytest.approx(2 * load / (math.pi * b), rel=1e-2)


def test_hertz_curves_are_monotone(hertz_sweep):
    ds = hertz_sweep
    assert np.all(np.diff(ds["contact_fraction"].values[0]) > 0)
    assert np.all(np.diff(ds["g0"].values[0]) < 0)  # more load, bodies closer
    assert np.all(np.diff(ds["mean_gap"].values[0]) < 0)
    assert np.all(np.diff(ds["stiffness"].values[0]) > 0)


# --- Westergaard over a sweep ----------------------------------------------------------

W_N, W_W, W_D = 1024, 1.0, 1e-3  # nodes, wavelength = section length [mm], amplitude [mm]
W_FRACTIONS = [0.05, 0.2, 0.4, 0.6, 0.8]  # pbar / p*


def test_westergaard_half_width_follows_sin2_over_the_sweep(tmp_path):
    from roughcli.runs.sweep import run_sweep

    h = W_W / W_N
    x = (np.arange(W_N) - (W_N - 1) / 2.0) * h
    path = _profile_file(tmp_path, W_D * np.cos(2 * np.pi * x / W_W), h)
    p_star = math.pi * E_PRIME * W_D / (2 * W_W)  # SPEC Sec. 7: full contact pressure
    loads = [f * p_star * W_W for f in W_FRACTIONS]  # F = pbar w
    cfg = _config(body1__radius=math.inf, body2__radius=math.inf, loading__boundary="periodic",
                  sections__positions=[0.0])
    ds = run_sweep(path, cfg, loads=loads)
    assert np.all(ds["status"].values == 0)
    for j, f in enumerate(W_FRACTIONS):
        a = W_W / math.pi * math.asin(math.sqrt(f))  # pbar = p* sin^2(pi a / w)
        assert abs(float(ds["contact_half_width"][0, j]) - a) <= h
        assert float(ds["mean_gap"][0, j]) >= 0


# --- stiffness against finite differences ----------------------------------------------

def test_stiffness_matches_finite_differences_of_close_loads(tmp_path):
    from roughcli.runs.sweep import run_sweep

    path = _profile_file(tmp_path, np.zeros(HERTZ_N), HERTZ_L / HERTZ_N)
    cfg = _config(body1__radius=20.0, body2__radius=50.0, loading__reference_length=1.0,
                  sections__positions=[0.0])
    loads = [800.0, 800.0 * (1 + 1e-4)]
    ds = run_sweep(path, cfg, loads=loads)
    f, g0, k = ds["force"].values[0], ds["g0"].values[0], ds["stiffness"].values[0]
    assert ds["contact_fraction"].values[0, 0] == ds["contact_fraction"].values[0, 1]
    fd = (f[1] - f[0]) / (g0[0] - g0[1])  # dF / d(delta), delta = -g0
    assert k[0] == pytest.approx(fd, rel=1e-3)
    assert k[1] == pytest.approx(fd, rel=1e-3)
    assert ds["stiffness_fd_check"].values[0, 0] < 1e-3


def test_stiffness_matches_finite_differences_on_a_rough_section_displacement_control(tmp_path):
    from roughcli.runs.sweep import run_sweep

    n, dx = 1024, 1e-3  # L = 1.024 mm < 4 l
    z = _self_affine(n, dx, 0.8, 2e-4, seed=3)
    path = _profile_file(tmp_path, z, dx)
    cfg = _config(body1__radius=math.inf, body2__radius=math.inf, sections__positions=[0.0])
    top = float(z.max())  # g = g0 - z: the highest peak touches at g0 = top
    approaches = [top - 0.3e-4, top - 0.3e-4 - 1e-9]
    ds = run_sweep(path, cfg, approaches=approaches)
    f, k = ds["force"].values[0], ds["stiffness"].values[0]
    frac = ds["contact_fraction"].values[0]
    assert frac[0] == frac[1] and frac[0] > 0
    fd = (f[1] - f[0]) / (approaches[0] - approaches[1])
    assert k[0] == pytest.approx(fd, rel=1e-3)
    assert ds["stiffness_fd_check"].values[0, 0] < 1e-3


# --- warm start against cold solves ------------------------------------------------------

def test_warm_started_steps_equal_cold_solves(tmp_path):
    from roughcli.contact.kernel import InfluenceOperator
    from roughcli.runs.sweep import run_sweep
    from roughcli.solvers import solve_contact

    n, dx = 2048, 1e-3
    z = _self_affine(n, dx, 0.8, 2e-4, seed=11)
    path = _profile_file(tmp_path, z, dx)
    cfg = _config(body1__radius=math.inf, body2__radius=math.inf, sections__positions=[0.0])
    loads = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 10.0, 1.0]  # up and down again
    ds = run_sweep(path, cfg, loads=loads)
    op = InfluenceOperator(n, dx, E_PRIME, 1.0, "free")
    gap = -z  # flat bodies, no levelling: g = g0 - z
    for j, load in enumerate(loads):
        cold = solve_contact(op, gap, load=load, solver="fast")
        assert cold.success
        assert int(ds["status"][0, j]) == 0
        assert float(ds["force"][0, j]) == pytest.approx(cold.force, rel=1e-9)
        assert float(ds["contact_fraction"][0, j]) == cold.contact.sum() / n
        assert float(ds["g0"][0, j]) == pytest.approx(cold.g0, abs=1e-8 * np.ptp(z))
        assert float(ds["max_pressure"][0, j]) == pytest.approx(cold.pressure.max(), rel=1e-6)


def test_warm_start_gives_the_same_set_as_a_cold_solve_directly(tmp_path):
    from roughcli.contact.kernel import InfluenceOperator
    from roughcli.solvers import make_solver

    n, dx = 4096, 5e-4
    z = _self_affine(n, dx, 0.8, 2e-4, seed=5)
    op = InfluenceOperator(n, dx, E_PRIME, 1.0, "free")
    solver = make_solver(op, "fast", load_control=True)
    first = solver(-z, load=5.0)
    cold = solver(-z, load=8.0)
    warm = solver(-z, load=8.0, initial_pressure=first.pressure)
    assert cold.success and warm.success
    assert np.array_equal(cold.contact, warm.contact)
    assert warm.force == pytest.approx(cold.force, rel=1e-9)
    np.testing.assert_allclose(warm.pressure, cold.pressure, rtol=0,
                               atol=1e-6 * cold.pressure.max())


# --- kappa on a self-affine section ------------------------------------------------------

def test_kappa_on_a_self_affine_section(tmp_path, capsys):
    from roughcli.runs.sweep import run_sweep

    n, dx = 4096, 5e-4  # L = 2.048 mm < 4 l
    z = _self_affine(n, dx, 0.8, 1e-4, seed=2024)
    slope = float(np.sqrt(np.mean((np.diff(z) / dx) ** 2)))
    path = _profile_file(tmp_path, z, dx)
    length = n * dx
    # pbar / (E* h'rms) from 1e-3 to 3e-2: area fractions of roughly 0.2 % to 10 %
    loads = [c * 0.5 * E_PRIME * slope * length for c in np.geomspace(1e-3, 3e-2, 7)]
    cfg = _config(body1__radius=math.inf, body2__radius=math.inf, sections__positions=[0.0])
    ds = run_sweep(path, cfg, loads=loads)
    kappa = float(ds["kappa"][0])
    assert float(ds["rms_slope"][0]) == pytest.approx(slope, rel=1e-12)
    with capsys.disabled():
        print(f"\nkappa (1D, Hurst 0.8, seed 2024, {int(ds['kappa_points'][0])} points) "
              f"= {kappa:.4g}; contact fractions {np.round(ds['contact_fraction'].values[0], 4)}")
    assert math.isfinite(kappa) and kappa > 0
    assert int(ds["kappa_points"][0]) >= 3
    # the fit reproduced by hand: through the origin on the steps with fraction <= 0.1
    a = ds["contact_fraction"].values[0]
    xi = np.asarray(loads) / length / (0.5 * E_PRIME * slope)
    keep = (a > 0) & (a <= 0.1)
    assert kappa == pytest.approx(float(np.sum(xi[keep] * a[keep]) / np.sum(xi[keep] ** 2)),
                                  rel=1e-9)


# --- step parsing and bad input --------------------------------------------------------------

def test_parse_steps_forms():
    from roughcli.cli.sweep import parse_steps

    assert parse_steps("1,2,5", "--loads") == [1.0, 2.0, 5.0]
    log = parse_steps("1:100:log12", "--loads")
    assert len(log) == 12 and log[0] == pytest.approx(1) and log[-1] == pytest.approx(100)
    np.testing.assert_allclose(np.diff(np.log(log)), math.log(100) / 11)
    assert parse_steps("0:50:lin6", "--loads") == pytest.approx([0, 10, 20, 30, 40, 50])


@pytest.mark.parametrize("args, match", [
    (["--loads", "1:100:log1"], "logN or linN"),
    (["--loads", "1:100"], "START:STOP"),
    (["--loads", "0:100:log4"], "positive ends"),
    (["--loads", "1,x"], "'x' is not a number"),
    (["--loads", "-1,2"], "non-negative"),
    (["--loads", "1", "--approaches", "1e-4"], "exactly one of --loads"),
    ([], "exactly one of --loads"),
])
def test_sweep_bad_steps(tmp_path, args, match):
    from roughcli.cli import app

    liner = REPO_SAMPLE / "sample_data" / "liner.h5"
    res = runner.invoke(app, ["sweep", str(liner), *args, "-o", str(tmp_path / "s.nc")])
    assert res.exit_code == 2, res.output
    assert match in res.output
    assert not (tmp_path / "s.nc").exists()


def test_approach_sweep_of_a_long_section_is_refused(tmp_path):
    from roughcli.cli import app

    path = _profile_file(tmp_path, np.zeros(500), 0.01)  # L = 5 mm >= 4 l
    res = runner.invoke(app, ["sweep", str(path), "--approaches", "-1e-4,-2e-4",
                              "--radius1", "20", "-o", str(tmp_path / "s.nc")])
    assert res.exit_code == 2
    assert "not positive definite" in res.output and "--load" in res.output
    assert not (tmp_path / "s.nc").exists()


# --- the CLI end to end on the sample data ------------------------------------------------

@pytest.fixture(scope="module")
def liner_sweep(tmp_path_factory):
    from roughcli.cli import app

    out = tmp_path_factory.mktemp("liner") / "liner.sweep.nc"
    liner = REPO_SAMPLE / "sample_data" / "liner.h5"
    config = REPO_SAMPLE / "configs" / "paper-liner.toml"
    res = runner.invoke(app, ["sweep", str(liner), "--config", str(config), "--sections",
                              "0,0.4,0.8", "--loads", "5:50:log4", "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    return out


def test_liner_sweep_file_layout(liner_sweep):
    with xr.open_dataset(liner_sweep, engine="h5netcdf") as ds:
        ds = ds.load()
    assert ds.sizes == {"section": 3, "step": 4}
    np.testing.assert_allclose(ds["load"].values, np.geomspace(5, 50, 4))
    expected_units = {"force": "N/mm", "g0": "mm", "contact_fraction": "1",
                      "contact_half_width": "mm", "mean_gap": "mm", "max_pressure": "MPa",
                      "stiffness": "N/mm/mm", "status": "1", "stiffness_fd_check": "1"}
    for name, units in expected_units.items():
        assert ds[name].dims == ("section", "step")
        assert ds[name].attrs["units"] == units
    for name in ("rms_slope", "kappa", "kappa_points", "y", "row"):
        assert ds[name].dims == ("section",)
    for name in ds.variables:
        assert ("units" in ds[name].attrs) == (name != "status_message"), name  # text: none
        assert "long_name" in ds[name].attrs, name
    np.testing.assert_allclose(ds["force"].values, np.broadcast_to(ds["load"].values, (3, 4)),
                               rtol=1e-9)
    assert list(ds["row"].values) == [0, 351, 701]  # SPEC Sec. 5a: 0.4 mm -> row 351
    for key in ("source", "history", "input_sha256", "contact_modulus_MPa", "solver",
                "reference_length_mm", "stiffness_method", "kappa_fit"):
        assert key in ds.attrs
    assert ds.attrs["control"] == "load"
    assert np.all(ds["kappa"].values > 0)


def test_liner_summary_csv_parses_back_to_the_file(liner_sweep):
    from roughcli.cli import app

    res = runner.invoke(app, ["summary", str(liner_sweep), "--format", "csv"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    with xr.open_dataset(liner_sweep, engine="h5netcdf") as ds:
        ds = ds.load()
    assert len(rows) == 12
    for r in rows:
        i = [0, 351, 701].index(int(r["row"]))
        j = int(r["step"])
        for name in ("force", "g0", "contact_fraction", "mean_gap", "stiffness", "max_pressure"):
            assert float(r[name]) == float(ds[name].values[i, j])
        assert float(r["kappa"]) == float(ds["kappa"].values[i])
        assert float(r["load"]) == float(ds["load"].values[j])


def test_liner_summary_json_and_table(liner_sweep):
    import json

    from roughcli.cli import app

    res = runner.invoke(app, ["summary", str(liner_sweep), "-f", "json"])
    payload = json.loads(res.stdout)
    assert payload["units"]["stiffness"] == "N/mm/mm"
    assert len(payload["steps"]) == 12
    res = runner.invoke(app, ["summary", str(liner_sweep)])
    assert res.exit_code == 0 and res.stdout == "" and "kappa" in stderr_of(res)


def test_liner_plot_renders(liner_sweep, tmp_path):
    from roughcli.cli import app

    png = tmp_path / "sweep.png"
    res = runner.invoke(app, ["plot", str(liner_sweep), "-o", str(png), "-q"])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = runner.invoke(app, ["plot", str(liner_sweep), "--section", "0.4", "-o",
                              str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "sweep file" in res.output


@pytest.mark.parametrize("areal", [False, True])
def test_plot_of_a_sweep_without_contact(tmp_path, areal):
    """Every step apart (approaches below the highest asperity): the plot is written, its
    log panels say why they are empty, and the force panel shows the steps at F = 0
    (matplotlib raised 'Data cannot be log-scaled' while saving, a traceback)."""
    from roughcli.cli import app
    from roughcli.plots.curves import curves_figure

    liner = REPO_SAMPLE / "sample_data" / "liner.h5"
    config = REPO_SAMPLE / "configs" / "paper-liner.toml"
    out = tmp_path / "apart.nc"
    args = ["sweep", str(liner), "--config", str(config), "--approaches", "0.002,0.0015",
            "-o", str(out), "-q"] + (["--areal"] if areal else ["--sections", "0,0.4"])
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert (ds["force"].values == 0).all()
        fig = curves_figure(ds.load())
    empty = [ax for ax in fig.axes if any("nothing to show" in t.get_text() for t in ax.texts)]
    assert [ax.get_title() for ax in empty] == [
        ax.get_title() for ax in fig.axes if "approach" not in ax.get_xlabel()]
    assert not any("log axis" in ax.get_xlabel() for ax in empty)  # linear now
    # the table's step column is the requested g0 (positive = apart), and says so (its
    # header read "approach", which the plot's -g0 axis runs against)
    table = stderr_of(runner.invoke(app, ["summary", str(out)]))
    header = [ln for ln in table.splitlines() if ln.startswith("┃")]
    assert "g0 req." in header[0] and not any("approach" in ln for ln in header)
    png = tmp_path / "apart.png"
    res = runner.invoke(app, ["plot", str(out), "-o", str(png), "-q"])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("n_contact", [40, 1800])  # the dense path and the PCG path
def test_frozen_set_stiffness_against_a_dense_solve(n_contact):
    from roughcli.contact.kernel import InfluenceOperator
    from roughcli.solvers._fast import FastBackend

    n, dx = 3000, 1e-3
    op = InfluenceOperator(n, dx, E_PRIME, 1.0, "free")
    rng = np.random.default_rng(1)
    mask = np.zeros(n, dtype=bool)
    mask[np.sort(rng.choice(n, n_contact, replace=False))] = True
    kaa = op.dense()[np.ix_(mask, mask)]
    expected = dx * float(np.linalg.solve(kaa, np.ones(n_contact)).sum())  # h 1' K_AA^-1 1
    engine = FastBackend(op, tol=1e-9, max_iter=None)
    assert engine.frozen_set_stiffness(mask) == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("solver_name", ["fast", "clarabel"])
def test_section_solver_stiffness_of_a_solution_equals_a_dense_solve(solver_name):
    """SectionSolver.stiffness: the same exact number whichever backend solved."""
    from roughcli.contact.kernel import InfluenceOperator
    from roughcli.solvers import make_solver

    n, dx = 400, 2e-3
    op = InfluenceOperator(n, dx, E_PRIME, 1.0, "free")
    x = (np.arange(n) - (n - 1) / 2) * dx
    solver = make_solver(op, solver_name, load_control=True)
    sol = solver(x**2 / (2 * 20.0), load=200.0)
    assert sol.success and 0 < sol.contact.sum() < n
    kaa = op.dense()[np.ix_(sol.contact, sol.contact)]
    expected = dx * float(np.linalg.solve(kaa, np.ones(int(sol.contact.sum()))).sum())
    assert solver.stiffness(sol) == pytest.approx(expected, rel=1e-8)


def test_frozen_set_response_is_k_aa_inverse_one_after_a_solve():
    """q = K_AA^-1 1 on the contact set (from the solve's own Cholesky factor), 0 elsewhere."""
    from roughcli.contact.kernel import InfluenceOperator
    from roughcli.solvers import make_solver

    n, dx = 600, 2e-3
    op = InfluenceOperator(n, dx, E_PRIME, 1.0, "free")
    z = _self_affine(n, dx, 0.8, 2e-4, seed=5)
    solver = make_solver(op, "fast", load_control=True)
    sol = solver(-z, load=5.0)
    assert sol.success and 1 < sol.contact.sum() < 100
    k, q = solver.frozen_set_response(sol)
    a = sol.contact
    expected = np.linalg.solve(op.dense()[np.ix_(a, a)], np.ones(int(a.sum())))
    np.testing.assert_allclose(q[a], expected, rtol=1e-9)
    assert np.all(q[~a] == 0)
    assert k == pytest.approx(dx * expected.sum(), rel=1e-9)


def test_predicted_start_needs_fewer_set_updates_and_changes_no_answer(tmp_path):
    """The sweep's first-order start vs the plain warm start (previous pressure)."""
    from roughcli.runs.pipeline import build_solver, section_inputs
    from roughcli.runs.sweep import prepare_sweep, sweep_section

    n, dx = 2048, 1e-3
    path = _profile_file(tmp_path, _self_affine(n, dx, 0.8, 2e-4, seed=3), dx)
    loads = np.geomspace(1.0, 40.0, 10)
    cfg = _config(body1__radius=math.inf, body2__radius=math.inf, sections__positions=[0.0])
    prep = prepare_sweep(path, cfg, "load", loads)
    solver = build_solver(prep)
    swept = sweep_section(prep, solver, 0, "load", loads)["steps"]
    _, _, gap = section_inputs(prep, 0)
    previous, plain = None, []
    for load in loads:
        sol = solver(gap, load=float(load), initial_pressure=previous)
        previous = sol.pressure
        plain.append(sol)
    for rec, sol in zip(swept, plain, strict=True):
        assert rec["status"] == 0 and sol.success
        assert rec["contact_fraction"] == sol.contact.sum() / n
        assert rec["g0"] == pytest.approx(sol.g0, rel=1e-9, abs=1e-12)
    assert sum(r["iterations"] for r in swept[1:]) < sum(s.iterations for s in plain[1:])
