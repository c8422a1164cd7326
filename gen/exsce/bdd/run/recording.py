"""What a target driver is asked to run (:class:`RunPlan`) and what it recorded (:class:`Recording`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Protocol

import numpy as np

SegmentKind = Literal["hold", "move", "reach", "open_door", "grip"]


@dataclass(frozen=True)
class Segment:
    """One queued behaviour, run after the previous one from its end state.

    ``controller``: the key of the binding's ``controllers`` entry the segment runs (e.g. "move",
    "reach"). ``duration_s``: hold time, or the time limit of a move/reach (the end event is
    the goal time when reached, else the limit). ``q_goal`` (move), ``pose_goal`` (reach,
    12 numbers in the FPK convention: rotation column-major then position, in the robot's root
    frame) and ``params`` (controller parameters at run time, name -> values) as needed.
    ``settle_s``: time simulated after the end event (so "after E" windows have samples).
    ``gripper``: the gripper command from this segment on (opening m, speed m/s, force N; ``main --gripper``),
    None: the last one stays. A ``grip`` segment holds the end frame at ``pose_goal`` (the Cartesian build)
    while the gripper moves; its end event is the gripper's stop (the goal reached or an object detected).
    ``runtime``: main's options for this segment over the binding controller's (the pose ramp, ``pose-speed``:
    a Given ``has config`` sets them).
    """

    kind: SegmentKind
    controller: str
    duration_s: float
    start_event: str
    end_event: str
    q_goal: tuple[float, ...] | None = None
    pose_goal: tuple[float, ...] | None = None
    params: dict[str, tuple[float, ...]] = field(default_factory=dict)
    goal_tol: float = 1e-3
    settle_s: float = 0.5
    gripper: tuple[float, float, float] | None = None
    runtime: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class RunPlan:
    """The initial state and the segments of one scenario."""

    q0: tuple[float, ...]
    segments: tuple[Segment, ...]
    qd0: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Contact:
    """A robot–environment contact point at time ``t`` (MuJoCo's, or found geometrically)."""

    t: float
    robot_body: str
    world_body: str
    normal_force: float = float("nan")
    penetration: float = float("nan")
    world_geom: str = ""  # the geom touched (MuJoCo: a floor-plan wall is a geom of the static body "world")
    point: tuple[float, float, float] | None = None  # where (world), when the target says (MuJoCo)

    def touched(self) -> str:
        """What the robot touched, by name: the geom when the body is the static world, else the body."""
        return self.world_geom if self.world_geom and self.world_body == "world" else self.world_body


@dataclass
class Recording:
    """Signals of one run, on one time base (s since the start of the first segment).

    ``q``, ``qd``, ``tau`` are (N, n) in the model's joint order; ``tau`` the command the
    controller computed (before any clamping). ``events`` maps event names (IRIs/CURIEs of
    the behaviours' time constraints, and ``run-start``/``run-end``) to times. ``contacts`` is
    None when the target does not measure contacts; ``objects`` maps an object joint
    (``<instance>/<joint>``) to its positions (N,) when the target simulates objects.
    ``protective_stop``: the robot stopped itself (kinova_gen3). ``failure``: why the run ended
    early (a process died, a watchdog, divergence), else "". The joints are those whose coordinates the
    controllers drive (no mimic joint, no floating joint); ``base``: a floating base's world pose (N, 7:
    position, quaternion x y z w), None for a mounted robot. ``gripper``: the gripper's log columns
    (``grip_ref``, ``grip_q``, ``grip_force``, ``grip_detected``; (N,) each) when the robot has one;
    ``object_poses``: each free body's world pose (N, 7: position, quaternion x y z w) when the target
    simulates them (mujoco).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    joints: tuple[str, ...]
    events: dict[str, float] = field(default_factory=dict)
    contacts: list[Contact] | None = None
    objects: dict[str, np.ndarray] | None = None
    clamped: int = 0
    protective_stop: bool = False
    failure: str = ""
    artifacts: dict[str, str] = field(default_factory=dict)
    build: dict[str, object] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    base: np.ndarray | None = None
    gripper: dict[str, np.ndarray] | None = None
    object_poses: dict[str, np.ndarray] | None = None


@dataclass(frozen=True)
class DriverSetup:
    """What a driver needs to build its target: the world, the controllers, the cache.

    ``world_file``: the exsce-env world file (robot model, mount, q0, plan, objects; the mujoco
    target simulates it, the others use its robot). ``controllers``: the binding's
    ``controllers`` (key -> ``{"controller": name, **generation options}``, e.g.
    ``{"move": {"controller": "pd", "kp": 20}}``); a segment names its key. ``port``: a free
    127.0.0.1 port for this job (kinova_gen3). ``step``: the control period, s. ``end_frame``: the
    robot's end frame (the binding agent's, else the world's robot entry's; None: the model's default),
    the frame of the Cartesian controllers and of the reach goal.
    """

    world_file: Path
    controllers: Mapping[str, Mapping[str, object]]
    cache_dir: Path
    port: int = 0
    step: float = 0.001
    end_frame: str | None = None


class Driver(Protocol):
    """A target: sim, mujoco or kinova_gen3."""

    target: str
    #: the segment kinds it runs ("hold", "move", "reach", "open_door") and what it measures:
    #: "contacts" (environment contacts), "objects" (object joints), "protective_stop" (the robot's own stop)
    capabilities: frozenset[str]

    def run(self, plan: RunPlan, work_dir: Path) -> Recording:
        """Build (from the cache) and run every segment of ``plan``; stop every process it started."""
        ...

    def close(self) -> None:
        """Stop anything still running (idempotent)."""
        ...
