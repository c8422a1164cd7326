"""The mock Gen3's world and gripper (exsce.hil.world_dynamics with exsce.hil.mock_gripper): the generated
gripper stage, compiled, drives the master finger in MuJoCo. Checked on the shipped pick world: without a
command the fingers hold the world's opening (and the arm, gravity-compensated, stays put); closing on air
reaches the closed position without "object detected"; a command outside the stage's bounds is refused
with its message and leaves the command in force."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
from exsce.hil.world_dynamics import GRIPPER_ACTUATOR, WorldDynamics, load_mock_world

WORLD = Path(__file__).resolve().parents[1] / "examples" / "kitchen" / "kitchen_pick.world.json"


def steps(dyn: WorldDynamics, q: np.ndarray, n: int) -> np.ndarray:
    qd = np.zeros(7)
    for _ in range(n):
        q, qd = dyn.step(q, qd, np.zeros(7), 0.001, gravity=False)
    return q


def _without_actuator(world):
    """The world's MJCF without the gripper's <motor> (the export before it had one)."""
    import xml.etree.ElementTree as ET
    from dataclasses import replace

    root = ET.fromstring(world.mjcf)
    for parent in root.iter():
        for child in list(parent):
            if child.get("name") == GRIPPER_ACTUATOR:
                parent.remove(child)
    return replace(world, mjcf=ET.tostring(root, encoding="unicode"))


@pytest.mark.parametrize("drive", ["actuator", "qfrc_applied"])
def test_the_mock_gripper_holds_closes_and_refuses(drive: str) -> None:
    """Both ways the mock drives the finger: the MJCF's actuator, else qfrc_applied on its dof."""
    world = load_mock_world(WORLD)
    if drive == "qfrc_applied":
        world = _without_actuator(world)
    dyn = WorldDynamics(world, 0.001)
    assert (dyn.grip_actuator >= 0) == (drive == "actuator")
    q0 = np.array(world.q0)
    q = steps(dyn, q0, 300)
    state = dyn.gripper_state()
    assert state is not None and abs(state["opening"] - world.gripper_q0) < 1e-9 and not state["detected"]
    assert np.abs(q - q0).max() < 1e-9
    assert "force" in dyn.gripper.command(0.0, 0.05, 1e4)  # beyond the finger's effort limit
    assert dyn.gripper.commands == 0
    assert dyn.gripper.command(0.0, 0.05, 40.0) == ""
    steps(dyn, q, 1500)  # 0.0425 m at 0.05 m/s: 0.85 s
    state = dyn.gripper_state()
    assert abs(state["opening"]) < 1e-4 and not state["detected"] and state["commands"] == 1
    assert dyn.world_state()["gripper"]["reference"] == 0.0


def test_a_locked_arm_keeps_its_grasp() -> None:
    """The arm away from the world's q0 with a cube squeezed between the pads (gravity off: nothing but the
    grasp holds it), then every joint locked (position mode, as between two controller runs): the arm stays
    put and the fingers keep the cube. MuJoCo's joint equality is relative to qpos0; a hold whose target was
    q itself pulled the arm towards 2 q - q0, and its constraint forces threw the cube out of the pads."""
    import mujoco

    world = load_mock_world(WORLD)
    dyn = WorldDynamics(world, 0.001)
    m, d = dyn.m, dyn.d
    m.opt.gravity[:] = 0.0
    q = np.array(world.q0) + np.array([0.2, 0.3, -0.2, -0.4, 0.3, 0.2, 0.1])
    d.qpos[dyn.qadr] = q
    mujoco.mj_forward(m, d)
    body = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
    cube = next(j for j in dyn.free if m.jnt_bodyid[j] == body("cup-1/cube"))
    a = m.jnt_qposadr[cube]
    d.qpos[a : a + 3] = (d.xpos[body("left_finger")] + d.xpos[body("right_finger")]) / 2
    d.qpos[a + 3 : a + 7] = d.xquat[body("palm")]
    d.qvel[:] = 0.0
    assert dyn.gripper.command(0.0, 0.05, 40.0) == ""
    q1, qd = q.copy(), np.zeros(7)
    for _ in range(800):  # close on the cube
        q1, qd = dyn.step(q1, qd, np.zeros(7), 0.001, gravity=False)
    grasp = dyn.gripper_state()
    assert grasp["detected"] and grasp["opening"] > 0.01, grasp
    q_lock = q1.copy()
    for _ in range(100):
        q1, qd = dyn.step(q1, qd, np.zeros(7), 0.001, locked=np.ones(7, dtype=bool), gravity=False)
    assert np.abs(q1 - q_lock).max() == 0.0
    assert abs(dyn.gripper_state()["opening"] - grasp["opening"]) < 1e-4, (dyn.gripper_state(), grasp)
