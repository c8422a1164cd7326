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


#: a wrong solver linked in place of gen3_rne (the example compiled with -Dgen3_rne=mutant_rne):
#: each breaks one physical identity the example checks, so its ctest must fail
MUTANT = r"""
#undef gen3_rne /* this file calls the real one */
#include "gen3_solvers.h"
void mutant_rne(const double q[7], const double qd[7], const double qdd[7], double tau[7])
{
    gen3_rne(q, qd, qdd, tau);
#if MUTATION == 1 /* a velocity term that does work: breaks the energy balance */
    tau[3] += 0.05 * qd[0] * qd[1];
#elif MUTATION == 2 /* an unsymmetric inertia coupling */
    tau[2] += 0.01 * qdd[5];
#else /* gravity in rne that gravity() lacks */
    tau[1] += 0.01;
#endif
}
"""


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
    _mutants_fail_the_example(build, tmp_path)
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


def _mutants_fail_the_example(build: Path, tmp_path: Path) -> None:
    """The example's own checks (its ctest) catch a wrong rne: each mutant exits 1 naming the check."""
    include = build / "gen3-generated" / "include"
    libs = sorted((build / "gen3-build").rglob("*.a"))
    assert include.is_dir() and len(libs) == 1, (include, libs)
    (tmp_path / "mutant.c").write_text(MUTANT)
    expected = {1: "dM/dt", 2: "M symmetric", 3: "gravity(q) = rne(q, 0, 0)"}
    for mutation, check in expected.items():
        exe = tmp_path / f"mutant{mutation}"
        cc = ["cc", "-std=c99", "-O0", f"-I{include}", "-Dgen3_rne=mutant_rne", str(REPO / "examples/c/gen3_torques.c")]
        cc += [f"-DMUTATION={mutation}", str(tmp_path / "mutant.c"), str(libs[0]), "-lm", "-o", str(exe)]
        subprocess.run(cc, check=True, capture_output=True, timeout=60)
        run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=30, check=False)
        assert run.returncode == 1 and run.stdout == "", (mutation, run.stdout, run.stderr)
        assert "check failed: " in run.stderr and check in run.stderr, (mutation, run.stderr)
