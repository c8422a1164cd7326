"""Export time of worlds: load + check (load_world), MJCF text, SDF text, MuJoCo compile; median of N runs.

    python benchmarks/world_bench.py [-n 5]

The largest world is the published brsu_building_c world (tests/data/world/published-door.world.json: 43
spaces, the published door at its published pose) with the Gen3 mounted in it.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

import mujoco

from exsce.env.world import load_world, world_mjcf, world_sdf

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "world"
WORLDS = ["two.world.json", "published-door.world.json"]


def timed(fn, n):
    times, result = [], None
    for _ in range(n):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3, result


COLD = (
    "import sys, time; from pathlib import Path; from exsce.env.world import load_world; "
    "t = time.perf_counter(); load_world(Path(sys.argv[1])); print((time.perf_counter() - t) * 1e3)"
)


def cold_ms(path: Path) -> float:
    """``load_world`` once in a fresh process (imports done first): no per-process cache warm."""
    cmd = [sys.executable, "-c", COLD, str(path)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=120)
    return float(out.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-n", type=int, default=5)
    args = ap.parse_args()
    print("| world | walls | objects | load_world first | load_world | world_mjcf | world_sdf | MuJoCo compile |")
    print("|---|---|---|---|---|---|---|---|")
    for name in WORLDS:
        t_cold = cold_ms(DATA / name)
        t_load, world = timed(lambda name=name: load_world(DATA / name), args.n)
        t_mjcf, text = timed(lambda world=world: world_mjcf(world), args.n)
        t_sdf, _ = timed(lambda world=world: world_sdf(world), args.n)
        t_mj, _ = timed(lambda text=text: mujoco.MjModel.from_xml_string(text), args.n)
        walls, objs = len(world.geometry.walls), len(world.instances)
        cells = f"{t_cold:.0f} ms | {t_load:.0f} ms | {t_mjcf:.0f} ms | {t_sdf:.1f} ms | {t_mj:.0f} ms"
        print(f"| {world.name} | {walls} | {objs} | {cells} |")


if __name__ == "__main__":
    main()
