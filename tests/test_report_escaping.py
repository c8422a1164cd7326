"""Hostile text through every field of the HTML and JUnit reports, parsed back.

Each free-text field of a JobResult (scenario, target, feature and world names, step keyword,
text, status and message, clause hook, message, measured value and bound, signal and event
names, the job's reason) carries markup, entities, ``]]>`` and control characters. Parsed back
(``html.parser``, ``xml.etree``), the text comes out exactly as written, with the characters
that are not HTML/XML text shown as their Python escapes, and the element structure is that of
the same report with plain text: nothing was injected.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

from exsce.bdd.run.report import write_reports

# the hostile text and how the reports show it (controls, CR, DEL, C1, a lone surrogate, U+FFFE escaped)
HOSTILE = "a<b&c\"d'e</td><script>x</script>]]><!--\x01\x00\r\n\t\x7f\x85\ud800\ufffe-->&amp;z"
SHOWN = "a<b&c\"d'e</td><script>x</script>]]><!--\\x01\\x00\\r\n\t\\x7f\\x85\\ud800\\ufffe-->&amp;z"
# a hostile file name (no NUL or slash: it is a path)
PATH = "p<&\"'<td>]]>\x01\r\t\x7fq"
PATH_SHOWN = "p<&\"'<td>]]>\\x01\\r\t\\x7fq"


def _results(report: Path, text: str, name: str) -> list[dict[str, Any]]:
    feature = report / "features" / f"{name}.feature"
    clause = {
        "hook": text,
        "status": "failed",
        "message": text,
        "measured": text,
        "bound": text,
        "signals": [text],
        "window": [0.0, 1.0],
    }

    def job(line: int, status: str, clauses: list[dict[str, Any]], reason: str) -> dict[str, Any]:
        return {
            "job": {
                "feature": str(feature),
                "line": line,
                "scenario": text,
                "target": text,
                "world": str(report / f"{name}.json"),
            },
            "key": f"k{line}",
            "status": status,
            "reason": reason,
            "steps": [{"keyword": text, "text": text, "status": text, "message": text}],
            "record": {
                "events": {text: 0.5},
                "clauses": clauses,
                "signals": {"t": [0.0, 0.5, 1.0], text: [0.1, 0.2, 0.3]},
            },
            "duration_s": 1.0,
        }

    failed = job(6, "failed", [clause], text)
    failed["record"].update(margin=-0.5, margin_norm=-0.25, margin_unit=text)  # the unit: a name too
    return [failed, job(9, "error", [], text)]


class _Page(HTMLParser):
    """Start tags with their attributes, and every text run with the tag that holds it."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.starts: list[tuple[str, list[tuple[str, str | None]]]] = []
        self.open: list[str] = []
        self.texts: list[tuple[str, str]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.starts.append((tag, attrs))
        if tag != "meta":  # the page's only void element written without "/>"
            self.open.append(tag)

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.starts.append((tag, attrs))

    def handle_endtag(self, tag: str) -> None:
        if self.open and self.open[-1] == tag:
            self.open.pop()

    def handle_data(self, data: str) -> None:
        if self.open and data.strip():
            self.texts.append((self.open[-1], data))

    def handle_comment(self, data: str) -> None:
        self.starts.append(("!--", [("text", data)]))


def _page(report: Path, name: str = "index.html") -> _Page:
    page = _Page()
    page.feed((report / name).read_text(encoding="utf-8"))
    page.close()
    return page


def _render(report: Path, text: str, name: str) -> None:
    write_reports(report, _results(report, text, name))


def _in_order(got: _Page, expected: list[tuple[str, str]]) -> None:
    texts = iter(got.texts)
    for item in expected:  # in this order, each exactly
        assert item in texts, item


def test_html_report_shows_hostile_text_exactly_and_injects_nothing(tmp_path: Path) -> None:
    plain, hostile = tmp_path / "plain", tmp_path / "hostile"
    _render(plain, "x", "p")
    _render(hostile, HOSTILE, PATH)
    feature = f"features/{PATH_SHOWN}.feature"
    clause = f"{SHOWN}: {SHOWN} (measured {SHOWN}, bound {SHOWN})"
    # the index: the same elements as with plain text, every field shown exactly
    want, got = _page(plain), _page(hostile)
    assert [(t, [k for k, _ in a]) for t, a in got.starts] == [(t, [k for k, _ in a]) for t, a in want.starts]
    assert ("option", [("value", SHOWN)]) in got.starts  # the target filter
    scripts = [a for t, a in got.starts if t == "script"]
    assert scripts == [[("type", "application/json"), ("id", "data")], []]  # the rows, the page's own script
    _in_order(got, [("option", feature), ("option", SHOWN)])  # the feature filter, the target filter
    # the rows' JSON: one text run of the data element (nothing in it ended it), no markup at all in it
    (data,) = [text for tag, text in got.texts if tag == "script" and text.startswith("{")]
    assert not set("<>&") & set(data)
    index = json.loads(data)
    assert (index["features"], index["targets"], index["worlds"]) == ([feature], [SHOWN], [f"{PATH_SHOWN}.json"])
    assert [r[:2] + r[3:] for r in index["rows"]] == [
        # status (failed, error), feature, scenario, page, target, world, decisive, margins, duration
        [1, 0, SHOWN, "k6", 0, 0, clause, "-0.25", f"-0.5 {SHOWN}", 1.0],
        [3, 0, SHOWN, "k9", 0, 0, SHOWN, None, None, 1.0],  # the error row's reason
    ]
    assert [r[2] for r in index["rows"]] == [6, 9]  # the lines
    # the failed scenario's page: its steps, clauses, plot and events
    want, got = _page(plain, "scenarios/k6.html"), _page(hostile, "scenarios/k6.html")
    assert [(t, [k for k, _ in a]) for t, a in got.starts] == [(t, [k for k, _ in a]) for t, a in want.starts]
    assert ("li", [("class", SHOWN)]) in got.starts
    assert not any(t == "script" for t, _ in got.starts)
    _in_order(
        got,
        [
            ("title", f"{SHOWN} [{SHOWN}]"),
            ("h1", SHOWN),  # scenario
            ("td", f"{feature}:6"),
            ("td", SHOWN),  # target
            ("td", f"{PATH_SHOWN}.json"),  # world
            ("td", clause),  # decisive
            ("title", SHOWN),  # the signal's line
            ("text", SHOWN),  # its legend
            ("title", f"{SHOWN} at 0.500 s"),  # the event
            ("text", SHOWN.rsplit("/", 1)[-1]),  # its label: the name after the last '/'
            ("td", SHOWN),  # the clause's hook, status, message, measured, bound
            ("li", f"{SHOWN} {SHOWN} — {SHOWN}: {SHOWN}"),  # step keyword, text, status, message
            ("td", SHOWN),  # the event's name
        ],
    )
    error = _page(hostile, "scenarios/k9.html")
    _in_order(error, [("h1", SHOWN), ("td", SHOWN), ("pre", SHOWN)])  # the reason, in full


def test_junit_report_shows_hostile_text_exactly_and_injects_nothing(tmp_path: Path) -> None:
    plain, hostile = tmp_path / "plain", tmp_path / "hostile"
    _render(plain, "x", "p")
    _render(hostile, HOSTILE, PATH)
    want = ET.parse(plain / "junit.xml").getroot()
    got = ET.parse(hostile / "junit.xml").getroot()
    assert [(e.tag, sorted(e.attrib)) for e in got.iter()] == [(e.tag, sorted(e.attrib)) for e in want.iter()]
    suite = got.find("testsuite")
    assert suite is not None and suite.get("name") == f"features/{PATH_SHOWN}.feature"
    failed, error = suite.findall("testcase")
    for case in (failed, error):
        assert case.get("classname") == f"{PATH_SHOWN}.{SHOWN}"
        assert case.get("name") == f"{SHOWN} [{SHOWN}, {PATH_SHOWN}.json]"
        assert case.get("file") == f"features/{PATH_SHOWN}.feature"
    failure, err = failed.find("failure"), error.find("error")
    assert failure is not None and err is not None
    assert failure.get("message") == f"{SHOWN}: {SHOWN} (measured {SHOWN}, bound {SHOWN})"
    assert err.get("message") == SHOWN
    steps = f"{SHOWN} {SHOWN} ... {SHOWN}: {SHOWN}"
    assert failure.text == steps and err.text == steps
