"""Floating-base models: URDF floating roots, --floating-base / with_floating_base, JSON-LD
FloatingJoint, inspect, and the errors (exit 2, file + node + problem)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from exsce.cli import main
from exsce.errors import ModelError, UsageError
from exsce.model import JointType, load_model
from exsce.model.api import load_documents
from exsce.model.floating import ROOT_JOINT, WORLD_BODY, with_floating_base
from exsce.model.jsonld_export import model_to_jsonld
from exsce.model.urdf import default_namespace, read_urdf_text
from exsce.model.urdf_writer import model_to_urdf

from codegen_support import pin_oracle, random_state
from conftest import assert_models_close
from strategies import floating_models

pin = pytest.importorskip("pinocchio")

INERTIAL = (
    '<inertial><origin xyz="0.05 0.01 -0.02"/><mass value="{m}"/>'
    '<inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.025"/></inertial>'
)


def urdf_text(
    root_joint: str = '<joint name="float" type="floating"><parent link="world"/><child link="base"/></joint>',
    extra: str = "",
) -> str:
    """world -(root_joint)-> base -(j1 revolute)-> l1 -(j2 prismatic)-> l2, plus ``extra``."""
    return f"""<robot name="flo">
  <link name="world"/>
  <link name="base">{INERTIAL.format(m=3)}</link>
  <link name="l1">{INERTIAL.format(m=1)}</link>
  <link name="l2">{INERTIAL.format(m=0.5)}</link>
  {root_joint}
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0.1 0.2" rpy="0.3 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.2" upper="0.2" effort="10" velocity="2"/></joint>
  {extra}
</robot>
"""


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def run_cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


# -- import ---------------------------------------------------------------------------------


def test_urdf_floating_root_imports_as_a_free_flyer(tmp_path: Path) -> None:
    path = write(tmp_path, urdf_text())
    model = load_model(urdf=path).model
    assert model.is_floating and model.root == "world"
    assert [j.name for j in model.movable_joints()] == ["float", "j1", "j2"]
    assert model.movable_joints()[0].type is JointType.FLOATING
    assert (model.nq, model.nv) == (9, 8)
    assert model.bodies[1].name == "base"
    # the base moves: its mass counts (Pinocchio's computeTotalMass of the same URDF)
    theirs = pin.buildModelFromUrdf(str(path))
    assert (theirs.nq, theirs.nv) == (9, 8)
    assert theirs.joints[1].shortname() == "JointModelFreeFlyer"
    assert model.total_mass == pytest.approx(pin.computeTotalMass(theirs), rel=1e-12)


def test_urdf_floating_import_matches_pinocchios_urdf_parser(tmp_path: Path) -> None:
    """Mass matrix and RNEA of the imported index (through the oracle) equal Pinocchio's own reading
    of the file, at random configurations with unit quaternions."""
    path = write(tmp_path, urdf_text())
    model = load_model(urdf=path).model
    theirs = pin.buildModelFromUrdf(str(path))
    data = theirs.createData()
    oracle = pin_oracle(model)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = random_state(model, rng)
        m = pin.crba(theirs, data, q)
        np.testing.assert_allclose(oracle.crba(q), np.triu(m) + np.triu(m, 1).T, atol=1e-12)
        np.testing.assert_allclose(oracle.rne(q, qd, qdd), pin.rnea(theirs, data, q, qd, qdd), atol=1e-10)


def test_with_floating_base_is_pinocchios_free_flyer_root() -> None:
    """--floating-base on the embedded Gen3 = Pinocchio's buildModelFromUrdf(urdf, JointModelFreeFlyer())."""
    fixed = load_model().model
    model = with_floating_base(fixed)
    assert model.root == WORLD_BODY and model.joints[0].name == ROOT_JOINT
    assert model.bodies[0].inertia is None and model.bodies[1].name == fixed.root
    assert (model.nq, model.nv) == (fixed.nq + 7, fixed.nv + 6)
    assert model.total_mass == pytest.approx(fixed.total_mass + fixed.base_mass, rel=1e-12)
    theirs = pin.buildModelFromXML(model_to_urdf(fixed, continuous_as_revolute=True), pin.JointModelFreeFlyer())
    assert theirs.names[1] == ROOT_JOINT and (theirs.nq, theirs.nv) == (model.nq, model.nv)
    data = theirs.createData()
    oracle = pin_oracle(model)
    q, qd, qdd = random_state(model, np.random.default_rng(4))
    m = pin.crba(theirs, data, q)
    np.testing.assert_allclose(oracle.crba(q), np.triu(m) + np.triu(m, 1).T, atol=1e-9)
    np.testing.assert_allclose(oracle.rne(q, qd, qdd), pin.rnea(theirs, data, q, qd, qdd), atol=1e-8)


def test_with_floating_base_names_do_not_clash(tmp_path: Path) -> None:
    """A URDF whose root link is already called 'world' (welded to the base) gets the root 'world_2'."""
    text = urdf_text('<joint name="weld" type="fixed"><parent link="world"/><child link="base"/></joint>')
    model = with_floating_base(load_model(urdf=write(tmp_path, text)).model)
    assert model.root == "world_2" and model.joints[0].name == ROOT_JOINT
    assert model.joints[0].child == "world" and model.body("world_2").reference_frame == "world_2_root"
    assert (model.nq, model.nv) == (9, 8)


def test_floating_base_twice_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, urdf_text())
    code, out, err = run_cli(capsys, "validate", "--urdf", path, "--floating-base")
    assert code == 2 and out == ""
    assert "robot.urdf: joint 'float': the model already has a floating base" in err
    with pytest.raises(UsageError):
        with_floating_base(load_model(urdf=path).model)


def test_inspect_shows_nq_nv_and_the_base(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "inspect", "--floating-base")
    assert code == 0, err
    assert "DoF:        13 (nq 14, nv 13; floating base: joint root_joint (world -> base_link)" in out
    assert "q[0:7] root_joint" in out and "q[7]   joint_1" in out
    code, out, err = run_cli(capsys, "inspect", "--floating-base", "--json")
    data = json.loads(out)
    assert (data["nq"], data["nv"], data["floating_base"]) == (14, 13, "root_joint")
    joints = {j["name"]: j for j in data["joints"]}
    assert (joints["root_joint"]["q_index"], joints["root_joint"]["coordinate"]) == (0, 0)
    assert (joints["joint_1"]["q_index"], joints["joint_1"]["coordinate"]) == (7, 6)
    code, out, _ = run_cli(capsys, "inspect", "--json")
    assert json.loads(out)["floating_base"] is None and json.loads(out)["nq"] == 7


# -- JSON-LD and URDF round trips ------------------------------------------------------------


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(floating_models(max_joints=6, offsets=False))
def test_floating_models_round_trip_through_jsonld_and_urdf(model) -> None:
    document = model_to_jsonld(model, default_namespace(model.name))
    back = load_documents([("random.json", document)], name=model.name, shapes=False).model
    assert back == model
    via_urdf = read_urdf_text(model_to_urdf(model), "random.urdf").model
    assert_models_close(via_urdf, model, atol=1e-9)
    assert via_urdf.is_floating and (via_urdf.nq, via_urdf.nv) == (model.nq, model.nv)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(floating_models(max_joints=5))
def test_floating_exports_pass_the_shapes(model) -> None:
    document = model_to_jsonld(model, default_namespace(model.name))
    assert load_documents([("random.json", document)], name=model.name, shapes=True).model == model


def test_import_urdf_writes_a_floating_joint_that_loads_back(tmp_path: Path, capsys) -> None:
    path = write(tmp_path, urdf_text())
    out_json = tmp_path / "robot.json"
    code, out, err = run_cli(capsys, "import-urdf", path, "-o", out_json, "-q")
    assert code == 0, err
    doc = json.loads(out_json.read_text())
    floating = [n for n in doc["@graph"] if "FloatingJoint" in n.get("@type", [])]
    assert len(floating) == 1 and "common-axis" not in floating[0] and "axis-direction" not in floating[0]
    code, out, err = run_cli(capsys, "inspect", out_json, "--json")  # through the SHACL shapes
    assert code == 0, err
    assert json.loads(out)["floating_base"] == "float"


def _floating_jsonld(tmp_path: Path, mutate) -> Path:
    model = load_model(urdf=write(tmp_path, urdf_text())).model
    doc = model_to_jsonld(model, default_namespace(model.name))
    mutate(doc)
    path = tmp_path / "model.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _node(doc, suffix: str):
    return next(n for n in doc["@graph"] if n["@id"].endswith(suffix))


def test_jsonld_floating_joint_with_limits_is_an_error(tmp_path: Path, capsys) -> None:
    def mutate(doc):
        doc["@graph"].append(
            {"@id": "rob:float-limits", "@type": "JointLimits", "of-joint": "rob:float", "maximum-velocity": 1.0}
        )

    code, out, err = run_cli(capsys, "validate", _floating_jsonld(tmp_path, mutate))
    assert code == 2 and out == ""
    assert "model.json: rob:float: a floating joint cannot have limits" in err


def test_jsonld_floating_joint_with_an_axis_is_an_error(tmp_path: Path, capsys) -> None:
    code, _out, err = run_cli(
        capsys,
        "validate",
        _floating_jsonld(tmp_path, lambda d: _node(d, ":float").update({"axis-direction": [0, 0, 1]})),
    )
    assert code == 2 and "rob:float: a floating joint has no axis" in err


def test_jsonld_floating_and_revolute_is_an_error(tmp_path: Path, capsys) -> None:
    def mutate(doc):
        _node(doc, ":float")["@type"].append("RevoluteJoint")

    code, _out, err = run_cli(capsys, "validate", _floating_jsonld(tmp_path, mutate))
    assert code == 2 and "rob:float" in err and "FloatingJoint" in err and "revolute" in err


# -- URDF errors -----------------------------------------------------------------------------

URDF_ERRORS = [
    (
        "not at the root",
        urdf_text(
            '<joint name="float" type="fixed"><parent link="world"/><child link="base"/></joint>',
            '<link name="l3"/><joint name="f2" type="floating"><parent link="l2"/><child link="l3"/></joint>',
        ),
        "joint 'f2'",
        "a floating joint must connect the root body 'world' to the base, but its parent is 'l2'",
    ),
    (
        "two floating joints",
        urdf_text(
            extra='<link name="l3"/><joint name="f2" type="floating"><parent link="l2"/><child link="l3"/></joint>'
        ),
        "joint 'f2'",
        "the model has 2 floating joints (float, f2); at most one",
    ),
    (
        "limits",
        urdf_text(
            '<joint name="float" type="floating"><parent link="world"/><child link="base"/>'
            '<limit effort="1" velocity="1"/></joint>'
        ),
        "joint 'float'",
        "a floating joint cannot have <limit>",
    ),
    (
        "mimic",
        urdf_text(
            '<joint name="float" type="floating"><parent link="world"/><child link="base"/><mimic joint="j1"/></joint>'
        ),
        "joint 'float'",
        "a floating joint cannot have <mimic>",
    ),
    (
        "root with other joints",
        urdf_text(
            extra='<link name="cam"/><joint name="cam_mount" type="fixed"><parent link="world"/>'
            '<child link="cam"/></joint>'
        ),
        "joint 'cam_mount'",
        "the root body 'world' of a floating base carries joints besides the floating joint 'float' (cam_mount): "
        "attach them to the base 'base'",
    ),
    (
        "mimic of the floating joint",
        urdf_text(
            extra='<link name="l3">' + INERTIAL.format(m=1) + '</link><joint name="j3" type="revolute">'
            '<parent link="l2"/><child link="l3"/><axis xyz="0 0 1"/><mimic joint="float"/></joint>'
        ),
        "joint 'j3'",
        "mimics joint 'float', a floating joint: no coordinate to follow",
    ),
]


@pytest.mark.parametrize(("case", "text", "node", "message"), URDF_ERRORS, ids=[c[0] for c in URDF_ERRORS])
def test_floating_urdf_errors(tmp_path: Path, capsys, case: str, text: str, node: str, message: str) -> None:
    path = write(tmp_path, text)
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(capsys, "import-urdf", path, "-o", out_json)
    assert code == 2 and out == "" and "Traceback" not in err
    assert f"robot.urdf: {node}: {message}" in err, err
    assert not out_json.exists()
    with pytest.raises(ModelError):
        load_model(urdf=path)


def test_floating_axis_is_ignored_with_a_warning(tmp_path: Path) -> None:
    text = urdf_text(
        '<joint name="float" type="floating"><parent link="world"/><child link="base"/><axis xyz="0 1 0"/></joint>'
    )
    result = load_model(urdf=write(tmp_path, text))
    assert result.model.is_floating
    assert any(w.node == "joint 'float'" and "<axis> of a floating joint" in w.message for w in result.warnings)


def test_validate_names_the_floating_base(tmp_path: Path, capsys) -> None:
    code, out, err = run_cli(capsys, "validate", "--urdf", write(tmp_path, urdf_text()))
    assert code == 0, err
    assert out.startswith("valid: flo: 8 DoF (floating base, nq 9), 4 bodies, 3 joints")


def test_import_urdf_floating_base_writes_a_declared_free_root(tmp_path: Path, capsys) -> None:
    """import-urdf --floating-base: a JSON-LD model whose root is declared free (FloatingJoint)."""
    text = urdf_text('<joint name="weld" type="fixed"><parent link="world"/><child link="base"/></joint>')
    out_json = tmp_path / "robot.json"
    code, out, err = run_cli(capsys, "import-urdf", write(tmp_path, text), "-o", out_json, "--floating-base", "-q")
    assert code == 0, err
    assert "8 DoF" in out
    doc = json.loads(out_json.read_text())
    assert [n["@id"] for n in doc["@graph"] if "FloatingJoint" in n.get("@type", [])] == ["rob:root_joint"]
    model = load_model([out_json]).model
    assert model.is_floating and model.root == "world_2" and (model.nq, model.nv) == (9, 8)


def test_a_floating_point_mass_is_reported_singular(tmp_path: Path) -> None:
    """A free base that is a point mass has no rotational inertia: forward dynamics is undefined."""
    text = """<robot name="point"><link name="world"/>
  <link name="ball"><inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
  </inertial></link>
  <joint name="free" type="floating"><parent link="world"/><child link="ball"/></joint></robot>"""
    warnings = load_model(urdf=write(tmp_path, text)).warnings
    assert any(
        w.node == "joint 'free'" and "have a singular spatial inertia" in w.message and "ABA" in w.message
        for w in warnings
    ), warnings
    good = load_model(urdf=write(tmp_path, urdf_text(), "good.urdf")).warnings
    assert not [w for w in good if "ABA" in w.message]
