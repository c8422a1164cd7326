"""Code shapes of the built-in solvers and the automatic choice between them.

* ``unrolled``: the algorithm lowered to straight-line, constant-folded C (:mod:`exsce.codegen.lower`);
  fastest on small models, but its size and build time grow faster than the number of joints.
* ``compact``: loops over ``static const`` model tables (:mod:`exsce.codegen.compact`); size linear in
  the number of joints, builds in about a second whatever the model.

``choose_shape(model, solver, "auto")`` picks, per solver, the unrolled shape up to the number of
degrees of freedom in :data:`UNROLLED_UP_TO` (the CRBA: up to a number of structurally non-zero entries of
M, :func:`mass_matrix_entries`; the Jacobian: up to a number of joints moving its end frame,
:func:`support_joints`, whatever the model's size) and the compact shape above it (floating bases and mimic
joints: always compact). The thresholds come from the measurements in ``docs/code-shapes.md`` and
``benchmarks/worst_bench.py``.
"""

from __future__ import annotations

from collections.abc import Mapping

from exsce.errors import UsageError
from exsce.model.index import RobotModel

SHAPES = ("unrolled", "compact")
REQUESTS = ("auto", *SHAPES)

#: "auto": the largest number of degrees of freedom for which the unrolled shape is chosen
#: (measured crossovers, docs/code-shapes.md).
UNROLLED_UP_TO: dict[str, int] = {
    "fpk": 32,
    "fvk": 32,
    "fak": 32,
    "rne": 30,
    "rne_fext": 30,
    "gravity": 45,
    "aba": 24,
    "crba": 24,  # a chain's; the CRBA counts the entries of M (CRBA_UNROLLED_ENTRIES)
    "jacobian": 100,  # joints moving the end frame, not the model's (JACOBIAN_UNROLLED_SUPPORT)
}
#: "auto" for the Jacobian: unrolled up to this many joints moving its end frame, in a model of any size (it visits
#: only them, and J's other columns are cleared by one loop since 2026-12-25; worst_bench models of 60 and 100 joints,
#: supports of 1-100 joints: unrolled 0.20-0.44x Pinocchio on every one, compact 0.28-0.57x; a 100-joint chain's
#: unrolled Jacobian: 58 KB of text, 3 s of -O2 build).
JACOBIAN_UNROLLED_SUPPORT = UNROLLED_UP_TO["jacobian"]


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
    mapping solver -> shape, unlisted ones "auto"), "auto" resolved by :data:`UNROLLED_UP_TO` (the
    Jacobian: by the joints moving ``end_frame``, default the model's)."""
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
    if solver == "crba":
        # the unrolled CRBA has one block per non-zero entry of M (a joint and each of its
        # ancestors): a branched tree of 30 joints has fewer of them than a 24-joint chain
        return "unrolled" if mass_matrix_entries(model) <= CRBA_UNROLLED_ENTRIES else "compact"
    if solver == "jacobian":
        return "unrolled" if support_joints(model, end_frame) <= JACOBIAN_UNROLLED_SUPPORT else "compact"
    return "unrolled" if model.dof <= UNROLLED_UP_TO.get(solver, 30) else "compact"


#: "auto" for crba: unrolled up to as many structurally non-zero lower-triangle entries of M as a
#: chain of UNROLLED_UP_TO["crba"] joints has (tree30 of benchmarks/scale_bench.py: compact CRBA
#: 0.66x Pinocchio, unrolled 0.31x).
CRBA_UNROLLED_ENTRIES = UNROLLED_UP_TO["crba"] * (UNROLLED_UP_TO["crba"] + 1) // 2


def mass_matrix_entries(model: RobotModel) -> int:
    """Structurally non-zero entries of the lower triangle of M: each joint with itself and its ancestors."""
    depth: dict[str, int] = {model.root: 0}
    entries = 0
    for j in model.joints:  # parents come first
        d = depth.get(j.parent, 0) + (1 if j.dof else 0)
        depth[j.child] = d
        entries += d if j.dof else 0
    return entries


def support_joints(model: RobotModel, end_frame: str | None = None) -> int:
    """The joints with a degree of freedom between the root and ``end_frame`` (default: the model's end frame,
    :func:`exsce.synth.solvers.default_end_frame`); an unknown frame counts every joint (its error is the
    solver's to report)."""
    from exsce.synth.solvers import default_end_frame

    name = end_frame or default_end_frame(model)
    try:
        body = model.frame(name).body
    except (KeyError, ValueError):
        return sum(1 for j in model.joints if j.dof)
    parent_joint = {j.child: j for j in model.joints}
    count = 0
    while body in parent_joint:
        j = parent_joint[body]
        count += 1 if j.dof else 0
        body = j.parent
    return count
