"""The ROS map (PGM + YAML) read back the way ROS ``map_server`` reads it.

An independent reader following map_server's documented rules (wiki.ros.org/map_server, "YAML
format"; nav2_map_server's ``loadMapFromFile``): the image's mean channel value ``x`` (``255 − x``
when ``negate``), ``p = (255 − x) / 255``; in ``trinary`` mode a cell is occupied (100) if
``p > occupied_thresh``, free (0) if ``p < free_thresh``, else unknown (−1). Image row 0 is the top,
``origin`` is the pose of the lower-left pixel. Compared to the plan's geometry at a free point,
a wall point and a point in the margin outside the building.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from exsce.env.geometry import build
from exsce.env.language import read_plan
from exsce.env.outputs import occupancy, write_all
from floorplan_support import one_room

# walls 0.2 m thick: inner faces at x = ±2, y = ±1.5
ROOM = one_room("room", 4.0, 3.0)
OCCUPIED, FREE, UNKNOWN = 100, 0, -1


def _pgm(data: bytes) -> np.ndarray:
    """A binary PGM (P5, maxval < 256) as a (rows, cols) array, row 0 at the top."""
    fields: list[bytes] = []
    pos = 0
    while len(fields) < 4:
        while data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos)
            continue
        end = pos
        while not data[end : end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    magic, w, h, maxval = fields[0], int(fields[1]), int(fields[2]), int(fields[3])
    assert magic == b"P5" and maxval == 255
    pixels = np.frombuffer(data[pos + 1 : pos + 1 + w * h], dtype=np.uint8)
    assert pixels.size == w * h
    return pixels.reshape(h, w)


def map_server_read(yaml_path: Path) -> tuple[np.ndarray, dict]:
    """The occupancy values (−1/0/100, row 0 at the bottom as in nav_msgs/OccupancyGrid) and the YAML."""
    meta = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    assert meta.get("mode", "trinary") == "trinary"
    x = _pgm((yaml_path.parent / meta["image"]).read_bytes()).astype(float)
    if meta["negate"]:
        x = 255.0 - x
    p = (255.0 - x) / 255.0
    occ = np.where(p > meta["occupied_thresh"], OCCUPIED, np.where(p < meta["free_thresh"], FREE, UNKNOWN))
    return occ[::-1], meta


def test_map_read_with_map_server_rules_matches_the_plan(tmp_path: Path) -> None:
    write_all(build(read_plan(ROOM, "room.floorplan", "v1")), tmp_path, ["map"])
    grid, meta = map_server_read(tmp_path / "map" / "room.yaml")
    assert 0.0 < meta["free_thresh"] < meta["occupied_thresh"] < 1.0
    res, (ox, oy, yaw) = meta["resolution"], meta["origin"]
    assert yaw == 0.0

    def at(x: float, y: float) -> int:
        return int(grid[math.floor((y - oy) / res), math.floor((x - ox) / res)])

    for x, y in [(0.0, 0.0), (1.8, 1.3), (-1.8, -1.3)]:  # inside the room
        assert at(x, y) == FREE, (x, y)
    for x, y in [(2.1, 0.0), (-2.1, 0.0), (0.0, 1.6), (0.0, -1.6), (2.15, 1.65)]:  # wall centre lines, a corner
        assert at(x, y) == OCCUPIED, (x, y)
    for x, y in [(2.5, 0.0), (0.0, -1.9), (ox + 0.01, oy + 0.01)]:  # the margin outside the outer faces
        assert at(x, y) == UNKNOWN, (x, y)
    # and every cell reads as the class exsce meant by its grey level
    cells = occupancy.rasterise(build(read_plan(ROOM, "room.floorplan", "v1"))).cells[::-1]
    meant = {occupancy.FREE: FREE, occupancy.OCCUPIED: OCCUPIED, occupancy.UNKNOWN: UNKNOWN}
    assert np.array_equal(grid, np.vectorize(meant.__getitem__)(cells))
