"""Point targets ``(x, y, z) m wrt F`` in the ``.bdd`` text syntax (docs/scenarios.md, behaviour ``reach``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from exsce.bdd.api import feature_tree, load_criteria
from exsce.bdd.language import compile_files
from exsce.bdd.steps import Iri, Point, StepLibrary
from exsce.errors import ModelError

NS = "https://example.org/t/"
HEAD = (
    f"ns t = '{NS}'\n"
    "agn set (ns=t) agents { agent arm }\nobj set (ns=t) things { object cup }\n"
    "scene (ns=t) s { agn set <agents> obj set <things> }\n"
    "Event (ns=t) a\nEvent (ns=t) b\n"
)


def _story(reach: str, near: str, can: str, cells: tuple[str, str, str] = ("0", "0", "0")) -> str:
    """A template: ``<r>`` reaches ``reach``, is near ``near``, can reach ``can``; ``<p1..3>`` bound to ``cells``."""
    return (
        HEAD + "Scenario Template (ns=t) x {\n    var r\n    var p1\n    var p2\n    var p3\n"
        f"    When: Behaviour (ns=t) bh {{ duration: from <a> until <b>\n        <r> reaches {reach} }}\n"
        f"    Then: ( t1: holds(<r> is near {near}, within 10 s after <a>)\n"
        f"        and t2: holds(<r> can reach {can}) )\n}}\n"
        "User Story (ns=t) us { Scenarios: Scenario v { template: <x> scene: <s>\n"
        "    variation:\n    | <x.r> | <x.p1> | <x.p2> | <x.p3> |\n    |---|\n"
        f"    | <agents.arm> | {' | '.join(cells)} |\n}} }}\n"
    )


def _feature(tmp_path: Path, name: str, text: str) -> str:
    model = tmp_path / name
    model.write_text(text)
    (feature,) = (v for k, v in feature_tree(load_criteria([model])).items() if k.endswith(".feature"))
    return feature


def test_point_targets_mean_the_literal_a_json_ld_model_writes(tmp_path: Path) -> None:
    """In a clause or a variation, a point gives the steps its string literal (JSON-LD ``@value``) gives."""
    text = _feature(
        tmp_path,
        "text.bdd",
        _story(
            "(0.5, -0.1, 8e-1) m wrt world",
            "<p2>",
            "(50, 0, -3) cm wrt <agents.arm>",
            ("0", "(0.5, 0, 0.8) m wrt table", "0"),
        ),
    )
    literals = ("(0.5, -0.1, 0.8) m wrt world", "(0.5, 0, 0.8) m wrt table", f"(50, 0, -3) cm wrt {NS}arm")
    literal = _feature(tmp_path, "literal.bdd", _story("<p1>", "<p2>", "<p3>", tuple(f'"{x}"' for x in literals)))
    assert text == literal
    assert 'When "t:arm" reaches "(0.5, -0.1, 0.8) m wrt world" from "t:a" until "t:b"' in text
    assert 'Then "t:arm" is near "(0.5, 0, 0.8) m wrt table" within 10 s after event "t:a"' in text
    assert f'And "t:arm" can reach "(50, 0, -3) cm wrt {NS}arm"' in text
    lib = StepLibrary({"t": NS})
    assert lib.parse_value(literals[2]) == Point((50.0, 0.0, -3.0), "cm", Iri(f"{NS}arm", f"{NS}arm"))
    (doc,) = (d for f, d in compile_files([tmp_path / "text.bdd"]) if f.endswith("text.bdd"))
    reach = next(n for n in doc["@graph"] if n["@id"] == f"{NS}x/bh")
    assert reach["target-obj"] == {"@value": literals[0]}


BAD = {
    "two coordinates": ("(0.5, 0) m wrt world", "syntax error: Expected ','"),
    "no frame": ("(0.5, 0, 0.8) m", "syntax error: Expected 'wrt'"),
    "not a length": ("(0.5, 0, 0.8) kg wrt world", "t1: point in 'kg': expected its coordinates in m, cm, mm"),
    "not finite": ("(1e999, 0, 0.8) m wrt world", "t1: point (inf, 0, 0.8) m: coordinates must be finite"),
    "variable frame": ("(0.5, 0, 0.8) m wrt <r>", "t1: <r>: a point's frame is world, a plan frame or an entity"),
    "unknown frame": ("(0.5, 0, 0.8) m wrt <agents.leg>", "t1: <agents.leg>: EntitySet agents has no member 'leg'"),
}
#: the column of each error on line 14 (``    Then: ( t1: holds(<r> is near (…``): the point (35), else as given
COLUMN = {"two coordinates": 42, "no frame": 50, "variable frame": 55, "unknown frame": 55}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_point_targets_are_errors_at_line_and_column(case: str, tmp_path: Path) -> None:
    point, message = BAD[case]
    model = tmp_path / "bad.bdd"
    model.write_text(_story("<things.cup>", point, "<things.cup>"))
    with pytest.raises(ModelError) as err:
        compile_files([model])
    (problem,) = err.value.problems
    assert problem.file == f"{model}:14:{COLUMN.get(case, 35)}", problem
    assert message in f"{problem.node}: {problem.message}", problem
