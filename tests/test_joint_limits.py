"""The controllers keep the Gen3 inside its joint limits by construction (issue 21, item 5).

The generated controller and its joint-limit stage (``gen3_joint_limits``) run in closed loop on the sim
target's generated robot (``robif_sim.c``: semi-implicit Euler on the generated ABA, effort limits
clamped), all built once per controller into a shared library with a small C driver (below) that runs
one whole closed loop per call: hypothesis draws the targets (reachable poses and poses 3 m away, joint
goals at the limits) and the starts (at rest or moving, near the position limits), and every cycle's
measured state must satisfy ``|qd_i| <= vmax_i`` and ``qmin_i <= q_i <= qmax_i`` (the model's limits; the
Gen3's continuous joints have no position limits).
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exsce.codegen.project import SimOptions, project_files
from exsce.model import load_default_model
from exsce.synth.joint_limits import joint_limit_defaults

from codegen_support import build_sim_loop

STEP = 0.001
#: One closed loop: q0, qd0, the set-point (pose for the Cartesian controllers; with ``traj``, a joint goal
#: reached through the generated trajectory module, else a raw joint set-point), the model's limits; writes
#: the worst |qd_i| / vmax_i, the worst excess over a position limit (rad, <= 0 when within), the clamped
#: commands and the first cycle that broke a limit (-1: none).
DRIVER = r"""
#include <math.h>
#include <string.h>
#include "robif_sim.h"
#include "gen3_solvers.h"
#include "gen3_trajectory.h"
#include "gen3_joint_limits.h"

int run_loop(const double q0[7], const double qd0[7], const double pose[12], const double goal[7], int traj,
             long cycles, double h, int stage, const double vmax[7], const double lower[7],
             const double upper[7], double out[4]);

int run_loop(const double q0[7], const double qd0[7], const double pose[12], const double goal[7], int traj,
             long cycles, double h, int stage, const double vmax[7], const double lower[7],
             const double upper[7], double out[4])
{
    robif_sim sim;
    gen3_trajectory tr;
    gen3_controller_setpoint sp = gen3_controller_setpoint_default;
    gen3_controller_params params = gen3_controller_params_default;
    char err[256];
    double tau[7];
    long k;
    int i;
    out[0] = 0.0; out[1] = -INFINITY; out[2] = 0.0; out[3] = -1.0;
    memcpy(sp.pose, pose, sizeof sp.pose);
    memcpy(sp.q, goal, sizeof sp.q);
    if (robif_sim_configure(&sim, h, q0, qd0) || robif_sim_connect(&sim) || robif_sim_start(&sim)) return -1;
    if (traj && (gen3_trajectory_init(&tr, q0) || gen3_trajectory_set_target(&tr, 0.0, goal, err, sizeof err)))
        return -2;
    for (k = 0; k < cycles; k++) {
        if (traj) gen3_trajectory_sample(&tr, (double)k * h, &sp);
        gen3_controller(sim.meas_q, sim.meas_qd, &sp, &params, tau);
        if (stage) gen3_joint_limits(sim.meas_q, sim.meas_qd, &params, h, tau);
        robif_sim_write(&sim, tau);
        if (robif_sim_update(&sim)) return -3;
        for (i = 0; i < 7; i++) {
            const double v = fabs(sim.meas_qd[i]) / vmax[i];
            const double x = fmax(sim.meas_q[i] - upper[i], lower[i] - sim.meas_q[i]);
            if (!(v <= out[0])) out[0] = v;
            if (!(x <= out[1])) out[1] = x;
            if (out[3] < 0.0 && (v > 1.0 || x > 0.0)) out[3] = (double)k;
        }
    }
    out[2] = (double)sim.clamped;
    return 0;
}
"""

GEN3 = load_default_model()
JOINTS = GEN3.movable_joints()
VMAX = np.array([j.limits.velocity for j in JOINTS], dtype=float)
LOWER = np.array([-math.inf if j.limits.lower is None else j.limits.lower for j in JOINTS])
UPPER = np.array([math.inf if j.limits.upper is None else j.limits.upper for j in JOINTS])
LIMITED = np.flatnonzero(np.isfinite(LOWER))  # joints 2, 4, 6
BRAKE = np.array(joint_limit_defaults(GEN3)["qdd_brake"])
QD_MAX = np.array(joint_limit_defaults(GEN3)["qd_max"])  # the stage's bound: 0.95 of the limits
READY = np.array([0.0, 0.26, 3.14, -2.27, 0.0, 0.96, 1.57])
_ptr = ctypes.POINTER(ctypes.c_double)


@dataclass
class Loop:
    run: ctypes._CFuncPtr  # type: ignore[name-defined]

    def __call__(
        self, q0, qd0=None, pose=None, goal=None, traj=False, seconds=1.5, stage=True
    ) -> tuple[float, float, int, int]:
        """(worst |qd|/vmax, worst position excess, clamped commands, first violating cycle or -1)."""
        arrays = [
            np.ascontiguousarray(a, dtype=float)
            for a in (
                q0,
                np.zeros(7) if qd0 is None else qd0,
                np.eye(3).ravel().tolist() + [0.0] * 3 if pose is None else pose,
                q0 if goal is None else goal,
            )
        ]
        out = np.zeros(4)
        rc = self.run(
            *(a.ctypes.data_as(_ptr) for a in arrays),
            int(traj),
            round(seconds / STEP),
            STEP,
            int(stage),
            *(a.ctypes.data_as(_ptr) for a in (VMAX, LOWER, UPPER, out)),
        )
        assert rc == 0, rc
        return float(out[0]), float(out[1]), int(out[2]), int(out[3])


def _build(controller: str, directory: Path) -> Loop:
    files = project_files(
        GEN3, "gravity", "sim", solvers=["aba", "rne"], controller=controller, sim=SimOptions(step=STEP)
    )
    argtypes = [_ptr] * 4 + [ctypes.c_int, ctypes.c_long, ctypes.c_double, ctypes.c_int] + [_ptr] * 4
    run = build_sim_loop({**files, "driver.c": DRIVER}, directory, argtypes)
    return Loop(run)


@pytest.fixture(scope="module")
def loops(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Loop]:
    return {c: _build(c, tmp_path_factory.mktemp(c)) for c in ("cartesian-impedance", "cartesian-damping", "pd")}


# -- strategies -------------------------------------------------------------------------------------------


@st.composite
def starts(draw) -> tuple[np.ndarray, np.ndarray]:
    """A viable start: each limited joint anywhere in its range or within 0.05 rad of a limit, the others
    anywhere; at rest, or moving with at most 0.9 x the speed it can still stop from (at qdd_brake) before
    the limit it moves towards, and 0.9 x its velocity limit."""
    q0, qd0 = np.zeros(7), np.zeros(7)
    moving = draw(st.booleans())
    for i in range(7):
        if i in LIMITED:
            lo, hi = LOWER[i] + 2e-3, UPPER[i] - 2e-3  # the stage keeps 1e-3 off the limits
            where = draw(st.sampled_from(["range", "low", "high"]))
            if where == "range":
                q0[i] = draw(st.floats(lo, hi))
            else:
                edge = lo if where == "low" else hi
                q0[i] = edge + (1 if where == "low" else -1) * draw(st.floats(0.0, 0.05))
        else:
            q0[i] = draw(st.floats(-math.pi, math.pi))
        if moving:
            towards = draw(st.sampled_from([-1.0, 1.0]))
            room = (UPPER[i] - 1e-3 - q0[i]) if towards > 0 else (q0[i] - LOWER[i] - 1e-3)
            cap = 0.9 * min(0.95 * VMAX[i], math.sqrt(2.0 * BRAKE[i] * max(room, 0.0)) if math.isfinite(room) else 9e9)
            qd0[i] = towards * draw(st.floats(0.0, 1.0)) * cap
    return q0, qd0


@st.composite
def poses(draw) -> list[float]:
    """A pose set-point: a random rotation and a position 0.1 to 3 m from the base (the reach is 1.19 m)."""
    quat = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(4)])
    if np.linalg.norm(quat) < 1e-3:
        quat = np.array([1.0, 0.0, 0.0, 0.0])
    w, x, y, z = quat / np.linalg.norm(quat)
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    direction = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(3)])
    if np.linalg.norm(direction) < 1e-3:
        direction = np.array([1.0, 0.0, 0.0])
    position = direction / np.linalg.norm(direction) * draw(st.sampled_from([0.3, 0.6, 0.9, 3.0]) | st.floats(0.1, 3.0))
    return [*rot.T.ravel(), *position]


@st.composite
def goals(draw) -> np.ndarray:
    """A joint goal: each limited joint at a limit or anywhere in its range, the others within ±π."""
    goal = np.zeros(7)
    for i in range(7):
        if i in LIMITED:
            goal[i] = draw(st.sampled_from([LOWER[i], UPPER[i]]) | st.floats(LOWER[i], UPPER[i]))
        else:
            goal[i] = draw(st.floats(-math.pi, math.pi))
    return goal


LIMITS = settings(
    max_examples=25, deadline=None, print_blob=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _assert_within(result: tuple[float, float, int, int]) -> None:
    speed, excess, _, first = result
    assert speed <= 1.0 and excess <= 0.0 and first == -1, result


# -- the property, on every cycle ------------------------------------------------------------------------


@LIMITS
@given(start=starts(), pose=poses())
def test_cartesian_impedance_keeps_the_limits_for_any_target(loops, start, pose):
    _assert_within(loops["cartesian-impedance"](start[0], start[1], pose=pose))


@LIMITS
@given(start=starts())
def test_cartesian_damping_keeps_the_limits_from_any_viable_start(loops, start):
    _assert_within(loops["cartesian-damping"](start[0], start[1]))


@LIMITS
@given(start=starts(), goal=goals(), traj=st.booleans())
def test_pd_keeps_the_limits_tracking_the_trajectory_or_a_raw_step(loops, start, goal, traj):
    """``traj``: the goal through the generated trajectory module (main's --target); else as a raw set-point
    step (main's --setpoint q=...), which the stage must hold too."""
    _assert_within(loops["pd"](start[0], start[1] if not traj else np.zeros(7), goal=goal, traj=traj))


# -- what the stage is for, and its bounds ---------------------------------------------------------------


def test_without_the_stage_the_far_reach_breaks_the_velocity_limit(loops):
    """The issue's case: a target 3 m away from the ready configuration, as a step. Without the stage the
    impedance controller's command spins the wrist past its limit (what the property above catches); with
    it every joint stays within 0.95 of its limit (qd_max, the stage's default bound) — and reaches it."""
    far = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 3.0, 0.0, 0.5]
    speed, _, _, first = loops["cartesian-impedance"](READY, pose=far, seconds=2.0, stage=False)
    assert speed > 2.0 and first >= 0
    speed, excess, clamped, first = loops["cartesian-impedance"](READY, pose=far, seconds=2.0)
    assert first == -1 and clamped == 0 and excess <= 0.0
    assert abs(speed - np.max(QD_MAX / VMAX)) <= 1e-9


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_joint_driven_into_its_position_limit_stops_just_inside_it(loops, side):
    """pd with a raw set-point 0.5 rad beyond joint 4's limit: the joint brakes (at qdd_brake) and settles
    within the stage's 1e-3 rad margin of the limit, not past it (and without the stage it goes past)."""
    i = 3
    q0 = READY.copy()
    q0[i] = side * (UPPER[i] - 0.3)
    goal = q0.copy()
    goal[i] = side * (UPPER[i] + 0.5)
    _, excess, _, first = loops["pd"](q0, goal=goal, seconds=2.0, stage=False)
    assert excess > 0.0 and first >= 0
    _, excess, _, first = loops["pd"](q0, goal=goal, seconds=2.0)
    assert first == -1 and -1e-3 - 1e-9 <= excess <= -1e-3 + 1e-6
