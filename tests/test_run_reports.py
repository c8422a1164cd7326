"""Reports of a scenario sweep (junit.xml, summary.json, index.html) from hand-built JobResults."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main
from exsce.bdd.run.report import write_reports


def _result(
    report: Path, line: int, target: str, status: str, clauses: list[dict[str, Any]], reason: str = ""
) -> dict[str, Any]:
    feature = report / "features" / "k_us.feature"
    return {
        "job": {
            "feature": str(feature),
            "line": line,
            "scenario": f"k:variant -- {line}",
            "target": target,
            "binding": str(report / "k.run.json"),
            "world": None,
            "work_dir": str(report / "work" / f"{line}{target}"),
            "cache_dir": str(report / "cache"),
            "port": 0,
            "timeout_s": 60.0,
        },
        "key": f"{line:04d}{target}",
        "status": status,
        "reason": reason,
        "steps": [
            {"keyword": "When", "text": '"k:gen3" reaches "k:cup"', "status": "passed", "message": ""},
            {"keyword": "Then", "text": '"k:gen3" is near "k:cup"', "status": status, "message": reason},
        ],
        "record": {
            "target": target,
            "events": {"k:evt-start": 0.25, "k:evt-end": 1.5},
            "clauses": clauses,
            "signals": {
                "t": [0.0, 0.5, 1.0, 1.5, 2.0],
                "ee_dist": [0.4, 0.3, 0.2, 0.15, 0.12],
                "q_j1": [0, 1, 2, 3, 4],
            },
        },
        "duration_s": 1.25,
    }


def _results(report: Path) -> list[dict[str, Any]]:
    near_failed = {
        "hook": "is_near",
        "status": "failed",
        "message": "the end frame is not near k:cup",
        "measured": 0.12,
        "bound": 0.02,
        "signals": ["ee_dist"],
        "window": [1.5, 2.0],
    }
    undefined = {
        "hook": "is_held",
        "status": "undefined",
        "message": "no gripper in the model",
        "measured": None,
        "bound": None,
        "signals": [],
        "window": None,
    }
    passed = {**near_failed, "status": "passed", "measured": 0.01}
    return [
        _result(report, 20, "mujoco", "failed", [near_failed], "is_near: the end frame is not near k:cup"),
        _result(report, 6, "sim", "passed", [passed]),
        _result(report, 6, "mujoco", "undefined", [passed, undefined], "is_held: no gripper in the model"),
        {
            **_result(report, 30, "sim", "error", [], "timed out after 60 s (all its processes were stopped)"),
            "record": {},
        },
    ]


def test_junit_counts_messages_and_types(tmp_path: Path) -> None:
    write_reports(tmp_path, _results(tmp_path))
    root = ET.parse(tmp_path / "junit.xml").getroot()
    assert root.tag == "testsuites"
    assert (root.get("tests"), root.get("failures"), root.get("errors")) == ("4", "2", "1")
    cases = root.findall("testsuite/testcase")
    assert [c.get("name") for c in cases] == [
        "k:variant -- 6 [sim]",
        "k:variant -- 6 [mujoco]",
        "k:variant -- 20 [mujoco]",
        "k:variant -- 30 [sim]",
    ]
    assert cases[0].find("failure") is None and cases[0].find("error") is None
    undefined = cases[1].find("failure")
    assert undefined is not None and undefined.get("type") == "undefined"
    assert undefined.get("message") == "is_held: no gripper in the model"
    failed = cases[2].find("failure")
    assert failed is not None and failed.get("type") == "failed"
    assert failed.get("message") == "is_near: the end frame is not near k:cup (measured 0.12, bound 0.02)"
    error = cases[3].find("error")
    assert error is not None and "timed out after 60 s" in (error.get("message") or "")
    assert root.find("testsuite").get("name") == "features/k_us.feature"  # type: ignore[union-attr]


def test_summary_counts_and_jobs(tmp_path: Path) -> None:
    write_reports(tmp_path, _results(tmp_path))
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["counts"] == {"total": 4, "passed": 1, "failed": 1, "undefined": 1, "error": 1}
    assert [(j["line"], j["target"], j["status"]) for j in s["jobs"]] == [
        (6, "sim", "passed"),
        (6, "mujoco", "undefined"),
        (20, "mujoco", "failed"),
        (30, "sim", "error"),
    ]
    assert s["jobs"][2]["clause"]["measured"] == 0.12
    assert s["jobs"][0]["feature"] == "features/k_us.feature"  # relative to the report folder
    assert s["jobs"][3]["reason"].startswith("timed out")


def test_html_rows_plots_and_event_lines(tmp_path: Path) -> None:
    write_reports(tmp_path, _results(tmp_path))
    page = (tmp_path / "index.html").read_text()
    assert "<script" not in page and "http" not in page.replace('xmlns="http://www.w3.org/2000/svg"', "")
    rows = re.findall(r'<tr class="(\w+)">(.*?)</tr>', page, re.S)
    assert [r[0] for r in rows] == ["passed", "undefined", "failed", "error"]
    failed = rows[2][1]
    assert "is_near: the end frame is not near k:cup (measured 0.12, bound 0.02)" in failed
    svg = re.search(r"<svg.*?</svg>", failed, re.S)
    assert svg is not None
    ET.fromstring(svg.group(0))  # well-formed
    lines = re.findall(r'<line class="event" x1="([\d.]+)"', svg.group(0))
    assert len(lines) == 2  # evt-start, evt-end
    # the plot spans t in [0, 2] over x in [52, 410]: evt-start 0.25 s and evt-end 1.5 s
    assert [float(x) for x in lines] == pytest.approx([52 + 0.25 / 2 * 358, 52 + 1.5 / 2 * 358], abs=0.051)
    # the failed clause names ee_dist: that signal is plotted, q_j1 is not
    assert "<title>ee_dist</title>" in failed and "q_j1" not in failed
    assert 'class="bound"' in failed and 'class="window"' in failed
    assert "<svg" not in rows[3][1]  # no signals recorded: no plot
    assert "timed out after 60 s" in rows[3][1]


def test_reports_are_deterministic_and_rerendered(tmp_path: Path) -> None:
    results = _results(tmp_path)
    (tmp_path / "jobs").mkdir()
    for r in results:
        (tmp_path / "jobs" / f"{r['key']}.json").write_text(json.dumps(r))
    write_reports(tmp_path, list(reversed(results)))
    first = {n: (tmp_path / n).read_bytes() for n in ("junit.xml", "summary.json", "index.html")}
    for n in first:
        (tmp_path / n).unlink()
    assert main(["report", str(tmp_path)]) == 0
    assert {n: (tmp_path / n).read_bytes() for n in first} == first


def test_report_of_a_folder_without_jobs_is_a_user_error(tmp_path: Path, capsys: Any) -> None:
    assert main(["report", str(tmp_path)]) == 2
    assert "not a report folder" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
