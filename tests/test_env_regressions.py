"""Regressions of the known bugs of the original FloorPlan tools (research floorplan-bdd.md §1.11) not covered
elsewhere: bug 2 (``deg`` honoured; spaces with a z translation rejected), bug 6 (openings) and bug 7 (variations).
Bugs 1, 3, 4 and the ``rad`` half of bug 2 are in test_env_outputs.py::test_regressions_of_the_originals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from exsce.env.cli import main
from exsce.env.geometry import build
from exsce.env.language import load_plan, read_plan
from exsce.env.variation import draws, load_variation, sample, variant_text
from exsce.errors import ModelError

ROOM = """Floor plan: t
    Space a:
        shape: Rectangle width=4.0 m, length=3.0 m
        location:
            from: world
            to: this
            pose:
                translation: x: 1.0 m, y: 2.0 m{z}
                rotation: {rot}
{more}    Default values:
        Wall thickness: 0.2 m
        Wall height: 2.5 m
"""

DOOR = """    Entryway door:
        in: {walls}
        shape: Rectangle width={w} m, height=2.0 m
        pose:
            translation: x: {x} m, y: {y} m, z: 0.0 m
            rotation: 0.0 deg
"""

SECOND = """    Space b:
        shape: Rectangle width=3.0 m, length=3.0 m
        location:
            from: {wrt}
            to: this{of}
            pose:
                translation: x: {x} m, y: {y} m
                rotation: {rot}
{flags}
"""


def room(z: str = "", rot: str = "0.0 deg", more: str = "") -> str:
    return ROOM.format(z=z, rot=rot, more=more)


def yaw(t: np.ndarray) -> float:
    return math.atan2(t[1, 0], t[0, 0])


# --- bug 2: angle units, and z of spaces -----------------------------------------------------------------------


def test_deg_is_converted_to_radians() -> None:
    for text, expected in [(room(rot="90.0 deg"), math.pi / 2), (room(rot="-30.0 deg"), -math.pi / 6)]:
        assert yaw(build(read_plan(text, "t", "v1")).spaces[0].world) == pytest.approx(expected, abs=1e-12)
    v = "Floor plan: t\n    degrees turn = 45.0 deg\n" + room(rot="turn").split("\n", 1)[1]
    assert yaw(build(read_plan(v, "t", "v1")).spaces[0].world) == pytest.approx(math.pi / 4, abs=1e-12)
    # the same angle written in both units places the space identically
    a = build(read_plan(room(rot="0.5 rad"), "t", "v1")).spaces[0].world
    b = build(read_plan(room(rot=f"{math.degrees(0.5)!r} deg"), "t", "v1")).spaces[0].world
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_space_with_z_translation_is_rejected(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ModelError, match="a: spaces stand on the floor: z must be 0"):
        build(read_plan(room(z=", z: 1.0 m"), "t", "v1"))
    build(read_plan(room(z=", z: 0.0 m"), "t", "v1"))  # z = 0 may be written
    v2 = tmp_path / "t.fpm"
    v2.write_text(
        "Floor plan: t\n    Defaults:\n        walls:\n            thickness: 0.2 m\n            height: 2.5 m\n"
        "    Space a:\n        shape: Rectangle width=4.0 m, length=3.0 m\n        location:\n"
        "            wrt: world\n            of: this\n            translation: x: 1.0 m, z: 0.5 m\n"
    )
    out = tmp_path / "out"
    assert main(["build", str(v2), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "t.fpm:11:36: a: 'z' is not allowed here (only x, y)" in err and "Traceback" not in err
    assert not out.exists()


# --- bug 6: openings -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("door", "message"),
    [
        # outside its wall (the wall spans x -2..2): names the opening and the wall
        (dict(walls="a.walls[0]", w="1.0", x="2.2", y="0.0"), r"door: opening \(x 1.7..2.7 m.*wall 'a-wall-0'"),
        # a y translation would move the opening out of the wall plane
        (dict(walls="a.walls[0]", w="1.0", x="0.0", y="0.1"), "door: an opening sits in its wall: its y translation"),
    ],
)
def test_opening_validated_against_its_wall(door: dict[str, str], message: str) -> None:
    with pytest.raises(ModelError, match=message):
        build(read_plan(room(more=DOOR.format(**door)), "t", "v1"))


def _two(wrt: str, of: str, x: float, y: float, rot: str, flags: str, door_walls: str) -> str:
    second = SECOND.format(wrt=wrt, of=of, x=x, y=y, rot=rot, flags=flags)
    return room(more=second + DOOR.format(walls=door_walls, w="1.0", x="0.0", y="0.0"))


def test_door_through_two_walls_must_join_adjacent_parallel_walls() -> None:
    ok = _two("a.walls[1]", ".walls[3]", 0.0, 0.0, "0.0 deg", "            spaced", "a.walls[1] and b.walls[3]")
    g = build(read_plan(ok, "t", "v1"))
    door = g.openings[0]
    assert door.walls == ["a-wall-1", "b-wall-3"] and door.depth == pytest.approx((0.0, 0.4))  # both walls
    # b's wall 1 m out, not spaced: its slab is 0.8..1.0 m in a's wall frame, a's 0..0.2 m
    apart = _two("a.walls[1]", ".walls[3]", 0.0, 1.0, "0.0 deg", "", "a.walls[1] and b.walls[3]")
    with pytest.raises(ModelError, match=r"door: walls 'a-wall-1' and 'b-wall-3' are not adjacent \(0.6 m apart\)"):
        build(read_plan(apart, "t", "v1"))
    skew = _two("a.walls[1]", ".walls[3]", 0.0, 0.0, "0.3 rad", "            spaced", "a.walls[1] and b.walls[3]")
    with pytest.raises(ModelError, match="door: walls 'a-wall-1' and 'b-wall-3' are not parallel"):
        build(read_plan(skew, "t", "v1"))


V2_DOOR = """Floor plan: t
    Defaults:
        walls:
            thickness: 0.2 m
            height: 2.5 m
    Space a:
        shape: Rectangle width=4.0 m, length=3.0 m
        location:
            wrt: world
            of: this
            translation: x: 1.0 m, y: 2.0 m
    Entryway door:
        shape: Rectangle width=1.0 m, height=2.0 m
        location:
            in: a.walls[0]
            translation: x: 0.5 m, z: {z} m
"""


def test_v1_bottom_and_v2_centre_anchored_openings_agree() -> None:
    """v1 writes an opening's bottom, v2 its centre: the same door written each way gives the same cut and frame."""
    v1 = build(read_plan(room(more=DOOR.format(walls="a.walls[0]", w="1.0", x="0.5", y="0.0")), "t", "v1"))
    v2 = build(read_plan(V2_DOOR.format(z="1.0"), "t", "v2"))
    for g in (v1, v2):
        (cut,) = g.wall("a-wall-0").cuts
        assert (cut.x0, cut.x1, cut.z0, cut.z1) == pytest.approx((0.0, 1.0, 0.0, 2.0))
    np.testing.assert_allclose(v1.openings[0].world, v2.openings[0].world, atol=1e-12)
    with pytest.raises(ModelError, match=r"door: opening \(x 0..1 m, z -1..1 m\)"):  # v2 z = 0: half below the floor
        build(read_plan(V2_DOOR.format(z="0.0"), "t", "v2"))


# --- bug 7: variations ---------------------------------------------------------------------------------------------


def _files(tmp_path: Path, plan: str, variation: str, suffix: str = ".floorplan") -> tuple[Path, Path]:
    p, v = tmp_path / f"t{suffix}", tmp_path / "t.variation"
    p.write_text(plan)
    v.write_text(f'import "t{suffix}"\n\n' + variation)
    return p, v


def _samples(plan: Path, var: Path, n: int) -> list[list[float]]:
    _, model = load_variation(var)
    ds = draws(load_plan(plan), model, str(var))
    rng = np.random.default_rng(3)
    return [[sample(d, rng) for d in ds] for _ in range(n)]


def test_discrete_probabilities_sum_to_one_within_rounding(tmp_path: Path) -> None:
    assert 0.7 + 0.2 + 0.1 != 1.0  # the float sum the originals compared with ==
    p, v = _files(tmp_path, room(), "a: {\n    shape.width : discrete([(0.7, 4.0 m), (0.2, 5.0 m), (0.1, 6.0 m)])\n}\n")
    values = {s[0] for s in _samples(p, v, 200)}
    assert values == {4.0, 5.0, 6.0}


def test_uniform_interval_and_bounded_normal(tmp_path: Path) -> None:
    var = (
        "a: {\n    shape.width : uniform(low=3.0 m, high=5.0 m)\n"
        "    location.pose.translation.x : normal(mean=0.0, std=10.0, min=-1.0, max=1.0)\n}\n"
    )
    p, v = _files(tmp_path, room(), var)
    s = np.array(_samples(p, v, 300))
    assert ((s[:, 0] >= 3.0) & (s[:, 0] <= 5.0)).all() and len(set(s[:, 0])) == 300  # the interval, not a list
    assert ((s[:, 1] >= -1.0) & (s[:, 1] <= 1.0)).all() and s[:, 1].std() > 0.3  # bounds kept, not collapsed


def test_variant_keeps_not_aligned(tmp_path: Path) -> None:
    plan = _two("a.walls[1]", ".walls[3]", 0.0, 0.0, "0.0 deg", "            not aligned", "a.walls[1]")
    p, v = _files(tmp_path, plan, "a: {\n    shape.width : uniform([4.0, 4.0])\n}\n")
    name, text = variant_text(p, v, 7)
    assert "not aligned" in text
    orig, variant = build(load_plan(p)), build(read_plan(text, name, "v1"))
    np.testing.assert_allclose(variant.spaces[1].world, orig.spaces[1].world, atol=1e-12)


def test_v2_variant_keeps_wall_index_zero(tmp_path: Path) -> None:
    plan = V2_DOOR.format(z="1.0") + (
        "    Space b:\n        shape: Rectangle width=2.0 m, length=2.0 m\n        location:\n"
        "            wrt: a.walls[0]\n            of: this.walls[0]\n            translation: x: 0.5 m\n"
    )
    p, v = _files(tmp_path, plan, "door: {\n    location.translation.x : uniform([0.5, 0.5])\n}\n", ".fpm")
    name, text = variant_text(p, v, 1)
    assert "wrt: a.walls[0]" in text and "of: this.walls[0]" in text and "in: a.walls[0]" in text
    orig, variant = build(load_plan(p)), build(read_plan(text, name, "v2"))
    np.testing.assert_allclose(variant.spaces[1].world, orig.spaces[1].world, atol=1e-12)


PILLARS = """        features:
            Column pillar:
                shape: Rectangle width=0.2 m, length=0.2 m
                height: 2.0 m
                from: this
                pose:
                    translation: x: 0.0 m, y: 0.0 m, z: 0.0 m
                    rotation: 0.0 deg
"""


def test_v1_feature_targeted_by_space_and_name(tmp_path: Path) -> None:
    """Two spaces each with a column 'pillar': ``b.pillar`` varies b's only."""
    second = SECOND.format(wrt="world", of="", x=9.0, y=0.0, rot="0.0 deg", flags="").rstrip("\n") + "\n"
    plan = room(more=second).replace("rotation: 0.0 deg\n", "rotation: 0.0 deg\n" + PILLARS)
    p, v = _files(tmp_path, plan, "b.pillar: {\n    pose.translation.x : uniform([1.0, 1.0])\n}\n")
    name, text = variant_text(p, v, 0)
    g = build(read_plan(text, name, "v1"))
    pillars = {f.name: f.world[:2, 3] for f in g.features}
    np.testing.assert_allclose(pillars["a-pillar"], [1.0, 2.0], atol=1e-12)  # a's centre: unchanged
    np.testing.assert_allclose(pillars["b-pillar"], [10.0, 0.0], atol=1e-12)  # b's centre + 1 m
