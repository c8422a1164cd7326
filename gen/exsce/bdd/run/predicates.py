"""Predicates over a :class:`~exsce.bdd.run.recording.Recording`: windows and evaluation.

A clause's time constraint selects a :class:`Window` of samples (``docs/scenarios.md``): none → the
last sample; before E → [0, t_E]; after E → [t_E, t_end]; from A until B → [t_A, t_B] (all samples);
within H s after/before E → *some* sample of [t_E, t_E + H] / [t_E − H, t_E]. Invariants (moves safely,
keeps distance, holds still) need every sample of their window; without a time constraint their window
is the whole run. Each check returns a :class:`Outcome` (passed or failed, measured against the bound,
the time) so that the world can record it; a check the data cannot support raises
:class:`~exsce.bdd.steps.UndefinedPredicate`.

Kinematics are the generated FPK (``exsce.compile(robot, solvers=("fpk",))``), as batches.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from exsce.bdd.run import margins as M
from exsce.bdd.run.geometry import Prism, RobotGeometry
from exsce.bdd.run.recording import Contact, Recording
from exsce.bdd.steps import UndefinedPredicate
from exsce.model.index import RobotModel

Mode = Literal["all", "some", "last"]
#: Subsampling period (s) of the geometric checks (keeps distance, geometric contacts).
GEOMETRY_PERIOD = 0.01
#: Subsampling period (s) of moves safely's clearance, a margin only (the contacts decide the verdict): at the
#: reach ramp's 0.15 m/s the arm moves 7.5 mm between samples; a fifth of the cost of :data:`GEOMETRY_PERIOD`
CLEARANCE_PERIOD = 0.05


class ClauseFailed(AssertionError):
    """A clause does not hold: the message says measured vs bound (with units) and when; ``margin`` how far it
    is violated (:mod:`exsce.bdd.run.margins`; negative; default: discrete −1)."""

    def __init__(
        self,
        message: str,
        measured: float | str | None = None,
        bound: float | str | None = None,
        signals: Sequence[str] = (),
        window: tuple[float, float] | None = None,
        margin: M.Margin | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.measured = measured
        self.bound = bound
        self.signals = list(signals)
        self.window = window
        self.margin = M.discrete(False) if margin is None else margin


@dataclass(frozen=True)
class Window:
    """Samples ``i0..i1`` (inclusive) of a recording, from ``t0`` to ``t1``; ``mode`` all/some/last."""

    i0: int
    i1: int
    t0: float
    t1: float
    mode: Mode
    label: str

    def indices(self) -> slice:
        return slice(self.i0, self.i1 + 1)


@dataclass
class Outcome:
    """A passed clause: what was measured against which bound (a failure raises :class:`ClauseFailed`)."""

    message: str
    measured: float | str | None = None
    bound: float | str | None = None
    signals: list[str] = field(default_factory=list)
    window: tuple[float, float] | None = None
    #: how far from violated (:mod:`exsce.bdd.run.margins`); None: not a check (a behaviour, a Given that sets)
    margin: M.Margin | None = None


def _name(e: Any) -> str:
    return str(getattr(e, "curie", None) or e)


def event_time(events: Mapping[str, float], event: Any) -> float:
    """The time of ``event`` (an Iri or a name), or UndefinedPredicate when no behaviour emitted it."""
    for key in (getattr(event, "iri", None), getattr(event, "curie", None), event if isinstance(event, str) else None):
        if key and key in events:
            return float(events[key])
    raise UndefinedPredicate(f"event {_name(event)} is not emitted by any behaviour")


def select_window(
    t: np.ndarray,
    events: Mapping[str, float],
    suffix: str,
    after: Any = None,
    before: Any = None,
    horizon: float | None = None,
    invariant: bool = False,
) -> Window:
    """The window of a time constraint (see the module docstring)."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        raise UndefinedPredicate("nothing was recorded")
    end = float(t[-1])
    mode: Mode = "all"
    if suffix == "none":
        if invariant:
            lo, hi, label = float(t[0]), end, f"over the whole run (0 to {end:.3f} s)"
        else:
            lo, hi, label = end, end, f"at the end of the run (t = {end:.3f} s)"
        mode = "all" if invariant else "last"
    elif suffix == "before":
        lo, hi = float(t[0]), event_time(events, before)
        label = f"before {_name(before)} (t ≤ {hi:.3f} s)"
    elif suffix == "after":
        lo, hi = event_time(events, after), end
        label = f"after {_name(after)} (t ≥ {lo:.3f} s)"
    elif suffix == "during":
        lo, hi = event_time(events, after), event_time(events, before)
        label = f"from {_name(after)} until {_name(before)} ({lo:.3f} s to {hi:.3f} s)"
    elif suffix in ("within-after", "within-before"):
        h = float(horizon or 0.0)
        e = after if suffix == "within-after" else before
        te = event_time(events, e)
        lo, hi = (te, te + h) if suffix == "within-after" else (te - h, te)
        word = "after" if suffix == "within-after" else "before"
        label = f"within {h:g} s {word} {_name(e)} ({lo:.3f} s to {hi:.3f} s)"
        mode = "all" if invariant else "some"
    else:
        raise UndefinedPredicate(f"unknown time constraint '{suffix}'")
    if hi < lo:
        raise UndefinedPredicate(f"the window {label} is empty: it ends before it starts")
    eps = 1e-9
    idx = np.flatnonzero((t >= lo - eps) & (t <= hi + eps))
    if len(idx) == 0:
        raise UndefinedPredicate(f"no sample was recorded {label}")
    if mode == "last":
        idx = idx[-1:]
    return Window(int(idx[0]), int(idx[-1]), lo, hi, mode, label)


def judge(
    what: str,
    values: np.ndarray,
    t: np.ndarray,
    bound: float,
    unit: str,
    win: Window,
    signals: Sequence[str],
    *,
    at_most: bool = True,
) -> Outcome:
    """``values`` (over the window's samples) against ``bound``: ≤ (``at_most``) or ≥, in the window's mode."""
    ok = values <= bound if at_most else values >= bound
    rel = "≤" if at_most else "≥"
    span = (win.t0, win.t1)
    margin = M.bound_margin(values, bound, win.mode, unit, at_most=at_most)
    if win.mode == "some":
        if ok.any():
            k = int(np.argmax(ok))
            return Outcome(
                f"{what} {values[k]:.4g} {unit} {rel} {bound:g} {unit} at t = {t[k]:.3f} s",
                float(values[k]),
                bound,
                list(signals),
                span,
                margin,
            )
        k = int(np.argmin(values) if at_most else np.argmax(values))
        raise ClauseFailed(
            f"{what} never {rel} {bound:g} {unit} {win.label}: best {values[k]:.4g} {unit} at t = {t[k]:.3f} s",
            float(values[k]),
            bound,
            signals,
            span,
            margin,
        )
    k = int(np.argmax(values) if at_most else np.argmin(values))
    if ok.all():
        return Outcome(
            f"{what} {'max' if at_most else 'min'} {values[k]:.4g} {unit} {rel} {bound:g} {unit} {win.label}",
            float(values[k]),
            bound,
            list(signals),
            span,
            margin,
        )
    raise ClauseFailed(
        f"{what} {values[k]:.4g} {unit} at t = {t[k]:.3f} s, bound {rel} {bound:g} {unit} ({win.label})",
        float(values[k]),
        bound,
        signals,
        span,
        margin,
    )


class Kinematics:
    """Generated FPK of the robot (batch), its mount in the world, its collision capsules.

    A floating robot's kinematics is its joints' (the base welded to the root): its bodies' world poses
    come from the base's recorded coordinates (``base``, (N, 7)), else from its initial ones (``base0``).
    """

    def __init__(
        self,
        model: RobotModel,
        mount: np.ndarray,
        cache_dir: Path | str | None,
        end_frame: str | None = None,
        base0: Sequence[float] | None = None,
    ):
        import exsce
        from exsce.model.floating import joints_view

        self.model = model
        self.mount = np.asarray(mount, dtype=float)
        self.base0 = None if base0 is None else np.asarray(base0, dtype=float)
        kwargs: dict[str, Any] = {"solvers": ("fpk",), "end_frame": end_frame}
        if cache_dir is not None:
            kwargs["cache_dir"] = Path(cache_dir) / "bindings"
        self.lib = exsce.compile(joints_view(model), **kwargs)
        self.bodies = (model.root, *self.lib.bodies)
        self.geometry = RobotGeometry(model, self.bodies)

    def fpk_root(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body poses (N, nb+1, 4, 4, root first) and end-frame poses (N, 4, 4) w.r.t. the robot's root."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        bp, ee = self.lib.fpk(q)
        root = np.broadcast_to(np.eye(4), (len(q), 1, 4, 4))
        return np.concatenate([root, bp], axis=1), ee

    def root_world(self, n: int, base: np.ndarray | None = None) -> np.ndarray:
        """The root's world pose per sample (n, 4, 4): the mount, or where a floating base put it."""
        if self.base0 is None:
            return np.broadcast_to(self.mount, (n, 4, 4))
        from exsce.model.base_pose import root_in_world

        poses = np.broadcast_to(self.base0, (n, 7)) if base is None else np.asarray(base, dtype=float)
        return root_in_world(self.model, poses)

    def poses_world(self, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """Body poses (N, nb+1, 4, 4) in the world (``base``: a floating base's coordinates per sample)."""
        poses = self.fpk_root(q)[0]
        return self.root_world(len(poses), base)[:, None] @ poses

    def ee_world(self, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """End-frame origins (N, 3) in the world."""
        ee = self.fpk_root(q)[1]
        return (self.root_world(len(ee), base) @ ee)[:, :3, 3]


def subsample(t: np.ndarray, win: Window, period: float = GEOMETRY_PERIOD) -> np.ndarray:
    """Indices of the window's samples at least ``period`` apart (the first and last always included)."""
    idx = np.arange(win.i0, win.i1 + 1)
    if len(idx) <= 2:
        return idx
    keep = [idx[0]]
    for i in idx[1:]:
        if t[i] - t[keep[-1]] >= period - 1e-12:
            keep.append(i)
    if keep[-1] != idx[-1]:
        keep.append(idx[-1])
    return np.asarray(keep)


# --- predicates ------------------------------------------------------------------------------------


def at_configuration(rec: Recording, win: Window, q_goal: Sequence[float], tol: float, name: str) -> Outcome:
    """max_j |q_j − q_goal_j| ≤ tol (rad) in the window."""
    s = win.indices()
    err = np.max(np.abs(rec.q[s] - np.asarray(q_goal)[None, :]), axis=1)
    sig = [f"q_{j}" for j in rec.joints]
    return judge(f"largest joint error from {name}", err, rec.t[s], tol, "rad", win, sig)


def is_near(ee: np.ndarray, t: np.ndarray, win: Window, point: np.ndarray, tol: float, name: str) -> Outcome:
    """|p_ee − p| ≤ tol (m) in the window; ``ee`` (N, 3) world positions of the end frame, ``point`` one point (3,)
    or one per sample (N, 3: a moving object's point closest to the end frame)."""
    s = win.indices()
    p = np.asarray(point, dtype=float)
    d = np.linalg.norm(ee[s] - (p[s] if p.ndim == 2 else p[None, :]), axis=1)
    return judge(f"end-frame distance to {name}", d, t[s], tol, "m", win, ["ee_dist"])


def holds_still(rec: Recording, win: Window, tol: float) -> Outcome:
    """max |q − q(t0)| ≤ tol (rad) and max |q̇| ≤ tol (rad/s) over every sample of the window (a NaN sample
    violates it); margin: ``tol`` minus the larger of the two maxima, in the larger one's unit."""
    s = win.indices()
    q, qd, t = rec.q[s], rec.qd[s], rec.t[s]
    dq = np.nan_to_num(np.abs(q - q[0][None, :]), nan=np.inf)
    v = np.nan_to_num(np.abs(qd), nan=np.inf)
    sig = [f"q_{j}" for j in rec.joints]
    i, j = (int(x) for x in np.unravel_index(int(np.argmax(dq)), dq.shape))
    i2, j2 = (int(x) for x in np.unravel_index(int(np.argmax(v)), v.shape))
    worst = float(max(dq[i, j], v[i2, j2]))
    margin = M.Margin(tol - worst, M.scale_of(tol), "rad" if dq[i, j] >= v[i2, j2] else "rad/s")
    if dq[i, j] > tol:
        raise ClauseFailed(
            f"{rec.joints[j]} moved {dq[i, j]:.4g} rad from its position at t = {t[0]:.3f} s "
            f"(at t = {t[i]:.3f} s), bound ≤ {tol:g} rad ({win.label})",
            float(dq[i, j]),
            tol,
            sig,
            (win.t0, win.t1),
            margin,
        )
    if v[i2, j2] > tol:
        raise ClauseFailed(
            f"{rec.joints[j2]} velocity {v[i2, j2]:.4g} rad/s at t = {t[i2]:.3f} s, "
            f"bound ≤ {tol:g} rad/s ({win.label})",
            float(v[i2, j2]),
            tol,
            [f"qd_{x}" for x in rec.joints],
            (win.t0, win.t1),
            margin,
        )
    return Outcome(
        f"max |q − q(t0)| {dq[i, j]:.4g} rad, max |q̇| {v[i2, j2]:.4g} rad/s ≤ {tol:g} ({win.label})",
        worst,
        tol,
        sig,
        (win.t0, win.t1),
        margin,
    )


_SIGNAL = {"position": "q", "velocity": "qd", "effort": "tau"}


def _limit_check(
    kind: str,
    values: np.ndarray,
    t: np.ndarray,
    joints: Sequence[str],
    lo: np.ndarray,
    hi: np.ndarray,
    unit: str,
    win: Window,
) -> M.Margin | None:
    """Raise ClauseFailed for a sample outside ``lo..hi`` (beyond 1e-9; NaN samples count as inside); return the
    margin: the smallest ``1e-9 +`` distance inside a limit, normalised by the half range (position) or the limit
    (velocity, effort) of its joint; None for joints without finite limits."""
    over = np.maximum(values - hi[None, :], lo[None, :] - values)  # > 0: outside
    over = np.where(np.isnan(over), -np.inf, over)
    width = np.where(np.isfinite(hi) & np.isfinite(lo), (hi - lo) / 2 if kind == "position" else hi, np.inf)
    scale = np.where(np.isfinite(width) & (width > 0), width, 1.0)
    norm = np.where(np.isfinite(width)[None, :], (1e-9 - over) / scale[None, :], np.inf)
    margin = None
    if norm.size and np.isfinite(norm).any():
        i, j = (int(x) for x in np.unravel_index(int(np.argmin(norm)), norm.shape))
        margin = M.Margin(float(1e-9 - over[i, j]), float(scale[j]), unit)
    if over.size == 0 or not np.any(over > 1e-9):
        return margin
    i, j = (int(x) for x in np.unravel_index(int(np.argmax(over)), over.shape))
    v = float(values[i, j])
    bound = f"[{lo[j]:g}, {hi[j]:g}]"
    raise ClauseFailed(
        f"{joints[j]} {kind} {v:.4g} {unit} at t = {t[i]:.3f} s outside its limits {bound} {unit} ({win.label})",
        v,
        bound,
        [f"{_SIGNAL[kind]}_{joints[j]}"],
        (win.t0, win.t1),
        margin,
    )


def joint_limits(model: RobotModel) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Position, velocity and effort bounds per driven joint (±inf where the model has none; a mimic joint's
    are its master's coordinate's, a floating base has none)."""
    from exsce.model.floating import joints_view

    js = joints_view(model).movable_joints()
    inf = math.inf

    def arr(vals: list[float | None], default: float) -> np.ndarray:
        return np.array([default if v is None else float(v) for v in vals])

    vel = arr([j.limits.velocity for j in js], inf)
    eff = arr([j.limits.effort for j in js], inf)
    return {
        "position": (arr([j.limits.lower for j in js], -inf), arr([j.limits.upper for j in js], inf)),
        "velocity": (-vel, vel),
        "effort": (-eff, eff),
    }


def moves_safely(
    rec: Recording,
    win: Window,
    limits: Mapping[str, tuple[np.ndarray, np.ndarray]],
    contacts: list[Contact],
    contact_source: str,
    clearance: float | None = None,
) -> Outcome:
    """No failure, no protective stop, no robot–environment contact, joint position/velocity/effort in limits.

    Margin: the weakest of the joints' limit margins and, without a contact, the robot's ``clearance`` (m: its
    smallest distance to the solids over the window, if the caller measured it; at least 0, as the contacts
    decide), normalised by :data:`~exsce.bdd.run.margins.CLEARANCE_SCALE`; with one, minus the deepest
    penetration (discrete −1 where the contacts give none); a failed run or a protective stop: −1."""
    span = (win.t0, win.t1)
    if rec.failure:
        raise ClauseFailed(f"the run failed: {rec.failure}", rec.failure, "a complete run", [], span)
    if rec.protective_stop:
        raise ClauseFailed("the robot made a protective stop", "protective stop", "none", [], span)
    inside = [c for c in contacts if win.t0 - 1e-9 <= c.t <= win.t1 + 1e-9]
    if inside:
        c = inside[0]
        extra = f", penetration {c.penetration:.3g} m" if math.isfinite(c.penetration) else ""
        deepest = max((x.penetration for x in inside if math.isfinite(x.penetration)), default=0.0)
        hit = M.Margin(-deepest, M.CLEARANCE_SCALE, "m") if deepest > 0 else M.discrete(False)
        raise ClauseFailed(
            f"contact of {c.robot_body} with {c.touched()} at t = {c.t:.3f} s{extra} "
            f"({len(inside)} contact samples, {contact_source}; {win.label})",
            f"{c.robot_body}–{c.touched()} at {c.t:.3f} s",
            "no contact",
            ["wall_dist"],
            span,
            hit,
        )
    s = win.indices()
    t = rec.t[s]
    found = [
        _limit_check("position", rec.q[s], t, rec.joints, *limits["position"], "rad", win),
        _limit_check("velocity", rec.qd[s], t, rec.joints, *limits["velocity"], "rad/s", win),
        _limit_check("effort", rec.tau[s], t, rec.joints, *limits["effort"], "N·m", win),
    ]
    if clearance is not None:
        found.append(M.Margin(max(float(clearance), 0.0), M.CLEARANCE_SCALE, "m"))
    vmax = np.max(np.abs(rec.qd[s]) / limits["velocity"][1][None, :]) if rec.qd[s].size else 0.0
    emax = np.nanmax(np.abs(rec.tau[s]) / limits["effort"][1][None, :]) if rec.tau[s].size else 0.0
    gap = "" if clearance is None else f", clearance {clearance:.3g} m"
    return Outcome(
        f"no contact ({contact_source}{gap}), joints within limits: peak velocity {100 * vmax:.0f} %, "
        f"peak effort {100 * emax:.0f} % of the limit ({win.label})",
        float(max(vmax, emax)),
        1.0,
        [f"qd_{j}" for j in rec.joints],
        span,
        M.weakest(found) or M.discrete(True),
    )


def geometric_contacts(
    rec: Recording, kin: Kinematics, solids: list[Prism], win: Window | None = None, period: float = GEOMETRY_PERIOD
) -> list[Contact]:
    """Samples (every ``period`` s) where a moving capsule touches a solid or goes below the floor (z < 0).

    What a planar base carries on a level floor (its base, wheels and casters:
    :func:`exsce.env.world.mjcf_robot.floor_bodies`, as MuJoCo's world exempts them) stands on the floor:
    those capsules count for the solids, not for the floor."""
    from exsce.env.world.mjcf_robot import floor_bodies

    all_win = win or Window(0, len(rec.t) - 1, float(rec.t[0]), float(rec.t[-1]), "all", "over the whole run")
    idx = subsample(rec.t, all_win, period)
    poses = kin.poses_world(rec.q[idx], None if rec.base is None else rec.base[idx])
    d = kin.geometry.distances(poses, solids, moving_only=True, cutoff=0.0)
    a, b = kin.geometry.segments(poses)
    on_floor = floor_bodies(kin.model, kin.mount)
    moving = ~kin.geometry.fixed & np.array([c.body not in on_floor for c in kin.geometry.capsules], dtype=bool)
    zmin = np.minimum(a[:, moving, 2], b[:, moving, 2]) - kin.geometry.radius[moving][None, :]
    names = [c.name for c, m in zip(kin.geometry.capsules, moving, strict=True) if m]
    out = []
    for k, i in enumerate(idx):
        if d.distance[k] <= 0.0:
            out.append(
                Contact(float(rec.t[i]), d.capsule[k].split("/")[0], d.solid[k], penetration=float(-d.distance[k]))
            )
        elif zmin[k].size and zmin[k].min() < 0.0:
            j = int(np.argmin(zmin[k]))
            out.append(Contact(float(rec.t[i]), names[j].split("/")[0], "floor", penetration=float(-zmin[k][j])))
    return out


def wall_distances(
    rec: Recording,
    kin: Kinematics,
    walls: list[Prism],
    win: Window,
    period: float = GEOMETRY_PERIOD,
    per_sample: bool = True,
) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """(sample indices, min robot–wall distance per sample, capsule, wall), subsampled every ``period`` s.

    Without ``per_sample`` only the minimum over the samples is exact (the others are upper bounds).
    """
    idx = subsample(rec.t, win, period)
    base = None if rec.base is None else rec.base[idx]
    d = kin.geometry.distances(kin.poses_world(rec.q[idx], base), walls, per_sample=per_sample)
    return idx, d.distance, d.capsule, d.solid


def keeps_distance(rec: Recording, kin: Kinematics, walls: list[Prism], win: Window, dist: float) -> Outcome:
    """min distance of the robot's capsules to every wall solid ≥ ``dist`` (m) over the window."""
    if not walls:
        raise UndefinedPredicate("the world's floor plan has no walls")
    idx, d, cap, wall = wall_distances(rec, kin, walls, win, per_sample=False)
    k = int(np.argmin(d))
    span = (win.t0, win.t1)
    where = f"{cap[k].split('/')[0]} to {wall[k]} at t = {rec.t[idx[k]]:.3f} s"
    margin = M.Margin(float(d[k]) - dist, M.scale_of(dist, M.CLEARANCE_SCALE), "m")
    if d[k] < dist:
        raise ClauseFailed(
            f"distance to the walls {d[k]:.4g} m ({where}), bound ≥ {dist:g} m ({win.label})",
            float(d[k]),
            dist,
            ["wall_dist"],
            span,
            margin,
        )
    return Outcome(
        f"min distance to the walls {d[k]:.4g} m ({where}) ≥ {dist:g} m",
        float(d[k]),
        dist,
        ["wall_dist"],
        span,
        margin,
    )


def clearance(
    rec: Recording, kin: Kinematics, solids: list[Prism], win: Window, period: float = CLEARANCE_PERIOD
) -> float | None:
    """The smallest distance (m) of the robot's moving capsules to ``solids`` over the window, sampled every
    ``period`` s (None without solids; negative: penetration)."""
    if not solids:
        return None
    idx = subsample(rec.t, win, period)
    base = None if rec.base is None else rec.base[idx]
    d = kin.geometry.distances(kin.poses_world(rec.q[idx], base), solids, moving_only=True, per_sample=False)
    best = float(np.min(d.distance)) if len(d.distance) else math.inf
    return best if math.isfinite(best) else None


def located_at(points: np.ndarray, t: np.ndarray, win: Window, box: Any, what: str, ws: str) -> Outcome:
    """Every/some/the last point (N, 3, world) of the window inside the workspace ``box`` (a
    :class:`~exsce.bdd.run.binding.WorkspaceBinding`); margin: how far inside (m, the Chebyshev signed distance
    to its faces, :func:`~exsce.bdd.run.margins.box_margin`), normalised by half the box's smallest side."""
    s = win.indices()
    pts, ts = points[s], t[s]
    inside = np.array([bool(box.contains(p)) for p in pts])
    bad = np.flatnonzero(~inside)
    good = np.flatnonzero(inside)
    span = (win.t0, win.t1)
    value, _ = M.over_window(M.box_margin(pts, box.world_pose, box.lo, box.hi, 1e-9), win.mode)
    half = min(float(h) - float(lo) for h, lo in zip(box.hi, box.lo, strict=True)) / 2
    margin = M.Margin(value, M.scale_of(half, M.CLEARANCE_SCALE), "m")
    if win.mode == "some":
        if len(good):
            k = int(good[0])
            return Outcome(f"{what} inside {ws} at t = {ts[k]:.3f} s", "inside", ws, [], span, margin)
        p = pts[0]
        raise ClauseFailed(
            f"{what} never inside {ws} {win.label} (at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m)",
            "outside",
            ws,
            [],
            span,
            margin,
        )
    if len(bad):
        k = int(bad[0])
        p = pts[k]
        raise ClauseFailed(
            f"{what} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m (t = {ts[k]:.3f} s) is outside {ws} ({win.label})",
            f"({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f})",
            ws,
            ["ee_x", "ee_y", "ee_z"],
            span,
            margin,
        )
    return Outcome(f"{what} inside {ws} ({win.label})", "inside", ws, [], span, margin)


def in_state(rec: Recording, win: Window, values: Mapping[str, float], tol: float, obj: str, state: str) -> Outcome:
    """Every object joint of ``values`` (``<instance>/<joint>`` -> position) within ``tol`` of its state value."""
    if rec.objects is None:
        raise UndefinedPredicate("the target does not simulate objects (object states need the mujoco target)")
    s = win.indices()
    errs = []
    for key, v in values.items():
        if key not in rec.objects:
            raise UndefinedPredicate(f"object joint {key} was not recorded")
        errs.append(np.abs(np.asarray(rec.objects[key])[s] - v))
    if not errs:
        raise UndefinedPredicate(f"state {state} of {obj} names no joint")
    err = np.max(np.vstack(errs), axis=0)
    sig = [f"obj_{k}" for k in values]
    return judge(f"{obj} joint error from state {state}", err, rec.t[s], tol, "rad or m", win, sig)


#: A contact of the log counts for a sample when it is at most this far (s) from the sample's time.
CONTACT_MATCH = 1.5e-3


def is_held(
    rec: Recording, win: Window, body: str, pads: Sequence[str], tcp: np.ndarray, tol: float, name: str
) -> Outcome:
    """The object ``body`` is held: at every sample of the window (some sample, for "within" windows) every
    pad body touches it (MuJoCo's contacts) and it stays with the TCP — its position relative to the TCP
    (``tcp``: (N, 3) world) drifts at most ``tol`` m from where it was at the window's first held sample."""
    if len(pads) < 2:
        raise UndefinedPredicate("the gripper has fewer than two moving pads")
    assert rec.object_poses is not None and rec.contacts is not None  # callers check
    s = win.indices()
    t = rec.t[s]
    touching = {}
    for pad in pads:
        times = np.sort([c.t for c in rec.contacts if c.robot_body == pad and c.world_body == body])
        if len(times) == 0:
            touching[pad] = np.zeros(len(t), dtype=bool)
            continue
        after = np.clip(np.searchsorted(times, t), 0, len(times) - 1)  # the contacts just after and before each t
        before = np.maximum(after - 1, 0)
        touching[pad] = np.minimum(np.abs(times[after] - t), np.abs(times[before] - t)) <= CONTACT_MATCH
    both = np.logical_and.reduce(list(touching.values()))
    rel = rec.object_poses[body][s, :3] - tcp[s]
    span = (win.t0, win.t1)
    fell = _fall(rec, body, s)
    if not both.any():
        missing = [p for p, v in touching.items() if not v.any()]
        which = f"{', '.join(missing)} never touches it" if missing else "the pads never touch it at the same time"
        raise ClauseFailed(
            f"{name} is not held {win.label}: {which}{fell}", "no grasp", "both pads in contact", [], span
        )
    first = int(np.argmax(both))
    drift = np.linalg.norm(rel - rel[first], axis=1)
    values = np.where(both, drift, np.inf)
    if win.mode != "some" and not both.all():
        k = int(np.flatnonzero(~both)[0])
        loose = [p for p, v in touching.items() if not v[k]]
        raise ClauseFailed(
            f"{name} is not held at t = {t[k]:.3f} s ({win.label}): {', '.join(loose)} not in contact"
            f" (drift from the TCP so far {float(np.max(drift[: k + 1])):.4g} m){fell}",
            "released",
            "both pads in contact",
            ["obj_drift"],
            span,
        )
    return judge(f"drift of {name} from the TCP while held", values, t, tol, "m", win, ["obj_drift"])


def _fall(rec: Recording, body: str, s: slice, least: float = 0.01) -> str:
    """``"; it fell D m (from z = A to B m) by t = T s"`` when the object's height dropped by more than ``least``
    m from its highest point up to the window's end (a drop detector), else ``""``."""
    assert rec.object_poses is not None
    z = rec.object_poses[body][: s.stop, 2]
    if len(z) == 0:
        return ""
    top = int(np.argmax(z))
    rest = z[top:]
    low = top + int(np.argmin(rest))
    drop = float(z[top] - z[low])
    if drop <= least:
        return ""
    return f"; it fell {drop:.3f} m (from z = {z[top]:.3f} to {z[low]:.3f} m) by t = {float(rec.t[low]):.3f} s"


def does_not_collide(contacts: Sequence[Contact], win: Window, contains: Any, ws: str) -> Outcome:
    """No contact (of those given: the caller leaves out a behaviour's own) in the window whose point lies inside
    the workspace (``contains(p) -> bool``); measured: how many contact samples there are there."""
    inside = [
        c
        for c in contacts
        if win.t0 - 1e-9 <= c.t <= win.t1 + 1e-9 and c.point is not None and contains(np.asarray(c.point))
    ]
    span = (win.t0, win.t1)
    if inside:
        c = inside[0]
        raise ClauseFailed(
            f"contact of {c.robot_body} with {c.touched()} inside {ws} at t = {c.t:.3f} s "
            f"({len(inside)} contact samples there, {win.label})",
            len(inside),
            0,
            [],
            span,
        )
    return Outcome(f"no contact of the robot inside {ws} {win.label}", 0, 0, [], span, M.discrete(True))
