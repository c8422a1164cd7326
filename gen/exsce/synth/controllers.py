"""Controllers as composable steps: each is a solver ``<prefix>_controller(q, qd, tau)``.

=====================  =====================================================================
controller             tau (the command, before the target clamps it to the effort limits)
=====================  =====================================================================
``gravity`` (default)  ``g(q)``: gravity compensation (RNE with qd = qdd = 0)
``pd``                 ``g(q) + kp (q_target − q) − kd qd`` per joint (gains and target are
                       folded into the code; ``kp``, ``kd``: one number or one per joint,
                       ``target``: one per joint, default the model's default positions or 0)
``cartesian-damping``  ``g(q) + Jᵀ f`` with the damping wrench ``f = −(F_max / v_max) v_p`` at
                       the end frame's origin ``p`` (``v_p`` its linear velocity): the force is
                       ``F_max`` when the point moves at ``v_max`` (options ``max-force``,
                       default 2 N, and ``max-velocity``, default 0.1 m/s, as in the original
                       tutorial). ``Jᵀ f`` is not formed: the wrench is added to the end body's
                       wrench and propagated inward with the gravity wrenches (RNE's
                       external-force path, see :class:`CartesianDampingStep`).
``zero``               ``0`` (the robot falls; for tests)
=====================  =====================================================================

Add your own with :func:`register_controller` (see :mod:`exsce.plugins`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from exsce.errors import UsageError
from exsce.ir import Algorithm, Port
from exsce.model.index import Body, Joint, RobotModel
from exsce.synth.framework import Direction, SolverSpec, Step, Sweep, SynthContext, synthesize
from exsce.synth.solvers import DEFAULT_GRAVITY, default_end_frame
from exsce.synth.steps import (
    AccelerationStep,
    InertialWrenchStep,
    JointForceOutputStep,
    JointStateStep,
    PoseStep,
    VelocityStep,
    WrenchPropagationStep,
)

ControllerFactory = Callable[[RobotModel, dict[str, Any]], SolverSpec]


@dataclass(frozen=True)
class ControllerInfo:
    name: str
    factory: ControllerFactory
    doc: str


CONTROLLERS: dict[str, ControllerInfo] = {}


def register_controller(name: str, factory: ControllerFactory, doc: str = "") -> None:
    """Make ``--controller name`` available: ``factory(model, options)`` returns a SolverSpec.

    The spec must declare the input ports ``q`` and ``qd`` (in this order) and the output
    port ``tau`` (one joint force per movable joint); ``options`` holds the controller
    options (``kp``, ``kd``, ``target``, ``max-force``, ``max-velocity``, ``end-frame``,
    ``gravity`` …).
    """
    CONTROLLERS[name] = ControllerInfo(name, factory, doc)


def _per_joint(model: RobotModel, value: Any, what: str) -> list[float]:
    n = model.dof
    if isinstance(value, int | float):
        return [float(value)] * n
    values = [float(v) for v in value]
    if len(values) != n:
        raise UsageError(f"{what}: {len(values)} values for {n} joints")
    return values


def gravity_sweeps(model: RobotModel, extra_outward: Sequence[Step] = (), extra_inward: Sequence[Step] = ()):
    """Gravity-compensation sweeps (inputs q, qd) with extra steps appended to each sweep."""
    out = [
        JointStateStep(("q", "qd")),
        PoseStep(),
        AccelerationStep(velocity=False, joint_acceleration=False),
        InertialWrenchStep(velocity=False),
        *extra_outward,
    ]
    inward = [WrenchPropagationStep(), *extra_inward, JointForceOutputStep()]
    return [Sweep(Direction.OUTWARD, out), Sweep(Direction.INWARD, inward)]


class JointPDStep(Step):
    """Inward edge: ``tau ← tau + kp (target − q) − kd qd`` on the blackboard slot ``tau``."""

    name = "joint-pd"
    visits = ("edges",)

    def __init__(self, kp: Sequence[float], kd: Sequence[float], target: Sequence[float]) -> None:
        self.kp, self.kd, self.target = list(kp), list(kd), list(target)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        if not joint.dof:
            return
        i = ctx.coordinate[joint.name]
        out = ctx.data(f"tau_pd_{ctx.ident(joint.name)}", "joint-force", about=joint.name)
        ctx.op(
            "joint-pd",
            {
                "q": ctx.board.get("q", joint.name),
                "qd": ctx.board.get("qd", joint.name),
                "tau": ctx.board.get("tau", joint.name),
                "out": out,
            },
            {"kp": self.kp[i], "kd": self.kd[i], "target": self.target[i]},
            name=f"op_{out}",
            comment=f"{joint.name}: PD around {self.target[i]!r}",
        )
        ctx.board.put("tau", joint.name, out)


class CartesianDampingStep(Step):
    """Node (end frame's body, after :class:`InertialWrenchStep`): add the damping wrench.

    The wrench ``f_d`` the controller wants the end frame to feel is *added* to the body's
    wrench aggregate; RNE's inward propagation then yields ``τ += Jᵀ f_d`` (it subtracts
    external wrenches, ``f = I a − f_ext``, so adding ``f_d`` commands it).
    """

    name = "cartesian-damping"
    visits = ("nodes",)

    def __init__(self, frame: str, max_force: float, max_velocity: float) -> None:
        if max_velocity <= 0.0 or max_force < 0.0:
            raise UsageError("cartesian-damping: max-velocity must be > 0 and max-force >= 0")
        self.frame, self.max_force, self.max_velocity = frame, float(max_force), float(max_velocity)

    def node(self, ctx: SynthContext, body: Body) -> None:
        f = ctx.model.frame(self.frame)
        if body.name != f.body:
            return
        if body.name == ctx.model.root:
            raise UsageError(f"cartesian-damping: the frame {f.name!r} is on the root body")
        b = ctx.ident(body.name)
        fd = ctx.data(f"fd_{b}", "wrench", about=f.name)
        ctx.op(
            "cartesian-damping-wrench",
            {"twist": ctx.board.get("twist", body.name), "wrench": fd},
            {"point": list(f.placement.translation), "max-force": self.max_force, "max-velocity": self.max_velocity},
            name=f"op_{fd}",
            comment=f"{f.name}: damping wrench, F_max {self.max_force} N at v_max {self.max_velocity} m/s",
        )
        aggregate = ctx.board.get("wrench", body.name)
        ctx.op(
            "accumulate-wrench",
            {"aggregate": aggregate, "element": fd},
            name=f"op_{aggregate}_{fd}",
            comment=f"{body.name}: f += damping wrench (commanded like an external force)",
        )


class ZeroTorqueStep(Step):
    """Writes ``tau = 0`` for every joint (port ``tau``)."""

    name = "zero-torque"

    def node(self, ctx: SynthContext, body: Body) -> None:
        if body.name == ctx.model.root:
            names = tuple(j.name for j in ctx.model.movable_joints())
            ctx.port(Port("tau", "out", (len(names),), "joint-force", names))

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        if joint.dof:
            z = ctx.constant(f"tau_{ctx.ident(joint.name)}", "joint-force", 0.0, about=joint.name)
            ctx.op(
                "output",
                {"from": z},
                {"port": "tau", "index": [ctx.coordinate[joint.name]]},
                name=f"out_tau_{ctx.ident(joint.name)}",
            )


def _params(options: dict[str, Any]) -> dict[str, Any]:
    return {"gravity": [float(v) + 0.0 for v in options.get("gravity", DEFAULT_GRAVITY)]}


def _gravity(model: RobotModel, options: dict[str, Any]) -> SolverSpec:
    return SolverSpec("controller", gravity_sweeps(model), {**_params(options), "controller": "gravity"})


def default_target(model: RobotModel) -> list[float]:
    return [float(j.default_position or 0.0) for j in model.movable_joints()]


def _pd(model: RobotModel, options: dict[str, Any]) -> SolverSpec:
    kp = _per_joint(model, options.get("kp", 50.0), "kp")
    kd = _per_joint(model, options.get("kd", 10.0), "kd")
    target = options.get("target")
    target = default_target(model) if target is None else _per_joint(model, target, "target")
    params = {**_params(options), "controller": "pd", "kp": kp, "kd": kd, "target": target}
    return SolverSpec("controller", gravity_sweeps(model, extra_inward=[JointPDStep(kp, kd, target)]), params)


def _cartesian(model: RobotModel, options: dict[str, Any]) -> SolverSpec:
    frame = options.get("end-frame") or default_end_frame(model)
    try:
        model.frame(frame)
    except KeyError:
        raise UsageError(f"cartesian-damping: the model has no frame {frame!r}") from None
    fmax, vmax = float(options.get("max-force", 2.0)), float(options.get("max-velocity", 0.1))
    sweeps = gravity_sweeps(model)
    sweeps[0].steps.insert(2, VelocityStep())
    sweeps[0].steps.append(CartesianDampingStep(frame, fmax, vmax))
    params = {
        **_params(options),
        "controller": "cartesian-damping",
        "end-frame": frame,
        "max-force": fmax,
        "max-velocity": vmax,
    }
    return SolverSpec("controller", sweeps, params)


def _zero(model: RobotModel, options: dict[str, Any]) -> SolverSpec:
    steps = [JointStateStep(("q", "qd")), ZeroTorqueStep()]
    return SolverSpec("controller", [Sweep(Direction.OUTWARD, steps)], {"controller": "zero"})


register_controller("gravity", _gravity, "gravity compensation (default)")
register_controller("pd", _pd, "joint-space PD around a target with gravity compensation")
register_controller("cartesian-damping", _cartesian, "Cartesian damping of the end frame with gravity compensation")
register_controller("zero", _zero, "zero torque")


def controller_spec(model: RobotModel, name: str, options: dict[str, Any] | None = None) -> SolverSpec:
    info = CONTROLLERS.get(name)
    if info is None:
        raise UsageError(f"unknown controller {name!r} (choose from {', '.join(sorted(CONTROLLERS))})")
    return info.factory(model, dict(options or {}))


def synthesize_controller(
    model: RobotModel,
    name: str = "gravity",
    options: dict[str, Any] | None = None,
    *,
    prefix: str | None = None,
    transform: Callable[[str, SolverSpec], SolverSpec] | None = None,
) -> Algorithm:
    """The controller ``name`` as an algorithm ``<prefix>_controller(q, qd, tau)``.

    ``transform(name, spec)`` may return a changed spec (e.g. with a plugin's steps added).
    """
    spec = controller_spec(model, name, options)
    if transform is not None:
        spec = transform(name, spec)
    algorithm = synthesize(model, spec, prefix=prefix)
    names = [p.name for p in algorithm.ports]
    if names != ["q", "qd", "tau"]:
        raise UsageError(f"controller {name!r}: ports {names}, expected q, qd (inputs) and tau (output)")
    return algorithm
