"""World exports written together: the MuJoCo world (:mod:`exsce.env.world.export_mjcf`) and the Gazebo
world with the plan's Gazebo model (:mod:`exsce.env.world.export_sdf`), all or nothing."""

from __future__ import annotations

from pathlib import Path

from exsce.env.outputs.sdf_check import check_sdf
from exsce.env.outputs.worlds import sdf_model_files
from exsce.env.world.export_mjcf import world_mjcf
from exsce.env.world.export_sdf import world_sdf
from exsce.env.world.world import World
from exsce.errors import ModelError, Problem

__all__ = ["world_mjcf", "world_sdf", "write_world"]


def write_world(world: World, out: Path) -> list[Path]:
    """``mujoco/<world>.xml``, ``gazebo/worlds/<world>.world`` and the plan's Gazebo model, all or nothing.

    The Gazebo world is checked first, against the SDFormat 1.7 spec and by libsdformat when it is installed
    (:func:`exsce.env.outputs.sdf_check.check_sdf`); a refused world raises :class:`ModelError` with the
    checkers' messages and nothing is written.
    """
    from exsce.output import write_tree

    sdf_world = f"gazebo/worlds/{world.name}.world"
    gazebo = {**sdf_model_files(world.geometry), sdf_world: world_sdf(world)}
    _, refused = check_sdf(gazebo, [sdf_world], "gazebo/models")
    if refused:
        raise ModelError([Problem(world.file, doc, msg) for doc, msgs in refused.items() for msg in msgs])
    files = {**gazebo, f"mujoco/{world.name}.xml": world_mjcf(world)}
    return write_tree(out, files, prune=())
