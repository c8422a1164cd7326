"""The built-in solvers, each a :class:`~exsce.synth.framework.SolverSpec` of sweeps.

========  ==================================================================  ==========================
solver    computes                                                            ports
========  ==================================================================  ==========================
fpk       pose of every non-root body and of one frame wrt the root            q → body_pose, frame_pose
fvk       twist of every non-root body (body frame)                            q, qd → body_twist
fak       spatial acceleration of every non-root body (body frame, no g)       q, qd, qdd → body_acc
rne       inverse dynamics (RNE) with gravity                                  q, qd, qdd → tau
rne_fext  RNE with an external wrench on every non-root body                   q, qd, qdd, f_ext → tau
gravity   gravity compensation torques (RNE with qd = qdd = 0)                 q → tau
aba       forward dynamics, articulated-body algorithm, with gravity           q, qd, tau → qdd
crba      joint-space mass matrix (composite rigid bodies), full symmetric     q → M (n×n)
jacobian  LOCAL_WORLD_ALIGNED Jacobian of the end frame, rows [ω; v]           q → J (6×n)
========  ==================================================================  ==========================

``body_pose[k]`` is 12 numbers (rotation column-major, then position) for body
``model.bodies[k + 1]``; twists, accelerations and wrenches are ``[angular; linear]``
(see :mod:`exsce.synth.operators`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from exsce.errors import ModelError, Severity, UsageError
from exsce.ir import Algorithm
from exsce.model.dynamics_check import forward_dynamics_problems, singular_joints
from exsce.model.index import RobotModel
from exsce.synth.dynamics import (
    ArticulatedInitStep,
    ArticulatedInwardStep,
    ArticulatedOutwardStep,
    CompositeInertiaStep,
    JacobianStep,
    TorqueInputStep,
)
from exsce.synth.framework import Direction, SolverSpec, Sweep, synthesize
from exsce.synth.steps import (
    AccelerationStep,
    BodyOutputStep,
    FramePoseStep,
    InertialWrenchStep,
    JointForceOutputStep,
    JointStateStep,
    PoseStep,
    RootPoseStep,
    VelocityStep,
    WrenchPropagationStep,
)

SOLVERS = ("fpk", "fvk", "fak", "rne", "rne_fext", "gravity", "aba", "crba", "jacobian")
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)


def default_end_frame(model: RobotModel) -> str:
    """The frame FPK reports by default: the reference frame of the last body in model order."""
    return model.bodies[-1].reference_frame


def solver_spec(
    model: RobotModel, solver: str, *, gravity: Sequence[float] = DEFAULT_GRAVITY, end_frame: str | None = None
) -> SolverSpec:
    """The sweeps of a built-in solver."""
    params: dict[str, Any] = {"gravity": [float(v) + 0.0 for v in gravity]}
    if solver == "fpk":
        frame = end_frame or default_end_frame(model)
        try:
            model.frame(frame)
        except KeyError:
            raise UsageError(f"fpk: the model has no frame {frame!r}") from None
        params = {"end-frame": frame}
        steps = [
            JointStateStep(("q",)),
            PoseStep(),
            RootPoseStep(),
            BodyOutputStep(
                "pose_root", "body_pose", "pose", 12, "pose wrt the root: rotation column-major, then position"
            ),
            FramePoseStep(frame),
        ]
        return SolverSpec("fpk", [Sweep(Direction.OUTWARD, steps)], params)
    if solver == "fvk":
        steps = [
            JointStateStep(("q", "qd")),
            PoseStep(),
            VelocityStep(),
            BodyOutputStep("twist", "body_twist", "twist", 6, "twist [angular; linear] in the body frame"),
        ]
        return SolverSpec("fvk", [Sweep(Direction.OUTWARD, steps)], {})
    if solver == "fak":
        steps = [
            JointStateStep(),
            PoseStep(),
            VelocityStep(),
            AccelerationStep(gravity=False),
            BodyOutputStep(
                "acc", "body_acc", "acceleration-twist", 6, "spatial acceleration [angular; linear] in the body frame"
            ),
        ]
        return SolverSpec("fak", [Sweep(Direction.OUTWARD, steps)], {})
    if solver in ("rne", "rne_fext"):
        out = [
            JointStateStep(),
            PoseStep(),
            VelocityStep(),
            AccelerationStep(),
            InertialWrenchStep(external=solver == "rne_fext"),
        ]
        inward = [WrenchPropagationStep(), JointForceOutputStep()]
        return SolverSpec(solver, [Sweep(Direction.OUTWARD, out), Sweep(Direction.INWARD, inward)], params)
    if solver == "gravity":
        out = [
            JointStateStep(("q",)),
            PoseStep(),
            AccelerationStep(velocity=False, joint_acceleration=False),
            InertialWrenchStep(velocity=False),
        ]
        inward = [WrenchPropagationStep(), JointForceOutputStep()]
        return SolverSpec("gravity", [Sweep(Direction.OUTWARD, out), Sweep(Direction.INWARD, inward)], params)
    if solver == "aba":
        out = [JointStateStep(("q", "qd")), TorqueInputStep(), PoseStep(), VelocityStep(), ArticulatedInitStep()]
        sweeps = [
            Sweep(Direction.OUTWARD, out),
            Sweep(Direction.INWARD, [ArticulatedInwardStep()]),
            Sweep(Direction.OUTWARD, [ArticulatedOutwardStep()]),
        ]
        return SolverSpec("aba", sweeps, params)
    if solver == "crba":
        sweeps = [
            Sweep(Direction.OUTWARD, [JointStateStep(("q",)), PoseStep()]),
            Sweep(Direction.INWARD, [CompositeInertiaStep()]),
        ]
        return SolverSpec("crba", sweeps, {})
    if solver == "jacobian":
        frame = end_frame or default_end_frame(model)
        try:
            model.frame(frame)
        except KeyError:
            raise UsageError(f"jacobian: the model has no frame {frame!r}") from None
        steps = [JointStateStep(("q",)), PoseStep(), RootPoseStep(), JacobianStep(frame)]
        return SolverSpec(
            "jacobian", [Sweep(Direction.OUTWARD, steps)], {"end-frame": frame, "reference": "LOCAL_WORLD_ALIGNED"}
        )
    raise UsageError(f"unknown solver {solver!r} (choose from {', '.join(SOLVERS)})")


#: Solvers that divide by the joints' articulated inertias (need a regular mass matrix).
NEEDS_REGULAR_MASS_MATRIX = ("aba",)


def solvers_defined_for(model: RobotModel, solvers: Sequence[str], required_by: str | None = None) -> list[str]:
    """``solvers`` without those undefined for ``model`` (ABA when its mass matrix is singular).

    ``required_by``: why they are needed (a clause such as "the solver aba was requested");
    then their absence is an error naming the joints and the cause (:class:`ModelError`). The
    warning at load time (:mod:`exsce.model.dynamics_check`) already told the user.
    """
    wanted = [s for s in solvers if s in NEEDS_REGULAR_MASS_MATRIX]
    if not wanted and required_by is None:
        return list(solvers)
    if not singular_joints(model):
        return list(solvers)
    if required_by is not None:
        note = f"; {required_by}"
        file = ", ".join(model.sources)
        raise ModelError(
            forward_dynamics_problems(model, lambda j: (file, f"joint '{j.name}'"), severity=Severity.ERROR, note=note)
        )
    return [s for s in solvers if s not in NEEDS_REGULAR_MASS_MATRIX]


def synthesize_solver(
    model: RobotModel,
    solver: str,
    *,
    prefix: str | None = None,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    end_frame: str | None = None,
) -> Algorithm:
    """Synthesize a built-in solver for ``model`` (see the table above); a floating base or mimic
    joints raise :class:`~exsce.errors.UsageError` (the compact code shape generates those)."""
    from exsce.model.floating import require_fixed_base

    require_fixed_base(
        model,
        f"the unrolled synthesis of {solver} (code shape 'unrolled')",
        "the compact code shape generates them (--code-shape compact, or auto)",
    )
    return synthesize(model, solver_spec(model, solver, gravity=gravity, end_frame=end_frame), prefix=prefix)
