"""The robot in MJCF from exsce's tree index: MuJoCo's inverse dynamics equals exsce's generated RNE.

MuJoCo runs with ``<flag constraint="disable" contact="disable" spring="disable" damper="disable"/>``: joint limits,
contacts and friction loss are constraints and passive forces (damping, springs) are not part of RNE, so
they are switched off; gravity stays on, rotated into the robot's root frame by the mount pose for exsce.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exsce.env.world.mjcf_robot import joint_motion, quat, robot_mjcf_body, robot_mjcf_document
from exsce.model import load_model

from codegen_support import compile_model
from strategies import robot_models

mujoco = pytest.importorskip("mujoco")

G = np.array([0.0, 0.0, -9.81])
FLAGS = {"constraint": "disable", "contact": "disable", "spring": "disable", "damper": "disable"}


def random_pose(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    m = np.eye(4)
    m[:3, :3] = q
    m[:3, 3] = rng.uniform(-2, 2, size=3)
    return m


def mj_inverse(text: str, q, qd, qdd) -> np.ndarray:
    model = mujoco.MjModel.from_xml_string(text)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
    mujoco.mj_inverse(model, data)
    return data.qfrc_inverse.copy()


def assert_rel(actual, expected, rtol=1e-9):
    scale = max(1.0, float(np.max(np.abs(expected))))
    err = float(np.max(np.abs(np.asarray(actual) - np.asarray(expected))))
    assert err <= rtol * scale, f"max error {err:.3g} (scale {scale:.3g})\n{actual}\n{expected}"


def check_model(model, tmp, rng, states=20, q0=None):
    mount = random_pose(rng)
    gravity_root = mount[:3, :3].T @ G
    solvers = compile_model(model, tmp, solvers=["rne"], gravity=tuple(gravity_root))
    text = robot_mjcf_document(model, mount=mount, q0=q0, flags=FLAGS)
    mjm = mujoco.MjModel.from_xml_string(text)
    names = [mjm.joint(i).name for i in range(mjm.njnt)]
    assert names == [j.name for j in model.movable_joints()]
    for _ in range(states):
        q, qd, qdd = (rng.uniform(-3, 3, size=model.dof) for _ in range(3))
        assert_rel(mj_inverse(text, q, qd, qdd), solvers.rne(q, qd, qdd))


@pytest.fixture(scope="module")
def gen3():
    return load_model().model


def test_gen3_mounted_inverse_dynamics_equals_generated_rne(gen3, tmp_path):
    rng = np.random.default_rng(10)
    check_model(gen3, tmp_path / "gen3", rng, states=50, q0=rng.uniform(-1, 1, size=7))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(model=robot_models(min_joints=1, max_joints=8), seed=st.integers(0, 2**16))
def test_random_trees_inverse_dynamics_equals_generated_rne(model, seed, tmp_path_factory):
    if model.dof == 0:
        return
    rng = np.random.default_rng(seed)
    check_model(model, tmp_path_factory.mktemp("tree"), rng, states=5, q0=rng.uniform(-1, 1, size=model.dof))


def test_q0_is_qpos0_and_body_poses_match_the_index(gen3):
    q0 = np.linspace(-0.7, 0.9, 7)
    mount = random_pose(np.random.default_rng(3))
    mjm = mujoco.MjModel.from_xml_string(robot_mjcf_document(gen3, mount=mount, q0=q0))
    data = mujoco.MjData(mjm)
    mujoco.mj_resetData(mjm, data)
    np.testing.assert_array_equal(data.qpos, q0)
    mujoco.mj_kinematics(mjm, data)
    pose = {gen3.root: mount}
    movable = {j.name: k for k, j in enumerate(gen3.movable_joints())}
    for j in gen3.joints:  # parents precede children
        pose[j.child] = pose[j.parent] @ joint_motion(j, q0[movable[j.name]] if j.name in movable else 0.0)
    for name, m in pose.items():
        bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(data.xpos[bid], m[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.xmat[bid].reshape(3, 3), m[:3, :3], atol=1e-12)


def test_limits_prefix_and_collision_bits(gen3):
    body = robot_mjcf_body(gen3, prefix="r/")
    joints = {j.get("name"): j for j in body.iter("joint")}
    assert list(joints) == [f"r/{j.name}" for j in gen3.movable_joints()]
    assert joints["r/joint_2"].get("limited") == "true" and joints["r/joint_2"].get("range") == "-2.24 2.24"
    assert joints["r/joint_1"].get("limited") == "false" and joints["r/joint_1"].get("range") is None
    assert all(j.get("damping") == "0" and j.get("armature") == "0" for j in joints.values())
    geoms = list(body.iter("geom"))
    assert geoms and all((g.get("contype"), g.get("conaffinity")) == ("2", "1") for g in geoms)
    assert not list(body.iter("mesh"))


def test_document_is_deterministic(gen3):
    a = robot_mjcf_document(gen3, q0=[0.1] * 7)
    assert a == robot_mjcf_document(gen3, q0=[0.1] * 7)


def test_quaternion_of_half_turns():
    for axis in np.eye(3):
        r = 2 * np.outer(axis, axis) - np.eye(3)  # rotation by pi about axis
        q = quat(r)
        np.testing.assert_allclose(abs(q[1:]), axis, atol=1e-15)
