"""The shipped door story (examples/kitchen/kitchen_door.bdd): the Gen3 pushes the door open in MuJoCo.

One sweep runs the story on mujoco and on sim: on mujoco the door must end up in its fully opened
state (the MuJoCo door joint, not a value the runner computed), on sim, which simulates no door, the
scenario must be undefined with the reason, never passed.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "examples" / "kitchen"


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("door-report")
    argv = [
        "run",
        str(KITCHEN / "kitchen_door.bdd"),
        "--binding",
        str(KITCHEN / "kitchen_door.run.json"),
        "--target",
        "mujoco,sim",
        "-o",
        str(out),
        "-j",
        "2",
        "-q",
    ]
    status = bdd_main(argv)
    assert status == 1  # sim cannot open doors: not everything passes
    by_target = {}
    for f in (out / "jobs").glob("*.json"):
        r = json.loads(f.read_text())
        by_target[r["job"]["target"]] = r
    assert set(by_target) == {"mujoco", "sim"}
    return by_target


def test_the_door_opens_fully_in_mujoco(results: dict[str, dict]) -> None:
    r = results["mujoco"]
    assert r["status"] == "passed", r.get("reason")
    door_state = [c for c in r["record"]["clauses"] if c["hook"] == "in_state"]
    assert [c["status"] for c in door_state] == ["passed", "passed"]
    # the Then clause: the door's joint came within the state tolerance of fully opened (1.6 rad)
    assert door_state[-1]["measured"] <= door_state[-1]["bound"] == 0.05
    # the door's hinge as MuJoCo simulated it, in the plotted signals: from closed to about 1.6 rad
    signals = load_signals(r)
    hinge = [k for k in signals if "door-1" in k]
    assert hinge, sorted(signals)
    angle = signals[hinge[0]]
    assert abs(angle[0]) < 1e-6 and max(angle) > 1.55


def test_the_door_is_undefined_on_sim(results: dict[str, dict]) -> None:
    r = results["sim"]
    assert r["status"] == "undefined"
    assert "open_door" in r["reason"] or "door" in r["reason"]
