"""Pick-and-place success over seeded pose variations on the mujoco target (issue 23's robustness check).

    python benchmarks/pick_variation.py                 # 20 seeds x {cube, ball, bottle} = 60 runs, -j 2
    python benchmarks/pick_variation.py --seeds 5       # a quicker look

Each run is the shipped kitchen story's ``pick-place`` scenario (examples/kitchen/kitchen_pick.*: the Gen3 with
the parallel-jaw gripper picks the object from the table and places it on the tray) in a world of its own: the
object under test moved by a seeded offset of up to ±5 cm in x and y and turned by a random yaw (uniform, numpy's
``default_rng(seed)``), the story's other free object moved to the table's far corner, out of the way. The cube and
the ball are the story's ``k:obj-cup`` (its instance ``cup-1`` made a shipped ``cube`` or ``ball``), the bottle its
``k:obj-bottle``. The worlds go to one ``exsce-bdd run --world W …`` per object kind.

Prints the CPU, the pass rate per object and overall (the issue's aim: at least 95 % of the 60 runs), and every
failure with its cause, read off the clauses MuJoCo's data decided: *missed* (the pads never touched the object:
``is held by`` measured "no grasp"), *slipped* (it left the pads or drifted from the TCP: "released" or a drift
over the bound; with the drop detector's fall when there is one), *collided* (``moves safely`` failed on a
contact), *misplaced* (``is located at`` the tray failed: the object is not on it), *no grasp* (the pick failed
before running), otherwise the first failed clause's message.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from pick_bench import cpu  # noqa: E402

KITCHEN = ROOT / "examples" / "kitchen"
FILES = ("kitchen_pick.bdd", "kitchen_pick.scene", "kitchen_pick.run.json", "kitchen_pick.world.json")
FILES += ("kitchen.floorplan",)
#: object kind -> (world instance, shipped object, the story's scenario row)
KINDS = {"cube": ("cup-1", "cube", "1"), "ball": ("cup-1", "ball", "1"), "bottle": ("bottle-1", "bottle", "2")}
#: where the story's other free object waits (the table's far corner, away from the paths)
ASIDE = [-0.1, 0.78, 0.75]
OFFSET = 0.05  # m: the largest offset along x and along y
JOBS = 2


def variant(world: dict[str, Any], kind: str, seed: int) -> tuple[dict[str, Any], tuple[float, float, float]]:
    """The world with the object of ``kind`` moved and turned by the draw of ``seed``; (world, (dx, dy, yaw))."""
    instance, shipped, _ = KINDS[kind]
    rng = np.random.default_rng(seed)
    dx, dy = (float(v) for v in rng.uniform(-OFFSET, OFFSET, 2))
    yaw = float(rng.uniform(-math.pi, math.pi))
    out = json.loads(json.dumps(world))
    for obj in out["objects"]:
        if obj["name"] == instance:
            obj["object"] = shipped
            xyz = obj["pose"]["xyz"]
            obj["pose"] = {"xyz": [xyz[0] + dx, xyz[1] + dy, xyz[2]], "rpy": [0.0, 0.0, yaw]}
        elif obj.get("free"):
            obj["pose"] = {"xyz": list(ASIDE), "rpy": [0.0, 0.0, 0.0]}
    out["world"] = f"{world['world']}-{kind}-{seed}"
    return out, (dx, dy, yaw)


def cause(result: dict[str, Any]) -> str:
    """Why a run did not pass, from its clauses (see the module doc)."""
    if result["status"] == "passed":
        return ""
    failed = [c for c in result.get("record", {}).get("clauses", []) if c["status"] == "failed"]
    hooks = {c["hook"]: c for c in failed}
    if "pick_place" in hooks:
        return f"no grasp: {hooks['pick_place']['message']}"
    held = hooks.get("is_held")
    if held is not None:
        return ("missed: " if held["measured"] == "no grasp" else "slipped: ") + held["message"]
    if "moves_safely" in hooks and "contact" in hooks["moves_safely"]["message"]:
        return f"collided: {hooks['moves_safely']['message']}"
    if "located_at" in hooks:
        return f"misplaced: {hooks['located_at']['message']}"
    if failed:
        return f"{failed[0]['hook']}: {failed[0]['message']}"
    return f"{result['status']}: {result.get('reason', '')}"


def run_kind(folder: Path, kind: str, seeds: int, cache: Path) -> tuple[float, list[tuple[int, Any, dict]]]:
    """Write the worlds of ``kind``, run the story on them; (wall s, [(seed, offsets, result)])."""
    base = json.loads((folder / "kitchen_pick.world.json").read_text())
    draws = {}
    worlds = []
    for seed in range(seeds):
        world, draws[seed] = variant(base, kind, seed)
        path = folder / f"{kind}-{seed}.world.json"
        path.write_text(json.dumps(world, indent=2))
        worlds += ["--world", str(path)]
    row = KINDS[kind][2]
    out = folder / f"report-{kind}"
    cmd = [
        sys.executable, "-m", "exsce.bdd.cli", "run", str(folder / "kitchen_pick.bdd"),
        "--binding", str(folder / "kitchen_pick.run.json"), "--target", "mujoco", *worlds,
        "-n", f"pick-place -- {row}$", "-o", str(out), "--cache-dir", str(cache), "-j", str(JOBS), "-q",
    ]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=False, env={**os.environ, "PYTHONPATH": str(ROOT / "gen")})
    wall = time.perf_counter() - t0
    rows = []
    for p in sorted((out / "jobs").glob("*.json")):
        r = json.loads(p.read_text())
        seed = int(Path(str(r["job"].get("world", ""))).name.split(".")[0].rsplit("-", 1)[-1])
        rows.append((seed, draws[seed], r))
    return wall, sorted(rows, key=lambda x: x[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds per object kind (default 20)")
    ap.add_argument("--json", type=Path, help="also write every run's seed, offsets, status and cause here")
    args = ap.parse_args(argv)
    print(f"CPU: {cpu()} ({os.cpu_count()} cores), Python {platform.python_version()}, -j {JOBS}")
    total = passed = 0
    records = []
    with tempfile.TemporaryDirectory(prefix="exsce-pick-variation-") as tmp:
        folder = Path(tmp)
        for f in FILES:
            shutil.copy(KITCHEN / f, folder / f)
        cache = folder / "cache"
        print("| object | runs | passed | wall time |")
        print("|---|---|---|---|")
        failures = []
        for kind in KINDS:
            wall, rows = run_kind(folder, kind, args.seeds, cache)
            ok = sum(r["status"] == "passed" for _, _, r in rows)
            total, passed = total + len(rows), passed + ok
            print(f"| {kind} | {len(rows)} | {ok} | {wall:.1f} s |")
            for seed, (dx, dy, yaw), r in rows:
                why = cause(r)
                records.append({"kind": kind, "seed": seed, "dx": dx, "dy": dy, "yaw": yaw, "status": r["status"]})
                records[-1]["cause"] = why
                if why:
                    failures.append(f"{kind} seed {seed} (dx {dx:+.3f} m, dy {dy:+.3f} m, yaw {yaw:+.2f} rad): {why}")
    print(f"\npassed {passed} of {total} ({100.0 * passed / max(total, 1):.1f} %; aim >= 95 %)")
    for line in failures:
        print(f"- {line}")
    if args.json:
        args.json.write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
