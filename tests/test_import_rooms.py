"""The modules of a room (one folder of ``gen/exsce``) import each other without a cycle.

Every import counts, also one inside a function (a lazy import hides a cycle, it does not untie it).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

GEN = Path(__file__).resolve().parents[1] / "gen"
#: rooms whose cycles are untied (issue 21, item 7); add a room here once its cycle is gone
ROOMS = ["exsce/bdd/run"]


def room_imports(room: str) -> dict[str, set[str]]:
    """Module -> the modules of the same room it imports (package ``__init__`` left out)."""
    folder = GEN / room
    package = room.replace("/", ".")
    names = {f"{package}.{p.stem}": p for p in folder.glob("*.py") if p.stem != "__init__"}
    out: dict[str, set[str]] = {}
    for name, path in names.items():
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module:
                found |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        out[name] = (found & names.keys()) - {name}
    return out


def cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle of ``graph`` (its modules, the first repeated at the end), or []."""
    done: set[str] = set()

    def visit(node: str, path: list[str]) -> list[str]:
        for nxt in sorted(graph[node]):
            if nxt in path:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in done:
                found = visit(nxt, [*path, nxt])
                if found:
                    return found
        done.add(node)
        return []

    for start in sorted(graph):
        found = visit(start, [start]) if start not in done else []
        if found:
            return found
    return []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("room", ROOMS)
def test_a_room_has_no_import_cycle(room: str) -> None:
    assert cycle(room_imports(room)) == []
