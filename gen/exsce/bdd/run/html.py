"""The HTML pages of a sweep: ``index.html`` (one small row per scenario, filters) and ``scenarios/<key>.html``.

``index.html`` is a summary table — status, feature:line, scenario (a link to its page), target, world, the
decisive clause with measured vs bound, the duration — with filters by status, feature and target (a few lines
of inline script; the URL's fragment, e.g. ``#status=failed&target=sim``, sets them). No plots: it stays small
for 10 000 rows. Each scenario's page holds the steps, every clause with its measured value and bound, the
events, the notes and the SVG plot (:mod:`exsce.bdd.run.plot`) of the signals its decisive clause names (else
those every clause names, else the first joint positions), drawn from its ``signals.npz``
(:mod:`exsce.bdd.run.evidence`). Self-contained (inline CSS, SVG and script, nothing fetched) and deterministic
(rows in a fixed order, no clock).
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from exsce.bdd.run.evidence import load_signals, plot_lists
from exsce.bdd.run.plot import svg_plot
from exsce.bdd.run.report_text import escape
from exsce.bdd.run.results import clause_text, counts, failed_clause, rel

#: the folder of the scenario pages, in the report folder
PAGES = "scenarios"
_SAFE_KEY = re.compile(r"[0-9A-Za-z_-]{1,64}")

_CSS = """
body{font-family:sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;width:100%}
th,td{border:1px solid #ccc;padding:3px 6px;vertical-align:top;text-align:left;font-size:13px}
th{background:#f0f0f0}
.passed{background:#e3f4e3}.failed{background:#fbe3e3}.undefined{background:#fff3cd}.error{background:#eadcf5}
.st{font-weight:bold;text-transform:uppercase}
form{margin:.5em 0}select{margin-right:1em}
svg text{font-size:10px;font-family:sans-serif}
pre{white-space:pre-wrap}
"""

# the filters: each select's value against the rows' class (status) / data-f (feature) / data-t (target);
# the fragment (#status=..&feature=..&target=..) sets them and follows them
_JS = """
(function(){
var q=function(i){return document.getElementById(i)},sel={status:q('fs'),feature:q('ff'),target:q('ft')};
var rows=q('rows').rows,shown=q('shown');
function apply(){
var s=sel.status.value,f=sel.feature.value,t=sel.target.value,n=0;
for(var i=0;i<rows.length;i++){var r=rows[i];
var ok=(!s||r.className==s)&&(!f||r.getAttribute('data-f')==f)&&(!t||r.getAttribute('data-t')==t);
if(r.hidden==ok)r.hidden=!ok;if(ok)n++;}
shown.textContent=n+' shown';
var h=[];for(var k in sel)if(sel[k].value)h.push(k+'='+encodeURIComponent(sel[k].value));
try{history.replaceState(null,'','#'+h.join('&'));}catch(e){}}
var p=new URLSearchParams(location.hash.slice(1));
for(var k in sel){var v=p.get(k);if(v!==null){sel[k].value=v;}
sel[k].addEventListener('change',apply);}
apply();
})();
"""


def page_name(result: Mapping[str, Any]) -> str:
    """The scenario page of a result, relative to the report folder: ``scenarios/<key>.html`` (a key that is not
    a plain name, or none, is replaced by a hash of it, or of the job)."""
    key = str(result.get("key") or "")
    if not _SAFE_KEY.fullmatch(key):
        import json

        seed = key or json.dumps(result.get("job") or {}, sort_keys=True, default=str)
        key = "x" + hashlib.sha256(seed.encode("utf-8", "surrogatepass")).hexdigest()[:16]
    return f"{PAGES}/{key}.html"


def decisive_text(r: Mapping[str, Any]) -> str:
    """What decided a non-passed result: its decisive clause (measured vs bound), else its reason."""
    status = str(r.get("status", "error"))
    if status == "passed":
        return ""
    clause = failed_clause(dict(r))
    if clause is not None and status != "error":
        return clause_text(clause)
    return str(r.get("reason", ""))


def _head(title: str) -> str:
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>'
        f"<style>{_CSS}</style></head><body>\n"
    )


def _options(label: str, ident: str, values: Sequence[tuple[str, str]]) -> str:
    opts = "".join(f'<option value="{escape(v)}">{escape(text)}</option>' for v, text in values)
    return f'<label>{label} <select id="{ident}"><option value="">all</option>{opts}</select></label>'


def render_html(results: Sequence[dict[str, Any]], report_dir: Path) -> str:
    """``index.html``: the summary table (one row per result, in the given order) with its filters."""
    c = counts(results)
    head = ", ".join(f"{c[s]} {s}" for s in ("passed", "failed", "undefined", "error"))
    features: dict[str, int] = {}
    targets: list[str] = []
    rows = []
    for r in results:
        job = r.get("job") or {}
        status = str(r.get("status", "error"))
        feature = rel(job.get("feature"), report_dir) or ""
        fi = features.setdefault(feature, len(features))
        target = str(job.get("target", ""))
        if target not in targets:
            targets.append(target)
        world = rel(job.get("world"), report_dir) or "(binding's)"
        rows.append(
            f'<tr class="{escape(status)}" data-f="{fi}" data-t="{escape(target)}">'
            f'<td class="st">{escape(status)}</td>'
            f"<td>{escape(feature)}:{int(job.get('line', 0))}</td>"
            f'<td><a href="{escape(page_name(r))}">{escape(str(job.get("scenario", "")))}</a></td>'
            f"<td>{escape(target)}</td><td>{escape(world)}</td>"
            f"<td>{escape(decisive_text(r))}</td>"
            f"<td>{float(r.get('duration_s') or 0):.1f} s</td></tr>"
        )
    filters = (
        "<form>"
        + _options("status", "fs", [(s, s) for s in ("passed", "failed", "undefined", "error")])
        + _options("feature", "ff", [(str(i), f) for f, i in features.items()])
        + _options("target", "ft", [(t, t) for t in targets])
        + '<output id="shown"></output></form>\n'
    )
    return (
        _head("exsce-bdd run")
        + f"<h1>Scenarios</h1><p>{c['total']} jobs: {escape(head)}</p>\n"
        + filters
        + "<table><thead><tr><th>status</th><th>feature</th><th>scenario</th><th>target</th><th>world</th>"
        '<th>clause (measured vs bound)</th><th>time</th></tr></thead><tbody id="rows">\n'
        + "\n".join(rows)
        + f"\n</tbody></table>\n<script>{_JS}</script></body></html>\n"
    )


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return escape(f"{v:.6g}")
    return escape(str(v))


def margin_text(fields: Mapping[str, Any]) -> str:
    """``+0.25 (0.005 m)``: a clause's or a scenario's normalised margin and its margin in its unit ("" for none;
    a discrete clause: the sign only)."""
    norm = fields.get("margin_norm")
    if not isinstance(norm, (int, float)) or isinstance(norm, bool):
        return ""
    unit = fields.get("margin_unit")
    value = fields.get("margin")
    extra = f" ({value:.4g} {unit})" if unit and isinstance(value, (int, float)) else ""
    return f"{norm:+.3g}{extra}"


def render_scenario(r: Mapping[str, Any], report_dir: Path) -> str:
    """The page of one result: what ran, its verdict, clauses, steps, events, notes and its signals' plot."""
    job = r.get("job") or {}
    status = str(r.get("status", "error"))
    record = r.get("record") or {}
    clause = failed_clause(dict(r)) if status != "passed" else None
    signals = plot_lists(load_signals(r, report_dir))
    plot = svg_plot({**record, "signals": signals}, clause) if signals else ""
    feature = rel(job.get("feature"), report_dir) or ""
    world = rel(job.get("world"), report_dir) or "(binding's)"
    facts = [
        ("status", status),
        ("feature", f"{feature}:{int(job.get('line', 0))}"),
        ("target", str(job.get("target", ""))),
        ("world", world),
        ("decisive", decisive_text(r)),
        ("margin", margin_text(record)),
        ("time", f"{float(r.get('duration_s') or 0):.1f} s"),
        ("key", str(r.get("key") or "")),
    ]
    out = [
        _head(f"{job.get('scenario', '')} [{job.get('target', '')}]"),
        '<p><a href="../index.html">all scenarios</a></p>',
        f'<h1 class="{escape(status)}">{escape(str(job.get("scenario", "")))}</h1>',
        "<table>" + "".join(f"<tr><th>{k}</th><td>{escape(v)}</td></tr>" for k, v in facts) + "</table>",
    ]
    if plot:
        out.append(f"<h2>Signals (events dashed)</h2>\n{plot}")
    clauses = [c for c in record.get("clauses") or [] if isinstance(c, dict)]
    if clauses:
        out.append(
            "<h2>Clauses</h2><table><tr><th>hook</th><th>status</th><th>message</th><th>measured</th>"
            "<th>bound</th><th>margin</th><th>window (s)</th></tr>"
            + "".join(
                f'<tr class="{escape(str(c.get("status", "")))}"><td>{_cell(c.get("hook"))}</td>'
                f"<td>{_cell(c.get('status'))}</td><td>{_cell(c.get('message'))}</td>"
                f"<td>{_cell(c.get('measured'))}</td><td>{_cell(c.get('bound'))}</td>"
                f"<td>{escape(margin_text(c))}</td><td>{_cell(_window(c.get('window')))}</td></tr>"
                for c in clauses
            )
            + "</table>"
        )
    steps = r.get("steps") or []
    if steps:
        out.append(
            "<h2>Steps</h2><ul>"
            + "".join(
                f'<li class="{escape(str(s.get("status", "")))}">{escape(str(s.get("keyword", "")))} '
                f"{escape(str(s.get('text', '')))} — {escape(str(s.get('status', '')))}"
                + (f": {escape(str(s['message']))}" if s.get("message") else "")
                + "</li>"
                for s in steps
            )
            + "</ul>"
        )
    events = record.get("events") or {}
    if events:
        out.append(
            "<h2>Events</h2><table>"
            + "".join(
                f"<tr><td>{escape(str(k))}</td><td>{_cell(v)}</td></tr>"
                for k, v in sorted(events.items(), key=lambda kv: (_num(kv[1]), str(kv[0])))
            )
            + "</table>"
        )
    if status == "error" and r.get("reason"):
        out.append(f"<h2>Reason</h2><pre>{escape(str(r['reason']))}</pre>")
    notes = record.get("notes") or []
    if notes:
        out.append("<h2>Notes</h2><ul>" + "".join(f"<li>{escape(str(n))}</li>" for n in notes) + "</ul>")
    return "\n".join(out) + "\n</body></html>\n"


def _num(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else float("inf")


def _window(w: Any) -> str | None:
    if isinstance(w, list | tuple) and len(w) == 2 and all(isinstance(x, int | float) for x in w):
        return f"{float(w[0]):.3f} to {float(w[1]):.3f}"
    return None
