"""Target drivers: build a target project (cached) and run a :class:`~exsce.bdd.run.recording.RunPlan` on it."""

from __future__ import annotations

from typing import Any

from exsce.bdd.run.recording import Driver, DriverSetup
from exsce.errors import Problem, UsageError

TARGETS = ("sim", "mujoco", "kinova_gen3")


def target_problems(target: str, world: Any) -> list[Problem]:
    """What ``target`` cannot take of a loaded world, as problems of the world file (checked before any job
    runs, :mod:`exsce.bdd.run.preflight`).

    sim and mujoco take any robot of a world (mimic joints, a floating base: their controllers act on the
    driven coordinates); mujoco simulates the world's MJCF, which MuJoCo must compile with every robot joint
    in it (:func:`exsce.codegen.mujoco.check_world`, as its build does); kinova_gen3 drives the embedded
    Gen3 as shipped (its mock simulates that arm).
    """
    from exsce.env.world.robot_entry import RobotEntry, is_embedded, unsupported

    entry = world.robot_entry or RobotEntry(world.robot, list(world.robot_files))
    consumer = f"the {target} target"
    problems: list[Problem] = []
    if target == "kinova_gen3":
        problems = unsupported(world.file, entry, consumer, "the sim and mujoco targets")
    if target == "kinova_gen3" and entry.gripper is not None and entry.mounted is not None:
        problems = _gen3_tool_problems(world, entry)
    elif target == "kinova_gen3" and not problems and not is_embedded(world.robot):
        m = world.robot
        chosen = sorted(entry.options)
        if entry.files or not chosen:
            key, why = entry.source, f"robot {m.name} ({m.dof} joint coordinates)"
        else:
            key, why = f"robot.{chosen[0]}", f"the embedded arm with {', '.join(chosen)} changed"
        problems.append(
            Problem(
                world.file,
                key,
                f"{consumer} drives the embedded Kinova Gen3 7-DoF as shipped (its mock simulates that arm), "
                f"not {why}: run this world on sim or mujoco",
            )
        )
    if target == "mujoco" and not problems:
        problems += _mujoco_problems(world)
    return problems


def _gen3_tool_problems(world: Any, entry: Any) -> list[Problem]:
    """kinova_gen3 takes the embedded Gen3 with a parallel-jaw gripper: the arm's 7 actuators (the fingers held in
    its controller's model, :func:`exsce.codegen.kinova_gen3.controlled_model`) and the gripper's channel."""
    from exsce.env.world.robot_entry import embedded_robot

    arm = {j.name for j in embedded_robot().movable_joints()}
    tool = set(entry.mounted.names["joint"].values())
    others = [j.name for j in world.robot.movable_joints() if j.name not in arm and j.name != entry.gripper.joint]
    if entry.files or others or not arm <= {j.name for j in world.robot.movable_joints()} - tool:
        return [
            Problem(
                world.file,
                entry.source,
                "the kinova_gen3 target drives the embedded Kinova Gen3 7-DoF with at most a parallel-jaw gripper "
                f"(its mock simulates that arm), not robot {world.robot.name}: run this world on sim or mujoco",
            )
        ]
    return []


def _mujoco_problems(world: Any) -> list[Problem]:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return [Problem("", "", "the mujoco target needs the 'mujoco' Python package (pip install mujoco)")]
    from exsce.codegen.mujoco import MujocoWorld, check_world
    from exsce.env.world.export_mjcf import world_mjcf_files
    from exsce.errors import ExsceError

    try:  # as the build does: the MJCF with its meshes, compiled by MuJoCo, every robot joint in it
        files = world_mjcf_files(world)
        check_world(MujocoWorld(world.file, files.text, world.robot, list(world.robot_q0), files.assets))
    except ExsceError as exc:  # "<world file>: what MuJoCo found", or a mesh not found (the URDF's problem)
        return [
            Problem(p.file or world.file, p.node, f"the mujoco target: {line.removeprefix(f'{world.file}: ')}")
            for p in exc.problems
            for line in p.message.splitlines()
        ]
    return []


def open_driver(target: str, setup: DriverSetup) -> Driver:
    """The driver of ``target`` (imported on demand: mujoco and zenoh load only when used)."""
    if target == "sim":
        from exsce.bdd.run.drivers.sim import SimDriver

        return SimDriver(setup)
    if target == "mujoco":
        from exsce.bdd.run.drivers.mujoco import MujocoDriver

        return MujocoDriver(setup)
    if target == "kinova_gen3":
        from exsce.bdd.run.drivers.gen3 import Gen3Driver

        return Gen3Driver(setup)
    raise UsageError(f"unknown scenario target {target!r} (choose from {', '.join(TARGETS)})")
