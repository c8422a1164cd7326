"""The compact code shape against Pinocchio: hand-written trees, the Gen3, random trees up to 40 joints;
and the unrolled shape on random trees up to 45 joints and, above, in the solvers auto unrolls there
(both shapes are checked at every size)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from exsce.model import load_default_model
from exsce.model.index import JointType

from codegen_support import HAND_MODELS, chain_model, check_all, compile_model
from strategies import floating_models, robot_models

COMPACT = {"shape": "compact", "extra": ["-O1"]}


@pytest.mark.parametrize("name", sorted(HAND_MODELS))
def test_compact_hand_models_match_pinocchio(name, tmp_path):
    model = chain_model(HAND_MODELS[name])
    check_all(model, compile_model(model, tmp_path, **COMPACT), np.random.default_rng(11))


def test_compact_gen3_matches_pinocchio(tmp_path):
    model = load_default_model()
    check_all(model, compile_model(model, tmp_path, **COMPACT), np.random.default_rng(12), states=25)


def test_compact_other_gravity_and_libm_trig(tmp_path):
    model = chain_model(HAND_MODELS["offsets-and-fixed"])
    g = (1.0, -2.0, -9.0)
    cs = compile_model(model, tmp_path, gravity=g, trig="libm", **COMPACT)
    check_all(model, cs, np.random.default_rng(13), gravity=g)


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(model=robot_models(min_joints=1, max_joints=40, offsets=True), seed=st.integers(0, 2**32 - 1))
def test_compact_random_trees_match_pinocchio(model, seed):
    assume(model.dof > 0)
    with tempfile.TemporaryDirectory() as d:
        cs = compile_model(model, Path(d), **COMPACT)
        check_all(model, cs, np.random.default_rng(seed), states=4)


@settings(max_examples=2, deadline=None, suppress_health_check=list(HealthCheck))
@given(model=robot_models(min_joints=30, max_joints=45, offsets=True), seed=st.integers(0, 2**32 - 1))
def test_unrolled_random_trees_up_to_45_joints_match_pinocchio(model, seed):
    """The unrolled shape at the large end of the range auto may pick it in (45 joints,
    exsce.codegen.shape_cost.UNROLLED_MAX_DOF; compiled at -O0: its build is the long part)."""
    assume(model.dof > 0)
    with tempfile.TemporaryDirectory() as d:
        start = time.monotonic()
        cs = compile_model(model, Path(d), shape="unrolled")
        assert time.monotonic() - start < 120.0
        check_all(model, cs, np.random.default_rng(seed), states=3)


@settings(max_examples=3, deadline=None, suppress_health_check=list(HealthCheck))
@given(model=floating_models(min_joints=20, max_joints=40), seed=st.integers(0, 2**32 - 1))
def test_compact_large_floating_trees_match_pinocchio(model, seed):
    """The floating-base compact solvers (Pinocchio's free-flyer) on trees of 20 to 40 joints."""
    with tempfile.TemporaryDirectory() as d:
        check_all(model, compile_model(model, Path(d), **COMPACT), np.random.default_rng(seed), states=3)


def _mostly_mixed(model) -> bool:
    """Revolute and prismatic joints both, at least one in five prismatic (the compact code then takes the
    sines and cosines of the revolute coordinates only: ``rev_joint``, ``seg_trig``)."""
    kinds = [j.type for j in model.movable_joints()]
    rev, pri = kinds.count(JointType.REVOLUTE), kinds.count(JointType.PRISMATIC)
    return rev > 0 and pri > 0 and 4 * pri >= rev


@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    model=st.one_of(
        robot_models(min_joints=6, max_joints=30, offsets=True), floating_models(min_joints=6, max_joints=30)
    ),
    seed=st.integers(0, 2**32 - 1),
)
def test_compact_mixed_revolute_prismatic_trees_match_pinocchio(model, seed):
    """Trees (fixed or floating base) mixing revolute and prismatic joints: the gathered sines and cosines,
    the kind branches and fpk's poses computed in place in body_pose, every solver against Pinocchio."""
    assume(_mostly_mixed(model))
    with tempfile.TemporaryDirectory() as d:
        cs = compile_model(model, Path(d), **COMPACT)
        fpk = next(Path(d).rglob("*_fpk.c")).read_text()
        assert "exsce_sincos_n(" in fpk and "seg_trig[i]" in fpk  # the gathered path is the one tested
        check_all(model, cs, np.random.default_rng(seed), states=3)


def _worst_bench():
    import sys

    bench = str(Path(__file__).resolve().parents[1] / "benchmarks")
    sys.path.insert(0, bench)
    try:
        import worst_bench
    finally:
        sys.path.remove(bench)
    return worst_bench


@settings(max_examples=3, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    family=st.sampled_from(["star", "bushy_tree", "prismatic_chain"]),
    joints=st.integers(46, 100),
    seed=st.integers(0, 2**16),
)
@example(family="prismatic_chain", joints=100, seed=0)  # the Jacobian's bound: 100 joints move the end frame
@example(family="bushy_tree", joints=100, seed=1)  # an unrolled CRBA of 458 entries (the bound: 480)
def test_unrolled_shapes_auto_picks_above_45_joints_match_pinocchio(family, joints, seed):
    """Above 45 joints ``auto`` still unrolls the CRBA of shallow trees (few entries of M) and the Jacobian of
    an end frame moved by up to 100 joints (exsce.codegen.shape_cost): those solvers, in the shape ``auto``
    gives them, against Pinocchio on worst_bench's stars, bushy trees and long prismatic chains."""
    from exsce.codegen.shapes import choose_shape
    from exsce.synth.solvers import default_end_frame

    from codegen_support import assert_close, pin_oracle, random_state

    model = getattr(_worst_bench(), family)(joints, seed)
    unrolled = [s for s in ("crba", "jacobian") if choose_shape(model, s) == "unrolled"]
    assume(unrolled)
    po = pin_oracle(model)
    frame = model.frame(default_end_frame(model))
    with tempfile.TemporaryDirectory() as d:
        cs = compile_model(model, Path(d), solvers=unrolled, shape="unrolled")
        rng = np.random.default_rng(seed)
        for _ in range(3):
            q, _, _ = random_state(model, rng)
            if "crba" in unrolled:
                assert_close(cs.crba(q), po.crba(q), what="unrolled crba")
            if "jacobian" in unrolled:
                full = cs.jacobian(q, fill=np.nan)
                assert not np.isnan(full).any(), "jacobian left elements of J unwritten"
                assert_close(full, po.frame_jacobian(q, frame.body, frame.placement), what="unrolled jacobian")
