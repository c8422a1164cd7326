"""Gripper control on the sim and mujoco targets (issue 23, item 2): the gripper stage of the generated main.

The Gen3 with the shipped ``parallel-gripper`` (mounted by a world file's ``robot.tool``), real builds shared
per module:

* sim (``gravity`` and ``pd`` holding the arm): ``--gripper 0`` closes at the commanded speed (the log's
  slope within 5 %), stops at 0, the force within its limit on every cycle, ``--gripper 0.0425`` opens; the
  ``pd`` build's joint-limit stage leaves the finger to the gripper law (its speed 0.075 m/s is above the
  stage's 0.95 × limit, its 0 below the stage's bound 1e-3); bounds of ``--gripper`` just inside and outside
  (exit 1, main's status for a bad option, nothing written); the trajectory file's ``gripper`` column (exit 2
  for a bad value, as every trajectory problem);
* mujoco (``pd``): closing on a static box between the pads stalls on it (``grip_detected`` 1, the opening
  half the box width within the contacts' penetration, the force at the limit), closing on air is never
  detected and reaches 0, and a free box's ``objpose:`` columns equal a replay of the logged commands through
  MuJoCo's own Python API; its contacts with the pads are in the contact log.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from exsce.codegen.mujoco import generate_mujoco_project
from exsce.codegen.project import SimOptions, generate_project
from exsce.env.world import load_world
from exsce.env.world.tools import FINGER_MASS, GRIP_FORCE, PAD_HEIGHT, STROKE

from codegen_support import CFLAGS, build_project, compilers

DATA = Path(__file__).parent / "data" / "world"
OPEN = STROKE / 2
SPEED = 0.075  # the shipped gripper's velocity limit (m/s, per finger)
#: The Gen3 with the TCP pointing straight down (joint_2 + joint_4 + joint_6 = π), the pads closing along world y.
ARM_Q0 = [0.0, 0.3, 0.0, 1.2, 0.0, math.pi - 1.5, 0.0]
Q0 = [*ARM_Q0, OPEN]
COORDINATES = [*(f"joint_{i}" for i in range(1, 8)), "left_finger_joint"]


def _q(values: list[float]) -> str:
    return ",".join(repr(float(v)) for v in values)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gripworld")
    spec = {
        "world": "grip",
        "floorplan": str(DATA / "two.floorplan"),
        "robot": {"frame": "a", "tool": "parallel-gripper", "q0": ARM_Q0},
    }
    path = folder / "grip.world.json"
    path.write_text(json.dumps(spec))
    return path


@pytest.fixture(scope="module")
def sims(world, tmp_path_factory) -> dict[str, Path]:
    w = load_world(world)
    root = tmp_path_factory.mktemp("gripsim")
    out = {}
    for controller in ("gravity", "pd"):
        options = {"target": Q0} if controller == "pd" else {}
        generate_project(
            w.robot,
            "rne",
            "sim",
            root / controller,
            controller=controller,
            controller_options=options,
            sim=SimOptions(q0=w.robot_q0),
            gripper=w.gripper,
            end_frame=w.robot_end_frame,
        )
        out[controller] = build_project(root / controller)
    return out


@pytest.fixture(scope="module")
def mj(world, tmp_path_factory) -> Path:
    pytest.importorskip("mujoco")
    w = load_world(world)
    out = tmp_path_factory.mktemp("gripmj") / "pd"
    generate_mujoco_project(w.robot, out, world=world, controller="pd", controller_options={"target": Q0})
    return build_project(out)


def run(exe: Path, *args: str, duration: float = 1.0, expect: int = 0) -> tuple[dict, dict[str, np.ndarray], str]:
    """Run main; (JSON result, log columns by name, stderr)."""
    log = exe.parent / "log.csv"
    log.unlink(missing_ok=True)
    cmd = [str(exe), "--duration", repr(duration), "--log", str(log), "-q", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=exe.parent)
    assert r.returncode == expect, r.stdout + r.stderr
    if expect != 0:
        return {}, {}, r.stderr
    with log.open() as f:
        rows = list(csv.reader(f))
    data = np.array([[float(v) for v in row] for row in rows[1:]])
    return json.loads(r.stdout.strip().splitlines()[-1]), {n: data[:, k] for k, n in enumerate(rows[0])}, r.stderr


def slope(t: np.ndarray, q: np.ndarray, lo: float, hi: float) -> float:
    """The least-squares slope of q over the samples with lo < q < hi (the motion at its speed)."""
    inside = (q > lo) & (q < hi)
    assert inside.sum() > 50
    return float(np.polyfit(t[inside], q[inside], 1)[0])


# --- the model layer ---------------------------------------------------------------------------------------------
def test_the_world_exposes_the_gripper_spec(world, tmp_path) -> None:
    g = load_world(world).gripper
    assert g is not None
    assert (g.joint, g.coupled, g.tcp) == ("left_finger_joint", ("right_finger_joint",), "tcp")
    assert (g.open, g.closed) == (OPEN, 0.0)
    assert (g.max_force, g.max_speed) == (GRIP_FORCE, SPEED)
    assert g.mass == pytest.approx(2 * FINGER_MASS, abs=1e-12)  # both fingers move with the coordinate
    spec = json.loads(world.read_text())
    spec["robot"]["mimic"] = "independent"  # the fingers freed: no one coordinate to drive
    (tmp_path / "free.world.json").write_text(json.dumps(spec))
    assert load_world(tmp_path / "free.world.json").gripper is None
    del spec["robot"]["tool"], spec["robot"]["mimic"]
    (tmp_path / "bare.world.json").write_text(json.dumps(spec))
    assert load_world(tmp_path / "bare.world.json").gripper is None


# --- sim ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("controller", ["gravity", "pd"])
def test_sim_closes_at_the_commanded_speed_and_stops_at_zero(sims, controller) -> None:
    speed, force = 0.05, 100.0
    result, log, _ = run(sims[controller], "--gripper", f"0,{speed},{force}")
    t, q = log["t"], log["grip_q"]
    assert slope(t, q, 0.005, OPEN - 0.005) == pytest.approx(-speed, rel=0.05)  # measured: -0.05 to 1e-12
    assert np.all(np.diff(q) <= 1e-12)  # closing, never back
    assert abs(q[-1]) < 1e-6 and q.min() > -1e-6  # stopped at 0
    assert np.all(np.abs(log["grip_force"]) <= force)
    assert np.all(log["grip_detected"] == 0)  # nothing between the pads
    assert np.array_equal(log["grip_q"], log["q_left_finger_joint"])
    assert np.all(np.abs(np.diff(log["grip_ref"])) <= speed * 1e-3 * (1 + 1e-12))  # never faster than the speed
    g = result["gripper"]
    assert g["target"] == 0 and g["speed"] == speed and g["force_limit"] == force and g["reached"] is True
    assert g["detected"] is False and g["detected_time"] is None
    assert result["max_abs_dq"] < 1e-6  # the arm held (the gripper excluded from max |q - q0|)


def test_sim_opens_at_the_default_speed_past_the_joint_limit_stage(sims) -> None:
    """pd has the joint-limit stage (finger bounds 1e-3 .. 0.0415 m, 0.95 × 0.075 m/s): the gripper law's
    coordinate is left alone, so the fingers open at the full 0.075 m/s to 0.0425 and close to 0."""
    result, log, _ = run(sims["pd"], "--q0", _q([*ARM_Q0, 0.0]), "--gripper", repr(OPEN))
    q = log["grip_q"]
    assert slope(log["t"], q, 0.005, OPEN - 0.005) == pytest.approx(SPEED, rel=0.05)
    assert abs(q[-1] - OPEN) < 1e-6 and q.max() < OPEN + 1e-6
    assert result["joint_limited"] == 0 and result["gripper"]["reached"] is True


def test_sim_force_limit_holds_on_every_cycle(sims) -> None:
    """1 N cannot accelerate 0.2 kg to the reference's 7.5 m/s² (1.5 N): the law saturates, never beyond."""
    result, log, _ = run(sims["gravity"], "--gripper", "0,0.075,1")
    f = np.abs(log["grip_force"])
    assert f.max() == 1.0 and np.all(f <= 1.0)
    assert abs(log["grip_q"][-1]) < 1e-5 and np.all(log["grip_detected"] == 0)  # it still gets there
    assert result["gripper"]["force_limit"] == 1


def test_without_a_command_the_gripper_holds_its_opening(sims) -> None:
    result, log, _ = run(sims["gravity"], "--q0", _q([*ARM_Q0, 0.02]))
    assert np.all(np.abs(log["grip_q"] - 0.02) < 1e-12) and np.all(log["grip_ref"] == 0.02)
    assert result["gripper"]["target"] == 0.02 and result["gripper"]["force_limit"] == GRIP_FORCE


@pytest.mark.parametrize(
    "value",
    ["0", repr(OPEN), "0.02,0.075", "0.02,0.075,235", "0.02,1e-6,1e-6", "0.0425,0.075,235.0"],
)
def test_gripper_values_just_inside_are_taken(sims, value) -> None:
    result, _, _ = run(sims["gravity"], "--gripper", value, duration=0.01)
    numbers = [float(v) for v in value.split(",")]
    g = result["gripper"]
    assert [g["target"], g["speed"], g["force_limit"]][: len(numbers)] == numbers


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("-1e-9", "opening -1e-09 m outside [0, 0.0425]"),
        ("0.04250001", "opening 0.0425 m outside [0, 0.0425]"),
        ("0.02,0", "speed 0 m/s outside (0, 0.075]"),
        ("0.02,0.07500001", "speed 0.075 m/s outside (0, 0.075]"),
        ("0.02,0.075,0", "force 0 N outside (0, 235]"),
        ("0.02,0.075,235.0001", "force 235 N outside (0, 235]"),
        ("0.02,-0.01", "speed -0.01 m/s outside"),
        ("nan", "opening nan m outside"),
        ("0.02,inf", "speed inf m/s outside"),
        ("0.02,0.07,100,1", "expected OPENING[,SPEED[,FORCE]]"),
        ("", "expected OPENING[,SPEED[,FORCE]]"),
        ("half", "expected OPENING[,SPEED[,FORCE]]"),
    ],
)
def test_gripper_values_just_outside_exit_1_writing_nothing(sims, value, message) -> None:
    exe = sims["gravity"]
    _, _, err = run(exe, "--gripper", value, expect=1)
    assert message in err and "usage: main" in err
    assert not (exe.parent / "log.csv").exists()


WINDOW_60 = 60.0 / 8000.0 + 2e-3  # the reference's window at 60 N (kp = 8000 N/m)


@pytest.mark.parametrize(("ref0", "first"), [(0.026, 0.026), (0.0, 0.03 - WINDOW_60), (OPEN, 0.03 + WINDOW_60)])
def test_sim_goes_on_from_a_given_reference_within_the_window(sims, ref0, first) -> None:
    """--gripper-ref0: the reference a run starts from (a squeeze carried over), kept within W = force / kp + 2 mm
    of the opening (kp = 8000 N/m: at 60 N, 9.5 mm); the first force is the PD's on it (plus the reference's
    acceleration towards the target fed forward: 0.2 kg × 7.5 m/s² = 1.5 N)."""
    q0 = _q([*ARM_Q0, 0.03])
    _, log, _ = run(
        sims["gravity"], "--q0", q0, "--gripper", "0.03,0.075,60", "--gripper-ref0", repr(ref0), duration=0.2
    )
    assert log["grip_ref"][0] == pytest.approx(first, abs=1e-12)
    law = 8000.0 * (first - 0.03) + 1.5 * np.sign(0.03 - first)
    assert log["grip_force"][0] == pytest.approx(float(np.clip(law, -60, 60)), abs=1e-6)
    assert abs(log["grip_q"][-1] - 0.03) < 1e-4  # back at the commanded opening


@pytest.mark.parametrize("ref0", ["-1e-9", "0.04250001", "nan", "", "0.01,0.02"])
def test_a_reference_outside_the_stroke_exits_1(sims, ref0) -> None:
    _, _, err = run(sims["gravity"], "--gripper", "0.02", "--gripper-ref0", ref0, expect=1)
    assert f"--gripper-ref0 {ref0}: expected an opening in [0, 0.0425] m" in err


TRAJECTORY_HEAD = "t," + ",".join(f"q_{n}" for n in COORDINATES)


def test_the_trajectory_files_gripper_column_commands_on_arrival(sims, tmp_path) -> None:
    """Each waypoint's gripper command (opening, optional gripper_speed) applies from its planned arrival;
    the finger's own q_ column does not drive it."""
    arm = _q([0.1, *ARM_Q0[1:]])
    path = tmp_path / "w.csv"
    path.write_text(
        f"{TRAJECTORY_HEAD},gripper,gripper_speed\n0.5,{arm},{OPEN},0.01,0.05\n2.0,{arm},{OPEN},0.04,0.02\n"
    )
    result, log, _ = run(sims["pd"], "--trajectory", str(path), duration=4.0)
    t, ref, q = log["t"], log["grip_ref"], log["grip_q"]
    arrival = result["setpoint_end"]
    moving = t[np.abs(np.diff(ref, prepend=ref[0])) > 0]
    assert moving.size and moving[0] == pytest.approx(0.5 + 0.001, abs=2e-3)  # the first waypoint's arrival
    assert arrival == pytest.approx(2.0, abs=1e-6)  # the file's pace: no stretching
    assert ref[t <= 0.5].max() == OPEN  # held until then
    first = t < arrival
    assert slope(t[first], q[first], 0.012, 0.04) == pytest.approx(-0.05, rel=0.05)  # the first row's speed
    assert abs(q[first][-1] - 0.01) < 1e-6  # its opening, held
    assert slope(t[~first], q[~first], 0.012, 0.039) == pytest.approx(0.02, rel=0.05)  # the second row's
    assert abs(q[-1] - 0.04) < 1e-6 and result["goal_reached"] is True  # its opening; the arm's goal too


@pytest.mark.parametrize(
    ("columns", "row", "message"),
    [
        ("gripper", "0.05", ":2: gripper: opening 0.05 m outside [0, 0.0425]"),
        ("gripper,gripper_force", "0.01,300", ":2: gripper: force 300 N outside (0, 235]"),
        ("gripper_speed", "0.05", "gripper_speed or gripper_force without a gripper column"),
        ("gripper,gripper", "0.01,0.01", 'column "gripper" given twice'),
        ("grip", "0.01", 'unknown column "grip" (expected q_<joint> or qd_<joint> of the model\'s joints or gripper'),
    ],
)
def test_a_bad_gripper_column_exits_2(sims, tmp_path, columns, row, message) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(f"{TRAJECTORY_HEAD},{columns}\n0.5,{_q(Q0)},{row}\n")
    _, _, err = run(sims["pd"], "--trajectory", str(path), expect=2)
    assert message in err, err


@pytest.mark.parametrize("compiler", compilers())
def test_the_gripper_module_is_strict_c99_without_heap_and_usable_from_cxx(sims, compiler, tmp_path) -> None:
    root = sims["gravity"].parents[1]
    src = next((root / "src").glob("*_gripper.c"))
    header = next((root / "include").glob("*_gripper.h"))
    flags = [*CFLAGS, "-I", str(root / "include")]
    r = subprocess.run([compiler, *flags, "-c", str(src), "-o", str(tmp_path / "g.o")], capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr, r.stderr
    assert not any(word in src.read_text() for word in ("malloc", "calloc", "realloc", "free(", "alloca"))
    use = tmp_path / "use.cpp"
    use.write_text(
        f'#include "{header.name}"\nint main() {{ return sizeof(gen3_parallel_gripper_gripper) > 0 ? 0 : 1; }}\n'
    )
    cxx = {"gcc": "g++", "clang": "clang++"}[compiler]
    if shutil.which(cxx):
        r = subprocess.run(
            [
                cxx,
                "-std=c++11",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-I",
                str(root / "include"),
                "-fsyntax-only",
                str(use),
            ],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0 and not r.stderr, r.stderr


# --- mujoco ------------------------------------------------------------------------------------------------------
def _tcp(mjcf: Path) -> tuple[np.ndarray, np.ndarray]:
    """The TCP's position and the palm's orientation (MuJoCo quaternion w x y z) at Q0 in the MJCF."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(mjcf))
    d = mujoco.MjData(m)
    for name, v in zip(COORDINATES, Q0, strict=True):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = v
    mujoco.mj_forward(m, d)
    palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "palm")
    rotation = d.xmat[palm].reshape(3, 3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, d.xmat[palm])
    return d.xpos[palm] + rotation @ [0.0, 0.0, PAD_HEIGHT], quat


def _text(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def with_box(exe: Path, name: str, width: float, free: bool) -> Path:
    """The project's world with a box between the pads (its width along the closing direction): static (a
    world geom, the palm's orientation) or free (a 0.1 kg body with a <freejoint> on a table, its top below
    the palm)."""
    world = exe.parents[1] / "world.xml"
    tcp, quat = _tcp(world)
    tree = ET.parse(world)
    body = tree.getroot().find("worldbody")
    assert body is not None
    if free:
        a, b, c = 0.04, width, 0.044
        box = ET.SubElement(body, "body", name="box", pos=_text(tcp + np.array([0.0, 0.003, -0.005])))
        ET.SubElement(box, "freejoint", name="box_free")
        inertia = [0.1 / 12 * (b * b + c * c), 0.1 / 12 * (a * a + c * c), 0.1 / 12 * (a * a + b * b)]
        ET.SubElement(box, "inertial", pos="0 0 0", mass="0.1", diaginertia=_text(inertia))
        ET.SubElement(box, "geom", name="box_geom", type="box", size=_text([a / 2, b / 2, c / 2]))
        table = _text(tcp - np.array([0.0, 0.0, 0.037]))
        ET.SubElement(body, "geom", name="table", type="box", size="0.1 0.1 0.01", pos=table)
    else:
        size = _text([0.02, width / 2, 0.02])
        ET.SubElement(body, "geom", name="box_geom", type="box", size=size, pos=_text(tcp), quat=_text(quat))
    path = exe.parent / name
    tree.write(path)
    return path


def assert_the_law(log: dict[str, np.ndarray], limit: float, h: float = 0.001) -> None:
    """Every logged force is the documented law on the logged reference (its rate and acceleration from its
    steps), opening and rate: clamp(kp (r - q) + kd (v - qd) + m a, ±limit), kp = m w², kd = 2 m w, w = 0.2 / h."""
    m = 2 * FINGER_MASS
    w = 0.2 / h
    r, q, qd, f = log["grip_ref"], log["grip_q"], log["qd_left_finger_joint"], log["grip_force"]
    v = np.concatenate([[0.0], np.diff(r) / h])  # the rate at each cycle (at rest at the start)
    a = np.diff(v) / h  # over each cycle's step (the last row has no next step)
    law = np.clip(m * w * w * (r[:-1] - q[:-1]) + 2 * m * w * (v[:-1] - qd[:-1]) + m * a, -limit, limit)
    np.testing.assert_allclose(f[:-1], law, rtol=0, atol=1e-6)


def test_mujoco_closing_on_a_box_stalls_on_it(mj) -> None:
    """A 30 mm box at the TCP: the pads stop on it, the reference runs on until it leads them by the window W =
    60 N / kp + 2 mm (anti-windup), the PD saturates at the 60 N limit and the stage reports the object; the
    opening stays at half the box width within the soft contact's penetration (measured 0.77 mm at 60 N; 1.1 mm
    at 100 N). At 235 N the reference stops at the target 0 (W = 31 mm is more than the 15 mm to it): the PD
    squeezes with kp × 15 mm = 120 N < 235 N, and the stall is detected all the same (reference at the target,
    fingers at rest short of it)."""
    width, force = 0.03, 60.0
    result, log, _ = run(mj, "--mjcf", str(with_box(mj, "box.xml", width, free=False)), "--gripper", f"0,0.075,{force}")
    q, f, detected = log["grip_q"], log["grip_force"], log["grip_detected"]
    assert np.all(np.abs(f) <= force)
    first = int(np.argmax(detected == 1))
    assert detected[first] == 1 and np.all(detected[first:] == 1)  # detected, and it stays so
    assert np.all(f[first:] == -force)  # at the limit while stalled
    assert np.all(detected[log["grip_ref"] > q - 1e-3] == 0)  # never before the reference passed the pads
    assert np.all(np.abs(q[first:] - width / 2) < 2e-3) and abs(q[-1] - width / 2) < 1e-3
    assert abs(log["mimic:right_finger_joint"][-1] - width / 2) < 1e-3  # the other finger on the other face
    g = result["gripper"]
    assert g["detected"] is True and g["detected_time"] == pytest.approx(log["t"][first]) and g["reached"] is False
    assert_the_law(log, force)
    with (mj.parent / "mujoco_contacts.csv").open() as fh:
        pads = {row["robot_body"] for row in csv.DictReader(fh) if row["world_geom"] == "box_geom"}
    assert pads == {"left_finger", "right_finger"}
    kp = 2 * FINGER_MASS * (0.2 / 0.001) ** 2  # 8000 N/m
    window = force / kp + 2e-3
    assert np.all(log["grip_ref"] >= q - window - 1e-12) and log["grip_ref"][-1] == pytest.approx(q[-1] - window)
    # at the full 235 N the PD at rest asks for kp q only, short of the limit: a stall at the target
    result, log, _ = run(mj, "--mjcf", str(mj.parent / "box.xml"), "--gripper", "0")
    q = log["grip_q"][-1]
    assert abs(q - width / 2) < 2e-3 and result["gripper"]["detected"] and log["grip_detected"][-1] == 1
    assert log["grip_force"][-1] == pytest.approx(-kp * q, rel=1e-3) and log["grip_ref"][-1] == 0.0
    first = int(np.argmax(log["grip_detected"] == 1))
    assert log["grip_ref"][first] == 0.0 and np.all(log["grip_detected"][first:] == 1)
    assert np.all(np.abs(log["qd_left_finger_joint"][first:]) <= 1e-3)


def test_mujoco_closing_on_air_is_never_detected_and_reaches_zero(mj) -> None:
    result, log, _ = run(mj, "--gripper", "0,0.075,60")
    assert np.all(log["grip_detected"] == 0) and result["gripper"]["detected_time"] is None
    assert abs(log["grip_q"][-1]) < 1e-4 and abs(log["mimic:right_finger_joint"][-1]) < 1e-4
    assert slope(log["t"], log["grip_q"], 0.005, OPEN - 0.005) == pytest.approx(-SPEED, rel=0.05)
    assert np.all(np.abs(log["grip_force"]) <= 60.0) and result["contacts"] == 0


def _gripper_motor(exe: Path, name: str, gear: str | None) -> Path:
    """The project's world with its gripper motor's gear changed, or (``None``) without the motor."""
    tree = ET.parse(exe.parents[1] / "world.xml")
    actuator = tree.getroot().find("actuator")
    assert actuator is not None
    motor = actuator.find("motor[@name='exsce_gripper']")
    assert motor is not None and motor.get("gear") == "1"
    if gear is None:
        tree.getroot().remove(actuator)
    else:
        motor.set("gear", gear)
    path = exe.parent / name
    tree.write(path)
    return path


def test_mujoco_drives_the_finger_through_the_gripper_motor_and_refuses_a_geared_one(mj) -> None:
    """Closing on air through the motor and, the motor removed, through qfrc_applied: the same physics."""
    base = _gripper_motor(mj, "motor.xml", "1")
    bare = _gripper_motor(mj, "bare.xml", None)
    _, by_motor, _ = run(mj, "--mjcf", str(base), "--gripper", "0,0.075,60", duration=0.3)
    _, by_force, _ = run(mj, "--mjcf", str(bare), "--gripper", "0,0.075,60", duration=0.3)
    assert by_motor["grip_q"][-1] < OPEN - 0.02
    np.testing.assert_allclose(by_motor["grip_q"], by_force["grip_q"], rtol=0, atol=1e-12)
    geared = _gripper_motor(mj, "geared.xml", "2")
    _, _, err = run(mj, "--mjcf", str(geared), "--gripper", "0", duration=0.1, expect=1)
    assert f"{geared}: actuator 'exsce_gripper' is not a gear-1 motor on a joint of the robot" in err


def test_mujoco_logs_a_free_box_as_mujoco_moves_it(mj) -> None:
    """The pads close on a free box on a table: its objpose columns are MuJoCo's own qpos, replayed from the
    logged commands (qfrc_applied on the coordinates) with the mujoco Python API; its contacts with the
    pads are robot-world contacts of the contact log."""
    import mujoco

    world = with_box(mj, "free.xml", 0.04, free=True)
    _, log, _ = run(mj, "--mjcf", str(world), "--q0", _q(Q0), "--gripper", "0,0.075,20", duration=0.8)
    m = mujoco.MjModel.from_xml_path(str(world))
    d = mujoco.MjData(m)

    def joint(name: str) -> int:
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)

    for n in COORDINATES:
        d.qpos[m.jnt_qposadr[joint(n)]] = log[f"q_{n}"][0]
    d.qpos[m.jnt_qposadr[joint("right_finger_joint")]] = log["q_left_finger_joint"][0]
    mujoco.mj_forward(m, d)
    adr = m.jnt_qposadr[joint("box_free")]
    logged = np.stack([log[f"objpose:box/{a}"] for a in ("x", "y", "z", "qx", "qy", "qz", "qw")], axis=1)
    replayed = np.zeros_like(logged)
    for k in range(len(logged)):
        p = d.qpos[adr : adr + 7]
        replayed[k] = [p[0], p[1], p[2], p[4], p[5], p[6], p[3]]
        d.qfrc_applied[:] = 0.0
        for n in COORDINATES:
            d.qfrc_applied[m.jnt_dofadr[joint(n)]] = log[f"tau_{n}"][k]
        mujoco.mj_step(m, d)
    assert np.max(np.abs(replayed - logged)) <= 1e-9
    assert np.max(np.abs(logged[:, 1] - logged[0, 1])) > 1e-4  # the pads moved it (centred it between them)
    assert np.any(log["grip_detected"] == 1)
    with (mj.parent / "mujoco_contacts.csv").open() as fh:
        pads = {row["robot_body"] for row in csv.DictReader(fh) if row["world_body"] == "box"}
    assert pads == {"left_finger", "right_finger"}


def test_mujoco_without_a_gripper_has_no_stage(world, tmp_path) -> None:
    from exsce.codegen.mujoco import mujoco_project_files

    w = load_world(world)
    files, _ = mujoco_project_files(w.robot, world=world, gripper=None)
    assert "--gripper" not in files["main.c"] and not any("gripper.c" in k for k in files)
    files, _ = mujoco_project_files(w.robot, world=world)
    assert "grip_detected" in files["main.c"] and any(k.endswith("_gripper.c") for k in files)


def test_mujoco_main_starts_the_free_bodies_where_free_q0_puts_them(mj) -> None:
    """--free-q0 (the mujoco driver carries a grasped object from segment to segment with it): the free box
    starts at the given pose (the quaternion normalised, x y z w), at rest; a wrong count or a zero quaternion
    is main's bad-option status, 1, naming the option."""
    world = with_box(mj, "free.xml", 0.04, free=True)
    pose = [0.31, -0.02, 0.9, 0.0, 0.0, 0.6, 0.8]  # in the air: the first logged row is before any step
    _, log, _ = run(mj, "--mjcf", str(world), "--q0", _q(Q0), "--free-q0", _q(pose), duration=0.0)
    first = [log[f"objpose:box/{a}"][0] for a in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    np.testing.assert_allclose(first, pose, atol=1e-12)
    doubled = _q([*pose[:3], 0.0, 0.0, 1.2, 1.6])  # not unit: normalised to the same rotation
    _, log, _ = run(mj, "--mjcf", str(world), "--q0", _q(Q0), "--free-q0", doubled, duration=0.0)
    np.testing.assert_allclose([log[f"objpose:box/{a}"][0] for a in ("qz", "qw")], [0.6, 0.8], atol=1e-12)
    for bad in (_q(pose[:6]), _q([*pose, 0.0]), _q([*pose[:3], 0.0, 0.0, 0.0, 0.0]), _q([*pose[:6], float("nan")])):
        _, _, err = run(mj, "--mjcf", str(world), "--q0", _q(Q0), "--free-q0", bad, duration=0.0, expect=1)
        assert "--free-q0: expected 7 finite comma-separated numbers" in err, err
