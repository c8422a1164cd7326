"""The model stage's public entry points: files in, validated :class:`RobotModel` out."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from rdflib.term import URIRef

from exsce.errors import ModelError, Problem, Severity
from exsce.model.dynamics_check import forward_dynamics_problems
from exsce.model.graph_index import build_index
from exsce.model.index import RobotModel
from exsce.model.jsonld_export import model_to_jsonld
from exsce.model.jsonld_loader import LoadedGraph, load_jsonld_documents, load_jsonld_files
from exsce.model.shacl import shacl_problems
from exsce.model.urdf import read_urdf

#: The embedded default robot: Kinova Gen3 7-DoF (no vision module), see docs/models.md.
DEFAULT_MODEL_NAME = "kinova-gen3-7dof.json"


@dataclass
class LoadResult:
    """A validated model, the graph it came from and the warnings met on the way."""

    model: RobotModel
    graph: LoadedGraph
    warnings: list[Problem] = field(default_factory=list)


def default_model_path() -> Path:
    """Path of the embedded default robot's JSON-LD file (inside the installed package)."""
    return Path(str(resources.files("exsce.model").joinpath("default", DEFAULT_MODEL_NAME)))


def _validate(
    loaded: LoadedGraph,
    root: str | None,
    name: str | None,
    strict: bool,
    allow_reflections: bool = False,
    shapes: bool = True,
    allow_nonphysical_inertia: bool = False,
    urdf_namespace: str | None = None,
) -> LoadResult:
    problems = shacl_problems(loaded.graph, loaded.files_of) if shapes else []
    errors = [p for p in problems if p.severity is Severity.ERROR]
    if errors:
        raise ModelError(_compacted(loaded, errors))
    try:
        model, warnings = build_index(
            loaded,
            root=root,
            name=name,
            allow_reflections=allow_reflections,
            allow_nonphysical_inertia=allow_nonphysical_inertia,
        )
    except ModelError as exc:
        raise ModelError(_compacted(loaded, exc.problems)) from None
    warnings += _forward_dynamics_warnings(loaded, model, urdf_namespace)
    warnings = loaded.warnings + _compacted(loaded, problems + warnings)
    if strict and warnings:
        raise ModelError([Problem(p.file, p.node, p.message) for p in warnings])
    return LoadResult(model, loaded, warnings)


def _forward_dynamics_warnings(loaded: LoadedGraph, model: RobotModel, urdf_ns: str | None) -> list[Problem]:
    """A warning per joint about whose axis the moved bodies have no inertia (ABA undefined).

    ``urdf_ns``: the graph was imported from a URDF with this namespace; name its joints
    and links as the URDF does (``joint 'j2'``, ``l2``).
    """
    iri_of = {b.name: b.iri for b in model.bodies}
    if urdf_ns is not None:
        ns = urdf_ns
        return forward_dynamics_problems(
            model,
            lambda j: (", ".join(loaded.files), f"joint '{unquote(j.iri[len(ns) :])}'"),
            lambda b: unquote(iri_of[b][len(ns) :]),
        )
    return forward_dynamics_problems(
        model,
        lambda j: (loaded.files_of(URIRef(j.iri)), j.iri),
        lambda b: loaded.compact(iri_of[b]),
    )


def _compacted(loaded: LoadedGraph, problems: list[Problem]) -> list[Problem]:
    """Problems with node IRIs written as in the model files (``rob:link1``)."""
    return [Problem(p.file, loaded.compact(p.node), loaded.compact_text(p.message), p.severity) for p in problems]


def load_model(
    files: Sequence[Path] = (),
    urdf: Path | None = None,
    root: str | None = None,
    name: str | None = None,
    strict: bool = False,
    snap: float | None = None,
    allow_reflections: bool = False,
    shapes: bool | None = None,
    allow_nonphysical_inertia: bool = False,
) -> LoadResult:
    """Load, validate and index a robot model.

    ``files``: JSON-LD files composing one model; ``urdf``: a URDF file instead (read
    into the same comp-rob2b graph); neither: the embedded default robot. ``root`` picks
    the root body or frame; ``strict`` turns warnings into errors; ``snap`` rounds URDF
    angles near multiples of π/2 (see :func:`exsce.model.urdf.read_urdf`);
    ``allow_reflections`` accepts improper direction cosines (det −1) with a warning.
    ``allow_nonphysical_inertia`` accepts inertias whose principal moments break the
    triangle inequality, with a warning. ``shapes`` runs the SHACL shapes; by default
    it does for JSON-LD files, not for the embedded robot (it ships validated) nor for
    URDF input (exsce writes that graph itself); the test suite checks both.
    """
    if urdf is not None and files:
        raise ModelError("give either JSON-LD model files or one URDF file, not both")
    if urdf is not None:
        imported = read_urdf(urdf, snap=snap, allow_nonphysical_inertia=allow_nonphysical_inertia)
        if strict and imported.warnings:
            raise ModelError([Problem(p.file, p.node, p.message) for p in imported.warnings])
        document = model_to_jsonld(imported.model, imported.namespace, label=imported.label)
        # The graph is exsce's own export of values the URDF reader checked; the test
        # suite proves such exports pass the shapes, so they are not run again here.
        result = load_documents(
            [(str(urdf), document)],
            root=root,
            name=name or imported.model.name,
            strict=strict,
            shapes=bool(shapes),
            allow_nonphysical_inertia=allow_nonphysical_inertia,
            _urdf_namespace=imported.namespace,
        )
        result.warnings[:0] = imported.warnings
        return result
    paths = list(files) or [default_model_path()]
    loaded = load_jsonld_files(paths, strict=strict)
    run_shapes = bool(files) if shapes is None else shapes
    return _validate(loaded, root, name, strict, allow_reflections, run_shapes, allow_nonphysical_inertia)


def load_documents(
    docs: Sequence[tuple[str, Any]],
    root: str | None = None,
    name: str | None = None,
    strict: bool = False,
    allow_reflections: bool = False,
    shapes: bool = True,
    allow_nonphysical_inertia: bool = False,
    _urdf_namespace: str | None = None,
) -> LoadResult:
    """Like :func:`load_model` for JSON-LD documents already in memory (``(name, object)`` pairs)."""
    loaded = load_jsonld_documents(docs, strict=strict)
    return _validate(loaded, root, name, strict, allow_reflections, shapes, allow_nonphysical_inertia, _urdf_namespace)


def load_default_model() -> RobotModel:
    """The embedded Kinova Gen3 7-DoF model."""
    return load_model().model
