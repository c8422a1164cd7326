"""Load BDD JSON-LD files offline into one rdflib graph, with the robot models' loader."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from rdflib import RDF, BNode, URIRef
from rdflib.term import Node

from exsce.bdd.vocab import BDD
from exsce.model.contexts import ContextLibrary
from exsce.model.jsonld_loader import LoadedGraph, load_jsonld_documents, read_json_file

#: The context documents exsce ships for the two BDD metamodel generations (written by the
#: project: the same terms mapped to the same IRIs) and its extension.
BDD_CONTEXTS = ContextLibrary(
    "exsce.bdd",
    (
        ("https://secorolab.github.io/metamodels/acceptance-criteria/bdd/", "secorolab/acceptance-criteria/bdd/"),
        ("https://hbrs-sesame.github.io/metamodels/", "hbrs-sesame/"),
        ("https://w3id.org/exsce/metamodels/", "exsce/"),
    ),
    "the BDD metamodels of secorolab (2024+) and hbrs-sesame (2023) and the exsce extension",
)


def load_bdd_documents(docs: Iterable[tuple[str, Any]], strict: bool = False) -> LoadedGraph:
    """Load parsed JSON-LD documents ``(name, object)``; undefined keys are reported (ModelError).

    Large variation tables bypass the JSON-LD processor (:func:`_split_rows`): same triples, faster.
    """
    split = [(name, *_split_rows(doc)) for name, doc in docs]
    loaded = load_jsonld_documents([(n, d) for n, d, _ in split], strict=strict, library=BDD_CONTEXTS)
    for name, _, triples in split:
        for t in triples:
            loaded.graph.add(t)
            if name in loaded.files:
                loaded.files[name].add(t)
    return loaded


def load_bdd_files(paths: Sequence[Path | str], strict: bool = False) -> LoadedGraph:
    """Load and merge BDD JSON-LD files (JSON errors and undefined terms → ModelError, exit 2)."""
    return load_bdd_documents([(str(p), read_json_file(Path(p))) for p in paths], strict=strict)


#: a ``rows`` table with at least this many cells is read directly into RDF lists (the JSON-LD
#: processor takes ~0.5 ms per row); smaller ones, and any with a cell it cannot expand, go the usual way
FAST_ROWS_CELLS = 2000
_ROWS = BDD["rows"]
_SCHEMES = ("http:", "https:", "urn:", "file:")


def _prefixes(doc: dict[str, Any]) -> dict[str, str] | None:
    raw = doc.get("@context", [])
    out: dict[str, str] = {}
    for entry in raw if isinstance(raw, list) else [raw]:
        if isinstance(entry, dict):
            if "@base" in entry or "@vocab" in entry:
                return None
            out.update({k: v for k, v in entry.items() if isinstance(v, str) and not k.startswith("@")})
    return out


def _expand(cell: Any, prefixes: dict[str, str]) -> Node | None:
    """An IRI cell (CURIE or absolute IRI) or a list of them; None if the fast path cannot decide."""
    if isinstance(cell, list):
        return None if any(isinstance(c, list) for c in cell) else BNode()  # placeholder: built by the caller
    if not isinstance(cell, str) or ":" not in cell:
        return None
    if cell.startswith(_SCHEMES):
        return URIRef(cell)
    prefix, _, local = cell.partition(":")
    ns = prefixes.get(prefix)
    return URIRef(ns + local) if ns is not None and not local.startswith("//") else None


def _rdf_list(items: list[Node], triples: list[tuple[Node, Node, Node]]) -> Node:
    head: Node = RDF.nil
    for item in reversed(items):
        node = BNode()
        triples += [(node, RDF.first, item), (node, RDF.rest, head)]
        head = node
    return head


def _split_rows(doc: Any) -> tuple[Any, list[tuple[Node, Node, Node]]]:
    """``doc`` without its large ``rows`` tables and the triples of those tables (same RDF lists)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("@graph"), list):
        return doc, []
    prefixes = _prefixes(doc)
    if prefixes is None:
        return doc, []
    triples: list[tuple[Node, Node, Node]] = []
    graph = []
    for node in doc["@graph"]:
        rows = node.get("rows") if isinstance(node, dict) else None
        subject = _expand(node.get("@id"), prefixes) if isinstance(node, dict) else None
        if not isinstance(rows, list) or not isinstance(subject, URIRef) or sum(map(_len, rows)) < FAST_ROWS_CELLS:
            graph.append(node)
            continue
        out_rows: list[Node] = []
        local: list[tuple[Node, Node, Node]] = []
        for row in rows:
            cells = [_expand(c, prefixes) for c in row] if isinstance(row, list) else [None]
            if any(c is None for c in cells):
                break
            items: list[Node] = []
            for raw, cell in zip(row, cells, strict=True):
                if isinstance(cell, BNode):
                    inner = [_expand(c, prefixes) for c in raw]
                    if any(not isinstance(c, URIRef) for c in inner):
                        break
                    cell = _rdf_list(inner, local)  # type: ignore[arg-type]
                items.append(cell)  # type: ignore[arg-type]
            else:
                out_rows.append(_rdf_list(items, local))
                continue
            break
        if len(out_rows) != len(rows):
            graph.append(node)
            continue
        triples += local
        triples.append((subject, _ROWS, _rdf_list(out_rows, triples)))
        graph.append({k: v for k, v in node.items() if k != "rows"})
    return ({**doc, "@graph": graph} if triples else doc), triples


def _len(row: Any) -> int:
    return len(row) if isinstance(row, list) else 1
