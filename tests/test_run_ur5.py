"""The user's own robot through the scenario runner (issue 22): the kitchen story with a UR5 from
example-robot-data (a ROS-style URDF: root link ``world``, ``package://`` meshes) in place of the Gen3.

The world is the shipped kitchen's with the robot entry replaced (``urdf``, ``package_path``, a 6-value
``q0``) and the binding is the kitchen's with 6-value configurations: nothing else changes, so the same
feature file holds, moves and reaches on sim and in the MuJoCo world, and each verdict is the clauses'
own (joint coordinates, limits and capsules are the UR5's). One sweep of the first hold, move and reach
scenario per target.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals

from conftest import example_robot

REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"
UR5_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint")
HOME = [0.0, -1.2, 1.4, -1.7, -1.57, 0.0]
CONFIGURATIONS = {
    "k:cfg-home": HOME,
    "k:cfg-ready": [0.3, -1.0, 1.2, -1.6, -1.57, 0.0],
    "k:cfg-left": [0.8, -1.0, 1.2, -1.6, -1.57, 0.0],
    "k:cfg-right": [-0.3, -1.0, 1.2, -1.6, -1.57, 0.0],
}


def ur5_kitchen(folder: Path) -> Path:
    """The kitchen story's files in ``folder`` with the UR5 as the robot; returns the binding."""
    urdf = example_robot("ur_description/urdf/ur5_robot.urdf")
    share = urdf.parents[3].parent  # <share>/example-robot-data/robots/ur_description/urdf
    for name in ("kitchen.bdd", "kitchen.scene", "kitchen.floorplan"):
        shutil.copy(KITCHEN / name, folder / name)
    world = json.loads((KITCHEN / "kitchen.world.json").read_text())
    world["world"] = "kitchen-ur5"
    mount = world["robot"]
    world["robot"] = {
        "urdf": str(urdf),
        "package_path": [str(share)],
        "frame": mount["frame"],
        "pose": mount["pose"],
        "q0": HOME,
    }
    (folder / "ur5.world.json").write_text(json.dumps(world, indent=1))
    binding = json.loads((KITCHEN / "kitchen.run.json").read_text())
    binding.update(binding="kitchen-ur5", world="ur5.world.json", configurations=CONFIGURATIONS)
    binding.pop("variants", None)
    (folder / "ur5.run.json").write_text(json.dumps(binding, indent=1))
    return folder / "ur5.run.json"


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, list[dict[str, Any]]]:
    folder = tmp_path_factory.mktemp("ur5")
    binding = ur5_kitchen(folder)
    out = folder / "report"
    argv = ["run", str(folder / "kitchen.bdd"), "--binding", str(binding), "--target", "sim,mujoco"]
    code = bdd_main([*argv, "-n", r"(hold|move|reach) -- 1$", "-o", str(out), "-j", "2", "-q"])
    return code, [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]


def test_the_kitchen_story_holds_moves_and_reaches_with_a_ur5_on_sim_and_mujoco(sweep) -> None:
    code, results = sweep
    runs = {(r["job"]["scenario"].split(":")[-1], r["job"]["target"]): r for r in results}
    assert set(runs) == {(s, t) for s in ("hold -- 1", "move -- 1", "reach -- 1") for t in ("sim", "mujoco")}
    failed = {k: (r["status"], r["reason"]) for k, r in runs.items() if r["status"] != "passed"}
    assert not failed and code == 0, failed
    for (scenario, target), r in runs.items():
        signals = load_signals(r)
        assert all(f"q_{j}" in signals for j in UR5_JOINTS), (scenario, target, sorted(signals))
        assert not any(k.startswith("q_joint_") for k in signals)  # no Gen3 joint anywhere
        clauses = {c["hook"]: c for c in r["record"]["clauses"]}
        safe = clauses["moves_safely"]
        assert safe["status"] == "passed" and safe["measured"] <= safe["bound"], (scenario, target, safe)
    near = {c["hook"]: c for c in runs[("reach -- 1", "mujoco")]["record"]["clauses"]}["is_near"]
    assert near["status"] == "passed" and near["measured"] <= near["bound"] == 0.02
