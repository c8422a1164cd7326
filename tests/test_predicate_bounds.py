"""Every predicate bound, in every window mode, at the bound and at bound × (1 ± 1e-6).

docs/scenarios.md: is near, is at configuration, is in state, holds still measure ≤ their bound;
keeps distance ≥ its bound; moves safely keeps q, |q̇|, |τ| within the model's limits; located at is
inside the (closed) box. Every bound is inclusive: a value exactly at it holds, one a millionth past it
does not. Windows: no time constraint → the last sample; before/after/from-until → every sample;
within H s after/before → some sample; invariants (holds still, moves safely, keeps distance) every
sample of theirs. The recorded signal sits at the bound at one sample of the window and clearly
inside elsewhere in it ("some": clearly outside), and clearly outside the window, so a verdict taken
from the wrong samples shows too. The ScenarioWorld's own bounds (the binding's default tolerances,
can reach's arm length) are checked in the same way at the end.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from exsce.bdd.run import predicates as P
from exsce.bdd.run.binding import WorkspaceBinding
from exsce.bdd.run.geometry import wall_prisms
from exsce.bdd.run.jobs import Job
from exsce.bdd.run.recording import Recording, RunPlan
from exsce.bdd.run.world import open_world
from exsce.bdd.steps import Iri, Quantity
from exsce.env.world import load_world
from exsce.env.world.world import body_poses
from exsce.model.api import load_default_model
from floorplan_support import one_room

T = np.round(np.arange(0, 201) * 0.01, 10)  # 0 … 2 s, 10 ms
EVENTS = {"s": 0.5, "e": 1.5}
JOINTS = tuple(f"joint_{k}" for k in range(1, 8))
PAST, SHORT = 1 + 1e-6, 1 - 1e-6

# (suffix, window keywords, the sample put at the bound): last, all, some
WINDOWS = {
    "last": ("none", {}, 200),
    "all": ("during", {"after": "s", "before": "e"}, 100),
    "some": ("within-after", {"after": "s", "horizon": 0.25}, 60),
}
INVARIANT_WINDOWS = {
    "whole run": ("none", {}, 120),
    "from-until": ("during", {"after": "s", "before": "e"}, 100),
    "within (invariant: all)": ("within-after", {"after": "s", "horizon": 0.25}, 60),
}


def window(suffix: str, kw: dict, invariant: bool = False) -> P.Window:
    return P.select_window(T, EVENTS, suffix, kw.get("after"), kw.get("before"), kw.get("horizon"), invariant)


def profile(win: P.Window, k: int, at: float, inside: float, outside: float) -> np.ndarray:
    """``at`` at sample k, ``inside`` over the rest of the window ("some": ``outside``), ``outside`` beyond it."""
    v = np.full(len(T), outside)
    if win.mode != "some":
        v[win.indices()] = inside
    v[k] = at
    return v


def verdict(check: Callable[[], P.Outcome]) -> bool:
    try:
        check()
    except P.ClauseFailed:
        return False
    return True


def recording(q: np.ndarray | None = None, qd: np.ndarray | None = None, tau: np.ndarray | None = None) -> Recording:
    z = np.zeros((len(T), 7))
    return Recording(
        T, z.copy() if q is None else q, z.copy() if qd is None else qd, z.copy() if tau is None else tau, JOINTS
    )


def column(values: np.ndarray, j: int = 2) -> np.ndarray:
    out = np.zeros((len(T), 7))
    out[:, j] = values
    return out


# --- the ≤ predicates of judge(): is near, is at configuration, is in state --------------------------

AT_MOST: dict[str, Callable[[np.ndarray, P.Window, float], P.Outcome]] = {
    "is_near": lambda v, win, b: P.is_near(np.column_stack([v, 0 * v, 0 * v]), T, win, np.zeros(3), b, "k:p"),
    "at_configuration": lambda v, win, b: P.at_configuration(recording(q=column(v)), win, np.zeros(7), b, "k:c"),
    "in_state": lambda v, win, b: P.in_state(
        Recording(T, np.zeros((len(T), 7)), np.zeros((len(T), 7)), np.zeros((len(T), 7)), JOINTS, objects={"d/h": v}),
        win,
        {"d/h": 0.0},
        b,
        "k:door",
        "open",
    ),
}


@pytest.mark.parametrize("mode", WINDOWS)
@pytest.mark.parametrize("hook", AT_MOST)
def test_at_most_bounds_are_inclusive_and_exact(hook: str, mode: str) -> None:
    suffix, kw, k = WINDOWS[mode]
    win = window(suffix, kw)
    assert win.mode == mode
    bound = 0.0237
    check = AT_MOST[hook]
    for factor, holds in ((1.0, True), (PAST, False), (SHORT, True)):
        v = profile(win, k, bound * factor, bound / 2, bound * 2)
        assert verdict(lambda v=v: check(v, win, bound)) is holds, (hook, mode, factor)
    assert check(profile(win, k, bound, bound / 2, bound * 2), win, bound).measured == bound  # exactly at it


# --- holds still: drift from q(t0) and |q̇|, every sample --------------------------------------------


@pytest.mark.parametrize("name", INVARIANT_WINDOWS)
@pytest.mark.parametrize("signal", ["drift", "velocity"])
def test_holds_still_bound_is_inclusive_and_exact(signal: str, name: str) -> None:
    suffix, kw, k = INVARIANT_WINDOWS[name]
    win = window(suffix, kw, invariant=True)
    assert win.mode == "all"
    tol = 0.0137
    for factor, holds in ((1.0, True), (PAST, False), (SHORT, True)):
        v = profile(win, k, tol * factor, 0.0, 1.0)
        v[win.i0] = 0.0  # q(t0)
        rec = recording(q=column(v)) if signal == "drift" else recording(qd=column(v))
        assert verdict(lambda rec=rec: P.holds_still(rec, win, tol)) is holds, (signal, name, factor)


# --- moves safely: every joint's position, velocity and effort limits, both sides --------------------


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


@pytest.mark.parametrize("name", ["whole run", "from-until"])
@pytest.mark.parametrize("kind", ["position", "velocity", "effort"])
def test_moves_safely_limits_are_inclusive_and_exact(gen3, kind: str, name: str) -> None:
    suffix, kw, k = INVARIANT_WINDOWS[name]
    win = window(suffix, kw, invariant=True)
    limits = P.joint_limits(gen3)
    checked = 0
    for j, joint in enumerate(gen3.movable_joints()):
        lim = joint.limits  # the model's own values, not joint_limits()'s
        bounds = {
            "position": (lim.lower, lim.upper),
            "velocity": (None if lim.velocity is None else -lim.velocity, lim.velocity),
            "effort": (None if lim.effort is None else -lim.effort, lim.effort),
        }[kind]
        for bound in bounds:
            if bound is None or not math.isfinite(bound):
                continue
            checked += 1
            for factor, holds in ((1.0, True), (PAST, False), (SHORT, True)):
                v = profile(win, k, bound * factor, 0.0, 2 * bound)
                sig = column(v, j)
                rec = recording(**{{"position": "q", "velocity": "qd", "effort": "tau"}[kind]: sig})
                ok = verdict(lambda rec=rec: P.moves_safely(rec, win, limits, [], "none"))
                assert ok is holds, (kind, joint.name, bound, factor)
    assert checked == (6 if kind == "position" else 14)  # both sides; the Gen3's joints 2, 4, 6 have positions


# --- keeps distance (≥): the bound put at the measured minimum ------------------------------------


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("room")
    (folder / "room.floorplan").write_text(one_room("room", 4.0, 4.0))
    (folder / "room.world.json").write_text(
        '{"world": "room", "floorplan": "room.floorplan", "robot": {"model": [], "frame": "world", '
        '"pose": {"xyz": [1.5, 0, 0]}, "q0": [0, 0, 0, 0, 0, 0, 0]}}'
    )
    world = load_world(folder / "room.world.json")
    return P.Kinematics(world.robot, world.robot_mount, folder / "cache"), wall_prisms(world.geometry)


@pytest.mark.parametrize("name", ["whole run", "from-until"])
def test_keeps_distance_bound_is_inclusive_and_exact(room, name: str) -> None:
    kin, walls = room
    suffix, kw, k = INVARIANT_WINDOWS[name]
    win = window(suffix, kw, invariant=True)
    # joint_1 at -π/2 (arm swung towards the wall at x = 2) at sample k only; far from it outside the window
    q = np.zeros((len(T), 7))
    q[k, 0] = -math.pi / 2
    outside = np.r_[0 : win.i0, win.i1 + 1 : len(T)]
    q[outside, 3] = 2.0  # folded towards the wall: closer than anything inside the window
    rec = recording(q=q)
    d0 = P.keeps_distance(rec, kin, walls, win, 0.0).measured
    assert isinstance(d0, float) and 0.4 < d0 < 0.46
    if len(outside):  # outside the window it is closer
        everywhere = P.select_window(T, EVENTS, "none", invariant=True)
        assert P.keeps_distance(rec, kin, walls, everywhere, 0.0).measured < d0 - 0.01
    for factor, holds in ((1.0, True), (PAST, False), (SHORT, True)):
        assert verdict(lambda f=factor: P.keeps_distance(rec, kin, walls, win, d0 * f)) is holds, factor


# --- located at: a closed box ----------------------------------------------------------------------


@pytest.mark.parametrize("mode", WINDOWS)
@pytest.mark.parametrize("face", ["lower", "upper"])
def test_located_at_box_faces_are_inclusive_and_exact(mode: str, face: str) -> None:
    suffix, kw, k = WINDOWS[mode]
    win = window(suffix, kw)
    box = WorkspaceBinding("k:ws", (0.2, -1.0, -1.0), (0.7, 1.0, 1.0))
    bound = 0.2 if face == "lower" else 0.7
    centre, far = 0.45, 5.0
    for factor, holds in ((1.0, True), (PAST, face == "lower"), (SHORT, face == "upper")):
        x = profile(win, k, bound * factor, centre, far)
        pts = np.column_stack([x, 0 * x, 0 * x])
        ok = verdict(lambda pts=pts: P.located_at(pts, T, win, box, "the end frame", "k:ws"))
        assert ok is holds, (face, mode, factor)


# --- the world's bounds: default tolerances and can reach's arm length --------------------------------

DATA = Path(__file__).parent / "data" / "world"
K = "https://example.org/k#"


def k_(name: str) -> Iri:
    return Iri(f"k:{name}", K + name)


class HoldDriver:
    """A target double: every segment keeps q0 for 1 s (the world's bounds are under test, not a target)."""

    target = "sim"
    capabilities = frozenset({"hold"})

    def run(self, plan: RunPlan, work_dir: Path) -> Recording:
        t = np.round(np.arange(0, 101) * 0.01, 10)
        q = np.tile(plan.q0, (len(t), 1))
        events = {"run-start": 0.0, "run-end": 1.0}
        for seg in plan.segments:
            events |= {seg.start_event: 0.0, seg.end_event: 1.0}
        return Recording(t, q, np.zeros_like(q), np.zeros_like(q), JOINTS, events)

    def close(self) -> None:
        pass


@pytest.fixture(scope="module")
def two(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("two")
    for name in ("two.world.json", "two.floorplan"):
        shutil.copy(DATA / name, folder / name)
    return folder


def world_with(folder: Path, binding: dict, name: str):
    (folder / name).write_text(json.dumps({"world": "two.world.json", "prefixes": {"k": K}, **binding}))
    job = Job(str(folder / "x.feature"), 3, "s", "sim", str(folder / name), None, str(folder / "w"), str(folder / "c"))
    return open_world(job, driver=HoldDriver())


def test_world_default_near_and_configuration_tolerances_and_reach_are_inclusive_and_exact(two: Path) -> None:
    probe = world_with(two, {"agents": {"k:gen3": {}}}, "probe.json")
    mount, q0 = probe.world.robot_mount, list(probe.q0)
    poses = body_poses(probe.world.robot, mount, q0)  # exsce.env's own FK, not the generated FPK
    ee = poses["end_effector_link"][:3, 3]
    first = probe.world.robot.movable_joints()[0].child
    zero = body_poses(probe.world.robot, mount, [0.0] * 7)
    chain = [zero[first][:3, 3]] + [zero[j.child][:3, 3] for j in probe.world.robot.movable_joints()[1:]]
    arm = sum(float(np.linalg.norm(b - a)) for a, b in pairwise([*chain, zero["end_effector_link"][:3, 3]]))
    shoulder = chain[0]
    near, conf = 0.02, 0.01  # docs/scenarios.md's defaults
    for factor, holds in ((PAST, False), (SHORT, True)):
        objects = {
            "k:p": {"position": (ee + np.array([near * factor, 0, 0])).tolist(), "frame": "world"},
            "k:far": {"position": (shoulder + np.array([0, 0, arm * factor])).tolist(), "frame": "world"},
        }
        cfg = {"k:c": [q0[0], q0[1], q0[2] + conf * factor, *q0[3:]]}
        w = world_with(two, {"agents": {"k:gen3": {}}, "objects": objects, "configurations": cfg}, "b.json")
        assert verdict(lambda w=w: w.is_near(agn=k_("gen3"), obj=k_("p"))) is holds, ("near", factor)
        assert verdict(lambda w=w: w.can_reach(agn=k_("gen3"), obj=k_("far"))) is (factor < 1), ("reach", factor)
        w.hold(agn=k_("gen3"), duration=Quantity(1, "s"))
        w.begin_step("then")
        assert verdict(lambda w=w: w.at_configuration(agn=k_("gen3"), cfg=k_("c"))) is holds, ("conf", factor)
        w.close()
