"""The MuJoCo MJCF world: the plan's static geoms, each object instance as a body tree, and the robot.

The plan's geoms come from :func:`exsce.env.outputs.worlds.mjcf_text`; each object instance is a body tree
(:func:`~exsce.env.world.mjcf_robot.robot_mjcf_body` with the object's own box/cylinder/sphere/mesh geoms,
joint ``ref`` = its state, so ``qpos0`` after ``mj_resetData`` is the state), and the robot (joint names
unprefixed; the naming rule of :mod:`exsce.env.world.mjcf_robot`: a massless root ``world`` merged into
MuJoCo's world body, a taken body or geom name renamed). Object bodies and joints are named
``<instance>/<name>``, their geoms ``<instance>/<body>/g<k>``; a free instance's root body gets a
``<freejoint>`` named after the instance and its geoms the contact settings of a grasp (free objects'
``contype=1 conaffinity=3``, ``condim`` 4, their friction, priority 2; a tool's pads ``condim`` 4, friction 1,
priority 1; elliptic cones and ``impratio`` 10 where something can be grasped: ``docs/worlds.md``,
"Grasping"). World geoms use ``contype=1 conaffinity=2``,
the robot ``2/1``, the floors (each space's ``<space>-floor``) ``1/4`` and the bodies a planar base carries on
the floor ``2/0``, so that a mobile base stands on the floor without touching it (see
:mod:`exsce.env.world.mjcf_robot`).

Meshes (the robot's URDF meshes, objects' ``MeshGeometry``) are files ``meshes/<world>/<name>.stl`` beside
the XML (:mod:`exsce.env.world.mjcf_meshes`); :func:`world_mjcf_files` returns them with the text. An
object's mesh ``mesh-uri`` is a path relative to its object file, ``file://`` or ``package://`` (found as
a URDF's, :mod:`exsce.model.link_geometry`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from exsce.env.outputs.worlds import mjcf_text
from exsce.env.world.mjcf_meshes import MeshAssets
from exsce.env.world.mjcf_robot import (
    FLOOR_CONAFFINITY,
    FLOOR_CONTYPE,
    FREE_CONAFFINITY,
    FREE_CONTYPE,
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    MjcfFiles,
    document_names,
    indent_text,
    mesh_geoms,
    mimic_equality,
    num,
    nums,
    quat,
    robot_mjcf_body,
    robot_mjcf_elements,
)
from exsce.env.world.objects import Shape
from exsce.env.world.world import Instance, World
from exsce.errors import ModelError, Problem
from exsce.model.index import Body, JointType
from exsce.model.link_geometry import package_search_path, resolve_mesh

_RGBA = "0.7 0.55 0.3 1"
_FREE_RGBA = "0.3 0.55 0.8 1"

#: Every world's options.
OPTION = {"gravity": "0 0 -9.81", "timestep": "0.001"}
#: The grasp options (docs/worlds.md, "Grasping"), in a world where something can be grasped (a free object,
#: or a robot with a tool): elliptic friction cones, friction 10 times stiffer than the normal direction
#: (``impratio``), no no-slip pass. Other worlds keep MuJoCo's pyramidal cones: with elliptic ones the
#: kitchen door story's push stalls at 1.51 rad of the 1.6 it needs (the arm's links stick to the leaf).
GRASP_OPTION = {"cone": "elliptic", "impratio": "10"}
#: Contact dimension of free objects and a gripper's pads: sliding and torsional friction.
CONDIM = 4
#: Torsional and rolling friction coefficients (m; MuJoCo's defaults) next to the sliding one.
TORSIONAL, ROLLING = 0.005, 0.0001
#: A gripper pad's sliding friction (rubber-like).
PAD_FRICTION = 1.0
#: Contact priorities: a free object's own surface decides its contacts (with pads, tables, floors); a pad's
#: decides its contacts with everything else (a handle, a table); the rest keeps MuJoCo's rule (priority 0).
FREE_PRIORITY, PAD_PRIORITY = 2, 1
#: The name of the gripper's actuator (targets/mujoco and the HIL mock find it by this name).
GRIPPER_ACTUATOR = "exsce_gripper"


def friction_text(sliding: float) -> str:
    """``friction`` of a geom: sliding, :data:`TORSIONAL`, :data:`ROLLING`."""
    return nums([sliding, TORSIONAL, ROLLING])


def _mjcf_geom(shape: Shape, name: str, free: float | None = None) -> ET.Element:
    g = ET.Element("geom", {"name": name})
    if shape.kind == "box":
        g.set("type", "box")
        g.set("size", nums(np.asarray(shape.size) / 2))
    elif shape.kind == "cylinder":
        g.set("type", "cylinder")
        g.set("size", nums([shape.size[0], shape.size[1] / 2]))
    else:
        g.set("type", "sphere")
        g.set("size", num(shape.size[0]))
    p, q = shape.pose[:3, 3], quat(shape.pose[:3, :3])
    if np.any(p != 0):
        g.set("pos", nums(p))
    if not np.array_equal(q, [1.0, 0.0, 0.0, 0.0]):
        g.set("quat", nums(q))
    _contact(g, free)
    return g


def _contact(g: ET.Element, free: float | None) -> None:
    """A world geom's collision bits and colour; a free object's (``free``: its friction) contact settings."""
    if free is None:
        g.set("contype", str(WORLD_CONTYPE))
        g.set("conaffinity", str(WORLD_CONAFFINITY))
        g.set("rgba", _RGBA)
        return
    g.set("contype", str(FREE_CONTYPE))
    g.set("conaffinity", str(FREE_CONAFFINITY))
    g.set("condim", str(CONDIM))
    g.set("friction", friction_text(free))
    g.set("priority", str(FREE_PRIORITY))
    g.set("rgba", _FREE_RGBA)


def _mesh_geoms(
    inst: Instance, shape: Shape, name: str, meshes: MeshAssets, search: tuple[Path, ...]
) -> list[ET.Element]:
    source = inst.object.source
    where = (source or inst.name, f"{inst.name}: {shape.body}")
    path, why = resolve_mesh(shape.mesh, Path(source).parent, search)
    if path is None:
        raise ModelError([Problem(*where, f"mesh '{shape.mesh}' not found: {why}")])
    scale = (shape.size[0],) * 3
    names = (name, name.rpartition("/g")[0] + "/v" + name.rpartition("/g")[2])
    bits = (WORLD_CONTYPE, WORLD_CONAFFINITY)
    geoms = mesh_geoms(meshes, path, scale, shape.mesh, where, names, shape.pose, bits, group=0)
    for g in geoms:
        if g.get("contype") != "0":
            _contact(g, inst.friction if inst.free else None)
        else:
            g.set("rgba", _FREE_RGBA if inst.free else _RGBA)
    return geoms


def _instance_body(inst: Instance, meshes: MeshAssets, search: tuple[Path, ...]) -> ET.Element:
    by_body: dict[str, list[Shape]] = {}
    for s in inst.object.shapes:
        by_body.setdefault(s.body, []).append(s)

    def geoms(body: Body, name: str) -> list[ET.Element]:
        out: list[ET.Element] = []
        for k, s in enumerate(by_body.get(body.name, [])):
            if s.kind == "mesh":
                out += _mesh_geoms(inst, s, f"{name}/g{k}", meshes, search)
            else:
                out.append(_mjcf_geom(s, f"{name}/g{k}", inst.friction if inst.free else None))
        return out

    body = robot_mjcf_body(inst.object.model, mount=inst.pose, q0=inst.q0, prefix=f"{inst.name}/", geoms=geoms)
    if inst.free:
        body.insert(0, ET.Element("freejoint", {"name": inst.name}))
    return body


def graspable(world: World) -> bool:
    """Whether something can be grasped in ``world``: a free object, or a robot with a tool (a handle)."""
    mounted = world.robot_entry.mounted if world.robot_entry is not None else None
    return mounted is not None or any(inst.free for inst in world.instances)


def pad_contact(world: World) -> dict[str, dict[str, str]]:
    """The contact settings of a mounted tool's moving bodies (a gripper's fingers: what touches a grasped
    object), by body name in the robot; empty without a tool."""
    mounted = world.robot_entry.mounted if world.robot_entry is not None else None
    if mounted is None:
        return {}
    model = world.robot
    tool_bodies = set(mounted.names["body"].values())
    fixed = {model.joint(mounted.mount_joint).child}
    for j in model.joints:  # tree order: a parent before its children
        if j.type is JointType.FIXED and j.parent in fixed:
            fixed.add(j.child)
    settings = {"condim": str(CONDIM), "friction": friction_text(PAD_FRICTION), "priority": str(PAD_PRIORITY)}
    return {b: dict(settings) for b in sorted(tool_bodies - fixed)}


def world_mjcf_files(world: World) -> MjcfFiles:
    """The MJCF text of the world (deterministic) and its mesh files (relative to the XML's folder).

    Geometry problems (a robot or object mesh not found or unreadable) raise :class:`ModelError`.
    """
    geometry = world.robot_geometry
    if geometry is not None:
        geometry.require()
    root = ET.fromstring(mjcf_text(world.geometry))
    root.set("model", world.name)
    compiler = root.find("compiler")
    assert compiler is not None
    compiler.set("inertiafromgeom", "false")
    for d in root.iter("default"):
        for g in d.findall("geom"):
            g.set("contype", str(WORLD_CONTYPE))
            g.set("conaffinity", str(WORLD_CONAFFINITY))
    option = ET.Element("option", {**OPTION, **(GRASP_OPTION if graspable(world) else {})})
    root.insert(1, option)
    body = root.find("worldbody")
    asset = root.find("asset")
    assert body is not None and asset is not None
    floors = {f"{space.name}-floor" for space in world.geometry.spaces}  # exsce.env.outputs.mesh.parts' names
    for g in body.findall("geom"):
        if g.get("name") in floors:
            g.set("contype", str(FLOOR_CONTYPE))
            g.set("conaffinity", str(FLOOR_CONAFFINITY))
    search = package_search_path(world.package_path)
    meshes = MeshAssets(f"meshes/{world.name}", document_names(root).get("mesh", set()))
    for inst in world.instances:
        body.append(_instance_body(inst, meshes, search))
    robot = robot_mjcf_elements(
        world.robot,
        mount=world.robot_mount,
        q0=world.robot_q0,
        geometry=geometry,
        meshes=meshes,
        taken=document_names(root),
        floating=world.robot.is_floating,
        mimic=bool(world.robot.mimic_joints()),
        contact=pad_contact(world),
    )
    body.extend(robot)
    equality = mimic_equality(world.robot, world.robot_q0)
    if equality is not None:
        root.append(equality)
    actuator = gripper_actuator(world)
    if actuator is not None:
        root.append(actuator)
    asset.extend(meshes.elements())
    return MjcfFiles(indent_text(root), dict(meshes.files))


def gripper_actuator(world: World) -> ET.Element | None:
    """The ``<actuator>`` of the world robot's gripper (``None`` without one): a ``<motor>`` named
    :data:`GRIPPER_ACTUATOR` on the gripper's master finger joint, gear 1 (its control is the finger force,
    N), its control range the coordinate's force bound. The robot's other joints have no actuator: the
    targets apply their torques as generalised forces (``qfrc_applied``)."""
    spec = world.gripper
    if spec is None:
        return None
    actuator = ET.Element("actuator")
    ET.SubElement(
        actuator,
        "motor",
        {
            "name": GRIPPER_ACTUATOR,
            "joint": spec.joint,
            "gear": "1",
            "ctrllimited": "true",
            "ctrlrange": nums([-spec.max_force, spec.max_force]),
        },
    )
    return actuator


def world_mjcf(world: World) -> str:
    """The MJCF text of the world (deterministic); its mesh files: :func:`world_mjcf_files`."""
    return world_mjcf_files(world).text
