"""Hypothesis: random stories → as many scenarios as the variation has rows, every placeholder bound."""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rdflib.compare import isomorphic

from exsce.bdd.extract import extract
from exsce.bdd.gherkin import render_features
from exsce.bdd.loader import load_bdd_documents
from exsce.bdd.registry import default_registry
from exsce.bdd.validate import semantic_problems

from bdd_support import seco

CTX = [
    "https://secorolab.github.io/metamodels/acceptance-criteria/bdd/bdd.json",
    "https://secorolab.github.io/metamodels/acceptance-criteria/bdd/behaviour.json",
    "https://secorolab.github.io/metamodels/acceptance-criteria/bdd/time.json",
    {"r": "https://w3id.org/exsce/examples/random/"},
]
PREDS = [
    ("bdd:LocatedAtPredicate", ("ref-object", "ref-workspace")),
    ("bdd:IsNearPredicate", ("ref-agent", "ref-object")),
    ("bdd:IsHeldPredicate", ("ref-object", "ref-agent")),
    ("bdd:MoveSafelyPredicate", ("ref-agent",)),
]


@st.composite
def stories(draw):
    nvars = draw(st.integers(1, 4))
    variables = [f"r:v{k}" for k in range(nvars)]
    graph = [
        {"@id": "r:g", "@type": "bdd:Given"},
        {"@id": "r:w", "@type": "bdd:When"},
        {"@id": "r:t", "@type": "bdd:Then"},
        {"@id": "r:sc", "@type": "bdd:Scenario", "given": "r:g", "when": "r:w", "then": "r:t"},
        {"@id": "r:e1", "@type": "time:Event"},
        {"@id": "r:e2", "@type": "time:Event"},
    ]
    graph += [{"@id": v, "@type": "bdd:ScenarioVariable"} for v in variables]
    clauses = []
    for k in range(draw(st.integers(1, 5))):
        pred, props = draw(st.sampled_from(PREDS))
        node = {
            "@id": f"r:c{k}",
            "@type": ["bdd:FluentClause", pred, "time:TimeConstraint"],
            "clause-of": draw(st.sampled_from(["r:g", "r:t"])),
        }
        for p in props:
            node[p] = draw(st.sampled_from(variables))
        tc = draw(st.sampled_from(["before", "after", "during", "none"]))
        if tc in ("before", "during"):
            node["before-event"] = "r:e2"
        if tc in ("after", "during"):
            node["after-event"] = "r:e1"
        graph.append(node)
        clauses.append(node["@id"])
    used = sorted(
        {
            node[p]
            for node in graph
            if str(node["@id"]).startswith("r:c")
            for p in ("ref-object", "ref-workspace", "ref-agent")
            if p in node
        }
    )
    graph.append({"@id": "r:tmpl", "@type": "bdd:ScenarioTemplate", "of-scenario": "r:sc", "has-clause": clauses})
    values = [f"r:x{k}" for k in range(6)]
    if draw(st.booleans()):
        rows = draw(
            st.lists(st.lists(st.sampled_from(values), min_size=len(used), max_size=len(used)), min_size=1, max_size=8)
        )
        var = {
            "@id": "r:var",
            "@type": ["bdd:TaskVariation", "bdd:TableVariation"],
            "variable-list": used,
            "rows": rows,
        }
        size = len(rows)
    else:
        sets, size = [], 1
        for k, _ in enumerate(used):
            kind = draw(st.sampled_from(["list", "set", "comb"]))
            elems = draw(st.lists(st.sampled_from(values), min_size=1, max_size=4, unique=True))
            if kind == "list":
                sets.append(elems)
                size *= len(elems)
            else:
                graph.append({"@id": f"r:s{k}", "@type": "bdd:Set", "elements": elems})
                if kind == "set":
                    sets.append(f"r:s{k}")
                    size *= len(elems)
                else:
                    n = draw(st.integers(1, len(elems)))
                    graph.append({"@id": f"r:cb{k}", "@type": "bdd:Combination", "from": f"r:s{k}", "length": n})
                    sets.append(f"r:cb{k}")
                    size *= math.comb(len(elems), n)
        var = {
            "@id": "r:var",
            "@type": ["bdd:TaskVariation", "bdd:CartesianProductVariation"],
            "variable-list": used,
            "of-sets": sets,
        }
    graph.append(var)
    graph += [
        {"@id": "r:variant", "@type": "bdd:ScenarioVariant", "of-template": "r:tmpl", "has-variation": "r:var"},
        {"@id": "r:us", "@type": "bdd:UserStory", "has-criteria": ["r:variant"]},
    ]
    return {"@context": CTX, "@graph": graph}, size


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(stories())
def test_scenarios_equal_variation_size_and_placeholders_are_bound(story) -> None:
    doc, size = story
    loaded = load_bdd_documents([("random.json", json.loads(json.dumps(doc)))])
    reg = default_registry()
    crit, problems = extract(loaded, reg)
    assert problems == []
    assert semantic_problems(crit, loaded, reg) == []
    (text,), _ = (list(render_features(crit, reg)[0].values()), None)
    assert text.count("\n  Scenario: ") == size
    assert "<" not in text and '""' not in text  # every value bound
    (outline,) = render_features(crit, reg, outline=True)[0].values()
    header = re.search(r"Examples:\n\s+\|(.*)\|", outline)
    assert header is not None
    columns = {c.strip() for c in header.group(1).split("|")}
    assert set(re.findall(r"<(\w+)>", outline)) <= columns
    assert len(re.findall(r"^      \| ", outline, re.M)) == size + 1


def test_large_tables_read_directly_give_the_json_ld_graph(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The fast path for big ``rows`` tables builds the triples the JSON-LD processor builds."""
    import exsce.bdd.loader as loader
    from exsce.bdd.api import load_graph

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bdd_bench import synthetic

    files = synthetic(tmp_path, side=3)  # 27 rows
    grc = [seco("templates", "pickplace.tmpl.json"), seco("variations", "pickplace-grc-demo-pass.var.json")]
    for case in (files, grc):  # grc: sets and numbers in rows (not taken by the fast path)
        monkeypatch.setattr(loader, "FAST_ROWS_CELLS", 10**9)
        slow = load_graph(case).graph
        monkeypatch.setattr(loader, "FAST_ROWS_CELLS", 1)
        fast = load_graph(case).graph
        assert len(slow) == len(fast) and isomorphic(slow, fast)
    assert loader._split_rows(json.loads(files[1].read_text()))[1]  # the synthetic table did take the fast path
