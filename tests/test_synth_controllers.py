"""The controller solvers (compiled) against Pinocchio: gravity, PD, Cartesian damping."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from exsce.codegen import generate_sources
from exsce.errors import UsageError
from exsce.model import load_default_model
from exsce.synth.controllers import CONTROLLERS, synthesize_controller

from codegen_support import CFLAGS, assert_close, pin_oracle


def compile_controller(model, tmp_path, name, options=None):
    algorithm = synthesize_controller(model, name, options)
    gen = generate_sources(model, [], algorithms=[algorithm])
    for rel, text in gen.files().items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    lib = tmp_path / "libctrl.so"
    import subprocess

    subprocess.run(
        [
            "gcc",
            *CFLAGS,
            "-shared",
            "-fPIC",
            "-I",
            str(tmp_path / "include"),
            str(tmp_path / "src" / "gen3_controller.c"),
            "-o",
            str(lib),
            "-lm",
        ],
        check=True,
    )
    fn = ctypes.CDLL(str(lib)).gen3_controller
    ptr = ctypes.POINTER(ctypes.c_double)

    def call(q, qd):
        q, qd = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float)
        tau = np.zeros(model.dof)
        fn(q.ctypes.data_as(ptr), qd.ctypes.data_as(ptr), tau.ctypes.data_as(ptr))
        return tau

    return call


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


def test_builtin_controllers_registered():
    assert {"gravity", "pd", "cartesian-damping", "zero"} <= set(CONTROLLERS)


def test_pd(gen3, tmp_path):
    target = np.linspace(-0.5, 0.5, 7)
    kp, kd = np.arange(1.0, 8.0), np.arange(0.5, 4.0, 0.5)
    ctrl = compile_controller(gen3, tmp_path, "pd", {"kp": list(kp), "kd": list(kd), "target": list(target)})
    po = pin_oracle(gen3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, size=(2, 7))
        ref = po.rne(q, np.zeros(7), np.zeros(7)) + kp * (target - q) - kd * qd
        assert_close(ctrl(q, qd), ref, what="pd")


def test_cartesian_damping_is_gravity_plus_jt_f(gen3, tmp_path):
    ctrl = compile_controller(gen3, tmp_path, "cartesian-damping", {"max-force": 3.0, "max-velocity": 0.2})
    po = pin_oracle(gen3)
    f = gen3.frame(gen3.bodies[-1].reference_frame)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, size=(2, 7))
        j = po.frame_jacobian(q, f.body, f.placement)  # rows [angular; linear], world axes
        force = -(3.0 / 0.2) * (j[3:] @ qd)
        ref = po.rne(q, np.zeros(7), np.zeros(7)) + j[3:].T @ force
        assert_close(ctrl(q, qd), ref, what="cartesian-damping")


def test_bad_options(gen3):
    with pytest.raises(UsageError):
        synthesize_controller(gen3, "pd", {"kp": [1.0, 2.0]})
    with pytest.raises(UsageError):
        synthesize_controller(gen3, "cartesian-damping", {"max-velocity": 0.0})
    with pytest.raises(UsageError):
        synthesize_controller(gen3, "nope")
