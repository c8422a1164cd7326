"""Write a loaded BDD graph as JSON-LD (compacted with the metamodel contexts) or Turtle."""

from __future__ import annotations

import json

from rdflib import Graph

from exsce.bdd.gherkin import unique_prefixes
from exsce.bdd.loader import BDD_CONTEXTS
from exsce.bdd.vocab import EXPORT_CONTEXTS, PREFIXES
from exsce.model.jsonld_loader import LoadedGraph


def _graph(loaded: LoadedGraph) -> Graph:
    loaded.prefixes = unique_prefixes(loaded.prefixes)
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
    nodes = [_inline_lists(n, g, loaded) for n in nodes]
    out = {
        "@context": [*EXPORT_CONTEXTS, {p: ns for ns, p in sorted(loaded.prefixes.items(), key=lambda kv: kv[1])}],
        "@graph": nodes,
    }
    return json.dumps(out, indent=2, sort_keys=False) + "\n"


def _list_items(g: Graph, head: object) -> list[object] | None:
    from rdflib import RDF, BNode

    if not isinstance(head, BNode) or (head, RDF.first, None) not in g:
        return None
    items: list[object] = []
    while head is not None and head != RDF.nil:
        items.append(g.value(head, RDF.first))
        head = g.value(head, RDF.rest)
    return items


def _inline_lists(value: object, g: Graph, loaded: LoadedGraph) -> object:
    """rdflib writes a list nested in a list as a reference to a blank node it then omits: write the list."""
    from rdflib import BNode, Literal, URIRef

    if isinstance(value, dict):
        return {k: _inline_lists(v, g, loaded) for k, v in value.items()}
    if isinstance(value, list):
        return [_inline_lists(v, g, loaded) for v in value]
    if isinstance(value, str) and value.startswith("_:"):
        items = _list_items(g, BNode(value[2:]))
        if items is not None:
            out: list[object] = []
            for item in items:
                if isinstance(item, URIRef):
                    out.append(loaded.compact(str(item)))
                elif isinstance(item, Literal):
                    out.append(item.toPython())
                else:
                    out.append(_inline_lists(f"_:{item}", g, loaded))
            return out
    return value
