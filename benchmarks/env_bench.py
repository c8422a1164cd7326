"""exsce-env timings: all outputs of the largest published plan; 100 variants of hbrs on 2 cores.

Run: python benchmarks/env_bench.py  (needs ../shared/reference/floorplan for the largest plan)

The single plan is timed by wall clock and by this process's CPU time (the latter is what one idle core would
take; the two differ when the machine is shared).  The 1-minute load average is printed with the figures.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from exsce.env.geometry import build
from exsce.env.language import load_plan
from exsce.env.outputs import write_all
from exsce.env.variation import vary

REPO = Path(__file__).resolve().parents[1]
LARGEST = REPO.parent / "shared/reference/floorplan/v2-secorolab-FloorPlan-DSL/models/brsu_building_c_with_doors.fpm"
DATA = REPO / "tests/data/floorplan"


def main() -> None:
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        if LARGEST.exists():
            t0, c0 = time.perf_counter(), time.process_time()
            geom = build(load_plan(LARGEST), clip_openings=True)
            t1, c1 = time.perf_counter(), time.process_time()
            write_all(geom, Path(tmp) / "big")
            t2, c2 = time.perf_counter(), time.process_time()
            print(
                f"{LARGEST.name} ({len(geom.walls)} walls): parse+geometry {t1 - t0:.2f} s (cpu {c1 - c0:.2f} s), "
                f"all outputs {t2 - t1:.2f} s (cpu {c2 - c1:.2f} s), total {t2 - t0:.2f} s (cpu {c2 - c0:.2f} s)"
            )
        for build_too in (False, True):
            t0 = time.perf_counter()
            vary(
                DATA / "hbrs.floorplan",
                DATA / "hbrs_positive.variation",
                1,
                100,
                Path(tmp) / f"v{build_too}",
                2,
                build_too,
            )
            what = "written + built (all outputs)" if build_too else "written + validated"
            print(f"100 hbrs variants, 2 workers, {what}: {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
