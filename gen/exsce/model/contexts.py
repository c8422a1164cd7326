"""Offline resolution of JSON-LD ``@context`` URLs to the context documents exsce ships.

exsce never fetches a context over the network. Every known remote URL maps to a
document in ``exsce/model/contexts/`` that the project wrote: for the comp-rob2b
metamodels it defines the union of the 2022 and 2023 term sets with the same IRIs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

#: URL prefix -> folder (inside ``exsce/model/contexts``) holding the documents.
CONTEXT_ROOTS: dict[str, str] = {
    "https://comp-rob2b.github.io/metamodels/": "comp-rob2b/",
    "http://comp-rob2b.github.io/metamodels/": "comp-rob2b/",
    "https://w3id.org/exsce/metamodels/": "exsce/",
    "https://hbrs-sesame.github.io/metamodels/": "hbrs-sesame/",
}

#: The context documents every exported exsce model lists, in order.
EXSCE_MODEL_CONTEXTS: tuple[str, ...] = (
    "https://comp-rob2b.github.io/metamodels/geometry/structural-entities.json",
    "https://comp-rob2b.github.io/metamodels/geometry/spatial-relations.json",
    "https://comp-rob2b.github.io/metamodels/geometry/coordinates.json",
    "https://comp-rob2b.github.io/metamodels/kinematic-chain/structural-entities.json",
    "https://comp-rob2b.github.io/metamodels/newtonian-rigid-body-dynamics/structural-entities.json",
    "https://comp-rob2b.github.io/metamodels/newtonian-rigid-body-dynamics/coordinates.json",
    "https://comp-rob2b.github.io/metamodels/qudt.json",
    "https://w3id.org/exsce/metamodels/kinematic-chain-extension.json",
)

#: Contexts whose terms are known but that published models use without listing them.
LEGACY_CONTEXT = "https://w3id.org/exsce/metamodels/legacy-terms.json"


@dataclass(frozen=True)
class ContextLibrary:
    """A set of context documents shipped in one package, by the URL prefixes they answer.

    ``roots`` maps a URL prefix to a folder inside ``package``/``folder``; ``about`` names the
    vocabularies in messages. The robot-model library is :data:`ROBOT_CONTEXTS`; other stages
    (e.g. :mod:`exsce.bdd`) pass their own to :func:`exsce.model.jsonld_loader.load_jsonld_documents`.
    """

    package: str
    roots: tuple[tuple[str, str], ...]
    about: str
    folder: str = "contexts"

    def _resource_path(self, url: str) -> str | None:
        for prefix, folder in self.roots:
            if url.startswith(prefix):
                return folder + url[len(prefix) :]
        return None

    def text(self, url: str) -> str | None:
        """The shipped document for ``url`` as text, or None."""
        return _library_text(self, url)

    def context_document(self, url: str) -> dict[str, Any]:
        """The ``@context`` object of the shipped document for ``url`` (``KeyError`` if none)."""
        text = self.text(url)
        if text is None:
            raise KeyError(url)
        ctx = json.loads(text)["@context"]
        assert isinstance(ctx, dict)
        return ctx

    def urls(self) -> tuple[str, ...]:
        """Every context URL of the library (one canonical URL per document)."""
        return _library_urls(self)

    def known_terms(self) -> dict[str, list[tuple[str, Any]]]:
        """Term name -> [(context URL, absolute definition)] over the library's documents."""
        return _library_terms(self)


@cache
def _library_text(lib: ContextLibrary, url: str) -> str | None:
    rel = lib._resource_path(url)
    if rel is None:
        return None
    parts = rel.split("/")
    # a URL from an input file: only plain names inside the library folder (no '..', no empty or
    # over-long parts, no NUL or backslash), so a context URL can neither leave the folder nor crash the lookup
    if any(p in ("", ".", "..") or len(p) > 200 or "\0" in p or "\\" in p for p in parts):
        return None
    node = resources.files(lib.package).joinpath(lib.folder, *parts)
    try:
        if not node.is_file():
            return None
        return node.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None


@cache
def _library_urls(lib: ContextLibrary) -> tuple[str, ...]:
    urls: list[str] = []
    root = resources.files(lib.package).joinpath(lib.folder)
    seen_folders: set[str] = set()
    for prefix, folder in lib.roots:
        if folder in seen_folders:
            continue
        seen_folders.add(folder)
        base = root.joinpath(*folder.strip("/").split("/"))
        stack = [(base, "")]
        while stack:
            node, rel = stack.pop()
            for child in node.iterdir():
                name = rel + child.name
                if child.is_dir():
                    stack.append((child, name + "/"))
                elif child.name.endswith(".json"):
                    urls.append(prefix + name)
    return tuple(sorted(urls))


@cache
def _library_terms(lib: ContextLibrary) -> dict[str, list[tuple[str, Any]]]:
    table: dict[str, list[tuple[str, Any]]] = {}
    for url in lib.urls():
        ctx = lib.context_document(url)
        prefixes = {k: v for k, v in ctx.items() if isinstance(v, str) and "://" in v}

        def absolute(value: str, prefixes: dict[str, str] = prefixes) -> str:
            if ":" in value and not value.startswith("@"):
                pfx, local = value.split(":", 1)
                if pfx in prefixes:
                    return prefixes[pfx] + local
            return value

        for term, definition in ctx.items():
            if term in prefixes or term.startswith("@"):
                continue
            if isinstance(definition, str):
                resolved: Any = absolute(definition)
            else:
                resolved = dict(definition)
                resolved["@id"] = absolute(resolved["@id"])
                if isinstance(resolved.get("@type"), str) and not resolved["@type"].startswith("@"):
                    resolved["@type"] = absolute(resolved["@type"])
            table.setdefault(term, []).append((url, resolved))
    return table


#: The robot-model contexts (comp-rob2b metamodels and the exsce extension).
ROBOT_CONTEXTS = ContextLibrary(
    "exsce.model",
    tuple(CONTEXT_ROOTS.items()),
    "the comp-rob2b metamodels and its own extension (see 'exsce-gen validate --help')",
)


def is_known_context(url: str) -> bool:
    """True when ``url`` resolves to a context document that exsce ships."""
    return ROBOT_CONTEXTS.text(url) is not None


def context_document(url: str) -> dict[str, Any]:
    """The ``@context`` object of the shipped document for ``url``.

    Raises ``KeyError`` when exsce ships no document for that URL.
    """
    return ROBOT_CONTEXTS.context_document(url)


def shipped_context_urls() -> tuple[str, ...]:
    """Every context URL exsce can resolve (one canonical URL per document)."""
    return ROBOT_CONTEXTS.urls()


def known_terms() -> dict[str, list[tuple[str, Any]]]:
    """Term name -> [(context URL, absolute definition)] over all shipped documents.

    Definitions are made absolute (compact IRIs expanded) so that they can be injected
    into any other context. Used to resolve a term that a file uses without listing the
    context that defines it.
    """
    return ROBOT_CONTEXTS.known_terms()
