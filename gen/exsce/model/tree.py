"""Assemble bodies, joints and frames into an ordered, checked :class:`RobotModel`.

Shared by the JSON-LD and the URDF front ends, so that both orient, check and order
a tree in exactly the same way.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import replace
from urllib.parse import unquote

from exsce.errors import ModelError, Problem
from exsce.model.floating import structure_problems
from exsce.model.geometry import c_identifier, natural_key
from exsce.model.index import Body, Frame, Joint, RobotModel

#: ``where(name) -> (file, node)`` locates a body or joint for error messages.
Locator = Callable[[str], tuple[str, str]]


def claim_name(name: str, used: set[str]) -> str:
    """``name``, or ``name_2``, ``name_3``, … : the first not in ``used``, which it is then added to."""
    candidate, n = name, 1
    while candidate in used:
        n += 1
        candidate = f"{name}_{n}"
    used.add(candidate)
    return candidate


def local_name(iri: str) -> str:
    """The last segment of an IRI (after '#', '/' or ':'), percent-decoded."""
    for sep in ("#", "/", ":"):
        if sep in iri:
            tail = iri.rsplit(sep, 1)[1]
            if tail:
                return unquote(tail)
    return unquote(iri)


def unique_names(iris: Iterable[str]) -> dict[str, str]:
    """IRI -> C identifier derived from its local name, made unique deterministically."""
    names: dict[str, str] = {}
    used: set[str] = set()
    for iri in sorted(set(iris)):
        base = c_identifier(local_name(iri))
        name, n = base, 1
        while name in used:
            n += 1
            name = f"{base}_{n}"
        used.add(name)
        names[iri] = name
    return names


def assemble_tree(
    name: str,
    bodies: Iterable[Body],
    joints: Iterable[Joint],
    frames: Iterable[Frame],
    where: Locator,
    root: str | None = None,
    sources: tuple[str, ...] = (),
) -> RobotModel:
    """Check that the joints form one tree and return it in depth-first order.

    ``root`` names the root body; by default it is the one body no joint carries.
    """
    body_map = {b.name: b for b in bodies}
    joint_list = list(joints)
    if not body_map:
        raise ModelError([Problem(", ".join(sources), "", "the model has no rigid bodies")])
    problems: list[Problem] = []
    parents: dict[str, list[Joint]] = {}
    for j in joint_list:
        for end in (j.parent, j.child):
            if end not in body_map:
                problems.append(Problem(*where(j.name), f"joint refers to an unknown body '{end}'"))
        parents.setdefault(j.child, []).append(j)
    for child, carriers in sorted(parents.items()):
        if len(carriers) > 1:
            names = ", ".join(sorted(c.name for c in carriers))
            problems.append(
                Problem(
                    *where(child),
                    f"body '{child}' is the child of several joints ({names}): "
                    "a closed loop or a duplicate joint; a kinematic tree needs exactly one",
                )
            )
    if problems:
        raise ModelError(problems)
    roots = sorted((b for b in body_map if b not in parents), key=natural_key)
    if root is None:
        if not roots:
            loop = ", ".join(sorted((j.name for j in joint_list), key=natural_key)[:8])
            raise ModelError(
                [
                    Problem(
                        *where(joint_list[0].name), f"the joints form a closed loop: no body is a root (joints: {loop})"
                    )
                ]
            )
        if len(roots) > 1:
            listed = ", ".join(f"'{r}'" for r in roots[:6])
            raise ModelError(
                [
                    Problem(
                        *where(roots[1]),
                        f"the model has {len(roots)} roots ({listed}): its bodies do not form one tree. "
                        "Connect them with joints, or choose one with --root",
                    )
                ]
            )
        root = roots[0]
    elif root not in body_map:
        raise ModelError([Problem("", root, f"the chosen root '{root}' is not a body of the model")])
    elif root in parents:
        raise ModelError(
            [Problem(*where(root), f"the chosen root '{root}' is the child of joint '{parents[root][0].name}'")]
        )

    children: dict[str, list[Joint]] = {}
    for j in joint_list:
        children.setdefault(j.parent, []).append(j)
    ordered_bodies: list[Body] = []
    ordered_joints: list[Joint] = []
    stack: list[tuple[str, Joint | None]] = [(root, None)]
    while stack:
        body_name, via = stack.pop()
        ordered_bodies.append(replace(body_map[body_name], parent_joint=via.name if via else None))
        if via is not None:
            ordered_joints.append(via)
        kids = sorted(children.get(body_name, []), key=lambda j: natural_key(j.name))
        stack.extend((k.child, k) for k in reversed(kids))
    reached = {b.name for b in ordered_bodies}
    missing = sorted(set(body_map) - reached, key=natural_key)
    if missing:
        listed = ", ".join(f"'{m}'" for m in missing[:6])
        raise ModelError(
            [Problem(*where(missing[0]), f"bodies not connected to the root '{root}': {listed} (a closed loop?)")]
        )
    problems = structure_problems(root, ordered_joints, where)
    if problems:
        raise ModelError(problems)
    order = {b.name: i for i, b in enumerate(ordered_bodies)}
    frame_list = sorted(frames, key=lambda f: (order[f.body], natural_key(f.name)))
    return RobotModel(name, root, tuple(ordered_bodies), tuple(ordered_joints), tuple(frame_list), sources)
