"""``index.html`` of a sweep: one row per scenario × target × world, with an inline SVG plot per row.

Self-contained (inline CSS and SVG, no scripts) and deterministic (numbers written with fixed
precision, rows in a fixed order). The plot shows the signals the decisive clause names (else
those every clause names, else the first joint positions) against time, the clause's window
shaded, and a dashed vertical line at every event time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from exsce.bdd.run.report import clause_text, counts, failed_clause, rel
from exsce.bdd.run.report_text import escape

W, H = 520, 180
PAD_L, PAD_R, PAD_T, PAD_B = 52, 110, 12, 26
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
MAX_LINES = 8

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


def _f(x: float) -> str:
    return f"{x:.1f}"


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    return float(v) if math.isfinite(v) else None


def plot_signals(record: dict[str, Any], clause: dict[str, Any] | None) -> list[str]:
    """The names of the signals to plot for a row (present in the record, at most :data:`MAX_LINES`)."""
    signals = record.get("signals") or {}
    have = [k for k in signals if k != "t" and isinstance(signals[k], list)]
    wanted: list[str] = []
    if clause is not None:
        wanted = [s for s in clause.get("signals") or [] if s in have]
    if not wanted:
        for c in record.get("clauses") or []:
            wanted += [s for s in (c.get("signals") or []) if s in have and s not in wanted]
    if not wanted:
        wanted = sorted(k for k in have if k.startswith("q_"))[:4] or sorted(have)[:4]
    return wanted[:MAX_LINES]


def svg_plot(record: dict[str, Any], clause: dict[str, Any] | None) -> str:
    """An inline SVG of the row's signals over time with the event times marked ("" without signals)."""
    signals = record.get("signals") or {}
    t = [_num(x) for x in signals.get("t") or []]
    names = plot_signals(record, clause)
    if not t or not names or any(x is None for x in t):
        return ""
    ts = [x for x in t if x is not None]
    events = {str(k): _num(v) for k, v in (record.get("events") or {}).items()}
    window = clause.get("window") if clause else None
    t0, t1 = min(ts), max(ts)
    ev_times = [v for v in events.values() if v is not None]
    t0, t1 = min([t0, *ev_times]), max([t1, *ev_times])
    if t1 <= t0:
        t1 = t0 + 1.0
    ys = [y for n in names for y in (_num(v) for v in signals[n]) if y is not None]
    if not ys:
        return ""
    y0, y1 = min(ys), max(ys)
    bound = _num(clause.get("bound")) if clause else None
    if bound is not None and len(names) == 1:
        y0, y1 = min(y0, bound), max(y1, bound)
    if y1 - y0 < 1e-12:
        y0, y1 = y0 - 0.5, y1 + 0.5
    pw, ph = W - PAD_L - PAD_R, H - PAD_T - PAD_B

    def sx(x: float) -> float:
        return PAD_L + (x - t0) / (t1 - t0) * pw

    def sy(y: float) -> float:
        return PAD_T + (y1 - y) / (y1 - y0) * ph

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}">']
    out.append(f'<rect x="{PAD_L}" y="{PAD_T}" width="{pw}" height="{ph}" fill="#fff" stroke="#999"/>')
    if isinstance(window, list) and len(window) == 2 and all(_num(w) is not None for w in window):
        a, b = sorted(float(w) for w in window)
        a, b = max(a, t0), min(b, t1)
        if b >= a:
            out.append(
                f'<rect class="window" x="{_f(sx(a))}" y="{PAD_T}" width="{_f(max(sx(b) - sx(a), 1.0))}" '
                f'height="{ph}" fill="#fde9a8" opacity="0.5"/>'
            )
    if bound is not None and len(names) == 1 and y0 <= bound <= y1:
        out.append(
            f'<line class="bound" x1="{PAD_L}" x2="{PAD_L + pw}" y1="{_f(sy(bound))}" y2="{_f(sy(bound))}" '
            'stroke="#d62728" stroke-dasharray="2,2"/>'
        )
    for k, name in enumerate(names):
        pts = [
            f"{_f(sx(x))},{_f(sy(y))}"
            for x, y in zip(ts, (_num(v) for v in signals[name]), strict=False)
            if y is not None
        ]
        colour = COLOURS[k % len(COLOURS)]
        out.append(
            f'<polyline class="signal" fill="none" stroke="{colour}" stroke-width="1.2" points="{" ".join(pts)}">'
        )
        out.append(f"<title>{escape(name)}</title></polyline>")
        out.append(f'<text x="{PAD_L + pw + 6}" y="{PAD_T + 10 + 12 * k}" fill="{colour}">{escape(name)}</text>')
    for j, (name, v) in enumerate(sorted(events.items(), key=lambda kv: (kv[1] if kv[1] is not None else 0, kv[0]))):
        if v is None:
            continue
        x = _f(sx(v))
        out.append(
            f'<line class="event" x1="{x}" x2="{x}" y1="{PAD_T}" y2="{PAD_T + ph}" stroke="#555" '
            f'stroke-dasharray="4,3"><title>{escape(name)} at {v:.3f} s</title></line>'
        )
        out.append(f'<text x="{x}" y="{PAD_T + 9 + 10 * (j % 3)}" fill="#555">{escape(_short(name))}</text>')
    out.append(f'<text x="{PAD_L}" y="{H - 8}">{t0:.2f} s</text>')
    out.append(f'<text x="{PAD_L + pw}" y="{H - 8}" text-anchor="end">{t1:.2f} s</text>')
    out.append(f'<text x="{PAD_L - 4}" y="{PAD_T + 8}" text-anchor="end">{y1:.3g}</text>')
    out.append(f'<text x="{PAD_L - 4}" y="{PAD_T + ph}" text-anchor="end">{y0:.3g}</text>')
    out.append("</svg>")
    return "\n".join(out)


def _short(event: str) -> str:
    return event.rsplit("#", 1)[-1].rsplit("/", 1)[-1]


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
