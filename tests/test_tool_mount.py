"""Mounting a tool: arm + gripper as one model, checked against Pinocchio, MuJoCo and the world files.

* the composition (``exsce.model.tool_mount.mount_tool``): the tool welded at the arm's frame, names kept
  unless they collide (then ``_2``, deterministically, mimic masters followed), the TCP the end frame, the
  JSON-LD export loading back to the same model, the arm's and the tool's link shapes together;
* Pinocchio, built independently: the arm and the gripper each written as URDF and joined by Pinocchio's
  ``appendModel`` at the arm's end frame; the composed model's generated RNE and CRBA (``exsce.compile``)
  equal Pinocchio's (the mimic finger by the coordinate map G: ``τ = Gᵀ RNEA(G q, G q̇, G q̈)``, ``M = Gᵀ M G``,
  and by Pinocchio's own ``JointModelMimic``) to 1e-9 at random states, and the TCP pose;
* worlds and the command line: ``robot.tool`` / ``robot.tool_frame``, ``--tool`` / ``--tool-frame`` (every
  bad value exit 2 naming the world file and the key, nothing written; bounds just inside and outside);
* MuJoCo compiles the Gen3 + gripper world: the pads are box geoms, the fingers slide joints tied by the
  mimic equality, which holds while the finger is driven, and ``mj_inverse`` equals the composed RNE.
"""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import exsce
from exsce.env.cli import main as env_main
from exsce.env.outputs.sdf_check import spec_errors
from exsce.env.world import load_world, world_mjcf, world_sdf
from exsce.env.world.objects import example_path
from exsce.env.world.tools import PAD, PAD_HEIGHT, PARALLEL_GRIPPER, STROKE, load_tool, tool_geometry
from exsce.errors import ExsceError, ModelError
from exsce.model import load_default_model, load_model
from exsce.model.api import load_documents
from exsce.model.floating import with_floating_base
from exsce.model.index import JointType, Pose
from exsce.model.jsonld_export import model_to_jsonld
from exsce.model.tool_mount import MOUNT_JOINT, arm_end_frame, mount_tool
from exsce.model.urdf_writer import model_to_urdf

from conftest import assert_models_close

DATA = Path(__file__).parent / "data" / "world"
PLAN = DATA / "two.floorplan"
OPEN = STROKE / 2


@pytest.fixture(scope="module")
def arm():
    return load_default_model()


@pytest.fixture(scope="module")
def tool():
    return load_tool(PARALLEL_GRIPPER)


@pytest.fixture(scope="module")
def mounted(arm, tool):
    return mount_tool(arm, tool.object.model, tcp=tool.tcp, tool_geometry=tool_geometry(tool))


@pytest.fixture(scope="module")
def lib(mounted):
    """The composed model's generated RNE, CRBA and FPK (TCP), compiled once for the module."""
    return exsce.compile(mounted.model, ["rne", "crba", "fpk"], end_frame=mounted.end_frame)


# --- the composition ---------------------------------------------------------------------------------------------
def test_the_tool_is_welded_at_the_arms_end_frame_and_its_tcp_is_the_end_frame(arm, tool, mounted) -> None:
    m = mounted.model
    assert m.name == "gen3_parallel_gripper" and m.root == arm.root
    assert mounted.at_frame == arm_end_frame(arm) == "end_effector_link_root"
    assert mounted.end_frame == "tcp" and mounted.mount_joint == MOUNT_JOINT
    j = m.joint(MOUNT_JOINT)
    assert (j.type, j.parent, j.child, j.parent_frame, j.child_frame) == (
        JointType.FIXED,
        "end_effector_link",
        "palm",
        "end_effector_link_root",
        "palm_root",
    )
    assert [b.name for b in m.bodies] == [*(b.name for b in arm.bodies), "palm", "left_finger", "right_finger"]
    assert [x.name for x in m.movable_joints()] == [*(x.name for x in arm.movable_joints()), "left_finger_joint"]
    assert m.nq == m.nv == 8 and [x.name for x in m.mimic_joints()] == ["right_finger_joint"]
    assert m.total_mass == pytest.approx(arm.total_mass + 0.925, abs=1e-12)
    assert mounted.renamed() == {"body": {}, "joint": {}, "frame": {}}
    assert m.frame("tcp").body == "palm" and m.frame("tcp").placement.translation == (0.0, 0.0, PAD_HEIGHT)


def test_the_geometry_is_the_tools_shapes_on_its_bodies_and_none_for_the_arm(mounted) -> None:
    g = mounted.geometry
    assert g is not None and sorted(g.shapes) == ["left_finger", "palm", "right_finger"] and not g.problems
    assert [s.kind for s in g.of("left_finger")] == ["box"] and g.of("bracelet_link") == ()


def test_mounting_at_another_frame_and_pose(arm, tool) -> None:
    at = "bracelet_link_end_effector"
    offset = Pose(translation=(0.0, 0.0, 0.01))
    m = mount_tool(arm, tool.object.model, at, tcp=tool.tcp, pose=offset)
    j = m.model.joint(MOUNT_JOINT)
    assert (j.parent, j.parent_frame) == ("bracelet_link", at)
    expected = arm.frame(at).placement.compose(offset)
    np.testing.assert_allclose(j.placement.matrix(), expected.matrix(), atol=1e-15)


def test_colliding_names_are_renamed_deterministically_and_mimic_masters_follow(tool) -> None:
    """The gripper on itself: every tool name collides; the second mount collides with the first one's joint."""
    g = tool.object.model
    once = mount_tool(g, g, "tcp", tcp="tcp")
    assert once.renamed()["body"] == {
        "palm": "palm_2",
        "left_finger": "left_finger_2",
        "right_finger": "right_finger_2",
    }
    assert once.renamed()["joint"] == {
        "left_finger_joint": "left_finger_joint_2",
        "right_finger_joint": "right_finger_joint_2",
    }
    assert once.end_frame == "tcp_2" and once.model.frame("tcp_2").body == "palm_2"
    mimic = once.model.joint("right_finger_joint_2").mimic
    assert mimic is not None and mimic.joint == "left_finger_joint_2"
    assert len({x.iri for x in (*once.model.bodies, *once.model.joints, *once.model.frames)}) == len(
        once.model.bodies
    ) + len(once.model.joints) + len(once.model.frames)
    twice = mount_tool(once.model, g, once.end_frame, tcp="tcp")
    assert twice.mount_joint == "tool_mount_2" and twice.end_frame == "tcp_3"
    assert repr(mount_tool(once.model, g, once.end_frame, tcp="tcp")) == repr(twice)  # deterministic
    # the JSON-LD export loads back to the same names and numbers
    doc = model_to_jsonld(twice.model, "https://example.org/composed#", label=twice.model.name)
    back = load_documents([("composed.json", doc)], shapes=False).model
    assert_models_close(back, twice.model)
    assert [f.name for f in back.frames] == [f.name for f in twice.model.frames]
    assert [(x.name, x.mimic) for x in back.mimic_joints()] == [(x.name, x.mimic) for x in twice.model.mimic_joints()]


def test_bad_frames_and_a_floating_tool_are_refused(arm, tool) -> None:
    g = tool.object.model
    with pytest.raises(ModelError, match=r"no_frame: is not a frame of robot gen3 \(frames: "):
        mount_tool(arm, g, "no_frame", tcp="tcp")
    with pytest.raises(ModelError, match="palm: the TCP is not a frame of tool parallel_gripper"):
        mount_tool(arm, g, tcp="palm")
    with pytest.raises(ModelError, match="a tool cannot be on a floating base"):
        mount_tool(arm, with_floating_base(g), tcp="tcp")


_INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'


def test_an_urdf_arms_shapes_are_kept_beside_the_tools(tmp_path: Path, tool) -> None:
    box = '<collision><geometry><box size="0.1 0.1 0.3"/></geometry></collision>'
    (tmp_path / "a.urdf").write_text(
        f'<robot name="a"><link name="base">{_INERTIAL}</link><link name="l1">{_INERTIAL}{box}</link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    loaded = load_model(urdf=tmp_path / "a.urdf")
    m = mount_tool(
        loaded.model, tool.object.model, tcp=tool.tcp, arm_geometry=loaded.geometry, tool_geometry=tool_geometry(tool)
    )
    assert m.geometry is not None and sorted(m.geometry.shapes) == ["l1", "left_finger", "palm", "right_finger"]
    assert m.geometry.of("l1") == loaded.geometry.of("l1")
    assert mount_tool(loaded.model, tool.object.model, tcp=tool.tcp).geometry is None


# --- Pinocchio, built independently ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pinocchio_composed(arm, tool, mounted):
    """Pinocchio's appendModel of the arm and the gripper (each written as URDF), the TCP added as a frame on
    the palm, the coordinate map G (exsce's 8 coordinates -> Pinocchio's 9: the right finger copies the
    left one) and Pinocchio's own mimic model (transformJointIntoMimic)."""
    pin = pytest.importorskip("pinocchio")
    pa = pin.buildModelFromXML(model_to_urdf(arm, continuous_as_revolute=True))
    pg = pin.buildModelFromXML(model_to_urdf(tool.object.model))
    pm = pin.appendModel(pa, pg, pa.getFrameId("end_effector_link"), pin.SE3.Identity())
    palm = pm.getFrameId("palm")
    frame = pm.frames[palm]
    tcp = frame.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, PAD_HEIGHT]))
    pm.addFrame(pin.Frame("tcp", frame.parentJoint, palm, tcp, pin.FrameType.OP_FRAME))
    names = [pm.names[i] for i in range(1, pm.njoints)]
    ours = [j.name for j in mounted.model.movable_joints()]
    g = np.zeros((pm.nv, len(ours)))
    for k, name in enumerate(ours):
        g[names.index(name), k] = 1.0
    g[names.index("right_finger_joint"), ours.index("left_finger_joint")] = 1.0
    ids = {n: i + 1 for i, n in enumerate(names)}
    mimic = pin.transformJointIntoMimic(pm, ids["left_finger_joint"], ids["right_finger_joint"], 1.0, 0.0)
    return pin, pm, pm.createData(), g, mimic, mimic.createData()


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.r_[rng.uniform(-np.pi, np.pi, 7), rng.uniform(-0.01, OPEN + 0.01)]
        yield q, rng.uniform(-2, 2, 8), rng.uniform(-3, 3, 8)


def test_rne_crba_and_the_tcp_equal_pinocchios_appended_model(lib, pinocchio_composed) -> None:
    pin, pm, data, g, mimic, mdata = pinocchio_composed
    tcp = pm.getFrameId("tcp")
    for q, qd, qdd in _states(25, 7):
        tau = lib.rne(q, qd, qdd)
        np.testing.assert_allclose(tau, g.T @ pin.rnea(pm, data, g @ q, g @ qd, g @ qdd), rtol=0, atol=1e-9)
        np.testing.assert_allclose(tau, pin.rnea(mimic, mdata, q, qd, qdd), rtol=0, atol=1e-9)
        m = pin.crba(pm, data, g @ q)
        m = np.triu(m) + np.triu(m, 1).T
        np.testing.assert_allclose(lib.crba(q), g.T @ m @ g, rtol=0, atol=1e-9)
        pin.framesForwardKinematics(pm, data, g @ q)
        _, end = lib.fpk(q)
        np.testing.assert_allclose(end, data.oMf[tcp].homogeneous, rtol=0, atol=1e-12)


def test_the_fingers_change_the_dynamics(lib, arm) -> None:
    """The gripper's mass is felt: the composed gravity torques differ from the bare arm's (so the test above
    could fail), and the finger coordinate's gravity force is the fingers' weight along their axes."""
    bare = exsce.compile(arm, ["rne"])
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2, np.pi / 2, 0.02])
    zero = np.zeros(8)
    assert float(np.max(np.abs(lib.rne(q, zero, zero)[:7] - bare.rne(q[:7], zero[:7], zero[:7])))) > 1.0
    assert lib.crba(q)[7, 7] == pytest.approx(0.2, abs=1e-12)


# --- worlds and the command line ---------------------------------------------------------------------------------
def world_file(folder: Path, robot: dict[str, Any], name: str = "w.world.json") -> Path:
    spec = {"world": "grip", "floorplan": str(PLAN), "robot": {"frame": "a", **robot}}
    path = folder / name
    path.write_text(json.dumps(spec))
    return path


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    shutil.copy(example_path(PARALLEL_GRIPPER), tmp_path / "gripper.json")
    (tmp_path / "sub").mkdir()
    shutil.copy(example_path(PARALLEL_GRIPPER), tmp_path / "sub" / "g.json")
    return tmp_path


def problems(path: Path) -> str:
    with pytest.raises(ExsceError) as exc:
        load_world(path)
    return exc.value.render()


ARM_Q0 = [0.0, 0.3, 0.0, 1.2, 0.0, 0.8, 0.0]
BAD = [
    ({"tool": ""}, 'robot.tool: must be a shipped tool name or a tool file (a non-empty string), not ""'),
    ({"tool": 3}, "robot.tool: must be a shipped tool name or a tool file (a non-empty string), not 3"),
    ({"tool": ["parallel-gripper"]}, "robot.tool: must be a shipped tool name or a tool file"),
    ({"tool": "parallel_gripper"}, "robot.tool: unknown tool 'parallel_gripper' (shipped: parallel-gripper;"),
    ({"tool": "door"}, "robot.tool: unknown tool 'door' (shipped: parallel-gripper;"),
    ({"tool": "missing.json"}, "robot.tool: missing.json: no such file"),
    (
        {"tool": "parallel-gripper", "tool_frame": ""},
        'robot.tool_frame: must be a frame of the arm (a non-empty string), not ""',
    ),
    (
        {"tool": "parallel-gripper", "tool_frame": "tcp"},
        "robot.tool_frame: 'tcp' is not a frame of robot gen3 (frames: ",
    ),
    (
        {"tool_frame": "end_effector_link_root"},
        "robot.tool_frame: names where a tool is mounted, but the entry has no tool",
    ),
    ({"tool": "parallel-gripper", "tools": 1}, "robot.tools: unknown key (allowed: "),
    (
        {"tool": "parallel-gripper", "end_frame": "tcp_2"},
        "robot.end_frame: 'tcp_2' is not a frame of robot gen3_parallel_gripper",
    ),
    (
        {"tool": "parallel-gripper", "q0": [0.0] * 6},
        "robot.q0: gen3_parallel_gripper: 6 initial joint positions for 8 joints",
    ),
    (
        {"tool": "parallel-gripper", "q0": [0.0] * 9},
        "robot.q0: gen3_parallel_gripper: 9 initial joint positions for 8 joints",
    ),
    (
        {"tool": "parallel-gripper", "q0": [*ARM_Q0, OPEN + 1e-9]},
        "robot.q0: left_finger_joint = 0.0425 is outside its limits [0.0, 0.0425]",
    ),
    (
        {"tool": "parallel-gripper", "q0": [*ARM_Q0, -1e-9]},
        "robot.q0: left_finger_joint = -1e-09 is outside its limits [0.0, 0.0425]",
    ),
    (
        {"tool": "parallel-gripper", "q0": [*ARM_Q0[:6], 1.0, True]},
        "robot.q0: gen3_parallel_gripper: initial joint positions are a list of numbers",
    ),
]


@pytest.mark.parametrize(("robot", "message"), BAD, ids=[str(i) for i in range(len(BAD))])
def test_a_bad_tool_value_is_named_with_the_world_file_and_key(folder: Path, robot: dict, message: str) -> None:
    path = world_file(folder, robot)
    assert f"{path}: {message}" in problems(path)


def test_an_object_that_is_no_tool_is_named_by_its_file(folder: Path) -> None:
    path = world_file(folder, {"tool": str(example_path("door"))})
    assert f"{example_path('door')}: door: object door is no tool: its Object node names no tool-frame" in problems(
        path
    )


GOOD = [
    ({"tool": "parallel-gripper"}, [0.0] * 7 + [OPEN], "tcp"),
    ({"tool": "gripper.json", "q0": ARM_Q0}, [*ARM_Q0, OPEN], "tcp"),
    ({"tool": "sub/g.json", "q0": [*ARM_Q0, OPEN]}, [*ARM_Q0, OPEN], "tcp"),
    ({"tool": "parallel-gripper", "q0": [*ARM_Q0, 0.0]}, [*ARM_Q0, 0.0], "tcp"),
    ({"tool": "parallel-gripper", "end_frame": "bracelet_link_root"}, [0.0] * 7 + [OPEN], "bracelet_link_root"),
    ({"tool": "parallel-gripper", "tool_frame": "bracelet_link_end_effector"}, [0.0] * 7 + [OPEN], "tcp"),
    ({"tool": "parallel-gripper", "mimic": "independent"}, [0.0] * 7 + [OPEN, OPEN], "tcp"),
]


@pytest.mark.parametrize(("robot", "q0", "end"), GOOD, ids=[str(i) for i in range(len(GOOD))])
def test_a_good_tool_value_loads(folder: Path, robot: dict, q0: list[float], end: str) -> None:
    w = load_world(world_file(folder, robot))
    assert w.robot_q0 == q0 and w.robot_end_frame == end
    assert w.robot_geometry is not None and w.robot_geometry.of("left_finger")
    assert w.robot_entry is not None and w.robot_entry.mounted is not None
    at = robot.get("tool_frame", "end_effector_link_root")
    assert w.robot.joint(MOUNT_JOINT).parent_frame == at


def test_the_command_line_mounts_a_tool_and_names_its_option(folder: Path, capsys: Any, monkeypatch: Any) -> None:
    path = world_file(folder, {})
    out = folder / "out"
    assert env_main(["world", str(path), "-o", str(out), "--tool", "parallel-gripper"]) == 0
    assert 'name="left_finger_joint" type="slide"' in (out / "mujoco" / "grip.xml").read_text()
    monkeypatch.chdir(folder / "sub")  # a --tool file is relative to the working folder, not the world file
    assert env_main(["world", str(path), "-o", str(folder / "out1"), "--tool", "g.json"]) == 0
    bad = folder / "bad"
    for args, message in [
        (["--tool", "nosuch"], "robot.tool (--tool): unknown tool 'nosuch'"),
        (["--tool", "gripper.json"], "robot.tool (--tool): "),  # not in the working folder
        (
            ["--tool", "g.json", "--tool-frame", "x"],
            "robot.tool_frame (--tool-frame): 'x' is not a frame of robot gen3",
        ),
        (["--tool-frame", "bracelet_link_root"], "robot.tool_frame (--tool-frame): names where a tool is mounted"),
    ]:
        assert env_main(["world", str(path), "-o", str(bad), *args]) == 2, args
        err = capsys.readouterr().err
        assert f"{path}: {message}" in err, err
        assert not bad.exists()


def test_exsce_bdd_run_parses_the_tool_options_and_relocates_a_tool_file(folder: Path) -> None:
    from exsce.bdd.cli import build_parser
    from exsce.bdd.run.jobs import relocate_world, with_robot_options
    from exsce.env.robot_options import robot_overrides

    args = build_parser().parse_args(
        ["run", "f.feature", "--target", "sim", "--tool", "sub/g.json", "--tool-frame", "x", "-o", "r"]
    )
    assert robot_overrides(args) == {"tool": str(Path("sub/g.json").resolve()), "tool_frame": "x"}
    args = build_parser().parse_args(["run", "f.feature", "--target", "sim", "--tool", "parallel-gripper", "-o", "r"])
    assert robot_overrides(args) == {"tool": "parallel-gripper"}
    world = world_file(folder, {"tool": "sub/g.json"})
    report = folder / "report"
    doc = relocate_world(json.loads(world.read_text()), world, report / "worlds")
    assert (report / "worlds" / doc["robot"]["tool"]).resolve() == (folder / "sub" / "g.json").resolve()
    files: dict[str, str] = {}
    copies, bad = with_robot_options({"tool": "parallel-gripper"}, folder / "b.json", [world], files, report)
    assert not bad and json.loads(files["worlds/w.world.json"])["robot"]["tool"] == "parallel-gripper"
    assert copies == [(report / "worlds" / "w.world.json").resolve()]


# --- the exports: MuJoCo and SDF ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def gripper_world(tmp_path_factory):
    folder = tmp_path_factory.mktemp("grip")
    return load_world(world_file(folder, {"tool": "parallel-gripper", "q0": [0.1, 0.3, -0.2, 1.2, 0.4, 0.8, 0.0]}))


@pytest.fixture(scope="module")
def mjcf(gripper_world) -> str:
    return world_mjcf(gripper_world)


@pytest.fixture
def mj(mjcf):
    """MuJoCo and a model of the world of its own (tests change its options)."""
    mujoco = pytest.importorskip("mujoco")
    return mujoco, mujoco.MjModel.from_xml_string(mjcf)


def test_the_mjcf_has_box_pads_slide_fingers_and_the_mimic_equality(mj) -> None:
    mujoco, m = mj
    for name, size in [("left_finger/c0", PAD), ("right_finger/c0", PAD), ("palm/c0", (0.07, 0.11, 0.105))]:
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert gid >= 0 and m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX, name
        np.testing.assert_allclose(m.geom_size[gid], np.asarray(size) / 2, atol=1e-15)
        assert (m.geom_contype[gid], m.geom_conaffinity[gid]) == (2, 1)
    for name in ("left_finger_joint", "right_finger_joint"):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert m.jnt_type[jid] == mujoco.mjtJoint.mjJNT_SLIDE
    assert m.neq == 1 and m.eq_type[0] == mujoco.mjtEq.mjEQ_JOINT
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, 0) == "mimic_right_finger_joint"


def test_the_gripper_motor_applies_its_control_as_the_finger_force_up_to_the_bound(mj, gripper_world) -> None:
    mujoco, m = mj
    spec = gripper_world.gripper
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "exsce_gripper")
    assert m.nu == 1 and a == 0
    finger = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "left_finger_joint")
    assert m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a][0] == finger
    np.testing.assert_array_equal(m.actuator_ctrlrange[a], [-spec.max_force, spec.max_force])
    d = mujoco.MjData(m)
    dof = m.jnt_dofadr[finger]
    for ctrl, force in [(-0.999 * spec.max_force, -0.999 * spec.max_force), (-1.001 * spec.max_force, -spec.max_force)]:
        d.ctrl[a] = ctrl
        mujoco.mj_forward(m, d)
        assert d.qfrc_actuator[dof] == pytest.approx(force, rel=1e-12)
        assert np.count_nonzero(d.qfrc_actuator) == 1


def _qpos_index(mujoco, m, names: list[str]) -> list[int]:
    return [int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in names]


def test_the_mimic_equality_holds_while_the_finger_is_driven(mj, gripper_world) -> None:
    mujoco, m = mj
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    left, right = _qpos_index(mujoco, m, ["left_finger_joint", "right_finger_joint"])
    assert d.qpos[left] == d.qpos[right] == OPEN  # the tool's initial state
    m.opt.gravity[:] = 0
    worst = 0.0
    for _ in range(300):
        d.qfrc_applied[:] = 0
        d.qfrc_applied[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "left_finger_joint")]] = -5.0
        mujoco.mj_step(m, d)
        worst = max(worst, abs(d.qpos[right] - d.qpos[left]))
    assert d.qpos[left] < OPEN - 0.02  # it closed by more than 2 cm
    assert worst < 1e-4, worst  # measured 8e-6 m


def test_mj_inverse_equals_the_composed_rne_on_the_coordinates(mj, gripper_world, lib, mounted) -> None:
    """Constraints, contacts and passive forces off (they are not RNE); MuJoCo's 9 joints from exsce's 8
    coordinates by G (the right finger copies the left), its forces back by Gᵀ."""
    mujoco, m = mj
    assert np.array_equal(gripper_world.robot_mount[:3, :3], np.eye(3))  # gravity in the root frame = world's
    d = mujoco.MjData(m)
    for flag in ("CONSTRAINT", "CONTACT", "SPRING", "DAMPER"):
        m.opt.disableflags |= getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag}")
    ours = [j.name for j in mounted.model.movable_joints()]
    names = [*ours, "right_finger_joint"]
    qpos = _qpos_index(mujoco, m, names)
    dofs = [int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in names]
    g = np.zeros((len(names), len(ours)))
    g[: len(ours)] = np.eye(len(ours))
    g[-1, ours.index("left_finger_joint")] = 1.0
    for q, qd, qdd in _states(20, 11):
        d.qpos[qpos], d.qvel[dofs], d.qacc[dofs] = g @ q, g @ qd, g @ qdd
        mujoco.mj_inverse(m, d)
        expected = lib.rne(q, qd, qdd)
        np.testing.assert_allclose(
            g.T @ d.qfrc_inverse[dofs], expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max())
        )


def test_the_sdf_world_has_the_fingers_and_their_pads(gripper_world) -> None:
    sdf = ET.fromstring(world_sdf(gripper_world))
    assert spec_errors(sdf) == []
    robot = next(mdl for mdl in sdf.iter("model") if mdl.find("link[@name='palm']") is not None)
    for link in ("palm", "left_finger", "right_finger"):
        el = robot.find(f"link[@name='{link}']")
        assert el is not None and el.find("collision/geometry/box") is not None, link
        assert float(el.find("inertial/mass").text) > 0
    joints = {j.get("name"): j for j in robot.iter("joint")}
    assert joints["tool_mount"].get("type") == "fixed"
    assert joints["left_finger_joint"].get("type") == joints["right_finger_joint"].get("type") == "prismatic"
    size = robot.find("link[@name='left_finger']/collision/geometry/box/size").text
    assert [float(v) for v in size.split()] == list(PAD)
