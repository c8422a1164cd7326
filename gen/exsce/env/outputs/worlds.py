"""Simulator worlds: MuJoCo MJCF (walls as convex pieces, features, floors) and a Gazebo SDF 1.7 world."""

from __future__ import annotations

from itertools import pairwise
from xml.sax.saxutils import quoteattr

import numpy as np

from exsce.env.geometry import Geometry, Wall
from exsce.env.outputs import mesh

SDF_VERSION = "1.7"


def wall_pieces(wall: Wall) -> list[np.ndarray]:
    """Convex pieces (8 world vertices each) whose union is the wall: vertical strips between cut edges.

    MuJoCo collides with the convex hull of a mesh, so a wall with a door must be split to stay passable.
    """
    (i0, i1), (o0, o1), t = wall.x_in, wall.x_out, wall.thickness
    u0, u1 = min(i0, o0), max(i1, o1)
    xs = sorted({u0, u1, *[c.x0 for c in wall.cuts], *[c.x1 for c in wall.cuts]})
    pieces = []
    for a, b in pairwise(xs):
        if b - a <= 1e-12:
            continue
        zs = [(0.0, wall.height)]
        for c in wall.cuts:
            if c.x0 <= a + 1e-12 and c.x1 >= b - 1e-12:
                zs = [
                    piece
                    for z0, z1 in zs
                    for piece in ((z0, min(z1, c.z0)), (max(z0, c.z1), z1))
                    if piece[1] - piece[0] > 1e-12
                ]
        for z0, z1 in zs:
            pts = []
            for y in (0.0, t):
                s = y / t
                lo = i0 + (o0 - i0) * s if a == u0 else a
                hi = i1 + (o1 - i1) * s if b == u1 else b
                pts += [(lo, y, z0), (hi, y, z0), (hi, y, z1), (lo, y, z1)]
            local = np.column_stack([np.array(pts), np.ones(8)])
            pieces.append((local @ wall.world.T)[:, :3])
    return pieces


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{x:.12g}" for x in np.asarray(v).ravel())


def mjcf_text(geom: Geometry) -> str:
    """An MJCF world: every wall piece, feature and floor as a static mesh geom in the worldbody."""
    assets, geoms = [], []
    for w in geom.walls:
        for k, verts in enumerate(wall_pieces(w)):
            name = f"{w.name}/{k}"
            assets.append(f'    <mesh name={quoteattr(name)} vertex="{_fmt(verts)}"/>')
            geoms.append(f'    <geom name={quoteattr(name)} type="mesh" mesh={quoteattr(name)} class="wall"/>')
    for name, m in mesh.parts(geom).items():
        if name in {w.name for w in geom.walls}:
            continue
        assets.append(f'    <mesh name={quoteattr(name)} vertex="{_fmt(m.vertices)}"/>')
        geoms.append(f'    <geom name={quoteattr(name)} type="mesh" mesh={quoteattr(name)} class="solid"/>')
    return "\n".join(
        [
            f"<mujoco model={quoteattr(geom.name)}>",
            '  <compiler angle="radian"/>',
            "  <default>",
            '    <default class="wall"><geom rgba="0.8 0.8 0.8 1"/></default>',
            '    <default class="solid"><geom rgba="0.6 0.6 0.7 1"/></default>',
            "  </default>",
            "  <asset>",
            *assets,
            "  </asset>",
            "  <worldbody>",
            '    <light name="sun" directional="true" pos="0 0 10" dir="0 0 -1"/>',
            *geoms,
            "  </worldbody>",
            "</mujoco>",
            "",
        ]
    )


def model_sdf(name: str, mesh_uri: str) -> str:
    """The static Gazebo model of the plan's mesh."""
    geometry = f"<geometry><mesh><uri>{mesh_uri}</uri></mesh></geometry>"
    return (
        f'<?xml version="1.0"?>\n<sdf version="{SDF_VERSION}">\n'
        f"  <model name={quoteattr(name)}>\n    <static>true</static>\n"
        f'    <link name="{name}_link">\n'
        f'      <collision name="collision">{geometry}</collision>\n'
        f'      <visual name="visual">{geometry}</visual>\n'
        "    </link>\n  </model>\n</sdf>\n"
    )


def world_sdf(name: str) -> str:
    """A world with light, ground plane and the plan's model (``model://<name>``)."""
    plane = "<geometry><plane><normal>0 0 1</normal><size>200 200</size></plane></geometry>"
    return (
        f'<?xml version="1.0"?>\n<sdf version="{SDF_VERSION}">\n'
        f"  <world name={quoteattr(name)}>\n"
        '    <light name="sun" type="directional"><direction>-0.5 0.1 -0.9</direction></light>\n'
        '    <model name="ground_plane">\n      <static>true</static>\n      <link name="link">\n'
        f'        <collision name="collision">{plane}</collision>\n'
        f'        <visual name="visual">{plane}</visual>\n'
        "      </link>\n    </model>\n"
        f"    <include>\n      <uri>model://{name}</uri>\n      <name>{name}</name>\n"
        "      <pose>0 0 0 0 0 0</pose>\n      <static>true</static>\n    </include>\n"
        "  </world>\n</sdf>\n"
    )


def model_config(name: str) -> str:
    """Gazebo's model.config for ``model://<name>``."""
    return (
        f'<?xml version="1.0"?>\n<model>\n  <name>{name}</name>\n  <version>1.0</version>\n'
        f'  <sdf version="{SDF_VERSION}">model.sdf</sdf>\n'
        f"  <description>Floor plan {name} (exsce-env)</description>\n</model>\n"
    )


def mjcf_files(geom: Geometry) -> dict[str, str | bytes]:
    """``mujoco/<name>.xml``."""
    return {f"mujoco/{geom.name}.xml": mjcf_text(geom)}


def sdf_model_files(geom: Geometry) -> dict[str, str | bytes]:
    """``gazebo/models/<name>/{model.sdf,model.config,meshes/<name>.stl}``."""
    model, name = f"gazebo/models/{geom.name}", geom.name
    return {
        f"{model}/model.sdf": model_sdf(name, f"model://{name}/meshes/{name}.stl"),
        f"{model}/model.config": model_config(name),
        f"{model}/meshes/{name}.stl": mesh.stl_text(mesh.parts(geom)),
    }


def sdf_files(geom: Geometry) -> dict[str, str | bytes]:
    """The model files of :func:`sdf_model_files` and ``gazebo/worlds/<name>.world``."""
    return {**sdf_model_files(geom), f"gazebo/worlds/{geom.name}.world": world_sdf(geom.name)}
