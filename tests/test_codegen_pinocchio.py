"""Generated solvers (compiled with the real compiler) against Pinocchio.

Every generated library holds all solvers; each model is compiled once and all of them
(kinematics, RNE, gravity, ABA, CRBA, Jacobian) are checked on the same states.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from exsce.model import load_default_model
from exsce.synth import default_end_frame

from codegen_support import HAND_MODELS, assert_close, chain_model, compile_model, pin_oracle, pose12_to_matrix
from strategies import robot_models

STATES = 12


def check_all(model, cs, rng, states=STATES, gravity=(0.0, 0.0, -9.81)):
    po = pin_oracle(model, gravity)
    frame = model.frame(default_end_frame(model))
    n = model.dof
    for _ in range(states):
        q, qd, qdd = rng.uniform(-2.0, 2.0, size=(3, n))
        body, end = cs.fpk(q)
        for name, got, ref in zip(po.bodies, body, po.body_poses(q), strict=True):
            assert_close(pose12_to_matrix(got), ref, what=f"fpk {name}")
        assert_close(pose12_to_matrix(end), po.frame_pose(q, frame.body, frame.placement), what="fpk end frame")
        assert_close(cs.rne(q, qd, qdd), po.rne(q, qd, qdd), what="rne")
        assert_close(cs.gravity(q), po.rne(q, np.zeros(n), np.zeros(n)), what="gravity")
        fe = rng.normal(size=(len(model.bodies) - 1, 6))
        assert_close(cs.rne(q, qd, qdd, fe), po.rne(q, qd, qdd, fe), what="rne_fext")
        tw, ac = po.twists(q, qd, qdd)
        assert_close(cs.fvk(q, qd), tw, what="fvk")
        assert_close(cs.fak(q, qd, qdd), ac, what="fak")
        tau = 5.0 * rng.uniform(-2.0, 2.0, size=n)
        assert_close(cs.aba(q, qd, tau), po.aba(q, qd, tau), what="aba")
        m = cs.crba(q)
        assert_close(m, po.crba(q), what="crba")
        assert np.array_equal(m, m.T)
        assert_close(cs.jacobian(q), po.frame_jacobian(q, frame.body, frame.placement), what="jacobian")


@pytest.mark.parametrize("name", sorted(HAND_MODELS))
def test_hand_models_match_pinocchio(name, tmp_path):
    model = chain_model(HAND_MODELS[name])
    check_all(model, compile_model(model, tmp_path), np.random.default_rng(1))


def test_gen3_matches_pinocchio(tmp_path):
    model = load_default_model()
    check_all(model, compile_model(model, tmp_path), np.random.default_rng(2), states=25)


def test_other_gravity(tmp_path):
    model = chain_model(HAND_MODELS["rrp"])
    g = (1.0, -2.0, -9.0)
    check_all(model, compile_model(model, tmp_path, gravity=g), np.random.default_rng(3), gravity=g)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(model=robot_models(min_joints=1, max_joints=12, offsets=True), seed=st.integers(0, 2**32 - 1))
def test_random_trees_match_pinocchio(model, seed):
    assume(model.dof > 0)
    with tempfile.TemporaryDirectory() as d:
        cs = compile_model(model, Path(d))
        check_all(model, cs, np.random.default_rng(seed), states=8)
