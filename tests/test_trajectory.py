"""Run-time set-points of the sim target: trajectories (CSV), rate-limited targets, --setpoint,
--param, and the generated trajectory module's limits (a ctypes-loaded build of
``src/gen3_trajectory.c`` with the C driver ``tests/trajectory_c/driver.c``)."""

from __future__ import annotations

import csv
import ctypes
import json
import math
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
    """What --target prevents: the 1 rad step given as a raw q* clamps and exceeds the velocity limits."""
    goal = [v + 1.0 for v in Q0]
    res, cols, _ = run(pd_main, "--setpoint", "q=" + ",".join(map(str, goal)), "--duration", "1")
    assert res["clamped"] > 0 and np.max(np.abs(cols["qd"]) / VELOCITY) > 1.0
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
    assert "unknown parameter (the controller has kp, kd)" in err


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


def check(lib, q_start, times, wq, rt, rq, wqd=None, dt=1e-3) -> np.ndarray:
    out = (ctypes.c_double * 12)()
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
        out,
    )
    assert rc == 0
    return np.array(out[:])


def test_module_limits_are_the_documented_defaults(traj_lib):
    v, a, lo, hi = (ctypes.c_double * N)(), (ctypes.c_double * N)(), (ctypes.c_double * N)(), (ctypes.c_double * N)()
    traj_lib.traj_limits(v, a, lo, hi)
    assert list(v) == pytest.approx(list(0.9 * VELOCITY), rel=1e-6)
    assert list(a) == [ACCELERATION] * N
    assert [hi[1], hi[3], hi[5]] == [2.24, 2.57, 2.09] and lo[1] == -2.24 and hi[0] > 1e300


def _joint_position(i: int) -> st.SearchStrategy[float]:
    bound = 2.0 if i in (1, 3, 5) else 3.0
    return st.floats(-bound, bound, allow_nan=False)


configuration = st.tuples(*(_joint_position(i) for i in range(N)))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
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
    """Random waypoints (many faster than the limits allow; some passed with a velocity) interrupted
    at random times by new targets: every 1 ms sample of q*, qd*, qdd* within the velocity and
    acceleration limits, q* and qd* continuous (their change per sample bounded by the limits),
    also across a set_target, and the last goal reached at rest."""
    times = np.cumsum([w[0] for w in waypoints])
    retargets = sorted(retargets)
    wqd = None
    if with_velocities:  # within the module's velocity limits (0.9 x the model's), the last at rest
        wqd = [[f * 0.89 * v for f, v in zip(w[2], VELOCITY, strict=True)] for w in waypoints[:-1]] + [[0.0] * N]
    out = check(
        traj_lib, start, times, [w[1] for w in waypoints], [r[0] for r in retargets], [r[1] for r in retargets], wqd
    )
    assert out[0] <= 1.0 + 1e-12 and out[1] <= 1.0 + 1e-12, out  # |qd*| <= v, |qdd*| <= a
    assert out[2] <= 1.0 + 1e-6 and out[3] <= 1.0 + 1e-6, out  # continuous q*, qd* (no jump > ~1e-9)
    assert out[4] <= 1e-12 and out[5] <= 1e-12, out  # set_target keeps the state of the instant
    assert out[6] <= 1e-12 and out[7] == 0.0, out  # at rest at the goal


def test_rest_to_rest_move_is_time_optimal(traj_lib):
    """One joint, 1 rad, at rest: the bang-coast-bang minimum time d / v + v / a (v = 0.9 x 1.3963)."""
    q = [0.0] * N
    goal = [1.0] + [0.0] * (N - 1)
    out = check(traj_lib, q, [], [], [0.0], [goal])
    v = 0.9 * VELOCITY[0]
    assert out[8] == pytest.approx(1.0 / v + v / ACCELERATION, rel=1e-9)
    assert math.isclose(out[0], 1.0, rel_tol=1e-9) and math.isclose(out[1], 1.0, rel_tol=1e-12)
