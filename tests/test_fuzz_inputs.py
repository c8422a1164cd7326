"""Fuzzing every input language: a mutated input ends with exit 0 or 2, never a Python traceback.

Hypothesis mutates the shipped examples and test data (bytes, tokens and, for JSON, value types) of
each file kind and feeds them to the command that reads them, called in-process (fast): floor plans
v1/v2 (``exsce-env validate`` and, when valid, ``build`` of the mesh and map), variations (``exsce-env
vary``), worlds (``exsce-env world``), bindings (what ``exsce-bdd run`` and each of its jobs read:
``floorplan_variants`` and ``load_resolved``), search spaces (what ``exsce-bdd search`` reads first),
``.bdd``/``.scene`` text and BDD JSON-LD (``exsce-bdd validate``), JSON-LD robot models and URDF
(``exsce-gen validate``). No exception other than ``SystemExit`` may escape, stderr never holds
"Traceback", and a failed command leaves no output folder.
A failure prints hypothesis' falsifying example and its reproduce blob (``print_blob``).
``EXSCE_FUZZ_SCALE=20`` multiplies every kind's number of examples (a longer hunt; the suite runs 1).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exsce.bdd.cli import main as bdd_main
from exsce.cli import main as gen_main
from exsce.env.cli import main as env_main
from exsce.errors import ExsceError

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "examples" / "kitchen"
DATA = ROOT / "tests" / "data"
SCALE = float(os.environ.get("EXSCE_FUZZ_SCALE", "1"))


def call(main: Callable[[list[str]], int], argv: list[str]) -> tuple[int, str]:
    """Exit status and stderr of a command line run in-process (anything but SystemExit propagates)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, err.getvalue()


def expect_clean(code: int, err: str, out: Path | None = None) -> None:
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err, err
    if code == 2 and out is not None:
        assert not out.exists(), f"a failed command left {out}"


# --- how each kind is read ------------------------------------------------------------------------------------------
def run_plan(folder: Path, name: str) -> None:
    code, err = call(env_main, ["validate", str(folder / name)])
    expect_clean(code, err)
    if code == 0:  # the outputs whose numbers the geometry feeds (mesh triangulation, map raster)
        out = folder / "out"
        code, err = call(env_main, ["build", str(folder / name), "-o", str(out), "--only", "mesh", "--only", "map"])
        expect_clean(code, err, out)


def run_variation(folder: Path, name: str) -> None:
    out = folder / "out"
    argv = ["vary", str(folder / "kitchen.floorplan"), str(folder / name), "-n", "2", "-j", "1", "--attempts", "3"]
    code, err = call(env_main, [*argv, "-o", str(out)])
    expect_clean(code, err, out)


def run_world(folder: Path, name: str) -> None:
    out = folder / "out"
    code, err = call(env_main, ["world", str(folder / name), "-o", str(out)])
    expect_clean(code, err, out)


def run_binding(folder: Path, name: str) -> None:
    from exsce.bdd.run.binding import load_resolved
    from exsce.bdd.run.jobs import floorplan_variants

    floorplan_variants(folder / name, folder / "report")  # what `exsce-bdd run` reads before any job
    with contextlib.suppress(ExsceError):
        load_resolved(folder / name)  # what every job reads


def run_search_space(folder: Path, name: str) -> None:
    """What ``exsce-bdd search`` reads before any job: the binding's "search" space, checked against the binding,
    its world and variation, and the files of the space's centre."""
    from exsce.bdd.search.points import load_base, point_files, resolve
    from exsce.bdd.search.space import binding_parameters, merge

    with contextlib.suppress(ExsceError):
        base = load_base(folder / name)
        params = resolve(merge(binding_parameters(base.doc, name), []), base)
        files = point_files(base, params, [p.value(0.5) for p in params], "p00000", folder / "points")
        assert all("/" not in f and f.startswith("p00000") for f in files), sorted(files)


def run_bdd(folder: Path, name: str) -> None:
    target = "kitchen.bdd" if name.endswith(".scene") else name  # a scene is read through the story importing it
    code, err = call(bdd_main, ["validate", str(folder / target)])
    expect_clean(code, err)


def run_bdd_jsonld(folder: Path, name: str) -> None:
    code, err = call(bdd_main, ["validate", str(folder / "template.json"), str(folder / "variant.json")])
    expect_clean(code, err)


def run_model(folder: Path, name: str) -> None:
    code, err = call(gen_main, ["validate", str(folder / name)])
    expect_clean(code, err)


def run_urdf(folder: Path, name: str) -> None:
    code, err = call(gen_main, ["validate", "--urdf", str(folder / name)])
    expect_clean(code, err)


@dataclass(frozen=True)
class Kind:
    """A file kind: the files one case needs (copied into a fresh folder), which of them are mutated, the reader."""

    files: tuple[Path, ...]
    seeds: tuple[str, ...]
    run: Callable[[Path, str], None]
    examples: int
    json: bool = False


KINDS = {
    "floorplan": Kind(
        (KITCHEN / "kitchen.floorplan", DATA / "world" / "two.floorplan", DATA / "floorplan" / "hbrs.floorplan"),
        ("kitchen.floorplan", "two.floorplan", "hbrs.floorplan"),
        run_plan,
        25,
    ),
    "fpm": Kind((DATA / "floorplan" / "two.fpm",), ("two.fpm",), run_plan, 25),
    "variation": Kind(
        (KITCHEN / "kitchen.floorplan", KITCHEN / "kitchen.variation"), ("kitchen.variation",), run_variation, 12
    ),
    "world": Kind(
        (DATA / "world" / "two.floorplan", DATA / "world" / "two.world.json"), ("two.world.json",), run_world, 12, True
    ),
    "binding": Kind(
        tuple(
            KITCHEN / n for n in ("kitchen.floorplan", "kitchen.variation", "kitchen.world.json", "kitchen.run.json")
        ),
        ("kitchen.run.json",),
        run_binding,
        12,
        True,
    ),
    "search-space": Kind(
        tuple(
            KITCHEN / n for n in ("kitchen.floorplan", "kitchen.variation", "kitchen.world.json", "kitchen.run.json")
        ),
        ("kitchen.run.json",),
        run_search_space,
        12,
        True,
    ),
    "bdd": Kind((KITCHEN / "kitchen.bdd", KITCHEN / "kitchen.scene"), ("kitchen.bdd",), run_bdd, 12),
    "scene": Kind((KITCHEN / "kitchen.bdd", KITCHEN / "kitchen.scene"), ("kitchen.scene",), run_bdd, 10),
    "bdd-jsonld": Kind(
        (DATA / "bdd" / "kitchen" / "template.json", DATA / "bdd" / "kitchen" / "variant.json"),
        ("template.json", "variant.json"),
        run_bdd_jsonld,
        8,
        True,
    ),
    "jsonld-model": Kind((DATA / "broken" / "base_valid.json",), ("base_valid.json",), run_model, 8, True),
    "urdf": Kind(
        (DATA / "broken" / "urdf_valid.urdf", DATA / "urdf" / "kinematics_only.urdf"),
        ("urdf_valid.urdf", "kinematics_only.urdf"),
        run_urdf,
        15,
    ),
}


# --- mutations ----------------------------------------------------------------------------------------------------
#: Numbers, names, whitespace, or one other character.
TOKEN = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?|[A-Za-z_][\w-]*|\s+|.", re.S)
NUMBER = re.compile(rb"-?\d")
NAME = re.compile(rb"[A-Za-z_]")
#: What a number becomes: out of range (1e6 is the floor plans' bound), zero, tiny, huge.
NUMBERS = [b"1e999", b"-1e999", b"1e17", b"-1e17", b"1000000.5", b"1e6", b"0", b"-0.0", b"1e-320", b"-1", b"9" * 30]
#: What a name becomes besides another name of the file: keywords of the languages.
NAMES = [b"NaN", b"Infinity", b"nan", b"inf", b"true", b"null", b"this", b"world", b"walls", b"import", b"var"]
#: What any token becomes: brackets (deep nesting), quotes, comments, bad bytes, markup.
HOSTILE = [
    *(b"{" * 40, b"[" * 70, b"(" * 40, b"<" * 5, b"(", b")", b"{", b"}", b"[", b"]", b",", b":", b"="),
    *(b'"', b"'", b"//", b"/*", b"*/", b"<!--", b"\\", b"\xff", b"\xc3\xa9", b"\x00", b"", b"\n", b"&", b"&#0;"),
]
#: What a JSON value becomes: another type, an extreme number, a path-like or empty string, nesting.
VALUES: list[Any] = [
    *(None, True, False, 0, -1, 2.5, 1e308, -1e308, 10**30, float("inf"), float("nan")),
    *("", "x", "../../x", "/", "k:gen3", "world", "Infinity", "1.0", [], [0], [1, 2, 3], ["x"], [None]),
    *({}, {"a": 1}, {"xyz": [0, 0, 0]}, [[[[]]]], {"@id": "x"}),
]


def seed_bytes(kind: Kind) -> list[tuple[str, bytes]]:
    by_name = {p.name: p for p in kind.files}
    return [(name, by_name[name].read_bytes()) for name in kind.seeds]


@st.composite
def byte_mutation(draw: st.DrawFn, seeds: list[tuple[str, bytes]]) -> tuple[str, bytes]:
    """A few random byte edits: overwrite, insert, delete or repeat a span."""
    name, text = draw(st.sampled_from(seeds))
    data = bytearray(text)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(data)))
        op = draw(st.sampled_from(["set", "insert", "delete", "repeat"]))
        if op == "set" and i < len(data):
            data[i] = draw(st.integers(0, 255))
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del data[i : i + draw(st.integers(1, 64))]
        elif op == "repeat":
            data[i:i] = bytes(data[i : i + draw(st.integers(1, 32))]) * draw(st.integers(2, 60))
    return name, bytes(data)


@st.composite
def token_mutation(draw: st.DrawFn, seeds: list[tuple[str, bytes]]) -> tuple[str, bytes]:
    """A few token edits: a number made hostile, a name swapped (dangling or crossed references), any token
    replaced by a hostile one, deleted or doubled. The first two mostly keep the syntax: deeper checks run."""
    name, text = draw(st.sampled_from(seeds))
    tokens = TOKEN.findall(text)
    kinds = {
        "number": [i for i, t in enumerate(tokens) if NUMBER.match(t)],
        "name": [i for i, t in enumerate(tokens) if NAME.match(t)],
        "any": [i for i, t in enumerate(tokens) if not t.isspace()],
    }
    names = sorted({tokens[i] for i in kinds["name"]}) + NAMES
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["number", "number", "name", "name", "hostile", "delete", "double"]))
        i = draw(st.sampled_from(kinds.get(op) or kinds["any"]))
        if op == "number":
            tokens[i] = draw(st.sampled_from(NUMBERS))
        elif op == "name":
            tokens[i] = draw(st.sampled_from(names))
        elif op == "hostile":
            tokens[i] = draw(st.sampled_from(HOSTILE))
        elif op == "delete":
            tokens[i] = b""
        else:
            tokens[i] = tokens[i] * 2
    return name, b"".join(tokens)


def _slots(doc: Any) -> Iterator[tuple[Any, Any]]:
    """Every (container, key or index) of a value in a JSON document."""
    stack = [doc]
    while stack:
        node = stack.pop()
        keys = list(node) if isinstance(node, dict) else range(len(node)) if isinstance(node, list) else []
        for k in keys:
            yield node, k
            stack.append(node[k])


@st.composite
def json_mutation(draw: st.DrawFn, seeds: list[tuple[str, bytes]]) -> tuple[str, bytes]:
    """A few value edits of a JSON document: a value of another type or range, a key deleted or added."""
    name, text = draw(st.sampled_from(seeds))
    doc = json.loads(text)
    for _ in range(draw(st.integers(1, 3))):
        slots = list(_slots(doc))
        if not slots:
            doc = draw(st.sampled_from(VALUES))
            break
        node, key = draw(st.sampled_from(slots))
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        if op == "replace":
            node[key] = copy.deepcopy(draw(st.sampled_from(VALUES)))
        elif op == "delete":
            del node[key]
        elif isinstance(node, dict):
            node[draw(st.sampled_from(["extra", "@type", "name", "frame", "q0"]))] = draw(st.sampled_from(VALUES))
        else:
            node.insert(key, copy.deepcopy(draw(st.sampled_from(VALUES))))
    return name, json.dumps(doc).encode()


MUTATIONS = {"bytes": byte_mutation, "tokens": token_mutation, "json": json_mutation}
CASES = [(k, m) for k, kind in KINDS.items() for m in MUTATIONS if m != "json" or kind.json]


@pytest.mark.parametrize(("kind_name", "mutation"), CASES)
def test_a_mutated_input_exits_0_or_2_without_traceback(kind_name: str, mutation: str) -> None:
    kind = KINDS[kind_name]
    seeds = seed_bytes(kind)

    @settings(
        max_examples=max(1, round(kind.examples * SCALE)),
        deadline=None,
        print_blob=True,
        derandomize=False,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(MUTATIONS[mutation](seeds))
    def check(case: tuple[str, bytes]) -> None:
        name, data = case
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            for f in kind.files:
                shutil.copy(f, folder / f.name)
            (folder / name).write_bytes(data)
            kind.run(folder, name)

    check()
