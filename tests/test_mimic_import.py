"""Mimic joints: URDF <mimic> becomes Joint.mimic (no coordinate of its own), JSON-LD JointMimic,
--mimic independent, the checks (exit 2), and the Pinocchio oracle for constrained models."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from exsce.cli import main
from exsce.errors import ModelError
from exsce.model import Mimic, load_model
from exsce.model.api import load_documents
from exsce.model.floating import with_independent_mimic
from exsce.model.jsonld_export import model_to_jsonld
from exsce.model.urdf import default_namespace, read_urdf_text
from exsce.model.urdf_writer import model_to_urdf

from codegen_support import pin_oracle, pinocchio_mimic_model, random_state
from conftest import assert_models_close, example_robot_data_robots
from strategies import mimic_models

pin = pytest.importorskip("pinocchio")

INERTIAL = (
    '<inertial><origin xyz="0.05 0.01 -0.02"/><mass value="{m}"/>'
    '<inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.025"/></inertial>'
)


def urdf_text(
    j2_mimic: str = '<mimic joint="j1" multiplier="-2" offset="0.1"/>', j2_type: str = "continuous", extra: str = ""
) -> str:
    """base -(j1 revolute)-> l1, base -(j2 ``j2_type`` with ``j2_mimic``)-> l2, l2 -(j3 prismatic)-> l3."""
    return f"""<robot name="mim">
  <link name="base"/>
  <link name="l1">{INERTIAL.format(m=1)}</link>
  <link name="l2">{INERTIAL.format(m=0.7)}</link>
  <link name="l3">{INERTIAL.format(m=0.4)}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0.1 0.2"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="j2" type="{j2_type}"><parent link="base"/><child link="l2"/><origin xyz="0 -0.1 0.2" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="2"/>{j2_mimic}</joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.2" upper="0.2" effort="10" velocity="2"/></joint>
  {extra}
</robot>
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.urdf"
    path.write_text(text, encoding="utf-8")
    return path


def run_cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_urdf_mimic_becomes_a_constraint(tmp_path: Path) -> None:
    result = load_model(urdf=write(tmp_path, urdf_text()))
    model = result.model
    assert model.joint("j2").mimic == Mimic("j1", -2.0, 0.1)
    assert [j.name for j in model.movable_joints()] == ["j1", "j3"]
    assert [j.name for j in model.mimic_joints()] == ["j2"]
    assert (model.nq, model.nv) == (2, 2)
    assert not [w for w in result.warnings if "mimic" in w.message]


def test_mimic_import_matches_pinocchios_mimic_reading(tmp_path: Path) -> None:
    """Pinocchio's buildModelFromUrdf(mimic=True) of the same file: same nv, RNEA and mass matrix
    (revolute j2: Pinocchio 4.1 cannot make a continuous joint, nq 2, mimic a revolute one)."""
    path = write(tmp_path, urdf_text(j2_type="revolute"))
    model = load_model(urdf=path).model
    theirs = pin.buildModelFromUrdf(str(path), mimic=True)
    assert (theirs.nq, theirs.nv) == (model.nq, model.nv)
    data = theirs.createData()
    oracle = pin_oracle(model)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd, qdd = random_state(model, rng)
        np.testing.assert_allclose(oracle.rne(q, qd, qdd), pin.rnea(theirs, data, q, qd, qdd), atol=1e-10)
        m = pin.crba(theirs, data, q)
        np.testing.assert_allclose(oracle.crba(q), np.triu(m) + np.triu(m, 1).T, atol=1e-12)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mimic_models(max_joints=8, master_first=True), st.integers(0, 2**31))
def test_oracle_g_route_equals_pinocchios_joint_model_mimic(model, seed) -> None:
    """The oracle's ``G`` route (full model, mimic joints as own coordinates) = Pinocchio's own
    JointModelMimic (transformJointIntoMimic) for RNEA, the mass matrix (from its RNEA) and the kinematics."""
    assume(model.mimic_joints())
    theirs = pinocchio_mimic_model(model)
    assume(theirs is not None)  # Pinocchio 4.1 needs every master before its mimic joint
    data = theirs.createData()
    oracle = pin_oracle(model)
    q, qd, qdd = random_state(model, np.random.default_rng(seed))
    np.testing.assert_allclose(oracle.rne(q, qd, qdd), pin.rnea(theirs, data, q, qd, qdd), atol=1e-9)
    # M from Pinocchio's mimic RNEA, one column per unit acceleration: its pin.crba (4.1) misses the
    # coupling of a joint below a mimic joint with the mimic's master when they are on different
    # branches (a mimic prismatic sibling of its master: M[0][2] = 0 there, -0.157 by its own RNEA)
    zero = np.zeros(theirs.nv)
    bias = pin.rnea(theirs, data, q, zero, zero)
    m = np.column_stack([pin.rnea(theirs, data, q, zero, e) - bias for e in np.eye(theirs.nv)])
    np.testing.assert_allclose(oracle.crba(q), m, atol=1e-10)
    # the joint placements: Pinocchio's mimic model and the full model at the expanded q
    pin.forwardKinematics(theirs, data, q)
    full = pin_oracle(with_independent_mimic(model))
    pin.forwardKinematics(full.model, full.data, oracle.full_q(q))
    for jid in range(1, theirs.njoints):
        np.testing.assert_allclose(data.oMi[jid].homogeneous, full.data.oMi[jid].homogeneous, atol=1e-12)


def test_mimic_independent_gives_the_old_reading(tmp_path: Path, capsys) -> None:
    path = write(tmp_path, urdf_text())
    result = load_model(urdf=path, mimic="independent")
    assert result.model.mimic_joints() == () and result.model.nv == 3
    assert any(
        w.node == "joint 'j2'" and "mimics joint 'j1' but gets its own coordinate" in w.message for w in result.warnings
    )
    code, out, err = run_cli(capsys, "validate", "--urdf", path, "--mimic", "independent")
    assert code == 0 and "3 DoF" in out and "joint 'j2': warning: mimics joint 'j1'" in err
    code, out, err = run_cli(capsys, "validate", "--urdf", path, "--mimic", "independent", "--strict")
    assert code == 2 and "gets its own coordinate" in err


def test_inspect_shows_the_constraint(tmp_path: Path, capsys) -> None:
    path = write(tmp_path, urdf_text())
    code, out, err = run_cli(capsys, "inspect", "--urdf", path)
    assert code == 0, err
    assert "  -    j2" in out and "= -2·j1 + 0.1" in out and "1 mimic joint without coordinates" in out
    code, out, err = run_cli(capsys, "inspect", "--urdf", path, "--json")
    joints = {j["name"]: j for j in json.loads(out)["joints"]}
    assert joints["j2"]["mimic"] == {"joint": "j1", "multiplier": -2.0, "offset": 0.1}
    assert joints["j2"]["coordinate"] is None and joints["j3"]["coordinate"] == 1


def test_mimic_on_a_fixed_joint_is_ignored_with_a_warning(tmp_path: Path) -> None:
    text = urdf_text(
        extra='<link name="l4"/><joint name="weld" type="fixed"><parent link="l3"/><child link="l4"/>'
        '<mimic joint="nowhere"/></joint>'
    )
    result = load_model(urdf=write(tmp_path, text))
    assert result.model.joint("weld").mimic is None
    assert any(w.node == "joint 'weld'" and "<mimic> on a fixed joint is ignored" in w.message for w in result.warnings)


def test_continuous_mimics_revolute_and_defaults(tmp_path: Path) -> None:
    model = load_model(urdf=write(tmp_path, urdf_text('<mimic joint="j1"/>'))).model
    assert model.joint("j2").mimic == Mimic("j1", 1.0, 0.0)


def test_panda_fingers() -> None:
    urdf = example_robot_data_robots() / "panda_description/urdf/panda.urdf"
    if not urdf.exists():
        pytest.skip("example-robot-data does not provide panda")
    model = load_model(urdf=urdf).model
    assert model.joint("panda_finger_joint2").mimic == Mimic("panda_finger_joint1", 1.0, 0.0)
    assert model.nv == 8


URDF_ERRORS = [
    (
        "unknown master",
        urdf_text('<mimic joint="ghost"/>'),
        "joint 'j2'",
        "<mimic joint=\"ghost\">: the robot has no joint 'ghost'",
    ),
    ("itself", urdf_text('<mimic joint="j2"/>'), "joint 'j2'", "mimics itself"),
    (
        "type mismatch",
        urdf_text('<mimic joint="j3"/>'),
        "joint 'j2'",
        "a revolute joint cannot mimic the prismatic joint 'j3' (revolute and continuous follow revolute, prismatic "
        "follows prismatic)",
    ),
    (
        "chain",
        urdf_text(
            extra='<link name="l4">' + INERTIAL.format(m=1) + '</link><joint name="j4" type="revolute">'
            '<parent link="l3"/><child link="l4"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" '
            'effort="1" velocity="1"/><mimic joint="j2"/></joint>'
        ),
        "joint 'j4'",
        "mimics joint 'j2', which itself mimics 'j1': mimic the joint that owns the coordinate",
    ),
    (
        "cycle",
        urdf_text(
            '<mimic joint="j4"/>',
            extra='<link name="l4">' + INERTIAL.format(m=1) + "</link>"
            '<joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="j2"/></joint>',
        ),
        "joint 'j2'",
        "mimics joint 'j4', which itself mimics 'j2'",
    ),
    (
        "master fixed",
        urdf_text(
            '<mimic joint="weld"/>',
            extra='<link name="l4"/><joint name="weld" type="fixed"><parent link="l3"/><child link="l4"/></joint>',
        ),
        "joint 'j2'",
        "mimics joint 'weld', a fixed joint: no coordinate to follow",
    ),
    (
        "bad multiplier",
        urdf_text('<mimic joint="j1" multiplier="x"/>'),
        "joint 'j2'",
        "'multiplier=\"x\"' is not a number",
    ),
    ("no joint attribute", urdf_text("<mimic/>"), "joint 'j2'", "<mimic> has no joint=..."),
]


@pytest.mark.parametrize(("case", "text", "node", "message"), URDF_ERRORS, ids=[c[0] for c in URDF_ERRORS])
def test_mimic_urdf_errors(tmp_path: Path, capsys, case: str, text: str, node: str, message: str) -> None:
    path = write(tmp_path, text)
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(capsys, "import-urdf", path, "-o", out_json)
    assert code == 2 and out == "" and "Traceback" not in err
    assert f"robot.urdf: {node}: {message}" in err, err
    assert not out_json.exists()
    # the old reading needs no valid master: it still refuses the file (the check runs on the import)
    with pytest.raises(ModelError):
        load_model(urdf=path, mimic="independent")


# -- JSON-LD ---------------------------------------------------------------------------------


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mimic_models(max_joints=8, floating=True))
def test_mimic_models_round_trip_through_jsonld_and_urdf(model) -> None:
    document = model_to_jsonld(model, default_namespace(model.name))
    back = load_documents([("random.json", document)], name=model.name, shapes=False).model
    assert back == model
    via_urdf = read_urdf_text(model_to_urdf(model), "random.urdf").model
    assert [j.mimic for j in via_urdf.joints] == [j.mimic for j in model.joints]
    assert (via_urdf.nq, via_urdf.nv) == (model.nq, model.nv)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mimic_models(max_joints=6))
def test_mimic_exports_pass_the_shapes(model) -> None:
    document = model_to_jsonld(model, default_namespace(model.name))
    assert load_documents([("random.json", document)], name=model.name, shapes=True).model == model


def _jsonld(tmp_path: Path, mutate) -> Path:
    model = load_model(urdf=write(tmp_path, urdf_text())).model
    doc = model_to_jsonld(model, default_namespace(model.name))
    mutate(doc)
    path = tmp_path / "model.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _mimic_node(doc):
    return next(n for n in doc["@graph"] if n.get("@type") == "JointMimic")


def test_jsonld_mimic_node_layout(tmp_path: Path) -> None:
    doc = json.loads(_jsonld(tmp_path, lambda d: None).read_text())
    node = _mimic_node(doc)
    assert node == {
        "@id": "rob:j2-mimic",
        "@type": "JointMimic",
        "of-joint": "rob:j2",
        "mimicked-joint": "rob:j1",
        "mimic-multiplier": -2.0,
        "mimic-offset": 0.1,
    }


JSONLD_ERRORS = [
    ("unknown master", lambda d: _mimic_node(d).update({"mimicked-joint": "rob:ghost"}), None, "rob:ghost"),
    (
        "master is a mimic",
        lambda d: d["@graph"].append(
            {"@id": "rob:j1-mimic", "@type": "JointMimic", "of-joint": "rob:j1", "mimicked-joint": "rob:j3"}
        ),
        "j2",
        "mimics joint 'j1', which itself mimics",
    ),
    (
        "two constraints",
        lambda d: d["@graph"].append(
            {"@id": "rob:j2-mimic2", "@type": "JointMimic", "of-joint": "rob:j2", "mimicked-joint": "rob:j1"}
        ),
        "rob:j2-mimic",
        "second mimic constraint",
    ),
    (
        "multiplier not a number",
        lambda d: _mimic_node(d).update({"mimic-multiplier": "two"}),
        "rob:j2-mimic",
        "mimic-multiplier",
    ),
    ("no mimicked joint", lambda d: _mimic_node(d).pop("mimicked-joint"), "rob:j2-mimic", "mimicked-joint"),
]


@pytest.mark.parametrize(("case", "mutate", "node", "word"), JSONLD_ERRORS, ids=[c[0] for c in JSONLD_ERRORS])
def test_mimic_jsonld_errors(tmp_path: Path, capsys, case, mutate, node, word) -> None:
    code, out, err = run_cli(capsys, "validate", _jsonld(tmp_path, mutate))
    assert code == 2 and out == "" and "Traceback" not in err
    assert "model.json" in err and word in err, err
    if node is not None:
        assert node in err, err


def test_round_trip_keeps_mimic_through_urdf_writer(tmp_path: Path) -> None:
    model = load_model(urdf=write(tmp_path, urdf_text())).model
    back = read_urdf_text(model_to_urdf(model), "back.urdf").model
    assert back.joint("j2").mimic == model.joint("j2").mimic
    assert_models_close(back, model, atol=1e-12)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mimic_models(max_joints=6, floating=True))
def test_prebuilt_index_data_keeps_floating_and_mimic(model) -> None:
    """The pre-built index format (exsce.model.prebuilt) carries free-flyers and mimic constraints."""
    from exsce.model.prebuilt import model_from_data, model_to_data

    assert model_from_data(json.loads(json.dumps(model_to_data(model))), ()) == model
