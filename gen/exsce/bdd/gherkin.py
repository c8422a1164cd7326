"""Render criteria as Gherkin: one feature per user story, clause texts from the registry.

Two styles: one ``Scenario`` per variation row named ``<variant> -- <n>`` with concrete
values (default), or one ``Scenario Outline`` per variant with an ``Examples`` table
(``outline=True``). Values are written as compact IRIs (``lab:obj-ball1``), sets as
``['a', 'b']``, a ThereExists variable as ``any of [...]``; the step library parses them
back with the same prefixes (:mod:`exsce.bdd.steps`).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field

from rdflib.term import Literal, URIRef

from exsce.bdd.model import Clause, Const, Criteria, TimeConstraint, UserStory, Value, Var, Variant
from exsce.bdd.registry import STRING_TEMPLATE, Registry
from exsce.errors import ModelError, Problem

_KEYWORD = {"given": "Given", "when": "When", "then": "Then"}


def unique_prefixes(prefixes: dict[str, str]) -> dict[str, str]:
    """namespace -> prefix with no prefix used twice (files may give one prefix different namespaces)."""
    out: dict[str, str] = {}
    for ns in sorted(prefixes, key=lambda n: (prefixes[n], n)):
        stem = prefixes[ns]
        prefix, k = stem, 2
        while prefix in out.values():
            prefix, k = f"{stem}{k}", k + 1
        out[ns] = prefix
    return out


@dataclass
class Names:
    """Compact names for IRIs: the models' prefixes, plus one derived prefix per other namespace."""

    prefixes: dict[str, str] = field(default_factory=dict)  # namespace -> prefix

    def __post_init__(self) -> None:
        self.prefixes = unique_prefixes(self.prefixes)

    def curie(self, iri: str) -> str:
        best = ""
        for ns in self.prefixes:
            if iri.startswith(ns) and len(ns) > len(best) and len(iri) > len(ns):
                best = ns
        if not best:
            cut = max(iri.rfind("/"), iri.rfind("#"))
            if cut <= 0 or cut == len(iri) - 1:
                return iri
            best = iri[: cut + 1]
            stem = re.sub(r"[^A-Za-z0-9_-]", "-", best.rstrip("/#").rsplit("/", 1)[-1]) or "ns"
            prefix, k = stem, 2
            while prefix in self.prefixes.values():
                prefix, k = f"{stem}{k}", k + 1
            self.prefixes[best] = prefix
        return f"{self.prefixes[best]}:{iri[len(best) :]}"

    def value(self, v: Value) -> str:
        if isinstance(v, tuple):
            return "[" + ", ".join(f"'{self.value(x)}'" for x in v) + "]"
        if isinstance(v, URIRef):
            return self.curie(str(v))
        if isinstance(v, Literal):
            return str(v.toPython()) if v.datatype is not None else str(v)
        return str(v)

    def prefix_table(self) -> dict[str, str]:
        """prefix -> namespace, sorted by prefix."""
        return dict(sorted((p, ns) for ns, p in self.prefixes.items()))


def time_suffix(tc: TimeConstraint | None, names: Names) -> str:
    """`` before event "E"``, `` after event "E"`` (with `` within H s``), `` from "A" until "B"``."""
    if tc is None:
        return ""
    within = f" within {tc.horizon:g} s" if tc.horizon is not None else ""
    if tc.kind == "before" and tc.before is not None:
        return f'{within} before event "{names.curie(str(tc.before))}"'
    if tc.kind == "after" and tc.after is not None:
        return f'{within} after event "{names.curie(str(tc.after))}"'
    if tc.after is not None and tc.before is not None:
        return f' from "{names.curie(str(tc.after))}" until "{names.curie(str(tc.before))}"'
    return ""


def with_unit(text: str, unit: str) -> str:
    """A bare number written as ``<number> <unit>`` (``2.0`` → ``2 s``); anything else unchanged."""
    try:
        return f"{float(text):g} {unit}"
    except ValueError:
        return text


def clause_template(clause: Clause, registry: Registry) -> str:
    """The Gherkin template of a clause (the registry's, or the model's string template)."""
    if clause.entry == STRING_TEMPLATE:
        return clause.text_template or ""
    return registry.entries[clause.entry].template


def placeholder_names(variant: Variant) -> dict[URIRef, str]:
    """Short readable placeholder names: the variable's local name, ``-`` → ``_``, ``var_`` dropped."""
    out: dict[URIRef, str] = {}
    for v in variant.variation.variables:
        local = re.split(r"[/#:]", str(v).rstrip("/"))[-1]
        name = re.sub(r"[^A-Za-z0-9_]", "_", local)
        name = re.sub(r"^var_", "", name) or "value"
        base, k = name, 2
        while name in out.values():
            name, k = f"{base}_{k}", k + 1
        out[v] = name
    return out


def render_clause(
    clause: Clause, variant: Variant, registry: Registry, names: Names, binding: dict[URIRef, str]
) -> str:
    """The step text of ``clause`` with variables replaced by ``binding`` (already formatted)."""
    quantifiers = variant.template.quantifiers
    entry = registry.entries.get(clause.entry)
    units = {a.role: a.unit for a in entry.args if a.unit} if entry is not None else {}
    values: dict[str, str] = {}
    for role, arg in clause.args.items():
        if isinstance(arg, Const):
            values[role] = names.value(arg.value)
        else:
            q = quantifiers.get(arg.iri)
            if q is not None:
                inner = binding.get(q.in_set, "")
                values[role] = inner if q.kind == "forall" else f"any of {inner}"
            else:
                values[role] = binding.get(arg.iri, "")
        if role in units:
            values[role] = with_unit(values[role], units[role])
    text = clause_template(clause, registry)
    try:
        body = text.format(**values)
    except (KeyError, IndexError, ValueError) as exc:
        raise ModelError(
            [Problem("", names.curie(str(clause.node)), f"template {text!r} cannot be filled: {exc}")]
        ) from None
    return body + time_suffix(clause.time, names)


def _scene_lines(variant: Variant, names: Names) -> list[str]:
    scene = variant.scene
    if scene.is_empty():
        return []
    lines: list[str] = []
    for what, items in (("objects", scene.objects), ("workspaces", scene.workspaces), ("agents", scene.agents)):
        if items:
            lines.append(f"    Given a set of {what}")
            lines.append("      | name |")
            lines += [f"      | {names.curie(str(i))} |" for i in items]
    lines.append("    Given the scene is set up")
    return lines


def _steps(variant: Variant, registry: Registry, names: Names, binding: dict[URIRef, str]) -> list[str]:
    lines: list[str] = []
    last = ""
    for clause in variant.clauses():
        kw = _KEYWORD[clause.section]
        word = "And" if kw == last else kw
        last = kw
        lines.append(f"    {word} {render_clause(clause, variant, registry, names, binding)}")
    return lines


def scenario_count(story: UserStory) -> int:
    """Number of concrete scenarios of a story (the sum of its variants' variation sizes)."""
    return sum(v.variation.size() for v in story.variants)


def render_story(story: UserStory, registry: Registry, names: Names, outline: bool = False) -> str:
    """The feature file text of one user story."""
    out = [f"Feature: {names.curie(str(story.node))}"]
    if story.narrative:
        role, want, benefit = story.narrative
        out += [f"  As a {role}", f"  I want {want}", f"  So that {benefit}"]
    for variant in story.variants:
        out += list(_render_variant(variant, registry, names, outline))
    return "\n".join(out) + "\n"


def _render_variant(variant: Variant, registry: Registry, names: Names, outline: bool) -> Iterator[str]:
    vname = names.curie(str(variant.node))
    variables = variant.variation.variables
    if outline:
        ph = placeholder_names(variant)
        yield ""
        yield f"  Scenario Outline: {vname}"
        yield from _scene_lines(variant, names)
        yield from _steps(variant, registry, names, {v: f"<{ph[v]}>" for v in variables})
        yield ""
        yield "    Examples:"
        yield "      | " + " | ".join(ph[v] for v in variables) + " |"
        for row in variant.variation.rows():
            yield "      | " + " | ".join(_cell(names.value(x)) for x in row) + " |"
        return
    scene = _scene_lines(variant, names)
    for n, row in enumerate(variant.variation.rows(), 1):
        binding = {v: names.value(x) for v, x in zip(variables, row, strict=True)}
        yield ""
        yield f"  Scenario: {vname} -- {n}"
        yield from scene
        yield from _steps(variant, registry, names, binding)


def _cell(text: str) -> str:
    return text.replace("\\", "\\\\").replace("|", "\\|")


def feature_file_name(story: UserStory, names: Names) -> str:
    """``<prefix>_<local>.feature`` (characters other than ``[-\\w.]`` replaced by ``_``)."""
    return re.sub(r"[^-\w.]", "_", names.curie(str(story.node))) + ".feature"


def render_features(crit: Criteria, registry: Registry, outline: bool = False) -> tuple[dict[str, str], Names]:
    """File name -> feature text for every story, and the names (prefixes) they use."""
    names = Names(dict(crit.prefixes))
    files: dict[str, str] = {}
    for story in crit.stories:
        name = feature_file_name(story, names)
        if name in files:
            raise ModelError([Problem("", names.curie(str(story.node)), f"two user stories map to the file {name}")])
        files[name] = render_story(story, registry, names, outline)
    return files, names


_ = Var  # re-exported for type users
