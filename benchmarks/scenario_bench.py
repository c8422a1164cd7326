"""Scenarios per minute of ``exsce-bdd run``: an N-scenario sweep on the sim and mujoco targets, cold and warm cache.

    python benchmarks/scenario_bench.py                    # 100 scenarios, sim and mujoco, 2 jobs, both runners
    python benchmarks/scenario_bench.py -n 20 --target sim # a quick look
    python benchmarks/scenario_bench.py --workers fork --no-kitchen

Each sweep runs with ``--workers process`` (a fresh interpreter per job: the reference) and ``--workers
fork`` (jobs forked by a warm fork server), in the same run, so their ratio is measured under the same
load. Then the kitchen sweep (``examples/kitchen/kitchen.bdd`` on sim and mujoco in its two floor-plan
variants: 44 jobs), warm, with each runner; its rows (status, reason, steps, clauses with measured values)
are compared between the two and any difference is printed. Besides the wall time, the CPU time of the
sweep (the command and all its descendants): on a machine shared with others it varies much less than the
wall time, and ``cores × 60 / CPU s per scenario`` bounds what the cores could do alone.

The sweep is written into a temporary folder: the two-room world of ``tests/data/world``, a feature
of N scenarios alternating "holds its position for 0.5 s, then holds still within 0.01 rad" and
"moves to configuration k:cfg-a, then is at configuration k:cfg-a", with hand-listed steps (the
registry's patterns). *Cold*: an empty build cache (the target is generated and compiled once, the
other jobs wait on its lock); *warm*: the same sweep again into a new report folder with that cache.
The figure is N / wall-clock minutes of the whole ``exsce-bdd run`` command.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "world"


def write_project(folder: Path, n: int) -> Path:
    from exsce.bdd.steps import StepPattern, render_step_module

    (folder / "steps").mkdir(parents=True)
    lines = ["Feature: benchmark"]
    for k in range(n):
        if k % 2 == 0:
            lines += [
                "",
                f"  Scenario: hold {k}",
                '    When "k:gen3" holds its position for "0.5 s"',
                '    Then "k:gen3" holds still within "0.01 rad"',
            ]
        else:
            lines += [
                "",
                f"  Scenario: move {k}",
                '    When "k:gen3" moves to configuration "k:cfg-a"',
                '    Then "k:gen3" is at configuration "k:cfg-a"',
            ]
    (folder / "bench.feature").write_text("\n".join(lines) + "\n")
    patterns = [
        StepPattern('"{agn:Value}" holds its position for "{duration:Value}"', "hold", "none"),
        StepPattern('"{agn:Value}" holds still within "{tol:Value}"', "holds_still", "none"),
        StepPattern('"{agn:Value}" moves to configuration "{cfg:Value}"', "move_to", "none"),
        StepPattern('"{agn:Value}" is at configuration "{cfg:Value}"', "at_configuration", "none"),
    ]
    (folder / "steps" / "exsce_steps.py").write_text(render_step_module(patterns, {"k": "https://example.org/k#"}, []))
    shutil.copy(DATA / "two.world.json", folder)
    shutil.copy(DATA / "two.floorplan", folder)
    binding = {
        "binding": "bench",
        "world": "two.world.json",
        "prefixes": {"k": "https://example.org/k#"},
        "agents": {"k:gen3": {"end_frame": None}},
        "configurations": {"k:cfg-a": [0.2, 0.4, 0.0, 1.0, 0.0, 0.6, 0.0]},
    }
    (folder / "bench.run.json").write_text(json.dumps(binding))
    return folder


def sweep(
    project: Path, target: str, report: Path, cache: Path, jobs: int, workers: str, extra: tuple[str, ...] = ()
) -> tuple[float, dict[str, int], float]:
    """Wall-clock seconds of one ``exsce-bdd run``, its counts and the CPU seconds of it and all its descendants
    (user + system, ``RUSAGE_CHILDREN``: every process of the sweep is waited for by its parent)."""
    env = {**os.environ, "EXSCE_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-m", "exsce.bdd.cli", "run", str(project), "--target", target, *extra]
    cmd += ["-o", str(report), "-j", str(jobs), "-q", "--workers", workers]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=7200)
    dt = time.monotonic() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"exsce-bdd run failed ({proc.returncode}):\n{proc.stderr}")
    return dt, json.loads((report / "summary.json").read_text())["counts"], cpu


def rows(report: Path) -> dict[str, dict[str, object]]:
    """key -> what must not depend on the runner (:func:`exsce.bdd.run.results.verdict`)."""
    from exsce.bdd.run.results import verdict

    out: dict[str, dict[str, object]] = {}
    for path in sorted((report / "jobs").glob("*.json")):
        r = json.loads(path.read_text())
        out[r["key"]] = verdict(r)
    return out


def kitchen(root: Path, jobs: int, modes: list[str]) -> None:
    """The kitchen sweep (44 jobs), warm, with each runner; its rows compared."""
    story = ROOT / "examples" / "kitchen" / "kitchen.bdd"
    extra = ("--binding", str(ROOT / "examples" / "kitchen" / "kitchen.run.json"), "--target", "mujoco")
    cache = root / "cache-kitchen"
    print("\nkitchen sweep (kitchen.bdd, sim + mujoco, 2 floor-plan variants)")
    print("| runner | cache | wall time | CPU time | jobs | passed |")
    print("|---|---|---|---|---|---|")
    sweep(story, "sim", root / "kitchen-fill", cache, jobs, modes[-1], extra)  # fills the build cache
    found: dict[str, dict[str, dict[str, object]]] = {}
    for mode in modes:
        report = root / f"kitchen-{mode}"
        dt, c, cpu = sweep(story, "sim", report, cache, jobs, mode, extra)
        found[mode] = rows(report)
        print(f"| {mode} | warm | {dt:.1f} s | {cpu:.1f} s | {c['total']} | {c['passed']} |", flush=True)
    if len(found) == 2:
        a, b = found.values()
        diff = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        same = len(a) - len(diff)
        print(f"rows equal between the runners: {same} of {len(a)}" + (f"; differ: {diff}" if diff else ""))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=100, help="scenarios (default 100)")
    ap.add_argument("--target", action="append", help="sim and/or mujoco (default both)")
    ap.add_argument("-j", "--jobs", type=int, default=2, help="parallel jobs (default 2)")
    ap.add_argument("--workers", action="append", help="process and/or fork (default both, in that order)")
    ap.add_argument("--no-kitchen", action="store_true", help="leave out the kitchen sweep")
    args = ap.parse_args()
    targets = args.target or ["sim", "mujoco"]
    modes = args.workers or ["process", "fork"]
    with tempfile.TemporaryDirectory(prefix="exsce-scenario-bench-") as tmp:
        root = Path(tmp)
        project = write_project(root / "project", args.n)
        print(f"{args.n} scenarios, {args.jobs} jobs, {os.cpu_count()} cores")
        head = "| target | runner | cache | wall time | scenarios/min | CPU s/scenario "
        print(head + "| passed | failed | undefined | error |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for target in targets:
            for mode in modes:
                cache = root / f"cache-{target}-{mode}"
                for phase in ("cold", "warm"):
                    report = root / f"report-{target}-{mode}-{phase}"
                    dt, c, cpu = sweep(project, target, report, cache, args.jobs, mode)
                    print(
                        f"| {target} | {mode} | {phase} | {dt:.1f} s | {args.n / dt * 60:.1f} | {cpu / args.n:.2f} "
                        f"| {c['passed']} "
                        f"| {c['failed']} | {c['undefined']} | {c['error']} |",
                        flush=True,
                    )
        if not args.no_kitchen:
            kitchen(root, args.jobs, modes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
