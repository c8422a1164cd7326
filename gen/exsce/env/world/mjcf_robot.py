"""A robot (any :class:`~exsce.model.index.RobotModel`) as an MJCF body tree, from exsce's own tree index.

The MJCF mirrors the index exactly (no second model of the robot): one ``<body>`` per body, nested as in
the tree; a ``hinge``/``slide`` joint per movable joint (name = ``prefix`` + the model's joint name, in
coordinate order, so ``qpos`` follows exsce's ``q``); fixed joints simply nest the child body. Inertials are
the model's (mass, centre of mass, ``fullinertia`` about it, in the body's reference frame) and the compiler
is told not to derive inertia from geoms, so the geoms below never change the dynamics.

Initial joint positions ``q0`` become the joints' ``ref`` (MuJoCo's ``qpos0``); MuJoCo measures joint
motion from ``ref``, so the bodies are written at their pose for ``q = q0`` and ``qpos`` keeps exsce's meaning.

Joints: ``limited="true"`` with ``range`` where the model has both position limits, else ``"false"``;
an effort limit becomes ``actuatorfrcrange`` (MuJoCo has no joint velocity limit); ``armature``,
``damping``, ``stiffness`` and ``frictionloss`` are 0 (exsce's index carries none of them).

Collision geometry (no meshes): per body a capsule from the body origin to each child joint's origin, or a
sphere at the centre of mass of a body without children; radius :data:`LINK_RADIUS`. Robot geoms have
``contype=2 conaffinity=1`` and world geoms (plan, objects, ground) ``contype=1 conaffinity=2``: MuJoCo
collides two geoms when ``contype(a) & conaffinity(b)`` or the reverse is non-zero, so the robot touches the
world but never itself, and world elements do not collide with each other (a door never jams in its frame).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from exsce.errors import UsageError
from exsce.model.index import Body, Joint, JointType, RobotModel

#: Radius (m) of the robot's collision capsules.
LINK_RADIUS = 0.04
#: contype / conaffinity bits, see the module docstring.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 2


def num(x: float) -> str:
    """Shortest round-trip text of a float (``-0`` written ``0``)."""
    v = float(x) + 0.0
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def nums(values: Sequence[float] | np.ndarray) -> str:
    """Space-separated :func:`num` of each value."""
    return " ".join(num(v) for v in np.asarray(values, dtype=float).ravel())


def quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, w >= 0 (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    t = np.trace(r)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(0.0, 1.0 + r[i, i] - r[j, j] - r[k, k]))
        q = np.zeros(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def rot(axis: Sequence[float], angle: float) -> np.ndarray:
    """Rotation matrix about a unit ``axis`` by ``angle`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def joint_motion(joint: Joint, q: float) -> np.ndarray:
    """4×4 pose of the child's reference frame w.r.t. the parent's at joint value ``q``."""
    m = joint.placement.matrix()
    local = np.eye(4)
    local[:3, 3] = joint.offset
    if joint.type is JointType.REVOLUTE:
        local[:3, :3] = rot(joint.axis, q)
    elif joint.type is JointType.PRISMATIC:
        local[:3, 3] += np.asarray(joint.axis) * q
    return m @ local


def set_pose(el: ET.Element, m: np.ndarray) -> None:
    """``pos``/``quat`` attributes of a 4×4 pose (omitted when identity)."""
    p = np.asarray(m[:3, 3], dtype=float)
    qt = quat(m[:3, :3])
    if np.any(p != 0):
        el.set("pos", nums(p))
    if not np.allclose(qt, (1, 0, 0, 0), rtol=0, atol=0):
        el.set("quat", nums(qt))


def check_q0(model: RobotModel, q0: Sequence[float] | None) -> list[float]:
    """``q0`` as a list of ``model.dof`` finite floats (zeros when None)."""
    if q0 is None:
        return [0.0] * model.dof
    try:
        if isinstance(q0, (str, bytes, Mapping)) or any(isinstance(v, (bool, str, bytes)) for v in q0):
            raise TypeError
        q = [float(v) for v in q0]
    except (TypeError, ValueError, OverflowError):
        raise UsageError(f"{model.name}: initial joint positions are a list of numbers, not {q0!r:.60}") from None
    if not all(math.isfinite(v) for v in q):
        raise UsageError(f"{model.name}: initial joint positions must be finite, not {q0!r:.60}")
    if len(q) != model.dof:
        raise UsageError(f"{model.name}: {len(q)} initial joint positions for {model.dof} joints")
    return q


def _inertial(body: Body) -> ET.Element | None:
    if body.inertia is None or body.inertia.mass <= 0:
        return None
    i = np.asarray(body.inertia.rotational, dtype=float)
    el = ET.Element("inertial")
    el.set("pos", nums(body.inertia.com))
    el.set("mass", num(body.inertia.mass))
    el.set("fullinertia", nums([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]))
    return el


def _joint(joint: Joint, name: str, q0: float) -> ET.Element:
    el = ET.Element("joint")
    el.set("name", name)
    el.set("type", "hinge" if joint.type is JointType.REVOLUTE else "slide")
    el.set("axis", nums(joint.axis))
    lim = joint.limits
    if lim.lower is not None and lim.upper is not None:
        el.set("limited", "true")
        el.set("range", nums([lim.lower, lim.upper]))
    else:
        el.set("limited", "false")
    if lim.effort is not None:
        el.set("actuatorfrclimited", "true")
        el.set("actuatorfrcrange", nums([-lim.effort, lim.effort]))
    if q0 != 0:
        el.set("ref", num(q0))
    for attr in ("armature", "damping", "stiffness", "frictionloss"):
        el.set(attr, "0")
    return el


def _geoms(model: RobotModel, body: Body, name: str) -> list[ET.Element]:
    ends = [np.asarray(joint_motion(j, 0.0)[:3, 3]) for j in model.children(body.name)]
    out = []
    for k, end in enumerate(e for e in ends if float(np.linalg.norm(e)) > 1e-6):
        g = ET.Element("geom", {"name": f"{name}/c{k}", "type": "capsule"})
        g.set("fromto", nums([0.0, 0.0, 0.0, *end]))
        out.append(g)
    if not out:
        g = ET.Element("geom", {"name": f"{name}/c0", "type": "sphere"})
        com = body.inertia.com if body.inertia is not None else (0.0, 0.0, 0.0)
        if any(com):
            g.set("pos", nums(com))
        out.append(g)
    for g in out:
        g.set("size", num(LINK_RADIUS))
        g.set("contype", str(ROBOT_CONTYPE))
        g.set("conaffinity", str(ROBOT_CONAFFINITY))
        g.set("group", "1")
    return out


def robot_mjcf_body(
    model: RobotModel,
    *,
    mount: np.ndarray | None = None,
    q0: Sequence[float] | None = None,
    prefix: str = "",
    geoms: Callable[[Body, str], list[ET.Element]] | None = None,
) -> ET.Element:
    """The robot's root ``<body>`` subtree, placed at ``mount`` (4×4 pose in the parent), see the module doc.

    ``geoms(body, name)``: the geoms of a body instead of the capsules (objects bring their own shapes).
    A floating base or mimic joints raise :class:`UsageError` (the MJCF mirrors one coordinate per joint).
    """
    from exsce.model.floating import require_fixed_base

    require_fixed_base(model, "the MJCF robot export")
    q = check_q0(model, q0)
    index = {j.name: k for k, j in enumerate(model.movable_joints())}

    def build(body: Body, pose: np.ndarray) -> ET.Element:
        el = ET.Element("body", {"name": prefix + body.name})
        set_pose(el, pose)
        inertial = _inertial(body)
        if inertial is not None:
            el.append(inertial)
        for g in (geoms or (lambda b, n: _geoms(model, b, n)))(body, prefix + body.name):
            el.append(g)
        for j in model.children(body.name):
            qj = q[index[j.name]] if j.name in index else 0.0
            child = build(model.body(j.child), joint_motion(j, qj))
            if j.dof:
                child.insert(0, _joint(j, prefix + j.name, qj))
            el.append(child)
        return el

    return build(model.body(model.root), np.eye(4) if mount is None else np.asarray(mount, dtype=float))


def indent_text(root: ET.Element) -> str:
    """Deterministic, indented XML text of ``root`` (attribute order as inserted)."""
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def robot_mjcf_document(
    model: RobotModel,
    *,
    mount: np.ndarray | None = None,
    q0: Sequence[float] | None = None,
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    flags: Mapping[str, str] | None = None,
) -> str:
    """A full ``<mujoco>`` document: the robot (unprefixed names) on a ground plane.

    ``flags``: attributes of ``<option><flag/>`` (e.g. ``{"contact": "disable", "constraint": "disable"}``).
    """
    root = ET.Element("mujoco", {"model": model.name})
    ET.SubElement(root, "compiler", {"angle": "radian", "inertiafromgeom": "false", "autolimits": "false"})
    option = ET.SubElement(root, "option", {"gravity": nums(gravity), "timestep": "0.001"})
    if flags:
        ET.SubElement(option, "flag", dict(sorted(flags.items())))
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", {"name": "sun", "directional": "true", "pos": "0 0 10", "dir": "0 0 -1"})
    ET.SubElement(
        world,
        "geom",
        {
            "name": "ground",
            "type": "plane",
            "size": "0 0 1",
            "contype": str(WORLD_CONTYPE),
            "conaffinity": str(WORLD_CONAFFINITY),
        },
    )
    world.append(robot_mjcf_body(model, mount=mount, q0=q0))
    return indent_text(root)
