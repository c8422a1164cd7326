"""Options of exsce-gen that had no test (issue 15, item 6): --version, --root, --strict, --svg,
--solver/--end-frame/--trig/--gravity (built and checked against Pinocchio), import-urdf
--namespace/--label/--snap-angles, the kinova_gen3 target's 7-DoF check and its robot.conf."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from importlib.metadata import version

import numpy as np
import pytest

from exsce.cli import main
from exsce.model import load_default_model, load_model

from codegen_support import assert_close, build_project, chain_model, pin_oracle, run_main
from conftest import reference

GEN3_URDF = ("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")


def exsce_gen(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "exsce.cli", *args], capture_output=True, text=True, timeout=120)


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"exsce-gen {version('exsce')}"


def test_root_by_frame_and_a_wrong_root_is_named(capsys):
    assert main(["inspect", "--json", "--root", "base_link_root"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["root"], info["root_frame"], info["dof"]) == ("base_link", "base_link_root", 7)
    assert main(["validate", "--root", "shoulder_link"]) == 2
    err = capsys.readouterr().err
    assert "the chosen root 'shoulder_link' is the child of joint 'joint_1'" in err and err.count("\n") == 1
    assert main(["validate", "--root", "no_such_link"]) == 2
    err = capsys.readouterr().err
    assert "no_such_link" in err and "Traceback" not in err


def test_strict_turns_warnings_into_errors(capsys, tmp_path):
    """A URDF link without inertial: a warning naming it; --strict makes it an error (exit 2)."""
    urdf = tmp_path / "bot.urdf"
    urdf.write_text(
        '<robot name="bot"><link name="base"/><link name="arm"/>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    assert main(["validate", "--urdf", str(urdf)]) == 0
    warned = capsys.readouterr().err
    assert "arm" in warned and "warning" in warned.lower()
    assert main(["validate", "--urdf", str(urdf), "--strict"]) == 2
    err = capsys.readouterr().err
    assert "arm" in err and "Traceback" not in err


def test_svg_draws_the_tree(capsys, tmp_path):
    if not shutil.which("dot"):
        pytest.skip("Graphviz dot is not installed (needed by --svg)")
    svg = tmp_path / "tree.svg"
    assert main(["inspect", "--svg", str(svg)]) == 0
    text = svg.read_text()
    assert "<svg" in text and all(name in text for name in ("base_link", "joint_4", "end_effector_link"))


@pytest.fixture(scope="module")
def gen3_oracle():
    pytest.importorskip("pinocchio")
    return load_default_model()


def test_solver_end_frame_and_trig_reach_the_built_program(gen3_oracle, tmp_path):
    """--solver fpk --end-frame forearm_link_root --trig libm: the built print program reports
    that frame's pose (Pinocchio's), and its solver calls libm's sin/cos."""
    out = tmp_path / "fpk"
    base = ["--target", "print", "-q", "--solver", "fpk", "--end-frame", "forearm_link_root"]
    r = exsce_gen(*base, "-o", str(tmp_path / "batch"))
    assert r.returncode == 0, r.stderr
    assert "exsce_sincos_n" in (tmp_path / "batch" / "src" / "gen3_fpk.c").read_text()
    r = exsce_gen(*base, "-o", str(out), "--trig", "libm")
    assert r.returncode == 0, r.stderr
    fpk = (out / "src" / "gen3_fpk.c").read_text()
    assert "exsce_sincos_n" not in fpk and "const double s_joint_1 = sin(q[0]);" in fpk
    exe = build_project(out)
    states = np.random.default_rng(4).uniform(-2.0, 2.0, size=(5, 7))
    rows, _ = run_main(exe, states)
    po = pin_oracle(gen3_oracle)
    frame = gen3_oracle.frame("forearm_link_root")
    for row, q in zip(rows, states, strict=True):
        ref = po.frame_pose(q, frame.body, frame.placement)
        assert_close(row[:9], ref[:3, :3].T.reshape(-1), what="rotation column-major")
        assert_close(row[9:12], ref[:3, 3], what="position")


def test_gravity_option_reaches_the_built_program(gen3_oracle, tmp_path):
    out = tmp_path / "moon"
    r = exsce_gen("--target", "print", "-o", str(out), "-q", "--solver", "gravity", "--gravity", "0.5", "0", "-1.62")
    assert r.returncode == 0, r.stderr
    exe = build_project(out)
    states = np.random.default_rng(5).uniform(-2.0, 2.0, size=(5, 7))
    rows, _ = run_main(exe, states)
    po = pin_oracle(gen3_oracle, gravity=(0.5, 0.0, -1.62))
    for row, q in zip(rows, states, strict=True):
        assert_close(row, po.rne(q, np.zeros(7), np.zeros(7)), what="gravity torques on the moon, tilted")


def test_import_urdf_namespace_label_and_snap_angles(capsys, tmp_path):
    urdf = reference(*GEN3_URDF)
    out = tmp_path / "gen3.json"
    ns = "https://example.org/lab/arm1/"
    args = ["import-urdf", str(urdf), "-o", str(out), "-q", "--namespace", ns, "--label", "lab arm 1"]
    assert main([*args, "--snap-angles", "1e-4"]) == 0
    text = out.read_text()
    doc = json.loads(text)
    assert ns in text and "lab arm 1" in text
    ids = [n["@id"] for n in doc["@graph"]] if "@graph" in doc else []
    assert ids and all(i.startswith(ns) or ":" not in i.split("/")[0] for i in ids if i.startswith("http"))
    snapped = load_model([out]).model
    # snapped: exact multiples of pi/2 (entries exactly 0 or ±1 where the URDF wrote 1.5708)
    rot = np.asarray(snapped.joints[1].placement.rotation)
    assert set(np.unique(np.abs(rot))) <= {0.0, 1.0}
    assert main([*args[:-4], "-o", str(tmp_path / "raw.json")]) == 0
    raw = load_model([tmp_path / "raw.json"]).model
    assert not set(np.unique(np.abs(np.asarray(raw.joints[1].placement.rotation)))) <= {0.0, 1.0}
    assert max(abs(np.asarray(raw.joints[1].placement.rotation) - rot).ravel()) < 1e-4


def test_kinova_gen3_target_needs_seven_joints(tmp_path):
    model = chain_model([{"axis": (0, 0, 1)}, {"axis": (0, 1, 0), "p": (0.0, 0.0, 0.3)}])
    from exsce.model.jsonld_export import dumps, model_to_jsonld
    from exsce.model.urdf import default_namespace

    path = tmp_path / "two.json"
    path.write_text(dumps(model_to_jsonld(model, default_namespace(model.name))))
    out = tmp_path / "out"
    r = exsce_gen("--target", "kinova_gen3", "-o", str(out), str(path))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr == (
        "exsce-gen: error: the kinova_gen3 target drives 7 actuators, but the model 'testbot' has 2 joint coordinates\n"
    ), r.stderr
    assert not out.exists()


def test_kinova_gen3_robot_conf_holds_the_models_limits(tmp_path):
    out = tmp_path / "gen3"
    assert exsce_gen("--target", "kinova_gen3", "-o", str(out), "-q").returncode == 0
    conf = (out / "robot.conf").read_text()
    settings = dict(
        (k.strip(), v.strip())
        for k, _, v in (line.partition("=") for line in conf.splitlines())
        if _ and not k.startswith("#")
    )
    model = load_default_model()
    joints = model.movable_joints()
    assert settings["torque-limits"] == ",".join(repr(float(j.limits.effort)) for j in joints)
    assert settings["velocity-limits"] == ",".join(repr(float(j.limits.velocity)) for j in joints)
    assert set(settings) == {"torque-limits", "velocity-limits"}
    assert conf.startswith("# Limits of the model 'gen3' for the kinova_gen3 robot interface (SI units).")
