"""The sim target's driver: each segment of a plan is one run of the generated ``main`` (``targets/sim``).

Segments chain: a segment starts from the last logged state (q, qd) of the one before. q and qd are the
driven coordinates (:func:`exsce.model.floating.driven_joints`: a mimic joint follows its master, a floating
base is not driven); a floating base starts at the world's pose of it (:func:`exsce.model.base_pose.initial_state`,
at rest) and each segment from the last logged base pose and twist (``main --base-q0 --base-qd0``), recorded
as the recording's ``base``. Per kind:

* ``hold``: the segment's controller (the binding's pd "move" build) with ``--param kp=0 --param kd=0``
  and ``--setpoint q=<start q> qd=0``: τ = RNE(q, q̇, 0), gravity compensation, for ``duration_s``;
* ``move``: ``--target q_goal --goal-tol goal_tol --stop-after-goal settle_s`` for at most
  ``duration_s + settle_s``; the end event is the goal time (``main``'s ``goal_time``), else ``duration_s``;
* ``reach``: the Cartesian build with ``--setpoint pose=<12 numbers>`` (and the posture ``q_ns`` at the
  start q unless the segment gives it), ``--pose-tol goal_tol --stop-after-goal settle_s``, for at most
  ``duration_s + settle_s``; the set-point ramps from the start pose to the goal (``main``'s ``--pose-speed``,
  ``--pose-angular-speed``: the binding controller entry's ``pose_speed``, ``pose_angular_speed``, else
  main's defaults 0.15 m/s, 0.5 rad/s); the end event is the first time the end frame (FPK of the logged q,
  :func:`exsce.compile`) is within ``goal_tol`` m of the goal's position, else ``duration_s``.

A run that ``main`` calls unstable (exit 4: oscillating commands) is complete: it is recorded as
any other (with a note), for the predicates to judge; a divergence (exit 3), a rejected goal, a
killed or timed-out process end the run there with ``failure`` set (the samples so far are kept).
The recording's ``tau`` is the controller's command before clamping (``main --log-command``: the
``taucmd_*`` columns); ``clamped`` sums ``main``'s clamped joint commands. At a junction the earlier
segment's last row (a command never applied) is dropped, so the time base is strictly increasing.
Every process is waited for with a bound and killed on timeout (and by :meth:`SimDriver.close`).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exsce.bdd.run.cache import BuildInfo
from exsce.bdd.run.drivers.project import built_target, controller_choice, world_robot
from exsce.bdd.run.recording import Contact, DriverSetup, Recording, RunPlan, Segment
from exsce.errors import UsageError
from exsce.model.floating import driven_joints

#: exit statuses of main (targets/sim/README.md)
_STATUS = {1: "bad option or world", 2: "target or trajectory rejected", 3: "diverged", 4: "unstable"}
#: a floating base's log columns: its pose (position, quaternion x y z w), then its twist (base frame)
BASE_POSE = ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw")
BASE_TWIST = ("base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz")
#: the gripper's log columns (targets/sim/README.md, "Gripper")
GRIPPER_COLUMNS = ("grip_ref", "grip_q", "grip_force", "grip_detected")


def _nums(values: Any) -> str:
    return ",".join(repr(float(v) + 0.0) for v in values)


@dataclass
class SegmentRun:
    """What one run of ``main`` left: its log columns, JSON result, exit status and artefacts."""

    columns: dict[str, np.ndarray]
    result: dict[str, Any]
    status: int
    stderr: str
    log: Path
    contacts: list[Contact] = field(default_factory=list)


class SimDriver:
    """Runs a :class:`RunPlan` on the sim target (see the module doc)."""

    target = "sim"
    capabilities: frozenset[str] = frozenset({"hold", "move", "reach", "grip"})

    def __init__(self, setup: DriverSetup) -> None:
        self.setup = setup
        self.robot = world_robot(Path(setup.world_file))
        self.joints = driven_joints(self.robot.model)
        self._base: tuple[list[float], list[float]] | None = None  # a floating base's pose and twist now
        self._grip: tuple[float, float, float] | None = None  # the gripper command in force (None: main's)
        self._grip_ref: float | None = None  # the gripper's reference at the end of the last segment
        self._proc: subprocess.Popen[str] | None = None
        self._builds: dict[str, tuple[BuildInfo, Path]] = {}
        self._fpk: Any = None

    # -- builds ----------------------------------------------------------------------------------
    def build(self, key: str) -> tuple[BuildInfo, Path]:
        """The cached build of the binding's controller ``key`` (built once per driver)."""
        if key not in self._builds:
            self._builds[key] = built_target(self.setup, self.target, key)
        return self._builds[key]

    def controller_name(self, key: str) -> str:
        return controller_choice(self.setup, key, self.robot.q0).name

    # -- running ---------------------------------------------------------------------------------
    def _extra_args(self, index: int, work_dir: Path) -> list[str]:
        """Target-specific options of main (mujoco: the contact log)."""
        return []

    def _contacts(self, index: int, work_dir: Path, offset: float) -> list[Contact]:
        return []

    def _timeout(self, sim_time: float) -> float:
        return 60.0 + 20.0 * sim_time

    def _run_main(self, main: Path, args: list[str], sim_time: float, cwd: Path) -> tuple[int, str, str]:
        """Run main with a bounded wait; (status, stdout, stderr); killed on timeout. main stays in the caller's
        process group, so a runner that stops a job's group stops it too."""
        proc = subprocess.Popen(
            [str(main), *args],
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self._proc = proc
        try:
            out, err = proc.communicate(timeout=self._timeout(sim_time))
        except subprocess.TimeoutExpired:
            self._kill(proc)
            out, err = proc.communicate(timeout=10)
            return -9, out, f"timed out after {self._timeout(sim_time):.3g} s\n{err}"
        finally:
            self._proc = None
        return proc.returncode, out, err

    @staticmethod
    def _kill(proc: subprocess.Popen[str]) -> None:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()

    def _segment_args(self, seg: Segment, q: np.ndarray) -> tuple[str, list[str], float]:
        """(controller key, main options, simulated time) of one segment starting at ``q``."""
        params = [a for name, values in seg.params.items() for a in ("--param", f"{name}={_nums(values)}")]
        if seg.kind == "hold":
            args = ["--setpoint", f"q={_nums(q)}", "--setpoint", "qd=0"]
            if self.controller_name(seg.controller) == "pd":
                args += ["--param", "kp=0", "--param", "kd=0"]
            return seg.controller, args + params, seg.duration_s
        if seg.kind == "move":
            if seg.q_goal is None or len(seg.q_goal) != len(self.joints):
                raise UsageError(f"move segment {seg.start_event}: q_goal needs {len(self.joints)} values")
            sim_time = seg.duration_s + seg.settle_s
            args = [
                "--target",
                f"{_nums(seg.q_goal)}",
                "--goal-tol",
                f"{seg.goal_tol!r}",
                "--stop-after-goal",
                f"{seg.settle_s!r}",
            ]
            return seg.controller, args + params, sim_time
        if seg.kind in ("reach", "grip"):
            if seg.pose_goal is None or len(seg.pose_goal) != 12:
                raise UsageError(f"{seg.kind} segment {seg.start_event}: pose_goal needs 12 numbers")
            args = ["--setpoint", f"pose={_nums(seg.pose_goal)}"]
            if seg.kind == "reach":  # a grip holds the pose for its whole time while the gripper moves
                args += ["--pose-tol", f"{seg.goal_tol!r}", "--stop-after-goal", f"{seg.settle_s!r}"]
            choice = controller_choice(self.setup, seg.controller, self.robot.q0)
            if "q_ns" not in seg.params and choice.name == "cartesian-impedance":
                args += ["--param", f"q_ns={_nums(q)}"]
            # the set-point ramp: the segment's (a Given has config), the binding's, else main's defaults
            for opt, value in sorted({**choice.runtime, **seg.runtime}.items()):
                args += [f"--{opt}", repr(value)]
            return seg.controller, args + params, seg.duration_s + seg.settle_s
        raise UsageError(f"the {self.target} target cannot run {seg.kind!r} segments")

    def run_segment(self, index: int, seg: Segment, q: np.ndarray, qd: np.ndarray, work_dir: Path) -> SegmentRun:
        """One run of main for ``seg`` from (q, qd); its log is ``work_dir/seg<index>-<kind>.csv``."""
        key, args, sim_time = self._segment_args(seg, q)
        _, main = self.build(key)
        log = work_dir / f"seg{index:02d}-{seg.kind}.csv"
        cmd = [
            "--duration",
            f"{sim_time!r}",
            "--step",
            f"{self.setup.step!r}",
            "--q0",
            f"{_nums(q)}",
            "--qd0",
            f"{_nums(qd)}",
            "--log",
            f"{log}",
            "--log-command",
            "-q",
            *self._base_args(),
            *self._gripper_args(seg),
            *self._extra_args(index, work_dir),
            *args,
        ]
        status, out, err = self._run_main(main, cmd, sim_time, work_dir)
        result: dict[str, Any] = {}
        lines = out.strip().splitlines()
        if lines:
            try:
                result = json.loads(lines[-1])
            except json.JSONDecodeError:
                result = {}
        return SegmentRun(_read_log(log), result, status, err, log)

    def _base_args(self) -> list[str]:
        """A floating base's state at the segment's start (``main --base-q0 --base-qd0``; none without)."""
        if self._base is None:
            return []
        pose, twist = self._base
        return ["--base-q0", _nums(pose), "--base-qd0", _nums(twist)]

    def _gripper_args(self, seg: Segment) -> list[str]:
        """The gripper command from this segment on (``main --gripper``): the segment's, else the one in force."""
        if seg.gripper is not None:
            self._grip = seg.gripper
        if self._grip is None:
            return []
        ref0 = [] if self._grip_ref is None else ["--gripper-ref0", repr(self._grip_ref)]
        return ["--gripper", _nums(self._grip), *ref0]

    def run(self, plan: RunPlan, work_dir: Path) -> Recording:
        """Run every segment in turn (see the module doc); stops at the first failing one."""
        work_dir = Path(work_dir)
        work_dir.mkdir(parents=True, exist_ok=True)
        self._grip = None
        self._grip_ref = None
        base0 = self.robot.base0
        self._base = None if base0 is None else (list(base0), [0.0] * 6)
        n = len(self.joints)
        q = np.asarray(plan.q0, dtype=float)
        qd = np.zeros(n) if plan.qd0 is None else np.asarray(plan.qd0, dtype=float)
        if q.shape != (n,) or qd.shape != (n,):
            raise UsageError(f"run plan: q0 and qd0 need {n} values (joints {', '.join(self.joints)})")
        # build everything first: a build error is a clear error before anything runs
        for seg in plan.segments:
            if seg.kind not in self.capabilities:
                raise UsageError(f"the {self.target} target cannot run {seg.kind!r} segments")
            self.build(seg.controller)
        parts: list[dict[str, np.ndarray]] = []

        def add(cols: dict[str, np.ndarray], offset: float) -> None:
            # at a junction the earlier segment's last row (a command never applied) goes
            if parts and len(parts[-1]["t"]) > 1:
                parts[-1] = {k: v[:-1] for k, v in parts[-1].items()}
            parts.append({**cols, "t": cols["t"] + offset})

        events: dict[str, float] = {"run-start": 0.0}
        contacts: list[Contact] = []
        artifacts: dict[str, str] = {}
        notes: list[str] = []
        clamped, offset, failure = 0, 0.0, ""
        for i, seg in enumerate(plan.segments):
            run = self.run_segment(i, seg, q, qd, work_dir)
            artifacts[f"seg{i:02d}-{seg.kind}-log"] = os.path.relpath(run.log, work_dir)
            contacts += self._contacts(i, work_dir, offset)
            self._add_contact_artifact(i, seg, work_dir, artifacts)
            cols = run.columns
            clamped += int(run.result.get("clamped", 0) or 0)
            events[seg.start_event] = offset
            rows = len(cols.get("t", ()))
            if run.status == 4 and rows:  # unstable: a complete run, judged by its signals
                notes.append(f"segment {i} ({seg.kind}): {' '.join(run.stderr.strip().splitlines()[-1:])}")
            elif run.status != 0 or rows == 0:
                why = _STATUS.get(run.status, f"status {run.status}")
                tail = " ".join(run.stderr.strip().splitlines()[-3:])
                failure = f"segment {i} ({seg.kind}): main exited with {why}: {tail}".strip()
                if rows:
                    add(cols, offset)
                break
            end = self._end_time(seg, run, cols)
            events[seg.end_event] = offset + end
            if seg.kind == "move" and not run.result.get("goal_reached"):
                notes.append(
                    f"segment {i} (move): goal not reached within {seg.duration_s} s "
                    f"(|q - goal| = {run.result.get('goal_error')})"
                )
            add(cols, offset)
            self._after_segment(cols)
            if "grip_ref" in cols:  # the next segment's gripper goes on from this reference (a squeeze carries over)
                self._grip_ref = float(cols["grip_ref"][-1])
            q = np.array([cols[f"q_{j}"][-1] for j in self.joints])
            qd = np.array([cols[f"qd_{j}"][-1] for j in self.joints])
            if self._base is not None:
                self._base = ([float(cols[c][-1]) for c in BASE_POSE], [float(cols[c][-1]) for c in BASE_TWIST])
            offset += float(cols["t"][-1])
        merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if parts else {}
        t = merged.get("t", np.zeros(0))
        events["run-end"] = float(t[-1]) if len(t) else 0.0

        def block(prefix: str) -> np.ndarray:
            if not merged:
                return np.zeros((0, n))
            return np.column_stack([merged[f"{prefix}{j}"] for j in self.joints])

        tau_prefix = "taucmd_" if merged and f"taucmd_{self.joints[0]}" in merged else "tau_"
        objects = self._objects(merged)
        first = plan.segments[0].controller if plan.segments else None
        build: dict[str, object] = {}
        if first is not None:
            info = self.build(first)[0]
            build = {"key": info.key, "cached": all(b[0].cached for b in self._builds.values())}
            build["keys"] = {k: b[0].key for k, b in sorted(self._builds.items())}
        base = None
        if self._base is not None:
            base = np.column_stack([merged[c] for c in BASE_POSE]) if merged else np.zeros((0, 7))
        gripper = {c: merged[c] for c in GRIPPER_COLUMNS if c in merged} or None
        return Recording(
            t=t,
            q=block("q_"),
            qd=block("qd_"),
            tau=block(tau_prefix),
            joints=self.joints,
            base=base,
            gripper=gripper,
            object_poses=self._object_poses(merged),
            events=events,
            contacts=self._contact_list(contacts),
            objects=objects,
            clamped=clamped,
            failure=failure,
            artifacts=artifacts,
            build=build,
            notes=notes,
        )

    # -- per-target pieces (mujoco overrides) ------------------------------------------------------
    def _add_contact_artifact(self, index: int, seg: Segment, work_dir: Path, artifacts: dict[str, str]) -> None:
        return None

    def _after_segment(self, cols: dict[str, np.ndarray]) -> None:
        """Called with a completed segment's log columns (mujoco: keeps the objects' end state)."""
        return None

    def _contact_list(self, contacts: list[Contact]) -> list[Contact] | None:
        return None

    def _objects(self, merged: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
        return None

    def _object_poses(self, merged: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
        return None

    def _end_time(self, seg: Segment, run: SegmentRun, cols: dict[str, np.ndarray]) -> float:
        """The end event of a segment, s from its start."""
        if seg.kind == "move":
            gt = run.result.get("goal_time")
            return float(gt) if run.result.get("goal_reached") and gt is not None else seg.duration_s
        if seg.kind == "grip" and seg.gripper is not None and "grip_q" in cols:
            # the gripper stopped: at its goal (within 1 mm) or on an object it detected
            done = (np.abs(cols["grip_q"] - seg.gripper[0]) <= 1e-3) | (cols.get("grip_detected", 0.0) > 0.5)
            inside = np.flatnonzero(done)
            return float(cols["t"][inside[0]]) if len(inside) else seg.duration_s
        if seg.kind in ("reach", "open_door") and seg.pose_goal is not None:
            q = np.column_stack([cols[f"q_{j}"] for j in self.joints])
            _, frame = self.fpk().fpk(q)
            dist = np.linalg.norm(frame[:, :3, 3] - np.asarray(seg.pose_goal[9:12], dtype=float), axis=1)
            inside = np.flatnonzero(dist <= seg.goal_tol)
            return float(cols["t"][inside[0]]) if len(inside) else seg.duration_s
        return seg.duration_s

    def fpk(self) -> Any:
        """The generated FPK of the robot (:func:`exsce.compile`, cached)."""
        if self._fpk is None:
            import exsce

            self._fpk = exsce.compile(self.robot.model, solvers=("fpk",), end_frame=self.setup.end_frame)
        return self._fpk

    def close(self) -> None:
        """Kill a main still running (idempotent)."""
        proc = self._proc
        if proc is not None:
            self._kill(proc)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=10)
            self._proc = None


def _read_log(path: Path) -> dict[str, np.ndarray]:
    """The columns of a main log by header name (empty when there is no log or no row)."""
    try:
        with path.open() as f:
            header = f.readline().strip().split(",")
            data = np.loadtxt(f, delimiter=",", ndmin=2)
    except (OSError, ValueError):
        return {}
    if data.size == 0 or data.shape[1] != len(header):
        return {}
    return {name: data[:, i].copy() for i, name in enumerate(header)}
