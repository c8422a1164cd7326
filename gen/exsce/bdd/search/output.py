"""What ``exsce-bdd search`` writes into its report folder (besides the run reports of every evaluation).

- ``search.json``: the options, parameters, every evaluation (coordinates, values, status, margin, the deciding
  clause, its binding file and job keys), the failures, the closest passes and the failure region;
- ``failures/`` and ``closest-passes/``: each such point as a binding file (with its world / floor plan copies)
  that ``exsce-bdd run FEATURE --binding failures/<point>.run.json`` reruns: a found failure becomes a
  regression case; ``failures.csv``: the same points as variation rows (one column per parameter);
- ``margin.svg``: the margin of each evaluation against its index, and the smallest so far;
- ``marginals.svg``: per parameter, the margin against the value (failures in red) and the range where the
  failures lie (the failure region, shaded);
- ``search.html``: the plots and the tables of failures and closest passes, linked to their scenario pages.

Deterministic: the same evaluations give byte-identical files (no clock, fixed number formats).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from exsce.bdd.run.report_text import escape
from exsce.bdd.run.results import sort_key
from exsce.bdd.search.points import Base, point_files
from exsce.bdd.search.space import Parameter

W, H = 560, 220
PAD_L, PAD_R, PAD_T, PAD_B = 56, 16, 14, 30
PASS, FAIL, OTHER = "#2ca02c", "#d62728", "#999999"


def _f(x: float) -> str:
    return f"{x:.2f}"


def _axes(x0: float, x1: float, y0: float, y1: float, xlabel: str, ylabel: str, top: float = 0.0) -> list[str]:
    """Frame, ticks and labels of a panel whose plot area starts at ``top`` px."""
    out = [
        f'<rect x="{PAD_L}" y="{_f(top + PAD_T)}" width="{W - PAD_L - PAD_R}" height="{H - PAD_T - PAD_B}" '
        'fill="none" stroke="#888"/>'
    ]
    for k in range(5):
        fx = x0 + (x1 - x0) * k / 4
        fy = y0 + (y1 - y0) * k / 4
        out.append(f'<text x="{_f(_px(fx, x0, x1))}" y="{_f(top + H - 12)}" text-anchor="middle">{fx:.4g}</text>')
        out.append(f'<text x="{PAD_L - 4}" y="{_f(_py(fy, y0, y1, top) + 3)}" text-anchor="end">{fy:.3g}</text>')
    out.append(f'<text x="{W - PAD_R}" y="{_f(top + H - 1)}" text-anchor="end">{escape(xlabel)}</text>')
    out.append(f'<text x="4" y="{_f(top + PAD_T - 3)}">{escape(ylabel)}</text>')
    return out


def _px(x: float, x0: float, x1: float) -> float:
    return PAD_L + (x - x0) / ((x1 - x0) or 1.0) * (W - PAD_L - PAD_R)


def _py(y: float, y0: float, y1: float, top: float = 0.0) -> float:
    return top + PAD_T + (1.0 - (y - y0) / ((y1 - y0) or 1.0)) * (H - PAD_T - PAD_B)


def _range(values: Sequence[float]) -> tuple[float, float]:
    lo, hi = min(values, default=0.0), max(values, default=1.0)
    if hi - lo < 1e-12:
        lo, hi = lo - 0.5, hi + 0.5
    return lo, hi


def _clip(y: float, lo: float = -2.0, hi: float = 2.0) -> float:
    """Margins are drawn within ±2 (a normalised margin beyond that is shown at the edge)."""
    return min(max(y, lo), hi)


def _colour(status: str) -> str:
    return FAIL if status == "failed" else PASS if status == "passed" else OTHER


def margin_svg(evaluations: Sequence[dict[str, Any]]) -> str:
    """The normalised margin of every evaluation against its index; the smallest so far as a step line."""
    pts = [(e["index"], _clip(e["margin_norm"]), e["status"]) for e in evaluations if e["margin_norm"] is not None]
    x0, x1 = 0.0, float(max(len(evaluations) - 1, 1))
    y0, y1 = _range([p[1] for p in pts] + [0.0])
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="10">']
    out += _axes(x0, x1, y0, y1, "evaluation", "normalised margin (≥ 0 holds)")
    out.append(
        f'<line x1="{PAD_L}" x2="{W - PAD_R}" y1="{_f(_py(0, y0, y1))}" y2="{_f(_py(0, y0, y1))}" '
        'stroke="#000" stroke-dasharray="3,3"/>'
    )
    best, steps = math.inf, []
    for i, y, _ in pts:
        best = min(best, y)
        steps.append(f"{_f(_px(i, x0, x1))},{_f(_py(best, y0, y1))}")
    if steps:
        out.append(f'<polyline fill="none" stroke="#1f77b4" points="{" ".join(steps)}"/>')
    for i, y, status in pts:
        out.append(f'<circle cx="{_f(_px(i, x0, x1))}" cy="{_f(_py(y, y0, y1))}" r="2.5" fill="{_colour(status)}"/>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def failure_region(params: Sequence[Parameter], evaluations: Sequence[dict[str, Any]]) -> dict[str, list[float]]:
    """Per parameter, [smallest, largest] value of the failed evaluations (empty without failures)."""
    failed = [e for e in evaluations if e["status"] == "failed"]
    if not failed:
        return {}
    return {
        p.name: [min(e["values"][k] for e in failed), max(e["values"][k] for e in failed)] for k, p in enumerate(params)
    }


def marginals_svg(params: Sequence[Parameter], evaluations: Sequence[dict[str, Any]]) -> str:
    """One panel per parameter: margin against value, failures red, the failure region shaded."""
    region = failure_region(params, evaluations)
    evals = [e for e in evaluations if e["margin_norm"] is not None]
    y0, y1 = _range([_clip(e["margin_norm"]) for e in evals] + [0.0])
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H * len(params)}" '
        'font-family="sans-serif" font-size="10">'
    ]
    for k, p in enumerate(params):
        top = float(H * k)
        assert p.dist is not None
        lo, hi = p.value(0.0), p.value(1.0)
        x0, x1 = _range([lo, hi])
        if p.name in region:
            a, b = region[p.name]
            xa, xb = _px(a, x0, x1), max(_px(b, x0, x1), _px(a, x0, x1) + 2)
            out.append(
                f'<rect x="{_f(xa)}" y="{_f(top + PAD_T)}" width="{_f(xb - xa)}" height="{H - PAD_T - PAD_B}" '
                'fill="#fbe3e3"/>'
            )
        out += _axes(x0, x1, y0, y1, p.name, "margin", top)
        out.append(
            f'<line x1="{PAD_L}" x2="{W - PAD_R}" y1="{_f(_py(0, y0, y1, top))}" y2="{_f(_py(0, y0, y1, top))}" '
            'stroke="#000" stroke-dasharray="3,3"/>'
        )
        for e in evals:
            x, y = e["values"][k], _clip(e["margin_norm"])
            out.append(
                f'<circle cx="{_f(_px(x, x0, x1))}" cy="{_f(_py(y, y0, y1, top))}" r="2.5" '
                f'fill="{_colour(e["status"])}"/>'
            )
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _rows_csv(params: Sequence[Parameter], rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["point", *(p.name for p in params), "status", "margin_norm", "margin", "margin_unit", "clause"])
    for e in rows:
        w.writerow(
            [
                e["name"],
                *(f"{v:.17g}" for v in e["values"]),
                e["status"],
                "" if e["margin_norm"] is None else f"{e['margin_norm']:.17g}",
                "" if e["margin"] is None else f"{e['margin']:.17g}",
                e["margin_unit"] or "",
                e["clause"] or "",
            ]
        )
    return buf.getvalue()


def _table(rows: Sequence[dict[str, Any]], params: Sequence[Parameter], folder: str, pages: dict[str, str]) -> str:
    if not rows:
        return "<p>none</p>"
    head = "".join(f"<th>{escape(p.name)}</th>" for p in params)
    body = []
    for e in rows:
        page = pages.get(e["keys"][0], "") if e["keys"] else ""
        link = f'<a href="{escape(page)}">{escape(e["name"])}</a>' if page else escape(e["name"])
        m = "" if e["margin_norm"] is None else f"{e['margin_norm']:+.4g}"
        body.append(
            f'<tr class="{escape(e["status"])}"><td>{link}</td>'
            + "".join(f"<td>{v:.6g}</td>" for v in e["values"])
            + f"<td>{escape(m)}</td><td>{escape(e['clause'] or '')}</td>"
            f'<td><a href="{escape(folder)}/{escape(e["name"])}.run.json">{escape(e["name"])}.run.json</a></td></tr>'
        )
    return (
        f"<table><tr><th>point</th>{head}<th>margin</th><th>clause</th><th>binding</th></tr>"
        + "".join(body)
        + "</table>"
    )


def write_search(
    report_dir: Path,
    args: argparse.Namespace,
    base: Base,
    params: Sequence[Parameter],
    evaluations: Sequence[Any],
    scenario: Any,
) -> int:
    """Write the search's files and the run reports of its evaluations; returns the number of failed points."""
    from exsce.bdd.run.executor import read_result, result_path
    from exsce.bdd.run.html import page_name
    from exsce.bdd.run.report import write_reports
    from exsce.output import write_tree

    evals = [asdict(e) for e in evaluations]
    failed = [e for e in evals if e["status"] == "failed"]
    failed.sort(key=lambda e: (e["margin_norm"] if e["margin_norm"] is not None else 0.0, e["index"]))
    passes = [e for e in evals if e["status"] == "passed" and e["margin_norm"] is not None]
    closest = sorted(passes, key=lambda e: (e["margin_norm"], e["index"]))[: args.keep]
    results = [r for e in evals for k in e["keys"] if (r := read_result(result_path(report_dir, k))) is not None]
    pages = {str(r.get("key")): page_name(r) for r in results}
    files: dict[str, str] = {}
    for folder, rows in (("failures", failed), ("closest-passes", closest)):
        for e in rows:
            for name, text in point_files(base, params, e["values"], e["name"], report_dir / folder).items():
                files[f"{folder}/{name}"] = text
    doc = {
        "scenario": {"feature": Path(scenario.feature).name, "line": scenario.line, "name": scenario.name},
        "targets": list(dict.fromkeys(str(t) for v in args.target for t in v.split(",") if t.strip())),
        "binding": base.binding.name,
        "method": args.method,
        "seed": args.seed,
        "budget": args.budget,
        "batch": args.batch,
        "parameters": [{"name": p.name, "distribution": p.dist.text() if p.dist else None} for p in params],
        "evaluations": evals,
        "failures": [e["name"] for e in failed],
        "closest_passes": [e["name"] for e in closest],
        "failure_region": failure_region(params, evals),
        "first_failure": min((e["index"] for e in failed), default=None),
    }
    files["search.json"] = json.dumps(doc, indent=1, sort_keys=True) + "\n"
    files["failures.csv"] = _rows_csv(params, failed)
    files["margin.svg"] = margin_svg(evals)
    files["marginals.svg"] = marginals_svg(params, evals)
    files["search.html"] = _html(doc, params, failed, closest, pages)
    write_tree(report_dir, files, prune=())
    write_reports(report_dir, sorted(results, key=sort_key))
    return len(failed)


def _html(
    doc: dict[str, Any],
    params: Sequence[Parameter],
    failed: Sequence[dict[str, Any]],
    closest: Sequence[dict[str, Any]],
    pages: dict[str, str],
) -> str:
    s = doc["scenario"]
    space = "".join(f"<li>{escape(p['name'])}: {escape(str(p['distribution']))}</li>" for p in doc["parameters"])
    region = "".join(f"<li>{escape(k)}: {v[0]:.6g} … {v[1]:.6g}</li>" for k, v in doc["failure_region"].items())
    return (
        '<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>exsce-bdd search</title>'
        "<style>body{font-family:sans-serif;margin:1.5em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}.failed{background:#fbe3e3}"
        ".passed{background:#e3f4e3}</style></head><body>\n"
        f"<h1>Search: {escape(s['name'])}</h1>\n"
        f"<p>{escape(s['feature'])}:{int(s['line'])} on {escape(', '.join(doc['targets']))}; {escape(doc['method'])}, "
        f"seed {int(doc['seed'])}, {len(doc['evaluations'])} of {int(doc['budget'])} evaluations; "
        f'{len(failed)} failed. <a href="index.html">every evaluation</a></p>\n'
        f"<h2>Space</h2><ul>{space}</ul>\n"
        f'<h2>Margin</h2><img src="margin.svg" alt="margin per evaluation">\n'
        f"<h2>Failures</h2>{_table(failed, params, 'failures', pages)}\n"
        f"<h2>Failure region</h2><ul>{region or '<li>no failure</li>'}</ul>\n"
        f'<img src="marginals.svg" alt="margin per parameter">\n'
        f"<h2>Closest passes</h2>{_table(closest, params, 'closest-passes', pages)}\n"
        "</body></html>\n"
    )
