"""``has config <name> = <value>`` (issue 23, item 5): the binding's ``configs`` maps a story's config names to
run-time parameters; a Given sets one for the run within its valid range (bounds just inside and just outside), a
Then compares the value in force; unmapped names, absent agents and several agents are undefined with their
reason; a bad ``configs`` section is a bad input listing every problem. A scripted driver records the run plan, so
the tests see exactly what the behaviours ask the target for (the MuJoCo run: tests/test_lab_isaac_example.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.binding import load_binding
from exsce.bdd.run.jobs import Job
from exsce.bdd.run.predicates import ClauseFailed
from exsce.bdd.run.world import AgentNotInWorld, open_world
from exsce.bdd.steps import Iri, Quantity, UndefinedPredicate
from exsce.errors import UsageError

from bdd_support import PlanDriver

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "lab-isaac"
LAB = "https://secorolab.github.io/models/environments/secorolab/"
AGN = "https://secorolab.github.io/models/agents/isaac-sim/"


def lab(name: str) -> Iri:
    return Iri(f"lab:{name}", LAB + name)


def agn(name: str) -> Iri:
    return Iri(f"isaac-agn:{name}", AGN + name)


PANDA = agn("panda")


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    f = tmp_path_factory.mktemp("config")
    for name in ("lab-isaac.world.json", "lab.floorplan", "lab-isaac.run.json"):
        shutil.copy(EXAMPLE / name, f / name)
    spec = json.loads((f / "lab-isaac.run.json").read_text())
    spec["configs"]["isaac-agn:panda"]["slow speed"] = {"parameter": "pose-speed", "min": 0.05, "max": 0.2}
    spec["configs"]["isaac-agn:panda"]["gripper speed"] = "grip-speed"
    (f / "narrow.run.json").write_text(json.dumps(spec))
    return f


def world(folder: Path, target: str = "mujoco", binding: str = "narrow.run.json") -> Any:
    job = Job(
        str(folder / "x.feature"), 1, "s", target, str(folder / binding), None, str(folder / "w"), str(folder / "c")
    )
    return open_world(job, driver=PlanDriver())


def last(w: Any) -> dict[str, Any]:
    return w.clauses[-1]


def test_given_speed_sets_the_pose_ramp_of_every_reach_and_grip_segment(folder: Path) -> None:
    w = world(folder)
    w.has_config(target=PANDA, name="speed", value=0.5, suffix="within-before", horizon=1.0, before=lab("e"))
    assert last(w)["status"] == "passed" and last(w)["bound"] == "(0, 0.5] m/s"  # max 0.5 inclusive: just inside
    w.pick_place(agn=PANDA, obj=(lab("obj-cube1"),), ws=(lab("ws-bin1"),))
    w.begin_step("then")
    w.has_config(target=PANDA, name="speed", value=0.5)  # a Then compares the value in force
    with pytest.raises(ClauseFailed, match=r"config 'speed' \(pose-speed\) is 0.5 m/s, not 0.4 m/s"):
        w.has_config(target=PANDA, name="speed", value=0.4)
    w.finish()
    (plan,) = w.driver.plans
    assert len(plan.segments) == 8
    assert all(s.runtime == {"pose-speed": 0.5} for s in plan.segments)


def test_speed_bounds_just_inside_and_just_outside(folder: Path) -> None:
    for value, ok in ((0.5, True), (0.5 + 1e-9, False), (1e-9, True), (0.0, False), (-0.1, False)):
        w = world(folder)
        if ok:
            w.has_config(target=PANDA, name="speed", value=value)
            assert w.config_values == {"pose-speed": value}
        else:
            with pytest.raises(ClauseFailed, match=r"outside its valid range \(0, 0.5\] m/s") as exc:
                w.has_config(target=PANDA, name="speed", value=value)
            assert exc.value.measured == value and w.config_values == {}
    # the binding's min narrows the parameter's range (inclusive)
    for value, ok in ((0.05, True), (0.05 - 1e-9, False), (0.2, True), (0.2 + 1e-9, False)):
        w = world(folder)
        if ok:
            w.has_config(target=PANDA, name="slow speed", value=Quantity(value, "m/s"))
        else:
            with pytest.raises(ClauseFailed, match=r"\[0.05, 0.2\] m/s"):
                w.has_config(target=PANDA, name="slow speed", value=value)


def test_gripper_force_and_speed_are_bounded_by_the_gripper(folder: Path) -> None:
    w = world(folder)
    g = w.world.gripper
    w.has_config(target=PANDA, name="gripper force", value=g.max_force)
    with pytest.raises(ClauseFailed, match=rf"outside its valid range \(0, {g.max_force:g}\] N"):
        w.has_config(target=PANDA, name="gripper force", value=g.max_force * (1 + 1e-9))
    w.has_config(target=PANDA, name="gripper force", value=12.5)
    w.has_config(target=PANDA, name="gripper speed", value=g.max_speed)
    with pytest.raises(ClauseFailed, match="grip-speed"):
        w.has_config(target=PANDA, name="gripper speed", value=g.max_speed * 1.001)
    w.pick(agn=PANDA, obj=lab("obj-cube2"))
    w.finish()
    above, _, close, _ = w.driver.plans[0].segments
    assert close.gripper == (g.closed, g.max_speed, 12.5)  # the close: the configured force limit and speed
    assert above.gripper == (g.open, g.max_speed, g.max_force)


def test_a_then_without_a_given_compares_the_default(folder: Path) -> None:
    w = world(folder)
    w.begin_step("then")
    w.has_config(target=PANDA, name="speed", value=0.15)  # main's default ramp speed (targets/sim/README.md)
    w.has_config(target=PANDA, name="gripper force", value=w.binding.tolerances["grip_force"])
    with pytest.raises(ClauseFailed):
        w.has_config(target=PANDA, name="speed", value=0.5)


def test_undefined_with_the_reason(folder: Path) -> None:
    w = world(folder)
    with pytest.raises(UndefinedPredicate, match=r"config 'acceleration' of isaac-agn:panda is not mapped"):
        w.has_config(target=PANDA, name="acceleration", value=1.0)
    with pytest.raises(UndefinedPredicate, match="not a number in m/s"):
        w.has_config(target=PANDA, name="speed", value="fast")
    with pytest.raises(UndefinedPredicate, match="unit"):
        w.has_config(target=PANDA, name="speed", value=Quantity(5, "cm"))
    with pytest.raises(AgentNotInWorld, match="binds isaac-agn:ur10 to null"):
        w.has_config(target=agn("ur10"), name="speed", value=0.5)
    with pytest.raises(UndefinedPredicate, match="agent isaac-agn:mir is not bound"):
        w.has_config(target=agn("mir"), name="speed", value=0.5)
    assert [c.get("decides") for c in w.clauses] == [None, None, None, True, None]
    # the sim target applies the ramp speed, not the gripper's parameters (it simulates no objects)
    s = world(folder, target="sim")
    s.has_config(target=PANDA, name="speed", value=0.2)
    with pytest.raises(UndefinedPredicate, match="the sim target does not apply grip-force"):
        s.has_config(target=PANDA, name="gripper force", value=10.0)
    # after a behaviour a Given cannot change the run any more
    w.pick(agn=PANDA, obj=lab("obj-cube2"))
    w.begin_step("given")
    with pytest.raises(UndefinedPredicate, match="must come before every behaviour"):
        w.has_config(target=PANDA, name="speed", value=0.2)


def test_several_agents_acting_together_are_undefined_because_a_world_holds_one_robot(folder: Path) -> None:
    w = world(folder)
    pair = (agn("panda"), agn("ur10"))
    with pytest.raises(AgentNotInWorld, match=r"a world holds one robot: 2 agents act together"):
        w.pick_place(agn=pair, obj=lab("obj-cube1"), ws=lab("ws-table"))
    assert last(w)["decides"] is True


def test_a_bad_configs_section_lists_every_problem(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = json.loads((folder / "lab-isaac.run.json").read_text())
    spec["configs"] = {
        "isaac-agn:panda": {
            "speed": "ramp",
            "force": {"parameter": "grip-force", "min": 20, "max": 10},
            "slow": {"parameter": "pose-speed", "max": -1, "unit": "m/s"},
            "x": 3,
        },
        "lab:obj-cube1": {"mass": "grip-force"},
    }
    spec["events"] = {"tmpl:evt-pick-end": "lifted"}
    bad = folder / "bad.run.json"
    bad.write_text(json.dumps(spec))
    with pytest.raises(UsageError) as exc:
        load_binding(bad)
    text = "\n".join(f"{p.node}: {p.message}" for p in exc.value.problems)
    for part in (
        "configs.isaac-agn:panda.speed.parameter: unknown run-time parameter 'ramp'",
        "configs.isaac-agn:panda.force: min 20 is above max 10",
        "configs.isaac-agn:panda.slow.max: must be a number > 0",
        "configs.isaac-agn:panda.slow.unit: unknown key",
        "configs.isaac-agn:panda.x: must be a parameter name",
        "configs.lab:obj-cube1: not an agent of the binding's agents",
        "events.tmpl:evt-pick-end: unknown milestone 'lifted'",
    ):
        assert part in text, text
    # the runner refuses it before any job: exit 2, every problem named, no report written
    files = [EXAMPLE / d for d in ("templates", "variations", "scenes", "environments", "agents")]
    out = folder / "report"
    code = bdd_main(["run", *map(str, files), "--binding", str(bad), "--target", "mujoco", "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert "unknown run-time parameter 'ramp'" in err and "unknown milestone 'lifted'" in err
