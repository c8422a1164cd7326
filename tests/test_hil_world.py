"""The mock Gen3 simulating an exsce-env world in MuJoCo (``exsce-hil up --world W``, exsce.hil.world_dynamics).

In-process: MuJoCo's gravity torques of the mounted arm equal the generated gravity solver's
(independent oracle: exsce's RNEA vs MuJoCo), the arm falls without torques and stands still when
gravity-compensated, locked joints stay exactly where they were, the world steps while the arm is
locked. Through the real chain (``up --world`` -- the generated kinova_gen3 ``main``, bridge, zenoh on
127.0.0.1), with the kitchen world (the Gen3 mounted at the table):

* ``--law gravity`` holds the arm: max |Δq| <= HOLD_TOL (measured ~2.5e-13 rad);
* a slow pd trajectory of joint 2 into the table (goal 1.3 rad; the arm meets the table at
  ~1.196 rad, found by MuJoCo's collision detection on the kinematics) does not pass through it:
  every logged q penetrates the table by at most PENETRATION_TOL (measured 0.6 mm), the first
  contact comes at the contact angle within CONTACT_ANGLE_TOL, the goal is not reached, the mock's
  state reports contacts with the table top;
* a world whose robot is not the bare Gen3 is refused (exit 2 naming the world file, nothing started);
* kill -9 of the mock mid-run: main's watchdog stops it (exit 3) and no process is left.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import mujoco
import numpy as np
import pytest

from exsce.hil import wire
from exsce.hil.world_dynamics import WorldDynamics, load_mock_world
from exsce.hil.zconf import client_auth, keys, open_session
from hil_support import HIL, REPO, Procs, final_json, free_port, result_of, wait_gone

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]

KITCHEN = REPO / "examples" / "kitchen" / "kitchen.world.json"
GRASP = REPO / "tests" / "data" / "world" / "grasp.world.json"  # the Gen3 with a gripper: simulated
HOLD_TOL = 1e-9  # rad
PENETRATION_TOL = 2e-3  # m
CONTACT_ANGLE_TOL = 5e-3  # rad
DT = 1e-3


@pytest.fixture(scope="module")
def kitchen():
    return load_mock_world(KITCHEN)


def _robot_world_contacts(dyn: WorldDynamics, q) -> list[float]:
    """MuJoCo's signed distances of the robot-world contacts at ``q`` (kinematics only)."""
    m, d = dyn.m, dyn.d
    d.qpos[dyn.qadr] = q
    mujoco.mj_forward(m, d)
    return [
        float(d.contact[i].dist)
        for i in range(d.ncon)
        if dyn.robot_body[m.geom_bodyid[d.contact[i].geom1]] != dyn.robot_body[m.geom_bodyid[d.contact[i].geom2]]
    ]


def _contact_angle(kitchen) -> float:
    """The joint 2 angle where the arm (other joints at the world's q0) first touches the table (bisection)."""
    dyn = WorldDynamics(kitchen, DT)
    lo, hi = kitchen.q0[1], 1.6
    for _ in range(30):
        mid = (lo + hi) / 2
        q = list(kitchen.q0)
        q[1] = mid
        lo, hi = (lo, mid) if _robot_world_contacts(dyn, q) else (mid, hi)
    return hi


# -- in-process ------------------------------------------------------------------------------


def test_mujoco_gravity_of_the_mounted_arm_is_the_generated_solvers(kitchen):
    from exsce.hil.mock import ArmDynamics
    from exsce.model import load_default_model

    arm = ArmDynamics(load_default_model())
    dyn = WorldDynamics(kitchen, DT)
    for q in (kitchen.q0, [0.3, -0.5, 1.0, 1.5, -0.4, 0.9, 0.2]):
        dyn.d.qpos[dyn.qadr] = q
        assert np.allclose(dyn._gravity(), arm.lib.gravity(np.asarray(q, dtype=float)), atol=1e-9, rtol=0)


def test_world_dynamics_falls_holds_and_locks(kitchen):
    q0 = np.asarray(kitchen.q0)
    dyn = WorldDynamics(kitchen, DT)
    assert dyn.m.opt.timestep == DT
    q, qd = q0.copy(), np.zeros(7)
    for _ in range(200):
        q, qd = dyn.step(q, qd, np.zeros(7), DT, None, gravity=False)
    assert np.abs(q - q0).max() <= HOLD_TOL  # gravity-compensated actuators: still
    locked = np.array([True, False, True, True, True, True, True])
    for _ in range(200):
        q, qd = dyn.step(q, qd, np.zeros(7), DT, locked, gravity=True)
    assert abs(q[1] - q0[1]) > 0.01  # joint 2 falls under gravity
    assert np.array_equal(q[locked], q0[locked]) and np.all(qd[locked] == 0.0)  # the locked ones exactly held
    t = dyn.d.time
    q, qd = dyn.step(q, qd, np.zeros(7), DT, np.ones(7, dtype=bool))
    assert dyn.d.time == pytest.approx(t + DT) and np.all(qd == 0.0)  # the world steps while the arm is locked
    state = dyn.world_state()
    assert state["object_joints"] == {"door-1/hinge": 0.0} and state["free_bodies"] == []


def test_worlds_the_mock_cannot_simulate_are_refused(tmp_path):
    other = tmp_path / "other.world.json"
    spec = json.loads(KITCHEN.read_text())
    spec["floorplan"] = str(KITCHEN.parent / spec["floorplan"])
    spec["robot"] = {"urdf": str(REPO / "tests" / "data" / "urdf" / "kinematics_only.urdf"), "frame": "kitchen"}
    spec["robot"]["pose"] = {"xyz": [-0.5, 0.02, 0.75]}
    other.write_text(json.dumps(spec))
    for world, why in ((other, "the robot 'kinonly'"),):
        for argv in (["up", "--no-auth", "--pty-link", str(tmp_path / "tty")], ["mock", "--listen", "tcp/127.0.0.1:1"]):
            r = subprocess.run(
                [*HIL, *argv, "--world", str(world)], capture_output=True, text=True, timeout=60, cwd=tmp_path
            )
            assert r.returncode == 2, r.stderr
            assert (
                f"{world}: robot: the mock simulates the embedded Kinova Gen3, alone or with a parallel-jaw gripper"
                in r.stderr
            ), r.stderr
            assert why in r.stderr and "Traceback" not in r.stderr and "mock pid" not in r.stdout
            assert not os.path.lexists(tmp_path / "tty")
    from exsce.hil.world_dynamics import load_mock_world

    grasp = load_mock_world(GRASP)  # the Gen3 with a gripper: the arm's 7 joints, the finger on its own channel
    assert len(grasp.joint_names) == 7 and grasp.gripper is not None and grasp.gripper.joint == "left_finger_joint"
    r = subprocess.run(
        [*HIL, "up", "--no-auth", "--world", str(tmp_path / "none.json")], capture_output=True, text=True
    )
    assert r.returncode == 2 and "none.json: no such world file" in r.stderr


# -- through the chain -----------------------------------------------------------------------


def _up(procs: Procs, gen3_pd, *main_args: object, port: int = 0) -> subprocess.Popen:
    controller = [gen3_pd["main"], "--config", gen3_pd["robot_conf"], "--device", "tty", *main_args]
    env = {**os.environ, "TMPDIR": str(procs.tmp)}
    argv = [*HIL, "up", "--port", str(port or free_port()), "--pty-link", "tty", "--world", KITCHEN, "--", *controller]
    return procs.start("up", argv, env=env)


def test_gravity_law_holds_the_mounted_arm(procs, gen3_pd):
    up = _up(procs, gen3_pd, "--law", "gravity", "--cycles", "2000")
    assert up.wait(120) == 0, procs.text("up", "err")[-3000:]
    res = result_of(procs, "up")
    assert res["result"] == "ok" and res["cycles_run"] == 2000 and res["max_abs_dq"] <= HOLD_TOL, res
    mock = final_json(procs, "up", "exsce-hil mock: stopped ")
    assert mock["faults"] == [0] * 7 and mock["clamped"] == 0 and mock["steps"] >= 2000
    assert mock["world"]["file"].endswith("kitchen.world.json") and mock["world"]["contacts"] == []
    assert mock["world"]["time"] == pytest.approx(mock["steps"] * DT)  # one MuJoCo step per command frame


def test_arm_driven_into_the_table_stops_on_it(procs, gen3_pd, kitchen, tmp_path):
    angle = _contact_angle(kitchen)
    assert 1.1 < angle < 1.3
    goal = list(kitchen.q0)
    goal[1] = 1.3
    traj = tmp_path / "into-table.csv"
    header = "t," + ",".join(f"q_joint_{j + 1}" for j in range(7))
    traj.write_text(f"{header}\n2.0,{','.join(repr(v) for v in goal)}\n")
    log = tmp_path / "into-table.log.csv"
    args = ("--law", "controller", "--setpoint-clock", "robot", "--trajectory", traj, "--cycles", "3000", "--log", log)
    up = _up(procs, gen3_pd, *args)
    up.wait(120)
    res = result_of(procs, "up")
    # the pd keeps pushing; the contact turns the wrist until main's own protective stop (exit 4) or the end
    assert res["result"] in ("ok", "velocity") and not res["goal_reached"], res
    rows = np.loadtxt(log, delimiter=",", skiprows=1)
    dyn = WorldDynamics(kitchen, DT)
    depth = [min([0.0, *_robot_world_contacts(dyn, row[1:8])]) for row in rows[::5]]
    touching = [k for k, d in enumerate(depth) if d < 0.0]
    print(f"contact angle {angle:.5f} rad; max penetration {-min(depth) * 1e3:.2f} mm; q2 max {rows[:, 2].max():.4f}")
    assert touching and -min(depth) <= PENETRATION_TOL
    assert abs(rows[touching[0] * 5, 2] - angle) <= CONTACT_ANGLE_TOL  # it stops where it meets the table
    assert rows[:, 2].max() < goal[1] - 0.02
    mock = final_json(procs, "up", "exsce-hil mock: stopped ")
    world = mock["world"]
    assert world["contact_steps"] > 100 and world["max_contact_force"] > 1.0, world
    assert {c["world_body"] for c in world["contacts"]} == {"table-1/top"}, world


def test_kill_mock_mid_run_leaves_no_process(procs, gen3_pd):
    port = free_port()
    up = _up(procs, gen3_pd, "--law", "gravity", "--cycles", "100000000", "--watchdog-ms", "400", port=port)
    procs.wait_for(up, "exsce-hil up: ready", timeout=60)
    text = procs.text("up")
    mock_pid, bridge_pid = (int(v) for v in text.split("mock pid ")[1].split("\n")[0].split(", bridge pid "))
    procs.extra_pids += [mock_pid, bridge_pid]
    creds = text.split("zenoh credentials in ")[1].split()[0]
    monitor = open_session("client", connect=[f"tcp/127.0.0.1:{port}"], auth=client_auth(creds, "monitor"))
    try:
        state = None
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            for r in monitor.get(keys("mock")["state"], timeout=1.0):
                if r.ok is not None:
                    state = json.loads(r.ok.payload.to_bytes())
            if state and state["steps"] > 200 and state["servoing_mode"] == wire.SERVOING_LOW_LEVEL:
                break
            time.sleep(0.02)
        assert state and state["steps"] > 200, state
        assert state["world"]["object_joints"] == {"door-1/hinge": 0.0}  # the live state query has the world
    finally:
        monitor.close()
    os.kill(mock_pid, signal.SIGKILL)
    assert up.wait(15) == 3, procs.text("up", "err")[-3000:]
    assert result_of(procs, "up")["result"] == "watchdog"
    assert wait_gone([up.pid, mock_pid, bridge_pid], 8.0) == []
    assert not os.path.lexists(procs.tmp / "tty")


def test_scenario_driver_runs_the_job_world(kitchen, tmp_path_factory, tmp_path):
    """The gen3 scenario driver starts the mock with the job's world: a hold, then a move of joint 2
    towards 1.3 rad that the table stops (goal not reached), the contacts in the mock's final state."""
    from exsce.bdd.run.drivers.gen3 import Gen3Driver
    from exsce.bdd.run.recording import DriverSetup, RunPlan, Segment

    controllers = {"move": {"controller": "pd", "kp": None, "kd": None}}
    setup = DriverSetup(KITCHEN, controllers, tmp_path_factory.mktemp("gen3-world-cache"), port=free_port())
    q0 = tuple(kitchen.q0)
    goal = (q0[0], 1.3, *q0[2:])
    plan = RunPlan(
        q0,
        (
            Segment("hold", "move", 0.5, "e:hold-start", "e:hold-end"),
            Segment("move", "move", 2.5, "e:move-start", "e:move-end", q_goal=goal, settle_s=0.2),
        ),
    )
    driver = Gen3Driver(setup)
    rec = driver.run(plan, tmp_path)
    hold = rec.t < rec.events["e:hold-end"]
    assert np.abs(rec.q[hold] - np.array(q0)).max() <= 1e-6, rec.notes
    assert rec.q[:, 1].max() < goal[1] - 0.02  # the table is in the way
    assert rec.failure == "", rec.failure
    mock = json.loads((tmp_path / "hil-up.out").read_text().split("exsce-hil mock: stopped ")[1].splitlines()[0])
    assert mock["world"]["contact_steps"] > 0 and "table-1/top" in {c["world_body"] for c in mock["world"]["contacts"]}
    assert wait_gone(driver.pids, 10.0) == []
