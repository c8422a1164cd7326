"""Occupancy grid for ROS ``map_server``: PGM (P5) + YAML.

World→pixel: ``col = floor((x − origin_x) / res)``, ``row = height − 1 − floor((y − origin_y) / res)``;
the map covers the plan's bounds (outer wall faces included) plus ``margin``.  A cell is classified by its
centre: occupied where there is material at ``laser_height`` (walls minus openings spanning that height,
columns and dividers reaching it), grown by just under half a cell with mitred corners, so a cell an
axis-aligned obstacle overlaps is occupied and no 4-connected path of unoccupied cells crosses a wall,
however thin; free inside spaces and openings; unknown elsewhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import Polygon as SPolygon
from shapely.geometry.polygon import orient

from exsce.env.geometry import Geometry
from exsce.errors import UsageError

FREE, OCCUPIED, UNKNOWN = 255, 0, 205
SPAN_TOL = 1e-9  # cells
GROWTH_SLACK = 1e-9  # m: keeps cell centres at exactly half a cell from an obstacle out of it
#: Most cells of a map (drawing it takes about 15 bytes per cell): 350 m × 350 m at 5 cm.
MAX_CELLS = 50_000_000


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


def coverage(grid: Grid, parts: list[shapely.Geometry]) -> np.ndarray:
    """Boolean mask (grid layout, row 0 = north) of the cells whose centre lies inside the union of ``parts``.

    A scanline over the cell-centre rows, vectorised over every edge of every ring at once: each edge crossing
    a row adds its direction (±1) at the first cell centre right of the crossing; the cumulative sum along the
    row is the winding number at each centre, non-zero inside the union (rings oriented consistently).  Edges
    are half-open in y and crossings in x, so a centre exactly on a boundary counts on the lower/left side only.
    """
    h, w = grid.cells.shape
    r, ox, oy = grid.resolution, grid.origin[0], grid.origin[1]
    polys = [orient(p) for p in shapely.get_parts(np.asarray(parts, dtype=object)) if not p.is_empty]
    rings = shapely.get_rings(np.asarray(polys, dtype=object))
    xy, ring = shapely.get_coordinates(rings, return_index=True)
    same = ring[:-1] == ring[1:]  # consecutive vertices of one (closed) ring form an edge
    x1, y1, x2, y2 = xy[:-1, 0][same], xy[:-1, 1][same], xy[1:, 0][same], xy[1:, 1][same]
    keep = y1 != y2
    x1, y1, x2, y2 = x1[keep], y1[keep], x2[keep], y2[keep]
    # rows k (from the bottom) whose centre oy + (k + 0.5) r lies in [min(y1, y2), max(y1, y2))
    k0 = np.clip(np.ceil((np.minimum(y1, y2) - oy) / r - 0.5), 0, h).astype(np.int64)
    k1 = np.clip(np.ceil((np.maximum(y1, y2) - oy) / r - 0.5), 0, h).astype(np.int64)
    counts = k1 - k0
    edge = np.repeat(np.arange(len(counts)), counts)
    k = k0[edge] + np.arange(len(edge)) - np.repeat(np.cumsum(counts) - counts, counts)
    yc = oy + (k + 0.5) * r
    xc = x1[edge] + (yc - y1[edge]) * (x2[edge] - x1[edge]) / (y2[edge] - y1[edge])
    col = np.clip(np.ceil((xc - ox) / r - 0.5), 0, w).astype(np.int64)
    sign = np.where(y2[edge] > y1[edge], 1, -1)
    winding = np.bincount(k * (w + 1) + col, weights=sign, minlength=h * (w + 1)).reshape(h, w + 1)
    inside = np.cumsum(winding[:, :w], axis=1) != 0
    return inside[::-1]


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
    # whole cells over bounds + margin; a span that is a whole number of cells up to rounding gets no extra cell
    w = math.ceil((xmax + cfg.margin - ox) / r - SPAN_TOL)
    h = math.ceil((ymax + cfg.margin - oy) / r - SPAN_TOL)
    if w * h > MAX_CELLS:
        raise UsageError(
            f"{geom.name}: the map would be {w} × {h} cells, more than {MAX_CELLS:,}: "
            f"give a coarser --resolution (now {r:g} m) or leave the map out (--only)"
        )
    grid = Grid(np.full((h, w), UNKNOWN, dtype=np.uint8), (ox, oy), r)
    free = free_parts(geom, cfg.laser_height)
    if free:
        grid.cells[coverage(grid, free)] = FREE
    # a cell an obstacle overlaps is occupied: obstacles grown by (just under) half a cell, so a cell that only
    # touches one along its border stays as it is, and a wall thinner than a cell still covers a centre per row
    grown = [p.buffer(r / 2 - GROWTH_SLACK, join_style="mitre") for p in occupied_parts(geom, cfg.laser_height)]
    if grown:
        grid.cells[coverage(grid, grown)] = OCCUPIED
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


def files(geom: Geometry, cfg: MapConfig = MapConfig()) -> dict[str, str | bytes]:
    """``map/<name>.pgm`` and ``map/<name>.yaml``."""
    grid = rasterise(geom, cfg)
    pgm = f"{geom.name}.pgm"
    return {f"map/{pgm}": pgm_bytes(grid), f"map/{geom.name}.yaml": yaml_text(pgm, grid, cfg)}
