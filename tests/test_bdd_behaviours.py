"""Executable-scenario behaviours and predicates (hold, move-to, reach, open-door; at-configuration,
holds-still, keeps-distance, is-in-state): registry, validation, Gherkin, step library."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from exsce.bdd.registry import default_registry
from exsce.bdd.steps import Iri, Quantity, StepLibrary, step_patterns
from exsce.bdd.vocab import XBDD

from bdd_support import DATA, dry_run, run_cli

STORY = DATA / "behaviours" / "story.json"
K = "https://w3id.org/exsce/examples/kitchen/"

#: the contract of docs/scenarios.md / the runner: key → (type, template, hook)
CONTRACT = {
    "hold": ("HoldBehaviour", '"{agn}" holds its position for "{duration}"', "hold"),
    "move-to": ("MoveToConfigurationBehaviour", '"{agn}" moves to configuration "{cfg}"', "move_to"),
    "reach": ("ReachBehaviour", '"{agn}" reaches "{obj}"', "reach"),
    "open-door": ("OpenDoorBehaviour", '"{agn}" opens "{obj}"', "open_door"),
    "at-configuration": ("AtConfigurationPredicate", '"{agn}" is at configuration "{cfg}"', "at_configuration"),
    "holds-still": ("HoldsStillPredicate", '"{agn}" holds still within "{tol}"', "holds_still"),
    "keeps-distance": ("KeepsDistancePredicate", '"{agn}" keeps "{dist}" from the walls', "keeps_distance"),
    "is-in-state": ("InStatePredicate", '"{obj}" is in state "{state}"', "in_state"),
}


def test_registry_entries_follow_the_contract() -> None:
    reg = default_registry()
    for key, (cls, template, hook) in CONTRACT.items():
        e = reg.entries[key]
        assert (e.types, e.template, e.hook) == ((XBDD[cls],), template, hook), key
    units = {(k, a.role): a.unit for k in CONTRACT for a in reg.entries[k].args if a.unit}
    assert units == {("hold", "duration"): "s", ("holds-still", "tol"): "rad", ("keeps-distance", "dist"): "m"}


def test_list_shows_the_new_entries() -> None:
    r = run_cli("list")
    assert r.returncode == 0, r.stderr
    for key, (cls, template, hook) in CONTRACT.items():
        assert f"{key}" in r.stdout and template in r.stdout and f"hook: {hook}" in r.stdout
        assert str(XBDD[cls]) in r.stdout


def test_story_renders_every_clause_and_behave_finds_every_step(tmp_path: Path) -> None:
    r = run_cli("validate", STORY)
    assert r.returncode == 0, r.stderr
    assert "2 scenarios" in r.stdout
    out = tmp_path / "features"
    r = run_cli("gherkin", STORY, "-o", out)
    assert r.returncode == 0, r.stderr
    text = (out / "k_us-behaviours.feature").read_text()
    for line in (
        'Given "k:gen3" is at configuration "k:cfg-home"',
        'When "k:gen3" holds its position for "2 s" from "k:evt-start" until "k:evt-end"',
        'And "k:gen3" moves to configuration "k:cfg-up"',
        'And "k:gen3" reaches "k:obj-cup"',
        'And "k:gen3" opens "k:door"',
        'Then "k:gen3" holds still within "0.01 rad" from "k:evt-start" until "k:evt-end"',
        'And "k:gen3" is at configuration "k:cfg-up" within 10 s after event "k:evt-start"',
        'And "k:gen3" keeps "0.05 m" from the walls',
        'And "k:door" is in state "k:fully-opened" after event "k:evt-end"',
    ):
        assert f"    {line}\n" in text, line
    d = dry_run(out)
    assert d.returncode == 0, d.stdout + d.stderr
    assert "undefined" not in d.stdout.lower() and "ambiguous" not in (d.stdout + d.stderr).lower()
    assert "22 untested" in d.stdout


class _World:
    def __init__(self) -> None:
        self.calls: list[tuple[str, dict[str, object]]] = []

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return lambda **kw: self.calls.append((name, kw))


def test_steps_call_the_hooks_with_typed_arguments() -> None:
    """The step patterns parse the arguments into what the world's hooks receive."""
    import parse

    lib = StepLibrary({"k": K})
    pats = {p.pattern: p for p in step_patterns(default_registry())}
    types = {"Value": lib.value_type, "Event": lib.event_type, "Seconds": lib.seconds_type}
    world = _World()
    ctx = SimpleNamespace(exsce_world=world)
    for text in (
        '"k:gen3" holds its position for "2 s" from "k:evt-start" until "k:evt-end"',
        '"k:gen3" holds still within "0.01 rad"',
        '"k:gen3" keeps "0.05 m" from the walls',
        '"k:gen3" is at configuration "k:cfg-up" within 10 s after event "k:evt-start"',
        '"k:door" is in state "k:fully-opened"',
    ):
        hits = [(p, m) for p, m in ((p, parse.parse(p, text, types)) for p in pats) if m is not None]
        assert len(hits) == 1, (text, [h[0] for h in hits])
        p, m = hits[0]
        lib.run(ctx, pats[p].hook, pats[p].suffix, dict(m.named))
    gen3 = Iri("k:gen3", K + "gen3")
    assert world.calls == [
        (
            "hold",
            {
                "suffix": "during",
                "agn": gen3,
                "duration": Quantity(2.0, "s"),
                "after": Iri("k:evt-start", K + "evt-start"),
                "before": Iri("k:evt-end", K + "evt-end"),
            },
        ),
        ("holds_still", {"suffix": "none", "agn": gen3, "tol": Quantity(0.01, "rad")}),
        ("keeps_distance", {"suffix": "none", "agn": gen3, "dist": Quantity(0.05, "m")}),
        (
            "at_configuration",
            {
                "suffix": "within-after",
                "agn": gen3,
                "cfg": Iri("k:cfg-up", K + "cfg-up"),
                "horizon": 10.0,
                "after": Iri("k:evt-start", K + "evt-start"),
            },
        ),
        (
            "in_state",
            {"suffix": "none", "obj": Iri("k:door", K + "door"), "state": Iri("k:fully-opened", K + "fully-opened")},
        ),
    ]


def _broken(tmp_path: Path, edit) -> Path:
    doc = json.loads(STORY.read_text())
    nodes = {n["@id"]: n for n in doc["@graph"]}
    edit(nodes)
    out = tmp_path / "story.json"
    out.write_text(json.dumps(doc))
    return out


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda n: n["k:when-hold"].pop("duration"),
            "k:when-hold: hold clause lacks its argument 'duration' (xbdd:duration)",
        ),
        (
            lambda n: n["k:when-move"].pop("configuration"),
            "k:when-move: move-to clause lacks its argument 'cfg' (xbdd:configuration)",
        ),
        (lambda n: n["k:flc-still"].pop("tolerance"), "k:flc-still: holds-still clause lacks its argument 'tol'"),
        (lambda n: n["k:flc-door"].pop("state"), "k:flc-door: is-in-state clause lacks its argument 'state'"),
        (
            lambda n: n["k:flc-walls"].update(distance="5 cm"),
            "k:flc-walls: keeps-distance clause: 'dist' must be in m, not cm",
        ),
        (lambda n: n["k:when-hold"].update(duration=-1), "'duration' must be a non-negative number of s"),
        (lambda n: n["k:flc-still"].update(tolerance="tight"), "'tol' must be a number of rad, not 'tight'"),
        (
            lambda n: n["k:table"]["rows"].append(["k:gen3", "k:cfg-side", "k:cfg-up"]),
            "configuration k:cfg-side (clause k:flc-at) is not in the scene's configurations",
        ),
        (lambda n: n["k:flc-at"].update(configuration=[1, 2]), "exactly one configuration"),
    ],
)
def test_missing_or_bad_arguments_are_clear_errors(tmp_path: Path, edit, message: str) -> None:
    bad = _broken(tmp_path, edit)
    r = run_cli("gherkin", bad, "-o", tmp_path / "out")
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr, r.stderr
    assert str(bad) in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()
