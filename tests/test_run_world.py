"""The scenario world: step semantics with a scripted driver, geometry against MuJoCo, and sim end to end."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from exsce.bdd.run.evidence import read_signals
from exsce.bdd.run.jobs import Job
from exsce.bdd.run.predicates import ClauseFailed
from exsce.bdd.run.recording import Contact, Recording, RunPlan
from exsce.bdd.run.world import open_world
from exsce.bdd.steps import Iri, Quantity, UndefinedPredicate
from exsce.env.world.world import body_poses

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "world"
K = "https://example.org/k#"


def k(name: str) -> Iri:
    return Iri(f"k:{name}", K + name)


BINDING = {
    "world": "two.world.json",
    "prefixes": {"k": K},
    "agents": {"k:gen3": {}},
    "objects": {
        "k:cup": {"position": [0.5, 0.0, 0.3], "frame": "robot", "approach": [0, 0, 0.1]},
        "k:door": {"instance": "door-1"},
    },
    "workspaces": {"k:ws": {"box": {"min": [0.4, -0.2, 0.4], "max": [0.8, 0.2, 0.8]}, "frame": "robot"}},
    "configurations": {"k:home": [0, 0.3, 0, 1.2, 0, 0.8, 0], "k:ready": [0.2, 0.5, 0, 1.5, 0, 0.6, 0]},
}


class ScriptedDriver:
    """A test double of a target: every segment takes 1 s at its goal configuration (hold: the start q)."""

    target = "sim"

    def __init__(self, capabilities=frozenset({"hold", "move", "reach"})) -> None:
        self.capabilities = capabilities
        self.plans: list[RunPlan] = []
        self.closed = 0

    def run(self, plan: RunPlan, work_dir: Path) -> Recording:
        self.plans.append(plan)
        t, q, events = [0.0], [plan.q0], {"run-start": 0.0}
        now, cur = 0.0, plan.q0
        for seg in plan.segments:
            events[seg.start_event] = now
            cur = seg.q_goal or cur
            for _ in range(100):
                now = round(now + 0.01, 10)
                t.append(now)
                q.append(cur)
            events[seg.end_event] = now
        events["run-end"] = now
        n = len(t)
        return Recording(
            np.array(t),
            np.array(q),
            np.zeros((n, 7)),
            np.zeros((n, 7)),
            tuple(f"joint_{i}" for i in range(1, 8)),
            events,
        )

    def close(self) -> None:
        self.closed += 1


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    f = tmp_path_factory.mktemp("world")
    for name in ("two.world.json", "two.floorplan"):
        shutil.copy(DATA / name, f / name)
    (f / "run.json").write_text(json.dumps(BINDING))
    return f


def job(folder: Path, target: str = "sim", binding: Path | None = None) -> Job:
    return Job(
        feature=str(folder / "x.feature"),
        line=3,
        scenario="s",
        target=target,
        binding=str(binding or folder / "run.json"),
        world=None,
        work_dir=str(folder / "work"),
        cache_dir=str(folder / "cache"),
    )


def test_givens_set_q0_whens_queue_and_the_first_then_runs_once(folder: Path) -> None:
    drv = ScriptedDriver()
    w = open_world(job(folder), driver=drv)
    w.at_configuration(agn=k("gen3"), cfg=k("ready"))
    w.hold(agn=k("gen3"), duration=Quantity(500, "ms"), suffix="during", after=k("h0"), before=k("h1"))
    w.move_to(agn=k("gen3"), cfg=k("home"), suffix="during", after=k("m0"), before=k("m1"))
    w.reach(agn=k("gen3"), obj=k("cup"), suffix="during", after=k("r0"), before=k("r1"))
    assert drv.plans == []  # nothing runs before a Then
    w.at_configuration(agn=k("gen3"), cfg=k("home"), suffix="during", after=k("m1"), before=k("r0"))
    w.holds_still(agn=k("gen3"), tol=Quantity(0.01, "rad"), suffix="during", after=k("h0"), before=k("h1"))
    assert len(drv.plans) == 1 and drv.closed == 1
    plan = drv.plans[0]
    assert plan.q0 == (0.2, 0.5, 0, 1.5, 0, 0.6, 0)
    hold, move, reach = plan.segments
    assert (hold.kind, hold.controller, hold.duration_s, hold.start_event, hold.end_event) == (
        "hold",
        "move",
        0.5,
        K + "h0",
        K + "h1",
    )
    assert (move.kind, move.q_goal, move.duration_s, move.settle_s) == ("move", (0, 0.3, 0, 1.2, 0, 0.8, 0), 10.0, 0.5)
    # reach: the end frame's orientation at the reach's start (q = home, independent FK of exsce.env) and the
    # cup's reach point in the robot's root frame: (0.5, 0, 0.3) + approach (0, 0, 0.1)
    world = w.world
    rot = body_poses(world.robot, np.eye(4), [0, 0.3, 0, 1.2, 0, 0.8, 0])["end_effector_link"][:3, :3]
    assert reach.kind == "reach" and reach.pose_goal is not None
    assert np.array(reach.pose_goal[:9]) == pytest.approx(rot.ravel(order="F"), abs=1e-9)
    assert np.array(reach.pose_goal[9:]) == pytest.approx([0.5, 0.0, 0.4], abs=1e-12)
    # a behaviour after a Then is undefined; the run is not repeated
    with pytest.raises(UndefinedPredicate, match="after a Then"):
        w.hold(agn=k("gen3"), duration=Quantity(1, "s"))
    record = w.finish()
    assert len(drv.plans) == 1 and record is w.finish()
    w.close()
    assert drv.closed == 1
    assert record["events"] == {
        "run-start": 0.0,
        "k:h0": 0.0,
        "k:h1": 1.0,
        "k:m0": 1.0,
        "k:m1": 2.0,
        "k:r0": 2.0,
        "k:r1": 3.0,
        "run-end": 3.0,
    }
    statuses = [(c["hook"], c["status"]) for c in record["clauses"]]
    assert statuses == [
        ("at_configuration", "passed"),
        ("hold", "passed"),
        ("move_to", "passed"),
        ("reach", "passed"),
        ("at_configuration", "passed"),
        ("holds_still", "passed"),
        ("hold", "undefined"),
    ]
    assert "signals" not in record and record["signals_file"] == "signals.npz"  # the arrays are in the npz
    saved = read_signals(folder / "work" / record["signals_file"])
    sig = saved.decimated()
    assert len(sig["t"]) == 301 and {"q_joint_1", "qd_joint_7", "tau_joint_3", "ee_x", "ee_dist", "wall_dist"} <= set(
        sig
    )
    named = {s for c in record["clauses"] for s in c.get("signals") or []}
    full = saved.full()
    assert set(full) - {"t"} == named - {"wall_dist"}  # every signal a clause names, at full rate (301 samples)
    rec = w.recording
    assert rec is not None and full["t"].tolist() == rec.t.tolist()
    for j, name in enumerate(rec.joints):
        if f"q_{name}" in full:
            assert full[f"q_{name}"] == pytest.approx(rec.q[:, j], rel=1e-7, abs=1e-7)  # float32
    json.dumps(record)  # JSON-able


def test_givens_are_evaluated_on_the_initial_state(folder: Path) -> None:
    drv = ScriptedDriver()
    w = open_world(job(folder), driver=drv)
    # the initial end frame is not near the cup: 0 m is not reached, the distance is reported
    with pytest.raises(ClauseFailed, match=r"end-frame distance to k:cup .* m at t = 0.000 s.*in the initial state"):
        w.is_near(agn=k("gen3"), obj=k("cup"))
    w.in_state(obj=k("door"), state=k("door-partially-opened"))  # the world's state: passes on every target
    with pytest.raises(ClauseFailed, match=r"k:door joint error from state door-fully-opened 0.9 rad or m"):
        w.in_state(obj=k("door"), state=k("door-fully-opened"))
    w.located_at(obj=k("gen3"), ws=k("ws"))  # at q0 the end frame is 0.56 m in front of the base, 0.6 m up
    w.moves_safely(agn=k("gen3"))
    assert drv.plans == []
    # Then without any behaviour: on the initial state, said so in the notes
    w.begin_step("then")
    w.keeps_distance(agn=k("gen3"), dist=Quantity(5, "cm"))
    record = w.finish()
    assert drv.plans == [] and "no behaviour was queued" in " ".join(record["notes"])


def test_undefined_with_reasons(folder: Path) -> None:
    w = open_world(job(folder), driver=ScriptedDriver())
    with pytest.raises(UndefinedPredicate, match="agent k:robot is not bound"):
        w.moves_safely(agn=k("robot"))
    with pytest.raises(UndefinedPredicate, match="object k:mug is not bound"):
        w.reach(agn=k("gen3"), obj=k("mug"))
    with pytest.raises(UndefinedPredicate, match="no gripper"):
        w.is_held(obj=k("cup"), agn=k("gen3"))
    with pytest.raises(UndefinedPredicate, match="the sim target cannot run 'open_door'"):
        w.open_door(agn=k("gen3"), obj=k("door"))
    # a Then after a behaviour that could not run would judge a run without it: undefined too
    w.begin_step("then")
    with pytest.raises(UndefinedPredicate, match=r"could not run \(open_door: the sim target cannot run"):
        w.moves_safely(agn=k("gen3"))
    assert [c["status"] for c in w.finish()["clauses"]].count("undefined") == 5
    w = open_world(job(folder), driver=ScriptedDriver())
    with pytest.raises(UndefinedPredicate, match="object k:plate is not bound"):
        w.scene_objects(table=[("k:cup",), ("k:plate",)])
    w.scene_objects(table=[("k:cup",), ("k:door",)])
    w.hold(agn=k("gen3"), duration=Quantity(1, "s"), suffix="during", after=k("a"), before=k("b"))
    with pytest.raises(UndefinedPredicate, match="event k:c is not emitted by any behaviour"):
        w.holds_still(agn=k("gen3"), tol=Quantity(0.01, "rad"), suffix="after", after=k("c"))
    with pytest.raises(UndefinedPredicate, match="the target does not simulate objects"):
        w.in_state(obj=k("door"), state=k("door-fully-opened"))
    record = w.finish()
    assert [c["status"] for c in record["clauses"]].count("undefined") == 3


def test_a_driver_that_refuses_the_run_is_the_jobs_error_not_a_failed_clause(folder: Path) -> None:
    from exsce.bdd.run.behave_child import scenario_status

    class Broken(ScriptedDriver):
        def run(self, plan: RunPlan, work_dir: Path) -> Recording:
            raise RuntimeError("mujoco: repeated name 'world' in body")

    w = open_world(job(folder), driver=Broken())
    w.hold(agn=k("gen3"), duration=Quantity(1, "s"))
    with pytest.raises(UndefinedPredicate, match=r"not evaluated: the sim run did not complete \(RuntimeError: mujoco"):
        w.moves_safely(agn=k("gen3"))
    record = w.finish()
    assert [(c["hook"], c["status"]) for c in record["clauses"]] == [("hold", "passed"), ("moves_safely", "undefined")]
    assert "repeated name" in " ".join(record["notes"])
    steps = [{"keyword": "Then", "text": "moves safely", "status": "undefined", "message": "not evaluated"}]
    status, reason = scenario_status(steps, record, [])
    assert status == "error"
    assert reason == "the sim run did not complete: RuntimeError: mujoco: repeated name 'world' in body"


# --- geometry against MuJoCo --------------------------------------------------------------------


def test_robot_wall_distance_matches_mujoco_geom_distance(folder: Path) -> None:
    mujoco = pytest.importorskip("mujoco")
    from exsce.bdd.run.geometry import object_prisms, wall_prisms
    from exsce.env.world import load_world, world_mjcf

    w = open_world(job(folder), driver=ScriptedDriver())
    world = load_world(folder / "two.world.json")
    m = mujoco.MjModel.from_xml_string(world_mjcf(world))
    data = mujoco.MjData(m)
    robot = [g for g in range(m.ngeom) if m.geom_contype[g] == 2]
    walls = [g for g in range(m.ngeom) if "-wall-" in (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "")]
    adr = [m.jnt_qposadr[m.joint(f"joint_{i}").id] for i in range(1, 8)]
    rng = np.random.default_rng(7)
    qs = np.vstack([np.zeros(7), rng.uniform(-1.5, 1.5, size=(5, 7))])
    qs[1] = [0.0, 1.5, 0.0, 0.5, 0.0, 0.5, 0.0]  # leaning out towards a wall
    ours = w.kin.geometry.distances(w.kin.poses_world(qs), wall_prisms(world.geometry)).distance
    for q, d in zip(qs, ours, strict=True):
        data.qpos[adr] = q
        mujoco.mj_forward(m, data)
        theirs = min(mujoco.mj_geomDistance(m, data, a, b, 10.0, np.zeros(6)) for a in robot for b in walls)
        assert d == pytest.approx(theirs, abs=1e-6)
    # upright boxes of the objects (door leaf and frame, cabinet, drawer) are exact prisms
    boxes = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    kinds = {f"{i.name}/{s.body}#{n}": s.kind for i in world.instances for n, s in enumerate(i.object.shapes)}
    prisms = [p for p in object_prisms(world) if kinds[p.name] == "box"]
    assert len(prisms) == len(boxes) == 10
    ours = w.kin.geometry.distances(w.kin.poses_world(qs), prisms).distance
    for q, d in zip(qs, ours, strict=True):
        data.qpos[adr] = q
        mujoco.mj_forward(m, data)
        theirs = min(mujoco.mj_geomDistance(m, data, a, b, 10.0, np.zeros(6)) for a in robot for b in boxes)
        assert d == pytest.approx(theirs, abs=1e-6)


# --- sim end to end -------------------------------------------------------------------------------


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_kitchen_hold_move_reach_on_sim(tmp_path_factory: pytest.TempPathFactory) -> None:
    pytest.importorskip("exsce.bdd.run.drivers.sim")
    kitchen = REPO / "examples" / "kitchen" / "kitchen.run.json"
    if not kitchen.is_file():
        pytest.skip("examples/kitchen is not on this branch")
    root = tmp_path_factory.mktemp("kitchen")
    kj = Job(str(root / "x.feature"), 1, "s", "sim", str(kitchen), None, str(root / "work"), str(root / "cache"))
    kk = "https://w3id.org/exsce/examples/kitchen#"

    def i(n: str) -> Iri:
        return Iri(f"k:{n}", kk + n)

    w = open_world(kj)
    w.at_configuration(agn=i("gen3"), cfg=i("cfg-home"))
    w.hold(agn=i("gen3"), duration=Quantity(1, "s"), suffix="during", after=i("h0"), before=i("h1"))
    w.move_to(agn=i("gen3"), cfg=i("cfg-ready"), suffix="during", after=i("m0"), before=i("m1"))
    w.reach(agn=i("gen3"), obj=i("obj-cup"), suffix="during", after=i("r0"), before=i("r1"))
    w.holds_still(agn=i("gen3"), tol=Quantity(0.01, "rad"), suffix="during", after=i("h0"), before=i("h1"))
    w.at_configuration(agn=i("gen3"), cfg=i("cfg-ready"), suffix="during", after=i("m1"), before=i("r0"))
    w.is_near(agn=i("gen3"), obj=i("obj-cup"), suffix="within-after", after=i("r0"), horizon=10.0)
    w.is_near(agn=i("gen3"), obj=i("obj-cup"))
    w.moves_safely(agn=i("gen3"))
    w.keeps_distance(agn=i("gen3"), dist=Quantity(0.05, "m"))
    with pytest.raises(ClauseFailed, match=r"end-frame distance to k:obj-box .* m at t = "):
        w.is_near(agn=i("gen3"), obj=i("obj-box"))  # the cup was reached, not the box 27.5 cm away
    record = w.finish()
    ev = record["events"]
    assert ev["k:h0"] == 0.0 and ev["k:h1"] == pytest.approx(1.0) and ev["k:m1"] > ev["k:m0"] == ev["k:h1"]
    near = [c for c in record["clauses"] if c["hook"] == "is_near"]
    assert near[1]["measured"] < 0.02 and near[2]["measured"] == pytest.approx(0.275, abs=0.02)
    saved = read_signals(root / "work" / record["signals_file"])
    assert record["build"] and max(saved.decimated()["ee_dist"][-5:]) < 0.02
    # the evidence: every clause's signals at full rate, the verdicts' measured values found again in them
    full = saved.full()
    rec = w.recording
    assert rec is not None and len(full["t"]) == len(rec.t) > 1000
    assert {"ee_dist", "q_joint_1", "qd_joint_7"} <= set(full) and "tau_joint_1" not in full
    assert float(full["ee_dist"][-1]) == pytest.approx(near[1]["measured"], rel=1e-6)  # at the end of the run
    # compact: the driver's CSV logs are gone; the work folder (signals.npz, job.json, logs) is well under 100 KB
    files = {p.name: p.stat().st_size for p in (root / "work").iterdir() if p.is_file()}
    assert not [n for n in files if n.endswith(".csv")], files
    assert record["artifacts"] == {} and any("driver logs removed" in n for n in record["notes"])
    assert 1000 < sum(files.values()) <= 100_000, files


def test_a_move_into_a_wall_is_a_geometric_contact_on_sim(tmp_path: Path) -> None:
    """The Gen3 0.5 m from a wall (the room of test_run_predicates) leaning over by joint_2 = 1.5 rad
    (end frame 0.9 m out, by exsce.env's FK) reaches into it."""
    from test_run_predicates import room_world

    room_world(tmp_path)
    spec = {**BINDING, "world": "room.world.json", "objects": {}, "configurations": {"k:lean": [0, 1.5, 0, 0, 0, 0, 0]}}
    (tmp_path / "run.json").write_text(json.dumps(spec))
    drv = ScriptedDriver()
    w = open_world(job(tmp_path), driver=drv)
    w.move_to(agn=k("gen3"), cfg=k("lean"), suffix="during", after=k("m0"), before=k("m1"))
    with pytest.raises(ClauseFailed, match=r"contact of \w+ with r-wall-\d\[0\] at t = 0.010 s, .*geometric check"):
        w.moves_safely(agn=k("gen3"), suffix="during", after=k("m0"), before=k("m1"))
    with pytest.raises(ClauseFailed, match=r"distance to the walls -0.0\d+ m"):
        w.keeps_distance(agn=k("gen3"), dist=Quantity(5, "cm"))
    record = w.finish()
    assert read_signals(tmp_path / "work" / record["signals_file"]).decimated()["wall_dist"][-1] < 0


DOOR_WORLD = {
    "world": "door-reach",
    "floorplan": "two.floorplan",
    "objects": [
        {
            "name": "door-1",
            "object": "door",
            "frame": "door",
            "pose": {"xyz": [-0.5, 0.0, 0.0], "rpy": [0, 0, -1.5707963267948966]},
            "state": "door-fully-closed",
        }
    ],
    "robot": {
        "model": [],
        "frame": "world",
        "pose": {"xyz": [6.6, 4.2, 0.0], "rpy": [0, 0, -1.5707963267948966]},
        "q0": [0.0, 0.7, 0.0, 1.9, 0.0, 0.55, 0.0],
    },
}


def test_open_door_plans_an_approach_and_pushes_and_owns_its_door_contacts(folder: Path) -> None:
    (folder / "door.world.json").write_text(json.dumps(DOOR_WORLD))
    (folder / "door.json").write_text(
        json.dumps({**BINDING, "world": "door.world.json", "objects": {"k:door": {"instance": "door-1"}}})
    )

    class Pusher(ScriptedDriver):
        def run(self, plan: RunPlan, work_dir: Path) -> Recording:
            rec = super().run(plan, work_dir)
            rec.contacts = [Contact(5.0, "bracelet_link", "door-1/leaf"), Contact(16.995, "forearm_link", "a-wall-1/0")]
            return rec

    drv = Pusher(frozenset({"hold", "move", "reach", "open_door"}))
    w = open_world(job(folder, "mujoco", folder / "door.json"), driver=drv)
    w.open_door(agn=k("gen3"), obj=k("door"), suffix="during", after=k("o0"), before=k("o1"))
    with pytest.raises(ClauseFailed, match=r"contact of forearm_link with a-wall-1/0 at t = 16.995 s"):
        w.moves_safely(agn=k("gen3"))  # the push's own contact with the door at 5 s is not a fault
    segs = drv.plans[0].segments
    assert [s.kind for s in segs] == ["reach"] + ["open_door"] * 16
    assert segs[0].start_event == K + "o0" and segs[-1].end_event == K + "o1"
    assert [s.start_event for s in segs[1:3]] == [K + "o1#push-1-start", K + "o1#push-2-start"]
    assert [s.end_event for s in segs[:3]] == [K + "o1#approached", K + "o1#push-1", K + "o1#push-2"]
    # the robot is on the pushing side: the approach point is nearer to it than the first push point
    mount = np.array(DOOR_WORLD["robot"]["pose"]["xyz"])
    approach = (w.world.robot_mount @ np.array([*segs[0].pose_goal[9:], 1.0]))[:3]
    first = (w.world.robot_mount @ np.array([*segs[1].pose_goal[9:], 1.0]))[:3]
    assert np.linalg.norm(approach - mount) < np.linalg.norm(first - mount)
    # the end frame turns with the leaf: the last push's orientation is the start's turned 1.6 rad about world z
    # (the mount is turned by -π/2 about z, which commutes with a turn about z)
    r0 = np.array(segs[0].pose_goal[:9]).reshape(3, 3, order="F")
    c, s = np.cos(1.6), np.sin(1.6)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert np.array(segs[-1].pose_goal[:9]).reshape(3, 3, order="F") == pytest.approx(rz @ r0, abs=1e-9)
    events = w.finish()["events"]
    assert list(events)[1:5] == ["k:o0", "k:o1#approached", "k:o1#push-1-start", "k:o1#push-1"]
    assert events["k:o1"] == 17.0
