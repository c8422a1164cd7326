"""Generated ABA, CRBA and end-frame Jacobian (compiled) against Pinocchio's aba, crba, computeFrameJacobian."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exsce.model import load_default_model
from exsce.synth import default_end_frame
from test_codegen_pinocchio import HAND_MODELS

from codegen_support import assert_close, chain_model, compile_model, pin_oracle
from strategies import robot_models


def check_dynamics(model, cs, rng, states=10, gravity=(0.0, 0.0, -9.81)):
    po = pin_oracle(model, gravity)
    frame = model.frame(default_end_frame(model))
    n = model.dof
    for _ in range(states):
        q, qd, tau = rng.uniform(-2.0, 2.0, size=(3, n))
        tau = tau * 5.0
        assert_close(cs.aba(q, qd, tau), po.aba(q, qd, tau), what="aba")
        m = cs.crba(q)
        assert_close(m, po.crba(q), what="crba")
        assert np.array_equal(m, m.T)
        assert_close(cs.jacobian(q), po.frame_jacobian(q, frame.body, frame.placement), what="jacobian")


@pytest.mark.parametrize("name", sorted(HAND_MODELS))
def test_hand_models(name, tmp_path):
    model = chain_model(HAND_MODELS[name])
    check_dynamics(model, compile_model(model, tmp_path), np.random.default_rng(5))


def test_gen3(tmp_path):
    model = load_default_model()
    check_dynamics(model, compile_model(model, tmp_path), np.random.default_rng(6), states=25)


def test_gen3_other_gravity_and_end_frame(tmp_path):
    model = load_default_model()
    g = (0.5, -1.0, -9.0)
    frame = model.bodies[3].reference_frame
    cs = compile_model(model, tmp_path, gravity=g, end_frame=frame)
    po = pin_oracle(model, g)
    rng = np.random.default_rng(7)
    f = model.frame(frame)
    for _ in range(5):
        q, qd, tau = rng.uniform(-2.0, 2.0, size=(3, model.dof))
        assert_close(cs.aba(q, qd, tau), po.aba(q, qd, tau), what="aba")
        j = cs.jacobian(q)
        assert_close(j, po.frame_jacobian(q, f.body, f.placement), what="jacobian")
        assert not j[:, 3:].any()  # joints beyond the frame's body do not move it


def test_aba_inverts_rne(tmp_path):
    model = load_default_model()
    cs = compile_model(model, tmp_path)
    rng = np.random.default_rng(8)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2.0, 2.0, size=(3, model.dof))
        assert_close(cs.aba(q, qd, cs.rne(q, qd, qdd)), qdd, rtol=1e-9, what="aba(rne)")
        assert_close(cs.crba(q) @ qdd + cs.rne(q, qd, np.zeros(model.dof)), cs.rne(q, qd, qdd), what="M qdd + h")


def test_generated_code_is_straight_line(tmp_path):
    model = load_default_model()
    compile_model(model, tmp_path)
    for solver in ("aba", "crba", "jacobian"):
        text = (tmp_path / "src" / f"gen3_{solver}.c").read_text()
        text = text[text.index(f"void gen3_{solver}(") :]  # the solver, not the sincos helper
        for word in ("for (", "while (", "if (", "malloc"):
            assert word not in text, (solver, word)
    aba = (tmp_path / "src" / "gen3_aba.c").read_text()
    aba = aba[aba.index("void gen3_aba(") :]
    assert 1 <= aba.count("= 1.0 / ") <= model.dof  # at most one division per joint (leaf: folded)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(model=robot_models(min_joints=1, max_joints=10), seed=st.integers(0, 2**32 - 1))
def test_random_trees(model, seed):
    if model.dof == 0:
        return
    with tempfile.TemporaryDirectory() as d:
        cs = compile_model(model, Path(d))
        check_dynamics(model, cs, np.random.default_rng(seed), states=6)
