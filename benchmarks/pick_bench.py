"""Wall time per pick-and-place scenario on the mujoco target (or through the HIL chain): the shipped kitchen
pick story.

    python benchmarks/pick_bench.py          # the 4 scenarios of examples/kitchen/kitchen_pick.bdd, -j 2
    python benchmarks/pick_bench.py --target kinova_gen3    # the same through the HIL bridge and the mock

Runs ``exsce-bdd run`` on the story twice into temporary report folders: *cold* with an empty build cache
(the target is generated and compiled), *warm* with that cache (nothing compiled). Prints the CPU, the
wall time of each whole command, the per-scenario figure (wall time × jobs in parallel / scenarios: the
time one core spends per scenario), the median scenario's own time (its job's ``duration_s``) and the
verdicts. The issue's aim: at most 15 s of wall time per scenario on mujoco.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KITCHEN = ROOT / "examples" / "kitchen"
JOBS = 2


def cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def run(out: Path, cache: Path, target: str) -> tuple[float, list[dict]]:
    cmd = [
        sys.executable, "-m", "exsce.bdd.cli", "run", str(KITCHEN / "kitchen_pick.bdd"),
        "--binding", str(KITCHEN / "kitchen_pick.run.json"), "--target", target,
        "-o", str(out), "--cache-dir", str(cache), "-j", str(JOBS), "-q",
    ]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=False, env={**os.environ, "PYTHONPATH": str(ROOT / "gen")})
    wall = time.perf_counter() - t0
    return wall, [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="wall time per pick-and-place scenario")
    parser.add_argument("--target", choices=("mujoco", "kinova_gen3"), default="mujoco")
    target = parser.parse_args(argv).target
    print(f"CPU: {cpu()} ({os.cpu_count()} cores), Python {platform.python_version()}; target {target}")
    with tempfile.TemporaryDirectory(prefix="exsce-pick-bench-") as tmp:
        cache = Path(tmp) / "cache"
        print("| cache | wall time | scenarios | per scenario (wall × jobs / n) | median job | verdicts |")
        print("|---|---|---|---|---|---|")
        for label in ("cold", "warm"):
            wall, results = run(Path(tmp) / label, cache, target)
            n = len(results)
            verdicts = {s: sum(r["status"] == s for r in results) for s in ("passed", "failed", "undefined", "error")}
            median = statistics.median(float(r.get("duration_s", 0.0)) for r in results) if results else float("nan")
            shown = ", ".join(f"{k} {v}" for k, v in verdicts.items() if v)
            print(f"| {label} | {wall:.1f} s | {n} | {wall * JOBS / max(n, 1):.1f} s | {median:.1f} s | {shown} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
