"""The model tables of the compact code shape: segments (one per movable joint) and bodies.

A *segment* is the set of bodies one movable joint moves rigidly: the joint's child and every body
welded to it by fixed joints. Each segment has an *aligned frame*: the child's reference frame
rotated by a constant ``A`` so that the joint axis is ``+z`` (``A = I`` when it already is). Then

* the pose of segment ``i``'s aligned frame wrt its parent segment's (or the root frame) is
  ``X0_i · Rz(q_i)`` (revolute) or ``X0_i · Trans(z q_i)`` (prismatic), ``X0_i`` constant;
* the inertia of a segment is the sum of its bodies' inertias, in its aligned frame;
* the reference frame of every body (and the end frame) is a constant pose ``C`` in its segment's
  aligned frame (``segment -1``: the root frame, for bodies welded to the root).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exsce.model.index import JointType, Pose, RobotModel

REVOLUTE, PRISMATIC = 0, 1

#: A row-major 3x3 rotation and a translation, as plain floats.
Rt = tuple[tuple[float, ...], tuple[float, ...]]


def _snap(x: float) -> float:
    x = float(x) + 0.0
    if abs(x) < 1e-15:
        return 0.0
    if abs(abs(x) - 1.0) < 1e-15:
        return 1.0 if x > 0 else -1.0
    return x


def _rt(p: Pose) -> Rt:
    return tuple(_snap(v) for row in p.rotation for v in row), tuple(_snap(v) for v in p.translation)


def _mul(a: Rt, b: Rt) -> Rt:
    """Pose product a · b (row-major rotations)."""
    ra, pa = a
    rb, pb = b
    r = tuple(_snap(math.fsum(ra[3 * i + k] * rb[3 * k + j] for k in range(3))) for i in range(3) for j in range(3))
    p = tuple(_snap(math.fsum(ra[3 * i + k] * pb[k] for k in range(3)) + pa[i]) for i in range(3))
    return r, p


IDENTITY: Rt = ((1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def alignment(axis: tuple[float, float, float]) -> tuple[float, ...]:
    """A rotation ``A`` (row-major) with ``A e_z = axis``: exact for ±x, ±y, ±z; else the smallest one."""
    a = [float(v) for v in axis]
    n = math.sqrt(sum(v * v for v in a))
    a = [v / n for v in a]
    exact = {
        (0.0, 0.0, 1.0): (1, 0, 0, 0, 1, 0, 0, 0, 1),
        (0.0, 0.0, -1.0): (1, 0, 0, 0, -1, 0, 0, 0, -1),
        (1.0, 0.0, 0.0): (0, 0, 1, 1, 0, 0, 0, 1, 0),
        (-1.0, 0.0, 0.0): (0, 0, -1, -1, 0, 0, 0, 1, 0),
        (0.0, 1.0, 0.0): (0, 1, 0, 0, 0, 1, 1, 0, 0),
        (0.0, -1.0, 0.0): (0, -1, 0, 0, 0, -1, 1, 0, 0),
    }
    key = tuple(_snap(v) for v in a)
    if key in exact:
        return tuple(float(v) for v in exact[key])
    x, y, z = a
    if z < 0.0:  # A = B · Rx(pi) with B e_z = -a: 1 + z would lose precision near z = -1
        b = alignment((-x, -y, -z))
        return tuple(b[3 * i + j] * (1.0 if j == 0 else -1.0) for i in range(3) for j in range(3))
    # Rodrigues rotation taking e_z to a: axis e_z × a, cos = a_z
    k = 1.0 / (1.0 + z)  # z > -1 (the -z case is exact above)
    return (
        1.0 - k * x * x,
        -k * x * y,
        x,
        -k * x * y,
        1.0 - k * y * y,
        y,
        -x,
        -y,
        z,
    )


@dataclass(frozen=True)
class Segment:
    """One movable joint and the bodies it moves (see the module docstring)."""

    joint: str
    parent: int  # index of the parent segment, -1 for the root (or a body welded to it)
    kind: int  # REVOLUTE or PRISMATIC
    x0: Rt  # constant pose of the aligned frame wrt the parent's aligned frame (at q = 0)
    align_identity: bool
    mass: float
    h: tuple[float, float, float]  # first moment m c, aligned frame
    inertia: tuple[float, ...]  # rotational inertia about the aligned origin: xx, xy, xz, yy, yz, zz
    bodies: tuple[str, ...]
    q: int = 0  # index in q of its coordinate (a mimic joint: its master's)
    v: int = 0  # index in qd/qdd/tau of its coordinate (a mimic joint: its master's)
    g: float = 1.0  # q_joint = g q[q] + o (1, 0 without mimic)
    o: float = 0.0


@dataclass(frozen=True)
class BodyRow:
    """A non-root body: its segment and the constant pose of its reference frame in that segment's frame."""

    name: str
    segment: int
    c: Rt

    @property
    def identity(self) -> bool:
        return self.c == IDENTITY


@dataclass(frozen=True)
class Base:
    """The floating base (slot 0): the constant pose of its free-flyer frame and the inertia of the
    bodies welded to it (in the base frame)."""

    joint: str
    x0: Rt
    mass: float
    h: tuple[float, float, float]
    inertia: tuple[float, ...]
    bodies: tuple[str, ...]


@dataclass(frozen=True)
class Tables:
    segments: tuple[Segment, ...]
    bodies: tuple[BodyRow, ...]  # model.bodies[1:]
    base: Base | None = None  # a floating base: slot 0 is the base instead of the fixed root
    mimic: bool = False

    @property
    def has_prismatic(self) -> bool:
        return any(s.kind == PRISMATIC for s in self.segments)

    def last_descendants(self) -> list[int]:
        """For each segment, the largest index in its subtree (depth-first order: the subtree of ``i``
        is the index range ``i .. last[i]``)."""
        last = list(range(len(self.segments)))
        for i in reversed(range(len(self.segments))):
            p = self.segments[i].parent
            if p >= 0:
                last[p] = max(last[p], last[i])
        return last

    def ancestors(self, segment: int) -> list[int]:
        """``segment`` and its ancestors, root first."""
        out = []
        while segment >= 0:
            out.append(segment)
            segment = self.segments[segment].parent
        return out[::-1]


def _transpose(r: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(r[3 * j + i] for i in range(3) for j in range(3))


def build_tables(model: RobotModel) -> Tables:
    """The segments and body rows of ``model`` (1-DoF joints in model order; a floating base is slot 0)."""
    from exsce.errors import UsageError

    seg_of: dict[str, int] = {model.root: -1}
    c_of: dict[str, Rt] = {model.root: IDENTITY}
    raw: list[dict] = []
    qi: dict[str, int] = {}
    vi: dict[str, int] = {}
    nq = nv = 0
    for j in model.movable_joints():
        qi[j.name], vi[j.name] = nq, nv
        nq, nv = nq + j.nq, nv + j.dof
    base: dict | None = None
    for j in model.joints:
        parent_c = c_of[j.parent]
        x = _mul(_mul(parent_c, _rt(j.placement)), (IDENTITY[0], tuple(float(v) for v in j.offset)))
        if j.type is JointType.FLOATING:
            if j.parent != model.root or qi[j.name] != 0:
                raise UsageError(f"{model.name}: joint '{j.name}': a floating joint must be the root's first joint")
            base = {"joint": j.name, "x0": x}
            seg_of[j.child] = -1
            c_of[j.child] = IDENTITY
            continue
        if base is not None and j.parent == model.root:
            raise UsageError(
                f"{model.name}: joint '{j.name}': on a floating model only the floating joint may leave the root"
            )
        if j.type is JointType.FIXED:
            seg_of[j.child] = seg_of[j.parent]
            c_of[j.child] = x
            continue
        a = alignment(j.axis)
        x0 = _mul(x, (a, (0.0, 0.0, 0.0)))
        index = len(raw)
        raw.append(
            {
                "joint": j.name,
                "parent": seg_of[j.parent],
                "kind": REVOLUTE if j.type is JointType.REVOLUTE else PRISMATIC,
                "x0": x0,
                "align_identity": a == IDENTITY[0],
                **_coordinate(j, qi, vi),
            }
        )
        seg_of[j.child] = index
        c_of[j.child] = (_transpose(a), (0.0, 0.0, 0.0))
    segments = []
    for index, row in enumerate(raw):
        members = [b for b in model.bodies[1:] if seg_of[b.name] == index]
        m, h, inertia = _merge(model, members, c_of)
        segments.append(Segment(**row, mass=m, h=h, inertia=inertia, bodies=tuple(b.name for b in members)))
    bodies = tuple(BodyRow(b.name, seg_of[b.name], c_of[b.name]) for b in model.bodies[1:])
    floating = None
    if base is not None:
        members = [b for b in model.bodies[1:] if seg_of[b.name] == -1]
        m, h, inertia = _merge(model, members, c_of)
        floating = Base(base["joint"], base["x0"], m, h, inertia, tuple(b.name for b in members))
    return Tables(tuple(segments), bodies, floating, bool(model.mimic_joints()))


def _coordinate(j, qi: dict[str, int], vi: dict[str, int]) -> dict:
    if j.mimic is None:
        return {"q": qi[j.name], "v": vi[j.name]}
    m = j.mimic
    return {"q": qi[m.joint], "v": vi[m.joint], "g": float(m.multiplier), "o": float(m.offset)}


def _canonical_sign(x):
    """``x`` or ``-x``: the one whose largest-magnitude component is positive."""
    k = max(range(len(x)), key=lambda i: (round(abs(float(x[i])), 9), -i))  # ties: the first
    return x if x[k] >= 0.0 else -x


def principal_form(mass: float, h: tuple[float, ...], inertia: tuple[float, ...]) -> list[float]:
    """The 11 numbers ``m, c (3), a, v (3), w (3)`` of an inertia given as ``m, h = m c, I about the
    origin (xx xy xz yy yz zz)``: ``c`` the centre of mass and the rotational inertia about it
    ``I_c = a 1 + v vᵀ + w wᵀ`` (``a`` its smallest principal moment, ``v``, ``w`` the other two principal
    axes scaled by the square roots of their moments' excess over ``a``). Rotating ``I_c`` by ``R`` then
    needs only ``R v`` and ``R w`` (the compact CRBA's inertias in root coordinates)."""
    import numpy as np

    m = float(mass)
    c = np.asarray(h, dtype=float) / m if m > 0.0 else np.zeros(3)
    xx, xy, xz, yy, yz, zz = (float(v) for v in inertia)
    io = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    ic = io - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
    lam, u = np.linalg.eigh(0.5 * (ic + ic.T))  # ascending
    a = float(lam[0])
    # the same numbers whatever LAPACK returns (generated files are byte-identical across machines):
    # each axis' sign fixed, excesses within rounding of 0 or of each other snapped, and a canonical
    # basis where the two larger moments are equal (a symmetric body: any axes of that plane work)
    tol = 1e-12 * max(1.0, float(np.abs(lam).max()))
    d1, d2 = (float(x) - a for x in lam[1:])
    d1, d2 = (0.0 if d1 <= tol else d1), (0.0 if d2 <= tol else d2)
    u1, u2 = _canonical_sign(u[:, 1]), _canonical_sign(u[:, 2])
    if d1 > 0.0 and d2 - d1 <= tol:
        d1 = d2 = 0.5 * (d1 + d2)
        u0 = _canonical_sign(u[:, 0])
        e = np.eye(3)[int(np.argmin(np.abs(u0)))]
        u1 = e - float(e @ u0) * u0
        u1 /= np.linalg.norm(u1)
        u2 = np.cross(u0, u1)
    v = u1 * math.sqrt(d1)
    w = u2 * math.sqrt(d2)
    return [m, *(float(x) + 0.0 for x in c), a + 0.0, *(float(x) + 0.0 for x in v), *(float(x) + 0.0 for x in w)]


def _merge(model: RobotModel, members: list, c_of: dict[str, Rt]) -> tuple[float, tuple, tuple]:
    """Mass, first moment and rotational inertia about the origin of the sum of ``members``' inertias,
    in the segment's aligned frame."""
    import numpy as np

    mass = 0.0
    h = np.zeros(3)
    io = np.zeros((3, 3))
    for b in members:
        if b.inertia is None or not b.inertia.mass > 0.0:
            continue
        r = np.asarray(c_of[b.name][0], dtype=float).reshape(3, 3)
        p = np.asarray(c_of[b.name][1], dtype=float)
        m = float(b.inertia.mass)
        com = r @ np.asarray(b.inertia.com, dtype=float) + p
        ic = r @ np.asarray(b.inertia.rotational, dtype=float) @ r.T
        mass += m
        h += m * com
        io += ic + m * (float(com @ com) * np.eye(3) - np.outer(com, com))
    io = 0.5 * (io + io.T)
    sym = (io[0, 0], io[0, 1], io[0, 2], io[1, 1], io[1, 2], io[2, 2])
    return float(mass), tuple(float(v) + 0.0 for v in h), tuple(float(v) + 0.0 for v in sym)
