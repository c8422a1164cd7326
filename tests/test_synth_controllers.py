"""The controller solvers (compiled) against Pinocchio: gravity, PD, Cartesian damping."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from exsce.codegen import generate_sources
from exsce.errors import UsageError
from exsce.model import load_default_model
from exsce.synth.controllers import CONTROLLERS, synthesize_controller

from codegen_support import CFLAGS, assert_close, controller_structs, fill_struct, pin_oracle, write_generated


def compile_controller(model, tmp_path, name, options=None, fold_params=False):
    """``call(q, qd, setpoint=None, params=None)``: the compiled controller; ``setpoint``/``params``
    (member -> values) replace the generated defaults (``<prefix>_controller_*_default``) when given."""
    algorithm = synthesize_controller(model, name, options)
    gen = generate_sources(model, [], algorithms=[algorithm], fold_params=fold_params)
    write_generated(gen, tmp_path)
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
    dll = ctypes.CDLL(str(lib))
    fn = dll.gen3_controller
    ptr = ctypes.POINTER(ctypes.c_double)
    structs = controller_structs(algorithm)
    defaults = {g: cls.in_dll(dll, f"gen3_controller_{g}_default") for g, cls in structs.items()}

    def call(q, qd, setpoint=None, params=None):
        q, qd = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float)
        tau = np.zeros(model.dof)
        sp = defaults["setpoint"] if setpoint is None else fill_struct(structs["setpoint"], setpoint)
        pa = defaults["params"] if params is None else fill_struct(structs["params"], params)
        fn(q.ctypes.data_as(ptr), qd.ctypes.data_as(ptr), ctypes.byref(sp), ctypes.byref(pa), tau.ctypes.data_as(ptr))
        return tau

    return call


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


def test_builtin_controllers_registered():
    assert {"gravity", "pd", "cartesian-damping", "cartesian-impedance", "zero"} <= set(CONTROLLERS)


@pytest.mark.parametrize("fold", [False, True], ids=["params", "folded"])
def test_pd_generation_time_defaults(gen3, tmp_path, fold):
    """Without a run-time set-point: PD around the generation-time target with the generated
    gains, on computed-torque feed-forward RNE(q, qd, 0) (folded or read from the params)."""
    target = np.linspace(-0.5, 0.5, 7)
    kp, kd = np.arange(1.0, 8.0), np.arange(0.5, 4.0, 0.5)
    options = {"kp": list(kp), "kd": list(kd), "target": list(target)}
    ctrl = compile_controller(gen3, tmp_path, "pd", options, fold_params=fold)
    po = pin_oracle(gen3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, size=(2, 7))
        ref = po.rne(q, qd, np.zeros(7)) + kp * (target - q) - kd * qd
        assert_close(ctrl(q, qd), ref, what="pd")
    if fold:  # the params struct is not read
        q, qd = rng.uniform(-2, 2, size=(2, 7))
        assert_close(ctrl(q, qd, params={"kp": 10 * kp, "kd": 10 * kd}), ctrl(q, qd), what="folded pd")


def test_pd_run_time_setpoint_and_gains(gen3, tmp_path):
    """q*, qd*, qdd* and kp, kd read at run time: RNE(q, qd, qdd*) + kp (q* − q) + kd (qd* − qd)."""
    ctrl = compile_controller(gen3, tmp_path, "pd", {"kp": 1.0, "kd": 1.0})
    po = pin_oracle(gen3)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, q_ref, qd_ref, qdd_ref = rng.uniform(-2, 2, size=(5, 7))
        kp, kd = rng.uniform(0, 100, size=(2, 7))
        tau = ctrl(q, qd, {"q": q_ref, "qd": qd_ref, "qdd": qdd_ref}, {"kp": kp, "kd": kd})
        assert_close(tau, po.rne(q, qd, qdd_ref) + kp * (q_ref - q) + kd * (qd_ref - qd), what="pd")


def test_pd_gravity_feedforward(gen3, tmp_path):
    ctrl = compile_controller(gen3, tmp_path, "pd", {"kp": 2.0, "kd": 3.0, "feedforward": "gravity"})
    po = pin_oracle(gen3)
    q, qd, q_ref = np.random.default_rng(4).uniform(-2, 2, size=(3, 7))
    tau = ctrl(q, qd, {"q": q_ref, "qdd": np.ones(7)})
    assert_close(tau, po.rne(q, np.zeros(7), np.zeros(7)) + 2.0 * (q_ref - q) - 3.0 * qd, what="pd")


def damping_force(v_p, fmax, vmax):
    """The saturated damper: −F v_p / max(|v_p| (1 + 2⁻²⁰), v_max) (exsce.codegen.lower_cartesian)."""
    return -fmax * v_p / max(np.linalg.norm(v_p) * (1.0 + 2.0**-20), vmax)


@pytest.mark.parametrize("scale", [0.01, 1.0], ids=["slow", "fast"])
def test_cartesian_damping_is_gravity_plus_jt_f(gen3, tmp_path, scale):
    """Below v_max the tutorial's damper −(F/v_max) v_p, above it a force of norm F (saturated)."""
    ctrl = compile_controller(gen3, tmp_path, "cartesian-damping", {"max-force": 3.0, "max-velocity": 0.2})
    po = pin_oracle(gen3)
    f = gen3.frame(gen3.bodies[-1].reference_frame)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, size=(2, 7))
        qd *= scale
        j = po.frame_jacobian(q, f.body, f.placement)  # rows [angular; linear], world axes
        v_p = j[3:] @ qd
        force = damping_force(v_p, 3.0, 0.2)
        if scale < 0.1:
            assert np.linalg.norm(v_p) < 0.2
            assert_close(force, -(3.0 / 0.2) * v_p, what="the tutorial's damper below v_max")
        else:
            assert np.linalg.norm(v_p) > 0.2
        ref = po.rne(q, np.zeros(7), np.zeros(7)) + j[3:].T @ force
        assert_close(ctrl(q, qd), ref, what="cartesian-damping")


def test_cartesian_damping_run_time_limits(gen3, tmp_path):
    """max_force and max_velocity are read from the params struct at run time."""
    ctrl = compile_controller(gen3, tmp_path, "cartesian-damping")
    po = pin_oracle(gen3)
    f = gen3.frame(gen3.bodies[-1].reference_frame)
    q, qd = np.random.default_rng(2).uniform(-1, 1, size=(2, 7))
    j = po.frame_jacobian(q, f.body, f.placement)
    g = po.rne(q, np.zeros(7), np.zeros(7))
    for fmax, vmax in ((2.0, 0.1), (7.0, 5.0), (0.0, 1.0)):
        tau = ctrl(q, qd, params={"max_force": fmax, "max_velocity": vmax})
        assert_close(tau, g + j[3:].T @ damping_force(j[3:] @ qd, fmax, vmax), what=f"F={fmax}, v={vmax}")


def test_bad_options(gen3):
    with pytest.raises(UsageError):
        synthesize_controller(gen3, "pd", {"kp": [1.0, 2.0]})
    with pytest.raises(UsageError):
        synthesize_controller(gen3, "cartesian-damping", {"max-velocity": 0.0})
    with pytest.raises(UsageError):
        synthesize_controller(gen3, "nope")
