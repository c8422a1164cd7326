"""exsce-bdd search: the search space (distributions, pointers, every bound just inside and outside), the
proposers (seeded, a planted weakness), the point files, bad input (exit 2, nothing written), and one real search
end to end on the shipped kitchen (sim): it finds a failure, the written failure reruns with ``exsce-bdd run`` and
fails with the same clause and margin, a resumed search equals an uninterrupted one byte for byte.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exsce.bdd.cli import main
from exsce.bdd.search.optimiser import Proposer
from exsce.bdd.search.points import load_base, point_files, resolve
from exsce.bdd.search.space import (
    LIMIT,
    MAX_CHOICES,
    MAX_PARAMETERS,
    Distribution,
    binding_parameters,
    merge,
    parse_distribution,
    parse_parameter,
)
from exsce.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "examples" / "kitchen"


# --- distributions ------------------------------------------------------------------------------------------


def test_quantiles_of_each_distribution() -> None:
    u = parse_distribution("uniform(-1, 3)", "t")
    assert [u.value(x) for x in (0.0, 0.25, 1.0)] == [-1.0, 0.0, 3.0]
    i = parse_distribution("int(2, 5)", "t")  # 4 values, a quarter of [0, 1] each
    assert [i.value(x) for x in (0.0, 0.2499, 0.25, 0.99, 1.0)] == [2.0, 2.0, 3.0, 5.0, 5.0]
    c = parse_distribution("choice(0.1, 0.2, 0.3)", "t")
    assert [c.value(x) for x in (0.0, 0.34, 0.5, 1.0)] == [0.1, 0.2, 0.2, 0.3]
    n = parse_distribution("normal(1, 2)", "t")  # bounded at ±3 std
    assert n.args == (1.0, 2.0, -5.0, 7.0)
    assert n.value(0.5) == pytest.approx(1.0) and n.value(0.0) == pytest.approx(-5.0) and n.value(1.0) == 7.0
    phi1, phi3 = 0.8413447460685429, 0.9986501019683699  # the standard normal's CDF at 1 and 3 (tables)
    assert n.value((phi1 - (1 - phi3)) / (2 * phi3 - 1)) == pytest.approx(3.0, abs=1e-9)  # mean + 1 std
    assert parse_distribution("normal(0.5, 0)", "t").value(0.9) == 0.5
    assert u.value(-3.0) == -1.0 and u.value(7.0) == 3.0  # outside [0, 1]: clipped


@pytest.mark.parametrize(
    ("text", "ok"),
    [
        ("uniform(0, 1e-9)", True),
        ("uniform(1, 1)", False),  # low must be below high
        (f"uniform(-{LIMIT:g}, {LIMIT:g})", True),
        (f"uniform(0, {LIMIT * 1.000001:.9g})", False),
        ("uniform(0, inf)", False),
        ("uniform(0, nan)", False),
        ("uniform(0)", False),
        ("int(0, 1)", True),
        ("int(0.5, 2)", False),
        (f"int(0, {MAX_CHOICES - 1})", True),  # MAX_CHOICES values
        (f"int(0, {MAX_CHOICES})", False),
        ("normal(0, 0)", True),
        ("normal(0, -1e-12)", False),
        ("normal(0, 1, -1, 1)", True),
        ("normal(0, 1, 0.1, 1)", False),  # the mean outside its bounds
        ("normal(0, 1, -1)", False),
        ("choice(3)", True),
        ("choice()", False),
        ("choice(" + ", ".join(["1"] * MAX_CHOICES) + ")", True),
        ("choice(" + ", ".join(["1"] * (MAX_CHOICES + 1)) + ")", False),
        ("gauss(0, 1)", False),
        ("uniform(a, b)", False),
    ],
)
def test_distribution_bounds(text: str, ok: bool) -> None:
    if ok:
        assert isinstance(parse_distribution(text, "--param"), Distribution)
    else:
        with pytest.raises(UsageError, match=r"--param: "):
            parse_distribution(text, "--param")


def test_parameters_from_the_command_line_and_the_binding() -> None:
    p = parse_parameter("/objects/k:cup/position/0=uniform(-0.6, -0.3)", "--param")
    assert (p.scope, p.path, p.dist.args) == ("binding", ("objects", "k:cup", "position", "0"), (-0.6, -0.3))
    w = parse_parameter("world:/objects/table-1/pose/rpy/2=normal(0, 0.1)", "--param")
    assert (w.scope, w.path[:2]) == ("world", ("objects", "table-1"))
    v = parse_parameter("variation:kitchen.shape.width", "--param")
    assert (v.scope, v.path, v.dist) == ("variation", ("kitchen.shape.width",), None)
    assert parse_parameter("/a~1b/c~0d=int(0, 3)", "x").path == ("a/b", "c~d")  # RFC 6901 escapes
    for bad in ("objects/x=uniform(0, 1)", "/=uniform(0, 1)", "/a", "variation:1bad=uniform(0, 1)"):
        with pytest.raises(UsageError):
            parse_parameter(bad, "--param")
    doc = {"search": {"/a/0": "uniform(0, 1)", "variation:kitchen.shape.width": None}}
    from_binding = binding_parameters(doc, "b.run.json")
    assert [p.name for p in from_binding] == ["/a/0", "variation:kitchen.shape.width"]
    cli = [parse_parameter("/a/0=uniform(0, 2)", "--param"), parse_parameter("/b=int(0, 1)", "--param")]
    merged = merge(from_binding, cli)  # the command line's /a/0 replaces the binding's, /b comes last
    assert [(p.name, p.dist.args if p.dist else None) for p in merged] == [
        ("/a/0", (0.0, 2.0)),
        ("variation:kitchen.shape.width", None),
        ("/b", (0.0, 1.0)),
    ]
    many = [parse_parameter(f"/x/{k}=uniform(0, 1)", "--param") for k in range(MAX_PARAMETERS + 1)]
    assert len(merge([], many[:MAX_PARAMETERS])) == MAX_PARAMETERS
    with pytest.raises(UsageError, match=f"at most {MAX_PARAMETERS}"):
        merge([], many)
    with pytest.raises(UsageError, match="nothing to search"):
        merge([], [])
    with pytest.raises(UsageError, match=r"search\.x: a distribution as text"):
        binding_parameters({"search": {"x": 3}}, "b.run.json")


@settings(max_examples=300, deadline=None)
@given(
    st.text(max_size=80) | st.from_regex(r"(world:|variation:)?/?[a-z/0-9~.]{0,12}=?[a-z]{0,8}\(?[-0-9., e]{0,20}\)?")
)
def test_any_parameter_text_parses_or_is_a_usage_error(text: str) -> None:
    try:
        p = parse_parameter(text, "--param")
    except UsageError as exc:
        assert exc.problems and all(q.message for q in exc.problems)
        return
    assert p.scope in ("binding", "world", "variation") and p.path
    if p.dist is not None:
        for u in (0.0, 0.5, 1.0):
            assert math.isfinite(p.value(u))


# --- places in the binding, the world and the floor plan -----------------------------------------------------


def test_places_are_checked_against_the_binding_world_and_variation() -> None:
    base = load_base(KITCHEN / "kitchen.run.json")
    good = [
        parse_parameter("/objects/k:obj-cup/position/0=uniform(-1, 0)", "--param"),
        parse_parameter("world:/objects/table-1/pose/rpy/2=uniform(-0.2, 0.2)", "--param"),
        parse_parameter("/tolerances/near=uniform(0.01, 0.03)", "--param"),  # an existing key of an object
        parse_parameter("/controllers/reach/pose_speed=uniform(0.1, 0.3)", "--param"),  # a new key (the ramp speed)
        parse_parameter("variation:kitchen.shape.width", "--param"),
    ]
    params = resolve(good, base)
    assert params[-1].dist == Distribution("uniform", (3.8, 4.6))  # the variation's own distribution
    bad = {
        "/objects/k:nothing/position/0=uniform(0, 1)": "has no key 'k:nothing'",
        "/objects/k:obj-cup/position/3=uniform(0, 1)": "has no element '3'",
        "/binding=uniform(0, 1)": "leads to str",
        "/objects/k:obj-cup/position=uniform(0, 1)": "leads to list",
        "world:/objects/nothing/pose/xyz/0=uniform(0, 1)": "has no element 'nothing'",
        "variation:kitchen.shape.depth": "varies no such attribute",
    }
    for spec, why in bad.items():
        with pytest.raises(UsageError, match=why):
            resolve([parse_parameter(spec, "--param")], base)
    twice = [good[0], good[0]]
    with pytest.raises(UsageError, match="given twice"):
        resolve(twice, base)


def test_point_files_set_the_values_and_stay_in_their_folder(tmp_path: Path) -> None:
    base = load_base(KITCHEN / "kitchen.run.json")
    params = resolve(
        [
            parse_parameter("/objects/k:obj-cup/position/1=uniform(0.2, 0.9)", "--param"),
            parse_parameter("world:/robot/pose/xyz/0=uniform(-0.6, -0.4)", "--param"),
            parse_parameter("variation:kitchen.shape.width", "--param"),
        ],
        base,
    )
    files = point_files(base, params, [0.55, -0.45, 4.2], "p00003", tmp_path / "points")
    assert sorted(files) == ["p00003.floorplan", "p00003.run.json", "p00003.world.json"]
    binding = json.loads(files["p00003.run.json"])
    assert binding["objects"]["k:obj-cup"]["position"] == [-0.45, 0.55, 0.78]
    assert binding["world"] == "p00003.world.json" and "variants" not in binding and "search" not in binding
    world = json.loads(files["p00003.world.json"])
    assert world["robot"]["pose"]["xyz"][0] == -0.45
    plan = world["floorplan"]
    assert plan in files and "/" not in plan and "width=4.2 m" in files[plan].replace("4.2000", "4.2")
    for name in files:
        assert (tmp_path / "points" / name).resolve().parent == (tmp_path / "points").resolve()
    again = point_files(base, params, [0.55, -0.45, 4.2], "p00003", tmp_path / "points")
    assert again == files  # deterministic


# --- the proposers -------------------------------------------------------------------------------------------


def _planted(u: list[float]) -> float:
    """A margin whose failing region is a disc of radius 0.08 (2 % of the unit square) at (0.83, 0.21)."""
    return float(math.hypot(u[0] - 0.83, u[1] - 0.21) - 0.08)


def _found(method: str, seed: int, budget: int = 40, batch: int = 4) -> bool:
    p = Proposer(method, 2, seed, budget)
    hit = False
    for _ in range(budget // batch):
        pts = p.ask(batch)
        margins = [_planted(x) for x in pts]
        hit |= any(m < 0 for m in margins)
        p.tell(margins)
    return hit


def test_proposers_are_seeded_and_tpe_finds_a_planted_weakness() -> None:
    a, b = Proposer("tpe", 3, 7, 20), Proposer("tpe", 3, 7, 20)
    for _ in range(3):
        pa, pb = a.ask(4), b.ask(4)
        assert pa == pb and all(0.0 <= x <= 1.0 for pt in pa for x in pt)
        a.tell([sum(pt) for pt in pa])
        b.tell([sum(pt) for pt in pb])
    assert Proposer("sobol", 2, 1, 8).ask(4) != Proposer("sobol", 2, 2, 8).ask(4)
    one = Proposer("cmaes", 1, 0, 8).ask(4)  # one parameter: CMA-ES searches two coordinates, reports one
    assert all(len(pt) == 1 for pt in one)
    found = {m: sum(_found(m, s) for s in range(10)) for m in ("tpe", "sobol")}
    assert found["tpe"] >= 9, found  # measured: tpe 10/10, cmaes 8/10, sobol 6/10, random 5/10 (budget 40)
    assert found["sobol"] < found["tpe"], found


def test_a_failed_evaluation_is_told_as_such() -> None:
    p = Proposer("tpe", 2, 0, 12)
    for _ in range(3):
        pts = p.ask(4)
        p.tell([None, *(_planted(x) for x in pts[1:])])
    assert len(p.study.trials) == 12 and sum(t.state.name == "FAIL" for t in p.study.trials) == 3


# --- bad input: exit 2, nothing written ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--param", "/objects/k:nope/position/0=uniform(0, 1)"], "has no key 'k:nope'"),
        (["--param", "/objects/k:obj-cup/position/0=uniform(1, 0)"], "low 1 must be below high 0"),
        (["--budget", "0"], "--budget 0: from 1 to"),
        (["--budget", "100001"], "--budget 100001: from 1 to"),
        (["--method", "annealing"], "--method annealing: one of"),
        (["--batch", "257"], "--batch 257"),
        (["--seed", "-1"], "--seed -1"),
        (["--time-budget", "0"], "--time-budget 0"),
        (["-n", "reach"], "a search evaluates one scenario, 6 selected"),
    ],
)
def test_bad_search_input_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    out = tmp_path / "out"
    argv = ["search", str(KITCHEN / "kitchen.bdd"), "--binding", str(KITCHEN / "kitchen.run.json")]
    argv += ["--target", "sim", "-o", str(out)]
    argv += extra if "-n" in extra else [*extra, "-n", "reach -- 1$"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


# --- end to end: the shipped kitchen's reach, on sim -----------------------------------------------------------


def _search(out: Path, cache: Path, budget: int, *extra: str) -> int:
    argv = ["search", str(KITCHEN / "kitchen.bdd"), "--binding", str(KITCHEN / "kitchen.run.json")]
    argv += ["--target", "sim", "-n", "reach -- 1$", "--budget", str(budget), "--seed", "3", "-j", "2"]
    return main([*argv, "--cache-dir", str(cache), "-q", "-o", str(out), *extra])


def test_search_finds_a_failure_that_reruns_and_resumes_identically(tmp_path: Path) -> None:
    """The binding's "search" space (the cup's x, y over and beyond the table) on the reach from cfg-home: the
    far side of the table is out of the arm's reach, so *is near* fails there."""
    cache = tmp_path / "cache"
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert _search(whole, cache, 8) == 1  # failures found: exit 1
    doc = json.loads((whole / "search.json").read_text())
    evals = doc["evaluations"]
    assert len(evals) == 8 and doc["failures"] and doc["method"] == "tpe"
    for e in evals:  # the sign of every margin agrees with the verdict
        assert e["status"] in ("passed", "failed") and np.isfinite(e["margin_norm"]), e
        assert (e["margin_norm"] >= 0) == (e["status"] == "passed"), e
    worst = doc["failures"][0]
    row = next(e for e in evals if e["name"] == worst)
    assert row["margin_norm"] == min(e["margin_norm"] for e in evals)
    assert (whole / "failures" / f"{worst}.run.json").is_file() and (whole / "failures.csv").read_text().count(
        "\n"
    ) == len(doc["failures"]) + 1
    assert (whole / "margin.svg").read_text().startswith("<svg") and "<circle" in (whole / "marginals.svg").read_text()
    assert worst in (whole / "search.html").read_text()
    x0, x1 = doc["failure_region"]["/objects/k:obj-cup/position/1"]
    assert 0.2 <= x0 <= x1 <= 0.9

    # the failure, rerun by `exsce-bdd run` from its binding file: the same clause fails with the same margin
    rerun = tmp_path / "rerun"
    argv = ["run", str(KITCHEN / "kitchen.bdd"), "--binding", str(whole / "failures" / f"{worst}.run.json")]
    assert main([*argv, "--target", "sim", "-n", "reach -- 1$", "--cache-dir", str(cache), "-q", "-o", str(rerun)]) == 1
    job = json.loads((rerun / "summary.json").read_text())["jobs"][0]
    assert job["status"] == "failed" and job["clause"]["hook"] == row["clause"]
    assert job["margin_norm"] == pytest.approx(row["margin_norm"], rel=1e-12)

    # interrupted after 4 evaluations (a budget of 4), resumed to 8: the same points, the same files
    assert _search(part, cache, 4) in (0, 1)
    if importlib.util.find_spec("ray") is not None:  # the same 4 on Ray (the test extra has it): the same file
        on_ray = tmp_path / "ray"
        assert _search(on_ray, cache, 4, "--executor", "ray") in (0, 1)
        assert (on_ray / "search.json").read_bytes() == (part / "search.json").read_bytes()
    done = sorted((part / "jobs").glob("*.json"))
    stamps = {p.name: p.stat().st_mtime_ns for p in done}
    assert _search(part, cache, 8, "--resume") == 1
    assert {p.name: p.stat().st_mtime_ns for p in done} == stamps  # the first four were not run again
    assert (part / "search.json").read_bytes() == (whole / "search.json").read_bytes()
    assert (part / "failures.csv").read_bytes() == (whole / "failures.csv").read_bytes()
    assert (part / "marginals.svg").read_bytes() == (whole / "marginals.svg").read_bytes()


def test_a_point_is_judged_by_its_clauses_after_the_givens() -> None:
    from exsce.bdd.search.run import Evaluation, _judge

    def result(status: str, *clauses: dict) -> dict:
        return {"status": status, "reason": "r", "record": {"clauses": list(clauses)}}

    given = {"hook": "located_at", "status": "passed", "margin_norm": 0.01, "margin": 0.001, "given": True}
    near = {"hook": "is_near", "status": "passed", "margin_norm": 0.4, "margin": 0.008, "margin_unit": "m"}
    ev = Evaluation(0, [0.5], [0.1], "p00000", "points/p00000.run.json")
    _judge(ev, [result("passed", given, near)])
    assert (ev.status, ev.margin_norm, ev.clause) == ("passed", 0.4, "is_near")  # the Given's 0.01 is not it
    outside = {**given, "status": "failed", "margin_norm": -0.2}
    ev = Evaluation(1, [0.5], [0.1], "p00001", "points/p00001.run.json")
    _judge(ev, [result("failed", outside, near)])
    assert (ev.status, ev.margin_norm) == ("infeasible", None)
    far = {**near, "status": "failed", "margin_norm": -3.0}
    ev = Evaluation(2, [0.5], [0.1], "p00002", "points/p00002.run.json")
    _judge(ev, [result("passed", given, near), result("failed", given, far)])  # two targets: the worse decides
    assert (ev.status, ev.margin_norm) == ("failed", -3.0)
    ev = Evaluation(3, [0.5], [0.1], "p00003", "points/p00003.run.json")
    _judge(ev, [result("failed", given)])  # a step failed, no clause measured it
    assert (ev.status, ev.margin_norm) == ("failed", -1.0)
    ev = Evaluation(4, [0.5], [0.1], "p00004", "points/p00004.run.json")
    _judge(ev, [result("undefined", given), None])
    assert (ev.status, ev.margin_norm) == ("error", None)
