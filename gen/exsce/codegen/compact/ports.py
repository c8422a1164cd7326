"""The ports of a built-in solver without synthesizing it (synthesis of CRBA is quadratic in the joints).

They are those the synthesis steps declare (:mod:`exsce.synth.steps`, :mod:`exsce.synth.dynamics`), in
the same order; ``tests/test_compact_shape.py`` checks them against the synthesized algorithms.
"""

from __future__ import annotations

from collections.abc import Sequence

from exsce.ir import Algorithm, Port
from exsce.model.index import JointType, RobotModel
from exsce.synth.solvers import DEFAULT_GRAVITY, solver_spec

_QUANTITY = {"q": "joint-position", "qd": "joint-velocity", "qdd": "joint-acceleration"}


def compact_signature_algorithm(
    model: RobotModel,
    solver: str,
    *,
    prefix: str,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    end_frame: str | None = None,
) -> Algorithm:
    """An :class:`Algorithm` with the name, solver, model, parameters and ports of the synthesized
    built-in ``solver`` (``parameters["code-shape"] = "compact"``), no data blocks, no schedule."""
    spec = solver_spec(model, solver, gravity=gravity, end_frame=end_frame)
    q_names: list[str] = []
    joints_list: list[str] = []
    for j in model.movable_joints():
        if j.type is JointType.FLOATING:  # Pinocchio's free-flyer coordinates (notes in docs/code-shapes.md)
            q_names += [f"{j.name}.{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
            joints_list += [f"{j.name}.{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
        else:
            q_names.append(j.name)
            joints_list.append(j.name)
    joints = tuple(joints_list)
    bodies = tuple(b.name for b in model.bodies[1:])
    n, nb = len(joints), len(bodies)

    def state(*kinds: str) -> list[Port]:
        return [
            Port(k, "in", (len(q_names),), _QUANTITY[k], tuple(q_names))
            if k == "q"
            else Port(k, "in", (n,), _QUANTITY[k], joints)
            for k in kinds
        ]

    tau = Port("tau", "out", (n,), "joint-force", joints)
    ports: list[Port]
    if solver == "fpk":
        f = model.frame(spec.parameters["end-frame"])
        ports = [
            *state("q"),
            Port(
                "body_pose", "out", (nb, 12), "pose", bodies, "pose wrt the root: rotation column-major, then position"
            ),
            Port(
                "frame_pose",
                "out",
                (12,),
                "pose",
                (f.name,),
                f"pose of {f.name} wrt {model.root}: rotation column-major, then position",
            ),
        ]
    elif solver == "fvk":
        ports = [
            *state("q", "qd"),
            Port("body_twist", "out", (nb, 6), "twist", bodies, "twist [angular; linear] in the body frame"),
        ]
    elif solver == "fak":
        what = "spatial acceleration [angular; linear] in the body frame"
        ports = [*state("q", "qd", "qdd"), Port("body_acc", "out", (nb, 6), "acceleration-twist", bodies, what)]
    elif solver == "rne":
        ports = [*state("q", "qd", "qdd"), tau]
    elif solver == "rne_fext":
        what = "external wrench on each body: [torque; force] in the body frame, about its origin"
        ports = [*state("q", "qd", "qdd"), Port("f_ext", "in", (nb, 6), "wrench", bodies, what), tau]
    elif solver == "gravity":
        ports = [*state("q"), tau]
    elif solver == "aba":
        ports = [
            *state("q", "qd"),
            Port("tau", "in", (n,), "joint-force", joints),
            Port("qdd", "out", (n,), "joint-acceleration", joints),
        ]
    elif solver == "crba":
        ports = [*state("q"), Port("M", "out", (n, n), "joint-space-inertia", joints, "M[i][j], symmetric")]
    elif solver == "jacobian":
        f = model.frame(spec.parameters["end-frame"])
        what = f"LOCAL_WORLD_ALIGNED Jacobian of {f.name}: rows [angular; linear] in root axes, columns joints"
        ports = [*state("q"), Port("J", "out", (6, n), "jacobian", ("wx", "wy", "wz", "vx", "vy", "vz"), what)]
    else:  # pragma: no cover - solver_spec rejects it first
        raise ValueError(solver)
    parameters = {**spec.parameters, "code-shape": "compact"}
    return Algorithm(f"{prefix}_{solver}", solver, model.name, parameters, ports)
