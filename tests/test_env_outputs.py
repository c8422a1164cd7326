"""Outputs checked against geometry: map, mesh, MJCF, SDF, JSON-LD, pictures; CLI; bad inputs."""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pytest
import rdflib
import trimesh
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image
from rdflib import RDF
from shapely.geometry import Polygon

from exsce.env.cli import main
from exsce.env.geometry import build
from exsce.env.language import load_plan, read_plan
from exsce.env.outputs import jsonld, mesh, occupancy, sdf_check, worlds, write_all
from exsce.output import MANIFEST

DATA = Path(__file__).parent / "data" / "floorplan"

# Two rooms side by side in +x/+y, joined by a door; a window above the laser in room a.
TWO_ROOMS = """Floor plan: two
    Space a:
        shape: Rectangle width=400 cm, length=3.0 m
        location:
            from: world
            to: this
            pose:
                translation: x: 5.0 m, y: 4.0 m
                rotation: 0.0 deg
    Space b:
        shape: Rectangle width=3.0 m, length=3.0 m
        location:
            from: a.walls[1]
            to: this.walls[3]
            pose:
                translation: x: 0.0 m, y: 0.0 m
                rotation: 0.0 rad
            spaced
    Space c:
        shape: Rectangle width=2.0 m, length=2.0 m
        location:
            from: world
            to: this
            pose:
                translation: x: 5.0 m, y: 10.0 m
                rotation: 0.0 deg
    Entryway door:
        in: a.walls[1] and b.walls[3]
        shape: Rectangle width=1.0 m, height=2.0 m
        pose:
            translation: x: 0.0 m, y: 0.0 m, z: 0.0 m
            rotation: 0.0 deg
    Window win:
        in: a.walls[0]
        shape: Rectangle width=1.0 m, height=1.0 m
        pose:
            translation: x: 0.0 m, y: 0.0 m, z: 1.0 m
            rotation: 0.0 deg
    Default values:
        Wall thickness: 200 mm
        Wall height: 2.5 m
"""


@pytest.fixture(scope="module")
def two():
    return build(read_plan(TWO_ROOMS, "two.floorplan", "v1"))


def test_units_and_placement_by_hand(two) -> None:
    a, b = two.spaces[0], two.spaces[1]
    np.testing.assert_allclose(a.world[:2, 3], [5.0, 4.0])  # 400 cm wide: right wall inner face at x = 7
    # b's left wall (walls[3]) faces a's right wall, spaced by 0.2 + 0.2: b's centre at 7 + 0.4 + 1.5
    np.testing.assert_allclose(b.world[:2, 3], [8.9, 4.0], atol=1e-12)
    np.testing.assert_allclose(b.world[:2, :2], np.eye(2), atol=1e-12)


def test_map_against_geometry(two, tmp_path: Path) -> None:
    write_all(two, tmp_path, ["map"])
    meta = yaml.safe_load((tmp_path / "map" / "two.yaml").read_text())
    img = np.array(Image.open(tmp_path / "map" / meta["image"]))  # an independent PGM reader
    assert Image.open(tmp_path / "map" / "two.pgm").format == "PPM" and img.dtype == np.uint8
    res, (ox, oy, _) = meta["resolution"], meta["origin"]
    h = img.shape[0]

    def at(x: float, y: float) -> int:
        return int(img[h - 1 - math.floor((y - oy) / res), math.floor((x - ox) / res)])

    for x, y in [(5.0, 4.0), (8.9, 4.0), (5.0, 10.0)]:  # well inside each space
        assert at(x, y) == 255
    for x, y in [(5.0, 5.6), (3.0 - 0.1, 4.0), (7.1, 5.0), (10.5, 4.0)]:  # wall centre lines (window above laser)
        assert at(x, y) == 0
    assert at(7.2, 4.0) == 255  # the doorway is free
    # known corner: the outer corner of a's bottom-left wall is at (2.8, 2.3)
    assert at(2.8 + 0.01, 2.3 + 0.01) == 0 and at(2.8 - 0.06, 2.3 - 0.06) == 205
    assert at(ox + 0.01, oy + 0.01) == 205
    # flood fill from a reaches b (through the door) but not c
    free = img == 255
    seen = np.zeros_like(free)
    stack = [(h - 1 - math.floor((4.0 - oy) / res), math.floor((5.0 - ox) / res))]
    while stack:
        r, c = stack.pop()
        if 0 <= r < h and 0 <= c < img.shape[1] and free[r, c] and not seen[r, c]:
            seen[r, c] = True
            stack += [(r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)]

    def reached(x: float, y: float) -> bool:
        return bool(seen[h - 1 - math.floor((y - oy) / res), math.floor((x - ox) / res)])

    assert reached(8.9, 4.0) and not reached(5.0, 10.0)


def test_mesh_parts_watertight_volumes_bounds(two, tmp_path: Path) -> None:
    parts = mesh.parts(two)
    for w in two.walls:
        assert parts[w.name].is_watertight
    # by hand: a's right wall, 3 m long, 0.2 thick, mitred: (3 + 3.4) / 2 * 0.2 * 2.5 minus the door 1 × 2 × 0.2
    assert parts["a-wall-1"].volume == pytest.approx(0.64 * 2.5 - 0.4, abs=1e-9)
    assert parts["a-wall-0"].volume == pytest.approx((4 + 4.4) / 2 * 0.2 * 2.5 - 0.2, abs=1e-9)
    allm = trimesh.util.concatenate(list(parts.values()))
    np.testing.assert_allclose(allm.bounds, [[2.8, 2.3, -0.05], [10.6, 11.2, 2.5]], atol=1e-9)
    write_all(two, tmp_path, ["mesh"])
    text = (tmp_path / "mesh" / "two.stl").read_text()
    assert text.count("endsolid ") == len(parts)
    scene = trimesh.load(tmp_path / "mesh" / "two.glb")
    assert set(scene.geometry) == set(parts)


def test_mjcf_compiles_with_wall_pieces(two) -> None:
    model = mujoco.MjModel.from_xml_string(worlds.mjcf_text(two))
    names = [model.geom(i).name for i in range(model.ngeom)]
    for w in two.walls:
        pieces = [n for n in names if n.startswith(w.name + "/")]
        assert pieces, w.name
        vol = sum(Polygon(p[[0, 1, 5, 4], :2]).area * (p[2, 2] - p[0, 2]) for p in worlds.wall_pieces(w))
        assert vol == pytest.approx(mesh.parts(two)[w.name].volume, abs=1e-9)
    assert len(worlds.wall_pieces(two.wall("a-wall-1"))) == 3  # left, above the door, right


SDF_SPECS = sorted(Path("/usr/share").glob("sdformat*/1.7/root.sdf"))  # Debian sdformat-sdf (.ci/run installs it)


def test_the_shipped_sdformat_spec_is_compiled_from_the_spec_files() -> None:
    """exsce checks SDF against its compiled copy of the SDFormat 1.7 spec; it is the installed spec's."""
    if not SDF_SPECS:
        if os.environ.get("CI"):
            pytest.fail("the SDFormat spec files (Debian package sdformat-sdf) are missing")
        pytest.skip("SDFormat spec files not installed (apt-get install sdformat-sdf)")
    shipped = Path(sdf_check.__file__).with_name(sdf_check.SPEC_FILE).read_text(encoding="utf-8")
    assert sdf_check.spec_text(sdf_check.compile_spec(SDF_SPECS[-1].parent)) == shipped, (
        f"regenerate: python -m exsce.env.outputs.sdf_check {SDF_SPECS[-1].parent}"
    )


def test_sdf_valid_against_the_sdformat_1_7_spec(two, tmp_path: Path) -> None:
    write_all(two, tmp_path, ["sdf"])
    world = ET.parse(tmp_path / "gazebo" / "worlds" / "two.world").getroot()
    model = ET.parse(tmp_path / "gazebo" / "models" / "two" / "model.sdf").getroot()
    for doc in (world, model):
        assert doc.tag == "sdf" and doc.get("version") == "1.7"
        assert sdf_check.spec_errors(doc) == []
    # the validator finds what it should: an undeclared element, a bad value, a missing name, a missing uri,
    # two siblings of one name (plugins may share theirs: a plugin's name is its class); comments are no elements
    bad = ET.fromstring(
        '<sdf version="1.7"><world name="w"><wind><linear_velocity>1 2</linear_velocity></wind>'
        "<include><name>x</name></include><model><static>yes</static><oops/></model>"
        '<model name="m"><link name="a"/><joint name="a" type="fixed"><parent>world</parent><child>a</child></joint>'
        '<plugin name="p" filename="p.so"/><plugin name="p" filename="p.so"/></model></world></sdf>'
    )
    bad.find("world").insert(0, ET.Comment(" a comment "))
    assert sdf_check.spec_errors(bad) == [
        "/sdf/world[w]/wind/linear_velocity: '1 2' is not a vector3",
        "/sdf/world[w]/include: missing <uri>",
        "/sdf/world[w]/model: missing attribute 'name'",
        "/sdf/world[w]/model/static: 'yes' is not a bool",
        "/sdf/world[w]/model: undeclared element <oops>",
        "/sdf/world[w]/model[m]: two children named 'a' (sibling names must be unique)",
    ]
    # and the names the issue asks for: the world, the included plan model, every link/visual/collision
    assert world.find("world").get("name") == "two"
    assert [m.get("name") for m in world.iter("model")] == ["ground_plane"]
    assert world.find("world/include/uri").text == "model://two" and world.find("world/include/name").text == "two"
    assert [m.get("name") for m in model.iter("model")] == ["two"]
    for link in model.iter("link"):
        assert link.get("name")
        for el in [*link.iter("visual"), *link.iter("collision")]:
            assert el.get("name") and el.find("geometry/mesh/uri").text.startswith("model://two/")
    assert (tmp_path / "gazebo" / "models" / "two" / "meshes" / "two.stl").exists()


def _reload(text: str) -> tuple[rdflib.Graph, Callable[[rdflib.term.Node], str]]:
    g = rdflib.Graph().parse(data=text, format="json-ld")
    return g, lambda node: str(node).rsplit(":", 1)[-1]


@pytest.mark.parametrize("which", ["two", "hbrs"])
def test_jsonld_shacl_valid_and_reloads(two, which: str) -> None:
    """Reloaded by rdflib, the document gives the same walls, every opening and every pose (composing the poses
    from the graph alone gives every frame's world pose)."""
    geom = two if which == "two" else build(load_plan(DATA / "hbrs.floorplan"))
    text = jsonld.text(geom)
    jsonld.validate(text)
    g, name = _reload(text)
    fp = rdflib.Namespace("https://secorolab.github.io/metamodels/floorplan/floorplan#")
    geor = rdflib.Namespace("https://comp-rob2b.github.io/metamodels/geometry/spatial-relations#")
    coord = rdflib.Namespace("https://comp-rob2b.github.io/metamodels/geometry/coordinates#")
    walls = {
        name(s): (float(g.value(s, fp.thickness)), float(g.value(s, fp.height))) for s in g.subjects(RDF.type, fp.Wall)
    }
    assert walls == {w.name: (w.thickness, w.height) for w in geom.walls}
    openings = {
        name(s): (
            "window" if (s, RDF.type, fp.Window) in g else "entryway",
            {name(o) for o in g.objects(s, fp.voids)},
            float(g.value(s, fp.width)),
            float(g.value(s, fp.height)),
            float(g.value(s, fp.thickness)),
            name(g.value(s, fp.frame)),
        )
        for s in g.subjects(RDF.type, fp.Opening)
    }
    assert openings.keys() == {o.name for o in geom.openings} and len(openings) == len(geom.openings) > 0
    for o in geom.openings:
        kind, voids, w, h, t, frame = openings[o.name]
        assert (kind, voids, frame) == (o.kind, set(o.walls), o.frame)
        assert (w, h, t) == pytest.approx((o.width, o.height, o.depth[1] - o.depth[0]), abs=1e-12)
    local: dict[str, tuple[str, np.ndarray]] = {}
    for pose in g.subjects(RDF.type, geor.Pose):
        c = next(g.subjects(coord["of-pose"], pose))
        x, y, z, a = (float(g.value(c, coord[k])) for k in ("x", "y", "z", "alpha"))
        assert name(g.value(c, coord["as-seen-by"])) == name(g.value(pose, geor["with-respect-to"]))
        t = np.array([[math.cos(a), -math.sin(a), 0, x], [math.sin(a), math.cos(a), 0, y], [0, 0, 1, z], [0, 0, 0, 1]])
        local[name(g.value(pose, geor.of))] = (name(g.value(pose, geor["with-respect-to"])), t)
    assert local.keys() == {f.name for f in geom.frames.values() if f.parent is not None}

    def world(frame: str) -> np.ndarray:
        if frame == "world":
            return np.eye(4)
        parent, t = local[frame]
        return world(parent) @ t

    for f in geom.frames.values():
        if f.parent is not None:
            assert local[f.name][0] == f.parent
            np.testing.assert_allclose(local[f.name][1], f.local, atol=1e-11)
            np.testing.assert_allclose(world(f.name), f.world, atol=1e-9)
    if which == "two":  # one pose by hand: b's frame 0.4 + 1.5 m out of a's right wall, turned by a quarter
        pose = rdflib.URIRef("urn:exsce:floorplan:two:coord-pose-b-frame-wrt-a-wall-1-frame")
        assert float(g.value(pose, coord.y)) == pytest.approx(0.4 + 1.5)
        assert abs(float(g.value(pose, coord.alpha))) == pytest.approx(math.pi / 2)


def test_jsonld_shacl_rejects_bad_wall(two) -> None:
    from exsce.errors import ModelError

    bad = jsonld.text(two).replace('"thickness": 0.2', '"thickness": -0.2', 1)
    with pytest.raises(ModelError, match="a-wall-0"):
        jsonld.validate(bad)


def test_cli_build_all_and_deterministic(tmp_path: Path, capsys) -> None:
    plan = tmp_path / "two.floorplan"
    plan.write_text(TWO_ROOMS)
    assert main(["build", str(plan), "-o", str(tmp_path / "o1")]) == 0
    assert main(["build", str(plan), "-o", str(tmp_path / "o2")]) == 0
    files = sorted(p.relative_to(tmp_path / "o1") for p in (tmp_path / "o1").rglob("*") if p.is_file())
    assert len(files) == 12 + 1 and Path(MANIFEST) in files  # the artefacts and what exsce wrote
    for f in files:
        assert (tmp_path / "o1" / f).read_bytes() == (tmp_path / "o2" / f).read_bytes(), f
    assert main(["render", str(plan), "-o", str(tmp_path / "r")]) == 0
    assert Image.open(tmp_path / "r" / "picture" / "two.png").size[0] > 100
    svg = ET.parse(tmp_path / "r" / "picture" / "two.svg").getroot()
    assert {"a", "b", "c"} <= {t.text for t in svg.iter("{http://www.w3.org/2000/svg}text")}


BAD = {
    "syntax_error.floorplan": "3:38",
    "unknown_reference.floorplan": "unknown space 'b'",
    "wide_door.floorplan": "door: opening",
    "self_intersecting.floorplan": "a: the polygon intersects itself",
    "zero_thickness.floorplan": "a: wall thickness must be positive",
    "unit_typo.floorplan": "12:29: syntax error",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_exit_2_no_output(name: str, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["build", str(DATA / "bad" / name), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert BAD[name] in err and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_bad_probabilities(tmp_path: Path, capsys) -> None:
    out = tmp_path / "v"
    assert (
        main(
            [
                "vary",
                str(DATA / "bad" / "ok.floorplan"),
                str(DATA / "bad" / "bad_probabilities.variation"),
                "-o",
                str(out),
            ]
        )
        == 2
    )
    assert "a.shape.width: probabilities must be ≥ 0 and sum to 1" in capsys.readouterr().err
    assert not out.exists()


def test_regressions_of_the_originals() -> None:
    """§1.11: ``from: <space>`` is the space frame, ``rad`` is radians, CCW polygons and collinear points."""
    text = TWO_ROOMS.replace(
        "from: a.walls[1]\n            to: this.walls[3]", "from: a\n            to: this"
    ).replace("spaced", "")
    text = text.replace(
        "    Entryway door:\n        in: a.walls[1] and b.walls[3]", "    Entryway door:\n        in: a.walls[1]"
    )
    g = build(read_plan(text.replace("rotation: 0.0 rad", "rotation: 1.0 rad"), "t", "v1"))
    np.testing.assert_allclose(g.spaces[1].world[:2, 3], [5.0, 4.0])  # at a's centre, not the world origin
    assert math.atan2(g.spaces[1].world[1, 0], g.spaces[1].world[0, 0]) == pytest.approx(1.0)
    cw = "Polygon points:[(-1.0 m, 1.0 m), (0.0 m, 1.0 m), (1.0 m, 1.0 m), (1.0 m, -1.0 m), (-1.0 m, -1.0 m)]"
    ccw = "Polygon points:[(-1.0 m, 1.0 m), (-1.0 m, -1.0 m), (1.0 m, -1.0 m), (1.0 m, 1.0 m), (0.0 m, 1.0 m)]"
    for shape in (cw, ccw):
        src = TWO_ROOMS.split("    Space b:")[0].replace("Rectangle width=400 cm, length=3.0 m", shape)
        g = build(
            read_plan(
                src + "    Default values:\n        Wall thickness: 0.2 m\n        Wall height: 2.5 m\n", "t", "v1"
            )
        )
        area = sum(
            trimesh.Trimesh(*[mesh.parts(g)[w.name].vertices, mesh.parts(g)[w.name].faces]).volume for w in g.walls
        )
        assert area == pytest.approx((2.4 * 2.4 - 4.0) * 2.5, abs=1e-9)  # walls outside the room, corners finite


@settings(max_examples=10, deadline=None)
@given(
    w=st.floats(1.0, 8.0),
    length=st.floats(1.0, 8.0),
    t=st.floats(0.05, 0.5),
    yaw=st.floats(-math.pi, math.pi),
    door=st.floats(0.1, 0.9),
    n=st.integers(3, 8),
)
def test_random_plans_build_with_map_and_mesh_properties(w, length, t, yaw, door, n) -> None:
    # a regular n-gon room (polygonal) with a door in wall 0, rotated
    r = min(w, length) / 2
    pts = ", ".join(
        f"({r * math.cos(-2 * math.pi * k / n):.6f} m, {r * math.sin(-2 * math.pi * k / n):.6f} m)" for k in range(n)
    )
    side = 2 * r * math.sin(math.pi / n)
    text = f"""Floor plan: p
    Space s:
        shape: Polygon points:[{pts}]
        location:
            from: world
            to: this
            pose:
                translation: x: 1.0 m, y: 2.0 m
                rotation: {yaw!r} rad
    Entryway d:
        in: s.walls[0]
        shape: Rectangle width={door * side:.6f} m, height=2.0 m
        pose:
            translation: x: 0.0 m, y: 0.0 m, z: 0.0 m
            rotation: 0.0 deg
    Default values:
        Wall thickness: {t!r} m
        Wall height: 2.5 m
"""
    g = build(read_plan(text, "p", "v1"), clip_openings=True)
    parts = mesh.parts(g)
    for wall in g.walls:
        assert parts[wall.name].is_watertight
        assert parts[wall.name].volume == pytest.approx(wall.volume(), abs=1e-9)
    grid = occupancy.rasterise(g)
    assert grid.cells[grid.pixel(1.0, 2.0)] == 255
    for wall in g.walls:
        mid = wall.world @ np.array([wall.x_in[0] * 0.1, wall.thickness / 2, 0, 1])  # wall centre line
        if not wall.cuts:
            assert grid.cells[grid.pixel(mid[0], mid[1])] == 0


def test_build_map_options_are_per_call(tmp_path: Path, capsys) -> None:
    """--laser-height/--resolution apply to that build only (they used to swap a module-level writer)."""
    plan = tmp_path / "two.floorplan"
    plan.write_text(TWO_ROOMS)
    o1, o2 = tmp_path / "o1", tmp_path / "o2"
    assert (
        main(["build", str(plan), "-o", str(o1), "--only", "map", "--resolution", "0.1", "--laser-height", "1.5"]) == 0
    )
    assert main(["build", str(plan), "-o", str(o2), "--only", "map"]) == 0
    m1, m2 = (yaml.safe_load((o / "map" / "two.yaml").read_text()) for o in (o1, o2))
    assert (m1["resolution"], m2["resolution"]) == (0.1, 0.05)
    a1, a2 = (np.array(Image.open(o / "map" / "two.pgm")) for o in (o1, o2))
    assert a1.shape == (99, 88) and a2.shape == (198, 176)  # y 2.3..11.2, x 2.8..10.6, + 2 × 0.5 m margin

    def at(img: np.ndarray, meta: dict, x: float, y: float) -> int:
        res, (ox, oy, _) = meta["resolution"], meta["origin"]
        return int(img[img.shape[0] - 1 - math.floor((y - oy) / res), math.floor((x - ox) / res)])

    # window win (z 1..2 m in a's wall 0, centre (5, 5.6)): an obstacle at 0.7 m, a gap at 1.5 m
    assert at(a1, m1, 5.0, 5.6) == 255 and at(a2, m2, 5.0, 5.6) == 0
    assert main(["build", str(plan), "-o", str(tmp_path / "o3"), "--resolution", "0"]) == 2
    assert "--resolution must be positive" in capsys.readouterr().err and not (tmp_path / "o3").exists()
