"""A mock Kinova Gen3 in lock-step with the command frames it receives.

:class:`MockGen3` is the robot logic, free of any transport: one dynamics step of ``dt``
per new command frame id (a repeated frame id is answered from the cache without stepping,
so retransmissions keep the run deterministic and independent of wall-clock time), actuator
torque limits, Kortex servoing and control modes, status and fault flags, positions wrapped
to [0, 360) degrees on the wire. :func:`serve` puts it behind zenoh.

The physics is the generated forward dynamics (ABA) of the model, called through the
Python bindings (:func:`exsce.compile`, built once per model and cached): see
:class:`ArmDynamics`; with ``--world W`` it is the world in MuJoCo instead (its mount, floor
plan, objects and doors: :mod:`exsce.hil.world_dynamics`), and the state query adds ``world``.
Actuators not in torque mode (or faulted, or told to ignore the command) are held: their
joints are locked and the others move with the constrained dynamics. With
``gravity_compensated`` the actuators add the model's gravity torques (the generated gravity
solver; in a world, MuJoCo's) to the command (a stand-in for a controller's gravity
compensation until the generated one is linked); the torque feedback then reports the
commanded share only.

Robot-side watchdog: like a real arm, the mock stops when cyclic commands stop. While it is
in low-level servoing with actuators in torque mode, a gap of more than ``watchdog_s``
(wall-clock) without a cyclic command or configuration request trips it: the torques drop
to zero, the joints brake (velocity zero, held), and every actuator in torque mode reports
a major fault (``FAULT_CYCLIC_TIMEOUT`` in fault bank A) until the faults are cleared.

Fault injection (:data:`FAULTS`, ``exsce-hil mock --fault NAME=N``): scripted robot-side
events after N stepped command frames, for tests of the controller's reactions.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from exsce.hil import wire
from exsce.hil.lifetime import say, stop_on_signals, stop_on_stdin_eof
from exsce.hil.wire import Command, ConfigFrame, Feedback, FrameError, WireMismatch
from exsce.model.index import RobotModel

if TYPE_CHECKING:
    from exsce.bindings import SolverLibrary
    from exsce.hil.mock_gripper import MockGripper
    from exsce.hil.zconf import Auth

#: A pose away from singularities and from the position wrap of most joints (rad); joint 1
#: sits just below 360° on the wire to exercise the wrap.
DEFAULT_Q0 = (-0.1, 0.26, 3.0, -2.27, 0.1, 0.96, 1.57)
#: Actuator hard speed limits of the Gen3 user guide (150 °/s large, 250 °/s small), rad/s.
DEFAULT_HARD_SPEED = (2.618, 2.618, 2.618, 2.618, 4.363, 4.363, 4.363)
_BASE_STATUS = wire.ST_MOTOR_INDEXED | wire.ST_CALIBRATED_TORQUE | wire.ST_CALIBRATED_ZERO | wire.ST_STABILIZED
#: fault bank A bit of an actuator stopped by the robot-side watchdog (no cyclic command)
FAULT_CYCLIC_TIMEOUT = 0x4
#: fault bank A bit of an injected major fault (``--fault major-fault-after=N``)
FAULT_INJECTED = 0x8
DEFAULT_WATCHDOG_S = 0.1


def _leave_torque_mode(mock: MockGen3) -> None:
    mock.servoing = wire.SERVOING_SINGLE_LEVEL
    mock.control = [wire.CONTROL_POSITION] * wire.NJ


def _major_fault(mock: MockGen3) -> None:
    mock.faults = [f | FAULT_INJECTED for f in mock.faults]


def _go_silent(mock: MockGen3) -> None:
    mock.silent = True


def _nonfinite_feedback(mock: MockGen3) -> None:
    mock.feedback_fault = "nonfinite"


def _wrong_command_id(mock: MockGen3) -> None:
    mock.feedback_fault = "command-id"


def _refuse_torque_mode(mock: MockGen3) -> None:
    mock.refuse_torque_mode = True


#: name → (help text, action on the mock); each is applied once, after N stepped frames
FAULTS: dict[str, tuple[str, Callable[[MockGen3], None]]] = {
    "leave-torque-mode-after": (
        "switch to single-level servoing, actuators back to position mode",
        _leave_torque_mode,
    ),
    "major-fault-after": ("every actuator reports a major fault", _major_fault),
    "silent-after": ("stop answering command frames (no feedback)", _go_silent),
    "nonfinite-feedback-after": (
        "report NaN for joint 4's velocity and +Inf for joint 2's position in every feedback",
        _nonfinite_feedback,
    ),
    "wrong-command-id-after": (
        "echo command id F+1 instead of F for actuator 5 in every feedback",
        _wrong_command_id,
    ),
    "refuse-torque-mode-after": (
        "reject SetControlMode(TORQUE) for actuator 7 (actuators 1-6 still switch); N=0: already at start",
        _refuse_torque_mode,
    ),
}


def parse_fault(text: str) -> tuple[str, int]:
    """``NAME=N`` → (name, N); ValueError with the known names otherwise."""
    name, sep, value = text.partition("=")
    if not sep or name not in FAULTS:
        raise ValueError(f"expected NAME=N with NAME one of {', '.join(FAULTS)}, got {text!r}")
    try:
        n = int(value)
    except ValueError:
        raise ValueError(f"{name}: N must be a whole number of cycles, got {value!r}") from None
    if n < 0:
        raise ValueError(f"{name}: N must be >= 0, got {n}")
    return name, n


class ArmDynamics:
    """The arm's physics from the generated solvers: ABA (forward dynamics) and gravity torques.

    Locked joints are held by constraint torques: with the probes ``a_j = ABA(tau + e_j) −
    ABA(tau)`` (the columns ``M⁻¹ e_j`` of the inverse mass matrix, one batch call of
    ``1 + #locked`` states), the torques ``λ`` that zero the locked joints' accelerations solve
    ``(M⁻¹)_LL λ = −ABA(tau)_L``, and ``qdd = ABA(tau) + M⁻¹_{·L} λ`` is the motion of the
    free joints under that constraint (what the reduced model's forward dynamics gives).
    """

    SOLVERS = ("aba", "gravity")

    def __init__(self, model: RobotModel, library: SolverLibrary | None = None) -> None:
        if library is None:
            from exsce.bindings import compile

            library = compile(model, self.SOLVERS)
        self.lib = library
        self.n = model.dof

    def forward(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        locked: np.ndarray | None = None,
        gravity: bool = True,
    ) -> np.ndarray:
        """Joint accelerations for ``tau``; ``locked`` joints (velocity taken as zero) do not move.

        ``gravity=False``: as if the actuators added the gravity torques exactly.
        """
        q = np.asarray(q, dtype=float)
        qd = np.array(qd, dtype=float)
        tau = np.array(tau, dtype=float)
        held = np.zeros(self.n, dtype=bool) if locked is None else np.asarray(locked, dtype=bool)
        if held.all():
            return np.zeros(self.n)
        qd[held] = 0.0
        if not gravity:
            tau += self.lib.gravity(q)
        idx = np.flatnonzero(held)
        if idx.size == 0:
            return self.lib.aba(q, qd, tau)
        probes = np.tile(tau, (idx.size + 1, 1))
        probes[np.arange(1, idx.size + 1), idx] += 1.0
        acc = self.lib.aba(q, qd, probes)
        free_acc, cols = acc[0], acc[1:] - acc[0]  # cols[k] = M⁻¹ e_idx[k] (M⁻¹ is symmetric)
        lam = np.linalg.solve(cols[:, idx], -free_acc[idx])
        qdd = free_acc + lam @ cols
        qdd[held] = 0.0
        return qdd

    def step(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        dt: float,
        locked: np.ndarray | None = None,
        gravity: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One semi-implicit Euler step: ``qd += dt·qdd; q += dt·qd`` (locked joints stay put)."""
        qdd = self.forward(q, qd, tau, locked, gravity)
        qd_new = np.asarray(qd, dtype=float) + dt * qdd
        if locked is not None:
            qd_new[np.asarray(locked, dtype=bool)] = 0.0
        return np.asarray(q, dtype=float) + dt * qd_new, qd_new


class Dynamics(Protocol):
    """The mock's physics: :class:`ArmDynamics`, or a world in MuJoCo (:class:`exsce.hil.world_dynamics.WorldDynamics`,
    which also steps while every joint is locked: its ``world_steps``, and reports ``world_state()``)."""

    def step(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        dt: float,
        locked: np.ndarray | None = None,
        gravity: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class MockCounters:
    steps: int = 0
    duplicates: int = 0
    gaps: int = 0
    corrupted: int = 0
    clamped: int = 0
    wrong_mode: int = 0
    config_requests: int = 0
    first_frame_id: int | None = None
    last_frame_id: int | None = None
    frame_ids_stepped: set[int] = field(default_factory=set)
    repeated_steps: int = 0  # a frame id stepped again after other frames (should stay 0)
    watchdog_trips: int = 0
    ignored_silent: int = 0
    wire_mismatch: int = 0  # frames of the other wire format (exsce.hil.wire.WIRE_FORMATS)
    gripper_commands: int = 0  # gripper command frames applied
    gripper_refused: int = 0  # ... refused by the gripper stage (out of its bounds)
    gripper_corrupted: int = 0
    gripper_ignored: int = 0  # ... without a gripper to drive (no --world with one)


class MockGen3:
    """The lock-step robot logic (see the module docstring)."""

    def __init__(
        self,
        model: RobotModel,
        dt: float = 1e-3,
        q0: Sequence[float] | None = None,
        gravity_compensated: bool = False,
        following_error_deg: float = 5.0,
        hard_speed: Sequence[float] = DEFAULT_HARD_SPEED,
        torque_limits: Sequence[float] | None = None,
        watchdog_s: float = DEFAULT_WATCHDOG_S,
        faults: Sequence[tuple[str, int]] = (),
        clock: Callable[[], float] = time.monotonic,
        wire_format: str = "float64",
        dynamics: Dynamics | None = None,
    ) -> None:
        if model.dof != wire.NJ:
            raise ValueError(f"the mock Gen3 needs a 7-joint model, {model.name} has {model.dof}")
        self.wire_version = wire.wire_version(wire_format)  # see exsce.hil.wire: float64 or float32 fields
        self.dyn = dynamics if dynamics is not None else ArmDynamics(model)
        self.dt = float(dt)
        self.q = np.array(q0 if q0 is not None else DEFAULT_Q0, dtype=float)
        self.qd = np.zeros(wire.NJ)
        self.tau = np.zeros(wire.NJ)
        self.gravity_compensated = gravity_compensated
        self.following_error_deg = following_error_deg
        self.hard_speed = np.asarray(hard_speed, dtype=float)
        if torque_limits is None:
            torque_limits = [
                j.limits.effort if j.limits.effort is not None else (39.0 if i < 4 else 9.0)
                for i, j in enumerate(model.movable_joints())
            ]
        self.torque_limits = np.asarray(torque_limits, dtype=float)
        self.servoing = wire.SERVOING_SINGLE_LEVEL
        self.control = [wire.CONTROL_POSITION] * wire.NJ
        self.faults = [0] * wire.NJ
        self.counters = MockCounters()
        self._cache: tuple[int, bytes] | None = None
        self.lock = threading.Lock()
        self.watchdog_s = float(watchdog_s)
        self.clock = clock
        self.last_activity = clock()
        self.watchdog_tripped = False
        self.watchdog_gap_s: float | None = None
        self.silent = False
        self.feedback_fault: str | None = None  # "nonfinite" or "command-id" (fault injection)
        self.refuse_torque_mode = False
        for name, _ in faults:
            if name not in FAULTS:
                raise ValueError(f"unknown mock fault {name!r}")
        self.pending_faults = sorted(faults, key=lambda f: f[1])
        self.gripper_error = ""  # why the last refused gripper command was refused
        self.applied_faults: list[str] = []

    # -- robot-side watchdog -------------------------------------------------------------
    def watchdog_armed(self) -> bool:
        """Armed while in low-level servoing with at least one actuator in torque mode."""
        return (
            self.watchdog_s > 0
            and self.servoing == wire.SERVOING_LOW_LEVEL
            and any(m == wire.CONTROL_TORQUE for m in self.control)
        )

    def check_watchdog(self) -> bool:
        """Trip the watchdog if cyclic commands stopped for longer than ``watchdog_s``; True on a trip."""
        gap = self.clock() - self.last_activity
        if not self.watchdog_armed() or gap <= self.watchdog_s:
            return False
        tripped = False
        for j in range(wire.NJ):
            if self.control[j] == wire.CONTROL_TORQUE and not self.faults[j] & FAULT_CYCLIC_TIMEOUT:
                self.faults[j] |= FAULT_CYCLIC_TIMEOUT
                tripped = True
        if tripped:
            self.tau = np.zeros(wire.NJ)
            self.qd = np.zeros(wire.NJ)
            self.watchdog_tripped = True
            self.watchdog_gap_s = gap
            self.counters.watchdog_trips += 1
        return tripped

    def _apply_faults(self) -> None:
        steps = self.counters.steps
        while self.pending_faults and self.pending_faults[0][1] <= steps:
            name, _ = self.pending_faults.pop(0)
            FAULTS[name][1](self)
            self.applied_faults.append(name)

    # -- cyclic --------------------------------------------------------------------------
    def handle_command(self, payload: bytes) -> bytes | None:
        """The feedback payload (192 bytes) for a command payload (128 bytes), or None if corrupt."""
        c = self.counters
        if self.silent:
            c.ignored_silent += 1
            return None
        try:
            if len(payload) != wire.COMMAND_PAYLOAD:
                raise FrameError("command payload of wrong size")
            cmd = Command.decode(payload[:64], payload[64:], self.wire_version)
        except WireMismatch:
            c.wire_mismatch += 1
            return None
        except FrameError:
            c.corrupted += 1
            return None
        self.last_activity = self.clock()
        self._apply_faults()
        if self.silent:
            c.ignored_silent += 1
            return None
        if self._cache is not None and self._cache[0] == cmd.frame_id:
            c.duplicates += 1
            return self._cache[1]
        if c.last_frame_id is not None and cmd.frame_id != (c.last_frame_id + 1) & 0xFFFF:
            c.gaps += 1
        if cmd.frame_id in c.frame_ids_stepped:
            c.repeated_steps += 1
        c.frame_ids_stepped.add(cmd.frame_id)
        if c.first_frame_id is None:
            c.first_frame_id = cmd.frame_id
        c.last_frame_id = cmd.frame_id
        fb = self._step(cmd)
        out = b"".join(fb.encode(self.wire_version))
        self._cache = (cmd.frame_id, out)
        c.steps += 1
        log_step = getattr(self.dyn, "log_step", None)
        if log_step is not None:
            log_step(c.steps, cmd.frame_id)
        return out

    def _active(self, j: int, flags: int) -> bool:
        return (
            self.servoing == wire.SERVOING_LOW_LEVEL
            and self.control[j] == wire.CONTROL_TORQUE
            and not self.faults[j]
            and not flags & wire.CMD_IGNORE
        )

    def _step(self, cmd: Command) -> Feedback:
        n = wire.NJ
        locked = np.ones(n, dtype=bool)
        tau = np.zeros(n)
        if self.servoing != wire.SERVOING_LOW_LEVEL:
            self.counters.wrong_mode += 1
        for j in range(n):
            if not self._active(j, cmd.flags[j]):
                continue
            if self.following_error_deg > 0:
                diff = abs((cmd.position[j] - wire.wrap_deg(self.q[j]) + 180.0) % 360.0 - 180.0)
                if not math.isfinite(cmd.position[j]) or diff > self.following_error_deg:
                    self.faults[j] |= wire.FAULT_FOLLOWING_ERROR
                    continue
            t = cmd.torque[j]
            if not math.isfinite(t):
                self.faults[j] |= wire.FAULT_FOLLOWING_ERROR
                continue
            if abs(t) > self.torque_limits[j]:
                t = math.copysign(self.torque_limits[j], t)
                self.counters.clamped += 1
            tau[j] = t
            locked[j] = False
        if locked.all() and not getattr(self.dyn, "world_steps", False):
            self.qd[:] = 0.0
        else:
            # gravity-compensated actuators add exactly the model's gravity torques: the same
            # as integrating without gravity (one RNEA pass less per step)
            self.q, self.qd = self.dyn.step(self.q, self.qd, tau, self.dt, locked, gravity=not self.gravity_compensated)
        for j in range(n):
            if abs(self.qd[j]) > self.hard_speed[j]:
                self.faults[j] |= wire.FAULT_OVER_SPEED
        self.tau = tau
        base = _BASE_STATUS | (wire.ST_SERVOING if self.servoing == wire.SERVOING_LOW_LEVEL else 0)
        status = [base | (wire.ST_MAJOR_FAULT | wire.ST_BRAKING if f else 0) for f in self.faults]
        mask = sum(1 << j for j in range(n) if self.control[j] == wire.CONTROL_TORQUE)
        position = [wire.wrap_deg(x) for x in self.q.tolist()]
        velocity = [math.degrees(x) for x in self.qd.tolist()]
        command_id = list(cmd.command_id)
        if self.feedback_fault == "nonfinite":
            position[1], velocity[3] = math.inf, math.nan
        elif self.feedback_fault == "command-id":
            command_id[4] = (command_id[4] + 1) & 0xFFFF
        return Feedback(
            frame_id=cmd.frame_id,
            position=position,
            velocity=velocity,
            torque=tau.tolist(),
            command_id=command_id,
            status_flags=status,
            fault_bank_a=list(self.faults),
            servoing_mode=self.servoing,
            torque_mode_mask=mask,
        )

    # -- gripper channel ---------------------------------------------------------------------
    @property
    def gripper(self) -> MockGripper | None:
        """The world's gripper the mock drives (``--world`` with a parallel-jaw tool), or None."""
        return getattr(self.dyn, "gripper", None)

    def handle_gripper(self, payload: bytes) -> None:
        """A gripper command frame (0x112): applied from the next step (the command in force stays when
        it is refused or has no ``GRIP_CMD_ENABLE``)."""
        c = self.counters
        try:
            frame = wire.GripperFrame.decode(wire.ID_CMD_GRIPPER, payload)
        except FrameError:
            c.gripper_corrupted += 1
            return
        g = self.gripper
        if g is None:
            c.gripper_ignored += 1
            return
        if not frame.flags & wire.GRIP_CMD_ENABLE:
            return
        why = g.take(frame)
        if why:
            c.gripper_refused += 1
            self.gripper_error = why
        else:
            c.gripper_commands += 1

    def gripper_feedback(self) -> bytes | None:
        """The gripper feedback frame (0x213) of the last stepped frame id, or None without a gripper."""
        g, fid = self.gripper, self.counters.last_frame_id
        if g is None or fid is None:
            return None
        return g.feedback(fid).encode(wire.ID_FB_GRIPPER)

    # -- configuration ---------------------------------------------------------------------
    def handle_config(self, payload: bytes) -> bytes | None:
        """The reply frame (16 bytes) to a configuration request frame, or None if corrupt."""
        try:
            req = ConfigFrame.decode(wire.ID_CFG_REQ, payload)
        except FrameError:
            self.counters.corrupted += 1
            return None
        self.last_activity = self.clock()
        self._apply_faults()
        self.counters.config_requests += 1
        flush = getattr(self.dyn, "flush_log", None)
        if flush is not None:  # a controller starts or stops: its reader finds every row stepped so far
            flush()
        res = wire.RES_OK
        if req.version != self.wire_version:
            self.counters.wire_mismatch += 1
            res = wire.RES_WIRE_MISMATCH
        elif req.op == wire.OP_PING:
            pass
        elif req.op == wire.OP_SET_SERVOING_MODE:
            if req.value not in (wire.SERVOING_SINGLE_LEVEL, wire.SERVOING_LOW_LEVEL):
                res = wire.RES_REJECTED
            else:
                if req.value != wire.SERVOING_LOW_LEVEL:
                    self.control = [wire.CONTROL_POSITION] * wire.NJ
                self.servoing = req.value
        elif req.op == wire.OP_SET_CONTROL_MODE:
            valid = 1 <= req.device <= wire.NJ and req.value in (wire.CONTROL_POSITION, wire.CONTROL_TORQUE)
            torque = req.value == wire.CONTROL_TORQUE
            refused = torque and self.refuse_torque_mode and req.device == wire.NJ
            if not valid or refused or (torque and self.servoing != wire.SERVOING_LOW_LEVEL):
                res = wire.RES_REJECTED
            else:
                self.control[req.device - 1] = req.value
        elif req.op == wire.OP_CLEAR_FAULTS:
            self.faults = [0] * wire.NJ
            self.watchdog_tripped = False
        else:
            res = wire.RES_REJECTED
        return ConfigFrame(req.seq, req.op, req.device, req.value, res, self.wire_version).encode(wire.ID_CFG_REP)

    def state(self) -> dict[str, object]:
        """The robot state for ``…/state`` queries (SI units; q unwrapped)."""
        c = self.counters
        return {
            "q": [float(x) for x in self.q],
            "qd": [float(x) for x in self.qd],
            "tau": [float(x) for x in self.tau],
            "servoing_mode": self.servoing,
            "control_modes": list(self.control),
            "faults": list(self.faults),
            "gravity_compensated": self.gravity_compensated,
            "dt": self.dt,
            "steps": c.steps,
            "duplicates": c.duplicates,
            "gaps": c.gaps,
            "corrupted": c.corrupted,
            "clamped": c.clamped,
            "wrong_mode": c.wrong_mode,
            "config_requests": c.config_requests,
            "first_frame_id": c.first_frame_id,
            "last_frame_id": c.last_frame_id,
            "distinct_frame_ids": len(c.frame_ids_stepped),
            "repeated_steps": c.repeated_steps,
            "watchdog_ms": self.watchdog_s * 1000.0,
            "watchdog_tripped": self.watchdog_tripped,
            "watchdog_trips": c.watchdog_trips,
            "watchdog_gap_ms": None if self.watchdog_gap_s is None else self.watchdog_gap_s * 1000.0,
            "applying_torque": bool(np.any(self.tau != 0.0)),
            "applied_faults": list(self.applied_faults),
            "ignored_silent": c.ignored_silent,
            "wire": wire.WIRE_NAMES[self.wire_version],
            "wire_mismatch": c.wire_mismatch,
            "gripper_commands": c.gripper_commands,
            "gripper_refused": c.gripper_refused,
            "gripper_corrupted": c.gripper_corrupted,
            "gripper_ignored": c.gripper_ignored,
            "gripper_error": self.gripper_error,
            **({"world": world_state()} if (world_state := getattr(self.dyn, "world_state", None)) else {}),
        }


def serve(
    mock: MockGen3,
    robot_id: str,
    mode: str,
    listen: Sequence[str],
    connect: Sequence[str],
    out=sys.stdout,
    auth: Auth | None = None,
    stop_on_eof: bool = False,
) -> int:
    """Run the mock behind zenoh until SIGINT/SIGTERM (or end-of-file on stdin with
    ``stop_on_eof``); returns the exit status."""
    from exsce.hil.zconf import keys, open_session

    k = keys(robot_id)
    stop = threading.Event()
    stop_on_signals(stop)
    if stop_on_eof:
        stop_on_stdin_eof(stop)
    session = open_session(mode, listen, connect, auth=auth)
    try:
        pub = session.declare_publisher(k["feedback"], express=True)
        grip_pub = session.declare_publisher(k["gripper_feedback"], express=True)
        closing = False  # set under mock.lock: no callback publishes once undeclaring began

        def on_command(sample) -> None:
            with mock.lock:
                if closing:
                    return
                stepped = mock.counters.steps
                fb = mock.handle_command(sample.payload.to_bytes())
                if fb is not None:
                    grip = mock.gripper_feedback() if mock.counters.steps != stepped else None
                    if grip is not None:  # first: the controller has it when it reads the cycle's feedback
                        grip_pub.put(grip)
                    pub.put(fb)

        def on_gripper(sample) -> None:
            with mock.lock:
                if not closing:
                    mock.handle_gripper(sample.payload.to_bytes())

        def on_config(query) -> None:
            body = query.payload.to_bytes() if query.payload is not None else b""
            with mock.lock:
                rep = mock.handle_config(body)
            if rep is not None:
                query.reply(query.key_expr, rep)

        def on_state(query) -> None:
            with mock.lock:
                text = json.dumps(mock.state())
            query.reply(query.key_expr, text.encode())

        sub = session.declare_subscriber(k["command"], on_command)
        grip_sub = session.declare_subscriber(k["gripper_command"], on_gripper)
        q_cfg = session.declare_queryable(k["config"], on_config)
        q_state = session.declare_queryable(k["state"], on_state)
        where = ", ".join([*(f"listen {e}" for e in listen), *(f"connect {e}" for e in connect)])
        say(out, f"exsce-hil mock: ready robot={robot_id} key={k['command'].rsplit('/', 1)[0]} {where}")
        tick = min(0.2, mock.watchdog_s / 10) if mock.watchdog_s > 0 else 0.2
        while not stop.wait(tick):
            with mock.lock:
                if mock.check_watchdog():
                    say(
                        out,
                        f"exsce-hil mock: watchdog: no cyclic command for {(mock.watchdog_gap_s or 0.0) * 1000:.0f} ms;"
                        " torque off, brakes on, actuators faulted",
                    )
        with mock.lock:
            closing = True
        for entity in (grip_sub, sub, q_cfg, q_state, grip_pub, pub):
            entity.undeclare()
    finally:
        session.close()
    with mock.lock:
        close = getattr(mock.dyn, "close_log", None)
        if close is not None:
            close()
        say(out, "exsce-hil mock: stopped " + json.dumps(mock.state()))
    return 0
