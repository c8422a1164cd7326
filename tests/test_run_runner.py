"""exsce-bdd run: job expansion, bad inputs, floor-plan variants, the local and Ray executors."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main
from exsce.bdd.run.jobs import Job, plan_sweep, write_sweep

DATA = Path(__file__).parent / "data"

FEATURE = """Feature: tiny
  Scenario: first
    Given a step

  Scenario Outline: rows
    Given a step <n>

    Examples:
      | n |
      | 1 |
      | 2 |
"""
#: the lines behave selects the three scenarios by: the Scenario keyword, then each Examples row
FEATURE_LINES = [(2, "first"), (10, "rows -- @1.1 "), (11, "rows -- @1.2 ")]


def _project(tmp: Path, variants: bool = False) -> Path:
    """A folder with a feature (+ steps/), a world (two rooms) and a binding next to them."""
    d = tmp / "proj"
    (d / "steps").mkdir(parents=True)
    (d / "tiny.feature").write_text(FEATURE)
    steps = "from behave import step\n\n@step('a step')\n@step('a step {n}')\ndef s(c, **k):\n    pass\n"
    (d / "steps" / "s.py").write_text(steps)
    shutil.copy(DATA / "world" / "two.world.json", d)
    shutil.copy(DATA / "world" / "two.floorplan", d)
    binding: dict[str, Any] = {"binding": "t", "world": "two.world.json"}
    if variants:
        (d / "two.variation").write_text(
            'import "two.floorplan"\n\nc: {\n    location.pose.translation.x : uniform(low=4.5, high=5.5)\n}\n'
        )
        binding["variants"] = {"floorplan": {"variation": "two.variation", "seeds": [3, 7]}}
    (d / "t.run.json").write_text(json.dumps(binding))
    return d


def test_build_cache_defaults_to_the_users_cache_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The jobs' build cache: --cache-dir, else $EXSCE_CACHE_DIR, else $XDG_CACHE_HOME/exsce/run, else
    ~/.cache/exsce/run (an empty XDG_CACHE_HOME counts as unset); never beside the report folder."""
    d = _project(tmp_path)
    home = tmp_path / "home"

    def cache_of_jobs(**kw: Any) -> set[str]:
        sweep = plan_sweep([d / "tiny.feature"], ["sim"], tmp_path / "out", **kw)
        return {j.cache_dir for j in sweep.jobs()}

    monkeypatch.delenv("EXSCE_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(home))
    for xdg in (None, ""):
        if xdg is None:
            monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
        else:
            monkeypatch.setenv("XDG_CACHE_HOME", xdg)
        assert cache_of_jobs() == {str((home / ".cache" / "exsce" / "run").resolve())}
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_of_jobs() == {str((tmp_path / "xdg" / "exsce" / "run").resolve())}
    monkeypatch.setenv("EXSCE_CACHE_DIR", str(tmp_path / "env-cache"))
    assert cache_of_jobs() == {str((tmp_path / "env-cache").resolve())}
    assert cache_of_jobs(cache_dir=tmp_path / "given") == {str(tmp_path / "given")}
    assert not (tmp_path / ".exsce-cache").exists()


def test_expansion_one_job_per_scenario_target_world(tmp_path: Path) -> None:
    d = _project(tmp_path)
    w2 = d / "other.world.json"
    other = json.loads((d / "two.world.json").read_text())
    other["robot"]["q0"][0] = 0.5
    w2.write_text(json.dumps(other))
    sweep = plan_sweep([d / "tiny.feature"], ["sim,mujoco"], tmp_path / "out", worlds=[d / "two.world.json", w2])
    assert sweep.binding == (d / "t.run.json").resolve()  # found next to the input
    assert [(s.line, s.name) for s in sweep.scenarios] == [(line, name.strip()) for line, name in FEATURE_LINES]
    jobs = write_sweep(sweep)
    assert len(jobs) == 3 * 2 * 2
    assert {(j.line, j.target, Path(j.world or "").name) for j in jobs} == {
        (line, t, w)
        for line, _ in FEATURE_LINES
        for t in ("sim", "mujoco")
        for w in ("two.world.json", "other.world.json")
    }
    assert len({j.key() for j in jobs}) == 12
    assert all(Path(j.work_dir).name == j.key() for j in jobs)
    # the key follows contents, not paths: the same scenario in a copied feature is the same job
    copy = tmp_path / "copy" / "tiny.feature"
    copy.parent.mkdir()
    shutil.copy(d / "tiny.feature", copy)
    shutil.copytree(d / "steps", copy.parent / "steps")
    again = write_sweep(plan_sweep([copy], ["sim"], tmp_path / "out2", binding=d / "t.run.json"))
    assert again[0].key() == next(
        j.key() for j in write_sweep(plan_sweep([d], ["sim"], tmp_path / "out3")) if j.line == 2
    )


def test_floorplan_variants_become_worlds(tmp_path: Path) -> None:
    d = _project(tmp_path, variants=True)
    out = tmp_path / "out"
    jobs = write_sweep(plan_sweep([d], ["sim"], out))
    worlds = sorted({Path(j.world).name for j in jobs if j.world})
    assert worlds == ["two-rooms_3.world.json", "two-rooms_7.world.json"]
    assert len(jobs) == 3 * 2
    w = json.loads((out / "worlds" / "two-rooms_3.world.json").read_text())
    assert w["floorplan"] == "two_3.floorplan" and (out / "worlds" / "two_3.floorplan").is_file()
    assert "seed 3" in (out / "worlds" / "two_3.floorplan").read_text()
    from exsce.env.world import load_world

    assert load_world(out / "worlds" / "two-rooms_7.world.json").robot is not None  # a valid world
    # the variants differ, so the jobs of one scenario on the two worlds differ
    assert (out / "worlds" / "two_3.floorplan").read_text() != (out / "worlds" / "two_7.floorplan").read_text()


def test_models_become_features_in_the_report(tmp_path: Path) -> None:
    models = tmp_path / "models"
    shutil.copytree(DATA / "bdd" / "kitchen", models)
    shutil.copy(DATA / "world" / "two.world.json", models)
    shutil.copy(DATA / "world" / "two.floorplan", models)
    (models / "k.run.json").write_text(json.dumps({"binding": "k", "world": "two.world.json"}))
    out = tmp_path / "out"
    jobs = write_sweep(plan_sweep([models], ["kinova_gen3"], out))
    assert (out / "features" / "steps" / "exsce_steps.py").is_file()
    assert "behave_child" in (out / "features" / "environment.py").read_text()
    assert [j.scenario for j in jobs] == ["k:variant -- 1", "k:variant -- 2"]
    assert all(Path(j.feature).parent == (out / "features").resolve() for j in jobs)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("no-binding", "no binding file: give --binding FILE"),
        ("bad-target", "--target gazebo: unknown target (choose from sim, mujoco, kinova_gen3)"),
        ("no-scenarios", "tiny.feature: no scenarios"),
        ("missing-world", "--world nowhere.world.json: no such file"),
        ("missing-input", "nothing.feature: no such file or folder"),
    ],
)
def test_bad_inputs_exit_2_and_write_nothing(tmp_path: Path, capsys: Any, change: str, message: str) -> None:
    d = _project(tmp_path)
    args = ["run", str(d / "tiny.feature"), "--target", "sim", "-o", str(tmp_path / "out")]
    if change == "no-binding":
        (d / "t.run.json").unlink()
    elif change == "bad-target":
        args[3] = "sim,gazebo"
    elif change == "no-scenarios":
        (d / "tiny.feature").write_text("Feature: tiny\n")
    elif change == "missing-world":
        args += ["--world", "nowhere.world.json"]
    else:
        args[1] = str(tmp_path / "nothing.feature")
    before = sorted(p for p in tmp_path.rglob("*"))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err
    assert sorted(p for p in tmp_path.rglob("*")) == before  # nothing written


def test_several_problems_one_line_each(tmp_path: Path, capsys: Any) -> None:
    d = _project(tmp_path)
    (d / "t.run.json").unlink()
    assert main(["run", str(d), "--target", "gazebo", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "gazebo" in err[0] and "no binding file" in err[1]
    assert not (tmp_path / "out").exists()


def test_ray_missing_is_a_clear_user_error(tmp_path: Path, capsys: Any, monkeypatch: Any) -> None:
    import sys

    d = _project(tmp_path)
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the extra were not installed
    assert main(["run", str(d), "--target", "sim", "--executor", "ray", "-o", str(tmp_path / "out")]) == 2
    assert 'pip install "exsce[ray]"' in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# --- end to end: real behave children, the sim target, the real world --------------------------------

E2E_FEATURE = """Feature: hold on sim
  Scenario: holds
    When "k:gen3" holds its position for "0.3 s"
    Then "k:gen3" holds still within "0.01 rad"

  Scenario: far from the configuration
    When "k:gen3" holds its position for "0.3 s"
    Then "k:gen3" is at configuration "k:cfg-far"

  Scenario: opens a door
    When "k:gen3" opens "k:door"
    Then "k:gen3" holds still within "0.01 rad"
"""
SLOW_FEATURE = """Feature: slow
  Scenario: quick
    When "k:gen3" holds its position for "0.3 s"
    Then "k:gen3" holds still within "0.01 rad"

  Scenario: slow one
    When "k:gen3" holds its position for "0.3 s"
    Then "k:gen3" holds still within "0.01 rad"
    And the scenario waits

  Scenario: slow two
    When "k:gen3" holds its position for "0.2 s"
    Then "k:gen3" holds still within "0.01 rad"
    And the scenario waits
"""
#: a user step that outlives its scenario unless its process group is stopped: a grandchild `sleep`
WAIT_STEP = """
import os, subprocess, time
from behave import step

@step("the scenario waits")
def wait(context):
    s = float(os.environ.get("EXSCE_TEST_WAIT_S", "60"))
    subprocess.Popen(["sleep", str(s + 30)])
    time.sleep(s)
"""


def _e2e_project(root: Path, feature: str) -> Path:
    from bdd_support import e2e_project

    return e2e_project(root / "e2e", "hold.feature", feature, {"wait.py": WAIT_STEP}, "hold")


def _procs_under(folder: Path) -> list[int]:
    """PIDs of the processes whose working folder lies in ``folder`` (the jobs' children and grandchildren)."""
    out = []
    root = str(folder.resolve())
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                cwd = os.readlink(p / "cwd")
            except OSError:
                continue
            if cwd == root or cwd.startswith(root + "/"):
                out.append(int(p.name))
    return out


def test_sim_sweep_passed_failed_undefined(tmp_path: Path, capsys: Any) -> None:
    d = _e2e_project(tmp_path, E2E_FEATURE)
    out = tmp_path / "out"
    assert main(["run", str(d), "--target", "sim", "-o", str(out), "-j", "2", "--timeout", "300"]) == 1
    s = json.loads((out / "summary.json").read_text())
    by_line = {j["line"]: j for j in s["jobs"]}
    assert {k: v["status"] for k, v in by_line.items()} == {2: "passed", 6: "failed", 10: "undefined"}
    assert by_line[6]["clause"]["hook"] == "at_configuration"
    assert isinstance(by_line[6]["clause"]["measured"], float) and by_line[6]["clause"]["measured"] > 0.5
    assert by_line[10]["reason"].startswith("open_door: ")  # the world's reason
    # margins: the failed clause's is its bound minus what it measured; passed ≥ 0 > failed; undefined: none
    far = by_line[6]["clause"]
    assert by_line[6]["margin"] == pytest.approx(far["bound"] - far["measured"]) and by_line[6]["margin_norm"] < 0
    assert by_line[6]["margin_unit"] == "rad" and by_line[6]["margin_norm"] == pytest.approx(far["margin_norm"])
    assert by_line[2]["margin_norm"] >= 0 and by_line[2]["margin_unit"] in ("rad", "rad/s")
    assert by_line[10]["margin_norm"] is None
    root = ET.parse(out / "junit.xml").getroot()
    types = {c.get("line"): [f.get("type") for f in c.findall("failure")] for c in root.iter("testcase")}
    assert types == {"2": [], "6": ["failed"], "10": ["undefined"]}
    props = {c.get("line"): {p.get("name"): p.get("value") for p in c.iter("property")} for c in root.iter("testcase")}
    assert props["6"]["margin_clause"] == "at_configuration" and float(props["6"]["margin_norm"]) < 0
    assert float(props["2"]["margin_norm"]) >= 0 and "margin" not in props["10"]
    result = json.loads((out / "jobs" / f"{by_line[10]['key']}.json").read_text())
    # behave said failed: mapped; the Then after the undefined behaviour is undefined too (every step runs)
    assert [st["status"] for st in result["steps"]] == ["undefined", "undefined"]
    assert "<svg" not in (out / "index.html").read_text()  # one small row a scenario; the plots are on its page
    assert "q_joint_1" in (out / by_line[6]["page"]).read_text()  # the failed clause's joint positions, plotted
    assert _procs_under(out) == []


def test_ctrl_c_stops_every_child_keeps_finished_and_resume_skips_them(tmp_path: Path) -> None:
    d = _e2e_project(tmp_path, SLOW_FEATURE)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "exsce.bdd.cli", "run", str(d), "--target", "sim", "-o", str(out), "-j", "3"]
    env = {**os.environ, "EXSCE_TEST_WAIT_S": "120"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            results = list((out / "jobs").glob("*.json")) if (out / "jobs").is_dir() else []
            sleeping = [p for p in _procs_under(out) if _cmdline(p).startswith("sleep")]
            if len(results) == 1 and len(sleeping) == 2:
                break
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.2)
        else:
            pytest.fail("the quick job did not finish while the slow ones wait")
        finished = results[0]
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
        _, err = proc.communicate(timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert code == 130, err
    assert "interrupted, 2 not run" in err
    assert _procs_under(out) == []  # children and their grandchildren are gone
    assert [p.name for p in (out / "jobs").glob("*.json")] == [finished.name]
    s = json.loads((out / "summary.json").read_text())
    assert s["counts"]["total"] == 1 and s["counts"]["passed"] == 1
    before = finished.read_bytes(), finished.stat().st_mtime_ns
    env["EXSCE_TEST_WAIT_S"] = "0.1"
    again = subprocess.run([*cmd, "--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert again.stdout.count("(resumed)") == 1
    assert (finished.read_bytes(), finished.stat().st_mtime_ns) == before  # not run again
    assert json.loads((out / "summary.json").read_text())["counts"]["passed"] == 3
    assert _procs_under(out) == []


def _cmdline(pid: int) -> str:
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def test_timeout_stops_the_job_and_reports_an_error(tmp_path: Path) -> None:
    feature = "Feature: waits\n  Scenario: waits too long\n    Given the scenario waits\n"
    d = _e2e_project(tmp_path, feature)
    out = tmp_path / "out"
    env = {**os.environ, "EXSCE_TEST_WAIT_S": "120"}
    cmd = [sys.executable, "-m", "exsce.bdd.cli", "run", str(d), "--target", "sim", "-o", str(out), "--timeout", "4"]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert [j["status"] for j in s["jobs"]] == ["error"]
    assert s["jobs"][0]["reason"].startswith("timed out after 4 s")
    assert _procs_under(out) == []


@pytest.mark.parametrize("workers", ["fork", "process"])
def test_ray_executor_runs_a_small_sweep(tmp_path: Path, workers: str) -> None:
    """On actors holding a fork server (--workers fork), or as tasks each starting an interpreter (process)."""
    pytest.importorskip("ray", reason='Ray is not installed (pip install "exsce[ray]")')
    d = _e2e_project(tmp_path, SLOW_FEATURE.split("\n\n")[0] + "\n\n" + E2E_FEATURE.split("\n\n")[1])
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "exsce.bdd.cli", "run", str(d), "--target", "sim", "-o", str(out), "--executor", "ray"]
    r = subprocess.run([*cmd, "--workers", workers], capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr  # one passes, one fails
    s = json.loads((out / "summary.json").read_text())
    assert sorted(j["status"] for j in s["jobs"]) == ["failed", "passed"]
    assert all((out / "jobs" / f"{j['key']}.json").is_file() for j in s["jobs"])
    assert _procs_under(out) == []


def test_children_cache_their_bytecode_under_the_build_cache(tmp_path: Path, monkeypatch: Any) -> None:
    from exsce.bdd.run.executor import child_env

    job = Job(str(tmp_path / "f.feature"), 3, "s", "sim", str(tmp_path / "b.run.json"), None, "", str(tmp_path / "c"))
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    monkeypatch.delenv("PYTHONPYCACHEPREFIX", raising=False)
    env = child_env(job)
    assert "PYTHONDONTWRITEBYTECODE" not in env
    assert env["PYTHONPYCACHEPREFIX"] == str(tmp_path / "c" / "pycache")
    monkeypatch.delenv("PYTHONDONTWRITEBYTECODE")
    assert "PYTHONPYCACHEPREFIX" not in child_env(job)  # a caller that writes bytecode keeps its own setting
