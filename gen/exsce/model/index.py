"""The closed-world kinematic tree: typed, numeric, ready for solver synthesis.

Conventions (used by every later stage):

* SI units: m, rad, kg, kg·m².
* A :class:`Pose` ``X`` of frame B with respect to frame A holds the rotation whose
  columns are B's x, y, z axes seen in A, and the position of B's origin seen in A.
  ``rotation`` is stored row by row.
* Every body has one *reference frame*: for the root body the chosen root frame, for
  every other body the distal attachment frame of the joint that carries it. Frame
  placements, joint placements and inertias are expressed in that frame.
* A joint's motion maps its proximal attachment frame P to its distal attachment
  frame D: ``X(D wrt P)(q) = Trans(offset) · Rot(axis, q)`` for a revolute joint and
  ``Trans(offset + axis·q)`` for a prismatic one, with ``axis`` a unit vector in P.
  The frames coincide at ``q = 0`` (up to ``offset``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

# numpy is imported where a function needs it: synthesizing the embedded model's solvers
# does not (start-up time of exsce-gen).

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

IDENTITY3: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
ZERO3: Vec3 = (0.0, 0.0, 0.0)


def as_vec3(values: object) -> Vec3:
    """Three floats from any 3-sequence or array."""
    import numpy as np

    a = np.asarray(values, dtype=float).reshape(3) + 0.0  # + 0.0 turns -0.0 into 0.0
    return (float(a[0]), float(a[1]), float(a[2]))


def as_mat3(values: object) -> Mat3:
    """A row-major 3×3 tuple from any 3×3 array-like."""
    import numpy as np

    a = np.asarray(values, dtype=float).reshape(3, 3)
    return (as_vec3(a[0]), as_vec3(a[1]), as_vec3(a[2]))


@dataclass(frozen=True)
class Pose:
    """Rigid transform: rotation (rows) and translation, see the module docstring."""

    rotation: Mat3 = IDENTITY3
    translation: Vec3 = ZERO3

    @staticmethod
    def from_matrix(m: np.ndarray) -> Pose:
        """From a 4×4 homogeneous matrix."""
        return Pose(as_mat3(m[:3, :3]), as_vec3(m[:3, 3]))

    def matrix(self) -> np.ndarray:
        """The 4×4 homogeneous matrix."""
        import numpy as np

        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    def compose(self, other: Pose) -> Pose:
        """``self · other`` (other expressed in the frame self leads to)."""
        if other.is_identity():
            # the 4×4 product with the identity, exactly: every entry is kept (-0.0 becomes 0.0
            # as in from_matrix), whatever the order and fusing of the matrix product's sums
            return Pose(
                tuple(tuple(v + 0.0 for v in row) for row in self.rotation),  # type: ignore[arg-type]
                tuple(v + 0.0 for v in self.translation),  # type: ignore[arg-type]
            )
        return Pose.from_matrix(self.matrix() @ other.matrix())

    def inverse(self) -> Pose:
        """The inverse transform."""
        import numpy as np

        r = np.asarray(self.rotation)
        p = np.asarray(self.translation)
        m = np.eye(4)
        m[:3, :3] = r.T
        m[:3, 3] = -r.T @ p
        return Pose.from_matrix(m)

    def is_identity(self) -> bool:
        """Exactly the identity (no tolerance)."""
        return self.rotation == IDENTITY3 and self.translation == ZERO3


class JointType(StrEnum):
    """Motion a joint allows. URDF ``continuous`` is a revolute joint without position limits."""

    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"
    FIXED = "fixed"
    #: A free-flyer (6 DoF) between the root body and the base: only as the root's child joint.
    #: Coordinates follow Pinocchio's ``JointModelFreeFlyer``: ``q`` = base position in the root
    #: frame, then the unit quaternion (x, y, z, w) of its orientation (nq = 7); ``qd``/``qdd``/
    #: ``tau`` = [linear; angular] in the base frame (nv = 6).
    FLOATING = "floating"


@dataclass(frozen=True)
class Limits:
    """Joint limits in SI units (rad or m, rad/s or m/s, N·m or N); ``None`` when unknown."""

    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None

    def is_empty(self) -> bool:
        """No limit is known."""
        return self.lower is None and self.upper is None and self.velocity is None and self.effort is None


@dataclass(frozen=True)
class Mimic:
    """A coordinate constraint (URDF ``<mimic>``): ``q = multiplier · q[joint] + offset``.

    A mimic joint has no coordinate of its own: it moves with ``joint`` (a 1-DoF coordinate joint).
    """

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Inertia:
    """Mass, centre of mass and rotational inertia about the centre of mass.

    ``com`` and ``rotational`` (rows) are expressed in the body's reference frame.
    """

    mass: float
    com: Vec3 = ZERO3
    rotational: Mat3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def about_origin(self) -> np.ndarray:
        """Rotational inertia about the reference frame's origin (parallel-axis theorem)."""
        import numpy as np

        return np.array(self.about_origin_rows())

    def about_origin_rows(self) -> Mat3:
        """:meth:`about_origin` as rows of floats, without numpy.

        ``I_o = I_c + m (c·c E − c cᵀ)``, each entry computed as numpy does it elementwise,
        with ``c·c`` summed in index order.
        """
        c, m, rot = self.com, self.mass, self.rotational
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        return tuple(  # type: ignore[return-value]
            tuple(rot[i][j] + m * ((cc if i == j else 0.0) - c[i] * c[j]) for j in range(3)) for i in range(3)
        )


@dataclass(frozen=True)
class Frame:
    """A frame rigidly attached to a body, placed with respect to the body's reference frame."""

    name: str
    iri: str
    body: str
    placement: Pose = Pose()


@dataclass(frozen=True)
class Joint:
    """A joint (or a rigid connection) between a parent and a child body."""

    name: str
    iri: str
    type: JointType
    parent: str
    child: str
    parent_frame: str
    child_frame: str
    #: Pose of the joint frame (it coincides with the child's reference frame at q = 0)
    #: w.r.t. the parent body's reference frame. For a joint it is the placement of
    #: ``parent_frame``; for a rigid connection modelled as a pose between frames of two
    #: bodies it includes that pose.
    placement: Pose
    axis: Vec3 = (0.0, 0.0, 1.0)
    offset: Vec3 = ZERO3
    limits: Limits = Limits()
    default_position: float | None = None
    #: set for a joint that follows another joint's coordinate (it then has no coordinate itself)
    mimic: Mimic | None = None

    @property
    def dof(self) -> int:
        """Degrees of freedom (velocity coordinates): 1 for revolute and prismatic joints, 0 for
        fixed ones, 6 for a floating joint. A mimic joint moves (dof 1) but adds no coordinate."""
        return {JointType.FIXED: 0, JointType.FLOATING: 6}.get(self.type, 1)

    @property
    def nq(self) -> int:
        """Position coordinates: 7 for a floating joint (position + quaternion), else :attr:`dof`."""
        return 7 if self.type is JointType.FLOATING else self.dof


@dataclass(frozen=True)
class Body:
    """A rigid body (a link) with its reference frame and, if it has mass, its inertia."""

    name: str
    iri: str
    reference_frame: str
    inertia: Inertia | None = None
    parent_joint: str | None = None


@dataclass(frozen=True)
class RobotModel:
    """The closed-world kinematic tree.

    ``bodies`` and ``joints`` are in depth-first order from the root (children by
    name), so every parent precedes its children; the joint coordinate vector ``q``
    follows the order of :meth:`movable_joints`.
    """

    name: str
    root: str
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    frames: tuple[Frame, ...]
    sources: tuple[str, ...] = field(default=(), compare=False)

    def body(self, name: str) -> Body:
        """The body called ``name``."""
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)

    def joint(self, name: str) -> Joint:
        """The joint called ``name``."""
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def frame(self, name: str) -> Frame:
        """The frame called ``name``."""
        for f in self.frames:
            if f.name == name:
                return f
        raise KeyError(name)

    def movable_joints(self) -> tuple[Joint, ...]:
        """Joints that own coordinates, in coordinate order (mimic joints own none)."""
        return tuple(j for j in self.joints if j.dof and j.mimic is None)

    def mimic_joints(self) -> tuple[Joint, ...]:
        """Joints that follow another joint's coordinate (URDF ``<mimic>``)."""
        return tuple(j for j in self.joints if j.mimic is not None)

    @property
    def is_floating(self) -> bool:
        """The base is attached to the root by a floating (free-flyer) joint."""
        return any(j.type is JointType.FLOATING for j in self.joints)

    @property
    def dof(self) -> int:
        """Number of velocity coordinates (``nv``; for a fixed base also the number of joint positions)."""
        return sum(j.dof for j in self.movable_joints())

    @property
    def nv(self) -> int:
        """Velocity coordinates (length of ``qd``, ``qdd``, ``tau``)."""
        return self.dof

    @property
    def nq(self) -> int:
        """Position coordinates (length of ``q``): ``nv + 1`` with a floating base (quaternion)."""
        return sum(j.nq for j in self.movable_joints())

    def children(self, body: str) -> tuple[Joint, ...]:
        """Joints whose parent is ``body``."""
        return tuple(j for j in self.joints if j.parent == body)

    def fixed_to_root(self) -> frozenset[str]:
        """Bodies connected to the root by fixed joints only (they never move)."""
        fixed = {self.root}
        for j in self.joints:
            if j.type is JointType.FIXED and j.parent in fixed:
                fixed.add(j.child)
        return frozenset(fixed)

    @property
    def total_mass(self) -> float:
        """Mass of the bodies that can move with respect to the root.

        Bodies welded to the root carry no dynamics; Pinocchio's ``computeTotalMass``
        counts the same set.
        """
        fixed = self.fixed_to_root()
        return math.fsum(b.inertia.mass for b in self.bodies if b.inertia and b.name not in fixed)

    @property
    def base_mass(self) -> float:
        """Mass of the root and of the bodies welded to it."""
        fixed = self.fixed_to_root()
        return math.fsum(b.inertia.mass for b in self.bodies if b.inertia and b.name in fixed)
