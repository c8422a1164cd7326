"""Write a loaded BDD graph as JSON-LD (compacted with the metamodel contexts) or Turtle."""

from __future__ import annotations

import json

from rdflib import Graph

from exsce.bdd.loader import BDD_CONTEXTS
from exsce.bdd.vocab import EXPORT_CONTEXTS, PREFIXES
from exsce.model.jsonld_loader import LoadedGraph


def _graph(loaded: LoadedGraph) -> Graph:
    g = Graph()
    for t in loaded.graph:
        g.add(t)
    for ns, prefix in sorted(loaded.prefixes.items(), key=lambda kv: kv[1]):
        g.bind(prefix, ns, override=True, replace=True)
    for prefix, ns in PREFIXES.items():
        g.bind(prefix, ns, override=False)
    return g


def export_text(loaded: LoadedGraph, fmt: str) -> str:
    """The graph as ``ttl`` or ``jsonld`` text (deterministic: sorted nodes, the shipped contexts)."""
    g = _graph(loaded)
    if fmt == "ttl":
        return g.serialize(format="turtle")
    ctx: dict[str, object] = {}
    for url in EXPORT_CONTEXTS:
        ctx.update(BDD_CONTEXTS.context_document(url))
    for ns, prefix in loaded.prefixes.items():
        ctx.setdefault(prefix, ns)
    data = json.loads(g.serialize(format="json-ld", context=ctx, auto_compact=True))
    nodes = data.get("@graph", [data] if "@id" in data else [])
    for n in nodes:
        n.pop("@context", None)
    nodes.sort(key=lambda n: str(n.get("@id", "")))
    out = {
        "@context": [*EXPORT_CONTEXTS, {p: ns for ns, p in sorted(loaded.prefixes.items(), key=lambda kv: kv[1])}],
        "@graph": nodes,
    }
    return json.dumps(out, indent=2, sort_keys=False) + "\n"
