"""The kinova_gen3 scenario driver: the generated controller through the HIL bridge and the mock arm.

One run = one :class:`~exsce.hil.session.HilSession` (``exsce-hil up`` on ``setup.port``, its
own pty; the mock starts at the plan's q0) and one ``main --law controller --setpoint-clock
robot --log SEG.csv`` (targets/kinova_gen3/gen3_hold.c) per segment, each from the state the
previous one left (the mock keeps running between them):

* hold: the pd controller with ``--param kp=0 --param kd=0`` and the set-point at the current q
  (``--target q``): τ = RNE(q, q̇, 0), gravity compensation and Coriolis;
* move: ``--target q_goal --goal-tol TOL --stop-after-goal settle_s`` within ``duration_s +
  settle_s`` of robot time; the end event is the goal time of main's JSON line, else ``duration_s``;
* reach (and open_door: a reach towards the point the world chose beyond the door, as on mujoco): the
  Cartesian build (the binding's "reach" controller) with ``--pose=<12 numbers>`` (the sim main's set-point
  ramp from the end frame's pose, ``--pose-speed``/``--pose-angular-speed`` from the binding), the posture
  ``q_ns`` at the start q, ``--pose-tol TOL --stop-after-goal settle_s``;
  the end event, as on sim and mujoco, is the first logged time the end frame (the generated FPK of
  the logged q, :func:`exsce.compile`) is within ``goal_tol`` of the goal's position, else ``duration_s``.

The logs (t = the set-point clock, robot time; tau = the command before the robot interface
clamps it) are joined on one time base. The robot stopping itself (main's protective stop, exit
4, or an actuator's major fault, exit 5, e.g. over speed under a too aggressive gain) sets
``protective_stop`` and ends the run (the later segments are not run, a note says why); any
other non-zero exit, or a chain that died, sets ``failure`` ("robot lost: watchdog (exit 3)").
The mock simulates the job's world in MuJoCo (``exsce-hil up --world``: the mount, the floor plan,
objects and doors, exsce.hil.world_dynamics): the world's robot must be the embedded Gen3, alone or with a
parallel-jaw gripper. With the gripper the controllers drive the arm's 7 joints (the fingers held in their
model, :func:`exsce.codegen.kinova_gen3.controlled_model`) and the mock holds the fingers at the world's
opening (the generated gripper stage); the recording's joints are the world's driven coordinates, the
finger's column that held opening (no gripper command travels yet: grip segments are not run).
With ``world_physics = False`` it runs the generated ABA of the arm alone, under gravity along its
own -z (the mount not simulated).
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from exsce.bdd.run.cache import BuildInfo
from exsce.bdd.run.drivers.gen3_world import SegmentWorld, WorldLog
from exsce.bdd.run.drivers.project import built_target, controller_choice
from exsce.bdd.run.recording import DriverSetup, Recording, RunPlan, Segment
from exsce.errors import UsageError
from exsce.hil.session import HilSession, HilSessionError

TARGET = "kinova_gen3"
#: main's exit status -> what happened (targets/kinova_gen3/README.md)
EXIT_RESULTS = {2: "config", 3: "watchdog", 4: "velocity", 5: "fault", 6: "nonfinite", 7: "io", 9: "mode"}
#: the robot's own safety reactions: main's protective stop (a joint too fast) and an actuator's major fault
_VELOCITY_STOP, _FAULT_STOP = 4, 5
#: main's wall time per segment: at most this many times its robot time, plus a margin
_WALL_FACTOR = 4.0
_WALL_MARGIN_S = 30.0
#: after the chain died: time main gets to notice it (its watchdog: 500 ms) before it is stopped
_LOST_GRACE_S = 3.0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def build_gen3(setup: DriverSetup, controller_key: str) -> BuildInfo:
    """The cached Release build of the kinova_gen3 project of the binding's ``controller_key``
    (:func:`exsce.bdd.run.drivers.project.built_target`, as for the other targets)."""
    return built_target(setup, TARGET, controller_key)[0]


def _read_log(path: Path) -> tuple[list[str], np.ndarray, dict[str, np.ndarray]]:
    """(joint names, rows (N, 1 + 3n): t, q, qd, tau, the other columns by name: grip_*) of a --log CSV; a
    partial last line is dropped."""
    try:
        text = path.read_text()
    except OSError:
        return [], np.zeros((0, 0)), {}
    lines = text.split("\n")
    if not lines or not lines[0].startswith("t,"):
        return [], np.zeros((0, 0)), {}
    header = lines[0].split(",")
    joints = [h[2:] for h in header if h.startswith("q_")]
    n = len(joints)
    rows = []
    for line in lines[1:]:
        parts = line.split(",")
        if len(parts) != len(header):
            break  # the last line of a killed main
        rows.append([float(v) for v in parts])
    table = np.asarray(rows, dtype=float).reshape(len(rows), len(header))
    extra = {h: table[:, i] for i, h in enumerate(header) if i > 3 * n}
    return joints, table[:, : 1 + 3 * n], extra


def _result(path: Path) -> dict[str, Any] | None:
    """main's JSON line, or None."""
    try:
        lines = [x for x in path.read_text(errors="replace").splitlines() if x.startswith("{")]
        return json.loads(lines[-1]) if lines else None
    except (OSError, ValueError):
        return None


def _vec(values: tuple[float, ...] | list[float]) -> str:
    return ",".join(repr(float(v)) for v in values)


class Gen3Driver:
    """Runs a :class:`RunPlan` on the mock Gen3 through the HIL bridge (see the module docstring)."""

    target = TARGET
    capabilities = frozenset(
        {"hold", "move", "reach", "open_door", "grip", "pick", "contacts", "objects", "protective_stop"}
    )

    def __init__(self, setup: DriverSetup) -> None:
        self.setup = setup
        self._builds: dict[str, BuildInfo] = {}
        #: the running HIL chain (during run()), and every process id run() started (up, mock, bridge, mains)
        self.session: HilSession | None = None
        self.pids: list[int] = []
        self._main: subprocess.Popen | None = None
        self._timed_out = ""  # why the last segment's main was stopped by the driver, or ""
        #: main's wall-time limit per segment: wall_factor x its robot time + wall_margin_s
        self.wall_factor, self.wall_margin_s = _WALL_FACTOR, _WALL_MARGIN_S
        #: wall seconds: session start, then each segment's main (measured, for reports and tests)
        self.timings: dict[str, Any] = {}
        #: the mock simulates the job's world in MuJoCo (else the generated ABA of the arm alone)
        self.world_physics = True
        self._fpk: Any = None
        self._grip: tuple[float, float, float] | None = None  # the gripper command in force

    # -- build -----------------------------------------------------------------------------------
    def _controller_key(self, seg: Segment) -> str:
        return seg.controller if seg.controller in self.setup.controllers else "move"

    def _build(self, key: str) -> BuildInfo:
        if key not in self._builds:
            self._builds[key] = build_gen3(self.setup, key)
        return self._builds[key]

    # -- run -------------------------------------------------------------------------------------
    def run(self, plan: RunPlan, work_dir: Path) -> Recording:
        work_dir = Path(work_dir)
        work_dir.mkdir(parents=True, exist_ok=True)
        rec = Recording(
            t=np.zeros(0), q=np.zeros((0, len(plan.q0))), qd=np.zeros((0, len(plan.q0))),
            tau=np.zeros((0, len(plan.q0))), joints=(),
        )  # fmt: skip
        unknown = [s.kind for s in plan.segments if s.kind not in self.capabilities]
        if unknown:
            rec.failure = f"the kinova_gen3 target cannot run {unknown[0]!r}"
            return rec
        if abs(self.setup.step - 0.001) > 1e-12:
            rec.notes.append(f"kinova_gen3: the mock steps 1 ms per frame; step {self.setup.step} s is ignored")
        if plan.qd0 is not None and any(v != 0.0 for v in plan.qd0):
            rec.notes.append("kinova_gen3: the mock starts at rest; qd0 is ignored")
        n_arm = 7
        finger = tuple(plan.q0[n_arm:])  # the gripper's coordinate, held by the mock
        builds = {k: self._build(k) for k in {self._controller_key(s) for s in plan.segments}}
        first = next(iter(builds.values()), None)
        if first is not None:
            rec.build = {"key": first.key, "cached": all(b.cached for b in builds.values())}
        port = self.setup.port or _free_port()
        t_parts: list[np.ndarray] = []
        q_parts: list[np.ndarray] = []
        qd_parts: list[np.ndarray] = []
        tau_parts: list[np.ndarray] = []
        offset = 0.0
        q_now = list(plan.q0[:n_arm])
        self._grip = None
        world_log = WorldLog(work_dir / "world-log.csv") if self.world_physics else None
        worlds: list[SegmentWorld] = []
        grip_parts: list[dict[str, np.ndarray]] = []
        try:
            t0 = time.monotonic()
            extra: tuple[str, ...] = ()
            if world_log is not None:
                extra = ("--world", str(Path(self.setup.world_file).resolve()), "--world-log", str(world_log.path))
            self.session = HilSession(port, work_dir / "gen3-tty", plan.q0[:n_arm], work_dir, extra=extra)
            try:
                self.session.start()
            except HilSessionError as exc:
                rec.failure = f"the HIL chain did not start: {exc}"
                return rec
            finally:
                self.pids += self.session.pids()
            self.timings = {"session_start_s": time.monotonic() - t0, "segments_s": []}
            rec.events["run-start"] = 0.0
            for i, seg in enumerate(plan.segments):
                build = builds[self._controller_key(seg)]
                log = work_dir / f"segment-{i}.csv"
                rec.artifacts[f"log-{i}"] = log.name
                w0 = time.monotonic()
                code, res, lost = self._run_segment(build, seg, q_now, log, work_dir / f"segment-{i}")
                self.timings["segments_s"].append(time.monotonic() - w0)
                joints, rows, cols = _read_log(log)
                rec.events[seg.start_event] = offset
                n = len(joints)
                if rows.shape[0]:
                    rec.joints = tuple(joints)
                    t_parts.append(offset + rows[:, 0])
                    q_parts.append(rows[:, 1 : 1 + n])
                    qd_parts.append(rows[:, 1 + n : 1 + 2 * n])
                    tau_parts.append(rows[:, 1 + 2 * n : 1 + 3 * n])
                    grip_parts.append({k: v for k, v in cols.items() if k.startswith("grip_")})
                    if world_log is not None:
                        first_fid = int(res["first_frame_id"]) if res and "first_frame_id" in res else -1
                        worlds.append(world_log.segment(first_fid, rows[:, 0], offset))
                if res is not None:
                    rec.clamped += int(res.get("stats", {}).get("clamped_cycles", 0))
                if code != 0 or lost or self._timed_out:
                    self._fail(rec, i, code, res, lost)
                    break
                assert res is not None
                q_now = [float(v) for v in res["q_last"]]
                end = seg.duration_s
                if seg.kind == "move":
                    end = float(res["goal_time"]) if res.get("goal_reached") else seg.duration_s
                elif seg.kind in ("reach", "open_door") and rows.shape[0]:
                    end = self._reach_end(seg, rows[:, 0], rows[:, 1 : 1 + n])
                elif seg.kind == "grip" and seg.gripper is not None and "grip_q" in cols:
                    # the gripper stopped: at its goal (within 1 mm) or on an object it detected
                    done = (np.abs(cols["grip_q"] - seg.gripper[0]) <= 1e-3) | (cols.get("grip_detected", 0.0) > 0.5)
                    inside = np.flatnonzero(done)
                    end = float(rows[inside[0], 0]) if len(inside) else seg.duration_s
                rec.events[seg.end_event] = offset + end
                offset += float(res.get("setpoint_clock_s", rows[-1, 0] if rows.shape[0] else 0.0))
            if t_parts:
                rec.t = np.concatenate(t_parts)
                rec.q, rec.qd, rec.tau = (np.vstack(p) for p in (q_parts, qd_parts, tau_parts))
                rec.events["run-end"] = float(rec.t[-1])
                if finger:
                    self._add_gripper(rec, finger, grip_parts)
                if worlds:
                    bodies = list(worlds[0].poses)
                    rec.object_poses = {b: np.vstack([w.poses[b] for w in worlds]) for b in bodies}
                    rec.contacts = [c for w in worlds for c in w.contacts]
                    rec.objects = {k: np.concatenate([w.objects[k] for w in worlds]) for k in worlds[0].objects}
                    rec.artifacts["world-log"] = world_log.path.name if world_log is not None else ""
        finally:
            self.close()
        rec.notes.append(
            "kinova_gen3: chain ready in {:.2f} s; segments {} s wall".format(
                self.timings.get("session_start_s", math.nan),
                ", ".join(f"{s:.2f}" for s in self.timings.get("segments_s", [])),
            )
        )
        return rec

    def _add_gripper(self, rec: Recording, finger: tuple[float, ...], parts: list[dict[str, np.ndarray]]) -> None:
        """The gripper's coordinate as the recording's last joint (main's grip_q: the gripper channel's feedback;
        the world's opening before any came) and main's grip_* columns as ``rec.gripper``."""
        from exsce.bdd.run.drivers.project import world_robot
        from exsce.model.floating import driven_joints

        count = len(rec.t)
        names = ("grip_ref", "grip_q", "grip_force", "grip_detected")
        if parts and all(len(p) for p in parts) and sum(len(p.get("grip_q", ())) for p in parts) == count:
            rec.gripper = {k: np.concatenate([p[k] for p in parts]) for k in names if all(k in p for p in parts)}
        opening = np.full(count, float(finger[0]))
        if rec.gripper and "grip_q" in rec.gripper:
            q = rec.gripper["grip_q"]
            last = float(finger[0])
            for i in range(count):  # before the first feedback: the opening the mock started at, held
                last = float(q[i]) if np.isfinite(q[i]) else last
                opening[i] = last
        rec.q = np.hstack([rec.q, opening[:, None]])
        rec.qd = np.hstack([rec.qd, np.zeros((count, 1))])
        rec.tau = np.hstack([rec.tau, (rec.gripper or {}).get("grip_force", np.zeros(count))[:, None]])
        rec.joints = tuple(driven_joints(world_robot(Path(self.setup.world_file)).model))

    def _reach_end(self, seg: Segment, t: np.ndarray, q: np.ndarray) -> float:
        """The first time (s from the segment's start) the end frame is within ``goal_tol`` of the goal's position."""
        if self._fpk is None:
            import exsce
            from exsce.bdd.run.drivers.project import world_robot
            from exsce.codegen.kinova_gen3 import controlled_model

            robot = world_robot(Path(self.setup.world_file))
            model = controlled_model(robot.model, robot.world.robot_entry.gripper, robot.q0)  # the arm's 7 joints
            self._fpk = exsce.compile(model, solvers=("fpk",), end_frame=self.setup.end_frame)
        assert seg.pose_goal is not None
        _, frame = self._fpk.fpk(q)
        dist = np.linalg.norm(frame[:, :3, 3] - np.asarray(seg.pose_goal[9:12], dtype=float), axis=1)
        inside = np.flatnonzero(dist <= seg.goal_tol)
        return float(t[inside[0]]) if len(inside) else seg.duration_s

    def _fail(self, rec: Recording, i: int, code: int | None, res: dict[str, Any] | None, lost: str) -> None:
        result = str(res["result"]) if res else EXIT_RESULTS.get(code or 0, "killed")
        message = str(res.get("message", "")) if res else ""
        robot_stop = code == _VELOCITY_STOP or (code == _FAULT_STOP and "major fault" in message)
        if robot_stop and not lost:
            rec.protective_stop = True
            rec.notes.append(f"segment {i}: protective stop ({message}); the later segments were not run")
            return
        what = f"{result} (exit {code})" + (f": {message}" if message else "")
        if lost:
            rec.failure = f"robot lost: {what}; {lost}"
        elif self._timed_out:
            rec.failure = f"segment {i}: {self._timed_out} ({what})"
        else:
            rec.failure = f"segment {i}: main stopped: {what}"

    def _run_segment(
        self, build: BuildInfo, seg: Segment, q_now: list[float], log: Path, stem: Path
    ) -> tuple[int | None, dict[str, Any] | None, str]:
        """Run main for one segment: (exit status or None, its JSON line, why the chain was lost or "")."""
        assert self.session is not None
        step = 0.001
        argv = [str(build.path / "build" / "main"), "--config", str(build.path / "robot.conf")]
        argv += ["--transport", "slcan", "--device", str(self.session.pty_link), "--law", "controller"]
        argv += ["--setpoint-clock", "robot", "--period-ms", "1", "--log", str(log)]
        for name, values in seg.params.items():
            argv += ["--param", f"{name}={_vec(list(values))}"]
        if seg.kind == "hold":
            argv += ["--param", "kp=0", "--param", "kd=0", f"--target={_vec(q_now)}"]
            robot_s = seg.duration_s
        elif seg.kind in ("reach", "open_door", "grip"):
            if seg.pose_goal is None or len(seg.pose_goal) != 12:
                raise UsageError(f"a {seg.kind} segment needs pose_goal (12 numbers)")
            argv += [f"--pose={_vec(seg.pose_goal)}"]
            if seg.kind != "grip":  # a grip holds the pose for its whole time while the gripper moves
                argv += ["--pose-tol", repr(seg.goal_tol), "--stop-after-goal", repr(seg.settle_s)]
            choice = controller_choice(self.setup, self._controller_key(seg), list(q_now))
            if "q_ns" not in seg.params and choice.name == "cartesian-impedance":
                argv += ["--param", f"q_ns={_vec(q_now)}"]
            for opt, value in sorted(choice.runtime.items()):  # the set-point ramp (else main's defaults)
                argv += [f"--{opt}", repr(value)]
            robot_s = seg.duration_s + seg.settle_s
        else:
            if seg.q_goal is None:
                raise UsageError("a move segment needs q_goal")
            argv += [f"--target={_vec(seg.q_goal)}", "--goal-tol", repr(seg.goal_tol)]
            argv += ["--stop-after-goal", repr(seg.settle_s)]
            robot_s = seg.duration_s + seg.settle_s
        if seg.gripper is not None:
            self._grip = seg.gripper
        if self._grip is not None:  # the command in force, from the segment that gave it on
            argv += ["--gripper", _vec(self._grip)]
        argv += ["--cycles", str(max(1, round(robot_s / step)))]
        out_path, err_path = stem.with_suffix(".out"), stem.with_suffix(".err")
        with open(out_path, "w") as out, open(err_path, "w") as err:
            # in the caller's process group, like up (HilSession): a kill of the job's group reaches it
            self._main = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err)
        self.pids.append(self._main.pid)
        limit = self.wall_factor * robot_s + self.wall_margin_s
        deadline = time.monotonic() + limit
        lost, lost_at = "", 0.0
        self._timed_out = ""
        while self._main.poll() is None:
            if not lost:
                lost = self.session.lost()
                lost_at = time.monotonic()
            if lost and time.monotonic() - lost_at > _LOST_GRACE_S:
                break
            if time.monotonic() > deadline:
                self._timed_out = f"main did not finish within {limit:.3g} s of wall time; stopped"
                break
            time.sleep(0.02)
        code = self._stop_main()
        if not lost and code != 0:
            lost = self.session.lost()
        return code, _result(out_path), lost

    def _stop_main(self, timeout: float = 5.0) -> int | None:
        """Stop main if it still runs (SIGTERM: its orderly stop, then SIGKILL); its exit status (128+N by signal N)."""
        proc, self._main = self._main, None
        if proc is None:
            return None
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        rc = proc.returncode
        return 128 - rc if rc is not None and rc < 0 else rc

    def close(self) -> None:
        """Stop main and the HIL chain, if running (idempotent)."""
        self._stop_main()
        session, self.session = self.session, None
        if session is not None:
            session.stop()
