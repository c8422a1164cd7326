"""Mesh files as MJCF assets: read (trimesh), scaled, written as binary STL beside the XML, convex for collision.

One :class:`MeshAssets` per MJCF document. Each mesh file (with its scale) becomes one asset, written as
``<folder>/<name>.stl`` relative to the XML's folder (the names: the file's stem reduced to letters,
digits and ``_``, made unique in the document; so no name from a file can leave the output folder), in
deterministic bytes (binary STL, float32, zero header). MuJoCo collides a mesh as its convex hull; a mesh
that is not convex (not watertight, or smaller than its hull) therefore gets two geoms: its hull (an asset
``<name>_hull``, the hull MuJoCo itself computes) for collision, and the mesh itself for display only
(``contype=conaffinity=0``, ``group=2``, asset ``inertia="shell"`` so that an open mesh compiles). A convex
mesh is one geom.
"""

from __future__ import annotations

import re
import struct
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exsce.errors import ModelError, Problem

#: Relative volume difference below which a watertight mesh counts as its own convex hull.
CONVEX_RTOL = 1e-6
#: Group of display-only geoms (collision geoms are group 1, as the robot's capsules).
VISUAL_GROUP = 2


@dataclass(frozen=True)
class MeshAsset:
    """An asset: its collision mesh name, and the display-only mesh name when the mesh is not convex."""

    collision: str
    visual: str | None


def stl_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary STL of a triangle mesh (float32, zero header and attributes): the same mesh, the same bytes."""
    tri = np.asarray(vertices, dtype=np.float32)[np.asarray(faces, dtype=np.int64)]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).astype(np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    rec = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"], rec["v"] = normals, tri
    return b"\0" * 80 + struct.pack("<I", len(tri)) + rec.tobytes()


def safe_name(text: str) -> str:
    """``text`` reduced to ``[A-Za-z0-9_]`` (at most 48 characters; ``mesh`` when nothing is left)."""
    return re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_")[:48] or "mesh"


def _load(path: Path, scale: Sequence[float], where: tuple[str, str], uri: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh")
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"not a triangle mesh ({type(mesh).__name__})")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except Exception as exc:  # trimesh raises many kinds for a bad or unsupported file
        raise ModelError([Problem(*where, f"mesh '{uri}' ({path}) cannot be read: {exc}")]) from None
    if len(faces) == 0:
        raise ModelError([Problem(*where, f"mesh '{uri}' ({path}) has no triangles")])
    s = np.asarray(scale, dtype=float)
    if np.prod(np.sign(s)) < 0:  # a mirror turns the faces inside out: wind them back
        faces = faces[:, ::-1]
    return vertices * s, faces


def convex_hull(vertices: np.ndarray, faces: np.ndarray, where: tuple[str, str], uri: str) -> np.ndarray:
    """The faces (indices into ``vertices``) of the convex hull MuJoCo computes for the mesh."""
    import mujoco

    xml = (
        '<mujoco><asset><mesh name="m" file="m.stl"/></asset>'
        '<worldbody><geom type="mesh" mesh="m"/></worldbody></mujoco>'
    )
    data = stl_bytes(vertices, faces)
    try:
        m = mujoco.MjModel.from_xml_string(xml, {"m.stl": data})
    except ValueError as exc:
        message = "; ".join(line.strip() for line in str(exc).strip().splitlines()[:1])
        raise ModelError([Problem(*where, f"mesh '{uri}': MuJoCo cannot use it for collision: {message}")]) from None
    g, a = m.mesh_graph, int(m.mesh_graphadr[0])
    nv, nf = int(g[a]), int(g[a + 1])
    start = a + 2 + 3 * nv + 3 * nf
    hull_faces = np.asarray(g[start : start + 3 * nf], dtype=np.int64).reshape(-1, 3)
    # MuJoCo keeps the vertices in the mesh's inertial frame: back to the file's frame, then to the input
    # vertex each one is (so the hull's corners are the mesh's own numbers)
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, m.mesh_quat[0])
    adr, n = int(m.mesh_vertadr[0]), int(m.mesh_vertnum[0])
    local = np.asarray(m.mesh_vert[adr : adr + n], dtype=float) @ r.reshape(3, 3).T + m.mesh_pos[0]
    used = np.unique(hull_faces)
    source = np.asarray(vertices, dtype=np.float32).astype(float)
    nearest = np.empty(len(local), dtype=np.int64)
    step = max(1, 2_000_000 // max(1, len(source)))
    for k in range(0, len(used), step):
        ids = used[k : k + step]
        d = ((local[ids, None, :] - source[None, :, :]) ** 2).sum(axis=2)
        nearest[ids] = np.argmin(d, axis=1)
    return nearest[hull_faces]


def _is_convex(vertices: np.ndarray, faces: np.ndarray, hull: np.ndarray) -> bool:
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        return False
    v, h = float(mesh.volume), abs(float(trimesh.Trimesh(vertices, hull, process=False).volume))
    return h > 0 and abs(h - v) <= CONVEX_RTOL * h


class MeshAssets:
    """The mesh assets of one MJCF document (see the module doc); ``taken``: asset names already used."""

    def __init__(self, folder: str = "meshes", taken: Iterable[str] = ()) -> None:
        self.folder = folder
        self.files: dict[str, bytes] = {}  # path relative to the XML's folder -> STL bytes
        self._taken = set(taken)
        self._assets: dict[tuple[str, tuple[float, ...]], MeshAsset] = {}
        self._elements: list[ET.Element] = []

    def _name(self, stem: str) -> str:
        base = safe_name(stem)
        name, n = base, 1
        while name in self._taken or f"{name}_hull" in self._taken:
            n += 1
            name = f"{base}_{n}"
        self._taken.update((name, f"{name}_hull"))
        return name

    def _add(self, name: str, data: bytes, shell: bool = False) -> None:
        rel = f"{self.folder}/{name}.stl"
        self.files[rel] = data
        el = ET.Element("mesh", {"name": name, "file": rel})
        if shell:
            el.set("inertia", "shell")
        self._elements.append(el)

    def asset(self, path: Path, scale: Sequence[float], where: tuple[str, str], uri: str) -> MeshAsset:
        """The asset of ``path`` at ``scale`` (read and written once per document); ``where``: (file, node)
        for messages, ``uri``: the name as the model gives it."""
        key = (str(Path(path).resolve()), tuple(float(v) for v in scale))
        if key in self._assets:
            return self._assets[key]
        vertices, faces = _load(Path(path), scale, where, uri)
        hull = convex_hull(vertices, faces, where, uri)
        name = self._name(Path(path).stem)
        if _is_convex(vertices, faces, hull):
            self._add(name, stl_bytes(vertices, faces))
            asset = MeshAsset(name, None)
        else:
            self._add(f"{name}_hull", stl_bytes(vertices, hull))
            self._add(name, stl_bytes(vertices, faces), shell=True)
            asset = MeshAsset(f"{name}_hull", name)
        self._assets[key] = asset
        return asset

    def elements(self) -> list[ET.Element]:
        """The ``<mesh>`` elements for ``<asset>``, in the order the meshes were met."""
        return list(self._elements)
