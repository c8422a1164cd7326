"""``exsce-bdd search``: evaluate one scenario at the points an optimiser proposes, minimising its margin.

Each point (:mod:`exsce.bdd.search.points`) is a binding file in ``OUT/points/``, run as an ordinary job of
``exsce-bdd run`` (its result in ``OUT/jobs/<key>.json``, its work folder ``<key>`` in OUT's ``work`` folder):
a batch of points runs in parallel on the local pool (the fork server warm across batches) or on Ray, then their margins
are told to the optimiser in the order it proposed them (:mod:`exsce.bdd.search.optimiser`). ``--resume`` reads
the results already in OUT back instead of running them again, so an interrupted search goes on where it
stopped and asks the same points. The outputs: :mod:`exsce.bdd.search.output`.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from exsce.bdd.run.jobs import Job
from exsce.bdd.search.points import Base, point_files
from exsce.bdd.search.space import Parameter
from exsce.errors import ExsceError, Problem, UsageError

#: the bounds of the search's options
MAX_BUDGET, MAX_BATCH = 100_000, 256
POINTS = "points"
#: points per round unless --batch: fixed (not the number of cores), so a seed gives the same points anywhere
DEFAULT_BATCH = 4


@dataclass
class Evaluation:
    """One point: its coordinates, values, files and what its jobs gave."""

    index: int
    u: list[float]
    values: list[float]
    name: str
    binding: str  # relative to the report folder
    keys: list[str] = field(default_factory=list)
    status: str = "error"  # passed | failed | undefined | error (the worst of its jobs)
    margin_norm: float | None = None  # the smallest of its jobs'
    margin: float | None = None
    margin_unit: str | None = None
    clause: str | None = None  # the hook of the clause that decides the margin
    reason: str = ""


def point_name(index: int) -> str:
    return f"p{index:05d}"


def check_options(args: argparse.Namespace) -> list[str]:
    """Problems with the search's own options (one line each)."""
    from exsce.bdd.search.optimiser import METHODS

    problems = []
    if args.method not in METHODS:
        problems.append(f"--method {args.method}: one of {', '.join(METHODS)}")
    if not 1 <= args.budget <= MAX_BUDGET:
        problems.append(f"--budget {args.budget}: from 1 to {MAX_BUDGET} evaluations")
    if args.time_budget is not None and not (math.isfinite(args.time_budget) and args.time_budget > 0):
        problems.append(f"--time-budget {args.time_budget:g}: a positive number of seconds")
    if args.seed < 0:
        problems.append(f"--seed {args.seed}: an integer ≥ 0")
    if args.batch is not None and not 1 <= args.batch <= MAX_BATCH:
        problems.append(f"--batch {args.batch}: from 1 to {MAX_BATCH} points per round")
    if args.keep < 0:
        problems.append(f"--keep {args.keep}: 0 or more closest passes")
    return problems


def _point_jobs(base_jobs: list[Job], binding: Path, report_dir: Path) -> list[Job]:
    out = []
    for job in base_jobs:
        j = replace(job, binding=str(binding), work_dir="")
        out.append(replace(j, work_dir=str(report_dir / "work" / j.key())))
    return out


def _status(result: dict[str, Any] | None) -> str:
    """A job's status for the search: ``infeasible`` for a failure decided by a Given (the point lies outside the
    scenario's domain, e.g. an object placed outside the workspace a Given names), else the job's."""
    from exsce.bdd.run.results import failed_clause

    if result is None:
        return "error"
    status = str(result.get("status", "error"))
    if status == "failed":
        clause = failed_clause(result)
        if clause is not None and clause.get("given"):
            return "infeasible"
    return status


def _judge(ev: Evaluation, results: list[dict[str, Any] | None]) -> None:
    """The point's status (the worst of its jobs: error > undefined > infeasible > failed > passed) and margin: the
    smallest margin of its jobs' clauses but their Givens'."""
    order = ("passed", "failed", "infeasible", "undefined", "error")
    statuses = [_status(r) for r in results]
    ev.status = max(statuses, key=lambda s: order.index(s) if s in order else len(order)) if statuses else "error"
    if ev.status in ("infeasible", "undefined", "error"):  # not a verdict on the system: no margin to tell
        bad = next(r for r, s in zip(results, statuses, strict=True) if s == ev.status)
        ev.reason = str((bad or {}).get("reason", ""))
        return
    best = None
    for r in results:  # the smallest margin of a clause after the Givens (theirs say where the domain ends)
        for c in ((r or {}).get("record") or {}).get("clauses") or []:
            m = c.get("margin_norm") if isinstance(c, dict) and not c.get("given") else None
            if isinstance(m, (int, float)) and not isinstance(m, bool) and (best is None or m < best[0]):
                best = (float(m), c.get("margin"), c.get("margin_unit"), c.get("hook"))
    if best is None and ev.status == "failed":  # a step failed that no clause measured
        best = (-1.0, -1.0, None, None)
    if best is not None:
        ev.margin_norm, ev.margin, ev.margin_unit, ev.clause = best
    bad = next((r for r in results if (r or {}).get("status") not in ("passed", None)), None)
    ev.reason = str((bad or {}).get("reason", "")) if bad else ""


def run_search(args: argparse.Namespace) -> int:
    """The ``search`` sub-command; returns the exit status (0: no failure found, 1: failures found, 130)."""
    from exsce.bdd.run.forkserver import WORKER_MODES, default_workers
    from exsce.bdd.search.points import load_base, resolve
    from exsce.bdd.search.space import binding_parameters, merge, parse_parameter
    from exsce.output import check_folder

    problems = check_options(args)
    workers = args.workers or default_workers()
    if workers not in WORKER_MODES:
        problems.append(f"--workers {workers}: must be one of {', '.join(WORKER_MODES)}")
    if args.jobs < 0:
        problems.append(f"--jobs {args.jobs}: must be 0 (every core) or more")
    if args.address and args.executor != "ray":
        problems.append("--address: only with --executor ray")
    try:
        check_folder(args.output)
    except UsageError as exc:
        problems.append(f"-o {exc.render()}")
    if problems:
        raise UsageError([Problem("", "", p) for p in problems])
    from exsce.bdd.run.jobs import find_binding

    binding, bad = find_binding(args.binding, args.inputs)
    if binding is None:
        raise UsageError([Problem("", "", b) for b in bad] or [Problem("", "", "--binding: no binding file")])
    base = load_base(binding)
    cli: list[Parameter] = []
    errors: list[Problem] = []
    for spec in args.param or []:
        try:
            cli.append(parse_parameter(spec, "--param"))
        except UsageError as exc:
            errors += exc.problems
    try:
        from_binding = binding_parameters(base.doc, str(base.binding))
    except UsageError as exc:
        errors += exc.problems
        from_binding = []
    if errors:
        raise UsageError(errors)
    params = resolve(merge(from_binding, cli), base)
    return _search(args, base, params, workers)


def _search(args: argparse.Namespace, base: Base, params: list[Parameter], workers: str) -> int:
    from exsce.bdd.run.jobs import plan_sweep, write_sweep
    from exsce.bdd.run.preflight import preflight
    from exsce.bdd.search.optimiser import Proposer
    from exsce.bdd.search.output import write_search

    report_dir: Path = args.output.resolve()
    sweep = plan_sweep(
        args.inputs,
        args.target,
        report_dir,
        binding=base.binding,
        plugins=args.plugin or [],
        timeout_s=args.timeout,
        cache_dir=args.cache_dir.resolve() if args.cache_dir else None,
        names=args.name or (),
        variants=False,
        max_scenarios=args.max_scenarios,
    )
    if len(sweep.scenarios) != 1:
        names = "; ".join(f"{s.name} ({s.feature.name}:{s.line})" for s in sweep.scenarios[:10])
        raise UsageError(
            [Problem("", "", f"--name: a search evaluates one scenario, {len(sweep.scenarios)} selected: {names}")]
        )
    preflight(sweep)
    try:  # the first point's files: a value the world or the floor plan cannot take shows before anything runs
        point_files(base, params, [p.value(0.5) for p in params], point_name(0), report_dir / POINTS)
    except ExsceError as exc:
        raise UsageError([Problem(str(base.binding), "search", f"the centre of the space: {exc.render(3)}")]) from None
    if args.executor == "ray":
        from exsce.bdd.run.ray_executor import import_ray

        import_ray()
    base_jobs = write_sweep(sweep)
    server = None
    ray_here = False
    if workers == "fork" and args.executor == "local":
        from exsce.bdd.run.forkserver import ForkServer

        server = ForkServer()
    if args.executor == "ray":  # one Ray instance for every round (run_ray would start and stop one a round)
        from exsce.bdd.run.ray_executor import init_ray

        ray_here = init_ray(args.address, args.jobs or None)
    try:
        evaluations, interrupted = _loop(args, base, params, base_jobs, report_dir, workers, server, Proposer)
    finally:
        if server is not None:
            server.close()
        if ray_here:
            import ray

            ray.shutdown()
    failures = write_search(report_dir, args, base, params, evaluations, sweep.scenarios[0])
    if not args.quiet:
        print(report_dir / "search.json")
    worst = min((e.margin_norm for e in evaluations if e.margin_norm is not None), default=None)
    print(
        f"{len(evaluations)} evaluations ({args.method}, seed {args.seed}): {failures} failed"
        + (f", smallest margin {worst:+.4g}" if worst is not None else "")
        + ("; interrupted" if interrupted else ""),
        file=sys.stderr if interrupted else sys.stdout,
    )
    if interrupted:
        return 130
    return 1 if failures else 0


def _loop(
    args: argparse.Namespace,
    base: Base,
    params: list[Parameter],
    base_jobs: list[Job],
    report_dir: Path,
    workers: str,
    server: Any,
    proposer_class: Any,
) -> tuple[list[Evaluation], bool]:
    from exsce.bdd.run.executor import read_result, result_path
    from exsce.output import write_tree

    proposer = proposer_class(args.method, len(params), args.seed, args.budget)
    batch = args.batch or DEFAULT_BATCH
    start = time.monotonic()
    evaluations: list[Evaluation] = []
    folder = report_dir / POINTS
    while len(evaluations) < args.budget:
        if args.time_budget is not None and time.monotonic() - start >= args.time_budget:
            break
        n = min(batch, args.budget - len(evaluations))
        round_: list[tuple[Evaluation, list[Job]]] = []
        files: dict[str, str] = {}
        for u in proposer.ask(n):
            index = len(evaluations) + len(round_)
            values = [p.value(x) for p, x in zip(params, u, strict=False)]
            name = point_name(index)
            ev = Evaluation(index, u[: len(params)], values, name, f"{POINTS}/{name}.run.json")
            try:
                mine = point_files(base, params, values, ev.name, folder)
            except ExsceError as exc:  # e.g. a floor plan these values make invalid: not evaluable
                ev.reason = exc.render(3)
                round_.append((ev, []))
                continue
            files.update({f"{POINTS}/{k}": v for k, v in mine.items()})
            round_.append((ev, base_jobs))
        write_tree(report_dir, files, prune=())  # before the jobs: a job's key is its files' contents
        round_ = [(ev, _point_jobs(js, report_dir / ev.binding, report_dir) if js else []) for ev, js in round_]
        jobs = [j for _, js in round_ for j in js]
        interrupted = _run(args, jobs, report_dir, workers, server)
        for ev, js in round_:
            ev.keys = [j.key() for j in js]
            if js:
                _judge(ev, [read_result(result_path(report_dir, k)) for k in ev.keys])
            if not args.quiet:
                _progress(ev, len(evaluations) + 1, args.budget, evaluations)
            evaluations.append(ev)
        if interrupted:
            return evaluations, True
        proposer.tell([ev.margin_norm for ev, _ in round_])
    return evaluations, False


def _run(args: argparse.Namespace, jobs: list[Job], report_dir: Path, workers: str, server: Any) -> bool:
    """Run a round's jobs (skipping those with a result already, on --resume); True when interrupted."""
    if not jobs:
        return False
    if args.executor == "ray":
        from exsce.bdd.run.ray_executor import run_ray

        outcome = run_ray(jobs, report_dir, args.address, args.resume, None, num_cpus=args.jobs or None, mode=workers)
    else:
        from exsce.bdd.run.executor import run_local

        outcome = run_local(jobs, report_dir, args.jobs, args.resume, None, workers, server)
    return bool(outcome.interrupted)


def _progress(ev: Evaluation, done: int, budget: int, before: list[Evaluation]) -> None:
    margins = [e.margin_norm for e in [*before, ev] if e.margin_norm is not None]
    best = f", smallest so far {min(margins):+.4g}" if margins else ""
    m = f"margin {ev.margin_norm:+.4g} ({ev.clause})" if ev.margin_norm is not None else ev.reason[:80]
    values = ", ".join(f"{v:.6g}" for v in ev.values)
    print(f"[{done}/{budget}] {ev.name} {ev.status}: {m}{best}  ({values})", flush=True)
