"""Write an exsce index as one JSON-LD document in the comp-rob2b vocabulary.

The document loads back (through :mod:`exsce.model.jsonld_loader` and
:mod:`exsce.model.graph_index`) to the same index. Layout, per body: frames with
origin and x/y/z bound vectors; a ``Pose`` + ``PoseCoordinate`` placing every frame
in the body's reference frame; the centre of mass as a point with a position
coordinate; a ``RigidBodyInertia`` about it with a ``RigidBodyInertiaCoordinate``.
Per joint: ``between-attachments`` (proximal first), the axis as the ``common-axis``
of two basis vectors when it is +x, +y or +z of the attachment frames, else as
exsce's ``axis-direction``; limits as exsce ``JointLimits``; a free-flyer as exsce's
``FloatingJoint`` (no axis); a mimic constraint as exsce's ``JointMimic`` (``of-joint``,
``mimicked-joint``, ``mimic-multiplier``, ``mimic-offset``). Numbers are written with
17 significant digits (``repr``), so nothing is lost.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from exsce.model.contexts import EXSCE_MODEL_CONTEXTS
from exsce.model.index import Frame, Joint, JointType, Pose, RobotModel

_STATE_CONTEXT = "https://comp-rob2b.github.io/metamodels/kinematic-chain/state.json"
_BASIS = {(1.0, 0.0, 0.0): "x", (0.0, 1.0, 0.0): "y", (0.0, 0.0, 1.0): "z"}
_FRAME_TYPES = ["3D", "Euclidean", "Frame", "Orthonormal", "RightHanded", "OriginVectorsXYZ"]


def _num(x: float) -> float:
    return float(x) + 0.0


class _Writer:
    def __init__(self, model: RobotModel, prefix: str, namespace: str) -> None:
        self.model = model
        self.prefix = prefix
        self.ns = namespace
        self.nodes: list[dict[str, Any]] = []

    def ref(self, iri: str) -> str:
        if iri.startswith(self.ns) and len(iri) > len(self.ns):
            return f"{self.prefix}:{iri[len(self.ns) :]}"
        return iri

    def frame_nodes(self, frame: Frame) -> list[str]:
        origin = frame.iri + "-origin"
        vectors = [f"{frame.iri}-{a}" for a in "xyz"]
        self.nodes.append({"@id": self.ref(origin), "@type": ["3D", "Euclidean", "Point"]})
        for v in vectors:
            self.nodes.append(
                {
                    "@id": self.ref(v),
                    "@type": ["3D", "Euclidean", "Vector", "BoundVector", "UnitLength"],
                    "start": self.ref(origin),
                }
            )
        self.nodes.append(
            {
                "@id": self.ref(frame.iri),
                "@type": _FRAME_TYPES,
                "origin": self.ref(origin),
                "vector-x": self.ref(vectors[0]),
                "vector-y": self.ref(vectors[1]),
                "vector-z": self.ref(vectors[2]),
            }
        )
        return [frame.iri, origin, *vectors]

    def pose_nodes(self, iri: str, of: str, wrt: str, pose: Pose) -> None:
        rot = np.asarray(pose.rotation)
        self.nodes.append(
            {
                "@id": self.ref(iri),
                "@type": "Pose",
                "geom-rel:of": {"@id": self.ref(of)},
                "with-respect-to": self.ref(wrt),
                "quantity-kind": ["Angle", "Length"],
            }
        )
        self.nodes.append(
            {
                "@id": self.ref(iri + "-coord"),
                "@type": ["PoseReference", "PoseCoordinate", "DirectionCosineXYZ", "VectorXYZ"],
                "of-pose": self.ref(iri),
                "as-seen-by": self.ref(wrt),
                "unit": ["UNITLESS", "M"],
                "direction-cosine-x": [_num(v) for v in rot[:, 0]],
                "direction-cosine-y": [_num(v) for v in rot[:, 1]],
                "direction-cosine-z": [_num(v) for v in rot[:, 2]],
                "x": _num(pose.translation[0]),
                "y": _num(pose.translation[1]),
                "z": _num(pose.translation[2]),
            }
        )

    def body_nodes(self) -> None:
        for body in self.model.bodies:
            ref_frame = self.model.frame(body.reference_frame)
            simplices: list[str] = []
            for frame in (f for f in self.model.frames if f.body == body.name):
                simplices += self.frame_nodes(frame)
                if frame.name != body.reference_frame:
                    self.pose_nodes(f"{frame.iri}-placement", frame.iri, ref_frame.iri, frame.placement)
            if body.inertia is not None:
                simplices.append(self.inertia_nodes(body.iri, ref_frame.iri, body.inertia))
            self.nodes.append(
                {
                    "@id": self.ref(body.iri),
                    "@type": ["SimplicialComplex", "RigidBody"],
                    "simplices": [self.ref(s) for s in simplices],
                }
            )

    def inertia_nodes(self, body_iri: str, frame_iri: str, inertia: Any) -> str:
        com = body_iri + "-com"
        self.nodes.append({"@id": self.ref(com), "@type": ["3D", "Euclidean", "Point"]})
        self.nodes.append(
            {
                "@id": self.ref(com + "-position"),
                "@type": "Position",
                "geom-rel:of": {"@id": self.ref(com)},
                "with-respect-to": self.ref(frame_iri + "-origin"),
                "quantity-kind": "Length",
            }
        )
        self.nodes.append(
            {
                "@id": self.ref(com + "-position-coord"),
                "@type": ["PositionReference", "PositionCoordinate", "VectorXYZ"],
                "of-position": self.ref(com + "-position"),
                "as-seen-by": self.ref(frame_iri),
                "unit": "M",
                "x": _num(inertia.com[0]),
                "y": _num(inertia.com[1]),
                "z": _num(inertia.com[2]),
            }
        )
        node = body_iri + "-inertia"
        self.nodes.append(
            {
                "@id": self.ref(node),
                "@type": "RigidBodyInertia",
                "dyn-ent:of": {"@id": self.ref(body_iri)},
                "about": self.ref(com),
                "quantity-kind": ["Mass", "LengthMass", "MomentOfInertia"],
            }
        )
        i = np.asarray(inertia.rotational)
        self.nodes.append(
            {
                "@id": self.ref(node + "-coord"),
                "@type": [
                    "InertiaReference",
                    "RigidBodyInertiaCoordinate",
                    "MassScalar",
                    "FirstMomentOfMassVectorXYZ",
                    "MomentOfInertiaXYZ",
                    "ProductOfInertiaXYZ",
                ],
                "of-inertia": self.ref(node),
                "unit": ["KiloGM", "M-KiloGM", "KiloGM-M2"],
                "as-seen-by": self.ref(frame_iri),
                "mass": _num(inertia.mass),
                "first-moment-of-mass": [0.0, 0.0, 0.0],
                "ixx": _num(i[0, 0]),
                "ixy": _num(i[0, 1]),
                "ixz": _num(i[0, 2]),
                "iyy": _num(i[1, 1]),
                "iyz": _num(i[1, 2]),
                "izz": _num(i[2, 2]),
            }
        )
        return com

    def joint_nodes(self, joint: Joint) -> None:
        parent_frame = self.model.frame(joint.parent_frame)
        child_frame = self.model.frame(joint.child_frame)
        if joint.type is JointType.FIXED and joint.placement != parent_frame.placement:
            # A rigid connection given as a pose between frames of two bodies.
            relative = parent_frame.placement.inverse().compose(joint.placement)
            self.pose_nodes(joint.iri, child_frame.iri, parent_frame.iri, relative)
            return
        kinds = {
            JointType.REVOLUTE: ["Joint", "RevoluteJoint"],
            JointType.PRISMATIC: ["Joint", "PrismaticJoint"],
            JointType.FIXED: ["Joint", "FixedJoint"],
            JointType.FLOATING: ["Joint", "FloatingJoint"],
        }
        node: dict[str, Any] = {
            "@id": self.ref(joint.iri),
            "@type": kinds[joint.type],
            "between-attachments": [self.ref(parent_frame.iri), self.ref(child_frame.iri)],
        }
        if joint.mimic is not None:
            self.nodes.append(
                {
                    "@id": self.ref(joint.iri + "-mimic"),
                    "@type": "JointMimic",
                    "of-joint": self.ref(joint.iri),
                    "mimicked-joint": self.ref(self.model.joint(joint.mimic.joint).iri),
                    "mimic-multiplier": _num(joint.mimic.multiplier),
                    "mimic-offset": _num(joint.mimic.offset),
                }
            )
        if joint.type not in (JointType.FIXED, JointType.FLOATING):
            basis = _BASIS.get(joint.axis)
            if basis:
                axis = joint.iri + "-common-axis"
                node["common-axis"] = self.ref(axis)
                self.nodes.append(
                    {
                        "@id": self.ref(axis),
                        "@type": "LineCollinearity",
                        "lines": [self.ref(f"{parent_frame.iri}-{basis}"), self.ref(f"{child_frame.iri}-{basis}")],
                    }
                )
            else:
                node["axis-direction"] = [_num(v) for v in joint.axis]
            if joint.offset != (0.0, 0.0, 0.0):
                self.offset_nodes(joint, node, parent_frame, child_frame)
            self.limit_nodes(joint)
            if joint.default_position is not None:
                self.nodes.append(
                    {
                        "@id": self.ref(joint.iri + "-default-position"),
                        "@type": ["JointReference", "JointPosition", "JointPositionCoordinate"],
                        "of-joint": self.ref(joint.iri),
                        "unit": "RAD" if joint.type is JointType.REVOLUTE else "M",
                        "value": _num(joint.default_position),
                    }
                )
        self.nodes.append(node)

    def offset_nodes(self, joint: Joint, node: dict[str, Any], parent_frame: Frame, child_frame: Frame) -> None:
        offset = joint.iri + "-offset"
        node["origin-offset"] = self.ref(offset)
        self.nodes.append(
            {
                "@id": self.ref(offset),
                "@type": "Position",
                "geom-rel:of": {"@id": self.ref(child_frame.iri + "-origin")},
                "with-respect-to": self.ref(parent_frame.iri + "-origin"),
                "quantity-kind": "Length",
            }
        )
        self.nodes.append(
            {
                "@id": self.ref(offset + "-coord"),
                "@type": ["PositionReference", "PositionCoordinate", "VectorXYZ"],
                "of-position": self.ref(offset),
                "as-seen-by": self.ref(parent_frame.iri),
                "unit": "M",
                "x": _num(joint.offset[0]),
                "y": _num(joint.offset[1]),
                "z": _num(joint.offset[2]),
            }
        )

    def limit_nodes(self, joint: Joint) -> None:
        lim = joint.limits
        if lim.is_empty():
            return
        node: dict[str, Any] = {"@id": self.ref(joint.iri + "-limits"), "@type": "JointLimits"}
        node["of-joint"] = self.ref(joint.iri)
        for key, value in (
            ("lower-position", lim.lower),
            ("upper-position", lim.upper),
            ("maximum-velocity", lim.velocity),
            ("maximum-effort", lim.effort),
        ):
            if value is not None:
                node[key] = _num(value)
        self.nodes.append(node)


def model_to_jsonld(model: RobotModel, namespace: str, prefix: str = "rob", label: str | None = None) -> dict[str, Any]:
    """The JSON-LD document (a dict) describing ``model``; IRIs under ``namespace`` are compacted."""
    w = _Writer(model, prefix, namespace)
    w.body_nodes()
    for joint in model.joints:
        w.joint_nodes(joint)
    chain: dict[str, Any] = {
        "@id": w.ref(namespace + "kinematic-chain"),
        "@type": "KinematicChain",
        "joints": [w.ref(j.iri) for j in model.joints],
        "label": label or model.name,
    }
    w.nodes.append(chain)
    contexts: list[Any] = [*EXSCE_MODEL_CONTEXTS, _STATE_CONTEXT, {prefix: namespace}]
    # 'of' means different things in two of these contexts: the nodes use the
    # compact IRIs geom-rel:of and dyn-ent:of instead.
    return {"@context": contexts, "@id": w.ref(namespace + "model"), "@graph": w.nodes}


def dumps(document: dict[str, Any]) -> str:
    """Stable, readable JSON text (same document → same bytes)."""
    return json.dumps(document, indent=2, ensure_ascii=False) + "\n"
