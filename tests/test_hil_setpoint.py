"""Run-time set-points and trajectories on the kinova_gen3 target through the real HIL chain (issue 12).

``exsce-hil up -- main --law controller …`` with the generated pd controller and trajectory
module (the session's shared pd build): a five-waypoint trajectory file is tracked; targets
published over zenoh while main runs are reached along rate-limited moves (a 1 rad step
included), with no clamping and no protective stop; set-points from the monitor role, with
garbage payloads or with an old sequence number are rejected and counted, never applied.

Stated tolerances: tracking |q - q*| <= TRACK_TOL on every cycle, goal error <= GOAL_TOL.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exsce.hil import setpoint as sp
from exsce.hil import wire
from exsce.hil.mock import DEFAULT_Q0
from exsce.hil.zconf import client_auth, keys, open_session
from hil_support import (
    HIL,
    PY,
    REPO,
    SANITIZE,
    SANITIZER_ENV,
    Procs,
    assert_no_sanitizer_report,
    final_json,
    free_port,
    result_of,
)

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]

TRACK_TOL = 5e-3  # rad, every cycle, every joint
GOAL_TOL = 1e-3  # rad (main's --goal-tol default)
#: the robif's velocity limits (Gen3) and the share of them the set-point may use (gen3_hold.c)
VELOCITY_LIMIT = (1.3963, 1.3963, 1.3963, 1.3963, 1.2218, 1.2218, 1.2218)
VELOCITY_SHARE = 0.8
#: the mock is lock-step (its physics advance 1 ms per command frame, however fast main runs): the
#: set-point clock must be its time, cycles x 1 ms, not held to the wall clock (main's default)
ROBOT_CLOCK = ("--setpoint-clock", "robot")


class Chain:
    """``exsce-hil up -- main --law controller ARGS`` with its credentials and an operator session."""

    def __init__(self, procs: Procs, gen3_pd, *main_args: str) -> None:
        self.procs = procs
        self.port = free_port()
        controller = [gen3_pd["main"], "--config", gen3_pd["robot_conf"], "--device", "tty", "--law", "controller"]
        env = {**os.environ, "TMPDIR": str(procs.tmp)}
        self.up = procs.start(
            "up", [*HIL, "up", "--port", str(self.port), "--pty-link", "tty", "--", *controller, *main_args], env=env
        )
        procs.wait_for(self.up, "exsce-hil up: ready")
        text = procs.text("up")
        pids = text.split("mock pid ")[1].split("\n")[0].split(", bridge pid ")
        procs.extra_pids += [int(pids[0]), int(pids[1])]
        self.creds = Path(text.split("zenoh credentials in ")[1].split()[0])
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.keys = keys("mock")
        self.operator = open_session("client", connect=[self.endpoint], auth=client_auth(self.creds, "operator"))

    def query(self, name: str) -> dict:
        for r in self.operator.get(self.keys[name], timeout=1.0):
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())
        raise AssertionError(f"no answer on {name}\n{self.procs.text('up')}\n{self.procs.text('up', 'err')}")

    def wait_state(self, cond, timeout: float, what: str) -> dict:
        deadline = time.monotonic() + timeout
        state = None
        while time.monotonic() < deadline:
            state = self.query("state")
            if cond(state):
                return state
            time.sleep(0.02)
        raise AssertionError(f"{what}: never; last state {state}\n{self.procs.text('up', 'err')[-3000:]}")

    def close(self) -> None:
        self.operator.close()


def test_trajectory_file_of_five_waypoints_is_tracked(procs, gen3_pd, tmp_path):
    """--trajectory: five joint-space waypoints from the mock's start pose, tracked within
    TRACK_TOL on every cycle, the last one reached within GOAL_TOL; no clamping (robif and mock),
    no protective stop, no effort-limited segment."""
    q0 = list(DEFAULT_Q0)
    offsets = [
        (0.30, 0.20, -0.20, 0.27, 0.20, -0.20, -0.20),
        (0.50, 0.40, -0.40, 0.47, 0.40, -0.40, -0.40),
        (0.20, 0.30, -0.10, 0.67, 0.10, -0.10, -0.10),
        (-0.10, 0.10, 0.10, 0.37, -0.20, 0.10, 0.10),
        (0.10, 0.15, 0.05, 0.20, 0.05, 0.05, 0.05),
    ]
    times = [0.6, 1.2, 1.8, 2.4, 3.0]
    waypoints = [[q + d for q, d in zip(q0, off, strict=True)] for off in offsets]
    csv = tmp_path / "waypoints.csv"
    lines = ["t," + ",".join(f"q_joint_{j + 1}" for j in range(7))]
    lines += [f"{t}," + ",".join(repr(x) for x in w) for t, w in zip(times, waypoints, strict=True)]
    csv.write_text("\n".join(lines) + "\n")
    chain = Chain(procs, gen3_pd, "--trajectory", str(csv), "--cycles", "5500", *ROBOT_CLOCK)
    chain.close()
    assert chain.up.wait(120) == 0, procs.text("up", "err")[-3000:]
    res = result_of(procs, "up")
    shown = ("tracking", "goal", "setpoint_", "clock_", "elapsed_s", "rate_hz")
    print("trajectory:", json.dumps({k: v for k, v in res.items() if k.startswith(shown)}))
    assert res["result"] == "ok" and res["cycles_run"] == 5500
    assert res["goal"] == waypoints[-1]
    assert res["effort_unmet"] == 0 and times[-1] <= res["setpoint_end"] < 4.0
    assert 0.0 < res["tracking_error"] <= TRACK_TOL, res
    assert res["goal_reached"] and res["goal_error"] <= GOAL_TOL and res["goal_time"] < 5.5, res
    assert res["stats"]["clamped"] == 0 and res["stats"]["clamped_cycles"] == 0
    assert res["max_abs_dq"] > 0.6  # it did move (the third waypoint is 0.67 rad away on joint 4)
    mock = final_json(procs, "up", "exsce-hil mock: stopped ")
    assert mock["clamped"] == 0 and mock["faults"] == [0] * 7 and mock["gaps"] == 0


def test_setpoint_clock_never_runs_ahead_of_the_wall_clock(procs, gen3_pd, tmp_path):
    """--period-ms 1000, far longer than the loop's real cycle (about 1 ms): the set-point clock is
    held to the wall clock (main's default, --setpoint-clock bounded), so a 0.4 rad move planned
    for 1 s takes about 1 s of real time and is tracked, not done as a step in the first cycles
    (robot time alone, cycles x 1 s, would put q* at the goal at cycle 1: |q - q*| ~ 0.4 rad)."""
    goal = list(DEFAULT_Q0)
    goal[3] += 0.4
    csv = tmp_path / "move.csv"
    csv.write_text("t," + ",".join(f"q_joint_{j + 1}" for j in range(7)) + "\n1.0," + ",".join(map(repr, goal)) + "\n")
    t_start = time.monotonic()
    chain = Chain(procs, gen3_pd, "--trajectory", str(csv), "--cycles", "2500", "--period-ms", "1000")
    chain.close()
    assert chain.up.wait(120) == 0, procs.text("up", "err")[-3000:]
    wall = time.monotonic() - t_start
    res = result_of(procs, "up")
    print("bounded clock:", json.dumps({k: res.get(k) for k in ("tracking_error", "setpoint_clock_s", "rate_hz")}))
    assert res["result"] == "ok" and res["cycles_run"] == 2500
    assert 0.0 < res["setpoint_clock_s"] <= wall  # not 2500 s
    assert res["tracking_error"] < 0.2, res
    assert res["stats"]["clamped"] == 0 and res["max_abs_dq"] > 0.3  # it moved
    # nearly every cycle was held back: main says the robot ran ahead of real time and what to use
    err = procs.text("up", "err")
    assert res["clock_capped_cycles"] > 2000 and "cycles were held back by the wall clock" in err, err[-2000:]
    assert "run with --setpoint-clock robot" in err


def _put_many(session, payloads: list[bytes]) -> None:
    pub = sp.declare_publisher(session, "mock")
    deadline = time.monotonic() + 5
    while not pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.02)
    for p in payloads:
        pub.put(p)
    pub.undeclare()


def test_runtime_targets_over_zenoh(procs, gen3_pd):
    """main running: a 1 rad step on joint 2 published with ``exsce-hil setpoint`` (operator) is
    reached along a rate-limited move (no clamping, no protective stop: the mock's and main's
    velocity checks hold), then a second target published from a session; nothing is
    regenerated or restarted. Before that, set-points of the monitor role (denied by the ACL)
    and garbage payloads (rejected by the bridge) are never applied; a replayed one is stale."""
    hold = ",".join(map(repr, DEFAULT_Q0))  # --target: hold the mock's start pose until told otherwise
    gains = "kp=2.0,120,1.0,20,0.4,2.0,0.1"
    chain = Chain(
        procs, gen3_pd, "--cycles", "100000000", "--target", hold, "--param", gains, "--verbose", "1", *ROBOT_CLOCK
    )
    try:
        k = chain.keys
        start = chain.wait_state(lambda s: s["steps"] > 300 and s["servoing_mode"] == wire.SERVOING_LOW_LEVEL, 30, "up")
        q_hold = start["q"]
        # the monitor role: its puts are dropped by the robot side's ACL
        monitor = open_session("client", connect=[chain.endpoint], auth=client_auth(chain.creds, "monitor"))
        try:
            bad_goal = list(q_hold)
            bad_goal[1] += 0.5
            for i in range(5):
                monitor.put(k["setpoint"], sp.encode(10 + i, bad_goal))
            time.sleep(0.5)
        finally:
            monitor.close()
        stats = chain.query("bridge_stats")
        assert stats["setpoints_in"] == 0 and stats["setpoints_out"] == 0, stats
        # garbage from an operator: rejected by the bridge, counted with a reason
        garbage = [
            b"\x00\xffnot json",
            b'{"version": 1, "seq": 5}',
            b'{"version": 1, "seq": 6, "q": [0, 0, NaN, 0, 0, 0, 0]}',
            json.dumps({"version": 1, "seq": 7, "q": [0.0] * 6}).encode(),
            json.dumps({"version": 2, "seq": 8, "q": [0.0] * 7}).encode(),
            json.dumps({"version": 1, "seq": 9, "q": [0.0] * 7, "qd": [0.0] * 7}).encode(),
        ]
        _put_many(chain.operator, garbage)
        deadline = time.monotonic() + 5
        while chain.query("bridge_stats")["setpoints_in"] < len(garbage) and time.monotonic() < deadline:
            time.sleep(0.05)
        stats = chain.query("bridge_stats")
        assert stats["setpoints_rejected"] == len(garbage) and stats["setpoints_out"] == 0, stats
        assert "unknown ['qd']" in stats["last_setpoint_error"]
        # the arm still holds where it was (nothing was applied)
        now = chain.query("state")
        assert max(abs(a - b) for a, b in zip(now["q"], q_hold, strict=True)) < 2e-3

        # a 1 rad step on joint 2 with the CLI
        goal1 = list(q_hold)
        goal1[1] += 1.0
        connect = ["--connect", chain.endpoint, "--auth-file", str(chain.creds)]
        cli = subprocess.run(
            [*HIL, "setpoint", "--q=" + ",".join(map(repr, goal1)), "--seq", "100", *connect],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert cli.returncode == 0, cli.stderr
        assert "accepted by the bridge: seq 100, forwarded; main applies it if" in cli.stdout
        speeds: list[float] = []

        def near(goal, tol):
            def cond(s):
                speeds.append(abs(s["qd"][1]))
                return max(abs(a - b) for a, b in zip(s["q"], goal, strict=True)) < tol

            return cond

        reached = chain.wait_state(near(goal1, GOAL_TOL), 30, "goal 1 reached")
        # rate-limited: main planned the move at most VELOCITY_SHARE of joint 2's limit fast (so 1 rad
        # takes at least this long in robot time), and the arm moved no faster
        applied = re.findall(
            r"applied at cycle \d+ \(t = ([0-9.]+) s, arrives at t = ([0-9.]+) s\)", procs.text("up", "err")
        )
        assert len(applied) == 1, procs.text("up", "err")[-2000:]
        t_applied, t_arrives = map(float, applied[0])
        assert t_arrives - t_applied >= 1.0 / (VELOCITY_SHARE * VELOCITY_LIMIT[1]), applied
        assert max(speeds) <= VELOCITY_SHARE * VELOCITY_LIMIT[1] * 1.05 and max(speeds) > 0.3, max(speeds)
        assert reached["clamped"] == 0 and reached["faults"] == [0] * 7
        # a second target from a session: the publish-to-main latency is measured
        goal2 = list(goal1)
        goal2[3] += 0.4
        goal2[5] -= 0.3
        payload = sp.encode(200, goal2)
        pub = sp.declare_publisher(chain.operator, "mock")
        t_pub = time.monotonic()
        pub.put(payload)
        pub.undeclare()
        chain.wait_state(near(goal2, GOAL_TOL), 30, "goal 2 reached")
        # a replay of the first target (old seq): stale at the bridge, never applied
        _put_many(chain.operator, [sp.encode(100, goal1)])
        deadline = time.monotonic() + 5
        while chain.query("bridge_stats")["setpoints_stale"] < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        stats = chain.query("bridge_stats")
        assert stats["setpoints_stale"] == 1 and stats["setpoints_out"] == 2 and stats["last_setpoint_seq"] == 200
        time.sleep(0.3)
    finally:
        chain.close()
    chain.up.send_signal(signal.SIGINT)
    assert chain.up.wait(30) == 130, procs.text("up", "err")[-3000:]
    res = result_of(procs, "up")
    assert res["result"] == "signal"  # stopped by SIGINT: no protective stop, no fault
    assert res["setpoints"]["applied"] == 2 and res["setpoints"]["refused"] == 0
    assert res["stats"]["setpoints"] == 2 and res["stats"]["setpoints_stale"] == 0
    assert res["stats"]["clamped"] == 0 and res["stats"]["corrupted"] == 0
    assert res["goal"] == goal2 and res["goal_reached"] and res["goal_error"] <= GOAL_TOL, res
    assert res["tracking_error"] <= TRACK_TOL, res
    latency = res["setpoints"]["last_rx_monotonic_s"] - t_pub
    shown = {k: v for k, v in res.items() if k.startswith(("tracking", "goal", "setpoint"))}
    print(f"set-point latency (zenoh put -> main): {latency * 1e3:.2f} ms; {json.dumps(shown)}")
    assert 0.0 < latency < 0.5
    mock = final_json(procs, "up", "exsce-hil mock: stopped ")
    assert mock["clamped"] == 0 and mock["faults"] == [0] * 7


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--param", "kx=1"], "NAME one of: kp, kd"),
        (["--param", "kp=1,2"], "param kp: expected 7"),
        (["--target", "0,9,0,0,0,0,0"], "joint_2 = 9 is outside its limits"),
        (["--target", "1,2,3"], "target: expected 7"),
        (["--trajectory", "missing.csv"], "missing.csv"),
        (["--trajectory", "bad.csv"], "bad.csv:2"),
        (["--trajectory", "ok.csv", "--target", "0,0,0,0,0,0,0"], "not both"),
        (["--law", "gravity", "--target", "0,0,0,0,0,0,0"], "need --law controller"),
        # qd_joint_1 = 1.2 rad/s: within the module's default (0.9 x 1.3963) but above what main
        # lets the set-point use (VELOCITY_SHARE x 1.3963 = 1.117): refused before connecting
        (["--trajectory", "fast.csv"], "fast.csv:2"),
        # 0.45 rad/s: fine with the model's limits, above VELOCITY_SHARE x --velocity-limits 0.5
        (["--trajectory", "medium.csv", "--velocity-limits", ",".join(["0.5"] * 7)], "medium.csv:2"),
    ],
)
def test_bad_law_options_exit_2_before_the_robot(gen3_pd, tmp_path, args, needle):
    """Bad --param/--target/--trajectory: one line naming the problem, exit 2, before any device is opened."""
    header = "t," + ",".join(f"q_joint_{j + 1}" for j in range(7))
    (tmp_path / "bad.csv").write_text(header + "\n0.5,1,2,3\n")
    (tmp_path / "ok.csv").write_text(header + "\n0.5," + ",".join(["0.1"] * 7) + "\n")
    with_qd = header + "," + ",".join(f"qd_joint_{j + 1}" for j in range(7))
    for name, qd in (("fast.csv", 1.2), ("medium.csv", 0.45)):
        rows = [f"1.0,0.5,{'0.1,' * 6}{qd},{'0,' * 5}0", "3.0,1.5," + "0.1," * 6 + ",".join(["0"] * 7)]
        (tmp_path / name).write_text(with_qd + "\n" + "\n".join(rows) + "\n")
    argv = [gen3_pd["main"], "--device", "no-such-tty", "--law", "controller", *args]
    r = subprocess.run([str(a) for a in argv], cwd=tmp_path, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "no-such-tty" not in r.stderr


def test_setpoint_payload_rules():
    """The zenoh payload (exsce.hil.setpoint): exactly the documented layout, else a reason."""
    q = [0.1 * j for j in range(7)]
    assert sp.decode(sp.encode(3, q)) == sp.Setpoint(3, tuple(q))
    bad = [
        (b"\xff", "UTF-8 JSON"),
        (b"[1]", "JSON object"),
        (b'{"version": 1, "seq": 1}', "missing ['q']"),
        (b'{"version": 1, "seq": 0, "q": [0,0,0,0,0,0,0]}', "seq"),
        (b'{"version": 1, "seq": true, "q": [0,0,0,0,0,0,0]}', "seq"),
        (b'{"version": 1, "seq": 1, "q": [0,0,0,0,0,0,Infinity]}', "q[6]"),
        (b'{"version": 1, "seq": 1, "q": [0,0,0,0,0,0,"1"]}', "q[6]"),
        (b'{"version": 1, "seq": 1, "q": [0,0,0,0,0,0,1000]}', "q[6]"),
        (b'{"version": 3, "seq": 1, "q": [0,0,0,0,0,0,0]}', "version 3"),
        (b" " * (sp.MAX_PAYLOAD + 1), "at most"),
    ]
    for payload, needle in bad:
        with pytest.raises(sp.SetpointError, match=needle.replace("[", r"\[").replace("]", r"\]")):
            sp.decode(payload)


def test_setpoint_frame_c_and_python_agree_and_robif_rules(tmp_path):
    """Frame 0x230 encoded by Python is decoded by the C robif and vice versa; the robif keeps a
    set-point frame only when it is new (seq after the last of the same bridge epoch, or a new
    epoch), finite and intact (tests/hil_c/setpoint_rx.c drives exsce_gen3 over a scripted transport)."""
    cc = os.environ.get("CC") or "gcc"
    exe = tmp_path / "setpoint_rx"
    src = REPO / "targets" / "kinova_gen3"
    sources = [REPO / "tests" / "hil_c" / "setpoint_rx.c"]
    sources += [src / f"exsce_gen3{part}.c" for part in ("", "_wire", "_slcan", "_socketcan")]
    base = [cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", f"-I{src}", "-o", str(exe)]
    # under ASan/UBSan where the compiler has them, else plain
    for flags in (SANITIZE.split(), []):
        build = subprocess.run([*base, *flags, *map(str, sources), "-lm"], capture_output=True, text=True, timeout=120)
        if build.returncode == 0:
            break
    assert build.returncode == 0, build.stderr
    frames = [
        wire.SetpointFrame(1, 77, [0.5 + j for j in range(7)]),  # first: kept
        wire.SetpointFrame(1, 77, [9.0] * 7),  # same seq again: stale
        wire.SetpointFrame(3, 77, [1.5 + j for j in range(7)]),  # ahead (one lost): kept
        wire.SetpointFrame(2, 77, [9.0] * 7),  # older: stale
        wire.SetpointFrame(1, 78, [-0.25 * j for j in range(7)]),  # a new bridge run: kept
        wire.SetpointFrame(2, 78, [math.nan] + [0.0] * 6),  # non-finite: rejected
    ]
    data = [f.encode() for f in frames]
    corrupt = bytearray(wire.SetpointFrame(9, 78, [2.0] * 7).encode())
    corrupt[20] ^= 0x10
    data.append(bytes(corrupt))  # bad CRC: corrupted
    env = {**os.environ, **SANITIZER_ENV}
    r = subprocess.run([str(exe), *(d.hex() for d in data)], capture_output=True, text=True, timeout=30, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert_no_sanitizer_report(r.stderr)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["taken"] == [[0.5 + j for j in range(7)], [1.5 + j for j in range(7)], [-0.25 * j for j in range(7)]]
    assert (out["setpoints"], out["setpoints_stale"], out["setpoints_rejected"], out["corrupted"]) == (3, 2, 1, 1)
    assert out["cycles_ok"] == len(data)  # the cycle went on: every feedback was accepted
    # the C encoder, decoded by Python
    c_frame = bytes.fromhex(out["encoded"])
    assert wire.SetpointFrame.decode(c_frame) == wire.SetpointFrame(513, 4242, [0.125 * (j - 3) for j in range(7)])


def test_setpoint_cli_without_a_bridge_exits_2():
    r = subprocess.run(
        [PY, "-m", "exsce.hil.cli", "setpoint", "--q", "0,0,0,0,0,0", "--connect", "tcp/127.0.0.1:1"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and "expected 7 comma-separated numbers" in r.stderr
    # within the bridge's ±100 rad, outside joint 2's limits (Gen3: ±2.24 rad): refused before any
    # connect (this endpoint cannot be opened), naming the joint and its limits
    r = subprocess.run(
        [PY, "-m", "exsce.hil.cli", "setpoint", "--q", "0,9,0,0,0,0,0", "--connect", "tcp/127.0.0.1:1"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and "joint joint_2 = 9 is outside its limits [-2.24, 2.24]" in r.stderr, r.stderr
    assert "cannot be opened" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    port = free_port()
    r = subprocess.run(
        [PY, "-m", "exsce.hil.cli", "setpoint", "--q", "0,0,0,0,0,0,0", "--connect", f"tcp/127.0.0.1:{port}"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and "cannot be opened" in r.stderr and "Traceback" not in r.stderr


def test_operator_role_is_optional_in_a_lab_credentials_file(tmp_path):
    """A credentials file without an operator (written before the role existed) keeps working and
    lets nobody publish set-points; a named operator user must be in the file."""
    from exsce.errors import UsageError
    from exsce.hil.zconf import robot_auth, write_credentials

    old = write_credentials(tmp_path, users=("bridge", "monitor"))
    acl = robot_auth(old, "mock").acl
    assert acl is not None
    assert [p["subjects"] for p in acl["policies"]] == [["bridge"], ["monitor"]]
    setpoint_puts = [r for r in acl["rules"] if "put" in r["messages"] and keys("mock")["setpoint"] in r["key_exprs"]]
    allowed = {r["id"] for p in acl["policies"] for r in setpoint_puts if r["id"] in p["rules"]}
    assert allowed == {"bridge-setpoint"}  # egress to the bridge only: nobody may put one in
    with pytest.raises(UsageError, match="no user 'operator' \\(the operator role\\)"):
        robot_auth(old, "mock", operator_users=["operator"])
    other = tmp_path / "new"
    other.mkdir()
    acl = robot_auth(write_credentials(other), "mock").acl
    assert acl is not None
    operator = next(p for p in acl["policies"] if p["subjects"] == ["operator"])
    rules = {r["id"]: r for r in acl["rules"]}
    ingress_puts = [
        rules[i] for i in operator["rules"] if rules[i]["flows"] == ["ingress"] and "put" in rules[i]["messages"]
    ]
    assert [r["key_exprs"] for r in ingress_puts] == [[keys("mock")["setpoint"]]]


def test_law_parses_param_members_of_any_size():
    """src/gen3_law.c's --param parser holds as many numbers as the largest parameter member (a
    10 x 10 member: 100), not a fixed 64; never fewer than the 7 of --target."""
    from exsce.codegen.kinova_gen3 import _law_source
    from exsce.model import load_default_model

    def law(shapes: dict[str, list[int]]) -> str:
        ports = [{"name": "q", "shape": [7]}] + [{"name": f"params.{n}", "shape": s} for n, s in shapes.items()]
        return _law_source(load_default_model(), "gen3", {"ir/gen3_controller.ir.json": json.dumps({"ports": ports})})

    big = law({"kp": [7], "gain": [10, 10]})
    assert "#define MAX_VALUES 100\n" in big and "double v[MAX_VALUES];" in big and "n > MAX_VALUES" in big
    assert '{"gain", offsetof(gen3_controller_params, gain), 100}' in big
    assert "#define MAX_VALUES 7\n" in law({"k": [3]}) and "#define MAX_VALUES 7\n" in law({})


def test_bridge_seq_rules_over_real_zenoh():
    """The bridge's replay guard and step bound (docs/hil-security.md), a real bridge on real zenoh
    (127.0.0.1) and a python-can virtual bus, its wall clock fixed: a seq equal to the last accepted
    one is stale; a seq above both the last accepted and the clock by more than MAX_SEQ_AHEAD is
    refused (2**63 - 1 used to make every later set-point stale), by exactly MAX_SEQ_AHEAD it is
    accepted; after a refused jump, the next normal set-point is accepted and forwarded."""
    import can

    from exsce.hil.bridge import Bridge

    now_us = 1_700_000_000_000_000
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    robot = open_session("peer", listen=[endpoint])
    channel = f"seq-{os.getpid()}"
    bus, wire_side = (can.Bus(interface="virtual", channel=channel, fd=True) for _ in range(2))
    bridge = Bridge(bus, robot, "mock", clock_us=lambda: now_us)
    operator = open_session("client", connect=[endpoint])
    pub = sp.declare_publisher(operator, "mock")
    q = [0.1 * j for j in range(7)]
    try:
        deadline = time.monotonic() + 5
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.02)

        def put(seq: int) -> dict:
            before = bridge.counters.setpoints_in
            pub.put(sp.encode(seq, q))
            deadline = time.monotonic() + 5
            while bridge.counters.setpoints_in == before and time.monotonic() < deadline:
                time.sleep(0.005)
            return bridge.snapshot()

        far = now_us + sp.MAX_SEQ_AHEAD
        steps = [
            (2**63 - 1, "rejected", None),  # the first sample too: no bar set at all
            (5, "out", 5),
            (5, "stale", 5),  # exactly the last accepted: a replay
            (4, "stale", 5),
            (far + 1, "rejected", 5),  # just outside the bound
            (far, "out", far),  # just inside
            (2**63 - 1, "rejected", far),
            (far + 1, "out", far + 1),  # a normal next set-point still gets through
        ]
        counts = {"out": 0, "stale": 0, "rejected": 0}
        for seq, verdict, last in steps:
            counts[verdict] += 1
            stats = put(seq)
            got = (stats["setpoints_out"], stats["setpoints_stale"], stats["setpoints_rejected"])
            assert got == (counts["out"], counts["stale"], counts["rejected"]), (seq, stats)
            assert stats["last_setpoint_seq"] == last, (seq, stats)
            if verdict == "rejected":
                assert "is more than 600000000 above both the last accepted" in stats["last_setpoint_error"]
            if verdict == "stale":
                assert stats["last_setpoint_error"] == f"seq {seq} not above the last accepted {last}"
        frames = []
        while (msg := wire_side.recv(0.5)) is not None:
            frames.append(wire.SetpointFrame.decode(bytes(msg.data)))
        assert [f.seq for f in frames] == [1, 2, 3] and all(f.q == q for f in frames), frames
    finally:
        pub.undeclare()
        bridge.close()
        operator.close()
        robot.close()
        bus.shutdown()
        wire_side.shutdown()
