"""The library boundary of :mod:`exsce.bdd`: load + validate criteria, render features and steps."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from exsce.bdd.extract import extract
from exsce.bdd.gherkin import Names, render_features
from exsce.bdd.loader import load_bdd_files
from exsce.bdd.model import MAX_SCENARIOS, Criteria
from exsce.bdd.registry import Registry, registry_with
from exsce.bdd.steps import render_step_module, step_patterns
from exsce.errors import ModelError, Problem, Severity
from exsce.model.jsonld_loader import LoadedGraph

#: Suffixes of the text syntax (everything else is read as JSON-LD).
TEXT_SUFFIXES = (".bdd", ".scene")


@dataclass
class Loaded:
    """Validated criteria with the graph they came from and the registry that reads them."""

    criteria: Criteria
    graph: LoadedGraph
    registry: Registry
    warnings: list[Problem]


def expand_paths(paths: Sequence[Path | str]) -> list[Path]:
    """Files as given; a folder stands for every ``*.json``/``.bdd`` file below it (sorted)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(x for x in p.rglob("*") if x.suffix in (".json", ".jsonld", ".bdd"))
        else:
            out.append(p)
    return out


def load_graph(paths: Sequence[Path | str]) -> LoadedGraph:
    """JSON-LD files and text-syntax files (``.bdd``) merged into one graph."""
    files = expand_paths(paths)
    text = [p for p in files if p.suffix in TEXT_SUFFIXES]
    jsonld = [p for p in files if p.suffix not in TEXT_SUFFIXES]
    if not files:
        raise ModelError([Problem("", "", "no model files given")])
    docs = []
    if text:
        from exsce.bdd.language import compile_files

        docs = compile_files(text)
    from exsce.bdd.loader import load_bdd_documents
    from exsce.model.jsonld_loader import read_json_file

    if not docs:
        return load_bdd_files(jsonld)
    return load_bdd_documents(docs + [(str(p), read_json_file(p)) for p in jsonld])


def load_criteria(
    paths: Sequence[Path | str],
    plugins: Sequence[Path | str] = (),
    shacl: bool = True,
    max_scenarios: int = MAX_SCENARIOS,
) -> Loaded:
    """Load, validate (SHACL + semantic checks) and extract; every error → one ModelError (a
    variation giving more than ``max_scenarios`` scenarios is one)."""
    from exsce.bdd.validate import semantic_problems, structural_problems

    registry = registry_with(plugins)
    graph = load_graph(paths)
    problems = list(graph.warnings)
    if shacl:
        problems += structural_problems(graph)
    if any(p.severity is Severity.ERROR for p in problems):
        raise ModelError([p for p in problems if p.severity is Severity.ERROR])
    crit, found = extract(graph, registry, max_scenarios)
    problems += found
    if not any(p.severity is Severity.ERROR for p in found):
        problems += semantic_problems(crit, graph, registry)
    errors = [p for p in problems if p.severity is Severity.ERROR]
    if errors:
        raise ModelError(sorted(set(errors)))
    return Loaded(crit, graph, registry, [p for p in problems if p.severity is not Severity.ERROR])


def feature_tree(loaded: Loaded, outline: bool = False) -> dict[str, str]:
    """Relative path -> text: the features and ``steps/exsce_steps.py``."""
    files, names = render_features(loaded.criteria, loaded.registry, outline)
    return {**files, "steps/exsce_steps.py": step_module(loaded, names)}


def step_module(loaded: Loaded, names: Names) -> str:
    """The step library for ``loaded`` (registry + the models' string templates)."""
    patterns = step_patterns(loaded.registry, [loaded.criteria])
    return render_step_module(patterns, names.prefix_table(), [str(p) for p in loaded.registry.plugins])
