"""The cost model behind code shape ``auto``: predicted run and build time from a model's structure.

Per solver and code shape, the run time in ns is a linear function of the model's structure
(:func:`features`: degrees of freedom, structurally non-zero entries of M — the sum of every joint's
depth — and, for the Jacobian, the end frame's support); so is the build time of the unrolled file in
seconds. ``auto`` takes the unrolled shape where it is predicted faster, builds within
:data:`BUILD_BUDGET_S` and the model has at most :data:`UNROLLED_MAX_DOF` degrees of freedom (the
Jacobian: :data:`UNROLLED_MAX_SUPPORT` joints moving its end frame; below :data:`CALIBRATED_FROM_DOF`, always).
The CRBA goes by a measured boundary in the same terms instead (:func:`crba_unrolled`).

The tables are fitted by ``benchmarks/fit_shape_cost.py`` (least squares on the relative error) from
``benchmarks/data/shape_calibration.json``: random trees of 10-45 joints in six families, each measured
in both shapes by ``benchmarks/worst_bench.py`` (2-core AMD EPYC Zen 3, gcc 12 -O3). The absolute
figures are that machine's; only their comparison decides. ``fit_shape_cost.py --check`` (run by the
tests) fails when these tables are not the fit of the committed data.
"""

from __future__ import annotations

from dataclasses import dataclass

from exsce.model.index import RobotModel

#: Above this many degrees of freedom ``auto`` never unrolls: the calibration stops there, and the
#: unrolled files of the heavier solvers already build for 10-25 s each at 45 joints.
UNROLLED_MAX_DOF = 45

#: ... except the Jacobian, which is capped by the joints moving its end frame, in a model of any size:
#: the unrolled code visits only them and clears J's other columns by one loop (worst_bench models of 60 and
#: 100 joints with supports of 1-100 joints: unrolled 0.20-0.44x Pinocchio on every one, compact 0.28-0.57x;
#: a 100-joint chain's unrolled Jacobian is 58 KB of text and builds in 3 s).
UNROLLED_MAX_SUPPORT = 100

#: The smallest models of the calibration: below them the linear fits are not extrapolated and ``auto``
#: unrolls every solver (models of that size are where the unrolled shape is strongest, the Gen3's 7
#: joints 0.1-0.3x Pinocchio against the compact shape's 0.3-0.8x).
CALIBRATED_FROM_DOF = 10

#: The longest build (``-O3``, one core, seconds on the calibration machine) ``auto`` accepts for one
#: unrolled solver file; a slower one is compact even where unrolled would run faster.
BUILD_BUDGET_S = 6.0


#: The CRBA's boundary, in structurally non-zero entries ``E`` of M's lower triangle: the unrolled CRBA
#: carries each joint's F = IC S up to the root, one wrench transform per entry, the compact one computes
#: each entry as one 6-vector dot product, so the choice goes by the mean depth E / dof. Unrolled when
#: E <= CRBA_ALWAYS_UNROLLED (small models, where folding the model's constants wins even on a chain: 15
#: joints, 120 entries, 0.25x Pinocchio vs compact 0.45x; lowered from 150 after a quiet rerun of the worst
#: cases: 20-joint branched trees of 113-146 entries, mean depth 5.7-7.3, were 0.54-0.58x unrolled and
#: 0.44-0.45x compact), or when E <= CRBA_MEAN_DEPTH * dof and E <= CRBA_MAX_ENTRIES
#: (the code size: 469 entries, a 100-joint bushy tree, are 145 KB of text built in 7 s of CPU at -O3), in a
#: model of any size. Measured on 23 random trees of 10-100 joints in both shapes after the unrolled CRBA
#: began clearing M by one memset (docs/code-shapes.md); a union of two half-planes in (dof, E), which the
#: linear fit below cannot draw, so it decides the CRBA until a calibration run covers 60-100 joints
#: (the fitted CRBA tables are kept for comparison: ``fit_shape_cost.py`` prints both).
CRBA_ALWAYS_UNROLLED = 100
CRBA_MEAN_DEPTH = 5.5
CRBA_MAX_ENTRIES = 480


def crba_unrolled(entries: int, dof: int) -> bool:
    """Whether ``auto`` unrolls the CRBA of a model with ``entries`` structurally non-zero entries in the
    lower triangle of M and ``dof`` degrees of freedom."""
    return entries <= CRBA_ALWAYS_UNROLLED or (entries <= CRBA_MEAN_DEPTH * dof and entries <= CRBA_MAX_ENTRIES)


@dataclass(frozen=True)
class Structure:
    """What the cost model reads off a tree (depths counted in degrees of freedom)."""

    dof: int
    max_depth: int
    end_depth: int
    mass_entries: int
    branch_points: int
    leaves: int


def structure(model: RobotModel, end_frame: str | None = None) -> Structure:
    """The structure of ``model``; ``end_depth`` of ``end_frame``'s body (default: the solvers' end frame)."""
    from exsce.synth.solvers import default_end_frame

    depth: dict[str, int] = {model.root: 0}
    children: dict[str, int] = {}
    entries = 0
    for j in model.joints:  # parents come first
        d = depth.get(j.parent, 0) + j.dof
        depth[j.child] = d
        entries += d if j.dof else 0
        children[j.parent] = children.get(j.parent, 0) + 1
    try:
        end_depth = depth[model.frame(end_frame or default_end_frame(model)).body]
    except (KeyError, ValueError):  # an unknown end frame: the solver reports it; count every joint here
        end_depth = model.dof
    return Structure(
        dof=model.dof,
        max_depth=max(depth.values()),
        end_depth=end_depth,
        mass_entries=entries,
        branch_points=sum(1 for c in children.values() if c > 1),
        leaves=sum(1 for b in model.bodies if b.name not in children),
    )


def features(s: Structure, solver: str) -> tuple[float, ...]:
    """The terms the costs of ``solver`` are linear in: 1, dof, and the end frame's support (Jacobian)
    or the non-zeros of M (every other solver: the work along the supports)."""
    return (1.0, float(s.dof), float(s.end_depth if solver == "jacobian" else s.mass_entries))


# fitted by benchmarks/fit_shape_cost.py from benchmarks/data/shape_calibration.json (do not edit by hand)
RUN_NS: dict[str, dict[str, tuple[float, ...]]] = {
    "fpk": {"unrolled": (-24.9, 12.45, 0.36), "compact": (-60.07, 25.51, -0.16)},
    "fvk": {"unrolled": (-0.81, 6.02, 0.41), "compact": (-43.96, 20.69, -0.01)},
    "fak": {"unrolled": (-16.92, 7.47, 0.81), "compact": (-70.22, 31.68, -0.28)},
    "rne": {"unrolled": (-147.03, 25.2, 2.36), "compact": (-67.11, 60.76, 0.11)},
    "rne_fext": {"unrolled": (-116.58, 23.96, 1.97), "compact": (-107.34, 67.7, 0.08)},
    "gravity": {"unrolled": (-39.51, 11.27, 0.18), "compact": (-56.47, 38.22, 0.28)},
    "aba": {"unrolled": (-304.89, 51.35, 5.36), "compact": (-300.09, 148.4, -0.97)},
    "crba": {"unrolled": (-162.79, 12.4, 5.23), "compact": (-150.2, 50.33, 1.15)},
    "jacobian": {"unrolled": (-12.82, 1.22, 10.5), "compact": (-19.77, 1.83, 25.6)},
}
BUILD_S: dict[str, tuple[float, ...]] = {
    "fpk": (0.021, 0.023, 0.0),
    "fvk": (0.091, 0.009, 0.0),
    "fak": (-0.001, 0.018, 0.0),
    "rne": (0.158, 0.017, 0.003),
    "rne_fext": (0.015, 0.026, 0.003),
    "gravity": (0.15, 0.001, 0.0),
    "aba": (-0.583, 0.062, 0.018),
    "crba": (-0.729, 0.081, 0.005),
    "jacobian": (0.06, 0.002, 0.014),
}


Tables = tuple[dict[str, dict[str, tuple[float, ...]]], dict[str, tuple[float, ...]]]


def _dot(coef: tuple[float, ...], terms: tuple[float, ...]) -> float:
    return sum(c * f for c, f in zip(coef, terms, strict=True))


def predicted_ns(s: Structure, solver: str, shape: str, tables: Tables | None = None) -> float:
    """The predicted run time of ``solver`` in ``shape`` (ns on the calibration machine)."""
    run = (tables or (RUN_NS, BUILD_S))[0]
    return _dot(run[solver][shape], features(s, solver))


def predicted_build_s(s: Structure, solver: str, tables: Tables | None = None) -> float:
    """The predicted ``-O3`` build time of the unrolled ``solver`` file (s on the calibration machine)."""
    build = (tables or (RUN_NS, BUILD_S))[1]
    return _dot(build[solver], features(s, solver))


def unrolled_pays(s: Structure, solver: str, tables: Tables | None = None) -> bool:
    """Whether ``auto`` unrolls ``solver``: predicted faster, within the build budget and the size cap
    (``tables``: other (RUN_NS, BUILD_S) tables, e.g. a fit that left a model out)."""
    run = (tables or (RUN_NS, BUILD_S))[0]
    if solver == "crba":
        return crba_unrolled(s.mass_entries, s.dof)
    too_big = s.end_depth > UNROLLED_MAX_SUPPORT if solver == "jacobian" else s.dof > UNROLLED_MAX_DOF
    if too_big or solver not in run:
        return False
    if s.dof < CALIBRATED_FROM_DOF:
        return True
    return (
        predicted_ns(s, solver, "unrolled", tables) < predicted_ns(s, solver, "compact", tables)
        and predicted_build_s(s, solver, tables) <= BUILD_BUDGET_S
    )
