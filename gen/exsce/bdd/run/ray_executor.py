"""``--executor ray``: the same child per job, on Ray actors holding a warm fork server (``--workers fork``,
the default on Linux; :class:`WarmWorker`, one per CPU) or as Ray tasks each starting a fresh interpreter
(``--workers process``; ``num_cpus=1`` each).

``ray.init(address)`` joins a cluster (``--address``), or starts a local instance without one. The
feature, binding, world and cache paths must be visible to every node (a shared file system); the
result comes back through Ray and is written to ``REPORT_DIR/jobs/<key>.json`` here. Ctrl-C cancels
the pending and running tasks (a task's child is in its own process group, which the task kills on
cancellation; the child also gets SIGTERM when its worker dies); the actors are killed at the end (their fork
servers die with them, and a job still running with its fork server).
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from exsce.bdd.run.behave_child import write_json_atomic
from exsce.bdd.run.executor import (
    GRACE_S,
    Progress,
    SweepOutcome,
    _SignalGuard,
    error_result,
    pending_jobs,
    prepare,
    read_result,
    result_path,
    start_child,
    tail,
)
from exsce.bdd.run.jobs import Job
from exsce.bdd.run.process_group import kill_group
from exsce.errors import UsageError


def import_ray() -> Any:
    """The ray module, or a UsageError telling how to install it."""
    try:
        import ray
    except ImportError:
        raise UsageError('--executor ray needs Ray: pip install "exsce[ray]"') from None
    return ray


def init_ray(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Join the cluster at ``address``, or start a local instance (``num_cpus``), unless Ray is running already;
    True when this call started it (its caller shuts it down)."""
    ray = import_ray()
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "WARNING"}
    if address:
        ray.init(address=address, **kwargs)
    else:
        ray.init(num_cpus=num_cpus, **kwargs)
    return True


def run_job_task(job_json: dict[str, Any], server: Any = None) -> dict[str, Any]:
    """Run one job's child on this node (own process group, the job's timeout); returns its JobResult.

    ``server``: a ready :class:`~exsce.bdd.run.forkserver.ForkServer` forks the child (else a fresh process)."""
    job = Job.from_json(job_json)
    work = Path(job.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="exsce-ray-") as tmp:
        jpath, rpath = Path(tmp) / "job.json", Path(tmp) / "result.json"
        write_json_atomic(jpath, job_json)
        log = work / "child.log"
        if server is not None:
            proc = server.spawn(jpath, rpath, log, job.work_dir)
        else:
            proc = start_child(job, jpath, rpath, log)
        try:
            code = proc.wait(timeout=job.timeout_s)
        except subprocess.TimeoutExpired:
            _stop(proc)
            return error_result(
                job, f"timed out after {job.timeout_s:g} s (all its processes were stopped)", time.monotonic() - started
            )
        except BaseException:  # cancelled (KeyboardInterrupt in the task) or the worker is exiting
            _stop(proc)
            raise
        kill_group(proc.pid, signal.SIGKILL)
        result = read_result(rpath)
    if result is None:
        last = tail(log)
        why = f"the job process ended with status {code} without a result"
        return error_result(job, why + (f":\n{last}" if last else ""), time.monotonic() - started)
    return result


class WarmWorker:
    """A Ray actor holding a warm fork server (:mod:`exsce.bdd.run.forkserver`): each job it is given is a
    child forked from it, as on the local executor (own process group, the job's timeout). A fork server
    that died is started again (warming up again) for the next job; one that cannot be used (it does not
    warm up, or has threads) leaves the actor running one process per job."""

    def __init__(self, warm: list[dict[str, Any]], log: str, warm_timeout_s: float) -> None:
        from exsce.bdd.run.forkserver import ForkServer

        self.server: Any = ForkServer(warm)
        self.server.log_dest = Path(log)
        self.warm_timeout_s = warm_timeout_s
        self.note = ""

    def _ready(self) -> Any:
        """The fork server once it is ready, or None (this job runs as a process): the local executor's policy
        (:func:`~exsce.bdd.run.forkserver.readiness`), waited for."""
        from exsce.bdd.run.forkserver import readiness

        server = self.server
        if server is None:
            return None
        while (state := readiness(server, self.warm_timeout_s)) == "wait":
            time.sleep(0.02)
        if state != "ready":
            self.note = f"fork server not used ({state}): one process per job"
            server.close()
            self.server = None
            return None
        return server

    def run(self, job_json: dict[str, Any]) -> dict[str, Any]:
        from exsce.bdd.run.forkserver import ForkServerError

        server = self._ready()
        try:
            return run_job_task(job_json, server)
        except ForkServerError:  # it died as the job was forked: the job runs as a process
            return run_job_task(job_json)

    def close(self) -> str:
        if self.server is not None:
            self.server.close()
        return self.note


def _stop(proc: Any) -> None:
    kill_group(proc.pid, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=GRACE_S)
    kill_group(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=GRACE_S)


def run_ray(
    jobs: list[Job],
    report_dir: Path,
    address: str | None = None,
    resume: bool = False,
    progress: Progress | None = None,
    num_cpus: int | None = None,
    mode: str = "process",
) -> SweepOutcome:
    """Run ``jobs`` as Ray tasks; ``address`` None starts a local instance (``num_cpus`` CPUs, default all).

    ``mode`` ``"fork"``: on actors (one per CPU of the cluster, at most one per job), each holding a warm
    fork server, instead of tasks that each start a fresh interpreter."""
    ray = import_ray()
    todo, done = pending_jobs(jobs, report_dir, resume)
    outcome = SweepOutcome(dict(done))
    for r in done.values():
        if progress:
            progress({**r, "resumed": True})
    if not todo:
        return outcome
    started_here = init_ray(address, num_cpus)
    ports: set[int] = set()
    refs: dict[Any, tuple[str, Job]] = {}
    prepared: list[tuple[str, Job]] = []
    for key, job in todo:
        job, _ = prepare(job, ports)
        result_path(report_dir, key).unlink(missing_ok=True)
        prepared.append((key, job))
    actors: list[Any] = []
    idle: list[Any] = []
    busy: dict[Any, Any] = {}  # ref -> the actor running it
    queue = list(prepared)
    if mode == "fork":
        from exsce.bdd.run.forkserver import warm_jobs

        worker = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(WarmWorker)
        n = max(1, min(len(prepared), int(ray.cluster_resources().get("CPU", 1))))
        warm = [j.to_json() for j in warm_jobs([j for _, j in prepared])]
        timeout = max(j.timeout_s for _, j in prepared)
        log = str(report_dir / "work" / "forkserver-ray-{}.log")
        actors = [worker.remote(warm, log.format(i), timeout) for i in range(n)]
        idle = list(actors)
    task = ray.remote(num_cpus=1, max_retries=0)(run_job_task)

    def submit() -> None:
        while queue and (idle or not actors):
            key, job = queue.pop(0)
            if actors:
                actor = idle.pop(0)
                ref = actor.run.remote(job.to_json())
                busy[ref] = actor
            else:
                ref = task.remote(job.to_json())
            refs[ref] = (key, job)

    try:
        with _SignalGuard() as guard:
            submit()
            while refs and not guard.signum:
                ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.2)
                for ref in ready:
                    key, job = refs.pop(ref)
                    actor = busy.pop(ref, None)
                    if actor is not None:
                        idle.append(actor)
                    try:
                        result = ray.get(ref)
                    except Exception as exc:  # a task that raised or whose worker died
                        result = error_result(job, f"the Ray task failed: {type(exc).__name__}: {exc}", 0.0)
                    write_json_atomic(result_path(report_dir, key), result)
                    outcome.results[key] = result
                    if progress:
                        progress(result)
                submit()
            if refs or queue:
                outcome.interrupted = True
                for ref in refs:
                    with contextlib.suppress(Exception):
                        ray.cancel(ref, force=False)
                deadline = time.monotonic() + GRACE_S * 2
                pending = list(refs)
                while pending and time.monotonic() < deadline:
                    _, pending = ray.wait(pending, num_returns=len(pending), timeout=0.5)
                for ref in pending:
                    with contextlib.suppress(Exception):  # an actor's task cannot be forced: its actor is killed
                        ray.cancel(ref, force=ref not in busy)
        for actor in actors:  # the fork servers end; a job still running dies with its actor
            with contextlib.suppress(Exception):
                ray.get(actor.close.remote(), timeout=GRACE_S)
            ray.kill(actor)
    finally:
        if started_here:
            ray.shutdown()
    return outcome
