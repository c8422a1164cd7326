"""The mock Gen3's gripper in a world (exsce.hil.world_dynamics with exsce.hil.mock_gripper): the generated
gripper stage, compiled, drives the master finger in MuJoCo. Checked on the shipped pick world: without a
command the fingers hold the world's opening (and the arm, gravity-compensated, stays put); closing on air
reaches the closed position without "object detected"; a command outside the stage's bounds is refused
with its message and leaves the command in force."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
from exsce.hil.world_dynamics import WorldDynamics, load_mock_world

WORLD = Path(__file__).resolve().parents[1] / "examples" / "kitchen" / "kitchen_pick.world.json"


def steps(dyn: WorldDynamics, q: np.ndarray, n: int) -> np.ndarray:
    qd = np.zeros(7)
    for _ in range(n):
        q, qd = dyn.step(q, qd, np.zeros(7), 0.001, gravity=False)
    return q


def test_the_mock_gripper_holds_closes_and_refuses() -> None:
    world = load_mock_world(WORLD)
    dyn = WorldDynamics(world, 0.001)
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
