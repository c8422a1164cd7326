"""Hypothesis strategies: random valid kinematic trees as exsce indexes.

Names follow the URDF front end's conventions (link ``linkK``, frames ``linkK_root``
and ``<parent>_<joint>``, IRIs in :func:`exsce.model.urdf.default_namespace`), so a
model written as URDF and read back compares equal up to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from exsce.model.index import Body, Frame, Inertia, Joint, JointType, Limits, Pose, RobotModel, as_mat3, as_vec3
from exsce.model.tree import assemble_tree
from exsce.model.urdf import body_iri, default_namespace, joint_frame_iri, joint_iri, link_frame_iri

finite = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)


@st.composite
def rotations(draw: st.DrawFn) -> np.ndarray:
    """A random proper rotation (uniform-ish via a normalized quaternion), or a basis permutation."""
    if draw(st.booleans()):
        w, x, y, z = (draw(finite) for _ in range(4))
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if n < 1e-3:
            return np.eye(3)
        w, x, y, z = w / n, x / n, y / n, z / n
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
    quarter_turns = [draw(st.integers(0, 3)) for _ in range(3)]
    r = np.eye(3)
    for axis, k in enumerate(quarter_turns):
        c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[k]
        m = np.eye(3)
        i, j = [a for a in range(3) if a != axis]
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
        r = r @ m
    return r


@st.composite
def axes(draw: st.DrawFn) -> tuple[float, float, float]:
    """A unit joint axis: often ±x/±y/±z, sometimes arbitrary."""
    if draw(st.booleans()):
        v = np.zeros(3)
        v[draw(st.integers(0, 2))] = draw(st.sampled_from([1.0, -1.0]))
        return as_vec3(v)
    v = np.array([draw(finite) for _ in range(3)])
    n = float(np.linalg.norm(v))
    if n < 1e-2:
        return (0.0, 0.0, 1.0)
    return as_vec3(v / n)


@st.composite
def inertias(draw: st.DrawFn) -> Inertia:
    """A physical rigid-body inertia (positive mass, triangle inequality holds)."""
    mass = draw(st.floats(min_value=0.05, max_value=5.0))
    second = [draw(st.floats(min_value=1e-4, max_value=0.05)) for _ in range(3)]
    principal = np.diag([second[1] + second[2], second[0] + second[2], second[0] + second[1]]) * mass
    r = draw(rotations())
    com = as_vec3([draw(finite) * 0.3 for _ in range(3)])
    tensor = r @ principal @ r.T
    return Inertia(mass, com, as_mat3(0.5 * (tensor + tensor.T)))


@st.composite
def robot_models(
    draw: st.DrawFn,
    min_joints: int = 1,
    max_joints: int = 12,
    fixed: bool = True,
    offsets: bool = False,
    random_limits: bool = False,
) -> RobotModel:
    """A random tree of ``min_joints``..``max_joints`` joints (revolute, prismatic, fixed).

    ``offsets``: joints may carry a translation offset of their child frame (the JSON-LD
    ``offset``, which a URDF folds into the origin). ``random_limits``: position, velocity and
    effort limits drawn per joint (tenths, so that every writer keeps them exactly) instead of
    the fixed (-2, 2, 3, 40)."""
    n = draw(st.integers(min_joints, max_joints))
    name = "random_tree"
    ns = default_namespace(name)
    links = [f"link{k}" for k in range(n + 1)]
    bodies, frames, joints = [], [], []
    for k, link in enumerate(links):
        inertia = draw(inertias()) if (k > 0 or draw(st.booleans())) else None
        bodies.append(Body(link, body_iri(ns, link), f"{link}_root", inertia))
        frames.append(Frame(f"{link}_root", link_frame_iri(ns, link), link))
    kinds = [JointType.REVOLUTE, JointType.REVOLUTE, JointType.PRISMATIC] + ([JointType.FIXED] if fixed else [])
    for k in range(1, n + 1):
        parent = links[draw(st.integers(0, k - 1))]
        jname = f"joint{k}"
        jtype = draw(st.sampled_from(kinds))
        rot = draw(rotations())
        pos = as_vec3([draw(finite) * 0.5 for _ in range(3)])
        placement = Pose(as_mat3(rot), pos)
        limits = Limits()
        if jtype is JointType.PRISMATIC or (jtype is JointType.REVOLUTE and draw(st.booleans())):
            limits = Limits(-2.0, 2.0, 3.0, 40.0)
            if random_limits:
                lower = draw(st.integers(-40, 39)) / 10
                upper = draw(st.integers(int(lower * 10) + 1, 40)) / 10
                limits = Limits(lower, upper, draw(st.integers(1, 100)) / 10, draw(st.integers(1, 500)) / 10)
        offset = (0.0, 0.0, 0.0)
        if offsets and jtype is not JointType.FIXED and draw(st.booleans()):
            offset = as_vec3([draw(finite) * 0.2 for _ in range(3)])
        joint = Joint(
            name=jname,
            iri=joint_iri(ns, jname),
            type=jtype,
            parent=parent,
            child=links[k],
            parent_frame=f"{parent}_{jname}",
            child_frame=f"{links[k]}_root",
            placement=placement,
            axis=draw(axes()) if jtype is not JointType.FIXED else (0.0, 0.0, 1.0),
            limits=limits,
            offset=offset,
        )
        joints.append(joint)
        frames.append(Frame(joint.parent_frame, joint_frame_iri(ns, parent, jname), parent, placement))
    return assemble_tree(name, bodies, joints, frames, where=lambda item: ("<random>", item))


@st.composite
def floating_models(draw: st.DrawFn, min_joints: int = 0, max_joints: int = 10, offsets: bool = True) -> RobotModel:
    """A random tree (:func:`robot_models`) on a free-flyer (:func:`exsce.model.floating.with_floating_base`):
    the base (the tree's old root) always has mass, so that forward dynamics is defined."""
    from dataclasses import replace

    from exsce.model.floating import with_floating_base

    tree = draw(robot_models(min_joints=max(1, min_joints), max_joints=max(1, max_joints), offsets=offsets))
    if min_joints == 0 and draw(st.booleans()):  # the base alone, sometimes
        frames = tuple(f for f in tree.frames if f.body == tree.root)
        tree = replace(tree, bodies=tree.bodies[:1], joints=(), frames=frames)
    base = tree.bodies[0]
    if base.inertia is None:
        tree = replace(tree, bodies=(replace(base, inertia=draw(inertias())), *tree.bodies[1:]))
    return with_floating_base(tree)


@st.composite
def mimic_models(
    draw: st.DrawFn, min_joints: int = 2, max_joints: int = 12, floating: bool = False, master_first: bool = False
) -> RobotModel:
    """A random tree in which some revolute/prismatic joints mimic another coordinate joint of the same type
    (multiplier in [-2, 2] away from 0, offset in [-0.5, 0.5]; the master before or after it in tree order,
    before it when ``master_first``), optionally on a free-flyer (then the base always has mass). It has
    at least one mimic joint when the tree allows one (two joints of the same moving type)."""
    from dataclasses import replace

    from exsce.model.floating import with_floating_base
    from exsce.model.index import Mimic

    tree = draw(robot_models(min_joints=min_joints, max_joints=max_joints, offsets=True))
    joints = list(tree.joints)
    masters: set[str] = set()

    def candidates(k: int) -> list[Joint]:
        j = joints[k]
        if j.type not in (JointType.REVOLUTE, JointType.PRISMATIC) or j.name in masters or j.mimic is not None:
            return []
        pool = joints[:k] if master_first else joints
        return [m for m in pool if m.type is j.type and m.name != j.name and m.mimic is None]

    def make_mimic(k: int) -> None:
        master = draw(st.sampled_from(candidates(k)))
        multiplier = draw(st.sampled_from([-2.0, -1.0, -0.5, 0.5, 1.0, 1.5, 2.0]))
        offset = draw(st.integers(-5, 5)) / 10
        joints[k] = replace(joints[k], mimic=Mimic(master.name, multiplier, offset))
        masters.add(master.name)

    for k in range(len(joints)):
        if candidates(k) and draw(st.booleans()):
            make_mimic(k)
    if not any(j.mimic for j in joints):
        eligible = [k for k in range(len(joints)) if candidates(k)]
        if eligible:
            make_mimic(draw(st.sampled_from(eligible)))
    bodies = tree.bodies
    if floating and bodies[0].inertia is None:  # the base must have mass for forward dynamics to be defined
        bodies = (replace(bodies[0], inertia=draw(inertias())), *bodies[1:])
    model = assemble_tree(tree.name, bodies, joints, tree.frames, where=lambda item: ("<random>", item))
    return with_floating_base(model) if floating else model
