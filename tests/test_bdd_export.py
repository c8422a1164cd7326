"""exsce-bdd export: the JSON-LD written loads back to the same graph and the same features."""

from __future__ import annotations

from pathlib import Path

import pytest
from rdflib import XSD, Graph, Literal
from rdflib.compare import isomorphic

from exsce.bdd.api import load_graph

from bdd_support import DATA, run_cli, seco, seco_support


def _plain(g: Graph) -> Graph:
    """``"x"^^xsd:string`` as ``"x"`` (the same RDF 1.1 literal, two rdflib terms)."""
    out = Graph()
    for s, p, o in g:
        out.add((s, p, Literal(str(o)) if isinstance(o, Literal) and o.datatype == XSD.string else o))
    return out


def _grc_files() -> list[Path]:
    """The reference grc variation: nested lists (a set in a table row) and literals in rows."""
    return [
        seco("templates", "pickplace.tmpl.json"),
        seco("variations", "pickplace-grc-demo-pass.var.json"),
        *seco_support(),
    ]


@pytest.mark.parametrize("name", ["kitchen", "grc"])
def test_jsonld_export_round_trips(name: str, tmp_path: Path) -> None:
    files = [DATA / "kitchen"] if name == "kitchen" else _grc_files()
    out = tmp_path / f"{name}.json"
    assert run_cli("export", *files, "--format", "jsonld", "-o", out).returncode == 0
    assert isomorphic(_plain(load_graph(files).graph), _plain(load_graph([out]).graph)), name
    a = run_cli("gherkin", *files, "-o", tmp_path / f"{name}-a")
    b = run_cli("gherkin", out, "-o", tmp_path / f"{name}-b")
    assert a.returncode == b.returncode == 0, a.stderr + b.stderr
    for feature in (tmp_path / f"{name}-a").glob("*.feature"):
        assert feature.read_text() == (tmp_path / f"{name}-b" / feature.name).read_text()


def test_turtle_export_parses_to_the_same_graph(tmp_path: Path) -> None:
    out = tmp_path / "k.ttl"
    assert run_cli("export", DATA / "kitchen", "--format", "ttl", "-o", out).returncode == 0
    assert isomorphic(_plain(Graph().parse(out, format="turtle")), _plain(load_graph([DATA / "kitchen"]).graph))
