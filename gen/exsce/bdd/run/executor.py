"""The local executor: every job is one child process (its own process group) on a pool of ``--jobs`` slots.

With ``workers="fork"`` (the default on Linux) the children are forked by a warm fork server
(:mod:`exsce.bdd.run.forkserver`: exsce, behave and the sweep's worlds loaded once); with
``"process"`` each is a fresh interpreter (the reference). Either way each child runs
:mod:`exsce.bdd.run.behave_child` with the job's JSON and writes its JobResult to
``REPORT_DIR/jobs/<key>.json``; a child that times out, crashes or writes nothing gets an "error"
result written here. SIGINT/SIGTERM stop the sweep: every running child's process group is sent
SIGTERM, then SIGKILL after a grace period; the results finished so far stay, the interrupted jobs
get none (so ``--resume`` runs them again).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from exsce.bdd.run.behave_child import write_json_atomic
from exsce.bdd.run.jobs import Job
from exsce.bdd.run.process_group import kill_group

GRACE_S = 5.0
Progress = Callable[[dict[str, Any]], None]


def result_path(report_dir: Path, key: str) -> Path:
    return report_dir / "jobs" / f"{key}.json"


def read_result(path: Path) -> dict[str, Any] | None:
    """A JobResult file, or None when missing or unreadable (an interrupted write never leaves one)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and "status" in data and "job" in data else None


def error_result(job: Job, reason: str, duration_s: float) -> dict[str, Any]:
    """The JobResult of a job whose child did not produce one."""
    return {
        "job": job.to_json(),
        "key": job.key(),
        "status": "error",
        "reason": reason,
        "steps": [],
        "record": {},
        "duration_s": round(duration_s, 3),
    }


def child_command(job_json: Path, result_json: Path) -> list[str]:
    """The command line of one job (the same for every executor)."""
    return [sys.executable, "-m", "exsce.bdd.run.behave_child", str(job_json), str(result_json)]


def child_env(job: Job) -> dict[str, str]:
    """The environment of a job's child: the caller's, except that bytecode is cached.

    Each job is a fresh interpreter importing behave, numpy, rdflib and exsce: without bytecode
    (``PYTHONDONTWRITEBYTECODE``) that is about 1.4 s of compiling per job. Then the children write
    their bytecode under the build cache (``PYTHONPYCACHEPREFIX=<cache>/pycache``), never next to
    the sources, so every job after the first loads it."""
    env = dict(os.environ)
    if env.pop("PYTHONDONTWRITEBYTECODE", None) is not None:
        env.setdefault("PYTHONPYCACHEPREFIX", str(Path(job.cache_dir) / "pycache"))
    return env


def free_port(taken: set[int]) -> int:
    """A free TCP port on 127.0.0.1 that this sweep has not handed out yet."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        if port not in taken:
            taken.add(port)
            return port


def prepare(job: Job, taken_ports: set[int]) -> tuple[Job, Path]:
    """The job with its port, its work folder created and ``job.json`` written there."""
    job = replace(job, port=free_port(taken_ports))
    work = Path(job.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    path = work / "job.json"
    write_json_atomic(path, job.to_json())
    return job, path


def tail(path: Path, lines: int = 8) -> str:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-lines:])


class Interrupted(Exception):
    """The sweep was stopped by SIGINT/SIGTERM (the results finished so far are kept)."""


@dataclass
class _Running:
    job: Job
    key: str
    proc: Any  # subprocess.Popen, or a forkserver.ForkedChild (pid, poll(), wait())
    started: float
    log: Path
    killed_at: float | None = None
    reason: str = ""


@dataclass
class SweepOutcome:
    """The results (key -> JobResult) of the jobs that finished (or were resumed) and whether it was stopped."""

    results: dict[str, dict[str, Any]] = field(default_factory=dict)
    interrupted: bool = False


def pending_jobs(
    jobs: Iterable[Job], report_dir: Path, resume: bool
) -> tuple[list[tuple[str, Job]], dict[str, dict[str, Any]]]:
    """(key, job) to run, and key -> result of the jobs ``resume`` skips (those with a result file)."""
    todo: list[tuple[str, Job]] = []
    done: dict[str, dict[str, Any]] = {}
    for job in jobs:
        key = job.key()
        old = read_result(result_path(report_dir, key)) if resume else None
        if old is not None:
            done[key] = old
        else:
            todo.append((key, job))
    return todo, done


class _SignalGuard:
    """SIGINT/SIGTERM set a flag while the sweep runs (the previous handlers come back afterwards)."""

    def __init__(self) -> None:
        self.signum = 0
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _SignalGuard:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._set)
        return self

    def _set(self, signum: int, _frame: Any) -> None:
        self.signum = signum

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def run_local(
    jobs: list[Job],
    report_dir: Path,
    workers: int = 0,
    resume: bool = False,
    progress: Progress | None = None,
    mode: str = "process",
    server: Any = None,
) -> SweepOutcome:
    """Run ``jobs`` with at most ``workers`` children at a time (0: every core).

    ``mode``: ``"process"`` (a fresh interpreter per job) or ``"fork"`` (forked by a warm fork server:
    ``server``, a :class:`~exsce.bdd.run.forkserver.ForkServer` started early, else one started here;
    it is closed at the end)."""
    workers = workers or os.cpu_count() or 1
    todo, done = pending_jobs(jobs, report_dir, resume)
    outcome = SweepOutcome(dict(done))
    for r in done.values():
        if progress:
            progress({**r, "resumed": True})
    ports: set[int] = set()
    running: list[_Running] = []
    queue = list(todo)
    pool = _Pool(mode, [j for _, j in todo], report_dir, server)
    with _SignalGuard() as guard:
        try:
            while queue or running:
                if guard.signum:
                    outcome.interrupted = True
                    break
                while queue and len(running) < workers and not guard.signum and pool.ready():
                    key, job = queue.pop(0)
                    running.append(_start(key, job, report_dir, ports, pool))
                still: list[_Running] = []
                for run in running:
                    result = _poll(run, report_dir)
                    if result is None:
                        still.append(run)
                        continue
                    outcome.results[run.key] = result
                    if progress:
                        progress(result)
                running = still
                time.sleep(0.02)
        finally:
            _stop_all(running)
            pool.close()
    return outcome


class _Pool:
    """Where run_local's children come from: a fork server (``fork``), else fresh interpreters.

    A fork server whose warm-up dies or takes longer than the longest job timeout is started again, warming
    up lighter (the worlds opened, no job run). One that has threads left by its warm-up (forking it would
    not be safe) or died more than ``MAX_RESTARTS`` times is given up: the rest of the sweep runs one
    process per job, with a note on stderr."""

    def __init__(self, mode: str, jobs: list[Job], report_dir: Path, server: Any = None) -> None:
        from exsce.bdd.run import forkserver

        self.server: forkserver.ForkServer | None = None
        self.own = server is None  # a server given is the caller's to close
        self.timeout = max((j.timeout_s for j in jobs), default=0.0)
        if mode == "fork" and jobs:
            self.server = server or forkserver.ForkServer()
            if self.server.log_dest is None:
                self.server.log_dest = report_dir / "work" / "forkserver.log"
            if self.server.warm is None:
                with contextlib.suppress(forkserver.ForkServerError):  # it died already: ready() restarts it
                    self.server.warm_up(forkserver.warm_jobs(jobs), child_env(jobs[0]))

    def ready(self) -> bool:
        """True when a child can start now (False while the fork server warms up)."""
        from exsce.bdd.run.forkserver import readiness

        if self.server is None:
            return True
        state = readiness(self.server, self.timeout)
        if state in ("ready", "wait"):
            return state == "ready"
        return self._give_up(state)

    def _give_up(self, why: str) -> bool:
        assert self.server is not None
        print(
            f"exsce-bdd run: the fork server is not used ({why}; its log: {self.server.log_dest}): one process per job",
            file=sys.stderr,
        )
        if self.own:
            self.server.close()
        self.server = None
        return True

    def start(self, job: Job, job_json: Path, result_json: Path, log: Path) -> Any:
        from exsce.bdd.run.forkserver import ForkServerError

        if self.server is not None:
            try:
                return self.server.spawn(job_json, result_json, log, job.work_dir)
            except ForkServerError:
                pass  # it died just now: this job runs as a process, the server restarts on the next ready()
        return start_child(job, job_json, result_json, log)

    def close(self) -> None:
        if self.server is not None and self.own:
            self.server.close()


def _start(key: str, job: Job, report_dir: Path, ports: set[int], pool: _Pool) -> _Running:
    job, path = prepare(job, ports)
    log = Path(job.work_dir) / "child.log"
    out = result_path(report_dir, key)
    out.unlink(missing_ok=True)  # a rerun without --resume replaces the old result
    return _Running(job, key, pool.start(job, path, out, log), time.monotonic(), log)


def start_child(job: Job, job_json: Path, result_json: Path, log: Path) -> subprocess.Popen[bytes]:
    """Start one job's child (every executor): its own process group, output to ``log``, cwd its work folder."""
    with open(log, "wb") as f:
        return subprocess.Popen(
            child_command(job_json, result_json),
            stdin=subprocess.DEVNULL,
            stdout=f,
            stderr=subprocess.STDOUT,
            cwd=job.work_dir,
            env=child_env(job),
            start_new_session=True,
        )


def _poll(r: _Running, report_dir: Path) -> dict[str, Any] | None:
    """The job's result when its child has ended (the group's leftovers killed), else None."""
    now = time.monotonic()
    code = r.proc.poll()
    if code is None:
        if r.killed_at is None and now - r.started > r.job.timeout_s:
            r.reason = f"timed out after {r.job.timeout_s:g} s (all its processes were stopped)"
            r.killed_at = now
            kill_group(r.proc.pid, signal.SIGTERM)
        elif r.killed_at is not None and now - r.killed_at > GRACE_S:
            kill_group(r.proc.pid, signal.SIGKILL)
        return None
    kill_group(r.proc.pid, signal.SIGKILL)  # anything the scenario left running in its group
    duration = now - r.started
    out = result_path(report_dir, r.key)
    if r.reason:
        result = error_result(r.job, r.reason, duration)
        write_json_atomic(out, result)
        return result
    found = read_result(out)
    if found is not None:
        return found
    why = f"the job process ended with {_status(code)} without a result"
    last = tail(r.log)
    result = error_result(r.job, why + (f":\n{last}" if last else ""), duration)
    write_json_atomic(out, result)
    return result


def _status(code: int | None) -> str:
    """``status N``, or ``signal SIGSEGV`` for a process a signal ended (a negative return code)."""
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"signal {signal.Signals(-code).name}"
    return f"status {code}"


def _stop_all(running: list[_Running]) -> None:
    """SIGTERM every running child's group, SIGKILL what is left after the grace period."""
    for r in running:
        kill_group(r.proc.pid, signal.SIGTERM)
    deadline = time.monotonic() + GRACE_S
    for r in running:
        with contextlib.suppress(subprocess.TimeoutExpired):
            r.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        kill_group(r.proc.pid, signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            r.proc.wait(timeout=GRACE_S)
