"""Robot collision capsules against the world's solids: distances and contacts, vectorised over samples.

The robot's geometry is the MJCF's (:func:`exsce.env.world.mjcf_robot.robot_mjcf_body`, read back from
the generated XML, so the two cannot drift): per body, capsules from the body origin to each child joint
origin, or a sphere, radius ``LINK_RADIUS``. World solids are vertical prisms (a convex plan polygon from
``z0`` to ``z1``): each convex wall piece of the plan (``wall_pieces``, the pieces the MJCF uses),
the plan's features (their convex hull), and every object shape as the prism over its bounding box
(exact for boxes standing upright, conservative for cylinders and tilted shapes), at the object's state.

The distance from a point to a prism is ``hypot(d_plan, d_z)`` (the prism is the product of a polygon
and an interval); along a capsule's axis that distance is convex, so a golden-section search finds the
segment's closest point. A capsule's distance is that minus its radius (negative: penetration, down to
minus the radius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from exsce.model.index import RobotModel

_GOLD = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class Capsule:
    """A segment ``a``–``b`` (body frame) of radius ``radius`` on ``body``."""

    body: str
    name: str
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Prism:
    """A convex vertical prism: ``polygon`` (k×2, counter-clockwise) from ``z0`` to ``z1``."""

    name: str
    kind: str  # wall | feature | object
    polygon: np.ndarray
    z0: float
    z1: float


def robot_capsules(model: RobotModel) -> list[Capsule]:
    """The robot's collision capsules, as written into the MJCF."""
    from exsce.env.world.mjcf_robot import robot_mjcf_body

    root = robot_mjcf_body(model)
    out: list[Capsule] = []
    for body in root.iter("body"):
        name = body.get("name", "")
        for g in body.findall("geom"):
            r = float(g.get("size", "0").split()[0])
            if g.get("type") == "capsule":
                v = [float(x) for x in g.get("fromto", "").split()]
                a, b = (v[0], v[1], v[2]), (v[3], v[4], v[5])
            else:
                p = [float(x) for x in g.get("pos", "0 0 0").split()]
                a = b = (p[0], p[1], p[2])
            out.append(Capsule(name, g.get("name", name), a, b, r))
    return out


def _prism(name: str, kind: str, pts: np.ndarray) -> Prism:
    hull = shapely.MultiPoint(np.asarray(pts)[:, :2]).convex_hull
    ring = np.asarray(shapely.geometry.polygon.orient(hull, 1.0).exterior.coords)[:-1]
    return Prism(name, kind, ring, float(np.min(pts[:, 2])), float(np.max(pts[:, 2])))


def wall_prisms(geometry: object) -> list[Prism]:
    """Every convex wall piece of a plan's geometry (:class:`exsce.env.geometry.Geometry`)."""
    from exsce.env.outputs.worlds import wall_pieces

    out = []
    for w in geometry.walls:  # type: ignore[attr-defined]
        for k, piece in enumerate(wall_pieces(w)):
            out.append(_prism(f"{w.name}[{k}]", "wall", piece))
    return out


def feature_prisms(geometry: object) -> list[Prism]:
    """The plan's columns and dividers (their convex hulls)."""
    out = []
    for f in geometry.features:  # type: ignore[attr-defined]
        pts = f.polygon_world()
        out.append(
            _prism(f.name, "feature", np.vstack([np.column_stack([pts, np.full(len(pts), z)]) for z in (f.z0, f.z1)]))
        )
    return out


def object_prisms(world: object) -> list[Prism]:
    """Every non-mesh shape of every object instance, at its state, as the prism over its bounding box."""
    from exsce.env.world.world import body_poses, shape_corners

    out = []
    for inst in world.instances:  # type: ignore[attr-defined]
        poses = body_poses(inst.object.model, inst.pose, inst.q0)
        for k, shape in enumerate(inst.object.shapes):
            if shape.kind == "mesh":
                continue
            m = poses[shape.body] @ shape.pose
            pts = shape_corners(shape.size, shape.kind) @ m[:3, :3].T + m[:3, 3]
            out.append(_prism(f"{inst.name}/{shape.body}#{k}", "object", pts))
    return out


def point_polygon_distance(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance (M,) of 2D points (M, 2) to a convex counter-clockwise polygon (0 inside)."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    e = b - a  # (k, 2)
    d = p[:, None, :] - a[None, :, :]  # (M, k, 2)
    cross = e[None, :, 0] * d[..., 1] - e[None, :, 1] * d[..., 0]
    inside = np.all(cross >= 0.0, axis=1)
    t = np.clip(np.einsum("mkj,kj->mk", d, e) / np.einsum("kj,kj->k", e, e)[None, :], 0.0, 1.0)
    closest = a[None] + t[..., None] * e[None]
    dist = np.min(np.linalg.norm(p[:, None, :] - closest, axis=2), axis=1)
    return np.where(inside, 0.0, dist)


def point_prism_distance(p: np.ndarray, prism: Prism) -> np.ndarray:
    """Distance (M,) of 3D points (M, 3) to ``prism`` (0 inside)."""
    dxy = point_polygon_distance(p[:, :2], prism.polygon)
    dz = np.maximum(np.maximum(prism.z0 - p[:, 2], p[:, 2] - prism.z1), 0.0)
    return np.hypot(dxy, dz)


def segment_prism_distance(a: np.ndarray, b: np.ndarray, prism: Prism, iterations: int = 40) -> np.ndarray:
    """Distance (M,) of segments ``a``–``b`` (M, 3 each) to ``prism`` (golden-section search on the axis)."""
    lo = np.zeros(len(a))
    hi = np.ones(len(a))

    def f(t: np.ndarray) -> np.ndarray:
        return point_prism_distance(a + t[:, None] * (b - a), prism)

    x1 = hi - _GOLD * (hi - lo)
    x2 = lo + _GOLD * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 <= f2  # the minimum is in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        n1 = np.where(left, hi - _GOLD * (hi - lo), x2)
        n2 = np.where(left, x1, lo + _GOLD * (hi - lo))
        fn = f(np.where(left, n1, n2))
        f1, f2 = np.where(left, fn, f2), np.where(left, f1, fn)
        x1, x2 = n1, n2
    ends = np.minimum(f(np.zeros(len(a))), f(np.ones(len(a))))
    return np.minimum(np.minimum(f1, f2), ends)


@dataclass
class Distances:
    """Per sample: the minimum capsule–solid distance (m), and which capsule and solid."""

    distance: np.ndarray  # (N,)
    capsule: list[str]
    solid: list[str]


class RobotGeometry:
    """The robot's capsules posed by body poses (world frame) against a set of prisms."""

    def __init__(self, model: RobotModel, bodies: tuple[str, ...]) -> None:
        self.capsules = robot_capsules(model)
        self.bodies = bodies  # the body order of the poses given to segments(): root first
        index = {b: k for k, b in enumerate(bodies)}
        self._index = np.array([index[c.body] for c in self.capsules])
        self._a = np.array([c.a for c in self.capsules])
        self._b = np.array([c.b for c in self.capsules])
        self.radius = np.array([c.radius for c in self.capsules])
        self.fixed = np.array([c.body in model.fixed_to_root() for c in self.capsules])

    def segments(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World end points (N, C, 3) of every capsule for body poses (N, nb+1, 4, 4) in :attr:`bodies` order."""
        m = poses[:, self._index]  # (N, C, 4, 4)
        a = np.einsum("ncij,cj->nci", m[..., :3, :3], self._a) + m[..., :3, 3]
        b = np.einsum("ncij,cj->nci", m[..., :3, :3], self._b) + m[..., :3, 3]
        return a, b

    def distances(self, poses: np.ndarray, prisms: list[Prism], moving_only: bool = False) -> Distances:
        """Minimum distance per sample over every capsule × prism (pairs far from the best are skipped)."""
        a, b = self.segments(poses)
        n, c = a.shape[:2]
        use = ~self.fixed if moving_only else np.ones(c, dtype=bool)
        a, b, radius = a[:, use], b[:, use], self.radius[use]
        names = [cap.name for cap, u in zip(self.capsules, use, strict=True) if u]
        c = a.shape[1]
        fa, fb = a.reshape(-1, 3), b.reshape(-1, 3)
        rr = np.tile(radius, n)
        best = np.full(n, np.inf)
        best_cap = np.zeros(n, dtype=int)
        best_solid = np.full(n, -1)
        if not prisms or c == 0:
            return Distances(best, ["" for _ in range(n)], ["" for _ in range(n)])
        lo_seg, hi_seg = np.minimum(fa, fb) - rr[:, None], np.maximum(fa, fb) + rr[:, None]
        for k, pr in enumerate(prisms):
            plo = np.array([*pr.polygon.min(axis=0), pr.z0])
            phi = np.array([*pr.polygon.max(axis=0), pr.z1])
            gap = np.maximum(np.maximum(plo - hi_seg, lo_seg - phi), 0.0)
            lower = np.linalg.norm(gap, axis=1).reshape(n, c)
            cand = lower < best[:, None] + 1e-12
            if not cand.any():
                continue
            idx = np.flatnonzero(cand.ravel())
            d = segment_prism_distance(fa[idx], fb[idx], pr) - rr[idx]
            full = np.full(n * c, np.inf)
            full[idx] = d
            full = full.reshape(n, c)
            j = np.argmin(full, axis=1)
            v = full[np.arange(n), j]
            better = v < best
            best = np.where(better, v, best)
            best_cap = np.where(better, j, best_cap)
            best_solid = np.where(better, k, best_solid)
        return Distances(
            best,
            [names[j] for j in best_cap],
            [prisms[s].name if s >= 0 else "" for s in best_solid],
        )
