"""``inspect`` says what its numbers are: limits with units, and which mass is which (issue 8, item 7)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exsce.cli import main

URDF = Path(__file__).resolve().parent / "data" / "urdf" / "point_mass_on_axis.urdf"
# masses written in the file: base 3 kg (the root); l1 2 kg, l2 1 kg, l3 0.5 kg (moved by joints)
BASE_KG, MOVING_KG = 3.0, 2.0 + 1.0 + 0.5


def _line(text: str, joint: str) -> str:
    return next(line for line in text.splitlines() if line.split()[1:2] == [joint])


def test_text_limits_carry_their_units(capsys) -> None:
    assert main(["inspect", "-q", "--urdf", str(URDF)]) == 0
    out = capsys.readouterr().out
    assert _line(out, "j1").endswith("[-2, 2] rad  v <= 1 rad/s  effort <= 10 N·m")
    assert _line(out, "j2").endswith("[0, 0.5] m  v <= 0.2 m/s  effort <= 50 N")


def test_text_names_the_moving_and_the_fixed_mass(capsys) -> None:
    assert main(["inspect", "-q", "--urdf", str(URDF)]) == 0
    out = capsys.readouterr().out
    assert f"mass:       {MOVING_KG:g} kg moved by the joints (JSON total_mass and moving_mass)" in out
    assert f"{BASE_KG:g} kg in the root and the bodies fixed to it (JSON base_mass" in out


def test_json_gives_both_masses_and_the_units(capsys) -> None:
    assert main(["inspect", "-q", "--json", "--urdf", str(URDF)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["moving_mass"] == data["total_mass"] == MOVING_KG
    assert data["base_mass"] == BASE_KG
    assert data["units"]["revolute limits"] == {"lower": "rad", "upper": "rad", "velocity": "rad/s", "effort": "N·m"}
    assert data["units"]["prismatic limits"] == {"lower": "m", "upper": "m", "velocity": "m/s", "effort": "N"}


def test_inspect_help_explains_the_masses(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "total_mass = moving_mass" in capsys.readouterr().out
