"""The BDD text syntax: RobBDD example models compile, give the JSON-LD path's scenarios, errors at line:column."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from rdflib.compare import isomorphic

from exsce.bdd.api import feature_tree, load_criteria, load_graph
from exsce.bdd.gherkin import scenario_count
from exsce.errors import ModelError

from bdd_support import DATA, dry_run, pickplace_files, plain, ref, run_cli


def robbdd(name: str) -> Path:
    """A RobBDD example model of the research material (skips when absent)."""
    return ref("robbdd", "examples", "models", name)


def docs(name: str) -> Path:
    """A bdd-dsl documentation model of the research material (skips when absent)."""
    return ref("bdd-dsl-docs-models", name)


TEXT_PICKPLACE = DATA / "secorolab" / "pickplace.bdd"

#: scenario counts worked out by hand from each model's variation
COUNTS = {
    (robbdd, "pickplace_table.bdd"): 3,  # 3 table rows
    (robbdd, "pickplace_table_custom.bdd"): 3,
    (robbdd, "pickplace_table_new_predicates.bdd"): 3,
    (docs, "pickplace.bdd"): 3 + 4 * 2 * 2 * 2,  # table + (4 objects x ws_set x ws_set x 2 robots)
    (docs, "sorting.bdd"): 4 * 1 * 2 * 3,  # C(4,3) x 1 x 2 orders x 3 agents
}


def _features(paths: list[Path], outline: bool = False) -> dict[str, str]:
    tree = feature_tree(load_criteria(paths), outline=outline)
    return {k: v for k, v in tree.items() if k.endswith(".feature")}


@pytest.mark.parametrize("outline", [False, True])
def test_text_pick_and_place_gives_the_json_ld_features(outline: bool) -> None:
    text = _features([TEXT_PICKPLACE], outline)
    jsonld = _features(pickplace_files(), outline)
    assert list(text) == ["var_us-pickplace.feature"]
    assert text == jsonld
    if not outline:
        assert text["var_us-pickplace.feature"].count("  Scenario: var:scr-var-pickplace -- ") == 7 * 1 * 2 * 2


@pytest.mark.parametrize("key", list(COUNTS), ids=lambda k: f"{k[0].__name__}-{k[1]}")
def test_robbdd_examples_compile_validate_and_round_trip(key, tmp_path: Path) -> None:
    folder, name = key
    model = folder(name)
    loaded = load_criteria([model])
    assert sum(scenario_count(s) for s in loaded.criteria.stories) == COUNTS[key]
    # the compiled graph, exported as JSON-LD and loaded back: the same graph, the same features
    out = tmp_path / "export.json"
    r = run_cli("export", model, "--format", "jsonld", "-o", out)
    assert r.returncode == 0, r.stderr
    assert isomorphic(plain(load_graph([model]).graph), plain(load_graph([out]).graph))
    assert _features([out]) == _features([model])


def test_robbdd_custom_predicates_and_time_constraints_render() -> None:
    text = _features([robbdd("pickplace_table_custom.bdd")])["bdd_var_sim_pickplace.feature"]
    first = text.split("  Scenario: ")[1]
    # row 1 of the model's table: box1, table_ws -> shelf_ws, panda, ee-speed 0.6
    for line in (
        'Given "lab_env:box1" is located at "lab_env:table_ws" within 0.5 s before event "bdd_tmpl:evt-pick-start"',
        'And "isaac_agn:panda" has config "ee_speed" = "0.6" within 0.5 s before event "bdd_tmpl:evt-pick-start"',
        'When "isaac_agn:panda" picks "lab_env:box1" and places it at "lab_env:shelf_ws" '
        'from "bdd_tmpl:evt-pick-start" until "bdd_tmpl:evt-place-end"',
        'Then "lab_env:box1" is located at "lab_env:shelf_ws" within 0.5 s after event "bdd_tmpl:evt-place-end"',
        # the variant's own Then clause (a string-template predicate)
        'And "isaac_agn:panda" does not collide with "lab_env:table_ws" '
        'from "bdd_tmpl:evt-pick-start" until "bdd_tmpl:evt-place-end"',
    ):
        assert f"    {line}\n" in first


def test_robbdd_quantifiers_and_can_reach() -> None:
    text = _features([robbdd("pickplace_table_new_predicates.bdd")])
    (feature,) = text.values()
    objs = "['lab_env:ball', 'lab_env:bottle', 'lab_env:box1', 'lab_env:box2']"
    assert f'    And "isaac_agn:kinova" can reach "{objs}" before event "bdd_tmpl:evt_pick_start"\n' in feature
    assert f'    Then "{objs}" is located at "any of [\'lab_env:table_ws\']" after event' in feature


#: two RobBDD examples use entities their scene lacks; the validator says so, the fixed models load
SCENE_GAPS = {
    "pickplace_cart_product.bdd": (
        "bdd_var:isaac_pickplace: object lab_env:ball1 (clause bdd_tmpl:tmpl_pickplace/fc-located-before) "
        "is not in the scene's objects",
        (
            "obj set <pickplace_objects>\n    ws comp <comp_table_pickplace>",
            "obj set <balls>\n    ws comp <comp_table_pickplace>",
        ),
        3 * 2 * 2 * 2,  # 3 balls x ws_set x ws_set x 2 robots
    ),
    "pickplace_quantifiers.bdd": (
        "bdd-var:isaac_sorting: workspace lab_env:shelf_ws (clause bdd-tmpl:tmpl-sorting/fc-located-before) "
        "is not in the scene's workspaces",
        ("ws comp <comp_table_sort>\n", "ws comp <comp_table_sort>\n    ws comp <comp_shelf_pickplace>\n"),
        4 * 2 * 2 * 3,  # C(4,3) x 2 pick workspaces x 2 orders x 3 agents
    ),
}


@pytest.mark.parametrize("name", sorted(SCENE_GAPS))
def test_robbdd_scene_gaps_are_reported_and_the_fixed_models_load(name: str, tmp_path: Path) -> None:
    message, (old, new), count = SCENE_GAPS[name]
    with pytest.raises(ModelError) as err:
        load_criteria([robbdd(name)])
    assert any(p.render().endswith(message) for p in err.value.problems), [p.render() for p in err.value.problems]
    scene = (robbdd("lab.scene")).read_text()
    assert old in scene
    (tmp_path / "lab.scene").write_text(scene.replace(old, new))
    (tmp_path / name).write_text((robbdd(name)).read_text())
    loaded = load_criteria([tmp_path / name])
    assert sum(scenario_count(s) for s in loaded.criteria.stories) == count


def test_every_text_feature_step_is_defined(tmp_path: Path) -> None:
    groups = {  # files compiled together must not define one IRI twice (the two lab.scene files do)
        "robbdd": [robbdd(f"pickplace_table_{n}.bdd") for n in ("custom", "new_predicates")],
        "docs": [docs("pickplace.bdd"), docs("sorting.bdd")],
    }
    groups["robbdd"].append(TEXT_PICKPLACE)
    for name, files in groups.items():
        out = tmp_path / name
        r = run_cli("gherkin", *files, "-o", out)
        assert r.returncode == 0, r.stderr
        d = dry_run(out)
        assert d.returncode == 0, d.stdout + d.stderr
        assert "undefined" not in d.stdout and "ambiguous" not in (d.stdout + d.stderr).lower()
        counts = {folder(n): count for (folder, n), count in COUNTS.items()}
        scenarios = sum(counts.get(f, 7 * 2 * 2) for f in files)
        assert re.search(rf"\b{scenarios} untested", d.stdout), d.stdout.splitlines()[-4:]


def test_one_iri_defined_by_two_files_is_an_error(tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = run_cli("gherkin", robbdd("pickplace_table.bdd"), robbdd("pickplace_table_custom.bdd"), "-o", out)
    assert r.returncode == 2 and not out.exists() and "Traceback" not in r.stderr
    assert (
        f"{robbdd('pickplace_table_custom.bdd')}:43:1: sim_pickplace: "
        "https://secorolab.github.io/models/acceptance-criteria/bdd/variants/pickplace-isaac/sim_pickplace "
        f"is also defined in {robbdd('pickplace_table.bdd')}"
    ) in r.stderr


NS = "ns t = 'https://example.org/t/'\n"
BAD = {
    "syntax error": (
        NS + "Scenario Template (ns=t) x {\n    var a\n    Given: c1: holds(<a> is lokated at <a>, before <e>)\n}\n",
        "4:29: syntax error: Expected 'located' or 'near' or 'held'",
    ),
    "unknown reference": (
        NS + "Event (ns=t) e\nScenario Template (ns=t) x {\n    var a\n"
        "    Given: c1: holds(<a> is located at <b>, before <e>)\n}\n",
        "5:40: c1: <b>: unknown name 'b'",
    ),
    "unknown namespace": (NS + "Event (ns=nope) e\n", "2:7: e: unknown namespace 'nope'"),
    "missing import": ('import "nope.scene"\n', "1:1: imported file 'nope.scene' not found"),
    "reference of the wrong kind": (
        NS + "Event (ns=t) e\nScenario Template (ns=t) x {\n    var a\n"
        "    Given: c1: holds(<a> is located at <a>, before <x>)\n}\n",
        "5:52: c1: <x>: expected Event, found Template x",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_text_syntax_errors_exit_2_at_line_and_column(case: str, tmp_path: Path) -> None:
    body, expected = BAD[case]
    model = tmp_path / "bad.bdd"
    model.write_text(body)
    out = tmp_path / "out"
    r = run_cli("gherkin", model, "-o", out)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{model}:{expected}" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not out.exists()


# --- executable-scenario behaviours and predicates ------------------------------------------------
SCENE = (
    NS + "cfg set (ns=t) configs { configuration home, configuration up }\n"
    "agn set (ns=t) agents { agent arm }\nobj set (ns=t) things { object door }\n"
    "state set (ns=t) states { state open }\n"
    "scene (ns=t) s { agn set <agents> obj set <things> cfg set <configs> }\n"
    "Event (ns=t) a\nEvent (ns=t) b\n"
)


def _story(then: str, when: str = "<r> holds its position for 2 s", cells: str = "<configs.home>") -> str:
    return (
        SCENE + "Scenario Template (ns=t) x {\n    var r\n    var c\n"
        "    Given: g1: holds(<r> is at configuration <c>)\n"
        f"    When: Behaviour (ns=t) bh {{ duration: from <a> until <b>\n        {when} }}\n"
        f"    Then: {then}\n}}\n"
        "User Story (ns=t) us { Scenarios: Scenario v { template: <x> scene: <s>\n"
        f"    variation:\n    | <x.r> | <x.c> |\n    |---|\n    | <agents.arm> | {cells} |\n}} }}\n"
    )


def test_executable_scenario_clauses_compile_with_si_quantities(tmp_path: Path) -> None:
    """Units are converted to the registry's (5 cm → 0.05 m, 500 ms → 0.5 s, deg → rad)."""
    model = tmp_path / "ok.bdd"
    model.write_text(
        _story(
            "( t1: holds(<r> holds still within 0.5 deg, from <a> until <b>)\n"
            "    and t2: holds(<r> keeps 5 cm from the walls)\n"
            "    and t3: holds(<r> is at configuration <configs.up>, within 3 s after <a>)\n"
            "    and t4: holds(<things.door> is in state <states.open>, 2 seconds after <b>) )",
            when="<r> holds its position for 500 ms",
        )
    )
    text = next(iter(_features([model]).values()))
    for line in (
        'Given "t:arm" is at configuration "t:home"',
        'When "t:arm" holds its position for "0.5 s" from "t:a" until "t:b"',
        'Then "t:arm" holds still within "0.00872665 rad" from "t:a" until "t:b"',
        'And "t:arm" keeps "0.05 m" from the walls',
        'And "t:arm" is at configuration "t:up" within 3 s after event "t:a"',
        'And "t:door" is in state "t:open" within 2 s after event "t:b"',
    ):
        assert f"    {line}\n" in text, (line, text)
    for action, step in (
        (
            "<r> moves to configuration <configs.up>",
            'When "t:arm" moves to configuration "t:up" from "t:a" until "t:b"',
        ),
        ("<r> reaches <things.door>", 'When "t:arm" reaches "t:door" from "t:a" until "t:b"'),
        ("<r> opens <things.door>", 'When "t:arm" opens "t:door" from "t:a" until "t:b"'),
    ):
        model.write_text(_story("t2: holds(<r> moves safely, from <a> until <b>)", when=action))
        assert f"    {step}\n" in next(iter(_features([model]).values()))
    out = tmp_path / "features"
    assert run_cli("gherkin", model, "-o", out).returncode == 0
    d = dry_run(out)
    assert d.returncode == 0 and "undefined" not in d.stdout.lower(), d.stdout + d.stderr


BAD_NEW = {
    "quantity in the wrong unit": (
        _story("t1: holds(<r> keeps 5 s from the walls)"),
        "15:31: t1: '5 s': expected a quantity in m, cm, mm",
    ),
    "negative duration": (
        _story("t1: holds(<r> moves safely)", when="<r> holds its position for -2 s"),
        "14:36: bh: '-2 s': must not be negative",
    ),
    "unknown configuration": (
        _story("t1: holds(<r> is at configuration <configs.side>)"),
        "15:45: t1: <configs.side>: EntitySet configs has no member 'side'",
    ),
    "configuration not in the scene": (
        _story("t1: holds(<r> moves safely)").replace("cfg set <configs> ", ""),
        "",  # reported by the semantic check, below
    ),
    "misspelt behaviour": (
        _story("t1: holds(<r> moves safely)", when="<r> holds its pose for 2 s"),
        "14:23: syntax error: Expected 'position'",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_NEW))
def test_executable_scenario_clause_errors(case: str, tmp_path: Path) -> None:
    body, expected = BAD_NEW[case]
    model = tmp_path / "bad.bdd"
    model.write_text(body)
    out = tmp_path / "out"
    r = run_cli("gherkin", model, "-o", out)
    if case == "configuration not in the scene":  # the scene lists no configurations: nothing to check against
        assert r.returncode == 0, r.stderr
        return
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{model}:{expected}" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not out.exists()


def test_a_configuration_missing_from_a_scene_that_lists_configurations_is_an_error(tmp_path: Path) -> None:
    model = tmp_path / "bad.bdd"
    model.write_text(
        _story("t1: holds(<r> moves safely)").replace(
            "configuration up }", "configuration up }\ncfg set (ns=t) more { configuration side }\n"
        )
    )
    model.write_text(model.read_text().replace("| <configs.home> |", "| <more.side> |"))
    r = run_cli("gherkin", model, "-o", tmp_path / "out")
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{model}: t:v: configuration t:side (clause t:x/g1) is not in the scene's configurations" in r.stderr
