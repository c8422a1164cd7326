"""Mobile bases (issue 22, item 4): a planar base made of ordinary joints (``--planar-base``: prismatic x,
prismatic y, revolute yaw) and URDF ``planar`` joints (the same chain), through the solvers, the MJCF world
and the scenario runner, with TIAGo from example-robot-data as the mobile manipulator.

Oracles: Pinocchio built with its own joints — the URDF on a ``JointModelComposite(PX, PY, RZ)`` root joint
for ``--planar-base``, Pinocchio's ``JointModelPlanar`` (q = x, y, cos θ, sin θ; v = (Rᵀ(θ)(ẋ, ẏ), θ̇) in the
child frame) for a URDF planar joint, mapped through the chain's Jacobian — and MuJoCo (``mj_inverse`` of the
exported world equals the generated RNE; TIAGo standing on the floor makes no base–floor contact and its base
accelerates as without contacts). The TIAGo used is a copy of ``tiago_no_hand.urdf`` without its COLLADA
(.dae) collision shapes (its STL visuals stay and collide as their convex hulls: the story's contacts were
measured with them) and with the two antennas' non-positive-definite inertias (1 mg, which MuJoCo refuses)
made diagonal.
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
from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals
from exsce.cli import main as gen_main
from exsce.env.cli import main as env_main
from exsce.env.world import load_world
from exsce.env.world.mjcf_robot import floor_bodies
from exsce.errors import UsageError
from exsce.model import load_model, with_floating_base
from exsce.model.index import JointType
from exsce.model.planar import find_planar_base, with_planar_base
from exsce.synth.cartesian import default_cartesian_gains, frame_kinematics

from conftest import example_robot, reference

pin = pytest.importorskip("pinocchio")
REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"
G = np.array([0.0, 0.0, -9.81])
O0 = ("-O0",)  # oracle comparisons: the fastest build
BASE = ("base_x", "base_y", "base_yaw")
#: TIAGo's coordinates on the planar base: base x y yaw, torso, arm 1-7, head 1-2, wheels left/right. HOME is
#: the tucked arm with the torso raised to 0.3 m, so that the tool starts above the table's height.
HOME = [0.0, 0.0, 0.0, 0.3, 0.2, -1.34, -0.2, 1.94, -1.57, 1.37, 0.0, 0.0, 0.0, 0.0, 0.0]
READY = [0.05, 0.03, 0.1, 0.2, 0.5, -1.0, -0.2, 1.94, -1.57, 1.37, 0.0, 0.0, 0.0, 0.0, 0.0]
LEFT = [0.0, 0.05, 0.3, 0.2, 0.7, -1.0, -0.2, 1.8, -1.57, 1.37, 0.0, 0.0, 0.0, 0.0, 0.0]
RIGHT = [-0.05, 0.0, -0.2, 0.1, 0.4, -1.2, -0.2, 1.8, -1.57, 1.37, 0.0, 0.0, 0.0, 0.0, 0.0]


def tiago_copy(folder: Path) -> Path:
    """``tiago_no_hand.urdf`` without .dae shapes, the antennas' inertias diagonal (module doc), in ``folder``."""
    tree = ET.parse(example_robot("tiago_description/robots/tiago_no_hand.urdf"))
    for link in tree.getroot().iter("link"):
        for el in list(link):
            meshes = [m.get("filename", "") for m in el.iter("mesh")]
            if el.tag in ("visual", "collision") and any(f.endswith(".dae") for f in meshes):
                link.remove(el)
        t = link.find("inertial/inertia")
        if t is not None and (link.get("name") or "").startswith("base_antenna"):
            for k in ("ixy", "ixz", "iyz"):
                t.set(k, "0")
    path = folder / "tiago.urdf"
    tree.write(path)
    return path


def share() -> Path:
    """The folder holding the ``example-robot-data`` package (for ``package://`` meshes)."""
    return example_robot("tiago_description/robots/tiago_no_hand.urdf").parents[3].parent


def pin_on_planar_base(urdf: str | Path) -> Any:
    """Pinocchio's model of ``urdf`` on a root joint PX, PY, RZ (its own joints)."""
    root = pin.JointModelComposite()
    for j in (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelRZ()):
        root.addJoint(j)
    return pin.buildModelFromUrdf(str(urdf), root)


def pin_maps(model, pm) -> tuple[Any, np.ndarray]:
    """(q, qd -> Pinocchio's q, v; the exsce index of each Pinocchio velocity) for ``model`` on a planar
    base against ``pm`` (continuous joints are Pinocchio's cos/sin joints)."""
    names = [j.name for j in model.movable_joints()]
    joints = [pm.joints[pm.getJointId(n)] for n in names[3:]]

    def to_pin(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qp, vp = np.zeros(pm.nq), np.zeros(pm.nv)
        qp[:3], vp[:3] = q[:3], qd[:3]
        for k, jm in enumerate(joints, start=3):
            qp[jm.idx_q : jm.idx_q + jm.nq] = [np.cos(q[k]), np.sin(q[k])] if jm.nq == 2 else [q[k]]
            vp[jm.idx_v] = qd[k]
        return qp, vp

    return to_pin, np.array([0, 1, 2] + [jm.idx_v for jm in joints])


def tiago_entry(q0: list[float], height: float = 0.0) -> dict[str, Any]:
    """The world file's robot entry: the TIAGo copy on a planar base in the kitchen, facing the table from
    0.45 m back, ``height`` above the floor (0: standing on it; the MJCF exempts the base, its wheels and
    casters from floor contact)."""
    return {
        "urdf": "tiago.urdf",
        "package_path": [str(share())],
        "planar_base": True,
        "frame": "kitchen",
        "pose": {"xyz": [-0.5, -0.45, height], "rpy": [0, 0, 1.5707963267948966]},
        "q0": q0,
    }


def assert_rne_is_pinocchios(model, lib, pm, seed: int, states: int = 10) -> None:
    """``lib.rne`` equals Pinocchio's ``rnea`` of ``pm`` to 1e-9 (relative to the largest torque) at random states."""
    pd = pm.createData()
    to_pin, order = pin_maps(model, pm)
    rng = np.random.default_rng(seed)
    for _ in range(states):
        q, qd, qdd = rng.uniform(-2.0, 2.0, size=(3, model.nv))
        qp, vp = to_pin(q, qd)
        expected = pin.rnea(pm, pd, qp, vp, to_pin(q, qdd)[1])[order]
        np.testing.assert_allclose(lib.rne(q, qd, qdd), expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))


@pytest.fixture(scope="module")
def tiago_world(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path, Path]:
    """(the loaded world, its MJCF, the TIAGo copy): TIAGo on a planar base in the kitchen, via ``exsce-env world``."""
    folder = tmp_path_factory.mktemp("tiago-world")
    urdf = tiago_copy(folder)
    shutil.copy(KITCHEN / "kitchen.floorplan", folder)
    spec = {"world": "kitchen-tiago", "floorplan": "kitchen.floorplan", "objects": [], "robot": tiago_entry(READY)}
    path = folder / "tiago.world.json"
    path.write_text(json.dumps(spec))
    assert env_main(["world", str(path), "-o", str(folder / "out")]) == 0
    return load_world(path), folder / "out" / "mujoco" / "kitchen-tiago.xml", urdf


@pytest.fixture(scope="module")
def tiago_rne(tiago_world) -> Any:
    world = tiago_world[0]
    return exsce.compile(world.robot, solvers=("rne",), gravity=tuple(world.robot_mount[:3, :3].T @ G), cflags=O0)


# -- the --planar-base transform ------------------------------------------------------------------------


def test_the_planar_base_is_three_ordinary_joints_first_with_documented_limits() -> None:
    gen3 = load_model().model
    m = with_planar_base(gen3)
    assert m.root == "world" and m.nq == m.nv == gen3.dof + 3 and not m.is_floating
    assert [j.name for j in m.movable_joints()][:3] == list(BASE)
    x, y, yaw = (m.joint(n) for n in BASE)
    assert (x.type, x.axis, y.type, y.axis) == (
        JointType.PRISMATIC,
        (1.0, 0.0, 0.0),
        JointType.PRISMATIC,
        (0.0, 1.0, 0.0),
    )
    assert (yaw.type, yaw.axis, yaw.child) == (JointType.REVOLUTE, (0.0, 0.0, 1.0), gen3.root)
    assert (x.child, y.parent, y.child, yaw.parent) == ("base_x_link", "base_x_link", "base_y_link", "base_y_link")
    for j in (x, y, yaw):
        assert (j.limits.lower, j.limits.upper, j.limits.velocity, j.limits.effort) == (None, None, 1.0, 1000.0)
    assert m.body("base_x_link").inertia is None and m.body("base_y_link").inertia is None
    assert with_planar_base(gen3) == m  # deterministic


def test_taken_names_are_renamed_deterministically(tmp_path: Path) -> None:
    inertial = (
        '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    links = "".join(f'<link name="{n}">{inertial}</link>' for n in ("world", "base_x_link", "base_y"))
    joint = '<joint name="base_x" type="revolute"><parent link="world"/><child link="base_x_link"/>'
    joint += '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    joint += '<joint name="base_yaw_2" type="fixed"><parent link="base_x_link"/><child link="base_y"/></joint>'
    (tmp_path / "taken.urdf").write_text(f'<robot name="taken">{links}{joint}</robot>')
    m = load_model(urdf=tmp_path / "taken.urdf", planar_base=True).model
    assert m.root == "world_2"
    assert [j.name for j in m.movable_joints()] == ["base_x_2", "base_y_2", "base_yaw", "base_x"]
    assert [b.name for b in m.bodies[:4]] == ["world_2", "base_x_link_2", "base_y_link", "world"]
    names = [*(b.name for b in m.bodies), *(j.name for j in m.joints), *(f.name for f in m.frames)]
    assert len(names) == len(set(names))


def test_gen3_on_a_planar_base_is_pinocchio_with_px_py_rz(tmp_path: Path) -> None:
    urdf = reference("kinova_gen3", "GEN3-7DOF-NOVISION_V12_revolute-variant.urdf")
    model = load_model(urdf=urdf, planar_base=True).model
    pm = pin_on_planar_base(urdf)
    pd = pm.createData()
    assert pm.nq == pm.nv == model.nv == 10
    lib = exsce.compile(model, solvers=("rne", "crba"), cache_dir=tmp_path, cflags=O0)
    assert_rne_is_pinocchios(model, lib, pm, seed=4)
    to_pin, order = pin_maps(model, pm)
    for q in np.random.default_rng(6).uniform(-2.0, 2.0, size=(10, model.nv)):
        mass = pin.crba(pm, pd, to_pin(q, q)[0])
        mass = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_allclose(lib.crba(q), mass[np.ix_(order, order)], rtol=0, atol=1e-9)


def test_tiago_on_a_planar_base_is_pinocchio_with_px_py_rz(tiago_world, tiago_rne) -> None:
    world, _, urdf = tiago_world
    model = world.robot
    assert [j.name for j in model.movable_joints()][:4] == [*BASE, "torso_lift_joint"] and model.nv == 15
    assert_rne_is_pinocchios(model, tiago_rne, pin_on_planar_base(urdf), seed=5)


# -- URDF planar joints -----------------------------------------------------------------------------------

_INERTIAL = (
    '<inertial><origin xyz="0.1 0.05 0.2" rpy="0.1 0.2 0.3"/><mass value="{m}"/>'
    '<inertia ixx="0.3" iyy="0.4" izz="0.5" ixy="0.01" ixz="0.02" iyz="0.03"/></inertial>'
)


def planar_urdf(axis: str = "0 0 1", origin: str = 'xyz="0.3 -0.2 0.1" rpy="0.1 -0.2 0.4"', limit: str = "") -> str:
    """A massless root ``world``, a planar joint ``drive`` to a base and a revolute ``shoulder`` to an arm."""
    return (
        f'<robot name="mobile"><link name="world"/><link name="base">{_INERTIAL.format(m=20)}</link>'
        f'<link name="arm">{_INERTIAL.format(m=2)}</link>'
        f'<joint name="drive" type="planar"><parent link="world"/><child link="base"/><origin {origin}/>'
        f'<axis xyz="{axis}"/>{limit}</joint>'
        '<joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0.1 0 0.5"/>'
        '<axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint></robot>'
    )


@pytest.fixture(scope="module")
def planar_built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Any, Any]]:
    folder = tmp_path_factory.mktemp("planar")
    out = {}
    for key, axis in (("z", "0 0 1"), ("tilted", "1 2 2")):
        (folder / f"{key}.urdf").write_text(planar_urdf(axis))
        model = load_model(urdf=folder / f"{key}.urdf").model
        out[key] = (model, exsce.compile(model, solvers=("rne", "aba", "crba"), cache_dir=folder / "cache", cflags=O0))
    return out


def test_a_urdf_planar_joint_is_the_x_y_yaw_chain(planar_built) -> None:
    model, _ = planar_built["z"]
    assert [(j.name, j.type.value, j.axis) for j in model.movable_joints()] == [
        ("drive_x", "prismatic", (1.0, 0.0, 0.0)),
        ("drive_y", "prismatic", (0.0, 1.0, 0.0)),
        ("drive_yaw", "revolute", (0.0, 0.0, 1.0)),
        ("shoulder", "revolute", (0.0, 1.0, 0.0)),
    ]
    assert [b.name for b in model.bodies] == ["world", "drive_x_link", "drive_y_link", "base", "arm"]
    x = model.joint("drive_x")
    assert x.placement.translation == (0.3, -0.2, 0.1) and x.parent == "world"
    assert model.joint("drive_y").placement.is_identity() and model.joint("drive_yaw").child == "base"
    assert [(j.limits.velocity, j.limits.effort) for j in model.movable_joints()[:3]] == [(1.0, 1000.0)] * 3


def test_a_urdf_planar_joint_is_pinocchios_planar_joint_through_the_chains_jacobian(planar_built) -> None:
    """q_pin = (x, y, cos θ, sin θ, q_arm), v_pin = J qd with J = diag(R(θ)ᵀ, 1, 1): tau = Jᵀ tau_pin,
    M = Jᵀ M_pin J, and qdd = J⁻¹ (aba_pin(q, J qd, J⁻ᵀ tau) − J̇ qd)."""
    _, lib = planar_built["z"]
    pm = pin.buildModelFromXML(planar_urdf())
    pd = pm.createData()
    assert pm.joints[pm.getJointId("drive")].shortname() == "JointModelPlanar" and (pm.nq, pm.nv) == (5, 4)
    rng = np.random.default_rng(22)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-3.0, 3.0, size=(3, 4))
        c, s = np.cos(q[2]), np.sin(q[2])
        jac, jdot = np.eye(4), np.zeros((4, 4))
        jac[:2, :2] = [[c, s], [-s, c]]
        jdot[:2, :2] = qd[2] * np.array([[-s, c], [-c, -s]])
        qp, vp = np.array([q[0], q[1], c, s, q[3]]), jac @ qd
        tau = jac.T @ pin.rnea(pm, pd, qp, vp, jac @ qdd + jdot @ qd)
        np.testing.assert_allclose(lib.rne(q, qd, qdd), tau, rtol=0, atol=1e-9 * max(1.0, np.abs(tau).max()))
        mass = pin.crba(pm, pd, qp)
        mass = jac.T @ (np.triu(mass) + np.triu(mass, 1).T) @ jac
        np.testing.assert_allclose(lib.crba(q), mass, rtol=0, atol=1e-9)
        force = rng.uniform(-20.0, 20.0, size=4)
        acc = np.linalg.solve(jac, pin.aba(pm, pd, qp, vp, np.linalg.solve(jac.T, force)) - jdot @ qd)
        np.testing.assert_allclose(lib.aba(q, qd, force), acc, rtol=0, atol=1e-9 * max(1.0, np.abs(acc).max()))


def test_a_tilted_planar_joint_moves_in_the_plane_orthogonal_to_its_axis(planar_built) -> None:
    """Axis n = (1, 2, 2)/3: u = the coordinate axis least aligned with n (x) made orthogonal to n, v = n × u;
    Pinocchio with PrismaticUnaligned(u), PrismaticUnaligned(v), RevoluteUnaligned(n) at the joint's origin."""
    model, lib = planar_built["tilted"]
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    u = np.array([1.0, 0.0, 0.0]) - n[0] * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    for name, axis in zip(("drive_x", "drive_y", "drive_yaw"), (u, v, n), strict=True):
        np.testing.assert_allclose(model.joint(name).axis, axis, rtol=0, atol=1e-15)
    pm = pin.Model()
    origin = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.4), np.array([0.3, -0.2, 0.1]))
    parent = pm.addJoint(0, pin.JointModelPrismaticUnaligned(u), origin, "x")
    parent = pm.addJoint(parent, pin.JointModelPrismaticUnaligned(v), pin.SE3.Identity(), "y")
    parent = pm.addJoint(parent, pin.JointModelRevoluteUnaligned(n), pin.SE3.Identity(), "yaw")
    frame = pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([0.1, 0.05, 0.2]))
    tensor = np.array([[0.3, 0.01, 0.02], [0.01, 0.4, 0.03], [0.02, 0.03, 0.5]])
    rot_tensor = frame.rotation @ tensor @ frame.rotation.T
    pm.appendBodyToJoint(parent, pin.Inertia(20.0, frame.translation, rot_tensor), pin.SE3.Identity())
    arm = pm.addJoint(parent, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.5])), "shoulder")
    pm.appendBodyToJoint(arm, pin.Inertia(2.0, frame.translation, rot_tensor), pin.SE3.Identity())
    pd = pm.createData()
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-3.0, 3.0, size=(3, 4))
        tau = pin.rnea(pm, pd, q, qd, qdd)
        np.testing.assert_allclose(lib.rne(q, qd, qdd), tau, rtol=0, atol=1e-9 * max(1.0, np.abs(tau).max()))


def test_planar_joint_limits_and_bad_planar_joints(tmp_path: Path) -> None:
    path = tmp_path / "limited.urdf"
    path.write_text(planar_urdf(limit='<limit lower="-1" upper="1" velocity="0.5" effort="200"/>'))
    result = load_model(urdf=path)
    assert [(j.limits.lower, j.limits.velocity, j.limits.effort) for j in result.model.movable_joints()[:3]] == [
        (None, 0.5, 200.0)
    ] * 3
    assert any("lower/upper <limit> of a planar joint is ignored" in w.message for w in result.warnings)
    path.write_text(planar_urdf(axis="0 0 0"))
    assert gen_main(["validate", "--urdf", str(path)]) == 2


# -- options and bad input -----------------------------------------------------------------------------


def test_planar_and_floating_base_together_are_refused_everywhere(tmp_path: Path, capsys) -> None:
    with pytest.raises(UsageError, match="cannot go together"):
        load_model(planar_base=True, floating_base=True)
    with pytest.raises(UsageError, match="has a floating base; a planar base and a floating base"):
        with_planar_base(with_floating_base(load_model().model))
    assert gen_main(["validate", "--planar-base", "--floating-base"]) == 2
    assert "cannot go together" in capsys.readouterr().err
    assert gen_main(["validate", "--planar-base"]) == 0
    assert "10 DoF" in capsys.readouterr().out
    plan = REPO / "tests" / "data" / "world" / "two.floorplan"
    spec: dict[str, Any] = {"world": "w", "floorplan": str(plan), "robot": {"frame": "a", "planar_base": True}}
    for robot, argv, message in [
        ({"floating_base": True}, [], "robot.planar_base: a planar base and a floating base (robot.floating_base)"),
        ({}, ["--floating-base"], "robot.planar_base: a planar base and a floating base (robot.floating_base (--f"),
        ({"planar_base": "yes"}, [], 'robot.planar_base: must be true or false, not "yes"'),
        ({"planar_base": 1}, [], "robot.planar_base: must be true or false, not 1"),
    ]:
        path = tmp_path / "w.world.json"
        path.write_text(json.dumps({**spec, "robot": {**spec["robot"], **robot}}))
        assert env_main(["world", str(path), "-o", str(tmp_path / "out"), *argv]) == 2
        assert f"{path}: {message}" in capsys.readouterr().err
        assert not (tmp_path / "out").exists()
    path.write_text(json.dumps({**spec, "robot": {"frame": "a", "q0": READY[:3] + [0.0] * 7}}))
    assert env_main(["world", str(path), "-o", str(tmp_path / "out"), "--planar-base"]) == 0
    assert env_main(["world", str(path), "-o", str(tmp_path / "out2")]) == 2  # 10 values for 7 joints
    assert "robot.q0: gen3: 10 initial joint positions for 7 joints" in capsys.readouterr().err


# -- TIAGo in the kitchen ------------------------------------------------------------------------------------


def test_tiago_world_loads_in_mujoco_and_its_inverse_dynamics_is_exsce_rne(tiago_world, tiago_rne) -> None:
    mujoco = pytest.importorskip("mujoco")
    world, xml, _ = tiago_world
    m = mujoco.MjModel.from_xml_path(str(xml))
    names = [j.name for j in world.robot.movable_joints()]
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    assert min(ids) >= 0 and ids == sorted(ids)
    # the base's three joints share one MuJoCo body (its massless intermediate bodies cannot move alone)
    assert len({int(m.jnt_bodyid[i]) for i in ids[:3]}) == 1
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base_x_link") == -1
    adr = np.array([m.jnt_qposadr[i] for i in ids])
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    np.testing.assert_array_equal(d.qpos[adr], READY)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    rng = np.random.default_rng(22)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-2.0, 2.0, size=(3, len(names)))
        d.qpos[adr], d.qvel[adr], d.qacc[adr] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        expected = tiago_rne.rne(q, qd, qdd)
        got = d.qfrc_inverse[adr]
        assert np.max(np.abs(got - expected)) <= 1e-9 * max(1.0, float(np.max(np.abs(expected))))


def test_the_bodies_a_planar_base_carries_on_the_floor(planar_built, tiago_world) -> None:
    """The base, the bodies welded to it and its wheels and casters (continuous joints with only fixed and
    continuous joints below); not a limited joint's body, not the torso, arm or head; none without a planar
    base or with a plane that is not horizontal at the mount."""
    tiago = find_planar_base(tiago_world[0].robot)
    assert tiago is not None and [j.name for j in tiago.joints] == list(BASE) and tiago.normal == (0.0, 0.0, 1.0)
    carried = set(tiago.bodies)
    assert {"base_footprint", "base_link", "wheel_left_link", "wheel_right_link", "torso_fixed_link"} <= carried
    assert {f"caster_{side}_{k}_link" for side in ("back_left", "front_right") for k in (1, 2)} <= carried
    assert not carried & {"torso_lift_link", "arm_1_link", "head_1_link", "arm_tool_link"}
    gen3 = load_model(planar_base=True).model
    assert find_planar_base(gen3).bodies == ("base_link",)  # joint_1 is continuous but carries the arm
    assert find_planar_base(load_model().model) is None
    model, _ = planar_built["z"]  # its arm is on a limited joint: it can reach the floor
    base = find_planar_base(model)
    origin = model.joint("drive_x").placement.matrix()  # the planar joint's origin tilts its plane
    assert base.bodies == ("base",) and base.joints[0].name == "drive_x"
    np.testing.assert_allclose(base.normal, origin[:3, 2], rtol=0, atol=1e-15)
    assert floor_bodies(model, np.eye(4)) == frozenset()  # this plane would drive the base into the floor
    level = np.linalg.inv(origin)  # a mount that levels it
    assert floor_bodies(model, level) == {"base"}
    for angle, exempt in ((5e-10, {"base"}), (2e-9, set())):  # the bound is 1e-9 off the vertical
        tip = np.eye(4)
        tip[1:3, 1:3] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
        assert floor_bodies(model, tip @ level) == exempt, angle
    assert floor_bodies(gen3, np.diag([1.0, -1.0, -1.0, 1.0])) == {"base_link"}  # upside down: still level


def test_tiago_stands_on_the_floor_in_mujoco_and_its_base_moves_as_without_contacts(tiago_world) -> None:
    """At floor height the wheels and casters touch the floor and the base's shapes reach into it
    (``mj_geomDistance`` <= 0), yet MuJoCo makes no contact there and a force on the base accelerates it as in
    the same world with contacts disabled; with those geoms' floor bit given back (just outside), the same state
    has base–floor contacts that change the acceleration. A floor raised to the torso still touches the torso
    and the arm (they are not exempt)."""
    mujoco = pytest.importorskip("mujoco")
    world, xml, _ = tiago_world
    assert world.robot_mount[2, 3] == 0.0
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)

    def name(kind: Any, i: int) -> str:
        return mujoco.mj_id2name(m, kind, i) or ""

    geom, body = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY
    floors = [mujoco.mj_name2id(m, geom, f) for f in ("kitchen-floor", "corridor-floor")]
    carried = set(find_planar_base(world.robot).bodies)
    exempt = [g for g in range(m.ngeom) if name(body, int(m.geom_bodyid[g])) in carried and m.geom_contype[g]]
    assert all((m.geom_contype[g], m.geom_conaffinity[g]) == (2, 0) for g in exempt)
    others = [g for g in range(m.ngeom) if m.geom_contype[g] == 2 and g not in exempt]
    assert others and all(m.geom_conaffinity[g] == 1 for g in others)
    assert all((m.geom_contype[f], m.geom_conaffinity[f]) == (1, 4) for f in floors)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    fromto = np.zeros(6)
    gap = {name(geom, g): mujoco.mj_geomDistance(m, d, g, floors[0], 0.1, fromto) for g in exempt}
    for shape in ("wheel_left_link/c0", "wheel_right_link/c0", "caster_front_left_2_link/c0"):
        assert abs(gap[shape]) <= 1e-6, (shape, gap[shape])  # resting on the floor
    assert gap["base_footprint/c0"] <= -0.039  # the capsule round the footprint reaches 4 cm into it

    def contacts() -> set[tuple[str, str]]:
        pairs = {(name(body, int(m.geom_bodyid[c.geom1])), name(geom, c.geom2)) for c in d.contact[: d.ncon]}
        return pairs | {(name(body, int(m.geom_bodyid[c.geom2])), name(geom, c.geom1)) for c in d.contact[: d.ncon]}

    def base_acceleration(force: float) -> float:
        mujoco.mj_resetData(m, d)
        d.qfrc_applied[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "base_x")]] = force
        mujoco.mj_forward(m, d)
        return float(d.qacc[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "base_x")]])

    pushed = base_acceleration(50.0)
    assert not {c for c in contacts() if c[0] in carried}
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    free = base_acceleration(50.0)
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    assert free > 0.1 and abs(pushed - free) <= 1e-9 * abs(free)
    m.geom_conaffinity[exempt] = 1  # just outside: the floor bit back
    held = base_acceleration(50.0)
    assert {c for c in contacts() if c[0] in carried and c[1] == "kitchen-floor"} and abs(held - free) > 0.01 * free
    m.geom_conaffinity[exempt] = 0
    m.geom_pos[floors[0], 2] += 1.0  # the floor slab (5 cm thick) at 0.95-1.0 m: through the torso and the arm
    mujoco.mj_forward(m, d)
    touched = {c[0] for c in contacts() if c[1] == "kitchen-floor"}
    assert touched and not touched & carried and touched & {"torso_lift_link", "arm_1_link", "arm_2_link"}


#: The story's mount height: on the floor. What the planar base carries stands on it: MuJoCo's world and
#: sim's geometric check (*moves safely*) both exempt those bodies from floor contact (docs/floating-base.md).
SIM_HEIGHT = 0.0
END_FRAME = "arm_tool_link_root"


@pytest.fixture(scope="module")
def tiago_sweep(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], dict[str, Any]]:
    """The kitchen story with TIAGo on a planar base (:func:`tiago_entry`, :data:`SIM_HEIGHT` up), the first
    hold, move and reach scenario on sim and mujoco, one sweep; the runs by (scenario, target).

    The binding is the kitchen's with TIAGo's configurations and two choices of the reach: the reach point
    0.2 m above each object (the tool frame is 5 cm above TIAGo's wrist, which would graze the table's edge on
    the way to the kitchen's 0.12 m), and the Cartesian impedance with a rotational stiffness of 2 N·m/rad and
    no posture stiffness on the base joints (the other gains the defaults): the default rotational stiffness,
    derived from TIAGo's light wrist (0.05-0.5 N·m/rad), lets the tool turn up to 180° off its orientation while
    the arm reaches, and a posture holding the base where it started (1467 N/m) leaves the arm, stretched to its
    limits, to cover the 0.92 m from the shoulder to the goal alone (it reaches 0.80 m)."""
    folder = tmp_path_factory.mktemp("tiago-run")
    tiago_copy(folder)
    for name in ("kitchen.bdd", "kitchen.scene", "kitchen.floorplan"):
        shutil.copy(KITCHEN / name, folder / name)
    world = json.loads((KITCHEN / "kitchen.world.json").read_text())
    world["world"] = "kitchen-tiago"
    world["robot"] = {**tiago_entry(HOME, SIM_HEIGHT), "end_frame": END_FRAME}
    (folder / "tiago.world.json").write_text(json.dumps(world, indent=1))
    gains = default_cartesian_gains(load_world(folder / "tiago.world.json").robot, HOME, END_FRAME)
    binding = json.loads((KITCHEN / "kitchen.run.json").read_text())
    configurations = {"k:cfg-home": HOME, "k:cfg-ready": READY, "k:cfg-left": LEFT, "k:cfg-right": RIGHT}
    binding.update(binding="kitchen-tiago", world="tiago.world.json", configurations=configurations)
    binding.pop("variants", None)
    for obj in binding["objects"].values():
        if "approach" in obj:
            obj["approach"] = [0, 0, 0.2]
    reach = {"controller": "cartesian-impedance", "k_ang": 2.0, "k_ns": [0.0, 0.0, 0.0, *gains["k_ns"][3:]]}
    binding["controllers"]["reach"] = reach
    (folder / "tiago.run.json").write_text(json.dumps(binding, indent=1))
    out = folder / "report"
    argv = ["run", str(folder / "kitchen.bdd"), "--binding", str(folder / "tiago.run.json"), "-o", str(out)]
    bdd_main([*argv, "--target", "sim,mujoco", "-n", r"(hold|move|reach) -- 1$", "-j", "2", "-q"])
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    runs = {(r["job"]["scenario"].split(":")[-1], r["job"]["target"]): r for r in results}
    assert set(runs) == {(s, t) for s in ("hold -- 1", "move -- 1", "reach -- 1") for t in ("sim", "mujoco")}
    return runs


def clauses(run: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c["hook"]: c for c in run["record"]["clauses"]}


def test_tiago_holds_and_moves_its_base_torso_and_arm_on_sim_and_mujoco(tiago_sweep) -> None:
    runs = {k: r for k, r in tiago_sweep.items() if k[0] != "reach -- 1"}
    failed = {k: (r["status"], r["reason"]) for k, r in runs.items() if r["status"] != "passed"}
    assert not failed, failed
    for (scenario, target), r in runs.items():
        signals = load_signals(r)
        assert all(f"q_{j}" in signals for j in (*BASE, "torso_lift_joint", "arm_1_joint")), (scenario, target)
        safe = clauses(r)["moves_safely"]
        assert safe["status"] == "passed" and safe["measured"] <= safe["bound"], (scenario, target, safe)
    for target in ("sim", "mujoco"):  # the move (home -> ready) moved the base, the torso and the arm
        goal = [c for c in runs[("move -- 1", target)]["record"]["clauses"] if c["hook"] == "at_configuration"][-1]
        assert goal["status"] == "passed" and goal["measured"] <= goal["bound"] == 0.01


@pytest.mark.parametrize("target", ["sim", "mujoco"])
def test_tiago_reaches_above_the_cup_driving_its_base_on_sim_and_mujoco(tiago_sweep, target: str) -> None:
    """The reach passes, its end frame within 2 cm of the point 0.2 m above the cup within 10 s, without a
    contact and within the joint limits; the base drove at least 0.2 m towards the table (beyond the arm's
    reach from where it started) and the tool kept its orientation within 25°."""
    r = tiago_sweep[("reach -- 1", target)]
    assert r["status"] == "passed", r["reason"]
    near, safe = clauses(r)["is_near"], clauses(r)["moves_safely"]
    assert near["status"] == "passed" and near["measured"] <= near["bound"] == 0.02, near
    assert safe["status"] == "passed" and safe["measured"] <= safe["bound"] == 1.0, safe
    signals = load_signals(r)
    assert max(signals["q_base_x"]) >= 0.2, max(signals["q_base_x"])
    model = load_world(Path(r["job"]["binding"]).parent / "tiago.world.json").robot
    q = np.array([signals[f"q_{j.name}"] for j in model.movable_joints()]).T[::10]
    rot = np.array([frame_kinematics(model, qk, END_FRAME)[0][:3, :3] for qk in q])
    cos = (np.einsum("ij,kij->k", rot[0], rot) - 1.0) / 2.0  # trace(R0ᵀ R) = 1 + 2 cos(angle)
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() <= 25.0


def test_massless_bodies_between_joints_become_joints_of_one_mujoco_body(tmp_path: Path) -> None:
    """A revolute, a prismatic and a revolute joint (skew axes) through two massless links, at a q0 away from
    zero: the three joints share one MJCF body (axes and the hinge's anchor moved into it) and MuJoCo's
    ``mj_inverse`` equals the generated RNE; a massive middle link keeps its own body."""
    mujoco = pytest.importorskip("mujoco")
    from exsce.env.world.mjcf_robot import robot_mjcf_files

    mass = '<inertial><origin xyz="0.05 0.02 0.1"/><mass value="{m}"/><inertia ixx="0.02" iyy="0.03" izz="0.04" '
    mass += 'ixy="0.001" ixz="0" iyz="0.002"/></inertial>'
    lim = '<limit lower="-3" upper="3" effort="100" velocity="2"/>'

    def urdf(middle: str) -> str:
        links = f'<link name="base">{mass.format(m=5)}</link><link name="m1">{middle}</link><link name="m2"/>'
        links += f'<link name="end">{mass.format(m=2)}</link><link name="tip">{mass.format(m=1)}</link>'
        joints = [
            ("j1", "revolute", "base", "m1", '<origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/>', "0.3 0.5 0.8"),
            ("j2", "prismatic", "m1", "m2", "", "1 -1 0.5"),
            ("j3", "revolute", "m2", "end", "", "0 1 1"),
            ("j4", "revolute", "end", "tip", '<origin xyz="0 0 0.4"/>', "1 0 0"),
        ]
        for name, kind, parent, child, origin, axis in joints:
            links += f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>{origin}'
            links += f'<axis xyz="{axis}"/>{lim}</joint>'
        return f'<robot name="skew">{links}</robot>'

    q0 = [0.7, -0.4, 1.1, 0.3]
    for middle, bodies in (("", 1), (mass.format(m=1), 2)):
        (tmp_path / "skew.urdf").write_text(urdf(middle))
        model = load_model(urdf=tmp_path / "skew.urdf").model
        flags = {"contact": "disable", "constraint": "disable"}
        m = mujoco.MjModel.from_xml_string(robot_mjcf_files(model, q0=q0, flags=flags).text)
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ("j1", "j2", "j3", "j4")]
        assert len({int(m.jnt_bodyid[i]) for i in ids[:3]}) == bodies
        lib = exsce.compile(model, solvers=("rne",), cache_dir=tmp_path / "cache", cflags=O0)
        d = mujoco.MjData(m)
        mujoco.mj_resetData(m, d)
        np.testing.assert_array_equal(d.qpos[ids], q0)
        rng = np.random.default_rng(9)
        for _ in range(10):
            q, qd, qdd = rng.uniform(-2.0, 2.0, size=(3, 4))
            d.qpos[ids], d.qvel[ids], d.qacc[ids] = q, qd, qdd
            mujoco.mj_inverse(m, d)
            expected = lib.rne(q, qd, qdd)
            assert np.max(np.abs(d.qfrc_inverse[ids] - expected)) <= 1e-9 * max(1.0, float(np.abs(expected).max()))
