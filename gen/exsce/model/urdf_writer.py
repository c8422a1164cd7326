"""Write an exsce index as URDF (for peers such as Pinocchio, and for users)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from exsce.model.geometry import matrix_to_rpy
from exsce.model.index import JointType, Pose, RobotModel


def _fmt(values: object) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values, dtype=float).reshape(-1))


def _origin(parent: ET.Element, pose: Pose) -> None:
    rpy = matrix_to_rpy(np.asarray(pose.rotation))
    ET.SubElement(parent, "origin", xyz=_fmt(pose.translation), rpy=_fmt(rpy))


def model_to_urdf(model: RobotModel, continuous_as_revolute: bool = False) -> str:
    """URDF text describing the same tree (links named after bodies, joints after joints).

    Joint frames coincide with the child body's reference frame, as in URDF. Revolute
    joints without position limits become ``continuous`` unless
    ``continuous_as_revolute`` (then ``revolute`` with limits ±1e6 rad, which gives
    Pinocchio one coordinate per joint). A floating joint is written as URDF ``floating``, a
    mimic constraint as ``<mimic>``. Rotations go through roll-pitch-yaw angles,
    so round-tripping costs up to a few ulps.
    """
    robot = ET.Element("robot", name=model.name)
    for body in model.bodies:
        link = ET.SubElement(robot, "link", name=body.name)
        if body.inertia is not None:
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz=_fmt(body.inertia.com), rpy="0 0 0")
            ET.SubElement(inertial, "mass", value=repr(float(body.inertia.mass)))
            i = np.asarray(body.inertia.rotational)
            ET.SubElement(
                inertial,
                "inertia",
                ixx=repr(float(i[0, 0])),
                ixy=repr(float(i[0, 1])),
                ixz=repr(float(i[0, 2])),
                iyy=repr(float(i[1, 1])),
                iyz=repr(float(i[1, 2])),
                izz=repr(float(i[2, 2])),
            )
    for joint in model.joints:
        kind = joint.type.value
        no_range = joint.limits.lower is None and joint.limits.upper is None
        if joint.type is JointType.REVOLUTE and no_range and not continuous_as_revolute:
            kind = "continuous"
        el = ET.SubElement(robot, "joint", name=joint.name, type=kind)
        placement = joint.placement
        if joint.offset != (0.0, 0.0, 0.0):
            placement = placement.compose(Pose(translation=joint.offset))
        _origin(el, placement)
        ET.SubElement(el, "parent", link=joint.parent)
        ET.SubElement(el, "child", link=joint.child)
        if joint.mimic is not None:
            ET.SubElement(
                el,
                "mimic",
                joint=joint.mimic.joint,
                multiplier=repr(float(joint.mimic.multiplier)),
                offset=repr(float(joint.mimic.offset)),
            )
        if joint.type not in (JointType.FIXED, JointType.FLOATING):
            ET.SubElement(el, "axis", xyz=_fmt(joint.axis))
            lim = joint.limits
            if kind == "continuous" and lim.velocity is None and lim.effort is None:
                continue
            attrs = {
                "effort": repr(float(lim.effort if lim.effort is not None else 1e6)),
                "velocity": repr(float(lim.velocity if lim.velocity is not None else 1e6)),
            }
            if kind != "continuous":
                attrs["lower"] = repr(float(lim.lower if lim.lower is not None else -1e6))
                attrs["upper"] = repr(float(lim.upper if lim.upper is not None else 1e6))
            ET.SubElement(el, "limit", attrs)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
