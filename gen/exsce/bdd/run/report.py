"""The reports of a sweep, from its JobResults: ``junit.xml``, ``summary.json`` and ``index.html``.

Rows are sorted by feature, line, target and world, paths are written relative to the report
folder, and nothing depends on the clock, so the same results render the same files.
``exsce-bdd report REPORT_DIR`` renders them again from ``REPORT_DIR/jobs/*.json`` (the jobs of
the last sweep, listed in ``sweep.json``, when it exists).
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from exsce.bdd.run.html import render_html
from exsce.bdd.run.report_text import printable
from exsce.bdd.run.results import clause_text, counts, failed_clause, rel, sort_key
from exsce.errors import UsageError

#: A job's key (:meth:`exsce.bdd.run.jobs.Job.key`), the name of its result file and work folder.
JOB_KEY = re.compile(r"[0-9a-f]{16}")


def load_results(report_dir: Path) -> list[dict[str, Any]]:
    """The JobResults of the report folder (those of ``sweep.json`` when present), sorted."""
    from exsce.bdd.run.executor import read_result

    jobs = report_dir / "jobs"
    if not jobs.is_dir():
        raise UsageError(f"{report_dir}: not a report folder (no jobs/ folder)")
    listed = report_dir / "sweep.json"
    if listed.is_file():
        try:
            keys = json.loads(listed.read_text(encoding="utf-8"))["jobs"]
            if not isinstance(keys, list) or not all(isinstance(k, str) and JOB_KEY.fullmatch(k) for k in keys):
                raise ValueError
        except (ValueError, KeyError, TypeError):
            raise UsageError(f'{listed}: not a sweep list (expected {{"jobs": [keys]}}, 16 hex digits each)') from None
        paths = [jobs / f"{k}.json" for k in keys]
    else:
        paths = sorted(jobs.glob("*.json"))
    results = [r for r in (read_result(p) for p in paths) if r is not None]
    return sorted(results, key=sort_key)


def scenario_title(job: dict[str, Any], report_dir: Path) -> str:
    world = job.get("world")
    w = f", {Path(world).name}" if world else ""
    return f"{job.get('scenario', '?')} [{job.get('target', '?')}{w}]"


def junit_xml(results: Sequence[dict[str, Any]], report_dir: Path) -> str:
    """JUnit XML: one testsuite per feature file, one testcase per job.

    failed → ``<failure type="failed">``, undefined → ``<failure type="undefined">``, error → ``<error>``;
    the message is the decisive clause with its measured value and bound (or the job's reason).
    """
    c = counts(results)
    root = ET.Element(
        "testsuites",
        name="exsce-bdd run",
        tests=str(c["total"]),
        failures=str(c["failed"] + c["undefined"]),
        errors=str(c["error"]),
        time=f"{sum(float(r.get('duration_s') or 0) for r in results):.3f}",
    )
    by_feature: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        by_feature.setdefault(str((r.get("job") or {}).get("feature", "")), []).append(r)
    for feature, rs in by_feature.items():
        fc = counts(rs)
        suite = ET.SubElement(
            root,
            "testsuite",
            name=rel(feature, report_dir) or "?",
            tests=str(fc["total"]),
            failures=str(fc["failed"] + fc["undefined"]),
            errors=str(fc["error"]),
            skipped="0",
            time=f"{sum(float(r.get('duration_s') or 0) for r in rs):.3f}",
        )
        for r in rs:
            job = r.get("job") or {}
            case = ET.SubElement(
                suite,
                "testcase",
                classname=f"{Path(feature).stem}.{job.get('target', '?')}",
                name=scenario_title(job, report_dir),
                file=rel(feature, report_dir) or "",
                line=str(job.get("line", 0)),
                time=f"{float(r.get('duration_s') or 0):.3f}",
            )
            status = r.get("status", "error")
            if status == "passed":
                continue
            clause = failed_clause(r)
            message = clause_text(clause) if clause is not None and status != "error" else str(r.get("reason", ""))
            body = "\n".join(
                f"{s.get('keyword', '')} {s.get('text', '')} ... {s.get('status', '')}"
                + (f": {s['message']}" if s.get("message") else "")
                for s in r.get("steps") or []
            )
            if status == "error":
                ET.SubElement(case, "error", message=message, type="error").text = body or message
            else:
                ET.SubElement(case, "failure", message=message, type=status).text = body or message
    for el in root.iter():  # characters XML 1.0 cannot carry are shown as escapes
        el.attrib = {k: printable(v) for k, v in el.attrib.items()}
        el.text = printable(el.text) if el.text else el.text
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def summary(results: Sequence[dict[str, Any]], report_dir: Path) -> dict[str, Any]:
    """Counts and, per job, its key, place, status, reason and duration."""
    from exsce.bdd.run.jobs import Job

    jobs = []
    for r in results:
        job = r.get("job") or {}
        key = str(r.get("key") or "")
        if not key:
            try:
                key = Job.from_json(job).key()
            except (OSError, TypeError):
                key = ""
        clause = failed_clause(r)
        jobs.append(
            {
                "key": key,
                "feature": rel(job.get("feature"), report_dir),
                "line": job.get("line"),
                "scenario": job.get("scenario"),
                "target": job.get("target"),
                "world": rel(job.get("world"), report_dir),
                "status": r.get("status"),
                "reason": r.get("reason", ""),
                "clause": clause,
                "duration_s": r.get("duration_s"),
            }
        )
    return {"counts": counts(results), "jobs": jobs}


def write_reports(report_dir: Path, results: Iterable[dict[str, Any]]) -> list[Path]:
    """Write junit.xml, summary.json and index.html into ``report_dir``; returns their paths."""
    from exsce.output import write_tree

    rs = sorted(results, key=sort_key)
    files = {
        "junit.xml": junit_xml(rs, report_dir),
        "summary.json": json.dumps(summary(rs, report_dir), indent=1, sort_keys=True) + "\n",
        "index.html": render_html(rs, report_dir),
    }
    write_tree(report_dir, files, prune=())
    return [report_dir / rel for rel in files]
