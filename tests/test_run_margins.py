"""Robustness margins (exsce.bdd.run.margins): hand-computed values per predicate and window kind, the sign
always agreeing with the verdict (hypothesis over random recordings), and the scenario's margin.

Recordings here are synthetic (:class:`~exsce.bdd.run.recording.Recording` built from arrays) so that each
expected margin is worked out by hand from the signal in the comment next to it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exsce.bdd.run import margins as M
from exsce.bdd.run import predicates as P
from exsce.bdd.run.binding import WorkspaceBinding
from exsce.bdd.run.geometry import wall_prisms
from exsce.bdd.run.recording import Contact, Recording
from exsce.bdd.steps import Iri
from exsce.env.world import load_world
from floorplan_support import one_room

T = np.round(np.arange(0, 201) * 0.01, 10)  # 0 … 2 s, 10 ms
EVENTS = {"https://ex.org/k#start": 0.5, "https://ex.org/k#end": 1.5}
START, END = Iri("k:start", "https://ex.org/k#start"), Iri("k:end", "https://ex.org/k#end")
JOINTS = tuple(f"joint_{k}" for k in range(1, 8))
#: every time constraint: (suffix, keywords)
WINDOWS = {
    "none": ("none", {}),
    "before": ("before", {"before": END}),
    "after": ("after", {"after": START}),
    "during": ("during", {"after": START, "before": END}),
    "within-after": ("within-after", {"after": START, "horizon": 0.25}),
    "within-before": ("within-before", {"before": END, "horizon": 0.25}),
}


def window(name: str, invariant: bool = False, t: np.ndarray = T) -> P.Window:
    suffix, kw = WINDOWS[name]
    return P.select_window(t, EVENTS, suffix, kw.get("after"), kw.get("before"), kw.get("horizon"), invariant)


def recording(q: np.ndarray, qd: np.ndarray | None = None, tau: np.ndarray | None = None, **kw) -> Recording:
    n = len(T)
    q = np.broadcast_to(q, (n, 7)).copy()
    z = np.zeros((n, 7))
    return Recording(T, q, z.copy() if qd is None else qd, z.copy() if tau is None else tau, JOINTS, **kw)


def run(check) -> tuple[bool, M.Margin | None]:
    """(verdict, margin) of a predicate call."""
    try:
        out = check()
    except P.ClauseFailed as exc:
        return False, exc.margin
    return True, out.margin


# --- hand-computed margins, every window kind ------------------------------------------------------------


# joint_1 at q = 0.4 t (0 … 0.8 rad over 2 s), goal 0, tolerance 0.5 rad: the error is 0.4 t
RAMP_MARGINS = {
    "none": 0.5 - 0.8,  # the last sample, t = 2: error 0.8
    "before": 0.5 - 0.6,  # every sample up to t = 1.5: the largest error, 0.6
    "after": 0.5 - 0.8,  # 0.5 … 2 s: 0.8
    "during": 0.5 - 0.6,  # 0.5 … 1.5 s: 0.6
    "within-after": 0.5 - 0.2,  # some sample of 0.5 … 0.75 s: the smallest error, 0.2 at t = 0.5
    "within-before": 0.5 - 0.5,  # some sample of 1.25 … 1.5 s: 0.5 at t = 1.25 (on the bound: holds)
}


@pytest.mark.parametrize("name", sorted(RAMP_MARGINS))
def test_at_configuration_margin_per_window(name: str) -> None:
    q = np.zeros((len(T), 7))
    q[:, 0] = 0.4 * T
    ok, m = run(lambda: P.at_configuration(recording(q), window(name), [0.0] * 7, 0.5, "k:home"))
    assert m is not None and m.unit == "rad" and m.scale == 0.5
    assert m.value == pytest.approx(RAMP_MARGINS[name], abs=1e-12)
    assert m.norm == pytest.approx(RAMP_MARGINS[name] / 0.5, abs=1e-12)
    assert ok is (m.value >= 0)


@pytest.mark.parametrize("name", sorted(RAMP_MARGINS))
def test_is_near_margin_per_window(name: str) -> None:
    ee = np.column_stack([0.4 * T, np.zeros_like(T), np.full_like(T, 1.0)])  # 0.4 t m from (0, 0, 1)
    ok, m = run(lambda: P.is_near(ee, T, window(name), np.array([0.0, 0.0, 1.0]), 0.5, "k:cup"))
    assert m is not None and m.unit == "m"
    assert m.value == pytest.approx(RAMP_MARGINS[name], abs=1e-12)
    assert ok is (m.value >= 0)


def test_in_state_margin_is_the_bound_minus_the_joint_error() -> None:
    rec = recording(np.zeros(7), objects={"door-1/hinge": 1.6 - 0.1 * T})  # 1.6 rad - 0.1 t from the state
    ok, m = run(lambda: P.in_state(rec, window("during"), {"door-1/hinge": 1.6}, 0.2, "k:door", "open"))
    assert ok and m.value == pytest.approx(0.2 - 0.15, abs=1e-12) and m.norm == pytest.approx(0.25)  # 0.15 at 1.5 s
    ok, m = run(lambda: P.in_state(rec, window("none"), {"door-1/hinge": 1.6}, 0.1, "k:door", "open"))
    assert not ok and m.value == pytest.approx(0.1 - 0.2, abs=1e-12)  # 0.2 at the end


def test_holds_still_margin_takes_the_larger_of_motion_and_speed() -> None:
    q = np.zeros((len(T), 7))
    q[:, 2] = 0.01 * T  # joint_3 drifts 0.01 rad/s: 0.02 rad by the end
    qd = np.zeros((len(T), 7))
    qd[:, 2] = 0.01
    qd[120, 4] = 0.03  # one sample of joint_5 at 0.03 rad/s (t = 1.2 s)
    rec = recording(q, qd)
    ok, m = run(lambda: P.holds_still(rec, window("none", invariant=True), 0.05))
    assert ok and m.unit == "rad/s" and m.value == pytest.approx(0.05 - 0.03) and m.norm == pytest.approx(0.4)
    ok, m = run(lambda: P.holds_still(rec, window("before", invariant=True), 0.025))  # 0..1.5 s: 0.015 rad, 0.03
    assert not ok and m.value == pytest.approx(0.025 - 0.03)
    ok, m = run(lambda: P.holds_still(rec, window("within-after", invariant=True), 0.005))  # 0.5..0.75 s: motion
    assert not ok and m.unit == "rad/s" and m.value == pytest.approx(0.005 - 0.01)
    qd[:, 2], qd[120, 4] = 0.0, 0.0
    ok, m = run(lambda: P.holds_still(recording(q, qd), window("after", invariant=True), 0.05))  # 1.5 s of drift
    assert ok and m.unit == "rad" and m.value == pytest.approx(0.05 - 0.015, abs=1e-12)


LIMITS = {
    "position": (np.full(7, -2.0), np.full(7, 2.0)),
    "velocity": (np.full(7, -1.0), np.full(7, 1.0)),
    "effort": (np.full(7, -10.0), np.full(7, 10.0)),
}


def test_moves_safely_margin_is_the_weakest_limit_then_the_clearance() -> None:
    qd = np.zeros((len(T), 7))
    qd[100, 1] = 0.6  # 60 % of the velocity limit at t = 1 s
    q = np.zeros((len(T), 7))
    q[:, 6] = 1.5  # 0.5 rad inside the upper limit of a half range 2: normalised 0.25
    rec = recording(q, qd)
    win = window("none", invariant=True)
    ok, m = run(lambda: P.moves_safely(rec, win, LIMITS, [], "x"))
    assert ok and m.unit == "rad" and m.value == pytest.approx(0.5) and m.norm == pytest.approx(0.25)
    q[:, 6] = 0.0
    ok, m = run(lambda: P.moves_safely(recording(q, qd), win, LIMITS, [], "x"))
    assert ok and m.unit == "rad/s" and m.value == pytest.approx(0.4) and m.norm == pytest.approx(0.4)
    ok, m = run(lambda: P.moves_safely(recording(q, qd), win, LIMITS, [], "x", clearance=0.01))
    assert ok and m.unit == "m" and m.value == pytest.approx(0.01) and m.norm == pytest.approx(0.01 / 0.05)
    ok, m = run(lambda: P.moves_safely(recording(q, qd), win, LIMITS, [], "x", clearance=-0.003))
    assert ok and m.value == 0.0  # no contact reported: a geometric overlap does not decide the verdict
    qd[150, 3] = -1.2  # 0.2 rad/s past the limit at t = 1.5 s
    ok, m = run(lambda: P.moves_safely(recording(q, qd), win, LIMITS, [], "x"))
    assert not ok and m.unit == "rad/s" and m.value == pytest.approx(-0.2) and m.norm == pytest.approx(-0.2)
    ok, m = run(lambda: P.moves_safely(recording(q, qd), window("before", invariant=True), LIMITS, [], "x"))
    assert not ok and m.value == pytest.approx(-0.2)  # t = 1.5 s is the window's last sample
    ok, m = run(lambda: P.moves_safely(recording(q, qd), window("within-after", invariant=True), LIMITS, [], "x"))
    assert ok and m.norm == pytest.approx(1.0)  # 0.5 … 0.75 s: nothing moves, q = 0 is 2 rad from either limit


def test_moves_safely_margin_of_contacts_and_stops() -> None:
    rec = recording(np.zeros(7))
    win = window("none", invariant=True)
    deep = [
        Contact(1.0, "forearm_link", "wall", penetration=0.004),
        Contact(1.1, "forearm_link", "wall", penetration=0.01),
    ]
    ok, m = run(lambda: P.moves_safely(rec, win, LIMITS, deep, "mujoco contacts"))
    assert not ok and m.unit == "m" and m.value == pytest.approx(-0.01) and m.norm == pytest.approx(-0.2)
    ok, m = run(lambda: P.moves_safely(rec, win, LIMITS, [Contact(1.0, "forearm_link", "wall")], "mujoco contacts"))
    assert not ok and m == M.discrete(False)  # no penetration depth: the discrete margin
    ok, m = run(lambda: P.moves_safely(rec, window("before", invariant=True), LIMITS, [deep[0]], "x"))
    assert not ok and m.value == pytest.approx(-0.004)
    ok, m = run(lambda: P.moves_safely(rec, window("within-after", invariant=True), LIMITS, deep, "x"))
    assert ok  # the contacts are after 0.75 s
    stopped = recording(np.zeros(7), protective_stop=True)
    assert run(lambda: P.moves_safely(stopped, win, LIMITS, [], "x")) == (False, M.discrete(False))


# the box x, y, z in [0, 1]; the point moves along x at 1 m/s (x = t), y = z = 0.5
BOX_MARGINS = {
    "none": -1.0,  # the last sample, x = 2: 1 m past the face x = 1
    "before": -0.5,  # up to x = 1.5
    "after": -1.0,  # from x = 0.5 to 2
    "during": -0.5,  # 0.5 … 1.5
    "within-after": 0.5,  # some sample of x in 0.5 … 0.75: the best, 0.5 from every face at the centre
    "within-before": -0.25,  # some sample of x in 1.25 … 1.5: the best, 0.25 past x = 1
}


@pytest.mark.parametrize("name", sorted(BOX_MARGINS))
def test_located_at_margin_is_the_signed_distance_to_the_faces(name: str) -> None:
    box = WorkspaceBinding("k:ws", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    pts = np.column_stack([T, np.full_like(T, 0.5), np.full_like(T, 0.5)])
    ok, m = run(lambda: P.located_at(pts, T, window(name), box, "the end frame", "k:ws"))
    assert m.unit == "m" and m.scale == 0.5
    assert m.value == pytest.approx(BOX_MARGINS[name] + 1e-9, abs=1e-12)  # the contains tolerance, 1e-9 m
    assert ok is (m.value >= 0)


def test_located_at_margin_in_a_turned_box() -> None:
    pose = np.eye(4)
    pose[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # turned 90° about z
    pose[:3, 3] = [2.0, 0.0, 0.0]
    box = WorkspaceBinding("k:ws", (-0.1, -0.2, 0.0), (0.1, 0.2, 0.5), world_pose=pose)
    # world (2.15, 0.05, 0.25) is local (0.05, -0.15, 0.25): 0.05 inside the local y face at -0.2
    one = np.array([[2.15, 0.05, 0.25]])
    ok, m = run(lambda: P.located_at(one, T[:1], P.Window(0, 0, 0.0, 0.0, "all", "now"), box, "p", "k:ws"))
    assert ok and m.value == pytest.approx(0.05 + 1e-9, abs=1e-12) and m.scale == pytest.approx(0.1)


def test_does_not_collide_has_a_discrete_margin() -> None:
    box = WorkspaceBinding("k:ws", (0.0, 0.0, 0.0), (1.0, 1.0, 0.5))
    win = P.Window(0, 10, 0.0, 1.0, "all", "whole")
    assert run(lambda: P.does_not_collide([], win, box.contains, "ws")) == (True, M.discrete(True))
    hit = Contact(0.5, "palm", "bin-2/bin", point=(0.5, 0.5, 0.1))
    assert run(lambda: P.does_not_collide([hit], win, box.contains, "ws")) == (False, M.discrete(False))


def test_keeps_distance_margin_in_a_room(tmp_path: Path) -> None:
    """A 4 m × 4 m room whose +x wall's inner face is at x = 2 m; the Gen3 at q = 0 stands at x = 1.9 m: its
    shoulder capsule (radius 0.04 m, on the base's axis) is the closest, 2 − 1.9 − 0.04 = 0.06 m from it."""
    (tmp_path / "room.floorplan").write_text(one_room("room", 4.0, 4.0))
    world = tmp_path / "room.world.json"
    world.write_text(
        '{"world": "room", "floorplan": "room.floorplan", "robot": {"model": [], "frame": "world", '
        '"pose": {"xyz": [1.9, 0, 0]}, "q0": [0, 0, 0, 0, 0, 0, 0]}}'
    )
    w = load_world(world)
    kin = P.Kinematics(w.robot, w.robot_mount, tmp_path / "cache")
    walls = wall_prisms(w.geometry)
    rec = Recording(T[:3], np.zeros((3, 7)), np.zeros((3, 7)), np.zeros((3, 7)), JOINTS)
    win = P.Window(0, 2, 0.0, 0.02, "all", "whole")
    ok, m = run(lambda: P.keeps_distance(rec, kin, walls, win, 0.05))
    assert ok and m.unit == "m" and m.value == pytest.approx(0.01, abs=1e-9) and m.norm == pytest.approx(0.2)
    ok, m = run(lambda: P.keeps_distance(rec, kin, walls, win, 0.08))
    assert not ok and m.value == pytest.approx(-0.02, abs=1e-9)
    assert P.clearance(rec, kin, walls, win) == pytest.approx(0.06, abs=1e-9)


def test_is_held_margin_is_the_drift_bound_minus_the_drift() -> None:
    from test_run_predicates import _held_recording

    rec, tcp = _held_recording()
    rec.object_poses = {"cube-1/cube": rec.object_poses["cube-1/cube"].copy()}
    rec.object_poses["cube-1/cube"][:, 2] -= 0.005 * rec.t  # it slides 5 mm/s down the pads for 1 s
    whole = P.Window(0, len(rec.t) - 1, 0.0, 1.0, "all", "whole")
    ok, m = run(lambda: P.is_held(rec, whole, "cube-1/cube", ["left_finger", "right_finger"], tcp, 0.01, "c"))
    assert ok and m.value == pytest.approx(0.005, abs=1e-9) and m.norm == pytest.approx(0.5, abs=1e-6)
    released, tcp2 = _held_recording(release_at=0.5, fall=True)
    ok, m = run(lambda: P.is_held(released, whole, "cube-1/cube", ["left_finger", "right_finger"], tcp2, 0.01, "c"))
    assert not ok and m == M.discrete(False)


# --- the sign agrees with the verdict, on random recordings ---------------------------------------------

_signal = st.lists(
    st.one_of(st.floats(-3.0, 3.0, allow_nan=False), st.just(math.nan), st.sampled_from([0.5, -0.5, 1.0])),
    min_size=len(T),
    max_size=len(T),
)


@settings(max_examples=150, deadline=None)
@given(
    values=_signal,
    bound=st.sampled_from([0.0, 0.5, 1.0, 0.25]),
    name=st.sampled_from(sorted(WINDOWS)),
    at_most=st.booleans(),
)
def test_judge_margin_sign_agrees_with_the_verdict(values, bound: float, name: str, at_most: bool) -> None:
    v = np.asarray(values)
    win = window(name)
    s = win.indices()
    ok, m = run(lambda: P.judge("x", v[s], T[s], bound, "m", win, [], at_most=at_most))
    assert ok is (m.norm >= 0), (ok, m)


@settings(max_examples=100, deadline=None)
@given(
    qd=st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=len(T), max_size=len(T)),
    q=st.lists(st.floats(-2.5, 2.5), min_size=len(T), max_size=len(T)),
    name=st.sampled_from(sorted(WINDOWS)),
    tol=st.sampled_from([0.5, 1.0, 2.0]),
)
def test_invariants_margin_sign_agrees_with_the_verdict(qd, q, name: str, tol: float) -> None:
    qm, qdm = np.zeros((len(T), 7)), np.zeros((len(T), 7))
    qm[:, 3], qdm[:, 5] = q, qd
    rec = recording(qm, qdm)
    win = window(name, invariant=True)
    for check in (lambda: P.moves_safely(rec, win, LIMITS, [], "x"), lambda: P.holds_still(rec, win, tol)):
        ok, m = run(check)
        assert ok is (m.norm >= 0), (ok, m)


@settings(max_examples=100, deadline=None)
@given(
    xs=st.lists(st.floats(-0.5, 1.5, allow_nan=False), min_size=len(T), max_size=len(T)),
    name=st.sampled_from(sorted(WINDOWS)),
)
def test_located_at_margin_sign_agrees_with_the_verdict(xs, name: str) -> None:
    box = WorkspaceBinding("k:ws", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    pts = np.column_stack([np.asarray(xs), np.full(len(T), 0.5), np.full(len(T), 0.5)])
    ok, m = run(lambda: P.located_at(pts, T, window(name), box, "p", "k:ws"))
    assert ok is (m.norm >= 0), (ok, m)


# --- a scenario's margin ------------------------------------------------------------------------------


def test_scenario_margin_is_the_smallest_clause_margin() -> None:
    clauses = [
        {"hook": "reach", "status": "passed"},  # a behaviour: no margin
        {"hook": "is_near", "status": "passed", **M.Margin(0.01, 0.02, "m").fields()},
        {"hook": "moves_safely", "status": "passed", **M.Margin(0.8, 1.0, "rad/s").fields()},
    ]
    out = M.scenario_margin(clauses, "passed")
    assert out == {"margin": 0.01, "margin_norm": 0.5, "margin_unit": "m", "margin_clause": 1}
    failed = [*clauses, {"hook": "holds_still", "status": "failed", **M.Margin(-0.01, 0.05, "rad").fields()}]
    assert M.scenario_margin(failed, "failed")["margin_clause"] == 3
    assert M.scenario_margin(failed, "failed")["margin_norm"] == pytest.approx(-0.2)
    assert M.scenario_margin(failed, "undefined") == {} and M.scenario_margin(failed, "error") == {}
    assert M.scenario_margin(clauses[:1], "passed") == {}
    assert M.scenario_margin(clauses, "failed")["margin_norm"] == -1.0  # a step failed, no clause measured it


def test_non_finite_margins_are_written_as_finite_numbers() -> None:
    assert M.Margin(-math.inf, 1.0, "m").fields()["margin"] == -M.FINITE
    assert M.finite(math.nan) == -M.FINITE and M.finite(math.inf) == M.FINITE and M.finite(0.25) == 0.25
