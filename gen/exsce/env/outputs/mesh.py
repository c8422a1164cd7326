"""3D mesh of a plan: one named, watertight part per wall, feature and the floor; STL and glTF.

Walls are built without Booleans: the wall face (x–z plane of the wall frame) minus its rectangular cuts is
a 2D polygon, extruded through the thickness; the two end faces are then sheared onto the mitre planes.
"""

from __future__ import annotations

import mapbox_earcut as earcut
import numpy as np
import shapely
import trimesh
from shapely.geometry import Polygon as SPolygon
from shapely.geometry import box
from shapely.geometry.polygon import orient

from exsce.env.geometry import Geometry, Wall


def _extrude(poly: shapely.Geometry, height: float) -> trimesh.Trimesh:
    """A (multi)polygon extruded from z = 0 to ``height``: earcut caps and one quad per ring edge, shared vertices."""
    verts, faces, base = [], [], 0
    for p in shapely.get_parts(poly):
        if p.area <= 0:
            continue
        p = orient(p)  # exterior counter-clockwise, holes clockwise: side faces then point outwards
        rings = [np.asarray(r.coords)[:-1, :2] for r in (p.exterior, *p.interiors)]
        xy = np.vstack(rings)
        n = len(xy)
        ends = np.cumsum([len(r) for r in rings])
        tri = np.asarray(earcut.triangulate_float64(xy, ends.astype(np.uint32)), dtype=np.int64).reshape(-1, 3)
        a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
        cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
        tri[cw] = tri[cw][:, ::-1]
        i = np.arange(n)
        j = i + 1
        j[ends - 1] = ends - np.array([len(r) for r in rings])  # each ring closes on its first vertex
        sides = np.vstack([np.column_stack([i, j, j + n]), np.column_stack([i, j + n, i + n])])
        verts.append(np.vstack([np.column_stack([xy, np.zeros(n)]), np.column_stack([xy, np.full(n, height)])]))
        faces.append(np.vstack([tri[:, ::-1], tri + n, sides]) + base)
        base += 2 * n
    return trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=False)


def wall_mesh(wall: Wall) -> trimesh.Trimesh:
    """The wall solid in world coordinates (watertight)."""
    (i0, i1), (o0, o1), t = wall.x_in, wall.x_out, wall.thickness
    u0, u1 = min(i0, o0), max(i1, o1)
    face = box(u0, 0.0, u1, wall.height)
    for c in wall.cuts:
        face = face.difference(box(c.x0, c.z0, c.x1, c.z1))
    face = shapely.set_precision(face, 0) if not face.is_valid else face
    m = _extrude(face, t)
    u, v, w = m.vertices[:, 0].copy(), m.vertices[:, 1], m.vertices[:, 2]
    s = w / t
    at0, at1 = np.isclose(u, u0, rtol=0, atol=1e-12), np.isclose(u, u1, rtol=0, atol=1e-12)
    u[at0] = i0 + (o0 - i0) * s[at0]
    u[at1] = i1 + (o1 - i1) * s[at1]
    local = np.column_stack([u, w, v, np.ones(len(u))])  # (x, y, z) = (u, w, v): a reflection
    verts = (local @ wall.world.T)[:, :3]
    return trimesh.Trimesh(verts, m.faces[:, ::-1], process=False)


def prism(points: np.ndarray, z0: float, z1: float) -> trimesh.Trimesh:
    """A vertical prism over a 2D polygon (world x, y) from z0 to z1."""
    m = _extrude(SPolygon(points).buffer(0), z1 - z0)
    m.apply_translation([0.0, 0.0, z0])
    return m


def parts(geom: Geometry) -> dict[str, trimesh.Trimesh]:
    """Every named part: ``<space>-wall-<i>``, ``<space>-<feature>``, ``<space>-floor`` (under the space and its walls).

    Computed once per geometry (every output uses the same meshes).
    """
    cached: dict[str, trimesh.Trimesh] | None = geom.cache.get("mesh.parts")
    if cached is None:
        cached = geom.cache["mesh.parts"] = _parts(geom)
    return cached


def _parts(geom: Geometry) -> dict[str, trimesh.Trimesh]:
    out: dict[str, trimesh.Trimesh] = {w.name: wall_mesh(w) for w in geom.walls}
    for f in geom.features:
        out[f.name] = prism(f.polygon_world(), f.z0, f.z1)
    for s in geom.spaces:
        outer = np.array([w.outer_corner() for w in s.walls])
        out[f"{s.name}-floor"] = prism(outer, -geom.floor_thickness, 0.0)
    return out


FACET = (
    "  facet normal %.9g %.9g %.9g\n    outer loop\n"
    + "      vertex %.12g %.12g %.12g\n" * 3
    + "    endloop\n  endfacet"
)


def stl_text(meshes: dict[str, trimesh.Trimesh]) -> str:
    """ASCII STL with one ``solid <name>`` per part (binary STL cannot name parts)."""
    lines = []
    for name, m in meshes.items():
        lines.append(f"solid {name}")
        tri = m.vertices[m.faces]
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(nrm, axis=1, keepdims=True)
        nrm = np.divide(nrm, length, out=np.zeros_like(nrm), where=length > 0)
        data = np.hstack([nrm, tri.reshape(-1, 9)]).tolist()
        lines.extend(FACET % tuple(row) for row in data)
        lines.append(f"endsolid {name}")
    return "\n".join(lines) + "\n"


def glb_bytes(meshes: dict[str, trimesh.Trimesh]) -> bytes:
    """Binary glTF with one named node and mesh per part."""
    scene = trimesh.Scene()
    for name, m in meshes.items():
        scene.add_geometry(m, geom_name=name, node_name=name)
    data = scene.export(file_type="glb")
    assert isinstance(data, bytes)
    return data


def files(geom: Geometry) -> dict[str, str | bytes]:
    """``mesh/<name>.stl`` and ``mesh/<name>.glb``."""
    meshes = parts(geom)
    return {f"mesh/{geom.name}.stl": stl_text(meshes), f"mesh/{geom.name}.glb": glb_bytes(meshes)}
