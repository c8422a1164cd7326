"""Run-time set-points of the sim target: trajectories (CSV), rate-limited targets, --setpoint,
--param, and the generated trajectory module's limits (a ctypes-loaded build of
``src/gen3_trajectory.c`` with the C driver ``tests/trajectory_c/driver.c``)."""

from __future__ import annotations

import csv
import ctypes
import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exsce.cli import main as cli
from exsce.model import load_default_model

from codegen_support import build_project

N = 7
Q0 = [0.0, 0.3, 0.0, 1.0, 0.0, 0.5, 0.0]  # a working configuration (the default gains are derived here)
JOINTS = [f"joint_{i}" for i in range(1, N + 1)]
#: The Gen3 model's limits (rad/s; the position limits of joints 2, 4, 6) and the module's
#: documented acceleration default: the cap, 5 rad/s² (the derived values are larger on the Gen3).
MODEL = load_default_model()
VELOCITY = np.array([j.limits.velocity for j in MODEL.movable_joints()])
ACCELERATION = 5.0
#: Stated tolerances: the pd controller (computed-torque feed-forward) tracks the set-point of a
#: limit-respecting trajectory within TRACKING rad on the sim target (1 kHz, semi-implicit Euler).
TRACKING = 2e-3
GOAL = 1e-3


@pytest.fixture(scope="module")
def pd_main(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pd")
    q = [str(v) for v in Q0]
    assert cli(["--target", "sim", "-o", str(out), "-q", "--controller", "pd", "--q-target", *q, "--q0", *q]) == 0
    return build_project(out)


def run(exe: Path, *args: str, status: int = 0) -> tuple[dict, dict[str, np.ndarray], str]:
    log = exe.parent / "log.csv"
    log.unlink(missing_ok=True)
    r = subprocess.run([str(exe), "-q", "--log", str(log), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == status, r.stdout + r.stderr
    if status != 0:
        return {}, {}, r.stderr
    with log.open() as f:
        rows = list(csv.reader(f))
    data = np.array([[float(v) for v in row] for row in rows[1:]])
    columns: dict[str, list[int]] = {}
    for k, name in enumerate(rows[0][1:], start=1):
        columns.setdefault(name.rsplit("_joint_", 1)[0] if "_joint_" in name else name, []).append(k)
    cols = {key: data[:, idx] for key, idx in columns.items()}
    cols["t"] = data[:, 0]
    return json.loads(r.stdout.splitlines()[-1]), cols, r.stderr


def write_csv(path: Path, rows: list[list[float]], header: str | None = None) -> Path:
    header = header or "t," + ",".join(f"q_{j}" for j in JOINTS)
    path.write_text(header + "\n" + "".join(",".join(repr(v) for v in row) + "\n" for row in rows))
    return path


def check_limits(cols: dict[str, np.ndarray]) -> dict[str, float]:
    """The set-point within the limits, the measured velocity within the model's."""
    margins = {
        "qd*": float(np.max(np.abs(cols["qdref"]) / VELOCITY)),
        "qdd*": float(np.max(np.abs(cols["qddref"])) / ACCELERATION),
        "qd": float(np.max(np.abs(cols["qd"]) / VELOCITY)),
    }
    assert margins["qd*"] <= 1.0 and margins["qdd*"] <= 1.0 + 1e-12 and margins["qd"] <= 1.0, margins
    return margins


FIVE = [  # t, q_joint_1..7: within the limits at the file's pace
    [0.8, 0.3, 0.3, 0.0, 1.3, 0.0, 0.8, 0.2],
    [2.3, -0.4, 0.6, 0.5, 1.8, -0.5, 1.0, -0.3],
    [3.8, 0.2, 0.1, -0.4, 1.2, 0.4, 0.2, 0.6],
    [5.3, 0.6, 0.5, 0.2, 0.7, 0.1, 0.6, 0.0],
    [6.8, 0.0, 0.3, 0.0, 1.0, 0.0, 0.5, 0.0],
]


def test_five_waypoints_are_tracked(pd_main, tmp_path):
    path = write_csv(tmp_path / "five.csv", FIVE)
    res, cols, err = run(pd_main, "--trajectory", str(path), "--duration", "7.5")
    assert res["result"] == "ok" and res["clamped"] == 0 and res["goal_reached"] is True, res
    assert res["stretched_segments"] == 0 and err == ""
    # the set-point passes through every waypoint (at rest), no earlier than its time
    since = 0.0
    for row in FIVE:
        at = np.max(np.abs(cols["qref"] - np.array(row[1:])), axis=1)
        hit = np.flatnonzero((at < 1e-9) & (cols["t"] > since))
        assert hit.size > 0 and cols["t"][hit[0]] >= row[0] - 1e-9, row
        since = cols["t"][hit[0]]
    tracking = float(np.max(np.abs(cols["q"] - cols["qref"])))
    assert tracking <= TRACKING and res["tracking_error"] == pytest.approx(tracking, rel=1e-12)
    check_limits(cols)
    assert np.max(np.abs(cols["q"][-1] - np.array(FIVE[-1][1:]))) <= GOAL


def test_a_1_rad_target_step_is_rate_limited_and_reached(pd_main):
    goal = [v + 1.0 for v in Q0]
    res, cols, _ = run(pd_main, "--target", ",".join(map(str, goal)), "--duration", "3")
    assert res["result"] == "ok" and res["clamped"] == 0, res
    margins = check_limits(cols)
    assert margins["qd*"] > 0.85 and margins["qdd*"] > 0.99  # the move uses its limits (time-optimal-ish)
    assert res["goal_reached"] is True and res["goal_time"] < 2.0 and res["goal_error"] <= GOAL
    assert np.max(np.abs(cols["q"] - cols["qref"])) <= TRACKING


def test_the_same_step_as_a_raw_set_point_is_not_rate_limited(pd_main):
    """What --target prevents: the 1 rad step given as a raw q* asks for more than the velocity limits; only
    the controller's joint-limit stage (targets/sim/README.md) holds the joints at its bound, 0.95 of them."""
    goal = [v + 1.0 for v in Q0]
    res, cols, _ = run(pd_main, "--setpoint", "q=" + ",".join(map(str, goal)), "--duration", "1")
    assert res["joint_limited"] > 0 and 0.94 < np.max(np.abs(cols["qd"]) / VELOCITY) <= 0.95 + 1e-5
    assert np.all(cols["qref"] == np.array(goal))  # the raw member reached the controller


def test_a_too_fast_file_is_stretched_with_a_warning(pd_main, tmp_path):
    fast = [[0.1, *[v + 1.0 for v in Q0]], [0.2, *Q0]]
    res, cols, err = run(pd_main, "--trajectory", str(write_csv(tmp_path / "fast.csv", fast)), "--duration", "3")
    assert "warning" in err and "2 of 2 segments stretched" in err and "line 2" in err, err
    factor = float(err.split("up to ")[1].split()[0])
    assert factor > 5.0  # 1 rad at 0.9 x 1.22 rad/s, 5 rad/s² takes > 0.9 s, the file says 0.1 s
    assert res["result"] == "ok" and res["clamped"] == 0 and res["goal_reached"] is True
    check_limits(cols)


HEADER = "t," + ",".join(f"q_{j}" for j in JOINTS)
ROW0 = "0," + ",".join(map(str, Q0))
BAD = {
    "non-monotonic": (
        f"{HEADER}\n{ROW0}\n1,{','.join(map(str, Q0))}\n0.5,{','.join(map(str, Q0))}\n",
        ":4:",
        "does not increase",
    ),
    "missing-column": (
        "t," + ",".join(f"q_{j}" for j in JOINTS[:-1]) + "\n0,0,0,0,0,0,0\n",
        ":1:",
        "no column q_joint_7",
    ),
    "unknown-column": (HEADER.replace("q_joint_3", "q_elbow") + f"\n{ROW0}\n", ":1:", 'unknown column "q_elbow"'),
    "time-not-first": (",".join(f"q_{j}" for j in JOINTS) + ",t\n" + ROW0 + "\n", ":1:", "first column"),
    "field-count": (f"{HEADER}\n{ROW0}\n1,0,0,0,0,0,0\n", ":3:", "7 fields, expected 8"),
    "nan": (f"{HEADER}\n{ROW0}\n1,0,nan,0,0,0,0,0\n", ":3:", "not a finite number"),
    "not-a-number": (f"{HEADER}\n{ROW0}\n1,0,0.3x,0,0,0,0,0\n", ":3:", "is not a number"),
    "out-of-limits": (
        f"{HEADER}\n{ROW0}\n1,0,2.5,0,1,0,0.5,0\n",
        ":3:",
        "joint_2 = 2.5 is outside its limits [-2.24, 2.24]",
    ),
    "fast-last-velocity": (
        HEADER + "," + ",".join(f"qd_{j}" for j in JOINTS) + f"\n{ROW0},{','.join(['0.1'] * N)}\n",
        ":2:",
        "last waypoint's velocity must be 0",
    ),
    "no-rows": (f"{HEADER}\n", "", "no waypoints"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_trajectory_files_are_rejected(pd_main, tmp_path, case):
    text, where, what = BAD[case]
    path = tmp_path / f"{case}.csv"
    path.write_text(text)
    log = pd_main.parent / "log.csv"
    log.unlink(missing_ok=True)
    r = subprocess.run(
        [str(pd_main), "--trajectory", str(path), "--log", str(log)], capture_output=True, text=True, timeout=30
    )
    assert r.returncode == 2 and r.stdout == "" and not log.exists(), r.stdout + r.stderr
    (line,) = r.stderr.splitlines()
    assert line.startswith(f"main: {path}{where}") and what in line, line


def test_a_missing_file_and_a_bad_target_are_rejected(pd_main, tmp_path):
    r = subprocess.run(
        [str(pd_main), "--trajectory", str(tmp_path / "nope.csv")], capture_output=True, text=True, timeout=30
    )
    assert r.returncode == 2 and r.stderr == f"main: {tmp_path / 'nope.csv'}: cannot open the trajectory file\n"
    fifo = tmp_path / "fifo"  # a FIFO nobody writes used to block main in open() forever
    os.mkfifo(fifo)
    r = subprocess.run([str(pd_main), "--trajectory", str(fifo)], capture_output=True, text=True, timeout=10)
    assert r.returncode == 2 and f"main: {fifo}: not a regular file (a FIFO, a device or a directory)" in r.stderr
    r = subprocess.run([str(pd_main), "--target", "0,3,0,0,0,0,0"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "--target: target of joint joint_2 = 3 is outside its limits" in r.stderr
    r = subprocess.run([str(pd_main), "--target", "0,1"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "--target: expected 7" in r.stderr


def test_param_changes_the_gains_without_regenerating(pd_main):
    """Joint 7 starts 0.05 rad off its set-point: the default gains (kp 0.059 N·m/rad) pull it in
    within 0.5 s, gains given at run time 60 times softer do not."""
    q0 = ",".join(map(str, [*Q0[:-1], 0.05]))
    _, a, _ = run(pd_main, "--q0", q0, "--duration", "0.5")
    soft, b, _ = run(pd_main, "--q0", q0, "--duration", "0.5", "--param", "kp=0.001", "--param", "kd=0.001")
    err_stiff = np.max(np.abs(a["q"][-1] - np.array(Q0)))
    err_soft = np.max(np.abs(b["q"][-1] - np.array(Q0)))
    assert err_stiff < 1e-3 and err_soft > 0.03, (err_stiff, err_soft)
    # one number per element works too, a wrong count is a bad option
    per_joint = ",".join(["0.001"] * N)
    soft2, _, _ = run(pd_main, "--q0", q0, "--duration", "0.5", "--param", f"kp={per_joint}", "--param", "kd=0.001")
    assert soft2["q_final"] == soft["q_final"]
    _, _, err = run(pd_main, "--param", "kp=1,2", status=1)
    assert "kp: expected 1 or 7 comma-separated numbers" in err
    _, _, err = run(pd_main, "--param", "gain=1", status=1)
    assert "unknown parameter (the controller has kp, kd, qd_max, q_min, q_max, qdd_brake, tau_max)" in err


def test_the_mujoco_target_follows_the_same_trajectory(tmp_path):
    """The mujoco main extends the sim main: the same options, log columns and result (the robot
    alone on a ground plane, MuJoCo's physics)."""
    pytest.importorskip("mujoco")
    q = [str(v) for v in Q0]
    args = ["--target", "mujoco", "-o", str(tmp_path), "-q", "--controller", "pd", "--q-target", *q, "--q0", *q]
    assert cli(args) == 0
    exe = build_project(tmp_path)
    path = write_csv(tmp_path / "five.csv", FIVE)
    res, cols, err = run(exe, "--trajectory", str(path), "--duration", "7.5", "--no-contacts")
    assert res["result"] == "ok" and res["clamped"] == 0 and res["goal_reached"] is True and err == "", res
    assert res["contacts"] == 0 and float(np.max(np.abs(cols["q"] - cols["qref"]))) <= TRACKING
    check_limits(cols)
    _, _, err = run(exe, "--trajectory", str(tmp_path / "nope.csv"), status=2)
    assert "cannot open the trajectory file" in err
    fifo = tmp_path / "fifo"  # a FIFO nobody writes used to block main (and MuJoCo's loader) forever
    os.mkfifo(fifo)
    for option, status in (("--trajectory", 2), ("--mjcf", 1)):
        argv = [str(exe), option, str(fifo), "-q", "--no-log", "--no-contacts"]
        r = subprocess.run(argv, capture_output=True, text=True, timeout=10, cwd=tmp_path)
        assert r.returncode == status and f"{fifo}: not a regular file (a FIFO, a device or a directory)" in r.stderr


def test_fold_params_folds_the_gains_and_main_refuses_param(tmp_path):
    assert cli(["--target", "sim", "-o", str(tmp_path), "-q", "--controller", "pd", "--fold-params"]) == 0
    controller = (tmp_path / "src" / "gen3_controller.c").read_text()
    assert "params->" not in controller and "params: folded at generation time" in controller
    assert "--param: the parameters are folded into the controller" in (tmp_path / "main.c").read_text()
    assert cli(["--target", "sim", "-o", str(tmp_path / "b"), "-q", "--controller", "pd"]) == 0
    assert "params->kp[0]" in (tmp_path / "b" / "src" / "gen3_controller.c").read_text()
    assert cli(["--target", "print", "-o", str(tmp_path / "c"), "-q", "--fold-params"]) == 2


# ---- the module itself, through ctypes ----


@pytest.fixture(scope="module")
def traj_lib(pd_main) -> ctypes.CDLL:
    project = pd_main.parent.parent
    lib = project / "build" / "libtrajcheck.so"
    driver = Path(__file__).parent / "trajectory_c" / "driver.c"
    defines = [
        '-DTRAJ_HEADER="gen3_trajectory.h"',
        "-DTRAJ_T=gen3_trajectory",
        "-DTRAJ_FN(x)=gen3_trajectory_##x",
        "-DTRAJ_DOF=GEN3_TRAJECTORY_DOF",
        "-DTRAJ_LOWER=gen3_trajectory_position_lower",
        "-DTRAJ_UPPER=gen3_trajectory_position_upper",
        "-DTRAJ_RNE=gen3_rne",
    ]
    cmd = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", *defines]
    cmd += ["-I", str(project / "include"), str(driver), str(project / "src" / "gen3_trajectory.c")]
    cmd += [str(project / "src" / "gen3_rne.c"), "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=120)
    out = ctypes.CDLL(str(lib))
    out.traj_check.restype = ctypes.c_int
    return out


def _arr(values) -> ctypes.Array:
    flat = [float(v) for v in np.ravel(values)] or [0.0]
    return (ctypes.c_double * len(flat))(*flat)


def check(lib, q_start, times, wq, rt, rq, wqd=None, dt=1e-3, acc_scale=1.0, status=0) -> np.ndarray:
    """traj_check (tests/trajectory_c/driver.c): its 16 measures; status: the expected return code."""
    out = (ctypes.c_double * 16)()
    velocities = None if wqd is None else _arr(wqd)
    rc = lib.traj_check(
        _arr(q_start),
        len(times),
        _arr(times),
        _arr(wq),
        velocities,
        len(rt),
        _arr(rt),
        _arr(rq),
        ctypes.c_double(dt),
        ctypes.c_double(acc_scale),
        out,
    )
    assert rc == status
    return np.array(out[:])


def test_module_limits_are_the_documented_defaults(traj_lib):
    v, a, lo, hi = (ctypes.c_double * N)(), (ctypes.c_double * N)(), (ctypes.c_double * N)(), (ctypes.c_double * N)()
    traj_lib.traj_limits(v, a, lo, hi)
    assert list(v) == pytest.approx(list(0.9 * VELOCITY), rel=1e-6)
    assert list(a) == [ACCELERATION] * N
    assert [hi[1], hi[3], hi[5]] == [2.24, 2.57, 2.09] and lo[1] == -2.24 and hi[0] > 1e300


LOWER = np.array([j.limits.lower if j.limits.lower is not None else -np.inf for j in MODEL.movable_joints()])
UPPER = np.array([j.limits.upper if j.limits.upper is not None else np.inf for j in MODEL.movable_joints()])


def _joint_position(i: int) -> st.SearchStrategy[float]:
    """Anywhere within the joint's limits (the limits themselves included), ±3.5 rad when it has none."""
    if math.isfinite(UPPER[i]):
        return st.one_of(st.sampled_from([LOWER[i], UPPER[i]]), st.floats(LOWER[i], UPPER[i], allow_nan=False))
    return st.floats(-3.5, 3.5, allow_nan=False)


configuration = st.tuples(*(_joint_position(i) for i in range(N)))


def _velocity(q: float, f: float, i: int) -> float:
    """f (in [-1, 1]) of the most a waypoint at q may move with: within 0.89 x the model's velocity
    limit, and stoppable (and reachable) within the position limits at the acceleration limit."""
    room = min(q - LOWER[i], UPPER[i] - q)
    return f * min(0.89 * VELOCITY[i], 0.999 * math.sqrt(2.0 * ACCELERATION * max(room, 0.0)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    start=configuration,
    waypoints=st.lists(
        st.tuples(st.floats(0.02, 1.5), configuration, st.tuples(*(st.floats(-1.0, 1.0) for _ in range(N)))),
        min_size=1,
        max_size=5,
    ),
    with_velocities=st.booleans(),
    retargets=st.lists(st.tuples(st.floats(0.0, 4.0), configuration), max_size=3),
)
def test_set_points_stay_within_the_limits_and_continuous(traj_lib, start, waypoints, with_velocities, retargets):
    """Random waypoints up to the position limits (many faster than the limits allow; some passed
    with a velocity up to what the limits allow) interrupted at random times by new targets: every
    1 ms sample of q* within the position limits, qd*, qdd* within the velocity and acceleration
    limits, q* and qd* continuous (their change per sample bounded by the limits), also across a
    set_target, no target refused, and the last goal reached at rest."""
    times = np.cumsum([w[0] for w in waypoints])
    retargets = sorted(retargets)
    wqd = None
    if with_velocities:  # the last at rest
        wqd = [[_velocity(q, f, i) for i, (q, f) in enumerate(zip(w[1], w[2], strict=True))] for w in waypoints[:-1]]
        wqd.append([0.0] * N)
    out = check(
        traj_lib, start, times, [w[1] for w in waypoints], [r[0] for r in retargets], [r[1] for r in retargets], wqd
    )
    assert out[0] <= 1.0 + 1e-12 and out[1] <= 1.0 + 1e-12, out  # |qd*| <= v, |qdd*| <= a
    assert out[2] <= 1.0 + 1e-6 and out[3] <= 1.0 + 1e-6, out  # continuous q*, qd* (no jump > ~1e-9)
    assert out[4] <= 1e-12 and out[5] <= 1e-12, out  # set_target keeps the state of the instant
    assert out[6] <= 1e-12 and out[7] == 0.0, out  # at rest at the goal
    assert out[12] <= 0.0 and out[15] == 0 and out[13] == 0 and out[14] == 0, out  # lower <= q* <= upper


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    start=configuration,
    goal=configuration,
    retargets=st.lists(st.tuples(st.floats(0.0, 2.0), configuration), min_size=1, max_size=2),
    scale=st.sampled_from([0.5, 0.2]),
)
def test_q_stays_within_the_position_limits_when_the_limits_are_lowered_mid_motion(
    traj_lib, start, goal, retargets, scale
):
    """A move to a random goal, interrupted by new targets each after the acceleration limits were
    lowered (by 0.5 or 0.2): targets that cannot be joined within the position limits are refused,
    the rest joined; every sample of q* stays within the position limits, continuous, finite."""
    retargets = sorted(retargets)
    out = check(
        traj_lib,
        start,
        [],
        [],
        [0.0] + [r[0] + 1e-3 for r in retargets],
        [goal] + [r[1] for r in retargets],
        acc_scale=scale,
    )
    assert out[12] <= 0.0 and out[15] == 0 and out[13] == 0, out
    assert out[2] <= 1.0 + 1e-6 and out[4] <= 1e-12 and out[5] <= 1e-12 and out[7] == 0.0, out


# ---- regressions: the position limits along the motion, huge times ----

Q0_2 = 1  # joint_2: limits +-2.24


def _with(q: list[float], joint: int, value: float) -> list[float]:
    out = list(q)
    out[joint] = value
    return out


def test_a_waypoint_at_a_limit_moving_outward_is_rejected(traj_lib, pd_main, tmp_path):
    """joint_2 at its upper limit 2.24 with qd = +1 at t = 3, then back to 0 at t = 6: the next
    segment would carry q* to 2.48 (reproduced before the fix); the waypoint is refused, by
    add_waypoint and by load_csv (with its line)."""
    wq = [_with([0.0] * N, Q0_2, 2.24), [0.0] * N]
    wqd = [_with([0.0] * N, Q0_2, 1.0), [0.0] * N]
    check(traj_lib, [0.0] * N, [3.0, 6.0], wq, [], [], wqd, status=-1)
    header = HEADER + "," + ",".join(f"qd_{j}" for j in JOINTS)
    rows = [[3.0, *wq[0], *wqd[0]], [6.0, *wq[1], *wqd[1]]]
    path = write_csv(tmp_path / "outward.csv", rows, header)
    r = subprocess.run(
        [str(pd_main), "--trajectory", str(path)], capture_output=True, text=True, timeout=30, cwd=tmp_path
    )
    assert r.returncode == 2 and r.stdout == "", r.stdout + r.stderr
    (line,) = r.stderr.splitlines()
    assert line.startswith(f"main: {path}:2: ") and "joint_2" in line and "position limits" in line, line
    # moving inward at the same place: it could not have been reached from within the limits
    wqd[0][Q0_2] = -1.0
    check(traj_lib, [0.0] * N, [3.0, 6.0], wq, [], [], wqd, status=-1)


def test_a_slow_file_with_a_velocity_near_a_limit_stays_within_it(traj_lib):
    """joint_2 passes 2.1 at +1 rad/s (stoppable at the full 5 rad/s² by 2.2 < 2.24), on a slow
    file: the time-scaled plan (lower accelerations) would brake past 2.24; the module plans the
    segment so that q* stays within the limit (before the fix it reached beyond it)."""
    wq = [_with([0.0] * N, Q0_2, 2.1), [0.0] * N]
    wqd = [_with([0.0] * N, Q0_2, 1.0), [0.0] * N]
    out = check(traj_lib, [0.0] * N, [6.0, 20.0], wq, [], [], wqd)
    assert out[12] <= 0.0 and out[15] == 0 and out[13] == 0, out
    assert out[0] <= 1.0 + 1e-12 and out[1] <= 1.0 + 1e-12 and out[6] <= 1e-12, out


def test_a_target_that_cannot_be_joined_within_the_limits_is_refused(traj_lib):
    """joint_2 cruising up towards 2.2 at 1.26 rad/s; then the acceleration limits are lowered to a
    tenth and the target moved back: braking at 0.5 rad/s² would carry q* 1.6 rad further, past
    2.24 (before the fix it did). The target is refused; the motion in progress, planned with the
    former limits, goes on to 2.2 within the limits."""
    start = _with([0.0] * N, Q0_2, 0.3)
    goal = _with([0.0] * N, Q0_2, 2.2)
    out = check(traj_lib, start, [], [], [0.0, 1.2], [goal, start], acc_scale=0.1)
    assert out[14] == 1 and out[12] <= 0.0 and out[15] == 0 and out[13] == 0, out
    assert out[6] <= 1e-12 and out[7] == 0.0, out  # the former goal is reached at rest


def test_a_huge_waypoint_time_is_rejected_and_the_longest_allowed_is_finite(traj_lib, pd_main, tmp_path):
    """A CSV time of 1e200 s made the scaled accelerations underflow to 0 and q* NaN (return code 0);
    it is refused with its line; a time of 1e6 s (the most allowed) plans finite set-points."""
    path = write_csv(tmp_path / "huge.csv", [[0.0, *Q0], [1e200, *[v + 0.1 for v in Q0]]])
    r = subprocess.run(
        [str(pd_main), "--trajectory", str(path)], capture_output=True, text=True, timeout=30, cwd=tmp_path
    )
    assert r.returncode == 2 and r.stdout == "", r.stdout + r.stderr
    (line,) = r.stderr.splitlines()
    assert line.startswith(f"main: {path}:3: ") and "1e+06" in line, line
    check(traj_lib, Q0, [1e200], [[v + 0.1 for v in Q0]], [], [], status=-1)
    out = check(traj_lib, Q0, [1e6], [[v + 1e-9 for v in Q0]], [], [], dt=20.0)
    assert out[13] == 0 and out[6] <= 1e-12 and out[8] == pytest.approx(1e6, rel=1e-9), out
    assert out[0] <= 1.0 and out[1] <= 1.0 + 1e-12, out


def test_rest_to_rest_move_is_time_optimal(traj_lib):
    """One joint, 1 rad, at rest: the bang-coast-bang minimum time d / v + v / a (v = 0.9 x 1.3963)."""
    q = [0.0] * N
    goal = [1.0] + [0.0] * (N - 1)
    out = check(traj_lib, q, [], [], [0.0], [goal])
    v = 0.9 * VELOCITY[0]
    assert out[8] == pytest.approx(1.0 / v + v / ACCELERATION, rel=1e-9)
    assert math.isclose(out[0], 1.0, rel_tol=1e-9) and math.isclose(out[1], 1.0, rel_tol=1e-12)


def test_the_effort_check_slows_a_move_that_needs_too_much_torque(traj_lib):
    """Joint 2 from upright, 1 rad at the velocity and acceleration limits needs more than half of
    its 39 N·m (gravity grows, the arm's inertia is large); with the check, the move is slower and
    the feed-forward stays within the bound (checked at 1 ms samples, the module only at 38 points
    per segment: a 2 % margin)."""
    start, goal = [0.0] * N, [0.0, 1.0] + [0.0] * (N - 2)
    out = (ctypes.c_double * 3)()
    assert traj_lib.traj_effort(_arr(start), _arr(goal), 0, out) == 0
    unchecked, fast = out[0], out[1]
    assert traj_lib.traj_effort(_arr(start), _arr(goal), 1, out) == 0
    checked, slow, unmet = out[0], out[1], out[2]
    assert unchecked > 1.05 and checked <= 1.02 and unmet == 0, (unchecked, checked)
    assert slow > 1.2 * fast


def test_a_first_waypoint_at_t_0_reports_seconds_not_an_infinite_factor(pd_main, tmp_path):
    """A first waypoint at t = 0 away from q0 has no file time: the warning gives the seconds its
    segment takes (it said "up to inf times the file's duration")."""
    rows = [[0.0, *[v + 0.5 for v in Q0]], [3.0, *Q0]]
    res, _, err = run(pd_main, "--trajectory", str(write_csv(tmp_path / "t0.csv", rows)), "--duration", "4")
    assert res["result"] == "ok" and res["stretched_segments"] == 1, res
    assert "inf" not in err and "1 of 2 segments stretched" in err and "times the file's duration" not in err, err
    seconds = float(err.split("line 2: ")[1].split(" s ")[0])
    assert 0.5 < seconds < 1.5 and "where the file gives none" in err, err  # 0.5 rad at 1.13-1.26 rad/s, 5 rad/s²
