"""Smoke test of benchmarks/worst_bench.py (issue 24): its random model families are what they say,
a ``--quick`` run prints and stores the per-solver, per-size summary, and its cross-check against
Pinocchio ran on every solver of every model and passed (and would be reported if it did not).

Like tests/test_scale_bench.py it shares the user's cache of the compiled Pinocchio harness and skips
where Pinocchio's or Eigen's headers are missing.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "benchmarks" / "worst_bench.py"
CACHE = Path.home() / ".cache" / "exsce" / "scale-bench"
SOLVERS = ("fpk", "fvk", "fak", "rne", "rne_fext", "gravity", "aba", "crba", "jacobian", "jacobian_support")
FAMILIES = ("branches", "bushy", "star", "pchain", "floating", "tree")


@pytest.fixture(scope="module")
def wb() -> Iterator[ModuleType]:
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import worst_bench

        yield worst_bench
    finally:
        sys.path.remove(str(REPO / "benchmarks"))


def test_families_are_seeded_and_shaped(wb: ModuleType) -> None:
    """Each family draws the size asked, deterministically per seed, different models for different
    seeds, with its shape: chains deep with prismatic joints, stars shallow, bushy trees branched,
    the floating family on a free flyer."""
    from exsce.model.index import JointType

    assert tuple(wb.FAMILIES) == FAMILIES
    for fam, make in wb.FAMILIES.items():
        a, b, c = make(20, 3), make(20, 3), make(20, 4)
        assert wb.sb.pinocchio_table(a) == wb.sb.pinocchio_table(b)
        assert wb.sb.pinocchio_table(a) != wb.sb.pinocchio_table(c), fam
        moving = [j for j in a.movable_joints() if j.type is not JointType.FLOATING]
        assert len(moving) == 20, fam
        st = wb.structure(a)
        assert a.is_floating == (fam == "floating")
        if fam == "pchain":
            assert st["max_depth"] == 20 and st["branch_points"] == 0
            assert {j.type for j in moving} == {JointType.PRISMATIC, JointType.REVOLUTE}
        if fam == "star":
            assert st["max_depth"] <= 3 and st["leaves"] >= 20 // 3
        if fam == "bushy":
            assert st["branch_points"] >= 2 and st["max_depth"] < 20
        if fam == "branches":
            assert 2 <= st["leaves"] <= 4
    names = [d[0] for d in wb.draw([10, 20], 7, list(FAMILIES))]
    assert len(names) == len(set(names)) == 14 and names[6] == "branches10s6"


def test_check_failures_are_reported(wb: ModuleType) -> None:
    """A solver beyond 1e-9 and a case that failed to build are listed; a skipped case and 1e-9 are not."""
    ok = {s: {"relative": 1e-9, "max_abs": 0.0} for s in SOLVERS}
    bad = {**ok, "crba": {"relative": 2e-9, "max_abs": 1.0}}
    results = [
        {"model": "a", "shape": "auto", "check": ok},
        {"model": "b", "shape": "auto", "check": bad},
        {"model": "c", "shape": "unrolled", "error": "skipped: unrolled above 45 joints"},
        {"model": "d", "shape": "auto", "error": "build failed: x"},
    ]
    out = wb.check_failures(results)
    assert len(out) == 2 and "b / auto: crba" in out[0] and out[1].startswith("d / auto: build failed")


@pytest.fixture(scope="module")
def quick_run(wb: ModuleType, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], str]:
    try:
        wb.sb.pinocchio_paths(None)
    except SystemExit as e:  # headers missing: Pinocchio's or Eigen's (pip install cmeel-eigen)
        pytest.skip(str(e))
    d = tmp_path_factory.mktemp("worst")
    cmd = [sys.executable, str(SCRIPT), "--quick", "--sizes", "5", "--inputs", "8", "--json", str(d / "out.json")]
    cmd += ["--work", str(d / "work"), "--cache", str(CACHE)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads((d / "out.json").read_text()), proc.stdout


def test_quick_run_summary(quick_run: tuple[dict[str, Any], str]) -> None:
    """One summary row per solver and size over every drawn model, its median and worst the median and
    maximum of the stored ratios; the five worst cases are the five largest ratios; the CPU is named."""
    report, stdout = quick_run
    results = report["results"]
    sizes = report["protocol"]["sizes"]
    assert sorted({r["family"] for r in results}) == sorted(FAMILIES)
    assert len(results) == len(sizes) * len(FAMILIES)
    rows = {(w["solver"], w["size"]): w for w in report["summary"]}
    assert sorted(rows) == sorted((s, n) for s in SOLVERS for n in sizes)
    for (s, n), w in rows.items():
        ratios = sorted(r["ratio"][s] for r in results if r["size"] == n)
        assert w["models"] == len(FAMILIES) and w["worst"] == ratios[-1]
        assert w["median"] == pytest.approx((ratios[2] + ratios[3]) / 2)
        assert sum(w["chosen"].values()) == len(FAMILIES) and set(w["chosen"]) <= {"unrolled", "compact"}
        assert f"| auto | {s} | {n} | {len(FAMILIES)} | {w['median']:.2f} | {w['worst']:.2f} " in stdout
    everything = sorted((r["ratio"][s] for r in results for s in SOLVERS), reverse=True)
    assert [c["ratio"] for c in report["worst"]] == everything[:5]
    for r in results:
        assert r["structure"]["dof"] == r["nv"]
        for s in SOLVERS:
            assert 0 < r["exsce_ns"][s]["min"] < 1e6 and 0 < r["pinocchio_ns"][s]["min"] < 1e6
    cpu = report["machine"]["cpu"]
    assert cpu and f"machine: {cpu}" in stdout
    assert "-O3" in report["protocol"]["exsce_flags"] and "flags: exsce" in stdout
    for s in SOLVERS:
        assert any(ln.startswith(f"| {s} | ") for ln in stdout.splitlines())


def test_quick_run_cross_check(quick_run: tuple[dict[str, Any], str]) -> None:
    """Every solver of every model (and of the Gen3 rows) was compared with Pinocchio and agrees."""
    report, stdout = quick_run
    assert report["check_failures"] == []
    for r in [*report["results"], *report["gen3"]]:
        assert "error" not in r, r["error"]
        assert sorted(r["check"]) == sorted(SOLVERS)
        for s in SOLVERS:
            assert r["check"][s]["relative"] <= 1e-9, (r["model"], s, r["check"][s])
    assert "cross-check: every solver of every measured model agrees" in stdout
    assert "!!!" not in stdout


def test_quick_run_gen3(quick_run: tuple[dict[str, Any], str]) -> None:
    """The Gen3 is measured twice: baseline flags, then -march=native (the library only in --quick)."""
    report, stdout = quick_run
    base, native = report["gen3"]
    assert "-march=native" not in base["flags"] and "-march=native" in native["flags"]
    assert base["nv"] == native["nv"] == 7 and not native["pinocchio_native"]
    assert set(base["solver_shapes"].values()) == {"unrolled"}
    assert "| -O3 | " in stdout and "| -O3 -march=native (exsce only; Pinocchio -O3) | " in stdout


def test_models_option_names_the_same_seeded_models(wb: ModuleType) -> None:
    """``--models`` takes case names as a run prints them and measures exactly those models again."""
    assert wb.parse_models("tree20s11, star100s14") == [("tree", 20, 11), ("star", 100, 14)]
    args = wb.parse_args(["--models", "bushy45s7", "--no-gen3"])
    assert args.model_list == [("bushy", 45, 7)]
    drawn = {name: model for name, _, _, _, model in wb.draw([45], 8, list(wb.FAMILIES))}
    assert repr(wb.FAMILIES["bushy"](45, 7)) == repr(drawn["bushy45s7"])
    for bad in ("", "tree", "nosuch20s1", "tree1s0", "tree20", "tree20s1x"):
        with pytest.raises(ValueError):
            wb.parse_models(bad)
    with pytest.raises(SystemExit) as exc:
        wb.parse_args(["--models", "nosuch20s1"])
    assert exc.value.code == 2
