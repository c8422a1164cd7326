"""Load JSON-LD model files into one rdflib graph, offline and strictly.

Each file is checked before it reaches the JSON-LD processor:

* every ``@context`` URL must be one that exsce ships (no network access);
* every key and every ``@type`` value must be defined by the file's own contexts.
  A term the file uses without listing the context that defines it (as the published
  comp-rob2b tutorial and Kinova models do) is resolved to the IRI of the shipped
  context that defines it and reported as a warning. Any other undefined term is an
  error: JSON-LD would otherwise drop it silently;
* compact IRIs must use a defined prefix, and node ids must be absolute.

The JSON order of ``between-attachments`` (proximal attachment first) is recorded,
because the RDF set it becomes is unordered.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rdflib
from rdflib.plugins.shared.jsonld.context import Context

from exsce.errors import ModelError, Problem, Severity
from exsce.inputs import DIRECTORY_MESSAGE as DIRECTORY_MESSAGE  # re-exported: part of this module's API
from exsce.inputs import loads, read_text
from exsce.model import contexts
from exsce.model.vocab import KC

# rdflib logs a traceback for every malformed typed literal ("abc"^^xsd:double); the
# validators report those values clearly, so keep rdflib quiet.
logging.getLogger("rdflib.term").setLevel(logging.CRITICAL)

#: URI schemes accepted in absolute IRIs; anything else before a colon is a prefix.
IRI_SCHEMES = frozenset({"http", "https", "urn", "file", "tag", "mailto", "_"})

#: Base IRI for parsing; an IRI that starts with it came from a relative reference.
_BASE = "urn:exsce:relative:"

_KEYWORDS = frozenset(
    {
        "@context",
        "@id",
        "@type",
        "@graph",
        "@value",
        "@language",
        "@list",
        "@set",
        "@reverse",
        "@index",
        "@base",
        "@vocab",
        "@included",
        "@nest",
        "@direction",
        "@json",
        "@none",
        "@version",
    }
)


@dataclass
class LoadedGraph:
    """The merged RDF of all model files, with provenance."""

    graph: rdflib.Graph
    files: dict[str, rdflib.Graph]
    attachment_order: dict[rdflib.URIRef, tuple[rdflib.URIRef, ...]] = field(default_factory=dict)
    warnings: list[Problem] = field(default_factory=list)
    #: namespace IRI -> prefix, from the prefixes the model files define themselves
    prefixes: dict[str, str] = field(default_factory=dict)

    def compact(self, iri: str) -> str:
        """``iri`` as the files would write it (``rob:link1``), or unchanged."""
        best = ""
        for namespace in self.prefixes:
            if iri.startswith(namespace) and len(namespace) > len(best) and len(iri) > len(namespace):
                best = namespace
        return f"{self.prefixes[best]}:{iri[len(best) :]}" if best else iri

    def compact_text(self, text: str) -> str:
        """``text`` with every IRI under a known namespace written compactly."""
        for namespace in sorted(self.prefixes, key=len, reverse=True):
            text = text.replace(namespace, self.prefixes[namespace] + ":")
        return text

    def files_of(self, node: rdflib.term.Node) -> str:
        """The file(s) that describe ``node`` (as subject), comma-separated."""
        names = [name for name, g in self.files.items() if (node, None, None) in g]
        if not names:
            names = [name for name, g in self.files.items() if (None, None, node) in g]
        return ", ".join(names)


@dataclass
class _FileCheck:
    """Problems and fixes found while pre-reading one file."""

    name: str
    ctx: Context
    library: contexts.ContextLibrary = contexts.ROBOT_CONTEXTS
    problems: list[Problem] = field(default_factory=list)
    patch: dict[str, Any] = field(default_factory=dict)
    attachments: dict[rdflib.URIRef, tuple[rdflib.URIRef, ...]] = field(default_factory=dict)


def read_json_file(path: Path) -> Any:
    """Parse a JSON file (:mod:`exsce.inputs`), turning every problem into a :class:`ModelError`."""
    try:
        text = read_text(path)
    except FileNotFoundError:
        raise ModelError([Problem(str(path), "", "no such file")]) from None
    except IsADirectoryError:
        raise ModelError([Problem(str(path), "", DIRECTORY_MESSAGE)]) from None
    except OSError as exc:
        raise ModelError([Problem(str(path), "", f"cannot be read: {exc}")]) from None
    try:
        return loads(text, str(path))
    except ModelError as exc:
        if not (text.lstrip().startswith("<") or path.suffix.lower() in (".urdf", ".xml", ".xacro")):
            raise
        hint = "; it looks like a URDF (XML) file: give it with --urdf FILE"
        raise ModelError([Problem(p.file, p.node, p.message + hint) for p in exc.problems]) from None


def load_jsonld_files(
    paths: Sequence[Path], strict: bool = False, library: contexts.ContextLibrary = contexts.ROBOT_CONTEXTS
) -> LoadedGraph:
    """Load and merge JSON-LD model files (see the module docstring for the checks)."""
    docs = [(str(p), read_json_file(Path(p))) for p in paths]
    return load_jsonld_documents(docs, strict=strict, library=library)


def load_jsonld_documents(
    docs: Iterable[tuple[str, Any]], strict: bool = False, library: contexts.ContextLibrary = contexts.ROBOT_CONTEXTS
) -> LoadedGraph:
    """Load and merge already-parsed JSON-LD documents given as ``(name, object)``.

    With ``strict``, warnings (terms used without their context) become errors. ``library``
    holds the context documents that remote ``@context`` URLs resolve to (default: the
    robot-model vocabularies). A relative IRI is accepted only where the file sets ``@base``.
    """
    union = rdflib.Graph()
    per_file: dict[str, rdflib.Graph] = {}
    problems: list[Problem] = []
    attachments: dict[rdflib.URIRef, tuple[rdflib.URIRef, ...]] = {}
    prefixes: dict[str, str] = {}
    for name, doc in docs:
        check = _check_document(name, doc, library)
        prefixes.update(_own_prefixes(doc))
        problems.extend(check.problems)
        if any(p.severity is Severity.ERROR for p in check.problems):
            continue
        graph = _parse(name, doc, check)
        per_file[name] = graph
        for triple in graph:
            union.add(triple)
        attachments.update(check.attachments)
    if strict:
        problems = [Problem(p.file, p.node, p.message, Severity.ERROR) for p in problems]
    errors = [p for p in problems if p.severity is Severity.ERROR]
    if errors:
        raise ModelError(errors)
    loaded = LoadedGraph(union, per_file, attachments, problems, prefixes)
    _check_relative_iris(loaded)
    return loaded


def _own_prefixes(doc: Any) -> dict[str, str]:
    """namespace -> prefix for the prefixes a document defines in its inline contexts."""
    raw = doc.get("@context", []) if isinstance(doc, dict) else []
    found: dict[str, str] = {}
    for entry in raw if isinstance(raw, list) else [raw]:
        if isinstance(entry, dict):
            for prefix, value in entry.items():
                if isinstance(value, str) and not prefix.startswith("@") and value.endswith(("/", "#", ":")):
                    found.setdefault(value, prefix)
    return found


def _inline_contexts(
    name: str, raw: Any, problems: list[Problem], library: contexts.ContextLibrary = contexts.ROBOT_CONTEXTS
) -> list[Any]:
    entries = raw if isinstance(raw, list) else [raw]
    inlined: list[Any] = []
    for entry in entries:
        if isinstance(entry, str):
            try:
                inlined.append(library.context_document(entry))
            except KeyError:
                problems.append(
                    Problem(
                        name,
                        "@context",
                        f"unknown context '{entry}': exsce resolves contexts offline and ships only {library.about}",
                    )
                )
        elif isinstance(entry, dict) or entry is None:
            inlined.append(entry)
        else:
            problems.append(Problem(name, "@context", f"a context must be a URL or an object, not {entry!r}"))
    return inlined


def _check_document(name: str, doc: Any, library: contexts.ContextLibrary = contexts.ROBOT_CONTEXTS) -> _FileCheck:
    empty = _FileCheck(name, Context(), library)
    if not isinstance(doc, dict):
        empty.problems.append(Problem(name, "", "a model file must hold one JSON object with '@context'"))
        return empty
    if "@context" not in doc:
        empty.problems.append(Problem(name, "", "has no '@context': exsce cannot tell what its keys mean"))
        return empty
    problems: list[Problem] = []
    inlined = _inline_contexts(name, doc["@context"], problems, library)
    if problems:
        empty.problems.extend(problems)
        return empty
    try:
        ctx = Context([c for c in inlined if c is not None], base=_BASE)
    except Exception as exc:  # rdflib raises assorted errors for malformed contexts
        empty.problems.append(Problem(name, "@context", f"invalid context: {exc}"))
        return empty
    check = _FileCheck(name, ctx, library)
    nodes = doc.get("@graph", [doc])
    if not isinstance(nodes, list):
        nodes = [nodes]
    for node in nodes:
        _check_node(check, node)
    return check


def _node_label(node: dict[str, Any]) -> str:
    ident = node.get("@id")
    if isinstance(ident, str):
        return ident
    return "(node without @id)"


def _check_node(check: _FileCheck, node: Any) -> None:
    if isinstance(node, list):
        for item in node:
            _check_node(check, item)
        return
    if not isinstance(node, dict):
        return
    label = _node_label(node)
    if "@value" in node:
        return
    if "@id" in node:
        _check_iri(check, label, node["@id"], "@id")
    types = node.get("@type", [])
    for type_name in types if isinstance(types, list) else [types]:
        if isinstance(type_name, str):
            _check_term(check, label, type_name, what="type")
    for key, value in node.items():
        if key.startswith("@"):
            if key not in _KEYWORDS:
                check.problems.append(Problem(check.name, label, f"unknown JSON-LD keyword '{key}'"))
            if key in ("@graph", "@list", "@set", "@included"):
                _check_node(check, value)
            continue
        term = _check_term(check, label, key, what="key")
        if term is not None and _is_id_valued(check, key):
            for item in value if isinstance(value, list) else [value]:
                if isinstance(item, str):
                    _check_iri(check, label, item, key)
        if term is not None and _is_vocab_valued(check, key):
            for item in value if isinstance(value, list) else [value]:
                if isinstance(item, str):
                    _check_term(check, label, item, what="value")
        if term is not None and check.ctx.expand(key) == str(KC["between-attachments"]):
            _record_attachments(check, node, value)
        _check_node(check, value)


def _is_id_valued(check: _FileCheck, key: str) -> bool:
    """True for terms whose string values are IRIs (and have no scoped @base of their own)."""
    term = check.ctx.terms.get(key)
    if term is None and key in check.patch and isinstance(check.patch[key], dict):
        definition = check.patch[key]
        return definition.get("@type") == "@id" and "@context" not in definition
    return term is not None and term.type == "@id" and not term.context


def _is_vocab_valued(check: _FileCheck, key: str) -> bool:
    """True for terms whose string values are themselves terms (``"@type": "@vocab"``)."""
    term = check.ctx.terms.get(key)
    if term is None and isinstance(check.patch.get(key), dict):
        return bool(check.patch[key].get("@type") == "@vocab")
    return term is not None and term.type == "@vocab"


def _check_term(check: _FileCheck, label: str, key: str, what: str) -> str | None:
    """Check that ``key`` (a property or a type name) is defined; return its IRI if so."""
    ctx = check.ctx
    if key in ctx.terms or key in check.patch:
        return key
    if ":" in key:
        prefix = key.split(":", 1)[0]
        if prefix in IRI_SCHEMES:
            return key
        pterm = ctx.terms.get(prefix)
        if pterm is not None and pterm.id:
            return key
        check.problems.append(
            Problem(
                check.name, label, f"{what} '{key}' uses the prefix '{prefix}', which no context of this file defines"
            )
        )
        return None
    candidates = check.library.known_terms().get(key, [])
    distinct = {json.dumps(d, sort_keys=True) for _, d in candidates}
    if len(distinct) == 1:
        url, definition = candidates[0]
        check.patch[key] = definition
        short = url.rsplit("/metamodels/", 1)[-1]
        check.problems.append(
            Problem(
                check.name,
                label,
                f"{what} '{key}' is not defined by the contexts this file lists; "
                f"read as in '{short}' (add that context to silence this)",
                Severity.WARNING,
            )
        )
        return key
    if candidates:
        where = ", ".join(sorted(u.rsplit("/metamodels/", 1)[-1] for u, _ in candidates))
        check.problems.append(
            Problem(
                check.name,
                label,
                f"{what} '{key}' is not defined by the contexts this file lists and means different "
                f"things in {where}: list the context you mean",
            )
        )
        return None
    check.problems.append(
        Problem(
            check.name,
            label,
            f"{what} '{key}' is not defined by any context of this file (nor by any vocabulary "
            "exsce knows); JSON-LD would drop it silently, so exsce rejects it",
        )
    )
    return None


def _check_iri(check: _FileCheck, label: str, value: Any, key: str) -> None:
    if not isinstance(value, str) or value.startswith("_:"):
        return
    if ":" not in value:
        if check.ctx.base and not check.ctx.base.startswith(_BASE):
            return  # relative to the file's own @base
        check.problems.append(
            Problem(check.name, label, f"'{key}' value '{value}' is a relative IRI; use a prefix (e.g. 'rob:{value}')")
        )
        return
    prefix = value.split(":", 1)[0]
    if prefix in IRI_SCHEMES:
        return
    pterm = check.ctx.terms.get(prefix)
    if pterm is None or not pterm.id:
        check.problems.append(
            Problem(check.name, label, f"'{key}' value '{value}' uses the prefix '{prefix}', which no context defines")
        )


def _record_attachments(check: _FileCheck, node: dict[str, Any], value: Any) -> None:
    ident = node.get("@id")
    if not isinstance(ident, str):
        return
    items = value if isinstance(value, list) else [value]
    iris = [rdflib.URIRef(check.ctx.resolve(v)) for v in items if isinstance(v, str)]
    check.attachments[rdflib.URIRef(check.ctx.resolve(ident))] = tuple(iris)


def _parse(name: str, doc: dict[str, Any], check: _FileCheck) -> rdflib.Graph:
    inlined = _inline_contexts(name, doc["@context"], [], check.library)
    if check.patch:
        inlined.append(check.patch)
    data = dict(doc)
    data["@context"] = inlined
    dataset = rdflib.Dataset(default_union=True)
    try:
        dataset.parse(data=json.dumps(data), format="json-ld", publicID=_BASE)
    except Exception as exc:  # the JSON-LD processor's errors are not a stable family
        raise ModelError([Problem(name, "", f"is not valid JSON-LD: {exc}")]) from None
    graph = rdflib.Graph()
    for s, p, o, _ in dataset.quads((None, None, None, None)):
        graph.add((s, p, o))
    return graph


def _check_relative_iris(loaded: LoadedGraph) -> None:
    problems = []
    for name, graph in loaded.files.items():
        for s, p, o in graph:
            for term in (s, p, o):
                if isinstance(term, rdflib.URIRef) and str(term).startswith(_BASE):
                    local = str(term)[len(_BASE) :]
                    problems.append(Problem(name, local, f"'{local}' is a relative IRI; give it a prefix"))
    if problems:
        raise ModelError(sorted(set(problems)))
