"""Any robot's MJCF: ROS URDFs rooted at ``world``, URDF geometry and meshes, MuJoCo compiling before writing.

Oracles: MuJoCo itself (it compiles what exsce writes, its ``mj_inverse`` of the UR5 world equals exsce's
generated RNE) and trimesh (the meshes written back). Meshes come from tiny ROS packages built here.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pytest
import shapely
import trimesh

import exsce
from exsce.cli import main as gen_main
from exsce.env.cli import main as env_main
from exsce.env.world import load_world, write_world
from exsce.env.world.mjcf_robot import robot_mjcf_files
from exsce.env.world.objects import JointSpec, LinkSpec, box_inertia, object_document
from exsce.errors import ModelError
from exsce.model import load_model
from exsce.model.index import JointType
from exsce.model.link_geometry import find_package
from exsce.output import MANIFEST

from conftest import example_robot

mujoco = pytest.importorskip("mujoco")
DATA = Path(__file__).parent / "data" / "world"
G = np.array([0.0, 0.0, -9.81])
INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'


@pytest.fixture(scope="module")
def ur5() -> Path:
    return example_robot("ur_description/urdf/ur5_robot.urdf")


def _world_file(folder: Path, name: str, robot: dict, objects: list | None = None) -> Path:
    spec = {"world": name, "floorplan": str(DATA / "two.floorplan"), "robot": robot, "objects": objects or []}
    path = folder / f"{name}.world.json"
    path.write_text(json.dumps(spec))
    return path


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _inverse(m, q, qd, qdd, adr) -> np.ndarray:
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    d.qpos[adr], d.qvel[adr], d.qacc[adr] = q, qd, qdd
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse[adr].copy()


# -- the UR5 (root link `world`) ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def ur5_world(ur5, tmp_path_factory):
    """``exsce-env world`` of the UR5 mounted in room a (ROS_PACKAGE_PATH names example-robot-data's folder)."""
    folder = tmp_path_factory.mktemp("ur5")
    robot = {
        "model": {"urdf": str(ur5)},
        "frame": "a",
        "pose": {"xyz": [0.4, 0.3, 0.7], "rpy": [0.2, -0.1, 0.9]},
        "q0": [0.1, -0.5, 0.4, 0.2, -0.3, 0.6],
    }
    path = _world_file(folder, "ur5-two", robot)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_PACKAGE_PATH", str(ur5.parents[4]))
        assert env_main(["world", str(path), "-o", str(folder / "out")]) == 0
        world = load_world(path)
    return world, folder / "out" / "mujoco" / "ur5-two.xml"


def test_ur5_world_loads_in_mujoco_and_its_inverse_dynamics_is_exsce_rne(ur5_world):
    world, xml = ur5_world
    m = mujoco.MjModel.from_xml_path(str(xml))
    names = [m.body(i).name for i in range(m.nbody)]
    assert names.count("world") == 1 and names[0] == "world"  # the URDF's massless root merged into it
    joints = [j.name for j in world.robot.movable_joints()]
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joints]
    assert min(ids) >= 0 and ids == sorted(ids)
    adr = np.array([m.jnt_qposadr[i] for i in ids])
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    np.testing.assert_array_equal(d.qpos[adr], world.robot_q0)
    lib = exsce.compile(world.robot, solvers=("rne",), gravity=tuple(world.robot_mount[:3, :3].T @ G))
    rng = np.random.default_rng(22)
    for _ in range(20):
        q, qd, qdd = (rng.uniform(-3, 3, size=6) for _ in range(3))
        expected = lib.rne(q, qd, qdd)
        got = _inverse(m, q, qd, qdd, adr)
        assert np.max(np.abs(got - expected)) <= 1e-9 * max(1.0, float(np.max(np.abs(expected))))


def test_ur5_alone_and_with_its_meshes_is_the_same_robot(ur5):
    """The mujoco target's document (robot alone, naming rule, URDF meshes) compiles; the bodies stay put."""
    result = load_model(urdf=ur5, package_path=[ur5.parents[4]])
    files = robot_mjcf_files(result.model, geometry=result.geometry)
    m = mujoco.MjModel.from_xml_string(files.text, files.assets)
    bare = mujoco.MjModel.from_xml_string(robot_mjcf_files(result.model).text)
    assert [m.body(i).name for i in range(m.nbody)] == [bare.body(i).name for i in range(bare.nbody)]
    mesh = mujoco.mjtGeom.mjGEOM_MESH
    arm = [i for i in range(m.ngeom) if m.geom_type[i] == mesh and m.geom_contype[i]]
    assert len(arm) == 7 and all(m.geom_group[i] == 1 for i in arm)  # 7 links with collision meshes
    shown = [i for i in range(m.ngeom) if m.geom_type[i] == mesh and not m.geom_contype[i]]
    assert all(m.geom_conaffinity[i] == 0 and m.geom_group[i] == 2 for i in shown)
    for name in ("ee_link", "tool0", "base"):  # ee_link has a URDF box; the others keep the capsule scheme
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        kinds = {int(m.geom_type[i]) for i in range(m.ngeom) if m.geom_bodyid[i] == bid}
        assert kinds == ({int(mujoco.mjtGeom.mjGEOM_BOX)} if name == "ee_link" else {int(mujoco.mjtGeom.mjGEOM_SPHERE)})


def test_mujoco_target_of_the_ur5_alone(ur5, tmp_path, capsys):
    out = tmp_path / "p"
    code = gen_main(["generate", "--urdf", str(ur5), "--target", "mujoco", "--package-path", str(ur5.parents[4]),
                     "-o", str(out), "-q"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    m = mujoco.MjModel.from_xml_path(str(out / "world.xml"))
    assert m.nmesh == 14 and sorted(p.name for p in (out / "meshes" / "ur5").iterdir())[:2] == [
        "base.stl",
        "base_hull.stl",
    ]


# -- names ----------------------------------------------------------------------------------------------


def _urdf(links: dict[str, str], joints: list[tuple[str, str, str, str]]) -> str:
    body = "".join(f'<link name="{n}">{inner}</link>' for n, inner in links.items())
    for name, kind, parent, child in joints:
        body += (
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            '<origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="1"/></joint>'
        )
    return f'<robot name="bot">{body}</robot>'


@pytest.mark.parametrize(
    ("links", "joints", "expected"),
    [
        # a root `world` with a mass is a body of its own, renamed
        ({"world": INERTIAL, "arm": INERTIAL}, [("j", "revolute", "world", "arm")], ["world", "world_2", "arm"]),
        # a link `world` below the root is renamed too; the joints keep their names
        (
            {"base": INERTIAL, "world": INERTIAL, "world_2": INERTIAL},
            [("j", "revolute", "base", "world"), ("k", "revolute", "world", "world_2")],
            ["world", "base", "world_3", "world_2"],
        ),
    ],
)
def test_taken_body_names_are_renamed(tmp_path, links, joints, expected):
    path = tmp_path / "bot.urdf"
    path.write_text(_urdf(links, joints))
    model = load_model(urdf=path).model
    m = mujoco.MjModel.from_xml_string(robot_mjcf_files(model).text)
    assert [m.body(i).name for i in range(m.nbody)] == expected
    assert [m.joint(i).name for i in range(m.njnt)] == [j.name for j in model.movable_joints()]


def test_world_mujoco_refuses_is_exit_2_with_its_message_and_nothing_written(tmp_path, capsys):
    urdf = tmp_path / "massless.urdf"  # exsce imports it (a warning: the moving link has no mass)
    urdf.write_text(_urdf({"base": INERTIAL, "arm": ""}, [("j", "revolute", "base", "arm")]))
    world = _world_file(tmp_path, "refused", {"model": {"urdf": str(urdf)}, "frame": "a"})
    out = tmp_path / "out"
    assert env_main(["world", str(world), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{world}: mujoco/refused.xml: MuJoCo cannot load it: Error: mass and inertia of moving bodies" in err
    assert "Traceback" not in err and not out.exists()


# -- meshes from ROS packages ---------------------------------------------------------------------------


def _l_shape() -> trimesh.Trimesh:
    poly = shapely.Polygon([(0, 0), (0.2, 0), (0.2, 0.05), (0.05, 0.05), (0.05, 0.2), (0, 0.2)])
    return trimesh.creation.extrude_polygon(poly, 0.1)


@pytest.fixture
def tiny(tmp_path):
    """A URDF of two links: a convex box mesh from package `tinybot` (folder named so), a non-convex L
    from `tinyparts` (a folder named otherwise, its package.xml names it), a sphere, and a bare link."""
    pkgs = tmp_path / "pkgs"
    (pkgs / "tinybot" / "meshes").mkdir(parents=True)
    (pkgs / "tinybot" / "package.xml").write_text("<package><name>tinybot</name></package>")
    trimesh.creation.box((0.1, 0.1, 0.3)).export(pkgs / "tinybot" / "meshes" / "link.stl")
    (pkgs / "parts-src" / "m").mkdir(parents=True)
    (pkgs / "parts-src" / "package.xml").write_text("<package format='3'><name> tinyparts </name></package>")
    _l_shape().export(pkgs / "parts-src" / "m" / "ell.obj")
    urdf = tmp_path / "robot" / "tiny.urdf"
    urdf.parent.mkdir()
    collision = (
        '<collision><origin xyz="0 0 0.15" rpy="0 0 0.3"/><geometry>'
        '<mesh filename="package://tinybot/meshes/link.stl" scale="2"/></geometry></collision>'
        '<collision><geometry><sphere radius="0.05"/></geometry></collision>'
    )
    visual = '<visual><geometry><mesh filename="package://tinyparts/m/ell.obj"/></geometry></visual>'
    urdf.write_text(
        _urdf(
            {"base": INERTIAL + collision, "arm": INERTIAL + visual, "tip": INERTIAL},
            [("j1", "revolute", "base", "arm"), ("j2", "revolute", "arm", "tip")],
        )
    )
    return urdf, pkgs


def _geoms(m, body: str) -> list[tuple[int, int, int, int]]:
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    return [
        (int(m.geom_type[i]), int(m.geom_contype[i]), int(m.geom_conaffinity[i]), int(m.geom_group[i]))
        for i in range(m.ngeom)
        if m.geom_bodyid[i] == bid
    ]


@pytest.mark.parametrize("how", ["--package-path", "ROS_PACKAGE_PATH"])
def test_package_meshes_found_and_the_non_convex_one_collides_as_its_hull(tiny, tmp_path, monkeypatch, how):
    urdf, pkgs = tiny
    out = tmp_path / "p"
    args = ["generate", "--urdf", str(urdf), "--target", "mujoco", "-o", str(out), "-q"]
    if how == "--package-path":
        args += ["--package-path", str(tmp_path / "elsewhere"), "--package-path", str(pkgs)]
    else:
        monkeypatch.setenv("ROS_PACKAGE_PATH", f"{tmp_path / 'elsewhere'}:{pkgs}")
    assert gen_main(args) == 0
    m = mujoco.MjModel.from_xml_path(str(out / "world.xml"))
    mesh, sphere = int(mujoco.mjtGeom.mjGEOM_MESH), int(mujoco.mjtGeom.mjGEOM_SPHERE)
    assert _geoms(m, "base") == [(mesh, 2, 1, 1), (sphere, 2, 1, 1)]  # the convex box: one geom
    assert _geoms(m, "arm") == [(mesh, 2, 1, 1), (mesh, 0, 0, 2)]  # the L: its hull collides, itself shown
    assert _geoms(m, "tip") == [(sphere, 2, 1, 1)]  # no geometry: the capsule scheme's sphere
    written = {p.name: trimesh.load(p) for p in (out / "meshes" / "bot").iterdir()}
    assert sorted(written) == ["ell.stl", "ell_hull.stl", "link.stl"]
    np.testing.assert_allclose(written["link.stl"].extents, [0.2, 0.2, 0.6], atol=1e-7)  # scale 2
    hull, ell = written["ell_hull.stl"], written["ell.stl"]
    assert hull.is_watertight and len(hull.vertices) == 10  # the L's hull: 5 corners at each end
    assert hull.volume == pytest.approx((0.2 * 0.2 - 0.15**2 / 2) * 0.1)
    assert ell.volume == pytest.approx(_l_shape().volume)
    cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "arm/c0")
    assert m.mesh(m.geom_dataid[cid]).name == "ell_hull"


def test_missing_package_mesh_is_exit_2_naming_link_and_path_only_where_geometry_is_needed(tiny, tmp_path, capsys):
    urdf, pkgs = tiny
    (pkgs / "tinybot" / "meshes" / "link.stl").unlink()
    out = tmp_path / "p"
    args = ["generate", "--urdf", str(urdf), "--package-path", str(pkgs), "-o", str(out), "-q"]
    assert gen_main([*args, "--target", "mujoco"]) == 2
    err = capsys.readouterr().err
    assert f"{urdf}: link 'base': mesh 'package://tinybot/meshes/link.stl' not found: no such file" in err
    assert "Traceback" not in err and not out.exists()
    assert gen_main([*args, "--target", "print"]) == 0  # the solvers need no mesh
    assert gen_main(["generate", "--urdf", str(urdf), "--target", "print", "-o", str(tmp_path / "q"), "-q"]) == 0


def _tiny_world(tiny, tmp_path: Path, name: str = "tiny-two"):
    urdf, pkgs = tiny
    robot = {"urdf": str(urdf), "package_path": [str(pkgs)], "frame": "a", "pose": {"xyz": [0, 0, 0.5]}}
    world = load_world(_world_file(tmp_path, name, robot))
    assert world.robot_geometry is not None and world.package_path == (Path(pkgs),)
    return world


def test_world_with_meshes_written_with_the_xml_deterministically(tiny, tmp_path):
    world = _tiny_world(tiny, tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    write_world(world, a)
    write_world(_tiny_world(tiny, tmp_path), b)
    assert _tree(a) == _tree(b)
    meshes = sorted(p.relative_to(a).as_posix() for p in (a / "mujoco" / "meshes").rglob("*.stl"))
    assert meshes == [f"mujoco/meshes/tiny-two/{n}.stl" for n in ("ell", "ell_hull", "link")]
    mujoco.MjModel.from_xml_path(str(a / "mujoco" / "tiny-two.xml"))
    manifest = (a / MANIFEST).read_text()
    assert all(f"  {rel}\n" in manifest for rel in meshes)


def test_world_with_a_missing_mesh_writes_nothing(tiny, tmp_path):
    urdf, pkgs = tiny
    shutil.rmtree(pkgs / "parts-src")
    world = _tiny_world(tiny, tmp_path)
    with pytest.raises(ModelError) as exc:
        write_world(world, tmp_path / "out")
    assert f"{urdf}: link 'arm': mesh 'package://tinyparts/m/ell.obj' not found: package 'tinyparts'" in str(exc.value)
    assert not (tmp_path / "out").exists()


def test_hostile_mesh_file_names_stay_in_the_output_folder(tmp_path):
    meshes = tmp_path / "robot" / "m"
    meshes.mkdir(parents=True)
    names = ["...stl", "..\\..\\evil.stl", "a b;<&>'\".stl"]
    for n in names:
        trimesh.creation.box((0.1, 0.1, 0.1)).export(meshes / n, file_type="stl")
    shapes = "".join(
        f"<collision><geometry><mesh filename={quoteattr('m/' + n)}/></geometry></collision>" for n in names
    )
    urdf = tmp_path / "robot" / "bad.urdf"
    urdf.write_text(_urdf({"base": INERTIAL + shapes, "arm": INERTIAL}, [("j", "revolute", "base", "arm")]))
    result = load_model(urdf=urdf)
    assert result.geometry is not None and not result.geometry.problems, result.geometry
    files = robot_mjcf_files(result.model, geometry=result.geometry)
    assert sorted(files.assets) == ["meshes/bot/a_b.stl", "meshes/bot/evil.stl", "meshes/bot/mesh.stl"]
    assert all(re.fullmatch(r"meshes/bot/[A-Za-z0-9_]+\.stl", f) for f in re.findall(r'file="([^"]*)"', files.text))
    out = tmp_path / "p"
    assert gen_main(["generate", "--urdf", str(urdf), "--target", "mujoco", "-o", str(out), "-q"]) == 0
    assert {p.name for p in (out / "meshes" / "bot").iterdir()} == {"a_b.stl", "evil.stl", "mesh.stl"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p", "robot"]


# -- objects with meshes ---------------------------------------------------------------------------------


def test_object_mesh_shapes_are_mesh_assets(tmp_path):
    _l_shape().export(tmp_path / "ell.stl")
    doc = object_document(
        "bracket",
        [
            LinkSpec(
                "foot", 1.0, (0, 0, 0.05), box_inertia(1.0, 0.2, 0.2, 0.1), [("box", (0.2, 0.2, 0.1), (0, 0, 0.05))]
            ),
            LinkSpec("top", 1.0, (0, 0, 0.05), box_inertia(1.0, 0.2, 0.2, 0.1), [("box", (0.2, 0.2, 0.1), (0, 0, 0))]),
        ],
        [JointSpec("weld", JointType.FIXED, "foot", "top", (0.0, 0.0, 0.1))],
        {"standing": {}},
        "standing",
    )
    (node,) = [n for n in doc["@graph"] if n.get("@id") == "o:top-geometry-0-shape"]
    node.clear()
    node.update({"@id": "o:top-geometry-0-shape", "@type": "MeshGeometry", "mesh-uri": "ell.stl", "scale": 1.0})
    (tmp_path / "bracket.json").write_text(json.dumps(doc))
    objects = [{"name": "b-1", "object": str(tmp_path / "bracket.json"), "frame": "a", "pose": {"xyz": [1, 0.5, 0]}}]
    path = _world_file(tmp_path, "with-bracket", {"model": [], "frame": "a"}, objects)
    assert env_main(["world", str(path), "-o", str(tmp_path / "out")]) == 0
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "mujoco" / "with-bracket.xml"))
    mesh, box = int(mujoco.mjtGeom.mjGEOM_MESH), int(mujoco.mjtGeom.mjGEOM_BOX)
    assert _geoms(m, "b-1/top") == [(mesh, 1, 2, 0), (mesh, 0, 0, 2)]  # group 0, as its boxes
    assert _geoms(m, "b-1/foot") == [(box, 1, 2, 0)]
    assert sorted(p.name for p in (tmp_path / "out" / "mujoco" / "meshes" / "with-bracket").iterdir()) == [
        "ell.stl",
        "ell_hull.stl",
    ]


# -- the package search path -------------------------------------------------------------------------------


def test_find_package_rules(tmp_path):
    (tmp_path / "a" / "pkg").mkdir(parents=True)
    (tmp_path / "b" / "x").mkdir(parents=True)
    (tmp_path / "b" / "x" / "package.xml").write_text("<package><name>named</name></package>")
    (tmp_path / "b" / "package.xml").write_text("<package><name>self</name></package>")
    search = [tmp_path / "a", tmp_path / "b"]
    assert find_package("pkg", search) == tmp_path / "a" / "pkg"
    assert find_package("named", search) == tmp_path / "b" / "x"
    assert find_package("self", search) == tmp_path / "b"
    for bad in ("nope", "", "..", "a/pkg"):
        assert find_package(bad, search) is None


# -- floating bases (opt-in: the consumers that drive one come later) ------------------------------------


def _xyzw_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation of a floating base's ``q`` (its quaternion x y z w: ``q[3:7]``)."""
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, np.array([q[6], q[3], q[4], q[5]]))
    return r.reshape(3, 3)


@pytest.mark.parametrize("which", ["gen3", "ur5"])
def test_floating_base_exports_with_a_free_joint_and_mj_inverse_is_exsce_rne(which, ur5):
    """--floating-base: the massless root merged, the base a top-level body with a <freejoint> (the UR5's
    base is its massless URDF link `world`: renamed). MuJoCo's free-joint coordinates converted: position
    and quaternion in the world, linear velocity and force in the world frame, angular in the base's."""
    model = load_model(urdf=ur5, floating_base=True).model if which == "ur5" else load_model(floating_base=True).model
    rng = np.random.default_rng(6)

    def random_q() -> np.ndarray:
        quat = rng.normal(size=4)
        return np.concatenate([rng.uniform(-1, 1, 3), quat / np.linalg.norm(quat), rng.uniform(-2, 2, model.nq - 7)])

    mount = np.eye(4)
    mount[:3, :3], mount[:3, 3] = _xyzw_matrix(random_q()), [0.3, -0.2, 0.5]
    q0 = random_q()
    files = robot_mjcf_files(model, mount=mount, q0=q0, floating=True)
    m = mujoco.MjModel.from_xml_string(files.text)
    names = [m.body(i).name for i in range(m.nbody)]
    assert names[:2] == (["world", "world_3"] if which == "ur5" else ["world", "base_link"])
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.joint(0).name == "root_joint" and m.body_parentid[1] == 0
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    np.testing.assert_allclose(d.qpos[:3], mount[:3, :3] @ q0[:3] + mount[:3, 3], atol=1e-12)
    np.testing.assert_array_equal(d.qpos[7:], q0[7:])
    lib = exsce.compile(model, solvers=("rne",), gravity=tuple(mount[:3, :3].T @ G))
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    for _ in range(10):
        q, v, a = random_q(), rng.uniform(-2, 2, model.nv), rng.uniform(-2, 2, model.nv)
        r = mount[:3, :3] @ _xyzw_matrix(q)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, r.ravel())
        d.qpos[:] = np.concatenate([mount[:3, :3] @ q[:3] + mount[:3, 3], quat, q[7:]])
        d.qvel[:] = np.concatenate([r @ v[:3], v[3:]])
        d.qacc[:] = np.concatenate([r @ (a[:3] + np.cross(v[3:6], v[:3])), a[3:]])
        mujoco.mj_inverse(m, d)
        got = np.concatenate([r.T @ d.qfrc_inverse[:3], d.qfrc_inverse[3:]])
        expected = lib.rne(q, v, a)
        assert np.max(np.abs(got - expected)) <= 1e-9 * max(1.0, float(np.max(np.abs(expected))))


def test_floating_base_stays_refused_unless_asked(ur5):
    model = load_model(urdf=ur5, floating_base=True).model
    with pytest.raises(exsce.errors.UsageError, match="the MJCF robot export does not support a floating base"):
        robot_mjcf_files(model)
