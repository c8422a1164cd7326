"""End to end: ``exsce-bdd run`` on the shipped kitchen story and its deliberately failing data (issue 13,
"How it is checked").

Every sweep runs once per test run (module-scoped fixtures, ``-j 2``, ``--no-variants`` and ``-n`` to
keep it small) on the real targets — real builds in the session's ``$XDG_CACHE_HOME/exsce/run`` cache,
real behave children, the mock Gen3 and the CAN<->zenoh bridge on 127.0.0.1 — and the tests read what
the runner wrote: ``summary.json``, ``jobs/<key>.json`` (status, reason, the record's clauses with their
measured values and bounds, the build info) and ``junit.xml``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main
from hil_support import REPO, alive, kill_pids, wait_gone

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals and /proc"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]

KITCHEN = REPO / "examples" / "kitchen"
STORY = KITCHEN / "kitchen.bdd"
BINDING = KITCHEN / "kitchen.run.json"
DATA = REPO / "tests" / "data" / "bdd" / "run"
TIMEOUT = "300"  # s per job: far above any kitchen scenario, so a hang shows as an error, not a stuck suite


@dataclass
class Sweep:
    """What one ``exsce-bdd run`` wrote."""

    out: Path
    code: int
    summary: dict[str, Any]
    results: list[dict[str, Any]]  # jobs/*.json
    junit: ET.Element

    def result(self, scenario: str, target: str, world: str | None = None) -> dict[str, Any]:
        found = [
            r
            for r in self.results
            if r["job"]["scenario"] == scenario
            and r["job"]["target"] == target
            and (world is None or Path(r["job"]["world"] or "").name == world)
        ]
        assert len(found) == 1, (scenario, target, world, [r["job"]["scenario"] for r in self.results])
        return found[0]

    def statuses(self) -> dict[tuple[str, str], str]:
        return {(r["job"]["scenario"], r["job"]["target"]): r["status"] for r in self.results}


def _sweep(out: Path, inputs: list[Path], *args: str) -> Sweep:
    """``exsce-bdd run`` in process (its jobs are child processes); the session's XDG cache is the build cache."""
    argv = ["run", *map(str, inputs), "-o", str(out), "-j", "2", "--timeout", TIMEOUT, "-q", *args]
    code = main(argv)
    summary = json.loads((out / "summary.json").read_text())
    results = [json.loads(p.read_text()) for p in sorted((out / "jobs").glob("*.json"))]
    assert len(results) == summary["counts"]["total"]
    return Sweep(out, code, summary, results, ET.parse(out / "junit.xml").getroot())


def _clause(result: dict[str, Any], hook: str) -> dict[str, Any]:
    found = [c for c in result["record"]["clauses"] if c["hook"] == hook]
    assert found, (hook, [c["hook"] for c in result["record"]["clauses"]])
    return found[-1]


def _testcases(junit: ET.Element) -> dict[str, ET.Element]:
    return {c.get("name", ""): c for c in junit.iter("testcase")}


def _xdg_run_cache() -> Path:
    return Path(os.environ["XDG_CACHE_HOME"]) / "exsce" / "run"


# --- 1. the shipped example -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """Every kitchen scenario on sim and on mujoco, in the binding's own world (22 jobs)."""
    out = tmp_path_factory.mktemp("kitchen") / "report"
    return _sweep(out, [STORY], "--binding", str(BINDING), "--target", "sim,mujoco", "--no-variants")


def test_every_shipped_scenario_passes_on_sim_and_mujoco(shipped: Sweep) -> None:
    not_passed = {k: v for k, v in shipped.statuses().items() if v != "passed"}
    reasons = {
        (r["job"]["scenario"], r["job"]["target"]): r["reason"] for r in shipped.results if r["status"] != "passed"
    }
    assert not not_passed, reasons
    assert shipped.code == 0
    counts = shipped.summary["counts"]
    assert counts == {"total": 22, "passed": 22, "failed": 0, "undefined": 0, "error": 0}
    names = {r["job"]["scenario"] for r in shipped.results}
    assert names == {f"k:hold -- {i}" for i in (1, 2)} | {f"k:move -- {i}" for i in (1, 2, 3)} | {
        f"k:reach -- {i}" for i in range(1, 7)
    }
    # junit: one testcase per job, none failed or in error
    cases = list(shipped.junit.iter("testcase"))
    assert len(cases) == 22
    assert all(not c.findall("failure") and not c.findall("error") for c in cases)


def test_shipped_passes_are_backed_by_clauses(shipped: Sweep) -> None:
    """A pass is evidence: each scenario's Then clauses were evaluated and passed within their bounds."""
    then_hooks = {
        "hold": {"holds_still", "moves_safely"},
        "move": {"at_configuration", "moves_safely", "keeps_distance"},
        "reach": {"is_near", "moves_safely", "keeps_distance"},
    }
    for r in shipped.results:
        kind = r["job"]["scenario"].split()[0].removeprefix("k:")
        clauses = r["record"]["clauses"]
        assert then_hooks[kind] <= {c["hook"] for c in clauses}, r["job"]["scenario"]
        assert all(c["status"] == "passed" for c in clauses), r["job"]["scenario"]
        assert all(s["status"] == "passed" for s in r["steps"]), r["job"]["scenario"]
        if kind == "reach":
            near = _clause(r, "is_near")
            assert near["measured"] <= near["bound"] == 0.02
        walls = [c for c in clauses if c["hook"] == "keeps_distance"]
        assert all(c["measured"] >= c["bound"] == 0.05 for c in walls)
        assert r["record"]["target"] == r["job"]["target"]


@pytest.fixture(scope="module")
def hold_variants(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """The first hold scenario on sim in the binding's two floor-plan variants (seeds 1, 2)."""
    out = tmp_path_factory.mktemp("variants") / "report"
    return _sweep(out, [STORY], "--binding", str(BINDING), "--target", "sim", "-n", r"hold -- 1$")


def test_hold_passes_in_the_floorplan_variant_worlds(hold_variants: Sweep) -> None:
    worlds = sorted(Path(r["job"]["world"]).name for r in hold_variants.results)
    assert len(worlds) == 2 and worlds[0] != worlds[1], worlds
    assert all(re.search(r"_[12]\.world\.json$", w) for w in worlds), worlds
    for r in hold_variants.results:
        world = Path(r["job"]["world"])
        assert world.parent == (hold_variants.out / "worlds").resolve() and world.is_file()
        assert r["status"] == "passed", r["reason"]
    assert hold_variants.code == 0


@pytest.fixture(scope="module")
def gen3_shipped(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """The hold and move scenarios through the HIL bridge and the mock arm (same feature file)."""
    out = tmp_path_factory.mktemp("gen3") / "report"
    return _sweep(
        out, [STORY], "--binding", str(BINDING), "--target", "kinova_gen3", "-n", "hold|move", "--no-variants"
    )


def test_hold_and_move_pass_on_kinova_gen3(gen3_shipped: Sweep) -> None:
    st = gen3_shipped.statuses()
    assert set(st) == {(f"k:hold -- {i}", "kinova_gen3") for i in (1, 2)} | {
        (f"k:move -- {i}", "kinova_gen3") for i in (1, 2, 3)
    }
    assert all(v == "passed" for v in st.values()), {
        r["job"]["scenario"]: r["reason"] for r in gen3_shipped.results if r["status"] != "passed"
    }
    assert gen3_shipped.code == 0
    for r in gen3_shipped.results:
        safe = _clause(r, "moves_safely")
        assert safe["status"] == "passed" and safe["measured"] <= safe["bound"]
    # the same feature text as the sim/mujoco sweep (rendered from the same story)
    features = {Path(r["job"]["feature"]).name for r in gen3_shipped.results}
    assert features == {"k_us-kitchen.feature"}


# --- 2. deliberately failing data --------------------------------------------------------------------


@pytest.fixture(scope="module")
def far(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """kitchen_far: the cup 1.43 m from the base; the reach of the cup from home, on sim."""
    out = tmp_path_factory.mktemp("far") / "report"
    binding = DATA / "kitchen_far.run.json"
    return _sweep(out, [STORY], "--binding", str(binding), "--target", "sim", "-n", r"reach -- 1$", "--no-variants")


def test_out_of_reach_object_fails_is_near_with_the_distance(far: Sweep) -> None:
    r = far.result("k:reach -- 1", "sim")
    assert r["status"] == "failed"
    # every clause is evaluated; the controllers keep the joint limits, so the stretched arm moves safely
    safe = _clause(r, "moves_safely")
    assert safe["status"] == "passed" and safe["measured"] <= safe["bound"], safe
    near = _clause(r, "is_near")
    assert near["status"] == "failed"
    assert isinstance(near["measured"], float) and near["measured"] >= 0.3, near  # 1.43 m vs a 1.19 m reach
    assert near["bound"] == 0.02
    (job,) = far.summary["jobs"]
    assert job["clause"]["status"] == "failed" and job["clause"]["hook"] == "is_near"  # is near decides
    (case,) = far.junit.iter("testcase")
    (failure,) = case.findall("failure")
    assert failure.get("type") == "failed" and job["clause"]["hook"] in (failure.get("message") or "")
    assert far.code == 1


@pytest.fixture(scope="module")
def stiff(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """kitchen_stiff (PD gains 100x kp, 10x kd): the home -> ready move on sim and on kinova_gen3."""
    out = tmp_path_factory.mktemp("stiff") / "report"
    binding = DATA / "kitchen_stiff.run.json"
    return _sweep(
        out, [STORY], "--binding", str(binding), "--target", "sim,kinova_gen3", "-n", r"move -- 1$", "--no-variants"
    )


def test_too_aggressive_gain_fails_moves_safely_on_sim(stiff: Sweep) -> None:
    r = stiff.result("k:move -- 1", "sim")
    safe = _clause(r, "moves_safely")
    assert r["status"] == "failed", (r["reason"], safe["message"])
    assert safe["status"] == "failed", safe
    assert re.search(r"velocity|effort", safe["message"]), safe["message"]


def test_too_aggressive_gain_fails_on_kinova_gen3_by_velocity_or_protective_stop(stiff: Sweep) -> None:
    r = stiff.result("k:move -- 1", "kinova_gen3")
    safe = _clause(r, "moves_safely")
    assert r["status"] == "failed", (r["reason"], safe["message"])
    assert safe["status"] == "failed", safe
    assert re.search(r"velocity|protective stop", safe["message"]), safe["message"]
    assert stiff.code == 1


@pytest.fixture(scope="module")
def thin_wall(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """thin_wall on mujoco: the shipped story's reach of the cup, with the cup behind a 2 cm wall."""
    out = tmp_path_factory.mktemp("thin") / "report"
    return _sweep(
        out, [STORY], "--binding", str(DATA / "thin_wall.run.json"), "--target", "mujoco", "-n", "reach -- 1$"
    )


def test_path_through_a_wall_fails_with_the_contact_on_mujoco(thin_wall: Sweep) -> None:
    (r,) = thin_wall.results
    assert r["status"] == "failed"
    safe = _clause(r, "moves_safely")
    assert safe["status"] == "failed" and safe["message"].startswith("contact of "), safe
    assert "mujoco contacts" in safe["message"]
    # the contact names the wall it touched (the floor plan's wall solid), not just "the world"
    assert re.search(r"wall", safe["message"]), safe["message"]
    assert re.search(r"wall", str(safe["measured"])), safe["measured"]
    assert thin_wall.code == 1


@pytest.fixture(scope="module")
def held(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """held.bdd ("is held by": the Gen3 model has no gripper) with the kitchen binding, on sim."""
    out = tmp_path_factory.mktemp("held") / "report"
    return _sweep(out, [DATA / "held.bdd"], "--binding", str(BINDING), "--target", "sim", "--no-variants")


def test_is_held_by_is_undefined_never_passed(held: Sweep) -> None:
    (r,) = held.results
    assert r["status"] == "undefined"
    assert r["reason"].startswith("is_held: ") and "gripper" in r["reason"], r["reason"]
    clause = _clause(r, "is_held")
    assert clause["status"] == "undefined" and "gripper" in clause["message"]
    assert [s["status"] for s in r["steps"] if s["text"].find("is held by") >= 0] == ["undefined"]
    assert held.summary["counts"]["passed"] == 0 and held.summary["counts"]["undefined"] == 1
    (case,) = held.junit.iter("testcase")
    (failure,) = case.findall("failure")
    assert failure.get("type") == "undefined" and "gripper" in (failure.get("message") or "")
    assert held.code == 1


# --- 3. the mock killed mid-scenario ------------------------------------------------------------------


def _children_map() -> dict[int, list[int]]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] not in ("Z", "X"):
                children.setdefault(int(fields[1]), []).append(int(entry.name))
    return children


def _descendants(pid: int) -> list[int]:
    children, out, todo = _children_map(), [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _cmdline(pid: int) -> str:
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _argv(pid: int) -> list[str]:
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().decode().split("\0")
    except OSError:
        return []


def _is_mock(argv: list[str]) -> bool:
    """``exsce-hil mock ...`` (or ``python -m exsce.hil... mock``): the subcommand as its own argument."""
    return "mock" in argv and "up" not in argv and any("exsce-hil" in a or "exsce.hil" in a for a in argv)


def _live_pids() -> set[int]:
    return {int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit() and alive(int(p.name))}


def _carries(pid: int, marker: str) -> bool:
    """True when ``pid`` was started with ``marker`` in its environment (inherited from the process it
    descends from, even once orphaned): the processes of one sweep, not those of a test running beside it
    (pytest-xdist's other worker may run exsce-hil at the same time)."""
    try:
        return marker.encode() in (Path("/proc") / str(pid) / "environ").read_bytes().split(b"\0")
    except OSError:
        return False


def test_killing_the_mock_mid_scenario_fails_the_job_and_stops_everything(tmp_path: Path) -> None:
    """A 30 s hold on kinova_gen3; SIGKILL to the mock while the controller runs: the job fails naming the
    lost robot, the runner exits 1 within a bound, and no process of the sweep is left."""
    before = _live_pids()
    assert main(["gherkin", str(STORY), "-o", str(tmp_path / "features")]) == 0
    (feature,) = (tmp_path / "features").glob("*.feature")
    text = feature.read_text()
    assert text.count('holds its position for "2 s"') == 2
    feature.write_text(text.replace('holds its position for "2 s"', 'holds its position for "30 s"'))
    out = tmp_path / "report"
    cmd = [sys.executable, "-m", "exsce.bdd.cli", "run", str(feature), "--binding", str(BINDING)]
    cmd += ["--target", "kinova_gen3", "-n", r"hold -- 1$", "--no-variants", "-o", str(out), "--timeout", "120"]
    tag = f"{os.getpid()}-{time.monotonic_ns()}"
    marker = f"EXSCE_TEST_SWEEP={tag}"  # in the environment of every process of this sweep (inherited)
    env = {**os.environ, "EXSCE_TEST_SWEEP": tag}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    mock = None
    try:
        deadline = time.monotonic() + 150  # the gen3 build may be cold
        while mock is None:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the kinova_gen3 hold never ran"
            logs = list((out / "work").glob("*/segment-0.csv")) if (out / "work").is_dir() else []
            if logs and logs[0].stat().st_size > 100_000:  # main is running the hold: rows are flushed
                mocks = [p for p in _descendants(proc.pid) if _is_mock(_argv(p))]
                mock = mocks[0] if mocks else None
            time.sleep(0.05)
        assert _carries(mock, marker), _cmdline(mock)  # the check below sees the processes of the sweep
        t_kill = time.monotonic()
        os.kill(mock, signal.SIGKILL)
        code = proc.wait(timeout=60)
        took = time.monotonic() - t_kill
        _, err = proc.communicate(timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    print(f"mock {mock} killed: exsce-bdd run exited {code} {took:.1f} s later")
    assert code == 1, err
    assert took < 30.0  # the 30 s hold did not run out: the loss ended the job
    # nothing of the sweep is left: no new process carrying its marker (the runner's children, the mock, the
    # bridge, main, any orphan of them), whatever it mentions (the report, the port, exsce-hil)
    left = [p for p in _live_pids() - before if _carries(p, marker)]
    left = wait_gone(left, 10.0)
    if left:
        kill_pids(left)
    assert not left, [(p, _cmdline(p)) for p in left]
    assert not _descendants(os.getpid()), [(p, _cmdline(p)) for p in _descendants(os.getpid())]
    s = json.loads((out / "summary.json").read_text())
    (job,) = s["jobs"]
    assert job["status"] in ("failed", "error"), job
    assert re.search(r"robot lost|mock exited", job["reason"]), job["reason"]
    (result,) = [json.loads(p.read_text()) for p in (out / "jobs").glob("*.json")]
    assert result["status"] == job["status"] and result["duration_s"] < 60


# --- 4. the build cache at sweep level -----------------------------------------------------------------


def _build_state(cache: Path) -> dict[str, int]:
    """Every file of every cached project (and the cache's top level) with its mtime: a compile changes it."""
    return {str(p.relative_to(cache)): p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()}


def test_unchanged_sweep_compiles_nothing_and_a_changed_gain_one_target(shipped: Sweep, tmp_path: Path) -> None:
    """After the shipped sweep filled the cache: the same two sim scenarios (a hold: the pd build; a reach:
    the Cartesian build) in a fresh report folder compile nothing; with another kp for "move", only the pd
    build is compiled again."""
    cache = _xdg_run_cache()
    assert all(Path(r["job"]["cache_dir"]) == cache for r in shipped.results)
    pick = ["-n", r"hold -- 1$", "-n", r"reach -- 4$", "--target", "sim", "--no-variants"]
    state = _build_state(cache / "sim")
    again = _sweep(tmp_path / "again", [STORY], "--binding", str(BINDING), *pick)
    assert again.code == 0 and len(again.results) == 2
    for r in again.results:
        assert r["record"]["build"]["cached"] is True, r["record"]["build"]
        first = shipped.result(r["job"]["scenario"], "sim")
        assert r["record"]["build"]["key"] == first["record"]["build"]["key"]
    assert _build_state(cache / "sim") == state  # no file of any build folder touched: no cmake, no compiler
    keys = {r["job"]["scenario"]: r["record"]["build"]["key"] for r in again.results}

    binding = json.loads(BINDING.read_text())
    binding["world"] = str(KITCHEN / binding["world"])
    binding["variants"]["floorplan"]["variation"] = str(KITCHEN / binding["variants"]["floorplan"]["variation"])
    binding["controllers"]["move"]["kp"] = [15.0, 300.0, 8.0, 80.0, 1.5, 3.0, 0.12]
    changed = tmp_path / "kp.run.json"
    changed.write_text(json.dumps(binding))
    before_dirs = {p.name for p in (cache / "sim").iterdir() if p.is_dir()}
    third = _sweep(tmp_path / "kp", [STORY], "--binding", str(changed), *pick)
    assert third.code == 0, [(r["job"]["scenario"], r["reason"]) for r in third.results]
    hold, reach = third.result("k:hold -- 1", "sim"), third.result("k:reach -- 4", "sim")
    assert hold["record"]["build"]["cached"] is False and hold["record"]["build"]["key"] != keys["k:hold -- 1"]
    assert reach["record"]["build"]["cached"] is True and reach["record"]["build"]["key"] == keys["k:reach -- 4"]
    new_dirs = {p.name for p in (cache / "sim").iterdir() if p.is_dir()} - before_dirs
    assert new_dirs == {hold["record"]["build"]["key"]}  # exactly one new project compiled
