"""The kinova_gen3 scenario driver (exsce.bdd.run.drivers.gen3) through the real HIL chain (issue 13).

One cached Release build of the generated pd project per module (the driver's own build);
each scenario runs its own ``exsce-hil up`` (mock + bridge) on its own 127.0.0.1 port and pty.
Checked: a hold keeps q within HOLD_TOL of q0; a move reaches its goal within GOAL_TOL and
ends SETTLE_S after it (``--stop-after-goal``), the segments on one continuous time base;
killing the mock mid-segment gives a Recording with ``failure`` within a few seconds and no
process left; a second driver reuses the build; main's ``--log`` logs the command before the
robot interface clamps it; HilSession stops everything when its body raises.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from exsce.bdd.run.drivers.gen3 import Gen3Driver, build_gen3
from exsce.bdd.run.recording import DriverSetup, RunPlan, Segment
from exsce.hil.session import HilSession
from hil_support import REPO, alive, free_port, kill_pids, wait_gone

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]

WORLD = REPO / "tests" / "data" / "world" / "two.world.json"  # the default Gen3, q0 below
Q0 = (0.0, 0.3, 0.0, 1.2, 0.0, 0.8, 0.0)
GOAL = (0.25, 0.45, -0.15, 1.0, 0.1, 0.6, 0.2)
HOLD_TOL = 1e-3  # rad
GOAL_TOL = 2e-3  # rad
SETTLE_S = 0.5
STEP = 1e-3
CONTROLLERS = {
    "move": {"controller": "pd", "kp": None, "kd": None},
    # the same pd without its joint-limit stage: what the robot's own protective stop is there for
    "unguarded": {"controller": "pd", "kp": None, "kd": None, "joint_limits": "off"},
}


def descendants(pid: int) -> list[int]:
    """Live processes below ``pid`` (read from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] not in ("Z", "X"):
            children.setdefault(int(fields[1]), []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def assert_nothing_left(pids: list[int]) -> None:
    left = wait_gone(pids, 10.0)
    assert not left, f"still running: {left}"
    assert not descendants(os.getpid()), descendants(os.getpid())


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """The build cache holding the driver's pd build (built here once: cached=False)."""
    cache = tmp_path_factory.mktemp("gen3-run-cache")
    info = build_gen3(DriverSetup(WORLD, CONTROLLERS, cache), "move")
    assert not info.cached and (info.path / "build" / "main").is_file()
    return cache


def setup_of(cache: Path) -> DriverSetup:
    return DriverSetup(WORLD, CONTROLLERS, cache, port=free_port(), step=STEP)


def test_hold_then_move_on_one_mock(cache, tmp_path):
    """Hold 1 s (q within HOLD_TOL of q0), then a move to GOAL (within GOAL_TOL, ending SETTLE_S
    after the goal time): one time base, continuous across the segments, events per segment."""
    plan = RunPlan(
        Q0,
        (
            Segment("hold", "move", 1.0, "e:hold-start", "e:hold-end"),
            Segment("move", "move", 6.0, "e:move-start", "e:move-end", q_goal=GOAL, settle_s=SETTLE_S),
        ),
    )
    driver = Gen3Driver(setup_of(cache))
    rec = driver.run(plan, tmp_path)
    print(f"gen3 driver timings: {driver.timings}; events {rec.events}")
    assert rec.failure == "" and not rec.protective_stop, (rec.failure, rec.notes)
    assert rec.build["cached"] is True
    assert rec.joints == tuple(f"joint_{j + 1}" for j in range(7))
    assert rec.q.shape == rec.qd.shape == rec.tau.shape == (len(rec.t), 7)
    # one time base: 1 ms steps from 0, no gap or overlap at the segment boundary
    assert rec.t[0] == 0.0 and np.allclose(np.diff(rec.t), STEP, atol=1e-9)
    ev = rec.events
    assert ev["e:hold-start"] == 0.0 and ev["e:hold-end"] == pytest.approx(1.0)
    assert ev["e:move-start"] == pytest.approx(1.0)
    hold = rec.t < ev["e:hold-end"]
    assert hold.sum() == 1000
    assert np.abs(rec.q[hold] - np.array(Q0)).max() <= HOLD_TOL
    # hold = gravity compensation: a non-zero command, the arm at rest
    assert np.abs(rec.tau[hold][:, 1]).min() > 1.0 and np.abs(rec.qd[hold]).max() <= 1e-2
    # the move: it moved, reached GOAL, and stopped SETTLE_S after the goal time (not at 6 s + settle)
    moving = rec.t >= ev["e:move-start"]
    assert np.abs(rec.q[moving] - np.array(Q0)).max() > 0.2
    assert np.abs(rec.q[-1] - np.array(GOAL)).max() <= GOAL_TOL
    assert ev["e:move-start"] < ev["e:move-end"] < ev["e:move-start"] + 6.0
    assert rec.t[-1] + STEP - ev["e:move-end"] == pytest.approx(SETTLE_S, abs=2 * STEP)
    assert np.abs(rec.q[rec.t >= ev["e:move-end"] + 0.1] - np.array(GOAL)).max() <= GOAL_TOL
    assert ev["run-start"] == 0.0 and ev["run-end"] == rec.t[-1]
    assert {"log-0", "log-1"} <= set(rec.artifacts) and (tmp_path / rec.artifacts["log-1"]).is_file()
    assert_nothing_left(driver.pids)


def test_killing_the_mock_mid_segment_fails_the_run_and_stops_everything(cache, tmp_path):
    """SIGKILL to the mock during a 30 s hold: run() returns within a few seconds, a Recording with
    the failure (robot lost) and the samples up to then; no process of the run is left."""
    driver = Gen3Driver(setup_of(cache))
    plan = RunPlan(Q0, (Segment("hold", "move", 30.0, "e:a", "e:b"),))
    out: dict = {}
    th = threading.Thread(target=lambda: out.update(rec=driver.run(plan, tmp_path)), daemon=True)
    th.start()
    deadline = time.monotonic() + 60
    log = tmp_path / "segment-0.csv"
    while not (log.is_file() and log.stat().st_size > 200_000):  # main runs: rows are flushed
        assert time.monotonic() < deadline and th.is_alive(), "main never ran"
        time.sleep(0.05)
    session = driver.session
    assert session is not None and session.mock_pid is not None
    pids = [*driver.pids]
    t_kill = time.monotonic()
    os.kill(session.mock_pid, signal.SIGKILL)
    th.join(20)
    took = time.monotonic() - t_kill
    assert not th.is_alive(), "run() did not return"
    rec = out["rec"]
    print(f"mock killed: run() returned after {took:.2f} s: {rec.failure}")
    assert took < 10.0
    assert rec.failure.startswith("robot lost:") and "mock exited" in rec.failure, rec.failure
    assert len(rec.t) > 100 and "e:b" not in rec.events and rec.events["e:a"] == 0.0
    assert_nothing_left(pids + driver.pids)
    assert not os.path.lexists(tmp_path / "gen3-tty")


def test_a_too_aggressive_gain_is_a_protective_stop_not_a_failure(cache, tmp_path):
    """kp = 1500 N.m/rad on every joint (joint 7's default is 0.06) of a pd without its joint-limit
    stage: the small wrist actuator overspeeds, the robot stops itself; the Recording says
    protective_stop (for moves-safely), the later segment is not run, and nothing is left running.
    Built in a cache of its own: the module's cache holds the one default build the other tests find."""
    driver = Gen3Driver(setup_of(tmp_path / "unguarded-cache"))
    plan = RunPlan(
        Q0,
        (
            Segment("move", "unguarded", 4.0, "e:m0", "e:m1", q_goal=GOAL, params={"kp": (1500.0,)}),
            Segment("hold", "unguarded", 1.0, "e:h0", "e:h1"),
        ),
    )
    rec = driver.run(plan, tmp_path)
    assert rec.protective_stop and rec.failure == "", (rec.failure, rec.notes)
    assert any("segment 0: protective stop" in n and "major fault" in n for n in rec.notes), rec.notes
    assert "e:m0" in rec.events and "e:m1" not in rec.events and "e:h0" not in rec.events
    assert 0 < len(rec.t) < 4000
    assert_nothing_left(driver.pids)


def test_the_same_gain_with_the_joint_limit_stage_stays_within_the_velocity_limits(cache, tmp_path):
    """The default pd keeps its joint-limit stage: the same kp = 1500 N.m/rad move reaches its goal on the
    mock Gen3 with every joint's measured speed within the model's velocity limit (issue 21, item 5)."""
    from exsce.model import load_default_model

    vmax = np.array([j.limits.velocity for j in load_default_model().movable_joints()], dtype=float)
    driver = Gen3Driver(setup_of(cache))
    plan = RunPlan(Q0, (Segment("move", "move", 4.0, "e:m0", "e:m1", q_goal=GOAL, params={"kp": (1500.0,)}),))
    rec = driver.run(plan, tmp_path)
    assert rec.failure == "" and not rec.protective_stop, (rec.failure, rec.notes)
    assert "e:m1" in rec.events  # the move ended at its goal, not by a stop
    assert np.abs(rec.q[-1] - np.asarray(GOAL)).max() <= GOAL_TOL
    worst = np.abs(rec.qd).max(axis=0) / vmax
    assert worst.max() <= 1.0, worst
    assert_nothing_left(driver.pids)


def test_a_segment_over_its_wall_time_limit_is_stopped(cache, tmp_path):
    """main still running past its wall-time limit: stopped (SIGTERM: its orderly stop), the
    Recording's failure says so, the samples so far are kept."""
    driver = Gen3Driver(setup_of(cache))
    driver.wall_factor, driver.wall_margin_s = 0.0, 0.5  # a 20 s hold gets 0.5 s
    rec = driver.run(RunPlan(Q0, (Segment("hold", "move", 20.0, "e:a", "e:b"),)), tmp_path)
    assert rec.failure.startswith("segment 0: main did not finish within 0.5 s of wall time"), rec.failure
    assert "signal (exit 143)" in rec.failure and 0 < len(rec.t) < 5000 and "e:b" not in rec.events
    assert_nothing_left(driver.pids)


def test_a_second_driver_reuses_the_cached_build(cache, tmp_path):
    """A fresh driver (another port and pty) finds the module's build: cached, same key, nothing rebuilt."""
    main = next(cache.glob("kinova_gen3/*/build/main"))
    mtime = main.stat().st_mtime_ns
    driver = Gen3Driver(setup_of(cache))
    rec = driver.run(RunPlan(Q0, (Segment("hold", "move", 0.2, "e:a", "e:b"),)), tmp_path)
    assert rec.failure == "" and rec.build["cached"] is True and rec.build["key"] == main.parents[1].name
    assert main.stat().st_mtime_ns == mtime and len(list(cache.glob("kinova_gen3/*/build/main"))) == 1
    assert len(rec.t) == 200
    assert_nothing_left(driver.pids)


def test_log_holds_the_command_before_clamping_and_session_stops_on_error(cache, tmp_path):
    """main --log: header t,q_*,qd_*,tau_*, one row per cycle, tau the law's command (above a
    lowered torque limit where the robif clamped it); HilSession stops up, mock and bridge when its
    body raises."""
    build = next(cache.glob("kinova_gen3/*/build")).parent
    log = tmp_path / "hold.csv"
    limits = "39,10,39,39,9,9,9"  # joint 2 needs 10.9 N.m of gravity torque at Q0
    session = HilSession(free_port(), tmp_path / "tty", Q0, tmp_path)
    with pytest.raises(RuntimeError, match="body failed"), session as hil:
        pids = hil.pids()
        assert len(pids) == 3 and all(alive(p) for p in pids) and hil.lost() == ""
        # the log named in a configuration file (whose values live in a line buffer: main copies it)
        conf = tmp_path / "hold.conf"
        conf.write_text((build / "robot.conf").read_text() + f"log = {log}\n")
        argv = [build / "build" / "main", "--config", conf, "--device", hil.pty_link]
        argv += ["--law", "controller", "--setpoint-clock", "robot", "--cycles", "100"]
        argv += ["--param", "kp=0", "--param", "kd=0", "--target=" + ",".join(map(repr, Q0))]
        argv += ["--torque-limits", limits]
        r = subprocess.run([str(a) for a in argv], capture_output=True, text=True, timeout=60)
        raise RuntimeError("body failed")
    assert_nothing_left(pids)
    assert not os.path.lexists(tmp_path / "tty")
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert r.returncode == 0 and res["log_rows"] == res["cycles_run"] == 100 and res["log_ok"], r.stderr
    lines = log.read_text().splitlines()
    names = [f"joint_{j + 1}" for j in range(7)]
    assert lines[0].split(",") == ["t"] + [f"{p}_{n}" for p in ("q", "qd", "tau") for n in names]
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert rows.shape == (100, 22) and np.allclose(rows[:, 0], np.arange(100) * STEP, atol=1e-12)
    assert np.abs(rows[:, 1:8] - np.array(Q0)).max() < 0.05  # it sagged a little, no more in 0.1 s
    tau2 = np.abs(rows[:, 15 + 1])
    assert tau2.min() > 10.5, tau2.min()  # logged above the 10 N.m limit: the unclamped command
    assert res["stats"]["clamped_cycles"] == 100


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--law", "zero", "--stop-after-goal", "1"], "need --law controller"),
        (["--law", "controller", "--stop-after-goal", "-1"], "stop-after-goal: expected seconds"),
        (["--law", "controller", "--log", "no-such-dir/x.csv"], "log: cannot write 'no-such-dir/x.csv'"),
    ],
)
def test_bad_log_and_stop_options_exit_2_before_the_robot(cache, tmp_path, args, needle):
    main = next(cache.glob("kinova_gen3/*/build/main"))
    r = subprocess.run([str(main), "--device", "no-such-tty", *args], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not list(tmp_path.iterdir())


_HOST = """
import json, sys, threading, time
from pathlib import Path
from exsce.bdd.run.drivers.gen3 import Gen3Driver
from exsce.bdd.run.recording import DriverSetup, RunPlan, Segment
setup = DriverSetup(Path(sys.argv[1]), {"move": {"controller": "pd"}}, Path(sys.argv[2]), port=int(sys.argv[3]))
driver = Gen3Driver(setup)
plan = RunPlan(tuple(json.loads(sys.argv[4])), (Segment("hold", "move", 60.0, "a", "b"),))
threading.Thread(target=driver.run, args=(plan, Path(sys.argv[5])), daemon=True).start()
while driver._main is None:
    time.sleep(0.02)
print(json.dumps(driver.session.pids() + [driver._main.pid]), flush=True)
time.sleep(120)
"""


def test_killing_the_job_process_group_leaves_nothing(cache, tmp_path):
    """A job's process (here: a Python process running the driver) SIGKILLed with its process group,
    as a runner stops a job: main and up are in that group, mock and bridge exit when up's pipe
    closes; nothing of the chain is left."""
    argv = [sys.executable, "-c", _HOST, str(WORLD), str(cache), str(free_port()), json.dumps(Q0), str(tmp_path)]
    host = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, start_new_session=True)
    pids: list[int] = []
    try:
        assert host.stdout is not None
        ready, _, _ = select.select([host.stdout], [], [], 90.0)
        assert ready, "the driver did not start the chain within 90 s"
        pids = json.loads(host.stdout.readline())
        assert len(pids) == 4 and all(alive(p) for p in pids)
    finally:
        os.killpg(host.pid, signal.SIGKILL)
        host.wait(10)
    left = wait_gone(pids, 15.0)
    kill_pids(left)
    assert not left, f"still running after the job's group was killed: {left}"
