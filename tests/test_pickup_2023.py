"""The 2023 pickup models (hbrs-sesame, shipped in examples/pickup-2023) executed on MuJoCo (issue 23, item 6):
"the object is held by the robot after picking". Their When is a bare event (``pickup-events:approach-start``,
the start of the pickup behaviour tree: approach, grasp, lift); the binding's ``when_events`` says it starts
exsce's pick of the scenario's object (the one its Given locates) by the binding's one agent. kinova1 is the
world's Gen3 + gripper, kinova2 is bound to null: its rows are undefined with that reason. Evidence: MuJoCo's
contacts (both pads on the object) and poses (the object lifted off the table). The closest point of a shape,
which *is near* of a simulated object measures to, is checked against trimesh's on the same solids."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.evidence import load_signals
from exsce.bdd.run.grasp import closest_on_shape

from conftest import reference

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "pickup-2023"
MODELS = sorted(p.relative_to(EXAMPLE / "models") for p in (EXAMPLE / "models").rglob("*.json"))


def test_shipped_models_are_the_published_ones() -> None:
    assert len(MODELS) == 8
    for rel in MODELS:
        published = reference("bdd", "models-hbrs-sesame", *rel.parts)
        assert (EXAMPLE / "models" / rel).read_bytes() == published.read_bytes(), rel


@pytest.fixture(scope="module")
def rows(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    pytest.importorskip("mujoco")
    folder = tmp_path_factory.mktemp("pickup") / "pickup-2023"
    shutil.copytree(EXAMPLE, folder)
    out = folder.parent / "report"
    args = ["run", str(folder / "models"), "--binding", str(folder / "pickup.run.json"), "--target", "mujoco"]
    names = ["-n", r"pick-1-arm -- [56]$", "-n", r"approach-1-arm -- 3$"]  # the last: in both stories
    code = bdd_main([*args, *names, "-o", str(out), "-j", "2", "-q"])
    jobs = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    return {"code": code, **{r["job"]["scenario"].split(":")[-1]: r for r in jobs}}


def test_kinova1_holds_the_box_after_picking(rows) -> None:
    r = rows["scenario-pick-1-arm -- 5"]  # box, kinova1
    assert r["status"] == "passed", r["reason"]
    clauses = {c["hook"]: c for c in r["record"]["clauses"]}
    assert clauses["pick"]["message"] == "queued: pick hbrs-env:box"  # started by the bare event
    assert clauses["is_held"]["status"] == "passed"
    sig = load_signals(r)
    z = np.array(next(v for k, v in sig.items() if k.startswith("objpos_box-1") and k.endswith("_z")))
    assert z.max() - z[0] > 0.09 and z[-1] - z[0] > 0.09  # lifted, still up at the end
    assert sig["grip_detected"][-1] == 1  # the gripper's own "object detected" at the end


def test_kinova1_is_near_the_bottle_it_picked(rows) -> None:
    r = rows["scenario-approach-1-arm -- 3"]
    assert r["status"] == "passed", r["reason"]
    (near,) = [c for c in r["record"]["clauses"] if c["hook"] == "is_near"]
    assert "the surface of hbrs-env:bottle (simulated)" in near["message"] and near["measured"] <= 0.02


def test_kinova2_rows_are_undefined_not_in_this_world(rows) -> None:
    r = rows["scenario-pick-1-arm -- 6"]
    assert rows["code"] == 1 and r["status"] == "undefined"
    assert "hbrs-agents:kinova2 is not in world pickup-2023" in r["reason"]


@pytest.mark.parametrize("kind", ["box", "cylinder", "sphere"])
def test_closest_point_on_a_shape_matches_mujocos_geom_distance(kind: str) -> None:
    """MuJoCo's ``mj_geomDistance`` between the shape and a probe sphere (r 0.1 mm) is the distance to our
    closest point (less the probe's radius), and its nearest point on the shape is ours."""
    mujoco = pytest.importorskip("mujoco")

    def rot(q: list[float]) -> np.ndarray:
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, np.asarray(q) / np.linalg.norm(q))
        return m.reshape(3, 3)

    rng = np.random.default_rng(3)
    size = {"box": (0.16, 0.08, 0.06), "cylinder": (0.033, 0.2), "sphere": (0.0335,)}[kind]
    shape = SimpleNamespace(kind=kind, size=size, pose=np.eye(4))
    shape.pose[:3, :3] = rot([0.9, 0.1, 0.0, 0.25])
    shape.pose[:3, 3] = [0.01, -0.02, 0.1]
    body = np.eye(4)
    body[:3, :3] = rot([0.8, 0.15, -0.1, 0.5])
    body[:3, 3] = [0.2, 0.4, 0.75]
    world = body @ shape.pose
    half = [v / 2 for v in size] if kind == "box" else [size[0], size[1] / 2] if kind == "cylinder" else [size[0]]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, world[:3, :3].ravel())

    def nums(v: Any) -> str:
        return " ".join(f"{x:.17g}" for x in v)

    xml = (
        f'<mujoco><worldbody><geom name="shape" type="{kind}" size="{nums(half)}" pos="{nums(world[:3, 3])}" '
        f'quat="{nums(quat)}"/><body name="probe"><freejoint/>'
        '<geom name="probe" type="sphere" size="0.0001" mass="1"/></body></worldbody></mujoco>'
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    pts = world[:3, 3] + rng.uniform(-0.25, 0.25, (100, 3))
    ours = closest_on_shape(shape, np.repeat(body[None], len(pts), axis=0), pts)
    fromto = np.zeros(6)
    outside = 0
    for p, q in zip(pts, ours, strict=True):
        d.qpos[:3], d.qpos[3:] = p, [1, 0, 0, 0]
        mujoco.mj_kinematics(m, d)
        dist = mujoco.mj_geomDistance(m, d, 0, 1, 1.0, fromto)
        if dist > 1e-6:  # outside: the same distance and the same nearest point
            outside += 1
            assert np.linalg.norm(p - q) == pytest.approx(dist + 1e-4, abs=2e-6)
            np.testing.assert_allclose(fromto[:3], q, atol=2e-5)
        elif dist < -2e-4:  # inside: the point is its own
            np.testing.assert_allclose(q, p, atol=1e-12)
    assert outside > 80
