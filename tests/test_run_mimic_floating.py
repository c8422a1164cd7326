"""Mimic joints and floating bases through the scenario runner (issue 22, items 3, 4 and 7): the kitchen
story with a Panda and its fingers (``panda_finger_joint2`` mimics ``panda_finger_joint1``) and with Solo-12, a
quadruped on a floating base, both from example-robot-data, on sim and in the MuJoCo world.

The runner drives the coordinates the controllers drive: a configuration has one value per master joint
(the Panda: 7 arm joints and the finger) and none for a floating base (Solo: its 12 leg joints; the base
starts where the world's robot entry puts it). A behaviour whose controller cannot drive the robot is
undefined with the reason (the Cartesian reach on a floating robot), never an error or a failed clause; the
Panda reaches with its fingers coupled (they are below its end frame).

Oracles: physics, not exsce — Solo in free fall on sim (the sim models no contacts) keeps its joints
still under gravity compensation while its base falls as ``z0 − g t²/2``, and the geometric check finds its
legs in the floor; in MuJoCo it lands on the floor (MuJoCo's contacts) and folds.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals

from conftest import example_robot

REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"
G = 9.81
PANDA_HOME = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8, 0.02]
PANDA = {
    "k:cfg-home": PANDA_HOME,
    "k:cfg-ready": [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8, 0.02],
    "k:cfg-left": [0.6, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8, 0.03],
    "k:cfg-right": [-0.6, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8, 0.01],
}
SOLO = {
    "k:cfg-home": [0.0] * 12,
    "k:cfg-ready": [0.0, 0.8, -1.6] * 2 + [0.0, -0.8, 1.6] * 2,
    "k:cfg-left": [0.2, 0.6, -1.2] * 4,
    "k:cfg-right": [-0.2, 0.6, -1.2] * 4,
}
#: Solo's base starts 0.4 m above the kitchen floor, clear of the table and the walls
SOLO_Z0 = 0.4
SCENARIOS = r"(hold|move|reach) -- 1$"


def kitchen_with(folder: Path, name: str, robot: dict[str, Any], configurations: dict[str, list[float]]) -> Path:
    """The kitchen story's files in ``folder`` with ``robot`` as the world's robot entry; returns the binding."""
    for f in ("kitchen.bdd", "kitchen.scene", "kitchen.floorplan"):
        shutil.copy(KITCHEN / f, folder / f)
    world = json.loads((KITCHEN / "kitchen.world.json").read_text())
    world.update(world=f"kitchen-{name}", robot=robot)
    (folder / f"{name}.world.json").write_text(json.dumps(world, indent=1))
    binding = json.loads((KITCHEN / "kitchen.run.json").read_text())
    binding.update(binding=f"kitchen-{name}", world=f"{name}.world.json", configurations=configurations)
    binding.pop("variants", None)
    (folder / f"{name}.run.json").write_text(json.dumps(binding, indent=1))
    return folder / f"{name}.run.json"


def sweep(folder: Path, binding: Path, pattern: str, targets: str = "sim,mujoco") -> dict[tuple[str, str], Any]:
    out = folder / f"report-{binding.stem}"
    argv = ["run", str(folder / "kitchen.bdd"), "--binding", str(binding), "--target", targets, "-n", pattern]
    code = bdd_main([*argv, "-o", str(out), "-j", "2", "-q"])
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    assert code in (0, 1) and results, f"exsce-bdd run exited {code}"
    return {("k:" + r["job"]["scenario"].split(":")[-1].split(" -- ")[0], r["job"]["target"]): r for r in results}


def _robot(urdf: Path, pose: dict[str, Any], **options: Any) -> dict[str, Any]:
    share = urdf.parents[4]  # <share>/example-robot-data/robots/<package>/<folder>/<file>: package:// roots
    return {"urdf": str(urdf), "package_path": [str(share)], "frame": "kitchen", "pose": pose, **options}


@pytest.fixture(scope="module")
def panda_binding(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("panda")
    mount = json.loads((KITCHEN / "kitchen.world.json").read_text())["robot"]["pose"]  # the Gen3's, at the table
    urdf = example_robot("panda_description/urdf/panda.urdf")
    return kitchen_with(folder, "panda", _robot(urdf, mount, q0=PANDA_HOME), PANDA)


@pytest.fixture(scope="module")
def panda(panda_binding: Path) -> dict[tuple[str, str], Any]:
    return sweep(panda_binding.parent, panda_binding, SCENARIOS)


@pytest.fixture(scope="module")
def solo(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Any]:
    folder = tmp_path_factory.mktemp("solo")
    urdf = example_robot("solo_description/robots/solo12.urdf")
    pose = {"xyz": [0.8, -1.5, SOLO_Z0], "rpy": [0, 0, 1.5707963267948966]}
    binding = kitchen_with(folder, "solo", _robot(urdf, pose, floating_base=True), SOLO)
    return sweep(folder, binding, r"(hold|reach) -- 1$")  # a move falls and lands as a hold does


def _clauses(run: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c["hook"]: c for c in run["record"]["clauses"]}


def test_the_panda_with_its_mimic_fingers_holds_moves_and_reaches_on_sim_and_mujoco(panda) -> None:
    """The reach's Cartesian impedance drives the coordinates too: the fingers, below the default end frame
    (``panda_hand_tcp_root``, on the hand), get their posture torque and no task force."""
    for target in ("sim", "mujoco"):
        for scenario in ("k:hold", "k:move", "k:reach"):
            run = panda[(scenario, target)]
            assert run["status"] == "passed", (scenario, target, run["reason"])
            signals = load_signals(run)
            assert "q_panda_finger_joint1" in signals and "q_panda_finger_joint2" not in signals  # a coordinate each
        moved = load_signals(panda[("k:move", target)])
        assert moved["q_panda_finger_joint1"][-1] == pytest.approx(0.02, abs=5e-3)  # cfg-ready's finger opening
        assert moved["q_panda_joint2"][-1] == pytest.approx(0.2, abs=5e-3)
        near = _clauses(panda[("k:reach", target)])["is_near"]
        assert near["status"] == "passed" and near["measured"] <= near["bound"] == 0.02


def test_a_reach_the_cartesian_controller_cannot_drive_is_undefined_with_the_reason(solo) -> None:
    for target in ("sim", "mujoco"):
        run = solo[("k:reach", target)]
        assert run["status"] == "undefined", (target, run["status"], run["reason"])
        why = "the controller 'cartesian-impedance' does not drive a floating base (robot solo)"
        assert f"'reach' cannot apply to this robot: {why}" in run["reason"]


def test_solo_in_free_fall_on_sim_holds_its_joints_while_its_base_falls(solo) -> None:
    run = solo[("k:hold", "sim")]
    signals = load_signals(run)
    t, z = np.array(signals["t"]), np.array(signals["base_z"])
    # free fall, as the sim's semi-implicit Euler step (velocity first, h = 1 ms) integrates it exactly:
    # z_k = z0 - g h² k(k+1)/2 = z0 - g t (t + h)/2 (the signals are rounded to 1e-6)
    assert z == pytest.approx(SOLO_Z0 - 0.5 * G * t * (t + 0.001), abs=2e-6)
    assert z[-1] == pytest.approx(SOLO_Z0 - 0.5 * G * t[-1] ** 2, abs=0.011)  # the continuous fall, to O(h)
    still = _clauses(run)["holds_still"]
    assert still["status"] == "passed" and still["measured"] < 1e-9  # gravity compensation in free fall: 0
    assert "q_FL_HFE" in signals and not any(k.startswith("q_root") for k in signals)
    # the sim has no floor: the geometric check finds the legs in it once the feet pass z = 0
    assert run["status"] == "failed" and "moves_safely: contact of " in run["reason"] and " with floor" in run["reason"]


def test_solo_in_the_mujoco_world_lands_on_the_floor_and_folds(solo) -> None:
    run = solo[("k:hold", "mujoco")]
    clauses = _clauses(run)
    safe = clauses["moves_safely"]
    assert safe["status"] == "failed" and "with kitchen-floor" in safe["message"], safe["message"]
    t_land = float(safe["message"].split(" at t = ")[1].split(" s")[0])
    z = np.array(load_signals(run)["base_z"])
    t = np.array(load_signals(run)["t"])
    drop = SOLO_Z0 - np.interp(t_land, t, z)  # fell freely until the first foot touched
    assert drop == pytest.approx(0.5 * G * t_land**2, rel=0.05)
    assert 0.0 < z[-1] < SOLO_Z0 - 0.2  # resting on the floor, legs folded under the weight
    assert clauses["holds_still"]["status"] == "failed"


def test_the_panda_world_in_mujoco_is_the_generated_rne_on_the_coordinates(panda_binding: Path) -> None:
    """MuJoCo's inverse dynamics of the exported world (each finger a joint, the equality left out) mapped
    to the coordinates (``Gᵀ τ``: the mimic finger's force added to its master's) is exsce's RNE of the
    mimic model, to 1e-9, in the world's gravity at the mount."""
    mujoco = pytest.importorskip("mujoco")
    import exsce
    from exsce.env.world import load_world
    from exsce.env.world.export_mjcf import world_mjcf_files
    from exsce.env.world.mjcf_compile import compile_mjcf

    world = load_world(panda_binding.parent / "panda.world.json")
    files = world_mjcf_files(world)
    m = compile_mjcf(files.text, files.assets, file="panda")
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    robot = world.robot
    master = [j.name for j in robot.movable_joints()]
    assert master[-1] == "panda_finger_joint1" and len(master) == 8
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in [*master, "panda_finger_joint2"]]
    assert m.nq == m.nv and min(ids) >= 0  # hinges and slides only: qpos and dof addresses agree
    *adr, mimic = (int(m.jnt_dofadr[i]) for i in ids)
    gravity = tuple(world.robot_mount[:3, :3].T @ np.array([0.0, 0.0, -G]))
    lib = exsce.compile(robot, solvers=("rne",), gravity=gravity)
    rng = np.random.default_rng(22)
    d = mujoco.MjData(m)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-1, 1, 8), rng.uniform(-1, 1, 8), rng.uniform(-1, 1, 8)
        q[-1] = rng.uniform(0.0, 0.04)
        for vec, x in ((d.qpos, q), (d.qvel, qd), (d.qacc, qdd)):
            vec[:] = 0.0
            vec[adr], vec[mimic] = x, x[-1]  # panda_finger_joint2 = 1 · finger1 + 0
        mujoco.mj_inverse(m, d)
        got = d.qfrc_inverse[adr].copy()
        got[-1] += d.qfrc_inverse[mimic]
        expected = lib.rne(q, qd, qdd)
        assert np.max(np.abs(got - expected)) <= 1e-9 * max(1.0, float(np.max(np.abs(expected))))
