"""Predicates of executable scenarios on hand-built recordings, expected values worked out by hand.

The test world is one 4 m × 4 m room centred on the origin (walls 0.2 m thick, inner faces at x, y = ±2 m),
the embedded Gen3 mounted at (1.5, 0, 0) facing +x. At q = 0 the Gen3 stands straight up: every body origin
has x = 0 (its joint offsets are along y and z, see the model), so every capsule (radius 0.04 m) is
2 − 1.5 − 0.04 = 0.46 m from the wall at x = 2.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from exsce.bdd.run import predicates as P
from exsce.bdd.run.binding import WorkspaceBinding
from exsce.bdd.run.geometry import Prism, segment_prism_distance, wall_prisms
from exsce.bdd.run.recording import Contact, Recording
from exsce.bdd.steps import Iri, UndefinedPredicate
from exsce.env.world import load_world
from exsce.env.world.world import body_poses
from floorplan_support import one_room

ROOM = one_room("room", 4.0, 4.0)
JOINTS = tuple(f"joint_{k}" for k in range(1, 8))


def room_world(folder: Path, x: float = 1.5) -> Path:
    (folder / "room.floorplan").write_text(ROOM)
    world = folder / "room.world.json"
    world.write_text(
        '{"world": "room", "floorplan": "room.floorplan", "robot": {"model": [], "frame": "world", '
        f'"pose": {{"xyz": [{x}, 0, 0]}}, "q0": [0, 0, 0, 0, 0, 0, 0]}}}}'
    )
    return world


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("room")
    world = load_world(room_world(folder))
    kin = P.Kinematics(world.robot, world.robot_mount, folder / "cache")
    return world, kin


def recording(t: np.ndarray, q: np.ndarray, **kw) -> Recording:
    n = len(t)
    q = np.broadcast_to(q, (n, 7)).copy()
    qd = kw.pop("qd", np.zeros((n, 7)))
    tau = kw.pop("tau", np.zeros((n, 7)))
    return Recording(t, q, qd, tau, JOINTS, **kw)


T = np.round(np.arange(0, 201) * 0.01, 10)  # 0 … 2 s, 10 ms
EVENTS = {"https://ex.org/k#start": 0.5, "https://ex.org/k#end": 1.5}
START, END = Iri("k:start", "https://ex.org/k#start"), Iri("k:end", "https://ex.org/k#end")


# --- windows ------------------------------------------------------------------------------------


def test_windows_select_the_samples_of_each_time_constraint() -> None:
    w = P.select_window(T, EVENTS, "none")
    assert (w.i0, w.i1, w.mode) == (200, 200, "last")
    w = P.select_window(T, EVENTS, "none", invariant=True)
    assert (w.i0, w.i1, w.mode) == (0, 200, "all")
    w = P.select_window(T, EVENTS, "before", before=END)
    assert (w.i0, w.i1) == (0, 150)
    w = P.select_window(T, EVENTS, "after", after=START)
    assert (w.i0, w.i1) == (50, 200)
    w = P.select_window(T, EVENTS, "during", after=START, before=END)
    assert (w.i0, w.i1, w.t0, w.t1) == (50, 150, 0.5, 1.5)
    w = P.select_window(T, EVENTS, "within-after", after=START, horizon=0.25)
    assert (w.i0, w.i1, w.mode) == (50, 75, "some")
    w = P.select_window(T, EVENTS, "within-before", before=END, horizon=0.25)
    assert (w.i0, w.i1, w.mode) == (125, 150, "some")
    assert P.select_window(T, EVENTS, "within-after", after=START, horizon=0.25, invariant=True).mode == "all"


def test_an_event_no_behaviour_emitted_is_undefined() -> None:
    with pytest.raises(UndefinedPredicate, match="event k:gone is not emitted by any behaviour"):
        P.select_window(T, EVENTS, "after", after=Iri("k:gone", "https://ex.org/k#gone"))
    with pytest.raises(UndefinedPredicate, match="empty"):
        P.select_window(T, EVENTS, "during", after=END, before=START)


# --- is near / at configuration / holds still ---------------------------------------------------


def test_is_near_within_reports_the_first_time_and_fails_with_the_best_distance() -> None:
    # the end frame approaches p along x at 1 m/s, from 1 m away at t = 0.5 s: distance 1.5 - t
    p = np.array([1.0, 2.0, 0.5])
    ee = p + np.column_stack([np.clip(1.5 - T, 0, None), np.zeros_like(T), np.zeros_like(T)])
    win = P.select_window(T, EVENTS, "within-after", after=START, horizon=1.0)  # 0.5 … 1.5 s
    out = P.is_near(ee, T, win, p, 0.0205, "k:cup")
    assert out.measured == pytest.approx(0.02) and out.message.endswith("at t = 1.480 s")
    win = P.select_window(T, EVENTS, "within-after", after=START, horizon=0.5)  # best at 1.0 s: 0.5 m
    with pytest.raises(P.ClauseFailed, match=r"never ≤ 0.02 m .*best 0.5 m at t = 1.000 s") as exc:
        P.is_near(ee, T, win, p, 0.02, "k:cup")
    assert exc.value.measured == pytest.approx(0.5) and exc.value.bound == 0.02
    # no time constraint: the last sample (distance 0)
    assert P.is_near(ee, T, P.select_window(T, EVENTS, "none"), p, 0.02, "k:cup").measured == 0.0


def test_at_configuration_measures_the_largest_joint_error() -> None:
    goal = np.array([0, 0.3, 0, 1.2, 0, 0.8, 0])
    q = np.tile(goal, (len(T), 1))
    q[:, 3] += 0.05 * (2.0 - T)  # joint_4 converges linearly: 0.1 rad at t = 0, 0 at 2 s
    rec = recording(T, q)
    assert P.at_configuration(rec, P.select_window(T, EVENTS, "none"), goal, 0.01, "home").measured == 0.0
    with pytest.raises(P.ClauseFailed, match=r"0.075 rad at t = 0.500 s, bound ≤ 0.01 rad") as exc:
        P.at_configuration(rec, P.select_window(T, EVENTS, "after", after=START), goal, 0.01, "home")
    assert exc.value.measured == pytest.approx(0.075)


def test_holds_still_bounds_drift_and_velocity() -> None:
    q = np.zeros((len(T), 7))
    q[:, 1] = 0.001 * T  # 1 mrad/s drift of joint_2
    qd = np.zeros((len(T), 7))
    qd[:, 1] = 0.001
    rec = recording(T, q, qd=qd)
    win = P.select_window(T, EVENTS, "during", after=START, before=END)
    assert P.holds_still(rec, win, 0.002).measured == pytest.approx(0.001)
    with pytest.raises(P.ClauseFailed, match=r"joint_2 moved 0.001 rad .*at t = 1.500 s.*bound ≤ 0.0005 rad"):
        P.holds_still(rec, win, 0.0005)
    qd[120, 5] = 0.3
    with pytest.raises(P.ClauseFailed, match=r"joint_6 velocity 0.3 rad/s at t = 1.200 s"):
        P.holds_still(recording(T, q, qd=qd), win, 0.002)


# --- moves safely ---------------------------------------------------------------------------------


def test_a_velocity_spike_above_the_limit_fails_moves_safely(room) -> None:
    world, _ = room
    limits = P.joint_limits(world.robot)
    qd = np.zeros((len(T), 7))
    qd[100, 2] = -2.0  # joint_3's limit is 1.3963 rad/s
    rec = recording(T, np.zeros(7), qd=qd)
    win = P.select_window(T, EVENTS, "none", invariant=True)
    with pytest.raises(P.ClauseFailed) as exc:
        P.moves_safely(rec, win, limits, [], "geometric check")
    assert "joint_3 velocity -2 rad/s at t = 1.000 s outside its limits [-1.3963, 1.3963] rad/s" in exc.value.message
    assert exc.value.signals == ["qd_joint_3"]
    # outside the window it does not count
    before = P.select_window(T, EVENTS, "before", before=START)
    assert P.moves_safely(rec, before, limits, [], "geometric check").measured == 0.0


def test_moves_safely_checks_position_effort_contacts_stops_and_failures(room) -> None:
    world, _ = room
    limits = P.joint_limits(world.robot)
    win_all = P.select_window(T, EVENTS, "none", invariant=True)
    win_before = P.select_window(T, EVENTS, "before", before=START)  # 0 … 0.5 s
    q = np.zeros((len(T), 7))
    q[150, 3] = 2.6  # joint_4 limits ±2.57
    with pytest.raises(P.ClauseFailed, match=r"joint_4 position 2.6 rad at t = 1.500 s outside its limits"):
        P.moves_safely(recording(T, q), win_all, limits, [], "x")
    assert P.moves_safely(recording(T, q), win_before, limits, [], "x").measured == 0.0
    tau = np.zeros((len(T), 7))
    tau[20, 6] = 9.5  # joint_7 effort limit 9 N·m
    with pytest.raises(P.ClauseFailed, match=r"joint_7 effort 9.5 N·m at t = 0.200 s outside its limits \[-9, 9\]"):
        P.moves_safely(recording(T, np.zeros(7), tau=tau), win_all, limits, [], "x")
    contact = Contact(1.0, "forearm_link", "r-wall-1[0]", penetration=0.004)
    with pytest.raises(P.ClauseFailed, match=r"contact of forearm_link with r-wall-1\[0\] at t = 1.000 s"):
        P.moves_safely(recording(T, np.zeros(7)), win_all, limits, [contact], "mujoco contacts")
    assert P.moves_safely(recording(T, np.zeros(7)), win_before, limits, [contact], "mujoco contacts")
    with pytest.raises(P.ClauseFailed, match="protective stop"):
        P.moves_safely(recording(T, np.zeros(7), protective_stop=True), win_all, limits, [], "x")
    with pytest.raises(P.ClauseFailed, match="the run failed: the mock died"):
        P.moves_safely(recording(T, np.zeros(7), failure="the mock died"), win_all, limits, [], "x")


# --- geometry: distance to the walls -----------------------------------------------------------------


def test_segment_to_prism_distance_by_hand() -> None:
    box = Prism("b", "wall", np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), 0.0, 2.0)
    a = np.array([[-0.3, -1.0, 1.0], [2.0, 2.0, 3.0], [0.5, 0.5, 0.5], [-1.0, 0.5, 3.0]])
    b = np.array([[-0.3, 2.0, 1.0], [3.0, 3.0, 3.0], [0.6, 0.5, 0.5], [2.0, 0.5, 3.0]])
    d = segment_prism_distance(a, b, box)
    # parallel to a face 0.3 m away; from the corner (1, 1, 2): (1, 1, 1) away; inside; 1 m above the top
    assert d == pytest.approx([0.3, math.sqrt(3.0), 0.0, 1.0], abs=1e-9)


def test_keeps_distance_over_a_joint_1_sweep(room) -> None:
    world, kin = room
    walls = wall_prisms(world.geometry)
    # joint_1 turns 0 → -π/2 over 0 … 1 s (then stays): the arm's origins, at x = 0 and y down to -y_b
    # upright (independent FK of exsce.env), swing about the vertical axis to x up to y_b, so the capsules
    # come y_b closer to the wall at x = 2 (the capsules' extreme points are body origins)
    upright = body_poses(world.robot, np.eye(4), [0.0] * 7)
    y_b = -min(m[1, 3] for m in upright.values())
    turned = body_poses(world.robot, np.eye(4), [-math.pi / 2] + [0.0] * 6)
    x_max = max(m[0, 3] for m in turned.values())
    assert 0.02 < y_b < 0.03 and x_max == pytest.approx(y_b, abs=1e-12)
    q = np.zeros((len(T), 7))
    q[:, 0] = -np.clip(T, 0, 1) * math.pi / 2
    rec = recording(T, q)
    win = P.select_window(T, {}, "none", invariant=True)
    out = P.keeps_distance(rec, kin, walls, win, 0.05)
    assert out.measured == pytest.approx(0.46 - y_b, abs=1e-6)
    before = P.select_window(T, {"e": 0.0}, "before", before="e")  # only t = 0: upright
    assert P.keeps_distance(rec, kin, walls, before, 0.05).measured == pytest.approx(0.46, abs=1e-9)
    with pytest.raises(P.ClauseFailed, match=r"distance to the walls 0.43\d+ m \(.* to r-wall-1\[0\] at t = 1.000 s\)"):
        P.keeps_distance(rec, kin, walls, win, 0.45)


def test_geometric_contact_of_a_moving_capsule_with_a_wall(tmp_path: Path) -> None:
    world = load_world(room_world(tmp_path, x=1.97))  # the shoulder capsule (x = 0, r 0.04) is 1 cm into the wall
    kin = P.Kinematics(world.robot, world.robot_mount, tmp_path / "cache")
    solids = wall_prisms(world.geometry)
    contacts = P.geometric_contacts(recording(T[:3], np.zeros(7)), kin, solids)
    assert len(contacts) == 3 and contacts[0].world_body == "r-wall-1[0]"
    assert contacts[0].penetration == pytest.approx(0.01, abs=1e-9)
    assert {c.robot_body for c in contacts} <= {"shoulder_link", "half_arm_1_link", "half_arm_2_link", "forearm_link"}


# --- located at, in state ------------------------------------------------------------------------


def test_located_at_and_in_state() -> None:
    inside = WorkspaceBinding("k:ws", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    pts = np.column_stack([T, np.full_like(T, 0.5), np.full_like(T, 0.5)])  # leaves the box at t = 1 s
    before = P.select_window(T, EVENTS, "before", before=START)
    assert P.located_at(pts, T, before, inside, "the end frame", "k:ws").measured == "inside"
    with pytest.raises(P.ClauseFailed, match=r"at \(1.010, 0.500, 0.500\) m \(t = 1.010 s\) is outside k:ws"):
        P.located_at(pts, T, P.select_window(T, EVENTS, "none", invariant=True), inside, "the end frame", "k:ws")
    rec = recording(T, np.zeros(7))
    with pytest.raises(UndefinedPredicate, match="does not simulate objects"):
        P.in_state(rec, before, {"door-1/hinge": 1.6}, 0.05, "k:door", "door-fully-opened")
    rec.objects = {"door-1/hinge": np.clip(T, 0, 1.6)}
    door = {"door-1/hinge": 1.6}
    assert P.in_state(rec, P.select_window(T, EVENTS, "none"), door, 0.05, "k:door", "open").measured == 0.0
    during = P.select_window(T, EVENTS, "during", after=START, before=END)
    with pytest.raises(P.ClauseFailed, match=r"joint error from state open 1.1 rad or m at t = 0.500 s"):
        P.in_state(rec, during, door, 0.05, "k:door", "open")


def test_door_push_plan_by_hand() -> None:
    """The shipped door at the world origin: hinge at (-0.025, 0.025) about z, leaf 0.05 × 0.93 m in the hinge's
    frame x ∈ [0, 0.05], y ∈ [0, 0.93]. Opening (the angle grows) moves the leaf towards -x, so it is pushed on
    its +x face (x = 0.05), half its width (0.465 m) from the hinge: at angle θ that point is
    hinge + Rz(θ)·(0.05, 0.465), the face's outward normal (cos θ, sin θ)."""
    from exsce.bdd.run.geometry import door_push
    from exsce.env.world.objects import load_object
    from exsce.env.world.world import Instance

    door = Instance("d", load_object("door"), "world", np.eye(4), np.eye(4), "door-fully-closed", [0.0])
    plan = door_push(door, 0.8, 1.6)

    def at(theta: float, off: float) -> list[float]:
        c, s = math.cos(theta), math.sin(theta)
        x, y = 0.05 + off, 0.465
        return [-0.025 + c * x - s * y, 0.025 + s * x + c * y, 0.8]

    assert plan.joint == "d/hinge" and (plan.start, plan.goal) == (0.0, 1.6)
    assert plan.approach == pytest.approx(at(0.0, 0.1), abs=1e-12)
    assert plan.angles == pytest.approx(np.arange(1, 17) * 0.1)
    assert plan.pushes[0] == pytest.approx(at(0.1, 0.03), abs=1e-12)
    assert plan.pushes[-1] == pytest.approx(at(1.6, 0.03), abs=1e-12)
    assert plan.axis == pytest.approx([0.0, 0.0, 1.0])


def _held_recording(release_at: float | None = None, fall: bool = False) -> tuple[Recording, np.ndarray]:
    """1 s at 1 ms: the TCP rises 0.1 m; a 5 cm object between two pads follows it 1 mm below, the pads touch it
    every step (until ``release_at``); after the release it stays (or, ``fall``, drops to the table)."""
    t = np.arange(0, 1.001, 0.001)
    tcp = np.column_stack([np.full_like(t, 0.4), np.zeros_like(t), 0.8 + 0.1 * t])
    obj = tcp + np.array([0.0, 0.0, -0.001])
    contacts = []
    for ti in t:
        if release_at is not None and ti > release_at:
            break
        contacts += [Contact(float(ti), pad, "cube-1/cube") for pad in ("left_finger", "right_finger")]
    if release_at is not None:
        after = t > release_at
        obj[after] = obj[np.argmax(after) - 1]
        if fall:
            obj[after, 2] = 0.775
    poses = np.column_stack([obj, np.zeros((len(t), 3)), np.ones(len(t))])
    rec = recording(t, np.zeros((len(t), 7)), contacts=contacts, object_poses={"cube-1/cube": poses})
    return rec, tcp


def test_is_held_measures_the_drift_from_the_tcp_while_both_pads_touch() -> None:
    rec, tcp = _held_recording()
    pads = ["left_finger", "right_finger"]
    out = P.is_held(rec, P.Window(0, len(rec.t) - 1, 0.0, 1.0, "all", "whole"), "cube-1/cube", pads, tcp, 0.01, "c")
    assert out.measured == pytest.approx(0.0, abs=1e-12)  # it moves with the TCP: no drift
    lagging = Recording(**{**rec.__dict__})
    lagging.object_poses = {"cube-1/cube": rec.object_poses["cube-1/cube"].copy()}
    lagging.object_poses["cube-1/cube"][:, 2] -= 0.005 * rec.t  # it slides 5 mm/s down the pads
    out = P.is_held(lagging, P.Window(0, len(rec.t) - 1, 0.0, 1.0, "all", "whole"), "cube-1/cube", pads, tcp, 0.01, "c")
    assert out.measured == pytest.approx(0.005, abs=1e-9)  # hand-computed: 5 mm/s for 1 s
    with pytest.raises(
        P.ClauseFailed, match=r"drift of c from the TCP while held 0\.005 m at t = 1\.000 s, bound ≤ 0\.0049 m"
    ):
        P.is_held(lagging, P.Window(0, len(rec.t) - 1, 0.0, 1.0, "all", "whole"), "cube-1/cube", pads, tcp, 0.0049, "c")


def test_is_held_fails_at_the_release_and_reports_the_fall() -> None:
    rec, tcp = _held_recording(release_at=0.5, fall=True)
    pads = ["left_finger", "right_finger"]
    with pytest.raises(P.ClauseFailed) as exc:
        P.is_held(rec, P.Window(0, len(rec.t) - 1, 0.0, 1.0, "all", "whole"), "cube-1/cube", pads, tcp, 0.01, "c")
    msg = exc.value.message
    assert "c is not held at t = 0.502 s" in msg and "left_finger, right_finger not in contact" in msg  # 1.5 ms after
    assert "it fell 0.074 m (from z = 0.849 to 0.775 m) by t = 0.501 s" in msg
    late = P.Window(700, len(rec.t) - 1, 0.7, 1.0, "all", "after")  # after the release: never touched there
    with pytest.raises(P.ClauseFailed, match=r"never touches it; it fell 0\.074 m"):
        P.is_held(rec, late, "cube-1/cube", pads, tcp, 0.01, "c")
    some = P.Window(0, len(rec.t) - 1, 0.0, 1.0, "some", "within")  # held at some sample: passes
    assert P.is_held(rec, some, "cube-1/cube", pads, tcp, 0.01, "c").measured == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(UndefinedPredicate, match="fewer than two moving pads"):
        P.is_held(rec, some, "cube-1/cube", pads[:1], tcp, 0.01, "c")


def test_does_not_collide_counts_the_contact_points_inside_the_workspace() -> None:
    box = P.Window(0, 10, 0.0, 1.0, "all", "whole")

    def contains(p: np.ndarray) -> bool:  # the box x, y in [0, 1], z in [0, 0.5]
        return bool(np.all(p >= [0, 0, 0]) and np.all(p <= [1, 1, 0.5]))

    outside = Contact(0.5, "left_finger", "bin-2/bin", point=(0.5, 0.5, 0.5 + 1e-6))
    late = Contact(1.0 + 1e-6, "palm", "bin-2/bin", point=(0.5, 0.5, 0.1))  # just after the window
    assert P.does_not_collide([outside, late], box, contains, "ws").measured == 0
    inside = [
        Contact(0.25, "palm", "bin-2/bin", point=(0.5, 0.5, 0.5)),
        Contact(0.3, "palm", "bin-2/bin", point=(1, 1, 0)),
    ]
    with pytest.raises(P.ClauseFailed, match=r"contact of palm with bin-2/bin inside ws at t = 0\.250 s \(2 contact"):
        P.does_not_collide([outside, *inside, Contact(0.4, "palm", "x")], box, contains, "ws")  # no point: not counted
