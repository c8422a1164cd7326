"""World exports: a MuJoCo MJCF world and a Gazebo SDF 1.7 world (classic and gz-sim initial-state plugins).

MJCF: the plan's static geoms (:func:`exsce.env.outputs.worlds.mjcf_text`), each object instance as a body
tree (:func:`~exsce.env.world.mjcf_robot.robot_mjcf_body` with the object's own box/cylinder/sphere/mesh
geoms, joint ``ref`` = its state, so ``qpos0`` after ``mj_resetData`` is the state), and the robot (joint
names unprefixed). Object bodies and joints are named ``<instance>/<name>``. World geoms use
``contype=1 conaffinity=2``, the robot ``2/1`` (see :mod:`exsce.env.world.mjcf_robot`).

SDF: ``model://<plan>`` (written by ``exsce-env build``'s SDF output), one inline ``<model>`` per instance
(links at their zero-configuration pose, inertials, collision + visual geometry, joints with axis and
limits) carrying, per joint, the Gazebo-classic ``initial_plugin`` (``libinitial_plugin.so``) and the gz-sim
``gz::InitialJointStatePlugin`` (``libinitial_joint_state_plugin.so``) blocks with the state's position,
and the robot as ``<include>`` of ``model://<robot>`` at its mount pose.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from exsce.env.outputs.worlds import SDF_VERSION, mjcf_text, sdf_model_files
from exsce.env.world.mjcf_robot import (
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    indent_text,
    joint_motion,
    num,
    nums,
    quat,
    robot_mjcf_body,
)
from exsce.env.world.objects import Shape
from exsce.env.world.world import Instance, World, matrix_rpy
from exsce.model.index import Body, JointType

CLASSIC_PLUGIN = ("initial_plugin", "libinitial_plugin.so")
GZ_PLUGIN = ("gz::InitialJointStatePlugin", "libinitial_joint_state_plugin.so")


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


def _pose_text(m: np.ndarray) -> str:
    return nums([*m[:3, 3], *matrix_rpy(m)])


def _sdf_geometry(parent: ET.Element, shape: Shape) -> None:
    g = ET.SubElement(parent, "geometry")
    if shape.kind == "box":
        ET.SubElement(ET.SubElement(g, "box"), "size").text = nums(shape.size)
    elif shape.kind == "cylinder":
        c = ET.SubElement(g, "cylinder")
        ET.SubElement(c, "radius").text = num(shape.size[0])
        ET.SubElement(c, "length").text = num(shape.size[1])
    elif shape.kind == "sphere":
        ET.SubElement(ET.SubElement(g, "sphere"), "radius").text = num(shape.size[0])
    else:
        m = ET.SubElement(g, "mesh")
        ET.SubElement(m, "uri").text = shape.mesh
        ET.SubElement(m, "scale").text = nums([shape.size[0]] * 3)


def _plugin(parent: ET.Element, plugin: tuple[str, str], joint: str, position: float) -> None:
    p = ET.SubElement(parent, "plugin", {"name": plugin[0], "filename": plugin[1]})
    ET.SubElement(p, "joint").text = joint
    ET.SubElement(p, "position").text = num(position)


def object_model_sdf(inst: Instance) -> ET.Element:
    """The ``<model>`` of an instance (links at q = 0, joints, both initial-state plugin blocks)."""
    model = inst.object.model
    el = ET.Element("model", {"name": inst.name})
    ET.SubElement(el, "pose").text = _pose_text(inst.pose)
    poses = {model.root: np.eye(4)}
    for j in model.joints:
        poses[j.child] = poses[j.parent] @ joint_motion(j, 0.0)
    for b in model.bodies:
        link = ET.SubElement(el, "link", {"name": b.name})
        ET.SubElement(link, "pose").text = _pose_text(poses[b.name])
        if b.inertia is not None and b.inertia.mass > 0:
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "pose").text = nums([*b.inertia.com, 0, 0, 0])
            ET.SubElement(inertial, "mass").text = num(b.inertia.mass)
            i = ET.SubElement(inertial, "inertia")
            r = np.asarray(b.inertia.rotational)
            for tag, v in (
                ("ixx", r[0, 0]),
                ("ixy", r[0, 1]),
                ("ixz", r[0, 2]),
                ("iyy", r[1, 1]),
                ("iyz", r[1, 2]),
                ("izz", r[2, 2]),
            ):
                ET.SubElement(i, tag).text = num(v)
        for k, s in enumerate(x for x in inst.object.shapes if x.body == b.name):
            for kind in ("collision", "visual"):
                c = ET.SubElement(link, kind, {"name": f"{kind}_{k}"})
                ET.SubElement(c, "pose").text = _pose_text(s.pose)
                _sdf_geometry(c, s)
    for j in model.joints:
        jt = "fixed" if j.type is JointType.FIXED else j.type.value
        je = ET.SubElement(el, "joint", {"name": j.name, "type": jt})
        ET.SubElement(je, "parent").text = j.parent
        ET.SubElement(je, "child").text = j.child
        if j.dof:
            axis = ET.SubElement(je, "axis")
            ET.SubElement(axis, "xyz").text = nums(j.axis)
            lim = ET.SubElement(axis, "limit")
            lo, hi = j.limits.lower, j.limits.upper
            ET.SubElement(lim, "lower").text = num(lo if lo is not None else -1e16)
            ET.SubElement(lim, "upper").text = num(hi if hi is not None else 1e16)
            if j.limits.effort is not None:
                ET.SubElement(lim, "effort").text = num(j.limits.effort)
    for j, q in zip(model.movable_joints(), inst.q0, strict=True):
        _plugin(el, CLASSIC_PLUGIN, j.name, q)
        _plugin(el, GZ_PLUGIN, j.name, q)
    return el


def world_sdf(world: World) -> str:
    """The Gazebo SDF 1.7 world text (deterministic)."""
    sdf = ET.Element("sdf", {"version": SDF_VERSION})
    w = ET.SubElement(sdf, "world", {"name": world.name})
    ET.SubElement(w, "gravity").text = "0 0 -9.81"
    light = ET.SubElement(w, "light", {"name": "sun", "type": "directional"})
    ET.SubElement(light, "direction").text = "-0.5 0.1 -0.9"
    plane = ET.SubElement(ET.SubElement(w, "model", {"name": "ground_plane"}), "static")
    plane.text = "true"
    ground = w.find("model")
    assert ground is not None
    link = ET.SubElement(ground, "link", {"name": "link"})
    for kind in ("collision", "visual"):
        p = ET.SubElement(ET.SubElement(ET.SubElement(link, kind, {"name": kind}), "geometry"), "plane")
        ET.SubElement(p, "normal").text = "0 0 1"
        ET.SubElement(p, "size").text = "200 200"
    inc = ET.SubElement(w, "include")
    ET.SubElement(inc, "uri").text = f"model://{world.geometry.name}"
    ET.SubElement(inc, "name").text = world.geometry.name
    ET.SubElement(inc, "pose").text = "0 0 0 0 0 0"
    ET.SubElement(inc, "static").text = "true"
    for inst in world.instances:
        w.append(object_model_sdf(inst))
    robot = ET.SubElement(w, "include")
    ET.SubElement(robot, "uri").text = f"model://{world.robot.name}"
    ET.SubElement(robot, "name").text = world.robot.name
    ET.SubElement(robot, "pose").text = _pose_text(world.robot_mount)
    return '<?xml version="1.0"?>\n' + indent_text(sdf)


def write_world(world: World, out: Path) -> list[Path]:
    """``mujoco/<world>.xml``, ``gazebo/worlds/<world>.world`` and the plan's Gazebo model, all or nothing."""
    from exsce.output import write_tree

    files = {
        **sdf_model_files(world.geometry),
        f"mujoco/{world.name}.xml": world_mjcf(world),
        f"gazebo/worlds/{world.name}.world": world_sdf(world),
    }
    return write_tree(out, files, prune=())
