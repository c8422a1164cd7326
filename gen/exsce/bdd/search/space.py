"""Search spaces of ``exsce-bdd search``: parameters of a scenario's binding, its world and its floor plan.

A parameter is a *place* and a *distribution* (``docs/search.md``)::

    /objects/k:obj-cup/position/0=uniform(-0.6, -0.3)     a JSON pointer into the binding
    world:/objects/table-1/pose/rpy/2=uniform(-0.3, 0.3)  a JSON pointer into the binding's world file
    variation:kitchen.shape.width                         a floor-plan attribute of the binding's .variation file,
                                                           with its distribution there (or one given after ``=``)

Distributions: ``uniform(low, high)``, ``normal(mean, std[, low, high])`` (bounded: low/high default ±3 std),
``int(low, high)`` (integers, both included), ``choice(v1, v2, …)``. A pointer's segments are keys of objects
and indices of arrays (RFC 6901, ``~1`` for ``/``, ``~0`` for ``~``); an array of objects with a ``name``
also takes the name. Every parameter is searched in the unit interval: ``value(u)`` maps ``u ∈ [0, 1]`` to the
distribution (its quantile function), so that one optimiser and one Sobol sequence serve every kind.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from scipy.stats import norm

from exsce.errors import Problem, UsageError

KINDS = ("uniform", "normal", "int", "choice")
#: most parameters of one search, and most values of one choice
MAX_PARAMETERS, MAX_CHOICES = 32, 1000
#: largest magnitude of a bound (m, rad, or the parameter's unit)
LIMIT = 1e6
_DIST = re.compile(r"\s*(uniform|normal|int|choice)\s*\((.*)\)\s*", re.S)


@dataclass(frozen=True)
class Distribution:
    """``kind`` with ``args``: uniform (low, high), normal (mean, std, low, high), int (low, high), choice values."""

    kind: str
    args: tuple[float, ...]

    def value(self, u: float) -> float:
        """The distribution's value at quantile ``u`` (clipped to [0, 1])."""
        u = min(max(float(u), 0.0), 1.0)
        a = self.args
        if self.kind == "uniform":
            return a[0] + u * (a[1] - a[0])
        if self.kind == "normal":
            mean, std, lo, hi = a
            if std == 0.0:
                return mean
            if u in (0.0, 1.0):
                return lo if u == 0.0 else hi
            c0, c1 = norm.cdf((lo - mean) / std), norm.cdf((hi - mean) / std)  # truncated to [lo, hi]
            return float(min(max(mean + std * norm.ppf(c0 + u * (c1 - c0)), lo), hi))
        if self.kind == "int":
            n = int(a[1] - a[0]) + 1
            return float(int(a[0]) + min(int(u * n), n - 1))
        return a[min(int(u * len(a)), len(a) - 1)]  # choice

    def text(self) -> str:
        return f"{self.kind}({', '.join(f'{x:g}' for x in self.args)})"


@dataclass(frozen=True)
class Parameter:
    """One searched place: ``scope`` binding / world / variation, its pointer (or variation node), distribution."""

    name: str  # as written: the pointer with its scope prefix
    scope: str  # "binding" | "world" | "variation"
    path: tuple[str, ...]  # pointer segments (binding, world) or the variation node ("kitchen.shape.width",)
    dist: Distribution | None  # None: a variation attribute's own distribution (resolved by points.variation_draws)

    def value(self, u: float) -> float:
        assert self.dist is not None, "a variation parameter's distribution is resolved before the search"
        return self.dist.value(u)


def parse_distribution(text: str, where: str) -> Distribution:
    """``uniform(-0.6, -0.3)`` etc.; UsageError naming ``where`` otherwise."""
    m = _DIST.fullmatch(text)
    if m is None:
        raise UsageError([Problem(where, text, f"not a distribution: one of {', '.join(k + '(…)' for k in KINDS)}")])
    kind, body = m.group(1), m.group(2)
    try:
        args = tuple(float(x) for x in body.split(",")) if body.strip() else ()
    except ValueError:
        raise UsageError([Problem(where, text, "the arguments must be numbers, separated by commas")]) from None
    problem = _check(kind, args)
    if problem:
        raise UsageError([Problem(where, text, problem)])
    if kind == "normal" and len(args) == 2:
        args = (args[0], args[1], args[0] - 3 * args[1], args[0] + 3 * args[1])
    return Distribution(kind, args)


def _check(kind: str, a: tuple[float, ...]) -> str | None:
    if not all(math.isfinite(x) and abs(x) <= LIMIT for x in a):
        return f"every number must be finite and at most {LIMIT:g} in magnitude"
    if kind in ("uniform", "int"):
        if len(a) != 2:
            return f"{kind}(low, high): two numbers"
        if not a[0] < a[1]:
            return f"{kind}: low {a[0]:g} must be below high {a[1]:g}"
        if kind == "int" and not (a[0].is_integer() and a[1].is_integer()):
            return "int(low, high): whole numbers"
        if kind == "int" and a[1] - a[0] >= MAX_CHOICES:
            return f"int: at most {MAX_CHOICES} values"
    elif kind == "normal":
        if len(a) not in (2, 4):
            return "normal(mean, std) or normal(mean, std, low, high)"
        if not a[1] >= 0:
            return "normal: std must be ≥ 0"
        if len(a) == 4 and not a[2] <= a[0] <= a[3]:
            return "normal: low ≤ mean ≤ high"
    elif not 1 <= len(a) <= MAX_CHOICES:
        return f"choice(v1, v2, …): 1 to {MAX_CHOICES} values"
    return None


def parse_pointer(text: str, where: str) -> tuple[str, ...]:
    """RFC 6901 segments of ``/a/b/0``."""
    if not text.startswith("/") or text == "/":
        raise UsageError([Problem(where, text, "a JSON pointer starts with '/' and names at least one key")])
    return tuple(s.replace("~1", "/").replace("~0", "~") for s in text[1:].split("/"))


def parse_parameter(spec: str, where: str, dist: str | None = None) -> Parameter:
    """``PLACE=DIST`` (command line) or ``PLACE`` with ``dist`` (a binding's ``search`` entry)."""
    place, sep, tail = spec.partition("=") if dist is None else (spec, "", "")
    place = place.strip()
    dist_text = tail.strip() if sep else dist
    if place.startswith("variation:"):
        node = place[len("variation:") :].strip()
        if not re.fullmatch(r"[A-Za-z_][\w-]*(\.[A-Za-z_][\w-]*)*", node):
            raise UsageError([Problem(where, place, "variation:<element>.<attribute>, as the .variation file has it")])
        d = parse_distribution(dist_text, where) if dist_text else None
        return Parameter(place, "variation", (node,), d)
    scope, pointer = ("world", place[len("world:") :]) if place.startswith("world:") else ("binding", place)
    if not dist_text:
        raise UsageError([Problem(where, place, "needs a distribution: PLACE=uniform(low, high) (or normal, …)")])
    return Parameter(place, scope, parse_pointer(pointer, where), parse_distribution(dist_text, where))


def binding_parameters(doc: Mapping[str, Any], where: str) -> list[Parameter]:
    """The binding's ``search`` object: ``{"PLACE": "DIST", "variation:NODE": null, …}``."""
    block = doc.get("search")
    if block is None:
        return []
    if not isinstance(block, dict):
        raise UsageError([Problem(where, "search", 'an object {"/pointer": "uniform(low, high)", …}')])
    out, problems = [], []
    for place, dist in block.items():
        if dist is not None and not isinstance(dist, str):
            problems.append(Problem(where, f"search.{place}", 'a distribution as text, e.g. "uniform(0, 1)"'))
            continue
        try:
            out.append(parse_parameter(str(place), f"{where}: search", dist or ""))
        except UsageError as exc:
            problems += exc.problems
    if problems:
        raise UsageError(problems)
    return out


def merge(from_binding: Sequence[Parameter], from_cli: Sequence[Parameter]) -> list[Parameter]:
    """The binding's parameters, each replaced by the command line's of the same place, then the new ones."""
    cli = {p.name: p for p in from_cli}
    out = [cli.pop(p.name, p) for p in from_binding]
    out += [p for p in from_cli if p.name in cli]
    if len(out) > MAX_PARAMETERS:
        raise UsageError([Problem("", "", f"--param: {len(out)} parameters: at most {MAX_PARAMETERS}")])
    if not out:
        raise UsageError(
            [Problem("", "", '--param: nothing to search: give --param PLACE=DIST or a "search" object in the binding')]
        )
    return out
