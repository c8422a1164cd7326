"""Start-up of ``exsce-gen`` (issue 14, item 4): the pre-built index of the embedded model,
lazy imports on its path, and the fast JSON writer of the IR. The timing itself is
``benchmarks/startup_bench.py``; these tests check that the shortcuts change nothing."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from exsce.codegen.project import generate_project
from exsce.json_text import dumps_indent1
from exsce.model import load_model
from exsce.model.api import default_model_path, load_jsonld_model
from exsce.model.prebuilt import REBUILD_COMMAND, build_text, index_path, load_prebuilt

DEFAULT = default_model_path()


def test_prebuilt_index_matches_the_embedded_jsonld() -> None:
    """Rebuilt through rdflib and the graph index, the index is the committed file, byte for byte."""
    committed = index_path(DEFAULT).read_text(encoding="utf-8")
    assert build_text(DEFAULT) == committed, (
        f"{index_path(DEFAULT).name} is stale (the embedded JSON-LD or the model loader changed): "
        f"rebuild it with `{REBUILD_COMMAND}` and commit it"
    )


def test_embedded_model_comes_from_the_index_and_equals_the_jsonld_path() -> None:
    fast = load_model()
    slow = load_jsonld_model(DEFAULT)
    assert callable(fast._graph), "the embedded model was not loaded from its pre-built index"
    assert repr(fast.model) == repr(slow.model)  # repr: tells -0.0 from 0.0, 1 from 1.0
    assert fast.model.sources == slow.model.sources == (str(DEFAULT),)
    assert fast.warnings == slow.warnings
    # the graph is still there for whoever asks (parsed on demand)
    assert len(fast.graph.graph) == len(slow.graph.graph) > 0
    assert fast.graph.compact(fast.model.joints[0].iri) == "rob:joint_1"


def test_options_that_need_the_graph_bypass_the_index() -> None:
    assert not callable(load_model(shapes=True)._graph)
    assert not callable(load_model(root="base_link")._graph)
    assert callable(load_model(strict=True)._graph)  # no warnings recorded: strict changes nothing


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_generated_project_is_the_same_with_and_without_the_index(tmp_path: Path) -> None:
    fast, slow = load_model().model, load_jsonld_model(DEFAULT).model
    for target in ("print", "sim"):
        generate_project(fast, "rne", target, tmp_path / f"fast-{target}")
        generate_project(slow, "rne", target, tmp_path / f"slow-{target}")
        a, b = _tree(tmp_path / f"fast-{target}"), _tree(tmp_path / f"slow-{target}")
        assert len(a) > 20 and a == b, target


def test_a_modified_embedded_model_is_not_read_from_the_index(tmp_path: Path) -> None:
    model = tmp_path / DEFAULT.name
    shutil.copy(DEFAULT, model)
    shutil.copy(index_path(DEFAULT), index_path(model))
    assert load_prebuilt(model) is not None
    model.write_bytes(model.read_bytes().replace(b'"gen3"', b'"gen3b"', 1))
    assert load_prebuilt(model) is None
    index_path(model).unlink()
    assert load_prebuilt(model) is None


def _modules_after(args: list[str], tmp_path: Path) -> set[str]:
    code = (
        "import sys, json\nfrom exsce.cli import main\n"
        f"rc = main({args!r})\nprint(json.dumps(sorted(sys.modules)))\nsys.exit(rc)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


SLOW_MODULES = {"rdflib", "pyshacl", "exsce.model.jsonld_loader", "exsce.model.graph_index", "exsce.model.shacl"}


def test_print_target_of_the_embedded_model_imports_no_rdf_machinery(tmp_path: Path) -> None:
    loaded = _modules_after(["--target", "print", "-o", "out"], tmp_path)
    assert "exsce.codegen.project" in loaded
    assert not SLOW_MODULES & loaded
    assert "numpy" not in loaded, "numpy (~30 % of the start-up time) is imported on the print path again"
    # a model given as a file goes the full way (rdflib, SHACL), as before
    shutil.copy(DEFAULT, tmp_path / "robot.json")
    assert _modules_after(["--target", "print", "-o", "out2", "robot.json"], tmp_path) >= SLOW_MODULES
    assert (tmp_path / "out" / "main.c").read_bytes() == (tmp_path / "out2" / "main.c").read_bytes()


def test_numpy_free_inertia_and_identity_compose_give_numpys_numbers() -> None:
    """The plain-float paths used at start-up give the numbers the numpy code gave."""
    import numpy as np

    from exsce.model.index import Inertia, Pose, as_mat3, as_vec3

    rng = np.random.default_rng(14)
    for k in range(2000):
        scale = 10.0 ** rng.integers(-6, 2)
        c = rng.uniform(-1, 1, 3) * scale
        c[rng.integers(0, 3)] *= k % 2  # some exact zeros
        a = rng.uniform(-1, 1, (3, 3)) * 1e-3
        i = Inertia(float(rng.uniform(0.01, 5)), as_vec3(c), as_mat3(a @ a.T))
        cv = np.asarray(i.com)
        old = np.asarray(i.rotational) + i.mass * (float(cv @ cv) * np.eye(3) - np.outer(cv, cv))
        assert i.about_origin_rows() == tuple(tuple(float(v) for v in row) for row in old)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rot = np.where(rng.uniform(size=(3, 3)) < 0.2, -0.0, q)  # with signed zeros
        pose = Pose(tuple(tuple(float(v) for v in row) for row in rot), as_vec3(rng.normal(size=3) * scale))  # type: ignore[arg-type]
        assert repr(pose.compose(Pose())) == repr(Pose.from_matrix(pose.matrix() @ Pose().matrix()))


# --- the JSON writer -------------------------------------------------------------------

_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
)
_keys = st.text(max_size=6) | st.integers(-5, 5) | st.floats(allow_nan=False, width=16) | st.booleans() | st.none()
_json = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=5)
        | st.lists(st.floats(allow_nan=True), max_size=5)
        | st.tuples(inner, inner)
        | st.dictionaries(_keys, inner, max_size=5)
    ),
    max_leaves=40,
)


@settings(max_examples=150, deadline=None)
@given(_json)
def test_dumps_indent1_is_json_dumps_indent_1(value: object) -> None:
    assert dumps_indent1(value) == json.dumps(value, indent=1)


def test_dumps_indent1_edge_cases() -> None:
    class F(float):
        pass

    class S(str):
        pass

    class I(int):  # noqa: E742 - an int subclass on purpose
        pass

    cases = [
        [1.5, 2, 3.0],  # a float list that is not all floats
        [1.0, math.nan, -math.inf],
        ["a", 1],
        [F(0.1), F(2.0)],
        {S("k"): S("v"), "n": I(3), "t": (True, False, None)},
        {"e": [], "d": {}, "x": [[], [{}], [[1.0]]]},
        ['é€\n"\\', "\x00"],
        [-0.0, 1e300, 5e-324],
    ]
    for value in cases:
        assert dumps_indent1(value) == json.dumps(value, indent=1), value
    for bad in ([math.nan], {"a": math.inf}):
        try:
            json.dumps(bad, indent=1, allow_nan=False)
        except ValueError as exc:
            expected = str(exc)
        try:
            dumps_indent1(bad, allow_nan=False)
        except ValueError as exc:
            assert str(exc) == expected
        else:
            raise AssertionError("no error for a NaN with allow_nan=False")
    for bad_type in ([object()], {(1, 2): 3}):
        try:
            json.dumps(bad_type, indent=1)
        except TypeError as exc:
            expected = str(exc)
        try:
            dumps_indent1(bad_type)
        except TypeError as exc:
            assert str(exc) == expected
        else:
            raise AssertionError("no error for a value JSON cannot hold")
