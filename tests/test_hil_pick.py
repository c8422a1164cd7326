"""The shipped kitchen stories through the real HIL chain (issue 23): ``exsce-bdd run --target kinova_gen3``
with the mock Gen3 simulating the job's world in MuJoCo (``exsce-hil up --world``).

Checked: a reach row of examples/kitchen/kitchen.bdd and the open-door story pass on kinova_gen3 (both were
undefined there: the gen3 ``main`` runs the Cartesian build with the sim main's pose ramp, ``--pose``; the
door's hinge comes from the mock's world log), the Gen3 + gripper holds and reaches (its controller's model
with the fingers held), the cube pick of the pick story passes (the gripper channel, pad contacts and the
cube's pose from the mock), killing the mock mid-grasp fails it with "robot lost" and leaves no process,
``--gripper`` is checked at its bounds. One job each, one build cache per module (CI budget).
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals

pytest.importorskip("mujoco")
pytest.importorskip("zenoh")
pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]
REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"


def run(folder: Path, story: str, pattern: str, cache: Path) -> dict[str, Any]:
    """exsce-bdd run of ``story`` (copied into ``folder``) on kinova_gen3, the rows matching ``pattern``."""
    out = folder / "report"
    argv = ["run", str(folder / f"{story}.bdd"), "--binding", str(folder / f"{story}.run.json")]
    argv += ["--target", "kinova_gen3", "-n", pattern, "-o", str(out), "-j", "1", "-q", "--cache-dir", str(cache)]
    code = bdd_main(argv)
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    assert code in (0, 1) and results, f"exsce-bdd run exited {code}"
    return {r["job"]["scenario"].split(":")[-1]: r for r in results}


def copy_story(folder: Path, story: str) -> Path:
    """The example ``story`` (bdd, scene, world, floor plan) in ``folder``, its binding without the floor-plan
    variants (one job per row)."""
    for suffix in (".bdd", ".scene", ".world.json"):
        if (KITCHEN / f"{story}{suffix}").is_file():
            shutil.copy(KITCHEN / f"{story}{suffix}", folder / f"{story}{suffix}")
    shutil.copy(KITCHEN / "kitchen.scene", folder / "kitchen.scene")
    shutil.copy(KITCHEN / "kitchen.floorplan", folder / "kitchen.floorplan")
    binding = json.loads((KITCHEN / f"{story}.run.json").read_text())
    binding.pop("variants", None)
    (folder / f"{story}.run.json").write_text(json.dumps(binding))
    return folder


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("hil-pick-cache")


def clauses(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c["hook"]: c for c in r["record"]["clauses"]}


def test_a_reach_row_passes_through_the_hil_chain(cache: Path, tmp_path: Path) -> None:
    binding = json.loads((KITCHEN / "kitchen.run.json").read_text())
    results = run(copy_story(tmp_path, "kitchen"), "kitchen", r"reach -- 1$", cache)
    r = results["reach -- 1"]
    c = clauses(r)
    assert r["status"] == "passed", (r.get("reason"), r["record"]["notes"])
    assert c["reach"]["status"] == "passed" and c["moves_safely"]["status"] == "passed"
    assert c["is_near"]["measured"] <= binding["tolerances"]["near"]
    assert any(n.startswith("kinova_gen3: chain ready") for n in r["record"]["notes"]), r["record"]["notes"]
    assert r["record"]["build"], "the job ran a build"


def test_the_door_opens_through_the_hil_chain(cache: Path, tmp_path: Path) -> None:
    """The open-door story on kinova_gen3: the arm pushes the door of the mock's world fully open (its hinge
    angle per step from the mock's world log, joined with main's rows)."""
    r = run(copy_story(tmp_path, "kitchen_door"), "kitchen_door", r"open-door", cache)["open-door -- 1"]
    c = [x for x in r["record"]["clauses"] if x["hook"] == "in_state"]
    assert r["status"] == "passed", (r.get("reason"), r["record"]["notes"])
    assert len(c) == 2 and all(x["status"] == "passed" for x in c) and c[-1]["measured"] <= 0.05, c
    print(f"HIL open door: {r['duration_s']:.1f} s wall")


def test_the_gen3_with_the_gripper_holds_and_reaches_through_the_hil_chain(cache: Path, tmp_path: Path) -> None:
    """The pick world's robot (Gen3 + parallel gripper) on kinova_gen3: the controller's model has the fingers
    held (the tool's mass on the wrist), so a 1 s gravity-compensated hold stays within 1e-4 rad (measured
    1.6e-6; without the tool's mass in the model the wrist torques are 0.5 N·m off); a reach
    above the cup (the TCP) ends within 1 cm; the mock's gripper stage held the fingers open."""
    from exsce.bdd.run.drivers.gen3 import Gen3Driver
    from exsce.bdd.run.drivers.project import world_robot
    from exsce.bdd.run.recording import DriverSetup, RunPlan, Segment
    from hil_support import free_port, wait_gone

    world = KITCHEN / "kitchen_pick.world.json"
    controllers = json.loads((KITCHEN / "kitchen_pick.run.json").read_text())["controllers"]
    robot = world_robot(world)
    mount = robot.mount
    goal_world = np.array([-0.45, 0.5, 0.95, 1.0])  # 20 cm above the cup's base, TCP pointing down
    goal = np.linalg.solve(mount, goal_world)[:3]
    down = mount[:3, :3].T @ np.diag([1.0, -1.0, -1.0])
    pose = (*down.T.reshape(-1), *goal)  # rotation column-major, then position (root frame)
    plan = RunPlan(
        tuple(robot.q0),
        (
            Segment("hold", "move", 1.0, "e:hold-start", "e:hold-end", settle_s=0.0),
            Segment("reach", "reach", 6.0, "e:reach-start", "e:reach-end", pose_goal=pose, goal_tol=0.01, settle_s=0.2),
        ),
    )
    driver = Gen3Driver(DriverSetup(world, controllers, cache, port=free_port(), end_frame="tcp"))
    rec = driver.run(plan, tmp_path)
    assert rec.failure == "" and not rec.protective_stop, (rec.failure, rec.notes)
    assert rec.joints[-1] == "left_finger_joint" and rec.q.shape[1] == 8
    hold = rec.t < rec.events["e:hold-end"]
    drift = np.abs(rec.q[hold, :7] - np.array(robot.q0[:7])).max()
    print(f"hold with the gripper: drift {drift:.3g} rad; reach end {rec.events['e:reach-end']:.3f} s")
    assert drift < 1e-4
    assert rec.events["e:reach-end"] < rec.events["e:reach-start"] + 6.0, rec.events  # the goal was reached
    mock = json.loads((tmp_path / "hil-up.out").read_text().split("exsce-hil mock: stopped ")[1].splitlines()[0])
    grip = mock["world"]["gripper"]
    assert abs(grip["opening"] - robot.q0[7]) < 1e-4 and grip["commands"] == 0 and not grip["detected"]
    assert wait_gone(driver.pids, 10.0) == []


@pytest.fixture(scope="module")
def pick(cache: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The cube row of the shipped pick story on kinova_gen3 (run once)."""
    folder = copy_story(tmp_path_factory.mktemp("hil-pick"), "kitchen_pick")
    return run(folder, "kitchen_pick", r"pick -- 1$", cache)["pick -- 1"]


def test_the_cube_pick_passes_through_the_hil_chain(pick: dict[str, Any]) -> None:
    """Picked, held and lifted by friction through the real chain: the gripper channel closed the fingers (the
    mock's gripper stage stopped on the cube), both pads touched it (MuJoCo's contacts from the mock's world
    log), it rose with the TCP by the pre-grasp clearance."""
    binding = json.loads((KITCHEN / "kitchen_pick.run.json").read_text())
    c = clauses(pick)
    assert pick["status"] == "passed", (pick.get("reason"), pick["record"]["notes"])
    assert c["is_held"]["status"] == "passed" and c["moves_safely"]["status"] == "passed"
    held = binding.get("tolerances", {}).get("held", 0.01)
    assert 0.0 <= c["is_held"]["measured"] <= held
    signals = load_signals(pick)
    z = np.array(next(v for k, v in signals.items() if k.startswith("objpos_cup-1/") and k.endswith("_z")))
    assert z.max() - z[0] > 0.08, (z[0], z.max())  # lifted by (about) the 0.1 m clearance
    print(f"HIL cube pick: {pick['duration_s']:.1f} s wall; {pick['record']['notes']}")


def _processes_naming(text: str) -> list[int]:
    """Live processes whose command line contains ``text``."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmd and state not in ("Z", "X"):
            out.append(int(entry.name))
    return out


def test_killing_the_mock_mid_grasp_fails_the_pick_with_robot_lost(cache: Path, tmp_path: Path) -> None:
    """SIGKILL to the mock while the gripper closes on the cube: the pick fails with "robot lost" and no process
    of the job (up, mock, bridge, main: any naming the job's folder) is left."""
    import os
    import signal
    import subprocess
    import time

    folder = copy_story(tmp_path, "kitchen_pick")
    out = folder / "report"
    argv = [sys.executable, "-m", "exsce.bdd.cli", "run", str(folder / "kitchen_pick.bdd")]
    argv += ["--binding", str(folder / "kitchen_pick.run.json"), "--target", "kinova_gen3", "-n", r"pick -- 1$"]
    argv += ["-o", str(out), "-j", "1", "-q", "--cache-dir", str(cache)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 300
        grip = None
        while grip is None or grip.stat().st_size < 20_000:  # the grip segment's main runs
            assert proc.poll() is None and time.monotonic() < deadline, "the grip segment never ran"
            grip = next(iter(out.glob("work/*/segment-2.csv")), None)
            time.sleep(0.05)
        work = grip.parent
        line = (work / "hil-up.out").read_text().split("mock pid ", 1)[1]
        mock = int(line.split(",", 1)[0])
        os.kill(mock, signal.SIGKILL)
        text, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    results = [json.loads(p.read_text()) for p in (out / "jobs").glob("*.json")]
    assert len(results) == 1, text
    r = results[0]
    assert r["status"] in ("failed", "error") and "robot lost" in json.dumps(r), (r.get("reason"), text[-2000:])
    time.sleep(0.5)
    assert _processes_naming(str(work)) == [], "processes of the job left"


def test_gripper_options_are_checked_before_the_robot(cache: Path, tmp_path: Path) -> None:
    """main --gripper of the pick world's build: just inside its bounds it goes on (to the device, absent
    here: exit 2 at connect, no gripper message), just outside or malformed it is refused naming the bounds
    (exit 2, before the device is touched); --world-log needs --world (exit 2, nothing started)."""
    import subprocess

    from exsce.bdd.run.drivers.gen3 import build_gen3
    from exsce.bdd.run.recording import DriverSetup

    controllers = json.loads((KITCHEN / "kitchen_pick.run.json").read_text())["controllers"]
    setup = DriverSetup(KITCHEN / "kitchen_pick.world.json", controllers, cache, end_frame="tcp")
    info = build_gen3(setup, "move")
    main = [str(info.path / "build" / "main"), "--config", str(info.path / "robot.conf")]
    main += ["--device", "none", "--law", "controller", "--connect-timeout-ms", "100"]  # relative: cwd
    for value, ok in (
        ("0.0425", True), ("0,0.075,235", True), ("0.0,1e-6,1e-6", True),
        ("0.04251", False), ("-1e-6", False), ("0.02,0.07501", False), ("0.02,0.05,235.01", False),
        ("0.02,0", False), ("0.02,", False), ("nan", False), ("0.02,0.05,40,1", False),
    ):  # fmt: skip
        r = subprocess.run([*main, f"--gripper={value}"], capture_output=True, text=True, timeout=30, cwd=tmp_path)
        assert r.returncode == 2, (value, r.stderr)
        assert ("gripper" in r.stderr) != ok, (value, r.stderr)
        if not ok and "expected" not in r.stderr:
            assert "in [0, 0.0425]" in r.stderr and "(0, 0.075]" in r.stderr and "(0, 235]" in r.stderr, r.stderr
    for cmd in (["mock"], ["up", "--no-auth"]):
        r = subprocess.run(
            [sys.executable, "-m", "exsce.hil.cli", *cmd, "--world-log", str(tmp_path / "w.csv")],
            capture_output=True, text=True, timeout=60, cwd=tmp_path,
        )  # fmt: skip
        assert r.returncode == 2 and "--world-log: needs --world" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr and not (tmp_path / "w.csv").exists()
