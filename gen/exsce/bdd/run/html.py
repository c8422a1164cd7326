"""``index.html`` of a sweep: one row per scenario × target × world, with an inline SVG plot per row.

Self-contained (inline CSS and SVG, no scripts) and deterministic (rows in a fixed order). The plot
(:mod:`exsce.bdd.run.plot`) shows the signals the decisive clause names (else those every clause
names, else the first joint positions) against time, one axis per unit, the clause's window shaded,
its bound as lines and a dashed vertical line at every event time.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from exsce.bdd.run.plot import svg_plot
from exsce.bdd.run.report_text import escape
from exsce.bdd.run.results import clause_text, counts, failed_clause, rel

_CSS = """
body{font-family:sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;width:100%}
th,td{border:1px solid #ccc;padding:4px 6px;vertical-align:top;text-align:left;font-size:13px}
th{background:#f0f0f0}
.passed{background:#e3f4e3}.failed{background:#fbe3e3}.undefined{background:#fff3cd}.error{background:#eadcf5}
.st{font-weight:bold;text-transform:uppercase}
details{font-size:12px}
svg text{font-size:10px;font-family:sans-serif}
"""


def _steps_html(steps: Sequence[dict[str, Any]]) -> str:
    if not steps:
        return ""
    items = "".join(
        f'<li class="{escape(str(s.get("status", "")))}">{escape(str(s.get("keyword", "")))} '
        f"{escape(str(s.get('text', '')))} — {escape(str(s.get('status', '')))}"
        + (f": {escape(str(s['message']))}" if s.get("message") else "")
        + "</li>"
        for s in steps
    )
    return f"<details><summary>steps</summary><ul>{items}</ul></details>"


def render_html(results: Sequence[dict[str, Any]], report_dir: Path) -> str:
    """The page text."""
    c = counts(results)
    head = ", ".join(f"{c[s]} {s}" for s in ("passed", "failed", "undefined", "error"))
    rows = []
    for r in results:
        job = r.get("job") or {}
        status = str(r.get("status", "error"))
        record = r.get("record") or {}
        clause = failed_clause(r) if status != "passed" else None
        if status == "passed":
            decisive = ""
        elif clause is not None and status != "error":
            decisive = clause_text(clause)
        else:
            decisive = str(r.get("reason", ""))
        feature = rel(job.get("feature"), report_dir) or ""
        world = rel(job.get("world"), report_dir) or "(binding's)"
        rows.append(
            f'<tr class="{escape(status)}">'
            f"<td>{escape(feature)}:{int(job.get('line', 0))}</td>"
            f"<td>{escape(str(job.get('scenario', '')))}{_steps_html(r.get('steps') or [])}</td>"
            f"<td>{escape(str(job.get('target', '')))}</td>"
            f"<td>{escape(world)}</td>"
            f'<td class="st">{escape(status)}</td>'
            f'<td class="clause">{escape(decisive)}</td>'
            f"<td>{svg_plot(record, clause)}</td>"
            f"<td>{float(r.get('duration_s') or 0):.1f} s</td>"
            "</tr>"
        )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>exsce-bdd run</title>'
        f"<style>{_CSS}</style></head><body>\n"
        f"<h1>Scenarios</h1><p>{c['total']} jobs: {escape(head)}</p>\n"
        "<table><thead><tr><th>feature</th><th>scenario</th><th>target</th><th>world</th><th>status</th>"
        "<th>clause (measured vs bound)</th><th>signals (events dashed)</th><th>time</th></tr></thead><tbody>\n"
        + "\n".join(rows)
        + "\n</tbody></table></body></html>\n"
    )
