"""Close the world: turn a loaded comp-rob2b graph into the numeric tree index.

The decisions made here are explicit and documented (see ``docs/models.md``):

* bodies are the ``RigidBody`` simplicial complexes; a frame belongs to the body whose
  ``simplices`` list it (a frame in no body becomes a massless body of its own);
* joints are ``kc:Joint`` nodes; the proximal attachment is the one the FPK operator's
  ``cartesian-space-motion`` pose is taken with respect to, else the first one in the
  file's JSON order;
* a pose between two frames of one body places them rigidly; a pose between frames
  of two bodies connects the bodies rigidly (a fixed joint named after the pose);
  only poses that have exactly one ``PoseCoordinate`` count, and it must be expressed
  in (``as-seen-by``) the pose's ``with-respect-to`` frame;
* a revolute joint's axis is the attachment frames' basis vector that its
  ``common-axis`` lines name (positive sense), or exsce's ``axis-direction``;
* the root is the one body that no joint carries, unless chosen.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from decimal import Decimal

import numpy as np
import rdflib
from rdflib import RDF, RDFS
from rdflib.term import Literal, Node, URIRef

from exsce.errors import ModelError, Problem, Severity
from exsce.model.geometry import ROTATION_TOLERANCE, c_identifier, inertia_problem, rotation_defect
from exsce.model.index import (
    Body,
    Frame,
    Inertia,
    Joint,
    JointType,
    Limits,
    Mimic,
    Pose,
    RobotModel,
    as_mat3,
    as_vec3,
)
from exsce.model.jsonld_loader import LoadedGraph
from exsce.model.tree import assemble_tree, unique_names
from exsce.model.vocab import DYN, DYN_COORD, GEOM, GEOM_COORD, GEOM_REL, KC, KC_EXT, KC_OP, KC_STAT, QUDT, UNIT

_LENGTH_UNITS = {"M": 1.0, "MilliM": 1e-3, "CentiM": 1e-2}
_ANGLE_UNITS = {"RAD": 1.0, "DEG": np.pi / 180.0}
_MASS_UNITS = {"KiloGM": 1.0, "GM": 1e-3}
_INERTIA_UNITS = {"KiloGM-M2": 1.0}


@dataclass
class _StaticPose:
    node: Node
    of: Node
    wrt: Node
    pose: Pose


@dataclass
class _Edge:
    """A parent→child connection before placements are known."""

    iri: Node
    type: JointType
    proximal: Node
    distal: Node
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pose: Pose | None = None  # set for rigid connections given as a pose between bodies
    limits: Limits = field(default_factory=Limits)
    default_position: float | None = None
    mimic: tuple[Node, float, float] | None = None  # (mimicked joint, multiplier, offset)


class _Reader:
    def __init__(
        self,
        loaded: LoadedGraph,
        allow_reflections: bool = False,
        allow_nonphysical: bool = False,
        inertia_warnings: bool = True,
    ) -> None:
        self.loaded = loaded
        self.allow_reflections = allow_reflections
        self.allow_nonphysical = allow_nonphysical
        self.inertia_warnings = inertia_warnings
        self.g = loaded.graph
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []
        self.static_bodies: set[Node] = set()  # the root and the bodies fixed to it (they never move)

    # -- reporting ------------------------------------------------------------
    def error(self, node: Node, message: str) -> None:
        self.problems.append(Problem(self.loaded.files_of(node), str(node), message))

    def warn(self, node: Node, message: str) -> None:
        self.warnings.append(Problem(self.loaded.files_of(node), str(node), message, Severity.WARNING))

    # -- graph access -----------------------------------------------------------
    def is_a(self, node: Node, cls: URIRef) -> bool:
        return (node, RDF.type, cls) in self.g

    def values(self, node: Node, prop: URIRef) -> list[Node]:
        return sorted(self.g.objects(node, prop), key=str)

    def one(self, node: Node, prop: URIRef, what: str, required: bool = True) -> Node | None:
        vals = self.values(node, prop)
        if len(vals) > 1:
            self.error(node, f"has {len(vals)} values for {what}; exactly one is needed")
            return None
        if not vals:
            if required:
                self.error(node, f"has no {what}")
            return None
        return vals[0]

    def number(self, node: Node, prop: URIRef, what: str, required: bool = True) -> float | None:
        val = self.one(node, prop, what, required)
        if val is None:
            return None
        value = val.toPython() if isinstance(val, Literal) else None
        if isinstance(value, bool) or not isinstance(value, int | float | Decimal) or not np.isfinite(float(value)):
            self.error(node, f"{what} must be a finite number, not '{val}'")
            return None
        return float(value)

    def number_list(self, node: Node, prop: URIRef, what: str, length: int = 3) -> list[float] | None:
        head = self.one(node, prop, what)
        if head is None:
            return None
        items = list(rdflib.collection.Collection(self.g, head)) if head != RDF.nil else []
        numbers = []
        for item in items:
            if not isinstance(item, Literal):
                self.error(node, f"{what} must list numbers, not '{item}'")
                return None
            try:
                numbers.append(float(item.toPython()))
            except (TypeError, ValueError):
                self.error(node, f"{what} must list numbers, not '{item}'")
                return None
        if len(numbers) != length:
            self.error(node, f"{what} must list {length} numbers, not {len(numbers)}")
            return None
        return numbers

    def units(self, node: Node) -> set[str]:
        names = set()
        for unit in self.g.objects(node, QUDT.unit):
            text = str(unit)
            names.add(text[len(str(UNIT)) :] if text.startswith(str(UNIT)) else text)
        return names

    def factor(self, node: Node, table: dict[str, float], what: str, required: bool = True) -> float:
        """The SI factor of the one unit of ``node`` that belongs to ``table``."""
        units = self.units(node)
        found = sorted(u for u in units if u in table)
        if len(found) == 1:
            return table[found[0]]
        if len(found) > 1:
            self.error(node, f"gives several {what} units ({', '.join(found)})")
        elif required:
            given = ", ".join(sorted(units)) or "none"
            accepted = ", ".join(table)
            self.error(node, f"has no {what} unit (units given: {given}; accepted: {accepted})")
        return 1.0


def build_index(
    loaded: LoadedGraph,
    root: str | None = None,
    name: str | None = None,
    allow_reflections: bool = False,
    allow_nonphysical_inertia: bool = False,
    inertia_warnings: bool = True,
) -> tuple[RobotModel, list[Problem]]:
    """The closed-world index of ``loaded``, and the warnings met on the way.

    ``root`` names the root body or frame (IRI or index name). ``allow_reflections``
    accepts direction cosines with determinant −1 (as in the comp-rob2b tutorial) with
    a warning instead of an error; kinematics then reproduce the model literally.
    ``allow_nonphysical_inertia`` likewise accepts principal moments that break the
    triangle inequality or are slightly negative (found in some public URDFs).
    ``inertia_warnings=False`` leaves out the warnings about inertias that are accepted (errors stay):
    for a graph exported from a URDF, whose reader has reported them already in the URDF's terms.
    Raises :class:`ModelError` listing every problem found.
    """
    r = _Reader(loaded, allow_reflections, allow_nonphysical_inertia, inertia_warnings)
    frames = set(r.g.subjects(RDF.type, GEOM.Frame))
    body_of = _bodies_of_frames(r, frames)
    static = _static_poses(r)
    edges = _joint_edges(r, body_of)
    _raise(r)
    for sp in static:
        for f in (sp.of, sp.wrt):
            body_of.setdefault(f, f)
    intra = [sp for sp in static if body_of[sp.of] == body_of[sp.wrt]]
    for sp in static:
        if body_of[sp.of] != body_of[sp.wrt]:
            edges.append(_Edge(sp.node, JointType.FIXED, sp.wrt, sp.of, pose=sp.pose))
    for e in edges:
        for f in (e.proximal, e.distal):
            body_of.setdefault(f, f)

    body_iris = sorted(set(body_of.values()), key=str)
    body_names = unique_names(str(b) for b in body_iris)
    frame_names = unique_names(str(f) for f in body_of)
    joint_names = unique_names(str(e.iri) for e in edges)
    root_body, root_frame = _resolve_root(r, root, body_of, body_names, frame_names)
    _raise(r)

    def where(item: str) -> tuple[str, str]:
        for iri, nm in (*body_names.items(), *joint_names.items()):
            if nm == item:
                return loaded.files_of(URIRef(iri)), iri
        return "", item

    # Orient and check the tree once with placeholder placements.
    sketch = [
        Joint(
            joint_names[str(e.iri)],
            str(e.iri),
            e.type,
            body_names[str(body_of[e.proximal])],
            body_names[str(body_of[e.distal])],
            frame_names[str(e.proximal)],
            frame_names[str(e.distal)],
            Pose(),
        )
        for e in edges
    ]
    sketch_bodies = [Body(body_names[str(b)], str(b), "") for b in body_iris]
    sketch_model = assemble_tree(
        "sketch", sketch_bodies, sketch, [], where, root=root_body, sources=tuple(loaded.files)
    )
    never_moving = sketch_model.fixed_to_root()
    r.static_bodies = {b for b in body_iris if body_names[str(b)] in never_moving}

    reference: dict[Node, Node] = {e_child: e.distal for e in edges for e_child in [body_of[e.distal]]}
    root_iri = next(b for b in body_iris if body_names[str(b)] == (root_body or _root_of(sketch, sketch_bodies)))
    reference[root_iri] = root_frame or _root_frame(r, root_iri, body_of, intra)
    _raise(r)
    placements = _frame_placements(r, body_of, reference, intra, edges)
    _raise(r)

    index_frames = [
        Frame(frame_names[str(f)], str(f), body_names[str(body_of[f])], placements[f])
        for f in sorted(placements, key=str)
    ]
    index_joints = [
        Joint(
            name=joint_names[str(e.iri)],
            iri=str(e.iri),
            type=e.type,
            parent=body_names[str(body_of[e.proximal])],
            child=body_names[str(body_of[e.distal])],
            parent_frame=frame_names[str(e.proximal)],
            child_frame=frame_names[str(e.distal)],
            placement=placements[e.proximal].compose(e.pose) if e.pose else placements[e.proximal],
            axis=e.axis,
            offset=e.offset,
            limits=e.limits,
            default_position=e.default_position,
            mimic=Mimic(joint_names[str(e.mimic[0])], e.mimic[1], e.mimic[2]) if e.mimic else None,
        )
        for e in edges
    ]
    index_bodies = [
        Body(
            body_names[str(b)],
            str(b),
            frame_names[str(reference[b])],
            _inertia(r, b, body_of, placements),
        )
        for b in body_iris
    ]
    _raise(r)
    model = assemble_tree(
        name or _model_name(r, edges or body_iris),
        index_bodies,
        index_joints,
        index_frames,
        where,
        root=body_names[str(root_iri)],
        sources=tuple(loaded.files),
    )
    return model, r.warnings


def _raise(r: _Reader) -> None:
    if r.problems:
        raise ModelError(sorted(set(r.problems)))


def _root_of(joints: list[Joint], bodies: list[Body]) -> str:
    children = {j.child for j in joints}
    return next(b.name for b in bodies if b.name not in children)


def _bodies_of_frames(r: _Reader, frames: set[Node]) -> dict[Node, Node]:
    body_of: dict[Node, Node] = {}
    for body in sorted(set(r.g.subjects(RDF.type, GEOM.RigidBody)), key=str):
        for simplex in r.values(body, GEOM.simplices):
            if simplex not in frames:
                continue
            if simplex in body_of and body_of[simplex] != body:
                r.error(simplex, f"belongs to two rigid bodies ({body_of[simplex]} and {body})")
            body_of[simplex] = body
    return body_of


def _static_poses(r: _Reader) -> list[_StaticPose]:
    result = []
    for pose_node in sorted(set(r.g.subjects(RDF.type, GEOM_REL.Pose)), key=str):
        coords = [c for c in r.g.subjects(GEOM_COORD["of-pose"], pose_node) if r.is_a(c, GEOM_COORD.PoseCoordinate)]
        if not coords:
            continue
        if len(coords) > 1:
            listed = ", ".join(sorted(str(c) for c in coords))
            r.error(pose_node, f"has {len(coords)} pose coordinates ({listed}); keep exactly one")
            continue
        of = r.one(pose_node, GEOM_REL.of, "'of' frame")
        wrt = r.one(pose_node, GEOM_REL["with-respect-to"], "'with-respect-to' frame")
        pose = _pose_coordinate(r, coords[0], wrt)
        if of is None or wrt is None or pose is None:
            continue
        if of == wrt:
            r.error(pose_node, "is the pose of a frame with respect to itself")
            continue
        result.append(_StaticPose(pose_node, of, wrt, pose))
    return result


def _pose_coordinate(r: _Reader, coord: Node, wrt: Node | None) -> Pose | None:
    seen_by = r.one(coord, GEOM_COORD["as-seen-by"], "'as-seen-by' frame")
    if seen_by is not None and wrt is not None and seen_by != wrt:
        r.error(coord, f"is expressed in frame {seen_by}, not in its pose's with-respect-to frame {wrt}")
    columns = [r.number_list(coord, GEOM_COORD[f"direction-cosine-{a}"], f"direction-cosine-{a}") for a in "xyz"]
    xyz = [r.number(coord, GEOM_COORD[a], f"coordinate {a}") for a in "xyz"]
    scale = r.factor(coord, _LENGTH_UNITS, "length")
    if any(c is None for c in columns) or any(v is None for v in xyz):
        return None
    rot = np.array(columns, dtype=float).T
    defect, det = rotation_defect(rot)
    if det < 0:
        message = (
            f"its direction cosines form a reflection (determinant {det:.6g}), not a rotation: "
            "a right-handed frame cannot be placed by it"
        )
        if not r.allow_reflections or defect > ROTATION_TOLERANCE:
            r.error(coord, message + " (--allow-reflections accepts it)")
            return None
        r.warn(coord, message + "; accepted because reflections are allowed")
        return Pose(as_mat3(rot), as_vec3(np.array(xyz, dtype=float) * scale))
    if defect > ROTATION_TOLERANCE or abs(det - 1.0) > ROTATION_TOLERANCE:
        r.error(
            coord,
            f"its direction cosines are not orthonormal (max |RᵀR − I| = {defect:.3g}, det = {det:.9g}; "
            f"tolerance {ROTATION_TOLERANCE:g})",
        )
        return None
    return Pose(as_mat3(rot), as_vec3(np.array(xyz, dtype=float) * scale))


def _joint_edges(r: _Reader, body_of: dict[Node, Node]) -> list[_Edge]:
    joints = set(r.g.subjects(RDF.type, KC.Joint))
    joints |= set(r.g.subjects(RDF.type, KC.RevoluteJoint)) | set(r.g.subjects(RDF.type, KC_EXT.PrismaticJoint))
    joints |= set(r.g.subjects(RDF.type, KC_EXT.FixedJoint)) | set(r.g.subjects(RDF.type, KC_EXT.FloatingJoint))
    fpk_direction = _fpk_directions(r)
    limits = _limits(r)
    defaults = _default_positions(r)
    edges = []
    for joint in sorted(joints, key=str):
        revolute = r.is_a(joint, KC.RevoluteJoint)
        prismatic = r.is_a(joint, KC_EXT.PrismaticJoint)
        floating = r.is_a(joint, KC_EXT.FloatingJoint)
        if revolute and prismatic:
            r.error(joint, "is typed both RevoluteJoint and PrismaticJoint")
            continue
        if floating and (revolute or prismatic or r.is_a(joint, KC_EXT.FixedJoint)):
            r.error(joint, "a FloatingJoint cannot also be revolute, prismatic or fixed")
            continue
        jtype = (
            JointType.REVOLUTE
            if revolute
            else JointType.PRISMATIC
            if prismatic
            else JointType.FLOATING
            if floating
            else JointType.FIXED
        )
        if jtype is JointType.FIXED and not r.is_a(joint, KC_EXT.FixedJoint):
            r.warn(joint, "is a plain Joint with no motion type: treated as a fixed joint")
        attachments = r.values(joint, KC["between-attachments"])
        if len(attachments) != 2:
            r.error(joint, f"has {len(attachments)} attachment frames (between-attachments); a joint needs exactly two")
            continue
        missing = [a for a in attachments if a not in body_of]
        if missing:
            r.error(joint, f"attaches to {missing[0]}, which is not a frame of any rigid body")
            continue
        order = fpk_direction.get(joint) or r.loaded.attachment_order.get(URIRef(str(joint)))
        if order is None or set(order) != set(attachments):
            r.error(joint, "the order of its attachments (proximal first) is unknown")
            continue
        proximal, distal = order
        if body_of[proximal] == body_of[distal]:
            r.error(joint, f"attaches two frames of the same body {body_of[proximal]}")
            continue
        edge = _Edge(joint, jtype, proximal, distal)
        if jtype is JointType.FLOATING:
            if joint in limits:
                r.error(joint, "a floating joint cannot have limits (JointLimits)")
            if r.values(joint, KC["common-axis"]) or r.values(joint, KC_EXT["axis-direction"]):
                r.error(joint, "a floating joint has no axis (common-axis, axis-direction)")
        elif jtype is not JointType.FIXED:
            axis = _axis(r, joint, proximal, distal)
            if axis is None:
                continue
            edge.axis = axis
            edge.offset = _offset(r, joint, proximal, distal)
            edge.limits = limits.get(joint, Limits())
            edge.default_position = defaults.get(joint)
        edges.append(edge)
    mimics = _mimics(r)
    known = {e.iri for e in edges}
    for e in edges:
        if e.iri in mimics:
            e.mimic = mimics.pop(e.iri)
            if e.mimic[0] not in known:
                r.error(e.iri, f"mimics {e.mimic[0]}, which is not a joint of the model (mimicked-joint)")
    for joint in sorted(mimics, key=str):
        r.error(joint, "has a mimic constraint (JointMimic of-joint) but is not a joint of the model")
    return edges


def _mimics(r: _Reader) -> dict[Node, tuple[Node, float, float]]:
    """Joint -> (mimicked joint, multiplier, offset) from exsce ``JointMimic`` nodes."""
    result: dict[Node, tuple[Node, float, float]] = {}
    for node in sorted(set(r.g.subjects(RDF.type, KC_EXT.JointMimic)), key=str):
        joint = r.one(node, KC_STAT["of-joint"], "of-joint")
        master = r.one(node, KC_EXT["mimicked-joint"], "mimicked-joint")
        multiplier = r.number(node, KC_EXT["mimic-multiplier"], "mimic-multiplier", required=False)
        offset = r.number(node, KC_EXT["mimic-offset"], "mimic-offset", required=False)
        if joint is None or master is None:
            continue
        if joint in result:
            r.error(node, f"is a second mimic constraint for joint {joint}")
            continue
        result[joint] = (master, 1.0 if multiplier is None else multiplier, 0.0 if offset is None else offset)
    return result


def _fpk_directions(r: _Reader) -> dict[Node, tuple[Node, Node]]:
    """Joint -> (proximal, distal) from ForwardPositionKinematics operators."""
    result: dict[Node, tuple[Node, Node]] = {}
    for op in r.g.subjects(RDF.type, KC_OP.ForwardPositionKinematics):
        joint = r.one(op, KC_OP.joint, "joint", required=False)
        pose = r.one(op, KC_OP["cartesian-space-motion"], "cartesian-space-motion", required=False)
        if joint is None or pose is None:
            continue
        of = r.one(pose, GEOM_REL.of, "'of' frame", required=False)
        wrt = r.one(pose, GEOM_REL["with-respect-to"], "'with-respect-to' frame", required=False)
        if of is not None and wrt is not None:
            result[joint] = (wrt, of)
    return result


def _basis_index(r: _Reader, frame: Node, vectors: set[Node]) -> int | None:
    for i, prop in enumerate((GEOM["vector-x"], GEOM["vector-y"], GEOM["vector-z"])):
        if any(v in vectors for v in r.g.objects(frame, prop)):
            return i
    return None


def _axis(r: _Reader, joint: Node, proximal: Node, distal: Node) -> tuple[float, float, float] | None:
    direction = r.values(joint, KC_EXT["axis-direction"])
    if direction:
        values = r.number_list(joint, KC_EXT["axis-direction"], "axis-direction")
        if values is None:
            return None
        v = np.array(values)
        norm = float(np.linalg.norm(v))
        if abs(norm - 1.0) > 1e-9:
            r.error(joint, f"its axis-direction must be a unit vector (length {norm:.9g})")
            return None
        return as_vec3(v)
    axis_node = r.one(joint, KC["common-axis"], "axis (common-axis or axis-direction)")
    if axis_node is None:
        return None
    lines = set(r.values(axis_node, GEOM_REL.lines))
    prox = _basis_index(r, proximal, lines)
    dist = _basis_index(r, distal, lines)
    if prox is not None and dist is not None and prox != dist:
        r.error(
            joint,
            f"its common axis is the {'xyz'[prox]} axis of {proximal} but the {'xyz'[dist]} axis of {distal}; "
            "exsce needs the same basis axis on both attachment frames",
        )
        return None
    index = prox if prox is not None else dist
    if index is None:
        r.error(joint, "its common-axis lines are not basis vectors (vector-x/y/z) of its attachment frames")
        return None
    axis = [0.0, 0.0, 0.0]
    axis[index] = 1.0
    return as_vec3(axis)


def _offset(r: _Reader, joint: Node, proximal: Node, distal: Node) -> tuple[float, float, float]:
    position = r.one(joint, KC["origin-offset"], "origin-offset", required=False)
    if position is None:
        return (0.0, 0.0, 0.0)
    coords = sorted(r.g.subjects(GEOM_COORD["of-position"], position), key=str)
    if not coords:
        return (0.0, 0.0, 0.0)
    if len(coords) > 1:
        r.error(position, f"has {len(coords)} position coordinates; keep exactly one")
        return (0.0, 0.0, 0.0)
    coord = coords[0]
    seen_by = r.one(coord, GEOM_COORD["as-seen-by"], "'as-seen-by' frame")
    if seen_by is not None and seen_by not in (proximal, distal):
        r.error(coord, f"a joint offset must be expressed in an attachment frame, not in {seen_by}")
    xyz = [r.number(coord, GEOM_COORD[a], f"coordinate {a}") for a in "xyz"]
    scale = r.factor(coord, _LENGTH_UNITS, "length")
    if any(v is None for v in xyz):
        return (0.0, 0.0, 0.0)
    return as_vec3(np.array(xyz, dtype=float) * scale)


def _limits(r: _Reader) -> dict[Node, Limits]:
    result: dict[Node, Limits] = {}
    for node in sorted(set(r.g.subjects(RDF.type, KC_EXT.JointLimits)), key=str):
        joint = r.one(node, KC_STAT["of-joint"], "of-joint")
        if joint is None:
            continue
        if joint in result:
            r.error(node, f"is a second set of limits for joint {joint}")
            continue
        values = {
            key: r.number(node, KC_EXT[key], key, required=False)
            for key in ("lower-position", "upper-position", "maximum-velocity", "maximum-effort")
        }
        lim = Limits(
            values["lower-position"], values["upper-position"], values["maximum-velocity"], values["maximum-effort"]
        )
        if lim.lower is not None and lim.upper is not None and lim.lower > lim.upper:
            r.error(node, f"its lower position limit {lim.lower:g} exceeds the upper one {lim.upper:g}")
        for key in ("maximum-velocity", "maximum-effort"):
            value = values[key]
            if value is not None and value < 0:
                r.error(node, f"{key} must not be negative ({value:g})")
        result[joint] = lim
    return result


def _default_positions(r: _Reader) -> dict[Node, float]:
    """Joint -> position value given in the model (e.g. the tutorial's q1 = 2 rad)."""
    result: dict[Node, float] = {}
    position_types = (KC_STAT.JointPosition, KC_STAT.RevoluteJointPosition)
    for cls in position_types:
        for node in sorted(set(r.g.subjects(RDF.type, cls)), key=str):
            if not r.values(node, QUDT.value):
                continue
            joint = r.one(node, KC_STAT["of-joint"], "of-joint")
            value = r.number(node, QUDT.value, "value")
            if joint is None or value is None:
                continue
            factor = 1.0
            units = r.units(node)
            if units & set(_ANGLE_UNITS):
                factor = r.factor(node, _ANGLE_UNITS, "angle")
            elif units & set(_LENGTH_UNITS):
                factor = r.factor(node, _LENGTH_UNITS, "length")
            result.setdefault(joint, value * factor)
    return result


def _resolve_root(
    r: _Reader,
    root: str | None,
    body_of: dict[Node, Node],
    body_names: dict[str, str],
    frame_names: dict[str, str],
) -> tuple[str | None, Node | None]:
    """(root body name, root frame IRI) for an explicit ``--root`` (a body or a frame)."""
    if root is None:
        return None, None
    for iri, nm in body_names.items():
        if root in (iri, nm):
            return nm, None
    for iri, nm in frame_names.items():
        if root in (iri, nm):
            frame = URIRef(iri)
            return body_names[str(body_of[frame])], frame
    r.problems.append(Problem("", root, "the chosen root is neither a body nor a frame of the model"))
    return None, None


def _root_frame(r: _Reader, body: Node, body_of: dict[Node, Node], intra: list[_StaticPose]) -> Node:
    frames = sorted((f for f, b in body_of.items() if b == body), key=str)
    placed = {sp.of for sp in intra if body_of[sp.of] == body}
    candidates = [f for f in frames if f not in placed]
    if len(candidates) == 1:
        return candidates[0]
    listed = ", ".join(str(c) for c in (candidates or frames))
    r.error(body, f"the root body has several candidate root frames ({listed}); choose one with --root FRAME")
    return frames[0]


def _frame_placements(
    r: _Reader,
    body_of: dict[Node, Node],
    reference: dict[Node, Node],
    intra: list[_StaticPose],
    edges: list[_Edge],
) -> dict[Node, Pose]:
    adjacency: dict[Node, list[tuple[Node, Pose]]] = {}
    for sp in intra:
        adjacency.setdefault(sp.wrt, []).append((sp.of, sp.pose))
        adjacency.setdefault(sp.of, []).append((sp.wrt, sp.pose.inverse()))
    placements: dict[Node, Pose] = {}
    for ref in reference.values():
        placements[ref] = Pose()
        queue = deque([ref])
        while queue:
            frame = queue.popleft()
            for nxt, pose in sorted(adjacency.get(frame, []), key=lambda t: str(t[0])):
                if nxt not in placements:
                    placements[nxt] = placements[frame].compose(pose)
                    queue.append(nxt)
    needed = {e.proximal for e in edges}
    for frame in sorted(body_of, key=str):
        if frame in placements:
            continue
        ref = reference[body_of[frame]]
        if frame in needed:
            r.error(frame, f"no pose coordinate places this frame with respect to {ref}, the frame of its body")
        else:
            r.warn(frame, f"no pose coordinate places this frame with respect to {ref}; it is left out")
    return placements


def _point_position(
    r: _Reader, point: Node, body: Node, body_of: dict[Node, Node], placements: dict[Node, Pose], depth: int = 0
) -> np.ndarray | None:
    """Position of ``point`` in ``body``'s reference frame."""
    for frame in r.g.subjects(GEOM.origin, point):
        if frame in placements and body_of.get(frame) == body:
            return np.array(placements[frame].translation)
    if depth > 8:
        return None
    for position in sorted(r.g.subjects(GEOM_REL.of, point), key=str):
        if not r.is_a(position, GEOM_REL.Position):
            continue
        base = r.one(position, GEOM_REL["with-respect-to"], "'with-respect-to' point")
        coords = sorted(r.g.subjects(GEOM_COORD["of-position"], position), key=str)
        if base is None or len(coords) != 1:
            continue
        seen_by = r.one(coords[0], GEOM_COORD["as-seen-by"], "'as-seen-by' frame")
        xyz = [r.number(coords[0], GEOM_COORD[a], f"coordinate {a}") for a in "xyz"]
        scale = r.factor(coords[0], _LENGTH_UNITS, "length")
        start = _point_position(r, base, body, body_of, placements, depth + 1)
        if seen_by not in placements or body_of.get(seen_by) != body:
            r.error(coords[0], f"is expressed in frame {seen_by}, which is not a placed frame of body {body}")
            return None
        if start is None or any(v is None for v in xyz):
            return None
        rot = np.array(placements[seen_by].rotation)
        return start + rot @ (np.array(xyz, dtype=float) * scale)
    return None


def _inertia(r: _Reader, body: Node, body_of: dict[Node, Node], placements: dict[Node, Pose]) -> Inertia | None:
    nodes = sorted(set(r.g.subjects(DYN.of, body)) | set(r.g.subjects(DYN["of-body"], body)), key=str)
    nodes = [n for n in nodes if r.is_a(n, DYN.RigidBodyInertia)]
    if not nodes:
        return None
    if len(nodes) > 1:
        r.error(body, f"has {len(nodes)} rigid-body inertias ({', '.join(map(str, nodes))}); keep exactly one")
        return None
    node = nodes[0]
    coords = sorted(r.g.subjects(DYN_COORD["of-inertia"], node), key=str)
    if len(coords) > 1:
        r.error(node, f"has {len(coords)} inertia coordinates; keep exactly one")
        return None
    if coords:
        return _inertia_2023(r, node, coords[0], body, body_of, placements)
    return _inertia_principal(r, node, body, body_of, placements)


def _inertia_2023(
    r: _Reader,
    node: Node,
    coord: Node,
    body: Node,
    body_of: dict[Node, Node],
    placements: dict[Node, Pose],
) -> Inertia | None:
    about = r.one(node, DYN.about, "reference point ('about')")
    seen_by = r.one(coord, GEOM_COORD["as-seen-by"], "'as-seen-by' frame")
    mass = r.number(coord, DYN_COORD.mass, "mass")
    names = ("ixx", "iyy", "izz")
    moments = [r.number(coord, DYN_COORD[k], k) for k in names]
    products = [r.number(coord, DYN_COORD[k], k, required=False) or 0.0 for k in ("ixy", "ixz", "iyz")]
    first = [0.0, 0.0, 0.0]
    if r.values(coord, DYN_COORD["first-moment-of-mass"]):
        first = r.number_list(coord, DYN_COORD["first-moment-of-mass"], "first-moment-of-mass") or first
    mass_scale = r.factor(coord, _MASS_UNITS, "mass")
    r.factor(coord, _INERTIA_UNITS, "moment-of-inertia")
    if about is None or seen_by is None or mass is None or any(m is None for m in moments):
        return None
    ixx, iyy, izz = moments
    ixy, ixz, iyz = products
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)
    point = _point_position(r, about, body, body_of, placements)
    if point is None:
        r.error(node, f"its reference point {about} cannot be located in body {body}")
        return None
    com_offset = np.array(first) / mass if mass else np.zeros(3)
    if np.any(com_offset):
        r.error(node, "a non-zero first moment of mass is not supported: give the inertia about the centre of mass")
        return None
    return _checked_inertia(r, node, mass * mass_scale, point, tensor, seen_by, body, body_of, placements)


def _inertia_principal(
    r: _Reader, node: Node, body: Node, body_of: dict[Node, Node], placements: dict[Node, Pose]
) -> Inertia | None:
    """The 2022 tutorial style: mass and principal moments on the inertia node itself."""
    mass = r.number(node, DYN.mass, "mass")
    moments = [r.number(node, DYN[k], k) for k in ("xx", "yy", "zz")]
    point_node = r.one(node, GEOM_REL["reference-point"], "reference point")
    seen_by = r.one(node, GEOM_COORD["as-seen-by"], "'as-seen-by' frame")
    mass_scale = r.factor(node, _MASS_UNITS, "mass")
    r.factor(node, _INERTIA_UNITS, "moment-of-inertia")
    if mass is None or any(m is None for m in moments) or point_node is None or seen_by is None:
        return None
    point = _point_position(r, point_node, body, body_of, placements)
    if point is None:
        r.error(node, f"its reference point {point_node} cannot be located in body {body}")
        return None
    tensor = np.diag(np.array(moments, dtype=float))
    return _checked_inertia(r, node, mass * mass_scale, point, tensor, seen_by, body, body_of, placements)


def _checked_inertia(
    r: _Reader,
    node: Node,
    mass: float,
    com: np.ndarray,
    tensor: np.ndarray,
    seen_by: Node,
    body: Node,
    body_of: dict[Node, Node],
    placements: dict[Node, Pose],
) -> Inertia | None:
    if seen_by not in placements or body_of.get(seen_by) != body:
        r.error(node, f"is expressed in frame {seen_by}, which is not a placed frame of body {body}")
        return None
    rot = np.array(placements[seen_by].rotation)
    if not np.array_equal(rot, np.eye(3)):
        tensor = rot @ tensor @ rot.T
        tensor = 0.5 * (tensor + tensor.T)  # exactly symmetric despite rounding
    warn = r.warn if r.inertia_warnings else lambda node, message: None
    if mass == 0.0 and np.any(tensor):
        if body in r.static_bodies:
            warn(node, "mass 0 with a rotational inertia: the inertia is ignored (its body never moves)")
        elif r.allow_nonphysical:
            warn(node, "a body of mass 0 cannot have a rotational inertia; it is ignored (the body is massless)")
        else:
            r.error(
                node,
                "a body of mass 0 cannot have a rotational inertia, and this body moves: give its mass "
                "(--allow-nonphysical-inertia ignores the inertia)",
            )
        return None
    problem = inertia_problem(mass, tensor)
    if problem:
        message, usable = problem
        if not (usable and r.allow_nonphysical):
            r.error(node, message + (" (--allow-nonphysical-inertia accepts it)" if usable else ""))
            return None
        warn(node, message + "; accepted because non-physical inertias are allowed")
    if mass == 0.0:
        return None
    return Inertia(mass, as_vec3(com), as_mat3(tensor))


def _model_name(r: _Reader, items: Iterable[object]) -> str:
    """A label on the kinematic chain, else the last two segments of the model's namespace."""
    for chain in sorted(set(r.g.subjects(RDF.type, KC.KinematicChain)), key=str):
        label = r.g.value(chain, RDFS.label)
        if label is not None:
            return c_identifier(str(label))
    iris = [str(getattr(i, "iri", i)) for i in items]
    prefix = iris[0] if iris else "model"
    for iri in iris[1:]:
        while not iri.startswith(prefix):
            prefix = prefix[:-1]
    cut = max(prefix.rfind("#"), prefix.rfind("/"))
    namespace = prefix[:cut] if cut > 0 else prefix
    segments = [s for s in namespace.replace(":", "/").split("/") if s and "." not in s]
    return c_identifier("_".join(segments[-2:]) or "model")
