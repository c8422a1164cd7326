"""The float32 wire format of the kinova_gen3 HIL frames (wire version 2, Kortex's float32 fields):
Python round trips, C/Python agreement, the mock's mismatch handling, and one end-to-end run."""

from __future__ import annotations

import math
import struct
import subprocess
import sys

import numpy as np
import pytest

from exsce.hil import wire
from exsce.hil.mock import MockGen3
from exsce.model import load_default_model
from hil_support import HIL, free_port, result_of, sample_feedback

F32 = wire.VERSION_F32


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _command() -> wire.Command:
    return wire.Command(
        65535, [-1.5 + 0.25 * j for j in range(7)], [10.0 * j + 0.5 for j in range(7)], [65535] * 7, [1] * 7
    )


def _feedback() -> wire.Feedback:
    return sample_feedback()


def test_float32_frames_round_trip() -> None:
    cmd = _command()
    cmd.torque[2] = 0.1  # not a binary32 number
    t, a = cmd.encode(F32)
    assert len(t) == len(a) == wire.CYCLIC_LEN and t[1] == a[1] == F32
    # binary32 torques at 4 + 4j (rounded toward zero), the rest of the frame zero up to the CRC
    sent = list(struct.unpack_from("<7f", t, 4))
    assert [x for k, x in enumerate(sent) if k != 2] == [x for k, x in enumerate(cmd.torque) if k != 2]
    assert f32(0.1) > 0.1 and sent[2] == np.nextafter(np.float32(0.1), np.float32(0.0)) and sent[2] < 0.1
    assert t[32:62] == bytes(30)
    back = wire.Command.decode(t, a, F32)
    assert back.torque == sent
    assert back.position == [f32(x) for x in cmd.position] and back.frame_id == 65535
    assert wire.Command.decode(t, a, None).torque == back.torque  # the frame's own version
    assert wire.Command.decode(*cmd.encode()).torque[2] == 0.1  # float64 keeps the double

    fb = _feedback()
    fb.position[6] = 359.999999999  # rounds to 360 in binary32: sent as 0
    p, v, s = fb.encode(F32)
    got = wire.Feedback.decode(p, v, s, F32)
    assert got.position[:6] == [f32(x) for x in fb.position[:6]] and got.position[6] == 0.0
    assert got.velocity == fb.velocity and got.torque == fb.torque and got.status_flags == fb.status_flags
    assert (got.servoing_mode, got.torque_mode_mask, got.frame_id) == (fb.servoing_mode, 0x7F, 42)

    req = wire.ConfigFrame(9, wire.OP_PING, version=F32).encode(wire.ID_CFG_REQ)
    assert req[1] == F32 and wire.ConfigFrame.decode(wire.ID_CFG_REQ, req).version == F32
    assert (
        wire.ConfigFrame.decode(wire.ID_CFG_REQ, wire.ConfigFrame(9, wire.OP_PING).encode(wire.ID_CFG_REQ)).version == 1
    )


def test_float32_torques_round_toward_zero() -> None:
    """numpy (round to nearest, then one step toward zero when that grew the magnitude) is the oracle."""
    rng = np.random.default_rng(5)
    values = [0.0, -0.0, 39.0, -9.0, 0.1, -0.1, 1e-45, 1e-50, *rng.normal(scale=20.0, size=2000)]
    for v in values:
        near = np.float32(v)
        expected = np.nextafter(near, np.float32(0.0)) if abs(float(near)) > abs(v) else near
        got = wire.f32_toward_zero(v)
        assert got == float(expected) and abs(got) <= abs(v), v
    assert math.isnan(wire.f32_toward_zero(math.nan)) and wire.f32_toward_zero(-math.inf) == -math.inf
    assert wire.f32_toward_zero(1e39) == float(np.finfo(np.float32).max)


def test_wire_mismatch_is_detected_not_decoded() -> None:
    t, a = _command().encode(F32)
    with pytest.raises(wire.WireMismatch, match=r"wire format float32 \(version 2\), expected float64 \(version 1\)"):
        wire.Command.decode(t, a)
    p, v, s = _feedback().encode()
    with pytest.raises(wire.WireMismatch, match="wire format float64"):
        wire.Feedback.decode(p, v, s, F32)
    # a corrupted frame is corrupt (CRC), not a mismatch; an unknown version is corrupt
    bad = bytearray(t)
    bad[9] ^= 1
    with pytest.raises(wire.FrameError, match="CRC") as info:
        wire.Command.decode(bytes(bad), a, F32)
    assert not isinstance(info.value, wire.WireMismatch)
    odd = bytearray(t)
    odd[1] = 7
    with pytest.raises(wire.FrameError, match="bad magic/version"):
        wire.check(wire.ID_CMD_TORQUE, wire.seal(wire.ID_CMD_TORQUE, bytes(odd[:-2])), wire.CYCLIC_LEN, None)
    with pytest.raises(ValueError, match="unknown wire format 'float16'"):
        wire.wire_version("float16")


def test_c_and_python_float32_frames_agree(gen3_bin) -> None:
    out = subprocess.run([gen3_bin["unit"], "--dump"], capture_output=True, text=True, check=True, timeout=60).stdout
    c = dict(line.split() for line in out.splitlines())
    cmd = _command()
    cmd.torque[2] = 0.1  # rounded toward zero on both sides
    assert (c["f32_cmd_torque"], c["f32_cmd_aux"]) == tuple(x.hex() for x in cmd.encode(F32))
    assert [c["f32_fb_pos"], c["f32_fb_vt"], c["f32_fb_status"]] == [x.hex() for x in _feedback().encode(F32)]
    cfg = wire.ConfigFrame(7, wire.OP_SET_CONTROL_MODE, 3, wire.CONTROL_TORQUE, version=F32)
    assert c["f32_cfg_req"] == cfg.encode(wire.ID_CFG_REQ).hex()
    assert c["f32_cmd_torque"] != c["cmd_torque"]


def test_mock_answers_a_request_of_the_other_wire_format_with_a_mismatch() -> None:
    mock = MockGen3(load_default_model(), wire_format="float32", watchdog_s=0)
    for version, expected in ((wire.VERSION, wire.RES_WIRE_MISMATCH), (F32, wire.RES_OK)):
        req = wire.ConfigFrame(1, wire.OP_SET_SERVOING_MODE, 0, wire.SERVOING_LOW_LEVEL, version=version)
        rep = wire.ConfigFrame.decode(wire.ID_CFG_REP, mock.handle_config(req.encode(wire.ID_CFG_REQ)) or b"")
        assert (rep.result, rep.version) == (expected, F32)
    assert mock.servoing == wire.SERVOING_LOW_LEVEL and mock.counters.wire_mismatch == 1
    # cyclic: a float64 command is not stepped; a float32 one is, and answered in float32
    cmd = _command()
    cmd.frame_id = 1
    assert mock.handle_command(b"".join(cmd.encode())) is None
    assert mock.counters.wire_mismatch == 2 and mock.counters.steps == 0 and mock.counters.corrupted == 0
    fb = mock.handle_command(b"".join(cmd.encode(F32)))
    assert fb is not None and mock.counters.steps == 1
    assert wire.Feedback.decode(fb[:64], fb[64:128], fb[128:], F32).frame_id == 1
    assert mock.state()["wire"] == "float32"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals")
def test_float32_hil_run_and_mismatch(procs, gen3_bin) -> None:
    """One `exsce-hil up --wire float32`: a main on the default float64 wire is refused at connect
    with a clear message (exit 2), then the generated gravity compensation holds the arm over the
    float32 wire."""
    port = free_port()
    up = procs.start("up", [*HIL, "up", "--port", str(port), "--pty-link", "w32-tty", "--wire", "float32"])
    procs.wait_for(up, "exsce-hil up: ready", timeout=60)
    main = [str(gen3_bin["hold_gravity"]), "--config", str(gen3_bin["robot_conf"]), "--device", "w32-tty"]
    wrong = procs.start("wrong", [*main, "--law", "gravity", "--cycles", "10", "--connect-timeout-ms", "3000"])
    assert wrong.wait(60) == 2, procs.text("wrong", "err")
    assert "wire format mismatch: this main speaks float64 (wire version 1)" in procs.text("wrong", "err")
    hold = procs.start("hold", [*main, "--wire", "float32", "--law", "gravity", "--cycles", "1000"])
    assert hold.wait(90) == 0, procs.text("hold", "err")
    res = result_of(procs)
    assert res["result"] == "ok" and res["cycles_run"] == 1000 and res["max_abs_dq"] < 1e-4
    assert res["stats"]["corrupted"] == 0
