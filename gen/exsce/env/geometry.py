"""Geometry of a plan: one tree of SE(3) frames, computed once, and the solids derived from it.

Frame convention (the same for every element, both syntaxes):

* ``world``: z up, the floor at z = 0.
* space frame ``<space>-frame``: the origin of the space's shape coordinates (rectangle/circle centre).
  Its polygon is normalised to **clockwise** order (a counter-clockwise polygon is reversed keeping its
  first point, so ``walls[0]`` still starts at the first point written).
* wall frame ``<space>-wall-<i>-frame``: origin at the midpoint of the *inner* edge from vertex i to
  vertex i+1, x along that edge, y pointing out of the space (into the wall), z up.  A wall spans
  y in [0, thickness]; its corners are mitred (outer lines intersected; collinear edges meet square).
* feature frame ``<space>-<feature>-frame``: the prism's shape origin, w.r.t. its space or wall frame.
* opening frame ``<opening>-frame``: bottom centre of the opening on the inner face of its first wall,
  axes of that wall.  (v1 writes the bottom, v2 the centre; both are mapped here.)

Placement of a space: ``P = Trans(x, y', 0)·Rz(θ')`` is the pose of its ``of`` frame w.r.t. its ``wrt``
frame; between two walls ``θ' = θ + π`` unless ``not aligned`` and, when ``spaced``, ``y' = y + t_wrt +
t_this`` so the two wall solids touch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon as SPolygon

from exsce.env import plan as P
from exsce.errors import ModelError, Problem

CIRCLE_SEGMENTS = 40
FLOOR_THICKNESS = 0.05
EPS = 1e-9
PARALLEL_TOL = 1e-6
FIT_TOL = 1e-6
HINT = " (--clip-openings cuts it to the wall)"
#: Largest magnitude of a number in a plan (m or rad) and of a frame's position in the world (m).
LIMIT = 1e6


def transform(x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """``Trans(x, y, z)·Rz(yaw)`` as a 4×4 matrix."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, z], [0.0, 0.0, 0.0, 1.0]])


def apply(t: np.ndarray, pts: np.ndarray, z: float = 0.0) -> np.ndarray:
    """Transform 2D points (n×2, at height ``z``) by ``t``; returns the x, y of the result."""
    h = np.column_stack([pts, np.full(len(pts), z), np.ones(len(pts))])
    return (h @ t.T)[:, :2]


@dataclass(frozen=True)
class Frame:
    """A node of the frame tree: its pose w.r.t. ``parent`` (``local``) and w.r.t. the world."""

    name: str
    parent: str | None
    local: np.ndarray
    world: np.ndarray


@dataclass
class Cut:
    """An opening's rectangle in one wall's frame: x in [x0, x1], z in [z0, z1], through the thickness."""

    opening: str
    x0: float
    x1: float
    z0: float
    z1: float


@dataclass
class Wall:
    """One wall solid: a mitred prism over its footprint, minus its cuts."""

    name: str
    space: str
    index: int
    world: np.ndarray
    length: float
    thickness: float
    height: float
    x_out: tuple[float, float]
    cuts: list[Cut] = field(default_factory=list)

    @property
    def frame(self) -> str:
        return f"{self.name}-frame"

    @property
    def x_in(self) -> tuple[float, float]:
        return (-self.length / 2, self.length / 2)

    def full_depth(self) -> tuple[float, float]:
        """The x range over which the wall has its full thickness (where openings may be cut)."""
        return max(self.x_in[0], self.x_out[0]), min(self.x_in[1], self.x_out[1])

    def extent(self) -> tuple[float, float]:
        """The x range of any wall material (inner or outer face)."""
        return min(self.x_in[0], self.x_out[0]), max(self.x_in[1], self.x_out[1])

    def footprint_local(self) -> np.ndarray:
        (a, b), (c, d), t = self.x_in, self.x_out, self.thickness
        return np.array([[a, 0.0], [b, 0.0], [d, t], [c, t]])

    def footprint(self) -> np.ndarray:
        """The footprint polygon (4×2) in the world (counter-clockwise)."""
        return apply(self.world, self.footprint_local())

    def volume(self) -> float:
        """Footprint area × height minus the cut rectangles × thickness."""
        area = SPolygon(self.footprint_local()).area
        holes = shapely.unary_union([shapely.box(c.x0, c.z0, c.x1, c.z1) for c in self.cuts]).area if self.cuts else 0.0
        return area * self.height - holes * self.thickness

    def outer_corner(self) -> np.ndarray:
        """The outer corner at the start of the wall (world x, y)."""
        return apply(self.world, np.array([[self.x_out[0], self.thickness]]))[0]


@dataclass
class SpaceGeom:
    """A space: its frame, clockwise polygon (space frame and world), walls."""

    name: str
    world: np.ndarray
    polygon: np.ndarray
    thickness: float
    height: float
    walls: list[Wall]
    reversed: bool = False

    @property
    def frame(self) -> str:
        return f"{self.name}-frame"

    def polygon_world(self) -> np.ndarray:
        return apply(self.world, self.polygon)


@dataclass
class FeatureGeom:
    """A column or divider prism: polygon in the world, from z0 to z1."""

    name: str
    kind: str
    space: str
    world: np.ndarray
    polygon: np.ndarray
    z0: float
    z1: float

    @property
    def frame(self) -> str:
        return f"{self.name}-frame"

    def polygon_world(self) -> np.ndarray:
        return apply(self.world, self.polygon)


@dataclass
class OpeningGeom:
    """An opening: its frame on wall ``walls[0]``, size, and depth range (y in that wall's frame)."""

    name: str
    kind: str
    walls: list[str]
    world: np.ndarray
    width: float
    height: float
    depth: tuple[float, float]

    @property
    def frame(self) -> str:
        return f"{self.name}-frame"


@dataclass
class Geometry:
    """Everything derived from a plan, in world coordinates, with the frame tree."""

    name: str
    frames: dict[str, Frame]
    spaces: list[SpaceGeom]
    features: list[FeatureGeom]
    openings: list[OpeningGeom]
    floor_thickness: float = FLOOR_THICKNESS
    cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def walls(self) -> list[Wall]:
        return [w for s in self.spaces for w in s.walls]

    def wall(self, name: str) -> Wall:
        return next(w for w in self.walls if w.name == name)

    def floor(self) -> shapely.Geometry:
        """The floor region: every space polygon and wall footprint."""
        polys = [SPolygon(s.polygon_world()) for s in self.spaces]
        polys += [SPolygon(w.footprint()) for w in self.walls]
        return shapely.unary_union(polys)

    def bounds(self) -> tuple[float, float, float, float, float, float]:
        """(xmin, ymin, zmin, xmax, ymax, zmax) of every solid, the floor slab included."""
        pts = [w.footprint() for w in self.walls] + [f.polygon_world() for f in self.features]
        pts += [s.polygon_world() for s in self.spaces]
        xy = np.vstack(pts)
        zmax = max([w.height for w in self.walls] + [f.z1 for f in self.features])
        zmin = min([-self.floor_thickness] + [f.z0 for f in self.features])
        return (xy[:, 0].min(), xy[:, 1].min(), zmin, xy[:, 0].max(), xy[:, 1].max(), zmax)


def shape_points(plan: P.Plan, shape: P.Shape) -> np.ndarray:
    """The points of a floor shape in its own frame, as written (rectangles and circles clockwise)."""
    v = plan.value
    if isinstance(shape, P.Rectangle):
        w, length = v(shape.width) / 2, v(shape.length) / 2
        return np.array([[-w, length], [w, length], [w, -length], [-w, -length]])
    if isinstance(shape, P.Circle):
        r = v(shape.radius)
        a = np.arange(CIRCLE_SEGMENTS) * (2 * math.pi / CIRCLE_SEGMENTS)
        return np.column_stack([r * np.sin(a), r * np.cos(a)])
    return np.array([[v(x), v(y)] for x, y in shape.points], dtype=float).reshape(-1, 2)


def normalise(points: np.ndarray, where: str, node: str, problems: list[Problem]) -> tuple[np.ndarray, bool]:
    """Check a polygon is simple with positive area and make it clockwise (keeping point 0 first)."""
    n = len(points)
    if n < 3:
        problems.append(Problem(where, node, "a polygon needs at least 3 points"))
        return points, False
    for i in range(n):
        if np.linalg.norm(points[(i + 1) % n] - points[i]) < EPS:
            problems.append(Problem(where, node, f"points {i} and {(i + 1) % n} coincide (a wall of zero length)"))
            return points, False
    ring = shapely.LinearRing(points)
    if not ring.is_simple:
        problems.append(Problem(where, node, "the polygon intersects itself"))
        return points, False
    poly = SPolygon(points)
    if poly.area < EPS:
        problems.append(Problem(where, node, "the polygon has no area"))
        return points, False
    if ring.is_ccw:
        return np.vstack([points[:1], points[:0:-1]]), True
    return points, False


def _renumbered(where: str, space: str, pts: np.ndarray) -> str:
    """The warning for a space whose points ran counter-clockwise: which edge its ``walls[0]`` now is."""
    n = len(pts)
    a, b = (f"({x:g}, {y:g})" for x, y in pts[:2])
    return (
        f"{where}: {space}: its points run counter-clockwise; exsce reverses them (point 0 stays first), "
        f"so its walls are renumbered: {space}.walls[0] is now the wall from point 0 {a} to point {n - 1} {b} "
        f"(walls[i] is the one written as walls[{n - 1}-i])"
    )


def _walls(space: str, pts: np.ndarray, t: float, h: float, where: str, problems: list[Problem]) -> list[Wall]:
    n = len(pts)
    d = np.array([(pts[(i + 1) % n] - pts[i]) / np.linalg.norm(pts[(i + 1) % n] - pts[i]) for i in range(n)])
    nrm = np.column_stack([-d[:, 1], d[:, 0]])
    start = np.zeros((n, 2))
    end = np.zeros((n, 2))
    for i in range(n):
        j = i - 1  # previous wall, ending at vertex i
        cross = d[j, 0] * d[i, 1] - d[j, 1] * d[i, 0]
        if abs(cross) < 1e-12:
            start[i] = pts[i] + nrm[i] * t
            end[j] = pts[i] + nrm[j] * t
            continue
        # intersect the outer lines  nrm_j·x = nrm_j·p + t  and  nrm_i·x = nrm_i·p + t
        a = np.array([nrm[j], nrm[i]])
        b = np.array([nrm[j] @ pts[i] + t, nrm[i] @ pts[i] + t])
        start[i] = end[j] = np.linalg.solve(a, b)
    walls = []
    for i in range(n):
        mid = (pts[i] + pts[(i + 1) % n]) / 2
        length = float(np.linalg.norm(pts[(i + 1) % n] - pts[i]))
        local = transform(mid[0], mid[1], 0.0, math.atan2(d[i, 1], d[i, 0]))
        xo = (float((start[i] - mid) @ d[i]), float((end[i] - mid) @ d[i]))
        wall = Wall(f"{space}-wall-{i}", space, i, local, length, t, h, xo)
        fp = SPolygon(wall.footprint_local())
        if xo[1] - xo[0] < EPS or not fp.is_valid:
            problems.append(
                Problem(where, f"{space}.walls[{i}]", f"wall too short ({length:g} m) for its mitred corners")
            )
        walls.append(wall)
    return walls


def _positive(
    plan: P.Plan, num: P.Num | None, default: P.Num | None, where: str, node: str, what: str, problems: list[Problem]
) -> float:
    if num is None:
        num = default
    if num is None:
        problems.append(Problem(where, node, f"no {what} given and no default"))
        return 1.0
    val = plan.value(num)
    if not val > 0:
        problems.append(Problem(where, node, f"{what} must be positive, not {val:g} m"))
    return val


def build(plan: P.Plan, clip_openings: bool = False) -> Geometry:
    """Compute the frame tree and the solids of ``plan``; raises :class:`ModelError` on bad geometry.

    An opening must lie within its wall(s); with ``clip_openings`` one that overhangs is cut to the wall
    instead, with a warning (some published models remove walls with oversize openings).
    """
    problems: list[Problem] = []
    v = plan.value
    frames: dict[str, Frame] = {"world": Frame("world", None, np.eye(4), np.eye(4))}
    spaces: dict[str, SpaceGeom] = {}
    features: list[FeatureGeom] = []

    def add(name: str, parent: str, local: np.ndarray) -> np.ndarray:
        world = frames[parent].world @ local
        frames[name] = Frame(name, parent, local, world)
        return world

    for s in plan.spaces:
        where = str(s.where)
        t = _positive(plan, s.thickness, plan.default_thickness, where, s.name, "wall thickness", problems)
        h = _positive(plan, s.height, plan.default_height, where, s.name, "wall height", problems)
        pts, rev = normalise(shape_points(plan, s.shape), where, s.name, problems)
        if rev:
            plan.warnings.append(_renumbered(where, s.name, pts))
        walls = _walls(s.name, pts, t, h, where, problems) if len(pts) >= 3 and not problems else []
        pl = s.placement
        pose = pl.pose
        if v(pose.z) != 0:
            problems.append(Problem(where, s.name, "spaces stand on the floor: z must be 0"))
        of_local = np.eye(4) if pl.of_wall is None or not walls else walls[pl.of_wall].world
        wrt = pl.wrt
        parent = "world"
        t_wrt = 0.0
        if wrt.space is not None:
            ref = spaces.get(wrt.space)
            if ref is None or (wrt.wall is not None and not ref.walls):  # an earlier error: unknown, unplaced, unbuilt
                continue
            parent = ref.frame if wrt.wall is None else ref.walls[wrt.wall].frame
            t_wrt = ref.thickness
        wall_to_wall = wrt.wall is not None and pl.of_wall is not None
        if (pl.spaced or pl.not_aligned) and not wall_to_wall:
            plan.warnings.append(f"{where}: {s.name}: 'spaced'/'not aligned' only apply between two walls; ignored")
        y = v(pose.y) + (t_wrt + t if pl.spaced and wall_to_wall else 0.0)
        yaw = v(pose.angle) + (math.pi if wall_to_wall and not pl.not_aligned else 0.0)
        local = transform(v(pose.x), y, 0.0, yaw) @ np.linalg.inv(of_local)
        world = add(f"{s.name}-frame", parent, local)
        _check_position(world, where, s.name, problems)
        for w in walls:
            local_w = w.world
            w.world = add(w.frame, f"{s.name}-frame", local_w)
        sg = SpaceGeom(s.name, world, pts, t, h, walls, rev)
        spaces[s.name] = sg
        for f in s.features:
            node = f"{s.name}.{f.name}"
            fpts, _ = normalise(shape_points(plan, f.shape), str(f.where), node, problems)
            fh = _positive(plan, f.height, None, str(f.where), node, "height", problems)
            parent_f = sg.frame if f.wrt_wall is None or not walls else walls[f.wrt_wall].frame
            fp = f.pose
            fw = add(f"{s.name}-{f.name}-frame", parent_f, transform(v(fp.x), v(fp.y), v(fp.z), v(fp.angle)))
            _check_position(fw, str(f.where), node, problems)
            z0 = float(fw[2, 3])
            features.append(FeatureGeom(f"{s.name}-{f.name}", f.kind, s.name, fw, fpts, z0, z0 + fh))
    if problems:
        raise ModelError(problems)
    openings = [_opening(plan, o, spaces, frames, problems, clip_openings) for o in plan.openings]
    _check_overlaps(list(spaces.values()), problems)
    if problems:
        raise ModelError(problems)
    return Geometry(plan.name, frames, list(spaces.values()), features, [o for o in openings if o is not None])


def _check_position(world: np.ndarray, where: str, node: str, problems: list[Problem]) -> None:
    """A frame placed beyond :data:`LIMIT` from the world origin is a problem (precision is lost there)."""
    x, y, z = (float(v) for v in world[:3, 3])
    if not max(abs(x), abs(y), abs(z)) <= LIMIT:
        problems.append(Problem(where, node, f"placed at ({x:g}, {y:g}, {z:g}) m, beyond {LIMIT:g} m of the origin"))


def _fits(wall: Wall, c: Cut, clip: bool) -> bool:
    """Whether ``c`` lies in the wall's full-depth part; with ``clip``, whether cutting it to that part leaves
    an opening (clipping is along the wall only: an opening above the wall or below the floor never fits)."""
    lo, hi = wall.full_depth()
    inside = c.x0 >= lo - FIT_TOL and c.x1 <= hi + FIT_TOL
    overlaps = c.x0 < hi - EPS and c.x1 > lo + EPS
    return (overlaps if clip else inside) and c.z0 >= -EPS and c.z1 <= wall.height + EPS


def _hint(wall: Wall, c: Cut, clip: bool) -> str:
    """The ``--clip-openings`` hint for a cut that does not fit: only when that option is off and would help."""
    return HINT if not clip and _fits(wall, c, True) else ""


def _clip(wall: Wall, c: Cut, plan: P.Plan, where: str) -> Cut:
    """Clip a cut to the wall's full-depth part; an opening reaching into a mitred corner keeps the corner."""
    lo, hi = wall.full_depth()
    if c.x0 >= lo - EPS and c.x1 <= hi + EPS:
        return c
    plan.warnings.append(
        f"{where}: {c.opening}: reaches into the mitred corner of '{wall.name}'; "
        f"cut to x {max(c.x0, lo):g}..{min(c.x1, hi):g} m"
    )
    return Cut(c.opening, max(c.x0, lo), min(c.x1, hi), c.z0, c.z1)


def _describe(wall: Wall) -> str:
    lo, hi = wall.full_depth()
    return f"wall '{wall.name}' (x {lo:g}..{hi:g} m, height {wall.height:g} m)"


def _opening(
    plan: P.Plan,
    o: P.Opening,
    spaces: dict[str, SpaceGeom],
    frames: dict[str, Frame],
    problems: list[Problem],
    clip: bool,
) -> OpeningGeom | None:
    v = plan.value
    where = str(o.where)
    w, h = v(o.width), v(o.height)
    if not (w > 0 and h > 0):
        problems.append(Problem(where, o.name, f"width and height must be positive, not {w:g} m × {h:g} m"))
        return None
    if abs(v(o.pose.y)) > EPS:
        problems.append(Problem(where, o.name, "an opening sits in its wall: its y translation must be 0"))
    if abs(v(o.pose.angle)) > EPS:
        problems.append(Problem(where, o.name, "rotated openings are not supported (rotation must be 0)"))
    walls = [spaces[r.space].walls[r.index] for r in o.walls]
    wa = walls[0]
    x, zb = v(o.pose.x), v(o.pose.z) - (h / 2 if o.anchor == "centre" else 0.0)
    cut = Cut(o.name, x - w / 2, x + w / 2, zb, zb + h)
    if not _fits(wa, cut, clip):
        problems.append(
            Problem(
                where,
                o.name,
                f"opening (x {cut.x0:g}..{cut.x1:g} m, z {cut.z0:g}..{cut.z1:g} m) "
                f"does not fit in {_describe(wa)}{_hint(wa, cut, clip)}",
            )
        )
        return None
    depth = (0.0, wa.thickness)
    cuts = [(wa, cut)]
    if len(walls) == 2:
        wb = walls[1]
        da, db = wa.world[:3, 0], wb.world[:3, 0]
        if np.linalg.norm(np.cross(da, db)) > PARALLEL_TOL:
            msg = f"walls '{wa.name}' and '{wb.name}' are not parallel"
            if not clip:
                problems.append(Problem(where, o.name, msg + HINT))
                return None
            plan.warnings.append(f"{where}: {o.name}: {msg}; only '{wa.name}' is cut")
            walls = [wa]
    if len(walls) == 2:
        wb = walls[1]
        na, nb = wa.world[:3, 1], wb.world[:3, 1]
        yb = float((wb.world[:3, 3] - wa.world[:3, 3]) @ na)
        slab = sorted([yb, yb + wb.thickness * float(nb @ na)])
        gap = max(slab[0] - wa.thickness, -slab[1])
        if gap > PARALLEL_TOL:
            problems.append(
                Problem(where, o.name, f"walls '{wa.name}' and '{wb.name}' are not adjacent ({gap:g} m apart)")
            )
            return None
        ends = [wa.world @ np.array([xe, 0.0, 0.0, 1.0]) for xe in (cut.x0, cut.x1)]
        xb = sorted(float((np.linalg.inv(wb.world) @ e)[0]) for e in ends)
        cut_b = Cut(o.name, xb[0], xb[1], cut.z0, cut.z1)
        if not _fits(wb, cut_b, clip):
            problems.append(
                Problem(
                    where,
                    o.name,
                    f"opening (x {xb[0]:g}..{xb[1]:g} m in '{wb.name}') does not fit in "
                    f"{_describe(wb)}{_hint(wb, cut_b, clip)}",
                )
            )
            return None
        cuts.append((wb, cut_b))
        depth = (min(0.0, slab[0]), max(wa.thickness, slab[1]))
    cuts = [(wall, _clip(wall, c, plan, where)) for wall, c in cuts]
    for wall, c in cuts:
        for other in wall.cuts:
            if c.x0 < other.x1 - EPS and other.x0 < c.x1 - EPS and c.z0 < other.z1 - EPS and other.z0 < c.z1 - EPS:
                msg = f"overlaps opening '{other.opening}' in wall '{wall.name}'"
                if not clip:
                    problems.append(Problem(where, o.name, msg + HINT))
                    return None
                plan.warnings.append(f"{where}: {o.name}: {msg}")
    for wall, c in cuts:
        wall.cuts.append(c)
    local = transform(x, 0.0, zb)
    world = frames[wa.frame].world @ local
    frames[f"{o.name}-frame"] = Frame(f"{o.name}-frame", wa.frame, local, world)
    return OpeningGeom(o.name, o.kind, [wl.name for wl in walls], world, w, h, depth)


def _check_overlaps(spaces: list[SpaceGeom], problems: list[Problem]) -> None:
    """Nothing here yet beyond per-element checks: overlapping spaces are allowed (as in the originals)."""
    del spaces, problems
