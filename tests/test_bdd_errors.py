"""Bad BDD input: exit 2, one line naming the file and node, no traceback, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bdd_support import DATA, dry_run, run_cli

KITCHEN = DATA / "kitchen"


def _mutated(tmp: Path, which: str, edit) -> list[Path]:
    out = tmp / "models"
    out.mkdir()
    for name in ("template.json", "variant.json"):
        doc = json.loads((KITCHEN / name).read_text())
        if name == which:
            nodes = {n["@id"]: n for n in doc["@graph"]}
            edit(doc, nodes)
        (out / name).write_text(json.dumps(doc))
    return [out / "template.json", out / "variant.json"]


def _drop(doc, node_id):
    doc["@graph"] = [n for n in doc["@graph"] if n["@id"] != node_id]


CASES = {
    "unbound variable": (
        "variant.json",
        lambda d, n: n["k:product"].update(
            {"variable-list": ["k:var-obj", "k:var-ws"], "of-sets": ["k:objects", ["k:ws-table"]]}
        ),
        "variant.json: k:variant: variable k:var-arm of template k:tmpl is not bound by its variation k:product",
    ),
    "unknown predicate": (
        "template.json",
        lambda d, n: n["k:flc-near"].update({"@type": ["bdd:FluentClause", "k:IsFarPredicate"]}),
        "template.json: k:flc-near: unknown predicate: no registry entry for the clause types "
        "bdd:FluentClause, k:IsFarPredicate",
    ),
    "missing scene element": (
        "variant.json",
        lambda d, n: n["k:scene-objects"].update({"has-object": ["k:obj-box"]}),
        "variant.json: k:variant: object k:obj-cup (clause k:flc-on-table) is not in the scene's objects",
    ),
    "undefined event": (
        "template.json",
        lambda d, n: _drop(d, "k:evt-end"),
        "template.json: k:flc-near: event k:evt-end is not defined",
    ),
    "empty variation": (
        "variant.json",
        lambda d, n: n["k:objects"].update({"elements": []}),
        "k:variant: variation k:product is empty: it gives no scenario",
    ),
    "undefined key": (
        "variant.json",
        lambda d, n: n["k:variant"].update({"has-scenes": []}),
        "variant.json: k:variant: key 'has-scenes' is not defined by any context of this file",
    ),
    "shacl: two templates": (
        "variant.json",
        lambda d, n: n["k:variant"].update({"of-template": ["k:tmpl", "k:other"]}),
        "k:variant: A scenario variant needs exactly one template (of-template).",
    ),
    "unknown context": (
        "template.json",
        lambda d, n: d["@context"].append("https://example.org/nope.json"),
        "template.json: @context: unknown context 'https://example.org/nope.json'",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_model_exits_2_naming_the_node(case: str, tmp_path: Path) -> None:
    which, edit, expected = CASES[case]
    files = _mutated(tmp_path, which, edit)
    out = tmp_path / "out"
    r = run_cli("gherkin", *files, "-o", out)
    assert r.returncode == 2, r.stdout + r.stderr
    assert expected in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_broken_json(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"@context": [}')
    r = run_cli("gherkin", bad, "-o", tmp_path / "out")
    assert r.returncode == 2
    assert f"{bad}:1:15: not valid JSON: Expecting value" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


def test_the_unmodified_kitchen_model_is_valid(tmp_path: Path) -> None:
    r = run_cli("validate", KITCHEN)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "k:us-tidy: ok: 1 variants, 2 scenarios\n"


PLUGIN = DATA / "is_above_plugin.py"


def _above_model(tmp: Path) -> list[Path]:
    def edit(doc, nodes):
        nodes["k:flc-near"].update(
            {
                "@type": ["bdd:FluentClause", "x:IsAbovePredicate", "time:TimeConstraint", "time:AfterEventConstraint"],
                "ref-workspace": "k:var-ws",
            }
        )
        del nodes["k:flc-near"]["ref-agent"]
        doc["@context"].append({"x": "https://w3id.org/exsce/examples/bdd#"})

    return _mutated(tmp, "template.json", edit)


def test_plugin_adds_a_predicate_with_text_and_step(tmp_path: Path) -> None:
    files = _above_model(tmp_path)
    r = run_cli("gherkin", *files, "-o", tmp_path / "without")
    assert r.returncode == 2 and "unknown predicate" in r.stderr and "x:IsAbovePredicate" in r.stderr
    out = tmp_path / "with"
    r = run_cli("gherkin", *files, "-o", out, "--plugin", PLUGIN)
    assert r.returncode == 0, r.stderr
    feature = (out / "k_us-tidy.feature").read_text()
    assert 'Then "k:obj-box" is above "k:ws-table" after event "k:evt-end"' in feature
    steps = (out / "steps" / "exsce_steps.py").read_text()
    assert '@step(\'"{obj:Value}" is above "{ws:Value}" after event "{after:Event}"\')' in steps
    d = dry_run(out)
    assert d.returncode == 0 and "undefined" not in d.stdout, d.stdout
    listed = run_cli("list", "--plugin", PLUGIN)
    assert "is-above" in listed.stdout


def test_broken_plugin_exits_2(tmp_path: Path) -> None:
    plugin = tmp_path / "p.py"
    plugin.write_text("def register(api):\n    api.predicate('located-at', 'x:y', 'z', [])\n")
    r = run_cli("list", "--plugin", plugin)
    assert r.returncode == 2
    assert "an entry 'located-at' is already registered" in r.stderr and "Traceback" not in r.stderr
