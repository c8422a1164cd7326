"""The MuJoCo MJCF world: the plan's static geoms, each object instance as a body tree, and the robot.

The plan's geoms come from :func:`exsce.env.outputs.worlds.mjcf_text`; each object instance is a body tree
(:func:`~exsce.env.world.mjcf_robot.robot_mjcf_body` with the object's own box/cylinder/sphere/mesh geoms,
joint ``ref`` = its state, so ``qpos0`` after ``mj_resetData`` is the state), and the robot (joint names
unprefixed). Object bodies and joints are named ``<instance>/<name>``. World geoms use
``contype=1 conaffinity=2``, the robot ``2/1`` (see :mod:`exsce.env.world.mjcf_robot`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from exsce.env.outputs.worlds import mjcf_text
from exsce.env.world.mjcf_robot import (
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    indent_text,
    num,
    nums,
    quat,
    robot_mjcf_body,
)
from exsce.env.world.objects import Shape
from exsce.env.world.world import Instance, World
from exsce.model.index import Body


def _mjcf_geom(shape: Shape, name: str) -> ET.Element:
    g = ET.Element("geom", {"name": name})
    if shape.kind == "box":
        g.set("type", "box")
        g.set("size", nums(np.asarray(shape.size) / 2))
    elif shape.kind == "cylinder":
        g.set("type", "cylinder")
        g.set("size", nums([shape.size[0], shape.size[1] / 2]))
    elif shape.kind == "sphere":
        g.set("type", "sphere")
        g.set("size", num(shape.size[0]))
    else:  # meshes are not embedded: a small sphere marks them (MJCF needs the file)
        g.set("type", "sphere")
        g.set("size", "0.01")
    p, q = shape.pose[:3, 3], quat(shape.pose[:3, :3])
    if np.any(p != 0):
        g.set("pos", nums(p))
    if not np.array_equal(q, [1.0, 0.0, 0.0, 0.0]):
        g.set("quat", nums(q))
    g.set("contype", str(WORLD_CONTYPE))
    g.set("conaffinity", str(WORLD_CONAFFINITY))
    g.set("rgba", "0.7 0.55 0.3 1")
    return g


def _instance_body(inst: Instance) -> ET.Element:
    by_body: dict[str, list[Shape]] = {}
    for s in inst.object.shapes:
        by_body.setdefault(s.body, []).append(s)

    def geoms(body: Body, name: str) -> list[ET.Element]:
        return [_mjcf_geom(s, f"{name}/g{k}") for k, s in enumerate(by_body.get(body.name, []))]

    return robot_mjcf_body(inst.object.model, mount=inst.pose, q0=inst.q0, prefix=f"{inst.name}/", geoms=geoms)


def world_mjcf(world: World) -> str:
    """The MJCF text of the world (deterministic)."""
    root = ET.fromstring(mjcf_text(world.geometry))
    root.set("model", world.name)
    compiler = root.find("compiler")
    assert compiler is not None
    compiler.set("inertiafromgeom", "false")
    for d in root.iter("default"):
        for g in d.findall("geom"):
            g.set("contype", str(WORLD_CONTYPE))
            g.set("conaffinity", str(WORLD_CONAFFINITY))
    option = ET.Element("option", {"gravity": "0 0 -9.81", "timestep": "0.001"})
    root.insert(1, option)
    body = root.find("worldbody")
    assert body is not None
    for inst in world.instances:
        body.append(_instance_body(inst))
    body.append(robot_mjcf_body(world.robot, mount=world.robot_mount, q0=world.robot_q0))
    return indent_text(root)
