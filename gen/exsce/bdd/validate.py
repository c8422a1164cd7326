"""Validation: exsce's SHACL shapes for both BDD metamodels, then semantic checks on the criteria."""

from __future__ import annotations

import math
from functools import cache
from importlib import resources

from rdflib import RDF, Graph
from rdflib.term import Literal, URIRef

from exsce.bdd.model import Const, Criteria, Value, Var, Variant
from exsce.bdd.registry import SCENE_KINDS, Registry
from exsce.bdd.steps import POINT
from exsce.bdd.vocab import EVT23, TIME
from exsce.errors import Problem, Severity
from exsce.model.jsonld_loader import LoadedGraph
from exsce.model.shacl import shacl_problems


@cache
def bdd_shapes() -> Graph:
    """The shapes in ``exsce/bdd/shapes/*.ttl`` (read-only)."""
    g = Graph()
    folder = resources.files("exsce.bdd").joinpath("shapes")
    for name in sorted(e.name for e in folder.iterdir() if e.name.endswith(".ttl")):
        g.parse(data=folder.joinpath(name).read_text(encoding="utf-8"), format="turtle")
    return g


def structural_problems(loaded: LoadedGraph) -> list[Problem]:
    """SHACL findings, with node IRIs written compactly."""
    found = shacl_problems(loaded.graph, loaded.files_of, shapes=bdd_shapes())
    return [Problem(p.file, loaded.compact(p.node), loaded.compact_text(p.message), p.severity) for p in found]


def _flat(v: Value) -> list[Value]:
    return [x for item in v for x in _flat(item)] if isinstance(v, tuple) else [v]


def quantity_problem(value: Value, unit: str) -> str:
    """Why ``value`` is not a non-negative quantity in ``unit`` (a number or ``"<number> <unit>"``), or ``""``."""
    text = str(value).strip()
    if isinstance(value, Literal) and value.datatype is not None:
        number: object = value.toPython()
    else:
        parts = text.split()
        if len(parts) == 2 and parts[1] != unit:
            return f"must be in {unit}, not {parts[1]} ({text})"
        number = parts[0] if len(parts) in (1, 2) else text
    try:
        x = float(number)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return f"must be a number of {unit}, not {text!r}"
    if not math.isfinite(x) or x < 0:
        return f"must be a non-negative number of {unit}, not {text}"
    return ""


def semantic_problems(crit: Criteria, loaded: LoadedGraph, registry: Registry) -> list[Problem]:
    """Unbound variables, empty variations, elements missing from the scene, undefined events."""
    problems: list[Problem] = []
    seen: set[URIRef] = set()
    for story in crit.stories:
        if not story.variants:
            problems.append(
                Problem(
                    loaded.files_of(story.node),
                    loaded.compact(str(story.node)),
                    "user story has no valid scenario variant",
                )
            )
        for variant in story.variants:
            if variant.node not in seen:
                seen.add(variant.node)
                problems += _variant_problems(variant, loaded, registry)
    return problems


def _variant_problems(variant: Variant, loaded: LoadedGraph, registry: Registry) -> list[Problem]:
    out: list[Problem] = []
    name = loaded.compact(str(variant.node))
    file = loaded.files_of(variant.node)
    variation = variant.variation
    vname = loaded.compact(str(variation.node))

    def add(message: str, severity: Severity = Severity.ERROR) -> None:
        out.append(Problem(file, name, message, severity))

    bound = set(variation.variables)
    tmpl = variant.template
    for v in tmpl.variables:
        if v not in bound:
            add(
                f"variable {loaded.compact(str(v))} of template {loaded.compact(str(tmpl.node))} "
                f"is not bound by its variation {vname}"
            )
    for c in variant.extra_clauses:
        for a in c.args.values():
            if isinstance(a, Var) and a.iri not in bound and a.iri not in tmpl.quantifiers:
                add(
                    f"variable {loaded.compact(str(a.iri))} of clause {loaded.compact(str(c.node))} "
                    f"is not bound by its variation {vname}"
                )
    for v in variation.variables:
        if v not in tmpl.variables and all(
            v not in {a.iri for a in c.args.values() if isinstance(a, Var)} for c in variant.extra_clauses
        ):
            add(f"variation {vname} binds {loaded.compact(str(v))}, which no clause uses", Severity.WARNING)
    if variation.size() == 0:
        add(f"variation {vname} is empty: it gives no scenario")
    # events
    for c in variant.clauses():
        tc = c.time
        events = [e for e in (tc.before, tc.after) if e is not None] if tc else []
        if c.entry == "event":
            events += [a.value for a in c.args.values() if isinstance(a, Const) and isinstance(a.value, URIRef)]
        for e in events:
            if (e, RDF.type, TIME.Event) not in loaded.graph and (e, RDF.type, EVT23.Event) not in loaded.graph:
                out.append(
                    Problem(
                        loaded.files_of(c.node),
                        loaded.compact(str(c.node)),
                        f"event {loaded.compact(str(e))} is not defined (no time:Event with this IRI)",
                    )
                )
    # quantities (durations, tolerances, distances): a non-negative number in the entry's unit
    column_of = {v: k for k, v in enumerate(variation.variables)}
    for c in variant.clauses():
        for spec in registry.entries[c.entry].args:
            arg = c.args.get(spec.role)
            if not spec.unit or arg is None:
                continue
            if isinstance(arg, Const):
                given: list[Value] = [arg.value]
            elif arg.iri in column_of:
                given = [row[column_of[arg.iri]] for row in variation.rows()]
            else:
                continue
            for value in given:
                problem = quantity_problem(value, spec.unit)
                if problem:
                    out.append(
                        Problem(
                            loaded.files_of(c.node),
                            loaded.compact(str(c.node)),
                            f"{c.entry} clause: '{spec.role}' {problem}",
                        )
                    )
    # scene membership
    if not variant.scene.is_empty():
        column = {v: k for k, v in enumerate(variation.variables)}
        values_of: dict[int, set[Value]] = {}
        for c in variant.clauses():
            specs = {s.role: s.denotes for s in registry.entries[c.entry].args}
            for role, arg in c.args.items():
                kind = specs.get(role, "entity")
                if kind not in SCENE_KINDS:
                    continue
                members = getattr(variant.scene, SCENE_KINDS[kind])
                if not members:
                    continue  # the scene declares no elements of this kind: nothing to check against
                if isinstance(arg, Const):
                    candidates: set[Value] = set(_flat(arg.value))
                else:
                    iri = arg.iri
                    q = tmpl.quantifiers.get(iri)
                    iri = q.in_set if q is not None else iri
                    if iri not in column:
                        continue
                    k = column[iri]
                    if k not in values_of:
                        values_of[k] = {x for row in variation.rows() for x in _flat(row[k])}
                    candidates = values_of[k]
                member_set = set(members)
                points = {v for v in candidates if isinstance(v, Literal) and POINT.fullmatch(str(v).strip())}
                for value in sorted(candidates - member_set - points, key=str):
                    add(
                        f"{kind} {loaded.compact(str(value))} (clause {loaded.compact(str(c.node))}) is not in the "
                        f"scene's {SCENE_KINDS[kind]}"
                    )
    return sorted(set(out))
