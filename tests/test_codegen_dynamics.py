"""Generated ABA, CRBA and end-frame Jacobian: properties beyond the Pinocchio comparison.

The comparison with Pinocchio's aba, crba and computeFrameJacobian on hand-made models,
the Gen3 and random trees is in test_codegen_pinocchio.py (one compile per model).
"""

from __future__ import annotations

import numpy as np
import pytest

from exsce.model import load_default_model

from codegen_support import assert_close, compile_model, pin_oracle


@pytest.fixture(scope="module")
def gen3_lib(tmp_path_factory):
    """The embedded Gen3 compiled once for this module: (model, library, folder)."""
    model = load_default_model()
    folder = tmp_path_factory.mktemp("gen3-dynamics")
    return model, compile_model(model, folder), folder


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


def test_aba_inverts_rne(gen3_lib):
    model, cs, _ = gen3_lib
    rng = np.random.default_rng(8)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2.0, 2.0, size=(3, model.dof))
        assert_close(cs.aba(q, qd, cs.rne(q, qd, qdd)), qdd, rtol=1e-9, what="aba(rne)")
        assert_close(cs.crba(q) @ qdd + cs.rne(q, qd, np.zeros(model.dof)), cs.rne(q, qd, qdd), what="M qdd + h")


def test_generated_code_is_straight_line(gen3_lib):
    model, _, tmp_path = gen3_lib
    for solver in ("aba", "crba", "jacobian"):
        text = (tmp_path / "src" / f"gen3_{solver}.c").read_text()
        text = text[text.index(f"void gen3_{solver}(") :]  # the solver, not the sincos helper
        for word in ("for (", "while (", "if (", "malloc"):
            assert word not in text, (solver, word)
    aba = (tmp_path / "src" / "gen3_aba.c").read_text()
    aba = aba[aba.index("void gen3_aba(") :]
    assert 1 <= aba.count("= 1.0 / ") <= model.dof  # at most one division per joint (leaf: folded)


def test_every_output_element_is_written_on_a_branched_tree(tmp_path):
    """The mass matrix of a tree has structural zeros (joints on different branches): the
    generated CRBA writes them too, so an uninitialised output array is fully defined."""
    from codegen_support import HAND_MODELS, chain_model

    model = chain_model(HAND_MODELS["branched"], name="branchy")
    cs = compile_model(model, tmp_path)
    q = np.random.default_rng(11).uniform(-2.0, 2.0, model.dof)
    n = model.dof
    m = np.full((n, n), np.nan)
    cs._fn("crba")(cs._ptr(np.ascontiguousarray(q)), cs._ptr(m))
    assert np.isfinite(m).all()
    assert_close(m, pin_oracle(model).crba(q), what="crba")
    assert (m == 0.0).sum() >= 2  # the structural zeros are there, written as 0
