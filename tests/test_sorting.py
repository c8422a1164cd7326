"""Sorting as a sequence of pick-and-place (issue 23, item 6; the published sorting template): the assignment of
objects to workspaces by kind, their slots, the gripper turned across the slots, the run plan a sorting When
queues, and *are sorted into* failing when the objects did not move or a kind is split. The MuJoCo run of a
sorting row: tests/test_lab_isaac_example.py."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exsce.bdd.run.jobs import Job
from exsce.bdd.run.predicates import ClauseFailed
from exsce.bdd.run.sorting import across_slots, assign, slot_offset, slots, sorted_problem
from exsce.bdd.run.world import open_world
from exsce.bdd.steps import AnyOf, Iri

from bdd_support import PlanDriver

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "lab-isaac"
LAB = "https://secorolab.github.io/models/environments/secorolab/"
PANDA = Iri("isaac-agn:panda", "https://secorolab.github.io/models/agents/isaac-sim/panda")


def lab(name: str) -> Iri:
    return Iri(f"lab:{name}", LAB + name)


def test_objects_of_one_kind_share_a_workspace_kinds_take_them_in_order() -> None:
    assert assign(["ball", "ball", "ball"], 2) == [0, 0, 0]
    assert assign(["ball", "cube", "ball"], 2) == [0, 1, 0]
    assert assign(["cube", "ball", "bottle"], 2) == [0, 1, 0]  # more kinds than workspaces: cycling
    assert slots([0, 1, 0]) == [(0, 2), (0, 1), (1, 2)]
    with pytest.raises(ValueError):
        assign(["ball"], 0)


def test_slots_divide_the_longer_side_and_the_gripper_closes_across_it() -> None:
    lo, hi = (-0.09, -0.14, 0.0), (0.09, 0.14, 0.2)  # longer along y
    offs = [slot_offset(lo, hi, (k, 3)) for k in range(3)]
    np.testing.assert_allclose([o[1] for o in offs], [-0.28 / 3, 0.0, 0.28 / 3], atol=1e-12)
    assert all(o[0] == 0 and o[2] == 0 for o in offs)
    np.testing.assert_allclose(slot_offset(lo, hi, (0, 1)), 0.0)
    down = np.diag([1.0, -1.0, -1.0])  # z down, closing along world y: along the slots -> turned a quarter
    turned = across_slots(down, np.array([0.0, 1.0, 0.0]))
    assert abs(turned[:, 1] @ [0, 1, 0]) < 1e-12 and turned[:, 2] @ [0, 0, -1] == pytest.approx(1.0)
    assert np.linalg.det(turned) == pytest.approx(1.0)
    assert across_slots(down, np.array([1.0, 0.0, 0.0])) is down  # already across


def test_sorted_problem_names_a_split_kind_and_a_shared_workspace() -> None:
    assert sorted_problem(["ball", "ball", "cube"], [0, 0, 1], 2) == ""
    assert "balls are in 2 different workspaces" in sorted_problem(["ball", "ball", "cube"], [0, 1, 1], 2)
    assert "share a workspace" in sorted_problem(["ball", "cube"], [0, 0], 2)
    assert sorted_problem(["ball", "cube", "bottle"], [0, 1, 1], 2) == ""  # 3 kinds, 2 workspaces: one shared


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    f = tmp_path_factory.mktemp("sorting")
    for name in ("lab-isaac.world.json", "lab.floorplan", "lab-isaac.run.json"):
        shutil.copy(EXAMPLE / name, f / name)
    return f


def world(folder: Path) -> Any:
    job = Job(str(folder / "x.feature"), 1, "s", "mujoco", str(folder / "lab-isaac.run.json"), None, "w", "c")
    return open_world(job, driver=PlanDriver())


def test_a_sorting_when_queues_a_pick_and_place_per_object_into_slots(folder: Path) -> None:
    w = world(folder)
    objects = (lab("obj-ball1"), lab("obj-cube1"), lab("obj-ball2"))
    spaces = AnyOf((lab("ws-bin1"), lab("ws-bin2")))
    w.pick_place(agn=PANDA, obj=objects, ws=spaces, suffix="during", after=lab("a"), before=lab("b"))
    assert "ball1 → lab:ws-bin1, lab:obj-cube1 → lab:ws-bin2, lab:obj-ball2 → lab:ws-bin1" in w.clauses[-1]["message"]
    w.begin_step("then")
    with pytest.raises(ClauseFailed, match="lab:obj-ball1 is in none of"):  # the scripted run moves nothing
        w.sorted_into(obj=objects, ws=(lab("ws-bin1"), lab("ws-bin2")), suffix="after", after=lab("b"))
    (plan,) = w.driver.plans
    assert len(plan.segments) == 3 * 8
    assert plan.segments[0].start_event == LAB + "a" and plan.segments[-1].end_event == LAB + "b"
    # the balls' places: two slots of bin-1 (its inside along y, 0.28 m: at -0.28/4 and +0.28/4 from its centre)
    lowered = [np.array(s.pose_goal) for k, s in enumerate(plan.segments) if k % 8 == 5]
    mount = np.asarray(w.world.robot_mount)
    p = [(mount @ np.append(g[9:], 1.0))[:3] for g in lowered]
    assert p[0][1] == pytest.approx(0.45 - 0.07, abs=1e-9) and p[2][1] == pytest.approx(0.45 + 0.07, abs=1e-9)
    assert p[1][:2] == pytest.approx([0.3, 0.45], abs=1e-9)  # the cube alone in bin-2: its centre
    for g in (lowered[0], lowered[2]):  # the fingers close across the slots (world x), not along them
        closing = mount[:3, :3] @ np.array(g[:9]).reshape(3, 3, order="F")[:, 1]
        assert abs(closing[1]) < 1e-9
