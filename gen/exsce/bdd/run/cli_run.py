"""``exsce-bdd run``: check the inputs, write the sweep's files, execute the jobs, write the reports."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from exsce.errors import Problem, UsageError
from exsce.output import check_folder, write_tree

EXIT_PASSED, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130


def run_sweep(args: argparse.Namespace) -> int:
    """The ``run`` sub-command; returns the exit status."""
    from exsce.bdd.run.forkserver import WORKER_MODES, default_workers

    problems: list[str] = []
    workers = args.workers or default_workers()
    if workers not in WORKER_MODES:
        problems.append(f"--workers {workers}: must be one of {', '.join(WORKER_MODES)}")
    elif workers == "fork" and not hasattr(os, "fork"):
        problems.append("--workers fork: this platform has no os.fork; use --workers process")
    if args.jobs < 0:
        problems.append(f"--jobs {args.jobs}: must be 0 (every core) or more")
    if args.address and args.executor != "ray":
        problems.append("--address: only with --executor ray")
    server = None
    if workers == "fork" and args.executor == "local" and not problems:
        from exsce.bdd.run.forkserver import ForkServer

        server = ForkServer()  # it imports what the jobs need while the sweep is planned and checked
    try:
        return _run(args, problems, workers, server)
    finally:
        if server is not None:
            server.close()


def _run(args: argparse.Namespace, problems: list[str], workers: str, server: Any) -> int:
    from exsce.bdd.run.jobs import plan_sweep, write_sweep
    from exsce.bdd.run.report import write_reports
    from exsce.env.robot_options import robot_overrides

    report_dir: Path = args.output
    try:
        check_folder(report_dir)
    except UsageError as exc:
        problems.append(f"-o {exc.render()}")
    if problems:
        raise UsageError([Problem("", "", p) for p in problems])
    sweep = plan_sweep(
        args.inputs,
        args.target,
        report_dir,
        binding=args.binding,
        worlds=args.world,
        plugins=args.plugin or [],
        timeout_s=args.timeout,
        cache_dir=args.cache_dir.resolve() if args.cache_dir else None,
        names=args.name or (),
        variants=not args.no_variants,
        max_scenarios=args.max_scenarios,
        robot=robot_overrides(args),
    )
    from exsce.bdd.run.preflight import preflight

    preflight(sweep)  # every binding and world problem, before anything is written or run
    if args.executor == "ray":
        from exsce.bdd.run.ray_executor import import_ray

        import_ray()
    jobs = write_sweep(sweep)
    keys = [j.key() for j in jobs]
    write_tree(sweep.report_dir, {"sweep.json": json.dumps({"jobs": keys}, indent=1) + "\n"}, prune=())
    total = len(jobs)
    from exsce.bdd.run.progress import Progress
    from exsce.bdd.run.report import ReportStream

    progress = Progress(total, quiet=args.quiet)
    stream = ReportStream(sweep.report_dir)  # summary.json, junit.xml and the scenario pages as jobs finish

    def on_result(result: dict[str, Any]) -> None:
        stream.add(result)
        progress(result)

    try:
        if args.executor == "ray":
            from exsce.bdd.run.ray_executor import run_ray

            # a local instance gets --jobs CPUs (default all); a cluster's size is its own
            outcome = run_ray(
                jobs, sweep.report_dir, args.address, args.resume, on_result, num_cpus=args.jobs or None, mode=workers
            )
        else:
            from exsce.bdd.run.executor import run_local

            outcome = run_local(jobs, sweep.report_dir, args.jobs, args.resume, on_result, workers, server)
    finally:
        progress.close()
    from exsce.bdd.run.executor import read_result, result_path

    results = [r for r in (read_result(result_path(sweep.report_dir, k)) for k in keys) if r is not None]
    for p in write_reports(sweep.report_dir, results, rendered=stream.pages):  # pages the stream wrote: as they are
        if not args.quiet:
            print(p)
    from exsce.bdd.run.report import counts

    c = counts(results)
    print(
        f"{c['passed']} passed, {c['failed']} failed, {c['undefined']} undefined, {c['error']} error"
        + (f"; interrupted, {total - len(results)} not run" if outcome.interrupted else ""),
        file=sys.stderr if outcome.interrupted else sys.stdout,
    )
    if outcome.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_PASSED if c["passed"] == total else EXIT_FAILED
