"""Unit tests of the Gen3 HIL pieces: frames, SLCAN, dynamics (against Pinocchio), mock logic, zenoh config."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from exsce.errors import UsageError
from exsce.hil import wire
from exsce.hil.mock import ArmDynamics, MockGen3
from exsce.hil.slcan import SlcanFdBus, encode_line, parse_line
from exsce.hil.wire import Command, ConfigFrame, Feedback, FrameError
from exsce.model import load_default_model
from exsce.model.dynamics_check import singular_joints
from exsce.model.rigid_body import Dynamics

from codegen_support import HAND_MODELS, assert_close, chain_model, pin_oracle
from strategies import robot_models


@pytest.fixture(scope="module")
def model():
    return load_default_model()


# -- frames ------------------------------------------------------------------------------


def test_crc_check_value():
    # CRC-16/CCITT-FALSE("123456789") = 0x29B1; the id bytes are the first two message bytes
    assert wire.crc16(0x3231, b"3456789") == 0x29B1


def test_command_and_feedback_round_trip():
    c = Command(65535, [1.5, -2.0, 0, 0, 0, 0, 9.0], [359.5] * 7, [65535] * 7, [wire.CMD_SERVO_ENABLE] * 7)
    t, a = c.encode()
    assert len(t) == len(a) == 64
    assert Command.decode(t, a) == c
    f = Feedback(3, [0.0, 359.99] + [10.0] * 5, [1.0] * 7, [2.0] * 7, [3] * 7, [wire.ST_SERVOING] * 7, [0] * 7, 3, 0x7F)
    assert Feedback.decode(*f.encode()) == f
    cfg = ConfigFrame(9, wire.OP_SET_CONTROL_MODE, 4, wire.CONTROL_TORQUE)
    assert ConfigFrame.decode(wire.ID_CFG_REQ, cfg.encode(wire.ID_CFG_REQ)) == cfg


@pytest.mark.parametrize("mutate", ["flip", "short", "magic", "wrong_id"])
def test_corrupted_frames_are_rejected(mutate):
    t, a = Command(7).encode()
    if mutate == "flip":
        t = t[:20] + bytes([t[20] ^ 0x01]) + t[21:]
    elif mutate == "short":
        t = t[:63]
    elif mutate == "magic":
        t = b"\x00" + t[1:]
    else:
        t, a = a, t  # each frame's CRC covers its identifier
    with pytest.raises(FrameError):
        Command.decode(t, a)


def test_wrap_deg():
    assert wire.wrap_deg(-0.1) == pytest.approx(360 - math.degrees(0.1))
    assert 0.0 <= wire.wrap_deg(-1e-18) < 360.0
    assert wire.wrap_deg(2 * math.pi) == pytest.approx(0.0, abs=1e-9)


# -- SLCAN -------------------------------------------------------------------------------


def test_slcan_lines():
    line = encode_line(0x211, bytes(range(30)))
    assert line.startswith(b"b211D") and line.endswith(b"\r")  # 30 bytes -> DLC code D (32 bytes)
    can_id, data, is_fd, ext = parse_line(line[:-1])
    assert (can_id, is_fd, ext) == (0x211, True, False)
    assert data == bytes(range(30)) + bytes(2)
    assert parse_line(b"t10080000803F000000BF")[1] == bytes.fromhex("0000803F000000BF")
    assert parse_line(b"T1FFFFFFF2ABCD")[:2] == (0x1FFFFFFF, b"\xab\xcd")
    for junk in (b"", b"O", b"S8", b"C", b"z", b"b11", b"bXYZ0", b"t1009"):
        assert parse_line(junk) is None


def test_slcan_bus_over_a_pty(tmp_path):
    import can

    link = str(tmp_path / "tty")
    a = SlcanFdBus(pty_link=link)
    b = SlcanFdBus(channel=link)
    try:
        assert os.path.islink(link)
        frames = [(0x110 + i, bytes([i]) * 64) for i in range(3)]
        b.send_frames(frames)
        b.send(can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False))
        got = [a.recv_frame(1.0) for _ in range(4)]
        assert [(g[0], g[1]) for g in got[:3]] == frames
        assert got[3][:3] == (0x123, b"\x01\x02", False)
        a.send(can.Message(arbitration_id=0x220, data=bytes(16), is_fd=True, is_extended_id=False))
        m = b.recv(1.0)
        assert m is not None and m.arbitration_id == 0x220 and m.is_fd and bytes(m.data) == bytes(16)
        assert a.recv_frame(0.05) is None
    finally:
        b.shutdown()
        a.shutdown()
    assert not os.path.lexists(link)


def test_slcan_bus_bad_device(tmp_path):
    import can

    with pytest.raises(can.CanInitializationError):
        SlcanFdBus(channel=str(tmp_path / "missing"))
    regular = tmp_path / "file"
    regular.write_text("x")
    with pytest.raises(can.CanInitializationError):
        SlcanFdBus(channel=str(regular))
    with pytest.raises(can.CanInitializationError):
        SlcanFdBus(pty_link=str(regular))  # never replaces a file that is not a link


# -- dynamics against Pinocchio ------------------------------------------------------------


@pytest.fixture(scope="module")
def bindings_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("bindings")


def arm_dynamics(tree, cache) -> ArmDynamics:
    import exsce

    return ArmDynamics(tree, exsce.compile(tree, ArmDynamics.SOLVERS, cache_dir=cache))


def test_forward_dynamics_matches_pinocchio(model):
    """The mock's physics (the generated ABA through the bindings) against Pinocchio's URDF parser."""
    pin = pytest.importorskip("pinocchio")
    from exsce.model.urdf_writer import model_to_urdf

    pm = pin.buildModelFromXML(model_to_urdf(model, continuous_as_revolute=True))
    pd = pm.createData()
    mock = MockGen3(model)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 7)
        qd = rng.uniform(-2, 2, 7)
        tau = rng.uniform(-20, 20, 7)
        np.testing.assert_allclose(mock.dyn.forward(q, qd, tau), pin.aba(pm, pd, q, qd, tau), rtol=0, atol=1e-8)
        m = pin.crba(pm, pd, q)
        m = np.triu(m) + np.triu(m, 1).T
        # the numpy mass matrix is what the PD-gain defaults use (exsce.synth.controllers)
        np.testing.assert_allclose(Dynamics(model).mass_matrix(q), m, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(HAND_MODELS))
def test_mock_dynamics_match_pinocchio_on_other_trees(name, bindings_cache):
    """The mock's physics against Pinocchio, built through Pinocchio's API (no shared code):
    prismatic joints, offsets, fixed joints, branches; with and without gravity; with locked
    joints (Pinocchio's reduced model)."""
    pytest.importorskip("pinocchio")
    tree = chain_model(HAND_MODELS[name])
    check_mock_dynamics(tree, arm_dynamics(tree, bindings_cache), np.random.default_rng(len(name)))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=robot_models(min_joints=1, max_joints=8, offsets=True), seed=st.integers(0, 2**32 - 1))
def test_mock_dynamics_match_pinocchio_on_random_trees(tree, seed, bindings_cache):
    pytest.importorskip("pinocchio")
    assume(tree.dof > 0 and not singular_joints(tree))
    check_mock_dynamics(tree, arm_dynamics(tree, bindings_cache), np.random.default_rng(seed), states=12)


def check_mock_dynamics(tree, dyn: ArmDynamics, rng, states: int = 6) -> None:
    po, po0 = pin_oracle(tree), pin_oracle(tree, gravity=(0.0, 0.0, 0.0))
    n = tree.dof
    for _ in range(states):
        q, qd = rng.uniform(-2.0, 2.0, size=(2, n))
        tau = rng.uniform(-10.0, 10.0, n)
        m = po.crba(q)
        # Pinocchio's ABA loses digits on an ill-conditioned mass matrix; scale the tolerance
        tol = 1e-9 * max(1.0, float(np.linalg.cond(m)))
        assert_close(Dynamics(tree).mass_matrix(q), m, what="mass matrix")
        assert_close(dyn.forward(q, qd, tau), po.aba(q, qd, tau), rtol=tol, what="forward")
        assert_close(dyn.forward(q, qd, tau, gravity=False), po0.aba(q, qd, tau), rtol=tol, what="forward, no gravity")
        locked = rng.random(n) < 0.4
        qd_held = np.where(locked, 0.0, qd)  # a held joint does not move
        assert_close(dyn.forward(q, qd, tau, locked), po.aba_locked(q, qd_held, tau, locked), rtol=tol, what="locked")
        assert_close(
            dyn.forward(q, qd, tau, locked, gravity=False),
            po0.aba_locked(q, qd_held, tau, locked),
            rtol=tol,
            what="locked, no gravity",
        )


def test_locked_joints_do_not_move(model):
    dyn = MockGen3(model).dyn
    q = np.array([0.1, 0.5, 0.2, -1.0, 0.3, 0.4, 0.0])
    locked = [True, False, True, False, True, True, True]
    qdd = dyn.forward(q, np.zeros(7), np.zeros(7), locked)
    assert all(qdd[i] == 0.0 for i in range(7) if locked[i])
    assert abs(qdd[1]) > 0.1  # joint 2 falls under gravity
    q1, qd1 = dyn.step(q, np.full(7, 0.5), np.zeros(7), 1e-3, locked)
    assert np.array_equal(q1[locked], q[locked]) and not qd1[locked].any()


# -- mock logic ----------------------------------------------------------------------------


def _start(mock: MockGen3) -> None:
    for frame in (
        ConfigFrame(1, wire.OP_SET_SERVOING_MODE, 0, wire.SERVOING_LOW_LEVEL),
        *(ConfigFrame(2 + j, wire.OP_SET_CONTROL_MODE, j + 1, wire.CONTROL_TORQUE) for j in range(7)),
    ):
        rep = ConfigFrame.decode(wire.ID_CFG_REP, mock.handle_config(frame.encode(wire.ID_CFG_REQ)))
        assert rep.result == wire.RES_OK and rep.seq == frame.seq


def _cmd(mock: MockGen3, fid: int, tau, flags=wire.CMD_SERVO_ENABLE) -> Feedback:
    pos = [wire.wrap_deg(x) for x in mock.q]
    t, a = Command(fid, list(tau), pos, [fid] * 7, [flags] * 7).encode()
    out = mock.handle_command(t + a)
    return Feedback.decode(out[:64], out[64:128], out[128:])


def test_mock_rejects_torque_mode_without_low_level_servoing(model):
    mock = MockGen3(model)
    rep = mock.handle_config(ConfigFrame(1, wire.OP_SET_CONTROL_MODE, 1, wire.CONTROL_TORQUE).encode(wire.ID_CFG_REQ))
    assert ConfigFrame.decode(wire.ID_CFG_REP, rep).result == wire.RES_REJECTED
    # position mode holds the arm: commands do not move it
    q0 = mock.q.copy()
    fb = _cmd(mock, 0, [5.0] * 7)
    assert np.array_equal(mock.q, q0) and fb.status_flags[0] & wire.ST_SERVOING == 0


def test_mock_lock_step_and_duplicates(model):
    mock = MockGen3(model)
    _start(mock)
    fb1 = _cmd(mock, 65535, [0.0] * 7)  # falls under gravity: no compensation
    q1 = mock.q.copy()
    pos = [wire.wrap_deg(x) for x in mock.q]
    t, a = Command(65535, [0.0] * 7, pos, [65535] * 7, [1] * 7).encode()
    again = mock.handle_command(t + a)  # same frame id: answered from the cache, no step
    assert Feedback.decode(again[:64], again[64:128], again[128:]) == fb1
    assert np.array_equal(mock.q, q1)
    fb2 = _cmd(mock, 0, [0.0] * 7)  # wraps to 0: the next frame
    assert fb2.frame_id == 0 and fb2.command_id == [0] * 7
    assert not np.array_equal(mock.q, q1)
    s = mock.state()
    assert (s["steps"], s["duplicates"], s["gaps"], s["repeated_steps"]) == (2, 1, 0, 0)
    assert all(0.0 <= p < 360.0 for p in fb2.position)
    assert fb2.position[0] > 350.0  # joint 1 at -0.1 rad shows as ~354°
    assert all(f & wire.ST_SERVOING for f in fb2.status_flags)
    assert fb2.torque_mode_mask == 0x7F
    assert mock.handle_command(b"\x00" * 128) is None and mock.state()["corrupted"] == 1


def test_mock_clamps_and_compensates_gravity(model):
    mock = MockGen3(model, gravity_compensated=True)
    _start(mock)
    q0 = mock.q.copy()
    for fid in range(50):
        _cmd(mock, fid, [0.0] * 7)
    assert np.max(np.abs(mock.q - q0)) < 1e-12
    fb = _cmd(mock, 50, [100.0, 0, 0, 0, 0, 0, -100.0])
    assert fb.torque[0] == 39.0 and fb.torque[6] == -9.0 and mock.state()["clamped"] == 2


def test_mock_is_deterministic(model):
    outs = []
    for _ in range(2):
        mock = MockGen3(model)
        _start(mock)
        outs.append([Feedback.decode(*_split(_raw(mock, f))) for f in range(100)])
    assert outs[0] == outs[1]


def _raw(mock, fid):
    pos = [wire.wrap_deg(x) for x in mock.q]
    t, a = Command(fid, [1.0, 0, 0, 0, 0.5, 0, 0], pos, [fid] * 7, [1] * 7).encode()
    return mock.handle_command(t + a)


def _split(b):
    return b[:64], b[64:128], b[128:]


def test_mock_following_error_fault(model):
    mock = MockGen3(model)
    _start(mock)
    pos = [wire.wrap_deg(x) for x in mock.q]
    pos[2] = (pos[2] + 10.0) % 360.0
    t, a = Command(1, [0.0] * 7, pos, [1] * 7, [1] * 7).encode()
    out = mock.handle_command(t + a)
    fb = Feedback.decode(*_split(out))
    assert fb.status_flags[2] & wire.ST_MAJOR_FAULT and fb.fault_bank_a[2] & wire.FAULT_FOLLOWING_ERROR
    assert not fb.status_flags[1] & wire.ST_MAJOR_FAULT
    assert json.loads(json.dumps(mock.state()))["faults"][2]


# -- zenoh configuration -----------------------------------------------------------------


def test_zenoh_config_is_loopback_without_multicast():
    pytest.importorskip("zenoh")
    from exsce.hil.zconf import keys, make_config

    conf = make_config("client", connect=["tcp/127.0.0.1:7447"])
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is False
    assert json.loads(conf.get_json("listen/endpoints")) == []
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
    for bad in ("tcp/0.0.0.0:7447", "udp/127.0.0.1:7447", "tcp/192.168.1.10:7447", "tcp/127.0.0.1:0"):
        with pytest.raises(UsageError):
            make_config("peer", listen=[bad])
    with pytest.raises(UsageError):
        make_config("client")
    assert keys("arm1")["command"] == "exsce/gen3/arm1/command"
    with pytest.raises(UsageError):
        keys("a/*")


# -- robot-side watchdog and fault injection (issue 8, item 12) ------------------------------


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_mock_watchdog_stops_torque_when_commands_stop(model):
    clock = _Clock()
    mock = MockGen3(model, clock=clock)  # the default watchdog: 100 ms
    _start(mock)
    for fid in range(5):
        _cmd(mock, fid, [2.0, 0, 0, 0, 0, 0, 0])
    assert mock.state()["applying_torque"] and mock.state()["tau"][0] == 2.0
    clock.t += 0.099
    assert not mock.check_watchdog()
    clock.t += 0.002  # 101 ms without a cyclic command
    assert mock.check_watchdog()
    s = mock.state()
    assert s["watchdog_tripped"] and s["watchdog_trips"] == 1 and s["watchdog_gap_ms"] == pytest.approx(101.0)
    assert s["tau"] == [0.0] * 7 and s["qd"] == [0.0] * 7 and not s["applying_torque"]
    assert not mock.check_watchdog()  # once
    # a late command finds the arm faulted and braked: no joint moves
    q = mock.q.copy()
    fb = _cmd(mock, 5, [2.0, 0, 0, 0, 0, 0, 0])
    assert all(f & wire.ST_MAJOR_FAULT and f & wire.ST_BRAKING for f in fb.status_flags)
    assert all(f & 0x4 for f in fb.fault_bank_a) and np.array_equal(mock.q, q) and fb.torque == [0.0] * 7
    # clearing the faults re-arms it
    mock.handle_config(ConfigFrame(9, wire.OP_CLEAR_FAULTS).encode(wire.ID_CFG_REQ))
    assert not mock.state()["watchdog_tripped"] and mock.faults == [0] * 7


def test_mock_watchdog_only_in_torque_mode_and_configurable(model):
    clock = _Clock()
    idle = MockGen3(model, clock=clock)
    clock.t += 10.0
    assert not idle.check_watchdog()  # position mode: nothing to stop
    off = MockGen3(model, clock=clock, watchdog_s=0.0)
    _start(off)
    clock.t += 10.0
    assert not off.check_watchdog()
    slow = MockGen3(model, clock=clock, watchdog_s=1.0)
    _start(slow)
    clock.t += 0.5
    assert not slow.check_watchdog()
    slow.handle_config(ConfigFrame(3, wire.OP_PING).encode(wire.ID_CFG_REQ))  # config traffic counts
    clock.t += 0.9
    assert not slow.check_watchdog()
    clock.t += 0.2
    assert slow.check_watchdog()


def test_mock_fault_injection(model):
    from exsce.hil.mock import FAULTS, parse_fault

    assert parse_fault("major-fault-after=3") == ("major-fault-after", 3)
    for bad in ("major-fault-after", "nope=1", "major-fault-after=x", "silent-after=-1"):
        with pytest.raises(ValueError):
            parse_fault(bad)
    assert set(FAULTS) >= {"leave-torque-mode-after", "major-fault-after", "silent-after"}
    mock = MockGen3(model, faults=[("major-fault-after", 3), ("leave-torque-mode-after", 5), ("silent-after", 7)])
    _start(mock)
    flags = [_cmd(mock, fid, [0.0] * 7) for fid in range(7)]
    assert not flags[2].status_flags[0] & wire.ST_MAJOR_FAULT and flags[3].status_flags[0] & wire.ST_MAJOR_FAULT
    assert flags[4].servoing_mode == wire.SERVOING_LOW_LEVEL and flags[4].torque_mode_mask == 0x7F
    assert flags[5].servoing_mode == wire.SERVOING_SINGLE_LEVEL and flags[5].torque_mode_mask == 0
    t, a = Command(7).encode()
    assert mock.handle_command(t + a) is None  # silent
    assert mock.state()["applied_faults"] == ["major-fault-after", "leave-torque-mode-after", "silent-after"]


def test_mock_feedback_and_configuration_faults(model):
    """The faults that provoke the controller's rejection paths (issue 15): non-finite feedback,
    a wrong command-id echo, and torque mode refused for actuator 7 (N=0: before the start)."""
    mock = MockGen3(model, faults=[("nonfinite-feedback-after", 2)])
    _start(mock)
    fbs = [_cmd(mock, fid, [0.0] * 7) for fid in range(4)]
    assert all(math.isfinite(x) for fb in fbs[:2] for x in [*fb.position, *fb.velocity])
    for fb in fbs[2:]:
        assert fb.position[1] == math.inf and math.isnan(fb.velocity[3])
        assert sum(not math.isfinite(x) for x in [*fb.position, *fb.velocity, *fb.torque]) == 2
    mock = MockGen3(model, faults=[("wrong-command-id-after", 1)])
    _start(mock)
    fbs = [_cmd(mock, fid, [0.0] * 7) for fid in (100, 101, 102)]
    assert fbs[0].command_id == [100] * 7
    assert fbs[1].command_id == [101, 101, 101, 101, 102, 101, 101] and fbs[2].command_id[4] == 103
    mock = MockGen3(model, faults=[("refuse-torque-mode-after", 0)])
    mock.handle_config(ConfigFrame(1, wire.OP_SET_SERVOING_MODE, 0, wire.SERVOING_LOW_LEVEL).encode(wire.ID_CFG_REQ))
    results = []
    for dev in range(1, 8):
        frame = ConfigFrame(1 + dev, wire.OP_SET_CONTROL_MODE, dev, wire.CONTROL_TORQUE).encode(wire.ID_CFG_REQ)
        results.append(ConfigFrame.decode(wire.ID_CFG_REP, mock.handle_config(frame)).result)
    assert results == [wire.RES_OK] * 6 + [wire.RES_REJECTED]
    assert mock.control == [wire.CONTROL_TORQUE] * 6 + [wire.CONTROL_POSITION]
    assert mock.state()["applied_faults"] == ["refuse-torque-mode-after"]


# -- credentials, ACL, bounded writes, sequence check (issue 8, items 11 and 13) --------------


def test_credentials_files(tmp_path):
    from exsce.hil.zconf import client_auth, read_credentials, robot_acl, robot_auth, write_credentials

    path = write_credentials(tmp_path)
    assert oct(path.stat().st_mode & 0o777) == "0o600"
    users = read_credentials(path)
    assert sorted(users) == ["bridge", "monitor", "operator"] and len(set(users.values())) == 3
    assert all(len(p) >= 32 for p in users.values())
    other = tmp_path / "again"
    other.mkdir()
    assert read_credentials(write_credentials(other)) != users  # random per run
    assert client_auth(path, "bridge").password == users["bridge"]
    with pytest.raises(UsageError, match="no user 'root'"):
        client_auth(path, "root")
    os.chmod(path, 0o644)
    with pytest.raises(UsageError, match="readable by others"):
        read_credentials(path)
    cases = (("bridge\n", "line 1"), ("a:1\na:2\n", "twice"), ("# only\n", "no user"), ("b c:x\n", "line 1"))
    for text, needle in cases:
        bad = tmp_path / "bad"
        bad.write_text(text)
        os.chmod(bad, 0o600)
        with pytest.raises(UsageError, match=needle):
            read_credentials(bad)
    with pytest.raises(UsageError, match="cannot read"):
        read_credentials(tmp_path / "missing")
    os.chmod(path, 0o600)
    auth = robot_auth(path, "arm1")
    assert auth.dictionary_file == str(path) and auth.acl == robot_acl("arm1", ["bridge"], ["monitor"], ["operator"])
    acl = auth.acl
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    monitor = next(p for p in acl["policies"] if p["subjects"] == ["monitor"])
    for rid in monitor["rules"]:  # the monitor role never publishes or reconfigures
        assert "put" not in rules[rid]["messages"]
        assert not {"exsce/gen3/arm1/command", "exsce/gen3/arm1/config"} & set(rules[rid]["key_exprs"])


def test_slcan_write_to_a_full_pty_is_bounded(tmp_path):
    """Nobody reads the pty: writes give up after the write timeout (counted) instead of blocking."""
    import time

    bus = SlcanFdBus(pty_link=str(tmp_path / "tty"), write_timeout=0.02)
    try:
        assert oct(os.stat(bus.slave_path).st_mode & 0o777) == "0o600"
        frames = [(0x210, bytes(64))] * 3
        t0 = time.monotonic()
        for _ in range(400):  # ~160 kB, far more than a pty buffers
            bus.send_frames(frames)
        assert time.monotonic() - t0 < 5.0
        assert bus.tx_dropped > 0
    finally:
        bus.shutdown()


def test_slcan_pty_link_replaced_only_when_dangling(tmp_path):
    import can

    link = tmp_path / "tty"
    os.symlink("/dev/pts/no-such-pty-9999", link)  # left by a killed bridge
    a = SlcanFdBus(pty_link=str(link))
    try:
        assert os.readlink(link) == a.slave_path
        with pytest.raises(can.CanInitializationError, match="another bridge"):
            SlcanFdBus(pty_link=str(link))  # a live link is never stolen
    finally:
        a.shutdown()
    assert not os.path.lexists(link)


class _FakeBus:
    """Just enough of a raw-frame bus for the Bridge constructor (no I/O)."""

    def send_frames(self, frames):
        pass

    def recv_frame(self, timeout=None):
        return None


class _Pub:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)


class _Session:
    def __init__(self) -> None:
        self.pub = _Pub()

    def declare_publisher(self, key, express=False):
        return self.pub

    def declare_subscriber(self, key, cb):
        return None

    def declare_queryable(self, key, cb):
        return None


def test_bridge_rejects_commands_out_of_sequence():
    from exsce.hil.bridge import Bridge

    session = _Session()
    bridge = Bridge(_FakeBus(), session, "mock")  # type: ignore[arg-type]

    def send(fid: int) -> None:
        t, a = Command(fid).encode()
        bridge._on_command_frame(wire.ID_CMD_TORQUE, t)
        bridge._on_command_frame(wire.ID_CMD_AUX, a)

    for fid in (65534, 65535, 65535, 0, 1):  # the first sets the sequence; a retransmission; the wrap
        send(fid)
    assert len(session.pub.sent) == 5 and bridge.counters.rejected_sequence == 0
    for fid in (7, 1000, 0, 3):  # injected: neither the last id nor the next one
        send(fid)
    assert len(session.pub.sent) == 5 and bridge.counters.rejected_sequence == 4
    send(2)
    assert len(session.pub.sent) == 6
    # a configuration request (a controller starting) resets the expectation
    bridge.session = type("S", (), {"get": lambda self, *a, **k: []})()  # no robot answers
    bridge.config_timeout = 0.0
    bridge._config(ConfigFrame(1, wire.OP_PING).encode(wire.ID_CFG_REQ))
    send(500)
    assert len(session.pub.sent) == 7 and bridge.counters.rejected_sequence == 4
    bridge.close()


# -- exsce-hil command line (issue 8, items 6 and 7) -----------------------------------------


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["up", "--q0", "1,2"], "argument --q0: expected 7 comma-separated numbers, got 2"),
        (["up", "--port", "70000"], "argument --port: expected a TCP port 1..65535"),
        (["up", "--robot-id", "a/b"], "argument --robot-id: robot id 'a/b'"),
        (["up", "--ready-timeout", "0"], "argument --ready-timeout: expected a positive number"),
        (["up", "--watchdog-ms", "soon"], "argument --watchdog-ms: expected milliseconds"),
        (["up", "--auth-file", "x", "--no-auth"], "not allowed with argument"),
        (["mock", "--fault", "explode=1"], "argument --fault: expected NAME=N with NAME one of"),
        (["mock", "--watchdog-ms", "-5"], "argument --watchdog-ms: expected 0..600000 ms"),
        (["bridge", "--config-timeout", "-1"], "argument --config-timeout: expected a positive number"),
        (["bridge", "--drop-feedback-every", "-3"], "argument --drop-feedback-every: expected a whole number >= 0"),
        (["bridge", "--stale-feedback-every", "x"], "argument --stale-feedback-every: expected a whole number >= 0"),
        (["bridge", "--wait-robot", "-1"], "argument --wait-robot: expected seconds >= 0, got '-1'"),
        (["bridge", "--wait-robot", "nan"], "argument --wait-robot: expected seconds >= 0, got 'nan'"),
        (["bridge", "--can", "usb"], "argument --can: invalid choice: 'usb'"),
        (["mock", "--dt", "0"], "argument --dt: expected a positive number"),
        (["mock", "--q0", "1,2,3,4,5,6,x"], "argument --q0: expected 7 comma-separated numbers"),
        (["mock", "--fault", "silent-after=-2"], "argument --fault: silent-after: N must be >= 0, got -2"),
        (["mock", "--fault", "refuse-torque-mode-after"], "argument --fault: expected NAME=N"),
        (
            ["up", "--fault", "wrong-command-id-after=soon"],
            "argument --fault: wrong-command-id-after: N must be a whole",
        ),
    ],
)
def test_hil_cli_errors_name_their_own_command(argv, needle, capsys):
    from exsce.hil.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert needle in err
    assert f"usage: exsce-hil {argv[0]}" in err and err.count("usage:") == 1
    assert "Traceback" not in err


def test_hil_cli_help_for_every_option_and_version(capsys):
    import argparse

    from exsce.hil.cli import _parser, main

    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in [("", parser), *sub.choices.items()]:
        for action in p._actions:
            assert action.help and action.help != argparse.SUPPRESS, f"exsce-hil {name} {action.option_strings}"
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    from importlib.metadata import version

    assert capsys.readouterr().out.strip() == f"exsce-hil {version('exsce')}"
    with pytest.raises(SystemExit):
        main(["mock", "--help"])
    out = capsys.readouterr().out
    assert "robot-side watchdog" in out and "--watchdog-ms" in out and "major-fault-after=N" in out
    flat = " ".join(out.replace("-\n", "-").split()).replace("- ", "-")  # argparse wraps at hyphens
    for name in ("nonfinite-feedback-after=N", "wrong-command-id-after=N", "refuse-torque-mode-after=N"):
        assert name in flat


def test_up_refuses_a_bad_credentials_file(tmp_path, capsys):
    from exsce.hil.cli import main

    creds = tmp_path / "users"
    creds.write_text("bridge:x\n")
    os.chmod(creds, 0o600)
    assert main(["up", "--auth-file", str(creds), "--port", "1"]) == 2
    assert "no user 'monitor'" in capsys.readouterr().err
    os.chmod(creds, 0o640)
    assert main(["up", "--auth-file", str(creds), "--port", "1"]) == 2
    assert "readable by others" in capsys.readouterr().err
