"""Variations: seeded sampling of plan attributes from a ``.variation`` file (v1 and v2 attribute paths).

Values are in m for lengths and deg for angles unless a unit is written.  ``uniform([a, b, ...])`` picks one
listed value (as in the published tools), ``uniform(low=a, high=b)`` samples the interval,
``normal(mean=, std=[, min=, max=])`` is bounded by rejection, ``discrete([(p, v), ...])`` needs
probabilities summing to 1 (within 1e-9).  Variant i uses ``numpy.random.default_rng(seed + i)``; a variant
whose geometry is invalid is re-drawn from the same stream (up to ``attempts`` = :data:`ATTEMPTS` times).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exsce.env import plan as P
from exsce.env.geometry import LIMIT, build
from exsce.env.language import ANGLE_UNITS, LENGTH_UNITS, load_plan, parse, read_plan, syntax_of, where
from exsce.env.writer import write
from exsce.errors import ExsceError, ModelError, Problem, UsageError
from exsce.output import OutputTree

ATTEMPTS = 100
#: most variants one ``vary`` writes unless raised (``--max-variants``): the task list is held in memory
MAX_VARIANTS = 10_000
SUFFIX = {"v1": ".floorplan", "v2": ".fpm"}


@dataclass
class Draw:
    """One attribute to sample: where it is written, how to set it, its distribution."""

    node: str
    where: str
    kind: P.Kind
    setter: Any
    dist: Any


def _number(n: Any, kind: P.Kind, node: str, where_: str) -> float:
    table = LENGTH_UNITS if kind == "length" else ANGLE_UNITS
    unit = n.unit or ("m" if kind == "length" else "deg")
    if unit not in table:
        raise ModelError([Problem(where_, node, f"expected a {kind}, got unit '{unit}'")])
    value = float(n.value) * table[unit]
    if not abs(value) <= LIMIT:  # infinity (1e999) too
        msg = f"{n.value:g} {unit}: must be finite and at most {LIMIT:g} (m, rad) in magnitude"
        raise ModelError([Problem(where_, node, msg)])
    return value


def sample(d: Draw, rng: np.random.Generator) -> float:
    """One value of ``d`` (SI)."""
    dist, cls = d.dist, d.dist.__class__.__name__
    num = lambda n: _number(n, d.kind, d.node, d.where)  # noqa: E731
    if cls == "Choice":
        return num(dist.values[int(rng.integers(len(dist.values)))])
    if cls == "Uniform":
        return float(rng.uniform(num(dist.low), num(dist.high)))
    if cls == "Discrete":
        probs = np.array([float(p.prob) for p in dist.pairs])
        return num(dist.pairs[int(rng.choice(len(probs), p=probs / probs.sum()))].value)
    lo = num(dist.low) if dist.low else -math.inf
    hi = num(dist.high) if dist.high else math.inf
    for _ in range(10000):
        v = float(rng.normal(num(dist.mean), num(dist.std)))
        if lo <= v <= hi:
            return v
    raise ModelError([Problem(d.where, d.node, "normal distribution: bounds too narrow")])


def _check(dist: Any, kind: P.Kind, node: str, where_: str) -> None:
    cls = dist.__class__.__name__
    numbers = [*getattr(dist, "values", []), *(p.value for p in getattr(dist, "pairs", []))]
    numbers += [getattr(dist, a) for a in ("low", "high", "mean", "std") if getattr(dist, a, None) is not None]
    for n in numbers:
        _number(n, kind, node, where_)
    if cls == "Discrete":
        total = sum(float(p.prob) for p in dist.pairs)
        if not math.isclose(total, 1.0, rel_tol=0, abs_tol=1e-9) or any(float(p.prob) < 0 for p in dist.pairs):
            raise ModelError([Problem(where_, node, f"probabilities must be ≥ 0 and sum to 1, not {total:g}")])
    if cls == "Normal" and float(dist.std.value) < 0:
        raise ModelError([Problem(where_, node, "std must be ≥ 0")])
    if cls == "Uniform" and float(dist.high.value) < float(dist.low.value):
        raise ModelError([Problem(where_, node, "uniform: high < low")])


def _setter(obj: Any, attr: str) -> Any:
    def set_(value: float) -> None:
        setattr(obj, attr, value)

    return set_


def _pose_attr(path: list[str], pose: P.Pose, rot: str) -> tuple[Any, str, P.Kind] | None:
    if path[:1] == ["translation"] and len(path) == 2 and path[1] in "xyz":
        return pose, path[1], "length"
    if path == ["rotation"] or path == ["rotation", rot]:
        return pose, "angle", "angle"
    return None


def resolve(plan: P.Plan, target: str, path: list[str]) -> tuple[Any, str, P.Kind] | None:
    """(object, attribute, kind) that ``target`` + attribute ``path`` names, or None."""
    if not path and target in plan.variables:
        var = plan.variables[target]
        return var, "value", var.kind
    names = target.split(".")
    space = plan.space(names[0]) if len(names) <= 2 else None
    feature = None
    if space and len(names) == 2:
        feature = next((f for f in space.features if f.name == names[1]), None)
        space = None  # '<space>.<feature>' names the feature
    if len(names) == 1 and not space:
        feature = next((f for s in plan.spaces for f in s.features if f.name == target), None)
    opening = next((o for o in plan.openings if o.name == target), None) if len(names) == 1 else None
    p = path[1:] if path[:1] == ["location"] else path
    p = p[1:] if p[:1] == ["pose"] else p
    if space:
        if path in (["wall_thickness"], ["defaults", "wall", "thickness"]):
            return space, "thickness", "length"
        if path in (["wall_height"], ["defaults", "wall", "height"]):
            return space, "height", "length"
        if path[:1] == ["shape"] and len(path) == 2:
            return _shape_attr(space.shape, path[1])
        return _pose_attr(p, space.placement.pose, "z")
    if feature:
        if path == ["height"]:
            return feature, "height", "length"
        if path[:1] == ["shape"] and len(path) == 2:
            return _shape_attr(feature.shape, path[1])
        return _pose_attr(p, feature.pose, "z")
    if opening:
        if path == ["shape", "width"]:
            return opening, "width", "length"
        if path == ["shape", "height"]:
            return opening, "height", "length"
        return _pose_attr(p, opening.pose, "y")
    return None


def _shape_attr(shape: P.Shape, name: str) -> tuple[Any, str, P.Kind] | None:
    if isinstance(shape, P.Rectangle) and name in ("width", "length"):
        return shape, name, "length"
    if isinstance(shape, P.Circle) and name == "radius":
        return shape, "radius", "length"
    return None


def draws(plan: P.Plan, model: Any, file: str) -> list[Draw]:
    """The attributes a variation model samples, resolved against ``plan``."""
    out, problems = [], []
    for e in model.entries:
        entries = (
            [(e.target, a.path, a.distribution, a) for a in e.attributes]
            if hasattr(e, "attributes")
            else [(e.target, "", e.distribution, e)]
        )
        for target, path, dist, obj in entries:
            node = f"{target}.{path}" if path else target
            w = str(where(obj, file))
            found = resolve(plan, target, path.split(".") if path else [])
            if found is None:
                problems.append(Problem(w, node, "no such element or attribute in the plan"))
                continue
            o, attr, kind = found
            _check(dist, kind, node, w)
            out.append(Draw(node, w, kind, _setter(o, attr), dist))
    if problems:
        raise ModelError(problems)
    return out


def load_variation(path: Path) -> tuple[Path, Any]:
    """The imported plan's path and the parsed variation model."""
    model = parse("variation", path=path)
    plan_path = (path.parent / model.path).resolve()
    return plan_path, model


def variant_text(
    plan_path: Path, var_path: Path, seed: int, clip: bool = False, attempts: int = ATTEMPTS
) -> tuple[str, str]:
    """(file name, text) of the variant for ``seed`` (an integer >= 0); raises if no valid variant is found."""
    if seed < 0:
        raise UsageError(f"seed {seed}: a variant's seed is an integer >= 0")
    _, model = load_variation(var_path)
    rng = np.random.default_rng(seed)
    last: ExsceError | None = None
    for attempt in range(attempts):
        plan = load_plan(plan_path)
        for d in draws(plan, model, str(var_path)):
            d.setter(sample(d, rng))
        plan.name = f"{plan.name}_{seed}"
        header = f"// Variant of {plan_path.name} by {var_path.name}, seed {seed} (attempt {attempt + 1})"
        text = write(plan, header)
        try:
            build(read_plan(text, plan.name, plan.syntax), clip_openings=clip)
        except ExsceError as exc:
            last = exc
            continue
        return plan.name + SUFFIX[plan.syntax], text
    assert last is not None
    raise ModelError(
        [Problem(str(var_path), f"seed {seed}", f"no valid variant in {attempts} draws; last: {last.render(3)}")]
    )


def variation_draws(var_path: Path) -> dict[str, Draw]:
    """The attributes ``var_path`` varies, by node (``kitchen.shape.width``), resolved against its plan."""
    plan_path, model = load_variation(var_path)
    return {d.node: d for d in draws(load_plan(plan_path), model, str(var_path))}


def draw_bounds(d: Draw) -> tuple[str, tuple[float, ...]]:
    """A draw's distribution as (kind, SI numbers): ("uniform", (low, high)), ("choice", values),
    ("normal", (mean, std, low, high): ±inf where unbounded)."""
    dist, cls = d.dist, d.dist.__class__.__name__
    num = lambda n: _number(n, d.kind, d.node, d.where)  # noqa: E731
    if cls == "Choice":
        return "choice", tuple(num(v) for v in dist.values)
    if cls == "Uniform":
        return "uniform", (num(dist.low), num(dist.high))
    if cls == "Discrete":
        return "choice", tuple(num(p.value) for p in dist.pairs)
    lo = num(dist.low) if dist.low else -math.inf
    hi = num(dist.high) if dist.high else math.inf
    return "normal", (num(dist.mean), num(dist.std), lo, hi)


def variant_with(var_path: Path, values: dict[str, float], name: str, clip: bool = False) -> tuple[str, str]:
    """(file name, text) of the plan of ``var_path`` with the attributes ``values`` (node -> SI value) set and every
    other attribute as the plan has it, named ``name``; ModelError when that geometry is invalid."""
    plan_path, model = load_variation(var_path)
    plan = load_plan(plan_path)
    for d in draws(plan, model, str(var_path)):
        if d.node in values:
            d.setter(float(values[d.node]))
    plan.name = name
    text = write(plan, f"// Variant of {plan_path.name} by {var_path.name}: {', '.join(sorted(values))} set")
    build(read_plan(text, plan.name, plan.syntax), clip_openings=clip)
    return plan.name + SUFFIX[plan.syntax], text


Task = tuple[Path, Path, int, bool, bool, int]
Files = dict[str, str | bytes]


def _job(args: Task) -> Files:
    """The files of one variant: ``<plan>_<seed>.<ext>`` and, with ``do_build``, its artefacts in ``<plan>_<seed>/``."""
    plan_path, var_path, seed, do_build, clip, attempts = args
    name, text = variant_text(plan_path, var_path, seed, clip, attempts)
    files: Files = {name: text}
    if do_build:
        from exsce.env.outputs import output_files

        plan = read_plan(text, name, syntax_of(Path(name)))
        stem = Path(name).stem
        files |= {f"{stem}/{rel}": data for rel, data in output_files(build(plan, clip_openings=clip)).items()}
    return files


def _run(tasks: list[Task], workers: int, consume: Callable[[Files], None]) -> None:
    """``consume`` the files of every task, in order."""
    if workers == 1 or len(tasks) == 1:
        for t in tasks:
            consume(_job(t))
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)))
    try:
        for files in pool.map(_job, tasks):
            consume(files)
    finally:  # on a failure, drop the variants not started yet and wait for the running ones
        pool.shutdown(wait=True, cancel_futures=True)


def vary(
    plan_path: Path,
    var_path: Path,
    seed: int,
    n: int,
    out: Path,
    jobs: int = 0,
    do_build: bool = False,
    clip: bool = False,
    attempts: int = ATTEMPTS,
    max_variants: int = MAX_VARIANTS,
) -> list[str]:
    """Write ``n`` variants (seeds ``seed .. seed+n-1``) into ``out``, in parallel; all of them or none.

    A variant's artefact folder (``do_build``) is owned by this generation: files an earlier build
    wrote there that are not generated now are removed, unless changed since (:mod:`exsce.output`).
    More than ``max_variants`` is refused before any work.
    """
    if n > max_variants:
        raise UsageError(f"-n {n}: more than {max_variants} variants (raise the limit with --max-variants)")
    imported, model = load_variation(var_path)
    if imported != plan_path.resolve():
        raise UsageError(f"{var_path}: imports {imported.name}, not {plan_path.name}")
    draws(load_plan(plan_path), model, str(var_path))  # report bad attributes once, before any work
    if n < 1:
        raise UsageError("-n must be at least 1")
    if attempts < 1:
        raise UsageError("--attempts must be at least 1")
    if seed < 0:
        raise UsageError(f"--seed {seed}: must be >= 0 (variant i uses seed + i)")
    written: list[str] = []

    def consume(files: Files) -> None:
        written.extend(str(tree.add(rel, data)) for rel, data in files.items())
        if do_build:
            tree.prune.add(Path(next(iter(files))).stem)

    # all or nothing: every file is staged beside its place and renamed into place at the end
    with OutputTree(out, prune=()) as tree:
        tasks = [(plan_path, var_path, seed + i, do_build, clip, attempts) for i in range(n)]
        _run(tasks, jobs or os.cpu_count() or 1, consume)
    return written
