"""Hypothesis: random multi-room rectangular plans build, with the map and mesh properties checked against the
geometry written by hand; the map's scanline rasteriser agrees with shapely; random variation seeds reproduce."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from exsce.env.geometry import build
from exsce.env.language import read_plan
from exsce.env.outputs import mesh, occupancy
from exsce.env.variation import variant_text

RES, MARGIN, FLOOR, HEIGHT, DOOR_H = 0.05, 0.5, 0.05, 2.5, 2.0  # map defaults, floor slab, walls, doors


@dataclass
class Room:
    cx: float
    cy: float
    w: float  # along x
    length: float  # along y


@dataclass
class Door:
    left: int  # between room `left` and room `left + 1`
    y0: float
    y1: float  # world y range


@dataclass
class Case:
    """The plan's text and its geometry by hand: rooms and doors in r0's frame, r0 at (x0, y0) turned by yaw."""

    text: str
    t: float
    rooms: list[Room]
    doors: list[Door]
    x0: float
    y0: float
    yaw: float

    def world(self, x: float, y: float) -> tuple[float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x0 + c * x - s * y, self.y0 + s * x + c * y


@st.composite
def row_of_rooms(draw: st.DrawFn) -> Case:
    """2–4 rectangular rooms in a row along r0's x axis, each placed against the previous one (``spaced``), with a
    door through some of the shared walls; half of the rows axis-aligned, half turned."""
    t = draw(st.sampled_from([0.05, 0.1, 0.15, 0.2, 0.3]))
    n = draw(st.integers(2, 4))
    x0, y0 = draw(st.floats(-5, 5)), draw(st.floats(-5, 5))
    yaw = draw(st.one_of(st.just(0.0), st.floats(-math.pi, math.pi)))
    rooms = [Room(0.0, 0.0, draw(st.floats(1.0, 4.0)), draw(st.floats(1.0, 4.0)))]
    body = [
        f"""    Space r0:
        shape: Rectangle width={rooms[0].w!r} m, length={rooms[0].length!r} m
        location:
            from: world
            to: this
            pose:
                translation: x: {x0!r} m, y: {y0!r} m
                rotation: {yaw!r} rad
"""
    ]
    doors: list[Door] = []
    openings = []
    for i in range(1, n):
        prev = rooms[-1]
        w, length = draw(st.floats(1.0, 4.0)), draw(st.floats(1.0, 4.0))
        # offset along prev's right wall (its x axis points to -y); keep an overlap of >= 0.8 m between the rooms
        lim = (prev.length + length) / 2 - 0.8
        off = draw(st.floats(-lim, lim))
        room = Room(prev.cx + prev.w / 2 + 2 * t + w / 2, prev.cy - off, w, length)
        rooms.append(room)
        body.append(
            f"""    Space r{i}:
        shape: Rectangle width={w!r} m, length={length!r} m
        location:
            from: r{i - 1}.walls[1]
            to: this.walls[3]
            pose:
                translation: x: {off!r} m, y: 0.0 m
                rotation: 0.0 deg
            spaced
"""
        )
        if draw(st.booleans()):
            lo = max(prev.cy - prev.length / 2, room.cy - room.length / 2)
            hi = min(prev.cy + prev.length / 2, room.cy + room.length / 2)
            dw = draw(st.floats(0.3, min(1.2, hi - lo - 0.1)))
            # a fraction of the free span: its two ends can cross by one rounding when dw takes all of it
            yc = lo + dw / 2 + 0.05 + draw(st.floats(0.0, 1.0)) * max(0.0, hi - lo - dw - 0.1)
            doors.append(Door(i - 1, yc - dw / 2, yc + dw / 2))
            # x along r{i-1}.walls[1] (pointing to -y) from that wall's midpoint
            openings.append(
                f"""    Entryway d{i}:
        in: r{i - 1}.walls[1] and r{i}.walls[3]
        shape: Rectangle width={dw!r} m, height={DOOR_H!r} m
        pose:
            translation: x: {prev.cy - yc!r} m, y: 0.0 m, z: 0.0 m
            rotation: 0.0 deg
"""
            )
    text = (
        "Floor plan: row\n"
        + "".join(body + openings)
        + f"    Default values:\n        Wall thickness: {t!r} m\n        Wall height: {HEIGHT!r} m\n"
    )
    return Case(text, t, rooms, doors, x0, y0, yaw)


def _bounds(c: Case) -> tuple[float, float, float, float]:
    """Plan bounds by hand: the corners of every room's outer wall faces (its rectangle grown by t), in the world."""
    t = c.t
    pts = np.array(
        [
            c.world(r.cx + sx * (r.w / 2 + t), r.cy + sy * (r.length / 2 + t))
            for r in c.rooms
            for sx in (-1, 1)
            for sy in (-1, 1)
        ]
    )
    return pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max()


def _flood(free: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """4-connected region of ``free`` containing ``start`` (repeated dilation; independent of the map code)."""
    reach = np.zeros_like(free)
    reach[start] = True
    while True:
        grown = reach.copy()
        grown[1:] |= reach[:-1]
        grown[:-1] |= reach[1:]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown &= free
        if (grown == reach).all():
            return reach
        reach = grown


@settings(max_examples=12, deadline=None)
@given(c=row_of_rooms())
def test_random_row_of_rooms_map(c: Case) -> None:
    g = build(read_plan(c.text, "row.floorplan", "v1"))
    grid = occupancy.rasterise(g)
    cells = grid.cells
    xmin, ymin, xmax, ymax = _bounds(c)
    # the map's extent and origin by hand
    span = (ymax - ymin + 2 * MARGIN) / RES, (xmax - xmin + 2 * MARGIN) / RES
    assert cells.shape == tuple(math.ceil(s - 1e-6) for s in span)  # whole cells (1e-6: rounding in this test)
    np.testing.assert_allclose(grid.origin, (xmin - MARGIN, ymin - MARGIN), atol=1e-12)
    h = cells.shape[0]

    def px(xl: float, yl: float) -> tuple[int, int]:  # a point in r0's frame -> pixel, by the documented mapping
        x, y = c.world(xl, yl)
        return h - 1 - math.floor((y - (ymin - MARGIN)) / RES), math.floor((x - (xmin - MARGIN)) / RES)

    # the known corner: the outer bottom-left corner of r0 is occupied; half a cell further out is unknown
    first = c.rooms[0]
    if c.yaw == 0.0:  # r0's outer corner is then at the map's left edge, 0.5 m (10 cells) in
        corner = (first.cx - first.w / 2 - c.t, first.cy - first.length / 2 - c.t)
        assert px(corner[0] + 0.01, corner[1] + 0.01)[1] == 10
        assert cells[px(corner[0] + 0.01, corner[1] + 0.01)] == occupancy.OCCUPIED
        assert cells[px(corner[0] - 0.06, corner[1] - 0.06)] == occupancy.UNKNOWN
        assert cells[px(corner[0] + 0.01, corner[1] + 0.01)[0], 0] == occupancy.UNKNOWN
    for r in c.rooms:  # well inside each space
        assert cells[px(r.cx, r.cy)] == occupancy.FREE
    # wall centre lines (t/2 outside each room edge), away from the doors
    for i, r in enumerate(c.rooms):
        left, right, bottom, top = r.cx - r.w / 2, r.cx + r.w / 2, r.cy - r.length / 2, r.cy + r.length / 2
        for s in np.linspace(0.02, 0.98, 9):
            x, y = left + s * r.w, bottom + s * r.length
            assert cells[px(x, top + c.t / 2)] == occupancy.OCCUPIED
            assert cells[px(x, bottom - c.t / 2)] == occupancy.OCCUPIED
            for xc, side in ((left - c.t / 2, i - 1), (right + c.t / 2, i)):
                in_door = any(d.left == side and d.y0 - 2 * RES <= y <= d.y1 + 2 * RES for d in c.doors)
                if not in_door:
                    assert cells[px(xc, y)] == occupancy.OCCUPIED, (i, xc, y)
    for d in c.doors:  # the middle of each doorway, across both walls, is free
        x = c.rooms[d.left].cx + c.rooms[d.left].w / 2
        for dx in (0.01, c.t, 2 * c.t - 0.01):
            assert cells[px(x + dx, (d.y0 + d.y1) / 2)] == occupancy.FREE
    # flood fill from r0 reaches exactly the rooms joined to it by a chain of doors
    reach = _flood(cells == occupancy.FREE, px(first.cx, first.cy))
    joined = {0}
    for d in sorted(c.doors, key=lambda d: d.left):
        if d.left in joined:
            joined.add(d.left + 1)
    assert {i for i, r in enumerate(c.rooms) if reach[px(r.cx, r.cy)]} == joined


@settings(max_examples=12, deadline=None)
@given(c=row_of_rooms())
def test_random_row_of_rooms_mesh(c: Case) -> None:
    g = build(read_plan(c.text, "row.floorplan", "v1"))
    parts = mesh.parts(g)
    t = c.t
    for i, r in enumerate(c.rooms):
        for k, (length, side) in enumerate([(r.w, None), (r.length, i), (r.w, None), (r.length, i - 1)]):
            part = parts[f"r{i}-wall-{k}"]
            assert part.is_watertight and part.is_winding_consistent
            # both corners convex and mitred: a trapezoid of mean length L + t, minus each door through it
            doors = [d for d in c.doors if side is not None and d.left == side]
            expected = (length + t) * t * HEIGHT - sum((d.y1 - d.y0) * DOOR_H * t for d in doors)
            assert part.volume == pytest.approx(expected, abs=1e-9)
    xmin, ymin, xmax, ymax = _bounds(c)
    allm = trimesh.util.concatenate(list(parts.values()))
    np.testing.assert_allclose(allm.bounds, [[xmin, ymin, -FLOOR], [xmax, ymax, HEIGHT]], atol=1e-9)


@st.composite
def polygon(draw: st.DrawFn) -> shapely.Geometry:
    """A random simple polygon (star-shaped around a centre), sometimes with a hole."""
    cx, cy = draw(st.floats(0.0, 4.0)), draw(st.floats(0.0, 4.0))
    n = draw(st.integers(3, 9))
    angles = np.sort(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n, unique=True)))
    radii = draw(st.lists(st.floats(0.3, 2.0), min_size=n, max_size=n))
    pts = [(cx + r * math.cos(a), cy + r * math.sin(a)) for a, r in zip(angles, radii, strict=True)]
    if draw(st.booleans()):
        pts = pts[::-1]  # either orientation
    poly = shapely.Polygon(pts)
    if not poly.is_valid or poly.area < 1e-3:
        return shapely.box(cx, cy, cx + 0.5, cy + 0.7)
    if draw(st.booleans()):
        hole = shapely.Point(cx, cy).buffer(0.2, quad_segs=3)
        if poly.contains(hole):
            poly = poly.difference(hole)
    return poly


@settings(max_examples=30, deadline=None)
@given(polys=st.lists(polygon(), min_size=1, max_size=3), res=st.sampled_from([0.05, 0.1, 0.13]))
def test_scanline_coverage_matches_shapely(polys: list[shapely.Geometry], res: float) -> None:
    """The map's vectorised rasteriser equals shapely's point-in-polygon test on every cell centre not within
    1e-7 m of a boundary, for overlapping polygons with holes, in either orientation."""
    grid = occupancy.Grid(np.zeros((int(9 / res), int(8 / res)), np.uint8), (-2.1, -2.3), res)
    mask = occupancy.coverage(grid, polys)
    h, w = grid.cells.shape
    xs, ys = np.meshgrid(-2.1 + (np.arange(w) + 0.5) * res, -2.3 + (np.arange(h)[::-1] + 0.5) * res)
    union = shapely.unary_union(polys)
    ref = shapely.contains_xy(union, xs, ys)
    near = shapely.dwithin(union.boundary, shapely.points(xs, ys), 1e-7)
    assert (mask == ref)[~near].all()


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_random_variation_seeds_reproduce(seed: int) -> None:
    data = Path(__file__).parent / "data" / "floorplan"
    a = variant_text(data / "hbrs.floorplan", data / "hbrs_positive.variation", seed)
    b = variant_text(data / "hbrs.floorplan", data / "hbrs_positive.variation", seed)
    assert a == b and a[0] == f"hbrs_{seed}.floorplan" and f"seed {seed} " in a[1].splitlines()[0]
    build(read_plan(a[1], a[0], "v1"))


@settings(max_examples=10, deadline=None)
@given(
    t=st.floats(0.005, 0.05),
    yaw=st.floats(-math.pi, math.pi),
    w=st.floats(0.5, 3.0),
    length=st.floats(0.5, 3.0),
)
def test_walls_thinner_than_a_cell_never_vanish(t: float, yaw: float, w: float, length: float) -> None:
    """A closed room with walls down to a tenth of a cell, at any angle: no 4-connected path of unoccupied cells
    leads from inside it to the map's border."""
    text = f"""Floor plan: thin
    Space s:
        shape: Rectangle width={w!r} m, length={length!r} m
        location:
            from: world
            to: this
            pose:
                translation: x: 0.3 m, y: -0.2 m
                rotation: {yaw!r} rad
    Default values:
        Wall thickness: {t!r} m
        Wall height: 2.5 m
"""
    grid = occupancy.rasterise(build(read_plan(text, "thin", "v1")))
    inside = _flood(grid.cells != occupancy.OCCUPIED, grid.pixel(0.3, -0.2))
    assert inside.any() and not (inside[0].any() or inside[-1].any() or inside[:, 0].any() or inside[:, -1].any())
