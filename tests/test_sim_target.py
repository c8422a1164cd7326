"""End-to-end: exsce-gen --target sim → cmake --build → ./main, checked against Pinocchio."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from exsce.cli import main as cli
from exsce.model import load_default_model
from exsce.model.api import load_model
from exsce.model.index import Body, Frame, Inertia, Joint, JointType, Pose, RobotModel
from exsce.model.urdf_writer import model_to_urdf

from codegen_support import build_project, pin_oracle

Q0_GEN3 = [0.0, 0.3, 0.0, 1.0, 0.0, 0.5, 0.0]


def generate(out: Path, *args: str) -> None:
    assert cli(["--target", "sim", "-o", str(out), "-q", *args]) == 0


def run(exe: Path, *args: str, status: int = 0) -> tuple[str, np.ndarray, list[str]]:
    log = exe.parent / "log.csv"
    r = subprocess.run([str(exe), "--log", str(log), *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == status, r.stdout + r.stderr
    with log.open() as f:
        rows = list(csv.reader(f))
    return r.stdout, np.array([[float(v) for v in row] for row in rows[1:]]), rows[0]


def split(data: np.ndarray, n: int):
    return data[:, 0], data[:, 1 : 1 + n], data[:, 1 + n : 1 + 2 * n], data[:, 1 + 2 * n : 1 + 3 * n]


def random_tree(seed: int = 4) -> RobotModel:
    """A branched tree of revolute and prismatic joints with generic axes and placements."""
    rng = np.random.default_rng(seed)
    bodies = [Body("base", "urn:t:base", "base_root")]
    frames = [Frame("base_root", "urn:t:base_root", "base")]
    joints = []
    parents = [0, 1, 2, 1, 4, 0]
    for k, p in enumerate(parents, start=1):
        parent = bodies[p].name
        m = rng.uniform(0.5, 2.0)
        s = rng.uniform(0.002, 0.02, size=3)
        basis, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rot = basis @ np.diag([s[1] + s[2], s[0] + s[2], s[0] + s[1]]) * m @ basis.T
        inertia = Inertia(m, tuple(rng.normal(size=3) * 0.05), tuple(map(tuple, 0.5 * (rot + rot.T))))
        bodies.append(Body(f"link{k}", f"urn:t:link{k}", f"link{k}_root", inertia, f"joint{k}"))
        frames.append(Frame(f"link{k}_root", f"urn:t:link{k}_root", f"link{k}"))
        r, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        r = r * np.sign(np.linalg.det(r))
        placement = Pose(tuple(map(tuple, r)), tuple(rng.uniform(-0.2, 0.2, size=3)))
        frames.append(Frame(f"{parent}_joint{k}", f"urn:t:{parent}_joint{k}", parent, placement))
        axis = rng.normal(size=3)
        axis = tuple(axis / np.linalg.norm(axis))
        jtype = JointType.PRISMATIC if k == 3 else JointType.REVOLUTE
        joints.append(
            Joint(
                f"joint{k}",
                f"urn:t:joint{k}",
                jtype,
                parent,
                f"link{k}",
                f"{parent}_joint{k}",
                f"link{k}_root",
                placement,
                axis,
            )
        )
    return RobotModel("tree", "base", tuple(bodies), tuple(joints), tuple(frames))


@pytest.fixture(scope="module")
def tree_urdf(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("urdf") / "tree.urdf"
    path.write_text(model_to_urdf(random_tree(), continuous_as_revolute=True))
    return path


def integrate_pinocchio(model, q0, qd0, steps, h, tau=None):
    """Pinocchio's aba integrated with the sim's scheme (semi-implicit Euler)."""
    import pinocchio as pin

    po = pin_oracle(model)
    q, qd = np.array(q0, dtype=float), np.array(qd0, dtype=float)
    tau = np.zeros(model.dof) if tau is None else tau
    qs, qds = [q.copy()], [qd.copy()]
    for _ in range(steps):
        qdd = pin.aba(po.model, po.data, q, qd, tau)
        qd = qd + h * qdd
        q = q + h * qd
        qs.append(q.copy())
        qds.append(qd.copy())
    return np.array(qs), np.array(qds)


def test_gen3_gravity_compensation_holds(tmp_path):
    generate(tmp_path, "--q0", *map(str, Q0_GEN3))
    out, data, header = run(build_project(tmp_path), "--duration", "5")
    n = 7
    assert header[:2] == ["t", "q_joint_1"] and len(header) == 1 + 6 * n
    assert header[1 + 3 * n] == "qref_joint_1" and header[-1] == "qddref_joint_7"
    t, q, _, tau = split(data, n)
    assert len(t) == 5001 and t[-1] == pytest.approx(5.0)
    assert np.max(np.abs(q - np.array(Q0_GEN3))) < 1e-6
    assert "clamped commands: 0 of" in out and "cycles/s" in out and "semi-implicit Euler" in out
    # the logged command is the gravity compensation torque of the logged state
    model = load_default_model()
    po = pin_oracle(model)
    for k in (0, 2500, 5000):
        ref = po.rne(q[k], np.zeros(n), np.zeros(n))
        assert np.max(np.abs(tau[k] - ref)) < 1e-9 * max(1.0, np.max(np.abs(ref)))


def test_gen3_zero_torque_falls_like_pinocchio(tmp_path):
    generate(tmp_path, "--controller", "zero", "--q0", *map(str, Q0_GEN3))
    _, data, _ = run(build_project(tmp_path), "--duration", "1")
    _, q, qd, tau = split(data, 7)
    assert not tau.any()
    ref_q, ref_qd = integrate_pinocchio(load_default_model(), Q0_GEN3, np.zeros(7), 1000, 1e-3)
    assert np.max(np.abs(q - np.array(Q0_GEN3))) > 0.1  # it falls
    assert np.max(np.abs(q - ref_q)) < 1e-8
    assert np.max(np.abs(qd - ref_qd)) < 1e-8 * max(1.0, np.max(np.abs(ref_qd)))


def test_random_urdf_tree_gravity_and_zero_torque(tmp_path, tree_urdf):
    model = load_model(urdf=tree_urdf).model
    n = model.dof
    q0 = np.random.default_rng(1).uniform(-1.0, 1.0, size=n)
    q0_args = ["--q0", *map(repr, map(float, q0))]
    generate(tmp_path / "g", "--urdf", str(tree_urdf), *q0_args)
    _, data, _ = run(build_project(tmp_path / "g"), "--duration", "5")
    _, q, _, _ = split(data, n)
    assert np.max(np.abs(q - q0)) < 1e-6

    generate(tmp_path / "z", "--urdf", str(tree_urdf), "--controller", "zero", *q0_args, "--qd0", *["0.1"] * n)
    _, data, _ = run(build_project(tmp_path / "z"), "--duration", "1")
    _, q, qd, _ = split(data, n)
    ref_q, ref_qd = integrate_pinocchio(model, q0, np.full(n, 0.1), 1000, 1e-3)
    assert np.max(np.abs(q - q0)) > 0.05
    assert np.max(np.abs(q - ref_q)) < 1e-8
    assert np.max(np.abs(qd - ref_qd)) < 1e-8 * max(1.0, np.max(np.abs(ref_qd)))


def test_gen3_joint_pd_converges(tmp_path):
    target = [0.2, 0.5, 0.1, 1.2, 0.1, 0.6, 0.1]
    generate(
        tmp_path,
        "--controller",
        "pd",
        "--kp",
        *["20", "20", "20", "20", "2", "2", "2"],
        "--kd",
        *["4", "4", "4", "4", "0.1", "0.1", "0.1"],
        "--q-target",
        *map(str, target),
        "--q0",
        *map(str, Q0_GEN3),
    )
    _, data, _ = run(build_project(tmp_path), "--duration", "5")
    _, q, qd, _ = split(data, 7)
    assert np.max(np.abs(q[-1] - target)) < 1e-3
    assert np.max(np.abs(qd[-1])) < 1e-2
    assert np.max(np.abs(q[0] - target)) > 0.1


def test_effort_limits_are_clamped_and_reported(tmp_path):
    # kd 1 on the wrist (effective inertia ~2e-4 kg m², h = 1 ms) is far too stiff: flagged unstable (exit 4);
    # without the joint-limit stage, which would keep the command within the effort limits (and the loop calm)
    generate(
        tmp_path, "--controller", "pd", "--kp", "400", "--kd", "1", "--q-target", *["1.0"] * 7, "--joint-limits", "off"
    )
    out, data, _ = run(build_project(tmp_path), "--duration", "0.05", status=4)
    assert '"result": "unstable"' in out.splitlines()[-1]
    _, _, _, tau = split(data, 7)
    limits = np.array([39.0] * 4 + [9.0] * 3)
    assert np.all(np.abs(tau) <= limits)
    assert np.any(np.abs(tau) == limits)
    clamped = int(out.split("clamped commands: ")[1].split()[0])
    assert clamped == int(np.sum(np.abs(tau) == limits)) > 0


def ee_speed(model, q, qd):
    po = pin_oracle(model)
    f = model.frame(model.bodies[-1].reference_frame)
    return np.array(
        [np.linalg.norm((po.frame_jacobian(a, f.body, f.placement) @ b)[3:]) for a, b in zip(q, qd, strict=True)]
    )


def test_gen3_cartesian_damper_keeps_speed_below_maximum(tmp_path):
    model = load_default_model()
    qd0 = ["0.08", "-0.05", "0.05", "0.05", "0.1", "-0.1", "0.15"]
    args = ["--q0", *map(str, Q0_GEN3), "--qd0", *qd0]
    generate(tmp_path / "d", "--controller", "cartesian-damping", "--max-force", "20", "--max-velocity", "0.1", *args)
    _, data, _ = run(build_project(tmp_path / "d"), "--duration", "2")
    _, q, qd, _ = split(data, 7)
    speed = ee_speed(model, q[::20], qd[::20])
    assert 0.03 < speed[0] < 0.1
    assert np.all(speed <= 0.1)
    assert speed[-1] < 0.2 * speed[0]
    # without the damper (gravity compensation only) the end effector keeps moving
    generate(tmp_path / "g", *args)
    _, data, _ = run(build_project(tmp_path / "g"), "--duration", "2")
    _, q, qd, _ = split(data, 7)
    assert ee_speed(model, q[-1:], qd[-1:])[0] > 5 * speed[-1]


def test_plot(tmp_path):
    pytest.importorskip("matplotlib", reason="exsce-gen plot needs matplotlib (add it to pyproject)")
    generate(tmp_path, "--duration", "0.2")
    exe = build_project(tmp_path)
    subprocess.run([str(exe), "--log", str(tmp_path / "log.csv"), "--quiet"], check=True)
    assert cli(["plot", str(tmp_path / "log.csv"), "-o", str(tmp_path / "plot.png")]) == 0
    assert (tmp_path / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "bad.csv").write_text("x,y\n1,2\n")
    assert cli(["plot", str(tmp_path / "bad.csv"), "-o", str(tmp_path / "p2.png")]) == 2


def test_main_options_and_errors(tmp_path):
    generate(tmp_path, "--duration", "0.01", "--log", "default.csv")
    exe = build_project(tmp_path)
    r = subprocess.run([str(exe)], capture_output=True, text=True, cwd=tmp_path, check=True)
    assert "10 steps" in r.stdout and (tmp_path / "default.csv").exists()
    r = subprocess.run([str(exe), "--q0", "1,2"], capture_output=True, text=True)
    assert r.returncode == 1 and "--q0" in r.stderr
    r = subprocess.run([str(exe), "--no-log", "--step", "0.002", "--duration", "0.1"], capture_output=True, text=True)
    assert r.returncode == 0 and "50 steps" in r.stdout
    assert json.loads(r.stdout.splitlines()[-1])["result"] == "ok"
    for flag in ("--help", "-h"):  # was "unknown option"
        r = subprocess.run([str(exe), flag], capture_output=True, text=True, cwd=tmp_path, timeout=30)
        assert r.returncode == 0 and r.stderr == "", r.stderr
        assert "usage: main" in r.stdout and "--quiet" in r.stdout and "unstable" in r.stdout
    for flag in ("-q", "--quiet"):  # -q was rejected; quiet prints the JSON result line only
        r = subprocess.run([str(exe), flag, "--no-log"], capture_output=True, text=True, cwd=tmp_path, timeout=30)
        assert r.returncode == 0, r.stderr
        (line,) = r.stdout.splitlines()
        res = json.loads(line)
        assert res["result"] == "ok" and res["cycles"] == 10 and len(res["q_final"]) == 7
    r = subprocess.run([str(exe), "--bogus"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "usage: main" in r.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["--target", "sim", "--controller", "nope"],
        ["--target", "print", "--controller", "pd"],
        ["--target", "sim", "--q0", "1", "2"],
        ["--target", "sim", "--controller", "pd", "--kp", "1", "2"],
        ["--target", "sim", "--step", "0"],
    ],
)
def test_cli_errors(tmp_path, args, capsys):
    assert cli([*args, "-o", str(tmp_path / "out")]) == 2
    assert "error" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
