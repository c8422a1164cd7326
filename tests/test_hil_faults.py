"""The HIL fault and security trial, with real processes (issue 8).

``exsce-hil up -- main …`` (authenticated zenoh with per-run credentials, the mock's 100 ms
robot-side watchdog) is attacked while the generated gen3 program holds the arm: kill -9 of
mock, bridge and ``up``; SIGSTOP of bridge and ``main``; SIGTERM of ``up``; zenoh sessions of a
foreign process without, with wrong and with read-only credentials; frames written into the
pty by another process. Every case asserts a safe stop within the watchdog, that no process
and no pty link is left, and that foreign commands are rejected.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import pytest

from exsce.errors import UsageError
from exsce.hil import wire
from exsce.hil.slcan import encode_line
from exsce.hil.zconf import Auth, client_auth, keys, open_session, write_credentials
from hil_support import HIL, Procs, alive, final_json, free_port, result_of, wait_gone

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals and /proc"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]

ROBOT_WATCHDOG_S = 0.1  # the mock's default
MAIN_WATCHDOG_MS = 400
SLACK_S = 0.6  # scheduling slack on a loaded 2-core machine


def children_of(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            with contextlib.suppress(OSError):
                stat = Path(f"/proc/{entry}/stat").read_text()
                if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(entry))
    return out


def main_command(gen3_bin, *extra: str) -> list:
    """The generated gen3 program holding the arm with the generated gravity compensation."""
    return [
        gen3_bin["hold_gravity"],
        "--config",
        gen3_bin["robot_conf"],
        "--device",
        "tty",
        "--law",
        "gravity",
        "--cycles",
        "100000000",
        "--watchdog-ms",
        str(MAIN_WATCHDOG_MS),
        *extra,
    ]


def query(session, name: str) -> dict | None:
    """The mock's state (or the bridge's statistics) over zenoh, None if nobody answers."""
    try:
        for r in session.get(keys("mock")[name], timeout=1.0):
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())
    except Exception:
        return None
    return None


def wait_state(session, cond, timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        last = query(session, "state")
        if last is not None and cond(last):
            return last
        time.sleep(0.01)
    raise AssertionError(f"mock state never matched: {last}")


class Run:
    """One ``exsce-hil up -- main --law gravity`` run: pids, credentials, a monitor session."""

    def __init__(self, procs: Procs, gen3_bin, *up_args: str, main_args: tuple[str, ...] = ()) -> None:
        self.procs = procs
        self.link = procs.tmp / "tty"
        controller = main_command(gen3_bin, *main_args)
        env = {**os.environ, "TMPDIR": str(procs.tmp)}  # the private credentials directory lands here
        self.up = procs.start(
            "up", [*HIL, "up", "--port", str(free_port()), "--pty-link", "tty", *up_args, "--", *controller], env=env
        )
        procs.wait_for(self.up, "exsce-hil up: ready")
        text = procs.text("up")
        pids = text.split("mock pid ")[1].split("\n")[0].split(", bridge pid ")
        self.mock_pid, self.bridge_pid = int(pids[0]), int(pids[1])
        self.creds = Path(text.split("zenoh credentials in ")[1].split()[0])
        self.port = int(text.split("127.0.0.1:")[1].split()[0])
        procs.extra_pids += [self.mock_pid, self.bridge_pid]
        self.session = open_session(
            "client", connect=[f"tcp/127.0.0.1:{self.port}"], auth=client_auth(self.creds, "monitor")
        )
        self.main_pid = self._main_pid()
        procs.extra_pids.append(self.main_pid)
        self.wait_state(lambda s: s["steps"] > 50 and s["servoing_mode"] == wire.SERVOING_LOW_LEVEL, 20.0)

    def _main_pid(self) -> int:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            others = [p for p in children_of(self.up.pid) if p not in (self.mock_pid, self.bridge_pid)]
            if others:
                return others[0]
            time.sleep(0.02)
        raise AssertionError("main did not start")

    def query(self, name: str) -> dict | None:
        return query(self.session, name)

    def wait_state(self, cond, timeout: float) -> dict:
        try:
            return wait_state(self.session, cond, timeout)
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{self.procs.text('up')}\n{self.procs.text('up', 'err')}") from None

    def pids(self) -> list[int]:
        return [self.up.pid, self.mock_pid, self.bridge_pid, self.main_pid]

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.session.close()

    def assert_all_gone(self, timeout: float = 8.0) -> None:
        self.close()
        assert self.up.wait(timeout) is not None
        assert wait_gone(self.pids(), timeout) == [], self.procs.text("up", "err")
        assert not os.path.lexists(self.link), "pty link left behind"


def assert_robot_stopped(state: dict) -> None:
    assert state["watchdog_tripped"] and state["watchdog_trips"] == 1
    assert not state["applying_torque"] and state["tau"] == [0.0] * 7 and state["qd"] == [0.0] * 7
    assert all(f & 0x4 for f in state["faults"])  # FAULT_CYCLIC_TIMEOUT on every actuator in torque mode


# -- kill -9 ---------------------------------------------------------------------------------


def test_kill_mock(procs, gen3_bin):
    run = Run(procs, gen3_bin)
    os.kill(run.mock_pid, signal.SIGKILL)
    t0 = time.monotonic()
    rc = run.up.wait(10)
    assert time.monotonic() - t0 < MAIN_WATCHDOG_MS / 1000 + SLACK_S + 1.0  # + up's clean-up
    res = result_of(procs, "up")
    assert rc == 3 and res["result"] == "watchdog" and res["tau_cmd_last"] == [0.0] * 7
    run.assert_all_gone()
    assert not run.creds.parent.exists()


def test_kill_bridge(procs, gen3_bin):
    """Standalone mock, bridge and main (so the mock outlives main): after kill -9 of the bridge the
    mock's robot-side watchdog stops the arm, main stops, and the next bridge replaces the dangling link."""
    creds = write_credentials(procs.tmp)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    mock = procs.start("mock", [*HIL, "mock", "--listen", endpoint, "--auth-file", creds])
    procs.wait_for(mock, "ready")
    bridge_cmd = [*HIL, "bridge", "--pty-link", "tty", "--connect", endpoint, "--auth-file", creds]
    bridge = procs.start("bridge", bridge_cmd)
    procs.wait_for(bridge, "ready")
    main = procs.start("main", [*main_command(gen3_bin), "--transport", "slcan"])
    session = open_session("client", connect=[endpoint], auth=client_auth(creds, "monitor"))
    try:
        wait_state(session, lambda s: s["steps"] > 50 and s["control_modes"] == [wire.CONTROL_TORQUE] * 7, 20.0)
        bridge.kill()
        t0 = time.monotonic()
        state = wait_state(session, lambda s: s["watchdog_tripped"], 5.0)
        assert time.monotonic() - t0 < ROBOT_WATCHDOG_S + SLACK_S
    finally:
        session.close()
    assert_robot_stopped(state)
    assert ROBOT_WATCHDOG_S * 1000 <= state["watchdog_gap_ms"] < ROBOT_WATCHDOG_S * 1000 + 100
    assert "watchdog: no cyclic command" in procs.text("mock")
    rc = main.wait(10)
    res = result_of(procs, "main")
    assert (rc, res["result"]) in ((3, "watchdog"), (7, "io")), (rc, res)
    assert res["tau_cmd_last"] == [0.0] * 7
    assert os.path.islink(procs.tmp / "tty") and not os.path.exists(procs.tmp / "tty")  # dangling
    bridge2 = procs.start("bridge2", bridge_cmd)
    procs.wait_for(bridge2, "ready")
    assert procs.stop(bridge2) == 0 and procs.stop(mock) == 0
    assert not os.path.lexists(procs.tmp / "tty")
    assert wait_gone([mock.pid, bridge.pid, bridge2.pid, main.pid], 5.0) == []


def test_kill_up(procs, gen3_bin):
    """kill -9 of up: mock and bridge see their stdin close and stop (the bridge removes its
    link); main loses the bridge and stops on its watchdog."""
    run = Run(procs, gen3_bin)
    os.kill(run.up.pid, signal.SIGKILL)
    run.up.wait(5)
    t0 = time.monotonic()
    assert wait_gone([run.mock_pid, run.bridge_pid, run.main_pid], 5.0) == []
    assert time.monotonic() - t0 < MAIN_WATCHDOG_MS / 1000 + SLACK_S + 1.0
    res = result_of(procs, "up")  # main's own result line (its stdout was up's)
    assert res["result"] in ("watchdog", "io") and res["tau_cmd_last"] == [0.0] * 7, res
    assert "Traceback" not in procs.text("up", "err")
    run.assert_all_gone()
    # the credentials of the dead run stay in their private directory (nobody else may read it)
    assert oct(run.creds.parent.stat().st_mode & 0o777) == "0o700"


# -- SIGSTOP ---------------------------------------------------------------------------------


def test_stop_bridge(procs, gen3_bin):
    run = Run(procs, gen3_bin)
    os.kill(run.bridge_pid, signal.SIGSTOP)
    t0 = time.monotonic()
    state = run.wait_state(lambda s: s["watchdog_tripped"], 5.0)
    assert time.monotonic() - t0 < ROBOT_WATCHDOG_S + SLACK_S
    assert_robot_stopped(state)
    rc = run.up.wait(10)
    assert time.monotonic() - t0 < MAIN_WATCHDOG_MS / 1000 + SLACK_S + 6.0
    res = result_of(procs, "up")
    assert (rc, res["result"]) in ((3, "watchdog"), (7, "io")), (rc, res)
    run.assert_all_gone()


def test_stop_main(procs, gen3_bin):
    """A stalled controller: the robot stops on its own within its watchdog; main, continued,
    finds the arm faulted (or its own watchdog expired) and stops."""
    run = Run(procs, gen3_bin)
    os.kill(run.main_pid, signal.SIGSTOP)
    t0 = time.monotonic()
    state = run.wait_state(lambda s: s["watchdog_tripped"], 5.0)
    assert time.monotonic() - t0 < ROBOT_WATCHDOG_S + SLACK_S
    assert_robot_stopped(state)
    os.kill(run.main_pid, signal.SIGCONT)
    rc = run.up.wait(10)
    res = result_of(procs, "up")
    assert (rc, res["result"]) in ((5, "fault"), (3, "watchdog")), (rc, res)
    run.assert_all_gone()


# -- SIGTERM ---------------------------------------------------------------------------------


def test_sigterm_up(procs, gen3_bin):
    run = Run(procs, gen3_bin)
    t0 = time.monotonic()
    run.up.send_signal(signal.SIGTERM)
    rc = run.up.wait(10)
    assert time.monotonic() - t0 < 6.0
    res = result_of(procs, "up")
    assert rc == 143 and res["result"] == "signal" and res["tau_cmd_last"] == [0.0] * 7
    run.assert_all_gone()
    assert not run.creds.parent.exists()


def test_sighup_up_stops_cleanly_and_removes_its_credentials(procs, gen3_bin):
    """The terminal of ``up`` closes: SIGHUP stops the run like SIGTERM (the controller gets it too and,
    not handling it, dies of it) and the run's private credentials folder is removed."""
    run = Run(procs, gen3_bin)
    assert run.creds.parent.is_dir()
    run.up.send_signal(signal.SIGHUP)
    rc = run.up.wait(10)
    assert rc == 128 + signal.SIGHUP, procs.text("up", "err")
    run.assert_all_gone()
    assert not run.creds.parent.exists()


# -- foreign processes -----------------------------------------------------------------------


def test_foreign_zenoh_sessions_and_pty_frames_are_rejected(procs, gen3_bin):
    run = Run(procs, gen3_bin)
    endpoint = [f"tcp/127.0.0.1:{run.port}"]
    k = keys("mock")
    bridge_password = client_auth(run.creds, "bridge").password
    before = run.query("state")
    assert before is not None
    t, a = wire.Command(before["last_frame_id"] + 1, torque=[30.0] * 7, flags=[0] * 7).encode()
    # no credentials, a wrong password, an unknown user: the connection is refused (a client
    # session does not open; a peer session opens alone and reaches nobody)
    for auth in (None, Auth(user="bridge", password="x" + str(bridge_password)), Auth(user="root", password="root")):
        with pytest.raises(UsageError, match="cannot be opened"):
            open_session("client", connect=endpoint, auth=auth).close()
        peer = open_session("peer", connect=endpoint, auth=auth)
        try:
            for _ in range(20):
                peer.put(k["command"], t + a)
            assert list(peer.get(k["state"], timeout=0.5)) == [] and query(peer, "bridge_stats") is None
        finally:
            peer.close()
    # read-only credentials: commands, configuration and feedback are denied
    spy = open_session("client", connect=endpoint, auth=client_auth(run.creds, "monitor"))
    seen: list[bytes] = []
    try:
        spy.declare_subscriber(k["feedback"], lambda s: seen.append(s.payload.to_bytes()))
        for _ in range(20):
            spy.put(k["command"], t + a)
        leave = wire.ConfigFrame(1, wire.OP_SET_SERVOING_MODE, 0, wire.SERVOING_SINGLE_LEVEL).encode(wire.ID_CFG_REQ)
        replies = [r for r in spy.get(k["config"], payload=leave, timeout=1.0) if r.ok is not None]
        time.sleep(0.3)
    finally:
        spy.close()
    assert replies == [] and seen == []
    # frames another process writes into the bridge's pty with a foreign frame id are rejected
    fid = (before["last_frame_id"] + 1000) & 0xFFFF
    t, a = wire.Command(fid, torque=[30.0] * 7, flags=[0] * 7).encode()
    fd = os.open(run.link, os.O_WRONLY | os.O_NOCTTY)
    try:
        os.write(fd, encode_line(wire.ID_CMD_TORQUE, t) + encode_line(wire.ID_CMD_AUX, a))
    finally:
        os.close(fd)
    stats = None
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        stats = run.query("bridge_stats")
        if stats is not None and stats["rejected_sequence"] >= 1:
            break
        time.sleep(0.05)
    assert stats is not None and stats["rejected_sequence"] >= 1, stats
    after = run.query("state")
    assert after is not None and after["steps"] > before["steps"]  # the legitimate bridge works on
    assert after["servoing_mode"] == wire.SERVOING_LOW_LEVEL and after["gaps"] == 0 and after["corrupted"] == 0
    assert after["clamped"] == 0 and max(abs(x) for x in after["tau"]) < 30.0
    assert run.up.poll() is None and alive(run.main_pid)
    run.up.send_signal(signal.SIGINT)
    assert run.up.wait(10) == 130
    run.assert_all_gone()


# -- robot-side faults injected by the mock ----------------------------------------------------


def test_major_fault_stops_main(procs, gen3_bin):
    run = Run(procs, gen3_bin, "--fault", "major-fault-after=1500")
    rc = run.up.wait(10)
    res = result_of(procs, "up")
    assert rc == 5 and res["result"] == "fault" and res["tau_cmd_last"] == [0.0] * 7
    run.assert_all_gone()


def test_leaving_torque_mode_stops_main(procs, gen3_bin):
    run = Run(procs, gen3_bin, "--fault", "leave-torque-mode-after=1000", main_args=("--cycles", "2500"))
    rc = run.up.wait(10)
    res = result_of(procs, "up")
    assert rc == 9 and res["result"] == "mode" and res["tau_cmd_last"] == [0.0] * 7
    assert res["message"].startswith("robot left torque mode"), res
    run.assert_all_gone()


def test_nonfinite_feedback_is_never_used(procs, gen3_bin):
    """The mock reports NaN/Inf feedback from frame 1500 on: main rejects every such frame
    (counted), never feeds it to the control law, and its watchdog stops the arm."""
    run = Run(procs, gen3_bin, "--fault", "nonfinite-feedback-after=1500")
    rc = run.up.wait(10)
    res = result_of(procs, "up")
    assert (rc, res["result"]) == (3, "watchdog"), res
    assert res["message"].startswith("watchdog: no valid feedback for frame"), res
    s = res["stats"]
    assert s["nonfinite_feedback"] >= 2 and s["bad_command_id"] == 0 and s["corrupted"] == 0, s
    assert all(math.isfinite(x) for x in res["q_last"]) and res["tau_cmd_last"] == [0.0] * 7
    run.assert_all_gone()


def test_feedback_echoing_a_wrong_command_id_is_rejected(procs, gen3_bin):
    run = Run(procs, gen3_bin, "--fault", "wrong-command-id-after=1500")
    rc = run.up.wait(10)
    res = result_of(procs, "up")
    assert (rc, res["result"]) == (3, "watchdog"), res
    s = res["stats"]
    assert s["bad_command_id"] >= 2 and s["nonfinite_feedback"] == 0 and s["corrupted"] == 0, s
    assert res["tau_cmd_last"] == [0.0] * 7
    run.assert_all_gone()


def test_robot_refusing_torque_mode_at_start(procs, gen3_bin):
    """Actuator 7 refuses torque mode: main stops before its first cycle (exit 5), and the
    actuators that had switched are back in position mode, servoing single-level."""
    env = {**os.environ, "TMPDIR": str(procs.tmp)}
    controller = main_command(gen3_bin)
    up = procs.start(
        "up",
        [
            *HIL,
            "up",
            "--port",
            str(free_port()),
            "--pty-link",
            "tty",
            "--fault",
            "refuse-torque-mode-after=0",
            "--",
            *controller,
        ],
        env=env,
    )
    rc = up.wait(30)
    res = result_of(procs, "up")
    assert (rc, res["result"]) == (5, "fault"), (res, procs.text("up", "err"))
    assert res["message"] == "torque mode on actuator 7: rejected by the robot" and res["cycles_run"] == 0
    assert res["tau_cmd_last"] == [0.0] * 7
    state = final_json(procs, "up", "exsce-hil mock: stopped ")
    assert state["applied_faults"] == ["refuse-torque-mode-after"]
    assert state["control_modes"] == [wire.CONTROL_POSITION] * 7
    assert state["servoing_mode"] == wire.SERVOING_SINGLE_LEVEL and not state["applying_torque"]
    assert not os.path.lexists(procs.tmp / "tty")


def test_stalled_controller_trips_both_watchdogs(procs, gen3_bin):
    """The control law stalls 600 ms after cycle 1000: the robot stops on its own watchdog
    (100 ms), and main, resuming, stops on its own (400 ms) without using the faulted feedback
    (cycles_run 1001: the read after the stalled cycle 1000 is the one that stops)."""
    run = Run(procs, gen3_bin, main_args=("--stall-after", "1000", "--stall-ms", "600"))
    state = run.wait_state(lambda s: s["watchdog_tripped"], 10.0)
    assert_robot_stopped(state)
    rc = run.up.wait(10)
    res = result_of(procs, "up")
    assert (rc, res["result"]) == (3, "watchdog"), res
    assert res["message"].endswith(f"within {MAIN_WATCHDOG_MS} ms"), res
    assert res["cycles_run"] == 1001 and res["tau_cmd_last"] == [0.0] * 7
    run.assert_all_gone()
