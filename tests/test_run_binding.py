"""The binding file of executable scenarios: lookups by CURIE or IRI, and one line per problem."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from exsce.bdd.run.binding import load_binding, load_resolved
from exsce.bdd.steps import Iri
from exsce.errors import UsageError

DATA = Path(__file__).parent / "data" / "world"
K = "https://example.org/kitchen#"


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    for f in ("two.world.json", "two.floorplan"):
        shutil.copy(DATA / f, tmp_path / f)
    return tmp_path


def write(folder: Path, spec: dict, name: str = "run.json") -> Path:
    p = folder / name
    p.write_text(json.dumps(spec))
    return p


GOOD = {
    "binding": "two",
    "world": "two.world.json",
    "prefixes": {"k": K},
    "agents": {"k:gen3": {"end_frame": None}},
    "objects": {
        "k:cup": {"position": [0.5, 0.0, 0.3], "frame": "robot", "approach": [0, 0, 0.1]},
        "k:door": {"instance": "door-1"},
        f"{K}plate": {"position": [5.0, 4.0, 0.8]},
    },
    "workspaces": {"k:table": {"box": {"min": [0, 0, 0], "max": [1, 1, 1]}, "frame": "a"}},
    "configurations": {"k:home": [0, 0.3, 0, 1.2, 0, 0.8, 0]},
    "tolerances": {"near": 0.03},
}


def test_entities_by_curie_or_iri_in_world_coordinates(folder: Path) -> None:
    binding, world = load_resolved(write(folder, GOOD))
    assert binding.world_file == (folder / "two.world.json").resolve()
    cup = binding.find("objects", Iri("k:cup", K + "cup"))
    assert binding.find("objects", "k:cup") is cup and binding.find("objects", K + "cup") is cup
    # a feature whose prefix differs from the binding's finds the entity by its full IRI
    assert binding.find("objects", Iri("kit:cup", K + "cup")) is cup
    assert binding.find("objects", Iri("k:plate", K + "plate")).reach_point() == pytest.approx([5.0, 4.0, 0.8])
    # frame "robot": the mount (5.3, 4.2, 0) turned by yaw 0.5 → (5.3 + 0.5 cos 0.5, 4.2 + 0.5 sin 0.5, 0.3)
    assert cup.world_position == pytest.approx([5.3 + 0.5 * np.cos(0.5), 4.2 + 0.5 * np.sin(0.5), 0.3])
    assert cup.reach_point() == pytest.approx([5.3 + 0.5 * np.cos(0.5), 4.2 + 0.5 * np.sin(0.5), 0.4])
    door = binding.find("objects", "k:door")
    assert door.instance == "door-1" and door.world_position is not None
    table = binding.find("workspaces", "k:table")  # box in space a's frame, whose origin is (5, 4)
    assert table.contains(np.array([5.5, 4.5, 0.5])) and not table.contains(np.array([4.5, 4.5, 0.5]))
    assert binding.find("configurations", "k:home") == (0, 0.3, 0, 1.2, 0, 0.8, 0)
    assert binding.tolerances["near"] == 0.03 and binding.tolerances["goal_time"] == 10.0
    assert binding.controllers["move"] == {"controller": "pd"}
    assert binding.find("objects", "k:nothing") is None
    assert world.name == "two-rooms"


def test_a_world_override_replaces_the_bindings_world(folder: Path) -> None:
    other = folder / "variant"
    other.mkdir()
    for f in ("two.world.json", "two.floorplan"):
        shutil.copy(DATA / f, other / f)
    binding = load_binding(write(folder, GOOD), world=other / "two.world.json")
    assert binding.world_file == (other / "two.world.json").resolve()


def problems(path: Path, world: Path | None = None) -> list[str]:
    with pytest.raises(UsageError) as exc:
        load_resolved(path, world)
    return exc.value.render().splitlines()


def test_a_missing_file_or_bad_json_is_one_line(folder: Path) -> None:
    missing = folder / "nope.json"
    assert problems(missing) == [f"{missing}: binding file not found"]
    bad = folder / "bad.json"
    bad.write_text("{")
    (line,) = problems(bad)
    assert line == f"{bad}:1:2: not valid JSON: Expecting property name enclosed in double quotes"


def test_every_structural_problem_is_one_line_naming_file_and_key(folder: Path) -> None:
    spec = json.loads(json.dumps(GOOD))
    spec["world"] = "missing.world.json"
    spec["colour"] = "red"
    spec["objects"]["k:cup"]["position"] = [0.5, 0.0]
    spec["objects"]["k:bowl"] = {"frame": "world"}
    spec["workspaces"]["k:table"]["box"] = {"min": [0, 0, 2], "max": [1, 1, 1]}
    spec["tolerances"] = {"near": -1, "speed": 2}
    spec["controllers"] = {"move": {"kp": 10}}
    spec["variants"] = {"floorplan": {"seeds": [0, -1], "variation": "v.variation"}}  # 0 inside, -1 outside
    p = write(folder, spec)
    f = str(p)
    assert sorted(problems(p)) == sorted(
        [
            f"{f}: variants.floorplan.seeds: must be a non-empty list of integers >= 0 (random seeds), not [0, -1]",
            f"{f}: colour: unknown key (allowed: @comment, agents, binding, configs, configurations, controllers, "
            "events, objects, prefixes, search, tolerances, variants, when_events, workspaces, world)",
            f"{f}: world: world file {(folder / 'missing.world.json').resolve()} not found",
            f"{f}: objects.k:cup.position: position must be a list of 3 finite numbers, not [0.5, 0.0]",
            f"{f}: objects.k:bowl: needs a position [x, y, z] (m) or an instance of the world",
            f"{f}: workspaces.k:table.box: min [0.0, 0.0, 2.0] must be below max [1.0, 1.0, 1.0] on every axis",
            f"{f}: tolerances.near: must be a positive number, not -1",
            f"{f}: tolerances.speed: unknown tolerance (known: near, goal_time, settle, configuration, goal, state, "
            "grip_force, grip_time, clearance, held)",
            f"{f}: controllers.move.controller: missing: the controller's name (e.g. pd)",
        ]
    )


def test_a_grasp_override_is_checked_and_kept(folder: Path) -> None:
    spec = json.loads(json.dumps(GOOD))
    spec["objects"]["k:door"]["grasp"] = {"position": [0.1, 0, 0.2], "closing": [1, 0, 1e-6]}  # just non-zero
    binding, _ = load_resolved(write(folder, spec))
    assert binding.find("objects", "k:door").grasp == ((0.1, 0.0, 0.2), (1.0, 0.0, 1e-6))
    spec["objects"]["k:door"]["grasp"] = {"position": [0.1, 0, 0.2]}
    assert load_resolved(write(folder, spec))[0].find("objects", "k:door").grasp == ((0.1, 0.0, 0.2), None)
    spec["objects"]["k:door"]["grasp"] = {"closing": [0, 0, 0], "yaw": 1}
    spec["objects"]["k:cup"]["grasp"] = {"position": [0, 0, "up"]}
    spec["objects"][f"{K}plate"]["grasp"] = {"position": [0, 0, 0], "closing": [0, 0, 0]}  # just zero
    p = write(folder, spec)
    f = str(p)
    assert sorted(problems(p)) == sorted(
        [
            f"{f}: objects.k:door.grasp.yaw: unknown key (allowed: closing, position)",
            f"{f}: objects.k:door.grasp: needs a position [x, y, z] (m, the TCP in the object's frame)",
            f'{f}: objects.k:cup.grasp.position: position must be a list of 3 finite numbers, not [0, 0, "up"]',
            f"{f}: objects.{K}plate.grasp.closing: must be a non-zero direction",
            f"{f}: objects.{K}plate.grasp: needs the object's instance (a grasp is in the object's frame)",
        ]
    )


def test_problems_against_the_world_name_the_entity(folder: Path) -> None:
    spec = json.loads(json.dumps(GOOD))
    spec["configurations"]["k:short"] = [0, 0.3, 0]
    spec["configurations"]["k:wide"] = [0, 3.0, 0, 1.2, 0, 0.8, 0]
    spec["objects"]["k:door"] = {"instance": "door-9"}
    spec["objects"]["k:cup"]["frame"] = "kitchen"
    spec["agents"]["k:gen3"] = {"end_frame": "no-such-frame"}
    p = write(folder, spec)
    f = str(p)
    assert sorted(problems(p)) == sorted(
        [
            f"{f}: configurations.k:short: 3 joint positions for the 7 joints of the robot "
            "(joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7)",
            f"{f}: configurations.k:wide: joint_2 = 3 is outside its limits [-2.24, 2.24]",
            f"{f}: objects.k:door.instance: no object instance 'door-9' in world two-rooms "
            "(cabinet-1, door-1, drawer-1)",
            f"{f}: objects.k:cup.frame: unknown frame 'kitchen' "
            "(world, robot, an object instance, or a frame of the plan)",
            f"{f}: agents.k:gen3.end_frame: 'no-such-frame' is not a frame of robot {load_world_name(folder)}",
        ]
    )


def load_world_name(folder: Path) -> str:
    from exsce.env.world import load_world

    return load_world(folder / "two.world.json").robot.name


def test_a_broken_world_is_reported_as_a_usage_error(folder: Path) -> None:
    (folder / "two.world.json").write_text('{"floorplan": "two.floorplan", "robot": {"frame": "nowhere"}}')
    lines = problems(write(folder, GOOD))
    assert lines[0] == f"{(folder / 'two.world.json').resolve()}: robot: unknown frame 'nowhere'"


def test_the_cli_style_exit(folder: Path) -> None:
    """A UsageError is what the CLI turns into exit status 2 (exsce.errors: ExsceError → 2)."""
    with pytest.raises(UsageError) as exc:
        load_binding(folder / "absent.json")
    assert isinstance(exc.value, UsageError) and "\n" not in exc.value.render()


def test_with_a_tool_a_configuration_may_name_the_arm_only(tmp_path: Path) -> None:
    """The kitchen's 7-value configurations on the Gen3 with the shipped gripper (8 coordinates): completed
    by the gripper's initial state (open); 8 values are taken as given; 6 or 9 are refused naming the joints."""
    kitchen = Path(__file__).parents[1] / "examples" / "kitchen"
    for name in ("kitchen.floorplan", "kitchen.world.json", "kitchen.run.json"):
        shutil.copy(kitchen / name, tmp_path / name)
    world = json.loads((kitchen / "kitchen.world.json").read_text())
    world["robot"]["tool"] = "parallel-gripper"
    (tmp_path / "kitchen.world.json").write_text(json.dumps(world))
    spec = json.loads((kitchen / "kitchen.run.json").read_text())
    spec.pop("variants")
    home = spec["configurations"]["k:cfg-home"]
    spec["configurations"]["k:cfg-ready"] = [*home, 0.01]
    (tmp_path / "kitchen.run.json").write_text(json.dumps(spec))
    binding, w = load_resolved(tmp_path / "kitchen.run.json")
    finger = w.robot.movable_joints()[-1].name
    assert finger == "left_finger_joint" and len(w.robot_q0) == 8
    k = "https://w3id.org/exsce/examples/kitchen#"
    assert binding.configurations[k + "cfg-home"] == (*home, 0.0425)  # the gripper's initial state: open
    assert binding.configurations[k + "cfg-ready"] == (*home, 0.01)
    for wrong in (home[:6], [*home, 0.0, 0.0]):
        spec["configurations"]["k:cfg-left"] = wrong
        (tmp_path / "kitchen.run.json").write_text(json.dumps(spec))
        with pytest.raises(UsageError, match=f"configurations.k:cfg-left: {len(wrong)} joint positions for the 8"):
            load_resolved(tmp_path / "kitchen.run.json")
