"""Progress of a sweep: one updating line on a terminal, one line per finished job otherwise.

On a terminal the status line — ``[done/total] P passed, F failed, U undefined, E error · R jobs/min ·
ETA m:ss`` — is rewritten in place after every job; a job that did not pass is printed above it with
its reason. Elsewhere (a log, CI) every finished job is one line, followed by its reason when it did not
pass, as before. The rate counts the jobs run in this sweep (not the resumed ones): from the first one's end
on (so that start-up — planning, a fork server warming up, a cold build — does not drag the ETA), over the
time since the sweep started while only one has ended.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

STATUSES = ("passed", "failed", "undefined", "error")


def _clock(seconds: float) -> str:
    s = max(0, round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def status_line(done: int, total: int, counts: dict[str, int], ran: int, elapsed_s: float) -> str:
    """``[12/100] 10 passed, 1 failed, 0 undefined, 1 error · 310 jobs/min · ETA 0:17``.

    ``ran``: the jobs this sweep ran (the rate's numerator); the ETA is left out until one has finished."""
    text = f"[{done}/{total}] " + ", ".join(f"{counts.get(s, 0)} {s}" for s in STATUSES)
    if ran and elapsed_s > 0:
        rate = ran / elapsed_s * 60.0
        text += f" · {rate:.0f} jobs/min"
        if done < total:
            text += f" · ETA {_clock((total - done) / rate * 60.0)}"
    return text


def job_line(done: int, total: int, result: dict[str, Any], label: str) -> str:
    """``[3/44] passed    kitchen.feature:6 hold [sim] (0.4 s)``, then the reason of a job that did not pass."""
    extra = " (resumed)" if result.get("resumed") else f" ({float(result.get('duration_s') or 0):.1f} s)"
    line = f"[{done}/{total}] {result.get('status', '?'):9s} {label}{extra}"
    if result.get("status") != "passed" and result.get("reason"):
        line += f"\n    {str(result['reason']).splitlines()[0]}"
    return line


class Progress:
    """Call with each finished job's JobResult (``resumed`` set for a skipped one); :meth:`close` at the end."""

    def __init__(self, total: int, out: TextIO | None = None, tty: bool | None = None, quiet: bool = False) -> None:
        self.out = out or sys.stdout
        self.tty = self.out.isatty() if tty is None else tty
        self.quiet = quiet
        self.total = total
        self.done = 0
        self.ran = 0
        self.counts = dict.fromkeys(STATUSES, 0)
        self.start = time.monotonic()
        self.first: float | None = None  # when the first job run in this sweep ended
        self._shown = False

    def __call__(self, result: dict[str, Any]) -> None:
        from exsce.bdd.run.jobs import Job

        self.done += 1
        if not result.get("resumed"):
            self.ran += 1
            if self.first is None:
                self.first = time.monotonic()
        status = str(result.get("status", "error"))
        self.counts[status if status in self.counts else "error"] += 1
        if self.quiet:
            return
        line = job_line(self.done, self.total, result, Job.from_json(result["job"]).label())
        if not self.tty:
            print(line, file=self.out, flush=True)
            return
        if status != "passed":  # above the status line, kept on the screen
            self.out.write("\r\x1b[K" + line + "\n")
        now = time.monotonic()
        if self.ran >= 2 and self.first is not None and now > self.first:
            ran, elapsed = self.ran - 1, now - self.first
        else:
            ran, elapsed = self.ran, now - self.start
        self.out.write("\r\x1b[K" + status_line(self.done, self.total, self.counts, ran, elapsed))
        self.out.flush()
        self._shown = True

    def close(self) -> None:
        """End the status line (a newline), so what follows starts on its own line."""
        if self._shown:
            self.out.write("\n")
            self.out.flush()
            self._shown = False
