"""exsce-bdd run checks the binding against the loaded world and the targets before any job runs.

Every problem of one run is listed at once (exit 2), and nothing is run or written: no report folder,
no build cache. Configurations are sized and limit-checked against the bound robot (a value outside
a limit by 1e-6 is refused, inside by 1e-6 accepted), frames must exist, the entities the story names
must be bound, and a robot the target cannot drive (a 6-DoF arm, a mimic or a floating robot on kinova_gen3)
is refused naming the world file's key; sim and mujoco take mimic and floating robots.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main
from exsce.bdd.registry import default_registry
from exsce.bdd.run.jobs import plan_sweep
from exsce.bdd.run.preflight import named_entities, preflight
from exsce.bdd.steps import render_step_module, step_patterns
from exsce.errors import UsageError
from test_world_options import _urdf

from conftest import example_robot

DATA = Path(__file__).parent / "data" / "world"
K = "https://example.org/k#"
FEATURE = """Feature: preflight
  Scenario: move home
    Given a set of agents
      | name |
      | k:gen3 |
    Given "k:gen3" is at configuration "k:home"
    When "k:gen3" moves to configuration "k:short"
    Then "k:gen3" is near "k:cup"
    Then "k:gen3" moves safely

  Scenario: reach the ghost
    When "k:gen3" moves to configuration "k:edge"
    When "k:gen3" reaches "k:ghost"
    Then "k:robot2" moves safely
"""
#: joint_2 of the Gen3 is limited to [-2.24, 2.24] rad
EDGE = [0.0, 2.24 - 1e-6, 0.0, 0.0, 0.0, 0.0, 0.0]
WIDE = [0.0, 2.24 + 1e-6, 0.0, 0.0, 0.0, 0.0, 0.0]


def project(tmp: Path, robot: dict[str, Any] | None = None, **binding: Any) -> Path:
    """A feature with exsce's generated steps, the two-rooms plan, a world (the Gen3 in room a) and a binding."""
    d = tmp / "proj"
    (d / "steps").mkdir(parents=True)
    (d / "steps" / "exsce_steps.py").write_text(render_step_module(step_patterns(default_registry()), {"k": K}, []))
    (d / "p.feature").write_text(FEATURE)
    shutil.copy(DATA / "two.floorplan", d)
    world = {"world": "pf", "floorplan": "two.floorplan", "robot": {"model": [], "frame": "a", **(robot or {})}}
    (d / "pf.world.json").write_text(json.dumps(world))
    spec: dict[str, Any] = {
        "world": "pf.world.json",
        "prefixes": {"k": K},
        "agents": {"k:gen3": {}, "k:robot2": {}},
        "objects": {"k:cup": {"position": [0.5, 0.5, 0.8]}, "k:ghost": {"position": [0.4, 0.4, 0.8]}},
        "configurations": {"k:home": [0.0, 0.3, 0.0, 1.2, 0.0, 0.8, 0.0], "k:short": [0.0] * 7, "k:edge": EDGE},
    }
    spec.update(binding)
    (d / "pf.run.json").write_text(json.dumps(spec))
    return d


def run(d: Path, tmp: Path, capsys: Any, targets: str = "sim", *args: str) -> list[str]:
    """``exsce-bdd run`` of the project: exit 2, nothing written (no report, no build cache); the stderr lines."""
    out, cache = tmp / "out", tmp / "cache"
    before = sorted(tmp.rglob("*"))
    argv = ["run", str(d / "p.feature"), "--target", targets, "-o", str(out), "--cache-dir", str(cache), "-q", *args]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert not out.exists() and not cache.exists()
    assert sorted(tmp.rglob("*")) == before
    return err.strip().splitlines()


def test_a_clean_binding_passes_and_its_entities_are_found(tmp_path: Path) -> None:
    d = project(tmp_path)
    sweep = plan_sweep([d / "p.feature"], ["sim", "mujoco", "kinova_gen3"], tmp_path / "out")
    preflight(sweep)
    found = {(n.table, n.curie) for n in named_entities(sweep)}
    assert found == {
        ("agents", "k:gen3"),
        ("agents", "k:robot2"),
        ("configurations", "k:home"),
        ("configurations", "k:short"),
        ("configurations", "k:edge"),
        ("objects", "k:cup"),
        ("objects", "k:ghost"),
    }


def test_every_problem_is_listed_in_one_run_and_nothing_runs(tmp_path: Path, capsys: Any) -> None:
    d = project(
        tmp_path,
        agents={"k:gen3": {"end_frame": "no-such-frame"}},
        objects={"k:cup": {"position": [0.5, 0.5, 0.8], "frame": "kitchen"}},
        configurations={"k:home": [0.0] * 6, "k:short": WIDE, "k:edge": EDGE},
        workspaces={"k:ws": {"box": {"min": [0, 0, 0], "max": [1, 1, 1], "centre": [0, 0, 0]}}},
        controllers={"move": {"controller": "pd", "kp_typo": 3}, "stiff": {"controller": "pd", "kp": [1, 2]}},
    )
    b, f = d / "pf.run.json", d / "p.feature"
    lines = run(d, tmp_path, capsys)
    expected = [
        f"{b}: agents.k:gen3.end_frame: 'no-such-frame' is not a frame of robot gen3",
        f"{b}: objects.k:cup.frame: unknown frame 'kitchen' (world, robot, an object instance, or a frame of the plan)",
        f"{b}: configurations.k:home: 6 joint positions for the 7 joints of the robot",
        f"{b}: configurations.k:short: joint_2 = 2.24 is outside its limits [-2.24, 2.24]",
        f"{b}: controllers.move: controller 'pd' has no option 'kp_typo'",
        f"{b}: controllers.stiff: kp: 2 values for 7 joints",
        f"{b}: workspaces.k:ws.box.centre: unknown key (allowed: max, min)",
        f"{f}:13: object k:ghost (scenario 'reach the ghost') is not bound in pf.run.json: add it to its 'objects'",
        f"{f}:14: agent k:robot2 (scenario 'reach the ghost') is not bound in pf.run.json: add it to its 'agents'",
    ]
    text = "\n".join(lines)
    for x in expected:
        assert x in text, (x, lines)
    assert "k:edge" not in text  # inside its limit by 1e-6
    assert len(lines) == len(expected), lines


def test_unknown_keys_anywhere_in_a_binding_are_named(tmp_path: Path, capsys: Any) -> None:
    d = project(
        tmp_path,
        agents={"k:gen3": {"end-frame": None}},
        objects={"k:cup": {"position": [0.5, 0.5, 0.8], "aproach": [0, 0, 0.1]}},
        workspaces={"k:ws": {"box": {"min": [0, 0, 0], "max": [1, 1, 1], "centre": [0, 0, 0]}}},
        tolerances={"nearness": 0.1},
        variants={"floorplans": {}, "floorplan": {"variation": "x.variation", "seeds": [1], "count": 2}},
        colour="red",
    )
    b = d / "pf.run.json"
    text = "\n".join(run(d, tmp_path, capsys, "sim", "--no-variants"))  # (a variant's files are checked when used)
    for node in (
        "colour",
        "agents.k:gen3.end-frame",
        "objects.k:cup.aproach",
        "workspaces.k:ws.box.centre",
        "variants.floorplans",
        "variants.floorplan.count",
    ):
        assert f"{b}: {node}: unknown key (allowed: " in text, (node, text)
    assert f"{b}: tolerances.nearness: unknown tolerance" in text


def test_a_6_dof_urdf_arm_bound_for_kinova_gen3_is_refused_before_any_job(tmp_path: Path, capsys: Any) -> None:
    ur5 = example_robot("ur_description/urdf/ur5_robot.urdf")
    d = project(
        tmp_path,
        {"model": None, "urdf": str(ur5)},
        configurations={"k:home": [0.0] * 6, "k:short": [0.0] * 7, "k:edge": [0.0, 0.0, 0.0, 0.0, 0.0, 7.0]},
    )
    w, b = d / "pf.world.json", d / "pf.run.json"
    text = "\n".join(run(d, tmp_path, capsys, "sim,kinova_gen3"))
    assert (
        f"{w}: robot.urdf: the kinova_gen3 target drives the embedded Kinova Gen3 7-DoF as shipped "
        "(its mock simulates that arm), not robot ur5 (6 joint coordinates): run this world on sim or mujoco"
    ) in text
    assert f"{b}: configurations.k:short: 7 joint positions for the 6 joints of the robot" in text
    assert f"{b}: configurations.k:edge: wrist_3_joint = 7 is outside its limits" in text
    assert "k:home" not in text and "sim target" not in text


def test_a_mimic_robot_runs_on_sim_and_mujoco_and_is_refused_on_kinova_gen3(tmp_path: Path, capsys: Any) -> None:
    """sim and mujoco drive a mimic robot's coordinates (a configuration has one value per master joint);
    kinova_gen3 refuses it naming the world file's key."""
    d = project(tmp_path)
    (d / "mimic.urdf").write_text(_urdf(mimic=True))
    world = json.loads((d / "pf.world.json").read_text())
    world["robot"] = {"urdf": "mimic.urdf", "frame": "a"}
    (d / "pf.world.json").write_text(json.dumps(world))
    spec = json.loads((d / "pf.run.json").read_text())
    spec["configurations"] = {"k:home": [0.0, 0.0], "k:short": [0.0, 0.0, 0.0], "k:edge": [0.0, 0.0]}
    (d / "pf.run.json").write_text(json.dumps(spec))
    text = "\n".join(run(d, tmp_path, capsys, "sim,mujoco,kinova_gen3"))
    assert (
        f"{d / 'pf.world.json'}: robot.mimic: the kinova_gen3 target does not support mimic joints "
        "(robot tiny: 'j3' mimics 'j2'): set \"mimic\": \"independent\""
    ) in text, text
    assert "the sim target" not in text and "the mujoco target" not in text
    assert "configurations.k:short: 3 joint positions for the 2 joints of the robot (j1, j2)" in text
    assert "k:home" not in text and "k:edge" not in text
    world["robot"]["mimic"] = "independent"
    (d / "pf.world.json").write_text(json.dumps(world))
    text = "\n".join(run(d, tmp_path, capsys, "sim,mujoco"))  # now three joints
    assert "configurations.k:home: 2 joint positions for the 3 joints of the robot (j1, j2, j3)" in text
    assert "k:short" not in text and "does not support" not in text


def test_a_floating_robots_configurations_leave_its_base_out(tmp_path: Path, capsys: Any) -> None:
    """A floating robot's configuration names its joints only: the base is not driven (its pose is q0's)."""
    d = project(tmp_path)
    (d / "tiny.urdf").write_text(_urdf())
    world = json.loads((d / "pf.world.json").read_text())
    world["robot"] = {"urdf": "tiny.urdf", "frame": "a", "floating_base": True}
    (d / "pf.world.json").write_text(json.dumps(world))
    spec = json.loads((d / "pf.run.json").read_text())
    base = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0]
    spec["configurations"] = {"k:home": [0.0, 0.1], "k:short": [*base, 0.0, 0.0], "k:edge": [0.0, 9.0]}
    (d / "pf.run.json").write_text(json.dumps(spec))
    text = "\n".join(run(d, tmp_path, capsys, "sim,mujoco,kinova_gen3"))
    joints = "2 joints besides its floating base of the robot (j1, j2)"
    assert f"configurations.k:short: 9 joint positions for the {joints}" in text, text
    assert "configurations.k:edge: j2 = 9 is outside its limits" in text, text
    assert "k:home" not in text
    assert "robot.floating_base: the kinova_gen3 target does not support a floating base" in text
    assert "the sim target" not in text and "the mujoco target" not in text


def test_the_story_check_reads_only_exsce_steps(tmp_path: Path) -> None:
    d = project(tmp_path)
    (d / "steps" / "exsce_steps.py").write_text("from behave import step\n\n@step('{x}')\ndef s(c, x):\n    pass\n")
    sweep = plan_sweep([d / "p.feature"], ["sim"], tmp_path / "out")
    assert named_entities(sweep) == []  # another step library: its texts mean what it says
    with pytest.raises(UsageError):
        spec = json.loads((d / "pf.run.json").read_text())
        spec["configurations"]["k:home"] = [0.0]
        (d / "pf.run.json").write_text(json.dumps(spec))
        preflight(sweep)


def test_the_mujoco_verdict_is_mujocos_own(tmp_path: Path) -> None:
    """A world MuJoCo cannot compile (a URDF root link 'world', as the UR5's, before the export renames it)
    is refused before any job exactly when MuJoCo itself refuses the world's MJCF."""
    mujoco = pytest.importorskip("mujoco")
    from exsce.env.world import load_world
    from exsce.env.world.export_mjcf import world_mjcf_files
    from exsce.env.world.mjcf_compile import mujoco_message

    ur5 = example_robot("ur_description/urdf/ur5_robot.urdf")
    d = project(tmp_path, {"model": None, "urdf": str(ur5), "package_path": [str(ur5.parents[4])]}, configurations={})
    sweep = plan_sweep([d / "p.feature"], ["mujoco"], tmp_path / "out")
    files = world_mjcf_files(load_world(d / "pf.world.json"))
    try:
        mujoco.MjModel.from_xml_string(files.text, files.assets)
        refused = ""
    except ValueError as exc:
        refused = mujoco_message(exc)
    try:
        preflight(sweep)
        found = ""
    except UsageError as exc:
        found = exc.render()
    mujoco_lines = [line for line in found.splitlines() if "the mujoco target" in line]
    if refused:
        assert mujoco_lines == [f"{d / 'pf.world.json'}: the mujoco target: MuJoCo cannot load it: {refused}"]
    else:
        assert mujoco_lines == []


@pytest.mark.parametrize(
    ("story", "binding"),
    [
        ("examples/kitchen/kitchen.bdd", "examples/kitchen/kitchen.run.json"),
        ("examples/kitchen/kitchen_door.bdd", "examples/kitchen/kitchen_door.run.json"),
        ("examples/kitchen/kitchen_pick.bdd", "examples/kitchen/kitchen_pick.run.json"),
        ("tests/data/bdd/run/held.bdd", "examples/kitchen/kitchen.run.json"),
        ("examples/kitchen/kitchen.bdd", "tests/data/bdd/run/kitchen_far.run.json"),
        ("examples/kitchen/kitchen.bdd", "tests/data/bdd/run/kitchen_stiff.run.json"),
        ("examples/kitchen/kitchen.bdd", "tests/data/bdd/run/thin_wall.run.json"),
    ],
)
def test_the_shipped_stories_pass_the_check(tmp_path: Path, story: str, binding: str) -> None:
    repo = Path(__file__).parent.parent
    targets = ["sim", "mujoco", "kinova_gen3"]  # kinova_gen3 takes the Gen3 + gripper of the pick story
    sweep = plan_sweep([repo / story], targets, tmp_path / "out", binding=repo / binding, variants=False)
    named = named_entities(sweep)
    assert named and {n.table for n in named} >= {"agents", "objects"}
    try:
        preflight(sweep)
    except UsageError as exc:
        raise AssertionError(exc.render()) from None


def _mimic_project(tmp_path: Path, mimic: str | None = None) -> Path:
    d = project(tmp_path)
    (d / "mimic.urdf").write_text(_urdf(mimic=True))
    world = json.loads((d / "pf.world.json").read_text())
    world["robot"] = {"urdf": "mimic.urdf", "frame": "a", **({"mimic": mimic} if mimic else {})}
    (d / "pf.world.json").write_text(json.dumps(world))
    spec = json.loads((d / "pf.run.json").read_text())
    spec["configurations"] = {"k:home": [0.0] * 3, "k:short": [0.0] * 3, "k:edge": [0.0, 2 - 1e-6, 0.0]}
    (d / "pf.run.json").write_text(json.dumps(spec))
    return d


def test_the_run_takes_the_robot_options_of_the_command_line(tmp_path: Path, capsys: Any) -> None:
    from exsce.bdd.run.jobs import write_sweep
    from exsce.env.world import load_world

    d = _mimic_project(tmp_path, mimic="independent")
    text = "\n".join(run(d, tmp_path, capsys, "sim,kinova_gen3", "--mimic", "constraint"))
    where = f"{d / 'pf.world.json'}: robot.mimic (--mimic)"
    assert f"{where}: the kinova_gen3 target does not support mimic joints" in text, text
    assert "give --mimic independent" in text
    assert "configurations.k:home: 3 joint positions for the 2 joints of the robot (j1, j2)" in text  # constraint
    d = _mimic_project(tmp_path / "2")
    out = tmp_path / "2" / "out"
    sweep = plan_sweep([d / "p.feature"], ["sim"], out, robot={"mimic": "independent", "end_frame": "l3_root"})
    preflight(sweep)
    assert sweep.worlds == [(out / "worlds" / "pf.world.json").resolve()]
    jobs = write_sweep(sweep)
    assert {j.world for j in jobs} == {str(sweep.worlds[0])}
    w = load_world(sweep.worlds[0])  # the copy: the options in its robot entry, its paths still found
    assert w.robot.dof == 3 and w.robot_end_frame == "l3_root"
    assert json.loads(sweep.worlds[0].read_text())["robot"]["urdf"] == "../../proj/mimic.urdf"


def test_a_urdf_mesh_not_found_is_refused_before_any_job_where_it_is_needed(
    tmp_path: Path, capsys: Any, monkeypatch: Any
) -> None:
    """The mujoco target needs the robot's meshes (its MJCF has them), sim does not."""
    from test_world_options import _mesh_robot

    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    d = project(tmp_path, configurations={"k:home": [0.0, 0.0], "k:short": [0.0, 0.0], "k:edge": [0.0, 0.0]})
    urdf = _mesh_robot(d)
    world = json.loads((d / "pf.world.json").read_text())
    world["robot"] = {"urdf": urdf.name, "frame": "a"}
    (d / "pf.world.json").write_text(json.dumps(world))
    lines = run(d, tmp_path, capsys, "sim,mujoco")
    mesh = "the mujoco target: mesh 'package://meshbot/meshes/base.stl' not found"
    assert len(lines) == 1 and lines[0].startswith(f"exsce-bdd: error: {urdf}: link 'base': {mesh}"), lines
    world["robot"]["package_path"] = ["pkgs"]
    (d / "pf.world.json").write_text(json.dumps(world))
    sweep = plan_sweep([d / "p.feature"], ["sim", "mujoco"], tmp_path / "out")
    preflight(sweep)


@pytest.mark.parametrize("length", [200, 300])  # just inside / outside the file system's 255-byte name limit
def test_a_world_name_too_long_for_the_file_system_is_a_named_problem(tmp_path: Path, length: int) -> None:
    """The binding's ``world`` names a file the OS cannot even look up (ENAMETOOLONG): a problem naming the key,
    not an OSError traceback (found by tests/test_fuzz_inputs.py)."""
    from exsce.bdd.run.binding import read_binding

    b = tmp_path / "b.run.json"
    b.write_text(json.dumps({"binding": "b", "world": "w" * (length - len(".world.json")) + ".world.json"}))
    _, problems = read_binding(b)
    world = [p for p in problems if p.node == "world"]
    assert len(world) == 1
    expected = "cannot be read (File name too long)" if length > 255 else "not found"
    assert world[0].message.endswith(expected), world[0].message
