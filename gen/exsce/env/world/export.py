"""World exports written together: the MuJoCo world (:mod:`exsce.env.world.export_mjcf`) and the Gazebo
world with the plan's Gazebo model (:mod:`exsce.env.world.export_sdf`), all or nothing."""

from __future__ import annotations

from pathlib import Path

from exsce.env.outputs.sdf_check import check_sdf
from exsce.env.outputs.worlds import sdf_model_files
from exsce.env.world.export_mjcf import world_mjcf, world_mjcf_files
from exsce.env.world.export_sdf import world_sdf, world_sdf_files
from exsce.env.world.mjcf_compile import compile_mjcf
from exsce.env.world.world import World
from exsce.errors import ModelError, Problem

__all__ = ["world_mjcf", "world_sdf", "write_world"]


def write_world(world: World, out: Path) -> list[Path]:
    """``mujoco/<world>.xml`` (+ ``mujoco/meshes/<world>/``), ``gazebo/worlds/<world>.world`` (+ its meshes,
    ``gazebo/models/<world>-meshes/``) and the plan's Gazebo model, all or nothing. MuJoCo compiles the MJCF
    first and the Gazebo world is checked against the SDFormat 1.7 spec and by libsdformat when it is
    installed (:func:`exsce.env.outputs.sdf_check.check_sdf`): a refusal raises :class:`ModelError` with
    the engine's or checker's messages, nothing written."""
    from exsce.output import write_tree

    mjcf = world_mjcf_files(world)
    xml = f"mujoco/{world.name}.xml"
    compile_mjcf(mjcf.text, mjcf.assets, file=world.file, node=xml)
    sdf_world = f"gazebo/worlds/{world.name}.world"
    text, sdf_meshes = world_sdf_files(world)
    gazebo = {**sdf_model_files(world.geometry), **sdf_meshes, sdf_world: text}
    _, refused = check_sdf(gazebo, [sdf_world], "gazebo/models")
    if refused:
        raise ModelError([Problem(world.file, doc, msg) for doc, msgs in refused.items() for msg in msgs])
    files = {
        **gazebo,
        xml: mjcf.text,
        **{f"mujoco/{rel}": data for rel, data in mjcf.assets.items()},
    }
    return write_tree(out, files, prune=(f"mujoco/meshes/{world.name}", f"gazebo/models/{world.name}-meshes"))
