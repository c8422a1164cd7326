"""End to end: the generated solvers of floating-base and mimic models (the compact code shape that
"auto" picks for them) compiled with gcc and compared with Pinocchio to 1e-9 (notes/scale-api.md:
q = [base position; quaternion x y z w; joints], qd/tau = [base linear; base angular (base frame); joints];
a mimic joint has no coordinate, tau = Gᵀ tau_full, M = Gᵀ M_full G, J = J_full G)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exsce.model import load_model
from exsce.model.floating import with_floating_base
from test_mimic_import import urdf_text as mimic_urdf

from codegen_support import HAND_MODELS, assert_close, chain_model, check_all, compile_model, pin_oracle, random_state
from conftest import example_robot_data_robots
from strategies import floating_models, mimic_models

pytest.importorskip("pinocchio")


def _mimic_model(tmp: Path):
    path = tmp / "mimic.urdf"
    path.write_text(mimic_urdf(), encoding="utf-8")
    return load_model(urdf=path).model


MODELS = {
    "floating-branched": lambda tmp: with_floating_base(chain_model(HAND_MODELS["branched"])),
    "floating-offsets-and-fixed": lambda tmp: with_floating_base(chain_model(HAND_MODELS["offsets-and-fixed"])),
    "floating-base-alone": lambda tmp: with_floating_base(chain_model([])),
    "mimic": _mimic_model,
    "floating-mimic": lambda tmp: with_floating_base(_mimic_model(tmp)),
}


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """Each hand model compiled once for the module."""
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            tmp = tmp_path_factory.mktemp(name)
            model = MODELS[name](tmp)
            cache[name] = (model, compile_model(model, tmp / "build"))
        return cache[name]

    return get


@pytest.mark.parametrize("name", sorted(MODELS))
def test_hand_models_match_pinocchio(name: str, compiled) -> None:
    model, cs = compiled(name)
    check_all(model, cs, np.random.default_rng(7), states=6)


def test_quaternion_is_normalised(compiled) -> None:
    """A slightly non-unit quaternion gives the rotation of its normalised form."""
    model, cs = compiled("floating-branched")
    q, qd, qdd = random_state(model, np.random.default_rng(8))
    scaled = q.copy()
    scaled[3:7] *= 1.001
    for got, want in zip(cs.fpk(scaled), cs.fpk(q), strict=True):
        assert_close(got, want, rtol=1e-12, what="fpk")
    assert_close(cs.rne(scaled, qd, qdd), cs.rne(q, qd, qdd), rtol=1e-12, what="rne")
    assert_close(cs.crba(scaled), cs.crba(q), rtol=1e-12, what="crba")


def test_solo12_on_a_floating_base_matches_pinocchio(tmp_path: Path) -> None:
    urdf = example_robot_data_robots() / "solo_description/robots/solo12.urdf"
    if not urdf.exists():
        pytest.skip("example-robot-data does not provide solo12")
    model = load_model(urdf=urdf, floating_base=True).model
    check_all(model, compile_model(model, tmp_path), np.random.default_rng(9), states=3)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(model=floating_models(max_joints=10), seed=st.integers(0, 2**32 - 1))
def test_random_floating_trees_match_pinocchio(model, seed) -> None:
    with tempfile.TemporaryDirectory() as d:
        check_all(model, compile_model(model, Path(d)), np.random.default_rng(seed), states=3)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(model=mimic_models(max_joints=10, floating=True), seed=st.integers(0, 2**32 - 1))
def test_random_floating_mimic_trees_match_pinocchio(model, seed) -> None:
    with tempfile.TemporaryDirectory() as d:
        check_all(model, compile_model(model, Path(d)), np.random.default_rng(seed), states=3)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(model=mimic_models(max_joints=10), seed=st.integers(0, 2**32 - 1))
def test_random_mimic_trees_match_pinocchio(model, seed) -> None:
    with tempfile.TemporaryDirectory() as d:
        check_all(model, compile_model(model, Path(d)), np.random.default_rng(seed), states=3)


def test_print_target_of_a_floating_mimic_urdf_matches_pinocchio(tmp_path: Path) -> None:
    """exsce-gen --target print takes a floating + mimic URDF: its main reads q (nq numbers), qd and
    qdd (nv each) per line and prints tau (nv), as Pinocchio computes it."""
    import subprocess
    import sys

    from test_floating_import import urdf_text as floating_urdf

    from codegen_support import build_project, pin_oracle, run_main

    text = floating_urdf(
        extra='<link name="l3"><inertial><mass value="0.3"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
        'iyz="0" izz="0.01"/></inertial></link><joint name="j3" type="revolute"><parent link="base"/>'
        '<child link="l3"/><origin xyz="0 -0.2 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" '
        'velocity="1"/><mimic joint="j1" multiplier="0.5" offset="-0.2"/></joint>'
    )
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(text, encoding="utf-8")
    out = tmp_path / "project"
    cmd = [sys.executable, "-m", "exsce.cli", "--target", "print", "--urdf", str(urdf), "-o", str(out), "-q"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    model = load_model(urdf=urdf).model
    assert model.is_floating and model.mimic_joints() and (model.nq, model.nv) == (9, 8)
    exe = build_project(out)
    rng = np.random.default_rng(12)
    states = [np.concatenate(random_state(model, rng)) for _ in range(5)]
    got, _ = run_main(exe, np.array(states))
    oracle = pin_oracle(model)
    for row, state in zip(got, states, strict=True):
        q, qd, qdd = state[:9], state[9:17], state[17:]
        assert_close(row, oracle.rne(q, qd, qdd), what="print rne")
    default, _ = run_main(exe, None)  # no input: the default state (base at the origin, unit quaternion)
    q0 = np.array([0, 0, 0, 0, 0, 0, 1.0, 0, 0])
    assert_close(default[0], oracle.rne(q0, np.zeros(8), np.zeros(8)), what="print default state")


def test_python_bindings_of_a_floating_mimic_model(tmp_path) -> None:
    """exsce.compile of a floating base with a mimic joint: nq = nv + 1 in the library's sizes, batch
    calls of rne and crba agree with Pinocchio (the library used to report dof = its joint count)."""
    import exsce

    model = with_floating_base(_mimic_model(tmp_path))
    lib = exsce.compile(model, solvers=["rne", "crba"], cache_dir=tmp_path / "cache")
    assert (lib.nq, lib.nv, lib.dof) == (model.nq, model.nv, model.nv) == (model.nv + 1, model.nv, model.nv)
    assert lib.joints[0] == "root_joint" and len(lib.joints) < lib.nv
    oracle = pin_oracle(model)
    rng = np.random.default_rng(3)
    qs = [random_state(model, rng)[0] for _ in range(4)]
    qd, qdd = rng.uniform(-1, 1, (4, lib.nv)), rng.uniform(-1, 1, (4, lib.nv))
    tau = lib.rne(np.array(qs), qd, qdd)
    m = lib.crba(np.array(qs))
    for k, q in enumerate(qs):
        assert_close(tau[k], oracle.rne(q, qd[k], qdd[k]), 1e-9)
        assert_close(m[k], oracle.crba(q), 1e-9)
