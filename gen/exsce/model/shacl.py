"""Structural validation of a loaded model graph with exsce's own SHACL shapes.

The shapes live in ``exsce/model/shapes/*.ttl`` (package data). They check what the
comp-rob2b tutorial prose requires of each type (a bound vector has a start, a joint
has two attachment frames, a coordinate names its frame, direction cosines are lists
of three numbers, ...) plus the exsce kinematic-chain extension (prismatic and
fixed joints, axis directions, joint limits) and the articulated-object vocabularies
(objects, object links, typed geometry, joint states; ``object.ttl``). They apply by class, so every node
typed with a class is checked, whichever file it came from.

Semantic checks (rotations orthonormal, one tree, inertia positive definite, ...)
are not SHACL's job and live elsewhere in :mod:`exsce.model`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from importlib import resources

import rdflib
from rdflib import RDF, Graph
from rdflib.collection import Collection
from rdflib.namespace import SH
from rdflib.term import BNode, Literal, Node, URIRef

from exsce.errors import Problem, Severity
from exsce.model import vocab

#: Package (and folder inside it) that holds the shapes.
SHAPES_PACKAGE = "exsce.model"
SHAPES_FOLDER = "shapes"

#: Prefixes used to print property paths in messages.
_PREFIXES: tuple[tuple[str, str], ...] = (
    ("geom", str(vocab.GEOM)),
    ("geom-rel", str(vocab.GEOM_REL)),
    ("geom-coord", str(vocab.GEOM_COORD)),
    ("geom-op", str(vocab.GEOM_OP)),
    ("kc", str(vocab.KC)),
    ("kc-stat", str(vocab.KC_STAT)),
    ("kc-op", str(vocab.KC_OP)),
    ("kc-ext", str(vocab.KC_EXT)),
    ("dyn", str(vocab.DYN)),
    ("dyn-coord", str(vocab.DYN_COORD)),
    ("algo", str(vocab.ALGO)),
    ("qudt", str(vocab.QUDT)),
    ("obj", "https://hbrs-sesame.github.io/metamodels/object#"),
    ("poly", "https://hbrs-sesame.github.io/metamodels/polytope#"),
    ("st", "https://hbrs-sesame.github.io/metamodels/state#"),
    ("obj-ext", "https://w3id.org/exsce/metamodels/object-extension#"),
    ("rdf", str(RDF)),
)


@cache
def shapes_graph() -> Graph:
    """All shapes exsce ships, parsed once (treat the result as read-only)."""
    graph = Graph()
    folder = resources.files(SHAPES_PACKAGE).joinpath(SHAPES_FOLDER)
    names = sorted(entry.name for entry in folder.iterdir() if entry.name.endswith(".ttl"))
    if not names:
        raise RuntimeError(f"no SHACL shapes found in {SHAPES_PACKAGE}/{SHAPES_FOLDER}")
    for name in names:
        graph.parse(data=folder.joinpath(name).read_text(encoding="utf-8"), format="turtle")
    return graph


def _compact(iri: Node) -> str:
    text = str(iri)
    for prefix, namespace in _PREFIXES:
        if text.startswith(namespace) and len(text) > len(namespace):
            return f"{prefix}:{text[len(namespace) :]}"
    return f"<{text}>" if isinstance(iri, URIRef) else text


def _path_text(report: Graph, path: Node | None) -> str:
    """A readable SHACL property path: ``kc:joints``, ``^geom:simplices``, ``a/b``."""
    if path is None:
        return ""
    if isinstance(path, URIRef):
        return _compact(path)
    if (path, RDF.first, None) in report:
        return "/".join(_path_text(report, step) for step in Collection(report, path))
    for predicate, template in (
        (SH.inversePath, "^{}"),
        (SH.zeroOrMorePath, "({})*"),
        (SH.oneOrMorePath, "({})+"),
        (SH.zeroOrOnePath, "({})?"),
    ):
        inner = report.value(path, predicate)
        if inner is not None:
            return template.format(_path_text(report, inner))
    alternatives = report.value(path, SH.alternativePath)
    if alternatives is not None:
        return "|".join(_path_text(report, step) for step in Collection(report, alternatives))
    return ""


def _node_text(node: Node) -> str:
    if isinstance(node, BNode):
        return f"_:{node}"
    return str(node)


def _message(report: Graph, result: Node) -> str:
    messages = sorted(str(m) for m in report.objects(result, SH.resultMessage))
    message = " ".join(messages) if messages else "The node does not conform to a shape."
    path = _path_text(report, report.value(result, SH.resultPath))
    if path:
        local = path.rsplit(":", 1)[-1]
        if local not in message:
            message = f"{message} [{path}]"
    value = report.value(result, SH.value)
    if isinstance(value, Literal):
        message = f"{message} Found: {value!s}."
    elif isinstance(value, URIRef):
        message = f"{message} Found: {_compact(value).strip('<>')}."
    return message


def _as_plain_graph(data: Graph) -> Graph:
    """The union of all graphs of ``data`` as one plain :class:`rdflib.Graph`.

    pySHACL validates every named graph of a Dataset separately; exsce models refer
    across files, so the shapes must see the union.
    """
    if type(data) is Graph:
        return data
    union = Graph()
    if hasattr(data, "quads"):
        for s, p, o, _g in data.quads((None, None, None, None)):
            union.add((s, p, o))
    else:
        for triple in data:
            union.add(triple)
    return union


def shacl_problems(data: rdflib.Graph, files_of: Callable[[Node], str], shapes: Graph | None = None) -> list[Problem]:
    """Validate ``data`` with exsce's SHACL shapes and return every finding.

    ``data`` may be a plain Graph or a Dataset (its graphs are validated as one
    union). ``files_of(node)`` names the file(s) a node comes from; it is used for
    :attr:`Problem.file`. Violations become errors, sh:Warning and sh:Info results
    become warnings. The list is sorted and free of duplicates. ``shapes`` replaces the
    robot-model shapes (another stage's own shapes graph).
    """
    import pyshacl  # slow to import: only when validation is actually requested

    _conforms, report, _text = pyshacl.validate(
        _as_plain_graph(data),
        shacl_graph=shapes if shapes is not None else shapes_graph(),
        inference="none",
        abort_on_first=False,
        allow_infos=True,
        allow_warnings=True,
        advanced=False,
        meta_shacl=False,
        inplace=True,
    )
    # With allow_warnings, ``conforms`` is True when there are only warnings: read
    # the report in every case.
    assert isinstance(report, Graph)
    problems: set[Problem] = set()
    # Only top-level results: nested sh:detail results (of sh:node and friends) are
    # explained by the message of the result that carries them.
    top_level = {
        result
        for validation in report.subjects(RDF.type, SH.ValidationReport)
        for result in report.objects(validation, SH.result)
    }
    for result in top_level:
        focus = report.value(result, SH.focusNode)
        if focus is None:
            continue
        severity = report.value(result, SH.resultSeverity)
        problems.add(
            Problem(
                file=files_of(focus),
                node=_node_text(focus),
                message=_message(report, result),
                severity=Severity.ERROR if severity == SH.Violation else Severity.WARNING,
            )
        )
    return sorted(problems)
