"""End-to-end: the Cartesian set-point ramp of the sim main (``--pose-speed``, ``--pose-angular-speed``,
targets/sim/README.md "Pose ramp") in the kitchen example's reaches, through the scenario driver.

One build of the kitchen binding's controllers per module (real gcc/cmake). The referees are independent
of the generated code: Pinocchio's forward kinematics of the vendor Gen3 URDF, the mount written in the
world file (xyz + rpy), the URDF's velocity limits and the speeds we ask for.
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from exsce.bdd.run.drivers import open_driver
from exsce.bdd.run.drivers.project import controller_choice
from exsce.bdd.run.recording import DriverSetup, RunPlan, Segment
from exsce.errors import UsageError
from pin_support import PinGen3

REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"
WORLD = KITCHEN / "kitchen.world.json"
BINDING = json.loads((KITCHEN / "kitchen.run.json").read_text())
READY = tuple(BINDING["configurations"]["k:cfg-ready"])
OBJECTS = ("k:obj-cup", "k:obj-box", "k:obj-bottle")
SPEED = 0.15  # m/s, main's default --pose-speed
GOAL_TOL = 0.005  # m, the binding's default goal tolerance


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _mount() -> np.ndarray:
    """world ← robot root, from the world file's robot pose (its frame "kitchen" is the world's origin)."""
    spec = json.loads(WORLD.read_text())["robot"]
    assert spec["frame"] == "kitchen"
    m = np.eye(4)
    m[:3, :3] = _rpy(*spec["pose"]["rpy"])
    m[:3, 3] = spec["pose"]["xyz"]
    return m


@pytest.fixture(scope="module")
def pin() -> PinGen3:
    return PinGen3()


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("ramp-cache")


def _driver(cache_dir: Path, **reach_options: float):
    controllers = {k: dict(v) for k, v in BINDING["controllers"].items()}
    controllers["reach"].update(reach_options)
    return open_driver("sim", DriverSetup(WORLD, controllers, cache_dir))


@pytest.fixture(scope="module")
def sim(cache_dir: Path):
    driver = _driver(cache_dir)
    yield driver
    driver.close()


@pytest.fixture(scope="module")
def stepping(cache_dir: Path):
    """The binding asking for no ramp (pose_speed 0): the old step to the goal; same build."""
    driver = _driver(cache_dir, pose_speed=0.0)
    yield driver
    driver.close()


def _reach_point_root(name: str) -> np.ndarray:
    obj = BINDING["objects"][name]
    assert obj["frame"] == "world"
    p_world = np.array(obj["position"], dtype=float) + np.array(obj["approach"], dtype=float)
    return (np.linalg.inv(_mount()) @ np.append(p_world, 1.0))[:3]


def _reach(driver, pin: PinGen3, name: str, work: Path):
    """Reach ``name``'s reach point from cfg-ready keeping the start orientation (as world.reach plans it)."""
    start = pin.pose(READY)
    goal = _reach_point_root(name)
    pose = (*start[:3, :3].T.reshape(-1), *goal)  # rotation column-major, then position
    seg = Segment("reach", "reach", 10.0, "r-start", "r-end", pose_goal=tuple(pose), goal_tol=GOAL_TOL, settle_s=0.5)
    rec = driver.run(RunPlan(READY, (seg,)), work)
    assert rec.failure == ""
    log = np.genfromtxt(work / rec.artifacts["seg00-reach-log"], delimiter=",", names=True)
    return rec, log, start, goal


_measured: dict[str, str] = {}


@pytest.mark.parametrize("name", OBJECTS)
def test_the_ramped_reach_arrives_within_the_velocity_limits(sim, pin, name, tmp_path):
    rec, log, start, goal = _reach(sim, pin, name, tmp_path)
    # arrived: the end frame (Pinocchio, vendor URDF, world mount) within 5 mm of the reach point in the world
    reach_world = np.array(BINDING["objects"][name]["position"]) + np.array(BINDING["objects"][name]["approach"])
    end_world = (_mount() @ pin.pose(rec.q[-1]))[:3, 3]
    error = float(np.linalg.norm(end_world - reach_world))
    assert error <= 5e-3
    # every logged joint velocity below the URDF's limit
    ratio = np.max(np.abs(rec.qd), axis=0) / pin.velocity_limit
    assert np.all(ratio < 1.0), ratio
    # the set-point starts at the end frame's pose, ends at the goal and moves at most at SPEED
    xref = np.column_stack([log["xref"], log["yref"], log["zref"]])
    np.testing.assert_allclose(xref[0], start[:3, 3], atol=1e-5)  # the generated FPK of q0 (µm from the URDF)
    np.testing.assert_allclose(xref[-1], goal, atol=1e-12)
    speed = np.linalg.norm(np.diff(xref, axis=0), axis=1) / np.diff(log["t"])
    assert np.max(speed) <= SPEED * (1 + 1e-9)
    distance = float(np.linalg.norm(goal - start[:3, 3]))
    arrived = float(log["t"][np.flatnonzero(np.linalg.norm(xref - goal, axis=1) == 0.0)[0]])
    assert arrived >= distance / SPEED - 2e-3  # no faster than the speed allows ...
    # ... and main's goal (--pose-tol, --stop-after-goal 0.5 s) counts only once the ramp arrived
    assert rec.t[-1] >= arrived + 0.5 - 1e-9
    _measured[name] = (
        f"{name}: {distance:.3f} m, set-point arrived {arrived:.3f} s, goal {rec.events['r-end']:.3f} s, "
        f"end error {error * 1e3:.2f} mm, max |qd|/limit {ratio.max():.3f} (joint_{int(ratio.argmax()) + 1})"
    )
    print("\n" + _measured[name])


def test_the_old_step_rides_the_joint_limit_stage(stepping, pin, tmp_path):
    """--pose-speed 0 (the binding's pose_speed 0): the set-point is the goal from the first cycle, and the
    controller asks for more than the joints' velocity limits (1.5 to 5.7 x before the joint-limit stage):
    the stage holds the fastest joint at its bound, 0.95 of the limit (targets/sim/README.md); the ramp
    keeps the stage idle."""
    worst = 0.0
    for name in ("k:obj-box", "k:obj-bottle"):
        rec, log, _, goal = _reach(stepping, pin, name, tmp_path / name[2:])
        np.testing.assert_allclose(np.column_stack([log["xref"], log["yref"], log["zref"]])[0], goal, atol=1e-12)
        worst = max(worst, float(np.max(np.max(np.abs(rec.qd), axis=0) / pin.velocity_limit)))
    assert 0.94 < worst <= 0.95 + 1e-5


def test_the_ramp_turns_at_the_angular_speed(sim, pin, tmp_path):
    """A pure rotation (0.8 rad about an axis through the end frame's origin): the ramp takes at least
    θ / W, the frame turns at most about at W (Pinocchio, from the logged q) and ends at the goal rotation."""
    _, main = sim.build("reach")
    start = pin.pose(READY)
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    angle, w_max = 0.8, 0.4
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    turn = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    goal_rot = start[:3, :3] @ turn
    pose = ",".join(repr(float(v)) for v in (*goal_rot.T.reshape(-1), *start[:3, 3]))
    log = tmp_path / "turn.csv"
    q0 = ",".join(repr(v) for v in READY)
    args = [str(main), "--duration", "4", "--q0", q0, "--param", f"q_ns={q0}", "--setpoint", f"pose={pose}"]
    args += ["--pose-angular-speed", repr(w_max), "--log", str(log), "-q"]
    r = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout.splitlines()[-1])
    assert result["pose_setpoint_end"] >= angle / w_max - 1e-3
    data = np.genfromtxt(log, delimiter=",", names=True)
    q = np.column_stack([data[f"q_joint_{i}"] for i in range(1, 8)])
    rots = [pin.pose(x)[:3, :3] for x in q[::20]]
    step_angles = [math.acos(min(1.0, (np.trace(a.T @ b) - 1) / 2)) for a, b in itertools.pairwise(rots)]
    assert max(step_angles) / (20 * 1e-3) <= 1.2 * w_max  # the frame follows the set-point (a small overshoot)
    end_error = math.acos(min(1.0, (np.trace(rots[-1].T @ goal_rot) - 1) / 2))
    assert end_error < 1e-2
    assert np.linalg.norm(pin.pose(q[-1])[:3, 3] - start[:3, 3]) < 2e-3


@pytest.mark.parametrize(
    ("value", "message"),
    [(-0.1, "pose_speed: must be a number >= 0"), ("fast", "pose_speed: must be a number >= 0")],
)
def test_a_bad_pose_speed_in_the_binding_is_a_clear_error(value, message, tmp_path):
    setup = DriverSetup(WORLD, {"reach": {"controller": "cartesian-impedance", "pose_speed": value}}, tmp_path)
    with pytest.raises(UsageError, match=message):
        controller_choice(setup, "reach", list(READY))
    setup = DriverSetup(WORLD, {"reach": {"controller": "cartesian-impedance", "pose_angular_speed": 0}}, tmp_path)
    with pytest.raises(UsageError, match="pose_angular_speed: must be a number > 0"):
        controller_choice(setup, "reach", list(READY))


def test_the_velocity_guard_slows_a_fast_ramp(sim, pin, tmp_path):
    """At 0.3 m/s joint_7 goes past 0.8 of its limit on the way to the bottle: the guard slows the ramp
    (cycles counted, arrival later than the trapezoid's |p1 - p0| / V + 0.25 s); --pose-guard 0 does not."""
    _, main = sim.build("reach")
    start = pin.pose(READY)
    goal = _reach_point_root("k:obj-bottle")
    pose = ",".join(repr(float(v)) for v in (*start[:3, :3].T.reshape(-1), *goal))
    q0 = ",".join(repr(v) for v in READY)
    nominal = float(np.linalg.norm(goal - start[:3, 3])) / 0.3 + 0.25  # RAMP_ACCEL_TIME: 0.25 s
    ends = {}
    for share in ("0.8", "0"):
        args = [str(main), "--duration", "4", "--q0", q0, "--param", f"q_ns={q0}", "--setpoint", f"pose={pose}"]
        args += ["--pose-speed", "0.3", "--pose-guard", share, "--no-log", "-q"]
        r = subprocess.run(args, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        result = json.loads(r.stdout.splitlines()[-1])
        ends[share] = (result["pose_setpoint_end"], result["pose_ramp_slowed_cycles"])
    assert ends["0"][0] == pytest.approx(nominal, abs=5e-3) and ends["0"][1] == 0
    assert ends["0.8"][0] > nominal + 0.02 and ends["0.8"][1] > 50
