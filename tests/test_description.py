"""The typed run description (roughcli.description) and the faces generated from it.

- parity: every option of ``solve`` and ``sweep`` (walked from the click commands) is a
  keyword of the library API and back, and the API runs with each of them;
- the TOML keys of configs/default.toml are the description's, with its defaults;
- no option is declared twice: the run options of solve, batch and sweep are one table;
- a rigid counter-body (--modulus2 inf) and --contact-modulus give E' of SPEC Sec. 1 and
  the same sections as today's doubled-modulus trick;
- each rule is checked once, with one message.
"""

from __future__ import annotations

import math
import re
import tomllib

import numpy as np
import pytest
import typer
import xarray as xr
from conftest import CONFIGS, REPO, write_h5
from conftest import SAMPLE_DATA as SAMPLE

import roughcli
from roughcli import api
from roughcli.cli import app
from roughcli.description import PARAMS, SCHEMA, cli_params
from roughcli.errors import ParameterError
from roughcli.surface.heightmap import HeightMap


def _command(name):
    return typer.main.get_command(app).commands[name]


def _cli_options(name) -> set[str]:
    return {p.name for p in _command(name).params if p.param_type_name == "option"}


@pytest.mark.parametrize("command", ["solve", "sweep"])
def test_every_cli_option_is_an_api_keyword_and_back(command):
    cli = _cli_options(command) - api.CLI_ONLY
    assert cli == set(api.options_of(command)), (
        f"only on the CLI: {sorted(cli - set(api.options_of(command)))}; "
        f"only in the API: {sorted(set(api.options_of(command)) - cli)}")


def _profile_map():
    x = np.arange(64) * 0.01
    z = -0.001 * np.cos(2 * np.pi * x / 0.16) + 2e-4 * np.cos(2 * np.pi * x / 0.05)
    return HeightMap(np.vstack([z, 0.9 * z, 1.1 * z, z]), dx=0.01, dy=0.01,
                     metadata={"format": "array", "height_unit": "mm"})


#: a valid value of every option of solve/sweep, and what it sets in the result's attrs
#: (None: nothing to read back, the option is about reading a file or the run's shape)
VALUES = {
    "modulus1": (math.inf, None), "poisson1": (0.25, ("poisson1", 0.25)),
    "radius1": (20.0, ("radius1_mm", 20.0)), "hardness": (2500.0, ("hardness1_MPa", 2500.0)),
    "modulus2": (1e11, ("modulus2_Pa", 1e11)), "poisson2": (0.2, ("poisson2", 0.2)),
    "radius2": (50.0, ("radius2_mm", 50.0)),
    "contact_modulus": (1e5, ("contact_modulus_MPa", 1e5)),
    "g0": ("auto", ("g0_rule", "auto: 0.2 x Sq of the form-removed map (paper Sec. 3.2)")),
    "load": (1.0, ("load_N_per_mm", 1.0)), "mean_pressure": (10.0, ("mean_pressure_MPa", 10.0)),
    "reference_length": (2.0, ("reference_length_mm", 2.0)),
    "boundary": ("free", ("boundary", "free")), "solver": ("fast", ("solver", "fast")),
    "tol": (1e-8, ("solver_tol", 1e-8)), "max_iter": (50, ("solver_max_iter", 50)),
    "workers": (1, None), "memory_budget": (512.0, None),
    "pixel_size": (0.01, None), "height_unit": ("mm", None), "dataset": ("heights", None),
    "length_unit": ("mm", None), "decimal": (".", None), "channel": ("0", None),
    "resample": (True, None), "level": ("rows", ("levelling", "rows")),
    "missing": ("error", ("missing_policy", "error")), "max_gap": (3, ("missing_max_gap_points", 3)),
    "form": ("poly:2", ("form", "poly:2")), "lambda_c": (0.25, ("lambda_c_mm", 0.25)),
    "lambda_s": (0.05, ("lambda_s_mm", 0.05)),
    "filter_ends": ("discard", ("filter_ends", "discard")), "despike": (5.0, ("despike_sigma", 5.0)),
    "sections": ("0.01,0.02", None), "every": (2, None), "all_sections": (True, None),
    "stress": (True, ("stress_points", 100)), "stress_depth": (0.05, ("stress_depth_mm", 0.05)),
    "stress_points": (20, ("stress_points", 20)), "friction": (0.1, ("friction", 0.1)),
    "fields": (True, None), "compress": (True, None),
    "radius_y1": (100.0, ("radius_y1_mm", 100.0)), "radius_y2": (200.0, ("radius_y2_mm", 200.0)),
    "conductivity1": (50.0, ("conductivity1_W_per_m_K", 50.0)),
    "conductivity2": (40.0, ("conductivity2_W_per_m_K", 40.0)),
    "flow_factors": (True, None),
}
#: options that need another to make sense: given together with these
WITH = {"stress_depth": {"stress": True}, "stress_points": {"stress": True},
        "friction": {"stress": True}, "lambda_s": {}, "filter_ends": {"lambda_c": 0.25},
        "contact_modulus": {}, "radius_y1": {"areal": True}, "radius_y2": {"areal": True},
        "modulus1": {},
        # the conductance needs both conductivities and the exact stiffness (areal or sweep)
        "conductivity1": {"conductivity2": 40.0, "areal": True},
        "conductivity2": {"conductivity1": 50.0, "areal": True},
        "flow_factors": {"areal": True}}


def _api_call(command, name, value, tmp_path):
    extra = dict(WITH.get(name, {}))
    if name == "config":
        path = tmp_path / "run.toml"
        path.write_text("[solver]\ntol = 1e-7\n")
        return (path, ("solver_tol", 1e-7)), extra
    if name == "areal":
        return (True, ("mode", "areal")), extra
    if name in ("counter", "counter_shift"):  # a measured counter-face covering the map
        ring = np.random.default_rng(5).normal(0.0, 0.05, (6, 70))  # um
        path = write_h5(tmp_path / "ring.h5", ring, dx=0.01)
        if name == "counter":
            return (path, ("counter_file", str(path))), extra
        return ((-0.02, -0.01), ("counter_shift_mm", "-0.02, -0.01")), {"counter": path}
    return VALUES[name], extra


@pytest.mark.parametrize("name", sorted(set(api.options_of("solve")) - {"loads"}))
def test_solve_map_runs_with_every_solve_option(name, tmp_path):
    (value, check), extra = _api_call("solve", name, None, tmp_path)
    kwargs = {name: value, **extra}
    if kwargs.get("areal") and "mean_pressure" not in kwargs and "g0" not in kwargs:
        kwargs["mean_pressure"] = 1.0
    ds = roughcli.solve_map(_profile_map(), **kwargs)
    if check is not None:
        key, expected = check
        assert ds.attrs[key] == expected, (name, ds.attrs[key])
    if name == "stress":
        assert "max_von_mises" in ds
    if name == "fields":
        assert "pressure" in ds


@pytest.mark.parametrize("name", sorted(set(api.options_of("sweep"))
                                        - {"loads", "approaches", "mean_pressures"}))
def test_sweep_map_runs_with_every_sweep_option(name, tmp_path):
    (value, check), extra = _api_call("sweep", name, None, tmp_path)
    kwargs = {name: value, **extra}
    steps = ({"mean_pressures": [1.0, 2.0]} if kwargs.get("areal") else {"loads": [0.5, 1.0]})
    ds = roughcli.sweep_map(_profile_map(), **steps, **kwargs)
    assert ds.attrs["sweep_steps" if not kwargs.get("areal") else "mode"] is not None
    if check is not None and check[0] in ds.attrs:
        key, expected = check
        assert ds.attrs[key] == expected, (name, ds.attrs[key])


def test_the_api_refuses_what_the_command_does_not_take():
    with pytest.raises(ParameterError, match=r"unknown option\(s\) 'stress' of sweep"):
        roughcli.sweep_map(_profile_map(), loads=[1.0], stress=True)
    with pytest.raises(ParameterError, match=r"unknown option\(s\) 'modulus' of solve"):
        roughcli.solve_map(_profile_map(), modulus=1.0)
    # the API's messages name its keywords (the CLI's: --radius-y1/--radius-y2)
    with pytest.raises(ParameterError, match=r"`radius_y1`/`radius_y2` are the y-z radii"):
        roughcli.solve_map(_profile_map(), radius_y1=3.0)


def test_solve_map_with_hardness_stress_and_mean_pressure_is_the_cli(cli):
    """The options the API refused before issue 19, against the file the CLI writes."""
    args = dict(sections=[0.4], hardness=2500.0, stress=True, mean_pressure=40.0,
                form="poly:2", lambda_c=0.8)
    result = cli("solve", SAMPLE / "liner.h5", "--config", CONFIGS / "paper-liner.toml",
                 "--sections", "0.4", "--hardness", "2500", "--stress", "--mean-pressure", "40",
                 "--form", "poly:2", "--lambda-c", "0.8", "-o", "cli.nc", "-q")
    assert result.exit_code == 0, result.output
    ds = roughcli.solve_map(SAMPLE / "liner.h5", config=CONFIGS / "paper-liner.toml", **args)
    with xr.open_dataset(cli.folder / "cli.nc", engine="h5netcdf") as written:
        written = written.load()
    for name in ("force", "max_pressure", "max_von_mises", "plastic_length"):
        np.testing.assert_allclose(ds[name].values, written[name].values, rtol=1e-12)
    assert ds.attrs["hardness1_MPa"] == written.attrs["hardness1_MPa"] == 2500.0
    assert ds.attrs["mean_pressure_MPa"] == 40.0 and ds.attrs["form"] == "poly:2"


def test_default_toml_has_every_key_with_its_default():
    text = (CONFIGS / "default.toml").read_text(encoding="utf-8")
    data = tomllib.loads(text)
    # the keys set in the file, and the keys shown commented out ("# key = value")
    shown = {}
    table = None
    for line in text.splitlines():
        if m := re.match(r"^\[(\w+)\]", line):
            table = m.group(1)
        elif table and (m := re.match(r"^#? ?(\w+) = ", line)):
            shown.setdefault(table, set()).add(m.group(1))
    assert {t: set(keys) for t, keys in SCHEMA.items()} == shown
    for t, keys in data.items():
        for k, v in keys.items():
            default = SCHEMA[t][k][2]
            assert (float(v) if v == "inf" else v) == default, (t, k, v, default)


def test_run_options_are_declared_once_for_every_command():
    """solve, batch and sweep take the description's options from one table: the same
    flag, help and type wherever a command takes it, and no command declares one itself."""
    for command in ("solve", "batch", "sweep"):
        params = {p.name: p for p in _command(command).params}
        for p in cli_params(command):
            opt = params[p.name]
            assert (p.switch or p.flag).split("/")[0] in opt.opts, (command, p.name, opt.opts)
            assert opt.help == p.help_for(command)
    names = [p.name for p in PARAMS]
    assert len(names) == len(set(names))
    # the commands' own source declares no run option: one block, in roughcli.description
    for command in ("solve", "batch", "sweep"):
        source = (REPO / "roughcli" / "cli" / f"{command}.py").read_text(encoding="utf-8")
        for p in cli_params(command):
            assert not re.search(rf"^\s+{p.name}: Annotated", source, re.M), (command, p.name)


STEEL = dict(modulus1=210e9, poisson1=0.3)


def test_rigid_counter_body_is_the_doubled_modulus_trick(cli):
    """E' of a rigid flat on E1 (SPEC Sec. 1: (1 - nu2^2)/E2 -> 0) is 2 E1 / (1 - nu1^2), what
    two bodies of modulus 2 E1 and Poisson's ratio nu1 give; the sections agree."""
    e1, nu1 = 210e9, 0.3
    expected = 2 * e1 / (1 - nu1**2) / 1e6  # MPa, from SPEC Sec. 1, not from the code
    common = ["--config", CONFIGS / "paper-liner.toml", "--sections", "0.2,0.4", "-q"]
    rigid = cli("solve", SAMPLE / "liner.h5", *common, "--modulus1", str(e1), "--poisson1",
                str(nu1), "--modulus2", "inf", "-o", "rigid.nc")
    trick = cli("solve", SAMPLE / "liner.h5", *common, "--modulus1", str(2 * e1), "--poisson1",
                str(nu1), "--modulus2", str(2 * e1), "--poisson2", str(nu1), "-o", "trick.nc")
    given = cli("solve", SAMPLE / "liner.h5", *common, "--contact-modulus", repr(expected),
                "-o", "given.nc")
    for r in (rigid, trick, given):
        assert r.exit_code == 0, r.output
    opened = {}
    for name in ("rigid", "trick", "given"):
        with xr.open_dataset(cli.folder / f"{name}.nc", engine="h5netcdf") as ds:
            opened[name] = ds.load()
    for name, ds in opened.items():
        assert ds.attrs["contact_modulus_MPa"] == pytest.approx(expected, rel=1e-14), name
    for name in ("force", "max_pressure", "g0", "contact_length"):
        for other in ("trick", "given"):
            np.testing.assert_allclose(opened["rigid"][name].values, opened[other][name].values,
                                       rtol=1e-12, err_msg=f"{name} vs {other}")
    assert opened["given"].attrs["modulus1_Pa"] == "n/a (--contact-modulus given)"


def test_contact_modulus_excludes_the_moduli(cli):
    result = cli("solve", SAMPLE / "liner.h5", "--contact-modulus", "1e5", "--modulus2", "1e11",
                 "--sections", "0.4")
    assert result.exit_code == 2
    assert ("give either --contact-modulus (E' in MPa) or --modulus2 (Pa), not both"
            in " ".join(result.output.split()))


def test_hardness_is_checked_in_one_place_with_one_message():
    from roughcli.contact.kernel import InfluenceOperator
    from roughcli.solvers import make_solver
    from roughcli.solvers.areal import solve_areal

    expected = r"--hardness = -1\.0 MPa must be a positive pressure \(e\.g\. 2500"
    with pytest.raises(ParameterError, match=expected):
        roughcli.build_config(body1__hardness=-1.0)
    op = InfluenceOperator(16, 0.01, 1e5, 1.0, "free")
    with pytest.raises(ParameterError, match=r"`hardness` = -1\.0 MPa must be a positive"):
        make_solver(op, "fast", hardness=-1.0)
    from roughcli.contact.areal import ArealOperator

    aop = ArealOperator(8, 8, 0.01, 0.01, 1e5, "free")
    with pytest.raises(ParameterError, match=r"`hardness` = -1\.0 MPa must be a positive"):
        solve_areal(aop, np.zeros((8, 8)), g0=0.0, hardness=-1.0)
    # one definition of the rule in the package
    hits = [p.relative_to(REPO) for p in (REPO / "roughcli").rglob("*.py")
            if "must be a positive pressure" in p.read_text(encoding="utf-8")
            and "hardness" in p.read_text(encoding="utf-8")]
    assert [str(p) for p in hits] == ["roughcli/description.py"]


@pytest.mark.parametrize("extra", [{}, {"form": "poly:3"}, {"level": "rows", "form": "sphere"}])
def test_the_overview_removes_the_form_the_result_stores(extra):
    """plots/overview reads the form from the result (form, form_coefficients_mm) instead
    of refitting it: the levelled map it draws is, row for row, the height the run solved."""
    from roughcli.plots.overview import _levelled
    from roughcli.results.inputs import result_heightmap

    ds = roughcli.solve_map(SAMPLE / "liner.h5", sections=[0.2, 0.4], g0=1e-4, fields=True,
                            **extra)
    hm, why = result_heightmap(ds)
    assert hm is not None, why
    z = _levelled(ds, hm)
    for i, row in enumerate(ds.row.values):
        solved = ds.height.values[i]
        ok = np.isfinite(z[row])
        assert ok.mean() > 0.9
        np.testing.assert_allclose(z[row][ok], solved[ok], rtol=0, atol=1e-12 * np.ptp(solved))


def test_each_declared_attribute_records_its_parameter():
    """A parameter declared with ``attr`` reaches the result under that name, with its
    value (or its ``absent`` text): the name lives in the description only."""
    values = {"poisson1": 0.25, "radius1": 20.0, "hardness": 2500.0, "poisson2": 0.2,
              "radius2": 50.0, "boundary": "free", "solver": "fast", "tol": 1e-8,
              "level": "rows", "missing": "error", "max_gap": 3, "lambda_c": 0.25,
              "despike": 5.0, "stress": True, "stress_points": 20, "friction": 0.1}
    ds = roughcli.solve_map(_profile_map(), g0="auto", **values)
    section = [p for p in PARAMS if p.attr and "solve" in p.commands
               and not p.dotted.endswith("radius_y") and p.dotted != "solver.memory_budget"]
    for p in section:
        expected = values.get(p.name, p.absent if p.default is None else p.default)
        assert ds.attrs[p.attr] == expected, (p.attr, ds.attrs[p.attr], expected)
    areal = roughcli.solve_areal(_profile_map(), mean_pressure=1.0, radius_y1=100.0,
                                 memory_budget=512.0)
    for name, key in (("radius_y1", "radius_y1_mm"), ("memory_budget", "memory_budget_MiB")):
        assert areal.attrs[key] == {"radius_y1": 100.0, "memory_budget": 512.0}[name]
    assert areal.attrs["radius_y2_mm"] == math.inf and "hardness_MPa" not in areal.attrs
