"""URDF input reaches the tree index directly (issue 25, item 4): the same model, warnings, errors and generated
files as through its JSON-LD translation, rdflib and the graph index (``load_model(via_graph=True)``, what
``exsce-gen validate --urdf`` runs with the SHACL shapes)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from unittest import mock

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import exsce.cli
from exsce.errors import ModelError
from exsce.model import LoadResult, load_model
from exsce.model.urdf_writer import model_to_urdf

from conftest import reference
from strategies import floating_models, mimic_models, robot_models

DATA = Path(__file__).resolve().parent / "data"
#: examples of the broken-URDF comparison; EXSCE_URDF_HUNT=600 hunts longer
HUNT = int(os.environ.get("EXSCE_URDF_HUNT", "60"))
SLOW_MODULES = {"rdflib", "pyshacl", "exsce.model.jsonld_loader", "exsce.model.graph_index", "exsce.model.shacl"}


def _outcome(path: Path, via_graph: bool, **options: object) -> tuple[str, object, object]:
    """("ok", repr of the model, rendered warnings) or ("error", rendered problems, None)."""
    try:
        result = load_model(urdf=path, via_graph=via_graph, **options)  # type: ignore[arg-type]
    except ModelError as exc:
        return "error", exc.render(), None
    return "ok", (repr(result.model), result.model.sources), [w.render() for w in result.warnings]


def assert_same_routes(path: Path, **options: object) -> tuple[str, object, object]:
    direct = _outcome(path, False, **options)
    graph = _outcome(path, True, **options)
    assert direct == graph, (path.name, options)
    return direct


OPTIONS = st.fixed_dictionaries(
    {},
    optional={
        "strict": st.booleans(),
        "allow_nonphysical_inertia": st.booleans(),
        "floating_base": st.booleans(),
        "mimic": st.sampled_from(["constraint", "independent"]),
    },
)
MODELS = robot_models(random_limits=True) | mimic_models(max_joints=8) | floating_models(max_joints=6)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(MODELS, OPTIONS)
def test_random_urdfs_give_the_same_model_both_ways(tmp_path_factory, model, options) -> None:
    path = tmp_path_factory.mktemp("u") / "random.urdf"
    path.write_text(model_to_urdf(model), encoding="utf-8")
    if options.get("floating_base") and any(j.type.value == "floating" for j in model.joints):
        options = {**options, "floating_base": False}
    kind, _, _ = assert_same_routes(path, **options)
    assert kind == "ok" or options.get("strict"), "a random valid tree failed to load"


#: What a number of a random URDF becomes: signed zeros, negatives (limits, masses), huge (axes), tiny, not finite.
NUMBERS = ["-0.0", "0", "-1", "-1e-3", "1e200", "-1e200", "1.7e308", "1e-320", "nan", "inf", "x", "", "1 2"]
ELEMENTS = ("inertial", "limit", "axis", "mass", "inertia", "origin", "mimic", "parent", "child")
NUMBER = re.compile(r'(?<=")-?\d[\d.eE+-]*(?=["\s])')


@st.composite
def broken_urdfs(draw: st.DrawFn) -> str:
    """A random tree's URDF with a few numbers replaced, elements removed or names made to collide."""
    text = model_to_urdf(draw(robot_models(max_joints=5, random_limits=True) | mimic_models(max_joints=5)))
    for _ in range(draw(st.integers(1, 4))):
        what = draw(st.sampled_from(["number", "number", "element", "name"]))
        if what == "number":
            spots = list(NUMBER.finditer(text))
            if spots:
                m = draw(st.sampled_from(spots))
                text = text[: m.start()] + draw(st.sampled_from(NUMBERS)) + text[m.end() :]
        elif what == "element":
            tag = draw(st.sampled_from(ELEMENTS))
            spans = list(re.finditer(rf"<{tag}\b.*?(/>|</{tag}>)", text, re.S))
            if spans:
                m = draw(st.sampled_from(spans))
                text = text[: m.start()] + text[m.end() :]
        else:  # a link or joint renamed to another entity's name, or to a name the export derives (-com, -root)
            names = re.findall(r'name="([^"]+)"', text)
            old = draw(st.sampled_from(names))
            new = draw(st.sampled_from([*names, f"{names[1]}-com", f"{names[1]}-root", "model", "a b/c%"]))
            text = text.replace(f'"{old}"', f'"{new}"', draw(st.integers(1, 3)))
    return text


@settings(
    max_examples=HUNT,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(broken_urdfs(), OPTIONS)
def test_broken_urdfs_give_the_same_errors_and_warnings_both_ways(tmp_path_factory, text, options) -> None:
    path = tmp_path_factory.mktemp("b") / "broken.urdf"
    path.write_text(text, encoding="utf-8")
    assert_same_routes(path, **options)


SHIPPED = sorted((DATA / "broken").glob("*.urdf")) + sorted((DATA / "urdf").glob("*.urdf"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
@pytest.mark.parametrize(
    "options", [{}, {"allow_nonphysical_inertia": True}, {"strict": True}, {"name": "renamed"}], ids=str
)
def test_shipped_urdfs_give_the_same_outcome_both_ways(path: Path, options: dict) -> None:
    assert_same_routes(path, **options)


@pytest.mark.parametrize(
    "name",
    [
        "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf",
        "GEN3-7DOF-NOVISION_V12_revolute-variant.urdf",
        "GEN3_URDF_V12.urdf",
    ],
)
def test_reference_gen3_urdfs_give_the_same_model_both_ways(name: str) -> None:
    kind, _, _ = assert_same_routes(reference("kinova_gen3", name))
    assert kind == "ok"
    assert_same_routes(reference("kinova_gen3", name), snap=1e-4, planar_base=True)


def test_public_urdfs_with_accepted_nonphysical_inertias_warn_once() -> None:
    """The graph index no longer repeats, in graph terms (``rob:base-inertia``), what the URDF reader accepted."""
    from conftest import example_robot

    path = example_robot("anymal_b_simple_description/robots/anymal.urdf")
    kind, _, warnings = assert_same_routes(path, allow_nonphysical_inertia=True)
    assert kind == "ok" and isinstance(warnings, list)
    assert not [w for w in warnings if "rob:" in w], warnings
    assert [w for w in warnings if "link 'base'" in w and "triangle inequality" in w]


def test_graph_only_checks_now_run_on_the_urdf() -> None:
    """What only the JSON-LD graph caught before (a negative velocity limit, an axis whose length overflows) is
    caught by the URDF reader, in the URDF's words, on both routes."""
    inertial = '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'

    def robot(joint_inner: str) -> str:
        return (
            f'<robot name="r"><link name="a">{inertial}</link><link name="b">{inertial}</link>'
            f'<joint name="j" type="revolute"><parent link="a"/><child link="b"/>{joint_inner}</joint></robot>'
        )

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "r.urdf"
        path.write_text(robot('<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="-2" velocity="1"/>'))
        kind, message, _ = assert_same_routes(path)
        assert kind == "error" and "joint 'j': <limit effort=\"-2\">: the maximum effort must not be negative" in str(
            message
        )
        path.write_text(robot('<axis xyz="1.7e308 1.7e308 0"/><limit lower="-1" upper="1" effort="2" velocity="1"/>'))
        kind, _, _ = assert_same_routes(path)
        model = load_model(urdf=path).model
        assert kind == "ok" and model.joints[0].axis == pytest.approx((2**-0.5, 2**-0.5, 0.0), abs=1e-15)


# --- exsce-gen: the generated files, the routes taken ---------------------------------------------------------------


def _forced_route(via_graph: bool) -> Callable[..., LoadResult]:
    """:func:`load_model` taking the given URDF route whatever it is asked for, and checking that it did."""

    def load(*args: object, **options: object) -> LoadResult:
        result = load_model(*args, **{**options, "via_graph": via_graph})  # type: ignore[arg-type]
        assert callable(result._graph) is not via_graph  # the direct route builds the graph on demand only
        return result

    return load


def _generate(argv: list[str], out: Path, via_graph: bool) -> tuple[int, str, dict[str, bytes]]:
    """Exit status, standard error (``out`` written as OUT) and the files of ``exsce-gen ARGV -o OUT``."""
    patched = mock.patch.object(exsce.cli, "load_model", _forced_route(via_graph))
    err = io.StringIO()
    with patched, contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = exsce.cli.main([*argv, "-o", str(out)])
    files = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    return code, err.getvalue().replace(str(out), "OUT"), files


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(robot_models(max_joints=8, random_limits=True) | mimic_models(max_joints=6), st.sampled_from(["print", "sim"]))
def test_generated_projects_are_byte_identical_both_ways(tmp_path_factory, model, target) -> None:
    tmp = tmp_path_factory.mktemp("g")
    urdf = tmp / "random.urdf"
    urdf.write_text(model_to_urdf(model), encoding="utf-8")
    if target == "sim" and (model.mimic_joints() or any(b.inertia is None for b in model.bodies[1:])):
        target = "print"
    argv = ["--target", target, "--urdf", str(urdf), "-q"]
    direct = _generate(argv, tmp / "direct", False)
    graph = _generate(argv, tmp / "graph", True)
    assert direct == graph
    assert (direct[0] == 0 and len(direct[2]) > 10) or (direct[0] == 2 and not model.dof)  # print wants a DoF


def test_gen3_urdf_projects_are_byte_identical_both_ways(tmp_path: Path) -> None:
    urdf = reference("kinova_gen3", "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf")
    for target in ("print", "sim", "kinova_gen3"):
        argv = ["--target", target, "--urdf", str(urdf), "--snap-angles", "1e-4"]
        direct = _generate(argv, tmp_path / f"d-{target}", False)
        graph = _generate(argv, tmp_path / f"g-{target}", True)
        assert direct[0] == 0 and len(direct[2]) > 10 and direct == graph, target


def _modules_after(args: list[str], cwd: Path) -> tuple[int, set[str], str]:
    code = (
        "import sys, json\nfrom exsce.cli import main\n"
        f"rc = main({args!r})\nprint(json.dumps(sorted(sys.modules)))\nsys.exit(rc)"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)
    return proc.returncode, set(json.loads(proc.stdout.splitlines()[-1])), proc.stderr


def test_generate_from_urdf_skips_rdflib_and_validate_runs_the_shapes(tmp_path: Path) -> None:
    urdf = str(DATA / "broken" / "urdf_valid.urdf")
    code, loaded, err = _modules_after(["--target", "print", "--urdf", urdf, "-o", "out"], tmp_path)
    assert code == 0, err
    assert not SLOW_MODULES & loaded, SLOW_MODULES & loaded
    code, loaded, err = _modules_after(["validate", "--urdf", urdf], tmp_path)
    assert code == 0, err
    assert loaded >= SLOW_MODULES  # the JSON-LD graph, its index and the SHACL shapes


@pytest.mark.parametrize("path", sorted((DATA / "broken").glob("urdf_*.urdf")), ids=lambda p: p.name)
def test_bad_urdfs_fail_alike_in_generate_and_validate(path: Path, tmp_path: Path) -> None:
    """Exit 2 with the same message (file, node, problem) whichever command reads the URDF."""
    runs = []
    out = tmp_path / "out"
    for argv in (["validate", "--urdf", str(path)], ["--target", "print", "--urdf", str(path), "-o", str(out)]):
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            code = exsce.cli.main(argv)
        runs.append((code, err.getvalue()))
    if runs[0][0] == 0:
        assert runs[1][0] == 0 and runs[0][1] == runs[1][1]
        return
    assert runs[0] == runs[1] and runs[0][0] == 2 and str(path) in runs[0][1]
    assert not out.exists()
