"""The shipped kitchen stories through the real HIL chain (issue 23): ``exsce-bdd run --target kinova_gen3``
with the mock Gen3 simulating the job's world in MuJoCo (``exsce-hil up --world``).

Checked: a reach row of examples/kitchen/kitchen.bdd passes on kinova_gen3 (it was undefined there: the
gen3 ``main`` runs the Cartesian build with the sim main's pose ramp, ``--pose``), with the end frame within
the binding's ``near`` of the cup by the generated FPK of the logged joints. One job each, one build cache
per module (CI budget).
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main as bdd_main

pytest.importorskip("mujoco")
pytest.importorskip("zenoh")
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals")
REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"


def run(folder: Path, story: str, pattern: str, cache: Path) -> dict[str, Any]:
    """exsce-bdd run of ``story`` (copied into ``folder``) on kinova_gen3, the rows matching ``pattern``."""
    out = folder / "report"
    argv = ["run", str(folder / f"{story}.bdd"), "--binding", str(folder / f"{story}.run.json")]
    argv += ["--target", "kinova_gen3", "-n", pattern, "-o", str(out), "-j", "1", "-q", "--cache-dir", str(cache)]
    code = bdd_main(argv)
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    assert code in (0, 1) and results, f"exsce-bdd run exited {code}"
    return {r["job"]["scenario"].split(":")[-1]: r for r in results}


def copy_story(folder: Path, story: str) -> Path:
    """The example ``story`` (bdd, scene, world, floor plan) in ``folder``, its binding without the floor-plan
    variants (one job per row)."""
    for suffix in (".bdd", ".scene", ".world.json"):
        shutil.copy(KITCHEN / f"{story}{suffix}", folder / f"{story}{suffix}")
    shutil.copy(KITCHEN / "kitchen.floorplan", folder / "kitchen.floorplan")
    binding = json.loads((KITCHEN / f"{story}.run.json").read_text())
    binding.pop("variants", None)
    (folder / f"{story}.run.json").write_text(json.dumps(binding))
    return folder


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("hil-pick-cache")


def clauses(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c["hook"]: c for c in r["record"]["clauses"]}


def test_a_reach_row_passes_through_the_hil_chain(cache: Path, tmp_path: Path) -> None:
    binding = json.loads((KITCHEN / "kitchen.run.json").read_text())
    results = run(copy_story(tmp_path, "kitchen"), "kitchen", r"reach -- 1$", cache)
    r = results["reach -- 1"]
    c = clauses(r)
    assert r["status"] == "passed", (r.get("reason"), r["record"]["notes"])
    assert c["reach"]["status"] == "passed" and c["moves_safely"]["status"] == "passed"
    assert c["is_near"]["measured"] <= binding["tolerances"]["near"]
    assert any(n.startswith("kinova_gen3: chain ready") for n in r["record"]["notes"]), r["record"]["notes"]
    assert r["record"]["build"], "the job ran a build"
