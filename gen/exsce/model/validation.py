"""A JSON-LD graph of a robot model validated into a :class:`LoadResult` (SHACL shapes, the graph
index, the forward-dynamics check), and where the embedded default robot lives. Below both
:mod:`exsce.model.api` (the entry points) and :mod:`exsce.model.prebuilt` (the embedded robot's
pre-built index, which this path rebuilds).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import unquote

from exsce.errors import ModelError, Problem, Severity
from exsce.model.index import RobotModel

if TYPE_CHECKING:
    from exsce.model.jsonld_loader import LoadedGraph
    from exsce.model.link_geometry import RobotGeometry

# rdflib, pySHACL and the graph index are imported where a JSON-LD graph is actually built:
# the embedded model loads from its pre-built index (exsce.model.prebuilt) without them.
#: The embedded default robot: Kinova Gen3 7-DoF (no vision module), see docs/models.md.
DEFAULT_MODEL_NAME = "kinova-gen3-7dof.json"


class LoadResult:
    """A validated model, the graph it came from and the warnings met on the way.

    ``graph`` may be given as a function that builds it: the embedded model comes from its
    pre-built index, and its RDF graph is parsed only if someone asks for it.
    """

    def __init__(
        self,
        model: RobotModel,
        graph: LoadedGraph | Callable[[], LoadedGraph],
        warnings: list[Problem] | None = None,
        geometry: RobotGeometry | None = None,
    ) -> None:
        self.model = model
        self._graph = graph
        self.warnings: list[Problem] = [] if warnings is None else warnings
        #: A URDF's link shapes beside the model (:mod:`exsce.model.link_geometry`); ``None`` for JSON-LD.
        self.geometry = geometry

    @property
    def graph(self) -> LoadedGraph:
        """The merged RDF graph of the model files, with provenance."""
        if callable(self._graph):
            self._graph = self._graph()
        return self._graph


def default_model_path() -> Path:
    """Path of the embedded default robot's JSON-LD file (inside the installed package)."""
    # = importlib.resources.files("exsce.model") / "default" / ..., whose machinery is slower to
    # import than the model is to load; exsce is installed as files (its C runtime must be).
    return Path(__file__).parent / "default" / DEFAULT_MODEL_NAME


def validate_graph(
    loaded: LoadedGraph,
    root: str | None,
    name: str | None,
    strict: bool,
    allow_reflections: bool = False,
    shapes: bool = True,
    allow_nonphysical_inertia: bool = False,
    urdf_namespace: str | None = None,
) -> LoadResult:
    """``loaded`` through the SHACL shapes (``shapes``) and the graph index into a model: errors raise
    :class:`~exsce.errors.ModelError`, ``strict`` makes the warnings errors too."""
    from exsce.model.graph_index import build_index
    from exsce.model.shacl import shacl_problems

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
            inertia_warnings=urdf_namespace is None,  # a URDF's reader has reported them (exsce.model.urdf)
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
    if urdf_ns is not None:
        return urdf_forward_dynamics_warnings(model, ", ".join(loaded.files), urdf_ns)
    from rdflib.term import URIRef

    from exsce.model.dynamics_check import forward_dynamics_problems

    iri_of = {b.name: b.iri for b in model.bodies}
    return forward_dynamics_problems(
        model,
        lambda j: (loaded.files_of(URIRef(j.iri)), j.iri),
        lambda b: loaded.compact(iri_of[b]),
    )


def urdf_forward_dynamics_warnings(model: RobotModel, file: str, ns: str) -> list[Problem]:
    """:func:`_forward_dynamics_warnings` of a model read from URDF file ``file`` (IRIs under ``ns``): joints
    and links named as the URDF names them (``joint 'j2'``, ``l2``). Needs no graph (the direct URDF route)."""
    from exsce.model.dynamics_check import forward_dynamics_problems

    iri_of = {b.name: b.iri for b in model.bodies}
    return forward_dynamics_problems(
        model,
        lambda j: (file, f"joint '{unquote(j.iri[len(ns) :])}'"),
        lambda b: unquote(iri_of[b][len(ns) :]),
    )


def _compacted(loaded: LoadedGraph, problems: list[Problem]) -> list[Problem]:
    """Problems with node IRIs written as in the model files (``rob:link1``)."""
    return [Problem(p.file, loaded.compact(p.node), loaded.compact_text(p.message), p.severity) for p in problems]


def load_jsonld_model(path: Path) -> LoadResult:
    """The embedded model's way through the JSON-LD path (rdflib, graph index), without the pre-built index."""
    from exsce.model.jsonld_loader import load_jsonld_files

    return validate_graph(load_jsonld_files([path]), None, None, False, shapes=False)
