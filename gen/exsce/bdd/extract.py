"""Read user stories, variants, templates and variations out of a loaded BDD graph (both generations)."""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass, field

from rdflib import RDF, Graph
from rdflib.term import BNode, Literal, Node, URIRef

from exsce.bdd.model import (
    MAX_SCENARIOS,
    Arg,
    Clause,
    Const,
    Criteria,
    Quantifier,
    Scene,
    Section,
    Template,
    TimeConstraint,
    UserStory,
    Value,
    Var,
    Variant,
    Variation,
    count_text,
    selection_count,
)
from exsce.bdd.registry import STRING_TEMPLATE, Entry, Registry
from exsce.bdd.vocab import AGN, BDD, BDD23, BHV, ENV, EVT23, PREFIXES, TASK23, TIME, XBDD
from exsce.errors import Problem
from exsce.model.jsonld_loader import LoadedGraph

_SECTIONS: dict[URIRef, Section] = {
    BDD.Given: "given",
    BDD.When: "when",
    BDD.Then: "then",
    BDD23.GivenClause: "given",
    BDD23.WhenClause: "when",
    BDD23.ThenClause: "then",
}


def compact(loaded: LoadedGraph, iri: Node) -> str:
    """``iri`` with the models' own prefixes, else the metamodels' (``bdd:FluentClause``)."""
    text = loaded.compact(str(iri))
    if text != str(iri):
        return text
    for prefix, ns in PREFIXES.items():
        if text.startswith(ns) and len(text) > len(ns):
            return f"{prefix}:{text[len(ns) :]}"
    return text


def _key(node: Node) -> str:
    return str(node)


@dataclass
class Extractor:
    """Walks the graph; every finding becomes a :class:`Problem` (no exception mid-way)."""

    loaded: LoadedGraph
    registry: Registry
    max_scenarios: int = MAX_SCENARIOS
    problems: list[Problem] = field(default_factory=list)
    _templates: dict[URIRef, Template | None] = field(default_factory=dict)

    @property
    def g(self) -> Graph:
        return self.loaded.graph

    def problem(self, node: Node, message: str) -> None:
        self.problems.append(Problem(self.loaded.files_of(node), self.name(node), message))

    def name(self, node: Node) -> str:
        return compact(self.loaded, node) if isinstance(node, URIRef) else f"_:{node}"

    # --- generic graph helpers -------------------------------------------------------
    def types(self, node: Node) -> set[URIRef]:
        return {t for t in self.g.objects(node, RDF.type) if isinstance(t, URIRef)}

    def one(self, node: Node, prop: URIRef) -> Node | None:
        values = sorted(self.g.objects(node, prop), key=_key)
        if not values:
            return None
        if len(values) > 1:
            self.problem(node, f"has {len(values)} values for {self.name(prop)}, expected one")
        return values[0]

    def many(self, node: Node, prop: URIRef) -> list[Node]:
        return sorted(self.g.objects(node, prop), key=_key)

    def is_list(self, node: Node) -> bool:
        return node == RDF.nil or (isinstance(node, BNode) and (node, RDF.first, None) in self.g)

    def items(self, node: Node | None) -> list[Node]:
        if node is None:
            return []
        if self.is_list(node):
            return self.walk(node)
        return [node]

    def walk(self, head: Node) -> list[Node]:
        """The members of an RDF list (direct store lookups: lists of 10 000 rows are common)."""
        out: list[Node] = []
        triples = self.g.store.triples
        while head != RDF.nil:
            first = rest = None
            for (_s, p, o), _c in triples((head, None, None), None):
                if p == RDF.first:
                    first = o
                elif p == RDF.rest:
                    rest = o
            if first is None or rest is None:
                break
            out.append(first)
            head = rest
        return out

    def list_of(self, node: Node, prop: URIRef) -> list[Node]:
        """Items of an ``@list`` property (values of a plain multi-valued property, sorted)."""
        out: list[Node] = []
        for head in self.many(node, prop):
            out.extend(self.items(head))
        return out

    def value(self, node: Node) -> Value:
        if self.is_list(node):
            return tuple(self.value(n) for n in self.walk(node))
        if isinstance(node, URIRef | Literal):
            return node
        return Literal(str(node))

    def is_variable(self, node: Node) -> bool:
        return (node, RDF.type, BDD.ScenarioVariable) in self.g or (node, RDF.type, BDD23.ScenarioVariable) in self.g

    # --- stories ---------------------------------------------------------------------
    def criteria(self) -> Criteria:
        stories = []
        for cls in (BDD.UserStory, BDD23.UserStory):
            for s in sorted(self.g.subjects(RDF.type, cls), key=_key):
                if isinstance(s, URIRef):
                    stories.append(self.story(s))
        if not stories:
            self.problems.append(Problem("", "", "the models define no user story (bdd:UserStory)"))
        return Criteria(stories, dict(self.loaded.prefixes))

    def story(self, node: URIRef) -> UserStory:
        variants = []
        crits = [c for p in (BDD["has-criteria"], BDD23["has-criteria"]) for c in self.many(node, p)]
        if not crits:
            self.problem(node, "user story has no acceptance criteria (has-criteria)")
        for v in crits:
            if not isinstance(v, URIRef):
                continue
            variant = self.variant(v)
            if variant is not None:
                variants.append(variant)
        parts = [self.one(node, XBDD[k]) for k in ("as-a", "i-want", "so-that")]
        narrative = tuple(str(p) for p in parts) if all(p is not None for p in parts) else None
        return UserStory(node, variants, narrative)  # type: ignore[arg-type]

    def variant(self, node: URIRef) -> Variant | None:
        t = self.types(node)
        if BDD23.ScenarioVariant in t and BDD.ScenarioVariant not in t:
            return self.variant_2023(node)
        if BDD.ScenarioVariant not in t:
            self.problem(node, "is a criterion of a user story but not a bdd:ScenarioVariant (or is not defined)")
            return None
        tmpl_node = self.one(node, BDD["of-template"])
        if not isinstance(tmpl_node, URIRef):
            self.problem(node, "scenario variant has no template (of-template)")
            return None
        template = self.template(tmpl_node)
        var_node = self.one(node, BDD["has-variation"])
        if template is None:
            return None
        if not isinstance(var_node, URIRef | BNode):
            self.problem(node, "scenario variant has no variation (has-variation)")
            return None
        variation = self.variation(var_node)
        if variation is None:
            return None
        scene = self.scene(node)
        extra = [c for c in (self.clause(n, template) for n in self.list_of(node, BDD["has-clause"])) if c]
        return Variant(node, template, variation, scene, extra)

    def scene(self, variant: URIRef) -> Scene:
        scene = Scene()
        for comp in self.many(variant, BDD["has-scene"]):
            if not isinstance(comp, URIRef):
                continue
            scene.nodes.append(comp)
            t = self.types(comp)
            if not t & {
                BDD.SceneHasObjects,
                BDD.SceneHasWorkspaces,
                BDD.SceneHasAgents,
                BDD.Scene,
                XBDD.SceneHasConfigurations,
            }:
                self.problem(
                    comp,
                    f"scene of {self.name(variant)} is not defined (no SceneHasObjects/"
                    "SceneHasWorkspaces/SceneHasAgents node with this IRI)",
                )
            scene.objects += [o for o in self.many(comp, ENV["has-object"]) if isinstance(o, URIRef)]
            scene.workspaces += [o for o in self.many(comp, ENV["has-workspace"]) if isinstance(o, URIRef)]
            scene.agents += [o for o in self.many(comp, AGN["has-agent"]) if isinstance(o, URIRef)]
            scene.configurations += [o for o in self.many(comp, XBDD["has-configuration"]) if isinstance(o, URIRef)]
        for attr in ("objects", "workspaces", "agents", "configurations"):
            setattr(scene, attr, sorted(set(getattr(scene, attr)), key=_key))
        return scene

    # --- templates -------------------------------------------------------------------
    def template(self, node: URIRef) -> Template | None:
        if node in self._templates:
            return self._templates[node]
        self._templates[node] = None
        if BDD.ScenarioTemplate not in self.types(node):
            self.problem(node, "is used as a scenario template but is not a bdd:ScenarioTemplate (or is not defined)")
            return None
        tmpl = Template(node, [], [])
        self.collect(node, tmpl, set())
        tmpl.variables = self.used_variables(tmpl)
        self._templates[node] = tmpl
        return tmpl

    def collect(self, node: Node, tmpl: Template, seen: set[Node]) -> None:
        items = self.list_of(node, BDD["has-clause"])
        if node == tmpl.node and not items:
            self.problem(node, "scenario template has no clauses (has-clause)")
        for item in items:
            if item in seen:
                continue
            seen.add(item)
            t = self.types(item)
            if t & {BDD.ForAll, BDD.ThereExists}:
                var = self.one(item, BDD["ref-variable"])
                in_set = self.one(item, BDD["in-set"])
                if not isinstance(var, URIRef) or not self.is_variable(var):
                    self.problem(
                        item, f"quantifier variable {self.name(var) if var else '(none)'} is not a bdd:ScenarioVariable"
                    )
                elif not isinstance(in_set, URIRef):
                    self.problem(item, "quantifier has no set (in-set)")
                else:
                    kind = "forall" if BDD.ForAll in t else "exists"
                    tmpl.quantifiers[var] = Quantifier(kind, var, in_set)  # type: ignore[arg-type]
                self.collect(item, tmpl, seen)
                continue
            clause = self.clause(item, tmpl)
            if clause is not None:
                tmpl.clauses.append(clause)

    def section(self, node: Node) -> Section | None:
        for target in self.many(node, BDD["clause-of"]):
            for t in self.types(target):
                if t in _SECTIONS:
                    return _SECTIONS[t]
        self.problem(node, "clause is not part of a Given, When or Then (clause-of)")
        return None

    def clause(self, node: Node, tmpl: Template) -> Clause | None:
        if not isinstance(node, URIRef):
            return None
        t = self.types(node)
        if not t:
            self.problem(node, "clause is referenced but not defined")
            return None
        section = self.section(node)
        if BDD.WhenBehaviour in t:
            bhv = self.one(node, BHV["of-behaviour"])
            entry = self.registry.select("behaviour", self.types(bhv)) if bhv is not None else None
            if entry is None:
                names = ", ".join(sorted(self.name(x) for x in self.types(bhv))) if bhv is not None else "(none)"
                self.problem(node, f"unknown behaviour: no registry entry for the behaviour types {names}")
                return None
        else:
            entry = self.registry.select("predicate", t)
            if entry is None:
                names = ", ".join(sorted(self.name(x) for x in t))
                self.problem(
                    node, f"unknown predicate: no registry entry for the clause types {names} (add one with --plugin)"
                )
                return None
        if section is None:
            return None
        clause = Clause(node, section, entry.key, self.arguments(node, entry), self.time(node, tmpl))
        if entry.key == STRING_TEMPLATE:
            self.string_template(node, clause)
        return clause

    def arguments(self, node: URIRef, entry: Entry) -> dict[str, Arg]:
        args: dict[str, Arg] = {}
        for spec in entry.args:
            values = [v for p in spec.properties for v in self.many(node, p)]
            if not values:
                self.problem(
                    node,
                    f"{entry.key} clause lacks its argument '{spec.role}' "
                    f"({', '.join(self.name(p) for p in spec.properties)})",
                )
                continue
            if len(values) > 1:
                self.problem(node, f"{entry.key} clause has {len(values)} values for '{spec.role}', expected one")
            v = values[0]
            args[spec.role] = Var(v) if isinstance(v, URIRef) and self.is_variable(v) else Const(self.value(v))
        return args

    def string_template(self, node: URIRef, clause: Clause) -> None:
        text = self.one(node, BDD["template-string"])
        names = [str(n) for n in self.list_of(node, BDD["argument-names"])]
        variables = self.list_of(node, BDD["argument-variables"])
        if text is None:
            self.problem(node, "string-template predicate has no template string (tmpl-str)")
            return
        if len(names) != len(variables):
            self.problem(
                node,
                f"string-template predicate has {len(names)} argument names but {len(variables)} argument variables",
            )
            return
        clause.text_template = str(text)
        for n, v in zip(names, variables, strict=True):
            clause.args[n] = Var(v) if isinstance(v, URIRef) and self.is_variable(v) else Const(self.value(v))

    def time(self, node: URIRef, tmpl: Template) -> TimeConstraint | None:
        t = self.types(node)
        before = self.one(node, TIME["before-event"])
        after = self.one(node, TIME["after-event"])
        horizon = self.one(node, TIME["horizon-seconds"])
        for evt in (before, after):
            if isinstance(evt, URIRef):
                tmpl.events.add(evt)
        h = float(horizon) if isinstance(horizon, Literal) else None
        if TIME.DuringEventsConstraint in t or (before is not None and after is not None):
            if not isinstance(before, URIRef) or not isinstance(after, URIRef):
                self.problem(node, "a during-events constraint needs after-event and before-event")
                return None
            return TimeConstraint("during", before=before, after=after, horizon=h)
        if TIME.BeforeEventConstraint in t or before is not None:
            if not isinstance(before, URIRef):
                self.problem(node, "a before-event constraint needs before-event")
                return None
            return TimeConstraint("before", before=before, horizon=h)
        if TIME.AfterEventConstraint in t or after is not None:
            if not isinstance(after, URIRef):
                self.problem(node, "an after-event constraint needs after-event")
                return None
            return TimeConstraint("after", after=after, horizon=h)
        return None

    def used_variables(self, tmpl: Template) -> list[URIRef]:
        used: list[URIRef] = []
        for c in tmpl.clauses:
            for a in c.args.values():
                if isinstance(a, Var) and a.iri not in used:
                    used.append(a.iri)
        for q in tmpl.quantifiers.values():
            if q.in_set not in used:
                used.append(q.in_set)
        return [v for v in used if v not in tmpl.quantifiers]

    # --- variations ------------------------------------------------------------------
    def too_many(self, node: Node, what: str, count: int | None, noun: str) -> bool:
        """True (and a problem naming ``node``: what gives how many nouns) when ``count`` is above the limit."""
        if count is not None and count <= self.max_scenarios:
            return False
        limit = f"more than the limit of {self.max_scenarios} (raise it with --max-scenarios)"
        self.problem(node, f"{what} gives {count_text(count)} {noun}, {limit}")
        return True

    def bounded(self, variation: Variation) -> Variation | None:
        """``variation``, or None (a problem) when it gives more scenarios than the limit."""
        return None if self.too_many(variation.node, "the variation", variation.size(), "scenarios") else variation

    def variation(self, node: URIRef | BNode) -> Variation | None:
        t = self.types(node)
        variables = [v for v in self.list_of(node, BDD["variable-list"]) if isinstance(v, URIRef)]
        if BDD.TableVariation in t:
            rows = []
            for k, row in enumerate(self.list_of(node, BDD.rows), 1):
                cells = tuple(self.value(c) for c in self.items(row))
                if len(cells) != len(variables):
                    self.problem(node, f"row {k} has {len(cells)} values for {len(variables)} variables")
                    return None
                rows.append(cells)
            return self.bounded(Variation(node, variables, "table", rows_table=rows))  # type: ignore[arg-type]
        if BDD.CartesianProductVariation in t:
            sets = [self.set_values(s, node) for s in self.list_of(node, BDD["of-sets"])]
            if len(sets) != len(variables):
                self.problem(node, f"has {len(sets)} sets for {len(variables)} variables")
                return None
            return self.bounded(Variation(node, variables, "product", sets=sets))  # type: ignore[arg-type]
        if not t:
            self.problem(node, "variation is referenced but not defined")
        else:
            self.problem(node, "variation is neither a bdd:TableVariation nor a bdd:CartesianProductVariation")
        return None

    def set_values(self, node: Node, owner: Node) -> list[Value]:
        if self.is_list(node):
            return [self.value(n) for n in self.walk(node)]
        t = self.types(node)
        if t & {BDD.Combination, BDD.Permutation}:
            source = self.one(node, BDD["from"])
            length = self.one(node, BDD.length)
            rep = self.one(node, BDD["repetition-allowed"])
            base = self.set_values(source, node) if source is not None else []
            try:
                n = int(length) if isinstance(length, Literal) else -1
            except ValueError:
                n = -1
            if n < 1:
                self.problem(node, f"length must be a positive integer, not {length}")
                return []
            repeat = isinstance(rep, Literal) and str(rep).lower() in ("true", "1")
            ordered = BDD.Combination not in t
            what = f"select {n} {'permutations' if ordered else 'combinations'}{' with repetition' if repeat else ''}"
            if self.too_many(
                node, f"{what} from {len(base)} values", selection_count(len(base), n, ordered, repeat), "sets"
            ):
                return []
            gen: Iterable[tuple[Value, ...]]
            if not ordered:
                gen = itertools.combinations_with_replacement(base, n) if repeat else itertools.combinations(base, n)
            else:
                gen = itertools.product(base, repeat=n) if repeat else itertools.permutations(base, n)
            return [tuple(c) for c in gen]
        if BDD.Set in t:
            return [self.value(e) for e in self.many(node, BDD.elements)]
        self.problem(owner, f"set {self.name(node)} is not defined (no bdd:Set, bdd:Combination or bdd:Permutation)")
        return []

    # --- 2023 metamodel ----------------------------------------------------------------
    def variant_2023(self, node: URIRef) -> Variant | None:
        scenario = self.one(node, BDD23["of-scenario"])
        if not isinstance(scenario, URIRef):
            self.problem(node, "scenario variant has no scenario (of-scenario)")
            return None
        tmpl = self.template_2023(scenario)
        if tmpl is None:
            return None
        variables: list[URIRef] = []
        sets: list[list[Value]] = []
        for v in sorted(self.many(node, TASK23["has-variation"]), key=lambda n: str(self.one(n, BDD23["of-variable"]))):
            var = self.one(v, BDD23["of-variable"])
            if not isinstance(var, URIRef):
                self.problem(v, "variation has no variable (of-variable)")
                continue
            if var in variables:
                self.problem(node, f"two variations for the variable {self.name(var)}")
                continue
            variables.append(var)
            sets.append([self.value(x) for x in self.many(v, TASK23["can-be"])])
        variation = self.bounded(Variation(node, variables, "product", sets=sets))
        return Variant(node, tmpl, variation, Scene()) if variation else None

    def template_2023(self, scenario: URIRef) -> Template | None:
        if scenario in self._templates:
            return self._templates[scenario]
        if BDD23.Scenario not in self.types(scenario):
            self.problem(scenario, "is used as a scenario but is not a bdd:Scenario (or is not defined)")
            self._templates[scenario] = None
            return None
        tmpl = Template(scenario, [], [])
        for prop, section in ((BDD23.given, "given"), (BDD23.then, "then")):
            part = self.one(scenario, prop)
            for fc in sorted(self.g.subjects(BDD23["clause-of"], part), key=_key) if part is not None else []:
                entry = self.registry.select("predicate", self.types(fc))
                if entry is None:
                    names = ", ".join(sorted(self.name(x) for x in self.types(fc)))
                    self.problem(fc, f"unknown predicate: no registry entry for the clause types {names}")
                    continue
                if isinstance(fc, URIRef):
                    tmpl.clauses.append(Clause(fc, section, entry.key, self.arguments(fc, entry)))  # type: ignore[arg-type]
        when = self.one(scenario, BDD23.when)
        events = (
            sorted(
                {e for we in self.g.subjects(BDD23["of-clause"], when) for e in self.g.objects(we, EVT23["has-event"])},
                key=_key,
            )
            if when is not None
            else []
        )
        if not events:
            self.problem(scenario, "its When clause has no event (a bdd:WhenEvent with of-clause and has-event)")
        for e in events:
            if isinstance(e, URIRef):
                tmpl.events.add(e)
                tmpl.clauses.append(Clause(when, "when", "event", {"event": Const(e)}))  # type: ignore[arg-type]
        tmpl.variables = sorted(
            (
                v
                for v in self.g.subjects(BDD23["of-scenario"], scenario)
                if isinstance(v, URIRef) and self.is_variable(v)
            ),
            key=_key,
        )
        self._templates[scenario] = tmpl
        return tmpl


def extract(
    loaded: LoadedGraph, registry: Registry, max_scenarios: int = MAX_SCENARIOS
) -> tuple[Criteria, list[Problem]]:
    """The criteria of ``loaded`` and the problems met while reading them (a variation giving more
    than ``max_scenarios`` scenarios, or a selection more than as many values, is one)."""
    ex = Extractor(loaded, registry, max_scenarios)
    crit = ex.criteria()
    return crit, ex.problems
