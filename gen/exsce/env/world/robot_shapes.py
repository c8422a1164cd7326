"""The robot's collision shapes, neutral of any simulator: what the MJCF and the SDF exports both draw.

Per body, a capsule from the body's origin to each child joint's origin (at ``q = 0``), segments shorter
than 1 µm left out; a body with no such segment gets a sphere at its centre of mass (its origin without
inertia). Every shape has the same radius, the caller's (the MJCF export's ``LINK_RADIUS``). A shape is
:class:`BodyShape`: ``kind``, ``radius`` and the exact segment ends (``start``, ``end``; a sphere's centre is
both), from which :attr:`~BodyShape.size` and :attr:`~BodyShape.pose` (an object-style ``(kind, size, pose)``,
a capsule along its local z, centred) follow. :func:`robot_shapes` gives them as the objects'
:class:`~exsce.env.world.objects.Shape` records, so one writer renders robots and objects alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exsce.env.world.objects import Shape
from exsce.model.index import Body, Joint, RobotModel

#: Segments shorter than this (m) get no capsule.
MIN_SEGMENT = 1e-6


@dataclass(frozen=True)
class BodyShape:
    """A ``capsule`` (segment ``start`` → ``end``) or a ``sphere`` (centre ``start`` = ``end``) of ``radius``."""

    kind: str
    radius: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]

    @property
    def size(self) -> tuple[float, ...]:
        """``(radius, length)`` of a capsule (length between the caps' centres), ``(radius,)`` of a sphere."""
        if self.kind == "sphere":
            return (self.radius,)
        return (self.radius, float(np.linalg.norm(np.subtract(self.end, self.start))))

    @property
    def pose(self) -> np.ndarray:
        """4×4 pose in the body's frame: at the segment's midpoint, local z along ``start`` → ``end``."""
        m = np.eye(4)
        a, b = np.asarray(self.start, dtype=float), np.asarray(self.end, dtype=float)
        m[:3, 3] = (a + b) / 2 if self.kind == "capsule" else a
        if self.kind == "capsule":
            m[:3, :3] = z_to(b - a)
        return m


def z_to(direction: np.ndarray) -> np.ndarray:
    """The rotation turning z onto ``direction`` about their common normal (identity along +z, π about x
    along −z)."""
    d = np.asarray(direction, dtype=float) / float(np.linalg.norm(direction))
    c = float(d[2])
    if c > 1 - 1e-12:
        return np.eye(3)
    if c < -1 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    k = np.array([-d[1], d[0], 0.0]) / math.hypot(d[0], d[1])  # z × d, normalised
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s = math.sqrt(max(0.0, 1 - c * c))
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def joint_origin(joint: Joint) -> np.ndarray:
    """Position of the joint's child frame in the parent body's frame at ``q = 0``."""
    local = np.eye(4)
    local[:3, 3] = joint.offset
    return np.asarray((joint.placement.matrix() @ local)[:3, 3])


def body_shapes(model: RobotModel, body: Body, radius: float) -> list[BodyShape]:
    """The collision shapes of ``body`` (see the module docstring), in child-joint order."""
    out = []
    for j in model.children(body.name):
        end = joint_origin(j)
        if float(np.linalg.norm(end)) > MIN_SEGMENT:
            out.append(BodyShape("capsule", radius, (0.0, 0.0, 0.0), (float(end[0]), float(end[1]), float(end[2]))))
    if not out:
        com = body.inertia.com if body.inertia is not None else (0.0, 0.0, 0.0)
        out.append(BodyShape("sphere", radius, com, com))
    return out


def robot_shapes(model: RobotModel, radius: float, bodies: set[str] | None = None) -> list[Shape]:
    """:func:`body_shapes` of every body (or of ``bodies``) as :class:`Shape` records, in body order."""
    return [
        Shape(s.kind, s.size, b.name, s.pose)
        for b in model.bodies
        if bodies is None or b.name in bodies
        for s in body_shapes(model, b, radius)
    ]
