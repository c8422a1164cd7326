"""End-to-end tests of the kinova_gen3 chain with real processes.

C program (targets/kinova_gen3, SLCAN over a pseudo-terminal) ⇄ ``exsce-hil bridge``
(python-can) ⇄ zenoh on 127.0.0.1 (no multicast) ⇄ ``exsce-hil mock``. No kernel CAN module is
needed. Every process a test starts is stopped by the ``procs`` fixture.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exsce.hil import wire
from hil_support import (
    GEN3_SRC,
    HIL,
    REPO,
    SANITIZER_ENV,
    Procs,
    assert_no_sanitizer_report,
    final_json,
    free_port,
    generate_and_build_gen3,
    result_of,
    sample_feedback,
)

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]


def start_mock(procs: Procs, port: int, *extra: str, name: str = "mock") -> subprocess.Popen:
    # a generous robot-side watchdog: a loaded CI machine may stall a process for >100 ms
    p = procs.start(name, [*HIL, "mock", "--listen", f"tcp/127.0.0.1:{port}", "--watchdog-ms", "3000", *extra])
    procs.wait_for(p, "ready")
    return p


def start_bridge(procs: Procs, port: int, device: str, *extra: str, name: str = "bridge") -> subprocess.Popen:
    p = procs.start(name, [*HIL, "bridge", "--device", device, "--connect", f"tcp/127.0.0.1:{port}", *extra])
    procs.wait_for(p, "ready")
    return p


def start_hold(procs: Procs, gen3_bin, *args: str, name: str = "hold", exe: str = "hold") -> subprocess.Popen:
    """gen3_hold creating a pty published at ./tty (in the test's directory)."""
    p = procs.start(
        name,
        [gen3_bin[exe], "--transport", "slcan-pty", "--device", "tty", "--connect-timeout-ms", "20000", *args],
    )
    deadline = time.monotonic() + 10
    while not os.path.islink(procs.tmp / "tty"):
        assert p.poll() is None, procs.text(name, "err")
        assert time.monotonic() < deadline, "gen3_hold did not publish its pty"
        time.sleep(0.02)
    return p


def chain(
    procs: Procs, gen3_bin, hold_args: list[str], mock_args=("--gravity-compensated",), bridge_args=(), exe="hold"
):
    port = free_port()
    mock = start_mock(procs, port, *mock_args)
    hold = start_hold(procs, gen3_bin, *hold_args, exe=exe)
    bridge = start_bridge(procs, port, "tty", *bridge_args)
    return mock, hold, bridge


def stop_and_collect(procs: Procs, mock, bridge) -> tuple[dict, dict]:
    # a margin for a loaded machine: the mock once took over 10 s to close its zenoh session there
    # (no "stopped" line); a clean stop takes well under a second
    procs.stop(bridge, timeout=30.0)
    procs.stop(mock, timeout=30.0)
    return final_json(procs, "mock", "stopped "), final_json(procs, "bridge", "stopped ")


# -- C unit tests and C/Python frame agreement -------------------------------------------------


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_c_sources_are_strict_c99(cc, tmp_path):
    if not shutil.which(cc):
        pytest.skip(f"{cc} not installed")
    sources = sorted(GEN3_SRC.glob("*.c")) + sorted((GEN3_SRC / "test").glob("*.c"))
    sources += sorted((REPO / "tests" / "hil_c").glob("*.c"))
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I", str(GEN3_SRC)]
    for src in sources:
        obj = tmp_path / (src.stem + ".o")
        r = subprocess.run([cc, *flags, "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
        assert r.returncode == 0, f"{src.name}: {r.stderr}"
    # no heap in the robif: the C sources never allocate
    for src in GEN3_SRC.glob("*.c"):
        text = src.read_text()
        for word in ("malloc(", "calloc(", "realloc(", "free("):
            assert word not in text, f"{src.name} uses {word}"


def test_c_unit_tests(gen3_asan):
    """The C unit tests of targets/kinova_gen3, once, under ASan and UBSan (the generated
    project's build runs them with its own limits: test_gen3_robif.py)."""
    r = subprocess.run(
        [gen3_asan["unit"]], capture_output=True, text=True, timeout=120, env={**os.environ, **SANITIZER_ENV}
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert "all checks passed" in r.stdout
    assert_no_sanitizer_report(r.stderr)


def test_sanitized_robot_interface_in_a_hil_run(procs, gen3_asan):
    """gen3_hold built with ASan/UBSan against the real bridge and mock, with corrupted,
    duplicated, stale and dropped feedback (every rejection path of the SLCAN reader and the
    wire decoder), then a safety stop (NaN) : no sanitizer report, exit as documented."""
    env = {**os.environ, **SANITIZER_ENV}
    port = free_port()
    mock = start_mock(procs, port, "--gravity-compensated")
    hold = procs.start(
        "hold",
        [gen3_asan["hold"], "--transport", "slcan-pty", "--device", "tty", "--cycles", "1500", "--watchdog-ms", "1000"],
        env=env,
    )
    deadline = time.monotonic() + 20
    while not os.path.islink(procs.tmp / "tty"):
        assert hold.poll() is None and time.monotonic() < deadline, procs.text("hold", "err")
        time.sleep(0.02)
    faults = ["--corrupt-feedback-every", "7", "--duplicate-feedback-every", "11", "--stale-feedback-every", "13"]
    bridge = start_bridge(procs, port, "tty", *faults, "--drop-feedback-every", "17")
    assert hold.wait(120) == 0, procs.text("hold", "err")[-4000:]
    res = result_of(procs)
    assert res["result"] == "ok" and res["cycles_run"] == 1500 and res["max_abs_dq"] < 1e-4
    assert res["stats"]["corrupted"] >= 100 and res["stats"]["stale"] >= 1 and res["stats"]["duplicates"] >= 100
    assert_no_sanitizer_report(procs.text("hold", "err"))
    procs.stop(bridge)
    os.unlink(procs.tmp / "tty") if os.path.lexists(procs.tmp / "tty") else None
    hold2 = procs.start(
        "hold2",
        [
            gen3_asan["hold"],
            "--transport",
            "slcan-pty",
            "--device",
            "tty",
            "--cycles",
            "100",
            "--law",
            "const",
            "--tau",
            "0,0,0,inf,0,0,0",
        ],
        env=env,
    )
    deadline = time.monotonic() + 20
    while not os.path.islink(procs.tmp / "tty"):
        assert hold2.poll() is None and time.monotonic() < deadline, procs.text("hold2", "err")
        time.sleep(0.02)
    start_bridge(procs, port, "tty", name="bridge2")
    assert hold2.wait(60) == 6, procs.text("hold2", "err")[-4000:]
    assert result_of(procs, "hold2")["result"] == "nonfinite"
    assert_no_sanitizer_report(procs.text("hold2", "err"))
    assert mock.poll() is None


def test_c_and_python_frames_agree(gen3_bin):
    out = subprocess.run([gen3_bin["unit"], "--dump"], capture_output=True, text=True, check=True).stdout
    c = dict(line.split() for line in out.splitlines())
    cmd = wire.Command(
        65535, [-1.5 + 0.25 * j for j in range(7)], [10.0 * j + 0.5 for j in range(7)], [65535] * 7, [1] * 7
    )
    t, a = cmd.encode()
    assert (c["cmd_torque"], c["cmd_aux"]) == (t.hex(), a.hex())
    fb = sample_feedback()
    assert [c["fb_pos"], c["fb_vt"], c["fb_status"]] == [x.hex() for x in fb.encode()]
    cfg = wire.ConfigFrame(7, wire.OP_SET_CONTROL_MODE, 3, wire.CONTROL_TORQUE)
    assert c["cfg_req"] == cfg.encode(wire.ID_CFG_REQ).hex()
    grip = wire.GripperFrame(513, 37.5, 100.0, 17.0, 1, wire.GRIP_CMD_ENABLE)
    assert c["cmd_gripper"] == grip.encode(wire.ID_CMD_GRIPPER).hex()
    grip = wire.GripperFrame(514, 99.25, -3.5, 42.0, 1, wire.GRIP_ST_DETECTED)
    assert c["fb_gripper"] == grip.encode(wire.ID_FB_GRIPPER).hex()


def test_generated_gravity_matches_pinocchio(gen3_bin):
    """The gravity compensation the hold tests run (generated C, as linked into main) against
    Pinocchio, not against the mock: on the embedded model (Pinocchio's own tree) to 1e-9, and on
    Kinova's URDF (Pinocchio's URDF parser) to the embedded model's snapped angles. The mock's
    side is checked against Pinocchio in test_hil_units.py; so a hold that stays still is two
    independently verified halves meeting."""
    pin = pytest.importorskip("pinocchio")
    import numpy as np

    from exsce.model import load_default_model

    from codegen_support import pin_oracle
    from conftest import reference

    po = pin_oracle(load_default_model())
    vendor = pin.buildModelFromUrdf(str(reference("kinova_gen3", "GEN3-7DOF-NOVISION_V12_revolute-variant.urdf")))
    vdata = vendor.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-3, 3, 7)
        out = subprocess.run(
            [gen3_bin["gravity_check"], *map(repr, q.tolist())], capture_output=True, text=True, timeout=30
        )
        tau = np.array([float(x) for x in out.stdout.split()])
        np.testing.assert_allclose(tau, po.rne(q, np.zeros(7), np.zeros(7)), rtol=0, atol=1e-9)
        np.testing.assert_allclose(tau, pin.computeGeneralizedGravity(vendor, vdata, q), rtol=0, atol=2e-4)


# -- the main job: lock-step hold -------------------------------------------------------------

HOLD_CYCLES = 5000


def test_hold_still_lock_step(procs, gen3_bin):
    """5000 cycles of gravity compensation computed in C (the controller side) against a mock
    without any compensation: the arm holds still and every frame id is stepped exactly once;
    the frame id wraps at 65536 on the way."""
    first = 63000
    mock, hold, bridge = chain(
        procs,
        gen3_bin,
        ["--cycles", str(HOLD_CYCLES), "--initial-frame-id", str(first), "--watchdog-ms", "1000", "--law", "gravity"],
        mock_args=(),
        exe="hold_gravity",
    )
    assert hold.wait(90) == 0, procs.text("hold", "err")
    res = result_of(procs)
    state, bstats = stop_and_collect(procs, mock, bridge)
    assert res["result"] == "ok" and res["cycles_run"] == HOLD_CYCLES
    assert res["max_abs_dq"] < 1e-4
    frames = HOLD_CYCLES + 3  # refresh + first command at start, one per cycle, the zero torque of stop()
    assert res["stats"]["cycles"] == frames
    assert state["steps"] == state["distinct_frame_ids"] == frames
    assert state["gaps"] == 0 and state["repeated_steps"] == 0 and state["corrupted"] == 0
    assert state["first_frame_id"] == first
    assert state["last_frame_id"] == res["stats"]["last_frame_id"] == (first + frames - 1) % 65536
    # retransmissions (after stalls) are answered from the mock's cache, never stepped again;
    # zenoh may drop a retransmitted sample under congestion, hence <=
    assert state["duplicates"] <= res["stats"]["retransmits"]
    assert res["stats"]["corrupted"] == res["stats"]["stale"] == res["stats"]["clamped"] == 0
    assert bstats["corrupted_in"] == 0 and bstats["incomplete_commands"] == 0
    # the C side's unwrapped q equals the mock's q (mod 2π only where the wire wrapped)
    for qc, qm in zip(res["q_last"], state["q"], strict=True):
        d = (qc - qm + math.pi) % (2 * math.pi) - math.pi
        assert abs(d) < 1e-9
    assert res["q_last"][0] == pytest.approx(-0.1, abs=1e-9)  # 354.27° on the wire, unwrapped to -0.1 rad
    print(f"hold: {res['rate_hz']:.0f} Hz, RTT median {res['rtt_median_us']} us, p99 {res['rtt_p99_us']} us")


def test_hold_with_gravity_compensated_mock(procs, gen3_bin):
    """Zero torque from the controller, gravity compensation inside the mock's actuators."""
    mock, hold, bridge = chain(procs, gen3_bin, ["--cycles", "1000", "--law", "zero"])
    assert hold.wait(60) == 0, procs.text("hold", "err")
    res = result_of(procs)
    # the state and bridge-stats queryables answer over zenoh (a client session on 127.0.0.1)
    from exsce.hil.zconf import keys, open_session

    port = int(procs.text("mock").split("127.0.0.1:")[1].split()[0])
    session = open_session("client", connect=[f"tcp/127.0.0.1:{port}"])
    try:
        k = keys("mock")
        live = [json.loads(r.ok.payload.to_bytes()) for r in session.get(k["state"], timeout=5.0) if r.ok]
        stats = [json.loads(r.ok.payload.to_bytes()) for r in session.get(k["bridge_stats"], timeout=5.0) if r.ok]
    finally:
        session.close()
    assert len(live) == 1 and live[0]["steps"] == 1003 and live[0]["servoing_mode"] == wire.SERVOING_SINGLE_LEVEL
    assert len(stats) == 1 and stats[0]["commands_out"] >= 1003
    state, _ = stop_and_collect(procs, mock, bridge)
    assert res["max_abs_dq"] < 1e-4 and state["steps"] == state["distinct_frame_ids"] == 1003
    assert live[0]["q"] == state["q"]


def test_without_compensation_the_arm_falls(procs, gen3_bin):
    """The control: zero torque against the uncompensated mock moves the arm (so the hold is real)."""
    mock, hold, bridge = chain(procs, gen3_bin, ["--cycles", "300", "--law", "zero"], mock_args=())
    hold.wait(60)
    res = result_of(procs)
    stop_and_collect(procs, mock, bridge)
    assert res["max_abs_dq"] > 1e-3 or res["result"] == "velocity"


# -- fault injection ---------------------------------------------------------------------------


def test_mock_killed_commands_zero_torque_and_exits(procs, gen3_bin):
    watchdog_ms = 300
    mock, hold, bridge = chain(procs, gen3_bin, ["--cycles", "100000000", "--law", "zero"])
    time.sleep(1.0)
    assert hold.poll() is None, procs.text("hold", "err")
    procs.stop(hold, signal.SIGINT)  # first run: a clean stop on SIGINT
    res = result_of(procs)
    assert hold.returncode == 130 and res["result"] == "signal"
    assert res["tau_cmd_last"] == [0.0] * 7
    assert res["cycles_run"] > 10
    # second run with a short watchdog; kill the mock mid-run
    os.unlink(procs.tmp / "tty") if os.path.lexists(procs.tmp / "tty") else None
    procs.stop(bridge)
    hold2 = start_hold(
        procs, gen3_bin, "--cycles", "100000000", "--watchdog-ms", str(watchdog_ms), "--law", "zero", name="hold2"
    )
    bridge2 = start_bridge(procs, int(procs.text("mock").split("127.0.0.1:")[1].split()[0]), "tty", name="bridge2")
    time.sleep(1.0)
    assert hold2.poll() is None, procs.text("hold2", "err")
    mock.kill()
    t0 = time.monotonic()
    rc = hold2.wait(10)
    elapsed = time.monotonic() - t0
    res2 = result_of(procs, "hold2")
    assert rc == 3 and res2["result"] == "watchdog", procs.text("hold2", "err")
    assert res2["tau_cmd_last"] == [0.0] * 7
    assert elapsed < watchdog_ms / 1000 + 0.7, elapsed
    assert "commanding zero torque" in procs.text("hold2", "err")
    procs.stop(bridge2)
    b = final_json(procs, "bridge2", "stopped ")
    assert b["last_command_torque"] == [0.0] * 7  # the zero-torque command reached the bridge
    assert b["last_command_frame_id"] == res2["stats"]["last_frame_id"]


def test_corrupted_dropped_duplicated_stale_frames_are_counted(procs, gen3_bin):
    cycles = 2000
    mock, hold, bridge = chain(
        procs,
        gen3_bin,
        ["--cycles", str(cycles), "--watchdog-ms", "1000", "--retransmit-ms", "20"],
        bridge_args=(
            "--drop-feedback-every",
            "97",
            "--corrupt-feedback-every",
            "101",
            "--duplicate-feedback-every",
            "103",
            "--stale-feedback-every",
            "89",
            "--drop-command-every",
            "107",
        ),
    )
    assert hold.wait(60) == 0, procs.text("hold", "err")
    res = result_of(procs)
    state, b = stop_and_collect(procs, mock, bridge)
    s = res["stats"]
    assert res["result"] == "ok" and res["max_abs_dq"] < 1e-4
    assert b["injected_corrupt_feedback"] >= 15 and b["injected_drop_feedback"] >= 15
    assert b["injected_duplicate_feedback"] >= 15 and b["injected_drop_command"] >= 15
    assert b["injected_stale_feedback"] >= 15
    assert s["corrupted"] == b["injected_corrupt_feedback"]
    assert s["duplicates"] >= 3 * b["injected_duplicate_feedback"]
    assert s["stale"] >= 1 and s["stale"] + s["duplicates"] >= 3 * (
        b["injected_stale_feedback"] + b["injected_duplicate_feedback"]
    )
    lost = b["injected_drop_feedback"] + b["injected_corrupt_feedback"] + b["injected_drop_command"]
    assert s["retransmits"] >= lost
    # lock-step survived: each frame id stepped once; dropped feedback re-answered from the cache
    frames = cycles + 3
    assert s["cycles"] == state["steps"] == state["distinct_frame_ids"] == frames
    assert state["repeated_steps"] == 0 and state["gaps"] == 0
    assert state["duplicates"] >= b["injected_drop_feedback"] + b["injected_corrupt_feedback"]


def test_bridge_restart_is_survived(procs, gen3_bin):
    port = free_port()
    mock = start_mock(procs, port, "--gravity-compensated")
    hold = start_hold(
        procs,
        gen3_bin,
        "--cycles",
        "3000",
        "--watchdog-ms",
        "8000",
        "--allow-loosening-limits",
        "--retransmit-ms",
        "50",
    )
    bridge = start_bridge(procs, port, "tty")
    time.sleep(0.8)
    assert hold.poll() is None
    procs.stop(bridge, signal.SIGKILL)
    bridge2 = start_bridge(procs, port, "tty", name="bridge2")
    assert hold.wait(60) == 0, procs.text("hold", "err")
    res = result_of(procs)
    procs.stop(bridge2)
    procs.stop(mock)
    state = final_json(procs, "mock", "stopped ")
    assert res["result"] == "ok" and res["cycles_run"] == 3000 and res["max_abs_dq"] < 1e-4
    assert res["stats"]["retransmits"] >= 1
    assert state["steps"] == state["distinct_frame_ids"] == 3003 and state["repeated_steps"] == 0


def test_bridge_gone_is_reported_cleanly(procs, gen3_bin):
    port = free_port()
    start_mock(procs, port, "--gravity-compensated")
    hold = start_hold(procs, gen3_bin, "--cycles", "100000000", "--watchdog-ms", "400")
    bridge = start_bridge(procs, port, "tty")
    time.sleep(0.5)
    procs.stop(bridge, signal.SIGKILL)
    assert hold.wait(10) == 3
    res = result_of(procs)
    assert res["result"] == "watchdog" and "no valid feedback" in res["message"]


def test_protective_stop_and_clamping(procs, gen3_bin):
    # 50 N·m on joint 1 is clamped to 39; the arm speeds up until the velocity limit stops it
    # (within a few cycles: joint 1 carries little inertia in this folded pose)
    mock, hold, bridge = chain(procs, gen3_bin, ["--cycles", "5000", "--law", "const", "--tau", "50,0,0,0,0,0,0"])
    assert hold.wait(30) == 4, procs.text("hold", "err")
    res = result_of(procs)
    state, _ = stop_and_collect(procs, mock, bridge)
    assert res["result"] == "velocity" and "joint 1" in res["message"]
    assert res["stats"]["clamped"] == res["stats"]["clamped_cycles"] == res["cycles_run"] >= 1
    assert res["tau_cmd_last"] == [0.0] * 7
    assert state["clamped"] == 0  # nothing over the limit reached the robot
    assert state["control_modes"] == [wire.CONTROL_POSITION] * 7  # left torque mode
    assert state["servoing_mode"] == wire.SERVOING_SINGLE_LEVEL


def test_clamping_over_many_cycles(procs, gen3_bin):
    # a low configured limit on joint 7: every command is clamped, the run completes
    limits = "39,39,39,39,9,9,0.0001"
    mock, hold, bridge = chain(
        procs, gen3_bin, ["--cycles", "300", "--law", "const", "--tau", "0,0,0,0,0,0,-1", "--torque-limits", limits]
    )
    assert hold.wait(30) == 0, procs.text("hold", "err")
    res = result_of(procs)
    stop_and_collect(procs, mock, bridge)
    assert res["stats"]["clamped"] == res["stats"]["clamped_cycles"] == 300
    assert res["q_last"][6] < res["q_first"][6]  # joint 7 turns slowly under -0.1 mN·m


@pytest.mark.parametrize(("tau", "joint"), [("0,0,nan,0,0,0,0", 3), ("0,0,0,0,0,0,-inf", 7)])
def test_nonfinite_command_stops(procs, gen3_bin, tau, joint):
    mock, hold, bridge = chain(procs, gen3_bin, ["--cycles", "100", "--law", "const", "--tau", tau])
    assert hold.wait(30) == 6
    res = result_of(procs)
    assert res["result"] == "nonfinite" and res["tau_cmd_last"] == [0.0] * 7
    assert res["message"] == f"the controller commanded a non-finite torque on joint {joint}"
    state, b = stop_and_collect(procs, mock, bridge)
    assert b["last_command_torque"] == [0.0] * 7 and state["clamped"] == 0 and state["corrupted"] == 0
    assert state["control_modes"] == [wire.CONTROL_POSITION] * 7


def test_velocity_limits_option_stops_the_arm(procs, gen3_bin):
    """--velocity-limits tightens the model's: joint 7 (little inertia) under a constant 5 mN.m
    speeds up by about 0.02 rad/s a cycle; it is stopped (exit 4) on the first feedback over
    0.05 rad/s, far below the model's 1.2218 rad/s."""
    limits = "1.3963,1.3963,1.3963,1.3963,1.2218,1.2218,0.05"
    argv = ["--cycles", "5000", "--law", "const", "--tau", "0,0,0,0,0,0,0.005", "--velocity-limits", limits]
    mock, hold, bridge = chain(procs, gen3_bin, argv)
    assert hold.wait(30) == 4, procs.text("hold", "err")
    res = result_of(procs)
    state, _ = stop_and_collect(procs, mock, bridge)
    assert res["result"] == "velocity" and res["tau_cmd_last"] == [0.0] * 7
    m = re.fullmatch(r"protective stop: joint 7 speed (\S+) rad/s over its limit 0\.0500", res["message"])
    assert m and 0.05 < float(m[1]) < 0.08 and 2 <= res["cycles_run"] < 10, res
    assert (
        state["control_modes"] == [wire.CONTROL_POSITION] * 7 and state["servoing_mode"] == wire.SERVOING_SINGLE_LEVEL
    )


# -- bad configuration -------------------------------------------------------------------------


def test_bad_configuration_exits_2(procs, gen3_bin, tmp_path):
    hold = str(gen3_bin["hold"])
    cases = [
        ([hold, "--device", str(tmp_path / "no-such-device")], "cannot open device"),
        ([hold, "--transport", "socketcan", "--device", "nosuchcan9"], "socketcan"),
        ([hold, "--transport", "pigeon", "--device", "x"], "unknown transport"),
        ([hold, "--device", "x", "--watchdog-ms", "soon"], "watchdog-ms"),
        # counts: decimal digits only, at most 2e9 (just inside: parsed, then the missing device is named)
        *[
            ([hold, "--device", "x", f"--{k}", v], f"{k}: expected a count")
            for k in ("cycles", "stall-after")
            for v in ("+5", "", " 5", "-0", "5x", "2000000001", "99999999999999999999")
        ],
        *[
            ([hold, "--device", str(tmp_path / "no-such-device"), f"--{k}", "2000000000"], "cannot open device")
            for k in ("cycles", "stall-after")
        ],
        ([hold], "no device configured"),
        ([hold, "--config", str(tmp_path / "missing.conf")], "cannot read config file"),
        # a pty nobody serves: the robot does not answer within the connect timeout
        (
            [hold, "--transport", "slcan-pty", "--device", str(tmp_path / "lonely"), "--connect-timeout-ms", "300"],
            "no robot answers",
        ),
    ]
    for argv, needle in cases:
        r = subprocess.run(argv, capture_output=True, text=True, timeout=20)
        assert r.returncode == 2, (argv, r.stderr)
        assert needle in r.stderr, (argv, r.stderr)
    conf = tmp_path / "gen3.conf"
    conf.write_text("# comment\ntransport = slcan\ndevice = /definitely/missing\nwatchdog_ms = 100\n")
    r = subprocess.run([hold, "--config", str(conf)], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and "/definitely/missing" in r.stderr
    r = subprocess.run(
        [hold], capture_output=True, text=True, timeout=20, env={**os.environ, "EXSCE_GEN3_DEVICE": "/nope"}
    )
    assert r.returncode == 2 and "/nope" in r.stderr

    port = free_port()  # nobody listens there
    pty_link = str(tmp_path / "bridge-tty")
    bridge_cases = [
        (
            [*HIL, "bridge", "--device", str(tmp_path / "no-such-device"), "--connect", f"tcp/127.0.0.1:{port}"],
            "cannot open",
        ),
        ([*HIL, "bridge", "--pty-link", pty_link, "--connect", f"tcp/127.0.0.1:{port}"], "cannot be opened"),
        ([*HIL, "bridge", "--pty-link", pty_link, "--connect", "tcp/10.1.2.3:7447"], "expected tcp/127.0.0.1"),
        (
            [
                *HIL,
                "bridge",
                "--pty-link",
                pty_link,
                "--zenoh-mode",
                "peer",
                "--connect",
                f"tcp/127.0.0.1:{port}",
                "--wait-robot",
                "0.5",
            ],
            "no robot",
        ),
        (
            [*HIL, "bridge", "--can", "socketcan", "--device", "nosuchcan9", "--connect", f"tcp/127.0.0.1:{port}"],
            "socketcan",
        ),
    ]
    for argv, needle in bridge_cases:
        r = subprocess.run(argv, capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, (argv, r.stdout, r.stderr)
        assert needle in r.stderr, (argv, r.stderr)
        assert not os.path.lexists(pty_link)
    r = subprocess.run([*HIL, "mock", "--listen", "tcp/0.0.0.0:7447"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "127.0.0.1" in r.stderr


# -- the one-command demo ----------------------------------------------------------------------


def test_up_demo(procs, gen3_bin):
    port = free_port()
    up = procs.start("up", [*HIL, "up", "--port", str(port), "--pty-link", "demo-tty", "--gravity-compensated"])
    procs.wait_for(up, "exsce-hil up: ready")
    text = procs.text("up")
    assert "exsce-hil up: ready; run the controller with: --transport slcan --device demo-tty\n" in text
    pids = [int(x) for x in text.split("mock pid ")[1].split("\n")[0].replace(", bridge pid", "").split()]
    hold = procs.start("hold", [gen3_bin["hold"], "--transport", "slcan", "--device", "demo-tty", "--cycles", "500"])
    assert hold.wait(60) == 0, procs.text("hold", "err")
    res = result_of(procs)
    assert res["result"] == "ok" and res["max_abs_dq"] < 1e-4
    assert res["summary"] == "no torque applied: law zero commanded zero torque on all 500 cycles"
    # a second controller run against the same demo
    hold2 = procs.start("hold2", [gen3_bin["hold"], "--device", "demo-tty", "--cycles", "200"])
    assert hold2.wait(60) == 0, procs.text("hold2", "err")
    # per-run credentials: a random 0600 file in a private 0700 directory, removed at exit
    creds = Path(text.split("zenoh credentials in ")[1].split()[0])
    assert oct(creds.stat().st_mode & 0o777) == "0o600" and oct(creds.parent.stat().st_mode & 0o777) == "0o700"
    assert sorted(line.split(":")[0] for line in creds.read_text().splitlines()) == ["bridge", "monitor", "operator"]
    assert procs.stop(up, signal.SIGINT) == 130  # stopped by SIGINT: 128 + 2
    assert not creds.parent.exists()
    for pid in pids:  # the children are gone
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    assert not os.path.lexists(procs.tmp / "demo-tty")


def test_up_runs_the_generated_program_and_stops(procs, gen3_bin):
    """The README's main job: `exsce-hil up -- main --law gravity …` (generated program,
    mock without compensation) holds the arm, and up exits with the program's status."""
    port = free_port()
    conf = gen3_bin["hold_gravity"].parent.parent / "robot.conf"
    controller = [gen3_bin["hold_gravity"], "--config", conf, "--device", "job-tty", "--law", "gravity"]
    up = procs.start(
        "up", [*HIL, "up", "--port", str(port), "--pty-link", "job-tty", "--", *controller, "--cycles", "1000"]
    )
    assert up.wait(90) == 0, procs.text("up", "err")
    res = result_of(procs, "up")
    assert res["result"] == "ok" and res["cycles_run"] == 1000 and res["max_abs_dq"] < 1e-4
    # up runs the program itself: it does not ask the user to start one
    text = procs.text("up")
    assert "run the controller with" not in text and f"exsce-hil up: ready; running {controller[0]} " in text
    # the summary says plainly that torque was applied (gravity: joint 2 carries the most) and then released
    peak = max(res["tau_peak"])
    assert peak > 1.0 and res["tau_peak"].index(peak) == 1 and res["tau_cmd_last"] == [0.0] * 7
    assert res["summary"].startswith(
        f"torque applied on 1000 of 1000 cycles (law gravity, peak |tau| {peak:.4g} N.m on joint_2), then released "
        "(the stop commanded zero torque and position mode); the joints moved at most "
    ), res["summary"]
    assert not os.path.lexists(procs.tmp / "job-tty")
    failing = procs.start("up2", [*HIL, "up", "--port", str(free_port()), "--", *controller, "--cycles", "x"])
    assert failing.wait(60) == 2, procs.text("up2", "err")


def test_generated_pd_controller_reaches_its_target_on_the_mock(procs, tmp_path):
    """exsce-gen --target kinova_gen3 --controller pd: the synthesized joint PD (with gravity
    compensation) runs in the Gen3 control loop (--law controller) and brings the mock arm
    to the target configuration."""
    q0 = [0.0, 0.3, 0.0, 1.0, 0.0, 0.5, 0.0]
    target = [0.05, 0.35, 0.05, 1.05, 0.05, 0.55, 0.05]
    project = tmp_path / "pd-project"
    build = generate_and_build_gen3(
        project,
        [
            "--controller",
            "pd",
            "--kp",
            *["20", "20", "20", "20", "2", "2", "2"],
            "--kd",
            *["4", "4", "4", "4", "0.1", "0.1", "0.1"],
            "--q-target",
            *map(str, target),
        ],
    )
    controller = [build / "main", "--config", project / "robot.conf", "--device", "pd-tty", "--law", "controller"]
    controller += ["--setpoint-clock", "robot"]  # the lock-step mock: q* on robot time (deterministic)
    up = procs.start(
        "up",
        [
            *HIL,
            "up",
            "--port",
            str(free_port()),
            "--pty-link",
            "pd-tty",
            "--q0",
            ",".join(map(str, q0)),
            "--",
            *controller,
            "--cycles",
            "3000",
        ],
    )
    assert up.wait(90) == 0, procs.text("up", "err")
    res = result_of(procs, "up")
    assert res["result"] == "ok" and res["cycles_run"] == 3000
    assert max(abs(a - b) for a, b in zip(res["q_first"], q0, strict=True)) < 1e-9
    assert max(abs(a - b) for a, b in zip(res["q_last"], target, strict=True)) < 1e-3


# -- SocketCAN (needs a CAN interface; skipped elsewhere) --------------------------------------


def _can_interface() -> str | None:
    base = Path("/sys/class/net")
    if not base.exists():
        return None
    for dev in sorted(base.iterdir()):
        with contextlib.suppress(OSError):
            if (dev / "type").read_text().strip() == "280" and "up" in (dev / "operstate").read_text():  # ARPHRD_CAN
                return dev.name
    return os.environ.get("EXSCE_TEST_CAN_IFACE")


def test_socketcan_chain(procs, gen3_bin):
    iface = _can_interface()
    if not iface:
        pytest.skip("no CAN interface (type 280) is up on this machine")
    port = free_port()
    mock = start_mock(procs, port, "--gravity-compensated")
    bridge = procs.start(
        "bridge", [*HIL, "bridge", "--can", "socketcan", "--device", iface, "--connect", f"tcp/127.0.0.1:{port}"]
    )
    procs.wait_for(bridge, "ready")
    hold = procs.start("hold", [gen3_bin["hold"], "--transport", "socketcan", "--device", iface, "--cycles", "500"])
    assert hold.wait(60) == 0, procs.text("hold", "err")
    assert result_of(procs)["max_abs_dq"] < 1e-4
    procs.stop(bridge)
    procs.stop(mock)
