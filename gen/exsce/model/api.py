"""The model stage's public entry points: files in, validated :class:`RobotModel` out."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from exsce.errors import ModelError, Problem, UsageError
from exsce.model.index import RobotModel
from exsce.model.prebuilt import load_prebuilt
from exsce.model.validation import LoadResult, default_model_path, validate_graph
from exsce.model.validation import load_jsonld_model as load_jsonld_model  # part of this entry point's API

if TYPE_CHECKING:
    from exsce.model.jsonld_loader import LoadedGraph

# rdflib, pySHACL and the graph index are imported where a JSON-LD graph is actually built:
# the embedded model loads from its pre-built index (exsce.model.prebuilt) without them.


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
    floating_base: bool = False,
    mimic: str = "constraint",
    package_path: Sequence[Path | str] = (),
    planar_base: bool = False,
    via_graph: bool = False,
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
    A URDF reaches the index directly from the URDF reader (no JSON-LD graph: the model-level
    checks are the reader's and :func:`~exsce.model.tree.assemble_tree`'s) unless ``shapes``,
    ``root`` or ``via_graph`` asks for the graph: then its JSON-LD translation goes through
    rdflib and the graph index as a JSON-LD model does (``exsce-gen validate --urdf``). Both
    routes give the same model, warnings and errors (``tests/test_urdf_direct.py``); on the
    direct route :attr:`LoadResult.graph` is built when first asked for.
    ``floating_base`` puts the model on a free-flyer (:func:`exsce.model.floating.with_floating_base`);
    ``mimic="independent"`` gives every mimic joint its own coordinate, with a warning
    (:func:`exsce.model.floating.with_independent_mimic`); the default ``"constraint"`` keeps them.
    ``planar_base`` puts the model on a mobile base of x, y, yaw joints
    (:func:`exsce.model.planar.with_planar_base`; not with ``floating_base``).
    ``package_path``: URDF only, directories searched for ``package://`` meshes before
    ``$ROS_PACKAGE_PATH``; the URDF's shapes are :attr:`LoadResult.geometry` (never needed to load).
    """
    if mimic not in MIMIC_MODES:
        raise UsageError(f"mimic: {mimic!r} is not one of {', '.join(MIMIC_MODES)}")
    if planar_base and floating_base:
        raise UsageError("planar_base and floating_base (--planar-base, --floating-base) cannot go together")
    if package_path and urdf is None:
        raise UsageError("package_path (--package-path) applies to URDF input only")
    result = _load_model(
        files,
        urdf,
        root,
        name,
        strict,
        snap,
        allow_reflections,
        shapes,
        allow_nonphysical_inertia,
        package_path,
        via_graph,
    )
    return _closed_world(result, floating_base, mimic, strict, planar_base)


def _closed_world(
    result: LoadResult, floating_base: bool, mimic: str, strict: bool, planar_base: bool = False
) -> LoadResult:
    """Apply the floating-base, planar-base and mimic decisions to a loaded model."""
    if not (floating_base or planar_base) and (mimic == "constraint" or not result.model.mimic_joints()):
        return result
    from exsce.model.floating import independent_mimic_warnings, with_floating_base, with_independent_mimic

    model = result.model
    warnings = list(result.warnings)
    if mimic == "independent":
        where = ", ".join(model.sources) or "<model>"
        extra = independent_mimic_warnings(model, lambda j: (where, f"joint '{j.name}'"))
        if strict and extra:
            raise ModelError([Problem(p.file, p.node, p.message) for p in extra])
        warnings += extra
        model = with_independent_mimic(model)
    if floating_base:
        model = with_floating_base(model)
    if planar_base:
        from exsce.model.planar import with_planar_base

        model = with_planar_base(model)
    return LoadResult(model, result._graph, warnings, result.geometry)


#: The ways to read a mimic joint: the URDF constraint (no coordinate of its own) or its own coordinate.
MIMIC_MODES = ("constraint", "independent")


def _load_model(
    files: Sequence[Path],
    urdf: Path | None,
    root: str | None,
    name: str | None,
    strict: bool,
    snap: float | None,
    allow_reflections: bool,
    shapes: bool | None,
    allow_nonphysical_inertia: bool,
    package_path: Sequence[Path | str] = (),
    via_graph: bool = False,
) -> LoadResult:
    if urdf is not None and files:
        raise ModelError("give either JSON-LD model files or one URDF file, not both")
    if urdf is not None:
        return _load_urdf(urdf, root, name, strict, snap, shapes, allow_nonphysical_inertia, package_path, via_graph)
    if not files and not shapes and root is None and name is None:
        fast = _load_embedded(strict or allow_reflections or allow_nonphysical_inertia)
        if fast is not None:
            return fast
    from exsce.model.jsonld_loader import load_jsonld_files

    paths = list(files) or [default_model_path()]
    loaded = load_jsonld_files(paths, strict=strict)
    run_shapes = bool(files) if shapes is None else shapes
    return validate_graph(loaded, root, name, strict, allow_reflections, run_shapes, allow_nonphysical_inertia)


def _load_urdf(
    urdf: Path,
    root: str | None,
    name: str | None,
    strict: bool,
    snap: float | None,
    shapes: bool | None,
    allow_nonphysical_inertia: bool,
    package_path: Sequence[Path | str],
    via_graph: bool,
) -> LoadResult:
    """A URDF file, directly (the reader's model) or through its JSON-LD graph (see :func:`load_model`)."""
    from exsce.model.urdf import read_urdf

    imported = read_urdf(
        urdf, snap=snap, allow_nonphysical_inertia=allow_nonphysical_inertia, package_path=package_path
    )
    if strict and imported.warnings:
        raise ModelError([Problem(p.file, p.node, p.message) for p in imported.warnings])
    model = replace(imported.model, name=name) if name else imported.model

    def graph_route() -> LoadResult:
        from exsce.model.jsonld_export import model_to_jsonld

        document = model_to_jsonld(imported.model, imported.namespace, label=imported.label)
        # The graph is exsce's own export of values the URDF reader checked; the test
        # suite proves such exports pass the shapes, so they are not run again here.
        return load_documents(
            [(str(urdf), document)],
            root=root,
            name=model.name,
            strict=strict,
            shapes=bool(shapes),
            allow_nonphysical_inertia=allow_nonphysical_inertia,
            _urdf_namespace=imported.namespace,
        )

    if via_graph or shapes or root is not None:
        result = graph_route()
        result.warnings[:0] = imported.warnings
    else:
        from exsce.model.validation import urdf_forward_dynamics_warnings

        warnings = urdf_forward_dynamics_warnings(model, str(urdf), imported.namespace)
        if strict and warnings:
            raise ModelError([Problem(p.file, p.node, p.message) for p in warnings])
        result = LoadResult(model, lambda: graph_route().graph, imported.warnings + warnings)
    result.geometry = imported.geometry
    return result


def _load_embedded(options: bool) -> LoadResult | None:
    """The embedded model from its pre-built index, or ``None`` when the JSON-LD path must run.

    The index holds what that path gives with default options. ``options``: ``strict`` or an
    ``allow_*`` flag is set; these only turn warnings into errors or errors into warnings,
    so they change nothing for a model that loads without warnings.
    """
    path = default_model_path()
    prebuilt = load_prebuilt(path)
    if prebuilt is None:
        return None
    model, warnings = prebuilt
    if warnings and options:
        return None

    def graph() -> LoadedGraph:
        from exsce.model.jsonld_loader import load_jsonld_files

        return load_jsonld_files([path])

    return LoadResult(model, graph, warnings)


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
    from exsce.model.jsonld_loader import load_jsonld_documents

    loaded = load_jsonld_documents(docs, strict=strict)
    return validate_graph(
        loaded, root, name, strict, allow_reflections, shapes, allow_nonphysical_inertia, _urdf_namespace
    )


def load_default_model() -> RobotModel:
    """The embedded Kinova Gen3 7-DoF model."""
    return load_model().model
