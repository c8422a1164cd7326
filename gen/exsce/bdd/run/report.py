"""The reports of a sweep, from its JobResults: ``junit.xml``, ``summary.json``, ``index.html`` and a page per
scenario (``scenarios/<key>.html``).

Rows are sorted by feature, line, target and world, paths are written relative to the report
folder, and nothing depends on the clock, so the same results render the same files.
``exsce-bdd report REPORT_DIR`` renders them again from ``REPORT_DIR/jobs/*.json`` (the jobs of
the last sweep, listed in ``sweep.json``, when it exists); ``exsce-bdd report DIR1 DIR2 … -o OUT``
merges the shards of a sweep (:func:`merge_reports`). While a sweep runs, :class:`ReportStream` keeps
``summary.json`` and ``junit.xml`` up to date as jobs finish, and writes each finished scenario's page.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Collection, Iterable, Sequence
from pathlib import Path
from typing import Any

from exsce.bdd.run.html import PAGES, page_name, render_html, render_scenario
from exsce.bdd.run.report_text import printable
from exsce.bdd.run.results import clause_text, counts, failed_clause, rel, sort_key, verdict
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
            margin_properties(case, r)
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


#: the scenario margin's fields in a JobResult's record (:func:`exsce.bdd.run.margins.scenario_margin`)
MARGIN_FIELDS = ("margin", "margin_norm", "margin_unit", "margin_clause")


def _number(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def margin_properties(case: ET.Element, result: dict[str, Any]) -> None:
    """A testcase's ``<properties>``: the scenario's margin (``margin``, ``margin_norm``, ``margin_unit``, the
    deciding clause's hook as ``margin_clause``) and each clause's normalised margin (``margin.<k>.<hook>``)."""
    record = result.get("record") or {}
    clauses = [c for c in record.get("clauses") or [] if isinstance(c, dict)]
    props: list[tuple[str, str]] = []
    if record.get("margin_norm") is not None:
        k = record.get("margin_clause")
        hook = clauses[k].get("hook") if isinstance(k, int) and 0 <= k < len(clauses) else None
        props += [("margin", _number(record.get("margin"))), ("margin_norm", _number(record["margin_norm"]))]
        props += [("margin_unit", str(record.get("margin_unit") or "")), ("margin_clause", str(hook or ""))]
    for k, c in enumerate(clauses):
        if c.get("margin_norm") is not None:
            props.append((f"margin.{k}.{c.get('hook', '?')}", _number(c["margin_norm"])))
    if props:
        el = ET.SubElement(case, "properties")
        for name, value in props:
            ET.SubElement(el, "property", name=name, value=value)


def summary(results: Sequence[dict[str, Any]], report_dir: Path) -> dict[str, Any]:
    """Counts and, per job, its key, place, status, reason, duration and page (``scenarios/<key>.html``)."""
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
                **{f: (r.get("record") or {}).get(f) for f in MARGIN_FIELDS},
                "duration_s": r.get("duration_s"),
                "page": page_name(r),
            }
        )
    return {"counts": counts(results), "jobs": jobs}


def _summary_text(rs: Sequence[dict[str, Any]], report_dir: Path) -> str:
    return json.dumps(summary(rs, report_dir), indent=1, sort_keys=True) + "\n"


def write_reports(report_dir: Path, results: Iterable[dict[str, Any]], rendered: Collection[str] = ()) -> list[Path]:
    """Write junit.xml, summary.json, index.html and every scenario page into ``report_dir``; returns the paths
    of the first three (scenario pages of an earlier rendering that no result has any more are removed).
    ``rendered``: page names already written for these very results (:class:`ReportStream`), taken as they are
    instead of rendered again from their signals."""
    from exsce.output import write_tree

    def page(r: dict[str, Any]) -> str:
        name = page_name(r)
        if name in rendered:
            with contextlib.suppress(OSError):
                return (report_dir / name).read_text(encoding="utf-8")
        return render_scenario(r, report_dir)

    rs = sorted(results, key=sort_key)
    files = {
        "junit.xml": junit_xml(rs, report_dir),
        "summary.json": _summary_text(rs, report_dir),
        "index.html": render_html(rs, report_dir),
    }
    pages = {page_name(r): page(r) for r in rs}
    write_tree(report_dir, {**files, **pages}, prune=(PAGES,))
    return [report_dir / rel for rel in files]


class ReportStream:
    """The reports of a running sweep, kept up to date as its jobs finish (:meth:`add`, the executor's per-result
    callback): the job's scenario page at once; ``summary.json`` and ``junit.xml`` of the results so far, each
    replaced atomically (temporary file and rename), at most every ``interval_s`` seconds, or ``slowdown`` times as
    long as the last write took (and at :meth:`flush`), so a sweep of 10 000 jobs does not rewrite them 10 000
    times. ``index.html`` is written at the end (:func:`write_reports`, given :attr:`pages` so that it reuses the
    pages written here)."""

    def __init__(self, report_dir: Path, interval_s: float = 2.0, slowdown: float = 10.0) -> None:
        self.report_dir = report_dir
        self.interval_s = interval_s
        self.slowdown = slowdown
        self.results: dict[str, dict[str, Any]] = {}
        #: the scenario pages written so far (for write_reports: not rendered twice)
        self.pages: set[str] = set()
        self._last = -math.inf
        self._dirty = False
        self.warned = False

    def add(self, result: dict[str, Any]) -> None:
        """Take a finished job's result; a report that cannot be written is a warning, never the sweep's end."""
        from exsce.output import inside, replace_file

        key = str(result.get("key") or page_name(result))
        self.results[key] = result
        self._dirty = True
        try:
            (self.report_dir / PAGES).mkdir(exist_ok=True)
            page = inside(self.report_dir, page_name(result))  # never through a link out of the report folder
            self.pages.discard(page_name(result))
            replace_file(page, render_scenario(result, self.report_dir))
            self.pages.add(page_name(result))
            if time.monotonic() - self._last >= self.interval_s:
                self.flush()
        except Exception as exc:  # the evidence of a running sweep: the final reports are written again
            if not self.warned:
                print(f"exsce-bdd run: cannot update the reports: {type(exc).__name__}: {exc}", file=sys.stderr)
                self.warned = True

    def flush(self) -> None:
        """Write summary.json and junit.xml of the results so far (when any arrived since the last write)."""
        from exsce.output import inside, replace_file

        if not self._dirty:
            return
        t0 = time.monotonic()
        rs = sorted(self.results.values(), key=sort_key)
        replace_file(inside(self.report_dir, "summary.json"), _summary_text(rs, self.report_dir))
        replace_file(inside(self.report_dir, "junit.xml"), junit_xml(rs, self.report_dir))
        now = time.monotonic()
        # the next write waits the interval, or ``slowdown`` times this one's duration (large sweeps: the executor's
        # loop spends at most 1 / slowdown of its time on these files)
        self._last = now + max(0.0, self.slowdown * (now - t0) - self.interval_s)
        self._dirty = False


def _verdict(r: dict[str, Any]) -> str:
    return json.dumps(verdict(r), sort_keys=True, default=str)


def merge_reports(dirs: Sequence[Path], out: Path) -> tuple[list[dict[str, Any]], list[str]]:
    """Merge the report folders of a sweep's shards (e.g. one per machine) into ``out``.

    Every folder's results (those of its ``sweep.json``, else all) are read; a job key found in several is kept
    once: the first folder's result, in the order given. When the others disagree on the verdict (status, reason,
    a clause's outcome), that is a conflict: returned as one line per key, naming the folders and statuses (the
    first folder's result is still the one kept). ``out`` gets ``jobs/<key>.json``, ``work/<key>/signals.npz``,
    ``sweep.json`` (every key) and the reports; returns the merged results (sorted) and the conflicts.
    """
    from exsce.bdd.run.evidence import SIGNALS_FILE, signals_path
    from exsce.output import OutputTree

    out_r = out.resolve()
    if any(d.resolve() == out_r for d in dirs):
        raise UsageError(f"-o {out}: is one of the folders to merge (write the merged report to a new folder)")
    kept: dict[str, tuple[Path, dict[str, Any]]] = {}
    others: dict[str, list[tuple[Path, dict[str, Any]]]] = {}
    for d in dirs:
        for r in load_results(d):
            key = str(r.get("key") or "")
            if not JOB_KEY.fullmatch(key):
                raise UsageError(f"{d}: a result without a job key (16 hex digits): {key!r}")
            if key in kept:
                others.setdefault(key, []).append((d, r))
            else:
                kept[key] = (d, r)
    conflicts = []
    for key in sorted(others):
        d0, r0 = kept[key]
        bad = [(d, r) for d, r in others[key] if _verdict(r) != _verdict(r0)]
        if bad:
            got = "; ".join(f"{d}: {r.get('status')}" for d, r in bad)
            conflicts.append(f"job {key}: kept {d0}: {r0.get('status')}; differs in {got}")
    with OutputTree(out, prune=("jobs", "work")) as tree:  # staged file by file: one signals file in memory
        for key, (d, r) in kept.items():
            tree.add(f"jobs/{key}.json", json.dumps(r, indent=1, sort_keys=True) + "\n")
            src = signals_path(r, d)  # only the shard's own work/<key>/ (never a path the result names elsewhere)
            if src is not None and src.parent == d / "work" / key and src.is_file():
                tree.add(f"work/{key}/{SIGNALS_FILE}", src.read_bytes())
        tree.add("sweep.json", json.dumps({"jobs": sorted(kept)}, indent=1) + "\n")
    results = sorted((r for _, r in kept.values()), key=sort_key)
    write_reports(out, results)
    return results, conflicts
