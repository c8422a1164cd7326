"""The published comp-rob2b models and the Kinova URDFs: loading, validation, agreement."""

from __future__ import annotations

import numpy as np
import pytest

from exsce.errors import ModelError, Severity
from exsce.model import JointType, load_default_model, load_model
from exsce.model.urdf import read_urdf

from conftest import assert_models_close, reference

TUTORIAL = ("modelling-tutorial", "models")
KINOVA = ("kindyngen-models", "robot-models", "kinova", "gen3", "7dof")


def tutorial_files():
    folder = reference("comp-rob2b-models", *TUTORIAL)
    files = sorted(folder.glob("*.json"))
    assert len(files) == 7
    return files


def kinova_files():
    files = sorted(reference(*KINOVA).glob("*.json"))
    assert len(files) == 4
    return files


def test_tutorial_reflection_is_a_clear_error():
    with pytest.raises(ModelError) as err:
        load_model(tutorial_files())
    problems = err.value.problems
    assert len(problems) == 1
    assert problems[0].node == "rob:pose-link1-joint1-wrt-link1-root-coord"  # as the file writes it
    assert problems[0].file.endswith("cartesian-coordinates.json")
    assert "reflection" in problems[0].message and "determinant -1" in problems[0].message


def test_tutorial_loads_with_reflections_allowed():
    result = load_model(tutorial_files(), allow_reflections=True)
    m = result.model
    assert m.dof == 1 and m.root == "link1"
    (joint,) = m.joints
    assert joint.type is JointType.REVOLUTE and joint.axis == (0.0, 0.0, 1.0)
    assert (joint.parent, joint.child) == ("link1", "link2")
    assert joint.default_position == 2.0
    # link pose of the tutorial: columns (0,0,1), (0,1,0), (1,0,0); position (1, 2, 3)
    np.testing.assert_array_equal(np.asarray(joint.placement.rotation).T, [[0, 0, 1], [0, 1, 0], [1, 0, 0]])
    assert joint.placement.translation == (1.0, 2.0, 3.0)
    inertia = m.body("link2").inertia
    assert inertia is not None and inertia.mass == 1.0
    assert inertia.rotational == ((0.1, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.1))
    # keys the tutorial uses without their context are reported, not dropped
    reported = " ".join(w.message for w in result.warnings)
    for key in ("with-respect-to", "as-seen-by", "3D"):
        assert f"'{key}'" in reported


def test_kinova_model_loads_and_validates():
    result = load_model(kinova_files())
    m = result.model
    assert m.dof == 7
    assert m.root == "world_body"
    assert [j.name for j in m.movable_joints()] == [f"joint{i}" for i in range(1, 8)]
    assert all(j.axis == (0.0, 0.0, 1.0) for j in m.movable_joints())
    assert m.total_mass == pytest.approx(6.4902)
    assert not [w for w in result.warnings if w.severity is Severity.ERROR]
    reported = " ".join(w.message for w in result.warnings)
    for term in ("polarity", "PositivePolarity", "RevoluteJointWithOrientedAxisOfRotation", "SerialComposition"):
        assert f"'{term}'" in reported


def test_kinova_jsonld_agrees_with_its_urdf():
    """The JSON-LD values are rounded from GEN3_URDF_V12 (offsets to 4 decimals)."""
    jsonld = load_model(kinova_files()).model
    urdf = read_urdf(reference("kinova_gen3", "GEN3_URDF_V12.urdf")).model
    jl = jsonld.movable_joints()
    ur = urdf.movable_joints()
    assert len(jl) == len(ur) == 7
    for a, b in zip(jl, ur, strict=True):
        np.testing.assert_allclose(a.placement.rotation, b.placement.rotation, atol=1e-5)
        np.testing.assert_allclose(a.placement.translation, b.placement.translation, atol=2e-4)
        ia, ib = jsonld.body(a.child).inertia, urdf.body(b.child).inertia
        assert ia.mass == pytest.approx(ib.mass, abs=1e-3)  # masses rounded to 3 decimals
        np.testing.assert_allclose(ia.com, ib.com, atol=1e-6)
        np.testing.assert_allclose(ia.rotational, ib.rotational, atol=1e-6)


def test_urdf_import_graph_passes_the_shapes():
    path = reference("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")
    assert load_model(urdf=path, shapes=True).warnings == []


def test_embedded_model_passes_the_shapes():
    """The embedded model skips SHACL when loaded by default; prove it would pass."""
    result = load_model(shapes=True)
    assert result.warnings == []


def test_embedded_model_is_the_novision_urdf_with_exact_right_angles():
    path = reference("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")
    embedded = load_default_model()
    snapped = read_urdf(path, snap=1e-4).model
    assert_models_close(embedded, snapped, atol=0.0)
    literal = read_urdf(path).model
    assert_models_close(embedded, literal, atol=7.4e-6)
    # the documented choice: exact multiples of pi/2, so exact zeros and ones
    rot = np.asarray(embedded.joint("joint_2").placement.rotation)
    np.testing.assert_array_equal(rot, [[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert embedded.joint("joint_1").limits.effort == 39.0
    assert embedded.joint("joint_7").limits.velocity == 1.2218
    assert embedded.joint("joint_4").limits.lower == -2.57
    assert embedded.total_mass == pytest.approx(6.353)
