"""One scenario job in its own process: ``python -m exsce.bdd.run.behave_child JOB_JSON RESULT_JSON``.

Runs behave on ``feature:LINE`` with hooks that attach ``context.exsce_world =
exsce.bdd.run.world.open_world(job)`` before the scenario and, after it, record every step,
call ``world.finish()`` (the scenario record) and always ``world.close()``. The
:func:`before_scenario`/:func:`after_scenario` hooks are installed around the features' own
``environment.py`` (the runner writes one that imports them next to generated features).
The JobResult (``docs/scenarios-runner.md``) is written atomically to RESULT_JSON; SIGTERM
(the executor stopping the sweep, or the parent dying) closes the world and exits without a result.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from exsce.bdd.run.jobs import Job
from exsce.bdd.run.margins import scenario_margin

STEP_STATUS = ("passed", "failed", "undefined", "skipped", "error")


class _State:
    """The job this process runs and what its hooks collected."""

    def __init__(self, job: Job) -> None:
        self.job = job
        self.world: Any = None
        self.steps: list[dict[str, Any]] = []
        self.record: dict[str, Any] = {}
        self.errors: list[str] = []
        self.ran = False


_STATE: _State | None = None


def before_scenario(context: Any, scenario: Any) -> None:
    """Attach the job's world (nothing when no job runs: plain ``behave`` only records the steps)."""
    st = _STATE
    if st is None or st.world is not None:
        return
    st.ran = True
    # every clause is evaluated and reported, not only the first failed one (behave's default stops there)
    scenario.continue_after_failed_step = True
    try:
        from exsce.bdd.run.world import open_world

        st.world = open_world(st.job)
    except Exception as exc:  # any failure to set up is the job's error
        st.errors.append(f"the scenario world could not be opened: {_describe(exc)}")
        raise
    context.exsce_world = st.world


def before_step(context: Any, step: Any) -> None:
    """Tell the world the section of the next step (``ScenarioWorld.begin_step``: given, when, then)."""
    st = _STATE
    world = st.world if st is not None else None
    begin = getattr(world, "begin_step", None)
    if begin is not None:
        begin(str(getattr(step, "step_type", "") or ""))


def after_scenario(context: Any, scenario: Any) -> None:
    """Record the steps, finish the world (its record) and close it."""
    st = _STATE
    if st is None:
        return
    st.steps = [step_result(s) for s in scenario.steps]
    world, st.world = st.world, None
    if world is None:
        return
    try:
        st.record = dict(world.finish() or {})
    except Exception as exc:
        st.errors.append(f"finishing the scenario failed: {_describe(exc)}")
    finally:
        try:
            world.close()
        except Exception as exc:
            st.errors.append(f"closing the scenario world failed: {_describe(exc)}")


def _describe(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def step_result(step: Any) -> dict[str, Any]:
    """keyword, text, status (passed|failed|undefined|skipped|error), message of one behave step.

    A step that raised :class:`~exsce.bdd.steps.UndefinedPredicate` is "undefined" with its reason
    (behave itself calls it failed or error); a step with no definition is "undefined" too. A step that
    raised anything but an assertion (a clause that does not hold) is an "error": the check broke (a
    build, a model a consumer refused), it did not judge the robot.
    """
    from exsce.bdd.steps import UndefinedPredicate

    status = getattr(step.status, "name", str(step.status))
    exc = getattr(step, "exception", None)
    message = ""
    if isinstance(exc, UndefinedPredicate):
        status, message = "undefined", str(exc)
    elif status == "undefined":
        message = "no step definition matches this text"
    elif status in ("failed", "error", "hook_error"):
        status = "failed"
        message = str(exc) if exc is not None and str(exc) else (getattr(step, "error_message", "") or "")
        if exc is not None and not isinstance(exc, AssertionError):
            status, message = "error", _describe(exc)
    elif status not in STEP_STATUS:
        status = "skipped"  # untested, executing: behave never got to it
    return {"keyword": step.keyword, "text": step.name, "status": status, "message": message.strip()}


def scenario_status(steps: list[dict[str, Any]], record: dict[str, Any], errors: list[str]) -> tuple[str, str]:
    """(status, reason): error if the job broke or its target refused the run (``record["error"]``); undefined if
    a clause ``decides`` it (an agent the binding says is not in this world acts); failed if a step/clause
    failed; else undefined if any; else passed."""
    if errors:
        return "error", errors[0]
    if record.get("error"):
        return "error", str(record["error"])
    for s in steps:
        if s["status"] == "error":
            return "error", f"{s['keyword']} {s['text']}: {s['message']}".strip()
    clauses = list(record.get("clauses") or [])
    for c in clauses:
        if c.get("status") == "undefined" and c.get("decides"):  # an agent not in this world acts
            return "undefined", clause_reason(c)
    for c in clauses:
        if c.get("status") == "failed":
            return "failed", clause_reason(c)
    for s in steps:
        if s["status"] == "failed":
            return "failed", f"{s['keyword']} {s['text']}: {s['message']}".strip()
    for c in clauses:
        if c.get("status") == "undefined":
            return "undefined", clause_reason(c)
    for s in steps:
        if s["status"] == "undefined":
            return "undefined", f"{s['keyword']} {s['text']}: {s['message']}".strip()
    if not steps:
        return "error", "behave ran no step of this scenario"
    if any(s["status"] == "skipped" for s in steps):
        return "error", "a step was skipped although no step failed"
    failure = record.get("failure")
    if failure:
        return "error", str(failure)
    return "passed", ""


def clause_reason(c: dict[str, Any]) -> str:
    """``hook: message (measured M, bound B)``."""
    text = f"{c.get('hook', '?')}: {c.get('message', '')}".strip()
    m, b = c.get("measured"), c.get("bound")
    if m is not None or b is not None:
        text += f" (measured {_fmt(m)}, bound {_fmt(b)})"
    return text


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "-" if v is None else str(v)


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename (:func:`exsce.output.replace_file`)."""
    from exsce.output import replace_file

    path.parent.mkdir(parents=True, exist_ok=True)
    replace_file(path, json.dumps(data, indent=1, sort_keys=True, allow_nan=False, default=_jsonable) + "\n")


def _jsonable(v: Any) -> Any:
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, set | frozenset | tuple):
        return list(v)
    return str(v)


def _clean(v: Any) -> Any:
    """NaN/inf -> None (strict JSON), recursively."""
    if isinstance(v, float):
        return v if v == v and v not in (float("inf"), float("-inf")) else None
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if hasattr(v, "tolist"):
        return _clean(v.tolist())
    return v


def _runner_class() -> type:
    from behave.runner import Runner

    class JobRunner(Runner):  # type: ignore[misc]
        """behave's runner with the job hooks around the features' own environment.py."""

        def load_hooks(self, filename: str | None = None) -> None:
            super().load_hooks(filename)
            for name, ours in (
                ("before_scenario", before_scenario),
                ("before_step", before_step),
                ("after_scenario", after_scenario),
            ):
                theirs = self.hooks.get(name)
                if theirs is None:
                    self.hooks[name] = ours
                elif theirs is not ours:
                    self.hooks[name] = _chain(ours, theirs, first=name.startswith("before"))

    return JobRunner


def _chain(ours: Any, theirs: Any, first: bool) -> Any:
    def hook(context: Any, scenario: Any) -> None:
        if first:
            ours(context, scenario)
            theirs(context, scenario)
        else:
            try:
                theirs(context, scenario)
            finally:
                ours(context, scenario)

    return hook


def run_job(job: Job) -> dict[str, Any]:
    """Run behave on the job's scenario in this process; returns the JobResult."""
    global _STATE
    from behave.configuration import Configuration
    from behave.step_registry import registry

    # behave's step definitions are module state: a process that ran a job before (the fork server's
    # warm-up) must not keep them, so every job registers its own steps as a fresh interpreter would
    registry.clear()
    st = _STATE = _State(job)
    start = time.monotonic()
    out = io.StringIO()
    try:
        config = Configuration(
            command_args=[
                f"{job.feature}:{job.line}",
                "--no-capture",
                "--no-capture-stderr",
                "-f",
                "plain",
                "-o",
                os.devnull,
                "--no-summary",
                "--no-snippets",
            ],
            load_config=False,
        )
        with contextlib.redirect_stdout(out):
            _runner_class()(config).run()
    except BaseException as exc:  # behave itself broke (bad steps module, ...)
        if isinstance(exc, KeyboardInterrupt | SystemExit | _Terminated):
            raise
        st.errors.append(f"behave failed: {_describe(exc)}")
        (Path(job.work_dir) / "behave-traceback.txt").write_text(traceback.format_exc())
    finally:
        if st.world is not None:  # after_scenario never ran (behave broke): stop what the world started
            with contextlib.suppress(BaseException):
                st.world.close()
    if not st.ran and not st.errors:
        st.errors.append(f"behave found no scenario at {Path(job.feature).name}:{job.line}")
    status, reason = scenario_status(st.steps, st.record, st.errors)
    margin = scenario_margin(list(st.record.get("clauses") or []), status)
    return {
        "job": job.to_json(),
        "key": job.key(),
        "status": status,
        "reason": reason,
        "steps": st.steps,
        "record": _clean({**st.record, **margin}),
        "duration_s": round(time.monotonic() - start, 3),
    }


class _Terminated(BaseException):
    """SIGTERM/SIGINT arrived: stop the scenario (the world closes), write no result."""


def _on_signal(signum: int, _frame: Any) -> None:
    raise _Terminated(signum)


def parent_death_signal(sig: int = signal.SIGTERM) -> None:
    """Linux: deliver ``sig`` to this process when its parent dies (no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, sig, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point; exit 0 when a result was written (whatever the scenario's status), 3 on bad arguments."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m exsce.bdd.run.behave_child JOB_JSON RESULT_JSON", file=sys.stderr)
        return 3
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    parent_death_signal()
    if os.getppid() == 1:  # the executor is already gone
        return 143
    job = Job.from_json(json.loads(Path(args[0]).read_text(encoding="utf-8")))
    Path(job.work_dir).mkdir(parents=True, exist_ok=True)
    try:
        result = run_job(job)
    except _Terminated:
        print("behave_child: terminated, no result written", file=sys.stderr)
        return 143
    write_json_atomic(Path(args[1]), result)
    return 0


if __name__ == "__main__":  # pragma: no cover
    # run through the imported module, so the hooks environment.py imports share its state
    from exsce.bdd.run import behave_child

    sys.exit(behave_child.main())
