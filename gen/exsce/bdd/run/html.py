"""The HTML pages of a sweep: ``index.html`` (one small row per scenario, filters) and ``scenarios/<key>.html``.

``index.html`` is a summary table — status, feature:line, scenario (a link to its page), target, world, the
decisive clause with measured vs bound, the margin (``margin_norm``), the duration — with filters by status,
feature, target and text, and a sort by any column (its header). The rows are one compact JSON block
(:func:`index_data`, escaped by :func:`script_json`), drawn by a few lines of inline script a screenful at a time
(:data:`PAGE_ROWS`, then "show more" / "show all"), filtered, counted and sorted on the data; the URL's fragment,
e.g. ``#status=failed&target=sim&sort=margin``, sets the filters and the sort and follows them. No plots: it
stays small and quick for 10 000 rows. Each scenario's page holds the steps, every clause with its measured value
and bound, the events, the notes and the SVG plot (:mod:`exsce.bdd.run.plot`) of the signals its decisive clause
names (else those every clause names, else the first joint positions), drawn from its ``signals.npz``
(:mod:`exsce.bdd.run.evidence`). Self-contained (inline CSS, SVG and script, nothing fetched) and deterministic
(rows in a fixed order, no clock).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeGuard

from exsce.bdd.run.evidence import load_signals, plot_lists
from exsce.bdd.run.plot import svg_plot
from exsce.bdd.run.report_text import escape, printable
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
form{margin:.5em 0}select,input{margin-right:1em}
svg text{font-size:10px;font-family:sans-serif}
pre{white-space:pre-wrap}
#index{table-layout:fixed;min-width:760px}#index td{overflow-wrap:anywhere}
#index th[data-k]{cursor:pointer;user-select:none}
#index .num{text-align:right;white-space:nowrap}
"""

# the index's rows, drawn from the page's JSON (DATA_ID): the matching rows, in the chosen order, PAGE_ROWS at a
# time ("show more", "show all"); the filters (status, feature, target, a text search) and the sort (a column's
# header: ascending, descending, the report's order) are set by the URL's fragment
# (#status=..&feature=..&target=..&q=..&sort=[-]column) and written back to it. A row of the data:
# [status, feature, line, scenario, page key, target, world, decisive text, margin_norm, margin, duration]
# (status, feature, target and world as indices into their lists; the margins as text, or null: margin_norm
# signed, e.g. "+0.25", the margin with its unit, "0.005 m", shown as the margin cell's tooltip).
_JS = """
(function(){
var q=function(i){return document.getElementById(i)};
var D=JSON.parse(q('data').textContent),R=D.rows,S=D.statuses,F=D.features,T=D.targets,W=D.worlds,PAGE=D.page;
var sel={status:q('fs'),feature:q('ff'),target:q('ft')},find=q('fq'),body=q('rows'),shown=q('shown');
var more=q('more'),all=q('all'),heads=document.querySelectorAll('#index th[data-k]');
var sort='',desc=false,order=null,match=[],drawn=0,hay=null;
function num(s){var x=s===null?NaN:Number(s);return x===x?x:s==='+inf'?Infinity:s==='-inf'?-Infinity:NaN;}
var M=R.map(function(r){return num(r[8]);});
function cv(a,b){return a<b?-1:a>b?1:0;}
var by={status:function(a,b){return cv(S[R[a][0]],S[R[b][0]]);},
feature:function(a,b){return cv(F[R[a][1]],F[R[b][1]])||R[a][2]-R[b][2];},
scenario:function(a,b){return cv(R[a][3],R[b][3]);},target:function(a,b){return cv(T[R[a][5]],T[R[b][5]]);},
world:function(a,b){return cv(W[R[a][6]],W[R[b][6]]);},clause:function(a,b){return cv(R[a][7],R[b][7]);},
time:function(a,b){return (R[a][10]||0)-(R[b][10]||0);}};
function sorted(){
if(order)return order;
order=R.map(function(r,i){return i;});
if(sort==='margin'){order.sort(function(a,b){var x=M[a],y=M[b],u=x!==x,v=y!==y;
return u||v?(u-v)||a-b:(desc?y-x:x-y)||a-b;});}
else if(by[sort]){var c=by[sort];order.sort(function(a,b){return (desc?c(b,a):c(a,b))||a-b;});}
return order;}
function text(i){if(!hay)hay=R.map(function(r){
return [S[r[0]],F[r[1]]+':'+r[2],r[3],T[r[5]],W[r[6]],r[7]].join('\\n').toLowerCase();});return hay[i];}
function td(tr,t,c){var e=document.createElement('td');e.textContent=t;if(c)e.className=c;tr.appendChild(e);return e;}
function row(i){var r=R[i],tr=document.createElement('tr');tr.className=S[r[0]];tr.setAttribute('data-i',i);
td(tr,S[r[0]],'st');td(tr,F[r[1]]+':'+r[2]);
var a=document.createElement('a');a.setAttribute('href','scenarios/'+r[4]+'.html');a.textContent=r[3];
td(tr,'').appendChild(a);td(tr,T[r[5]]);td(tr,W[r[6]]);td(tr,r[7]);
var m=td(tr,r[8]===null?'':r[8],'num');if(r[9]!==null)m.title='margin '+r[9];
td(tr,r[10]===null?'':r[10].toFixed(1)+' s','num');return tr;}
function draw(n){n=Math.min(n,match.length);var f=document.createDocumentFragment();
for(var k=drawn;k<n;k++)f.appendChild(row(match[k]));body.appendChild(f);drawn=n;
var left=match.length-drawn;more.hidden=all.hidden=!left;
more.textContent='show '+Math.min(PAGE,left)+' more';all.textContent='show all '+match.length;}
function apply(){
var s=sel.status.value,f=sel.feature.value,t=sel.target.value,w=find.value.toLowerCase(),o=sorted(),c={};
match=[];for(var k=0;k<o.length;k++){var i=o[k],r=R[i];
if((!s||S[r[0]]===s)&&(!f||String(r[1])===f)&&(!t||T[r[5]]===t)&&(!w||text(i).indexOf(w)>=0)){
match.push(i);c[r[0]]=(c[r[0]]||0)+1;}}
shown.textContent=match.length+' of '+R.length+' shown ('+S.map(function(x,j){return (c[j]||0)+' '+x;}).join(', ')+')';
for(var h=0;h<heads.length;h++){var e=heads[h],k2=e.getAttribute('data-k');
e.setAttribute('aria-sort',k2===sort?(desc?'descending':'ascending'):'none');
e.lastChild.textContent=k2===sort?(desc?' \\u25bc':' \\u25b2'):'';}
body.textContent='';drawn=0;draw(PAGE);
var p=[];for(var n in sel)if(sel[n].value)p.push(n+'='+encodeURIComponent(sel[n].value));
if(find.value)p.push('q='+encodeURIComponent(find.value));if(sort)p.push('sort='+(desc?'-':'')+sort);
try{history.replaceState(null,'',p.length?'#'+p.join('&'):location.pathname+location.search);}catch(e){}}
function fromHash(){var p=new URLSearchParams(location.hash.slice(1));
for(var n in sel){sel[n].value=p.get(n)||'';if(sel[n].selectedIndex<0)sel[n].value='';}
find.value=p.get('q')||'';var o=p.get('sort')||'',d=o.charAt(0)==='-',k=d?o.slice(1):o;
k=k==='margin'||by[k]?k:'';if(k!==sort||d!==desc){sort=k;desc=d&&!!k;order=null;}apply();}
for(var n in sel)sel[n].addEventListener('change',apply);
find.addEventListener('input',apply);find.form.addEventListener('submit',function(e){e.preventDefault();});
function sortBy(){var k=this.getAttribute('data-k');
if(k!==sort){sort=k;desc=false;}else if(!desc){desc=true;}else{sort='';desc=false;}order=null;apply();}
for(var h=0;h<heads.length;h++){heads[h].addEventListener('click',sortBy);
heads[h].addEventListener('keydown',function(e){
if(e.key==='Enter'||e.key===' '){e.preventDefault();sortBy.call(this);}});}
more.addEventListener('click',function(){draw(drawn+PAGE);});
all.addEventListener('click',function(){draw(match.length);});
window.addEventListener('hashchange',fromHash);
fromHash();
})();
"""

#: the id of index.html's JSON block (the rows), and how many rows it draws at a time
DATA_ID = "data"
PAGE_ROWS = 200

# the index's columns: header, sort key, width (fixed: the clause takes what is left, at least ~250 px of a
# 900 px window; the columns keep their widths as rows are drawn, filtered or sorted)
_COLUMNS = (
    ("status", "status", "88px"),
    ("feature", "feature", "12%"),
    ("scenario", "scenario", "14%"),
    ("target", "target", "90px"),
    ("world", "world", "10%"),
    ("clause (measured vs bound)", "clause", ""),
    ("margin", "margin", "64px"),
    ("time", "time", "56px"),
)


def page_name(result: Mapping[str, Any]) -> str:
    """The scenario page of a result, relative to the report folder: ``scenarios/<key>.html`` (a key that is not
    a plain name, or none, is replaced by a hash of it, or of the job)."""
    key = str(result.get("key") or "")
    if not _SAFE_KEY.fullmatch(key):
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


def script_json(value: Any) -> str:
    """``value`` as compact JSON to sit inside a ``<script>`` element: no ``<``, ``>`` or ``&`` (written as JSON
    escapes), so neither ``</script>`` nor ``<!--`` in a name can end or change the element; strings are
    :func:`~exsce.bdd.run.report_text.printable` already (no lone surrogates), non-finite numbers are refused."""
    text = json.dumps(value, ensure_ascii=False, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _is_number(v: Any) -> TypeGuard[float]:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _margins(record: Mapping[str, Any]) -> tuple[str | None, str | None]:
    """The record's ``margin_norm`` signed with 3 significant digits (``+0.25``; ``+inf``, ``-inf``, ``nan`` as
    such) and its ``margin`` with 4 and its ``margin_unit`` (``0.005 m``, as the scenario page shows them); None
    for one that is not a number."""
    norm, value, unit = record.get("margin_norm"), record.get("margin"), record.get("margin_unit")
    shown = f"{float(value):.4g}" + (f" {printable(str(unit))}" if unit else "") if _is_number(value) else None
    return (f"{float(norm):+.3g}" if _is_number(norm) else None), shown


def index_data(results: Sequence[dict[str, Any]], report_dir: Path) -> dict[str, Any]:
    """The rows of ``index.html`` (one per result, in the given order), as its script reads them: ``rows`` of
    ``[status, feature, line, scenario, page key, target, world, decisive text, margin_norm, margin, duration]``,
    status, feature, target and world as indices into ``statuses``, ``features``, ``targets``, ``worlds``; the
    margins as text (:func:`_margins`), or None; the duration in seconds to 0.1 s, or None."""
    statuses = ["passed", "failed", "undefined", "error"]
    tables: dict[str, dict[str, int]] = {"statuses": {s: i for i, s in enumerate(statuses)}}
    for name in ("features", "targets", "worlds"):
        tables[name] = {}

    def index(table: str, value: str) -> int:
        return tables[table].setdefault(printable(value), len(tables[table]))

    rows = []
    for r in results:
        job = r.get("job") or {}
        record = r.get("record")
        record = record if isinstance(record, dict) else {}
        name = page_name(r)
        duration = float(r.get("duration_s") or 0)
        rows.append(
            [
                index("statuses", str(r.get("status", "error"))),
                index("features", rel(job.get("feature"), report_dir) or ""),
                int(job.get("line", 0)),
                printable(str(job.get("scenario", ""))),
                name[len(PAGES) + 1 : -len(".html")],
                index("targets", str(job.get("target", ""))),
                index("worlds", rel(job.get("world"), report_dir) or "(binding's)"),
                printable(decisive_text(r)),
                *_margins(record),
                round(duration, 1) if math.isfinite(duration) else None,
            ]
        )
    return {"page": PAGE_ROWS, **{k: list(v) for k, v in tables.items()}, "rows": rows}


def render_html(results: Sequence[dict[str, Any]], report_dir: Path) -> str:
    """``index.html``: the filters, the table's header and its rows as JSON (:func:`index_data`), drawn by the
    page's script a screenful at a time."""
    c = counts(results)
    head = ", ".join(f"{c[s]} {s}" for s in ("passed", "failed", "undefined", "error"))
    data = index_data(results, report_dir)
    filters = (
        "<form>"
        + _options("status", "fs", [(s, s) for s in ("passed", "failed", "undefined", "error")])
        + _options("feature", "ff", [(str(i), f) for i, f in enumerate(data["features"])])
        + _options("target", "ft", [(t, t) for t in data["targets"]])
        + '<label>find <input id="fq" type="search" size="16"></label>'
        + '<output id="shown"></output></form>\n'
    )
    cols = "".join(f'<col style="width:{w}">' if w else "<col>" for _, _, w in _COLUMNS)
    heads = "".join(f'<th data-k="{k}" tabindex="0">{label}<span></span></th>' for label, k, _ in _COLUMNS)
    return (
        _head("exsce-bdd run")
        + f"<h1>Scenarios</h1><p>{c['total']} jobs: {escape(head)}</p>\n"
        + filters
        + "<noscript><p>The rows are drawn by the page's script; summary.json and junit.xml list the same "
        "results.</p></noscript>\n"
        + f'<table id="index"><colgroup>{cols}</colgroup><thead><tr>{heads}</tr></thead><tbody id="rows"></tbody>'
        '</table>\n<p><button type="button" id="more" hidden></button> '
        '<button type="button" id="all" hidden></button></p>\n'
        + f'<script type="application/json" id="{DATA_ID}">{script_json(data)}</script>\n'
        + f"<script>{_JS}</script></body></html>\n"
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
    norm, shown = _margins(fields)
    if norm is None:
        return ""
    return f"{norm} ({shown})" if shown and fields.get("margin_unit") else norm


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
