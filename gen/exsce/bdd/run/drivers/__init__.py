"""Target drivers: build a target project (cached) and run a :class:`~exsce.bdd.run.recording.RunPlan` on it."""

from __future__ import annotations

from exsce.bdd.run.recording import Driver, DriverSetup
from exsce.errors import UsageError

TARGETS = ("sim", "mujoco", "kinova_gen3")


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
