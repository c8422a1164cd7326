"""exsce.model.freeze.freeze_joints: the Gen3 + parallel gripper with its fingers held is a 7-DoF arm whose
generated dynamics and kinematics equal the 8-coordinate model's at that opening (the kinova_gen3 target's
controller model), and whose gravity torques are MuJoCo's of the world's MJCF (an independent oracle)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import exsce
from exsce.env.world.robot_entry import embedded_robot
from exsce.errors import ModelError
from exsce.model.freeze import freeze_joints

REPO = Path(__file__).resolve().parents[1]
WORLD = REPO / "examples" / "kitchen" / "kitchen_pick.world.json"
OPENING = 0.021


@pytest.fixture(scope="module")
def models():
    from exsce.env.world import load_world

    world = load_world(WORLD)
    arm = freeze_joints(world.robot, {"left_finger_joint": OPENING})
    solvers = ("fpk", "crba", "gravity")
    return (
        world,
        exsce.compile(arm, solvers=solvers, end_frame="tcp"),
        exsce.compile(world.robot, solvers=solvers, end_frame="tcp"),
    )


def test_the_frozen_gripper_is_mass_on_the_wrist(models) -> None:
    world, arm, full = models
    assert arm.dof == 7 and full.dof == 8
    rng = np.random.default_rng(3)
    for _ in range(5):
        q7 = rng.uniform(-1.5, 1.5, 7)
        q8 = np.r_[q7, OPENING]
        np.testing.assert_allclose(arm.gravity(q7), full.gravity(q8)[:7], atol=1e-12)
        np.testing.assert_allclose(arm.crba(q7), full.crba(q8)[:7, :7], atol=1e-12)
        np.testing.assert_allclose(arm.fpk(q7)[1], full.fpk(q8)[1], atol=1e-12)
    # the tool's mass counts: without the gripper the wrist torques differ
    bare = exsce.compile(embedded_robot(), solvers=("gravity",))
    q = np.array(world.robot_q0[:7])
    assert np.abs(arm.gravity(q) - bare.gravity(q)).max() > 0.5


def test_gravity_matches_mujoco_of_the_world(models) -> None:
    mujoco = pytest.importorskip("mujoco")
    from exsce.env.world.export_mjcf import world_mjcf_files
    from exsce.env.world.mjcf_compile import compile_mjcf

    world, arm, _ = models
    files = world_mjcf_files(world)
    m = compile_mjcf(files.text, dict(files.assets), file=str(WORLD))
    d = mujoco.MjData(m)
    names = [j.name for j in world.robot.movable_joints()]
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    q = np.array([0.3, 0.5, -0.2, 1.8, 0.4, 0.7, -0.3])
    for i, v in zip(ids, [*q, OPENING], strict=True):
        d.qpos[m.jnt_qposadr[i]] = v
    finger = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "right_finger_joint")
    d.qpos[m.jnt_qposadr[finger]] = OPENING
    mujoco.mj_forward(m, d)
    bias = np.zeros(m.nv)
    mujoco.mj_rne(m, d, 0, bias)
    # the mount is a yaw, so gravity is along the root's -z as in the generated solvers
    np.testing.assert_allclose(arm.gravity(q), bias[[m.jnt_dofadr[i] for i in ids[:7]]], atol=1e-6)


def test_only_coordinates_can_be_frozen(models) -> None:
    world, _, _ = models
    with pytest.raises(ModelError) as err:
        freeze_joints(world.robot, {"right_finger_joint": 0.0, "tool_mount": 0.0, "nope": 1.0})
    assert [p.node for p in err.value.problems] == ["right_finger_joint", "tool_mount", "nope"]
