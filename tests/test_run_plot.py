"""The report's SVG plot, read back as SVG: one axis per unit, bounds as lines, event labels that do not overlap."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from itertools import combinations
from typing import Any

import pytest

from exsce.bdd.run.plot import MAX_LABEL_ROWS, PANEL_H, TOL_PX, W, simplify, svg_plot

NS = {"s": "http://www.w3.org/2000/svg"}
T = [0.0, 0.5, 1.0, 1.5, 2.0]
K = "https://example.org/k#"


def _record(signals: dict[str, list[Any]], clauses: list[dict[str, Any]], events: dict[str, float]) -> dict[str, Any]:
    return {"signals": {"t": T, **signals}, "clauses": clauses, "events": events}


def _clause(signals: list[str], bound: Any = None) -> dict[str, Any]:
    return {"hook": "h", "status": "failed", "message": "", "bound": bound, "signals": signals, "window": [0.5, 1.5]}


def _panels(svg: str) -> dict[str, ET.Element]:
    root = ET.fromstring(svg)
    return {g.get("data-unit") or "": g for g in root.iterfind("s:g[@class='panel']", NS)}


def _y_range(panel: ET.Element) -> tuple[float, float]:
    rect = panel.find("s:rect", NS)
    assert rect is not None
    return float(rect.get("y") or 0), float(rect.get("y") or 0) + float(rect.get("height") or 0)


def test_distances_and_velocities_are_on_separate_axes() -> None:
    """A row without a decisive clause plots every clause's signals: rad/s and m get an axis each."""
    record = _record(
        {
            "qd_j1": [0, 1.0, 1.2, 0.4, 0],
            "qd_j2": [0, -0.5, -1.1, -0.2, 0],
            "wall_dist": [0.3, 0.2, 0.15, 0.2, 0.3],
            "ee_dist": [None, 0.4, 0.2, 0.05, None],  # only while a reach runs
        },
        [_clause(["qd_j1", "qd_j2"]), _clause(["wall_dist"]), _clause(["ee_dist"])],
        {},
    )
    panels = _panels(svg_plot(record, None))
    titles = {u: {t.text for t in g.iterfind("s:polyline/s:title", NS)} for u, g in panels.items()}
    assert titles == {"rad/s": {"qd_j1", "qd_j2"}, "m": {"wall_dist", "ee_dist"}}
    (a0, a1), (b0, b1) = _y_range(panels["rad/s"]), _y_range(panels["m"])
    assert a1 < b0 or b1 < a0  # the axes do not overlap
    for unit, g in panels.items():
        lo, hi = _y_range(g)
        ys = [
            float(p.split(",")[1]) for line in g.iterfind("s:polyline", NS) for p in (line.get("points") or "").split()
        ]
        assert ys and all(lo - 1e-9 <= y <= hi + 1e-9 for y in ys), unit
    assert [len((p.get("points") or "").split()) for p in panels["m"].iterfind("s:polyline", NS)] == [5, 3]


@pytest.mark.parametrize(
    ("bound", "levels"),
    [
        ("[-1.39626, 1.39626]", [-1.39626, 1.39626]),  # a joint velocity limit: both ends
        ([-1.39626, 1.39626], [-1.39626, 1.39626]),
        ("[-inf, 1.2]", [1.2]),  # no lower limit
        (1.2, [1.2]),
        ("a complete run", []),
    ],
)
def test_bounds_are_lines_on_their_signals_axis(bound: Any, levels: list[float]) -> None:
    qd = [0.0, 1.0, 2.0, -1.5, 0.0]  # range -1.5..2 over the panel's height
    record = _record({"qd_j7": qd, "ee_dist": [0.3, 0.2, 0.1, 0.1, 0.1]}, [], {})
    svg = svg_plot(record, _clause(["qd_j7"], bound))
    lines = ET.fromstring(svg).findall(".//s:line[@class='bound']", NS)
    assert len(lines) == len(levels)
    panels = _panels(svg)
    assert set(panels) == {"rad/s"}
    top, _ = _y_range(panels["rad/s"])
    ys = [float(line.get("y1") or 0) for line in panels["rad/s"].iterfind("s:line[@class='bound']", NS)]
    assert ys == pytest.approx([top + (2.0 - v) / 3.5 * PANEL_H for v in levels], abs=0.051)


def _width(text: str) -> float:
    """The text's width in DejaVu Sans at 10 px (real font metrics, not pixels of a rendering)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    return float(TextPath((0, 0), text, size=10, prop=FontProperties(family=["DejaVu Sans"])).get_extents().width)


@pytest.mark.parametrize("n", [2, 4, MAX_LABEL_ROWS + 2])
def test_event_labels_do_not_overlap(n: int) -> None:
    """``n`` events 20 ms apart, one at the end with a long name: every label inside the picture, none overlapping."""
    events = {f"{K}evt-step-{k}": 0.2 + 0.02 * k for k in range(n)} | {f"{K}evt-Reach-The-Mug-End": 2.0}
    record = _record({"ee_dist": [0.3, 0.2, 0.1, 0.1, 0.1]}, [], events)
    root = ET.fromstring(svg_plot(record, _clause(["ee_dist"], 0.02)))
    assert len(root.findall("s:line[@class='event']", NS)) == n + 1  # every event keeps its line
    short = {k.removeprefix(K) for k in events}
    labels = [t for t in root.iter(f"{{{NS['s']}}}text") if t.text in short]
    assert len(labels) == min(n, MAX_LABEL_ROWS) + 1  # labels that find no free row are left out
    spans = []
    for label in labels:
        x, w = float(label.get("x") or 0), _width(label.text or "")
        lo, hi = (x - w, x) if label.get("text-anchor") == "end" else (x, x + w)
        assert lo >= 0 and hi <= W, label.text
        spans.append((float(label.get("y") or 0), lo, hi, label.text))
    for (ya, a0, a1, ta), (yb, b0, b1, tb) in combinations(spans, 2):
        assert ya != yb or a1 <= b0 or b1 <= a0, (ta, tb)
    ((top, _),) = (_y_range(g) for g in _panels(ET.tostring(root, encoding="unicode")).values())
    assert max(y for y, *_ in spans) <= top  # above the axes


def test_simplify_keeps_the_drawing_within_a_quarter_pixel() -> None:
    """A polyline's points are left out only where the drawn line stays within TOL_PX of them."""
    xs = [52 + 358 * k / 499 for k in range(500)]
    smooth = [(x, 50 + 40 * math.sin(x / 40)) for x in xs]
    kept = simplify(smooth)
    assert kept[0] == smooth[0] and kept[-1] == smooth[-1] and len(kept) < 100  # a smooth signal: few points
    for x, y in smooth:  # every sample is within the tolerance of the drawn segment over it
        k = max(i for i, p in enumerate(kept) if p[0] <= x)
        (xa, ya), (xb, yb) = kept[k], kept[min(k + 1, len(kept) - 1)]
        norm = math.hypot(xb - xa, yb - ya)
        off = abs((yb - ya) * (x - xa) - (xb - xa) * (y - ya)) / norm if norm else math.hypot(x - xa, y - ya)
        assert off <= TOL_PX + 1e-9
    step = [(float(x), 10.0 if x < 250 else 90.0) for x in range(100, 400)]
    assert simplify(step) == [(100.0, 10.0), (249.0, 10.0), (250.0, 90.0), (399.0, 90.0)]  # the edge stays sharp
    assert simplify([(0.0, 0.0), (1.0, 1.0)]) == [(0.0, 0.0), (1.0, 1.0)]
