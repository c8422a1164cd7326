"""Code shapes of the built-in solvers and the automatic choice between them.

* ``unrolled``: the algorithm lowered to straight-line, constant-folded C (:mod:`exsce.codegen.lower`);
  fastest on small models, but its size and build time grow faster than the number of joints.
* ``compact``: loops over ``static const`` model tables (:mod:`exsce.codegen.compact`); size linear in
  the number of joints, builds in about a second whatever the model.

``choose_shape(model, solver, "auto")`` picks, per solver, the shape the cost model of
:mod:`exsce.codegen.shape_cost` predicts faster from the model's structure (degrees of freedom, non-zeros
of M, the end frame's support), the unrolled one only within a build-time budget and up to 45 degrees of
freedom (floating bases and mimic joints: always compact). The model is calibrated by
``benchmarks/worst_bench.py`` runs (``benchmarks/fit_shape_cost.py``, ``docs/code-shapes.md``).
"""

from __future__ import annotations

from collections.abc import Mapping

from exsce.codegen.shape_cost import structure, unrolled_pays
from exsce.errors import UsageError
from exsce.model.index import RobotModel

SHAPES = ("unrolled", "compact")
REQUESTS = ("auto", *SHAPES)


def parse_shape(text: str) -> str | dict[str, str]:
    """The ``--code-shape`` value: ``auto``, ``unrolled``, ``compact`` or ``SOLVER=SHAPE,...``
    (unlisted solvers: auto). A :class:`UsageError` names what is wrong."""
    from exsce.synth.solvers import SOLVERS

    text = text.strip()
    if "=" not in text:
        if text not in REQUESTS:
            raise UsageError(
                f"--code-shape: unknown shape {text!r} (choose from {', '.join(REQUESTS)} or SOLVER=SHAPE,...)"
            )
        return text
    out: dict[str, str] = {}
    for item in text.split(","):
        solver, sep, shape = (part.strip() for part in item.partition("="))
        if not sep or not solver or not shape:
            raise UsageError(f"--code-shape: {item!r} is not SOLVER=SHAPE")
        if solver not in SOLVERS:
            raise UsageError(f"--code-shape: unknown solver {solver!r} (choose from {', '.join(SOLVERS)})")
        if shape not in REQUESTS:
            raise UsageError(f"--code-shape: unknown shape {shape!r} for {solver} (choose from {', '.join(REQUESTS)})")
        if solver in out:
            raise UsageError(f"--code-shape: {solver} is given twice")
        out[solver] = shape
    return out


def choose_shape(
    model: RobotModel, solver: str, requested: str | Mapping[str, str] = "auto", end_frame: str | None = None
) -> str:
    """The code shape of ``solver`` for ``model``: ``requested`` (a shape for all solvers, or a
    mapping solver -> shape, unlisted ones "auto"), "auto" resolved by the cost model
    (:func:`exsce.codegen.shape_cost.unrolled_pays`; ``end_frame``: the Jacobian's, default the solvers')."""
    want = requested.get(solver, "auto") if isinstance(requested, Mapping) else requested
    if want not in REQUESTS:
        raise UsageError(f"unknown code shape {want!r} (choose from {', '.join(REQUESTS)})")
    special = model.is_floating or bool(model.mimic_joints())
    if want == "unrolled" and special:
        what = "a floating base" if model.is_floating else "mimic joints"
        raise UsageError(
            f"{model.name}: the unrolled code shape does not support {what} ({solver}); "
            "use --code-shape compact or auto"
        )
    if want != "auto":
        return want
    if special:
        return "compact"
    return "unrolled" if unrolled_pays(structure(model, end_frame), solver) else "compact"
