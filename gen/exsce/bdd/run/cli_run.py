"""``exsce-bdd run``: check the inputs, write the sweep's files, execute the jobs, write the reports."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from exsce.errors import Problem, UsageError
from exsce.output import check_folder, write_tree

EXIT_PASSED, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130


def run_sweep(args: argparse.Namespace) -> int:
    """The ``run`` sub-command; returns the exit status."""
    from exsce.bdd.run.jobs import plan_sweep, write_sweep
    from exsce.bdd.run.report import write_reports
    from exsce.env.robot_options import robot_overrides

    problems: list[str] = []
    if args.jobs < 0:
        problems.append(f"--jobs {args.jobs}: must be 0 (every core) or more")
    if args.address and args.executor != "ray":
        problems.append("--address: only with --executor ray")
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
    done = [0]
    from exsce.bdd.run.report import ReportStream

    stream = ReportStream(sweep.report_dir)  # summary.json, junit.xml and the scenario pages as jobs finish

    def progress(result: dict[str, Any]) -> None:
        stream.add(result)
        done[0] += 1
        if args.quiet:
            return
        from exsce.bdd.run.jobs import Job

        job = Job.from_json(result["job"])
        extra = " (resumed)" if result.get("resumed") else f" ({float(result.get('duration_s') or 0):.1f} s)"
        line = f"[{done[0]}/{total}] {result.get('status', '?'):9s} {job.label()}{extra}"
        if result.get("status") != "passed" and result.get("reason"):
            line += f"\n    {str(result['reason']).splitlines()[0]}"
        print(line, flush=True)

    if args.executor == "ray":
        from exsce.bdd.run.ray_executor import run_ray

        # a local instance gets --jobs CPUs (default all); a cluster's size is its own
        outcome = run_ray(jobs, sweep.report_dir, args.address, args.resume, progress, num_cpus=args.jobs or None)
    else:
        from exsce.bdd.run.executor import run_local

        outcome = run_local(jobs, sweep.report_dir, args.jobs, args.resume, progress)
    from exsce.bdd.run.executor import read_result, result_path

    results = [r for r in (read_result(result_path(sweep.report_dir, k)) for k in keys) if r is not None]
    for p in write_reports(sweep.report_dir, results):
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
