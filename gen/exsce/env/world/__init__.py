"""Worlds: a floor plan, articulated objects placed in it with their states, and the mounted robot."""

from exsce.env.world.export import world_mjcf, world_sdf, write_world
from exsce.env.world.world import Instance, World, load_world

__all__ = ["Instance", "World", "load_world", "world_mjcf", "world_sdf", "write_world"]
