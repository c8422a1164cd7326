"""Reports of a scenario sweep (junit.xml, summary.json, index.html) from hand-built JobResults."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exsce.bdd.cli import main
from exsce.bdd.run.evidence import (
    MAX_SAMPLES,
    SIGNALS_FILE,
    decimation,
    decode,
    encode,
    load_signals,
    read_signals,
    signals_bytes,
    write_signals,
)
from exsce.bdd.run.report import ReportStream, write_reports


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


def _index_rows(page: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """index.html's JSON block, and its rows as named fields (status, feature, target, world as text)."""
    found = re.findall(r'<script type="application/json" id="data">(.*?)</script>', page, re.S)
    assert len(found) == 1
    data = json.loads(found[0])
    fields = ("status", "feature", "line", "scenario", "page", "target", "world", "decisive", "margin_norm", "margin")
    rows = []
    for r in data["rows"]:
        row = dict(zip((*fields, "duration"), r, strict=True))
        for name, table in (
            ("status", "statuses"),
            ("feature", "features"),
            ("target", "targets"),
            ("world", "worlds"),
        ):
            row[name] = data[table][row[name]]
        row["page"] = f"scenarios/{row['page']}.html"
        rows.append(row)
    return data, rows


def test_index_has_one_small_row_per_scenario_and_no_plot(tmp_path: Path) -> None:
    results = _results(tmp_path)
    # the passed one: what the engine adds (the failed one without a unit)
    results[1]["record"].update(margin=0.0123456, margin_norm=0.617284, margin_unit="m", margin_clause=0)
    results[0]["record"].update(margin=-0.1, margin_norm=-5.0)
    write_reports(tmp_path, results)
    page = (tmp_path / "index.html").read_text()
    assert "<svg" not in page and "http" not in page  # nothing fetched, no plot: self-contained and small
    assert page.count("<script>") == 1  # the filters, the sort and the drawing of the rows
    assert page.count('<script type="application/json"') == 1  # the rows
    assert '<tbody id="rows"></tbody>' in page  # drawn by the script, a screenful at a time
    for k in ("status", "feature", "scenario", "target", "world", "clause", "margin", "time"):
        assert f'<th data-k="{k}" tabindex="0">' in page  # each column sorts
    data, rows = _index_rows(page)
    assert data["page"] == 200
    assert [(r["status"], r["target"], r["line"]) for r in rows] == [
        ("passed", "sim", 6),
        ("undefined", "mujoco", 6),
        ("failed", "mujoco", 20),
        ("error", "sim", 30),
    ]
    assert {r["feature"] for r in rows} == {"features/k_us.feature"}  # one feature
    assert '<option value="0">features/k_us.feature</option>' in page
    assert {r["world"] for r in rows} == {"(binding's)"}
    failed = rows[2]
    assert failed["decisive"] == "is_near: the end frame is not near k:cup (measured 0.12, bound 0.02)"
    assert (failed["page"], failed["scenario"]) == ("scenarios/0020mujoco.html", "k:variant -- 20")
    assert rows[3]["decisive"].startswith("timed out after 60 s")
    assert rows[0]["decisive"] == "" and rows[0]["duration"] == 1.2  # 1.25 s, to 0.1 s
    # margin_norm signed with 3 significant digits, the margin with 4 and its unit; none recorded: blank
    margins = [(r["margin_norm"], r["margin"]) for r in rows]
    assert margins == [("+0.617", "0.01235 m"), (None, None), ("-5", "-0.1"), (None, None)]
    for r in rows:  # every row links its page, and it exists
        assert (tmp_path / r["page"]).is_file()
    assert sorted(r["page"] for r in rows) == sorted(f"scenarios/{r['key']}.html" for r in results)


def test_scenario_page_plots_the_decisive_clause_with_event_lines(tmp_path: Path) -> None:
    write_reports(tmp_path, _results(tmp_path))
    failed = (tmp_path / "scenarios" / "0020mujoco.html").read_text()
    assert "<script" not in failed and "http" not in failed.replace('xmlns="http://www.w3.org/2000/svg"', "")
    assert '<a href="../index.html">' in failed
    svg = re.search(r"<svg.*?</svg>", failed, re.S)
    assert svg is not None
    ET.fromstring(svg.group(0))  # well-formed
    lines = re.findall(r'<line class="event" x1="([\d.]+)"', svg.group(0))
    assert len(lines) == 2  # evt-start, evt-end
    # the plot spans t in [0, 2] over x in [52, 410]: evt-start 0.25 s and evt-end 1.5 s
    assert [float(x) for x in lines] == pytest.approx([52 + 0.25 / 2 * 358, 52 + 1.5 / 2 * 358], abs=0.051)
    # the failed clause names ee_dist: that signal is plotted, q_j1 is not
    assert "<title>ee_dist</title>" in svg.group(0) and "q_j1" not in svg.group(0)
    assert 'class="bound"' in failed and 'class="window"' in failed
    assert "is_near: the end frame is not near k:cup (measured 0.12, bound 0.02)" in failed
    error = (tmp_path / "scenarios" / "0030sim.html").read_text()
    assert "<svg" not in error and "timed out after 60 s" in error  # no signals recorded: no plot


def _with_npz(report: Path, r: dict[str, Any]) -> dict[str, Any]:
    """The result with its signals moved to ``work/<key>/signals.npz`` in ``report`` (as the world writes them)."""
    sig = {k: np.array(v, dtype=float) for k, v in r["record"]["signals"].items()}
    t = sig.pop("t")
    path = report / "work" / r["key"] / SIGNALS_FILE
    write_signals(path, t, np.arange(len(t)), sig, {"ee_dist": sig["ee_dist"]})
    record = {k: v for k, v in r["record"].items() if k != "signals"}
    return {**r, "record": {**record, "signals_file": SIGNALS_FILE}}


def test_scenario_page_plots_from_the_npz_as_from_inline_signals(tmp_path: Path) -> None:
    inline = _results(tmp_path / "a")
    write_reports(tmp_path / "a", inline)
    npz = [_with_npz(tmp_path / "b", r) if r["record"] else r for r in _results(tmp_path / "b")]
    write_reports(tmp_path / "b", npz)
    for r in inline:
        a = (tmp_path / "a" / "scenarios" / f"{r['key']}.html").read_text()
        b = (tmp_path / "b" / "scenarios" / f"{r['key']}.html").read_text()
        assert re.findall(r"<svg.*?</svg>", a, re.S) == re.findall(r"<svg.*?</svg>", b, re.S)
    got = load_signals(npz[0], tmp_path / "b")
    assert sorted(got) == ["ee_dist", "q_j1", "t"] and got["ee_dist"].dtype == np.float32
    full = load_signals(npz[0], tmp_path / "b", full=True)
    assert full["ee_dist"].tolist() == pytest.approx([0.4, 0.3, 0.2, 0.15, 0.12])
    assert load_signals(npz[0]) == {}  # without the report folder: the job's own work folder, which has none


def test_signals_npz_is_compressed_deterministic_and_decimated(tmp_path: Path) -> None:
    n = 20001  # 20 s at 1 kHz
    t = np.arange(n) * 1e-3
    idx = decimation(n)
    assert len(idx) <= MAX_SAMPLES + 1 and idx[0] == 0 and idx[-1] == n - 1
    wave = {f"q_j{k}": np.sin(t * (k + 1)) for k in range(7)}
    full = {"ee_dist": np.exp(-t)}
    a = signals_bytes(t, idx, {k: v[idx] for k, v in wave.items()}, full)
    assert a == signals_bytes(t, idx, {k: v[idx] for k, v in wave.items()}, full)  # same signals, same bytes
    path = tmp_path / SIGNALS_FILE
    path.write_bytes(a)
    with np.load(path) as z:  # a plain .npz
        assert sorted(z.files)[:3] == ["full", "idx", "names"]
    s = read_signals(path)
    assert s.full()["ee_dist"] == pytest.approx(np.exp(-t), rel=1e-6)  # float32: 7 digits, every sample
    assert s.full()["t"].tolist() == t.tolist()  # float64 time
    assert s.decimated()["q_j3"] == pytest.approx(np.sin(t[idx] * 4), abs=1e-6)
    assert s.decimated()["ee_dist"] == pytest.approx(np.exp(-t[idx]), rel=1e-6)
    # 20 001 samples of one signal and 8 decimated ones: well inside the 100 KB a scenario may take
    assert len(a) < 100_000, len(a)


def test_stream_writes_summary_junit_and_pages_as_jobs_finish(tmp_path: Path) -> None:
    results = _results(tmp_path)
    stream = ReportStream(tmp_path, interval_s=0.0, slowdown=0.0)
    for k, r in enumerate(results, 1):
        stream.add(r)
        s = json.loads((tmp_path / "summary.json").read_text())
        assert s["counts"]["total"] == k
        assert len(ET.parse(tmp_path / "junit.xml").getroot().findall("testsuite/testcase")) == k
        assert (tmp_path / "scenarios" / f"{r['key']}.html").is_file()
    streamed = (tmp_path / "summary.json").read_bytes(), (tmp_path / "junit.xml").read_bytes()
    pages = {p.name: p.read_bytes() for p in (tmp_path / "scenarios").iterdir()}
    assert stream.pages == {f"scenarios/{name}" for name in pages}
    write_reports(tmp_path, results)  # the final rendering: the same files
    assert ((tmp_path / "summary.json").read_bytes(), (tmp_path / "junit.xml").read_bytes()) == streamed
    assert {p.name: p.read_bytes() for p in (tmp_path / "scenarios").iterdir()} == pages
    # given the stream's pages, the final rendering takes them as written (not rendered again from the signals)
    first = tmp_path / next(iter(sorted(stream.pages)))
    first.write_text("<p>as streamed</p>")
    write_reports(tmp_path, results, rendered=stream.pages)
    assert first.read_text() == "<p>as streamed</p>"
    write_reports(tmp_path, results)
    assert first.read_bytes() == pages[first.name]
    assert not list(tmp_path.glob("**/*.tmp*"))
    slow = ReportStream(tmp_path / "slow", interval_s=3600.0)
    (tmp_path / "slow").mkdir()
    slow.add(results[0])
    slow.add(results[1])  # within the interval: not written again until flush
    assert json.loads((tmp_path / "slow" / "summary.json").read_text())["counts"]["total"] == 1
    slow.flush()
    assert json.loads((tmp_path / "slow" / "summary.json").read_text())["counts"]["total"] == 2


def _shard(report: Path, results: list[dict[str, Any]]) -> None:
    (report / "jobs").mkdir(parents=True)
    for r in results:
        (report / "jobs" / f"{r['key']}.json").write_text(json.dumps(r))
    write_reports(report, results)


def test_report_merges_shards_and_reports_conflicting_keys(tmp_path: Path, capsys: Any) -> None:
    keys = {"0006sim": "a" * 16, "0006mujoco": "b" * 16, "0020mujoco": "c" * 16, "0030sim": "d" * 16}
    by_key = {keys[r["key"]]: {**r, "key": keys[r["key"]]} for r in _results(tmp_path / "run")}
    rs = [by_key[k] for k in sorted(by_key)]  # passed, undefined, failed, error
    one, two = tmp_path / "one", tmp_path / "two"
    _shard(one, [_with_npz(one, rs[0]), rs[2]])
    flipped = {**rs[0], "status": "failed", "reason": "other machine"}  # the same job, another verdict
    _shard(two, [rs[1], rs[2], flipped, rs[3]])
    out = tmp_path / "merged"
    assert main(["report", str(one), str(two), "-o", str(out)]) == 0
    cap = capsys.readouterr()
    assert f"job {'a' * 16}: kept {one}: passed; differs in {two}: failed" in cap.err
    assert cap.err.count("conflict") == 1  # rs[2], in both with one verdict, is a duplicate, not a conflict
    s = json.loads((out / "summary.json").read_text())
    assert s["counts"] == {"total": 4, "passed": 1, "failed": 1, "undefined": 1, "error": 1}
    assert json.loads((out / "sweep.json").read_text())["jobs"] == sorted(keys.values())
    assert (out / "work" / ("a" * 16) / SIGNALS_FILE).is_file()  # the evidence came along
    assert "<svg" in (out / "scenarios" / f"{'a' * 16}.html").read_text()
    first = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    again = tmp_path / "again"
    assert main(["report", str(one), str(two), "-o", str(again)]) == 0
    assert {p.relative_to(again): p.read_bytes() for p in sorted(again.rglob("*")) if p.is_file()} == first
    assert main(["report", str(out)]) == 0  # the merged folder is a report folder
    assert main(["report", str(one), str(two)]) == 2
    assert "merge them with -o OUT" in capsys.readouterr().err
    assert main(["report", str(one), str(two), "-o", str(two)]) == 2
    assert "is one of the folders to merge" in capsys.readouterr().err


def test_reports_are_deterministic_and_rerendered(tmp_path: Path) -> None:
    results = _results(tmp_path)
    (tmp_path / "jobs").mkdir()
    for r in results:
        (tmp_path / "jobs" / f"{r['key']}.json").write_text(json.dumps(r))
    write_reports(tmp_path, list(reversed(results)))
    first = {
        n: (tmp_path / n).read_bytes() for n in ("junit.xml", "summary.json", "index.html", "scenarios/0020mujoco.html")
    }
    for n in first:
        (tmp_path / n).unlink()
    assert main(["report", str(tmp_path)]) == 0
    assert {n: (tmp_path / n).read_bytes() for n in first} == first


def test_report_of_a_folder_without_jobs_is_a_user_error(tmp_path: Path, capsys: Any) -> None:
    assert main(["report", str(tmp_path)]) == 2
    assert "not a report folder" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_signal_codec_is_lossless_bit_for_bit(dtype: type) -> None:
    rng = np.random.default_rng(7)
    special: np.ndarray = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-40, -3e38, 1.0], dtype=dtype)
    for a in (special, rng.normal(size=1001).astype(dtype), np.zeros(0, dtype=dtype)):
        back = decode(encode(a), dtype)
        assert back.dtype == dtype and back.tobytes() == a.tobytes()
