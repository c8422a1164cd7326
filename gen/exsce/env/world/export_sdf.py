"""The Gazebo SDF 1.7 world (classic and gz-sim initial-state plugins).

``model://<plan>`` (written by ``exsce-env build``'s SDF output), one inline ``<model>`` per instance
(links at their zero-configuration pose, inertials, collision + visual geometry, joints with axis and
limits) carrying, per joint, the Gazebo-classic ``initial_plugin`` (``libinitial_plugin.so``) and the gz-sim
``gz::InitialJointStatePlugin`` (``libinitial_joint_state_plugin.so``) blocks with the state's position,
and the robot as ``<include>`` of ``model://<robot>`` at its mount pose.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from exsce.env.outputs.worlds import SDF_VERSION
from exsce.env.world.mjcf_robot import indent_text, joint_motion, num, nums
from exsce.env.world.objects import Shape
from exsce.env.world.world import Instance, World, matrix_rpy
from exsce.model.index import JointType

CLASSIC_PLUGIN = ("initial_plugin", "libinitial_plugin.so")
GZ_PLUGIN = ("gz::InitialJointStatePlugin", "libinitial_joint_state_plugin.so")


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
