"""The library API (roughcli.solve_map, roughcli.solve_profile) and the README example.

solve_map must return the Dataset the CLI writes; solve_profile is checked against
SPEC Sec. 7's Table 2 (the paper's wavy profile, written out here) and the README's
code block is parsed out of README.md and run.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import xarray as xr
from conftest import CONFIGS, REPO
from conftest import SAMPLE_DATA as SAMPLE

import roughcli
from roughcli.errors import ParameterError, RoughContactError

#: SPEC Sec. 7, reproduced column at N = 64: force [N/mm], max pressure [MPa].
SPEC_N64 = (856.7, 2939.0)


def test_solve_map_returns_the_dataset_the_cli_writes(cli):
    args = ["--config", CONFIGS / "paper-liner.toml", "--sections", "0.2,0.4", "--fields"]
    result = cli("solve", SAMPLE / "liner.h5", *args, "-o", "cli.nc", "-q")
    assert result.exit_code == 0, result.output
    ds = roughcli.solve_map(SAMPLE / "liner.h5", sections=[0.2, 0.4],
                            config=CONFIGS / "paper-liner.toml", fields=True)
    with xr.open_dataset(cli.folder / "cli.nc", engine="h5netcdf") as written:
        written = written.load()
    assert set(ds.variables) == set(written.variables)
    for name in ds.variables:
        if name in ("solve_time", "status_message"):
            continue
        xr.testing.assert_allclose(ds[name].reset_coords(drop=True),
                                   written[name].reset_coords(drop=True), rtol=1e-12)
    assert list(ds.status_message.values) == list(written.status_message.values)
    skip = {"history"}
    assert {k: str(v) for k, v in ds.attrs.items() if k not in skip} == \
        {k: str(v) for k, v in written.attrs.items() if k not in skip}


def test_solve_profile_reproduces_table2_at_64():
    x = np.linspace(-1.0, 1.0, 64)
    ds = roughcli.solve_profile(x, -0.001 * np.cos(50 * x), g0=-0.01, radius=20.0,
                                counter_radius=50.0, level="none", reference_length=1.0)
    assert ds.sizes["section"] == 1 and "pressure" in ds
    assert ds.force.item() == pytest.approx(SPEC_N64[0], rel=1e-3)
    assert ds.max_pressure.item() == pytest.approx(SPEC_N64[1], rel=5e-3)
    assert ds.attrs["solver"] == "fast"
    assert ds.attrs["input_sha256"] == "n/a (in-memory height map)"


@pytest.mark.parametrize("call, message", [
    (lambda: roughcli.solve_map(SAMPLE / "liner.h5", sections="0.1", modulus1=-5.0),
     "`modulus1` = -5.0 Pa is not a positive Young's modulus (give it in Pa, e.g. 210e9 "
     "for steel)"),
    (lambda: roughcli.solve_map(SAMPLE / "liner.h5", sections="0.1", lambda_c=-1.0),
     "`lambda_c` = -1.0 mm must be a positive length"),
    (lambda: roughcli.solve_map(SAMPLE / "liner.h5", sections="0.1,5"),
     "`sections`: section y = 5 mm is outside the map: valid positions are 0 to 0.8 mm"),
    (lambda: roughcli.sweep_map(SAMPLE / "liner.h5", sections="0.1", loads="1:x"),
     "`loads` '1:x': a range is START:STOP:logN or linN"),
    (lambda: roughcli.sweep_map(SAMPLE / "liner.h5", sections="0.1", loads=[1, 2],
                                poisson1=0.7),
     "`poisson1` = 0.7 is outside (-1, 0.5]: give Poisson's ratio, e.g. 0.3 for steel, 0.5 "
     "for rubber"),
    (lambda: roughcli.solve_profile(np.linspace(0, 1, 8), np.zeros(8), load=1.0,
                                    modulus=-5.0),
     "`modulus` = -5.0 Pa is not a positive Young's modulus (give it in Pa, e.g. 210e9 "
     "for steel)"),
    (lambda: roughcli.solve_profile(np.linspace(0, 1, 8), np.zeros(8), load=1.0,
                                    counter_radius=-1.0),
     "`counter_radius` = -1.0 mm must be positive (inf for a flat body)"),
])
def test_a_refusal_names_the_keyword_given(call, message):
    # the API's keywords, not the config keys (body1.modulus) or the CLI's flags
    with pytest.raises(RoughContactError) as info:
        call()
    assert str(info.value) == message


def test_solve_profile_refuses_bad_arguments():
    x = np.linspace(0, 1, 8)
    with pytest.raises(ParameterError, match="exactly one of `g0`"):
        roughcli.solve_profile(x, np.zeros(8))
    with pytest.raises(ParameterError, match="uniform spacing"):
        roughcli.solve_profile(x**2, np.zeros(8), load=1.0)
    with pytest.raises(ParameterError, match="unknown option"):
        roughcli.solve_map(SAMPLE / "liner.h5", sections=[0.4], modulus=1.0)


def _readme_example() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Library API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs(monkeypatch, capsys):
    code = _readme_example()
    assert len(code.strip().splitlines()) <= 6
    monkeypatch.chdir(REPO)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102
    ds, wavy = namespace["ds"], namespace["wavy"]
    assert ds.sizes["section"] == 1 and int(ds.row.item()) == 351
    assert wavy.force.item() == pytest.approx(SPEC_N64[0], rel=1e-3)
    assert capsys.readouterr().out.strip()  # it prints the forces
