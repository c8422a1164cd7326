"""exsce-bdd run --workers fork: jobs forked by a warm fork server, each as isolated as a spawned process.

A job that segfaults, one that hangs past its timeout and one that leaves a child process are each followed,
on the same fork server (one slot, so one job after the other), by a normal job that passes with the same
record as when it runs alone in a fresh interpreter; the warm runner's results equal the per-process
runner's row by row; the zygote is replaced when it dies; the progress line; a bad ``--workers``.
Real components throughout: behave, the sim target's generated code, processes on this machine.
"""

from __future__ import annotations

import io
import json
import signal
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main
from exsce.bdd.run.executor import child_env, read_result, result_path, run_local
from exsce.bdd.run.forkserver import ForkServer, warm_jobs
from exsce.bdd.run.jobs import Job, plan_sweep, write_sweep
from exsce.bdd.run.progress import Progress, job_line, status_line

pytestmark = pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="the fork server needs os.fork")

LEFTOVER = "300.25"  # the argument of the `sleep` a scenario leaves behind (to find it in /proc)

FEATURE = """Feature: workers
  Scenario: normal
    When "k:gen3" holds its position for "0.3 s"
    Then "k:gen3" holds still within "0.01 rad"

  Scenario: segfaults
    When "k:gen3" holds its position for "0.3 s"
    Then the job segfaults

  Scenario: hangs
    Given the job hangs

  Scenario: leaves a child
    Given the job leaves a child process

  Scenario: misses the configuration
    When "k:gen3" holds its position for "0.3 s"
    Then "k:gen3" is at configuration "k:cfg-far"

  Scenario: opens a door
    When "k:gen3" opens "k:door"
    Then "k:gen3" holds still within "0.01 rad"
"""
#: scenario name -> the line behave selects it by
LINES = {"normal": 2, "segfaults": 6, "hangs": 10, "leaves a child": 13, "misses the configuration": 16}
LINES["opens a door"] = 20

BAD_STEPS = f"""
import os, signal, subprocess, time
from behave import step

@step("the job segfaults")
def segfault(context):
    os.kill(os.getpid(), signal.SIGSEGV)

@step("the job hangs")
def hang(context):
    time.sleep(600)

@step("the job leaves a child process")
def leave(context):
    subprocess.Popen(["sleep", "{LEFTOVER}"])
"""


def _project(root: Path) -> Path:
    from bdd_support import e2e_project

    return e2e_project(root / "proj", "workers.feature", FEATURE, {"bad.py": BAD_STEPS}, "workers")


def _jobs(project: Path, out: Path, names: list[str]) -> list[Job]:
    """The jobs of ``names`` (in that order; a name twice is the same job: give distinct ones) on sim."""
    sweep = plan_sweep([project], ["sim"], out, timeout_s=300.0)
    by_line = {j.line: j for j in write_sweep(sweep)}
    return [by_line[LINES[n]] for n in names]


def _row(result: dict[str, Any]) -> dict[str, Any]:
    """What must not depend on how the job was run: verdict, reason, steps, clauses with measured values."""
    from exsce.bdd.run.results import verdict

    return verdict(result)


def _live_with(arg: str) -> list[int]:
    pids = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                argv = (p / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if arg.encode() in argv:
                pids.append(int(p.name))
    return pids


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """The normal scenarios, each in a fresh interpreter (``--workers process``): key -> JobResult."""
    root = tmp_path_factory.mktemp("reference")
    project = _project(root)
    jobs = _jobs(project, root / "out", ["normal", "misses the configuration", "opens a door"])
    outcome = run_local(jobs, root / "out", workers=2, mode="process")
    assert len(outcome.results) == 3 and not outcome.interrupted
    return outcome.results


def test_warm_results_equal_the_per_process_runners_row_by_row(
    reference: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    project = _project(tmp_path)
    jobs = _jobs(project, tmp_path / "out", ["normal", "misses the configuration", "opens a door"])
    outcome = run_local(jobs, tmp_path / "out", workers=2, mode="fork")
    assert set(outcome.results) == set(reference)  # the same keys: contents, not paths
    statuses = sorted(r["status"] for r in reference.values())
    assert statuses == ["failed", "passed", "undefined"], statuses  # a pass, a measured failure, an undefined
    for key, ref in reference.items():
        assert _row(outcome.results[key]) == _row(ref), key
    failed = next(r for r in reference.values() if r["status"] == "failed")
    assert any(c.get("measured") is not None for c in failed["record"]["clauses"])


def test_a_segfault_a_hang_and_a_leftover_do_not_touch_the_next_job(
    reference: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    project = _project(tmp_path)
    out = tmp_path / "out"
    bad = _jobs(project, out, ["segfaults", "hangs", "leaves a child"])
    # a different report folder per normal job: the same scenario three times is three jobs (distinct keys)
    normal = [_jobs(project, tmp_path / f"n{i}", ["normal"])[0] for i in range(3)]
    bad[1] = replace(bad[1], timeout_s=5.0)
    server = ForkServer(warm_jobs(normal), child_env(normal[0]))  # a warm-up that runs: it is not a bad job
    order = [bad[0], normal[0], bad[1], normal[1], bad[2], normal[2]]
    results: list[dict[str, Any]] = []
    zygote = []
    for job in order:  # one slot: each job runs after the previous one, forked by the same zygote
        report = Path(job.work_dir).parent.parent
        assert server._proc is not None
        zygote.append(server._proc.pid)
        outcome = run_local([job], report, workers=1, mode="fork", server=server)
        results.append(outcome.results[job.key()])
    server.close()
    assert len(set(zygote)) == 1 and server.restarts == 0  # no job killed the zygote
    segv, hang, leftover = results[0], results[2], results[4]
    assert segv["status"] == "error" and "signal SIGSEGV" in segv["reason"], segv["reason"]
    assert hang["status"] == "error" and hang["reason"].startswith("timed out after 5 s"), hang["reason"]
    assert leftover["status"] == "passed", leftover["reason"]
    assert _live_with(LEFTOVER) == []  # its `sleep` was killed with the job's process group
    ref = next(r for r in reference.values() if r["job"]["line"] == LINES["normal"])
    for r in results[1::2]:
        assert _row(r) == _row(ref)


def test_a_dead_zygote_fails_its_running_job_and_is_replaced(
    reference: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    project = _project(tmp_path)
    out = tmp_path / "out"
    hang = replace(_jobs(project, out, ["hangs"])[0], timeout_s=60.0)
    normal = _jobs(project, tmp_path / "n", ["normal"])[0]
    server = ForkServer(warm_jobs([normal]))
    deadline = time.monotonic() + 300
    while server.state != "ready" and time.monotonic() < deadline:
        server.pump()
        time.sleep(0.05)
    assert server.state == "ready"
    work = Path(hang.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    (work / "job.json").write_text(json.dumps(hang.to_json()))
    child = server.spawn(work / "job.json", result_path(out, hang.key()), work / "child.log", hang.work_dir)
    assert child.poll() is None
    assert server._proc is not None
    server._proc.send_signal(signal.SIGKILL)  # the zygote dies while its job runs
    assert child.wait(timeout=30) == -signal.SIGKILL  # the job is ended (its group killed), not lost
    assert server.state == "dead"
    outcome = run_local([normal], tmp_path / "n", workers=1, mode="fork", server=server)  # restarted for it
    assert server.restarts == 1
    ref = next(r for r in reference.values() if r["job"]["line"] == LINES["normal"])
    assert _row(outcome.results[normal.key()]) == _row(ref)
    assert read_result(result_path(out, hang.key())) is None


def test_a_warm_up_job_that_segfaults_costs_one_restart_not_the_sweep(
    reference: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    """The sweep's first job is its warm-up: when it kills the zygote, the next zygote only opens the worlds."""
    project = _project(tmp_path)
    out = tmp_path / "out"
    jobs = _jobs(project, out, ["segfaults", "normal"])
    server = ForkServer()
    try:
        outcome = run_local(jobs, out, workers=1, mode="fork", server=server)
        assert server.restarts == 1 and server.light and server.state == "ready"
    finally:
        server.close()
    segv, normal = (outcome.results[j.key()] for j in jobs)
    assert segv["status"] == "error" and "signal SIGSEGV" in segv["reason"], segv["reason"]
    ref = next(r for r in reference.values() if r["job"]["line"] == LINES["normal"])
    assert _row(normal) == _row(ref)


def test_the_warm_up_builds_nothing_the_first_job_does(tmp_path: Path) -> None:
    """On an empty build cache the target is built by the first job that needs it (within its timeout, in its
    record: ``cached`` false), never by the fork server's warm-up, as with a fresh interpreter per job."""
    project = _project(tmp_path)
    out = tmp_path / "out"
    sweep = plan_sweep([project], ["sim"], out, timeout_s=300.0, cache_dir=tmp_path / "cache")
    jobs = {j.line: j for j in write_sweep(sweep)}
    first, second = jobs[LINES["normal"]], jobs[LINES["misses the configuration"]]
    outcome = run_local([first, second], out, workers=1, mode="fork")
    builds = [outcome.results[j.key()]["record"]["build"] for j in (first, second)]
    assert [b["cached"] for b in builds] == [False, True], builds
    assert builds[0]["key"] == builds[1]["key"]


def test_cli_runs_either_workers_mode(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    project = _project(tmp_path)
    for workers in ("fork", "process"):
        out = tmp_path / workers
        code = main(["run", str(project), "--target", "sim", "-n", "^normal$", "-o", str(out), "--workers", workers])
        assert code == 0
        s = json.loads((out / "summary.json").read_text())
        assert s["counts"]["passed"] == 1
    printed = capsys.readouterr().out
    assert printed.count("[1/1] passed    workers.feature:2 normal [sim]") == 2  # one line per job: not a tty


def test_a_bad_workers_value_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    project = _project(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(project), "--target", "sim", "-o", str(out), "--workers", "threads"]) == 2
    err = capsys.readouterr().err
    assert "--workers threads: must be one of fork, process" in err
    assert "Traceback" not in err
    assert not out.exists()


def test_status_line_format() -> None:
    counts = {"passed": 10, "failed": 1, "undefined": 0, "error": 1}
    assert status_line(12, 100, counts, 12, 2.4) == (
        "[12/100] 10 passed, 1 failed, 0 undefined, 1 error · 300 jobs/min · ETA 0:18"
    )
    assert status_line(0, 44, {}, 0, 0.0) == "[0/44] 0 passed, 0 failed, 0 undefined, 0 error"
    assert status_line(44, 44, {"passed": 44}, 44, 8.8).endswith("· 300 jobs/min")  # done: no ETA
    assert status_line(1, 7201, {"passed": 1}, 1, 1.0).endswith("ETA 2:00:00")


def _result(status: str, line: int, reason: str = "", **extra: Any) -> dict[str, Any]:
    job = Job("/x/f.feature", line, f"s{line}", "sim", "/x/b.run.json", None, "/x/w", "/x/c")
    return {"job": job.to_json(), "status": status, "reason": reason, "duration_s": 0.5, **extra}


def test_progress_updates_one_line_on_a_terminal_and_prints_one_per_job_elsewhere() -> None:
    tty = io.StringIO()
    p = Progress(3, out=tty, tty=True)
    p(_result("passed", 2))
    p(_result("failed", 6, "then: too far (measured 0.3, bound 0.02)"))
    p(_result("passed", 9, resumed=True))
    p.close()
    text = tty.getvalue()
    assert text.count("\n") == 3  # the failed job's two lines (kept above the status line), the final newline
    frames = text.split("\r\x1b[K")
    assert frames[1].startswith("[1/3] 1 passed, 0 failed, 0 undefined, 0 error · ")
    assert frames[2] == "[2/3] failed    f.feature:6 s6 [sim] (0.5 s)\n    then: too far (measured 0.3, bound 0.02)\n"
    assert frames[-1].startswith("[3/3] 2 passed, 1 failed, 0 undefined, 0 error · ") and "ETA" not in frames[-1]
    log = io.StringIO()
    q = Progress(2, out=log, tty=False)
    q(_result("passed", 2))
    q(_result("undefined", 6, "then: no such object"))
    q.close()
    assert log.getvalue() == (
        "[1/2] passed    f.feature:2 s2 [sim] (0.5 s)\n"
        "[2/2] undefined f.feature:6 s6 [sim] (0.5 s)\n    then: no such object\n"
    )
    assert job_line(1, 1, _result("passed", 2, resumed=True), "x") == "[1/1] passed    x (resumed)"
