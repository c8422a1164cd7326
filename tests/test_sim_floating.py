"""A floating base on the sim target (issue 22, item 4): the free-flyer simulated with the generated ABA
(semi-implicit Euler, the base pose integrated on SE(3) with the quaternion renormalised), unactuated;
the gravity, zero and pd controllers act on the joints.

The oracle is Pinocchio on the same URDF with a ``JointModelFreeFlyer`` root: ``v += h aba(q, v, tau)``,
``q = integrate(q, h v)`` (Pinocchio's own SE(3) integration, same step), tau zero on the base. The
generated project is built once per module into a shared library with a small driver (one closed loop
per call).
"""

from __future__ import annotations

import ctypes
import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from exsce.cli import main
from exsce.codegen.project import SimOptions, model_prefix, project_files
from exsce.model import load_model

from codegen_support import build_sim_loop, build_sim_main
from conftest import example_robot

pin = pytest.importorskip("pinocchio")

STEP = 0.001

#: A quadruped-like tree: a body with two 2-joint legs (one hip tilted, axes not all parallel).
QUAD_URDF = """<robot name="quad">
  <link name="body"><inertial><origin xyz="0.01 0 0.02"/><mass value="2.0"/>
    <inertia ixx="0.02" iyy="0.04" izz="0.05" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
  <link name="fl_thigh"><inertial><origin xyz="0 0.01 -0.08"/><mass value="0.3"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="fl_shank"><inertial><origin xyz="0 0 -0.08"/><mass value="0.15"/>
    <inertia ixx="0.0005" iyy="0.0005" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="hr_thigh"><inertial><origin xyz="0 0 -0.08"/><mass value="0.3"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="hr_shank"><inertial><origin xyz="0.01 0 -0.08"/><mass value="0.15"/>
    <inertia ixx="0.0005" iyy="0.0005" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="fl_hip" type="revolute"><parent link="body"/><child link="fl_thigh"/><origin xyz="0.2 0.1 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="20" velocity="10"/></joint>
  <joint name="fl_knee" type="revolute"><parent link="fl_thigh"/><child link="fl_shank"/><origin xyz="0 0 -0.16"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="20" velocity="10"/></joint>
  <joint name="hr_hip" type="revolute"><parent link="body"/><child link="hr_thigh"/>
    <origin xyz="-0.2 -0.1 0" rpy="0.2 0 0"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="20" velocity="10"/>
  </joint>
  <joint name="hr_knee" type="revolute"><parent link="hr_thigh"/><child link="hr_shank"/><origin xyz="0 0 -0.16"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="20" velocity="10"/></joint>
</robot>
"""

#: One closed loop: controller 0 none (zero command), 1 the gravity project's controller, 2 the pd
#: project's towards ``goal``; writes the joints' q and the base pose after every step.
DRIVER = r"""
#include <string.h>
#include "robif_sim.h"
#include "{p}_solvers.h"
#include "{p}g_solvers.h"

int run_loop(int ctrl, const double *q0, const double *qd0, const double *base_q0, const double *base_qd0,
             const double *goal, long cycles, double h, double *qs, double *bases);

int run_loop(int ctrl, const double *q0, const double *qd0, const double *base_q0, const double *base_qd0,
             const double *goal, long cycles, double h, double *qs, double *bases)
{{
    robif_sim sim;
    {p}_controller_setpoint sp = {p}_controller_setpoint_default;
    {p}_controller_params params = {p}_controller_params_default;
    {p}g_controller_setpoint gsp = {p}g_controller_setpoint_default;
    {p}g_controller_params gparams = {p}g_controller_params_default;
    double tau[{n}] = {{0.0}};
    long k;
    memcpy(sp.q, goal, sizeof sp.q);
    if (robif_sim_configure(&sim, h, q0, qd0) || robif_sim_set_base(&sim, base_q0, base_qd0) ||
        robif_sim_connect(&sim) || robif_sim_start(&sim)) return -1;
    for (k = 0; k < cycles; k++) {{
        if (ctrl == 1) {p}g_controller(sim.meas_q, sim.meas_qd, &gsp, &gparams, tau);
        else if (ctrl == 2) {p}_controller(sim.meas_q, sim.meas_qd, &sp, &params, tau);
        robif_sim_write(&sim, tau);
        if (robif_sim_update(&sim)) return -3;
        memcpy(qs + k * {n}, sim.meas_q, sizeof tau);
        memcpy(bases + k * 13, sim.meas_base_q, sizeof sim.meas_base_q);
        memcpy(bases + k * 13 + 7, sim.meas_base_qd, sizeof sim.meas_base_qd);
    }}
    return (int)sim.clamped;
}}
"""

_ptr = ctypes.POINTER(ctypes.c_double)


@dataclass
class Sim:
    run: ctypes._CFuncPtr  # type: ignore[name-defined]
    n: int  # joints
    pm: object  # Pinocchio's model with a free-flyer root
    pd: object

    def loop(self, controller, q0, qd0, base_q0, base_qd0, goal=None, seconds=1.0):
        cycles = round(seconds / STEP)
        ins = [np.ascontiguousarray(a, dtype=float) for a in (q0, qd0, base_q0, base_qd0, q0 if goal is None else goal)]
        qs, bases = np.zeros((cycles, self.n)), np.zeros((cycles, 13))
        rc = self.run(controller, *(a.ctypes.data_as(_ptr) for a in ins), cycles, STEP,
                      qs.ctypes.data_as(_ptr), bases.ctypes.data_as(_ptr))  # fmt: skip
        assert rc >= 0, rc
        return qs, bases

    def integrate(self, q0, qd0, base_q0, base_qd0, seconds=1.0):
        """Pinocchio, zero torque: semi-implicit Euler with its own integrate; rows (base pose, joints)."""
        q, v = np.r_[base_q0, q0].astype(float), np.r_[base_qd0, qd0].astype(float)
        out = []
        for _ in range(round(seconds / STEP)):
            v = v + STEP * pin.aba(self.pm, self.pd, q, v, np.zeros(self.pm.nv))
            q = pin.integrate(self.pm, q, STEP * v)
            out.append(q.copy())
        return np.array(out)


def build(urdf: Path, directory: Path) -> Sim:
    model = load_model(urdf=urdf, floating_base=True).model
    prefix = model_prefix(model)
    files = project_files(model, "gravity", "sim", controller="pd", sim=SimOptions(step=STEP))
    gravity = project_files(model, "gravity", "sim", controller="gravity", prefix=prefix + "g")
    files[f"src/{prefix}g_controller.c"] = gravity[f"src/{prefix}g_controller.c"]
    files[f"include/{prefix}g_solvers.h"] = gravity[f"include/{prefix}g_solvers.h"]
    files["driver.c"] = DRIVER.format(p=prefix, n=model.dof - 6)
    run = build_sim_loop(files, directory, [ctypes.c_int, *[_ptr] * 5, ctypes.c_long, ctypes.c_double, _ptr, _ptr])
    pm = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    return Sim(run, model.dof - 6, pm, pm.createData())


@pytest.fixture(scope="module")
def quad(tmp_path_factory) -> Sim:
    d = tmp_path_factory.mktemp("quad")
    (d / "quad.urdf").write_text(QUAD_URDF)
    return build(d / "quad.urdf", d / "build")


def unit(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q)


Q0 = np.array([0.3, -0.6, 0.2, 0.5])
QD0 = np.array([1.0, -2.0, 0.5, 1.5])
BASE_Q0 = np.r_[0.1, -0.2, 0.5, unit([0.1, -0.2, 0.3, 0.9])]
BASE_QD0 = np.array([0.3, -0.1, 0.2, 1.5, -0.7, 2.0])  # spinning: the exponential map matters


def test_zero_torque_matches_pinocchio(quad: Sim) -> None:
    qs, bases = quad.loop(0, Q0, QD0, BASE_Q0, BASE_QD0)
    want = quad.integrate(Q0, QD0, BASE_Q0, BASE_QD0)
    assert np.max(np.abs(qs - want[:, 7:])) < 1e-9
    assert np.max(np.abs(bases[:, :7] - want[:, :7])) < 1e-9
    assert np.max(np.abs(np.linalg.norm(bases[:, 3:7], axis=1) - 1.0)) < 1e-14  # renormalised
    assert bases[-1, 2] < BASE_Q0[2] - 4.0  # it falls (g/2 in 1 s)
    assert np.max(np.abs(bases[:, 3:7] - BASE_Q0[3:])) > 0.5  # and turns: the comparison is not vacuous


def test_small_rotations_match_pinocchio(quad: Sim) -> None:
    """Below the Taylor-series switch of the exponential map (|w| h < 1e-4)."""
    slow = np.array([0.0, 0.0, 0.0, 0.02, -0.03, 0.01])
    qs, bases = quad.loop(0, Q0, np.zeros(4), BASE_Q0, slow)
    want = quad.integrate(Q0, np.zeros(4), BASE_Q0, slow)
    assert np.max(np.abs(bases[:, :7] - want[:, :7])) < 1e-9 and np.max(np.abs(qs - want[:, 7:])) < 1e-9


def test_gravity_compensation_holds_the_joints_in_free_fall(quad: Sim) -> None:
    qs, bases = quad.loop(1, Q0, np.zeros(4), BASE_Q0, np.zeros(6))
    assert np.max(np.abs(qs - Q0)) < 1e-9
    k = np.arange(1, len(bases) + 1)
    # semi-implicit Euler in free fall: z_k = z_0 - g h^2 k (k + 1) / 2, no rotation
    assert np.max(np.abs(bases[:, 2] - (BASE_Q0[2] - 9.81 * STEP**2 * k * (k + 1) / 2))) < 1e-9
    assert np.max(np.abs(bases[:, 3:7] - BASE_Q0[3:])) < 1e-12


def test_pd_reaches_its_goal(quad: Sim) -> None:
    goal = np.array([-0.4, 0.8, -0.3, -0.6])
    qs, bases = quad.loop(2, Q0, np.zeros(4), BASE_Q0, np.zeros(6), goal=goal, seconds=2.0)
    assert np.max(np.abs(qs[-1] - goal)) < 1e-3
    assert np.max(np.abs(bases[:, 3:7] - BASE_Q0[3:])) > 1e-3  # the base turns in reaction (unactuated)


def test_cli_sim_main_logs_the_base(tmp_path, capsys) -> None:
    (tmp_path / "quad.urdf").write_text(QUAD_URDF)
    out = tmp_path / "out"
    args = ["generate", "--target", "sim", "--urdf", str(tmp_path / "quad.urdf"), "--floating-base"]
    assert main([*args, "-o", str(out), "-q"]) == 0
    assert "quad (4 joints on a floating base, nv 10, controller gravity, target sim)" in capsys.readouterr().out
    build_sim_main(out)
    run = subprocess.run(
        ["./main", "--duration", "0.5", "--q0", "0.3,-0.6,0.2,0.5", "--base-q0", "0,0,1,0,0,0,2", "--log", "log.csv"],
        cwd=out, capture_output=True, text=True, check=True,
    )  # fmt: skip
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["max_abs_dq"] < 1e-9 and summary["base_final"][6] == pytest.approx(1.0)  # normalised
    assert summary["base_final"][2] == pytest.approx(1.0 - 9.81 * STEP**2 * 500 * 501 / 2, abs=1e-9)
    lines = (out / "log.csv").read_text().splitlines()
    header = lines[0].split(",")
    base = ["x", "y", "z", "qx", "qy", "qz", "qw", "vx", "vy", "vz", "wx", "wy", "wz"]
    assert header[-13:] == [f"base_{c}" for c in base] and header[1] == "q_fl_hip"
    assert len(lines) == 502 and all(len(row.split(",")) == len(header) for row in lines[1:])
    bad = subprocess.run(["./main", "--base-q0", "0,0,0,0,0,0,0"], cwd=out, capture_output=True, text=True)
    assert bad.returncode == 1 and "non-zero quaternion" in bad.stderr  # main.c: usage errors exit 1


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--controller", "cartesian-damping"], "the controller 'cartesian-damping' does not support a floating base"),
        (["--controller", "pd", "--joint-limits", "on"], "the joint-limit stage does not support a floating base"),
    ],
)
def test_floating_refusals(tmp_path, capsys, extra, message) -> None:
    (tmp_path / "quad.urdf").write_text(QUAD_URDF)
    out = tmp_path / "out"
    args = ["generate", "--target", "sim", "--urdf", str(tmp_path / "quad.urdf"), "--floating-base", "-o", str(out)]
    assert main([*args, *extra]) == 2
    err = capsys.readouterr().err
    assert "quad.urdf: joint 'root_joint': " in err and message in err and not out.exists()


def test_solo12_holds_its_joints_in_free_fall(tmp_path) -> None:
    urdf = example_robot("solo_description/robots/solo12.urdf")
    sim = build(urdf, tmp_path)
    assert sim.n == 12
    q0 = np.array([0.0, 0.8, -1.6] * 4)
    qs, _ = sim.loop(1, q0, np.zeros(12), np.r_[0, 0, 0.4, 0, 0, 0, 1], np.zeros(6))
    assert np.max(np.abs(qs - q0)) < 1e-9
    falls, bases = sim.loop(0, q0, np.ones(12), np.r_[0, 0, 0.4, 0, 0, 0, 1], np.zeros(6), seconds=0.3)
    want = sim.integrate(q0, np.ones(12), np.r_[0, 0, 0.4, 0, 0, 0, 1], np.zeros(6), seconds=0.3)
    assert np.max(np.abs(falls - want[:, 7:])) < 1e-9 and np.max(np.abs(bases[:, :7] - want[:, :7])) < 1e-9
