"""The kinova_gen3 HIL frame layout (mirror of ``targets/kinova_gen3/exsce_gen3_wire.[ch]``).

CAN FD frames, 11-bit identifiers, little-endian fields. Each payload: byte 0 magic 0xE3,
byte 1 wire version, bytes 2–3 frame id (cyclic frames) or sequence number (configuration
frames), …, last two bytes CRC-16/CCITT-FALSE over the identifier (2 bytes LE) followed by
the payload bytes before the CRC. Kortex units on the wire: degrees in [0, 360), deg/s, N·m.

Two wire formats (:data:`WIRE_FORMATS`), told apart by the version byte of every frame:

* version 1, ``float64`` (default): the commanded torques (0x110) and the measured positions
  (0x210) are binary64;
* version 2, ``float32``: those fields are binary32, as Kortex's ActuatorCommand and
  ActuatorFeedback position, velocity and torque (the rest of the 64-byte frame is zero); the
  torques are rounded toward zero (:func:`f32_toward_zero`), so a clamped command stays within
  its limit.

Every other field, the frame lengths, the CRC and the sequence rules are the same. Configuration
frames carry the sender's version and are decoded in either; a robot side that receives a
request of the other version answers :data:`RES_WIRE_MISMATCH`. A cyclic frame of the other
version raises :class:`WireMismatch` (it is never decoded as the configured one).
"""

from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass, field

NJ = 7
MAGIC = 0xE3
VERSION = 0x01  # float64 fields (the default wire format)
VERSION_F32 = 0x02  # float32 fields, as Kortex
#: wire format name -> version byte
WIRE_FORMATS = {"float64": VERSION, "float32": VERSION_F32}
WIRE_NAMES = {v: k for k, v in WIRE_FORMATS.items()}

ID_CMD_TORQUE = 0x110
ID_CMD_AUX = 0x111
ID_CFG_REQ = 0x120
ID_FB_POS = 0x210
ID_FB_VT = 0x211
ID_FB_STATUS = 0x212
ID_CFG_REP = 0x220

CYCLIC_LEN = 64
CFG_LEN = 16

# Kortex ActuatorCyclic.CommandFlags
CMD_SERVO_ENABLE = 0x1
CMD_CLEAR_MAJOR_FAULT = 0x4
CMD_PROTECTIVE_STOP = 0x10
CMD_IGNORE = 0x40
# Kortex ActuatorCyclic.StatusFlags
ST_STABILIZED = 0x10
ST_MOTOR_INDEXED = 0x20
ST_BRAKING = 0x400
ST_SERVOING = 0x800
ST_MAJOR_FAULT = 0x1000
ST_MINOR_FAULT = 0x2000
ST_CALIBRATED_TORQUE = 0x4000
ST_CALIBRATED_ZERO = 0x10000
# Base.ServoingMode, ActuatorConfig.ControlMode
SERVOING_SINGLE_LEVEL = 2
SERVOING_LOW_LEVEL = 3
CONTROL_POSITION = 1
CONTROL_TORQUE = 3
# configuration operations and results
OP_PING = 1
OP_SET_SERVOING_MODE = 2
OP_SET_CONTROL_MODE = 3
OP_CLEAR_FAULTS = 4
RES_OK = 0
RES_REJECTED = 1
RES_NO_ROBOT = 2
RES_WIRE_MISMATCH = 3  # the request's wire version is not the robot side's
# fault_bank_a bits the mock reports
FAULT_FOLLOWING_ERROR = 0x1
FAULT_OVER_SPEED = 0x2

_HDR = struct.Struct("<BBH")
_CMD_T = struct.Struct("<BBH7d2x")
_CMD_T32 = struct.Struct("<BBH7f30x")
_CMD_A = struct.Struct("<BBH7f7H7H2x")
_FB_P = struct.Struct("<BBH7d2x")
_FB_P32 = struct.Struct("<BBH7f30x")
_FB_V = struct.Struct("<BBH7f7f2x")
_FB_S = struct.Struct("<BBH7H7I7HBB")
_CFG = struct.Struct("<BBHBBBB6x")
_CRC = struct.Struct("<H")
_F32 = struct.Struct("<f")
assert _CMD_T.size == _CMD_T32.size == _CMD_A.size == _FB_P.size == _FB_P32.size == CYCLIC_LEN - 2
assert _FB_V.size == _FB_S.size == CYCLIC_LEN - 2
assert _CFG.size == CFG_LEN - 2


class FrameError(ValueError):
    """A frame with a wrong length, magic, version or CRC."""


class WireMismatch(FrameError):
    """A well-formed frame of the other wire format (version) than the one configured."""


_FLT_MAX = 3.4028234663852886e38
_U32 = struct.Struct("<I")


def f32_toward_zero(v: float) -> float:
    """``v`` as a binary32, rounded toward zero (so that a clamped torque stays within its limit on the
    float32 wire); NaN stays NaN, infinities stay, finite values beyond the range become +-FLT_MAX."""
    if math.isnan(v) or math.isinf(v):
        return v
    if abs(v) > _FLT_MAX:
        return math.copysign(_FLT_MAX, v)
    f = _F32.unpack(_F32.pack(v))[0]
    if abs(f) > abs(v):  # f != 0: one binary32 step toward zero (sign-magnitude: bits - 1)
        f = _F32.unpack(_U32.pack(_U32.unpack(_F32.pack(f))[0] - 1))[0]
    return f


def wire_version(name: str) -> int:
    """The version byte of the wire format ``name`` (``float64`` or ``float32``)."""
    if name not in WIRE_FORMATS:
        raise ValueError(f"unknown wire format {name!r} (choose from {', '.join(WIRE_FORMATS)})")
    return WIRE_FORMATS[name]


def crc16(can_id: int, body: bytes) -> int:
    """CRC-16/CCITT-FALSE over the identifier (2 bytes LE) and ``body``."""
    return binascii.crc_hqx(body, binascii.crc_hqx(can_id.to_bytes(2, "little"), 0xFFFF))


def seal(can_id: int, body: bytes) -> bytes:
    """``body`` followed by its CRC."""
    return body + _CRC.pack(crc16(can_id, body))


def check(can_id: int, data: bytes, length: int, version: int | None = VERSION) -> int:
    """Raise :class:`FrameError` unless ``data`` is a well-formed frame of ``length`` bytes in wire
    ``version`` (``None``: either known version); returns the frame's version. A frame of the other
    known version raises :class:`WireMismatch`."""
    if len(data) != length:
        raise FrameError(f"frame 0x{can_id:03X}: {len(data)} bytes, expected {length}")
    if data[0] != MAGIC or data[1] not in WIRE_NAMES:
        raise FrameError(f"frame 0x{can_id:03X}: bad magic/version {data[0]:#x}/{data[1]:#x}")
    if _CRC.unpack_from(data, length - 2)[0] != crc16(can_id, data[: length - 2]):
        raise FrameError(f"frame 0x{can_id:03X}: CRC mismatch")
    if version is not None and data[1] != version:
        raise WireMismatch(
            f"frame 0x{can_id:03X}: wire format {WIRE_NAMES[data[1]]} (version {data[1]}), "
            f"expected {WIRE_NAMES.get(version, '?')} (version {version})"
        )
    return data[1]


def frame_id_of(data: bytes) -> int:
    """The frame id (or sequence) in a frame's header."""
    return _HDR.unpack_from(data)[2]


def wrap_deg(rad: float) -> float:
    """Radians to Kortex degrees in [0, 360)."""
    d = math.fmod(math.degrees(rad), 360.0)
    if d < 0.0:
        d += 360.0
    if d >= 360.0:
        d -= 360.0
    return d


@dataclass
class Command:
    """One cycle's command (frames 0x110 + 0x111)."""

    frame_id: int
    torque: list[float] = field(default_factory=lambda: [0.0] * NJ)  # N·m
    position: list[float] = field(default_factory=lambda: [0.0] * NJ)  # deg [0, 360)
    command_id: list[int] = field(default_factory=lambda: [0] * NJ)
    flags: list[int] = field(default_factory=lambda: [0] * NJ)

    def encode(self, version: int = VERSION) -> tuple[bytes, bytes]:
        """The torque frame and the auxiliary frame in wire ``version``."""
        if version == VERSION_F32:
            torque = [f32_toward_zero(x) for x in self.torque]
            t = seal(ID_CMD_TORQUE, _CMD_T32.pack(MAGIC, version, self.frame_id, *torque))
        else:
            t = seal(ID_CMD_TORQUE, _CMD_T.pack(MAGIC, version, self.frame_id, *self.torque))
        a = seal(ID_CMD_AUX, _CMD_A.pack(MAGIC, version, self.frame_id, *self.position, *self.command_id, *self.flags))
        return t, a

    @staticmethod
    def decode(torque_frame: bytes, aux_frame: bytes, version: int | None = VERSION) -> Command:
        """From the two frames; :class:`FrameError` if either is bad or the frame ids differ,
        :class:`WireMismatch` if they are not of wire ``version`` (``None``: the torque frame's)."""
        version = check(ID_CMD_TORQUE, torque_frame, CYCLIC_LEN, version)
        check(ID_CMD_AUX, aux_frame, CYCLIC_LEN, version)
        t = (_CMD_T32 if version == VERSION_F32 else _CMD_T).unpack_from(torque_frame)
        a = _CMD_A.unpack_from(aux_frame)
        if t[2] != a[2]:
            raise FrameError(f"command frames of different frame ids {t[2]} and {a[2]}")
        return Command(t[2], list(t[3:10]), list(a[3:10]), list(a[10:17]), list(a[17:24]))


@dataclass
class Feedback:
    """One cycle's feedback (frames 0x210, 0x211, 0x212)."""

    frame_id: int
    position: list[float] = field(default_factory=lambda: [0.0] * NJ)  # deg [0, 360)
    velocity: list[float] = field(default_factory=lambda: [0.0] * NJ)  # deg/s
    torque: list[float] = field(default_factory=lambda: [0.0] * NJ)  # N·m
    command_id: list[int] = field(default_factory=lambda: [0] * NJ)
    status_flags: list[int] = field(default_factory=lambda: [0] * NJ)
    fault_bank_a: list[int] = field(default_factory=lambda: [0] * NJ)
    servoing_mode: int = SERVOING_SINGLE_LEVEL
    torque_mode_mask: int = 0

    def encode(self, version: int = VERSION) -> tuple[bytes, bytes, bytes]:
        """The position, velocity/torque and status frames in wire ``version``."""
        f = self.frame_id
        if version == VERSION_F32:  # a position just below 360 may round up to it in binary32
            position = [0.0 if _F32.unpack(_F32.pack(x))[0] >= 360.0 else x for x in self.position]
            p = seal(ID_FB_POS, _FB_P32.pack(MAGIC, version, f, *position))
        else:
            p = seal(ID_FB_POS, _FB_P.pack(MAGIC, version, f, *self.position))
        v = seal(ID_FB_VT, _FB_V.pack(MAGIC, version, f, *self.velocity, *self.torque))
        s = seal(
            ID_FB_STATUS,
            _FB_S.pack(
                MAGIC,
                version,
                f,
                *self.command_id,
                *self.status_flags,
                *self.fault_bank_a,
                self.servoing_mode,
                self.torque_mode_mask,
            ),
        )
        return p, v, s

    @staticmethod
    def decode(pos: bytes, vt: bytes, status: bytes, version: int | None = VERSION) -> Feedback:
        """From the three frames; :class:`FrameError` if any is bad or the frame ids differ,
        :class:`WireMismatch` if they are not of wire ``version`` (``None``: the position frame's)."""
        version = check(ID_FB_POS, pos, CYCLIC_LEN, version)
        check(ID_FB_VT, vt, CYCLIC_LEN, version)
        check(ID_FB_STATUS, status, CYCLIC_LEN, version)
        p = (_FB_P32 if version == VERSION_F32 else _FB_P).unpack_from(pos)
        v = _FB_V.unpack_from(vt)
        s = _FB_S.unpack_from(status)
        if not p[2] == v[2] == s[2]:
            raise FrameError("feedback frames of different frame ids")
        return Feedback(
            p[2],
            list(p[3:10]),
            list(v[3:10]),
            list(v[10:17]),
            list(s[3:10]),
            list(s[10:17]),
            list(s[17:24]),
            s[24],
            s[25],
        )


@dataclass
class ConfigFrame:
    """A configuration request (0x120) or reply (0x220); ``version``: the sender's wire format."""

    seq: int
    op: int
    device: int = 0
    value: int = 0
    result: int = 0
    version: int = VERSION

    def encode(self, can_id: int) -> bytes:
        """The 16-byte frame for identifier ``can_id``."""
        return seal(can_id, _CFG.pack(MAGIC, self.version, self.seq, self.op, self.device, self.value, self.result))

    @staticmethod
    def decode(can_id: int, data: bytes) -> ConfigFrame:
        """From a 16-byte frame of either wire version; :class:`FrameError` if it is bad."""
        version = check(can_id, data, CFG_LEN, None)
        _, _, seq, op, dev, val, res = _CFG.unpack_from(data)
        return ConfigFrame(seq, op, dev, val, res, version)


#: zenoh payload sizes: the concatenated CAN payloads of one cycle
COMMAND_PAYLOAD = 2 * CYCLIC_LEN
FEEDBACK_PAYLOAD = 3 * CYCLIC_LEN


def check_own_layout(can_id: int, data: bytes, length: int, layout: int) -> None:
    """:class:`FrameError` unless ``data`` is a ``length``-byte frame with the magic, the layout version
    ``layout`` (a self-contained frame: the set-point, the gripper's) and the CRC of ``can_id``."""
    if len(data) != length:
        raise FrameError(f"frame 0x{can_id:03X}: {len(data)} bytes, expected {length}")
    if data[0] != MAGIC or data[1] != layout:
        raise FrameError(f"frame 0x{can_id:03X}: bad magic/version {data[0]:#x}/{data[1]:#x}")
    if _CRC.unpack_from(data, length - 2)[0] != crc16(can_id, data[: length - 2]):
        raise FrameError(f"frame 0x{can_id:03X}: CRC mismatch")


# -- set-point frame (bridge → controller; self-contained: its own layout version) -------------

#: a joint-space target the bridge forwards from ``…/setpoint`` (exsce.hil.setpoint)
ID_SETPOINT = 0x230
SETPOINT_LEN = 64
SETPOINT_VERSION = 0x01
_SP = struct.Struct("<BBH7dH")  # magic, version, seq, q[7] (rad, binary64), epoch; then the CRC
assert _SP.size == SETPOINT_LEN - 2


@dataclass
class SetpointFrame:
    """Frame 0x230: ``seq`` counts the targets one bridge forwarded (mod 65536, from 1), ``epoch``
    names that bridge run (random, nonzero), ``q`` the target in rad (unwrapped, SI; not Kortex
    degrees: this is the application's set-point, not a BaseCyclic field)."""

    seq: int
    epoch: int
    q: list[float] = field(default_factory=lambda: [0.0] * NJ)

    def encode(self) -> bytes:
        return seal(ID_SETPOINT, _SP.pack(MAGIC, SETPOINT_VERSION, self.seq, *self.q, self.epoch))

    @staticmethod
    def decode(data: bytes) -> SetpointFrame:
        """From a 64-byte frame; :class:`FrameError` for a wrong length, magic, version or CRC."""
        check_own_layout(ID_SETPOINT, data, SETPOINT_LEN, SETPOINT_VERSION)
        v = _SP.unpack_from(data)
        return SetpointFrame(v[2], v[10], list(v[3:10]))


# -- gripper frames (the Gen3's interconnect; self-contained: their own layout version) --------

#: controller → robot, sent before the cycle's torque frames with its frame id; robot → controller
ID_CMD_GRIPPER = 0x112
ID_FB_GRIPPER = 0x213
GRIPPER_LEN = 24
GRIPPER_VERSION = 0x01
GRIP_CMD_ENABLE = 0x1  # apply the command (else the one in force stays)
GRIP_ST_DETECTED = 0x1  # closing stopped on an object at the force limit
GRIP_ST_COMMANDED = 0x2  # the robot has taken a command (else it holds where it started)
_GRIP = struct.Struct("<BBH3fBB4x")  # magic, version, frame id, position, velocity, force (%), motor id, flags
assert _GRIP.size == GRIPPER_LEN - 2


@dataclass
class GripperFrame:
    """Frame 0x112 (command) or 0x213 (feedback), as Kortex's GripperCyclic MotorCommand / MotorFeedback:
    ``position`` 0 % open .. 100 % closed, ``velocity`` % of the maximum speed (feedback: per second, +
    opening), ``force`` % of the maximum force (+ squeezing), binary32; ``flags``: :data:`GRIP_CMD_ENABLE`
    (command) or ``GRIP_ST_*`` (feedback)."""

    frame_id: int
    position: float = 0.0
    velocity: float = 0.0
    force: float = 0.0
    motor_id: int = 1
    flags: int = 0

    def encode(self, can_id: int) -> bytes:
        body = _GRIP.pack(
            MAGIC, GRIPPER_VERSION, self.frame_id, self.position, self.velocity, self.force, self.motor_id, self.flags
        )
        return seal(can_id, body)

    @staticmethod
    def decode(can_id: int, data: bytes) -> GripperFrame:
        """From a 24-byte frame of ``can_id``; :class:`FrameError` for a wrong identifier, length, magic,
        version, CRC or a non-finite value."""
        if can_id not in (ID_CMD_GRIPPER, ID_FB_GRIPPER):
            raise FrameError(f"frame 0x{can_id:03X}: not a gripper frame")
        check_own_layout(can_id, data, GRIPPER_LEN, GRIPPER_VERSION)
        v = _GRIP.unpack_from(data)
        if not all(math.isfinite(x) for x in v[3:6]):
            raise FrameError(f"frame 0x{can_id:03X}: non-finite value")
        return GripperFrame(v[2], v[3], v[4], v[5], v[6], v[7])
