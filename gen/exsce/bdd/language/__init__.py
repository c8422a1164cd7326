"""The BDD text syntax (textX, ``bdd.tx``, close to RobBDD): ``.bdd``/``.scene`` files → bdd-dsl JSON-LD.

:func:`compile_files` parses the files (and the files they ``import``), resolves every
``<reference>`` and returns one JSON-LD document per source file, written with the current
metamodel's contexts. The documents then go through the same loader as hand-written JSON-LD,
so the text syntax gives the same graph and everything downstream is shared. Syntax and
reference errors name ``file:line:column``.

IRIs: a top-level element is its namespace (``(ns=p)``, else the file's first ``ns``) + name;
what a template or variant declares inside it (variables, clauses, quantifiers, Given/When/Then)
is ``<template IRI>/<name>``; set members are the set's namespace + member name.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from textx import TextXError, get_location, metamodel_from_file
from textx.metamodel import TextXMetaModel

from exsce.bdd.vocab import EXPORT_CONTEXTS, PREFIXES
from exsce.errors import ModelError, Problem
from exsce.inputs import position, read_text

HERE = Path(__file__).resolve().parent
#: prefixes the metamodel contexts define: a model namespace with one of these names is renamed
_RESERVED = {*PREFIXES, "xsd", "rdf", "rdfs"}
_SCENE_KEYS = {"obj": "objects", "ws": "workspaces", "agn": "agents", "cfg": "configurations"}
_PREDICATES: dict[str, tuple[str, tuple[tuple[str, str], ...]]] = {
    "LocatedAt": ("LocatedAtPredicate", (("obj", "ref-object"), ("ws", "ref-workspace"))),
    "IsNear": ("IsNearPredicate", (("agn", "ref-agent"), ("obj", "ref-object"))),
    "IsHeld": ("IsHeldPredicate", (("obj", "ref-object"), ("agn", "ref-agent"))),
    "MovesSafely": ("MoveSafelyPredicate", (("agn", "ref-agent"),)),
    "SortedInto": ("SortedIntoPredicate", (("obj", "ref-object"), ("ws", "ref-workspace"))),
    "CanReach": ("CanReachPredicate", (("agn", "ref-agent"), ("obj", "ref-object"))),
    "HasConfig": ("HasConfigPredicate", (("target", "config-target"), ("value", "config-var"))),
    "AtConfiguration": ("xbdd:AtConfigurationPredicate", (("agn", "ref-agent"), ("cfg", "configuration"))),
    "HoldsStill": ("xbdd:HoldsStillPredicate", (("agn", "ref-agent"),)),
    "KeepsDistance": ("xbdd:KeepsDistancePredicate", (("agn", "ref-agent"),)),
    "InState": ("xbdd:InStatePredicate", (("obj", "ref-object"), ("state", "state"))),
}
#: quantity arguments of the text syntax: attribute -> (JSON-LD term, SI unit)
_QUANTITIES = {"tol": ("tolerance", "rad"), "dist": ("distance", "m"), "duration": ("duration", "s")}
#: accepted units -> (SI unit, factor)
_UNITS = {
    "s": ("s", 1.0),
    "seconds": ("s", 1.0),
    "ms": ("s", 1e-3),
    "rad": ("rad", 1.0),
    "deg": ("rad", math.pi / 180),
    "m": ("m", 1.0),
    "cm": ("m", 1e-2),
    "mm": ("m", 1e-3),
}
#: units of a point target's coordinates (kept in its literal: the runner converts them)
_POINT_UNITS = tuple(k for k, (si, _f) in _UNITS.items() if si == "m")
_ACTIONS = {
    "PickPlace": ("bhv:Pick", "bhv:Place"),
    "Pick": ("bhv:Pick",),
    "Place": ("bhv:Place",),
    "Hold": ("xbdd:HoldBehaviour",),
    "MoveTo": ("xbdd:MoveToConfigurationBehaviour",),
    "Reach": ("xbdd:ReachBehaviour",),
    "OpenDoor": ("xbdd:OpenDoorBehaviour",),
}


def _number(x: float) -> str:
    """``x`` as the shortest text that reads back exactly (``0.0`` → ``0``)."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


@cache
def metamodel() -> TextXMetaModel:
    """The textX metamodel of the BDD text syntax."""
    return metamodel_from_file(str(HERE / "bdd.tx"), autokwd=True)


#: Deepest nesting of braces (templates, ``for all``, ``such that``, literal sets) the text syntax accepts.
MAX_NESTING = 32
#: What changes the nesting: strings and comments (skipped; an unterminated one runs to the end) and braces.
_NESTING = re.compile(r"""'[^'\\]*(?:\\.[^'\\]*)*'?|"[^"\\]*(?:\\.[^"\\]*)*"?|//[^\n]*|/\*[\s\S]*?(?:\*/|\Z)|[{}]""")


def check_nesting(text: str, file: str) -> None:
    """Refuse text whose braces nest deeper than :data:`MAX_NESTING` (the parser would exhaust Python's stack)."""
    depth = 0
    for m in _NESTING.finditer(text):
        token = m.group()
        if token == "{":
            depth += 1
            if depth > MAX_NESTING:
                line, col = position(text, m.start())
                raise ModelError([Problem(f"{file}:{line}:{col}", "", f"nested deeper than {MAX_NESTING} levels")])
        elif token == "}":
            depth -= 1


def parse_file(path: Path) -> Any:
    """The textX model of ``path``; syntax errors → :class:`ModelError` at ``file:line:column``."""
    try:
        text = read_text(path)
    except OSError as exc:
        raise ModelError([Problem(str(path), "", f"cannot read: {exc.strerror or exc}")]) from None
    check_nesting(text, str(path))
    try:
        model = metamodel().model_from_str(text, file_name=str(path))
    except TextXError as exc:
        msg = str(getattr(exc, "message", exc)).split(" => ")[0]
        msg = msg.split(": ", 1)[-1] if msg.startswith(str(path)) else msg
        raise ModelError([Problem(f"{path}:{exc.line or 0}:{exc.col or 0}", "", f"syntax error: {msg}")]) from None
    if isinstance(model, str):  # textX's result for a model with nothing in it
        raise ModelError([Problem(f"{path}:1:1", "", "nothing to read: the file is empty or holds only comments")])
    return model


@dataclass
class Symbol:
    """A named top-level element: its IRI, kind, textX object and members (name → IRI)."""

    kind: str
    iri: str
    obj: Any
    file: str
    members: dict[str, str] = field(default_factory=dict)
    #: for sets: the member IRIs (or values) in order; for scenes/compositions: entities by kind
    values: list[Any] = field(default_factory=list)
    content: dict[str, list[str]] = field(default_factory=dict)


@dataclass
class _Scope:
    """Names visible inside a template or variant (variables), besides the global symbols."""

    base: str
    variables: dict[str, str] = field(default_factory=dict)


class Compiler:
    """Resolves the parsed files and builds their JSON-LD nodes; problems are collected."""

    def __init__(self) -> None:
        self.models: dict[Path, Any] = {}
        self.order: list[Path] = []
        self.namespaces: dict[str, str] = {}
        self.file_ns: dict[Path, str | None] = {}
        self.symbols: dict[str, Symbol] = {}
        self.problems: list[Problem] = []
        self.nodes: dict[Path, list[dict[str, Any]]] = {}
        self.current: Path = Path()

    # --- loading -------------------------------------------------------------------------
    def load(self, path: Path, via: tuple[Path, ...] = ()) -> None:
        path = path.resolve() if path.exists() else path
        if path in self.models:
            return
        model = parse_file(path)
        self.models[path] = model
        for imp in model.imports:
            target = (path.parent / imp.path).resolve()
            if not target.is_file():
                self.error(imp, "", f"imported file '{imp.path}' not found", path)
                continue
            if target not in via:
                self.load(target, (*via, path))
        self.order.append(path)

    def error(self, obj: Any, node: str, message: str, file: Path | None = None) -> None:
        loc = get_location(obj)
        where = f"{file or self.current}:{loc.get('line') or 0}:{loc.get('col') or 0}"
        self.problems.append(Problem(where, node, message))

    # --- symbols ---------------------------------------------------------------------------
    def declare(self) -> None:
        for path in self.order:
            self.current = path
            model = self.models[path]
            first = None
            for ns in model.namespaces:
                name = f"{ns.name}-ns" if ns.name in _RESERVED else ns.name
                old = self.namespaces.get(name)
                if old is not None and old != ns.uri:
                    self.error(ns, ns.name, f"namespace defined twice with different IRIs ({old}, {ns.uri})")
                self.namespaces[name] = ns.uri
                first = first or ns.uri
            self.file_ns[path] = first
        for path in self.order:
            self.current = path
            for el in self.models[path].elements:
                self.declare_element(el, path)

    def ns_of(self, obj: Any) -> str:
        ns = getattr(obj, "ns", None)
        if ns is not None:
            key = f"{ns.ns}-ns" if ns.ns in _RESERVED else ns.ns
            if key not in self.namespaces:
                self.error(ns, obj.name, f"unknown namespace '{ns.ns}' (declare it with ns {ns.ns} = '...')")
                return "urn:exsce:unknown:"
            return self.namespaces[key]
        default = self.file_ns.get(self.current)
        if default is None:
            self.error(obj, obj.name, "no namespace: give (ns=...) or declare one with ns NAME = '...'")
            return "urn:exsce:unknown:"
        return default

    def declare_element(self, el: Any, path: Path) -> None:
        cls = el.__class__.__name__
        iri = self.ns_of(el) + el.name
        if el.name in self.symbols:
            prev = self.symbols[el.name]
            self.error(el, el.name, f"defined twice (first in {prev.file})")
            return
        sym = Symbol(cls, iri, el, str(path))
        ns = self.ns_of(el)
        if cls == "EntitySet":
            for m in el.items:
                sym.members[m.name] = ns + m.name
            sym.values = list(sym.members.values())
        elif cls == "SimilarSet":
            for i in range(1, el.count + 1):
                sym.members[f"{el.base}{i}"] = f"{ns}{el.base}{i}"
            sym.values = list(sym.members.values())
        elif cls == "Template":
            for v in el.variables:
                sym.members[v.name] = f"{iri}/{v.name}"
        elif cls == "UserStory":
            for v in el.variants:
                sym.members[v.name] = ns + v.name
        self.symbols[el.name] = sym

    def resolve(self, ref: Any, scope: _Scope | None, kinds: Sequence[str] = (), node: str = "") -> str | None:
        """The IRI ``<ref>`` names (a scope variable, a symbol or ``<symbol.member>``)."""
        path = ref.path
        head, _, member = path.partition(".")
        if not member and scope is not None and head in scope.variables:
            return scope.variables[head]
        sym = self.symbols.get(head)
        if sym is None:
            self.error(ref, node, f"<{path}>: unknown name '{head}'")
            return None
        if member:
            if member not in sym.members:
                self.error(ref, node, f"<{path}>: {sym.kind} {head} has no member '{member}'")
                return None
            return sym.members[member]
        if kinds and sym.kind not in kinds:
            self.error(ref, node, f"<{path}>: expected {' or '.join(kinds)}, found {sym.kind} {head}")
            return None
        return sym.iri

    def symbol_of(self, ref: Any) -> Symbol | None:
        return self.symbols.get(ref.path) if "." not in ref.path else None

    # --- compilation -------------------------------------------------------------------------
    def compile(self) -> list[tuple[str, Any]]:
        self.declare()
        docs = []
        for path in self.order:
            self.current = path
            nodes: list[dict[str, Any]] = []
            for el in self.models[path].elements:
                nodes += self.element(el)
            ctx = {name: uri for name, uri in sorted(self.namespaces.items())}
            docs.append((str(path), {"@context": [*EXPORT_CONTEXTS, ctx], "@graph": nodes}))
        return docs

    def element(self, el: Any) -> list[dict[str, Any]]:
        sym = self.symbols.get(el.name)
        if sym is None or sym.obj is not el:
            return []
        return getattr(self, "el_" + sym.kind.lower())(sym)

    def el_task(self, sym: Symbol) -> list[dict[str, Any]]:
        return [{"@id": sym.iri, "@type": "task:Task"}]

    def el_event(self, sym: Symbol) -> list[dict[str, Any]]:
        return [{"@id": sym.iri, "@type": "time:Event"}]

    def el_entityset(self, sym: Symbol) -> list[dict[str, Any]]:
        return [{"@id": sym.iri, "@type": "bdd:Set", "elements": list(sym.values)}]

    el_similarset = el_entityset

    def el_constset(self, sym: Symbol) -> list[dict[str, Any]]:
        items = []
        for v in sym.obj.items:
            value = self.value(v, None, sym.obj.name)
            if not isinstance(value, str):
                self.error(v, sym.obj.name, "a const set holds references (<name> or <set.member>)")
                continue
            items.append(value)
        sym.values = items
        return [{"@id": sym.iri, "@type": "bdd:Set", "elements": items}]

    def entities(self, sym: Symbol, seen: tuple[str, ...] = ()) -> dict[str, list[str]]:
        """objects/workspaces/agents of a scene or composition (compositions expanded)."""
        out: dict[str, list[str]] = {"objects": [], "workspaces": [], "agents": [], "configurations": []}
        if sym.kind == "Composition":
            ws = self.resolve(sym.obj.ws, None, node=sym.obj.name)
            if ws:
                out["workspaces"].append(ws)
        for part in sym.obj.parts:
            if part.comp:
                target = self.symbol_of(part.ref)
                if target is None or target.kind != "Composition":
                    self.resolve(part.ref, None, ("Composition",), sym.obj.name)
                elif target.obj.name in seen or target is sym:
                    self.error(part.ref, sym.obj.name, f"composition {target.obj.name} contains itself")
                else:
                    for k, v in self.entities(target, (*seen, sym.obj.name)).items():
                        out[k] += v
                continue
            key = _SCENE_KEYS[part.kind]
            if part.set:
                target = self.symbol_of(part.ref)
                if target is None or target.kind not in ("EntitySet", "SimilarSet", "ConstSet"):
                    self.resolve(part.ref, None, ("EntitySet", "SimilarSet", "ConstSet"), sym.obj.name)
                    continue
                out[key] += target.values
            else:
                one = self.resolve(part.ref, None, node=sym.obj.name)
                if one:
                    out[key].append(one)
        return out

    def el_composition(self, sym: Symbol) -> list[dict[str, Any]]:
        return []

    def el_scenedef(self, sym: Symbol) -> list[dict[str, Any]]:
        content = self.entities(sym)
        nodes: list[dict[str, Any]] = [{"@id": sym.iri, "@type": "bdd:Scene"}]
        for key, cls, prop in (
            ("objects", "bdd:SceneHasObjects", "has-object"),
            ("workspaces", "bdd:SceneHasWorkspaces", "has-workspace"),
            ("agents", "bdd:SceneHasAgents", "has-agent"),
            ("configurations", "xbdd:SceneHasConfigurations", "has-configuration"),
        ):
            if content[key]:
                nodes.append(
                    {"@id": f"{sym.iri}/{key}", "@type": cls, "of-scene": sym.iri, prop: sorted(set(content[key]))}
                )
                sym.content.setdefault("components", []).append(f"{sym.iri}/{key}")
        return nodes

    # --- templates ----------------------------------------------------------------------------
    def el_template(self, sym: Symbol) -> list[dict[str, Any]]:
        t = sym.obj
        scope = _Scope(sym.iri, dict(sym.members))
        nodes: list[dict[str, Any]] = []
        for v in t.variables:
            types = ["bdd:ScenarioVariable", "bdd:Set"] if v.set else "bdd:ScenarioVariable"
            nodes.append({"@id": scope.variables[v.name], "@type": types})
        sections = {k: f"{sym.iri}/{k.lower()}" for k in ("Given", "When", "Then")}
        scenario: dict[str, Any] = {"@id": f"{sym.iri}/scenario", "@type": "bdd:Scenario"}
        for k, iri in sections.items():
            nodes.append({"@id": iri, "@type": f"bdd:{k}"})
            scenario[k.lower()] = iri
        if t.task is not None:
            task = self.resolve(t.task, None, ("Task",), t.name)
            if task:
                scenario["of-task"] = task
        nodes.append(scenario)
        node: dict[str, Any] = {"@id": sym.iri, "@type": ["bdd:ScenarioTemplate"], "of-scenario": scenario["@id"]}
        if t.duration is not None:
            node["@type"] += ["time:TimeConstraint", "time:DuringEventsConstraint"]
            node.update(self.time(t.duration, scope, t.name))
        node["has-clause"] = self.body(t.items, scope, sections, nodes)
        nodes.append(node)
        return nodes

    def body(self, items: Sequence[Any], scope: _Scope, sections: dict[str, str], nodes: list[Any]) -> list[str]:
        out: list[str] = []
        for item in items:
            if item.__class__.__name__ == "ForAll":
                iri = self.quantifier(item, "bdd:ForAll", scope, nodes)
                node = nodes[-1]
                node["has-clause"] = self.body(item.items, scope, sections, nodes)
                out.append(iri)
                continue
            for c in item.group.clauses:
                out.append(self.clause(c, scope, sections[item.kind], sections, nodes))
        return out

    def quantifier(self, q: Any, cls: str, scope: _Scope, nodes: list[Any]) -> str:
        if q.var in scope.variables:
            self.error(q, q.var, f"variable '{q.var}' is declared twice")
        var = f"{scope.base}/{q.var}"
        scope.variables[q.var] = var
        nodes.append({"@id": var, "@type": "bdd:ScenarioVariable"})
        in_set = self.resolve(q.set, scope, node=q.var)
        iri = f"{scope.base}/{'forall' if cls == 'bdd:ForAll' else 'exists'}-{q.var}"
        node: dict[str, Any] = {"@id": iri, "@type": cls, "variable": var}
        if in_set:
            node["in-set"] = in_set
        nodes.append(node)
        return iri

    def clause(self, c: Any, scope: _Scope, section: str, sections: dict[str, str], nodes: list[Any]) -> str:
        cls = c.__class__.__name__
        if cls == "Exists":
            iri = self.quantifier(c, "bdd:ThereExists", scope, nodes)
            qnode = nodes[-1]
            qnode["clause-of"] = section
            qnode["has-clause"] = [self.clause(x, scope, section, sections, nodes) for x in c.clauses]
            return iri
        iri = f"{scope.base}/{c.name}"
        if cls == "Behaviour":
            return self.behaviour(c, iri, scope, section, nodes)
        pred = c.predicate
        pcls = pred.__class__.__name__
        node: dict[str, Any] = {"@id": iri, "clause-of": section}
        if pcls == "StringPred":
            node["@type"] = ["bdd:FluentClause", "bdd:StringTemplatePredicate"]
            node["tmpl-str"] = pred.text
            node["arg-names"] = [a.name for a in pred.args]
            node["arg-variables"] = [{"@id": self.resolve(a.value, scope, node=c.name) or ""} for a in pred.args]
        else:
            ptype, args = _PREDICATES[pcls]
            prefix = "xbdd:" if pcls == "CanReach" else "" if ptype.startswith("xbdd:") else "bdd:"
            node["@type"] = ["bdd:FluentClause", prefix + ptype]
            for attr, prop in args:
                value = self.arg(getattr(pred, attr), scope, c.name)
                if value:
                    node[prop] = value
            node.update(self.quantities(pred, c.name))
            if pcls == "HasConfig":
                node["config-name"] = pred.cname
        if c.time is not None:
            node["@type"] += ["time:TimeConstraint", f"time:{c.time.__class__.__name__}EventConstraint"]
            if c.time.__class__.__name__ == "During":
                node["@type"][-1] = "time:DuringEventsConstraint"
            node.update(self.time(c.time, scope, c.name))
        nodes.append(node)
        return iri

    def behaviour(self, b: Any, iri: str, scope: _Scope, section: str, nodes: list[Any]) -> str:
        bhv = self.ns_of(b) + b.name
        act = b.action
        kind = act.__class__.__name__
        nodes.append({"@id": bhv, "@type": ["bhv:Behaviour", *_ACTIONS[kind]]})
        node: dict[str, Any] = {"@id": iri, "@type": ["bdd:WhenBehaviour"], "of-behaviour": bhv, "clause-of": section}
        for attr, prop in (("agn", "target-agn"), ("obj", "target-obj"), ("ws", "target-ws"), ("cfg", "configuration")):
            if hasattr(act, attr):
                value = self.arg(getattr(act, attr), scope, b.name)
                if value:
                    node[prop] = value
        node.update(self.quantities(act, b.name))
        if b.duration is not None:
            node["@type"] += ["time:TimeConstraint", "time:DuringEventsConstraint"]
            node.update(self.time(b.duration, scope, b.name))
        nodes.append(node)
        return iri

    def arg(self, a: Any, scope: _Scope | None, node: str) -> str | dict[str, str] | None:
        """A clause argument: the IRI a reference names, or a point target's literal."""
        if a.__class__.__name__ == "Point":
            return self.point(a, scope, node)
        return self.resolve(a, scope, node=node)

    def point(self, p: Any, scope: _Scope | None, node: str) -> dict[str, str] | None:
        """``(x, y, z) unit wrt F`` as the literal the step library parses (:class:`exsce.bdd.steps.Point`).

        F is ``world`` or a plan frame's name as written, or the full IRI of the entity ``<set.member>``
        names (an agent): the same literal a JSON-LD model writes as ``{"@value": "(x, y, z) m wrt F"}``.
        """
        coords = (p.x, p.y, p.z)
        if p.unit not in _POINT_UNITS:
            self.error(p, node, f"point in '{p.unit}': expected its coordinates in {', '.join(_POINT_UNITS)}")
            return None
        if not all(math.isfinite(c) for c in coords):
            self.error(p, node, f"point ({', '.join(map(str, coords))}) {p.unit}: coordinates must be finite")
            return None
        frame = p.name
        if p.frame is not None:
            if "." not in p.frame.path and scope is not None and p.frame.path in scope.variables:
                self.error(
                    p.frame,
                    node,
                    f"<{p.frame.path}>: a point's frame is world, a plan frame or an entity, not a variable",
                )
                return None
            frame = self.resolve(p.frame, None, node=node)
            if frame is None:
                return None
        return {"@value": f"({', '.join(_number(c) for c in coords)}) {p.unit} wrt {frame}"}

    def quantities(self, obj: Any, node: str) -> dict[str, float]:
        """The quantity arguments of a predicate/action in SI units (``5 cm`` → ``distance: 0.05``)."""
        out: dict[str, float] = {}
        for attr, (term, unit) in _QUANTITIES.items():
            q = getattr(obj, attr, None)
            if q is None:
                continue
            si, factor = _UNITS.get(q.unit, ("", 0.0))
            if si != unit:
                units = ", ".join(k for k, (u, _f) in _UNITS.items() if u == unit)
                self.error(q, node, f"'{q.value:g} {q.unit}': expected a quantity in {units}")
                continue
            if q.value < 0:
                self.error(q, node, f"'{q.value:g} {q.unit}': must not be negative")
                continue
            out[term] = float(q.value) * factor
        return out

    def time(self, t: Any, scope: _Scope, node: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        cls = t.__class__.__name__
        refs = {"after-event": t.after, "before-event": t.before} if cls == "During" else {}
        if cls == "Before":
            refs = {"before-event": t.event}
        elif cls == "After":
            refs = {"after-event": t.event}
        for key, ref in refs.items():
            value = self.resolve(ref, scope, ("Event",), node)
            if value:
                out[key] = value
        if getattr(t, "horizon", None) is not None and cls != "During":
            out["horizon-seconds"] = float(t.horizon.value)
        return out

    # --- stories and variants -------------------------------------------------------------------
    def el_userstory(self, sym: Symbol) -> list[dict[str, Any]]:
        s = sym.obj
        node: dict[str, Any] = {"@id": sym.iri, "@type": "bdd:UserStory"}
        if s.role:
            node.update({"as-a": s.role, "i-want": s.want, "so-that": s.benefit})
        nodes: list[dict[str, Any]] = []
        node["has-criteria"] = [self.variant(v, sym.members[v.name], nodes) for v in s.variants]
        return [node, *nodes]

    def variant(self, v: Any, iri: str, nodes: list[dict[str, Any]]) -> str:
        node: dict[str, Any] = {"@id": iri, "@type": "bdd:ScenarioVariant"}
        tmpl = self.resolve(v.template, None, ("Template",), v.name)
        tsym = self.symbol_of(v.template)
        scope = _Scope(iri, dict(tsym.members) if tsym is not None and tsym.kind == "Template" else {})
        if tmpl:
            node["of-template"] = tmpl
        if v.scene is not None:
            scene = self.resolve(v.scene, None, ("SceneDef",), v.name)
            ssym = self.symbol_of(v.scene)
            if scene and ssym is not None:
                if "components" not in ssym.content:
                    self.el_scenedef(ssym)
                node["has-scene"] = list(ssym.content.get("components", []))
        if v.sections:
            sections = {k: f"{iri}/{k.lower()}" for k in ("Given", "When", "Then")}
            extra: list[str] = []
            for sec in v.sections:
                nodes.append({"@id": sections[sec.kind], "@type": f"bdd:{sec.kind}"})
                extra += [self.clause(c, scope, sections[sec.kind], sections, nodes) for c in sec.group.clauses]
            node["has-clause"] = extra
        node["has-variation"] = self.variation(v.variation, f"{iri}/variation", v.name, nodes)
        nodes.append(node)
        return iri

    def variation(self, var: Any, iri: str, owner: str, nodes: list[dict[str, Any]]) -> str:
        node: dict[str, Any] = {"@id": iri}
        if var.__class__.__name__ == "Table":
            node["@type"] = ["bdd:TaskVariation", "bdd:TableVariation"]
            node["variable-list"] = [self.resolve(h, None, node=owner) or "" for h in var.header]
            rows = []
            for row in var.rows:
                if len(row.cells) != len(var.header):
                    self.error(row, owner, f"row has {len(row.cells)} values for {len(var.header)} variables")
                rows.append([self.value(c, None, owner, inline=True) for c in row.cells])
            node["rows"] = rows
        else:
            node["@type"] = ["bdd:TaskVariation", "bdd:CartesianProductVariation"]
            node["variable-list"] = [self.resolve(d.var, None, node=owner) or "" for d in var.dims]
            node["of-sets"] = [self.source(d.source, f"{iri}/set{k}", owner, nodes) for k, d in enumerate(var.dims, 1)]
        nodes.append(node)
        return iri

    def source(self, src: Any, iri: str, owner: str, nodes: list[dict[str, Any]]) -> Any:
        """A set of a Cartesian product: a set's IRI, a literal list, or a Combination/Permutation node."""
        cls = src.__class__.__name__
        if cls == "Selection":
            inner = self.source(src.source, iri + "-from", owner, nodes)
            if isinstance(inner, list):
                nodes.append({"@id": iri + "-from", "@type": "bdd:Set", "elements": inner})
                inner = iri + "-from"
            kind = "bdd:Combination" if src.kind == "combinations" else "bdd:Permutation"
            nodes.append(
                {"@id": iri, "@type": kind, "from": inner, "length": src.length, "repetition": bool(src.repeat)}
            )
            return iri
        if cls == "Literal":
            return [self.value(v, None, owner, inline=True) for v in src.items]
        ref = src.ref if cls == "SetRef" else src
        return self.resolve(ref, None, ("EntitySet", "SimilarSet", "ConstSet"), owner) or ""

    def value(self, v: Any, scope: _Scope | None, owner: str, inline: bool = False) -> Any:
        """A cell/element value in JSON-LD: an IRI string, a number, a string literal, or a list (sets)."""
        cls = v.__class__.__name__
        if cls == "Point":
            return self.point(v, scope, owner) or ""
        if cls == "Number":
            return v.value
        if cls == "Text":
            return {"@value": v.value}
        if cls == "Literal":
            return [self.value(x, scope, owner, inline) for x in v.items]
        if cls == "SetRef":
            sym = self.symbol_of(v.ref)
            if sym is None or sym.kind not in ("EntitySet", "SimilarSet", "ConstSet"):
                self.resolve(v.ref, scope, ("EntitySet", "SimilarSet", "ConstSet"), owner)
                return []
            if sym.kind == "ConstSet" and not sym.values:
                self.el_constset(sym)
            return sorted(sym.values) if inline else sym.iri
        return self.resolve(v, scope, node=owner) or ""


#: kinds whose IRI only one source file may define (events, tasks may be declared in several)
_DEFINING = ("Template", "UserStory", "SceneDef", "Composition", "EntitySet", "SimilarSet", "ConstSet")


def compile_files(paths: Sequence[Path | str]) -> list[tuple[str, Any]]:
    """JSON-LD documents ``(file, document)`` for the text-syntax files and what they import.

    Each file given is compiled with the files it imports (its names are visible there only);
    a file imported by several is written once; one IRI defined by two files is an error.
    """
    docs: dict[str, Any] = {}
    problems: list[Problem] = []
    owners: dict[str, tuple[str, Any]] = {}
    for p in paths:
        comp = Compiler()
        try:
            comp.load(Path(p))
            if not comp.problems:
                unit = comp.compile()
        except ModelError as exc:
            problems += exc.problems
            continue
        problems += comp.problems
        if comp.problems:
            continue
        for sym in comp.symbols.values():
            first = owners.setdefault(sym.iri, (sym.file, sym.obj))
            if sym.kind in _DEFINING and first[0] != sym.file:
                comp.current = Path(sym.file)
                comp.error(sym.obj, sym.obj.name, f"{sym.iri} is also defined in {first[0]}")
        problems += comp.problems
        for name, doc in unit:
            docs.setdefault(name, doc)
    if problems:
        raise ModelError(sorted(set(problems), key=lambda q: (q.file, q.node, q.message)))
    return list(docs.items())
