"""The in-memory acceptance-criteria model both metamodel generations and the text syntax map to."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal as Lit

from rdflib.term import Literal, URIRef

#: A bound value: one IRI or literal, or a set of them (a tuple, order kept).
Value = URIRef | Literal | tuple["Value", ...]

Section = Lit["given", "when", "then"]

#: most scenarios one variation (and values one combination/permutation set) may give unless raised
#: (``--max-scenarios``): sets and rows are enumerated in memory
MAX_SCENARIOS = 10_000


def selection_count(k: int, n: int, ordered: bool, repeat: bool) -> int | None:
    """How many tuples a selection of ``n`` of ``k`` values gives (``itertools`` permutations when
    ``ordered``, else combinations; ``repeat``: with repetition), computed without enumerating
    them; None when there are more than 2**1000."""
    if ordered and repeat:
        return None if k > 1 and n * math.log2(k) > 1000 else k**n
    if ordered:
        return math.perm(k, n)
    return math.comb(k + n - 1, n) if repeat else math.comb(k, n)


def count_text(count: int | None) -> str:
    """``count`` in words: exact up to 10**12, else like 1e+40 (None: more than 2**1000)."""
    if count is None:
        return "more than 2**1000"
    return str(count) if count < 10**12 else f"{count:.3g}"


@dataclass(frozen=True)
class Var:
    """A reference to a scenario variable."""

    iri: URIRef


@dataclass(frozen=True)
class Const:
    """A constant argument (an entity or a literal written in the template)."""

    value: Value


Arg = Var | Const


@dataclass(frozen=True)
class TimeConstraint:
    """When a fluent must hold: before/after an event, or during (after, before)."""

    kind: Lit["before", "after", "during"]
    before: URIRef | None = None
    after: URIRef | None = None
    horizon: float | None = None


@dataclass(frozen=True)
class Quantifier:
    """``ForAll`` / ``ThereExists``: ``variable`` ranges over the set bound to ``in_set``."""

    kind: Lit["forall", "exists"]
    variable: URIRef
    in_set: URIRef


@dataclass
class Clause:
    """One Given/When/Then clause: a registry entry with its arguments and time constraint."""

    node: URIRef
    section: Section
    entry: str
    args: dict[str, Arg]
    time: TimeConstraint | None = None
    #: template string and argument order of a string-template predicate
    text_template: str | None = None


@dataclass
class Template:
    """A scenario template: variables, ordered clauses, quantifiers, declared events."""

    node: URIRef
    variables: list[URIRef]
    clauses: list[Clause]
    quantifiers: dict[URIRef, Quantifier] = field(default_factory=dict)
    events: set[URIRef] = field(default_factory=set)


@dataclass
class Variation:
    """The values a variant gives its variables: rows of a table or a product of sets."""

    node: URIRef
    variables: list[URIRef]
    kind: Lit["table", "product"]
    rows_table: list[tuple[Value, ...]] = field(default_factory=list)
    sets: list[list[Value]] = field(default_factory=list)

    def size(self) -> int:
        """Number of rows, computed without enumerating them."""
        if self.kind == "table":
            return len(self.rows_table)
        n = 1
        for s in self.sets:
            n *= len(s)
        return n

    def rows(self) -> Iterator[tuple[Value, ...]]:
        """Every row, in order (Cartesian product: last set varies fastest)."""
        if self.kind == "table":
            yield from self.rows_table
            return
        import itertools

        yield from itertools.product(*self.sets)


@dataclass
class Scene:
    """The objects, workspaces, agents (and configurations) a variant's scene compositions name."""

    objects: list[URIRef] = field(default_factory=list)
    workspaces: list[URIRef] = field(default_factory=list)
    agents: list[URIRef] = field(default_factory=list)
    configurations: list[URIRef] = field(default_factory=list)
    nodes: list[URIRef] = field(default_factory=list)

    def is_empty(self) -> bool:
        return not self.nodes


@dataclass
class Variant:
    """A scenario variant: template + scene + variation (+ extra clauses)."""

    node: URIRef
    template: Template
    variation: Variation
    scene: Scene
    extra_clauses: list[Clause] = field(default_factory=list)

    def clauses(self) -> list[Clause]:
        """The template's clauses and the variant's own, grouped Given, When, Then."""
        order = {"given": 0, "when": 1, "then": 2}
        every = [*self.template.clauses, *self.extra_clauses]
        return sorted(every, key=lambda c: order[c.section])


@dataclass
class UserStory:
    """A user story and the scenario variants that are its acceptance criteria."""

    node: URIRef
    variants: list[Variant]
    narrative: tuple[str, str, str] | None = None


@dataclass
class Criteria:
    """Everything extracted from a set of BDD files."""

    stories: list[UserStory]
    #: namespace -> prefix for printing values
    prefixes: dict[str, str]
