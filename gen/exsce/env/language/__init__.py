"""textX front end: the v1 (``.floorplan``) and v2 (``.fpm``) FloorPlan syntaxes and ``.variation`` files.

:func:`load_plan` parses a file in either syntax and maps it onto :class:`exsce.env.plan.Plan`, checking
units, names and references; every problem names ``file:line:column`` and the element.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from typing import Any, Literal

from textx import TextXError, get_location, metamodel_from_file
from textx.metamodel import TextXMetaModel

from exsce.env import plan as P
from exsce.env.geometry import CIRCLE_SEGMENTS, LIMIT
from exsce.errors import ModelError, Problem
from exsce.inputs import read_text

HERE = Path(__file__).resolve().parent
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
SUFFIXES = {".floorplan": "v1", ".fpm": "v2"}


@cache
def metamodel(name: str) -> TextXMetaModel:
    """The textX metamodel of grammar ``name`` (``floorplan_v1``, ``floorplan_v2`` or ``variation``)."""
    return metamodel_from_file(str(HERE / f"{name}.tx"), autokwd=True)


def where(obj: Any, file: str) -> P.Where:
    """The source position of a textX object."""
    loc = get_location(obj)
    return P.Where(file, int(loc.get("line") or 0), int(loc.get("col") or 0))


def read_source(path: Path) -> str:
    """The text of a floor-plan or variation file; unreadable or not UTF-8 → :class:`ModelError`."""
    try:
        return read_text(path)
    except OSError as exc:
        raise ModelError([Problem(str(path), "", f"cannot read: {exc.strerror}")]) from None


def parse(mm_name: str, path: Path | None = None, text: str | None = None, file: str = "") -> Any:
    """Parse ``path`` (or ``text``) with a metamodel; syntax errors become :class:`ModelError`."""
    if text is None:
        assert path is not None
        text, file = read_source(path), str(path)
    try:
        return metamodel(mm_name).model_from_str(text, file_name=file or None)
    except TextXError as exc:
        loc = P.Where(file, exc.line or 0, exc.col or 0)
        msg = str(getattr(exc, "message", exc))
        msg = msg.split(" => ")[0] if " => " in msg else msg
        msg = msg.split(": ", 1)[-1] if msg.startswith(("None:", f"{file}:")) else msg
        raise ModelError([Problem(str(loc), "", f"syntax error: {msg}")]) from None


class _Reader:
    """Maps a textX model of either syntax onto a :class:`Plan`, collecting problems."""

    def __init__(self, file: str, syntax: str) -> None:
        self.file = file
        self.syntax = syntax
        self.problems: list[Problem] = []
        self.variables: dict[str, P.Variable] = {}

    def error(self, obj: Any, node: str, message: str) -> None:
        self.problems.append(Problem(str(where(obj, self.file)), node, message))

    def quantity(self, q: Any, kind: P.Kind, node: str) -> float:
        table = LENGTH_UNITS if kind == "length" else ANGLE_UNITS
        if q.unit not in table:
            self.error(q, node, f"expected a {kind} ({', '.join(table)}), got unit '{q.unit}'")
            return 0.0
        value = float(q.value) * table[q.unit]
        if not abs(value) <= LIMIT:  # infinity (1e999) too
            si = "m" if kind == "length" else "rad"
            self.error(q, node, f"{q.value:g} {q.unit}: must be finite and at most {LIMIT:g} {si} in magnitude")
            return 0.0
        return value

    def num(self, v: Any, kind: P.Kind, node: str) -> P.Num:
        if v is None:
            return 0.0
        if v.value is not None:
            return self.quantity(v.value, kind, node)
        var = self.variables.get(v.ref)
        if var is None:
            self.error(v, node, f"unknown variable '{v.ref}'")
            return 0.0
        if var.kind != kind:
            self.error(v, node, f"variable '{v.ref}' is an {var.kind}, expected a {kind}")
        return P.VarRef(v.ref, bool(v.neg))

    def variable(self, v: Any, kind: P.Kind | None) -> None:
        unit = v.value.unit
        kind = kind or ("angle" if unit in ANGLE_UNITS else "length")
        if v.name in self.variables:
            self.error(v, v.name, "variable defined twice")
        self.variables[v.name] = P.Variable(v.name, self.quantity(v.value, kind, v.name), kind, where(v, self.file))

    def shape(self, s: Any, node: str) -> P.Shape:
        cls = s.__class__.__name__
        if cls == "Rectangle":
            if s.length is None:
                self.error(s, node, "a floor rectangle needs 'length' (not 'height')")
            return P.Rectangle(self.num(s.width, "length", node), self.num(s.length or s.height, "length", node))
        if cls == "Circle":
            return P.Circle(self.num(s.radius, "length", node))
        pts = []
        for p in s.points:
            if getattr(p, "z", None) is not None:
                self.error(p, node, "polygon points are 2D (x, y)")
            pts.append((self.num(p.x, "length", node), self.num(p.y, "length", node)))
        return P.Polygon(pts)

    def vector(self, vec: Any, allowed: str, kind: P.Kind, node: str) -> dict[str, P.Num]:
        out: dict[str, P.Num] = {}
        for c in getattr(vec, "components", None) or []:
            if c.axis in out:
                self.error(c, node, f"'{c.axis}' given twice")
            if c.axis not in allowed:
                self.error(c, node, f"'{c.axis}' is not allowed here (only {', '.join(allowed)})")
            out[c.axis] = self.num(c.value, kind, node)
        return out


def _v1_pose(r: _Reader, pose: Any, node: str) -> P.Pose:
    return P.Pose(
        x=r.num(pose.x, "length", node),
        y=r.num(pose.y, "length", node),
        z=r.num(pose.z, "length", node),
        angle=r.num(pose.rotation, "angle", node),
        has_z=pose.z is not None,
    )


def _v2_pose(r: _Reader, loc: Any, t_axes: str, rot_axis: str, node: str) -> P.Pose:
    t = r.vector(loc.translation, t_axes, "length", node)
    rot = r.vector(loc.rotation, rot_axis, "angle", node)
    return P.Pose(t.get("x", 0.0), t.get("y", 0.0), t.get("z", 0.0), rot.get(rot_axis, 0.0), has_z="z" in t)


def _v2_ref(r: _Reader, ref: Any, owner: str) -> P.FrameRef:
    w = where(ref, r.file)
    if ref.world:
        return P.FrameRef(None, None, w)
    return P.FrameRef(owner if ref.this else ref.space, ref.wall if ref.walled else None, w)


def _read_v1(r: _Reader, m: Any) -> P.Plan:
    for v in m.variables:
        r.variable(v, "length" if v.__class__.__name__ == "LengthVariable" else "angle")
    spaces = []
    for s in m.spaces:
        loc = s.location
        wrt = P.FrameRef(None, None, where(loc.wrt, r.file))
        if not loc.wrt.world:
            wrt = P.FrameRef(loc.wrt.space, loc.wrt.wall if loc.wrt.walled else None, where(loc.wrt, r.file))
        placement = P.Placement(
            wrt,
            loc.of.wall if loc.of.walled else None,
            _v1_pose(r, loc.pose, s.name),
            bool(loc.spaced),
            bool(loc.not_aligned),
        )
        feats = [
            P.Feature(
                f.name,
                "column" if f.kind == "Column" else "divider",
                r.shape(f.shape, f"{s.name}.{f.name}"),
                r.num(f.height, "length", f"{s.name}.{f.name}"),
                f.wrt.wall if f.wrt.walled else None,
                _v1_pose(r, f.pose, f"{s.name}.{f.name}"),
                where(f, r.file),
            )
            for f in s.features
        ]
        spaces.append(
            P.Space(
                s.name,
                r.shape(s.shape, s.name),
                placement,
                r.num(s.thickness, "length", s.name) if s.thickness else None,
                r.num(s.height, "length", s.name) if s.height else None,
                feats,
                where(s, r.file),
            )
        )
    openings = [
        _opening(r, o, _v1_pose(r, o.pose, o.name), [(w.space, w.wall, w) for w in o.walls], "bottom")
        for o in m.openings
    ]
    return P.Plan(
        m.name,
        "v1",
        spaces,
        openings,
        r.variables,
        r.num(m.defaults.thickness, "length", "Default values"),
        r.num(m.defaults.height, "length", "Default values"),
        r.file,
    )


def _opening(
    r: _Reader, o: Any, pose: P.Pose, walls: list[tuple[str | None, int | None, Any]], anchor: str
) -> P.Opening:
    s = o.shape
    width: P.Num = 0.0
    height: P.Num = 0.0
    if s.__class__.__name__ != "Rectangle":
        r.error(s, o.name, "only rectangular openings are supported")
    else:
        if s.height is None:
            r.error(s, o.name, "an opening rectangle needs 'height' (not 'length')")
        width = r.num(s.width, "length", o.name)
        height = r.num(s.height or s.length, "length", o.name)
    refs = []
    for space, wall, obj in walls:
        if space is None or wall is None:
            r.error(obj, o.name, "an opening is placed in a wall: '<space>.walls[<i>]'")
            continue
        refs.append(P.WallRef(space, wall, where(obj, r.file)))
    kind = "entryway" if o.kind == "Entryway" else "window"
    return P.Opening(o.name, kind, refs, width, height, pose, anchor, where(o, r.file))  # type: ignore[arg-type]


def _read_v2(r: _Reader, m: Any) -> P.Plan:
    for v in m.variables:
        r.variable(v, None)
    dw = m.defaults.wall if m.defaults and m.defaults.wall else None
    spaces: list[P.Space] = []
    by_name: dict[str, P.Space] = {}

    def feature(f: Any, owner: str | None) -> tuple[str | None, P.Feature]:
        ref = _v2_ref(r, f.location.wrt, owner or "")
        node = f"{owner or ref.space}.{f.name}"
        if ref.space is None or (owner and ref.space != owner):
            r.error(f.location.wrt, node, "a feature is placed w.r.t. its own space ('this' or 'this.walls[i]')")
        pose = _v2_pose(r, f.location, "xyz", "z", node)
        kind: Literal["column", "divider"] = "column" if f.kind == "Column" else "divider"
        feat = P.Feature(
            f.name, kind, r.shape(f.shape, node), r.num(f.height, "length", node), ref.wall, pose, where(f, r.file)
        )
        return ref.space, feat  # type: ignore[return-value]

    for s in m.spaces:
        loc = s.location
        wrt = _v2_ref(r, loc.wrt, s.name)
        of = _v2_ref(r, loc.of, s.name)
        if of.space != s.name:
            r.error(loc.of, s.name, "'of' must be 'this' or 'this.walls[i]'")
        pose = _v2_pose(r, loc, "xy", "z", s.name)
        placement = P.Placement(wrt, of.wall, pose, bool(loc.spaced), bool(loc.not_aligned))
        w = s.walls
        space = P.Space(
            s.name,
            r.shape(s.shape, s.name),
            placement,
            r.num(w.thickness, "length", s.name) if w and w.thickness else None,
            r.num(w.height, "length", s.name) if w and w.height else None,
            [feature(f, s.name)[1] for f in s.features],
            where(s, r.file),
        )
        spaces.append(space)
        by_name[s.name] = space
    for f in m.features:
        owner, feat = feature(f, None)
        if owner in by_name:
            by_name[owner].features.append(feat)
        else:
            r.error(f, f.name, f"unknown space '{owner}'")
    openings = []
    for o in m.openings:
        pose = _v2_pose(r, o.location, "xyz", "y", o.name)
        walls = [(ref.space, ref.wall if ref.walled else None, ref) for ref in o.location.walls]
        openings.append(_opening(r, o, pose, walls, "centre"))
    return P.Plan(
        m.name,
        "v2",
        spaces,
        openings,
        r.variables,
        r.num(dw.thickness, "length", "Defaults") if dw and dw.thickness else None,
        r.num(dw.height, "length", "Defaults") if dw and dw.height else None,
        r.file,
    )


def rename_duplicate_spaces(plan: P.Plan) -> None:
    """Give repeated space names a suffix (``room``, ``room__2``, ...) with a warning.

    Some published models (v1 ``stress.floorplan``) repeat one space name; every output names elements, so
    each needs its own name.  A reference to a repeated name is ambiguous and reported by
    :func:`check_references`.
    """
    count: dict[str, int] = {}
    for s in plan.spaces:
        count[s.name] = count.get(s.name, 0) + 1
        if count[s.name] > 1:
            new = f"{s.name}__{count[s.name]}"
            plan.warnings.append(f"{s.where}: {s.name}: space name used before; this one is called '{new}'")
            s.name = new
    plan.duplicated = {n for n, c in count.items() if c > 1}


def check_references(plan: P.Plan) -> list[Problem]:
    """Unique names; every referenced space exists (and comes earlier); wall indices exist."""
    problems: list[Problem] = []
    seen: dict[str, int] = {}
    order = {s.name: i for i, s in enumerate(plan.spaces)}

    def walls_of(name: str) -> int | None:
        sp = plan.space(name)
        if sp is None:
            return None
        if isinstance(sp.shape, P.Rectangle):
            return 4
        if isinstance(sp.shape, P.Circle):
            return CIRCLE_SEGMENTS
        return len(sp.shape.points)

    duplicated = plan.duplicated

    def check_wall(w: P.Where, node: str, space: str, wall: int | None, own: bool = False) -> None:
        if space in duplicated and not own:
            problems.append(Problem(str(w), node, f"'{space}' names more than one space"))
            return
        n = walls_of(space)
        if n is None:
            problems.append(Problem(str(w), node, f"unknown space '{space}'"))
        elif wall is not None and not 0 <= wall < n:
            problems.append(Problem(str(w), node, f"'{space}' has walls 0..{n - 1}, not walls[{wall}]"))

    names: list[tuple[str, P.Where]] = []
    for i, s in enumerate(plan.spaces):
        names.append((s.name, s.where))
        names.extend((f"{s.name}.{f.name}", f.where) for f in s.features)
        ref = s.placement.wrt
        if ref.space is not None:
            check_wall(ref.where, s.name, ref.space, ref.wall)
            if ref.space in order and order[ref.space] >= i:
                problems.append(Problem(str(ref.where), s.name, f"'{ref.space}' must be placed before '{s.name}'"))
        check_wall(s.where, s.name, s.name, s.placement.of_wall, own=True)
        for f in s.features:
            check_wall(f.where, f"{s.name}.{f.name}", s.name, f.wrt_wall, own=True)
    names.extend((o.name, o.where) for o in plan.openings)
    for o in plan.openings:
        if len(o.walls) > 2:
            problems.append(Problem(str(o.where), o.name, "an opening cuts one wall or two adjacent walls"))
        for w in o.walls:
            check_wall(w.where, o.name, w.space, w.index)
    for name, at in names:
        if name in seen:
            problems.append(Problem(str(at), name, "name used twice"))
        seen[name] = 1
    return problems


def read_plan(text: str, file: str, syntax: str) -> P.Plan:
    """Parse floor-plan ``text`` in ``syntax`` (``v1`` or ``v2``) into a checked :class:`Plan`."""
    m = parse(f"floorplan_{syntax}", text=text, file=file)
    r = _Reader(file, syntax)
    plan = _read_v1(r, m) if syntax == "v1" else _read_v2(r, m)
    rename_duplicate_spaces(plan)
    problems = r.problems or check_references(plan)
    if problems:
        raise ModelError(problems)
    return plan


def syntax_of(path: Path) -> str:
    """``v1`` for ``.floorplan``, ``v2`` for ``.fpm``."""
    if path.suffix not in SUFFIXES:
        raise ModelError([Problem(str(path), "", "a floor plan is a .floorplan (v1) or .fpm (v2) file")])
    return SUFFIXES[path.suffix]


def load_plan(path: str | Path) -> P.Plan:
    """Load a floor plan file (v1 or v2 syntax, chosen by the suffix)."""
    path = Path(path)
    syntax = syntax_of(path)
    return read_plan(read_source(path), str(path), syntax)
