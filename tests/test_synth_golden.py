"""Golden values: the comp-rob2b Kinova Gen3 JSON-LD model against reference-values.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from codegen_support import compile_model, pose12_to_matrix, reference_path

MODEL_DIR = ("kindyngen-models", "robot-models", "kinova", "gen3", "7dof")


@pytest.fixture(scope="module")
def kinova(tmp_path_factory):
    from exsce.model.api import load_model

    directory = reference_path(*MODEL_DIR)
    values = json.loads(reference_path("kindyngen-models", "reference-values.json").read_text())
    model = load_model(sorted(directory.glob("*.json"))).model
    cs = compile_model(model, tmp_path_factory.mktemp("kinova"), end_frame="link7_root")
    return model, cs, values


def test_fpk_link7(kinova):
    model, cs, values = kinova
    assert model.body(model.root).reference_frame == "world_frame"
    for case, ref in values["fpk_link7_root_wrt_world_frame"].items():
        _, frame = cs.fpk(values["joint_positions"][case])
        m = pose12_to_matrix(frame)
        np.testing.assert_allclose(m[:3, :3], ref["rotation_rows"], atol=2e-9, err_msg=case)
        np.testing.assert_allclose(m[:3, 3], ref["position"], atol=2e-9, err_msg=case)


def test_rne_gravity_only(kinova):
    _, cs, values = kinova
    for case, tau in values["rne_gravity_only"].items():
        q = values["joint_positions"][case]
        np.testing.assert_allclose(cs.gravity(q), tau, atol=2e-9, err_msg=case)
        np.testing.assert_allclose(cs.rne(q, np.zeros(7), np.zeros(7)), tau, atol=2e-9, err_msg=case)


def test_rne_full_is_correct_not_the_original_bug(kinova):
    _, cs, values = kinova
    ref = values["rne_full"]
    tau = cs.rne(ref["q"], ref["qd"], ref["qdd"])
    np.testing.assert_allclose(tau, ref["tau_correct"], atol=2e-9)
    assert np.max(np.abs(tau - np.asarray(ref["tau_original_kindyngen_buggy"]))) > 1e-3


def test_external_force_on_link7(kinova):
    model, cs, values = kinova
    ref = values["rne_gravity_plus_external_force"]
    q = np.asarray(ref["q"])
    body, _ = cs.fpk(q)
    k = [b.name for b in model.bodies[1:]].index("link7")
    r7 = pose12_to_matrix(body[k])[:3, :3]
    f_world = np.array([0.0, 0.0, 2.0])
    fext = np.zeros((len(model.bodies) - 1, 6))
    # the controller's force is what the robot applies, i.e. the environment applies -f
    fext[k, 3:] = -(r7.T @ f_world)
    tau = cs.rne(q, np.zeros(7), np.zeros(7), fext)
    np.testing.assert_allclose(tau - cs.gravity(q), ref["tau_ext_only_JT_f"], atol=2e-9)
    np.testing.assert_allclose(tau, ref["tau_original_kindyngen"], atol=2e-6)


def test_tutorial_fpk_at_q_2(tmp_path):
    from exsce.model.api import load_model

    d = reference_path("comp-rob2b-models", "modelling-tutorial", "models")
    names = ["skeleton", "spatial-relations", "cartesian-coordinates", "dynamics", "chain", "joint-coordinates"]
    model = load_model([d / f"{n}.json" for n in names], allow_reflections=True).model
    q = model.joints[0].default_position
    assert q == 2.0
    cs = compile_model(model, tmp_path, end_frame="link2_root")
    body, frame = cs.fpk([q])
    c, s = np.cos(q), np.sin(q)
    # the tutorial's static pose (direction cosines x=[0,0,1], y=[0,1,0], z=[1,0,0], position 1 2 3)
    expected = np.eye(4)
    expected[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]) @ np.array(
        [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    )
    expected[:3, 3] = [1.0, 2.0, 3.0]
    np.testing.assert_allclose(pose12_to_matrix(frame), expected, atol=1e-15)
    np.testing.assert_allclose(pose12_to_matrix(body[0]), expected, atol=1e-15)
