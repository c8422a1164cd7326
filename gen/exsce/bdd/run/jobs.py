"""Scenario jobs: one per scenario × target × world variant, and the expansion of a sweep into them.

:func:`plan_sweep` checks every input and computes, in memory, the files the sweep needs in the
report folder (features generated from BDD models, floor-plan variants and their world files);
:func:`write_sweep` writes them and returns the :class:`Job` list. A bad input is a
:class:`~exsce.errors.UsageError` with one line per problem, raised before anything is written.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from exsce.bdd.model import MAX_SCENARIOS
from exsce.env.robot_options import is_tool_file
from exsce.errors import ExsceError, Problem, UsageError
from exsce.inputs import file_problem
from exsce.output import name_problem
from exsce.user_cache import user_cache_dir

#: The scenario targets (same order as :data:`exsce.bdd.run.drivers.TARGETS`).
TARGETS = ("sim", "mujoco", "kinova_gen3")
MODEL_SUFFIXES = (".json", ".jsonld", ".bdd")
#: Files next to the models that are not models: bindings and world files.
NOT_MODELS = (".run.json", ".world.json")
#: The environment module written next to generated features: behave_child's hooks.
ENVIRONMENT_PY = (
    '"""behave hooks of exsce-bdd run (written by the runner; do not edit)."""\n\n'
    "from exsce.bdd.run.behave_child import after_scenario, before_scenario, before_step  # noqa: F401\n"
)


def file_digest(path: str | None) -> str:
    """SHA-256 of a file's bytes ("" for None)."""
    if path is None:
        return ""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def world_digest(path: str | None) -> str:
    """SHA-256 of a world file and the floor plan it names ("" for None; unreadable parts are skipped)."""
    if path is None:
        return ""
    h = hashlib.sha256(Path(path).read_bytes())
    try:
        plan = json.loads(Path(path).read_text(encoding="utf-8")).get("floorplan")
        if isinstance(plan, str):
            h.update(b"\0" + (Path(path).parent / plan).read_bytes())
    except (OSError, ValueError, AttributeError):
        pass
    return h.hexdigest()


@dataclass(frozen=True)
class Job:
    """One scenario to execute on one target (see ``docs/scenarios.md``)."""

    feature: str  # absolute path of the .feature file
    line: int  # line of its "Scenario:" keyword (behave runs feature:LINE)
    scenario: str  # the scenario's name
    target: str  # "sim" | "mujoco" | "kinova_gen3"
    binding: str  # absolute path of the binding file
    world: str | None  # a world file replacing the binding's (a floor-plan variant), or None
    work_dir: str  # a fresh folder for this job's artefacts
    cache_dir: str  # the build cache root shared by all jobs
    port: int = 0  # a free 127.0.0.1 TCP port reserved for this job (kinova_gen3: zenoh)
    timeout_s: float = 600.0  # hard wall-clock limit for the job

    def key(self) -> str:
        """A stable id from the contents (not the paths) of the feature, binding and world, the line and target.

        The world part also covers the floor plan the world file names, so a changed variant is a new job.
        """
        h = hashlib.sha256()
        for part in (
            file_digest(self.feature),
            str(self.line),
            self.target,
            file_digest(self.binding),
            world_digest(self.world),
        ):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()[:16]

    def label(self) -> str:
        """``<feature name>:<line> <scenario> [target, world]`` for messages and reports."""
        world = f", {Path(self.world).name}" if self.world else ""
        return f"{Path(self.feature).name}:{self.line} {self.scenario} [{self.target}{world}]"

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_json(data: dict[str, Any]) -> Job:
        return Job(**data)


# --- sweep expansion ---------------------------------------------------------------------


@dataclass(frozen=True)
class ScenarioRef:
    """A scenario found by behave's parser: its feature file, the line behave selects it by, its name."""

    feature: Path
    line: int
    name: str


@dataclass
class Sweep:
    """A checked sweep, nothing written yet: the report folder's new files and the job specs."""

    report_dir: Path
    binding: Path
    targets: list[str]
    worlds: list[Path | None]
    scenarios: list[ScenarioRef]
    files: dict[str, str] = field(default_factory=dict)  # report-relative path -> text, written by write_sweep
    cache_dir: Path | None = None
    timeout_s: float = 600.0
    #: the robot options of the command line (world-file keys: root, mimic, floating_base, end_frame)
    robot: dict[str, Any] = field(default_factory=dict)
    #: the worlds as given (None: the binding's own), before the robot options made copies of them
    given_worlds: list[Path | None] = field(default_factory=list)

    def jobs(self) -> list[Job]:
        """One job per scenario × target × world (work_dir: ``<key>`` in the report folder's ``work`` folder)."""
        cache = str(self.cache_dir or default_cache_dir())
        out: list[Job] = []
        seen: set[str] = set()
        for ref in self.scenarios:
            for target in self.targets:
                for world in self.worlds:
                    job = Job(
                        feature=str(ref.feature),
                        line=ref.line,
                        scenario=ref.name,
                        target=target,
                        binding=str(self.binding),
                        world=None if world is None else str(world),
                        work_dir="",
                        cache_dir=cache,
                        timeout_s=self.timeout_s,
                    )
                    key = job.key()
                    if key in seen:  # the same scenario text twice: one job
                        continue
                    seen.add(key)
                    out.append(replace(job, work_dir=str(self.report_dir / "work" / key)))
        return out


def default_cache_dir() -> Path:
    """``$EXSCE_CACHE_DIR``, else the user's cache folder: ``$XDG_CACHE_HOME/exsce/run``, else
    ``~/.cache/exsce/run`` — never beside the report (a sweep's builds are shared by every report folder)."""
    env = os.environ.get("EXSCE_CACHE_DIR")
    return Path(env).resolve() if env else user_cache_dir("run").resolve()


def parse_targets(values: Sequence[str]) -> tuple[list[str], list[str]]:
    """Targets from repeated and comma-separated ``--target`` values (first-seen order); and the problems."""
    targets: list[str] = []
    problems: list[str] = []
    for value in values:
        for t in (x.strip() for x in value.split(",")):
            if not t:
                continue
            if t not in TARGETS:
                problems.append(f"--target {t}: unknown target (choose from {', '.join(TARGETS)})")
            elif t not in targets:
                targets.append(t)
    if not targets and not problems:
        problems.append(f"--target: give at least one target ({', '.join(TARGETS)})")
    return targets, problems


def scenarios_in(path: Path, text: str | None = None) -> list[ScenarioRef]:
    """Every scenario of a feature file as behave's parser sees it (outline rows expanded, rules entered)."""
    from behave.parser import ParserError, parse_feature

    try:
        source = path.read_text(encoding="utf-8") if text is None else text
        feature = parse_feature(source, filename=str(path))
    except ParserError as exc:
        raise UsageError([Problem(str(path), "", f"not a Gherkin feature: {exc}")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError([Problem(str(path), "", f"cannot read: {getattr(exc, 'strerror', None) or exc}")]) from None
    if feature is None:
        return []
    return [ScenarioRef(path, s.line, s.name.strip()) for s in feature.walk_scenarios()]


def classify_inputs(paths: Sequence[Path]) -> tuple[list[Path], list[Path], list[str]]:
    """(feature files, model files, problems) of the command-line inputs."""
    features: list[Path] = []
    models: list[Path] = []
    problems: list[str] = []
    for p in paths:
        if not p.exists():
            problems.append(f"{p}: no such file or folder")
        elif p.is_dir():
            found = sorted(p.rglob("*.feature"))
            if found:
                features += found
            else:
                ms = sorted(
                    x
                    for x in p.rglob("*")
                    if x.is_file() and x.suffix in MODEL_SUFFIXES and not x.name.endswith(NOT_MODELS)
                )
                if ms:
                    models += ms
                else:
                    problems.append(f"{p}: no .feature files and no BDD models (.bdd, .json) in this folder")
        elif p.suffix == ".feature":
            features.append(p)
        elif p.suffix in MODEL_SUFFIXES and not p.name.endswith(NOT_MODELS):
            models.append(p)
        else:
            problems.append(f"{p}: neither a .feature file nor a BDD model (.bdd, .json, .jsonld)")
    return [f.resolve() for f in features], [m.resolve() for m in models], problems


def find_binding(given: Path | None, inputs: Sequence[Path]) -> tuple[Path | None, list[str]]:
    """``--binding``, else the single ``*.run.json`` next to the inputs (in a folder input, or beside a file)."""
    if given is not None:
        if not given.is_file():
            return None, [f"--binding {given}: no such file"]
        return given.resolve(), []
    dirs = sorted({(p if p.is_dir() else p.parent).resolve() for p in inputs if p.exists()})
    found = sorted({b.resolve() for d in dirs for b in d.glob("*.run.json")})
    if len(found) == 1:
        return found[0], []
    where = ", ".join(str(d) for d in dirs) or "."
    if not found:
        return None, [f"no binding file: give --binding FILE or put one *.run.json next to the inputs ({where})"]
    names = ", ".join(str(b) for b in found)
    return None, [f"several binding files next to the inputs ({names}): choose one with --binding FILE"]


def _read_json(path: Path) -> tuple[Any, str | None]:
    from exsce.inputs import read_json

    try:
        return read_json(path, UsageError), None
    except OSError as exc:
        return None, f"{path}: cannot read: {exc.strerror or exc}"
    except ExsceError as exc:
        return None, exc.render()


def relocate_world(world: dict[str, Any], src: Path, dest_dir: Path) -> dict[str, Any]:
    """A copy of a world document whose file paths (relative to ``src``'s folder) work from ``dest_dir``."""

    def rel(p: Any) -> Any:
        if not isinstance(p, str) or os.path.isabs(p):
            return p
        return os.path.relpath((src.parent / p).resolve(), dest_dir.resolve())

    out = json.loads(json.dumps(world))
    if isinstance(out.get("floorplan"), str):
        out["floorplan"] = rel(out["floorplan"])
    for obj in out.get("objects") or []:
        if isinstance(obj, dict):
            o = obj.get("object")
            if isinstance(o, str) and o.endswith((".json", ".jsonld")):
                obj["object"] = rel(o)
            elif isinstance(o, dict) and isinstance(o.get("published"), list):
                o["published"] = [rel(x) for x in o["published"]]
    robot = out.get("robot")
    if isinstance(robot, dict):
        m = robot.get("model")
        if isinstance(m, list):
            robot["model"] = [rel(x) for x in m]
        elif isinstance(m, dict) and "urdf" in m:
            m["urdf"] = rel(m["urdf"])
        if "urdf" in robot:
            robot["urdf"] = rel(robot["urdf"])
        if isinstance(robot.get("package_path"), list):
            robot["package_path"] = [rel(x) for x in robot["package_path"]]
        if isinstance(robot.get("tool"), str) and is_tool_file(robot["tool"]):
            robot["tool"] = rel(robot["tool"])
    return out


def floorplan_variants(binding: Path, report_dir: Path) -> tuple[dict[str, str], list[Path], list[str]]:
    """The binding's ``variants.floorplan``: (report-relative files, world files, problems).

    For each seed: the variant plan ``worlds/<plan>_<seed>.<ext>`` (exsce-env's variation API) and
    ``worlds/<world>_<seed>.world.json``, a copy of the binding's world that uses it.
    """
    doc, err = _read_json(binding)
    if err:
        return {}, [], [err]
    if not isinstance(doc, dict):
        return {}, [], [f"{binding}: a binding file is a JSON object"]
    spec = (doc.get("variants") or {}).get("floorplan") if isinstance(doc.get("variants"), dict) else None
    if spec is None:
        if "variants" in doc and not isinstance(doc["variants"], dict):
            return {}, [], [f'{binding}: variants: an object {{"floorplan": {{...}}}}']
        return {}, [], []
    where = f"{binding}: variants.floorplan"
    if not isinstance(spec, dict) or not isinstance(spec.get("variation"), str):
        return {}, [], [f'{where}: needs "variation": a .variation file']
    seeds = spec.get("seeds")
    if not isinstance(seeds, list) or not seeds or not all(type(s) is int for s in seeds):
        return {}, [], [f"{where}.seeds: a non-empty list of integers"]
    if not isinstance(doc.get("world"), str):
        return {}, [], [f"{binding}: world: floor-plan variants need the binding's world file"]
    world_path = (binding.parent / doc["world"]).resolve()
    world, err = _read_json(world_path)
    if err:
        return {}, [], [err]
    if not isinstance(world, dict) or not isinstance(world.get("floorplan"), str):
        return {}, [], [f"{world_path}: floorplan: the world names no floor plan file"]
    var_path = (binding.parent / spec["variation"]).resolve()
    problem = file_problem(var_path, "no such file")
    if problem:
        return {}, [], [f"{where}.variation: {var_path}: {problem}"]
    from exsce.env.variation import load_variation, variant_text

    try:
        plan_path, _ = load_variation(var_path)
    except ExsceError as exc:
        return {}, [], [exc.render()]
    wanted = (world_path.parent / world["floorplan"]).resolve()
    if plan_path != wanted:
        return {}, [], [f"{var_path}: varies {plan_path.name}, but the world {world_path.name} uses {wanted.name}"]
    files: dict[str, str] = {}
    worlds: list[Path] = []
    out_dir = report_dir / "worlds"
    stem = str(world.get("world") or world_path.name.removesuffix(".world.json"))
    problem = name_problem(stem)
    if problem:
        return {}, [], [f"{world_path}: world: {problem}"]
    for seed in dict.fromkeys(seeds):
        try:
            name, text = variant_text(plan_path, var_path, seed)
        except ExsceError as exc:
            return {}, [], [exc.render()]
        files[f"worlds/{name}"] = text
        doc_w = relocate_world(world, world_path, out_dir)
        doc_w["world"] = f"{stem}_{seed}"
        doc_w["floorplan"] = name
        wname = f"{stem}_{seed}.world.json"
        files[f"worlds/{wname}"] = json.dumps(doc_w, indent=2, sort_keys=True) + "\n"
        worlds.append((out_dir / wname).resolve())
    return files, worlds, []


def with_robot_options(
    robot: dict[str, Any], binding: Path, worlds: list[Path | None], files: dict[str, str], report_dir: Path
) -> tuple[list[Path], list[str]]:
    """Copies of ``worlds`` (None: the binding's) with the command line's robot options in their robot entry,
    as ``REPORT_DIR/worlds/<world>.world.json`` (a floor-plan variant's generated world is changed in place);
    returns (the worlds the jobs run, problems)."""
    out_dir = report_dir / "worlds"
    out: list[Path] = []
    problems: list[str] = []
    for w in worlds:
        rel = os.path.relpath(w, report_dir) if w is not None and report_dir in w.parents else None
        if rel is not None and Path(rel).as_posix() in files:
            key, doc, err = Path(rel).as_posix(), json.loads(files[Path(rel).as_posix()]), None
        else:
            src = w if w is not None else _binding_world(binding)
            if src is None:
                continue  # the binding names no world: its check says so
            doc, err = _read_json(src)
            stem = src.name.removesuffix(".json").removesuffix(".world")
            key = next(
                f"worlds/{n}.world.json"
                for n in (stem, *(f"{stem}-{i}" for i in range(2, len(worlds) + 2)))
                if f"worlds/{n}.world.json" not in files
            )
            if isinstance(doc, dict):
                doc = relocate_world(doc, src, out_dir)
        if err or not isinstance(doc, dict):
            problems.append(err or f"{w}: a world file is a JSON object")
            continue
        entry = doc.get("robot")
        doc["robot"] = {**(entry if isinstance(entry, dict) else {}), **robot}
        files[key] = json.dumps(doc, indent=2, sort_keys=True) + "\n"
        out.append((report_dir / key).resolve())
    return out, problems


def _binding_world(binding: Path) -> Path | None:
    doc, _ = _read_json(binding)
    name = doc.get("world") if isinstance(doc, dict) else None
    return (binding.parent / name).resolve() if isinstance(name, str) and name else None


def generated_features(
    models: Sequence[Path], plugins: Sequence[Path], max_scenarios: int = MAX_SCENARIOS
) -> dict[str, str]:
    """``features/…`` files (features + ``steps/exsce_steps.py``) generated from BDD models."""
    from exsce.bdd.api import feature_tree, load_criteria

    loaded = load_criteria(models, plugins, max_scenarios=max_scenarios)
    return {f"features/{rel}": text for rel, text in feature_tree(loaded).items()}


def plan_sweep(
    inputs: Sequence[Path],
    targets: Sequence[str],
    report_dir: Path,
    binding: Path | None = None,
    worlds: Sequence[Path] = (),
    plugins: Sequence[Path] = (),
    timeout_s: float = 600.0,
    cache_dir: Path | None = None,
    names: Sequence[str] = (),
    variants: bool = True,
    max_scenarios: int = MAX_SCENARIOS,
    robot: dict[str, Any] | None = None,
) -> Sweep:
    """Check the inputs and expand them into a :class:`Sweep`; raises UsageError (all problems) on bad input.

    ``names``: regular expressions; when given, only the scenarios whose name one of them matches
    (``re.search``) run. ``variants=False``: leave out the binding's floor-plan variants. ``robot``: the
    command line's robot options (:mod:`exsce.env.robot_options`), put into copies of every world.
    """
    report_dir = report_dir.resolve()
    problems: list[str] = []
    patterns = []
    for n in names:
        try:
            patterns.append(re.compile(n))
        except re.error as exc:
            problems.append(f"--name {n!r}: not a regular expression ({exc})")
    tgts, bad = parse_targets(targets)
    problems += bad
    features, models, bad = classify_inputs(inputs)
    problems += bad
    bind, bad = find_binding(binding, inputs)
    problems += bad
    for w in worlds:
        if not w.is_file():
            problems.append(f"--world {w}: no such file")
    if timeout_s <= 0:
        problems.append(f"--timeout {timeout_s:g}: must be positive")
    files: dict[str, str] = {}
    scenarios: list[ScenarioRef] = []
    if models:
        try:
            gen = generated_features(models, plugins, max_scenarios)
        except ExsceError as exc:
            problems += [p.render() for p in exc.problems]
        else:
            files.update(gen)
            files["features/environment.py"] = ENVIRONMENT_PY
            for rel, text in sorted(gen.items()):
                if rel.endswith(".feature"):
                    scenarios += scenarios_in(report_dir / rel, text)
    for f in features:
        try:
            found = scenarios_in(f)
        except ExsceError as exc:
            problems += [p.render() for p in exc.problems]
            continue
        if not found:
            problems.append(f"{f}: no scenarios")
        steps = steps_dir(f)
        if steps is None:
            problems.append(f"{f}: no steps/ folder beside it or above it (behave needs its step definitions)")
        scenarios += found
    if patterns:
        scenarios = [s for s in scenarios if any(p.search(s.name) for p in patterns)]
    variant_worlds: list[Path] = []
    if bind is not None and variants:
        vfiles, variant_worlds, bad = floorplan_variants(bind, report_dir)
        problems += bad
        files.update(vfiles)
    if not scenarios and not problems:
        problems.append("no scenarios in the inputs" + (" whose name matches --name" if patterns else ""))
    given: list[Path | None] = [w.resolve() for w in worlds]
    all_worlds: list[Path | None] = [*given, *variant_worlds]
    if robot and bind is not None and not problems:
        copies, bad = with_robot_options(robot, bind, all_worlds or [None], files, report_dir)
        problems += bad
        all_worlds = list(copies)
    if problems:
        raise UsageError([Problem("", "", p) for p in problems])
    assert bind is not None
    return Sweep(
        report_dir=report_dir,
        binding=bind,
        targets=tgts,
        worlds=all_worlds or [None],
        scenarios=scenarios,
        files=files,
        cache_dir=cache_dir,
        timeout_s=timeout_s,
        robot=dict(robot or {}),
        given_worlds=[*given, *([None] if variant_worlds or not given else [])],
    )


def steps_dir(feature: Path) -> Path | None:
    """The ``steps/`` folder behave uses for ``feature``: beside it or in the nearest folder above."""
    for d in feature.parents:
        if (d / "steps").is_dir():
            return d / "steps"
    return None


def write_sweep(sweep: Sweep) -> list[Job]:
    """Write the sweep's files into the report folder; returns its jobs."""
    from exsce.output import write_tree

    write_tree(sweep.report_dir, sweep.files, prune=())
    (sweep.report_dir / "jobs").mkdir(parents=True, exist_ok=True)
    return sweep.jobs()
