"""exsce-gen validate / inspect / import-urdf on the embedded robot and on files."""

from __future__ import annotations

import json
import subprocess
import sys

from exsce.cli import main

from conftest import reference


def test_validate_default_robot(capsys):
    assert main(["validate"]) == 0
    assert "valid: gen3: 7 DoF" in capsys.readouterr().out


def test_inspect_json_has_the_documented_keys(capsys):
    assert main(["inspect", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["dof"] == 7
    assert abs(data["total_mass"] - 6.353) < 1e-12
    assert {"name", "type", "parent", "child"} <= set(data["joints"][0])
    assert [j["name"] for j in data["joints"] if j["type"] == "revolute"] == [f"joint_{i}" for i in range(1, 8)]
    assert data["joints"][0]["parent"] == "base_link" and data["joints"][0]["child"] == "shoulder_link"
    assert len(data["bodies"]) == 9


def test_inspect_text_and_dot(capsys, tmp_path):
    dot = tmp_path / "tree.dot"
    assert main(["inspect", "--dot", str(dot)]) == 0
    out = capsys.readouterr().out
    assert "DoF:        7" in out and "joint_7" in out
    text = dot.read_text()
    assert text.startswith("digraph") and '"forearm_link" -> "spherical_wrist_1_link"' in text


def test_inspect_urdf(capsys):
    urdf = reference("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")
    assert main(["inspect", "--json", "--urdf", str(urdf)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["dof"] == 7 and data["name"] == "GEN3_7DOF_NOVISION_FOR_URDF_ARM_V12"


def test_installed_command_runs_without_model_files():
    proc = subprocess.run(
        [sys.executable, "-m", "exsce.cli", "inspect"], capture_output=True, text=True, check=False, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert "model:      gen3" in proc.stdout


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "usage: exsce-gen" in capsys.readouterr().err


def test_cmake_module_is_shipped(capsys):
    from conftest import REPO

    assert main(["cmake-module"]) == 0
    path = capsys.readouterr().out.strip()
    assert path.endswith("ExsceGenerate.cmake")
    with open(path, encoding="utf-8") as shipped:
        assert shipped.read() == (REPO / "cmake" / "ExsceGenerate.cmake").read_text(encoding="utf-8")


def test_usage_errors_are_not_placed_in_the_model(capsys):
    assert main(["--target", "print", "--solver", "fpk", "--q0", "1"]) == 2
    assert capsys.readouterr().err == "exsce-gen: error: --q0: only for --target sim, mujoco or kinova_gen3\n"
    assert main(["validate", "--snap-angles", "0.1"]) == 2
    assert capsys.readouterr().err == "exsce-gen: error: --snap-angles applies to --urdf input only\n"


def test_problems_of_the_embedded_model_name_the_node(capsys):
    assert main(["validate", "--root", "nope"]) == 2
    assert capsys.readouterr().err.startswith("exsce-gen: error: <model>: nope: ")
