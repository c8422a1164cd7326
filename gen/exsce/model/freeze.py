"""Hold joints of a model at given positions: they become rigid connections (``freeze_joints``).

What a controller of the arm alone sees of a mounted tool whose joints it does not drive (the kinova_gen3
target: 7 actuators, the gripper's fingers on a channel of their own): the tool's bodies stay, their mass and
inertia on the wrist at the fingers' current opening, their frames (the TCP) where they are. A frozen joint's
child is placed at the joint's motion at its position (:func:`exsce.env.world.mjcf_robot.joint_motion`'s rule:
placement, then offset and the motion along or about the axis); a mimic joint of a frozen joint is frozen with
it at ``multiplier · q + offset``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from exsce.errors import ModelError, Problem
from exsce.model.index import Joint, JointType, Limits, Pose, RobotModel


def _motion(joint: Joint, q: float) -> np.ndarray:
    local = np.eye(4)
    local[:3, 3] = joint.offset
    axis = np.asarray(joint.axis, dtype=float)
    if joint.type is JointType.REVOLUTE:
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        local[:3, :3] = np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * (k @ k)
    elif joint.type is JointType.PRISMATIC:
        local[:3, 3] += axis * q
    return joint.placement.matrix() @ local


def freeze_joints(model: RobotModel, positions: Mapping[str, float], name: str | None = None) -> RobotModel:
    """``model`` with each joint of ``positions`` (coordinates: revolute or prismatic, not mimic) and the mimic
    joints that follow them made rigid at those positions; ``name``: the new model's name (default the same).
    A :class:`ModelError` names a joint that is no such coordinate."""
    coords = {j.name: j for j in model.movable_joints()}
    bad = [n for n in positions if n not in coords or coords[n].type not in (JointType.REVOLUTE, JointType.PRISMATIC)]
    if bad:
        raise ModelError(
            [
                Problem(", ".join(model.sources), b, f"not a revolute or prismatic coordinate of {model.name}")
                for b in bad
            ]
        )
    held = {n: float(v) for n, v in positions.items()}
    for j in model.mimic_joints():
        if j.mimic is not None and j.mimic.joint in held:
            held[j.name] = j.mimic.multiplier * held[j.mimic.joint] + j.mimic.offset
    joints = tuple(
        replace(
            j,
            type=JointType.FIXED,
            placement=Pose.from_matrix(_motion(j, held[j.name])),
            axis=(0.0, 0.0, 1.0),
            offset=(0.0, 0.0, 0.0),
            limits=Limits(),
            default_position=None,
            mimic=None,
        )
        if j.name in held
        else j
        for j in model.joints
    )
    return replace(model, name=name or model.name, joints=joints)
