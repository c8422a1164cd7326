"""Default gains of ``--controller pd``: stable for the model at the control step (issue 8, item 8).

Checked three ways: the linearized discrete closed loop with Pinocchio's mass matrix (independent
of exsce's CRBA), the sim target (real CMake build; the summary flags an unstable gain set), and
the kinova_gen3 target on the mock arm through ``exsce-hil up -- COMMAND``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exsce.cli import main as cli
from exsce.model import load_default_model
from exsce.synth.controllers import PD_ERROR_REF, PD_LIMIT_SHARE, default_pd_gains, synthesize_controller

from codegen_support import build_project, pin_oracle

pytestmark = pytest.mark.xdist_group(
    "hil-real-time"
)  # runs the HIL chain: the real-time HIL files one after another (conftest)

Q0 = np.array([0.0, 0.3, 0.0, 1.0, 0.0, 0.5, 0.0])
TARGET = Q0 + PD_ERROR_REF  # an error of e_ref on every joint
OLD_KP, OLD_KD = 50.0, 10.0  # the former defaults (unstable on the Gen3 at 1 ms)


def closed_loop_radius(m: np.ndarray, kp, kd, h: float) -> float:
    """Spectral radius of one step of PD + semi-implicit Euler linearized at mass matrix ``m``."""
    n = len(kp)
    minv = np.linalg.inv(m)
    ae, av = -h * minv @ np.diag(kp), np.eye(n) - h * minv @ np.diag(kd)
    a = np.block([[np.eye(n) + h * ae, h * av], [ae, av]])  # x = [e; v]: v' = ae e + av v, e' = e + h v'
    return float(max(abs(np.linalg.eigvals(a))))


def test_default_gains_are_stable_around_the_target_per_pinocchio():
    model = load_default_model()
    po = pin_oracle(model)
    kp, kd, _ = default_pd_gains(model, TARGET, 0.001)
    rng = np.random.default_rng(8)
    configurations = [TARGET, Q0, *(TARGET + rng.uniform(-0.5, 0.5, size=(40, 7)))]
    radii = [closed_loop_radius(po.crba(q), kp, kd, 0.001) for q in configurations]
    assert max(radii) < 1.0
    assert closed_loop_radius(po.crba(Q0), [OLD_KP] * 7, [OLD_KD] * 7, 0.001) > 1.5  # the gains
    # critically damped per joint on its effective inertia 1 / (M⁻¹)_ii (Pinocchio's M)
    effective = 1.0 / np.diag(np.linalg.inv(po.crba(TARGET)))
    np.testing.assert_allclose(np.square(kd) / (4.0 * np.asarray(kp)), effective, rtol=2e-3)
    # an error of e_ref needs at most half of each effort limit
    efforts = np.array([j.limits.effort for j in model.movable_joints()])
    assert np.all(np.asarray(kp) * PD_ERROR_REF <= PD_LIMIT_SHARE * efforts * (1 + 1e-3))
    # a coarser step gives softer gains
    kp10, _, _ = default_pd_gains(model, TARGET, 0.01)
    assert all(a < b for a, b in zip(kp10, kp, strict=True))


def test_given_kp_without_kd_is_critically_damped():
    model = load_default_model()
    params = synthesize_controller(model, "pd", {"kp": 4.0, "target": list(TARGET)}).parameters
    effective = 1.0 / np.diag(np.linalg.inv(pin_oracle(model).crba(TARGET)))
    np.testing.assert_allclose(params["kd"], 2.0 * np.sqrt(4.0 * effective), rtol=2e-3)
    assert params["kp"] == [4.0] * 7 and "default-gains" not in params


def _sim(tmp: Path, *args: str) -> Path:
    out = tmp / "project"
    assert cli(["--target", "sim", "--controller", "pd", "-o", str(out), "-q", *args]) == 0
    return build_project(out)


def _result(stdout: str) -> dict:
    lines = [line for line in stdout.splitlines() if line.startswith("{")]
    assert lines, stdout
    return json.loads(lines[-1])


def test_sim_with_default_gains_reaches_the_target_without_clamping(tmp_path):
    model = load_default_model()
    exe = _sim(tmp_path, "--q-target", *map(str, TARGET), "--q0", *map(str, Q0))
    log = tmp_path / "log.csv"
    r = subprocess.run([str(exe), "--duration", "20", "--log", str(log)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    res = _result(r.stdout)
    assert res["result"] == "ok" and res["clamped"] == 0 and res["oscillating_cycles"] == 0
    assert res["cycles"] == 20000
    np.testing.assert_allclose(res["q_final"], TARGET, atol=1e-4)
    data = np.loadtxt(log, delimiter=",", skiprows=1)
    qd, tau = data[:, 8:15], data[:, 15:22]
    velocity = np.array([j.limits.velocity for j in model.movable_joints()])
    assert np.all(np.max(np.abs(qd), axis=0) < velocity)
    # at rest on the target the command is the gravity torque (Pinocchio, not our solver)
    gravity = pin_oracle(model).rne(TARGET, np.zeros(7), np.zeros(7))
    np.testing.assert_allclose(tau[-1], gravity, atol=1e-3 * max(1.0, float(np.max(np.abs(gravity)))))


def test_sim_flags_an_unstable_gain_set(tmp_path):
    """The issue's case: kp 50, kd 10 at 1 ms on the Gen3 (most commands clamped, arm 5 rad off)."""
    exe = _sim(tmp_path, "--kp", str(OLD_KP), "--kd", str(OLD_KD), "--q0", *map(str, Q0))
    r = subprocess.run([str(exe), "--duration", "2", "--no-log", "-q"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 4, r.stdout + r.stderr
    assert len(r.stdout.splitlines()) == 1  # -q: the JSON result only
    res = _result(r.stdout)
    assert res["result"] == "unstable" and res["oscillating_cycles"] > res["cycles"] // 2
    assert "unstable" in r.stderr and "oscillate" in r.stderr


# -- kinova_gen3 on the mock arm ------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the HIL bridge needs Linux pseudo-terminals")
def test_kinova_gen3_pd_with_default_gains_runs_on_the_mock(tmp_path, capsys):
    """Before: the mock faulted after one cycle. Now: 3000 cycles, no fault, moving to the target."""
    if not shutil.which("cmake"):
        pytest.skip("cmake is needed")
    q0 = [0.0, 0.3, 0.0, 1.0, 0.0, 0.5, 0.0]
    target = [v + 0.05 for v in q0]
    project = tmp_path / "gen3"
    args = ["--target", "kinova_gen3", "--controller", "pd", "--q-target", *map(str, target), "-o", str(project), "-q"]
    assert cli(args) == 0
    hint = [line for line in capsys.readouterr().out.splitlines() if "/build/main " in line]
    assert len(hint) == 1 and "--law controller --setpoint-clock robot" in hint[0], hint  # what this test runs
    build = project / "build"
    cfg = ["cmake", "-S", str(project), "-B", str(build), "-DCMAKE_BUILD_TYPE=Debug"]  # -O0: a third of the CPU
    subprocess.run(cfg, check=True, capture_output=True, timeout=120)
    r = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    # the mock is lock-step (1 ms of physics per frame, faster than real time): robot time for q*
    main = [str(build / "main"), "--config", str(project / "robot.conf"), "--device", "pd-tty", "--law", "controller"]
    main += ["--setpoint-clock", "robot"]
    hil = [sys.executable, "-m", "exsce.hil.cli", "up", "--port", str(_free_port()), "--pty-link", "pd-tty"]
    up = subprocess.Popen(
        [*hil, "--q0", ",".join(map(str, q0)), "--", *main, "--cycles", "3000"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = up.communicate(timeout=120)
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait(10)
    assert up.returncode == 0, out + err
    res = _result(out)
    assert res["result"] == "ok" and res["cycles_run"] == 3000, res
    error_first = max(abs(a - b) for a, b in zip(res["q_first"], target, strict=True))
    error_last = max(abs(a - b) for a, b in zip(res["q_last"], target, strict=True))
    # lock-step and on robot time, the run is deterministic: 3 s of robot time at 13-15 rad/s
    # bandwidth ends on the target (measured 2e-5 rad); a wall-clock set-point here ended 0.009-0.032
    # rad off (its q* lags the physics while its qd* does not) and once tripped the velocity stop
    assert error_first > 0.04 and error_last < 1e-3, (error_first, error_last)
    assert res["clock_capped_cycles"] == 0 and res["stats"]["clamped"] == 0, res
    assert "held back by the wall clock" not in err  # the note is for the bounded clock only
