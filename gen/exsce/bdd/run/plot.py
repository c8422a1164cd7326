"""The inline SVG plot of a report row: its signals against time, one axis per unit, bounds and events marked.

Signals of one unit share a panel (joint positions in rad, velocities in rad/s, torques in N·m,
distances and end-frame positions in m, object joints); the panels are stacked over one time axis.
The decisive clause's window is shaded; its bound is a line on the panel of the one signal the clause
names (an interval bound ``[lo, hi]`` two lines, an infinite end none). Every event is a dashed
vertical line; its label goes in the first row above the panels where it overlaps no other label
(:func:`place_labels`), and a label that finds no free row is left out (the line's tooltip names it).
Deterministic: numbers are written with fixed precision.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

from exsce.bdd.run.report_text import escape

W = 520
PAD_L, PAD_R, PAD_T, PAD_B = 52, 110, 12, 26
PANEL_H, PANEL_GAP = 90, 12
LABEL_ROW_H, MAX_LABEL_ROWS, LABEL_GAP = 11, 4, 4
#: widths of a character of a 10 px sans-serif label, on the wide side (DejaVu Sans, one of the widest: ~5 px
#: for a lower-case letter, 8 to 10 px for m, w and capitals)
CHAR_W, WIDE_W = 6.5, 10.0
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
#: signals plotted per panel at most (its legend's height)
MAX_LINES = 7
#: a polyline's points closer than this (px) to the line through their neighbours are left out (:func:`simplify`)
TOL_PX = 0.25
#: signal name prefix -> the unit of its axis (signals of one unit share an axis)
UNITS: tuple[tuple[str, str], ...] = (
    ("qd_", "rad/s"),
    ("q_", "rad"),
    ("tau_", "N·m"),
    ("ee_", "m"),
    ("wall_", "m"),
    ("obj_", "object joint"),
)


def _f(x: float) -> str:
    return f"{x:.1f}"


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    return float(v) if math.isfinite(v) else None


def unit_of(signal: str) -> str:
    """The unit of a recorded signal, from its name (``""``: unknown, an axis of its own)."""
    return next((unit for prefix, unit in UNITS if signal.startswith(prefix)), "")


def plot_signals(record: dict[str, Any], clause: dict[str, Any] | None) -> list[str]:
    """The signals to plot for a row (present in the record, at most :data:`MAX_LINES` per unit).

    The decisive clause's signals, else those every clause names, else the first joint positions.
    """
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
    per_unit: dict[str, int] = {}
    out = []
    for s in wanted:
        n = per_unit[unit_of(s)] = per_unit.get(unit_of(s), 0) + 1
        if n <= MAX_LINES:
            out.append(s)
    return out


def bound_levels(bound: Any) -> list[float]:
    """The finite levels of a clause's bound: a number, or the ends of an interval ``[lo, hi]`` (text or pair)."""
    x = _num(bound)
    if x is not None:
        return [x]
    ends: Sequence[Any] = ()
    if isinstance(bound, list | tuple) and len(bound) == 2:
        ends = bound
    elif isinstance(bound, str) and (m := re.fullmatch(r"\s*\[([^,\]]+),([^,\]]+)\]\s*", bound)):
        ends = m.groups()
    levels = []
    for e in ends:
        try:
            v = float(e)
        except (TypeError, ValueError):
            return []
        if math.isfinite(v):
            levels.append(v)
    return levels


def label_width(text: str) -> float:
    """An upper estimate of the width (px) of a 10 px sans-serif label."""
    return sum(WIDE_W if c.isupper() or c in "mw@%" else CHAR_W for c in text)


def place_labels(items: Sequence[tuple[float, str]], right: float) -> list[tuple[str, int] | None]:
    """For labels at x (in x order): ``(text-anchor, row)``, or None where no row below
    :data:`MAX_LABEL_ROWS` has room; a label reads rightwards from x unless that passes ``right``."""
    ends = [-math.inf] * MAX_LABEL_ROWS
    out: list[tuple[str, int] | None] = []
    for x, text in items:
        w = label_width(text)
        anchor, lo, hi = ("start", x, x + w) if x + w <= right else ("end", x - w, x)
        row = next((r for r in range(MAX_LABEL_ROWS) if lo >= ends[r] + LABEL_GAP), None)
        if row is not None:
            ends[row] = hi
            out.append((anchor, row))
        else:
            out.append(None)
    return out


def simplify(points: Sequence[tuple[float, float]], tol: float = TOL_PX) -> list[tuple[float, float]]:
    """The polyline with the points it can do without: Ramer–Douglas–Peucker in pixels, every dropped point within
    ``tol`` of the line kept (so the drawing does not change visibly; a smooth signal keeps a few dozen points)."""
    n = len(points)
    if n <= 2:
        return list(points)
    keep = [False] * n
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        (xa, ya), (xb, yb) = points[a], points[b]
        dx, dy = xb - xa, yb - ya
        norm = math.hypot(dx, dy)
        far, at = -1.0, -1
        for i in range(a + 1, b):
            x, y = points[i]
            d = abs(dy * (x - xa) - dx * (y - ya)) / norm if norm > 0 else math.hypot(x - xa, y - ya)
            if d > far:
                far, at = d, i
        if far > tol:
            keep[at] = True
            stack += [(a, at), (at, b)]
    return [p for p, k in zip(points, keep, strict=True) if k]


def _short(event: str) -> str:
    return event.rsplit("#", 1)[-1].rsplit("/", 1)[-1]


def _runs(ts: Sequence[float], ys: Sequence[Any]) -> list[list[tuple[float, float]]]:
    """The stretches of (t, y) between missing samples (a gap is not drawn across)."""
    runs: list[list[tuple[float, float]]] = [[]]
    for x, v in zip(ts, ys, strict=False):
        y = _num(v)
        if y is None:
            if runs[-1]:
                runs.append([])
        else:
            runs[-1].append((x, y))
    return [r for r in runs if r]


def svg_plot(record: dict[str, Any], clause: dict[str, Any] | None) -> str:
    """An inline SVG of the row's signals over time with the event times marked ("" without signals)."""
    signals = record.get("signals") or {}
    t = [_num(x) for x in signals.get("t") or []]
    names = [n for n in plot_signals(record, clause) if any(_num(v) is not None for v in signals[n])]
    if not t or not names or any(x is None for x in t):
        return ""
    ts = [x for x in t if x is not None]
    events = sorted(
        ((v, str(k)) for k, v in ((k, _num(v)) for k, v in (record.get("events") or {}).items()) if v is not None)
    )
    t0, t1 = min([*ts, *(v for v, _ in events)]), max([*ts, *(v for v, _ in events)])
    if t1 <= t0:
        t1 = t0 + 1.0
    pw = W - PAD_L - PAD_R

    def sx(x: float) -> float:
        return PAD_L + (x - t0) / (t1 - t0) * pw

    units = list(dict.fromkeys(unit_of(n) for n in names))
    named = [s for s in (clause or {}).get("signals") or [] if s in names]
    levels = bound_levels((clause or {}).get("bound")) if len(named) == 1 else []
    bound_unit = unit_of(named[0]) if levels else None
    labels = [(sx(v), _short(name)) for v, name in events]
    placed = place_labels(labels, W - 2)
    rows = max((p[1] + 1 for p in placed if p is not None), default=0)
    top = PAD_T + rows * LABEL_ROW_H
    bottom = top + len(units) * PANEL_H + (len(units) - 1) * PANEL_GAP
    h = bottom + PAD_B

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{h}" viewBox="0 0 {W} {h}">']
    window = (clause or {}).get("window")
    if isinstance(window, list) and len(window) == 2 and all(_num(w) is not None for w in window):
        a, b = sorted(float(w) for w in window)
        a, b = max(a, t0), min(b, t1)
        if b >= a:
            out.append(
                f'<rect class="window" x="{_f(sx(a))}" y="{top}" width="{_f(max(sx(b) - sx(a), 1.0))}" '
                f'height="{bottom - top}" fill="#fde9a8" opacity="0.5"/>'
            )
    for k, unit in enumerate(units):
        y_top = top + k * (PANEL_H + PANEL_GAP)
        mine = [n for n in names if unit_of(n) == unit]
        out += _panel(mine, unit, signals, ts, sx, y_top, pw, levels if unit == bound_unit else [])
    for (v, name), (x, label), place in zip(events, labels, placed, strict=True):
        out.append(
            f'<line class="event" x1="{_f(x)}" x2="{_f(x)}" y1="{top}" y2="{bottom}" stroke="#555" '
            f'stroke-dasharray="4,3"><title>{escape(name)} at {v:.3f} s</title></line>'
        )
        if place is not None:
            anchor, row = place
            out.append(
                f'<text class="event-label" x="{_f(x)}" y="{PAD_T + (row + 1) * LABEL_ROW_H - 2}" '
                f'text-anchor="{anchor}" fill="#555">{escape(label)}</text>'
            )
    out.append(f'<text x="{PAD_L}" y="{h - 8}">{t0:.2f} s</text>')
    out.append(f'<text x="{PAD_L + pw}" y="{h - 8}" text-anchor="end">{t1:.2f} s</text>')
    out.append("</svg>")
    return "\n".join(out)


def _panel(
    names: list[str],
    unit: str,
    signals: dict[str, Any],
    ts: list[float],
    sx: Any,
    y_top: float,
    pw: float,
    levels: list[float],
) -> list[str]:
    """One axis: the signals of one unit, the bound's levels as lines, the value range and unit at the left."""
    ys = [y for n in names for y in (_num(v) for v in signals[n]) if y is not None]
    y0, y1 = min([*ys, *levels]), max([*ys, *levels])
    if y1 - y0 < 1e-12:
        y0, y1 = y0 - 0.5, y1 + 0.5

    def sy(y: float) -> float:
        return y_top + (y1 - y) / (y1 - y0) * PANEL_H

    out = [  # the frame is not filled: the clause's window, drawn before it, shows through
        f'<g class="panel" data-unit="{escape(unit)}">',
        f'<rect x="{PAD_L}" y="{y_top}" width="{pw}" height="{PANEL_H}" fill="none" stroke="#999"/>',
    ]
    for level in levels:
        y = _f(sy(level))
        out.append(
            f'<line class="bound" x1="{PAD_L}" x2="{PAD_L + pw}" y1="{y}" y2="{y}" stroke="#d62728" '
            f'stroke-dasharray="2,2"><title>bound {level:.6g} {escape(unit)}</title></line>'
        )
    for k, name in enumerate(names):
        colour = COLOURS[k % len(COLOURS)]
        for run in _runs(ts, signals[name]):
            pts = " ".join(f"{_f(x)},{_f(y)}" for x, y in simplify([(sx(x), sy(y)) for x, y in run]))
            out.append(f'<polyline class="signal" fill="none" stroke="{colour}" stroke-width="1.2" points="{pts}">')
            out.append(f"<title>{escape(name)}</title></polyline>")
        out.append(f'<text x="{PAD_L + pw + 6}" y="{y_top + 10 + 12 * k}" fill="{colour}">{escape(name)}</text>')
    out.append(f'<text x="{PAD_L - 4}" y="{y_top + 8}" text-anchor="end">{y1:.3g}</text>')
    out.append(f'<text x="{PAD_L - 4}" y="{y_top + PANEL_H / 2 + 4:.1f}" text-anchor="end">{escape(unit)}</text>')
    out.append(f'<text x="{PAD_L - 4}" y="{y_top + PANEL_H}" text-anchor="end">{y0:.3g}</text>')
    out.append("</g>")
    return out
