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

from codegen_support import HAND_MODELS, chain_model, compile_model
from codegen_support import check_all as shared_check_all
from strategies import robot_models

STATES = 12


def check_all(model, cs, rng, states=STATES, gravity=(0.0, 0.0, -9.81)):
    """:func:`codegen_support.check_all` with this file's number of states."""
    shared_check_all(model, cs, rng, states=states, gravity=gravity)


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
