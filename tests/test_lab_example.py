"""The published pick-and-place tutorial story (RobBDD ``pickplace.bdd`` with its ``lab.scene``, shipped in
examples/lab) executed against the shipped lab world on MuJoCo (issue 23, item 6).

The world holds one robot, the Gen3 with the shipped gripper (the story's ``kinova``); the binding binds the
story's ``panda`` and ``ur10`` to null, so their rows are undefined with that reason (not a preflight error,
not failed by a Given that describes their world). The kinova row picks the bottle from the table and places
it into the second bin: it passes — its ``is located at`` clauses, and the free-text
``pred("{robot} does not collide with {place_ws}")``, whose text the registry's ``does not collide with``
matches (no robot contact inside the bin's box, MuJoCo's contact points; the pads' with the bottle are the
behaviour's own). Evidence is MuJoCo's: the bottle's simulated position (``objpos_bottle-1/bottle_*``) ends inside
the bin's inside as the shipped ``bin`` object's shapes bound it (not the binding's workspace numbers), having
been lifted off the table on the way.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals
from exsce.env.world.objects import example_path, examples, load_object
from exsce.model.jsonld_export import dumps

from conftest import reference

pytest.importorskip("mujoco")
LAB = Path(__file__).resolve().parents[1] / "examples" / "lab"
FILES = ("pickplace.bdd", "lab.scene", "lab.run.json", "lab.world.json", "lab.floorplan")


def copy_example(folder: Path) -> Path:
    for f in FILES:
        shutil.copy(LAB / f, folder / f)
    return folder


def run(folder: Path, *argv: str) -> tuple[int, dict[str, Any]]:
    out = folder / "report"
    args = ["run", str(folder / "pickplace.bdd"), "--binding", str(folder / "lab.run.json"), "--target", "mujoco"]
    code = bdd_main([*args, *argv, "-o", str(out), "-j", "2", "-q"])
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    return code, {r["job"]["scenario"].split(":")[-1]: r for r in results}


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict[str, Any]]:
    # pickplace-table -- 3: the kinova row (bottle, table_ws -> container_2_ws); -- 1: a panda row
    return run(copy_example(tmp_path_factory.mktemp("lab")), "-n", r"pickplace-table -- [13]$")


def test_shipped_story_is_the_published_one():
    for f in ("pickplace.bdd", "lab.scene"):
        published = reference("bdd", "bdd-dsl-docs-models", f)
        assert (LAB / f).read_bytes() == published.read_bytes(), f"examples/lab/{f} differs from the published file"


def test_shipped_bin_is_up_to_date_and_an_open_box():
    assert example_path("bin").read_text() == dumps(examples()["bin"]), "regenerate: python -m exsce.env.world.objects"
    b = load_object("bin")
    assert b.model.dof == 0 and [s.kind for s in b.shapes] == ["box"] * 5
    lo, hi = _bounds(b)
    np.testing.assert_allclose(hi - lo, [0.3, 0.2, 0.1], atol=1e-12)  # outside
    inside_lo, inside_hi, floor = _inside(b)
    np.testing.assert_allclose(inside_hi - inside_lo, [0.28, 0.18], atol=1e-12)
    assert floor == pytest.approx(0.01)


def _placed(b: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each shape's (lo, hi) in the object frame (the walls' body sits on its fixed joint)."""
    joint = {j.child: j.placement.matrix() for j in b.model.joints}
    out = []
    for s in b.shapes:
        pose = joint.get(s.body, np.eye(4)) @ s.pose
        c, half = pose[:3, 3], np.asarray(s.size) / 2
        out.append((c - half, c + half))
    return out


def _bounds(b: Any) -> tuple[np.ndarray, np.ndarray]:
    boxes = _placed(b)
    return np.min([lo for lo, _ in boxes], axis=0), np.max([hi for _, hi in boxes], axis=0)


def _inside(b: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """The inside in plan (x, y lo/hi between the walls) and the floor's height, from the shapes."""
    boxes = _placed(b)
    floor = max(hi[2] for lo, hi in boxes if lo[2] <= 1e-12)
    walls = [(lo, hi) for lo, hi in boxes if lo[2] > 1e-12]
    xlo = max(hi[0] for lo, hi in walls if hi[0] < 0 and hi[1] - lo[1] > 0.1)
    xhi = min(lo[0] for lo, hi in walls if lo[0] > 0 and hi[1] - lo[1] > 0.1)
    ylo = max(hi[1] for lo, hi in walls if hi[1] < 0 and hi[0] - lo[0] > 0.1)
    yhi = min(lo[1] for lo, hi in walls if lo[1] > 0 and hi[0] - lo[0] > 0.1)
    return np.array([xlo, ylo]), np.array([xhi, yhi]), floor


def _in_bin(p: np.ndarray, instance: str) -> bool:
    """Whether world point ``p`` lies inside bin ``instance`` of the shipped world (the world file's pose)."""
    world = json.loads((LAB / "lab.world.json").read_text())
    (inst,) = [o for o in world["objects"] if o["name"] == instance]
    x, y, z = inst["pose"]["xyz"]
    yaw = inst["pose"]["rpy"][2]
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(p) - [x, y, z]
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    lo, hi, floor = _inside(load_object("bin"))
    return bool(np.all(local[:2] > lo) and np.all(local[:2] < hi) and floor - 0.002 < local[2] < 0.1)


def test_kinova_row_places_the_bottle_in_the_bin_by_mujocos_poses(lab):
    code, jobs = lab
    assert code == 1 and set(jobs) == {"pickplace-table -- 1", "pickplace-table -- 3"}  # 1: a row is undefined
    r = jobs["pickplace-table -- 3"]
    located = [c for c in r["record"]["clauses"] if c["hook"] == "located_at"]
    assert [c["status"] for c in located] == ["passed", "passed"]
    assert [c["bound"] for c in located] == ["lab-env:table_ws", "lab-env:container_2_ws"]
    assert r["status"] == "passed", r["reason"]
    (collide,) = [c for c in r["record"]["clauses"] if c["hook"] == "does_not_collide"]
    assert (
        collide["status"] == "passed" and "no contact of the robot inside lab-env:container_2_ws" in collide["message"]
    )
    sig = load_signals(r)
    pos = np.array([[v for v in sig[f"objpos_bottle-1/bottle_{a}"]] for a in "xyz"], dtype=float).T
    assert not _in_bin(pos[0], "bin-2") and _in_bin(pos[-1], "bin-2") and not _in_bin(pos[-1], "bin-1")
    assert pos[:, 2].max() > 0.75 + 0.08  # lifted off the table (by the 0.1 m clearance, less the sag)
    for other in ("red-cube-1", "blue-cube-1", "green-ball-1"):  # nothing else was touched
        key = next(k for k in sig if k.startswith(f"objpos_{other}/"))[: -len("_x")]
        start = [sig[f"{key}_{a}"][0] for a in "xyz"]
        end = [sig[f"{key}_{a}"][-1] for a in "xyz"]
        np.testing.assert_allclose(end, start, atol=2e-3)


def test_panda_row_is_undefined_because_the_world_holds_no_panda(lab):
    _, jobs = lab
    r = jobs["pickplace-table -- 1"]
    assert r["status"] == "undefined"
    assert r["reason"].startswith("pick_place: agent lab-env:panda is not in world lab: lab.run.json binds")
    hooks = {c["hook"]: c["status"] for c in r["record"]["clauses"]}
    assert hooks["scene_agents"] == "passed" and hooks["pick_place"] == "undefined"


def test_a_row_whose_given_fails_for_an_absent_agent_is_still_undefined(tmp_path):
    """cart -- 1: the panda moves the blue cube from container_1_ws, where it is not in this world: the failed
    Given is reported as a clause, the verdict is the absent agent."""
    code, jobs = run(copy_example(tmp_path), "-n", r"pickplace-cart -- 1$")
    (r,) = jobs.values()
    clauses = r["record"]["clauses"]
    assert next(c["status"] for c in clauses if c["hook"] == "located_at") == "failed"
    assert code == 1 and r["status"] == "undefined" and "lab-env:panda is not in world lab" in r["reason"]


@pytest.mark.parametrize(
    ("agents", "message"),
    [
        ({"lab-env:kinova": {"end_frame": None}, "lab-env:ur10": None}, "agent lab-env:panda ("),
        ({"lab-env:kinova": {"end_frame": None}, "lab-env:panda": None, "lab-env:ur10": 3}, "agents.lab-env:ur10"),
    ],
    ids=["unbound-agent", "not-null-nor-object"],
)
def test_unbound_agents_stay_preflight_errors(tmp_path, capsys, agents, message):
    folder = copy_example(tmp_path)
    spec = json.loads((folder / "lab.run.json").read_text())
    spec["agents"] = agents
    (folder / "lab.run.json").write_text(json.dumps(spec))
    code, jobs = run(folder, "-n", r"pickplace-table -- 1$")
    assert code == 2 and not jobs and message in capsys.readouterr().err
