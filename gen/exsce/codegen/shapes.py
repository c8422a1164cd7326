"""Code shapes of the built-in solvers and the automatic choice between them.

* ``unrolled``: the algorithm lowered to straight-line, constant-folded C (:mod:`exsce.codegen.lower`);
  fastest on small models, but its size and build time grow faster than the number of joints.
* ``compact``: loops over ``static const`` model tables (:mod:`exsce.codegen.compact`); size linear in
  the number of joints, builds in about a second whatever the model.

``choose_shape(model, solver, "auto")`` picks, per solver, the unrolled shape up to the number of
degrees of freedom in :data:`UNROLLED_UP_TO` (the CRBA: by the structurally non-zero entries of M and
their mean depth, :func:`crba_unrolled`) and the compact shape above it (floating bases and mimic joints: always
compact). The thresholds come from the measurements in ``docs/code-shapes.md`` and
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
    "crba": 16,  # a chain's; the CRBA goes by the entries of M and their mean depth (crba_unrolled)
    "jacobian": 45,
}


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


def choose_shape(model: RobotModel, solver: str, requested: str | Mapping[str, str] = "auto") -> str:
    """The code shape of ``solver`` for ``model``: ``requested`` (a shape for all solvers, or a
    mapping solver -> shape, unlisted ones "auto"), "auto" resolved by :data:`UNROLLED_UP_TO`."""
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
        return "unrolled" if crba_unrolled(mass_matrix_entries(model), model.dof) else "compact"
    return "unrolled" if model.dof <= UNROLLED_UP_TO.get(solver, 30) else "compact"


#: "auto" for crba, in structurally non-zero entries ``E`` of M's lower triangle (each joint with itself and
#: its ancestors): the unrolled CRBA carries each joint's F = IC S up to the root, one wrench transform per
#: entry, the compact one computes each entry as one 6-vector dot product, so the choice goes by the mean
#: depth E / dof. Unrolled when E <= CRBA_ALWAYS_UNROLLED (small models, where folding the model's
#: constants wins even on a chain: 16 joints 0.30x Pinocchio vs compact 0.37x), or when
#: E <= CRBA_MEAN_DEPTH * dof and E <= CRBA_MAX_ENTRIES (the code size: 469 entries, a 100-joint bushy tree,
#: are 145 KB of text built in 7 s of CPU at -O3). Measured in docs/code-shapes.md (2026-12-25).
CRBA_ALWAYS_UNROLLED = 150
CRBA_MEAN_DEPTH = 5.5
CRBA_MAX_ENTRIES = 480


def crba_unrolled(entries: int, dof: int) -> bool:
    """Whether "auto" gives the CRBA of a model with ``entries`` structurally non-zero entries in the lower
    triangle of M and ``dof`` degrees of freedom the unrolled shape."""
    return entries <= CRBA_ALWAYS_UNROLLED or (entries <= CRBA_MEAN_DEPTH * dof and entries <= CRBA_MAX_ENTRIES)


def mass_matrix_entries(model: RobotModel) -> int:
    """Structurally non-zero entries of the lower triangle of M: each joint with itself and its ancestors."""
    depth: dict[str, int] = {model.root: 0}
    entries = 0
    for j in model.joints:  # parents come first
        d = depth.get(j.parent, 0) + (1 if j.dof else 0)
        depth[j.child] = d
        entries += d if j.dof else 0
    return entries
