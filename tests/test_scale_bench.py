"""Smoke test of benchmarks/scale_bench.py: one tiny run; its numbers are sane and its cross-check
against Pinocchio ran and passed.

The Pinocchio C++ harness takes minutes to compile: the script caches it, keyed by its source, its
compile command, the g++ version and Pinocchio's version (so a cached harness is the one a fresh
compile would give). This test shares the user's cache (``~/.cache/exsce/scale-bench``) instead of
the session's: only the first run on a machine compiles it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "benchmarks" / "scale_bench.py"
CACHE = Path.home() / ".cache" / "exsce" / "scale-bench"
SOLVERS = ("fpk", "fvk", "fak", "rne", "rne_fext", "gravity", "aba", "crba", "jacobian")


def _generates(name: str) -> bool:
    """The code generator has every built-in solver for the suite's model ``name`` (floating bases:
    since the compact shape has them, issue 14)."""
    from exsce.codegen import generate_sources
    from exsce.errors import ExsceError

    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import scale_bench

        generate_sources(scale_bench.build_model(name), SOLVERS)
    except ExsceError:
        return False
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return True


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    """One run on a 3-joint chain, a 4-joint tree and a 3-joint floating tree (JSON report, stdout)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import scale_bench

        scale_bench.pinocchio_paths(None)
    except SystemExit as e:  # headers missing: Pinocchio's or Eigen's (pip install cmeel-eigen)
        pytest.skip(str(e))
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    d = tmp_path_factory.mktemp("scale")
    cmd = [
        sys.executable,
        str(SCRIPT),
        "--models",
        "chain3,tree4,ftree3",
        "--quick",
        "--round-ms",
        "0.2",
        "--reps",
        "1",
    ]
    cmd += ["--inputs", "8", "--json", str(d / "out.json"), "--work", str(d / "work"), "--cache", str(CACHE)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((d / "out.json").read_text()), proc.stdout


@pytest.mark.parametrize("model", ["chain3", "tree4"])
def test_fixed_base_numbers_and_cross_check(tiny_run: tuple[dict, str], model: str) -> None:
    report, _ = tiny_run
    (r,) = [r for r in report["results"] if r["model"] == model]
    assert "error" not in r, r["error"]
    assert r["nq"] == r["nv"] == r["joints"] == int(model[-1])
    assert 0 < r["generation_s"] < 60
    for build in ("build_O2", "build_O3"):
        assert r[build]["wall_s"] > 0
        assert sorted(r[build]["files_s"]) == sorted(f"{model}_{s}" for s in SOLVERS)
        assert 1000 < r[build]["text_section_bytes"] <= r[build]["text_bytes"]
    for s in SOLVERS:
        ours, theirs = r["exsce_ns"][s], r["pinocchio_ns"][s]
        assert 0 < ours["min"] <= ours["median"] < 1e6
        assert 0 < theirs["min"] <= theirs["median"] < 1e6
        assert r["ratio"][s] == pytest.approx(ours["min"] / theirs["min"])
        # the cross-check ran on every solver and the two libraries agree
        assert r["check"][s]["relative"] <= 1e-12, (s, r["check"][s])


def test_floating_base_case(tiny_run: tuple[dict, str]) -> None:
    """The free-flyer tree is measured and cross-checked where the generator has floating bases, and
    reported as a failed case (not a crash of the suite) where it does not."""
    report, stdout = tiny_run
    (r,) = [r for r in report["results"] if r["model"] == "ftree3"]
    assert r["floating"] and r["nq"] == 3 + 7 and r["nv"] == 3 + 6
    if not _generates("ftree3"):
        assert r["error"].startswith("generation failed"), r
        assert "| ftree3 (3 j, floating) | auto | generation failed" in stdout
        return
    assert "error" not in r, r["error"]
    for s in SOLVERS:
        assert r["check"][s]["relative"] <= 1e-9, (s, r["check"][s])


def test_table(tiny_run: tuple[dict, str]) -> None:
    """The markdown table has one row per case, every solver's ratio marked against its target."""
    report, stdout = tiny_run
    rows = [ln for ln in stdout.splitlines() if ln.startswith("| chain3 (3 j) | auto")]
    assert len(rows) == 1
    assert sum(ln.startswith("| chain3 | auto |") for ln in stdout.splitlines()) == 2  # ns and difference tables
    cells = rows[0].strip("|").split("|")
    r = next(r for r in report["results"] if r["model"] == "chain3")
    ratios = cells[6 : 6 + len(SOLVERS)]
    for s, cell in zip(SOLVERS, ratios, strict=True):
        value, mark = cell.split()
        assert float(value) == pytest.approx(r["ratio"][s], abs=0.006)
        assert mark == ("✓" if r["ratio"][s] <= (0.3 if s == "rne" else 0.5) else "✗")
    assert cells[-1].split()[1] == "✓"  # the cross-check column
