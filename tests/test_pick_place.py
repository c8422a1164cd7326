"""Pick and place, executed (issue 23): the shipped kitchen pick-and-place story on the MuJoCo world — the
Gen3 with the shipped parallel-jaw gripper picks a cube and a bottle from the table and places them on the
tray, carried by friction and contact alone (no weld).

Evidence is MuJoCo's own: the objects' simulated positions (the mujoco main's ``objpose:`` columns, as
MuJoCo's qpos of their free joints) and the pads' contacts. Checked besides the verdicts: each object rose by
the pre-grasp clearance while held and ends inside the tray's box (the binding's numbers, here), the
gripper stopped on the object at the commanded force, and both pads touched it. Negative cases: a cube
whose friction cannot carry its weight slips out during the lift (``is held by`` fails, naming when), a
gripper closing on air (the binding's grasp beside the object) fails it too, an object wider than the stroke
fails the pick (its width against the stroke, before any simulation), and sim, which simulates no objects,
leaves the pick undefined.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals

pytest.importorskip("mujoco")
REPO = Path(__file__).resolve().parents[1]
KITCHEN = REPO / "examples" / "kitchen"
TRAY = json.loads((KITCHEN / "kitchen_pick.run.json").read_text())["workspaces"]["k:ws-tray"]["box"]
CLEARANCE, GRIP_FORCE = 0.1, 40.0  # the binding's defaults (docs/scenarios.md)


def run(folder: Path, pattern: str, targets: str = "mujoco") -> dict[tuple[str, str], Any]:
    out = folder / "report"
    argv = ["run", str(folder / "kitchen_pick.bdd"), "--binding", str(folder / "kitchen_pick.run.json")]
    # the replay test reads the drivers' segment logs: kept (by default they go once signals.npz is written)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("EXSCE_BDD_KEEP_LOGS", "1")
        code = bdd_main([*argv, "--target", targets, "-n", pattern, "-o", str(out), "-j", "2", "-q"])
    results = [
        {**json.loads(p.read_text()), "_work": out / "work" / p.stem} for p in sorted((out / "jobs").glob("*.json"))
    ]
    assert code in (0, 1) and results, f"exsce-bdd run exited {code}"
    return {(r["job"]["scenario"].split(":")[-1], r["job"]["target"]): r for r in results}


def copy_example(folder: Path) -> Path:
    for f in ("kitchen_pick.bdd", "kitchen_pick.scene", "kitchen_pick.run.json", "kitchen_pick.world.json"):
        shutil.copy(KITCHEN / f, folder / f)
    shutil.copy(KITCHEN / "kitchen.floorplan", folder / "kitchen.floorplan")
    return folder


@pytest.fixture(scope="module")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Any]:
    return run(copy_example(tmp_path_factory.mktemp("pick")), r"pick", "mujoco,sim")


def _clauses(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c["hook"]: c for c in r["record"]["clauses"]}


def _z(r: dict[str, Any], instance: str) -> np.ndarray:
    signals = load_signals(r)
    key = next(k for k in signals if k.startswith(f"objpos_{instance}/") and k.endswith("_z"))
    return np.array(signals[key], dtype=float)


@pytest.mark.parametrize(("row", "instance"), [("1", "cup-1"), ("2", "bottle-1")])
def test_the_gen3_picks_the_object_and_holds_it_by_friction(shipped, row, instance) -> None:
    r = shipped[(f"pick -- {row}", "mujoco")]
    assert r["status"] == "passed", r["reason"]
    held = _clauses(r)["is_held"]
    assert held["status"] == "passed" and held["measured"] < 0.005  # it moved with the TCP (m)
    z = _z(r, instance)
    assert z[-1] - z[0] == pytest.approx(CLEARANCE, abs=0.01)  # lifted by the pre-grasp clearance
    signals = load_signals(r)
    detected = np.array(signals["grip_detected"]) > 0.5
    assert detected[-1] and np.allclose(np.array(signals["grip_force"])[detected], -GRIP_FORCE, atol=1.0)


@pytest.mark.parametrize(("row", "instance"), [("1", "cup-1"), ("2", "bottle-1")])
def test_the_gen3_places_the_object_on_the_tray(shipped, row, instance) -> None:
    r = shipped[(f"pick-place -- {row}", "mujoco")]
    assert r["status"] == "passed", r["reason"]
    signals = load_signals(r)
    end = np.array([signals[k][-1] for k in sorted(signals) if k.startswith(f"objpos_{instance}/")])
    lo, hi = np.array(TRAY["min"]), np.array(TRAY["max"])
    assert np.all(end[:2] > lo[:2]) and np.all(end[:2] < hi[:2])  # on the tray (x, y; MuJoCo's own pose)
    assert end[2] < lo[2] + 0.11  # resting on it, not held above
    assert np.array(signals["grip_q"])[-1] == pytest.approx(0.0425, abs=1e-3)  # released: the gripper open


def test_sim_leaves_the_pick_undefined(shipped) -> None:
    r = shipped[("pick -- 1", "sim")]
    assert r["status"] == "undefined" and "the sim target cannot run 'pick'" in r["reason"]


def _edit(folder: Path, objects: dict[str, dict[str, Any]], bound: dict[str, dict[str, Any]]) -> None:
    """Change world objects (by instance name) and binding objects (by key) of the example copy."""
    world = json.loads((folder / "kitchen_pick.world.json").read_text())
    for obj in world["objects"]:
        obj.update(objects.get(obj["name"], {}))
    (folder / "kitchen_pick.world.json").write_text(json.dumps(world))
    binding = json.loads((folder / "kitchen_pick.run.json").read_text())
    for key, extra in bound.items():
        binding["objects"][key].update(extra)
    (folder / "kitchen_pick.run.json").write_text(json.dumps(binding))


def test_is_held_fails_on_a_slipping_grasp_and_on_closing_on_air(tmp_path: Path) -> None:
    """The cup made heavy (0.5 kg) and slippery (friction 0.05): 2 pads × 40 N × 0.05 = 4 N < 4.9 N of weight,
    so it slides out while the arm lifts; the bottle's grasp overridden by the binding to 0.15 m beside its top:
    the gripper closes on air (nothing stops the fingers, no pad touches the bottle)."""
    folder = copy_example(tmp_path)
    _edit(folder, {"cup-1": {"mass": 0.5, "friction": 0.05}}, {"k:obj-bottle": {"grasp": {"position": [0.15, 0, 0.2]}}})
    runs = run(folder, r"k:pick -- [12]$")
    slip = runs[("pick -- 1", "mujoco")]
    held = _clauses(slip)["is_held"]
    assert slip["status"] == "failed" and held["status"] == "failed", slip["reason"]
    assert "k:obj-cup is not held after k:evt-picked" in held["message"]  # it slid out during the lift
    assert "never touches it" in held["message"] or "not in contact" in held["message"]
    z = _z(slip, "cup-1")
    assert z[-1] < z[0] + 0.02  # it did not go up with the hand
    air = runs[("pick -- 2", "mujoco")]
    held = _clauses(air)["is_held"]
    assert air["status"] == "failed" and held["status"] == "failed", air["reason"]
    assert "k:obj-bottle is not held after k:evt-picked" in held["message"], held["message"]
    signals = load_signals(air)
    assert not np.any(np.array(signals["grip_detected"]) > 0.5)  # the fingers closed on nothing
    assert np.array(signals["grip_q"])[-1] < 0.002  # fully closed
    z = _z(air, "bottle-1")
    assert abs(z[-1] - z[0]) < 0.002  # the bottle stayed where it stood


def test_too_wide_an_object_fails_the_pick_with_its_width_and_the_stroke(tmp_path: Path) -> None:
    """The bottle made 0.1 m thick: wider than the 85 mm stroke. The pick fails before any simulation."""
    folder = copy_example(tmp_path)
    _edit(folder, {"bottle-1": {"size": [0.05, 0.2]}}, {})
    wide = run(folder, r"k:pick -- 2$")[("pick -- 2", "mujoco")]
    assert wide["status"] == "failed", wide["reason"]
    clause = _clauses(wide)["pick"]
    assert (
        "no grasp: bottle-1: 0.100 m across its cylinder, wider than the gripper's 0.085 m stroke" in clause["message"]
    )
    assert (clause["measured"], clause["bound"]) == (0.1, 0.085)


# --- an independent replay ----------------------------------------------------------------------------------------
def _segment_logs(work: Path) -> list[dict[str, np.ndarray]]:
    out = []
    for path in sorted(work.glob("seg*-*.csv")):
        if path.name.endswith("-contacts.csv"):
            continue
        with path.open() as fh:
            rows = list(csv.reader(fh))
        data = np.array([[float(v) for v in row] for row in rows[1:]])
        out.append({name: data[:, k] for k, name in enumerate(rows[0])})
    return out


def _replay(r: dict[str, Any], instance: str) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Replay a run's segment logs with the mujoco Python API alone (see the test); (the largest difference of
    the replayed free-body poses from the logged ones, t, both pads touching the object, the object's position
    relative to the pads' midpoint (N, 3), its shape's centre at the end)."""
    import mujoco

    from exsce.env.world import load_world
    from exsce.env.world.export_mjcf import world_mjcf_files

    files = world_mjcf_files(load_world(KITCHEN / "kitchen_pick.world.json"))
    m = mujoco.MjModel.from_xml_string(files.text, files.assets)
    d = mujoco.MjData(m)

    def jid(name: str) -> int:
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)

    def bid(name: str) -> int:
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)

    logs = _segment_logs(r["_work"])
    coordinates = [k[2:] for k in logs[0] if k.startswith("q_")]
    motor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "exsce_gripper")
    bodies = sorted({k.split(":", 1)[1].rsplit("/", 1)[0] for k in logs[0] if k.startswith("objpose:")})
    free = {b: int(m.jnt_qposadr[m.body_jntadr[bid(b)]]) for b in bodies}
    obj = bid(next(b for b in bodies if b.startswith(f"{instance}/")))
    pads = [bid("left_finger"), bid("right_finger")]
    axes = ("x", "y", "z", "qx", "qy", "qz", "qw")
    worst, t0 = 0.0, 0.0
    times, touching, rel = [], [], []
    for log in logs:
        mujoco.mj_resetData(m, d)
        for n in coordinates:
            d.qpos[m.jnt_qposadr[jid(n)]] = log[f"q_{n}"][0]
            d.qvel[m.jnt_dofadr[jid(n)]] = log[f"qd_{n}"][0]
        d.qpos[m.jnt_qposadr[jid("right_finger_joint")]] = log["mimic:right_finger_joint"][0]
        d.qvel[m.jnt_dofadr[jid("right_finger_joint")]] = log["qd_left_finger_joint"][0]
        for b, adr in free.items():
            x, y, z, qx, qy, qz, qw = (log[f"objpose:{b}/{a}"][0] for a in axes)
            d.qpos[adr : adr + 7] = [x, y, z, qw, qx, qy, qz]
        for k in range(len(log["t"])):
            mujoco.mj_forward(m, d)
            for b, adr in free.items():
                p = d.qpos[adr : adr + 7]
                logged = [log[f"objpose:{b}/{a}"][k] for a in axes]
                worst = max(worst, float(np.max(np.abs(np.array([*p[:3], *p[4:], p[3]]) - logged))))
            touched = set()
            for c in d.contact[: d.ncon]:
                pair = {int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])}
                if obj in pair:
                    touched |= pair
            times.append(t0 + log["t"][k])
            touching.append(all(p in touched for p in pads))
            rel.append(d.xpos[obj] - 0.5 * (d.xpos[pads[0]] + d.xpos[pads[1]]))
            d.qfrc_applied[:] = 0.0
            for n in coordinates:
                if n == "left_finger_joint":
                    d.ctrl[motor] = log[f"tau_{n}"][k]
                else:
                    d.qfrc_applied[m.jnt_dofadr[jid(n)]] = log[f"tau_{n}"][k]
            mujoco.mj_step(m, d)
        t0 += log["t"][-1]
    centre = d.geom_xpos[m.body_geomadr[obj]].copy()  # its (one) shape's centre, as the runner's positions
    return worst, np.array(times), np.array(touching), np.array(rel), centre


def test_a_replay_through_plain_mujoco_gives_the_same_poses_and_verdicts(shipped) -> None:
    """The cube's pick and its pick and place, replayed from their segment logs with the mujoco Python API
    alone: each segment from its logged first state (robot q, qd; free bodies at rest where the log has them),
    the logged commands applied (the arm's as qfrc_applied, the finger's through the gripper motor). The
    replay's free-body poses equal the logged ones, and the verdicts computed from the replay's own contacts
    and bodies — both pads touching the cube and the cube following the pads' midpoint (within the binding's
    held, 0.01 m) after the picked event; the cube inside the tray's box at the end — are the runner's."""
    pick = shipped[("pick -- 1", "mujoco")]
    worst, t, touching, rel, _ = _replay(pick, "cup-1")
    assert worst <= 1e-9, worst  # the replay is the run
    after = t >= pick["record"]["events"]["k:evt-picked"]
    drift = np.linalg.norm(rel[after] - rel[after][0], axis=1)
    ours = "passed" if touching[after].all() and drift.max() <= 0.01 else "failed"
    assert ours == _clauses(pick)["is_held"]["status"] == "passed", drift.max()
    place = shipped[("pick-place -- 1", "mujoco")]
    worst, _, _, _, end = _replay(place, "cup-1")
    assert worst <= 1e-9, worst
    lo, hi = np.array(TRAY["min"]), np.array(TRAY["max"])
    ours = "passed" if np.all(end > lo) and np.all(end < hi) else "failed"
    assert ours == _clauses(place)["located_at"]["status"] == "passed", end
