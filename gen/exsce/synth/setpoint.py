"""The set-point and parameter structs every controller shares (``<prefix>_controller_setpoint``,
``<prefix>_controller_params``): their members, the step that declares them, and the small option
helpers the controllers (:mod:`exsce.synth.controllers`, :mod:`exsce.synth.cartesian`) build on."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from exsce.errors import UsageError
from exsce.ir import Port
from exsce.model.index import Body, Joint, RobotModel
from exsce.synth.framework import Step, SynthContext
from exsce.synth.solvers import DEFAULT_GRAVITY
from exsce.synth.steps import mimic_block


def per_joint(model: RobotModel, value: Any, what: str) -> list[float]:
    n = model.dof
    if isinstance(value, int | float):
        return [float(value)] * n
    values = [float(v) for v in value]
    if len(values) != n:
        raise UsageError(f"{what}: {len(values)} values for {n} joints")
    return values


#: The members of every controller's set-point struct ``<prefix>_controller_setpoint``
#: (name, quantity, size: "n" = one per movable joint, comment).
SETPOINT_MEMBERS: tuple[tuple[str, str, int | str, str], ...] = (
    ("q", "joint-position", "n", "desired joint positions q*"),
    ("qd", "joint-velocity", "n", "desired joint velocities qd*"),
    ("qdd", "joint-acceleration", "n", "desired joint accelerations qdd* (feed-forward)"),
    ("pose", "pose", 12, "desired end-frame pose wrt the root: rotation column-major, then position"),
    ("twist", "twist", 6, "desired end-frame twist [w; v] in the root frame, v at the frame's origin"),
)
#: The struct parameters of every controller, in signature order.
CONTROLLER_GROUPS = ("setpoint", "params")
IDENTITY_POSE = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def setpoint_ports(model: RobotModel, defaults: dict[str, Sequence[float]] | None = None) -> list[Port]:
    """The ``setpoint.*`` ports (defaults: ``defaults[member]``, else q* = the model's default
    positions, pose = identity, the rest 0)."""
    names = tuple(j.name for j in model.movable_joints())
    given = dict(defaults or {})
    given.setdefault("q", default_target(model))
    given.setdefault("pose", IDENTITY_POSE)
    out = []
    for member, quantity, size, comment in SETPOINT_MEMBERS:
        n = len(names) if size == "n" else int(size)
        value = tuple(float(v) + 0.0 for v in given.get(member, [0.0] * n))
        out.append(Port(f"setpoint.{member}", "in", (n,), quantity, names if size == "n" else (), comment, value))
    return out


#: A parameter of :class:`SetpointStep`: ``(quantity, per-joint defaults, comment)``, or
#: ``(quantity, defaults, comment, shape)`` for a member that is not per joint: shape ``()`` a
#: scalar (C ``double name``), ``(k,)`` a k-vector.
ParamSpec = tuple[str, Sequence[float], str] | tuple[str, Sequence[float], str, tuple[int, ...]]


class SetpointStep(Step):
    """Declares the set-point and parameter struct members (ports ``setpoint.*``, ``params.*``)
    and puts the joint-space set-point on the blackboard (``q_ref``, ``qd_ref``, ``qdd``) and
    each parameter (``param:<name>``): per joint for a per-joint parameter, else one block
    for the whole member on the root (read it with :func:`exsce.codegen.lower_cartesian.member`).

    ``params``: name -> :data:`ParamSpec`.
    """

    name = "setpoint"

    def __init__(
        self,
        defaults: dict[str, Sequence[float]] | None = None,
        params: dict[str, ParamSpec] | None = None,
    ) -> None:
        self.defaults = dict(defaults or {})
        self.params = dict(params or {})
        for pname, spec in self.params.items():
            shape = spec[3] if len(spec) > 3 else None
            size = None if shape is None else math.prod(shape)
            if size is not None and len(spec[1]) != size:
                raise UsageError(f"parameter {pname}: {len(spec[1])} default values for shape {list(shape or ())}")

    def _joint_params(self) -> dict[str, ParamSpec]:
        return {k: v for k, v in self.params.items() if len(v) == 3}

    def node(self, ctx: SynthContext, body: Body) -> None:
        if body.name != ctx.model.root:
            return
        for port in setpoint_ports(ctx.model, self.defaults):
            ctx.port(port)
        names = tuple(j.name for j in ctx.model.movable_joints())
        for pname, spec in self.params.items():
            quantity, values, comment = spec[0], spec[1], spec[2]
            default = tuple(float(v) + 0.0 for v in values)
            if len(spec) == 3:
                ctx.port(Port(f"params.{pname}", "in", (len(names),), quantity, names, comment, default))
                continue
            shape = tuple(spec[3])  # type: ignore[misc]
            ctx.port(Port(f"params.{pname}", "in", shape, quantity, (), comment, default))
            block = ctx.data(
                f"param_{ctx.ident(pname)}",
                quantity,
                about=ctx.model.root,
                role="input",
                port={"name": f"params.{pname}", "index": []},
                comment=comment,
            )
            ctx.board.put(f"param:{pname}", ctx.model.root, block)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        if not joint.dof or ("q_ref", joint.name) in ctx.board:
            return
        if joint.mimic is not None:  # no set-point of its own: qdd* follows the master's
            if ("qdd", joint.name) not in ctx.board:
                self.edge(ctx, ctx.model.joint(joint.mimic.joint))
                mimic_block(ctx, joint, "qdd", "joint-acceleration")
            return
        i, jn = ctx.coordinate[joint.name], ctx.ident(joint.name)
        for member, slot, quantity in (
            ("q", "q_ref", "joint-position"),
            ("qd", "qd_ref", "joint-velocity"),
            ("qdd", "qdd", "joint-acceleration"),
        ):
            block = ctx.data(
                f"{slot}_{jn}" if slot != "qdd" else f"qdd_ref_{jn}",
                quantity,
                about=joint.name,
                role="input",
                port={"name": f"setpoint.{member}", "index": [i]},
                comment=f"set-point {member}*",
            )
            ctx.board.put(slot, joint.name, block)
        for pname, spec in self._joint_params().items():
            quantity = spec[0]
            block = ctx.data(
                f"{ctx.ident(pname)}_{jn}",
                quantity,
                about=joint.name,
                role="input",
                port={"name": f"params.{pname}", "index": [i]},
            )
            ctx.board.put(f"param:{pname}", joint.name, block)


def gravity_params(options: dict[str, Any]) -> dict[str, Any]:
    return {"gravity": [float(v) + 0.0 for v in options.get("gravity", DEFAULT_GRAVITY)]}


def default_target(model: RobotModel) -> list[float]:
    return [float(j.default_position or 0.0) for j in model.movable_joints()]
