"""The plan as JSON-LD in the FloorPlan vocabulary: spaces, walls, features, openings (``voids``), frames,
poses with coordinates (x, y, z in m, ``alpha`` = rotation about z in rad) and 3D shapes.

The context ships with the package (``contexts/floorplan.jsonld``) and is embedded in the output, so
nothing is fetched; :func:`validate` checks a document against the project's SHACL shapes.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from typing import Any

import numpy as np

from exsce.env.geometry import Geometry
from exsce.env.outputs import mesh
from exsce.errors import ModelError, Problem


def context() -> dict[str, Any]:
    """The shipped JSON-LD context (a dict with the ``@context`` key's value)."""
    text = resources.files("exsce.env").joinpath("contexts/floorplan.jsonld").read_text(encoding="utf-8")
    ctx: dict[str, Any] = json.loads(text)["@context"]
    return ctx


def _num(v: float) -> float:
    return float(round(v, 12)) + 0.0


def document(geom: Geometry) -> dict[str, Any]:
    """The JSON-LD document of ``geom``."""
    ctx = dict(context())
    ctx["plan"] = f"urn:exsce:floorplan:{geom.name}:"
    graph: list[dict[str, Any]] = []

    def i(name: str) -> str:
        return f"plan:{name}"

    for fr in geom.frames.values():
        graph.append({"@id": i(fr.name), "@type": "Frame"})
        if fr.parent is None:
            continue
        pose = f"pose-{fr.name}-wrt-{fr.parent}"
        t = fr.local
        graph.append({"@id": i(pose), "@type": "Pose", "of": i(fr.name), "with-respect-to": i(fr.parent)})
        graph.append(
            {
                "@id": i(f"coord-{pose}"),
                "@type": ["PoseCoordinate", "VectorXYZ", "EulerAnglesZ"],
                "of-pose": i(pose),
                "as-seen-by": i(fr.parent),
                "x": _num(t[0, 3]),
                "y": _num(t[1, 3]),
                "z": _num(t[2, 3]),
                "alpha": _num(math.atan2(t[1, 0], t[0, 0])),
            }
        )

    def polygon(name: str, pts: np.ndarray) -> str:
        graph.append({"@id": i(name), "@type": "Polygon", "points": [f"{_num(x)!r} {_num(y)!r}" for x, y in pts]})
        return i(name)

    parts = mesh.parts(geom)
    graph.append({"@id": i(geom.name), "@type": "FloorPlan", "spaces": [i(s.name) for s in geom.spaces]})
    for s in geom.spaces:
        feats = [f for f in geom.features if f.space == s.name]
        graph.append(
            {
                "@id": i(s.name),
                "@type": "Space",
                "frame": i(s.frame),
                "shape": polygon(f"{s.name}-polygon", s.polygon),
                "walls": [i(w.name) for w in s.walls],
                "features": [i(f.name) for f in feats],
            }
        )
        for w in s.walls:
            m = parts[w.name]
            graph.append(
                {
                    "@id": i(w.name),
                    "@type": "Wall",
                    "frame": i(w.frame),
                    "thickness": _num(w.thickness),
                    "height": _num(w.height),
                    "shape": polygon(f"{w.name}-polygon", w.footprint_local()),
                    "3d-shape": i(f"{w.name}-polyhedron"),
                }
            )
            graph.append(
                {
                    "@id": i(f"{w.name}-polyhedron"),
                    "@type": "Polyhedron",
                    "points": [" ".join(repr(_num(c)) for c in p) for p in m.vertices],
                    "faces": [" ".join(str(int(k)) for k in face) for face in m.faces],
                }
            )
        for f in feats:
            graph.append(
                {
                    "@id": i(f.name),
                    "@type": ["Feature", "Column" if f.kind == "column" else "Divider"],
                    "frame": i(f.frame),
                    "height": _num(f.z1 - f.z0),
                    "shape": polygon(f"{f.name}-polygon", f.polygon),
                }
            )
    for o in geom.openings:
        graph.append(
            {
                "@id": i(o.name),
                "@type": ["Opening", "Entryway" if o.kind == "entryway" else "Window"],
                "frame": i(o.frame),
                "voids": [i(w) for w in o.walls],
                "width": _num(o.width),
                "height": _num(o.height),
                "thickness": _num(o.depth[1] - o.depth[0]),
            }
        )
    return {"@context": ctx, "@graph": graph}


def text(geom: Geometry) -> str:
    """The document serialised deterministically."""
    return json.dumps(document(geom), indent=1, sort_keys=False) + "\n"


def validate(doc_text: str, file: str = "") -> None:
    """Parse with rdflib and check the SHACL shapes; raises :class:`ModelError` listing violations."""
    import pyshacl
    import rdflib

    data = rdflib.Graph().parse(data=doc_text, format="json-ld")
    shapes_text = resources.files("exsce.env").joinpath("shapes/floorplan.ttl").read_text(encoding="utf-8")
    shapes = rdflib.Graph().parse(data=shapes_text, format="turtle")
    ok, report, _ = pyshacl.validate(data, shacl_graph=shapes, inference="none")
    if not ok:
        sh = rdflib.Namespace("http://www.w3.org/ns/shacl#")
        problems = [
            Problem(file, str(report.value(r, sh.focusNode)), str(report.value(r, sh.resultMessage)))
            for r in report.subjects(rdflib.RDF.type, sh.ValidationResult)
        ]
        raise ModelError(sorted(problems))


def files(geom: Geometry) -> dict[str, str | bytes]:
    """``jsonld/<name>.jsonld``."""
    return {f"jsonld/{geom.name}.jsonld": text(geom)}
