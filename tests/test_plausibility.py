"""Material values that are valid but probably a unit slip warn (issue 20):
``--hardness 2.5`` (GPa meant) gave 100 % plastic contact without a word."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from roughcli.cli import app
from roughcli.plausibility import material_warnings

runner = CliRunner()


def test_steel_on_cast_iron_is_plausible():
    assert material_warnings(210e9, 113e9, 2500.0) == []
    assert material_warnings(1e6, 2e12, 50.0) == []  # the bounds themselves pass
    assert material_warnings(210e9, None, 1e5) == []


@pytest.mark.parametrize(("args", "message"), [
    ((210e9, 210e9, 2.5),
     "--hardness 2.5 MPa is implausibly small (expected 50 to 100000 MPa; below it nearly "
     "every contact yields): hardness is in MPa (2500 for grey cast iron), not GPa"),
    ((210e9, 210e9, 2.5e9),
     "--hardness 2.5e+09 MPa is implausibly large (expected 50 to 100000 MPa; diamond is "
     "about 1e5): hardness is in MPa (2500 for grey cast iron), not kPa or Pa"),
    ((210.0, 210e9, None),
     "--modulus1 210 Pa is implausibly small for a solid (expected 1e+06 to 2e+12 Pa): "
     "moduli are in Pa (210e9 for steel), not GPa or MPa"),
    ((210e9, 210e15, None),
     "--modulus2 2.1e+17 Pa is implausibly large (expected 1e+06 to 2e+12 Pa; diamond is "
     "1.05e12): moduli are in Pa (210e9 for steel)"),
])
def test_unit_slips_are_named(args, message):
    assert material_warnings(*args) == [message]


def test_cli_warns_of_hardness_in_gpa(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("# dx = 1 um\n# height_unit = um\n0 1 0 1 0 1 0 1\n1 0 1 0 1 0 1 0\n")
    r = runner.invoke(app, ["solve", str(p), "--load", "0.01", "--hardness", "2.5", "-q",
                            "-o", str(tmp_path / "r.nc")])
    assert r.exit_code == 0, r.output
    assert ("roughcontact: warning: --hardness 2.5 MPa is implausibly small (expected 50 to "
            "100000 MPa; below it nearly every contact yields): hardness is in MPa (2500 for "
            "grey cast iron), not GPa") in r.output
    r = runner.invoke(app, ["solve", str(p), "--load", "0.01", "--hardness", "2500", "-q",
                            "-o", str(tmp_path / "r2.nc")])
    assert r.exit_code == 0, r.output
    assert "implausibly" not in r.output
