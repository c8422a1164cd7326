"""The binding file of a scenario run: which world, and what the features' entities denote in it.

Format (JSON, paths relative to the file; see ``docs/scenarios.md``)::

    {"binding": "kitchen", "world": "kitchen.world.json",
     "prefixes": {"k": "https://example.org/kitchen#"},
     "agents": {"k:gen3": {"end_frame": null}, "k:panda": null},
     "objects": {"k:cup": {"position": [x, y, z], "frame": "world", "approach": [0, 0, 0.12]},
                 "k:door": {"instance": "door-1"}},
     "workspaces": {"k:table": {"box": {"min": [x, y, z], "max": [x, y, z]}, "frame": "world"}},
     "configurations": {"k:home": [0, 0.3, 0, 1.2, 0, 0.8, 0]},
     "controllers": {"move": {"controller": "pd"}, "reach": {"controller": "cartesian-impedance"}},
     "tolerances": {"near": 0.02, "goal_time": 10.0, "settle": 0.5, "configuration": 0.01},
     "configs": {"k:gen3": {"speed": "pose-speed"}},
     "events": {"k:evt-pick-end": "picked"},
     "variants": {...}}

:func:`load_binding` reads and checks the file's structure, :func:`resolve` checks it against the
world (frames, instances, configuration lengths) and puts every position in world coordinates.
An agent bound to ``null`` is one the story names that is not in this world (it holds one robot): the
clauses and behaviours naming it are undefined with that reason, not a preflight error.
Both collect every problem (one line each, naming the file and the key) and raise
:class:`~exsce.errors.UsageError`: nothing is half loaded.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exsce.bdd.run.configs import ConfigMapping, read_configs
from exsce.errors import ExsceError, Problem, UsageError
from exsce.inputs import Checker, file_problem, read_json
from exsce.model.base_pose import IDENTITY_POSE
from exsce.model.floating import driven_joints

#: Default tolerances: near (m), goal_time (s, limit of a move/reach), settle (s after each behaviour),
#: configuration (rad, "is at configuration"), goal (m, the driver's reach goal tolerance),
#: state (rad or m, an object joint's distance from its state's value); the pick and place behaviours'
#: grip_force (N, the gripper's force limit when it closes on an object), grip_time (s, how long a grip or
#: release may take), clearance (m, the pre-grasp height above the grasp) and held (m, how far a held object
#: may drift from the TCP, "is held by").
DEFAULT_TOLERANCES: dict[str, float] = {
    "near": 0.02,
    "goal_time": 10.0,
    "settle": 0.5,
    "configuration": 0.01,
    "goal": 0.005,
    "state": 0.05,
    "grip_force": 40.0,
    "grip_time": 1.5,
    "clearance": 0.1,
    "held": 0.01,
}
DEFAULT_CONTROLLERS: dict[str, dict[str, object]] = {
    "move": {"controller": "pd"},
    "reach": {"controller": "cartesian-impedance"},
}
_TOP = {"binding", "world", "prefixes", "agents", "objects", "workspaces", "configurations", "controllers"}
_TOP |= {"tolerances", "variants", "configs", "events", "when_events", "search", "@comment"}
#: The behaviours a 2023-style bare When event may start (``when_events``).
EVENT_BEHAVIOURS = ("pick", "reach")
#: The milestones of the pick and place behaviours a binding's ``events`` may put a story's event at: the first
#: pick's start, the gripper closed on its object, that object lifted (the pick's end); the last place's object
#: lowered onto the place, released (the gripper open), the retreat done (the place's end).
MILESTONES = ("pick-start", "grasped", "picked", "lowered", "released", "placed")


@dataclass(frozen=True)
class AgentBinding:
    key: str
    end_frame: str | None = None


@dataclass(frozen=True)
class ObjectBinding:
    """An object: a point (``position`` in ``frame``, plus ``approach``) and/or a world instance."""

    key: str
    position: tuple[float, float, float] | None = None
    frame: str = "world"
    approach: tuple[float, float, float] = (0.0, 0.0, 0.0)
    instance: str | None = None
    world_position: np.ndarray | None = None  # set by resolve()
    #: the pick's grasp override: (the TCP's position, the closing direction or None), in the object's frame
    grasp: tuple[tuple[float, float, float], tuple[float, float, float] | None] | None = None

    def reach_point(self) -> np.ndarray | None:
        """World position the end frame goes to: the object's position plus its approach offset."""
        if self.world_position is None:
            return None
        return self.world_position + np.asarray(self.approach)


@dataclass(frozen=True)
class WorkspaceBinding:
    key: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    frame: str = "world"
    world_pose: np.ndarray | None = None  # set by resolve(): the frame's world pose

    def contains(self, p_world: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether a world point lies inside the box (expressed in the workspace's frame)."""
        pose = np.eye(4) if self.world_pose is None else self.world_pose
        p = np.linalg.inv(pose) @ np.append(np.asarray(p_world, dtype=float), 1.0)
        return bool(np.all(p[:3] >= np.asarray(self.lo) - tol) and np.all(p[:3] <= np.asarray(self.hi) + tol))


@dataclass
class Binding:
    """A loaded binding; entity tables are keyed by full IRI (CURIEs expanded with ``prefixes``)."""

    file: Path
    name: str
    world_file: Path
    prefixes: dict[str, str]
    agents: dict[str, AgentBinding]
    objects: dict[str, ObjectBinding]
    workspaces: dict[str, WorkspaceBinding]
    configurations: dict[str, tuple[float, ...]]
    controllers: dict[str, dict[str, object]]
    tolerances: dict[str, float]
    variants: dict[str, Any] = field(default_factory=dict)
    names: dict[str, str] = field(default_factory=dict)  # full IRI -> the key as written in the file
    absent_agents: dict[str, str] = field(default_factory=dict)  # full IRI -> key: agents bound to null
    configs: dict[str, dict[str, ConfigMapping]] = field(default_factory=dict)  # agent IRI -> config name -> mapping
    events: dict[str, str] = field(default_factory=dict)  # a story's event (full IRI) -> a behaviour milestone
    when_events: dict[str, str] = field(default_factory=dict)  # a bare When event (full IRI) -> the behaviour it starts

    def absent_agent(self, entity: Any) -> str | None:
        """The key of ``entity`` when the binding says it is an agent not in this world (``null``), else None."""
        key: str | None = self._lookup(self.absent_agents, entity)
        return key

    def expand(self, key: str) -> str:
        prefix, sep, local = key.partition(":")
        ns = self.prefixes.get(prefix)
        return ns + local if sep and ns is not None else key

    def find(self, table: str, entity: Any) -> Any | None:
        """The entry of ``table`` for an :class:`~exsce.bdd.steps.Iri` (or a string), else None."""
        return self._lookup(getattr(self, table), entity)

    def _lookup(self, entries: dict[str, Any], entity: Any) -> Any | None:
        if isinstance(entity, tuple) and len(entity) == 1:  # a combination of length 1 (the template's sets)
            entity = entity[0]
        found = [getattr(entity, "iri", None), getattr(entity, "curie", None)] if not isinstance(entity, str) else []
        for n in [str(n) for n in found if n] or [str(entity)]:
            for candidate in (n, self.expand(n)):
                if candidate in entries:
                    return entries[candidate]
        return None

    def kind_of(self, entity: Any) -> str | None:
        """Which table binds ``entity`` (agents, objects, workspaces, configurations), if any."""
        for table in ("agents", "objects", "workspaces", "configurations"):
            if self.find(table, entity) is not None:
                return table
        return None


def load_binding(path: Path | str, world: Path | str | None = None) -> Binding:
    """Read and check a binding file; ``world`` (a floor-plan variant's world file) replaces its ``world``.

    Raises :class:`UsageError` listing every problem (:func:`read_binding` returns them instead).
    """
    binding, problems = read_binding(path, world)
    if problems:
        raise UsageError(problems)
    return binding


def read_binding(path: Path | str, world: Path | str | None = None) -> tuple[Binding, list[Problem]]:
    """The binding as far as it could be read (a bad entry left out) and every problem of its structure
    (see :func:`load_binding`); raises :class:`UsageError` when the file is unreadable or no JSON object."""
    file = Path(path)
    c = Checker(file)
    try:
        spec = read_json(file, UsageError)
    except FileNotFoundError:
        raise UsageError([Problem(str(file), "", "binding file not found")]) from None
    except OSError as exc:
        raise UsageError([Problem(str(file), "", f"cannot read the binding file: {exc.strerror or exc}")]) from None
    if not isinstance(spec, dict):
        raise UsageError([Problem(str(file), "", "a binding file is a JSON object")])
    c.unknown("", spec, _TOP)
    prefixes = {k: c.text(f"prefixes.{k}", v, "") for k, v in c.obj("prefixes", spec.get("prefixes", {})).items()}

    def expand(key: str) -> str:
        prefix, sep, local = key.partition(":")
        ns = prefixes.get(prefix)
        return ns + local if sep and ns is not None else key

    if world is not None:
        world_file = Path(world).resolve()
    elif isinstance(spec.get("world"), str) and spec["world"]:
        world_file = (file.parent / spec["world"]).resolve()
    else:
        c.error("world", "missing: the world file (relative to the binding file)")
        world_file = file
    problem = file_problem(world_file) if world_file != file else None
    if problem:
        c.error("world", f"world file {world_file} {problem}")

    agents: dict[str, AgentBinding] = {}
    absent_agents: dict[str, str] = {}
    for key, a in c.obj("agents", spec.get("agents", {})).items():
        if a is None:  # named by the story, not in this world
            absent_agents[expand(key)] = key
            continue
        a = c.obj(f"agents.{key}", a)
        c.unknown(f"agents.{key}", a, {"end_frame"})
        ef = a.get("end_frame")
        if ef is not None and not isinstance(ef, str):
            c.error(f"agents.{key}.end_frame", "must be a frame name of the robot model or null")
            ef = None
        agents[expand(key)] = AgentBinding(key, ef)

    objects: dict[str, ObjectBinding] = {}
    for key, o in c.obj("objects", spec.get("objects", {})).items():
        node = f"objects.{key}"
        o = c.obj(node, o)
        c.unknown(node, o, {"position", "frame", "approach", "instance", "grasp"})
        pos = c.vec(f"{node}.position", o["position"], 3, "position") if "position" in o else None
        app = c.vec(f"{node}.approach", o.get("approach", [0, 0, 0]), 3, "approach") or (0.0, 0.0, 0.0)
        inst = o.get("instance")
        if inst is not None and not isinstance(inst, str):
            c.error(f"{node}.instance", "must be the name of an object instance of the world")
            inst = None
        if pos is None and inst is None and "position" not in o:
            c.error(node, "needs a position [x, y, z] (m) or an instance of the world")
        frame = o.get("frame", "world")
        if not isinstance(frame, str):
            c.error(f"{node}.frame", "must be a frame name")
            frame = "world"
        grasp = _grasp(c, f"{node}.grasp", o["grasp"]) if "grasp" in o else None
        if grasp is not None and inst is None:
            c.error(f"{node}.grasp", "needs the object's instance (a grasp is in the object's frame)")
        objects[expand(key)] = ObjectBinding(key, pos, frame, app, inst, grasp=grasp)  # type: ignore[arg-type]

    workspaces: dict[str, WorkspaceBinding] = {}
    for key, w in c.obj("workspaces", spec.get("workspaces", {})).items():
        node = f"workspaces.{key}"
        w = c.obj(node, w)
        c.unknown(node, w, {"box", "frame"})
        box = c.obj(f"{node}.box", w.get("box"))
        c.unknown(f"{node}.box", box, {"min", "max"})
        lo = c.vec(f"{node}.box.min", box.get("min"), 3, "box min") if box else None
        hi = c.vec(f"{node}.box.max", box.get("max"), 3, "box max") if box else None
        if lo is not None and hi is not None:
            if any(a >= b for a, b in zip(lo, hi, strict=True)):
                c.error(f"{node}.box", f"min {list(lo)} must be below max {list(hi)} on every axis")
            else:
                frame = c.text(f"{node}.frame", w.get("frame"), "world")
                workspaces[expand(key)] = WorkspaceBinding(key, lo, hi, frame)  # type: ignore[arg-type]

    configurations: dict[str, tuple[float, ...]] = {}
    names: dict[str, str] = {}
    for key, q in c.obj("configurations", spec.get("configurations", {})).items():
        if not isinstance(q, list):
            c.error(f"configurations.{key}", "must be a list of joint positions (rad or m)")
            continue
        v = c.vec(f"configurations.{key}", q, len(q), "a configuration")
        if v is not None:
            configurations[expand(key)] = v
            names[expand(key)] = key

    controllers = {k: dict(v) for k, v in DEFAULT_CONTROLLERS.items()}
    for key, ctl in c.obj("controllers", spec.get("controllers", {})).items():
        ctl = c.obj(f"controllers.{key}", ctl)
        if ctl and not isinstance(ctl.get("controller"), str):
            c.error(f"controllers.{key}.controller", "missing: the controller's name (e.g. pd)")
        controllers[key] = {k: v for k, v in ctl.items() if v is not None}

    variants = _variants(c, spec.get("variants"))
    configs = read_configs(c, spec.get("configs"), expand, set(agents) | set(absent_agents))
    events: dict[str, str] = {}
    for key, ms in c.obj("events", spec.get("events") or {}).items():
        if ms not in MILESTONES:
            c.error(f"events.{key}", f"unknown milestone {ms!r} (known: {', '.join(MILESTONES)})")
        else:
            events[expand(key)] = ms
            names[expand(key)] = key
    when_events: dict[str, str] = {}
    for key, bhv in c.obj("when_events", spec.get("when_events") or {}).items():
        if bhv not in EVENT_BEHAVIOURS:
            c.error(f"when_events.{key}", f"unknown behaviour {bhv!r} (known: {', '.join(EVENT_BEHAVIOURS)})")
        else:
            when_events[expand(key)] = bhv
    name = c.text("binding", spec.get("binding"), "") or file.stem
    tolerances = dict(DEFAULT_TOLERANCES)
    for key, v in c.obj("tolerances", spec.get("tolerances", {})).items():
        if key not in DEFAULT_TOLERANCES:
            c.error(f"tolerances.{key}", f"unknown tolerance (known: {', '.join(DEFAULT_TOLERANCES)})")
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            c.error(f"tolerances.{key}", f"must be a positive number, not {json.dumps(v)}")
        else:
            tolerances[key] = float(v)
    binding = Binding(
        file,
        name,
        world_file,
        prefixes,
        agents,
        objects,
        workspaces,
        configurations,
        controllers,
        tolerances,
        dict(variants),
        names,
        absent_agents,
        configs,
        events,
        when_events,
    )
    return binding, c.problems


def _grasp(c: Checker, node: str, value: Any) -> Any:
    """An object's grasp override: ``{"position": [x, y, z], "closing": [x, y, z]}`` (m, the object's frame;
    ``closing`` optional, not vertical)."""
    g = c.obj(node, value)
    c.unknown(node, g, {"position", "closing"})
    if "position" not in g:
        c.error(node, "needs a position [x, y, z] (m, the TCP in the object's frame)")
        return None
    pos = c.vec(f"{node}.position", g["position"], 3, "position")
    closing = c.vec(f"{node}.closing", g["closing"], 3, "closing") if "closing" in g else None
    if closing is not None and math.hypot(closing[0], closing[1]) < 1e-9 and abs(closing[2]) < 1e-9:
        c.error(f"{node}.closing", "must be a non-zero direction")
        closing = None
    return None if pos is None else (pos, closing)


def _variants(c: Checker, value: Any) -> dict[str, Any]:
    """``variants``: ``{"floorplan": {"variation": file, "seeds": [int, ...]}}`` (checked; the sweep expands it)."""
    variants = c.obj("variants", value or {})
    c.unknown("variants", variants, {"floorplan"})
    if "floorplan" in variants:
        fp = c.obj("variants.floorplan", variants["floorplan"])
        c.unknown("variants.floorplan", fp, {"variation", "seeds"})
        if fp and (not isinstance(fp.get("variation"), str) or not fp["variation"]):
            c.error("variants.floorplan.variation", "missing: the .variation file (relative to the binding file)")
        seeds = fp.get("seeds")
        if fp and (not isinstance(seeds, list) or not seeds or not all(type(v) is int and v >= 0 for v in seeds)):
            c.error(
                "variants.floorplan.seeds",
                f"must be a non-empty list of integers >= 0 (random seeds), not {json.dumps(seeds)[:60]}",
            )
    return variants


def resolve(binding: Binding, world: Any) -> Binding:
    """Check ``binding`` against a loaded :class:`~exsce.env.world.World` and set world positions.

    Frames: ``world``, ``robot`` (the robot's root), an object instance's name, or any frame of the
    floor plan (``room``, ``room.walls[2]``, an opening). Configurations have the robot's number of
    joint coordinates (or, with a tool, the arm's: the tool's coordinates then take its initial state) and lie
    within its position limits; instances exist; end frames are frames of
    the robot. Raises :class:`UsageError` listing every problem (:func:`world_problems`).
    """
    resolved, problems = _resolved(binding, world)
    if problems:
        raise UsageError(problems)
    binding.objects, binding.workspaces = resolved.objects, resolved.workspaces
    binding.configurations = resolved.configurations  # with a tool: completed by its state
    return binding


def world_problems(binding: Binding, world: Any) -> list[Problem]:
    """Every problem of ``binding`` against ``world`` (what :func:`resolve` checks), nothing changed."""
    return _resolved(binding, world)[1]


def _resolved(binding: Binding, world: Any) -> tuple[Binding, list[Problem]]:
    from exsce.env.world.robot_entry import limit_problems, with_tool_state
    from exsce.env.world.world import frame_pose

    c = Checker(binding.file)
    instances = {i.name: i for i in world.instances}

    def pose_of(node: str, frame: str) -> np.ndarray | None:
        if frame == "robot":
            return np.asarray(world.robot_mount, dtype=float)
        if frame in instances:
            return np.asarray(instances[frame].pose, dtype=float)
        pose = frame_pose(world.geometry, frame)
        if pose is None:
            c.error(node, f"unknown frame '{frame}' (world, robot, an object instance, or a frame of the plan)")
        return pose

    frames = {f.name for f in world.robot.frames}
    for a in binding.agents.values():
        if a.end_frame is not None and a.end_frame not in frames:
            c.error(f"agents.{a.key}.end_frame", f"'{a.end_frame}' is not a frame of robot {world.robot.name}")
    objects = {}
    for key, o in binding.objects.items():
        wp = None
        if o.instance is not None and o.instance not in instances:
            names = ", ".join(sorted(instances)) or "none"
            c.error(f"objects.{o.key}.instance", f"no object instance '{o.instance}' in world {world.name} ({names})")
        if o.position is not None:
            pose = pose_of(f"objects.{o.key}.frame", o.frame)
            if pose is not None:
                wp = (pose @ np.array([*o.position, 1.0]))[:3]
        elif o.instance in instances:
            wp = np.asarray(instances[o.instance].pose, dtype=float)[:3, 3]
        objects[key] = ObjectBinding(o.key, o.position, o.frame, o.approach, o.instance, wp, o.grasp)
    workspaces = {}
    for key, w in binding.workspaces.items():
        pose = pose_of(f"workspaces.{w.key}.frame", w.frame)
        workspaces[key] = WorkspaceBinding(w.key, w.lo, w.hi, w.frame, pose)
    robot = world.robot
    # a configuration is a position per driven joint: not of a floating base (it is not driven), nor of a mimic joint
    driven = driven_joints(robot)
    what = "joints besides its floating base" if robot.is_floating else "joints"
    configurations = {}
    entry = getattr(world, "robot_entry", None)
    for key, given in binding.configurations.items():
        node = f"configurations.{binding.names.get(key, key)}"
        q = configurations[key] = tuple(given if entry is None else with_tool_state(entry, list(given)))
        if len(q) != len(driven):
            c.error(node, f"{len(q)} joint positions for the {len(driven)} {what} of the robot ({', '.join(driven)})")
            continue
        for message in limit_problems(robot, [*IDENTITY_POSE, *q] if robot.is_floating else q):
            c.error(node, message)
    resolved = Binding(
        **{**binding.__dict__, "objects": objects, "workspaces": workspaces, "configurations": configurations}
    )
    return resolved, c.problems


def load_resolved(path: Path | str, world_override: Path | str | None = None) -> tuple[Binding, Any]:
    """The binding and its loaded world (both checked); world problems become UsageErrors of the binding.

    A pair :func:`hold_resolved` loaded before, whose files are unchanged, is returned from memory."""
    if _held:
        key = _resolved_key(path, world_override)
        if key is not None and key in _held:
            return _held[key]
    return _load_resolved(path, world_override)


def _load_resolved(path: Path | str, world_override: Path | str | None) -> tuple[Binding, Any]:
    from exsce.env.world import load_world

    binding = load_binding(path, world_override)
    try:
        world = load_world(binding.world_file)
    except ExsceError as exc:
        raise UsageError(exc.problems) from None
    return resolve(binding, world), world


#: the (binding, world) pairs held in memory (:func:`hold_resolved`), by :func:`_resolved_key`
_held: dict[tuple[str, ...], tuple[Binding, Any]] = {}


def _resolved_key(path: Path | str, world_override: Path | str | None) -> tuple[str, ...] | None:
    """What a loaded pair depends on, as a job's key sees it: the paths and the contents of the binding, the world
    file and its floor plan (None when a file cannot be read: not held)."""
    import json

    from exsce.bdd.run.jobs import file_digest, world_digest

    try:
        world = world_override or Path(path).parent / json.loads(Path(path).read_text(encoding="utf-8"))["world"]
        return (str(path), str(world_override), file_digest(str(path)), world_digest(str(world)))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def hold_resolved(path: Path | str, world_override: Path | str | None = None) -> None:
    """Load the pair once and keep it: :func:`load_resolved` returns it while its files are unchanged (the
    scenario runner's fork server, before forking its jobs: each child gets its own copy-on-write copy, so what
    one job does to its world never reaches another). A pair that does not load is not held (its job says why)."""
    key = _resolved_key(path, world_override)
    if key is not None and key not in _held:
        _held[key] = _load_resolved(path, world_override)
