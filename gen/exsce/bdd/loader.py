"""Load BDD JSON-LD files offline into one rdflib graph, with the robot models' loader."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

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
    """Load parsed JSON-LD documents ``(name, object)``; undefined keys are reported (ModelError)."""
    return load_jsonld_documents(docs, strict=strict, library=BDD_CONTEXTS)


def load_bdd_files(paths: Sequence[Path | str], strict: bool = False) -> LoadedGraph:
    """Load and merge BDD JSON-LD files (JSON errors and undefined terms → ModelError, exit 2)."""
    return load_bdd_documents([(str(p), read_json_file(Path(p))) for p in paths], strict=strict)
