"""Issue 21 item 2: inputs that printed a Python traceback now end with exit 2 and ``file:line[:col]: problem``.

Non-UTF-8 bytes, numbers beyond the floor plans' bound (1e6 m or rad; just inside and just outside),
a wall an earlier error left unbuilt, ``Infinity`` in a world's ``q0``, JSON nested deeper than 64
levels and ``.bdd`` braces deeper than 32 (inside and outside each bound), an empty ``.bdd`` and wrong
JSON value types in every place of a world and a binding file.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.bdd.run.binding import load_binding
from exsce.cli import main as gen_main
from exsce.env.cli import main as env_main
from exsce.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT / "examples" / "kitchen"
DATA = ROOT / "tests" / "data"


def run(main: Callable[[list[str]], int], *argv: Any) -> tuple[int, str]:
    """Exit status and stderr of a command run in-process; any exception but SystemExit fails the test."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:
            code = int(exc.code or 0)
    assert "Traceback" not in err.getvalue()
    return code, err.getvalue()


def fails(main: Callable[[list[str]], int], *argv: Any) -> str:
    code, err = run(main, *argv)
    assert code == 2, err
    return err


def copy(tmp: Path, *files: Path) -> None:
    for f in files:
        shutil.copy(f, tmp / f.name)


# --- non-UTF-8 bytes ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["two.floorplan", "two.fpm", "kitchen.variation", "two.world.json", "bdd"])
def test_a_byte_that_is_not_utf8_is_placed_at_its_line_and_column(tmp_path: Path, name: str) -> None:
    copy(tmp_path, DATA / "world" / "two.floorplan", DATA / "world" / "two.world.json", DATA / "floorplan" / "two.fpm")
    copy(tmp_path, KITCHEN / "kitchen.floorplan", KITCHEN / "kitchen.variation", KITCHEN / "kitchen.bdd")
    copy(tmp_path, KITCHEN / "kitchen.scene")
    name = "kitchen.bdd" if name == "bdd" else name
    f = tmp_path / name
    lines = f.read_bytes().split(b"\n")
    lines[2] = b"\xc3\xa9" + lines[2][:3] + b"\xff" + lines[2][3:]  # a valid é first: the column counts characters
    f.write_bytes(b"\n".join(lines))
    out = tmp_path / "out"
    argv = {
        ".floorplan": ["validate", f],
        ".fpm": ["validate", f],
        ".variation": ["vary", tmp_path / "kitchen.floorplan", f, "-o", out],
        ".json": ["world", f, "-o", out],
    }
    main = bdd_main if name.endswith(".bdd") else env_main
    err = fails(main, *(["validate", f] if name.endswith(".bdd") else argv[f.suffix]))
    assert f"{f}:3:5: not UTF-8 text (byte 0xff)" in err
    assert not out.exists()


def test_a_binding_that_is_not_utf8_is_placed_at_its_line_and_column(tmp_path: Path) -> None:
    f = tmp_path / "b.run.json"
    f.write_bytes(b'{\n  "binding": "\xff"}\n')
    with pytest.raises(UsageError) as exc:
        load_binding(f)
    assert exc.value.render() == f"{f}:2:15: not UTF-8 text (byte 0xff)"


# --- numbers of floor plans and variations ------------------------------------------------------------------------
ROOM = """Floor plan: t
    Space a:
        shape: Rectangle width={w} m, length=3.0 m
        location:
            from: world
            to: this
            pose:
                translation: x: {x} m, y: 0.0 m
                rotation: {r} rad
    Default values:
        Wall thickness: 0.2 m
        Wall height: 2.5 m
"""


@pytest.mark.parametrize(
    ("w", "x", "r", "column"),
    [
        ("1e999", "0.0", "0.0", 32),  # shapely's GEOSException before
        ("1e17", "0.0", "0.0", 32),  # mesh.py: "array is too big" before
        ("1000000.000001", "0.0", "0.0", 32),
        ("4.0", "1e17", "0.0", 33),  # mesh.py: "need at least one array to concatenate" before
        ("4.0", "-1000000.000001", "0.0", 33),
        ("4.0", "0.0", "-1e999", 27),
    ],
)
def test_a_number_beyond_the_bound_is_refused_where_it_is_written(
    tmp_path: Path, w: str, x: str, r: str, column: int
) -> None:
    f = tmp_path / "t.floorplan"
    f.write_text(ROOM.format(w=w, x=x, r=r))
    line = 9 if r != "0.0" else 8 if x != "0.0" else 3
    out = tmp_path / "out"
    err = fails(env_main, "build", f, "-o", out)
    assert f"{f}:{line}:{column}: a: " in err and "must be finite and at most 1e+06" in err, err
    assert not out.exists()


def test_numbers_at_the_bound_are_built(tmp_path: Path) -> None:
    f = tmp_path / "t.floorplan"
    f.write_text(ROOM.format(w="4.0", x="-1e6", r="1e6"))  # the frame at exactly -1e6 m too
    assert run(env_main, "build", f, "-o", tmp_path / "out", "--only", "mesh")[0] == 0
    f.write_text(ROOM.format(w="1e6", x="0.0", r="0.0"))
    assert run(env_main, "validate", f)[0] == 0


V2_CHAIN = """Floor plan: t
    Defaults:
        walls:
            thickness: 0.2 m
            height: 2.5 m
    Space a:
        shape: Rectangle width=4.0 m, length=3.0 m
        location:
            wrt: world
            of: this
            translation: x: 600000.0 m
    Space b:
        shape: Rectangle width=4.0 m, length=3.0 m
        location:
            wrt: a
            of: this
            translation: x: {x} m
"""


def test_a_frame_placed_beyond_the_bound_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "t.fpm"
    f.write_text(V2_CHAIN.format(x="400000.0"))
    assert run(env_main, "validate", f)[0] == 0  # b's frame at exactly 1e6 m
    f.write_text(V2_CHAIN.format(x="400000.001"))
    assert f"{f}:12:5: b: placed at (1e+06, 0, 0) m, beyond 1e+06 m of the origin" in fails(env_main, "validate", f)


@pytest.mark.parametrize(("value", "ok"), [("1000000.0", True), ("1000000.001", False), ("1e999", False)])
def test_variation_numbers_have_the_same_bound(tmp_path: Path, value: str, ok: bool) -> None:
    plan = tmp_path / "t.floorplan"
    plan.write_text(ROOM.format(w="4.0", x="0.0", r="0.0"))
    var = tmp_path / "t.variation"
    var.write_text(f'import "t.floorplan"\n\na: {{\n    pose.rotation : uniform([{value} rad])\n}}\n')
    out = tmp_path / "out"
    code, err = run(env_main, "vary", plan, var, "-n", "1", "-j", "1", "-o", out)
    assert (code, out.exists()) == ((0, True) if ok else (2, False)), err
    if not ok:
        assert f"{var}:4:5: a.pose.rotation: " in err and "must be finite and at most 1e+06" in err


def test_a_space_an_earlier_error_left_without_walls_is_not_an_index_error(tmp_path: Path) -> None:
    f = tmp_path / "two.floorplan"
    f.write_text((DATA / "world" / "two.floorplan").read_text().replace("width=400 cm", "width=0 cm"))
    err = fails(env_main, "validate", f)  # b is placed on a.walls[1], which a zero width left unbuilt
    assert f"{f}:2:5: a: points 0 and 1 coincide" in err


def test_a_map_beyond_its_cell_limit_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from exsce.env.outputs import occupancy

    f = tmp_path / "t.floorplan"
    f.write_text(ROOM.format(w="100.0", x="0.0", r="0.0"))
    out = tmp_path / "out"
    monkeypatch.setattr(occupancy, "MAX_CELLS", 3380 * 147)  # the map's cells at 3 cm: just inside
    assert run(env_main, "build", f, "-o", out, "--only", "map", "--resolution", "0.03")[0] == 0
    shutil.rmtree(out)
    monkeypatch.setattr(occupancy, "MAX_CELLS", 3380 * 147 - 1)
    err = fails(env_main, "build", f, "-o", out, "--only", "map", "--resolution", "0.03")
    assert "t: the map would be 3380 × 147 cells, more than 496,859: give a coarser --resolution" in err
    assert not out.exists()
    monkeypatch.undo()  # the shipped limit: at 1 mm this map would need about 7 GB
    err = fails(env_main, "build", f, "-o", out, "--only", "map", "--resolution", "0.001")
    assert "t: the map would be 101400 × 4400 cells, more than 50,000,000" in err and not out.exists()


# --- worlds ------------------------------------------------------------------------------------------------------
def world(tmp_path: Path, edit: Callable[[dict[str, Any]], Any] | None = None, text: str | None = None) -> Path:
    copy(tmp_path, DATA / "world" / "two.floorplan")
    f = tmp_path / "w.world.json"
    doc = json.loads((DATA / "world" / "two.world.json").read_text())
    if edit is not None:
        edit(doc)
    f.write_text(text if text is not None else json.dumps(doc, indent=1))
    return f


def test_infinity_in_q0_is_placed_at_its_line_and_column(tmp_path: Path) -> None:
    f = world(tmp_path, text=(DATA / "world" / "two.world.json").read_text().replace("[0.0, 0.3,", "[Infinity, 0.3,"))
    out = tmp_path / "out"
    assert f"{f}:31:12: Infinity: not a finite number" in fails(env_main, "world", f, "-o", out)
    f = world(tmp_path, lambda d: d["robot"]["q0"].__setitem__(0, 1e999))  # json writes it as Infinity
    assert f"{f}:" in fails(env_main, "world", f, "-o", out) and not out.exists()


def set_at(path: tuple[Any, ...], value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(doc: dict[str, Any]) -> None:
        node = doc
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return edit


#: Every value of a world file given the wrong type (each raised TypeError, AttributeError, KeyError or
#: ValueError before, or was read wrongly: a string q0 as its characters), and what the message names.
WORLD_TYPES = [
    (("floorplan",), 3, "a world file is a JSON object naming a 'floorplan' file"),
    (("world",), ["x"], "world: must be a string"),
    (("clip-openings",), "yes", "clip-openings: must be true or false"),
    (("objects",), {"a": 1}, "objects: must be a JSON array"),
    (("objects", 0), "door", "objects[0]: must be a JSON object"),
    (("objects", 0, "name"), 5, "objects[0].name: must be a string"),
    (("objects", 0, "object"), {"published": "x"}, "door-1.object.published: must be a JSON array"),
    (("objects", 0, "object"), {"published": ["a", "b", "c"]}, "door-1.object.published: must name two files"),
    (("objects", 0, "frame"), [], "door-1.frame: must be a string"),
    (("objects", 0, "state"), ["closed"], "door-1.state: must be a string"),
    (("objects", 0, "pose"), [1, 2, 3], "door-1.pose: must be a JSON object"),
    (("objects", 0, "pose", "xyz"), [0, "0", 0], "door-1.pose.xyz: xyz (m) must be a list of 3 finite numbers"),
    (("robot",), [], "robot: must be a JSON object"),
    (("robot",), False, "robot: must be a JSON object"),
    (("robot", "model"), 7, "robot.model: must be a JSON array"),
    (("robot", "model"), [7], "robot.model: must be a list of file names"),
    (("robot", "model"), {}, "robot.model: a URDF robot is"),
    (("robot", "model"), {"urdf": 1}, "robot.model.urdf: must be a string"),
    (("robot", "frame"), 1, "robot.frame: must be a string"),
    (("robot", "pose", "rpy"), [0, 0, 1e7], "robot.pose.rpy: rpy (rad) must be a list of 3 finite numbers"),
    (("robot", "q0"), "0000000", "robot.q0: gen3: initial joint positions are a list of numbers"),
    (("robot", "q0"), {"a": 1}, "robot.q0: gen3: initial joint positions are a list of numbers"),
    (("robot", "q0"), [0, 0, 0, "1", 0, 0, 0], "robot.q0: gen3: initial joint positions are a list of numbers"),
    (("robot", "q0"), [True, 0, 0, 0, 0, 0, 0], "robot.q0: gen3: initial joint positions are a list of numbers"),
]


@pytest.mark.parametrize(("path", "value", "message"), WORLD_TYPES, ids=[str(i) for i in range(len(WORLD_TYPES))])
def test_a_world_value_of_the_wrong_type_is_named(
    tmp_path: Path, path: tuple[Any, ...], value: Any, message: str
) -> None:
    f = world(tmp_path, set_at(path, value))
    out = tmp_path / "out"
    err = fails(env_main, "world", f, "-o", out)
    assert f"{f}: {message}" in err, err
    assert not out.exists()


def test_world_positions_have_the_plans_bound(tmp_path: Path) -> None:
    f = world(tmp_path, set_at(("objects", 2, "pose", "xyz"), [1e6, 0, 0]))
    assert run(env_main, "world", f, "-o", tmp_path / "out")[0] == 0
    f = world(tmp_path, set_at(("objects", 2, "pose", "xyz"), [1000000.001, 0, 0]))
    err = fails(env_main, "world", f, "-o", tmp_path / "out")
    assert f"{f}: drawer-1.pose.xyz: xyz (m) must be a list of 3 finite numbers of magnitude at most 1e+06" in err


# --- bindings -------------------------------------------------------------------------------------------------------
BINDING_TYPES = [
    ("prefixes", {"k": 1}, "prefixes.k: must be a string"),
    ("variants", [1, 2], "variants: must be a JSON object"),
    ("variants", "ab", "variants: must be a JSON object"),
    ("binding", {"x": 1}, "binding: must be a string"),
    ("workspaces", {"k:ws": {"box": {"min": [0, 0, 0], "max": [1, 1, 1]}, "frame": 3}}, "workspaces.k:ws.frame: must"),
]


@pytest.mark.parametrize(("key", "value", "message"), BINDING_TYPES)
def test_a_binding_value_of_the_wrong_type_is_named(tmp_path: Path, key: str, value: Any, message: str) -> None:
    copy(tmp_path, KITCHEN / "kitchen.world.json", KITCHEN / "kitchen.floorplan")
    doc = json.loads((KITCHEN / "kitchen.run.json").read_text())
    doc[key] = value
    f = tmp_path / "b.run.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(UsageError) as exc:
        load_binding(f)
    assert f"{f}: {message}" in exc.value.render()


# --- nesting ----------------------------------------------------------------------------------------------------------
def nested(depth: int) -> str:
    return '{"a": ' * depth + "0" + "}" * depth


@pytest.mark.parametrize("reader", ["world", "binding", "model", "bdd-jsonld"])
def test_json_nested_deeper_than_64_levels_is_refused(tmp_path: Path, reader: str) -> None:
    f = tmp_path / "deep.json"

    def problems(depth: int) -> str:
        f.write_text(nested(depth))
        if reader == "binding":
            with pytest.raises(UsageError) as exc:
                load_binding(f)
            return exc.value.render()
        if reader == "world":
            return fails(env_main, "world", f, "-o", tmp_path / "out")
        return fails(gen_main if reader == "model" else bdd_main, "validate", f)

    assert "nested deeper" not in problems(64)  # some other problem: these documents mean nothing
    assert f"{f}:1:385: nested deeper than 64 levels" in problems(65)
    assert f"{f}:1:385: nested deeper than 64 levels" in problems(1000)  # RecursionError before


BDD_SETS = "var <tmpl-held.obj>: { <kitchen-objects.obj-cup> }"
BDD_BODY = "    Given: fc-initial: holds(<robot> is at configuration <configs.cfg-ready>)\n"


def held(tmp_path: Path, depth: int, kind: str) -> Path:
    """The held scenario with ``depth`` braces around a variation's set or its Given clause (``for all``)."""
    copy(tmp_path, KITCHEN / "kitchen.scene")
    text = (DATA / "bdd" / "run" / "held.bdd").read_text().replace("../../../../examples/kitchen/", "")
    if kind == "set":  # the story's brace, the scenario's, then the sets
        sets = "{" * (depth - 2) + " <kitchen-objects.obj-cup> " + "}" * (depth - 2)
        text = text.replace(BDD_SETS, f"var <tmpl-held.obj>: {sets}")
    else:  # the template's brace, then the quantifiers
        loops = "".join(f"for all (var v{i} in <kitchen-objects>) {{\n" for i in range(depth - 1))
        text = text.replace(BDD_BODY, loops + BDD_BODY + "}\n" * (depth - 1))
    f = tmp_path / "held.bdd"
    f.write_text(text)
    return f


@pytest.mark.parametrize("kind", ["set", "for all"])
def test_bdd_braces_nested_deeper_than_32_are_refused(tmp_path: Path, kind: str) -> None:
    err = run(bdd_main, "validate", held(tmp_path, 32, kind))[1]
    assert "nested deeper" not in err and "syntax error" not in err, err
    for depth in (33, 200):  # RecursionError at 200 before
        f = held(tmp_path, depth, kind)
        err = fails(bdd_main, "validate", f)
        line = 30 if kind == "set" else 45
        assert f"{f}:{line}:" in err and ": nested deeper than 32 levels" in err, err


@pytest.mark.parametrize("text", ["", "\n\n", "// only a comment\n", "/* a\nblock */\n"])
def test_an_empty_bdd_file_is_an_error_at_its_first_line(tmp_path: Path, text: str) -> None:
    f = tmp_path / "empty.bdd"
    f.write_text(text)
    assert f"{f}:1:1: nothing to read: the file is empty or holds only comments" in fails(bdd_main, "validate", f)


@pytest.mark.parametrize(
    "url",
    [
        "https://comp-rob2b.github.io/metamodels/" + "a" * 5000 + ".json",  # ENAMETOOLONG in the lookup
        "https://comp-rob2b.github.io/metamodels/../../../../../../etc/passwd",  # out of the library folder
        "https://comp-rob2b.github.io/metamodels/qudt.json\x00",
    ],
)
def test_a_hostile_context_url_is_an_unknown_context(tmp_path: Path, url: str) -> None:
    """A context URL from a model file never leaves the shipped library nor crashes the lookup."""
    f = tmp_path / "m.json"
    f.write_text(json.dumps({"@context": [url], "@graph": []}))
    err = fails(gen_main, "validate", f)
    assert "Traceback" not in err and "unknown context" in err and "m.json" in err, err
