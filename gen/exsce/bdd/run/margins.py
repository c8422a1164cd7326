"""Robustness margins of clauses: how far a measured signal stays from violating its bound.

The quantitative semantics of signal temporal logic, per clause (``docs/scenarios.md``, "Margins"):

- a bound ``x ≤ b`` has the per-sample margin ``b − x``, a bound ``x ≥ b`` ``x − b`` (a NaN sample: −∞);
- an *always* window (every sample, and the last sample) takes the minimum over its samples, a *within H s*
  window (some sample) the maximum;
- a conjunction (every joint, every object, every workspace of a clause) the minimum, a disjunction (*any of*
  the workspaces) the maximum — of the normalised margins, the decisive part's margin in its unit;
- a clause that only holds or not (a contact inside a workspace, a protective stop, objects sorted by kind) has
  the discrete margin +1 (holds) or −1 (violated), without unit.

The normalised margin is the margin divided by a scale of the bound (``|b|`` for a bound ``b ≠ 0``; see each
predicate), so that margins of clauses in different units compare: positive = holds, negative = violated,
zero = on the bound (holds). A scenario's margin is its smallest normalised clause margin. Clauses that are
not checks (scene Givens, behaviours, Givens that set the initial state) and undefined clauses have none.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: a margin's magnitude in the records (±∞, from a NaN sample or an empty window, is written as ±this)
FINITE = 1e300
#: the scale (m) of clearances that have no bound of their own (a run's distance to the solids it must not touch)
CLEARANCE_SCALE = 0.05


@dataclass(frozen=True)
class Margin:
    """A clause's margin: ``value`` in ``unit`` (None: a discrete clause, ±1) and the scale that normalises it."""

    value: float
    scale: float = 1.0
    unit: str | None = None

    @property
    def norm(self) -> float:
        return self.value / self.scale

    def fields(self) -> dict[str, Any]:
        """The clause record's ``margin``, ``margin_norm`` and ``margin_unit``."""
        return {"margin": finite(self.value), "margin_norm": finite(self.norm), "margin_unit": self.unit}


def finite(x: float) -> float:
    """``x`` with ±∞ (and NaN, as −∞) clipped to ±:data:`FINITE`, so that every record is plain JSON."""
    if math.isnan(x):
        return -FINITE
    return float(min(max(x, -FINITE), FINITE))


def discrete(holds: bool) -> Margin:
    """+1 for a clause that holds, −1 for one that is violated."""
    return Margin(1.0 if holds else -1.0)


def scale_of(bound: float, default: float = 1.0) -> float:
    """The normalising scale of a bound: ``|bound|``, or ``default`` for a bound of zero (or not finite)."""
    b = abs(float(bound))
    return b if b > 0.0 and math.isfinite(b) else default


def per_sample(values: np.ndarray, bound: float, at_most: bool) -> np.ndarray:
    """``bound − values`` (``at_most``) or ``values − bound``; NaN samples violate it without limit (−∞)."""
    v = np.asarray(values, dtype=float)
    m = bound - v if at_most else v - bound
    return np.where(np.isnan(m), -np.inf, m)


def over_window(m: np.ndarray, mode: str) -> tuple[float, int]:
    """(the window's margin, the sample that decides it): the maximum for a *some* window, else the minimum."""
    m = np.asarray(m, dtype=float)
    if m.size == 0:
        return -math.inf, 0
    k = int(np.argmax(m) if mode == "some" else np.argmin(m))
    return float(m[k]), k


def bound_margin(values: np.ndarray, bound: float, mode: str, unit: str, *, at_most: bool = True) -> Margin:
    """The margin of ``values`` (a window's samples) against ``bound`` in the window's ``mode``."""
    value, _ = over_window(per_sample(values, bound, at_most), mode)
    return Margin(value, scale_of(bound), unit)


def weakest(margins: Iterable[Margin | None]) -> Margin | None:
    """The conjunction's margin: the one of smallest normalised value (None if there is none)."""
    known = [m for m in margins if m is not None]
    return min(known, key=lambda m: m.norm) if known else None


def strongest(margins: Iterable[Margin | None]) -> Margin | None:
    """The disjunction's margin: the one of largest normalised value (None if there is none)."""
    known = [m for m in margins if m is not None]
    return max(known, key=lambda m: m.norm) if known else None


def box_margin(
    points: np.ndarray, world_pose: np.ndarray | None, lo: Sequence[float], hi: Sequence[float], tol: float
) -> np.ndarray:
    """Per point (N, 3, world), how far inside the box ``lo..hi`` (in the frame ``world_pose``) it is: ``tol``
    minus its largest violation of a face (m; the Chebyshev signed distance, ≥ 0 exactly when the point is within
    ``tol`` of the box as :meth:`~exsce.bdd.run.binding.WorkspaceBinding.contains` judges)."""
    pose = np.eye(4) if world_pose is None else np.asarray(world_pose, dtype=float)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    local = (p - pose[:3, 3][None, :]) @ pose[:3, :3]
    over = np.maximum(np.asarray(lo, dtype=float)[None, :] - local, local - np.asarray(hi, dtype=float)[None, :])
    m = tol - np.max(over, axis=1)
    return np.where(np.isnan(m), -np.inf, m)


def scenario_margin(clauses: Sequence[Mapping[str, Any]], status: str) -> dict[str, Any]:
    """A passed or failed scenario's margin: its smallest normalised clause margin (``margin_norm``), that clause's
    margin in its unit (``margin``, ``margin_unit``) and its index (``margin_clause``). Undefined and error
    scenarios have none ({}); a failed scenario whose failure no clause measured (a step's) has −1 (discrete)."""
    if status not in ("passed", "failed"):
        return {}
    best: tuple[float, int] | None = None
    for k, c in enumerate(clauses):
        norm = c.get("margin_norm")
        if isinstance(norm, (int, float)) and not isinstance(norm, bool) and (best is None or norm < best[0]):
            best = (float(norm), k)
    if best is None or (status == "failed" and best[0] >= 0.0):
        if status == "failed":
            return {"margin": -1.0, "margin_norm": -1.0, "margin_unit": None, "margin_clause": None}
        return {}
    c = clauses[best[1]]
    return {
        "margin": c.get("margin"),
        "margin_norm": best[0],
        "margin_unit": c.get("margin_unit"),
        "margin_clause": best[1],
    }
