"""Mimic joints and floating bases on the mujoco target (issue 22, items 3 and 4).

The mujoco target's ``main`` (MuJoCo's physics: the mimic joints held by the MJCF's soft ``<equality>``,
the floating base a ``<freejoint>``) against the sim target's ``main`` (exsce's constraint-form ABA, the
base integrated on SE(3)) for the same controller and initial state over 1 s. Both are semi-implicit
Euler at the same 1 ms step, so what they differ by is MuJoCo's soft constraint (mimic) and the way the
free base's pose is integrated (MuJoCo: position in the world frame, quaternion by the body-frame angular
velocity; sim: SE(3) exponential of the base-frame twist): bounds measured and stated per test. Each
project is generated and built once per module.
"""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from exsce.cli import main as cli
from exsce.env.world.mjcf_robot import robot_mjcf_files
from exsce.model import load_model

from codegen_support import build_project
from conftest import example_robot

pytest.importorskip("mujoco")

#: A 3-joint arm with two fingers on its last link: f1j = -1·j3, f2j = 2·j2 + 0.1 (other axes than their
#: masters, so the mimic terms change the dynamics). j2's range is wide enough that the falling arm does
#: not reach it (MuJoCo enforces ranges, the sim does not: they would part there).
MIMIC_URDF = """<robot name="marm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.1"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="0.8"/>
    <inertia ixx="0.002" iyy="0.008" izz="0.008" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.08 0 0"/><mass value="0.5"/>
    <inertia ixx="0.001" iyy="0.004" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="f1"><inertial><origin xyz="0.03 0.01 0"/><mass value="0.1"/>
    <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="f2"><inertial><origin xyz="0.03 -0.01 0"/><mass value="0.1"/>
    <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.2"/>
    <axis xyz="0 1 0"/><limit lower="-4" upper="4" effort="50" velocity="5"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.2 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="30" velocity="5"/></joint>
  <joint name="f1j" type="revolute"><parent link="l3"/><child link="f1"/><origin xyz="0.15 0.02 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" velocity="5"/><mimic joint="j3" multiplier="-1"/></joint>
  <joint name="f2j" type="revolute"><parent link="l3"/><child link="f2"/><origin xyz="0.15 -0.02 0"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="5" velocity="5"/>
    <mimic joint="j2" multiplier="2" offset="0.1"/></joint>
</robot>
"""
MIMIC = {"f1j": ("j3", -1.0, 0.0), "f2j": ("j2", 2.0, 0.1)}
COORDS = ["j1", "j2", "j3"]

#: A two-legged tree on a floating base (--floating-base): a body, two legs of hip (tilted axes) + knee.
BIPED_URDF = """<robot name="biped">
  <link name="body"><inertial><origin xyz="0.01 0 0.02"/><mass value="3.0"/>
    <inertia ixx="0.03" iyy="0.02" izz="0.04" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
  <link name="l_thigh"><inertial><origin xyz="0 0.01 -0.1"/><mass value="0.5"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l_shank"><inertial><origin xyz="0 0 -0.1"/><mass value="0.3"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="r_thigh"><inertial><origin xyz="0 -0.01 -0.1"/><mass value="0.5"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="r_shank"><inertial><origin xyz="0.01 0 -0.1"/><mass value="0.3"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="l_hip" type="revolute"><parent link="body"/><child link="l_thigh"/><origin xyz="0 0.1 -0.05"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="40" velocity="10"/></joint>
  <joint name="l_knee" type="revolute"><parent link="l_thigh"/><child link="l_shank"/><origin xyz="0 0 -0.2"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="40" velocity="10"/></joint>
  <joint name="r_hip" type="revolute"><parent link="body"/><child link="r_thigh"/>
    <origin xyz="0 -0.1 -0.05" rpy="0.2 0 0"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="40" velocity="10"/>
  </joint>
  <joint name="r_knee" type="revolute"><parent link="r_thigh"/><child link="r_shank"/><origin xyz="0 0 -0.2"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="40" velocity="10"/></joint>
</robot>
"""
LEGS = ["l_hip", "l_knee", "r_hip", "r_knee"]
BASE = ["base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"]
TWIST = ["base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz"]
HIGH = "0.1,-0.2,20,0.0499792,0.0998334,0.0,0.9937606"  # 20 m up, turned: 1 s of free fall, no floor


def build(root: Path, urdf: Path, target: str, controller: str, *extra: str) -> Path:
    out = root / f"{target}-{controller}"
    args = ["generate", "--target", target, "--urdf", str(urdf), "--controller", controller, "-o", str(out), "-q"]
    assert cli([*args, *extra]) == 0
    return build_project(out)


@pytest.fixture(scope="module")
def builds(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("mjx")
    (root / "marm.urdf").write_text(MIMIC_URDF)
    (root / "biped.urdf").write_text(BIPED_URDF)
    # The falling arm would hit the robot-alone world's ground plane: the zero-torque comparison runs in
    # the same MJCF with contacts off (the gravity one holds above the floor, in the default world).
    model = load_model(urdf=root / "marm.urdf").model
    (root / "marm.xml").write_text(robot_mjcf_files(model, mimic=True, flags={"contact": "disable"}).text)
    urdf, fl = root / "marm.urdf", ("--floating-base",)
    return {
        "mimic-mujoco-zero": build(root / "mimic", urdf, "mujoco", "zero", "--mjcf", str(root / "marm.xml")),
        "mimic-sim-zero": build(root / "mimic", urdf, "sim", "zero"),
        "mimic-mujoco-gravity": build(root / "mimic", urdf, "mujoco", "gravity"),
        "float-mujoco-zero": build(root / "float", root / "biped.urdf", "mujoco", "zero", *fl),
        "float-sim-zero": build(root / "float", root / "biped.urdf", "sim", "zero", *fl),
        "float-mujoco-gravity": build(root / "float", root / "biped.urdf", "mujoco", "gravity", *fl),
        "float-mujoco-pd": build(root / "float", root / "biped.urdf", "mujoco", "pd", *fl),
    }


def run(exe: Path, *args: str) -> tuple[dict, dict[str, np.ndarray]]:
    """Run main for 1 s (unless told); (JSON result, log columns by name)."""
    log = exe.parent / "log.csv"
    cmd = [str(exe), "--duration", "1", "--log", str(log), "-q", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=exe.parent)
    assert r.returncode == 0, r.stdout + r.stderr
    with log.open() as f:
        rows = list(csv.reader(f))
    data = np.array([[float(v) for v in row] for row in rows[1:]])
    return json.loads(r.stdout.strip().splitlines()[-1]), {name: data[:, k] for k, name in enumerate(rows[0])}


def cols(log: dict[str, np.ndarray], names: list[str], prefix: str = "") -> np.ndarray:
    return np.stack([log[prefix + n] for n in names], axis=1)


MQ0, MQD0 = "0.3,-0.4,0.5", "0.2,-0.1,0.3"


def test_mimic_zero_torque_matches_sim(builds) -> None:
    """Zero torque (contacts off): the arm falls and swings through 3.7 rad at up to 20 rad/s; MuJoCo with
    its soft equality follows the sim's constraint-form ABA to 1e-5 rad over 1 s (measured 1.8e-6: the
    equality gives way by ~1e-5 rad, see below; both are semi-implicit Euler at the same step)."""
    summary, mj = run(builds["mimic-mujoco-zero"], "--q0", MQ0, "--qd0", MQD0)
    _, sim = run(builds["mimic-sim-zero"], "--q0", MQ0, "--qd0", MQD0)
    assert summary["result"] == "ok" and summary["coordinates"] == COORDS
    assert summary["mimic"]["f2j"] == {"joint": "j2", "multiplier": 2.0, "offset": 0.1}
    q_mj, q_sim = cols(mj, COORDS, "q_"), cols(sim, COORDS, "q_")
    motion = np.max(np.abs(q_sim - q_sim[0]))
    assert motion > 0.5  # it falls: the comparison is not vacuous
    err = np.max(np.abs(q_mj - q_sim))
    assert err < 1e-5, err
    assert "q_f1j" not in mj and [k for k in mj if k.startswith("mimic:")] == ["mimic:f1j", "mimic:f2j"]


def test_mimic_constraint_holds_in_mujoco(builds) -> None:
    """MuJoCo's own mimic joints: |q_mimic - (k q_master + c)| < 5e-5 rad while the arm falls freely
    (measured 1.4e-5 for f1j, 6e-6 for f2j at up to 20 rad/s; the equality's solref 2 ms, solimp 0.99-0.999)."""
    _, mj = run(builds["mimic-mujoco-zero"], "--q0", MQ0, "--qd0", MQD0)
    worst = 0.0
    for joint, (master, k, c) in MIMIC.items():
        gap = np.abs(mj[f"mimic:{joint}"] - (k * mj[f"q_{master}"] + c))
        assert gap[0] < 1e-12  # placed on the relation at the start
        worst = max(worst, float(gap.max()))
    assert worst < 5e-5, worst


def test_mimic_gravity_compensation_holds_on_mujoco(builds) -> None:
    """Gᵀ·g applied on the masters only holds the arm with its fingers: |q - q0| < 1e-5 rad over 1 s
    (measured 1.1e-6: the equality's compliance; the sim holds to 1e-9)."""
    summary, mj = run(builds["mimic-mujoco-gravity"], "--q0", MQ0)
    assert summary["result"] == "ok" and summary["clamped"] == 0
    drift = np.max(np.abs(cols(mj, COORDS, "q_") - [0.3, -0.4, 0.5]))
    assert drift < 1e-5, drift
    assert np.max(np.abs(mj["tau_j2"])) > 0.1  # the command is not zero: it holds against gravity
    fall, _ = run(builds["mimic-mujoco-zero"], "--q0", MQ0)
    assert max(abs(a - b) for a, b in zip(fall["q_final"], (0.3, -0.4, 0.5), strict=True)) > 0.1


FQ0, FQD0 = "0.3,-0.5,0.2,0.4", "0.5,-1.0,0.8,0.3"


def test_floating_free_fall_matches_sim(builds) -> None:
    """Zero torque, 20 m up (no contact in 1 s), joints and base moving. Against the sim: the joints, the
    quaternion and the base's angular velocity to 1e-9 (measured 5e-13: the same rotation update); the base
    position and its base-frame linear velocity differ at first order in the step (MuJoCo integrates the
    world-frame linear velocity, the sim the base-frame twist on SE(3): O(h |w| |v|) per unit time, the base
    falling at up to 10 m/s while turning at 1 rad/s): measured 1.9e-3 m and 8.3e-3 m/s at 1 ms, ten times
    less at 0.1 ms: both converge to the same motion. This also checks the conversion of MuJoCo's free joint
    (quaternion w x y z, world-frame linear velocity) to exsce's convention."""
    args = ("--q0", FQ0, "--qd0", FQD0, "--base-q0", HIGH, "--base-qd0", "0.2,0.1,0.3,0.5,-0.4,0.6")
    errors = []
    for step in ("0.001", "0.0001"):
        summary, mj = run(builds["float-mujoco-zero"], *args, "--step", step)
        _, sim = run(builds["float-sim-zero"], *args, "--step", step)
        assert summary["result"] == "ok" and summary["contacts"] == 0
        rotation = [*(f"q_{n}" for n in LEGS), *BASE[3:], *TWIST[3:]]
        same = np.max(np.abs(cols(mj, rotation, "") - cols(sim, rotation, "")))
        assert same < 1e-9, same
        errors.append(
            (
                np.max(np.abs(cols(mj, BASE[:3]) - cols(sim, BASE[:3]))),
                np.max(np.abs(cols(mj, TWIST[:3]) - cols(sim, TWIST[:3]))),
            )
        )
    (pos, vel), (pos_fine, vel_fine) = errors
    assert pos < 4e-3 and vel < 1.6e-2, errors
    assert pos_fine < 0.15 * pos and vel_fine < 0.15 * vel, errors  # first order in the step
    assert np.ptp(mj["base_z"]) > 4.0 and np.max(np.abs(cols(sim, LEGS, "q_") - cols(sim, LEGS, "q_")[0])) > 0.1


def test_floating_gravity_compensation_in_free_fall_keeps_the_joints_still(builds) -> None:
    """In free fall gravity moves every body alike: the joints stay at q0 (|dq| < 1e-9 over 1 s, measured
    5e-14) while the base falls g t²/2 (4.9 m; semi-implicit Euler: 4.91 m)."""
    summary, mj = run(builds["float-mujoco-gravity"], "--q0", FQ0, "--base-q0", HIGH)
    assert summary["result"] == "ok" and summary["contacts"] == 0
    assert np.max(np.abs(cols(mj, LEGS, "q_") - [0.3, -0.5, 0.2, 0.4])) < 1e-9
    assert abs((20.0 - mj["base_z"][-1]) - 0.5 * 9.81 * 1.001) < 1e-6


def test_floating_pd_reaches_a_joint_goal_in_free_fall(builds) -> None:
    """The joint PD on the legs of the falling biped (the base unactuated): the goal is reached (within the
    default 1e-3) and the base turns only by the legs' reaction (angular momentum conserved from rest)."""
    goal = [0.5, -0.5, 0.3, 0.6]
    summary, mj = run(
        builds["float-mujoco-pd"], "--duration", "2", "--base-q0", HIGH, "--target", ",".join(map(str, goal))
    )
    assert summary["result"] == "ok" and summary["contacts"] == 0
    assert np.max(np.abs(np.array(summary["q_final"]) - goal)) < 1e-3
    assert np.max(np.abs(cols(mj, TWIST[3:]))) > 1e-3  # the legs' motion turns the base: it is not held


def test_floating_zero_torque_lands_on_the_floor(builds) -> None:
    """With the ground plane of the robot-alone world, zero torque from 0.5 m: the biped falls, bounces, its
    legs fold and the body comes to rest on the floor. Measured: base height 0.0398 m from t = 2.5 s on
    (the body lying on its legs' capsules), moving < 0.1 mm over the last 0.5 s, twist < 0.02; asserted:
    0.035-0.045 m, within 0.5 mm over the last 0.5 s of 3 s, twist < 0.05, nothing non-finite, never
    below the floor."""
    summary, mj = run(builds["float-mujoco-zero"], "--duration", "3", "--base-q0", "0,0,0.5,0,0,0,1")
    assert summary["result"] == "ok" and summary["contacts"] > 0
    z = mj["base_z"]
    assert np.all(np.isfinite(cols(mj, BASE + TWIST)))
    late = z[mj["t"] >= 2.5]
    assert 0.035 < late[-1] < 0.045 and np.ptp(late) < 5e-4, (late[-1], np.ptp(late))
    assert np.max(np.abs(cols(mj, TWIST)[-1])) < 0.05
    assert z.min() > 0.0


def test_mjcf_without_the_free_joint_is_refused(tmp_path, capsys) -> None:
    """A floating model on an MJCF that welds its base: exit 2 naming the missing free joint, nothing written."""
    from exsce.env.world.mjcf_robot import robot_mjcf_document

    (tmp_path / "biped.urdf").write_text(BIPED_URDF)
    (tmp_path / "welded.xml").write_text(robot_mjcf_document(load_model(urdf=tmp_path / "biped.urdf").model))
    out = tmp_path / "out"
    args = ["generate", "--target", "mujoco", "--urdf", str(tmp_path / "biped.urdf"), "--floating-base"]
    assert cli([*args, "--mjcf", str(tmp_path / "welded.xml"), "-o", str(out)]) == 2
    assert "no free joint 'root_joint' of the robot 'biped'" in capsys.readouterr().err
    assert not out.exists()


def test_panda_with_fingers_holds_on_mujoco(tmp_path) -> None:
    """The Panda (7 joints + finger_joint1; finger_joint2 mimics it) under gravity compensation on MuJoCo:
    |q - q0| < 1e-6 over 1 s (measured 2.7e-9), its meshes through --package-path (capsules without)."""
    urdf = example_robot("panda_description/urdf/panda.urdf")
    exe = build(tmp_path, urdf, "mujoco", "gravity", "--package-path", str(urdf.parents[4]))
    q0 = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8, 0.02]
    summary, mj = run(exe, "--q0", ",".join(map(str, q0)))
    assert summary["result"] == "ok" and len(summary["coordinates"]) == 8
    assert summary["mimic"]["panda_finger_joint2"]["joint"] == "panda_finger_joint1"
    drift = np.max(np.abs(cols(mj, summary["coordinates"], "q_") - q0))
    assert drift < 1e-6, drift
