# ruff: noqa: E501
"""Planted weaknesses for ``exsce-bdd search`` (issue 26): does the search find what random testing rarely hits?

Usage (from the repository root)::

    nice -n 10 python benchmarks/search_bench.py [--cases corner,...] [--budget 24] [--seeds 10]
                                                [--methods tpe,cmaes,sobol] [--scan 512] [-j 2]
                                                [--work DIR] [--json FILE]

Each case is a small scenario project (a story, a scene, a binding, a world and a floor plan, modelled on
``examples/kitchen``; shipped as ``examples/search``) copied into a temporary folder (``--work`` keeps it),
with a search space of a few parameters in which the scenario fails only in a small region, while its
margin leads towards that region.
For each case the benchmark

1. measures the true failing fraction of the space: a dense scrambled-Sobol scan of ``--scan`` points
   (``exsce-bdd search --method sobol --budget SCAN``, seed 1000), the fraction of the points that failed
   (with its binomial standard error);
2. runs ``exsce-bdd search`` with every method of ``--methods`` for seeds 0 .. ``--seeds``−1, the same
   ``--budget`` each (rounds of 4 points, ``-j`` jobs in parallel, one build cache shared by all runs);
3. prints a table: case, budget, method, the seeds whose search found a failure (x/N), the median number
   of evaluations up to and including the first failure (over the seeds that found one), the median wall
   time of one search, and the chance that that many independent uniform draws find the region
   (1 − (1 − f)^budget, f the scanned fraction). Then the CPU (``/proc/cpuinfo``) and the load average.

The cases (``CASES``):

* ``corner``: the Gen3 reaches a cup on a shelf (its position x ∈ [−0.35, 0.35] m, y ∈ [0.35, 0.75] m in
  front of the robot) in a room whose wall juts in with a corner at exactly the shelf's far right corner
  (0.35, 0.75); the Then is *keeps 0.05 m from the walls*, which the arm breaks only when the cup is within
  about 8 cm of that corner: a quarter disc, about 2 % of the shelf. The margin (the clearance to the
  walls less 0.05 m, normalised by 0.05 m) falls steadily towards the corner from anywhere on the shelf.
* ``corner3``: the same with two more parameters, the cup's height z ∈ [0.78, 0.98] m and the robot's mount
  moved along x (``world:/robot/pose/xyz/0`` ∈ [−0.05, 0.05] m): four parameters, a pointer into the world
  file among them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from pick_bench import cpu  # noqa: E402  (the CPU's name, as every benchmark prints it)

#: the shipped project the cases start from (copied into the benchmark's folder)
EXAMPLE = REPO / "examples" / "search"
CORNER_FILES = ("corner.bdd", "corner.scene", "corner.run.json", "corner.world.json", "corner.floorplan")


@dataclass(frozen=True)
class Case:
    name: str
    weakness: str
    files: dict[str, str]
    story: str  # the feature file (relative to the case folder)
    binding: str
    scenario: str  # the --name regex
    params: tuple[str, ...]


def _corner_files() -> dict[str, str]:
    return {f: (EXAMPLE / f).read_text(encoding="utf-8") for f in CORNER_FILES}


CASES: dict[str, Case] = {
    "corner": Case(
        "corner",
        "the reach grazes a wall corner (keeps 0.05 m from the walls) when the cup is near the shelf's far right corner",
        _corner_files(),
        "corner.bdd",
        "corner.run.json",
        "reach -- 1$",
        (
            "/objects/c:obj-cup/position/0=uniform(-0.35, 0.35)",
            "/objects/c:obj-cup/position/1=uniform(0.35, 0.75)",
        ),
    ),
}
CASES["corner3"] = replace(
    CASES["corner"],
    name="corner3",
    weakness="as corner, with the cup's height and the mount's x position searched too (4 parameters)",
    params=(
        *CASES["corner"].params,
        "/objects/c:obj-cup/position/2=uniform(0.78, 0.98)",
        "world:/robot/pose/xyz/0=uniform(-0.05, 0.05)",
    ),
)


def setup_case(case: Case, folder: Path) -> Path:
    """Write the case's project into ``folder`` (created); returns it."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in case.files.items():
        (folder / name).write_text(text, encoding="utf-8")
    return folder


def exsce_bdd() -> list[str]:
    return [sys.executable, "-m", "exsce.bdd.cli"]


def search(
    case: Case,
    folder: Path,
    method: str,
    budget: int,
    seed: int,
    out: Path,
    cache: Path,
    jobs: int = 2,
    timeout: float | None = None,
) -> dict[str, Any]:
    """One ``exsce-bdd search`` of the case (its project in ``folder``); its search.json with ``wall_s`` added."""
    cmd = [
        *exsce_bdd(),
        "search",
        str(folder / case.story),
        "--binding",
        str(folder / case.binding),
        "--target",
        "sim",
        "-n",
        case.scenario,
        *[a for p in case.params for a in ("--param", p)],
        "--method",
        method,
        "--budget",
        str(budget),
        "--seed",
        str(seed),
        "-j",
        str(jobs),
        "--cache-dir",
        str(cache),
        "-q",
        "-o",
        str(out),
    ]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    wall = time.monotonic() - t0
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"exsce-bdd search exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}")
    doc = json.loads((out / "search.json").read_text(encoding="utf-8"))
    doc["wall_s"] = wall
    return doc


def summary(doc: dict[str, Any]) -> dict[str, Any]:
    """What one search gave: found a failure?, evaluations up to the first, failed and error counts."""
    evs = doc["evaluations"]
    first = doc.get("first_failure")
    return {
        "found": first is not None,
        "to_first": None if first is None else int(first) + 1,
        "failed": sum(e["status"] == "failed" for e in evs),
        "errors": sum(e["status"] not in ("passed", "failed") for e in evs),
        "evaluations": len(evs),
        "smallest_margin": min((e["margin_norm"] for e in evs if e.get("margin_norm") is not None), default=None),
        "wall_s": round(doc["wall_s"], 2),
    }


def load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())


def scan(case: Case, folder: Path, n: int, work: Path, cache: Path, jobs: int) -> dict[str, Any]:
    """The failing fraction of the case's space from ``n`` scrambled-Sobol points."""
    doc = search(case, folder, "sobol", n, 1000, work / f"{case.name}-scan", cache, jobs)
    evs = doc["evaluations"]
    failed = sum(e["status"] == "failed" for e in evs)
    errors = sum(e["status"] not in ("passed", "failed") for e in evs)
    f = failed / len(evs)
    return {
        "points": len(evs),
        "failed": failed,
        "errors": errors,
        "fraction": f,
        "stderr": math.sqrt(f * (1 - f) / len(evs)),
        "wall_s": round(doc["wall_s"], 1),
        "failures": [e["values"] for e in evs if e["status"] == "failed"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="corner", help=f"comma-separated, of {', '.join(CASES)}")
    ap.add_argument("--methods", default="tpe,cmaes,sobol")
    ap.add_argument("--budget", type=int, default=24)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scan", type=int, default=512, help="points of the dense Sobol scan (0: skip)")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--work", type=Path, help="keep the projects and the search folders here")
    ap.add_argument("--json", type=Path, help="write every figure here")
    args = ap.parse_args(argv)
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        ap.error(f"--cases: unknown {', '.join(unknown)} (known: {', '.join(CASES)})")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    tmp = None
    if args.work is None:
        tmp = tempfile.TemporaryDirectory(prefix="search-bench-")
        work = Path(tmp.name)
    else:
        work = args.work.resolve()
        work.mkdir(parents=True, exist_ok=True)
    cache = work / "cache"
    results: dict[str, Any] = {"cpu": cpu(), "cores": os.cpu_count(), "load_before": load(), "cases": {}}
    t_start = time.monotonic()
    rows = []
    try:
        for name in names:
            case = CASES[name]
            folder = setup_case(case, work / name)
            res: dict[str, Any] = {"weakness": case.weakness, "params": list(case.params), "runs": {}}
            results["cases"][name] = res
            if args.scan:
                sc = scan(case, folder, args.scan, work, cache, args.jobs)
                res["scan"] = sc
                print(
                    f"{name}: true failing fraction {sc['fraction']:.2%} ± {sc['stderr']:.2%} "
                    f"({sc['failed']}/{sc['points']} Sobol points failed, {sc['errors']} errors, {sc['wall_s']} s)",
                    flush=True,
                )
            for method in methods:
                runs = []
                for seed in range(args.seeds):
                    out = work / f"{name}-{method}-{seed}"
                    s = summary(search(case, folder, method, args.budget, seed, out, cache, args.jobs))
                    runs.append(s)
                    print(
                        f"  {name} {method} seed {seed}: "
                        + (f"first failure at evaluation {s['to_first']}" if s["found"] else "no failure")
                        + f", {s['failed']} failed, smallest margin {s['smallest_margin']:+.3g}, {s['wall_s']} s",
                        flush=True,
                    )
                res["runs"][method] = runs
                found = [r for r in runs if r["found"]]
                med = statistics.median(r["to_first"] for r in found) if found else None
                chance = None
                if "scan" in res:
                    chance = 1 - (1 - res["scan"]["fraction"]) ** args.budget
                rows.append(
                    (
                        name,
                        args.budget,
                        method,
                        f"{len(found)}/{len(runs)}",
                        med,
                        statistics.median(r["wall_s"] for r in runs),
                        chance,
                    )
                )
    finally:
        results["load_after"] = load()
        results["total_s"] = round(time.monotonic() - t_start, 1)
        if args.json:
            args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        if tmp is not None:
            tmp.cleanup()
    print()
    print(
        "| case | budget | method | seeds that found a failure | median evaluations to the first | median s per search | uniform draws would (1 − (1 − f)^budget) |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, budget, method, found, med, wall, chance in rows:
        m = "–" if med is None else f"{med:g}"
        c = "–" if chance is None else f"{chance:.0%}"
        print(f"| {name} | {budget} | {method} | {found} | {m} | {wall:.1f} | {c} |")
    for name, res in results["cases"].items():
        if "scan" in res:
            sc = res["scan"]
            print(
                f"{name}: true failing fraction {sc['fraction']:.2%} ± {sc['stderr']:.2%} ({sc['points']} Sobol points)"
            )
    print(
        f"CPU: {results['cpu']}, {results['cores']} cores; load average {results['load_before']} before, {results['load_after']} after; total {results['total_s']} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
