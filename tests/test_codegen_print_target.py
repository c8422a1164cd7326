"""End to end: generate the print-target CMake project, build it with cmake, run ./main."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from exsce.codegen import generate_project
from exsce.errors import UsageError
from exsce.model import load_default_model

from codegen_support import assert_close, build_project, chain_model, pin_oracle, reference_path, run_main

GEN3_URDF = ("kinova_gen3", "GEN3-7DOF-NOVISION_V12_revolute-variant.urdf")


def _states(n, k=6, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2.0, 2.0, size=(k, 3 * n))


def test_gen3_rne_print_target(tmp_path):
    model = load_default_model()
    generate_project(model, "rne", "print", tmp_path)
    exe = build_project(tmp_path)
    states = _states(7)
    out, _ = run_main(exe, states)
    po = pin_oracle(model)
    assert out.shape == (len(states), 7)
    for row, s in zip(out, states, strict=True):
        assert_close(row, po.rne(s[:7], s[7:14], s[14:]), what="tau")
    # no input: one default state, announced on stderr
    out, err = run_main(exe, None)
    assert out.shape == (1, 7) and "default state" in err
    assert_close(out[0], po.rne(np.zeros(7), np.zeros(7), np.zeros(7)), what="default tau")


def test_urdf_arm_against_pinocchio_urdf(tmp_path):
    import pinocchio as pin

    from exsce.model.api import load_model

    urdf = reference_path(*GEN3_URDF)
    model = load_model(urdf=urdf).model
    for solver in ("rne", "fpk", "gravity"):
        d = tmp_path / solver
        generate_project(model, solver, "print", d)
        exe = build_project(d)
        states = _states(7, seed=1)
        pm = pin.buildModelFromUrdf(str(urdf))
        data = pm.createData()
        if solver == "fpk":
            out, _ = run_main(exe, states[:, :7])
            fid = pm.getFrameId(model.bodies[-1].name)
            for row, s in zip(out, states, strict=True):
                pin.framesForwardKinematics(pm, data, s[:7])
                m = data.oMf[fid]
                assert_close(row[:9], m.rotation.T.reshape(-1), what="rotation column-major")
                assert_close(row[9:], m.translation, what="position")
        else:
            out, _ = run_main(exe, states if solver == "rne" else states[:, :7])
            for row, s in zip(out, states, strict=True):
                qd, qdd = (s[7:14], s[14:]) if solver == "rne" else (np.zeros(7), np.zeros(7))
                assert_close(row, pin.rnea(pm, data, s[:7], qd, qdd), what=solver)


def test_branched_urdf_tree(tmp_path):
    import pinocchio as pin

    from exsce.model.api import load_model
    from exsce.model.urdf_writer import model_to_urdf

    hand = chain_model(
        [
            {"axis": (1, 0, 0)},
            {"axis": (0, 1, 0), "parent": 1, "p": (0.0, 0.1, 0.2)},
            {"axis": (0, 0, 1), "parent": 1, "p": (0.3, 0.0, 0.0)},
            {"type": "prismatic", "axis": (0, 0, 1), "parent": 3},
            {"axis": (0.0, 0.6, 0.8), "parent": 2},
        ],
        name="branchy",
    )
    text = model_to_urdf(hand, continuous_as_revolute=True)
    path = tmp_path / "branchy.urdf"
    path.write_text(text)
    model = load_model(urdf=path).model
    generate_project(model, "rne", "print", tmp_path / "p")
    exe = build_project(tmp_path / "p")
    pm = pin.buildModelFromXML(text)
    data = pm.createData()
    states = _states(model.dof, seed=2)
    out, _ = run_main(exe, states)
    n = model.dof
    for row, s in zip(out, states, strict=True):
        assert_close(row, pin.rnea(pm, data, s[:n], s[n : 2 * n], s[2 * n :]), what="branched tau")


@pytest.fixture(scope="module")
def one_joint_rne(tmp_path_factory):
    """The print target of a 1-joint chain (rne: 3 numbers per line), built once."""
    directory = tmp_path_factory.mktemp("print-1j")
    generate_project(chain_model([{"axis": (0, 0, 1)}]), "rne", "print", directory)
    return build_project(directory)


def _run(exe, text: str, *args: str):
    return subprocess.run([str(exe), *args], input=text, capture_output=True, text=True, timeout=30)


@pytest.mark.parametrize(
    ("text", "line", "problem"),
    [
        ("1 2\n", 1, "expected 3 numbers (q qd qdd), got 2 numbers"),
        ("0 0 0\n1 2 3 4\n", 2, "expected 3 numbers (q qd qdd), got 4"),
        ("# comment\n\n1 x 3\n", 3, "'x' is not a finite decimal number"),
        ("nan 0 0\n", 1, "'nan' is not a finite decimal number"),
        ("0 inf 0\n", 1, "'inf' is not a finite decimal number"),
        ("0 0 -Infinity\n", 1, "'-Infinity' is not a finite decimal number"),
        ("1e999 0 0\n", 1, "'1e999' is not a finite decimal number"),
        ("1,2,3\n", 1, "'1,2,3' is not a finite decimal number"),
        ("1, 2, 3\n", 1, "'1,' is not a finite decimal number"),
        ("0x10 0 0\n", 1, "'0x10' is not a finite decimal number"),
        ("1e 0 0\n", 1, "'1e' is not a finite decimal number"),
    ],
)
def test_bad_input_line_is_reported(one_joint_rne, text, line, problem):
    r = _run(one_joint_rne, text)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.startswith(f"main: line {line}: {problem}") and r.stderr.count("\n") == 1
    assert r.stdout.count("\n") == (1 if text.startswith("0 0 0\n") else 0)  # the good lines before it


def test_input_conventions(one_joint_rne):
    po = pin_oracle(chain_model([{"axis": (0, 0, 1)}]))
    # blank lines, comment lines, tabs, CRLF, signs, exponents and leading/trailing dots are fine
    r = _run(one_joint_rne, "# q qd qdd\n\n  \t\n+0.5\t-1.\t.25e1\r\n#\n1E-1 2 3\n")
    assert r.returncode == 0 and r.stderr == ""
    out = np.array([[float(x) for x in line.split()] for line in r.stdout.splitlines()])
    assert_close(out, [po.rne([0.5], [-1.0], [2.5]), po.rne([0.1], [2.0], [3.0])], what="tau")
    # only blank/comment lines: no state is invented
    for text in ("\n", "# nothing\n\n"):
        r = _run(one_joint_rne, text)
        assert r.returncode == 2 and r.stdout == "" and "no joint state" in r.stderr
    # completely empty input: the documented default state
    r = _run(one_joint_rne, "")
    assert r.returncode == 0 and r.stdout.count("\n") == 1 and "default state" in r.stderr
    for flag in ("--help", "-h"):
        r = _run(one_joint_rne, "1 2 3\n", flag)
        assert r.returncode == 0 and r.stderr == "" and r.stdout.startswith("usage: main")
        assert "3 numbers (q qd qdd)" in r.stdout
    r = _run(one_joint_rne, "1 2 3\n", "--bogus")
    assert r.returncode == 2 and r.stdout == "" and "unknown option '--bogus'" in r.stderr


def test_unknown_solver_or_target(tmp_path):
    model = chain_model([{"axis": (0, 0, 1)}])
    with pytest.raises(UsageError):
        generate_project(model, "nope", "print", tmp_path / "a")
    with pytest.raises(UsageError):
        generate_project(model, "rne", "mars", tmp_path / "b")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
