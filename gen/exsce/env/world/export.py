"""World exports written together: the MuJoCo world (:mod:`exsce.env.world.export_mjcf`) and the Gazebo
world with the plan's Gazebo model (:mod:`exsce.env.world.export_sdf`), all or nothing."""

from __future__ import annotations

from pathlib import Path

from exsce.env.outputs.worlds import sdf_model_files
from exsce.env.world.export_mjcf import world_mjcf, world_mjcf_files
from exsce.env.world.export_sdf import world_sdf
from exsce.env.world.mjcf_compile import compile_mjcf
from exsce.env.world.world import World

__all__ = ["world_mjcf", "world_sdf", "write_world"]


def write_world(world: World, out: Path) -> list[Path]:
    """``mujoco/<world>.xml`` (+ ``mujoco/meshes/<world>/``), ``gazebo/worlds/<world>.world`` and the plan's
    Gazebo model, all or nothing; MuJoCo compiles the MJCF first (its refusal: :class:`ModelError`, nothing
    written)."""
    from exsce.output import write_tree

    mjcf = world_mjcf_files(world)
    xml = f"mujoco/{world.name}.xml"
    compile_mjcf(mjcf.text, mjcf.assets, file=world.file, node=xml)
    files = {
        **sdf_model_files(world.geometry),
        xml: mjcf.text,
        **{f"mujoco/{rel}": data for rel, data in mjcf.assets.items()},
        f"gazebo/worlds/{world.name}.world": world_sdf(world),
    }
    return write_tree(out, files, prune=(f"mujoco/meshes/{world.name}",))
