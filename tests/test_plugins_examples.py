"""The extension API: the example plugins change the generated C and the simulation; errors are clear."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from exsce.cli import main as cli
from exsce.model import load_default_model

from codegen_support import build_project, pin_oracle

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "plugins"
Q0 = ["0.0", "0.3", "0.0", "1.0", "0.0", "0.5", "0.0"]


def generate(out: Path, *args: str) -> int:
    return cli(["--target", "sim", "-o", str(out), "-q", "--q0", *Q0, "--duration", "1", *args])


def files(d: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(d)): p.read_bytes()
        for p in sorted(d.rglob("*"))
        if p.is_file() and "build" not in p.parts and p.name != ".exsce-manifest"  # it hashes every file
    }


def final_q(stdout: str) -> np.ndarray:
    line = next(ln for ln in stdout.splitlines() if ln.startswith("sim: final q ="))
    return np.array([float(v) for v in line.split("=")[1].split()])


def test_accumulation_plugin_changes_c_and_motion_and_removal_restores(tmp_path):
    assert generate(tmp_path / "a") == 0
    assert generate(tmp_path / "b", "--plugin", str(EXAMPLES / "joint_force_accumulation.py")) == 0
    assert generate(tmp_path / "c") == 0
    a, b, c = files(tmp_path / "a"), files(tmp_path / "b"), files(tmp_path / "c")
    assert a == c  # byte-identical without the plugin
    changed = sorted(k for k in a if a[k] != b.get(k))
    assert "src/gen3_controller.c" in changed
    assert all("controller" in k for k in changed), changed
    assert b"plugin joint_force_accumulation" in b["src/gen3_controller.c"]
    run_a = subprocess.run([str(build_project(tmp_path / "a")), "--no-log"], capture_output=True, text=True, check=True)
    run_b = subprocess.run([str(build_project(tmp_path / "b")), "--no-log"], capture_output=True, text=True, check=True)
    qa, qb = final_q(run_a.stdout), final_q(run_b.stdout)
    assert np.max(np.abs(qa - np.array(Q0, dtype=float))) < 1e-5  # holds
    # the motion itself, not just "it moved": Pinocchio's ABA integrated the way the sim target
    # does (semi-implicit Euler, 1 ms, 1 s) under gravity compensation plus 0.5 N·m on joint 1
    po = pin_oracle(load_default_model())
    q, qd, h = np.array(Q0, dtype=float), np.zeros(7), 1e-3
    extra = np.array([0.5, 0, 0, 0, 0, 0, 0])
    for _ in range(1000):
        tau = po.rne(q, np.zeros(7), np.zeros(7)) + extra
        qd = qd + h * po.aba(q, qd, tau)
        q = q + h * qd
    assert q[0] > 1.0  # joint 1 turns (≈ 1.53 rad; the other joints follow through the coupling)
    np.testing.assert_allclose(qb, q, rtol=2e-6, atol=2e-6)  # printed with 6 digits


def test_custom_controller_and_logger(tmp_path):
    args = ["--plugin", str(EXAMPLES / "joint_damping_controller.py"), "--plugin", str(EXAMPLES / "logger.py")]
    assert generate(tmp_path, *args, "--controller", "joint-damping", "--kd", "0.05", "--qd0", *["0.5"] * 7) == 0
    src = (tmp_path / "src" / "gen3_controller.c").read_text()
    assert "tau_damped_joint_1" in src
    assert "logger plugin" in (tmp_path / "main.c").read_text()
    r = subprocess.run([str(build_project(tmp_path)), "--no-log"], capture_output=True, text=True, check=True)
    logs = [ln for ln in r.stdout.splitlines() if ln.startswith("log: t=")]
    assert len(logs) == 2  # k = 0 and k = 1000
    assert "controller joint-damping" in r.stdout
    # damping dissipates: the kinetic energy decreases (gravity is compensated)
    log = subprocess.run([str(tmp_path / "build" / "main"), "--log", str(tmp_path / "l.csv"), "--quiet"], check=True)
    assert log.returncode == 0
    rows = np.loadtxt(tmp_path / "l.csv", delimiter=",", skiprows=1)
    q, qd = rows[:, 1:8], rows[:, 8:15]
    po = pin_oracle(load_default_model())
    energy = [0.5 * qd[k] @ po.crba(q[k]) @ qd[k] for k in (0, 500, 1000)]
    assert energy[0] > energy[1] > energy[2] > 0.0
    assert energy[2] < 0.9 * energy[0]


BROKEN = {
    "bad-template": ("def register(api):\n    api.cycle_hook('{% if %}')\n", "cycle hook template"),
    "no-register": ("X = 1\n", "no register(api)"),
    "syntax": ("def register(api)\n", "SyntaxError"),
    "no-lowering": (
        "def register(api):\n    api.operator('ex-x', ('a',), ('b',), 'doc')\n",
        "needs a lowering",
    ),
    "unknown-operator": (
        "from exsce.synth import Step\n"
        "class S(Step):\n"
        "    name = 's'\n"
        "    def edge(self, ctx, joint):\n"
        "        ctx.op('no-such-operator', {}, name='x')\n"
        "def register(api):\n    api.step(S())\n",
        "unknown operator 'no-such-operator'",
    ),
    "reads-unwritten-data": (
        "from exsce.synth import Step\n"
        "class S(Step):\n"
        "    name = 's'\n"
        "    def edge(self, ctx, joint):\n"
        "        ctx.board.get('friction', joint.name)\n"
        "def register(api):\n    api.step(S())\n",
        "no 'friction' for",
    ),
    "failing-lowering": (
        "from exsce.synth import Step\n"
        "def bad(lw, op):\n    raise RuntimeError('boom')\n"
        "class S(Step):\n"
        "    name = 's'\n"
        "    def edge(self, ctx, joint):\n"
        "        if joint.dof:\n"
        "            ctx.op('ex-bad', {'tau': ctx.board.get('tau', joint.name)}, name='bad_' + joint.name)\n"
        "def register(api):\n"
        "    api.operator('ex-bad', ('tau',), (), 'a sink', lower=bad)\n"
        "    api.step(S())\n",
        "boom",
    ),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_plugins_are_reported_at_generation(tmp_path, case, capsys):
    text, message = BROKEN[case]
    plugin = tmp_path / f"{case}.py"
    plugin.write_text(text)
    assert generate(tmp_path / "out", "--plugin", str(plugin)) == 2
    err = capsys.readouterr().err
    assert "exsce-gen: error:" in err and message in err, err
    assert not (tmp_path / "out").exists()


def test_missing_plugin_file(tmp_path, capsys):
    assert generate(tmp_path / "out", "--plugin", str(tmp_path / "nope.py")) == 2
    assert "no such file" in capsys.readouterr().err
