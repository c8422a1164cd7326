"""The kinova_gen3 target: generated solvers + the Gen3 robot interface + its control loop.

The project written into ``DIR``:

```
DIR/CMakeLists.txt            builds DIR/build/main
DIR/solvers/                  the generated solvers and controller (on its own: the sim target
                              running the same controller against a simulated arm)
DIR/robif/kinova_gen3/        the Gen3 robot interface (C99; copied from exsce.targets)
DIR/robot.conf                limits of the model, read with ``main --config robot.conf``
DIR/robif/kinova_gen3/exsce_gen3_model_limits.h
                              the same limits compiled into ``main``: configuration may only
                              tighten them (``--allow-loosening-limits`` overrides, loudly)
DIR/src/gen3_law.c            the laws of the robot interface from the solvers: the controller
                              law of ``targets/kinova_gen3/gen3_law.h`` (the trajectory module's
                              set-point each cycle, then the controller with it and the
                              parameters), and when the model's C prefix is not ``gen3`` the
                              ``gen3_gravity`` adapter
```

``main`` is the robot interface's control loop (``targets/kinova_gen3/gen3_hold.c``):
read the measured state, compute the command of the control law (``--law gravity``: the
generated gravity compensation; ``--law controller``: the generated controller chosen with
``controller``, see :mod:`exsce.synth.controllers`, tracking the set-point of ``--trajectory FILE``,
``--target q1,...,q7`` and the targets published over zenoh), send it in the same cycle. See
``targets/kinova_gen3/README.md`` for its options, the wire format and the HIL bridge.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

from exsce import __version__
from exsce.codegen.project import _env, model_prefix, project_files
from exsce.errors import UsageError
from exsce.model.gripper import GripperSpec
from exsce.model.index import RobotModel
from exsce.output import write_tree
from exsce.synth.solvers import DEFAULT_GRAVITY
from exsce.targets import target_files

#: Actuators of a Kinova Gen3 7-DoF.
GEN3_JOINTS = 7
#: The Gen3's low-level cycle (1 kHz, the mock's step): the step the controller's joint-limit stage assumes.
GEN3_CYCLE = 0.001
#: Kinova Gen3 7-DoF hardware limits (ros2_kortex gen3_macro.xacro), used for a joint whose
#: model gives none: N·m and rad/s (80 °/s large actuators 1-4, 70 °/s small actuators 5-7).
GEN3_TORQUE_LIMITS = (39.0, 39.0, 39.0, 39.0, 9.0, 9.0, 9.0)
GEN3_VELOCITY_LIMITS = (1.3963, 1.3963, 1.3963, 1.3963, 1.2218, 1.2218, 1.2218)
#: The largest values the robot interface parses (exsce_gen3.c): N·m, rad/s.
_PARSE_MAX = (1000.0, 100.0)


def model_limits(model: RobotModel) -> tuple[list[float], list[float]]:
    """Per-joint torque (N·m) and velocity (rad/s) limits of ``model`` for the Gen3 robot interface.

    A joint without a positive finite limit gets the Gen3 hardware limit of its actuator.
    """
    torque: list[float] = []
    velocity: list[float] = []
    for i, j in enumerate(model.movable_joints()):
        for value, fallback, out, top in (
            (j.limits.effort, GEN3_TORQUE_LIMITS[i], torque, _PARSE_MAX[0]),
            (j.limits.velocity, GEN3_VELOCITY_LIMITS[i], velocity, _PARSE_MAX[1]),
        ):
            ok = value is not None and math.isfinite(value) and value > 0
            out.append(min(float(value), top) if ok else fallback)  # type: ignore[arg-type]
    return torque, velocity


def controlled_model(model: RobotModel, gripper: GripperSpec | None, q0: Sequence[float]) -> RobotModel:
    """The model whose 7 actuators the kinova_gen3 target drives: ``model`` itself, or with a gripper (the
    Gen3 + a parallel-jaw tool) the arm with the fingers held at their opening in ``q0`` (the composed model's
    coordinates): the tool's mass and inertia on the wrist (:func:`exsce.model.freeze.freeze_joints`); the
    finger coordinate travels on the gripper channel, not as an actuator."""
    if gripper is None:
        return model
    from exsce.model.freeze import freeze_joints

    names = [j.name for j in model.movable_joints()]
    opening = float(q0[names.index(gripper.joint)]) if len(q0) == len(names) else gripper.open
    return freeze_joints(model, {gripper.joint: opening})


def _limits_config(model: RobotModel) -> str:
    torque, velocity = model_limits(model)
    lines = [
        f"# Limits of the model '{model.name}' for the kinova_gen3 robot interface (SI units).",
        "# main --config robot.conf reads them; command-line options override them. main has the",
        "# same limits compiled in: configuration may only lower them (--allow-loosening-limits overrides).",
        "torque-limits = " + ",".join(repr(t) for t in torque),
        "velocity-limits = " + ",".join(repr(v) for v in velocity),
    ]
    return "\n".join(lines) + "\n"


def _comment_safe(text: str) -> str:
    """``text`` fit for a C comment: printable ASCII, no ``*/``."""
    return "".join(c if c.isprintable() and c.isascii() else "?" for c in text).replace("*/", "*?/")


def _model_limits_header(model: RobotModel) -> str:
    """``exsce_gen3_model_limits.h`` with the model's limits (replaces the Gen3 hardware default)."""
    torque, velocity = model_limits(model)
    printable = _comment_safe(model.name)
    name = printable.replace("\\", "\\\\").replace('"', '\\"')
    return (
        f"/* Generated by exsce-gen {__version__}: the limits of the model '{printable}', compiled into the\n"
        " * kinova_gen3 robot interface. Configuration may only tighten them (--allow-loosening-limits\n"
        " * overrides, with a warning); a joint without a limit in the model has the Gen3 hardware limit. */\n"
        "#ifndef EXSCE_GEN3_MODEL_LIMITS_H\n#define EXSCE_GEN3_MODEL_LIMITS_H\n\n"
        f'#define EXSCE_GEN3_MODEL_NAME "model {name}"\n'
        "/* N.m, joints 1..7 */\n"
        f"#define EXSCE_GEN3_MODEL_TORQUE_LIMITS {{{', '.join(repr(t) for t in torque)}}}\n"
        "/* rad/s, joints 1..7 */\n"
        f"#define EXSCE_GEN3_MODEL_VELOCITY_LIMITS {{{', '.join(repr(v) for v in velocity)}}}\n\n"
        "#endif\n"
    )


def generate_kinova_gen3_project(
    model: RobotModel,
    out_dir: Path | str = "exsce-out",
    *,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    trig: str = "batch",
    controller: str = "gravity",
    controller_options: dict | None = None,
    gripper: GripperSpec | None = None,
    end_frame: str | None = None,
) -> list[Path]:
    """Write the kinova_gen3 project for ``model`` (a 7-DoF arm) into ``out_dir``.

    ``gripper``: the parallel-jaw gripper the arm carries (its coordinate held in ``model``,
    :func:`controlled_model`): ``main --gripper`` commands it on the gripper channel. ``end_frame``: the
    frame of the forward kinematics (the Cartesian goal of ``--pose``; default the model's last body).
    Generation happens in memory first; returns the written paths (sorted).
    """
    from exsce.model.floating import require_fixed_base

    require_fixed_base(model, "the kinova_gen3 target")
    if model.dof != GEN3_JOINTS:
        raise UsageError(
            f"the kinova_gen3 target drives {GEN3_JOINTS} actuators, but the model '{model.name}' has {model.dof} "
            "joint coordinates"
        )
    prefix = model_prefix(model)
    files = {f"robif/kinova_gen3/{rel}": text for rel, text in target_files("kinova_gen3").items()}
    adapter = "${CMAKE_CURRENT_SOURCE_DIR}/src/gen3_law.c"
    files["robot.conf"] = _limits_config(model)
    files["robif/kinova_gen3/exsce_gen3_model_limits.h"] = _model_limits_header(model)
    files["CMakeLists.txt"] = _env.get_template("kinova_gen3/CMakeLists.txt.j2").render(
        version=__version__,
        model=model.name,
        prefix=prefix,
        library=f"{prefix}_solvers",
        adapter=adapter,
        controller=controller,
    )
    # The solvers and the controller, generated as the sim target; one tree, written once.
    solvers = project_files(
        model,
        "gravity",
        "sim",
        gravity=gravity,
        trig=trig,
        controller=controller,
        controller_options=controller_options,
        end_frame=end_frame,
    )
    files.update({f"solvers/{rel}": text for rel, text in solvers.items()})
    files["src/gen3_law.c"] = _law_source(model, prefix, solvers, gripper)
    return write_tree(out_dir, files)


def _law_source(model: RobotModel, prefix: str, solvers: dict[str, str], gripper: GripperSpec | None = None) -> str:
    """``src/gen3_law.c``: gen3_law.h over the generated trajectory module and controller (the
    parameter members read from the controller's IR)."""
    ir = json.loads(solvers[f"ir/{prefix}_controller.ir.json"])
    params = [
        {"name": port["name"].split(".", 1)[1], "n": int(math.prod(port["shape"]))}
        for port in ir["ports"]
        if port["name"].startswith("params.")
    ]
    # a controller reading a pose set-point gets the Cartesian goal (--pose) and the sim main's set-point ramp
    read = {port["name"] for port in ir["ports"]}
    pose_ramp = "setpoint.pose" in read and f"src/{prefix}_fpk.c" in solvers
    return _env.get_template("kinova_gen3/gen3_law.c.j2").render(
        version=__version__,
        model=_comment_safe(model.name),
        prefix=prefix,
        params=params,
        max_values=max([GEN3_JOINTS, 12 if pose_ramp else 0, *(p["n"] for p in params)]),
        gravity_adapter=prefix != "gen3",
        joint_limits=f"include/{prefix}_joint_limits.h" in solvers,
        limit_step=repr(GEN3_CYCLE),
        pose_ramp=pose_ramp,
        ramp_twist=pose_ramp and "setpoint.twist" in read,
        fpk_fn=f"{prefix}_fpk",
        nbodies=max(1, len(model.bodies) - 1),
        gripper=None
        if gripper is None
        else {
            "joint": _comment_safe(gripper.joint),
            **{k: repr(float(getattr(gripper, k))) for k in ("open", "closed", "max_speed", "max_force")},
        },
    )
