"""Occupancy grid for ROS ``map_server``: PGM (P5) + YAML.

World→pixel: ``col = floor((x − origin_x) / res)``, ``row = height − 1 − floor((y − origin_y) / res)``;
the map covers the plan's bounds (outer wall faces included) plus ``margin``.  A cell is classified by its
centre: occupied where there is material (obstacles grown by half a cell, so a cell an obstacle touches is
occupied and thin walls never vanish) at ``laser_height`` (walls minus openings spanning that height,
columns and dividers reaching it), free inside spaces and openings, unknown elsewhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import Polygon as SPolygon

from exsce.env.geometry import Geometry

FREE, OCCUPIED, UNKNOWN = 255, 0, 205


@dataclass(frozen=True)
class MapConfig:
    """Map parameters (defaults as in ROS map_saver and the original tool)."""

    resolution: float = 0.05
    laser_height: float = 0.7
    margin: float = 0.5
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196


@dataclass
class Grid:
    """The grid (row 0 = north) and the world position of its lower-left corner."""

    cells: np.ndarray
    origin: tuple[float, float]
    resolution: float

    def pixel(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding world point (x, y)."""
        col = math.floor((x - self.origin[0]) / self.resolution)
        row = self.cells.shape[0] - 1 - math.floor((y - self.origin[1]) / self.resolution)
        return row, col


def _fill(grid: Grid, geom: shapely.Geometry, value: int) -> None:
    if geom.is_empty:
        return
    xmin, ymin, xmax, ymax = geom.bounds
    r, ox, oy = grid.resolution, grid.origin[0], grid.origin[1]
    h, w = grid.cells.shape
    c0, c1 = max(0, math.floor((xmin - ox) / r)), min(w - 1, math.floor((xmax - ox) / r))
    b0, b1 = max(0, math.floor((ymin - oy) / r)), min(h - 1, math.floor((ymax - oy) / r))
    if c1 < c0 or b1 < b0:
        return
    cols = np.arange(c0, c1 + 1)
    rows_from_bottom = np.arange(b0, b1 + 1)
    xs, ys = np.meshgrid(ox + (cols + 0.5) * r, oy + (rows_from_bottom + 0.5) * r)
    shapely.prepare(geom)
    inside = shapely.contains_xy(geom, xs, ys)
    rr, cc = np.nonzero(inside)
    grid.cells[h - 1 - rows_from_bottom[rr], cols[cc]] = value


def occupied_parts(geom: Geometry, laser_height: float) -> list[shapely.Geometry]:
    """Where there is material at ``laser_height`` (world x, y), one polygon per element."""
    parts = []
    for w in geom.walls:
        if w.height <= laser_height:
            continue
        fp = SPolygon(w.footprint_local())
        for c in w.cuts:
            if c.z0 <= laser_height <= c.z1:
                fp = fp.difference(shapely.box(c.x0, -1.0, c.x1, w.thickness + 1.0))
        if not fp.is_empty:
            parts.append(shapely.affinity.affine_transform(fp, _affine(w.world)))
    parts += [SPolygon(f.polygon_world()) for f in geom.features if f.z0 <= laser_height <= f.z1]
    return parts


def free_parts(geom: Geometry, laser_height: float) -> list[shapely.Geometry]:
    """Spaces, and the passages of openings spanning ``laser_height`` (world x, y)."""
    parts = [SPolygon(s.polygon_world()) for s in geom.spaces]
    frames = {w.name: w for w in geom.walls}
    for o in geom.openings:
        wa = frames[o.walls[0]]
        cut = next(c for c in wa.cuts if c.opening == o.name)
        if cut.z0 <= laser_height <= cut.z1:
            passage = shapely.box(cut.x0, o.depth[0], cut.x1, o.depth[1])
            parts.append(shapely.affinity.affine_transform(passage, _affine(wa.world)))
    return parts


def _affine(t: np.ndarray) -> list[float]:
    return [t[0, 0], t[0, 1], t[1, 0], t[1, 1], t[0, 3], t[1, 3]]


def rasterise(geom: Geometry, cfg: MapConfig = MapConfig()) -> Grid:
    """The occupancy grid of ``geom``."""
    xmin, ymin, _, xmax, ymax, _ = geom.bounds()
    r = cfg.resolution
    ox, oy = xmin - cfg.margin, ymin - cfg.margin
    w = math.ceil((xmax + cfg.margin - ox) / r)
    h = math.ceil((ymax + cfg.margin - oy) / r)
    grid = Grid(np.full((h, w), UNKNOWN, dtype=np.uint8), (ox, oy), r)
    for part in free_parts(geom, cfg.laser_height):
        _fill(grid, part, FREE)
    for part in occupied_parts(geom, cfg.laser_height):  # a cell an obstacle touches is occupied
        _fill(grid, part.buffer(r / 2, join_style="mitre"), OCCUPIED)
    return grid


def pgm_bytes(grid: Grid) -> bytes:
    """Binary PGM (P5, maxval 255)."""
    h, w = grid.cells.shape
    return f"P5\n{w} {h}\n255\n".encode("ascii") + grid.cells.tobytes()


def yaml_text(image: str, grid: Grid, cfg: MapConfig) -> str:
    """The map_server YAML (``mode: trinary``; origin = lower-left corner of the image)."""
    ox, oy = float(grid.origin[0]), float(grid.origin[1])
    return (
        f"image: {image}\n"
        "mode: trinary\n"
        f"resolution: {cfg.resolution!r}\n"
        f"origin: [{ox!r}, {oy!r}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {cfg.occupied_thresh!r}\n"
        f"free_thresh: {cfg.free_thresh!r}\n"
    )


def write(geom: Geometry, out: Path, cfg: MapConfig = MapConfig()) -> list[Path]:
    """``map/<name>.pgm`` and ``map/<name>.yaml`` under ``out``."""
    grid = rasterise(geom, cfg)
    (out / "map").mkdir(parents=True, exist_ok=True)
    pgm, yml = out / "map" / f"{geom.name}.pgm", out / "map" / f"{geom.name}.yaml"
    pgm.write_bytes(pgm_bytes(grid))
    yml.write_text(yaml_text(pgm.name, grid, cfg), encoding="utf-8")
    return [pgm, yml]
