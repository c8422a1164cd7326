"""The repository's top-level CMake project builds and its C tests pass."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def test_top_level_project_builds_and_ctest_passes(tmp_path: Path) -> None:
    if not shutil.which("cmake"):
        pytest.skip("cmake is needed")
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")  # exsce-gen of this venv
    build = tmp_path / "build"
    for cmd in (
        ["cmake", "-S", str(REPO), "-B", str(build)],
        ["cmake", "--build", str(build), "-j2"],
        ["ctest", "--test-dir", str(build), "--output-on-failure"],
    ):
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "gen3_torques" in proc.stdout and "100% tests passed" in proc.stdout
    out = subprocess.run([str(build / "gen3_torques")], capture_output=True, text=True, check=True).stdout
    # the values, not a token count: Pinocchio on the embedded model at the example's state
    # (the example's ctest only shows that it runs)
    lines = out.splitlines()
    assert [line.split(":")[0] for line in lines] == ["gravity", "rne"]
    gravity, rne = (np.array([float(x) for x in line.split(":")[1].split()]) for line in lines)
    pytest.importorskip("pinocchio")
    from exsce.model import load_default_model

    from codegen_support import assert_close, pin_oracle

    po = pin_oracle(load_default_model())
    q = [0.1, -0.3, 0.5, 1.2, -0.7, 0.9, 0.4]
    qd = [0.5, -0.4, 0.3, -0.2, 0.6, -0.1, 0.2]
    qdd = [0.3, 0.2, -0.1, 0.4, -0.5, 0.6, -0.2]
    assert_close(gravity, po.rne(q, [0.0] * 7, [0.0] * 7), rtol=1e-8, what="gravity (printed with 9 digits)")
    assert_close(rne, po.rne(q, qd, qdd), rtol=1e-8, what="rne (printed with 9 digits)")
