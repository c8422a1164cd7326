"""URDF typos, massless moving links, mass-0 inertias and reversed limits (issue 8, items 2 and 3).

Each case is a one-place edit of ``tests/data/broken/urdf_valid.urdf`` (2 revolute
joints, every moving link with an inertia), written to ``tmp_path``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exsce.cli import main
from exsce.errors import ModelError, Severity
from exsce.model import load_model

DATA = Path(__file__).resolve().parent / "data"
VALID = (DATA / "broken" / "urdf_valid.urdf").read_text(encoding="utf-8")


def edited(tmp_path: Path, old: str, new: str, name: str = "robot.urdf") -> Path:
    assert old in VALID, old
    path = tmp_path / name
    path.write_text(VALID.replace(old, new, 1), encoding="utf-8")
    return path


def warnings_of(path: Path, **kw) -> list[str]:
    result = load_model(urdf=path, **kw)
    assert all(w.severity is Severity.WARNING for w in result.warnings)
    return [w.render() for w in result.warnings]


def test_the_base_file_gives_no_warning() -> None:
    assert load_model(urdf=DATA / "broken" / "urdf_valid.urdf").warnings == []


TYPOS = [
    ("axsi", '<axis xyz="0 0 1"/>', '<axsi xyz="0 1 0"/>', "joint 'j1'", "unknown element <axsi>", "'axis'"),
    ("limt", '<limit lower="-2"', '<limt lower="-2"', "joint 'j1'", "unknown element <limt>", "'limit'"),
    (
        "inertail",
        '<inertial><origin xyz="0 0 0"/><mass value="1.0"/>\n      '
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial>',
        '<inertail><origin xyz="0 0 0"/><mass value="1.0"/>\n      '
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertail>',
        "link 'link1'",
        "unknown element <inertail>",
        "'inertial'",
    ),
    ("attribute", '<axis xyz="0 0 1"/>', '<axis xzy="0 0 1"/>', "joint 'j1'", "unknown attribute 'xzy'", "'xyz'"),
    ("in-inertial", '<mass value="0.5"/>', '<mass value="0.5"/><mas value="1"/>', "link 'link2'", "<mas>", "'mass'"),
]


@pytest.mark.parametrize(("old", "new", "node", "what", "hint"), [t[1:] for t in TYPOS], ids=[t[0] for t in TYPOS])
def test_a_typo_is_a_warning_and_an_error_with_strict(tmp_path, old, new, node, what, hint) -> None:
    path = edited(tmp_path, old, new)
    found = [w for w in warnings_of(path) if what in w]
    assert len(found) == 1, warnings_of(path)
    assert f"{node}: warning:" in found[0] and f"did you mean {hint}" in found[0]
    with pytest.raises(ModelError) as err:
        load_model(urdf=path, strict=True)
    assert what in err.value.render() and node in err.value.render()


def test_strict_typo_from_the_command_line(tmp_path, capsys) -> None:
    path = edited(tmp_path, '<axis xyz="0 0 1"/>', '<axsi xyz="0 1 0"/>')
    assert main(["validate", "--urdf", str(path)]) == 0
    assert "<axsi>" in capsys.readouterr().err
    assert main(["validate", "--strict", "--urdf", str(path)]) == 2
    captured = capsys.readouterr()
    assert "joint 'j1': unknown element <axsi>" in captured.err and "Traceback" not in captured.err


def test_a_misspelt_inertial_leaves_a_massless_moving_link_named(tmp_path) -> None:
    path = edited(tmp_path, '<inertial><origin xyz="0 0 0"/><mass value="0.5"/>', '<inertail><mass value="0.5"/>')
    path.write_text(path.read_text().replace('izz="0.002"/></inertial>', 'izz="0.002"/></inertail>'))
    found = [w for w in warnings_of(path) if "no <inertial>" in w]
    assert found == [f"{path}: link 'link2': warning: moved by joint 'j2' but has no <inertial>: it is massless"]


def test_a_massless_frame_fixed_to_a_moving_link_is_not_reported(tmp_path) -> None:
    path = edited(
        tmp_path,
        "</robot>",
        '<link name="tool"/><joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>'
        "</joint></robot>",
    )
    assert warnings_of(path) == []


def test_the_vocabulary_of_the_specification_is_accepted(tmp_path) -> None:
    """Everything the URDF specification defines, plus the common tool extensions, gives no warning."""
    extras = """
  <material name="blue"><color rgba="0 0 1 1"/></material>
  <material name="wood"><texture filename="wood.png"/></material>
  <link name="deco">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual name="v"><origin xyz="0 0 0"/><geometry><box size="1 1 1"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.1" length="0.2"/></geometry></visual>
    <visual><geometry><sphere radius="0.1"/></geometry></visual>
    <collision name="c"><origin xyz="0 0 0"/><geometry><mesh filename="package://x/m.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="j3" type="revolute">
    <parent link="link2"/><child link="deco"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/>
    <calibration rising="0.0" falling="0.1" reference_position="0.2"/>
    <dynamics damping="0.1" friction="0.2"/>
    <safety_controller soft_lower_limit="-0.9" soft_upper_limit="0.9" k_position="10" k_velocity="1"/>
  </joint>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <gazebo reference="link1"><material>Gazebo/Blue</material><mu1>0.2</mu1></gazebo>
  <ros2_control name="hw" type="system"><hardware><plugin>mock</plugin></hardware></ros2_control>
  <other:thing xmlns:other="https://example.org/ext"><other:x/></other:thing>
</robot>"""
    path = edited(tmp_path, "</robot>", extras)
    assert warnings_of(path) == []


def test_left_over_xacro_markup_is_reported(tmp_path) -> None:
    path = edited(
        tmp_path,
        '<robot name="broken_base">',
        '<robot name="broken_base" xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:property name="a" value="1"/>',
    )
    assert any("<xacro:property> is xacro markup" in w for w in warnings_of(path))


def test_repeated_unknown_attributes_are_reported_once_with_a_count(tmp_path) -> None:
    path = edited(tmp_path, '<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/><dynamics D="1"/>')
    path.write_text(
        path.read_text().replace('<axis xyz="0 0 1"/>\n  </joint>', '<axis xyz="0 0 1"/><dynamics D="2"/></joint>')
    )
    found = [w for w in warnings_of(path) if "'D'" in w]
    assert len(found) == 1 and "(2 times)" in found[0] and "joint 'j1'" in found[0]


# -- item 2: mass 0 with a rotational inertia, lower > upper ------------------------------------

ROOT_MASS_0 = (
    '<link name="base"/>',
    '<link name="base"><inertial><mass value="0"/>'
    '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>',
)


def test_mass_0_with_an_inertia_on_the_root_is_ignored_with_a_warning(tmp_path) -> None:
    path = edited(tmp_path, *ROOT_MASS_0)
    result = load_model(urdf=path)
    message = "mass 0 with a rotational inertia: the inertia is ignored (this link never moves)"
    assert [w.render() for w in result.warnings] == [f"{path}: link 'base': warning: {message}"]
    assert result.model.body("base").inertia is None
    with pytest.raises(ModelError):
        load_model(urdf=path, strict=True)


def test_mass_0_with_an_inertia_on_a_moving_link_is_an_error(tmp_path) -> None:
    path = edited(tmp_path, '<mass value="0.5"/>', '<mass value="0"/>')
    with pytest.raises(ModelError) as err:
        load_model(urdf=path)
    text = err.value.render()
    assert "link 'link2'" in text and "moves with joint 'j2'" in text and "--allow-nonphysical-inertia" in text
    result = load_model(urdf=path, allow_nonphysical_inertia=True)
    assert result.model.body("link2").inertia is None
    assert any("link 'link2'" in w.node and "ignored" in w.message for w in result.warnings)


def _jsonld_with_inertia_on(tmp_path: Path, body: str, mass: float) -> Path:
    doc = json.loads((DATA / "broken" / "base_valid.json").read_text(encoding="utf-8"))
    for n in doc["@graph"]:
        if n.get("@id") == "rob:link1-inertia" and body == "base":
            n["dyn-ent:of"] = {"@id": "rob:base"}
            n["about"] = "rob:base-root-origin"
        if n.get("@id") == "rob:link1-inertia-coord":
            n["mass"] = mass
            if body == "base":
                n["as-seen-by"] = "rob:base-root"
    path = tmp_path / "model.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def test_jsonld_mass_0_with_an_inertia_root_warns_moving_errors(tmp_path) -> None:
    root_case = load_model([_jsonld_with_inertia_on(tmp_path, "base", 0.0)])
    assert any("mass 0 with a rotational inertia" in w.message for w in root_case.warnings)
    assert all(b.inertia is None for b in root_case.model.bodies if b.name in ("base", "link1"))
    with pytest.raises(ModelError) as err:
        load_model([_jsonld_with_inertia_on(tmp_path, "link1", 0.0)])
    assert "rob:link1-inertia" in err.value.render() and "this body moves" in err.value.render()


def test_urdf_lower_above_upper_reads_as_unlimited(tmp_path) -> None:
    path = edited(tmp_path, 'lower="-2" upper="2"', 'lower="0" upper="-1"')
    result = load_model(urdf=path)
    limits = result.model.joint("j1").limits
    assert (limits.lower, limits.upper, limits.velocity, limits.effort) == (None, None, 1.5, 30.0)
    assert [w.node for w in result.warnings] == ["joint 'j1'"]
    assert "lower exceeds upper" in result.warnings[0].message
    with pytest.raises(ModelError) as err:
        load_model(urdf=path, strict=True)
    assert "joint 'j1'" in err.value.render()


def test_an_error_caused_by_a_typo_shows_the_typo_too(tmp_path) -> None:
    """A misspelt <joint> leaves two roots: the error lists the unknown element as well."""
    text = VALID.replace('<joint name="j2" type="continuous">', '<jiont name="j2" type="continuous">')
    path = tmp_path / "robot.urdf"
    path.write_text(text[: text.rfind("</joint>")] + "</jiont>" + text[text.rfind("</joint>") + 8 :])
    with pytest.raises(ModelError) as err:
        load_model(urdf=path)
    text = err.value.render()
    assert "2 roots" in text and "unknown element <jiont> in <robot> (did you mean 'joint'?)" in text
