"""The scenario world: the hooks the generated behave steps call, one object per scenario.

``open_world(job)`` loads and checks the binding and its world (nothing is built or started).
Step semantics (``docs/scenarios.md``): Given predicates are evaluated on the initial state (q0 and the
world's poses); Given "is at configuration" sets q0. When behaviours are queued as
:class:`~exsce.bdd.run.recording.Segment` s; the target runs them all at the first Then step (or in
:meth:`ScenarioWorld.finish`), through :func:`exsce.bdd.run.drivers.open_driver`. Then predicates are
evaluated over the :class:`~exsce.bdd.run.recording.Recording` in the window of their time constraint
(:mod:`exsce.bdd.run.predicates`). Every hook call appends a ClauseResult to the scenario record.

The runner may call :meth:`ScenarioWorld.begin_step` with behave's step type ("given", "when", "then")
before each step; without it a predicate before any behaviour is a Given, after one a Then.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import re
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from exsce.bdd.run import configs as C
from exsce.bdd.run import margins as M
from exsce.bdd.run import predicates as P
from exsce.bdd.run.binding import Binding, ObjectBinding, load_resolved
from exsce.bdd.run.configs import RAMP_DEFAULTS
from exsce.bdd.run.drivers.project import robot_refusal
from exsce.bdd.run.evidence import MAX_SAMPLES, SIGNALS_FILE, decimation, full_rate_names, write_signals
from exsce.bdd.run.geometry import Prism, feature_prisms, object_prisms, wall_prisms
from exsce.bdd.run.jobs import Job
from exsce.bdd.run.predicates import ClauseFailed, Outcome, Window
from exsce.bdd.run.recording import Recording, RunPlan, Segment
from exsce.bdd.steps import AnyOf, Point, Quantity, UndefinedPredicate
from exsce.model.base_pose import initial_state
from exsce.model.floating import driven_joints

__all__ = ["ClauseFailed", "ScenarioWorld", "open_world"]

#: The signals no clause names are decimated to at most this many samples (:mod:`exsce.bdd.run.evidence`).
MAX_SIGNAL_SAMPLES = MAX_SAMPLES
#: The wall-distance signal is computed on at most this many samples (then interpolated).
MAX_WALL_SAMPLES = 400
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "s": 1.0, "ms": 0.001, "rad": 1.0, "deg": math.pi / 180}
#: The share of the gripper's speed limit the pick and place behaviours command (the finger's PD tracks its
#: reference with a small overshoot: at the full limit it would pass it, which moves safely reports).
GRIP_SPEED_SHARE = 0.9
_NO_GRIPPER = "no gripper in the model: the robot cannot hold, pick or place objects"
UNDEFINED_HOOKS: dict[str, str] = {}
#: Free-text predicates the world evaluates: the published pick-and-place template's
#: ``"{robot}" does not collide with "{ws1}" and "{ws2}"`` is *does not collide with* each workspace.
_NO_COLLIDE_TEXT = re.compile(r'"\{(\w+)\}" does not collide with ("\{\w+\}"(?: and "\{\w+\}")*)')


def open_world(job: Job, driver: Any = None) -> ScenarioWorld:
    """The world of one scenario job (binding and world loaded and checked; nothing started).

    ``driver``: a :class:`~exsce.bdd.run.recording.Driver` to use instead of ``open_driver(job.target)``.
    """
    return ScenarioWorld(job, driver)


def _name(v: Any) -> str:
    if isinstance(v, tuple):
        return _name(v[0]) if len(v) == 1 else "[" + ", ".join(_name(x) for x in v) + "]"
    return str(getattr(v, "curie", None) or v)


def _local(v: Any) -> str:
    s = _name(v)
    for sep in ("#", "/", ":"):
        s = s.rsplit(sep, 1)[-1]
    return s


class AgentNotInWorld(UndefinedPredicate):
    """A step names an agent the binding binds to null (not in this world): the scenario is undefined with this
    reason whatever its other clauses measured (a row for another robot; its Givens describe another world)."""


def _quantity(v: Any, unit: str, what: str) -> float:
    """A Quantity (or number) in SI units; a wrong unit is undefined."""
    if isinstance(v, Quantity):
        factor = _UNITS.get(v.unit)
        si = {"m": "m", "cm": "m", "mm": "m", "s": "s", "ms": "s", "rad": "rad", "deg": "rad"}.get(v.unit)
        if factor is None or si != unit:
            raise UndefinedPredicate(f"{what}: unit '{v.unit}' is not a unit of {unit}")
        return v.value * factor
    if isinstance(v, (int, float)):
        return float(v)
    raise UndefinedPredicate(f"{what}: '{v}' is not a quantity in {unit}")


class ScenarioWorld:
    """Hooks for one scenario (see the module docstring)."""

    def __init__(self, job: Job, driver: Any = None) -> None:
        self.job = job
        self.binding: Binding
        self.binding, self.world = load_resolved(job.binding, job.world)
        self.robot = self.world.robot
        # the driven coordinates (no floating base, no mimic joint) and a floating base's initial coordinates
        q0, self.base0 = initial_state(self.robot, self.world.robot_mount, self.world.robot_q0)
        self.q0: tuple[float, ...] = tuple(q0)
        self.phase: str | None = None
        self.segments: list[Segment] = []
        self.segment_targets: list[np.ndarray | None] = []  # world point per segment (ee_dist)
        self.event_names: dict[str, str] = {}  # event name (IRI) -> CURIE for the record
        self.clauses: list[dict[str, Any]] = []
        self.notes: list[str] = []
        self.recording: Recording | None = None
        self.run_error = ""
        self.ran = False
        self.unrun_behaviour = ""  # "hook: reason" of a When that could not be queued (its Thens are undefined)
        self._driver: Any = driver
        self._kin: P.Kinematics | None = None
        self._walls: list[Prism] | None = None
        self._solids: list[Prism] | None = None
        self._ee_cache: np.ndarray | None = None
        self._contacts: tuple[list[Any], str] | None = None
        self._plan_q: tuple[float, ...] | None = self.q0  # joint configuration at the next segment's start
        self._plan_rot: np.ndarray | None = None  # end-frame orientation (root) at the next segment's start
        self._closed = False
        self._record_cache: dict[str, Any] | None = None
        self._wall_signal: tuple[np.ndarray, np.ndarray] | None = None
        self.n_auto = 0
        self._pushed: list[tuple[str, str, str, float]] = []  # open_door: (door, start event, end event, settle)
        self._carried: tuple[Any, Any] | None = None  # (object, its grasp) between a pick and its place
        self._grasped: set[str] = set()  # the instances a pick grasps: their contacts with the pads are intended
        self._given_object: Any = None  # the object the last Given "is located at" names (a bare event's)
        self.config_values: dict[str, float] = {}  # run-time parameter -> value (a Given has config set it)
        self._milestones: dict[str, str] = {}  # pick/place milestone -> the event the first behaviour emits there

    # --- lifecycle -------------------------------------------------------------------------------

    def begin_step(self, step_type: str) -> None:
        """Tell the world which section the next step belongs to ("given", "when" or "then")."""
        self.phase = step_type.lower()

    def finish(self) -> dict[str, Any]:
        """Run what is still queued, stop every process, return the ScenarioRecord (idempotent)."""
        if not self.ran and self.segments:
            self._run()
        self.close()
        if self._record_cache is None:
            self._record_cache = self._record()
        return self._record_cache

    def close(self) -> None:
        """Stop anything still running (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._driver is not None:
            try:
                self._driver.close()
            except Exception as exc:  # closing must not raise
                self.notes.append(f"closing the {self.job.target} driver: {exc}")

    # --- helpers ---------------------------------------------------------------------------------

    @property
    def end_frame(self) -> str | None:
        """The robot's end frame: the binding agent's ``end_frame``, else the world's robot entry's (None: default)."""
        agent = next((a.end_frame for a in self.binding.agents.values() if a.end_frame), None)
        return agent or self.world.robot_end_frame

    @property
    def kin(self) -> P.Kinematics:
        if self._kin is None:
            mount = self.world.robot_mount
            self._kin = P.Kinematics(self.robot, mount, self.job.cache_dir, self.end_frame, self.base0)
        return self._kin

    @property
    def walls(self) -> list[Prism]:
        if self._walls is None:
            self._walls = wall_prisms(self.world.geometry)
        return self._walls

    @property
    def solids(self) -> list[Prism]:
        if self._solids is None:
            self._solids = self.walls + feature_prisms(self.world.geometry) + object_prisms(self.world)
        return self._solids

    @property
    def driver(self) -> Any:
        if self._driver is None:
            from exsce.bdd.run.drivers import open_driver
            from exsce.bdd.run.recording import DriverSetup

            setup = DriverSetup(
                world_file=self.binding.world_file,
                controllers=self.binding.controllers,
                cache_dir=Path(self.job.cache_dir),
                port=self.job.port,
                end_frame=self.end_frame,
            )
            self._driver = open_driver(self.job.target, setup)
        return self._driver

    def _is_given(self) -> bool:
        if self.phase is not None:
            return self.phase == "given"
        return not self.segments and not self.ran

    def _agent(self, agn: Any) -> None:
        if isinstance(agn, AnyOf):
            raise UndefinedPredicate("'any of' agents are not supported: bind one agent")
        if isinstance(agn, tuple) and len(agn) != 1:
            raise AgentNotInWorld(
                f"a world holds one robot: {len(agn)} agents act together here ({_name(agn)}), world "
                f"{self.world.name} holds {self.world.robot.name}"
            )
        if self.binding.find("agents", agn) is None:
            if (key := self.binding.absent_agent(agn)) is not None:
                raise AgentNotInWorld(
                    f"agent {_name(agn)} is not in world {self.world.name}: {self.binding.file.name} binds "
                    f"{key} to null (the world holds one robot, {self.world.robot.name})"
                )
            raise UndefinedPredicate(f"agent {_name(agn)} is not bound in {self.binding.file.name}")

    def _object(self, obj: Any) -> ObjectBinding:
        if isinstance(obj, AnyOf):
            raise UndefinedPredicate("'any of' objects are not supported: bind one object per variation")
        if isinstance(obj, tuple) and len(obj) != 1:
            raise UndefinedPredicate(f"a set of {len(obj)} objects ({_name(obj)}): a behaviour takes one object")
        o = self.binding.find("objects", obj)
        if o is None:
            raise UndefinedPredicate(f"object {_name(obj)} is not bound in {self.binding.file.name}")
        return o

    def _point(self, obj: Any) -> tuple[np.ndarray, str]:
        """World position of an object's reach point, or of a Point argument."""
        if isinstance(obj, Point):
            scale = _UNITS.get(obj.unit)
            if scale is None or obj.unit not in ("m", "cm", "mm") or len(obj.coords) != 3:
                raise UndefinedPredicate(f"point {obj.coords} {obj.unit}: need (x, y, z) in m, cm or mm")
            p = np.array(obj.coords) * scale
            frame = _local(obj.frame)
            if self.binding.find("agents", obj.frame) is not None or frame == "robot":
                pose = self.world.robot_mount
            elif frame == "world":
                pose = np.eye(4)
            else:
                from exsce.env.world.world import frame_pose

                pose = frame_pose(self.world.geometry, frame)
                if pose is None:
                    raise UndefinedPredicate(f"unknown frame {_name(obj.frame)} of point {obj.coords}")
            return (pose @ np.append(p, 1.0))[:3], f"({', '.join(f'{c:g}' for c in obj.coords)}) {obj.unit}"
        reach = self._object(obj).reach_point()
        if reach is None:
            raise UndefinedPredicate(f"object {_name(obj)} has no position in {self.binding.file.name}")
        return reach, _name(obj)

    def _configuration(self, cfg: Any) -> tuple[float, ...]:
        q = self.binding.find("configurations", cfg)
        if q is None:
            raise UndefinedPredicate(f"configuration {_name(cfg)} is not bound in {self.binding.file.name}")
        return tuple(q)

    def _clause(self, hook: str, fn: Callable[[], Outcome | None]) -> None:
        """Run a check, append its ClauseResult (``"given": true`` for a Given's), re-raise failures and undefined
        outcomes."""
        given = {"given": True} if self._is_given() else {}
        try:
            out = fn()
        except ClauseFailed as exc:
            self.clauses.append(
                {
                    "hook": hook,
                    "status": "failed",
                    "message": exc.message,
                    "measured": exc.measured,
                    "bound": exc.bound,
                    "signals": exc.signals,
                    "window": list(exc.window) if exc.window else None,
                    **exc.margin.fields(),
                    **given,
                }
            )
            raise
        except UndefinedPredicate as exc:
            self.clauses.append(
                {
                    "hook": hook,
                    "status": "undefined",
                    "message": str(exc),
                    "measured": None,
                    "bound": None,
                    "signals": [],
                    "window": None,
                    **({"decides": True} if isinstance(exc, AgentNotInWorld) else {}),
                    **given,
                }
            )
            raise
        o = out or Outcome("")
        self.clauses.append(
            {
                "hook": hook,
                "status": "passed",
                "message": o.message,
                "measured": o.measured,
                "bound": o.bound,
                "signals": o.signals,
                "window": list(o.window) if o.window else None,
                **(o.margin.fields() if o.margin is not None else {}),
                **given,
            }
        )

    # --- the run ---------------------------------------------------------------------------------

    def _initial(self) -> Recording:
        """The initial state as a one-sample recording (t = 0)."""
        n = len(self.q0)
        objects = {
            f"{i.name}/{j.name}": np.array([v])
            for i in self.world.instances
            for j, v in zip(i.object.model.movable_joints(), i.q0, strict=True)
        }
        return Recording(
            np.zeros(1),
            np.array([self.q0]),
            np.zeros((1, n)),
            np.zeros((1, n)),
            driven_joints(self.robot),
            {},
            None,
            objects,
            base=None if self.base0 is None else np.array([self.base0]),
        )

    def _run(self) -> None:
        self.ran = True
        plan = RunPlan(self.q0, tuple(self.segments))
        work = Path(self.job.work_dir)
        work.mkdir(parents=True, exist_ok=True)
        t0 = time.monotonic()
        try:
            self.recording = self.driver.run(plan, work)
            self._alias_events(self.recording)
        except Exception as exc:  # the target refused or broke (a build, a world it cannot load): the job's error
            self.run_error = f"{type(exc).__name__}: {exc}".strip()
            self.notes.append(f"the {self.job.target} run did not complete: {self.run_error}")
        finally:
            self.notes.append(f"run on {self.job.target}: {time.monotonic() - t0:.2f} s wall clock")
            self.close()

    def _alias_events(self, rec: Recording) -> None:
        """Put the story's events the binding's ``events`` names at the behaviours' milestones."""
        events = dict(rec.events)
        for iri, milestone in sorted(self.binding.events.items()):
            src = self._milestones.get(milestone)
            if src is not None and src in events:
                events[iri] = events[src]
                self.event_names.setdefault(iri, self.binding.names.get(iri, iri))
                self.notes.append(
                    f"event {self.event_names[iri]} at the {milestone} milestone: t = {events[src]:.3f} s"
                )
        rec.events = events

    def _ensure_run(self) -> Recording:
        if self.unrun_behaviour:
            raise UndefinedPredicate(f"a behaviour of this scenario could not run ({self.unrun_behaviour})")
        if not self.ran:
            if not self.segments:
                self.ran = True
                self.recording = self._initial()
                self.notes.append("no behaviour was queued: Then steps are evaluated on the initial state")
            else:
                self._run()
        if self.recording is None:  # not the robot's failure: the clause is not evaluated, the job is an error
            raise UndefinedPredicate(f"not evaluated: the {self.job.target} run did not complete ({self.run_error})")
        return self.recording

    def _data(self) -> tuple[Recording, bool]:
        if self._is_given():
            return self._initial(), True
        return self._ensure_run(), False

    def _ee(self, rec: Recording, given: bool) -> np.ndarray:
        if given:
            return self.kin.ee_world(rec.q, rec.base)
        if self._ee_cache is None:
            self._ee_cache = self.kin.ee_world(rec.q, rec.base)
        return self._ee_cache

    @staticmethod
    def _window(
        rec: Recording, suffix: str, kw: dict[str, Any], invariant: bool = False, given: bool = False
    ) -> Window:
        if given:  # the initial state: one sample, whatever the time constraint
            return Window(0, 0, 0.0, 0.0, "all", "in the initial state")
        try:
            return P.select_window(
                rec.t, rec.events, suffix, kw.get("after"), kw.get("before"), kw.get("horizon"), invariant
            )
        except UndefinedPredicate as exc:
            # a run that ended early (lost robot, protective stop) emitted no later events: that is its failure
            why = rec.failure or ("the robot stopped itself (protective stop)" if rec.protective_stop else "")
            if why:
                raise ClauseFailed(f"the run ended early ({why}), so {exc}", why, "a complete run") from None
            raise

    # --- scene Givens ----------------------------------------------------------------------------

    def _scene(self, hook: str, table_name: str, what: str, table: Any) -> None:
        def check() -> Outcome:
            names = [str(row[0]).strip() for row in (table or []) if row]
            absent = [n for n in names if table_name == "agents" and self.binding.absent_agent(n) is not None]
            for n in names:
                if n in absent:
                    continue  # the scene names it, this world does not hold it (bound to null)
                if self.binding.find(table_name, n) is None and self.binding.kind_of(n) != table_name:
                    raise UndefinedPredicate(f"{what} {n} is not bound in {self.binding.file.name}")
            note = f" ({len(absent)} not in world {self.world.name}: {', '.join(absent)})" if absent else ""
            return Outcome(f"{len(names) - len(absent)} {what}s bound{note}")

        self._clause(hook, check)

    def scene_objects(self, suffix: str = "none", table: Any = None, **_: Any) -> None:
        self._scene("scene_objects", "objects", "object", table)

    def scene_workspaces(self, suffix: str = "none", table: Any = None, **_: Any) -> None:
        self._scene("scene_workspaces", "workspaces", "workspace", table)

    def scene_agents(self, suffix: str = "none", table: Any = None, **_: Any) -> None:
        self._scene("scene_agents", "agents", "agent", table)

    def scene_ready(self, suffix: str = "none", **_: Any) -> None:
        self._clause("scene_ready", lambda: Outcome(f"world {self.world.name} on {self.job.target}"))

    # --- behaviours (When) -----------------------------------------------------------------------

    def _events(self, hook: str, suffix: str, kw: dict[str, Any]) -> tuple[str, str]:
        if suffix == "none":
            self.n_auto += 1
            a, b = f"{hook}-{self.n_auto}-start", f"{hook}-{self.n_auto}-end"
            self.event_names.update({a: a, b: b})
            return a, b
        if suffix != "during":
            raise UndefinedPredicate(f"a behaviour's time constraint is 'from \"A\" until \"B\"', not '{suffix}'")
        start, end = kw["after"], kw["before"]
        self.event_names[start.iri] = start.curie
        self.event_names[end.iri] = end.curie
        return start.iri, end.iri

    def _queue(self, hook: str, kind: str, fn: Callable[[], tuple[Any, Any, str]]) -> None:
        """Queue the segment(s) ``fn`` plans: (segment or list, target point or list, description)."""

        def q() -> Outcome:
            if self.ran:
                raise UndefinedPredicate("a behaviour after a Then step: every behaviour must come before the Thens")
            caps = self.driver.capabilities
            try:
                if kind not in caps:
                    raise UndefinedPredicate(f"the {self.job.target} target cannot run '{kind}'")
                seg, target, text = fn()
                for one in seg if isinstance(seg, list) else [seg]:
                    why = robot_refusal(
                        self.robot, str(self.binding.controllers.get(one.controller, {}).get("controller"))
                    )
                    if why is not None:
                        raise UndefinedPredicate(f"'{kind}' cannot apply to this robot: {why}")
            except UndefinedPredicate as exc:
                # the Thens after it would judge a run without this behaviour: they are undefined too
                self.unrun_behaviour = f"{hook}: {exc}"
                raise
            segs = seg if isinstance(seg, list) else [seg]
            self.segments += segs
            self.segment_targets += target if isinstance(target, list) else [target]
            return Outcome(f"queued: {text}")

        self._clause(hook, q)

    def event(self, suffix: str = "none", event: Any = None, **_: Any) -> None:
        """A 2023-style When, a bare event: the behaviour the binding's ``when_events`` says it starts, of the
        scenario's object (the one its Givens locate) by the binding's one agent; unmapped: undefined."""
        behaviour = self.binding.find("when_events", event)
        if behaviour is None:
            self._clause(
                "event",
                lambda: _raise(
                    UndefinedPredicate(
                        f"a bare event ({_name(event)}) is not a behaviour the target can run (map it in the "
                        f"binding's when_events)"
                    )
                ),
            )
            return
        agents = [a for a in self.binding.agents.values()]
        obj = self._given_object
        if len(agents) != 1 or obj is None:
            why = "bind exactly one agent" if len(agents) != 1 else "no Given 'is located at' names its object"
            self._clause("event", lambda: _raise(UndefinedPredicate(f"{_name(event)} starts {behaviour}: {why}")))
            return
        agn = self.binding.expand(agents[0].key)
        getattr(self, behaviour)(agn=agn, obj=obj)

    def hold(self, suffix: str = "none", agn: Any = None, duration: Any = None, **kw: Any) -> None:
        def make() -> tuple[Segment, np.ndarray | None, str]:
            self._agent(agn)
            d = _quantity(duration, "s", "hold duration")
            if not d > 0:
                raise UndefinedPredicate(f"hold duration {d:g} s must be positive")
            a, b = self._events("hold", suffix, kw)
            seg = Segment("hold", "move", d, a, b, settle_s=0.0)  # the driver runs pd with kp = kd = 0
            return seg, None, f"hold for {d:g} s"

        self._queue("hold", "hold", make)

    def move_to(self, suffix: str = "none", agn: Any = None, cfg: Any = None, **kw: Any) -> None:
        def make() -> tuple[Segment, np.ndarray | None, str]:
            self._agent(agn)
            q = self._configuration(cfg)
            a, b = self._events("move_to", suffix, kw)
            tol = self.binding.tolerances
            seg = Segment(
                "move",
                "move",
                tol["goal_time"],
                a,
                b,
                q_goal=q,
                goal_tol=tol["configuration"] / 2,
                settle_s=tol["settle"],
            )
            self._plan_q, self._plan_rot = q, None
            target = self.kin.ee_world(np.array(q))[0]
            return seg, target, f"move to {_name(cfg)}"

        self._queue("move_to", "move", make)

    def _orientation(self) -> np.ndarray:
        if self._plan_rot is None:
            q = self._plan_q if self._plan_q is not None else self.q0
            self._plan_rot = self.kin.fpk_root(np.array(q))[1][0, :3, :3]
        return self._plan_rot

    def _reach_segment(
        self, p_world: np.ndarray, a: str, b: str, duration: float, settle: float, rot: np.ndarray | None = None
    ) -> Segment:
        rot = self._orientation() if rot is None else rot
        inv = np.linalg.inv(self.world.robot_mount)
        p_root = (inv @ np.append(p_world, 1.0))[:3]
        pose = tuple(float(v) for v in (*rot.ravel(order="F"), *p_root))
        tol = self.binding.tolerances
        self._plan_q = None
        runtime = {k: v for k, v in self.config_values.items() if k in RAMP_DEFAULTS}
        return Segment(
            "reach", "reach", duration, a, b, pose_goal=pose, goal_tol=tol["goal"], settle_s=settle, runtime=runtime
        )

    def reach(self, suffix: str = "none", agn: Any = None, obj: Any = None, **kw: Any) -> None:
        def make() -> tuple[Segment, np.ndarray | None, str]:
            self._agent(agn)
            p, text = self._point(obj)
            a, b = self._events("reach", suffix, kw)
            tol = self.binding.tolerances
            return self._reach_segment(p, a, b, tol["goal_time"], tol["settle"]), p, f"reach {text}"

        self._queue("reach", "reach", make)

    # --- pick and place (a gripper, free objects: docs/scenarios.md) ----------------------------------------------

    @functools.cached_property
    def pads(self) -> frozenset[str]:
        """The robot bodies a grasped object touches: a mounted gripper's moving bodies (none without one)."""
        from exsce.env.world.export_mjcf import pad_contact

        return frozenset(pad_contact(self.world))

    def _gripper(self) -> Any:
        g = getattr(self.world, "gripper", None)
        if g is None:
            raise UndefinedPredicate(_NO_GRIPPER + " (a world file's robot.tool mounts one)")
        return g

    def _free_instance(self, obj: Any) -> Any:
        o = self._object(obj)
        inst = next((i for i in self.world.instances if i.name == o.instance), None)
        if inst is None or not getattr(inst, "free", False):
            raise UndefinedPredicate(
                f'object {_name(obj)} is not bound to a free object of the world (bind it with "instance" to an '
                'object the world file places with "free": true)'
            )
        return inst

    def _grasp(self, obj: Any) -> Any:
        from exsce.bdd.run.grasp import NoGrasp, grasp_plan, gripper_reach

        g, inst = self._gripper(), self._free_instance(obj)
        mounted = self.world.robot_entry.mounted
        tool = set(mounted.names["body"].values())
        tcp = g.tcp or self.end_frame
        if tcp is None:
            raise UndefinedPredicate("the gripper has no TCP frame to grasp with")
        reach, gap = gripper_reach(self.robot, self.world.robot_geometry, self.pads, tool, tcp)
        try:
            clearance = self.binding.tolerances["clearance"]
            at = self._object(obj).grasp
            return grasp_plan(inst.name, inst.object.shapes, inst.pose, 2.0 * g.upper, clearance, reach, gap, at)
        except NoGrasp as exc:  # the robot cannot: the behaviour fails, with the sizes
            raise ClauseFailed(f"no grasp: {exc}", round(exc.measured, 6), round(exc.bound, 6)) from None
        except ValueError as exc:  # nothing to grasp by
            raise UndefinedPredicate(f"no grasp: {exc}") from None

    def _root_rot(self, world_pose: np.ndarray) -> np.ndarray:
        return np.asarray(self.world.robot_mount, dtype=float)[:3, :3].T @ world_pose[:3, :3]

    def _grip(self, a: str, b: str, pose_world: np.ndarray, opening: float, force: float) -> Segment:
        """Hold the TCP at ``pose_world`` while the gripper moves to ``opening`` with at most ``force``."""
        tol = self.binding.tolerances
        inv = np.linalg.inv(self.world.robot_mount)
        pose = tuple(float(v) for v in (*self._root_rot(pose_world).ravel(order="F"), *(inv @ pose_world[:, 3])[:3]))
        return Segment(
            "grip",
            "reach",
            tol["grip_time"],
            a,
            b,
            pose_goal=pose,
            settle_s=0.2,
            gripper=(opening, self._grip_speed(), force),
            runtime={k: v for k, v in self.config_values.items() if k in RAMP_DEFAULTS},
        )

    def _grip_speed(self) -> float:
        """The gripper's speed in pick and place: a config's ``grip-speed``, else 0.9 of its limit."""
        return self.config_values.get("grip-speed", GRIP_SPEED_SHARE * self._gripper().max_speed)

    def _pick_plan(self, obj: Any, a: str, b: str, tag: str) -> tuple[list[Segment], list[Any]]:
        """Pre-grasp above the object (gripper open), descend, close until the object stops the fingers, lift."""
        g, plan, tol = self._gripper(), self._grasp(obj), self.binding.tolerances
        e = [f"{tag}-{k}" for k in ("above", "at", "closed")]
        self.event_names.update({x: x for x in e})
        rot = self._root_rot(plan.grasp)
        t, s = tol["goal_time"], 0.2
        above = self._reach_segment(plan.pre_grasp[:3, 3], a, e[0], t, s, rot)
        above = replace(above, gripper=(g.open, self._grip_speed(), g.max_force))
        down = self._reach_segment(plan.grasp[:3, 3], e[0], e[1], t, s, rot)
        close = self._grip(e[1], e[2], plan.grasp, g.closed, self.config_values.get("grip-force", tol["grip_force"]))
        self._milestones.setdefault("pick-start", a)
        self._milestones.setdefault("grasped", e[2])
        self._milestones.setdefault("picked", b)
        lift = self._reach_segment(plan.pre_grasp[:3, 3], e[2], b, t, s, rot)
        self._carried = (obj, plan)
        self._grasped.add(self._free_instance(obj).name)
        return [above, down, close, lift], [plan.pre_grasp[:3, 3], plan.grasp[:3, 3], None, plan.pre_grasp[:3, 3]]

    def _place_plan(
        self, obj: Any, ws: Any, a: str, b: str, tag: str, slot: tuple[int, int] = (0, 1)
    ) -> tuple[list[Segment], list[Any]]:
        """Carry the object above the workspace's centre (``slot``: k of n places along the box's longer side,
        :func:`exsce.bdd.run.sorting.slot_offset`), lower it onto the workspace's floor, open, retreat."""
        from exsce.bdd.run.sorting import across_slots, slot_axis, slot_offset

        g, tol = self._gripper(), self.binding.tolerances
        w = self.binding.find("workspaces", ws)
        if w is None:
            raise UndefinedPredicate(f"workspace {_name(ws)} is not bound in {self.binding.file.name}")
        carried = getattr(self, "_carried", None)
        if carried is None or carried[0] != obj:
            raise UndefinedPredicate(f"'places' needs {_name(obj)} picked before it (a 'picks' behaviour)")
        plan = carried[1]
        lo, hi = np.asarray(w.lo, dtype=float), np.asarray(w.hi, dtype=float)
        pose = np.eye(4) if w.world_pose is None else np.asarray(w.world_pose, dtype=float)
        centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]) + slot_offset(w.lo, w.hi, slot)
        floor = (pose @ np.append(centre, 1.0))[:3]  # its floor's centre (or the slot's)
        drop = plan.grasp[2, 3] - plan.bottom  # the grasp's height above the object's bottom
        target = plan.grasp.copy()
        target[:3, 3] = floor + np.array([0.0, 0.0, drop + 0.005])
        if slot[1] > 1:  # several objects side by side: the fingers close across the slots' axis
            target[:3, :3] = across_slots(target[:3, :3], pose[:3, :3] @ np.eye(3)[slot_axis(w.lo, w.hi)])
        above = target[:3, 3] + [0.0, 0.0, tol["clearance"]]
        e = [f"{tag}-{k}" for k in ("over", "down", "open")]
        self.event_names.update({x: x for x in e})
        rot = self._root_rot(target)
        t, s = tol["goal_time"], 0.2
        carry = self._reach_segment(above, a, e[0], t, s, rot)
        lower = self._reach_segment(target[:3, 3], e[0], e[1], t, s, rot)
        release = self._grip(e[1], e[2], target, g.open, g.max_force)
        retreat = self._reach_segment(above, e[2], b, t, s, rot)
        for milestone, event in (("lowered", e[1]), ("released", e[2]), ("placed", b)):
            self._milestones[milestone] = event  # the last place's
        self._carried = None
        return [carry, lower, release, retreat], [above, target[:3, 3], None, above]

    def pick(self, suffix: str = "none", agn: Any = None, obj: Any = None, **kw: Any) -> None:
        def make() -> tuple[Any, Any, str]:
            self._agent(agn)
            a, b = self._events("pick", suffix, kw)
            segs, targets = self._pick_plan(obj, a, b, f"pick-{self.n_auto}-{len(self.segments)}")
            return segs, targets, f"pick {_name(obj)}"

        self._queue("pick", "pick", make)

    def place(self, suffix: str = "none", agn: Any = None, obj: Any = None, ws: Any = None, **kw: Any) -> None:
        def make() -> tuple[Any, Any, str]:
            self._agent(agn)
            a, b = self._events("place", suffix, kw)
            segs, targets = self._place_plan(obj, ws, a, b, f"place-{self.n_auto}-{len(self.segments)}")
            return segs, targets, f"place {_name(obj)} at {_name(ws)}"

        self._queue("place", "pick", make)

    def pick_place(self, suffix: str = "none", agn: Any = None, obj: Any = None, ws: Any = None, **kw: Any) -> None:
        if isinstance(obj, tuple) and len(obj) > 1:
            self._sort(suffix, agn, obj, ws, kw)
            return

        def make() -> tuple[Any, Any, str]:
            self._agent(agn)
            a, b = self._events("pick_place", suffix, kw)
            tag = f"pick-place-{self.n_auto}-{len(self.segments)}"
            mid = f"{tag}-picked"
            self.event_names[mid] = mid
            picks, t1 = self._pick_plan(obj, a, mid, tag)
            places, t2 = self._place_plan(obj, ws, mid, b, tag)
            return picks + places, t1 + t2, f"pick {_name(obj)} and place it at {_name(ws)}"

        self._queue("pick_place", "pick", make)

    def _spaces(self, ws: Any) -> list[Any]:
        return list(ws.items if isinstance(ws, AnyOf) else ws if isinstance(ws, tuple) else (ws,))

    def _sort(self, suffix: str, agn: Any, objects: tuple[Any, ...], ws: Any, kw: dict[str, Any]) -> None:
        """Pick and place each object into a workspace of ``ws`` in turn (:mod:`exsce.bdd.run.sorting`)."""
        from exsce.bdd.run.sorting import assign, slots

        def make() -> tuple[Any, Any, str]:
            self._agent(agn)
            spaces = self._spaces(ws)
            kinds = [self._free_instance(o).object.name for o in objects]
            where = assign(kinds, len(spaces))
            a, b = self._events("pick_place", suffix, kw)
            segs: list[Segment] = []
            targets: list[Any] = []
            tag = f"sort-{self.n_auto}-{len(self.segments)}"
            for i, (o, w, slot) in enumerate(zip(objects, where, slots(where), strict=True)):
                start = a if i == 0 else f"{tag}-{i}-start"
                mid, end = f"{tag}-{i}-picked", b if i == len(objects) - 1 else f"{tag}-{i + 1}-start"
                self.event_names.update({x: x for x in (start, mid, end) if x not in (a, b)})
                picks, t1 = self._pick_plan(o, start, mid, f"{tag}-{i}")
                places, t2 = self._place_plan(o, spaces[w], mid, end, f"{tag}-{i}", slot)
                segs += picks + places
                targets += t1 + t2
            plan = ", ".join(f"{_name(o)} → {_name(spaces[w])}" for o, w in zip(objects, where, strict=True))
            return segs, targets, f"sort {len(objects)} objects by kind: {plan}"

        self._queue("pick_place", "pick", make)

    def sorted_into(self, suffix: str = "none", obj: Any = None, ws: Any = None, **kw: Any) -> None:
        """Each object ends inside one of the workspaces (every sample of the window), objects of one kind in one
        workspace, different kinds in different ones while there are enough (:func:`sorting.sorted_problem`)."""
        from exsce.bdd.run.sorting import sorted_problem

        def check() -> Outcome:
            objects = list(obj) if isinstance(obj, tuple) else [obj]
            spaces = self._spaces(ws)
            rec, given = self._data()
            win = self._window(rec, suffix, kw, given=given)
            found, kinds = [], []
            for o in objects:
                inside = [k for k, w in enumerate(spaces) if self._inside(o, w, rec, given, win)]
                if not inside:
                    raise ClauseFailed(
                        f"{_name(o)} is in none of {_name(tuple(spaces))} {win.label}", _name(o), _name(ws)
                    )
                found.append(inside[0])
                kinds.append(self._free_instance(o).object.name)
            why = sorted_problem(kinds, found, len(spaces))
            text = ", ".join(
                f"{_name(o)} ({k}) in {_name(spaces[w])}" for o, k, w in zip(objects, kinds, found, strict=True)
            )
            if why:
                raise ClauseFailed(f"not sorted: {why} ({text})", text, "one workspace per kind")
            return Outcome(
                f"sorted by kind {win.label}: {text}", text, "one workspace per kind", margin=M.discrete(True)
            )

        self._clause("sorted_into", check)

    def _inside(self, obj: Any, ws: Any, rec: Recording, given: bool, win: Window) -> bool:
        """Whether the located-at check of ``obj`` in ``ws`` passes over ``win``."""
        try:
            self._located(obj, ws, rec, given, win)
        except ClauseFailed:
            return False
        return True

    def is_held(self, suffix: str = "none", obj: Any = None, agn: Any = None, **kw: Any) -> None:
        def check() -> Outcome:
            self._agent(agn)
            self._gripper()
            inst = self._free_instance(obj)
            rec, given = self._data()
            if rec.object_poses is None or rec.contacts is None:
                raise UndefinedPredicate(f"the {self.job.target} target simulates no objects and no contacts")
            body = next((b for b in rec.object_poses if b == inst.name or b.startswith(inst.name + "/")), None)
            if body is None:
                raise UndefinedPredicate(f"the run has no pose of {inst.name}")
            win = self._window(rec, suffix, kw, given=given)
            pads = sorted(self.pads)
            tcp = self._ee(rec, given)
            return P.is_held(rec, win, body, pads, tcp, self.binding.tolerances["held"], _name(obj))

        self._clause("is_held", check)

    def open_door(self, suffix: str = "none", agn: Any = None, obj: Any = None, **kw: Any) -> None:
        """Push the door open: reach a point in front of its leaf, then push it along the leaf's arc.

        Needs a target that runs "open_door" segments and keeps the objects' state between segments
        (mujoco). The plan (:func:`exsce.bdd.run.geometry.door_push`): the contact point on the face the
        leaf moves away from, half its width from the hinge, at the object's bound height (else the
        mount's height + 0.5 m); one reach (at most 5 s) to 0.1 m off the face, then one push of at most 1 s per
        0.1 rad of the arc up to the door's most open state, each to the contact point at the next angle
        0.03 m off the face (the end capsule, radius 0.04 m, presses on the leaf), the end frame's
        orientation turned with the leaf about the hinge axis.
        """

        def make() -> tuple[Any, Any, str]:
            from exsce.bdd.run.geometry import door_push

            self._agent(agn)
            o = self._object(obj)
            inst = next((i for i in self.world.instances if i.name == o.instance), None)
            if inst is None:
                raise UndefinedPredicate(f"{_name(obj)} is not bound to a door instance of the world")
            joint = inst.object.model.movable_joints()
            states = [v.get(joint[0].name) for v in inst.object.states.values()] if len(joint) == 1 else []
            if not states or any(v is None for v in states):
                raise UndefinedPredicate(f"{inst.name} is not a door with one hinge and states")
            height = float(o.world_position[2]) if o.position is not None and o.world_position is not None else None
            height = float(self.world.robot_mount[2, 3]) + 0.5 if height is None else height
            try:
                plan = door_push(inst, height, max(float(v) for v in states if v is not None))
            except ValueError as exc:
                raise UndefinedPredicate(str(exc)) from None
            outward = plan.approach - plan.pushes[0]
            if float(outward @ (self.world.robot_mount[:3, 3] - plan.pushes[0])) <= 0:
                raise UndefinedPredicate(
                    f"{inst.name} opens towards the robot: it would have to be pulled (no gripper in the model)"
                )
            a, b = self._events("open_door", suffix, kw)
            tol = self.binding.tolerances
            from exsce.env.world.mjcf_robot import rot

            m, r0 = self.world.robot_mount[:3, :3], self._orientation()
            # each segment has its own start event: a driver sets a segment's start after the previous end
            segs = [self._reach_segment(plan.approach, a, f"{b}#approached", min(tol["goal_time"], 5.0), 0.0)]
            n = len(plan.pushes)
            for k, p in enumerate(plan.pushes):
                start = f"{b}#push-{k + 1}-start"
                end = b if k == n - 1 else f"{b}#push-{k + 1}"
                # the end frame turns with the leaf (about the hinge axis), so the wrist keeps its angle to it
                turn = m.T @ rot(tuple(float(x) for x in plan.axis), float(plan.angles[k]) - plan.start) @ m @ r0
                seg = self._reach_segment(p, start, end, 1.0, tol["settle"] if k == n - 1 else 0.0, turn)
                segs.append(
                    Segment(
                        "open_door",
                        seg.controller,
                        seg.duration_s,
                        seg.start_event,
                        seg.end_event,
                        pose_goal=seg.pose_goal,
                        goal_tol=0.01,
                        settle_s=seg.settle_s,
                        runtime=seg.runtime,
                    )
                )
            self._pushed.append((inst.name, segs[1].start_event, b, segs[-1].settle_s))
            short = self.event_names.get(b, b)
            for seg in segs:
                for e in (seg.start_event, seg.end_event):
                    if e.startswith(b):
                        self.event_names[e] = short + e[len(b) :]
            self.notes.append(
                f"open_door {inst.name}: hinge {plan.start:g} → {plan.goal:g} rad in {n} pushes, "
                f"contact at ({', '.join(f'{c:.3f}' for c in plan.pushes[0])}) m"
            )
            return segs, [plan.approach, *plan.pushes], f"open {inst.name} ({n} pushes)"

        self._queue("open_door", "open_door", make)

    # --- predicates ------------------------------------------------------------------------------

    def at_configuration(self, suffix: str = "none", agn: Any = None, cfg: Any = None, **kw: Any) -> None:
        def check() -> Outcome:
            self._agent(agn)
            q = self._configuration(cfg)
            if self._is_given():
                if suffix != "none":
                    raise UndefinedPredicate("a Given 'is at configuration' sets q0: it takes no time constraint")
                if self.segments or self.ran:
                    raise UndefinedPredicate("'is at configuration' as a Given must come before every behaviour")
                self.q0 = q
                self._plan_q, self._plan_rot = q, None
                return Outcome(f"q0 set to {_name(cfg)}", 0.0, self.binding.tolerances["configuration"])
            rec = self._ensure_run()
            win = self._window(rec, suffix, kw)
            return P.at_configuration(rec, win, q, self.binding.tolerances["configuration"], _name(cfg))

        self._clause("at_configuration", check)

    def is_near(self, suffix: str = "none", agn: Any = None, obj: Any = None, **kw: Any) -> None:
        """The end frame near the object's reach point (or the point); a Then on a run that simulates the (free)
        object: near its surface, the point of its largest shape closest to the end frame at each sample."""

        def check() -> Outcome:
            self._agent(agn)
            p, text = self._point(obj)
            rec, given = self._data()
            win = self._window(rec, suffix, kw, given=given)
            ee = self._ee(rec, given)
            if not given and not isinstance(obj, Point) and (surface := self._surface(obj, rec, ee)) is not None:
                p, text = surface, f"the surface of {text} (simulated)"
            return P.is_near(ee, rec.t, win, p, self.binding.tolerances["near"], text)

        self._clause("is_near", check)

    def located_at(self, suffix: str = "none", obj: Any = None, ws: Any = None, **kw: Any) -> None:
        """Inside the workspace; a set of objects: each of them; ``any of`` workspaces: inside one of them."""

        if self._is_given():
            self._given_object = obj

        def check() -> Outcome:
            rec, given = self._data()
            win = self._window(rec, suffix, kw, given=given)
            objects = list(obj) if isinstance(obj, tuple) else [obj]
            outs, margins = [], []
            for o in objects:  # every object (the weakest margin) in one of the workspaces (the strongest)
                passed: list[Outcome] = []
                failed: list[ClauseFailed] = []
                for w in self._spaces(ws):
                    try:
                        passed.append(self._located(o, w, rec, given, win))
                    except ClauseFailed as exc:
                        failed.append(exc)
                margin = M.strongest([*(x.margin for x in passed), *(x.margin for x in failed)])
                if not passed:
                    last = failed[-1]
                    raise ClauseFailed(last.message, last.measured, last.bound, last.signals, last.window, margin)
                outs.append(passed[0])
                margins.append(margin)
            if len(outs) == 1:
                return replace(outs[0], margin=margins[0])
            return Outcome(
                "; ".join(x.message for x in outs), "inside", _name(ws), [], outs[0].window, M.weakest(margins)
            )

        self._clause("located_at", check)

    def _located(self, obj: Any, ws: Any, rec: Recording, given: bool, win: Window) -> Outcome:
        """*is located at* of one object (or agent) and one workspace over ``win``."""
        w = self.binding.find("workspaces", ws)
        if w is None:
            raise UndefinedPredicate(f"workspace {_name(ws)} is not bound in {self.binding.file.name}")
        if self.binding.find("agents", obj) is not None:
            pts, what = self._ee(rec, given), f"the end frame of {_name(obj)}"
        elif (moving := self._object_positions(obj, rec)) is not None:
            pts, what = moving, f"{_name(obj)} (simulated)"
        else:
            o = self._object(obj)
            if o.world_position is None:
                raise UndefinedPredicate(f"object {_name(obj)} has no position in {self.binding.file.name}")
            pts, what = np.repeat(o.world_position[None, :], len(rec.t), axis=0), f"{_name(obj)}"
        return P.located_at(pts, rec.t, win, w, what, _name(ws))

    def _surface(self, obj: Any, rec: Recording, ee: np.ndarray) -> np.ndarray | None:
        """Per sample, the point of a free object's largest shape closest to the end frame (None: no such pose)."""
        from exsce.bdd.run.grasp import closest_on_shape, principal_shape
        from exsce.model.base_pose import pose_matrices

        o = self._object(obj)
        inst = next((i for i in self.world.instances if i.name == o.instance), None)
        if inst is None or not getattr(inst, "free", False) or not rec.object_poses:
            return None
        body = next((b for b in rec.object_poses if b == inst.name or b.startswith(inst.name + "/")), None)
        shape = principal_shape([s for s in inst.object.shapes if s.body == inst.object.model.root])
        if body is None or shape is None:
            return None
        return closest_on_shape(shape, pose_matrices(rec.object_poses[body]), ee)

    def _object_positions(self, obj: Any, rec: Recording) -> np.ndarray | None:
        """A free object's simulated positions (N, 3: the centre of its largest shape) when the run has them
        (mujoco), else None."""
        from exsce.bdd.run.grasp import principal_shape
        from exsce.model.base_pose import pose_matrices

        o = self._object(obj)
        if o.instance is None or not rec.object_poses:
            return None
        prefix = o.instance + "/"
        body = next((b for b in rec.object_poses if b == o.instance or b.startswith(prefix)), None)
        if body is None:
            return None
        inst = next(i for i in self.world.instances if i.name == o.instance)
        shape = principal_shape([s for s in inst.object.shapes if s.body == inst.object.model.root])
        centre = np.zeros(3) if shape is None else np.asarray(shape.pose, dtype=float)[:3, 3]
        poses = pose_matrices(rec.object_poses[body])
        return poses[:, :3, :3] @ centre + poses[:, :3, 3]

    def can_reach(self, suffix: str = "none", agn: Any = None, obj: Any = None, **kw: Any) -> None:
        def check() -> Outcome:
            self._agent(agn)
            p, text = self._point(obj)
            poses, ee = self.kin.fpk_root(np.zeros(len(self.q0)))
            first = self.robot.joint(driven_joints(self.robot)[0]).child
            k = self.kin.bodies.index(first)
            chain = [poses[0, i, :3, 3] for i in range(k, len(self.kin.bodies))] + [ee[0, :3, 3]]
            reach = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(chain)))
            shoulder = (self.kin.root_world(1)[0] @ np.append(chain[0], 1.0))[:3]
            d = float(np.linalg.norm(p - shoulder))
            margin = M.Margin(reach - d, M.scale_of(reach), "m")
            if d > reach:
                raise ClauseFailed(
                    f"{text} is {d:.3f} m from the first joint, beyond the arm's reach {reach:.3f} m",
                    d,
                    reach,
                    margin=margin,
                )
            within = f"{text} is {d:.3f} m from the first joint, within the arm's reach {reach:.3f} m"
            return Outcome(within, d, reach, margin=margin)

        self._clause("can_reach", check)

    def _contacts_for(self, rec: Recording, given: bool) -> tuple[list[Any], str]:
        if rec.contacts is not None:
            return list(rec.contacts), f"{self.job.target} contacts"
        if given:
            return P.geometric_contacts(rec, self.kin, self.solids), "geometric check"
        if self._contacts is None:
            found = P.geometric_contacts(rec, self.kin, self.solids)
            self._contacts = (found, f"geometric check every {P.GEOMETRY_PERIOD * 1000:g} ms")
        return self._contacts

    def _intended(self, c: Any, rec: Recording) -> bool:
        """A contact with the door an open_door behaviour pushes, while it pushes it, is the behaviour's own; so
        is a gripper pad's with an object a pick grasps."""
        if self._grasped and c.robot_body in self.pads and any(c.world_body.startswith(f"{i}/") for i in self._grasped):
            return True
        for inst, start, end, settle in self._pushed:
            t0, t1 = rec.events.get(start), rec.events.get(end)
            if t0 is None or t1 is None:
                continue
            if t0 <= c.t <= t1 + settle + 1e-9 and c.world_body.startswith(f"{inst}/"):
                return True
        return False

    def moves_safely(self, suffix: str = "none", agn: Any = None, **kw: Any) -> None:
        def check() -> Outcome:
            self._agent(agn)
            rec, given = self._data()
            win = self._window(rec, suffix, kw, invariant=True, given=given)
            contacts, source = self._contacts_for(rec, given)
            contacts = [c for c in contacts if not self._intended(c, rec)]
            limits = P.joint_limits(self.robot)
            gripper = getattr(self.world, "gripper", None)
            if gripper is not None:  # the fingers at their stops are the gripper's open and closed states
                k = list(driven_joints(self.robot)).index(gripper.joint)
                lo, hi = (v.copy() for v in limits["position"])
                lo[k], hi[k] = -math.inf, math.inf
                limits["position"] = (lo, hi)
            gap = P.clearance(rec, self.kin, self._clear_of(), win)
            return P.moves_safely(rec, win, limits, contacts, source, gap)

        self._clause("moves_safely", check)

    def _clear_of(self) -> list[Prism]:
        """The solids a run's clearance is measured to: every solid but the objects a behaviour touches on purpose
        (what the robot picks, the doors it pushes)."""
        own = {*self._grasped, *(inst for inst, *_ in self._pushed)}
        return [p for p in self.solids if p.name.split("/")[0] not in own]

    def does_not_collide(self, suffix: str = "none", agn: Any = None, ws: Any = None, **kw: Any) -> None:
        """No contact of the robot (MuJoCo's, but a behaviour's own: the pads with a grasped object) whose point
        lies inside the workspace's box, in the window."""
        self._clause("does_not_collide", lambda: self._no_collision(agn, [ws], suffix, kw))

    def _no_collision(self, agn: Any, spaces: list[Any], suffix: str, kw: dict[str, Any]) -> Outcome:
        """*does not collide with* each of ``spaces`` (all must pass; the first failure is the clause's)."""
        self._agent(agn)
        found = []
        for ws in spaces:
            w = self.binding.find("workspaces", ws)
            if w is None:
                raise UndefinedPredicate(f"workspace {_name(ws)} is not bound in {self.binding.file.name}")
            found.append((ws, w))
        rec, given = self._data()
        if rec.contacts is None:
            raise UndefinedPredicate(f"the {self.job.target} target reports no contact points")
        win = self._window(rec, suffix, kw, invariant=True, given=given)
        contacts = [c for c in rec.contacts if not self._intended(c, rec)]
        outs = [P.does_not_collide(contacts, win, w.contains, _name(ws)) for ws, w in found]
        if len(outs) == 1:
            return outs[0]
        return Outcome(
            "; ".join(o.message for o in outs), outs[0].measured, outs[0].bound, outs[0].signals, outs[0].window
        )

    def string_template(self, suffix: str = "none", template: str = "", **args: Any) -> None:
        """A free-text predicate: the forms of ``_NO_COLLIDE_TEXT`` are evaluated, any other is undefined."""

        def check() -> Outcome:
            kw: dict[str, Any] = {k: args.pop(k) for k in ("after", "before", "horizon") if k in args}
            m = _NO_COLLIDE_TEXT.fullmatch(template.strip())
            if m is None:
                raise UndefinedPredicate(f"a free-text predicate has no evaluation: '{template}'")
            roles = re.findall(r"\{(\w+)\}", m.group(2))
            return self._no_collision(args.get(m.group(1)), [args.get(r) for r in roles], suffix, kw)

        self._clause("string_template", check)

    def has_config(
        self, suffix: str = "none", target: Any = None, name: Any = None, value: Any = None, **kw: Any
    ) -> None:
        """A Given sets the run-time parameter the binding's ``configs`` maps the name to (within its valid range,
        else failed); a Then compares the value in force (docs/scenarios.md, "Configuration values")."""

        def check() -> Outcome:
            self._agent(target)
            label = _name(name).strip()
            m = (self.binding.find("configs", target) or {}).get(label)
            if m is None:
                raise UndefinedPredicate(
                    f"config '{label}' of {_name(target)} is not mapped to a run-time parameter in "
                    f"{self.binding.file.name} (its configs: {', '.join(C.PARAMETERS)})"
                )
            p = C.PARAMETERS[m.parameter]
            v = C.number(value, p.unit, f"config '{label}'")
            if m.parameter not in C.TARGET_PARAMETERS.get(self.job.target, frozenset()):
                raise UndefinedPredicate(f"the {self.job.target} target does not apply {m.parameter}")
            gripper = getattr(self.world, "gripper", None)
            if m.parameter.startswith("grip-") and gripper is None:
                raise UndefinedPredicate(_NO_GRIPPER)
            if m.parameter in RAMP_DEFAULTS and self._reach_controller() != "cartesian-impedance":
                raise UndefinedPredicate(f"the reach controller {self._reach_controller()!r} has no {m.parameter}")
            low, inclusive, high = C.valid_range(m, gripper)
            rng = C.range_text(low, inclusive, high, p.unit)
            what = f"{_name(target)} config '{label}' ({m.parameter})"
            if not self._is_given():
                now = self._config_in_force(m.parameter)
                if abs(now - v) > 1e-9 * max(1.0, abs(v)):
                    raise ClauseFailed(f"{what} is {now:g} {p.unit}, not {v:g} {p.unit}", now, v)
                return Outcome(f"{what} is {now:g} {p.unit}", now, v, margin=M.discrete(True))
            if self.segments or self.ran:
                raise UndefinedPredicate("a Given 'has config' must come before every behaviour")
            if not ((v >= low if inclusive else v > low) and v <= high):
                raise ClauseFailed(f"{what} = {v:g} {p.unit} is outside its valid range {rng}", v, rng)
            self.config_values[m.parameter] = v
            return Outcome(f"{what} set to {v:g} {p.unit} for the run (valid {rng})", v, rng, margin=M.discrete(True))

        self._clause("has_config", check)

    def _reach_controller(self) -> str:
        return str(self.binding.controllers.get("reach", {}).get("controller"))

    def _config_in_force(self, parameter: str) -> float:
        """The value of a run-time parameter: a Given's, else the binding's (the reach controller's ramp option,
        the ``grip_force`` tolerance), else the default."""
        if parameter in self.config_values:
            return self.config_values[parameter]
        if parameter in RAMP_DEFAULTS:
            entry = self.binding.controllers.get("reach", {})
            given = entry.get(parameter, entry.get(parameter.replace("-", "_")))
            return float(given) if isinstance(given, (int, float)) else RAMP_DEFAULTS[parameter]  # type: ignore[arg-type]
        if parameter == "grip-force":
            return self.binding.tolerances["grip_force"]
        return self._grip_speed()

    def keeps_distance(self, suffix: str = "none", agn: Any = None, dist: Any = None, **kw: Any) -> None:
        def check() -> Outcome:
            self._agent(agn)
            d = _quantity(dist, "m", "distance")
            rec, given = self._data()
            win = self._window(rec, suffix, kw, invariant=True, given=given)
            return P.keeps_distance(rec, self.kin, self.walls, win, d)

        self._clause("keeps_distance", check)

    def holds_still(self, suffix: str = "none", agn: Any = None, tol: Any = None, **kw: Any) -> None:
        def check() -> Outcome:
            self._agent(agn)
            v = _quantity(tol, "rad", "tolerance")
            rec, given = self._data()
            win = self._window(rec, suffix, kw, invariant=True, given=given)
            return P.holds_still(rec, win, v)

        self._clause("holds_still", check)

    def in_state(self, suffix: str = "none", obj: Any = None, state: Any = None, **kw: Any) -> None:
        def check() -> Outcome:
            o = self._object(obj)
            inst = next((i for i in self.world.instances if i.name == o.instance), None)
            if inst is None:
                raise UndefinedPredicate(f"object {_name(obj)} is not bound to an object instance of the world")
            name = _local(state)
            if name not in inst.object.states:
                known = ", ".join(sorted(inst.object.states))
                raise UndefinedPredicate(f"{inst.object.name} has no state {name} (states: {known})")
            values = {f"{inst.name}/{j}": v for j, v in inst.object.states[name].items()}
            rec, given = self._data()
            win = self._window(rec, suffix, kw, given=given)
            return P.in_state(rec, win, values, self.binding.tolerances["state"], _name(obj), name)

        self._clause("in_state", check)

    def __getattr__(self, hook: str) -> Any:
        """Registered hooks the world cannot evaluate: undefined with a reason."""
        if hook in UNDEFINED_HOOKS:
            reason = UNDEFINED_HOOKS[hook]

            def undefined(suffix: str = "none", **_: Any) -> None:
                def fail() -> Outcome:
                    raise UndefinedPredicate(reason)

                self._clause(hook, fail)

            return undefined
        raise AttributeError(hook)

    # --- the record ------------------------------------------------------------------------------

    def _record(self) -> dict[str, Any]:
        rec = self.recording
        events: dict[str, float] = {}
        signals_file: dict[str, str] = {}
        artifacts: dict[str, str] = {}
        build: dict[str, object] = {}
        notes = list(self.notes)
        if rec is not None and len(rec.t):
            events = {self.event_names.get(k, k): float(v) for k, v in rec.events.items()}
            artifacts, build = dict(rec.artifacts), dict(rec.build)
            notes += list(rec.notes)
            if rec.failure:
                notes.append(f"run failure: {rec.failure}")
            try:
                idx, dec, full = self._signals(rec, full_rate_names(self.clauses))
                write_signals(Path(self.job.work_dir) / SIGNALS_FILE, rec.t, idx, dec, full)
                signals_file = {"signals_file": SIGNALS_FILE}
            except Exception as exc:  # the signals are evidence, not a verdict
                notes.append(f"signals not computed: {type(exc).__name__}: {exc}")
            else:
                artifacts = self._drop_logs(artifacts, notes)
        return {
            "target": self.job.target,
            **({"error": f"the {self.job.target} run did not complete: {self.run_error}"} if self.run_error else {}),
            "events": events,
            "clauses": list(self.clauses),
            **signals_file,
            "artifacts": artifacts,
            "build": build,
            "notes": notes,
        }

    def _drop_logs(self, artifacts: dict[str, str], notes: list[str]) -> dict[str, str]:
        """Remove the driver's logs (``artifacts``, megabytes of CSV a run) once ``signals.npz`` holds their signals,
        unless ``$EXSCE_BDD_KEEP_LOGS`` is set (non-empty, not 0); returns the artifacts still there."""
        if os.environ.get("EXSCE_BDD_KEEP_LOGS", "") not in ("", "0"):
            return artifacts
        work = Path(self.job.work_dir).resolve()
        kept, dropped = {}, []
        for name, rel in sorted(artifacts.items()):
            path = (work / rel).resolve()
            if path.parent == work and path.is_file() and path.name != SIGNALS_FILE:
                path.unlink()
                dropped.append(rel)
            else:
                kept[name] = rel
        if dropped:
            notes.append(
                f"driver logs removed ({len(dropped)} files; their signals are in {SIGNALS_FILE}, "
                "EXSCE_BDD_KEEP_LOGS=1 keeps them)"
            )
        return kept

    def _signals(
        self, rec: Recording, wanted: list[str]
    ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(decimated indices, every signal on them, the ``wanted`` ones at full rate where the recording has them
        at full rate: joints, end frame, its target distance, base, objects, gripper; the wall distance is computed
        on at most :data:`MAX_WALL_SAMPLES` samples and stays decimated)."""
        n = len(rec.t)
        idx = decimation(n, MAX_SIGNAL_SAMPLES)
        full_set = set(wanted)
        every = np.arange(n)
        t = rec.t[idx]
        dec: dict[str, np.ndarray] = {}
        full: dict[str, np.ndarray] = {}

        def put(name: str, values: np.ndarray) -> None:  # values at full rate
            a = np.asarray(values, dtype=float)
            dec[name] = a[idx]
            if name in full_set:
                full[name] = a

        for k, j in enumerate(rec.joints):
            put(f"q_{j}", rec.q[:, k])
            put(f"qd_{j}", rec.qd[:, k])
            put(f"tau_{j}", rec.tau[:, k])
        ee_full = bool(full_set & {"ee_x", "ee_y", "ee_z", "ee_dist"})
        rows = every if ee_full else idx
        base = None if rec.base is None else rec.base[rows]
        ee = self.kin.ee_world(rec.q[rows], base)
        dist = self._target_distance(rec, rec.t[rows], ee)
        for name, values in (*((f"ee_{a}", ee[:, k]) for k, a in enumerate("xyz")), ("ee_dist", dist)):
            if ee_full:
                put(name, values)
            else:
                dec[name] = np.asarray(values, dtype=float)
        if rec.base is not None:
            for k, axis in enumerate("xyz"):
                put(f"base_{axis}", rec.base[:, k])
        if self.walls:
            widx = decimation(n, MAX_WALL_SAMPLES)
            wbase = None if rec.base is None else rec.base[widx]
            d = self.kin.geometry.distances(self.kin.poses_world(rec.q[widx], wbase), self.walls).distance
            dec["wall_dist"] = np.interp(t, rec.t[widx], d)
        for key, v in (rec.objects or {}).items():
            put(f"obj_{key}", np.asarray(v))
        for body, pose in (rec.object_poses or {}).items():
            for k, axis in enumerate("xyz"):
                put(f"objpos_{body}_{axis}", pose[:, k])
        for key, v in (rec.gripper or {}).items():
            put(key, np.asarray(v))
        return idx, dec, full

    def _target_distance(self, rec: Recording, t: np.ndarray, ee: np.ndarray) -> np.ndarray:
        """Distance of the end frame to the target of the segment running at each time (NaN: none)."""
        d = np.full(len(t), np.nan)
        for k, (seg, target) in enumerate(zip(self.segments, self.segment_targets, strict=True)):
            start = rec.events.get(seg.start_event)
            if target is None or start is None:
                continue
            nxt = rec.events.get(self.segments[k + 1].start_event, math.inf) if k + 1 < len(self.segments) else math.inf
            m = (t >= start) & (t < nxt)
            d[m] = np.linalg.norm(ee[m] - target[None, :], axis=1)
        return d


def _raise(exc: Exception) -> Outcome:
    raise exc
