"""Grasp poses of a parallel-jaw gripper for an object's geometry (the pick behaviour's plan).

A top grasp: the TCP's z axis (the approach, out of the flange) points down the world's z, its y axis
(the closing direction of the fingers) lies across the object's narrowest horizontal width that the
stroke takes. Per shape (the object's largest shape; its pose in the world from the instance): a box is
grasped across the narrower of its two most level axes, an upright cylinder and a sphere across their
diameter (the closing direction along the object's own y axis). The grasp's height is the shape's
centre, raised where needed so that the pads' tips (``reach`` m beyond the TCP along the approach) stay
5 mm above the object's bottom and the palm (``gap`` m behind the TCP) 5 mm above its top; the TCP stays
at least 5 mm below the top. The pre-grasp pose is the grasp pose raised by ``clearance`` along the
world's z. A shape wider than the stroke, or too low for the gripper, has no grasp: :class:`NoGrasp`
naming the object and the sizes. :func:`gripper_reach` measures ``reach`` and ``gap`` on the tool's shapes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


class NoGrasp(ValueError):
    """The gripper cannot grasp the object (wider than its stroke, too low for its pads): a limit of the
    robot, so the behaviour fails; ``measured`` and ``bound`` in m."""

    def __init__(self, message: str, measured: float, bound: float) -> None:
        super().__init__(message)
        self.measured, self.bound = measured, bound


@dataclass(frozen=True)
class GraspPlan:
    """Where the TCP goes to pick an object (world frame) and how wide the object is across the pads."""

    grasp: np.ndarray  # 4×4: the TCP at the grasp
    pre_grasp: np.ndarray  # 4×4: ``clearance`` above it
    width: float  # m: the object's width across the pads (the gap the fingers close on)
    shape: str  # the grasped shape's kind
    bottom: float  # m: the world z of the grasped shape's lowest point (what it stands on)


def _tcp(centre: np.ndarray, closing: np.ndarray) -> np.ndarray:
    y = np.array([closing[0], closing[1], 0.0])
    y /= np.linalg.norm(y)
    z = np.array([0.0, 0.0, -1.0])
    t = np.eye(4)
    t[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    t[:3, 3] = centre
    return t


def principal_shape(shapes: list[Any]) -> Any | None:
    """The object's largest box, cylinder or sphere (what a grasp takes and where the object "is"), or None."""
    solids = [s for s in shapes if s.kind in ("box", "cylinder", "sphere")]

    def volume(s: Any) -> float:
        size = np.asarray(s.size, dtype=float)
        if s.kind == "box":
            return float(np.prod(size))
        if s.kind == "cylinder":
            return float(np.pi * size[0] ** 2 * size[1])
        return float(4.0 / 3.0 * np.pi * size[0] ** 3)

    return max(solids, key=volume) if solids else None


def closest_on_shape(shape: Any, body: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The point of a box, cylinder (axis z) or sphere ``shape`` closest to each of ``points`` (N, 3, world; a
    point inside is its own), the shape's body at the world poses ``body`` (N, 4, 4)."""
    pose = body @ np.asarray(shape.pose, dtype=float)
    rot, org = pose[:, :3, :3], pose[:, :3, 3]
    local = np.einsum("nji,nj->ni", rot, np.asarray(points, dtype=float) - org)
    size = np.asarray(shape.size, dtype=float)
    if shape.kind == "box":
        near = np.clip(local, -size / 2, size / 2)
    elif shape.kind == "cylinder":
        r = np.linalg.norm(local[:, :2], axis=1, keepdims=True)
        scale = np.minimum(1.0, size[0] / np.maximum(r, 1e-12))
        near = np.concatenate([local[:, :2] * scale, np.clip(local[:, 2:], -size[1] / 2, size[1] / 2)], axis=1)
    elif shape.kind == "sphere":
        r = np.linalg.norm(local, axis=1, keepdims=True)
        near = local * np.minimum(1.0, size[0] / np.maximum(r, 1e-12))
    else:
        raise ValueError(f"no closest point on a {shape.kind}")
    return np.einsum("nij,nj->ni", rot, near) + org


#: How far (m) the pads stay above an object's support and the palm below its top.
MARGIN = 0.005


def gripper_reach(
    model: Any, geometry: Any, pads: set[str] | frozenset[str], tool_bodies: set[str], tcp: str
) -> tuple[float, float]:
    """(``reach``, ``gap``): how far the pad shapes extend beyond the TCP along its z (the approach), and how far
    back along it the tool's other shapes (the palm) start; from the shapes' corners at the model's zero
    configuration (the fingers slide across the approach, so their opening does not change either)."""
    from exsce.env.world.world import body_poses

    poses = body_poses(model, np.eye(4), [0.0] * model.nq)
    f = model.frame(tcp)
    inv = np.linalg.inv(poses[f.body] @ f.placement.matrix())
    reach, gap = 0.0, np.inf
    for body in sorted(tool_bodies):
        for s in geometry.of(body) if geometry is not None else ():
            size = np.asarray(s.size, dtype=float)
            half = (
                size / 2
                if s.kind == "box"
                else np.array([size[0], size[0], size[-1] / 2 if s.kind != "sphere" else size[0]])
            )
            corners = np.array([[x, y, z, 1.0] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * [*half, 1.0]
            z = (inv @ poses[body] @ np.asarray(s.pose, dtype=float) @ corners.T)[2]
            if body in pads:
                reach = max(reach, float(z.max()))
            else:
                gap = min(gap, float(-z.max()))
    return reach, gap


def grasp_plan(
    name: str,
    shapes: list[Any],
    pose: np.ndarray,
    stroke: float,
    clearance: float = 0.1,
    reach: float = 0.0,
    gap: float = np.inf,
    at: tuple[Any, Any] | None = None,
) -> GraspPlan:
    """The top grasp of an object whose ``shapes`` (``kind``, ``size``, ``pose`` in the object's frame: box
    full sizes, cylinder radius and length along its z, sphere radius) stand at ``pose`` (4×4, world), for a
    gripper opening at most ``stroke`` m between its pads (see the module doc).

    ``at``: a binding's override, (the TCP's position in the object's frame, the closing direction in the
    object's frame or None for the planner's); the approach stays from above, no size check applies (the
    user's grasp is tried as given)."""
    shape = principal_shape(shapes)
    if shape is None:
        raise ValueError(f"{name}: no box, cylinder or sphere to grasp")
    frame = np.asarray(pose, dtype=float) @ np.asarray(shape.pose, dtype=float)
    centre, rot = frame[:3, 3], frame[:3, :3]
    size = np.asarray(shape.size, dtype=float)
    if shape.kind == "box":
        horizontal = sorted(range(3), key=lambda i: abs(float(rot[2, i])))[:2]  # the two most level axes
        k = min(horizontal, key=lambda i: float(size[i]))
        width, closing = float(size[k]), rot[:, k]
    elif shape.kind == "cylinder":
        axis = rot[:, 2]  # lying: across the diameter, perpendicular to its axis
        closing = np.cross(axis, [0.0, 0.0, 1.0]) if abs(float(axis[2])) < np.sqrt(0.5) else rot[:, 1]
        width = 2.0 * float(size[0])
    else:
        width, closing = 2.0 * float(size[0]), rot[:, 1]
    if abs(float(closing[0])) + abs(float(closing[1])) < 1e-9:
        closing = np.array([0.0, 1.0, 0.0])
    if shape.kind == "box":  # half its extent along the world's z
        half = 0.5 * float(np.abs(rot[2, :]) @ size)
    elif shape.kind == "cylinder":
        half = 0.5 * float(size[1]) * abs(float(rot[2, 2])) + float(size[0]) * float(np.hypot(rot[2, 0], rot[2, 1]))
    else:
        half = float(size[0])
    bottom, top = float(centre[2]) - half, float(centre[2]) + half
    if at is not None:
        position = (np.asarray(pose, dtype=float) @ np.append(np.asarray(at[0], dtype=float), 1.0))[:3]
        if at[1] is not None:
            closing = np.asarray(pose, dtype=float)[:3, :3] @ np.asarray(at[1], dtype=float)
            if abs(float(closing[0])) + abs(float(closing[1])) < 1e-9:
                raise ValueError(f"{name}: the grasp's closing direction is vertical (it must have a horizontal part)")
        grasp = _tcp(position, closing)
        pre = grasp.copy()
        pre[2, 3] += clearance
        return GraspPlan(grasp, pre, width, shape.kind, bottom)
    if width > stroke:
        raise NoGrasp(
            f"{name}: {width:.3f} m across its {shape.kind}, wider than the gripper's {stroke:.3f} m stroke",
            width,
            stroke,
        )
    # approaching from above: the pads' tips (reach below the TCP) above the support, the palm (gap above
    # the TCP) above the top, the TCP itself below the top (the pads' middle on the object)
    height = max(float(centre[2]), bottom + reach + MARGIN, top - gap + MARGIN)
    if height > top - MARGIN:
        raise NoGrasp(
            f"{name}: {top - bottom:.3f} m tall, too low for the gripper (its pads reach {reach:.3f} m beyond the "
            f"TCP, its palm starts {gap:.3f} m behind it)",
            top - bottom,
            reach + 2 * MARGIN,
        )
    grasp = _tcp(np.array([centre[0], centre[1], height]), closing)
    pre = grasp.copy()
    pre[2, 3] += clearance
    return GraspPlan(grasp, pre, width, shape.kind, bottom)
