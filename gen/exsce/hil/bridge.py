"""The HIL bridge: CAN FD frames (python-can) on one side, zenoh on the other.

Controller → robot: the two command frames of a cycle (0x110, 0x111) are checked (CRC),
paired by frame id and published as one zenoh sample on ``…/command``. Configuration
requests (0x120) become zenoh queries on ``…/config``; the reply (or a ``NO_ROBOT`` reply
when nobody answers in time) goes back as 0x220.
Robot → controller: each ``…/feedback`` sample is split into its three frames (0x210,
0x211, 0x212) and written to the bus in one go. Frames of either wire format (float64 or
float32, :mod:`exsce.hil.wire`) are relayed as they are: the robot side checks the format.
Operator → controller: each ``…/setpoint`` sample (a joint-space target, JSON, see
:mod:`exsce.hil.setpoint`; zenoh's ACL on the robot side admits only the operator role's) is
checked (layout, finite values, ``seq`` above the last accepted and at most
:data:`~exsce.hil.setpoint.MAX_SEQ_AHEAD` above it or the wall clock) and forwarded as one frame
0x230 (:class:`exsce.hil.wire.SetpointFrame`, numbered from 1 within this bridge run's
random ``epoch``); a rejected sample is counted (``setpoints_rejected`` with the reason in
``last_setpoint_error``, ``setpoints_stale``) and never forwarded.

Sequence check: the bridge relays the cyclic commands of one controller in lock-step. After a
command of frame id F it accepts only F again (a retransmission) or F+1 (mod 65536); any
other command frame id is rejected and counted (``rejected_sequence``), so frames another
process writes into the pty with a wrong id never reach the robot. The expectation is (re)set
by the first command after start and after every configuration request (a controller
configures the robot before its first command).

Gripper channel (the Gen3's interconnect, :class:`exsce.hil.wire.GripperFrame`): a command frame
0x112 (checked, in sequence as a cycle's command frames: the controller sends it first, with the
cycle's frame id) is published as it is on ``…/gripper/command``; each ``…/gripper/feedback`` sample is
written to the bus as frame 0x213. Counted in ``gripper_*``.

For tests the bridge can inject faults into the traffic it relays (drop, corrupt or
duplicate feedback, replay an older cycle's feedback; drop commands), every Nth cycle.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Protocol, cast

import can

from exsce.errors import UsageError
from exsce.hil import setpoint, wire
from exsce.hil.lifetime import say, stop_on_signals, stop_on_stdin_eof
from exsce.hil.wire import FrameError

if TYPE_CHECKING:
    import zenoh

    from exsce.hil.zconf import Auth


class _RawFrameBus(Protocol):
    """The raw frame API of :class:`exsce.hil.slcan.SlcanFdBus` (no Message objects)."""

    def send_frames(self, frames: list[tuple[int, bytes]]) -> None: ...

    def recv_frame(self, timeout: float | None = None) -> tuple[int, bytes, bool, bool] | None: ...


@dataclass
class Faults:
    """Fault injection: every Nth feedback sample / command pair (0 = never)."""

    drop_feedback_every: int = 0
    corrupt_feedback_every: int = 0
    duplicate_feedback_every: int = 0
    drop_command_every: int = 0
    stale_feedback_every: int = 0  # replay an older cycle's feedback before the current one


@dataclass
class BridgeCounters:
    commands_in: int = 0
    commands_out: int = 0
    incomplete_commands: int = 0
    corrupted_in: int = 0
    foreign_in: int = 0
    bad_lines: int = 0
    config_requests: int = 0
    config_no_robot: int = 0
    feedback_in: int = 0
    feedback_out: int = 0
    feedback_bad_size: int = 0
    injected_drop_feedback: int = 0
    injected_corrupt_feedback: int = 0
    injected_duplicate_feedback: int = 0
    injected_drop_command: int = 0
    injected_stale_feedback: int = 0
    rejected_sequence: int = 0
    tx_dropped: int = 0
    last_command_frame_id: int | None = None
    last_command_torque: list[float] | None = None
    setpoints_in: int = 0
    setpoints_out: int = 0
    setpoints_rejected: int = 0  # not the documented layout, or seq too far ahead (reason: last_setpoint_error)
    setpoints_stale: int = 0  # seq not above the last accepted one (replayed, reordered, duplicated)
    last_setpoint_seq: int | None = None  # the publisher's seq of the last forwarded set-point
    last_setpoint_error: str | None = None
    setpoint_epoch: int = 0
    gripper_in: int = 0  # gripper command frames relayed
    gripper_rejected: int = 0  # ... refused (bad frame, or out of the command sequence)
    gripper_feedback_in: int = 0
    gripper_feedback_out: int = 0


def open_bus(kind: str, device: str | None, pty_link: str | None) -> can.BusABC:
    """The CAN side: ``slcan`` (a device path, or a pty the bridge creates) or ``socketcan``."""
    try:
        if kind == "slcan":
            from exsce.hil.slcan import SlcanFdBus

            if not device and not pty_link:
                raise UsageError("slcan: give --device PATH (serial device / pty slave) or --pty-link PATH")
            return SlcanFdBus(channel=device, pty_link=pty_link)
        if kind == "socketcan":
            if not device:
                raise UsageError("socketcan: give --device IFNAME")
            return can.Bus(interface="socketcan", channel=device, fd=True)
    except (can.CanError, OSError) as exc:
        raise UsageError(f"CAN {kind} {device or pty_link}: {exc}") from exc
    raise UsageError(f"unknown CAN interface {kind!r} (slcan or socketcan)")


class Bridge:
    """Relay between a python-can bus and a zenoh session (see the module docstring)."""

    def __init__(
        self,
        bus: can.BusABC,
        session: zenoh.Session,
        robot_id: str,
        faults: Faults | None = None,
        config_timeout: float = 0.5,
        device: str | None = None,
        clock_us: Callable[[], int] = lambda: time.time_ns() // 1000,
    ) -> None:
        from exsce.hil.zconf import keys

        self.bus = bus
        self.session = session
        self.keys = keys(robot_id)
        self.faults = faults or Faults()
        self.config_timeout = config_timeout
        self.device = device
        self.clock_us = clock_us  # the wall clock a set-point's seq may run ahead of (setpoint.seq_ahead_problem)
        self.counters = BridgeCounters()
        self.stop = threading.Event()
        self._tx_lock = threading.Lock()
        self._pending: dict[int, tuple[int, bytes]] = {}
        self._last_command: tuple[bytes, bytes] | None = None
        self._history: list[list[tuple[int, bytes]]] = []
        self._expect: int | None = None  # frame id of the last accepted command; None: any
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="cfg")
        self._raw = hasattr(bus, "send_frames")
        self._raw_bus = cast(_RawFrameBus, bus) if self._raw else None
        self._pub = session.declare_publisher(self.keys["command"], express=True)
        self._sub = session.declare_subscriber(self.keys["feedback"], self._on_feedback)
        self._stats_q = session.declare_queryable(self.keys["bridge_stats"], self._on_stats)
        self._sp_lock = threading.Lock()
        self.counters.setpoint_epoch = secrets.randbelow(0xFFFF) + 1
        self._sp_frames = 0  # set-point frames forwarded (their seq, mod 65536)
        self._sp = session.declare_subscriber(self.keys["setpoint"], self._on_setpoint)
        self._grip_pub = session.declare_publisher(self.keys["gripper_command"], express=True)
        self._grip_sub = session.declare_subscriber(self.keys["gripper_feedback"], self._on_gripper_feedback)

    # -- robot → controller ----------------------------------------------------------------
    def _send(self, frames: list[tuple[int, bytes]]) -> None:
        with self._tx_lock:
            if self._raw_bus is not None:
                self._raw_bus.send_frames(frames)
            else:
                for can_id, data in frames:
                    self.bus.send(
                        can.Message(
                            arbitration_id=can_id, data=data, is_fd=True, bitrate_switch=True, is_extended_id=False
                        )
                    )

    def _on_feedback(self, sample) -> None:
        c = self.counters
        payload = sample.payload.to_bytes()
        if len(payload) != wire.FEEDBACK_PAYLOAD:
            c.feedback_bad_size += 1
            return
        c.feedback_in += 1
        n = c.feedback_in
        f = self.faults
        frames = [
            (wire.ID_FB_POS, payload[0:64]),
            (wire.ID_FB_VT, payload[64:128]),
            (wire.ID_FB_STATUS, payload[128:192]),
        ]
        history = self._history
        history.append(list(frames))
        if len(history) > 3:
            del history[0]
        if f.stale_feedback_every and n % f.stale_feedback_every == 0 and len(history) == 3:
            c.injected_stale_feedback += 1
            frames = history[0] + frames
        if f.drop_feedback_every and n % f.drop_feedback_every == 0:
            c.injected_drop_feedback += 1
            return
        if f.corrupt_feedback_every and n % f.corrupt_feedback_every == 0:
            c.injected_corrupt_feedback += 1
            bad = bytearray(frames[0][1])
            bad[10] ^= 0x5A
            frames[0] = (wire.ID_FB_POS, bytes(bad))
        if f.duplicate_feedback_every and n % f.duplicate_feedback_every == 0:
            c.injected_duplicate_feedback += 1
            frames = frames + frames
        try:
            self._send(frames)
            c.feedback_out += 1
        except can.CanError:
            pass  # the controller side is gone; the main loop notices

    def _on_gripper_feedback(self, sample) -> None:
        """A gripper feedback frame from the robot: written to the bus as 0x213 (the controller checks it)."""
        c = self.counters
        payload = sample.payload.to_bytes()
        c.gripper_feedback_in += 1
        if len(payload) != wire.GRIPPER_LEN:
            c.feedback_bad_size += 1
            return
        try:
            self._send([(wire.ID_FB_GRIPPER, payload)])
            c.gripper_feedback_out += 1
        except can.CanError:
            pass  # the controller side is gone

    def _on_setpoint(self, sample) -> None:
        """A target from ``…/setpoint``: check it and forward it as frame 0x230 (module docstring)."""
        c = self.counters
        with self._sp_lock:
            c.setpoints_in += 1
            try:
                sp = setpoint.decode(sample.payload.to_bytes())
            except setpoint.SetpointError as exc:
                c.setpoints_rejected += 1
                c.last_setpoint_error = str(exc)
                return
            if c.last_setpoint_seq is not None and sp.seq <= c.last_setpoint_seq:
                c.setpoints_stale += 1
                c.last_setpoint_error = f"seq {sp.seq} not above the last accepted {c.last_setpoint_seq}"
                return
            ahead = setpoint.seq_ahead_problem(sp.seq, c.last_setpoint_seq, self.clock_us())
            if ahead is not None:
                c.setpoints_rejected += 1
                c.last_setpoint_error = ahead
                return
            c.last_setpoint_seq = sp.seq
            self._sp_frames = (self._sp_frames + 1) & 0xFFFF or 1
            frame = wire.SetpointFrame(self._sp_frames, c.setpoint_epoch, list(sp.q)).encode()
            try:
                self._send([(wire.ID_SETPOINT, frame)])
                c.setpoints_out += 1
            except can.CanError:
                pass  # the controller side is gone

    def snapshot(self) -> dict[str, object]:
        """The counters, with the last command's torques decoded."""
        last = self._last_command
        if last is not None:
            self.counters.last_command_torque = list(wire.Command.decode(*last, version=None).torque)
        self.counters.bad_lines = getattr(self.bus, "bad_lines", 0)
        self.counters.tx_dropped = getattr(self.bus, "tx_dropped", 0)
        return asdict(self.counters)

    def _on_stats(self, query) -> None:
        query.reply(query.key_expr, json.dumps(self.snapshot()).encode())

    # -- controller → robot ----------------------------------------------------------------
    def _in_sequence(self, fid: int) -> bool:
        """Lock-step: the last accepted id again (a retransmission) or the next one. The next one is
        not held back until the robot's feedback came: the controller's zero-torque stop frame after
        a lost feedback must get through."""
        last = self._expect
        return last is None or fid in (last, (last + 1) & 0xFFFF)

    def _on_command_frame(self, can_id: int, data: bytes) -> None:
        c = self.counters
        try:
            wire.check(can_id, data, wire.CYCLIC_LEN, None)  # either wire format: the robot side checks which
        except FrameError:
            c.corrupted_in += 1
            return
        fid = wire.frame_id_of(data)
        other_id = wire.ID_CMD_AUX if can_id == wire.ID_CMD_TORQUE else wire.ID_CMD_TORQUE
        other = self._pending.get(other_id)
        if other is None or other[0] != fid:
            if other is not None:
                c.incomplete_commands += 1
                del self._pending[other_id]
            self._pending[can_id] = (fid, data)
            return
        del self._pending[other_id]
        torque = data if can_id == wire.ID_CMD_TORQUE else other[1]
        aux = other[1] if can_id == wire.ID_CMD_TORQUE else data
        if not self._in_sequence(fid):
            c.rejected_sequence += 1
            return
        self._expect = fid
        c.commands_in += 1
        if self.faults.drop_command_every and c.commands_in % self.faults.drop_command_every == 0:
            c.injected_drop_command += 1
            return
        c.last_command_frame_id = fid
        self._last_command = (torque, aux)
        self._pub.put(torque + aux)
        c.commands_out += 1

    def _on_gripper_frame(self, data: bytes) -> None:
        c = self.counters
        try:
            frame = wire.GripperFrame.decode(wire.ID_CMD_GRIPPER, data)
        except FrameError:
            c.corrupted_in += 1
            c.gripper_rejected += 1
            return
        if not self._in_sequence(frame.frame_id):
            c.rejected_sequence += 1
            c.gripper_rejected += 1
            return
        c.gripper_in += 1
        self._grip_pub.put(data)

    def _config(self, data: bytes) -> None:
        try:
            req = wire.ConfigFrame.decode(wire.ID_CFG_REQ, data)
        except FrameError:
            self.counters.corrupted_in += 1
            return
        self.counters.config_requests += 1
        self._expect = None  # a controller (re)starting: its first command sets the sequence
        reply = None
        try:
            for r in self.session.get(self.keys["config"], payload=data, timeout=self.config_timeout):
                if r.ok is not None:
                    reply = r.ok.payload.to_bytes()
                    break
        except Exception:  # zenoh errors: treat as no robot
            reply = None
        if reply is None:
            self.counters.config_no_robot += 1
            no_robot = wire.ConfigFrame(req.seq, req.op, req.device, req.value, wire.RES_NO_ROBOT, req.version)
            reply = no_robot.encode(wire.ID_CFG_REP)
        with contextlib.suppress(can.CanError):
            self._send([(wire.ID_CFG_REP, reply)])

    def run(self) -> int:
        """Relay until stopped (signal) or the controller closes the device; returns the exit status."""
        recv = self._raw_bus.recv_frame if self._raw_bus is not None else None
        hangup_since = None
        while not self.stop.is_set():
            if recv is not None:
                f = recv(0.2)
                if f is None:
                    if getattr(self.bus, "hangup", False):
                        hangup_since = hangup_since or time.monotonic()
                        if self.device and not os.path.lexists(self.device):
                            say(sys.stdout, "exsce-hil bridge: the controller closed the device")
                            return 0
                    continue
                can_id, data = f[0], f[1]
            else:
                m = self.bus.recv(0.2)
                if m is None:
                    continue
                can_id, data = m.arbitration_id, bytes(m.data)
            hangup_since = None
            if can_id in (wire.ID_CMD_TORQUE, wire.ID_CMD_AUX):
                self._on_command_frame(can_id, data)
            elif can_id == wire.ID_CMD_GRIPPER:
                self._on_gripper_frame(data)
            elif can_id == wire.ID_CFG_REQ:
                self._pool.submit(self._config, data)
            else:
                self.counters.foreign_in += 1
        return 0

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        for entity in (self._grip_sub, self._grip_pub, self._sp, self._sub, self._stats_q, self._pub):
            with contextlib.suppress(Exception):
                entity.undeclare()


def wait_for_robot(
    session: zenoh.Session, robot_id: str, timeout: float, stop: threading.Event | None = None
) -> dict | None:
    """The robot's state once it answers ``…/state``, or None after ``timeout`` seconds (or on ``stop``)."""
    from exsce.hil.zconf import keys

    key = keys(robot_id)["state"]
    deadline = time.monotonic() + timeout
    while True:
        try:
            for r in session.get(key, timeout=min(0.5, max(0.05, timeout))):
                if r.ok is not None:
                    return json.loads(r.ok.payload.to_bytes())
        except Exception:
            pass
        if time.monotonic() >= deadline or (stop is not None and stop.is_set()):
            return None
        time.sleep(0.05)


def serve(
    can_kind: str,
    device: str | None,
    pty_link: str | None,
    robot_id: str,
    mode: str,
    listen: Sequence[str],
    connect: Sequence[str],
    faults: Faults,
    wait_robot: float = 5.0,
    config_timeout: float = 0.5,
    out=sys.stdout,
    auth: Auth | None = None,
    stop_on_eof: bool = False,
) -> int:
    """Open both sides, wait for the robot, relay until SIGINT/SIGTERM (or end-of-file on stdin
    with ``stop_on_eof``). The pty link is removed on every way out but SIGKILL (a dangling
    link of a killed bridge is replaced at the next start)."""
    from exsce.hil.zconf import open_session

    stop = threading.Event()
    stop_on_signals(stop)
    if stop_on_eof:
        stop_on_stdin_eof(stop)
    bus = open_bus(can_kind, device, pty_link)
    try:
        session = open_session(mode, listen, connect, auth=auth)
    except UsageError:
        bus.shutdown()
        raise
    try:
        where = ", ".join([*(f"listen {e}" for e in listen), *(f"connect {e}" for e in connect)])
        if wait_robot > 0 and wait_for_robot(session, robot_id, wait_robot, stop) is None:
            if stop.is_set():
                return 0
            raise UsageError(f"no robot {robot_id!r} answers over zenoh ({mode}; {where}) within {wait_robot:g} s")
        bridge = Bridge(bus, session, robot_id, faults, config_timeout, device=device)
        bridge.stop = stop
        say(
            out, f"exsce-hil bridge: ready can={can_kind}:{getattr(bus, 'slave_path', device)} robot={robot_id} {where}"
        )
        try:
            status = bridge.run()
        finally:
            bridge.close()
        say(out, "exsce-hil bridge: stopped " + json.dumps(bridge.snapshot()))
        return status
    finally:
        with contextlib.suppress(Exception):
            session.close()
        with contextlib.suppress(can.CanError, OSError):
            bus.shutdown()
