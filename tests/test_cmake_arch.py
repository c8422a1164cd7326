"""The generated CMake project's instruction-set options (EXSCE_MARCH, EXSCE_MCPU): off by default, and when given,
on the solver library's compile commands only (main keeps the compiler's default)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from exsce.cli import main as gen_main

pytestmark = pytest.mark.skipif(not shutil.which("cmake"), reason="cmake is needed")


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("arch") / "gen3"
    assert gen_main(["--target", "print", "-o", str(out)]) == 0
    return out


def _flags(project: Path, build: str, *defines: str) -> dict[str, list[str]]:
    """{source file name: its compile command's -march/-mcpu flags} after configuring with ``defines``."""
    b = project / build
    cmd = ["cmake", "-S", str(project), "-B", str(b), "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON", *defines]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    entries = json.loads((b / "compile_commands.json").read_text())
    return {
        Path(e["file"]).name: [w for w in e["command"].split() if w.startswith(("-march", "-mcpu"))] for e in entries
    }


def test_no_instruction_set_flag_by_default(project: Path) -> None:
    flags = _flags(project, "b0")
    assert flags and all(v == [] for v in flags.values()), flags


def test_march_and_mcpu_reach_the_solvers_only(project: Path) -> None:
    flags = _flags(project, "b1", "-DEXSCE_MARCH=x86-64-v3", "-DEXSCE_MCPU=znver2")
    solvers = {k: v for k, v in flags.items() if k != "main.c"}
    assert solvers and all(v == ["-march=x86-64-v3", "-mcpu=znver2"] for v in solvers.values()), flags
    assert flags["main.c"] == []
    flags = _flags(project, "b2", "-DEXSCE_MARCH=native")
    assert all(v == ["-march=native"] for k, v in flags.items() if k != "main.c")
