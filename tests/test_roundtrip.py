"""Random trees written as URDF and as JSON-LD load back to the same index."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings

from exsce.model.api import load_documents
from exsce.model.jsonld_export import dumps, model_to_jsonld
from exsce.model.urdf import default_namespace, read_urdf, read_urdf_text
from exsce.model.urdf_writer import model_to_urdf

from conftest import assert_models_close
from strategies import robot_models


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(robot_models(random_limits=True))
def test_random_tree_via_urdf_and_jsonld_gives_the_same_index(model):
    via_urdf = read_urdf_text(model_to_urdf(model), "random.urdf").model
    document = model_to_jsonld(model, default_namespace(model.name))
    # the SHACL shapes on such exports: test_random_exports_pass_the_shapes
    via_jsonld = load_documents([("random.json", document)], name=model.name, shapes=False).model
    assert via_jsonld == model  # JSON-LD keeps every number exactly
    # URDF goes through roll-pitch-yaw angles: near pitch = ±pi/2 that costs ~1e-10.
    assert_models_close(via_urdf, model, atol=1e-9)
    assert_models_close(via_urdf, via_jsonld, atol=1e-9)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(robot_models(max_joints=8, offsets=True, random_limits=True))
def test_random_exports_pass_the_shapes(model):
    """exsce's JSON-LD export of any tree passes the SHACL shapes (what the round trips above and
    the URDF import rely on when they skip them)."""
    document = model_to_jsonld(model, default_namespace(model.name))
    result = load_documents([("random.json", document)], name=model.name, shapes=True)
    assert result.model == model and [w for w in result.warnings if "shape" in w.message.lower()] == []


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(robot_models(max_joints=8, offsets=True, random_limits=True))
def test_joint_offsets_and_limits_survive_jsonld_exactly(model):
    document = model_to_jsonld(model, default_namespace(model.name))
    back = load_documents([("random.json", document)], name=model.name, shapes=False).model
    assert back == model
    assert [j.offset for j in back.joints] == [j.offset for j in model.joints]
    assert [j.limits for j in back.joints] == [j.limits for j in model.joints]


@settings(max_examples=10, deadline=None)
@given(robot_models(max_joints=6))
def test_export_is_deterministic(model):
    ns = default_namespace(model.name)
    assert dumps(model_to_jsonld(model, ns)) == dumps(model_to_jsonld(model, ns))


def test_urdf_import_loads_back_to_the_same_index(tmp_path):
    from exsce.cli import main

    from conftest import reference

    urdf = reference("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")
    out = tmp_path / "gen3.json"
    assert main(["import-urdf", str(urdf), "-o", str(out), "-q"]) == 0
    from exsce.model import load_model

    assert load_model([out]).model == read_urdf(urdf).model
    first = out.read_bytes()
    assert main(["import-urdf", str(urdf), "-o", str(out), "-q"]) == 0
    assert out.read_bytes() == first
