"""The files of one search point: a copy of the binding (and of its world, and a floor plan) with the values set.

:func:`load_base` reads the binding a search starts from; :func:`resolve` checks every parameter's place against
it (the pointer leads to a number, the world or the variation exists) and gives variation parameters their
distribution; :func:`point_files` is the point's files, relative to the folder they go in: ``<name>.run.json``,
and ``<name>.world.json`` / the floor plan when world or variation parameters are searched. The copy keeps
everything else of the binding but its floor-plan variants (a point is one world); paths in it are rewritten
for the folder the files go in. Every file is deterministic (sorted keys).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from exsce.bdd.search.space import Distribution, Parameter
from exsce.errors import ExsceError, Problem, UsageError


@dataclass(frozen=True)
class Base:
    """The binding a search starts from, its world and its floor-plan variation (None where it has none)."""

    binding: Path
    doc: dict[str, Any]
    world: Path | None
    world_doc: dict[str, Any] | None
    variation: Path | None


def _read(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError([Problem(str(path), "", f"cannot read the {what}: {exc}")]) from None
    except ValueError as exc:
        raise UsageError([Problem(str(path), "", f"the {what} is not JSON: {exc}")]) from None


def load_base(binding: Path) -> Base:
    """The binding file, its world file and the ``variants.floorplan.variation`` it names."""
    binding = binding.resolve()
    doc = _read(binding, "binding")
    if not isinstance(doc, dict):
        raise UsageError([Problem(str(binding), "", "a binding file is a JSON object")])
    world = world_doc = variation = None
    if isinstance(doc.get("world"), str):
        world = (binding.parent / doc["world"]).resolve()
        world_doc = _read(world, "world file")
        if not isinstance(world_doc, dict):
            raise UsageError([Problem(str(world), "", "a world file is a JSON object")])
    spec = (doc.get("variants") or {}).get("floorplan") if isinstance(doc.get("variants"), dict) else None
    if isinstance(spec, dict) and isinstance(spec.get("variation"), str):
        variation = (binding.parent / spec["variation"]).resolve()
    return Base(binding, doc, world, world_doc, variation)


def _step(node: Any, seg: str) -> tuple[Any, Any] | None:
    """(container, key) of ``seg`` in ``node``: a dict's key, an array's index or the name of an element."""
    if isinstance(node, dict):
        return node, seg
    if isinstance(node, list):
        if seg.isdigit() and int(seg) < len(node):
            return node, int(seg)
        named = [k for k, x in enumerate(node) if isinstance(x, dict) and x.get("name") == seg]
        if len(named) == 1:
            return node, named[0]
    return None


def _place(doc: Any, path: Sequence[str]) -> tuple[Any, Any] | str:
    """(container, key) the pointer ``path`` ends at, or why it cannot."""
    node = doc
    for depth, seg in enumerate(path):
        found = _step(node, seg)
        if found is None:
            at = "/" + "/".join(path[:depth])
            return f"{at or '/'} has no element '{seg}'"
        container, key = found
        if depth == len(path) - 1:
            old = container.get(key) if isinstance(container, dict) else container[key]
            if old is not None and (isinstance(old, bool) or not isinstance(old, (int, float))):
                return f"leads to {type(old).__name__} {json.dumps(old)[:60]}, not a number"
            return container, key
        if isinstance(container, dict) and key not in container:
            return f"/{'/'.join(path[:depth])} has no key '{seg}'"
        node = container[key]
    return "an empty pointer"


def resolve(params: Sequence[Parameter], base: Base) -> list[Parameter]:
    """Check each parameter's place against ``base``; a variation parameter without a distribution takes the one
    of its attribute in the variation file. UsageError listing every problem (file, parameter, what)."""
    problems: list[Problem] = []
    out: list[Parameter] = []
    draws: dict[str, Any] | None = None
    for p in params:
        where = str(base.binding)
        if p.scope == "variation":
            if base.variation is None or base.world_doc is None:
                problems.append(Problem(where, p.name, 'needs the binding\'s "variants": {"floorplan": {"variation"}}'))
                continue
            if draws is None:
                try:
                    from exsce.env.variation import variation_draws

                    draws = variation_draws(base.variation)
                except ExsceError as exc:
                    problems += exc.problems
                    draws = {}
            d = draws.get(p.path[0])
            if d is None:
                known = ", ".join(sorted(draws)) or "none"
                why = f"the variation varies no such attribute ({known})"
                problems.append(Problem(str(base.variation), p.name, why))
                continue
            out.append(p if p.dist is not None else replace(p, dist=_variation_dist(d)))
            continue
        doc = base.doc if p.scope == "binding" else base.world_doc
        if doc is None:
            problems.append(Problem(where, p.name, "the binding names no world file"))
            continue
        found = _place(doc, p.path)
        if isinstance(found, str):
            problems.append(Problem(where if p.scope == "binding" else str(base.world), p.name, found))
            continue
        out.append(p)
    names = [p.name for p in params]
    for n in sorted({n for n in names if names.count(n) > 1}):
        problems.append(Problem("", n, "given twice"))
    if problems:
        raise UsageError(problems)
    return out


def _variation_dist(d: Any) -> Distribution:
    from exsce.env.variation import draw_bounds

    kind, args = draw_bounds(d)
    if kind == "normal":
        mean, std = args[0], args[1]
        lo = args[2] if math.isfinite(args[2]) else mean - 3 * std
        hi = args[3] if math.isfinite(args[3]) else mean + 3 * std
        args = (mean, std, lo, hi)
    return Distribution(kind, tuple(args))


def _set(doc: Any, path: Sequence[str], value: float, integer: bool) -> None:
    found = _place(doc, path)
    assert not isinstance(found, str), found  # resolve() checked it
    container, key = found
    container[key] = int(value) if integer else float(value)


def _dump(doc: Any) -> str:
    return json.dumps(doc, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def point_files(
    base: Base, params: Sequence[Parameter], values: Sequence[float], name: str, folder: Path
) -> dict[str, str]:
    """The point's files (name relative to ``folder``, text), its binding first: ``<name>.run.json``.

    Raises ModelError when the values make the floor plan invalid (a variation parameter)."""
    from exsce.bdd.run.jobs import relocate_world

    doc = json.loads(json.dumps(base.doc))
    doc.pop("variants", None)
    doc.pop("search", None)
    files: dict[str, str] = {}
    world = None if base.world_doc is None else json.loads(json.dumps(base.world_doc))
    world_changed = False
    plan_values = {}
    for p, v in zip(params, values, strict=True):
        integer = p.dist is not None and p.dist.kind == "int"
        if p.scope == "binding":
            _set(doc, p.path, v, integer)
        elif p.scope == "world":
            _set(world, p.path, v, integer)
            world_changed = True
        else:
            plan_values[p.path[0]] = float(v)
    if plan_values:
        from exsce.env.variation import variant_with

        assert base.variation is not None and world is not None
        plan_file, text = variant_with(base.variation, plan_values, name)
        files[plan_file] = text
        world["floorplan"] = plan_file
        world_changed = True
    if world_changed:
        assert base.world is not None and world is not None
        relocated = relocate_world(world, base.world, folder)
        if plan_values:
            relocated["floorplan"] = world["floorplan"]  # beside the world copy
        files[f"{name}.world.json"] = _dump(relocated)
        doc["world"] = f"{name}.world.json"
    elif base.world is not None:
        doc["world"] = Path(os.path.relpath(base.world, folder.resolve())).as_posix()
    return {f"{name}.run.json": _dump(doc), **files}
