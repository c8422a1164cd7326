"""The sweep's check before any job runs: every problem a job would meet in its binding and world.

:func:`preflight` loads the binding and each world of a :class:`~exsce.bdd.run.jobs.Sweep` (the binding's
own world, every ``--world``; floor-plan variants share the binding's world's robot and frames, their
geometry is checked when their job opens them) and collects, for all of them at once:

* the binding's structure (:func:`~exsce.bdd.run.binding.load_binding`: types, unknown keys);
* the world file (:func:`~exsce.env.world.load_world`: the robot entry's keys and options, frames, q0);
* the binding against the loaded world (:func:`~exsce.bdd.run.binding.world_problems`: frames, instances,
  configurations sized and within the robot's position limits, end frames);
* the world against every target of the sweep (:func:`~exsce.bdd.run.drivers.target_problems`: a robot the
  target cannot drive, e.g. a 6-DoF arm or a mimic or floating model on kinova_gen3; for mujoco, the
  world's MJCF that MuJoCo must compile);
* the binding's controllers (:func:`~exsce.bdd.run.drivers.project.controller_choice`: names and options,
  synthesized for the robot as the builds do; a controller that cannot drive the robot, e.g. a Cartesian one
  on a floating base, is not a problem here: a behaviour that runs it is undefined, with that reason);
* the entities the scenarios' exsce steps name (agents, objects, workspaces, configurations, scene tables)
  that the binding does not bind.

It raises one :class:`~exsce.errors.UsageError` listing every problem (each once), so ``exsce-bdd run``
exits 2 with nothing run and nothing written.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from exsce.bdd.run.binding import Binding, read_binding, world_problems
from exsce.bdd.run.jobs import Sweep, steps_dir
from exsce.errors import ExsceError, Problem, UsageError
from exsce.inputs import file_problem


def preflight(sweep: Sweep) -> None:
    """Raise :class:`UsageError` listing every problem of the sweep's binding and worlds (see the module doc)."""
    found: dict[str, Problem] = {}

    def add(problems: Iterable[Problem]) -> None:
        for p in problems:
            found.setdefault(p.render(), p)

    binding: Binding | None = None
    for w in _worlds(sweep):
        try:
            binding, problems = read_binding(sweep.binding, w)
        except ExsceError as exc:  # unreadable, or no JSON object: nothing more to check
            raise UsageError(exc.problems) from None
        add(problems)  # its structure; what could be read is checked on
        world = _load_world(binding.world_file if binding.world_file != binding.file else None, sweep.robot, add)
        if world is None:
            continue
        add(world_problems(binding, world))
        add(_target_problems(sweep.targets, world))
        add(_controller_problems(binding, world))
    if binding is not None:
        add(story_problems(sweep, binding))
    if found:
        raise UsageError(list(found.values()))


def _worlds(sweep: Sweep) -> list[Path | None]:
    """The worlds to load as given: the ``--world`` files and (None) the binding's own world, for itself or
    for its floor-plan variants (generated, not written yet)."""
    if sweep.given_worlds:
        return list(sweep.given_worlds)
    generated = [w for w in sweep.worlds if w is not None and sweep.report_dir.resolve() in w.resolve().parents]
    given = [w for w in sweep.worlds if w is not None and w not in generated]
    return [*given, *([None] if len(given) < len(sweep.worlds) else [])]


def _load_world(path: Path | None, robot: dict[str, Any], add: Any) -> Any:
    from exsce.env.world import load_world

    if path is None or file_problem(path):
        return None  # load_binding names the missing world
    try:
        return load_world(path, robot)
    except ExsceError as exc:
        add(exc.problems)
        return None


def _target_problems(targets: Iterable[str], world: Any) -> list[Problem]:
    from exsce.bdd.run.drivers import target_problems

    return [p for t in targets for p in target_problems(t, world)]


def _controller_problems(binding: Binding, world: Any) -> list[Problem]:
    """Each controller entry: its name and options (:func:`controller_choice`), then the controller synthesized
    for the world's robot with them (what every build does first: option values, e.g. ``kp`` per joint)."""
    from exsce.bdd.run.drivers.project import controller_choice, robot_refusal
    from exsce.bdd.run.recording import DriverSetup
    from exsce.codegen.project import floating_controller_options
    from exsce.model.base_pose import initial_state
    from exsce.model.floating import joints_view
    from exsce.synth.controllers import synthesize_controller

    frames = {f.name for f in world.robot.frames}
    agent = next((a.end_frame for a in binding.agents.values() if a.end_frame in frames), None)
    setup = DriverSetup(binding.world_file, binding.controllers, Path(), end_frame=agent or world.robot_end_frame)
    robot = world.robot
    q0, _ = initial_state(robot, world.robot_mount, world.robot_q0)
    out = []
    for key in binding.controllers:
        try:
            choice = controller_choice(setup, key, q0)
            if robot_refusal(robot, choice.name) is not None:
                continue  # a behaviour that runs it cannot apply to this robot: undefined with that reason
            options = {"gravity": [0.0, 0.0, -9.81], "step": setup.step, **choice.options}
            model = robot
            if robot.is_floating:  # as the sim and mujoco builds: on the joints, in free fall
                model = joints_view(robot)
                options = {**floating_controller_options(robot, choice.name, options), "gravity": [0.0, 0.0, 0.0]}
            synthesize_controller(model, choice.name, options)
        except ExsceError as exc:
            for line in exc.render().splitlines():
                node = "" if line.startswith("binding: ") else f"controllers.{key}"
                out.append(Problem(str(binding.file), node, line.removeprefix("binding: ")))
    return out


# --- the entities the story names ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Named:
    """An entity a step names: where (feature file, step line, scenario), the binding table, the name."""

    feature: str
    line: int
    scenario: str
    table: str  # agents | objects | workspaces | configurations
    curie: str
    iri: str
    hook: str


def story_problems(sweep: Sweep, binding: Binding) -> list[Problem]:
    """One problem per entity (per feature) that a scenario's exsce step names and ``binding`` does not bind."""
    missing: dict[tuple[str, str, str], list[Named]] = {}
    for n in named_entities(sweep):
        if _bound(binding, n):
            continue
        missing.setdefault((n.feature, n.table, n.curie), []).append(n)
    out = []
    for (feature, table, curie), uses in missing.items():
        first = uses[0]
        scenarios = sorted({u.scenario for u in uses})
        where = f"scenario '{scenarios[0]}'" + (f" and {len(scenarios) - 1} more" if len(scenarios) > 1 else "")
        what = table.removesuffix("s")
        msg = f"{what} {curie} ({where}) is not bound in {binding.file.name}: add it to its '{table}'"
        out.append(Problem(f"{feature}:{first.line}", "", msg))
    return out


def _bound(binding: Binding, n: Named) -> bool:
    from exsce.bdd.steps import Iri

    entity = Iri(n.curie, n.iri)
    if binding.find(n.table, entity) is not None:
        return True
    if n.table == "agents" and binding.absent_agent(entity) is not None:
        return True  # bound to null: not in this world, its clauses are undefined with that reason
    # "located at": the located thing may be the agent's end frame; a scene table row may name any bound kind
    return (n.hook == "located_at" and n.table == "objects" and binding.find("agents", entity) is not None) or (
        n.hook.startswith("scene_") and binding.kind_of(n.curie) == n.table
    )


def named_entities(sweep: Sweep) -> list[Named]:
    """Every entity an exsce step of the sweep's scenarios names (steps of other step libraries are skipped)."""
    from behave.parser import ParserError, parse_feature

    out: list[Named] = []
    by_feature: dict[Path, set[int]] = {}
    for ref in sweep.scenarios:
        by_feature.setdefault(ref.feature, set()).add(ref.line)
    for feature, lines in by_feature.items():
        text, library = _feature_sources(sweep, feature)
        if text is None or library is None:
            continue
        try:
            parsed = parse_feature(text, filename=str(feature))
        except ParserError:
            continue  # plan_sweep reported it
        if parsed is None:
            continue
        matcher = _Matcher.of(library)
        for sc in parsed.walk_scenarios():
            if sc.line not in lines:
                continue
            for step in sc.all_steps:
                out += matcher.entities(step, str(feature), sc.name.strip())
    return out


def _feature_sources(sweep: Sweep, feature: Path) -> tuple[str | None, tuple[Any, ...] | None]:
    """(the feature's text, (prefixes, plugins) of its exsce step module) — None when it has none."""
    try:
        rel = feature.resolve().relative_to(sweep.report_dir.resolve()).as_posix()
    except ValueError:
        rel = ""
    if rel in sweep.files:
        return sweep.files[rel], _library(sweep.files.get("features/steps/exsce_steps.py", ""))
    try:
        text = feature.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None, None
    steps = steps_dir(feature)
    for module in sorted(steps.glob("*.py")) if steps is not None else []:
        try:
            lib = _library(module.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError):
            continue
        if lib is not None:
            return text, lib
    return text, None


def _library(source: str) -> tuple[Any, ...] | None:
    """``(PREFIXES, PLUGINS)`` of a generated exsce step module (``StepLibrary(PREFIXES, PLUGINS)``), else None."""
    if "StepLibrary(" not in source:
        return None
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return None
    values: dict[str, Any] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            try:
                values[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                continue
    prefixes, plugins = values.get("PREFIXES"), values.get("PLUGINS", [])
    if not isinstance(prefixes, dict) or not isinstance(plugins, list):
        return None
    return tuple(sorted(prefixes.items())), tuple(str(p) for p in plugins)


class _Matcher:
    """The registry's step patterns (behave's ``parse`` matching), and what their arguments denote."""

    def __init__(self, prefixes: dict[str, str], plugins: tuple[str, ...]) -> None:
        import parse

        from exsce.bdd.registry import SCENE_KINDS, registry_with
        from exsce.bdd.steps import StepLibrary, step_patterns

        registry = registry_with(list(plugins))
        self.lib = StepLibrary(prefixes, list(plugins))
        types = {"Value": self.lib.value_type, "Event": self.lib.event_type, "Seconds": self.lib.seconds_type}
        entries = {e.hook: e for e in registry.entries.values()}
        self.patterns = []
        for p in step_patterns(registry):
            entry = entries.get(p.hook)
            roles = {a.role: SCENE_KINDS[a.denotes] for a in (entry.args if entry else ()) if a.denotes in SCENE_KINDS}
            scene = {"scene_objects": "objects", "scene_workspaces": "workspaces", "scene_agents": "agents"}
            if roles or p.hook in scene:
                parser = parse.Parser(p.pattern, extra_types=types, case_sensitive=True)
                self.patterns.append((parser, p.hook, roles, scene.get(p.hook)))

    @staticmethod
    @cache
    def of(library: tuple[Any, ...]) -> _Matcher:
        prefixes, plugins = library
        return _Matcher(dict(prefixes), plugins)

    def entities(self, step: Any, feature: str, scenario: str) -> list[Named]:
        from exsce.bdd.steps import Iri

        for parser, hook, roles, scene in self.patterns:
            m = parser.parse(step.name)
            if m is None:
                continue
            out = []
            for role, table in roles.items():
                value = m.named.get(role)
                if isinstance(value, Iri):
                    out.append(Named(feature, step.line, scenario, table, value.curie, value.iri, hook))
            if scene is not None and step.table is not None:
                for row in step.table:
                    if row.cells and row.cells[0].strip():
                        iri = self.lib.iri(row.cells[0])
                        out.append(Named(feature, step.line, scenario, scene, iri.curie, iri.iri, hook))
            return out
        return []
