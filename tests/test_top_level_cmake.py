"""The repository's top-level CMake project builds and its C tests pass."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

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
    assert out.startswith("gravity:") and len(out.split("\n")[1].split()) == 8
