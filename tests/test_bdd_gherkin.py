"""exsce-bdd gherkin: the reference models give the expected scenarios, and every step has one definition."""

from __future__ import annotations

import math
import re
from pathlib import Path

import parse
import pytest
from behave.parser import parse_file

from exsce.bdd.registry import registry_with
from exsce.bdd.steps import AnyOf, Iri, Point, Quantity, StepLibrary, step_patterns

from bdd_support import DATA, dry_run, pickplace_files, ref, run_cli, seco, sorting_fixed, step_prefixes

# The prefixes of the 2023 pipeline's frame (research §3.3), used to read the reference output.
REF23_PREFIXES = {
    "env": "https://hbrs-sesame.github.io/models/environments/",
    "agn": "https://hbrs-sesame.github.io/models/agents/",
    "evtm": "https://hbrs-sesame.github.io/models/coordination/",
}


def _expand(value: str, prefixes: dict[str, str]) -> str:
    prefix, _, local = value.partition(":")
    return prefixes[prefix] + local


def _outline_digest(path: Path, prefixes: dict[str, str], var_name) -> dict[str, tuple]:
    """scenario local name -> (step texts with placeholders renamed, set of example rows as IRIs)."""
    feature = parse_file(str(path))
    out = {}
    for sc in feature.scenarios:
        table = sc.examples[0].table
        names = [var_name(h) for h in table.headings]
        rows = frozenset(
            frozenset((n, _expand(c, prefixes)) for n, c in zip(names, row.cells, strict=True)) for row in table.rows
        )
        steps = []
        for st in sc.steps:
            text = re.sub(r"<([^>]+)>", lambda m: "<" + var_name(m.group(1)) + ">", st.name)
            text = re.sub(r'"([\w-]+:[^"<]+)"', lambda m: '"' + _expand(m.group(1), prefixes) + '"', text)
            steps.append((st.step_type, text))
        out[sc.name.rsplit("/", 1)[-1].rsplit(":", 1)[-1]] = (tuple(steps), rows)
    return out


@pytest.fixture(scope="module")
def gen23(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen23")
    r = run_cli("gherkin", ref("models-hbrs-sesame"), "-o", out, "--outline")
    assert r.returncode == 0, r.stderr
    return out


def test_2023_pickup_models_regenerate_the_reference_features(gen23: Path) -> None:
    ours_prefixes = step_prefixes(gen23)
    for published in sorted(ref("generated-2023-bdd-dsl-737ef1d").glob("*.feature")):
        story = published.stem.split("_", 1)[1]
        ours = gen23 / f"pickup-variants_{story}.feature"
        expected = _outline_digest(published, REF23_PREFIXES, lambda h: h.removeprefix("templates_pickup_"))
        got = _outline_digest(ours, ours_prefixes, lambda h: h)
        assert got == expected
        assert len(expected) in (1, 2) and all(len(rows) == 6 for _, rows in expected.values())


@pytest.fixture(scope="module")
def current(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("cur")
    outs = {}
    for name, files in {
        "pickplace": pickplace_files(),
        "sorting": [
            sorting_fixed(tmp),
            seco("variations", "sorting-secorolab-isaac.var.json"),
            *pickplace_files()[2:],
        ],
        "grc": [
            seco("templates", "pickplace.tmpl.json"),
            seco("variations", "pickplace-grc-demo-pass.var.json"),
            *pickplace_files()[2:],
        ],
        "kitchen": [DATA / "kitchen"],
    }.items():
        out = tmp / name
        r = run_cli("gherkin", *files, "-o", out)
        assert r.returncode == 0, r.stderr
        outs[name] = out
    return outs


def _scenarios(folder: Path) -> list:
    return [sc for f in sorted(folder.glob("*.feature")) for sc in parse_file(str(f)).scenarios]


def test_pickplace_gives_one_scenario_per_variation_row(current) -> None:
    scs = _scenarios(current["pickplace"])
    # 7 objects choose 1 × [table] × 2 bins choose 1 × [panda, ur10]
    assert len(scs) == math.comb(7, 1) * 1 * math.comb(2, 1) * 2 == 28
    assert [s.name for s in scs[:2]] == ["var:scr-var-pickplace -- 1", "var:scr-var-pickplace -- 2"]
    steps = [f"{s.keyword} {s.name}" for s in scs[0].steps[-5:]]
    assert steps == [
        'Given "[\'lab:obj-ball1\']" is located at "lab:ws-table" before event "tmpl:evt-pick-start"',
        'When "isaac-agn:panda" picks "[\'lab:obj-ball1\']" and places it at "[\'lab:ws-bin1\']" '
        'from "tmpl:evt-pick-start" until "tmpl:evt-place-end"',
        'Then "[\'lab:obj-ball1\']" is held by "isaac-agn:panda" from "tmpl:evt-pick-end" until "tmpl:evt-place-end"',
        'And "[\'lab:obj-ball1\']" is located at "[\'lab:ws-bin1\']" after event "tmpl:evt-place-end"',
        'And "isaac-agn:panda" does not collide with "lab:ws-table" and "[\'lab:ws-bin1\']" '
        'from "tmpl:evt-pick-start" until "tmpl:evt-place-end"',
    ]
    # scene Givens: the 9 objects and 3 workspaces of the two scene compositions
    assert [r.cells[0] for r in scs[0].steps[0].table.rows] == [
        "lab:obj-ball1",
        "lab:obj-ball2",
        "lab:obj-ball3",
        "lab:obj-bottle",
        "lab:obj-box",
        "lab:obj-cube1",
        "lab:obj-cube2",
        "lab:obj-cube3",
        "lab:obj-cube4",
    ]
    rows = {s.steps[-4].name for s in scs}  # the When names agent, object and place bin
    assert len(rows) == 28  # every row distinct


def test_sorting_gives_one_scenario_per_variation_row_with_quantifiers(current) -> None:
    scs = _scenarios(current["sorting"])
    assert len(scs) == math.comb(7, 3) * 1 * math.comb(2, 2) * 2 == 70
    texts = [s.name for s in scs[0].steps]
    objs = "['lab:obj-ball1', 'lab:obj-ball2', 'lab:obj-ball3']"
    assert (
        f'"{objs}" is located at "any of [\'lab:ws-bin1\', \'lab:ws-bin2\']" after event "tmpl:evt-place-end"' in texts
    )
    assert f'"{objs}" are sorted into "[\'lab:ws-bin1\', \'lab:ws-bin2\']" after event "tmpl:evt-sort-end"' in texts
    assert '"isaac-agn:panda" moves safely from "tmpl:evt-pick-start" until "tmpl:evt-place-end"' in texts


def test_variant_clauses_and_horizon(current) -> None:
    (sc,) = _scenarios(current["grc"])
    texts = [s.name for s in sc.steps]
    assert '"isaac-agn:kinova1" has config "speed" = "0.5" within 1 s before event "tmpl:evt-pick-start"' in texts


def test_unpatched_sorting_template_reports_its_relative_iri(tmp_path: Path) -> None:
    r = run_cli(
        "validate",
        seco("templates", "sorting.tmpl.json"),
        seco("variations", "sorting-secorolab-isaac.var.json"),
        *pickplace_files()[2:],
    )
    assert r.returncode == 2
    assert "tmpl:forall-sort-objects: 'variable' value 'var-forall-obj' is a relative IRI" in r.stderr
    assert "Traceback" not in r.stderr


def test_behave_dry_run_finds_every_step(gen23, current) -> None:
    for folder in [gen23, *current.values()]:
        r = dry_run(folder)
        assert r.returncode == 0, r.stdout + r.stderr
        summary = r.stdout.strip().splitlines()[-3:]
        assert "undefined" not in r.stdout, summary
        assert re.search(r"0 steps passed, 0 failed, 0 skipped, [1-9]\d* untested", r.stdout), summary


def test_every_step_text_matches_exactly_one_pattern(gen23, current) -> None:
    lib = StepLibrary({})
    types = {"Value": lib.value_type, "Event": lib.event_type, "Seconds": lib.seconds_type}
    for folder in [gen23, *current.values()]:
        text = (folder / "steps" / "exsce_steps.py").read_text()
        patterns = [parse.compile(eval(m), extra_types=types) for m in re.findall(r"^@step\((.*)\)$", text, re.M)]
        for sc in _scenarios(folder):
            for st in sc.steps:
                matches = [p for p in patterns if p.parse(st.name) is not None]
                assert len(matches) == 1, (st.name, [p._format for p in matches])


def test_step_arguments_are_typed() -> None:
    lib = StepLibrary({"lab": "https://x.org/lab/"})
    assert lib.parse_value("lab:obj-ball1") == Iri("lab:obj-ball1", "https://x.org/lab/obj-ball1")
    assert lib.parse_value("['lab:a', 'lab:b']") == (
        Iri("lab:a", "https://x.org/lab/a"),
        Iri("lab:b", "https://x.org/lab/b"),
    )
    assert lib.parse_value("any of ['lab:a']") == AnyOf((Iri("lab:a", "https://x.org/lab/a"),))
    assert lib.parse_value("0.05 m") == Quantity(0.05, "m")
    assert lib.parse_value("0.5") == 0.5
    assert lib.parse_value("(0.1, -0.2, 3e-1) m wrt lab:table") == Point(
        (0.1, -0.2, 0.3), "m", Iri("lab:table", "https://x.org/lab/table")
    )
    assert lib.parse_value("speed") == "speed"


def test_step_dispatch_calls_the_world_hook_and_undefined_is_never_a_pass() -> None:
    from exsce.bdd.steps import UndefinedPredicate

    class Ctx:
        table = None

    class World:
        def is_near(self, suffix, agn, obj, after=None):
            return ("near", agn, obj, after, suffix)

    lib = StepLibrary({})
    ctx = Ctx()
    assert lib.run(ctx, "is_near", "after", {"agn": "a", "obj": "b", "after": "e"}) is None  # no world: recorded
    assert ctx.exsce_record == [("is_near", "after", {"agn": "a", "obj": "b", "after": "e"})]
    ctx.exsce_world = World()
    assert lib.run(ctx, "is_near", "after", {"agn": "a", "obj": "b", "after": "e"}) == ("near", "a", "b", "e", "after")
    with pytest.raises(UndefinedPredicate, match="is_held"):
        lib.run(ctx, "is_held", "none", {"obj": "b", "agn": "a"})


def test_registry_patterns_are_unique_per_hook() -> None:
    patterns = step_patterns(registry_with())
    assert len({p.pattern for p in patterns}) == len(patterns)
    # one pattern per time-constraint form for each predicate text
    located = [p for p in patterns if p.pattern.startswith('"{obj:Value}" is located at')]
    assert len(located) == 6
