"""The run-time set-point of the Gen3 HIL: its zenoh payload on ``<prefix>/setpoint``.

A set-point sample is UTF-8 JSON, at most :data:`MAX_PAYLOAD` bytes, exactly these members::

    {"version": 1, "seq": 17, "q": [q1, ..., q7]}

* ``version``: 1 (this layout). Another version is rejected, never guessed at.
* ``seq``: an integer 1 ≤ seq < 2**63, strictly increasing per publisher; the bridge drops a
  sample whose ``seq`` is not above the last one it accepted (a replay, a reordered or a
  duplicated sample). ``exsce-hil setpoint`` uses the wall clock in microseconds by default.
  The step is bounded (:func:`seq_ahead_problem`): a ``seq`` more than :data:`MAX_SEQ_AHEAD`
  above both the last accepted one and the bridge's wall clock in µs is refused, so no sample
  (``2**63 - 1``) can move the bar so high that every later set-point of the run is stale.
* ``q``: the joint-space target, 7 finite numbers in rad (unwrapped joint angles, as the
  controller's measured ``q``), each of magnitude at most :data:`MAX_ABS_Q`.

The target is a goal, not a step: the controller moves to it along its rate-limited trajectory
(``<prefix>_trajectory_set_target``), so no set-point can trip the protective stop by itself.
The bridge forwards an accepted target to the controller as one CAN frame
(:class:`exsce.hil.wire.SetpointFrame`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

from exsce.hil.wire import NJ

VERSION = 1
MAX_PAYLOAD = 4096
MAX_ABS_Q = 100.0  # rad: a sanity bound; exsce-hil setpoint and the controller check the model's joint limits
_MEMBERS = {"version", "seq", "q"}
_SEQ_MAX = 2**63
#: µs: how far a seq may run ahead of max(last accepted seq, the bridge's wall clock in µs), 10 min
MAX_SEQ_AHEAD = 600_000_000


class SetpointError(ValueError):
    """A set-point payload that is not the documented layout (the message says what is wrong)."""


@dataclass(frozen=True)
class Setpoint:
    """One joint-space target."""

    seq: int
    q: tuple[float, ...]


def check_q(q: Sequence[float]) -> tuple[float, ...]:
    """``q`` as a tuple of 7 finite floats within ±MAX_ABS_Q rad; :class:`SetpointError` otherwise."""
    if len(q) != NJ:
        raise SetpointError(f"q: expected {NJ} joint positions, got {len(q)}")
    out = []
    for j, v in enumerate(q):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SetpointError(f"q[{j}]: expected a number, got {v!r}")
        x = float(v)
        if not math.isfinite(x) or abs(x) > MAX_ABS_Q:
            raise SetpointError(f"q[{j}]: {x!r} is not a finite angle within ±{MAX_ABS_Q:g} rad")
        out.append(x)
    return tuple(out)


def check_position_limits(q: Sequence[float], model) -> None:
    """:class:`SetpointError` naming the first joint of ``q`` outside the position limits of
    ``model`` (a :class:`~exsce.model.index.RobotModel`), the limits the generated trajectory module
    of ``main`` refuses a target by (:func:`exsce.codegen.trajectory.trajectory_limits`)."""
    from exsce.codegen.trajectory import trajectory_limits

    limits = trajectory_limits(model)
    names = [j.name for j in model.movable_joints()]
    if len(names) != len(q):
        raise SetpointError(f"the model '{model.name}' has {len(names)} joints, the target {len(q)}")
    for j, (v, lo, hi) in enumerate(zip(q, limits["lower"], limits["upper"], strict=True)):
        if not lo <= v <= hi:
            raise SetpointError(
                f"q[{j}]: joint {names[j]} = {v:.10g} is outside its limits [{lo:.10g}, {hi:.10g}] (model"
                f" '{model.name}'); main would refuse it"
            )


def encode(seq: int, q: Sequence[float]) -> bytes:
    """The payload of one set-point (checked like :func:`decode` checks it)."""
    if not 0 < seq < _SEQ_MAX:
        raise SetpointError(f"seq: expected 1 <= seq < 2**63, got {seq}")
    return json.dumps({"version": VERSION, "seq": int(seq), "q": list(check_q(q))}).encode()


def decode(payload: bytes) -> Setpoint:
    """The set-point of a sample's payload; :class:`SetpointError` naming the problem otherwise."""
    if len(payload) > MAX_PAYLOAD:
        raise SetpointError(f"payload of {len(payload)} bytes, at most {MAX_PAYLOAD}")
    try:
        obj = json.loads(payload.decode("utf-8"), parse_constant=lambda c: float("nan"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise SetpointError(f"not UTF-8 JSON: {str(exc)[:80]}") from None
    if not isinstance(obj, dict):
        raise SetpointError(f"expected a JSON object, got {type(obj).__name__}")
    if set(obj) != _MEMBERS:
        missing, extra = sorted(_MEMBERS - set(obj)), sorted(set(obj) - _MEMBERS)
        raise SetpointError(f"expected the members version, seq, q (missing {missing}, unknown {extra})")
    if obj["version"] != VERSION or isinstance(obj["version"], bool):
        raise SetpointError(f"version {obj['version']!r}: only version {VERSION} is understood")
    seq = obj["seq"]
    if isinstance(seq, bool) or not isinstance(seq, int) or not 0 < seq < _SEQ_MAX:
        raise SetpointError(f"seq: expected an integer 1 <= seq < 2**63, got {seq!r}")
    if not isinstance(obj["q"], list):
        raise SetpointError(f"q: expected a list of {NJ} numbers")
    return Setpoint(seq, check_q(obj["q"]))


def seq_ahead_problem(seq: int, last: int | None, now_us: int) -> str | None:
    """Why the bridge refuses ``seq`` as too far ahead (None: it is not), ``last`` being the last
    accepted seq (None: none yet) and ``now_us`` the bridge's wall clock (µs since the epoch, the
    default seq of ``exsce-hil setpoint``). The bound lets a counter (1, 2, 3, …) and the wall clock
    both through; a sample far ahead is refused instead of blocking every later one."""
    base = max(last or 0, now_us)
    if seq - base <= MAX_SEQ_AHEAD:
        return None
    return (
        f"seq {seq} is more than {MAX_SEQ_AHEAD} above both the last accepted ({last}) and the bridge's clock"
        f" ({now_us} µs); it would make every later set-point stale"
    )


def _bridge_stats(session, key: str) -> dict | None:
    try:
        for r in session.get(key, timeout=0.5):
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())
    except Exception:  # zenoh errors: no answer
        return None
    return None


def declare_publisher(session, robot_id: str):
    """A publisher on ``…/setpoint`` that never drops a sample under congestion (a set-point is
    sent once: the 1 kHz feedback stream on the same links must not crowd it out)."""
    import zenoh

    from exsce.hil.zconf import keys

    return session.declare_publisher(
        keys(robot_id)["setpoint"],
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
    )


def publish(session, robot_id: str, seq: int, payload: bytes, wait: float) -> str:
    """Publish ``payload`` (of sequence ``seq``) once a bridge subscribes; the bridge's verdict in
    words. :class:`~exsce.errors.UsageError` when no bridge subscribes within ``wait`` seconds
    (none runs, or the credentials are not an operator's: the ACL hides the subscriber) or when
    the bridge rejects it."""
    import time

    from exsce.errors import UsageError
    from exsce.hil.zconf import keys

    k = keys(robot_id)
    pub = declare_publisher(session, robot_id)
    try:
        deadline = time.monotonic() + wait
        while not pub.matching_status.matching:
            if time.monotonic() >= deadline:
                raise UsageError(
                    f"no bridge subscribes to {k['setpoint']} within {wait:g} s (is the HIL chain up, are these"
                    " an operator's credentials?)"
                )
            time.sleep(0.02)
        before = _bridge_stats(session, k["bridge_stats"])
        pub.put(payload)
        if before is None:
            return f"published seq {seq} (the bridge's verdict is not readable with these credentials)"
        while time.monotonic() < deadline + 1.0:
            now = _bridge_stats(session, k["bridge_stats"])
            if now is not None and now["setpoints_in"] > before["setpoints_in"]:
                if now["last_setpoint_seq"] == seq:
                    return (
                        f"accepted by the bridge: seq {seq}, forwarded; main applies it if it runs --law controller"
                        " and its trajectory module takes it (else: setpoints.refused or ignored, a line on its"
                        " stderr)"
                    )
                if (
                    now["setpoints_rejected"] + now["setpoints_stale"]
                    > before["setpoints_rejected"] + before["setpoints_stale"]
                ):
                    raise UsageError(f"rejected by the bridge: {now['last_setpoint_error']}")
            time.sleep(0.02)
        raise UsageError(f"published seq {seq}, but the bridge did not report it within {wait:g} s")
    finally:
        pub.undeclare()
