"""Solver synthesis: sweeps of composable steps over the kinematic tree.

A solver is a :class:`SolverSpec`: an ordered list of :class:`Sweep` objects. A sweep
runs in one :class:`Direction` over the tree of a :class:`~exsce.model.index.RobotModel`
and calls, for every visited element, each of its steps in order:

* ``OUTWARD`` (root to leaves): ``step.node(ctx, root)`` for the root body, then for
  every joint in model order (parent before child) ``step.edge(ctx, joint)`` followed
  by ``step.node(ctx, child_body)``.
* ``INWARD`` (leaves to root): for every body in reverse model order,
  ``step.node(ctx, body)`` and then ``step.edge(ctx, joint)`` for each joint to one of
  its children (all of whose subtrees have been visited already).

A step is any object with a ``name`` and optional ``node``/``edge`` methods (subclass
:class:`Step`); it declares what it visits with ``visits`` (``"nodes"``, ``"edges"``
or both). Steps never talk through globals: they read and write the
:class:`Blackboard` of the :class:`SynthContext` (``ctx.board``), whose keys are
``(slot, entity name)`` pairs, and they create data blocks and operators with
``ctx.data(...)``, ``ctx.constant(...)`` and ``ctx.op(...)``. The order in which
operators are emitted is the schedule.

The built-in blackboard slots (written by :mod:`exsce.synth.steps`):

=================  ========  ===========================================================
slot               entity    value (a data block name)
=================  ========  ===========================================================
``q|qd|qdd``       joint     the joint's position / velocity / acceleration input
``pose``           body      pose of the body wrt its parent body (``X_<child>_<parent>``)
``pose_root``      body      pose of the body wrt the root (absent for the root itself)
``twist``          body      the body's twist in its own frame
``acc``            body      the body's spatial acceleration in its own frame
``inertia``        body      the body's rigid-body inertia (constant)
``wrench``         body      net wrench the body transmits to its parent joint
``tau``            joint     the joint's force/torque
=================  ========  ===========================================================

:func:`synthesize` runs the sweeps, prunes operators whose results nothing uses and
returns an :class:`~exsce.ir.Algorithm`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from exsce.errors import ExsceError
from exsce.ir import Algorithm, DataBlock, Operator, Port
from exsce.model.index import Body, Joint, RobotModel
from exsce.synth.operators import OPERATORS


class SynthesisError(ExsceError):
    """A solver cannot be synthesized for this model (e.g. a step lacks its inputs)."""


class Direction(StrEnum):
    """Sweep direction over the tree."""

    OUTWARD = "outward"
    INWARD = "inward"


class Step:
    """Base class of synthesis steps (all hooks optional)."""

    name = "step"
    visits: tuple[str, ...] = ("nodes", "edges")

    def node(self, ctx: SynthContext, body: Body) -> None:
        """Visit a body."""

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        """Visit a joint (outward: parent → child; inward: child → parent)."""


@dataclass
class Sweep:
    """An ordered list of steps run in one direction."""

    direction: Direction
    steps: list[Step]


@dataclass
class SolverSpec:
    """A solver: its kind (e.g. ``"rne"``) and its sweeps."""

    solver: str
    sweeps: list[Sweep]
    parameters: dict[str, Any] = field(default_factory=dict)


class Blackboard:
    """Typed shared state of the steps: ``(slot, entity) → data block name``."""

    def __init__(self) -> None:
        self._slots: dict[tuple[str, str], str] = {}

    def put(self, slot: str, entity: str, value: str) -> None:
        self._slots[(slot, entity)] = value

    def get(self, slot: str, entity: str) -> str:
        try:
            return self._slots[(slot, entity)]
        except KeyError:
            raise SynthesisError(
                f"synthesis: no {slot!r} for {entity!r} on the blackboard (is a step missing or out of order?)"
            ) from None

    def find(self, slot: str, entity: str) -> str | None:
        return self._slots.get((slot, entity))

    def __contains__(self, key: tuple[str, str]) -> bool:
        return key in self._slots


_IDENT = re.compile(r"[^A-Za-z0-9_]")


def c_identifier(name: str) -> str:
    """A C identifier derived from a model name (never random)."""
    s = _IDENT.sub("_", name)
    s = re.sub(r"_+", "_", s).strip("_") or "x"
    if s[0].isdigit():
        s = "n" + s
    return s


class SynthContext:
    """What a step sees: the model, the parameters, the blackboard and the emitters."""

    def __init__(self, model: RobotModel, solver: str, prefix: str, parameters: dict[str, Any]) -> None:
        self.model = model
        self.parameters = parameters
        self.board = Blackboard()
        self.prefix = prefix
        self.algorithm = Algorithm(name=f"{prefix}_{solver}", solver=solver, model=model.name, parameters=parameters)
        self._ids: dict[str, str] = {}
        self._taken: set[str] = set()
        self.parent_joint: dict[str, Joint] = {j.child: j for j in model.joints}
        self.children: dict[str, list[Joint]] = {b.name: [] for b in model.bodies}
        for j in model.joints:
            self.children[j.parent].append(j)
        self.coordinate: dict[str, int] = {j.name: i for i, j in enumerate(model.movable_joints())}
        self.body_index: dict[str, int] = {b.name: i for i, b in enumerate(model.bodies[1:])}

    # -- names ----------------------------------------------------------------------------
    def ident(self, entity: str) -> str:
        """The C identifier part for a model entity name (unique and stable per run)."""
        got = self._ids.get(entity)
        if got is None:
            base = c_identifier(entity)
            got, k = base, 2
            while got in self._taken:
                got, k = f"{base}_{k}", k + 1
            self._ids[entity] = got
            self._taken.add(got)
        return got

    # -- emitters -------------------------------------------------------------------------
    def port(self, port: Port) -> None:
        if any(p.name == port.name for p in self.algorithm.ports):
            raise SynthesisError(f"synthesis: port {port.name!r} declared twice")
        self.algorithm.ports.append(port)

    def has_port(self, name: str) -> bool:
        return any(p.name == name for p in self.algorithm.ports)

    def data(
        self,
        name: str,
        quantity: str,
        *,
        about: str = "",
        represents: str = "",
        comment: str = "",
        role: str = "local",
        value: Any = None,
        port: dict[str, Any] | None = None,
    ) -> str:
        if name in self.algorithm.data:
            raise SynthesisError(f"synthesis: data block {name!r} emitted twice")
        self.algorithm.data[name] = DataBlock(name, quantity, role, about, represents, value, port, comment)
        return name

    def constant(self, name: str, quantity: str, value: Any, **kw: Any) -> str:
        return self.data(name, quantity, role="constant", value=value, **kw)

    def op(
        self, operator: str, args: dict[str, str], params: dict[str, Any] | None = None, *, name: str, comment: str = ""
    ) -> str:
        if operator not in OPERATORS:
            raise SynthesisError(f"synthesis: unknown operator {operator!r} (register it first)")
        sig = OPERATORS[operator]
        missing = [a for a in (*sig.reads, *sig.writes) if a not in args and a != "q"]
        if missing:
            raise SynthesisError(f"synthesis: operator {name!r} ({operator}) lacks arguments {missing}")
        for a in args.values():
            if a not in self.algorithm.data:
                raise SynthesisError(f"synthesis: operator {name!r} refers to unknown data block {a!r}")
        if name in self.algorithm.operators:
            raise SynthesisError(f"synthesis: operator {name!r} emitted twice")
        self.algorithm.operators[name] = Operator(name, operator, dict(args), dict(params or {}), comment)
        self.algorithm.schedule.append(name)
        return name


def _run(spec: SolverSpec, ctx: SynthContext) -> None:
    model = ctx.model
    root = model.body(model.root)
    bodies = {b.name: b for b in model.bodies}
    for sweep in spec.sweeps:
        if sweep.direction is Direction.OUTWARD:
            for step in sweep.steps:
                step.node(ctx, root)
            for joint in model.joints:
                for step in sweep.steps:
                    step.edge(ctx, joint)
                for step in sweep.steps:
                    step.node(ctx, bodies[joint.child])
        else:
            for body in reversed(model.bodies):
                for step in sweep.steps:
                    step.node(ctx, body)
                for joint in ctx.children[body.name]:
                    for step in sweep.steps:
                        step.edge(ctx, joint)


def prune(algorithm: Algorithm) -> Algorithm:
    """Drop operators whose results no sink needs, and unused data blocks.

    A sink is an operator that writes no data block (``output``, ``output-column``, a
    user's logger): sinks are always kept.
    """
    live: set[str] = set()
    keep: list[str] = []
    for name in reversed(algorithm.schedule):
        op = algorithm.operators[name]
        sig = OPERATORS[op.operator]
        outs = [op.args[a] for a in sig.writes if a in op.args]
        ins = [op.args[a] for a in sig.reads if a in op.args]
        if not sig.writes or any(o in live for o in outs):
            keep.append(name)
            for o in outs:
                if o not in ins:
                    live.discard(o)
            live.update(ins)
    keep.reverse()
    used: set[str] = set()
    for name in keep:
        used.update(algorithm.operators[name].args.values())
    return Algorithm(
        name=algorithm.name,
        solver=algorithm.solver,
        model=algorithm.model,
        parameters=algorithm.parameters,
        ports=list(algorithm.ports),
        data={k: v for k, v in algorithm.data.items() if k in used or v.role == "input"},
        operators={k: algorithm.operators[k] for k in keep},
        schedule=keep,
    )


def synthesize(
    model: RobotModel, spec: SolverSpec, *, prefix: str | None = None, allow_mimic: bool = False
) -> Algorithm:
    """Run the sweeps of ``spec`` over ``model`` and return the pruned algorithm.

    The unrolled synthesis needs one coordinate per moving joint: a floating base raises
    :class:`~exsce.errors.UsageError` (the compact code shape generates it), and so do mimic
    joints unless ``allow_mimic`` (the caller knows that every step of ``spec`` handles them, as
    the steps of the joint-space controllers do: :func:`exsce.synth.steps.mimic_block`).
    """
    from exsce.model.floating import require_supported

    require_supported(
        model,
        f"the unrolled synthesis of {spec.solver} (code shape 'unrolled')",
        allow_mimic=allow_mimic,
        supported_by="the compact code shape generates them (--code-shape compact, or auto)",
    )
    ctx = SynthContext(model, spec.solver, prefix or c_identifier(model.name).lower(), dict(spec.parameters))
    _run(spec, ctx)
    return prune(ctx.algorithm)
