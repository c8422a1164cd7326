"""``has config <name> = <value>``: a story's configuration names mapped to run-time parameters of the run.

A binding's ``configs`` maps, per agent, the names a story uses to the parameters below (docs/scenarios.md,
"Configuration values")::

    "configs": {"isaac-agn:panda": {"speed": "pose-speed",
                                    "gripper force": {"parameter": "grip-force", "min": 5, "max": 100}}}

A name maps to a parameter (a string) or to ``{"parameter": P, "min": lo, "max": hi}``, which narrows the
parameter's own valid range to the robot's (both inclusive). :func:`read_configs` checks the section (every
problem named, one line each); :func:`valid_range` gives a mapping's range with the world's gripper.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from exsce.inputs import Checker


@dataclass(frozen=True)
class Parameter:
    """A run-time parameter a config name may set: its unit, what it sets, its own valid range."""

    name: str
    unit: str
    doc: str
    low: float = 0.0  # exclusive
    high: float = math.inf  # inclusive (a gripper parameter: the gripper's limit, see valid_range)


#: The parameters of a run (the pose ramp: targets/sim/README.md, "Pose ramp"; the gripper: docs/grippers.md).
PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("pose-speed", "m/s", "the linear speed of the Cartesian set-point ramp (reach, pick, place)"),
        Parameter("pose-angular-speed", "rad/s", "the angular speed of the Cartesian set-point ramp"),
        Parameter("grip-force", "N", "the gripper's force limit when a pick closes it (at most its maximum)"),
        Parameter("grip-speed", "m/s", "the gripper's speed in pick and place (at most its maximum)"),
    )
}
#: The parameters a target's driver applies per segment (the others: undefined on that target).
TARGET_PARAMETERS: dict[str, frozenset[str]] = {
    "sim": frozenset({"pose-speed", "pose-angular-speed"}),
    "mujoco": frozenset(PARAMETERS),
}
#: main's defaults of the pose ramp (targets/sim/README.md) when neither a config nor the binding sets them.
RAMP_DEFAULTS: dict[str, float] = {"pose-speed": 0.15, "pose-angular-speed": 0.5}


@dataclass(frozen=True)
class ConfigMapping:
    """One config name of an agent: the parameter it sets and the binding's narrowing of its range."""

    name: str
    parameter: str
    low: float | None = None  # inclusive
    high: float | None = None  # inclusive


def read_configs(
    c: Checker, value: Any, expand: Callable[[str], str], agents: set[str]
) -> dict[str, dict[str, ConfigMapping]]:
    """The ``configs`` section: {agent IRI: {config name: mapping}}; ``agents``: the binding's agent IRIs (bound
    or null). Problems go to ``c``."""
    out: dict[str, dict[str, ConfigMapping]] = {}
    known = ", ".join(PARAMETERS)
    for key, names in c.obj("configs", value or {}).items():
        if expand(key) not in agents:
            c.error(f"configs.{key}", "not an agent of the binding's agents (configs are an agent's)")
        table: dict[str, ConfigMapping] = {}
        for name, m in c.obj(f"configs.{key}", names).items():
            node = f"configs.{key}.{name}"
            if isinstance(m, str):
                m = {"parameter": m}
            if not isinstance(m, dict):
                c.error(node, f'must be a parameter name ({known}) or {{"parameter": P, "min": lo, "max": hi}}')
                continue
            c.unknown(node, m, {"parameter", "min", "max"})
            p = m.get("parameter")
            if p not in PARAMETERS:
                c.error(f"{node}.parameter", f"unknown run-time parameter {p!r} (known: {known})")
                continue
            bounds: list[float | None] = []
            for end in ("min", "max"):
                v = m.get(end)
                ok = v is None or (not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v))
                if not ok or (v is not None and v <= PARAMETERS[p].low):
                    c.error(
                        f"{node}.{end}", f"must be a number > {PARAMETERS[p].low:g} ({PARAMETERS[p].unit}), not {v!r}"
                    )
                    v = None
                bounds.append(None if v is None else float(v))
            lo, hi = bounds
            if lo is not None and hi is not None and lo > hi:
                c.error(node, f"min {lo:g} is above max {hi:g}")
            table[str(name)] = ConfigMapping(str(name), p, lo, hi)
        out[expand(key)] = table
    return out


def valid_range(m: ConfigMapping, gripper: Any) -> tuple[float, bool, float]:
    """(low, low inclusive, high) of a mapping: the parameter's, the gripper's limit, the binding's narrowing."""
    p = PARAMETERS[m.parameter]
    low, inclusive, high = p.low, False, p.high
    if gripper is not None and m.parameter == "grip-force":
        high = float(gripper.max_force)
    elif gripper is not None and m.parameter == "grip-speed":
        high = float(gripper.max_speed)
    if m.low is not None:
        low, inclusive = m.low, True
    if m.high is not None:
        high = min(high, m.high)
    return low, inclusive, high


def range_text(low: float, inclusive: bool, high: float, unit: str) -> str:
    """``(0, 0.5] m/s`` / ``[0.05, inf) m/s``."""
    right = ")" if math.isinf(high) else "]"
    return f"{'[' if inclusive else '('}{low:g}, {high:g}{right} {unit}"


def number(value: Any, unit: str, what: str) -> float:
    """A config's value in ``unit``: a number, or a Quantity in that unit; else UndefinedPredicate."""
    from exsce.bdd.steps import Quantity, UndefinedPredicate

    if isinstance(value, Quantity) and value.unit == unit:
        return value.value
    if not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value):
        return float(value)
    raise UndefinedPredicate(f"{what}: {value!r} is not a number in {unit}")
