"""Object files are checked by the SHACL shapes of exsce/model/shapes/object.ttl when they load.

Each case breaks one node of the shipped door and places it in a world: ``exsce-env world`` exits 2 with
one line naming the object file, the node and the problem, and writes nothing. Without object.ttl every case
loads or ends in a traceback (the Python loader no longer checks structure): each line is the shape's.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exsce.env.cli import main as env_main
from exsce.env.world.objects import example_path

DATA = Path(__file__).parent / "data" / "world"
DELETE = object()


def _broken_door(tmp_path: Path, node: str, key: str, value: object) -> Path:
    doc = json.loads(example_path("door").read_text())
    (target,) = [n for n in doc["@graph"] if n["@id"] == node]
    if value is DELETE:
        del target[key]
    else:
        target[key] = value
    path = tmp_path / "door.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("node", "key", "value", "message"),
    [
        ("o:frame-geometry-0-shape", "z-size", DELETE, "must have exactly one number z-size"),
        ("o:frame-geometry-0-shape", "x-size", "wide", "must have exactly one number x-size"),
        ("o:leaf-geometry-1-shape", "radius", -0.01, "The radius of a cylinder must be positive. Found: -0.01."),
        ("o:leaf-geometry-1-shape", "length", 0, "The length of a cylinder must be positive."),
        (
            "o:leaf-geometry-1-shape",
            "@type",
            "Polytope",
            "o:leaf-geometry-1-link: The geometry of an object link must be typed CuboidWithSize, CylinderWithSize, "
            "SphereWithSize or MeshGeometry (polytope). Found: o:leaf-geometry-1-shape.",
        ),
        ("o:leaf-geometry-1-link", "polytope", DELETE, "must name exactly one geometry (polytope)"),
        ("o:joint-state-door-fully-opened-hinge", "joint-position", DELETE, "exactly one number joint-position"),
        ("o:joint-state-door-fully-opened-hinge", "state", DELETE, "must belong to exactly one State (state)"),
        ("o:transition-door-fully-closed-door-fully-opened", "end-state", DELETE, "end at exactly one State"),
        ("o:door", "initial-state", "o:hinge", "initial state must be at most one State"),
    ],
)
def test_bad_object_nodes_exit_2_naming_file_and_node(tmp_path, capsys, node, key, value, message):
    bad = _broken_door(tmp_path, node, key, value)
    world = json.loads((DATA / "two.world.json").read_text())
    world["floorplan"] = str(DATA / "two.floorplan")
    world["objects"][0]["object"] = str(bad)
    path = tmp_path / "w.world.json"
    path.write_text(json.dumps(world))
    out = tmp_path / "out"
    assert env_main(["world", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    at = message.split(": ", 1)[0] if message.startswith("o:") else node  # the node the problem is reported on
    lines = [line for line in err.splitlines() if f"{bad}: {at}:" in line]
    assert len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in err and not out.exists()


def test_shipped_examples_parse_once_per_process_and_load_as_copies():
    """Shipped examples ship validated (test_examples_are_the_shipped_files_and_validate_with_exsce_gen runs the
    shapes on them), so a world with several doors parses the door once; each instance gets its own copy."""
    from exsce.env.world import objects

    objects._example.cache_clear()
    first, second = objects.load_object("door"), objects.load_object("door")
    assert objects._example.cache_info().misses == 1 and objects._example.cache_info().hits == 1
    assert first is not second and first.model is not second.model
    assert first.states == second.states and [s.size for s in first.shapes] == [s.size for s in second.shapes]
