"""benchmarks/search_bench.py (issue 26): its planted-weakness cases are valid search spaces, and one short search
of the corner case runs and is steered towards the wall corner (the full benchmark: benchmarks/README.md, "Search").

The search runs the sim target (a build of the controllers into a fresh cache, then 8 reaches): 14 s measured
on 2 shared cores (load average 5), 22 s for the file.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from exsce.bdd.search.points import load_base, resolve
from exsce.bdd.search.space import parse_parameter

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import search_bench as sb


@pytest.mark.parametrize("name", sorted(sb.CASES))
def test_case_setup_is_a_valid_search_space(tmp_path: Path, name: str) -> None:
    case = sb.CASES[name]
    folder = sb.setup_case(case, tmp_path / name)
    assert sorted(p.name for p in folder.iterdir()) == sorted(case.files)
    base = load_base(folder / case.binding)
    params = resolve([parse_parameter(p, "--param") for p in case.params], base)
    assert 2 <= len(params) <= 4
    assert base.world_doc is not None and base.world_doc["floorplan"] == "corner.floorplan"


def test_one_corner_search_runs_and_heads_for_the_corner(tmp_path: Path) -> None:
    case = sb.CASES["corner"]
    folder = sb.setup_case(case, tmp_path / "corner")
    out = tmp_path / "out"
    doc = sb.search(case, folder, "tpe", 8, 0, out, tmp_path / "cache", jobs=2, timeout=300)
    evs = doc["evaluations"]
    assert len(evs) == 8
    assert {e["status"] for e in evs} <= {"passed", "failed"}
    assert all(e["clause"] == "keeps_distance" and e["margin_norm"] is not None for e in evs)
    s = sb.summary(doc)
    assert s["evaluations"] == 8 and s["errors"] == 0
    assert s["found"] == (doc["first_failure"] is not None)
    # the margin is the clearance to the walls: smaller for the cups nearer the corner at (0.35, 0.75)
    near = sorted(evs, key=lambda e: math.hypot(0.35 - e["values"][0], 0.75 - e["values"][1]))
    assert near[0]["margin_norm"] < near[-1]["margin_norm"]
    assert json.loads((out / "search.json").read_text())["budget"] == 8
