"""exsce-bdd run: job expansion, bad inputs, floor-plan variants, the local and Ray executors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main
from exsce.bdd.run.jobs import plan_sweep, write_sweep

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
    (d / "steps" / "s.py").write_text("from behave import step\n\n@step('a step')\n@step('a step {n}')\ndef s(c, **k):\n    pass\n")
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
        (line, t, w) for line, _ in FEATURE_LINES for t in ("sim", "mujoco") for w in ("two.world.json", "other.world.json")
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
