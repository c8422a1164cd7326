"""The README's generation commands, run for real: exsce-gen --target print, cmake, ./main.

The printed torques must equal Pinocchio's rnea on the same URDF and states (1e-9
relative): the embedded Gen3, a URDF arm and branched URDF trees not shipped with exsce.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exsce.model import load_model
from exsce.model.geometry import c_identifier

from conftest import example_robot_data_robots, reference

pin = pytest.importorskip("pinocchio")


def exsce_gen(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "exsce.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=120)


def build(directory: Path, *cmake_args: str) -> Path:
    for cmd in (
        ["cmake", "-S", str(directory), "-B", str(directory / "build"), *cmake_args],
        ["cmake", "--build", str(directory / "build")],
    ):
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return directory / "build" / "main"


def run(exe: Path, states: np.ndarray) -> np.ndarray:
    text = "\n".join(" ".join(repr(float(x)) for x in row) for row in states) + "\n"
    proc = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True, timeout=60)
    return np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()])


def pinocchio_rnea(urdf: Path, names: list[str], states: np.ndarray) -> np.ndarray:
    """rnea on Pinocchio's own reading of ``urdf``; joints matched by name, continuous as (cos, sin)."""
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    n = len(names)
    joints = {c_identifier(model.names[i]): i for i in range(1, model.njoints)}
    out = []
    for row in states:
        q = np.zeros(model.nq)
        v = np.zeros(model.nv)
        a = np.zeros(model.nv)
        for k, name in enumerate(names):
            jm = model.joints[joints[name]]
            if jm.nq == 2:
                q[jm.idx_q : jm.idx_q + 2] = np.cos(row[k]), np.sin(row[k])
            else:
                q[jm.idx_q] = row[k]
            v[jm.idx_v] = row[n + k]
            a[jm.idx_v] = row[2 * n + k]
        tau = pin.rnea(model, data, q, v, a)
        out.append([tau[model.joints[joints[name]].idx_v] for name in names])
    return np.array(out)


def check_against_pinocchio(tmp_path: Path, urdf: Path, model_args: list[str], documented: bool = False) -> None:
    """The print project of ``urdf`` against Pinocchio; built with the README's commands as they
    are (Release, -O3) when ``documented``, else as Debug (-O0: a tenth of the CPU for a big tree)."""
    out = tmp_path / "project"
    proc = exsce_gen("--target", "print", *model_args, "-o", str(out), "-q")
    assert proc.returncode == 0, proc.stderr
    assert "cmake -S" in proc.stdout
    exe = build(out) if documented else build(out, "-DCMAKE_BUILD_TYPE=Debug")
    model = load_model(urdf=urdf, mimic="independent" if "independent" in model_args else "constraint").model
    names = [j.name for j in model.movable_joints()]
    rng = np.random.default_rng(7)
    n = len(names)
    states = np.hstack([rng.uniform(-np.pi, np.pi, (25, n)), rng.uniform(-2, 2, (25, 2 * n))])
    ours = run(exe, states)
    theirs = pinocchio_rnea(urdf, names, states)
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-9 * np.abs(theirs).max())


def test_embedded_gen3_against_pinocchio_on_the_snapped_urdf(tmp_path: Path) -> None:
    # The embedded model is the NOVISION URDF with exact right angles; give Pinocchio the
    # same numbers by writing the embedded model as URDF.
    from exsce.model import load_default_model
    from exsce.model.urdf_writer import model_to_urdf

    urdf = tmp_path / "gen3.urdf"
    urdf.write_text(model_to_urdf(load_default_model()))
    check_against_pinocchio(tmp_path, urdf, [], documented=True)


def test_gen3_urdf_against_pinocchio(tmp_path: Path) -> None:
    urdf = reference("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")
    check_against_pinocchio(tmp_path, urdf, ["--urdf", str(urdf)])


@pytest.mark.parametrize(
    "path",
    [
        "panda_description/urdf/panda.urdf",  # arm with a two-finger hand (a small branch)
        "baxter_description/urdf/baxter.urdf",  # two arms and a head: a branched tree
    ],
)
def test_public_urdf_against_pinocchio(tmp_path: Path, path: str) -> None:
    urdf = example_robot_data_robots() / path
    if not urdf.exists():
        pytest.skip(f"example-robot-data does not provide {path}")
    # panda's second finger mimics the first: as its own coordinate it matches Pinocchio's default reading
    check_against_pinocchio(tmp_path, urdf, ["--urdf", str(urdf), "--mimic", "independent"])


@pytest.mark.parametrize(
    "args",
    [("--target", "print"), ("--target", "kinova_gen3", "--controller", "pd"), ("import-urdf",)],
    ids=["print", "kinova_gen3-pd", "import-urdf"],
)
def test_two_processes_with_different_hash_seeds_write_the_same_bytes(tmp_path: Path, args) -> None:
    """Output depends on nothing but the input: two processes with different PYTHONHASHSEED
    (set and dict iteration orders differ) write byte-identical trees."""
    import os

    outs = []
    for seed in ("1", "2"):
        out = tmp_path / f"seed{seed}"
        env = {**os.environ, "PYTHONHASHSEED": seed}
        if args[0] == "import-urdf":
            urdf = reference("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")
            out.mkdir()
            argv = ["import-urdf", str(urdf), "-o", str(out / "gen3.json"), "-q"]
        else:
            argv = [*args, "-o", str(out), "-q"]
        cmd = [sys.executable, "-m", "exsce.cli", *argv]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
        assert r.returncode == 0, r.stderr
        outs.append(out)
    a, b = outs
    files_a = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files_a and files_a == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for rel in files_a:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


def test_generate_bad_model_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "never"
    proc = exsce_gen("--target", "print", str(tmp_path / "missing.json"), "-o", str(out))
    assert proc.returncode == 2 and "no such file" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
