"""Models whose mass matrix is singular (issue 8, item 1): kinematics-only URDFs, point masses on axes.

Pinocchio, built from the same URDF files by its own parser, is the oracle: its CRBA
shows the matrix is singular (rank = DoF − the joints exsce reports), and exsce's
kinematics, RNE, gravity, Jacobian and CRBA, compiled once per model, agree with it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exsce.cli import main
from exsce.codegen import generate_project, generate_sources
from exsce.errors import ExsceError, ModelError
from exsce.model import load_model
from exsce.model.dynamics_check import singular_joints
from exsce.synth.solvers import SOLVERS

from codegen_support import assert_close, build_project, compile_model, pose12_to_matrix, run_main

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).resolve().parent / "data" / "urdf"
KIN_ONLY = DATA / "kinematics_only.urdf"
POINT_MASS = DATA / "point_mass_on_axis.urdf"
#: the joints about which the moved bodies have no inertia, by construction of the files
SINGULAR = {KIN_ONLY: ["j1", "j2", "j3"], POINT_MASS: ["j3"]}
NO_ABA = [s for s in SOLVERS if s != "aba"]


def _configurations(n: int, count: int = 4) -> np.ndarray:
    return np.random.default_rng(81).uniform(-1.0, 1.0, size=(count, n))


def _pinocchio_mass_matrix(urdf: Path, q: np.ndarray) -> np.ndarray:
    pm = pin.buildModelFromUrdf(str(urdf))
    m = pin.crba(pm, pm.createData(), q)
    return np.triu(m) + np.triu(m, 1).T


@pytest.mark.parametrize("urdf", [KIN_ONLY, POINT_MASS], ids=lambda p: p.stem)
def test_singular_joints_match_the_rank_of_pinocchios_mass_matrix(urdf: Path) -> None:
    model = load_model(urdf=urdf).model
    found = [s.joint for s in singular_joints(model)]
    assert found == SINGULAR[urdf]
    for q in _configurations(model.dof):
        m = _pinocchio_mass_matrix(urdf, q)
        rank = np.linalg.matrix_rank(m, tol=1e-12 * max(1.0, float(np.abs(m).max())))
        assert rank == model.dof - len(found)


def test_a_regular_model_has_no_singular_joint() -> None:
    assert singular_joints(load_model().model) == []


def test_two_coaxial_joints_with_a_massless_link_between_them_are_found(tmp_path: Path) -> None:
    """D = 0 at the first joint although the bodies it moves have mass: the second joint takes the motion."""
    text = POINT_MASS.read_text().replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>')
    text = text.replace('<origin xyz="0 0.3 0"/><mass value="0.5"/>', '<origin xyz="0.1 0.3 0"/><mass value="0.5"/>')
    text = text.replace('type="prismatic"', 'type="revolute"').replace('<origin xyz="0 0.1 0.1"/>', "")
    text = text.replace('<mass value="1"/>', '<mass value="0"/>').replace(
        '<inertia ixx="0.004" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.003"/>',
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
    )
    urdf = tmp_path / "coaxial.urdf"
    urdf.write_text(text)
    model = load_model(urdf=urdf).model
    found = singular_joints(model)
    assert [s.joint for s in found] == ["j2"]
    assert not found[0].massless
    q = _configurations(model.dof)[0]
    m = _pinocchio_mass_matrix(urdf, q)
    assert np.linalg.matrix_rank(m, tol=1e-12 * float(np.abs(m).max())) == model.dof - 1


@pytest.fixture(scope="module", params=[KIN_ONLY, POINT_MASS], ids=lambda p: p.stem)
def compiled(request, tmp_path_factory):
    """The model, its solvers without ABA (compiled once) and Pinocchio's model of the same URDF."""
    urdf = request.param
    model = load_model(urdf=urdf).model
    lib = compile_model(model, tmp_path_factory.mktemp(urdf.stem), solvers=NO_ABA)
    pm = pin.buildModelFromUrdf(str(urdf))
    assert list(pm.names)[1:] == [j.name for j in model.movable_joints()]
    return model, lib, pm


def test_kinematics_dynamics_and_jacobian_agree_with_pinocchio(compiled) -> None:
    model, lib, pm = compiled
    data = pm.createData()
    end = pm.getFrameId("tool")
    rng = np.random.default_rng(3)
    for q in _configurations(model.dof):
        qd, qdd = rng.normal(size=model.dof), rng.normal(size=model.dof)
        pin.framesForwardKinematics(pm, data, q)
        _, frame = lib.fpk(q)
        assert_close(pose12_to_matrix(frame), data.oMf[end].homogeneous, what="fpk end frame")
        assert_close(lib.rne(q, qd, qdd), pin.rnea(pm, data, q, qd, qdd), what="rne")
        assert_close(lib.gravity(q), pin.computeGeneralizedGravity(pm, data, q), what="gravity")
        assert_close(lib.crba(q), _pinocchio_mass_matrix(Path(model.sources[0]), q), what="crba")
        j = pin.computeFrameJacobian(pm, data, q, end, pin.LOCAL_WORLD_ALIGNED)
        assert_close(lib.jacobian(q), np.vstack([j[3:], j[:3]]), what="jacobian")


def test_the_print_target_builds_every_solver_but_aba(tmp_path: Path) -> None:
    model = load_model(urdf=KIN_ONLY).model
    written = generate_project(model, "fpk", "print", tmp_path / "out")
    sources = sorted(p.name for p in written if p.suffix == ".c" and p.parent.name == "src")
    assert sources == sorted(f"kinonly_{s}.c" for s in NO_ABA)


@pytest.mark.parametrize(
    "call",
    [
        lambda m, out: generate_project(m, "gravity", "sim", out),
        lambda m, out: generate_project(m, "rne", "print", out, solvers=["rne", "aba"]),
    ],
    ids=["sim-target", "explicit-aba"],
)
def test_what_needs_aba_is_an_error_naming_the_joint(tmp_path: Path, call) -> None:
    model = load_model(urdf=POINT_MASS).model
    with pytest.raises(ModelError) as err:
        call(model, tmp_path / "out")
    text = err.value.render()
    assert "joint 'j3'" in text and "no inertia about its axis" in text and "forward dynamics (ABA)" in text
    assert "warning" not in text
    assert not (tmp_path / "out").exists()


def test_lowering_aba_alone_names_the_joint_not_a_zero_division() -> None:
    model = load_model(urdf=KIN_ONLY).model
    with pytest.raises(ExsceError) as err:
        generate_sources(model, ["aba"])
    assert "joint j3" in str(err.value) and "ZeroDivisionError" not in str(err.value)


def test_validate_warns_and_strict_rejects(capsys) -> None:
    assert main(["validate", "--urdf", str(POINT_MASS)]) == 0
    err = capsys.readouterr().err
    assert "joint 'j3': warning: the bodies it moves (l3, tool) have no inertia about its axis" in err
    assert main(["validate", "--strict", "--urdf", str(POINT_MASS)]) == 2
    assert "joint 'j3'" in capsys.readouterr().err


def test_generate_from_the_command_line(tmp_path: Path) -> None:
    """fpk for the print target works (exit 0, a warning); the sim target exits 2 without output."""
    exe = [sys.executable, "-m", "exsce.cli"]
    ok = subprocess.run(
        [*exe, "generate", "--urdf", str(KIN_ONLY), "--target", "print", "--solver", "fpk", "-o", str(tmp_path / "p")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stderr
    assert "joint 'j1': warning:" in ok.stderr and "ZeroDivisionError" not in ok.stderr
    # the documented build works and main's end-frame pose is Pinocchio's
    q = np.array([0.3, 0.2, -0.4])
    rows, _ = run_main(build_project(tmp_path / "p"), q.reshape(1, -1))
    pm = pin.buildModelFromUrdf(str(KIN_ONLY))
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q)
    assert_close(pose12_to_matrix(rows[0]), data.oMf[pm.getFrameId("tool")].homogeneous, what="print main fpk")
    bad = subprocess.run(
        [*exe, "generate", "--urdf", str(KIN_ONLY), "--target", "sim", "-o", str(tmp_path / "s")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2
    assert "Traceback" not in bad.stderr and "sim and kinova_gen3 targets need it" in bad.stderr
    assert not (tmp_path / "s").exists()


def test_jsonld_model_without_inertias_warns_naming_the_joints(tmp_path: Path) -> None:

    doc = json.loads((DATA.parent / "broken" / "base_valid.json").read_text(encoding="utf-8"))
    doc["@graph"] = [n for n in doc["@graph"] if "inertia" not in n.get("@id", "")]
    path = tmp_path / "massless.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    result = load_model([path])
    found = [w.render() for w in result.warnings if "forward dynamics (ABA) is undefined" in w.message]
    assert [w.split(": ")[1] for w in found] == ["rob:j1", "rob:j2"]
    assert all(w.startswith(f"{path}: ") and "rob:link2)" in w for w in found)


def test_a_matrix_singular_only_at_special_configurations_is_not_reported(tmp_path: Path) -> None:
    """Planar 2R arm, massless first link, point mass at the end: M(q) is singular only when q2 = 0."""
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(
        """<robot name="planar">
  <link name="base"/><link name="l1"/>
  <link name="l2"><inertial><origin xyz="0.3 0 0"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>""",
        encoding="utf-8",
    )
    model = load_model(urdf=urdf).model
    assert singular_joints(model) == []
    stretched = _pinocchio_mass_matrix(urdf, np.array([0.4, 0.0]))
    assert abs(np.linalg.det(stretched)) < 1e-15
    for q2 in (0.5, 1.0, -2.0):  # det M = (m l1 l2 sin q2)² for this arm
        det = np.linalg.det(_pinocchio_mass_matrix(urdf, np.array([0.4, q2])))
        assert det == pytest.approx((0.2 * 0.3 * np.sin(q2)) ** 2, rel=1e-9)
