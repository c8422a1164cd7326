"""Pick and place, executed (issue 23): the shipped kitchen pick-and-place story on the MuJoCo world — the
Gen3 with the shipped parallel-jaw gripper picks a cube and a bottle from the table and places them on the
tray, carried by friction and contact alone (no weld).

Evidence is MuJoCo's own: the objects' simulated positions (the mujoco main's ``objpose:`` columns, as
MuJoCo's qpos of their free joints) and the pads' contacts. Checked besides the verdicts: each object rose by
the pre-grasp clearance while held and ends inside the tray's box (the binding's numbers, here), the
gripper stopped on the object at the commanded force, and both pads touched it. Negative cases: a cube
whose friction cannot carry its weight slips out during the lift (``is held by`` fails, naming when), a
gripper closing on air (the binding's grasp beside the object) fails it too, an object wider than the stroke
fails the pick (its width against the stroke, before any simulation), and sim, which simulates no objects,
leaves the pick undefined.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exsce.bdd.cli import main as bdd_main

pytest.importorskip("mujoco")
REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"
TRAY = json.loads((KITCHEN / "kitchen_pick.run.json").read_text())["workspaces"]["k:ws-tray"]["box"]
CLEARANCE, GRIP_FORCE = 0.1, 40.0  # the binding's defaults (docs/scenarios.md)


def run(folder: Path, pattern: str, targets: str = "mujoco") -> dict[tuple[str, str], Any]:
    out = folder / "report"
    argv = ["run", str(folder / "kitchen_pick.bdd"), "--binding", str(folder / "kitchen_pick.run.json")]
    code = bdd_main([*argv, "--target", targets, "-n", pattern, "-o", str(out), "-j", "2", "-q"])
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    assert code in (0, 1) and results, f"exsce-bdd run exited {code}"
    return {(r["job"]["scenario"].split(":")[-1], r["job"]["target"]): r for r in results}


def copy_example(folder: Path) -> Path:
    for f in ("kitchen_pick.bdd", "kitchen_pick.scene", "kitchen_pick.run.json", "kitchen_pick.world.json"):
        shutil.copy(KITCHEN / f, folder / f)
    shutil.copy(KITCHEN / "kitchen.floorplan", folder / "kitchen.floorplan")
    return folder


@pytest.fixture(scope="module")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Any]:
    return run(copy_example(tmp_path_factory.mktemp("pick")), r"pick", "mujoco,sim")


def _clauses(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c["hook"]: c for c in r["record"]["clauses"]}


def _z(r: dict[str, Any], instance: str) -> np.ndarray:
    signals = r["record"]["signals"]
    key = next(k for k in signals if k.startswith(f"objpos_{instance}/") and k.endswith("_z"))
    return np.array(signals[key], dtype=float)


@pytest.mark.parametrize(("row", "instance"), [("1", "cup-1"), ("2", "bottle-1")])
def test_the_gen3_picks_the_object_and_holds_it_by_friction(shipped, row, instance) -> None:
    r = shipped[(f"pick -- {row}", "mujoco")]
    assert r["status"] == "passed", r["reason"]
    held = _clauses(r)["is_held"]
    assert held["status"] == "passed" and held["measured"] < 0.005  # it moved with the TCP (m)
    z = _z(r, instance)
    assert z[-1] - z[0] == pytest.approx(CLEARANCE, abs=0.01)  # lifted by the pre-grasp clearance
    signals = r["record"]["signals"]
    detected = np.array(signals["grip_detected"]) > 0.5
    assert detected[-1] and np.allclose(np.array(signals["grip_force"])[detected], -GRIP_FORCE, atol=1.0)


@pytest.mark.parametrize(("row", "instance"), [("1", "cup-1"), ("2", "bottle-1")])
def test_the_gen3_places_the_object_on_the_tray(shipped, row, instance) -> None:
    r = shipped[(f"pick-place -- {row}", "mujoco")]
    assert r["status"] == "passed", r["reason"]
    signals = r["record"]["signals"]
    end = np.array([signals[k][-1] for k in sorted(signals) if k.startswith(f"objpos_{instance}/")])
    lo, hi = np.array(TRAY["min"]), np.array(TRAY["max"])
    assert np.all(end[:2] > lo[:2]) and np.all(end[:2] < hi[:2])  # on the tray (x, y; MuJoCo's own pose)
    assert end[2] < lo[2] + 0.11  # resting on it, not held above
    assert np.array(signals["grip_q"])[-1] == pytest.approx(0.0425, abs=1e-3)  # released: the gripper open


def test_sim_leaves_the_pick_undefined(shipped) -> None:
    r = shipped[("pick -- 1", "sim")]
    assert r["status"] == "undefined" and "the sim target cannot run 'pick'" in r["reason"]


def _edit(folder: Path, objects: dict[str, dict[str, Any]], bound: dict[str, dict[str, Any]]) -> None:
    """Change world objects (by instance name) and binding objects (by key) of the example copy."""
    world = json.loads((folder / "kitchen_pick.world.json").read_text())
    for obj in world["objects"]:
        obj.update(objects.get(obj["name"], {}))
    (folder / "kitchen_pick.world.json").write_text(json.dumps(world))
    binding = json.loads((folder / "kitchen_pick.run.json").read_text())
    for key, extra in bound.items():
        binding["objects"][key].update(extra)
    (folder / "kitchen_pick.run.json").write_text(json.dumps(binding))


def test_is_held_fails_on_a_slipping_grasp_and_on_closing_on_air(tmp_path: Path) -> None:
    """The cup made heavy (0.5 kg) and slippery (friction 0.05): 2 pads × 40 N × 0.05 = 4 N < 4.9 N of weight,
    so it slides out while the arm lifts; the bottle's grasp overridden by the binding to 0.15 m beside its top:
    the gripper closes on air (nothing stops the fingers, no pad touches the bottle)."""
    folder = copy_example(tmp_path)
    _edit(folder, {"cup-1": {"mass": 0.5, "friction": 0.05}}, {"k:obj-bottle": {"grasp": {"position": [0.15, 0, 0.2]}}})
    runs = run(folder, r"k:pick -- [12]$")
    slip = runs[("pick -- 1", "mujoco")]
    held = _clauses(slip)["is_held"]
    assert slip["status"] == "failed" and held["status"] == "failed", slip["reason"]
    assert "k:obj-cup is not held after k:evt-picked" in held["message"]  # it slid out during the lift
    assert "never touches it" in held["message"] or "not in contact" in held["message"]
    z = _z(slip, "cup-1")
    assert z[-1] < z[0] + 0.02  # it did not go up with the hand
    air = runs[("pick -- 2", "mujoco")]
    held = _clauses(air)["is_held"]
    assert air["status"] == "failed" and held["status"] == "failed", air["reason"]
    assert "k:obj-bottle is not held after k:evt-picked" in held["message"], held["message"]
    signals = air["record"]["signals"]
    assert not np.any(np.array(signals["grip_detected"]) > 0.5)  # the fingers closed on nothing
    assert np.array(signals["grip_q"])[-1] < 0.002  # fully closed
    z = _z(air, "bottle-1")
    assert abs(z[-1] - z[0]) < 0.002  # the bottle stayed where it stood


def test_too_wide_an_object_fails_the_pick_with_its_width_and_the_stroke(tmp_path: Path) -> None:
    """The bottle made 0.1 m thick: wider than the 85 mm stroke. The pick fails before any simulation."""
    folder = copy_example(tmp_path)
    _edit(folder, {"bottle-1": {"size": [0.05, 0.2]}}, {})
    wide = run(folder, r"k:pick -- 2$")[("pick -- 2", "mujoco")]
    assert wide["status"] == "failed", wide["reason"]
    clause = _clauses(wide)["pick"]
    assert (
        "no grasp: bottle-1: 0.100 m across its cylinder, wider than the gripper's 0.085 m stroke" in clause["message"]
    )
    assert (clause["measured"], clause["bound"]) == (0.1, 0.085)
