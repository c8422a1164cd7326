"""The pre-built index of the embedded default robot: loading it needs neither rdflib nor SHACL.

``default/kinova-gen3-7dof.index.json`` holds what the JSON-LD path (rdflib, the graph index,
the forward-dynamics check) makes of ``default/kinova-gen3-7dof.json``: the closed-world
:class:`RobotModel` and the load warnings, with the SHA-256 of the JSON-LD file it was
built from. :func:`exsce.model.api.load_model` uses it only for the embedded model loaded
unmodified (same hash) with default options; any other model, or the embedded one with
options, goes through the JSON-LD path. The test suite rebuilds the index and compares it
byte for byte, so it cannot go stale; rebuild it with::

    python -m exsce.model.prebuilt
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from exsce.errors import Problem, Severity
from exsce.model.index import Body, Frame, Inertia, Joint, JointType, Limits, Mimic, Pose, RobotModel
from exsce.model.validation import default_model_path, load_jsonld_model

#: Version of the index file layout.
FORMAT = "exsce-model-index/1"
#: The command that rewrites the index after the embedded JSON-LD (or the loader) changed.
REBUILD_COMMAND = "python -m exsce.model.prebuilt"


def index_path(model_path: Path) -> Path:
    """``x.json`` -> ``x.index.json`` (next to it)."""
    return model_path.with_name(model_path.name.removesuffix(".json") + ".index.json")


def _pose(p: Pose) -> dict[str, Any]:
    return {"rotation": [list(r) for r in p.rotation], "translation": list(p.translation)}


def _pose_from(d: dict[str, Any]) -> Pose:
    r = d["rotation"]
    return Pose((tuple(r[0]), tuple(r[1]), tuple(r[2])), tuple(d["translation"]))  # type: ignore[arg-type]


def model_to_data(model: RobotModel) -> dict[str, Any]:
    """``model`` (without its ``sources``) as plain JSON data."""
    bodies = []
    for b in model.bodies:
        inertia = None
        if b.inertia is not None:
            i = b.inertia
            inertia = {"mass": i.mass, "com": list(i.com), "rotational": [list(r) for r in i.rotational]}
        bodies.append(
            {
                "name": b.name,
                "iri": b.iri,
                "reference_frame": b.reference_frame,
                "inertia": inertia,
                "parent_joint": b.parent_joint,
            }
        )
    joints = [
        {
            "name": j.name,
            "iri": j.iri,
            "type": j.type.value,
            "parent": j.parent,
            "child": j.child,
            "parent_frame": j.parent_frame,
            "child_frame": j.child_frame,
            "placement": _pose(j.placement),
            "axis": list(j.axis),
            "offset": list(j.offset),
            "limits": [j.limits.lower, j.limits.upper, j.limits.velocity, j.limits.effort],
            "default_position": j.default_position,
            # only when set: the embedded model's index stays as it was
            **({"mimic": [j.mimic.joint, j.mimic.multiplier, j.mimic.offset]} if j.mimic else {}),
        }
        for j in model.joints
    ]
    frames = [{"name": f.name, "iri": f.iri, "body": f.body, "placement": _pose(f.placement)} for f in model.frames]
    return {"name": model.name, "root": model.root, "bodies": bodies, "joints": joints, "frames": frames}


def model_from_data(d: dict[str, Any], sources: tuple[str, ...]) -> RobotModel:
    """The inverse of :func:`model_to_data`."""
    bodies = []
    for b in d["bodies"]:
        i = b["inertia"]
        inertia = None
        if i is not None:
            r = i["rotational"]
            inertia = Inertia(i["mass"], tuple(i["com"]), (tuple(r[0]), tuple(r[1]), tuple(r[2])))  # type: ignore[arg-type]
        bodies.append(Body(b["name"], b["iri"], b["reference_frame"], inertia, b["parent_joint"]))
    joints = tuple(
        Joint(
            name=j["name"],
            iri=j["iri"],
            type=JointType(j["type"]),
            parent=j["parent"],
            child=j["child"],
            parent_frame=j["parent_frame"],
            child_frame=j["child_frame"],
            placement=_pose_from(j["placement"]),
            axis=tuple(j["axis"]),  # type: ignore[arg-type]
            offset=tuple(j["offset"]),  # type: ignore[arg-type]
            limits=Limits(*j["limits"]),
            default_position=j["default_position"],
            mimic=Mimic(*j["mimic"]) if "mimic" in j else None,
        )
        for j in d["joints"]
    )
    frames = tuple(Frame(f["name"], f["iri"], f["body"], _pose_from(f["placement"])) for f in d["frames"])
    return RobotModel(d["name"], d["root"], tuple(bodies), joints, frames, sources)


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def index_text(model: RobotModel, warnings: list[Problem], source: bytes, source_name: str) -> str:
    """The index file's text for ``model`` loaded from ``source`` (the bytes of file ``source_name``).

    A warning's file is stored as ``null`` when it is ``source_name`` (the path differs per install).
    ``singular-joints`` (:func:`exsce.model.dynamics_check.singular_joints`) spares generation
    that numeric check.
    """
    from exsce.model.dynamics_check import singular_joints

    data = {
        "format": FORMAT,
        "about": f"pre-built index of the embedded model; rebuild with: {REBUILD_COMMAND}",
        "source-sha256": _digest(source),
        "warnings": [
            [None if w.file == source_name else w.file, w.node, w.message, w.severity.value] for w in warnings
        ],
        "singular-joints": [s.joint for s in singular_joints(model)],
        "model": model_to_data(model),
    }
    return json.dumps(data, indent=1, ensure_ascii=True, allow_nan=False) + "\n"


def load_prebuilt(model_path: Path) -> tuple[RobotModel, list[Problem]] | None:
    """The model and warnings of the index next to ``model_path``, or ``None`` when there is no
    index of this format or it was built from other bytes than the file holds now."""
    try:
        source = model_path.read_bytes()
        data = json.loads(index_path(model_path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("source-sha256") != _digest(source):
        return None
    name = str(model_path)
    warnings = [Problem(name if f is None else f, node, msg, Severity(sev)) for f, node, msg, sev in data["warnings"]]
    model = model_from_data(data["model"], (name,))
    if not data["singular-joints"]:
        from exsce.model.dynamics_check import remember_regular

        remember_regular(model)
    return model, warnings


def build_text(model_path: Path) -> str:
    """The index text of ``model_path`` built through the full JSON-LD path (what the test compares)."""
    result = load_jsonld_model(model_path)
    return index_text(result.model, result.warnings, model_path.read_bytes(), str(model_path))


def main() -> int:
    """Rewrite the index of the embedded default robot."""
    path = default_model_path()
    index_path(path).write_text(build_text(path), encoding="utf-8")
    print(f"wrote {index_path(path)}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
