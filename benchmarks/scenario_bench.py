"""Scenarios per minute of ``exsce-bdd run``: an N-scenario sweep on the sim and mujoco targets, cold and warm cache.

    python benchmarks/scenario_bench.py                    # 100 scenarios, sim and mujoco, 2 jobs
    python benchmarks/scenario_bench.py -n 20 --target sim # a quick look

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


def sweep(project: Path, target: str, report: Path, cache: Path, jobs: int) -> tuple[float, dict[str, int]]:
    """Wall-clock seconds of one ``exsce-bdd run`` and its counts."""
    env = {**os.environ, "EXSCE_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-m", "exsce.bdd.cli", "run", str(project), "--target", target]
    cmd += ["-o", str(report), "-j", str(jobs), "-q"]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=7200)
    dt = time.monotonic() - t0
    if proc.returncode not in (0, 1):
        raise SystemExit(f"exsce-bdd run failed ({proc.returncode}):\n{proc.stderr}")
    return dt, json.loads((report / "summary.json").read_text())["counts"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=100, help="scenarios (default 100)")
    ap.add_argument("--target", action="append", help="sim and/or mujoco (default both)")
    ap.add_argument("-j", "--jobs", type=int, default=2, help="parallel jobs (default 2)")
    args = ap.parse_args()
    targets = args.target or ["sim", "mujoco"]
    with tempfile.TemporaryDirectory(prefix="exsce-scenario-bench-") as tmp:
        root = Path(tmp)
        project = write_project(root / "project", args.n)
        print(f"{args.n} scenarios, {args.jobs} jobs, {os.cpu_count()} cores")
        print("| target | cache | wall time | scenarios/min | passed | failed | undefined | error |")
        print("|---|---|---|---|---|---|---|---|")
        for target in targets:
            cache = root / f"cache-{target}"
            for phase in ("cold", "warm"):
                dt, c = sweep(project, target, root / f"report-{target}-{phase}", cache, args.jobs)
                print(
                    f"| {target} | {phase} | {dt:.1f} s | {args.n / dt * 60:.1f} | {c['passed']} | {c['failed']} "
                    f"| {c['undefined']} | {c['error']} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
