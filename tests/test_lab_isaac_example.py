"""The published pick-and-place template with its Isaac variation (28 rows, shipped in examples/lab-isaac)
executed against the lab-isaac world on MuJoCo (issue 23, item 6).

The binding binds the template's ``isaac-agn:panda`` to the world's Gen3 + gripper (a user running the
template on their own robot binds the template's agent to it) and ``ur10`` to null: the panda rows execute,
the ur10 rows are undefined with that reason. Three rows run here (two executed, one undefined; the whole 28
are a documented command with measured figures in the example's README). Evidence is MuJoCo's: the object's
simulated position ends inside the bin as the shipped ``bin`` object's shapes bound it, lifted on the way. A
Given ``has config speed`` changes the ramp of a real MuJoCo reach: the end frame's measured speed stays at it.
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
from exsce.bdd.run.jobs import Job
from exsce.bdd.run.world import open_world
from exsce.bdd.steps import Iri, Point
from exsce.env.world.objects import load_object

from conftest import reference

pytest.importorskip("mujoco")
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "lab-isaac"
SHIPPED = {
    "templates/pickplace.tmpl.json": ("templates", "pickplace.tmpl.json"),
    "variations/pickplace-secorolab-isaac.var.json": ("variations", "pickplace-secorolab-isaac.var.json"),
    "scenes/secorolab-env.scene.json": ("scenes", "secorolab-env.scene.json"),
    "scenes/isaac-agents.scene.json": ("scenes", "isaac-agents.scene.json"),
    "environments/secorolab.env.json": ("environments", "secorolab.env.json"),
    "agents/isaac-sim.agn.json": ("agents", "isaac-sim.agn.json"),
}
INPUTS = ("templates", "variations", "scenes", "environments", "agents")
INSTANCE = {"obj-ball1": "ball-1", "obj-cube1": "cube-1"}
BIN = {"ws-bin1": "bin-1", "ws-bin2": "bin-2"}


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("lab-isaac") / "lab-isaac"
    shutil.copytree(EXAMPLE, folder)
    return folder


@pytest.fixture(scope="module")
def rows(example: Path) -> tuple[int, dict[str, Any]]:
    # -- 1: ball1 -> bin1 (panda); -- 2: the same for ur10; -- 15: cube1 -> bin2 (panda)
    out = example.parent / "report"
    args = ["run", *(str(example / d) for d in INPUTS), "--binding", str(example / "lab-isaac.run.json")]
    cache = ["--cache-dir", str(example.parent / "cache")]
    code = bdd_main([*args, "--target", "mujoco", "-n", r" -- (1|2|15)$", *cache, "-o", str(out), "-j", "2", "-q"])
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    return code, {r["job"]["scenario"].split("-- ")[-1]: r for r in results}


def test_shipped_models_are_the_published_ones() -> None:
    for local, parts in SHIPPED.items():
        published = reference("bdd", "models-secorolab-bdd", *parts)
        assert (EXAMPLE / local).read_bytes() == published.read_bytes(), f"examples/lab-isaac/{local} differs"


def test_the_variation_has_28_rows_half_of_them_for_the_ur10(tmp_path: Path) -> None:
    code = bdd_main(["gherkin", *(str(EXAMPLE / d) for d in INPUTS), "-o", str(tmp_path / "g")])
    assert code == 0
    text = (tmp_path / "g" / "var_us-pickplace.feature").read_text()
    whens = [line for line in text.splitlines() if line.strip().startswith("When ")]
    assert len(whens) == 28
    assert sum('"isaac-agn:panda" picks' in w for w in whens) == 14
    assert sum('"isaac-agn:ur10" picks' in w for w in whens) == 14


def _bin_inside(instance: str, p: np.ndarray) -> bool:
    """Whether world point ``p`` lies inside the bin ``instance`` of the shipped world, by the bin's own shapes
    (its floor box and walls), not by the binding's workspace numbers."""
    world = json.loads((EXAMPLE / "lab-isaac.world.json").read_text())
    (inst,) = [o for o in world["objects"] if o["name"] == instance]
    x, y, z = inst["pose"]["xyz"]
    c, s = math.cos(inst["pose"]["rpy"][2]), math.sin(inst["pose"]["rpy"][2])
    d = np.asarray(p) - [x, y, z]
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    b = load_object("bin")
    joint = {j.child: j.placement.matrix() for j in b.model.joints}
    boxes = []
    for sh in b.shapes:
        pose = joint.get(sh.body, np.eye(4)) @ sh.pose
        half = np.asarray(sh.size) / 2
        boxes.append((pose[:3, 3] - half, pose[:3, 3] + half))
    floor = max(hi[2] for lo, hi in boxes if lo[2] <= 1e-12)
    walls = [(lo, hi) for lo, hi in boxes if lo[2] > 1e-12]
    inner_lo = [max(hi[k] for lo, hi in walls if hi[k] < 0) for k in (0, 1)]
    inner_hi = [min(lo[k] for lo, hi in walls if lo[k] > 0) for k in (0, 1)]
    return bool(np.all(local[:2] > inner_lo) and np.all(local[:2] < inner_hi) and floor - 0.002 < local[2] < 0.1)


@pytest.mark.parametrize(("row", "obj", "ws"), [("1", "obj-ball1", "ws-bin1"), ("15", "obj-cube1", "ws-bin2")])
def test_panda_rows_pick_and_place_into_the_bin_by_mujocos_poses(rows, row: str, obj: str, ws: str) -> None:
    code, jobs = rows
    assert code == 1 and set(jobs) == {"1", "2", "15"}  # 1: the ur10 row is undefined
    r = jobs[row]
    assert r["status"] == "passed", r["reason"]
    hooks = [(c["hook"], c["status"]) for c in r["record"]["clauses"]]
    assert ("is_held", "passed") in hooks and ("string_template", "passed") in hooks  # both workspaces free
    assert [s for h, s in hooks if h == "located_at"] == ["passed", "passed"]
    ev = r["record"]["events"]
    # the binding's events: the template's pick end at the lift's end, its place end when the object is set down
    assert 0 < ev["tmpl:evt-pick-end"] < ev["tmpl:evt-place-end"] < ev["run-end"]
    sig = load_signals(r)
    key = next(k[:-2] for k in sig if k.startswith(f"objpos_{INSTANCE[obj]}") and k.endswith("_z"))
    xyz = np.array([sig[f"{key}_{a}"] for a in "xyz"]).T
    assert xyz[:, 2].max() - xyz[0, 2] > 0.1  # lifted off the table
    assert _bin_inside(BIN[ws], xyz[-1]), xyz[-1]
    assert not _bin_inside(BIN[ws], xyz[0])


def test_ur10_rows_are_undefined_not_in_this_world(rows) -> None:
    _, jobs = rows
    r = jobs["2"]
    assert r["status"] == "undefined"
    assert (
        "agent isaac-agn:ur10 is not in world lab-isaac" in r["reason"]
        and "binds isaac-agn:ur10 to null" in (r["reason"])
    )


def test_given_speed_sets_the_ramp_of_a_mujoco_reach(example: Path, rows) -> None:
    """The end frame's speed measured over MuJoCo's recorded joint positions stays at the configured 0.05 m/s
    (main's default is 0.15 m/s), and the 0.15 m reach takes at least 0.15 / 0.05 = 3 s."""
    job = Job(
        str(example / "x.feature"),
        1,
        "speed",
        "mujoco",
        str(example / "lab-isaac.run.json"),
        None,
        str(example.parent / "speed-work"),
        str(example.parent / "cache"),
    )
    w = open_world(job)
    panda = Iri("isaac-agn:panda", "https://secorolab.github.io/models/agents/isaac-sim/panda")
    w.has_config(target=panda, name="speed", value=0.05)
    ee0 = w.kin.ee_world(np.array([w.q0]))[0]
    goal = Point(tuple(float(v) for v in ee0 + np.array([0.0, 0.0, 0.15])), "m", Iri("world", "world"))
    w.reach(agn=panda, obj=goal, suffix="during", after=Iri("a", "a"), before=Iri("b", "b"))
    w.begin_step("then")
    w.has_config(target=panda, name="speed", value=0.05)
    record = w.finish()
    assert record.get("error") is None, record
    rec = w.recording
    ee = w.kin.ee_world(rec.q, rec.base)
    speed = np.linalg.norm(np.diff(ee, axis=0), axis=1) / np.diff(rec.t)
    assert 0.04 < float(np.percentile(speed, 99)) < 0.06, float(speed.max())
    assert rec.events["b"] - rec.events["a"] >= 3.0
    assert np.linalg.norm(ee[-1] - (ee0 + np.array([0.0, 0.0, 0.15]))) < 0.01


@pytest.mark.parametrize("variant", ["pass", "fail"])
def test_two_kinovas_carrying_a_tray_are_undefined_a_world_holds_one_robot(tmp_path: Path, variant: str) -> None:
    """The grc-demo variations (issue 23, item 5): two kinovas carry a tray, each with ``has config speed``. The
    world holds one robot, so the row is undefined with that reason: its config Givens name agents the binding
    binds to null, and its When names two agents acting together. Nothing is simulated."""
    spec = json.loads((EXAMPLE / "lab-isaac.run.json").read_text())
    spec["world"] = str(EXAMPLE / "lab-isaac.world.json")
    spec["objects"]["lab:obj-tray"] = {"position": [0.0, 0.5, 0.75], "frame": "world"}  # not in this world
    binding = tmp_path / "grc.run.json"
    binding.write_text(json.dumps(spec))
    files = [
        reference("bdd", "models-secorolab-bdd", "templates", "pickplace.tmpl.json"),
        reference("bdd", "models-secorolab-bdd", "variations", f"pickplace-grc-demo-{variant}.var.json"),
        *(EXAMPLE / d for d in ("scenes", "environments", "agents")),
    ]
    out = tmp_path / "report"
    code = bdd_main(["run", *map(str, files), "--binding", str(binding), "--target", "mujoco", "-o", str(out), "-q"])
    (result,) = [json.loads(p.read_text()) for p in (out / "jobs").glob("*.json")]
    assert code == 1 and result["status"] == "undefined"
    assert "isaac-agn:kinova1 is not in world lab-isaac" in result["reason"] and "holds one robot" in result["reason"]
    clauses = {c["hook"]: c for c in result["record"]["clauses"]}
    assert clauses["pick_place"]["status"] == "undefined" and clauses["pick_place"]["decides"]
    assert clauses["pick_place"]["message"].startswith("a world holds one robot: 2 agents act together here")
    assert "artifacts" not in result["record"] or not result["record"]["artifacts"]  # nothing ran


def test_sorting_row_sorts_three_cubes_into_one_bin_side_by_side(example: Path) -> None:
    """The sorting template (its corrected copy, examples/lab-isaac/sorting) row 63: the panda (the Gen3) sorts
    cube1..3 from the table into the bins; one kind, so one bin, three slots. Passed; by MuJoCo's poses every
    cube ends inside bin-1 by the bin's shapes, the cubes apart (no two closer than a cube's 5 cm)."""
    out = example.parent / "sorting-report"
    args = ["run", *(str(example / d) for d in ("sorting", "scenes", "environments", "agents"))]
    args += ["--binding", str(example / "lab-isaac.run.json"), "--cache-dir", str(example.parent / "cache")]
    code = bdd_main([*args, "--target", "mujoco", "-n", r" -- 63$", "-o", str(out), "-q"])
    (r,) = [json.loads(p.read_text()) for p in (out / "jobs").glob("*.json")]
    assert code == 0 and r["status"] == "passed", r["reason"]
    hooks = {c["hook"]: c for c in r["record"]["clauses"]}
    assert (
        "cube1 → lab:ws-bin1, lab:obj-cube2 → lab:ws-bin1, lab:obj-cube3 → lab:ws-bin1"
        in hooks["pick_place"]["message"]
    )
    assert hooks["sorted_into"]["status"] == "passed" and hooks["moves_safely"]["status"] == "passed"
    sig = load_signals(r)
    final = []
    for inst in ("cube-1", "cube-2", "cube-3"):
        key = next(k[:-2] for k in sig if k.startswith(f"objpos_{inst}") and k.endswith("_z"))
        final.append(np.array([sig[f"{key}_{a}"][-1] for a in "xyz"]))
        assert _bin_inside("bin-1", final[-1]), (inst, final[-1])
    gaps = [np.linalg.norm(a[:2] - b[:2]) for i, a in enumerate(final) for b in final[i + 1 :]]
    assert min(gaps) > 0.05, gaps


def test_shipped_sorting_models_are_the_published_ones_with_the_one_documented_correction() -> None:
    var = reference("bdd", "models-secorolab-bdd", "variations", "sorting-secorolab-isaac.var.json")
    assert (EXAMPLE / "sorting" / "sorting-secorolab-isaac.var.json").read_bytes() == var.read_bytes()
    published = reference("bdd", "models-secorolab-bdd", "templates", "sorting.tmpl.json").read_text()
    old, new = '"variable": "var-forall-obj"', '"variable": "tmpl:var-forall-obj"'
    assert published.count(old) == 1
    assert (EXAMPLE / "sorting" / "sorting.tmpl.json").read_text() == published.replace(old, new)
