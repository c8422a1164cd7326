"""``--executor ray``: the same child command per job, as Ray tasks (``num_cpus=1`` each).

``ray.init(address)`` joins a cluster (``--address``), or starts a local instance without one. The
feature, binding, world and cache paths must be visible to every node (a shared file system); the
result comes back through Ray and is written to ``REPORT_DIR/jobs/<key>.json`` here. Ctrl-C cancels
the pending and running tasks (a task's child is in its own process group, which the task kills on
cancellation; the child also gets SIGTERM when its worker dies).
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
    kill_group,
    pending_jobs,
    prepare,
    read_result,
    result_path,
    start_child,
    tail,
)
from exsce.bdd.run.jobs import Job
from exsce.errors import UsageError


def import_ray() -> Any:
    """The ray module, or a UsageError telling how to install it."""
    try:
        import ray
    except ImportError:
        raise UsageError('--executor ray needs Ray: pip install "exsce[ray]"') from None
    return ray


def run_job_task(job_json: dict[str, Any]) -> dict[str, Any]:
    """Run one job's child on this node (own process group, the job's timeout); returns its JobResult."""
    job = Job.from_json(job_json)
    work = Path(job.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="exsce-ray-") as tmp:
        jpath, rpath = Path(tmp) / "job.json", Path(tmp) / "result.json"
        write_json_atomic(jpath, job_json)
        log = work / "child.log"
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


def _stop(proc: subprocess.Popen[bytes]) -> None:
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
) -> SweepOutcome:
    """Run ``jobs`` as Ray tasks; ``address`` None starts a local instance (``num_cpus`` CPUs, default all)."""
    ray = import_ray()
    todo, done = pending_jobs(jobs, report_dir, resume)
    outcome = SweepOutcome(dict(done))
    for r in done.values():
        if progress:
            progress({**r, "resumed": True})
    if not todo:
        return outcome
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "WARNING"}
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=num_cpus, **kwargs)
    task = ray.remote(num_cpus=1, max_retries=0)(run_job_task)
    ports: set[int] = set()
    refs: dict[Any, tuple[str, Job]] = {}
    try:
        with _SignalGuard() as guard:
            for key, job in todo:
                job, _ = prepare(job, ports)
                result_path(report_dir, key).unlink(missing_ok=True)
                refs[task.remote(job.to_json())] = (key, job)
            while refs and not guard.signum:
                ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.2)
                for ref in ready:
                    key, job = refs.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as exc:  # a task that raised or whose worker died
                        result = error_result(job, f"the Ray task failed: {type(exc).__name__}: {exc}", 0.0)
                    write_json_atomic(result_path(report_dir, key), result)
                    outcome.results[key] = result
                    if progress:
                        progress(result)
            if refs:
                outcome.interrupted = True
                for ref in refs:
                    ray.cancel(ref, force=False)
                deadline = time.monotonic() + GRACE_S * 2
                pending = list(refs)
                while pending and time.monotonic() < deadline:
                    _, pending = ray.wait(pending, num_returns=len(pending), timeout=0.5)
                for ref in pending:
                    ray.cancel(ref, force=True)
    finally:
        if started_here:
            ray.shutdown()
    return outcome
