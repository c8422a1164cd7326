"""Pictures of a world: a top view (walls, objects, the robot's reach circle) and a plotted 3D view."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from exsce.env.world.world import World, body_poses, shape_corners
from exsce.model.index import RobotModel
from exsce.output import write_tree


def reach(model: RobotModel) -> float:
    """An upper bound of the arm's reach from its root: the sum of the joint-to-joint distances."""
    return float(sum(np.linalg.norm(j.placement.translation) for j in model.joints))


def _boxes(world: World) -> list[np.ndarray]:
    out = []
    for inst in world.instances:
        poses = body_poses(inst.object.model, inst.pose, inst.q0)
        for s in inst.object.shapes:
            m = poses[s.body] @ s.pose
            out.append(shape_corners(s.size, s.kind) @ m[:3, :3].T + m[:3, 3])
    return out


def write_pictures(world: World, out: Path) -> list[Path]:
    """``<out>/<world>-top.png`` and ``<out>/<world>-3d.png`` (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    images: dict[str, str | bytes] = {}

    def save(fig: Any, name: str) -> None:
        data = io.BytesIO()
        fig.savefig(data, format="png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        images[name] = data.getvalue()

    fig, ax = plt.subplots(figsize=(7, 5))
    for w in world.geometry.walls:
        fp = w.footprint()
        ax.fill(fp[:, 0], fp[:, 1], color="0.6")
    for b in _boxes(world):
        hull = shapely.MultiPoint([tuple(p[:2]) for p in b]).convex_hull
        hx, hy = hull.exterior.xy
        ax.fill(hx, hy, color="tab:orange", alpha=0.8)
    robot = body_poses(world.robot, world.robot_mount, world.robot_q0)
    xy = np.array([m[:2, 3] for m in robot.values()])
    c = world.robot_mount[:2, 3]
    ax.add_patch(plt.Circle(tuple(c), reach(world.robot), fill=False, ls="--", color="tab:blue", label="reach"))
    ax.plot(xy[:, 0], xy[:, 1], "o-", color="tab:blue", ms=3, label=world.robot.name)
    for inst in world.instances:
        ax.annotate(inst.name, (float(inst.pose[0, 3]), float(inst.pose[1, 3])), fontsize=7)
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"{world.name}: top view")
    save(fig, f"{world.name}-top.png")
    fig = plt.figure(figsize=(7, 5))
    ax3 = fig.add_subplot(projection="3d")
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    from exsce.env.outputs.worlds import wall_pieces

    for w in world.geometry.walls:
        for p in wall_pieces(w):
            quads = [[p[i] for i in f] for f in ([0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [3, 2, 6, 7])]
            ax3.add_collection3d(Poly3DCollection(quads, color="0.75", alpha=0.35))
    for b in _boxes(world):
        ax3.add_collection3d(Poly3DCollection([[b[i] for i in f] for f in faces], color="tab:orange", alpha=0.9))
    pts = np.array([m[:3, 3] for m in robot.values()])
    ax3.plot(pts[:, 0], pts[:, 1], pts[:, 2], "o-", color="tab:blue", lw=3, ms=3)
    x0, y0, _, x1, y1, _ = world.geometry.bounds()
    span = max(x1 - x0, y1 - y0)
    ax3.set_xlim(x0, x0 + span)
    ax3.set_ylim(y0, y0 + span)
    ax3.set_zlim(0, span)
    ax3.view_init(elev=35, azim=-60)
    ax3.set_title(f"{world.name}: 3D view")
    save(fig, f"{world.name}-3d.png")
    write_tree(out, images, prune=())
    return [out / name for name in images]
