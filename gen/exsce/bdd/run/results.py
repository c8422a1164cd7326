"""Reading a sweep's JobResults, for every report: statuses and counts, row order, the decisive clause.

The report writers (:mod:`exsce.bdd.run.report` for junit.xml and summary.json,
:mod:`exsce.bdd.run.html` for index.html) both build on these, and neither on the other's internals.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

STATUSES = ("passed", "failed", "undefined", "error")


def rel(path: str | None, report_dir: Path) -> str | None:
    """``path`` relative to the report folder (POSIX), or None."""
    if not path:
        return None
    return Path(os.path.relpath(Path(path).resolve(), report_dir.resolve())).as_posix()


def sort_key(result: dict[str, Any]) -> tuple[str, int, int, str, str]:
    job = result.get("job") or {}
    target = str(job.get("target", ""))
    order = ("sim", "mujoco", "kinova_gen3")
    return (
        str(job.get("feature", "")),
        int(job.get("line", 0)),
        order.index(target) if target in order else len(order),
        target,
        str(job.get("world") or ""),
    )


def counts(results: Sequence[dict[str, Any]]) -> dict[str, int]:
    out = {"total": len(results), **{s: 0 for s in STATUSES}}
    for r in results:
        s = r.get("status", "error")
        out[s if s in STATUSES else "error"] += 1
    return out


def failed_clause(result: dict[str, Any]) -> dict[str, Any] | None:
    """The clause that decided a non-passed scenario: the first failed, else the first undefined one."""
    clauses = (result.get("record") or {}).get("clauses") or []
    for status in ("failed", "undefined"):
        for c in clauses:
            if isinstance(c, dict) and c.get("status") == status:
                return c
    return None


#: the fields of a clause that two runs of one job must agree on
VERDICT_FIELDS = ("hook", "status", "message", "measured", "bound", "margin", "margin_norm")


def verdict(result: dict[str, Any]) -> dict[str, Any]:
    """What must not depend on how or where a job ran: its status, reason, steps, and every clause's outcome
    (measured value, bound, margin). Shards of one sweep are compared by it, and runners against each other."""
    clauses = [
        {k: c.get(k) for k in VERDICT_FIELDS}
        for c in (result.get("record") or {}).get("clauses") or []
        if isinstance(c, dict)
    ]
    return {
        "status": result.get("status"),
        "reason": result.get("reason"),
        "steps": result.get("steps"),
        "clauses": clauses,
    }


def clause_text(c: dict[str, Any]) -> str:
    """``hook: message (measured M, bound B)``."""
    from exsce.bdd.run.behave_child import clause_reason

    return clause_reason(c)
