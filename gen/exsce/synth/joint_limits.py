"""The joint limits a controller keeps by construction: the parameters of the joint-limit stage.

The stage itself is generated C (:mod:`exsce.codegen.joint_limits`, ``<prefix>_joint_limits``) that
every target's loop runs on the controller's command each cycle; its parameters are members of the
controller's params struct (declared here, through :class:`~exsce.synth.setpoint.SetpointStep`), so
``main --param`` changes them like the gains:

==============  =================================================================================
``qd_max``      the velocity bound, per joint: LIMIT_VELOCITY_SHARE × the model's limit (none: NO_LIMIT)
``q_min/q_max`` the position bounds: the model's limits moved LIMIT_POSITION_MARGIN inwards (at most
                a quarter of the range); none (continuous joints): ∓NO_LIMIT
``qdd_brake``   the deceleration the stage may plan with to stop before a position bound:
                ``min(BRAKE_CAP, BRAKE_SHARE · effort_i / max_q M_ii(q))`` (M the mass matrix, maximised
                over the model's default positions and BRAKE_SAMPLES configurations across the joint
                ranges), BRAKE_CAP without an effort limit
``tau_max``     the effort bound the stage keeps the command within: the model's limit (none: NO_LIMIT)
==============  =================================================================================
"""

from __future__ import annotations

import math
from typing import Any

from exsce.errors import UsageError
from exsce.model.index import RobotModel
from exsce.synth.inertia import mass_matrix, sample_configurations, sig
from exsce.synth.setpoint import ParamSpec, default_target

#: The share of the model's velocity limit the stage keeps |qd| within.
LIMIT_VELOCITY_SHARE = 0.95
#: How far inside the model's position limits the stage keeps q (rad or m).
LIMIT_POSITION_MARGIN = 1e-3
#: The share of a joint's effort limit its own planned braking may use, and the cap (rad/s² or m/s²).
BRAKE_SHARE = 0.5
BRAKE_CAP = 10.0
#: Configurations (Halton, within ±BRAKE_REGION of the default positions) the inertia is maximised over.
BRAKE_SAMPLES = 64
BRAKE_REGION = math.pi
#: The bound of a joint the model gives no limit for (finite: the stage's arithmetic stays finite).
NO_LIMIT = 1e30
#: The params members of the stage, in struct order.
JOINT_LIMIT_MEMBERS = ("qd_max", "q_min", "q_max", "qdd_brake", "tau_max")


def _positive(v: float | None) -> bool:
    return v is not None and math.isfinite(v) and v > 0.0


def brake_accelerations(model: RobotModel) -> list[float]:
    """Per joint ``min(BRAKE_CAP, BRAKE_SHARE · effort / max M_ii)`` (see the module docstring)."""
    q0 = default_target(model)
    configurations = [q0, *sample_configurations(model, q0, BRAKE_REGION, BRAKE_SAMPLES)]
    inertia = [0.0] * model.dof
    for q in configurations:
        inertia = [max(m, float(d)) for m, d in zip(inertia, mass_matrix(model, q).diagonal(), strict=True)]
    out = []
    for joint, m in zip(model.movable_joints(), inertia, strict=True):
        effort = joint.limits.effort
        a = BRAKE_CAP
        if _positive(effort) and m > 0.0:
            a = min(a, BRAKE_SHARE * float(effort) / m)  # type: ignore[arg-type]
        out.append(sig(a))
    return out


def joint_limit_defaults(model: RobotModel) -> dict[str, list[float]]:
    """The generation-time values of the stage's parameters (see the module docstring)."""
    out: dict[str, list[float]] = {"qd_max": [], "q_min": [], "q_max": [], "tau_max": []}
    for j in model.movable_joints():
        lim = j.limits
        out["tau_max"].append(float(lim.effort) if _positive(lim.effort) else NO_LIMIT)  # type: ignore[arg-type]
        velocity = LIMIT_VELOCITY_SHARE * float(lim.velocity) if _positive(lim.velocity) else NO_LIMIT  # type: ignore[arg-type]
        out["qd_max"].append(sig(velocity, 6))
        lo, hi = lim.lower, lim.upper
        if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            out["q_min"].append(-NO_LIMIT)
            out["q_max"].append(NO_LIMIT)
            continue
        margin = min(LIMIT_POSITION_MARGIN, 0.25 * (hi - lo))
        out["q_min"].append(round(float(lo) + margin, 12) + 0.0)
        out["q_max"].append(round(float(hi) - margin, 12) + 0.0)
    out["qdd_brake"] = brake_accelerations(model)
    return out


def joint_limit_params(model: RobotModel) -> dict[str, ParamSpec]:
    """The stage's members of the params struct (:data:`~exsce.synth.setpoint.ParamSpec`)."""
    d = joint_limit_defaults(model)
    return {
        "qd_max": ("joint-velocity", d["qd_max"], "joint-limit stage: |qd| <= qd_max, rad/s or m/s"),
        "q_min": ("joint-position", d["q_min"], "joint-limit stage: q >= q_min, rad or m"),
        "q_max": ("joint-position", d["q_max"], "joint-limit stage: q <= q_max, rad or m"),
        "qdd_brake": (
            "joint-acceleration",
            d["qdd_brake"],
            "joint-limit stage: the deceleration it plans with before q_min/q_max, rad/s^2 or m/s^2",
        ),
        "tau_max": ("joint-force", d["tau_max"], "joint-limit stage: |tau| <= tau_max, N·m or N"),
    }


def joint_limits_option(options: dict[str, Any], controller: str) -> bool:
    """The controller option ``joint-limits`` (default on): ``on``/``off`` or a bool."""
    value = options.get("joint-limits", True)
    if value in (True, "on"):
        return True
    if value in (False, "off"):
        return False
    raise UsageError(f"{controller}: joint-limits must be on or off, not {value!r}")


#: What the controller's parameters record about the stage (shown in the controller's C comment and IR).
JOINT_LIMITS_RULE = {
    "rule": "each cycle the command, clamped to tau_max, gives qdd = aba(q, qd, tau); qdd is clipped per joint "
    "so that the next velocity qd + h qdd lies in [max(-qd_max, -v(q - q_min)), min(qd_max, v(q_max - q))], "
    "v(d) = sqrt(a^2 h^2 + 2 a d) - a h (a = qdd_brake; 0 for d <= 0), then tau = rne(q, qd, qdd), or, beyond "
    "tau_max, the largest step from rne(q, qd, qdd_ref) towards it within tau_max (qdd_ref: the clip of 0) "
    "(exsce.codegen.joint_limits)",
    "velocity-share": LIMIT_VELOCITY_SHARE,
    "position-margin": LIMIT_POSITION_MARGIN,
    "brake-share": BRAKE_SHARE,
    "brake-cap": BRAKE_CAP,
}


def with_joint_limits(
    model: RobotModel, options: dict[str, Any], controller: str, params: dict[str, ParamSpec], info: dict[str, Any]
) -> dict[str, ParamSpec]:
    """``params`` with the stage's members added unless the option ``joint-limits`` is off; records
    the stage's rule in ``info`` (the controller's parameters) when it is on."""
    if not joint_limits_option(options, controller):
        return dict(params)
    info["joint-limits"] = dict(JOINT_LIMITS_RULE)
    return {**params, **joint_limit_params(model)}
